"""The whole pipeline (stages 1–8 of the design notes) behind one call.

>>> import cageloop
>>> p = cageloop.plan("fertility.obj", gripper="bh8-282", size=0.20)
>>> p.loops[0].points.shape, p.loops[0].length
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from .errors import CageloopInputError
from .gripper import Gripper, load_gripper
from .load import Surface, load_surface
from .loops import LoopParams, find_loops
from .offset import OffsetField, fit_offset_field
from .progress import Progress
from .sampling import BasePoints
from .sampling import base_points as choose_base_points
from .space import GraspingSpace, build_grasping_space

SCHEMA = "cageloop.plan/1"
SURFACE_SAMPLES = 20000


@dataclass
class PlanOptions:
    """Options of :func:`plan` that shape the result (recorded in the JSON)."""

    resolution: int = 50
    base_points: int = 500
    seed: int = 0
    max_loops: int = 10
    rbf_centres: int = 1000

    def validate(self) -> None:
        checks = (("resolution", 8, 1000), ("base_points", 1, 100000), ("max_loops", 1, 10000),
                  ("rbf_centres", 20, 20000), ("seed", 0, 2**63 - 1))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not lo <= v <= hi:
                raise CageloopInputError(f"{name.replace('_', '-')} must be a whole number from {lo} to {hi}, got {v!r}")


@dataclass
class Plan:
    """Result of :func:`plan`.

    Attributes
    ----------
    loops : list of cageloop.loops.Loop
        Best first; each has ``points`` (k, 3) metres in the scaled input
        frame and ``length`` (m).
    object : cageloop.load.Surface
    gripper : Gripper
    options : PlanOptions
    offset : OffsetField
    space : GraspingSpace
    bases : BasePoints
    counts : dict
        Saddles, maxima, raw, collapsed, distinct and stable loops.
    timings : dict
        Seconds per stage.
    message : str
    """

    loops: list
    object: Surface
    gripper: Gripper
    options: PlanOptions
    offset: OffsetField
    space: GraspingSpace
    bases: BasePoints
    counts: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    message: str = ""

    def to_dict(self, timings: bool = True) -> dict:
        """The JSON document as a dict (schema ``cageloop.plan/1``)."""
        doc = {
            "schema": SCHEMA,
            "input": {"source": self.object.source, "kind": self.object.kind},
            "object": {
                "scale": _num(self.object.scale),
                "bounds": _round(self.object.bounds),
                "watertight": bool(self.object.watertight),
            },
            "gripper": {
                "name": self.gripper.name,
                "finger_radius": self.gripper.finger_radius,
                "finger_length": self.gripper.finger_length,
                "fingers": self.gripper.fingers,
            },
            "options": {k: int(v) for k, v in self.options.__dict__.items()},
            "offset": {"centres": int(len(self.offset.centres)),
                       "accuracy": {k: _num(v) for k, v in self.offset.accuracy.items()}},
            "space": {"shape": [int(n) for n in self.space.shape], "voxel": _num(self.space.spacing),
                      "voxels": self.space.voxel_count, "hull_planes": int(len(self.space.hull))},
            "base_points": {"candidates": self.bases.candidates, "dropped_concave": self.bases.dropped,
                            "used": int(self.counts.get("bases_used", 0))},
            "counts": {k: int(v) for k, v in self.counts.items()},
            "message": self.message,
            "loops": [_loop_dict(l) for l in self.loops],
        }
        if timings:
            doc["timings"] = {k: round(v, 4) for k, v in self.timings.items()}
            doc["timings"]["total"] = round(self.total_seconds, 4)
        return doc

    @property
    def total_seconds(self) -> float:
        """Wall time of the whole plan (stage timings without their sub-steps)."""
        return sum(v for k, v in self.timings.items() if ":" not in k)

    def to_json(self, timings: bool = True) -> str:
        """The CLI's JSON output."""
        return json.dumps(self.to_dict(timings), indent=1) + "\n"


def _num(x: float) -> float:
    return float(f"{float(x):.9g}")


def _round(a) -> list:
    """Nested lists of floats rounded to 1e-7 m (0.1 µm): stable bytes."""
    return np.round(np.asarray(a, dtype=float), 7).tolist()


def _loop_dict(loop) -> dict:
    return {
        "points": _round(loop.points),
        "length": _num(loop.length),
        "stable": bool(loop.stable),
        "support": int(loop.support),
        "critical": "maximum" if loop.from_maximum else "saddle",
    }


def plan(source, gripper: str | Gripper = "bh8-282", finger_radius: float | None = None,
         finger_length: float | None = None, size: float | None = None, resolution: int = 50,
         base_points: int = 500, seed: int = 0, max_loops: int = 10, rbf_centres: int = 1000,
         progress: bool = False) -> Plan:
    """Plan caging loops for an object and a gripper.

    Parameters
    ----------
    source : str, path or trimesh.Trimesh
        Mesh file (OBJ, PLY, STL, OFF, GLB), mesh, or bundled shape name.
    gripper : str or Gripper
        Built-in profile name (``bh8-282``), profile file, or Gripper.
    finger_radius, finger_length : float, optional
        Override the profile's r and h (metres).
    size : float, optional
        Scale the object so its longest extent is this many metres.
    resolution : int
        Voxels along the longest axis of the box of S_r.
    base_points : int
        Base points on S_r before the curvature filter.
    seed : int
        Seed of every random choice; same seed, same result.
    max_loops : int
        Keep at most this many distinct loops, best first.
    rbf_centres : int
        Surface samples used as RBF centres.
    progress : bool
        Show progress on stderr.

    Returns
    -------
    Plan
    """
    options = PlanOptions(resolution, base_points, seed, max_loops, rbf_centres)
    options.validate()
    hand = gripper if isinstance(gripper, Gripper) else load_gripper(gripper)
    hand = hand.with_overrides(finger_radius, finger_length)
    prog = Progress(progress)
    with prog.stage("load"):
        obj = load_surface(source, size, SURFACE_SAMPLES, seed)
        pts, nrm = obj.points, obj.normals
    with prog.stage("offset surface"):
        f = fit_offset_field(pts, nrm, hand.finger_radius, min(rbf_centres, SURFACE_SAMPLES // 4), seed)
    with prog.stage("grasping space"):
        space = build_grasping_space(f, obj.bounds, resolution)
    with prog.stage("base points"):
        bases = choose_base_points(f, pts, nrm, options.base_points, seed)
    with prog.stage("loops", total=len(bases.points)):
        search = find_loops(space, bases.points, hand.finger_length, LoopParams(), progress=prog.update)
    loops = search.loops[:max_loops]
    timings = dict(prog.timings)
    timings.update({f"loops: {k}": v for k, v in search.timings.items()})
    return Plan(loops, obj, hand, options, f, space, bases, search.stats, timings,
                _message(loops, search.stats, hand))


def _message(loops: list, counts: dict, hand: Gripper) -> str:
    if loops:
        kind = "stable" if loops[0].stable else "unstable (no stable loop exists)"
        return f"{len(loops)} caging loop(s); the shortest is {loops[0].length:.4f} m, {kind}"
    if counts.get("bases_used", 0) == 0:
        return "no base point lies in the grasping space: the object may be too small for the grid"
    return (f"no caging loop fits the hand: none of length at most 4h = {4 * hand.finger_length:.3f} m "
            f"keeps clearance r = {hand.finger_radius:.4f} m")
