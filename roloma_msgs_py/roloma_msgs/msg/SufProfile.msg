# Smallest unrejectable force (SUF) over a trajectory.
std_msgs/Header header
string trajectory_id
string frame                    # robot frame where the disturbance is applied
float64[] time                  # [s] mesh-point times from trajectory start
float64[] suf                   # [N] SUF magnitude per mesh point
string[] binding                # binding constraint per mesh point (e.g. "friction RH face 2", "torque LF_KFE")
float64 suf_min                 # [N]
float64 suf_mean                # [N]
