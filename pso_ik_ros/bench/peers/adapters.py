"""The solvers behind one face: each adaptor takes (robot, URDF text, seed, a scratch folder)
and returns a :class:`Peer`, or raises :class:`Unavailable` with the reason (it goes into the
table). Peers are imported inside their adaptors, so this module imports without them.

Ours (the paper and default presets), TRAC-IK (pytracik), Robotics Toolbox ik_LM, ikpy and
pyswarms on the paper's cost; :data:`FACTORIES` names them.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ...core import IkSolver, PoseTolerance, PsoParams, make_cost_fn, quaternion_from_matrix
from ...core.targets import random_configurations
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE

TRAC_IK_TIMEOUT = 0.005          # [s] TRAC-IK's own default budget per solve
SOLVERS = ("paper", "default", "trac-ik", "rtb-lm", "ikpy", "pyswarms")
SLOW_SOLVERS = ("paper", "pyswarms")   # 300 generations a pose: fewer cold targets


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


def distribution_version(distribution: str) -> str:
    """``"name version"`` of an installed distribution."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return f"{distribution} {version(distribution)}"
    except PackageNotFoundError:
        return f"{distribution} (version unknown)"


def import_peer(module: str, distribution: str):
    """``module`` imported, or :class:`Unavailable` naming ``distribution`` and the error."""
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


def ours(preset: str, tolerance: PoseTolerance | None = None) -> Callable:
    """Our solver in a preset; ``tolerance``: every solve reaches into that region about its
    target (``IkSolver.solve(..., tolerance=)``; None: the exact pose)."""
    def make(robot, urdf, seed, workdir) -> Peer:
        # The default preset gets TRAC-IK's time budget; the paper's algorithm has none.
        timeout = TRAC_IK_TIMEOUT if preset == "default" else None
        solver = IkSolver(robot, PsoParams.preset(preset), rng=seed,
                          position_tolerance=POSITION_TOLERANCE,
                          orientation_tolerance=ORIENTATION_TOLERANCE, timeout=timeout)
        budget = "no timeout" if timeout is None else f"timeout {1000 * timeout:g} ms"
        region = "" if tolerance is None else f", tolerance={tolerance}"
        return Peer(preset, robot.fk,
                    lambda target, q0: solver.solve(target, seed=q0, tolerance=tolerance).q, "",
                    f"IkSolver, tolerances 1e-6 m / 1e-5 rad, {budget}{region}; uses our FK")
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
    pytracik = import_peer("pytracik", "pytracik")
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
                solve, distribution_version("pytracik"),
                f"{solve_type}, timeout {1000 * timeout:g} ms, eps {eps:.2g} per twist "
                f"component")


def rtb_lm(robot, urdf, seed, workdir) -> Peer:
    return _rtb_lm(robot, urdf, seed, workdir, None, False)


def rtb_lm_with(mask=None, target_frame: bool = False) -> Callable:
    """The ik_LM adaptor with a ``mask`` (6,): its weights on the error e = (p_target - p,
    rotation vector of R_target R^T), both in the BASE frame (roboticstoolbox's angle_axis);
    weight 0 frees that component. ``target_frame``: each solve runs on the chain with the
    constant rotation R_target^T put before its base, so that e is in the target's frame (its
    rotation part then is minus the rotation vector of R_target^T R, PoseTolerance's model):
    mask (1, 1, 1, 1, 1, 0) then frees exactly the spin about the target's z axis."""
    def make(robot, urdf, seed, workdir) -> Peer:
        return _rtb_lm(robot, urdf, seed, workdir, mask, target_frame)
    return make


def _rtb_lm(robot, urdf, seed, workdir, mask, target_frame: bool) -> Peer:
    rtb = import_peer("roboticstoolbox", "roboticstoolbox-python")
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read
    links, name, _ = URDF_read(_urdf_file(urdf, workdir))[:3]
    model = rtb.Robot(links, name=name)
    if model.n != robot.dof:
        raise Unavailable(f"ik_LM model has {model.n} joints, we have {robot.dof}")
    np.random.seed(seed)      # ik_LM's random restarts (q0 None) draw from numpy's global state
    tool = robot.tool_frame
    # tol bounds E = 1/2 e'e (e: 6-vector, m and rad): 0.5 * (1e-6)^2 keeps |e| < 1e-6.
    tol = 0.5 * POSITION_TOLERANCE ** 2
    mask = None if mask is None else np.asarray(mask, dtype=float)
    chain = model.ets(end=tool)

    def solve(target, q0):
        if not target_frame:
            solution = model.ik_LM(target, end=tool, q0=q0, tol=tol, joint_limits=True,
                                   mask=mask)
        else:               # the world turned by R_target^T: e in the target's frame
            turn = np.eye(4)
            turn[:3, :3] = target[:3, :3].T
            solution = (rtb.ETS(rtb.ET.SE3(turn)) * chain).ik_LM(
                turn @ target, q0=q0, tol=tol, joint_limits=True, mask=mask)
        return np.asarray(solution.q, dtype=float) if solution.success else None

    masked = "" if mask is None else f", mask {tuple(float(m) for m in mask)}" + (
        " in the target's frame (R_target^T before its base, per solve)" if target_frame
        else " (base frame)")
    return Peer("rtb-lm", lambda q: np.asarray(model.fkine(q, end=tool).A), solve,
                distribution_version("roboticstoolbox-python"),
                f"ik_LM (chan), tol E < {tol:.1g}, 30 iterations x 100 searches (random "
                f"restarts after the seed){masked}")


def ikpy_peer(robot, urdf, seed, workdir) -> Peer:
    chain_module = import_peer("ikpy.chain", "ikpy")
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
                distribution_version("ikpy"), "least_squares, orientation_mode all")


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
    ps = import_peer("pyswarms", "pyswarms")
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

    return Peer("pyswarms", robot.fk, solve, distribution_version("pyswarms"),
                "GlobalBestPSO on the paper's quaternion cost (make_cost_fn), 50 particles, 300 "
                "iterations (all: it has no desired-error stop), c1 = c2 = 2, w = 1 - 0.01 i via "
                "its options handler, velocity clamp 0.009 x range per joint, boundary "
                "'nearest' (clamp); initial velocities random in the clamp (ours: 0); "
                "uses our FK")


FACTORIES: dict[str, Callable] = {
    "paper": ours("paper"), "default": ours("default"), "trac-ik": trac_ik, "rtb-lm": rtb_lm,
    "ikpy": ikpy_peer, "pyswarms": pyswarms_peer,
}
