"""Topological checks of loops: Gauss linking number, winding about an axis.

Used by the tests' oracles and handy for users (does this loop thread that
handle?).
"""

from __future__ import annotations

import numpy as np


def linking_number(a: np.ndarray, b: np.ndarray) -> float:
    """Gauss linking number of two closed polylines a (n, 3) and b (m, 3)
    (first point not repeated), by the midpoint rule on segment pairs.
    Close to an integer when both are resolved finely compared with their
    distance; round it for the topological answer."""
    da = np.roll(a, -1, axis=0) - a
    db = np.roll(b, -1, axis=0) - b
    ma = a + 0.5 * da
    mb = b + 0.5 * db
    d = ma[:, None, :] - mb[None, :, :]
    cross = np.cross(da[:, None, :], db[None, :, :])
    dist3 = np.linalg.norm(d, axis=2) ** 3
    return float(np.einsum("ijk,ijk->ij", d, cross).__truediv__(dist3).sum() / (4 * np.pi))


def circle(centre, normal, radius: float, count: int = 256) -> np.ndarray:
    """Points (count, 3) of a circle with the given centre (3,), unit normal
    (3,) and radius."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.eye(3)[np.argmin(np.abs(normal))]
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    t = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.asarray(centre, float) + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)


def plane_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the least-squares plane through points (k, 3)
    (sign arbitrary)."""
    return np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][2]
