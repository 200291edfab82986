# End rules of a trial (S2.3) and the start sequence (S2.2).
trial:
  max_duration: 180 s
  stuck_time: 15 s
  stuck_distance: 5 mm
  periodic_cycles: 2
  stall_wait: 10 s
  settle_time: 3 s
  safe_state: hold          # at the end: hold the last goals (the robot stays on the bump) or torque off
  liveness_timeout: 2 s
  status_rate: 10 Hz
  # The pre-trial climb with the active wheel (S2.2)
  climb_pitch: 30 deg
  climb_contact_force: 0.3 N
  climb_last_wheel: 8       # third wheel from the tail
  climb_timeout: 300 s
  climb_stall_time: 30 s    # no propagation for this long: the climb is stuck (chosen, 5-300 s)
