"""Rotation <-> quaternion conversions and the three objectives on hand-worked cases."""
import math

import numpy as np
import pytest

from pso_ik_ros.core import make_cost_fn, matrix_from_quaternion, quaternion_from_matrix
from pso_ik_ros.core.costs import pose_errors
from pso_ik_ros.core.rotations import (axis_angle_matrix, quaternion_from_matrix_paper,
                                       rotation_angle)


def random_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def same_rotation(q1, q2, atol=1e-12):
    """Q and -q are the same rotation."""
    sign = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(q1, sign * q2, atol=atol)


def pose(rotation=np.eye(3), position=(0.0, 0.0, 0.0)):
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


def test_round_trip_on_random_rotations():
    q = random_quaternions(np.random.default_rng(0), 2000)
    matrices = matrix_from_quaternion(q)
    np.testing.assert_allclose(matrices @ np.swapaxes(matrices, 1, 2),
                               np.broadcast_to(np.eye(3), matrices.shape), atol=1e-12)
    back = quaternion_from_matrix(matrices)
    assert back.shape == (2000, 4) and np.all(back[:, 0] >= 0)
    same_rotation(back, q)
    np.testing.assert_allclose(matrix_from_quaternion(back), matrices, atol=1e-12)


def test_round_trip_on_the_180_degree_family():
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(500, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    axes = np.vstack([axes, np.eye(3),
                      [[1, -1, 0], [0, 1, -1], [1, 1, 1]] / np.sqrt([[2], [2], [3]])])
    q = np.hstack([np.zeros((len(axes), 1)), axes])          # 180 deg about each axis
    matrices = matrix_from_quaternion(q)
    np.testing.assert_allclose(np.trace(matrices, axis1=1, axis2=2), -1.0, atol=1e-12)
    same_rotation(quaternion_from_matrix(matrices), q)
    # Tool pointing straight down: R = diag(1, -1, -1) is 180 deg about x.
    same_rotation(quaternion_from_matrix(np.diag([1.0, -1.0, -1.0])), np.array([0.0, 1, 0, 0]))


def test_paper_conversion_agrees_away_from_180_degrees_and_is_wrong_at_it():
    rng = np.random.default_rng(2)
    q = random_quaternions(rng, 1000)
    q[:, 0] = np.abs(q[:, 0]) + 0.05                         # eta > 0: the formula's domain
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    matrices = matrix_from_quaternion(q)
    np.testing.assert_allclose(quaternion_from_matrix_paper(matrices), q, atol=1e-7)
    np.testing.assert_allclose(quaternion_from_matrix_paper(pose(matrices[0])), q[0], atol=1e-7)
    # 180 deg about (1, -1, 0)/sqrt(2): every sgn() sees 0 and returns +1, so the paper's
    # conversion gives (0, .71, .71, 0), the 180 deg turn about (1, 1, 0): another rotation.
    true = np.array([0.0, 1.0, -1.0, 0.0]) / math.sqrt(2)
    paper = quaternion_from_matrix_paper(matrix_from_quaternion(true))
    assert rotation_angle(true, paper) == pytest.approx(math.pi, abs=1e-6)


def test_rotation_angle_is_exact_for_tiny_and_large_angles():
    for angle in (1e-9, 1e-5, 0.3, 3.0, math.pi):
        q = quaternion_from_matrix(axis_angle_matrix([1.0, 2.0, -0.5], angle))
        identity = np.array([1.0, 0, 0, 0])
        assert rotation_angle(identity, q) == pytest.approx(angle, rel=1e-9)
        assert rotation_angle(identity, -q) == pytest.approx(angle, rel=1e-9)


# Hand-worked case: the target is the identity at (0.1, 0.2, 0.3) m; the pose is 3 mm off in x
# and 4 mm in z (5 mm) and turned by theta about z, so q_c = (cos(theta/2), 0, 0, sin(theta/2)).
THETA = 0.2
TARGET = pose(position=(0.1, 0.2, 0.3))
MOVED = pose(axis_angle_matrix([0, 0, 1], THETA), (0.103, 0.2, 0.304))


def test_paper_quaternion_objective_by_hand():
    expected = 5.0 + 200.0 * ((1 - math.cos(THETA / 2)) + math.sin(THETA / 2))
    for conversion in ("paper", "shepperd"):
        cost = make_cost_fn(TARGET, "quaternion", quaternion_conversion=conversion)
        assert cost(MOVED[None])[0] == pytest.approx(expected, rel=1e-12)
        assert cost(TARGET[None])[0] == pytest.approx(0.0, abs=1e-12)


def test_paper_matrix_objective_by_hand():
    # R_z(theta) - I has |cos - 1| twice and |sin| twice.
    expected = 5.0 + 60.0 * (2 * (1 - math.cos(THETA)) + 2 * math.sin(THETA))
    cost = make_cost_fn(TARGET, "matrix")
    assert cost(MOVED[None])[0] == pytest.approx(expected, rel=1e-12)


def test_invariant_objective_by_hand_and_under_sign_flip():
    cost = make_cost_fn(TARGET, "quaternion_invariant")
    assert cost(MOVED[None])[0] == pytest.approx(5.0 + 200.0 * THETA / 2, rel=1e-12)
    # Near 180 deg (tool pointing straight down) the paper's objective can see q vs -q as a
    # large error for a rotation one microradian away; the invariant one does not.
    down = pose(np.diag([1.0, -1.0, -1.0]))
    nearby = pose(np.diag([1.0, -1.0, -1.0]) @ axis_angle_matrix([1.0, 1.0, 0.0], 1e-6))
    invariant = make_cost_fn(down, "quaternion_invariant")(nearby[None])[0]
    assert invariant == pytest.approx(200.0 * 0.5e-6, rel=1e-6)
    paper = make_cost_fn(down, "quaternion")(nearby[None])[0]
    assert paper > 100.0


def test_costs_are_batched_and_pose_errors_are_si():
    batch = np.stack([TARGET, MOVED, MOVED])
    for objective in ("quaternion", "matrix", "quaternion_invariant"):
        values = make_cost_fn(TARGET, objective)(batch)
        assert values.shape == (3,) and values[0] == pytest.approx(0.0, abs=1e-12)
        assert values[1] == values[2] > 0
    position, angle = pose_errors(TARGET, batch)
    np.testing.assert_allclose(position, [0.0, 0.005, 0.005], atol=1e-15)
    np.testing.assert_allclose(angle, [0.0, THETA, THETA], atol=1e-14)


def test_unknown_objective_is_refused():
    with pytest.raises(ValueError, match="objective"):
        make_cost_fn(TARGET, "euler")
