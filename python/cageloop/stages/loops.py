"""Stages 5–8 (paper §IV): distance fields, Morse critical points, loop
tracing, tightening and filtering.

The hot loops run in Rust (``cageloop._core``): for every base point p the
distance field D_p inside G_r is swept to 2h (fast marching), its saddles
and maxima are found by a lower-link test, and a p-based loop is traced from
each through two different lower components. Here the raw loops are

1. tightened against the continuous field, coarsely for every raw loop,
   finely once duplicates are merged (Laplacian shortening alternated
   with projection onto {f ≥ r} ∩ H_r) — loops that enclose nothing collapse
   and are dropped: together with the separation test in the tracer this is
   the paper's "locally shortest" filter (Definition 2), also at p; a
   loop still moving when the iteration limit is reached is tightened on
   from a coarser level, and dropped if it still does not settle
   (:func:`finish_tightening`);
2. kept when no longer than 4h (the sweep of 2h finds all of those);
3. merged when two are the same loop found from different base points
   (symmetric mean closest-point distance below a voxel and a half, and,
   once tightened, lengths within :attr:`LoopParams.merge_length_ratio`);
4. probed for stability (:func:`is_stable`): the loop is shifted both ways
   along the normal of its best-fit plane and re-tightened. If either side
   comes back shorter after ±1.5 voxels, or the lengths after a shift of
   0.15 of its radius show a girth maximum (both shorter, or a parabola
   peaking near the loop), the loop can be shortened by a slight
   perturbation (a great circle of a sphere, a loop round the outside of a
   torus): the paper's *unstable* kind. Unstable loops are reported only
   when no stable loop exists (then they are the paper's acceptable
   unstable grasps, as on a sphere);
5. slid towards the object's centre of gravity, when one is given, as far
   as they go keeping their length (within 1%): a loop round a uniform
   bar is as short anywhere along it, and where it sits would otherwise
   be decided by which base points found it (see :func:`slide_towards`);
   copies that meet are merged;
6. dropped when tightening left a vertex farther than a quarter voxel
   outside G_r: the voxel mask was open where the interpolated field is
   not, a pinch narrower than a voxel (on a two-view scan of the Tweezers
   such a loop stayed 2.7 mm inside S_r and came within 6.9 mm of the true
   mesh for r = 12.5 mm);
7. sorted by length.

Step 4 also runs the rope test (:func:`rope_test`): a loop the probe calls
stable is stable only if, tightened as a rope of radius r in the object's
free space (no hull constraint) and pushed along both normals of its
plane, it neither collapses nor shortens. A loop the hull alone holds in
place (a rope round a mug's body, which slides off its bottom) is not a
cage.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from .. import _core
from ..core.topology import plane_normal
from .space import GraspingSpace, cells_along_longest


@dataclass
class Loop:
    """One caging loop.

    Attributes
    ----------
    points : (k, 3) float
        Closed polyline, metres, first point not repeated.
    length : float
        Length of the closed polyline, metres.
    stable : bool
        False for loops that hold only by symmetry (great circles).
    support : int
        How many raw loops (from different base points) merged into it.
    from_maximum : bool
        Traced from a maximum of D_p rather than a saddle.
    """

    points: np.ndarray
    length: float
    stable: bool
    support: int = 1
    from_maximum: bool = False
    critical: np.ndarray | None = None  # (3,) the saddle or maximum it was traced from
    base: np.ndarray | None = None      # (3,) its base point p
    grasp: object = None          # cageloop.planner.grasp.Grasp, set by the planner
    score: float = float("nan")   # ranking score, lower is better
    score_terms: dict = field(default_factory=dict)
    violation: float = 0.0        # metres: farthest vertex outside G_r after the last tightening
    reach: float = float("nan")   # metres: closest approach to the object's samples, set by the planner
    unseen: bool = False          # wraps only what no sensor saw (reach > UNSEEN_REACH·r), set by the planner
    margin: float = float("nan")  # metres the object may grow and the loop still cage it (cageloop.planner.pipeline.measure_margins)
    probe: dict | None = None     # what the stability probe measured (probe_stability), before the slide
    rope: dict | None = None      # the rope test's verdict (rope_test): holds, length, reason
    clearance: float = float("nan")  # metres: distance to the object itself (cageloop.stages.verify.verify_loops)
    repaired: bool = False        # moved out to keep r from the object itself (cageloop.stages.verify.repair)


@dataclass(frozen=True)
class LoopParams:
    """Tuning of stages 5–8 (lengths in voxels unless said); a plan takes
    it as ``cageloop.plan(tuning=Tuning(loops=LoopParams(...)))``."""

    min_separation_voxels: float = 2.5
    suppress_voxels: float = 2.0
    max_per_base: int = 3
    coarse_spacing_voxels: float = 2.0   # phase A: every raw loop, levels 4 and 2 voxels (finer grids: coarse_flow)
    vertex_spacing_voxels: float = 0.5   # phase B: merged loops, levels 1 and 0.5 voxel
    max_iterations: int = 300
    tolerance: float = 2e-4
    # a level's first convergence check against the loop as resampled for
    # that level, not the previous level's length (which can agree by chance
    # with a loop still jagged): ``check_from_resampled`` in
    # rust/core/src/tighten.rs. Off, and why, in
    # docs/results/noise.md ("Tightening's convergence check")
    check_from_resampled: bool = False
    # loops phase B leaves still moving at max_iterations are tightened on
    # from a coarser level: at 100³ a small circle on a sphere (contractible)
    # took 1,000–2,800 more steps at 0.5 voxel, 3 levels (2, 1, 0.5 voxel)
    # collapse it in well under 1,000
    finish_levels: int = 3
    finish_iterations: int = 1000
    merge_voxels: float = 1.5
    raw_merge_voxels: float = 2.0
    # tightened copies of one loop agree in length to 1-3% (measured over
    # Tucano, Fertility and Kitten, seeds 0-1: p90 of the merged pairs'
    # length difference 0.1-3%); loops further apart in length are other
    # locally shortest loops even when close on average
    merge_length_ratio: float = 0.05
    probe_voxels: float = 1.5
    probe_shortening: float = 0.004  # relative length drop that marks a loop unstable
    # the girth-maximum probe: shift by this fraction of the loop's radius
    # L/2π (at least probe_voxels), tightened on over these levels. A great
    # circle shifted by δ shortens by δ²/2R², 1.1% at 0.15 R: a shift of
    # 1.5 voxels (0.2% on a sphere filling a 50³ grid) is lost in the
    # probe's own scatter of ±0.3%
    probe_girth_fraction: float = 0.15
    probe_girth_levels: int = 3
    slide_voxels: float = 1.0        # step of the slide towards the centre of gravity
    # a sliding loop keeps its starting length to within this fraction: the
    # Tweezers' arms vary by 1.2% in girth over 10 cm; a loop slipping off
    # the end of a bar gets shorter, one running onto a thicker part longer
    slide_tolerance: float = 0.01
    # a tightened loop whose vertices stay farther than this from G_r
    # (f < r or outside the hull, on the interpolated grid field) threads a
    # pinch narrower than a voxel that the voxel mask left open: it is no
    # caging loop of the continuous space and is dropped
    max_violation_voxels: float = 0.25


@dataclass
class LoopSearch:
    """Result of :func:`find_loops`: final loops plus counts for reporting.
    ``unstable`` holds the loops the stability probe dropped because stable
    ones exist (empty when every loop is unstable: then those are reported),
    as they were probed, for diagnosis."""

    loops: list
    stats: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    unstable: list = field(default_factory=list)


def min_loop_length(r: float) -> float:
    """Metres: a tightened loop shorter than this (90% of the circle of
    radius r, the finger's own girth) encloses nothing and has collapsed."""
    return 0.9 * 2 * np.pi * r


def find_loops(space: GraspingSpace, bases: np.ndarray, finger_length: float,
               params: LoopParams | None = None, progress=None,
               centre: np.ndarray | None = None) -> LoopSearch:
    """Caging loops in G_r from base points (b, 3), for fingers of length h.

    `progress`, when given, is called with (done, total) base points.
    `centre` (3,), metres, when given, is the point loops slide towards
    (the object's centre of gravity). The stages are the module docstring's:
    raw loops (:func:`raw_loops`), tightened and merged
    (:func:`distinct_loops`), probed for stability, slid towards `centre`
    (:func:`slide_and_keep`).
    """
    p = params or LoopParams()
    min_length = min_loop_length(space.r)
    clock = time.perf_counter()
    raw, stats = raw_loops(space, bases, finger_length, p, min_length, progress)
    timings = {"trace": time.perf_counter() - clock}
    clock = time.perf_counter()
    merged = distinct_loops(space, raw, finger_length, p, min_length, stats)
    timings["tighten and merge"] = time.perf_counter() - clock
    clock = time.perf_counter()
    for loop in merged:
        loop.probe = probe_stability(space, loop, p, min_length)
        loop.stable = loop.probe["stable"]
    timings["stability"] = time.perf_counter() - clock
    clock = time.perf_counter()
    for loop, rope in zip(merged, rope_test(space, merged, p, min_length)):
        loop.rope = rope
        loop.stable = loop.stable and rope["holds"]
    stats["slid_off"] = sum(not l.rope["holds"] for l in merged)
    timings["rope"] = time.perf_counter() - clock
    stable = [l for l in merged if l.stable]
    stats["stable"] = len(stable)
    final = stable if stable else merged
    dropped = [l for l in merged if not l.stable] if stable else []
    clock = time.perf_counter()
    final = slide_and_keep(space, final, centre, p, min_length, stats)
    if centre is not None:
        timings["slide"] = time.perf_counter() - clock
    return LoopSearch(final, stats, timings, sorted(dropped, key=lambda l: l.length))


def raw_loops(space: GraspingSpace, bases: np.ndarray, finger_length: float, p: LoopParams, min_length: float,
              progress=None) -> tuple:
    """(loops, stats): the raw loops traced from every base point (b, 3)
    through the saddles and maxima of its distance field (Rust), swept to
    2h, with near copies (from neighbouring base points through the same
    saddle region) merged before any tightening; ``Loop.support`` counts
    the copies."""
    raw = trace(space, bases, 2 * finger_length, 0.4 * min_length, p, progress)
    stats = dict(raw["stats"], raw_loops=len(raw["points"]))
    loops = [Loop(np.asarray(pts), 2.0 * v, True, 1, bool(m), np.asarray(q, float), bases[b])
             for pts, v, m, q, b in zip(raw["points"], raw["value"], raw["is_maximum"], raw["critical"], raw["base"])]
    loops = merge_duplicates(loops, p.raw_merge_voxels * space.spacing, samples=32)
    stats["raw_distinct"] = len(loops)
    return loops, stats


def distinct_loops(space: GraspingSpace, loops: list, finger_length: float, p: LoopParams, min_length: float,
                   stats: dict) -> list:
    """The raw `loops` tightened coarse (phase A, :func:`coarse_flow`), those
    that stay loops no longer than 4.2h merged, tightened fine (phase B, to
    half a voxel, :func:`finish_tightening`), and the converged ones no
    longer than 4h merged again: the distinct locally shortest loops. Counts
    go into `stats`."""
    vox = space.spacing
    levels, coarse_p = coarse_flow(space, p)
    coarse = tighten(space, [l.points for l in loops], p.coarse_spacing_voxels * vox, levels, coarse_p, min_length)
    ok = [i for i, t in enumerate(coarse) if is_loop(t) and t["length"] <= 4.2 * finger_length]
    stats["collapsed"] = sum(t["collapsed"] for t in coarse)
    stats["diverged"] = sum(t["diverged"] for t in coarse)
    stats["too_long"] = len(coarse) - stats["collapsed"] - stats["diverged"] - len(ok)
    candidates = [Loop(coarse[i]["points"], coarse[i]["length"], True, loops[i].support,
                       loops[i].from_maximum, loops[i].critical, loops[i].base) for i in ok]
    merged = merge_duplicates(candidates, 2 * p.merge_voxels * vox, length_ratio=p.merge_length_ratio)
    fine = tighten(space, [l.points for l in merged], p.vertex_spacing_voxels * vox, 2, p, min_length)
    fine = finish_tightening(space, fine, p, min_length)
    stats["unconverged"] = sum(is_loop(t) and not t["converged"] for t in fine)
    for loop, t in zip(merged, fine):
        loop.points, loop.length = t["points"], t["length"]
        loop.violation = t["violation"]
    stats["diverged"] += sum(t["diverged"] for t in fine)
    merged = [l for l, t in zip(merged, fine) if is_loop(t) and t["converged"] and t["length"] <= 4 * finger_length]
    merged = merge_duplicates(merged, p.merge_voxels * vox, length_ratio=p.merge_length_ratio)
    stats["distinct"] = len(merged)
    return merged


def slide_and_keep(space: GraspingSpace, loops: list, centre: np.ndarray | None, p: LoopParams,
                   min_length: float, stats: dict) -> list:
    """The `loops` slid towards `centre` (3,) when given
    (:func:`slide_towards`) and merged, without those left farther than
    :attr:`LoopParams.max_violation_voxels` off G_r, shortest first."""
    if centre is not None:
        stats["slid"] = slide_towards(space, loops, np.asarray(centre, float), p, min_length)
        loops = merge_duplicates(loops, p.merge_voxels * space.spacing, length_ratio=p.merge_length_ratio)
        stats["distinct_after_slide"] = len(loops)
    limit = p.max_violation_voxels * space.spacing
    stats["off_space"] = sum(l.violation > limit for l in loops)
    return sorted((l for l in loops if l.violation <= limit), key=lambda l: l.length)


def trace(space: GraspingSpace, bases: np.ndarray, radius: float, min_value: float, p: LoopParams,
          progress=None, batches: int = 10) -> dict:
    """Raw p-based loops from every base point (Rust, parallel), in batches so
    progress can be reported."""
    vox = space.spacing
    bases = np.ascontiguousarray(bases, dtype=np.float64).reshape(-1, 3)
    parts = np.array_split(np.arange(len(bases)), max(1, min(batches, len(bases))))
    out = {"points": [], "base": [], "is_maximum": [], "value": [], "separation": [], "critical": []}
    stats: dict = {}
    for k, idx in enumerate(parts):
        res = _core.trace_loops(np.ascontiguousarray(space.mask), np.asarray(space.origin, float), vox,
                                bases[idx], radius, min_value, p.min_separation_voxels * vox,
                                p.suppress_voxels * vox, p.max_per_base)
        out["points"].extend(res["points"])
        out["base"].extend(idx[res["base"]] if len(res["base"]) else [])
        for key in ("is_maximum", "value", "separation", "critical"):
            out[key].extend(res[key])
        for key, v in res["stats"].items():
            stats[key] = stats.get(key, 0) + v
        if progress:
            progress(int(idx[-1]) + 1 if len(idx) else 0, len(bases))
    out["stats"] = stats
    return out


def tighten(space: GraspingSpace, loops: list, spacing: float, levels: int, p: LoopParams,
            min_length: float, max_iterations: int | None = None) -> list:
    """Tighten closed polylines (list of (k, 3)) in parallel (Rust) to vertex
    `spacing` (metres), coarse-to-fine over `levels` halvings. Each result
    is a dict: ``points`` (m, 3), ``length`` (metres), ``collapsed`` (shorter
    than `min_length`: it enclosed nothing), ``diverged`` (it grew past
    ``GROWTH_LIMIT`` = 3 times its length and was given up: the field could
    not hold it; see ``rust/core/src/tighten.rs``), ``converged``,
    ``iterations`` and ``violation`` (metres)."""
    if not loops:
        return []
    return _core.tighten_loops(np.ascontiguousarray(space.field), np.asarray(space.origin, float),
                               space.spacing, space.r, space.max_level, np.ascontiguousarray(space.constraints),
                               [np.ascontiguousarray(l, dtype=np.float64) for l in loops],
                               spacing, levels, max_iterations or p.max_iterations, p.tolerance,
                               min_length, p.check_from_resampled)


#: Cells along the longest axis of a 50³ grid, the grid phase A's levels,
#: tolerance and iteration limit were set on.
REFERENCE_CELLS = cells_along_longest(50)


def coarse_flow(space: GraspingSpace, p: LoopParams) -> tuple:
    """(levels, params) of phase A, the coarse tightening of every raw loop,
    on `space`: on a grid finer than 50³, one more level per doubling or
    part of one (so the coarsest vertex spacing is never finer in metres
    than at 50³: with the levels rounded instead, at 70³ a circle 20 mm
    off a sphere's centre was still creeping when called converged), and the
    tolerance divided and the iteration limit multiplied by k² for a grid k
    times finer. A Laplacian step at vertex spacing h moves a loop by about
    h²κ/2 (κ its curvature in G_r): without this, at 100³ loops that enclose
    nothing, or circles round a sphere 5–9% short of a great circle, were
    still sliding when the tolerance called them converged. Unchanged at
    50³ and below."""
    ratio = max(space.shape) / REFERENCE_CELLS
    if ratio <= 1.0:
        return 2, p
    k2 = ratio ** 2
    levels = 2 + int(np.ceil(np.log2(ratio)))
    return levels, replace(p, tolerance=p.tolerance / k2, max_iterations=int(round(p.max_iterations * k2)))


def finish_tightening(space: GraspingSpace, results: list, p: LoopParams, min_length: float) -> list:
    """Results of :func:`tighten` with every loop that stopped at the
    iteration limit still moving tightened on, coarse to fine
    (:attr:`LoopParams.finish_levels`), from where it stopped.

    Laplacian shortening moves a polyline of n vertices by O(1/n²) per
    step, so at fine grids a loop that encloses nothing can still be
    sliding when the limit is reached and would be reported as a caging
    loop (at 100³ the best loop of a sphere was a 0.14 m small circle).
    Loops still unconverged after this are left marked so."""
    todo = [i for i, t in enumerate(results) if is_loop(t) and not t["converged"]]
    if not todo:
        return results
    again = tighten(space, [results[i]["points"] for i in todo], p.vertex_spacing_voxels * space.spacing,
                    p.finish_levels, p, min_length, max_iterations=p.finish_iterations)
    results = list(results)
    for i, t in zip(todo, again):
        results[i] = t
    return results


def is_loop(tightened: dict) -> bool:
    """Whether a result of :func:`tighten` is still a loop round something:
    it neither collapsed nor diverged."""
    return not (tightened["collapsed"] or tightened["diverged"])


def merge_duplicates(loops: list, tolerance: float, samples: int = 48,
                     length_ratio: float = float("inf")) -> list:
    """Greedy merge, shortest first (Rust): a loop within `tolerance`
    (symmetric mean closest-point distance, metres) of a kept one, and
    whose polyline length differs from it by at most `length_ratio` of the
    shorter (default: any), adds to its support."""
    order = sorted(range(len(loops)), key=lambda i: loops[i].length)
    if not order:
        return []
    owner = _core.merge_loops([np.ascontiguousarray(loops[i].points, dtype=np.float64) for i in order],
                              float(tolerance), samples, float(length_ratio))
    kept = {}
    for pos, own in enumerate(owner):
        loop = loops[order[pos]]
        if own == pos:
            kept[pos] = loop
        else:
            twin = kept[int(own)]
            twin.support += loop.support
            twin.from_maximum &= loop.from_maximum
    return list(kept.values())


def slide_towards(space: GraspingSpace, loops: list, centre: np.ndarray, p: LoopParams,
                  min_length: float, max_steps: int = 60) -> int:
    """Move loops along the normal of their best-fit plane towards `centre`
    (3,), metres, while they stay caging loops of their length (within
    ``slide_tolerance``); the loops are changed in place and the number
    that moved is returned.

    A loop round a uniform bar (the arm of a pair of tweezers, a pillar) is
    as short anywhere along it: tightening leaves it where the base point
    that found it put it, so the plan's best loop sat somewhere different
    for every seed and every noisy copy of the object. The paper's first
    mechanical criterion wants the loop's centre near the centre of gravity;
    sliding puts it as near as the shape allows. Each step translates the
    loop by ``slide_voxels`` (less for the last) and re-tightens it (Rust,
    all sliding loops in one call); a step is taken only when the tightened
    loop moved at least half of it forwards (on a tapering part it slides
    back), did not collapse, and kept its length (off the end of a bar it
    shrinks, onto a thicker part it grows). A loop that, tightened in full
    where it stopped, still shortens or collapses goes back to where it was.
    Each loop's ``violation`` is that of the points it ends with.
    """
    step = p.slide_voxels * space.spacing
    state = []
    for loop in loops:
        normal = plane_normal(loop.points)
        ahead = float((centre - loop.points.mean(axis=0)) @ normal)
        if abs(ahead) >= 0.5 * step:
            state.append({"loop": loop, "direction": normal * np.sign(ahead), "ahead": abs(ahead),
                          "start": (loop.points, loop.length, loop.violation), "moved": False})
    low, high = 1 - p.slide_tolerance, 1 + p.slide_tolerance
    for _ in range(max_steps):
        active = [s for s in state if s["ahead"] >= 0.5 * step]
        if not active:
            break
        shifts = [min(step, s["ahead"]) for s in active]
        trial = [s["loop"].points + h * s["direction"] for s, h in zip(active, shifts)]
        res = tighten(space, trial, p.vertex_spacing_voxels * space.spacing, 1, p, min_length, max_iterations=60)
        for s, h, t in zip(active, shifts, res):
            loop, start_length = s["loop"], s["start"][1]
            forward = float((t["points"].mean(axis=0) - loop.points.mean(axis=0)) @ s["direction"])
            if not is_loop(t) or not low * start_length <= t["length"] <= high * start_length or forward < 0.5 * h:
                s["ahead"] = 0.0  # stop here
                continue
            loop.points, loop.length, loop.violation = t["points"], t["length"], t["violation"]
            s["ahead"] -= forward
            s["moved"] = True
    slid = [s for s in state if s["moved"]]
    settled = tighten(space, [s["loop"].points for s in slid], p.vertex_spacing_voxels * space.spacing, 1, p,
                      min_length)
    count = 0
    for s, t in zip(slid, settled):
        if not is_loop(t) or t["length"] < s["loop"].length * (1 - p.probe_shortening):
            s["loop"].points, s["loop"].length, s["loop"].violation = s["start"]
        else:
            count += 1
    return count


def mean_apart(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean closest-vertex distance (m) between polylines a (n, 3)
    and b (m, 3), both sampled finely (tightened loops: half a voxel)."""
    return 0.5 * (cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean())


def survives(space: GraspingSpace, loops: list, grown: float, p: LoopParams, min_length: float) -> np.ndarray:
    """Whether each Loop of `loops` is still there in `space`, the grasping
    space of an object grown by `grown` metres (the offset r + grown of the
    same samples): tightened there it neither collapses nor diverges, ends
    within :attr:`LoopParams.max_violation_voxels` of the space, and moves
    no more than the growth plus a voxel (mean closest-vertex distance), as
    a loop round the same part does; a loop whose passage the growth closed
    jumps round a bigger part or is lost. Returns (len(loops),) bool."""
    if not loops:
        return np.zeros(0, dtype=bool)
    res = tighten(space, [l.points for l in loops], p.vertex_spacing_voxels * space.spacing, 2, p, min_length)
    return np.array([is_loop(t) and t["violation"] <= p.max_violation_voxels * space.spacing
                     and mean_apart(t["points"], l.points) <= grown + space.spacing
                     for t, l in zip(res, loops)], dtype=bool)


def is_stable(space: GraspingSpace, loop: Loop, p: LoopParams, min_length: float) -> bool:
    """Whether no slight perturbation shortens `loop` (§III-A's stable
    grasp): :func:`probe_stability`'s verdict."""
    return probe_stability(space, loop, p, min_length)["stable"]


def probe_stability(space: GraspingSpace, loop: Loop, p: LoopParams, min_length: float) -> dict:
    """The stability probe of `loop` and its verdict.

    Two probes shift the loop both ways along the normal of its best-fit
    plane and tighten the shifted copies beside the loop itself:

    1. by :attr:`LoopParams.probe_voxels`: either side coming back shorter
       (by more than :attr:`LoopParams.probe_shortening`) means the loop
       slides, off a taper or the end of a part;
    2. by :attr:`LoopParams.probe_girth_fraction` of its radius, coarse to
       fine: both sides shorter, or lengths that peak between the sides
       (:func:`peaks_between`) and bend like a parabola when shifted half
       as far (:func:`bends_like_a_parabola`), mean the loop sits on a
       girth maximum, a great circle of a sphere or a loop round the
       outside of a torus, which the small shift cannot tell from a
       neutral loop.

    Returns a dict: ``stable`` (bool), and the lengths of the shifted
    copies over the loop's own, each a pair (+ side, − side along the
    normal; 0 for a copy that collapsed): ``small`` (probe 1), ``girth``
    (probe 2, shift ±s) and ``half`` (±s/2); a probe that the verdict did
    not need is None. A loop near a threshold (one side 1–2% shorter at the
    girth shift, say) is a marginal one whose verdict can flip with the
    seed or the noise (see docs/results/noise.md).
    """
    n = plane_normal(loop.points)
    spacing = p.vertex_spacing_voxels * space.spacing
    small = p.probe_voxels * space.spacing
    out = {"stable": False, "small": shifted_lengths(space, loop.points, n, small, spacing, 1, p, min_length),
           "girth": None, "half": None}
    if min(out["small"]) < 1 - p.probe_shortening:
        return out
    large = max(small, p.probe_girth_fraction * loop.length / (2 * np.pi))
    full = out["girth"] = shifted_lengths(space, loop.points, n, large, spacing, p.probe_girth_levels, p,
                                          min_length)
    if max(full) < 1 - p.probe_shortening:  # both sides shorter
        return out
    if not peaks_between(*full, p.probe_shortening):
        out["stable"] = True
        return out
    out["half"] = shifted_lengths(space, loop.points, n, large / 2, spacing, p.probe_girth_levels, p, min_length)
    out["stable"] = not bends_like_a_parabola(out["half"], full)
    return out


#: How near the loop (in shifts s) the parabola of :func:`peaks_between`
#: must peak.
PEAK_WITHIN = 0.75


def peaks_between(plus: float, minus: float, shortening: float) -> bool:
    """Whether the parabola through 1 at 0 and the lengths ``plus`` and
    ``minus`` (relative to the loop's own) of the loop shifted by ±s bends
    down by more than ``shortening`` at ±s (their mean is that much shorter)
    and peaks within :data:`PEAK_WITHIN` s of the loop: a loop left a
    little off a girth maximum.

    A circle 4 mm above a sphere's great circle, still creeping when
    tightening stops on a 60³ grid, comes back 2.3% shorter on one side and
    only 0.2% on the other (peak 0.4 s away; 0.5 s at 70³, 5 mm). Loops on
    a flank bend down as much but peak farther: in the fit of Fertility's
    cloud at noise 0.01 (seed 1) its clean best loop, 1.9% shorter one way
    and 0.5% longer the other, peaks 0.85 s away; one in a dip of the clean
    mesh, 1.6% shorter and 0.8% longer, 1.5 s away. A copy that collapsed
    (0) gives no parabola.
    """
    if min(plus, minus) == 0.0:
        return False
    bend = (plus + minus) / 2 - 1  # the parabola b·u + c·u² at u = ±1: c = bend, b = slope
    slope = (plus - minus) / 2
    return bend < -shortening and abs(slope) <= 2 * PEAK_WITHIN * -bend  # |peak| = |b| / 2|c|


#: A parabola bends at half the shift a quarter as much as at the shift; a
#: loop on a plateau beside a drop (one of Yoga's: flat to ±s/2, then 4.6%
#: shorter on one side) bends a fifteenth as much. Below this fraction the
#: three lengths of :func:`peaks_between` are not read as a girth maximum.
PARABOLA_HALF_BEND = 1 / 8


def bends_like_a_parabola(half: tuple, full: tuple) -> bool:
    """Whether the loop's lengths shifted by ±s/2 (``half``, a pair relative
    to its own) bend down at least :data:`PARABOLA_HALF_BEND` as much as
    those shifted by ±s (``full``), as they do across a girth maximum."""
    if min(half) == 0.0:
        return False
    return 1 - sum(half) / 2 >= PARABOLA_HALF_BEND * (1 - sum(full) / 2)


def shifted_lengths(space: GraspingSpace, points: np.ndarray, normal: np.ndarray, shift: float, spacing: float,
                    levels: int, p: LoopParams, min_length: float) -> tuple:
    """Lengths of `points` (k, 3) shifted by ±`shift` metres along `normal`
    (3,) and tightened (60 steps per level), over the length of the loop
    itself tightened alike; 0 for a copy that collapsed or diverged."""
    res = tighten(space, [points, points + shift * normal, points - shift * normal], spacing, levels, p,
                  min_length, max_iterations=60)
    ref = res[0]["length"]
    return tuple(t["length"] / ref if is_loop(t) else 0.0 for t in res[1:])


@dataclass(frozen=True)
class RopeParams:
    """The rope test's pushes: steps of ``step_voxels`` voxels along each
    normal of the loop's plane, each followed by ``iterations`` tightening
    steps, until the rope is blocked (it moved less than ``blocked`` of a
    step forward) or has left the grid. It *slides off* when a pushed copy
    collapses or comes back shorter than ``1 − shortening`` of the rope's
    own length."""

    step_voxels: float = 2.0
    blocked: float = 0.25
    shortening: float = 0.03
    iterations: int = 80


def free_space(space: GraspingSpace) -> GraspingSpace:
    """`space` without its hull and the scene's half-spaces: the object's
    free space {f ≥ r} on the grid (the field keeps its border value beyond
    the grid). The table is left out too: once lifted, the object is off
    it, and a rope that only the table holds in place cages nothing."""
    return replace(space, hull=np.zeros((0, 4)), keep_out=np.zeros((0, 4)), mask=space.field >= space.r)


def rope_test(space: GraspingSpace, loops: list, p: LoopParams, min_length: float,
              params: RopeParams = RopeParams()) -> list:
    """Whether each loop holds as a rope of radius r in the object's free
    space (module docstring): a list of dicts, one per loop, with ``holds``
    (bool), ``length`` (m, the rope tightened without the hull; 0 when it
    collapsed) and ``reason`` ('' when it holds)."""
    if not loops:
        return []
    free = free_space(space)
    spacing = p.vertex_spacing_voxels * space.spacing
    step = params.step_voxels * space.spacing
    most = int(np.ceil(max(space.shape) / params.step_voxels))
    out, ropes = [], []
    for t in tighten(free, [l.points for l in loops], spacing, 2, p, min_length):
        if not is_loop(t):
            out.append({"holds": False, "length": 0.0,
                        "reason": "tightened without the hull, the rope shrinks to nothing: it slides off"})
            continue
        out.append({"holds": True, "length": float(t["length"]), "reason": ""})
        normal = plane_normal(t["points"])
        for sign in (1.0, -1.0):
            ropes.append({"index": len(out) - 1, "points": np.asarray(t["points"]), "normal": sign * normal,
                          "length": float(t["length"]), "moving": True})
    for _ in range(most):
        active = [s for s in ropes if s["moving"] and out[s["index"]]["holds"]]
        if not active:
            break
        res = tighten(free, [s["points"] + step * s["normal"] for s in active], spacing, 1, p, min_length,
                      max_iterations=params.iterations)
        for s, t in zip(active, res):
            if not is_loop(t) or t["length"] < (1 - params.shortening) * s["length"]:
                out[s["index"]].update(holds=False, reason=slide_reason(t, s["length"]))
                continue
            forward = float((t["points"].mean(axis=0) - s["points"].mean(axis=0)) @ s["normal"])
            s["moving"] = forward >= params.blocked * step
            s["points"] = np.asarray(t["points"])
    return out


def slide_reason(tightened: dict, length: float) -> str:
    """Why a pushed rope failed: it collapsed, or came back shorter than
    its own `length` (metres)."""
    what = ("shrinks to nothing" if not is_loop(tightened)
            else f"comes back {100 * (1 - tightened['length'] / length):.0f}% shorter")
    return f"pushed along its normal and tightened without the hull, the rope {what}: it slides off"
