"""Robot model: a serial arm (one :class:`~.chain.Chain`), its joint limits and names.

The model is a value (:class:`Robot`). It is built from DH rows (:class:`DHRobot`,
:func:`robot_from_params`) or from a URDF (:func:`~.urdf.robot_from_urdf`); both share one
forward kinematics and Jacobian. Reading either from a ROS 2 params file (the same file the node
loads with ``--ros-args --params-file``) is :mod:`.loading`'s. Everything is SI: metres and
radians.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from . import kernels
from .chain import Chain, dh_chain
from .rotations import matrix_from_rpy

class ConfigError(ValueError):
    """A robot or solver configuration that cannot be used; the message names the field."""


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial manipulator: a kinematic chain with joint names and limits.

    Arrays have shape (n,), in radians (revolute joints) or metres (prismatic ones): ``lower``,
    ``upper``, ``home``; ``max_velocity`` in rad/s or m/s; ``max_acceleration`` in rad/s^2 or
    m/s^2 (None: not known; URDF has none). ``chain`` runs from ``base_frame`` to
    the last link; ``tool`` (4, 4) [m] is the tool frame (``tool_frame``) in the last link's
    frame (a TCP beyond the flange); None: the last link itself.
    """

    name: str
    joint_names: tuple[str, ...]
    chain: Chain
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray | None = None
    home: np.ndarray | None = None
    base_frame: str = "base_link"
    tool_frame: str = "tool0"
    tool: np.ndarray | None = None
    max_acceleration: np.ndarray | None = None
    _kinematics: Chain = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # lists work too
        for name in ("lower", "upper", "max_velocity", "home", "tool", "max_acceleration"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, np.asarray(value, dtype=float))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        n = self.chain.dof
        if n == 0 or len(self.joint_names) != n or np.shape(self.lower) != (n,) \
                or np.shape(self.upper) != (n,):
            raise ConfigError(f"robot {self.name!r}: {n} joints in the chain need as many joint "
                              f"names, lower and upper limits")
        accel = self.max_acceleration          # set by hand for a URDF robot: checked here too
        if accel is not None and (np.shape(accel) != (n,) or not np.all(np.isfinite(accel))
                                  or np.any(accel <= 0)):
            raise ConfigError(f"robot {self.name!r}: max_acceleration must be {n} finite values "
                              f"> 0 rad/s^2 (one per joint), got {accel}")
        # The tool is folded into the last link: fk, frames and the Jacobian all end at the tool.
        object.__setattr__(self, "_kinematics", self.chain.followed_by(self.tool))

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.joint_names)

    @property
    def mid(self) -> np.ndarray:
        """Mid-range configuration (n,) [rad]."""
        return 0.5 * (self.lower + self.upper)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tool pose in the base frame: q (n,) -> (4, 4), or Q (P, n) -> (P, 4, 4); metres."""
        return self._kinematics.fk(q)

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Every joint's frame before it moves (z along the joint axis), then the tool frame
        (what :meth:`fk` returns): (n,) -> (n + 1, 4, 4) or (P, n) -> (P, n + 1, 4, 4); for a DH
        robot frame i is DH frame i (frame 0 the base)."""
        return self._kinematics.frames(q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tool in the base frame, rows (v [m/s], omega [rad/s]) per
        unit speed of each joint: (n,) -> (6, n) or (P, n) -> (P, 6, n)."""
        return self._kinematics.jacobian(q)

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk` and :meth:`jacobian` from one pass: (n,) -> ((4, 4), (6, n)) or
        (P, n) -> ((P, 4, 4), (P, 6, n))."""
        return self._kinematics.fk_and_jacobian(q)

    @functools.cached_property
    def limits(self) -> np.ndarray:
        """(2, n) lower and upper limits, contiguous, as the kernels take them."""
        return np.ascontiguousarray(np.stack([self.lower, self.upper]))

    @property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool chain as :mod:`.kernels` takes it: (links (n + 1, 3, 4), prismatic (n,))."""
        return self._kinematics.kernel_args

    @functools.cached_property                 # every solve asks; the chain never changes
    def max_reach(self) -> float:
        """Upper bound [m] on the tool's distance from the base origin: the sum of every fixed
        translation of the chain (each DH row's sqrt(d^2 + a^2), and the tool's) plus each
        prismatic joint's longest travel. A target further away cannot be reached."""
        return self._kinematics.max_reach(self.lower, self.upper)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """True where every joint of q (n,) or (P, n) lies inside [lower, upper] (+ tol)."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)


@dataclass(frozen=True, eq=False, kw_only=True)
class DHRobot(Robot):
    """A serial revolute manipulator in standard DH convention.

    Link i is ``Rz(theta_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` (the paper's eq. 3):
    a revolute z axis, then a fixed transform. ``d``, ``a`` [m], ``alpha``, ``theta_offset``
    [rad] have shape (n,) and are keyword-only; the chain is built from them.
    """

    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    theta_offset: np.ndarray
    chain: Chain = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "chain", dh_chain(self.d, self.a, self.alpha, self.theta_offset))
        super().__post_init__()


def checked_seed(seed, robot) -> np.ndarray | None:
    """A seed as a (n,) float array inside ``robot``'s limits (a Robot or a RobotTree: its
    ``dof``, ``limits``, ``joint_names``), or None for None; ValueError saying what is wrong."""
    if seed is None:
        return None
    q = np.ascontiguousarray(seed, dtype=float)
    if q.shape != (robot.dof,):
        raise ValueError(f"seed has {q.size} values, the robot has {robot.dof} joints")
    out = np.empty(robot.dof)
    status = kernels.check_seed(q, robot.limits, 1e-9, out)
    if status == -2:
        raise ValueError("seed contains NaN or inf")
    if status >= 0:
        raise ValueError(f"seed[{status}] = {q[status]:.6g} rad is outside the limits of "
                         f"{robot.joint_names[status]} [{robot.limits[0, status]:.6g}, "
                         f"{robot.limits[1, status]:.6g}] rad")
    return out


# ---------------------------------------------------------------------------------------------
# Building and validation (reading files: .loading)


def robot_from_params(params: Mapping[str, Any], source: str = "parameters") -> DHRobot:
    """Build a :class:`DHRobot` from a nested ``robot`` mapping (params file) or from flat dotted
    ROS parameter names (``robot.dh.d``...), as the node has them."""
    flat = flatten_parameters(params)
    get = FieldReader(flat, source)
    names = get.names("robot.joint_names")
    n = len(names)
    max_acceleration = get.vector("robot.max_acceleration", n, default=None)
    if max_acceleration is not None and np.any(max_acceleration <= 0):
        i = int(np.flatnonzero(max_acceleration <= 0)[0])
        raise ConfigError(f"{source}: robot.max_acceleration[{i}] = {max_acceleration[i]} must be "
                          f"> 0 rad/s^2 (joint {names[i]!r})")
    robot = DHRobot(
        name=get.string("robot.name", default="robot"),
        joint_names=tuple(names),
        d=get.vector("robot.dh.d", n),
        a=get.vector("robot.dh.a", n),
        alpha=get.vector("robot.dh.alpha", n),
        theta_offset=get.vector("robot.dh.theta_offset", n, default=np.zeros(n)),
        lower=get.vector("robot.lower", n),
        upper=get.vector("robot.upper", n),
        max_velocity=get.vector("robot.max_velocity", n, default=None),
        max_acceleration=max_acceleration,
        home=get.vector("robot.home", n, default=None),
        base_frame=get.string("robot.base_frame", default="base_link"),
        tool_frame=get.string("robot.tool_frame", default="tool0"),
        tool=_tool_transform(get.vector("robot.tool_xyz", 3, default=None, what="x, y, z"),
                             get.vector("robot.tool_rpy", 3, default=None,
                                        what="roll, pitch, yaw")),
    )
    bad = np.flatnonzero(robot.lower >= robot.upper)
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"{source}: robot.lower[{i}] = {robot.lower[i]} must be below "
                          f"robot.upper[{i}] = {robot.upper[i]} (joint {names[i]!r})")
    if robot.max_velocity is not None and np.any(robot.max_velocity <= 0):
        i = int(np.flatnonzero(robot.max_velocity <= 0)[0])
        raise ConfigError(f"{source}: robot.max_velocity[{i}] must be > 0 rad/s")
    if robot.home is not None and not robot.within_limits(robot.home):
        raise ConfigError(f"{source}: robot.home lies outside robot.lower/robot.upper")
    return robot


def _tool_transform(xyz, rpy) -> np.ndarray | None:
    """Flange -> tool transform from a translation [m] and fixed-axis roll, pitch, yaw [rad]
    (URDF's convention: R = Rz(yaw) Ry(pitch) Rx(roll)); None when neither is given."""
    if xyz is None and rpy is None:
        return None
    tool = np.eye(4)
    if rpy is not None:
        tool[:3, :3] = matrix_from_rpy(*rpy)
    if xyz is not None:
        tool[:3, 3] = xyz
    return tool


def flatten_parameters(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameters (a params file's ``robot: {dh: {d: [...]}}``) as ROS names them, flat
    and dotted (``robot.dh.d``: [...]); flat ones come back as they are."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_parameters(value, name + "."))
        else:
            out[name] = value
    return out


class FieldReader:
    """Reads typed fields from flat parameters (:func:`flatten_parameters`); every error is a
    :class:`ConfigError` naming ``source`` and the field."""

    _MISSING = object()

    def __init__(self, flat: Mapping[str, Any], source: str):
        self.flat, self.source = flat, source

    def _raw(self, key: str, default: Any) -> Any:
        value = self.flat.get(key, self._MISSING)
        if value is self._MISSING:
            if default is not self._MISSING:
                return default
            raise ConfigError(f"{self.source}: missing field {key!r}")
        return value

    def string(self, key: str, default: Any = _MISSING) -> str:
        """A non-empty string (``default`` when the field is absent)."""
        value = self._raw(key, default)
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{self.source}: {key} must be a non-empty string, got {value!r}")
        return value

    def names(self, key: str) -> list[str]:
        """A non-empty list of distinct non-empty names."""
        value = self._raw(key, self._MISSING)
        if (not isinstance(value, Sequence) or isinstance(value, str) or not value
                or not all(isinstance(v, str) and v for v in value)):
            raise ConfigError(f"{self.source}: {key} must be a non-empty list of names, "
                              f"got {value!r}")
        if len(set(value)) != len(value):
            raise ConfigError(f"{self.source}: {key} has duplicate names: {value!r}")
        return list(value)

    def vector(self, key: str, n: int, default: Any = _MISSING,
               what: str = "one per robot.joint_names") -> np.ndarray | None:
        """``n`` finite numbers as an array (``default`` when absent; ``what`` says what the
        count means in the error)."""
        value = self._raw(key, default)
        if value is None or isinstance(value, np.ndarray):
            return value
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise ConfigError(f"{self.source}: {key} must be a list of {n} numbers, got {value!r}")
        if len(value) != n:
            raise ConfigError(f"{self.source}: {key} has {len(value)} values, expected {n} "
                              f"({what})")
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{self.source}: {key}[{i}] must be a finite number, got {v!r}")
        return np.asarray(value, dtype=float)
