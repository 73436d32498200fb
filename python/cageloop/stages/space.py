"""Stage 3 (paper §IV-B Theorem 2, §VI): the grasping space G_r.

G_r = {f ≥ r} ∩ H_r on a voxel grid over the box of S_r, where H_r is the
convex hull of S_r grown by `hull_growth` voxels. The box is the object's
grown by r, and further on any side where a cloud's fit carries S_r beyond
it (:func:`grid_for_offset`). Growing matters: on convex
parts S_r and H_r coincide and G_r would have zero thickness there, so no
loop round a convex tube could close (measured, see the design notes).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..core.errors import CageloopInputError
from ..surface.offset import OffsetField

BYTES_PER_CELL = 48  # field + mask + neighbour table and marcher buffers for G_r (measured upper bound)


@dataclass
class GraspingSpace:
    """G_r on a regular grid.

    Attributes
    ----------
    origin : (3,) float
        Centre of cell (0, 0, 0), metres.
    spacing : float
        Voxel edge, metres.
    field : (nx, ny, nz) float
        f at the cell centres.
    mask : (nx, ny, nz) bool
        Cells in G_r.
    hull : (p, 4) float
        Grown hull as half-spaces [n, d], unit n, inside where n·x ≤ d.
    r : float
        The offset, metres.
    grown : (2, 3) int
        Cells added below (row 0) and above (row 1) the box of the object
        grown by r along each axis, because S_r reached that side
        (:func:`grid_for_offset`).
    max_level : float
        Upper bound of f in G_r: +∞ for the paper's embedding space, r plus
        a thin shell for the surface-loop baseline.
    keep_out : (q, 4) float
        Half-spaces [n, d] of the scene that the loops stay inside of
        (n·x ≤ d) besides the hull: the space above the table that keeps a
        finger of radius r off it (:func:`above_support`). The rope test
        leaves them out with the hull (the object, lifted, is off the
        table).
    """

    origin: np.ndarray
    spacing: float
    field: np.ndarray
    mask: np.ndarray
    hull: np.ndarray
    r: float
    max_level: float = float("inf")
    grown: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 3), dtype=int))
    keep_out: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))

    @property
    def constraints(self) -> np.ndarray:
        """(p + q, 4): the hull's half-spaces and the scene's, which a loop
        is tightened within."""
        return np.vstack([self.hull, self.keep_out])

    @property
    def shape(self) -> tuple:
        return self.mask.shape

    @property
    def voxel_count(self) -> int:
        return int(self.mask.sum())

    def cell_centres(self) -> np.ndarray:
        """Centres of all cells, (nx·ny·nz, 3), C order."""
        return _centres(self.origin, self.spacing, self.shape)


#: Cells added beyond the box of S_r on every side of the grid.
MARGIN_CELLS = 3


def cells_along_longest(resolution: int, margin_cells: int = MARGIN_CELLS) -> int:
    """Cells of :func:`grid_for`'s grid along the box's longest axis."""
    return resolution + 1 + 2 * margin_cells


def grid_for(bounds: np.ndarray, r: float, resolution: int, margin_cells: int = MARGIN_CELLS):
    """Origin, spacing and shape of a grid with `resolution` cells along the
    longest axis of the box of S_r (object bounds (2, 3) grown by r), plus
    `margin_cells` on every side."""
    lo = np.asarray(bounds[0], float) - r
    hi = np.asarray(bounds[1], float) + r
    spacing = float((hi - lo).max() / resolution)
    shape = np.ceil((hi - lo) / spacing).astype(int) + 1 + 2 * margin_cells
    origin = lo - margin_cells * spacing
    return origin, spacing, tuple(int(s) for s in shape)


#: Cells added at a time, as a fraction of the resolution, on a side of the
#: grid that S_r reaches, and at most in all (grid_for_offset).
GROWTH_STEP = 0.1
GROWTH_MAX = 1.0


def grid_for_offset(f: OffsetField, bounds: np.ndarray, resolution: int) -> tuple:
    """Origin, spacing and shape of :func:`grid_for`'s grid, with cells
    added on every side where S_r reaches the grid's outer layer (f < r
    there), and the cells added (2, 3) int (below, above each axis).

    A mesh's S_r lies within its box grown by r. A scan's fit does not: it
    guesses the unseen side, and under a two-camera scan from above its
    bottom can come out a centimetre below the true one (a flat ring 28 mm
    thick scanned from above: 11 mm, and S_r 15 mm below that box).
    Cut off by the grid, that guess became a wall down to the grid's edge,
    and no loop could pass under the object (the ring's loops through its
    hole were lost). The voxel stays the object's: cells are added, in
    steps of :data:`GROWTH_STEP` × `resolution` up to :data:`GROWTH_MAX` ×
    `resolution` per side, so a grid that does not leak is unchanged.
    """
    origin, spacing, shape = grid_for(bounds, f.r, resolution)
    check_memory(shape)
    step = max(1, int(round(GROWTH_STEP * resolution)))
    most = int(round(GROWTH_MAX * resolution))
    grown = np.zeros((2, 3), dtype=int)
    while True:
        at = origin - grown[0] * spacing
        size = np.asarray(shape) + grown.sum(axis=0)
        more = sides_reached(f, at, spacing, tuple(int(n) for n in size)) & (grown < most)
        if not more.any():
            return at, spacing, tuple(int(n) for n in size), grown
        grown += step * more


def sides_reached(f: OffsetField, origin: np.ndarray, spacing: float, shape: tuple) -> np.ndarray:
    """Which sides (2, 3) bool (low, high end of each axis) of the grid have
    a cell of their outer layer inside S_r's region (f < r)."""
    axes = [origin[a] + spacing * np.arange(n) for a, n in enumerate(shape)]
    out = np.zeros((2, 3), dtype=bool)
    for a in range(3):
        for end, index in ((0, 0), (1, shape[a] - 1)):
            layer = list(axes)
            layer[a] = axes[a][index:index + 1]
            cells = np.stack(np.meshgrid(*layer, indexing="ij"), axis=-1).reshape(-1, 3)
            out[end, a] = bool((f(cells) < f.r).any())
    return out


def check_memory(shape: tuple, limit_bytes: int | None = None) -> None:
    """Refuse grids whose buffers would not fit in (half the) memory."""
    cells = int(np.prod(shape))
    need = cells * BYTES_PER_CELL
    if limit_bytes is None:
        try:
            limit_bytes = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
        except (ValueError, OSError):
            limit_bytes = 8 << 30
    if need > limit_bytes:
        raise CageloopInputError(
            f"a grid of {shape[0]}x{shape[1]}x{shape[2]} cells needs about {need / 2**30:.1f} GiB, "
            f"more than the {limit_bytes / 2**30:.1f} GiB available: lower --resolution"
        )


def level_crossings(field: np.ndarray, level: float, origin: np.ndarray, spacing: float) -> np.ndarray:
    """Points (k, 3) where the sampled field crosses `level` along grid edges
    (linear interpolation): a sub-voxel sampling of S_r."""
    out = []
    for axis in range(3):
        a = np.moveaxis(field, axis, 0)
        f0, f1 = a[:-1], a[1:]
        hit = (f0 < level) != (f1 < level)
        idx = np.nonzero(hit)
        t = (level - f0[idx]) / (f1[idx] - f0[idx])
        ijk = np.stack(idx, axis=1).astype(float)
        ijk = np.insert(np.delete(ijk, 0, axis=1), axis, ijk[:, 0], axis=1)
        ijk[:, axis] += t
        out.append(origin + spacing * ijk)
    return np.vstack(out)


def hull_halfspaces(points: np.ndarray, growth: float, merge: float) -> np.ndarray:
    """Convex hull of points (k, 3) as half-spaces (p, 4), grown outward by
    `growth`; facets are merged by Qhull where their centrums lie within
    `merge` of the neighbouring facet (fewer planes, same hull within
    `merge`)."""
    try:
        hull = ConvexHull(points, qhull_options=f"Qt C{merge:.6g}")
    except (QhullError, ValueError) as exc:
        raise CageloopInputError(f"the offset surface has no volume ({str(exc).splitlines()[0]})") from None
    eq = np.unique(np.round(hull.equations, 12), axis=0)
    normals, offsets = eq[:, :3], eq[:, 3]
    return np.hstack([normals, (-offsets + growth + merge)[:, None]])


def above_support(support: np.ndarray | None, height: float) -> np.ndarray:
    """The half-space (1, 4) [n, d] of points at least `height` metres
    above the table `support` (4,) (unit normal n against gravity, offset
    d: the table top is n·x = d), written as −n·x ≤ −(d + height);
    (0, 4) when there is no table."""
    if support is None:
        return np.zeros((0, 4))
    n = np.asarray(support[:3], float)
    return np.append(-n, -(float(support[3]) + height))[None, :]


def build_grasping_space(f: OffsetField, bounds: np.ndarray, resolution: int = 50,
                         hull_growth: float = 1.5, shell_voxels: float | None = None,
                         keep_out: np.ndarray | None = None) -> GraspingSpace:
    """Sample f on the grid and form G_r.

    Parameters
    ----------
    f : OffsetField
        The fitted offset field (with its r).
    bounds : (2, 3) float
        Axis-aligned bounds of the object, metres.
    resolution : int
        Cells along the longest axis of the box of S_r.
    hull_growth : float
        How far the hull is grown, in voxels.
    shell_voxels : float, optional
        Restrict G_r to r ≤ f ≤ r + shell_voxels·voxel: loops then hug the
        surface, as the surface-constrained methods the paper compares
        with (Fig. 7). None: the paper's grasping space.
    keep_out : (q, 4) float, optional
        The scene's half-spaces (:attr:`GraspingSpace.keep_out`), cut from
        G_r and kept by every tightening. None: no scene.
    """
    keep_out = np.zeros((0, 4)) if keep_out is None else np.asarray(keep_out, float).reshape(-1, 4)
    origin, spacing, shape, grown = grid_for_offset(f, bounds, resolution)
    check_memory(shape)
    values = f(_centres(origin, spacing, shape)).reshape(shape)
    crossings = level_crossings(values, f.r, origin, spacing)
    if len(crossings) < 4:
        raise CageloopInputError("the offset surface S_r was not found on the grid: the object is degenerate")
    hull = hull_halfspaces(crossings, hull_growth * spacing, merge=0.25 * spacing)
    inside = _inside_hull(_centres(origin, spacing, shape), np.vstack([hull, keep_out])).reshape(shape)
    max_level = float("inf") if shell_voxels is None else f.r + float(shell_voxels) * spacing
    mask = (values >= f.r) & (values <= max_level) & inside
    return GraspingSpace(origin, spacing, values, mask, hull, f.r, max_level, grown, keep_out)



def _centres(origin, spacing, shape) -> np.ndarray:
    axes = [origin[a] + spacing * np.arange(n) for a, n in enumerate(shape)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _inside_hull(points: np.ndarray, hull: np.ndarray, chunk: int = 65536) -> np.ndarray:
    inside = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        inside[s:s + chunk] = np.all(p @ hull[:, :3].T <= hull[:, 3], axis=1)
    return inside


def level_surface(field: np.ndarray, origin: np.ndarray, spacing: float, level: float):
    """Triangles of the level set {f = level} of a grid of f at cell centres
    (marching cubes, scikit-image).

    field : (nx, ny, nz) float; origin : (3,) centre of cell (0, 0, 0), metres;
    spacing : voxel edge, metres. Returns (vertices (p, 3) metres, faces
    (q, 3) int), or None when the grid does not cross the level.
    """
    from skimage.measure import marching_cubes

    field = np.asarray(field, float)
    if field.ndim != 3 or min(field.shape) < 2 or not (field.min() < level < field.max()):
        return None
    verts, faces, _, _ = marching_cubes(field, level=level, spacing=(spacing,) * 3, allow_degenerate=False)
    return verts + np.asarray(origin, float), faces.astype(np.int64)
