"""Load another test folder's conftest.py (or another test file) as a module of its own, so
that a bench folder's conftest can re-export its fixtures and a bench test can use a core
test's own geometry (the test folders are not packages: no ``import``)."""
import importlib.util
import sys
from pathlib import Path

TEST = Path(__file__).resolve().parents[1]


def module_of(folder: str, stem: str):
    """``test/<folder>/<stem>.py`` as the module ``<folder>_<stem>``, loaded once."""
    name = f"{folder}_{stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, TEST / folder / f"{stem}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def conftest_of(folder: str):
    """``test/<folder>/conftest.py`` as the module ``<folder>_conftest``, loaded once."""
    return module_of(folder, "conftest")
