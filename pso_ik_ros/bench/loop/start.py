"""1. First start: the node alone, cold (a fresh NUMBA_CACHE_DIR) or warm, timed from just before
its process is spawned to its service, its first successful answer, its first Path's status and
its background stages ready; and what its log says, with the log's own times."""
from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import tail
from .client import LoopClient, child_environment, home_request, wait_until
from .settings import (LINE_LENGTH, LINE_POSES, NODE_ARGS, PATH_TIMEOUT, SOLVE_TRY,
                       STAGES_TIMEOUT, START_TIMEOUT)

LOG_LINE = re.compile(r"^\[(?P<severity>[A-Z]+)\] \[(?P<time>\d+(?:\.\d+)?)\] "
                      r"\[(?P<logger>[^\]]+)\]: (?P<text>.*)$")
WAITED = re.compile(r"waited ([0-9.]+) s for the 'paths' kernels")


def log_lines(text: str) -> list[tuple[float, str, str]]:
    """(time [s, epoch], logger, text) of each rcutils line of a node's log."""
    out = []
    for line in text.splitlines():
        m = LOG_LINE.match(line.strip())
        if m:
            out.append((float(m["time"]), m["logger"], m["text"]))
    return out


@dataclass
class StartRun:
    """One start of the node; times [s] from just before its process was spawned."""

    cache: str                                 # "cold" or "warm"
    ready: float = float("nan")                # ~/solve_ik discovered
    first_solve: float = float("nan")          # first successful answer received
    tries: int = 0                             # solve_ik requests sent until then
    path: float = float("nan")                 # the first Path's PathStatus received
    path_latency: float = float("nan")         # ... from its publishing
    path_waited: float | None = None           # what its message says it waited for 'paths'
    path_message: str = ""
    serving_log: float = float("nan")          # the node's "serving ..." log line
    stages_ready: float = float("nan")         # its "background ..." kernels line
    summary: str = ""                          # its first kernels summary line
    kernel_lines: list = field(default_factory=list)   # (t [s], text) of pso_ik.kernels
    problem: str = ""                          # why a figure is missing


def first_start(client: LoopClient, robot, cache: str, domain: int, log_dir: str,
                index: int) -> StartRun:
    """Start the node (cold: a fresh NUMBA_CACHE_DIR), time it as the module docstring says,
    stop it."""
    from ...conversions import path_message
    from ...core import line_path
    from ...launching import NodeProcess
    run = StartRun(cache)
    numba_dir = tempfile.mkdtemp(prefix="pso_ik_loop_numba_") if cache == "cold" else None
    log_path = os.path.join(log_dir, f"start_{cache}_{index}.log")
    request = home_request(robot)
    line = line_path(robot.fk(robot.home), (0.0, 1.0, 0.0), LINE_LENGTH, LINE_POSES)
    client.forget()
    wall0, t0 = time.time(), time.perf_counter()
    process = NodeProcess(list(NODE_ARGS), env=child_environment(domain, numba_dir),
                          log_path=log_path)
    alive = lambda: process.process.poll() is None  # noqa: E731
    try:
        if not wait_until(lambda: client.solve.service_is_ready() or not alive(),
                          START_TIMEOUT) or not alive():
            run.problem = "~/solve_ik never became ready" + ("" if alive() else
                                                             " (the node exited)")
            return run
        run.ready = time.perf_counter() - t0
        deadline = t0 + START_TIMEOUT
        while alive() and time.perf_counter() < deadline:
            run.tries += 1
            response = client.call(request, SOLVE_TRY)
            if response is not None and response.success:
                run.first_solve = time.perf_counter() - t0
                break
        if not np.isfinite(run.first_solve):
            run.problem = "no successful solve_ik answer"
            return run
        if not wait_until(lambda: (client.path.get_subscription_count() > 0
                                   and client.status_sub.get_publisher_count() > 0)
                          or not alive(), 30.0) or not alive():
            run.problem = "~/path or ~/path_status never matched"
            return run
        count = len(client.statuses)
        sent = time.perf_counter()
        client.path.publish(path_message(line, robot.base_frame))
        if wait_until(lambda: len(client.statuses) > count or not alive(), PATH_TIMEOUT) \
                and len(client.statuses) > count:
            received, status = client.statuses[count]
            run.path, run.path_latency = received - t0, received - sent
            run.path_message = status.message
            found = WAITED.search(status.message)
            run.path_waited = float(found[1]) if found else None
            if not status.published:
                run.problem = f"the first Path was not published: {status.message}"
        else:
            run.problem = "no PathStatus for the first Path"
        wait_until(lambda: any(lg == "pso_ik.kernels" and text.startswith("background ")
                               for _, lg, text in log_lines(process.log())) or not alive(),
                   STAGES_TIMEOUT)
    finally:
        code = process.stop()
        client.wait_gone()
        if code != 0:
            run.problem += f" (exit status {code} after SIGINT)"
        for stamp, logger, text in log_lines(process.log()):
            t = stamp - wall0
            if logger == "pso_ik" and text.startswith("serving ") and not \
                    np.isfinite(run.serving_log):
                run.serving_log = t
            if logger != "pso_ik.kernels" or text.startswith("still compiling"):
                continue
            run.kernel_lines.append((t, text))
            if text.startswith("background "):
                run.stages_ready = t
            elif not run.summary and (text.startswith("compiled ") or
                                      text.startswith("loaded ")):
                run.summary = text
        if numba_dir is not None:
            shutil.rmtree(numba_dir, ignore_errors=True)
        if run.problem:
            run.problem += "\n" + tail(process.log(), 20)
    return run
