"""pso_ik_ros: PSO inverse kinematics for redundant arms.

The ROS-free solver is pso_ik_ros.core; the node is pso_ik_ros.node."""
