"""Run code in a fresh interpreter in which some top-level modules cannot be imported."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run_hiding(modules, body: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``body`` (Python source) run with every import of ``modules`` (top-level names)
    failing; its stdout and stderr are captured."""
    code = ("import sys, importlib.abc\n"
            "class Hide(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            f"        if name.split('.')[0] in {tuple(modules)!r}:\n"
            "            raise ImportError(name)\n"
            "sys.meta_path.insert(0, Hide())\n" + body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)
