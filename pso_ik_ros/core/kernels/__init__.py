"""Compiled kernels (numba) for every hot loop: chain FK and Jacobian, pose residuals and costs,
batched Levenberg-Marquardt with active-set limits and restarts, the swarm, self-motion.

One module per concept, named after the Python side it serves: :mod:`.layout` (every packed
index), :mod:`.rng`, :mod:`.chain`, :mod:`.pose`, :mod:`.linalg`, :mod:`.lm`, :mod:`.first`,
:mod:`.collision`, :mod:`.goals`, :mod:`.smoothing`, :mod:`.swarm`, :mod:`.tree` (several
tips), :mod:`.multi` (LM over several tips' goals), :mod:`.timing` (time-optimal timing of a joint
path, the quintic's peaks). This package re-exports their names
(``kernels.fk``, ``kernels.C_MAX_ITER``); :data:`MODULES` lists the modules.

Each kernel is the one implementation of its idea: the modules of :mod:`..core` that call
them (``chain``, ``costs``, ``rotations``, ``collision``, ``local``, ``solver``, ``pso``,
``modes``, ``tracking``, ``planner``) keep only set-up; ``lm_init`` and ``lm_run`` are called
from Python only by ``local.Rows``, the one Levenberg-Marquardt runner.
All are ``@njit(cache=True, nogil=True)``: compiled once per machine (cached beside each module),
and they release the GIL, so the node's service and a Path run in parallel on two cores.
numba checks a cached kernel against its own module's file only: after an edit of a module
that others call (``layout``, ``linalg``, ``chain``, ``lm``, ...), the callers' cached code
would be stale. So this package stamps the digest of all its sources beside the cache
(``__pycache__/kernels-sources.sha256``) and, when the sources differ from the stamp, drops
every cached kernel before the modules load (:func:`_drop_stale_cache`). With
``NUMBA_CACHE_DIR`` set, the cache lives there and a fresh directory is the caller's to give.

Shapes and units (metres, radians; prismatic joint values in metres):

- a chain is ``links`` (n + 1, 3, 4): ``links[0]`` the first joint's frame in the base frame,
  ``links[i + 1]`` the next joint's frame (for the last joint, the tool) in the moved frame of
  joint i, every joint frame turned so that the joint moves about / along its z axis; and
  ``prismatic`` (n,) int64, 1 for a slide. ``limits`` (2, n): lower, upper.
- a target is a (4, 4) pose; the residual of a pose is (p_d - p [m], rotation vector of
  R_d R^T [rad]), the orientation part weighted by ``rotation_scale`` [m/rad] in the LM cost.
- LM state of k rows: ``q`` (k, n); ``tips`` (k, 3, 4); ``jac`` (k, 6, n) geometric Jacobians
  (v [m/s], omega [rad/s] per unit joint speed); ``err`` (k, 6) weighted residuals; ``scal``
  (k, S_SIZE), see the ``S_*`` columns in :mod:`.layout`. ``cfg`` (C_SIZE,) float64, see ``C_*``.
- ``rng`` (1,) uint64: the state of a splitmix64 generator owned by the caller.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _drop_stale_cache() -> None:
    """Remove the cached kernels of this package when its sources changed since they were
    cached (any module: callers keep a compiled copy of what they call). Quietly does
    nothing where the cache is not writable or lives in NUMBA_CACHE_DIR."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for source in sorted(here.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    cache, stamp = here / "__pycache__", here / "__pycache__" / "kernels-sources.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return
        for pattern in ("*.nbi", "*.nbc"):
            for entry in cache.glob(pattern):
                entry.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        pass


_drop_stale_cache()

from .layout import (C_DAMPING, C_MAX_STEP, C_ROT_SCALE, C_POS_TOL, C_ORI_TOL, C_POSITION_ONLY,
    C_RESTART, C_MAX_ITER, C_REGION, C_BOX, C_ROT_BOUND, C_CONE, C_SIZE, REGION_EXACT,
    REGION_BOUNDS, REGION_CONE, S_COST, S_DAMPING, S_POSITION, S_ANGLE, S_PRIORITY,
    S_ITERATIONS, S_SLOW, S_SOLVED, S_SIZE, FIRST, EVERY, FAST, BUDGET_USED, EXHAUSTED,
    OBJ_QUATERNION, OBJ_MATRIX, OBJ_INVARIANT, OBJ_POSITION, CONV_PAPER, CONV_SHEPPERD, WS_Q,
    WS_TIP, WS_JAC, WS_ERR, WS_SCAL, WS_GRAM, WS_Y, WS_STEP, WS_JW, WS_CHAIN, WS_PROJ, O_STATUS,
    O_ANSWER, O_STARTED, O_ITERATIONS, O_ROW, O_COST, O_DISTANCE, O_JOINT, O_SIZE, RAN,
    TARGET_NOT_FINITE, OUT_OF_REACH, SEED_NOT_FINITE, SEED_OUTSIDE, M_INERTIA, M_C1, M_C2, M_MOVE,
    M_DESCENT_STEPS, M_STEP_MIN, M_STEP_MAX, M_FIRST_ITER, M_SIZE,
    MS_GENERATION, MS_BEST, K_MARGIN, K_WEIGHT, K_SIZE, CM_BODY, CM_A, CM_B, CM_RADIUS, CM_FIRST,
    CM_SECOND, P_W_STEP, P_W_MIN, P_C1, P_C2, P_SCALAR_R, P_DESIRED, P_MAX_GEN, P_MEMETIC_EVERY,
    P_MEMETIC_ELITE, P_SIZE, G_GENERATION, G_W, G_COST, G_SOLVED, MU_ITERATIONS, MU_ATTEMPTS,
    MU_BEST_COST, MU_SOLVED, MU_SIZE, TOPP_OK, TOPP_STALLED)
from .rng import uniforms, uniform
from .chain import LANES, sincos, fk, fk_jacobian, frames
from .pose import (pose_errors, quaternions, rotation_matrices, pose_costs, region_residual,
    region_jacobian, rotation_vector, region_lane_costs, within_tolerances)
from .lm import (SLOW_RATIO, SLOW_PENALTY, FAST_SEED_ITERATIONS, DAMPING_DOWN, DAMPING_MIN,
    DAMPING_UP, RESTART_DAMPING, lm_init, lm_run)
from .first import nearest_rows, target_distance, check_seed, solve_first, first_batch
from .collision import (capsule_distances, clearances, tree_clearances, COLLISION_OFFSET,
                        CLEARANCE_STEP)
from .goals import LIMIT_SOFTNESS, MANIPULABILITY_STEP, Goal, GOALS, goal_costs, modes_run
from .smoothing import self_motion, smooth_path
from .swarm import swarm_costs, swarm_region_costs, swarm_run
from .tree import tips_fk_jacobian
from .multi import multi_evaluate, multi_run, multi_scratch
from .timing import spline_slopes, topp_run, quintic_peaks, quintic_positions

from . import (chain, collision, first, goals, layout, linalg, lm, multi, pose, rng, smoothing,
               swarm, timing, tree)

# the kernel modules, in the order they import each other
MODULES = (layout, rng, linalg, chain, pose, lm, first, collision, goals, smoothing, swarm,
           tree, multi, timing)

__all__ = ['C_DAMPING', 'C_MAX_STEP', 'C_ROT_SCALE', 'C_POS_TOL', 'C_ORI_TOL', 'C_POSITION_ONLY',
           'C_RESTART', 'C_MAX_ITER', 'C_REGION', 'C_BOX', 'C_ROT_BOUND', 'C_CONE', 'C_SIZE',
           'REGION_EXACT', 'REGION_BOUNDS', 'REGION_CONE', 'S_COST', 'S_DAMPING', 'S_POSITION',
           'S_ANGLE',
           'S_PRIORITY', 'S_ITERATIONS', 'S_SLOW', 'S_SOLVED', 'S_SIZE', 'FIRST', 'EVERY', 'FAST',
           'BUDGET_USED', 'EXHAUSTED', 'OBJ_QUATERNION', 'OBJ_MATRIX', 'OBJ_INVARIANT',
           'OBJ_POSITION', 'CONV_PAPER', 'CONV_SHEPPERD', 'WS_Q', 'WS_TIP', 'WS_JAC', 'WS_ERR',
           'WS_SCAL', 'WS_GRAM', 'WS_Y', 'WS_STEP', 'WS_JW', 'WS_CHAIN', 'WS_PROJ', 'O_STATUS',
           'O_ANSWER',
           'O_STARTED', 'O_ITERATIONS', 'O_ROW', 'O_COST', 'O_DISTANCE', 'O_JOINT', 'O_SIZE',
           'RAN', 'TARGET_NOT_FINITE', 'OUT_OF_REACH', 'SEED_NOT_FINITE', 'SEED_OUTSIDE',
           'M_INERTIA', 'M_C1', 'M_C2', 'M_MOVE', 'M_DESCENT_STEPS', 'M_STEP_MIN', 'M_STEP_MAX',
           'M_FIRST_ITER', 'M_SIZE',
           'MS_GENERATION', 'MS_BEST', 'K_MARGIN', 'K_WEIGHT', 'K_SIZE', 'CM_BODY', 'CM_A',
           'CM_B', 'CM_RADIUS', 'CM_FIRST', 'CM_SECOND', 'P_W_STEP', 'P_W_MIN', 'P_C1', 'P_C2',
           'P_SCALAR_R', 'P_DESIRED', 'P_MAX_GEN', 'P_MEMETIC_EVERY', 'P_MEMETIC_ELITE', 'P_SIZE',
           'G_GENERATION', 'G_W', 'G_COST', 'G_SOLVED', 'uniforms', 'uniform', 'LANES', 'sincos',
           'fk', 'fk_jacobian', 'frames', 'pose_errors', 'quaternions', 'rotation_matrices',
           'pose_costs', 'region_residual', 'region_jacobian', 'rotation_vector',
           'region_lane_costs', 'within_tolerances',
           'SLOW_RATIO', 'SLOW_PENALTY', 'FAST_SEED_ITERATIONS', 'DAMPING_DOWN',
           'DAMPING_MIN', 'DAMPING_UP', 'RESTART_DAMPING', 'lm_init', 'lm_run', 'nearest_rows',
           'target_distance', 'check_seed', 'solve_first', 'first_batch', 'capsule_distances',
           'clearances', 'tree_clearances', 'COLLISION_OFFSET', 'CLEARANCE_STEP', 'LIMIT_SOFTNESS',
           'MANIPULABILITY_STEP', 'Goal', 'GOALS', 'goal_costs', 'modes_run', 'self_motion',
           'smooth_path', 'swarm_costs', 'swarm_region_costs', 'swarm_run', 'tips_fk_jacobian',
           'MU_ITERATIONS', 'MU_ATTEMPTS', 'MU_BEST_COST', 'MU_SOLVED', 'MU_SIZE',
           'multi_evaluate', 'multi_run', 'multi_scratch', 'TOPP_OK', 'TOPP_STALLED',
           'spline_slopes', 'topp_run', 'quintic_peaks', 'quintic_positions']
