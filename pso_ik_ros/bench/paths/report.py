"""The paths report: the issue's targets checked for the graph, one row per robot, family and
tracker, the square and the long square, and the graph's cases that missed a target."""
from __future__ import annotations

import math

import numpy as np

from ..common import finite_median, machine_line, run_time_line
from .cases import LONG_POSES, Case, len_of
from .measure import Outcome
from .trackers import TRACKERS

# the targets
STEP_RATIO, STEP_MARGIN = 3.0, 0.02  # largest step <= 3 x the construction's + 0.02 rad
MAX_DEVIATION = 0.5e-3               # [m]
SQUARE_MS = 0.2                      # [ms per pose] the paper's square, graph
LONG_SECONDS = 2.0                   # [s] the long square's plan


def _f(value: float, digits: int = 3) -> str:
    return "–" if value is None or math.isnan(value) else f"{value:.{digits}g}"


def _max(values) -> float:
    return max(values) if values else math.nan


def within_step_bound(case: Case, outcome: Outcome) -> bool:
    """Complete, with the largest step <= STEP_RATIO x the construction's + STEP_MARGIN."""
    return outcome.complete and outcome.largest_step <= (
        STEP_RATIO * case.construction_step + STEP_MARGIN)


def within_deviation(outcome: Outcome) -> bool:
    """Complete, the tool within MAX_DEVIATION of the segments everywhere."""
    return outcome.complete and not outcome.deviation > MAX_DEVIATION


def cell_table(results) -> str:
    lines = ["| Robot | Family | Tracker | Completed | Complete, within the step bound | "
             "Within 0.5 mm | Largest step / construction's (median, max) | Tool deviation "
             "[mm] (median, max) | Joint length [rad] (median) | ms / pose (median) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (robot, family), cases in results["cases"].items():
        for tracker in TRACKERS:
            done = [(c, c.outcomes[tracker]) for c in cases if c.outcomes[tracker].complete]
            n = len(cases)
            built = family == "constructed"
            ratio = [o.largest_step / c.construction_step for c, o in done] if built else []
            deviation = [1e3 * o.deviation for _, o in done]
            bound = (f"{sum(within_step_bound(c, o) for c, o in done)}/{n}" if built
                     else "–")
            near = f"{sum(within_deviation(o) for _, o in done)}/{n}"
            steps = (f"{_f(finite_median(ratio))}, {_f(_max(ratio))}" if built else
                     f"({_f(finite_median([o.largest_step for _, o in done]))}, "
                     f"{_f(_max([o.largest_step for _, o in done]))} rad)")
            ms = [1e3 * c.outcomes[tracker].seconds / len_of(c, family) for c in cases]
            lines.append(f"| {robot} | {family} | {tracker} | {len(done)}/{n} | {bound} | "
                         f"{near} | {steps} | {_f(finite_median(deviation))}, "
                         f"{_f(_max(deviation))} | "
                         f"{_f(finite_median([o.length for _, o in done]))} | "
                         f"{_f(finite_median(ms))} |")
    return "\n".join(lines)


def circle_violations(cases, other: str) -> tuple[int, int, int, int, float, float]:
    """(cases ``other`` completed, of them the graph did not; cases both completed, of them the
    graph's largest step > the other's + 1e-9; the largest excess [rad] and ratio - 1)."""
    done = [c for c in cases if c.outcomes[other].complete]
    missed = [c for c in done if not c.outcomes["graph"].complete]
    both = [c for c in done if c.outcomes["graph"].complete]
    larger = [c for c in both if c.outcomes["graph"].largest_step
              > c.outcomes[other].largest_step + 1e-9]
    excess = [c.outcomes["graph"].largest_step - c.outcomes[other].largest_step for c in larger]
    ratio = [c.outcomes["graph"].largest_step / c.outcomes[other].largest_step - 1
             for c in larger]
    return len(done), len(missed), len(both), len(larger), _max(excess), _max(ratio)


def checks(results) -> str:
    lines = ["| Robot | Target | Measured | Pass |", "|---|---|---|---|"]

    def add(robot, target, measured, ok):
        lines.append(f"| {robot} | {target} | {measured} | {'yes' if ok else 'NO'} |")

    for (robot, family), cases in results["cases"].items():
        n = len(cases)
        graph = [(c, c.outcomes["graph"]) for c in cases]
        if family == "constructed":
            done = sum(o.complete for _, o in graph)
            add(robot, "constructed: graph completes 100 %", f"{done}/{n}", done == n)
            bound = sum(within_step_bound(c, o) for c, o in graph)
            worst = _max([o.largest_step / c.construction_step for c, o in graph if o.complete])
            add(robot, "constructed: largest step <= 3 x the construction's + 0.02 rad",
                f"{bound}/{n} (worst {_f(worst)} x)", bound == n)
            near = sum(within_deviation(o) for _, o in graph)
            worst = _max([1e3 * o.deviation for _, o in graph if o.complete])
            add(robot, "constructed: tool within 0.5 mm of the segment", f"{near}/{n} (worst "
                f"{_f(worst)} mm)", near == n)
        else:
            for other in ("greedy", "previous"):
                done, missed, both, larger, excess, ratio = circle_violations(cases, other)
                add(robot, f"circle: every case {other} completes, graph completes",
                    f"{missed} of {done} missed", missed == 0)
                by = (f" (by {excess:.2g} rad, +{100 * ratio:.2g} % at most)" if larger
                      else "")
                add(robot, f"circle: graph's largest step <= {other}'s (+ 1e-9 rad)",
                    f"{larger} of {both} larger{by}", larger == 0)
    for robot, cell in results["square"].items():
        ms, complete = cell["graph"]
        add(robot, f"paper's square from home: graph <= {SQUARE_MS:g} ms / pose",
            f"{ms:.3f} ms{'' if complete else ' (incomplete)'}", ms <= SQUARE_MS and complete)
    for robot, outcome in results["long"].items():
        add(robot, f"{LONG_POSES}-pose square: graph plans in <= {LONG_SECONDS:g} s",
            f"{outcome.seconds:.2f} s{'' if outcome.complete else ' (incomplete)'}",
            outcome.seconds <= LONG_SECONDS and outcome.complete)
    return "\n".join(lines)


def misses(results, limit: int = 40) -> str:
    """The graph's cases that missed a target: its path, where its largest step is, and the
    other trackers' largest steps."""
    lines = []
    for (robot, family), cases in results["cases"].items():
        for c in cases:
            o = c.outcomes["graph"]
            if family == "constructed":
                bad = not (within_step_bound(c, o) and within_deviation(o))
            else:
                bad = any((c.outcomes[x].complete and not o.complete) or (
                    o.complete and c.outcomes[x].complete
                    and o.largest_step > c.outcomes[x].largest_step + 1e-9)
                    for x in ("greedy", "previous"))
            if bad:
                lines.append(f"- {robot} {family} #{c.index}: {_describe(c, o)}")
    if len(lines) > limit:
        lines = lines[:limit] + [f"- … and {len(lines) - limit} more"]
    return "\n".join(lines) if lines else "None."


def _describe(c: Case, o: Outcome) -> str:
    """One missed case in words."""
    others = "; ".join(f"{x} {_state(c.outcomes[x])}" for x in ("previous", "greedy"))
    text = f"graph {_state(o)}"
    if o.q is not None and len(o.q) > 1:
        steps = np.max(np.abs(np.diff(o.q, axis=0)), axis=1)
        text += (f", largest step at edge {int(np.argmax(steps))} of {len(steps)}, median "
                 f"step {_f(float(np.median(steps)))} rad")
        if c.construction is not None:
            ratio = o.largest_step / c.construction_step
            gap = np.max(np.abs(o.q - c.construction[:len(o.q)]))
            text += (f" ({_f(ratio)} x the construction's); the path is up to {_f(gap)} rad "
                     f"from the construction's, which starts "
                     f"{_f(float(np.max(np.abs(c.construction[0] - c.start))))} rad from the "
                     f"start")
    return f"{text}; {others}. Graph: {o.note}"


def _state(o: Outcome) -> str:
    """Complete or not, the largest step and the tool deviation of one outcome."""
    what = "complete" if o.complete else f"incomplete ({o.poses} poses)"
    return (f"{what}, largest step {_f(o.largest_step)} rad, deviation "
            f"{_f(1e3 * o.deviation)} mm")


def square_table(results) -> str:
    lines = ["| Robot | " + " | ".join(TRACKERS) + " |", "|---" * (len(TRACKERS) + 1) + "|"]
    for robot, cell in results["square"].items():
        lines.append(f"| {robot} | " + " | ".join(
            f"{cell[t][0]:.3f}{'' if cell[t][1] else ' (incomplete)'}" for t in TRACKERS) + " |")
    return "\n".join(lines)


def long_table(results) -> str:
    lines = ["| Robot | Plan time [s] | ms / pose | Complete | Largest step [rad] | Tool "
             "deviation [mm] |", "|---|---|---|---|---|---|"]
    for robot, o in results["long"].items():
        lines.append(f"| {robot} | {o.seconds:.2f} | {1e3 * o.seconds / LONG_POSES:.3f} | "
                     f"{'yes' if o.complete else f'no ({o.poses} poses)'} | "
                     f"{_f(o.largest_step)} | {_f(1e3 * o.deviation)} |")
    return "\n".join(lines)


def markdown(results, command: str, seconds: float, load: str = "", method: str = "") -> str:
    """The whole markdown report; ``load``: what follows the machine line; ``method``: the
    bench's description (the package docstring's body); ``seconds``: the run time."""
    text = [f"`{command}`", "", machine_line() + load, "", method, "",
            "Checks (the issue's targets, for the graph):", "", checks(results), "",
            "Per robot, family and tracker (for a circle the step column is the largest step "
            "itself, in rad):", "", cell_table(results), "",
            "The paper's square from `home` (100 poses), ms per pose, median of 5 runs:", "",
            square_table(results), "",
            f"A {LONG_POSES}-pose square from `home` (side 0.25 m, 500 poses a side), the graph, "
            "median of 3 plans:", "", long_table(results), "",
            "The graph's cases that missed a target:", "", misses(results), "",
            run_time_line(seconds)]
    return "\n".join(text) + "\n"
