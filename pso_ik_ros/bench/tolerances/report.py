"""The tolerances report: the done-when check, one row per robot x pose set x solver, the spin
grid's counts and times, how each solver was set up, and the run time."""
from __future__ import annotations

import statistics

import numpy as np

from ..common import ROBOTS, machine_line, percentiles_ms, run_time_line
from ..peers.checks import Setup
from ..peers.report import versions_line
from .measure import OURS_TOLERANCE, SOLVERS, TRAC_GRID, ToleranceRow
from .paths_report import sections

DONE_TIME_RATIO = 0.5      # ours' median time at most this times the spin grid's


def _span(values) -> str:
    """``median / max`` of ``values`` in 2 significant digits; – when none."""
    return f"{statistics.median(values):.2g} / {max(values):.2g}" if values else "–"


def _outside(row: ToleranceRow, solved_only: bool) -> str:
    """The distance outside the tolerance, ``median / max`` of position [m] and angle [rad]."""
    keep = [ok or not solved_only for ok in row.success]
    position = [v for v, k in zip(row.position_errors, keep) if k]
    angle = [v for v, k in zip(row.orientation_errors, keep) if k]
    return f"{_span(position)} m; {_span(angle)} rad" if position else "–"


def results_table(rows: list[ToleranceRow]) -> str:
    lines = ["| Robot | Set | Solver | Solved | Median [ms] | p90 [ms] | Outside the tolerance, "
             "solved: median / max | Outside, all answers: median / max | Note |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.status != "ok" or not r.poses:
            note = r.status if r.status != "ok" else "no targets"
            lines.append(f"| {r.robot} | {r.targets} | {r.solver} | – | – | – | – | – | "
                         f"{note} |")
            continue
        median, p90 = percentiles_ms(r.times, (50, 90))
        notes = []
        if r.no_answer:
            notes.append(f"{r.no_answer} returned no joints")
        if r.outside_limits:
            notes.append(f"{r.outside_limits} outside our limits")
        lines.append(f"| {r.robot} | {r.targets} | {r.solver} | {r.solved}/{r.poses} "
                     f"({100 * r.solved / r.poses:.1f} %) | {median:.3g} | {p90:.3g} | "
                     f"{_outside(r, True)} | {_outside(r, False)} | {'; '.join(notes)} |")
    return "\n".join(lines)


def grid_table(rows: list[ToleranceRow], grid: int) -> str:
    """The spin grid per robot and set: the solves until the first answer and the times."""
    lines = [f"| Robot | Set | N | Solves until the first answer: median / p90 / max | "
             f"Time until it [ms]: median / p90 | All {grid} angles [ms]: median / p90 / max |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        if r.solver != TRAC_GRID or r.status != "ok" or not r.tries:
            continue
        until = percentiles_ms(r.times, (50, 90))
        every = percentiles_ms(r.all_times, (50, 90, 100))
        lines.append(f"| {r.robot} | {r.targets} | {grid} | {np.median(r.tries):g} / "
                     f"{np.percentile(r.tries, 90):g} / {max(r.tries)} | "
                     f"{until[0]:.3g} / {until[1]:.3g} | "
                     f"{every[0]:.3g} / {every[1]:.3g} / {every[2]:.3g} |")
    return "\n".join(lines)


def done_when(rows: list[ToleranceRow]) -> str:
    """Issue 23's line: single poses with a free spin, our solve rate >= the spin-grid
    TRAC-IK's at <= 1/2 its median time, on both robots; whether it holds, with the numbers."""
    find = {(r.robot, r.targets, r.solver): r for r in rows if r.status == "ok" and r.poses}
    verdicts, lines = [], []
    for robot in ROBOTS:
        ours, grid = (find.get((robot, "free-spin", name)) for name in (OURS_TOLERANCE, TRAC_GRID))
        if ours is None or grid is None:
            missing = OURS_TOLERANCE if ours is None else TRAC_GRID
            lines.append(f"- {robot}: not judged ({missing} has no free-spin row in this run).")
            verdicts.append(False)
            continue
        mine, theirs = statistics.median(ours.times), statistics.median(grid.times)
        holds = ours.solved >= grid.solved and mine <= DONE_TIME_RATIO * theirs
        verdicts.append(holds)
        lines.append(f"- {robot}: solved {ours.solved}/{ours.poses} against "
                     f"{grid.solved}/{grid.poses}; median {1e3 * mine:.3g} ms against "
                     f"{1e3 * theirs:.3g} ms (ratio {mine / theirs:.2f}, needed <= "
                     f"{DONE_TIME_RATIO:g}): {'holds' if holds else 'does NOT hold'}.")
    verdict = "HOLDS" if all(verdicts) else "does NOT hold"
    return "\n".join([f"Done when (issue 23): \"single poses with a free spin: our solve rate >= "
                      f"the spin-grid TRAC-IK's, at <= 1/2 its median time, on both robots\": "
                      f"**{verdict}**.", ""] + lines)


def setup_list(setups: list[Setup]) -> str:
    """One line per solver and setting (ours with a tolerance: one per region), with the FK
    check per robot."""
    lines = []
    order = sorted(dict.fromkeys((s.solver, s.note) for s in setups),
                   key=lambda pair: SOLVERS.index(pair[0]) if pair[0] in SOLVERS else len(SOLVERS))
    for name, note in order:
        mine = [s for s in setups if s.solver == name and s.note == note]
        checks = "; ".join(
            f"{s.robot}: " + (s.status if s.status != "ok" else
                              f"FK within {s.fk_gap:.1g} of ours" if s.fk_gap else
                              "FK agrees exactly") for s in mine)
        version = next((s.version for s in mine if s.version), "")
        lines.append(f"- **{name}**" + (f" ({version})" if version else "") +
                     (f": {note}" if note else "") + f". {checks}.")
    return "\n".join(lines)


def markdown(command: str, method: str, rows: list[ToleranceRow], setups: list[Setup],
             grid: int, seconds: float, paths=None, paths_method: str = "") -> str:
    """The whole page; ``method``: the bench's docstring; ``seconds``: the run time;
    ``paths``: the paths part's :class:`.planning.PathsRun` (None: not run), ``paths_method``
    its docstring."""
    text = [f"`{command}`", "", versions_line(setups) if setups else machine_line() + ".", "",
            method.strip(), ""]
    if rows:
        text += ["## Single poses", "", done_when(rows), "", results_table(rows), "",
                 f"The spin grid (TRAC-IK at N = {grid} spins of each target, every "
                 f"{360 / grid:.3g}°, in turn until one answers; all N are solved to time the "
                 f"worst case):", "", grid_table(rows, grid), "", "Solvers:", "",
                 setup_list(setups), ""]
    if paths is not None:
        text += sections(paths, paths_method) + [""]
    text.append(run_time_line(seconds))
    return "\n".join(text) + "\n"
