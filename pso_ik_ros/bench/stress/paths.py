"""Paths: the seeded fuzzer (:class:`PathFuzzer`), the refusal the node must give to each
(:func:`path_refusal`), the checks of its PathStatus and JointTrajectory (:func:`check_path`,
:func:`check_trajectory`) and the long Path of the load bench (:func:`long_path`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .requests import Workspace, quaternion_refusal, target_matrix
from .settings import INTERNAL, LIMIT_SLACK, REFUSED, NodeSettings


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
        """N poses on a small line near a random pose close to home."""
        from ...core import line_path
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
        from ...conversions import path_message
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
    """Joint names; point 0 (the start state) at time 0, then an approach if any, then one
    finite point inside the limits per target, each within tolerance of its target by our FK;
    time_from_start finite and non-decreasing."""
    from ...core import pose_errors
    if list(trajectory.joint_names) != list(robot.joint_names):
        return [f"trajectory joint names {list(trajectory.joint_names)}"]
    if len(trajectory.points) < len(targets) + 1:
        return [f"trajectory has {len(trajectory.points)} points for {len(targets)} poses "
                "(and the start state)"]
    q = np.array([p.positions for p in trajectory.points], dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.dof or not np.all(np.isfinite(q)):
        return ["trajectory positions not finite or of the wrong size"]
    problems = []
    if not np.all(robot.within_limits(q, LIMIT_SLACK)):
        problems.append("trajectory point outside the joint limits")
    if _seconds(trajectory.points[0].time_from_start) != 0.0:
        problems.append("point 0 (the start state) is not at time 0")
    q = q[len(q) - len(targets):]                          # the poses' points
    errors = np.array([pose_errors(t, p) for t, p in zip(targets, robot.fk(q))], dtype=float)
    position, angle = errors[:, 0], errors[:, 1]
    bad = np.flatnonzero(~settings.tolerances.met(position, angle))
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


def long_path(robot, poses: int) -> np.ndarray:
    """``poses`` poses: the 100-pose circle (radius 0.1 m) through the home pose, repeated."""
    from ...core import circle_path
    circle = circle_path(robot.fk(robot.home), radius=0.1, points=100)
    return np.concatenate([circle] * (poses // 100 + 1))[:poses]
