"""MuJoCo model of the hand, the object and the table (stage 11).

The scene is assembled with MuJoCo's model-editing API, :class:`mujoco.MjSpec`,
by builders that each add one part to a spec and return what they added:
:func:`add_table`, :func:`add_object`, :func:`add_hand` and
:func:`add_hand_actuators`. :func:`scene_spec` sets the options and lights and
calls them; :func:`scene_model` compiles its spec. A caller can add more to
the spec before compiling it (:func:`cageloop.sim.trials.settle_object` takes such
an addition), and ``scene_spec(...).to_xml()`` writes the scene as MJCF for
inspection.

The hand is generated from the gripper profile, with the kinematics of
:class:`cageloop.planner.gripper.HandModel` (the interference check's): for the same
joint angles the MuJoCo bodies reproduce ``HandModel.finger_points``
exactly (tests/e2e/test_sim.py compares them).

Kinematic tree, hand frame as in :mod:`cageloop.planner.gripper` (x = Dir1 away
from the object, palm face in x = 0, palm body towards +x)::

    hand (3 slide joints arm_x/y/z along the world axes: the wrist follows a
    │     commanded path, position servos, gravity compensated)
    ├── palm: cylinder of palm_radius from x = 0 to x = palm_thickness
    └── per finger, at (0, base_y, base_z):
        [<F>_spread: hinge about ±x, value = spread/2 (spreading fingers)]
        <F>_link0: hinge about (0, 0, side), value = proximal flexion
          └── <F>_link1 at (0, side·l0, 0): hinge about (0, 0, side), distal

side = +1 for fingers based at y ≥ 0 (they point along +y when open),
−1 otherwise; at flexion θ a link points along cos θ·(0, side, 0) +
sin θ·(−1, 0, 0), as in ``HandModel.finger_points``. Each link is a capsule
of ``finger_radius``; sites ``<F>_j<k>`` mark the joints and ``<F>_tip``
the fingertip.

Actuators: position servos on every finger joint with the motor torque
limits of the profile's ``[actuation]`` (BH8-282: proximal 1.5 N·m, distal
0.8 N·m, about 12–15 N at the fingertip), one servo per spreading finger
(driven with the same command: the BH8's single spread motor), the arm's
three slide servos (200 N) and, for a shaking protocol, a turn servo
(``arm_turn``). Contacts: the hand does not collide with itself; finger and
palm geoms have ``condim=4`` (torsional friction), priority 1 and the
protocol's friction (1.0 by default: rubber pads), so a hand contact uses
the hand's value; the object's parts friction 0.8 and the table 0.6 meet
with MuJoCo's larger-of-the-pair rule; every geom has ``solref`` :data:`SOLREF` and ``solimp``
:data:`SOLIMP`. Options: timestep :data:`TIMESTEP` (0.002 s), elliptic
friction cones, ``impratio`` 10, the ``implicitfast`` integrator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..planner.gripper import Gripper

if TYPE_CHECKING:
    import mujoco

TIMESTEP = 0.002
LINK_MASS = 0.06         # kg per finger link
PROXIMAL_KP, DISTAL_KP, SPREAD_KP = 8.0, 5.0, 10.0   # N·m/rad
ARM_KP, ARM_KV, ARM_FORCE = 4000.0, 150.0, 200.0      # N/m, N·s/m, N
TURN_KP, TURN_KV, TURN_TORQUE = 400.0, 20.0, 60.0     # N·m/rad, N·m·s/rad, N·m: the wrist's turn servo
FINGER_FRICTION, OBJECT_FRICTION, TABLE_FRICTION = 1.0, 0.8, 0.6
SOLREF = (0.005, 1.0)
SOLIMP = (0.95, 0.99, 0.001)

# collision bits (contype, conaffinity): the hand (1) meets the object and the table (2), not itself
HAND_BITS = (1, 2)
OBJECT_BITS = (2, 3)
TABLE_BITS = (2, 1)


@dataclass
class ObjectBody:
    """The object as the simulator sees it, in its own (rest) frame.

    parts : list of (vertices (n, 3), faces (m, 3)) convex parts, metres
    mass : kg; com (3,); inertia (3, 3) about the centre of mass
    """

    parts: list
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    friction: float = OBJECT_FRICTION


def rotation_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.empty(4)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[:] = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    return q / np.linalg.norm(q)


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def finger_side(finger) -> float:
    return 1.0 if finger.base[0] >= 0 else -1.0


def spread_sense(finger) -> float:
    return 1.0 if finger.base[1] >= 0 else -1.0


# The builders import mujoco when called: cageloop.sim.trials imports it first, after
# choosing the off-screen GL backend (MUJOCO_GL), which mujoco reads on import.

def add_hand(spec: mujoco.MjSpec, g: Gripper, pos, rot, friction: float = FINGER_FRICTION,
             turn_axis=None) -> mujoco.MjsBody:
    """Add the hand body at world position `pos` with rotation `rot` (hand
    frame → world), its slide joints along the world axes and, with a world
    `turn_axis` (3,), a hinge ``arm_turn`` about it through the palm face's
    centre; the hand body. Its geoms have friction coefficient `friction`
    and priority 1, so their contacts with the object and the table use
    that value whatever the other geom's."""
    import mujoco

    link_mass = LINK_MASS
    palm_mass = max(0.2, g.actuation.hand_mass - link_mass * len(g.links) * len(g.finger_layout))
    contact = dict(contype=HAND_BITS[0], conaffinity=HAND_BITS[1], condim=4, priority=1,
                   friction=[friction, 0.02, 0.001])
    axes = np.asarray(rot, float)  # row i = world axis i in the hand frame (R^T e_i)
    hand = spec.worldbody.add_body(name="hand", pos=np.asarray(pos, float), quat=rotation_to_quat(axes), gravcomp=1)
    for name, axis in zip("xyz", axes):
        hand.add_joint(name=f"arm_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, damping=5)
    if turn_axis is not None:
        hand.add_joint(name="arm_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axes @ np.asarray(turn_axis, float),
                       damping=1)
    hand.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_CYLINDER, fromto=[0, 0, 0, g.palm_thickness, 0, 0],
                  size=[g.palm_radius, 0, 0], mass=palm_mass, rgba=[0.35, 0.35, 0.4, 1], **contact)
    hand.add_site(name="palm_site", pos=[0, 0, 0]).size[0] = 0.004
    plo, phi = (math.radians(a) for a in g.proximal_limits)
    dlo, dhi = (math.radians(a) for a in g.distal_limits)
    slo, shi = (math.radians(a) / 2 for a in g.spread_limits)
    for finger in g.finger_layout:
        side = finger_side(finger)
        parent, base = hand, [0, finger.base[0], finger.base[1]]
        if finger.spreads:
            parent = hand.add_body(name=f"{finger.name}_spread", pos=base, gravcomp=1, mass=0.01, ipos=[0, 0, 0],
                                   inertia=[1e-6, 1e-6, 1e-6], explicitinertial=True)
            parent.add_joint(name=f"{finger.name}_spread", type=mujoco.mjtJoint.mjJNT_HINGE,
                             axis=[spread_sense(finger), 0, 0], range=[slo, shi], damping=0.5, armature=0.005)
            base = [0, 0, 0]
        for k, length in enumerate(g.links):
            lo, hi = (plo, phi) if k == 0 else (dlo, dhi)
            parent = parent.add_body(name=f"{finger.name}_link{k}", pos=base, gravcomp=1)
            parent.add_joint(name=f"{finger.name}_j{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, side],
                             range=[lo, hi], damping=0.2, armature=0.002)
            parent.add_geom(name=f"{finger.name}_g{k}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                            fromto=[0, 0, 0, 0, side * length, 0], size=[g.finger_radius, 0, 0], mass=link_mass,
                            rgba=[0.75, 0.6, 0.2, 1], **contact)
            parent.add_site(name=f"{finger.name}_j{k}", pos=[0, 0, 0]).size[0] = 0.003
            base = [0, side * length, 0]
        parent.add_site(name=f"{finger.name}_tip", pos=base).size[0] = 0.003
    return hand


def add_hand_actuators(spec: mujoco.MjSpec, g: Gripper, turn: bool = False) -> list:
    """Add the position servos of the hand added by :func:`add_hand`: the
    arm's three slides (and its turn, with `turn`), then per finger its
    spread and its joints, with the motor torques of ``g.actuation``; the
    actuators, in this order."""
    import mujoco

    def servo(joint: str, kp: float, kv: float, limit: float):
        act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                                forcerange=[-limit, limit])
        act.set_to_position(kp=kp, kv=kv)
        return act

    act = g.actuation
    out = [servo(f"arm_{name}", ARM_KP, ARM_KV, ARM_FORCE) for name in "xyz"]
    if turn:
        out.append(servo("arm_turn", TURN_KP, TURN_KV, TURN_TORQUE))
    for finger in g.finger_layout:
        if finger.spreads:
            out.append(servo(f"{finger.name}_spread", SPREAD_KP, 0.3, act.spread_torque))
        for k in range(len(g.links)):
            kp, tau = (PROXIMAL_KP, act.proximal_torque) if k == 0 else (DISTAL_KP, act.distal_torque)
            out.append(servo(f"{finger.name}_j{k}", kp, 0.05, tau))
    return out


def add_object(spec: mujoco.MjSpec, obj: ObjectBody, pos, quat) -> mujoco.MjsBody:
    """Add the object as a free body at `pos` with orientation `quat` (w, x,
    y, z), its mass and inertia given, one mesh (shell inertia) and geom per
    convex part; the object body."""
    import mujoco

    i = obj.inertia
    body = spec.worldbody.add_body(name="object", pos=np.asarray(pos, float), quat=np.asarray(quat, float),
                                   mass=obj.mass, ipos=np.asarray(obj.com, float),
                                   fullinertia=[i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]],
                                   explicitinertial=True)
    body.add_freejoint(name="object")
    for k, (v, f) in enumerate(obj.parts):
        spec.add_mesh(name=f"part{k}", uservert=np.ravel(v).astype(float), userface=np.ravel(f).astype(int),
                      inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL)
        body.add_geom(name=f"object_part{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"part{k}",
                      contype=OBJECT_BITS[0], conaffinity=OBJECT_BITS[1], condim=4,
                      friction=[obj.friction, 0.02, 0.001], rgba=[0.3, 0.55, 0.8, 1])
    return body


def add_table(spec: mujoco.MjSpec, z: float = 0.0) -> mujoco.MjsGeom:
    """Add the table, a checkered plane at height `z`; its geom."""
    import mujoco

    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.82, 0.82, 0.8], rgb2=[0.7, 0.7, 0.68], width=256, height=256)
    material = spec.add_material(name="grid", texrepeat=[8, 8])
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    return spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.01],
                                   pos=[0, 0, z], material="grid", contype=TABLE_BITS[0],
                                   conaffinity=TABLE_BITS[1], condim=3, friction=[TABLE_FRICTION, 0.005, 0.0001])


def scene_spec(obj: ObjectBody, object_pos, object_quat, hand: Gripper | None = None, hand_pos=None,
               hand_rot=None, table_z: float = 0.0, fixture: bool = False, friction: float = FINGER_FRICTION,
               turn_axis=None) -> mujoco.MjSpec:
    """The whole scene as an editable spec: table plane at `table_z`, the
    object, and the hand with its servos when given (its geoms' `friction`,
    and a wrist hinge about the world `turn_axis` when given:
    :func:`add_hand`); `fixture`: the object
    is welded in place (equality 0) until the simulator releases it
    (``data.eq_active[0] = 0``). More bodies or geoms can be added to the
    spec before it compiles; ``scene_spec(...).to_xml()`` is its MJCF."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = "cageloop"
    spec.compiler.degree = False  # angles in radians
    spec.compiler.autolimits = True
    spec.option.timestep = TIMESTEP
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.default.geom.solref = SOLREF  # every geom added below takes these
    spec.default.geom.solimp[:3] = SOLIMP  # width and power keep MuJoCo's defaults
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    spec.visual.quality.shadowsize = 2048
    spec.worldbody.add_light(pos=[0.4, -0.4, 1.2], dir=[-0.3, 0.3, -1], diffuse=[0.8, 0.8, 0.8], castshadow=True)
    spec.worldbody.add_light(pos=[-0.5, 0.5, 1.0], dir=[0.4, -0.4, -1], diffuse=[0.3, 0.3, 0.3], castshadow=False)
    add_table(spec, table_z)
    add_object(spec, obj, object_pos, object_quat)
    if hand is not None:
        add_hand(spec, hand, hand_pos, hand_rot, friction, turn_axis)
        add_hand_actuators(spec, hand, turn_axis is not None)
    if fixture:  # the object welded to the world at its pose in qpos0
        weld = spec.add_equality(name="fixture", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                                 name1="object", solref=[0.01, 1])
        data = np.zeros(len(weld.data))  # anchor 0, relative pose 0 (taken from qpos0)
        data[10] = 1.0                   # torque scale (an equality's default data are a connect's)
        weld.data = data
    return spec


def scene_model(obj: ObjectBody, object_pos, object_quat, hand: Gripper | None = None, hand_pos=None,
                hand_rot=None, table_z: float = 0.0, fixture: bool = False, friction: float = FINGER_FRICTION,
                turn_axis=None) -> mujoco.MjModel:
    """:func:`scene_spec`, compiled."""
    return scene_spec(obj, object_pos, object_quat, hand, hand_pos, hand_rot, table_z, fixture, friction,
                      turn_axis).compile()
