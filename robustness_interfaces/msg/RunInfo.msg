# Metadata of one logged run (first message of every log).
std_msgs/Header header
string experiment
string experiment_yaml     # the experiment as resolved (overrides applied)
string[] parameter_names
float64[] parameter_values
int64 seed
string package_version
string command             # what started the run (goal, CLI command line)
string[] warnings          # what the attractor check found wrong before the first radius (empty: nothing)
