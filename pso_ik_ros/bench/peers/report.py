"""The peers report: the headline, one row per solver x robot x target set, how each solver was
set up, the conventions, the swarm loop's table, and the plot of solve rate against time."""
from __future__ import annotations

import statistics
from pathlib import Path

import numpy as np

from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE, machine_line, run_time_line
from .adapters import SLOW_SOLVERS, SOLVERS, distribution_version
from .checks import Setup
from .measure import SQUARE_ROUNDS, Row
from .swarm_loop import LoopRow


def _sci(values) -> str:
    return f"{statistics.median(values):.1e}" if values else "–"


def results_table(rows: list[Row], slow_targets: int) -> str:
    lines = ["| Solver | Robot | Targets | Poses | Solve rate | Median [ms] | p90 [ms] | "
             "Median pos. error [m] | Median ori. error [rad] | Note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.status != "ok":
            lines.append(f"| {r.solver} | {r.robot} | {r.targets} | – | – | – | – | – | – | "
                         f"{r.status} |")
            continue
        notes = []
        if r.solver in SLOW_SOLVERS and r.targets != "square":
            notes.append(f"first {slow_targets} targets only (slow)")
        if r.no_answer:
            notes.append(f"{r.no_answer} returned no joints")
        if r.outside_limits:
            notes.append(f"{r.outside_limits} outside our limits")
        ms = [1000 * t for t in r.times]
        rate = f"{r.solved}/{r.poses} ({100 * r.solved / r.poses:.0f} %)" if r.poses else "–"
        lines.append(
            f"| {r.solver} | {r.robot} | {r.targets} | {r.poses} | {rate} | "
            f"{statistics.median(ms):.3g} | {np.percentile(ms, 90):.3g} | "
            f"{_sci(r.position_errors)} | {_sci(r.orientation_errors)} | {'; '.join(notes)} |"
            if r.poses else f"| {r.solver} | {r.robot} | {r.targets} | 0 | – | – | – | – | – | |")
    return "\n".join(lines)


def headline_table(rows: list[Row]) -> str:
    """The figures the issue asks for, per robot: cold median and p90 of our default preset,
    ik_LM and TRAC-IK with their solve rates (ratios to ik_LM), the tool-down counts, and the
    tracked square's time per pose with its largest errors."""
    find = {(r.solver, r.robot, r.targets): r for r in rows if r.status == "ok" and r.poses}
    peers = ("default", "rtb-lm", "trac-ik")
    lines = ["| Robot | Cold median [ms]: " + " / ".join(peers) + " | Cold p90 [ms] | "
             "Cold solved | Tool-down solved | Square, default: ms per pose (mean, median), "
             "largest pos. [m] / ori. [rad] error |", "|---|---|---|---|---|---|"]

    def figure(statistic, set_name="random"):
        values = []
        for name in peers:
            row = find.get((name, robot, set_name))
            values.append(statistic(row) if row else None)
        return " / ".join("–" if v is None else v for v in values)

    for robot in dict.fromkeys(r.robot for r in rows):
        cells = [robot,
                 figure(lambda r: f"{1000 * statistics.median(r.times):.3g}"),
                 figure(lambda r: f"{1000 * np.percentile(r.times, 90):.3g}"),
                 figure(lambda r: f"{r.solved}/{r.poses}"),
                 figure(lambda r: f"{r.solved}/{r.poses}", "tool-down")]
        ours, lm = find.get(("default", robot, "random")), find.get(("rtb-lm", robot, "random"))
        if ours and lm:
            cells[1] += (f" (ours / ik_LM "
                         f"{statistics.median(ours.times) / statistics.median(lm.times):.2f})")
            cells[2] += (f" (ours / ik_LM "
                         f"{np.percentile(ours.times, 90) / np.percentile(lm.times, 90):.2f})")
        square = find.get(("default", robot, "square"))
        cells.append(f"{1000 * statistics.mean(square.times):.3g} / "
                     f"{1000 * statistics.median(square.times):.3g}; "
                     f"{max(square.position_errors):.2g} / {max(square.orientation_errors):.2g}, "
                     f"{square.solved}/{square.poses} within tolerance" if square else "–")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def loop_table(loops: list[LoopRow]) -> str:
    lines = ["| Robot | ours: run_swarm [µs/gen] | floor: compiled FK of the 50 particles [µs] | "
             "FK + paper cost [µs] | pyswarms [µs/iter] | paper [µs/gen] | paper / ours |",
             "|---|---|---|---|---|---|---|"]
    for row in loops:
        ps = "not available" if row.pyswarms_us is None else f"{row.pyswarms_us:.0f}"
        lines.append(f"| {row.robot} | {row.ours_us:.0f} | {row.fk_floor_us:.0f} | "
                     f"{row.fk_cost_us:.0f} | "
                     f"{ps} | {row.paper_us:.0f} | {row.paper_us / row.ours_us:.0f}× |")
    return "\n".join(lines)


def versions_line(setups: list[Setup]) -> str:
    libs = list(dict.fromkeys(s.version for s in setups if s.version))
    if libs:
        libs.append(distribution_version("scipy"))
    return machine_line() + ("; " + ", ".join(libs) if libs else "")


def setup_list(setups: list[Setup]) -> str:
    """One line per solver: its settings and the FK check (per robot)."""
    lines = []
    for name in dict.fromkeys(s.solver for s in setups):
        mine = [s for s in setups if s.solver == name]
        first = next((s for s in mine if s.note), mine[0])
        checks = "; ".join(
            f"{s.robot}: " + (s.status if s.status != "ok" else
                              f"FK within {s.fk_gap:.1g} of ours" if s.fk_gap else
                              "FK agrees exactly") for s in mine)
        lines.append(f"- **{name}**" + (f" ({first.version})" if first.version else "") +
                     (f": {first.note}" if first.note else "") + f". {checks}.")
    return "\n".join(lines)


def plot(rows: list[Row], path: Path) -> None:
    """Solve rate against median time per pose (log x), one point per solver x robot x set."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    markers = {"random": "o", "tool-down": "v", "square": "s"}
    names = list(dict.fromkeys(list(SOLVERS) + [r.solver for r in rows]))
    colours = {name: f"C{i % 10}" for i, name in enumerate(names)}      # fixed per solver
    fig, ax = plt.subplots(figsize=(9, 5))
    seen = set()
    for r in rows:
        if r.status != "ok" or not r.poses:
            continue
        label = r.solver if r.solver not in seen else None
        seen.add(r.solver)
        ax.scatter(1000 * statistics.median(r.times), 100 * r.solved / r.poses,
                   marker=markers.get(r.targets, "o"), color=colours[r.solver], label=label,
                   s=60 if r.robot == "sda20d" else 35, alpha=0.8,
                   edgecolors="k" if r.robot == "sda20d" else "none")
    for set_name, marker in markers.items():
        ax.scatter([], [], marker=marker, color="grey", label=set_name)
    ax.set_xscale("log")
    ax.set(xlabel="median time per pose [ms] (log)", ylabel="solved [%]",
           title="IK peers: 1e-6 m / 1e-5 rad by our FK (large, outlined: SDA20D)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3, which="both")
    # outside: no point hidden
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


CONVENTIONS = """Conventions and settings (by construction, not measured):

- Seeds: every solver gets the same seed for a target: the mid-range configuration on the cold
  sets (what the node passes when a request has no seed and it has no solution yet), its own
  previous answer on the square (what the node passes on a path). Ours spends it as one row of
  its first batch beside the library starts.

- Tool-down targets put the tool straight down at positions the arm reaches with SOME
  orientation: many are not reachable pointing down, so no solver reaches 100 % there; the
  solve rates of the exact solvers (TRAC-IK, ik_LM) bound what is reachable.
- TRAC-IK: `pytracik.ik` takes the quaternion as x, y, z, w (ours is w, x, y, z); its URDF
  reader keeps joint limits in single precision (pi reads as 3.1415927410, outside our limits),
  so we hand it our limits with `set_joint_limits`. `eps` bounds each twist component, not the
  norm: 1e-6 / sqrt(3) per component keeps the position within 1e-6 m.
- ik_LM: `tol` bounds E = 1/2 e'e over the 6-vector error (m, rad), not the position: its
  default 1e-6 lets |e| reach 1.4e-3; 5e-13 = 1/2 (1e-6)^2 keeps |e| below 1e-6.
- pyswarms: the paper's w = 1 - 0.01 (g - 1) with no floor is set by replacing its options
  handler (its `lin_variation` strategy always ends at 0.4 when called from `optimize`);
  velocities start random inside the clamp (ours start at 0); no desired-error stop, so it
  always runs 300 iterations; the first particle is the seed on the square (the paper's elitism).
- The paper preset and pyswarms aim at a cost of 0.1 (0.1 mm, ~1 mrad), not at 1e-6 m: they are
  expected to fail this test; their errors show how far they get.
"""




def markdown(command: str, rows: list[Row], setups: list[Setup], loops: list[LoopRow] | None,
           targets: int, slow_targets: int, square_poses: int, seconds: float) -> str:
    """The whole markdown report; ``loops`` None: without the swarm loop's table; ``seconds``:
    the run time."""
    text = [f"`{command}`", "", versions_line(setups), "",
            f"Success: position error <= {POSITION_TOLERANCE:g} m and orientation error <= "
            f"{ORIENTATION_TOLERANCE:g} rad by our forward kinematics on the returned joints, "
            f"inside our joint limits. Times: wall clock (time.perf_counter) around each call. "
            f"Cold sets, solvers interleaved per pose: {targets} poses "
            f"({slow_targets} for paper and pyswarms), every solver seeded with the "
            f"mid-range configuration; square: {square_poses} poses tracked, each seeded "
            f"with the solver's previous answer, each solver tracking the whole square in turn, "
            f"{SQUARE_ROUNDS} times (so {SQUARE_ROUNDS * square_poses} poses).", "",
            "Headline:", "", headline_table(rows), "",
            results_table(rows, slow_targets), "", "Solvers:", "", setup_list(setups), "",
            CONVENTIONS]
    if loops is not None:
        text += ["", "Swarm loop, paper preset (50 particles, all 300 generations): µs per "
                 "generation; the paper's figure is its time per square / (generations x 100).",
                 "", loop_table(loops)]
    text += ["", run_time_line(seconds)]
    return "\n".join(text) + "\n"
