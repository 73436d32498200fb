"""Antipodal friction grasps for the same hand: the benchmark's friction baseline.

Contact pairs. ``samples`` points are sampled on the surface
(``trimesh.sample.sample_surface`` with the seed), each with its face's
outward normal n1. From just inside each point p1 a ray is cast along −n1,
and a second one along −n1 made perpendicular to ``up`` when that lies in
p1's friction cone (the grasp axis of a hand coming from above; on a ring
lying flat only such rays reach the far rim at the same height), all rays
in one ``mesh.ray.intersects_location`` call; the opposite
contact p2, with its face's normal n2, is the ray's last exit from the
object, and p1 is kept only if a ray from it along +n1 meets nothing
(``far="outermost"``, the default: the points fingers closing from
outside touch). On a convex object that is the ray's first exit; on a
hollow one, a mug, the first exit is the inside of the wall, which
``far="first"`` takes instead. A pair is kept when its width |p2 − p1| is
more than two finger radii and less than the open hand's span
(:func:`hand_span`: 0.281 m for the BH8-282), and when it is force closure
for two soft-finger point contacts with friction coefficient μ (Nguyen
1988): the contact axis lies inside both friction cones,
angle(p2 − p1, −n1) ≤ atan μ and angle(p1 − p2, −n2) ≤ atan μ. Its
quality is the larger of the two angles (the standard antipodal score,
smaller is better; no Ferrari–Canny ε is computed). Pairs are ranked by
that angle in whole degrees, then by the distance of the grasp axis from
the centre of mass (less torque to resist when lifted); a pair within
``merge`` of a better one at both ends is dropped.

Hand pose (the frame of :mod:`cageloop.planner.gripper`). With spread 0 the hand
closes along its y axis: fingers based at y > 0 (BH8-282: F1 and F2) close
towards −y, those at y < 0 (F3) towards +y, so y = (p1 − p2)/|p1 − p2| puts
F1 and F2 on p1 and F3 on p2. x = Dir1 (out of the palm, away from the
object) is perpendicular to the grasp axis and as near ``up`` as it can be
(an approach from above), with alternatives turned about the grasp axis by
``turns`` (±30°, ±60°); z = x × y. The origin is the contacts' midpoint plus
d·x: d puts the contacts at the middle of the distal links of fingers
pointing straight out (flexion 90°), or is larger where the open hand
(palm face and open fingers) must stand off to keep ``clearance`` from the
object, which also keeps its straight approach along Dir1 free. The
pre-grasp is the open hand; execution is the hand's own coupled closing
(``wrapped=None``, as for the top-down baseline). Poses are listed by the
pair's cone angle in whole degrees, then by the tilt of Dir1 from ``up`` in
15° steps (approaches from above first), then by the pair's rank.

Reach. A pose is kept only if the hand's own closing, followed
kinematically against the object (each proximal link flexes, the distal
coupled beyond 90°, until a link touches the object or the ``table``; then
the distal link curls on alone until it touches, as
:meth:`cageloop.sim.trials.Trial.close_coupled` drives the BH8), leaves every
finger on the object with its capsule within ``reach_tolerance`` of its
contact (moved into the finger's flexion plane). Otherwise d is increased
by each of ``farther`` in turn (up to 30 mm) and the pose is dropped if
none reaches. The check matters because the BH8's straight fingers cannot
set their tips on parallel faces more than 2·(0.025 − r) = 25 mm apart: on
a wider box the proximal link comes to rest on the top edge and the distal
link closes on the face below it.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..planner.gripper import Gripper, HandModel, HandPose
from .candidates import Candidate


# ---------------------------------------------------------------- contact pairs

def hand_span(hand: Gripper) -> float:
    """Widest gap (m) between the surfaces of two opposing fingers of the
    open hand: the largest (base y of a finger at y > 0) − (base y of one at
    y < 0) + twice the finger length, less two finger radii."""
    ys = [f.base[0] for f in hand.finger_layout]
    pos, neg = [y for y in ys if y >= 0], [y for y in ys if y < 0]
    if not pos or not neg:
        return 0.0
    reach = float(sum(hand.links))
    return max(pos) - min(neg) + 2 * reach - 2 * hand.finger_radius


def contact_pairs(mesh: trimesh.Trimesh, samples: int, seed: int, far: str = "outermost",
                  inset: float = 1e-6, up=None, cone: float = math.pi / 2) -> tuple:
    """Surface points and their opposite contacts: (p1 (n, 3), n1 (n, 3), p2
    (n, 3), n2 (n, 3)) metres and unit outward face normals. From each of
    `samples` points a ray goes into the object along −n1 and, with `up`
    (3,), another along −n1 made perpendicular to `up` when that is within
    `cone` radians of −n1 (the axis of a hand approaching from `up`: on a
    flat object, a ring lying on a table, the only rays that reach the far
    rim level). p2 is the ray's last exit (``far="outermost"``: where a
    finger coming from outside meets the far side; then p1 must be
    outermost too, the reversed ray from it hitting nothing) or its first
    (``"first"``). All rays are cast in one ``intersects_location`` call."""
    p1, faces = trimesh.sample.sample_surface(mesh, samples, seed=seed)
    n1 = mesh.face_normals[faces]
    dirs = [-n1]
    index = [np.arange(len(p1))]
    if up is not None:
        u = np.asarray(up, float) / np.linalg.norm(up)
        level = -n1 + np.outer(np.einsum("ij,j->i", n1, u), u)
        norm = np.linalg.norm(level, axis=1)
        ok = norm > 1e-9
        level[ok] /= norm[ok, None]
        ok &= np.einsum("ij,ij->i", level, -n1) >= math.cos(cone)
        dirs.append(level[ok])
        index.append(np.flatnonzero(ok))
    src = np.concatenate(index)
    d = np.vstack(dirs)
    p, nrm, face = p1[src], n1[src], faces[src]
    n = len(p)
    origins = np.vstack([p - inset * nrm, p + inset * nrm])
    directions = np.vstack([d, -d])
    locations, ray, tri = mesh.ray.intersects_location(origins, directions, multiple_hits=True)
    t = np.einsum("ij,ij->i", locations - origins[ray], directions[ray])
    ok = (t > inset) & (tri != face[ray % n])
    locations, ray, tri, t = locations[ok], ray[ok], tri[ok], t[ok]
    blocked = np.zeros(n, bool)
    blocked[ray[ray >= n] - n] = far == "outermost"
    inward = ray < n
    locations, ray, tri, t = locations[inward], ray[inward], tri[inward], t[inward]
    order = np.lexsort((t if far == "first" else -t, ray))  # per ray, the wanted hit first
    ray, first = np.unique(ray[order], return_index=True)
    hit = order[first]
    keep = ~blocked[ray]
    ray, hit = ray[keep], hit[keep]
    return p[ray], nrm[ray], locations[hit], mesh.face_normals[tri[hit]]


def cone_angles(p1: np.ndarray, n1: np.ndarray, p2: np.ndarray, n2: np.ndarray) -> np.ndarray:
    """(n, 2) radians: angle of the contact axis from each contact's inward
    normal, angle(p2 − p1, −n1) and angle(p1 − p2, −n2)."""
    axis = p2 - p1
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    a1 = np.arccos(np.clip(np.einsum("ij,ij->i", axis, -n1), -1.0, 1.0))
    a2 = np.arccos(np.clip(np.einsum("ij,ij->i", -axis, -n2), -1.0, 1.0))
    return np.column_stack([a1, a2])


def axis_offsets(p1: np.ndarray, p2: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(n,) metres: distance of each grasp axis (line through p1, p2, (n, 3))
    from `centre` (3,)."""
    axis = p2 - p1
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    rel = centre - p1
    return np.linalg.norm(rel - np.einsum("ij,ij->i", rel, axis)[:, None] * axis, axis=1)


def ranked_pairs(mesh: trimesh.Trimesh, hand: Gripper, friction: float, samples: int, seed: int,
                 merge: float, far: str = "outermost", up=None) -> tuple:
    """Force-closure pairs, best first, near-duplicates dropped: (p1 (k, 3),
    n1 (k, 3), p2 (k, 3), n2 (k, 3), quality (k,) radians); `far` and `up`
    as for :func:`contact_pairs`."""
    if far not in ("first", "outermost"):
        raise ValueError(f"far must be 'first' or 'outermost', got {far!r}")
    p1, n1, p2, n2 = contact_pairs(mesh, samples, seed, far, up=up, cone=math.atan(friction))
    width = np.linalg.norm(p2 - p1, axis=1)
    quality = cone_angles(p1, n1, p2, n2).max(axis=1) if len(p1) else np.zeros(0)
    keep = (width > 2 * hand.finger_radius) & (width < hand_span(hand)) & (quality <= math.atan(friction))
    p1, n1, p2, n2, quality = p1[keep], n1[keep], p2[keep], n2[keep], quality[keep]
    centre = mesh.center_mass if mesh.is_volume else mesh.centroid
    order = np.lexsort((axis_offsets(p1, p2, centre), np.floor(np.degrees(quality))))
    order = _distinct(p1, p2, order, merge)
    return p1[order], n1[order], p2[order], n2[order], quality[order]


def _distinct(p1: np.ndarray, p2: np.ndarray, order, merge: float) -> list:
    """Indices of `order` whose pair (p1, p2) is not within `merge` metres
    at both ends (either way round) of an earlier kept pair."""
    kept = []
    for i in order:
        a, b = p1[i], p2[i]
        same = any((np.linalg.norm(a - p1[j]) < merge and np.linalg.norm(b - p2[j]) < merge)
                   or (np.linalg.norm(a - p2[j]) < merge and np.linalg.norm(b - p1[j]) < merge) for j in kept)
        if not same:
            kept.append(int(i))
    return kept


# ---------------------------------------------------------------- hand placement

def hand_rotations(p1: np.ndarray, p2: np.ndarray, up, turns) -> list:
    """Hand orientations (3, 3), columns (Dir1, Dir2, n), for the pair p1,
    p2 (3,): Dir2 = (p1 − p2)/|p1 − p2|, Dir1 ⟂ Dir2 as near `up` (3,) as
    can be, then turned about Dir2 by each of `turns` (degrees), n = Dir1 × Dir2."""
    y = (p1 - p2) / np.linalg.norm(p1 - p2)
    up = np.asarray(up, float) / np.linalg.norm(up)
    x0 = up - (up @ y) * y
    if np.linalg.norm(x0) < 1e-6:  # the grasp axis is vertical: any horizontal Dir1
        x0 = np.cross(y, np.eye(3)[np.argmin(np.abs(y))])
    x0 /= np.linalg.norm(x0)
    out = []
    for turn in turns:
        a = math.radians(turn)
        x = math.cos(a) * x0 + math.sin(a) * np.cross(y, x0)
        out.append(np.column_stack([x, y, np.cross(x, y)]))
    return out


def ranked_orientations(p1: np.ndarray, p2: np.ndarray, quality: np.ndarray, up, turns,
                        tilt_step: float = 15.0) -> list:
    """Hand orientations of the ranked pairs (p1, p2 (k, 3), quality (k,)
    radians), best first: [(pair index, turn degrees, rotation (3, 3))] in
    the order of the cone angle in whole degrees, then of the tilt of Dir1
    from `up` in `tilt_step`-degree steps (an approach from above first),
    then of the pairs' own rank."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    rows = []
    for i in range(len(p1)):
        for k, (turn, rot) in enumerate(zip(turns, hand_rotations(p1[i], p2[i], up, turns))):
            tilt = math.degrees(math.acos(float(np.clip(rot[:, 0] @ up, -1.0, 1.0))))
            rows.append(((math.floor(math.degrees(quality[i])), round(tilt / tilt_step), i, k), (i, turn, rot)))
    return [row for _, row in sorted(rows, key=lambda r: r[0])]


def open_hand(hand: Gripper) -> HandPose:
    """The open pre-grasp with spread 0 (or the nearest the limits allow),
    so the fingers close along the hand's y axis."""
    pose = HandModel(hand).open_pose()
    pose.spread = float(np.clip(0.0, *hand.spread_limits))
    return pose


def clear_depth(local: np.ndarray, model: HandModel, pregrasp: HandPose, clearance: float) -> float:
    """Least d (m) for which the hand in `pregrasp`, its frame at (d, 0, 0)
    of the frame the object points `local` (n, 3) are given in, keeps
    `clearance` from every point lying across its palm face or under its
    fingers (within the capsule radius plus `clearance` of a finger's axis,
    seen along x)."""
    need = -np.inf
    lateral = np.linalg.norm(local[:, 1:], axis=1)
    under_palm = lateral <= model.g.palm_radius + clearance
    if under_palm.any():
        need = float(local[under_palm, 0].max()) + clearance
    axes, radii, _ = model.sample_points(pregrasp, np.eye(4))
    tree = cKDTree(local[:, 1:])
    for h, rad, near in zip(axes, radii, tree.query_ball_point(axes[:, 1:], radii + clearance)):
        if near:
            need = max(need, float(local[near, 0].max()) - h[0] + rad + clearance)
    return need


# ---------------------------------------------------------------- the hand's own closing

def finger_chains(model: HandModel, finger, spread: float, proximal: np.ndarray, distal: np.ndarray) -> np.ndarray:
    """Joint positions (k, 3, 3), hand frame, metres, of a two-link finger
    for k postures: proximal and distal flexion (k,) degrees, as
    :meth:`HandModel.finger_points` (base, distal joint, tip)."""
    base = np.array([0.0, finger.base[0], finger.base[1]])
    out_dir = model.closing_direction(finger, spread)
    inward = np.array([-1.0, 0.0, 0.0])
    a1 = np.radians(proximal)[:, None]
    a2 = a1 + np.radians(distal)[:, None]
    j1 = base + model.g.links[0] * (np.cos(a1) * out_dir + np.sin(a1) * inward)
    tip = j1 + model.g.links[1] * (np.cos(a2) * out_dir + np.sin(a2) * inward)
    return np.stack([np.broadcast_to(base, j1.shape), j1, tip], axis=1)


def link_gaps(chains: np.ndarray, frame: np.ndarray, tree: cKDTree, radius: float, table, spacing: float = 0.003):
    """Gaps (k, 2) metres from each link (capsule of `radius`) of k
    postures (chains (k, 3, 3), hand frame) to the object's surface points
    in `tree` (world; gaps over 10 mm are +inf), and to the table (k, 2)
    (+inf without one); `table` None or (up (3,), height)."""
    n = max(2, int(math.ceil(max(np.linalg.norm(np.diff(chains[0], axis=0), axis=1)) / spacing)) + 1)
    t = np.linspace(0.0, 1.0, n)[None, None, :, None]
    pts = chains[:, :-1, None, :] + t * (chains[:, 1:, None, :] - chains[:, :-1, None, :])  # (k, 2, n, 3)
    world = pts @ frame[:3, :3].T + frame[:3, 3]
    near = tree.query(world.reshape(-1, 3), distance_upper_bound=radius + 0.01)[0]  # inf when farther
    obj = near.reshape(world.shape[:-1]).min(axis=2) - radius
    if table is None:
        return obj, np.full_like(obj, np.inf)
    up, height = table
    return obj, (world @ np.asarray(up, float) - height).min(axis=2) - radius


def close_finger(model: HandModel, finger, spread: float, frame: np.ndarray, tree: cKDTree, table=None,
                 step: float = 1.0, touch: float = 0.001) -> tuple:
    """The hand's own closing of one finger from open, kinematically:
    (proximal, distal) degrees where it comes to rest and whether it rests
    on the object (a link within `touch` m of it). The proximal flexes in
    `step`-degree steps, the distal coupled beyond 90° (``distal_coupling``),
    until a link touches the object or the table; then the distal alone,
    until it touches."""
    g = model.g
    (plo, phi), (dlo, dhi) = g.proximal_limits, g.distal_limits
    prox = np.append(np.arange(plo, phi, step), phi)
    dist = np.clip(dlo + g.distal_coupling * np.maximum(0.0, prox - max(90.0, plo)), dlo, dhi)
    obj, tab = link_gaps(finger_chains(model, finger, spread, prox, dist), frame, tree, g.finger_radius, table)
    hit = np.flatnonzero((np.minimum(obj, tab) <= touch).any(axis=1))
    if not len(hit):
        return float(prox[-1]), float(dist[-1]), False
    k = int(hit[0])
    p, d = float(prox[k]), float(dist[k])
    if min(obj[k, 1], tab[k, 1]) <= touch:  # the distal link is stopped too
        return p, d, bool((obj[k] <= touch).any())
    # the distal link curls on alone (the TorqueSwitch)
    curl = np.append(np.arange(d, dhi, step), dhi)
    obj2, tab2 = link_gaps(finger_chains(model, finger, spread, np.full(len(curl), p), curl), frame, tree,
                           g.finger_radius, table)
    stop = np.flatnonzero(np.minimum(obj2, tab2)[:, 1] <= touch)
    j = int(stop[0]) if len(stop) else len(curl) - 1
    return p, float(curl[j]), bool((obj[k, 0] <= touch) or (obj2[j] <= touch).any())


def plane_target(model: HandModel, finger, spread: float, point: np.ndarray) -> np.ndarray:
    """`point` (3,), hand frame, moved along the normal of the finger's
    flexion plane into that plane (3,)."""
    base = np.array([0.0, finger.base[0], finger.base[1]])
    normal = np.cross(model.closing_direction(finger, spread), [-1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    return point - ((point - base) @ normal) * normal


def segment_distance(point: np.ndarray, chain: np.ndarray) -> float:
    """Distance (m) from `point` (3,) to the polyline `chain` (m, 3)."""
    a, b = chain[:-1], chain[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(a + t[:, None] * ab - point, axis=1).min())


def reaches(model: HandModel, pose: np.ndarray, pregrasp: HandPose, p1: np.ndarray, p2: np.ndarray,
            tree: cKDTree, tolerance: float, table=None) -> bool:
    """Whether the hand at `pose` (4, 4), closing by itself from
    `pregrasp`, rests with every finger on the object and each finger's
    capsule within `tolerance` m of its contact (p1 for fingers based at
    y ≥ 0, p2 for the others; (3,), world) moved into its flexion plane."""
    inv = np.linalg.inv(pose)
    for finger in model.g.finger_layout:
        p, d, on_object = close_finger(model, finger, pregrasp.spread, pose, tree, table)
        if not on_object:
            return False
        target = inv[:3, :3] @ (p1 if finger.base[0] >= 0 else p2) + inv[:3, 3]
        target = plane_target(model, finger, pregrasp.spread, target)
        chain = finger_chains(model, finger, pregrasp.spread, np.array([p]), np.array([d]))[0]
        if segment_distance(target, chain) - model.g.finger_radius > tolerance:
            return False
    return True


# ---------------------------------------------------------------- candidates

def _placed(rot: np.ndarray, mid: np.ndarray, d: float) -> np.ndarray:
    """Hand pose (4, 4): orientation `rot` (3, 3), origin `mid` (3,) + d·Dir1."""
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, mid + d * rot[:, 0]
    return pose


def antipodal_grasps(mesh: trimesh.Trimesh, hand: Gripper, friction: float = 0.5, samples: int = 400,
                     seed: int = 0, up=(0, 0, 1), turns=(0.0, 30.0, -30.0, 60.0, -60.0), clearance: float = 0.005,
                     reach_tolerance: float = 0.01, farther=(0.0, 0.01, 0.02, 0.03), merge: float = 0.005,
                     limit: int = 40, table=None, far: str = "outermost") -> list[Candidate]:
    """Antipodal grasps of `mesh` (metres) for `hand`, best first (module
    docstring): at most `limit` candidates, each a hand pose (4, 4) with the
    open pre-grasp and ``wrapped=None``, score = cone angle (radians, the
    larger of the two contacts'), points = the contacts (2, 3) p1, p2.

    friction : μ of the friction cones (half-angle atan μ).
    samples, seed : surface points sampled, and the sampling's seed.
    up : (3,) the approach comes from this side (Dir1 as near it as can be).
    turns : degrees, alternatives of Dir1 turned about the grasp axis.
    clearance : m, the open hand's gap to the object at the grasp pose.
    reach_tolerance : m, how far a closed finger may rest from its contact.
    farther : m added to d in turn, the first whose fingers reach is kept.
    merge : m, pairs this near a better one at both ends are dropped.
    table : None or the height (m, along `up`) of a table the fingers stop on.
    far : "outermost" (p2 = the ray's last exit, p1 outermost too: where
        fingers closing from outside touch) or "first" (p2 = its first exit,
        on a hollow object the inside of its wall), :func:`contact_pairs`.
    """
    if len(hand.links) != 2:
        raise ValueError(f"antipodal grasps model a two-link finger (as the simulator drives it), "
                         f"'{hand.name}' has {len(hand.links)} links")
    model = HandModel(hand)
    pregrasp = open_hand(hand)
    p1s, _, p2s, _, quality = ranked_pairs(mesh, hand, friction, samples, seed, merge, far, up)
    if not len(p1s):
        return []
    surface = np.vstack([trimesh.sample.sample_surface(mesh, 20000, seed=seed)[0], mesh.vertices])
    tree = cKDTree(surface)
    plane = None if table is None else (np.asarray(up, float) / np.linalg.norm(up), float(table))
    depth = hand.links[0] + 0.5 * hand.links[1]  # contacts at the distal links' middle at flexion 90°
    out = []
    for i, turn, rot in ranked_orientations(p1s, p2s, quality, up, turns):
        p1, p2, q = p1s[i], p2s[i], quality[i]
        mid = 0.5 * (p1 + p2)
        d = max(depth, clear_depth((surface - mid) @ rot, model, pregrasp, clearance))
        pose = next((p for p in (_placed(rot, mid, d + e) for e in farther)
                     if reaches(model, p, pregrasp, p1, p2, tree, reach_tolerance, plane)), None)
        if pose is None:
            continue
        width = float(np.linalg.norm(p1 - p2))
        label = f"antipodal: width {1000 * width:.0f} mm, cone angle {math.degrees(q):.1f}°"
        label += f", approach turned {turn:+.0f}°" if turn else ""
        out.append(Candidate(len(out), pose, pregrasp, None, score=float(q), points=np.array([p1, p2]),
                             label=label))
        if len(out) >= limit:
            return out
    return out
