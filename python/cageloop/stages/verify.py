"""Checks of the reported loops against the object itself, not the fit.

The loops are traced and tightened in the RBF offset field f, sampled on
the voxel grid. Both are approximations of the true distance to the
object: the RBF interpolates about a thousand surface samples and misses
parts thinner than their spacing, and the grid is trilinear between cells.
A loop that keeps f ≥ r can therefore pass closer than r to the object, or
through a thin wall that none of the RBF's centres lies on. So every loop
is checked against the object before it is ranked (:func:`verify_loops`).

Each loop is resampled so that
no two checked points are more than r/8 apart (a segment between checked
points cannot cross a wall without one of them lying within r/16 of it)
and its distance to the object is measured: to the exact triangle mesh
(the Rust BVH of :func:`exact_distance`, negative inside a
watertight mesh) for mesh input; to the nearest sample for a cloud, whose
samples scatter about the surface, so that the nearest of them lies up to
about twice the noise nearer than the surface (the tolerance grows by
that much). A loop closer than r less :func:`clearance_tolerance` is
repaired: the grid field near it is lowered
to the measured distance where that is smaller, and the loop is tightened
again in that corrected field; if it still does not keep the clearance it
is dropped. Every kept loop records its ``clearance``.

The rope test of stability (a loop the hull holds in place is no cage) is
:func:`cageloop.stages.loops.rope_test`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .. import _core
from .loops import LoopParams, is_loop, tighten
from .space import GraspingSpace

#: Checked points along a loop are at most this fraction of r apart.
CHECK_SPACING_FRACTION = 1 / 8

#: A cloud's loops may come this many times its estimated noise nearer its
#: samples than a mesh's loops may come to the mesh: the nearest of many
#: samples scattered about the surface lies nearer than the surface.
CLOUD_NOISE_ALLOWANCE = 2.0


def clearance_tolerance(r: float) -> float:
    """How much closer than the finger radius r (metres) a verified loop may
    come to the object: the smaller of 1 mm and 5% of r."""
    return min(0.001, 0.05 * r)


def resample_closed(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points (m, 3) along the closed polyline `points` (k, 3), its closing
    segment included, no two consecutive ones more than `spacing` metres
    apart; the given vertices are kept."""
    ring = np.vstack([points, points[:1]])
    seg = np.diff(ring, axis=0)
    counts = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / spacing).astype(int))
    starts = np.repeat(ring[:-1], counts, axis=0)
    steps = np.repeat(seg, counts, axis=0)
    frac = np.concatenate([np.arange(n) / n for n in counts])
    return starts + frac[:, None] * steps


def exact_distance(mesh: trimesh.Trimesh):
    """The exact closest-point query of `mesh` (Rust BVH over its
    triangles, built once): ``.closest(points (n, 3))`` gives (closest
    points (n, 3), distances (n,), face indices (n,)), metres. Why not
    trimesh.proximity.closest_point: 36× slower on Fertility's 10,000 faces,
    and it misses the nearest face for 2–3% of points round Fertility,
    Kitten and Yoga (distances up to 0.03 mm too long; this query agrees
    with brute force to 1e-12 m)."""
    return _core.MeshDistance(np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                              np.ascontiguousarray(mesh.faces, dtype=np.int64))


class ObjectClearance:
    """Distance (metres) from points to the object as the input gives it.

    Mesh input: the exact triangle mesh (signed, negative inside, when it is
    watertight). Cloud input: the nearest sample; ``allowance`` (metres,
    :data:`CLOUD_NOISE_ALLOWANCE` × the cloud's noise) is how much nearer
    than r less the tolerance a loop may then come. ``kind`` is ``"mesh"``
    or ``"cloud"``."""

    def __init__(self, obj):
        self.mesh = obj.mesh if obj.mesh is not None and len(obj.mesh.faces) else None
        if self.mesh is not None:
            self.kind = "mesh"
            self.exact = exact_distance(self.mesh)
            self.watertight = bool(self.mesh.is_watertight)
            self.allowance = 0.0
        else:
            self.kind = "cloud"
            self.tree = cKDTree(obj.points)
            noise = float((obj.cloud_info or {}).get("noise", 0.0) or 0.0)
            self.allowance = CLOUD_NOISE_ALLOWANCE * noise

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Distance (n,) from points (n, 3) to the object, metres."""
        points = np.asarray(points, float).reshape(-1, 3)
        if self.kind == "cloud":
            return self.tree.query(points, workers=-1)[0]
        dist = self.exact.closest(points)[1]
        if self.watertight:
            dist = np.where(self.mesh.contains(points), -dist, dist)
        return dist

    def clearance(self, loop_points: np.ndarray, r: float) -> float:
        """Smallest distance (m) of the closed polyline (k, 3) to the
        object, measured at points at most r/8 apart."""
        return float(self(resample_closed(loop_points, CHECK_SPACING_FRACTION * r)).min())


@dataclass(frozen=True)
class VerifyParams:
    """How failing loops are repaired.

    ``band_fraction``: grid cells within this many r of a failing loop get
    the measured distance where it is below the fit's value. ``levels``:
    resolution levels of the re-tightening (finest: half a voxel)."""

    band_fraction: float = 2.0
    levels: int = 2


def required_clearance(clearance: ObjectClearance, r: float) -> float:
    """Metres a verified loop keeps from the object as `clearance` measures
    it, for fingers of radius r: r less :func:`clearance_tolerance`, less
    a cloud's noise allowance."""
    return r - clearance_tolerance(r) - clearance.allowance


def verify_loops(loops: list, space: GraspingSpace, clearance: ObjectClearance, r: float,
                 p: LoopParams, min_length: float, params: VerifyParams = VerifyParams()) -> tuple:
    """Measure every loop's clearance (:meth:`ObjectClearance.clearance`)
    to the object for fingers of radius r (metres); repair those closer
    than :func:`required_clearance` (:func:`repair`), drop those the
    repair does not mend. Each kept loop gets ``clearance`` (m) and
    ``repaired`` (bool). Returns (kept loops in their order,
    {"repaired": n, "unverified": n})."""
    need = required_clearance(clearance, r)
    kept, counts = [], {"repaired": 0, "unverified": 0}
    failing = []
    for loop in loops:
        loop.clearance = clearance.clearance(loop.points, r)
        if loop.clearance < need:
            failing.append(loop)
    mended = repair(failing, space, clearance, r, p, min_length, params) if failing else {}
    for loop in loops:
        if loop.clearance >= need:
            kept.append(loop)
        elif id(loop) in mended:
            points, length, value = mended[id(loop)]
            loop.points, loop.length, loop.clearance, loop.repaired = points, length, value, True
            counts["repaired"] += 1
            kept.append(loop)
        else:
            counts["unverified"] += 1
    return kept, counts


def measure_clearances(loops: list, clearance: ObjectClearance, r: float) -> None:
    """Set each loop's ``clearance`` (m) to the object, fingers of radius r
    (metres), without repairing or dropping any (the surface baseline,
    whose loops are meant to hug the object)."""
    for loop in loops:
        loop.clearance = clearance.clearance(loop.points, r)


def corrected_space(space: GraspingSpace, loops: list, clearance: ObjectClearance, r: float,
                    params: VerifyParams) -> GraspingSpace:
    """A copy of `space` whose field, at the cells within
    ``params.band_fraction`` × r of a loop, is the smaller of the fit's
    value and the object's measured distance (the fit's offset r is kept,
    so {f ≥ r} then keeps r from the object there too)."""
    cells = space.cell_centres()
    near = np.zeros(len(cells), dtype=bool)
    tree = cKDTree(cells)
    reach = params.band_fraction * r + space.spacing
    for loop in loops:
        dense = resample_closed(loop.points, space.spacing)
        for rows in tree.query_ball_point(dense, reach):
            near[rows] = True
    field = space.field.copy().reshape(-1)
    rows = np.flatnonzero(near)
    # the fit is an offset of r at S_r: the measured distance replaces it
    # only where it is smaller, so the corrected field is never looser
    field[rows] = np.minimum(field[rows], clearance(cells[rows]) + clearance.allowance)
    return replace(space, field=field.reshape(space.shape), mask=space.mask)


def repair(loops: list, space: GraspingSpace, clearance: ObjectClearance, r: float, p: LoopParams,
           min_length: float, params: VerifyParams) -> dict:
    """The loops re-tightened in :func:`corrected_space` that now keep
    :func:`required_clearance` from the object and still enclose
    something: {id(loop): (points (k, 3), length m, clearance m)}."""
    fixed = corrected_space(space, loops, clearance, r, params)
    results = tighten(fixed, [l.points for l in loops], p.vertex_spacing_voxels * space.spacing, params.levels,
                      p, min_length)
    need = required_clearance(clearance, r)
    out = {}
    for loop, t in zip(loops, results):
        if not (is_loop(t) and t["converged"]):
            continue
        value = clearance.clearance(t["points"], r)
        if value >= need:
            out[id(loop)] = (np.asarray(t["points"]), float(t["length"]), value)
    return out
