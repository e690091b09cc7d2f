"""The dual report: the done-when check, one row per solver (solve rate, times, error per tip
by our FK, clearance), how each solver was set up, the carried-object part, and the run time."""
from __future__ import annotations

import math
import statistics

import numpy as np

from ..common import percentiles_ms, run_time_line
from ..peers.checks import Setup
from ..peers.report import versions_line
from .carry import (COMPLETABLE, DEAD_END, FEASIBLE_S, HELD, NONE, START_TOLERANCE, TRIED,
                    CarryRun)
from .measure import DualRow
from .solvers import ARM_OURS, ARM_TRAC_IK, OURS, PLACO

DONE_RATE = 0.995            # issue 24: >= 99.5 % solved
DONE_MEDIAN = 0.002          # [s] at a median <= 2 ms


def _tip_errors(row: DualRow, k: int) -> str:
    """Tip k's position [mm] and orientation [mrad] errors, ``median / max`` over the answers
    with joints; – when none."""
    position = [e[k] for e in row.position_errors if np.isfinite(e[k])]
    angle = [e[k] for e in row.orientation_errors if np.isfinite(e[k])]
    if not position:
        return "–"
    return (f"{1e3 * statistics.median(position):.2g} / {1e3 * max(position):.2g} mm; "
            f"{1e3 * statistics.median(angle):.2g} / {1e3 * max(angle):.2g} mrad")


def _clearance(row: DualRow) -> str:
    values = [c for c in row.clearance if np.isfinite(c)]
    if not values:
        return "–"
    return f"{1e3 * min(values):.3g} / {1e3 * statistics.median(values):.3g} mm"


def collisions(row: DualRow) -> int:
    """Answers at clearance <= 0 by the model (solved or not)."""
    return int(sum(c <= 0 for c in row.clearance if np.isfinite(c)))


def solved_and_clear(row: DualRow) -> int:
    """Solved answers not in collision (every solved one without a model)."""
    return int(sum(ok and not c <= 0 for ok, c in zip(row.success, row.clearance)))


def failures(row: DualRow) -> str:
    """The unsolved answers by kind, by our judge: no joints, or by the worst tip's error
    (within 1 mm and 1 mrad: a near miss; beyond: far); those outside our limits are in the
    note."""
    kinds = {"no joints": 0, "near miss (<= 1 mm, 1 mrad)": 0, "far (> 1 mm or 1 mrad)": 0}
    for ok, p, a in zip(row.success, row.position_errors, row.orientation_errors):
        if ok:
            continue
        if not np.all(np.isfinite(p)):
            kinds["no joints"] += 1
        elif np.max(p) <= 1e-3 and np.max(a) <= 1e-3:
            kinds["near miss (<= 1 mm, 1 mrad)"] += 1
        else:
            kinds["far (> 1 mm or 1 mrad)"] += 1
    return ", ".join(f"{n} {k}" for k, n in kinds.items() if n) or "none"


def results_table(rows: list[DualRow]) -> str:
    tips = rows[0].tips if rows else ()
    lines = ["| Solver | Solved | Median [ms] | p90 [ms] | " +
             " | ".join(f"{tip}: median / max" for tip in tips) +
             " | Clearance: min / median | In collision | Solved and clear | Unsolved | Note |",
             "|---|---|---|---|" + "---|" * len(tips) + "---|---|---|---|---|"]
    for r in rows:
        if r.status != "ok" or not r.poses:
            note = r.status if r.status != "ok" else "no targets"
            lines.append(f"| {r.solver} | – | – | – | " + "– | " * len(tips) +
                         f"– | – | – | – | {note} |")
            continue
        median, p90 = percentiles_ms(r.times, (50, 90))
        notes = []
        if r.no_answer:
            notes.append(f"{r.no_answer} returned no joints")
        if r.outside_limits:
            notes.append(f"{r.outside_limits} outside our limits")
        if r.unsolved_why:
            notes.append("unsolved, the solver's reason: " + ", ".join(
                f"{n} {why}" for why, n in sorted(r.unsolved_why.items())))
        lines.append(f"| {r.solver} | {r.solved}/{r.poses} ({100 * r.solved / r.poses:.1f} %) | "
                     f"{median:.3g} | {p90:.3g} | " +
                     " | ".join(_tip_errors(r, k) for k in range(len(tips))) +
                     f" | {_clearance(r)} | {collisions(r)} | {solved_and_clear(r)} | "
                     f"{failures(r) if r.solved < r.poses else '–'} | {'; '.join(notes)} |")
    return "\n".join(lines)


def done_when(rows: list[DualRow]) -> str:
    """Issue 24's dual-target line, with the numbers: ours >= 99.5 % at a median <= 2 ms, a
    solve rate >= placo's and both per-arm workarounds', at a median <= placo's."""
    find = {r.solver: r for r in rows if r.status == "ok" and r.poses}
    ours = find.get(OURS)
    if ours is None:
        return ("Done when (issue 24, dual targets): **not judged** (ours has no row in this "
                "run).")
    median = statistics.median(ours.times)
    checks = [(f"ours solved {ours.solved}/{ours.poses} (needed >= {100 * DONE_RATE:g} %)",
               ours.solved >= DONE_RATE * ours.poses),
              (f"median {1e3 * median:.3g} ms (needed <= {1e3 * DONE_MEDIAN:g} ms)",
               median <= DONE_MEDIAN)]
    if any(np.isfinite(c) for c in ours.clearance):
        clear = solved_and_clear(ours)
        checks.insert(1, (f"ours solved and clear (clearance > 0 by the model) {clear}/"
                          f"{ours.poses} (stricter than the issue; needed >= "
                          f"{100 * DONE_RATE:g} %)", clear >= DONE_RATE * ours.poses))
    for name in (PLACO, ARM_OURS, ARM_TRAC_IK):
        peer = find.get(name)
        if peer is None:
            checks.append((f"{name}: no row", False))
            continue
        checks.append((f"{name} solved {peer.solved}/{peer.poses}", ours.solved >= peer.solved))
        if name == PLACO:
            theirs = statistics.median(peer.times)
            checks.append((f"placo's median {1e3 * theirs:.3g} ms", median <= theirs))
    verdict = "HOLDS" if all(ok for _, ok in checks) else "does NOT hold"
    return "\n".join([f"Done when (issue 24, dual targets): \"≥ 99.5 % solved at 1 µm / 1e-5 rad "
                      f"on both tips, median ≤ 2 ms; the solve rate ≥ placo's and the per-arm "
                      f"workaround's, at a median ≤ placo's\": **{verdict}**.", ""] +
                     [f"- {text}: {'holds' if ok else 'does NOT hold'}." for text, ok in checks])


def setup_list(setups: list[Setup]) -> str:
    lines = []
    for s in setups:
        check = s.status if s.status != "ok" else (
            f"FK within {s.fk_gap:.1g} of ours" if s.fk_gap else "FK agrees exactly")
        lines.append(f"- **{s.solver}**" + (f" ({s.version})" if s.version else "") +
                     (f": {s.note}" if s.note else "") + f". {check}.")
    return "\n".join(lines)


def _worst(results, attribute: str) -> str:
    values = [getattr(r, attribute) for r in results if np.isfinite(getattr(r, attribute)[0])]
    if not values:
        return "–"
    return (f"{1e3 * max(v[0] for v in values):.3g} mm; "
            f"{math.degrees(max(v[1] for v in values)):.3g}°")


def _stops(results) -> str:
    """Where the incomplete plans stopped, what the bench found there
    (:func:`.carry.stop_diagnosis`) and what the planner said."""
    stopped = [r for r in results if r.failed_point >= 0]
    if not stopped:
        return "–"
    points = ", ".join(str(r.failed_point) for r in stopped)
    found = _counts(r.failed_point_kind for r in stopped)
    said = _counts(stop_kind(r.message) for r in stopped)
    return f"at points {points}; the bench found: {found}; the planner said: {said}"


def _counts(words) -> str:
    counts: dict[str, int] = {}
    for w in words:
        counts[w] = counts.get(w, 0) + 1
    return ", ".join(f"{n} {w}" for w, n in counts.items())


STOP_KINDS = (("every solution found collides", "only solutions inside the collision margin"),
              ("solved only by a far solution", "solved only farther than max_joint_step"),
              ("no solution", "no solution near the last point"),
              ("the relative pose strays", "an edge that does not hold the grasp"),
              ("it collides", "an edge in collision"))


def stop_kind(message: str) -> str:
    """What the planner said of where it stopped, in a few words (its message, classified)."""
    for words, kind in STOP_KINDS:
        if words in message:
            return kind
    return "other"


def carry_table(run: CarryRun) -> list[str]:
    text = ["| Path | Completed | Relative error at the waypoints: max | Between them: max | "
            f"Held within {1e3 * HELD[0]:g} mm / {math.degrees(HELD[1]):g}° | Largest joint "
            "step [rad] | Inserted rows | Plan time median / p90 [ms] | Clearance min [mm] | "
            "Collisions | Incomplete: stopped |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for kind in dict.fromkeys(r.kind for r in run.results):
        mine = [r for r in run.results if r.kind == kind]
        done = sum(r.completed for r in mine)
        held = sum(r.held() for r in mine)
        steps = [r.largest_step for r in mine if np.isfinite(r.largest_step)]
        median, p90 = percentiles_ms([r.plan_time for r in mine], (50, 90))
        clear = [r.clearance for r in mine if np.isfinite(r.clearance)]
        clearance = f"{1e3 * min(clear):.3g}" if clear else "–"
        hits = sum(r.collisions for r in mine)
        inserted = sum(r.inserted for r in mine)
        text.append(f"| {kind} | {done}/{len(mine)} | {_worst(mine, 'point_relative')} | "
                    f"{_worst(mine, 'between_relative')} | {held}/{len(mine)} | "
                    f"{max(steps) if steps else math.nan:.3g} | {inserted} | "
                    f"{median:.3g} / {p90:.3g} | {clearance} | {hits} | {_stops(mine)} |")
    return text


def carry_done_when(run: CarryRun) -> str:
    """Issue 24's carried-object line, with the numbers: the relative pose within 0.5 mm / 0.5°
    at every planned waypoint and between them (incomplete plans: their planned prefix), 0
    collisions, and no incomplete plan where a complete path exists in another branch
    (:func:`.carry.stop_diagnosis`: the planner's miss)."""
    results = run.results
    if run.status != "ok" or not results:
        return "Done when (issue 24, carried object): **not judged** (no paths in this run)."
    done = sum(r.completed for r in results)
    # a plan whose first row is away from the start (another family of solutions) is not
    # published by the node: the move there would let go of the object (it is judged too, and
    # counted apart); the held and collision lines are of the plans the node publishes
    away = [r for r in results if r.solved and not r.first_step <= START_TOLERANCE]
    shown = [r for r in results if r not in away]
    held = sum(r.held_rows() for r in shown)
    hits = sum(r.collisions for r in shown)
    stopped = [r for r in results if not r.completed]
    kinds = {kind: sum(r.failed_point_kind == kind for r in stopped)
             for kind in (COMPLETABLE, DEAD_END, NONE)}
    steps = [r.first_step for r in away]
    checks = [(f"held within {1e3 * HELD[0]:g} mm / {math.degrees(HELD[1]):g}° from the start, "
               f"at every planned waypoint and between them: {held}/{len(shown)} of the paths "
               f"the node publishes (worst at the waypoints {_worst(shown, 'point_relative')}, "
               f"between {_worst(shown, 'between_relative')})", held == len(shown)),
              (f"{hits} rows or samples in collision in them", hits == 0),
              (f"{len(away)} plans start away from the start (their first row "
               + (f"{min(steps):.3g}-{max(steps):.3g} rad off: another family of solutions; "
                  f"the move there lets go of the object: worst "
                  f"{_worst(away, 'between_relative')}, "
                  f"{sum(r.collisions for r in away)} rows or samples in collision)"
                  if away else "none)")
               + "; the node answers such a plan without a trajectory", True),
              (f"completed from the start {done}/{len(results)}; of the {len(stopped)} "
               f"others, {sum(r.failed_point < 0 for r in stopped)} complete only from "
               f"another family, and of the incomplete, "
               f"{kinds[COMPLETABLE]} stopped where a complete path exists in another branch "
               f"(the planner's miss), {kinds[DEAD_END]} at a dead end (clear solutions there, "
               f"none of {TRIED} planned on reaches both ends), {kinds[NONE]} where no clear "
               f"solution was found in {FEASIBLE_S:g} s of random starts",
               kinds[COMPLETABLE] == 0)]
    verdict = "HOLDS" if all(ok for _, ok in checks) else "does NOT hold"
    return "\n".join([f"Done when (issue 24, carried object): \"relative pose held within 0.5 "
                      f"mm / 0.5° at every point and between points, with 0 collisions\": "
                      f"**{verdict}**.", ""] +
                     [f"- {text}: {'holds' if ok else 'does NOT hold'}." for text, ok in checks])


def carry_section(run: CarryRun | None, method: str) -> list[str]:
    """The carried-object part: its method, the done-when check, one row per path kind (or
    why not run)."""
    if run is None:
        return []
    text = ["## Carried object", "", method.strip(), ""]
    if run.status != "ok":
        return text + [f"Not measured: {run.status}.", ""]
    return text + [carry_done_when(run), ""] + carry_table(run) + [""]


def markdown(command: str, method: str, rows: list[DualRow], setups: list[Setup],
             seconds: float, collision_note: str, carry: CarryRun | None = None,
             carry_method: str = "") -> str:
    """The whole page; ``method``: the bench's docstring; ``collision_note``: which collision
    model judged the clearance (or that none did)."""
    text = [f"`{command}`", "", versions_line(setups) + ".", "", method.strip(), "",
            f"Collision model: {collision_note}", "", "## Dual targets", "", done_when(rows), "",
            results_table(rows), "", "Errors by our FK over every answer with joints (median / "
            "max); clearance by the collision model over the answers.", "", "Solvers:", "",
            setup_list(setups), ""]
    text += carry_section(carry, carry_method)
    text.append(run_time_line(seconds))
    return "\n".join(text) + "\n"
