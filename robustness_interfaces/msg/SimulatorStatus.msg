# Live state of a simulator node.
uint8 SETTLING=0
uint8 SETTLED=1
uint8 RECOVERING=2
uint8 RECOVERED=3
uint8 FAILED=4

std_msgs/Header header
string experiment
uint8 state
string reason              # failure reason when state == FAILED
float64 sim_time           # simulated seconds since the last reset
