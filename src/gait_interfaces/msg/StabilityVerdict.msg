# Stability of one run (repetition >= 0) or of a whole trial (repetition == -1).
std_msgs/Header header
string trial_id
int32 repetition           # 0-based run index; -1 = verdict over all runs of the trial
bool fell                  # the robot fell in this run (any run, for a trial verdict)
float64[4] regularity      # regularity ratio per sensor: LF, LB, RF, RB (Eq. 2, dimensionless)
float64 min_regularity     # smallest of the four (over all runs for a trial verdict)
float64 threshold          # g: a run is unstable when min_regularity < threshold
bool stable
string reason              # human-readable why (fall cause, weakest sensor, ...)
uint32 runs                # trial verdict: number of runs judged
uint32 falls               # trial verdict: number of runs that fell
