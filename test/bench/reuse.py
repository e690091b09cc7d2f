"""Load another test folder's conftest.py as a module of its own, so that a bench folder's
conftest can re-export its fixtures (the test folders are not packages: no ``import``)."""
import importlib.util
import sys
from pathlib import Path

TEST = Path(__file__).resolve().parents[1]


def conftest_of(folder: str):
    """``test/<folder>/conftest.py`` as the module ``<folder>_conftest``, loaded once."""
    name = f"{folder}_conftest"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, TEST / folder / "conftest.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]
