"""SolveIK requests: the seeded fuzzer (:class:`RequestFuzzer`), the refusal the node must give
to each (:func:`request_refusal`) and the check of its answer (:func:`check_response`)."""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...core.solver import COLLISION_REASONS
from ...params import BY_NAME
from .settings import ANGLE_EQUAL, INTERNAL, LIMIT_SLACK, POSITION_EQUAL, REFUSED, NodeSettings

COLLISION_MARGIN = BY_NAME["collision_margin"].default     # m, the node's default margin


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
    from ...core import matrix_from_quaternion
    x, y, z, w = orientation
    matrix = np.eye(4)
    matrix[:3, :3] = matrix_from_quaternion(np.array([w, x, y, z], dtype=float))
    matrix[:3, 3] = position
    return matrix


def _random_unit_quaternion(rng) -> np.ndarray:
    """(x, y, z, w), uniform on the sphere."""
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def quaternion_xyzw(matrix) -> tuple:
    """The rotation of a pose (4, 4) as a unit quaternion (x, y, z, w), geometry_msgs' order."""
    from ...core import quaternion_from_matrix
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
            position, orientation = target[:3, 3], quaternion_xyzw(target)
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
            position, orientation = target[:3, 3], quaternion_xyzw(target)
            seed = self.valid_seed()
        elif category == "huge_position":
            position = [rng.choice(HUGE) if rng.random() < 0.6 else self.any_float()
                        for _ in range(3)]
            position = [v if math.isfinite(v) else 1e308 for v in position]
            orientation = _random_unit_quaternion(rng)
            seed = self.valid_seed()
        elif category == "non_finite_target":
            target, _ = space.reachable(rng)
            values = [*target[:3, 3], *quaternion_xyzw(target)]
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
            orientation = tuple(scale * v for v in quaternion_xyzw(target))
            seed = self.valid_seed()
        elif category == "seed":
            target, _ = space.reachable(rng)
            position, orientation = target[:3, 3], quaternion_xyzw(target)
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
       joints do not in fact meet both tolerances (unless it was refused for a collision:
       "not solved: in collision ..." with a clearance under the node's default
       ``collision_margin``); ``solve_time`` is finite and >= 0.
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
            from ...core import pose_errors
            with np.errstate(all="ignore"):    # a target 1e308 m away: an infinite error
                position, angle = (float(v) for v in pose_errors(request.target, robot.fk(q)))
            within = settings.tolerances.met(position, angle)
            if response.success and not within:
                problems.append(f"success=true but FK errors {position:.3g} m, {angle:.3g} rad")
            blocked = (message.startswith("not solved: ")
                       and message[len("not solved: "):].startswith(COLLISION_REASONS)
                       and response.clearance < COLLISION_MARGIN)
            if not response.success and within and not blocked:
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
