"""Generated test and default objects.

The project ships only shapes it generates itself. Every function here returns
a new watertight ``trimesh.Trimesh`` in metres, centred at the origin, with
outward face normals:

vertices : (n, 3) float, metres
faces : (m, 3) int, counter-clockwise seen from outside

Curved surfaces are faceted finely enough that no point of the mesh is farther
than ``tolerance`` (default 0.05 mm, well below 0.2 mm) from the exact surface.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from ..core.errors import CageloopInputError

#: Default faceting tolerance, metres: largest distance mesh -> exact surface.
FACETING_TOLERANCE = 5e-5


def _sections(radius: float, tolerance: float, minimum: int = 8) -> int:
    """Segments per turn so a circle of ``radius`` (m) sags at most ``tolerance`` (m)."""
    if tolerance >= radius:
        return minimum
    return max(minimum, math.ceil(math.pi / math.acos(1.0 - tolerance / radius)))


def _require_positive(**values: float) -> None:
    """Raise CageloopInputError unless every value is a finite number > 0."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise CageloopInputError(f"invalid {name} {value!r}: expected a positive length in metres")


def torus(core_radius: float = 0.05, tube_radius: float = 0.02, sections=None,
          tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Torus around the z-axis (core circle in the xy-plane), centred at the origin.

    Parameters
    ----------
    core_radius : float, metres
        Radius R of the core circle (centre of the torus to centre of the tube).
    tube_radius : float, metres
        Radius a of the tube; must be below ``core_radius`` (the hole is R - a wide).
    sections : None, int or (int, int)
        Segments around the core circle and around the tube. None chooses them
        so the faceting error stays below ``tolerance``; one int sets both.
    tolerance : float, metres
        Largest sag of each circle when ``sections`` is None.

    Exact volume 2 pi^2 R a^2; the faceted mesh (vertices on the exact surface)
    is slightly smaller.
    """
    _require_positive(core_radius=core_radius, tube_radius=tube_radius, tolerance=tolerance)
    if tube_radius >= core_radius:
        raise CageloopInputError(
            f"invalid torus: tube radius {tube_radius} must be below core radius {core_radius}")
    if sections is None:
        # half the budget each: the two sags add up at the middle of a quad
        major = _sections(core_radius + tube_radius, tolerance / 2)
        minor = _sections(tube_radius, tolerance / 2)
    else:
        major, minor = (sections, sections) if np.isscalar(sections) else sections
    return trimesh.creation.torus(major_radius=core_radius, minor_radius=tube_radius,
                                  major_sections=int(major), minor_sections=int(minor))


def sphere(radius: float = 0.05, tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Icosphere of ``radius`` (m) centred at the origin.

    The subdivision level is the smallest whose faceting error (radius minus
    the smallest distance from the centre to a face plane) is below
    ``tolerance`` (m). Exact volume 4/3 pi radius^3; the mesh is slightly smaller.
    """
    _require_positive(radius=radius, tolerance=tolerance)
    for subdivisions in range(1, 9):
        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
        plane_distance = np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles[:, 0])
        if radius - plane_distance.min() < tolerance:
            break
    return mesh


def _cylinder(radius: float, z0: float, z1: float, tolerance: float) -> trimesh.Trimesh:
    """Closed cylinder around the z-axis from height z0 to z1 (m)."""
    return trimesh.creation.cylinder(radius=radius, segment=[[0, 0, z0], [0, 0, z1]],
                                     sections=_sections(radius, tolerance))


def _handle(radius: float, height: float, handle: tuple[float, float],
            tolerance: float) -> trimesh.Trimesh:
    """Torus ring in the xz-plane centred at (x, 0, 0) just outside the cup wall.

    The ring's centre sits a third of its core radius outside the wall, so the
    ring cuts into the wall above and below while the hole between ring and
    wall spans ``handle_core - handle_tube + handle_core / 3`` across.
    """
    core, tube = handle
    _require_positive(handle_core_radius=core, handle_tube_radius=tube)
    if tube >= core / 2 or core + tube >= height / 2:
        raise CageloopInputError(
            f"invalid mug handle {handle!r}: need tube < core / 2 and core + tube < height / 2")
    ring = torus(core, tube, tolerance=tolerance)
    ring.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    ring.apply_translation([radius + core / 3, 0, 0])
    return ring


def mug(height: float = 0.10, radius: float = 0.04, wall: float = 0.006,
        handle: tuple[float, float] | None = (0.03, 0.007),
        tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Upright cup with a side handle, built with manifold3d booleans.

    Placement: the cup's axis is the z-axis and its mid-height is at z = 0, so
    the base is at z = -height/2 and the open rim at z = +height/2; the handle
    sticks out along +x in the xz-plane (y = 0).

    Parameters
    ----------
    height : float, metres
        Outer height of the cup, base included.
    radius : float, metres
        Outer radius of the cup.
    wall : float, metres
        Thickness of the side wall and of the closed bottom.
    handle : (float, float) or None
        (core radius, tube radius) in metres of the torus ring that forms the
        handle; its part inside the cup is cut away. The hole between handle
        and wall is ``core - tube + core / 3`` wide along x (0.033 m by
        default: room for a finger). None gives a cup without a handle.
    tolerance : float, metres
        Faceting tolerance of the curved surfaces.

    Returns a single watertight body: genus 1 with a handle, genus 0 without.
    """
    _require_positive(height=height, radius=radius, wall=wall)
    if wall >= radius or wall >= height:
        raise CageloopInputError(
            f"invalid mug: wall {wall} must be below radius {radius} and height {height}")
    solid = _cylinder(radius, -height / 2, height / 2, tolerance)
    if handle is not None:
        solid = trimesh.boolean.union([solid, _handle(radius, height, handle, tolerance)],
                                      engine="manifold")
    cavity = _cylinder(radius - wall, -height / 2 + wall, height, tolerance)
    return trimesh.boolean.difference([solid, cavity], engine="manifold")


#: Bundled objects by name: each a function returning a new mesh.
DEFAULT_OBJECTS = {"torus": torus, "sphere": sphere, "mug": mug}


def default_object(name: str) -> trimesh.Trimesh:
    """The bundled object ``name`` (see DEFAULT_OBJECTS) with default parameters."""
    try:
        make = DEFAULT_OBJECTS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(DEFAULT_OBJECTS))
        raise CageloopInputError(f"unknown object {name!r}: known objects are {known}") from None
    return make()


# ---------------------------------------------------------------- household
# shapes of the grasp-success experiment (paper Table I; cageloop.sim.trials).
# Each is one watertight body in metres, standing on its lowest point with
# z up, built with manifold3d booleans.


def _rod(a, b, radius: float, tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Closed cylinder of `radius` from point a to point b."""
    return trimesh.creation.cylinder(radius=radius, segment=[list(a), list(b)],
                                     sections=_sections(radius, tolerance))


def _union(parts) -> trimesh.Trimesh:
    return trimesh.boolean.union(list(parts), engine="manifold")


def _arch(core: float, tube: float, centre, tolerance: float) -> trimesh.Trimesh:
    """Upper half of a torus ring in the xz-plane about `centre` (its feet
    run down a tube radius below the centre, to sink into what is under)."""
    ring = torus(core, tube, tolerance=tolerance)
    ring.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    keep = trimesh.creation.box([2 * (core + tube) + 0.01, 2 * tube + 0.01, core + 2 * tube])
    keep.apply_translation([0, 0, (core + 2 * tube) / 2 - tube])
    half = trimesh.boolean.intersection([ring, keep], engine="manifold")
    half.apply_translation(centre)
    return half


def kettle(radius: float = 0.085, height: float = 0.12, handle=(0.055, 0.011), spout: bool = True,
           tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Kettle with a top handle: a cylindrical body (``radius``, ``height``,
    base at z = 0), a narrower lid, and an arch (half torus ring of
    (core, tube) radii, in the xz-plane) over the lid; a spout along −x.

    The body is too wide to be wrapped (its loop is longer than the
    BH8-282's 4h), so a hand must take it by the arch: the hole under the
    arch is ``core − tube`` (44 mm) high. Genus 1."""
    _require_positive(radius=radius, height=height)
    core, tube = handle
    _require_positive(handle_core_radius=core, handle_tube_radius=tube)
    lid_r, lid_h = 0.8 * radius, 0.15 * height
    parts = [_cylinder(radius, 0.0, height, tolerance), _cylinder(lid_r, height - 0.01, height + lid_h, tolerance)]
    top = height + lid_h
    if core + tube >= lid_r:
        raise CageloopInputError(f"invalid kettle handle {handle!r}: the arch must stand on the lid (core + tube < {lid_r:.3f})")
    parts.append(_arch(core, tube, [0.0, 0.0, top - 0.004], tolerance))
    if spout:
        parts.append(_rod([-0.6 * radius, 0, 0.35 * height], [-radius - 0.05, 0, 0.85 * height], 0.012, tolerance))
    return _union(parts)


def thermos(radius: float = 0.045, height: float = 0.30, tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Tall thermos flask: a cylinder (``radius``, base at z = 0) with a
    shoulder and a narrower cup-cap on top. Genus 0."""
    _require_positive(radius=radius, height=height)
    body = 0.8 * height
    return _union([_cylinder(radius, 0.0, body, tolerance),
                   _cylinder(0.8 * radius, body - 0.005, body + 0.05 * height, tolerance),
                   _cylinder(0.9 * radius, body + 0.05 * height - 0.002, height, tolerance)])


def desk_lamp(height: float = 0.30, base_radius: float = 0.07, rod: float = 0.007, gap: float = 0.05,
              tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Desk lamp: a round base, a lower arm of two parallel upright rods
    (``gap`` apart, centre to centre, joined at the top by an elbow block:
    the hole between them is ``gap − 2·rod`` wide), an upper arm sloping out
    along +x and a conical shade. Genus 1. At a small size the hole is too
    narrow for a finger and a hand must cage both rods together."""
    _require_positive(height=height, base_radius=base_radius, rod=rod, gap=gap)
    base_h = 0.08 * height
    elbow = 0.72 * height
    g = gap / 2
    parts = [_cylinder(base_radius, 0.0, base_h, tolerance),
             _rod([-g, 0, base_h - 0.002], [-g, 0, elbow], rod, tolerance),
             _rod([g, 0, base_h - 0.002], [g, 0, elbow], rod, tolerance)]
    block = trimesh.creation.box([gap + 2 * rod + 0.01, 2 * rod + 0.006, 0.03])
    block.apply_translation([0, 0, elbow + 0.01])
    parts.append(block)
    tip = np.array([0.55 * height, 0.0, 0.92 * height])
    parts.append(_rod([0, 0, elbow + 0.015], tip, rod, tolerance))
    shade = trimesh.creation.cone(radius=0.16 * height, height=0.2 * height,
                                  sections=_sections(0.16 * height, tolerance))
    shade.apply_transform(trimesh.transformations.rotation_matrix(math.pi, [1, 0, 0]))  # apex up
    shade.apply_translation(tip + [0, 0, 0.12 * height])
    cut = trimesh.creation.box([0.5 * height, 0.5 * height, 0.5 * height])
    cut.apply_translation(tip + [0, 0, 0.25 * height + 0.02])  # blunt the apex into a collar
    shade = trimesh.boolean.difference([shade, cut], engine="manifold")
    parts.append(shade)
    parts.append(_rod(tip - [0, 0, 0.01], tip + [0, 0, 0.03], 1.6 * rod, tolerance))
    return _union(parts)


def pliers(length: float = 0.20, thickness: float = 0.014, grip: float = 0.009, spread: float = 0.07,
           tolerance: float = FACETING_TOLERANCE) -> trimesh.Trimesh:
    """Pliers lying flat (in the xy-plane, z up): a head of two jaws along
    +x round a pivot disc, and two handles along −x spreading to ``spread``
    apart at their ends, each a rod of radius ``grip`` closed by a ring
    back to the pivot (two finger holes: genus 2, the "two handles" a hand
    must cage). ``length`` is the overall length."""
    _require_positive(length=length, thickness=thickness, grip=grip, spread=spread)
    t = thickness / 2
    head = 0.3 * length
    pivot = _cylinder(0.022, -t, t, tolerance)
    jaw = trimesh.creation.box([head, 0.028, thickness])
    jaw.apply_translation([head / 2, 0, 0])
    tipcut = trimesh.creation.box([head, 0.04, 2 * thickness])
    tipcut.apply_transform(trimesh.transformations.rotation_matrix(0.25, [0, 0, 1]))
    tipcut.apply_translation([head * 1.05, 0.03, 0])
    jaw = trimesh.boolean.difference([jaw, tipcut], engine="manifold")
    parts = [pivot, jaw]
    end_x = -(length - head)
    for s in (1.0, -1.0):
        a = np.array([-0.015, s * 0.008, 0.0])
        b = np.array([end_x, s * spread / 2, 0.0])
        parts.append(_rod(a, b, grip, tolerance))       # outer handle
        inner_a = np.array([-0.02, s * 0.004, 0.0])
        inner_b = np.array([end_x + 0.01, s * (spread / 2 - 0.03), 0.0])
        parts.append(_rod(inner_a, inner_b, 0.5 * grip, tolerance))  # inner bar: the handle's ring
        parts.append(_rod(b, inner_b, 0.7 * grip, tolerance))
        parts.append(trimesh.creation.icosphere(2, radius=grip).apply_translation(b))
    solid = _union(parts)
    return solid
