"""pso-ik-bench breakdown: where the time of a ``~/plan_path`` call goes, over real DDS, beside
the same stages in this process, in one run.

A pso_ik node (SIA20D, its own collision model, ``max_path_poses`` 5000) and the mock controller
(``python -m pso_ik_ros.mock_controller``: ``joint_states`` at 100 Hz, the arm at home, the
square's start) run in their own processes; this process calls ``~/plan_path`` with the paper's
square (side 0.25 m, from the home pose) of 100, 1000 and 5000 poses, seeded as a user's call is:
by the node's ``joint_states``. The node's debug log says when each call entered its callback,
how long each stage took and when it answered (:mod:`pso_ik_ros.path_pipeline`), in the system
clock this process stamps its sends and receipts with, so the round trip splits into: the
request's transport and deserialization, the stages in the callback, and the response's
serialization and transport. Each node call alternates with the same stages run here, with the
node's functions and parameters and a solver of the seed the node logged for that call (the same
plan): the request's deserialization, the pose conversion, ``core.plan_path``, the timing, the
trajectory message, the markers and the response's serialization.

    pso-ik-bench breakdown [--sizes 100,1000,5000] [--repeats 9] [--executor events]
                           [--output docs/breakdown.md]
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
import time
from typing import Sequence

from ..common import domain_id, emit, machine_line, progress, run_time_line

SIZES = (100, 1000, 5000)
REPEATS = 9


def command_line(argv: Sequence[str]) -> str:
    return shlex.join(["pso-ik-bench", "breakdown", *argv])


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="pso-ik-bench breakdown",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)),
                        help="Path lengths [poses], comma-separated (multiples of 4)")
    parser.add_argument("--repeats", type=int, default=REPEATS,
                        help="calls per size, each beside the same stages in process")
    parser.add_argument("--executor", default="events", choices=("events", "single_threaded"),
                        help="the node's executor parameter")
    parser.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: from the pid)")
    parser.add_argument("--output", help="write the Markdown page here (else stdout)")
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        parser.error(f"--sizes must be integers, got {args.sizes!r}")
    if any(s < 4 or s % 4 for s in sizes) or args.repeats < 1:
        parser.error("every size must be a multiple of 4 and >= 4 poses, --repeats >= 1")
    domain = domain_id(args.domain, 30 + os.getpid() % 70)
    from .measure import run
    from .report import failed, markdown
    started = time.perf_counter()
    logs = tempfile.mkdtemp(prefix="pso_ik_breakdown_")
    progress(f"breakdown: domain {domain}, logs in {logs}")
    result = run(sizes, args.repeats, domain, logs, progress, args.executor)
    emit(markdown(result, command_line(argv), machine_line(),
                  run_time_line(time.perf_counter() - started)), args.output)
    return 1 if failed(result) else 0
