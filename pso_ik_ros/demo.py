"""The main job, end to end over real DDS: start the node with a robot, call ~/solve_ik once,
send the paper's square as a nav_msgs/Path, print what came back on ~/joint_trajectory, then
put a ball on the arm's forearm and solve the home pose again with and without avoidance.

    python -m pso_ik_ros.demo [--robot sia20d|sda20d|FILE] [--preset default|paper]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso_ik_demo", description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="sia20d", help="built-in robot or params-file path")
    parser.add_argument("--preset", default="default", choices=["default", "paper"])
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="seconds to wait for the path")
    args = parser.parse_args(argv)

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(30 + os.getpid() % 70))
    import rclpy
    from nav_msgs.msg import Path
    from trajectory_msgs.msg import JointTrajectory

    from pso_ik_interfaces.msg import PathStatus
    from pso_ik_interfaces.srv import SolveIK

    from .conversions import matrix_to_pose, path_message
    from .core import load_robot, square_path
    from .core.loading import BUILTIN_ROBOTS, builtin_config_path
    from .launching import NodeProcess, ros_environment, wait_for

    robot = load_robot(args.robot)
    params_file = builtin_config_path(args.robot) if args.robot in BUILTIN_ROBOTS else args.robot
    log_file = os.path.join(tempfile.gettempdir(), f"pso_ik_demo_{os.getpid()}.log")
    print(f"starting node pso_ik: {robot.name}, {robot.dof} joints, preset {args.preset} "
          f"(ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, discovery on localhost; log {log_file})")
    node_process = NodeProcess(["--params-file", str(params_file),
                                "-p", f"pso.preset:={args.preset}"],
                               env=ros_environment(), log_path=log_file)
    rclpy.init()
    client_node = rclpy.create_node("pso_ik_demo_client")
    received = {}
    client_node.create_subscription(JointTrajectory, "/pso_ik/joint_trajectory",
                                    lambda m: received.setdefault("trajectory", m), 10)
    client_node.create_subscription(PathStatus, "/pso_ik/path_status",
                                    lambda m: received.setdefault("status", m), 10)
    publisher = client_node.create_publisher(Path, "/pso_ik/path", 10)
    client = client_node.create_client(SolveIK, "/pso_ik/solve_ik")

    def spin():
        rclpy.spin_once(client_node, timeout_sec=0.05)

    try:
        if not wait_for(lambda: client.service_is_ready(), 30.0, spin):
            print("node did not come up; its log:\n" + node_process.log(), file=sys.stderr)
            return 1
        home = robot.fk(robot.home if robot.home is not None else robot.mid)
        request = SolveIK.Request(target=matrix_to_pose(home))
        future = client.call_async(request)
        wait_for(future.done, 60.0, spin)
        answer = future.result()
        print(f"\n~/solve_ik of the home pose: success={answer.success}, "
              f"{answer.position_error * 1e3:.2e} mm, {answer.orientation_error:.2e} rad, "
              f"{answer.generations} generations, {answer.solve_time * 1e3:.3f} ms - "
              f"{answer.message}")

        targets = square_path(home)
        wait_for(lambda: publisher.get_subscription_count() > 0, 10.0, spin)
        sent = time.perf_counter()
        publisher.publish(path_message(targets, robot.base_frame))
        print(f"\npublished the paper's square on ~/path: {len(targets)} poses, side 0.25 m, "
              f"orientation held, frame '{robot.base_frame}'")
        wait_for(lambda: "status" in received, args.timeout, spin)
        wait_for(lambda: "trajectory" in received, 2.0, spin)
        elapsed = time.perf_counter() - sent
        status = received.get("status")
        if status is None:
            print("no PathStatus received", file=sys.stderr)
            return 1
        print(f"~/path_status after {elapsed:.2f} s: solved {status.solved}/{status.poses} "
              f"(fraction {status.fraction:.2f}), published={status.published} - {status.message}")
        trajectory = received.get("trajectory")
        if trajectory is None:
            print("no JointTrajectory was published", file=sys.stderr)
            return 1
        summarise(robot, targets, trajectory)
        avoided = ball_on_the_forearm(robot, params_file, client_node, client, spin)
        return 0 if status.fraction == 1.0 and avoided else 1
    finally:
        client_node.destroy_node()
        rclpy.try_shutdown()
        node_process.stop()


def ball_on_the_forearm(robot, params_file, node, client, spin) -> bool:
    """Put a ball on ~/collision_objects where the home solution has its forearm, solve the home
    pose from the home seed again, print what the node did, and remove the ball. True when the
    answer is clear of it by the margin, or the refusal names it."""
    from geometry_msgs.msg import Pose
    from pso_ik_interfaces.msg import CollisionObject
    from pso_ik_interfaces.srv import SolveIK
    from shape_msgs.msg import SolidPrimitive

    from .conversions import matrix_to_pose
    from .core.collision import load_collision_model
    from .launching import wait_for
    model, _ = load_collision_model(robot, params_file)
    if model is None or robot.home is None:
        print("\nno collision model: the collision step is skipped")
        return True
    moving = [e for e in model.elements if e.body >= 1]
    forearm = next((e for e in moving if e.name.endswith("link_u")),    # the Motomans' U link
                   moving[len(moving) // 2])
    capsule = dict(model.world_capsules(robot.home))[forearm.name]
    centre = 0.5 * (capsule.a + capsule.b)
    publisher = node.create_publisher(CollisionObject, "/pso_ik/collision_objects", 10)
    wait_for(lambda: publisher.get_subscription_count() > 0, 10.0, spin)
    ball = CollisionObject(id="ball", operation=CollisionObject.ADD)
    ball.header.frame_id = robot.base_frame
    ball.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.05])]
    ball.primitive_poses = [Pose()]
    ball.primitive_poses[0].position.x, ball.primitive_poses[0].position.y, \
        ball.primitive_poses[0].position.z = (float(v) for v in centre)
    ball.primitive_poses[0].orientation.w = 1.0
    publisher.publish(ball)
    print(f"\nput a ball (r 5 cm) on ~/collision_objects at {np.round(centre, 3).tolist()} m, "
          f"on {forearm.name} of the home configuration")
    time.sleep(0.5)
    request = SolveIK.Request(target=matrix_to_pose(robot.fk(robot.home)),
                              seed=[float(v) for v in robot.home])
    answers = []
    for ignore in (True, False):
        request.ignore_collisions = ignore
        for _ in range(20):                      # the ball applies from the next request
            future = client.call_async(request)
            wait_for(future.done, 30.0, spin)
            answer = future.result()
            if ignore or answer.clearance >= 0.0 or not answer.success:
                break
            time.sleep(0.1)
        answers.append(answer)
        print(f"~/solve_ik of the home pose from the home seed, ignore_collisions={ignore}: "
              f"success={answer.success}, clearance {answer.clearance * 1e3:.1f} mm - "
              f"{answer.message}")
    publisher.publish(CollisionObject(id="", operation=CollisionObject.REMOVE))
    time.sleep(0.2)
    answer = answers[1]
    return (answer.success and answer.clearance >= 0.0) or "ball" in answer.message


def summarise(robot, targets, trajectory) -> None:
    """Print the JointTrajectory and its errors, checked here by forward kinematics."""
    from .core import quaternion_from_matrix, rotation_angle

    q = np.array([p.positions for p in trajectory.points])
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                      for p in trajectory.points])
    reached, targets = robot.fk(q), targets[:len(q)]
    position = np.linalg.norm(reached[:, :3, 3] - targets[:, :3, 3], axis=1)
    angle = rotation_angle(quaternion_from_matrix(targets), quaternion_from_matrix(reached))
    inside = robot.within_limits(q)
    print(f"\n~/joint_trajectory: {len(q)} points, joints {', '.join(trajectory.joint_names)}")
    print(f"  time_from_start {times[0]:.3f} s -> {times[-1]:.3f} s, strictly increasing: "
          f"{bool(np.all(np.diff(times) > 0))}")
    print(f"  every point inside the joint limits: {bool(np.all(inside))}; largest joint step "
          f"between points {np.degrees(np.abs(np.diff(q, axis=0)).max()):.2f} deg")
    print(f"  tool position error by FK [mm]: median {np.median(position) * 1e3:.2e}, "
          f"max {position.max() * 1e3:.2e}")
    print(f"  tool orientation error by FK [rad]: median {np.median(angle):.2e}, "
          f"max {angle.max():.2e}")
    print("  joint ranges [deg]: " + ", ".join(
        f"{n} {np.degrees(q[:, j].min()):.1f}..{np.degrees(q[:, j].max()):.1f}"
        for j, n in enumerate(trajectory.joint_names)))


if __name__ == "__main__":
    sys.exit(main())
