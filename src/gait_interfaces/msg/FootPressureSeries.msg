# The whole foot-pressure series of ONE completed run of an ExecuteGait trial, published once
# per run on <ns>/foot_pressure_series by gait_sim_node (reliable). The stability monitor judges
# the run from this message alone; the per-sample /foot_pressure stream is only for viewers and
# bags and may be decimated or switched off.
#
# Trial boundaries: the message with last_in_trial == true closes the trial `trial_id` (the
# monitor then publishes the trial verdict over runs 0 .. runs_in_trial - 1). Normally that is
# the series of the trial's last run. A trial that ends early (cancelled, simulator error, node
# shutdown) is closed by one extra message with repetition == -1, last_in_trial == true,
# runs_in_trial = the runs completed, and empty sample arrays. A run interrupted by a cancel
# has no outcome and no series.
std_msgs/Header header              # stamp: simulated time [s] of the run's last control sample
                                    # (the trial close: of the last completed run's)
string trial_id                     # the ExecuteGait trial (never "")
int32 repetition                    # 0-based run index; -1 = trial close without a run
uint32 runs_in_trial                # runs of the trial (the goal's repetitions; in a close
                                    # message: the runs completed)
bool last_in_trial                  # true on the trial's last message

builtin_interfaces/Time run_start   # simulated time [s] at the run's start
# Per sample, all arrays of the same length N. gait_sim_node sends exactly the executed
# candidate samples (phase == PHASE_CANDIDATE), N = n_cycles * samples per cycle unless the
# run fell; the monitor judges the samples with phase == PHASE_CANDIDATE.
float64[] stamps                    # s since run_start, increasing (sample k's /foot_pressure
                                    # stamp is run_start + stamps[k])
uint8[] phase                       # PHASE_* below
uint8 PHASE_IDLE=0
uint8 PHASE_BLEND_IN=1
uint8 PHASE_CANDIDATE=2             # the executed candidate cycles (the ones judged)
uint8 PHASE_BLEND_OUT=3
float64[] left_front                # newtons
float64[] left_back                 # newtons
float64[] right_front               # newtons
float64[] right_back                # newtons

bool fell                           # the run was aborted because the robot fell
float64 fall_time                   # s since run_start when it fell; NaN if it did not
string fall_reason                  # why it fell ("" if it did not)
uint32 n_cycles                     # candidate cycles executed completely (Eq. 2's n)
