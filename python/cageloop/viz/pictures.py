"""Pictures of a plan (issue 3): a static figure and an interactive page.

:func:`render_png` draws the object, the offset surface S_r (translucent),
the loops (the best one thick, as a tube of the finger radius r), the hand
of the best grasp (fingers translucent, the palm as an outline) and its
frame (arrows Dir1, Dir2, n at the origin o) from three views, like the
paper's Fig. 5, on one scale, with gravity and the world axes in each
panel; painter's algorithm (long faces split so that their depth order
holds, the critical point drawn at its depth); matplotlib, Agg, no display.
:func:`render_html` writes one self-contained plotly page (plotly.js
inline, nothing fetched when it is viewed) in which each item is a legend
entry that a click shows or hides.

Both draw a :class:`Scene`, the geometry to show in metres in the scaled
input frame, made from a :class:`cageloop.planner.pipeline.Plan` by
:func:`scene_from_plan` or from a saved plan by :mod:`cageloop.cli.view`.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import CageloopInputError
from ..stages.space import level_surface

#: Colours: object, S_r, best loop, hand, frame axes Dir1, Dir2, n.
OBJECT_COLOUR = "#c9b79c"
HTML_OBJECT_COLOUR = "#cfae7e"  # plotly's lighting washes colours out: a deeper tone
OFFSET_COLOUR = "#6fa8dc"
BEST_COLOUR = "#d62728"
HAND_COLOUR = "#5f6368"
AXIS_COLOURS = ("#e6194b", "#2ca02c", "#1f3fd6")
AXIS_NAMES = ("Dir1", "Dir2", "n")
AXIS_MEANINGS = ("loop centre to palm", "along the loop", "loop normal")  # the grasp frame of §V-B
TABLE_COLOUR = "#7f7f7f"
GHOST_COLOUR = "#9e9e9e"  # the critical point where the object hides it
WORLD_AXIS_COLOUR = "#333333"  # the world's x, y, z: not the frame's red, green, blue
CLOUD_COLOUR = "#8a6d3b"  # a cloud's points: darker than the mesh's tone to show over S_r
#: Colours of the other loops, in rank order.
LOOP_COLOURS = ("#ff7f0e", "#9467bd", "#e6b800", "#8c564b", "#e377c2", "#7f7f7f", "#ff9896", "#c5b0d5",
                "#17becf", "#bcbd22")  # nine others of the default ten loops, none repeated
#: Opacity of a loop whose grasp failed the interference check (or has none).
INFEASIBLE_ALPHA = 0.4

PNG_MAX_FACES = 6000      # object faces in the figure (vertex-clustered above)
PNG_MAX_OFFSET_FACES = 5000
PNG_MAX_EDGE = 0.06       # longest object edge in the figure, a fraction of the size (split_long_faces)
HTML_MAX_FACES = 60000
PNG_LOOPS = 5             # best loops drawn in the figure


@dataclass
class SceneLoop:
    """One loop and its grasp, as drawn.

    Attributes
    ----------
    points : (k, 3) float
        Closed polyline, metres (first point not repeated).
    length : float
        Metres.
    stable : bool
    kind : str
        ``"saddle"`` or ``"maximum"``: the critical point it was traced from.
    critical, base : (3,) float or None
        That critical point and the base point p, metres.
    feasible : bool or None
        Whether its grasp passed the interference check (None: no grasp).
    frame : (4, 4) float or None
        Grasp pose: rotation columns Dir1, Dir2, n; translation o (metres).
    capsules : list of ((3,), (3,), float)
        Finger capsules of the wrapped hand (a, b, radius), metres, world frame.
    palm : tuple or None
        (face centre (3,), unit axis (3,), radius, thickness) of the palm.
    margin : float or None
        How much thicker the object may be with the loop still there,
        metres (``cageloop plan --margins``; None when not measured).
    """

    points: np.ndarray
    length: float
    stable: bool = True
    kind: str = "saddle"
    critical: np.ndarray | None = None
    base: np.ndarray | None = None
    feasible: bool | None = None
    frame: np.ndarray | None = None
    capsules: list = field(default_factory=list)
    palm: tuple | None = None
    margin: float | None = None


@dataclass
class Scene:
    """Everything a picture shows, metres, scaled input frame.

    Attributes
    ----------
    title : str
    points : (n, 3) float
        Surface samples of the object (drawn for clouds).
    vertices, faces : (v, 3) float and (m, 3) int, or None
        The object's mesh; None for a point cloud.
    offset : tuple of (p, 3) float and (q, 3) int, or None
        Triangles of S_r (marching cubes of f at level r).
    bases : (b, 3) float
        Base points.
    loops : list of SceneLoop
        Best first.
    r, h : float
        Finger radius and length, metres.
    level : float or None
        Offset of the drawn surface (f = level), metres: r, more for a
        scan or with ``clearance`` (:func:`cageloop.planner.pipeline.extra_clearance`),
        or less for a surface-loop baseline plan; None means r.
    support : (4,) float or None
        The table top the object stands on (unit normal against gravity,
        offset; :attr:`cageloop.surface.load.Surface.support`), drawn as a square
        under it; None: no table.
    gravity : (3,) float or None
        The plan's gravity direction (its ranking's down), drawn as an
        arrow "g" in each panel; None: not drawn.
    """

    title: str
    points: np.ndarray
    vertices: np.ndarray | None
    faces: np.ndarray | None
    offset: tuple | None
    bases: np.ndarray
    loops: list
    r: float
    h: float
    level: float | None = None
    support: np.ndarray | None = None
    gravity: np.ndarray | None = None

    @property
    def offset_label(self) -> str:
        """Legend text of the drawn offset surface."""
        level = self.r if self.level is None else self.level
        if abs(level - self.r) <= 1e-12:
            return f"offset surface S_r (r = {1000 * self.r:.1f} mm)"
        if level > self.r:
            return f"offset surface at {1000 * level:.1f} mm (r and the extra clearance the plan keeps)"
        return f"offset surface at {1000 * level:.1f} mm (surface-loop baseline)"

    @property
    def size(self) -> float:
        """Longest extent of the object, metres."""
        pts = self.vertices if self.vertices is not None else self.points
        return float(np.ptp(pts, axis=0).max())


# ---------------------------------------------------------------- geometry


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int):
    """Vertex-clustering simplification to at most about `max_faces` faces.

    Vertices (v, 3) are merged per cubic cell (their mean), degenerate and
    repeated faces dropped; the cell grows until few enough faces remain.
    Deterministic. Returns (vertices (v', 3), faces (m', 3) int).
    """
    vertices, faces = np.asarray(vertices, float), np.asarray(faces, np.int64)
    if len(faces) <= max_faces:
        return vertices, faces
    lo, extent = vertices.min(axis=0), float(np.ptp(vertices, axis=0).max())
    area = 0.5 * np.linalg.norm(np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                                         vertices[faces[:, 2]] - vertices[faces[:, 0]]), axis=1).sum()
    cell = math.sqrt(2.0 * area / max_faces)  # a cell holds about two faces
    for _ in range(40):
        v, f = _cluster(vertices, faces, lo, cell)
        if len(f) <= max_faces or cell > extent:
            return v, f
        cell *= 1.15
    return v, f


def split_long_faces(vertices: np.ndarray, faces: np.ndarray, max_edge: float):
    """Faces (m, 3) split until no edge is longer than `max_edge` metres
    (trimesh's subdivision): the painter's sort orders faces by their mean
    depth, which long faces (a mug's walls are single faces the height of
    the mug) get wrong, drawing a far wall in stripes over a near one.
    Returns (vertices (v', 3), faces (m', 3))."""
    import trimesh

    if len(faces) == 0:
        return vertices, faces
    return trimesh.remesh.subdivide_to_size(vertices, faces, max_edge)


def _cluster(vertices, faces, lo, cell):
    """One vertex-clustering pass with cubic cells of edge `cell` (metres)."""
    keys = np.floor((vertices - lo) / cell).astype(np.int64)
    inverse = np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)
    counts = np.bincount(inverse).astype(float)
    merged = np.stack([np.bincount(inverse, vertices[:, a]) for a in range(3)], axis=1) / counts[:, None]
    f = inverse[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[keep]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return merged, f[np.sort(first)]


def _perpendicular(d: np.ndarray) -> np.ndarray:
    """A unit vector (3,) perpendicular to unit `d` (3,)."""
    helper = np.eye(3)[np.argmin(np.abs(d))]
    u = np.cross(d, helper)
    return u / np.linalg.norm(u)


def tube(points: np.ndarray, radius: float, closed: bool = False, sides: int = 8):
    """Triangles of a tube of `radius` (m) round a polyline (k, 3), with flat
    end caps when open. Returns (vertices (k·sides [+2], 3), faces (·, 3))."""
    pts = np.asarray(points, float)
    tangents = np.roll(pts, -1, axis=0) - np.roll(pts, 1, axis=0) if closed else np.gradient(pts, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-15)
    n = len(pts)
    u = np.empty((n, 3))
    u[0] = _perpendicular(tangents[0])
    for i in range(1, n):  # parallel transport: no twist
        w = u[i - 1] - (u[i - 1] @ tangents[i]) * tangents[i]
        norm = np.linalg.norm(w)
        u[i] = w / norm if norm > 1e-12 else _perpendicular(tangents[i])
    v = np.cross(tangents, u)
    a = 2 * np.pi * np.arange(sides) / sides
    verts = (pts[:, None, :] + radius * (np.cos(a)[None, :, None] * u[:, None, :]
                                         + np.sin(a)[None, :, None] * v[:, None, :])).reshape(-1, 3)
    segments = n if closed else n - 1
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    p00, p01 = i * sides + j, i * sides + (j + 1) % sides
    p10, p11 = ((i + 1) % n) * sides + j, ((i + 1) % n) * sides + (j + 1) % sides
    faces = np.concatenate([np.stack([p00, p10, p11], -1).reshape(-1, 3),
                            np.stack([p00, p11, p01], -1).reshape(-1, 3)])
    if not closed:
        ends = np.array([len(verts), len(verts) + 1])
        verts = np.vstack([verts, pts[0], pts[-1]])
        j = np.arange(sides)
        cap0 = np.stack([np.full(sides, ends[0]), (j + 1) % sides, j], axis=1)
        last = (n - 1) * sides
        cap1 = np.stack([np.full(sides, ends[1]), last + j, last + (j + 1) % sides], axis=1)
        faces = np.concatenate([faces, cap0, cap1])
    return verts, faces


def table_mesh(scene: "Scene", half: float = 0.6):
    """The table top as a square (vertices (4, 3), faces (2, 3)) on
    ``scene.support``, centred under the object, 2·`half` × its size on a
    side; None without a table."""
    if scene.support is None:
        return None
    n, d = np.asarray(scene.support[:3], float), float(scene.support[3])
    n = n / np.linalg.norm(n)
    centre = scene.points.mean(axis=0)
    centre = centre - (centre @ n - d) * n
    u = _perpendicular(n)
    v = np.cross(n, u)
    a = half * scene.size
    corners = np.array([centre + a * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return corners, np.array([[0, 1, 2], [0, 2, 3]])


def merge_meshes(parts: list):
    """One mesh from [(vertices (v_i, 3), faces (m_i, 3))]: (vertices, faces)."""
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    offsets = np.cumsum([0] + [len(v) for v, _ in parts])[:-1]
    return (np.vstack([v for v, _ in parts]),
            np.vstack([np.asarray(f, np.int64) + o for (_, f), o in zip(parts, offsets)]))


def hand_mesh(loop: SceneLoop, sides: int = 10, fingers: bool = True, palm: bool = True):
    """Triangles of the wrapped hand of a loop's grasp (finger capsules as
    capped tubes, palm as a cylinder): (vertices (v, 3), faces (m, 3)), metres."""
    parts = [tube(np.array([a, b]), rad, sides=sides) for a, b, rad in loop.capsules] if fingers else []
    if palm and loop.palm is not None:
        centre, axis, radius, thick = loop.palm
        axis = np.asarray(axis, float)
        parts.append(tube(np.array([centre, centre + thick * axis]), radius, sides=2 * sides))
    return merge_meshes(parts)


def palm_rims(loop: SceneLoop, samples: int = 48):
    """The palm cylinder's two rim circles, each (samples, 3) metres: at the
    face the fingers stand on and `thick` behind it; None without a palm."""
    if loop.palm is None:
        return None
    centre, axis, radius, thick = loop.palm
    centre, axis = np.asarray(centre, float), np.asarray(axis, float)
    u = _perpendicular(axis)
    v = np.cross(axis, u)
    a = 2 * np.pi * np.arange(samples) / samples
    ring = radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    return centre + ring, centre + thick * axis + ring


def arrow_parts(loop: SceneLoop, length: float):
    """Frame arrows at the grasp origin: for Dir1, Dir2, n each (tail (3,),
    tip (3,)) with `length` metres, or [] without a grasp."""
    if loop.frame is None:
        return []
    o = loop.frame[:3, 3]
    return [(o, o + length * loop.frame[:3, k]) for k in range(3)]


def arrow_mesh(tail: np.ndarray, tip: np.ndarray, radius: float, sides: int = 12):
    """A solid arrow (shaft tube and cone head) from tail to tip (3,), metres."""
    d = tip - tail
    length = float(np.linalg.norm(d))
    d = d / length
    neck = tip - min(0.3 * length, 6 * radius) * d
    shaft = tube(np.array([tail, neck]), radius, sides=sides)
    u = _perpendicular(d)
    v = np.cross(d, u)
    a = 2 * np.pi * np.arange(sides) / sides
    ring = neck + 2.5 * radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    verts = np.vstack([ring, tip, neck])
    j = np.arange(sides)
    faces = np.concatenate([np.stack([j, (j + 1) % sides, np.full(sides, sides)], 1),
                            np.stack([(j + 1) % sides, j, np.full(sides, sides + 1)], 1)])
    return merge_meshes([shaft, (verts, faces)])


# ---------------------------------------------------------------- scene


def scene_from_plan(plan, title: str | None = None) -> Scene:
    """The Scene of a :class:`cageloop.planner.pipeline.Plan`: loops, grasps and base
    points as its JSON records them (:func:`scene_loops`), S_r by marching
    cubes of its grid of f."""
    obj, space = plan.object, plan.space
    doc = plan.to_dict(timings=False)
    mesh = obj.mesh
    return Scene(title or default_title(obj.source, plan.gripper.name),
                 np.asarray(obj.points, float),
                 None if mesh is None else np.asarray(mesh.vertices, float),
                 None if mesh is None else np.asarray(mesh.faces, np.int64),
                 level_surface(space.field, space.origin, space.spacing, space.r),
                 np.asarray(doc["base_points"]["points"], float).reshape(-1, 3), scene_loops(doc, plan.gripper),
                 float(plan.gripper.finger_radius), float(plan.gripper.finger_length), float(space.r),
                 None if obj.support is None else np.asarray(obj.support, float),
                 np.asarray(plan.options.gravity, float))


def hand_pose(angles: dict, hand, label: str, path: str):
    """HandPose from the JSON's {spread, fingers: {name: [proximal, distal]}}."""
    from ..planner.gripper import HandPose

    fingers = angles.get("fingers", {})
    missing = [f.name for f in hand.finger_layout if f.name not in fingers]
    if missing:
        raise CageloopInputError(f"invalid plan '{path}': {label} has no angles for finger(s) "
                                 f"{', '.join(missing)} of hand '{hand.name}'")
    try:
        pose = HandPose(float(angles.get("spread", 0.0)),
                        [tuple(float(a) for a in fingers[f.name]) for f in hand.finger_layout])
    except (TypeError, ValueError):
        raise CageloopInputError(f"invalid plan '{path}': {label} angles must be numbers of degrees") from None
    return pose


def scene_loops(doc: dict, hand, path: str = "<plan>") -> list:
    """SceneLoops of a plan document's loops (``Plan.to_dict()`` or its
    JSON), best first, hands placed by their poses: the same numbers
    whether drawn straight after planning or from the saved file."""
    model = hand.model
    out = []
    for k, loop in enumerate(doc["loops"]):
        grasp = loop.get("grasp")
        item = SceneLoop(np.asarray(loop["points"], float), float(loop.get("length", math.nan)),
                         bool(loop.get("stable", True)), str(loop.get("critical", "saddle")),
                         None if "critical_point" not in loop else np.asarray(loop["critical_point"], float),
                         None if "base_point" not in loop else np.asarray(loop["base_point"], float),
                         None if grasp is None else bool(loop.get("feasible", grasp.get("feasible", True))))
        if loop.get("margin") is not None:
            item.margin = float(loop["margin"])
        if grasp is not None:
            item.frame = np.asarray(grasp["pose"], float)
            wrapped = hand_pose(grasp["wrapped"], hand, f"loops[{k}].grasp.wrapped", path)
            item.capsules = model.capsules(wrapped, item.frame)
            item.palm = model.palm(item.frame)
        if not math.isfinite(item.length):
            item.length = float(np.linalg.norm(np.diff(np.vstack([item.points, item.points[:1]]), axis=0),
                                               axis=1).sum())
        out.append(item)
    return out


def default_title(source: str, gripper: str) -> str:
    """'fertility.obj, bh8-282' from the input path and the gripper name."""
    return f"{Path(str(source)).name}, {gripper}"


def loop_facts(loop: SceneLoop) -> str:
    """'0.340 m, stable, feasible grasp': length, stability, grasp, and
    ', margin 3.0 mm' when the plan measured it."""
    grasp = {True: "feasible grasp", False: "infeasible grasp", None: "no grasp"}[loop.feasible]
    margin = "" if loop.margin is None else f", margin {1000 * loop.margin:.1f} mm"
    return f"{loop.length:.3f} m, {'stable' if loop.stable else 'unstable'}, {grasp}{margin}"


def loop_label(k: int, loop: SceneLoop) -> str:
    """Legend text of loop k (0 = best)."""
    return f"loop {k + 1}: {loop_facts(loop)}"


def summary(scene: Scene) -> str:
    """One line under the title: sizes, r, h and the best loop."""
    what = "object" if scene.vertices is not None else "point cloud"
    head = f"{what} {scene.size:.3f} m across, r = {1000 * scene.r:.1f} mm, h = {1000 * scene.h:.0f} mm"
    if not scene.loops:
        return head + ", no caging loop"
    return f"{head}, {len(scene.loops)} loop(s); best: {loop_facts(scene.loops[0])}"


# ---------------------------------------------------------------- PNG


def _rgba(colour: str, alpha: float = 1.0) -> np.ndarray:
    from matplotlib.colors import to_rgba

    return np.array(to_rgba(colour, alpha))


def camera(direction: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Rotation (3, 3) whose rows are the screen's right, up and the unit
    vector towards the viewer, for a camera looking from `direction` (3,)
    at the scene (orthographic). Up is `up` (3,) projected, by default
    world z where possible, else y."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    if up is None:
        up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up, d)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(d, right), d])


def figure_views(scene: Scene) -> list:
    """Three (label, direction towards the viewer (3,), hand shown, screen
    up (3,) or None) views:
    along the object's thinnest box axis (through its holes) with all
    drawn loops, then the best grasp along its loop normal n and from the
    side of its approach (between n, −Dir2 and Dir1). Without a grasp: the
    thinnest axis, an oblique view and a side view."""
    order = np.argsort(np.ptp(scene.points, axis=0), kind="stable")
    thin, middle = np.eye(3)[order[0]], np.eye(3)[order[1]]  # longest axis across the (wide) panel
    drawn = min(len(scene.loops), PNG_LOOPS)
    which = "the loop" if drawn == 1 else f"the best {drawn} loops" if drawn else "the object"
    views = [(f"{which}, seen from near {'xyz'[order[0]]}",
              thin - 0.35 * middle, False, middle)]  # a little from below: loops show as rings
    best = scene.loops[0] if scene.loops else None
    if best is None or best.frame is None:
        longest = np.eye(3)[order[2]]
        return views + [("oblique view", thin + 0.8 * middle - 0.6 * longest, False, None),
                        ("side view", middle, False, None)]
    d1, d2, n = best.frame[:3, 0], best.frame[:3, 1], best.frame[:3, 2]
    views.append(("best grasp, looking along the loop normal n", n, True, None))
    views.append(("best grasp, from the side", 0.6 * n - d2 + 0.5 * d1, True, None))
    return views


def _polygons(scene: Scene, towards: np.ndarray, hand: bool) -> tuple:
    """All shaded triangles of a view: (triangles (m, 3, 3) metres, face
    colours (m, 4) RGBA), lit by a headlight from `towards` (3,, unit)."""
    tris, colours = [], []

    def add(vertices, faces, colour, alpha=1.0, ambient=0.35):
        if vertices is None or len(faces) == 0:
            return
        t = np.asarray(vertices)[np.asarray(faces)]
        normal = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
        light = ambient + (1 - ambient) * np.abs(normal @ towards)  # two-sided
        rgba = np.tile(_rgba(colour, alpha), (len(t), 1))
        rgba[:, :3] *= light[:, None]
        tris.append(t)
        colours.append(rgba)

    if scene.vertices is not None:
        add(*split_long_faces(*decimate(scene.vertices, scene.faces, PNG_MAX_FACES), PNG_MAX_EDGE * scene.size),
            OBJECT_COLOUR)
    for k in range(min(len(scene.loops), 1 if hand else PNG_LOOPS)):  # hand views: the best loop only
        loop = scene.loops[k]
        if k == 0:
            # thinner inside the hand's fingers, which follow it
            add(*tube(loop.points, (0.6 if hand else 1.0) * scene.r, closed=True, sides=8), BEST_COLOUR, ambient=0.5)
            if hand:
                add(*hand_mesh(loop, palm=False), HAND_COLOUR, alpha=0.6, ambient=0.45)  # the palm: _draw_palm
        else:
            add(*tube(loop.points, 0.35 * scene.r, closed=True, sides=6), loop_colour(k),
                alpha=INFEASIBLE_ALPHA if is_faded(k, loop) else 1.0, ambient=0.6)
    if scene.offset is not None:
        add(*decimate(*scene.offset, PNG_MAX_OFFSET_FACES), OFFSET_COLOUR, alpha=0.15, ambient=0.6)
    if scene.support is not None:
        add(*table_mesh(scene), TABLE_COLOUR, alpha=0.3, ambient=0.8)
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros((0, 4))
    return np.concatenate(tris), np.concatenate(colours)


def _draw_view(ax, scene: Scene, label: str, rot: np.ndarray, hand: bool) -> np.ndarray:
    """One panel, orthographic through the camera `rot` (3, 3,
    :func:`camera`): triangles of the object, S_r, loops and hand drawn far
    to near (painter's algorithm); a cloud's points over them; the critical
    point and, in hand views, the frame arrows on top. Returns the
    drawing's screen points (n, 2), metres, for :func:`_share_scale`."""
    from matplotlib.collections import PolyCollection

    outline = _white_outline()
    tris, colours = _polygons(scene, rot[2], hand)
    screen = tris @ rot.T                                  # (m, 3, 3): right, up, depth
    order = np.argsort(screen[:, :, 2].mean(axis=1), kind="stable")
    edges = colours.copy()
    edges[colours[:, 3] < 1, 3] = 0.0                      # seams hidden on opaque faces only
    extent = [screen[:, :, :2].reshape(-1, 2)]
    if scene.vertices is None:  # a cloud: its points over S_r's see-through triangles, or they vanish under it
        pts = scene.points[:: max(1, len(scene.points) // 6000)] @ rot[:2].T
        ax.scatter(*pts.T, s=2.0, c=CLOUD_COLOUR, zorder=3, linewidths=0)
        extent.append(pts)
    best = scene.loops[0] if scene.loops else None
    has_critical = best is not None and best.critical is not None
    # the critical point at its depth: faces nearer than it (beyond its own loop's tube) are drawn over it
    near = (screen[order, :, 2].mean(axis=1) > best.critical @ rot[2] + 1.5 * scene.r if has_critical
            else np.zeros(len(order), bool))
    for part, z in ((~near, 2), (near, 4.5)):
        idx = order[part]
        ax.add_collection(PolyCollection(screen[idx, :, :2], facecolors=colours[idx], edgecolors=edges[idx],
                                         linewidths=0.25, zorder=z))
    if has_critical:
        c = best.critical @ rot[:2].T
        ax.scatter(*c, s=40, c="k", marker="x", zorder=4, linewidths=1.5)
        opaque = order[near & (colours[order, 3] >= 1)]
        if _covered(screen[opaque, :, :2], c):  # a ghost on top: a hidden saddle can still be found
            ax.scatter(*c, s=40, c=GHOST_COLOUR, marker="x", zorder=6, linewidths=1.0)
    if hand and best is not None and best.palm is not None:
        extent.append(_draw_palm(ax, best, rot))
    if hand and best is not None:
        length = 0.25 * scene.size
        for k, (tail, tip) in enumerate(arrow_parts(best, length)):
            a, b = tail @ rot[:2].T, tip @ rot[:2].T
            if np.linalg.norm(b - a) < 0.2 * length:  # pointing at the viewer (or away)
                _ring_marker(ax, a, (tip - tail) @ rot[2] > 0, AXIS_COLOURS[k], linewidth=2, zorder=5)
                ax.text(a[0] + 0.06 * length, a[1] - 0.12 * length, AXIS_NAMES[k], color=AXIS_COLOURS[k],
                        fontsize=10, fontweight="bold", zorder=6, ha="left", va="top", path_effects=outline)
                continue
            ax.annotate("", xy=b, xytext=a, zorder=5,
                        arrowprops=dict(arrowstyle="-|>", color=AXIS_COLOURS[k], lw=2.2, mutation_scale=16,
                                        shrinkA=0, shrinkB=0))
            ax.text(*(b + 0.18 * (b - a)), AXIS_NAMES[k], color=AXIS_COLOURS[k], fontsize=10,
                    fontweight="bold", zorder=6, ha="center", va="center", path_effects=outline)
            extent.append(np.array([b + 0.3 * (b - a)]))
    ax.set_axis_off()
    ax.set_title(label, fontsize=10)
    return np.vstack(extent)


def _covered(triangles: np.ndarray, point: np.ndarray) -> bool:
    """Whether any of the screen triangles (k, 3, 2) contains `point` (2,)."""
    if len(triangles) == 0:
        return False
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]

    def side(p, q):  # z of (q − p) × (point − p)
        return (q[:, 0] - p[:, 0]) * (point[1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (point[0] - p[:, 0])

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return bool(inside.any())


def _draw_palm(ax, loop: SceneLoop, rot: np.ndarray) -> np.ndarray:
    """The palm as an outline on top (a solid one hides the loop and object
    behind it): the silhouette of its cylinder through the camera `rot`
    (3, 3), faintly filled, and its finger-side rim dashed. Returns the
    silhouette's screen points (k, 2), metres."""
    from scipy.spatial import ConvexHull

    face, back = (r @ rot[:2].T for r in palm_rims(loop))
    both = np.vstack([face, back])
    hull = both[ConvexHull(both).vertices]
    ax.fill(*hull.T, facecolor=HAND_COLOUR, alpha=0.08, edgecolor=HAND_COLOUR, lw=1.4, zorder=5.5)
    ax.plot(*np.vstack([face, face[:1]]).T, color=HAND_COLOUR, lw=1.0, ls="--", zorder=5.5)
    return hull


def _draw_world_axes(ax, rot: np.ndarray) -> None:
    """The world's x, y, z as the camera `rot` (3, 3) sees them, short dark
    arrows at the panel's lower right (a ring when one points along the
    view), so each view can be placed in the object's frame."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    size = 0.07 * (y1 - y0)
    at = np.array([x1 - 0.1 * (x1 - x0), y0 + 0.12 * (y1 - y0)])
    outline = _white_outline()
    labels = {}
    for k, name in enumerate("xyz"):
        d = rot[:2, k]
        if np.linalg.norm(d) < 0.45:  # shorter arrows would hide under the others
            _ring_marker(ax, at, rot[2, k] > 0, WORLD_AXIS_COLOUR, linewidth=1.2, zorder=7)
            ax.text(at[0] + 0.015 * (x1 - x0), at[1] - 0.015 * (y1 - y0), name, color=WORLD_AXIS_COLOUR,
                    fontsize=8, ha="left", va="top", zorder=8, path_effects=outline)
            continue
        tip = at + size * d
        ax.annotate("", xy=tip, xytext=at, zorder=7,
                    arrowprops=dict(arrowstyle="-|>", color=WORLD_AXIS_COLOUR, lw=1.2, mutation_scale=9,
                                    shrinkA=0, shrinkB=0))
        labels[name] = (tip + 0.35 * size * d / np.linalg.norm(d), d / np.linalg.norm(d))
    for name, (where, d) in _spread_labels(labels, 0.45 * size).items():
        ax.text(*where, name, color=WORLD_AXIS_COLOUR, fontsize=8, ha="center", va="center", zorder=8,
                path_effects=outline)


def _spread_labels(labels: dict, gap: float) -> dict:
    """Arrow labels {name: (position (2,), unit direction (2,))} with any
    two nearer than `gap` pushed apart across their arrows (two world axes
    can look along nearly the same screen direction)."""
    out = {name: (np.array(p, float), d) for name, (p, d) in labels.items()}
    names = list(out)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            (pa, da), (pb, db) = out[a], out[b]
            if np.linalg.norm(pa - pb) < gap:
                across = np.array([-(da + db)[1], (da + db)[0]])
                across /= max(np.linalg.norm(across), 1e-12)
                out[a], out[b] = (pa + 0.5 * gap * across, da), (pb - 0.5 * gap * across, db)
    return out


def _white_outline() -> list:
    """Path effects that keep a label readable over tubes and the palm."""
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=3, foreground="white")]


def _share_scale(axes: list, extents: list, margin: float = 0.03) -> float:
    """Give every panel the same metres per pixel: each is centred on its
    own drawing (screen points (n, 2), metres, of `extents`) and spans the
    largest width and height of them all, plus a relative margin, widened
    to the panel's shape so that x and y have one scale. Call after the
    figure's layout is set. Returns the panels' width, metres."""
    lo = [e.min(axis=0) for e in extents]
    hi = [e.max(axis=0) for e in extents]
    span = (1 + 2 * margin) * np.max([h - l for l, h in zip(lo, hi)], axis=0)
    fig = axes[0].figure
    box = axes[0].get_position()
    shape = (box.height * fig.get_figheight()) / (box.width * fig.get_figwidth())  # panel height over width
    span = np.array([max(span[0], span[1] / shape), max(span[1], span[0] * shape)])
    for ax, l, h in zip(axes, lo, hi):
        centre = (l + h) / 2
        ax.set_xlim(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
        ax.set_ylim(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
    return float(span[0])


def _draw_gravity(ax, rot: np.ndarray, gravity: np.ndarray) -> None:
    """An arrow "g" at the panel's upper right along gravity (3,) as the
    camera `rot` (3, 3) sees it; a dot in a ring (towards the viewer) or a
    cross in one (away) when it points along the view."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    size = 0.1 * (y1 - y0)
    g = np.asarray(gravity, float) / np.linalg.norm(gravity)
    at = np.array([x1 - 0.06 * (x1 - x0), y1 - 0.1 * (y1 - y0)])
    d = rot[:2] @ g
    if np.linalg.norm(d) < 0.45:  # a shorter arrow would not read as a direction
        _ring_marker(ax, at, g @ rot[2] > 0, "k", linewidth=1.5, zorder=7)
        ax.text(at[0] - 0.03 * (x1 - x0), at[1], "g", ha="right", va="center", fontsize=10, zorder=8)
        return
    tail = at - 0.5 * size * d / np.linalg.norm(d)
    tip = tail + size * d
    ax.annotate("", xy=tip, xytext=tail, zorder=7,
                arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5, mutation_scale=12, shrinkA=0, shrinkB=0))
    ax.text(tail[0] - 0.02 * (x1 - x0), tail[1], "g", ha="right", va="center", fontsize=10, zorder=8)


def _ring_marker(ax, at: np.ndarray, towards_viewer: bool, colour: str, linewidth: float, zorder: int) -> None:
    """A direction along the view at screen point `at` (2,): a dot in a ring
    when it points at the viewer, a cross in one when away."""
    ax.scatter(*at, s=110, facecolors="white", edgecolors=colour, linewidths=linewidth, zorder=zorder)
    ax.scatter(*at, s=18 if towards_viewer else 60, c=colour, marker="o" if towards_viewer else "x",
               zorder=zorder + 1)


def scale_bar_length(width: float) -> float:
    """A round length (1, 2 or 5 × a power of ten metres) near a fifth of
    `width` (metres), for the scale bar."""
    target = width / 5
    power = 10.0 ** math.floor(math.log10(target))
    return max(m * power for m in (1, 2, 5) if m * power <= target)


def _draw_scale_bar(ax, length: float) -> None:
    """A bar of `length` metres at the panel's lower left, labelled in mm or cm."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    x, y = x0 + 0.04 * (x1 - x0), y0 + 0.05 * (y1 - y0)
    ax.plot([x, x + length], [y, y], color="k", lw=2.5, solid_capstyle="butt", zorder=7)
    text = f"{1000 * length:g} mm" if length < 0.01 else f"{100 * length:g} cm"
    ax.text(x + length / 2, y + 0.015 * (y1 - y0), text, ha="center", va="bottom", fontsize=9, zorder=7)


def _legend_handles(scene: Scene) -> list:
    """Proxy artists for the figure legend: the object, S_r, each drawn
    loop with its facts (faded and dashed when its grasp is infeasible),
    the critical point, the hand and its frame's axes."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    obj = (Patch(color=OBJECT_COLOUR, label="object") if scene.vertices is not None else
           Line2D([], [], color=CLOUD_COLOUR, marker="o", markersize=3, lw=0, label="object (cloud points)"))
    handles = [obj, Patch(color=OFFSET_COLOUR, alpha=0.35, label=scene.offset_label)]
    if scene.support is not None:
        handles.append(Patch(color=TABLE_COLOUR, alpha=0.4, label="table top (loops through it get no grasp)"))
    for k, loop in enumerate(scene.loops[:PNG_LOOPS]):
        faded = is_faded(k, loop)
        handles.append(Line2D([], [], color=loop_colour(k), lw=4 if k == 0 else 2, ls="--" if faded else "-",
                              alpha=INFEASIBLE_ALPHA if faded else 1.0,
                              label=("best " if k == 0 else "") + loop_label(k, loop)))
    if len(scene.loops) > PNG_LOOPS:
        handles.append(Line2D([], [], lw=0, label=f"({len(scene.loops) - PNG_LOOPS} more in the JSON)"))
    if scene.loops and scene.loops[0].critical is not None:
        handles.append(Line2D([], [], color="k", marker="x", lw=0,
                              label=f"{scene.loops[0].kind} the best loop was traced from (grey: hidden)"))
    if scene.loops and scene.loops[0].frame is not None:
        handles.append(Patch(color=HAND_COLOUR, alpha=0.45, label="hand, wrapped (best grasp)"))
        if scene.loops[0].palm is not None:
            handles.append(Patch(facecolor=_rgba(HAND_COLOUR, 0.08), edgecolor=HAND_COLOUR, lw=1.4,
                                 label="palm (outline; dashed: finger side)"))
        handles += [Line2D([], [], color=c, lw=2.2, label=f"{n}: {what}")
                    for c, n, what in zip(AXIS_COLOURS, AXIS_NAMES, AXIS_MEANINGS)]
    return handles


def loop_colour(k: int) -> str:
    """Colour of loop k (0 = best) in both pictures."""
    return BEST_COLOUR if k == 0 else LOOP_COLOURS[(k - 1) % len(LOOP_COLOURS)]


def is_faded(k: int, loop: SceneLoop) -> bool:
    """Whether loop k is drawn faded in both pictures: not the best, and its
    grasp failed the interference check or it has none."""
    return k > 0 and not loop.feasible


def render_png(scene: Scene, width: float = 15.0, height: float = 6.0, dpi: int = 100) -> bytes:
    """The figure as PNG bytes: three views side by side, legend below.

    width, height : inches; dpi : pixels per inch (default 1500 × 600 px).
    Deterministic: the same scene gives the same bytes.
    """
    from matplotlib.figure import Figure  # Agg canvas, no display, no pyplot state

    fig = Figure(figsize=(width, height), dpi=dpi, facecolor="white")
    views = figure_views(scene)
    axes = [fig.add_subplot(1, len(views), i + 1) for i in range(len(views))]
    rotations = [camera(towards, up) for _, towards, _, up in views]
    extents = [_draw_view(ax, scene, label, rot, hand)
               for ax, rot, (label, _, hand, _) in zip(axes, rotations, views)]
    fig.subplots_adjust(left=0.01, right=0.99, top=0.86, bottom=0.2, wspace=0.04)
    width_m = _share_scale(axes, extents)  # one scale for all panels, shown by the bar in the first
    _draw_scale_bar(axes[0], scale_bar_length(width_m))
    for ax, rot in zip(axes, rotations):
        _draw_world_axes(ax, rot)
        if scene.gravity is not None:
            _draw_gravity(ax, rot, scene.gravity)
    fig.suptitle(f"{scene.title}\n{summary(scene)}", fontsize=11, y=0.985)
    fig.legend(handles=_legend_handles(scene), loc="lower center", ncol=4, fontsize=8.5, frameon=False,
               columnspacing=1.2, handlelength=2.2)
    out = io.BytesIO()
    fig.savefig(out, format="png", dpi=dpi, metadata={"Software": None})
    return _quantize(out.getvalue())


def _quantize(png: bytes) -> bytes:
    """The PNG with a 256-colour palette (a third of the size): adaptive
    colours plus the exact key colours (loops, axes, black, white), each
    pixel mapped to its nearest palette colour, so that small items such as
    the arrows keep their colour. Unchanged without Pillow (a matplotlib
    dependency)."""
    try:
        from PIL import Image

        median_cut = Image.Quantize.MEDIANCUT  # Pillow ≥ 9.1
    except (ImportError, AttributeError):
        return png
    from scipy.spatial import cKDTree

    image = Image.open(io.BytesIO(png)).convert("RGB")
    keys = [BEST_COLOUR, HAND_COLOUR, CLOUD_COLOUR, WORLD_AXIS_COLOUR, GHOST_COLOUR, *AXIS_COLOURS, *LOOP_COLOURS,
            "#000000", "#ffffff"]
    free = 256 - len(keys)
    adaptive = image.quantize(free, method=median_cut, dither=Image.Dither.NONE)
    palette = np.vstack([np.reshape(adaptive.getpalette()[: 3 * free], (-1, 3)),
                         np.round(255 * np.array([_rgba(k)[:3] for k in keys]))]).astype(np.uint8)
    pixels = np.asarray(image).reshape(-1, 3).astype(np.int32)
    packed, inverse = np.unique((pixels[:, 0] << 16) | (pixels[:, 1] << 8) | pixels[:, 2], return_inverse=True)
    colours = np.stack([packed >> 16, (packed >> 8) & 255, packed & 255], axis=1).astype(float)
    index = cKDTree(palette.astype(float)).query(colours)[1].astype(np.uint8)
    out_image = Image.fromarray(index[inverse.reshape(-1)].reshape(image.height, image.width))
    out_image.putpalette(palette.reshape(-1).tolist())  # L -> P
    out = io.BytesIO()
    out_image.save(out, format="PNG", optimize=True)
    return out.getvalue()


# ---------------------------------------------------------------- HTML


def _mesh3d(vertices, faces, name: str, colour: str, opacity: float = 1.0, visible=True, **kw):
    """A legend-toggled plotly mesh of vertices (v, 3) metres and faces (m, 3)."""
    import plotly.graph_objects as go

    v, f = np.asarray(vertices), np.asarray(faces)
    return go.Mesh3d(x=_r(v[:, 0]), y=_r(v[:, 1]), z=_r(v[:, 2]), i=f[:, 0], j=f[:, 1], k=f[:, 2],
                     name=name, color=colour, opacity=opacity, showlegend=True, visible=visible,
                     flatshading=False, hoverinfo="name", **kw)


def _r(a) -> np.ndarray:
    """Coordinates rounded to 0.1 µm: smaller page, stable bytes."""
    return np.round(np.asarray(a, float), 7)


def _points(pts, name: str, colour: str, size: float, visible=True, symbol="circle", text=None):
    """A legend-toggled plotly marker trace of points (n, 3), metres."""
    import plotly.graph_objects as go

    pts = np.asarray(pts, float).reshape(-1, 3)
    return go.Scatter3d(x=_r(pts[:, 0]), y=_r(pts[:, 1]), z=_r(pts[:, 2]), mode="markers", name=name,
                        marker=dict(size=size, color=colour, symbol=symbol), visible=visible,
                        text=text, hoverinfo="text+name" if text else "name")


def _loop_trace(k: int, loop: SceneLoop):
    """Loop k (0 = best, drawn wider) as a closed polyline trace."""
    import plotly.graph_objects as go

    closed = np.vstack([loop.points, loop.points[:1]])
    faded = is_faded(k, loop)  # plotly's 3-D lines have no dashes: thinner and see-through
    return go.Scatter3d(x=_r(closed[:, 0]), y=_r(closed[:, 1]), z=_r(closed[:, 2]), mode="lines",
                        name=loop_label(k, loop), line=dict(color=loop_colour(k), width=12 if k == 0 else 3 if faded else 5),
                        opacity=INFEASIBLE_ALPHA if faded else 1.0, hoverinfo="name")


def _frame_trace(k: int, loop: SceneLoop, length: float, radius: float):
    """Arrows Dir1, Dir2, n of loop k's grasp as one mesh (per-face colours)."""
    parts, colours = [], []
    for a, (tail, tip) in enumerate(arrow_parts(loop, length)):
        v, f = arrow_mesh(tail, tip, radius)
        parts.append((v, f))
        colours += [AXIS_COLOURS[a]] * len(f)
    v, f = merge_meshes(parts)
    trace = _mesh3d(v, f, f"hand frame {k + 1}: Dir1 red, Dir2 green, n blue", AXIS_COLOURS[0],
                    visible=True if k == 0 else "legendonly", legendgroup=f"grasp{k}")
    trace.update(color=None, facecolor=colours)
    return trace


def html_figure(scene: Scene):
    """The plotly Figure: one legend entry (trace) per item, a click on it
    shows or hides the item. Loop k's hand and frame share a legend group;
    the best grasp is shown, the others start hidden."""
    import plotly.graph_objects as go

    traces = []
    if scene.vertices is not None:
        traces.append(_mesh3d(*decimate(scene.vertices, scene.faces, HTML_MAX_FACES), "object", HTML_OBJECT_COLOUR,
                              lighting=dict(ambient=0.35, diffuse=0.7, specular=0.05, roughness=0.9)))
    else:
        traces.append(_points(scene.points[:: max(1, len(scene.points) // 20000)], "object (points)",
                              OBJECT_COLOUR, 1.5))
    if scene.offset is not None:
        traces.append(_mesh3d(*scene.offset, scene.offset_label, OFFSET_COLOUR, opacity=0.25))
    if scene.support is not None:
        traces.append(_mesh3d(*table_mesh(scene), "table top", TABLE_COLOUR, opacity=0.35))
    traces.append(_points(scene.bases, f"base points ({len(scene.bases)})", "#444444", 2, visible="legendonly"))
    crit = [(k, l) for k, l in enumerate(scene.loops) if l.critical is not None]
    if crit:
        traces.append(_points([l.critical for _, l in crit], "saddles / maxima of the loops", "black", 4,
                              symbol="diamond", text=[f"loop {k + 1}: {l.kind}" for k, l in crit]))
    traces += [_loop_trace(k, l) for k, l in enumerate(scene.loops)]
    for k, loop in enumerate(scene.loops):
        if loop.frame is None:
            continue
        shown = True if k == 0 else "legendonly"
        traces.append(_mesh3d(*hand_mesh(loop), f"hand {k + 1} in its grasp pose", HAND_COLOUR, opacity=0.6,
                              visible=shown, legendgroup=f"grasp{k}", lighting=dict(ambient=0.5, diffuse=0.7)))
        traces.append(_frame_trace(k, loop, 0.25 * scene.size, 0.04 * 0.25 * scene.size))
    fig = go.Figure(traces)
    fig.update_layout(
        title=dict(text=f"{scene.title}<br><sub>{summary(scene)}</sub>", x=0.01),
        # the plot keeps the left three quarters, the legend the rest: on a narrow window it covered the object
        scene=dict(aspectmode="data", xaxis_title="x (m)", yaxis_title="y (m)", zaxis_title="z (m)",
                   domain=dict(x=[0.0, 0.74], y=[0.0, 1.0])),
        legend=dict(itemclick="toggle", itemdoubleclick="toggleothers", groupclick="toggleitem",
                    title=dict(text="click to show / hide"), x=0.75, xanchor="left", y=1.0),
        margin=dict(l=0, r=0, t=60, b=0), paper_bgcolor="white", template="plotly_white")
    return fig


def render_html(scene: Scene) -> str:
    """One self-contained page (plotly.js inline, no network at view time)."""
    html = html_figure(scene).to_html(include_plotlyjs=True, full_html=True, include_mathjax=False,
                                      div_id="cageloop-plan", default_height="100vh",
                                      config={"displaylogo": False, "responsive": True})
    html = html.replace("<body>", '<body style="margin:0">', 1)  # the plot fills the window, no scroll bar
    if 'src="http' in html:  # would fetch at view time: refuse rather than write a page that needs the network
        raise RuntimeError("the plotly page refers to an external script")
    return html


def write_pictures(scene: Scene, png: str | None = None, html: str | None = None) -> None:
    """Render and write the requested files, each whole or not at all."""
    from ..io.files import write_atomically

    outputs = []
    if png:
        outputs.append((png, render_png(scene)))
    if html:
        outputs.append((html, render_html(scene).encode("utf-8")))
    for path, data in outputs:
        write_atomically(path, data)

