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
