"""Normals and noise of a point cloud, with numpy and scipy only.

A cloud without normals gets them by principal component analysis of the
``k`` nearest neighbours of every point (the normal is the eigenvector of
the smallest eigenvalue of the neighbourhood's covariance, Hoppe et al.
1992); their signs are set by :mod:`cageloop.cloud.orient`. The
neighbourhood size follows the cloud's own noise
(:func:`neighbourhood_size`: 30 points on a clean cloud, up to 240 on a
noisy one), and projecting every point onto its neighbourhood's plane
(:func:`project_to_planes`) divides the noise by several times before the
offset surface is fitted.

Why not a library: Open3D does the same (its ``estimate_normals`` and
``orient_normals_consistent_tangent_plane``, and ``remove_statistical_outlier``
for :func:`cageloop.cloud.stray.stray_points`) but is a large binary
dependency for about a hundred lines of numpy; trimesh has no normal
estimation for clouds; scipy's k-d tree and sparse graph routines are
already required.

Units are those of the cloud (metres in the pipeline); arrays are float64.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


#: Default neighbourhood size for normal estimation (points, self included).
NORMAL_NEIGHBOURS = 30


#: Neighbourhood sizes tried by :func:`neighbourhood_size`, points.
NEIGHBOURHOODS = (30, 60, 120, 240)


def _principal_axes(points: np.ndarray, k: int, query: np.ndarray | None = None, chunk: int = 20000):
    """Yield (start, centroid (m, 3), eigenvalues (m, 3) ascending, metres²,
    eigenvectors (m, 3, 3) as columns, distance to the k-th neighbour (m,))
    of the covariance of the k-nearest-neighbour sets of the query points
    (all points by default), ``chunk`` queries at a time."""
    tree = cKDTree(points)
    query = points if query is None else query
    for s in range(0, len(query), chunk):
        dist, idx = tree.query(query[s:s + chunk], k=k, workers=-1)
        nb = points[idx]
        centroid = nb.mean(axis=1)
        nb = nb - centroid[:, None, :]
        vals, vecs = np.linalg.eigh(np.matmul(nb.transpose(0, 2, 1), nb) / k)
        yield s, centroid, vals, vecs, dist[:, -1]


def _neighbourhoods(points: np.ndarray, k: int, query: np.ndarray | None = None, chunk: int = 20000):
    """Yield (start, centroids (m, 3), normals (m, 3), thickness (m,),
    radius (m,)) of the k-nearest-neighbour sets of the query points (all
    points by default), ``chunk`` queries at a time. ``thickness`` is the RMS
    distance of the neighbours from their best-fit plane, ``radius`` the
    distance to the farthest of them; the normal is unoriented."""
    for s, centroid, vals, vecs, radius in _principal_axes(points, k, query, chunk):
        yield s, centroid, vecs[:, :, 0], np.sqrt(np.maximum(vals[:, 0], 0.0)), radius


def neighbourhood_size(points: np.ndarray, sizes=NEIGHBOURHOODS, ratio: float = 4.0,
                       sample: int = 2000, seed: int = 0) -> int:
    """The smallest k in ``sizes`` whose neighbourhoods are at least
    ``ratio`` times wider (median distance to the k-th neighbour) than they
    are thick (median RMS distance from their best-fit plane), measured on
    ``sample`` seeded random points; the largest size when none is.

    On a clean cloud the thickness is the sag of the curved surface and the
    first size passes; noise of standard deviation σ makes every
    neighbourhood about σ thick, so k grows until the normal averages over a
    disc several σ wide (for a scan with 1.5 mm noise and 1.4 mm spacing:
    k = 60, about 6 mm across). Sizes above the number of points are not
    tried.
    """
    points = np.asarray(points, dtype=np.float64)
    sizes = [k for k in sizes if k <= len(points)] or [len(points)]
    query = _sample_rows(points, sample, seed)
    for k in sizes:
        _, _, _, thick, radius = next(_neighbourhoods(points, k, query, chunk=len(query)))
        if np.median(radius) >= ratio * np.median(thick):
            return int(k)
    return int(sizes[-1])


def _sample_rows(points: np.ndarray, sample: int, seed: int) -> np.ndarray:
    """``sample`` seeded random rows of points (n, 3), all when fewer."""
    rng = np.random.default_rng(seed)
    return points[rng.choice(len(points), size=min(sample, len(points)), replace=False)]


def noise_level(points: np.ndarray, k: int, sample: int = 2000, seed: int = 0) -> float:
    """The cloud's noise, metres: the median RMS distance of k-neighbourhoods
    (k as chosen by :func:`neighbourhood_size`) from their best-fit planes,
    on ``sample`` seeded random points of ``points`` (n, 3).

    Measured on 20,000 samples of the benchmark models with isotropic
    Gaussian noise of σ (``benchmarks/noise.py``): from 19% below to 15%
    above σ up to σ = 2.5 mm; above that the neighbourhoods (at most 240 points) are too
    narrow to hold the noise, and it reads low (3.5–5.8 mm for σ = 6–7.5 mm),
    so it is a lower bound for very noisy clouds. On a clean cloud it is the
    sag of the surface under the neighbourhood (0.1–0.25 mm).
    """
    points = np.asarray(points, dtype=np.float64)
    query = _sample_rows(points, sample, seed)
    _, _, _, thick, _ = next(_neighbourhoods(points, int(min(k, len(points))), query, chunk=len(query)))
    return float(np.median(thick))


def estimate_normals(points: np.ndarray, k: int = NORMAL_NEIGHBOURS) -> np.ndarray:
    """Unoriented unit normals (n, 3) of points (n, 3) by PCA of the k
    nearest neighbours of each point (itself included): the eigenvector of
    the smallest eigenvalue of the neighbourhood covariance. The sign is
    arbitrary; see :func:`cageloop.cloud.orient.orient_toward_viewpoints` and
    :func:`cageloop.cloud.orient.orient_by_propagation`."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.empty_like(points)
    for s, _, n, _, _ in _neighbourhoods(points, int(min(k, len(points)))):
        normals[s:s + len(n)] = n
    return normals


#: A neighbourhood is read as a piece of a thin tube (a limb thinner than
#: the noise is wide) when its covariance is round across, smallest over
#: middle eigenvalue above TUBE_ROUNDNESS, and long, middle over largest
#: below TUBE_ELONGATION. Its best-fit plane then cuts along the tube at a
#: random angle; the direction from the tube's axis is the better normal.
#: Measured on Yoga's cloud at noise 0.03 (seed 0, k = 240), against the
#: normal of the true mesh at each point's closest point: 7% of the points
#: are read so, 44% of those within 20 mm of the clean best loop round its
#: limb, and there their normals are off by 16° median instead of 34° (12°
#: instead of 21° elsewhere). Only very noisy clouds (:func:`cageloop.cloud.prepare.prepare`'s
#: ``stray_noise``) are read for tubes. Measured and not kept: 0.6 for the
#: roundness (10% of Yoga's points, 15% of the Tweezers', 14% of
#: Fertility's at seed 3) with every cloud read for tubes: the Tweezers'
#: clean best loop was lost at noise 0.03 in two seeds of 3–5 instead of
#: one, and Fertility's at noise 0.01 in two instead of one.
TUBE_ROUNDNESS = 0.7


TUBE_ELONGATION = 0.7


def project_to_planes(points: np.ndarray, k: int, tubes: bool = False) -> tuple:
    """Denoised points (n, 3) and unoriented normals (n, 3): every point
    moved along the normal onto the best-fit plane of its k nearest
    neighbours (one step of a moving-least-squares projection, which
    divides Gaussian noise by about √k and flattens curvature below the
    neighbourhood's width). With ``tubes``, where the neighbourhood is a
    piece of a thin tube (:data:`TUBE_ROUNDNESS`, :data:`TUBE_ELONGATION`)
    the normal is the point's direction from the tube's axis instead."""
    points = np.asarray(points, dtype=np.float64)
    out, normals = np.empty_like(points), np.empty_like(points)
    for s, centroid, vals, vecs, _ in _principal_axes(points, int(min(k, len(points)))):
        p = points[s:s + len(vals)]
        # a contiguous copy, not the strided view: with the view, last-bit
        # differences downstream changed which loops noisy plans rank first
        # (measured: the Tweezers at 0.03 0.0262 → 0.0251, Tucano at 0.01)
        n = vecs[:, :, 0].copy()
        out[s:s + len(n)] = p - np.einsum("ij,ij->i", p - centroid, n)[:, None] * n
        normals[s:s + len(n)] = _tube_normals(p, centroid, vals, vecs, n) if tubes else n
    return out, normals


def _tube_normals(p: np.ndarray, centroid: np.ndarray, vals: np.ndarray, vecs: np.ndarray,
                  plane: np.ndarray) -> np.ndarray:
    """Normals (m, 3) of points p (m, 3): their unit direction from the axis
    (the largest principal axis through the centroid) of neighbourhoods
    that are pieces of a thin tube, the plane normals (m, 3) elsewhere."""
    tube = (vals[:, 0] > TUBE_ROUNDNESS * vals[:, 1]) & (vals[:, 1] < TUBE_ELONGATION * vals[:, 2])
    axis = vecs[:, :, 2]
    away = p - centroid
    away -= np.einsum("ij,ij->i", away, axis)[:, None] * axis
    length = np.linalg.norm(away, axis=1)
    tube &= length > 1e-12
    out = plane.copy()
    out[tube] = away[tube] / length[tube, None]
    return out


def undo_shrinkage(points: np.ndarray, normals: np.ndarray, k: int, sample: int = 2000,
                   seed: int = 0) -> np.ndarray:
    """Denoised points (n, 3) moved back out along their unit normals
    (n, 3) by the shrinkage of :func:`project_to_planes` with k neighbours.

    Projection onto the neighbourhood plane moves a point of a curved part
    towards the inside of its curve (the plane of a cap lies under it), so
    a denoised cloud is thinner than the object: by 0.2–0.4 mm on a sphere
    of radius 20–50 mm with 1–2 mm noise, by up to 3 mm on Tucano's beak at
    noise 0.01 of its size. The shift a second projection with the same k
    would make measures it; it is taken at ``sample`` seeded random points
    and averaged, for each point, over those among its k nearest (a point's
    own shift is mostly the noise left: RMS 2.8 → 3.4 mm on Fertility at
    noise 0.03; and the sample makes it ten times cheaper than projecting
    every point again, 0.1 s instead of 0.8 s for 20,000 points and k = 240).
    Returns the moved points (n, 3).
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    k = int(min(k, len(points)))
    rows = np.random.default_rng(seed).choice(len(points), size=min(sample, len(points)), replace=False)
    _, centroid, plane, _, _ = next(_neighbourhoods(points, k, points[rows], chunk=len(rows)))
    offset = np.einsum("ij,ij->i", points[rows] - centroid, plane)
    shift = -offset * np.einsum("ij,ij->i", plane, normals[rows])  # along each sample's own normal
    among = max(1, round(k * len(rows) / len(points)))
    _, nearest = cKDTree(points[rows]).query(points, k=among, workers=-1)
    return points - shift[nearest.reshape(len(points), -1)].mean(axis=1)[:, None] * normals
