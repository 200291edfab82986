# Goals for the servos, one element per joint named in name[] (a subset of the bus is allowed).
# The bus node clamps every goal to the joint and current limits in config and rejects non-finite goals.

uint8 MODE_CURRENT=0           # goal is a current in A (Goal Current, addr 102)
uint8 MODE_VELOCITY=1          # goal is a velocity in rad/s (Goal Velocity, addr 104)
uint8 MODE_POSITION=3          # goal is a joint angle in rad (Goal Position, addr 116)

std_msgs/Header header         # stamp: when the controller computed the goals; frame_id: the trial's command token
                               # (docs/safety.md), without which a trial's hardware node refuses the command
string[] name                  # joint names from config
uint8[] mode                   # MODE_* per joint; a change of mode makes the bus node switch the servo
float64[] goal                 # per joint: rad (position), A (current) or rad/s (velocity), sign as in MotorStates
