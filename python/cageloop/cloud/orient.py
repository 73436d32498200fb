"""The signs of a cloud's normals.

- Toward the view point that recorded each point when the cloud came from
  a scan and says which view point saw each point, as PCL's
  ``flipNormalTowardsViewpoint`` does (:func:`orient_toward_viewpoints`);
- otherwise by Hoppe et al.'s global method (:func:`orient_by_propagation`):
  the sign is propagated over the minimum spanning tree of the
  k-nearest-neighbour graph weighted by 1 − |nᵢ·nⱼ| (``scipy.sparse.csgraph``),
  from the point of each connected part farthest from the cloud's centre,
  whose normal is turned away from it. Like every propagation method it
  can fail across parts thinner than the neighbourhood (both sides look
  like one sheet), and one wrong seed turns a whole part inside out; so
  the result is checked against the empty space around the cloud
  (:mod:`cageloop.cloud.outside`, a flood fill on a voxel grid:
  :func:`orient_without_views`): each part takes the sign most of its
  points ask for, every point that sees the inside behind it and the
  outside ahead its own, and points with empty space on both sides and no
  far face (sheets thinner than the noise) become two-sided
  (:attr:`cageloop.cloud.prepare.Prepared.two_sided`: the offset surface
  lies on both sides). When a file lists view points but not which saw
  each point, their majority vote settles the overall sign instead
  (:func:`cageloop.cloud.prepare.prepare`).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from .outside import classify_sides


def orient_toward_viewpoints(points: np.ndarray, normals: np.ndarray, viewpoints: np.ndarray,
                             view: np.ndarray | None = None) -> np.ndarray:
    """Normals (n, 3) flipped so each faces its view point.

    ``view`` (n,) gives the index into ``viewpoints`` (v, 3) of the sensor
    that recorded each point; without it each point uses the nearest view
    point (right for most points of a scan, not for all: :func:`cageloop.cloud.prepare.prepare`
    then prefers propagation)."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    if view is None:
        view = np.argmin(np.linalg.norm(points[:, None, :] - vps[None, :, :], axis=2), axis=1)
    facing = np.einsum("ni,ni->n", vps[np.asarray(view)] - points, normals)
    return np.where((facing < 0)[:, None], -normals, normals)


def orient_by_propagation(points: np.ndarray, normals: np.ndarray, k: int = 10, with_parts: bool = False):
    """Consistently oriented normals (n, 3), outward, by Hoppe et al.'s
    minimum-spanning-tree propagation (1992) over the k-nearest-neighbour
    graph with weights 1 − |nᵢ·nⱼ|.

    In every connected part of the graph the point farthest from the
    cloud's centre gets the normal pointing away from the centre, and the
    sign travels along the tree from there (flip where nᵢ·nⱼ < 0). With
    ``with_parts`` it also returns the label (n,) of each point's part."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64).copy()
    n = len(points)
    k = int(min(k + 1, n))
    _, idx = cKDTree(points).query(points, k=k)
    rows = np.repeat(np.arange(n), k - 1)
    cols = idx[:, 1:].ravel()
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-6
    graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)  # symmetric: an edge if either is a neighbour of the other
    tree = minimum_spanning_tree(graph)
    tree = tree + tree.T
    parts, label = connected_components(tree, directed=False)
    centre = points.mean(axis=0)
    far = np.linalg.norm(points - centre, axis=1)
    flip = np.zeros(n, dtype=bool)
    for part in range(parts):
        members = np.nonzero(label == part)[0]
        seed = members[np.argmax(far[members])]
        flip[seed] = np.dot(normals[seed], points[seed] - centre) < 0
        order, pred = breadth_first_order(tree, seed, directed=False, return_predecessors=True)
        agree = np.einsum("ij,ij->i", normals[order[1:]], normals[pred[order[1:]]]) >= 0
        for i, p, same in zip(order[1:].tolist(), pred[order[1:]].tolist(), agree.tolist()):
            flip[i] = flip[p] if same else not flip[p]
    oriented = np.where(flip[:, None], -normals, normals)
    return (oriented, label) if with_parts else oriented


#: A cloud without an inside is read as a sheet (two-sided) when at least
#: this fraction of its points have empty space on both sides.
SHEET_FRACTION = 0.5


def orient_without_views(points: np.ndarray, propagated: np.ndarray, part: np.ndarray | None = None) -> tuple:
    """Normals (n, 3), two-sided mask (n,) and how they were found, for a
    cloud (n, 3) that says nothing of its sensors, from normals (n, 3)
    oriented by propagation (:func:`orient_by_propagation`; ``part`` (n,)
    labels its parts, None: one part), checked against the empty space
    around the cloud (:mod:`cageloop.cloud.outside`).

    When the cloud encloses an inside, each part of the propagation takes
    the sign most of its decided points ask for (the propagation alone
    turned Tucano inside out from one wrong seed: 93% of its normals
    flipped at noise 0.01; after this 7%), and then
    every decided point its own sign. Points on sheets with empty space on
    both sides are two-sided. A cloud that encloses nothing but is a sheet
    at most of its points (a thin object such as tweezers under noise) has
    those points two-sided and keeps the propagated signs. Otherwise (a
    partial cloud) the propagated normals stand.
    """
    part = np.zeros(len(points), dtype=np.int64) if part is None else np.asarray(part, dtype=np.int64)
    sides = classify_sides(points, propagated)
    if not sides.enclosed:
        if sides.both_outside.mean() >= SHEET_FRACTION:
            return propagated, sides.two_sided, "outside"
        return propagated, np.zeros(len(points), dtype=bool), "propagation"
    one_sided = sides.decided & ~sides.two_sided
    votes = np.bincount(part[one_sided], weights=np.where(sides.flip[one_sided], 1.0, -1.0),
                        minlength=part.max() + 1)
    flip = (votes > 0)[part]  # the part's majority wants the other sign
    flip[one_sided] = sides.flip[one_sided]
    return np.where(flip[:, None], -propagated, propagated), sides.two_sided, "outside"
