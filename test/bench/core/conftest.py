"""The ROS-free bench tests run as the core tests do (test/core/conftest.py): ROS hidden while
one runs, the compiled kernels loaded once. scripts/test.sh runs them in .venv-core."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reuse import conftest_of  # noqa: E402

_core = conftest_of("core")
hide_ros = _core.hide_ros
warm_kernels = _core.warm_kernels
