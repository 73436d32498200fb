"""Stage 9 (paper §III-A): ranking loops by the paper's mechanical criteria.

Each loop gets five terms, each in [0, 1], lower is better, and the score
Σ wᵢ·termᵢ (lower is better):

``centre``
    distance of the loop's centre (mean of its points) from the object's
    centre of gravity, over the object's longest extent (clipped at 1):
    a loop round the centre of gravity minimises the moment of inertia.
``tilt``
    angle between the loop's plane and the horizontal (the plane ⟂ gravity),
    over 90°: a horizontal loop lifts the object steadily.
``length``
    |L − L*| / L*, clipped at 1, with L* = 2h + the palm's knuckle span: the
    length the hand wraps best (each side's fingers cover about h); loops
    too short for palm and fingers and loops near the 4h limit score worse.
``stability``
    0 for a stable loop, 1 for one that holds only by symmetry.
``support``
    1 − ln(s)/ln(s*), clipped to [0, 1], where s is the loop's support (how
    many raw loops, each from one base point's distance field, merged into
    it) and s* = :data:`SUPPORT_TARGET` of the base points used: 1 for a
    loop found once, 0 from s*. Not one of the paper's criteria: a loop
    that only one or two of ~500 base points find threads a passage that
    sampling luck decides, and it comes and goes with the seed and with
    noise (measured: the best loop of Fertility at 0.20 m had support 2;
    with seeds 1–3 the best was another loop each time, 0.11–0.19 of the
    size away, and under noise 0.01 it was replaced by a support-1
    variant).

Default weights: centre 1, tilt 1, length 0.5, stability 0.5, support 1;
raising a weight makes its criterion decide more of the order. Feasible
grasps are listed before infeasible ones whatever their score, and among
those the ones whose open hand reaches the loop before those that meet the
object on the way in (:func:`cageloop.planner.pipeline.reachable`).

On clouds the planner calls very noisy (noise above
:func:`cageloop.planner.pipeline.noisy_above`, the clouds it warns about) the default
support weight is :data:`NOISY_CLOUD_WEIGHTS`' 3: there the fit's roughness
can hold a loop that few base points find and the true surface does not
(measured in ``benchmarks/noise.py`` at noise 0.03–0.07: every loop with
support below 10 among the first three of a noisy plan was 0.13–0.70 of
the size from the clean mesh's best loop; the Tweezers' first loop at 0.03
was such a loop, support 7 and 4 of 490 base points, in two of three
seeds). Weights the caller names are used as given.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.errors import CageloopInputError
from ..core.topology import plane_normal
from .gripper import Gripper

DEFAULT_WEIGHTS = {"centre": 1.0, "tilt": 1.0, "length": 0.5, "stability": 0.5, "support": 1.0}
#: Defaults for very noisy clouds (see the module docstring): weights 2 to
#: 5 order every plan of the noise benchmark alike; 3 leaves a margin.
NOISY_CLOUD_WEIGHTS = {**DEFAULT_WEIGHTS, "support": 3.0}

#: s* of the support term: loops found from this fraction of the base points
#: used (about 25 of 500) count as fully supported.
SUPPORT_TARGET = 0.05


def parse_weights(text: str | dict | None, defaults: dict = DEFAULT_WEIGHTS) -> dict:
    """Weights from ``"centre=2,tilt=1"`` (or a dict), merged over
    ``defaults``; unknown names and negative or non-finite values are errors."""
    weights = dict(defaults)
    if text is None:
        return weights
    items = text.items() if isinstance(text, dict) else (
        part.split("=", 1) if "=" in part else (part, None) for part in str(text).split(",") if part.strip())
    for name, value in items:
        name = str(name).strip()
        if name not in weights:
            raise CageloopInputError(f"unknown ranking weight '{name}': use {', '.join(DEFAULT_WEIGHTS)}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise CageloopInputError(f"ranking weight {name} needs a number, got {value!r}") from None
        if not math.isfinite(v) or v < 0:
            raise CageloopInputError(f"ranking weight {name} must be a finite number >= 0, got {value!r}")
        weights[name] = v
    return weights


def parse_gravity(value) -> np.ndarray:
    """Unit gravity direction (3,) from ``"0,0,-1"`` or a sequence."""
    try:
        g = np.array([float(x) for x in (value.split(",") if isinstance(value, str) else value)], float)
    except (TypeError, ValueError):
        raise CageloopInputError(f"gravity must be three numbers x,y,z, got {value!r}") from None
    if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0:
        raise CageloopInputError(f"gravity must be three finite numbers x,y,z, not all zero, got {value!r}")
    return g / np.linalg.norm(g)


def ideal_length(hand: Gripper) -> float:
    """L*: two sides of fingers of length h plus the span between knuckles."""
    ys = [f.base[0] for f in hand.finger_layout]
    return 2 * hand.finger_length + (max(ys) - min(ys))


def support_term(support: int, bases_used: int) -> float:
    """1 − ln(support)/ln(s*), in [0, 1], s* = SUPPORT_TARGET × bases_used (at least 2)."""
    target = max(2.0, SUPPORT_TARGET * float(bases_used))
    return float(min(1.0, max(0.0, 1.0 - math.log(max(1, support)) / math.log(target))))


def loop_terms(points: np.ndarray, length: float, stable: bool, hand: Gripper, cog: np.ndarray,
               size: float, gravity: np.ndarray, support: int = 1, bases_used: int = 1) -> dict:
    """The five ranking terms of one loop (see the module docstring)."""
    centre = points.mean(axis=0)
    normal = plane_normal(points)
    tilt = math.degrees(math.acos(min(1.0, abs(float(normal @ gravity)))))
    target = ideal_length(hand)
    return {
        "centre": float(min(1.0, np.linalg.norm(centre - cog) / size)),
        "tilt": tilt / 90.0,
        "length": float(min(1.0, abs(length - target) / target)),
        "stability": 0.0 if stable else 1.0,
        "support": support_term(support, bases_used),
    }


def score(terms: dict, weights: dict) -> float:
    """Σ wᵢ·termᵢ."""
    return float(sum(weights[k] * terms[k] for k in weights))
