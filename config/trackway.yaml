# The trackway (S2.1, Fig. 6) and the five cases (Section 2.3). x points forward along the trackway,
# z up; the origin is on the ground at the main bump's rear edge.
terrain:
  main_bump:
    length: 0.49 m
    height: 0.12 m
  extra_bump:
    length: 0.25 m
    height: 0.13 m
    gap: 0.29 m
  plate:
    length: 0.3 m
    thickness: 6 mm
    start: 0.63 m               # front edge on the ground; the plate leans back on the downhill (docs/twin.md)
  ground_start: -1.5 m
  ground_end: 2.5 m
cases:
  i:
    description: no backward load
    backward_load: 0 N
  ii:
    description: small backward load (150 g)
    backward_load: 1.5 N
  iii:
    description: large backward load (300 g)
    backward_load: 2.9 N
  iv:
    description: imperfect initial shape (plate removed after the shape is recorded)
    plate: true
  v:
    description: unknown bump in front
    extra_bump: true
