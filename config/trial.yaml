# End rules of a trial (S2.3) and the start sequence (S2.2).
trial:
  max_duration: 180 s
  stuck_time: 15 s
  stuck_distance: 5 mm
  periodic_cycles: 2
  flip_pitch: 80 deg
  self_collision_angle: 100 deg
  stall_wait: 10 s
  settle_time: 3 s
