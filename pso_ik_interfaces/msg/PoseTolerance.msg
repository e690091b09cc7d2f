# A semi-constrained goal: the region of tool poses about a target, in the target's frame, that
# all count as the target (TRAC-IK's per-axis bounds, plus a cone). Units: metres, radians.
# All zeros (the default): the fixed pose, exactly as without a tolerance. A NaN or negative
# value, a cone over pi, a cone together with rotation bounds, or a region that fixes nothing
# (every position axis and the whole orientation free) is refused by name.

# Half-widths [m] of a box along the target frame's x, y, z axes: 0 fixed, .inf free.
geometry_msgs/Vector3 position
# Bounds [rad] on each component of the rotation vector of R_target^T R_tool (the tool's
# rotation relative to the target, in the target's frame): 0 fixed, pi (or more) free; e.g.
# {x: 0, y: 0, z: pi} leaves the spin about the tool's z axis free.
geometry_msgs/Vector3 rotation
# Instead of rotation: the tool's z axis within this half-angle [rad] of the target's z axis,
# with any spin about it; in [0, pi]; 0: no cone.
float64 cone
