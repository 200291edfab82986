# What the controller node is doing, published every tick.

uint8 STATE_WAITING=0          # no sensor data yet, or not started
uint8 STATE_RUNNING=1          # computing and publishing goals
uint8 STATE_HOLDING=2          # sensor data too old: holding the last safe goals (reason says which)
uint8 STATE_FINISHED=3         # the controller has nothing more to do (propagation finished)
uint8 STATE_FAULT=4            # the controller raised an error: holding, reason says why

std_msgs/Header header
string controller              # registered name, e.g. "P+HC"
uint8 state                    # STATE_*
string reason                  # human-readable reason for the state; empty when running
float64 elapsed                # s since the controller started (node clock)
uint32 tick                    # number of ticks computed
float64 compute_time           # s, wall time the last update() took
float64 motor_state_age        # s, age of the newest motor states when the tick ran
float64 contact_age            # s, age of the newest contact forces
float64 imu_age                # s, age of the newest IMU sample
diagnostic_msgs/KeyValue[] values   # controller-specific figures (e.g. period index n)
