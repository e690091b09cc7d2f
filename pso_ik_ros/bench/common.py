"""What several benchmarks share: the robots, the success tolerances, the paper's square, the
line that names the machine a table was measured on, percentiles, the ROS domain, and how a
report is printed and written."""
from __future__ import annotations

import math
import os
import platform
from pathlib import Path
from typing import Sequence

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


def emit(report: str, output: str) -> None:
    """Print a benchmark's markdown report and, unless ``output`` is '', write it there."""
    print(report, flush=True)
    if output:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(report)
