"""The world the hand moves in: which way is up, the table the object rests
on, and other obstacles.

World frame. A mesh file has no agreed up axis: CAD and most mesh formats
are Z-up by habit, glTF is Y-up by its specification. :func:`rest_rotation`
turns the object so that its *up* is +z (gravity −z): ``"z"``, ``"-y"``, …
name the file's axis that points up; ``"auto"`` keeps the file's own
convention when the object can rest that way up (Z-up first, then Y-up;
Y-up first for GLB) and otherwise takes its most probable resting pose
(``trimesh.poses.compute_stable_poses``); ``"none"`` keeps the file's frame
as it is, with no table, as the paper's free-floating objects. The turn is
about the file's origin (no translation), so the world frame is the file's
frame turned, and the plan records it (``object.transform``).

Scene. :class:`Scene` holds the support plane (the table top, the object on
its side ``n·x ≥ d``) and obstacle meshes, in the world frame. The
planner's interference check (:func:`scene_conflict`) keeps every sample
of the hand, open along its whole approach and wrapped at the grasp, at
least :data:`SCENE_MARGIN` from them; :func:`path_conflict` keeps the open
hand's approach clear of the object itself. The simulator checks the same
things with the same functions, so a grasp the planner calls feasible is
not refused there for meeting the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh

from .._core import MeshDistance
from ..core.errors import CageloopInputError

#: metres the open hand travels along −Dir1 from the pre-grasp to the grasp.
APPROACH = 0.10
#: hand samples nearer than this (metres, beyond their capsule radius) to
#: the table or an obstacle meet it.
SCENE_MARGIN = 0.002
#: the open fingers may graze the object this deep (metres) on the way in;
#: the physics judges contact below it.
PATH_TOLERANCE = 0.006
#: poses checked along the approach, the grasp pose included.
APPROACH_STEPS = 11

UP_AXES = {"x": (1, 0, 0), "-x": (-1, 0, 0), "y": (0, 1, 0), "-y": (0, -1, 0), "z": (0, 0, 1), "-z": (0, 0, -1)}
UP_CHOICES = ("auto", "none", *UP_AXES)

#: a pose is a rest when tipping the object this many degrees, any way,
#: does not lower its centre of mass (above its lowest point) by more than
#: REST_TOLERANCE of its size: a base, a face, or a sphere's neutral
#: balance rests; a torus standing on its rim (1.2% lower at 15°) or an
#: egg on its tip (1.5%) falls. At 15° a faceted sphere's own facets (a
#: 10 mm one of cageloop.io.shapes.sphere) stay within the tolerance.
TIP_DEGREES = 15.0
REST_TOLERANCE = 0.005


def check_up(up) -> str:
    """The ``up`` option, lower case, or CageloopInputError."""
    text = str(up).strip().lower() if up is not None else "none"
    if text not in UP_CHOICES:
        raise CageloopInputError(f"up must be one of {', '.join(UP_CHOICES)}, got {up!r}")
    return text


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector a (3,) to unit vector b (3,)."""
    a, b = np.asarray(a, float) / np.linalg.norm(a), np.asarray(b, float) / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = float(np.linalg.norm(axis)), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        helper = np.eye(3)[np.argmin(np.abs(a))]
        axis = np.cross(a, helper)
        return trimesh.transformations.rotation_matrix(math.pi, axis)[:3, :3]
    return trimesh.transformations.rotation_matrix(math.atan2(s, c), axis / s)[:3, :3]


def centre_height(mesh: trimesh.Trimesh, rotation: np.ndarray) -> float:
    """Height (m) of the centre of mass of `mesh` turned by `rotation`
    (3, 3) above its lowest point."""
    com = rotation @ (mesh.center_mass if mesh.is_volume else mesh.centroid)
    return float(com[2] - (mesh.vertices @ rotation.T)[:, 2].min())


def rests_upright(mesh: trimesh.Trimesh, rotation: np.ndarray) -> bool:
    """Whether `mesh` turned by `rotation` (3, 3) rests on a table under
    gravity −z: no tip by :data:`TIP_DEGREES` about a horizontal axis
    lowers its centre of mass by more than :data:`REST_TOLERANCE` of its
    size (a local minimum of its potential energy, or a neutral one)."""
    size = float(np.ptp(mesh.vertices, axis=0).max())
    height = centre_height(mesh, rotation)
    for axis in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (1, 1, 0), (1, -1, 0), (-1, 1, 0), (-1, -1, 0)):
        tip = trimesh.transformations.rotation_matrix(math.radians(TIP_DEGREES), axis)[:3, :3]
        if centre_height(mesh, tip @ rotation) < height - REST_TOLERANCE * size:
            return False
    return True


def file_type_of(source) -> str | None:
    """The file type (suffix, lower case, no dot) of a source path, or None."""
    if not isinstance(source, str):
        return None
    suffix = source.rsplit(".", 1)[-1].lower() if "." in source else ""
    return suffix or None


def rest_rotation(mesh: trimesh.Trimesh, up: str, file_type: str | None = None) -> tuple:
    """(rotation (3, 3) from the file's frame to the world frame, how) for the
    ``up`` choice (module docstring); `how` says in words which pose was
    taken (``"the file's z axis up"``, ``"its most probable resting pose
    (probability 0.34)"``)."""
    if up in UP_AXES:
        return rotation_between(UP_AXES[up], (0, 0, 1)), f"the file's {up} axis up"
    conventions = ("y", "z") if file_type == "glb" else ("z", "y")
    for axis in conventions:
        rotation = rotation_between(UP_AXES[axis], (0, 0, 1))
        if rests_upright(mesh, rotation):
            return rotation, f"the file's {axis} axis up (it rests that way)"
    transforms, probabilities = trimesh.poses.compute_stable_poses(mesh, n_samples=1)
    if not len(transforms):
        return np.eye(3), "the file's z axis up (no resting pose found)"
    best = int(np.argmax(probabilities))
    down = transforms[best][:3, :3].T @ np.array([0.0, 0.0, -1.0])
    return rotation_between(-down, (0, 0, 1)), (
        f"its most probable resting pose (probability {float(probabilities[best]):.2f}; "
        f"the file's {_axis_words(-down)} up)")


def _axis_words(v: np.ndarray) -> str:
    """A direction (3,) in words: the nearest axis, or the vector rounded."""
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) > 0.999:
        return f"{'-' if v[k] < 0 else ''}{'xyz'[k]} axis"
    return "direction (" + ", ".join(f"{c:.2f}" for c in v) + ")"


@dataclass(frozen=True)
class Obstacle:
    """A mesh the hand must keep clear of (world frame, metres)."""

    name: str
    mesh: trimesh.Trimesh
    exact: object = field(repr=False, compare=False, default=None)

    @staticmethod
    def of(name: str, mesh: trimesh.Trimesh) -> "Obstacle":
        mesh = mesh.copy()
        return Obstacle(name, mesh, MeshDistance(np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                                                 np.ascontiguousarray(mesh.faces, dtype=np.int64)))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (n,) from points (n, 3) to the obstacle, negative inside
        a watertight one, metres."""
        dist = self.exact.closest(points)[1]
        if self.mesh.is_watertight:
            dist = np.where(self.mesh.contains(points), -dist, dist)
        return dist


@dataclass(frozen=True)
class Scene:
    """The table and obstacles round the object (world frame, metres).

    ``support``: (4,) unit normal n (against gravity) and offset d of the
    table top, the object on the side n·x ≥ d, or None. ``obstacles``: a
    tuple of :class:`Obstacle`. ``margin``: how near the hand may come."""

    support: np.ndarray | None = None
    obstacles: tuple = ()
    margin: float = SCENE_MARGIN

    @property
    def empty(self) -> bool:
        return self.support is None and not self.obstacles

    def nearest(self, points: np.ndarray, radii) -> tuple:
        """(gap (n,), what (n,) str): distance of each point (n, 3), less its
        radius (n,) or a scalar, to the nearest of the table and obstacles,
        and which it is ("the table", an obstacle's name). Gaps are +inf in
        an empty scene."""
        points = np.asarray(points, float).reshape(-1, 3)
        gap = np.full(len(points), np.inf)
        what = np.full(len(points), "", dtype=object)
        things = []
        if self.support is not None:
            things.append(("the table", points @ self.support[:3] - self.support[3]))
        things += [(o.name, o.distance(points)) for o in self.obstacles]
        for name, dist in things:
            closer = dist < gap
            gap[closer], what[closer] = dist[closer], name
        return gap - np.asarray(radii, float), what


def approach_frames(pose: np.ndarray, distance: float = APPROACH, steps: int = APPROACH_STEPS) -> list:
    """Hand frames (4, 4) along the straight approach to `pose`: from
    `distance` metres out along +Dir1 (the pre-grasp) to the pose itself,
    in `steps` poses, pre-grasp first."""
    frames = []
    for s in np.linspace(distance, 0.0, steps):
        frame = np.array(pose, float, copy=True)
        frame[:3, 3] += s * frame[:3, 0]
        frames.append(frame)
    return frames


def pregrasp_pose(pose: np.ndarray, distance: float = APPROACH) -> np.ndarray:
    """The hand frame (4, 4) at the start of the approach to `pose`."""
    return approach_frames(pose, distance, 2)[0]


def scene_conflict(model, pose: np.ndarray, pregrasp, wrapped, scene: Scene,
                   distance: float = APPROACH) -> str:
    """'' when the open hand (`pregrasp`, a HandPose) stays at least the
    scene's margin from the table and obstacles along its approach to
    `pose` (4, 4), and the `wrapped` hand (or None) at `pose` does too;
    else why not, in words. The approach's frames are sampled in one call
    (:meth:`cageloop.gripper.HandModel.sample_points_along`) and checked
    in order, the pre-grasp first."""
    if scene.empty:
        return ""
    frames = np.array(approach_frames(pose, distance))
    axes, counts, radii, palm = model.sample_points_along(pregrasp, frames)
    # per frame its finger axes, then its palm
    points = np.vstack([part for k, a in enumerate(np.split(axes, np.cumsum(counts)[:-1])) for part in (a, palm[k])])
    sizes = np.column_stack([counts, np.full(len(frames), palm.shape[1])]).ravel()
    gap, what = scene.nearest(points, np.repeat([model.g.finger_radius, 0.0] * len(frames), sizes))
    starts = np.concatenate([[0], np.cumsum(counts + palm.shape[1])])
    for k in range(len(frames)):
        part = slice(starts[k], starts[k + 1])
        worst = starts[k] + int(np.argmin(gap[part]))
        if gap[worst] < scene.margin:
            where = "at the grasp pose" if k == APPROACH_STEPS - 1 else \
                f"{100 * distance * (1 - k / (APPROACH_STEPS - 1)):.0f} cm before the grasp pose"
            return f"the open hand meets {what[worst]} {where} ({_depth(gap[worst])})"
    if wrapped is not None:
        axes, _, radii, _ = model.sample_points_along(wrapped, pose, palm=False)
        gap, what = scene.nearest(axes, radii)
        worst = int(np.argmin(gap))
        if gap[worst] < scene.margin:
            return f"the wrapped fingers meet {what[worst]} ({_depth(gap[worst])})"
    return ""


def _depth(gap: float) -> str:
    return f"{1000 * -gap:.0f} mm into it" if gap < 0 else f"{1000 * gap:.0f} mm from it"


def path_conflict(model, pose: np.ndarray, pregrasp, distance_to_object, distance: float = APPROACH,
                  tolerance: float = PATH_TOLERANCE) -> str:
    """'' when the open hand's straight approach to `pose` stays clear of
    the object (to `tolerance` metres) before it reaches the pose, else why
    not (the first frame of the approach, from the pre-grasp, that does
    not). ``distance_to_object(points (n, 3)) -> (n,)`` metres, asked once
    for the finger axes of every frame."""
    frames = np.array(approach_frames(pose, distance)[:-1])
    axes, counts, radii, _ = model.sample_points_along(pregrasp, frames, spacing=0.006, palm=False)
    gap = distance_to_object(axes) - radii
    closest = np.minimum.reduceat(gap, np.concatenate([[0], np.cumsum(counts)[:-1]]))
    for k, worst in enumerate(closest):
        if worst < -tolerance:
            ahead = distance * (1 - k / (APPROACH_STEPS - 1))
            return f"the open hand passes {-worst * 1000:.0f} mm into the object {100 * ahead:.0f} cm before the grasp pose"
    return ""


def load_obstacles(paths, scale: float, rotation: np.ndarray) -> tuple:
    """Obstacles from mesh files (input frame and units, like the object),
    scaled by `scale` and turned by `rotation` (3, 3) into the world frame."""
    from ..io.meshes import load_mesh

    out = []
    for k, source in enumerate(paths or ()):
        mesh = load_mesh(source if isinstance(source, trimesh.Trimesh) else str(source)).mesh.copy()
        transform = np.eye(4)
        transform[:3, :3] = scale * rotation
        mesh.apply_transform(transform)
        name = f"obstacle {k + 1}" if isinstance(source, trimesh.Trimesh) else f"obstacle '{source}'"
        out.append(Obstacle.of(name, mesh))
    return tuple(out)
