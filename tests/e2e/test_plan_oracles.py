"""End-to-end oracles of the design notes on closed-form shapes and the
shared models: linking numbers, lengths, clearances against the exact mesh."""

import math

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.core.errors import CageloopInputError
from cageloop.core.topology import circle, linking_number
from cageloop.io.shapes import sphere, torus
from cageloop.stages.loops import LoopParams

from conftest import cached_plan, model_path

R_BH8, H_BH8 = 0.0125, 0.13


@pytest.fixture(scope="module")
def torus_plan():
    return cached_plan("torus", gripper="bh8-282", up="none")


def core_circle():
    return circle([0, 0, 0], [0, 0, 1], 0.05, 400)


def test_torus_best_loop_threads_the_hole_with_the_exact_length(torus_plan):
    loops = torus_plan.loops
    assert 1 <= len(loops) <= 10
    assert round(abs(linking_number(loops[0].points, core_circle()))) == 1
    exact = 2 * math.pi * (0.02 + R_BH8)
    assert abs(loops[0].length - exact) / exact < 0.05


def test_every_torus_loop_links_the_core_circle(torus_plan):
    for loop in torus_plan.loops:
        assert round(abs(linking_number(loop.points, core_circle()))) == 1
        assert loop.stable


def test_the_loops_the_stability_probe_dropped_are_kept_for_diagnosis(torus_plan):
    # loops round the torus's outside are girth maxima: probed, dropped,
    # and handed back with what the probe measured
    dropped, reported = torus_plan.unstable, torus_plan.loops
    assert dropped and not any(l.stable or l.probe["stable"] for l in dropped)
    reported_points = [l.points.tobytes() for l in reported]
    assert not any(l.points.tobytes() in reported_points for l in dropped)
    shortening = LoopParams().probe_shortening
    for loop in dropped:
        small, girth = loop.probe["small"], loop.probe["girth"]
        assert min(small) < 1 - shortening or max(girth) < 1 - shortening or loop.probe["half"] is not None
    for loop in reported:  # stable: neither side shorter at either shift
        assert loop.probe["stable"] and min(loop.probe["small"] + loop.probe["girth"]) >= 1 - shortening
        assert round(abs(linking_number(loop.points, core_circle()))) == 1


def test_fingers_thicker_than_the_hole_never_thread_it():
    plan = cageloop.plan(torus(0.05, 0.02), finger_radius=0.035, up="none")
    for loop in plan.loops:
        assert round(abs(linking_number(loop.points, core_circle()))) == 0
    assert plan.message


def test_sphere_loops_are_great_circles_of_the_offset_sphere():
    plan = cageloop.plan(sphere(0.05), up="none")
    assert plan.loops and "unstable" in plan.message
    exact = 2 * math.pi * (0.05 + R_BH8)
    for loop in plan.loops:
        assert abs(loop.length - exact) / exact < 0.05
        assert not loop.stable  # the design notes' oracle: the paper's unstable grasp
        # a great circle: its centre is the sphere's centre
        assert np.linalg.norm(loop.points.mean(axis=0)) < 0.1 * 0.05


@pytest.mark.parametrize("resolution", [70, 100])
def test_sphere_loops_are_unstable_great_circles_on_finer_grids_too(resolution):
    # at 100³ the tightening used to stop circles 5–9% short of a great
    # circle, or a 0.14 m contractible one, and call them stable loops; at
    # 60³–70³ it left great circles 3–5 mm off the centre, which the girth
    # probe called stable, and a contractible circle 20 mm off it
    plan = cageloop.plan(sphere(0.05), resolution=resolution, up="none")
    assert plan.loops and "unstable" in plan.message
    exact = 2 * math.pi * (0.05 + R_BH8)
    for loop in plan.loops:
        assert abs(loop.length - exact) / exact < 0.01
        assert not loop.stable


def clearance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance (n,) from points to the exact mesh surface."""
    _, dist, _ = trimesh.proximity.closest_point(mesh, points)
    return dist


def assert_valid_loops(plan, mesh_in_plan_frame):
    r, h, vox = plan.gripper.finger_radius, plan.gripper.finger_length, plan.space.spacing
    assert plan.loops, plan.message
    for loop in plan.loops:
        pts = loop.points
        assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) >= 8
        seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
        assert seg[-1] < 2 * np.median(seg)  # closed: the last point joins the first
        assert seg.max() < 2 * vox  # resolved finely everywhere
        assert loop.length <= 4 * h + 1e-9
        assert abs(seg.sum() - loop.length) < 1e-6
        assert clearance(mesh_in_plan_frame, pts).min() >= r - vox


@pytest.mark.parametrize("name", ["fertility.obj", "kitten.obj", "yoga.obj"])
def test_shared_models_keep_clearance_r_from_the_exact_mesh(name):
    path = model_path(name)
    plan = cached_plan(path, size=0.20)
    assert_valid_loops(plan, file_mesh_in_plan_frame(path, plan))


def file_mesh_in_plan_frame(path, plan) -> trimesh.Trimesh:
    """The mesh loaded afresh from its file, scaled and turned as the plan
    placed it (object.scale, object.transform)."""
    mesh = trimesh.load(path, force="mesh")
    mesh.apply_scale(plan.object.scale)
    mesh.apply_transform(plan.placement.transform)
    return mesh


def test_tucano_plans_from_samples_of_an_open_multibody_mesh():
    path = model_path("tucano.obj")
    plan = cageloop.plan(str(path), size=0.25)
    assert plan.object.scale == pytest.approx(0.25 / 180.0, rel=0.01)
    assert_valid_loops(plan, file_mesh_in_plan_frame(path, plan))


def enclosed_fraction(loop: np.ndarray, samples: np.ndarray, slab: float) -> float:
    """Share of the object's samples within `slab` of the loop's plane whose
    projection lies inside the loop: ~1 for a loop round the whole object,
    less for one threading a handle."""
    from matplotlib.path import Path as PlanarPath

    c = loop.mean(axis=0)
    e1, e2, n = np.linalg.svd(loop - c, full_matrices=False)[2]
    near = samples[np.abs((samples - c) @ n) < slab]
    polygon = np.c_[(loop - c) @ e1, (loop - c) @ e2]
    return float(PlanarPath(polygon).contains_points(np.c_[(near - c) @ e1, (near - c) @ e2]).mean())


def test_loops_adapt_to_the_hand_size_fig1():
    """Paper Fig. 1/6: a large Fertility is grasped through one of its
    handles, a small one with a loop round several handles (the whole
    figure)."""
    path = model_path("fertility.obj")
    large = cached_plan(path, size=0.20, up="none")  # free-floating, as in the paper
    small = cached_plan(path, size=0.08, up="none")
    best_large, best_small = large.loops[0], small.loops[0]
    assert best_large.grasp.feasible and best_small.grasp.feasible
    assert enclosed_fraction(best_small.points, small.object.points, 0.01) > 0.95
    assert enclosed_fraction(best_large.points, large.object.points, 0.01) < 0.8


@pytest.mark.parametrize("slack, low, high", [(0.0015, 0.08, 0.16), (0.0025, 0.16, 0.24)])
def test_a_loops_margin_is_the_slack_of_the_hole_it_threads(slack, low, high):
    # a fat torus whose hole is wider than 2r by 2·slack: grown by more than
    # the slack the object closes the hole, so the loop round the tube is
    # gone; the margin reads the slack to one step of MARGIN_STEPS (the fit
    # in the hole reads up to a step high, 0.5 mm on these tori)
    a = 0.05 - (R_BH8 + slack)
    plan = cageloop.plan(torus(0.05, a), margins=True, up="none")
    best = plan.loops[0]
    assert round(abs(linking_number(best.points, core_circle()))) == 1
    assert low * R_BH8 - 1e-9 <= best.margin <= high * R_BH8 + 1e-9
    assert best.margin < slack + 0.5 * plan.space.spacing


def two_tori():
    """A heavy torus whose hole leaves 3 mm beside the BH8's finger (r =
    12.5 mm: hole radius 15.5 mm, tube 16 mm) and, 0.12 m away, a light one
    whose hole leaves 8 mm (hole radius 20.5 mm, tube 8 mm); their core
    circles."""
    heavy = trimesh.creation.torus(0.0315, 0.016, major_sections=64, minor_sections=24)
    light = trimesh.creation.torus(0.0285, 0.008, major_sections=64, minor_sections=24)
    heavy.apply_translation([-0.06, 0, 0])
    light.apply_translation([0.06, 0, 0])
    cores = (circle([-0.06, 0, 0], [0, 0, 1], 0.0315, 300), circle([0.06, 0, 0], [0, 0, 1], 0.0285, 300))
    return trimesh.util.concatenate([heavy, light]), cores


def test_a_minimum_margin_puts_first_the_loop_that_survives_a_fatter_object():
    """The paper's ranking puts first a loop through the heavy torus (its
    centre nearer the centre of gravity), whose passage closes when the
    object is 3 mm fatter; asked for 4 mm of margin, the plan puts first
    the loop through the light torus's wider hole."""
    mesh, (heavy, light) = two_tori()
    default = cageloop.plan(mesh, up="none", margins=True)
    robust = cageloop.plan(mesh, up="none", min_margin=0.004)
    threads = lambda loop, core: round(abs(linking_number(loop.points, core))) == 1  # noqa: E731
    assert threads(default.loops[0], heavy) and default.loops[0].margin < 0.004
    assert threads(robust.loops[0], light) and robust.loops[0].margin >= 0.004
    assert robust.options.margins and robust.to_dict()["options"]["min_margin"] == 0.004
    # the same loops, reordered: the robust best is the default's first with the margin
    assert sorted(l.length for l in robust.loops) == pytest.approx(sorted(l.length for l in default.loops))
    first_robust = next(l for l in default.loops if l.margin >= 0.004)
    assert robust.loops[0].length == pytest.approx(first_robust.length)

def test_a_hole_far_wider_than_the_finger_gives_the_largest_margin():
    # the benchmark torus: hole radius 30 mm, 17.5 mm of slack for r = 12.5 mm
    from cageloop.planner.pipeline import MARGIN_STEPS

    plan = cageloop.plan("torus", margins=True, up="none")
    assert [l.margin for l in plan.loops] == [MARGIN_STEPS[-1] * R_BH8] * len(plan.loops)
    assert "margin 6.0 mm or more" in plan.message
    assert math.isnan(cached_plan("torus", gripper="bh8-282", up="none").loops[0].margin)
    with pytest.raises(CageloopInputError, match="embedding"):
        cageloop.plan("torus", grasping_space="surface", margins=True)


def test_a_clearance_keeps_every_loop_that_much_farther_from_the_mesh():
    """The benchmark torus (core 50 mm, tube a = 20 mm) with clearance
    c = 4 mm: the loops are the tube's meridians at the offset r + c, each
    2π(a + r + c) long (closed form, to the grid's tightening) and at least
    r + c − one voxel from the exact torus; the plan records c."""
    c = 0.004
    plan = cageloop.plan("torus", clearance=c, up="none")
    core = core_circle()
    assert plan.loops and all(round(abs(linking_number(l.points, core))) == 1 for l in plan.loops)
    exact = 2 * math.pi * (0.02 + R_BH8 + c)
    assert np.median([l.length for l in plan.loops]) == pytest.approx(exact, rel=0.02)
    mesh = torus(0.05, 0.02)
    nearest = min(float(trimesh.proximity.closest_point(mesh, l.points)[1].min()) for l in plan.loops)
    assert nearest >= R_BH8 + c - plan.space.spacing
    d = plan.to_dict()
    assert d["options"]["clearance"] == c and d["offset"]["r"] == pytest.approx(R_BH8 + c)
    assert plan.to_dict()["options"]["scan_clearance"] is None


def test_a_clearance_wider_than_a_holes_slack_closes_the_hole():
    """A torus whose hole leaves 2.5 mm beside the finger on each side: at
    r its best loop threads the hole (links the core circle); with 4 mm of
    clearance no loop does, and the message names the clearance when no
    loop is left."""
    mesh = torus(0.05, 0.05 - (R_BH8 + 0.0025))
    core = core_circle()
    assert round(abs(linking_number(cageloop.plan(mesh, up="none").loops[0].points, core))) == 1
    closed = cageloop.plan(mesh, clearance=0.004, up="none")
    assert not any(round(abs(linking_number(l.points, core))) == 1 for l in closed.loops)
    if not closed.loops:
        assert "--clearance" in closed.message


def test_clearance_and_scan_clearance_are_not_given_together():
    with pytest.raises(CageloopInputError, match="not both"):
        cageloop.plan("torus", clearance=0.002, scan_clearance=0.002)
    with pytest.raises(CageloopInputError, match="embedding"):
        cageloop.plan("torus", grasping_space="surface", clearance=0.002)
