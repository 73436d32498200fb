"""The whole pipeline (stages 1–8 of the design notes) behind one call.

Example, on the bundled torus (a mesh or cloud file, with ``size=`` in
metres, works the same)::

    import cageloop
    p = cageloop.plan("torus", gripper="bh8-282", seed=0)
    print(p.message)        # one line: loops found, feasible, the best's length
    p.loops[0].points       # (k, 3) metres, the best loop (the first point not repeated)
    p.loops[0].grasp.pose_stamped(p.gripper)   # its hand's pose, geometry_msgs/PoseStamped-shaped
    p.loops[0].grasp.joint_state(p.gripper)    # its joint targets, sensor_msgs/JointState-shaped
    p.to_json()             # the CLI's JSON document

The package exports :func:`plan` as ``cageloop.plan`` (the module is
``cageloop.planner.pipeline``, so no module shadows the function); its helpers
import by name (``from cageloop.planner.pipeline import reachable``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from threadpoolctl import threadpool_limits

from .. import _core
from ..cloud.normals import undo_shrinkage
from ..cloud.outside import solid_centroid
from ..cloud.table import FindTable
from ..core.errors import MAX_SEED, CageloopInputError, is_finite_number, is_whole_number
from ..core.progress import Progress
from ..io.clouds import is_cloud_file
from ..io.files import compact_json
from ..stages.loops import LoopParams, find_loops, min_loop_length, survives
from ..stages.sampling import BasePoints
from ..stages.sampling import base_points as choose_base_points
from ..stages.space import GraspingSpace, above_support, build_grasping_space, level_surface
from ..stages.verify import ObjectClearance, measure_clearances, verify_loops
from ..surface.load import Surface, load_surface
from ..surface.offset import FitParams, OffsetField, fit_surface_offset
from .grasp import ObjectDistance, configure
from .grasp import SCENE_TURNS
from .gripper import Gripper
from .hands import load_gripper
from .ranking import DEFAULT_WEIGHTS, NOISY_CLOUD_WEIGHTS, loop_terms, parse_gravity, parse_weights, score
from .report import (
    DEFAULT_FRAME_IDS, SCHEMA, check_frame_id, document_in_frame, loop_dict, number, rounded, scene_dict,
)
from .ros import OBJECT_FRAME, transform_stamped
from .scene import UP_AXES, Scene, check_up, file_type_of, load_obstacles, rest_rotation

SURFACE_SAMPLES = 20000
GRASPING_SPACES = ("embedding", "surface")
#: the surface-loop baseline: loops at this fraction of r from the surface,
#: in a shell this many voxels thick (blind to the finger thickness, like
#: the surface-constrained methods of the paper's Fig. 7)
SURFACE_OFFSET_FRACTION = 0.2
#: Extra clearance of the loops from a scan's fit, a fraction of the
#: object's size (extra_scan_clearance).
SCAN_CLEARANCE_FRACTION = 0.01
SURFACE_SHELL_VOXELS = 2.0
#: A cloud whose noise (cageloop.cloud.normals.noise_level) exceeds this fraction of
#: the finger radius gets a warning, and its stray points are dropped before
#: the fit (cageloop.cloud.stray.stray_points). benchmarks/noise.py at r = 12.5 mm: every
#: model kept its clean best loop at estimated noise 1.1–2.5 mm (≤ 0.2 r);
#: at 3.5–5.8 mm (≥ 0.28 r) Yoga lost its loop round a limb 6 mm in radius
#: in two seeds of three (before the stray filter, the smoothing-off, the
#: rough offsets rule and the support weighting, Fertility and the Tweezers
#: lost or misranked theirs too).
NOISE_WARNING_FRACTION = 0.25
#: A noisy cloud's fit keeps a passage (a hole, a gap between parts) when it
#: leaves about this many times the cloud's noise beside the finger on each
#: side. ``benchmarks/noise.py --slack`` (tori, six seeds): holes with 2.5 mm
#: of slack kept at σ = 1 mm, lost at 2 mm and more; 4.5 mm kept at 2 mm,
#: half the time at 3 mm; 6.5 and 8.5 mm kept in 5 or 6 seeds of 6 up to 6 mm.
SLACK_PER_NOISE = 2.0
#: When no loop fits and the cloud's noise exceeds this fraction of r (but
#: not NOISE_WARNING_FRACTION, which warns anyway), the message says the
#: noise may have closed the passages (SLACK_PER_NOISE).
NO_LOOP_NOISE_FRACTION = 0.1
#: A loop that comes no nearer than this many r to any sample of the object
#: wraps only what the fit guessed where no sensor looked (``unseen``) and
#: is ranked after every other. Measured over the noise benchmark (six
#: models, three seeds, meshes, scans, noise 0.03): 3–15 mm (0.2–1.2 r) for
#: every loop but those round the bulge a two-view scan's fit closes under
#: the unseen bottom, 26–35 mm (2.1–2.8 r), three of them ranked first.
#: Those were held by the grid's floor; since the grid grows under such a
#: bulge (space.grid_for_offset) no scan loop of the benchmark is unseen.
UNSEEN_REACH = 1.5
#: The growths tried by :func:`measure_margins`, fractions of r, smallest
#: first (1, 2, 3, 4 and 6 mm for r = 12.5 mm). A loop's margin is the
#: largest it survives with every smaller one; the largest caps it.
MARGIN_STEPS = (0.08, 0.16, 0.24, 0.32, 0.48)
#: A loop traced with an extra clearance (a scan's, or ``clearance``) must
#: survive the object grown by this fraction of r beyond r + that clearance
#: (the first of MARGIN_STEPS: 1 mm for r = 12.5 mm), else it is not
#: reported (``counts["marginal"]``): a passage
#: that closes at once is one the fit barely opened, and where no camera
#: looked the fit's guess can open one the object does not have. Measured
#: on Kitten's two-view scan at 0.20 m, seed 2 (benchmarks/noise.py): a
#: 0.269 m loop through such a passage, under parts that hid it from both
#: cameras, came 4.5 mm from the true mesh (r − voxel = 7.9 mm; the nearest
#: scan point 13 mm away) and did not survive 1 mm of growth. Of the other
#: loops of the scans of six models, seeds 0–8, three do not either, each
#: its plan's loop nearest the true mesh; no best loop changes.
SCAN_MIN_SLACK = MARGIN_STEPS[0]


@dataclass(frozen=True)
class Tuning:
    """The stages' tuning for one plan (:func:`plan`'s ``tuning``): the
    defaults are the planner's; benchmarks pass others to measure them.
    Not recorded in the plan's JSON.

    Attributes
    ----------
    loops : cageloop.stages.loops.LoopParams
        Tracing, tightening, merging and the stability probe (stages 5–8).
    fit : cageloop.surface.offset.FitParams
        The fit of f (stage 2): smoothing of clouds, free-space terms,
        back offsets.
    free_space : bool or None
        Whether a scan's fit holds to the space its cameras saw empty
        (:func:`cageloop.surface.load.cloud_surface`): None (default) for scans
        that record their table, True for every scan, False for none.
    """

    loops: LoopParams = field(default_factory=LoopParams)
    fit: FitParams = field(default_factory=FitParams)
    free_space: bool | None = None


@dataclass
class PlanOptions:
    """Options of :func:`plan` that shape the result (recorded in the JSON,
    ``tuning`` aside)."""

    resolution: int = 50
    base_points: int = 500
    seed: int = 0
    max_loops: int = 10
    rbf_centres: int = 1000
    gravity: tuple = (0.0, 0.0, -1.0)
    weights: dict = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    margins: bool = False
    min_margin: float | None = None
    table_height: float | None = None
    scan_clearance: float | None = None
    clearance: float | None = None
    up: str = "auto"
    fixture: float | None = None
    obstacles: tuple = ()
    frame_id: str | None = None
    tuning: Tuning = field(default_factory=Tuning)

    def to_dict(self) -> dict:
        d = {k: int(getattr(self, k)) for k in ("resolution", "base_points", "seed", "max_loops", "rbf_centres")}
        d["gravity"] = [float(x) for x in self.gravity]
        d["weights"] = {k: float(v) for k, v in self.weights.items()}
        d["margins"] = bool(self.margins)
        d["min_margin"] = None if self.min_margin is None else float(self.min_margin)
        h = self.table_height
        d["table_height"] = None if h is None else h if h == "auto" else float(h)
        d["scan_clearance"] = None if self.scan_clearance is None else float(self.scan_clearance)
        d["clearance"] = None if self.clearance is None else float(self.clearance)
        d["up"] = self.up
        d["fixture"] = None if self.fixture is None else float(self.fixture)
        d["obstacles"] = [o if isinstance(o, str) else "<mesh>" for o in self.obstacles]
        d["frame_id"] = self.frame_id
        return d

    def validate(self) -> None:
        checks = (("resolution", 8, 1000), ("base_points", 1, 100000), ("max_loops", 1, 10000),
                  ("rbf_centres", 20, 20000), ("seed", 0, MAX_SEED))
        for name, lo, hi in checks:
            v = getattr(self, name)
            if not is_whole_number(v, lo, hi):
                raise CageloopInputError(
                    f"{name.replace('_', '-')} must be a whole number from {lo} to {hi}, got {v!r}")
        self.gravity = tuple(float(x) for x in parse_gravity(self.gravity))
        self.weights = parse_weights(self.weights)
        h = self.table_height
        if h is not None and h != "auto" and not is_finite_number(h):
            raise CageloopInputError(f"table-height must be a finite height (the input's units) or 'auto', got {h!r}")
        for name, c in (("scan-clearance", self.scan_clearance), ("clearance", self.clearance)):
            if c is not None and not (is_finite_number(c) and c >= 0):
                raise CageloopInputError(f"{name} must be a finite number of metres, 0 or more, got {c!r}")
        if self.clearance is not None and self.scan_clearance is not None:
            raise CageloopInputError("give clearance (every input) or scan-clearance (scans), not both")
        self.up = check_up(self.up)
        if self.up == "auto" and self.gravity != (0.0, 0.0, -1.0):
            # a gravity given for the file's own frame: keep that frame, free-floating, as it says
            self.up = "none"
        if self.fixture is not None:
            if not (is_finite_number(self.fixture) and self.fixture >= 0):
                raise CageloopInputError(f"fixture must be a finite height in metres, 0 or more, got {self.fixture!r}")
            if self.table_height is not None:
                raise CageloopInputError("give the table's height or the fixture's, not both")
            if self.up == "none":
                raise CageloopInputError("a fixture holds the object above a table: not with up 'none' (no table)")
        check_frame_id(self.frame_id)
        if not isinstance(self.tuning, Tuning):
            raise CageloopInputError(f"tuning must be a cageloop.Tuning, got {type(self.tuning).__name__}")
        self.obstacles = tuple(self.obstacles or ())
        for o in self.obstacles:
            if not isinstance(o, (str, os.PathLike, trimesh.Trimesh)):
                raise CageloopInputError(f"an obstacle must be a mesh file or a trimesh.Trimesh, got {type(o).__name__}")

    def table(self, kind: str = "cloud"):
        """The table's plane (4,) in the input frame (unit normal against
        gravity, offset ``table_height``), a :class:`cageloop.cloud.table.FindTable`
        for ``"auto"``, or None. For a mesh turned to rest (``up`` not
        ``"none"``, `kind` ``"mesh"``) None: :func:`place` sets it in the
        world frame."""
        if self.table_height is None or (kind == "mesh" and self.up != "none"):
            return None
        up = 0.0 - np.asarray(self.gravity, float)  # 0.0 - : no -0.0
        return FindTable(up) if self.table_height == "auto" else np.append(up, float(self.table_height))


@dataclass
class Plan:
    """Result of :func:`plan`.

    Attributes
    ----------
    loops : list of cageloop.stages.loops.Loop
        Best first; each has ``points`` (k, 3) metres in the scaled input
        frame and ``length`` (m).
    object : cageloop.surface.load.Surface
    gripper : Gripper
    options : PlanOptions
    offset : OffsetField
    space : GraspingSpace
    bases : BasePoints
    warnings : list of str
        What the user should know about the result's reliability (a cloud
        noisier than :data:`NOISE_WARNING_FRACTION` of r); empty when none.
    counts : dict
        Saddles, maxima, raw, collapsed, diverged (given up by tightening:
        :func:`cageloop.stages.loops.tighten`), distinct and stable loops, how many
        slid towards the centre of gravity (``slid``) and the distinct loops
        after the slide (``distinct_after_slide``), and the loops dropped
        because tightening left them outside G_r (``off_space``: a pinch
        narrower than a voxel, see :class:`cageloop.stages.loops.LoopParams`) or
        still moving (``unconverged``: see
        :func:`cageloop.stages.loops.finish_tightening`).
    timings : dict
        Seconds per stage.
    message : str
    unstable : list of cageloop.stages.loops.Loop
        Loops the stability probe dropped because stable ones exist (not
        ranked, not in the JSON), each with its ``probe``
        (:func:`cageloop.stages.loops.probe_stability`): for diagnosing a loop
        that is missing from the plan.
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
    grasping_space: str = "embedding"
    warnings: list = field(default_factory=list)
    unstable: list = field(default_factory=list)
    placement: "Placement | None" = None

    def to_dict(self, timings: bool = True) -> dict:
        """The JSON document as a dict (schema ``cageloop.plan/3``), in the
        world frame, named ``options.frame_id`` (default ``"world"``) in
        the stamped poses."""
        frame_id = self.options.frame_id or DEFAULT_FRAME_IDS["world"]
        placement = self.placement or Placement()
        doc = {
            "schema": SCHEMA,
            "frame": "world",
            "frame_id": frame_id,
            "object_transform_stamped": transform_stamped(placement.transform, frame_id, OBJECT_FRAME),
            "input": {"source": self.object.source, "kind": self.object.kind},
            "object": {
                "scale": number(self.object.scale),
                "transform": rounded(placement.transform),
                "up": self.options.up,
                "pose": placement.how,
                "bounds": rounded(self.object.bounds),
                "watertight": bool(self.object.watertight),
                **({"cloud": {k: number(v) if isinstance(v, float) else v for k, v in self.object.cloud_info.items()}}
                   if self.object.cloud_info else {}),
            },
            "gripper": {
                "name": self.gripper.name,
                "finger_radius": self.gripper.finger_radius,
                "finger_length": self.gripper.finger_length,
                "fingers": self.gripper.fingers,
                "tcp_offset": [float(v) for v in self.gripper.tcp_offset],
                "joints": [j.to_dict() for j in self.gripper.joints],
            },
            "options": self.options.to_dict(),
            "scene": scene_dict(self.placement.scene if self.placement else Scene()),
            "grasping_space": self.grasping_space,
            "offset": {"r": number(self.offset.r), "centres": int(len(self.offset.centres)),
                       **{k: (number(v) if isinstance(v, float) else int(v)) for k, v in self.offset.terms.items()},
                       "accuracy": {k: number(v) for k, v in self.offset.accuracy.items()}},
            "space": {"shape": [int(n) for n in self.space.shape], "voxel": number(self.space.spacing),
                      "voxels": self.space.voxel_count, "hull_planes": int(len(self.space.hull)),
                      "grown": [[int(n) for n in row] for row in self.space.grown]},
            "base_points": {"candidates": self.bases.candidates, "dropped_concave": self.bases.dropped,
                            "used": int(self.counts.get("bases_used", 0)),
                            "points": rounded(self.bases.points)},
            "counts": {k: int(v) for k, v in self.counts.items()},
            "message": self.message,
            "warnings": list(self.warnings),
            "loops": [loop_dict(l, self.gripper, frame_id) for l in self.loops],
        }
        if timings:
            doc["timings"] = {k: round(v, 4) for k, v in self.timings.items()}
            doc["timings"]["total"] = round(self.total_seconds, 4)
        return doc

    @property
    def total_seconds(self) -> float:
        """Wall time of the whole plan (stage timings without their sub-steps)."""
        return sum(v for k, v in self.timings.items() if ":" not in k)

    def to_json(self, timings: bool = True, frame: str = "world") -> str:
        """Exactly the CLI's JSON output (points on one line each); `frame`
        ``"file"`` gives the loops and poses in the input's scaled frame
        (:func:`document_in_frame`). Either frame is named
        ``options.frame_id`` when given, else as :data:`DEFAULT_FRAME_IDS` says."""
        doc = document_in_frame(self.to_dict(timings), frame, self.options.frame_id)
        return compact_json(json.dumps(doc, indent=1) + "\n")


def single_blas_thread(func):
    """Run `func` with one BLAS thread. The work that matters is Rust's
    (rayon, all cores); OpenBLAS threads left spinning after a numpy call
    take cores from it (measured: Fertility at 50³, 2.2 s → 1.7 s)."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with threadpool_limits(1, user_api="blas"):
            return func(*args, **kwargs)
    return wrapper


@single_blas_thread
def plan(source, gripper: str | dict | Gripper = "bh8-282", finger_radius: float | None = None,
         finger_length: float | None = None, size: float | None = None, resolution: int = 50,
         base_points: int = 500, seed: int = 0, max_loops: int = 10, rbf_centres: int = 1000,
         gravity=(0.0, 0.0, -1.0), weights=None, grasping_space: str = "embedding",
         margins: bool = False, min_margin: float | None = None, table_height: float | None = None,
         scan_clearance: float | None = None, clearance: float | None = None, up: str = "auto",
         fixture: float | None = None, obstacles=(), frame_id: str | None = None,
         tuning: Tuning | None = None, progress: bool = False) -> Plan:
    """Plan caging loops for an object and a gripper.

    Parameters
    ----------
    source : str, path, trimesh.Trimesh or cageloop.io.clouds.Cloud
        Mesh file (OBJ, PLY, STL, OFF, GLB), point-cloud file (PLY without
        faces, PCD, XYZ, NPY), mesh, cloud, or bundled shape name; see
        :func:`cageloop.surface.load.load_surface`.
    gripper : str, dict or Gripper
        Built-in profile name (``bh8-282``), profile file (.toml/.json),
        profile dict (keys as in the files), or Gripper.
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
    gravity : sequence of 3 floats or "x,y,z"
        Direction of gravity (ranking: loops ⟂ to it are horizontal).
    weights : dict or "name=value,..." , optional
        Ranking weights over :data:`cageloop.planner.ranking.DEFAULT_WEIGHTS`
        (over :data:`cageloop.planner.ranking.NOISY_CLOUD_WEIGHTS` for a cloud
        noisier than :func:`noisy_above`; the plan's ``options.weights``
        say which were used).
    grasping_space : {"embedding", "surface"}
        ``"embedding"``: the paper's G_r. ``"surface"``: the comparison
        baseline of loops constrained to a thin shell on the surface
        (offset 0.2·r, shell 2 voxels), which ignore the finger thickness.
    margins : bool
        Also measure each reported loop's ``margin``: how far the object
        may grow (a fatter scan, a finger thicker than its profile) and
        the loop still be there (:func:`measure_margins`; five more fits of
        f and of the grid: 2.7 s on Fertility at 50³, median of 5 in
        ``benchmarks/plan.py --cases fertility-50-margins``). Embedding
        space only.
    min_margin : float, optional
        Metres: measure the margins (as ``margins``) and rank the loops
        whose margin is below this after the others, feasibility and
        ``unseen`` first as always (:func:`prefer_margin`). From 0 to
        the largest growth measured (0.48 r). None (default): the
        paper's ranking alone.
    table_height : float, optional
        The object stands on (or is held above) a table whose top is at
        this height against gravity, in the input's frame and units
        (scaled with it by ``size``; ``options.table_height`` records it as
        given): loops that pass through it get no grasp
        (:func:`loop_through_scene`), and a scan's fit holds to the space
        its cameras saw through down to it (:attr:`Tuning.free_space`).
        ``"auto"``: find the table in a raw scan and cut it out
        (:func:`cageloop.cloud.table.find_table`; clouds only). None (default):
        the table a cloud file records, else none.
    scan_clearance : float, optional
        Metres: for a scan (a cloud that records its view points), keep
        the loops this much farther than r from the fit, which guesses
        the sides no camera saw (:func:`extra_scan_clearance`). None (default):
        :data:`SCAN_CLEARANCE_FRACTION` of the object's size, and when no
        loop keeps it the scan is planned again at r alone, with a line in
        ``warnings`` (the kettle's scanned handle, 2 mm narrower than the
        true one: docs/results/noise.md). A given value is kept whatever it leaves.
        Other inputs: none (a warning says so when it is given).
    clearance : float, optional
        Metres: keep the loops of any input (mesh, cloud or scan) this
        much farther than r from the fit, in place of a scan's default;
        for a cloud, less :data:`CLEARANCE_PER_NOISE` of its estimated
        noise, which its fit already takes from the passages
        (:func:`extra_clearance`). Loops that need a passage narrower than
        the finger plus this are not traced at all, so the plan no longer
        turns on passages that noise, a reconstruction or a worn finger
        can take away (0.004, about a third of r, keeps the best loop of
        the models of ``benchmarks/noise.py`` within 0.05 of the size of
        the clean mesh's at noise up to 0.03 in 212 of 216 seed runs,
        every median within: docs/results/noise.md, "A clearance for
        every input"). Kept whatever it leaves. Give it or ``scan_clearance``,
        not both. None (default): the paper's r (a scan's default
        clearance aside).
    up : str
        Which way is up (:mod:`cageloop.planner.scene`): ``"auto"`` (default) turns
        a mesh to rest on a table as its file's convention says (Z-up, then
        Y-up) when it can rest so, else in its most probable resting pose,
        and puts the table under it; ``"x"``, ``"-y"``, …: the file's axis
        that points up, the table under the object; ``"none"``: the file's
        frame as it is, no table unless ``table_height`` says (the paper's
        free-floating object; also what ``"auto"`` means with a ``gravity``
        other than −z, which is given in the file's frame). The loops and
        poses are in the world frame,
        the file's (scaled) frame turned so that up is +z
        (``object.transform`` in the JSON). Clouds keep their frame under
        ``"auto"`` (their table is the one they record or
        ``table_height``) and are turned by an axis.
    fixture : float, optional
        Metres: the object is held this far above the table (its lowest
        point above the table top), as ``cageloop simulate --fixture``
        presents objects lying flat. Not with ``table_height`` or up ``"none"``.
    obstacles : sequence of paths or trimesh.Trimesh
        Meshes in the input's frame and units (scaled and turned with the
        object) that the hand must keep clear of, on its approach and when
        wrapped, as of the table (:class:`cageloop.planner.scene.Scene`).
    frame_id : str, optional
        The name of the frame the poses are reported in, for the headers
        of the stamped poses and the object's transform (``frame_id`` in
        the JSON; :mod:`cageloop.planner.ros`): the world frame's name in
        :meth:`Plan.to_dict` and ``to_json()``, the file frame's in
        ``to_json(frame="file")``. None (default): ``"world"`` and
        ``"object_file"`` (:data:`DEFAULT_FRAME_IDS`).
    tuning : Tuning, optional
        The stages' tuning (:class:`Tuning`); None (default): the planner's.
    progress : bool
        Show progress on stderr.

    Returns
    -------
    Plan
    """
    options = PlanOptions(resolution, base_points, seed, max_loops, rbf_centres, gravity,
                          weights if weights is not None else dict(DEFAULT_WEIGHTS),
                          bool(margins) or min_margin is not None, min_margin, table_height, scan_clearance,
                          clearance, up, fixture, tuple(obstacles or ()), frame_id,
                          Tuning() if tuning is None else tuning)
    options.validate()
    hand = gripper if isinstance(gripper, Gripper) else load_gripper(gripper)
    hand = hand.with_overrides(finger_radius, finger_length)
    check_min_margin(min_margin, hand.finger_radius)
    check_clearance(options.clearance, hand)
    if grasping_space not in GRASPING_SPACES:
        raise CageloopInputError(f"grasping space must be one of {', '.join(GRASPING_SPACES)}, got {grasping_space!r}")
    surface_mode = grasping_space == "surface"
    if surface_mode and options.margins:
        raise CageloopInputError("margins are measured in the embedding grasping space only")
    if surface_mode and options.clearance is not None:
        raise CageloopInputError("clearance applies in the embedding grasping space only")
    r_loops = hand.finger_radius * (SURFACE_OFFSET_FRACTION if surface_mode else 1.0)
    prog = Progress(progress)
    with prog.stage("load"):
        obj = load_surface(source, size, SURFACE_SAMPLES, seed, stray_noise=noisy_above(hand.finger_radius),
                           support=options.table(kind=source_kind(source)), free_space=options.tuning.free_space)
        obj, placement = place(obj, options)
    check_scale(obj, hand)
    check_table(obj)
    extra = 0.0 if surface_mode else extra_clearance(obj, options)
    if is_very_noisy(obj, hand.finger_radius):
        options.weights = parse_weights(weights, NOISY_CLOUD_WEIGHTS)
    slack = SCAN_MIN_SLACK * hand.finger_radius if extra > 0 else 0.0
    scene = placement.scene
    loops, f, space, bases, search = _search(obj, hand, options, r_loops + extra, surface_mode, prog, slack, scene)
    fallback, dropped = [], 0.0
    if not loops and extra > 0 and options.scan_clearance is None and options.clearance is None:
        dropped, extra = extra, 0.0
        prog.note(f"no loop keeps the scan's extra clearance ({1000 * dropped:.1f} mm): planning again at r alone")
        loops, f, space, bases, search = _search(obj, hand, options, r_loops, surface_mode, prog, scene=scene)
        fallback = [scan_clearance_fallback_warning(dropped)] if loops else []
    timings = dict(prog.timings)
    timings.update({f"loops: {k}": v for k, v in search.timings.items()})
    return Plan(loops, obj, hand, options, f, space, bases, search.stats, timings,
                _message(loops, search.stats, hand, obj, extra, dropped, options.clearance is not None),
                grasping_space,
                scale_warnings(obj, hand, size is not None) + noise_warnings(obj, hand.finger_radius) + option_warnings(obj, options)
                + orientation_warnings(obj)
                + placement.warnings + fallback, search.unstable, placement)


@dataclass(frozen=True)
class Placement:
    """Where the plan puts the object (:func:`place`).

    ``rotation`` (3, 3): from the input's (scaled) frame to the world frame;
    ``how``: which pose, in words; ``scene``: the table and obstacles in the
    world frame (:class:`cageloop.planner.scene.Scene`); ``warnings``: lines for
    the plan's warnings (a mesh turned from its file's orientation)."""

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    how: str = "the file's frame as it is"
    scene: Scene = Scene()
    warnings: list = field(default_factory=list)

    @property
    def transform(self) -> np.ndarray:
        """(4, 4) rigid transform from the input's scaled frame to the world frame."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        return out


def source_kind(source) -> str:
    """``"cloud"`` for a point-cloud file, a Cloud, a trimesh.PointCloud or
    an array; ``"mesh"`` for anything else (mesh files, meshes, bundled
    shapes)."""
    from ..io.clouds import Cloud

    if isinstance(source, (Cloud, trimesh.PointCloud, np.ndarray)):
        return "cloud"
    return "cloud" if isinstance(source, (str, os.PathLike)) and is_cloud_file(source) else "mesh"


def place(obj: Surface, options: PlanOptions) -> tuple:
    """(the object in the world frame, its :class:`Placement`) for
    ``options.up``, ``table_height``, ``fixture`` and ``obstacles``
    (:func:`plan`'s parameters)."""
    up_vector = 0.0 - np.asarray(options.gravity, float)
    rotation, how, warnings = np.eye(3), "the file's frame as it is", []
    if options.up in UP_AXES or (options.up == "auto" and obj.kind == "mesh"):
        rotation, how = rest_rotation(obj.mesh, options.up, file_type_of(obj.source))
        obj = obj.turned(rotation)
        if not np.allclose(rotation, np.eye(3)):
            warnings.append(f"the object was turned to rest with {how}; loops and poses are in that world "
                            "frame (object.transform); give --up to choose another")
    if options.up != "none" and obj.kind == "mesh":
        if options.table_height == "auto":
            raise CageloopInputError("the table is found in a point cloud only: give a mesh's table as a height")
        if options.table_height is not None:
            height = float(options.table_height) * obj.scale
        else:
            height = float((obj.mesh.vertices @ up_vector).min()) - float(options.fixture or 0.0)
        obj = dataclasses.replace(obj, support=np.append(up_vector, height))
    obstacles = load_obstacles(options.obstacles, obj.scale, rotation)
    return obj, Placement(rotation, how, Scene(obj.support, obstacles), warnings)


def _search(obj: Surface, hand: Gripper, options: PlanOptions, r_loops: float, surface_mode: bool,
            prog: Progress, min_slack: float = 0.0, scene: Scene = Scene()) -> tuple:
    """Fit S_r at ``r_loops`` metres, build G_r, trace, rank and configure
    the loops, drop those that do not survive the object grown by
    `min_slack` metres (:func:`drop_marginal`; 0: none dropped), and
    measure their margins when asked: stages 2–9 of one plan. Returns
    (loops best first, OffsetField, GraspingSpace, BasePoints, the loop
    search's result)."""
    with prog.stage("offset surface"):
        f = fit_surface_offset(obj, r_loops, options.rbf_centres, options.seed, options.tuning.fit)
    keep_out = above_support(scene.support, hand.finger_radius + scene.margin)
    with prog.stage("grasping space"):
        space = build_grasping_space(f, obj.bounds, options.resolution,
                                     shell_voxels=SURFACE_SHELL_VOXELS if surface_mode else None, keep_out=keep_out)
    with prog.stage("base points"):
        bases = choose_base_points(f, obj.points, obj.normals, options.base_points, options.seed, obj.two_sided)
    with prog.stage("loops", total=len(bases.points)):
        cog = centre_of_gravity(obj)
        search = find_loops(space, bases.points, hand.finger_length, options.tuning.loops, progress=prog.update,
                            centre=cog)
    with prog.stage("verify"):
        clearance = ObjectClearance(obj)
        if surface_mode:
            measure_clearances(search.loops, clearance, hand.finger_radius)
        else:
            search.loops, verified = verify_loops(search.loops, space, clearance, hand.finger_radius,
                                                  options.tuning.loops, min_loop_length(space.r))
            search.stats.update(verified)
    with prog.stage("grasps", total=min(len(search.loops), 2 * options.max_loops)):
        loops = rank_and_configure(search.loops[: 2 * options.max_loops], obj, f, space, hand, options, prog.update,
                                   bases_used=search.stats.get("bases_used", len(bases.points)), cog=cog,
                                   scene=scene)
    loops = loops[: options.max_loops]
    search.stats["marginal"] = 0
    if min_slack > 0 and loops:
        with prog.stage("slack"):
            loops, search.stats["marginal"] = drop_marginal(loops, obj, r_loops, min_slack, options, keep_out)
    if options.margins:
        with prog.stage("margins", total=len(MARGIN_STEPS)):
            measure_margins(loops, obj, r_loops, options, prog.update, unit=hand.finger_radius, keep_out=keep_out)
        if options.min_margin is not None:
            loops = prefer_margin(loops, options.min_margin)
    return loops, f, space, bases, search


def survive_growth(loops: list, obj: Surface, r: float, grown: float, options: PlanOptions,
                   keep_out: np.ndarray | None = None) -> np.ndarray | None:
    """Whether each loop (traced at the offset `r`, metres) is still there
    when the object grows by `grown` metres: f fitted again to the same
    samples at r + grown, its grasping space built, and
    :func:`cageloop.stages.loops.survives` asked. (len(loops),) bool, or None
    when the grown S_r leaves the grid (nothing to compare)."""
    f = fit_surface_offset(obj, r + grown, options.rbf_centres, options.seed, options.tuning.fit)
    try:
        space = build_grasping_space(f, obj.bounds, options.resolution, keep_out=keep_out)
    except CageloopInputError:
        return None
    return survives(space, loops, grown, options.tuning.loops, min_loop_length(r))


def drop_marginal(loops: list, obj: Surface, r: float, slack: float, options: PlanOptions,
                  keep_out: np.ndarray | None = None) -> tuple:
    """The loops (ranked, traced at the offset `r`, metres) that survive the
    object grown by `slack` metres (:func:`survive_growth`), in their
    order, and how many did not. All are kept when the grown S_r leaves
    the grid."""
    kept = survive_growth(loops, obj, r, slack, options, keep_out)
    if kept is None:
        return loops, 0
    return [l for l, k in zip(loops, kept) if k], int(np.count_nonzero(~kept))


def scan_clearance_fallback_warning(extra: float) -> str:
    """What a scan's plan says when the default extra clearance (`extra`
    metres) left no loop and the loops were traced at r alone."""
    return (f"no loop keeps the scan's extra clearance ({1000 * extra:.1f} mm beyond r from the fit, which guesses "
            "what no camera saw): these loops keep r from the fit only; --scan-clearance 0 plans so directly, "
            "--scan-clearance M insists on M metres")


#: Of a cloud's estimated noise σ̂, the part of a given ``clearance`` that
#: its fit is taken to have already: the fit of a noisy cloud narrows the
#: passages it keeps (the Tweezers' loops with 4–6 mm of margin on the
#: clean mesh have 0–3 mm in the fits of clouds with σ = 6 mm, 3.6 mm
#: estimated). Measured with 4 mm on the six models of benchmarks/noise.py,
#: seeds 0–17, noise 0.01 and 0.03 (docs/results/noise.md, "A clearance for
#: every input"): 0 lost the Tweezers' best loop at 0.03 in 8 seeds of 9 on
#: seeds 0–8, 0.5 gave Fertility's passage back at 0.03 (1.3 mm of
#: clearance left: its best loop out of the bound in 3 of seeds 0–5),
#: 0.25 (2.7 mm left) kept every median within the bound.
CLEARANCE_PER_NOISE = 0.25


def extra_clearance(obj: Surface, options: PlanOptions) -> float:
    """Metres the loops keep beyond r from the fit: when ``options.clearance``
    c is given, c for a mesh and max(0, c − :data:`CLEARANCE_PER_NOISE` σ̂)
    for a cloud with estimated noise σ̂; else a scan's
    (:func:`extra_scan_clearance`)."""
    if options.clearance is not None:
        noise = (obj.cloud_info or {}).get("noise", 0.0) or 0.0
        return max(0.0, float(options.clearance) - CLEARANCE_PER_NOISE * float(noise))
    return extra_scan_clearance(obj, options.scan_clearance)


def extra_scan_clearance(obj: Surface, given: float | None = None) -> float:
    """Metres added to r for the loops of a scan (a cloud that records its
    view points): `given`, else :data:`SCAN_CLEARANCE_FRACTION` of the
    object's size; 0 for meshes and other clouds.

    A scan's fit guesses the sides no camera saw, and a loop that hugs S_r
    there keeps r from the guess, not from the object. Under Kitten's tail,
    seen from behind by both cameras, the guess lies 3.6–6 mm inside the
    true surface (seeds 0–8, 0.20 m), about a voxel, and one loop in nine
    seeds came 0.35 mm inside r − voxel. With 1% of the size (2 mm) every
    scan loop of six models over nine seeds keeps r − voxel (the closest
    +0.98 mm); docs/results/noise.md, "Extra clearance and the grid over
    all of S_r", says what it costs. When the default leaves no loop,
    :func:`plan` plans again at r alone (:func:`scan_clearance_fallback_warning`)."""
    if obj.viewpoints is None:
        return 0.0
    if given is not None:
        return float(given)
    return SCAN_CLEARANCE_FRACTION * float(np.ptp(obj.bounds, axis=0).max())


def check_clearance(clearance, hand: Gripper) -> None:
    """Refuse a ``clearance`` (metres) so large that no loop could keep
    it: a loop r + clearance from everything is at least 2π(r + clearance)
    long, and loops longer than 4h are not kept."""
    if clearance is None:
        return
    cap = 4 * hand.finger_length / (2 * np.pi) - hand.finger_radius
    if clearance > cap:
        raise CageloopInputError(f"clearance must be below {cap:.4g} m for this hand: every loop that keeps "
                                 f"{1000 * clearance:g} mm beyond r = {hand.finger_radius:g} m is longer than "
                                 f"4h = {4 * hand.finger_length:.3g} m")


def check_min_margin(min_margin, r: float) -> None:
    """Refuse a ``min_margin`` (metres) that is not a number from 0 to the
    largest growth :func:`measure_margins` tries for finger radius r."""
    if min_margin is None:
        return
    cap = MARGIN_STEPS[-1] * r
    if not (is_finite_number(min_margin) and 0.0 <= float(min_margin) <= cap + 1e-12):
        raise CageloopInputError(f"min-margin must be a number of metres from 0 to {cap:g} "
                                 f"({MARGIN_STEPS[-1]:g} r), got {min_margin!r}")


def prefer_margin(loops: list, min_margin: float) -> list:
    """The loops (ranked, with margins measured) reordered so that, among
    loops alike in feasibility, reach (:func:`reachable`) and ``unseen``, those whose margin is at
    least `min_margin` (metres) come first; the order is otherwise kept.

    Why: a loop that closes when the object is a few millimetres fatter
    than its fit depends on a passage the object's noise or a finger's
    wear can take away. benchmarks/noise.py: the two models whose clean
    best loop has 3 mm of margin lose it at noise 0.03 of the size, while
    the clouds keep and rank first their next loop with 6 mm."""
    # sorted() is stable: ties keep the ranking's order
    return sorted(loops, key=lambda l: (*rank_group(l), not l.margin >= min_margin - 1e-12))


def measure_margins(loops: list, obj: Surface, r: float, options: PlanOptions, progress=None,
                    unit: float | None = None, keep_out: np.ndarray | None = None) -> None:
    """Set each Loop's ``margin`` (metres): the largest growth g of
    :data:`MARGIN_STEPS` × `unit` (the finger radius; None: r) such that,
    with f fitted again to the same samples at the offset r + g, the loop
    survives (:func:`cageloop.stages.loops.survives`) every growth up to g; 0 when
    it does not survive the first. `r` is the offset the plan fitted (the
    finger radius, plus a scan's extra clearance: the margin is beyond it).

    The margin is the slack of the loop's tightest passage: how much
    thicker the object (or the finger) may be than the fit says and the
    loop still cage it. Measured on tori (core radius 0.05 m, r = 12.5 mm)
    whose hole leaves 1.5, 2.5, 3.5 and 4.5 mm of slack: 2, 3, 4 and 4 mm
    (the fit in the hole reads about 0.5 mm high, and the steps round
    down). On the clean benchmark models (seeds 0–2) the best loops of
    Fertility and Yoga have 3 mm, Kitten's and Tucano's 6 mm or more, the
    Tweezers' 4–6 mm; noise of σ = 0.03 of the size (6 mm) is what loses
    Fertility's and Yoga's (``benchmarks/noise.py``). `progress`
    is called with (steps done, steps)."""
    for loop in loops:
        loop.margin = 0.0
    alive = list(range(len(loops)))
    for done, step in enumerate(MARGIN_STEPS, start=1):
        if not alive:
            break
        grown = step * (r if unit is None else unit)
        kept = survive_growth([loops[i] for i in alive], obj, r, grown, options, keep_out)
        if kept is None:  # S_r of the grown object off the grid: no larger margin to report
            break
        for i in np.asarray(alive)[kept]:
            loops[i].margin = grown
        alive = [i for i, k in zip(alive, kept) if k]
        if progress is not None:
            progress(done, len(MARGIN_STEPS))


def noisy_above(r: float) -> float:
    """Metres: clouds noisier than this, for a finger radius r (metres), are
    warned about, have their stray points dropped before the fit and are
    ranked with :data:`cageloop.planner.ranking.NOISY_CLOUD_WEIGHTS`."""
    return NOISE_WARNING_FRACTION * r


def is_very_noisy(obj: Surface, r: float) -> bool:
    """Whether the object is a cloud whose noise (``cloud_info["noise"]``,
    metres) exceeds :func:`noisy_above` for the finger radius r (metres)."""
    return (obj.cloud_info or {}).get("noise", 0.0) > noisy_above(r)


#: An object more than this many times the longest loop the hand can wrap
#: (4h) across is warned about: an object in a file in millimetres read as
#: metres (a 130 mm torus becomes 130 m) plans no loop and says only that
#: none fits the hand.
SCALE_WARNING_REACHES = 20


def check_scale(obj: Surface, hand: Gripper) -> None:
    """Refuse an object smaller than 1/:data:`SMALLEST_OBJECT_RADII` of the
    finger radius r: its S_r is a ball round a point (the fit then finds
    no S_r on the grid), and no hand of that size can cage it."""
    extent = float(np.ptp(obj.bounds, axis=0).max())
    if extent < hand.finger_radius / SMALLEST_OBJECT_RADII:
        raise CageloopInputError(
            f"the object is {1000 * extent:.2g} mm across, less than 1/{SMALLEST_OBJECT_RADII} of the finger radius "
            f"({1000 * hand.finger_radius:g} mm): give its size in metres with --size, or a smaller hand")


#: :func:`check_scale`'s limit: objects at least r / 100 across are planned.
SMALLEST_OBJECT_RADII = 100


def check_table(obj: Surface) -> None:
    """Refuse a table (:attr:`cageloop.surface.load.Surface.support`) above the
    whole object: its height was given in other units or frame."""
    if obj.support is None:
        return
    heights = obj.points @ obj.support[:3]
    if heights.max() < obj.support[3]:
        raise CageloopInputError(
            f"the table's top, at height {obj.support[3]:.4g} m against gravity, is above the whole object "
            f"(its top at {heights.max():.4g} m, its bottom at {heights.min():.4g} m): give the height of what it "
            "stands on, in the input's frame and units")


def scale_warnings(obj: Surface, hand: Gripper, size_given: bool = False) -> list:
    """A warning (list of one str, else empty) when the object's longest
    extent (metres) is implausible for the hand: more than
    :data:`SCALE_WARNING_REACHES` × 4h, or less than the finger radius r;
    both are what a file in other units than metres looks like, unless
    `size_given` (the user scaled it so)."""
    extent = float(np.ptp(obj.bounds, axis=0).max())
    reach = 4 * hand.finger_length
    if extent > SCALE_WARNING_REACHES * reach:
        advice = ("a hand this size cannot cage it" if size_given else
                  f"if its file is in millimetres, scale it to metres with --size {extent / 1000:g}")
        return [f"the object is {extent:g} m across, {extent / reach:.0f} times the longest loop the hand can wrap "
                f"(4h = {reach:.3f} m): {advice}"]
    if extent < hand.finger_radius:
        advice = ("its loops are rings round it, not cages of a part" if size_given else
                  "if its file is not in metres, give its size in metres with --size")
        return [f"the object is {1000 * extent:.2g} mm across, less than the finger radius "
                f"({1000 * hand.finger_radius:g} mm): {advice}"]
    return []


def option_warnings(obj: Surface, options: PlanOptions) -> list:
    """Options given that do nothing for this input."""
    if options.scan_clearance is not None and obj.viewpoints is None:
        return ["scan-clearance applies to scans (clouds that record their view points) only: ignored"]
    return []


def orientation_warnings(obj: Surface) -> list:
    """A warning when a cloud's normals were oriented with neither view
    points nor normals from the input (``cloud_info["normals_from"]``
    "outside" or "propagation", no ``viewpoints``): the sign of each normal is then a guess that the empty
    space round the cloud checks (:mod:`cageloop.io.clouds`), and the plan can
    differ from that of the same cloud with its view points."""
    how = (obj.cloud_info or {}).get("normals_from")
    if how not in ("outside", "propagation") or obj.viewpoints is not None:
        return []
    return ["the cloud has no normals and no view points: its normals' signs were guessed (propagated over the "
            "points and checked against the empty space round the cloud); give the sensor positions (a PLY "
            "viewpoint element or PCD VIEWPOINT) or normals for a scan's plan"]


def noise_warnings(obj: Surface, r: float) -> list:
    """A warning (list of one str, else empty) when the object is a very
    noisy cloud (:func:`is_very_noisy`).

    The tips it names: Kitten at 0.20 m with noise 0.03 of its size (5.2 mm
    estimated), seeds 9–17 of ``benchmarks/noise.py``: at an ear's tip the
    fit lies 6.8 mm inside the true surface, and three loops ranked third or
    fourth come 0.4–1.7 mm inside r − voxel of the true mesh
    (docs/results/noise.md, "Default options")."""
    if not is_very_noisy(obj, r):
        return []
    noise = obj.cloud_info["noise"]
    return [f"the cloud is noisy (about {1000 * noise:.1f} mm, {noise / r:.2f} times the finger radius): the fit may "
            f"close passages that leave less than {closing_slack(noise)} beside the finger and merge thin parts, "
            f"so loops through or round them may be missing (benchmarks/noise.py --slack; --margins gives a "
            f"loop's room on a clean object), and it rounds off tips, so loops that pass near one may come closer "
            f"to the object than r; loops few base points found are ranked lower"]


def closing_slack(noise: float) -> str:
    """'about X mm (2 × the noise)': the slack beside the finger below which
    a cloud with this noise (metres) may lose a passage (SLACK_PER_NOISE)."""
    return f"about {1000 * SLACK_PER_NOISE * noise:.1f} mm ({SLACK_PER_NOISE:g} × the noise)"


def centre_of_gravity(obj: Surface) -> np.ndarray:
    """Centre of mass (3,), uniform density: exact for a watertight mesh;
    else the centre of the solid the samples enclose
    (:func:`cageloop.cloud.outside.solid_centroid`: clouds, open meshes); else
    (a sheet, a partial cloud) the mean of the area-uniform samples."""
    if obj.mesh is not None and obj.watertight and obj.mesh.volume > 0:
        return np.asarray(obj.mesh.center_mass, float)
    centre = solid_centroid(obj.points)
    return obj.points.mean(axis=0) if centre is None else centre


def known_surface(obj: Surface, space: GraspingSpace, r: float) -> np.ndarray:
    """Points (m, 3) of the object as the planner knows it, for the grasp
    checks: its surface samples, and for a cloud also the vertices of the
    fitted surface {f = 0} that lie farther than a voxel from every sample,
    where no sensor saw the object and the fit closed it. Without them a
    hand reaching under a two-view scan met nothing: on the torus, 12 of 30
    grasps passed the check but hit the true mesh (3 seeds); with them none.

    A cloud's samples are also moved back out by the shrinkage of its
    denoising (:func:`cageloop.cloud.normals.undo_shrinkage`) unless it is very
    noisy for the finger radius r (metres, :func:`is_very_noisy`). Without
    that the hands posed on Tucano at noise 0.01 (benchmarks/noise.py)
    reached 7.2–8.4 mm into the true mesh where the check measured
    4.5–5.8 mm (tolerance r/2 = 6.25 mm); with it 3.6–4.8 mm, and no best
    loop of the benchmark's 0.01 and scan plans changed. At 0.03 it
    failed the hand of Fertility's clean best loop in two seeds (4.2–4.5 mm
    into the true mesh), so very noisy clouds keep their samples as they are.
    """
    if obj.kind != "cloud":
        return obj.points
    samples = obj.points
    neighbours = (obj.cloud_info or {}).get("neighbours")
    if neighbours and not is_very_noisy(obj, r):
        samples = undo_shrinkage(obj.points, obj.normals, int(neighbours))
    surface = level_surface(space.field, space.origin, space.spacing, 0.0)
    if surface is None:
        return samples
    vertices = surface[0]
    unseen = cKDTree(obj.points).query(vertices, distance_upper_bound=space.spacing)[0] > space.spacing
    return np.vstack([samples, vertices[unseen]])


#: The fit's guess of a cloud's surface far from any sensor data may lie
#: inside the true surface by this fraction of its distance beyond a voxel
#: from the nearest datum (sample or shadow constraint), at most
#: GUESS_MAX_FRACTION of r (guess_uncertainty).
GUESS_GROWTH = 0.5
GUESS_MAX_FRACTION = 0.4


def guess_uncertainty(obj: Surface, known: np.ndarray, voxel: float, r: float,
                      seen: cKDTree | None = None) -> np.ndarray | None:
    """How far outside each point of the known surface (m, 3) (from
    :func:`known_surface`) the true surface may lie, metres (m,) (`seen`:
    the k-d tree of the cloud's samples when the caller has it): 0 at and
    within a voxel of the cloud's samples and of its shadow constraints
    (seen surface, and solid assumed behind it), then GUESS_GROWTH of the
    distance beyond, up to GUESS_MAX_FRACTION × r. None for meshes.

    The grasp checks grow the guess by it for the wrapped fingers
    (:class:`cageloop.planner.grasp.ObjectDistance`). Why: from Yoga's two-view
    scan (benchmarks/noise.py) the fingers closed round a limb no camera saw
    (no sample within 20 mm of where they touch), as the fit guessed it,
    5 mm inside the true one; they reached 9.3 and 11.2 mm into the true
    mesh where the check measured 3.2 and 3.1 (tolerance r/2 = 6.25 mm).
    With it 3.2, 4.4 and 3.4 mm, and no loop, clearance or best loop of the
    benchmark's scans and noisy clouds changed. Not for the open hand's
    clearance: grown there too, it failed a good grasp from Kitten's scan
    (3.3 mm into the true mesh) in one seed of three. Counted from the
    samples alone (tried with the growth starting r from them, at the full
    distance beyond) it failed the same grasp: Kitten's underside, which
    no camera sees but the shadow constraints close.
    """
    if obj.kind != "cloud":
        return None
    gap = (seen or cKDTree(obj.points)).query(known, workers=-1)[0]
    if obj.constraints is not None and len(obj.constraints[1]):
        where, value = obj.constraints
        shadows = np.asarray(where)[np.asarray(value) <= 0]  # the far field's values are positive
        if len(shadows):
            gap = np.minimum(gap, cKDTree(shadows).query(known, workers=-1)[0])
    return np.clip(GUESS_GROWTH * (gap - voxel), 0.0, GUESS_MAX_FRACTION * r)


def grasp_checks(obj: Surface, space: GraspingSpace, r: float) -> tuple:
    """(seen, distance, cones): what :func:`rank_and_configure` checks each
    loop's hand against, for finger radius r (metres): the k-d tree of the
    object's samples, the :class:`cageloop.planner.grasp.ObjectDistance` to its
    known surface (:func:`known_surface`, grown by
    :func:`guess_uncertainty` for a cloud) and about 4000 of those points
    for the cone openings (:class:`cageloop._core.SampleDistance`)."""
    samples = known_surface(obj, space, r)
    seen = cKDTree(obj.points)
    distance = ObjectDistance(samples, obj.mesh, guess_uncertainty(obj, samples, space.spacing, r, seen))
    return seen, distance, _core.SampleDistance(np.ascontiguousarray(samples[:: max(1, len(samples) // 4000)]))


def rank_and_configure(loops: list, obj: Surface, f: OffsetField, space: GraspingSpace, hand: Gripper,
                       options: PlanOptions, progress=None, bases_used: int = 500,
                       cog: np.ndarray | None = None, scene: Scene | None = None) -> list:
    """Gripper configuration and interference check for each loop (§V-B),
    ranking terms and score (§III-A); feasible loops first, then those whose
    hand at least reaches the loop (:func:`reachable`), then those that
    come near the object's samples before the ``unseen`` ones (farther than
    :data:`UNSEEN_REACH` r from every sample: round a part the fit made up
    where no sensor looked), each group by score. `cog` (3,), metres: the
    object's centre of gravity when the caller has it (else computed here).
    `scene`: the table and obstacles the hand must clear (default: the
    object's support plane alone, if any)."""
    gravity = np.asarray(options.gravity, float)
    cog = centre_of_gravity(obj) if cog is None else cog
    size = float(np.ptp(obj.bounds, axis=0).max())
    seen, distance, cone_samples = grasp_checks(obj, space, hand.finger_radius)
    scene = Scene(obj.support) if scene is None else scene
    for k, loop in enumerate(loops):
        loop.reach = float(seen.query(loop.points)[0].min())
        loop.unseen = loop.reach > UNSEEN_REACH * hand.finger_radius
        through = loop_through_scene(loop, scene, hand.finger_radius)
        loop.grasp = configure(loop.points, f, hand, cone_samples, distance, -gravity, space.spacing, scene=scene,
                               scene_turns=() if through else SCENE_TURNS)
        if through:
            refuse_loop(loop, through)
        loop.score_terms = loop_terms(loop.points, loop.length, loop.stable, hand, cog, size, gravity,
                                      loop.support, bases_used)
        loop.score = score(loop.score_terms, options.weights)
        if progress:
            progress(k + 1, len(loops))
    return sorted(loops, key=lambda l: (*rank_group(l), l.score, l.length))


def rank_group(loop) -> tuple:
    """The groups loops are listed in, whatever their score: (not
    feasible, not :func:`reachable`, ``unseen``), lower first. A loop
    without a grasp counts as infeasible but reachable."""
    feasible = loop.grasp is not None and loop.grasp.feasible
    clear = loop.grasp is None or reachable(loop.grasp)
    return (not feasible, not clear, bool(loop.unseen))


def reachable(grasp) -> bool:
    """Whether the open hand and the palm of `grasp` clear the object on
    the way in (``checks["approach_clear"]``): of two hands the check
    refuses, one that reaches its loop and only fails to close fully can
    still be tried, one that meets the object on the way in cannot."""
    return bool(grasp.checks.get("approach_clear", True))


#: A loop's fingers may come this fraction of their radius into the table
#: a scan saw, as into the object (the interference check's tolerance).
TABLE_TOLERANCE = 0.5


def loop_through_scene(loop, scene: Scene, r: float) -> str:
    """Why no finger can follow `loop`: it passes nearer the table or an
    obstacle of `scene` than (1 − :data:`TABLE_TOLERANCE`) × the finger
    radius r (metres), so a finger along it would be in them, as under an
    object resting on a table; '' when it does not."""
    if scene.empty:
        return ""
    gap, what = scene.nearest(loop.points, 0.0)
    worst = int(np.argmin(gap))
    low = float(gap[worst])
    if low >= (1 - TABLE_TOLERANCE) * r:
        return ""
    if what[worst] == "the table":
        where = f"{1000 * -low:.0f} mm below" if low < 0 else f"{1000 * low:.0f} mm above"
        return f"the loop passes {where} the table"
    return f"the loop passes {_depth_words(low)} {what[worst]}"


def _depth_words(gap: float) -> str:
    return f"{1000 * -gap:.0f} mm inside" if gap < 0 else f"{1000 * gap:.0f} mm from"


def refuse_loop(loop, why: str) -> None:
    """Mark `loop`'s grasp infeasible for the reason `why`, before any other."""
    if loop.grasp is None:
        return
    loop.grasp.reason = f"{why}; {loop.grasp.reason}" if loop.grasp.reason else why
    loop.grasp.feasible = False


def infeasible_reasons(loops: list, most: int = 3) -> str:
    """Why the first `most` loops have no feasible grasp, one clause each
    (the first reason of each grasp), for the plan's message."""
    parts = []
    for k, loop in enumerate(loops[:most]):
        reason = loop.grasp.reason.split("; ")[0] if loop.grasp is not None and loop.grasp.reason else "no grasp"
        parts.append(f"loop {k}: {reason}")
    more = f" (and {len(loops) - most} more)" if len(loops) > most else ""
    return "no feasible grasp: " + "; ".join(parts) + more


def lies_on_table(obj: Surface, r: float) -> bool:
    """Whether `obj` rests on (or is held less than a finger's width 2r,
    metres, above) the table it has, so no finger passes under it."""
    if obj.support is None:
        return False
    lowest = float((obj.points @ obj.support[:3]).min() - obj.support[3])
    return lowest < 2 * r


def _message(loops: list, counts: dict, hand: Gripper, obj: Surface, extra: float = 0.0,
             dropped: float = 0.0, clearance_given: bool = False) -> str:
    """The plan's one-line summary. `extra`: metres the loops keep beyond r
    (a scan's extra clearance, or ``clearance`` when `clearance_given`);
    `dropped`: the default extra clearance that was tried first and left no
    loop (then `extra` is 0)."""
    if loops:
        kind = "stable" if loops[0].stable else "unstable (no stable loop exists)"
        if loops[0].unseen:
            kind += ", round only what no sensor saw (a guess of the fit: see loops[].unseen)"
        feasible = sum(1 for l in loops if l.grasp is not None and l.grasp.feasible)
        margin = ""
        if not np.isnan(loops[0].margin):
            most = loops[0].margin >= MARGIN_STEPS[-1] * hand.finger_radius - 1e-12
            margin = f", margin {1000 * loops[0].margin:.1f} mm{' or more' if most else ''}"
        why = "" if feasible else "; " + infeasible_reasons(loops)
        return (f"{len(loops)} caging loop(s), {feasible} with a feasible grasp; the best is "
                f"{loops[0].length:.4f} m long, {kind}{margin}{why}")
    if counts.get("bases_used", 0) == 0:
        return "no base point lies in the grasping space: the object may be too small for the grid"
    info = obj.cloud_info or {}
    noise = info.get("noise", 0.0)
    why = ""
    if NO_LOOP_NOISE_FRACTION * hand.finger_radius < noise and not is_very_noisy(obj, hand.finger_radius):
        why = (f"; the cloud's noise (about {1000 * noise:.1f} mm) may have closed passages that leave less than "
               f"{closing_slack(noise)} beside the finger")
    if info.get("shadow", 0):
        # measured on the pliers' two-view scans: without the shadow depth
        # the passages under their handles open (docs/results/table1.md)
        why += (f"; {info['shadow']} points just behind what the cameras saw are taken as solid, so passages on "
                "a side no camera saw stay closed: a view of that side may open them")
    plus = ""
    if extra and clearance_given:
        plus = f" (and the {1000 * extra:.1f} mm more that --clearance asks for)"
    elif extra:
        plus = (f" (and {1000 * extra:.1f} mm more from the scan's fit, which guesses what no camera saw; "
                "--scan-clearance sets it)")
    if dropped:
        plus = (f" from the scan's fit, even without the {1000 * dropped:.1f} mm more that scans keep by default "
                "(the fit guesses what no camera saw)")
    if lies_on_table(obj, hand.finger_radius):
        why += ("; loops keep the fingers above the table, so none passes under an object lying on it: "
                "hold it above the table (--fixture H) or plan it free of any table (--up none)")
    return (f"no caging loop fits the hand: none of length at most 4h = {4 * hand.finger_length:.3f} m "
            f"keeps clearance r = {hand.finger_radius:.4f} m{plus}{why}")
