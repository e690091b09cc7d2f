"""Compare trajectory timings on our IK paths: toppra, ruckig, our own numpy spline.

    .venv-core/bin/pip install ruckig==0.19.4
    .venv-core/bin/python scripts/compare_timing.py --output docs/timing-comparison.md

Prints the markdown page docs/timing.md quotes (``--output`` writes it, its command on the first
line). Every timing is checked the way the controller replays it: the quintic Hermite spline
through the points with their velocities and accelerations, sampled at 256 instants per segment.
"""
import argparse
import shlex
import sys
import time
from importlib.metadata import version

import numpy as np

from pso_ik_ros.bench.common import emit, machine_line, run_time_line
from pso_ik_ros.core import IkSolver, circle_path, line_path, load_robot, square_path
from pso_ik_ros.core.timing import sample_quintic, time_parameterize


def ruckig_chain(q, vmax, amax, waypoint_v, waypoint_a, jerk_factor=100.0):
    """Ruckig (community edition: no intermediate waypoints offline) state to state from each
    point to the next, reaching each with the given velocity and acceleration."""
    import ruckig
    n = q.shape[1]
    otg, times = ruckig.Ruckig(n), [0.0]
    for i in range(len(q) - 1):
        inp = ruckig.InputParameter(n)
        inp.current_position, inp.target_position = q[i].tolist(), q[i + 1].tolist()
        inp.current_velocity = waypoint_v[i].tolist()
        inp.target_velocity = waypoint_v[i + 1].tolist()
        inp.current_acceleration = waypoint_a[i].tolist()
        inp.target_acceleration = waypoint_a[i + 1].tolist()
        inp.max_velocity, inp.max_acceleration = vmax.tolist(), amax.tolist()
        inp.max_jerk = (jerk_factor * amax).tolist()
        traj = ruckig.Trajectory(n)
        result = otg.calculate(inp, traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise RuntimeError(f"ruckig segment {i}: {result}")
        times.append(times[-1] + traj.duration)
    return np.array(times)


def check(q, times, vel, acc, vmax, amax):
    _, _, v, a = sample_quintic(q, times, vel, acc, 256)
    return np.max(np.abs(v) / vmax), np.max(np.abs(a) / amax)


DESCRIPTION = """SIA20D, limits `robot.max_velocity` and `robot.max_acceleration` of
`config/sia20d.yaml`; joint paths from `IkSolver(load_robot("sia20d"), rng=0).solve` of each pose
of `square_path`, `circle_path`, `line_path` (default sizes, from `robot.fk(robot.home)`), seeded
with the previous answer (`robot.home` for the first). Peaks are measured on the quintic Hermite
spline through the points with their velocities and accelerations (what
joint_trajectory_controller interpolates), 256 samples per segment. Run time: one call after a
warm-up (imports)."""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="", help="also write the report here")
    args = parser.parse_args()
    started = time.perf_counter()
    robot = load_robot("sia20d")
    vmax, amax = robot.max_velocity, robot.max_acceleration
    solver = IkSolver(robot, rng=0)
    start = robot.fk(robot.home)
    rows = []
    for name, path in (("square", square_path(start)), ("circle", circle_path(start)),
                       ("line", line_path(start))):
        q, previous = [], robot.home     # greedy tracking: each pose seeded with the last
        for target in path:
            previous = solver.solve(target, seed=previous).q
            q.append(previous)
        q = np.array(q)
        zero = np.zeros_like(q)
        for method in ("toppra", "spline"):
            time_parameterize(q, vmax, amax, method=method)                # warm (imports)
            t0 = time.perf_counter()
            tp = time_parameterize(q, vmax, amax, method=method)
            run = time.perf_counter() - t0
            rows.append((name, len(q), method if method == "toppra" else "ours (numpy spline)",
                         tp.duration, run, *check(q, tp.times, tp.velocities, tp.accelerations,
                                                  vmax, amax)))
        spline = time_parameterize(q, vmax, amax, method="spline")
        for label, wv, wa in (("ruckig, stop at every point", zero, zero),
                              ("ruckig, through ours' point states", spline.velocities,
                               spline.accelerations)):
            t0 = time.perf_counter()
            times = ruckig_chain(q, vmax, amax, wv, wa)
            run = time.perf_counter() - t0
            vr, ar = check(q, times, wv, wa, vmax, amax)
            rows.append((name, len(q), label, times[-1], run, vr, ar))
            stretch = max(1.0, vr, np.sqrt(ar))
            rows.append((name, len(q), label + " + quintic stretch", times[-1] * stretch, run,
                         vr / stretch, ar / stretch**2))
    command = " ".join(["python scripts/compare_timing.py", *map(shlex.quote, sys.argv[1:])])
    text = [f"`{command}`", "", f"{machine_line()}; toppra {version('toppra')}, ruckig "
            f"{version('ruckig')}", "", DESCRIPTION, "",
            "| path | points | method | duration [s] | run time [ms] | peak v / v_max | "
            "peak a / a_max |", "|---|---|---|---|---|---|---|"]
    for name, n, method, duration, run, vr, ar in rows:
        text.append(f"| {name} | {n} | {method} | {duration:.3f} | {run * 1e3:.1f} | {vr:.4f} | "
                    f"{ar:.4f} |")
    text += ["", run_time_line(time.perf_counter() - started)]
    emit("\n".join(text) + "\n", args.output)


if __name__ == "__main__":
    main()
