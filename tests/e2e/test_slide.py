"""Stage 8's slide towards the centre of gravity (cageloop.stages.loops.slide_towards)
on a capped bar, where every loop round the bar is as short as any other:
lengths against 2π(a + r), positions against the bar's middle and ends."""

import math

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.core.topology import circle
from cageloop.stages.loops import Loop, LoopParams, min_loop_length, slide_towards

BAR_RADIUS, BAR_HALF_LENGTH = 0.015, 0.08
R_BH8 = 0.0125


@pytest.fixture(scope="module")
def bar_plan():
    """A vertical capped bar (cylinder along z, centred at the origin) and its plan."""
    bar = trimesh.creation.cylinder(radius=BAR_RADIUS, height=2 * BAR_HALF_LENGTH, sections=96)
    return cageloop.plan(bar, gripper="bh8-282")


def ring(z: float) -> Loop:
    """The tight loop round the bar at height z: a circle of radius a + r."""
    points = circle([0.0, 0.0, z], [0.0, 0.0, 1.0], BAR_RADIUS + R_BH8, 160)
    return Loop(points, 2 * math.pi * (BAR_RADIUS + R_BH8), True)


def min_length(plan) -> float:
    return min_loop_length(plan.space.r)


def test_a_loop_round_a_bar_slides_to_the_height_of_the_target(bar_plan):
    loop = ring(0.045)
    moved = slide_towards(bar_plan.space, [loop], np.zeros(3), LoopParams(), min_length(bar_plan))
    assert moved == 1
    assert abs(loop.points[:, 2].mean()) <= 0.5 * bar_plan.space.spacing
    exact = 2 * math.pi * (BAR_RADIUS + R_BH8)
    assert abs(loop.length - exact) / exact < 0.03
    assert np.allclose(loop.points[:, :2].mean(axis=0), 0.0, atol=0.5 * bar_plan.space.spacing)


def test_a_loop_stops_before_the_end_of_the_bar_and_never_grows(bar_plan):
    loop = ring(0.0)
    start = loop.length
    slide_towards(bar_plan.space, [loop], np.array([0.0, 0.0, 0.5]), LoopParams(), min_length(bar_plan))
    top = loop.points[:, 2].mean()
    # it went up the bar but stayed round it: not past the cap, where a loop collapses
    assert 0.02 < top < BAR_HALF_LENGTH
    assert loop.length <= start * (1 + LoopParams().slide_tolerance) + 1e-9
    radial = np.linalg.norm(loop.points[:, :2], axis=1)
    assert radial.min() >= BAR_RADIUS + R_BH8 - bar_plan.space.spacing


def test_a_loop_already_level_with_the_target_stays_put(bar_plan):
    loop = ring(0.0)
    before = loop.points.copy()
    assert slide_towards(bar_plan.space, [loop], np.array([0.0, 0.0, 0.001]), LoopParams(),
                         min_length(bar_plan)) == 0
    assert np.array_equal(loop.points, before)


def test_the_bars_best_loop_sits_at_its_centre_of_gravity(bar_plan):
    best = bar_plan.loops[0]
    assert abs(best.points[:, 2].mean()) <= bar_plan.space.spacing
    exact = 2 * math.pi * (BAR_RADIUS + R_BH8)
    assert abs(best.length - exact) / exact < 0.03
    # the copies found from different base points met at the middle and merged
    round_the_bar = [l for l in bar_plan.loops if abs(l.points[:, 2].mean()) < 0.5 * BAR_HALF_LENGTH
                     and abs(l.length - exact) / exact < 0.03]
    assert len(round_the_bar) == 1
