"""Which robot a name or a file means: a built-in name (``config/<name>.yaml``), a ROS 2 params
file with DH rows under ``robot`` (:func:`~.robot.robot_from_params`), or one with a URDF in
``robot_description`` (:func:`~.urdf.robot_from_description`). Above :mod:`.robot` and
:mod:`.urdf`: it imports both, neither imports it."""
from __future__ import annotations

import os
import sysconfig
from pathlib import Path
from typing import Any

from .robot import ConfigError, Robot, flatten_parameters, robot_from_params
from .urdf import robot_from_description

BUILTIN_ROBOTS = ("sia20d", "sda20d")


def builtin_config_path(name: str) -> Path:
    """Path of a built-in robot file (``config/<name>.yaml``), from the source tree or an
    install."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / "config"]  # source tree / editable install
    # pip or colcon install: <prefix>/share/pso_ik_ros/config next to lib/pythonX/site-packages
    candidates += [p / "share" / "pso_ik_ros" / "config" for p in here.parents]
    candidates.append(Path(sysconfig.get_path("data")) / "share" / "pso_ik_ros" / "config")
    for folder in candidates:
        path = folder / f"{name}.yaml"
        if path.is_file():
            return path
    raise ConfigError(f"built-in robot {name!r}: config/{name}.yaml not found (looked in "
                      f"{', '.join(str(c) for c in candidates[:3])}, ...)")


def robot_file(name_or_path: str | os.PathLike) -> Path:
    """The params file of a built-in robot name, or the given path; ConfigError if missing."""
    text = str(name_or_path)
    path = builtin_config_path(text) if text in BUILTIN_ROBOTS else Path(text)
    if not path.is_file():
        raise ConfigError(f"robot file {str(path)!r} does not exist (built-in robots: "
                          f"{', '.join(BUILTIN_ROBOTS)})")
    return path


def load_robot(name_or_path: str | os.PathLike) -> Robot:
    """Load a robot from a built-in name (``"sia20d"``, ``"sda20d"``) or a params-file path:
    DH rows under ``robot`` (a :class:`DHRobot`), or a URDF in ``robot_description`` with
    ``base_link`` and ``tip_link`` (see :func:`~.urdf.robot_from_description`).

    Raises :class:`ConfigError` naming the field when the file is not a valid robot description.
    """
    path = robot_file(name_or_path)
    params = read_ros_parameters(path)
    if "robot_description" in params:           # a URDF robot: robot_description, base/tip_link
        return robot_from_description(params, source=str(path))
    return robot_from_params(params, source=str(path))


def flat_parameters(name_or_path: str | os.PathLike) -> dict[str, Any]:
    """A robot file's parameters as ROS names them (``robot.dh.d``: [...], ...)."""
    return flatten_parameters(read_ros_parameters(robot_file(name_or_path)))


def read_ros_parameters(path: str | os.PathLike) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of a ROS 2 params file with one node entry (or ``/**``)."""
    import yaml  # only needed to read files; the model itself does not use it

    try:
        data = yaml.safe_load(Path(path).read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{path}: expected '<node name or /**>: ros__parameters: ...' at the "
                          "top")
    for entry in data.values():
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            return entry["ros__parameters"]
    raise ConfigError(f"{path}: no 'ros__parameters' mapping under any node name")
