# The robot (Section 2.1, S1.2, S1.4). Plain numbers are SI; "87 mm" or "15 deg" convert on load.
# Numbering (docs/conventions.md): links 0 (head) .. 10 (active-wheel module); pitch joint j joins
# link j-1 and link j; passive wheel k sits at the anterior end of link k-1.
robot:
  name: JHU vertical-bending snake robot (Fu & Li)
  links:
    # 1.18 m overall: 0.0435 + 10 x 0.100 + 0.093 + 0.0435. Per-link lengths are not printed in the
    # paper; 0.1 m spacing of the wheel axles fits the 87 mm wheels and the stated overall length.
    length: [0.100, 0.100, 0.100, 0.100, 0.100, 0.100, 0.100, 0.100, 0.100, 0.100, 0.093]
    # Eq. 5: G_j = 2.94 N is one link's weight (2.94 N / 9.81 m/s^2 = 0.2997 kg), G_10 = 5.88 N
    # the active-wheel module's (0.5994 kg). Links 0..9 are the 3.0 kg robot of [23] (Section 2.1); the module
    # is this study's addition (S1.2). 3.6 kg in all; derivation in docs/twin.md ("Masses and lengths").
    mass: [0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.2997, 0.5994]
    height: 50 mm
    width: 60 mm
  wheels:
    diameter: 87 mm
    friction: 0.14
    arm_travel: 3 mm
  active_wheel:
    diameter: 87 mm
    spin_speed: 0.72 rad/s
    push_angle: -20 deg
    lift_angle: 75 deg
  imu:
    link: 10
    offset: 15 deg
  joint_limits:
    lower: [-100 deg, -100 deg, -100 deg, -100 deg, -100 deg, -100 deg, -100 deg, -100 deg, -100 deg, -30 deg]
    upper: [100 deg, 100 deg, 100 deg, 100 deg, 100 deg, 100 deg, 100 deg, 100 deg, 100 deg, 90 deg]
  controlled_joints: 9
