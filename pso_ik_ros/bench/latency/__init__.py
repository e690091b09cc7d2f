"""Round trip of the node's SolveIK against an rclpy echo floor, measured side by side in one run.

    pso-ik-latency [--robot sia20d|sda20d|all] [--targets 200] [--hard 20] [--seed 0]
                   [--timeout 0.1] [--echo-executor single|multi] [--path-poses 2000]
                   [--domain-id N] [--output FILE.md]

For each robot two child processes serve ``pso_ik_interfaces/srv/SolveIK``: the real node
(:class:`~pso_ik_ros.launching.NodeProcess`) and an echo server (``pso-ik-latency echo-server``,
:func:`run_echo_server`), a minimal rclpy node that answers every request at once with a
response of the node's shape (success, the robot's joint names, positions = the request's seed).
The echo round trip is the floor that rclpy and DDS on loopback set; the node's round trip above
it is what the node adds (its solve, its logging, its executor).

One client in this process calls one request at a time (``call_async``, then spin until done;
``time.perf_counter`` around both), alternating echo and node on every target so that machine
noise hits both alike. Targets: ``random_targets(robot, N, default_rng(seed))``, each request
with the robot's mid-range seed (cold IK, as a new user calls it). The core solver is timed
in-process on the same targets, with the node's tolerances and timeout (passed to the node
explicitly too). Targets beyond reach and hard ones (:func:`beyond_reach_targets`,
:func:`hard_targets`) show how far a failing solve's round trip overruns the ``timeout``
parameter (requirement: by at most 5 ms), beside a third child, an echo server that sleeps
``timeout`` before it answers: the floor of any callback that takes that long. Last, requests are
timed one at a time while the
node solves a ``--path-poses`` Path (its own thread: requirement p99 <= 20 ms).

Exit status: 0; 1 when a child died or a response was lost (no answer within 10 s); 2 when a
child did not come up. DDS stays on this machine: every process gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_DOMAIN_ID`` (``--domain-id``, default:
the environment's, else 78).

The modules: :mod:`.echo` (the echo server), :mod:`.targets` (those the node should miss),
:mod:`.client` (timed calls), :mod:`.measure` (the children and the run per robot),
:mod:`.report` (the markdown table); this one is the command line
(``python -m pso_ik_ros.bench.latency`` runs it, and the echo server as ``echo-server``).
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
from typing import Sequence

from ...launching import ros_environment
from ..common import ROBOTS, domain_id, emit, load_average, progress
from .client import Caller, requests_for
from .echo import echo_process, echo_response, run_echo_server
from .measure import TIMEOUT, RobotRun, Settings, bench_robot, run_robots
from .report import failed, markdown
from .targets import beyond_reach_targets, hard_targets, shoulder

__all__ = ["main", "Caller", "requests_for", "echo_process", "echo_response", "run_echo_server",
           "RobotRun", "Settings", "bench_robot", "run_robots", "failed", "markdown",
           "beyond_reach_targets", "hard_targets", "shoulder"]

DEFAULT_DOMAIN_ID = 78


def command_line(argv: Sequence[str] | None) -> str:
    """The command as typed: the console script's name, else ``python -m``."""
    args = list(sys.argv[1:] if argv is None else argv)
    prog = os.path.basename(sys.argv[0]) if argv is None else ""
    prog = prog if prog == "pso-ik-latency" else "python -m pso_ik_ros.bench.latency"
    return " ".join([prog, *map(shlex.quote, args)])


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="pso-ik-latency", description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", choices=(*ROBOTS, "all"), default="all")
    parser.add_argument("--targets", type=int, default=200, help="reachable targets per robot")
    parser.add_argument("--hard", type=int, default=20,
                        help="targets beyond reach, and as many hard ones, per robot")
    parser.add_argument("--seed", type=int, default=0, help="targets and the node's rng_seed")
    parser.add_argument("--timeout", type=float, default=TIMEOUT,
                        help="the node's (and the core's) solve budget [s]")
    parser.add_argument("--echo-executor", choices=("single", "multi"), default="single")
    parser.add_argument("--path-poses", type=int, default=2000,
                        help="poses of the Path solved while requests are timed (0: none)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help=f"ROS_DOMAIN_ID (default: the environment's, else "
                             f"{DEFAULT_DOMAIN_ID})")
    parser.add_argument("--output", default="", help="also write the report as markdown")
    args = parser.parse_args(argv)
    if args.targets < 1 or args.hard < 0 or not args.timeout > 0 or args.path_poses < 0:
        parser.error("--targets must be >= 1, --hard >= 0, --path-poses >= 0, --timeout > 0")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    if raw[:1] == ["echo-server"]:
        return run_echo_server(raw[1:])
    args = parse_args(raw)
    domain = domain_id(args.domain_id, DEFAULT_DOMAIN_ID)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env = ros_environment(domain)
    settings = Settings(targets=args.targets, hard=args.hard, seed=args.seed,
                        timeout=args.timeout, echo_executor=args.echo_executor,
                        path_poses=args.path_poses)
    robots = ROBOTS if args.robot == "all" else (args.robot,)
    log_dir = tempfile.mkdtemp(prefix="pso_ik_latency_")
    progress(f"ROS_DOMAIN_ID={domain}, loopback; child logs in {log_dir}")
    load_at_start = load_average()
    runs = run_robots(robots, settings, env, log_dir, progress)
    failure = failed(runs)
    text = markdown(runs, settings, domain, command_line(argv), failure,
                    (load_at_start, load_average()))
    emit(text, args.output)
    if args.output:
        progress(f"wrote {args.output}")
    if any(run.not_ready for run in runs):
        return 2
    return 1 if failure else 0
