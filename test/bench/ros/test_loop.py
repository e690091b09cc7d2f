"""A small real run of `pso-ik-bench loop` over real DDS: the node and the mock controller in
their own processes, the bench's client in this one, on this test run's domain (conftest.py).
A smoke test of the bench: no wall-clock thresholds; the end states are judged by the bench's
own numbers (its FK of joint_states, the trajectory it received)."""
import math
import os

from pso_ik_ros.bench import loop

POSES, REPEATS = 20, 2
SIDE = 0.1                  # 20 poses on a 0.25 m square are 5 cm apart: too far for one edge


def row(text: str, label: str) -> list[str]:
    """The cells after the label of the first table row whose label starts with ``label``."""
    for line in text.splitlines():
        if line.startswith(f"| {label}"):
            return [c.strip() for c in line.strip().strip("|").split("|")][1:]
    raise AssertionError(f"no row {label!r} in:\n{text}")


def test_a_small_loop_run_reports_every_figure(tmp_path):
    settings = loop.Settings(cold=0, warm=1, poses=(POSES,), repeats=REPEATS, side=SIDE)
    domain = int(os.environ["ROS_DOMAIN_ID"])
    starts, result, used, notes = loop.measure(settings, domain, str(tmp_path))
    assert used == domain
    assert not loop.failed(starts, result), (result.problem, [s.problem for s in starts])
    text = loop.markdown(starts, result, settings, "pso-ik-bench loop --cold 0 --warm 1",
                       domain, ("0", "0"), "today", notes)
    output = tmp_path / "loop.md"
    output.write_text(text)
    text = output.read_text()

    assert "pso-ik-bench loop --cold 0 --warm 1" in text and "numba " in text
    assert f"ROS_DOMAIN_ID={domain}" in text
    assert "cold: fresh" not in text                       # --cold 0 skips it
    (warm,) = [s for s in starts if s.cache == "warm"]
    cells = row(text, "warm: the shared cache, 1 run")
    assert len(cells) == 8 and cells[0] != "-" and cells[2] != "-", cells
    assert 0 < warm.ready <= warm.first_solve < warm.path, warm
    assert math.isfinite(warm.stages_ready), warm

    assert row(text, "figure") == [f"{POSES} poses"]
    assert row(text, "repeats executed") == [f"{REPEATS} / {REPEATS}"]
    for label in ("**Path published -> controller goal accepted", "Path published -> goal_info",
                  "Path published -> ~/joint_trajectory", "the node's PathStatus.solve_time",
                  "**tool's largest distance", "final joint_states"):
        (cell,) = row(text, label)
        assert cell != "-", (label, cell)

    executions = result.warmup + result.executions
    assert len(result.executions) == REPEATS and len(result.warmup) == 2
    for e in executions:
        assert e.executed, e.message
        assert e.seed_source == "joint_states" and e.approach == 0.0, e
        assert e.accepted < e.status, e
        assert e.states > 0 and math.isfinite(e.deviation), e
        assert e.final_joint <= 1e-4, e                     # ended at its last point
    assert {e.direction for e in result.executions} == {"forward", "backward"}
