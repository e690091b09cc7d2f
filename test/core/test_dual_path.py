"""The two-tip path planner (core.dual_path) on the SDA20D's two arms and torso: a box held by
both hands along a line and arcs (the relative pose held at every point and between points),
a path that leaves the reach, two synchronised tip paths, stop(). Judged by the test's own FK
(tree.fk), its own relative pose (numpy) and its own joint-linear samples (0.02 rad)."""
import math

import numpy as np
import pytest

from pso_ik_ros.core import load_robot
from pso_ik_ros.core.collision_sources import load_collision_model
from pso_ik_ros.core.dual_path import DualPathParams, plan_dual_path
from pso_ik_ros.core.multi import MultiIkSolver
from pso_ik_ros.core.rotations import axis_angle_matrix

POSITION, ANGLE = 1e-6 + 1e-9, 1e-5 + 1e-9      # the solver's tolerances [m], [rad]
BETWEEN_POSITION, BETWEEN_ANGLE = 5e-4, math.radians(0.5)   # done-when between points
SAMPLE = 0.02                                   # [rad] joint motion between own samples
STEP = 0.5                                      # [rad] max_joint_step asked
# both hands on a box 0.36 m wide in front of the torso, palms facing (found once by
# MultiIkSolver in distance mode from home; at equal joint values the arms are mirror images)
ARM = [-0.285, 0.928, -0.055, 1.605, 0.077, 0.611, -1.952]
Q0 = np.array([0.0] + ARM + ARM)
BOX = np.array([[1.0, 0, 0, 0.6], [0, 1.0, 0, 0], [0, 0, 1.0, 1.0], [0, 0, 0, 1.0]])


@pytest.fixture(scope="module")
def tree():
    return load_robot("sda20d_dual")


@pytest.fixture(scope="module")
def model(tree):
    found, _ = load_collision_model(tree, "sda20d_dual")
    assert found is not None
    return found


def solver_of(tree, model, rng=5):
    return MultiIkSolver(tree, rng, collision=model)


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def grasps_of(tree):
    return np.linalg.inv(BOX) @ tree.fk(Q0)          # (2, 4, 4): each hand in the box frame


def own_relative(poses):
    """Tip 1 in tip 0's frame of poses (..., 2, 4, 4), by numpy."""
    return np.linalg.inv(poses[..., 0, :, :]) @ poses[..., 1, :, :]


def own_errors(a, b):
    """(position [m], angle [rad]) between poses a, b (..., 4, 4)."""
    position = np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)
    r = np.swapaxes(a[..., :3, :3], -1, -2) @ b[..., :3, :3]
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    sin = np.linalg.norm(np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                                   r[..., 1, 0] - r[..., 0, 1]], -1), axis=-1) / 2.0
    return position, np.arctan2(sin, cos)


def own_samples(q):
    """Every row of q (M, N) and joint-linear samples between consecutive rows, no joint moving
    more than SAMPLE between two."""
    out = [q[:1]]
    for a, b in zip(q[:-1], q[1:]):
        n = max(1, math.ceil(np.max(np.abs(b - a)) / SAMPLE))
        t = np.arange(1, n + 1) / n
        out.append(a + t[:, None] * (b - a))
    return np.concatenate(out)


def check_points(tree, plan, targets, count):
    """The plan's waypoint rows reach targets[:count] on both tips by our FK, in order."""
    assert plan.solved == count
    rows = np.asarray(plan.waypoint_rows)
    assert len(rows) == count and np.all(np.diff(rows) > 0)
    poses = tree.fk(plan.q[rows])
    position, angle = own_errors(poses, targets[:count])
    assert position.max() <= POSITION and angle.max() <= ANGLE, (position.max(), angle.max())
    assert np.all(tree.within_limits(plan.q))


def check_held(tree, model, plan, relative):
    """Relative pose at every row (solver tolerance) and every sample (0.5 mm / 0.5 deg),
    clear of collisions, joint steps within STEP."""
    position, angle = own_errors(own_relative(tree.fk(plan.q)), relative)
    assert position.max() <= POSITION and angle.max() <= ANGLE, (position.max(), angle.max())
    samples = own_samples(plan.q)
    position, angle = own_errors(own_relative(tree.fk(samples)), relative)
    assert position.max() <= BETWEEN_POSITION and angle.max() <= BETWEEN_ANGLE, (
        position.max(), math.degrees(angle.max()))
    check_clear_and_bounded(model, plan)


def check_clear_and_bounded(model, plan):
    samples = own_samples(plan.q)
    assert model.clearance(samples)[0].min() > 0.0
    assert np.max(np.abs(np.diff(plan.q, axis=0))) <= STEP + 1e-12


def object_targets(objects, grasps):
    return np.einsum("pij,kjl->pkil", objects, grasps)


def line(count=200, offset=(0.0, 0.0, 0.25)):
    out = np.tile(BOX, (count, 1, 1))
    out[:, :3, 3] += np.linspace(0.0, 1.0, count)[:, None] * np.asarray(offset)
    return out


def turn(count=200, angle=math.radians(60)):
    """The box carried about the torso's axis (base z): needs the turntable."""
    return np.array([rot_z(a) @ BOX for a in np.linspace(0.0, angle, count)])


def swing(count=200, radius=0.15, angle=math.pi / 2):
    """The box along a quarter circle in front of the torso, turning half as much."""
    out = []
    for a in np.linspace(0.0, angle, count):
        b = rot_z(0.5 * a) @ np.eye(4)
        b[:3, 3] = BOX[:3, 3] + radius * np.array([math.cos(a) - 1.0, math.sin(a), 0.0])
        out.append(b)
    return np.array(out)


def plan(tree, model, targets, relative, **kw):
    stop, progress = kw.pop("stop", None), kw.pop("progress", None)
    return plan_dual_path(solver_of(tree, model), tree.tip_names, targets, Q0, relative=relative,
                          params=DualPathParams(max_joint_step=STEP, **kw), stop=stop,
                          progress=progress)


def test_the_start_holds_the_box_clear(tree, model):
    poses = tree.fk(Q0)
    assert np.allclose(poses[:, :3, 3], [[0.6, -0.18, 1.0], [0.6, 0.18, 1.0]], atol=5e-3)
    assert model.clearance(Q0[None])[0][0] > 0.01


@pytest.mark.parametrize("path", [line, turn, swing])
def test_an_object_path_of_200_points_is_carried_by_both_hands(tree, model, path):
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(path(), grasps)
    result = plan(tree, model, targets, relative)
    assert result.first_failed_index == -1 and result.reason == "complete", result.message
    check_points(tree, result, targets, len(targets))
    check_held(tree, model, result, relative)
    if path is turn:                 # the torso turns: both arms share it
        assert abs(result.q[-1, 0] - Q0[0]) > 0.3


def test_a_coarse_object_path_gets_intermediate_points_that_hold_the_grasp(tree, model):
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(swing(5), grasps)
    result = plan(tree, model, targets, relative)
    assert result.first_failed_index == -1, result.message
    check_points(tree, result, targets, len(targets))
    check_held(tree, model, result, relative)
    # the case needs them: straight joint-linear edges between the waypoints alone stray
    alone = own_samples(result.q[result.waypoint_rows])
    position, angle = own_errors(own_relative(tree.fk(alone)), relative)
    assert position.max() > BETWEEN_POSITION or angle.max() > BETWEEN_ANGLE


def test_an_object_point_out_of_reach_ends_the_plan_there(tree, model):
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    objects = line()
    objects[120:, 0, 3] += 3.0               # 3 m further out from point 120 on
    targets = object_targets(objects, grasps)
    result = plan(tree, model, targets, relative)
    assert result.reason == "failed"
    assert result.first_failed_index == 120
    assert "point 120 is not solved" in result.message, result.message
    assert result.fraction == pytest.approx(120 / 200)
    check_points(tree, result, targets, 120)
    check_held(tree, model, result, relative)


def test_two_synchronised_tip_paths(tree, model):
    start = tree.fk(Q0)
    count = 100
    right = np.tile(start[0], (count, 1, 1))
    right[:, 2, 3] -= np.linspace(0.0, 0.15, count)                 # right hand down 15 cm
    left = np.array([rot_z(a) @ start[1] for a in np.linspace(0.0, math.radians(15), count)])
    targets = np.stack([right, left], axis=1)
    result = plan(tree, model, targets, None)
    assert result.first_failed_index == -1, result.message
    check_points(tree, result, targets, count)
    check_clear_and_bounded(model, result)
    # not an object: the hands' relative pose changes along the way
    first, last = own_relative(tree.fk(result.q[[0, -1]]))
    position, _ = own_errors(first, last)
    assert position > 0.05


def test_stop_aborts_and_progress_counts_up(tree, model):
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(line(), grasps)
    calls, seen = [0], []

    def stop():
        calls[0] += 1
        return calls[0] > 30

    result = plan(tree, model, targets, relative, stop=stop,
                  progress=lambda done, total: seen.append((done, total)))
    assert result.reason == "stopped" and result.solved == 0 and len(result.q) == 0
    assert calls[0] == 31
    assert seen and all(total == 200 for _, total in seen)
    assert [d for d, _ in seen] == sorted({d for d, _ in seen}) and seen[-1][0] < 200


def test_bad_inputs_are_refused_by_name(tree, model):
    solver = solver_of(tree, model)
    targets = object_targets(line(3), grasps_of(tree))
    with pytest.raises(ValueError, match="unknown tip"):
        plan_dual_path(solver, ("arm_right_tool0", "nope"), targets, Q0)
    with pytest.raises(ValueError, match="two distinct tips"):
        plan_dual_path(solver, ("arm_right_tool0",) * 2, targets, Q0)
    with pytest.raises(ValueError, match="targets must be"):
        plan_dual_path(solver, tree.tip_names, targets[:, 0], Q0)
    bad = targets.copy()
    bad[1, 0, 0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        plan_dual_path(solver, tree.tip_names, bad, Q0)
    with pytest.raises(ValueError, match="seed"):
        plan_dual_path(solver, tree.tip_names, targets, Q0[:-1])
    with pytest.raises(ValueError, match="max_joint_step"):
        DualPathParams(max_joint_step=0.0)


def test_max_joint_step_refuses_a_step_no_solution_can_make(tree, model):
    # the box jumps 0.1 m from point 1 to 2; a step of at most s rad per joint moves a hand by
    # at most s times the sum over its 8 joints of their distance to it (< 1.5 m each): 12 s
    step = 0.005
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    objects = line(4, (0.0, 0.0, 0.003))
    objects[2:, 2, 3] += 0.1
    targets = object_targets(objects, grasps)
    assert 12 * step < 0.1
    result = plan_dual_path(solver_of(tree, model), tree.tip_names, targets, Q0,
                            relative=relative, params=DualPathParams(max_joint_step=step))
    assert result.first_failed_index == 2 and result.reason == "failed", result.message
    assert "max_joint_step = 0.005 rad" in result.message
    check_points(tree, result, targets, 2)
    assert np.max(np.abs(np.diff(result.q, axis=0))) <= step + 1e-12


def test_a_start_away_from_the_path_is_reported_as_the_first_step(tree, model):
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(line(50), grasps)
    result = plan_dual_path(solver_of(tree, model), tree.tip_names, targets, tree.home,
                            relative=relative, params=DualPathParams(max_joint_step=STEP))
    assert result.first_failed_index == -1, result.message
    check_points(tree, result, targets, 50)
    check_held(tree, model, result, relative)
    assert result.first_step == pytest.approx(np.max(np.abs(result.q[0] - tree.home)))
    assert result.first_step > 0.5          # home's hands are 1.5 m apart: not the box's


class JointWall:
    """The real model, plus a wall in joint space: configurations within WALL rad (Euclidean)
    of the straight joint segment qa -> qb, between 20 % and 80 % along it, collide (-1 m)."""

    WALL = 0.01

    def __init__(self, model, qa, qb):
        self.model, self.qa, self.d = model, qa, qb - qa

    def on_wall(self, q):
        q = np.atleast_2d(q)
        t = (q - self.qa) @ self.d / (self.d @ self.d)
        off = np.linalg.norm(q - (self.qa + t[:, None] * self.d), axis=1)
        return (t >= 0.2) & (t <= 0.8) & (off < self.WALL)

    def clearance(self, q):
        clear, closest = self.model.clearance(q)
        return np.where(self.on_wall(q), -1.0, clear), closest

    def describe(self, q):
        return "the joint wall" if self.on_wall(q)[0] else self.model.describe(q)


def test_an_edge_through_a_collision_between_clear_points_gets_points_around_it(tree, model):
    # two tip paths of 2 points, 0.74 rad apart: without the wall the straight edge is taken
    targets = object_targets(swing(2), grasps_of(tree))
    free = plan_dual_path(MultiIkSolver(tree, 1, collision=model), tree.tip_names, targets, Q0,
                          params=DualPathParams(max_joint_step=2.0))
    assert free.first_failed_index == -1 and len(free.q) == 2, free.message
    qa, qb = free.q
    wall = JointWall(model, qa, qb)
    assert wall.on_wall(own_samples(free.q)).any()
    result = plan_dual_path(MultiIkSolver(tree, 1, collision=wall), tree.tip_names, targets,
                            Q0, params=DualPathParams(max_joint_step=2.0))
    assert result.first_failed_index == -1, result.message
    check_points(tree, result, targets, 2)
    assert np.allclose(result.q[result.waypoint_rows], free.q)     # the same two solutions
    assert not wall.on_wall(own_samples(result.q)).any()
    assert wall.clearance(own_samples(result.q))[0].min() > 0.0


def test_an_edge_that_cannot_hold_the_grasp_ends_the_plan_before_it(tree, model):
    # 2 points a quarter circle apart, no intermediate points allowed: the straight joint edge
    # lets the box slip (centimetres) on every branch; the prefix is the seed's own solution
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(swing(2), grasps)
    result = plan_dual_path(solver_of(tree, model), tree.tip_names, targets, Q0,
                            relative=relative,
                            params=DualPathParams(max_joint_step=2.0, insert_depth=0))
    assert result.first_failed_index == 1 and result.reason == "failed", result.message
    assert "between points 0 and 1" in result.message and "relative pose" in result.message
    check_points(tree, result, targets, 1)
    assert np.max(np.abs(result.q[0] - Q0)) <= 1e-6


def test_targets_that_disagree_with_the_grasp_fail_at_the_first_such_point(tree, model):
    # no configuration meets both tip targets and a relative pose they do not have
    grasps = grasps_of(tree)
    relative = np.linalg.inv(grasps[0]) @ grasps[1]
    targets = object_targets(line(10), grasps)
    targets[6:, 1, 2, 3] += 0.05             # the left hand 5 cm higher from point 6 on
    result = plan(tree, model, targets, relative)
    assert result.first_failed_index == 6 and result.reason == "failed", result.message
    assert "point 6 is not solved" in result.message
    assert "0.05 m, " in result.message and "from the relative pose" in result.message
    check_points(tree, result, targets, 6)
    check_held(tree, model, result, relative)


# a carry of pso-ik-bench dual (seed 0, arc 17): the left arm's joint 2 reaches its limit on the
# family tracked from the start, whose solutions end at point 197 (the next is 3 rad away);
# another family, found from random starts at point 197, goes through from point 0 to the end
RESCUE_Q = np.array([-1.976658, -1.982797, 1.396527, 0.718816, 0.376691, -1.045407, 0.724097,
                     1.305518, 0.775507, -1.897646, 0.49184, -0.801445, -1.895544, -0.476928,
                     -0.607404])
RESCUE_AXIS = np.array([0.776381533, -0.174413666, 0.605649724])
RESCUE_CENTRE = np.array([-0.178415838, 0.439742551, 0.485298068])


def rescue_case(tree):
    """(targets (200, 2, 4, 4), relative): the object at the tips' midpoint (tip 0's rotation)
    turned 30 deg about RESCUE_AXIS through RESCUE_CENTRE."""
    tips = tree.fk(RESCUE_Q)
    frame = np.array(tips[0])
    frame[:3, 3] = tips[:, :3, 3].mean(axis=0)
    grasps = np.linalg.inv(frame) @ tips
    objects = []
    for t in np.linspace(0.0, 1.0, 200):
        turn = axis_angle_matrix(RESCUE_AXIS, t * math.radians(30.0))
        pose = frame.copy()
        pose[:3, :3] = turn @ frame[:3, :3]
        pose[:3, 3] = RESCUE_CENTRE + turn @ (frame[:3, 3] - RESCUE_CENTRE)
        objects.append(pose)
    return object_targets(np.array(objects), grasps), np.linalg.inv(grasps[0]) @ grasps[1]


@pytest.mark.parametrize("rescues", [4, 0])
def test_a_stop_where_another_family_goes_through_is_rescued(tree, model, rescues):
    targets, relative = rescue_case(tree)
    # budgets well above the defaults: the planner's searches are timed, and a loaded machine
    # (the fresh clone's CI) found too few solutions in the default 0.5 s / 0.1 ms to go through
    params = DualPathParams(rescues=2 * rescues, rescue_timeout=5.0, track_timeout=2e-3,
                            rung_timeout=0.25)
    result = plan_dual_path(MultiIkSolver(tree, 137, collision=model), tree.tip_names, targets,
                            RESCUE_Q, relative=relative, params=params)
    if not rescues:                  # the family from the start ends before the last points
        assert 150 < result.solved < len(targets), result.message
        return
    assert result.reason == "complete" and result.first_failed_index == -1, result.message
    check_points(tree, result, targets, len(targets))
    check_held(tree, model, result, relative)
    assert np.all(result.q >= tree.lower) and np.all(result.q <= tree.upper)
