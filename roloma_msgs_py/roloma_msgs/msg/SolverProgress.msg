# Progress of a running solve (one message per solver iteration, throttled).
std_msgs/Header header
string task
string objective
int32 iteration
float64 objective_value
float64 constraint_violation    # max |g| infeasibility (inf_pr)
float64 dual_infeasibility      # inf_du
float64 elapsed_s
string status                   # "running", "solved", "failed: <reason>"
