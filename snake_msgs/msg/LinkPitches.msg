# Link pitch angles estimated from the IMU and the joint angles (S1.2). Links are numbered from the
# head: link 0 is the head, link 10 the active-wheel module carrying the IMU.

std_msgs/Header header         # stamp: the IMU sample this estimate uses
float64 imu_pitch              # rad, phi_IMU: pitch of the IMU z-axis (see docs/conventions.md)
float64[] pitch                # rad, phi_i for links 0..N; positive clockwise seen from the robot's left
                               # side, i.e. the anterior end higher than the posterior end
