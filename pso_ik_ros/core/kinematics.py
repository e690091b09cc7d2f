"""Batched forward kinematics and geometric Jacobian of a standard-DH serial arm (numpy only).

Every function takes one configuration (n,) or a batch (P, n) and loops over joints only, never
over configurations. Lengths are metres, angles radians.
"""
from __future__ import annotations

import numpy as np


def link_terms(d: np.ndarray, a: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Constant part of the DH link matrices (eq. 3): (n, 3, 16).

    Link i, flattened to 16 entries, is ``[cos(theta), sin(theta), 1] @ terms[i]``: rows 0-1 of
    ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` are ``cos(theta) K1 + sin(theta) K2`` and rows 2-3 do
    not depend on theta. One batched matrix product then builds every link of every particle.
    """
    d, a, alpha = (np.asarray(x, dtype=float) for x in (d, a, alpha))
    ca, sa = np.cos(alpha), np.sin(alpha)
    zero, one = np.zeros_like(a), np.ones_like(a)
    k1 = np.stack([one, zero, zero, a, zero, ca, -sa, zero], -1)
    k2 = np.stack([zero, -ca, sa, zero, one, zero, zero, a], -1)
    bottom = np.stack([zero, sa, ca, d, zero, zero, zero, one], -1)
    terms = np.zeros((len(d), 3, 16))
    terms[:, 0, :8], terms[:, 1, :8], terms[:, 2, 8:] = k1, k2, bottom
    return terms


def link_matrices(terms: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """DH matrices of every link, joint-major: theta (..., n) [rad] -> (n, ..., 4, 4).

    Joint-major so that each link's batch is one contiguous block: the chain of matrix
    products in :func:`fk` runs about a quarter faster than on strided slices.
    """
    theta = np.moveaxis(theta, -1, 0)
    n, batch = theta.shape[0], theta.shape[1:]
    basis = np.empty((n, int(np.prod(batch)), 3))      # one (B, 3) @ (3, 16) product per joint
    np.cos(theta.reshape(n, -1), out=basis[..., 0])
    np.sin(theta.reshape(n, -1), out=basis[..., 1])
    basis[..., 2] = 1.0
    return (basis @ terms).reshape((n,) + batch + (4, 4))


def fk(terms: tuple[np.ndarray, ...], theta: np.ndarray) -> np.ndarray:
    """Tool pose: theta (n,) -> (4, 4) or (P, n) -> (P, 4, 4), the product A_1 A_2 ... A_n."""
    links = link_matrices(terms, theta)
    pose = links[0]
    for link in links[1:]:
        pose = pose @ link
    return pose


def frames(terms: tuple[np.ndarray, ...], theta: np.ndarray) -> np.ndarray:
    """All frames 0..n in the base frame: (n,) -> (n + 1, 4, 4) or (P, n) -> (P, n + 1, 4, 4)."""
    links = link_matrices(terms, theta)
    out = np.empty((links.shape[0] + 1,) + links.shape[1:])
    out[0] = np.eye(4)
    for i, link in enumerate(links):
        out[i + 1] = out[i] @ link
    return np.moveaxis(out, 0, -3)


def jacobian(all_frames: np.ndarray) -> np.ndarray:
    """Geometric Jacobian from :func:`frames`: (..., n + 1, 4, 4) -> (..., 6, n).

    Column i is (z_i x (p_tool - o_i), z_i) for revolute joint i + 1 about the z axis of frame i.
    """
    z = all_frames[..., :-1, :3, 2]
    origins = all_frames[..., :-1, :3, 3]
    tool = all_frames[..., -1:, :3, 3]
    linear = np.cross(z, tool - origins)
    return np.swapaxes(np.concatenate([linear, z], axis=-1), -1, -2)
