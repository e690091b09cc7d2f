"""Solving into a PoseTolerance (issue 23): the kernels' residual is the distance outside the
region, and every answer is judged by this file's own DH product and its own outside-distance
(numpy, brute force), at the solver's tolerance (1e-6 m, 1e-5 rad)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pso_ik_ros.core import EXACT, IkSolver, PoseTolerance, PsoParams, load_robot
from pso_ik_ros.core import kernels
from pso_ik_ros.core.local import set_region

POS_TOL, ORI_TOL = 1e-6, 1e-5


@pytest.fixture(scope="module", params=["sia20d", "sda20d"])
def robot(request):
    return load_robot(request.param)


# ------------------------------------------------------------------ the test's own geometry

def own_fk(robot, q):
    """The product of the DH matrices (eq. 3), written out here."""
    pose = np.eye(4)
    for i in range(robot.dof):
        theta = q[i] + robot.theta_offset[i]
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa = math.cos(robot.alpha[i]), math.sin(robot.alpha[i])
        pose = pose @ np.array([[ct, -ca * st, sa * st, robot.a[i] * ct],
                                [st, ca * ct, -sa * ct, robot.a[i] * st],
                                [0.0, sa, ca, robot.d[i]], [0.0, 0.0, 0.0, 1.0]])
    return pose if robot.tool is None else pose @ robot.tool


def rot(axis, angle):
    """Rodrigues' rotation about a unit axis [rad]."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def own_rotvec(m):
    """The rotation vector of m by its eigenvector of eigenvalue 1 (the axis), the angle from
    the trace and the skew part's norm, the sign from the skew part."""
    skew = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    angle = math.atan2(np.linalg.norm(skew) / 2, (np.trace(m) - 1) / 2)
    values, vectors = np.linalg.eig(m)
    axis = np.real(vectors[:, np.argmin(np.abs(values - 1))])
    if axis @ skew < 0:
        axis = -axis
    return axis / np.linalg.norm(axis) * angle


def own_outside(tol: PoseTolerance, target, pose):
    """(distance outside the box [m], outside the rotation bounds or the cone [rad])."""
    rd = target[:3, :3]
    e = rd.T @ (target[:3, 3] - pose[:3, 3])
    position = np.linalg.norm(np.maximum(np.abs(e) - np.array(tol.position), 0.0))
    if tol.cone > 0:
        z = np.clip(pose[:3, 2] @ rd[:, 2], -1.0, 1.0)
        return position, max(math.acos(z) - tol.cone, 0.0)
    phi = own_rotvec(rd.T @ pose[:3, :3])
    return position, np.linalg.norm(np.maximum(np.abs(phi) - np.array(tol.rotation), 0.0))


def assert_inside(robot, tol, target, result):
    """The answer succeeded, inside the limits and the region by this file's FK, and its pose
    is that FK."""
    assert result.success, result.reason
    assert np.all(result.q >= robot.lower - 1e-12) and np.all(result.q <= robot.upper + 1e-12)
    pose = own_fk(robot, result.q)
    position, angle = own_outside(tol, target, pose)
    assert position <= POS_TOL and angle <= ORI_TOL, (position, angle)
    np.testing.assert_allclose(result.pose, pose, atol=1e-12)


def kernel_residual(tol, target, pose, rot_scale=1.0):
    cfg = np.zeros(kernels.C_SIZE)
    set_region(cfg, tol)
    err, proj = np.empty(6), np.empty((2, 3, 3))
    cost, position, angle = kernels.region_residual(
        np.ascontiguousarray(target), np.ascontiguousarray(pose[:3]), cfg, rot_scale,
        np.bool_(False), err, proj)
    return cost, position, angle, err, proj


def random_pose(rng):
    pose = np.eye(4)
    pose[:3, :3] = rot(rng.normal(size=3), rng.uniform(0, math.pi))
    pose[:3, 3] = rng.uniform(-1, 1, 3)
    return pose


# ------------------------------------------------------------------ the residual kernel

REGIONS = [PoseTolerance(position=(0.01, 0.02, 0.0), rotation=(0.05, 0.1, 0.2)),
           PoseTolerance(position=(0.0, math.inf, 0.03), rotation=(0.0, 0.0, math.pi)),
           PoseTolerance(position=(0.02, 0.02, 0.02), cone=0.3),
           PoseTolerance(position=(0.0, 0.0, 0.0), cone=0.05)]


@pytest.mark.parametrize("tol", REGIONS, ids=range(len(REGIONS)))
def test_the_kernels_distance_is_the_brute_force_one(tol):
    rng = np.random.default_rng(3)
    for _ in range(200):
        target = random_pose(rng)
        pose = target.copy()
        pose[:3, :3] = target[:3, :3] @ rot(rng.normal(size=3), rng.uniform(0, 1.0))
        pose[:3, 3] += target[:3, :3] @ rng.uniform(-0.05, 0.05, 3)
        cost, position, angle, err, _ = kernel_residual(tol, target, pose, rot_scale=0.5)
        want = own_outside(tol, target, pose)
        assert position == pytest.approx(want[0], abs=1e-12)
        assert angle == pytest.approx(want[1], abs=1e-9)
        assert cost == pytest.approx(err @ err)
        # the position rows: R_d times the signed per-axis excess
        e = target[:3, :3].T @ (target[:3, 3] - pose[:3, 3])
        excess = np.sign(e) * np.maximum(np.abs(e) - np.array(tol.position), 0.0)
        np.testing.assert_allclose(err[:3], target[:3, :3] @ excess, atol=1e-12)
        assert np.linalg.norm(err[3:]) == pytest.approx(0.5 * want[1], abs=1e-9)


def test_the_distance_is_continuous_across_the_boundary():
    """On the boundary it is 0; just across by d, it is d (not the whole error, as TRAC-IK's
    zeroing would give): box faces, a rotation bound and the cone's rim."""
    rng = np.random.default_rng(4)
    target = random_pose(rng)
    box = PoseTolerance(position=(0.01, 0.02, 0.03), rotation=(0.0, 0.0, 0.4))
    cone = PoseTolerance(position=(0.01, 0.02, 0.03), cone=0.25)
    for d in (0.0, 1e-9, 1e-6, 1e-3):
        for axis in range(3):
            pose = target.copy()
            pose[:3, 3] -= target[:3, axis] * (box.position[axis] + d)   # e = +(h + d)
            _, position, angle, _, _ = kernel_residual(box, target, pose)
            assert position == pytest.approx(d, abs=1e-12) and angle == 0.0
        spun = target.copy()
        spun[:3, :3] = target[:3, :3] @ rot([0, 0, 1], 0.4 + d)
        _, position, angle, _, _ = kernel_residual(box, target, spun)
        assert position == 0.0 and angle == pytest.approx(d, abs=1e-9)
        tilted = target.copy()
        tilted[:3, :3] = target[:3, :3] @ rot([1, 1, 0], 0.25 + d) @ rot([0, 0, 1], 2.0)
        _, _, angle, _, _ = kernel_residual(cone, target, tilted)
        assert angle == pytest.approx(d, abs=1e-9)


def test_the_projection_is_the_residuals_jacobian(robot):
    """Outside every bound, the residual's change under a joint change dq is -proj J dq (box
    and rotation bounds, by finite differences of this file's FK); for the cone its part
    along the axis u."""
    rng = np.random.default_rng(5)
    box = PoseTolerance(position=(0.001, 0.002, 0.003), rotation=(0.01, 0.02, 0.03))
    cone = PoseTolerance(position=(0.001, 0.002, 0.003), cone=0.05)
    for _ in range(5):
        q = rng.uniform(robot.lower, robot.upper) * 0.8
        target = own_fk(robot, q)
        target[:3, :3] = target[:3, :3] @ rot(rng.normal(size=3), 0.6)
        target[:3, 3] += rng.normal(size=3) * 0.05
        jac = robot.jacobian(q)
        for tol in (box, cone):
            _, _, _, err, proj = kernel_residual(tol, target, own_fk(robot, q))
            h = 1e-7
            for j in range(robot.dof):
                dq = np.zeros(robot.dof)
                dq[j] = h
                _, _, _, moved, _ = kernel_residual(tol, target, own_fk(robot, q + dq))
                fd = (moved - err) / h
                np.testing.assert_allclose(fd[:3], -proj[0] @ jac[:3, j], atol=1e-5)
                if tol is box:
                    np.testing.assert_allclose(fd[3:], -proj[1] @ jac[3:, j], atol=1e-5)
                else:
                    u = err[3:] / np.linalg.norm(err[3:])
                    assert fd[3:] @ u == pytest.approx(-(proj[1] @ jac[3:, j]) @ u, abs=1e-5)


# ------------------------------------------------------------------ solving into a region

def test_zero_tolerance_is_bit_identical_to_none(robot):
    rng = np.random.default_rng(6)
    targets = [own_fk(robot, rng.uniform(robot.lower, robot.upper)) for _ in range(8)]
    plain, zero, explicit = (IkSolver(robot, rng=11) for _ in range(3))
    for target in targets:
        a = plain.solve(target)
        b = zero.solve(target, tolerance=EXACT)
        c = explicit.solve(target, tolerance=PoseTolerance(position=(0, 0, 0)))
        assert a.success
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.q, c.q)
        assert (a.position_error, a.orientation_error) == (b.position_error,
                                                            b.orientation_error)
        # the exact path's own arithmetic: |p_d - p| summed as the kernels always did, to the
        # bit (the region path rounds R_d R_d^T (p_d - p) and differs in the last bits)
        d = target[:3, 3] - b.pose[:3, 3]
        assert b.position_error == math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    seed = robot.mid
    a = plain.solve_many(targets[0], 3, seed, mode="distance", generations=3)
    b = zero.solve_many(targets[0], 3, seed, mode="distance", generations=3, tolerance=EXACT)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.q, y.q)


def test_box_and_cone_targets_are_solved(robot):
    """From q by FK, the target moved inside the region's freedom (shifted within the box, tilted
    within the cone, spun, turned within the rotation bounds): q proves a solution exists."""
    rng = np.random.default_rng(7)
    solver = IkSolver(robot, rng=12)
    cases = 0
    for i in range(12):
        q = rng.uniform(robot.lower, robot.upper)
        pose = own_fk(robot, q)
        rd = pose[:3, :3]
        kind = i % 3
        if kind == 0:
            tol = PoseTolerance(position=(0.02, 0.01, 0.03))
            shift = rng.uniform(-1, 1, 3) * np.array(tol.position)
            target = pose.copy()
            target[:3, 3] += rd @ shift                      # e = -shift: inside the box
        elif kind == 1:
            tol = PoseTolerance(position=(0.005,) * 3, cone=0.3)
            target = pose.copy()
            axis = rng.normal(size=3)
            axis[2] = 0.0
            target[:3, :3] = rd @ rot(axis, rng.uniform(0, 0.29)) @ rot([0, 0, 1],
                                                                       rng.uniform(-3, 3))
        else:
            tol = PoseTolerance(position=(0.0, 0.0, 0.01), rotation=(0.1, 0.05, math.pi))
            phi = rng.uniform(-1, 1, 3) * np.array([0.09, 0.045, 3.0])   # R_d^T R = exp(phi)
            target = pose.copy()
            target[:3, :3] = rd @ rot(phi, -np.linalg.norm(phi))
        assert max(own_outside(tol, target, pose)) < 1e-9           # q is inside the region
        assert_inside(robot, tol, target, solver.solve(target, tolerance=tol))
        cases += 1
    assert cases == 12


def test_a_box_reaches_past_the_arm(robot):
    """A target 5 cm beyond the reach with a 10 cm box along its z: solvable, not refused as
    out of reach."""
    q = robot.mid.copy()
    pose = own_fk(robot, q)
    target = pose.copy()
    target[:3, 3] += pose[:3, 2] * 0.06
    tol = PoseTolerance(position=(0.0, 0.0, 0.1))
    assert_inside(robot, tol, target, IkSolver(robot, rng=3).solve(target, tolerance=tol))


def band_robot(robot, q, band):
    """The robot with every joint limited to q +- band [rad]: its tool orientation stays
    within sum |dq| <= dof * band of the orientation at q."""
    return dataclasses.replace(robot, lower=np.maximum(robot.lower, q - band),
                               upper=np.minimum(robot.upper, q + band), home=q.copy())


def spun_band_case(robot):
    """(q, the robot with every joint within q +- 0.15 rad, the pose at q spun 1.5 rad about
    the tool's z, a seed within 0.1 rad of q)."""
    rng = np.random.default_rng(8)
    q = rng.uniform(robot.lower + 0.2, robot.upper - 0.2)
    small = band_robot(robot, q, 0.15)
    target = own_fk(robot, q)
    target[:3, :3] = target[:3, :3] @ rot([0, 0, 1], 1.5)
    seed = np.clip(q + rng.uniform(-0.1, 0.1, robot.dof), small.lower, small.upper)
    return q, small, target, seed


def test_a_free_spin_reaches_what_the_fixed_spin_cannot(robot):
    """Every joint within q +- 0.15 rad: the tool turns by at most 0.15 dof <= 1.2 rad from its
    orientation at q, so the pose at q spun by 1.5 rad about the tool's z is out of reach
    (and a strong search agrees), but with the spin free q itself is a solution."""
    q, small, target, seed = spun_band_case(robot)
    free = PoseTolerance.free_spin()
    result = IkSolver(small, rng=1).solve(target, seed, tolerance=free)
    assert_inside(small, free, target, result)
    fixed = IkSolver(small, rng=1, timeout=2.0).solve(target, seed)
    assert not fixed.success and fixed.reason
    position, angle = own_outside(EXACT, target, own_fk(small, fixed.q))
    assert angle > 0.25                                           # 1.5 - 1.2 at least
    strong = IkSolver(small, PsoParams.preset("default", starts=64), rng=2, timeout=2.0)
    assert not strong.solve(target).success


def test_one_solver_switches_between_a_region_and_the_exact_pose(robot):
    """The same solver (a node's, serving mixed requests): the band robot's target spun 1.5
    rad (out of reach fixed, test_a_free_spin_reaches_what_the_fixed_spin_cannot) is solved
    free, refused fixed, free again (solve and solve_many); and a reachable exact target
    solved right after a region solve is reached exactly, by the test's own FK."""
    q, small, spun_target, seed = spun_band_case(robot)
    free = PoseTolerance.free_spin()
    solver = IkSolver(small, rng=1, timeout=0.2)
    assert_inside(small, free, spun_target, solver.solve(spun_target, seed, tolerance=free))
    assert not solver.solve(spun_target, seed).success
    assert not solver.solve_many(spun_target, 2, seed, distinct=0.1)[0].success
    again = solver.solve_many(spun_target, 2, seed, distinct=0.1, tolerance=free)
    assert all(r.success for r in again)
    for r in again:
        assert_inside(small, free, spun_target, r)
    exact_target = own_fk(robot, seed)               # reachable exactly, near the spun one
    solver.solve(spun_target, seed, tolerance=PoseTolerance(cone=0.3))
    result = solver.solve(exact_target, q)
    assert result.success
    position, angle = own_outside(EXACT, exact_target, own_fk(small, result.q))
    assert position <= 1e-6 and angle <= 1e-5


def test_distance_mode_uses_the_free_spin(robot):
    """The pose at q spun about the tool's z, seeded at q: with the spin free the distance
    mode's answer is q itself (cost 0); with it fixed the cost is no lower."""
    rng = np.random.default_rng(9)
    q = rng.uniform(robot.lower + 0.3, robot.upper - 0.3)
    target = own_fk(robot, q)
    target[:3, :3] = target[:3, :3] @ rot([0, 0, 1], 0.7)
    free = PoseTolerance.free_spin()
    spun = IkSolver(robot, rng=4).solve_many(target, 1, q, mode="distance", generations=5,
                                             tolerance=free)[0]
    fixed = IkSolver(robot, rng=4).solve_many(target, 1, q, mode="distance", generations=5)[0]
    assert_inside(robot, free, target, spun)
    assert fixed.success
    assert np.linalg.norm(spun.q - q) <= 1e-9
    assert np.linalg.norm(spun.q - q) <= np.linalg.norm(fixed.q - q)
    assert np.linalg.norm(fixed.q - q) > 0.1


def test_a_tolerance_that_is_not_a_pose_tolerance_is_refused():
    robot = load_robot("sia20d")
    target = own_fk(robot, robot.home)
    for params in (PsoParams.preset("paper"), PsoParams.preset("default")):
        with pytest.raises(ValueError, match="tolerance must be a PoseTolerance"):
            IkSolver(robot, params, rng=0).solve(target, tolerance=0.01)


def test_the_collision_path_keeps_the_region():
    """A ball on the seed's forearm (the seed q_a is inside the free-spin region of its pose
    spun about the tool's z, in collision); a clear solution of q_a's own pose exists (found
    here), and it is inside that region too: the avoiding solver must answer clear and inside
    the region by this file's FK."""
    from pso_ik_ros.core.collision import WORLD, Capsule, Element
    from pso_ik_ros.core.collision_sources import collision_from_params
    from pso_ik_ros.core.loading import flat_parameters
    robot = load_robot("sia20d")
    model = collision_from_params(robot, flat_parameters("sia20d"))
    q_a = robot.home.copy()
    q_a[2] = 0.6
    forearm = dict(model.world_capsules(q_a))["link_u"]
    ball = Element("ball", WORLD, (Capsule.sphere(0.5 * (forearm.a + forearm.b), 0.05),))
    world = model.with_obstacles([ball])
    assert world.clearance(q_a[None])[0][0] < 0
    others = IkSolver(robot, rng=2).solve_many(own_fk(robot, q_a), 8, seed=q_a, timeout=0.5,
                                               avoid_collisions=False)
    assert any(r.success and world.clearance(r.q[None])[0][0] >= 0.02 for r in others)
    target = own_fk(robot, q_a)
    target[:3, :3] = target[:3, :3] @ rot([0, 0, 1], 0.8)
    free = PoseTolerance.free_spin()
    solver = IkSolver(robot, rng=2, timeout=0.5, collision=world, collision_margin=0.01)
    for seed in (q_a, None):
        result = solver.solve(target, seed=seed, tolerance=free)
        assert_inside(robot, free, target, result)
        assert world.clearance(result.q[None])[0][0] >= 0.01
    through = solver.solve(target, seed=q_a, tolerance=free, avoid_collisions=False)
    np.testing.assert_array_equal(through.q, q_a)        # the seed is inside the region


@pytest.mark.parametrize("tol", [PoseTolerance(rotation=(math.pi,) * 3),
                                 PoseTolerance(position=(0.0, 0.0, 0.05),
                                               rotation=(math.pi,) * 3)],
                         ids=["position-only", "box"])
def test_the_lm_step_uses_the_freedom_on_a_three_joint_arm(tol):
    """Three joints, the orientation free: only the projected Jacobian (two or three rows) can
    be solved by a step; the full six rows would hold the free orientation still and crawl.
    From 0.1 rad off a known solution, every start must reach the region in 12 steps."""
    from pso_ik_ros.core import Tolerances
    from pso_ik_ros.core.local import LocalParams, solve_batch
    from pso_ik_ros.core.robot import DHRobot
    sia = load_robot("sia20d")
    arm = DHRobot(name="arm3", joint_names=sia.joint_names[:3], lower=sia.lower[:3],
                  upper=sia.upper[:3], max_velocity=sia.max_velocity[:3], home=sia.home[:3],
                  d=np.array([0.3, 0.0, 0.0]), a=np.array([0.0, 0.4, 0.3]),
                  alpha=np.array([math.pi / 2, 0.0, 0.0]), theta_offset=np.zeros(3))
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 3)
        target = own_fk(arm, q)
        start = np.clip(q + rng.normal(0.0, 0.1, 3), arm.lower, arm.upper)
        out = solve_batch(arm, target, start[None], LocalParams(max_iterations=12),
                          Tolerances(), region=tol)
        assert out.success
        position, _ = own_outside(tol, target, own_fk(arm, out.q))
        assert position <= POS_TOL


# ------------------------------------------------------------------ the swarm with a region
# The swarm's cost is the distance outside the region (the LM's weighted residual) and it stops
# only when a particle is inside to the solver's tolerances. The paper preset is a plain swarm:
# on an exact pose it gets to about 0.1 mm (its desired error), not to 1 µm, so its regions
# below keep a width in every fixed direction (a box, a tilt or a cone); the default preset's
# swarm (memetic LM steps, each best polished) reaches exact positions and tilts.

# the default preset made to fall back to its swarm: one random start, one LM step
FALLBACK = dict(starts=1, start_library=0, start_iterations=1)


def spun(robot, rng, angle=1.0):
    """(q, the pose at q spun by ``angle`` [rad] about the tool's z): q is inside every
    region that frees the spin."""
    q = rng.uniform(robot.lower, robot.upper) * 0.8
    target = own_fk(robot, q)
    target[:3, :3] = target[:3, :3] @ rot([0, 0, 1], angle)
    return q, target


@pytest.mark.parametrize("preset", ["paper", "default"])
def test_the_swarm_without_a_region_is_bit_identical_with_none_exact_and_zeros(robot, preset):
    """The swarm's exact path (the paper preset; the default preset forced into its swarm
    fallback): the same rng gives the same q, cost and generations with tolerance None, EXACT
    and a zero PoseTolerance."""
    params = (PsoParams.preset("paper") if preset == "paper"
              else PsoParams.preset("default", **FALLBACK))
    rng = np.random.default_rng(20)
    targets = [spun(robot, rng)[1] for _ in range(3)]
    plain, zero, explicit = (IkSolver(robot, params, rng=21) for _ in range(3))
    for target in targets:
        a = plain.solve(target)
        b = zero.solve(target, tolerance=EXACT)
        c = explicit.solve(target, tolerance=PoseTolerance(position=(0, 0, 0)))
        assert a.generations > 0                            # the swarm ran
        for other in (b, c):
            np.testing.assert_array_equal(a.q, other.q)
            assert (a.cost, a.generations, a.reason) == (other.cost, other.generations,
                                                         other.reason)


def test_the_paper_preset_solves_cone_targets_from_cold(robot):
    """No seed: the plain swarm (300 generations at most, no restart) ends inside a 2 cm box
    and a 0.3 rad cone about the spun pose of a known q on about 9 of 10 targets (35 and 38
    of 40 on the two robots when this was written): at least 6 of 8 here, every success inside
    by this file's FK and every miss outside it."""
    rng = np.random.default_rng(22)
    solver = IkSolver(robot, params=PsoParams.preset("paper"), rng=23)
    tol = PoseTolerance(position=(0.02,) * 3, cone=0.3)
    solved = 0
    for _ in range(8):
        q, target = spun(robot, rng)
        assert max(own_outside(tol, target, own_fk(robot, q))) < 1e-9
        result = solver.solve(target, tolerance=tol)
        assert 0 < result.generations <= 300
        if result.success:
            assert_inside(robot, tol, target, result)
            solved += 1
        else:
            position, angle = own_outside(tol, target, own_fk(robot, result.q))
            assert position > POS_TOL or angle > ORI_TOL
    assert solved >= 6, solved


@pytest.mark.parametrize("tol", [PoseTolerance(position=(0.01,) * 3,
                                               rotation=(0.05, 0.05, math.pi)),
                                 PoseTolerance(position=(0.005,) * 3, cone=0.1)],
                         ids=["free-spin", "cone"])
def test_the_paper_preset_solves_free_spin_and_cone_targets_from_a_nearby_seed(robot, tol):
    """Seeded as on a path (0.05 rad from a known solution q whose pose, spun 1 rad about the
    tool's z, is the target): the seed itself is outside the region's box, and the answer is
    inside the region by this file's FK."""
    rng = np.random.default_rng(24)
    solver = IkSolver(robot, params=PsoParams.preset("paper"), rng=25)
    for _ in range(4):
        q, target = spun(robot, rng)
        seed = np.clip(q + rng.uniform(-0.05, 0.05, robot.dof), robot.lower, robot.upper)
        result = solver.solve(target, seed, tolerance=tol)
        assert_inside(robot, tol, target, result)
        assert result.generations > 0


def test_the_paper_preset_reaches_a_free_spin_where_the_fixed_spin_is_out_of_reach(robot):
    """Every joint within q +- 0.15 rad (band_robot): the tool turns at most 1.2 rad from its
    orientation at q, so with the target the pose at q spun 1.5 rad about the tool's z, a
    region that fixes the spin (rotation bounds (0.02, 0.02, 0): within 0.03 rad of the
    target) is out of reach by 0.27 rad at least; freeing the spin (0.02, 0.02, pi) q itself
    is inside. The paper preset must solve the free one and miss the fixed one."""
    rng = np.random.default_rng(8)
    q = rng.uniform(robot.lower + 0.2, robot.upper - 0.2)
    small = band_robot(robot, q, 0.15)
    target = own_fk(robot, q)
    target[:3, :3] = target[:3, :3] @ rot([0, 0, 1], 1.5)
    free = PoseTolerance(position=(0.005,) * 3, rotation=(0.02, 0.02, math.pi))
    fixed = PoseTolerance(position=(0.005,) * 3, rotation=(0.02, 0.02, 0.0))
    assert max(own_outside(free, target, own_fk(small, q))) < 1e-9
    result = IkSolver(small, params=PsoParams.preset("paper"), rng=1).solve(target,
                                                                            tolerance=free)
    assert_inside(small, free, target, result)
    missed = IkSolver(small, params=PsoParams.preset("paper"), rng=1).solve(target,
                                                                            tolerance=fixed)
    assert not missed.success and missed.generations == 300
    assert own_outside(fixed, target, own_fk(small, missed.q))[1] > 0.25


@pytest.mark.parametrize("tol", [PoseTolerance.free_spin(), PoseTolerance(cone=0.05)],
                         ids=["free-spin", "cone"])
def test_the_default_presets_swarm_fallback_ends_inside_the_region(robot, tol):
    """The first batch made to miss (one random start, one LM step): the swarm (memetic steps,
    its best polished by LM) takes over and its answer is inside the region, the position and
    the tilt exact, by this file's FK."""
    rng = np.random.default_rng(26)
    solver = IkSolver(robot, PsoParams.preset("default", **FALLBACK), rng=27)
    for _ in range(3):
        _, target = spun(robot, rng)
        result = solver.solve(target, tolerance=tol)
        assert_inside(robot, tol, target, result)
        assert result.generations > 0 and "swarm" in result.reason, result.reason
        assert not result.reason.startswith("Levenberg-Marquardt")


def test_the_memetic_step_steps_into_the_region(robot):
    """run_swarm with memetic LM settings that hold a free spin: the memetic step (every 5
    generations) ends the swarm inside the region, exact position and tilt, by this file's FK;
    region settings that disagree with the memetic ones are refused."""
    from pso_ik_ros.core import Tolerances
    from pso_ik_ros.core.local import LocalParams, lm_config
    from pso_ik_ros.core.pso import run_swarm
    free = PoseTolerance.free_spin()
    _, target = spun(robot, np.random.default_rng(28))
    params = PsoParams.preset("default", memetic_every=5, memetic_elite=3)
    memetic = lm_config(LocalParams(max_iterations=3), Tolerances(), region=free)
    out = run_swarm(robot, target, params, np.random.default_rng(0), np.array([7], np.uint64),
                    memetic=memetic)
    assert out.solved and out.generations % 5 == 0 and out.cost == -math.inf
    position, angle = own_outside(free, target, own_fk(robot, out.q))
    assert position <= POS_TOL and angle <= ORI_TOL, (position, angle)
    cone = lm_config(LocalParams(), Tolerances(), region=PoseTolerance(cone=0.1))
    with pytest.raises(ValueError, match="memetic and region settings differ"):
        run_swarm(robot, target, params, np.random.default_rng(0), np.array([7], np.uint64),
                  memetic=memetic, region=cone)
