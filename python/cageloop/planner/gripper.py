"""Gripper profiles and the kinematic hand model.

Hands are data: a TOML or JSON profile (see ``cageloop/planner/grippers/*.toml``)
gives the finger radius r (half the finger thickness, the offset of the
paper) and length h, the palm, the finger links, the finger bases on the
palm face and the joint limits. ``--gripper`` takes a built-in name or a
path: a profile, or an MJCF or URDF hand whose values are measured from
its collision geometry (:mod:`cageloop.planner.hand_import`). The same
:class:`HandModel` serves the interference check here and the physics
model of the simulator.

Hand frame (the grasp pose of §V-B): origin o on the loop; x = Dir1, away
from the object; y = Dir2, the loop's tangent at o; z = n, the normal of the
loop's plane. The palm is a disc of ``palm_radius`` whose face lies in the
plane x = 0 and whose body extends to x = ``palm_thickness``. Each finger is
a chain of capsules of radius r in a plane parallel to the loop plane (for
spread 0), based at ``base`` = (y, z) on the palm face.

Joint convention (degrees): proximal flexion 0 = the finger lies in the palm
plane pointing away from the palm centre along ±y (fully open, the
pre-grasp of §V-B in which the spread hand moves to o); 90 = straight out of
the palm towards the object (−x); beyond 90 the finger curls behind the
object. Distal flexion is relative to the proximal link. Spread turns the
flexion plane of the spreading fingers about the x axis, in opposite senses,
each by half the spread.

A profile's optional ``[joints]`` table names these joints as the hand's own
controller does (its URDF joint names), for the plan's
``sensor_msgs/JointState``-shaped targets (:meth:`Gripper.joint_state`): keys
``spread``, ``<finger>_proximal``, ``<finger>_distal``; a value is the name,
or a table ``{name, sign, scale, offset}`` for a joint whose zero or sense
differs: angle (radians) = sign × scale × radians(cageloop's degrees) +
offset. Its optional ``tcp_offset`` [x, y, z] (metres, hand frame) places the
tool centre point whose pose the plan reports (:mod:`cageloop.planner.ros`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import _core
from ..core.errors import CageloopInputError, is_finite_number

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser, as the package tomli
    import tomli as tomllib

PROFILE_DIR = Path(__file__).with_name("grippers")


@dataclass(frozen=True)
class Finger:
    """One finger: base (y, z) on the palm face, metres; whether it spreads."""

    name: str
    base: tuple
    spreads: bool = False


@dataclass(frozen=True)
class Actuation:
    """How strong the hand is, for the simulator (not the planner).

    Attributes
    ----------
    hand_mass : float
        kg, palm and fingers.
    proximal_torque, distal_torque, spread_torque : float
        N·m, the most each joint's motor applies while it moves or squeezes.
    holding_torque : tuple of float or None
        N·m (proximal, distal) a stopped finger joint withstands before it
        gives way, for hands whose finger drives are not backdrivable (they
        hold by their gearing, not their motor); None: a stopped joint
        holds only with its motor torque.
    source : str
        Where the values come from.
    """

    hand_mass: float = 1.2
    proximal_torque: float = 1.5
    distal_torque: float = 0.8
    spread_torque: float = 2.0
    holding_torque: tuple | None = None
    source: str = "cageloop's defaults: motor torques of a hand of the BH8-282's size"


@dataclass(frozen=True)
class Joint:
    """One of cageloop's joints (``key``: ``spread``, ``F1_proximal``,
    ``F1_distal``, …) under the hand's own ``name``, and how its angle maps:
    radians = sign × scale × radians(cageloop's degrees) + offset."""

    key: str
    name: str
    sign: int = 1
    scale: float = 1.0
    offset: float = 0.0

    def position(self, degrees: float) -> float:
        """The hand's angle (radians) for cageloop's angle `degrees`."""
        return self.sign * self.scale * math.radians(float(degrees)) + self.offset

    def to_dict(self) -> dict:
        return {"joint": self.key, "name": self.name, "sign": self.sign, "scale": self.scale, "offset": self.offset}


JOINT_FIELDS = ("name", "sign", "scale", "offset")
#: Farthest the tool centre point may lie from the hand frame's origin, metres:
#: a profile's tcp_offset beyond it is taken for another unit.
MAX_TCP_OFFSET = 1.0


def joint_keys(layout) -> list:
    """cageloop's joints of a finger layout, in the order of the joint
    targets: ``spread`` (when a finger spreads), then each finger's
    ``<name>_proximal`` and ``<name>_distal``."""
    keys = ["spread"] if any(f.spreads for f in layout) else []
    for f in layout:
        keys += [f"{f.name}_proximal", f"{f.name}_distal"]
    return keys


def make_joints(data, layout) -> tuple:
    """Validated :class:`Joint` for every joint of `layout` from a profile's
    ``[joints]`` table (None or {}: every joint under its cageloop key,
    sign 1, scale 1, offset 0)."""
    if isinstance(data, (list, tuple)) and data and all(isinstance(j, Joint) for j in data):
        return tuple(data)  # a Gripper's own joints (with_overrides)
    if data is not None and not isinstance(data, dict) and data != ():
        raise CageloopInputError("joints must be a table: cageloop joint = \"hand's joint name\" "
                                 "or {name, sign, scale, offset}")
    data = data if isinstance(data, dict) else {}
    keys = joint_keys(layout)
    unknown = [k for k in data if k not in keys]
    if unknown:
        raise CageloopInputError(f"unknown [joints] key(s) {', '.join(map(str, unknown))}: this hand's joints are "
                                 f"{', '.join(keys)}")
    out = [_joint(key, data.get(key)) for key in keys]
    names = [j.name for j in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise CageloopInputError(f"[joints] names {', '.join(twice)} for more than one joint")
    return tuple(out)


def _joint(key: str, value) -> Joint:
    if value is None:
        return Joint(key, key)
    if isinstance(value, str):
        value = {"name": value}
    if not isinstance(value, dict):
        raise CageloopInputError(f"[joints] {key} must be a joint name or a table {{name, sign, scale, offset}}, "
                                 f"got {value!r}")
    unknown = sorted(set(value) - set(JOINT_FIELDS))
    if unknown:
        raise CageloopInputError(f"unknown [joints] {key} field(s) {', '.join(unknown)}: "
                                 f"expected {', '.join(JOINT_FIELDS)}")
    name = value.get("name", key)
    if not isinstance(name, str) or not name.strip() or name != name.strip():
        raise CageloopInputError(f"[joints] {key}: name must be a joint name without surrounding spaces, got {name!r}")
    sign = value.get("sign", 1)
    if isinstance(sign, bool) or sign not in (1, -1):
        raise CageloopInputError(f"[joints] {key}: sign must be 1 or -1, got {sign!r}")
    scale = value.get("scale", 1.0)
    if not (is_finite_number(scale) and scale > 0):
        raise CageloopInputError(f"[joints] {key}: scale must be a positive number, got {scale!r}")
    offset = value.get("offset", 0.0)
    if not is_finite_number(offset):
        raise CageloopInputError(f"[joints] {key}: offset must be a finite number of radians, got {offset!r}")
    return Joint(key, name, int(sign), float(scale), float(offset))


def make_tcp_offset(value) -> tuple:
    """Validated ``tcp_offset``: 3 finite numbers (x, y, z), metres in the
    hand frame, at most :data:`MAX_TCP_OFFSET` from its origin (None: 0)."""
    if value is None:
        return (0.0, 0.0, 0.0)
    ok = isinstance(value, (list, tuple)) and len(value) == 3 and all(is_finite_number(v) for v in value)
    if not ok:
        raise CageloopInputError(f"tcp_offset must be 3 numbers [x, y, z] of metres in the hand frame, got {value!r}")
    out = tuple(float(v) for v in value)
    if math.hypot(*out) > MAX_TCP_OFFSET:
        raise CageloopInputError(f"tcp_offset {list(out)} lies {math.hypot(*out):.3g} m from the hand frame, more "
                                 f"than {MAX_TCP_OFFSET:g} m: give metres")
    return out


def make_actuation(data: dict | None) -> Actuation:
    """Validated Actuation from a profile's ``[actuation]`` table (None or
    {}: the defaults)."""
    if not data:
        return Actuation()
    known = set(Actuation.__dataclass_fields__)
    unknown = sorted(set(data) - known)
    if unknown:
        raise CageloopInputError(f"unknown [actuation] key(s) {', '.join(unknown)}: expected {', '.join(sorted(known))}")
    values = {}
    for key in ("hand_mass", "proximal_torque", "distal_torque", "spread_torque"):
        if key in data:
            _check_positive(key.replace("_", " "), data[key])
            values[key] = float(data[key])
    if data.get("holding_torque") is not None:
        hold = data["holding_torque"]
        if (not isinstance(hold, (list, tuple)) or len(hold) != 2
                or not all(is_finite_number(v) and v > 0 for v in hold)):
            raise CageloopInputError(f"holding_torque must be 2 positive numbers (proximal, distal) of N·m, got {hold!r}")
        values["holding_torque"] = tuple(float(v) for v in hold)
    if "source" in data:
        values["source"] = str(data["source"])
    return Actuation(**values)


@dataclass(frozen=True)
class Gripper:
    """A multi-finger hand as the planner sees it.

    Attributes
    ----------
    name : str
    finger_radius : float
        r, metres: loops keep this clearance from the object.
    finger_length : float
        h, metres: loops are at most 4h long, distance fields swept to 2h.
    fingers : int
        Number of fingers.
    palm_radius, palm_thickness : float
        Palm disc, metres.
    links : tuple of float
        Link lengths of each finger, metres, base first (sum ≈ h).
    proximal_limits, distal_limits, spread_limits : tuple of float
        Joint limits, degrees (see the module docstring for the convention).
    distal_coupling : float
        Distal flexion per unit proximal flexion beyond straight while the
        finger moves freely (BH8-282: about 1/3).
    finger_layout : tuple of Finger
    actuation : Actuation
        Motor and holding torques and the hand's mass (simulation only).
    joints : tuple of Joint
        Every joint (:func:`joint_keys`) under the hand's own name, with
        its sign, scale and offset (the profile's ``[joints]``).
    tcp_offset : tuple of float
        (x, y, z), metres in the hand frame: the tool centre point whose
        pose the plan reports (the profile's ``tcp_offset``; default 0).
    source : str
        Where the values come from: for a hand read from MJCF or URDF
        (:mod:`cageloop.planner.hand_import`), which were measured and which
        defaulted; a profile's optional ``source``.
    """

    name: str
    finger_radius: float
    finger_length: float
    fingers: int = 3
    palm_radius: float = 0.045
    palm_thickness: float = 0.08
    links: tuple = (0.07, 0.06)
    proximal_limits: tuple = (0.0, 220.0)
    distal_limits: tuple = (0.0, 100.0)
    spread_limits: tuple = (0.0, 180.0)
    distal_coupling: float = 0.33
    finger_layout: tuple = field(default=())
    actuation: Actuation = field(default_factory=Actuation)
    joints: tuple = field(default=())
    tcp_offset: tuple = (0.0, 0.0, 0.0)
    source: str = ""

    def joint_state(self, pose: "HandPose") -> dict:
        """The joint angles of `pose` as a ``sensor_msgs/JointState``:
        ``{"name": [...], "position": [...]}``, the hand's own names
        (:attr:`joints`) and radians, mapped by each joint's sign, scale
        and offset."""
        angles = {"spread": pose.spread}
        for finger, (proximal, distal) in zip(self.finger_layout, pose.fingers):
            angles[f"{finger.name}_proximal"], angles[f"{finger.name}_distal"] = proximal, distal
        joints = self.joints or make_joints(None, self.finger_layout)
        return {"name": [j.name for j in joints], "position": [round(j.position(angles[j.key]), 9) for j in joints]}

    def to_profile(self) -> dict:
        """This hand as a profile: a dict of the profile keys, JSON-ready,
        whose :func:`make_gripper` is this Gripper again (for example a hand
        read from MJCF or URDF, sent to ``cageloop serve`` as a profile
        object)."""
        act = self.actuation
        actuation = {k: getattr(act, k) for k in ("hand_mass", "proximal_torque", "distal_torque", "spread_torque")}
        if act.holding_torque is not None:
            actuation["holding_torque"] = list(act.holding_torque)
        return {"name": self.name, "finger_radius": self.finger_radius, "finger_length": self.finger_length,
                "palm_radius": self.palm_radius, "palm_thickness": self.palm_thickness, "links": list(self.links),
                "proximal_limits": list(self.proximal_limits), "distal_limits": list(self.distal_limits),
                "spread_limits": list(self.spread_limits), "distal_coupling": self.distal_coupling,
                "tcp_offset": list(self.tcp_offset), "source": self.source,
                "finger": [{"name": f.name, "base": list(f.base), "spreads": f.spreads} for f in self.finger_layout],
                "joints": {j.key: {"name": j.name, "sign": j.sign, "scale": j.scale, "offset": j.offset}
                           for j in self.joints},
                "actuation": {**actuation, "source": act.source}}

    def with_overrides(self, finger_radius=None, finger_length=None) -> "Gripper":
        """A copy with r and/or h replaced (validated); links scale with h."""
        r = self.finger_radius if finger_radius is None else finger_radius
        h = self.finger_length if finger_length is None else finger_length
        _check_positive("finger radius", r)
        _check_positive("finger length", h)
        scale = h / self.finger_length
        links = tuple(l * scale for l in self.links)
        return make_gripper({**self.__dict__, "finger_radius": r, "finger_length": h, "links": links,
                             "finger_layout": self.finger_layout})

    @property
    def model(self) -> "HandModel":
        return HandModel(self)


def _check_positive(label: str, v) -> None:
    if not is_finite_number(v) or v <= 0:
        raise CageloopInputError(f"{label} must be a positive number of metres, got {v!r}")


def _limits(label: str, v) -> tuple:
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise CageloopInputError(f"{label} must be a pair [low, high] of degrees, got {v!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise CageloopInputError(f"{label} must be a pair [low, high] of degrees with low <= high, got {v!r}")
    return (lo, hi)


def default_layout(fingers: int, radius: float) -> tuple:
    """Finger bases evenly round the palm face when a profile gives none."""
    out = []
    for i in range(fingers):
        a = 2 * math.pi * i / fingers
        out.append(Finger(f"F{i + 1}", (radius * math.cos(a), radius * math.sin(a)), False))
    return tuple(out)


def make_gripper(data: dict) -> Gripper:
    """Validated Gripper from a profile dict (keys as in the TOML files)."""
    r, h = data.get("finger_radius"), data.get("finger_length")
    _check_positive("finger radius", r)
    _check_positive("finger length", h)
    if r >= h:
        raise CageloopInputError(f"finger radius {r} m is not smaller than finger length {h} m")
    links = tuple(float(l) for l in data.get("links", (0.55 * h, 0.45 * h)))
    if not links or any(not math.isfinite(l) or l <= 0 for l in links):
        raise CageloopInputError(f"finger links must be positive lengths in metres, got {links!r}")
    layout = data.get("finger_layout") or tuple(_finger(f, i) for i, f in enumerate(data.get("finger", [])))
    palm_radius = float(data.get("palm_radius", 2 * r + 0.02))
    layout = tuple(layout) or default_layout(int(data.get("fingers", 3)), 0.6 * palm_radius)
    if len(layout) < 2:
        raise CageloopInputError(f"a gripper needs at least 2 fingers, got {len(layout)}")
    for label in ("palm_radius", "palm_thickness"):
        if label in data:
            _check_positive(label.replace("_", " "), data[label])
    return Gripper(
        name=str(data.get("name", "custom")), finger_radius=float(r), finger_length=float(h),
        fingers=len(layout), palm_radius=palm_radius,
        palm_thickness=float(data.get("palm_thickness", 0.06)), links=links,
        proximal_limits=_limits("proximal limits", data.get("proximal_limits", (0.0, 220.0))),
        distal_limits=_limits("distal limits", data.get("distal_limits", (0.0, 100.0))),
        spread_limits=_limits("spread limits", data.get("spread_limits", (0.0, 180.0))),
        distal_coupling=float(data.get("distal_coupling", 0.0)), finger_layout=layout,
        actuation=data["actuation"] if isinstance(data.get("actuation"), Actuation)
        else make_actuation(data.get("actuation")),
        joints=make_joints(data.get("joints"), layout), tcp_offset=make_tcp_offset(data.get("tcp_offset")),
        source=str(data.get("source", "")))


def _finger(entry: dict, i: int) -> Finger:
    """A ``[[finger]]`` table of a profile: ``name``, ``base`` (y, z)
    metres on the palm face, ``spreads``."""
    base = tuple(float(x) for x in entry["base"])
    if len(base) != 2 or not all(math.isfinite(x) for x in base):
        raise CageloopInputError(f"finger {i + 1}'s base must be 2 numbers (y, z) of metres, got {entry['base']!r}")
    return Finger(str(entry.get("name", f"F{i + 1}")), base, bool(entry.get("spreads", False)))


def gripper_help(default: str | None = "bh8-282") -> str:
    """The help of a command's ``--gripper``."""
    tail = f" (default {default})" if default else ""
    return (f"profile name ({', '.join(builtin_names())}), .toml/.json profile, or an MJCF (.xml) or URDF (.urdf) "
            f"hand, measured with its mapping{tail}")


#: The help of a command's ``--gripper-map``.
GRIPPER_MAP_HELP = ("the mapping of an MJCF or URDF --gripper: its palm, its fingers' joints and its TCP (default: "
                    "the .toml of the same name beside the hand's file)")


def builtin_names() -> list:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path) -> Gripper:
    """A built-in profile by name, a profile file (.toml or .json) or a
    profile dict (keys as in the files, :func:`make_gripper`). An MJCF or
    URDF hand is read by :func:`cageloop.planner.hands.load_gripper`."""
    is_path = isinstance(name_or_path, (str, os.PathLike))
    if isinstance(name_or_path, dict):
        return _made(dict(name_or_path), "the gripper profile")
    if not is_path:
        raise CageloopInputError(f"gripper must be a profile name, a .toml/.json file, an MJCF/URDF hand, a dict "
                                 f"or a Gripper, got {type(name_or_path).__name__}")
    path = PROFILE_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        path = Path(name_or_path)
        if path.suffix.lower() in (".toml", ".json"):
            from ..io.files import check_input_file

            check_input_file(path, f"gripper profile {name_or_path}")
        elif not path.is_file():
            raise CageloopInputError(f"unknown gripper '{name_or_path}': use one of {', '.join(builtin_names())}, "
                                     f"a .toml/.json profile or an MJCF (.xml) or URDF (.urdf) hand")
        else:
            raise CageloopInputError(f"gripper '{name_or_path}' must be a .toml or .json profile, or an MJCF "
                                     f"(.xml) or URDF (.urdf) hand")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CageloopInputError(f"cannot read gripper profile '{path}': {exc}") from None
    if not isinstance(data, dict):
        raise CageloopInputError(f"gripper profile '{path}' is not a table of settings")
    data.setdefault("name", path.stem)
    return _made(data, f"gripper profile '{path}'")


def _made(data: dict, what: str) -> Gripper:
    """:func:`make_gripper`, its errors naming `what` the profile is."""
    if "palm" in data and "finger_radius" not in data:
        raise CageloopInputError(f"{what} is a hand mapping (it names a palm), not a profile: give the hand's MJCF "
                                 f"or URDF file as the gripper, with this mapping beside it or as --gripper-map")
    try:
        return make_gripper(data)
    except CageloopInputError as exc:
        raise CageloopInputError(f"{what}: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise CageloopInputError(f"{what} is incomplete or malformed: {type(exc).__name__}: {exc}") from None


@dataclass
class HandPose:
    """Joint angles of a hand, degrees: ``spread`` and per finger
    ``(proximal, distal)``."""

    spread: float
    fingers: list

    def to_dict(self, hand: Gripper) -> dict:
        return {"spread": round(float(self.spread), 4),
                "fingers": {f.name: [round(float(a), 4) for a in ang]
                            for f, ang in zip(hand.finger_layout, self.fingers)}}


class HandModel:
    """Forward kinematics of a profile: capsules of the fingers and the palm
    cylinder, in the hand frame or placed by a 4×4 pose. The kinematics and
    the sampling run in the Rust core (``cageloop._core.Hand``, built on
    first use)."""

    def __init__(self, gripper: Gripper):
        self.g = gripper
        self._core = None

    @property
    def core(self) -> "_core.Hand":
        """The hand in the Rust core (:func:`core_hand`)."""
        if self._core is None:
            self._core = core_hand(self.g)
        return self._core

    def open_pose(self) -> HandPose:
        """The spread pre-grasp: every finger fully open (lower limits)."""
        lo = (self.g.proximal_limits[0], self.g.distal_limits[0])
        return HandPose(self.g.spread_limits[0], [lo for _ in self.g.finger_layout])

    def closing_direction(self, finger: Finger, spread_deg: float) -> np.ndarray:
        """Unit vector (3,) in the hand frame along which the open finger
        points (away from the palm centre); closing swings it towards −x."""
        side = 1.0 if finger.base[0] >= 0 else -1.0
        d = np.array([0.0, side, 0.0])
        if finger.spreads:
            sense = 1.0 if finger.base[1] >= 0 else -1.0
            a = math.radians(spread_deg) * 0.5 * sense
            rot = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
            d = rot @ d
        return d

    def finger_points(self, finger: Finger, spread: float, angles) -> np.ndarray:
        """Joint positions (links+1, 3) of one finger in the hand frame,
        base first, for flexion `angles` (degrees, per link, relative;
        missing links 0). Each link turns by its angle from the one before,
        in the plane of :meth:`closing_direction` and −x."""
        angles = [float(a) for a in angles]
        if finger in self.g.finger_layout:
            return self.core.finger_points(self.g.finger_layout.index(finger), float(spread), angles)
        # a finger of no layout of this hand: the same kinematics on its own
        alone = core_hand(dataclasses.replace(self.g, finger_layout=(finger,)))
        return alone.finger_points(0, float(spread), angles)

    def capsules(self, pose: HandPose, frame: np.ndarray | None = None) -> list:
        """Finger capsules [(a (3,), b (3,), radius)], world frame when a 4×4
        `frame` is given."""
        caps = []
        for finger, angles in zip(self.g.finger_layout, pose.fingers):
            pts = self.finger_points(finger, pose.spread, angles)
            if frame is not None:
                pts = pts @ frame[:3, :3].T + frame[:3, 3]
            caps += [(pts[k], pts[k + 1], self.g.finger_radius) for k in range(len(pts) - 1)]
        return caps

    def palm(self, frame: np.ndarray | None = None) -> tuple:
        """Palm cylinder (face centre (3,), unit axis out of the face into the
        palm body (3,), radius, thickness), world frame when given."""
        centre, axis = np.zeros(3), np.array([1.0, 0.0, 0.0])
        if frame is not None:
            centre = frame[:3, 3].copy()
            axis = frame[:3, :3] @ axis
        return centre, axis, self.g.palm_radius, self.g.palm_thickness

    def sample_points(self, pose: HandPose, frame: np.ndarray, spacing: float = 0.004):
        """Points on the axes of the finger capsules (n, 3) with the capsule
        radius each (n,), and points filling the palm (m, 3): what the
        interference check measures against the object."""
        axes, _, radii, palm = self.sample_points_along(pose, np.asarray(frame, float)[None], spacing)
        return axes, radii, palm[0]

    def sample_points_along(self, pose: HandPose, frames: np.ndarray, spacing: float = 0.004,
                            palm: bool = True) -> tuple:
        """:meth:`sample_points` for the hand in `pose` placed by each of
        `frames` (m, 4, 4), in one call: (axes (N, 3), frame after frame,
        counts (m,) of the axes of each frame, radii (N,) of the axes, palm
        (m, p, 3), or None without `palm`). The capsules are sampled at most
        `spacing` metres apart along each link, both ends included."""
        frames = np.ascontiguousarray(frames, dtype=np.float64).reshape(-1, 4, 4)
        angles = np.array([[float(a) for a in f] for f in pose.fingers], dtype=np.float64)
        axes, counts = self.core.axis_samples(spread=float(pose.spread), angles=angles, frames=frames,
                                              spacing=float(spacing))
        radii = np.full(len(axes), self.g.finger_radius)
        if not palm:
            return axes, counts, radii, None
        disc, layers = palm_disc(self.g.palm_radius, self.g.palm_thickness, float(spacing))
        return axes, counts, radii, _core.palm_points(frames=frames, disc=disc, thickness=self.g.palm_thickness,
                                                       layers=layers)


def core_hand(gripper: Gripper) -> "_core.Hand":
    """The hand's links, finger radius, finger bases and joint limits as a
    :class:`cageloop._core.Hand`."""
    return _core.Hand(links=[float(l) for l in gripper.links], finger_radius=float(gripper.finger_radius),
                      bases=np.array([[float(v) for v in f.base] for f in gripper.finger_layout],
                                     dtype=np.float64).reshape(-1, 2),
                      spreads=[bool(f.spreads) for f in gripper.finger_layout],
                      proximal_limits=tuple(float(v) for v in gripper.proximal_limits),
                      distal_limits=tuple(float(v) for v in gripper.distal_limits))


@functools.lru_cache(maxsize=32)
def palm_disc(radius: float, thickness: float, spacing: float) -> tuple:
    """The palm cylinder's sampling for :func:`cageloop._core.palm_points`:
    (disc (p, 3), layers), per point of the face disc its ring's radius and
    the cosine and sine of its angle (rings `spacing` apart from the
    centre to `radius`, each with points about `spacing` apart), and the
    number of layers from the face to `thickness` behind it."""
    rows = []
    for rad in np.arange(0.0, radius + 1e-12, spacing):
        count = max(1, int(2 * np.pi * rad / spacing))
        t = np.linspace(0, 2 * np.pi, count, endpoint=False)
        rows.append(np.stack([np.full(count, rad), np.cos(t), np.sin(t)], axis=1))
    disc = np.vstack(rows)
    disc.setflags(write=False)
    return disc, max(2, int(thickness / (4 * spacing)) + 1)
