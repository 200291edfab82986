# Progress and outcome of a trial, published by the trial supervisor.

uint8 PHASE_IDLE=0
uint8 PHASE_CLIMBING=1         # pre-trial climb with the active wheel (S2.2)
uint8 PHASE_SETTLING=2         # torques off, body settling onto the terrain
uint8 PHASE_RUNNING=3          # the vertical bending controller is running
uint8 PHASE_ENDED=4

std_msgs/Header header
string trial_id
string controller
string case_name               # "i" .. "v"
uint8 phase                    # PHASE_*
string outcome                 # "", "success", "failure" or "aborted"
string reason                  # which end rule fired, or why the trial was aborted
float64 elapsed                # s since the controller started (node clock)
float64 distance               # m, forward travel of the head wheel since the start
uint32 stalls                  # motor stalls (overload trips) so far
