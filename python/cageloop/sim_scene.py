"""MuJoCo model of the hand, the object and the table (stage 11).

The hand is generated from the gripper profile, with the kinematics of
:class:`cageloop.gripper.HandModel` (the interference check's): for the same
joint angles the MuJoCo bodies reproduce ``HandModel.finger_points``
exactly (tests/test_sim.py compares them).

Kinematic tree, hand frame as in :mod:`cageloop.gripper` (x = Dir1 away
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

Actuators: position servos on every finger joint with torque limits of a
BH8-282 (proximal 1.5 N·m, distal 0.8 N·m: about 12–15 N at the fingertip),
one servo per spreading finger (driven with the same command: the BH8's
single spread motor), and the arm's three slide servos (200 N). Contacts:
the hand does not collide with itself; finger and palm geoms have
``condim=4`` (torsional friction) and friction 1.0 (rubber pads); the
object's parts friction 0.8, the table 0.6 (MuJoCo takes the larger value
of a pair). ``<option timestep="0.002" cone="elliptic" impratio="10"
integrator="implicitfast"/>``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gripper import Gripper

TIMESTEP = 0.002
HAND_MASS = 1.2          # kg, BH8-282 (palm + fingers)
LINK_MASS = 0.06         # kg per finger link
PROXIMAL_TORQUE = 1.5    # N·m
DISTAL_TORQUE = 0.8      # N·m
SPREAD_TORQUE = 2.0      # N·m
PROXIMAL_KP, DISTAL_KP, SPREAD_KP = 8.0, 5.0, 10.0   # N·m/rad
ARM_KP, ARM_KV, ARM_FORCE = 4000.0, 150.0, 200.0      # N/m, N·s/m, N
FINGER_FRICTION, OBJECT_FRICTION, TABLE_FRICTION = 1.0, 0.8, 0.6
SOLREF = "0.005 1"
SOLIMP = "0.95 0.99 0.001"

# collision bits: the hand (1) meets the object and the table (2), not itself
HAND_BITS = 'contype="1" conaffinity="2"'
OBJECT_BITS = 'contype="2" conaffinity="3"'
TABLE_BITS = 'contype="2" conaffinity="1"'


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


def _f(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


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


def hand_xml(g: Gripper, pos: np.ndarray, rot: np.ndarray) -> str:
    """The hand body at world position `pos` with rotation `rot` (hand
    frame → world), its slide joints along the world axes."""
    r = g.finger_radius
    link_mass = LINK_MASS
    palm_mass = max(0.2, HAND_MASS - link_mass * len(g.links) * len(g.finger_layout))
    axes = np.asarray(rot)  # row i = world axis i in the hand frame (R^T e_i)
    out = [f'<body name="hand" pos="{_f(pos)}" quat="{_f(rotation_to_quat(rot))}" gravcomp="1">']
    for name, axis in zip("xyz", axes):
        out.append(f'<joint name="arm_{name}" type="slide" axis="{_f(axis)}" damping="5"/>')
    out.append(f'<geom name="palm" type="cylinder" fromto="0 0 0 {g.palm_thickness:.9g} 0 0" '
               f'size="{g.palm_radius:.9g}" mass="{palm_mass:.6g}" {HAND_BITS} condim="4" '
               f'friction="{FINGER_FRICTION} 0.02 0.001" rgba="0.35 0.35 0.4 1"/>')
    out.append('<site name="palm_site" pos="0 0 0" size="0.004"/>')
    plo, phi = (math.radians(a) for a in g.proximal_limits)
    dlo, dhi = (math.radians(a) for a in g.distal_limits)
    slo, shi = (math.radians(a) / 2 for a in g.spread_limits)
    for finger in g.finger_layout:
        side = finger_side(finger)
        closing = []
        base = f'pos="0 {finger.base[0]:.9g} {finger.base[1]:.9g}"'
        if finger.spreads:
            out.append(f'<body name="{finger.name}_spread" {base} gravcomp="1">')
            out.append(f'<joint name="{finger.name}_spread" type="hinge" axis="{spread_sense(finger):g} 0 0" '
                       f'range="{slo:.9g} {shi:.9g}" damping="0.5" armature="0.005"/>')
            out.append('<inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>')
            base = 'pos="0 0 0"'
            closing.append("</body>")
        for k, length in enumerate(g.links):
            lo, hi = (plo, phi) if k == 0 else (dlo, dhi)
            out.append(f'<body name="{finger.name}_link{k}" {base} gravcomp="1">')
            out.append(f'<joint name="{finger.name}_j{k}" type="hinge" axis="0 0 {side:g}" '
                       f'range="{lo:.9g} {hi:.9g}" damping="0.2" armature="0.002"/>')
            out.append(f'<geom name="{finger.name}_g{k}" type="capsule" fromto="0 0 0 0 {side * length:.9g} 0" '
                       f'size="{r:.9g}" mass="{link_mass:.6g}" {HAND_BITS} condim="4" '
                       f'friction="{FINGER_FRICTION} 0.02 0.001" rgba="0.75 0.6 0.2 1"/>')
            out.append(f'<site name="{finger.name}_j{k}" pos="0 0 0" size="0.003"/>')
            base = f'pos="0 {side * length:.9g} 0"'
            closing.append("</body>")
        out.append(f'<site name="{finger.name}_tip" {base} size="0.003"/>')
        out.extend(reversed(closing))
    out.append("</body>")
    return "\n".join(out)


def actuator_xml(g: Gripper) -> str:
    out = []
    for name in "xyz":
        out.append(f'<position name="arm_{name}" joint="arm_{name}" kp="{ARM_KP}" kv="{ARM_KV}" '
                   f'forcerange="{-ARM_FORCE} {ARM_FORCE}"/>')
    for finger in g.finger_layout:
        if finger.spreads:
            out.append(f'<position name="{finger.name}_spread" joint="{finger.name}_spread" kp="{SPREAD_KP}" '
                       f'kv="0.3" forcerange="{-SPREAD_TORQUE} {SPREAD_TORQUE}"/>')
        for k in range(len(g.links)):
            kp, tau = (PROXIMAL_KP, PROXIMAL_TORQUE) if k == 0 else (DISTAL_KP, DISTAL_TORQUE)
            out.append(f'<position name="{finger.name}_j{k}" joint="{finger.name}_j{k}" kp="{kp}" kv="0.05" '
                       f'forcerange="{-tau} {tau}"/>')
    return "\n".join(out)


def object_xml(obj: ObjectBody, pos, quat) -> tuple:
    """(asset XML, body XML) of the object as a free body."""
    assets, geoms = [], []
    for i, (v, f) in enumerate(obj.parts):
        assets.append(f'<mesh name="part{i}" vertex="{_f(v)}" face="{" ".join(str(int(x)) for x in np.ravel(f))}" '
                      f'inertia="shell"/>')
        geoms.append(f'<geom name="object_part{i}" type="mesh" mesh="part{i}" {OBJECT_BITS} condim="4" '
                     f'friction="{obj.friction} 0.02 0.001" rgba="0.3 0.55 0.8 1"/>')
    i = obj.inertia
    body = [f'<body name="object" pos="{_f(pos)}" quat="{_f(quat)}">', '<freejoint name="object"/>',
            f'<inertial pos="{_f(obj.com)}" mass="{obj.mass:.9g}" '
            f'fullinertia="{_f([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/>',
            *geoms, "</body>"]
    return "\n".join(assets), "\n".join(body)


def scene_xml(obj: ObjectBody, object_pos, object_quat, hand: Gripper | None = None, hand_pos=None,
              hand_rot=None, table_z: float = 0.0, extra_world: str = "", fixture: bool = False) -> str:
    """The whole MJCF document: table plane at `table_z`, the object, and the
    hand when given; `fixture`: the object is welded in place (equality 0)
    until the simulator releases it."""
    assets, body = object_xml(obj, object_pos, object_quat)
    hand_part = hand_xml(hand, hand_pos, hand_rot) if hand is not None else ""
    actuators = f"<actuator>\n{actuator_xml(hand)}\n</actuator>" if hand is not None else ""
    if fixture:  # the object held where it is until released (data.eq_active[0] = 0)
        actuators += '\n<equality><weld name="fixture" body1="object" solref="0.01 1"/></equality>'

    return f"""<mujoco model="cageloop">
<compiler angle="radian" autolimits="true"/>
<option timestep="{TIMESTEP}" cone="elliptic" impratio="10" integrator="implicitfast"/>
<default><geom solref="{SOLREF}" solimp="{SOLIMP}"/></default>
<visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
<asset>
<texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="256" height="256"/>
<material name="grid" texture="grid" texrepeat="8 8"/>
{assets}
</asset>
<worldbody>
<light pos="0.4 -0.4 1.2" dir="-0.3 0.3 -1" diffuse="0.8 0.8 0.8" castshadow="true"/>
<light pos="-0.5 0.5 1.0" dir="0.4 -0.4 -1" diffuse="0.3 0.3 0.3" castshadow="false"/>
<geom name="table" type="plane" size="1 1 0.01" pos="0 0 {table_z:.9g}" material="grid" {TABLE_BITS} condim="3" friction="{TABLE_FRICTION} 0.005 0.0001"/>
{body}
{hand_part}
{extra_world}
</worldbody>
{actuators}
</mujoco>
"""
