# Centres of the wheels in the vertical x-z plane of the trackway (the stand-in for the paper's ArUco
# tracking at 60 Hz). x forward along the trackway, z up, origin on the ground at the main bump's rear edge.

std_msgs/Header header         # stamp: when the positions were true (node clock)
string[] name                  # "wheel_1" .. "wheel_10" (from the head), then "active_wheel"
float64[] x                    # m
float64[] z                    # m
