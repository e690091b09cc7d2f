"""pso-ik-stress memory: the node's resident set size before and after many solves."""
from __future__ import annotations

import time

import numpy as np

from ...launching import wait_for
from .link import NodeLink, RequestChecker, final_check, pump_requests
from .report import P50_P99, NodeDied, Report, Tally, percentiles_ms
from .requests import RequestFuzzer, Workspace, quaternion_xyzw
from .settings import MEMORY_SETTINGS, NodeSettings, stress_robot


# the node's last warm-up line, logged when its background stages are loaded (logger
# <node>.kernels, core/warmup.py's Background)
BACKGROUND_DONE = ".kernels]: background "


def rss_kib(pid: int) -> int:
    """Resident set size of a process [KiB] (VmRSS in /proc/<pid>/status)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def run_memory(node, namespace: str, process, settings: NodeSettings = MEMORY_SETTINGS, *,
               solves: int = 10_000, warmup: int = 500, seed: int = 0, window: int = 2,
               max_growth_mib: float = 5.0, samples: int = 10, progress=None) -> Report:
    """RSS of the node before and after ``solves`` solves of reachable targets (after
    ``warmup`` solves that are not counted); growth above ``max_growth_mib`` fails."""
    robot = stress_robot()
    link = NodeLink(node, namespace)
    link.wait_ready(60.0)
    pid = process.process.pid
    report = Report(f"MEMORY: node RSS over {solves} solves of reachable targets")
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (default preset)",
                     f"targets: FK of random joints inside the limits, no seed; {warmup} "
                     f"warm-up solves first; at most {window} outstanding; VmRSS of pid {pid}"]
    rng = np.random.default_rng(seed)
    fuzzer = RequestFuzzer(robot, settings, rng)
    space = Workspace(robot)

    def reachable(n, category):
        for _ in range(n):
            target, _ = space.reachable(rng)
            yield fuzzer.make(category, target[:3, 3], quaternion_xyzw(target), [])

    checker = RequestChecker(robot, settings, report)
    alive = lambda: process.process.poll() is None  # noqa: E731
    rows = []
    died = False
    start = time.monotonic()
    try:
        pump_requests(link, checker.sent(reachable(warmup, "warm-up")), checker.on_answer,
                      checker.on_lost, window=window, alive=alive, on_retry=checker.on_retry)
        # the node loads (or compiles) the kernels it does not serve SolveIK with in the
        # background after start-up: measure after that, which its log says
        background = wait_for(lambda: BACKGROUND_DONE in process.log() or not alive(), 600.0)
        report.notes.append("measured after the node's background kernel warm-up"
                            if background else "the node's background warm-up never reported")
        before = rss_kib(pid)
        rows.append(["0", f"{before / 1024:.1f}", "0.0"])
        chunk = max(1, solves // samples)
        done = 0
        while done < solves:
            n = min(chunk, solves - done)
            pump_requests(link, checker.sent(reachable(n, "reachable")), checker.on_answer,
                          checker.on_lost, window=window, alive=alive,
                          on_retry=checker.on_retry)
            done += n
            rss = rss_kib(pid)
            rows.append([str(done), f"{rss / 1024:.1f}", f"{(rss - before) / 1024:+.1f}"])
            if progress:
                progress(f"memory: {done}/{solves} solves, RSS {rss / 1024:.1f} MiB")
        after = rss_kib(pid)
    except (NodeDied, FileNotFoundError):
        died = True
        before = after = 0
    elapsed = time.monotonic() - start
    final_check(link, process, robot, settings, report)
    if died:
        report.counts["crashes"] = max(1, report.counts.get("crashes", 0))
    growth = (after - before) / 1024
    tally = checker.tallies.get("reachable", Tally())
    p50, p99 = percentiles_ms(tally.latencies, P50_P99)
    report.figures[0:0] = [
        ("solves counted (answered / sent)", f"{tally.answered} / {tally.sent}"),
        ("solved (success)", f"{tally.solved}"),
        ("RSS before", f"{before / 1024:.1f} MiB"),
        ("RSS after", f"{after / 1024:.1f} MiB"),
        ("RSS growth", f"{growth:+.2f} MiB (limit {max_growth_mib:g} MiB)"),
        ("node crashes", str(report.counts.get("crashes", 0))),
        ("wrong / lost", f"{checker.wrong} / {checker.lost}"),
        ("latency p50 / p99", f"{p50:.1f} / {p99:.1f} ms"),
        ("wall time", f"{elapsed:.1f} s"),
    ]
    report.values.update(rss_before_kib=before, rss_after_kib=after, answered=tally.answered,
                         solved=tally.solved)
    report.tables.append(("RSS after each chunk of solves", ["solves", "RSS [MiB]",
                                                             "growth [MiB]"], rows))
    report.counts.update(wrong=checker.wrong, lost=checker.lost,
                         rss_growth_over_limit=int(growth > max_growth_mib))
    link.destroy()
    return report
