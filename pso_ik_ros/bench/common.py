"""What several benchmarks share: the line that names the machine a table was measured on."""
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
