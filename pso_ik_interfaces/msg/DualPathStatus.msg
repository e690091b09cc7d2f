# Outcome of a two-tip path (PlanDualPath.srv, PlanDualPath.action). Units: metres, radians,
# seconds.

# Points of the path (waypoints of the object path, or poses of each tip's Path).
uint32 poses
# Points solved before the first that was not (= poses when all were); solved / poses.
uint32 solved
float64 fraction
# Index of the first point not solved; -1 when every point was.
int32 first_failed_index
# Largest pose error of any tip at the solved points: position [m], orientation [rad].
float64 max_position_error
float64 max_orientation_error
# Largest error of the relative pose between the two tips (tip 1 in tip 0's frame against the
# grasps' or the Paths' own), at the points and between them (the joint-linear motion sampled at
# most max_joint_step apart): position [m], orientation [rad].
float64 max_relative_position_error
float64 max_relative_orientation_error
# Largest joint change between consecutive points [rad].
float64 max_joint_step
# Smallest clearance along the path [m], points and samples between them; inf without a model.
float64 clearance
# Wall-clock planning time and the trajectory's duration [s].
float64 solve_time
float64 duration
# Where the trajectory starts (see SolveIK's seed_source).
string seed_source
# What happened, or why the request was refused.
string message
