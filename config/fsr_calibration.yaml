# FSR calibration (S1.5): ln F = k ln R + ln g + b with F in N, R in ohm; FSR 2k-1 is the left and
# FSR 2k the right sensor of wheel k. These are example constants of the shape S1.5 produces
# (F roughly 1e4 ohm N / R); replace them with your own by running `snake calibrate fsr`.
fsr_calibration:
  date: example
  sensors:
    - {k: -0.918, b: 6.1715}   # FSR 1, wheel 1 left
    - {k: -0.9761, b: 6.6987}   # FSR 2, wheel 1 right
    - {k: -1.0475, b: 7.2604}   # FSR 3, wheel 2 left
    - {k: -1.0527, b: 7.5275}   # FSR 4, wheel 2 right
    - {k: -0.9041, b: 6.07}   # FSR 5, wheel 3 left
    - {k: -0.8815, b: 5.7984}   # FSR 6, wheel 3 right
    - {k: -0.9203, b: 6.2101}   # FSR 7, wheel 4 left
    - {k: -1.0092, b: 7.1162}   # FSR 8, wheel 4 right
    - {k: -0.9384, b: 6.4386}   # FSR 9, wheel 5 left
    - {k: -1.1135, b: 7.905}   # FSR 10, wheel 5 right
    - {k: -0.9432, b: 6.4429}   # FSR 11, wheel 6 left
    - {k: -0.9785, b: 6.702}   # FSR 12, wheel 6 right
    - {k: -1.0542, b: 7.358}   # FSR 13, wheel 7 left
    - {k: -1.0327, b: 7.2377}   # FSR 14, wheel 7 right
    - {k: -0.9117, b: 5.9649}   # FSR 15, wheel 8 left
    - {k: -1.0592, b: 7.4071}   # FSR 16, wheel 8 right
    - {k: -0.883, b: 5.8583}   # FSR 17, wheel 9 left
    - {k: -0.9644, b: 6.4986}   # FSR 18, wheel 9 right
    - {k: -0.9035, b: 6.1267}   # FSR 19, wheel 10 left
    - {k: -0.9046, b: 6.119}   # FSR 20, wheel 10 right
