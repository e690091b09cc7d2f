"""pso-ik-bench dual without the peers: the tree's URDF and the per-arm arms against our FK, a
tiny run judged by our FK (the targets' own configurations solve, the same moved by 1e-4 rad on
one left-arm joint fail, a solver with a wrong FK is excluded, ours with the tree's collision
model solves clear), the per-arm workaround's merge, the page's structure, and the carried
object: its judge (a slip at a waypoint, at an intermediate row or between rows, a collision),
and a known carry (the box of test_dual_path) planned by plan_dual_path and held."""
import numpy as np
import pytest

from pso_ik_ros.bench import dual
from pso_ik_ros.bench.dual import carry
from pso_ik_ros.bench.dual.report import carry_done_when
from pso_ik_ros.bench.dual.solvers import ARM_OURS, OURS, DualPeer
from pso_ik_ros.core import robot_from_urdf
from pso_ik_ros.core.costs import pose_errors

TARGETS = 5
WRONG_JOINT = "arm_left_joint_4_u"
WRONG_BY = 1e-4              # [rad]: far beyond 1e-6 m at the left tool


@pytest.fixture(scope="module")
def tree():
    return dual.dual_tree()


@pytest.fixture(scope="module")
def model(tree):
    found, note = dual.dual_collision_model(tree)
    assert "sda20d_dual" in note
    return found


def brute_fk(tree, k, q):
    """Tip k's pose by the test's own product of the tip's URDF chain (our URDF reader)."""
    return robot_from_urdf(dual.urdf_from_tree(tree), tree.base_frame,
                           tree.tip_names[k]).fk(q[tree.index[k]])


def test_tree_urdf_and_the_arm_beyond_the_torso_match_our_fk(tree):
    rng = np.random.default_rng(3)
    for q in tree.lower + rng.random((5, tree.dof)) * (tree.upper - tree.lower):
        poses = tree.fk(q)
        for k, tip in enumerate(tree.tips):
            assert np.max(np.abs(brute_fk(tree, k, q) - poses[k])) < 1e-9
            arm = dual.arm_beyond_trunk(tip, "trunk")
            idx = tree.index[k]
            split = dual.torso_transform(tip, q[idx[0]]) @ arm.fk(q[idx[1:]])
            assert np.max(np.abs(split - poses[k])) < 1e-9
    # one URDF, the trunk once: 15 moving joints
    assert dual.urdf_from_tree(tree).count('type="revolute"') == tree.dof


def answers(cases, name, change=None):
    """A solver that answers each target's own configuration (found by its target), moved by
    ``change`` (q -> q) when given; its FK is ours, or ``fk`` when given."""
    def make(tree, urdf, seed, workdir, budget, collision=None, fk=None):
        def solve(targets, q0):
            for q, own in zip(cases.configurations, cases.targets):
                if np.array_equal(own, targets):
                    return q if change is None else change(q.copy())
            return None                               # the warm-up targets
        return DualPeer(name, fk or tree.fk, solve, "test")
    return make


def test_a_tiny_run_is_judged_by_our_fk_and_the_page_has_its_parts(tree):
    cases = dual.dual_cases(tree, TARGETS, 0)
    # seeds near each answer with the torso kept: the per-arm workaround must solve every one
    near = cases.configurations.copy()
    near[:, 1:] += 0.05 * np.sign(tree.mid[1:] - near[:, 1:])
    cases = dual.DualCases(cases.configurations, cases.targets, near, cases.clearance)
    wrong_joint = tree.joint_names.index(WRONG_JOINT)

    def moved(q):
        q[wrong_joint] += WRONG_BY * (1 if q[wrong_joint] < tree.mid[wrong_joint] else -1)
        return q

    def shifted_fk(q):
        poses = tree.fk(q)
        poses[1, 0, 3] += 1e-6
        return poses

    own, wrong = answers(cases, "own"), answers(cases, "wrong", moved)
    factories = {"own": own, "wrong": wrong,
                 "bad-fk": lambda *a, **k: own(*a, fk=shifted_fk, **k)}
    solvers = [OURS, ARM_OURS, "own", "wrong", "bad-fk"]
    rows, setups, _ = dual.run_benchmark(tree, TARGETS, 0, solvers, budget=1.0,
                                         factories=factories, cases=cases)
    by = {r.solver: r for r in rows}
    assert by["own"].solved == TARGETS
    assert by["wrong"].solved == 0 and by["wrong"].poses == TARGETS
    left_errors = [e[1] for e in by["wrong"].position_errors]
    assert min(left_errors) > 1e-6                   # the left tip, by our FK
    assert max(e[0] for e in by["wrong"].position_errors) < 1e-9   # the right one untouched
    assert by["bad-fk"].status.startswith("excluded: its FK differs") and not by["bad-fk"].poses
    assert by[ARM_OURS].status == "ok" and by[ARM_OURS].solved == TARGETS
    for q, target in zip(cases.configurations, cases.targets):   # the judge on its own
        assert dual.judge(tree, target, q)[0] and not dual.judge(tree, target, moved(q))[0]
    assert by[OURS].status == "ok" and by[OURS].solved == TARGETS   # ours, by our FK

    page = dual.markdown("pso-ik-bench dual --targets 5", "method", rows, setups, 1.0,
                         "none (test).", carry.CarryRun("not there (test)"), "carry method")
    assert page.startswith("`pso-ik-bench dual --targets 5`\n\nMachine: ")
    for part in ("## Dual targets", "Done when (issue 24, dual targets)", "Collision model: none",
                 "| Solver | Solved | Median [ms] | p90 [ms] | arm_right_tool0: median / max | "
                 "arm_left_tool0: median / max |", f"| wrong | 0/{TARGETS} (0.0 %) |",
                 f"| own | {TARGETS}/{TARGETS} (100.0 %) |", "| bad-fk | – |",
                 "## Carried object", "Not measured: not there (test).", "Run time: 1 s."):
        assert part in page, part


class Plan:
    """What the bench reads of a DualPathPlan."""

    def __init__(self, q, rows=None, complete=True, message="stub"):
        self.q, self.complete, self.message = q, complete, message
        self.waypoint_rows = np.arange(len(q)) if rows is None else np.asarray(rows)


def test_carried_object_judge_holds_the_grasps_by_our_fk(tree):
    cases = carry.carry_cases(tree, 1, 0, waypoints=20)
    assert [c.kind for c in cases] == list(carry.KINDS)
    for case in cases:
        targets = case.tip_targets()
        assert np.max(np.abs(tree.fk(case.start) - targets[0])) < 1e-12
        # the grasps are rigid: tip 1 in tip 0's frame is the same at every waypoint
        relative = np.linalg.solve(targets[:, 0], targets[:, 1])
        assert np.max(np.abs(relative - relative[0])) < 1e-12
        apart = np.linalg.norm(targets[0, 0, :3, 3] - targets[0, 1, :3, 3])
        assert carry.HANDS_APART[0] <= apart <= carry.HANDS_APART[1]
    line = cases[0]
    still = np.repeat(line.start[None], 20, axis=0)
    held = carry.judge_path(tree, line, still, True, 0.0)
    assert not held.completed                        # the object moved, the robot did not
    assert held.tip_error[0] > 0.1 * carry.LINE_LENGTH
    assert held.point_relative[0] < 1e-12 and held.largest_step == 0.0 and held.held_rows()
    # a left-arm joint swept by 0.5 rad over the path: the grasp slips, between points too
    swept = still.copy()
    j = tree.joint_names.index(WRONG_JOINT)
    swept[:, j] += np.linspace(0, 0.5, 20) * np.sign(tree.mid - line.start)[j]
    slipped = carry.judge_path(tree, line, swept, True, 0.0)
    assert slipped.point_relative[0] > carry.HELD[0] and not slipped.held_rows()
    assert slipped.between_relative[0] > 0 and slipped.largest_step == pytest.approx(0.5 / 19)
    samples = carry.between(swept)
    assert len(samples) == 19      # ceil(0.0263 / 0.02) = 2 pieces a segment: 1 sample inside
    walk = np.empty((2 * len(swept) - 1, tree.dof))
    walk[0::2], walk[1::2] = swept, samples          # waypoint, its sample, next waypoint, ...
    assert np.max(np.abs(np.diff(walk, axis=0))) <= carry.SAMPLE_STEP + 1e-12
    # a step under 0.02 rad still gets its midpoint judged
    assert len(carry.between(still[:2])) == 1
    # an intermediate row (not a waypoint) that slips: only "between" sees it
    rows = np.insert(still, 5, swept[-1], axis=0)
    marks = np.delete(np.arange(21), 5)
    inner = carry.judge_path(tree, line, rows, True, 0.0, waypoint_rows=marks)
    assert inner.solved == 20 and inner.inserted == 1
    assert inner.point_relative[0] < 1e-12 and inner.between_relative[0] > carry.HELD[0]
    # the slipped row itself is the worst (its samples on either side slip less)
    own = carry.relative_errors(tree, line, swept[-1:])[0][0]
    assert inner.between_relative[0] == pytest.approx(own, rel=1e-12)
    assert not inner.held_rows()
    # a plan whose rows all hold the grasp but start away from the start configuration (another
    # family): the move there is judged between points, and lets go of the object
    other = still.copy()
    other[:, j] += 0.5 * np.sign(tree.mid - line.start)[j]
    other_case = carry.CarryCase(line.kind, line.object_poses, np.linalg.solve(
        tree.fk(other[0])[0][None].repeat(2, 0) @ np.linalg.inv(line.grasps[0])[None],
        tree.fk(other[0])), line.start)
    away = carry.judge_path(tree, other_case, other, True, 0.0)
    assert away.point_relative[0] < 1e-12 and away.first_step == pytest.approx(0.5)
    assert away.between_relative[0] > carry.HELD[0] and not away.held_rows()
    # the planner call: a stub that answers the seed at every waypoint
    calls = []

    def stub(solver, names, targets, seed, relative=None, params=None):
        calls.append((solver.collision_margin, tuple(names), targets.shape, seed.shape))
        assert np.allclose(relative, np.linalg.solve(targets[0, 0], targets[0, 1]))
        return Plan(np.repeat(seed[None], len(targets), axis=0))

    run = carry.run_carry(tree, 1, 0, planner=stub, waypoints=20)
    assert run.status == "ok" and [r.kind for r in run.results] == list(carry.KINDS)
    assert calls == [(0.01, tree.tip_names, (20, 2, 4, 4), (tree.dof,))] * 2
    assert not any(r.completed for r in run.results)
    errors = pose_errors(cases[1].tip_targets()[:, 0], tree.fk(np.repeat(cases[1].start[None],
                                                                         20, axis=0))[:, 0])
    assert run.results[1].tip_error[0] == pytest.approx(float(np.max(errors[0])))


def test_a_known_carry_is_planned_held_and_clear_by_our_judge(tree, model):
    """The box of test_dual_path (both hands on it in front of the torso) lifted 5 cm in 20
    waypoints: a carry known to exist. plan_dual_path must complete it, held by our FK at every
    waypoint and between rows, clear by the model; the same rows with a left-arm joint off by
    1e-4 rad from waypoint 10 on are not held at 1e-6 m, and a model that puts row 3 in
    collision is counted."""
    arm = [-0.285, 0.928, -0.055, 1.605, 0.077, 0.611, -1.952]
    start = np.array([0.0] + arm + arm)
    box = np.array([[1.0, 0, 0, 0.6], [0, 1.0, 0, 0], [0, 0, 1.0, 1.0], [0, 0, 0, 1.0]])
    objects = np.tile(box, (20, 1, 1))
    objects[:, 2, 3] += np.linspace(0.0, 0.05, 20)
    case = carry.CarryCase("line", objects, np.linalg.solve(box[None], tree.fk(start)), start)
    q, rows, success, message = carry.plan_case(tree, case, model, 0)
    result = carry.judge_path(tree, case, q, success, 0.0, message, model, rows)
    assert result.completed and result.held(), (message, result)
    assert result.point_relative[0] <= 1e-6 + 1e-9 and result.collisions == 0
    assert result.clearance > 0 and result.failed_point == -1
    wrong = np.array(q)
    wrong[np.asarray(rows)[10]:, tree.joint_names.index(WRONG_JOINT)] += WRONG_BY
    slipped = carry.judge_path(tree, case, wrong, success, 0.0, message, model, rows)
    assert not slipped.completed and slipped.point_relative[0] > 1e-6

    class Row3Collides:
        def clearance(self, qs):
            hit = np.all(np.isclose(qs, q[3]), axis=1)
            return np.where(hit, -0.01, 0.05), np.zeros(len(qs), dtype=np.int64)

    hit = carry.judge_path(tree, case, q, success, 0.0, message, Row3Collides(), rows)
    assert hit.collisions == 1 and hit.clearance == -0.01
    assert "**HOLDS**" in carry_done_when(carry.CarryRun("ok", [result]))
    page = carry_done_when(carry.CarryRun("ok", [result, hit]))
    assert "**does NOT hold**" in page
    assert "- 1 rows or samples in collision in them: does NOT hold." in page
    # an incomplete plan that stopped where the whole path is there: the planner's miss
    short = carry.judge_path(tree, case, q[:5], True, 0.0, "", model, np.asarray(rows)[:5])
    short.failed_point = 5
    short.failed_point_kind = carry.stop_diagnosis(tree, case, 5, model)
    assert not short.completed and short.failed_point_kind == carry.COMPLETABLE
    page = carry_done_when(carry.CarryRun("ok", [result, short]))
    assert "1 stopped where a complete path exists in another branch" in page
    assert "**does NOT hold**" in page
    far = carry.CarryCase("line", objects.copy(), case.grasps, start)
    far.object_poses[:, 0, 3] += 5.0                 # the box 5 m ahead: out of both arms' reach
    assert carry.stop_diagnosis(tree, far, 0, model) == carry.NONE
    # a path whose end is out of reach: the point before it has solutions, none goes on
    ends = case.object_poses.copy()
    ends[-1, 0, 3] += 5.0
    blocked = carry.CarryCase("line", ends, case.grasps, start)
    assert carry.stop_diagnosis(tree, blocked, 10, model) == carry.DEAD_END
    # and one whose first waypoint is: on to the end works, back to point 0 does not
    firsts = case.object_poses.copy()
    firsts[0, 0, 3] += 5.0
    assert carry.stop_diagnosis(tree, carry.CarryCase("line", firsts, case.grasps, start), 10,
                                model) == carry.DEAD_END


def test_ours_with_the_tree_collision_model_solves_clear_targets(tree, model):
    """Targets and seeds keep 0.01 m by the tree's own model; ours with it solves every one
    (the target's own configuration is a clear answer), by our FK, clear by the margin."""
    cases = dual.dual_cases(tree, TARGETS, 3, collision=model)
    assert np.all(model.clearance(cases.configurations)[0] >= 0.01)
    assert np.all(model.clearance(cases.seeds)[0] >= 0.01)
    rows, _, _ = dual.run_benchmark(tree, TARGETS, 3, [OURS], budget=1.0, collision=model,
                                    cases=cases)
    assert rows[0].solved == TARGETS
    assert min(rows[0].clearance) >= 0.01 - 1e-12
    answers = [dual.judge(tree, t, None, model) for t in cases.targets]
    assert not any(a[0] for a in answers)


@pytest.mark.parametrize("name", ["placo", "per-arm-trac-ik"])
def test_the_peers_model_is_ours_and_solves_from_near_seeds(tree, name, tmp_path):
    """In .venv-peers: placo's model of the tree's URDF and TRAC-IK's of each arm agree with our
    FK to 1e-9, and from seeds 0.05 rad off the answer (torso kept) each solves all, by our FK."""
    pytest.importorskip("placo" if name == "placo" else "pytracik")
    cases = dual.dual_cases(tree, TARGETS, 1)
    near = cases.configurations.copy()
    near[:, 1:] += 0.05 * np.sign(tree.mid[1:] - near[:, 1:])
    peer = dual.FACTORIES[name](tree, dual.urdf_from_tree(tree), 0, str(tmp_path), 1.0)
    rng = np.random.default_rng(4)
    for q in tree.lower + rng.random((5, tree.dof)) * (tree.upper - tree.lower):
        assert np.max(np.abs(peer.fk(q)[:, :3] - tree.fk(q)[:, :3])) < 1e-9
    solved = [dual.judge(tree, target, peer.solve(target, seed))[0]
              for target, seed in zip(cases.targets, near)]
    assert all(solved), solved


class TipsApart:
    """A stand-in collision model: clearance = the distance between the two tools - 1.8 m
    (about the median distance at random configurations: half of them are "in collision")."""

    def __init__(self, tree):
        self.tree = tree

    def clearance(self, q):
        poses = self.tree.fk(np.atleast_2d(q))
        gap = np.linalg.norm(poses[:, 0, :3, 3] - poses[:, 1, :3, 3], axis=-1) - 1.8
        return gap, np.zeros(len(gap), dtype=np.int64)


def test_with_a_collision_model_targets_are_clear_and_answers_get_their_clearance(tree):
    model = TipsApart(tree)
    cases = dual.dual_cases(tree, TARGETS, 0, collision=model)
    assert np.all(model.clearance(cases.configurations)[0] > 0)
    assert np.all(model.clearance(cases.seeds)[0] > 0)
    assert np.allclose(cases.clearance, model.clearance(cases.configurations)[0])
    rows, setups, _ = dual.run_benchmark(tree, TARGETS, 0, ["own"], budget=1.0, collision=model,
                                         factories={"own": answers(cases, "own")}, cases=cases)
    assert rows[0].solved == TARGETS
    assert np.allclose(rows[0].clearance, cases.clearance)
    page = dual.markdown("c", "m", rows, setups, 0.0, "TipsApart (test).")
    assert f"| {1e3 * min(cases.clearance):.3g} / {1e3 * np.median(cases.clearance):.3g} mm |" \
        in page
