"""pso-ik-bench peers: this solver beside TRAC-IK, Robotics Toolbox ik_LM, ikpy and pyswarms.

Every solver gets the same targets (random reachable poses, tool-down poses, the paper's square
tracked pose by pose), its URDF from our config (``urdf_from_robot``), and the same success test
judged by OUR forward kinematics on the joints it returns: position error <= 1e-6 m, orientation
error <= 1e-5 rad, joints inside our limits. A peer whose own FK disagrees with ours (at a few
random configurations, by more than 1e-9) is reported and excluded, never timed. Peers are
imported inside their adaptors, so this module imports (and its test runs) without them; a peer
that is missing or broken is a table row "not available: reason".

Also the swarm's own loop: microseconds per generation of the paper preset (50 particles)
against the paper's figure and against one batched FK of the swarm, measured in the same run.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core import (IkSolver, PsoParams, load_robot, make_cost_fn, pose_errors,
                   quaternion_from_matrix, random_targets, square_path, tool_down_targets,
                   urdf_from_robot)
from ..core import kernels
from ..core.costs import kernel_objective
from ..core.pso import run_swarm
from ..core.targets import random_configurations
from .common import (ORIENTATION_TOLERANCE, POSITION_TOLERANCE, ROBOTS, SQUARE, emit, machine_line,
                     run_time_line)
from .paper import PAPER_AVERAGES

LIMIT_SLACK = 1e-9               # [rad] joints this far outside our limits still count as inside
FK_TOLERANCE = 1e-9              # [m, and unitless on rotation entries] peer FK vs ours
FK_CHECKS = 5                    # random configurations of the FK cross-check
TRAC_IK_TIMEOUT = 0.005          # [s] TRAC-IK's own default budget per solve
SOLVERS = ("paper", "default", "trac-ik", "rtb-lm", "ikpy", "pyswarms")
SLOW_SOLVERS = ("paper", "pyswarms")   # 300 generations a pose: fewer cold targets
TARGET_SETS = ("random", "tool-down", "square")
# The paper's time per 100-pose square [s] and mean generations per pose (Tables 4 and 6).
PAPER_SQUARE = {r: (PAPER_AVERAGES[(r, "quaternion")][0], PAPER_AVERAGES[(r, "quaternion")][3])
                for r in ROBOTS}


class Unavailable(Exception):
    """A peer that cannot run here; the message says why (it goes into the table)."""


@dataclass
class Peer:
    """One solver behind a common face.

    fk: joints (n,) [rad] -> tool pose (4, 4) [m], the solver's OWN kinematics (checked against
    ours); solve(target (4, 4), seed (n,) or None) -> joints (n,) or None when it reports no
    solution; seed None = a cold solve (each peer then starts as its docs say).
    """

    name: str
    fk: Callable[[np.ndarray], np.ndarray]
    solve: Callable[[np.ndarray, np.ndarray | None], np.ndarray | None]
    version: str
    note: str = ""


@dataclass
class Row:
    """One solver x robot x target set: counts, times [s], median errors [m, rad], status."""

    solver: str
    robot: str
    targets: str
    status: str = "ok"            # "ok", "not available: ...", "excluded: ..."
    times: list = field(default_factory=list)
    position_errors: list = field(default_factory=list)
    orientation_errors: list = field(default_factory=list)
    solved: int = 0
    no_answer: int = 0            # calls that returned no joints
    outside_limits: int = 0       # answers outside our joint limits (counted as failures)

    @property
    def poses(self) -> int:
        return len(self.times)


# ---------------------------------------------------------------------------------------------
# Adaptors: each takes (robot, urdf text, seed) and returns a Peer or raises Unavailable.


def _version(distribution: str) -> str:
    """``"name version"`` of an installed distribution."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return f"{distribution} {version(distribution)}"
    except PackageNotFoundError:
        return f"{distribution} (version unknown)"


def _import(module: str, distribution: str):
    import importlib
    try:
        return importlib.import_module(module)
    except Exception as exc:          # ImportError, or a binary that fails to load
        raise Unavailable(f"`{distribution}` does not import ({type(exc).__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''})") from exc


def _urdf_file(urdf: str, folder: str) -> str:
    path = os.path.join(folder, "robot.urdf")
    Path(path).write_text(urdf)
    return path


def ours(preset: str) -> Callable:
    def make(robot, urdf, seed, workdir) -> Peer:
        # The default preset gets TRAC-IK's time budget; the paper's algorithm has none.
        timeout = TRAC_IK_TIMEOUT if preset == "default" else None
        solver = IkSolver(robot, PsoParams.preset(preset), rng=seed,
                          position_tolerance=POSITION_TOLERANCE,
                          orientation_tolerance=ORIENTATION_TOLERANCE, timeout=timeout)
        budget = "no timeout" if timeout is None else f"timeout {1000 * timeout:g} ms"
        return Peer(preset, robot.fk,
                    lambda target, q0: solver.solve(target, seed=q0).q, "",
                    f"IkSolver, tolerances 1e-6 m / 1e-5 rad, {budget}; uses our FK")
    return make


def trac_ik_with(timeout: float = 0.005, solve_type: str = "Speed") -> Callable:
    """The TRAC-IK adaptor for a budget [s] and a solve type (Speed, Distance, Manip1,
    Manip2), as ``pso-ik-bench modes`` compares them; :func:`trac_ik` is Speed at 5 ms."""
    def make(robot, urdf, seed, workdir) -> Peer:
        return _trac_ik(robot, urdf, seed, timeout, solve_type)
    return make


def trac_ik(robot, urdf, seed, workdir) -> Peer:
    return _trac_ik(robot, urdf, seed, TRAC_IK_TIMEOUT, "Speed")


# eps bounds each of the six twist components (m, rad): 1e-6/sqrt(3) keeps the position norm
# within 1e-6 m; the angle then is within 1e-6 rad, stricter than our 1e-5.
TRAC_IK_EPS = POSITION_TOLERANCE / math.sqrt(3.0)


def _trac_ik(robot, urdf, seed, timeout: float, solve_type: str) -> Peer:
    pytracik = _import("pytracik", "pytracik")
    rng = np.random.default_rng(seed)
    eps = TRAC_IK_EPS
    solver = pytracik.TRAC_IK(robot.base_frame, robot.tool_frame, urdf, timeout, eps,
                              getattr(pytracik.SolveType, solve_type))
    if pytracik.get_num_joints(solver) != robot.dof:
        raise Unavailable(f"TRAC-IK reads {pytracik.get_num_joints(solver)} joints, we have "
                          f"{robot.dof}")
    # Its URDF parser keeps limits in single precision (pi becomes 3.1415927410): outside ours.
    pytracik.set_joint_limits(solver, [float(x) for x in robot.lower],
                              [float(x) for x in robot.upper])

    def solve(target, q0):
        if q0 is None:      # cold: a random start in the limits (TRAC-IK then restarts itself)
            q0 = random_configurations(robot, 1, rng)[0]
        w, x, y, z = quaternion_from_matrix(target)
        out = pytracik.ik(solver, np.asarray(q0, dtype=float), *target[:3, 3], x, y, z, w)
        return out[1:] if out[0] >= 0 else None

    return Peer("trac-ik", lambda q: np.asarray(pytracik.fk(solver, np.asarray(q, float))),
                solve, _version("pytracik"),
                f"{solve_type}, timeout {1000 * timeout:g} ms, eps {eps:.2g} per twist "
                f"component")


def rtb_lm(robot, urdf, seed, workdir) -> Peer:
    rtb = _import("roboticstoolbox", "roboticstoolbox-python")
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read
    links, name, _ = URDF_read(_urdf_file(urdf, workdir))[:3]
    model = rtb.Robot(links, name=name)
    if model.n != robot.dof:
        raise Unavailable(f"ik_LM model has {model.n} joints, we have {robot.dof}")
    np.random.seed(seed)      # ik_LM's random restarts (q0 None) draw from numpy's global state
    tool = robot.tool_frame
    # tol bounds E = 1/2 e'e (e: 6-vector, m and rad): 0.5 * (1e-6)^2 keeps |e| < 1e-6.
    tol = 0.5 * POSITION_TOLERANCE ** 2

    def solve(target, q0):
        solution = model.ik_LM(target, end=tool, q0=q0, tol=tol, joint_limits=True)
        return np.asarray(solution.q, dtype=float) if solution.success else None

    return Peer("rtb-lm", lambda q: np.asarray(model.fkine(q, end=tool).A), solve,
                _version("roboticstoolbox-python"),
                f"ik_LM (chan), tol E < {tol:.1g}, 30 iterations x 100 searches (random "
                f"restarts after the seed)")


def ikpy_peer(robot, urdf, seed, workdir) -> Peer:
    chain_module = _import("ikpy.chain", "ikpy")
    import warnings
    with warnings.catch_warnings():       # it warns about the fixed links it is told about
        warnings.simplefilter("ignore")
        chain = chain_module.Chain.from_urdf_file(_urdf_file(urdf, workdir),
                                                  base_elements=[robot.base_frame])
        active = np.array([link.joint_type != "fixed" for link in chain.links])
        chain.active_links_mask = active
    index = np.flatnonzero(active)
    if index.size != robot.dof:
        raise Unavailable(f"ikpy reads {index.size} moving joints, we have {robot.dof}")

    def full(q):
        angles = np.zeros(len(chain.links))
        angles[index] = q
        return angles

    def solve(target, q0):
        # cold: ikpy's default initial position (all zeros)
        kwargs = {} if q0 is None else {"initial_position": full(q0)}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            angles = chain.inverse_kinematics(target[:3, 3], target[:3, :3],
                                              orientation_mode="all", **kwargs)
        return np.asarray(angles)[index]

    return Peer("ikpy", lambda q: np.asarray(chain.forward_kinematics(full(q))), solve,
                _version("ikpy"), "least_squares, orientation_mode all")


class PaperInertia:
    """pyswarms options handler for the paper's inertia: w = 1 - 0.01 (g - 1), no floor.

    pyswarms calls its options handler before each velocity update with iternow = 0, 1, ...;
    its own ``lin_variation`` strategy ends at w = 0.4 and cannot be given another end from
    ``optimize``, so this replaces it: w_i = w_start - step * i (w = -1.99 in the last one).
    """

    def __init__(self, step: float):
        self.step = step

    def __call__(self, start_opts, iternow=0, itermax=None, **kwargs):
        return dict(start_opts, w=start_opts["w"] - self.step * iternow)


def pyswarms_peer(robot, urdf, seed, workdir) -> Peer:
    ps = _import("pyswarms", "pyswarms")
    import logging
    logging.getLogger("pyswarms").setLevel(logging.WARNING)
    params = PsoParams.preset("paper")
    rng = np.random.default_rng(seed)
    np.random.seed(seed)      # pyswarms draws from numpy's global state
    span = robot.upper - robot.lower
    vmax = params.velocity_limit * span

    def solve(target, q0):
        cost = make_cost_fn(target, params.objective, quaternion_weight=params.quaternion_weight,
                            quaternion_conversion=params.quaternion_conversion)
        start = random_configurations(robot, params.swarm_size, rng)
        if q0 is not None:
            start[0] = q0       # the paper's elitism: the previous solution is a particle
        optimizer = ps.single.GlobalBestPSO(
            n_particles=params.swarm_size, dimensions=robot.dof,
            options={"c1": params.c1, "c2": params.c2, "w": params.inertia_start},
            bounds=(robot.lower, robot.upper), velocity_clamp=(-vmax, vmax),
            bh_strategy="nearest", init_pos=start)
        optimizer.oh = PaperInertia(params.inertia_step)
        _, q = optimizer.optimize(lambda x: cost(robot.fk(x)), params.max_generations,
                                  verbose=False)
        return np.asarray(q, dtype=float)

    return Peer("pyswarms", robot.fk, solve, _version("pyswarms"),
                "GlobalBestPSO on the paper's quaternion cost (make_cost_fn), 50 particles, 300 "
                "iterations (all: it has no desired-error stop), c1 = c2 = 2, w = 1 - 0.01 i via "
                "its options handler, velocity clamp 0.009 x range per joint, boundary "
                "'nearest' (clamp); initial velocities random in the clamp (ours: 0); "
                "uses our FK")


FACTORIES: dict[str, Callable] = {
    "paper": ours("paper"), "default": ours("default"), "trac-ik": trac_ik, "rtb-lm": rtb_lm,
    "ikpy": ikpy_peer, "pyswarms": pyswarms_peer,
}


# ---------------------------------------------------------------------------------------------
# Checks and the run


def fk_disagreement(robot, fk: Callable, rng, count: int = FK_CHECKS) -> float:
    """Largest difference between a peer's FK and ours at ``count`` random configurations:
    position [m] and rotation-matrix entries, whichever is larger."""
    rng = np.random.default_rng(rng)
    worst = 0.0
    for q in random_configurations(robot, count, rng):
        theirs = np.asarray(fk(q), dtype=float)
        if theirs.shape != (4, 4) or not np.all(np.isfinite(theirs)):
            return math.inf
        worst = max(worst, float(np.max(np.abs(theirs[:3, :4] - robot.fk(q)[:3, :4]))))
    return worst


def target_sets(robot, count: int, square_poses: int, seed: int) -> dict[str, np.ndarray]:
    """The three target sets for one robot: (N, 4, 4) each, the same for every solver."""
    square = square_path(robot.fk(robot.home), **SQUARE)[:square_poses]
    return {"random": random_targets(robot, count, seed),
            "tool-down": tool_down_targets(robot, count, seed + 1),
            "square": square}


def judge(robot, target, q) -> tuple[bool, float, float, bool]:
    """(success, position error [m], orientation error [rad], inside limits) by our FK."""
    if q is None:
        return False, math.nan, math.nan, True
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        return False, math.nan, math.nan, True
    inside = bool(np.all(q >= robot.lower - LIMIT_SLACK)
                  and np.all(q <= robot.upper + LIMIT_SLACK))
    position, angle = (float(e) for e in pose_errors(target, robot.fk(q)))
    ok = inside and position <= POSITION_TOLERANCE and angle <= ORIENTATION_TOLERANCE
    return ok, position, angle, inside


@dataclass
class Setup:
    """How one solver was set up for one robot: version, settings, FK check [m], status."""

    solver: str
    robot: str
    status: str                   # "ok", "not available: ...", "excluded: ..."
    version: str = ""
    note: str = ""
    fk_gap: float | None = None   # largest FK difference from ours (None: not checked)


def setup_peer(name: str, factory: Callable, robot, urdf: str, seed: int, workdir: str,
               check_seed: int) -> tuple[Peer | None, Setup]:
    """Build one peer and cross-check its FK against ours; the Peer is None unless usable."""
    try:
        peer = factory(robot, urdf, seed, workdir)
    except Unavailable as exc:
        return None, Setup(name, robot.name, f"not available: {exc}")
    except Exception as exc:              # a peer that breaks on our URDF is a finding too
        first = str(exc).splitlines()[0] if str(exc) else ""
        return None, Setup(name, robot.name, f"not available: {type(exc).__name__}: {first}")
    try:
        gap = fk_disagreement(robot, peer.fk, check_seed)
    except Exception as exc:
        gap = math.inf
        peer.note += f" (its FK raised {type(exc).__name__})"
    setup = Setup(name, robot.name, "ok", peer.version, peer.note, gap)
    if not gap <= FK_TOLERANCE:
        setup.status = f"excluded: its FK differs from ours by {gap:.3g} (> {FK_TOLERANCE:g})"
        return None, setup
    return peer, setup


def solver_seed(seed: int, robot_name: str, k: int) -> int:
    """A seed for solver k's own randomness, independent of the target sets' streams (a solver
    seeded like the targets would draw the target's own joints as its first guess)."""
    entropy = (seed, sum(map(ord, robot_name)), k + 1)
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def run_benchmark(robots=ROBOTS, solvers=SOLVERS, sets=TARGET_SETS, targets: int = 200,
                  slow_targets: int = 50, square_poses: int = 100, seed: int = 0,
                  factories: dict | None = None,
                  progress: bool = False) -> tuple[list[Row], list[Setup]]:
    """Every solver on every robot and target set, interleaved per target.

    Cold sets: ``targets`` poses (``slow_targets`` for the paper preset and pyswarms, the first
    of the same set), every solver seeded with the mid-range configuration, as the node seeds a
    request that carries none when it has no solution yet. The square (SQUARE_ROUNDS times):
    ``square_poses`` poses from the home pose, each solver seeded
    with its own previous answer (home for the first). ``factories`` adds or replaces adaptors
    by name. Returns the result rows and how each solver was set up.
    """
    factories = dict(FACTORIES, **(factories or {}))
    rows: list[Row] = []
    setups: list[Setup] = []
    for robot_name in robots:
        robot = load_robot(robot_name)
        urdf = urdf_from_robot(robot)
        peers: dict[str, Peer] = {}
        status: dict[str, str] = {}
        with tempfile.TemporaryDirectory(prefix="pso-ik-peers-") as workdir:
            for k, name in enumerate(solvers):
                peer, setup = setup_peer(name, factories[name], robot, urdf,
                                         solver_seed(seed, robot_name, k), workdir, seed + 7)
                setups.append(setup)
                status[name] = setup.status
                if peer is not None:
                    peers[name] = peer
            for set_name, poses in target_sets(robot, targets, square_poses, seed).items():
                if set_name not in sets:
                    continue
                table = {name: Row(name, robot_name, set_name, status=status[name])
                         for name in solvers}
                _run_set(robot, set_name, poses, peers, table, slow_targets, progress)
                rows += [table[name] for name in solvers]
    return rows, setups


SQUARE_ROUNDS = 3      # the tracked square is run this many times per solver, in turns


def _run_set(robot, set_name, poses, peers, table, slow_targets, progress) -> None:
    """Cold sets: every solver on each pose before the next pose, in a seeded random order
    (machine noise and the caches' state fall on all alike). The square is tracking, which a user
    does in a loop of calls to
    one solver: each solver tracks the whole square, solvers in turns, SQUARE_ROUNDS times."""
    order = list(peers)
    if not order:
        return
    if set_name == "square":
        for k in range(SQUARE_ROUNDS * len(order)):
            name = order[k % len(order)] if (k // len(order)) % 2 == 0 else \
                order[::-1][k % len(order)]
            previous = robot.home
            for target in poses:
                q = _timed(robot, target, peers[name], previous, table[name])
                if q is not None:
                    previous = q
        return
    iterator = range(len(poses))
    if progress:
        from tqdm import tqdm
        iterator = tqdm(iterator, desc=f"{robot.name} {set_name}", unit="pose", file=sys.stderr)
    shuffle = np.random.default_rng(len(poses))
    for i in iterator:
        # Interleave: every solver on this pose before the next pose, in a seeded random order,
        # so that each follows every other equally often (the one before leaves the caches cold
        # or warm: a fixed rotation made one solver always follow the same other one).
        for name in shuffle.permutation(order):
            if name in SLOW_SOLVERS and i >= slow_targets:
                continue
            # the node's cold seed: mid-range
            _timed(robot, poses[i], peers[name], robot.mid, table[name])


def _timed(robot, target, peer, seed, row) -> np.ndarray | None:
    """One timed solve judged by our FK into ``row``; the joints if usable as the next seed."""
    start = time.perf_counter()
    q = peer.solve(target, seed)
    elapsed = time.perf_counter() - start
    ok, position, angle, inside = judge(robot, target, q)
    row.times.append(elapsed)
    row.solved += ok
    row.no_answer += q is None
    row.outside_limits += not inside
    if not math.isnan(position):
        row.position_errors.append(position)
        row.orientation_errors.append(angle)
    if q is None or not inside:
        return None
    return np.clip(np.asarray(q, float), robot.lower, robot.upper)


# ---------------------------------------------------------------------------------------------
# The swarm's own loop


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
    """Median over rounds of the mean time of one call [s]."""
    fn()
    results = []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        results.append((time.perf_counter() - start) / calls)
    return statistics.median(results)


# ---------------------------------------------------------------------------------------------
# Reporting


def _sci(values) -> str:
    return f"{statistics.median(values):.1e}" if values else "–"


def results_table(rows: list[Row], slow_targets: int) -> str:
    lines = ["| Solver | Robot | Targets | Poses | Solve rate | Median [ms] | p90 [ms] | "
             "Median pos. error [m] | Median ori. error [rad] | Note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.status != "ok":
            lines.append(f"| {r.solver} | {r.robot} | {r.targets} | – | – | – | – | – | – | "
                         f"{r.status} |")
            continue
        notes = []
        if r.solver in SLOW_SOLVERS and r.targets != "square":
            notes.append(f"first {slow_targets} targets only (slow)")
        if r.no_answer:
            notes.append(f"{r.no_answer} returned no joints")
        if r.outside_limits:
            notes.append(f"{r.outside_limits} outside our limits")
        ms = [1000 * t for t in r.times]
        rate = f"{r.solved}/{r.poses} ({100 * r.solved / r.poses:.0f} %)" if r.poses else "–"
        lines.append(
            f"| {r.solver} | {r.robot} | {r.targets} | {r.poses} | {rate} | "
            f"{statistics.median(ms):.3g} | {np.percentile(ms, 90):.3g} | "
            f"{_sci(r.position_errors)} | {_sci(r.orientation_errors)} | {'; '.join(notes)} |"
            if r.poses else f"| {r.solver} | {r.robot} | {r.targets} | 0 | – | – | – | – | – | |")
    return "\n".join(lines)


def headline_table(rows: list[Row]) -> str:
    """The figures the issue asks for, per robot: cold median and p90 of our default preset,
    ik_LM and TRAC-IK with their solve rates (ratios to ik_LM), the tool-down counts, and the
    tracked square's time per pose with its largest errors."""
    find = {(r.solver, r.robot, r.targets): r for r in rows if r.status == "ok" and r.poses}
    peers = ("default", "rtb-lm", "trac-ik")
    lines = ["| Robot | Cold median [ms]: " + " / ".join(peers) + " | Cold p90 [ms] | "
             "Cold solved | Tool-down solved | Square, default: ms per pose (mean, median), "
             "largest pos. [m] / ori. [rad] error |", "|---|---|---|---|---|---|"]

    def figure(statistic, set_name="random"):
        values = []
        for name in peers:
            row = find.get((name, robot, set_name))
            values.append(statistic(row) if row else None)
        return " / ".join("–" if v is None else v for v in values)

    for robot in dict.fromkeys(r.robot for r in rows):
        cells = [robot,
                 figure(lambda r: f"{1000 * statistics.median(r.times):.3g}"),
                 figure(lambda r: f"{1000 * np.percentile(r.times, 90):.3g}"),
                 figure(lambda r: f"{r.solved}/{r.poses}"),
                 figure(lambda r: f"{r.solved}/{r.poses}", "tool-down")]
        ours, lm = find.get(("default", robot, "random")), find.get(("rtb-lm", robot, "random"))
        if ours and lm:
            cells[1] += (f" (ours / ik_LM "
                         f"{statistics.median(ours.times) / statistics.median(lm.times):.2f})")
            cells[2] += (f" (ours / ik_LM "
                         f"{np.percentile(ours.times, 90) / np.percentile(lm.times, 90):.2f})")
        square = find.get(("default", robot, "square"))
        cells.append(f"{1000 * statistics.mean(square.times):.3g} / "
                     f"{1000 * statistics.median(square.times):.3g}; "
                     f"{max(square.position_errors):.2g} / {max(square.orientation_errors):.2g}, "
                     f"{square.solved}/{square.poses} within tolerance" if square else "–")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def loop_table(loops: list[LoopRow]) -> str:
    lines = ["| Robot | ours: run_swarm [µs/gen] | floor: compiled FK of the 50 particles [µs] | "
             "FK + paper cost [µs] | pyswarms [µs/iter] | paper [µs/gen] | paper / ours |",
             "|---|---|---|---|---|---|---|"]
    for row in loops:
        ps = "not available" if row.pyswarms_us is None else f"{row.pyswarms_us:.0f}"
        lines.append(f"| {row.robot} | {row.ours_us:.0f} | {row.fk_floor_us:.0f} | "
                     f"{row.fk_cost_us:.0f} | "
                     f"{ps} | {row.paper_us:.0f} | {row.paper_us / row.ours_us:.0f}× |")
    return "\n".join(lines)


def versions_line(setups: list[Setup]) -> str:
    libs = list(dict.fromkeys(s.version for s in setups if s.version))
    if libs:
        libs.append(_version("scipy"))
    return machine_line() + ("; " + ", ".join(libs) if libs else "")


def setup_list(setups: list[Setup]) -> str:
    """One line per solver: its settings and the FK check (per robot)."""
    lines = []
    for name in dict.fromkeys(s.solver for s in setups):
        mine = [s for s in setups if s.solver == name]
        first = next((s for s in mine if s.note), mine[0])
        checks = "; ".join(
            f"{s.robot}: " + (s.status if s.status != "ok" else
                              f"FK within {s.fk_gap:.1g} of ours" if s.fk_gap else
                              "FK agrees exactly") for s in mine)
        lines.append(f"- **{name}**" + (f" ({first.version})" if first.version else "") +
                     (f": {first.note}" if first.note else "") + f". {checks}.")
    return "\n".join(lines)


def plot(rows: list[Row], path: Path) -> None:
    """Solve rate against median time per pose (log x), one point per solver x robot x set."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    markers = {"random": "o", "tool-down": "v", "square": "s"}
    names = list(dict.fromkeys(list(SOLVERS) + [r.solver for r in rows]))
    colours = {name: f"C{i % 10}" for i, name in enumerate(names)}      # fixed per solver
    fig, ax = plt.subplots(figsize=(9, 5))
    seen = set()
    for r in rows:
        if r.status != "ok" or not r.poses:
            continue
        label = r.solver if r.solver not in seen else None
        seen.add(r.solver)
        ax.scatter(1000 * statistics.median(r.times), 100 * r.solved / r.poses,
                   marker=markers.get(r.targets, "o"), color=colours[r.solver], label=label,
                   s=60 if r.robot == "sda20d" else 35, alpha=0.8,
                   edgecolors="k" if r.robot == "sda20d" else "none")
    for set_name, marker in markers.items():
        ax.scatter([], [], marker=marker, color="grey", label=set_name)
    ax.set_xscale("log")
    ax.set(xlabel="median time per pose [ms] (log)", ylabel="solved [%]",
           title="IK peers: 1e-6 m / 1e-5 rad by our FK (large, outlined: SDA20D)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3, which="both")
    # outside: no point hidden
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


CONVENTIONS = """Conventions and settings (by construction, not measured):

- Seeds: every solver gets the same seed for a target: the mid-range configuration on the cold
  sets (what the node passes when a request has no seed and it has no solution yet), its own
  previous answer on the square (what the node passes on a path). Ours spends it as one row of
  its first batch beside the library starts.

- Tool-down targets put the tool straight down at positions the arm reaches with SOME
  orientation: many are not reachable pointing down, so no solver reaches 100 % there; the
  solve rates of the exact solvers (TRAC-IK, ik_LM) bound what is reachable.
- TRAC-IK: `pytracik.ik` takes the quaternion as x, y, z, w (ours is w, x, y, z); its URDF
  reader keeps joint limits in single precision (pi reads as 3.1415927410, outside our limits),
  so we hand it our limits with `set_joint_limits`. `eps` bounds each twist component, not the
  norm: 1e-6 / sqrt(3) per component keeps the position within 1e-6 m.
- ik_LM: `tol` bounds E = 1/2 e'e over the 6-vector error (m, rad), not the position: its
  default 1e-6 lets |e| reach 1.4e-3; 5e-13 = 1/2 (1e-6)^2 keeps |e| below 1e-6.
- pyswarms: the paper's w = 1 - 0.01 (g - 1) with no floor is set by replacing its options
  handler (its `lin_variation` strategy always ends at 0.4 when called from `optimize`);
  velocities start random inside the clamp (ours start at 0); no desired-error stop, so it
  always runs 300 iterations; the first particle is the seed on the square (the paper's elitism).
- The paper preset and pyswarms aim at a cost of 0.1 (0.1 mm, ~1 mrad), not at 1e-6 m: they are
  expected to fail this test; their errors show how far they get.
"""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench peers", description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=200,
                        help="poses per cold target set (random, tool-down); default 200")
    parser.add_argument("--slow-targets", type=int, default=50,
                        help="cold poses for the paper preset and pyswarms (default 50)")
    parser.add_argument("--square-poses", type=int, default=100,
                        help="first N poses of the square, tracked (default all 100)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated")
    parser.add_argument("--solvers", default=",".join(SOLVERS),
                        help=f"comma-separated from {', '.join(SOLVERS)}")
    parser.add_argument("--sets", default=",".join(TARGET_SETS), help="comma-separated")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-loop", action="store_true", help="skip the µs-per-generation table")
    parser.add_argument("--output", default="docs/peers.md", help="markdown file ('' = none)")
    parser.add_argument("--plot", default="docs/figures/peers.png", help="PNG file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    split = lambda text: [s for s in text.split(",") if s]     # noqa: E731
    robots, solvers, sets = split(args.robots), split(args.solvers), split(args.sets)
    for what, chosen, known in (("robot", robots, ROBOTS), ("solver", solvers, SOLVERS),
                                ("target set", sets, TARGET_SETS)):
        unknown = [c for c in chosen if c not in known]
        if unknown:
            parser.error(f"unknown {what} {', '.join(unknown)}; choose from {', '.join(known)}")
    if args.targets < 1 or args.slow_targets < 0 or not 1 <= args.square_poses <= 100:
        parser.error("--targets >= 1, --slow-targets >= 0, 1 <= --square-poses <= 100")
    command = "pso-ik-bench peers " + " ".join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    rows, setups = run_benchmark(robots, solvers, sets, args.targets, args.slow_targets,
                                   args.square_poses, args.seed, progress=not args.no_progress)
    text = [f"`{command}`", "", versions_line(setups), "",
            f"Success: position error <= {POSITION_TOLERANCE:g} m and orientation error <= "
            f"{ORIENTATION_TOLERANCE:g} rad by our forward kinematics on the returned joints, "
            f"inside our joint limits. Times: wall clock (time.perf_counter) around each call. "
            f"Cold sets, solvers interleaved per pose: {args.targets} poses "
            f"({args.slow_targets} for paper and pyswarms), every solver seeded with the "
            f"mid-range configuration; square: {args.square_poses} poses tracked, each seeded "
            f"with the solver's previous answer, each solver tracking the whole square in turn, "
            f"{SQUARE_ROUNDS} times (so {SQUARE_ROUNDS * args.square_poses} poses).", "",
            "Headline:", "", headline_table(rows), "",
            results_table(rows, args.slow_targets), "", "Solvers:", "", setup_list(setups), "",
            CONVENTIONS]
    if not args.no_loop:
        loops = [swarm_loop(r, args.seed, with_pyswarms="pyswarms" in solvers) for r in robots]
        text += ["", "Swarm loop, paper preset (50 particles, all 300 generations): µs per "
                 "generation; the paper's figure is its time per square / (generations x 100).",
                 "", loop_table(loops)]
    text += ["", run_time_line(time.perf_counter() - started)]
    emit("\n".join(text) + "\n", args.output)
    if args.plot:
        plot(rows, Path(args.plot))
    return 0


if __name__ == "__main__":
    sys.exit(main())
