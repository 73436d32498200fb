"""Stage 2 (paper §V-A): the r-offset surface S_r = {f = r} from an RBF fit.

    f(x) = Σ_i w_i ‖x − c_i‖ + c0 + c1·x + c2·y + c3·z

interpolating f = 0 at surface samples x_i and f = d_i at the offset points
x_i + d_i·n_i, with the four side conditions Σw_i = Σw_i·c_i = 0. The paper
takes d_i = r. Where another part of the surface is closer than r to the
offset point (a hole or a gap narrower than 2r), d_i is reduced until the
offset point's nearest surface point is its own x_i (Carr et al. 2001);
without that rule the field would claim clearance that is not there and
narrow holes would stay open.

Centres are a farthest-point subset of the samples (``centres`` of them, on
and off the surface: 2×centres RBF terms), because the dense solve is cubic.
The fit's accuracy on held-out samples is measured on every fit and stored
in :attr:`OffsetField.accuracy`; `tests/unit/test_cloud.py` checks it on a torus
against the exact offset distance.

Point clouds (issue 4) use the same fit, with the same reduced centre set
(1000 farthest-point samples, 2000 terms, plus 300 far-field and, for
scans, about 1000 shadow constraints: a dense solve of about a second for
clouds of any size; a 100,000-point torus cloud, thinned to 20,000 samples,
fits the exact torus to 0.07 mm and its exact offset to 0.05 mm, p95).
Noise is removed before the fit, by projecting every point onto the plane
of a neighbourhood
sized to the cloud's own noise, and on very noisy clouds the points left
far off the surface are dropped (:func:`cageloop.cloud.prepare.prepare`); clouds
also bring extra ``constraints`` that close S_r where no sensor saw the
surface (:func:`cageloop.cloud.constraints.far_field_constraints`,
:func:`cageloop.cloud.constraints.shadow_constraints`), and samples on sheets thinner
than the noise are two-sided: offset points on both faces
(:func:`cageloop.cloud.orient.orient_without_views`; a back offset is kept only
when at least :attr:`FitParams.back_offset_min` of r is free behind the sample, so
thin parts sampled on both faces stay solid). For clouds the held-out accuracy
is measured against the cloud's own (denoised) samples, not the unknown
true surface; `benchmarks/noise.py` measures against the true mesh.

Smoothing (λ of :func:`solve_rbf`): meshes interpolate exactly (λ = 0);
clouds use λ = :attr:`FitParams.cloud_smoothing` × their size, chosen by
``benchmarks/noise.py --smoothing`` on Kitten at 0.20 m (r = 12.5 mm): with
noise 0.01 and 0.03 of the size, λ = 0, 0.001, 0.003, 0.01, 0.03 m moved the
best loop 0.0051, 0.0050, 0.0050, 0.0065, 0.093 (0.01) and 0.036, 0.036,
0.038, 0.041, 0.052 (0.03) of the size from the clean mesh's loop, while the
smallest clearance of any reported loop from the true mesh went from 5.4 mm
(λ = 0, below r − one voxel = 7.4 mm) to 7.1, 10.7, 10.6, 11.7 mm at 0.03:
λ = 0.003 m removes the loops that noise lets too close for little shift.
On two-view scans it kept every reported loop of Torus, Kitten and
Fertility (seeds 0–2) 8.8 mm or more from the true mesh (r − voxel = 8.0).
Those close loops came from stray points (:func:`cageloop.cloud.stray.stray_points`);
clouds noisy enough to have them filtered out are not smoothed
(:attr:`FitParams.filtered_cloud_smoothing`, :func:`fit_surface_offset`).
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist
from threadpoolctl import threadpool_limits

from .. import _core
from ..cloud.normals import NORMAL_NEIGHBOURS, noise_level
from ..core.errors import CageloopInputError
from ..core.spread import spread_subset


@dataclass(frozen=True)
class FitParams:
    """Tuning of the planner's fit of f (:func:`fit_surface_offset`).

    Attributes
    ----------
    cloud_smoothing : float
        Smoothing λ for point clouds, a fraction of the object's size
        (longest bounding-box extent): 0.003 m at 0.20 m. Meshes use 0.
    filtered_cloud_smoothing : float
        The same for clouds whose stray points were filtered out: they
        interpolate (see :func:`fit_surface_offset`).
    filtered_roughness_factor : float
        The offsets of such filtered clouds tolerate this many times the
        samples' roughness (:func:`offset_tolerance`). benchmarks/noise.py at 0.03,
        seeds 0–2: Fertility keeps its clean best loop in 3 seeds instead
        of 1 (Δ best median 0.109 → 0.019), every loop still r − voxel from
        the true mesh.
    free_space_terms : int
        Free-space bounds a scan's first fit breaks that its second fit is
        held to (:func:`broken_bounds`).
    back_offset_min : float
        A two-sided sample's back offset is used only when at least this
        fraction of r is free behind it (a sheet, not a thin part with two
        sides).
    """

    cloud_smoothing: float = 0.015
    filtered_cloud_smoothing: float = 0.0
    filtered_roughness_factor: float = 2.0
    free_space_terms: int = 500
    back_offset_min: float = 0.5


@dataclass
class OffsetField:
    """A fitted offset RBF.

    Attributes
    ----------
    centres : (c, 3) float
        RBF centres, metres (surface samples first, then offset points).
    weights : (c,) float
        RBF weights.
    poly : (4,) float
        Linear polynomial [c0, c1, c2, c3].
    r : float
        The offset, metres: the finger sweep radius (plus a scan's extra
        clearance or a given one, :func:`cageloop.planner.pipeline.extra_clearance`).
    accuracy : dict
        Residuals on held-out samples, metres: ``surface_median``,
        ``surface_p95`` (|f| on the surface) and ``offset_median``,
        ``offset_p95`` (|f − d| at offset points).
    terms : dict
        What the centres are: ``surface``, ``offset`` (of which
        ``back_offset`` on the back of two-sided samples) and
        ``constraints`` counts, and the ``smoothing`` λ (metres).
    """

    centres: np.ndarray
    weights: np.ndarray
    poly: np.ndarray
    r: float
    accuracy: dict = field(default_factory=dict)
    terms: dict = field(default_factory=dict)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """f at points (n, 3) → (n,)."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return _core.rbf_evaluate(self.centres, self.weights, self.poly, pts)

    def derivatives(self, points: np.ndarray):
        """(f (n,), ∇f (n, 3), Hessian (n, 3, 3)) at points (n, 3)."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return _core.rbf_derivatives(self.centres, self.weights, self.poly, pts)

    def gradient(self, points: np.ndarray):
        """(f (n,), ∇f (n, 3)) at points (n, 3): those of :meth:`derivatives`
        without the Hessian."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return _core.rbf_gradient(self.centres, self.weights, self.poly, pts)

    def project(self, points: np.ndarray, iterations: int = 4) -> np.ndarray:
        """Newton steps along ∇f moving points (n, 3) onto S_r = {f = r}."""
        x = np.array(points, dtype=np.float64).reshape(-1, 3)
        for _ in range(iterations):
            f, g = self.gradient(x)
            gg = np.maximum(np.einsum("ij,ij->i", g, g), 1e-18)
            x += ((self.r - f) / gg)[:, None] * g
        return x


def offset_tolerance(points: np.ndarray, surface: cKDTree, roughness_factor: float = 0.0, seed: int = 0) -> float:
    """How much nearer than d another sample may come to an offset point
    x + d·n (:func:`safe_offsets`), metres: the median spacing of the
    samples (n, 3), or ``roughness_factor`` × their roughness (the
    :func:`cageloop.cloud.normals.noise_level` of 30-point neighbourhoods) when
    that is more. ``surface`` is the k-d tree of the samples.

    Why the roughness: a denoised noisy cloud stays rough (1.1–1.7 mm at
    noise 0.03 of the benchmark models' size, against a spacing of
    0.9–1.6 mm), and a sample in a dip of that roughness has neighbours
    nearer to its own offset point than itself after a few millimetres,
    so the rule, meant for other parts of the surface within r, cut the
    offsets at the roughness instead (median 0.41 r on Fertility, 0.17 r
    on the Tweezers' arms), f rose too slowly and S_r swelled.
    """
    spacing = float(np.median(surface.query(points, k=2)[0][:, 1]))
    if roughness_factor <= 0.0:
        return spacing
    return max(spacing, roughness_factor * noise_level(points, NORMAL_NEIGHBOURS, seed=seed))


def safe_offsets(points: np.ndarray, normals: np.ndarray, r: float, surface: cKDTree,
                 tolerance: float) -> np.ndarray:
    """Offset distance d_i ≤ r per sample such that x_i + d_i·n_i is no closer
    than d_i − tolerance to any surface sample (bisection, 12 steps)."""
    def clear(d):
        gap, _ = surface.query(points + d[:, None] * normals)
        return gap >= d - tolerance

    d = np.full(len(points), float(r))
    bad = ~clear(d)
    lo, hi = np.zeros(bad.sum()), d[bad].copy()
    sub_pts, sub_nrm = points[bad], normals[bad]
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        gap, _ = surface.query(sub_pts + mid[:, None] * sub_nrm)
        ok = gap >= mid - tolerance
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    d[bad] = lo
    return d


def solve_rbf(centres: np.ndarray, values: np.ndarray, smoothing: float = 0.0):
    """Solve the paper's system for weights (c,) and poly (4,).

    ``smoothing`` λ ≥ 0 (metres) turns interpolation into the smoothing
    spline of Carr et al. 2001 (§3.3): the matrix A becomes A − λI, so the
    fit misses each value by λ·|w_i| instead of wiggling through noise
    (A − λI, not A + λI, because φ(t) = t is conditionally negative definite).
    """
    c = len(centres)
    a = cdist(centres, centres)
    if smoothing:
        a[np.diag_indices(c)] -= float(smoothing)
    p = np.hstack([np.ones((c, 1)), centres])
    system = np.zeros((c + 4, c + 4))
    system[:c, :c] = a
    system[:c, c:] = p
    system[c:, :c] = p.T
    rhs = np.concatenate([values, np.zeros(4)])
    try:
        # one BLAS thread: multi-threaded OpenBLAS spin-waits and slows down
        # many-fold when the cores are shared (measured: 0.3 s → 5 s)
        # an ill-conditioning warning is dropped: far from the origin (a scan's
        # world frame) or very large, the polynomial block dominates, yet
        # the solution is as good there (held-out residuals in f.accuracy)
        with threadpool_limits(1, user_api="blas"), warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            sol = scipy.linalg.solve(system, rhs, assume_a="sym", check_finite=False)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError) as exc:
        raise CageloopInputError(f"the offset surface cannot be fitted: {exc}") from None
    return sol[:c], sol[c:]


def fit_offset_field(points: np.ndarray, normals: np.ndarray, r: float, centres: int = 1000,
                     seed: int = 0, smoothing: float = 0.0, constraints=None,
                     two_sided: np.ndarray | None = None, roughness_factor: float = 0.0,
                     back_offset_min: float = FitParams.back_offset_min) -> OffsetField:
    """Fit f from dense oriented samples of the object's surface.

    Parameters
    ----------
    points : (n, 3) float
        Surface samples, metres (n should be ≥ 4·centres: the rest are
        used to check clearance and to measure the fit's accuracy).
    normals : (n, 3) float
        Outward unit normals at the samples.
    r : float
        Offset distance, metres.
    centres : int
        Number of surface samples used as RBF centres (each also gives one
        offset centre).
    smoothing : float
        λ of :func:`solve_rbf`, metres; 0 (default) interpolates exactly.
    constraints : (points (m, 3), values (m,)) or None
        Extra centres with prescribed values of f, metres, e.g. where a
        scan saw nothing (:attr:`cageloop.surface.load.Surface.constraints`); they
        are not used for clearance or accuracy. None (default) adds none.
    two_sided : (n,) bool or None
        Samples on sheets: each chosen one gets an offset point on both
        sides (x ± d·n). None (default): one side, along +n.
    roughness_factor : float
        The offsets' rule (:func:`safe_offsets`) tolerates samples nearer
        than d by the samples' spacing, or by this many times their
        roughness (:func:`cageloop.cloud.normals.noise_level` of 30-point
        neighbourhoods) when that is more; 0 (default): the spacing.
    back_offset_min : float
        A two-sided sample's back offset is kept when at least this
        fraction of r is free behind it (:attr:`FitParams.back_offset_min`).
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    surface = cKDTree(points)
    tolerance = offset_tolerance(points, surface, roughness_factor, seed)
    chosen = spread_subset(points, centres, seed)
    x, n = points[chosen], normals[chosen]
    d = safe_offsets(x, n, r, surface, tolerance=tolerance)
    keep = d > 0.05 * r  # an offset point squeezed onto the surface adds nothing
    if two_sided is not None:
        back = np.asarray(two_sided, dtype=bool)[chosen]
        x_back, n_back = x[back], -n[back]
        d_back = safe_offsets(x_back, n_back, r, surface, tolerance=tolerance)
        x, n, d = np.vstack([x, x_back]), np.vstack([n, n_back]), np.concatenate([d, d_back])
        # a back offset cut short by the far side of a part (thin, but with
        # two sampled sides) would put f > 0 inside it: only sheets get one
        keep = np.concatenate([keep, d_back >= back_offset_min * r])
    on_surface = points[chosen]
    all_centres = np.vstack([on_surface, x[keep] + d[keep, None] * n[keep]])
    values = np.concatenate([np.zeros(len(on_surface)), d[keep]])
    if constraints is not None and len(constraints[0]):
        all_centres = np.vstack([all_centres, np.asarray(constraints[0], dtype=np.float64).reshape(-1, 3)])
        values = np.concatenate([values, np.asarray(constraints[1], dtype=np.float64).reshape(-1)])
    weights, poly = solve_rbf(all_centres, values, smoothing)
    fitted = OffsetField(all_centres, weights, poly, float(r))
    fitted.terms = {"surface": int(len(on_surface)), "offset": int(keep.sum()),
                    "back_offset": int(keep[len(chosen):].sum()),
                    "constraints": int(len(all_centres) - len(on_surface) - keep.sum()),
                    "smoothing": float(smoothing)}
    fitted.accuracy = held_out_accuracy(fitted, points, normals, chosen, r, surface, tolerance, seed)
    return fitted


def held_out_accuracy(f: OffsetField, points, normals, chosen, r, surface, tolerance, seed) -> dict:
    """Residuals of f on up to 2000 samples that are not centres (their
    offsets by the fit's rule: :func:`safe_offsets` with ``tolerance``)."""
    rest = np.setdiff1d(np.arange(len(points)), chosen)
    if len(rest) == 0:
        return {}
    rng = np.random.default_rng(seed + 1)
    pick = rng.choice(rest, size=min(2000, len(rest)), replace=False)
    x, n = points[pick], normals[pick]
    d = safe_offsets(x, n, r, surface, tolerance=tolerance)
    on = np.abs(f(x))
    off = np.abs(f(x + d[:, None] * n) - d)
    return {
        "surface_median": float(np.median(on)),
        "surface_p95": float(np.percentile(on, 95)),
        "offset_median": float(np.median(off)),
        "offset_p95": float(np.percentile(off, 95)),
    }


def fit_surface_offset(surface, r: float, centres: int = 1000, seed: int = 0,
                       params: FitParams = FitParams()) -> OffsetField:
    """The planner's fit of f for a :class:`cageloop.surface.load.Surface`: meshes
    interpolate, clouds are smoothed (λ = ``params.cloud_smoothing`` ×
    size) unless their stray points were filtered out, and bring their
    constraints and two-sided samples. ``centres`` is capped at a quarter
    of the samples; `params` (:class:`FitParams`) holds the fit's tuning.

    Why filtered clouds interpolate: the smoothing kept the loops that
    noise let through from coming too close, and the strays were what let
    them through; it also lowers f near the offset points, so S_r swells.
    Measured with ``benchmarks/noise.py`` at noise 0.03 (filtered), seeds
    0–2: without smoothing every loop still keeps r − voxel from the true
    mesh (worst 8.4 mm for 7.4 mm) and the Tweezers found their clean best
    loop in three seeds instead of one. Their offsets' rule tolerates the
    roughness (:attr:`FitParams.filtered_roughness_factor`, :func:`offset_tolerance`).
    """
    size = float(np.ptp(surface.bounds, axis=0).max())
    filtered = bool((surface.cloud_info or {}).get("stray_filter"))
    fraction = params.filtered_cloud_smoothing if filtered else params.cloud_smoothing
    smoothing = fraction * size if surface.kind == "cloud" else 0.0
    fit = functools.partial(fit_offset_field, surface.points, surface.normals, r,
                            min(centres, len(surface.points) // 4), seed, smoothing=smoothing,
                            two_sided=surface.two_sided,
                            roughness_factor=params.filtered_roughness_factor if filtered else 0.0,
                            back_offset_min=params.back_offset_min)
    fitted = fit(constraints=surface.constraints)
    broken = broken_bounds(fitted, surface.free_space, params.free_space_terms)
    if broken is None:
        return fitted
    extra = broken if surface.constraints is None else (
        np.vstack([surface.constraints[0], broken[0]]), np.concatenate([surface.constraints[1], broken[1]]))
    refitted = fit(constraints=extra)
    refitted.terms["free_space"] = int(len(broken[1]))
    return refitted


def broken_bounds(f: OffsetField, bounds, count: int):
    """Of lower bounds of f (points (m, 3), values (m,), metres, or None),
    those `f` breaks (f < bound), every k-th in their order when more than
    `count`, as constraints (points, values); None when it breaks none.
    Holding the fit to just these is one step of an active-set method for
    the inequalities f ≥ bound: bounds the first fit keeps (a torus's hole,
    seen through from above, where the fit is right) do not pull S_r
    outwards. (A farthest-point subset of grid cells, which tie in their
    distances, changed with rounding: a mug 1e-13 m apart got another plan.)"""
    if bounds is None or len(bounds[1]) == 0:
        return None
    points, values = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    low = np.nonzero(f(points) < values)[0]
    if len(low) == 0:
        return None
    chosen = low[:: int(np.ceil(len(low) / count))]
    return points[chosen], values[chosen]
