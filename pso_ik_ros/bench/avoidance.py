"""pso-ik-bench avoidance: collision avoidance on the built-in robots, off against on, in one
run.

Targets: the tool poses of random configurations at least the margin (10 mm) clear of every
checked pair (self-collision, and in the second scene a table), so each has a clear solution.
Each target is solved twice, with avoidance off and on, by two solvers of the same settings
(the node's defaults: 0.1 s budget), interleaved so that both see the same machine load. Each
solver is seeded as the node seeds it: with its own last solution, mid-range before the first.
An answer "collides" when it is within tolerance of the pose but its clearance is below 0; "too
close" when below the margin. Times are wall-clock per solve in the core (the node adds its
round trip, about 1 ms).

Paths: straight tool lines of 30 poses between two clear configurations (the second a random
change of up to 1.2 rad per joint away), planned without obstacles; then a 0.12 m box is put
on the arm at the free plan's middle point (centred on the first arm link's capsule, or one
end of it, that leaves both ends of the line clear), and the line is planned again with
avoidance. Each plan either goes around the box (complete, every point at
least the margin clear and every edge sampled every 0.02 rad clear), fails at a named pose,
or goes through (any point or sample in collision: must be 0).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from ..core import IkSolver, load_robot
from ..core.collision import WORLD, Element, box_capsules, transformed
from ..core.collision_sources import collision_from_params
from ..core.loading import flat_parameters
from ..core.edges import segment_clearance
from ..core.planner import plan_path
from ..core.targets import random_configurations
from .common import emit, machine_line

MARGIN = 0.01           # m, the node's collision_margin default
TIMEOUT = 0.1           # s, the node's timeout default


def table(robot) -> Element:
    """A table top 0.1 m thick in front of the robot, its top 0.15 m below the home tool."""
    home = robot.fk(robot.home)[:3, 3]
    pose = np.eye(4)
    pose[:3, 3] = [home[0] + 0.1, home[1], home[2] - 0.2]
    return Element("table", WORLD, tuple(transformed(box_capsules([0.6, 1.0, 0.1]), pose)))


def targets(robot, model, count, rng):
    q = random_configurations(robot, 10 * count, rng)
    q = q[model.clearance(q)[0] >= MARGIN][:count]
    return robot.fk(q)


def row(name, scene, avoid, success, reached, clear, seconds) -> str:
    """A table row: the solve rate, the answers that reached the pose yet collide (or come
    closer than the margin), the median and p90 time [ms]."""
    t = 1e3 * np.array(seconds)
    return (f"| {name} | {scene} | {'on' if avoid else 'off'} | {np.mean(success):.1%} | "
            f"{int(np.sum(reached & (clear < 0)))} | {int(np.sum(reached & (clear < MARGIN)))} | "
            f"{np.median(t):.3f} | {np.percentile(t, 90):.3f} |")


def run(name: str, scene: str, count: int, seed: int) -> str:
    robot = load_robot(name)
    model = collision_from_params(robot, flat_parameters(name))
    if scene == "table":
        model = model.with_obstacles([table(robot)])
    poses = targets(robot, model, count, np.random.default_rng(seed))
    solvers = {avoid: IkSolver(robot, rng=seed + 1, timeout=TIMEOUT, collision=model,
                               collision_margin=MARGIN) for avoid in (False, True)}
    last = {avoid: robot.mid for avoid in solvers}
    times = {avoid: [] for avoid in solvers}
    answers = {avoid: [] for avoid in solvers}
    for target in poses:
        for avoid, solver in solvers.items():
            began = time.perf_counter()
            result = solver.solve(target, seed=last[avoid], avoid_collisions=avoid)
            times[avoid].append(time.perf_counter() - began)
            answers[avoid].append(result)
            if result.success:
                last[avoid] = result.q
    rows = []
    for avoid in (False, True):
        results, solver = answers[avoid], solvers[avoid]
        pose_ok = solver.tolerances.met(np.array([r.position_error for r in results]),
                                        np.array([r.orientation_error for r in results]))
        success = np.array([r.success for r in results])
        clear = model.clearance(np.array([r.q for r in results]))[0]
        rows.append(row(name, scene, avoid, success, pose_ok, clear, times[avoid]))
    ratio = np.median(times[True]) / np.median(times[False])
    rate = np.mean([r.success for r in answers[True]]) / np.mean([r.success
                                                                for r in answers[False]])
    rows.append(f"| {name} | {scene} | on / off | {rate:.3f} | | | {ratio:.2f} | |")
    return "\n".join(rows)


def line(robot, q_start, q_end, poses):
    """Poses along the tool's straight line between two configurations' tool positions, at
    the start's orientation."""
    a, b = robot.fk(q_start), robot.fk(q_end)
    out = np.repeat(a[None], poses, axis=0)
    out[:, :3, 3] = a[:3, 3] + np.linspace(0, 1, poses)[:, None] * (b[:3, 3] - a[:3, 3])
    return out


def obstacle_on(model, q, names):
    """The model plus a 0.12 m box centred on an arm capsule (an end, or its middle) at the
    plan's middle point, the first such place at least the margin clear of both ends."""
    middle = dict(model.world_capsules(q[len(q) // 2]))
    for name in names:
        capsule = middle[name]
        for centre in (0.5 * (capsule.a + capsule.b), capsule.a, capsule.b):
            pose = np.eye(4)
            pose[:3, 3] = centre
            box = Element("box", WORLD, tuple(transformed(box_capsules([0.12] * 3), pose)))
            world = model.with_obstacles([box])
            if world.clearance(np.stack([q[0], q[-1]]))[0].min() >= MARGIN:
                return world
    return None


def box_scenes(name: str, count: int, seed: int):
    """The box-on-the-arm scenes of one robot, ``count`` of them (fewer when 50 x count draws
    do not give them): yields (robot, world: the collision model with the box, targets (30, 4,
    4) [m], start (n,) [rad]). Each is a straight tool line between two clear configurations
    whose free plan (no box) is complete, the box on the arm at that plan's middle point
    (:func:`obstacle_on`)."""
    robot = load_robot(name)
    model = collision_from_params(robot, flat_parameters(name))
    arm = [e.name for e in model.elements if e.body >= 2]
    rng = np.random.default_rng(seed)
    scenes = tries = 0
    while scenes < count and tries < 50 * count:
        tries += 1
        start = random_configurations(robot, 1, rng)[0]
        end = np.clip(start + rng.uniform(-1.2, 1.2, robot.dof), robot.lower, robot.upper)
        if model.clearance(np.stack([start, end]))[0].min() < MARGIN:
            continue
        targets = line(robot, start, end, 30)
        free = plan_path(IkSolver(robot, rng=seed, timeout=TIMEOUT, collision=model,
                                  collision_margin=MARGIN), targets, seed=start)
        if not free.complete:
            continue
        world = obstacle_on(model, free.q, arm)
        if world is None:
            continue                     # every place on the arm is too near an end
        scenes += 1
        yield robot, world, targets, start


def paths(name: str, count: int, seed: int) -> str:
    """The box-on-the-forearm scenes of one robot (:func:`box_scenes`): a table row."""
    around = failed = through = scenes = 0
    times, named, pointwise = [], 0, 0
    for robot, world, targets, start in box_scenes(name, count, seed):
        scenes += 1
        solver = IkSolver(robot, rng=seed, timeout=TIMEOUT, collision=world,
                          collision_margin=MARGIN)
        began = time.perf_counter()
        plan = plan_path(solver, targets, seed=start)
        times.append(time.perf_counter() - began)
        q = plan.q
        points = world.clearance(q)[0].min(initial=np.inf) if len(q) else np.inf
        edges = segment_clearance(world, q, 0.02)[0].min(initial=np.inf)
        if points < 0.0 or edges < 0.0:
            through += 1
        elif plan.complete:
            around += 1
        else:
            failed += 1
            named += "box" in plan.reason
            # is every pose solvable clear of the box, one by one (a generous budget)?
            check = IkSolver(robot, rng=seed, timeout=0.05, collision=world,
                             collision_margin=MARGIN)
            pointwise += all(check.solve(t, seed=start).success for t in targets)
    t = 1e3 * np.array(times) if times else np.full(1, np.nan)
    return (f"| {name} | {scenes} | {around} | {failed} ({named} naming the box; {pointwise} "
            f"with a clear solution at every pose) | {through} | "
            f"{np.median(t):.1f} | {np.percentile(t, 90):.1f} |")


def throughput(name: str, seed: int) -> str:
    """Configurations a second through the compiled clearance (FK of every body, then every
    checked pair), one call on 10 000 random configurations, best of 5."""
    robot = load_robot(name)
    model = collision_from_params(robot, flat_parameters(name))
    q = random_configurations(robot, 10_000, np.random.default_rng(seed))
    model.clearance(q[:2])
    best = min(_timed(model.clearance, q) for _ in range(5))
    pairs = model.pair_count
    return (f"| {name} | {len(model.kernel_args[1])} | {pairs} | {len(q) / best:.3g} | "
            f"{pairs * len(q) / best:.3g} |")


def _timed(fn, *args) -> float:
    began = time.perf_counter()
    fn(*args)
    return time.perf_counter() - began


def through_node(name: str, count: int, seed: int, domain: int) -> str:
    """The same comparison through the node over DDS (needs the ROS venv): one node with a
    table published on ~/collision_objects; per target one SolveIK request with and one with
    ``ignore_collisions`` (alternating which goes first), each seeded with its own last
    solution as the node would seed it. Round trips timed in this process."""
    import rclpy
    from geometry_msgs.msg import Pose
    from pso_ik_interfaces.msg import CollisionObject
    from pso_ik_interfaces.srv import SolveIK
    from shape_msgs.msg import SolidPrimitive
    from visualization_msgs.msg import MarkerArray

    from ..conversions import matrix_to_pose
    from ..launching import NodeProcess, ros_environment, wait_for
    from .latency import Caller
    robot = load_robot(name)
    model = collision_from_params(robot, flat_parameters(name))
    box = table(robot)
    world = model.with_obstacles([box])
    poses = targets(robot, world, count, np.random.default_rng(seed))
    env = ros_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    node_name = f"pso_ik_avoidance_{name}"
    child = NodeProcess(["-r", f"__node:={node_name}", "-p", f"robot_config:={name}", "-p",
                         f"rng_seed:={seed}"], env=env)
    rclpy.init()
    bench = rclpy.create_node("pso_ik_avoidance_bench")
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(bench)
    try:
        caller = Caller(bench, executor, f"/{node_name}/solve_ik")
        alive = lambda: child.process.poll() is None          # noqa: E731
        if not caller.ready(alive):
            raise RuntimeError(f"the node did not come up:\n{child.log()[-2000:]}")
        seen = []
        from rclpy.qos import DurabilityPolicy, QoSProfile
        bench.create_subscription(MarkerArray, f"/{node_name}/collision_markers",
                                  seen.append, QoSProfile(depth=1, durability=DurabilityPolicy
                                                          .TRANSIENT_LOCAL))
        publisher = bench.create_publisher(CollisionObject, f"/{node_name}/collision_objects",
                                           10)
        wait_for(lambda: publisher.get_subscription_count() > 0, 10.0, caller.spin)
        home = robot.fk(robot.home)[:3, 3]
        message = CollisionObject(id="table", operation=CollisionObject.ADD)
        message.header.frame_id = robot.base_frame
        message.primitives = [SolidPrimitive(type=SolidPrimitive.BOX,
                                             dimensions=[0.6, 1.0, 0.1])]
        message.primitive_poses = [Pose()]
        message.primitive_poses[0].position.x = float(home[0] + 0.1)
        message.primitive_poses[0].position.y = float(home[1])
        message.primitive_poses[0].position.z = float(home[2] - 0.2)
        message.primitive_poses[0].orientation.w = 1.0
        publisher.publish(message)
        if not wait_for(lambda: any(m.ns.endswith("/objects") and m.action == m.ADD
                                    for a in seen for m in a.markers), 10.0, caller.spin):
            raise RuntimeError("the node did not take the table")
        last = {avoid: robot.mid for avoid in (False, True)}
        trips = {avoid: [] for avoid in last}
        answers = {avoid: [] for avoid in last}
        for i, target in enumerate(poses):
            for avoid in ((True, False) if i % 2 else (False, True)):
                request = SolveIK.Request(target=matrix_to_pose(target),
                                          seed=[float(v) for v in last[avoid]],
                                          ignore_collisions=not avoid)
                response, elapsed = caller.call(request)
                if response is None:
                    raise RuntimeError("a request was lost")
                trips[avoid].append(elapsed)
                q = np.array(response.solution.position)
                answers[avoid].append((response.success, q))
                if response.success:
                    last[avoid] = q
    finally:
        bench.destroy_node()
        rclpy.shutdown()
        child.stop()
    rows = []
    for avoid in (False, True):
        success = np.array([ok for ok, _ in answers[avoid]])
        clear = world.clearance(np.array([q for _, q in answers[avoid]]))[0]
        rows.append(row(name, "table", avoid, success, success, clear, trips[avoid]))
    ratio = np.median(trips[True]) / np.median(trips[False])
    rows.append(f"| {name} | table | on / off | | | | {ratio:.2f} | |")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench avoidance",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=500)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--paths", type=int, default=40, help="box scenes per robot")
    parser.add_argument("--node", type=int, default=0, metavar="TARGETS",
                        help="also time TARGETS requests through the node over DDS (ROS venv)")
    parser.add_argument("--domain-id", type=int, default=79)
    parser.add_argument("--output", default="docs/avoidance.md",
                        help="markdown file ('' = none)")
    args = parser.parse_args(argv)
    command = "pso-ik-bench avoidance " + " ".join(sys.argv[1:] if argv is None else argv)
    rows = [run(name, scene, args.targets, args.seed)
            for name in ("sda20d", "sia20d") for scene in ("self", "table")]
    text = [f"`{command}`", "", machine_line() + ".", "", __doc__.split("\n", 3)[3].strip(), "",
            f"{args.targets} targets a row; margin {1e3 * MARGIN:g} mm.", "",
            "| robot | scene | avoidance | solve rate | answers colliding | closer than the "
            "margin | median [ms] | p90 [ms] |", "|---|---|---|---|---|---|---|---|", *rows, "",
            "The compiled clearance, one core:", "",
            "| robot | capsules | pairs checked | configurations / s | capsule pairs / s |",
            "|---|---|---|---|---|",
            *(throughput(name, args.seed) for name in ("sda20d", "sia20d")),
            "", "Paths with a box on the arm of the free plan:", "",
            "| robot | scenes | around it | failed at a pose | through it | median plan [ms] | "
            "p90 [ms] |", "|---|---|---|---|---|---|---|",
            *(paths(name, args.paths, args.seed) for name in ("sda20d", "sia20d"))]
    if args.node:
        text += ["", f"Through the node over DDS, {args.node} targets, round trips timed by a "
                 "client in this process (the SolveIK field ignore_collisions turns avoidance "
                 "off; an answer counts as colliding when the node said success):", "",
                 "| robot | scene | avoidance | solve rate | answers colliding | closer than the "
                 "margin | median [ms] | p90 [ms] |", "|---|---|---|---|---|---|---|---|",
                 through_node("sda20d", args.node, args.seed, args.domain_id)]
    emit("\n".join(text) + "\n", args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
