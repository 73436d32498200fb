"""Stray points: the few points of a very noisy cloud that denoising left
far off the surface (a statistical outlier filter)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


#: Stray-point filter (:func:`stray_points`): neighbours whose mean
#: distance is the point's spread, its robust z-score limit and passes.
STRAY_NEIGHBOURS = 30


STRAY_Z = 2.0


STRAY_PASSES = 3


#: Floor of the spread's scale, as a fraction of its median: on the noisy
#: benchmark clouds (0.03 of the size) the spread varies by 13–17% of its
#: median (1.4826 × MAD); an evenly sampled cloud varies far less, and
#: without the floor the edges of a sheet would be taken for strays.
STRAY_MIN_SCALE = 0.15


def stray_points(points: np.ndarray, k: int = STRAY_NEIGHBOURS, z: float = STRAY_Z,
                 passes: int = STRAY_PASSES) -> np.ndarray:
    """Mask (n,) of the points (n, 3) that denoising left off the surface.

    A point's spread is its mean distance to its k nearest neighbours; a
    point whose spread is more than z robust standard deviations (1.4826 ×
    the median absolute deviation, at least :data:`STRAY_MIN_SCALE` of the
    median) above the median is a stray, and the test is repeated
    ``passes`` times on the points left (strays shield each other). This
    is PCL's and Open3D's statistical outlier removal with a median instead
    of the mean, so that the strays do not set their own threshold. Like
    every such filter it also takes points on an open edge, whose
    neighbourhoods are one-sided (4% of an evenly sampled square, all
    within five samples of its edge; none inside): the planner runs it only
    on clouds noisy enough for strays to matter
    (:data:`cageloop.planner.pipeline.NOISE_WARNING_FRACTION`).

    Why: on a cloud with Gaussian noise of half r (0.03 of the size of the
    benchmark models), plane projection leaves a few percent of the points
    8–14 mm off the surface, where their neighbourhood (18 mm across)
    spans more than one part; the fit then closes passages round them
    (Kitten: a loop 5.5 mm from the true mesh for r − voxel = 7.4 mm). Three
    passes at z = 2 remove 3–14% of such a cloud and 90–100% of the points
    more than 8 mm off (Fertility, seed 0: 678 → 68; RMS distance from the
    true surface 3.5 → 2.8 mm), so fewer passages are closed:
    ``benchmarks/noise.py`` at 0.03–0.07 (docs/results/noise.md has the table).
    """
    points = np.asarray(points, dtype=np.float64)
    keep = np.ones(len(points), dtype=bool)
    for _ in range(passes):
        rows = np.flatnonzero(keep)
        if len(rows) <= 4 * k:
            break
        dist = cKDTree(points[rows]).query(points[rows], k=k + 1, workers=-1)[0]
        spread = dist[:, 1:].mean(axis=1)
        median = np.median(spread)
        scale = max(1.4826 * np.median(np.abs(spread - median)), STRAY_MIN_SCALE * median)
        keep[rows[spread - median > z * scale]] = False
    return ~keep
