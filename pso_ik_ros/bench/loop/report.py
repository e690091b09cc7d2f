"""The loop report: the machine and the processes, the first starts' table (and the cold run's
kernel log lines), the loop's table per size, the problems and the notes."""
from __future__ import annotations

import platform
from typing import Sequence

import numpy as np

from ..common import finite_median, machine_line, percentiles_ms
from .execution import Execution, LoopRun
from .settings import (CONTROLLER_ACTION, LINE_LENGTH, LINE_POSES, NODE_ARGS, ROBOT, SETTLE,
                       SOLVE_TRY, WARMUP_LINE, Settings)
from .start import StartRun


def _s(value: float, digits: int = 2) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def start_rows(runs: Sequence[StartRun]) -> list[str]:
    """One table row per cache (the median over its runs)."""
    rows = []
    for cache in ("cold", "warm"):
        group = [r for r in runs if r.cache == cache]
        if not group:
            continue
        what = ("cold: fresh NUMBA_CACHE_DIR" if cache == "cold" else
                "warm: the shared cache") + (f", median of {len(group)}" if len(group) > 1
                                             else ", 1 run")
        waited = [r.path_waited for r in group if r.path_waited is not None]
        rows.append(
            f"| {what} | {_s(finite_median(r.ready for r in group))} | "
            f"{_s(finite_median(r.serving_log for r in group))} | "
            f"{_s(finite_median(r.first_solve for r in group))} | "
            f"{max(r.tries for r in group)} | {_s(finite_median(r.path for r in group))} | "
            f"{_s(finite_median(r.path_latency for r in group))} | "
            f"{_s(finite_median(waited)) if waited else 'no'} "
            f"({len(waited)} of {len(group)}) | "
            f"{_s(finite_median(r.stages_ready for r in group))} |")
    return rows


def loop_rows(executions: Sequence[Execution], sizes: Sequence[int]) -> list[str]:
    """(figure | one column per size) rows of parts 2 and 3."""
    by = {n: [e for e in executions if e.poses == n] for n in sizes}

    def ms(attr):
        cells = []
        for n in sizes:
            values = [getattr(e, attr) for e in by[n] if np.isfinite(getattr(e, attr))]
            if values:
                p50, p90 = percentiles_ms(values, (50, 90))
                cells.append(f"{p50:.0f} / {p90:.0f}")
            else:
                cells.append("-")
        return cells

    def stat(attr, scale, digits, how=("median", "max")):
        cells = []
        for n in sizes:
            values = [getattr(e, attr) * scale for e in by[n] if np.isfinite(getattr(e, attr))]
            parts = [f"{(np.median(values) if h == 'median' else max(values)):.{digits}g}"
                     for h in how] if values else ["-"]
            cells.append(" / ".join(parts))
        return cells

    remainder = []
    for n in sizes:
        values = [e.accepted - e.solve_time for e in by[n]
                  if np.isfinite(e.accepted) and np.isfinite(e.solve_time)]
        remainder.append(f"{percentiles_ms(values, (50,))[0]:.0f}" if values else "-")
    rows = [
        ("repeats executed (controller result SUCCESSFUL) / run",
         [f"{sum(e.executed for e in by[n])} / {len(by[n])}" for n in sizes]),
        ("**Path published -> controller goal accepted, status received here**, median / p90 "
         "[ms]", ms("accepted")),
        ("Path published -> goal_info.stamp (the controller's clock at acceptance), median / "
         "p90 [ms]", ms("accepted_stamp")),
        ("Path published -> ~/joint_trajectory received here, median / p90 [ms]",
         ms("trajectory")),
        ("the node's PathStatus.solve_time (plan_path), median / p90 [ms]", ms("solve_time")),
        ("goal accepted - solve_time (timing, messages, goal), median [ms]", remainder),
        ("trajectory points, duration [s] (median)",
         [f"{int(np.median([e.points for e in by[n]]))}, "
          f"{_s(finite_median(e.duration for e in by[n]))}" if by[n] else "-" for n in sizes]),
        ("repeats with an approach segment / seed_source",
         [f"{sum(e.approach > 0 for e in by[n])} / "
          f"{', '.join(sorted({e.seed_source for e in by[n]})) or '-'}" for n in sizes]),
        ("joint_states received per execution (median)",
         [f"{int(np.median([e.states for e in by[n]]))}" if by[n] else "-" for n in sizes]),
        ("**tool's largest distance from the requested polyline** (FK of joint_states), "
         "median / max over repeats [mm] (aim <= 1 mm)", stat("deviation", 1e3, 3)),
        ("... where the nearest requested pose is more than one pose from a corner, median / "
         "max [mm]", stat("straight", 1e3, 3)),
        ("... the largest distance's nearest requested pose: poses from a corner (median)",
         [f"{int(np.median([e.worst_corner for e in by[n]]))}" if by[n] else "-"
          for n in sizes]),
        ("tool's largest orientation error (against the requested one), median / max [mrad]",
         stat("orientation", 1e3, 3)),
        ("final joint_states - trajectory's last point, max over joints: median / max [rad]",
         stat("final_joint", 1.0, 2)),
        ("final tool position - last requested position, median / max [mm]",
         stat("final_tool", 1e3, 3)),
    ]
    return [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]


def markdown(starts: Sequence[StartRun], loop: LoopRun | None, settings: Settings,
           command: str, domain: int, load: tuple[str, str], started: str,
           notes: Sequence[str]) -> str:
    import numba
    out = ["# The robot in the loop (issue 21): first start, Path to controller, tracking", "",
           "Generated by:", "", f"    {command}", "",
           f"- {started}; {machine_line()}, numba {numba.__version__} "
           f"({platform.python_implementation()}); load average (1 min) {load[0]} at the start, "
           f"{load[1]} at the end",
           f"- ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; the node "
           f"`python -m pso_ik_ros.node --ros-args {' '.join(NODE_ARGS)}` ({ROBOT}, default "
           "preset), the mock controller `python -m pso_ik_ros.mock_controller`, and this "
           "bench's client node in a thread of its own (reception times taken in its callbacks)",
           "- The machine is shared: wall-clock figures vary between runs (by up to 2x), "
           "medians are quoted; the load averages above say how busy it was (2 cores: above 2 "
           "the bench shared them with other work).", ""]
    if starts:
        out += ["## 1. First start through the node", "",
                "Times in seconds from just before the node's process was spawned. "
                "\"service ready\": `~/solve_ik` discovered by the client; \"first solve\": "
                "the first *successful* `~/solve_ik` answer for the home pose received "
                f"(tries of {SOLVE_TRY:g} s each, sent again when unanswered); \"first Path\": "
                f"a {LINE_POSES}-pose line at home ({LINE_LENGTH * 1e3:g} mm along y) "
                "published right after that solve, its PathStatus received (the node has no "
                "joint_states here: it starts from mid-range, with an approach segment); "
                "\"log\" columns: the time stamps of the node's own log lines.", "",
                "| start | service ready | \"serving\" (log) | first solve answered | "
                "solve tries (max) | first Path status | publish -> status | Path waited "
                "for 'paths' [s] | all background stages ready (log) |",
                "|---|---|---|---|---|---|---|---|---|", *start_rows(starts), ""]
        for run in starts:
            if run.cache == "cold" and run.kernel_lines:
                out += ["The cold run's `pso_ik.kernels` log lines (\"still compiling\" "
                        "ticks left out), with their times from process start:", "",
                        "| t [s] | line |", "|---|---|"]
                out += [f"| {t:.1f} | {text.replace('|', '/')} |" for t, text in
                        run.kernel_lines]
                out += [""]
                break
        warm = [r.summary for r in starts if r.cache == "warm"]
        if warm:
            out += [f"Warm runs' first kernels line: {warm[0]}", ""]
    if loop is not None:
        sizes = settings.poses
        out += ["## 2. Path published -> controller goal accepted, and 3. tracking", "",
                "The node with `-p execute:=true` beside the mock controller (SIA20D, starting "
                "at home). Per repeat: the latest `/joint_states`, FK of it, the paper's square "
                f"(`square_path(start, side={settings.side:g}, points_per_side=poses // 4)`) "
                "beginning there, published on `/pso_ik/path`; on odd repeats the same square "
                "backwards, built to begin where the arm is, so the arm comes back (no "
                "approach segment is needed; the table says whether one was made). Timed from "
                "`publish()`: the first `action_msgs/GoalStatusArray` on "
                f"`{CONTROLLER_ACTION}/_action/status` holding a goal id not seen before, "
                "ACCEPTED or EXECUTING, as received in this process; beside it the goal's "
                "`goal_info.stamp` (set by the controller's action server at acceptance) "
                "against `time.time()` at publishing (one system clock, one machine). p90 is "
                f"numpy's linear interpolation over {settings.repeats} repeats. Tracking: FK "
                "of every `/joint_states` (the mock publishes at 100 Hz) received between "
                "publishing and the PathStatus (sent once the controller's result is in), "
                "against the polyline of the requested positions; the final state is the "
                f"latest `/joint_states` {SETTLE:g} s after the PathStatus. Two uncounted "
                f"{LINE_POSES}-pose lines ({WARMUP_LINE * 1e3:g} mm, out and back) come first.",
                "", "| figure | " + " | ".join(f"{n} poses" for n in sizes) + " |",
                "|---|" + "---|" * len(sizes), *loop_rows(loop.executions, sizes), ""]
        for n in sizes:
            values = [f"{e.accepted * 1e3:.0f}" for e in loop.executions if e.poses == n]
            if values:
                out += [f"- {n} poses, accepted per repeat [ms]: {', '.join(values)}"]
        out += [""]
        if loop.problem:
            out += ["Problem: " + loop.problem.splitlines()[0], "", "```",
                    *loop.problem.splitlines()[1:], "```", ""]
    for run in starts:
        if run.problem:
            out += [f"Problem ({run.cache} start): " + run.problem.splitlines()[0], "", "```",
                    *run.problem.splitlines()[1:], "```", ""]
    out += [f"- {n}" for n in notes]
    return "\n".join(out).rstrip() + "\n"
