"""A small real run of `pso-ik-bench breakdown` over real DDS: the node and the mock controller
in their own processes, the bench's client in a third, on this test run's domain. Every stage
of the node's row must be there (its debug lines parsed) and add up to its round trip."""
import os
import re
import subprocess
import sys

from pso_ik_ros.launching import ros_environment

STAGES = ("request: transport", "poses → arrays", "planning", "timing", "trajectory message",
          "the rest of the callback", "response: serialization")


def row(text: str, label: str) -> list[str]:
    for line in text.splitlines():
        if line.startswith(f"| {label}") or line.startswith(f"| **{label}"):
            return [c.strip().strip("*") for c in line.strip().strip("|").split("|")][1:]
    raise AssertionError(f"no row {label!r} in:\n{text}")


def test_small_run_splits_the_round_trip_into_its_stages(tmp_path):
    output = tmp_path / "breakdown.md"
    domain = os.environ["ROS_DOMAIN_ID"]
    run = subprocess.run(
        [sys.executable, "-m", "pso_ik_ros.bench", "breakdown", "--sizes", "40,100",
         "--repeats", "2", "--domain", domain, "--output", str(output)],
        env=ros_environment(int(domain)), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    text = output.read_text()
    for poses in (40, 100):
        section = text.split(f"### {poses} poses")[1].split("###")[0]
        assert f"solved {poses}, {poses} through the node (seeds: joint_states)" in section
        node = [float(row(section, label)[0]) for label in STAGES]
        assert all(value >= 0 for value in node), node        # each parsed from the node's log
        local = [row(section, label)[2] for label in STAGES]
        assert all(re.fullmatch(r"[0-9.e+-]+", cell) for i, cell in enumerate(local)
                   if STAGES[i] != "the rest of the callback"), local
        round_trip = float(row(section, "round trip")[0])
        # the stages are the round trip: the node's stamps and ours are one clock (medians of
        # two calls: each stage's median need not come from the same call, so allow 20 %)
        assert abs(sum(node) - round_trip) <= 0.2 * round_trip, (node, round_trip)
        assert float(row(section, "markers, after the answer")[0]) > 0
    assert "## Done when" in text and "round trip / (planning + timing in process)" in text
