"""Simulated depth cameras: the paper's two-camera scan (§VI-C, Fig. 5a).

The paper scans an unknown object with two Xtion Pro depth cameras on
opposite sides (front and back) and plans on the fused, incomplete, noisy
cloud. Here a triangle mesh stands in for the object:

1. cameras on a ring around the object's bounding-box centre, at
   ``distance`` (default 0.8 m) and ``elevation`` above the horizontal
   (default 30°, looking down at the object as cameras on tripods beside a
   table do), evenly spaced in azimuth; the first is in front (−y side,
   looking toward +y), so two views are front and back;
2. a pinhole image of 640×480 pixels with a 58°×45° field of view
   (Xtion Pro / Kinect v1, focal length about 577 pixels); one ray through
   the centre of every pixel (``stride`` > 1 keeps every stride-th row and
   column, for speed only: the image stays 640×480) is cast against the
   mesh with trimesh (Embree through embreex when installed, else rtree:
   about 1 s and 15 s for a full view of the torus on a 2-core machine;
   only rays that meet the mesh's bounding sphere are cast);
3. returns are dropped when the angle between the ray and the surface
   normal exceeds ``max_incidence`` (default 75°: grazing returns are
   lost by structured-light sensors) or the depth is outside the sensor's
   range (default 0.5 – 4.0 m);
4. depth noise along the ray, Gaussian with the axial standard deviation
   of Nguyen, Izadi and Lovell (2012, "Modeling Kinect sensor noise for
   improved 3D reconstruction and tracking", 3DIMPVT), a structured-light
   model of the form a + b·(z − z₀)² in depth z plus an incidence term:

       σ_z(z, θ) = 0.0012 + 0.0019·(z − 0.4)² + 0.0001/√z · θ² / (π/2 − θ)²   [m]

   (1.5 mm at 0.8 m face-on, 2.8 mm more at 75°; Khoshelham and Elberink
   2012, Sensors 12:1437, measured the same quadratic growth, 1.4 mm at
   1 m), plus, for the paper's noise experiment, Gaussian depth noise of
   σ = ``noise`` × the object's size (longest bounding-box extent);
   lateral noise in the image plane from the same paper, (0.8 + 0.035·θ/(π/2 − θ))
   pixels × depth / focal length, i.e. 1.1 mm at 0.8 m face-on; disparity
   quantisation is not modelled;
5. normals estimated per view from the noisy points (PCA of the nearest
   neighbours, :func:`cageloop.cloud.normals.estimate_normals`) and turned toward
   that view's camera: a real sensor gives no normals either.

Everything is in metres and in the mesh's frame; the same seed gives the
same cloud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh

from ..cloud.constraints import plane_range
from ..cloud.normals import estimate_normals, neighbourhood_size
from ..cloud.orient import orient_toward_viewpoints
from ..cloud.table import fit_plane
from ..core.errors import CageloopInputError, check_seed, is_finite_number, is_whole_number
from ..io.clouds import Cloud

#: Image size (pixels) and field of view (degrees) of an Xtion Pro / Kinect v1.
IMAGE_SIZE = (640, 480)
FIELD_OF_VIEW = (58.0, 45.0)
#: Sensor range, metres.
DEPTH_RANGE = (0.5, 4.0)


@dataclass
class Camera:
    """A pinhole depth camera.

    Attributes
    ----------
    position : (3,) float
        Optical centre, metres (the view point).
    rotation : (3, 3) float
        World-from-camera rotation; columns are the camera's right, down and
        forward (optical axis) directions in the world (OpenCV convention).
    width, height : int
        Image size, pixels.
    fx, fy, cx, cy : float
        Focal lengths and principal point, pixels.
    near, far : float
        Depth range, metres (depth is measured along the optical axis).
    """

    position: np.ndarray
    rotation: np.ndarray
    width: int = IMAGE_SIZE[0]
    height: int = IMAGE_SIZE[1]
    fx: float = 0.0
    fy: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    near: float = DEPTH_RANGE[0]
    far: float = DEPTH_RANGE[1]

    @property
    def forward(self) -> np.ndarray:
        """Optical axis (3,), unit."""
        return self.rotation[:, 2]

    def rays(self, stride: int = 1) -> np.ndarray:
        """Unit ray directions (k, 3) in the world through the centres of
        every ``stride``-th pixel in both directions, row-major."""
        u = np.arange(0, self.width, stride) + 0.5
        v = np.arange(0, self.height, stride) + 0.5
        uu, vv = np.meshgrid(u, v)
        local = np.stack([(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], axis=-1)
        local = local.reshape(-1, 3)
        world = local @ self.rotation.T
        return world / np.linalg.norm(world, axis=1, keepdims=True)


def look_at(position, target, width: int = IMAGE_SIZE[0], height: int = IMAGE_SIZE[1],
            fov_deg=FIELD_OF_VIEW, depth_range=DEPTH_RANGE, up=(0.0, 0.0, 1.0)) -> Camera:
    """Camera at ``position`` (3,) whose optical axis passes through
    ``target`` (3,), image rows parallel to the horizontal (``up`` is the
    world's up), with horizontal × vertical field of view ``fov_deg``."""
    position = np.asarray(position, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - position
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down
        right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    fx = 0.5 * width / math.tan(math.radians(fov_deg[0]) / 2)
    fy = 0.5 * height / math.tan(math.radians(fov_deg[1]) / 2)
    return Camera(position, np.column_stack([right, down, forward]), int(width), int(height),
                  fx, fy, width / 2, height / 2, float(depth_range[0]), float(depth_range[1]))


def camera_ring(target, views: int = 2, distance: float = 0.8, elevation_deg: float = 30.0,
                up=(0.0, 0.0, 1.0), front=(0.0, -1.0, 0.0), **camera) -> list:
    """``views`` cameras evenly spaced in azimuth around ``target`` (3,), at
    ``distance`` (m) from it and ``elevation_deg`` above its horizontal
    plane (perpendicular to ``up``), all looking at it. The first is on the
    ``front`` side (default −y, with z up), so two views are front and back.
    Extra keywords go to :func:`look_at`."""
    target = np.asarray(target, dtype=np.float64)
    up, ahead = _frame(up, front)
    side = np.cross(up, ahead)
    el = math.radians(elevation_deg)
    cams = []
    for i in range(views):
        az = 2 * math.pi * i / views
        horizontal = math.cos(az) * ahead + math.sin(az) * side
        offset = distance * (math.cos(el) * horizontal + math.sin(el) * up)
        cams.append(look_at(target + offset, target, up=up, **camera))
    return cams


def _frame(up, front) -> tuple:
    """Unit ``up`` (3,) and the unit part of ``front`` (3,) perpendicular to it."""
    try:
        up = np.asarray(up, dtype=np.float64).reshape(3)
        front = np.asarray(front, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise CageloopInputError(f"up and front must be three numbers each (or 'z', '-y', ...), got {up!r} "
                                 f"and {front!r}") from None
    if not (np.isfinite(up).all() and np.linalg.norm(up) > 0):
        raise CageloopInputError(f"invalid up direction {up.tolist()}: expected a non-zero vector")
    up = up / np.linalg.norm(up)
    ahead = front - np.dot(front, up) * up
    if not (np.isfinite(ahead).all() and np.linalg.norm(ahead) > 1e-9 * max(np.linalg.norm(front), 1e-300)):
        raise CageloopInputError(
            f"invalid front direction {front.tolist()}: expected a vector not parallel to up {up.tolist()}")
    return up, ahead / np.linalg.norm(ahead)


#: Per-view normal neighbourhood of a scan, points: the default sensor's
#: noise at 0.8 m (about 2 mm axial and 1 mm lateral) exceeds the point
#: spacing (1.4 mm); on the torus 30 neighbours left a median normal error
#: of 8.6°, 60 leave 5.4° (120: 4.7°, but 5% of normals beyond 17°).
SCAN_NORMAL_NEIGHBOURS = 60


@dataclass
class NoiseModel:
    """Depth noise of a structured-light sensor, metres.

    Axial (along the ray): σ_z(z, θ) = a + b·(z − z0)² + c/√z · θ²/(π/2 − θ)²;
    lateral (in the image plane, each of two axes): σ_L(z, θ) = (l0 + l1·θ/(π/2 − θ))
    pixels × z / f. Defaults from Nguyen, Izadi and Lovell 2012 (Kinect v1):
    a = 1.2 mm, b = 1.9 mm/m², z0 = 0.4 m, c = 0.1 mm·√m, l0 = 0.8 px,
    l1 = 0.035 px. ``NoiseModel(0, 0, 0, 0, 0, 0)`` is a noiseless sensor.
    """

    a: float = 0.0012
    b: float = 0.0019
    z0: float = 0.4
    c: float = 0.0001
    l0: float = 0.8
    l1: float = 0.035

    def lateral(self, depth: np.ndarray, incidence: np.ndarray, focal: float) -> np.ndarray:
        """σ_L (k,) metres for depths (k,) metres, incidence angles (k,)
        radians and a focal length in pixels (1.1 mm at 0.8 m face-on for
        a 640-pixel, 58° camera)."""
        theta = np.minimum(np.asarray(incidence, dtype=np.float64), math.radians(89.0))
        pixels = self.l0 + self.l1 * theta / (math.pi / 2 - theta)
        return pixels * np.asarray(depth, dtype=np.float64) / float(focal)

    def sigma(self, depth: np.ndarray, incidence: np.ndarray) -> np.ndarray:
        """σ_z (k,) metres for depths (k,) metres and incidence angles (k,) radians."""
        theta = np.minimum(np.asarray(incidence, dtype=np.float64), math.radians(89.0))
        z = np.maximum(np.asarray(depth, dtype=np.float64), 1e-6)
        return self.a + self.b * (z - self.z0) ** 2 + self.c / np.sqrt(z) * theta**2 / (math.pi / 2 - theta) ** 2


@dataclass
class Scan:
    """A fused multi-view scan.

    Attributes
    ----------
    points : (n, 3) float
        Noisy surface points, metres, in the mesh's frame.
    normals : (n, 3) float
        Estimated unit normals, each turned toward its camera.
    view : (n,) int
        Index of the camera that recorded each point.
    cameras : list of Camera
    size : float
        The object's size used for ``noise`` (longest bounding-box extent), m.
    true_normals : (n, 3) float
        Face normals of the mesh at the noiseless hits (for measurements).
    support : (4,) float or None
        The table plane fitted to the table's returns (unit normal toward
        up, offset; :attr:`cageloop.io.clouds.Cloud.support`), None without a
        table.
    """

    points: np.ndarray
    normals: np.ndarray
    view: np.ndarray
    cameras: list
    size: float
    true_normals: np.ndarray = field(repr=False, default=None)
    support: np.ndarray | None = None

    @property
    def viewpoints(self) -> np.ndarray:
        """Camera positions (v, 3), metres."""
        return np.array([c.position for c in self.cameras], dtype=np.float64).reshape(-1, 3)

    def to_cloud(self) -> Cloud:
        """The scan as a :class:`cageloop.io.clouds.Cloud` with view points."""
        return Cloud(self.points, self.normals, self.viewpoints, self.view, "<scan>", self.support)


def render(mesh: trimesh.Trimesh, camera: Camera, stride: int = 1, max_incidence_deg: float = 75.0):
    """Noiseless returns of one camera.

    Returns
    -------
    points : (k, 3) float
        First hits of the pixel rays on the mesh, metres, in pixel order.
    depth : (k,) float
        Depth along the optical axis, metres.
    incidence : (k,) float
        Angle between the ray and the surface normal, radians.
    directions : (k, 3) float
        Unit ray directions.
    face_normals : (k, 3) float
        Unit normals of the faces hit, turned toward the camera.

    Returns beyond ``max_incidence_deg`` or outside the camera's depth range
    are dropped. Only rays that meet the mesh's bounding sphere are cast.
    """
    return _render(mesh, camera, stride, max_incidence_deg)[0]


def _render(mesh: trimesh.Trimesh, camera: Camera, stride: int, max_incidence_deg: float):
    """:func:`render`'s returns, and the unit directions of the pixel rays
    that met no face of the mesh (m, 3): what a table behind could return."""
    dirs = camera.rays(stride)
    centre = np.asarray(mesh.bounding_sphere.primitive.center, dtype=np.float64)
    radius = float(mesh.bounding_sphere.primitive.radius)
    to_centre = centre - camera.position
    along = dirs @ to_centre
    miss = float(to_centre @ to_centre) - along**2
    cast = np.nonzero((miss <= radius**2 * (1 + 1e-9)) & (along > -radius))[0]
    empty = (np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    if len(cast) == 0:
        return empty, dirs
    origins = np.broadcast_to(camera.position, (len(cast), 3))
    locations, ray_index, tri = mesh.ray.intersects_location(origins, dirs[cast], multiple_hits=False)
    if len(locations) == 0:
        return empty, dirs
    order = np.argsort(ray_index, kind="stable")  # pixel order: deterministic whatever the backend
    locations, ray_index, tri = locations[order], cast[ray_index[order]], tri[order]
    unblocked = np.ones(len(dirs), dtype=bool)
    unblocked[ray_index] = False
    d = dirs[ray_index]
    n = np.asarray(mesh.face_normals[tri], dtype=np.float64)
    cos = -np.einsum("ij,ij->i", d, n)
    n = np.where((cos < 0)[:, None], -n, n)  # open meshes: the back of a face can be seen
    incidence = np.arccos(np.clip(np.abs(cos), 0.0, 1.0))
    depth = (locations - camera.position) @ camera.forward
    keep = (incidence <= math.radians(max_incidence_deg)) & (depth >= camera.near) & (depth <= camera.far)
    return (locations[keep], depth[keep], incidence[keep], d[keep], n[keep]), dirs[unblocked]


#: Radius of the simulated table top round the object's footprint, metres.
TABLE_RADIUS = 0.5
#: Returns nearer the fitted table plane than this many times the table
#: fit's residual (RMS) are taken for table and dropped, as a plane
#: segmentation of a real scan drops them (the object's bottom millimetres
#: go with them).
TABLE_BAND = 3.0


def table_returns(camera: Camera, directions: np.ndarray, normal: np.ndarray, height: float, centre: np.ndarray,
                  max_incidence_deg: float):
    """Noiseless returns of the table top ``{x : normal·x = height}`` (a
    disc of :data:`TABLE_RADIUS` round ``centre`` (3,)) along the unit
    ``directions`` (m, 3) that met no part of the object. Returns points
    (k, 3), depth (k,), incidence (k,) and directions (k, 3) as
    :func:`render` does."""
    down = directions @ normal
    t = plane_range(camera.position, directions, np.append(normal, height))
    hit = (down < 0) & np.isfinite(t)
    points = camera.position + directions[hit] * t[hit, None]
    flat = points - centre - np.outer((points - centre) @ normal, normal)
    incidence = np.arccos(np.clip(-down[hit], 0.0, 1.0))
    depth = (points - camera.position) @ camera.forward
    keep = ((np.linalg.norm(flat, axis=1) <= TABLE_RADIUS) & (incidence <= math.radians(max_incidence_deg))
            & (depth >= camera.near) & (depth <= camera.far))
    return points[keep], depth[keep], incidence[keep], directions[hit][keep]


def scan_mesh(mesh: trimesh.Trimesh, views: int = 2, distance: float = 0.8, elevation_deg: float = 30.0,
              noise: float = 0.0, sensor: NoiseModel | None = None, stride: int = 1,
              max_incidence_deg: float = 75.0, normal_neighbours: int | None = None,
              seed: int = 0, up=(0.0, 0.0, 1.0), front=(0.0, -1.0, 0.0),
              cameras: list | None = None, table: float | None = None, cut_table: bool = True) -> Scan:
    """Scan a mesh with simulated depth cameras and fuse the views.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, metres.
    views : int
        Cameras on the ring (default 2: front and back); ignored when
        ``cameras`` is given.
    distance : float
        Camera to bounding-box centre, metres.
    elevation_deg : float
        Camera height above the centre's horizontal plane, degrees.
    noise : float
        Extra Gaussian depth noise, as a fraction of the object's size
        (longest bounding-box extent), e.g. 0.01 – 0.07 in the paper's Fig. 8.
    sensor : NoiseModel or None
        Axial sensor noise; None is the default Kinect-like model.
    stride : int
        Cast every stride-th pixel row and column (1: the full 640×480).
    max_incidence_deg : float
        Grazing returns beyond this angle are dropped.
    normal_neighbours : int or None
        Neighbourhood of the per-view normal estimation, points; None
        (default): :data:`SCAN_NORMAL_NEIGHBOURS`, or more when the view's
        noise asks for it (:func:`cageloop.cloud.normals.neighbourhood_size`).
    seed : int
        Seed of the noise.
    up, front : (3,) float
        The world's up (cameras are elevated toward it, image rows stay
        horizontal) and the side of the first camera (default z up, front
        on −y; OBJ models usually have y up and their front toward +z).
    cameras : list of Camera, optional
        Use these instead of a ring.
    table : float or None
        A table top this many metres below the object's lowest point along
        ``up`` (0: the object rests on it; a fixture's height when one holds
        it up), a disc of :data:`TABLE_RADIUS` round the object; None (the
        default): the object floats in empty space. The cameras see the
        table with the same noise; its plane is fitted to those returns
        (:func:`cageloop.cloud.table.fit_plane`) and recorded as the scan's ``support``, and
        returns within :data:`TABLE_BAND` times the fit's residual above it
        are dropped, as segmenting the table out of a real scan drops them.
        A fixture itself is not drawn.
    cut_table : bool
        With ``table``: False keeps the table's returns in the cloud, with
        their views and estimated normals, and records no support, as a
        raw scan holds them (:func:`cageloop.cloud.table.find_table` finds it).

    Raises CageloopInputError for invalid options or when no camera sees
    the object.
    """
    _check_options(views, distance, elevation_deg, noise, stride, max_incidence_deg, table, seed)
    _check_inputs(mesh, sensor, normal_neighbours)
    up, front = (parse_direction(d, what) if isinstance(d, str) else d for d, what in ((up, "up"), (front, "front")))
    sensor = NoiseModel() if sensor is None else sensor
    size = float(np.max(mesh.extents))
    target = np.asarray(mesh.bounds, dtype=np.float64).mean(axis=0)
    cams = cameras if cameras is not None else camera_ring(target, views, distance, elevation_deg, up, front)
    up = _frame(up, front if cameras is None else _any_side(up))[0]
    height = float((np.asarray(mesh.vertices) @ up).min()) - (table or 0.0)
    rng, table_rng = np.random.default_rng(seed), np.random.default_rng([seed, 1])
    seen, on_table = [], []
    for cam in cams:
        (hit, depth, incidence, dirs, face_n), free = _render(mesh, cam, stride, max_incidence_deg)
        seen.append((_noisy(cam, depth, incidence, dirs, noise * size, sensor, rng), face_n))
        if table is not None:
            _, t_depth, t_inc, t_dirs = table_returns(cam, free, up, height, target, max_incidence_deg)
            on_table.append(_noisy(cam, t_depth, t_inc, t_dirs, noise * size, sensor, table_rng))
    support, band = None, 0.0
    if table is not None and cut_table and sum(len(t) for t in on_table) >= 3:
        support, residual = fit_plane(np.vstack(on_table), up)
        band = TABLE_BAND * residual
    pts, nrm, views_of, true = [], [], [], []
    for i, (cam, (p, face_n)) in enumerate(zip(cams, seen)):
        if support is not None:
            above = p @ support[:3] - support[3] >= band  # the plane segmentation
            p, face_n = p[above], face_n[above]
        elif table is not None:  # raw: the table's returns stay
            p, face_n = np.vstack([p, on_table[i]]), np.vstack([face_n, np.tile(up, (len(on_table[i]), 1))])
        if len(p) < 3:
            continue
        k = normal_neighbours or max(SCAN_NORMAL_NEIGHBOURS, neighbourhood_size(p, seed=seed))
        n = estimate_normals(p, k)
        n = orient_toward_viewpoints(p, n, cam.position[None], np.zeros(len(p), dtype=int))
        pts.append(p)
        nrm.append(n)
        true.append(face_n)
        views_of.append(np.full(len(p), i, dtype=np.int64))
    if not pts:
        raise CageloopInputError(no_returns_message(size, distance if cameras is None else None, stride))
    return Scan(np.vstack(pts), np.vstack(nrm), np.concatenate(views_of), list(cams), size, np.vstack(true),
                support)


def no_returns_message(size: float, distance: float | None, stride: int = 1) -> str:
    """Why a scan has no points: the object's size (metres across) and the
    cameras' ``distance`` (metres; None for cameras the caller placed)
    against the sensor's :data:`DEPTH_RANGE`, and a ``stride`` above 1 that
    casts too few pixels. A mesh in millimetres read as metres, or a toy of
    2 mm, are the usual causes."""
    near, far = DEPTH_RANGE
    where = f" and the cameras stand {distance:.3g} m from its centre" if distance is not None else ""
    hint = "--size scales the mesh, --distance and --elevation move the cameras"
    if distance is not None and size > distance:
        hint = "is the mesh in millimetres? --size scales it"
    if stride > 1:
        hint = f"--stride {stride} casts only every {stride}th pixel row and column, a smaller one sees more; {hint}"
    return f"no camera sees the object: it is {size:.3g} m across{where}, the sensor measures {near}-{far} m; {hint}"


def _any_side(up) -> np.ndarray:
    """A direction not parallel to ``up`` (3,)."""
    up = np.asarray(up, dtype=np.float64).reshape(3)
    return np.eye(3)[int(np.argmin(np.abs(up)))]


def _noisy(cam: Camera, depth: np.ndarray, incidence: np.ndarray, dirs: np.ndarray, extra: float,
           sensor: "NoiseModel", rng) -> np.ndarray:
    """Points (k, 3) of returns at ``depth`` (k,) along unit ``dirs`` (k, 3)
    of ``cam``, with the sensor's axial noise (and ``extra`` metres of
    Gaussian depth noise) and its lateral noise in the image plane."""
    sigma = np.hypot(sensor.sigma(depth, incidence), extra)
    noisy = depth + sigma * rng.standard_normal(len(depth))
    cos_axis = dirs @ cam.forward  # depth / range along the ray
    p = cam.position + dirs * (noisy / cos_axis)[:, None]
    lateral = sensor.lateral(depth, incidence, 0.5 * (cam.fx + cam.fy))
    return p + (lateral[:, None] * rng.standard_normal((len(p), 2))) @ cam.rotation[:, :2].T


def _check_inputs(mesh, sensor, normal_neighbours) -> None:
    """Raise CageloopInputError unless `mesh` is a trimesh.Trimesh with
    faces, `sensor` None or a :class:`NoiseModel`, and `normal_neighbours`
    None or a whole number from 3 to 1000."""
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise CageloopInputError(f"scan_mesh needs a trimesh.Trimesh with faces (cageloop.io.meshes.load_mesh reads one), "
                                 f"got {type(mesh).__name__}")
    if sensor is not None and not isinstance(sensor, NoiseModel):
        raise CageloopInputError(f"sensor must be a cageloop.sim.scan.NoiseModel, got {type(sensor).__name__}")
    k = normal_neighbours
    if k is not None and not is_whole_number(k, 3, 1000):
        raise CageloopInputError(f"normal_neighbours must be a whole number from 3 to 1000, got {k!r}")


def _check_options(views, distance, elevation_deg, noise, stride, max_incidence_deg, table=None, seed=0) -> None:
    """Raise CageloopInputError for scan options out of range."""
    check_seed(seed)
    if not is_whole_number(views, 1, 64):
        raise CageloopInputError(f"views must be a whole number from 1 to 64, got {views!r}")
    if not (is_finite_number(distance) and distance > 0):
        raise CageloopInputError(f"invalid distance {distance!r}: expected a length > 0 in metres")
    if not (is_finite_number(elevation_deg) and -90 < elevation_deg < 90):
        raise CageloopInputError(f"invalid elevation {elevation_deg!r}: expected degrees between -90 and 90")
    if not (is_finite_number(noise) and 0 <= noise <= 1):
        raise CageloopInputError(f"invalid noise {noise!r}: expected a fraction of the object's size from 0 to 1")
    if not is_whole_number(stride, 1, 64):
        raise CageloopInputError(f"stride must be a whole number from 1 to 64, got {stride!r}")
    if not (is_finite_number(max_incidence_deg) and 0 < max_incidence_deg <= 90):
        raise CageloopInputError(f"invalid incidence limit {max_incidence_deg!r}: expected degrees in (0, 90]")
    if table is not None and not (is_finite_number(table) and 0 <= table <= 10):
        raise CageloopInputError(f"invalid table gap {table!r}: expected metres from 0 to 10 below the object")


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def parse_direction(text: str, what: str = "direction") -> np.ndarray:
    """A direction (3,) from ``"z"``, ``"-y"`` or ``"X,Y,Z"``; raises
    CageloopInputError for anything else or a zero vector."""
    word = str(text).strip().lower()
    sign = -1.0 if word.startswith("-") else 1.0
    if word.lstrip("+-") in _AXES:
        return sign * np.array(_AXES[word.lstrip("+-")])
    try:
        vec = np.array([float(v) for v in word.split(",")])
    except ValueError:
        vec = np.zeros(0)
    if vec.shape != (3,) or not np.isfinite(vec).all() or not np.linalg.norm(vec) > 0:
        raise CageloopInputError(f"invalid {what} {text!r}: expected x, y, z, -x, -y, -z or three numbers X,Y,Z")
    return vec / np.linalg.norm(vec)
