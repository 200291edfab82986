# The MuJoCo physics twin (snake_hw.twin). The paper and the e-manual do not give these numbers; each is
# chosen and explained in docs/twin.md. Plain numbers are SI.
sim:
  timestep: 5 ms                # physics step: 2 per 10 ms control period (in-process bench goal >= 100x)
  solver_iterations: 30
  seed: 0
  tracking_rate: 60 Hz          # ArUco cameras (S2.4)
  lockstep_timeout: 1 s         # wall time the node waits for the controller per period
  startup_timeout: 20 s         # wall time the node waits for the first controller status
  servo:                        # XM430-W350-R at 14 V (e-manual), S1.1
    stall_torque: 4.6 N*m       # 4.1 N*m at 12 V, 4.8 N*m at 14.8 V
    no_load_speed: 54 rpm       # 46 rpm at 12 V, 57 rpm at 14.8 V
    pwm_limit: 885
    encoder_ticks: 4096
    current_step: 2.69 mA
    velocity_step: 0.229 rpm
    armature: 0.005             # kg*m^2, rotor inertia through the 353.5:1 gears
    damping: 0.05               # N*m*s/rad gear-train loss, torque on or off
    friction: 0.02 N*m          # Coulomb gear-train friction, torque on or off
    overload_fraction: 0.98
    overload_time: 1.5 s
    temperature: 30
    active_wheel_torque: 2.9 N*m  # XM430-W210: 2.5 N*m at 12 V, 3.0 N*m at 14.8 V
    active_wheel_gain: 2.0        # N*m*s/rad velocity loop (S1.2: 0.72 rad/s goals)
    active_wheel_armature: 0.003  # kg*m^2, W210 rotor through its 212.6:1 gears
  contact:
    solref_timeconst: 10 ms
    solref_dampratio: 1.0
    solimp: [0.95, 0.99, 0.001]
    margin: 0 mm
    impratio: 1.0
    tail_wheel: true
    active_wheel_friction: 1.0    # rubber tyre on the rubber sheet (not in the paper; docs/twin.md)
  placement:
    wheel8_x: 20 mm             # wheel 8 on the main bump's rear slope (S2.2, Fig. 6(a))
    jitter: 2 mm
    drop: 1 mm
    behind_bump_gap: 60 mm      # 'behind_bump': head wheel centre this far behind the bump (S2.2 climb)
  noise:
    fsr_voltage: 1 mV
    fsr_voltage_step: 1 mV
    imu_pitch: 0.1 deg
