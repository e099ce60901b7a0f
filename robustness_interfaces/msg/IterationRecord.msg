# One iteration of the minimal-radius bisection (one batch of the critical strategy).
std_msgs/Header header
uint32 iteration
float64 radius             # radius tested in this iteration
float64 radius_lower       # the statistical lower end after the iteration
float64 radius_upper       # the closest failure so far (max_radius until one is found)
uint32 samples_done
uint32 samples_total
uint32 failures
bool all_recovered
string phase               # the step of the run (bisection; critical: origin, search, ray, normal, step, es, verify)
