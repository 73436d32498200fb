"""Stage 1, load: the object of any input as oriented surface samples.

Meshes are read by :func:`cageloop.io.meshes.load_mesh` (trimesh), point
clouds (PLY without faces, PCD, XYZ, NPY) by :mod:`cageloop.io.clouds`;
:func:`load_surface` takes either and gives the pipeline a
:class:`Surface`: samples of a mesh, or a cloud checked, denoised and
oriented (:mod:`cageloop.cloud`) with the extra values that close what no
sensor saw. Everything returned is in metres and in the input's own
frame: scaling is uniform about the origin of that frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..cloud.constraints import far_field_constraints, free_space_bounds, shadow_constraints
from ..cloud.prepare import prepare
from ..cloud.table import FindTable, without_table
from ..core.errors import CageloopInputError, check_seed, is_whole_number
from ..io.clouds import Cloud, check_cloud, is_cloud_file, plane_array, read_cloud
from ..io.meshes import LoadedObject, check_size, load_mesh
from ..io.shapes import DEFAULT_OBJECTS, default_object


@dataclass
class Surface:
    """What the pipeline needs of an object: oriented samples of its surface.

    Attributes
    ----------
    points : (n, 3) float
        Surface samples, metres, scaled input frame.
    normals : (n, 3) float
        Outward unit normals at the samples.
    bounds : (2, 3) float
        Axis-aligned bounds of the object, metres.
    scale : float
        Uniform factor applied to the input coordinates.
    source : str
        Path as given, ``"<mesh>"``, or a bundled shape name.
    kind : str
        ``"mesh"`` or ``"cloud"``.
    mesh : trimesh.Trimesh or None
        The cleaned, scaled mesh when the input was one.
    watertight : bool
    viewpoints : (v, 3) float or None
        Positions of the sensors that recorded a cloud, metres, scaled input
        frame, when the input says (a scan); None otherwise.
    constraints : tuple or None
        For clouds, extra values of the offset field that close what no
        sensor saw: (points (m, 3), values (m,)), metres (see
        :func:`cageloop.cloud.constraints.far_field_constraints` and
        :func:`cageloop.cloud.constraints.shadow_constraints`); None for meshes.
    two_sided : (n,) bool or None
        Samples on sheets with empty space on both sides (a cloud's thin
        parts, :func:`cageloop.cloud.orient.orient_without_views`): the offset
        surface lies on both sides of them. None: every sample one-sided.
    cloud_info : dict or None
        For clouds, how they were prepared: ``points`` read, ``neighbours``
        (denoising and normals), ``noise`` (metres, before denoising:
        :func:`cageloop.cloud.normals.noise_level`), ``stray_filter`` (whether
        :func:`cageloop.cloud.stray.stray_points` ran) and the ``strays`` it
        dropped, ``normals_from``, ``two_sided`` samples, ``far_field`` and
        ``shadow`` constraints and ``free_space`` bounds.
    free_space : tuple or None
        For scans, lower bounds of the distance to the object where the
        cameras saw empty space: (points (m, 3), bounds (m,)), metres
        (:func:`cageloop.cloud.constraints.free_space_bounds`); the fit holds to those
        it would break. None otherwise.
    support : (4,) float or None
        The table the object stands on (or is held above), metres, scaled
        input frame: unit normal against gravity and offset, the object in
        ``n·x ≥ offset`` (:attr:`cageloop.io.clouds.Cloud.support`); a cloud's
        own, or the plan's ``table_height``. None: no table known.
    """

    points: np.ndarray
    normals: np.ndarray
    bounds: np.ndarray
    scale: float
    source: str
    kind: str
    mesh: trimesh.Trimesh | None = None
    watertight: bool = False
    viewpoints: np.ndarray | None = None
    constraints: tuple | None = None
    two_sided: np.ndarray | None = None
    cloud_info: dict | None = None
    free_space: tuple | None = None
    support: np.ndarray | None = None

    def turned(self, rotation: np.ndarray) -> "Surface":
        """The same object turned by `rotation` (3, 3) about the origin:
        samples, normals, mesh, view points, constraints, free-space bounds
        and support plane alike; bounds recomputed."""
        rotation = np.asarray(rotation, float)
        if np.allclose(rotation, np.eye(3)):
            return self
        turn = lambda a: None if a is None else np.asarray(a, float) @ rotation.T  # noqa: E731
        mesh = None
        if self.mesh is not None:
            mesh = self.mesh.copy()
            mesh.apply_transform(np.block([[rotation, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
        points = turn(self.points)
        corners = mesh.vertices if mesh is not None else points
        bounds = np.array([corners.min(axis=0), corners.max(axis=0)])
        constraints = None if self.constraints is None else (turn(self.constraints[0]), self.constraints[1])
        free = None if self.free_space is None else (turn(self.free_space[0]), self.free_space[1])
        support = None if self.support is None else np.append(rotation @ self.support[:3], self.support[3])
        return dataclasses.replace(self, points=points, normals=turn(self.normals), bounds=bounds, mesh=mesh,
                                   viewpoints=turn(self.viewpoints), constraints=constraints, free_space=free,
                                   support=support)


def mesh_surface(loaded: LoadedObject, count: int, seed: int, support=None) -> Surface:
    """Surface of a loaded mesh: `count` area-uniform seeded samples with
    their face normals; `support` (4,), the table's plane in the input
    frame (scaled here with the mesh), or None."""
    if isinstance(support, FindTable):
        raise CageloopInputError("the table is found in a point cloud only: give a mesh's table as a height")
    mesh = loaded.mesh
    pts, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return Surface(np.asarray(pts, float), np.asarray(mesh.face_normals[faces], float),
                   np.asarray(mesh.bounds, float), loaded.scale, loaded.source, "mesh", mesh,
                   loaded.watertight, support=_scaled_plane(support, loaded.scale))


def _scaled_plane(plane, scale: float) -> np.ndarray | None:
    """A plane (4,) (unit normal, offset) of the input frame in the frame
    scaled uniformly about the origin by `scale`."""
    if plane is None:
        return None

    plane = plane_array(plane)
    if plane is None:
        raise CageloopInputError("support must be a table's plane: four finite numbers, a normal against gravity "
                                 "and an offset")
    return np.append(plane[:3], plane[3] * scale)


#: Depths behind the seen surface of a scan assumed solid when no other view
#: saw them empty, as fractions of the object's size (shadow_constraints).
SHADOW_DEPTHS = np.array([0.03, 0.06])
#: Seen points behind which shadow constraints are placed (each depth).
SHADOW_COUNT = 500


def cloud_surface(cloud, size: float | None = None, count: int = 20000, seed: int = 0,
                  stray_noise: float | None = None, support=None, free_space: bool | None = None) -> Surface:
    """Surface of a point cloud (:class:`cageloop.io.clouds.Cloud`).

    The cloud is checked (:func:`cageloop.io.clouds.check_cloud`: enough
    distinct, finite points spanning three dimensions, normals of non-zero
    length), scaled like a mesh (uniformly about the origin so that the
    longest bounding-box extent is ``size``; view points too), denoised by
    projection onto neighbourhood planes sized to its noise and given
    normals when it has none (estimated from those neighbourhoods, oriented
    toward its view points, else by propagation: :func:`cageloop.cloud.prepare.prepare`),
    rid of the points denoising left off the surface when its noise exceeds
    ``stray_noise`` (metres; :func:`cageloop.cloud.stray.stray_points`), given the
    offset fit's ``constraints`` (far field always, shadows when it says
    which view point saw each point), and thinned to a seeded random
    subset of ``count`` points when larger. ``bounds`` are those of all its
    points as read. ``support`` (4,), a table's plane in the cloud's frame,
    replaces the one the cloud records (:attr:`cageloop.io.clouds.Cloud.support`);
    :class:`cageloop.cloud.table.FindTable` finds the table in the cloud and cuts
    it out (:func:`cageloop.cloud.table.find_table`).

    ``free_space``: whether a scan bounds f from below where its cameras
    saw empty space (:func:`cageloop.cloud.constraints.free_space_bounds`; never for
    clouds noisy enough to have their strays filtered): None (default) for
    scans that record the support they rest on
    (:attr:`cageloop.io.clouds.Cloud.support`), True for every scan, False for
    none. A scan without its support cannot tell the space under a resting
    object from space it saw through: the rays passing under a mug's rim
    would open the space under it, where the table is, and its best loop
    would pass under it (docs/results/table1.md; docs/results/noise.md,
    "Free space seen by the cameras").
    """

    check_size(size)
    cloud, cut, scale = _placed_cloud(cloud, size, support, seed)
    bounds = np.array([cloud.points.min(axis=0), cloud.points.max(axis=0)])
    ready = prepare(cloud, seed=seed, stray_noise=stray_noise)
    points, normals, two_sided = ready.points, ready.normals, ready.two_sided
    constraints = [far_field_constraints(points)]
    sensed, bounds_seen = _sensor_constraints(cloud, ready, seed, free_space)
    constraints += sensed
    info = {"points": int(len(cloud.points)), "neighbours": int(ready.neighbours), "noise": float(ready.noise),
            "stray_filter": ready.kept is not None,
            "strays": int(0 if ready.kept is None else np.count_nonzero(~ready.kept)),
            "normals_from": ready.normals_from,
            "two_sided": int(0 if two_sided is None else np.count_nonzero(two_sided)),
            "far_field": int(len(constraints[0][1])),
            "shadow": int(len(constraints[1][1])) if len(constraints) > 1 else 0,
            "free_space": 0 if bounds_seen is None else int(len(bounds_seen[1])),
            "support": None if cloud.support is None else [float(v) for v in cloud.support],
            "table_cut": cut}
    constraints = (np.vstack([c[0] for c in constraints]), np.concatenate([c[1] for c in constraints]))
    if len(points) > count:
        pick = np.sort(np.random.default_rng(seed).choice(len(points), count, replace=False))
        points, normals = points[pick], normals[pick]
        two_sided = None if two_sided is None else two_sided[pick]
    if two_sided is not None and not two_sided.any():
        two_sided = None
    return Surface(points, normals, bounds, scale, cloud.source, "cloud", None, False,
                   cloud.viewpoints, constraints, two_sided, info, bounds_seen, cloud.support)


def _placed_cloud(cloud, size: float | None, support, seed: int) -> tuple:
    """(cloud, cut, scale): the cloud checked, with its table found and cut
    out (``support`` a :class:`cageloop.cloud.table.FindTable`; ``cut`` the
    points removed) or replaced by ``support`` (4,), and scaled uniformly
    about the origin so its longest extent is ``size`` (view points and
    table plane too)."""

    cut = 0
    if isinstance(support, FindTable):
        cloud, cut = without_table(check_cloud(cloud), support.up, seed)
    elif support is not None:
        cloud = dataclasses.replace(cloud, support=support)
    cloud = check_cloud(cloud)
    scale = 1.0 if size is None else float(size) / float(np.ptp(cloud.points, axis=0).max())
    if scale != 1.0:
        cloud.points = cloud.points * scale
        if cloud.viewpoints is not None:
            cloud.viewpoints = cloud.viewpoints * scale
        cloud.support = _scaled_plane(cloud.support, scale)
    return cloud, cut, scale


def _sensor_constraints(cloud, ready, seed: int, free_space: bool | None = None) -> tuple:
    """(constraints, free_space) of a scan that says which view point saw
    each point: the shadow constraints just behind what the cameras saw (a
    list of one (points, values) pair) and, where `free_space` says so (as
    for :func:`cloud_surface`), the free-space bounds of f along the
    cameras' rays (else None). Neither for other clouds (an empty list,
    None). `ready` is :func:`cageloop.cloud.prepare.prepare`'s result for `cloud`."""
    if cloud.viewpoints is None or cloud.view is None:
        return [], None
    points = ready.points
    view = cloud.view if ready.kept is None else cloud.view[ready.kept]
    extent = float(np.ptp(points, axis=0).max())
    shadow = shadow_constraints(points, view, cloud.viewpoints, SHADOW_DEPTHS * extent, SHADOW_COUNT, seed,
                                cloud.support)
    see_through = cloud.support is not None if free_space is None else free_space
    bounds = None
    if see_through and ready.kept is None:  # depths too noisy to filter are too noisy to see through
        bounds = free_space_bounds(points, view, cloud.viewpoints, ready.noise, support=cloud.support)
    return [shadow], bounds


def _check_sampling(count, seed) -> None:
    """Refuse a sample `count` that is not a whole number from 1 to 10⁷, or
    a `seed` that is not a whole number ≥ 0."""
    if not is_whole_number(count, 1, 10_000_000):
        raise CageloopInputError(f"count must be a whole number of samples from 1 to 10000000, got {count!r}")
    check_seed(seed)


def load_surface(source, size: float | None = None, count: int = 20000, seed: int = 0,
                 stray_noise: float | None = None, support=None, free_space: bool | None = None) -> Surface:
    """The object of any supported input as a :class:`Surface`.

    ``source`` is a mesh file, a point-cloud file (PLY without faces, PCD,
    XYZ, NPY; see :mod:`cageloop.io.clouds`), a ``trimesh.Trimesh``, a
    :class:`cageloop.io.clouds.Cloud`, a ``trimesh.PointCloud``, an array of
    points (n, 3) or points and normals (n, 6), or the name of a bundled
    shape (torus, sphere, mug) when no file of that name exists. Meshes give
    ``count`` area-uniform samples (``kind="mesh"``), clouds their own points
    (``kind="cloud"``, at most ``count`` of them, ``mesh=None``, without
    stray points when noisier than ``stray_noise`` metres: :func:`cloud_surface`).
    ``support`` (4,): the plane of the table the object stands on, in the
    input frame (:attr:`Surface.support`; for a cloud it replaces the one
    the cloud records). ``free_space``: whether a scan's fit holds to the
    space its cameras saw empty (:func:`cloud_surface`).
    """

    _check_sampling(count, seed)
    if isinstance(source, str) and source in DEFAULT_OBJECTS and not Path(source).exists():
        loaded = load_mesh(default_object(source), size=size)
        loaded.source = source
        return mesh_surface(loaded, count, seed, support)
    if isinstance(source, Cloud):
        return cloud_surface(source, size, count, seed, stray_noise, support, free_space)
    if isinstance(source, trimesh.PointCloud):
        return cloud_surface(Cloud(np.asarray(source.vertices, dtype=np.float64)), size, count, seed, stray_noise,
                             support, free_space)
    if isinstance(source, np.ndarray):
        if source.ndim != 2 or source.shape[1] not in (3, 6):
            raise CageloopInputError(f"cannot use an array of shape {source.shape}: expected N×3 or N×6")
        if not np.issubdtype(source.dtype, np.number) or np.iscomplexobj(source):
            raise CageloopInputError(f"cannot use an array of {source.dtype}: expected real numbers")
        array = np.asarray(source, dtype=np.float64)
        return cloud_surface(Cloud(array[:, :3], array[:, 3:] if array.shape[1] == 6 else None),
                             size, count, seed, stray_noise, support, free_space)
    if is_cloud_file(source):
        check_size(size)
        return cloud_surface(read_cloud(source), size, count, seed, stray_noise, support, free_space)
    return mesh_surface(load_mesh(source, size=size), count, seed, support)
