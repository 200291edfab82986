# The MuJoCo physics twin (snake_hw.twin). Every number cites its source or says "chosen"; the table in
# docs/twin.md gives each one's value, unit, source and the test that checks it. Plain numbers are SI.
sim:
  timestep: 2 ms                # physics step, 5 per 10 ms control period: the S2.2 climb converges at 2 ms and below (docs/twin.md, "Step")
  solver_iterations: 30
  seed: 0
  tracking_rate: 60 Hz          # ArUco cameras (S2.4)
  lockstep_timeout: 1 s         # wall time the node waits for the controller per period
  startup_timeout: 20 s         # wall time the node waits for the first controller status
  servo:                        # XM430-W350-R at the 14 V supply of S1.1 (e-manual specification table)
    stall_torque: 4.6 N*m       # 4.1 N*m at 12 V, 4.8 N*m at 14.8 V, linear in V: 4.6 at 14 V
    no_load_speed: 53.9 rpm     # 46 rpm at 12 V, 57 rpm at 14.8 V, linear in V: 53.9 at 14 V
    pwm_limit: 885              # PWM Limit (addr 36) default
    encoder_ticks: 4096
    current_step: 2.69 mA
    velocity_step: 0.229 rpm
    armature: 0.005             # kg*m^2, rotor inertia through the 353.5:1 gears (order of magnitude, chosen)
    damping: 0.05               # N*m*s/rad viscous gear loss (chosen; range below)
    friction: 0.03 N*m          # Coulomb gear friction (XM430-W350 model of mujoco_menagerie robotis_op3; range below)
    overload_fraction: 0.99887  # 884/885: the drive at its PWM limit (e-manual: load exceeding maximum output)
    overload_time: 3 s          # "a few seconds" at the limit (ROBOTIS, DynamixelSDK issue 285); range below
    temperature: 30
    active_wheel_torque: 2.9 N*m  # XM430-W210: 2.5 N*m at 12 V, 3.0 N*m at 14.8 V
    active_wheel_gain: 2.0        # N*m*s/rad velocity loop (S1.2: 0.72 rad/s goals)
    active_wheel_armature: 0.003  # kg*m^2, W210 rotor through its 212.6:1 gears
  contact:
    solref_timeconst: 10 ms
    solref_dampratio: 1.0
    solimp: [0.95, 0.99, 0.001]
    margin: 0 mm
    cone: elliptic              # with impratio 5: creep below mu*N 0.015 mm/s (test_twin_static_friction)
    impratio: 3.0               # 10 chatters at the 5 ms step; creep falls as 1/impratio (docs/twin.md)
    noslip_iterations: 0
    tail_wheel: true
    active_wheel_friction: 1.0    # rubber tyre on the rubber sheet (not in the paper; docs/twin.md)
  placement:
    wheel8_x: 20 mm             # wheel 8 on the main bump's rear slope (S2.2, Fig. 6(a))
    jitter: 2 mm
    drop: 1 mm
    behind_bump_gap: 60 mm      # 'behind_bump': head wheel centre this far behind the bump (S2.2 climb)
  timing:                       # reading -> command -> actuation (docs/twin.md, "Timing")
    bus_read: 4 ms              # Fast Sync Read of 19 servos at 1 Mbps + the 1 ms FTDI latency timer
    bus_write: 1 ms             # Sync Write of 10 goals at 1 Mbps, after the read in the same 31 Hz cycle
    bridge_latency: 20 ms       # mid-sweep to line end: half the firmware's 12 ms sampling + 15 ms line at 115200 baud
    ros_hop: 1 ms               # one DDS hop on this machine (bench: sensor->command median 7 ms, p99 12 ms)
    ros_hop_jitter: 0.5 ms
  fsr:
    threshold: 0.2 N            # FSR 400 series data sheet: actuation force ~0.2 N min
  noise:
    fsr_voltage: 1 mV
    fsr_voltage_step: 1 mV
    imu_pitch: 0.1 deg
  # Plausible ranges (SI, LO:HI) of the numbers the paper and the data sheets do not give, for
  # `snake campaign --vary KEY` (contract 5). Sources in docs/twin.md ("Every physics number").
  vary:
    sim.servo.damping: "0.01:0.2"           # N*m*s/rad: gear viscous loss of small servos; limp body conforms (S2.2)
    sim.servo.friction: "0.0:0.15"          # N*m: up to one link's own gravity moment, which S2.2's limp conforming overcomes
    sim.servo.armature: "0.002:0.02"        # kg*m^2: coreless rotor 2e-8..1.6e-7 kg*m^2 times 353.5^2
    sim.servo.overload_time: "1.0:5.0"      # s: "a few seconds" (ROBOTIS)
    sim.timing.bridge_latency: "0.015:0.03" # s: line time alone to line time + a full ADC sweep
    sim.fsr.threshold: "0.1:0.2"            # N: older FSR 400 data sheets say 0.1 N
    sim.placement.wheel8_x: "0.0:0.04"      # m: wheel 8 on the rear slope (Fig. 6(a))
    sim.contact.active_wheel_friction: "0.8:1.2"  # rubber on rubber
    terrain.plate.start: "0.60:0.70"        # m: the plate's front edge; it leans on the downhill
    terrain.plate.thickness: "0.003:0.01"   # m: acrylic sheet
