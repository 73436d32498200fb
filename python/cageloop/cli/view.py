"""``cageloop view PLAN.json --png FILE --html FILE``: the pictures of a
saved plan.

The JSON (schema ``cageloop.plan/3``) holds the loops, their grasps (pose
and joint angles), the base points and what is needed to rebuild the rest:
the input path (``input.source``) and its scale (``object.scale``), the
gripper (name, r, h) and the options (seed, resolution, RBF centres). The
object is reloaded from the source and scaled; S_r is re-fitted exactly as
the planner fitted it (:func:`cageloop.surface.offset.fit_offset_field` and
:func:`cageloop.stages.space.build_grasping_space` with the recorded r, resolution,
centres and seed: deterministic, so it is the planner's S_r; for a
``grasping_space: surface`` plan, at the baseline's smaller offset); loops
and hands come from the JSON, not from a new search.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from ..core.errors import CageloopInputError
from ..planner.gripper import GRIPPER_MAP_HELP

SCHEMA = "cageloop.plan/3"
#: Older plans are drawn too: /2 (no stamped poses, which the pictures do
#: not use) and /1 (no ``object.transform``: the input's frame).
SCHEMAS = ("cageloop.plan/1", "cageloop.plan/2", SCHEMA)


def add_view_command(sub) -> None:
    """``cageloop view``."""
    p = sub.add_parser("view", help="draw a saved plan: a PNG figure and/or an interactive HTML page")
    p.add_argument("plan", metavar="PLAN.json", help="plan JSON written by 'cageloop plan --out'")
    p.add_argument("--png", metavar="FILE", help="write a figure (three views) to this PNG file")
    p.add_argument("--html", metavar="FILE", help="write a self-contained interactive page to this HTML file")
    p.add_argument("--gripper", metavar="PROFILE",
                   help="profile (.toml/.json) or MJCF/URDF hand of the plan's hand, when it is not a built-in one")
    p.add_argument("--gripper-map", metavar="FILE", help=GRIPPER_MAP_HELP)
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(run=run_view)


def run_view(args) -> int:
    """Read the plan, rebuild its scene, write the pictures."""
    from ..io.files import check_outputs, check_picture_targets

    if args.png is None and args.html is None:
        raise CageloopInputError("nothing to draw: give --png FILE and/or --html FILE")
    check_outputs({"--png": args.png, "--html": args.html}, inputs=(args.plan,))
    check_picture_targets(args.png, args.html)
    doc = read_plan(args.plan)
    scene = scene_from_document(doc, args.plan, args.gripper, args.gripper_map)
    from ..viz.pictures import write_pictures

    write_pictures(scene, png=args.png, html=args.html)
    if not args.quiet:
        written = ", ".join(t for t in (args.png, args.html) if t)
        print(f"cageloop: drew {len(scene.loops)} loop(s) of '{args.plan}' to {written}", file=sys.stderr)
    return 0


# ---------------------------------------------------------------- reading


def read_plan(path: str) -> dict:
    """The plan document of a JSON file, its schema and fields checked."""
    file = Path(path)
    if not file.is_file():
        raise CageloopInputError(f"cannot read plan '{path}': {'is a directory' if file.is_dir() else 'no such file'}")
    try:
        doc = json.loads(file.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise CageloopInputError(f"cannot read plan '{path}': not a text file") from None
    except json.JSONDecodeError as exc:
        raise CageloopInputError(f"cannot read plan '{path}': not JSON ({exc.msg} at line {exc.lineno})") from None
    except OSError as exc:
        raise CageloopInputError(f"cannot read plan '{path}': {exc.strerror}") from None
    if not isinstance(doc, dict):
        raise CageloopInputError(f"invalid plan '{path}': the JSON holds a {type(doc).__name__}, not a plan object")
    if doc.get("schema") not in SCHEMAS:
        raise CageloopInputError(f"invalid plan '{path}': schema is {doc.get('schema')!r}, "
                                 f"expected one of {', '.join(SCHEMAS)}")
    check_document(doc, path)
    if doc.get("frame", "world") != "world":
        from ..planner.report import document_in_frame

        recorded_rotation(doc, path)  # checked before it is used
        doc = document_in_frame(doc, "world")
    return doc


def _get(doc: dict, dotted: str, path: str):
    """doc['a']['b'] for 'a.b'; a one-line error naming the field if absent."""
    value = doc
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            raise CageloopInputError(f"invalid plan '{path}': field {dotted} is missing")
        value = value[key]
    return value


def _positive(doc: dict, dotted: str, path: str) -> float:
    v = _get(doc, dotted, path)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
        raise CageloopInputError(f"invalid plan '{path}': {dotted} must be a positive number, got {v!r}")
    return float(v)


def _whole(doc: dict, dotted: str, path: str) -> int:
    v = _get(doc, dotted, path)
    if not isinstance(v, int) or isinstance(v, bool) or v < 0:
        raise CageloopInputError(f"invalid plan '{path}': {dotted} must be a whole number, got {v!r}")
    return v


def _array(value, shape: tuple, label: str, path: str) -> np.ndarray:
    """A finite float array of `shape` (-1: any length ≥ 1) from JSON lists."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = None
    ok = (a is not None and a.ndim == len(shape) and np.isfinite(a).all()
          and all(s == -1 and n >= 1 or s == n for s, n in zip(shape, a.shape)))
    if not ok:
        want = " × ".join("k" if s == -1 else str(s) for s in shape)
        what = f"a {want} array of finite numbers" if shape else "a finite number"
        raise CageloopInputError(f"invalid plan '{path}': {label} must be {what}")
    return a


def check_document(doc: dict, path: str) -> None:
    """Raise CageloopInputError (one line) unless the fields the pictures
    need are present and well formed."""
    if not isinstance(_get(doc, "input.source", path), str):
        raise CageloopInputError(f"invalid plan '{path}': input.source must be a path")
    for key in ("object.scale", "gripper.finger_radius", "gripper.finger_length"):
        _positive(doc, key, path)
    offset = doc.get("offset")
    if offset is not None and not isinstance(offset, dict):
        raise CageloopInputError(f"invalid plan '{path}': offset must be an object")
    if offset is not None and "r" in offset:
        _positive(doc, "offset.r", path)
    for key in ("options.resolution", "options.rbf_centres", "options.seed"):
        _whole(doc, key, path)
    if doc.get("grasping_space", "embedding") not in ("embedding", "surface"):
        raise CageloopInputError(f"invalid plan '{path}': unknown grasping_space {doc['grasping_space']!r}")
    _array(_get(doc, "object.bounds", path), (2, 3), "object.bounds", path)
    bases = _get(doc, "base_points.points", path)
    if bases:
        _array(bases, (-1, 3), "base_points.points", path)
    loops = _get(doc, "loops", path)
    if not isinstance(loops, list):
        raise CageloopInputError(f"invalid plan '{path}': loops must be a list")
    for k, loop in enumerate(loops):
        if not isinstance(loop, dict):
            raise CageloopInputError(f"invalid plan '{path}': loops[{k}] is not an object")
        _array(_get(loop, "points", path), (-1, 3), f"loops[{k}].points", path)
        if "length" in loop:
            _array(loop["length"], (), f"loops[{k}].length", path)
        if "critical_point" in loop:
            _array(loop["critical_point"], (3,), f"loops[{k}].critical_point", path)
        if "grasp" in loop:
            _array(_get(loop, "grasp.pose", path), (4, 4), f"loops[{k}].grasp.pose", path)
            wrapped = _get(loop, "grasp.wrapped", path)
            if not isinstance(wrapped, dict) or not isinstance(wrapped.get("fingers"), dict):
                raise CageloopInputError(f"invalid plan '{path}': loops[{k}].grasp.wrapped has no finger angles")


# ---------------------------------------------------------------- rebuilding


def resolve_source(source: str, plan_path: str) -> str:
    """The input as given when it exists (or is a bundled shape), else the
    same relative path beside the plan file."""
    from ..io.shapes import DEFAULT_OBJECTS

    if source.startswith("<"):
        raise CageloopInputError(f"plan '{plan_path}' was made from an in-memory object ({source}): "
                                 "there is no file to draw it from")
    if Path(source).exists() or source in DEFAULT_OBJECTS:
        return source
    beside = Path(plan_path).resolve().parent / source
    if not Path(source).is_absolute() and beside.exists():
        return str(beside)
    raise CageloopInputError(f"cannot read '{source}', the input of plan '{plan_path}': no such file")


def rebuild_object(doc: dict, plan_path: str):
    """The plan's object (Surface), reloaded from its source and scaled by
    the recorded factor, with the planner's samples (same count and seed).
    Raises when its bounds differ from the recorded ones (file changed)."""
    from ..planner.pipeline import SURFACE_SAMPLES, noisy_above
    from ..surface.load import load_surface

    source = resolve_source(doc["input"]["source"], plan_path)
    seed, scale = doc["options"]["seed"], float(doc["object"]["scale"])
    stray_noise = noisy_above(float(doc["gripper"]["finger_radius"]))  # the strays plan() dropped
    table = recorded_table(doc)
    surface = load_surface(source, None, SURFACE_SAMPLES, seed, stray_noise, support=table)
    if scale != 1.0:
        extent = float(np.ptp(surface.bounds, axis=0).max())
        surface = load_surface(source, scale * extent, SURFACE_SAMPLES, seed, stray_noise, support=table)
    surface = placed(surface, doc, plan_path)
    recorded = np.asarray(doc["object"]["bounds"], float)
    gap = float(np.abs(surface.bounds - recorded).max())
    if gap > 1e-6 + 1e-4 * float(np.ptp(recorded, axis=0).max()):
        raise CageloopInputError(f"the object in '{source}' does not match plan '{plan_path}' (bounds differ by "
                                 f"{gap * 1000:.3g} mm): has the input changed since the plan was made?")
    surface.source = doc["input"]["source"]
    return surface


def placed(surface, doc: dict, path: str):
    """The reloaded object turned and put on its table as the planner did
    (:func:`cageloop.planner.pipeline.place` with the recorded options); the turn is
    checked against the recorded ``object.transform``."""
    from ..planner.pipeline import PlanOptions, place

    o = doc["options"]
    if "up" not in o:  # a plan from before --up: the input's frame as it is
        return surface
    options = PlanOptions(gravity=tuple(o["gravity"]), table_height=o.get("table_height"), up=o["up"],
                          fixture=o.get("fixture"), obstacles=tuple(o.get("obstacles") or ()))
    if any(str(ob).startswith("<") for ob in options.obstacles):
        options.obstacles = ()  # in-memory obstacles: not drawn
    options.validate()
    surface, placement = place(surface, options)
    if not np.allclose(placement.rotation, recorded_rotation(doc, path), atol=1e-6):
        raise CageloopInputError(f"the object's resting pose does not match plan '{path}' (object.transform)")
    return surface


def recorded_rotation(doc: dict, path: str) -> np.ndarray:
    """(3, 3): the turn from the input's frame to the plan's world frame
    (``object.transform``; none for plans that record none)."""
    transform = doc["object"].get("transform")
    if transform is None:
        return np.eye(3)
    rotation = _array(transform, (4, 4), "object.transform", path)[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6):
        raise CageloopInputError(f"invalid plan '{path}': object.transform is not a rotation")
    return rotation


def recorded_table(doc: dict):
    """The table the plan was given (``options.table_height`` against its
    gravity), as :meth:`cageloop.planner.pipeline.PlanOptions.table` makes it, or None."""
    from ..planner.pipeline import PlanOptions

    o = doc["options"]
    if o.get("table_height") is None:
        return None
    options = PlanOptions(gravity=tuple(o["gravity"]), table_height=o["table_height"], up=o.get("up", "none"))
    options.validate()
    return options.table(kind=doc.get("input", {}).get("kind", "mesh"))


def rebuild_offset(doc: dict, surface):
    """Triangles of S_r (vertices (p, 3) m, faces (q, 3)) re-fitted as the
    planner did: same samples, r, RBF centres, seed and grid resolution."""
    from ..stages.space import build_grasping_space, level_surface
    from ..surface.offset import fit_surface_offset

    o = doc["options"]
    f = fit_surface_offset(surface, field_offset(doc), o["rbf_centres"], o["seed"])
    space = build_grasping_space(f, surface.bounds, o["resolution"])
    return level_surface(space.field, space.origin, space.spacing, space.r)


def field_offset(doc: dict) -> float:
    """The offset (m) the planner fitted f with: ``offset.r`` when the plan
    records it (r, plus a scan's or a given extra clearance), else r, or the
    surface-loop baseline's fraction of r when the plan says
    ``grasping_space: surface``."""
    recorded = (doc.get("offset") or {}).get("r")  # checked by check_document
    if recorded is not None:
        return float(recorded)
    r = float(doc["gripper"]["finger_radius"])
    space = doc.get("grasping_space", "embedding")
    if space == "embedding":
        return r
    if space == "surface":
        from ..planner.pipeline import SURFACE_OFFSET_FRACTION

        return r * SURFACE_OFFSET_FRACTION
    raise CageloopInputError(f"invalid plan: unknown grasping_space {space!r}")


def rebuild_gripper(doc: dict, profile: str | None = None, mapping: str | None = None):
    """The plan's hand: the built-in profile of its name (or `profile`,
    an MJCF or URDF hand with its `mapping`) with the recorded r and h."""
    from ..planner.hands import load_gripper

    g = doc["gripper"]
    name = profile or str(g.get("name", ""))
    try:
        hand = load_gripper(name, mapping)
    except CageloopInputError as exc:
        raise CageloopInputError(
            f"cannot rebuild the plan's hand: {exc}; give its profile with --gripper FILE") from None
    return hand.with_overrides(finger_radius=float(g["finger_radius"]), finger_length=float(g["finger_length"]))


def scene_from_document(doc: dict, path: str, profile: str | None = None, mapping: str | None = None):
    """The Scene of a checked plan document (see the module docstring);
    `profile` and `mapping` as :func:`rebuild_gripper`'s."""
    from ..viz.pictures import Scene, default_title, scene_loops

    hand = rebuild_gripper(doc, profile, mapping)
    loops = scene_loops(doc, hand, path)
    surface = rebuild_object(doc, path)
    mesh = surface.mesh
    bases = np.asarray(doc["base_points"]["points"] or np.zeros((0, 3)), float).reshape(-1, 3)
    return Scene(default_title(doc["input"]["source"], hand.name), surface.points,
                 None if mesh is None else np.asarray(mesh.vertices, float),
                 None if mesh is None else np.asarray(mesh.faces, np.int64),
                 rebuild_offset(doc, surface), bases, loops, hand.finger_radius, hand.finger_length,
                 field_offset(doc), surface.support, np.asarray(doc["options"]["gravity"], float))
