"""Loops checked against the object itself on real plans: exact clearance
(cageloop.stages.verify) and the rope test of stability
(cageloop.stages.loops.rope_test), on shapes whose answers are known."""

import math

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.core.topology import circle, linking_number
from cageloop.stages.loops import LoopParams, min_loop_length, rope_test
from cageloop.stages.verify import clearance_tolerance, resample_closed

from conftest import cached_plan

R_BH8 = 0.0125


def dense_clearance(mesh: trimesh.Trimesh, loop: np.ndarray, spacing: float) -> float:
    """The loop's smallest distance to `mesh`, by trimesh's own closest-point
    query (not the planner's BVH), at points `spacing` apart; negative when a
    point is inside."""
    pts = resample_closed(loop, spacing)
    _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
    return float(np.where(mesh.contains(pts), -dist, dist).min())


@pytest.fixture(scope="module")
def wired_torus():
    """A torus with a 1 mm wire across its hole, along x: too thin for the
    RBF's centres, so loops through the hole at the wire are traced
    through it and must be mended or dropped."""
    ring = trimesh.creation.torus(0.06, 0.02, major_sections=64, minor_sections=32)
    wire = trimesh.creation.cylinder(radius=0.001, height=0.09, sections=16)
    wire.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    mesh = trimesh.boolean.union([ring, wire])
    assert mesh.is_watertight
    return mesh


def test_every_reported_loop_keeps_r_from_a_wire_the_fit_missed(wired_torus):
    plan = cageloop.plan(wired_torus, seed=0, up="none")
    assert plan.counts["repaired"] + plan.counts["unverified"] >= 1  # the fit's loops did cross the wire
    need = R_BH8 - clearance_tolerance(R_BH8)
    assert plan.loops
    for loop in plan.loops:
        assert loop.clearance >= need
        assert dense_clearance(wired_torus, loop.points, R_BH8 / 8) >= need - 1e-4
    doc = plan.to_dict(timings=False)
    assert all(d["clearance"] >= need for d in doc["loops"])


def rope_verdicts(plan):
    loops = plan.loops + plan.unstable
    return loops, rope_test(plan.space, loops, LoopParams(), min_loop_length(plan.space.r))


def test_no_rope_round_a_sphere_holds():
    loops, verdicts = rope_verdicts(cached_plan("sphere"))
    assert loops and not any(v["holds"] for v in verdicts)
    assert all("slides off" in v["reason"] for v in verdicts)
    assert not any(l.stable for l in cached_plan("sphere").loops)


def test_ropes_through_the_torus_hole_hold_and_round_its_outside_slide_off():
    plan = cached_plan("torus", gripper="bh8-282", up="none")
    loops, verdicts = rope_verdicts(plan)
    core = circle([0, 0, 0], [0, 0, 1], 0.05, 400)
    linked = [round(abs(linking_number(l.points, core))) == 1 for l in loops]
    assert any(linked) and not all(linked)
    for is_linked, verdict in zip(linked, verdicts):
        assert verdict["holds"] == is_linked


def test_ropes_through_the_mug_handle_hold_and_round_its_body_slide_off():
    plan = cached_plan("mug")
    loops, verdicts = rope_verdicts(plan)
    t = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    # the handle's core circle (cageloop.io.shapes.mug's defaults: radius 0.04, handle (0.03, 0.007))
    handle = np.stack([0.05 + 0.03 * np.cos(t), 0 * t, 0.03 * np.sin(t)], axis=1)
    linked = [round(abs(linking_number(l.points, handle))) == 1 for l in loops]
    assert sum(linked) >= 3 and sum(not k for k in linked) >= 3
    for is_linked, verdict in zip(linked, verdicts):
        assert verdict["holds"] == is_linked
    assert all(l.stable == l.rope["holds"] or not l.probe["stable"] for l in loops)
    assert all(l.rope["holds"] for l in plan.loops if l.stable)


def test_a_rope_round_the_kettle_spout_slides_off_and_round_its_top_handle_holds():
    from cageloop.io.shapes import kettle

    plan = cageloop.plan(kettle(), up="none")
    loops, verdicts = rope_verdicts(plan)
    # the handle arch stands on the lid (centre x = y = 0), the spout leans out at x < -0.085
    for loop, verdict in zip(loops, verdicts):
        centre = loop.points.mean(axis=0)
        if centre[0] < -0.09:
            assert not verdict["holds"]
        elif loop.length < 0.2 and centre[2] > 0.15:
            assert verdict["holds"]
    assert any(l.points.mean(axis=0)[0] < -0.09 for l in loops)
    assert not any(l.points.mean(axis=0)[0] < -0.09 for l in plan.loops)  # not reported while stable ones exist
