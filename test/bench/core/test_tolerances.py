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
from pso_ik_ros.core import load_robot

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
    assert tolerances.main(["--targets", "3", "--spin-grid", "4", "--output", str(page),
                            "--no-progress"]) == 0
    text = page.read_text()
    assert text.startswith("`pso-ik-bench tolerances --targets 3 --spin-grid 4")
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


def test_the_paths_set_is_refused_by_name_until_the_planner_takes_a_tolerance(capsys):
    with pytest.raises(SystemExit):
        tolerances.main(["--sets", "paths", "--output", ""])
    assert "--sets paths: not built yet" in capsys.readouterr().err
