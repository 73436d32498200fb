"""The table a raw scan still holds: found (RANSAC for a level plane, least
squares), cut out with the specks of its noisier far returns, and kept as
the cloud's support plane (:attr:`cageloop.io.clouds.Cloud.support`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..core.errors import CageloopInputError
from ..io.clouds import MIN_POINTS, Cloud
from .normals import NORMAL_NEIGHBOURS, noise_level


#: find_table searches planes within this angle of up, degrees.
TABLE_TILT = 10.0


#: RANSAC rounds of find_table, and the points each round's plane is scored on.
TABLE_ROUNDS, TABLE_SCORED = 300, 20000


#: The table must hold at least this fraction of a raw scan's points.
TABLE_MIN_FRACTION = 0.1


#: ... and at most this fraction may lie below it (a table has only noise
#: under it; the top of an object seen without one has the object).
TABLE_MAX_BELOW = 0.05


#: Points nearer the table than this many times its fit's residual (RMS)
#: are cut out with it (as :data:`cageloop.sim.scan.TABLE_BAND`).
TABLE_CUT = 3.0


#: What is left is clustered (points this many median neighbour spacings
#: apart are linked) and clusters smaller than this fraction of the largest
#: are cut too: the table's far returns, noisier than its residual, leave
#: specks above the cut (a mug on a table: 1,489 points in clusters of at
#: most 4, the mug one of 10,864).
CLUSTER_LINK, CLUSTER_FRACTION = 5.0, 0.01


@dataclass
class FindTable:
    """Ask :func:`cageloop.surface.load.cloud_surface` to find the table in the
    cloud (:func:`find_table`) with ``up`` (3,) the direction against
    gravity."""

    up: np.ndarray


def find_table(points: np.ndarray, up, seed: int = 0) -> tuple:
    """The table a raw scan still holds, found and cut out.

    RANSAC (:data:`TABLE_ROUNDS` planes through three seeded random points,
    those within :data:`TABLE_TILT` of level scored on
    :data:`TABLE_SCORED` of the points) keeps the plane with the most
    points within three times the cloud's noise (:func:`noise_level`); it
    is refined by least squares on them twice. Points below it or within
    :data:`TABLE_CUT` times the fit's residual above it are cut out, and
    of the rest the clusters much smaller than the largest
    (:func:`large_clusters`).

    Returns (kept (n,) bool, plane (4,): unit normal toward ``up`` and
    offset, as :attr:`Cloud.support`). Raises CageloopInputError when no
    level plane holds :data:`TABLE_MIN_FRACTION` of the points, when more
    than :data:`TABLE_MAX_BELOW` of them lie below the best one, or when
    too little is left above it.
    """
    points = np.asarray(points, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64).reshape(3)
    up = up / np.linalg.norm(up)
    rng = np.random.default_rng(seed)
    tolerance = max(3.0 * noise_level(points, NORMAL_NEIGHBOURS, seed=seed), 1e-4)
    scored = points[rng.choice(len(points), min(TABLE_SCORED, len(points)), replace=False)]
    best, best_count = None, 0
    for _ in range(TABLE_ROUNDS):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        if np.linalg.norm(normal) < 1e-12:
            continue
        normal = normal / np.linalg.norm(normal)
        normal = normal if normal @ up > 0 else -normal
        if normal @ up < math.cos(math.radians(TABLE_TILT)):
            continue
        count = int((np.abs(scored @ normal - normal @ a) < tolerance).sum())
        if count > best_count:
            best, best_count = np.append(normal, normal @ a), count
    if best is None or best_count < TABLE_MIN_FRACTION * len(scored):
        raise CageloopInputError(f"no table found: no plane within {TABLE_TILT:g}° of level holds "
                                 f"{100 * TABLE_MIN_FRACTION:g}% of the points (give --table-height instead)")
    plane = best
    for _ in range(2):
        plane = fit_plane(points[np.abs(points @ plane[:3] - plane[3]) < tolerance], up)[0]
    above = points @ plane[:3] - plane[3]
    below = float(np.mean(above < -tolerance))
    if below > TABLE_MAX_BELOW:
        raise CageloopInputError(f"no table found: {100 * below:.0f}% of the points lie below the level plane "
                                 "that holds the most of them, so nothing stands on it (give --table-height instead)")
    residual = float(np.sqrt(np.mean(above[np.abs(above) < tolerance] ** 2)))
    kept = above >= TABLE_CUT * residual
    if kept.sum() >= MIN_POINTS:
        rows = np.nonzero(kept)[0]
        kept[rows[~large_clusters(points[rows])]] = False
    if kept.sum() < MIN_POINTS:
        raise CageloopInputError(f"the table found leaves {int(kept.sum())} points above it, at least "
                                 f"{MIN_POINTS} are needed")
    return kept, plane


def fit_plane(points: np.ndarray, up: np.ndarray) -> tuple:
    """Least-squares plane of points (k, 3): (plane (4,): unit normal
    toward ``up`` (3,) and offset, as :attr:`Cloud.support`; RMS residual,
    metres)."""
    centroid = points.mean(axis=0)
    normal = np.linalg.svd(points - centroid, full_matrices=False)[2][2]
    normal = normal if normal @ up > 0 else -normal
    residual = float(np.sqrt(np.mean(((points - centroid) @ normal) ** 2)))
    return np.append(normal, normal @ centroid), residual


def without_table(cloud: Cloud, up, seed: int = 0) -> tuple:
    """The checked `cloud` without the table :func:`find_table` finds in
    it, with that table as its ``support``, and how many points were cut."""
    kept, plane = find_table(cloud.points, up, seed)
    out = cloud.subset(kept)
    out.support = plane
    return out, int(np.count_nonzero(~kept))


def large_clusters(points: np.ndarray) -> np.ndarray:
    """Which points (n, 3) lie in a cluster at least
    :data:`CLUSTER_FRACTION` the size of the largest, points
    :data:`CLUSTER_LINK` median neighbour spacings apart being linked
    (n,) bool."""
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, 2)[0][:, 1]))
    pairs = tree.query_pairs(CLUSTER_LINK * spacing, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(points), len(points)))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    return sizes[label] >= CLUSTER_FRACTION * sizes.max()
