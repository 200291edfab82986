# The MuJoCo physics twin. Numbers the paper does not give are chosen and explained in docs/twin.md.
sim:
  timestep: 1 ms
  seed: 0
  tracking_rate: 60 Hz
