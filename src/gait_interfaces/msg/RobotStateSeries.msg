# The per-sample streams of ONE completed run of an ExecuteGait trial in one message: every
# sample that gait_sim_node's <ns>/joint_states, <ns>/foot_pressure or /tf stream would carry,
# published once per run on <ns>/robot_state_series (reliable, volatile, keep last 100, as
# foot_pressure_series), right before the run's FootPressureSeries.
#
# Why: rclpy's cost is per message (~300 messages per run per stream at 25 Hz). The run
# recorder bags <ns>/joint_states, <ns>/foot_pressure and /tf from this message (complete,
# unlike a best-effort stream), so the live streams need to flow only while a viewer
# subscribes to them. No verdict depends on it (the monitor judges from foot_pressure_series).
#
# Samples k = 0 .. N-1 are the control samples any of the streams is decimated to, in order, up
# to and including a fall: sample k belongs on /joint_states when joint_states_every > 0 and
# index[k] % joint_states_every == 0, on /foot_pressure and on /tf likewise.
std_msgs/Header header              # stamp: simulated time [s] of the run's last sample
string trial_id                     # the ExecuteGait trial (never "")
uint32 repetition                   # 0-based run index within the trial
builtin_interfaces/Time run_start   # simulated time [s] at the run's start
uint32 joint_states_every           # control samples between two /joint_states samples (0 = none)
uint32 foot_pressure_every          # control samples between two /foot_pressure samples (0 = none)
uint32 tf_every                     # control samples between two poses on /tf (0 = none)

uint32[] index                      # N: 0-based control sample index within the run
float64[] stamps                    # N: s since run_start (sample k's stream stamp is
                                    # run_start + stamps[k])
uint8[] phase                       # N: FootPressure.PHASE_*
string[] name                       # J joint names (all 25 HOAP-2 joints, /joint_states' order)
float64[] position                  # N*J, row-major (sample k, joint j at k*J + j) [rad]
float64[] velocity                  # N*J [rad/s]
float64[] effort                    # N*J actuator force [N m]
float64[] left_front                # N, newtons
float64[] left_back                 # N, newtons
float64[] right_front               # N, newtons
float64[] right_back                # N, newtons
# The robot's poses on /tf (tf_every > 0): F transforms per pose, as in the live TFMessage.
string[] tf_parent                  # F: header.frame_id of transform f ("world", then each link's parent)
string[] tf_child                   # F: child_frame_id of transform f (the root, then each link)
float64[] tf_transforms             # M*F*7 for the M samples on the /tf grid, in sample order:
                                    # x y z [m], qx qy qz qw per transform (at m*F*7 + f*7)
