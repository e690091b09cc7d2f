"""The latency report: one column per robot, one row per figure (echo floor, node, their
difference, solve times, the failing sets against the timeout, requests during a long Path),
the notes, and PASS or FAIL."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..common import machine_line, percentiles_ms
from .client import CALL_TIMEOUT
from .measure import WARMUP, RobotRun, Settings
from .targets import BEYOND_DISTANCE, EDGE_FRACTION, EDGE_SAMPLES

TIMEOUT_SLACK = 0.005           # s: a failing solve's round trip may exceed the timeout by this


def _ms(values: Sequence[float]) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


def robot_rows(run: RobotRun, timeout: float) -> list[tuple[str, str]]:
    """(figure, value) rows of one robot's table column."""
    echo, node = percentiles_ms(run.echo), percentiles_ms(run.node)
    node_solve, core_solve = percentiles_ms(run.node_solve), percentiles_ms(run.core_solve)
    rows = [
        ("echo floor round trip p50 / p90 / p99 [ms]", _ms(echo)),
        ("node round trip p50 / p90 / p99 [ms]", _ms(node)),
        ("node - echo p50 / p90 / p99 [ms]", _ms(n - e for n, e in zip(node, echo))),
        ("node round trip - its solve_time, per call, p50 / p90 / p99 [ms]",
         _ms(percentiles_ms(run.overhead))),
        ("node solve_time (reported) p50 / p90 / p99 [ms]", _ms(node_solve)),
        ("core solve_time (in-process) p50 / p90 / p99 [ms]", _ms(core_solve)),
        ("node / core solve_time median ratio", f"{node_solve[0] / core_solve[0]:.2f}"),
        (f"solved of {run.targets}: node / core",
         f"node {run.node_solved}/{run.targets}, core {run.core_solved}/{run.targets}"),
    ]
    for s in run.failing:
        n = len(s.round_trips)
        overrun = s.overrun(timeout) * 1e3
        verdict = "met" if overrun <= TIMEOUT_SLACK * 1e3 else "NOT met"
        rows += [
            (f"{s.name}: node round trip p50 / max [ms]",
             f"{percentiles_ms(s.round_trips, [50])[0]:.2f} / "
             f"{max(s.round_trips, default=math.nan) * 1e3:.2f} (n = {n})"),
            (f"{s.name}: max round trip - timeout [ms] (<= {TIMEOUT_SLACK * 1e3:g})",
             f"{overrun:+.2f} ({verdict})"),
            (f"{s.name}: node solves that ran into the timeout",
             f"{s.timed_out(timeout)}/{n}"),
            (f"{s.name}: solve_time max, node / core [ms]",
             f"{max(s.node_solve, default=math.nan) * 1e3:.2f} / "
             f"{max(s.core_solve, default=math.nan) * 1e3:.2f}"),
            (f"{s.name}: solved, node / core", f"node {s.node_solved}/{n}, core "
                                              f"{s.core_solved}/{n}"),
        ]
    if run.path_outcome:
        during = percentiles_ms(run.during_path)
        rows += [("during a long Path: node round trip p50 / p90 / p99 [ms] (n)",
                  f"{_ms(during)} (n = {len(run.during_path)})"),
                 ("during a long Path: max round trip [ms]",
                  f"{max(run.during_path, default=math.nan) * 1e3:.2f}"),
                 ("the long Path", run.path_outcome)]
    if run.delayed_echo:
        floor = [(t - timeout) * 1e3 for t in run.delayed_echo]
        rows += [("floor: an echo that sleeps timeout, round trip - timeout p50 / max [ms]",
                  f"{np.median(floor):.2f} / {max(floor):.2f} (n = {len(floor)})")]
    rows += [("lost responses / children died", f"{run.lost} / {len(run.died)}")]
    return rows


def markdown_table(runs: Sequence[RobotRun], timeout: float) -> str:
    """One row per figure, one column per robot."""
    columns = [dict(robot_rows(run, timeout)) for run in runs]
    labels = [label for label, _ in robot_rows(runs[0], timeout)] if runs else []
    out = ["| figure | " + " | ".join(run.robot for run in runs) + " |",
           "|---|" + "---|" * len(runs)]
    out += [f"| {label} | " + " | ".join(c.get(label, "-") for c in columns) + " |"
            for label in labels]
    return "\n".join(out)


def markdown(runs: Sequence[RobotRun], settings: Settings, domain: int, command: str,
           failed: bool, load: tuple[str, str]) -> str:
    """The whole report in markdown: machine, command, settings, table, notes, result;
    ``load``: the 1-minute load average at start and end."""
    out = ["### SolveIK round trip: node vs rclpy echo floor", "",
           f"- {machine_line()}; load average (1 min) {load[0]} at start, {load[1]} at end",
           f"- command: `{command}` (ROS_DOMAIN_ID={domain}, "
           "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)",
           f"- {settings.targets} reachable targets per robot (random_targets, seed "
           f"{settings.seed}), seed = robot.mid in every request; echo and node alternate on "
           f"each target, one request at a time; {WARMUP} uncounted warm-up solves first",
           f"- node: default preset, rng_seed {settings.seed}, position_tolerance "
           f"{settings.position_tolerance:g} m, orientation_tolerance "
           f"{settings.orientation_tolerance:g} rad, timeout {settings.timeout:g} s; core: "
           "IkSolver(rng=0) in this process with the same; echo server: "
           f"{settings.echo_executor}-threaded executor",
           f"- per robot {settings.hard} targets beyond reach (max({BEYOND_DISTANCE:g} m, "
           "1.5 max_reach) from the base, random orientation) and as many hard ones "
           f"(positions among the {EDGE_FRACTION:.0%} farthest from the shoulder of "
           f"{EDGE_SAMPLES} random configurations, tool z axis pointing back at the shoulder): "
           "round trip vs timeout",
           f"- a lost response = no answer within {CALL_TIMEOUT:g} s",
           "", markdown_table(runs, settings.timeout), ""]
    notes = [n for run in runs for n in run.notes]
    out += [*(f"- {n}" if "\n" not in n else f"- {n.splitlines()[0]}\n\n```\n"
              + "\n".join(n.splitlines()[1:]) + "\n```" for n in notes), ""]
    out += ["Result: **" + ("FAIL" if failed else "PASS") + "** (PASS: no response lost, no "
            "process died, every server ready; the timeout rows above say met or NOT met on "
            "their own)"]
    return "\n".join(out) + "\n"


def failed(runs: Sequence[RobotRun]) -> bool:
    return any(run.lost or run.died or run.not_ready for run in runs)
