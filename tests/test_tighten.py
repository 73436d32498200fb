"""Stage 7's tightening (cageloop.loops.tighten, Rust tighten.rs) through the
Python wrapper, on closed-form fields: a loop round a cylinder of f against
its closed-form length, a loop in a field that cannot hold it given up with
a bounded size, and a contractible circle on a sphere that the iteration
limit leaves sliding."""

import math

import numpy as np

from cageloop.loops import LoopParams, finish_tightening, is_loop, min_loop_length, tighten
from cageloop.space import GraspingSpace
from cageloop.topology import circle

R = 0.0125


def space_with(field: np.ndarray, spacing: float, r: float = R) -> GraspingSpace:
    """G_r = {f ≥ r} of a field (n, n, n) on a grid at the origin, no hull."""
    return GraspingSpace(np.zeros(3), spacing, field, field >= r, np.zeros((0, 4)), r)


def test_a_loop_round_a_cylinder_of_f_tightens_to_two_pi_r():
    n, h, r = 41, 0.005, 0.03  # r of 6 voxels: trilinear f errs by < 1% of it
    axis = h * np.arange(n) - 0.1
    x, y, _ = np.meshgrid(axis, axis, axis, indexing="ij")
    space = space_with(np.hypot(x, y), h, r)  # f = distance from the grid's central z axis
    loose = circle([0.1, 0.1, 0.1], [0.0, 0.0, 1.0], 0.05, 60)
    (t,) = tighten(space, [loose], 0.5 * h, 3, LoopParams(), 0.01, max_iterations=3000)
    assert is_loop(t) and not t["diverged"]
    assert abs(t["length"] - 2 * math.pi * r) / (2 * math.pi * r) < 0.01


def test_a_loop_the_field_cannot_hold_is_given_up_not_grown():
    # f below r everywhere and rough from node to node, as the fit of a very
    # noisy cloud can be (a lamp at noise 0.03 of its size: such loops grew
    # until the plan ran out of memory)
    n, h = 31, 0.01
    field = np.random.default_rng(0).uniform(0.0, 0.5 * h, size=(n, n, n))
    space = space_with(field, h)
    ring = circle([0.15, 0.15, 0.15], [0.0, 0.0, 1.0], 0.05, 40)
    start = 2 * math.pi * 0.05
    p = LoopParams()
    (t,) = tighten(space, [ring], 0.0025, 2, p, 0.05)
    assert t["diverged"] and not t["collapsed"] and not is_loop(t)
    assert t["length"] > 3.0 * start
    assert len(t["points"]) <= 3.0 * start / 0.0025 + 1


def space_of(distance, half: float, spacing: float, r: float = R) -> GraspingSpace:
    """G_r = {f ≥ r} for f = `distance`(x, y, z) (metres, from the object's
    surface) on a cubic grid over [−half, half]³, no hull."""
    axis = spacing * np.arange(int(round(2 * half / spacing)) + 1) - half
    f = distance(*np.meshgrid(axis, axis, axis, indexing="ij"))
    return GraspingSpace(np.full(3, -half), spacing, f, f >= r, np.zeros((0, 4)), r)


def ball(x, y, z):
    """Distance from a sphere of 50 mm radius at the origin."""
    return np.sqrt(x * x + y * y + z * z) - 0.05


def test_a_contractible_circle_left_sliding_is_tightened_until_it_collapses():
    # a grid as fine as a sphere's at 100³: the Laplacian steps move a
    # circle of the offset sphere (radius 62.5 mm) so little that it is
    # still 0.22 m long at the iteration limit, a "loop" the plan reported
    space = space_of(ball, 0.08, 0.00125)
    p, shortest = LoopParams(), min_loop_length(R)
    small = circle([0, 0, 0.05], [0, 0, 1], math.sqrt(0.0625 ** 2 - 0.05 ** 2), 200)
    (t,) = tighten(space, [small], 0.5 * space.spacing, 2, p, shortest)
    assert is_loop(t) and not t["converged"] and t["length"] > 0.2
    (done,) = finish_tightening(space, [t], p, shortest)
    assert done["collapsed"]
