"""Every packed index of the kernels' arrays, in one place: the LM settings (``C_*``) and
per-row state (``S_*``), solve_first's answer (``O_*``), the modes' weights (``W_*``), settings
(``M_*``) and collision settings (``K_*``), the swarm's settings (``P_*``) and state (``G_*``),
the modes of lm_run and its results, the objectives; and the typed constants kernels pass to
kernels."""
from __future__ import annotations

import numpy as np


_JIT = dict(cache=True, nogil=True)

# cfg columns (LM settings, float64)
C_DAMPING, C_MAX_STEP, C_ROT_SCALE, C_POS_TOL, C_ORI_TOL, C_POSITION_ONLY, C_RESTART, \
    C_MAX_ITER = range(8)
C_SIZE = 8
# scal columns (per-row LM state)
S_COST, S_DAMPING, S_POSITION, S_ANGLE, S_PRIORITY, S_ITERATIONS, S_SLOW, S_SOLVED = range(8)
S_SIZE = 8
# lm_run modes
FIRST, EVERY, FAST = 0, 1, 2
# lm_run results besides a row index
BUDGET_USED, EXHAUSTED = -1, -2
# objectives of pose_costs / the swarm
OBJ_QUATERNION, OBJ_MATRIX, OBJ_INVARIANT, OBJ_POSITION = 0, 1, 2, 3
CONV_PAPER, CONV_SHEPPERD = 0, 1
# Constants that kernels pass to other kernels, typed as serving passes them (int64, bool): a
# Python literal (0, False, FIRST) would compile the callee once more for Literal[int](0), and
# each extra signature of the LM costs seconds of the first start. numpy scalars are not
# literals, so every caller shares one signature.
_ZERO, _ONE = np.int64(0), np.int64(1)
_FALSE, _TRUE = np.bool_(False), np.bool_(True)
_FIRST, _EVERY, _FAST = np.int64(FIRST), np.int64(EVERY), np.int64(FAST)


# solve_first: what ``out`` holds, and its status codes
O_STATUS, O_ANSWER, O_STARTED, O_ITERATIONS, O_ROW, O_COST, O_DISTANCE, O_JOINT = range(8)
O_SIZE = 8
RAN, TARGET_NOT_FINITE, OUT_OF_REACH, SEED_NOT_FINITE, SEED_OUTSIDE = range(5)

# weights of the mode search's terms, (W_SIZE,) float64, each term a cost (lower is better):
# ||q - ref||_2 [rad], -sqrt(det(J J^T)) (manipulability), -min over joints of the distance to
# the nearer limit / range (limit margin)
W_DISTANCE, W_MANIPULABILITY, W_LIMITS = range(3)
W_SIZE = 3
# mode search settings (float64), see modes.SearchParams
M_INERTIA, M_C1, M_C2, M_MOVE, M_DESCENT_STEPS, M_STEP_MIN, M_STEP_MAX, M_FIRST_ITER = range(8)
M_SIZE = 8

# collision settings of modes_run (float64): the margin [m] and the penalty's slope [1/m]
K_MARGIN, K_WEIGHT = range(2)
K_SIZE = 2

# pso settings (float64), see PsoParams
P_W_STEP, P_W_MIN, P_C1, P_C2, P_SCALAR_R, P_DESIRED, P_MAX_GEN, P_MEMETIC_EVERY, \
    P_MEMETIC_ELITE = range(9)
P_SIZE = 9
# swarm state (float64): generation, inertia w, global best cost, stop flag (1 goal met by a
# memetic step)
G_GENERATION, G_W, G_COST, G_SOLVED = range(4)
