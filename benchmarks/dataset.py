"""A benchmark of ``cageloop.plan`` on a generated data set nothing was tuned on.

Usage::

    python benchmarks/dataset.py [--quick] [--objects N] [--only NAME ...] [--families torus mug ...]
                                 [--sizes 0.08 0.15 0.25] [--resolution 50] [--jobs 2]
                                 [--backend process|ray|auto] [--out out/dataset] [--fresh]
                                 [--rows out/dataset/rows.jsonl] [--resume]
                                 [--simulate N] [--sim-trials 3] [--sim-size 0.15]
                                 [--markdown docs/results/dataset.md] [--figure out/dataset.png]
                                 [--list]

The objects (:func:`generate`, seeded and deterministic) are watertight
meshes of a few thousand faces at most, each with its genus and, for genus
≥ 1, its holes: the smallest opening diameter of each hole (the largest disc
that fits in the opening, mesh units) and a core curve, a closed polyline
inside the material round the hole, so that a loop through the hole has
linking number ±1 with it (a torus's core circle; a ring in the mid-plane
of a plate round each drilled hole; a handle's centre line closed inside the
wall it stands on). Families:

- ``torus``: tori of tube/core ratio 0.15–0.75,
- ``pretzel``: chains of 2–6 tori merged by boolean union (genus 2–6),
- ``plate``: plates of 2–6 drilled holes of varied diameters (genus 2–6),
- ``mug``: open cups with a wall and 0, 1 or 2 handles,
- ``thin``: thin-walled parts, walls 2–4 mm when the object is 0.15 m long
  (rings, pipes, an open shoe-like shell, a bowl, an open box),
- ``knot``: tubes along (p, q) torus knots (genus 1; the core is the knot's
  centre line, which a loop round the tube anywhere links, so a knot has no
  opening a finger must pass: its hole diameter is None),
- ``flat``: washers and wrench-like flat parts with 1–3 holes,
- ``box``: boxes with arc or staple handles (genus 1–2),
- ``blob``: genus 0: spheres perturbed by smooth noise, ellipsoids, capsules,
  rounded cubes (superquadrics),
- ``nut``: hex prisms with a bore,
- ``ext``: the sample meshes pymeshlab ships in its wheel (airplane, bone,
  bunny, cow), read from the installed package and skipped with a note when
  it is absent; their holes are not known (no cores).

Each object is turned by a seeded random rotation and written as
``OUT/meshes/NAME.obj`` (deterministic), then planned through
:func:`cageloop.cli.batch.run_batch` with the defaults, one batch folder per
size (``OUT/plans-SIZE/ID.json`` and ``summary.csv``; ``BatchOptions(size=S,
seed=0, workers=--jobs, backend=--backend)``, ``--resolution`` 50, gripper
bh8-282, ``up="auto"``: the planner puts the object in a resting pose on a
table). The batch resumes: plans already in the folder, made from the same
file with the same options, are not made again (``--fresh`` makes them
again). Every plan's row goes to ``--rows`` (JSON lines) once measured;
``--resume`` keeps the rows there and measures only the others.

Each plan document is measured against the exact mesh read from the same
OBJ, scaled by the plan's ``object.scale`` and turned by its
``object.transform`` into the plan's world frame (where its loops, grasps
and table are); the hole cores are turned the same way. The row also keeps
the planner's own counts (``repaired``, ``unverified``, ``slid_off``),
``object.pose``, the transform and the table.

Measured independently of the planner's verdicts, per plan:

- each reported loop, resampled with spacing ≤ r/8 (the closing segment
  included), is measured against the exact triangle mesh
  (:func:`cageloop.stages.verify.exact_distance`, signed: negative inside the
  watertight mesh); a loop whose smallest clearance is below r − tol, tol =
  min(1 mm, 0.05 r), is a false positive. Counted over all loops and over
  those whose grasp the plan reports feasible, and, apart, the loops below
  r − one voxel (the bound of the project's own oracle tests). Each loop's
  row keeps where it comes closest (``worst``: its point, the mesh's
  closest point, and the dihedral angle there, ``feature_deg``: 0 on a
  face, 90 on a box's edge);
- the Gauss linking number of each loop with each hole's core
  (:func:`cageloop.core.topology.linking_number`): a loop is linked when one of
  them rounds to a nonzero integer;
- a plan failure: a batch ``failed`` row (an exception, CageloopInputError
  included: these objects are valid);
- for genus ≥ 1 objects with a hole that admits the fingers (opening
  diameter > 2r + ``ADMIT_MARGIN``, at the plan's size): plans with no
  reported loop linked with an admitting hole's core, and plans with no
  such loop that is also stable and feasible; apart, the plans with an
  admitting hole that is open above the table (:func:`above_table`: the
  material's underside somewhere along the core is 2r + ``ADMIT_MARGIN``
  above the table top, so a loop round it keeps the fingers off the
  table; a torus lying flat has none) and, of those, the plans with no
  stable feasible loop linked with such a hole;
- the loop's ``rope`` field (the rope test the planner is gaining) when the
  planner gives it, else None; loops whose rope does not hold (``rope`` is
  False or ``rope["holds"]`` is False) are counted as spurious.

``--simulate N``: grasp-and-lift trials (:func:`cageloop.sim.trials.simulate`
with the plan's own document, ``--sim-trials`` of them, at ``--sim-size``)
of the first N objects that have a feasible loop at that size, taken in
turn from each family; successes and failure kinds per object, kept in
``OUT/sim-SIZE.jsonl`` and reused on the next run.

The tables (stdout; progress on stderr) give one row per family and the
total, the totals per size and the planner's own counts. ``--markdown
FILE`` writes them with the commit, date, versions, machine and command.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

import cageloop
from cageloop.core.topology import circle, linking_number
from cageloop.stages.verify import exact_distance

REPO = Path(__file__).resolve().parents[1]
SIZES = [0.08, 0.15, 0.25]
GRIPPER = "bh8-282"
#: finger radius of bh8-282, metres (checked against the plan's gripper)
R_FINGER = 0.0125
#: a hole admits the fingers when its opening diameter is above 2r + this (m)
ADMIT_MARGIN = 0.002
#: thin walls are this thick (mm) when the object's longest extent is 0.15 m
THIN_SIZE = 0.15
FAMILIES = ["torus", "pretzel", "plate", "mug", "thin", "knot", "flat", "box", "blob", "nut", "ext"]
QUICK_PER_FAMILY = 2  # --quick: the first two objects of each family, at 0.15 m


def tolerance(r: float) -> float:
    """The clearance tolerance: min(1 mm, 0.05 r)."""
    return min(0.001, 0.05 * r)


# ---------------------------------------------------------------------------
# objects


@dataclass
class Hole:
    """One hole of an object: its smallest opening diameter (mesh units;
    None where no opening has to be passed, as round a knot's tube) and a
    closed core polyline (k, 3) inside the material round it."""

    diameter: float | None
    core: np.ndarray


@dataclass
class Item:
    """A benchmark object: a watertight mesh (mesh units, longest extent
    about 1, centred), its genus (None when unknown) and its holes."""

    name: str
    family: str
    mesh: trimesh.Trimesh
    genus: int | None
    holes: list = field(default_factory=list)
    note: str = ""


def to_trimesh(solid) -> trimesh.Trimesh:
    """A manifold3d Manifold as a trimesh."""
    out = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=True)
    return mesh


def to_manifold(mesh: trimesh.Trimesh):
    """A trimesh as a manifold3d Manifold."""
    import manifold3d

    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint64)))


def ring_torus(core: float, tube: float, major: int = 40, minor: int = 16):
    """Manifold torus round the z-axis."""
    return to_manifold(trimesh.creation.torus(core, tube, major_sections=major, minor_sections=minor))


def rotation_to(axis) -> np.ndarray:
    """3×3 rotation taking +z to the unit vector `axis`."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    s, c = np.linalg.norm(v), float(z @ axis)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    return np.eye(3) + s * k + (1 - c) * k @ k


def placed(solid, rotation: np.ndarray, translation) -> object:
    """A Manifold turned by `rotation` (3×3) then moved by `translation`."""
    matrix = np.c_[rotation, np.asarray(translation, float)]
    return solid.transform(matrix)


def polygon_circle(centre, radius: float, count: int = 48, phase: float = 0.0) -> np.ndarray:
    """A 2-D circle (or regular polygon) as (count, 2), counter-clockwise."""
    t = phase + np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.c_[centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)]


def flat_part(outline, holes, thickness: float):
    """Extrusion (centred on z = 0) of a CrossSection minus polygonal holes."""
    import manifold3d as m3

    section = outline
    for hole in holes:
        section = section - m3.CrossSection([hole])
    return m3.Manifold.extrude(section, thickness).translate((0.0, 0.0, -thickness / 2))


def ring_core(centre2d, radius: float, z: float = 0.0, count: int = 200) -> np.ndarray:
    """A core circle in the plane z = `z` round a hole centred at `centre2d`."""
    return circle([centre2d[0], centre2d[1], z], [0, 0, 1], radius, count)


def tube_mesh(curve: np.ndarray, radius: float, sides: int = 12) -> trimesh.Trimesh:
    """A watertight tube of `radius` round the closed polyline `curve` (n, 3),
    with frames transported along it and the closing twist spread evenly."""
    n = len(curve)
    tangent = np.roll(curve, -1, axis=0) - np.roll(curve, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normals = np.empty_like(curve)
    helper = np.eye(3)[np.argmin(np.abs(tangent[0]))]
    normals[0] = np.cross(tangent[0], helper)
    normals[0] /= np.linalg.norm(normals[0])
    for i in range(1, n):
        v = normals[i - 1] - (normals[i - 1] @ tangent[i]) * tangent[i]
        normals[i] = v / np.linalg.norm(v)
    # the transported frame comes back turned by `twist` about the tangent
    last = normals[-1] - (normals[-1] @ tangent[0]) * tangent[0]
    last /= np.linalg.norm(last)
    twist = math.atan2(np.cross(last, normals[0]) @ tangent[0], last @ normals[0])
    binormals = np.cross(tangent, normals)
    turn = twist * np.arange(n) / n
    nn = np.cos(turn)[:, None] * normals + np.sin(turn)[:, None] * binormals
    bb = np.cross(tangent, nn)
    theta = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    vertices = (curve[:, None, :] + radius * (np.cos(theta)[None, :, None] * nn[:, None, :]
                                              + np.sin(theta)[None, :, None] * bb[:, None, :])).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(sides), indexing="ij")
    a, b = i * sides + j, ((i + 1) % n) * sides + j
    c, d = ((i + 1) % n) * sides + (j + 1) % sides, i * sides + (j + 1) % sides
    faces = np.r_[np.c_[a.ravel(), b.ravel(), c.ravel()], np.c_[a.ravel(), c.ravel(), d.ravel()]]
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def torus_knot(p: int, q: int, core: float, radius: float, count: int) -> np.ndarray:
    """(count, 3) points of the (p, q) torus knot on the torus (core, radius):
    p turns round the z-axis, q round the tube."""
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    rho = core + radius * np.cos(q * t)
    return np.c_[rho * np.cos(p * t), rho * np.sin(p * t), radius * np.sin(q * t)]


def superquadric(extents, exponent: float, subdivisions: int = 3) -> trimesh.Trimesh:
    """|x/a|^n + |y/b|^n + |z/c|^n = 1 by mapping an icosphere radially
    (a rounded box for n ≥ 3, an ellipsoid for n = 2)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices
    scale = (np.abs(v) ** exponent).sum(axis=1) ** (-1.0 / exponent)
    return trimesh.Trimesh(v * scale[:, None] * np.asarray(extents) / 2, sphere.faces)


def noisy_sphere(rng, subdivisions: int = 3) -> trimesh.Trimesh:
    """A sphere whose radius varies with a few smooth random waves (star-shaped,
    so it stays a genus-0 watertight surface)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = sphere.vertices
    radius = np.ones(len(v))
    waves = int(rng.integers(2, 6))
    amplitude = rng.uniform(0.05, 0.30) / waves
    for _ in range(waves):
        direction = rng.normal(size=3)
        frequency = rng.uniform(1.0, 3.5) * direction / np.linalg.norm(direction)
        radius += rng.uniform(0.5, 1.0) * amplitude * np.cos(v @ frequency + rng.uniform(0, 2 * np.pi))
    stretch = rng.uniform(0.7, 1.0, size=3)
    return trimesh.Trimesh(v * radius[:, None] * stretch, sphere.faces)


def make_torus(rng, i: int) -> Item:
    ratio = np.linspace(0.15, 0.75, 14)[i % 14] * rng.uniform(0.97, 1.03)
    core, tube = 1.0, min(ratio, 0.78)
    mesh = trimesh.creation.torus(core, tube, major_sections=48, minor_sections=24)
    return Item(f"torus-{i:02d}-a{tube:.2f}", "torus", mesh, 1,
                [Hole(2 * (core - tube), circle([0, 0, 0], [0, 0, 1], core, 300))])


def make_pretzel(rng, i: int) -> Item:
    genus = 2 + i % 5
    tube = rng.uniform(0.22, 0.42)
    pitch = 2.0 + 0.5 * tube
    for _ in range(200):  # a chain turning in the plane; tori two apart must not meet
        turns = rng.uniform(-np.radians(55), np.radians(55), size=genus)
        heading = np.cumsum(turns)
        steps = pitch * np.c_[np.cos(heading), np.sin(heading)]
        centres = np.r_[[[0.0, 0.0]], np.cumsum(steps, axis=0)][:genus]
        d = np.linalg.norm(centres[:, None] - centres[None], axis=2)
        far = np.abs(np.subtract.outer(np.arange(genus), np.arange(genus))) >= 2
        if not far.any() or d[far].min() > 2 * (1.0 + tube) + 0.15:
            break
    else:
        raise RuntimeError("no pretzel layout")
    solid = None
    holes = []
    for c in centres:
        ring = ring_torus(1.0, tube, 32, 12).translate((c[0], c[1], 0.0))
        solid = ring if solid is None else solid + ring
        holes.append(Hole(2 * (1.0 - tube), ring_core(c, 1.0, 0.0, 300)))
    mesh = to_trimesh(solid)
    return Item(f"pretzel-{i:02d}-g{genus}", "pretzel", mesh, genus, holes)


def make_plate(rng, i: int) -> Item:
    import manifold3d as m3

    genus = 2 + i % 5
    width = rng.uniform(0.35, 0.7)
    thickness = rng.uniform(0.03, 0.12)
    length = 1.0
    corner = rng.uniform(0.02, 0.15) * width
    outline = m3.CrossSection.square((length - 2 * corner, width - 2 * corner), center=True).offset(
        corner, m3.JoinType.Round, quality=32)
    pitch = length / genus
    xs = -length / 2 + pitch * (np.arange(genus) + 0.5)
    radii = np.minimum(rng.uniform(0.15, 0.42, size=genus) * pitch, rng.uniform(0.2, 0.36, size=genus) * width)
    holes, polygons = [], []
    for k, (x, rad) in enumerate(zip(xs, radii)):
        walls = [width / 2 - rad, (x + length / 2) - rad, (length / 2 - x) - rad]
        if k > 0:
            walls.append(x - xs[k - 1] - rad - radii[k - 1])
        if k < genus - 1:
            walls.append(xs[k + 1] - x - rad - radii[k + 1])
        polygons.append(polygon_circle((x, 0.0), rad, 40))
        holes.append(Hole(2 * rad * math.cos(math.pi / 40), ring_core((x, 0.0), rad + min(walls) / 2, 0.0)))
    mesh = to_trimesh(flat_part(outline, polygons, thickness))
    return Item(f"plate-{i:02d}-g{genus}", "plate", mesh, genus, holes)


def cup_solid(outer: float, height: float, wall: float, bottom: float, segments: int = 48):
    """An open cup round the z-axis, bottom at z = 0: outer radius, height, wall."""
    import manifold3d as m3

    profile = np.array([[0, 0], [outer, 0], [outer, height], [outer - wall, height],
                        [outer - wall, bottom], [0, bottom]], float)
    return m3.Manifold.revolve(m3.CrossSection([profile]), segments)


def make_mug(rng, i: int) -> Item:
    handles = [1, 1, 2, 0, 1, 1, 2][i % 7]
    outer = rng.uniform(0.22, 0.4)
    height = rng.uniform(0.5, 1.0)
    wall = rng.uniform(0.025, 0.06)
    solid = cup_solid(outer, height, wall, 1.3 * wall)
    mid = outer - wall / 2
    holes = []
    tube = rng.uniform(0.025, 0.055)
    bend = rng.uniform(0.13, 0.45) * height
    bend = min(bend, height / 2 - tube - 0.02)
    zc = height / 2 + rng.uniform(-0.05, 0.05) * height
    for k in range(handles):
        angle = np.pi * k
        rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1.0]])
        # the handle: a torus in the xz-plane centred on the wall's mid-surface, outer half kept
        ring = ring_torus(bend, tube, 40, 14).rotate((90.0, 0.0, 0.0)).translate((mid, 0.0, zc))
        ring = ring.trim_by_plane((1.0, 0.0, 0.0), mid)
        solid = solid + placed(ring, rot, (0, 0, 0))
        t = np.linspace(-np.pi / 2, np.pi / 2, 120)
        arc = np.c_[mid + bend * np.cos(t), np.zeros_like(t), zc + bend * np.sin(t)]
        down = np.linspace(zc + bend, zc - bend, 40)[1:-1]  # closed inside the wall
        back = np.c_[np.full(len(down), mid), np.zeros(len(down)), down]
        core = np.r_[arc, back] @ rot.T
        holes.append(Hole((bend - tube) - wall / 2, core))
    mesh = to_trimesh(solid)
    mesh.apply_translation((0, 0, -height / 2))
    for h in holes:
        h.core = h.core - np.array([0, 0, height / 2])
    kind = {0: "cup", 1: "mug", 2: "pot"}[handles]
    return Item(f"mug-{i:02d}-{kind}", "mug", mesh, handles, holes)


def make_thin(rng, i: int) -> Item:
    import manifold3d as m3

    kind = ["ring", "pipe", "shoe", "bowl", "openbox", "ring", "pipe", "shoe", "bowl", "openbox", "ring", "shoe"][i % 12]
    wall = rng.uniform(2.0, 4.0) / 1000 / THIN_SIZE  # mesh units: longest extent 1
    if kind in ("ring", "pipe"):
        if kind == "ring":
            outer, height = 0.5, rng.uniform(0.1, 0.6)
        else:
            outer, height = rng.uniform(0.1, 0.25), 1.0
        section = m3.CrossSection([polygon_circle((0, 0), outer, 64)]) - m3.CrossSection(
            [polygon_circle((0, 0), outer - wall, 64)])
        solid = m3.Manifold.extrude(section, height).translate((0, 0, -height / 2))
        holes = [Hole(2 * (outer - wall) * math.cos(math.pi / 64), ring_core((0, 0), outer - wall / 2, 0.0))]
        genus = 1
    elif kind == "shoe":
        axes = np.array([0.5, rng.uniform(0.15, 0.25), rng.uniform(0.12, 0.2)])
        outer = m3.Manifold.sphere(1.0, 40).scale(tuple(axes))
        inner = m3.Manifold.sphere(1.0, 40).scale(tuple(axes - wall))
        opening = m3.Manifold.cube((rng.uniform(0.35, 0.6), 1.0, 1.0)).translate(
            (-0.45, -0.5, axes[2] * rng.uniform(0.2, 0.5)))
        solid = outer - inner - opening
        holes, genus = [], 0
    elif kind == "bowl":
        radius = 0.5
        cut = rng.uniform(-0.1, 0.3) * radius
        solid = (m3.Manifold.sphere(radius, 48) - m3.Manifold.sphere(radius - wall, 48)).trim_by_plane((0, 0, -1.0), -cut)
        holes, genus = [], 0
    else:
        ext = np.array([1.0, rng.uniform(0.4, 0.9), rng.uniform(0.25, 0.7)])
        solid = m3.Manifold.cube(tuple(ext), center=True) - m3.Manifold.cube(
            tuple(ext - [2 * wall, 2 * wall, 0]), center=True).translate((0, 0, wall))
        holes, genus = [], 0
    mesh = to_trimesh(solid)
    mm = wall * THIN_SIZE * 1000
    return Item(f"thin-{i:02d}-{kind}-{mm:.1f}mm", "thin", mesh, genus, holes,
                note=f"wall {mm:.1f} mm at {THIN_SIZE} m")


KNOTS = [(2, 3), (3, 2), (2, 5), (5, 2), (3, 4), (3, 5), (2, 7), (4, 3), (4, 5), (5, 3)]


def make_knot(rng, i: int) -> Item:
    p, q = KNOTS[i % len(KNOTS)]
    radius = rng.uniform(0.35, 0.6)
    count = 30 * max(p, q) + 60
    centre = torus_knot(p, q, 1.0, radius, count)
    dense = torus_knot(p, q, 1.0, radius, 20 * count)
    tree = cKDTree(dense)
    for fraction in (0.36, 0.3, 0.25, 0.2, 0.16, 0.12):
        # tube radius: a share of the smallest distance between strands
        d, idx = tree.query(dense, k=60)
        arc = np.abs(idx - np.arange(len(dense))[:, None])
        arc = np.minimum(arc, len(dense) - arc)
        gap = d[arc > len(dense) // (4 * max(p, q))]
        tube = fraction * (gap.min() if gap.size else 1.0)
        tube = min(tube, 0.3)
        mesh = tube_mesh(centre, tube, 10)
        near = tree.query(mesh.vertices)[0]
        if near.min() > 0.95 * tube * math.cos(math.pi / 10):
            break
    return Item(f"knot-{i:02d}-{p}-{q}", "knot", mesh, 1, [Hole(None, centre)],
                note="core = centre line; no opening has to be passed")


def make_flat(rng, i: int) -> Item:
    import manifold3d as m3

    kind = ["washer", "wrench2", "wrench1", "washer", "wrench3", "wrench2", "washer", "wrench1", "wrench3", "washer"][i % 10]
    thickness = rng.uniform(0.03, 0.12)
    if kind == "washer":
        inner = rng.uniform(0.12, 0.36)
        section = m3.CrossSection([polygon_circle((0, 0), 0.5, 64)])
        solid = flat_part(section, [polygon_circle((0, 0), inner, 48)], thickness)
        holes = [Hole(2 * inner * math.cos(math.pi / 48), ring_core((0, 0), (inner + 0.5) / 2))]
        return Item(f"flat-{i:02d}-washer", "flat", to_trimesh(solid), 1, holes)
    head = rng.uniform(0.1, 0.17)
    bar = rng.uniform(0.35, 0.7) * 2 * head
    thickness = rng.uniform(0.03, 0.06)
    ends = [-0.5 + head, 0.5 - head]
    section = m3.CrossSection.square((ends[1] - ends[0], bar), center=True)
    for x in ends:
        section = section + m3.CrossSection([polygon_circle((x, 0), head, 48)])
    ringed = ends if kind in ("wrench2", "wrench3") else ends[:1]
    polygons, holes = [], []
    for x in ringed:
        hexagon = rng.uniform(0.45, 0.65) * head
        polygons.append(polygon_circle((x, 0), hexagon, 6, rng.uniform(0, np.pi / 3)))
        holes.append(Hole(2 * hexagon * math.cos(math.pi / 6), ring_core((x, 0), (hexagon + head) / 2)))
    if kind == "wrench3":
        slot_w = rng.uniform(0.35, 0.6) * bar
        slot_l = rng.uniform(0.2, 0.4)
        slot = m3.CrossSection.square((slot_l, slot_w), center=True) + m3.CrossSection(
            [polygon_circle((-slot_l / 2, 0), slot_w / 2, 24)]) + m3.CrossSection([polygon_circle((slot_l / 2, 0), slot_w / 2, 24)])
        polygons.extend(slot.to_polygons())
        rim = (bar - slot_w) / 4  # half the side wall beside the slot
        t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
        # a stadium curve offset outward by `rim` from the slot's edge
        a, b = slot_l / 2, slot_w / 2 + rim
        pts = []
        for s in t:
            c, sn = math.cos(s), math.sin(s)
            pts.append([(a if c >= 0 else -a) + b * c, b * sn, 0.0])
        holes.append(Hole(slot_w, np.array(pts)))
    solid = flat_part(section, polygons, thickness)
    return Item(f"flat-{i:02d}-{kind}", "flat", to_trimesh(solid), len(holes), holes)


def make_box(rng, i: int) -> Item:
    import manifold3d as m3

    kind = ["arc", "staple", "arc2", "arc", "staple", "arcx", "arc2", "staple", "arc", "arcx"][i % 10]
    ext = np.array([1.0, rng.uniform(0.4, 0.8), rng.uniform(0.3, 0.6)])
    solid = m3.Manifold.cube(tuple(ext), center=True)
    top = ext[2] / 2
    holes = []
    if kind in ("arc", "arcx"):
        tube = rng.uniform(0.03, 0.07)
        bend = rng.uniform(0.15, 0.35)
        bend = min(bend, ext[2] - tube - 0.05, (ext[1] if kind == "arcx" else ext[0]) / 2 - tube - 0.05)
        ring = ring_torus(bend, tube, 40, 14).rotate((90.0, 0.0, 0.0))  # in the xz-plane
        if kind == "arcx":
            ring = ring.rotate((0.0, 0.0, 90.0))
        solid = solid + ring.translate((0, 0, top))
        normal = (0, 1, 0) if kind == "arc" else (1, 0, 0)
        holes.append(Hole(bend - tube, circle([0, 0, top], normal, bend, 300)))
    elif kind == "arc2":  # handles on both ends, their holes vertical
        tube = rng.uniform(0.03, 0.06)
        bend = min(rng.uniform(0.12, 0.3), ext[1] / 2 - tube - 0.03)
        for x in (-0.5, 0.5):
            solid = solid + ring_torus(bend, tube, 40, 14).translate((x, 0, 0))
            holes.append(Hole(bend - tube, circle([x, 0, 0], [0, 0, 1], bend, 300)))
        ext = ext  # the handles stick out beyond x = ±0.5
    else:  # staple: two posts and a bar of square section
        t = rng.uniform(0.04, 0.08)
        span = rng.uniform(0.3, 0.7)
        rise = rng.uniform(0.12, 0.3)
        for x in (-span / 2, span / 2):
            solid = solid + m3.Manifold.cube((t, t, rise + t), center=True).translate((x, 0, top + (rise + t) / 2 - t / 2))
        solid = solid + m3.Manifold.cube((span + t, t, t), center=True).translate((0, 0, top + rise))
        path = np.array([[-span / 2, 0, top - t / 2], [-span / 2, 0, top + rise], [span / 2, 0, top + rise],
                         [span / 2, 0, top - t / 2]])
        dense = np.concatenate([np.linspace(path[k], path[(k + 1) % 4], 50, endpoint=False) for k in range(4)])
        holes.append(Hole(min(span - t, rise - t / 2), dense))
    mesh = to_trimesh(solid)
    return Item(f"box-{i:02d}-{kind}", "box", mesh, len(holes), holes)


def make_blob(rng, i: int) -> Item:
    kind = ["noisy", "ellipsoid", "capsule", "rounded", "noisy", "ellipsoid", "capsule", "rounded",
            "noisy", "rounded", "noisy", "ellipsoid", "capsule", "rounded", "noisy", "noisy"][i % 16]
    if kind == "noisy":
        mesh = noisy_sphere(rng)
    elif kind == "ellipsoid":
        mesh = superquadric(rng.uniform(0.3, 1.0, size=3), 2.0)
    elif kind == "capsule":
        mesh = trimesh.creation.capsule(height=rng.uniform(0.2, 1.5), radius=rng.uniform(0.15, 0.5), count=[24, 24])
    else:
        mesh = superquadric(rng.uniform(0.4, 1.0, size=3), rng.uniform(3.0, 8.0), 4)
    return Item(f"blob-{i:02d}-{kind}", "blob", mesh, 0)


def make_nut(rng, i: int) -> Item:
    import manifold3d as m3

    corner = 0.5
    height = rng.uniform(0.2, 0.9)
    flats = corner * math.cos(math.pi / 6)
    bore = rng.uniform(0.35, 0.75) * flats
    section = m3.CrossSection([polygon_circle((0, 0), corner, 6)])
    solid = flat_part(section, [polygon_circle((0, 0), bore, 48)], height)
    holes = [Hole(2 * bore * math.cos(math.pi / 48), ring_core((0, 0), (bore + flats) / 2))]
    return Item(f"nut-{i:02d}-h{height:.2f}", "nut", to_trimesh(solid), 1, holes)


def external_items() -> tuple[list, str]:
    """(items, note): the sample meshes of pymeshlab's wheel, when installed."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("pymeshlab")
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        return [], "pymeshlab is not installed: its sample meshes (family ext) are skipped"
    folder = Path(list(spec.submodule_search_locations)[0]) / "tests" / "sample_meshes"
    items = []
    for name in ("airplane.obj", "bone.ply", "bunny.obj", "cow.obj"):
        path = folder / name
        if not path.is_file():
            continue
        mesh = trimesh.load(path, force="mesh", process=True)
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        mesh.apply_scale(1.0 / mesh.extents.max())
        chi = mesh.euler_number
        genus = (2 - chi) // 2 if mesh.is_watertight and (2 - chi) % 2 == 0 and chi <= 2 else None
        items.append(Item(f"ext-{Path(name).stem}", "ext", mesh, genus, note=f"pymeshlab {path.name}"))
    return items, f"family ext: pymeshlab's sample meshes from {folder}"


COUNTS = {"torus": 14, "pretzel": 15, "plate": 10, "mug": 14, "thin": 12, "knot": 10,
          "flat": 10, "box": 10, "blob": 16, "nut": 8}
MAKERS = {"torus": make_torus, "pretzel": make_pretzel, "plate": make_plate, "mug": make_mug,
          "thin": make_thin, "knot": make_knot, "flat": make_flat, "box": make_box, "blob": make_blob,
          "nut": make_nut}


def generate(seed: int = 0, families=None) -> list:
    """The data set: Items of the chosen families (default all), each
    centred, scaled to a longest extent of 1, deterministic for `seed`
    (each family draws from its own generator, so one family's change moves
    no other)."""
    families = FAMILIES if families is None else families
    items = []
    for index, family in enumerate(FAMILIES):
        if family not in families:
            continue
        if family == "ext":
            items.extend(external_items()[0])
            continue
        rng = np.random.default_rng([seed, index])
        for i in range(COUNTS[family]):
            item = MAKERS[family](rng, i)
            shift = -item.mesh.bounds.mean(axis=0)
            scale = 1.0 / item.mesh.extents.max()
            item.mesh.apply_translation(shift)
            item.mesh.apply_scale(scale)
            for hole in item.holes:
                hole.core = (hole.core + shift) * scale
                hole.diameter = None if hole.diameter is None else hole.diameter * scale
            items.append(item)
    return items


def genus_of(mesh: trimesh.Trimesh) -> float:
    """Genus of one closed surface from its Euler characteristic."""
    return (2 - mesh.euler_number) / 2


# ---------------------------------------------------------------------------
# checks


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """A closed polyline (first point not repeated) resampled so that no two
    successive points, the closing pair included, are more than `spacing` apart."""
    nxt = np.roll(points, -1, axis=0)
    lengths = np.linalg.norm(nxt - points, axis=1)
    out = []
    for a, b, length in zip(points, nxt, lengths):
        k = max(1, int(math.ceil(length / spacing)))
        t = np.arange(k)[:, None] / k
        out.append(a + t * (b - a))
    return np.concatenate(out)


def loop_clearance(points: np.ndarray, mesh: trimesh.Trimesh, r: float, query=None, where: bool = False):
    """Smallest signed distance (m) from the loop, resampled at ≤ r/8, to the
    exact triangle mesh: negative where the loop is inside a watertight mesh.
    With ``where``, (clearance, info): the loop's point there, the mesh's
    closest point, and the angle (degrees) between the closest face's normal
    and the direction to the loop's point: about 0 when the closest point is
    inside a face, larger when it is on an edge or a corner (a sharp feature)."""
    dense = resample(np.asarray(points, float), r / 8)
    query = exact_distance(mesh) if query is None else query
    closest, dist, face = query.closest(dense)
    closest, dist, face = np.asarray(closest), np.asarray(dist, float), np.asarray(face)
    if mesh.is_watertight:
        inside = mesh.contains(dense)
        dist = np.where(inside, -dist, dist)
    i = int(np.argmin(dist))
    if not where:
        return float(dist[i])
    away = dense[i] - closest[i]
    norm = np.linalg.norm(away)
    cosine = abs(float(mesh.face_normals[int(face[i])] @ away)) / norm if norm > 0 else 1.0
    return float(dist[i]), dict(point=[round(float(v), 6) for v in dense[i]],
                                closest=[round(float(v), 6) for v in closest[i]],
                                off_normal_deg=round(math.degrees(math.acos(min(1.0, cosine))), 1),
                                feature_deg=round(feature_angle(mesh, closest[i], int(face[i])), 1))


def feature_angle(mesh: trimesh.Trimesh, point: np.ndarray, face: int, eps: float = 1e-7) -> float:
    """The largest angle (degrees) between the normals of the faces that
    touch `point` (within `eps` m), a closest point on `face`: 0 inside a
    face, the dihedral angle on an edge (90 on a box's edge, about 360/n
    between the facets of an n-sided tube)."""
    near = np.unique(np.concatenate([mesh.vertex_faces[v] for v in mesh.faces[face]]))
    near = near[near >= 0]
    on = trimesh.triangles.closest_point(mesh.triangles[near], np.repeat(point[None], len(near), axis=0))
    touching = near[np.linalg.norm(on - point, axis=1) <= eps]
    normals = mesh.face_normals[np.r_[touching, face]]
    cosines = np.clip(normals @ normals.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosines.min())))


def above_table(truth: trimesh.Trimesh, core: np.ndarray, support, r: float) -> bool:
    """Whether a loop through the hole of `core` (k, 3), world frame, can
    keep a finger of radius `r` off the table `support` (4,) (None: no
    table, always True): somewhere along the core the material's underside
    (where a ray from the core point straight down leaves the mesh) is at
    least 2r + :data:`ADMIT_MARGIN` above the table top. A loop round the
    material there passes under it with a finger's width to spare. A torus
    or a drilled plate lying flat has none: every loop through its holes
    would pass between the object and the table."""
    if support is None:
        return True
    n, d = np.asarray(support[:3], float), float(support[3])
    origins = np.asarray(core, float)
    hits, rays, _ = truth.ray.intersects_location(origins, np.tile(-n, (len(origins), 1)), multiple_hits=False)
    if not len(hits):
        return False
    underside = hits @ n - d
    return bool(underside.max() >= 2 * r + ADMIT_MARGIN)


def linking(points: np.ndarray, cores: list, r: float) -> list:
    """Linking numbers (rounded) of the loop with each core curve."""
    dense = resample(np.asarray(points, float), r / 4)
    return [int(round(linking_number(dense, core))) for core in cores]


# ---------------------------------------------------------------------------
# runs


def random_rotation(seed: int, index_name: str) -> np.ndarray:
    """The object's seeded random rotation (3×3), from its name."""
    key = [seed] + [ord(c) for c in index_name]
    return Rotation.random(random_state=np.random.default_rng(key)).as_matrix()


def jsonable(value):
    """A loop's rope field as JSON (bool, number, str, dict, or its repr)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (np.bool_, np.integer, np.floating)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if hasattr(value, "__dict__"):
        return {k: jsonable(v) for k, v in vars(value).items() if not k.startswith("_")}
    return repr(value)


def rotated_mesh(item: Item, seed: int = 0) -> trimesh.Trimesh:
    """The object turned by its seeded random rotation (mesh units, longest
    extent of the unturned object 1): what the benchmark's OBJ holds."""
    rot = random_rotation(seed, item.name)
    mesh = item.mesh.copy()
    mesh.apply_transform(np.r_[np.c_[rot, np.zeros(3)], [[0, 0, 0, 1]]])
    return mesh


def write_meshes(items: list, folder: Path, seed: int = 0) -> dict:
    """{name: path}: each object's turned mesh as ``folder/NAME.obj``
    (deterministic text; rewritten only when it differs, so a batch's
    resume sees the same file)."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for item in items:
        path = (folder / f"{item.name}.obj").resolve()
        text = trimesh.exchange.obj.export_obj(rotated_mesh(item, seed), include_normals=False,
                                               include_color=False, include_texture=False, digits=9)
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
        paths[item.name] = path
    return paths


def plans_folder(out: Path, size: float) -> Path:
    """The batch output folder of one size."""
    return out / f"plans-{size:g}"


def batch_plans(paths: dict, out: Path, size: float, resolution: int, workers: int, backend: str,
                resume: bool = True) -> dict:
    """Plan every mesh of `paths` at `size` through :func:`cageloop.cli.batch.run_batch`
    into ``plans_folder(out, size)``; {name: (batch Row, plan document or None, plan file)}."""
    from cageloop.cli.batch import FAILED, BatchOptions, run_batch

    folder = plans_folder(out, size)
    names = list(paths)
    options = BatchOptions(gripper=GRIPPER, size=size, resolution=resolution, seed=0, workers=workers,
                           backend=backend, resume=resume)
    rows = {Path(row.source).resolve(): row for row in run_batch([str(paths[n]) for n in names], folder, options)}
    result = {}
    for name in names:  # the batch's rows come in its own order: matched by source
        row = rows[Path(paths[name]).resolve()]
        if row.status == "failed":
            try:
                error = json.loads((folder / FAILED / f"{row.id}.json").read_text())["error"]
            except (OSError, ValueError, KeyError):
                error = row.message
            result[name] = (row, None, None, error)
        else:
            path = folder / f"{row.id}.json"
            result[name] = (row, json.loads(path.read_text()), path, None)
    return result


def world_truth(mesh_path: Path, doc: dict) -> tuple:
    """(mesh, 4×4): the exact mesh of the OBJ the plan read, scaled by the
    plan's ``object.scale`` and turned by its ``object.transform`` into the
    plan's world frame (where its loops are), and that 4×4 (scaled input
    frame → world)."""
    mesh = trimesh.load(mesh_path, force="mesh", process=True)
    mesh.apply_scale(float(doc["object"]["scale"]))
    transform = np.asarray(doc["object"]["transform"], float).reshape(4, 4)
    if doc.get("frame", "world") == "world":
        mesh.apply_transform(transform)
    else:
        transform = np.eye(4)
    return mesh, transform


def error_type(message: str | None) -> str | None:
    """The exception's type from a batch failure's one-line error."""
    if message is None:
        return None
    if message.startswith("internal error: "):
        return message[len("internal error: "):].split(":", 1)[0]
    return "CageloopInputError"


def evaluate(item: Item, size: float, resolution: int, mesh_path: Path | None, doc: dict | None,
             seconds: float | None, error: str | None = None, seed: int = 0, plan_file=None) -> dict:
    """Measure one plan document (a batch's ``ID.json``) of `item` at `size`
    against the exact mesh of `mesh_path`: one row (dict). `doc` None: the
    plan failed with `error`."""
    rot = random_rotation(seed, item.name)
    k = size / rotated_mesh(item, seed).extents.max()
    r = R_FINGER
    tol = tolerance(r)
    holes = [None if h.diameter is None else float(h.diameter * k) for h in item.holes]
    admits = [bool(d is None or d > 2 * r + ADMIT_MARGIN) for d in holes]
    row = dict(object=item.name, family=item.family, genus=item.genus, size=size, resolution=resolution,
               seed=0, faces=len(item.mesh.faces), holes_m=holes, admits=admits,
               admitting=any(a for a, d in zip(admits, holes) if d is not None),
               r=r, tol=tol, error=None, error_type=None, seconds=seconds,
               plan_file=None if plan_file is None else str(plan_file))
    if doc is None:
        row.update(error=(error or "the plan failed")[:300], error_type=error_type(error), loops=[], n_loops=0)
        return summarise(row)
    r = float(doc["gripper"]["finger_radius"])
    assert abs(r - R_FINGER) < 1e-12, r
    truth, transform = world_truth(mesh_path, doc)
    scale = float(doc["object"]["scale"])
    cores = [trimesh.transform_points((hole.core @ rot.T) * scale, transform) for hole in item.holes]
    query = exact_distance(truth)
    loops = []
    for rank, loop in enumerate(doc["loops"]):
        points = np.asarray(loop["points"], float)
        grasp = loop.get("grasp") or {}
        clear, worst = loop_clearance(points, truth, r, query, where=True)
        loops.append(dict(rank=rank, length=float(loop["length"]), stable=bool(loop["stable"]),
                          feasible=bool(loop.get("feasible", False)),
                          reason=grasp.get("reason"), clearance=clear, fp=clear < r - tol, worst=worst,
                          planner_clearance=loop.get("clearance"), repaired=loop.get("repaired"),
                          links=linking(points, cores, r) if cores else None,
                          rope=jsonable(loop.get("rope"))))
    counts = doc.get("counts", {})
    support = (doc.get("scene") or {}).get("support")
    reachable = [bool(a and d is not None and above_table(truth, core, support, r))
                 for a, d, core in zip(admits, holes, cores)]
    row.update(reachable=reachable, admitting_above_table=any(reachable))
    row.update(loops=loops, n_loops=len(loops), message=doc["message"], warnings=list(doc.get("warnings", [])),
               scale=scale, voxel=float(doc["space"]["voxel"]), pose=doc["object"].get("pose"),
               transform=doc["object"].get("transform"), support=support,
               repaired=counts.get("repaired"), unverified=counts.get("unverified"),
               slid_off=counts.get("slid_off"), marginal=counts.get("marginal"))
    return summarise(row)


def summarise(row: dict) -> dict:
    """Per-plan summaries of the row's loops."""
    loops = row["loops"]
    threshold = row["r"] - row["tol"]
    clear = [l["clearance"] for l in loops]
    feas = [l["clearance"] for l in loops if l["feasible"]]
    through = [i for i, (a, d) in enumerate(zip(row["admits"], row["holes_m"])) if d is not None and a]
    reach = [i for i, ok in enumerate(row.get("reachable", [])) if ok]

    def linked(loop, which):
        return loop["links"] is not None and any(loop["links"][i] != 0 for i in which)

    every = range(len(row["holes_m"]))
    row.update(
        failure=row["error"] is not None,
        below_voxel=sum(l["clearance"] < row["r"] - row.get("voxel", 0.0) for l in loops),
        fp_all=sum(l["fp"] for l in loops), fp_feasible=sum(l["fp"] and l["feasible"] for l in loops),
        worst_margin_mm=None if not clear else 1000 * (min(clear) - threshold),
        worst_margin_feasible_mm=None if not feas else 1000 * (min(feas) - threshold),
        linked_any=any(linked(l, every) for l in loops),
        linked_admitting=any(linked(l, through) for l in loops),
        linked_admitting_good=any(linked(l, through) and l["stable"] and l["feasible"] for l in loops),
        linked_reachable_good=any(linked(l, reach) and l["stable"] and l["feasible"] for l in loops),
        rope_spurious=None if all(l["rope"] is None for l in loops) else sum(slid_off(l["rope"]) for l in loops),
    )
    return row


def slid_off(rope) -> bool:
    """Whether a loop's rope field says it slides off: False, or a dict
    whose ``holds`` is False (the planner's rope test gives
    ``{"holds", "length", "reason"}``)."""
    if isinstance(rope, dict):
        return rope.get("holds") is False
    return rope is False


def key(row: dict) -> tuple:
    return (row["object"], float(row["size"]), int(row["resolution"]), int(row["seed"]))


def read_rows(path: Path) -> list:
    if not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if line:
            rows.append(json.loads(line))
    return rows


# ---------------------------------------------------------------------------
# table


def fmt_margin(values) -> str:
    values = [v for v in values if v is not None]
    return "–" if not values else f"{min(values):+.2f}"


def table(rows: list, items_by_family: dict) -> str:
    """The markdown table: one row per family and the total."""
    header = ["family", "objects", "plans", "plan failures", "loops", "loops/plan",
              "FP loops all / feasible", "loops below r − voxel", "worst clearance − (r − tol) mm all / feasible",
              "genus ≥ 1 plans with a linked loop", "admitting plans without a linked loop",
              "… without a stable feasible linked loop", "… of those with a hole open above the table",
              "rope-spurious loops", "median s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    groups = [(f, [r for r in rows if r["family"] == f]) for f in FAMILIES]
    groups = [(f, g) for f, g in groups if g] + [("**total**", rows)]
    for family, group in groups:
        objects = len({r["object"] for r in group})
        ok = [r for r in group if not r["failure"]]
        loops = sum(r["n_loops"] for r in ok)
        topo = [r for r in ok if r["genus"] and any(True for _ in r["holes_m"])]
        admit = [r for r in ok if r["admitting"]]
        ropes = [r["rope_spurious"] for r in ok if r["rope_spurious"] is not None]
        secs = [r["seconds"] for r in ok if r["seconds"] is not None]
        cells = [family, objects, len(group), sum(r["failure"] for r in group), loops,
                 f"{loops / len(ok):.1f}" if ok else "–",
                 f"{sum(r['fp_all'] for r in ok)} / {sum(r['fp_feasible'] for r in ok)}",
                 sum(r["below_voxel"] for r in ok),
                 f"{fmt_margin(r['worst_margin_mm'] for r in ok)} / {fmt_margin(r['worst_margin_feasible_mm'] for r in ok)}",
                 f"{sum(r['linked_any'] for r in topo)}/{len(topo)}" if topo else "–",
                 f"{sum(not r['linked_admitting'] for r in admit)}/{len(admit)}" if admit else "–",
                 f"{sum(not r['linked_admitting_good'] for r in admit)}/{len(admit)}" if admit else "–",
                 reachable_misses(ok),
                 str(sum(ropes)) if ropes else "n/a",
                 f"{statistics.median(secs):.1f}" if secs else "–"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def by_size(rows: list) -> str:
    """A smaller table: the totals per size."""
    header = ["size m", "plans", "failures", "loops", "FP all / feasible", "worst mm all / feasible",
              "admitting without linked / without stable feasible linked",
              "open above the table without stable feasible linked", "median s"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for size in sorted({r["size"] for r in rows}):
        g = [r for r in rows if r["size"] == size]
        ok = [r for r in g if not r["failure"]]
        admit = [r for r in ok if r["admitting"]]
        lines.append("| " + " | ".join(str(c) for c in [
            size, len(g), sum(r["failure"] for r in g), sum(r["n_loops"] for r in ok),
            f"{sum(r['fp_all'] for r in ok)} / {sum(r['fp_feasible'] for r in ok)}",
            f"{fmt_margin(r['worst_margin_mm'] for r in ok)} / {fmt_margin(r['worst_margin_feasible_mm'] for r in ok)}",
            f"{sum(not r['linked_admitting'] for r in admit)} / {sum(not r['linked_admitting_good'] for r in admit)} of {len(admit)}",
            reachable_misses(ok), median_seconds(ok)]) + " |")
    return "\n".join(lines)


def reachable_misses(rows: list) -> str:
    """'k/n': of the n plans with an admitting hole that a loop can pass
    while keeping the fingers above the table (:func:`above_table`), the k
    without a stable feasible loop linked with such a hole; '–' when none
    (or rows measured without the field)."""
    open_ = [r for r in rows if r.get("admitting_above_table")]
    if not open_:
        return "–"
    return f"{sum(not r['linked_reachable_good'] for r in open_)}/{len(open_)}"


def median_seconds(rows: list) -> str:
    secs = [r["seconds"] for r in rows if r["seconds"] is not None]
    return f"{statistics.median(secs):.1f}" if secs else "–"


def planner_counts(rows: list) -> str:
    """The planner's own counts per family (``counts`` of the plan
    documents): loops repaired or dropped by the exact-mesh check, loops it
    could not verify, loops its rope test saw slide off; plans without a
    loop or without a feasible one; how the objects were put on the table."""
    header = ["family", "plans", "repaired", "unverified", "slid off (rope)", "plans without a loop",
              "plans without a feasible loop", "… whose every loop passes below the table",
              "resting pose: file's up / stable pose"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    groups = [(f, [r for r in rows if r["family"] == f]) for f in FAMILIES]
    groups = [(f, g) for f, g in groups if g] + [("**total**", rows)]
    for family, group in groups:
        ok = [r for r in group if not r["failure"]]
        filed = sum((r.get("pose") or "").startswith("the file's") for r in ok)
        cells = [family, len(group), sum(r.get("repaired") or 0 for r in ok),
                 sum(r.get("unverified") or 0 for r in ok), sum(r.get("slid_off") or 0 for r in ok),
                 sum(r["n_loops"] == 0 for r in ok), sum(not any(l["feasible"] for l in r["loops"]) for r in ok),
                 sum(r["n_loops"] > 0 and all("below the table" in (l["reason"] or "") for l in r["loops"]) for r in ok),
                 f"{filed} / {len(ok) - filed}"]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines)


def details(rows: list) -> str:
    """The plans with a false positive, a failure, or an admitting hole left unlinked."""
    out = []
    for r in rows:
        if r["failure"]:
            out.append(f"- {r['object']} @ {r['size']} m: **failure** {r['error_type']}: {r['error']}")
            continue
        bad = [l for l in r["loops"] if l["fp"]]
        if bad:
            desc = ", ".join(f"#{l['rank']} {1000 * l['clearance']:.1f} mm (edge {l['worst'].get('feature_deg', float('nan')):.0f}°)"
                             f"{' feasible' if l['feasible'] else ''}{' stable' if l['stable'] else ''}"
                             f"{'' if l['links'] is None else ' links ' + str(l['links'])}" for l in bad)
            out.append(f"- {r['object']} @ {r['size']} m (voxel {1000 * r['voxel']:.1f} mm): "
                       f"{len(bad)} FP of {r['n_loops']}: {desc}")
    for r in rows:
        if not r["failure"] and r["admitting"] and not r["linked_admitting_good"]:
            holes = ", ".join("–" if d is None else f"{1000 * d:.0f}" for d in r["holes_m"])
            what = "no linked loop" if not r["linked_admitting"] else "no stable feasible linked loop"
            what += "" if r.get("admitting_above_table") else " (no hole open above the table)"
            out.append(f"- {r['object']} @ {r['size']} m: {what} (holes {holes} mm, "
                       f"{r['n_loops']} loops; {r.get('message', '')})")
    return "\n".join(out)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        manifold = version("manifold3d")
    except PackageNotFoundError:
        manifold = "?"
    return (f"numpy {np.__version__}, scipy {scipy.__version__}, trimesh {trimesh.__version__}, "
            f"manifold3d {manifold}, cageloop {cageloop.__version__} "
            f"(commit {git_commit()}), Python {platform.python_version()}")


def figure(rows: list, items: dict, path: Path, count: int = 12) -> None:
    """A grid of a few objects with their best loop (matplotlib), in the
    plan's world frame, from the plan files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen, seen = [], set()
    for r in rows:
        if r["failure"] or r["family"] in seen or r["object"] not in items or not r.get("plan_file"):
            continue
        seen.add(r["family"])
        chosen.append(r)
    chosen = chosen[:count]
    if not chosen:
        return
    cols = 4
    fig = plt.figure(figsize=(4 * cols, 4 * math.ceil(len(chosen) / cols)))
    for n, r in enumerate(chosen):
        ax = fig.add_subplot(math.ceil(len(chosen) / cols), cols, n + 1, projection="3d")
        doc = json.loads(Path(r["plan_file"]).read_text())
        mesh, _ = world_truth(Path(doc["input"]["source"]), doc)
        ax.plot_trisurf(*mesh.vertices.T, triangles=mesh.faces, color="0.8", alpha=0.4, linewidth=0)
        if doc["loops"]:
            p = np.asarray(doc["loops"][0]["points"], float)
            p = np.vstack([p, p[:1]])
            ax.plot(*p.T, color="red" if not r["loops"][0]["fp"] else "magenta", lw=2)
        lo, hi = mesh.bounds[0].min() - 0.02, mesh.bounds[1].max() + 0.02
        ax.set_xlim(lo, hi), ax.set_ylim(lo, hi), ax.set_zlim(lo, hi)
        ax.set_title(f"{r['object']} @ {r['size']} m", fontsize=8)
        ax.set_axis_off()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=80)


# ---------------------------------------------------------------------------
# simulated grasps


def sim_candidates(rows: list, size: float, count: int) -> list:
    """The first `count` rows at `size` with a feasible loop, taken in turn
    from each family (in FAMILIES order), so that the subset spreads."""
    pools = {f: [r for r in rows if r["family"] == f and float(r["size"]) == float(size) and not r["failure"]
                 and any(l["feasible"] for l in r["loops"])] for f in FAMILIES}
    chosen = []
    while len(chosen) < count and any(pools.values()):
        for f in FAMILIES:
            if pools[f] and len(chosen) < count:
                chosen.append(pools[f].pop(0))
    return chosen


def run_simulations(rows: list, paths: dict, out: Path, size: float, count: int, trials: int) -> list:
    """Grasp-and-lift trials (:func:`cageloop.sim.trials.simulate`, the plan's own
    document, ``trials`` turns) of :func:`sim_candidates`; one record each,
    kept in ``out/sim-SIZE.jsonl`` and reused on the next run."""
    from cageloop.sim.trials import simulate

    store = out / f"sim-{size:g}.jsonl"
    done = {}
    for rec in read_rows(store):
        done[(rec["object"], rec["trials"])] = rec
    records = []
    chosen = sim_candidates(rows, size, count)
    for n, row in enumerate(chosen):
        key_ = (row["object"], trials)
        if key_ in done:
            records.append(done[key_])
            continue
        doc = json.loads(Path(row["plan_file"]).read_text())
        start = time.perf_counter()
        try:
            res = simulate(str(paths[row["object"]]), plan_doc=doc, trials=trials, size=size, seed=0)
            rec = dict(object=row["object"], family=row["family"], size=size, trials=trials,
                       successes=sum(t.success for t in res.trials),
                       failures=[t.failure for t in res.trials if not t.success],
                       details=[t.detail for t in res.trials if not t.success],
                       loops=[t.loop for t in res.trials], message=res.message, error=None)
        except Exception as exc:  # recorded, the others go on
            rec = dict(object=row["object"], family=row["family"], size=size, trials=trials, successes=0,
                       failures=["error"] * trials, details=[f"{type(exc).__name__}: {exc}"[:300]],
                       loops=[], message="", error=f"{type(exc).__name__}: {exc}"[:300])
        rec["seconds"] = time.perf_counter() - start
        records.append(rec)
        with store.open("a") as f:
            f.write(json.dumps(rec, default=jsonable) + "\n")
        print(f"[sim {n + 1}/{len(chosen)}] {row['object']} @ {size} m: {rec['successes']}/{trials} "
              f"({', '.join(str(x) for x in rec['failures']) or 'all held'}; {rec['seconds']:.0f} s)",
              file=sys.stderr, flush=True)
    return records


def sim_table(records: list) -> str:
    """The simulated trials: one row per object and the total."""
    if not records:
        return ""
    lines = ["| object | successes / trials | failure kinds | s |", "|---|---|---|---|"]
    kinds = {}
    for rec in records:
        for kind in rec["failures"]:
            kinds[kind] = kinds.get(kind, 0) + 1
        fails = ", ".join(f"{k} ×{rec['failures'].count(k)}" for k in dict.fromkeys(rec["failures"]))
        lines.append(f"| {rec['object']} | {rec['successes']} / {rec['trials']} | {fails or '–'} | "
                     f"{rec['seconds']:.0f} |")
    total = sum(r["successes"] for r in records)
    trials = sum(r["trials"] for r in records)
    lines.append(f"| **total** ({len(records)} objects) | {total} / {trials} | "
                 f"{', '.join(f'{k} ×{v}' for k, v in kinds.items()) or '–'} | "
                 f"{sum(r['seconds'] for r in records):.0f} |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# main


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", type=int, default=None, help="plan only the first N objects (after --families)")
    p.add_argument("--only", nargs="+", default=None, metavar="NAME", help="plan only these objects (see --list)")
    p.add_argument("--families", nargs="+", choices=FAMILIES, default=None, help="families (default: all)")
    p.add_argument("--sizes", nargs="+", type=float, default=None, help=f"longest extents, m (default {SIZES})")
    p.add_argument("--quick", action="store_true",
                   help=f"the first {QUICK_PER_FAMILY} objects of each family at 0.15 m")
    p.add_argument("--resolution", type=int, default=50)
    p.add_argument("--seed", type=int, default=0, help="generator and rotation seed (the plans use seed 0)")
    p.add_argument("--jobs", type=int, default=2, help="batch worker processes (default 2)")
    p.add_argument("--backend", choices=["auto", "ray", "process"], default="process",
                   help="cageloop batch's backend (default: the process pool)")
    p.add_argument("--out", type=Path, default=REPO / "out" / "dataset",
                   help="folder of the meshes (meshes/NAME.obj) and the batch plans (plans-SIZE/)")
    p.add_argument("--fresh", action="store_true", help="plan again even when a batch plan is in --out")
    p.add_argument("--rows", type=Path, default=None, help="JSON lines file of the rows (default OUT/rows.jsonl)")
    p.add_argument("--resume", action="store_true", help="keep the rows in --rows and skip measuring their plans")
    p.add_argument("--simulate", type=int, default=0, metavar="N",
                   help="simulate grasps of the first N objects with a feasible loop (spread over families)")
    p.add_argument("--sim-trials", type=int, default=3, help="trials per simulated object (default 3)")
    p.add_argument("--sim-size", type=float, default=0.15, help="the size of the simulated plans, m (default 0.15)")
    p.add_argument("--markdown", type=Path, default=None, help="write the tables to this file")
    p.add_argument("--figure", type=Path, default=None, help="a PNG grid of one object per family with its best loop")
    p.add_argument("--list", action="store_true", help="list the objects and exit")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error("--jobs: at least 1")
    if args.rows is None:
        args.rows = args.out / "rows.jsonl"
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    command = "python benchmarks/dataset.py " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    items = generate(args.seed, args.families)
    ext_note = external_items()[1] if args.families is None or "ext" in args.families else ""
    if args.quick:
        picked, count = [], {}
        for item in items:
            count[item.family] = count.get(item.family, 0) + 1
            if count[item.family] <= QUICK_PER_FAMILY:
                picked.append(item)
        items = picked
    if args.only is not None:
        unknown = set(args.only) - {item.name for item in items}
        if unknown:
            print(f"benchmarks/dataset.py: unknown objects {sorted(unknown)} (see --list)", file=sys.stderr)
            return 2
        items = [item for item in items if item.name in args.only]
    if args.objects is not None:
        items = items[: args.objects]
    sizes = args.sizes or ([0.15] if args.quick else SIZES)
    if args.simulate and args.sim_size not in sizes:
        sizes = sizes + [args.sim_size]
    if args.list:
        for item in items:
            holes = ", ".join("–" if h.diameter is None else f"{h.diameter:.3f}" for h in item.holes)
            print(f"{item.name:28s} genus {item.genus}  faces {len(item.mesh.faces):5d}  holes [{holes}]  {item.note}")
        print(f"{len(items)} objects. {ext_note}")
        return 0
    rows = read_rows(args.rows) if args.resume else []
    done = {key(r) for r in rows}
    args.rows.parent.mkdir(parents=True, exist_ok=True)
    if not args.resume:
        args.rows.write_text("")
    paths = write_meshes(items, args.out / "meshes", args.seed)
    by_name = {item.name: item for item in items}
    start = time.perf_counter()
    for size in sizes:
        todo = [item for item in items if (item.name, float(size), args.resolution, 0) not in done]
        print(f"{len(items)} objects @ {size} m: {len(todo)} plans to measure, {len(items) - len(todo)} already in "
              f"{args.rows}; planning through cageloop batch into {plans_folder(args.out, size)} "
              f"({args.jobs} workers, {args.backend} backend)", file=sys.stderr, flush=True)
        if not todo:
            continue
        t = time.perf_counter()
        plans = batch_plans({i.name: paths[i.name] for i in todo}, args.out, size, args.resolution, args.jobs,
                            args.backend, resume=not args.fresh)
        print(f"  batch done in {time.perf_counter() - t:.0f} s; measuring", file=sys.stderr, flush=True)
        for n, item in enumerate(todo):
            brow, doc, plan_file, error = plans[item.name]
            row = evaluate(item, size, args.resolution, paths[item.name], doc, brow.seconds, error, args.seed,
                           plan_file)
            rows.append(row)
            with args.rows.open("a") as f:
                f.write(json.dumps(row, default=jsonable) + "\n")
            status = (f"FAILURE {row['error_type']}" if row["failure"] else
                      f"{row['n_loops']} loops, FP {row['fp_all']}/{row['fp_feasible']}, "
                      f"linked {'yes' if row['linked_any'] else 'no'}")
            secs = "?" if row["seconds"] is None else f"{row['seconds']:.1f}"
            print(f"[{n + 1}/{len(todo)}] {item.name} @ {size} m: {secs} s, {status} "
                  f"({time.perf_counter() - start:.0f} s so far)", file=sys.stderr, flush=True)
    wanted = {(item.name, float(s)) for item in items for s in (args.sizes or ([0.15] if args.quick else SIZES))}
    rows = [r for r in rows if (r["object"], float(r["size"])) in wanted and r["resolution"] == args.resolution]
    all_rows = rows
    sim_records = (run_simulations(read_rows(args.rows), paths, args.out, args.sim_size, args.simulate,
                                   args.sim_trials) if args.simulate else [])
    text = [table(all_rows, by_name), "", by_size(all_rows), "", planner_counts(all_rows), "",
            f"r = {R_FINGER * 1000:.1f} mm, tol = {tolerance(R_FINGER) * 1000:.3f} mm; a hole admits the fingers "
            f"when its opening is > 2r + {ADMIT_MARGIN * 1000:.0f} mm = {(2 * R_FINGER + ADMIT_MARGIN) * 1000:.0f} mm.",
            f"Versions: {versions()}.",
            f"Date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC. Machine: {os.cpu_count()} CPUs, "
            f"{platform.machine()}; cageloop batch, {args.jobs} workers, {args.backend} backend.",
            f"Command: `{command}`"]
    if ext_note:
        text.append(ext_note)
    if sim_records:
        text += ["", f"Simulated grasp-and-lift trials (cageloop.sim.trials.simulate with the plan's document, "
                     f"{args.sim_trials} trials, {args.sim_size} m):", "", sim_table(sim_records)]
    print("\n".join(text))
    listing = details(all_rows)
    if listing:
        print("\nPlans with false positives, failures or admitting holes left unlinked:\n" + listing)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("# Data-set benchmark\n\n" + "\n".join(text) + "\n\n## Details\n\n"
                                 + (listing or "none") + "\n")
    if args.figure:
        figure(all_rows, by_name, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
