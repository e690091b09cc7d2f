"""FK + Jacobian of a 50-particle batch: the pre-chain DH kinematics beside the chain, in one run.

    .venv-core/bin/python scripts/bench_kinematics.py [--particles 50] [--rounds 200]

The old module (pso_ik_ros/core/kinematics.py at commit 361fce1) is read with ``git show`` into
a temporary module, so both run on the same machine, interleaved, in the same process.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np

from pso_ik_ros.core import load_robot

ROOT = Path(__file__).resolve().parents[1]
OLD_COMMIT = "361fce1"


def old_kinematics() -> types.ModuleType:
    source = subprocess.run(["git", "-C", str(ROOT), "show",
                             f"{OLD_COMMIT}:pso_ik_ros/core/kinematics.py"],
                            check=True, capture_output=True, text=True).stdout
    module = types.ModuleType("old_kinematics")
    exec(compile(source, f"{OLD_COMMIT}:kinematics.py", "exec"), module.__dict__)
    return module


def per_call(fn, calls: int) -> float:
    """Mean seconds per call over ``calls`` back-to-back calls."""
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--particles", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=200, help="timed rounds (median taken)")
    parser.add_argument("--calls", type=int, default=20, help="calls per round")
    args = parser.parse_args(argv)
    old = old_kinematics()
    print(f"FK + Jacobian of {args.particles} configurations; median of {args.rounds} rounds x "
          f"{args.calls} calls [us per call]; numpy {np.__version__}")
    print("| robot | what | old (361fce1) | new (chain) | new / old |\n|---|---|---|---|---|")
    for name in ("sia20d", "sda20d"):
        robot = load_robot(name)
        q = np.random.default_rng(0).uniform(robot.lower, robot.upper, (args.particles, robot.dof))
        terms = old.link_terms(robot.d, robot.a, robot.alpha)
        theta = q + robot.theta_offset
        # Old robot: fk and jacobian were separate calls, each building its own links.
        cases = {
            "fk": (lambda: old.fk(terms, theta), lambda: robot.fk(q)),
            "fk + jacobian": (lambda: (old.fk(terms, theta), old.jacobian(old.frames(terms, theta))),
                              lambda: (robot.fk(q), robot.jacobian(q))),
            "fk_and_jacobian (fused)": (
                lambda: (old.fk(terms, theta), old.jacobian(old.frames(terms, theta))),
                lambda: robot.fk_and_jacobian(q)),
        }
        # Same answers, or the timing means nothing.
        np.testing.assert_allclose(robot.fk(q), old.fk(terms, theta), atol=1e-12)
        np.testing.assert_allclose(robot.jacobian(q), old.jacobian(old.frames(terms, theta)),
                                   atol=1e-12)
        for label, (old_fn, new_fn) in cases.items():
            old_t, new_t = [], []
            for _ in range(args.rounds):          # interleaved: both see the same machine load
                old_t.append(per_call(old_fn, args.calls))
                new_t.append(per_call(new_fn, args.calls))
            o, n = statistics.median(old_t) * 1e6, statistics.median(new_t) * 1e6
            print(f"| {name} | {label} | {o:.1f} | {n:.1f} | {n / o:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
