# The Dynamixel bus (S1.1), the Arduino FSR/IMU board (Section 2.1, S1.4) and the robot's ROS network.
motors:
  port: /dev/ttyUSB0
  baud: 1000000
  pitch_ids: [1, 3, 5, 7, 9, 11, 13, 15, 17, 19]   # pitch joints 1..10 from the head
  yaw_ids: [2, 4, 6, 8, 10, 12, 14, 16, 18]        # yaw joints, held straight
  active_wheel_id: 20
  pitch_model: 1020        # XM430-W350
  active_wheel_model: 1030 # XM430-W210
  torque_constant: 1.78    # N*m/A (Section 2.2.3)
  supply_voltage: 14 V
  current_limit: 3.2 A
  rate: 31 Hz
  shutdown_torque: hold
  position_p_gain: 800     # control-table defaults of the XM430 (e-manual)
  position_i_gain: 0
  position_d_gain: 0
  # theta_j = direction * (ticks - zero) * 2 pi / 4096 (docs/hardware.md); measure zero with the chain straight
  pitch_zero: [2048, 2048, 2048, 2048, 2048, 2048, 2048, 2048, 2048, 2048]
  pitch_direction: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
  yaw_zero: [2048, 2048, 2048, 2048, 2048, 2048, 2048, 2048, 2048]
  yaw_direction: [1, 1, 1, 1, 1, 1, 1, 1, 1]
  active_wheel_direction: 1
  yaw_limit: 20 deg
  velocity_limit: 4 rad/s
  min_firmware: 38
  fast_sync_read: true     # used only when every servo's firmware has it (v45 on)
  bus_watchdog: 100 ms     # addr 98: servos stop when the host is silent this long
  latency_timer: 1 ms      # FTDI latency timer of the U2D2 (udev rule in docs/hardware.md)
  retry_budget: 12 ms
  lost_after: 500 ms
  silent_after: 250 ms     # one servo unanswered this long (8 cycles at 31 Hz): servo_silent, the trial ends
  reopen_period: 500 ms
  housekeeping_period: 1 s
  torque_on_start: true
  command_timeout: 100 ms  # ~3 bus cycles: past it a joint holds its present angle (docs/safety.md)
sensors:
  port: /dev/ttyACM0
  baud: 115200
  rate: 23 Hz
  fsr:
    v_ref: 3.3 V
    r_m: 10 kohm
    max_force: 20 N
  late_after: 100 ms
  stale_after: 500 ms
  reopen_period: 500 ms
network:                 # the robot path's ROS graph is private (docs/safety.md, Network)
  domain_id: 57            # ROS_DOMAIN_ID for --hardware real; never 0, everyone's default
  discovery: localhost     # localhost | subnet | peers
  peers: []                # hosts for ROS_STATIC_PEERS when discovery is peers (e.g. the operator's laptop)
