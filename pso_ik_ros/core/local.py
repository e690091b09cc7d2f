"""Local solver: damped least squares (Levenberg-Marquardt) on the pose error, inside the limits.

Not in the paper. The default preset uses it on a path to try the previous solution first, then
on many starts at once (cold solves), and to polish each swarm's best particle (pick_ik's
gradient-then-memetic). One batched implementation serves all three.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .targets import random_configurations



@dataclass(frozen=True)
class LocalParams:
    """Parameters of the damped-least-squares polish."""

    max_iterations: int = 25         # Jacobian steps per call
    damping: float = 1e-2            # initial lambda of (J J^T + lambda^2 I) [m or rad]
    max_step: float = 0.2            # largest joint change per step [rad]
    rotation_scale: float = 0.5      # metres per radian of orientation error in the residual

    def __post_init__(self) -> None:
        if self.max_iterations < 0 or self.damping <= 0 or self.max_step <= 0 \
                or self.rotation_scale <= 0:
            raise ValueError("LocalParams: max_iterations >= 0, damping, max_step and "
                             "rotation_scale > 0")


def _probe_terms() -> np.ndarray:
    """Constant (3, 3, 4) tensor C with rotation_probe(R_d) = einsum(C, R_d) (see there)."""
    terms = np.zeros((3, 3, 4))                 # [a, b, column]
    for column, (a, b) in enumerate([(2, 1), (0, 2), (1, 0)]):   # v = (r21 - r12, ...) / 2
        terms[a, b, column] += 0.5
        terms[b, a, column] -= 0.5
    for a in range(3):
        terms[a, a, 3] = 1.0                                      # the trace
    return terms


_PROBE_TERMS = _probe_terms()


def rotation_probe(target: np.ndarray) -> np.ndarray:
    """(9, 4) matrix B with ``R_c.ravel() @ B = (v, trace)`` of R_d R_c^T for the target's
    rotation R_d: v = sin(angle) * axis (half the skew part) and the trace, both linear in R_c
    ((R_d R_c^T)[a, b] = sum_j R_d[a, j] R_c[b, j]), so a batch of them is one (k, 9) @ (9, 4)
    product."""
    rd = np.asarray(target, dtype=float)[:3, :3]
    return np.einsum("abc,aj->bjc", _PROBE_TERMS, rd).reshape(9, 4)


def pose_residuals(target: np.ndarray, tips: np.ndarray, position_only: bool = False,
                   probe: np.ndarray | None = None):
    """Residuals of a batch of tip poses (k, 4, 4) against ``target`` (4, 4).

    Returns (residual (k, 6) or (k, 3): p_d - p_c [m] then the rotation vector of R_d R_c^T
    [rad]; position errors (k,) [m]; geodesic angles (k,) [rad]). The angle is atan2 of the
    half-difference vector's norm and the half trace, exact from 0 to 180 degrees. ``probe``:
    :func:`rotation_probe` of the target, if already computed.
    """
    if probe is None:
        probe = rotation_probe(target)
    k = len(tips)
    dp = target[:3, 3] - tips[:, :3, 3]
    position = np.sqrt(np.einsum("ij,ij->i", dp, dp))
    vt = tips[:, :3, :3].reshape(k, 9) @ probe                     # (v, trace) per row
    v = vt[:, :3]
    sine = np.sqrt(np.einsum("ij,ij->i", v, v))
    angle = np.arctan2(sine, 0.5 * (vt[:, 3] - 1.0))
    if position_only:
        return dp, position, angle
    scale = np.divide(angle, sine, out=np.ones_like(angle), where=sine > 1e-12)
    out = np.empty((k, 6))
    out[:, :3] = dp
    np.multiply(v, scale[:, None], out=out[:, 3:])
    return out, position, angle


@dataclass(frozen=True)
class BatchOutcome:
    """Best row of a batched local solve: joints (n,) [rad], its errors [m], [rad], whether it
    met the tolerances, iterations run; ``rows`` (k, n): where every row ended; its ``tip``."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    success: bool
    iterations: int
    rows: np.ndarray
    tip: np.ndarray                  # (4, 4) tool pose of q [m]
    solved: np.ndarray               # (k,) bool: which rows are inside both tolerances


def solve_batch(robot, target: np.ndarray, q0: np.ndarray, params: LocalParams,
                position_tolerance: float, orientation_tolerance: float, *,
                rng: np.random.Generator | None = None, position_only: bool = False,
                deadline: float | None = None, clock=None,
                initial: tuple[np.ndarray, np.ndarray] | None = None,
                every_row: bool = False) -> BatchOutcome:
    """Levenberg-Marquardt on k starts at once, q0 (k, n) [rad]: one batched FK + Jacobian and
    one (k, 6, 6) solve per iteration, no loop over rows. Each row keeps its own damping; a row
    whose step made it worse goes back (the Jacobian of its last accepted point is kept, so no
    extra FK) and damps harder. With ``rng``, a row that stalls restarts from random joints
    (TRAC-IK's random restarts). Stops at the first row inside both tolerances, after
    ``max_iterations``, or at ``deadline`` (``clock()`` seconds). ``initial``: the starts'
    tip poses (k, 4, 4) and Jacobians (k, 6, n) when known already (a start library).
    ``every_row``: the rows are separate problems (branches of a path): go on until every row
    is inside tolerance (a solved row stays put), and report which are in ``solved``."""
    lower, upper = robot.lower, robot.upper
    q = np.clip(np.array(q0, dtype=float, ndmin=2), lower, upper)
    k = len(q)
    rows = 3 if position_only else 6
    weights = np.array([1.0, 1.0, 1.0] + [params.rotation_scale] * 3)[:rows]
    eye = np.eye(rows)
    probe = rotation_probe(target)

    def evaluate(rows_q, known=None):
        """Tips, Jacobians, errors [m], [rad], weighted residuals and their squares of rows."""
        tips_, jac_ = robot.fk_and_jacobian(rows_q) if known is None else known
        residual, position_, angle_ = pose_residuals(target, tips_, position_only, probe)
        ew_ = residual * weights
        return tips_, jac_, position_, angle_, ew_, np.einsum("ij,ij->i", ew_, ew_)

    tips, jac, position, angle, ew, cost = evaluate(q, initial)
    tips, jac = np.array(tips), np.array(jac)      # own, writable copies (kept per row below)
    damping = np.full(k, params.damping)
    iterations = 0

    def finish(i):
        return BatchOutcome(q[i].copy(), float(position[i]), float(angle[i]), bool(ok[i]),
                            iterations, q, tips[i].copy(), ok)

    while True:
        ok = position <= position_tolerance
        if not position_only:
            ok &= angle <= orientation_tolerance
        if ok.all() if every_row else ok.any():
            return finish(int(np.argmax(ok)))
        if iterations >= params.max_iterations or (deadline is not None and clock() > deadline):
            return finish(int(np.argmin(cost)))
        iterations += 1
        jw = jac[:, :rows] * weights[:, None]
        # Joints held at a limit by the descent direction J^T e stay there: their columns go,
        # so the others do the work (an active set) instead of steps clipped away every time.
        at_lower, at_upper = q <= lower, q >= upper
        if at_lower.any() or at_upper.any():
            descent = (ew[:, None, :] @ jw)[:, 0]
            blocked = (at_lower & (descent < 0.0)) | (at_upper & (descent > 0.0))
            jw *= ~blocked[:, None, :]
        jwt = jw.transpose(0, 2, 1)
        normal = jw @ jwt
        normal += (damping ** 2)[:, None, None] * eye
        step = (jwt @ np.linalg.solve(normal, ew[..., None]))[..., 0]
        largest = np.abs(step).max(axis=1)
        step *= (params.max_step / np.maximum(largest, params.max_step))[:, None]
        if every_row:
            step[ok] = 0.0
        candidate = np.clip(q + step, lower, upper)
        tips_c, jac_c, position_c, angle_c, ew_c, cost_c = evaluate(candidate)
        better = cost_c < cost
        damping = np.where(better, np.maximum(damping * 0.3, 1e-6), damping * 10.0)
        if rng is not None:
            stalled = damping > 1e2
            if stalled.any():        # a fresh random start, taken whatever its cost
                candidate[stalled] = random_configurations(robot, int(stalled.sum()), rng)
                tips_c, jac_c, position_c, angle_c, ew_c, cost_c = evaluate(candidate)
                better |= stalled
                damping[stalled] = params.damping
        np.copyto(q, candidate, where=better[:, None])
        np.copyto(tips, tips_c, where=better[:, None, None])
        np.copyto(jac, jac_c, where=better[:, None, None])
        np.copyto(ew, ew_c, where=better[:, None])
        np.copyto(cost, cost_c, where=better)
        np.copyto(position, position_c, where=better)
        np.copyto(angle, angle_c, where=better)
