"""Stage 11 (paper §V-B, §VI-C): does the grasp hold? Grasp and lift in MuJoCo.

The simulated version of the paper's experiment with a Barrett WAM and a
BH8-282 hand: an object counts as grasped if it does not escape during a
lift of about 10 cm; ten trials per object, the object turned between
trials (Table I).

Scene (:mod:`cageloop.sim.scene`): a table plane, the object as a free body
(convex parts from :mod:`cageloop.sim.decompose`, mass from its volume and a
density of :data:`DENSITY` kg/m³ unless given), the hand generated from the
gripper profile with the interference check's kinematics, its wrist moved
by three slide servos along a commanded path.

Frames. The object's *rest frame* is its input frame moved so its lowest
point is on the table (z = 0) and its centre of mass above the origin, then
let settle under gravity (an object that tips over is planned for as it
lies). An object lying flat (pliers, a statuette on its back) leaves no
room under it for fingers on a table, so it can instead be presented on a
*fixture* (``stand=(radius, height)``, ``--fixture HEIGHT``): its lowest
point that high above the table, welded in place until the lift begins,
then held by the hand alone. Plans are made once per object in the rest frame; each trial turns
the object about the vertical axis through its centre of mass by a new
angle (stratified: trial k in [k, k+1)·360°/N) and shifts it by up to
``protocol.shift`` (2 cm) in the table plane, and the plan is transformed by the same
rigid motion. That is exact, not an approximation of replanning: the
pipeline is equivariant under rotations about gravity and translations (up
to its voxel grid, which turns with the object under this scheme), so one
plan serves every trial and 10 trials cost one plan. The hand is commanded
from the *perceived* pose, the true one with a small error (Gaussian,
σ 2 mm in x and y and 1° about z by default, or a named level of
:mod:`cageloop.sim.protocol`: up to 20 mm and 15°, and tilted for objects that
stand), as a depth camera would give.

Which loop. A method's loops in its order (cageloop: the plan's, feasible
grasps first; surface loops: by score alone, feasible or not, as a method
blind to the finger thickness would); the first whose hand stays clear of
the table along the approach and when wrapped, and whose straight
approach does not run into the object (deeper than
:data:`PATH_TOLERANCE`), is executed: the planner knows neither the table
nor the approach path. With none: "collision on approach"; with no
candidate at all (the planner found no loop): "no grasp".

Trial, in simulated time:

1. 0.2 s at the approach pose: the grasp pose moved by ``approach``
   (0.10 m) along +Dir1, the hand open in its pre-grasp;
2. approach in 1.0 s (minimum-jerk) along −Dir1 to the grasp pose;
   *collision on approach* if the object moves more than
   :data:`APPROACH_MOVE` (5 mm) or turns more than 5°, or (held on a
   fixture, where it cannot move away) the hand presses on it with more
   than :data:`APPROACH_FORCE` (25 N), or the wrist lags its command by
   more than 10 mm (blocked);
3. close: planned grasps drive every joint linearly in 1.0 s from the
   pre-grasp to the ``wrapped`` angles, then go on for 0.6 s as the hand's
   own closing does (the top-down baseline closes only so, 1.2 s from the
   open hand): one motor per finger, the distal link coupled to the
   proximal (``distal_coupling``); when the proximal link is stopped the
   distal goes on alone (the BH8's TorqueSwitch); every stopped joint is
   then commanded ``protocol.squeeze`` (10°) past where it stopped, so the
   position servos press with up to their torque limits; 0.3 s to settle.
   *No closure* if no finger or the palm touches the object then;
4. lift 0.10 m in 1.0 s along +z, hold 2.0 s.

Success: at the end of the hold the object's centre of mass is at least
``protocol.min_rise`` (0.05 m) higher than before the lift (it left the
table with the hand) and has moved at most ``protocol.max_slip`` (0.03 m) relative to
the palm since the fingers closed. Otherwise *dropped during lift* (it
stayed behind or fell) or *slipped in the hand* (lifted, but moved more
than max_slip in the hand). With ``protocol.shake`` the wrist shakes
after the lift (±3 cm at 2 Hz for 2 s) before the hold. The friction
between hand and object is ``protocol.friction``.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..core.errors import CageloopInputError, check_seed, is_whole_number
from ..core.gl import import_mujoco
from ..io.files import compact_json, json_ready
from ..planner.gripper import Gripper, HandModel, HandPose
from ..planner.hands import load_gripper
from ..planner.scene import (
    APPROACH, PATH_TOLERANCE, Scene, check_up, file_type_of, path_conflict, rest_rotation, scene_conflict,
)
from .antipodal import antipodal_grasps
from .candidates import (
    Candidate, candidates_from_json, candidates_from_plan, check_plan_object, plan_transform,
)
from .protocol import SimProtocol, wilson_interval
from .scene import ObjectBody, quat_to_rotation, rotation_to_quat, scene_model, scene_spec, TIMESTEP

mujoco, GL_ERROR = import_mujoco()

SCHEMA = "cageloop.sim/1"
METHODS = ("cageloop", "surface", "topdown", "antipodal")
ANTIPODAL_FRICTION = 0.5  # μ the antipodal planner assumes: it does not know the protocol's
DENSITY = 600.0          # kg/m³ (wood, filled plastic): the object's default density
APPROACH_MOVE = 0.005    # m: the object pushed farther on approach is a collision
APPROACH_TURN = 5.0      # degrees
APPROACH_LAG = 0.010     # m: the wrist blocked on its way
APPROACH_FORCE = 25.0    # N: the hand pressing harder on a fixture-held object on its way in (the
#                          arm servo's 4000 N/m over ~6 mm: deeper than the planner's own one-voxel
#                          clearance tolerance for the open hand)
TABLE_MARGIN = 0.002     # m: hand samples below table + margin hit the table
FLAT_RATIO = 1.0 / 3.0   # an object lower than this fraction of its widest horizontal extent lies flat
SHAKE_TURN = (0.0, 1.0, 0.0)  # world axis the wrist turns about while shaking (it moves along x)
HOLD_GAIN = 10.0         # a held joint's stiffness over its servo's: gearing that does not backdrive


@dataclass
class SimObject:
    """An object ready for trials: rest-frame mesh and convex parts."""

    name: str
    mesh: trimesh.Trimesh            # rest frame
    body: ObjectBody                 # rest frame
    rest: np.ndarray                 # 4×4, input frame → rest frame
    fidelity: dict
    scale: float = 1.0
    settled: dict = field(default_factory=dict)
    stand: tuple | None = None       # (radius, height): held on a fixture this high until the lift
    _tree: cKDTree | None = None

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            pts = trimesh.sample.sample_surface(self.mesh, 20000, seed=0)[0]
            self._tree = cKDTree(pts)
        return self._tree


@dataclass
class TrialResult:
    angle: float
    shift: tuple
    loop: dict
    success: bool
    failure: str | None
    detail: str
    displacement: list
    displacement_norm: float
    rise: float
    contacts: int
    sim_seconds: float
    wall_seconds: float

    def to_dict(self) -> dict:
        return {"angle": round(self.angle, 4), "shift": [round(float(s), 6) for s in self.shift],
                "loop": self.loop, "success": bool(self.success), "failure": self.failure,
                "detail": self.detail, "displacement": [round(float(v), 6) for v in self.displacement],
                "displacement_norm": round(float(self.displacement_norm), 6), "rise": round(float(self.rise), 6),
                "finger_contacts": int(self.contacts), "sim_seconds": round(self.sim_seconds, 3),
                "wall_seconds": round(self.wall_seconds, 3)}


@dataclass
class SimResult:
    object: SimObject
    method: str
    gripper: Gripper
    trials: list
    seed: int
    settings: dict
    timings: dict = field(default_factory=dict)
    message: str = ""

    @property
    def success_rate(self) -> float:
        return sum(t.success for t in self.trials) / len(self.trials) if self.trials else 0.0

    def to_dict(self, timings: bool = True) -> dict:
        doc = {"schema": SCHEMA, "object": {"source": self.object.name, "scale": self.object.scale,
                                              "size": round(float(np.ptp(self.object.mesh.bounds, axis=0).max()), 6),
                                              "mass": round(self.object.body.mass, 6),
                                              "settled": self.object.settled},
               "method": self.method, "gripper": self.gripper.name, "seed": int(self.seed),
               "settings": self.settings, "decomposition": json_ready(self.object.fidelity),
               "success_rate": round(self.success_rate, 6), "successes": sum(t.success for t in self.trials),
               "success_interval": [round(v, 6) for v in wilson_interval(sum(t.success for t in self.trials),
                                                                       len(self.trials))],
               "trials": [t.to_dict() for t in self.trials], "message": self.message}
        if timings:
            doc["timings"] = {k: round(v, 3) for k, v in self.timings.items()}
        return doc

    def to_json(self, timings: bool = True) -> str:
        """Exactly the CLI's JSON output."""
        return compact_json(json.dumps(self.to_dict(timings), indent=1) + "\n")


# ---------------------------------------------------------------- the object

def rigid(rotation=None, translation=None) -> np.ndarray:
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = rotation
    if translation is not None:
        t[:3, 3] = translation
    return t


def rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def mass_properties(mesh: trimesh.Trimesh, parts, density: float, mass: float | None):
    """(mass, com (3,), inertia (3, 3) about the com) of the object: from the
    mesh when it is watertight, else from the union of its parts."""
    solid = mesh if mesh.is_watertight and mesh.volume > 0 else None
    if solid is None:
        from .decompose import Decomposition, union_mesh

        solid = union_mesh(Decomposition(parts))
    volume = float(solid.volume)
    m = density * volume if mass is None else float(mass)
    inertia = np.asarray(solid.moment_inertia, float) / max(float(solid.mass), 1e-300) * m
    return m, np.asarray(solid.center_mass, float), inertia


def prepare_object(source, size: float | None = None, density: float = DENSITY, mass: float | None = None,
                   probes=(), name: str | None = None, use_cache: bool = True, stand=None,
                   up: str = "auto", notify=None) -> SimObject:
    """Load the object, decompose it into convex parts (cached), give it a
    mass and let it settle on the table; returns it in its rest frame.
    ``stand=(radius, height)`` presents it instead on a fixture: its lowest
    point `height` above the table, held in place (a weld) until the hand
    lifts, for objects lying flat, which no hand reaches under on a table
    (`radius` is kept for the record).

    `probes` are segments in the input frame (scaled) that must stay free
    of parts (see :func:`cageloop.sim.decompose.decompose`); for the bundled
    mug the handle probe is added by itself. `up`: which way is up, as
    for :func:`cageloop.plan` (:func:`cageloop.planner.scene.rest_rotation`; ``"none"``
    keeps the file's frame, lowest point down). `notify(text)` is told
    when a convex decomposition that is not cached starts."""
    from ..surface.load import load_surface
    from .decompose import decompose, mug_hole_probe

    if density is not None and (not math.isfinite(density) or density <= 0):
        raise CageloopInputError(f"density must be a positive number of kg/m³, got {density!r}")
    if mass is not None and (not math.isfinite(mass) or mass <= 0):
        raise CageloopInputError(f"mass must be a positive number of kg, got {mass!r}")
    surface = load_surface(source, size, 2000, 0)
    if surface.mesh is None:
        raise CageloopInputError("simulate needs a mesh (a point cloud has no solid to simulate)")
    mesh = surface.mesh.copy()
    probes = list(probes)
    if isinstance(source, str) and source == "mug" and not Path(source).exists():
        probes.append(mug_hole_probe(scale=surface.scale))
    dec = decompose(mesh, probes=probes, use_cache=use_cache, notify=notify)
    m, com, inertia = mass_properties(mesh, dec.parts, density, mass)
    # placement: turned up (the plan's rotation), lowest point on the table,
    # centre of mass above the origin
    up = check_up(up)
    turn = np.eye(3) if up == "none" else rest_rotation(mesh, up, file_type_of(surface.source))[0]
    low = float((mesh.vertices @ turn.T)[:, 2].min())
    com_up = turn @ com
    lift = 0.0 if stand is None else float(stand[1])
    place = rigid(translation=[-com_up[0], -com_up[1], -low + lift]) @ rigid(turn)
    body = ObjectBody([(v, f) for v, f in dec.parts], m, com, inertia)
    if stand is None:
        settle, info = settle_object(body, place)
    else:
        settle, info = np.eye(4), {"fixture_height": float(stand[1])}
    rest = settle @ place
    rest_mesh = mesh.copy()
    rest_mesh.apply_transform(rest)
    parts = [(v @ rest[:3, :3].T + rest[:3, 3], f) for v, f in dec.parts]
    body = ObjectBody(parts, m, rest[:3, :3] @ com + rest[:3, 3], rest[:3, :3] @ inertia @ rest[:3, :3].T)
    label = name or (surface.source if isinstance(surface.source, str) else "<mesh>")
    fid = dict(dec.fidelity)
    fid["probes_blocked"] = list(fid.get("probes_blocked", []))
    return SimObject(label, rest_mesh, body, rest, fid, surface.scale, info,
                     None if stand is None else (float(stand[0]), float(stand[1])))


def settle_object(body: ObjectBody, place: np.ndarray, seconds: float = 1.5, extra=None) -> tuple:
    """Let the placed object come to rest on the table: the extra rigid
    motion (4×4, world) of its settling and a summary. `extra`, when given,
    is called with the scene's :class:`mujoco.MjSpec` before it compiles
    (to add bodies or geoms to the world)."""
    spec = scene_spec(body, place[:3, 3], rotation_to_quat(place[:3, :3]))
    if extra is not None:
        extra(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = pose_of(data, "object")
    mujoco.mj_step(model, data, nstep=int(seconds / TIMESTEP))
    end = pose_of(data, "object")
    motion = end @ np.linalg.inv(start)
    turn = rotation_angle(motion[:3, :3])
    speed = float(np.linalg.norm(data.qvel[:3]))
    return motion, {"turn_deg": round(turn, 3), "moved": round(float(np.linalg.norm(motion[:3, 3])), 6),
                    "speed": round(speed, 6)}


def pose_of(data, body: str) -> np.ndarray:
    b = data.body(body)
    return rigid(quat_to_rotation(b.xquat), b.xpos.copy())


def rotation_angle(r: np.ndarray) -> float:
    return math.degrees(math.acos(np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)))


# ---------------------------------------------------------------- candidates


def topdown_candidate(obj: SimObject, hand: Gripper, clearance: float = 0.005) -> Candidate:
    """Baseline (b): a plain top-down power grasp at the centre of mass.

    The palm faces down (Dir1 = +z) above the centre of mass, with the open
    fingers (which stand a finger radius out of the palm face) ``clearance``
    above the highest point of the object within the palm's radius of the
    vertical through it (else above the top); the fingers close across the
    object's narrower horizontal principal axis."""
    pts = obj.tree.data
    c = obj.body.com
    xy = pts[:, :2] - c[:2]
    evals, evecs = np.linalg.eigh(np.cov(xy.T))
    minor = np.array([evecs[0, 0], evecs[1, 0], 0.0])
    near = np.linalg.norm(xy, axis=1) < hand.palm_radius
    top = float(pts[near, 2].max() if near.any() else pts[:, 2].max())
    x = np.array([0.0, 0.0, 1.0])
    y = minor / np.linalg.norm(minor)
    z = np.cross(x, y)
    pose = rigid(np.column_stack([x, y, z]), [c[0], c[1], top + hand.finger_radius + clearance])
    return Candidate(0, pose, HandModel(hand).open_pose(), None, label="top-down power grasp at the centre of mass")


def table_scene() -> Scene:
    """The simulated table (z = 0 in the rest frame) as the planner's
    :class:`cageloop.planner.scene.Scene`, with the simulator's own tolerance: hand
    samples may reach :data:`TABLE_MARGIN` into it (the physics judges a
    graze). The planner keeps :data:`cageloop.planner.scene.SCENE_MARGIN` clear of
    it, so a hand it calls feasible on this table is never refused here."""
    return Scene(np.array([0.0, 0.0, 1.0, 0.0]), (), -TABLE_MARGIN)


def execution_conflict(model: HandModel, obj: SimObject, cand: Candidate) -> str:
    """'' when the hand of `cand` stays clear of the table along its
    approach and when wrapped, and its straight approach does not run into
    the object (deeper than :data:`PATH_TOLERANCE`); else why not
    (:func:`cageloop.planner.scene.scene_conflict`, :func:`cageloop.planner.scene.path_conflict`,
    the planner's own checks)."""
    return (scene_conflict(model, cand.pose, cand.pregrasp, cand.wrapped, table_scene(), APPROACH)
            or path_conflict(model, cand.pose, cand.pregrasp, lambda p: obj.tree.query(p)[0], APPROACH,
                             PATH_TOLERANCE))


def pick_grasp(model: HandModel, obj: SimObject, cands: list, method: str, allow_infeasible: bool = False,
               none_reason: str = "the planner found no grasp") -> tuple:
    """(candidate, reason) a method executes (:func:`choose`): the surface
    baseline's grasps feasible or not, as a method blind to the finger's
    thickness would; (None, `none_reason`) without candidates."""
    if not cands:
        return None, none_reason
    return choose(model, obj, cands, allow_infeasible or method == "surface")


def choose(model: HandModel, obj: SimObject, cands: list, allow_infeasible: bool = False) -> tuple:
    """(candidate, reason): the first candidate the planner called feasible
    (any, with `allow_infeasible`) whose hand clears the table and whose
    approach is free (:func:`execution_conflict`); when none does, the
    first with its reason."""
    first_reason = ""
    for c in cands:
        if not c.feasible and not allow_infeasible:
            first_reason = first_reason or f"no feasible grasp: {c.label or f'loop {c.index}'}: {c.reason or 'infeasible'}"
            continue
        reason = execution_conflict(model, obj, c)
        if not reason:
            return c, ""
        first_reason = first_reason or reason
    return (cands[0] if cands else None), (first_reason or "no grasp to execute")


# ---------------------------------------------------------------- the trial

def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


class Trial:
    """One grasp-and-lift run in a freshly built model (world frame)."""

    def __init__(self, obj: SimObject, hand: Gripper, object_pose: np.ndarray, grasp: Candidate,
                 frames: str | None = None, frame_size=(640, 480), protocol: SimProtocol = SimProtocol()):
        self.hand, self.obj, self.grasp, self.protocol = hand, obj, grasp, protocol
        start = grasp.pose.copy()
        start[:3, 3] += APPROACH * grasp.pose[:3, 0]
        self.start = start
        self.model = scene_model(obj.body, object_pose[:3, 3], rotation_to_quat(object_pose[:3, :3]), hand,
                                 start[:3, 3], start[:3, :3], fixture=obj.stand is not None,
                                 friction=protocol.friction, turn_axis=None if protocol.shake is None else SHAKE_TURN)
        self.model.opt.timestep = protocol.timestep
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.finger_geoms = {m.geom(f"{f.name}_g{k}").id for f in hand.finger_layout for k in range(len(hand.links))}
        self.hand_geoms = self.finger_geoms | {m.geom("palm").id}
        self.object_geoms = {i for i in range(m.ngeom) if m.geom(i).name.startswith("object_part")}
        self.support_geoms = {i for i in range(m.ngeom) if m.geom(i).name in ("table", "stand")}
        self.act = {m.actuator(i).name: i for i in range(m.nu)}
        self.joints = {f.name: [m.joint(f"{f.name}_j{k}") for k in range(len(hand.links))] for f in hand.finger_layout}
        self.frames = frames
        self.held = set()  # (finger name, joint index) held by the gearing
        self.renderer = None
        self.frame_count = 0
        self.frame_size = frame_size
        self.set_hand(grasp.pregrasp)
        for f, ang in zip(hand.finger_layout, grasp.pregrasp.fingers):  # start in the pre-grasp posture
            for k, a in enumerate(ang):
                self.data.joint(f"{f.name}_j{k}").qpos = math.radians(a)
            if f.spreads:
                self.data.joint(f"{f.name}_spread").qpos = math.radians(grasp.pregrasp.spread) / 2
        mujoco.mj_forward(self.model, self.data)

    # commands
    def set_wrist(self, offset: np.ndarray) -> None:
        for i, name in enumerate("xyz"):
            self.data.ctrl[self.act[f"arm_{name}"]] = offset[i]

    def set_turn(self, angle: float) -> None:
        """The wrist's turn about :data:`SHAKE_TURN`, radians (shaking protocols only)."""
        self.data.ctrl[self.act["arm_turn"]] = angle

    def set_hand(self, pose: HandPose) -> None:
        for f, ang in zip(self.hand.finger_layout, pose.fingers):
            self.set_finger(f, ang)
            if f.spreads:
                self.data.ctrl[self.act[f"{f.name}_spread"]] = math.radians(pose.spread) / 2

    def set_joint(self, finger, k: int, angle: float) -> None:
        """Command one finger joint (degrees, clipped to its limits) unless
        it is held (:meth:`hold_joint`)."""
        if (finger.name, k) in self.held:
            return
        lo, hi = self.hand.proximal_limits if k == 0 else self.hand.distal_limits
        self.data.ctrl[self.act[f"{finger.name}_j{k}"]] = math.radians(float(np.clip(angle, lo, hi)))

    def set_finger(self, finger, angles) -> None:
        for k, a in enumerate(angles):
            self.set_joint(finger, k, a)

    def wrist_offset(self) -> np.ndarray:
        return np.array([self.data.joint(f"arm_{n}").qpos[0] for n in "xyz"])

    def finger_angles(self, finger) -> list:
        return [math.degrees(float(j.qpos[0])) for j in (self.data.joint(f"{finger.name}_j{k}")
                                                        for k in range(len(self.hand.links)))]

    # observations
    def went_unstable(self) -> bool:
        """Whether MuJoCo met a non-finite or huge acceleration, velocity or
        position during the trial (it then resets the state and warns)."""
        bad = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS)
        return any(self.data.warning[int(w)].number > 0 for w in bad)

    def object_pose(self) -> np.ndarray:
        return pose_of(self.data, "object")

    def palm_pose(self) -> np.ndarray:
        return pose_of(self.data, "hand")

    def com_in_palm(self) -> np.ndarray:
        palm = self.palm_pose()
        com = self.data.body("object").xipos.copy()
        return palm[:3, :3].T @ (com - palm[:3, 3])

    def contacts(self) -> tuple:
        """(finger geoms touching the object, hand geoms touching the table)."""
        fingers, table = set(), 0
        d = self.data
        for i in range(d.ncon):
            c = d.contact[i]
            a, b = int(c.geom1), int(c.geom2)
            pair = {a, b}
            if pair & self.object_geoms and pair & self.hand_geoms:
                fingers |= pair & self.hand_geoms
            elif pair & self.support_geoms and pair & self.hand_geoms:
                table += 1
        return fingers, table

    def link_touches(self, finger, k: int) -> bool:
        gid = self.model.geom(f"{finger.name}_g{k}").id
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if gid in pair and pair & (self.object_geoms | self.support_geoms):
                return True
        return False

    # running
    def step(self, seconds: float, control=None, watch: bool = False) -> None:
        n = max(1, int(round(seconds / self.model.opt.timestep)))
        t0 = self.data.time
        for _ in range(n):
            if control is not None:
                control(min(1.0, (self.data.time - t0) / seconds))
            mujoco.mj_step(self.model, self.data)
            if watch:
                self.push = max(self.push, self.hand_object_force())
            self.maybe_render()

    def hand_object_force(self) -> float:
        """Total normal force (N) of the hand's contacts with the object."""
        total, force = 0.0, np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if pair & self.object_geoms and pair & self.hand_geoms:
                mujoco.mj_contactForce(self.model, self.data, i, force)
                total += abs(force[0])
        return total

    def maybe_render(self) -> None:
        if self.frames is None:
            return
        every = 0.1
        if self.data.time + 1e-9 < self.frame_count * every:
            return
        if self.renderer is None:
            self.renderer = make_renderer(self.model, *self.frame_size)
            self.camera = mujoco.MjvCamera()
            self.camera.lookat[:] = self.data.body("object").xipos
            self.camera.lookat[2] += 0.04
            self.camera.distance = 0.75
            self.camera.azimuth = 135.0
            self.camera.elevation = -22.0
        self.renderer.update_scene(self.data, self.camera)
        from PIL import Image

        Image.fromarray(self.renderer.render()).save(Path(self.frames) / f"frame_{self.frame_count:03d}.png")
        self.frame_count += 1

    def run(self) -> tuple:
        """(success, failure, detail, displacement (3,), rise, finger contacts)."""
        d, g = self.data, self.grasp
        direction = self.start[:3, 0]
        self.step(0.2)
        obj0 = self.object_pose()
        target = -APPROACH * direction
        self.push = 0.0
        self.step(1.0, lambda s: self.set_wrist(min_jerk(s) * target), watch=True)
        self.step(0.1, watch=True)
        obj1 = self.object_pose()
        moved = float(np.linalg.norm(obj1[:3, 3] - obj0[:3, 3]))
        turned = rotation_angle(obj1[:3, :3] @ obj0[:3, :3].T)
        lag = float(np.linalg.norm(self.wrist_offset() - target))
        fail = lambda why, detail: (False, why, detail, self.com_in_palm() * 0, 0.0, 0)
        if self.obj.stand is not None and self.push > APPROACH_FORCE:
            return fail("collision on approach", f"the hand pressed on the object with {self.push:.0f} N on its way in")
        if moved > APPROACH_MOVE or turned > APPROACH_TURN:
            return fail("collision on approach", f"the hand pushed the object {moved * 1000:.1f} mm, {turned:.1f}° on its way in")
        if lag > APPROACH_LAG:
            return fail("collision on approach", f"the wrist was blocked {lag * 1000:.0f} mm short of the grasp pose")
        if g.wrapped is not None:
            self.close_planned(g.pregrasp, g.wrapped)
        else:
            self.close_coupled()
        self.step(0.3)
        touching, _ = self.contacts()
        fingers = len(touching & self.finger_geoms)
        if not touching:
            return (False, "no closure", "no finger touches the object after closing", np.zeros(3), 0.0, 0)
        held = self.com_in_palm()
        z0 = float(d.body("object").xipos[2])
        proto = self.protocol
        lift = np.array([0.0, 0.0, proto.lift])
        if self.obj.stand is not None:
            self.data.eq_active[0] = 0  # the fixture lets go
        self.step(1.0, lambda s: self.set_wrist(target + min_jerk(s) * lift))
        if proto.shake is not None:
            self.shake(target + lift, proto.shake)
        self.step(proto.hold)
        rise = float(d.body("object").xipos[2]) - z0
        disp = self.com_in_palm() - held
        slip = float(np.linalg.norm(disp))
        if rise < proto.min_rise:
            return (False, "dropped during lift",
                    f"the object rose {rise * 1000:.0f} mm of the hand's {proto.lift * 1000:.0f}", disp, rise, fingers)
        if slip > proto.max_slip:
            return (False, "slipped in the hand", f"the object moved {slip * 1000:.0f} mm relative to the palm",
                    disp, rise, fingers)
        return (True, None, f"held: rose {rise * 1000:.0f} mm, moved {slip * 1000:.1f} mm in the hand", disp, rise,
                fingers)

    def shake(self, offset: np.ndarray, shake) -> None:
        """The wrist about `offset` (3,), metres: ``shake.amplitude`` along
        world x, sinusoidal at ``shake.frequency`` for whole periods
        covering ``shake.duration`` (:class:`cageloop.sim.protocol.Shake`)."""
        periods = max(1, round(shake.duration * shake.frequency))
        seconds = periods / shake.frequency

        def control(s):
            phase = math.sin(2 * math.pi * periods * s)
            self.set_wrist(offset + np.array([shake.amplitude * phase, 0.0, 0.0]))
            self.set_turn(shake.angle * phase)
        self.step(seconds, control)
        self.set_wrist(offset)
        self.set_turn(0.0)

    def close_planned(self, pre: HandPose, wrapped: HandPose, seconds: float = 1.0) -> None:
        """Every joint linearly from the pre-grasp to the planned wrapped
        angles, then on like the hand's own closing (:meth:`close_coupled`)
        until each link is stopped by the object: the planned posture brings
        the fingers round the object, the motors close the cage and squeeze."""
        goal = [list(a) for a in wrapped.fingers]
        start = [list(a) for a in pre.fingers]

        def control(s):
            for f, a0, a1 in zip(self.hand.finger_layout, start, goal):
                self.set_finger(f, [x0 + s * (x1 - x0) for x0, x1 in zip(a0, a1)])
        self.step(seconds, control)
        self.close_coupled(0.6, start=goal)

    def close_coupled(self, seconds: float = 1.2, start=None) -> None:
        """BH8-282 closing: one motor per finger at a constant rate; the
        distal link coupled to the proximal (``distal_coupling`` × the
        proximal flexion beyond straight) while the proximal moves; once the
        proximal link is stopped (touching, or lagging its command by 8°) it
        is held and the motor drives the distal alone (the TorqueSwitch).
        From the open hand, or from `start` angles (per finger)."""
        g = self.hand
        plo, phi = g.proximal_limits
        dlo, dhi = g.distal_limits
        rate = (phi - plo) / 1.2  # degrees per second of motor travel
        fingers = g.finger_layout
        begin = [list(a) for a in (start or [(plo, dlo)] * len(fingers))]
        state = {f.name: None for f in fingers}  # (proximal angle held, distal at break-away, time)
        t0 = self.data.time

        def control(_s):
            travel = rate * (self.data.time - t0)
            for f, (p0, d0) in zip(fingers, begin):
                name = f.name
                cmd_p = min(phi, p0 + travel)
                if state[name] is None:
                    actual = self.finger_angles(f)[0]
                    if self.link_touches(f, 0) or cmd_p - actual > 8.0 or cmd_p >= phi:
                        state[name] = (actual, self.finger_angles(f)[1], travel)
                        if holds:  # the TorqueSwitch: the stopped proximal link is held by its gearing
                            self.hold_joint(f, 0)
                if state[name] is None:
                    coupled = g.distal_coupling * max(0.0, cmd_p - max(90.0, p0))
                    self.set_finger(f, [cmd_p, d0 + coupled])
                else:
                    p_stop, d_stop, t_stop = state[name]
                    distal = min(dhi, d_stop + (travel - t_stop))
                    if holds:
                        self.set_joint(f, 1, distal)
                    else:
                        self.set_finger(f, [p_stop + squeeze, distal])
        squeeze = math.degrees(self.protocol.squeeze)
        holds = g.actuation.holding_torque is not None
        self.step(seconds, control)
        # keep squeezing: every joint commanded `squeeze` past where it stopped
        for f in fingers:
            self.set_finger(f, [a + squeeze for a in self.finger_angles(f)])
        if holds:
            for f in fingers:
                for k in range(len(g.links)):
                    self.hold_joint(f, k)

    def hold_joint(self, finger, k: int) -> None:
        """A stopped joint of a hand whose finger drives do not backdrive: it
        keeps pressing with its motor torque and gives way only past
        ``actuation.holding_torque`` (the gearing holds, not the motor), as
        a stiff servo (:data:`HOLD_GAIN` × its gain) preloaded by the motor
        torque. Once per joint and trial."""
        if (finger.name, k) in self.held:
            return
        self.held.add((finger.name, k))
        act = self.hand.actuation
        m = self.model
        i = self.act[f"{finger.name}_j{k}"]
        angle = self.finger_angles(finger)[k]
        motor = act.proximal_torque if k == 0 else act.distal_torque
        kp = float(m.actuator_gainprm[i, 0]) * HOLD_GAIN
        m.actuator_gainprm[i, 0], m.actuator_biasprm[i, 1] = kp, -kp
        hold = act.holding_torque[min(k, 1)]
        m.actuator_forcerange[i] = [-hold, hold]
        self.data.ctrl[i] = math.radians(angle) + motor / kp


def make_renderer(model, width: int, height: int):
    """mujoco.Renderer, or CageloopInputError with what to install."""
    if GL_ERROR:
        raise CageloopInputError(
            f"--frames needs off-screen OpenGL ({GL_ERROR}); install libegl1 libegl-mesa0 libgl1-mesa-dri and "
            "use MUJOCO_GL=egl (the default), or install libosmesa6 for MUJOCO_GL=osmesa")
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 (any GL failure means the same to the user)
        raise CageloopInputError(
            f"--frames needs off-screen OpenGL (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {exc}; install "
            "libegl1 libegl-mesa0 libgl1-mesa-dri (EGL) or libosmesa6 and set MUJOCO_GL=osmesa") from None


def check_rendering() -> None:
    """Raise CageloopInputError (one line) when no off-screen GL works."""
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
    r = make_renderer(model, 32, 32)
    try:
        r.update_scene(mujoco.MjData(model))
        r.render()
    except Exception as exc:  # noqa: BLE001
        raise CageloopInputError(f"--frames: off-screen rendering failed: {exc}") from None
    finally:
        r.close()


# ---------------------------------------------------------------- experiment

def trial_motions(trials: int, seed: int, protocol: SimProtocol = SimProtocol(), stands: bool = False) -> list:
    """Per trial (angle degrees, shift (2,) metres, perception error
    (dx, dy metres, yaw radians, tilt axis radians, tilt radians)).

    Angles are stratified over the turn; shifts uniform over the disc of
    radius ``protocol.shift``; errors Gaussian with the σ of
    ``protocol.perception``. Tilt is drawn from its own stream and only
    for an object that `stands` (does not lie flat), so the other draws
    are the same with and without it."""
    rng = np.random.default_rng(seed)
    tilts = np.random.default_rng([seed, 1])
    sigma = protocol.perception
    out = []
    for k in range(trials):
        angle = (k + rng.uniform()) * 360.0 / trials
        r, a = protocol.shift * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        dx, dy, yaw = rng.normal(0, sigma.position), rng.normal(0, sigma.position), rng.normal(0, sigma.yaw)
        axis, tilt = tilts.uniform(0, 2 * math.pi), tilts.normal(0, sigma.tilt)
        out.append((angle, (r * math.cos(a), r * math.sin(a)), (dx, dy, yaw, axis, tilt if stands else 0.0)))
    return out


def stands(obj: SimObject) -> bool:
    """Whether the resting object stands rather than lies flat: its height
    at least :data:`FLAT_RATIO` of its widest horizontal extent."""
    extent = np.ptp(obj.mesh.bounds, axis=0)
    return bool(extent[2] >= FLAT_RATIO * max(extent[0], extent[1]))


def perceived_pose(true: np.ndarray, com: np.ndarray, error) -> np.ndarray:
    """(4, 4) pose the hand believes the object has: `true` (4, 4) moved by
    `error` (dx, dy metres, yaw radians about the vertical through the
    centre of mass, tilt axis angle and tilt radians about that horizontal
    axis through it); `com` (3,) in the object's frame."""
    dx, dy, yaw, axis, tilt = (tuple(error) + (0.0, 0.0))[:5]
    pivot = true[:3, :3] @ com + true[:3, 3]
    horizontal = np.array([math.cos(axis), math.sin(axis), 0.0])
    turn = trimesh.transformations.rotation_matrix(tilt, horizontal)[:3, :3] @ rot_z(math.degrees(yaw))
    err = rigid(translation=pivot + [dx, dy, 0.0]) @ rigid(turn) @ rigid(translation=-pivot)
    return err @ true


def run_trial(obj: SimObject, hand: Gripper, cand: Candidate | None, reason: str = "", angle: float = 0.0,
              shift=(0.0, 0.0), noise=(0.0, 0.0, 0.0), frames: str | None = None,
              protocol: SimProtocol = SimProtocol()) -> TrialResult:
    """One trial: turn the object by `angle` (degrees) about the vertical
    through its centre of mass and shift it (metres); the hand executes
    `cand` (rest frame) as perceived with error `noise` (dx, dy metres, yaw
    radians[, tilt axis, tilt radians]: :func:`perceived_pose`), under
    `protocol`. A `reason` means the candidate cannot be executed
    (collision on approach); no candidate at all is the failure "no
    grasp"."""
    t0 = time.perf_counter()
    c = obj.body.com
    about = rigid(translation=[c[0], c[1], 0.0]) @ rigid(rot_z(angle)) @ rigid(translation=[-c[0], -c[1], 0.0])
    true = rigid(translation=[shift[0], shift[1], 0.0]) @ about
    perceived = perceived_pose(true, c, noise)
    loop = cand.describe() if cand is not None else {}
    if cand is None or reason:
        failure = ("no grasp" if cand is None else "no feasible grasp" if reason.startswith("no feasible grasp")
                   else "collision on approach")
        return TrialResult(angle, tuple(shift), loop, False, failure, reason or "no grasp",
                           [0.0, 0.0, 0.0], 0.0, 0.0, 0, 0.0, time.perf_counter() - t0)
    with mujoco_warnings() as warnings:
        trial = Trial(obj, hand, true, cand.moved(perceived), frames=frames, protocol=protocol)
        ok, why, detail, disp, rise, fingers = trial.run()
    if trial.went_unstable():  # MuJoCo reset the state mid-trial: its outcome says nothing of the grasp
        ok, why = False, "unstable simulation"
        detail = f"MuJoCo's integration went unstable and its state was reset ({warnings[0] if warnings else ''})"
    if trial.renderer is not None:
        trial.renderer.close()
    return TrialResult(angle, tuple(shift), loop, ok, why, detail, list(map(float, disp)),
                       float(np.linalg.norm(disp)), rise, fingers, float(trial.data.time), time.perf_counter() - t0)


@contextmanager
def mujoco_warnings():
    """Collect MuJoCo's warnings (list of str) instead of letting it print
    them and write MUJOCO_LOG.TXT into the working folder; the previous
    handler is restored after."""
    seen = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(seen.append)
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)


def _trial_job(args) -> TrialResult:
    return run_trial(*args)


def run_trials(obj: SimObject, hand: Gripper, cand: Candidate | None, reason: str, motions: list,
               protocol: SimProtocol, workers: int = 1, frames: str | None = None, progress=None) -> list:
    """TrialResults of `motions` (:func:`trial_motions`) in order, the first
    rendered into `frames`; up to `workers` processes at once (forked, so
    the prepared object is shared), the results the same as in one."""
    jobs = [(obj, hand, cand, reason, angle, shift, noise, frames if k == 0 else None, protocol)
            for k, (angle, shift, noise) in enumerate(motions)]
    results = []
    if workers <= 1 or len(jobs) <= 1 or cand is None or reason:
        for job in jobs:
            results.append(_trial_job(job))
            if progress:
                progress(len(results), len(jobs), results[-1])
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=context) as pool:
        for result in pool.map(_trial_job, jobs):
            results.append(result)
            if progress:
                progress(len(results), len(jobs), result)
    return results


def plan_candidates(obj: SimObject, hand: Gripper, method: str, seed: int = 0, plan_doc: dict | None = None,
                    **plan_options) -> list:
    """Candidates of a method in the object's rest frame: from a given plan
    (JSON, input frame) or by planning the resting object."""
    if method == "topdown":
        return [topdown_candidate(obj, hand)]
    if method == "antipodal":
        return antipodal_grasps(obj.mesh, hand, friction=ANTIPODAL_FRICTION, seed=seed, table=0.0)
    if plan_doc is not None:
        check_plan_object(plan_doc, obj)
        in_file = plan_doc.get("frame", "world") == "file"
        to_rest = obj.rest if in_file else obj.rest @ np.linalg.inv(plan_transform(plan_doc))
        return candidates_from_json(plan_doc, hand, to_rest, method)
    from ..planner.pipeline import plan

    # the rest frame is z-up with the table top at z = 0: the planner gets the same scene
    plan_options = {"up": "z", **({} if "fixture" in plan_options else {"table_height": 0.0}), **plan_options}
    result = plan(obj.mesh.copy(), gripper=hand, seed=seed,
                  grasping_space="surface" if method == "surface" else "embedding", **plan_options)
    return candidates_from_plan(result, method, np.eye(4))


def _check_simulate_options(method, trials, seed, plan_doc, plan_options: dict) -> None:
    """Raise CageloopInputError, before any work, for a method not in
    :data:`METHODS`, trials not from 1 to 1000, a seed not ≥ 0, a
    `plan_doc` that is not a parsed JSON document, or `plan_options` that
    :func:`cageloop.plan` does not take."""
    if method not in METHODS:
        raise CageloopInputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not is_whole_number(trials, 1, 1000):
        raise CageloopInputError(f"trials must be a whole number from 1 to 1000, got {trials!r}")
    check_seed(seed)
    if plan_doc is not None and not isinstance(plan_doc, dict):
        raise CageloopInputError(f"plan_doc must be the plan's JSON document as a dict (json.load of the file), "
                                 f"got {type(plan_doc).__name__}")
    from ..planner.pipeline import plan

    unknown = sorted(set(plan_options) - set(inspect.signature(plan).parameters))
    if unknown:
        raise CageloopInputError(f"unknown planning option(s) {', '.join(unknown)}: see cageloop.plan")


def simulate(source, method: str = "cageloop", trials: int = 10, seed: int = 0, size: float | None = None,
             gripper: str | Gripper = "bh8-282", plan_doc: dict | None = None, density: float = DENSITY,
             mass: float | None = None, frames: str | None = None, obj: SimObject | None = None,
             candidates: list | None = None, probes=(), stand=None, progress=None, up: str = "auto",
             allow_infeasible: bool = False, protocol: SimProtocol = SimProtocol(), workers: int = 1,
             notify=None, **plan_options) -> SimResult:
    """Grasp-and-lift trials of one method on one object.

    Parameters
    ----------
    source : str, path or trimesh.Trimesh
        The object (as for :func:`cageloop.plan`).
    method : {"cageloop", "surface", "topdown", "antipodal"}
        The planner: cageloop's loops, the surface-shell loop baseline, the
        top-down power grasp at the centre of mass, or the antipodal
        friction grasp (:mod:`cageloop.sim.antipodal`, planned for μ =
        :data:`ANTIPODAL_FRICTION`).
    trials : int
        Trials, the object turned by a new angle each time.
    seed : int
        Seed of the turns, shifts and pose errors (and of the plan).
    size : float, optional
        Scale the object so its longest extent is this many metres.
    gripper : str or Gripper
        Built-in profile name, profile file, profile dict or Gripper.
    plan_doc : dict, optional
        A ``cageloop plan`` JSON document for the object in its input frame
        (scaled): used instead of planning.
    density, mass : float
        kg/m³ for the mass from the volume, or the mass in kg.
    frames : str, optional
        A folder for PNG renders (every 0.1 s) of the first trial.
    obj, candidates : optional
        A prepared object (:func:`prepare_object`) and its candidates, to
        share between calls.
    probes : sequence
        Segments (input frame, scaled) the convex decomposition must leave
        free of parts, e.g. through a handle's hole (:func:`prepare_object`).
    stand : (radius, height) or None
        Present the object on a fixture, its lowest point `height` metres
        above the table, until the lift (:func:`prepare_object`).
    progress : callable, optional
        Called after each trial as ``progress(k, trials, TrialResult)``.
    up : str
        Which way is up, as for :func:`cageloop.plan` (default ``"auto"``):
        the object rests on the table so turned.
    allow_infeasible : bool
        Execute a grasp the planner's interference check failed when no
        feasible one is left (default: the trials fail with the planner's
        reason). The surface baseline's grasps are executed feasible or not.
    protocol : SimProtocol
        Perception error, friction, shaking and the lift
        (:mod:`cageloop.sim.protocol`).
    workers : int
        Processes running trials at once (1: in this process).
    notify : callable, optional
        ``notify(text)`` when a long step starts (a convex decomposition
        that is not cached).
    **plan_options
        Passed to :func:`cageloop.plan` when the method plans (not with
        ``plan_doc`` or ``"topdown"``), e.g. ``resolution``.
    """
    _check_simulate_options(method, trials, seed, plan_doc, plan_options)
    if not isinstance(protocol, SimProtocol):
        raise CageloopInputError(f"protocol must be a cageloop.sim.protocol.SimProtocol, got {type(protocol).__name__}")
    if not is_whole_number(workers, 1, 256):
        raise CageloopInputError(f"workers must be a whole number from 1 to 256, got {workers!r}")
    hand = gripper if isinstance(gripper, Gripper) else load_gripper(gripper)
    if frames is not None:
        if not Path(frames).is_dir():
            raise CageloopInputError(f"--frames: '{frames}' is not a folder")
        check_rendering()
    timings = {}
    t = time.perf_counter()
    if obj is None:
        obj = prepare_object(source, size, density, mass, probes=probes, stand=stand, up=up, notify=notify)
    timings["prepare"] = time.perf_counter() - t
    t = time.perf_counter()
    if candidates is None:
        candidates = plan_candidates(obj, hand, method, seed, plan_doc, **plan_options)
    timings["plan"] = time.perf_counter() - t
    model = HandModel(hand)
    cand, reason = pick_grasp(model, obj, candidates, method, allow_infeasible)
    if cand is not None and cand.points is not None and method in ("cageloop", "surface"):
        from .decompose import Decomposition

        inside = Decomposition(obj.body.parts).contains(cand.points, margin=-0.5 * hand.finger_radius)
        obj.fidelity["chosen_loop_points_inside_parts"] = int(inside.sum())
    t = time.perf_counter()
    standing = stands(obj)
    motions = trial_motions(trials, seed, protocol, standing)
    results = run_trials(obj, hand, cand, reason, motions, protocol, workers, frames, progress)
    timings["simulate"] = time.perf_counter() - t
    settings = {"density": density if mass is None else None, "mass": round(obj.body.mass, 6),
                "approach": APPROACH, "protocol": protocol.describe(), "object_stands": standing,
                "thresholds": {"approach_move": APPROACH_MOVE, "approach_turn_deg": APPROACH_TURN,
                               "approach_lag": APPROACH_LAG, "approach_force": APPROACH_FORCE}}
    res = SimResult(obj, method, hand, results, seed, settings, timings)
    unchecked = cand is not None and not cand.feasible
    res.message = (f"{sum(r.success for r in results)} of {trials} trials held ({100 * res.success_rate:.0f}%) "
                   f"with {method} grasps" + (f"; {reason}" if reason else "")
                   + (f"; the grasp executed ({cand.label or f'loop {cand.index}'}) is one the planner's interference "
                      "check failed" if unchecked else ""))
    return res
