# Smallest unrejectable force (SUF) over a trajectory.
std_msgs/Header header
string trajectory_id
string frame                    # robot frame where the disturbance is applied
float64[] time                  # [s] mesh-point times from trajectory start
float64[] suf                   # [N] the paper's SUF per mesh point (one linear response: a lower bound)
float64[] suf_exact             # [N] the exact SUF per mesh point (largest ball of forces resisted; empty: not computed)
string[] binding                # binding constraint per mesh point (e.g. "friction RH face 2", "torque LF_KFE")
float64 suf_min                 # [N]
float64 suf_mean                # [N]
float64 suf_exact_min           # [N] NaN if not computed
float64 suf_exact_mean          # [N]
