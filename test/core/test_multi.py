"""The multi-tip solver (issue 24, core/multi.py) on the SDA20D as one 15-DOF tree: every answer
is judged by this file's own chain product (numpy: base, then each joint's rotation about its
axis and its fixed transform, per tip, the tip's joints taken from q by name), its own relative
pose and region distance, at the solver's tolerance (1e-6 m, 1e-5 rad)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pso_ik_ros.core import PoseTolerance, load_robot
from pso_ik_ros.core.multi import MultiGoals, MultiIkSolver, RelativeGoal, TipGoal
from pso_ik_ros.core.tree import RobotTree, mirrored_robot

POS_TOL, ORI_TOL = 1e-6, 1e-5
TORSO_TURNED = 1.5                   # rad


@pytest.fixture(scope="module")
def tree():
    right = load_robot("sda20d")
    left = mirrored_robot(right, 1, [0, 0, 1], ("arm_right_", "arm_left_"))
    return RobotTree("sda20d_dual", (right, left))


# ------------------------------------------------------------------ the test's own geometry

def rot(axis, angle):
    """Rodrigues' rotation about ``axis`` [rad]."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def own_tip_fk(tree, q, k, upto=None):
    """Tip k's pose (4, 4) at tree joints q (N,): base @ prod(Rot(axis_i, q_i) @ after_i) @
    tool, the tip's joints looked up in q by name; ``upto``: the frame after that many joints
    (no tool)."""
    tip = tree.tips[k]
    chain = tip.chain
    pose = np.array(chain.base, dtype=float)
    count = chain.dof if upto is None else upto
    for i in range(count):
        motion = np.eye(4)
        motion[:3, :3] = rot(chain.axes[i], q[tree.joint_names.index(tip.joint_names[i])])
        pose = pose @ motion @ chain.after[i]
    if upto is None and tip.tool is not None:
        pose = pose @ tip.tool
    return pose


def angle_between(r1, r2):
    """The geodesic angle [rad] between two rotations, exact near 0 (from the skew part)."""
    m = r1.T @ r2
    s = 0.5 * np.linalg.norm([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return math.atan2(s, 0.5 * (np.trace(m) - 1.0))


def pose_error(target, pose):
    return np.linalg.norm(target[:3, 3] - pose[:3, 3]), angle_between(target[:3, :3],
                                                                      pose[:3, :3])


def assert_tips(tree, result, targets):
    """Success, inside the limits, and every tip k at targets[k] by the own FK."""
    assert result.success, result.message
    q = result.q
    assert np.all(q >= tree.lower - 1e-12) and np.all(q <= tree.upper + 1e-12)
    for k, target in targets.items():
        position, angle = pose_error(target, own_tip_fk(tree, q, k))
        assert position <= POS_TOL and angle <= ORI_TOL, (k, position, angle)


def dual_goals(tree, q):
    return MultiGoals(tuple(TipGoal(name, own_tip_fk(tree, q, k))
                            for k, name in enumerate(tree.tip_names)))


# ------------------------------------------------------------------ solves

def test_random_dual_targets_are_solved(tree):
    rng = np.random.default_rng(3)
    solver = MultiIkSolver(tree, rng=0)
    for _ in range(25):
        q_goal = rng.uniform(tree.lower, tree.upper)
        seed = rng.uniform(tree.lower, tree.upper)
        goals = dual_goals(tree, q_goal)
        result = solver.solve(goals, seed)
        assert_tips(tree, result, {k: g.target for k, g in enumerate(goals.tips)})
        assert result.tips == tree.tip_names
        assert np.all(result.position_errors <= POS_TOL)


def shoulder_and_reach(tree, k, torso):
    """Where tip k's arm starts (its second joint's origin, fixed by the torso alone: the first
    arm joint turns about the offset to it) and an upper bound of the arm's reach from there
    (the lengths of the remaining fixed translations), by the own chain."""
    q = np.zeros(tree.dof)
    q[0] = torso
    shoulder = own_tip_fk(tree, q, k, upto=2)[:3, 3]
    chain = tree.tips[k].chain
    reach = sum(np.linalg.norm(chain.after[i][:3, 3]) for i in range(2, chain.dof))
    tool = tree.tips[k].tool
    return shoulder, reach + (0.0 if tool is None else np.linalg.norm(tool[:3, 3]))


def test_target_reachable_only_with_the_turntable_turned(tree):
    """Both arms' targets from a configuration with the torso at +1.5 rad, chosen so that each
    is out of reach of its arm with the torso held at the seed's 0 (the per-arm workaround
    cannot get there); the 15-DOF solve from that seed turns the torso and meets both."""
    rng = np.random.default_rng(11)
    bounds = [shoulder_and_reach(tree, k, 0.0) for k in range(2)]
    q_goal = None
    for _ in range(20000):
        q = rng.uniform(tree.lower, tree.upper)
        q[0] = TORSO_TURNED
        if all(np.linalg.norm(own_tip_fk(tree, q, k)[:3, 3] - s) > reach + 0.02
               for k, (s, reach) in enumerate(bounds)):
            q_goal = q
            break
    assert q_goal is not None, "no configuration found whose targets the fixed torso misses"
    for k in range(2):       # sanity of the bound: at the torso of q_goal the arm does reach
        shoulder, reach = shoulder_and_reach(tree, k, TORSO_TURNED)
        assert np.linalg.norm(own_tip_fk(tree, q_goal, k)[:3, 3] - shoulder) <= reach + 1e-9
    seed = np.zeros(tree.dof)
    goals = dual_goals(tree, q_goal)
    result = MultiIkSolver(tree, rng=1).solve(goals, seed)
    assert_tips(tree, result, {k: g.target for k, g in enumerate(goals.tips)})
    assert abs(result.q[0]) > 0.1           # the turntable moved


def own_relative(tree, q, a, b):
    """Tip b's pose in tip a's frame, T_a^-1 T_b, by the own FK."""
    return np.linalg.inv(own_tip_fk(tree, q, a)) @ own_tip_fk(tree, q, b)


def test_relative_goal_alone(tree):
    """No pose goal: only the right tool's pose in the left tool's frame is fixed."""
    rng = np.random.default_rng(5)
    solver = MultiIkSolver(tree, rng=2)
    right, left = tree.tip_names
    for _ in range(5):
        q_goal = rng.uniform(tree.lower, tree.upper)
        pose = own_relative(tree, q_goal, 1, 0)
        goals = MultiGoals(relative=RelativeGoal(left, right, pose))
        result = solver.solve(goals, rng.uniform(tree.lower, tree.upper))
        assert result.success, result.message
        position, angle = pose_error(pose, own_relative(tree, result.q, 1, 0))
        assert position <= POS_TOL and angle <= ORI_TOL, (position, angle)
        assert result.relative_error is not None and len(result.position_errors) == 0
        # the tips themselves are free: the answer is not the configuration of the goal
        assert np.linalg.norm(own_tip_fk(tree, result.q, 0)[:3, 3]
                              - own_tip_fk(tree, q_goal, 0)[:3, 3]) > 1e-3


def test_pose_and_relative_goal_together(tree):
    """The left tool at a pose and the right tool fixed in its frame (a carried part)."""
    rng = np.random.default_rng(6)
    q_goal = rng.uniform(tree.lower, tree.upper)
    right, left = tree.tip_names
    pose = own_relative(tree, q_goal, 1, 0)
    goals = MultiGoals((TipGoal(left, own_tip_fk(tree, q_goal, 1)),),
                       RelativeGoal(left, right, pose))
    result = MultiIkSolver(tree, rng=4).solve(goals, rng.uniform(tree.lower, tree.upper))
    assert_tips(tree, result, {1: goals.tips[0].target})
    position, angle = pose_error(pose, own_relative(tree, result.q, 1, 0))
    assert position <= POS_TOL and angle <= ORI_TOL, (position, angle)


def test_free_spin_tolerance_is_used(tree):
    """A free spin about the right tool's z: the target is the seed's own right tool pose spun
    by 1 rad about that z. The seed is inside the region, so the answer keeps the spin (1 rad
    from the exact target) instead of turning to it; a random seed lands in the region too, by
    the own region distance (position, and the angle between the z axes)."""
    rng = np.random.default_rng(8)
    solver = MultiIkSolver(tree, rng=5)
    right, left = tree.tip_names
    seed = rng.uniform(tree.lower, tree.upper)
    spun = own_tip_fk(tree, seed, 0)
    spun[:3, :3] = spun[:3, :3] @ rot([0, 0, 1], 1.0)
    left_pose = own_tip_fk(tree, seed, 1)
    goals = MultiGoals((TipGoal(right, spun, tolerance=PoseTolerance.free_spin()),
                        TipGoal(left, left_pose)))
    for start in (seed, rng.uniform(tree.lower, tree.upper)):
        result = solver.solve(goals, start)
        assert_tips(tree, result, {1: left_pose})
        pose = own_tip_fk(tree, result.q, 0)
        assert np.linalg.norm(pose[:3, 3] - spun[:3, 3]) <= POS_TOL
        z = np.clip(pose[:3, 2] @ spun[:3, 2], -1.0, 1.0)
        assert math.acos(z) <= ORI_TOL
    result = solver.solve(goals, seed)
    assert abs(angle_between(spun[:3, :3], own_tip_fk(tree, result.q, 0)[:3, :3]) - 1.0) < 1e-6


def test_solve_many_gives_distinct_solutions(tree):
    rng = np.random.default_rng(9)
    q_goal = rng.uniform(tree.lower, tree.upper)
    goals = dual_goals(tree, q_goal)
    results = MultiIkSolver(tree, rng=6).solve_many(goals, 3, None, distinct=0.5)
    assert len(results) == 3
    for r in results:
        assert_tips(tree, r, {k: g.target for k, g in enumerate(goals.tips)})
    for i in range(3):
        for j in range(i):
            assert np.max(np.abs(results[i].q - results[j].q)) >= 0.5


def test_tracking_a_path_from_the_previous_answer(tree):
    """Both tools along small steps of a configuration path: each solve seeded with the one
    before stays on the target and takes small joint steps."""
    rng = np.random.default_rng(10)
    q0 = rng.uniform(tree.lower * 0.5, tree.upper * 0.5)
    direction = rng.normal(size=tree.dof) * 0.01
    path = [dual_goals(tree, q0 + i * direction) for i in range(10)]
    results = MultiIkSolver(tree, rng=7).solve_path(path, q0)
    for goals, r in zip(path, results):
        assert_tips(tree, r, {k: g.target for k, g in enumerate(goals.tips)})
    steps = np.max(np.abs(np.diff([r.q for r in results], axis=0)), axis=1)
    assert np.all(steps < 0.1), steps


def own_margin(tree, q):
    return float(np.min(np.minimum(q - tree.lower, tree.upper - q) / (tree.upper - tree.lower)))


def own_manipulability(tree, q, h=1e-7):
    """The sum over tips of sqrt(det(J J^T)), J (6, N) by forward differences of the own FK
    (linear rows: the tip's position; angular: the skew part of dR R^T)."""
    total = 0.0
    for k in range(len(tree.tips)):
        pose = own_tip_fk(tree, q, k)
        jac = np.empty((6, tree.dof))
        for j in range(tree.dof):
            moved = own_tip_fk(tree, q + h * np.eye(tree.dof)[j], k)
            w = (moved[:3, :3] - pose[:3, :3]) @ pose[:3, :3].T / h
            jac[:3, j] = (moved[:3, 3] - pose[:3, 3]) / h
            jac[3:, j] = 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
        total += math.sqrt(max(np.linalg.det(jac @ jac.T), 0.0))
    return total


def test_modes_improve_on_the_first_solution(tree):
    """From one seed, each mode's answer is better by the own measure than the speed answer
    (the first solution, from the seed: each mode's search starts from it, same solver seed)."""
    rng = np.random.default_rng(12)
    q_goal = rng.uniform(tree.lower, tree.upper)
    seed = rng.uniform(tree.lower, tree.upper)
    goals = dual_goals(tree, q_goal)
    targets = {k: g.target for k, g in enumerate(goals.tips)}
    answers = {mode: MultiIkSolver(tree, rng=3).solve(goals, seed, mode=mode)
               for mode in ("speed", "distance", "limits", "manipulability")}
    for r in answers.values():
        assert_tips(tree, r, targets)
    speed = answers["speed"].q
    assert (np.linalg.norm(answers["distance"].q - seed)
            < np.linalg.norm(speed - seed) - 1e-3)
    assert own_margin(tree, answers["limits"].q) > own_margin(tree, speed) + 1e-3
    assert (own_manipulability(tree, answers["manipulability"].q)
            > own_manipulability(tree, speed) + 1e-3)


class TorsoModel:
    """A stand-in collision model: clearance [m] = torso angle - ``least`` (the torso's own
    angle decides the collision)."""

    def __init__(self, least):
        self.least = least

    def clearance(self, q):
        q = np.atleast_2d(q)
        return q[:, 0] - self.least, np.zeros(len(q), dtype=np.int64)

    def describe(self, q):
        return f"torso below {self.least} rad"


def test_a_colliding_answer_is_not_success(tree):
    """Targets from a configuration with the torso at 1.0 rad, a model in which a torso under
    0.5 rad collides: the answer is clear (own check), or, when everything collides, refused
    with the model's description."""
    rng = np.random.default_rng(13)
    q_goal = rng.uniform(tree.lower, tree.upper)
    q_goal[0] = 1.0
    goals = dual_goals(tree, q_goal)
    seed = np.zeros(tree.dof)
    solver = MultiIkSolver(tree, rng=8, collision=TorsoModel(0.5), collision_margin=0.01,
                           timeout=2.0)
    result = solver.solve(goals, seed)
    assert_tips(tree, result, {k: g.target for k, g in enumerate(goals.tips)})
    assert result.q[0] - 0.5 >= 0.01
    blocked = MultiIkSolver(tree, rng=8, collision=TorsoModel(10.0), timeout=0.05)
    result = blocked.solve(goals, seed)
    assert not result.success and "torso below" in result.message
    assert blocked.solve(goals, seed, avoid_collisions=False).success


def test_a_target_out_of_reach_is_answered_at_once(tree):
    """A target 5 m from the base (the arms reach 2.7 m from the base origin by the own chain's
    fixed lengths): no success, the reason says so, the other arm's goal notwithstanding."""
    right, left = tree.tip_names
    chain = tree.tips[0].chain
    reach = sum(np.linalg.norm(a[:3, 3]) for a in chain.after) + np.linalg.norm(chain.base[:3, 3])
    far = np.eye(4)
    far[:3, 3] = (5.0, 0.0, 1.0)
    assert np.linalg.norm(far[:3, 3]) > reach
    goals = MultiGoals((TipGoal(right, far), TipGoal(left, own_tip_fk(tree, np.zeros(15), 1))))
    result = MultiIkSolver(tree, rng=0).solve(goals, np.zeros(tree.dof))
    assert not result.success and result.reason == "out of reach"
    assert f"tip '{right}'" in result.message


# ------------------------------------------------------------------ refusals

def test_bad_goals_are_refused_by_name(tree):
    solver = MultiIkSolver(tree, rng=0)
    right, left = tree.tip_names
    q = np.zeros(tree.dof)
    good = own_tip_fk(tree, q, 0)
    with pytest.raises(ValueError, match="unknown mode 'fastest'"):
        solver.solve(MultiGoals((TipGoal(right, good),)), mode="fastest")
    with pytest.raises(ValueError, match="unknown tip link 'arm_middle_tool0'"):
        solver.solve(MultiGoals((TipGoal("arm_middle_tool0", good),)))
    with pytest.raises(ValueError, match=f"tip '{right}' is listed twice"):
        solver.solve(MultiGoals((TipGoal(right, good), TipGoal(right, good))))
    nan = good.copy()
    nan[1, 3] = np.nan
    with pytest.raises(ValueError, match=f"target of tip '{left}' contains NaN"):
        solver.solve(MultiGoals((TipGoal(right, good), TipGoal(left, nan))))
    scaled = good.copy()
    scaled[:3, :3] *= 1.1
    with pytest.raises(ValueError, match=f"target of tip '{right}' is not a rigid transform"):
        solver.solve(MultiGoals((TipGoal(right, scaled),)))
    with pytest.raises(ValueError, match="relative pose .* is not a rigid transform"):
        solver.solve(MultiGoals(relative=RelativeGoal(left, right, scaled)))
    with pytest.raises(ValueError, match="tip_a and tip_b are both"):
        solver.solve(MultiGoals(relative=RelativeGoal(left, left, np.eye(4))))
    with pytest.raises(ValueError, match="nothing to solve"):
        solver.solve(MultiGoals())
    with pytest.raises(ValueError, match="weight"):
        solver.solve(MultiGoals((TipGoal(right, good, weight=-1.0),)))
    with pytest.raises(ValueError, match="seed has 8 values"):
        solver.solve(MultiGoals((TipGoal(right, good),)), seed=np.zeros(8))
    outside = np.zeros(tree.dof)
    outside[3] = 4.0
    with pytest.raises(ValueError, match=r"seed\[3\].*arm_right_joint_3_e"):
        solver.solve(MultiGoals((TipGoal(right, good),)), seed=outside)


def test_packed_goals_are_solved_as_the_goals_themselves(tree):
    """A path's goals packed once: the same answers, bit for bit, as the goals (same rng, no
    timeout), each at its targets by the own FK; another solver's packing is checked again."""
    rng = np.random.default_rng(12)
    q0 = rng.uniform(tree.lower * 0.5, tree.upper * 0.5)
    direction = rng.normal(size=tree.dof) * 0.01
    path = [dual_goals(tree, q0 + i * direction) for i in range(6)]
    plain, packed = MultiIkSolver(tree, rng=3), MultiIkSolver(tree, rng=3)
    once = [packed.pack(g) for g in path]
    seed_a = seed_b = q0
    for goals, fast in zip(path, once):
        a, b = plain.solve(goals, seed_a), packed.solve(fast, seed_b)
        assert a.success and np.array_equal(a.q, b.q) and a.message == b.message
        assert_tips(tree, b, {k: g.target for k, g in enumerate(goals.tips)})
        seed_a, seed_b = a.q, b.q
    with pytest.raises(ValueError, match="goals must be a MultiGoals"):
        MultiIkSolver(tree, rng=3).pack(once[0])
