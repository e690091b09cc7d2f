"""pso_ik_ros: PSO inverse kinematics for redundant arms.

The ROS-free solver is pso_ik_ros.core; the node is pso_ik_ros.node, which only wires the roles
of pso_ik_ros.robot_source (the robot and its collision model), robot_state (where the arm is),
world (the world objects), path_pipeline (Paths: plan, time, execute), planning (the planning
service and action), execution (FollowJointTrajectory) and serving (the snapshot in force)."""
