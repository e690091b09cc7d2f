"""The swarm's own loop: microseconds per generation of the paper preset (50 particles) against
the paper's figure and against one batched FK of the swarm, measured in the same run."""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np

from ...core import PsoParams, kernels, load_robot, random_targets
from ...core.costs import kernel_objective
from ...core.pso import run_swarm
from ...core.targets import random_configurations
from ..common import ROBOTS, median_time
from ..paper import PAPER_AVERAGES
from .adapters import Unavailable, pyswarms_peer

# The paper's time per 100-pose square [s] and mean generations per pose (Tables 4 and 6).
PAPER_SQUARE = {r: (PAPER_AVERAGES[(r, "quaternion")][0], PAPER_AVERAGES[(r, "quaternion")][3])
                for r in ROBOTS}


@dataclass
class LoopRow:
    """µs per generation for one robot: ours, the FK floor, pyswarms, the paper."""

    robot: str
    ours_us: float
    fk_floor_us: float
    fk_cost_us: float
    pyswarms_us: float | None
    paper_us: float


def swarm_loop(robot_name: str, seed: int = 0, repeats: int = 5,
               with_pyswarms: bool = True) -> LoopRow:
    """Time run_swarm (paper preset, 50 particles, made to run all 300 generations) per
    generation, against one compiled pass of the chain over the swarm (the floor) and that pass
    with the paper's cost (each one kernel call, so it includes one call's overhead)."""
    robot = load_robot(robot_name)
    params = PsoParams.preset("paper", desired_error=0.0)
    target = random_targets(robot, 1, seed)[0]
    rng = np.random.default_rng(seed)
    per_generation = []
    for _ in range(repeats):
        start = time.perf_counter()
        outcome = run_swarm(robot, target, params, rng, np.array([seed], dtype=np.uint64))
        per_generation.append((time.perf_counter() - start) / outcome.generations)
    # the floor: one compiled pass of the chain over the swarm (position cost only), then the
    # same with the paper's cost; a generation adds the velocity update and the bests
    x = random_configurations(robot, params.swarm_size, rng)
    links, prismatic = robot.kernel_args
    out = np.empty(len(x))
    code, conversion = kernel_objective(params.objective, params.quaternion_conversion)
    fk_only = _per_call(lambda: kernels.swarm_costs(links, prismatic, target, kernels.OBJ_POSITION,
                                                    conversion, 1.0, x, out))
    fk_cost = _per_call(lambda: kernels.swarm_costs(links, prismatic, target, code, conversion,
                                                    params.quaternion_weight, x, out))
    pyswarms_us = None
    if with_pyswarms:
        try:
            peer = pyswarms_peer(robot, "", seed, "")
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                peer.solve(target, None)
                times.append((time.perf_counter() - start) / params.max_generations)
            pyswarms_us = 1e6 * statistics.median(times)
        except Unavailable:
            pass
    paper_s, generations = PAPER_SQUARE[robot_name]
    return LoopRow(robot_name, 1e6 * statistics.median(per_generation), 1e6 * fk_only,
                   1e6 * fk_cost, pyswarms_us, 1e6 * paper_s / (generations * 100))


def _per_call(fn, calls: int = 300, rounds: int = 5) -> float:
    """Median over rounds of the mean time of one call [s] (one uncounted call first)."""
    fn()

    def round_of_calls():
        for _ in range(calls):
            fn()
    return median_time(round_of_calls, rounds) / calls
