# One iteration of the minimal-radius bisection.
std_msgs/Header header
uint32 iteration
float64 radius             # radius tested in this iteration
float64 radius_lower       # bracket after the iteration
float64 radius_upper
uint32 samples_done
uint32 samples_total
uint32 failures
bool all_recovered
