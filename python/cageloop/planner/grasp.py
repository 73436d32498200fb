"""Stage 10 (paper §V-B): from a caging loop to a gripper pose, and the
interference check the paper ran in OpenRAVE.

Origin o. For every loop point p, the *inward cone* of §V-B is the cone with
apex p whose axis is the outward normal of S_r at p (∇f/‖∇f‖ of the offset
RBF; the Remark's t_p × n, oriented away from the loop's centre, where p is
not on S_r). Its opening θ_p is the largest half-angle for which no object
point lies inside it: θ_p = min over object samples q within 2h of p of the
angle between q − p and the axis, computed against the dense surface
samples of the object (the mesh's area-uniform samples, or the cloud). o is
the loop point with the widest cone; ``opening_angle`` is 2θ_o.

Frame. c is the mean of the loop points, n the unit normal of the loop's
least-squares plane, oriented against gravity; Dir1 = (o − c)/‖o − c‖
projected into the loop plane; Dir2 = n × Dir1. (The paper writes
Dir2 = Dir1 × n; with that sense (Dir1, Dir2, n) would be left-handed, so we
take the same axis with the opposite sense and the pose is a rotation.)
pose = [[Dir1 Dir2 n o], [0 0 0 1]].

Hand. The spread pre-grasp is the open hand (:meth:`HandModel.open_pose`)
at the pose. The wrapped hand follows the loop: the fingers based at y > 0
follow the loop's branch leaving o towards +Dir2, the others the branch
towards −Dir2; each link's far joint is placed on that branch (within the
joint limits). Interference: the open hand's fingers must not come closer to the
object than ``clearance_tolerance`` less than the finger radius; the palm
must not hold a point of a watertight mesh, and no surface sample of the
object (mesh or cloud) may lie deeper than one sample spacing inside the
palm's cylinder (a palm point that happens to fall within half a
spacing of one sample, the test before, is no measure of depth: the same
Tucano grasp passed on the mesh 1.9 mm into it and failed on a cloud 2.9 mm
into it, on one palm point of 2460); the wrapped fingers may penetrate the
object by at most ``penetration_tolerance``. A hand whose palm alone meets
the object stands back along Dir1 until it clears (:func:`configure_at`).
When no origin candidate gives a feasible hand with Dir1 from c, those
where only the closing failed are tried with Dir1 turned in the loop plane,
about n, by each of :data:`FRAME_TURNS` in turn (``turn`` says by how
much): the hand then approaches o from a side, not from the loop's centre
(:func:`configure`).
Distances are to the exact mesh when the object is a mesh (trimesh), else
to the nearest cloud sample. Where a cloud's known surface is the fit's
guess far from any sensor data, the wrapped fingers (closing and their
check) keep off that guess grown by its ``uncertainty``
(:class:`ObjectDistance`, :func:`cageloop.planner.pipeline.guess_uncertainty`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .. import _core
from ..core.topology import plane_normal
from ..stages.verify import exact_distance
from ..surface.offset import OffsetField
from . import ros
from .gripper import Gripper, HandModel, HandPose
from .scene import APPROACH, Scene, path_conflict, pregrasp_pose, scene_conflict


@dataclass
class Grasp:
    """A gripper configuration for one loop.

    Attributes
    ----------
    origin, dir1, dir2, normal : (3,) float
        o (metres) and the unit axes of the hand frame.
    pose : (4, 4) float
        Rotation columns Dir1, Dir2, n; translation o + standoff·Dir1.
    opening_angle : float
        Full opening 2θ_o of the free inward cone at o, degrees.
    origin_index : int
        Index of o among the loop points.
    pregrasp, wrapped : HandPose
    feasible : bool
    reason : str
        Why not feasible ('' when feasible).
    min_clearance : float
        Smallest distance from the open hand's finger surfaces to the object, metres.
    max_penetration : float
        Deepest penetration of the wrapped fingers into the object, metres.
    standoff : float
        How far the hand stands back from o along Dir1 so the palm clears
        the object (0 unless the palm at o met it), metres.
    palm_depth : float
        How deep the object's samples reach into the palm at the pose, metres.
    turn : float
        Degrees by which Dir1 is turned about n from (o − c) (0 unless the
        frame of §V-B gave no feasible hand: :data:`FRAME_TURNS`).
    """

    origin: np.ndarray
    dir1: np.ndarray
    dir2: np.ndarray
    normal: np.ndarray
    pose: np.ndarray
    opening_angle: float
    origin_index: int
    pregrasp: HandPose
    wrapped: HandPose
    feasible: bool = True
    reason: str = ""
    min_clearance: float = 0.0
    max_penetration: float = 0.0
    standoff: float = 0.0
    palm_depth: float = 0.0
    turn: float = 0.0
    checks: dict = field(default_factory=dict)

    def tcp_pose(self, hand: Gripper) -> np.ndarray:
        """(4, 4): the pose of the hand's tool centre point, ``pose``
        translated by the profile's ``tcp_offset`` (:func:`cageloop.planner.ros.tcp_pose`)."""
        return ros.tcp_pose(self.pose, hand.tcp_offset)

    def pose_stamped(self, hand: Gripper, frame_id: str = "world") -> dict:
        """``geometry_msgs/PoseStamped`` of the TCP at the grasp (the
        plan's frame, named `frame_id`)."""
        return ros.pose_stamped(self.pose, frame_id, hand.tcp_offset)

    def pregrasp_pose_stamped(self, hand: Gripper, frame_id: str = "world") -> dict:
        """``geometry_msgs/PoseStamped`` of the TCP where the open hand
        starts its straight approach, :data:`cageloop.planner.scene.APPROACH` back."""
        return ros.pose_stamped(pregrasp_pose(self.pose), frame_id, hand.tcp_offset)

    def joint_state(self, hand: Gripper) -> dict:
        """``{"pregrasp": JointState, "wrapped": JointState}``: the open and
        the wrapped hand's joint targets, the hand's joint names and radians
        (:meth:`cageloop.planner.gripper.Gripper.joint_state`)."""
        return {"pregrasp": hand.joint_state(self.pregrasp), "wrapped": hand.joint_state(self.wrapped)}

    def to_dict(self, hand: Gripper, frame_id: str = "world") -> dict:
        """The grasp for the plan's JSON; `frame_id` names the frame of its
        poses in the stamped ones."""
        r = lambda a: np.round(np.asarray(a, float), 7).tolist()
        return {
            "origin": r(self.origin), "dir1": r(self.dir1), "dir2": r(self.dir2), "normal": r(self.normal),
            "opening_angle": round(float(self.opening_angle), 4), "pose": r(self.pose),
            "pregrasp": self.pregrasp.to_dict(hand), "wrapped": self.wrapped.to_dict(hand),
            "feasible": bool(self.feasible), "reason": self.reason,
            "min_clearance": round(float(self.min_clearance), 7),
            "max_penetration": round(float(self.max_penetration), 7),
            "standoff": round(float(self.standoff), 7), "turn": round(float(self.turn), 4),
            "pregrasp_pose": r(pregrasp_pose(self.pose)),
            "approach": {"direction": r(-self.pose[:3, 0]), "distance": APPROACH},
            "tcp_offset": [float(v) for v in hand.tcp_offset],
            "pose_stamped": self.pose_stamped(hand, frame_id),
            "pregrasp_pose_stamped": self.pregrasp_pose_stamped(hand, frame_id),
            "approach_vector": ros.vector3(-self.pose[:3, 0]), "approach_distance": APPROACH,
            "joint_state": self.joint_state(hand),
        }


class ObjectDistance:
    """Distance from points to the object: exact mesh when given
    (signed: negative inside a watertight mesh), else nearest sample.

    ``uncertainty`` (n,) metres, or None (all 0): how far outside each
    sample the true surface may lie (the fit's guesses where no sensor saw
    the object, :func:`cageloop.planner.pipeline.guess_uncertainty`). Asked for the
    distance to the surface so grown (``grown=True``), each sample counts
    as a ball of that radius (among its 8 nearest samples to a point)."""

    #: Samples searched for the nearest grown ball (``GROWN_NEIGHBOURS`` of
    #: rust/core/src/hand.rs, which answers the queries).
    GROWN_NEIGHBOURS = 8

    def __init__(self, samples: np.ndarray, mesh: trimesh.Trimesh | None = None,
                 uncertainty: np.ndarray | None = None):
        self.mesh = mesh if mesh is not None and len(mesh.faces) else None
        self.watertight = bool(self.mesh is not None and self.mesh.is_watertight)
        self.exact = None if self.mesh is None else exact_distance(self.mesh)
        self.samples = np.asarray(samples, float).reshape(-1, 3)
        self.tree = cKDTree(self.samples)
        self.spacing = float(np.median(self.tree.query(samples[: min(len(samples), 2000)], k=2)[0][:, 1]))
        self.uncertainty = None
        if uncertainty is not None and np.any(np.asarray(uncertainty) > 0):
            self.uncertainty = np.asarray(uncertainty, float).reshape(len(self.samples))
        #: the same samples in the Rust core, for the hand's closing search
        self.near = _core.SampleDistance(np.ascontiguousarray(self.samples), self.uncertainty)

    def approximate(self, points: np.ndarray, grown: bool = False) -> np.ndarray:
        """Distance to the nearest surface sample (n,): fast, unsigned,
        within about a sample spacing of the true distance near the surface;
        to the nearest sample's ball of its uncertainty when `grown`."""
        points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return self.near.distance(points, grown=bool(grown and self.uncertainty is not None))

    def __call__(self, points: np.ndarray, exact_within: float = np.inf, grown: bool = False) -> np.ndarray:
        """Distance (n,) from points (n, 3); exact (mesh) for the points whose
        sample distance is below `exact_within`, the sample distance for the
        others (farther points need no precision). `grown`: see
        :meth:`approximate` (meshes have no uncertainty)."""
        points = np.asarray(points, float).reshape(-1, 3)
        dist = self.approximate(points, grown)
        if self.mesh is None:
            return dist
        near = dist < exact_within
        inside = self.mesh.contains(points) if self.watertight else np.zeros(len(points), bool)
        near |= inside
        if near.any():
            _, exact, _ = self.exact.closest(points[near])
            dist[near] = np.where(inside[near], -exact, exact)
        return dist

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether points (n, 3) are inside the object (n,) bool: exact for a
        watertight mesh, else within half a sample spacing of a sample."""
        points = np.asarray(points, float).reshape(-1, 3)
        if self.watertight:
            return self.mesh.contains(points)
        return self.tree.query(points)[0] < 0.5 * self.spacing

    def depth_in_cylinder(self, centre: np.ndarray, axis: np.ndarray, radius: float, thickness: float) -> float:
        """How deep the object's samples reach into a solid cylinder (face
        centre (3,), unit axis (3,) into the body, radius and thickness,
        metres): the largest distance of a sample inside it from the
        cylinder's boundary, 0 when none is inside."""
        centre, axis = np.asarray(centre, float), np.asarray(axis, float)
        reach = math.hypot(radius, 0.5 * thickness)
        near = self.tree.query_ball_point(centre + 0.5 * thickness * axis, reach)
        if not near:
            return 0.0
        rel = self.samples[near] - centre
        along = rel @ axis
        across = np.linalg.norm(rel - along[:, None] * axis, axis=1)
        depth = np.minimum(np.minimum(along, thickness - along), radius - across)
        return float(max(0.0, depth.max()))


def oriented_plane_normal(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the least-squares plane of points (k, 3), on the
    side of `up` (ties: towards +x, then +y, +z)."""
    n = plane_normal(points)
    s = float(n @ up)
    if abs(s) < 1e-9:
        s = next((float(v) for v in n if abs(v) > 1e-9), 1.0)
    return n if s > 0 else -n


def cone_axes(loop: np.ndarray, f: OffsetField, normal: np.ndarray, on_surface_tol: float) -> np.ndarray:
    """Outward cone axis (k, 3) per loop point: ∇f/‖∇f‖ on S_r, else the
    Remark's t_p × n oriented away from the loop centre."""
    values, grad = f.gradient(loop)
    axes = grad / np.maximum(np.linalg.norm(grad, axis=1, keepdims=True), 1e-300)
    tangent = np.roll(loop, -1, axis=0) - np.roll(loop, 1, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-300)
    remark = np.cross(tangent, normal)
    outward = loop - loop.mean(axis=0)
    flip = np.einsum("ij,ij->i", remark, outward) < 0
    remark[flip] *= -1.0
    off = np.abs(values - f.r) > on_surface_tol
    axes[off] = remark[off]
    return axes


def cone_openings(loop: np.ndarray, axes: np.ndarray, samples: "_core.SampleDistance", reach: float) -> np.ndarray:
    """Half-angle θ_p (k,), radians, of the widest cone at each loop point
    about its axis containing no object sample within `reach`: the arc
    cosine of the largest cosine between the axis and the direction to a
    sample that near (π when none is), the samples' k-d tree in the Rust
    core (:meth:`cageloop._core.SampleDistance.largest_cosines`)."""
    cosine = samples.largest_cosines(np.ascontiguousarray(loop, dtype=np.float64),
                                     np.ascontiguousarray(axes, dtype=np.float64), float(reach))
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def hand_frame(loop: np.ndarray, o: np.ndarray, up: np.ndarray, turn: float = 0.0):
    """(Dir1, Dir2, n, pose 4×4) of §V-B for origin o (3,) on the loop
    (k, 3); Dir1 turned by `turn` degrees about n (towards Dir2 for
    positive turns)."""
    n = oriented_plane_normal(loop, up)
    c = loop.mean(axis=0)
    d1 = (o - c) - ((o - c) @ n) * n
    if np.linalg.norm(d1) < 1e-12:  # o at the centre: any in-plane direction
        d1 = np.cross(n, np.eye(3)[np.argmin(np.abs(n))])
    d1 /= np.linalg.norm(d1)
    a = math.radians(turn)
    d1 = math.cos(a) * d1 + math.sin(a) * np.cross(n, d1)
    d2 = np.cross(n, d1)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = d1, d2, n, o
    return d1, d2, n, pose


def loop_branches(loop: np.ndarray, index: int, pose: np.ndarray):
    """The loop in the hand frame (k, 3), as two branches leaving o: towards
    +Dir2 and towards −Dir2, each ordered from o and running to the point
    half way round (each side's fingers follow their own half)."""
    local = (loop - pose[:3, 3]) @ pose[:3, :3]
    ring = np.roll(local, -index, axis=0)
    half = len(ring) // 2 + 1
    forward = ring[:half]
    backward = np.vstack([ring[:1], ring[::-1]])[:half]
    if forward[1:4, 1].mean() < backward[1:4, 1].mean():
        forward, backward = backward, forward
    return forward, backward


def wrap_pose(model: HandModel, loop: np.ndarray, index: int, pose: np.ndarray, distance: ObjectDistance,
              threshold: float) -> HandPose:
    """Close each finger along its loop branch: every link turns towards the
    angle that puts its far joint on the loop (the first point of the
    branch, from where the link before reached it, at the link's length),
    within the joint limits, but no further than contact; a link with
    nothing ahead to follow curls round (the proximal by 90°, the others to
    their upper limit). Contact: the link's axis, sampled every 5 mm, comes
    nearer the object's samples (grown by their uncertainty) than the
    finger radius less `threshold` metres. The angle is searched from the
    target back to the lower limit in 5° steps (contact is not monotone in
    the angle: a straight link may hit a far part that a curled one clears),
    then bisected three times towards the penetrating side; the lower limit
    when every angle penetrates. Angles in degrees; the search runs in the
    Rust core (``Hand.wrap``, rust/core/src/hand.rs)."""
    plus, minus = loop_branches(loop, index, pose)
    angles = model.core.wrap(plus=np.ascontiguousarray(plus[:, :2]), minus=np.ascontiguousarray(minus[:, :2]),
                             pose=np.ascontiguousarray(pose, dtype=np.float64), object=distance.near,
                             threshold=float(threshold))
    return HandPose(model.g.spread_limits[0], [tuple(float(a) for a in row) for row in angles])


#: Turns of Dir1 about n, degrees, tried in this order when no origin
#: candidate gives a feasible hand with the frame of §V-B, at the origins
#: where the open hand and palm clear the object (only the closing failed).
#: Why: Dir1 from the loop's centre is one way in of many. From a two-view
#: scan of Kitten (benchmarks/noise.py, seed 3) the clean best loop was
#: found but its fingertips stopped 46 mm apart round a part 43 mm wide;
#: turned by -20° they close round it (4.0 mm into the true mesh). Tried at
#: every origin, not only those, the turns gave Tucano's clean mesh a best
#: loop feasible from one frame of twenty, which its clouds do not rank first.
FRAME_TURNS = (-10.0, 10.0, -20.0, 20.0)

#: Degrees Dir1 is turned about n, in this order, for the origins whose hand
#: met the table, an obstacle or the object on its way in: the hand then
#: approaches the loop from another side of its plane (from above, where a
#: vertical loop's widest cone faces the table).
SCENE_TURNS = (45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)


def configure(loop: np.ndarray, f: OffsetField, hand: Gripper, samples: "_core.SampleDistance",
              distance: ObjectDistance, up: np.ndarray, voxel: float, clearance_tolerance: float | None = None,
              penetration_tolerance: float | None = None, candidates: int = 4,
              turns=FRAME_TURNS, scene: Scene = Scene(), scene_turns=SCENE_TURNS) -> Grasp:
    """The §V-B configuration of one loop (k, 3) and its interference check.

    o is the loop point with the widest free cone; when the hand cannot cage
    the object from there, the next widest cones (at least an eighth of the
    loop apart) are tried, up to `candidates` in all, then those of them
    where only the closing failed (the open hand and palm clear the object)
    with Dir1 turned about n by each of `turns` (degrees), and the first
    feasible configuration is kept (else the widest-cone one of §V-B, with
    its reasons). A feasible configuration in which a finger cannot flex
    from its open angle without entering the object (``checks
    ["fingers_open"]``: it lies beside the palm on a part that juts out of
    the loop plane, and the cage rests on the other fingers) gives way to
    the next origin whose fingers all wrap; it is kept when none does.
    Measured on the big pliers of benchmarks/grasp_success.py: the widest
    cone (193°) left F1 open over the pivot disc, and F2 and F3 pinched the
    neck so near the disc that in two trials of ten F3 pressed on its round
    flank and the pliers sagged 34–35 mm into the cage; the next origin
    (190°) wraps all three and holds in 10 of 10 (0.8–4.7 mm)."""
    n = oriented_plane_normal(loop, up)
    axes = cone_axes(loop, f, n, on_surface_tol=0.5 * voxel)
    theta = cone_openings(loop, axes, samples, hand.finger_length)
    at = lambda index, turn=0.0: configure_at(loop, index, theta[index], hand, distance, up, voxel,  # noqa: E731
                                              clearance_tolerance, penetration_tolerance, turn, scene)
    tried, idle = [], None
    for index in origin_candidates(loop, theta, candidates):
        grasp = at(index)
        if grasp.feasible and not grasp.checks["fingers_open"]:
            return grasp
        if grasp.feasible and idle is None:
            idle = grasp  # feasible, but a finger cannot flex at all: kept if no origin does better
        tried.append(grasp)
    if idle is not None:
        return idle
    closing_only = [g.origin_index for g in tried if g.checks.get("approach_clear")]
    blocked = [g.origin_index for g in tried if g.checks.get("only_way_in")]
    turned = first_feasible(at, closing_only, turns) or first_feasible(at, blocked, scene_turns)
    return turned or tried[0]


def first_feasible(at, indices: list, turns) -> Grasp | None:
    """The first feasible ``at(index, turn)`` over `turns` (degrees, outer)
    and `indices` (loop points, inner), or None."""
    for turn in turns:
        for index in indices:
            grasp = at(index, turn)
            if grasp.feasible:
                return grasp
    return None


def origin_candidates(loop: np.ndarray, theta: np.ndarray, count: int) -> list:
    """Loop indices by decreasing cone opening, each at least 1/8 of the loop
    (by index) from those before."""
    k = len(loop)
    out = []
    for i in np.argsort(-theta, kind="stable"):
        if all(min(abs(i - j), k - abs(i - j)) >= k / 8 for j in out):
            out.append(int(i))
        if len(out) == count:
            break
    return out


def configure_at(loop, index, theta, hand, distance, up, voxel, clearance_tolerance, penetration_tolerance,
                 turn: float = 0.0, scene: Scene = Scene()):
    """Frame, hand postures and checks with o = loop[index]; when only the
    palm meets the object, once more with the hand stood back along Dir1
    by the palm's depth and a sample spacing (at most the finger radius):
    the palm's face at o is a disc 2·palm_radius wide in the plane of n and
    Dir2, which meets a body that leans out above or below the loop (on
    Tucano the loop round the body, 1.9 mm), while the fingers still follow
    the loop from a few millimetres further out. `turn`: see :func:`hand_frame`."""
    grasp = configure_standing_off(loop, index, theta, hand, distance, up, voxel, clearance_tolerance,
                                   penetration_tolerance, 0.0, turn, scene)
    standoff = grasp.palm_depth + distance.spacing
    only_palm = grasp.reason.startswith("the palm") and ";" not in grasp.reason
    if grasp.feasible or not only_palm or standoff > hand.finger_radius:
        return grasp
    retry = configure_standing_off(loop, index, theta, hand, distance, up, voxel, clearance_tolerance,
                                   penetration_tolerance, standoff, turn, scene)
    return retry if retry.feasible else grasp


def configure_standing_off(loop, index, theta, hand, distance, up, voxel, clearance_tolerance,
                           penetration_tolerance, standoff: float, turn: float = 0.0,
                           scene: Scene = Scene()) -> Grasp:
    """Frame, hand postures and checks with o = loop[index], Dir1 turned by
    `turn` degrees about n, and the hand `standoff` metres back from o
    along Dir1."""
    o = loop[index]
    d1, d2, n, pose = hand_frame(loop, o, up, turn)
    pose[:3, 3] = o + standoff * d1
    model = HandModel(hand)
    tol = 0.5 * hand.finger_radius if penetration_tolerance is None else penetration_tolerance
    # closing searches with the fast nearest-sample distance, stopping at
    # half the tolerance; the final check below measures against the exact mesh
    pre, wrapped = model.open_pose(), wrap_pose(model, loop, index, pose, distance, 0.5 * tol)
    grasp = Grasp(o, d1, d2, n, pose, math.degrees(2 * theta), index, pre, wrapped, standoff=float(standoff),
                  turn=float(turn))
    check_interference(grasp, model, distance, voxel if clearance_tolerance is None else clearance_tolerance, tol)
    check_enclosure(grasp, model, loop)
    check_scene(grasp, model, distance, scene)
    grasp.checks["fingers_open"] = fingers_open(hand, pre, wrapped)
    return grasp


def check_scene(grasp: Grasp, model: HandModel, distance: ObjectDistance, scene: Scene) -> None:
    """Mark `grasp` infeasible when its open hand, on the straight approach
    from the pre-grasp (:data:`cageloop.planner.scene.APPROACH` out along +Dir1),
    runs into the object (:func:`cageloop.planner.scene.path_conflict`), or when
    the open hand on its way or the wrapped hand meets the table or an
    obstacle (:func:`cageloop.planner.scene.scene_conflict`). Either also means the
    hand does not reach its loop (``checks["approach_clear"]`` False).
    Runs after the other checks: ``checks["only_way_in"]`` says whether
    these alone made the grasp infeasible."""
    path = path_conflict(model, grasp.pose, grasp.pregrasp, distance.approximate)
    blocked = scene_conflict(model, grasp.pose, grasp.pregrasp, grasp.wrapped, scene)
    reasons = [r for r in (path, blocked) if r]
    # the hand would cage its loop but for the way in or the scene: another
    # approach direction may do (configure's scene turns)
    grasp.checks.update(path_clear=not path, scene_clear=not blocked, only_way_in=grasp.feasible and bool(reasons))
    if reasons:
        grasp.checks["approach_clear"] = False
        grasp.feasible = False
        grasp.reason = "; ".join([x for x in (grasp.reason,) if x] + reasons)


def fingers_open(hand: Gripper, pre: HandPose, wrapped: HandPose) -> list:
    """Names of the fingers whose wrapped proximal link has not flexed from
    the pre-grasp: every angle towards the loop entered the object
    (:func:`wrap_pose`'s closing search gave up), so the finger takes no part in
    the cage."""
    return [f.name for f, a, b in zip(hand.finger_layout, pre.fingers, wrapped.fingers) if b[0] <= a[0]]


def finger_penetration(model: HandModel, finger: int, angles, pose: np.ndarray, distance: ObjectDistance,
                       spacing: float = 0.005) -> float:
    """Deepest penetration (m, 0 when clear) into the object's grown samples
    of finger `finger` (index into the layout) posed by its first
    len(`angles`) link angles (degrees, spread 0) and `pose` (4, 4): the
    measure :func:`wrap_pose`'s closing search stops at (Rust core)."""
    return model.core.finger_penetration(int(finger), [float(a) for a in angles],
                                         np.ascontiguousarray(pose, dtype=np.float64), distance.near, spacing)


def check_enclosure(grasp: Grasp, model: HandModel, loop: np.ndarray, need: float = 0.5) -> None:
    """A cage needs the fingers round the object, in the loop plane:

    * coverage: the loop arcs from o to the loop points nearest the two
      sides' fingertips must cover at least `need` of the loop;
    * closure: the two sides' finger chains cross each other (they
      interleave behind a thin part), or the free gap left between their
      fingertips (distance less 2r) is narrower than the object inside the
      loop (the loop's smallest width less 2r), so it cannot slip out
      between them.
    Either failing marks the grasp infeasible."""
    r = model.g.finger_radius
    local = (np.roll(loop, -grasp.origin_index, axis=0) - grasp.pose[:3, 3]) @ grasp.pose[:3, :3]
    ring = local[:, :2]
    seg = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    total = seg.sum()
    forward_is_plus = ring[1:4, 1].mean() >= 0
    reach, tips, chains = {1.0: 0.0, -1.0: 0.0}, {1.0: [], -1.0: []}, {1.0: [], -1.0: []}
    for finger, angles in zip(model.g.finger_layout, grasp.wrapped.fingers):
        chain = model.finger_points(finger, grasp.wrapped.spread, list(angles))[:, :2]
        tip = chain[-1]
        side = 1.0 if finger.base[0] >= 0 else -1.0
        nearest = int(np.argmin(np.linalg.norm(ring - tip, axis=1)))
        along = arc[nearest] if (side > 0) == forward_is_plus else (total - arc[nearest]) % total
        reach[side] = max(reach[side], along)
        tips[side].append(tip)
        chains[side].append(chain)
    coverage = float(min(1.0, (reach[1.0] + reach[-1.0]) / total))
    crossed = any(polylines_cross(a, b) for a in chains[1.0] for b in chains[-1.0])
    gap = min(np.linalg.norm(a - b) for a in tips[1.0] for b in tips[-1.0]) - 2 * r if tips[1.0] and tips[-1.0] else np.inf
    if crossed:
        gap = min(gap, 0.0)
    width = smallest_width(ring) - 2 * r
    grasp.checks.update(coverage=coverage, fingertip_gap=float(gap), object_width=float(width))
    reasons = []
    if coverage < need:
        reasons.append(f"the wrapped fingers cover only {100 * coverage:.0f}% of the loop")
    if gap >= width:
        reasons.append(f"the fingertips leave a {gap * 1000:.0f} mm gap, wider than the object ({width * 1000:.0f} mm)")
    if reasons:
        grasp.reason = "; ".join([x for x in (grasp.reason,) if x] + reasons)
        grasp.feasible = False


def polylines_cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two planar polylines (n, 2), (m, 2) intersect."""
    def orient(p, q, s):
        return np.sign((q[0] - p[0]) * (s[1] - p[1]) - (q[1] - p[1]) * (s[0] - p[0]))

    for p, q in zip(a[:-1], a[1:]):
        for s, t in zip(b[:-1], b[1:]):
            if orient(p, q, s) * orient(p, q, t) < 0 and orient(s, t, p) * orient(s, t, q) < 0:
                return True
    return False


def smallest_width(ring: np.ndarray, directions: int = 180) -> float:
    """Smallest caliper width of a planar point set (k, 2), metres."""
    a = np.linspace(0.0, np.pi, directions, endpoint=False)
    proj = ring @ np.stack([np.cos(a), np.sin(a)])
    return float(np.ptp(proj, axis=0).min())


def wrapped_penetration(grasp: Grasp, model: HandModel, distance: ObjectDistance,
                        exact_within: float | None = None) -> float:
    """Deepest reach (m, 0 when clear) of the grasp's wrapped fingers into
    the object as `distance` measures it, grown by its uncertainty: against
    its mesh for finger points within `exact_within` (m; default 2r) of its
    samples."""
    axes, radii, _ = model.sample_points(grasp.wrapped, grasp.pose)
    within = 2 * model.g.finger_radius if exact_within is None else exact_within
    return float(max(0.0, (radii - distance(axes, exact_within=within, grown=True)).max()))


def check_interference(grasp: Grasp, model: HandModel, distance: ObjectDistance, clearance_tolerance: float,
                       penetration_tolerance: float) -> None:
    """Fill in feasible/reason/min_clearance/max_penetration."""
    axes, radii, palm = model.sample_points(grasp.pregrasp, grasp.pose)
    reach = 2 * model.g.finger_radius
    finger_gap = distance(axes, exact_within=reach) - radii
    grasp.min_clearance = float(finger_gap.min())
    reasons = []
    if grasp.min_clearance < -clearance_tolerance:
        reasons.append(f"the open hand's fingers reach {-grasp.min_clearance * 1000:.1f} mm into the object")
    grasp.palm_depth = distance.depth_in_cylinder(*model.palm(grasp.pose))
    palm_inside = distance.inside(palm) if distance.watertight else np.zeros(0, bool)
    if palm_inside.any():
        reasons.append(f"the palm intersects the object ({palm_inside.sum()} of {len(palm)} palm samples inside)")
    elif grasp.palm_depth > distance.spacing:
        reasons.append(f"the palm reaches {grasp.palm_depth * 1000:.1f} mm into the object's samples")
    grasp.checks["approach_clear"] = not reasons  # the open hand and the palm clear the object
    grasp.max_penetration = wrapped_penetration(grasp, model, distance)
    if grasp.max_penetration > penetration_tolerance:
        reasons.append(f"the wrapped fingers penetrate the object by {grasp.max_penetration * 1000:.1f} mm")
    grasp.feasible = not reasons
    grasp.reason = "; ".join(reasons)
