"""The grasps a trial may execute (:class:`Candidate`), from a plan made in
this process or from a plan's JSON document, in the object's rest frame
(:mod:`cageloop.sim.trials`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from ..core.errors import CageloopInputError
from ..planner.gripper import Gripper, HandPose
from ..planner.report import READABLE_SCHEMAS


@dataclass
class Candidate:
    """One grasp to execute, in the object's rest frame.

    pose : (4, 4) hand frame (columns Dir1, Dir2, n, origin)
    pregrasp, wrapped : HandPose (wrapped None: close like the BH8, coupled)
    """

    index: int
    pose: np.ndarray
    pregrasp: HandPose
    wrapped: HandPose | None
    length: float = float("nan")
    feasible: bool = True
    score: float = float("nan")
    points: np.ndarray | None = None
    label: str = ""
    reason: str = ""

    def describe(self) -> dict:
        out = {"index": int(self.index), "label": self.label, "feasible": bool(self.feasible)}
        if math.isfinite(self.length):
            out["length"] = round(float(self.length), 6)
        if math.isfinite(self.score):
            out["score"] = round(float(self.score), 6)
        return out

    def moved(self, transform: np.ndarray) -> "Candidate":
        """The same grasp after a rigid motion (4×4) of the object."""
        pts = None if self.points is None else self.points @ transform[:3, :3].T + transform[:3, 3]
        return Candidate(self.index, transform @ self.pose, self.pregrasp, self.wrapped, self.length,
                         self.feasible, self.score, pts, self.label, self.reason)


def candidates_from_plan(plan, method: str, transform: np.ndarray) -> list:
    """Candidates (rest frame) from a cageloop.Plan made in the frame that
    `transform` maps to the rest frame."""
    out = []
    for i, loop in enumerate(plan.loops):
        g = loop.grasp
        if g is None:
            continue
        out.append(Candidate(i, transform @ g.pose, g.pregrasp, g.wrapped, float(loop.length), bool(g.feasible),
                             float(loop.score), loop.points @ transform[:3, :3].T + transform[:3, 3],
                             f"{method} loop {i}", g.reason))
    return order_candidates(out, method)


def order_candidates(cands: list, method: str) -> list:
    if method == "surface":  # blind to the finger thickness: by score alone
        return sorted(cands, key=lambda c: (c.score if math.isfinite(c.score) else math.inf, c.length))
    return cands


#: How far (a fraction of the object's longest extent) a plan's recorded
#: bounds may lie from the simulated object's: a scan's plan sees a few
#: millimetres less of the object, another object or --size is far off.
PLAN_BOUNDS_TOLERANCE = 0.1


def plan_transform(doc: dict) -> np.ndarray:
    """(4, 4) from the input's scaled frame to the plan's world frame
    (``object.transform``; the identity for plans that record none)."""
    try:
        t = np.asarray(doc["object"]["transform"], float).reshape(4, 4)
    except (KeyError, TypeError, ValueError):
        return np.eye(4)
    if not np.isfinite(t).all() or not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-6):
        raise CageloopInputError("the plan's object.transform is not a rigid transform")
    return t


def check_plan_object(doc: dict, obj) -> None:
    """Refuse a plan JSON whose ``object.bounds`` (2, 3), metres in the
    input frame, are not those of `obj` (a
    :class:`cageloop.sim.trials.SimObject`; within
    :data:`PLAN_BOUNDS_TOLERANCE`): it was made for another object, or at
    another ``--size``."""
    try:
        recorded = np.asarray(doc["object"]["bounds"], float).reshape(2, 3)
    except (KeyError, TypeError, ValueError):
        return  # a hand-written plan without bounds: nothing to compare
    if not np.isfinite(recorded).all():
        return
    # back to the input frame, then into the plan's world frame
    vertices = trimesh.transform_points(obj.mesh.vertices, plan_transform(doc) @ np.linalg.inv(obj.rest))
    bounds = np.array([vertices.min(axis=0), vertices.max(axis=0)])
    off = float(np.abs(recorded - bounds).max())
    if off > PLAN_BOUNDS_TOLERANCE * float(np.ptp(bounds, axis=0).max()):
        fmt = lambda b: "(" + ", ".join(f"{v:.3f}" for v in b.reshape(-1)) + ")"  # noqa: E731
        raise CageloopInputError(
            f"the plan was made for another object or size: its bounds {fmt(recorded)} m are {1000 * off:.0f} mm "
            f"from this object's {fmt(bounds)} m (give the plan's input and the same --size)")


def candidates_from_json(doc: dict, hand: Gripper, transform: np.ndarray, method: str = "cageloop") -> list:
    """Candidates from a ``cageloop plan`` JSON document (input frame)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("loops"), list):
        raise CageloopInputError("the plan JSON has no 'loops' list (is it the output of 'cageloop plan'?)")
    if doc.get("schema", READABLE_SCHEMAS[-1]) not in READABLE_SCHEMAS:  # a hand-written plan may give none
        raise CageloopInputError(f"the plan JSON's schema is {doc['schema']!r}, "
                                 f"not one of {', '.join(READABLE_SCHEMAS)}")
    name = (doc.get("gripper") or {}).get("name")
    if name is not None and name != hand.name:
        raise CageloopInputError(f"the plan was made for gripper '{name}', not '{hand.name}'")
    out = []
    names = [f.name for f in hand.finger_layout]
    for i, loop in enumerate(doc["loops"]):
        try:
            g = loop["grasp"]
            pose = np.asarray(g["pose"], float)
            if pose.shape != (4, 4) or not np.isfinite(pose).all():
                raise ValueError("pose is not a 4×4 matrix of numbers")
            poses = []
            for key in ("pregrasp", "wrapped"):
                hp = g[key]
                poses.append(HandPose(float(hp["spread"]), [tuple(float(a) for a in hp["fingers"][n]) for n in names]))
            pts = np.asarray(loop.get("points", []), float).reshape(-1, 3)
        except (KeyError, TypeError, ValueError) as exc:
            raise CageloopInputError(f"loop {i} of the plan JSON is malformed: {exc}") from None
        out.append(Candidate(i, transform @ pose, poses[0], poses[1], float(loop.get("length", math.nan)),
                             bool(loop.get("feasible", g.get("feasible", True))), float(loop.get("score", math.nan)),
                             pts @ transform[:3, :3].T + transform[:3, 3] if len(pts) else None, f"{method} loop {i}",
                             str(g.get("reason", ""))))
    if not out:
        raise CageloopInputError("the plan JSON has no loop with a grasp to simulate")
    return order_candidates(out, method)
