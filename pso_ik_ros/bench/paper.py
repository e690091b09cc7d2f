"""pso-ik-bench: the paper's experiment (Tables 3-10, Figs 2-3 and 6-7), regenerated.

N runs of the 100-pose square trajectory for one robot and objective; prints the per-run table
(the paper's Table 3 layout) and the statistics (Table 4 layout) with the paper's published
averages beside ours. ``--all`` runs both robots (and, for the paper preset, both objectives).
``--random-poses N`` instead solves N random reachable poses with no seed (the swarm's own work).
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import IkSolver, PsoParams, load_robot, path_joint_steps, square_path
from ..core.costs import paper_orientation_error
from ..core.warmup import warm_up
from .common import ROBOTS, SQUARE, machine_line

# The paper's Table 4, 6, 8, 10 "Average" rows: time per trajectory [s], orientation error
# (the paper's unit, not stated), position error [mm], average generations per pose.
PAPER_AVERAGES = {
    ("sia20d", "quaternion"): (39.52, 1.88e-3, 8.79e-3, 149),
    ("sda20d", "quaternion"): (47.56, 2.61e-3, 8.40e-3, 133),
    ("sia20d", "matrix"): (74.60, 7.44e-3, 4.86e-3, 237),
    ("sda20d", "matrix"): (101.12, 7.59e-3, 2.93e-3, 269),
}
PAPER_TABLES = {("sia20d", "quaternion"): (3, 4), ("sda20d", "quaternion"): (5, 6),
                ("sia20d", "matrix"): (7, 8), ("sda20d", "matrix"): (9, 10)}
# The square's plane: vertical, facing the robot (normal +x), first side along +y, then up +z.


@dataclass
class Run:
    """One trajectory run: wall time [s], mean errors over its poses, generations, joints."""

    time: float
    orientation_error: float      # mean geodesic angle [rad]
    paper_orientation: float      # mean s + v of eqs. (11)-(12), the paper's unweighted measure
    position_error_mm: float      # mean [mm]
    generations: float            # mean per pose
    solved: int                   # poses within tolerance
    max_joint_step: float         # largest joint change between consecutive poses [rad]
    q: np.ndarray                 # (poses, n) [rad]
    tool_positions: np.ndarray    # (poses, 3) [m]


# The reproduction's success test: 0.1 mm (the repeatability the paper cites) and 1 mrad.
# `--tolerances 1e-6 1e-5` gives the solver's and the node's defaults.
PAPER_TOLERANCES = (1e-4, 1e-3)


def run_trajectory(robot, params: PsoParams, seed: int,
                   tolerances: tuple[float, float] = PAPER_TOLERANCES) -> Run:
    """Solve the square once, from the robot's home configuration, and time it."""
    targets = square_path(robot.fk(robot.home), **SQUARE)
    solver = IkSolver(robot, params, rng=seed, position_tolerance=tolerances[0],
                      orientation_tolerance=tolerances[1])
    start = time.perf_counter()
    # the paper's experiment: every pose solved by the swarm, seeded with the previous answer
    # (its elitism), on through poses it misses
    results, previous = [], robot.home
    for target in targets:
        results.append(solver.solve(target, seed=previous))
        previous = results[-1].q
    elapsed = time.perf_counter() - start
    q = np.array([r.q for r in results])
    reached = robot.fk(q)
    paper_ori = np.array([paper_orientation_error(t, p) for t, p in zip(targets, reached)])
    return Run(time=elapsed,
               orientation_error=float(np.mean([r.orientation_error for r in results])),
               paper_orientation=float(np.mean(paper_ori)),
               position_error_mm=1000.0 * float(np.mean([r.position_error for r in results])),
               generations=float(np.mean([r.generations for r in results])),
               solved=sum(r.success for r in results),
               max_joint_step=float(np.max(path_joint_steps(results))),
               q=q, tool_positions=reached[:, :3, 3])


def _row(label, time_s, ori, paper_ori, pos, gen, solved="", step=""):
    def fmt(x, spec):
        return "" if x is None or x == "" else format(x, spec)
    # seconds as the paper prints them; three significant digits below 0.1 s (ours: ms a square)
    time_spec = ".3f" if time_s in (None, "") or time_s >= 0.1 else ".3g"
    return (f"| {label} | {fmt(time_s, time_spec)} | {fmt(ori, '.2E')} | "
            f"{fmt(paper_ori, '.2E')} | "
            f"{fmt(pos, '.2E')} | {fmt(gen, '.1f')} | {solved} | {step} |")


HEADER = ("| {first} | Time [s] | Ori. Error [rad] | Ori. s+v | Pos. Error [mm] | Avg Gen | "
          "Solved /100 | Max step [rad] |\n|---|---|---|---|---|---|---|---|")


def report(robot_name: str, objective: str, preset: str, runs: list[Run]) -> str:
    """Markdown: the per-run table (Table 3 layout) and the statistics (Table 4 layout)."""
    n_poses = len(runs[0].q)
    lines = [f"### {robot_name.upper()}, {objective} objective, `{preset}` preset "
             f"({len(runs)} runs x {n_poses} poses)", ""]
    if (robot_name, objective) in PAPER_TABLES:
        a, b = PAPER_TABLES[(robot_name, objective)]
        lines += [f"Paper: Tables {a} and {b}.", ""]
    lines.append(HEADER.format(first="Run"))
    for i, r in enumerate(runs, 1):
        lines.append(_row(i, r.time, r.orientation_error, r.paper_orientation,
                          r.position_error_mm, r.generations, r.solved, f"{r.max_joint_step:.3f}"))
    lines += ["", HEADER.format(first="Statistic")]
    fastest = min(runs, key=lambda r: r.time)
    slowest = max(runs, key=lambda r: r.time)

    def fields(fn):
        return [fn([getattr(r, k) for r in runs]) for k in
                ("time", "orientation_error", "paper_orientation", "position_error_mm",
                 "generations")]

    for label, r in (("Best (fastest run)", fastest), ("Worst (slowest run)", slowest)):
        lines.append(_row(label, r.time, r.orientation_error, r.paper_orientation,
                          r.position_error_mm, r.generations, r.solved))
    mean = fields(statistics.fmean)
    lines.append(_row("Average", *mean, f"{statistics.fmean(r.solved for r in runs):.1f}"))
    spread = fields(statistics.stdev) if len(runs) > 1 else [0.0] * 5
    lines.append(_row("Standard Deviation", *spread))
    lines.append(_row("Median", *fields(statistics.median)))
    # Ours (quaternion_invariant) is compared with the paper's quaternion objective.
    paper = PAPER_AVERAGES.get((robot_name, objective),
                               PAPER_AVERAGES.get((robot_name, "quaternion")))
    if paper:
        lines.append(_row("Paper average", paper[0], None, paper[1], paper[2], paper[3]))
        lines += ["", f"Time per trajectory: paper average / our median = "
                      f"{paper[0] / statistics.median(r.time for r in runs):.1f}x. "
                      f"Paper's Ori. Error is in its own unit (s + v, eqs. 11-12, we believe)."]
    return "\n".join(lines) + "\n"


def plot_runs(robot, runs: list[Run], objective: str, preset: str, folder: Path) -> list[Path]:
    """Figures: joint angles along the path (Figs 6-7) and the 3-D tool path (Figs 2-3)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    run = min(runs, key=lambda r: r.time)
    stem = f"{robot.name}_{objective}_{preset}"
    written = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, name in enumerate(robot.joint_names):
        ax.plot(np.degrees(run.q[:, j]), label=name)
    ax.set(xlabel="pose index", ylabel="joint angle [deg]",
           title=f"{robot.name.upper()} joint angles along the square ({objective}, {preset})")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    written.append(folder / f"{stem}_joints.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    targets = square_path(robot.fk(robot.home), **SQUARE)[:, :3, 3]
    fig = plt.figure(figsize=(6.5, 6))
    ax = fig.add_subplot(projection="3d")
    closed = np.vstack([targets, targets[:1]])
    ax.plot(*closed.T, "r-", lw=2, label="desired path")
    ax.plot(*run.tool_positions.T, "b.", ms=4, label="reached tool positions")
    frames = robot.frames(robot.home)[:, :3, 3]
    ax.plot(*frames.T, "k-o", ms=3, lw=2, label="arm at home configuration")
    ax.set_box_aspect(np.ptp(np.vstack([closed, frames]), axis=0) + 1e-3)   # metres to scale
    ax.view_init(elev=20, azim=-25)                 # the square faces the robot (normal +x)
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]",
           title=f"{robot.name.upper()} square trajectory ({objective}, {preset})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    written.append(folder / f"{stem}_path3d.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)
    return written


def parse_overrides(items: list[str]) -> dict:
    """``FIELD=VALUE`` strings -> PsoParams overrides, each VALUE converted to its field's type."""
    defaults = PsoParams()
    types = {f.name: type(getattr(defaults, f.name)) for f in dataclasses.fields(PsoParams)}
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in types:
            raise ValueError(f"--set {item!r}: expected FIELD=VALUE with FIELD one of "
                             f"{', '.join(types)}")
        kind = types[name]
        out[name] = (value.lower() in ("1", "true", "yes")) if kind is bool else kind(value)
    return out


def random_poses_report(robot_name, preset, count, seed, overrides,
                        tolerances: tuple[float, float] = PAPER_TOLERANCES) -> str:
    """Single poses from no seed: FK of random configurations inside the limits."""
    robot = load_robot(robot_name)
    warm_up(robot)                 # the kernels loaded before timing, as the node does
    params = PsoParams.preset(preset, **overrides)
    rng = np.random.default_rng(seed)
    configurations = rng.uniform(robot.lower, robot.upper, (count, robot.dof))
    solver = IkSolver(robot, params, rng=seed + 1, position_tolerance=tolerances[0],
                      orientation_tolerance=tolerances[1])
    results = [solver.solve(robot.fk(q)) for q in configurations]
    solved = [r for r in results if r.success]
    times = [r.solve_time for r in results]
    lines = [f"### {robot.name.upper()}, {count} random reachable poses, no seed, `{preset}` "
             f"preset ({params.objective} objective)", "",
             "| Solved | Median time [ms] | 90th pct time [ms] | Median generations | "
             "Median pos. error [mm] | Median ori. error [rad] |", "|---|---|---|---|---|---|",
             f"| {len(solved)}/{count} ({100 * len(solved) / count:.0f} %) | "
             f"{1000 * statistics.median(times):.3g} | {1000 * np.percentile(times, 90):.3g} | "
             f"{statistics.median(r.generations for r in results):.0f} | "
             f"{1000 * statistics.median(r.position_error for r in results):.2E} | "
             f"{statistics.median(r.orientation_error for r in results):.2E} |"]
    return "\n".join(lines) + "\n"


def run_experiment(robot_name, objective, preset, runs, seed, plots, overrides, progress,
                   tolerances: tuple[float, float] = PAPER_TOLERANCES):
    robot = load_robot(robot_name)
    warm_up(robot)                 # the kernels loaded before timing, as the node does
    if robot.home is None:       # e.g. a URDF robot: the square starts at the home pose
        raise SystemExit(f"pso-ik-bench: robot {robot.name!r} has no home configuration to start "
                         f"the square from; use --random-poses N")
    params = PsoParams.preset(preset, **overrides)
    if objective is not None:
        params = dataclasses.replace(params, objective=objective)
    objective = params.objective
    results = []
    iterator = range(runs)
    if progress:
        from tqdm import tqdm
        iterator = tqdm(iterator, desc=f"{robot_name} {objective} {preset}", unit="run",
                        file=sys.stderr)
    for i in iterator:
        results.append(run_trajectory(robot, params, seed + i, tolerances))
    text = report(robot.name, objective, preset, results)
    if plots:
        figures = plot_runs(robot, results, objective, preset, Path(plots))
        text += "\nFigures: " + ", ".join(f"`{f.name}`" for f in figures) + "\n"
    return text


def main(argv=None) -> int:
    """The paper tables (``pso-ik-bench peers`` and ``paths``: see :func:`.cli.main`)."""
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="pso-ik-bench", description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="sia20d", help="built-in name or robot YAML path")
    parser.add_argument("--objective", default=None, help="default: the preset's",
                        choices=["quaternion", "matrix", "quaternion_invariant"])
    parser.add_argument("--preset", default="paper", choices=["paper", "default"])
    parser.add_argument("--runs", type=int, default=30, help="trajectory runs (default 30)")
    parser.add_argument("--seed", type=int, default=0,
                        help="random seed of run 1 (run k: seed+k-1)")
    parser.add_argument("--desired-error", type=float, default=None,
                        help="override the preset's stop threshold [cost units]")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a PsoParams field, e.g. --set inertia_min=0 (repeatable)")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures to DIR")
    parser.add_argument("--output", metavar="FILE",
                        help="also write the tables to FILE (markdown)")
    parser.add_argument("--all", action="store_true",
                        help="both robots (x quaternion and matrix objectives for --preset paper)")
    parser.add_argument("--random-poses", type=int, metavar="N",
                        help="solve N random reachable poses with no seed instead of the square")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--tolerances", type=float, nargs=2, default=PAPER_TOLERANCES,
                        metavar=("POSITION_M", "ORIENTATION_RAD"),
                        help="success test (default 1e-4 1e-3: 0.1 mm, the repeatability the "
                             "paper cites; the solver's own default is 1e-6 1e-5)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs must be >= 1")
    try:
        overrides = parse_overrides(args.set)
        if args.desired_error is not None:
            overrides["desired_error"] = args.desired_error
        PsoParams.preset(args.preset, **overrides)
    except (ValueError, TypeError) as exc:
        parser.error(str(exc))
    robots = ROBOTS if args.all else (args.robot,)
    objectives = (("quaternion", "matrix") if args.all and args.preset == "paper"
                  else (args.objective,))
    combos = [(r, o) for r in robots for o in objectives]
    command = "pso-ik-bench " + " ".join(sys.argv[1:] if argv is None else argv)
    header = f"`{command}`\n\n{machine_line()}\n"
    print(header, flush=True)
    texts = [header]
    for robot_name, objective in combos:
        if args.random_poses:
            if objective is not None:
                overrides["objective"] = objective
            text = random_poses_report(robot_name, args.preset, args.random_poses, args.seed,
                                       overrides, tuple(args.tolerances))
            print(text, flush=True)
            texts.append(text)
            continue
        text = run_experiment(robot_name, objective, args.preset, args.runs, args.seed,
                              args.plots, overrides, not args.no_progress,
                              tuple(args.tolerances))
        print(text, flush=True)
        texts.append(text)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text("\n".join(texts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
