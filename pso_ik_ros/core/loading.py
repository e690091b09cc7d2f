"""Which robot a name or a file means: a built-in name (``config/<name>.yaml``), a ROS 2 params
file with DH rows under ``robot`` (:func:`~.robot.robot_from_params`), or one with a URDF in
``robot_description`` (:func:`~.urdf.robot_from_description`; ``tip_links`` there: a
:class:`~.tree.RobotTree`), or a tree built from one of those and its mirror image under
``robot.tree`` (:func:`tree_from_params`). Above :mod:`.robot`, :mod:`.tree` and :mod:`.urdf`:
it imports them, none imports it."""
from __future__ import annotations

import os
import sysconfig
from pathlib import Path
from typing import Any

import numpy as np

from .robot import ConfigError, FieldReader, Robot, flatten_parameters, robot_from_params
from .tree import RobotTree, mirrored_robot
from .urdf import robot_from_description

BUILTIN_ROBOTS = ("sia20d", "sda20d", "sda20d_dual")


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


def load_robot(name_or_path: str | os.PathLike) -> Robot | RobotTree:
    """Load a robot from a built-in name (``"sia20d"``, ``"sda20d"``; ``"sda20d_dual"``: a
    :class:`~.tree.RobotTree`) or a params-file path: DH rows under ``robot`` (a
    :class:`DHRobot`), a URDF in ``robot_description`` with ``base_link`` and ``tip_link`` (a
    Robot) or ``tip_links`` (a RobotTree; see :func:`~.urdf.robot_from_description`), or
    ``robot.tree`` (a RobotTree, :func:`tree_from_params`).

    Raises :class:`ConfigError` naming the field when the file is not a valid robot description.
    """
    path = robot_file(name_or_path)
    params = read_ros_parameters(path)
    if "robot_description" in params:           # a URDF robot: robot_description, base/tip_link
        return robot_from_description(params, source=str(path))
    if "tree" in (params.get("robot") or {}) or "robot.tree.first" in params:
        return tree_from_params(params, source=str(path))
    return robot_from_params(params, source=str(path))


def tree_from_params(params, source: str = "parameters") -> RobotTree:
    """A two-tip :class:`~.tree.RobotTree` from ``robot.tree`` parameters (nested or flat):

    - ``robot.tree.first``: tip 0, a robot :func:`load_robot` knows (a built-in name or a
      params file of one serial robot);
    - ``robot.tree.mirror.trunk`` (int), ``.normal`` (3 numbers), ``.rename`` ([old, new]):
      tip 1 is :func:`~.tree.mirrored_robot` (first, trunk, normal, rename), the first's arm
      beyond its first ``trunk`` joints mirrored in the plane of that normal;
    - ``robot.name``, ``robot.home`` (one value per tree joint, optional).

    :class:`ConfigError` names the field that is wrong."""
    flat = flatten_parameters(params)
    get = FieldReader(flat, source)
    first_name = get.string("robot.tree.first")
    first = load_robot(first_name)
    if not isinstance(first, Robot):
        raise ConfigError(f"{source}: robot.tree.first {first_name!r} must be a serial robot, "
                          f"it is a tree")
    trunk = flat.get("robot.tree.mirror.trunk")
    if isinstance(trunk, bool) or not isinstance(trunk, int):
        raise ConfigError(f"{source}: robot.tree.mirror.trunk must be an integer (the shared "
                          f"joints), got {trunk!r}")
    normal = get.vector("robot.tree.mirror.normal", 3, what="the mirror plane's normal x, y, z")
    if np.linalg.norm(normal) < 1e-9:
        raise ConfigError(f"{source}: robot.tree.mirror.normal must not be zero")
    rename = flat.get("robot.tree.mirror.rename")
    if (not isinstance(rename, (list, tuple)) or len(rename) != 2
            or not all(isinstance(r, str) and r for r in rename)):
        raise ConfigError(f"{source}: robot.tree.mirror.rename must be two names [old, new], "
                          f"got {rename!r}")
    try:
        second = mirrored_robot(first, trunk, normal, (rename[0], rename[1]))
    except ConfigError as exc:
        raise ConfigError(f"{source}: robot.tree.mirror: {exc}") from exc
    n = len(first.joint_names) + len(first.joint_names) - trunk
    return RobotTree(get.string("robot.name", default="robot"), (first, second),
                     home=get.vector("robot.home", n, default=None, what="one per tree joint"),
                     base_frame=first.base_frame)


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
