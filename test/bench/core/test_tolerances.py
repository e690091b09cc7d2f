"""pso-ik-bench tolerances: the page end to end at a few targets (with the peers when they are
installed, their rows "not available" when not), the targets inside their tolerance at their
construction configuration, the bench's judge against the distance outside the region, and the
spin grid stopping at its first answer; geometry by test/core/test_tolerance_solve.py's own DH
product and outside-distance (numpy, brute force)."""
import math
import re

import numpy as np
import pytest
from reuse import module_of

from pso_ik_ros.bench import tolerances
from pso_ik_ros.bench.peers import Peer, judge
from pso_ik_ros.core import IkSolver, PlannerParams, load_robot

geometry = module_of("core", "test_tolerance_solve")
POS_TOL, ORI_TOL = geometry.POS_TOL, geometry.ORI_TOL
SOLVERS = tolerances.SOLVERS
NO_CONE = ("ik-lm-mask-base", "ik-lm-mask-target")


@pytest.mark.parametrize("name", ["sia20d", "sda20d"])
@pytest.mark.parametrize("set_name", tolerances.POSE_SETS)
def test_each_target_has_its_construction_inside_its_tolerance(name, set_name):
    robot = load_robot(name)
    cases = tolerances.pose_cases(robot, set_name, 40, 3)
    assert cases.tolerance == tolerances.TOLERANCES[set_name]
    assert cases.seeds.shape == cases.construction.shape == (40, robot.dof)
    assert np.all(cases.seeds >= robot.lower) and np.all(cases.seeds <= robot.upper)
    spins, tilts, offsets = [], [], []
    for target, q in zip(cases.targets, cases.construction):
        pose = geometry.own_fk(robot, q)
        position, angle = geometry.own_outside(cases.tolerance, target, pose)
        assert position <= 1e-12 and angle <= 1e-12, (position, angle)
        relative = np.linalg.inv(target) @ pose
        spins.append(abs(math.atan2(relative[1, 0], relative[0, 0])))
        tilts.append(math.acos(min(1.0, relative[2, 2])))
        offsets.append(np.max(np.abs(relative[:3, 3])))
    if set_name == "free-spin":       # the exact pose is not the construction's: a real spin
        assert max(spins) > 2.5 and np.median(spins) > 0.5
        assert max(tilts) < 1e-7 and max(offsets) < 1e-9
    else:                             # tilted and offset, up to the cone and the box
        assert math.radians(3) < max(tilts) <= tolerances.CONE_ANGLE + 1e-12
        assert 5e-4 < max(offsets) <= tolerances.CONE_BOX + 1e-12


def test_the_judge_measures_the_distance_outside_the_region():
    robot = load_robot("sia20d")
    cases = tolerances.pose_cases(robot, "cone", 5, 4)
    rng = np.random.default_rng(5)
    for target, q in zip(cases.targets, cases.construction):
        assert judge(robot, target, q, cases.tolerance)[0]
        moved = np.clip(q + rng.normal(0.0, 0.05, robot.dof), robot.lower, robot.upper)
        ok, position, angle, inside = judge(robot, target, moved, cases.tolerance)
        own = geometry.own_outside(cases.tolerance, target, geometry.own_fk(robot, moved))
        assert inside and not ok
        assert position == pytest.approx(own[0], abs=1e-12)
        assert angle == pytest.approx(own[1], abs=1e-9)


def test_the_spin_grid_stops_at_its_first_answer_and_times_all_angles():
    robot = load_robot("sia20d")
    target = robot.fk(robot.home)
    asked = []

    def solve(pose, seed):           # answers only at the spins of 90 and 180 degrees
        asked.append(pose)
        relative = np.linalg.inv(target) @ pose
        turn = math.atan2(relative[1, 0], relative[0, 0])
        answers = any(abs(abs(turn) - a) < 1e-9 for a in (math.pi / 2, math.pi))
        return np.full(robot.dof, turn) if answers else None

    grid = tolerances.SpinGrid(Peer("fake", robot.fk, solve, ""), 8)
    q, tries, until, every = grid.run(target, robot.mid)
    assert tries == 3 and q == pytest.approx(np.full(robot.dof, math.pi / 2))
    assert len(asked) == 8 and 0.0 <= until <= every
    nothing = tolerances.SpinGrid(Peer("mute", robot.fk, lambda pose, seed: None, ""), 5)
    q, tries, until, every = nothing.run(target, robot.mid)
    assert q is None and tries == 5 and until == every


def test_the_page_has_a_row_per_robot_set_and_solver(tmp_path):
    page = tmp_path / "tolerances.md"
    assert tolerances.main(["--targets", "3", "--spin-grid", "4", "--sets", "poses",
                            "--output", str(page), "--no-progress"]) == 0
    text = page.read_text()
    assert text.startswith("`pso-ik-bench tolerances --targets 3 --spin-grid 4")
    assert "## Paths" not in text
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| sia20d |")
            or line.startswith("| sda20d |")]
    results = {(r[0][2:], r[1], r[2]): r for r in rows if len(r) == 9}
    for robot in ("sia20d", "sda20d"):
        for set_name in tolerances.POSE_SETS:
            for solver in SOLVERS:
                row = results[robot, set_name, solver]
                if set_name == "cone" and solver in NO_CONE:
                    assert row[-1].startswith("not expressible"), row
                elif solver.startswith("ours"):
                    assert re.fullmatch(r"[0-3]/3 \(.* %\)", row[3]), row
                else:          # a peer: measured, or not available in this environment
                    assert re.fullmatch(r"[0-3]/3 \(.* %\)", row[3]) or \
                        row[-1].startswith("not available"), row
    assert 'Done when (issue 23): "single poses with a free spin' in text
    for robot in ("sia20d", "sda20d"):
        assert f"- {robot}: " in text


def seam_rows(text):
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| sia20d |")
            or line.startswith("| sda20d |")]
    return rows


def test_the_paths_part_end_to_end_has_its_rows_and_done_when_lines(tmp_path):
    page = tmp_path / "tolerances.md"
    assert tolerances.main(["--sets", "paths", "--seams", "2", "--grid-seams", "1",
                            "--memory-seams", "1", "--boxes", "1", "--spin-grid", "6",
                            "--output", str(page), "--no-progress"]) == 0
    text = page.read_text()
    assert "## Single poses" not in text and "## Paths" in text
    rows = seam_rows(text)
    seams = {(r[0][2:], r[1], r[3]): r for r in rows if len(r) == 9}
    grid = {(r[0][2:], r[1], r[3]): r for r in rows if len(r) == 8 and r[1] in
            tolerances.SEAM_FAMILIES}
    boxes = {(r[0][2:], r[1]): r for r in rows if len(r) == 8 and r[1] not in
             tolerances.SEAM_FAMILIES}
    for robot in ("sia20d", "sda20d"):
        for family in tolerances.SEAM_FAMILIES:
            for planner in ("ours-fixed", "ours-free-spin"):
                assert re.fullmatch(r"2 \(\d+\)", seams[robot, family, planner][2])
                assert re.fullmatch(r"[0-2]/2 \([0-2] verified\)",
                                    seams[robot, family, planner][4])
            for planner in ("ours-free-spin", "descartes-grid"):
                row = grid[robot, family, planner]
                assert row[2] == "1" and re.fullmatch(r"[01]/1 \([01] verified\)", row[4])
                assert re.fullmatch(r"[\d.e+-]+ \(1\)", row[6]), row      # memory traced
        for planner in ("ours-fixed", "ours-free-spin"):
            assert boxes[robot, planner][2] == "1"
            assert boxes[robot, planner][6] == "0", "a plan went through the box"
    for line in ("paths: >= 90 % of the paths that fail at the fixed spin",
                 "box scenes: more go around with the spin free than fixed",
                 "against the Descartes-style grid on the same paths"):
        assert f'Done when (issue 23): "{line}' in text


@pytest.mark.parametrize("name", ["sia20d", "sda20d"])
@pytest.mark.parametrize("family", tolerances.SEAM_FAMILIES)
def test_a_seam_has_its_tool_z_along_the_surface_normal_and_a_full_turn_of_spin(name, family):
    robot = load_robot(name)
    for index in range(2):
        seam = tolerances.seam_case(robot, family, index, 7)
        start = geometry.own_fk(robot, seam.start)        # the surface: through it, normal z
        normal, origin = start[:3, 2], start[:3, 3]
        targets = seam.targets
        assert len(targets) == (40 if family == "line" else 48)
        for pose in targets:
            rotation = pose[:3, :3]
            assert rotation.T @ rotation == pytest.approx(np.eye(3), abs=1e-12)
            assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)
            assert pose[:3, 2] == pytest.approx(normal, abs=1e-12)       # tool z: the normal
            assert abs((pose[:3, 3] - origin) @ normal) < 1e-12          # in the plane
        assert targets[0][:3, 3] == pytest.approx(origin, abs=1e-12)
        x = targets[:, :3, 0]
        turns = [math.atan2(normal @ np.cross(a, b), a @ b) for a, b in zip(x[:-1], x[1:])]
        if family == "circle":
            centre = targets[:, :3, 3].mean(axis=0)
            radius = np.linalg.norm(targets[:, :3, 3] - centre, axis=1)
            assert radius == pytest.approx(np.full(48, 0.06), abs=1e-12)
            for i in range(48):               # x along the tangent: the chord around it
                chord = targets[(i + 1) % 48, :3, 3] - targets[i - 1, :3, 3]
                assert x[i] == pytest.approx(chord / np.linalg.norm(chord), abs=1e-12)
            assert turns == pytest.approx([2 * math.pi / 48] * 47, abs=1e-12)
        else:
            travel = targets[-1, :3, 3] - targets[0, :3, 3]
            assert np.linalg.norm(travel) == pytest.approx(0.3, abs=1e-12)
            assert x[0] == pytest.approx(travel / 0.3, abs=1e-12)
            assert abs(sum(turns)) == pytest.approx(2 * math.pi, abs=1e-9)     # a full turn
            assert np.ptp(turns) < 1e-9                                        # a ramp


def brute_deviation(robot, q0, q1, a, b, samples=2001):
    """The largest distance [m] of the tool from the segment a-b along the joint line q0-q1,
    at ``samples`` points, by the test's own FK."""
    worst = 0.0
    for t in np.linspace(0.0, 1.0, samples):
        p = geometry.own_fk(robot, q0 + t * (q1 - q0))[:3, 3]
        s = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        worst = max(worst, float(np.linalg.norm(p - (a + s * (b - a)))))
    return worst


def test_the_edge_check_flags_an_edge_that_strays_built_by_hand():
    robot = load_robot("sia20d")
    params = PlannerParams()
    q0 = robot.mid + np.array([0.3, 1.0, 0.0, -0.3, 0.0, 0.5, 0.0])   # 0.85 m out
    q1 = q0.copy()
    q1[0] += 0.4                      # the base turns: the tool swings on an arc off the chord
    q2 = q1.copy()
    q2[0] += 0.002                    # a tiny step: its arc is within a micrometre of its chord
    q = np.array([q0, q1, q2])
    targets = np.array([geometry.own_fk(robot, v) for v in q])
    position, angle = tolerances.edge_errors(robot, q, targets)
    swing = brute_deviation(robot, q0, q1, targets[0, :3, 3], targets[1, :3, 3])
    assert swing > 10 * params.max_cartesian_deviation             # the arc strays: > 10 mm
    assert 0.99 * swing <= position[0] <= swing + 1e-12
    assert position[1] < 1e-6
    assert angle[1] < 1e-6           # the base's turn tilts nothing
    outcome = tolerances.planning.judge_path(robot, "hand", ("sia20d", "hand", 0), targets, q,
                                             True, 0.0, "", True, params)
    assert not outcome.verified and outcome.edge_position == position[0]
    fine = tolerances.planning.judge_path(robot, "hand", ("sia20d", "hand", 0), targets[1:],
                                          q[1:], True, 0.0, "", True, params)
    assert fine.verified
    # the tool tilts between two points whose targets keep one z: the wrist bends 0.3 rad
    bent = q1.copy()
    bent[5] += 0.3
    pair = np.array([q1, bent])
    level = np.array([targets[1], targets[1]])
    level[1, :3, 3] = geometry.own_fk(robot, bent)[:3, 3]
    _, tilt = tolerances.edge_errors(robot, pair, level)
    z1 = geometry.own_fk(robot, bent)[:3, 2]
    end_tilt = math.acos(np.clip(z1 @ level[0, :3, 2], -1.0, 1.0))
    assert end_tilt > 0.25 and 0.5 * end_tilt < tilt[0] < end_tilt


def test_the_grid_plans_at_the_spins_of_its_grid():
    robot = load_robot("sia20d")
    seam = tolerances.seam_case(robot, "circle", 0, 7)
    solver = IkSolver(robot, rng=3, timeout=0.1)
    params = PlannerParams()
    # every 30 degrees: the circle turns 7.5 degrees a pose, so the nearest spin of the grid
    # is within 0.27 rad of the one before (a coarser grid breaks on max_joint_step)
    q, reason, calls, nodes = tolerances.grid_plan(solver, seam.targets, seam.start, params, 12,
                                                   2)
    assert calls == 12 * len(seam.targets) and nodes >= len(q)
    assert reason == "" and len(q) == len(seam.targets), reason
    used = set()
    for target, joints in zip(seam.targets, q):
        pose = geometry.own_fk(robot, joints)
        assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) <= POS_TOL
        relative = target[:3, :3].T @ pose[:3, :3]
        assert math.acos(min(1.0, relative[2, 2])) <= ORI_TOL             # z along the target
        spin = math.atan2(relative[1, 0], relative[0, 0])
        steps = spin / (math.pi / 6)
        assert abs(steps - round(steps)) * math.pi / 6 <= 2 * ORI_TOL    # a spin of the grid
        used.add(round(steps) % 12)
    assert len(used) >= 2, used       # the grid spins the targets: more than one spin is used


def test_verified_free_spin_plans_are_inside_by_the_tests_own_fk():
    robot = load_robot("sda20d")
    out = tolerances.PathsRun()
    tolerances.planning.run_seams(robot, 2, 0, 0, 4, 2, 11, out, False)
    free = [o for o in out.seams if o.planner == "ours-free-spin"]
    assert len(free) == 4 and all(o.q is not None for o in free)
    for o in free:
        seam = tolerances.seam_case(robot, o.family, o.index, 11)
        assert o.verified == o.complete
        for target, joints in zip(seam.targets, o.q):
            pose = geometry.own_fk(robot, joints)
            position, angle = geometry.own_outside(tolerances.planning.FREE, target, pose)
            assert position <= POS_TOL and angle <= ORI_TOL
