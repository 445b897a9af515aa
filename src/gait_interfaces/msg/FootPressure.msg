# Normal force on the four sole pressure sensors of the HOAP-2 (two under each foot).
# Stamped with simulation time; published on /foot_pressure at the simulator's rate.
std_msgs/Header header
string trial_id            # the ExecuteGait trial this sample belongs to ("" when idle)
uint32 repetition          # 0-based run index within the trial
uint8 phase                # PHASE_* below: which part of the run this sample is in
uint8 PHASE_IDLE=0
uint8 PHASE_BLEND_IN=1     # walking into the candidate from the initial gait
uint8 PHASE_CANDIDATE=2    # the five executed candidate cycles (the ones judged)
uint8 PHASE_BLEND_OUT=3    # blending back to standing still
# Run/trial boundaries, so the stability monitor needs nothing but this topic:
bool run_end               # true on the last sample of every run (repetition = that run)
bool fell                  # true on the last sample of a run that fell (the run was aborted)
# A sample with phase == PHASE_IDLE and run_end == true closes the trial `trial_id`;
# its `repetition` then holds the number of runs the trial had.
float64 left_front         # newtons
float64 left_back          # newtons
float64 right_front        # newtons
float64 right_back         # newtons
