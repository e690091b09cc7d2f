# A world obstacle for the pso_ik node's ~/collision_objects topic. Units: metres.
#
# The fields mirror moveit_msgs/CollisionObject (header, id, primitives, primitive_poses,
# operation, and the ADD / REMOVE constants) so that a MoveIt client moves over by changing the
# type. Each object becomes one collision element of the node's model, named "object '<id>'",
# checked against every moving link of the robot (never against the robot's base, nor against
# another object). Objects persist until they are removed; the node restarts with none.
# A message the node cannot use is refused whole, with an error in the log that names the
# field, and changes nothing.

# frame_id: the robot's base frame (the node's robot.base_frame) or empty (the same); any other
# frame is refused (no TF lookup). stamp: not used.
std_msgs/Header header
# The object's name. ADD with an id that exists replaces that object (as MoveIt does); REMOVE
# with an empty id removes every object. ADD needs a non-empty id.
string id
# The object's shapes, each centred at its pose (SolidPrimitive's convention), dimensions [m]
# finite and > 0:
# - SolidPrimitive.SPHERE: [radius];
# - SolidPrimitive.BOX: [x, y, z], the side lengths;
# - SolidPrimitive.CYLINDER: [height, radius] (CYLINDER_HEIGHT, CYLINDER_RADIUS), along z;
# - CAPSULE (below): [length, radius], the segment between the two caps' centres along z
#   (length >= 0; 0 is a sphere).
# Others (CONE, PRISM) are refused by name. The node covers each shape with capsules, which
# contain it: a box by capsules along its longest side, a cylinder by the capsule of the same
# axis and radius (which reaches one radius beyond each flat end).
shape_msgs/SolidPrimitive[] primitives
# One pose per primitive, in header.frame_id [m]; z is a cylinder's and a capsule's axis.
# Unit quaternions (within the node's quaternion_norm_tolerance, then normalised); a zero one,
# NaN or inf is refused.
geometry_msgs/Pose[] primitive_poses

# SolidPrimitive.type of a capsule, which shape_msgs does not have (its types are 1 .. 5).
uint8 CAPSULE=10
# Indices into SolidPrimitive.dimensions of a CAPSULE.
uint8 CAPSULE_LENGTH=0
uint8 CAPSULE_RADIUS=1

# What to do with the object. moveit_msgs declares operation as a byte; this is a uint8 of the
# same values, because the ros2 CLI cannot set a byte field from YAML (`operation: 1` becomes
# bytes(1), a zero byte: ADD). APPEND and MOVE are not supported: other values are refused.
uint8 ADD=0
uint8 REMOVE=1
uint8 operation
