"""The robot in the loop (issue 21), measured the way a user gets it: real processes over DDS.

    pso-ik-bench loop [--cold 1] [--warm 3] [--poses 100,2000] [--repeats 8] [--side 0.25]
                      [--domain-id N] [--output docs/loop.md]

Every process is started as a user starts it (:mod:`pso_ik_ros.launching`): the node
``python -m pso_ik_ros.node --ros-args -p rng_seed:=1`` (SIA20D, default preset), the mock
controller ``python -m pso_ik_ros.mock_controller`` (our joint_trajectory_controller), and one
client node in this process, spun in a thread of its own, that stamps what it receives with
``time.perf_counter`` in its callbacks. DDS stays on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) on a ROS_DOMAIN_ID of the run's own
(``--domain-id``, else the first of a few pid-derived ids on which no other node shows up).

1. **First start** (:func:`first_start`): the node alone; cold runs with ``NUMBA_CACHE_DIR`` a
   fresh temporary directory (so the shared cache under ``pso_ik_ros/core/kernels/__pycache__`` is
   never touched), warm runs without it. Timed from just before the process is spawned:
   ``~/solve_ik`` discovered (``service_is_ready``), the first *successful* answer to a
   ``~/solve_ik`` of the home pose (tries of ``SOLVE_TRY`` s each: Fast DDS may drop the first
   responses, see :func:`.launching.answered_once`), then a 10-pose line at home published on
   ``~/path`` and its PathStatus received (it may wait for the ``paths`` stage and says so);
   the node log's ``pso_ik.kernels`` lines with their own times.
2. **Path published -> controller goal accepted** (:func:`path_loop`): the node with
   ``execute:=true`` beside the mock controller. Each repeat reads ``/joint_states``, builds the
   paper's square (:func:`.core.square_path`) from the FK of it (forward on even repeats; on odd
   ones the same square run backwards, built to begin there, so the arm returns), publishes it
   on ``/pso_ik/path`` and takes the time until the first status of a new goal (ACCEPTED or
   EXECUTING) on the controller's ``_action/status`` topic is received here; also the goal's
   own ``goal_info.stamp`` (the controller's clock at acceptance; the machine's one system
   clock) against ``time.time()`` at publishing, and the arrival of ``~/joint_trajectory``.
3. **Tracking**: FK of every ``/joint_states`` received between publishing and the PathStatus
   (which the node sends once the controller's result is in): the tool's largest distance from
   the polyline of the requested positions, and from their orientation; the last joint_states
   (``SETTLE`` s after the status) against the trajectory's last point.

Progress goes to stderr, the report (markdown) to stdout and ``--output``. Exit status 0; 1 when
a process died, a path was not executed or an answer never came.

The modules: :mod:`.settings` (the node's command line, limits, :class:`Settings`),
:mod:`.client` (the bench's node over DDS), :mod:`.start` (part 1), :mod:`.execution` (parts 2
and 3), :mod:`.report` (the markdown); this one runs them and is the command line.
"""
from __future__ import annotations

import argparse
import datetime
import os
import shlex
import sys
import tempfile
from pathlib import Path
from typing import Sequence

from ..common import emit, load_average, progress
from .client import open_client
from .execution import Execution, LoopRun, path_loop
from .report import markdown
from .settings import ROBOT, SIDE, Settings
from .start import StartRun, first_start

__all__ = ["main", "measure", "failed", "markdown", "Settings", "StartRun", "Execution",
           "LoopRun"]


def measure(settings: Settings, domain: int | None = None, log_dir: str | None = None):
    """Everything: (starts, loop or None, domain, notes). ``domain`` None: chosen here."""
    from ...core import load_robot
    robot = load_robot(ROBOT)
    robot.fk(robot.home)                        # this process's kernels, before any child
    log_dir = log_dir or tempfile.mkdtemp(prefix="pso_ik_loop_")
    notes: list = []
    client = open_client(domain, notes)
    domain = client.domain
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    progress(f"ROS_DOMAIN_ID={domain}, loopback; child logs in {log_dir}")
    starts: list = []
    loop = None
    try:
        for cache, count in (("cold", settings.cold), ("warm", settings.warm)):
            for i in range(count):
                progress(f"start {cache} {i + 1}/{count}")
                starts.append(first_start(client, robot, cache, domain, log_dir, i))
                s = starts[-1]
                progress(f"start {cache} {i + 1}/{count}: ready {s.ready:.2f} s, first solve "
                         f"{s.first_solve:.2f} s, first Path {s.path:.2f} s, stages "
                         f"{s.stages_ready:.2f} s" + (f"; {s.problem.splitlines()[0]}"
                                                     if s.problem else ""))
            compiled = [s for s in starts if s.cache == "warm"
                        and s.summary.startswith("compiled ")]
            if cache == "warm" and compiled:
                notes.append(f"{len(compiled)} warm start(s) compiled kernels (the shared "
                             f"cache was not current): {compiled[0].summary}")
        if settings.poses and settings.repeats:
            loop = path_loop(client, robot, settings.poses, settings.repeats, settings.side,
                             domain, log_dir)
    finally:
        client.close()
    return starts, loop, domain, notes


def failed(starts: Sequence[StartRun], loop: LoopRun | None) -> bool:
    return any(s.problem for s in starts) or (loop is not None and (
        bool(loop.problem) or not all(e.executed for e in loop.warmup + loop.executions)))


def command_line(args: Sequence[str]) -> str:
    """The command as typed (the console script, else ``python -m pso_ik_ros.bench``)."""
    prog = sys.argv[0] if os.path.basename(sys.argv[0]) == "pso-ik-bench" else \
        "python -m pso_ik_ros.bench"
    return " ".join([prog, "loop", *map(shlex.quote, args)])


def _sizes(text: str) -> tuple:
    sizes = tuple(int(v) for v in text.split(",") if v.strip())
    if any(n < 4 for n in sizes):
        raise argparse.ArgumentTypeError("each size must be >= 4 poses (4 sides)")
    return sizes


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="pso-ik-bench loop",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--cold", type=int, default=1, help="cold starts (0: none)")
    parser.add_argument("--warm", type=int, default=3, help="warm starts (0: none)")
    parser.add_argument("--poses", type=_sizes, default=(100, 2000),
                        help="square sizes, comma-separated (poses // 4 per side)")
    parser.add_argument("--repeats", type=int, default=8, help="executions per size")
    parser.add_argument("--side", type=float, default=SIDE, help="the square's side [m]")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: a free one derived from the pid)")
    parser.add_argument("--output", default="", help="also write the report here")
    args = parser.parse_args(args_list)
    if min(args.cold, args.warm, args.repeats) < 0 or not args.side > 0:
        parser.error("--cold, --warm, --repeats must be >= 0 and --side > 0")
    settings = Settings(args.cold, args.warm, args.poses, args.repeats, args.side)
    started = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    load_start = load_average()
    starts, loop, domain, notes = measure(settings, args.domain_id)
    text = markdown(starts, loop, settings, command_line(args_list), domain,
                    (load_start, load_average()), started, notes)
    emit(text, args.output)
    if args.output:
        progress(f"wrote {Path(args.output)}")
    return 1 if failed(starts, loop) else 0
