# The Dynamixel bus (S1.1) and the Arduino FSR/IMU board (Section 2.1, S1.4).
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
sensors:
  port: /dev/ttyACM0
  baud: 115200
  rate: 23 Hz
  fsr:
    v_ref: 3.3 V
    r_m: 10 kohm
    max_force: 20 N
