"""Stage 7's tightening (cageloop.stages.loops.tighten, Rust tighten.rs) through the
Python wrapper, and stage 8's stability probe, on closed-form fields: a loop
round a cylinder of f against its closed-form length, a loop in a field
that cannot hold it given up with a bounded size, a contractible circle on
a sphere that the iteration limit leaves sliding, and the stable and
unstable loops of a sphere and a torus."""

import math

import numpy as np

from cageloop.core.topology import circle
from cageloop.stages.loops import (Loop, LoopParams, bends_like_a_parabola, finish_tightening, is_loop, is_stable,
                            min_loop_length, peaks_between, probe_stability, shifted_lengths, tighten)
from cageloop.stages.space import GraspingSpace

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


def ring(x, y, z):
    """Distance from a torus about z: core radius 50 mm, tube 20 mm."""
    return np.sqrt((np.hypot(x, y) - 0.05) ** 2 + z * z) - 0.02


def tightened_loop(space: GraspingSpace, points: np.ndarray) -> Loop:
    (t,) = tighten(space, [points], 0.5 * space.spacing, 2, LoopParams(), min_loop_length(space.r))
    assert is_loop(t)
    return Loop(t["points"], t["length"], True, 1)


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


def test_a_great_circle_of_a_sphere_is_unstable():
    # §III-A: a great circle round a sphere is the unstable kind. Shifted by
    # 1.5 voxels it shortens by δ²/2R² = 0.2%, within the probe's scatter;
    # the girth probe's 0.15 R shortens it by 1.1% on both sides
    space = space_of(ball, 0.08, 0.0027)
    loop = tightened_loop(space, circle([0, 0, 0], [0.3, 0.2, 0.93], 0.0625, 200))
    assert abs(loop.length - 2 * math.pi * 0.0625) / (2 * math.pi * 0.0625) < 0.01
    shortest = min_loop_length(R)
    assert not is_stable(space, loop, LoopParams(), shortest)
    assert is_stable(space, loop, LoopParams(probe_girth_fraction=0.0, probe_girth_levels=1), shortest)


def test_the_probe_reports_a_great_circles_shifted_lengths_against_closed_form():
    # a great circle of radius R shifted by δ along its normal is the circle
    # of radius √(R² − δ²); tightening the copy slides it a little further
    # off the ridge, so the girth shift's copies come back at most that long
    space = space_of(ball, 0.08, 0.0027)
    big = 0.0625
    loop = tightened_loop(space, circle([0, 0, 0], [0.3, 0.2, 0.93], big, 200))
    p = LoopParams()
    probe = probe_stability(space, loop, p, min_loop_length(R))
    small = math.sqrt(1 - (p.probe_voxels * space.spacing / big) ** 2)
    assert np.allclose(probe["small"], small, atol=5e-4)
    girth = math.sqrt(1 - p.probe_girth_fraction ** 2)
    assert all(girth - 0.005 < v < girth + 5e-4 for v in probe["girth"])
    assert probe["half"] is None and probe["stable"] is False  # both sides shorter decided it


def test_a_circle_left_off_a_great_circle_is_unstable():
    # tightening stops great circles of a sphere 3–5 mm off its centre on a
    # 60³–70³ grid (their creep off the ridge is too slow to see). One 4 mm
    # off, at 70³ spacing: shifted by 1.5 voxels it shortens by 0.27% one
    # way and lengthens the other, and by 0.15 R it shortens by 2.1% one way
    # but only 0.16% the other, which the both-sides rule read as stable
    space = space_of(ball, 0.08, 0.0017)
    off, radius = 0.004, 0.0625
    small = math.sqrt(radius ** 2 - off ** 2)
    loop = Loop(circle([0, 0, off], [0, 0, 1], small, 200), 2 * math.pi * small, True, 1)
    p, shortest = LoopParams(), min_loop_length(R)
    shift = p.probe_girth_fraction * loop.length / (2 * math.pi)
    plus, minus = shifted_lengths(space, loop.points, np.array([0.0, 0, 1]), shift, 0.5 * space.spacing,
                                  p.probe_girth_levels, p, shortest)
    assert min(plus, minus) < 1 - p.probe_shortening < max(plus, minus)  # not both sides
    assert not is_stable(space, loop, p, shortest)


def exact_circle_lengths(length_at, shift: float) -> tuple:
    """(plus, minus) at ±shift and (plus, minus) at ±shift/2, relative to
    length_at(0), from a closed-form length of the loop moved by z."""
    at = lambda z: length_at(z) / length_at(0.0)
    return (at(shift), at(-shift)), (at(shift / 2), at(-shift / 2))


def test_the_three_lengths_tell_a_ridge_from_a_plateau_beside_a_drop():
    # a circle 4 mm above a great circle of a sphere of radius R (length ∝
    # the circle's radius √(R² − z²)) and a circle round a cylinder of
    # radius R that becomes a 45° cone 0.6 s above it (flat to +s/2, then
    # shorter): both bend down across ±s, only the first like a parabola
    big, shortening = 0.0625, LoopParams().probe_shortening
    s = 0.15 * big
    ridge = exact_circle_lengths(lambda z: math.sqrt(big ** 2 - (z + 0.004) ** 2), s)
    plateau = exact_circle_lengths(lambda z: big - max(0.0, z - 0.6 * s), s)
    for full, half in (ridge, plateau):
        assert max(full) > 1 - shortening and peaks_between(*full, shortening)
    assert bends_like_a_parabola(ridge[1], ridge[0])
    assert not bends_like_a_parabola(plateau[1], plateau[0])
    # a girth maximum 0.5 s from the loop, and flanks of ones 0.85 s and 1.5 s away
    assert peaks_between(*parabola_lengths(0.5), shortening)
    assert not peaks_between(*parabola_lengths(0.85), shortening)
    assert not peaks_between(*parabola_lengths(1.5), shortening)


def parabola_lengths(peak: float, bend: float = 0.01) -> tuple:
    """(plus, minus): lengths at ±s, relative to the length at 0, of loops
    whose length is 1 − bend·(u − peak)² + bend·peak² at shifts u·s."""
    return exact_circle_lengths(lambda u: 1 - bend * ((u - peak) ** 2 - peak ** 2), 1.0)[0]


def test_a_torus_meridian_is_stable_and_a_loop_round_its_outside_is_not():
    space = space_of(ring, 0.09, 0.0034)
    shortest, tube = min_loop_length(R), 0.02 + R
    meridian = tightened_loop(space, circle([0.05, 0, 0], [0, 1, 0], tube, 200))
    assert abs(meridian.length - 2 * math.pi * tube) / (2 * math.pi * tube) < 0.01
    assert is_stable(space, meridian, LoopParams(), shortest)
    # shifted along its normal it is the same meridian turned about the core
    # axis: tightened, it comes back as long, both sides and both shifts
    probe = probe_stability(space, meridian, LoopParams(), shortest)
    assert np.allclose(probe["small"] + probe["girth"], 1.0, atol=0.005)
    # round both tube sections in the xz plane: 4 × 50 mm + 2π(a + r); moved
    # along y either way it meets thinner sections and gets shorter
    straight = np.linspace(-0.05, 0.05, 60)
    turn = np.linspace(np.pi / 2, -np.pi / 2, 60)
    outside = np.concatenate([np.c_[straight, 0 * straight, tube + 0 * straight],
                              np.c_[0.05 + tube * np.cos(turn), 0 * turn, tube * np.sin(turn)],
                              np.c_[-straight, 0 * straight, -tube + 0 * straight],
                              np.c_[-0.05 - tube * np.cos(turn), 0 * turn, -tube * np.sin(turn)]])
    loop = tightened_loop(space, outside)
    exact = 4 * 0.05 + 2 * math.pi * tube
    assert abs(loop.length - exact) / exact < 0.01
    assert not is_stable(space, loop, LoopParams(), shortest)
