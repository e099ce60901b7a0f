# A disturbance: one point of an experiment's disturbance space D, in physical units.
# names may be empty, then values follow the experiment's dimension order.
std_msgs/Header header
string[] names
float64[] values
