# Normal force on the four sole pressure sensors of the HOAP-2 (two under each foot).
# Stamped with simulation time; published on /foot_pressure with sensor-data QoS, every k-th
# control sample (the simulator's publish_rate), for live viewers and bags. No verdict depends
# on this stream: each run's whole series, with the run and trial boundaries, is one
# FootPressureSeries message on /foot_pressure_series.
std_msgs/Header header
string trial_id            # the ExecuteGait trial this sample belongs to ("" when idle)
uint32 repetition          # 0-based run index within the trial
uint8 phase                # PHASE_* below: which part of the run this sample is in
uint8 PHASE_IDLE=0
uint8 PHASE_BLEND_IN=1     # walking into the candidate from the initial gait
uint8 PHASE_CANDIDATE=2    # the five executed candidate cycles (the ones judged)
uint8 PHASE_BLEND_OUT=3    # blending back to standing still
# Former run/trial markers, kept so that older bags and subscribers still decode; gait_sim_node
# no longer sets them (always false): FootPressureSeries carries the boundaries.
bool run_end
bool fell
float64 left_front         # newtons
float64 left_back          # newtons
float64 right_front        # newtons
float64 right_back         # newtons
