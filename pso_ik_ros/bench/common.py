"""What several benchmarks share: the robots, the success tolerances, the paper's square, the
line that names the machine a table was measured on, percentiles, medians and timings, the ROS
domain, the command-line lists, progress, and how a report is printed and written."""
from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

ROBOTS = ("sia20d", "sda20d")               # the paper's two robots, built in
POSITION_TOLERANCE = 1e-6                   # [m] success test (the solver's and node's default)
ORIENTATION_TOLERANCE = 1e-5                # [rad] geodesic angle (the same defaults)
# The paper's square: 0.25 m side, 25 poses a side (100), in the y-z plane at the home pose.
SQUARE = dict(side=0.25, points_per_side=25, normal=(1.0, 0.0, 0.0),
              first_direction=(0.0, 1.0, 0.0))
PERCENTILES = (50, 90, 99)


def machine_line() -> str:
    """``Machine: <CPU model>, <n> cores; Python <version>, numpy <version>``."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"Machine: {cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, "
            f"numpy {np.__version__}")


def run_time_line(seconds: float) -> str:
    """The line that ends a report: ``Run time: <s> s.``"""
    return f"Run time: {seconds:.0f} s."


def load_average() -> str:
    """The 1-minute load average (other work on the machine shows in the percentiles)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "unknown"


def percentiles_ms(values: Sequence[float], qs: Sequence[float] = PERCENTILES) -> list[float]:
    """Percentiles ``qs`` of ``values`` [s], in ms (numpy.percentile, linear); NaN when empty."""
    if not len(values):
        return [math.nan] * len(qs)
    return [float(v) for v in np.percentile(np.asarray(values, dtype=float) * 1e3, qs)]


def finite_median(values: Iterable[float | None]) -> float:
    """The median of the finite values (None and NaN left out); NaN when none is left."""
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(values)) if values else math.nan


def median_time(function: Callable[[], object], repeats: int) -> float:
    """The median wall time (time.perf_counter) of ``repeats`` calls of ``function`` [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        function()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def domain_id(requested: int | None, default: int) -> int:
    """The ROS domain of a run: ``requested``, else the environment's ROS_DOMAIN_ID, else
    ``default``; set in this process's environment for the nodes and children it starts."""
    domain = requested if requested is not None else \
        int(os.environ.get("ROS_DOMAIN_ID", default))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    return domain


def tail(text: str, lines: int) -> str:
    """The last ``lines`` lines of a log."""
    return "\n".join(text.splitlines()[-lines:])


def progress(text: str) -> None:
    """One progress line on stderr, ``[HH:MM:SS] text`` (the report goes to stdout)."""
    print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)


def progress_bar(iterable: Iterable, desc: str, unit: str, show: bool = True) -> Iterable:
    """``iterable`` behind a tqdm bar on stderr when ``show``, else as it is."""
    if not show:
        return iterable
    from tqdm import tqdm
    return tqdm(iterable, desc=desc, unit=unit, file=sys.stderr)


def names(parser, what: str, text: str, known: Sequence[str], required: bool = False) -> list:
    """The comma-separated names in ``text``; ``parser.error`` when one is not in ``known``
    (or, ``required``, when there is none)."""
    chosen = [name for name in text.split(",") if name]
    unknown = [name for name in chosen if name not in known]
    if unknown or (required and not chosen):
        parser.error(f"unknown {what} {', '.join(unknown)}; choose from {', '.join(known)}")
    return chosen


def emit(report: str, output: str) -> None:
    """Print a benchmark's markdown report and, unless ``output`` is '', write it there."""
    print(report, flush=True)
    if output:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(report)
