# The outcome of one simulated trial: a disturbance applied to the settled system.
std_msgs/Header header
uint32 trial_id
int32 iteration            # bisection iteration the trial belongs to (0-based; -1 = the zero-disturbance check)
float64 radius             # sphere radius (normalised) the sample was drawn on
string[] names             # disturbance dimension names
float64[] normalized       # the disturbance in normalised units, |u_i| <= 1
float64[] physical         # the same disturbance in physical units
bool recovered
string reason              # why it failed ("" when it recovered), e.g. "base_height", "timeout"
float64 sim_duration       # simulated seconds until the outcome was decided
float64 wall_duration      # wall-clock seconds the trial took
string phase               # the step that simulated it (origin, bisection, probe; critical: search, ray, ..., verify)
bool counted               # false: it ran past its batch's deciding failure and is in no count or radius
