"""The reproduction command, end to end on one run."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_bench_prints_the_tables_and_writes_the_figures(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pso_ik_ros.bench", "--robot", "sda20d", "--preset", "default",
         "--runs", "2", "--seed", "5", "--plots", str(tmp_path / "figs"), "--output",
         str(tmp_path / "tables.md"), "--set", "swarm_size=20"],
        capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "| Run | Time [s] | Ori. Error [rad]" in text
    for row in ("| 1 |", "| 2 |", "| Best (fastest run) |", "| Worst (slowest run) |",
                "| Average |", "| Standard Deviation |", "| Paper average | 47.560 |"):
        assert row in text
    assert "2/2" in out.stderr or "100%" in out.stderr            # the progress bar
    assert (tmp_path / "tables.md").read_text().count("| Average |") == 1
    for name in ("sda20d_quaternion_invariant_default_joints.png",
                 "sda20d_quaternion_invariant_default_path3d.png"):
        png = (tmp_path / "figs" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_bench_refuses_bad_overrides():
    out = subprocess.run([sys.executable, "-m", "pso_ik_ros.bench", "--set", "warp=9"],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2 and "FIELD=VALUE" in out.stderr


def test_bench_random_poses_reports_a_solve_rate():
    out = subprocess.run([sys.executable, "-m", "pso_ik_ros.bench", "--random-poses", "5",
                          "--preset", "default", "--no-progress"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "5 random reachable poses, no seed" in out.stdout
    import re
    row = re.search(r"^\| (\d+)/5 \((\d+) %\) \|", out.stdout, re.MULTILINE)
    assert row, out.stdout
    assert int(row.group(1)) == 5 and row.group(2) == "100", out.stdout   # seeded: all solved


def test_avoidance_bench_reports_no_answer_through_anything(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "pso_ik_ros.bench", "avoidance", "--targets", "40", "--paths",
         "2", "--output", str(tmp_path / "avoidance.md")],
        capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr
    rows = [line.split("|")[1:-1] for line in out.stdout.splitlines()
            if line.startswith("| s") and "| on |" in line]
    assert len(rows) == 4                               # two robots, two scenes
    assert all(int(row[4]) == 0 and int(row[5]) == 0 for row in rows)   # colliding, too close
    paths = [line.split("|")[1:-1] for line in out.stdout.splitlines()
             if line.startswith("| s") and "naming the box" in line]
    assert len(paths) == 2 and all(int(row[4]) == 0 for row in paths)  # none through the box
    assert (tmp_path / "avoidance.md").read_text().strip() == out.stdout.strip()
