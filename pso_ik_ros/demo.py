"""The main job, end to end over real DDS, with the robot in the loop: start the node and a mock
joint_trajectory_controller (the arm at home, publishing joint_states), call ~/solve_ik once
(seeded by the arm's state), plan the paper's square with ~/plan_cartesian_path and execute it
through the controller, print what the arm did by FK of the joint_states received, then put a
ball on the arm's forearm and solve the home pose again with and without avoidance.

    python -m pso_ik_ros.demo [--robot sia20d|sda20d|FILE] [--preset default|paper]

On the first start after an install the node compiles its kernels (the set-up usually has
already): the demo waits for as long as that takes, showing the node's progress lines.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time

import numpy as np

# how long the demo waits for the node's service: as long as the node is alive and compiling
START_TIMEOUT = 900.0             # [s]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso_ik_demo", description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="sia20d", help="built-in robot or params-file path")
    parser.add_argument("--preset", default="default", choices=["default", "paper"])
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="seconds to wait for the path to be planned and executed")
    args = parser.parse_args(argv)

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(30 + os.getpid() % 70))
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from pso_ik_interfaces.action import PlanCartesianPath
    from pso_ik_interfaces.srv import SolveIK

    from .conversions import matrix_to_pose, path_message
    from .core import load_robot, square_path
    from .core.loading import BUILTIN_ROBOTS, builtin_config_path
    from .launching import ChildProcess, NodeProcess, ros_environment, wait_for

    robot = load_robot(args.robot)
    params_file = builtin_config_path(args.robot) if args.robot in BUILTIN_ROBOTS else args.robot
    log_dir = tempfile.gettempdir()
    log_file = os.path.join(log_dir, f"pso_ik_demo_{os.getpid()}.log")
    print(f"starting node pso_ik: {robot.name}, {robot.dof} joints, preset {args.preset} "
          f"(ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, discovery on localhost; log {log_file})",
          flush=True)
    node_process = NodeProcess(["--params-file", str(params_file),
                                "-p", f"pso.preset:={args.preset}"],
                               env=ros_environment(), log_path=log_file)
    controller_log = os.path.join(log_dir, f"pso_ik_demo_controller_{os.getpid()}.log")
    controller = ChildProcess("pso_ik_ros.mock_controller",
                              ["--ros-args", "-p", f"robot_config:={params_file}"],
                              env=ros_environment(), log_path=controller_log)
    print(f"starting mock_joint_trajectory_controller (log {controller_log}): the arm at home, "
          "joint_states at 100 Hz", flush=True)
    rclpy.init()
    client_node = rclpy.create_node("pso_ik_demo_client")
    states = []                                   # (receive time [s], q (n,)) of joint_states
    recording = threading.Event()

    def on_state(msg):
        if recording.is_set() and list(msg.name) == list(robot.joint_names):
            states.append(np.array(msg.position))

    latest = {}
    client_node.create_subscription(JointState, "/joint_states",
                                    lambda m: (latest.__setitem__("q", m), on_state(m)),
                                    qos_profile_sensor_data)
    client = client_node.create_client(SolveIK, "/pso_ik/solve_ik")
    planner = ActionClient(client_node, PlanCartesianPath, "/pso_ik/plan_cartesian_path")

    def spin():
        rclpy.spin_once(client_node, timeout_sec=0.05)

    shown = [0]

    def show_progress():
        """The node's log lines so far (its progress while it compiles), once each."""
        lines = node_process.log().splitlines()
        for line in lines[shown[0]:]:
            print(f"  [node] {line}", flush=True)
        shown[0] = len(lines)

    def node_up():
        show_progress()
        if node_process.process.poll() is not None:
            raise RuntimeError(f"the node exited with status {node_process.process.returncode}")
        return client.service_is_ready() and planner.server_is_ready()

    try:
        started = time.perf_counter()
        try:
            up = wait_for(node_up, START_TIMEOUT, spin)
        except RuntimeError as exc:
            print(f"node did not come up: {exc}; its log:\n" + node_process.log(),
                  file=sys.stderr)
            return 1
        if not up:
            print(f"node did not come up within {START_TIMEOUT:g} s; its log:\n"
                  + node_process.log(), file=sys.stderr)
            return 1
        print(f"node serving after {time.perf_counter() - started:.1f} s", flush=True)
        if not wait_for(lambda: "q" in latest, 30.0, spin):
            print("no joint_states from the mock controller; its log:\n" + controller.log(),
                  file=sys.stderr)
            return 1
        start_q = np.array(latest["q"].position)
        home = robot.fk(robot.home if robot.home is not None else robot.mid)
        # the node's joint_states subscription may match a little after its service: ask until
        # its answer is seeded from the arm's state (it refuses to execute without one)
        deadline = time.monotonic() + 30.0
        while True:
            future = client.call_async(SolveIK.Request(target=matrix_to_pose(home)))
            if not wait_for(future.done, 5.0, spin):
                client.remove_pending_request(future)
                continue
            answer = future.result()
            if answer.seed_source == "joint_states" or time.monotonic() > deadline:
                break
            wait_for(lambda: False, 0.2, spin)
        print(f"\n~/solve_ik of the home pose (empty seed): success={answer.success}, seeded "
              f"from {answer.seed_source}, {answer.position_error * 1e3:.2e} mm, "
              f"{answer.orientation_error:.2e} rad, {answer.solve_time * 1e3:.3f} ms - "
              f"{answer.message}")

        targets = square_path(home)
        goal = PlanCartesianPath.Goal(path=path_message(targets, robot.base_frame),
                                      execute=True)
        print(f"\n~/plan_cartesian_path with execute: the paper's square, {len(targets)} poses, "
              f"side 0.25 m, orientation held, frame '{robot.base_frame}'", flush=True)
        stages = set()
        recording.set()
        sent = time.perf_counter()
        goal_future = planner.send_goal_async(
            goal, feedback_callback=lambda fb: stages.add(fb.feedback.stage))
        wait_for(goal_future.done, 30.0, spin)
        handle = goal_future.result()
        if handle is None or not handle.accepted:
            print("the goal was not accepted", file=sys.stderr)
            return 1
        result_future = handle.get_result_async()
        wait_for(result_future.done, args.timeout, spin)
        wait_for(lambda: False, 0.3, spin)        # the last joint_states after the result
        recording.clear()
        if not result_future.done():
            print("no result within the timeout", file=sys.stderr)
            return 1
        result = result_future.result().result
        status = result.status
        elapsed = time.perf_counter() - sent
        print(f"result after {elapsed:.2f} s (feedback stages: {', '.join(sorted(stages))}): "
              f"solved {status.solved}/{status.poses}, seeded from {status.seed_source}; "
              f"executed={status.executed}, controller error_code "
              f"{status.execution_error_code} - {status.execution_message}")
        print(f"  {status.message}")
        summarise(robot, targets, result.trajectory, start_q, status)
        executed = traced(robot, targets, states, result.trajectory)
        avoided = ball_on_the_forearm(robot, params_file, client_node, client, spin)
        ok = (status.fraction == 1.0 and status.executed and status.execution_error_code == 0
              and executed and avoided)
        return 0 if ok else 1
    finally:
        client_node.destroy_node()
        rclpy.try_shutdown()
        node_process.stop()
        controller.stop()


def traced(robot, targets, states, trajectory) -> bool:
    """Print the tool path traced by FK of the joint_states received during execution, against
    the requested poses; True when the arm ended at the trajectory's last point."""
    from .core.paths import polyline_distance
    if not states:
        print("no joint_states were received during execution", file=sys.stderr)
        return False
    q = np.array(states)
    tool = robot.fk(q)[:, :3, 3]
    last = np.array(trajectory.points[-1].positions)
    end_error = float(np.max(np.abs(q[-1] - last)))
    moving = np.max(np.abs(np.diff(q, axis=0)), axis=1) > 1e-9
    # the states from the first pose on (the approach, if any, is not on the square)
    first = robot.fk(np.array(trajectory.points[0].positions))[:3, 3]
    on_path = np.linalg.norm(tool - targets[0][:3, 3], axis=1) < 1e-4
    begin = int(np.argmax(on_path)) if on_path.any() else 0
    deviation = polyline_distance(tool[begin:], targets[:, :3, 3])
    print(f"\nexecuted, by FK of the {len(q)} joint_states received ({int(moving.sum())} of them "
          f"moving):")
    print(f"  tool start {np.round(first, 4).tolist()} m; largest distance of the traced tool "
          f"path from the requested poses' polyline: {deviation.max() * 1e3:.3f} mm "
          f"(median {np.median(deviation) * 1e3:.3f} mm)")
    print(f"  final joint_states vs the trajectory's last point: {end_error:.2e} rad")
    return end_error <= 1e-4


def ball_on_the_forearm(robot, params_file, node, client, spin) -> bool:
    """Put a ball on ~/collision_objects where the home solution has its forearm, solve the home
    pose from the home seed again, print what the node did, and remove the ball. True when the
    answer is clear of it by the margin, or the refusal names it."""
    from geometry_msgs.msg import Pose
    from pso_ik_interfaces.msg import CollisionObject
    from pso_ik_interfaces.srv import SolveIK
    from shape_msgs.msg import SolidPrimitive

    from .conversions import matrix_to_pose
    from .core.collision_sources import load_collision_model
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


def summarise(robot, targets, trajectory, start_q, status) -> None:
    """Print the JointTrajectory, where it starts, and its errors, checked here by forward
    kinematics (the last len(targets) points are the poses')."""
    from .core import quaternion_from_matrix, rotation_angle

    q_all = np.array([p.positions for p in trajectory.points])
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                      for p in trajectory.points])
    q = q_all[-status.solved:]
    reached, targets = robot.fk(q), targets[:len(q)]
    position = np.linalg.norm(reached[:, :3, 3] - targets[:, :3, 3], axis=1)
    angle = rotation_angle(quaternion_from_matrix(targets), quaternion_from_matrix(reached))
    inside = robot.within_limits(q_all)
    print(f"\n~/plan_cartesian_path trajectory: {len(q_all)} points, joints "
          f"{', '.join(trajectory.joint_names)}")
    print(f"  point 0 at {times[0]:.3f} s is {np.max(np.abs(q_all[0] - start_q)):.2e} rad from "
          f"the arm's state (joint_states before the goal)")
    if status.approach_duration > 0:
        print(f"  approach: {len(q_all) - len(q) - 1} points, largest joint move "
              f"{status.approach_max_joint_move:.3f} rad in {status.approach_duration:.3f} s")
    else:
        print("  approach: none (the first pose's solution is within start_tolerance of the "
              "arm's state)")
    print(f"  time_from_start {times[0]:.3f} s -> {times[-1]:.3f} s, strictly increasing: "
          f"{bool(np.all(np.diff(times) > 0))}")
    print(f"  every point inside the joint limits: {bool(np.all(inside))}; largest joint step "
          f"between points {np.degrees(np.abs(np.diff(q, axis=0)).max()):.2f} deg")
    print(f"  tool position error by FK [mm]: median {np.median(position) * 1e3:.2e}, "
          f"max {position.max() * 1e3:.2e}")
    print(f"  tool orientation error by FK [rad]: median {np.median(angle):.2e}, "
          f"max {angle.max():.2e}")


if __name__ == "__main__":
    sys.exit(main())
