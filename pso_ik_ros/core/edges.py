"""The checks of a joint path's edges where a controller goes, at joint-space interpolation
points between consecutive points: the tool's deviation from the requested segment (outside a
tolerance's region, with one) and the clearance of collision samples. Used by
:func:`.planner.plan_path`, :mod:`.approach` and the benches. Units: metres, radians.
"""
from __future__ import annotations

import numpy as np

from .local import region_errors
from .paths import segment_distance, segment_offset
from .pose_tolerance import EXACT, PoseTolerance
from .rotations import matrix_from_quaternion, quaternion_from_matrix, slerp


def edge_deviation(robot, q: np.ndarray, targets: np.ndarray, step: float,
                   tolerance: PoseTolerance = EXACT) -> tuple[np.ndarray, np.ndarray]:
    """For each edge of the joint path q (N, n), at joint-space interpolation points (every
    ``step`` rad of the path's largest joint change, at least 3 inside each edge; a point's
    fraction of its edge is t): the largest tool distance [m] outside ``tolerance``'s box about
    the straight segment between the requested positions of targets (N, 4, 4): the tool's
    offset from the segment's nearest point, in the frame of the nearer target (t <= 1/2: the
    edge's first), beyond the box's half-widths, the norm of max(|d| - h, 0) (the exact pose:
    the distance from the segment); and the largest angle [rad] outside the region's rotation
    bounds or cone (:func:`.local.region_errors`) against the targets' orientations
    interpolated at t (slerp); 0 for the exact pose (not checked). Returns (N - 1,), (N - 1,).
    """
    if len(q) < 2:
        return np.zeros(0), np.zeros(0)
    dq = np.diff(q, axis=0)
    samples = int(max(3, np.ceil(np.max(np.abs(dq)) / step)))
    t = np.arange(1, samples + 1) / (samples + 1)                 # (S,)
    points = q[:-1, None, :] + t[None, :, None] * dq[:, None, :]  # (N - 1, S, n)
    tool = robot.fk(points.reshape(-1, robot.dof)).reshape(len(dq), samples, 4, 4)
    a, b = targets[:-1, None, :3, 3], targets[1:, None, :3, 3]
    if tolerance.exact:
        return np.max(segment_distance(tool[..., :3, 3], a, b), axis=1), np.zeros(len(dq))
    offset = segment_offset(tool[..., :3, 3], a, b)               # (N - 1, S, 3)
    edge = np.arange(len(dq))[:, None]
    frames = targets[np.where(t[None, :] <= 0.5, edge, edge + 1), :3, :3]
    local = np.einsum("esji,esj->esi", frames, offset)            # R^T d, the target's frame
    outside = np.maximum(np.abs(local) - np.asarray(tolerance.position), 0.0)
    position = np.max(np.linalg.norm(outside, axis=-1), axis=1)
    quaternions = quaternion_from_matrix(targets)
    angle = np.zeros(len(dq))
    requested = np.eye(4)
    for e in range(len(dq)):
        rotations = matrix_from_quaternion(slerp(quaternions[e], quaternions[e + 1], t))
        for s in range(samples):
            requested[:3, :3], requested[:3, 3] = rotations[s], tool[e, s, :3, 3]
            angle[e] = max(angle[e], region_errors(requested, tool[e, s], tolerance)[1])
    return position, angle


def segment_deviation(robot, q: np.ndarray, targets: np.ndarray, step: float,
                      tolerance: PoseTolerance = EXACT) -> np.ndarray:
    """The position part of :func:`edge_deviation`: (N - 1,) [m]."""
    return edge_deviation(robot, q, targets, step, tolerance)[0]


def segment_clearance(model, q: np.ndarray, step: float) -> tuple[np.ndarray, list]:
    """For each edge of the joint path q (N, n): the smallest clearance [m] at joint-space
    samples every ``step`` rad (max over joints, ends excluded: the points are checked as
    nodes), and the sample where it is smallest. Returns (N - 1,) and that list of (n,); an
    edge too short to hold a sample has inf and its start. One clearance call for all."""
    if len(q) < 2:
        return np.zeros(0), []
    dq = np.diff(q, axis=0)
    samples = np.maximum(np.ceil(np.max(np.abs(dq), axis=1) / step).astype(int) - 1, 0)
    edge = np.repeat(np.arange(len(dq)), samples)                  # each sample's edge
    if not len(edge):
        return np.full(len(dq), np.inf), list(q[:-1])
    within = np.arange(len(edge)) - np.repeat(np.cumsum(samples) - samples, samples) + 1
    t = within / (samples[edge] + 1)
    points = q[edge] + t[:, None] * dq[edge]
    clear, _ = model.clearance(points)
    order = np.lexsort((clear, edge))            # by edge, then clearance: each edge's least
    sampled, first = np.unique(edge[order], return_index=True)
    lowest, where = np.full(len(dq), np.inf), list(q[:-1])
    lowest[sampled] = clear[order[first]]
    for e, k in zip(sampled, order[first]):
        where[e] = points[k]
    return lowest, where


def edge_crossing(model, q: np.ndarray, step: float):
    """(The first edge of q (N, n) whose samples (:func:`segment_clearance`) collide, as (its
    end index, the words of a refusal), or None; the clearance of every edge (N - 1,))."""
    edges, where = segment_clearance(model, q, step)
    crossing = np.flatnonzero(edges < 0.0)
    if not len(crossing):
        return None, edges
    cut = int(crossing[0]) + 1
    return (cut, f"the segment between poses {cut - 1} and {cut} passes through a collision "
                 f"({model.describe(where[cut - 1])})"), edges
