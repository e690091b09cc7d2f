"""Stress benches of the ``pso_ik`` node over real DDS (loopback only): fuzz, load, memory.

    pso-ik-stress fuzz   [--requests 10000 --paths 500 --seed 0]
    pso-ik-stress load   [--clients 4 --requests 500 --path-poses 2000]
    pso-ik-stress memory [--solves 10000]

Each command starts its own node with :class:`~pso_ik_ros.launching.NodeProcess` (its log in a
temporary file, whose tail is printed when something fails), drives it, prints a table of figures
(``--output FILE.md`` writes the same table as markdown) and exits non-zero when the node died,
a response was lost or an answer was wrong (see :func:`~.requests.check_response` and
:func:`~.paths.check_path` for what "wrong" means). DDS stays on this machine:
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set otherwise, and ``ROS_DOMAIN_ID`` from
``--domain-id`` (default: the environment's, else 77).

The modules: :mod:`.settings` (robot, node parameters, tolerances), :mod:`.requests` and
:mod:`.paths` (generators, expected refusals, checks of the answers), :mod:`.link` (the client
side over DDS), :mod:`.report` (tallies and the printed report), and one per command:
:mod:`.fuzz`, :mod:`.load`, :mod:`.memory`.

The request and Path generators are seeded (:class:`numpy.random.Generator`), so a run repeats
its inputs exactly; the node's own swarm seed is fixed too (``rng_seed``). The expected outcome
of every input is computed from the message itself (:func:`~.requests.request_refusal`,
:func:`~.paths.path_refusal`), never from the category the generator drew it from.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path as FilePath

from ..common import domain_id, tail
from .fuzz import run_fuzz
from .link import NodeLink, PathTraffic, RequestChecker, final_check, pump_requests, solve_home
from .load import load_requests, run_load
from .memory import rss_kib, run_memory
from .paths import PathCase, PathFuzzer, check_path, check_trajectory, long_path, path_refusal
from .report import NodeDied, Report, Tally, percentiles_ms, tally_rows
from .requests import (IkRequest, RequestFuzzer, Workspace, quaternion_xyzw, check_response,
                       quaternion_refusal, request_refusal, target_matrix)
from .settings import (DEFAULT_DOMAIN_ID, FUZZ_SETTINGS, LOAD_SETTINGS, MEMORY_SETTINGS,
                       NODE_NAME, ROBOT, NodeSettings)

__all__ = ["main", "run_fuzz", "run_load", "run_memory", "NodeLink", "PathTraffic",
           "RequestChecker", "final_check", "pump_requests", "solve_home", "load_requests",
           "rss_kib", "PathCase", "PathFuzzer", "check_path", "check_trajectory", "long_path",
           "path_refusal", "NodeDied", "Report", "Tally", "percentiles_ms", "tally_rows",
           "IkRequest", "RequestFuzzer", "Workspace", "quaternion_xyzw", "check_response",
           "quaternion_refusal", "request_refusal", "target_matrix", "DEFAULT_DOMAIN_ID",
           "FUZZ_SETTINGS", "LOAD_SETTINGS", "MEMORY_SETTINGS", "NODE_NAME", "ROBOT",
           "NodeSettings"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-stress", description=__doc__.split("\n\n")[0])
    parser.add_argument("--domain-id", type=int, default=None,
                        help=f"ROS_DOMAIN_ID (default: the environment's, else "
                             f"{DEFAULT_DOMAIN_ID})")
    parser.add_argument("--output", type=FilePath, help="also write the table as markdown")
    parser.add_argument("--seed", type=int, default=0, help="generator seed (runs repeat)")
    sub = parser.add_subparsers(dest="command", required=True)
    fuzz = sub.add_parser("fuzz", help="fuzzed SolveIK requests and malformed Paths")
    fuzz.add_argument("--requests", type=int, default=10_000)
    fuzz.add_argument("--paths", type=int, default=500, help="malformed Paths (plus 1 valid "
                                                             "per 10)")
    fuzz.add_argument("--window", type=int, default=4, help="requests outstanding at most")
    load = sub.add_parser("load", help="concurrent client processes, then with a long Path")
    load.add_argument("--clients", type=int, default=4)
    load.add_argument("--requests", type=int, default=500, help="per client and phase")
    load.add_argument("--path-poses", type=int, default=2000, help="0: no second phase")
    load.add_argument("--window", type=int, default=2,
                      help="requests outstanding per client at most (the service queue of the "
                           "node holds 100: more than 100 in all is a flood)")
    load.add_argument("--timeout", type=float, default=120.0,
                      help="a request not answered within this [s] is lost")
    memory = sub.add_parser("memory", help="node RSS before and after many solves")
    memory.add_argument("--solves", type=int, default=10_000)
    memory.add_argument("--warmup", type=int, default=500)
    memory.add_argument("--max-growth-mib", type=float, default=5.0)
    for p in (fuzz, load, memory):      # accept the common options after the command too
        p.add_argument("--seed", type=int, default=argparse.SUPPRESS)
        p.add_argument("--output", type=FilePath, default=argparse.SUPPRESS)
        p.add_argument("--domain-id", type=int, default=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = domain_id(args.domain_id, DEFAULT_DOMAIN_ID)

    import rclpy

    from ...launching import NodeProcess, ros_environment
    settings = {"fuzz": FUZZ_SETTINGS, "load": LOAD_SETTINGS, "memory": MEMORY_SETTINGS}[
        args.command]
    settings = NodeSettings(**{**settings.__dict__, "rng_seed": args.seed})
    log_dir = tempfile.mkdtemp(prefix="pso_ik_stress_")
    log_path = os.path.join(log_dir, f"{args.command}_node.log")

    def progress(text):
        print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)

    progress(f"{args.command}: starting the node (log {log_path}), ROS_DOMAIN_ID={domain}, "
             f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}")
    process = NodeProcess(settings.ros_args(), env=ros_environment(domain), log_path=log_path)
    rclpy.init()
    node = rclpy.create_node("pso_ik_stress_driver")
    report = None
    try:
        link = NodeLink(node, f"/{NODE_NAME}")
        if not link.wait_ready(60.0, alive=lambda: process.process.poll() is None):
            print(f"the node did not come up; log tail:\n{tail(process.log(), 40)}")
            return 2
        link.destroy()
        if args.command == "fuzz":
            report = run_fuzz(node, f"/{NODE_NAME}", process, settings, requests=args.requests,
                              paths=args.paths, seed=args.seed, window=args.window,
                              progress=progress)
        elif args.command == "load":
            report = run_load(node, f"/{NODE_NAME}", process, settings, clients=args.clients,
                              requests=args.requests, path_poses=args.path_poses,
                              seed=args.seed, window=args.window, timeout=args.timeout,
                              progress=progress)
        else:
            report = run_memory(node, f"/{NODE_NAME}", process, settings, solves=args.solves,
                                warmup=args.warmup, seed=args.seed,
                                max_growth_mib=args.max_growth_mib, progress=progress)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        code = process.stop()
    command = " ".join(argv if argv is not None else sys.argv[1:])
    report.notes.append(f"command: `pso-ik-stress {command}`"
                        f" (ROS_DOMAIN_ID={domain}, loopback); node exit code after SIGINT: "
                        f"{code}")
    print(report.text())
    if report.failed:
        print(f"\nnode log tail ({log_path}):\n{tail(process.log(), 40)}")
    if args.output:
        args.output.write_text(report.markdown())
        print(f"\nwrote {args.output}")
    return 1 if report.failed else 0


