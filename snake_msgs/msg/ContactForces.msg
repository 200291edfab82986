# Force sensing resistor readings, one element per passive wheel numbered from the head (wheel 1 is on
# the head link). Each wheel is a left/right pair with one FSR each; each FSR measures the component of
# the terrain reaction force normal to its link (S1.4), positive when the terrain pushes the wheel
# toward the link.

std_msgs/Header header         # stamp: when the bridge received the line (node clock)
uint32 sequence                # the board's line sequence number
float64 board_time             # s, the board's own clock when it sampled
float64[] force                # N, force_left + force_right, each clamped to [0, 20] N
float64[] force_left           # N, left FSR after calibration (S1.4 conversion), clamped to [0, 20] N
float64[] force_right          # N, right FSR after calibration, clamped to [0, 20] N
float64[] voltage_left         # V, raw divider voltage of the left FSR circuit
float64[] voltage_right        # V, raw divider voltage of the right FSR circuit
bool[] contact                 # force > 0: the wheel touches the terrain
