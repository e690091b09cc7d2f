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
# Largest position [m] and orientation [rad] error over the poses that were solved (with a
# tolerance: the distance outside its region).
float64 max_position_error
float64 max_orientation_error
# The region about every pose the Path was planned with (PoseTolerance.msg): the request's
# tolerance, or for the ~/path topic the path_tolerance.* parameters; all zeros: fixed poses.
PoseTolerance tolerance
# With a non-zero tolerance: the tool pose reached at each pose solved, by the node's FK, in the
# robot's base frame: where in the region each point is (e.g. the spin chosen about the tool's z
# axis). Empty for the fixed poses (they are the Path's own): a long Path's status stays small.
geometry_msgs/Pose[] reached
# Wall-clock time spent solving the Path [s].
float64 solve_time
# What happened, or why the Path was refused.
string message
# Where the trajectory starts: "seed", "seed_state", "joint_states", "last trajectory" or
# "mid-range" (see SolveIK's seed_source).
string seed_source
# The approach segment from the start state to the first pose's solution, prepended when they
# are more than start_tolerance apart: its largest joint move [rad] and its duration [s]; both
# 0 when there is none.
float64 approach_max_joint_move
float64 approach_duration
# Execution through the controller (execute true): whether the trajectory was sent and the
# controller finished; the controller's FollowJointTrajectory error_code (0 SUCCESSFUL, -1
# INVALID_GOAL, -2 INVALID_JOINTS, -3 OLD_HEADER_TIMESTAMP, -4 PATH_TOLERANCE_VIOLATED, -5
# GOAL_TOLERANCE_VIOLATED) and error_string, or why it was not executed.
bool executed
int32 execution_error_code
string execution_message
