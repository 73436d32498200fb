"""Closing what no sensor saw: extra values and bounds of the offset field
round a cloud.

A scan from two sensors misses undersides and grazing parts;
:func:`far_field_constraints` and :func:`shadow_constraints` give the
offset fit extra values there so that S_r closes, and closes outside
rather than inside the true surface; :func:`free_space_bounds` holds the
fit away from the cells the cameras saw through.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..core.spread import spread_subset
from .normals import NORMAL_NEIGHBOURS, estimate_normals


def far_field_constraints(points: np.ndarray, count: int = 300, factor: float = 1.5,
                          fraction: float = 0.7) -> tuple:
    """Extra values of the offset field (:func:`cageloop.surface.offset.fit_offset_field`,
    ``constraints``) far outside a cloud, so that S_r closes where no sensor
    saw the surface.

    Without them the RBF's linear part decides the sign of f far away: under
    a torus scanned from above, f stays below r down to the grid's edge and
    no loop can pass under the tube (measured). ``count`` points on a sphere
    ``factor`` times the bounding sphere of the points (n, 3), centred on
    their box, each with ``fraction`` of its distance to the nearest point:
    less than the distance itself, so where samples are missing the fit
    closes the surface outside them rather than inside (with 1.0 the unseen
    underside of a two-view torus closed 5 mm inside the true surface).

    Returns (points (count, 3), values (count,)), metres.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, radius = (lo + hi) / 2, factor * np.linalg.norm(hi - lo) / 2
    i = np.arange(count) + 0.5
    polar = np.arccos(1 - 2 * i / count)
    azimuth = np.pi * (1 + 5**0.5) * i
    far = centre + radius * np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                                             np.cos(polar)])
    return far, fraction * cKDTree(points).query(far)[0]


def shadow_constraints(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray, depths,
                       count: int = 2000, seed: int = 0, support: np.ndarray | None = None) -> tuple:
    """Extra values of the offset field just behind the surfaces a scan saw,
    where no other sensor saw empty space: the unseen side of an object is
    assumed solid to those depths rather than guessed by the fit.

    A two-camera scan from above never sees undersides; the RBF then closes
    them with a flatter surface that lies inside the true one by several
    millimetres (measured on Kitten's tail: loops 6 mm from the true mesh
    for r = 12.5 mm). For ``count`` evenly spread points x of view c, points
    x + t·u (u the unit ray from c's view point through x, t in ``depths``,
    metres) get f = −t·cos θ (θ between u and the surface's normal,
    estimated from the local plane), unless another view saw them as empty:
    its own returns in that direction (within three times its angular
    point spacing) lie farther away, or it has none there (the point is
    outside its silhouette). With the `support` plane (4,) the object
    rests on, points below it are not solid object and get no value.

    Returns (points (m, 3), values (m,)), metres; empty arrays without views.
    """
    points = np.asarray(points, dtype=np.float64)
    view = np.asarray(view, dtype=np.int64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    chosen = spread_subset(points, min(count, len(points)), seed)
    normals = estimate_normals(points, NORMAL_NEIGHBOURS)[chosen]
    maps = view_maps(points, view, vps)
    out_p, out_v = [], []
    x, c_of = points[chosen], view[chosen]
    ray = x - vps[c_of]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", ray, normals))
    for t in depths:
        s = x + t * ray
        keep = ~seen_empty(s, maps, vps, t, own=c_of, support=support)
        if support is not None:
            keep &= s @ support[:3] - support[3] >= 0
        out_p.append(s[keep])
        out_v.append(-t * cos[keep])
    if not out_p:
        return np.zeros((0, 3)), np.zeros(0)
    return np.vstack(out_p), np.concatenate(out_v)


def view_maps(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray) -> list:
    """What each view of a scan saw: per view point (k, 3), a k-d tree of
    the unit directions to its returns among `points` (n, 3) (None with
    fewer than two), their ranges (metres) and the median angular spacing of
    neighbouring returns (radians)."""
    maps = []
    for c in range(len(viewpoints)):
        own = points[view == c] - viewpoints[c]
        ranges = np.linalg.norm(own, axis=1)
        dirs = own / np.maximum(ranges, 1e-300)[:, None]
        tree = cKDTree(dirs) if len(dirs) > 1 else None
        pitch = float(np.median(tree.query(dirs, k=2)[0][:, 1])) if tree is not None else 0.0
        maps.append((tree, ranges, pitch))
    return maps


def seen_empty(query: np.ndarray, maps: list, viewpoints: np.ndarray, margin, own=None,
               support: np.ndarray | None = None) -> np.ndarray:
    """Whether some view saw each query point (m, 3) as empty (m,) bool: its
    return in that direction (within three times its angular spacing) lies
    farther than the point plus `margin` (metres, scalar or (m,)), or it has
    none there (the point is outside its silhouette). `own` (m,) int: the
    view not to ask for each point (its own), or None to ask every view.
    With a `support` plane (4,) (:attr:`cageloop.io.clouds.Cloud.support`) a ray sees no
    farther than where it meets the plane: its table returns were dropped,
    and nothing beyond them was seen."""
    query = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    margin = np.broadcast_to(np.asarray(margin, dtype=np.float64), (len(query),))
    empty = np.zeros(len(query), dtype=bool)
    for c, (tree, ranges, pitch) in enumerate(maps):
        ask = np.ones(len(query), dtype=bool) if own is None else own != c
        if tree is None or not ask.any():
            continue
        rows = np.nonzero(ask)[0]
        to = query[rows] - viewpoints[c]
        dist = np.linalg.norm(to, axis=1)
        gap, nearest = tree.query(to / dist[:, None], distance_upper_bound=3 * pitch)
        hit = np.isfinite(gap)
        reach = np.full(len(rows), np.inf)
        reach[hit] = ranges[nearest[hit]]
        if support is not None:
            reach = np.minimum(reach, plane_range(viewpoints[c], to / dist[:, None], support))
        empty[rows[reach > dist + margin[rows]]] = True
    return empty


def plane_range(origin: np.ndarray, directions: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Distance (m,) from ``origin`` (3,) along the unit ``directions``
    (m, 3) to the plane (4,) (unit normal, offset), inf for rays that do not
    meet it ahead."""
    toward = directions @ plane[:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane[3] - origin @ plane[:3]) / toward
    return np.where(np.isfinite(t) & (t > 0), t, np.inf)


def free_space_bounds(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray, noise: float = 0.0,
                      cells: int = 48, band=(0.02, 0.12), support: np.ndarray | None = None) -> tuple:
    """Lower bounds of the distance to the object where the scan's cameras
    saw empty space: the object lies inside the cells no view saw through,
    so a cell that a view saw through is at least as far from its surface as
    from those cells.

    A scan from above sees nothing under an object, and the fit closes the
    unseen side far below it: the 21.5 mm thick pliers were a blob 50 mm
    thick in their fit, with no neck left for a loop, though the cameras'
    rays passed under their edges without a return. Cells (``cells`` along
    the longest extent of `points` (n, 3), over their box grown by
    ``band[1]`` of it) that some view saw through (:func:`seen_empty`,
    margin 1.5 cells and three times the cloud's `noise`, metres: a noisy
    return beyond the surface does not see through the object's skin) get
    the distance to the nearest cell that none did,
    less half a cell's diagonal; those with a bound within ``band``
    (fractions of the extent) are returned, in grid order. The fit uses the
    bounds it breaks (:func:`cageloop.surface.offset.fit_surface_offset`).

    With the `support` plane (4,) the scan rests on, no ray sees beyond it
    (:func:`seen_empty`), so the space under a resting object stays closed,
    and the object lies above it: cells more than half a cell below the
    plane count as empty too (the object's unseen underside ends at the
    table, not wherever the fit closes it).

    Returns (points (m, 3), bounds (m,)), metres; empty arrays without views.
    """
    from scipy.ndimage import distance_transform_edt

    points = np.asarray(points, dtype=np.float64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    if len(vps) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    extent = float(np.ptp(points, axis=0).max())
    voxel = extent / cells
    lo = points.min(axis=0) - band[1] * extent - voxel
    shape = tuple(int(k) for k in np.ceil((points.max(axis=0) + band[1] * extent + voxel - lo) / voxel) + 1)
    axes = [lo[a] + voxel * np.arange(shape[a]) for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    maps = view_maps(points, np.asarray(view, dtype=np.int64), vps)
    empty = seen_empty(centres, maps, vps, 1.5 * voxel + 3 * noise, support=support)
    if support is not None:
        empty |= centres @ support[:3] - support[3] < -0.5 * voxel
    empty = empty.reshape(shape)
    bound = (distance_transform_edt(empty) * voxel - 0.5 * math.sqrt(3) * voxel).reshape(-1)
    pick = np.nonzero(empty.reshape(-1) & (bound >= band[0] * extent) & (bound <= band[1] * extent))[0]
    return centres[pick], bound[pick]
