# The controller node (Section 2.2) and the parameters of the eight controllers (Eq. 1-5, Fig. 5).
# Names are the registered entry points (`snake controllers` lists them); P+HC-τ is registered as
# "P+HC-tau" so it can be typed on a command line. Values are the paper's; units convert to SI on load.
controllers:
  rate: 100 Hz
  stale_after: 0.25 s
  default: P+HC
  params:
    P:                          # Section 2.2.1, Eq. 1-2
      period: 8 s               # T
    P+HC:                       # Section 2.2.2, Eq. 1 and 3
      period: 8 s
      gain: 0.4 rad/(s*N)       # k_1
      target_force: 0.25 N      # F-bar
      max_force_error: 0.25 N   # Delta F_max
      snapshot: goal            # theta(nT) of Eq. 1 from the commanded shape ("measured": from the readings)
    P+HC-tau:                   # Section 2.2.3, Eq. 4; tau = k_tau I with k_tau = motors.torque_constant
      head_current: 0.016 A     # |I_head|
      head_direction: down      # I_1 = -|I_head|: positive current lifts the head (docs/controllers.md)
      kp: -0.53 A/rad           # K_P
      duration: 72 s            # status only: nine periods of 8 s
    P+BC(A):                    # Section 2.2.4, Fig. 5: medium conformation
      step: 0.2 mm              # Delta s per control cycle
      cycle: 0.01 s
      delta_scp: 0.1 mm         # Delta_SCP
      max_bend: 60 deg          # rule 2A
      bend_factor: 3            # rule 2A moves by 3 Delta_SCP
      contact_threshold: 0 N    # FSR as an on-off switch: contact when F > 0
    P+BC(B):                    # small conformation
      step: 0.2 mm
      cycle: 0.01 s
      delta_scp: 0.035 mm
      max_bend: 60 deg
      bend_factor: 3
      contact_threshold: 0 N
    P+BC(C):                    # large conformation
      step: 0.2 mm
      cycle: 0.01 s
      delta_scp: 0.3 mm
      max_bend: 60 deg
      bend_factor: 3
      contact_threshold: 0 N
    P+HC+AP(A):                 # Section 2.2.5, Eq. 1, 3 and 5: small active pushing
      period: 8 s
      gain: 0.4 rad/(s*N)
      target_force: 0.25 N
      max_force_error: 0.25 N
      alpha: 0.08 1/(N^2*m)
      n_a: 0
      n_p: 2
      sigma: 0.013 rad/s
      gravity_pitch: link_j     # cos(phi_j) (link j carries F_{j+1} and G_j); "paper_j+1" = printed form
    P+HC+AP(B):                 # large active pushing
      period: 8 s
      gain: 0.4 rad/(s*N)
      target_force: 0.25 N
      max_force_error: 0.25 N
      alpha: 0.08 1/(N^2*m)
      n_a: 0
      n_p: 2
      sigma: 0.039 rad/s
      gravity_pitch: link_j
