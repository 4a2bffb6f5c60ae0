# A complete planned trajectory (the .npz file format of roloma_planner.trajectory as a message),
# so a recording alone suffices to re-analyse what was planned. Arrays are row-major.
std_msgs/Header header
string trajectory_id
string task
float64[] t                     # (M) [s]
float64[] q                     # (M x 25) Pinocchio configuration (base xyz, quaternion xyzw, joints)
float64[] v                     # (M x 24) Pinocchio velocity (base-frame twist, joint rates)
float64[] tau                   # (N x 18) [N m]
float64[] lam                   # (N x 4 x 3) world-frame foot forces [N], feet LF LH RF RH
bool[] stance                   # (N x 4)
string meta_json                # task parameters, rate, friction, solver statistics, ...
