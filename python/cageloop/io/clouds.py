"""Point clouds: reading, writing, checking, normal estimation and orientation.

File formats (chosen by the extension, checked against the content):

- PLY (``.ply``), ascii, binary_little_endian or binary_big_endian, with or
  without normals (``nx ny nz``). A PLY whose header declares faces is a
  mesh and is read by :func:`cageloop.surface.load.load_mesh` instead
  (:func:`ply_has_faces` tells which). View points are stored in an extra
  element ``viewpoint`` (``x y z``), and which view point saw each point in
  the vertex property ``view``, the plane of the table a scan saw
  (:attr:`Cloud.support`) in a one-row element ``support``
  (``nx ny nz offset``); other programs ignore them. MeshLab's
  ``camera`` element (``view_px view_py view_pz``) is read as a view point.
- PCD (``.pcd``, the Point Cloud Library's format), ``DATA ascii``,
  ``binary`` or ``binary_compressed`` (LZF, PCL's
  ``savePCDFileBinaryCompressed``; read with python-neo-lzf), fields ``x y z`` and
  optionally ``normal_x normal_y normal_z`` and ``view``. The header's
  ``VIEWPOINT`` translation is a view point when it is not the default
  ``0 0 0 1 0 0 0`` (with the default, the origin is usually not where a
  sensor stood: the cloud was made some other way); cageloop writes its
  view points as ``# viewpoint X Y Z`` comment lines and the table's plane
  as ``# support NX NY NZ OFFSET``, which PCL ignores.
  An organised cloud (``HEIGHT`` > 1) marks missing pixels with NaN: those
  points are dropped; anywhere else NaN is an error.
- XYZ (``.xyz``), text, one point a line: ``x y z`` or ``x y z nx ny nz``,
  separated by spaces, tabs or commas, ``#`` starts a comment.
- NPY (``.npy``), a numeric N×3 (points) or N×6 (points, normals) array.

XYZ and NPY cannot hold view points or a table's plane.

Normals. When a cloud has none, they are estimated here with numpy and
scipy only: principal component analysis of the ``k`` nearest neighbours of
every point (the normal is the eigenvector of the smallest eigenvalue of the
neighbourhood's covariance, Hoppe et al. 1992), then a sign per point:

- toward the view point that recorded it when the cloud came from a scan
  and says which view point saw each point, as PCL's
  ``flipNormalTowardsViewpoint`` does;
- otherwise by Hoppe et al.'s global method: the sign is propagated over
  the minimum spanning tree of the k-nearest-neighbour graph weighted by
  1 − |nᵢ·nⱼ| (``scipy.sparse.csgraph``), from the point of each connected
  part farthest from the cloud's centre, whose normal is turned away from it.
  Like every propagation method it can fail across parts thinner than the
  neighbourhood (both sides look like one sheet), and one wrong seed turns
  a whole part inside out; so the result is checked against the empty
  space around the cloud (:mod:`cageloop.cloud.outside`, a flood fill on a voxel
  grid): each part takes the sign most of its points ask for, every point
  that sees the inside behind it and the outside ahead its own, and points
  with empty space on both sides and no far face (sheets thinner than the
  noise) become two-sided (:attr:`Prepared.two_sided`: the offset surface
  lies on both sides). When a file lists view points but not which saw
  each point, their majority vote settles the overall sign instead.

Why not a library: Open3D does the same (its ``estimate_normals`` and
``orient_normals_consistent_tangent_plane``, and ``remove_statistical_outlier``
for :func:`stray_points`) but is a large binary dependency for about a
hundred lines of numpy; trimesh has no normal estimation for clouds;
scipy's k-d tree and sparse graph routines are already required.

Noise. :func:`prepare` (used by :func:`cageloop.surface.load.load_surface`) picks
the neighbourhood size from the cloud's own noise (:func:`neighbourhood_size`:
30 points on a clean cloud, up to 240 on a noisy one) and projects every
point onto its neighbourhood's plane (:func:`project_to_planes`), which
divides the noise by several times before the offset surface is fitted.
On clouds the planner warns about (noise above a quarter of r) the few
points that projection leaves far off the surface are then dropped
(:func:`stray_points`, a statistical outlier filter).

Unseen parts. A scan from two sensors misses undersides and grazing
parts; :func:`far_field_constraints` and :func:`shadow_constraints` give the
offset fit extra values there so that S_r closes, and closes outside
rather than inside the true surface.

Units are those of the file (metres in the pipeline); arrays are float64.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from ..core.errors import CageloopInputError
from .files import check_input_file

#: The most points (or PLY vertices) a cloud file may declare: 20 M points are
#: 480 MB of float64 coordinates before normals, neighbourhoods and the grid.
MAX_POINTS = 20_000_000
#: LZF expands at most about 88-fold (a 3-byte back reference copies up to
#: 264 bytes); a header claiming more is not a PCL file.
LZF_MAX_RATIO = 90
from .files import write_atomically

#: Point-cloud file types: extension -> format name.
CLOUD_FORMATS = {".ply": "PLY", ".pcd": "PCD", ".xyz": "XYZ", ".npy": "NPY"}

#: Fewest points accepted: normal estimation needs a neighbourhood of
#: NORMAL_NEIGHBOURS, and the offset surface of fewer points has no detail
#: at any size where a loop could be found.
MIN_POINTS = 100

#: Default neighbourhood size for normal estimation (points, self included).
NORMAL_NEIGHBOURS = 30

# relative to the longest extent: a cloud thinner than _FLAT is flat; float32
# files round coordinates at about 6e-8 of the extent
_FLAT = 1e-6


@dataclass
class Cloud:
    """Oriented or unoriented samples of a surface.

    Attributes
    ----------
    points : (n, 3) float
        Positions (metres in the pipeline).
    normals : (n, 3) float or None
        Unit normals, outward (toward the view points for a scan); None when
        the file had none.
    viewpoints : (v, 3) float or None
        Positions of the sensors that recorded the cloud, if known.
    view : (n,) int or None
        Index into ``viewpoints`` of the sensor that recorded each point.
    source : str
        The path as given, or ``"<cloud>"``.
    support : (4,) float or None
        The plane the object rests on, if the scan saw it: unit normal
        ``(nx, ny, nz)`` pointing to the object's side and offset ``h``
        (metres), the plane being ``{x : n·x = h}`` and the object in
        ``n·x ≥ h``. A scan that records it lets the fit take the space
        its cameras saw through (:func:`free_space_bounds`) without
        opening the space under a resting object.
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    viewpoints: np.ndarray | None = None
    view: np.ndarray | None = None
    source: str = "<cloud>"
    support: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.points)


# ---------------------------------------------------------------- dispatch

def cloud_format(path) -> str | None:
    """Format name (``"PLY"``, ``"PCD"``, ``"XYZ"``, ``"NPY"``) of a cloud
    path by its extension, or None."""
    return CLOUD_FORMATS.get(Path(path).suffix.lower())


def read_cloud(path) -> Cloud:
    """Read a point cloud file; the format follows the extension.

    Raises CageloopInputError (one line naming the file) when the file is
    missing, empty, not of the format its extension says, a PLY mesh, or
    holds no points. The values are not checked here: see :func:`check_cloud`.
    """
    name = str(path)
    path = Path(path)
    fmt = cloud_format(path)
    if fmt is None:
        raise CageloopInputError(
            f"cannot read '{name}': not a point-cloud file (expected {', '.join(CLOUD_FORMATS)})")
    data = _read_bytes(path, name)
    reader = {"PLY": _parse_ply, "PCD": _parse_pcd, "XYZ": _parse_xyz, "NPY": _parse_npy}[fmt]
    try:
        cloud = reader(data, name)
    except CageloopInputError:
        raise
    except Exception as exc:  # struct, unicode, reshape errors of a damaged file
        detail = str(exc).strip() or type(exc).__name__
        raise CageloopInputError(f"cannot read '{name}': not a valid {fmt} file ({detail[:160]})") from None
    cloud.source = name
    return cloud


def write_cloud(path, cloud: Cloud, binary: bool = True) -> None:
    """Write a cloud; the format follows the extension.

    PLY and PCD keep points, normals, view points and per-point views; with
    ``binary`` (default) coordinates are stored as float64, so reading the
    file back gives the same numbers bit for bit; ascii files print 17
    significant digits, which also round-trips exactly. XYZ and NPY keep
    points and normals only. The file is written whole or not at all.
    """
    name = str(path)
    fmt = cloud_format(path)
    if fmt is None:
        raise CageloopInputError(
            f"cannot write '{name}': unknown point-cloud type (expected {', '.join(CLOUD_FORMATS)})")
    writer = {"PLY": _format_ply, "PCD": _format_pcd, "XYZ": _format_xyz, "NPY": _format_npy}[fmt]
    write_atomically(name, writer(cloud, binary))


def _read_bytes(path: Path, name: str, limit: int = -1) -> bytes:
    """The file's bytes (the first ``limit`` only, if given); raises
    CageloopInputError when it is missing, not a regular file, unreadable
    or empty (:func:`cageloop.io.files.check_input_file`)."""
    check_input_file(path, name)
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit)
    except OSError as exc:
        raise CageloopInputError(f"cannot read '{name}': {(exc.strerror or str(exc)).lower()}") from None
    return data


# ---------------------------------------------------------------- PLY

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_MESH_ELEMENTS = ("face", "tristrips")


@dataclass
class _PlyElement:
    name: str
    count: int
    properties: list  # (name, dtype) or (name, (count dtype, item dtype)) for lists


def _ply_header(data: bytes, name: str):
    """(format, elements, offset of the body) of PLY bytes."""
    def bad(why):
        return CageloopInputError(f"cannot read '{name}': not a valid PLY file ({why})")

    if not data.startswith(b"ply"):
        raise bad("it does not start with 'ply'")
    end = re.search(rb"end_header[ \t]*\r?\n", data[:1 << 20])
    if end is None:
        raise bad("no end_header line")
    try:
        lines = data[:end.start()].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise bad("the header is not ascii text") from None
    fmt, elements = None, []
    for line in lines[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            if words[1] == "vertex" and int(words[2]) > MAX_POINTS:
                raise bad(f"it declares {int(words[2]):,} vertices, more than the {MAX_POINTS:,} cageloop reads "
                          "(decimate it first)")
            elements.append(_PlyElement(words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if len(words) == 5 and words[1] == "list" and words[2] in _PLY_TYPES and words[3] in _PLY_TYPES:
                elements[-1].properties.append((words[4], (_PLY_TYPES[words[2]], _PLY_TYPES[words[3]])))
            elif len(words) == 3 and words[1] in _PLY_TYPES:
                elements[-1].properties.append((words[2], _PLY_TYPES[words[1]]))
            else:
                raise bad(f"cannot parse header line '{line.strip()[:60]}'")
        else:
            raise bad(f"cannot parse header line '{line.strip()[:60]}'")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise bad(f"unknown format {fmt!r}")
    return fmt, elements, end.end()


def ply_has_faces(path) -> bool:
    """Whether the PLY file at ``path`` declares at least one face (a mesh).

    Reads the header only; raises CageloopInputError if it is not a PLY file.
    """
    name = str(path)
    path = Path(path)
    _read_bytes(path, name, limit=1)  # missing, directory, unreadable or empty
    with open(path, "rb") as handle:
        head = handle.read(1 << 20)
    _, elements, _ = _ply_header(head, name)
    return any(e.name in _MESH_ELEMENTS and e.count > 0 for e in elements)


def _parse_ply(data: bytes, name: str) -> Cloud:
    fmt, elements, start = _ply_header(data, name)
    if any(e.name in _MESH_ELEMENTS and e.count > 0 for e in elements):
        raise CageloopInputError(f"cannot read '{name}' as a point cloud: it has faces, it is a mesh")
    values = (_ply_ascii_body if fmt == "ascii" else _ply_binary_body)(data, start, elements, fmt, name)
    if "vertex" not in values:
        raise CageloopInputError(f"cannot read '{name}': not a valid PLY file (no vertex element)")
    vertex = values["vertex"]
    missing = [c for c in "xyz" if c not in vertex]
    if missing:
        raise CageloopInputError(f"cannot read '{name}': the PLY vertices have no {', '.join(missing)} property")
    points = np.column_stack([vertex[c] for c in "xyz"]).astype(np.float64)
    normals = None
    for names in (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z")):
        if all(c in vertex for c in names):
            normals = np.column_stack([vertex[c] for c in names]).astype(np.float64)
            break
    viewpoints = None
    if "viewpoint" in values and all(c in values["viewpoint"] for c in "xyz"):
        viewpoints = np.column_stack([values["viewpoint"][c] for c in "xyz"]).astype(np.float64)
    elif "camera" in values and all(f"view_p{c}" in values["camera"] for c in "xyz"):
        viewpoints = np.column_stack([values["camera"][f"view_p{c}"] for c in "xyz"]).astype(np.float64)
    view = vertex.get("view")
    support = None
    if "support" in values and all(c in values["support"] for c in ("nx", "ny", "nz", "offset")):
        support = np.array([values["support"][c][0] for c in ("nx", "ny", "nz", "offset")], dtype=np.float64)
    return Cloud(points, normals, viewpoints, None if view is None else np.asarray(view, np.int64),
                 support=support)


def _ply_ascii_body(data, start, elements, fmt, name) -> dict:
    lines = data[start:].decode("ascii", errors="strict").splitlines()
    lines = [l for l in lines if l.strip()]
    out, row = {}, 0
    for e in elements:
        rows = lines[row:row + e.count]
        if len(rows) < e.count:
            raise CageloopInputError(
                f"cannot read '{name}': not a valid PLY file (element {e.name} has {len(rows)} of {e.count} rows)")
        row += e.count
        if any(isinstance(t, tuple) for _, t in e.properties):
            continue  # list elements (faces, of count 0 here) are skipped
        width = len(e.properties)
        table = np.array(" ".join(rows).split(), dtype=np.float64) if rows else np.zeros(0)
        if table.size != width * e.count:
            raise CageloopInputError(
                f"cannot read '{name}': not a valid PLY file (element {e.name} rows do not have {width} values)")
        table = table.reshape(e.count, width)
        out[e.name] = {p: table[:, i] for i, (p, _) in enumerate(e.properties)}
    return out


def _ply_binary_body(data, start, elements, fmt, name) -> dict:
    order = "<" if fmt == "binary_little_endian" else ">"
    out, offset = {}, start
    for e in elements:
        if any(isinstance(t, tuple) for _, t in e.properties):
            if e.count:  # only reached for non-face list elements: walk them row by row
                offset = _skip_list_rows(data, offset, e, order, name)
            continue
        dtype = np.dtype([(p, order + t) for p, t in e.properties])
        need = dtype.itemsize * e.count
        if offset + need > len(data):
            raise CageloopInputError(
                f"cannot read '{name}': not a valid PLY file (the file ends inside element {e.name})")
        table = np.frombuffer(data, dtype=dtype, count=e.count, offset=offset)
        offset += need
        out[e.name] = {p: table[p].astype(np.float64) for p, _ in e.properties}
    return out


def _skip_list_rows(data, offset, e, order, name) -> int:
    for _ in range(e.count):
        for _, t in e.properties:
            if isinstance(t, tuple):
                count_t, item_t = np.dtype(order + t[0]), np.dtype(order + t[1])
                n = int(np.frombuffer(data, count_t, 1, offset)[0])
                offset += count_t.itemsize + n * item_t.itemsize
            else:
                offset += np.dtype(t).itemsize
    if offset > len(data):
        raise CageloopInputError(f"cannot read '{name}': not a valid PLY file (the file ends inside element {e.name})")
    return offset


def _fields(normals, view, normal_names) -> list:
    """(name, numpy type) of the columns a PLY or PCD file stores: x, y, z,
    the normals under the format's names when present, the view index."""
    fields = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    if normals is not None:
        fields += [(n, "f8") for n in normal_names]
    if view is not None:
        fields += [("view", "i4")]
    return fields


def _format_ply(cloud: Cloud, binary: bool) -> bytes:
    pts, nrm, vps, view = _columns(cloud)
    fields = _fields(nrm, view, ("nx", "ny", "nz"))
    ply_type = {"f8": "double", "i4": "int"}
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment written by cageloop", f"element vertex {len(pts)}"]
    header += [f"property {ply_type[t]} {p}" for p, t in fields]
    if vps is not None:
        header += [f"element viewpoint {len(vps)}", "property double x", "property double y",
                   "property double z"]
    support = _support_of(cloud)
    if support is not None:
        header += ["element support 1"] + [f"property double {c}" for c in ("nx", "ny", "nz", "offset")]
    header.append("end_header")
    head = ("\n".join(header) + "\n").encode("ascii")
    vertex = _table(pts, nrm, view, fields)
    if binary:
        body = vertex.astype([(p, "<" + t) for p, t in fields]).tobytes()
        if vps is not None:
            body += np.ascontiguousarray(vps, dtype="<f8").tobytes()
        if support is not None:
            body += np.ascontiguousarray(support, dtype="<f8").tobytes()
        return head + body
    text = _ascii_rows(vertex, fields)
    if vps is not None:
        text += "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in vps)
    if support is not None:
        text += " ".join(repr(float(v)) for v in support) + "\n"
    return head + text.encode("ascii")


def _support_of(cloud: Cloud) -> np.ndarray | None:
    """The cloud's support plane (4,) as floats, or None."""
    return None if cloud.support is None else np.asarray(cloud.support, dtype=np.float64).reshape(4)


def _columns(cloud: Cloud):
    pts = np.asarray(cloud.points, dtype=np.float64).reshape(-1, 3)
    nrm = None if cloud.normals is None else np.asarray(cloud.normals, dtype=np.float64).reshape(-1, 3)
    vps = None if cloud.viewpoints is None else np.asarray(cloud.viewpoints, dtype=np.float64).reshape(-1, 3)
    view = None if cloud.view is None else np.asarray(cloud.view, dtype=np.int64).reshape(-1)
    for what, a in (("normals", nrm), ("view", view)):
        if a is not None and len(a) != len(pts):
            raise CageloopInputError(f"cannot write a cloud of {len(pts)} points with {len(a)} {what}")
    return pts, nrm, vps, view


def _table(pts, nrm, view, fields, normal_names=("nx", "ny", "nz"), byte_order: str = "") -> np.ndarray:
    """Structured array (n,) of the points, normals and views with the given
    (name, type) fields; ``byte_order`` ("<", ">" or "") prefixes each type."""
    table = np.empty(len(pts), dtype=[(p, byte_order + t) for p, t in fields])
    for i, c in enumerate("xyz"):
        table[c] = pts[:, i]
    if nrm is not None:
        for i, c in enumerate(normal_names):
            table[c] = nrm[:, i]
    if view is not None:
        table["view"] = view
    return table


def _ascii_rows(table: np.ndarray, fields) -> str:
    cols = [table[p] for p, _ in fields]
    fmt = " ".join("%d" if t.startswith("i") else "%.17g" for _, t in fields)
    if not len(table):
        return ""
    stacked = np.column_stack([c.astype(np.float64) for c in cols])
    lines = [fmt % tuple(row) for row in stacked.tolist()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- PCD

_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")


def _parse_pcd(data: bytes, name: str) -> Cloud:
    def bad(why):
        return CageloopInputError(f"cannot read '{name}': not a valid PCD file ({why})")

    header, comments, offset = _pcd_header(data, bad)
    dtypes, npts = _pcd_layout(header, bad)
    mode = header["DATA"][0].lower()
    if mode == "ascii":
        columns = _pcd_ascii(data[offset:], dtypes, npts, bad)
    elif mode == "binary":
        columns = _pcd_binary(data, offset, dtypes, npts, bad)
    elif mode == "binary_compressed":
        columns = _pcd_compressed(data[offset:], dtypes, npts, bad)
    else:
        raise CageloopInputError(f"cannot read '{name}': PCD 'DATA {mode}' is not supported, "
                                 "convert it to ascii, binary or binary_compressed")
    return _pcd_cloud(columns, header, comments, bad)


def _pcd_header(data: bytes, bad) -> tuple:
    """(header, comments, offset): the header's lines as {KEY: [words]}, the
    viewpoint and support comments cageloop writes (``{"viewpoint": [[x, y,
    z], ...], "support": (4,) or None}``), and where the data starts."""
    header, comments, offset = {}, {"viewpoint": [], "support": None}, 0
    while "DATA" not in header:
        end = data.find(b"\n", offset)
        if end < 0 or offset > 1 << 20:
            raise bad("no DATA line in the header")
        try:
            line = data[offset:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise bad("the header is not ascii text") from None
        offset = end + 1
        if line.startswith("#"):
            _pcd_comment(line, comments, bad)
        elif line:
            key, _, rest = line.partition(" ")
            if key not in _PCD_KEYS:
                raise bad(f"unknown header line '{line[:60]}'")
            header[key] = rest.split()
    for key in ("FIELDS", "POINTS", "DATA"):
        if key not in header:
            raise bad(f"no {key} line in the header")
    return header, comments, offset


def _pcd_comment(line: str, comments: dict, bad) -> None:
    """Reads a ``# viewpoint X Y Z`` or ``# support NX NY NZ OFFSET`` comment
    into `comments`; other comments are ignored."""
    words = line[1:].split()
    try:
        if len(words) == 4 and words[0] == "viewpoint":
            comments["viewpoint"].append([float(w) for w in words[1:]])
        elif len(words) == 5 and words[0] == "support":
            comments["support"] = np.array([float(w) for w in words[1:]])
    except ValueError:
        raise bad(f"the comment '{line[:60]}' does not hold numbers") from None


def _pcd_layout(header: dict, bad) -> tuple:
    """(dtypes, points): each field's (name, little-endian numpy type,
    count) and the number of points the header declares."""
    fields = header["FIELDS"]
    try:
        size = [int(s) for s in header.get("SIZE", ["4"] * len(fields))]
        count = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        npts = int(header["POINTS"][0])
    except (ValueError, IndexError):
        raise bad("SIZE, COUNT or POINTS is not a whole number") from None
    kind = header.get("TYPE", ["F"] * len(fields))
    if not (len(size) == len(kind) == len(count) == len(fields)):
        raise bad("FIELDS, SIZE, TYPE and COUNT differ in length")
    if npts < 0 or min(count, default=1) < 1:
        raise bad("POINTS or COUNT is negative")
    if npts > MAX_POINTS:
        raise bad(f"it declares {npts:,} points, more than the {MAX_POINTS:,} cageloop reads (decimate it first)")
    dtypes = []
    for f, s, k, c in zip(fields, size, kind, count):
        code = {"F": "f", "I": "i", "U": "u"}.get(k.upper())
        if code is None or s not in (1, 2, 4, 8) or (code == "f" and s not in (4, 8)):
            raise bad(f"field {f} has type {k}{s}")
        dtypes.append((f, f"<{code}{s}", c))
    return dtypes, npts


def _pcd_ascii(body: bytes, dtypes: list, npts: int, bad) -> dict:
    """{field: (npts,) float64} from ``DATA ascii``: one point a line."""
    try:
        words = body.decode("ascii").split()
    except UnicodeDecodeError:
        raise bad("DATA ascii holds bytes that are not text") from None
    width = sum(c for _, _, c in dtypes)
    if len(words) < width * npts:
        raise bad(f"DATA has {len(words) // max(width, 1)} of {npts} points")
    try:
        table = np.array(words[: width * npts], dtype=np.float64).reshape(npts, width)
    except ValueError:
        raise bad("DATA ascii holds words that are not numbers") from None
    columns, at = {}, 0
    for f, _, c in dtypes:
        columns[f] = table[:, at]
        at += c
    return columns


def _pcd_binary(data: bytes, offset: int, dtypes: list, npts: int, bad) -> dict:
    """{field: (npts,) float64} from ``DATA binary``: the points one after
    another, each with all its fields (array of structures)."""
    dtype = np.dtype([(f, t) if c == 1 else (f, t, (c,)) for f, t, c in dtypes])
    if offset + dtype.itemsize * npts > len(data):
        raise bad(f"the file ends before its {npts} points")
    table = np.frombuffer(data, dtype=dtype, count=npts, offset=offset)
    return {f: (table[f] if c == 1 else table[f][:, 0]).astype(np.float64) for f, _, c in dtypes}


def _pcd_compressed(body: bytes, dtypes: list, npts: int, bad) -> dict:
    """{field: (npts,) float64} from PCL's ``DATA binary_compressed``: two
    little-endian uint32 (compressed and uncompressed size), then the LZF
    compression of every field's values one field after another (structure
    of arrays). Decompressed by python-neo-lzf, the LZF binding pypcd4 uses."""
    import lzf

    if len(body) < 8:
        raise bad("binary_compressed DATA has no sizes")
    packed, unpacked = (int(v) for v in np.frombuffer(body, "<u4", count=2))
    if unpacked > LZF_MAX_RATIO * packed + 64:  # checked before anything is allocated
        raise bad(f"binary_compressed DATA claims {unpacked:,} bytes from {packed:,}: more than LZF can expand to")
    expected = sum(np.dtype(t).itemsize * c for _, t, c in dtypes) * npts
    if unpacked != expected:
        raise bad(f"binary_compressed DATA unpacks to {unpacked} bytes, not the {expected} of {npts} points")
    if 8 + packed > len(body):
        raise bad(f"the file ends inside its {packed} compressed bytes")
    try:
        raw = lzf.decompress(body[8:8 + packed], unpacked) if unpacked else b""
    except ValueError:
        raw = None
    if raw is None or len(raw) != unpacked:
        raise bad("binary_compressed DATA does not decompress")
    columns, at = {}, 0
    for f, t, c in dtypes:
        width = np.dtype(t).itemsize * c * npts
        column = np.frombuffer(raw, dtype=t, count=c * npts, offset=at).reshape(npts, c)
        columns[f] = column[:, 0].astype(np.float64)
        at += width
    return columns


def _pcd_cloud(columns: dict, header: dict, comments: dict, bad) -> Cloud:
    """The Cloud of a PCD's columns: x, y, z, optional normals and views,
    its view points (the comments, else a header ``VIEWPOINT`` that is not
    the default) and table plane; points an organised cloud (``HEIGHT`` > 1)
    marks missing with NaN are dropped."""
    if not all(c in columns for c in "xyz"):
        raise bad("no x, y, z fields")
    points = np.column_stack([columns[c] for c in "xyz"])
    normals = None
    if all(c in columns for c in ("normal_x", "normal_y", "normal_z")):
        normals = np.column_stack([columns[c] for c in ("normal_x", "normal_y", "normal_z")])
    view = columns.get("view")
    view = None if view is None else view.astype(np.int64)
    try:
        height = int(header.get("HEIGHT", ["1"])[0])
    except ValueError:
        raise bad("HEIGHT is not a whole number") from None
    if height > 1:  # organised cloud: NaN marks pixels without a return
        valid = np.isfinite(points).all(axis=1)
        points = points[valid]
        normals = None if normals is None else normals[valid]
        view = None if view is None else view[valid]
    vps = np.asarray(comments["viewpoint"], dtype=np.float64) if comments["viewpoint"] else None
    if vps is None and "VIEWPOINT" in header:
        try:
            vp = [float(v) for v in header["VIEWPOINT"]]
        except ValueError:
            raise bad("VIEWPOINT does not hold numbers") from None
        if len(vp) == 7 and vp != [0, 0, 0, 1, 0, 0, 0]:
            vps = np.asarray([vp[:3]])
    return Cloud(points, normals, vps, view, support=comments["support"])


def _format_pcd(cloud: Cloud, binary: bool) -> bytes:
    pts, nrm, vps, view = _columns(cloud)
    fields = _fields(nrm, view, ("normal_x", "normal_y", "normal_z"))
    lines = ["# .PCD v0.7 - Point Cloud Data file format, written by cageloop"]
    if vps is not None:
        lines += ["# viewpoint " + " ".join(repr(float(v)) for v in row) for row in vps]
    support = _support_of(cloud)
    if support is not None:
        lines += ["# support " + " ".join(repr(float(v)) for v in support)]
    lines += ["VERSION 0.7", "FIELDS " + " ".join(p for p, _ in fields),
              "SIZE " + " ".join(t[1] for _, t in fields),
              "TYPE " + " ".join("F" if t[0] == "f" else "I" for _, t in fields),
              "COUNT " + " ".join("1" for _ in fields), f"WIDTH {len(pts)}", "HEIGHT 1"]
    lines += ["VIEWPOINT " + (" ".join(repr(float(v)) for v in vps[0]) + " 1 0 0 0"
                              if vps is not None and len(vps) == 1 else "0 0 0 1 0 0 0")]
    lines += [f"POINTS {len(pts)}", f"DATA {'binary' if binary else 'ascii'}"]
    head = ("\n".join(lines) + "\n").encode("ascii")
    table = _table(pts, nrm, view, fields, ("normal_x", "normal_y", "normal_z"), "<")
    if binary:
        return head + table.tobytes()
    return head + _ascii_rows(table, fields).encode("ascii")


# ---------------------------------------------------------------- XYZ and NPY

def _parse_xyz(data: bytes, name: str) -> Cloud:
    def bad(why):
        return CageloopInputError(f"cannot read '{name}': not a valid XYZ file ({why})")

    if b"\0" in data[:4096]:
        raise bad("it is binary, not text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise bad("it is not text") from None
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].replace(",", " ").strip()
        if line:
            rows.append((number, line.split()))
    if not rows:
        raise bad("no points in it")
    width = len(rows[0][1])
    for number, words in rows:
        if len(words) != width:
            raise bad(f"line {number} has {len(words)} values, line {rows[0][0]} has {width}")
    if width not in (3, 6):
        raise bad(f"lines have {width} values, expected 3 (x y z) or 6 (x y z nx ny nz)")
    try:
        table = np.array([w for _, words in rows for w in words], dtype=np.float64).reshape(len(rows), width)
    except ValueError as exc:
        raise bad(str(exc).split(":")[-1].strip() + " is not a number") from None
    return Cloud(table[:, :3].copy(), table[:, 3:6].copy() if width == 6 else None)


def _parse_npy(data: bytes, name: str) -> Cloud:
    import io

    if not data.startswith(b"\x93NUMPY"):
        raise CageloopInputError(f"cannot read '{name}': not a valid NPY file (no NPY header)")
    array = np.load(io.BytesIO(data), allow_pickle=False)
    if array.dtype.kind not in "fiu" or array.ndim != 2 or array.shape[1] not in (3, 6):
        raise CageloopInputError(
            f"cannot read '{name}': expected a numeric N×3 or N×6 array, got {array.dtype} of shape {array.shape}")
    array = array.astype(np.float64)
    return Cloud(array[:, :3].copy(), array[:, 3:].copy() if array.shape[1] == 6 else None)


def _format_xyz(cloud: Cloud, binary: bool) -> bytes:
    pts, nrm, _, _ = _columns(cloud)
    table = pts if nrm is None else np.hstack([pts, nrm])
    lines = [" ".join("%.17g" % v for v in row) for row in table.tolist()]
    return ("\n".join(lines) + "\n").encode("ascii")


def _format_npy(cloud: Cloud, binary: bool) -> bytes:
    import io

    pts, nrm, _, _ = _columns(cloud)
    out = io.BytesIO()
    np.save(out, pts if nrm is None else np.hstack([pts, nrm]), allow_pickle=False)
    return out.getvalue()


# ---------------------------------------------------------------- checks

def check_cloud(cloud: Cloud, name: str | None = None) -> Cloud:
    """Validate a cloud and return a clean copy; raise CageloopInputError.

    Checks: at least :data:`MIN_POINTS` points after dropping exact
    duplicates (the first of each is kept, order preserved); finite
    coordinates; points spanning three dimensions (not a line or a plane);
    finite normals of non-zero length when there are normals (returned
    unit length); finite view points and per-point views that index them.
    """
    name = name or cloud.source
    try:
        pts = np.asarray(cloud.points, dtype=np.float64)
    except (TypeError, ValueError):
        raise CageloopInputError(f"invalid cloud '{name}': points must be numbers") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise CageloopInputError(f"invalid cloud '{name}': points must be an N×3 array, got shape {pts.shape}")
    bad = int((~np.isfinite(pts)).any(axis=1).sum())
    if bad:
        raise CageloopInputError(
            f"invalid cloud '{name}': NaN or infinite coordinates in {bad} of {len(pts)} points")
    from ..surface.load import check_magnitude, check_spans  # load imports this module lazily too

    check_magnitude(pts, name, "cloud")
    nrm, vps, view = _checked_extras(cloud, len(pts), name)
    _, first = np.unique(pts, axis=0, return_index=True)
    keep = np.sort(first)
    pts = pts[keep]
    nrm = None if nrm is None else nrm[keep]
    view = None if view is None else view[keep]
    if len(pts) < MIN_POINTS:
        raise CageloopInputError(
            f"invalid cloud '{name}': {len(pts)} distinct points, at least {MIN_POINTS} are needed")
    check_spans(pts, name, "cloud", "points", flat=_FLAT)
    if nrm is not None:
        length = np.linalg.norm(nrm, axis=1)
        bad = int((~np.isfinite(length)).sum())
        if bad:
            raise CageloopInputError(f"invalid cloud '{name}': NaN or infinite normals at {bad} of {len(pts)} points")
        zero = int((length < 1e-12).sum())
        if zero:
            raise CageloopInputError(f"invalid cloud '{name}': {zero} of {len(pts)} normals have zero length")
        nrm = nrm / length[:, None]
    if vps is not None and (len(vps) == 0 or not np.isfinite(vps).all()):
        raise CageloopInputError(f"invalid cloud '{name}': view points must be finite")
    if view is not None and (vps is None or view.min() < 0 or view.max() >= len(vps)):
        view = None  # views that name no view point carry no information
    return Cloud(pts, nrm, vps, view, name, check_support(cloud.support, name))


def _checked_extras(cloud: Cloud, n: int, name: str) -> tuple:
    """The cloud's normals (n, 3) float, view points (m, 3) float and views
    (n,) int, each None when absent; raise CageloopInputError for any of
    another shape or not numbers."""
    def array(value, what, dtype):
        try:
            return np.asarray(value, dtype=dtype)
        except (TypeError, ValueError):
            raise CageloopInputError(f"invalid cloud '{name}': {what} must be numbers") from None

    nrm = None if cloud.normals is None else array(cloud.normals, "normals", np.float64)
    if nrm is not None and nrm.shape != (n, 3):
        raise CageloopInputError(f"invalid cloud '{name}': normals must be an N×3 array for its {n} points, "
                                 f"got shape {nrm.shape}")
    vps = None if cloud.viewpoints is None else array(cloud.viewpoints, "view points", np.float64)
    if vps is not None and (vps.ndim != 2 or vps.shape[1] != 3):
        raise CageloopInputError(f"invalid cloud '{name}': view points must be an M×3 array, got shape {vps.shape}")
    view = None if cloud.view is None else array(cloud.view, "views", np.float64)
    if view is not None:
        if view.shape != (n,) or not np.isfinite(view).all() or (view != np.round(view)).any():
            raise CageloopInputError(f"invalid cloud '{name}': views must be {n} whole numbers, one per point")
        view = view.astype(np.int64)
    return nrm, vps, view


def check_support(support, name: str = "<cloud>") -> np.ndarray | None:
    """A support plane (4,) with its normal made unit, or None; raises
    CageloopInputError for one that is not four finite numbers with a
    non-zero normal."""
    if support is None:
        return None
    plane = plane_array(support)
    if plane is None:
        raise CageloopInputError(
            f"invalid cloud '{name}': its support plane must be a non-zero normal and an offset, four finite numbers")
    return plane / np.linalg.norm(plane[:3])


def plane_array(plane) -> np.ndarray | None:
    """`plane` as a (4,) float array [normal, offset] when it is four finite
    numbers with a non-zero normal, else None (for the caller's message)."""
    try:
        array = np.asarray(plane, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    if array.shape != (4,) or not np.isfinite(array).all() or np.linalg.norm(array[:3]) < 1e-12:
        return None
    return array


# ---------------------------------------------------------------- the table

#: find_table searches planes within this angle of up, degrees.
TABLE_TILT = 10.0
#: RANSAC rounds of find_table, and the points each round's plane is scored on.
TABLE_ROUNDS, TABLE_SCORED = 300, 20000
#: The table must hold at least this fraction of a raw scan's points.
TABLE_MIN_FRACTION = 0.1
#: ... and at most this fraction may lie below it (a table has only noise
#: under it; the top of an object seen without one has the object).
TABLE_MAX_BELOW = 0.05
#: Points nearer the table than this many times its fit's residual (RMS)
#: are cut out with it (as :data:`cageloop.sim.scan.TABLE_BAND`).
TABLE_CUT = 3.0
#: What is left is clustered (points this many median neighbour spacings
#: apart are linked) and clusters smaller than this fraction of the largest
#: are cut too: the table's far returns, noisier than its residual, leave
#: specks above the cut (a mug on a table: 1,489 points in clusters of at
#: most 4, the mug one of 10,864).
CLUSTER_LINK, CLUSTER_FRACTION = 5.0, 0.01


@dataclass
class FindTable:
    """Ask :func:`cageloop.surface.load.cloud_surface` to find the table in the
    cloud (:func:`find_table`) with ``up`` (3,) the direction against
    gravity."""

    up: np.ndarray


def find_table(points: np.ndarray, up, seed: int = 0) -> tuple:
    """The table a raw scan still holds, found and cut out.

    RANSAC (:data:`TABLE_ROUNDS` planes through three seeded random points,
    those within :data:`TABLE_TILT` of level scored on
    :data:`TABLE_SCORED` of the points) keeps the plane with the most
    points within three times the cloud's noise (:func:`noise_level`); it
    is refined by least squares on them twice. Points below it or within
    :data:`TABLE_CUT` times the fit's residual above it are cut out, and
    of the rest the clusters much smaller than the largest
    (:func:`large_clusters`).

    Returns (kept (n,) bool, plane (4,): unit normal toward ``up`` and
    offset, as :attr:`Cloud.support`). Raises CageloopInputError when no
    level plane holds :data:`TABLE_MIN_FRACTION` of the points, when more
    than :data:`TABLE_MAX_BELOW` of them lie below the best one, or when
    too little is left above it.
    """
    points = np.asarray(points, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64).reshape(3)
    up = up / np.linalg.norm(up)
    rng = np.random.default_rng(seed)
    tolerance = max(3.0 * noise_level(points, NORMAL_NEIGHBOURS, seed=seed), 1e-4)
    scored = points[rng.choice(len(points), min(TABLE_SCORED, len(points)), replace=False)]
    best, best_count = None, 0
    for _ in range(TABLE_ROUNDS):
        a, b, c = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(b - a, c - a)
        if np.linalg.norm(normal) < 1e-12:
            continue
        normal = normal / np.linalg.norm(normal)
        normal = normal if normal @ up > 0 else -normal
        if normal @ up < math.cos(math.radians(TABLE_TILT)):
            continue
        count = int((np.abs(scored @ normal - normal @ a) < tolerance).sum())
        if count > best_count:
            best, best_count = np.append(normal, normal @ a), count
    if best is None or best_count < TABLE_MIN_FRACTION * len(scored):
        raise CageloopInputError(f"no table found: no plane within {TABLE_TILT:g}° of level holds "
                                 f"{100 * TABLE_MIN_FRACTION:g}% of the points (give --table-height instead)")
    plane = best
    for _ in range(2):
        plane = fit_plane(points[np.abs(points @ plane[:3] - plane[3]) < tolerance], up)[0]
    above = points @ plane[:3] - plane[3]
    below = float(np.mean(above < -tolerance))
    if below > TABLE_MAX_BELOW:
        raise CageloopInputError(f"no table found: {100 * below:.0f}% of the points lie below the level plane "
                                 "that holds the most of them, so nothing stands on it (give --table-height instead)")
    residual = float(np.sqrt(np.mean(above[np.abs(above) < tolerance] ** 2)))
    kept = above >= TABLE_CUT * residual
    if kept.sum() >= MIN_POINTS:
        rows = np.nonzero(kept)[0]
        kept[rows[~large_clusters(points[rows])]] = False
    if kept.sum() < MIN_POINTS:
        raise CageloopInputError(f"the table found leaves {int(kept.sum())} points above it, at least "
                                 f"{MIN_POINTS} are needed")
    return kept, plane


def fit_plane(points: np.ndarray, up: np.ndarray) -> tuple:
    """Least-squares plane of points (k, 3): (plane (4,): unit normal
    toward ``up`` (3,) and offset, as :attr:`Cloud.support`; RMS residual,
    metres)."""
    centroid = points.mean(axis=0)
    normal = np.linalg.svd(points - centroid, full_matrices=False)[2][2]
    normal = normal if normal @ up > 0 else -normal
    residual = float(np.sqrt(np.mean(((points - centroid) @ normal) ** 2)))
    return np.append(normal, normal @ centroid), residual


def without_table(cloud: Cloud, up, seed: int = 0) -> tuple:
    """The checked `cloud` without the table :func:`find_table` finds in
    it, with that table as its ``support``, and how many points were cut."""
    kept, plane = find_table(cloud.points, up, seed)
    out = _subset(cloud, kept)
    out.support = plane
    return out, int(np.count_nonzero(~kept))


def large_clusters(points: np.ndarray) -> np.ndarray:
    """Which points (n, 3) lie in a cluster at least
    :data:`CLUSTER_FRACTION` the size of the largest, points
    :data:`CLUSTER_LINK` median neighbour spacings apart being linked
    (n,) bool."""
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, 2)[0][:, 1]))
    pairs = tree.query_pairs(CLUSTER_LINK * spacing, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(points), len(points)))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    return sizes[label] >= CLUSTER_FRACTION * sizes.max()


# ---------------------------------------------------------------- normals

#: Neighbourhood sizes tried by :func:`neighbourhood_size`, points.
NEIGHBOURHOODS = (30, 60, 120, 240)


def _principal_axes(points: np.ndarray, k: int, query: np.ndarray | None = None, chunk: int = 20000):
    """Yield (start, centroid (m, 3), eigenvalues (m, 3) ascending, metres²,
    eigenvectors (m, 3, 3) as columns, distance to the k-th neighbour (m,))
    of the covariance of the k-nearest-neighbour sets of the query points
    (all points by default), ``chunk`` queries at a time."""
    tree = cKDTree(points)
    query = points if query is None else query
    for s in range(0, len(query), chunk):
        dist, idx = tree.query(query[s:s + chunk], k=k, workers=-1)
        nb = points[idx]
        centroid = nb.mean(axis=1)
        nb = nb - centroid[:, None, :]
        vals, vecs = np.linalg.eigh(np.matmul(nb.transpose(0, 2, 1), nb) / k)
        yield s, centroid, vals, vecs, dist[:, -1]


def _neighbourhoods(points: np.ndarray, k: int, query: np.ndarray | None = None, chunk: int = 20000):
    """Yield (start, centroids (m, 3), normals (m, 3), thickness (m,),
    radius (m,)) of the k-nearest-neighbour sets of the query points (all
    points by default), ``chunk`` queries at a time. ``thickness`` is the RMS
    distance of the neighbours from their best-fit plane, ``radius`` the
    distance to the farthest of them; the normal is unoriented."""
    for s, centroid, vals, vecs, radius in _principal_axes(points, k, query, chunk):
        yield s, centroid, vecs[:, :, 0], np.sqrt(np.maximum(vals[:, 0], 0.0)), radius


def neighbourhood_size(points: np.ndarray, sizes=NEIGHBOURHOODS, ratio: float = 4.0,
                       sample: int = 2000, seed: int = 0) -> int:
    """The smallest k in ``sizes`` whose neighbourhoods are at least
    ``ratio`` times wider (median distance to the k-th neighbour) than they
    are thick (median RMS distance from their best-fit plane), measured on
    ``sample`` seeded random points; the largest size when none is.

    On a clean cloud the thickness is the sag of the curved surface and the
    first size passes; noise of standard deviation σ makes every
    neighbourhood about σ thick, so k grows until the normal averages over a
    disc several σ wide (for a scan with 1.5 mm noise and 1.4 mm spacing:
    k = 60, about 6 mm across). Sizes above the number of points are not
    tried.
    """
    points = np.asarray(points, dtype=np.float64)
    sizes = [k for k in sizes if k <= len(points)] or [len(points)]
    query = _sample_rows(points, sample, seed)
    for k in sizes:
        _, _, _, thick, radius = next(_neighbourhoods(points, k, query, chunk=len(query)))
        if np.median(radius) >= ratio * np.median(thick):
            return int(k)
    return int(sizes[-1])


def _sample_rows(points: np.ndarray, sample: int, seed: int) -> np.ndarray:
    """``sample`` seeded random rows of points (n, 3), all when fewer."""
    rng = np.random.default_rng(seed)
    return points[rng.choice(len(points), size=min(sample, len(points)), replace=False)]


def noise_level(points: np.ndarray, k: int, sample: int = 2000, seed: int = 0) -> float:
    """The cloud's noise, metres: the median RMS distance of k-neighbourhoods
    (k as chosen by :func:`neighbourhood_size`) from their best-fit planes,
    on ``sample`` seeded random points of ``points`` (n, 3).

    Measured on 20,000 samples of the benchmark models with isotropic
    Gaussian noise of σ (``benchmarks/noise.py``): from 19% below to 15%
    above σ up to σ = 2.5 mm; above that the neighbourhoods (at most 240 points) are too
    narrow to hold the noise, and it reads low (3.5–5.8 mm for σ = 6–7.5 mm),
    so it is a lower bound for very noisy clouds. On a clean cloud it is the
    sag of the surface under the neighbourhood (0.1–0.25 mm).
    """
    points = np.asarray(points, dtype=np.float64)
    query = _sample_rows(points, sample, seed)
    _, _, _, thick, _ = next(_neighbourhoods(points, int(min(k, len(points))), query, chunk=len(query)))
    return float(np.median(thick))


def estimate_normals(points: np.ndarray, k: int = NORMAL_NEIGHBOURS) -> np.ndarray:
    """Unoriented unit normals (n, 3) of points (n, 3) by PCA of the k
    nearest neighbours of each point (itself included): the eigenvector of
    the smallest eigenvalue of the neighbourhood covariance. The sign is
    arbitrary; see :func:`orient_toward_viewpoints` and
    :func:`orient_by_propagation`."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.empty_like(points)
    for s, _, n, _, _ in _neighbourhoods(points, int(min(k, len(points)))):
        normals[s:s + len(n)] = n
    return normals


#: A neighbourhood is read as a piece of a thin tube (a limb thinner than
#: the noise is wide) when its covariance is round across, smallest over
#: middle eigenvalue above TUBE_ROUNDNESS, and long, middle over largest
#: below TUBE_ELONGATION. Its best-fit plane then cuts along the tube at a
#: random angle; the direction from the tube's axis is the better normal.
#: Measured on Yoga's cloud at noise 0.03 (seed 0, k = 240), against the
#: normal of the true mesh at each point's closest point: 7% of the points
#: are read so, 44% of those within 20 mm of the clean best loop round its
#: limb, and there their normals are off by 16° median instead of 34° (12°
#: instead of 21° elsewhere). Only very noisy clouds (:func:`prepare`'s
#: ``stray_noise``) are read for tubes. Measured and not kept: 0.6 for the
#: roundness (10% of Yoga's points, 15% of the Tweezers', 14% of
#: Fertility's at seed 3) with every cloud read for tubes: the Tweezers'
#: clean best loop was lost at noise 0.03 in two seeds of 3–5 instead of
#: one, and Fertility's at noise 0.01 in two instead of one.
TUBE_ROUNDNESS = 0.7
TUBE_ELONGATION = 0.7


def project_to_planes(points: np.ndarray, k: int, tubes: bool = False) -> tuple:
    """Denoised points (n, 3) and unoriented normals (n, 3): every point
    moved along the normal onto the best-fit plane of its k nearest
    neighbours (one step of a moving-least-squares projection, which
    divides Gaussian noise by about √k and flattens curvature below the
    neighbourhood's width). With ``tubes``, where the neighbourhood is a
    piece of a thin tube (:data:`TUBE_ROUNDNESS`, :data:`TUBE_ELONGATION`)
    the normal is the point's direction from the tube's axis instead."""
    points = np.asarray(points, dtype=np.float64)
    out, normals = np.empty_like(points), np.empty_like(points)
    for s, centroid, vals, vecs, _ in _principal_axes(points, int(min(k, len(points)))):
        p = points[s:s + len(vals)]
        # a contiguous copy, not the strided view: with the view, last-bit
        # differences downstream changed which loops noisy plans rank first
        # (measured: the Tweezers at 0.03 0.0262 → 0.0251, Tucano at 0.01)
        n = vecs[:, :, 0].copy()
        out[s:s + len(n)] = p - np.einsum("ij,ij->i", p - centroid, n)[:, None] * n
        normals[s:s + len(n)] = _tube_normals(p, centroid, vals, vecs, n) if tubes else n
    return out, normals


def _tube_normals(p: np.ndarray, centroid: np.ndarray, vals: np.ndarray, vecs: np.ndarray,
                  plane: np.ndarray) -> np.ndarray:
    """Normals (m, 3) of points p (m, 3): their unit direction from the axis
    (the largest principal axis through the centroid) of neighbourhoods
    that are pieces of a thin tube, the plane normals (m, 3) elsewhere."""
    tube = (vals[:, 0] > TUBE_ROUNDNESS * vals[:, 1]) & (vals[:, 1] < TUBE_ELONGATION * vals[:, 2])
    axis = vecs[:, :, 2]
    away = p - centroid
    away -= np.einsum("ij,ij->i", away, axis)[:, None] * axis
    length = np.linalg.norm(away, axis=1)
    tube &= length > 1e-12
    out = plane.copy()
    out[tube] = away[tube] / length[tube, None]
    return out


def undo_shrinkage(points: np.ndarray, normals: np.ndarray, k: int, sample: int = 2000,
                   seed: int = 0) -> np.ndarray:
    """Denoised points (n, 3) moved back out along their unit normals
    (n, 3) by the shrinkage of :func:`project_to_planes` with k neighbours.

    Projection onto the neighbourhood plane moves a point of a curved part
    towards the inside of its curve (the plane of a cap lies under it), so
    a denoised cloud is thinner than the object: by 0.2–0.4 mm on a sphere
    of radius 20–50 mm with 1–2 mm noise, by up to 3 mm on Tucano's beak at
    noise 0.01 of its size. The shift a second projection with the same k
    would make measures it; it is taken at ``sample`` seeded random points
    and averaged, for each point, over those among its k nearest (a point's
    own shift is mostly the noise left: RMS 2.8 → 3.4 mm on Fertility at
    noise 0.03; and the sample makes it ten times cheaper than projecting
    every point again, 0.1 s instead of 0.8 s for 20,000 points and k = 240).
    Returns the moved points (n, 3).
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    k = int(min(k, len(points)))
    rows = np.random.default_rng(seed).choice(len(points), size=min(sample, len(points)), replace=False)
    _, centroid, plane, _, _ = next(_neighbourhoods(points, k, points[rows], chunk=len(rows)))
    offset = np.einsum("ij,ij->i", points[rows] - centroid, plane)
    shift = -offset * np.einsum("ij,ij->i", plane, normals[rows])  # along each sample's own normal
    among = max(1, round(k * len(rows) / len(points)))
    _, nearest = cKDTree(points[rows]).query(points, k=among, workers=-1)
    return points - shift[nearest.reshape(len(points), -1)].mean(axis=1)[:, None] * normals


#: Stray-point filter (:func:`stray_points`): neighbours whose mean
#: distance is the point's spread, its robust z-score limit and passes.
STRAY_NEIGHBOURS = 30
STRAY_Z = 2.0
STRAY_PASSES = 3
#: Floor of the spread's scale, as a fraction of its median: on the noisy
#: benchmark clouds (0.03 of the size) the spread varies by 13–17% of its
#: median (1.4826 × MAD); an evenly sampled cloud varies far less, and
#: without the floor the edges of a sheet would be taken for strays.
STRAY_MIN_SCALE = 0.15


def stray_points(points: np.ndarray, k: int = STRAY_NEIGHBOURS, z: float = STRAY_Z,
                 passes: int = STRAY_PASSES) -> np.ndarray:
    """Mask (n,) of the points (n, 3) that denoising left off the surface.

    A point's spread is its mean distance to its k nearest neighbours; a
    point whose spread is more than z robust standard deviations (1.4826 ×
    the median absolute deviation, at least :data:`STRAY_MIN_SCALE` of the
    median) above the median is a stray, and the test is repeated
    ``passes`` times on the points left (strays shield each other). This
    is PCL's and Open3D's statistical outlier removal with a median instead
    of the mean, so that the strays do not set their own threshold. Like
    every such filter it also takes points on an open edge, whose
    neighbourhoods are one-sided (4% of an evenly sampled square, all
    within five samples of its edge; none inside): the planner runs it only
    on clouds noisy enough for strays to matter
    (:data:`cageloop.planner.pipeline.NOISE_WARNING_FRACTION`).

    Why: on a cloud with Gaussian noise of half r (0.03 of the size of the
    benchmark models), plane projection leaves a few percent of the points
    8–14 mm off the surface, where their neighbourhood (18 mm across)
    spans more than one part; the fit then closes passages round them
    (Kitten: a loop 5.5 mm from the true mesh for r − voxel = 7.4 mm). Three
    passes at z = 2 remove 3–14% of such a cloud and 90–100% of the points
    more than 8 mm off (Fertility, seed 0: 678 → 68; RMS distance from the
    true surface 3.5 → 2.8 mm), so fewer passages are closed:
    ``benchmarks/noise.py`` at 0.03–0.07 (docs/results/noise.md has the table).
    """
    points = np.asarray(points, dtype=np.float64)
    keep = np.ones(len(points), dtype=bool)
    for _ in range(passes):
        rows = np.flatnonzero(keep)
        if len(rows) <= 4 * k:
            break
        dist = cKDTree(points[rows]).query(points[rows], k=k + 1, workers=-1)[0]
        spread = dist[:, 1:].mean(axis=1)
        median = np.median(spread)
        scale = max(1.4826 * np.median(np.abs(spread - median)), STRAY_MIN_SCALE * median)
        keep[rows[spread - median > z * scale]] = False
    return ~keep


def orient_toward_viewpoints(points: np.ndarray, normals: np.ndarray, viewpoints: np.ndarray,
                             view: np.ndarray | None = None) -> np.ndarray:
    """Normals (n, 3) flipped so each faces its view point.

    ``view`` (n,) gives the index into ``viewpoints`` (v, 3) of the sensor
    that recorded each point; without it each point uses the nearest view
    point (right for most points of a scan, not for all: :func:`prepare`
    then prefers propagation)."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    if view is None:
        view = np.argmin(np.linalg.norm(points[:, None, :] - vps[None, :, :], axis=2), axis=1)
    facing = np.einsum("ni,ni->n", vps[np.asarray(view)] - points, normals)
    return np.where((facing < 0)[:, None], -normals, normals)


def orient_by_propagation(points: np.ndarray, normals: np.ndarray, k: int = 10, with_parts: bool = False):
    """Consistently oriented normals (n, 3), outward, by Hoppe et al.'s
    minimum-spanning-tree propagation (1992) over the k-nearest-neighbour
    graph with weights 1 − |nᵢ·nⱼ|.

    In every connected part of the graph the point farthest from the
    cloud's centre gets the normal pointing away from the centre, and the
    sign travels along the tree from there (flip where nᵢ·nⱼ < 0). With
    ``with_parts`` it also returns the label (n,) of each point's part."""
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64).copy()
    n = len(points)
    k = int(min(k + 1, n))
    _, idx = cKDTree(points).query(points, k=k)
    rows = np.repeat(np.arange(n), k - 1)
    cols = idx[:, 1:].ravel()
    weight = 1.0 - np.abs(np.einsum("ij,ij->i", normals[rows], normals[cols])) + 1e-6
    graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)  # symmetric: an edge if either is a neighbour of the other
    tree = minimum_spanning_tree(graph)
    tree = tree + tree.T
    parts, label = connected_components(tree, directed=False)
    centre = points.mean(axis=0)
    far = np.linalg.norm(points - centre, axis=1)
    flip = np.zeros(n, dtype=bool)
    for part in range(parts):
        members = np.nonzero(label == part)[0]
        seed = members[np.argmax(far[members])]
        flip[seed] = np.dot(normals[seed], points[seed] - centre) < 0
        order, pred = breadth_first_order(tree, seed, directed=False, return_predecessors=True)
        agree = np.einsum("ij,ij->i", normals[order[1:]], normals[pred[order[1:]]]) >= 0
        for i, p, same in zip(order[1:].tolist(), pred[order[1:]].tolist(), agree.tolist()):
            flip[i] = flip[p] if same else not flip[p]
    oriented = np.where(flip[:, None], -normals, normals)
    return (oriented, label) if with_parts else oriented


@dataclass
class Prepared:
    """A cloud made ready for the offset fit (:func:`prepare`).

    Attributes
    ----------
    points : (n, 3) float
        Denoised points (projected onto their neighbourhood planes).
    normals : (n, 3) float
        Unit normals, outward / toward the view points.
    neighbours : int
        Neighbourhood size used, points.
    normals_from : str
        ``"file"``, ``"viewpoints"``, ``"outside"`` (propagation, then
        checked point by point against the empty space outside the cloud:
        :mod:`cageloop.cloud.outside`) or ``"propagation"``.
    two_sided : (n,) bool or None
        Points on sheets with empty space on both sides (thin parts of a
        cloud without view points); the offset surface lies on both sides.
        None when the normals came from the file or the view points.
    noise : float
        The cloud's noise before denoising, metres (:func:`noise_level`).
    kept : (n,) bool or None
        Which of the cloud's points remain after the stray-point filter
        (:func:`stray_points`); None when it did not run (all remain).
    """

    points: np.ndarray
    normals: np.ndarray
    neighbours: int
    normals_from: str
    two_sided: np.ndarray | None = None
    noise: float = 0.0
    kept: np.ndarray | None = None


def prepare(cloud: Cloud, neighbours: int | None = None, seed: int = 0,
            stray_noise: float | None = None) -> Prepared:
    """Denoise a checked cloud and give it oriented normals.

    The neighbourhood size is ``neighbours`` or chosen from the cloud's own
    noise (:func:`neighbourhood_size`); every point is projected onto its
    neighbourhood plane (:func:`project_to_planes`). When the noise exceeds
    ``stray_noise`` (metres; None: never), neighbourhoods that are pieces
    of thin tubes take their normals from the tube's axis, the points
    denoising left off the surface are dropped (:func:`stray_points`) and
    ``kept`` (n,) says which of the cloud's points remain. Normals are the
    cloud's own when it has them, otherwise the planes' normals oriented
    toward the view points when known, else by propagation corrected by the
    empty space outside the cloud (:func:`orient_without_views`).
    """
    k = neighbours or neighbourhood_size(cloud.points, seed=seed)
    noise = noise_level(cloud.points, k, seed=seed)
    very_noisy = stray_noise is not None and noise > stray_noise
    points, normals = project_to_planes(cloud.points, k, tubes=very_noisy)
    kept = None
    if very_noisy:
        kept = ~stray_points(points)
        points, normals, cloud = points[kept], normals[kept], _subset(cloud, kept)
    ready = _oriented(cloud, points, normals, k)
    ready.noise, ready.kept = noise, kept
    return ready


def _subset(cloud: Cloud, rows: np.ndarray) -> Cloud:
    """The cloud's points (and their normals and views) at the rows (mask or indices)."""
    pick = lambda a: None if a is None else a[rows]
    return Cloud(cloud.points[rows], pick(cloud.normals), cloud.viewpoints, pick(cloud.view), cloud.source,
                 cloud.support)


def _oriented(cloud: Cloud, points: np.ndarray, normals: np.ndarray, k: int) -> Prepared:
    """Denoised points (n, 3) with normals oriented as :func:`prepare` says."""
    if cloud.normals is not None:
        return Prepared(points, np.asarray(cloud.normals, dtype=np.float64), k, "file")
    if cloud.viewpoints is not None and cloud.view is not None:
        return Prepared(points, orient_toward_viewpoints(cloud.points, normals, cloud.viewpoints, cloud.view),
                        k, "viewpoints")
    if cloud.viewpoints is not None:  # view points without per-point views: they settle the overall sign
        normals = orient_by_propagation(points, normals)
        toward = orient_toward_viewpoints(points, normals, cloud.viewpoints)
        if np.einsum("ij,ij->i", toward, normals).mean() < 0:
            normals = -normals
        return Prepared(points, normals, k, "propagation")
    normals, part = orient_by_propagation(points, normals, with_parts=True)
    normals, two_sided, how = orient_without_views(points, normals, part)
    return Prepared(points, normals, k, how, two_sided)


#: A cloud without an inside is read as a sheet (two-sided) when at least
#: this fraction of its points have empty space on both sides.
SHEET_FRACTION = 0.5


def orient_without_views(points: np.ndarray, propagated: np.ndarray, part: np.ndarray | None = None) -> tuple:
    """Normals (n, 3), two-sided mask (n,) and how they were found, for a
    cloud (n, 3) that says nothing of its sensors, from normals (n, 3)
    oriented by propagation (:func:`orient_by_propagation`; ``part`` (n,)
    labels its parts, None: one part), checked against the empty space
    around the cloud (:mod:`cageloop.cloud.outside`).

    When the cloud encloses an inside, each part of the propagation takes
    the sign most of its decided points ask for (the propagation alone
    turned Tucano inside out from one wrong seed: 93% of its normals
    flipped at noise 0.01; after this 7%), and then
    every decided point its own sign. Points on sheets with empty space on
    both sides are two-sided. A cloud that encloses nothing but is a sheet
    at most of its points (a thin object such as tweezers under noise) has
    those points two-sided and keeps the propagated signs. Otherwise (a
    partial cloud) the propagated normals stand.
    """
    from ..cloud.outside import classify_sides

    part = np.zeros(len(points), dtype=np.int64) if part is None else np.asarray(part, dtype=np.int64)
    sides = classify_sides(points, propagated)
    if not sides.enclosed:
        if sides.both_outside.mean() >= SHEET_FRACTION:
            return propagated, sides.two_sided, "outside"
        return propagated, np.zeros(len(points), dtype=bool), "propagation"
    one_sided = sides.decided & ~sides.two_sided
    votes = np.bincount(part[one_sided], weights=np.where(sides.flip[one_sided], 1.0, -1.0),
                        minlength=part.max() + 1)
    flip = (votes > 0)[part]  # the part's majority wants the other sign
    flip[one_sided] = sides.flip[one_sided]
    return np.where(flip[:, None], -propagated, propagated), sides.two_sided, "outside"


# ---------------------------------------------------------------- closing what no sensor saw

def far_field_constraints(points: np.ndarray, count: int = 300, factor: float = 1.5,
                          fraction: float = 0.7) -> tuple:
    """Extra values of the offset field (:func:`cageloop.surface.offset.fit_offset_field`,
    ``constraints``) far outside a cloud, so that S_r closes where no sensor
    saw the surface.

    Without them the RBF's linear part decides the sign of f far away: under
    a torus scanned from above, f stays below r down to the grid's edge and
    no loop can pass under the tube (measured). ``count`` points on a sphere
    ``factor`` times the bounding sphere of the points (n, 3), centred on
    their box, each with ``fraction`` of its distance to the nearest point:
    less than the distance itself, so where samples are missing the fit
    closes the surface outside them rather than inside (with 1.0 the unseen
    underside of a two-view torus closed 5 mm inside the true surface).

    Returns (points (count, 3), values (count,)), metres.
    """
    points = np.asarray(points, dtype=np.float64)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, radius = (lo + hi) / 2, factor * np.linalg.norm(hi - lo) / 2
    i = np.arange(count) + 0.5
    polar = np.arccos(1 - 2 * i / count)
    azimuth = np.pi * (1 + 5**0.5) * i
    far = centre + radius * np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                                             np.cos(polar)])
    return far, fraction * cKDTree(points).query(far)[0]


def shadow_constraints(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray, depths,
                       count: int = 2000, seed: int = 0, support: np.ndarray | None = None) -> tuple:
    """Extra values of the offset field just behind the surfaces a scan saw,
    where no other sensor saw empty space: the unseen side of an object is
    assumed solid to those depths rather than guessed by the fit.

    A two-camera scan from above never sees undersides; the RBF then closes
    them with a flatter surface that lies inside the true one by several
    millimetres (measured on Kitten's tail: loops 6 mm from the true mesh
    for r = 12.5 mm). For ``count`` evenly spread points x of view c, points
    x + t·u (u the unit ray from c's view point through x, t in ``depths``,
    metres) get f = −t·cos θ (θ between u and the surface's normal,
    estimated from the local plane), unless another view saw them as empty:
    its own returns in that direction (within three times its angular
    point spacing) lie farther away, or it has none there (the point is
    outside its silhouette). With the `support` plane (4,) the object
    rests on, points below it are not solid object and get no value.

    Returns (points (m, 3), values (m,)), metres; empty arrays without views.
    """
    from ..surface.offset import spread_subset

    points = np.asarray(points, dtype=np.float64)
    view = np.asarray(view, dtype=np.int64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    chosen = spread_subset(points, min(count, len(points)), seed)
    normals = estimate_normals(points, NORMAL_NEIGHBOURS)[chosen]
    maps = view_maps(points, view, vps)
    out_p, out_v = [], []
    x, c_of = points[chosen], view[chosen]
    ray = x - vps[c_of]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", ray, normals))
    for t in depths:
        s = x + t * ray
        keep = ~seen_empty(s, maps, vps, t, own=c_of, support=support)
        if support is not None:
            keep &= s @ support[:3] - support[3] >= 0
        out_p.append(s[keep])
        out_v.append(-t * cos[keep])
    if not out_p:
        return np.zeros((0, 3)), np.zeros(0)
    return np.vstack(out_p), np.concatenate(out_v)


def view_maps(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray) -> list:
    """What each view of a scan saw: per view point (k, 3), a k-d tree of
    the unit directions to its returns among `points` (n, 3) (None with
    fewer than two), their ranges (metres) and the median angular spacing of
    neighbouring returns (radians)."""
    maps = []
    for c in range(len(viewpoints)):
        own = points[view == c] - viewpoints[c]
        ranges = np.linalg.norm(own, axis=1)
        dirs = own / np.maximum(ranges, 1e-300)[:, None]
        tree = cKDTree(dirs) if len(dirs) > 1 else None
        pitch = float(np.median(tree.query(dirs, k=2)[0][:, 1])) if tree is not None else 0.0
        maps.append((tree, ranges, pitch))
    return maps


def seen_empty(query: np.ndarray, maps: list, viewpoints: np.ndarray, margin, own=None,
               support: np.ndarray | None = None) -> np.ndarray:
    """Whether some view saw each query point (m, 3) as empty (m,) bool: its
    return in that direction (within three times its angular spacing) lies
    farther than the point plus `margin` (metres, scalar or (m,)), or it has
    none there (the point is outside its silhouette). `own` (m,) int: the
    view not to ask for each point (its own), or None to ask every view.
    With a `support` plane (4,) (:attr:`Cloud.support`) a ray sees no
    farther than where it meets the plane: its table returns were dropped,
    and nothing beyond them was seen."""
    query = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    margin = np.broadcast_to(np.asarray(margin, dtype=np.float64), (len(query),))
    empty = np.zeros(len(query), dtype=bool)
    for c, (tree, ranges, pitch) in enumerate(maps):
        ask = np.ones(len(query), dtype=bool) if own is None else own != c
        if tree is None or not ask.any():
            continue
        rows = np.nonzero(ask)[0]
        to = query[rows] - viewpoints[c]
        dist = np.linalg.norm(to, axis=1)
        gap, nearest = tree.query(to / dist[:, None], distance_upper_bound=3 * pitch)
        hit = np.isfinite(gap)
        reach = np.full(len(rows), np.inf)
        reach[hit] = ranges[nearest[hit]]
        if support is not None:
            reach = np.minimum(reach, plane_range(viewpoints[c], to / dist[:, None], support))
        empty[rows[reach > dist + margin[rows]]] = True
    return empty


def plane_range(origin: np.ndarray, directions: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Distance (m,) from ``origin`` (3,) along the unit ``directions``
    (m, 3) to the plane (4,) (unit normal, offset), inf for rays that do not
    meet it ahead."""
    toward = directions @ plane[:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane[3] - origin @ plane[:3]) / toward
    return np.where(np.isfinite(t) & (t > 0), t, np.inf)


def free_space_bounds(points: np.ndarray, view: np.ndarray, viewpoints: np.ndarray, noise: float = 0.0,
                      cells: int = 48, band=(0.02, 0.12), support: np.ndarray | None = None) -> tuple:
    """Lower bounds of the distance to the object where the scan's cameras
    saw empty space: the object lies inside the cells no view saw through,
    so a cell that a view saw through is at least as far from its surface as
    from those cells.

    A scan from above sees nothing under an object, and the fit closes the
    unseen side far below it: the 21.5 mm thick pliers were a blob 50 mm
    thick in their fit, with no neck left for a loop, though the cameras'
    rays passed under their edges without a return. Cells (``cells`` along
    the longest extent of `points` (n, 3), over their box grown by
    ``band[1]`` of it) that some view saw through (:func:`seen_empty`,
    margin 1.5 cells and three times the cloud's `noise`, metres: a noisy
    return beyond the surface does not see through the object's skin) get
    the distance to the nearest cell that none did,
    less half a cell's diagonal; those with a bound within ``band``
    (fractions of the extent) are returned, in grid order. The fit uses the
    bounds it breaks (:func:`cageloop.surface.offset.fit_surface_offset`).

    With the `support` plane (4,) the scan rests on, no ray sees beyond it
    (:func:`seen_empty`), so the space under a resting object stays closed,
    and the object lies above it: cells more than half a cell below the
    plane count as empty too (the object's unseen underside ends at the
    table, not wherever the fit closes it).

    Returns (points (m, 3), bounds (m,)), metres; empty arrays without views.
    """
    from scipy.ndimage import distance_transform_edt

    points = np.asarray(points, dtype=np.float64)
    vps = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    if len(vps) == 0:
        return np.zeros((0, 3)), np.zeros(0)
    extent = float(np.ptp(points, axis=0).max())
    voxel = extent / cells
    lo = points.min(axis=0) - band[1] * extent - voxel
    shape = tuple(int(k) for k in np.ceil((points.max(axis=0) + band[1] * extent + voxel - lo) / voxel) + 1)
    axes = [lo[a] + voxel * np.arange(shape[a]) for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    maps = view_maps(points, np.asarray(view, dtype=np.int64), vps)
    empty = seen_empty(centres, maps, vps, 1.5 * voxel + 3 * noise, support=support)
    if support is not None:
        empty |= centres @ support[:3] - support[3] < -0.5 * voxel
    empty = empty.reshape(shape)
    bound = (distance_transform_edt(empty) * voxel - 0.5 * math.sqrt(3) * voxel).reshape(-1)
    pick = np.nonzero(empty.reshape(-1) & (bound >= band[0] * extent) & (bound <= band[1] * extent))[0]
    return centres[pick], bound[pick]
