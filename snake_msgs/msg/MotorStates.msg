# One bus cycle of servo readings (published by the Dynamixel bus node and by the mock hardware).
# Arrays are parallel: element k describes the servo named name[k]. Joint angles and torques follow
# docs/conventions.md: positive counter-clockwise seen from the robot's left side, i.e. the posterior
# link rotates counter-clockwise relative to the anterior one.

uint8 MODE_CURRENT=0           # Operating Mode (addr 11) value 0: current control
uint8 MODE_VELOCITY=1          # Operating Mode value 1: velocity control
uint8 MODE_POSITION=3          # Operating Mode value 3: position control

std_msgs/Header header         # stamp: when the Sync Read completed (node clock; simulated time on the twin)
string[] name                  # joint name from config, e.g. "pitch_1" (pitch joints numbered from the head)
uint8[] id                     # Dynamixel ID
bool[] valid                   # false when this servo did not answer this cycle: its numbers below are stale
float64[] position             # rad, joint angle theta (present position, addr 132, minus the calibrated zero)
float64[] velocity             # rad/s, d(theta)/dt (present velocity, addr 128)
float64[] current              # A, present current (addr 126); same sign as torque
float64[] effort               # N*m, torque estimate k_tau * current (k_tau from config)
uint8[] operating_mode         # MODE_* constant the servo is in
bool[] torque_enabled          # Torque Enable (addr 64)
uint8[] hardware_error         # Hardware Error Status bits (addr 70): bit0 input voltage, bit2 overheating,
                               # bit3 motor encoder, bit4 electrical shock, bit5 overload
bool[] alert                   # alert bit (0x80) of the status packet's error byte
float64[] temperature          # degC, present temperature (addr 146); NaN when not read this cycle
float64[] voltage              # V, present input voltage (addr 144); NaN when not read this cycle
