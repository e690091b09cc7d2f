"""Paths with a tolerance (issue 23, item 3): ``plan_path(..., tolerance=)`` plans every point
anywhere inside one PoseTolerance about its pose, and checks its edges outside it.

Every plan is judged by the robot's FK and this file's own geometry (numpy: the rotation vector
of R_d^T R, the distance outside a box, a slerp by rotation vectors), at the solver's
tolerance (1e-6 m, 1e-5 rad), never by what the planner reports about itself.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from pso_ik_ros.core import EXACT, IkSolver, PoseTolerance, PsoParams, load_robot
from pso_ik_ros.core.edges import edge_deviation, segment_deviation
from pso_ik_ros.core.planner import PlannerParams, _smooth, plan_path
from pso_ik_ros.core.robot import DHRobot

from test_tolerance_solve import own_outside, own_rotvec   # the region's geometry, one copy

POS_TOL, ORI_TOL = 1e-6, 1e-5
SIA = load_robot("sia20d")
FREE = PoseTolerance.free_spin()

# ------------------------------------------------------------------ the test's own geometry


def rot(axis, angle):
    """Rodrigues' rotation about a unit axis [rad]."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def own_slerp(ra, rb, t):
    """R_a exp(t log(R_a^T R_b)), by rotation vectors."""
    phi = own_rotvec(ra.T @ rb)
    angle = np.linalg.norm(phi)
    return ra if angle == 0.0 else ra @ rot(phi, t * angle)


def own_edge_samples(robot, q, step):
    """(edge, t, tool pose) at joint-space samples: every ``step`` rad of the path's largest
    joint step, at least 3 inside each edge (the planner's rule), and one more between every
    pair of those (denser than the planner checks)."""
    count = int(max(3, np.ceil(np.abs(np.diff(q, axis=0)).max() / step)))
    out = []
    for e in range(len(q) - 1):
        for k in range(1, 2 * count + 2):
            t = k / (2 * count + 2)
            out.append((e, t, robot.fk(q[e] + t * (q[e + 1] - q[e]))))
    return out


def own_edge_outside(tol, targets, e, t, pose):
    """(the tool's distance outside the box about the requested segment [m]: its offset from
    the segment's nearest point in the nearer target's frame; its angle outside the rotation
    bounds or cone about the slerped targets [rad])."""
    a, b = targets[e][:3, 3], targets[e + 1][:3, 3]
    p = pose[:3, 3]
    ab = b - a
    s = 0.0 if ab @ ab == 0.0 else min(max((p - a) @ ab / (ab @ ab), 0.0), 1.0)
    d = p - (a + s * ab)
    frame = targets[e if t <= 0.5 else e + 1][:3, :3]
    position = np.linalg.norm(np.maximum(np.abs(frame.T @ d) - np.array(tol.position), 0.0))
    requested = np.eye(4)
    requested[:3, :3] = own_slerp(targets[e][:3, :3], targets[e + 1][:3, :3], t)
    requested[:3, 3] = p
    return position, own_outside(tol, requested, pose)[1]


def assert_plan_inside(robot, plan, targets, tol, params=None, edges=True):
    """Complete, every point inside the limits and the region by FK, every result's pose that
    FK, every joint step within max_joint_step, and (``edges``) every edge sample within
    max_cartesian_deviation of the segment outside the box and max_angular_deviation outside
    the rotation bounds."""
    params = params or PlannerParams()
    assert plan.complete, plan.reason
    assert plan.tolerance == tol
    q = plan.q
    assert q.shape == (len(targets), robot.dof)
    assert np.all(q >= robot.lower - 1e-12) and np.all(q <= robot.upper + 1e-12)
    for i, (target, result) in enumerate(zip(targets, plan.results)):
        pose = robot.fk(q[i])
        position, angle = own_outside(tol, target, pose)
        assert position <= POS_TOL and angle <= ORI_TOL, (i, position, angle)
        assert result.success
        np.testing.assert_allclose(result.pose, pose, atol=1e-12)
        np.testing.assert_allclose((result.position_error, result.orientation_error),
                                   (position, angle), atol=1e-7)
    assert np.abs(np.diff(q, axis=0)).max() <= params.max_joint_step
    if edges:
        for e, t, pose in own_edge_samples(robot, q, params.deviation_step):
            position, angle = own_edge_outside(tol, targets, e, t, pose)
            assert position <= params.max_cartesian_deviation, (e, t, position)
            assert angle <= params.max_angular_deviation, (e, t, angle)


def spin_about_z(pose, angle):
    out = pose.copy()
    out[:3, :3] = pose[:3, :3] @ rot([0, 0, 1], angle)
    return out


# ------------------------------------------------------------------ a planar arm: closed form

A1, A2, A3 = 0.5, 0.4, 0.2                    # link lengths [m]; A3: the tool's offset
PLANAR = DHRobot(name="planar3", joint_names=("j1", "j2", "j3"),
                 lower=np.array([-2.5, 0.1, -1.0]), upper=np.array([2.5, 2.8, 1.0]),
                 max_velocity=np.ones(3), home=np.array([0.0, 1.5, 0.0]),
                 d=np.zeros(3), a=np.array([A1, A2, A3]), alpha=np.zeros(3),
                 theta_offset=np.zeros(3))


def wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def planar_solutions(p, yaw):
    """Every solution (q1, q2, q3) of the planar arm for the tool at (p, yaw) (the axes are
    parallel, the tool's z along them: yaw = q1 + q2 + q3): the wrist at p - A3 (cos, sin) yaw,
    the elbow's two closed-form angles; in (-pi, pi] (the limits are inside it)."""
    w = np.asarray(p[:2], dtype=float) - A3 * np.array([math.cos(yaw), math.sin(yaw)])
    c2 = (w @ w - A1 * A1 - A2 * A2) / (2 * A1 * A2)
    if abs(c2) > 1.0:
        return []
    out = []
    for q2 in (math.acos(c2), -math.acos(c2)):
        q1 = math.atan2(w[1], w[0]) - math.atan2(A2 * math.sin(q2), A1 + A2 * math.cos(q2))
        out.append(np.array([wrap(q1), wrap(q2), wrap(yaw - q1 - q2)]))
    return out


def within(robot, q):
    return bool(np.all(q >= robot.lower) and np.all(q <= robot.upper))


@pytest.mark.parametrize("backward", [False, True], ids=["ends-infeasible", "starts-infeasible"])
def test_a_path_infeasible_at_the_fixed_spin_completes_with_it_free(backward):
    """The planar arm along x = 0.7 m, y from -0.3 to 0.5 m (``backward``: from 0.5 to -0.3),
    tool yaw 0. By the closed form, poses 0-8 have a solution within the limits and pose 9 has
    none (its q3 is past -1 rad on the one elbow inside q2's limits): the fixed plan ends at
    pose 9 (backward: at pose 0, nothing solved; the first rung must then come from inside
    the region). With the yaw free, the joint path q3 = 0 (the 2R closed form with links A1,
    A2 + A3) is inside the limits with steps of 0.053 rad: the free plan must complete."""
    targets = np.repeat(np.eye(4)[None], 30, axis=0)
    targets[:, 0, 3] = 0.7
    targets[:, 1, 3] = np.linspace(-0.3, 0.5, 30)[::-1 if backward else 1]
    feasible = [any(within(PLANAR, q) for q in planar_solutions(t[:3, 3], 0.0))
                for t in targets]
    first_infeasible = feasible.index(False)                       # the proof, fixed
    assert first_infeasible == (0 if backward else 9)
    assert all(feasible[:first_infeasible])
    known = []
    for t in targets:                                              # the proof, free
        x, y = t[0, 3], t[1, 3]
        b = A2 + A3
        q2 = math.acos((x * x + y * y - A1 * A1 - b * b) / (2 * A1 * b))
        known.append([math.atan2(y, x) - math.atan2(b * math.sin(q2), A1 + b * math.cos(q2)),
                      q2, 0.0])
    known = np.array(known)
    assert all(within(PLANAR, q) for q in known)
    assert np.abs(np.diff(known, axis=0)).max() < 0.06
    np.testing.assert_allclose(PLANAR.fk(known)[:, :3, 3], targets[:, :3, 3], atol=1e-12)
    seed = known[0]
    fixed = plan_path(IkSolver(PLANAR, rng=0), targets, seed=seed)
    assert not fixed.complete and fixed.first_failed_index == first_infeasible, fixed.reason
    free = plan_path(IkSolver(PLANAR, rng=0), targets, seed=seed, tolerance=FREE)
    assert_plan_inside(PLANAR, free, targets, FREE)
    assert fixed.tolerance is EXACT


# ------------------------------------------------------------------ SIA20D seams


def seam(points=30):
    """A line of ``points`` poses 1 cm apart along the tool's x at a fixed tool z, from a bent
    configuration: (the joint path that reaches it, by the fixed-spin planner, and its FK)."""
    q0 = np.radians([0, 30, 0, 60, 0, 40, 0])
    start = SIA.fk(q0)
    line = np.repeat(start[None], points, axis=0)
    line[:, :3, 3] += 0.01 * np.arange(points)[:, None] * start[:3, 0]
    plan = plan_path(IkSolver(SIA, rng=3), line, seed=q0)
    assert plan.complete, plan.reason
    return plan.q, SIA.fk(plan.q)


def test_a_seam_spun_about_the_tool_is_planned_inside_a_free_spin():
    """The seam's poses each spun about tool z by a growing angle, -3 to +3 rad: a joint path
    inside the free spin exists (the seam's own); the free-spin plan completes inside the region
    by FK, and it chose spins other than the targets' (it need not turn the tool 6 rad)."""
    q, base = seam()
    spins = np.linspace(-3.0, 3.0, len(base))
    targets = np.array([spin_about_z(pose, a) for pose, a in zip(base, spins)])
    for pose, target in zip(SIA.fk(q), targets):                   # the known solution
        assert max(own_outside(FREE, target, pose)) <= 1e-9
    plan = plan_path(IkSolver(SIA, rng=1), targets, seed=q[0], tolerance=FREE)
    assert_plan_inside(SIA, plan, targets, FREE)
    chosen = [abs(own_rotvec(t[:3, :3].T @ r.pose[:3, :3])[2])
              for t, r in zip(targets, plan.results)]
    assert max(chosen) > 1.0                       # the reached spin is not the target's


def test_a_cone_and_a_millimetre_box_path_is_planned_inside():
    """The seam's targets tilted 3 degrees off the tool z about alternating axes and moved
    0.6 mm: the seam's own joint path is inside a 5 degree cone and a 1 mm box about each, so a
    plan exists; the plan completes inside by FK."""
    tol = PoseTolerance(position=(1e-3,) * 3, cone=math.radians(5.0))
    q, base = seam(24)
    rng = np.random.default_rng(4)
    targets = base.copy()
    for i, pose in enumerate(targets):
        axis = np.array([1.0, 0.0, 0.0]) if i % 2 else np.array([0.0, 1.0, 0.0])
        pose[:3, :3] = pose[:3, :3] @ rot(axis, math.radians(3.0))
        pose[:3, 3] += pose[:3, :3] @ (6e-4 * rng.uniform(-1.0, 1.0, 3))
    for pose, target in zip(SIA.fk(q), targets):
        assert max(own_outside(tol, target, pose)) <= 1e-9
    plan = plan_path(IkSolver(SIA, rng=2), targets, seed=q[0], tolerance=tol)
    assert_plan_inside(SIA, plan, targets, tol)


def test_zero_tolerance_is_bit_identical_to_none():
    q, targets = seam(20)
    seed = q[0] + 0.05
    plans = [plan_path(IkSolver(SIA, rng=9), targets, seed=seed, tolerance=tolerance)
             for tolerance in (None, EXACT, PoseTolerance(position=(0, 0, 0)))]
    for plan in plans[1:]:
        np.testing.assert_array_equal(plan.q, plans[0].q)
        assert plan.reason == plans[0].reason
        assert plan.max_deviation == plans[0].max_deviation
        assert [(r.position_error, r.orientation_error) for r in plan.results] == [
            (r.position_error, r.orientation_error) for r in plans[0].results]
        assert plan.tolerance is EXACT and plan.max_angular_deviation == 0.0


def test_the_paper_preset_plans_greedily_inside_the_region():
    """The paper's preset (the swarm alone, each pose seeded by the one before) with a region:
    the seam spun -0.5 .. 0.5 rad about the tool, free spin in a 1 mm box (the plain swarm
    meets 1 µm where the region leaves some width, :mod:`.pso`), every point inside by FK; a
    tolerance that is not a PoseTolerance is refused by name."""
    q, base = seam(5)
    targets = np.array([spin_about_z(pose, a) for pose, a in
                        zip(base, np.linspace(-0.5, 0.5, len(base)))])
    tol = PoseTolerance(position=(1e-3,) * 3, rotation=(0.0, 0.0, math.pi))
    plan = plan_path(IkSolver(SIA, PsoParams.preset("paper"), rng=0), targets, seed=q[0],
                     tolerance=tol)
    assert plan.reason.startswith("greedy"), plan.reason
    assert_plan_inside(SIA, plan, targets, tol, edges=False)
    with pytest.raises(ValueError, match="tolerance must be a PoseTolerance"):
        plan_path(IkSolver(SIA, rng=0), targets, tolerance=0.01)


def test_an_edge_that_turns_outside_the_tolerance_is_dropped():
    """Two poses 0.8 and 0.6 rad apart on the SIA20D's wrist joints, in a 5 cm box with the
    orientation fixed: the joint line between them turns off the slerped orientation by more
    than 0.02 rad (this file's geometry says so of the plan allowed 1 rad), so with the default
    max_angular_deviation the plan ends before the edge, naming the angle."""
    tol = PoseTolerance(position=(0.05,) * 3)
    bent = np.radians([0, 30, 0, 60, 0, 40, 0])
    targets = SIA.fk(np.stack([bent, bent + np.array([0, 0, 0, 0, 0.8, 0.6, 0])]))
    loose = PlannerParams(max_angular_deviation=1.0)
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=bent, tolerance=tol, params=loose)
    assert_plan_inside(SIA, plan, targets, tol, loose)
    turned = max(own_edge_outside(tol, targets, e, t, pose)[1]
                 for e, t, pose in own_edge_samples(SIA, plan.q, 0.02))
    assert turned > PlannerParams().max_angular_deviation
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=bent, tolerance=tol)
    assert plan.first_failed_index == 1, plan.reason
    assert "turns" in plan.reason and "max_angular_deviation 0.02 rad" in plan.reason
    assert max(own_outside(tol, targets[0], SIA.fk(plan.q[0]))) <= 1e-5
    with pytest.raises(ValueError, match="max_angular_deviation"):
        PlannerParams(max_angular_deviation=0.0)


# ------------------------------------------------------------------ the parts


def test_smoothing_spends_the_free_spin():
    """A seam whose last joint (its axis the tool z) jitters +-0.1 rad pose by pose: inside
    the free spin about the seam's poses spun 1.5 rad (too far for the projection to reach the
    spun pose itself in its 6 steps of 0.2 rad), so the smoothing may take the jitter out
    through the spin: the squared steps must fall below a tenth, every point still inside by
    FK. At the exact poses (the jitter in them) it cannot."""
    q, base = seam(20)
    jittered = q.copy()
    jittered[:, 6] += 0.1 * (-1.0) ** np.arange(len(q))
    before = np.sum(np.diff(jittered, axis=0) ** 2)
    params = PlannerParams()
    for tol, at_most, at_least in ((FREE, 0.1, 0.0), (EXACT, 1.0, 0.5)):
        targets = (np.array([spin_about_z(pose, 1.5) for pose in base]) if tol is FREE
                   else SIA.fk(jittered))
        smooth = jittered.copy()
        _smooth(SIA, IkSolver(SIA).tolerances, targets, smooth, np.ones(7), smooth[0], params,
                tol)
        after = np.sum(np.diff(smooth, axis=0) ** 2)
        assert at_least * before <= after <= at_most * before, (tol, before, after)
        for pose, target in zip(SIA.fk(smooth), targets):
            position, angle = own_outside(tol, target, pose)
            assert position <= POS_TOL and angle <= ORI_TOL


def test_a_repair_searches_inside_the_region():
    """A ball 2.5 cm into the forearm's end at q_a, which is inside the free spin of its pose
    spun 1.5 rad: the planner's repair of q_a, with the region, finds joints clear by the
    margin, inside the region by FK and within max_joint_step of q_a (at the exact spun pose
    the nearest it finds are 1.6 rad away)."""
    from pso_ik_ros.core import planner
    from pso_ik_ros.core.collision import WORLD, Capsule, Element
    from pso_ik_ros.core.collision_sources import collision_from_params
    from pso_ik_ros.core.loading import flat_parameters
    model = collision_from_params(SIA, flat_parameters("sia20d"))
    q_a = np.radians([0, 30, 0, 60, 0, 40, 0])
    forearm = dict(model.world_capsules(q_a))["link_u"]
    ball = Element("ball", WORLD, (Capsule.sphere(forearm.b + np.array([0.0, 0.1, 0.0]), 0.02),))
    world = model.with_obstacles([ball])
    assert world.clearance(q_a[None])[0][0] < 0
    target = spin_about_z(SIA.fk(q_a), 1.5)
    assert max(own_outside(FREE, target, SIA.fk(q_a))) <= 1e-9
    solver = IkSolver(SIA, rng=2, collision=world, collision_margin=0.01)
    params = PlannerParams(repair_timeout=100.0)              # ended by its generations
    repaired = planner._repair(solver, world, params, FREE, target, q_a, q_a)
    assert repaired is not None
    assert world.clearance(repaired[None])[0][0] >= 0.01
    assert np.abs(repaired - q_a).max() <= params.max_joint_step
    position, angle = own_outside(FREE, target, SIA.fk(repaired))
    assert position <= POS_TOL and angle <= ORI_TOL


def test_edge_deviation_is_the_distance_outside_the_tolerance():
    """edge_deviation against this file's own geometry at the same sample points, on a jittery
    SIA20D path with targets off it; with a zero box the position is the exact distance from
    the segment (segment_deviation's), and the exact pose checks no angle."""
    rng = np.random.default_rng(5)
    q = np.radians([0, 30, 0, 60, 0, 40, 0]) + np.cumsum(rng.normal(0, 0.05, (6, 7)), axis=0)
    targets = SIA.fk(q + rng.normal(0, 0.01, q.shape))
    step = 0.02
    count = int(max(3, np.ceil(np.abs(np.diff(q, axis=0)).max() / step)))
    for tol in (PoseTolerance(position=(2e-3, 0.0, 5e-3), rotation=(0.0, 0.01, math.pi)),
                PoseTolerance(position=(1e-3,) * 3, cone=0.02), EXACT):
        position, angle = edge_deviation(SIA, q, targets, step, tol)
        own = np.zeros((len(q) - 1, 2))
        for e in range(len(q) - 1):
            for k in range(1, count + 1):            # the planner's own sample points
                t = k / (count + 1)
                pose = SIA.fk(q[e] + t * (q[e + 1] - q[e]))
                own[e] = np.maximum(own[e], own_edge_outside(tol, targets, e, t, pose))
        np.testing.assert_allclose(position, own[:, 0], rtol=1e-9, atol=1e-12)
        if tol.exact:
            assert np.all(angle == 0.0)
            np.testing.assert_array_equal(position, segment_deviation(SIA, q, targets, step))
        else:
            np.testing.assert_allclose(angle, own[:, 1], rtol=1e-6, atol=1e-9)
            assert np.any(own[:, 1] > 0.0) and np.any(own[:, 0] > 0.0)   # something outside
