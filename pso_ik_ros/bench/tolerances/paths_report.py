"""The paths part of the tolerances page: the seams free against fixed, why the fixed ones
fail, the Descartes-style grid against ours on the same seams, the box scenes, and the three
done-when lines computed."""
from __future__ import annotations

import statistics
from collections import Counter

import numpy as np

from ..common import ROBOTS
from .cases import SEAM_FAMILIES
from .planning import (AROUND, FAILED, GRID, OURS_FIXED, OURS_FREE, THROUGH, UNCHECKED,
                       PathsRun, reason_kind)

DONE_SHARE = 0.9           # of the seams failing fixed, at least this share complete free
DONE_GRID_RATIO = 0.2      # ours' median plan time at most this times the grid's


def _of(outcomes, robot=None, family=None, planner=None, indices=None):
    return [o for o in outcomes if (robot is None or o.robot == robot)
            and (family is None or o.family == family)
            and (planner is None or o.planner == planner)
            and (indices is None or o.index in indices)]


def _ms(values, q) -> str:
    return f"{1e3 * np.percentile(values, q):.3g}" if values else "–"


def _count(outcomes) -> str:
    done = sum(o.complete for o in outcomes)
    verified = sum(o.verified for o in outcomes)
    return f"{done}/{len(outcomes)} ({verified} verified)" if outcomes else "–"


def seam_table(run: PathsRun) -> str:
    lines = ["| Robot | Family | Seams kept (drawn) | Planner | Complete (verified) | Largest "
             "joint step: median / max [rad] | Plan time: median / p90 [ms] | Points outside: "
             "max [m; rad] | Edge samples: max deviation [mm; rad] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for robot in ROBOTS:
        for family in SEAM_FAMILIES:
            if (robot, family) not in run.drawn:
                continue
            for planner in (OURS_FIXED, OURS_FREE):
                rows = _of(run.seams, robot, family, planner)
                if not rows:
                    continue
                steps = [o.largest_step for o in rows]
                times = [o.seconds for o in rows]
                lines.append(
                    f"| {robot} | {family} | {len(rows)} ({run.drawn[robot, family]}) | "
                    f"{planner} | {_count(rows)} | {statistics.median(steps):.3g} / "
                    f"{max(steps):.3g} | {_ms(times, 50)} / {_ms(times, 90)} | "
                    f"{max(o.point_position for o in rows):.2g}; "
                    f"{max(o.point_angle for o in rows):.2g} | "
                    f"{1e3 * max(o.edge_position for o in rows):.2g}; "
                    f"{max(o.edge_angle for o in rows):.2g} |")
    return "\n".join(lines)


def failure_table(run: PathsRun) -> str:
    """Per robot and family: the seams the fixed plan does not complete, the kinds of its
    reasons, the joint at a limit at its last point, and how many complete free."""
    lines = ["| Robot | Family | Fail fixed | The fixed plan's reason (numbers as #): count | "
             "Last point reached has a joint within 0.05 rad of a limit | Of those, complete "
             "free (verified) |", "|---|---|---|---|---|---|"]
    for robot in ROBOTS:
        for family in SEAM_FAMILIES:
            fixed = _of(run.seams, robot, family, OURS_FIXED)
            if not fixed:
                continue
            failed = [o for o in fixed if not o.complete]
            kinds = Counter(reason_kind(o.reason) for o in failed)
            joints = Counter(o.at_limit for o in failed if o.at_limit)
            free = {o.index: o for o in _of(run.seams, robot, family, OURS_FREE)}
            opened = [free[o.index] for o in failed if o.index in free]
            lines.append(
                f"| {robot} | {family} | {len(failed)}/{len(fixed)} | "
                + ("; ".join(f"\"{k}\": {c}" for k, c in kinds.most_common()) or "–") + " | "
                + (", ".join(f"joint {j}: {c}" for j, c in sorted(joints.items())) or "none")
                + f" | {sum(o.complete for o in opened)}/{len(opened)} "
                  f"({sum(o.verified for o in opened)} verified) |")
    return "\n".join(lines)


def grid_table(run: PathsRun) -> str:
    lines = ["| Robot | Family | Seams | Planner | Complete (verified) | Plan time: median / "
             "p90 / total [s] | Peak traced memory: median [MB] (seams traced) | IK calls; "
             "nodes in the graph: median |", "|---|---|---|---|---|---|---|---|"]
    for robot in ROBOTS:
        for family in SEAM_FAMILIES:
            grid = _of(run.seams, robot, family, GRID)
            if not grid:
                continue
            indices = {o.index for o in grid}
            for planner in (OURS_FREE, GRID):
                rows = _of(run.seams, robot, family, planner, indices)
                times = [o.seconds for o in rows]
                peaks = [o.peak_bytes for o in rows if o.peak_bytes is not None]
                memory = (f"{statistics.median(peaks) / 1e6:.3g} ({len(peaks)})" if peaks
                          else "–")
                work = (f"{statistics.median(o.calls for o in rows):g}; "
                        f"{statistics.median(o.nodes for o in rows):g}" if planner == GRID
                        else "–")
                lines.append(f"| {robot} | {family} | {len(rows)} | {planner} | "
                             f"{_count(rows)} | {np.median(times):.3g} / "
                             f"{np.percentile(times, 90):.3g} / {sum(times):.3g} | {memory} | "
                             f"{work} |")
    return "\n".join(lines)


def box_table(run: PathsRun) -> str:
    lines = ["| Robot | Planner | Scenes | Goes around | Fails at a named pose (naming the "
             "box) | Complete, a check failed | Goes through | Plan time: median / p90 [ms] |",
             "|---|---|---|---|---|---|---|---|"]
    for robot in ROBOTS:
        for planner in (OURS_FIXED, OURS_FREE):
            rows = _of(run.boxes, robot, None, planner)
            if not rows:
                continue
            kinds = Counter(o.outcome for o in rows)
            named = sum(o.outcome == FAILED and "box" in o.reason for o in rows)
            times = [o.seconds for o in rows]
            lines.append(f"| {robot} | {planner} | {len(rows)} | {kinds[AROUND]} | "
                         f"{kinds[FAILED]} ({named}) | {kinds[UNCHECKED]} | {kinds[THROUGH]} | "
                         f"{_ms(times, 50)} / {_ms(times, 90)} |")
    return "\n".join(lines)


def done_when(run: PathsRun) -> str:
    """Issue 23's three paths lines, each computed: holds or not, with the numbers."""
    text = []
    # 1. seams failing fixed that complete free
    failing, opened, lines = 0, 0, []
    for robot in ROBOTS:
        fixed = [o for o in _of(run.seams, robot, None, OURS_FIXED) if not o.complete]
        free = {(o.family, o.index): o for o in _of(run.seams, robot, None, OURS_FREE)}
        mine = sum(free[o.family, o.index].verified for o in fixed)
        failing, opened = failing + len(fixed), opened + mine
        if fixed:
            lines.append(f"- {robot}: {mine}/{len(fixed)} ({mine / len(fixed):.0%}).")
    share = opened / failing if failing else float("nan")
    holds = bool(failing) and share >= DONE_SHARE
    text += [f"Done when (issue 23): \"paths: >= 90 % of the paths that fail at the fixed spin "
             f"complete with it free, with every point and 0.02 rad edge sample inside the "
             f"tolerance\": {opened}/{failing} seams ({share:.1%}) complete free and verified: "
             f"**{'HOLDS' if holds else 'does NOT hold'}**" +
             ("" if failing else " (no seam failed fixed in this run)") + ".", ""] + lines + [""]
    # 2. box scenes
    around = {p: sum(o.outcome == AROUND for o in _of(run.boxes, None, None, p))
              for p in (OURS_FIXED, OURS_FREE)}
    through = sum(o.outcome == THROUGH for o in run.boxes)
    holds = bool(run.boxes) and around[OURS_FREE] > around[OURS_FIXED] and through == 0
    text += [f"Done when (issue 23): \"box scenes: more go around with the spin free than "
             f"fixed, and none goes through\": {around[OURS_FREE]} around free against "
             f"{around[OURS_FIXED]} fixed, {through} through: "
             f"**{'HOLDS' if holds else 'does NOT hold'}**.", ""]
    # 3. the grid
    verdicts, lines = [], []
    for robot in ROBOTS:
        grid = _of(run.seams, robot, None, GRID)
        if not grid:
            lines.append(f"- {robot}: not judged (no grid rows in this run).")
            verdicts.append(False)
            continue
        keys = {(o.family, o.index) for o in grid}
        ours = [o for o in _of(run.seams, robot, None, OURS_FREE) if (o.family, o.index) in keys]
        mine, theirs = (statistics.median(o.seconds for o in rows) for rows in (ours, grid))
        done_mine, done_theirs = (sum(o.verified for o in rows) for rows in (ours, grid))
        holds = done_mine >= done_theirs and mine <= DONE_GRID_RATIO * theirs
        verdicts.append(holds)
        lines.append(f"- {robot}: {done_mine}/{len(ours)} against {done_theirs}/{len(grid)} "
                     f"complete and verified; median plan {1e3 * mine:.3g} ms against "
                     f"{1e3 * theirs:.3g} ms (ratio {mine / theirs:.3f}, needed <= "
                     f"{DONE_GRID_RATIO:g}): {'holds' if holds else 'does NOT hold'}.")
    text += [f"Done when (issue 23): \"against the Descartes-style grid on the same paths: "
             f"equal or better completion, at <= 1/5 of its time\": "
             f"**{'HOLDS' if all(verdicts) else 'does NOT hold'}**.", ""] + lines
    return "\n".join(text)


def sections(run: PathsRun, method: str) -> list[str]:
    """The paths part's lines of the page."""
    s = run.settings
    return ["## Paths", "", method.strip(), "",
            f"Counts: {s['seams']} seams per family and robot (ours fixed and free), the first "
            f"{s['grid_seams']} of each also by the grid (N = {s['grid']} spins, "
            f"{s['solutions']} solutions each), the first {s['memory_seams']} of those traced "
            f"for memory; {s['boxes']} box scenes per robot.", "",
            done_when(run), "", "Seams:", "", seam_table(run), "",
            "The seams that fail at the fixed spin:", "", failure_table(run), "",
            "The Descartes-style grid against ours with a free spin, on the same seams:", "",
            grid_table(run), "", "The avoidance bench's box scenes, with avoidance:", "",
            box_table(run)]
