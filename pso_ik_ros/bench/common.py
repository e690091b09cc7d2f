"""What several benchmarks share: the line that names the machine a table was measured on, and
how a report is printed and written."""
from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np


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


def emit(report: str, output: str) -> None:
    """Print a benchmark's markdown report and, unless ``output`` is '', write it there."""
    print(report, flush=True)
    if output:
        Path(output).parent.mkdir(parents=True, exist_ok=True)
        Path(output).write_text(report)
