"""The plan's JSON document (schema ``cageloop.plan/3``): how loops, grasps
and the scene are written, and the document moved to the input's frame
or renamed (:func:`document_in_frame`). :meth:`cageloop.planner.pipeline.Plan.to_dict`
assembles it; ``cageloop view`` and ``cageloop simulate --plan`` read it."""

from __future__ import annotations

import json

import numpy as np

from ..core.errors import CageloopInputError
from .gripper import Gripper
from .ros import OBJECT_FRAME, restamp, transform_matrix, transform_stamped
from .scene import APPROACH, Scene

SCHEMA = "cageloop.plan/3"


FRAMES = ("world", "file")


#: The name (``frame_id``) of each frame in the stamped poses when none is
#: given: the input's scaled frame is not the object's own frame
#: (``object``, whose transform the plan gives) but the frame the file's
#: coordinates are in.
DEFAULT_FRAME_IDS = {"world": "world", "file": "object_file"}


#: Schemas whose documents the readers (``cageloop view``, ``simulate
#: --plan``, :func:`document_in_frame`) take.
READABLE_SCHEMAS = ("cageloop.plan/1", "cageloop.plan/2", SCHEMA)


def check_frame_id(frame_id) -> None:
    """Refuse a frame name tf2 would not take: empty, with spaces or
    control characters, starting with '/', or the object's own frame's
    name (:data:`cageloop.planner.ros.OBJECT_FRAME`). None: the default name."""
    if frame_id is None:
        return
    if (not isinstance(frame_id, str) or not frame_id or not frame_id.isprintable()
            or any(c.isspace() for c in frame_id)):
        raise CageloopInputError(f"frame-id must be a frame name without spaces, got {frame_id!r}")
    if frame_id.startswith("/"):
        raise CageloopInputError(f"frame-id must not start with '/' (tf2 refuses such names), got {frame_id!r}")
    if frame_id == OBJECT_FRAME:
        raise CageloopInputError(f"frame-id '{OBJECT_FRAME}' names the object's own frame "
                                 "(object_transform_stamped.child_frame_id): give the frame the poses are in")


def document_in_frame(doc: dict, frame: str, frame_id: str | None = None) -> dict:
    """The plan document `doc` with its loops, base points, grasp poses and
    support plane in `frame`: ``"world"`` (the frame ``object.transform``
    maps the input's scaled frame to) or ``"file"`` (the input's scaled
    frame); ``frame`` records which. ``object.bounds`` and the obstacles'
    bounds stay the world's (axis-aligned there). The stamped poses
    (schema ``cageloop.plan/3``) are recomputed in that frame and headed
    `frame_id`; None: the document's own ``frame_id`` when it is in
    `frame` already, else :data:`DEFAULT_FRAME_IDS` of `frame`."""
    if frame not in FRAMES:
        raise CageloopInputError(f"frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    check_frame_id(frame_id)
    now = doc.get("frame", "world")
    if now == frame:
        out = dict(doc, frame=frame)
    else:
        transform = np.asarray(doc["object"]["transform"], float)
        move = transform if frame == "world" else np.linalg.inv(transform)
        out = dict(moved_document(doc, move), frame=frame)
        if "object_transform_stamped" in out:  # exactly, not through its rounded quaternion
            stamped = out["object_transform_stamped"]
            out["object_transform_stamped"] = transform_stamped(transform if frame == "world" else np.eye(4),
                                                                stamped["header"]["frame_id"], OBJECT_FRAME)
    if "frame_id" not in doc:  # an older schema: no stamped poses to name
        return out
    name = frame_id or (doc["frame_id"] if now == frame else DEFAULT_FRAME_IDS[frame])
    return out if name == out["frame_id"] and now == frame else renamed_document(out, name)


def renamed_document(doc: dict, frame_id: str) -> dict:
    """A copy of the plan document (schema ``cageloop.plan/3``) whose
    stamped poses and object transform are headed `frame_id`."""
    out = json.loads(json.dumps(doc))
    out["frame_id"] = frame_id
    out["object_transform_stamped"]["header"]["frame_id"] = frame_id
    for loop in out["loops"]:
        g = loop.get("grasp")
        if g and "pose_stamped" in g:
            for key in ("pose_stamped", "pregrasp_pose_stamped"):
                g[key]["header"]["frame_id"] = frame_id
    return out


def moved_document(doc: dict, move: np.ndarray) -> dict:
    """A copy of the plan document with every position and direction moved
    by the rigid transform `move` (4, 4)."""
    rotation, shift = move[:3, :3], move[:3, 3]
    point = lambda p: rounded(np.asarray(p, float) @ rotation.T + shift)  # noqa: E731
    vector = lambda v: rounded(np.asarray(v, float) @ rotation.T)  # noqa: E731
    pose = lambda m: rounded(move @ np.asarray(m, float))  # noqa: E731
    out = json.loads(json.dumps(doc))
    if out["base_points"]["points"]:
        out["base_points"]["points"] = point(out["base_points"]["points"])
    support = out.get("scene", {}).get("support")
    if support is not None:
        normal = rotation @ np.asarray(support[:3], float)
        out["scene"]["support"] = rounded(np.append(normal, support[3] + normal @ shift))
    for loop in out["loops"]:
        loop["points"] = point(loop["points"])
        for key in ("critical_point", "base_point"):
            if key in loop:
                loop[key] = point(loop[key])
        g = loop.get("grasp")
        if g:
            g["origin"] = point(g["origin"])
            for key in ("dir1", "dir2", "normal"):
                g[key] = vector(g[key])
            g["pose"], g["pregrasp_pose"] = pose(g["pose"]), pose(g["pregrasp_pose"])
            g["approach"]["direction"] = vector(g["approach"]["direction"])
            restamp(g, out.get("frame_id", ""))
    stamped = out.get("object_transform_stamped")
    if stamped is not None:
        out["object_transform_stamped"] = transform_stamped(move @ transform_matrix(stamped),
                                                            stamped["header"]["frame_id"], stamped["child_frame_id"])
    return out


def scene_dict(scene: Scene) -> dict:
    """The scene of a plan for the JSON: the support plane (4,) or None,
    the obstacles' names and bounds (world frame, metres), the margin and
    the approach distance."""
    return {"support": None if scene.support is None else rounded(scene.support),
            "obstacles": [{"name": o.name, "bounds": rounded(o.mesh.bounds)} for o in scene.obstacles],
            "margin": number(scene.margin), "approach": number(APPROACH)}


def number(x: float) -> float:
    return float(f"{float(x):.9g}")


def rounded(a) -> list:
    """Nested lists of floats rounded to 1e-7 m (0.1 µm): stable bytes."""
    return np.round(np.asarray(a, dtype=float), 7).tolist()


def loop_dict(loop, hand: Gripper, frame_id: str = "world") -> dict:
    out = {
        "points": rounded(loop.points),
        "length": number(loop.length),
        "stable": bool(loop.stable),
        "support": int(loop.support),
        "critical": "maximum" if loop.from_maximum else "saddle",
        "clearance": None if np.isnan(loop.clearance) else number(loop.clearance),
        "repaired": bool(loop.repaired),
        "rope": None if loop.rope is None else {"holds": bool(loop.rope["holds"]),
                                                "length": number(loop.rope["length"]),
                                                "reason": loop.rope["reason"]},
    }
    out["stability_probe"] = None if loop.probe is None else {
        k: None if loop.probe[k] is None else [number(v) for v in loop.probe[k]] for k in ("small", "girth", "half")}
    if loop.critical is not None:
        out["critical_point"] = rounded(loop.critical)
        out["base_point"] = rounded(loop.base)
    if loop.grasp is not None:
        out["feasible"] = bool(loop.grasp.feasible)
        out["reach"] = number(loop.reach)
        out["unseen"] = bool(loop.unseen)
        out["score"] = number(loop.score)
        out["score_terms"] = {k: number(v) for k, v in loop.score_terms.items()}
        out["margin"] = None if np.isnan(loop.margin) else number(loop.margin)
        out["grasp"] = loop.grasp.to_dict(hand, frame_id)
    return out
