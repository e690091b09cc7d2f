"""Compare trajectory timings on our IK paths: our compiled TOPP-RA, toppra, ruckig, our own
numpy spline.

    .venv-core/bin/pip install ruckig==0.19.4
    .venv-core/bin/python scripts/compare_timing.py --output docs/timing-comparison.md
    .venv-core/bin/python scripts/compare_timing.py --kernel-only     # no ruckig needed

``--kernel-only`` prints only the tables of the compiled TOPP-RA against toppra on planned
square paths of 100, 1000 and 5000 points: toppra's set-up and its passes per grid stage,
durations, peaks, and time_within_deviation before (toppra) and after (compiled).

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
from pso_ik_ros.core import (IkSolver, circle_path, kernels, line_path, load_robot, plan_path,
                             square_path)
from pso_ik_ros.core.timing import sample_quintic, time_parameterize, time_within_deviation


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


def check(q, times, vel, acc, vmax, amax, samples=256):
    _, _, v, a = sample_quintic(q, times, vel, acc, samples)
    return np.max(np.abs(v) / vmax), np.max(np.abs(a) / amax)


DESCRIPTION = """SIA20D, limits `robot.max_velocity` and `robot.max_acceleration` of
`config/sia20d.yaml`; joint paths from `IkSolver(load_robot("sia20d"), rng=0).solve` of each pose
of `square_path`, `circle_path`, `line_path` (default sizes, from `robot.fk(robot.home)`), seeded
with the previous answer (`robot.home` for the first). Peaks are measured on the quintic Hermite
spline through the points with their velocities and accelerations (what
joint_trajectory_controller interpolates), 256 samples per segment. Run time: one call after a
warm-up (imports)."""


def median_ms(call, repeats=7):
    """Median run time [ms] of call() over ``repeats`` calls after one to warm up."""
    call()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        runs.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(runs))


def toppra_parts(q, vmax, amax, grid=4):
    """One run of toppra, as timing's toppra method sets it up: (set-up [ms]: interpolator,
    constraints, algorithm; compute_parameterization [ms]; stages; duration [s] before the
    quintic guard). Median of 5 after a warm-up."""
    import toppra
    import toppra.algorithm
    import toppra.constraint
    chord = np.linalg.norm(np.diff(q, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(chord)])
    frac = np.arange(grid) / grid
    gridpoints = np.concatenate([(ss[:-1, None] + frac * chord[:, None]).ravel(), ss[-1:]])

    def setup():
        path = toppra.SplineInterpolator(ss, q)
        constraints = [
            toppra.constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
            toppra.constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1))]
        return toppra.algorithm.TOPPRA(constraints, path, gridpoints=gridpoints)

    algos = []
    setup_ms = median_ms(lambda: algos.append(setup()), 5)
    solve_ms = median_ms(lambda: algos.pop().compute_parameterization(0.0, 0.0), 5)
    algo = setup()
    algo.compute_parameterization(0.0, 0.0)
    sd = np.maximum(np.asarray(algo.problem_data.sd_vec, dtype=float), 0.0)
    duration = float(np.sum(2 * np.diff(gridpoints) / (sd[:-1] + sd[1:])))
    return setup_ms, solve_ms, len(gridpoints) - 1, duration


def kernel_tables(robot):
    """The compiled TOPP-RA against toppra on planned squares of 100, 1000, 5000 points."""
    vmax, amax = robot.max_velocity, robot.max_acceleration
    tool = lambda rows: robot.fk(rows)[:, :3, 3]                        # noqa: E731
    grid_rows, speed_rows = [], []
    for points in (100, 1000, 5000):
        targets = square_path(robot.fk(robot.home), points_per_side=points // 4)
        q = plan_path(IkSolver(robot, rng=0), targets, seed=robot.home).q
        setup_ms, solve_ms, stages, toppra_raw = toppra_parts(q, vmax, amax)
        out = np.empty(len(q)), np.empty_like(q), np.empty_like(q)
        kernel_ms = median_ms(lambda: kernels.topp_run(q, vmax, amax, 4, *out))
        ours = {m: time_parameterize(q, vmax, amax, method=m) for m in ("compiled", "toppra")}
        peaks = {m: check(q, t.times, t.velocities, t.accelerations, vmax, amax, 400)
                 for m, t in ours.items()}
        grid_rows.append((len(q), stages, setup_ms, solve_ms, 1e3 * solve_ms / stages,
                          kernel_ms, 1e3 * kernel_ms / stages, toppra_raw, out[0][-1],
                          ours["toppra"].duration, ours["compiled"].duration,
                          *peaks["toppra"], *peaks["compiled"]))
        deviation = {m: median_ms(lambda m=m: time_within_deviation(
            q, tool, 1e-3, vmax, amax, method=m), 5) for m in ("toppra", "compiled")}
        param = {m: median_ms(lambda m=m: time_parameterize(q, vmax, amax, method=m), 5)
                 for m in ("toppra", "compiled")}
        speed_rows.append((len(q), param["toppra"], param["compiled"], deviation["toppra"],
                           deviation["compiled"]))
    text = ["Planned squares: `plan_path(IkSolver(robot, rng=0), square_path(robot.fk("
            "robot.home), points_per_side=N // 4), seed=robot.home).q`, grid 4 stages per "
            "segment. Times: medians of 5 (7 for the kernel) calls after a warm-up. toppra "
            "set-up: SplineInterpolator, constraints, TOPPRA; passes: compute_parameterization. "
            "Durations before the quintic guard (raw) and after (time_parameterize); peaks on "
            "the quintic at 400 samples per segment.", "",
            "| points | stages | toppra set-up [ms] | toppra passes [ms] | toppra [us/stage] | "
            "kernel [ms] | kernel [us/stage] | raw toppra [s] | raw ours [s] | toppra [s] | "
            "ours [s] | toppra peak v, a | ours peak v, a |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (n, stages, setup_ms, solve_ms, per, kernel_ms, kper, raw_t, raw_o, dur_t, dur_o,
         vt, at, vo, ao) in grid_rows:
        text.append(f"| {n} | {stages} | {setup_ms:.1f} | {solve_ms:.1f} | {per:.1f} | "
                    f"{kernel_ms:.2f} | {kper:.2f} | {raw_t:.4f} | {raw_o:.4f} | {dur_t:.4f} | "
                    f"{dur_o:.4f} | {vt:.4f}, {at:.4f} | {vo:.4f}, {ao:.4f} |")
    text += ["", "time_parameterize and time_within_deviation (max_deviation 1 mm, the robot's "
             "FK as tool_positions) with method toppra (before) and compiled (after):", "",
             "| points | time_parameterize toppra [ms] | compiled [ms] | "
             "time_within_deviation toppra [ms] | compiled [ms] | compiled [ms/point] |",
             "|---|---|---|---|---|---|"]
    for n, pt, pc, dt, dc in speed_rows:
        text.append(f"| {n} | {pt:.1f} | {pc:.2f} | {dt:.1f} | {dc:.2f} | {dc / n:.4f} |")
    return text


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="", help="also write the report here")
    parser.add_argument("--kernel-only", action="store_true",
                        help="only the compiled TOPP-RA against toppra (no ruckig)")
    args = parser.parse_args()
    started = time.perf_counter()
    if args.kernel_only:
        command = " ".join(["python scripts/compare_timing.py",
                            *map(shlex.quote, sys.argv[1:])])
        text = [f"`{command}`", "", f"{machine_line()}; toppra {version('toppra')}", "",
                *kernel_tables(load_robot("sia20d")), "",
                run_time_line(time.perf_counter() - started)]
        emit("\n".join(text) + "\n", args.output)
        return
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
        for method in ("compiled", "toppra", "spline"):
            time_parameterize(q, vmax, amax, method=method)                # warm (imports)
            t0 = time.perf_counter()
            tp = time_parameterize(q, vmax, amax, method=method)
            run = time.perf_counter() - t0
            label = {"compiled": "ours (compiled TOPP-RA)", "toppra": "toppra",
                     "spline": "ours (numpy spline)"}[method]
            rows.append((name, len(q), label,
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
    text += ["", *kernel_tables(robot), "", run_time_line(time.perf_counter() - started)]
    emit("\n".join(text) + "\n", args.output)


if __name__ == "__main__":
    main()
