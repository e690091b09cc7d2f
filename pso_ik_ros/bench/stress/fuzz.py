"""pso-ik-stress fuzz: fuzzed SolveIK requests and malformed Paths, interleaved, on one node."""
from __future__ import annotations

import time

import numpy as np

from .link import NodeLink, PathTraffic, RequestChecker, final_check, pump_requests
from .paths import PathFuzzer
from .report import P50_P99, TALLY_HEADER, NodeDied, Report, percentiles_ms, tally_rows
from .requests import RequestFuzzer
from .settings import FUZZ_SETTINGS, NodeSettings, stress_robot


def run_fuzz(node, namespace: str, process, settings: NodeSettings = FUZZ_SETTINGS, *,
             requests: int = 10_000, paths: int = 500, seed: int = 0, window: int = 4,
             progress=None) -> Report:
    """``requests`` fuzzed SolveIK requests and ``paths`` malformed Paths (plus one valid Path
    per ten malformed ones), interleaved, on a node already started with ``settings``."""
    robot = stress_robot()
    rng = np.random.default_rng(seed)
    req_rng, path_rng = rng.spawn(2)
    fuzzer = RequestFuzzer(robot, settings, req_rng)
    pather = PathFuzzer(robot, settings, path_rng)
    cases = []
    for i in range(paths + paths // 10):
        cases.append(pather.path(malformed=(i % 11 != 10)))
    report = Report(f"FUZZ: {requests} SolveIK requests, {len(cases)} Paths "
                    f"({sum(c.refusal is not None for c in cases)} malformed), seed {seed}")
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (cheaper solver "
                     "for a bounded run: one swarm of at most 30 generations per request)",
                     f"client: one rclpy node, at most {window} requests and one Path "
                     "outstanding; requests and Paths interleaved; loopback DDS"]
    checker = RequestChecker(robot, settings, report)
    path_tallies: dict = {}
    sent = [0]
    node_link = NodeLink(node, namespace)
    node_link.wait_ready(60.0)                 # this client's own discovery, warmed up
    # Paths go out at the pace of the requests, so both end together.
    traffic = PathTraffic(node_link, robot, settings, cases, report, path_tallies,
                          pace=lambda i: i / max(1, len(cases)) <= sent[0] / max(1, requests))

    def generated():
        for i in range(requests):
            sent[0] = i + 1
            if progress and (i + 1) % max(1, requests // 10) == 0:
                progress(f"fuzz: {i + 1}/{requests} requests, {traffic.next}/{len(cases)} paths")
            yield fuzzer.request()

    start = time.monotonic()
    died = False
    try:
        pump_requests(node_link, checker.sent(generated()), checker.on_answer, checker.on_lost,
                      on_retry=checker.on_retry,
                      window=window, alive=lambda: process.process.poll() is None,
                      step=traffic.step, step_done=traffic.done)
        traffic.drain()
    except NodeDied:
        died = True
    elapsed = time.monotonic() - start
    final_check(node_link, process, robot, settings, report)
    if died:
        report.counts["crashes"] = max(1, report.counts.get("crashes", 0))
    answered = sum(t.answered for t in checker.tallies.values())
    p50, p99 = percentiles_ms([x for t in checker.tallies.values() for x in t.latencies], P50_P99)
    n_status = sum(t.answered for t in path_tallies.values())
    n_malformed = sum(c.refusal is not None for c in cases[:traffic.next])
    report.values.update(sent=sum(t.sent for t in checker.tallies.values()), answered=answered,
                         paths_sent=traffic.next, malformed_sent=n_malformed,
                         statuses=n_status, p50_ms=p50, p99_ms=p99,
                         categories=sorted(checker.tallies),
                         path_categories=sorted(path_tallies))
    report.figures[0:0] = [
        ("requests sent", str(sum(t.sent for t in checker.tallies.values()))),
        ("responses received", str(answered)),
        ("node crashes", str(report.counts.get("crashes", 0))),
        ("wrong answers (requests)", str(checker.wrong)),
        ("lost responses (no answer in 60 s)", str(checker.lost)),
        ("latency p50 / p99 (all requests)", f"{p50:.2f} / {p99:.2f} ms"),
        ("Paths sent (malformed)", f"{traffic.next} ({n_malformed})"),
        ("PathStatus received (one per Path)", str(n_status)),
        ("wrong answers (Paths)", str(traffic.wrong + traffic.unexpected_status)),
        ("lost PathStatus", str(traffic.lost)),
        ("wall time", f"{elapsed:.1f} s"),
    ]
    report.counts.update(wrong=checker.wrong + traffic.wrong + traffic.unexpected_status,
                         lost=checker.lost + traffic.lost,
                         unsent=requests - answered - checker.lost
                         + len(cases) - n_status - traffic.lost)
    report.tables.append(("SolveIK requests by category (latency: send to answer at the "
                          "client, including the wait behind the other outstanding requests)",
                          TALLY_HEADER, tally_rows(checker.tallies)))
    report.tables.append(("Paths by category ('success' = published; latency: publish to "
                          "PathStatus)", TALLY_HEADER, tally_rows(path_tallies)))
    node_link.destroy()
    return report
