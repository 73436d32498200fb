"""A checked cloud made ready for the offset fit: denoised, rid of its
stray points when very noisy, with oriented normals.

Noise. :func:`prepare` (used by :func:`cageloop.surface.load.load_surface`)
picks the neighbourhood size from the cloud's own noise
(:func:`cageloop.cloud.normals.neighbourhood_size`) and projects every
point onto its neighbourhood's plane
(:func:`cageloop.cloud.normals.project_to_planes`). On clouds the planner
warns about (noise above a quarter of r) the few points that projection
leaves far off the surface are then dropped
(:func:`cageloop.cloud.stray.stray_points`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.clouds import Cloud
from .normals import neighbourhood_size, noise_level, project_to_planes
from .orient import orient_by_propagation, orient_toward_viewpoints, orient_without_views
from .stray import stray_points


@dataclass
class Prepared:
    """A cloud made ready for the offset fit (:func:`prepare`).

    Attributes
    ----------
    points : (n, 3) float
        Denoised points (projected onto their neighbourhood planes).
    normals : (n, 3) float
        Unit normals, outward / toward the view points.
    neighbours : int
        Neighbourhood size used, points.
    normals_from : str
        ``"file"``, ``"viewpoints"``, ``"outside"`` (propagation, then
        checked point by point against the empty space outside the cloud:
        :mod:`cageloop.cloud.outside`) or ``"propagation"``.
    two_sided : (n,) bool or None
        Points on sheets with empty space on both sides (thin parts of a
        cloud without view points); the offset surface lies on both sides.
        None when the normals came from the file or the view points.
    noise : float
        The cloud's noise before denoising, metres (:func:`noise_level`).
    kept : (n,) bool or None
        Which of the cloud's points remain after the stray-point filter
        (:func:`stray_points`); None when it did not run (all remain).
    """

    points: np.ndarray
    normals: np.ndarray
    neighbours: int
    normals_from: str
    two_sided: np.ndarray | None = None
    noise: float = 0.0
    kept: np.ndarray | None = None


def prepare(cloud: Cloud, neighbours: int | None = None, seed: int = 0,
            stray_noise: float | None = None) -> Prepared:
    """Denoise a checked cloud and give it oriented normals.

    The neighbourhood size is ``neighbours`` or chosen from the cloud's own
    noise (:func:`neighbourhood_size`); every point is projected onto its
    neighbourhood plane (:func:`project_to_planes`). When the noise exceeds
    ``stray_noise`` (metres; None: never), neighbourhoods that are pieces
    of thin tubes take their normals from the tube's axis, the points
    denoising left off the surface are dropped (:func:`stray_points`) and
    ``kept`` (n,) says which of the cloud's points remain. Normals are the
    cloud's own when it has them, otherwise the planes' normals oriented
    toward the view points when known, else by propagation corrected by the
    empty space outside the cloud (:func:`orient_without_views`).
    """
    k = neighbours or neighbourhood_size(cloud.points, seed=seed)
    noise = noise_level(cloud.points, k, seed=seed)
    very_noisy = stray_noise is not None and noise > stray_noise
    points, normals = project_to_planes(cloud.points, k, tubes=very_noisy)
    kept = None
    if very_noisy:
        kept = ~stray_points(points)
        points, normals, cloud = points[kept], normals[kept], cloud.subset(kept)
    ready = _oriented(cloud, points, normals, k)
    ready.noise, ready.kept = noise, kept
    return ready


def _oriented(cloud: Cloud, points: np.ndarray, normals: np.ndarray, k: int) -> Prepared:
    """Denoised points (n, 3) with normals oriented as :func:`prepare` says."""
    if cloud.normals is not None:
        return Prepared(points, np.asarray(cloud.normals, dtype=np.float64), k, "file")
    if cloud.viewpoints is not None and cloud.view is not None:
        return Prepared(points, orient_toward_viewpoints(cloud.points, normals, cloud.viewpoints, cloud.view),
                        k, "viewpoints")
    if cloud.viewpoints is not None:  # view points without per-point views: they settle the overall sign
        normals = orient_by_propagation(points, normals)
        toward = orient_toward_viewpoints(points, normals, cloud.viewpoints)
        if np.einsum("ij,ij->i", toward, normals).mean() < 0:
            normals = -normals
        return Prepared(points, normals, k, "propagation")
    normals, part = orient_by_propagation(points, normals, with_parts=True)
    normals, two_sided, how = orient_without_views(points, normals, part)
    return Prepared(points, normals, k, how, two_sided)
