#!/usr/bin/env python3
"""Time the first start of the kernels in fresh processes, each with its own NUMBA_CACHE_DIR
(the shared cache beside the package is never touched), and print a markdown table (the page
``--output`` writes, its command on the first line, as the benches' pages):

    .venv-core/bin/python scripts/cold_start.py --robot sda20d --output docs/cold-start.md

(a) cold cache, stage "solve" alone, then one default solve (IkSolver with the default preset
    and a collision model, as the node's ``~/solve_ik``): process start to the first answer;
(b) cold cache, every stage (the set-up's ``python -m pso_ik_ros.core.warmup``);
(c) both again on the cache (b) left: a warm start.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from pso_ik_ros.core import warmup
from pso_ik_ros.core.loading import load_robot
from pso_ik_ros.core.pso import PsoParams
from pso_ik_ros.core.solver import IkSolver
robot_name, stages = sys.argv[1], sys.argv[2].split(",")
robot = load_robot(robot_name)
imported = time.perf_counter() - t0
times = {}
for stage in stages:
    compiled, loaded, seconds = warmup.run_stage(robot, stage)
    times[stage] = [seconds, compiled]
before = warmup.compile_counts()[0]
target = robot.fk(0.5 * (robot.mid + robot.upper))
far = target.copy()
far[:3, 3] += 10.0 * robot.max_reach
solver = IkSolver(robot, PsoParams.preset("default"), rng=1, timeout=1.0,
                  collision=warmup._collision(robot, far))
result = solver.solve(target)
first = time.perf_counter() - t0
print(json.dumps({"imported": imported, "stages": times, "first_solve": first,
                  "success": bool(result.success),
                  "compiled_in_solve": warmup.compile_counts()[0] - before}))
"""


def run(robot: str, stages: str, cache: str) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CHILD, robot, stages], env=env, check=True,
                         capture_output=True, text=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    result["process"] = time.perf_counter() - start
    return result


def main() -> int:
    from pso_ik_ros.bench.common import emit, machine_line, run_time_line
    from pso_ik_ros.core.warmup import STAGES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="sda20d")
    parser.add_argument("--output", default="", help="also write the report here")
    args = parser.parse_args()
    started = time.perf_counter()
    every = ",".join(STAGES)
    rows = []
    with tempfile.TemporaryDirectory() as solve_cache, \
            tempfile.TemporaryDirectory() as all_cache:
        rows.append(("cold", "solve", run(args.robot, "solve", solve_cache)))
        rows.append(("cold", "all", run(args.robot, every, all_cache)))
        rows.append(("warm", "solve", run(args.robot, "solve", all_cache)))
        rows.append(("warm", "all", run(args.robot, every, all_cache)))
    command = " ".join(["python scripts/cold_start.py", *map(shlex.quote, sys.argv[1:])])
    text = [f"`{command}`", "", machine_line(), "",
            f"Robot {args.robot}, {os.cpu_count()} cores; one fresh process per row, "
            "NUMBA_CACHE_DIR a new temporary directory for the cold rows.", "",
            "| cache | stages warmed | " + " | ".join(f"{s} [s] (signatures)" for s in STAGES)
            + " | first default solve answered [s from process start] | compiled in that solve "
            "| process [s] |",
            "|---|---|" + "---|" * len(STAGES) + "---|---|---|"]
    for cache, which, r in rows:
        cells = [f"{r['stages'][s][0]:.1f} ({r['stages'][s][1]})" if s in r["stages"] else "-"
                 for s in STAGES]
        text.append(f"| {cache} | {which} | " + " | ".join(cells)
                    + f" | {r['first_solve']:.1f} | {r['compiled_in_solve']} | "
                    f"{r['process']:.1f} |")
    text += ["", f"imports and robot loading: {rows[0][2]['imported']:.1f} s (cold), "
             f"{rows[2][2]['imported']:.1f} s (warm). \"first default solve answered\" includes "
             "the stages of its row; with every stage, the solve comes after all of them.", "",
             run_time_line(time.perf_counter() - started)]
    emit("\n".join(text) + "\n", args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
