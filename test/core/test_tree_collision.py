"""The collision model of a kinematic tree (issue 24): sda20d_dual's capsules on its 16 bodies,
judged by the test's own FK (:mod:`test_tree`) and its own segment distance; the live
arm-to-arm and arm-to-torso pairs; serial models unchanged, bit for bit, against main."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pso_ik_ros.core import flat_parameters, load_robot
from pso_ik_ros.core.collision import Capsule, Element, WORLD
from pso_ik_ros.core.collision_sources import collision_from_params, load_collision_model
from test_tree import LEFT, RIGHT, own_body_poses, own_mirror

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def tree():
    return load_robot("sda20d_dual")


@pytest.fixture(scope="module")
def model(tree):
    model, warnings = load_collision_model(tree, "sda20d_dual")
    assert warnings == [] and model is not None
    return model


def own_segment_distance(p1, q1, p2, q2, samples=4001):
    """Distance [m] between segments p1 -> q1 and p2 -> q2: the exact distance from points
    along the first (``samples`` of them) to the second, minimised (over by at most
    |q1 - p1| / (2 (samples - 1)) m)."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    points = p1 + s * (q1 - p1)
    d2 = q2 - p2
    length = float(d2 @ d2)
    t = np.zeros(len(points)) if length < 1e-18 else np.clip((points - p2) @ d2 / length, 0, 1)
    return float(np.min(np.linalg.norm(points - (p2 + t[:, None] * d2), axis=1)))


def own_world(model, q):
    """Each element's capsules in the base frame by the test's own body poses:
    {name: [(a, b, radius)]}."""
    poses = own_body_poses(q)
    out = {}
    for e in model.elements:
        pose = np.eye(4) if e.body == WORLD else poses[e.body]
        out[e.name] = [(pose[:3, :3] @ c.a + pose[:3, 3], pose[:3, :3] @ c.b + pose[:3, 3],
                        c.radius) for c in e.capsules]
    return out


def own_pair_distance(world, first, second):
    return min(own_segment_distance(a1, b1, a2, b2) - r1 - r2
               for a1, b1, r1 in world[first] for a2, b2, r2 in world[second])


def own_clearance(model, q):
    """(smallest signed distance [m], its pair) over the model's checked pairs."""
    world = own_world(model, q)
    return min((own_pair_distance(world, a, b), (a, b)) for a, b in model.pairs)


def reach(tree, q, tip, joints, target, steps=300):
    """Damped least squares moving tip's position to target (3,) with the given tree joints
    (a construction only: the answers are judged by the test's own geometry)."""
    q = np.array(q, dtype=float)
    for _ in range(steps):
        pose, jac = tree.fk_and_jacobian(q)
        error = target - pose[tip][:3, 3]
        j = jac[tip][:3][:, joints]
        q[joints] = np.clip(q[joints] + j.T @ np.linalg.solve(j @ j.T + 1e-4 * np.eye(3), error),
                            tree.lower[joints], tree.upper[joints])
    return q


def test_the_params_block_is_the_builtin_model(tree, model):
    same = collision_from_params(tree, flat_parameters("sda20d_dual"))
    assert [e.name for e in same.elements] == [e.name for e in model.elements]
    assert same.pairs == model.pairs
    bodies = {e.name: e.body for e in model.elements}
    assert bodies["base_link"] == 0 and bodies["torso"] == 1
    links = ("s", "l", "e", "u", "r", "b", "t")
    assert [bodies[f"arm_right_link_{x}"] for x in links] == list(range(2, 9))
    assert [bodies[f"arm_left_link_{x}"] for x in links] == list(range(9, 16))


def test_left_capsules_mirror_the_right_ones(tree, model):
    """At equal arm values each left capsule (model.world_capsules) is its right capsule
    reflected in the sagittal plane, and both sit where the test's own FK puts them."""
    rng = np.random.default_rng(11)
    for q in rng.uniform(tree.lower, tree.upper, (10, tree.dof)):
        q[8:] = q[1:8]
        placed = {}
        for name, c in model.world_capsules(q):
            placed.setdefault(name, []).append(c)
        own = own_world(model, q)
        m = own_mirror(q[0])
        for name, capsules in placed.items():
            for c, (a, b, _) in zip(capsules, own[name]):
                np.testing.assert_allclose([c.a, c.b], [a, b], rtol=0, atol=1e-12)
            if name.startswith("arm_left_"):
                for left, right in zip(capsules, placed[name.replace("left", "right")]):
                    np.testing.assert_allclose(left.a, m[:3, :3] @ right.a + m[:3, 3], atol=1e-9)
                    np.testing.assert_allclose(left.b, m[:3, :3] @ right.b + m[:3, 3], atol=1e-9)
                    assert left.radius == right.radius


def test_live_and_disabled_pairs(model):
    pairs = {frozenset(p) for p in model.pairs}
    for live in (("arm_left_link_t", "arm_right_link_r"), ("arm_left_link_b", "arm_right_link_u"),
                 ("arm_left_link_l", "torso"), ("arm_right_link_t", "torso"),
                 ("arm_left_link_s", "arm_right_link_s")):
        assert frozenset(live) in pairs, live
    for off in (("arm_right_link_b", "arm_right_link_e"), ("arm_left_link_b", "arm_left_link_e"),
                ("arm_left_link_s", "torso"), ("arm_right_link_s", "torso"),  # adjacent
                ("arm_left_link_s", "arm_left_link_l")):
        assert frozenset(off) not in pairs, off


def test_home_is_clear(tree, model):
    own, pair = own_clearance(model, tree.home)
    assert own > 0.01, pair
    clearance, closest = model.clearance(tree.home)
    assert clearance[0] > 0.01
    assert abs(clearance[0] - own) < 1e-4


def test_clearance_is_the_own_geometry_on_random_configurations(tree, model):
    q = np.random.default_rng(12).uniform(tree.lower, tree.upper, (25, tree.dof))
    clearance, closest = model.clearance(q)
    for row, c, k in zip(q, clearance, closest):
        own, pair = own_clearance(model, row)
        assert abs(c - own) < 2e-4, (c, own, pair)
        world = own_world(model, row)
        assert abs(own_pair_distance(world, *model.closest_pair(int(k))) - c) < 2e-4


def test_left_hand_into_the_right_forearm(tree, model):
    """The right arm reaches across the midline; the left hand is put on its forearm (the
    middle of arm_right_link_r's capsule): negative clearance, an arm_left_/arm_right_ pair,
    and the test's own distance of that pair negative too."""
    q = reach(tree, tree.home, 0, RIGHT[1:], np.array([0.6, 0.3, 1.25]))
    forearm = own_world(model, q)["arm_right_link_r"][0]
    q = reach(tree, q, 1, LEFT[1:], 0.5 * (forearm[0] + forearm[1]))
    clearance, closest = model.clearance(q)
    first, second = model.closest_pair(int(closest[0]))
    assert clearance[0] < -0.01
    assert {first.split("_link_")[0], second.split("_link_")[0]} == {"arm_left", "arm_right"}
    world = own_world(model, q)
    assert own_pair_distance(world, first, second) < -0.01
    assert own_pair_distance(world, "arm_left_link_t", "arm_right_link_r") < 0.0
    text = model.describe(q[None])
    assert "inside" in text and "arm_left_" in text and "arm_right_" in text


def test_right_hand_into_the_torso(tree, model):
    q = reach(tree, tree.home, 0, RIGHT[1:], np.array([0.12, 0.0, 1.15]))
    clearance, closest = model.clearance(q)
    pair = model.closest_pair(int(closest[0]))
    assert clearance[0] < -0.05 and "torso" in pair
    assert own_pair_distance(own_world(model, q), *pair) < -0.05
    assert "torso" in model.describe(q)


def test_obstacles_join_a_tree_model(tree, model):
    """A ball at the left tool at home: the closest pair is the ball and the left arm."""
    tool = tree.fk(tree.home)[1][:3, 3]
    ball = Element("ball", WORLD, (Capsule.sphere(tool, 0.05),))
    world = model.with_obstacles([ball])
    assert world.robot is tree and world.obstacles == (ball,)
    clearance, closest = world.clearance(tree.home)
    pair = world.closest_pair(int(closest[0]))
    assert clearance[0] < 0 and "ball" in pair and any(p.startswith("arm_left_") for p in pair)
    assert ("ball", "arm_right_link_t") in [tuple(sorted(p)) for p in world.pairs] or \
        ("arm_right_link_t", "ball") in world.pairs
    names = {name for name, _ in world.world_capsules(tree.home)}
    assert "ball" in names


@pytest.mark.parametrize("name", ["sia20d", "sda20d"])
def test_serial_clearance_is_bit_identical_to_main(name):
    """test/core/serial_clearance_main.npz: main's (de4fc2e) clearances and closest pairs of
    300 random configurations (rng 24) of each serial model."""
    reference = np.load(HERE / "serial_clearance_main.npz")
    robot = load_robot(name)
    model = collision_from_params(robot, flat_parameters(name))
    clearance, closest = model.clearance(reference[f"{name}_q"])
    np.testing.assert_array_equal(clearance, reference[f"{name}_clearance"])
    np.testing.assert_array_equal(closest, reference[f"{name}_closest"])
