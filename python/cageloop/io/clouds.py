"""Point-cloud files: reading, writing and checking clouds.

File formats (chosen by the extension, checked against the content):

- PLY (``.ply``), ascii, binary_little_endian or binary_big_endian, with or
  without normals (``nx ny nz``). A PLY whose header declares faces is a
  mesh and is read by :func:`cageloop.io.meshes.load_mesh` instead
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

Reading checks the file, not the values: :func:`check_cloud` refuses too
few points, non-finite values and flat clouds. What is done with a cloud
(normals, denoising, the table, what no sensor saw) is :mod:`cageloop.cloud`.

Units are those of the file (metres in the pipeline); arrays are float64.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import CageloopInputError
from .files import check_input_file, write_atomically
from .meshes import CLOUD_TYPES, check_magnitude, check_spans

#: The most points (or PLY vertices) a cloud file may declare: 20 M points are
#: 480 MB of float64 coordinates before normals, neighbourhoods and the grid.
MAX_POINTS = 20_000_000
#: LZF expands at most about 88-fold (a 3-byte back reference copies up to
#: 264 bytes); a header claiming more is not a PCL file.
LZF_MAX_RATIO = 90

#: Point-cloud file types: extension -> format name.
CLOUD_FORMATS = {".ply": "PLY", ".pcd": "PCD", ".xyz": "XYZ", ".npy": "NPY"}

#: Fewest points accepted: normal estimation needs a neighbourhood of
#: :data:`cageloop.cloud.normals.NORMAL_NEIGHBOURS` points, and the offset
#: surface of fewer points has no detail at any size where a loop could be
#: found.
MIN_POINTS = 100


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
        its cameras saw through (:func:`cageloop.cloud.constraints.free_space_bounds`) without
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

    def subset(self, rows: np.ndarray) -> "Cloud":
        """The cloud's points (and their normals and views) at the rows (mask or indices)."""
        pick = lambda a: None if a is None else a[rows]  # noqa: E731
        return Cloud(self.points[rows], pick(self.normals), self.viewpoints, pick(self.view), self.source,
                     self.support)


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


def is_cloud_file(source) -> bool:
    """Whether ``source`` is a path to a point-cloud file: ``.xyz``, ``.pcd``,
    ``.npy``, or a ``.ply`` whose header declares no faces. Raises
    CageloopInputError for a ``.ply`` whose header cannot be read."""
    if not isinstance(source, (str, os.PathLike)):
        return False
    path = Path(source)
    ext = path.suffix.lower()
    if ext in CLOUD_TYPES:
        return True
    if ext == ".ply" and path.is_file():
        return not ply_has_faces(path)
    return False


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
