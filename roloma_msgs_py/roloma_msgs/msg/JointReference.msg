# One 400 Hz reference sample for the joint controller (roloma_sim).
# Units: rad, rad/s, N m. Arrays are indexed like `name`.
std_msgs/Header header          # stamp = time at which the reference applies
string[] name                   # joint names (the 18 actuated joints)
float64[] position              # q_ref [rad]
float64[] velocity              # v_ref [rad/s]
float64[] effort                # tau_ff [N m]
uint32 index                    # sample index within the trajectory
uint32 count                    # number of samples in the trajectory
string trajectory_id            # which planned trajectory this sample belongs to
