"""Stress benches of the ``pso_ik`` node over real DDS (loopback only): fuzz, load, memory.

    pso-ik-stress fuzz   [--requests 10000 --paths 500 --seed 0]
    pso-ik-stress load   [--clients 4 --requests 500 --path-poses 2000]
    pso-ik-stress memory [--solves 10000]

Each command starts its own node with :class:`~pso_ik_ros.launching.NodeProcess` (its log in a
temporary file, whose tail is printed when something fails), drives it, prints a table of figures
(``--output FILE.md`` writes the same table as markdown) and exits non-zero when the node died,
a response was lost or an answer was wrong (see :func:`check_response` and :func:`check_path`
for what "wrong" means). DDS stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
unless set otherwise, and ``ROS_DOMAIN_ID`` from ``--domain-id`` (default: the environment's,
else 77).

The request and Path generators are seeded (:class:`numpy.random.Generator`), so a run repeats
its inputs exactly; the node's own swarm seed is fixed too (``rng_seed``). The expected outcome
of every input is computed from the message itself (:func:`request_refusal`,
:func:`path_refusal`), never from the category the generator drew it from.
"""
from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import queue
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Callable, Iterable, Sequence

import numpy as np

ROBOT = "sia20d"
NODE_NAME = "pso_ik_stress"
DEFAULT_DOMAIN_ID = 77
REFUSED = "refused"
INTERNAL = "internal error"
# Equality of the node's reported errors with ours (same float64 joints, same FK and errors).
POSITION_EQUAL = 1e-9      # m
ANGLE_EQUAL = 1e-7         # rad
LIMIT_SLACK = 1e-9         # rad: the node's own slack on the joint limits


# =============================================================================== settings


@dataclass(frozen=True)
class NodeSettings:
    """The node parameters the checks depend on, passed to the node explicitly, plus extras."""

    position_tolerance: float = 1e-4        # m
    orientation_tolerance: float = 1e-3     # rad
    quaternion_norm_tolerance: float = 0.05
    max_path_poses: int = 2000
    rng_seed: int = 0
    extra: tuple[str, ...] = ()             # further "name:=value" parameters (solver settings)

    def parameters(self) -> list[str]:
        """``-p name:=value`` arguments for the node."""
        params = [f"position_tolerance:={self.position_tolerance!r}",
                  f"orientation_tolerance:={self.orientation_tolerance!r}",
                  f"quaternion_norm_tolerance:={self.quaternion_norm_tolerance!r}",
                  f"max_path_poses:={self.max_path_poses}", f"rng_seed:={self.rng_seed}",
                  *self.extra]
        return [arg for p in params for arg in ("-p", p)]

    def ros_args(self, name: str = NODE_NAME) -> list[str]:
        return ["-r", f"__node:={name}", *self.parameters()]


# Cheaper solver for the 10 000-request fuzz run: one swarm of 30 generations (plus the local
# solver) instead of up to ten of 100; short Paths so that "too long" is cheap to send.
FUZZ_SETTINGS = NodeSettings(max_path_poses=50,
                             extra=("pso.restarts:=0", "pso.max_generations:=30"))
LOAD_SETTINGS = NodeSettings()       # the node as shipped (default preset)
MEMORY_SETTINGS = NodeSettings()


def _robot():
    from .core import load_robot
    return load_robot(ROBOT)


# =============================================================================== figures


def percentiles_ms(latencies: Sequence[float]) -> tuple[float, float]:
    """(p50, p99) of latencies [s], in ms; NaN when there are none."""
    if not len(latencies):
        return math.nan, math.nan
    p50, p99 = np.percentile(np.asarray(latencies) * 1e3, [50, 99])
    return float(p50), float(p99)


@dataclass
class Tally:
    """Counts and latencies [s] of one category of requests."""

    sent: int = 0
    answered: int = 0
    solved: int = 0
    refused: int = 0
    wrong: int = 0
    lost: int = 0
    latencies: list = field(default_factory=list)

    def add(self, other: "Tally") -> None:
        for name in ("sent", "answered", "solved", "refused", "wrong", "lost"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.latencies += other.latencies

    def row(self, name: str) -> list[str]:
        p50, p99 = percentiles_ms(self.latencies)
        return [name, str(self.sent), str(self.answered), str(self.solved), str(self.refused),
                str(self.wrong), str(self.lost), f"{p50:.2f}", f"{p99:.2f}"]


TALLY_HEADER = ["category", "sent", "answered", "success", "refused", "wrong", "lost",
                "p50 [ms]", "p99 [ms]"]


def tally_rows(tallies: dict[str, Tally], total_name: str = "all") -> list[list[str]]:
    total = Tally()
    for t in tallies.values():
        total.add(t)
    return [tallies[name].row(name) for name in sorted(tallies)] + [total.row(total_name)]


@dataclass
class Report:
    """What one bench measured: key figures, tables, the problems found, pass or fail."""

    title: str
    notes: list[str] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)
    tables: list[tuple[str, list[str], list[list[str]]]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    counts: dict = field(default_factory=dict)   # crashes, lost, wrong, ... (must be 0)
    values: dict = field(default_factory=dict)   # the key figures as numbers, for tests
    node_log: str = ""

    @property
    def failed(self) -> bool:
        """Any failure count; a request sent again (and then answered) is not a failure."""
        return any(v for k, v in self.counts.items() if not k.startswith("sent again"))

    def problem(self, text: str, limit: int = 30) -> None:
        if len(self.problems) < limit:
            self.problems.append(text)
        elif len(self.problems) == limit:
            self.problems.append("... (more problems left out)")

    def text(self) -> str:
        out = [f"== {self.title}", *(f"   {n}" for n in self.notes), ""]
        width = max((len(k) for k, _ in self.figures), default=0)
        out += [f"{k:<{width}}  {v}" for k, v in self.figures]
        for caption, header, rows in self.tables:
            out += ["", caption]
            widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
            for r in [header, *rows]:
                out.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                                     for i, (c, w) in enumerate(zip(r, widths))))
        out += ["", "RESULT: " + ("FAIL " + ", ".join(f"{k}={v}" for k, v in self.counts.items()
                                                      if v) if self.failed else "PASS")]
        if self.problems:
            out += ["", "problems:", *(f"  - {p}" for p in self.problems)]
        return "\n".join(out)

    def markdown(self) -> str:
        out = [f"### {self.title}", "", *(f"- {n}" for n in self.notes), "",
               "| figure | value |", "|---|---|", *(f"| {k} | {v} |" for k, v in self.figures)]
        for caption, header, rows in self.tables:
            out += ["", f"{caption}", "", "| " + " | ".join(header) + " |",
                    "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]
        out += ["", "Result: **" + ("FAIL" if self.failed else "PASS") + "**"]
        if self.problems:
            out += ["", "Problems:", "", *(f"- `{p}`" for p in self.problems)]
        return "\n".join(out) + "\n"


class NodeDied(RuntimeError):
    """The node process exited while being driven."""


# =============================================================================== requests


@dataclass
class IkRequest:
    """One SolveIK request with what the checks need: its category, the target matrix (when the
    target is acceptable) and the refusal the node must give (None: it must not refuse)."""

    category: str
    position: tuple          # (x, y, z) [m]
    orientation: tuple       # (x, y, z, w)
    seed: list               # [rad]
    refusal: str | None = None
    target: np.ndarray | None = None
    ident: int = 0

    def message(self):
        from geometry_msgs.msg import Pose

        from pso_ik_interfaces.srv import SolveIK
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in self.position)
        o = pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in self.orientation)
        return SolveIK.Request(target=pose, seed=[float(v) for v in self.seed])


def quaternion_refusal(xyzw: Sequence[float], norm_tolerance: float) -> str | None:
    """Why the node must refuse this (x, y, z, w) quaternion (None: it must accept it)."""
    with np.errstate(all="ignore"):        # 1e308 components overflow to inf: refused
        norm = float(np.linalg.norm(np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]], dtype=float)))
    if norm < 1e-9:
        return "zero quaternion"
    if abs(norm - 1.0) > norm_tolerance:
        return f"quaternion norm {norm:.6g}"
    return None


def request_refusal(robot, settings: NodeSettings, position, orientation, seed) -> str | None:
    """The documented contract of SolveIK: a non-finite target field, a zero quaternion or one
    further than quaternion_norm_tolerance from unit norm, or a non-empty seed of the wrong
    length, with NaN/inf or outside the joint limits (1e-9 rad slack) is refused."""
    fields = [*position, *orientation]
    if not all(math.isfinite(v) for v in fields):
        return "target: non-finite field"
    reason = quaternion_refusal(orientation, settings.quaternion_norm_tolerance)
    if reason:
        return f"target: {reason}"
    if len(seed):
        q = np.asarray(seed, dtype=float)
        if q.shape != (robot.dof,):
            return f"seed: {len(seed)} values"
        if not np.all(np.isfinite(q)):
            return "seed: non-finite"
        if not np.all((q >= robot.lower - LIMIT_SLACK) & (q <= robot.upper + LIMIT_SLACK)):
            return "seed: outside the limits"
    return None


def target_matrix(position, orientation) -> np.ndarray:
    """(4, 4) transform of an accepted pose: the quaternion normalised."""
    from .core import matrix_from_quaternion
    x, y, z, w = orientation
    matrix = np.eye(4)
    matrix[:3, :3] = matrix_from_quaternion(np.array([w, x, y, z], dtype=float))
    matrix[:3, 3] = position
    return matrix


def _random_unit_quaternion(rng) -> np.ndarray:
    """(x, y, z, w), uniform on the sphere."""
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _xyzw(matrix) -> tuple:
    from .core import quaternion_from_matrix
    w, x, y, z = quaternion_from_matrix(matrix)
    return (float(x), float(y), float(z), float(w))


class Workspace:
    """Targets of known kinds for a robot whose first joint's frame origin (the shoulder) does
    not move: reachable (FK of random joints), beyond its reach, and within max_reach but
    impossible (further from the shoulder than the rest of the chain reaches)."""

    def __init__(self, robot):
        self.robot = robot
        shoulders = robot.frames(np.stack([robot.lower, robot.mid, robot.upper]))[:, 1, :3, 3]
        if not np.allclose(shoulders, shoulders[0], atol=1e-12):
            raise ValueError("Workspace needs a fixed first-joint origin (a[0] = 0)")
        self.shoulder = shoulders[0]
        tool = 0.0 if robot.tool is None else float(np.linalg.norm(robot.tool[:3, 3]))
        self.arm_reach = float(np.sum(np.hypot(robot.d[1:], robot.a[1:]))) + tool
        self.max_reach = robot.max_reach

    def random_q(self, rng) -> np.ndarray:
        return rng.uniform(self.robot.lower, self.robot.upper)

    def reachable(self, rng):
        q = self.random_q(rng)
        return self.robot.fk(q), q

    def beyond_reach(self, rng, low=1.05, high=4.0) -> np.ndarray:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        target = np.eye(4)
        target[:3, :3] = target_matrix((0, 0, 0), _random_unit_quaternion(rng))[:3, :3]
        target[:3, 3] = direction * self.max_reach * rng.uniform(low, high)
        return target

    def impossible(self, rng) -> np.ndarray:
        """Within max_reach of the base origin, beyond the arm's reach from the shoulder."""
        for _ in range(1000):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            p = direction * rng.uniform(0.3, 0.98) * self.max_reach
            if np.linalg.norm(p - self.shoulder) > self.arm_reach * 1.02:
                target = np.eye(4)
                target[:3, :3] = target_matrix((0, 0, 0), _random_unit_quaternion(rng))[:3, :3]
                target[:3, 3] = p
                return target
        raise RuntimeError("no impossible target found")


SUBNORMALS = (5e-324, -5e-324, 1e-310, -2.2e-308)
HUGE = (1e308, -1e308, sys.float_info.max, -sys.float_info.max, 1e200, -1e154)


class RequestFuzzer:
    """Seeded SolveIK requests of every kind: reachable, near and beyond the workspace,
    non-finite fields, quaternions of any norm, seeds of any length and value, and arbitrary
    floats everywhere (NaN, +-inf, +-1e308, subnormals, zero, ordinary values)."""

    CATEGORIES = {            # category -> weight
        "reachable": 0.12, "near_workspace": 0.08, "beyond_reach": 0.08, "huge_position": 0.04,
        "non_finite_target": 0.14, "quaternion_norm": 0.14, "seed": 0.20, "arbitrary": 0.20,
    }

    def __init__(self, robot, settings: NodeSettings, rng: np.random.Generator):
        self.robot, self.settings, self.rng = robot, settings, rng
        self.space = Workspace(robot)
        self.names = list(self.CATEGORIES)
        weights = np.array(list(self.CATEGORIES.values()))
        self.weights = weights / weights.sum()
        self.count = 0

    # -- values
    def any_float(self) -> float:
        """One float from a mixture of the awkward and the ordinary."""
        rng = self.rng
        kind = rng.integers(8)
        if kind == 0:
            return math.nan
        if kind == 1:
            return math.inf if rng.random() < 0.5 else -math.inf
        if kind == 2:
            return float(rng.choice(HUGE))
        if kind == 3:
            return float(rng.choice(SUBNORMALS))
        if kind == 4:
            return 0.0 if rng.random() < 0.5 else -0.0
        if kind == 5:
            return float(rng.uniform(-1.6, 1.6))            # near the workspace [m]
        if kind == 6:
            return float(rng.uniform(-1.0, 1.0))            # quaternion-like
        return float(rng.normal() * 10.0 ** rng.integers(-12, 12))

    def valid_seed(self) -> list:
        rng, robot = self.rng, self.robot
        kind = rng.integers(4)
        if kind == 0:
            return []
        if kind == 1:        # exactly on the limits: inside
            return list(np.where(rng.random(robot.dof) < 0.5, robot.lower, robot.upper))
        return list(rng.uniform(robot.lower, robot.upper))

    def any_seed(self) -> list:
        rng, robot = self.rng, self.robot
        kind = rng.integers(7)
        n = robot.dof
        if kind == 0:                                   # any length 0..20, inside-ish values
            return list(rng.uniform(-1, 1, size=rng.integers(0, 21)))
        if kind == 1:                                   # any length, awkward values
            return [self.any_float() for _ in range(rng.integers(0, 21))]
        q = rng.uniform(robot.lower, robot.upper)
        i = rng.integers(n)
        if kind == 2:
            q[i] = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 3:
            q[i] = rng.choice(HUGE)
        elif kind == 4:                                 # just outside a limit
            q[i] = robot.upper[i] + 1e-6 if rng.random() < 0.5 else robot.lower[i] - 1e-6
        elif kind == 5:                                 # one joint too many or too few
            q = np.append(q, 0.0) if rng.random() < 0.5 else q[:-1]
        else:
            return self.valid_seed()
        return list(q)

    # -- requests
    def request(self) -> IkRequest:
        rng, space = self.rng, self.space
        category = self.names[rng.choice(len(self.names), p=self.weights)]
        seed: list = []
        if category == "reachable":
            target, q = space.reachable(rng)
            position, orientation = target[:3, 3], _xyzw(target)
            kind = rng.integers(3)
            seed = [] if kind == 0 else list(q) if kind == 1 else self.valid_seed()
        elif category == "near_workspace":
            kind = rng.integers(3)
            if kind == 0:
                target = space.impossible(rng)
            elif kind == 1:
                target = space.beyond_reach(rng, 0.95, 1.05)
            else:
                target = np.eye(4)
                target[:3, 3] = rng.choice([0.0, 1e-300, 5e-324]) * rng.normal(size=3) + \
                    rng.choice([0.0, 1.0]) * space.shoulder
            position, orientation = target[:3, 3], _random_unit_quaternion(rng)
            seed = self.valid_seed()
        elif category == "beyond_reach":
            target = space.beyond_reach(rng, 1.01, 1e6)
            position, orientation = target[:3, 3], _xyzw(target)
            seed = self.valid_seed()
        elif category == "huge_position":
            position = [rng.choice(HUGE) if rng.random() < 0.6 else self.any_float()
                        for _ in range(3)]
            position = [v if math.isfinite(v) else 1e308 for v in position]
            orientation = _random_unit_quaternion(rng)
            seed = self.valid_seed()
        elif category == "non_finite_target":
            target, _ = space.reachable(rng)
            values = [*target[:3, 3], *_xyzw(target)]
            for i in rng.choice(7, size=rng.integers(1, 4), replace=False):
                values[i] = float(rng.choice([math.nan, math.inf, -math.inf]))
            position, orientation = values[:3], values[3:]
            seed = self.any_seed()
        elif category == "quaternion_norm":
            target, _ = space.reachable(rng)
            position = target[:3, 3]
            scale = float(rng.choice([0.0, -0.0, 5e-324, 1e-300, 1e-10, 1e-5, 0.5, 0.9, 0.949,
                                      0.951, 0.99, 1.0, 1.01, 1.049, 1.051, 1.5, 2.0, 1e10,
                                      1e154, 1e200, 1e308]))
            orientation = tuple(scale * v for v in _xyzw(target))
            seed = self.valid_seed()
        elif category == "seed":
            target, _ = space.reachable(rng)
            position, orientation = target[:3, 3], _xyzw(target)
            seed = self.any_seed()
        else:                                           # arbitrary
            position = [self.any_float() for _ in range(3)]
            orientation = [self.any_float() for _ in range(4)]
            seed = self.any_seed() if rng.random() < 0.7 else []
            if rng.random() < 0.5:                      # awkward but finite everywhere
                position = [v if math.isfinite(v) else 1e308 for v in position]
                orientation = [v if math.isfinite(v) else 0.0 for v in orientation]
        return self.make(category, position, orientation, seed)

    def make(self, category, position, orientation, seed) -> IkRequest:
        position = tuple(float(v) for v in position)
        orientation = tuple(float(v) for v in orientation)
        seed = [float(v) for v in seed]
        refusal = request_refusal(self.robot, self.settings, position, orientation, seed)
        target = None if refusal else target_matrix(position, orientation)
        self.count += 1
        return IkRequest(category, position, orientation, seed, refusal, target, self.count)


def _same(reported: float, ours: float, tolerance: float) -> bool:
    if math.isfinite(reported) and math.isfinite(ours):
        return abs(reported - ours) <= tolerance * max(1.0, abs(ours))
    return (math.isnan(reported) and math.isnan(ours)) or reported == ours


def check_response(robot, settings: NodeSettings, request: IkRequest, response) -> list[str]:
    """Everything wrong with one SolveIK answer (empty list: a right answer).

    A **wrong answer** is a response that breaks any of:

    1. ``success`` true => ``solution.name`` is the robot's joint names, ``solution.position``
       has dof finite values inside the joint limits (1e-9 rad slack), the position and
       orientation errors of those joints by our own forward kinematics to *this request's*
       target are within the node's ``position_tolerance`` [m] and ``orientation_tolerance``
       [rad], and the reported ``position_error`` / ``orientation_error`` equal ours (1e-9 m,
       1e-7 rad).
    2. ``success`` false => a non-empty ``message``.
    3. A request with a non-finite target field, a zero or non-unit quaternion or a bad seed
       (:func:`request_refusal`) => ``success`` false and a message starting with "refused"
       that names the field ("target" or "seed").
    4. Any other request is not refused and not answered "internal error ..." (a caught
       exception is a bug, even though the node survives it).
    5. A solution, when present, is dof finite values inside the limits, named as the robot's
       joints; when the request was not refused, the reported errors equal ours (non-finite
       ones included: a target 1e308 m away has an infinite error), and an unsuccessful answer's
       joints do not in fact meet both tolerances; ``solve_time`` is finite and >= 0.
    """
    problems = []
    message = response.message
    names = list(response.solution.name)
    q = np.array(response.solution.position, dtype=float)
    if not response.success and not message:
        problems.append("success=false with an empty message")
    if request.refusal:
        if response.success:
            problems.append(f"success=true for a request that must be refused ({request.refusal})")
        if not message.startswith(REFUSED):
            problems.append(f"not refused ({request.refusal}): {message[:120]!r}")
        elif request.refusal.split(":")[0] not in message:
            problems.append(f"refusal does not name '{request.refusal.split(':')[0]}': "
                            f"{message[:120]!r}")
    else:
        if message.startswith(REFUSED) or message.startswith(INTERNAL):
            problems.append(f"valid request answered {message[:160]!r}")
    if len(q) or response.success:
        if names != list(robot.joint_names):
            problems.append(f"solution names {names}")
        if q.shape != (robot.dof,):
            problems.append(f"solution has {len(q)} values")
        elif not np.all(np.isfinite(q)):
            problems.append(f"solution not finite: {q.tolist()}")
        elif not robot.within_limits(q, LIMIT_SLACK):
            problems.append(f"solution outside the limits: {q.tolist()}")
        elif request.target is not None:
            from .core import pose_errors
            with np.errstate(all="ignore"):    # a target 1e308 m away: an infinite error
                position, angle = (float(v) for v in pose_errors(request.target, robot.fk(q)))
            within = (position <= settings.position_tolerance
                      and angle <= settings.orientation_tolerance)
            if response.success and not within:
                problems.append(f"success=true but FK errors {position:.3g} m, {angle:.3g} rad")
            if not response.success and within:
                problems.append(f"success=false but FK errors {position:.3g} m, {angle:.3g} rad "
                                "are within tolerance")
            if not _same(response.position_error, position, POSITION_EQUAL):
                problems.append(f"position_error {response.position_error!r} != FK {position!r}")
            if not _same(response.orientation_error, angle, ANGLE_EQUAL):
                problems.append(f"orientation_error {response.orientation_error!r} != FK "
                                f"{angle!r}")
    if not request.refusal and not (math.isfinite(response.solve_time)
                                    and response.solve_time >= 0):
        problems.append(f"solve_time {response.solve_time!r}")
    return problems


# =============================================================================== paths


@dataclass
class PathCase:
    """One Path with what the checks need: its category, the targets (when acceptable), and the
    refusal the node must give (None: it must solve it)."""

    category: str
    msg: object
    targets: np.ndarray | None
    refusal: str | None
    unreachable_index: int | None = None   # a pose known to be out of reach
    ident: int = 0


def path_refusal(robot, settings: NodeSettings, msg) -> str | None:
    """The documented contract of ~/path: a header frame other than "" or the base frame, no
    poses, more than max_path_poses, any pose refused as a SolveIK target would be, or a pose
    frame other than "", the Path's or the base frame => refused."""
    frame = msg.header.frame_id
    if frame not in ("", robot.base_frame):
        return "frame"
    if not msg.poses:
        return "empty"
    if len(msg.poses) > settings.max_path_poses:
        return "too long"
    for p in msg.poses:
        o, x = p.pose.orientation, p.pose.position
        xyzw = (o.x, o.y, o.z, o.w)
        if not all(math.isfinite(v) for v in (x.x, x.y, x.z, *xyzw)):
            return "non-finite pose"
        if quaternion_refusal(xyzw, settings.quaternion_norm_tolerance):
            return "quaternion"
    for p in msg.poses:
        if p.header.frame_id not in ("", frame, robot.base_frame):
            return "pose frame"
    return None


WRONG_FRAMES = ("world", "map", "/base_link", "base_link ", "BASE_LINK", "tool0", "base_link\n",
                "базовый", "x" * 500)
INT32 = (-2 ** 31, 2 ** 31 - 1)


class PathFuzzer:
    """Seeded Paths: malformed ones of every kind (empty, NaN/inf poses, zero and non-unit
    quaternions, wrong frames, per-pose frame mismatches, longer than max_path_poses, valid poses
    with one invalid among them, weird stamps on top) and valid ones (small, near the home
    pose, with weird stamps, or with one pose out of reach)."""

    MALFORMED = ("empty", "non_finite_pose", "zero_quaternion", "non_unit_quaternion",
                 "wrong_frame", "pose_frame_mismatch", "too_long", "mixed")
    VALID = ("valid", "valid_weird_stamps", "unreachable_pose")

    def __init__(self, robot, settings: NodeSettings, rng: np.random.Generator):
        self.robot, self.settings, self.rng = robot, settings, rng
        self.space = Workspace(robot)
        self.count = 0

    def _targets(self, n: int) -> np.ndarray:
        """n poses on a small line near a random pose close to home."""
        from .core import line_path
        rng, robot = self.rng, self.robot
        q = np.clip(robot.home + rng.normal(scale=0.2, size=robot.dof), robot.lower, robot.upper)
        if n == 1:
            return robot.fk(q)[None]
        return line_path(robot.fk(q), direction=rng.normal(size=3),
                         length=float(rng.uniform(0.005, 0.05)), points=n)

    def _stamps(self, msg, weird: bool) -> None:
        from builtin_interfaces.msg import Time
        rng, n = self.rng, len(msg.poses)
        kind = rng.integers(6) if weird else 0
        if kind == 0:
            return                                           # all zero
        if kind == 1:                                        # strictly increasing, 1 ns apart
            stamps = [(1000, i) for i in range(n)]
        elif kind == 2:                                      # decreasing
            stamps = [(10 * (n - i), 0) for i in range(n)]
        elif kind == 3:                                      # int32 extremes, increasing
            sec = np.linspace(INT32[0], INT32[1], n).astype(np.int64) if n > 1 else [INT32[1]]
            stamps = [(int(s), 999_999_999) for s in sec]
        elif kind == 4:                                      # nanosec beyond one second
            stamps = [(int(i), 2 ** 32 - 1) for i in range(n)]
        else:                                                # random, repeated
            stamps = [(int(rng.integers(*INT32)), int(rng.integers(0, 2 ** 32))) for _ in range(n)]
        for p, (sec, nsec) in zip(msg.poses, stamps):
            p.header.stamp = Time(sec=int(np.clip(sec, *INT32)), nanosec=int(nsec))
        msg.header.stamp = Time(sec=int(rng.integers(*INT32)),
                                nanosec=int(rng.integers(0, 10 ** 9)))

    def _bad_pose(self, msg, i: int, kind: str) -> None:
        rng = self.rng
        pose = msg.poses[i].pose
        if kind == "non_finite_pose":
            value = float(rng.choice([math.nan, math.inf, -math.inf]))
            part, name = ["position", "orientation"][rng.integers(2)], "xyzw"[rng.integers(4)]
            if part == "position" and name == "w":
                name = "x"
            setattr(getattr(pose, part), name, value)
        else:
            o = pose.orientation
            scale = 0.0 if kind == "zero_quaternion" else \
                float(rng.choice([0.5, 0.9, 1.1, 2.0, 1e10, 1e308, 1e-300]))
            o.x, o.y, o.z, o.w = scale * o.x, scale * o.y, scale * o.z, scale * o.w

    def path(self, malformed: bool) -> PathCase:
        from .conversions import path_message
        rng, robot, limit = self.rng, self.robot, self.settings.max_path_poses
        names = self.MALFORMED if malformed else self.VALID
        category = names[rng.integers(len(names))]
        frame = robot.base_frame if rng.random() < 0.5 else ""
        n = int(rng.integers(1, min(20, limit) + 1))
        unreachable = None
        if category == "empty":
            msg = path_message(np.zeros((0, 4, 4)), frame)
        elif category == "too_long":
            n = int(rng.integers(limit + 1, 3 * limit + 1))
            msg = path_message(self._targets(n), frame)
        else:
            targets = self._targets(n)
            if category == "unreachable_pose":
                unreachable = int(rng.integers(n))
                targets[unreachable] = self.space.beyond_reach(rng, 1.1, 2.0)
            msg = path_message(targets, frame)
            if category == "wrong_frame":
                msg.header.frame_id = str(rng.choice(WRONG_FRAMES))
                for p in msg.poses:
                    p.header.frame_id = msg.header.frame_id if rng.random() < 0.5 else ""
            elif category == "pose_frame_mismatch":
                bad = [f for f in WRONG_FRAMES if f not in ("", frame, robot.base_frame)]
                msg.poses[rng.integers(n)].header.frame_id = str(rng.choice(bad))
            elif category in ("non_finite_pose", "zero_quaternion", "non_unit_quaternion"):
                self._bad_pose(msg, int(rng.integers(n)), category)
            elif category == "mixed":             # mostly valid, one or more invalid, anywhere
                for i in rng.choice(n, size=int(rng.integers(1, min(n, 3) + 1)), replace=False):
                    self._bad_pose(msg, int(i), str(rng.choice(["non_finite_pose",
                                                                "zero_quaternion",
                                                                "non_unit_quaternion"])))
            elif category == "valid":
                for p in msg.poses:               # pose frames may be empty or the base frame
                    p.header.frame_id = str(rng.choice(["", robot.base_frame]))
        self._stamps(msg, weird=category == "valid_weird_stamps" or rng.random() < 0.3)
        refusal = path_refusal(robot, self.settings, msg)
        targets = None
        if refusal is None:
            targets = np.array([target_matrix(
                (p.pose.position.x, p.pose.position.y, p.pose.position.z),
                (p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                 p.pose.orientation.w)) for p in msg.poses])
        self.count += 1
        return PathCase(category, msg, targets, refusal, unreachable, self.count)


def _seconds(duration) -> float:
    return duration.sec + duration.nanosec * 1e-9


def check_path(robot, settings: NodeSettings, case: PathCase, status, trajectory) -> list[str]:
    """Everything wrong with the node's answer to one Path (empty list: right).

    The node must send exactly one PathStatus per Path (checked by the driver) with
    ``poses`` = the Path's length, and:

    - a malformed Path (:func:`path_refusal`) => a message starting with "refused",
      ``published`` false, ``solved`` 0, ``fraction`` 0, and never a JointTrajectory;
    - any other Path => not refused, no "internal error"; ``fraction`` = solved / poses;
      published => ``solved`` = poses, ``first_failed_index`` -1 and exactly one
      JointTrajectory with the robot's joint names and one point per pose, finite, inside the
      limits, each within tolerance of its pose by our FK, with finite, non-decreasing
      ``time_from_start``; not published => ``first_failed_index`` = ``solved`` (the node
      stops at its first miss), no trajectory, and a pose known to be out of reach is never
      counted as solved.
    """
    problems = []
    n = len(case.msg.poses)
    if status.poses != n:
        problems.append(f"status.poses {status.poses} != {n}")
    if case.refusal:
        if not status.message.startswith(REFUSED):
            problems.append(f"malformed ({case.refusal}) not refused: {status.message[:160]!r}")
        if status.published or status.solved or status.fraction:
            problems.append(f"malformed: published={status.published} solved={status.solved} "
                            f"fraction={status.fraction}")
        if trajectory is not None:
            problems.append("malformed Path got a JointTrajectory")
        return problems
    if status.message.startswith(REFUSED) or status.message.startswith(INTERNAL):
        problems.append(f"valid Path answered {status.message[:200]!r}")
    if not math.isclose(status.fraction, status.solved / n if n else 0.0, abs_tol=1e-12):
        problems.append(f"fraction {status.fraction} != {status.solved}/{n}")
    if case.unreachable_index is not None and status.solved > case.unreachable_index:
        problems.append(f"pose {case.unreachable_index} is out of reach but {status.solved} "
                        "poses were solved")
    if not status.published:
        if trajectory is not None:
            problems.append("published=false but a JointTrajectory arrived")
        if status.first_failed_index != status.solved:
            problems.append(f"first_failed_index {status.first_failed_index} != solved "
                            f"{status.solved}")
        return problems
    if status.solved != n or status.first_failed_index != -1:
        problems.append(f"published with solved={status.solved}/{n}, first_failed_index="
                        f"{status.first_failed_index} (allow_partial_path is false)")
    if trajectory is None:
        problems.append("published=true but no JointTrajectory arrived")
        return problems
    problems += check_trajectory(robot, settings, trajectory, case.targets)
    return problems


def check_trajectory(robot, settings: NodeSettings, trajectory, targets) -> list[str]:
    """Joint names, one finite point inside the limits per target, each within tolerance of
    its target by our FK, time_from_start finite and non-decreasing."""
    from .core import pose_errors
    if list(trajectory.joint_names) != list(robot.joint_names):
        return [f"trajectory joint names {list(trajectory.joint_names)}"]
    if len(trajectory.points) != len(targets):
        return [f"trajectory has {len(trajectory.points)} points for {len(targets)} poses"]
    q = np.array([p.positions for p in trajectory.points], dtype=float)
    if q.shape != (len(targets), robot.dof) or not np.all(np.isfinite(q)):
        return ["trajectory positions not finite or of the wrong size"]
    problems = []
    if not np.all(robot.within_limits(q, LIMIT_SLACK)):
        problems.append("trajectory point outside the joint limits")
    errors = np.array([pose_errors(t, p) for t, p in zip(targets, robot.fk(q))], dtype=float)
    position, angle = errors[:, 0], errors[:, 1]
    bad = np.flatnonzero((position > settings.position_tolerance)
                         | (angle > settings.orientation_tolerance))
    if bad.size:
        i = int(bad[0])
        problems.append(f"trajectory point {i} misses its pose by {position[i]:.3g} m, "
                        f"{angle[i]:.3g} rad")
    times = np.array([_seconds(p.time_from_start) for p in trajectory.points])
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0) or np.any(times < 0):
        first = [(p.time_from_start.sec, p.time_from_start.nanosec)
                 for p in trajectory.points[:4]]
        problems.append(f"time_from_start not finite, >= 0 and non-decreasing: (sec, nanosec) "
                        f"{first} ...")
    return problems


# =============================================================================== the driver


class NodeLink:
    """Client side of one pso_ik node in this process: service client, Path publisher, and
    the statuses and trajectories received (in arrival order)."""

    def __init__(self, node, namespace: str):
        from nav_msgs.msg import Path
        from trajectory_msgs.msg import JointTrajectory

        from pso_ik_interfaces.msg import PathStatus
        from pso_ik_interfaces.srv import SolveIK
        self.node, self.namespace = node, namespace
        self.client = node.create_client(SolveIK, f"{namespace}/solve_ik")
        self.path_pub = node.create_publisher(Path, f"{namespace}/path", 10)
        self.statuses: list = []
        self.trajectories: list = []
        self._subs = [
            node.create_subscription(PathStatus, f"{namespace}/path_status",
                                     lambda m: self.statuses.append((time.monotonic(), m)), 10),
            node.create_subscription(JointTrajectory, f"{namespace}/joint_trajectory",
                                     lambda m: self.trajectories.append((time.monotonic(), m)),
                                     10)]

    def spin(self, timeout: float = 0.005) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=timeout)

    def wait_ready(self, timeout: float = 30.0, alive: Callable[[], bool] = lambda: True) -> bool:
        deadline = time.monotonic() + timeout
        status_topic = f"{self.namespace}/path_status"
        while time.monotonic() < deadline and alive():
            if (self.client.service_is_ready() and self.path_pub.get_subscription_count() > 0
                    and self.node.count_publishers(status_topic) > 0):
                return self.warm_up(deadline - time.monotonic())
            self.spin(0.05)
        return False

    def warm_up(self, timeout: float = 30.0) -> bool:
        """One refused request answered before any counted one (see
        :func:`pso_ik_ros.launching.answered_once`): none is lost to discovery."""
        from .launching import answered_once, refused_solve_request
        return answered_once(self.client, refused_solve_request, lambda: self.spin(0.02),
                             timeout)

    def destroy(self) -> None:
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self.node.destroy_publisher(self.path_pub)
        self.node.destroy_client(self.client)


RETRY_AFTER = 10.0     # [s] a request unanswered this long is sent once more, as a client would


def pump_requests(link: NodeLink, requests: Iterable[IkRequest], on_answer, on_lost, *,
                  window: int = 4, timeout: float = 60.0, alive=lambda: True, step=None,
                  step_done=lambda: True, on_retry=lambda request: None,
                  retry_after: float = RETRY_AFTER) -> None:
    """Send requests keeping at most ``window`` outstanding; on_answer(request, response,
    latency [s], sent) for each answer, on_lost(request) for one not answered within
    ``timeout`` [s]. A request unanswered after ``retry_after`` [s] is sent once more
    (on_retry(request)): a response that DDS loses now and then on loopback is not a node
    failure, while a node that never answers still shows as lost. ``step()`` runs every loop
    (Path traffic); the pump ends when the requests are all answered or lost and
    ``step_done()``. Raises NodeDied."""
    it = iter(requests)
    outstanding: dict = {}
    retried: set = set()
    exhausted = False
    while True:
        while not exhausted and len(outstanding) < window:
            request = next(it, None)
            if request is None:
                exhausted = True
                break
            outstanding[link.client.call_async(request.message())] = (request, time.monotonic())
        if exhausted and not outstanding and step_done():
            return
        link.spin()
        now = time.monotonic()
        for future in [f for f in outstanding if f.done()]:
            request, sent = outstanding.pop(future)
            on_answer(request, future.result(), now - sent, sent)
        for future in [f for f, (r, sent) in outstanding.items()
                       if now - sent > retry_after and id(r) not in retried]:
            request, sent = outstanding.pop(future)
            link.client.remove_pending_request(future)
            retried.add(id(request))
            on_retry(request)
            outstanding[link.client.call_async(request.message())] = (request, sent)
        for future in [f for f, (_, sent) in outstanding.items() if now - sent > timeout]:
            request, _ = outstanding.pop(future)
            link.client.remove_pending_request(future)
            on_lost(request)
        if step is not None:
            step()
        if not alive():
            raise NodeDied("the node process exited")


class PathTraffic:
    """Sends Path cases one at a time, interleaved with service traffic, and checks the one
    PathStatus (and the JointTrajectory, if published) of each."""

    def __init__(self, link: NodeLink, robot, settings, cases: list[PathCase], report: Report,
                 tallies: dict, pace: Callable[[int], bool] = lambda i: True,
                 timeout: float = 60.0):
        self.link, self.robot, self.settings, self.cases = link, robot, settings, cases
        self.report, self.tallies, self.pace, self.timeout = report, tallies, pace, timeout
        self.next = 0
        self.pending = None            # (case, sent)
        self.awaiting = None           # (case, status, sent, arrival): needs its trajectory
        self.n_status = len(link.statuses)
        self.n_traj = len(link.trajectories)
        self.stray: list = []          # trajectories nobody asked for
        self.lost = self.wrong = self.unexpected_status = 0

    def done(self) -> bool:
        return self.next >= len(self.cases) and self.pending is None and self.awaiting is None

    def _tally(self, case) -> Tally:
        return self.tallies.setdefault(case.category, Tally())

    def _finish(self, case, status, trajectory, sent, arrival) -> None:
        tally = self._tally(case)
        tally.answered += 1
        tally.latencies.append(arrival - sent)
        tally.solved += bool(status.published)
        tally.refused += status.message.startswith(REFUSED)
        problems = check_path(self.robot, self.settings, case, status, trajectory)
        if problems:
            tally.wrong += 1
            self.wrong += 1
            self.report.problem(f"path #{case.ident} ({case.category}, {len(case.msg.poses)} "
                                f"poses, frame {case.msg.header.frame_id[:40]!r}): "
                                f"{'; '.join(problems)}; status: {status.message[:200]!r}")

    def step(self) -> None:
        link, now = self.link, time.monotonic()
        new_traj = link.trajectories[self.n_traj:]
        self.n_traj = len(link.trajectories)
        self.stray += new_traj
        if self.awaiting is not None:
            case, status, sent, arrival = self.awaiting
            if self.stray:
                self.awaiting = None
                self._finish(case, status, self.stray.pop(0)[1], sent, arrival)
            elif now - arrival > self.timeout:
                self.awaiting = None
                self._finish(case, status, None, sent, arrival)
        for arrival, status in link.statuses[self.n_status:]:
            self.n_status += 1
            if self.pending is None:
                self.unexpected_status += 1
                self.report.problem(f"a PathStatus for no Path: {status.message[:200]!r}")
                continue
            case, sent = self.pending
            self.pending = None
            if status.published:
                if self.stray:
                    self._finish(case, status, self.stray.pop(0)[1], sent, arrival)
                else:
                    self.awaiting = (case, status, sent, arrival)
            else:
                self._finish(case, status, None, sent, arrival)
        if self.pending is not None and now - self.pending[1] > self.timeout:
            case, _ = self.pending
            self.pending = None
            self.lost += 1
            self._tally(case).lost += 1
            self.report.problem(f"path #{case.ident} ({case.category}): no PathStatus within "
                                f"{self.timeout:g} s")
        if (self.pending is None and self.awaiting is None and self.next < len(self.cases)
                and self.pace(self.next)):
            case = self.cases[self.next]
            self.next += 1
            self._tally(case).sent += 1
            link.path_pub.publish(case.msg)
            self.pending = (case, time.monotonic())

    def drain(self, seconds: float = 1.0) -> None:
        """Wait a little for late messages; every trajectory left over is a wrong answer."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.link.spin(0.02)
        self.step()
        self.stray += self.link.trajectories[self.n_traj:]
        self.n_traj = len(self.link.trajectories)
        for _, trajectory in self.stray:
            self.wrong += 1
            self.report.problem(f"a JointTrajectory ({len(trajectory.points)} points) that no "
                                "published PathStatus accounts for")
        self.stray = []


class RequestChecker:
    """on_answer / on_lost for pump_requests: tallies per category, checks every answer."""

    def __init__(self, robot, settings, report: Report | None, tallies: dict | None = None):
        self.robot, self.settings, self.report = robot, settings, report
        self.tallies = tallies if tallies is not None else {}
        self.wrong = self.lost = self.retried = 0
        self.records: list = []      # (sent, latency, category)
        self.problems: list = []

    def _tally(self, request) -> Tally:
        return self.tallies.setdefault(request.category, Tally())

    def sent(self, requests: Iterable[IkRequest]):
        for request in requests:
            self._tally(request).sent += 1
            yield request

    def on_answer(self, request, response, latency, sent) -> None:
        tally = self._tally(request)
        tally.answered += 1
        tally.latencies.append(latency)
        tally.solved += bool(response.success)
        tally.refused += response.message.startswith(REFUSED)
        self.records.append((sent, latency, request.category))
        problems = check_response(self.robot, self.settings, request, response)
        if problems:
            tally.wrong += 1
            self.wrong += 1
            self._problem(f"request #{request.ident} ({request.category}) position="
                          f"{request.position} orientation={request.orientation} "
                          f"seed={request.seed}: {'; '.join(problems)}")

    def on_retry(self, request) -> None:
        self.retried += 1
        if self.report is not None:
            self.report.counts["sent again (no answer in 10 s)"] = self.retried

    def on_lost(self, request) -> None:
        self._tally(request).lost += 1
        self.lost += 1
        self._problem(f"request #{request.ident} ({request.category}) lost: no answer "
                      f"position={request.position} orientation={request.orientation} "
                      f"seed={request.seed}")

    def _problem(self, text):
        if self.report is not None:
            self.report.problem(text)
        elif len(self.problems) < 30:
            self.problems.append(text)


def solve_home(link: NodeLink, robot, timeout: float = 30.0):
    """SolveIK of the home pose from the home seed (the node's last solution is then home);
    the response, or None without an answer within ``timeout`` [s]."""
    from .conversions import matrix_to_pose
    from pso_ik_interfaces.srv import SolveIK
    future = link.client.call_async(SolveIK.Request(target=matrix_to_pose(robot.fk(robot.home)),
                                                    seed=[float(v) for v in robot.home]))
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        link.spin(0.02)
    if not future.done():
        link.client.remove_pending_request(future)
        return None
    return future.result()


def final_check(link: NodeLink, process, robot, settings, report: Report) -> None:
    """The node process is alive and solves its home pose (from the home seed) correctly."""
    alive = process.process.poll() is None
    answer = "node process exited"
    if alive:
        target = robot.fk(robot.home)
        response = solve_home(link, robot)
        if response is None:
            answer = "no answer within 30 s"
        else:
            request = IkRequest("final", tuple(target[:3, 3]), _xyzw(target),
                                list(robot.home), None, target)
            problems = check_response(robot, settings, request, response)
            answer = "solved, checked by FK" if response.success and not problems else \
                f"{response.message!r} {problems}"
    ok = alive and answer == "solved, checked by FK"
    report.figures.append(("node process alive at the end", "yes" if alive else "NO"))
    report.figures.append(("final valid solve (home pose)", answer))
    report.counts["crashes"] = report.counts.get("crashes", 0) + (0 if ok else 1)


# =============================================================================== fuzz


def run_fuzz(node, namespace: str, process, settings: NodeSettings = FUZZ_SETTINGS, *,
             requests: int = 10_000, paths: int = 500, seed: int = 0, window: int = 4,
             progress=None) -> Report:
    """``requests`` fuzzed SolveIK requests and ``paths`` malformed Paths (plus one valid Path
    per ten malformed ones), interleaved, on a node already started with ``settings``."""
    robot = _robot()
    rng = np.random.default_rng(seed)
    req_rng, path_rng = rng.spawn(2)
    fuzzer = RequestFuzzer(robot, settings, req_rng)
    pather = PathFuzzer(robot, settings, path_rng)
    cases = []
    for i in range(paths + paths // 10):
        cases.append(pather.path(malformed=(i % 11 != 10)))
    report = Report(f"FUZZ: {requests} SolveIK requests, {len(cases)} Paths "
                    f"({sum(c.refusal is not None for c in cases)} malformed), seed {seed}")
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (cheaper solver "
                     "for a bounded run: one swarm of at most 30 generations per request)",
                     f"client: one rclpy node, at most {window} requests and one Path "
                     "outstanding; requests and Paths interleaved; loopback DDS"]
    checker = RequestChecker(robot, settings, report)
    path_tallies: dict = {}
    sent = [0]
    node_link = NodeLink(node, namespace)
    node_link.wait_ready(60.0)                 # this client's own discovery, warmed up
    # Paths go out at the pace of the requests, so both end together.
    traffic = PathTraffic(node_link, robot, settings, cases, report, path_tallies,
                          pace=lambda i: i / max(1, len(cases)) <= sent[0] / max(1, requests))

    def generated():
        for i in range(requests):
            sent[0] = i + 1
            if progress and (i + 1) % max(1, requests // 10) == 0:
                progress(f"fuzz: {i + 1}/{requests} requests, {traffic.next}/{len(cases)} paths")
            yield fuzzer.request()

    start = time.monotonic()
    died = False
    try:
        pump_requests(node_link, checker.sent(generated()), checker.on_answer, checker.on_lost,
                      on_retry=checker.on_retry,
                      window=window, alive=lambda: process.process.poll() is None,
                      step=traffic.step, step_done=traffic.done)
        traffic.drain()
    except NodeDied:
        died = True
    elapsed = time.monotonic() - start
    final_check(node_link, process, robot, settings, report)
    if died:
        report.counts["crashes"] = max(1, report.counts.get("crashes", 0))
    answered = sum(t.answered for t in checker.tallies.values())
    p50, p99 = percentiles_ms([x for t in checker.tallies.values() for x in t.latencies])
    n_status = sum(t.answered for t in path_tallies.values())
    n_malformed = sum(c.refusal is not None for c in cases[:traffic.next])
    report.values.update(sent=sum(t.sent for t in checker.tallies.values()), answered=answered,
                         paths_sent=traffic.next, malformed_sent=n_malformed,
                         statuses=n_status, p50_ms=p50, p99_ms=p99,
                         categories=sorted(checker.tallies),
                         path_categories=sorted(path_tallies))
    report.figures[0:0] = [
        ("requests sent", str(sum(t.sent for t in checker.tallies.values()))),
        ("responses received", str(answered)),
        ("node crashes", str(report.counts.get("crashes", 0))),
        ("wrong answers (requests)", str(checker.wrong)),
        ("lost responses (no answer in 60 s)", str(checker.lost)),
        ("latency p50 / p99 (all requests)", f"{p50:.2f} / {p99:.2f} ms"),
        ("Paths sent (malformed)", f"{traffic.next} ({n_malformed})"),
        ("PathStatus received (one per Path)", str(n_status)),
        ("wrong answers (Paths)", str(traffic.wrong + traffic.unexpected_status)),
        ("lost PathStatus", str(traffic.lost)),
        ("wall time", f"{elapsed:.1f} s"),
    ]
    report.counts.update(wrong=checker.wrong + traffic.wrong + traffic.unexpected_status,
                         lost=checker.lost + traffic.lost,
                         unsent=requests - answered - checker.lost
                         + len(cases) - n_status - traffic.lost)
    report.tables.append(("SolveIK requests by category (latency: send to answer at the "
                          "client, including the wait behind the other outstanding requests)",
                          TALLY_HEADER, tally_rows(checker.tallies)))
    report.tables.append(("Paths by category ('success' = published; latency: publish to "
                          "PathStatus)", TALLY_HEADER, tally_rows(path_tallies)))
    node_link.destroy()
    return report


# =============================================================================== load


@dataclass
class LoadJob:
    """What one client process does (picklable for multiprocessing's spawn)."""

    index: int
    namespace: str
    requests: int
    seed: int
    window: int
    timeout: float
    settings: NodeSettings
    domain_id: str | None


def load_requests(robot, settings, rng, n: int, client: int) -> list[IkRequest]:
    """Mixed targets: 60 % reachable (FK of random joints), 20 % beyond reach, 20 % within
    reach of the base but impossible; every request carries (client, index) in its ident."""
    space = Workspace(robot)
    fuzzer = RequestFuzzer(robot, settings, rng)
    out = []
    for i in range(n):
        u = rng.random()
        if u < 0.6:
            target, _ = space.reachable(rng)
            category = "reachable"
        elif u < 0.8:
            target, category = space.beyond_reach(rng, 1.05, 3.0), "beyond_reach"
        else:
            target, category = space.impossible(rng), "impossible"
        request = fuzzer.make(category, target[:3, 3], _xyzw(target), [])
        request.ident = client * 1_000_000 + i
        out.append(request)
    return out


def _load_client(job: LoadJob, ready, go, results) -> None:
    """One client process: its own rclpy context and node; reports a dict on ``results``."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if job.domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = job.domain_id
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    out = {"index": job.index, "error": None}
    try:
        node = rclpy.create_node(f"pso_ik_stress_client_{job.index}", context=context)
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        link = NodeLink(node, job.namespace)
        link.spin = lambda timeout=0.005: executor.spin_once(timeout_sec=timeout)
        deadline = time.monotonic() + 30
        while not link.client.service_is_ready() and time.monotonic() < deadline:
            link.spin(0.05)
        link.warm_up(max(1.0, deadline - time.monotonic()))
        ready.put(job.index)
        if not go.wait(120):
            raise RuntimeError("no start signal")
        robot = _robot()
        requests = load_requests(robot, job.settings, np.random.default_rng(job.seed),
                                 job.requests, job.index)
        checker = RequestChecker(robot, job.settings, None)
        start = time.monotonic()
        pump_requests(link, checker.sent(requests), checker.on_answer, checker.on_lost,
                      on_retry=checker.on_retry,
                      window=job.window, timeout=job.timeout)
        out.update(tallies=checker.tallies, records=checker.records, wrong=checker.wrong,
                   lost=checker.lost, retried=checker.retried, problems=checker.problems, start=start,
                   end=time.monotonic())
        executor.shutdown()
        node.destroy_node()
    except Exception as exc:  # reported by the coordinator
        import traceback
        out["error"] = f"{exc}\n{traceback.format_exc()}"
    finally:
        rclpy.try_shutdown(context=context)
        results.put(out)


def _load_phase(link: NodeLink, process, settings, *, clients, requests, seed, window, timeout,
                path_case=None, report=None, progress=None):
    """Run ``clients`` client processes once; with ``path_case``, publish that Path right
    before they start and follow it. Returns (tallies, records, wrong, lost, path_info)."""
    ctx = multiprocessing.get_context("spawn")
    ready, results, go = ctx.Queue(), ctx.Queue(), ctx.Event()
    jobs = [LoadJob(i, link.namespace, requests, seed * 1000 + i, window, timeout, settings,
                    os.environ.get("ROS_DOMAIN_ID")) for i in range(clients)]
    procs = [ctx.Process(target=_load_client, args=(job, ready, go, results), daemon=True)
             for job in jobs]
    for p in procs:
        p.start()
    deadline = time.monotonic() + 120
    n_ready = 0
    while n_ready < clients and time.monotonic() < deadline:
        try:
            ready.get(timeout=0.1)
            n_ready += 1
        except queue.Empty:
            if not all(p.is_alive() for p in procs):
                break
    path_info = None
    n_status, n_traj = len(link.statuses), len(link.trajectories)
    if path_case is not None:
        # A Path starts from the node's last solution: make it the home pose, where the long
        # Path starts, so that its outcome does not depend on the clients' last request.
        if solve_home(link, _robot()) is None:
            report.problem("no answer to the home solve before the long Path")
        link.path_pub.publish(path_case.msg)
        path_info = {"sent": time.monotonic()}
        deadline = time.monotonic() + 0.3   # the node takes the Path (and its seed) first
        while time.monotonic() < deadline:
            link.spin(0.01)
    go.set()
    outs = []
    overall = time.monotonic() + timeout + requests * clients * 2.0
    while len(outs) < clients and time.monotonic() < overall:
        link.spin(0.01)
        try:
            outs.append(results.get_nowait())
        except queue.Empty:
            pass
        if process.process.poll() is not None:
            break
        if path_info is not None and "status" not in path_info and len(link.statuses) > n_status:
            path_info["arrival"], path_info["status"] = link.statuses[n_status]
    if path_info is not None:
        end = time.monotonic() + (600 if process.process.poll() is None else 0)
        while time.monotonic() < end and (len(link.statuses) <= n_status
                                          or (link.statuses[n_status][1].published
                                              and len(link.trajectories) <= n_traj)):
            link.spin(0.02)
        if len(link.statuses) > n_status:
            path_info["arrival"], path_info["status"] = link.statuses[n_status]
        path_info["trajectories"] = [m for _, m in link.trajectories[n_traj:]]
        path_info["extra_statuses"] = len(link.statuses) - n_status - 1
    for p in procs:
        p.join(10)
        if p.is_alive():
            p.kill()
    tallies, records, wrong, lost = {}, [], 0, 0
    for out in outs:
        if out["error"]:
            report.problem(f"client {out['index']} failed: {out['error']}")
            report.counts["client errors"] = report.counts.get("client errors", 0) + 1
            continue
        for name, tally in out["tallies"].items():
            tallies.setdefault(name, Tally()).add(tally)
        records += out["records"]
        wrong += out["wrong"]
        lost += out["lost"]
        if out.get("retried"):
            report.counts["sent again (no answer in 10 s)"] = \
                report.counts.get("sent again (no answer in 10 s)", 0) + out["retried"]
        for text in out["problems"]:
            report.problem(f"client {out['index']}: {text}")
    missing = clients - len(outs)
    if missing:
        report.counts["client errors"] = report.counts.get("client errors", 0) + missing
        report.problem(f"{missing} client process(es) reported nothing")
    return tallies, records, wrong, lost, path_info


def long_path(robot, poses: int) -> np.ndarray:
    """``poses`` poses: the 100-pose circle (radius 0.1 m) through the home pose, repeated."""
    from .core import circle_path
    circle = circle_path(robot.fk(robot.home), radius=0.1, points=100)
    return np.concatenate([circle] * (poses // 100 + 1))[:poses]


def run_load(node, namespace: str, process, settings: NodeSettings = LOAD_SETTINGS, *,
             clients: int = 4, requests: int = 500, path_poses: int = 2000, seed: int = 0,
             window: int = 2, timeout: float = 120.0, progress=None) -> Report:
    """Phase 1: ``clients`` processes x ``requests`` mixed requests. Phase 2: the same while a
    ``path_poses`` Path (published just before the clients start) is solved by the node."""
    from .conversions import path_message
    robot = _robot()
    link = NodeLink(node, namespace)
    link.wait_ready(60.0)
    report = Report(f"LOAD: {clients} client processes x {requests} requests"
                    + (f", then the same with a {path_poses}-pose Path" if path_poses > 0 else ""))
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (default preset)",
                     f"clients: multiprocessing (spawn), each its own rclpy context and node, "
                     f"at most {window} requests outstanding; 60 % reachable (FK of random "
                     "joints), 20 % beyond reach, 20 % within reach of the base but impossible; "
                     f"lost = no answer within {timeout:g} s"]
    figures = []
    wrong_total = lost_total = 0
    phases = [("phase 1 (service only)", None)]
    if path_poses > 0:
        targets = long_path(robot, path_poses)
        msg = path_message(targets, robot.base_frame)
        phases.append((f"phase 2 (during a {path_poses}-pose Path)",
                       PathCase("long_path", msg, targets, path_refusal(robot, settings, msg))))
    for index, (name, path_case) in enumerate(phases):
        if progress:
            progress(f"load: {name}")
        start = time.monotonic()
        tallies, records, wrong, lost, info = _load_phase(
            link, process, settings, clients=clients, requests=requests, seed=seed + index,
            window=window, timeout=timeout, path_case=path_case, report=report)
        elapsed = time.monotonic() - start
        wrong_total += wrong
        lost_total += lost
        sent = sum(t.sent for t in tallies.values())
        answered = sum(t.answered for t in tallies.values())
        p50, p99 = percentiles_ms([r[1] for r in records])
        figures += [(f"{name}: requests sent / answered", f"{sent} / {answered}"),
                    (f"{name}: wrong / lost", f"{wrong} / {lost}"),
                    (f"{name}: latency p50 / p99", f"{p50:.1f} / {p99:.1f} ms"),
                    (f"{name}: wall time", f"{elapsed:.1f} s")]
        report.tables.append((f"{name}: requests by category", TALLY_HEADER, tally_rows(tallies)))
        report.values[f"phase{index + 1}"] = dict(sent=sent, answered=answered, wrong=wrong,
                                                  lost=lost, p50_ms=p50, p99_ms=p99)
        if clients * requests - sent:
            report.counts["unsent"] = report.counts.get("unsent", 0) + clients * requests - sent
        if path_case is not None:
            figures += _path_figures(robot, settings, path_case, info, records, report)
    report.figures += figures
    final_check(link, process, robot, settings, report)
    report.figures[0:0] = [("node crashes", str(report.counts.get("crashes", 0))),
                           ("wrong answers", str(wrong_total)),
                           ("lost responses", str(lost_total))]
    report.counts.update(wrong=wrong_total + report.counts.get("wrong", 0), lost=lost_total)
    link.destroy()
    return report


def _path_figures(robot, settings, case, info, records, report) -> list:
    status = info.get("status")
    if status is None:
        report.counts["lost"] = report.counts.get("lost", 0) + 1
        report.problem("the long Path got no PathStatus")
        return [("long Path: PathStatus", "NONE (lost)")]
    trajectories = info["trajectories"]
    problems = check_path(robot, settings, case, status,
                          trajectories[0] if trajectories else None)
    if len(trajectories) > 1 or info["extra_statuses"] > 0:
        problems.append(f"{len(trajectories)} trajectories, {1 + info['extra_statuses']} "
                        "statuses for one Path")
    if not status.published:
        problems.append("expected published, solved = all poses")
    if problems:
        report.counts["wrong"] = report.counts.get("wrong", 0) + 1
        report.problem(f"long Path: {'; '.join(problems)}; status: {status.message[:200]!r}")
    during = [lat for sent, lat, _ in records if info["sent"] <= sent <= info["arrival"]]
    p50, p99 = percentiles_ms(during)
    report.values["long_path"] = dict(published=status.published, solved=status.solved,
                                      poses=status.poses, problems=problems,
                                      requests_during=len(during), p99_during_ms=p99)
    outcome = (f"published={status.published}, solved {status.solved}/{status.poses}, fraction "
               f"{status.fraction:.3f}, node solve time {status.solve_time:.2f} s"
               + ("; trajectory checked by FK" if not problems else "; WRONG"))
    return [("long Path: PathStatus", outcome),
            ("long Path: publish to PathStatus", f"{info['arrival'] - info['sent']:.2f} s"),
            ("service during the long Path: requests / p50 / p99",
             f"{len(during)} / {p50:.1f} ms / {p99:.1f} ms")]


# =============================================================================== memory


def rss_kib(pid: int) -> int:
    """Resident set size of a process [KiB] (VmRSS in /proc/<pid>/status)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def run_memory(node, namespace: str, process, settings: NodeSettings = MEMORY_SETTINGS, *,
               solves: int = 10_000, warmup: int = 500, seed: int = 0, window: int = 2,
               max_growth_mib: float = 5.0, samples: int = 10, progress=None) -> Report:
    """RSS of the node before and after ``solves`` solves of reachable targets (after
    ``warmup`` solves that are not counted); growth above ``max_growth_mib`` fails."""
    robot = _robot()
    link = NodeLink(node, namespace)
    link.wait_ready(60.0)
    pid = process.process.pid
    report = Report(f"MEMORY: node RSS over {solves} solves of reachable targets")
    report.notes += [f"node: {robot.name}, `{' '.join(settings.ros_args())}` (default preset)",
                     f"targets: FK of random joints inside the limits, no seed; {warmup} "
                     f"warm-up solves first; at most {window} outstanding; VmRSS of pid {pid}"]
    rng = np.random.default_rng(seed)
    fuzzer = RequestFuzzer(robot, settings, rng)
    space = Workspace(robot)

    def reachable(n, category):
        for _ in range(n):
            target, _ = space.reachable(rng)
            yield fuzzer.make(category, target[:3, 3], _xyzw(target), [])

    checker = RequestChecker(robot, settings, report)
    alive = lambda: process.process.poll() is None  # noqa: E731
    rows = []
    died = False
    start = time.monotonic()
    try:
        pump_requests(link, checker.sent(reachable(warmup, "warm-up")), checker.on_answer,
                      checker.on_lost, window=window, alive=alive, on_retry=checker.on_retry)
        before = rss_kib(pid)
        rows.append(["0", f"{before / 1024:.1f}", "0.0"])
        chunk = max(1, solves // samples)
        done = 0
        while done < solves:
            n = min(chunk, solves - done)
            pump_requests(link, checker.sent(reachable(n, "reachable")), checker.on_answer,
                          checker.on_lost, window=window, alive=alive,
                          on_retry=checker.on_retry)
            done += n
            rss = rss_kib(pid)
            rows.append([str(done), f"{rss / 1024:.1f}", f"{(rss - before) / 1024:+.1f}"])
            if progress:
                progress(f"memory: {done}/{solves} solves, RSS {rss / 1024:.1f} MiB")
        after = rss_kib(pid)
    except (NodeDied, FileNotFoundError):
        died = True
        before = after = 0
    elapsed = time.monotonic() - start
    final_check(link, process, robot, settings, report)
    if died:
        report.counts["crashes"] = max(1, report.counts.get("crashes", 0))
    growth = (after - before) / 1024
    tally = checker.tallies.get("reachable", Tally())
    p50, p99 = percentiles_ms(tally.latencies)
    report.figures[0:0] = [
        ("solves counted (answered / sent)", f"{tally.answered} / {tally.sent}"),
        ("solved (success)", f"{tally.solved}"),
        ("RSS before", f"{before / 1024:.1f} MiB"),
        ("RSS after", f"{after / 1024:.1f} MiB"),
        ("RSS growth", f"{growth:+.2f} MiB (limit {max_growth_mib:g} MiB)"),
        ("node crashes", str(report.counts.get("crashes", 0))),
        ("wrong / lost", f"{checker.wrong} / {checker.lost}"),
        ("latency p50 / p99", f"{p50:.1f} / {p99:.1f} ms"),
        ("wall time", f"{elapsed:.1f} s"),
    ]
    report.values.update(rss_before_kib=before, rss_after_kib=after, answered=tally.answered,
                         solved=tally.solved)
    report.tables.append(("RSS after each chunk of solves", ["solves", "RSS [MiB]",
                                                             "growth [MiB]"], rows))
    report.counts.update(wrong=checker.wrong, lost=checker.lost,
                         rss_growth_over_limit=int(growth > max_growth_mib))
    link.destroy()
    return report


# =============================================================================== CLI


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-stress", description=__doc__.split("\n\n")[0])
    parser.add_argument("--domain-id", type=int, default=None,
                        help=f"ROS_DOMAIN_ID (default: the environment's, else "
                             f"{DEFAULT_DOMAIN_ID})")
    parser.add_argument("--output", type=FilePath, help="also write the table as markdown")
    parser.add_argument("--seed", type=int, default=0, help="generator seed (runs repeat)")
    sub = parser.add_subparsers(dest="command", required=True)
    fuzz = sub.add_parser("fuzz", help="fuzzed SolveIK requests and malformed Paths")
    fuzz.add_argument("--requests", type=int, default=10_000)
    fuzz.add_argument("--paths", type=int, default=500, help="malformed Paths (plus 1 valid "
                                                             "per 10)")
    fuzz.add_argument("--window", type=int, default=4, help="requests outstanding at most")
    load = sub.add_parser("load", help="concurrent client processes, then with a long Path")
    load.add_argument("--clients", type=int, default=4)
    load.add_argument("--requests", type=int, default=500, help="per client and phase")
    load.add_argument("--path-poses", type=int, default=2000, help="0: no second phase")
    load.add_argument("--window", type=int, default=2,
                      help="requests outstanding per client at most (the service queue of the "
                           "node holds 10: more than 10 in all is a flood)")
    load.add_argument("--timeout", type=float, default=120.0,
                      help="a request not answered within this [s] is lost")
    memory = sub.add_parser("memory", help="node RSS before and after many solves")
    memory.add_argument("--solves", type=int, default=10_000)
    memory.add_argument("--warmup", type=int, default=500)
    memory.add_argument("--max-growth-mib", type=float, default=5.0)
    for p in (fuzz, load, memory):      # accept the common options after the command too
        p.add_argument("--seed", type=int, default=argparse.SUPPRESS)
        p.add_argument("--output", type=FilePath, default=argparse.SUPPRESS)
        p.add_argument("--domain-id", type=int, default=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = args.domain_id if args.domain_id is not None else \
        int(os.environ.get("ROS_DOMAIN_ID", DEFAULT_DOMAIN_ID))
    os.environ["ROS_DOMAIN_ID"] = str(domain)

    import rclpy

    from .launching import NodeProcess, ros_environment
    settings = {"fuzz": FUZZ_SETTINGS, "load": LOAD_SETTINGS, "memory": MEMORY_SETTINGS}[
        args.command]
    settings = NodeSettings(**{**settings.__dict__, "rng_seed": args.seed})
    log_dir = tempfile.mkdtemp(prefix="pso_ik_stress_")
    log_path = os.path.join(log_dir, f"{args.command}_node.log")

    def progress(text):
        print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)

    progress(f"{args.command}: starting the node (log {log_path}), ROS_DOMAIN_ID={domain}, "
             f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}")
    process = NodeProcess(settings.ros_args(), env=ros_environment(domain), log_path=log_path)
    rclpy.init()
    node = rclpy.create_node("pso_ik_stress_driver")
    report = None
    try:
        link = NodeLink(node, f"/{NODE_NAME}")
        if not link.wait_ready(60.0, alive=lambda: process.process.poll() is None):
            print(f"the node did not come up; log tail:\n{_tail(process.log())}")
            return 2
        link.destroy()
        if args.command == "fuzz":
            report = run_fuzz(node, f"/{NODE_NAME}", process, settings, requests=args.requests,
                              paths=args.paths, seed=args.seed, window=args.window,
                              progress=progress)
        elif args.command == "load":
            report = run_load(node, f"/{NODE_NAME}", process, settings, clients=args.clients,
                              requests=args.requests, path_poses=args.path_poses,
                              seed=args.seed, window=args.window, timeout=args.timeout,
                              progress=progress)
        else:
            report = run_memory(node, f"/{NODE_NAME}", process, settings, solves=args.solves,
                                warmup=args.warmup, seed=args.seed,
                                max_growth_mib=args.max_growth_mib, progress=progress)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        code = process.stop()
    command = " ".join(argv if argv is not None else sys.argv[1:])
    report.notes.append(f"command: `pso-ik-stress {command}`"
                        f" (ROS_DOMAIN_ID={domain}, loopback); node exit code after SIGINT: {code}")
    print(report.text())
    if report.failed:
        print(f"\nnode log tail ({log_path}):\n{_tail(process.log())}")
    if args.output:
        args.output.write_text(report.markdown())
        print(f"\nwrote {args.output}")
    return 1 if report.failed else 0


def _tail(text: str, lines: int = 40) -> str:
    return "\n".join(text.splitlines()[-lines:])


if __name__ == "__main__":
    sys.exit(main())
