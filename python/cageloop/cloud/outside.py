"""Which side of a point cloud is outside: a flood fill of empty space.

Orienting normals by propagation (:func:`cageloop.cloud.orient.orient_by_propagation`)
needs one seed whose sign is right, and flips whole regions where a part is
thinner than a neighbourhood (both sides look like one sheet). A cloud that
samples a closed object all round says more than that: the empty space
outside it is connected to infinity, the space inside is not. This module
finds both on a voxel grid and then looks, for every point, a short way
along +n and −n:

- ``+n`` reaches outside and ``−n`` inside: the normal is right;
- ``+n`` inside and ``−n`` outside: the normal is flipped;
- both outside: the part is thinner than the probe. If the samples show
  its far face (:func:`has_back_layer`) it is a thin solid part and the
  propagated sign stands; if not, it is a sheet (a tweezers' arm under
  noise, sampled as one layer): it has no inside, and the offset surface
  must lie on both of its sides (:attr:`Sides.two_sided`);
- anything else (both inside, or only the shell of occupied cells within
  reach): undecided, the propagated sign stands.

The grid is built from the points alone: a cell is occupied when a point
lies in it, occupied cells are dilated by one cell so that the shell has no
gaps between samples, and ``scipy.ndimage.label`` splits the rest into
components; those touching the grid's border are outside. A cloud with
holes in its sampling (one side of a scan) has no inside at all; then
nothing is decided (:attr:`Sides.enclosed` is False) and callers keep the
propagated normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

#: A cloud "encloses" space when at least this fraction of its points see
#: the inside along one of ±n (below it, the inside found is noise).
ENCLOSED_FRACTION = 0.2

OUTSIDE, INSIDE, SHELL = 1, 2, 0


@dataclass
class Sides:
    """The verdict of :func:`classify_sides` for every point.

    Attributes
    ----------
    flip : (n,) bool
        Normals that point into the object.
    two_sided : (n,) bool
        Points on sheets with empty space on both sides and no far face
        within reach (also when the cloud is not enclosed).
    decided : (n,) bool
        Points whose side was found (flip or keep, or two-sided).
    enclosed : bool
        Whether the cloud encloses an inside at all; when False no sign is
        decided.
    both_outside : (n,) bool
        Points whose probes both reached the outside, far face or not.
    cell : float
        Grid cell size used, metres.
    """

    flip: np.ndarray
    two_sided: np.ndarray
    decided: np.ndarray
    enclosed: bool
    cell: float
    both_outside: np.ndarray


def cell_size(points: np.ndarray, tree: cKDTree | None = None) -> float:
    """Grid cell (m): twice the median distance to the fourth-nearest point,
    wide enough that the surface's cells are all occupied once dilated
    (``tree``: a k-d tree of the points, when one is at hand)."""
    dist = (tree or cKDTree(points)).query(points, k=5)[0][:, -1]
    return 2.0 * float(np.median(dist))


def space_labels(points: np.ndarray, cell: float, pad: int = 2) -> tuple:
    """Label grid (nx, ny, nz) of OUTSIDE / INSIDE / SHELL cells and its
    origin (3,), for points (n, 3) and a cell size (m)."""
    origin = points.min(axis=0) - pad * cell
    index = np.floor((points - origin) / cell).astype(np.int64)
    shape = tuple(index.max(axis=0) + pad + 1)
    occupied = np.zeros(shape, dtype=bool)
    occupied[tuple(index.T)] = True
    occupied = ndimage.binary_dilation(occupied, structure=np.ones((3, 3, 3), bool))
    parts, count = ndimage.label(~occupied)
    border = np.unique(np.concatenate([parts[[0, -1]].ravel(), parts[:, [0, -1]].ravel(),
                                       parts[:, :, [0, -1]].ravel()]))
    labels = np.full(shape, INSIDE, dtype=np.int8)
    labels[occupied] = SHELL
    labels[np.isin(parts, border[border > 0])] = OUTSIDE
    return labels, origin


def first_free_label(labels: np.ndarray, origin: np.ndarray, cell: float, points: np.ndarray,
                     directions: np.ndarray, reach: float) -> np.ndarray:
    """For each point (n, 3), the label (n,) of the first non-shell cell met
    walking along its unit direction (n, 3) in half-cell steps up to
    ``reach`` metres; SHELL when there is none."""
    found = np.full(len(points), SHELL, dtype=np.int8)
    hi = np.array(labels.shape) - 1
    for t in np.arange(0.5 * cell, reach + 1e-12, 0.5 * cell):
        open_ = found == SHELL
        if not open_.any():
            break
        idx = np.floor((points[open_] + t * directions[open_] - origin) / cell).astype(np.int64)
        idx = np.clip(idx, 0, hi)
        found[np.nonzero(open_)[0]] = labels[tuple(idx.T)]
    return found


def has_back_layer(tree: cKDTree, normals: np.ndarray, which: np.ndarray, cell: float,
                   reach: float, count: int = 3) -> np.ndarray:
    """For the points ``which`` (m,) of the k-d tree's points (n, 3) with
    unit normals (n, 3): whether at least ``count`` samples lie in balls of one cell's
    radius centred on x − t·n, t from 1.5 cells to ``reach`` (m) in
    half-cell steps: the far face of a part thinner than the probes but
    sampled on both faces (half a cell deep or more). Such a part has an
    inside, however thin; a sheet (a part thinner than the noise, sampled
    as one layer) has not. Samples may be counted by two balls; on a 5 mm
    slab every face point finds its far face."""
    which = np.asarray(which, dtype=np.int64)
    hits = np.zeros(len(which), dtype=np.int64)
    if not len(which):
        return hits.astype(bool)
    x, n = tree.data[which], normals[which]
    for t in np.arange(1.5 * cell, reach + 1e-12, 0.5 * cell):
        hits += tree.query_ball_point(x - t * n, cell, return_length=True)
    return hits >= count


def classify_sides(points: np.ndarray, normals: np.ndarray, reach: float | None = None) -> Sides:
    """Decide, for oriented points (n, 3) with unit normals (n, 3), which
    normals point inward and which points lie on two-sided sheets (see the
    module docstring). ``reach`` (m, default eight cells) is how far the
    probes walk."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    tree = cKDTree(points)
    cell = cell_size(points, tree)
    labels, origin = space_labels(points, cell)
    reach = 8 * cell if reach is None else float(reach)
    ahead = first_free_label(labels, origin, cell, points, normals, reach)
    behind = first_free_label(labels, origin, cell, points, -normals, reach)
    keep = (ahead == OUTSIDE) & (behind == INSIDE)
    flip = (ahead == INSIDE) & (behind == OUTSIDE)
    both_outside = (ahead == OUTSIDE) & (behind == OUTSIDE)
    two_sided = both_outside.copy()
    two_sided[both_outside] = ~has_back_layer(tree, normals, np.nonzero(both_outside)[0], cell, reach)
    enclosed = bool((keep | flip).mean() >= ENCLOSED_FRACTION)
    if not enclosed:
        nothing = np.zeros(len(points), dtype=bool)
        return Sides(nothing, two_sided, nothing.copy(), False, cell, both_outside)
    return Sides(flip, two_sided, keep | flip | two_sided, True, cell, both_outside)


def solid_centroid(points: np.ndarray, min_cells: int = 8) -> np.ndarray | None:
    """Centre (3,) of the solid a closed sampling (n, 3) encloses: the cells
    that are not outside, eroded by the one cell the shell was dilated by
    (only the inside cells when erosion leaves fewer than ``min_cells``).
    A sheet's solid is the sheet itself. None when there are fewer than
    ``min_cells`` cells.

    Measured against the exact centre of mass, over the object's size (the
    mean of the samples, which weights by area, in brackets): Kitten 0.002
    (0.028), Fertility 0.006 (0.028), Yoga 0.010 (0.051), and with noise 0.01
    of the size after denoising 0.002, 0.006, 0.004.
    """
    points = np.asarray(points, dtype=np.float64)
    cell = cell_size(points)
    labels, origin = space_labels(points, cell)
    solid = labels != OUTSIDE
    eroded = ndimage.binary_erosion(solid, structure=np.ones((3, 3, 3), bool))
    cells = np.argwhere(eroded) if eroded.sum() >= min_cells else np.argwhere(labels == INSIDE)
    if len(cells) < min_cells:
        return None
    return origin + (cells.mean(axis=0) + 0.5) * cell
