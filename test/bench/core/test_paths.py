"""pso-ik-bench paths at its smallest: one path of each family on one robot, every table of the
report, the package docstring's body as its method, and the --robots check. ROS hidden
(conftest.py): the bench is ROS-free."""
import re

import pytest

from pso_ik_ros.bench import paths
from pso_ik_ros.bench.paths.trackers import TRACKERS


def test_a_small_run_reports_every_table(tmp_path):
    out = tmp_path / "paths.md"
    assert paths.main(["--robots", "sda20d", "--constructed", "1", "--circles", "1",
                       "--no-progress", "--output", str(out)]) == 0
    text = out.read_text()
    lines = text.splitlines()
    assert lines[0] == ("`pso-ik-bench paths --robots sda20d --constructed 1 --circles 1 "
                        f"--no-progress --output {out}`")
    assert lines[2].startswith("Machine: ") and "load average" in lines[2]
    assert paths.__doc__.split("\n", 2)[2].strip() in text           # the method, word for word
    for family in ("constructed", "circle"):
        for tracker in TRACKERS:
            row = [line for line in lines if line.startswith(f"| sda20d | {family} | {tracker} |")]
            assert len(row) == 1 and row[0].count("|") == 11, row
            assert row[0].split("|")[4].strip().endswith("/1"), row     # completed, of 1 case
    assert "| sda20d | constructed: graph completes 100 % |" in text
    assert "| sda20d | circle: graph's largest step <= greedy's (+ 1e-9 rad) |" in text
    cell = r" [0-9.]+( \(incomplete\))? \|"
    square = [line for line in lines if re.fullmatch(r"\| sda20d \|" + cell * 3, line)]
    assert len(square) == 1                                          # graph, previous, greedy
    long = [line for line in lines
            if re.match(r"\| sda20d \| [0-9.]+ \| [0-9.]+ \| (yes|no)", line)]
    assert len(long) == 1 and long[0].count("|") == 7
    assert "The graph's cases that missed a target:" in text
    assert lines[-1].startswith("Run time: ")


def test_unknown_robots_are_refused(capsys):
    with pytest.raises(SystemExit) as exit_:
        paths.main(["--robots", "sia20d,ur5", "--output", ""])
    assert exit_.value.code == 2
    assert "unknown robot ur5; choose from sia20d, sda20d" in capsys.readouterr().err
