"""Hands from MJCF and URDF files: ``--gripper FILE.xml|FILE.urdf``.

A hand described in MJCF (``.xml``, ``.mjcf``) or URDF (``.urdf``) is
read with MuJoCo (:class:`mujoco.MjSpec`, links joined by fixed joints
kept apart) together with a small TOML *mapping* that names its palm
body, each finger's joints and its tool centre point. The mapping is ``--gripper-map FILE``, or else the file
beside the model with its stem and ``.toml`` (``hand.xml`` →
``hand.toml``)::

    name = "my-hand"            # default: the model's name, else the file's stem
    palm = "palm"               # the palm body
    approach = "z"              # the palm body's axis out of the palm face towards
                                # the object: x, y, z, -x, -y, -z or [x, y, z] (default z)
    tcp = "tcp"                 # site or body fixed to the palm: the tool centre point
                                # (default: the palm face's centre, tcp_offset 0)
    pose = "open"               # the rest pose measured: a keyframe's name, or a table
                                # {joint = radians}; default the model's qpos0 (joints at 0)
    collision_groups = [3]      # geoms of these groups are the collision geometry
                                # (default: every geom with contype or conaffinity)
    distal_coupling = 0.33      # default: measured (below), else 0
    [[finger]]
    name = "F1"                 # cageloop's name of the finger (default F1, F2, ...)
    joints = ["j12", "j13"]     # its two hinges, proximal then distal
    spread = "j11"              # optional: the hinge that turns it about the palm normal
    tip = "F1_tip"              # optional: site or body ending the distal link
    [actuation]                 # optional: values the model does not give (profile keys)
    holding_torque = [2.5, 1.1]

The :class:`cageloop.planner.gripper.Gripper` built from it is the one a TOML
profile gives, so the planner and the simulator use it unchanged. Every
value is measured in the rest pose, in the hand frame of
:mod:`cageloop.planner.gripper` (x out of the back of the palm, −x = ``approach``):

- Collision geometry: a finger's proximal link is the collision geoms of
  the proximal joint's body and of the bodies moved by it but not by the
  distal joint; the distal link is those moved by the distal joint. The
  palm is the palm body and the bodies fixed to it (no joint between),
  less the fingers. Bodies between the palm and a proximal joint (a
  spread knuckle) are not measured.
- Hand frame: y is the mean open direction of the spreading fingers (else
  the first finger's), the open direction of a finger being the palm-plane
  direction across its proximal axis, away from the palm's centre; z = x × y.
  The origin is the centre of the palm's extent along y and z, on the palm
  face: the palm's farthest collision point along ``approach``.
- ``palm_thickness``: the palm's extent along x; ``palm_radius``: its
  farthest collision point from the x axis (the disc that covers it).
- Finger ``base``: the proximal joint's axis point, (y, z) on the palm face
  (its height above the face is dropped).
- ``finger_radius``: half the smallest width of a link's collision
  geometry across the link's direction (a capsule's or a cylinder's radius,
  half the smaller cross-section of a box, half a mesh's narrowest
  thickness), the largest over links and fingers.
- ``finger_length``: the farthest collision point of a finger from its
  proximal joint axis; the mean over fingers.
- ``links``: proximal: the distance between the proximal and distal joint
  axes; distal: from the distal joint axis to the ``tip`` when named, else
  the distal link's reach from its axis along its direction (towards the
  centre of its collision geometry) less the finger radius, so that a
  capsule of the finger radius reaches as far; the mean over fingers.
- Joints: each hinge's sign, scale and offset map cageloop's angles
  (degrees, :mod:`cageloop.planner.gripper`) to the model's (radians) from the axes
  and the link directions in the rest pose; limits are the joints' ranges
  so mapped, the intersection over fingers; a joint without a range takes
  the profile default. ``distal_coupling``: the slope of a joint equality
  that drives a distal joint from its proximal (mapped), the mean over
  fingers.
- Actuation: the mapping's ``[actuation]``, else measured: a joint's
  torque is its actuator's force range × gear or the joint's actuator
  force range, whichever is smaller, the smallest over the fingers' joints
  that have one; ``hand_mass`` the mass of the palm body's subtree; else
  cageloop's defaults.

Lengths are rounded to the nanometre. The Gripper's ``source`` and its
actuation's ``source`` say which values were measured, which came from the
mapping and which defaulted.
"""

from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import CageloopInputError, is_finite_number
from .gripper import Actuation, Finger, Gripper, Joint, make_gripper

#: File suffixes read as hand models.
MODEL_SUFFIXES = (".xml", ".mjcf", ".urdf")
#: |cos| allowed between axes that must be parallel or perpendicular.
AXIS_TOLERANCE = 1e-3
#: Metres: differences between fingers, or joint points off the palm face,
#: beyond this are noted in the Gripper's source.
NOTE_TOLERANCE = 1e-3
MAPPING_KEYS = ("name", "palm", "approach", "tcp", "pose", "collision_groups", "distal_coupling",
                "finger", "actuation")
FINGER_KEYS = ("name", "joints", "spread", "tip")
ACTUATION_KEYS = ("hand_mass", "proximal_torque", "distal_torque", "spread_torque", "holding_torque")
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1), "-x": (-1, 0, 0), "-y": (0, -1, 0), "-z": (0, 0, -1)}


def is_hand_model(path) -> bool:
    """Whether `path` names an MJCF or URDF file by its suffix."""
    return Path(str(path)).suffix.lower() in MODEL_SUFFIXES


def mapping_beside(model) -> Path:
    """The default mapping of `model`: its stem and ``.toml`` beside it."""
    return Path(model).with_suffix(".toml")


@dataclass(frozen=True)
class FingerMeasurement:
    """What was measured of one finger.

    radius, length : float
        Metres: half its narrowest link width, its farthest collision point
        from the proximal axis.
    links : tuple of float
        Metres, proximal and distal link lengths.
    base : tuple of float
        (y, z), metres on the palm face; ``height`` its proximal axis
        above the face, metres.
    rest : tuple of float
        Its (spread, proximal, distal) angles in the rest pose, cageloop's
        degrees (spread 0 for a finger that does not spread).
    """

    name: str
    radius: float
    length: float
    links: tuple
    base: tuple
    height: float
    rest: tuple


@dataclass(frozen=True, eq=False)
class HandMeasurement:
    """An imported hand: the Gripper and how it was measured.

    gripper : Gripper
    frame : (4, 4) array
        The hand frame in the model's world frame in the rest pose
        (columns x, y, z, origin; metres).
    fingers : tuple of FingerMeasurement
    model_joints : tuple of Joint
        Every joint the mapping names, keyed ``<finger>_spread``,
        ``<finger>_proximal``, ``<finger>_distal``: the model's angle
        (radians) of cageloop's (degrees). The Gripper's ``joints`` hold
        the first spreading finger's spread as ``spread``.
    """

    gripper: Gripper
    frame: np.ndarray
    fingers: tuple
    model_joints: tuple = field(default=())


def import_hand(model, mapping=None) -> Gripper:
    """The Gripper of the MJCF or URDF file `model`, measured with
    `mapping` (a TOML path, a dict of its keys, or None: the file beside
    the model, :func:`mapping_beside`). CageloopInputError on bad input."""
    return measure_hand(model, mapping).gripper


def measure_hand(model, mapping=None) -> HandMeasurement:
    """:func:`import_hand` with the measurements behind it."""
    from ..io.files import check_input_file

    path = Path(str(model))
    check_input_file(path, str(path))
    data, map_path = read_mapping(path, mapping)
    m, spec_name = load_model(path)
    try:
        return _measure(m, path, data, spec_name, f"'{map_path.name}'" if map_path else "(a dict)")
    except CageloopInputError as exc:
        given = f"'{map_path}'" if map_path else "(a dict)"
        raise CageloopInputError(f"hand '{path}' with mapping {given}: {exc}") from None


# ---------------------------------------------------------------- reading


def read_mapping(model: Path, mapping) -> tuple:
    """(validated mapping dict, its file or None for a dict)."""
    if isinstance(mapping, dict):
        return check_mapping(dict(mapping)), None
    if mapping is not None and not isinstance(mapping, (str, Path)):
        raise CageloopInputError(f"a hand mapping must be a TOML file or a dict, got {type(mapping).__name__}")
    from ..io.files import check_input_file

    path = mapping_beside(model) if mapping is None else Path(mapping)
    if mapping is None and not path.exists():
        raise CageloopInputError(
            f"hand model '{model}' needs a mapping naming its palm, fingers and TCP: no '{path}' beside it "
            f"(give one with --gripper-map FILE; docs/formats.md, Hands from MJCF and URDF)")
    check_input_file(path, str(path))
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CageloopInputError(f"cannot read hand mapping '{path}': {exc}") from None
    try:
        return check_mapping(data), path
    except CageloopInputError as exc:
        raise CageloopInputError(f"hand mapping '{path}': {exc}") from None


def check_mapping(data: dict) -> dict:
    """The mapping's keys and types checked (names are checked against the model later)."""
    unknown = sorted(set(data) - set(MAPPING_KEYS))
    if unknown:
        raise CageloopInputError(f"unknown key(s) {', '.join(unknown)}: expected {', '.join(MAPPING_KEYS)}")
    if not _is_name(data.get("palm")):
        raise CageloopInputError("palm must name the palm's body")
    for key in ("tcp", "name"):
        if key in data and not _is_name(data[key]):
            raise CageloopInputError(f"{key} must be a name, got {data[key]!r}")
    fingers = data.get("finger")
    if not isinstance(fingers, list) or len(fingers) < 2 or not all(isinstance(f, dict) for f in fingers):
        raise CageloopInputError("give at least 2 [[finger]] tables, each with joints = [proximal, distal]")
    for i, f in enumerate(fingers):
        label = f"finger {f.get('name', i + 1)}"
        unknown = sorted(set(f) - set(FINGER_KEYS))
        if unknown:
            raise CageloopInputError(f"{label}: unknown key(s) {', '.join(unknown)}: expected {', '.join(FINGER_KEYS)}")
        joints = f.get("joints")
        if not (isinstance(joints, list) and len(joints) == 2 and all(_is_name(j) for j in joints)):
            raise CageloopInputError(f"{label}: joints must be 2 joint names [proximal, distal] (cageloop's hand "
                                     f"model has two hinges a finger), got {joints!r}")
        for key in ("name", "spread", "tip"):
            if key in f and not _is_name(f[key]):
                raise CageloopInputError(f"{label}: {key} must be a name, got {f[key]!r}")
    names = [f.get("name", f"F{i + 1}") for i, f in enumerate(fingers)]
    if len(set(names)) != len(names):
        raise CageloopInputError(f"finger names {', '.join(names)} are not all different")
    groups = data.get("collision_groups")
    if groups is not None and not (isinstance(groups, list) and groups
                                   and all(isinstance(g, int) and not isinstance(g, bool) and 0 <= g <= 5
                                           for g in groups)):
        raise CageloopInputError(f"collision_groups must be a list of geom groups 0 to 5, got {groups!r}")
    coupling = data.get("distal_coupling")
    if coupling is not None and not (is_finite_number(coupling) and coupling >= 0):
        raise CageloopInputError(f"distal_coupling must be a number >= 0, got {coupling!r}")
    act = data.get("actuation", {})
    if not isinstance(act, dict) or set(act) - set(ACTUATION_KEYS):
        bad = sorted(set(act) - set(ACTUATION_KEYS)) if isinstance(act, dict) else act
        raise CageloopInputError(f"[actuation]: unknown key(s) {bad}: expected {', '.join(ACTUATION_KEYS)}")
    pose = data.get("pose")
    if pose is not None and not (_is_name(pose) or (isinstance(pose, dict) and all(
            _is_name(k) and is_finite_number(v) for k, v in pose.items()))):
        raise CageloopInputError(f"pose must be a keyframe's name or a table {{joint = radians}}, got {pose!r}")
    approach_axis(data.get("approach", "z"))
    return data


def _is_name(value) -> bool:
    return isinstance(value, str) and bool(value.strip()) and value == value.strip()


def approach_axis(value) -> np.ndarray:
    """The mapping's ``approach`` as a unit vector (3,) in the palm body's frame."""
    if isinstance(value, str) and value.strip().lower() in AXES:
        return np.array(AXES[value.strip().lower()], float)
    ok = isinstance(value, list) and len(value) == 3 and all(is_finite_number(v) for v in value)
    if not ok or np.linalg.norm(np.asarray(value, float)) < 1e-9:
        raise CageloopInputError(f"approach must be x, y, z, -x, -y, -z or [x, y, z] (a direction in the palm "
                                 f"body's frame), got {value!r}")
    v = np.asarray(value, float)
    return v / np.linalg.norm(v)


def _mujoco():
    """mujoco, imported as the simulator imports it (its GL backend chosen first)."""
    from ..core.gl import import_mujoco

    return import_mujoco()[0]


def load_model(path: Path) -> tuple:
    """(compiled MjModel, the model's own name) of an MJCF or URDF file,
    links joined by fixed joints kept as bodies of their own."""
    if path.suffix.lower() == ".urdf":
        check_urdf_meshes(path)
    mujoco = _mujoco()
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        spec.compiler.fusestatic = False  # URDF: keep the palm and the TCP links as bodies
        return spec.compile(), spec.modelname
    except (ValueError, mujoco.FatalError) as exc:
        raise CageloopInputError(f"cannot read hand model '{path}': MuJoCo: {exc}") from None


def check_urdf_meshes(path: Path) -> None:
    """One clear line for a URDF collision mesh that cannot be found
    (MuJoCo reads a mesh's file name relative to the URDF; ``package://``
    is not resolved)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise CageloopInputError(f"cannot read hand model '{path}': {exc}") from None
    if any(c.get("meshdir") or c.get("assetdir") for c in root.iter("compiler")):
        return  # the URDF's <mujoco> extension moves its meshes: MuJoCo says what is missing
    for link in root.iter("link"):
        for mesh in (m for c in link.iter("collision") for m in c.iter("mesh")):
            name = mesh.get("filename", "")
            if "://" in name:
                raise CageloopInputError(f"hand model '{path}': link {link.get('name')}'s mesh '{name}' is a URI: "
                                         f"give its path relative to the URDF")
            if not (path.parent / name).is_file():
                raise CageloopInputError(f"hand model '{path}': link {link.get('name')}'s mesh file '{name}' is "
                                         f"missing (looked for {path.parent / name})")


# ---------------------------------------------------------------- geometry


def support(m, d, geoms, dirs: np.ndarray) -> np.ndarray:
    """Support function of the union of `geoms` (ids): for each unit
    direction of `dirs` (k, 3), the largest d·p over their points (k,),
    metres, in the model's world frame."""
    mujoco = _mujoco()
    g_ = mujoco.mjtGeom
    out = np.full(len(dirs), -np.inf)
    for g in geoms:
        rot = d.geom_xmat[g].reshape(3, 3)
        local = dirs @ rot  # the directions in the geom's frame
        size, kind = m.geom_size[g], m.geom_type[g]
        if kind == g_.mjGEOM_SPHERE:
            extra = np.full(len(dirs), size[0])
        elif kind == g_.mjGEOM_CAPSULE:
            extra = size[1] * np.abs(local[:, 2]) + size[0]
        elif kind == g_.mjGEOM_CYLINDER:
            extra = size[1] * np.abs(local[:, 2]) + size[0] * np.hypot(local[:, 0], local[:, 1])
        elif kind == g_.mjGEOM_BOX:
            extra = np.abs(local) @ size
        elif kind == g_.mjGEOM_ELLIPSOID:
            extra = np.sqrt(((local * size) ** 2).sum(axis=1))
        elif kind == g_.mjGEOM_MESH:
            mesh = m.geom_dataid[g]
            start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
            extra = (local @ m.mesh_vert[start:start + count].T).max(axis=1)
        else:
            raise CageloopInputError(f"geom {_name(m, 'geom', g)} is a {mujoco.mjtGeom(kind).name[7:].lower()}: "
                                     f"a hand's collision geoms must be spheres, capsules, cylinders, boxes, "
                                     f"ellipsoids or meshes")
        out = np.maximum(out, dirs @ d.geom_xpos[g] + extra)
    return out


def plane_extreme(fn, e1: np.ndarray, e2: np.ndarray, period: float, maximize: bool) -> float:
    """The largest (or smallest) of ``fn(dirs (k, 3)) -> (k,)`` over the unit
    directions cos φ·e1 + sin φ·e2, φ in [0, period): 720 samples, the best
    refined to 1e-12 rad."""
    from scipy.optimize import minimize_scalar

    sign = -1.0 if maximize else 1.0

    def f(phi):
        phi = np.atleast_1d(phi)
        return sign * fn(np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)

    phis = np.linspace(0.0, period, 720, endpoint=False)
    values = f(phis)
    k = int(np.argmin(values))
    step = period / 720
    best = minimize_scalar(lambda p: float(f(p)[0]), bounds=(phis[k] - step, phis[k] + step), method="bounded",
                           options={"xatol": 1e-12})
    return sign * min(float(values[k]), float(best.fun))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _sign(v: float) -> int:
    return 1 if v >= 0 else -1


def _angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Signed angle (radians) turning unit `a` to unit `b` about unit `axis`."""
    return math.atan2(float(np.cross(a, b) @ axis), float(a @ b))


# ---------------------------------------------------------------- the model


OBJ = {"body": "mjOBJ_BODY", "joint": "mjOBJ_JOINT", "site": "mjOBJ_SITE", "geom": "mjOBJ_GEOM", "key": "mjOBJ_KEY"}


def _id(m, kind: str, name: str) -> int:
    mujoco = _mujoco()
    return mujoco.mj_name2id(m, getattr(mujoco.mjtObj, OBJ[kind]), name)


def _name(m, kind: str, i: int) -> str:
    mujoco = _mujoco()
    return mujoco.mj_id2name(m, getattr(mujoco.mjtObj, OBJ[kind]), int(i)) or f"#{i}"


def _names(m, kind: str, count: int, limit: int = 12) -> str:
    names = [_name(m, kind, i) for i in range(count)]
    shown = ", ".join(names[:limit])
    return shown + (f", … ({len(names)} in all)" if len(names) > limit else "") if names else "none"


def _subtree(m, body: int) -> set:
    """Bodies of the subtree of `body` (itself included)."""
    out = {body}
    for b in range(body + 1, m.nbody):  # a parent's id is below its children's
        if m.body_parentid[b] in out:
            out.add(b)
    return out


def _ancestors(m, body: int) -> list:
    out = []
    while body != 0:
        body = int(m.body_parentid[body])
        out.append(body)
    return out


class Model:
    """An MjModel posed at rest, with the mapping's lookups."""

    def __init__(self, m, path: Path, data: dict):
        mujoco = _mujoco()
        self.m, self.path, self.map = m, path, data
        self.d = mujoco.MjData(m)
        self.d.qpos[:] = self.rest_qpos(data.get("pose"))
        mujoco.mj_kinematics(m, self.d)
        groups = data.get("collision_groups")
        self.collides = [(g in groups) if groups else bool(m.geom_contype[i] or m.geom_conaffinity[i])
                         for i, g in enumerate(m.geom_group)]

    def rest_qpos(self, pose) -> np.ndarray:
        """qpos of the rest pose: qpos0, a keyframe's, or qpos0 with the given joints set."""
        m = self.m
        if pose is None:
            return m.qpos0.copy()
        if isinstance(pose, str):
            k = _id(m, "key", pose)
            if k < 0:
                raise CageloopInputError(f"pose: no keyframe '{pose}' in the model (its keyframes: "
                                         f"{_names(m, 'key', m.nkey)})")
            return m.key_qpos[k].copy()
        qpos = m.qpos0.copy()
        for name, value in pose.items():
            qpos[m.jnt_qposadr[self.joint(name, "pose")]] = float(value)
        return qpos

    def body(self, name: str, what: str) -> int:
        b = _id(self.m, "body", name)
        if b <= 0:
            raise CageloopInputError(f"{what}: no body '{name}' in the model (its bodies: "
                                     f"{_names(self.m, 'body', self.m.nbody)[len('world, '):]})")
        return b

    def joint(self, name: str, what: str, hinge: bool = False) -> int:
        j = _id(self.m, "joint", name)
        if j < 0:
            raise CageloopInputError(f"{what}: no joint '{name}' in the model (its joints: "
                                     f"{_names(self.m, 'joint', self.m.njnt)})")
        if hinge and self.m.jnt_type[j] != _mujoco().mjtJoint.mjJNT_HINGE:
            raise CageloopInputError(f"{what}: joint '{name}' is not a hinge")
        return j

    def point(self, name: str, what: str) -> tuple:
        """(position (3,), body) of a site or body named `name`."""
        s = _id(self.m, "site", name)
        if s >= 0:
            return self.d.site_xpos[s].copy(), int(self.m.site_bodyid[s])
        b = _id(self.m, "body", name)
        if b > 0:
            return self.d.xpos[b].copy(), b
        raise CageloopInputError(f"{what}: no site or body '{name}' in the model")

    def geoms(self, bodies: set) -> list:
        return [g for g in range(self.m.ngeom) if self.m.geom_bodyid[g] in bodies and self.collides[g]]

    def support(self, geoms, dirs) -> np.ndarray:
        return support(self.m, self.d, geoms, np.atleast_2d(dirs))


@dataclass
class Chain:
    """One finger's joints and links in the rest pose (world frame)."""

    name: str
    prox: int
    dist: int
    spread: int | None
    root: int                # the finger's first body (spread's, else proximal's)
    links: tuple             # (proximal link geoms, distal link geoms)
    tip: np.ndarray | None


def _chain(model: Model, i: int, entry: dict, palm: int) -> Chain:
    """A finger's joints, bodies and collision geoms, checked."""
    m = model.m
    name = entry.get("name", f"F{i + 1}")
    what = f"finger {name}"
    prox, dist = (model.joint(j, what, hinge=True) for j in entry["joints"])
    spread = model.joint(entry["spread"], what, hinge=True) if "spread" in entry else None
    bp, bd = int(m.jnt_bodyid[prox]), int(m.jnt_bodyid[dist])
    if bp == bd or bp not in _ancestors(m, bd):
        raise CageloopInputError(f"{what}: distal joint '{entry['joints'][1]}' is not on a body that the proximal "
                                 f"joint '{entry['joints'][0]}' moves")
    root = bp
    if spread is not None:
        root = int(m.jnt_bodyid[spread])
        if root != bp and root not in _ancestors(m, bp):
            raise CageloopInputError(f"{what}: spread joint '{entry['spread']}' does not move its proximal joint")
    if palm not in _ancestors(m, root):
        raise CageloopInputError(f"{what}: its joints are not on bodies below the palm '{model.map['palm']}'")
    named = {prox, dist} | ({spread} if spread is not None else set())
    path = [b for b in [root, *_ancestors(m, root)] if b not in _ancestors(m, palm) and b != palm]
    for b in set(path) | _subtree(m, root):
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if j not in named:
                raise CageloopInputError(f"{what}: joint '{_name(m, 'joint', j)}' moves it but the mapping does not "
                                         f"name it (cageloop's finger has a spread, a proximal and a distal joint)")
    distal_bodies = _subtree(m, bd)
    links = (model.geoms(_subtree(m, bp) - distal_bodies), model.geoms(distal_bodies))
    for k, geoms in enumerate(links):
        if not geoms:
            raise CageloopInputError(f"{what}'s {('proximal', 'distal')[k]} link has no collision geometry "
                                     f"({_collision_rule(model.map)})")
    tip = None
    if "tip" in entry:
        tip, body = model.point(entry["tip"], f"{what}'s tip")
        if body not in distal_bodies:
            raise CageloopInputError(f"{what}: tip '{entry['tip']}' is not on its distal link")
    return Chain(name, prox, dist, spread, root, links, tip)


def _collision_rule(data: dict) -> str:
    groups = data.get("collision_groups")
    return f"geoms of group {', '.join(map(str, groups))}" if groups else "geoms with contype or conaffinity"


def _palm_bodies(m, palm: int, roots: set) -> set:
    """The palm body and the bodies fixed to it (no joint between), less the fingers."""
    out = {palm}
    for b in range(palm + 1, m.nbody):
        if m.body_parentid[b] in out and m.body_jntnum[b] == 0 and b not in roots:
            out.add(b)
    return out


# ---------------------------------------------------------------- measuring


@dataclass
class Frame:
    """The hand frame in the world: axes x, y, z (3,) and origin (3,)."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    origin: np.ndarray

    def coords(self, p: np.ndarray) -> np.ndarray:
        """World point (3,) → hand frame (3,)."""
        q = p - self.origin
        return np.array([q @ self.x, q @ self.y, q @ self.z])

    def matrix(self) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = np.column_stack([self.x, self.y, self.z])
        out[:3, 3] = self.origin
        return out


def _open_direction(model: Model, chain: Chain, x: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Unit (3,): the palm-plane direction across the proximal axis, away from the palm's centre."""
    axis = model.d.xaxis[chain.prox]
    if abs(axis @ x) > AXIS_TOLERANCE:
        raise CageloopInputError(f"finger {chain.name}'s proximal joint turns about an axis that is not parallel to "
                                 f"the palm face (its cosine with the approach is {abs(axis @ x):.3f})")
    out = _unit(np.cross(axis, x))
    away = (model.d.xanchor[chain.prox] - centre) @ out
    if abs(away) < 1e-6:
        raise CageloopInputError(f"finger {chain.name}'s proximal joint lies on the palm's centre line: cannot tell "
                                 f"which way the finger opens")
    return out if away > 0 else -out


def _hand_frame(model: Model, chains: list, palm_geoms: list, palm: int) -> tuple:
    """(Frame, open directions per finger): the hand frame of the module docstring."""
    rot = model.d.xmat[palm].reshape(3, 3)
    x = -(rot @ approach_axis(model.map.get("approach", "z")))
    axes = np.vstack([rot.T, -rot.T])  # the palm body's axes, both senses
    extent = model.support(palm_geoms, axes)
    centre = rot @ (0.5 * (extent[:3] - extent[3:]))  # the centre of the palm's box in its own frame
    opens = [_open_direction(model, c, x, centre) for c in chains]
    spreading = [o for c, o in zip(chains, opens) if c.spread is not None] or opens[:1]
    y = sum(o if o @ spreading[0] >= 0 else -o for o in spreading)
    if np.linalg.norm(y) < 1e-9:
        raise CageloopInputError("the spreading fingers open in opposite directions: no y axis")
    y = _unit(y - (y @ x) * x)
    z = np.cross(x, y)
    lo_x = -float(model.support(palm_geoms, -x)[0])  # the palm face: its point nearest the object
    s = model.support(palm_geoms, np.vstack([y, -y, z, -z]))
    origin = lo_x * x + 0.5 * (s[0] - s[1]) * y + 0.5 * (s[2] - s[3]) * z
    return Frame(x, y, z, origin), opens


def _width(model: Model, geoms, direction: np.ndarray, across: np.ndarray) -> float:
    """Smallest width (metres) of `geoms` across unit `direction`, `across` ⟂ it."""
    e2 = np.cross(direction, across)
    both = lambda dirs: model.support(geoms, dirs) + model.support(geoms, -dirs)
    return plane_extreme(both, across, e2, math.pi, maximize=False)


def _reach(model: Model, geoms, point: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> float:
    """Farthest point of `geoms` from the line through `point` ⟂ e1 and e2 (metres)."""
    return plane_extreme(lambda dirs: model.support(geoms, dirs) - dirs @ point, e1, e2, 2 * math.pi, maximize=True)


@dataclass
class FingerGeometry:
    """A finger measured in the world frame: everything but the radius-dependent distal length."""

    chain: Chain
    open: np.ndarray       # (3,) its open direction at the rest pose
    flex: np.ndarray       # (3,) the proximal axis in the sense of cageloop's flexion (≈ open × -x)
    proximal: float        # m, between the joint axes
    u0: np.ndarray         # (3,) proximal link direction
    u1: np.ndarray         # (3,) distal link direction
    radius: float          # m, half its narrowest link width
    length: float          # m, farthest point from the proximal axis


def _finger_geometry(model: Model, chain: Chain, open_dir: np.ndarray, x: np.ndarray) -> FingerGeometry:
    """A finger's link directions, proximal length, radius and length (module docstring)."""
    d = model.d
    axis_p, axis_d = d.xaxis[chain.prox], d.xaxis[chain.dist]
    flex = _sign(axis_p @ np.cross(open_dir, -x)) * axis_p
    if abs(abs(axis_d @ axis_p) - 1.0) > AXIS_TOLERANCE:
        raise CageloopInputError(f"finger {chain.name}'s distal joint axis is not parallel to its proximal's: "
                                 f"cageloop's finger flexes in one plane")
    a_p, a_d = d.xanchor[chain.prox], d.xanchor[chain.dist]
    across = lambda v: v - (v @ flex) * flex
    step = across(a_d - a_p)
    proximal = float(np.linalg.norm(step))
    if proximal < 1e-6:
        raise CageloopInputError(f"finger {chain.name}'s distal joint lies on its proximal joint's axis")
    u0 = step / proximal
    if chain.tip is not None:
        toward = across(chain.tip - a_d)
    else:  # towards the centre of the distal link's collision geometry, in its body's frame
        rot = d.xmat[model.m.jnt_bodyid[chain.dist]].reshape(3, 3)
        s = model.support(chain.links[1], np.vstack([rot.T, -rot.T]))
        toward = across(rot @ (0.5 * (s[:3] - s[3:])) - a_d)
    if np.linalg.norm(toward) < 1e-6:
        raise CageloopInputError(f"finger {chain.name}'s distal link does not extend from its joint's axis")
    u1 = _unit(toward)
    radius = 0.5 * max(_width(model, g, u, flex) for g, u in zip(chain.links, (u0, u1)))
    length = _reach(model, chain.links[0] + chain.links[1], a_p, open_dir, np.cross(flex, open_dir))
    return FingerGeometry(chain, open_dir, flex, proximal, u0, u1, radius, length)


def _distal_length(model: Model, f: FingerGeometry, radius: float) -> float:
    """The distal link's length (metres): to its tip, else its reach along
    its direction less `radius`."""
    a_d = model.d.xanchor[f.chain.dist]
    if f.chain.tip is not None:
        step = f.chain.tip - a_d
        return float(np.linalg.norm(step - (step @ f.flex) * f.flex))
    out = float(model.support(f.chain.links[1], f.u1)[0] - f.u1 @ a_d) - radius
    if out <= 0:
        raise CageloopInputError(f"finger {f.chain.name}'s distal link reaches no farther than the finger radius "
                                 f"from its joint: name its tip")
    return out


def _range(model: Model, joint: int, mapping: Joint) -> tuple | None:
    """cageloop's degrees (low, high) of a joint's range through `mapping`, None when unlimited."""
    if not model.m.jnt_limited[joint]:
        return None
    ends = [_deg(math.degrees((q - mapping.offset) / (mapping.sign * mapping.scale))) for q in model.m.jnt_range[joint]]
    return (min(ends), max(ends))


def _joint_maps(model: Model, f: FingerGeometry, frame: Frame, side: int, sense: int) -> tuple:
    """({role: Joint}, rest angles (spread, proximal, distal) radians) of
    one finger. A hinge turning by q from its rest value q0 turns the link
    by sign·q about cageloop's axis, so cageloop's angle a (rest a0) is the
    model's q0 + sign·(a − a0)."""
    d, c = model.d, f.chain
    rest = lambda j: float(d.qpos[model.m.jnt_qposadr[j]])
    s_p, s_d = _sign(d.xaxis[c.prox] @ f.flex), _sign(d.xaxis[c.dist] @ f.flex)
    theta0 = _angle(f.open, f.u0, f.flex)
    phi0 = _angle(f.u0, f.u1, f.flex)
    name = lambda j: _name(model.m, "joint", j)
    maps = {"proximal": Joint(f"{c.name}_proximal", name(c.prox), s_p, 1.0, _rad(rest(c.prox) - s_p * theta0)),
            "distal": Joint(f"{c.name}_distal", name(c.dist), s_d, 1.0, _rad(rest(c.dist) - s_d * phi0))}
    spread0 = 0.0
    if c.spread is not None:
        axis = d.xaxis[c.spread]
        if abs(abs(axis @ frame.x) - 1) > AXIS_TOLERANCE:
            raise CageloopInputError(f"finger {c.name}'s spread joint does not turn about the palm's normal")
        s_j = _sign(axis @ frame.x)
        a0 = _angle(side * frame.y, f.open, frame.x)
        maps["spread"] = Joint(f"{c.name}_spread", name(c.spread), s_j * sense, 0.5,
                               _rad(rest(c.spread) - s_j * a0))
        spread0 = 2 * sense * a0
    elif abs(f.open @ frame.z) > AXIS_TOLERANCE:
        raise CageloopInputError(f"finger {c.name} does not open along the hand's y axis (the spreading fingers' "
                                 f"mean open direction): cageloop's fingers open along ±y unless they spread")
    return maps, (spread0, theta0, phi0)


def _coupling(model: Model, f: FingerGeometry, maps: dict) -> float | None:
    """Distal flexion per proximal flexion of a joint equality distal = poly(proximal), or None."""
    m = model.m
    mujoco = _mujoco()
    for e in range(m.neq):
        if (m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and m.eq_active0[e]
                and m.eq_obj1id[e] == f.chain.dist and m.eq_obj2id[e] == f.chain.prox):
            return float(m.eq_data[e][1]) * maps["distal"].sign * maps["proximal"].sign
    return None


def _torque(model: Model, joints: list) -> float | None:
    """The largest torque (N·m) that the actuators of `joints` allow: for
    each joint, its actuator's force range × gear or its actuator force
    range, whichever is smaller; the smallest over the joints that have
    one (a joint driven through a coupling has none); None when none has."""
    m = model.m
    mujoco = _mujoco()
    out = []
    for j in joints:
        limits = [float(np.abs(m.jnt_actfrcrange[j]).max())] if m.jnt_actfrclimited[j] else []
        for a in range(m.nu):
            if (m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a][0] == j
                    and m.actuator_forcelimited[a]):
                limits.append(abs(float(m.actuator_gear[a][0])) * float(np.abs(m.actuator_forcerange[a]).max()))
        if limits and min(limits) > 0:
            out.append(min(limits))
    return min(out) if out else None


def _actuation(model: Model, chains: list, palm: int) -> Actuation:
    """The hand's Actuation: the mapping's [actuation], else measured, else the defaults."""
    given = dict(model.map.get("actuation", {}))
    measured = {
        "proximal_torque": _torque(model, [c.prox for c in chains]),
        "distal_torque": _torque(model, [c.dist for c in chains]),
        "spread_torque": _torque(model, [c.spread for c in chains if c.spread is not None])
        if any(c.spread is not None for c in chains) else None,
        "hand_mass": _nm(model.m.body_subtreemass[palm]) or None,
    }
    values, told = {}, {"measured": [], "mapping": [], "default": []}
    for key in ACTUATION_KEYS:
        if key in given:
            values[key], where = given[key], "mapping"
        elif measured.get(key) is not None:
            values[key], where = measured[key], "measured"
        else:
            where = "default"
        told[where].append(key)
    parts = []
    if told["measured"]:
        parts.append(f"{', '.join(told['measured'])}: measured from {model.path.name} (torques: actuator force range "
                     f"× gear or the joint's actuator force range; mass: the palm's subtree)")
    if told["mapping"]:
        parts.append(f"{', '.join(told['mapping'])}: the mapping's [actuation]")
    if told["default"]:
        parts.append(f"{', '.join(told['default'])}: cageloop's defaults")
    from .gripper import make_actuation

    return make_actuation({**values, "source": "; ".join(parts)})


@dataclass
class FingerResult:
    """One finger measured: its record, its Finger of the layout, its joint
    maps ({role: Joint}), their ranges ({role: (low, high) degrees or
    None}) and its distal coupling (None: no joint equality)."""

    record: FingerMeasurement
    finger: Finger
    maps: dict
    spans: dict
    coupling: float | None


def _measure(m, path: Path, data: dict, spec_name: str, map_name: str) -> HandMeasurement:
    """Measure the posed model (see the module docstring for the rules)."""
    model = Model(m, path, data)
    palm = model.body(data["palm"], "palm")
    chains = [_chain(model, i, f, palm) for i, f in enumerate(data["finger"])]
    palm_bodies = _palm_bodies(m, palm, {c.root for c in chains})
    palm_geoms = model.geoms(palm_bodies)
    if not palm_geoms:
        raise CageloopInputError(f"the palm '{data['palm']}' has no collision geometry ({_collision_rule(data)})")
    frame, opens = _hand_frame(model, chains, palm_geoms, palm)
    geometry = [_finger_geometry(model, c, o, frame.x) for c, o in zip(chains, opens)]
    radius = max(f.radius for f in geometry)
    fingers = [_finger_result(model, f, frame, radius) for f in geometry]
    _spread_check(fingers)
    told = {"measured": ["finger_radius", "finger_length", "links", "palm_radius", "palm_thickness",
                         "finger bases", "joint maps"], "mapping": [], "defaulted": []}
    profile = _profile(model, frame, fingers, palm_geoms, told)
    profile["tcp_offset"] = _tcp(model, frame, palm_bodies, told)
    profile["actuation"] = _actuation(model, chains, palm)
    notes = _notes(fingers)
    kind = "URDF" if path.suffix.lower() == ".urdf" else "MJCF"
    profile["source"] = (f"measured from {path.name} ({kind}) with mapping {map_name}: {', '.join(told['measured'])}"
                         + (f"; from the mapping: {', '.join(told['mapping'])}" if told["mapping"] else "")
                         + (f"; defaulted: {', '.join(told['defaulted'])}" if told["defaulted"] else "")
                         + (f"; notes: {'; '.join(notes)}" if notes else ""))
    profile["name"] = data.get("name") or spec_name or path.stem
    model_joints = tuple(f.maps[role] for f in fingers for role in ("spread", "proximal", "distal")
                         if role in f.maps)
    return HandMeasurement(make_gripper(profile), frame.matrix(), tuple(f.record for f in fingers), model_joints)


def _finger_result(model: Model, f: FingerGeometry, frame: Frame, radius: float) -> FingerResult:
    """A finger's base, side, joint maps, ranges and coupling in the hand frame."""
    c = f.chain
    base = frame.coords(model.d.xanchor[c.prox])
    side = _sign(f.open @ frame.y)
    if _sign(base[1]) != side:
        raise CageloopInputError(f"finger {c.name} opens towards {'+' if side > 0 else '-'}y from a base at "
                                 f"y = {base[1]:.4f} m: cageloop's fingers open away from the palm's centre line")
    maps, rest = _joint_maps(model, f, frame, side, _sign(base[2]))
    joint_of = {"spread": c.spread, "proximal": c.prox, "distal": c.dist}
    spans = {role: _range(model, joint_of[role], j) for role, j in maps.items()}
    links = (_nm(f.proximal), _nm(_distal_length(model, f, radius)))
    finger = Finger(c.name, (_nm(base[1]), _nm(base[2])), c.spread is not None)
    record = FingerMeasurement(c.name, _nm(f.radius), _nm(f.length), links, finger.base, _nm(base[0]),
                               tuple(_deg(math.degrees(a)) for a in rest))
    return FingerResult(record, finger, maps, spans, _coupling(model, f, maps))


def _nm(v: float) -> float:
    """Metres rounded to the nanometre (the measurements' rounding noise dropped)."""
    return round(float(v), 9) + 0.0


def _rad(v: float) -> float:
    """Radians with rounding noise below 1e-12 dropped (a zero offset reads 0)."""
    return 0.0 if abs(v) < 1e-12 else float(v)


def _deg(v: float) -> float:
    """Degrees rounded to 1e-9 (rounding noise dropped; -0 is 0)."""
    return round(float(v), 9) + 0.0


def _spread_check(fingers: list) -> None:
    rests = [f.record.rest[0] for f in fingers if f.finger.spreads]
    if rests and max(rests) - min(rests) > math.degrees(AXIS_TOLERANCE):
        raise CageloopInputError(f"the spreading fingers are not spread alike in the rest pose ("
                                 f"{', '.join(f'{r:.2f}' for r in rests)} degrees): cageloop spreads them "
                                 f"symmetrically")


DEFAULT_LIMITS = {"proximal": (0.0, 220.0), "distal": (0.0, 100.0), "spread": (0.0, 180.0)}


def _limits(fingers: list, role: str, told: dict) -> tuple:
    """cageloop's limits (degrees) of one joint role: the intersection of
    the fingers' ranges (noted in `told`: measured or defaulted)."""
    spans = [f.spans[role] for f in fingers if role in f.spans]
    if not spans:
        return DEFAULT_LIMITS[role]
    if any(s is None for s in spans):
        told["defaulted"].append(f"{role}_limits (a joint without a range)")
        return DEFAULT_LIMITS[role]
    lo, hi = max(s[0] for s in spans), min(s[1] for s in spans)
    if lo > hi:
        raise CageloopInputError(f"the fingers' {role} joint ranges do not overlap")
    told["measured"].append(f"{role}_limits")
    return (lo, hi)


def _profile(model: Model, frame: Frame, fingers: list, palm_geoms: list, told: dict) -> dict:
    """The profile dict of the geometry, joints, limits and coupling (what
    was measured, given or defaulted noted in `told`)."""
    records = [f.record for f in fingers]
    x = frame.x
    profile = {
        "finger_radius": max(r.radius for r in records),
        "finger_length": _nm(np.mean([r.length for r in records])),
        "links": tuple(_nm(np.mean([r.links[k] for r in records])) for k in range(2)),
        "palm_thickness": _nm(model.support(palm_geoms, x)[0] + model.support(palm_geoms, -x)[0]),
        "palm_radius": _nm(_reach(model, palm_geoms, frame.origin, frame.y, frame.z)),
        "finger_layout": tuple(f.finger for f in fingers),
    }
    for role in ("proximal", "distal", "spread"):
        profile[f"{role}_limits"] = _limits(fingers, role, told)
    coupling = model.map.get("distal_coupling")
    if coupling is not None:
        told["mapping"].append("distal_coupling")
    elif any(f.coupling is not None for f in fingers):
        coupling = round(float(np.mean([f.coupling or 0.0 for f in fingers])), 12)
        told["measured"].append("distal_coupling (joint equalities)")
    else:
        coupling = 0.0
        told["defaulted"].append("distal_coupling (0: no joint equality)")
    profile["distal_coupling"] = coupling
    spread = [f.maps["spread"] for f in fingers if "spread" in f.maps][:1]
    joints = [*spread, *(f.maps[role] for f in fingers for role in ("proximal", "distal"))]
    profile["joints"] = {("spread" if j.key.endswith("_spread") else j.key):
                         {"name": j.name, "sign": j.sign, "scale": j.scale, "offset": j.offset} for j in joints}
    return profile


def _tcp(model: Model, frame: Frame, palm_bodies: set, told: dict) -> tuple:
    """The TCP (x, y, z), metres in the hand frame: the mapping's site or body, else the origin."""
    name = model.map.get("tcp")
    if name is None:
        told["defaulted"].append("tcp_offset (the palm face's centre)")
        return (0.0, 0.0, 0.0)
    point, body = model.point(name, "tcp")
    if body not in palm_bodies:
        raise CageloopInputError(f"tcp '{name}' is not fixed to the palm")
    told["measured"].append(f"tcp_offset ({name})")
    return tuple(_nm(v) for v in frame.coords(point))


def _notes(fingers: list) -> list:
    """What the hand model leaves out: fingers that differ, joints off the palm face."""
    notes = []
    records = [f.record for f in fingers]
    for r in records:
        if abs(r.height) > NOTE_TOLERANCE:
            notes.append(f"{r.name}'s proximal axis lies {1000 * r.height:.1f} mm off the palm face")
    for label, values in (("finger lengths", [r.length for r in records]),
                          ("proximal links", [r.links[0] for r in records]),
                          ("distal links", [r.links[1] for r in records]), ("radii", [r.radius for r in records])):
        if max(values) - min(values) > NOTE_TOLERANCE:
            notes.append(f"the fingers' {label} differ ({', '.join(f'{v:.4f}' for v in values)} m): "
                         f"{'the largest' if label == 'radii' else 'their mean'} is used")
    return notes
