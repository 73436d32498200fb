"""Evenly spread subsets of points: greedy farthest-point sampling (Rust)."""

from __future__ import annotations

import numpy as np

from .. import _core


def farthest_point_indices(points: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """Indices of `count` evenly spread points of `points` (n, 3), greedy
    farthest-point order (Rust) starting from a seeded random point."""
    n = len(points)
    if count >= n:
        return np.arange(n)
    first = int(np.random.default_rng(seed).integers(n))
    return _core.farthest_points(np.ascontiguousarray(points, dtype=np.float64), count, first)


def spread_subset(points: np.ndarray, count: int, seed: int = 0, oversample: int = 4) -> np.ndarray:
    """Indices of `count` evenly spread points: farthest-point sampling over
    a seeded random pool of `oversample`·count candidates (the pool keeps
    the greedy loop linear in `count`)."""
    rng = np.random.default_rng(seed)
    pool = rng.permutation(len(points))[: oversample * count]
    return np.sort(pool[farthest_point_indices(points[pool], count, seed)])
