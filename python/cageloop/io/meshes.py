"""Triangle-mesh files: read (trimesh), checked, cleaned and scaled.

:func:`load_mesh` takes a mesh file or an in-memory mesh and returns it in
metres, in the input's own frame: scaling is uniform about the origin of
that frame. Point-cloud files are :mod:`cageloop.io.clouds`; the object of
either as the planner's surface samples is
:func:`cageloop.surface.load.load_surface`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..core.errors import CageloopInputError
from .files import check_input_file
from .shapes import DEFAULT_OBJECTS

#: Mesh file types read by load_mesh: extension -> trimesh file type.
MESH_TYPES = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".off": "off",
              ".glb": "glb", ".gltf": "gltf"}


#: Point-cloud-only file types (design.md stage 1), read by load_surface; a
#: PLY is a cloud when its header declares no faces.
CLOUD_TYPES = (".xyz", ".pcd", ".npy")


# relative to the longest extent: vertices closer than _MERGE are merged,
# faces lower than _MERGE dropped, a mesh thinner than _FLAT counts as flat
_MERGE = 1e-8


_FLAT = 1e-9


@dataclass
class LoadedObject:
    """A cleaned, scaled triangle mesh ready for the pipeline.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        vertices : (n, 3) float, metres, in the input's frame after scaling;
        faces : (m, 3) int, wound consistently per connected body, counter-
        clockwise seen from outside (outward normals) on every watertight body.
    scale : float
        Uniform factor applied to the input coordinates (about the origin):
        ``mesh.vertices == input vertices * scale``. 1.0 when no size was given.
    source : str
        The path as given, or ``"<mesh>"`` for an in-memory mesh.
    watertight : bool
        Whether the cleaned mesh is closed and manifold (every edge shared
        by exactly two faces).
    """

    mesh: trimesh.Trimesh
    scale: float
    source: str
    watertight: bool


def load_mesh(source, size: float | None = None) -> LoadedObject:
    """Load, clean and optionally scale a triangle mesh.

    Parameters
    ----------
    source : str, os.PathLike, trimesh.Trimesh or trimesh.Scene
        A mesh file (OBJ, PLY, STL, OFF, GLB, GLTF; a scene is baked and
        concatenated into one mesh) or an in-memory mesh, which is not modified.
    size : float or None, metres
        If given, scale uniformly about the origin so that the longest
        bounding-box extent equals ``size``; None keeps the file's units.

    Raises CageloopInputError (one-line message) for an unreadable file, an
    unsupported type, a mesh without faces, non-finite coordinates,
    degenerate (flat) geometry or an invalid ``size``.
    """
    check_size(size)
    name = "<mesh>" if isinstance(source, (trimesh.Trimesh, trimesh.Scene)) else str(source)
    vertices, faces = _read(source, name)
    mesh = _clean(vertices, faces, name)
    scale = 1.0 if size is None else float(size) / float(mesh.extents.max())
    if scale != 1.0:
        mesh.apply_scale(scale)
    return LoadedObject(mesh=mesh, scale=scale, source=name, watertight=bool(mesh.is_watertight))


#: The sizes ``size`` may ask for, metres: a micro-gripper's object to a crane's.
SIZE_RANGE = (1e-6, 1e3)


def check_size(size) -> None:
    """Raise unless ``size`` is None or a length in :data:`SIZE_RANGE` (metres)."""
    if size is None:
        return
    try:
        value = float(size)
    except (TypeError, ValueError):
        raise CageloopInputError(f"invalid size {size!r}: expected a length in metres") from None
    if isinstance(size, bool) or not math.isfinite(value) or value <= 0:
        raise CageloopInputError(f"invalid size {size!r}: must be a finite length > 0 in metres")
    low, high = SIZE_RANGE
    if not low <= value <= high:
        raise CageloopInputError(f"invalid size {size!r}: expected metres from {low:g} to {high:g}")


def _read(source, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Raw (vertices, faces) of a path or in-memory mesh; checks faces and values."""
    if isinstance(source, trimesh.Trimesh):
        return _gather([source], name)
    if isinstance(source, trimesh.Scene):
        return _gather(source.dump(), name)
    if isinstance(source, (str, os.PathLike)):
        file_type = _check_file(Path(source), name)
        return _gather(_parse_file(Path(source), name, file_type), name, file_type)
    if isinstance(source, trimesh.PointCloud):
        raise CageloopInputError(
            "cannot use a point cloud as a mesh: load it with load_surface")
    raise CageloopInputError(
        f"cannot load an object of type {type(source).__name__}: "
        "expected a file path or a trimesh.Trimesh")


def _check_file(path: Path, name: str) -> str:
    """Trimesh file type of ``path``; raise if missing, unreadable, empty or unsupported."""
    if not os.path.lexists(path):
        hint = ""
        if not path.suffix:  # a word, as the bundled shapes' names are
            hint = f" (the bundled shapes are {', '.join(DEFAULT_OBJECTS)})"
        raise CageloopInputError(f"cannot read '{name}': no such file{hint}")
    check_input_file(path, name)
    ext = path.suffix.lower()
    if ext in CLOUD_TYPES:
        raise CageloopInputError(
            f"cannot read '{name}': a point-cloud file ({ext}) is not a mesh, load it with load_surface")
    if ext not in MESH_TYPES:
        meshes, clouds = ", ".join(MESH_TYPES), ", ".join(CLOUD_TYPES)
        raise CageloopInputError(f"cannot read '{name}': unsupported file type '{ext or path.name}' "
                                 f"(expected a mesh: {meshes}, or a point cloud: .ply, {clouds})")
    return MESH_TYPES[ext]


#: How files of a type must begin (trimesh's parsers fail on anything else
#: with their own internals: "list index out of range" for a PLY).
SIGNATURES = {"ply": b"ply", "glb": b"glTF"}


#: Mesh formats that are text only: binary bytes in them mean another file.
TEXT_TYPES = ("obj", "off")


def _check_signature(path: Path, name: str, file_type: str) -> None:
    """Raise unless a file of a type with a signature starts with it, and
    unless a text-only format's first 64 kB are text (no NUL bytes)."""
    if file_type in TEXT_TYPES:
        with open(path, "rb") as handle:
            if b"\0" in handle.read(65536):
                raise CageloopInputError(f"cannot read '{name}': not a valid {file_type.upper()} file "
                                         "(it holds binary data, and the format is text)")
    magic = SIGNATURES.get(file_type)
    if magic is None:
        return
    with open(path, "rb") as handle:
        head = handle.read(len(magic))
    if head != magic:
        raise CageloopInputError(f"cannot read '{name}': not a valid {file_type.upper()} file "
                                 f"(it does not start with '{magic.decode()}')")


def _parse_file(path: Path, name: str, file_type: str) -> list:
    """Geometries in a mesh file, with scene transforms baked in."""
    _check_signature(path, name, file_type)
    try:
        return trimesh.load_scene(str(path), file_type=file_type, process=False).dump()
    except Exception as exc:  # trimesh raises anything from KeyError to struct.error
        detail = str(exc).strip() or type(exc).__name__
        if isinstance(exc, KeyError):
            detail = f"missing {detail}"
        raise CageloopInputError(
            f"cannot read '{name}': not a valid {file_type.upper()} file ({detail[:160]})") from None


def _gather(geometries: list, name: str, file_type: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Concatenate the triangle meshes among ``geometries``; raise if there are none."""
    meshes = [g for g in geometries if isinstance(g, trimesh.Trimesh) and len(g.faces)]
    if not meshes:
        points = sum(len(getattr(g, "vertices", ())) for g in geometries)
        if points:
            raise CageloopInputError(
                f"cannot use '{name}' as a mesh: it has {points} points but no faces "
                "(a point cloud: cageloop plan reads it; scan and simulate need a mesh)")
        if file_type:
            raise CageloopInputError(
                f"cannot read '{name}': not a valid {file_type.upper()} file (no vertices or faces found)")
        raise CageloopInputError(f"cannot use '{name}': it has no faces")
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
    vertices = np.vstack([np.asarray(m.vertices, dtype=np.float64) for m in meshes])
    faces = np.vstack([np.asarray(m.faces, dtype=np.int64) + o for m, o in zip(meshes, offsets)])
    bad = int((~np.isfinite(vertices)).any(axis=1).sum())
    if bad:
        raise CageloopInputError(
            f"invalid mesh '{name}': NaN or infinite coordinates in {bad} of {len(vertices)} vertices")
    check_magnitude(vertices, name, "mesh")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise CageloopInputError(f"invalid mesh '{name}': faces refer to vertices that do not exist")
    return vertices, faces


def _clean(vertices: np.ndarray, faces: np.ndarray, name: str) -> trimesh.Trimesh:
    """Geometry-preserving clean-up and consistent outward orientation.

    Merges vertices closer than 1e-8 of the extent, drops zero-area and
    repeated faces and unused vertices (visuals and file normals are not
    kept), then orients the faces: consistent winding per connected body, and
    every watertight body turned to positive volume. An inner shell bounding
    a cavity is therefore turned outward too (not handled yet); open bodies
    keep the orientation of one of their faces.
    """
    extent = float(np.ptp(vertices[faces.ravel()], axis=0).max())
    if not extent > 0:
        raise CageloopInputError(f"invalid mesh '{name}': zero extent (all vertices coincide)")
    merge = _MERGE * extent
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True,
                        digits_vertex=trimesh.util.decimal_to_digits(merge))
    mesh.update_faces(mesh.nondegenerate_faces(height=merge))
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise CageloopInputError(f"invalid mesh '{name}': all its faces have zero area")
    check_spans(mesh.vertices, name)
    trimesh.repair.fix_winding(mesh)  # per body; needs networkx
    with np.errstate(divide="ignore", invalid="ignore"):  # bodies of zero volume
        trimesh.repair.fix_inversion(mesh, multibody=True)
    return mesh


#: Coordinates beyond this (in the file's units) are refused: squared
#: distances of 1e300 overflow, and no unit puts a graspable object there.
MAX_COORDINATE = 1e12


def check_magnitude(coordinates: np.ndarray, name: str, kind: str = "mesh") -> None:
    """Raise CageloopInputError when any of the finite `coordinates` (n, 3)
    is larger in size than :data:`MAX_COORDINATE`."""
    largest = float(np.abs(coordinates).max()) if len(coordinates) else 0.0
    if largest > MAX_COORDINATE:
        raise CageloopInputError(f"invalid {kind} '{name}': coordinates as large as {largest:.3g}, more than "
                                 f"{MAX_COORDINATE:.0e} in any unit, cannot be computed with")


def check_spans(vertices: np.ndarray, name: str, kind: str = "mesh", items: str = "vertices",
                flat: float = _FLAT) -> None:
    """Raise unless the points (n, 3) span three dimensions (not a point,
    line or plane): thinner than `flat` of the extent counts as flat;
    `kind` and `items` word the message."""
    extent = float(np.ptp(vertices, axis=0).max())
    centred = vertices - vertices.mean(axis=0)
    axes = np.linalg.svd(centred, full_matrices=False)[2]
    spans = np.ptp(centred @ axes.T, axis=0)
    if spans[1] <= flat * extent:
        raise CageloopInputError(f"invalid {kind} '{name}': all {items} lie on a line, it has no volume")
    if spans[2] <= flat * extent:
        raise CageloopInputError(f"invalid {kind} '{name}': all {items} lie on a plane, it has no volume")
