"""Batched forward kinematics and geometric Jacobian of a standard-DH serial arm (numpy only).

Every function takes one configuration (n,) or a batch (P, n) and loops over joints only, never
over configurations. Lengths are metres, angles radians.
"""
from __future__ import annotations

import numpy as np


def link_terms(d: np.ndarray, a: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, ...]:
    """Constant parts of the DH link matrices (eq. 3), split so that a link is cheap to build.

    Rows 0-1 of ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` are ``cos(theta) * K1 + sin(theta) * K2``;
    rows 2-3 do not depend on theta. Returns (K1, K2, bottom), each (n, 2, 4).
    """
    d, a, alpha = (np.asarray(x, dtype=float) for x in (d, a, alpha))
    ca, sa = np.cos(alpha), np.sin(alpha)
    zero, one = np.zeros_like(a), np.ones_like(a)
    k1 = np.stack([np.stack([one, zero, zero, a], -1), np.stack([zero, ca, -sa, zero], -1)], -2)
    k2 = np.stack([np.stack([zero, -ca, sa, zero], -1), np.stack([one, zero, zero, a], -1)], -2)
    bottom = np.stack([np.stack([zero, sa, ca, d], -1), np.stack([zero, zero, zero, one], -1)], -2)
    return k1, k2, bottom


def link_matrices(terms: tuple[np.ndarray, ...], theta: np.ndarray) -> np.ndarray:
    """DH matrices of every link: theta (..., n) [rad] -> (..., n, 4, 4)."""
    k1, k2, bottom = terms
    c = np.cos(theta)[..., None, None]
    s = np.sin(theta)[..., None, None]
    out = np.empty(theta.shape + (4, 4))
    np.add(c * k1, s * k2, out=out[..., :2, :])
    out[..., 2:, :] = bottom
    return out


def fk(terms: tuple[np.ndarray, ...], theta: np.ndarray) -> np.ndarray:
    """Tool pose: theta (n,) -> (4, 4) or (P, n) -> (P, 4, 4), the product A_1 A_2 ... A_n."""
    links = link_matrices(terms, theta)
    pose = links[..., 0, :, :]
    for i in range(1, links.shape[-3]):
        pose = pose @ links[..., i, :, :]
    return pose.copy() if links.shape[-3] == 1 else pose


def frames(terms: tuple[np.ndarray, ...], theta: np.ndarray) -> np.ndarray:
    """All frames 0..n in the base frame: (n,) -> (n + 1, 4, 4) or (P, n) -> (P, n + 1, 4, 4)."""
    links = link_matrices(terms, theta)
    n = links.shape[-3]
    out = np.empty(links.shape[:-3] + (n + 1, 4, 4))
    out[..., 0, :, :] = np.eye(4)
    for i in range(n):
        out[..., i + 1, :, :] = out[..., i, :, :] @ links[..., i, :, :]
    return out


def jacobian(all_frames: np.ndarray) -> np.ndarray:
    """Geometric Jacobian from :func:`frames`: (..., n + 1, 4, 4) -> (..., 6, n).

    Column i is (z_i x (p_tool - o_i), z_i) for revolute joint i + 1 about the z axis of frame i.
    """
    z = all_frames[..., :-1, :3, 2]
    origins = all_frames[..., :-1, :3, 3]
    tool = all_frames[..., -1:, :3, 3]
    linear = np.cross(z, tool - origins)
    return np.swapaxes(np.concatenate([linear, z], axis=-1), -1, -2)
