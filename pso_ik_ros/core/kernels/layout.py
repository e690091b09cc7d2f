"""Every packed index of the kernels' arrays, in one place: the LM settings (``C_*``) and
per-row state (``S_*``), solve_first's answer (``O_*``), the modes' settings (``M_*``) and
collision settings (``K_*``) (their weights follow :data:`.goals.GOALS`), the swarm's settings
(``P_*``) and state (``G_*``), the modes of lm_run and its results, the objectives; and the
typed constants kernels pass to kernels."""
from __future__ import annotations

import numpy as np


# the options of every kernel: cached on disk, the GIL released
JIT = dict(cache=True, nogil=True)

# cfg columns: LM settings, (C_SIZE,) float64, written by local.lm_config
C_DAMPING = 0          # a row's damping at its start and after a restart (lambda) [m]
C_MAX_STEP = 1         # largest joint change of one step [rad or m]; longer steps are shortened
C_ROT_SCALE = 2        # weight of the orientation residual in the cost [m/rad]
C_POS_TOL = 3          # position tolerance [m]
C_ORI_TOL = 4          # orientation tolerance [rad]
C_POSITION_ONLY = 5    # 1: the position alone (3 residual rows), 0: the pose (6)
C_RESTART = 6          # 1: a row whose damping passes RESTART_DAMPING restarts at random joints
C_MAX_ITER = 7         # steps of one row at most, in all
C_REGION = 8           # the goal region (PoseTolerance): REGION_EXACT, REGION_BOUNDS, REGION_CONE
C_BOX = 9              # C_BOX .. C_BOX + 2: box half-widths along the target's x, y, z [m]
C_ROT_BOUND = 12       # .. + 2: bounds of the target-frame rotation vector [rad] (BOUNDS)
C_CONE = 15            # the cone's half-angle about the target's z [rad] (CONE)
C_SIZE = 16
# cfg[C_REGION]: the residual is the pose's distance outside the region about the target
REGION_EXACT = 0       # no region: the exact pose, the original kernels' path
REGION_BOUNDS = 1      # a box and rotation-vector bounds (TRAC-IK's model)
REGION_CONE = 2        # a box and a tool-z cone with any spin
# scal columns: per-row LM state, (k, S_SIZE) float64
S_COST = 0             # the row's cost, the squared weighted residual
S_DAMPING = 1          # the row's damping now
S_POSITION = 2         # position error [m]: with a region, the distance outside its box
S_ANGLE = 3            # orientation error [rad]: with a region, the distance outside its bounds
S_PRIORITY = 4         # cost times SLOW_PENALTY ** S_SLOW: the lowest steps next (FIRST)
S_ITERATIONS = 5       # steps taken
S_SLOW = 6             # slow steps counted (cost cut by less than SLOW_RATIO); -1: restarted
S_SOLVED = 7           # 1: inside both tolerances
S_SIZE = 8
# lm_run modes
FIRST = 0              # best-first over the rows; the first row solved answers
EVERY = 1              # every row its own problem, stepped in turn until each is solved
FAST = 2               # row 0 alone while each step cuts its cost tenfold
# lm_run results besides a row index
BUDGET_USED = -1       # the call's budget is spent: call again
EXHAUSTED = -2         # every row at its cap (or FAST ended)
# objectives of pose_costs / the swarm
OBJ_QUATERNION = 0     # the paper's position and quaternion cost
OBJ_MATRIX = 1         # position and rotation-matrix difference
OBJ_INVARIANT = 2      # position and the frame-invariant rotation angle
OBJ_POSITION = 3       # the position alone
# quaternion conversions of the quaternion cost
CONV_PAPER = 0         # the paper's conversion
CONV_SHEPPERD = 1      # Shepperd's (stable for every rotation)
# Constants that kernels pass to other kernels, typed as serving passes them (int64, bool): a
# Python literal (0, False, FIRST) would compile the callee once more for Literal[int](0), and
# each extra signature of the LM costs seconds of the first start. numpy scalars are not
# literals, so every caller shares one signature.
ZERO_I64, ONE_I64 = np.int64(0), np.int64(1)
FALSE_B, TRUE_B = np.bool_(False), np.bool_(True)
FIRST_I64, EVERY_I64, FAST_I64 = np.int64(FIRST), np.int64(EVERY), np.int64(FAST)


# workspace of the LM step (lm.lm_workspace, a tuple): the candidate row's state (index 0 of
# each), the step's linear algebra, the chain's scratch
WS_Q = 0               # candidate joints (1, n)
WS_TIP = 1             # candidate tip (1, 3, 4)
WS_JAC = 2             # candidate Jacobian (1, 6, n)
WS_ERR = 3             # candidate residual (1, 6)
WS_SCAL = 4            # candidate state (1, S_SIZE)
WS_GRAM = 5            # J J^T + damping^2 I (6, 6), then its Cholesky factor
WS_Y = 6               # right-hand side, then solution (6,)
WS_STEP = 7            # the joint step (n,)
WS_JW = 8              # the weighted, active-set Jacobian (6, n)
WS_CHAIN = 9           # chain.chain_scratch(n): t, cs, frames
WS_PROJ = 10           # a region's row projections (2, 3, 3): linear, angular rows (base frame)

# solve_first's answer ``out`` (O_SIZE,) float64
O_STATUS = 0           # RAN, or the check that failed (below)
O_ANSWER = 1           # first_batch's answer: a row index, BUDGET_USED or EXHAUSTED
O_STARTED = 2          # rows started
O_ITERATIONS = 3       # LM steps taken
O_ROW = 4              # the answer's row
O_COST = 5             # its cost
O_DISTANCE = 6         # the target's distance from the base origin [m] (NaN: not finite)
O_JOINT = 7            # SEED_OUTSIDE: the seed's first joint outside its limits
O_SIZE = 8
# solve_first's status
RAN = 0                # the checks passed and the first batch ran
TARGET_NOT_FINITE = 1  # a NaN or inf in the target
OUT_OF_REACH = 2       # the target is farther than the reach
SEED_NOT_FINITE = 3    # a NaN or inf in the seed
SEED_OUTSIDE = 4       # a seed joint outside its limits (by more than the slack)

# the mode search's weights, (len(goals.GOALS),) float64: one per goal, in the table's order
# mode search settings, (M_SIZE,) float64, see modes.SearchParams
M_INERTIA = 0          # the PSO move's inertia
M_C1 = 1               # its cognitive coefficient
M_C2 = 2               # its social coefficient
M_MOVE = 3             # 1: the PSO move from the second generation, 0: none
M_DESCENT_STEPS = 4    # null-space steps of a particle inside tolerance, per generation
M_STEP_MIN = 5         # smallest null-space step size
M_STEP_MAX = 6         # largest null-space step size
M_FIRST_ITER = 7       # LM steps of the first generation's projection
M_SIZE = 8
# modes_run's state (2,) float64
MS_GENERATION = 0      # generations run
MS_BEST = 1            # the global best cost (inf: none yet)
# modes_run's swarm, a tuple, every array updated in place (P particles, n joints)
SW_X = 0               # particles (P, n) [rad]
SW_V = 1               # velocities (P, n) [rad / generation]
SW_BEST_X = 2          # personal bests (P, n)
SW_BEST_F = 3          # their costs (P,) (inf: none yet)
SW_GLOBAL_X = 4        # the global best (n,)
SW_STATE = 5           # (2,): MS_GENERATION, MS_BEST
SW_STEP = 6            # each particle's null-space step (P,) [rad]
SW_F_NOW = 7           # each particle's cost now (P,) (inf: outside tolerance)
# LM rows as a tuple (modes_run's rows and its one descent row): the WS_Q .. WS_SCAL positions,
# q (k, n), tips (k, 3, 4), jac (k, 6, n), err (k, 6), scal (k, S_SIZE)
# the goals' gradient scratch (goals.gradient_scratch, a tuple; n + 1 lanes)
GS_LANES = 0           # configurations (n + 1, n)
GS_T = 1               # the chain's tool poses (12, n + 1)
GS_CS = 2              # the chain's sines and cosines (2, n + 1)
GS_FRAMES = 3          # the chain's joint frames (n, 12, n + 1)
GS_JAC = 4             # a Jacobian (6, n)
GS_GRAM = 5            # J J^T (6, 6)

# collision settings of modes_run, (K_SIZE,) float64
K_MARGIN = 0           # clearance under which a configuration is penalised [m]
K_WEIGHT = 1           # the penalty's slope [1/m]
K_SIZE = 2
# the collision model's kernel arguments (collision.CollisionModel.kernel_args, a tuple)
CM_BODY = 0            # each capsule's body (C,) int64: 0 the base, -1 the world (see clearances)
CM_A = 1               # each capsule's first end point in its body's frame (C, 3) [m]
CM_B = 2               # its second end point (C, 3) [m]
CM_RADIUS = 3          # its radius (C,) [m]
CM_FIRST = 4           # the first capsule of each pair to check (K,) int64
CM_SECOND = 5          # the second one (K,) int64

# pso settings, (P_SIZE,) float64, see pso.PsoParams
P_W_STEP = 0           # the inertia's decrease per generation
P_W_MIN = 1            # the inertia's floor
P_C1 = 2               # cognitive coefficient
P_C2 = 3               # social coefficient
P_SCALAR_R = 4         # 1: one pair r1, r2 per generation, 0: per particle and joint
P_DESIRED = 5          # the cost that stops the swarm
P_MAX_GEN = 6          # generations at most, in all
P_MEMETIC_EVERY = 7    # generations between memetic LM steps (0: none)
P_MEMETIC_ELITE = 8    # personal bests that take the memetic step
P_SIZE = 9
# swarm state (4,) float64
G_GENERATION = 0       # generations run
G_W = 1                # the inertia w now
G_COST = 2             # the global best cost
G_SOLVED = 3           # 1: a memetic step met the goal

# the multi-tip LM's state (multi.multi_run), (MU_SIZE,) float64, counted up across calls
MU_ITERATIONS = 0      # LM steps taken
MU_ATTEMPTS = 1        # starts taken (the seed's included)
MU_BEST_COST = 2       # the lowest stacked cost seen [m^2] (inf: none yet)
MU_SOLVED = 3          # 1: a start met every goal
MU_SIZE = 4

# what timing.topp_run returns
TOPP_OK = 0            # timed
TOPP_STALLED = 1       # a stage with zero speed at both its ends: the path cannot be timed
