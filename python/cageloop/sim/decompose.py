"""Convex decomposition of an object for the physics simulator (stage 11).

MuJoCo collides the convex hull of each mesh geom, so a non-convex object
(a mug's handle, Fertility's holes) enters the simulation as a set of convex
parts. We use CoACD (approximate convex decomposition, Wei et al. 2022) and
keep its result on disk, keyed by the sha256 of the vertices, faces and
parameters, under ``$CAGELOOP_CACHE/coacd`` (default
``~/.cache/cageloop/coacd``).

A caging grasp through a handle is meaningless if the decomposition fills
the hole, so every decomposition comes with its fidelity:

* ``volume_error``: (volume of the union of the parts − mesh volume) / mesh
  volume (positive: the parts fill space the object does not);
* ``symmetric_volume_error``: volume of the symmetric difference / mesh volume;
* ``hausdorff``: the Hausdorff distance (metres) between the mesh surface and
  the outer surface of the union of the parts (both sampled, KD-trees; a
  part's face that lies on or in another part is inside the union, not its
  surface), and ``mean_distance`` the mean of the two one-sided mean
  distances;
* ``probes``: segments that must stay free (a segment through a handle's
  hole); a probe that meets a part is *blocked*. When a probe is blocked the
  decomposition is redone with a lower CoACD threshold (finer parts).

A convex object (mesh volume within 0.5 % of its hull's) is one part: no
decomposition.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, cKDTree

#: CoACD settings: threshold (concavity) tried in this order until every
#: probe is free; the search is lighter than CoACD's defaults (50 MCTS
#: iterations, 10 nodes, resolution 1000: ~10 s for the mug instead of ~45 s).
#: ``preprocess_mode`` "auto" is replaced by :func:`coacd_options` per mesh.
THRESHOLDS = (0.05, 0.03, 0.02)
COACD_OPTIONS = {"mcts_iterations": 50, "mcts_nodes": 10, "resolution": 1000, "max_ch_vertex": 128,
                 "preprocess_mode": "auto", "seed": 0}
CONVEX_TOLERANCE = 0.005
FIDELITY_SAMPLES = 20000
#: Metres: a part's surface point this close to or inside another part is
#: inside the union (:func:`outer_surface_samples`).
OUTER_SURFACE_MARGIN = 0.0005


@dataclass
class Decomposition:
    """Convex parts of an object.

    Attributes
    ----------
    parts : list of (vertices (n, 3), faces (m, 3))
        Convex hulls, metres, in the object's frame.
    fidelity : dict
        See the module docstring; also ``parts``, ``threshold``,
        ``convex`` (True: no decomposition was needed), ``preprocess``
        (CoACD's ``preprocess_mode``, :func:`coacd_options`), ``cached``,
        ``seconds``.
    """

    parts: list
    fidelity: dict = field(default_factory=dict)

    def hull_equations(self) -> list:
        """Face planes (k, 4) per part: inside where ``A @ p + b <= 0``."""
        return [ConvexHull(v).equations for v, _ in self.parts]

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points (n, 3) lie inside some part (grown by `margin`)."""
        points = np.asarray(points, float).reshape(-1, 3)
        inside = np.zeros(len(points), bool)
        for eq in self.hull_equations():
            inside |= (points @ eq[:, :3].T + eq[:, 3] <= margin).all(axis=1)
        return inside


def cache_dir() -> Path:
    """Folder of cached decompositions (``$CAGELOOP_CACHE/coacd``)."""
    root = os.environ.get("CAGELOOP_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "cageloop"
    return base / "coacd"


def content_key(mesh: trimesh.Trimesh, threshold: float, options: dict) -> str:
    """sha256 of vertices, faces and CoACD parameters."""
    import coacd

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.asarray(mesh.vertices, np.float64)).tobytes())
    h.update(np.ascontiguousarray(np.asarray(mesh.faces, np.int64)).tobytes())
    h.update(json.dumps({"threshold": threshold, **options, "coacd": getattr(coacd, "__version__", "")},
                        sort_keys=True).encode())
    return h.hexdigest()


def is_convex(mesh: trimesh.Trimesh, tolerance: float = CONVEX_TOLERANCE) -> bool:
    """Mesh volume within `tolerance` (relative) of its convex hull's."""
    if not mesh.is_watertight or mesh.volume <= 0:
        return False
    return mesh.convex_hull.volume <= mesh.volume * (1.0 + tolerance)


def coacd_options(mesh: trimesh.Trimesh) -> dict:
    """:data:`COACD_OPTIONS` for `mesh`: a mesh trimesh finds to be a closed
    volume (watertight, consistently wound) is decomposed as it is
    (``preprocess_mode`` "off"); any other goes through CoACD's own check
    ("auto"), which remeshes it on a grid of ``preprocess_resolution`` (50)
    cells along its extent. Why: CoACD's check remeshed the pliers, which
    trimesh finds closed, and the 5 mm cells thickened their 11 mm bars and
    closed the finger holes' narrow ends (parts' volume +41.6% of the mesh's,
    mean distance 2.2 mm; without the remesh +10.0%, 1.3 mm). Every other
    object of the grasp benchmark decomposes to the same parts either way."""
    options = dict(COACD_OPTIONS)
    if options.get("preprocess_mode") == "auto" and mesh.is_volume:
        options["preprocess_mode"] = "off"
    return options


def run_coacd(mesh: trimesh.Trimesh, threshold: float, options: dict | None = None,
              use_cache: bool = True, notify=None) -> tuple:
    """CoACD parts of a mesh, from the cache when there: (parts, cached).
    `options` default to :func:`coacd_options` of the mesh; `notify(text)`
    is called before a decomposition that is not cached runs (it can take
    half a minute)."""
    options = dict(coacd_options(mesh) if options is None else options)
    key = content_key(mesh, threshold, options)
    path = cache_dir() / f"{key}.npz"
    if use_cache and path.is_file():
        try:
            data = np.load(path)
            n = int(data["count"])
            return [(data[f"v{i}"], data[f"f{i}"]) for i in range(n)], True
        except (OSError, KeyError, ValueError):
            pass  # a broken cache entry: recompute
    import coacd

    if notify is not None:
        notify(f"decomposing the object into convex parts (CoACD, concavity {threshold:g}; cached in {cache_dir()})")
    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)),
                             threshold=threshold, **options)
    parts = [(np.asarray(v, float), np.asarray(f, np.int64)) for v, f in result]
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            arrays = {"count": np.array(len(parts))}
            for i, (v, f) in enumerate(parts):
                arrays[f"v{i}"], arrays[f"f{i}"] = v, f
            tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez_compressed(tmp, **arrays)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only cache folder only costs time
    return parts, False


def decompose(mesh: trimesh.Trimesh, probes=(), thresholds=THRESHOLDS, options: dict | None = None,
              use_cache: bool = True, seed: int = 0, notify=None) -> Decomposition:
    """Convex parts of `mesh` with their fidelity.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, metres.
    probes : sequence of (a (3,), b (3,))
        Segments that must stay free of parts (through the object's holes);
        the threshold is lowered until they are (or the last threshold).
    thresholds : sequence of float
        CoACD concavity thresholds to try, coarsest first.
    notify : callable, optional
        ``notify(text)`` before each decomposition that is not cached.
    """
    start = time.perf_counter()
    if is_convex(mesh):
        hull = mesh.convex_hull
        dec = Decomposition([(np.asarray(hull.vertices, float), np.asarray(hull.faces, np.int64))])
        dec.fidelity = fidelity(mesh, dec, probes, seed)
        dec.fidelity.update(convex=True, threshold=None, cached=False,
                            seconds=round(time.perf_counter() - start, 3))
        return dec
    dec = None
    options = dict(coacd_options(mesh) if options is None else options)
    for threshold in thresholds:
        parts, cached = run_coacd(mesh, threshold, options, use_cache, notify)
        dec = Decomposition(parts)
        dec.fidelity = fidelity(mesh, dec, probes, seed)
        dec.fidelity.update(convex=False, threshold=threshold, cached=cached,
                            preprocess=options.get("preprocess_mode"))
        if not dec.fidelity["probes_blocked"]:
            break
    dec.fidelity["seconds"] = round(time.perf_counter() - start, 3)
    return dec


def union_mesh(dec: Decomposition) -> trimesh.Trimesh:
    """The union of the parts as one mesh (manifold3d booleans)."""
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in dec.parts]
    if len(hulls) == 1:
        return hulls[0]
    return trimesh.boolean.union(hulls, engine="manifold")


def outer_surface_samples(dec: Decomposition, count: int, seed: int = 0,
                          margin: float = OUTER_SURFACE_MARGIN) -> np.ndarray:
    """About `count` points (k, 3), metres, on the outer surface of the
    union of the parts: area-weighted samples of every part's hull, less
    those inside another part grown by `margin`. CoACD's parts meet on
    shared cut planes; sampled as surface, those faces deep inside the
    object made Kitten's Hausdorff distance 29.9 mm where no part reaches
    more than 3.4 mm out of the mesh."""
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in dec.parts]
    areas = np.array([h.area for h in hulls])
    equations = dec.hull_equations()
    rng = np.random.default_rng(seed)
    kept = []
    for i, hull in enumerate(hulls):
        n = max(1, int(round(count * areas[i] / areas.sum())))
        pts = trimesh.sample.sample_surface(hull, n, seed=int(rng.integers(2**31)))[0]
        inside = np.zeros(len(pts), bool)
        for j, eq in enumerate(equations):
            if j != i:
                inside |= (pts @ eq[:, :3].T + eq[:, 3] <= margin).all(axis=1)
        kept.append(pts[~inside])
    return np.vstack(kept)


def probe_points(a, b, spacing: float = 0.001) -> np.ndarray:
    """Points along a segment, `spacing` apart."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def fidelity(mesh: trimesh.Trimesh, dec: Decomposition, probes=(), seed: int = 0) -> dict:
    """Volume and surface errors of a decomposition against the mesh, and
    which probes it blocks (see the module docstring)."""
    union = union_mesh(dec)
    out = {"parts": len(dec.parts)}
    if mesh.is_watertight and mesh.volume > 0:
        vm, vu = float(mesh.volume), float(union.volume)
        try:
            vi = float(trimesh.boolean.intersection([union, mesh], engine="manifold").volume)
        except Exception:  # noqa: BLE001 (a degenerate boolean: report what we can)
            vi = float("nan")
        out.update(mesh_volume=vm, parts_volume=vu, volume_error=(vu - vm) / vm,
                   symmetric_volume_error=(vu + vm - 2 * vi) / vm)
    rng = np.random.default_rng(seed)
    a = trimesh.sample.sample_surface(mesh, FIDELITY_SAMPLES, seed=int(rng.integers(2**31)))[0]
    b = outer_surface_samples(dec, FIDELITY_SAMPLES, seed=int(rng.integers(2**31)))
    ab = cKDTree(b).query(a)[0]
    ba = cKDTree(a).query(b)[0]
    out["hausdorff"] = float(max(ab.max(), ba.max()))
    out["mean_distance"] = float(0.5 * (ab.mean() + ba.mean()))
    out["size"] = float(np.ptp(mesh.bounds, axis=0).max())
    blocked = [i for i, (p, q) in enumerate(probes) if dec.contains(probe_points(p, q)).any()]
    out["probes"] = len(probes)
    out["probes_blocked"] = blocked
    return out


def mug_hole_probe(height: float = 0.10, radius: float = 0.04, handle=(0.03, 0.007), scale: float = 1.0):
    """Segment through the middle of the generated mug's handle hole (along
    y, at mid-height, half way between the wall and the ring's inner edge):
    see :func:`cageloop.io.shapes.mug`."""
    core, tube = handle
    x = 0.5 * (radius + radius + core / 3 + core - tube)
    half = 2 * tube + 0.01
    return (np.array([x, -half, 0.0]) * scale, np.array([x, half, 0.0]) * scale)
