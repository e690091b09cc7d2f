"""pso-ik-bench peers without the peers: our solver alone on 3 targets, and the FK cross-check
rejecting an adaptor whose URDF has one joint origin moved."""
import re

import numpy as np
import pytest

from pso_ik_ros.bench import peers
from pso_ik_ros.core import load_robot, robot_from_urdf, urdf_from_robot


def urdf_adaptor(edit=lambda text: text):
    """A peer whose FK is our URDF reader on (edited) URDF text: stands in for a real peer."""
    def make(robot, urdf, seed, workdir):
        theirs = robot_from_urdf(edit(urdf), robot.base_frame, robot.tool_frame)
        return peers.Peer("urdf", theirs.fk, lambda target, q0: None, "urdf-reader")
    return make


def move_second_joint(urdf: str) -> str:
    """The second joint's <origin xyz> moved by 1 mm along x."""
    second_joint = urdf.index("<joint ", urdf.index("<joint ") + 1)
    m = re.compile(r'<origin xyz="([^"]+)"').search(urdf, second_joint)
    x, y, z = (float(v) for v in m.group(1).split())
    return urdf[:m.start(1)] + f"{x + 1e-3!r} {y!r} {z!r}" + urdf[m.end(1):]


def test_fk_cross_check_accepts_the_same_chain_and_rejects_a_moved_joint():
    robot = load_robot("sia20d")
    urdf = urdf_from_robot(robot)
    same = robot_from_urdf(urdf, robot.base_frame, robot.tool_frame)
    assert peers.fk_disagreement(robot, same.fk, 0) <= peers.FK_TOLERANCE
    moved = move_second_joint(urdf)
    assert moved != urdf
    peer, setup = peers.setup_peer("urdf", urdf_adaptor(move_second_joint), robot, urdf, 1,
                                   "", 2)
    assert peer is None
    assert setup.status.startswith("excluded: its FK differs from ours by")
    assert setup.fk_gap > 1e-4


def test_our_solver_on_three_targets_gives_one_row_per_solver_robot_and_set(tmp_path):
    rows, setups = peers.run_benchmark(
        robots=["sia20d"], solvers=["default", "urdf-moved", "missing", "mute"], targets=3,
        slow_targets=1, square_poses=3, seed=0,
        factories={"urdf-moved": urdf_adaptor(move_second_joint),
                   "missing": lambda *args: peers.import_peer("no_such_ik_module", "no-such-ik"),
                   "mute": urdf_adaptor()})           # our FK, never an answer
    assert [(r.solver, r.targets) for r in rows] == [
        (s, t) for t in peers.TARGET_SETS for s in ("default", "urdf-moved", "missing", "mute")]
    by_key = {(r.solver, r.targets): r for r in rows}
    for target_set in peers.TARGET_SETS:
        ours = by_key["default", target_set]
        rounds = peers.SQUARE_ROUNDS if target_set == "square" else 1   # the square, tracked
        assert ours.status == "ok" and ours.poses == 3 * rounds
        assert by_key["urdf-moved", target_set].status.startswith("excluded:")
        assert by_key["urdf-moved", target_set].poses == 0          # never timed
        assert by_key["missing", target_set].status.startswith("not available: `no-such-ik`")
    assert by_key["default", "random"].solved == 3
    assert by_key["default", "square"].solved == 3 * peers.SQUARE_ROUNDS
    for target_set in peers.TARGET_SETS:     # the counts, from the errors the rows hold
        ours = by_key["default", target_set]
        assert len(ours.position_errors) == len(ours.orientation_errors) == ours.poses
        within = sum(p <= 1e-6 and a <= 1e-5
                     for p, a in zip(ours.position_errors, ours.orientation_errors))
        assert ours.solved == within and ours.no_answer == 0 and ours.outside_limits == 0
        assert all(t > 0 for t in ours.times)
        mute = by_key["mute", target_set]
        assert mute.status == "ok" and mute.poses == ours.poses      # timed on every pose
        assert mute.solved == 0 and mute.no_answer == mute.poses and not mute.position_errors
    table = peers.results_table(rows, 1)
    assert table.count("\n| default | sia20d |") == 3
    assert "excluded: its FK differs" in table and "not available" in table
    peers.plot(rows, tmp_path / "peers.png")
    assert (tmp_path / "peers.png").stat().st_size > 1000


def test_main_writes_the_markdown_with_the_command(tmp_path):
    out = tmp_path / "peers.md"
    assert peers.main(["--robots", "sia20d", "--solvers", "default", "--targets", "2",
                       "--sets", "random", "--no-loop", "--no-progress", "--output", str(out),
                       "--plot", ""]) == 0
    text = out.read_text()
    assert "`pso-ik-bench peers --robots sia20d" in text and "Machine:" in text
    assert "| default | sia20d | random | 2 |" in text


def test_swarm_loop_measures_ours_and_the_fk_floor():
    loop = peers.swarm_loop("sia20d", repeats=1, with_pyswarms=False)
    assert all(0 < v < 1e4 for v in (loop.ours_us, loop.fk_floor_us, loop.fk_cost_us))
    # the paper's SIA20D square: 39.52 s for 100 poses at 149 generations each, by hand
    # 39.52 s / 14900 generations = 2652.3 us
    assert loop.paper_us == pytest.approx(2652.3, abs=0.1)
    row = next(line for line in peers.loop_table([loop]).splitlines()
               if line.startswith("| sia20d |"))
    assert "| 2652 |" in row and f"| {loop.ours_us:.0f} |" in row


def test_the_module_imports_without_the_peers():
    import importlib.util
    for module in ("pytracik", "roboticstoolbox", "ikpy", "pyswarms"):
        if importlib.util.find_spec(module) is None:
            with pytest.raises(peers.Unavailable):
                peers.import_peer(module, module)


def dh_fk(q, d, alpha):
    """The SIA20D's chain written out here (standard DH, a = 0, no offsets): (n,) -> (4, 4)."""
    pose = np.eye(4)
    for theta, di, al in zip(q, d, alpha):
        c, s, ca, sa = np.cos(theta), np.sin(theta), np.cos(al), np.sin(al)
        pose = pose @ np.array([[c, -s * ca, s * sa, 0.0], [s, c * ca, -c * sa, 0.0],
                                [0.0, sa, ca, di], [0.0, 0.0, 0.0, 1.0]])
    return pose


def test_the_judge_agrees_with_an_fk_written_in_the_test():
    robot = load_robot("sia20d")
    d = [0.41, 0.0, 0.49, 0.0, 0.42, 0.0, 0.18]                   # config/sia20d.yaml
    alpha = [-np.pi / 2, np.pi / 2] * 3 + [0.0]
    q = np.radians([20, 30, -10, 60, 15, -40, 5])
    target = dh_fk(q, d, alpha)
    ok, position, angle, inside = peers.judge(robot, target, q)
    assert ok and inside and position < 1e-12 and angle < 1e-7
    moved = q.copy()
    moved[6] += 1e-3                          # the last joint turns the tool about its z axis
    ok, position, angle, inside = peers.judge(robot, target, moved)
    assert not ok and inside
    assert angle == pytest.approx(1e-3, rel=1e-6) and position < 1e-12
    moved = q.copy()
    moved[0] += 1e-5                          # the base turns: the tool point moves on a circle
    reached = dh_fk(moved, d, alpha)
    _, position, angle, _ = peers.judge(robot, target, moved)
    assert position == pytest.approx(np.linalg.norm(reached[:3, 3] - target[:3, 3]), rel=1e-6)
    for shift, solved in ((5e-6, False), (5e-7, True)):   # the 1 um position test, alone
        shifted = target.copy()
        shifted[:3, 3] += (shift, 0.0, 0.0)
        ok, position, angle, inside = peers.judge(robot, shifted, q)
        assert ok is solved and position == pytest.approx(shift, rel=1e-6) and angle < 1e-7
    outside = q.copy()
    outside[3] = robot.upper[3] + 0.1
    assert peers.judge(robot, dh_fk(outside, d, alpha), outside)[3] is False
    assert peers.judge(robot, dh_fk(outside, d, alpha), outside)[0] is False
    assert peers.judge(robot, target, None)[0] is False
    assert peers.judge(robot, target, q[:6])[0] is False
