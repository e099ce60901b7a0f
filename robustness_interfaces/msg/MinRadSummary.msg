# The result of one minRad run, written once at its end (MCAP logs: /summary).
# The upper end is certified: a failing disturbance was simulated at |u| = radius_upper.
# The lower end is statistical: lower_samples iid uniform points on |u| = radius_lower all
# recovered, so that sphere's failing fraction is below failure_fraction_bound with confidence.
std_msgs/Header header
string experiment
string strategy
int64 seed
bool cancelled
bool certified
float64 radius_upper
string[] dimension_names
float64[] closest_failure           # physical units (empty: no failure found)
float64[] closest_failure_normalized
float64[] critical_direction
float64 radius_lower
uint32 lower_samples
float64 failure_fraction_bound      # 1.0 when no sphere below radius_upper passed
# critical: ball_samples points of the ball |u| < ball_radius (radius and direction uniform)
# all recovered, so the ball's failing fraction is below ball_failure_fraction_bound.
float64 ball_radius
uint32 ball_samples
float64 ball_failure_fraction_bound  # 1.0 when no ball point was sampled
float64 confidence
float64 resolution
string refinement
uint32 simulations
# p(r): every uniformly sampled sphere
float64[] profile_radius
uint32[] profile_samples
uint32[] profile_failures
float64[] profile_low
float64[] profile_high
string[] warnings
string[] attractor_warnings   # the settled state is not the expected attractor (also in warnings)
