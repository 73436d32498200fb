"""Stage 4 (paper §IV-B Theorem 3): base points on S_r.

About 500 evenly spread points on S_r: surface samples pushed out by r along
their normals, kept only where no other part of the surface is closer than r,
thinned by farthest-point sampling and snapped onto {f = r} by Newton steps.
Theorem 3: a point where both principal curvatures of S_r are negative
(concave seen from outside) cannot determine a caging loop, so it is dropped.
Curvatures come from the RBF's analytic Hessian: the shape operator is
P·H·P/‖∇f‖ with P = I − n nᵀ, n = ∇f/‖∇f‖ (positive on convex parts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..core.spread import spread_subset
from ..surface.offset import OffsetField


@dataclass
class BasePoints:
    """Base points and what the curvature filter did.

    Attributes
    ----------
    points : (b, 3) float
        Kept base points on S_r, metres.
    curvatures : (b, 2) float
        Principal curvatures of S_r there, 1/m, larger first.
    dropped : int
        Candidates removed by Theorem 3 (both curvatures negative).
    candidates : int
        Points considered before the filter.
    """

    points: np.ndarray
    curvatures: np.ndarray
    dropped: int
    candidates: int


def principal_curvatures(f: OffsetField, points: np.ndarray) -> np.ndarray:
    """Principal curvatures (n, 2) of the level set of f through points (n, 3),
    larger first; positive where the surface is convex seen from outside."""
    _, g, hess = f.derivatives(points)
    gnorm = np.maximum(np.linalg.norm(g, axis=1), 1e-300)
    n = g / gnorm[:, None]
    proj = np.eye(3)[None] - n[:, :, None] * n[:, None, :]
    shape_op = proj @ hess @ proj / gnorm[:, None, None]
    vals, vecs = np.linalg.eigh(shape_op)
    # drop the eigenpair along the normal (eigenvalue 0 of the projected operator)
    normal_axis = np.argmax(np.abs(np.einsum("nij,ni->nj", vecs, n)), axis=1)
    keep = np.ones_like(vals, dtype=bool)
    keep[np.arange(len(vals)), normal_axis] = False
    tangent = vals[keep].reshape(-1, 2)
    return tangent[:, ::-1]


def base_points(f: OffsetField, points: np.ndarray, normals: np.ndarray, count: int = 500,
                seed: int = 0, two_sided: np.ndarray | None = None) -> BasePoints:
    """Choose base points.

    Parameters
    ----------
    f : OffsetField
    points, normals : (n, 3) float
        Dense oriented surface samples, metres.
    count : int
        Number of candidates before the curvature filter.
    two_sided : (n,) bool or None
        Samples on sheets, pushed out on both sides.
    """
    r = f.r
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    pushed = points + r * normals
    if two_sided is not None:
        pushed = np.vstack([pushed, (points - r * normals)[np.asarray(two_sided, dtype=bool)]])
    gap, _ = tree.query(pushed)
    clear = np.nonzero(gap >= r - spacing)[0]
    chosen = clear[spread_subset(pushed[clear], count, seed)]
    on_sr = f.project(pushed[chosen])
    kappa = principal_curvatures(f, on_sr)
    concave = np.all(kappa < 0.0, axis=1)
    return BasePoints(on_sr[~concave], kappa[~concave], int(concave.sum()), len(chosen))
