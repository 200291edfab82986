# The trackway's profile in the x-z plane as a polyline, published once (transient local).

std_msgs/Header header
string case_name               # "i" .. "v"
float64[] x                    # m, strictly increasing
float64[] z                    # m, height of the surface above the ground at x
float64 finish_x               # m, the finish line: the trial succeeds when the last wheel passes it
