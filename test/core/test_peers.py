"""pso-ik-bench peers without the peers: our solver alone on 3 targets, and the FK cross-check
rejecting an adaptor whose URDF has one joint origin moved."""
import re

import numpy as np
import pytest

from pso_ik_ros import peers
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
        robots=["sia20d"], solvers=["default", "urdf-moved", "missing"], targets=3,
        slow_targets=1, square_poses=3, seed=0,
        factories={"urdf-moved": urdf_adaptor(move_second_joint),
                   "missing": lambda *args: peers._import("no_such_ik_module", "no-such-ik")})
    assert [(r.solver, r.targets) for r in rows] == [
        (s, t) for t in peers.TARGET_SETS for s in ("default", "urdf-moved", "missing")]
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
    assert loop.paper_us == pytest.approx(1e6 * 39.52 / (149 * 100))
    assert "| sia20d |" in peers.loop_table([loop])


def test_the_module_imports_without_the_peers():
    import importlib.util
    for module in ("pytracik", "roboticstoolbox", "ikpy", "pyswarms"):
        if importlib.util.find_spec(module) is None:
            with pytest.raises(peers.Unavailable):
                peers._import(module, module)
    assert np.isfinite(peers.POSITION_TOLERANCE)
