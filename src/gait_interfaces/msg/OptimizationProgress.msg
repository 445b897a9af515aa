# One optimiser iteration, published on /optimization_progress and recorded to the bag.
std_msgs/Header header
string run_name
string method
uint32 iteration
uint32 evaluations         # stability evaluations (ExecuteGait trials) so far
float64 similarity         # Eq. 4 of the current (accepted) gait, 0 = initial, 1 = human
float64 candidate_similarity  # Eq. 4 of the candidate judged last
bool candidate_stable
string[] joint_groups
float64[] alpha            # change factor per joint group, [0, 1]
float64[] delta_alpha      # current change rate per joint group
