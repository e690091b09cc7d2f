# Outcome of one nav_msgs/Path received on the node's ~/path topic, published on ~/path_status
# after every Path, whether or not a trajectory was published (like MoveIt's
# compute_cartesian_path fraction). Units: metres, radians, seconds.

# stamp: when the path was received; frame_id: the Path's frame.
std_msgs/Header header
# Poses in the Path.
uint32 poses
# Poses solved within tolerance before the first that was not (= poses when all were).
uint32 solved
# solved / poses (0 for a refused or empty Path).
float64 fraction
# True when a JointTrajectory was published on ~/joint_trajectory for this Path.
bool published
# Index of the first pose not solved within tolerance; -1 when every pose was.
int32 first_failed_index
# Largest position [m] and orientation [rad] error over the poses that were solved.
float64 max_position_error
float64 max_orientation_error
# Wall-clock time spent solving the Path [s].
float64 solve_time
# What happened, or why the Path was refused.
string message
