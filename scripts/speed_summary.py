#!/usr/bin/env python3
"""The summary page of scripts/speed_before_after.sh: from its folder of pages
(peers-<before|after>-<round>.md, cold-<before|after>.md), the median over the rounds of each
solver's median and p90 [ms] per robot and target set, before and after, with the ratio; the
swarm's µs per generation; and both trees' first-start rows (cold_start.py), side by side.

    python scripts/speed_summary.py FOLDER --before REV --after REV --command CMD --output PAGE

Trac-IK and Robotics Toolbox do not change between the trees: their ratios show how much the
machine itself moved between the rounds.
"""
from __future__ import annotations

import argparse
import re
import statistics
from pathlib import Path

ROW = re.compile(r"^\| (?P<solver>[\w-]+) \| (?P<robot>\w+) \| (?P<set>random|square) \| \d+ \| "
                 r"(?P<rate>\d+/\d+)[^|]*\| (?P<median>[\d.]+) \| (?P<p90>[\d.]+) \|")
LOOP = re.compile(r"^\| (?P<robot>sia20d|sda20d) \| (?P<ours>\d+) \| \d+ \| \d+ \|")
SIDES = ("before", "after")


def page_lines(folder: Path):
    """(side, line) of every line of every peers page in ``folder``, rounds in order."""
    for page in sorted(folder.glob("peers-*-*.md")):
        side = page.stem.split("-")[1]
        for line in page.read_text().splitlines():
            yield side, line


def peer_rows(folder: Path) -> dict:
    """{(solver, robot, set, side): [(median, p90, rate) of each round]}."""
    rows: dict = {}
    for side, line in page_lines(folder):
        found = ROW.match(line)
        if found:
            key = (found["solver"], found["robot"], found["set"], side)
            rows.setdefault(key, []).append((float(found["median"]), float(found["p90"]),
                                             found["rate"]))
    return rows


def loop_rows(folder: Path) -> dict:
    """{(robot, side): [µs per generation of each round]}."""
    rows: dict = {}
    for side, line in page_lines(folder):
        found = LOOP.match(line)
        if found:
            rows.setdefault((found["robot"], side), []).append(int(found["ours"]))
    return rows


def cold_rows(folder: Path, side: str) -> list[str]:
    """The table of cold_start.py's page of one side, its header included (a tree's own
    stages: the two sides may have different ones)."""
    page = folder / f"cold-{side}.md"
    if not page.is_file():
        return []
    lines = page.read_text().splitlines()
    head = [i for i, line in enumerate(lines) if line.startswith("| cache |")]
    return ([] if not head else lines[head[0]:head[0] + 2]) + [
        line for line in lines if line.startswith(("| cold |", "| warm |"))]


def markdown(folder: Path, before: str, after: str, command: str, seconds: int) -> str:
    rows, loops = peer_rows(folder), loop_rows(folder)
    rounds = max((len(v) for v in rows.values()), default=0)
    lines = [f"`{command}`", "",
             f"Before: {before}; after: {after}. {rounds} rounds of `pso-ik-bench peers --sets "
             "random,square --solvers default,trac-ik,rtb-lm`, the trees alternating (each first "
             "in every other round) in one "
             "run on one machine; each figure is the median over the rounds of that round's "
             "median (or p90) [ms]. The peers' code is the same in both trees: their ratios "
             "are the machine's own drift between rounds.", "",
             "| Solver | Robot | Set | Solved (every round) | Median before | Median after | "
             "after / before | p90 before | p90 after | after / before |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted({k[:3] for k in rows}):
        b, a = rows.get((*key, "before"), []), rows.get((*key, "after"), [])
        if not b or not a:
            continue
        mb, ma = (statistics.median(r[0] for r in x) for x in (b, a))
        pb, pa = (statistics.median(r[1] for r in x) for x in (b, a))
        rates = sorted({r[2] for r in b + a})
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {' / '.join(rates)} | {mb:.4g} | "
                     f"{ma:.4g} | {ma / mb:.2f} | {pb:.4g} | {pa:.4g} | {pa / pb:.2f} |")
    lines += ["", "Swarm loop, paper preset: µs per generation (each round's figure):", "",
              "| Robot | before | after |", "|---|---|---|"]
    for robot in sorted({k[0] for k in loops}):
        lines.append(f"| {robot} | {', '.join(map(str, loops.get((robot, 'before'), [])))} | "
                     f"{', '.join(map(str, loops.get((robot, 'after'), [])))} |")
    lines += ["", "First starts (`scripts/cold_start.py --robot sda20d`, one fresh process a "
              "row; the warm rows are the warm-start time), each tree with its own stages:"]
    for side in SIDES:
        lines += ["", f"{side}:", ""] + cold_rows(folder, side)
    lines += ["", f"Run time: {seconds} s."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--before", required=True)
    parser.add_argument("--after", required=True)
    parser.add_argument("--command", required=True)
    parser.add_argument("--seconds", type=int, default=0)
    parser.add_argument("--output", required=True)
    args = parser.parse_args()
    text = markdown(args.folder, args.before, args.after, args.command, args.seconds)
    Path(args.output).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
