"""Typed stubs of the Rust core (rust/py/src/lib.rs), checked against the
compiled module by tests/unit/test_core_stub.py.

Every array is float64 unless stated; lengths are metres. Functions release
the GIL while they compute and run in parallel over their items (rayon).
"""

from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

class TraceStats(TypedDict):
    bases_used: int
    saddles: int
    maxima: int
    traced: int
    kept: int

class TracedLoops(TypedDict):
    points: list[NDArray[np.float64]]  # per loop (k, 3), a closed polyline, first point not repeated
    base: NDArray[np.int64]  # (l,) index of the base point each loop was traced from
    is_maximum: NDArray[np.bool_]  # (l,) traced from a maximum of the distance field, else from a saddle
    value: NDArray[np.float64]  # (l,) D_p at the critical point (half the raw loop's length), metres
    separation: NDArray[np.float64]  # (l,) separation of the loop's two halves, metres
    critical: NDArray[np.float64]  # (l, 3) the critical point each loop passes
    stats: TraceStats

class TightenedLoop(TypedDict):
    points: NDArray[np.float64]  # (k, 3) the tightened polyline
    length: float  # metres
    collapsed: bool  # shrank below min_length
    converged: bool
    iterations: int
    violation: float  # metres: the largest miss of a vertex (clearance lacking, or outside the hull)
    diverged: bool  # grew past its growth limit and was given up: no caging loop

def rbf_evaluate(centres: NDArray[np.float64], weights: NDArray[np.float64], poly: NDArray[np.float64],
                 points: NDArray[np.float64]) -> NDArray[np.float64]:
    """f (m,) at points (m, 3) of the RBF with centres (n, 3), weights (n,)
    and linear polynomial poly (4,)."""

def rbf_derivatives(centres: NDArray[np.float64], weights: NDArray[np.float64], poly: NDArray[np.float64],
                    points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                          NDArray[np.float64]]:
    """(f (m,), gradient (m, 3), Hessian (m, 3, 3)) at points (m, 3)."""

def rbf_gradient(centres: NDArray[np.float64], weights: NDArray[np.float64], poly: NDArray[np.float64],
                 points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(f (m,), gradient (m, 3)) at points (m, 3): those of rbf_derivatives,
    the same numbers, without the Hessian's work."""

def trace_loops(mask: NDArray[np.bool_], origin: NDArray[np.float64], spacing: float, bases: NDArray[np.float64],
                radius: float, min_value: float, min_separation: float, suppress_radius: float,
                max_per_base: int) -> TracedLoops:
    """Loops traced in the grasping space `mask` (nx, ny, nz) bool on the
    grid of `origin` (3,) and `spacing` from the saddles and maxima of the
    distance fields of every base point (b, 3)."""

def tighten_loops(field: NDArray[np.float64], origin: NDArray[np.float64], spacing: float, level: float,
                  level_max: float, hull: NDArray[np.float64], loops: list[NDArray[np.float64]],
                  vertex_spacing: float, levels: int, max_iterations: int, tolerance: float, min_length: float,
                  check_from_resampled: bool) -> list[TightenedLoop]:
    """Each closed polyline of `loops` ((k, 3) each) tightened against
    f ≥ level, f sampled on the grid `field` (nx, ny, nz) of `origin` (3,)
    and `spacing`, and inside the hull half-spaces (p, 4) (a, b, c, d:
    a x + b y + c z ≤ d), between f = level and level_max."""

def merge_loops(loops: list[NDArray[np.float64]], tolerance: float, samples: int,
                max_length_ratio: float = ...) -> NDArray[np.int64]:
    """(l,) per loop, in the given order, the index of the kept loop it
    duplicates (its own when kept); loops within `tolerance` metres at
    `samples` points along them merge."""

def farthest_points(points: NDArray[np.float64], count: int, first: int) -> NDArray[np.int64]:
    """(count,) indices into points (n, 3) in farthest-point order from `first`."""

class MeshDistance:
    """Exact closest points on a triangle mesh: vertices (v, 3), faces (f, 3) int64."""

    def __init__(self, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> None: ...
    def closest(self, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                            NDArray[np.int64]]:
        """(closest points (n, 3), distances (n,) metres, face indices (n,),
        -1 where none) for points (n, 3)."""

class SampleDistance:
    """The object's surface samples (n, 3) for the hand's checks, each with
    an optional uncertainty (n,) metres: how far outside the sample the
    true surface may lie. A k-d tree answers nearest-sample queries with
    the arithmetic of scipy's cKDTree (the same distances bit for bit;
    +inf, like cKDTree's, without samples)."""

    def __init__(self, samples: NDArray[np.float64], uncertainty: NDArray[np.float64] | None = None) -> None: ...
    def distance(self, points: NDArray[np.float64], grown: bool = False) -> NDArray[np.float64]:
        """(m,) metres from points (m, 3) to the nearest sample; with
        `grown` (and uncertainties) to the nearest of the 8 nearest
        samples' balls, distance less uncertainty."""
    def largest_cosines(self, points: NDArray[np.float64], axes: NDArray[np.float64],
                        reach: float) -> NDArray[np.float64]:
        """(k,) per point (k, 3) and unit axis (k, 3): the largest cosine of
        the angle between the axis and the direction to a sample within
        `reach` metres, -1 when none is (the widest free cone's cos θ)."""

class Hand:
    """A hand's kinematics (cageloop.gripper.HandModel): `links` lengths per
    finger (metres, base first), capsule `finger_radius` (m), finger
    `bases` (f, 2) as (y, z) on the palm face (m), `spreads` (f,) whether
    each finger's flexion plane turns with the spread, joint limits
    (low, high) in degrees for the proximal and for every other link."""

    def __init__(self, *, links: list[float], finger_radius: float, bases: NDArray[np.float64],
                 spreads: list[bool], proximal_limits: tuple[float, float],
                 distal_limits: tuple[float, float]) -> None: ...
    def finger_points(self, finger: int, spread: float, angles: list[float]) -> NDArray[np.float64]:
        """(links + 1, 3) joint positions of finger `finger` in the hand
        frame, base first, for the spread and relative link angles
        (degrees; links without an angle at 0)."""
    def axis_samples(self, *, spread: float, angles: NDArray[np.float64], frames: NDArray[np.float64],
                     spacing: float) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """(points (N, 3), counts (m,) int64): the finger link axes of the
        posture (spread, angles (f, links) degrees) placed by each frame
        (m, 4, 4) or a single (4, 4), at most `spacing` metres apart along
        each link with both ends, fingers and links in order, frame after
        frame."""
    def finger_penetration(self, finger: int, angles: list[float], pose: NDArray[np.float64],
                           object: SampleDistance, spacing: float = ...) -> float:
        """Metres, 0 when clear: how far the capsules of the first
        len(angles) links of finger `finger` (spread 0), placed by `pose`
        (4, 4), reach into `object`'s grown samples (capsule radius less
        distance, largest over the axis sampled every `spacing` m)."""
    def wrap(self, *, plus: NDArray[np.float64], minus: NDArray[np.float64], pose: NDArray[np.float64],
             object: SampleDistance, threshold: float, spacing: float = ..., step: float = ...,
             refine: int = ...) -> NDArray[np.float64]:
        """(f, links) relative joint angles, degrees, of the hand at `pose`
        (4, 4) wrapped round a loop: each finger closes along its branch
        (`plus` (k, 2) for the fingers at y ≥ 0, `minus` (k, 2) for the
        others; hand-frame x, y from the origin o, half way round) until
        its penetration passes `threshold` metres; angles are scanned from
        the target back in `step` degrees, then bisected `refine` times."""

def palm_points(*, frames: NDArray[np.float64], disc: NDArray[np.float64], thickness: float,
                layers: int) -> NDArray[np.float64]:
    """(m, p · layers, 3) points filling the palm cylinder of each frame
    (m, 4, 4) or (4, 4): the face disc `disc` (p, 3), per point its ring
    radius (m) and the cosine and sine of its angle about Dir1, in the
    plane through the frame's origin normal to Dir1, repeated in `layers`
    (at least 2) evenly spaced layers to `thickness` metres along Dir1."""
