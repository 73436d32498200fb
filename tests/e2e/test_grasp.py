"""Grasp configuration on real plans (§V-B): proper hand frames, an open
hand clear of the object, the ranking of an upright mug's loops and a hand
that stands back only as far as its palm needs."""

import math

import numpy as np
import pytest
import trimesh

from cageloop.planner.grasp import FRAME_TURNS, ObjectDistance
from cageloop.planner.gripper import HandModel
from cageloop.planner.ranking import DEFAULT_WEIGHTS

from conftest import cached_plan, model_path

CASES = [("torus", None), ("fertility.obj", 0.20), ("kitten.obj", 0.15), ("yoga.obj", 0.25), ("tweezers.obj", 0.15)]


def planned(name, size, **options):
    """The plan of a free-floating object (up 'none': the paper's setting,
    no table), shared between tests."""
    options.setdefault("up", "none")
    source = name if size is None else model_path(name)
    return cached_plan(source, size=size, **options) if size else cached_plan(source, **options)


def exact_mesh(plan):
    """The object's mesh in the plan's frame, loaded afresh from the file."""
    if plan.object.source in ("torus", "mug", "sphere"):
        return plan.object.mesh
    mesh = trimesh.load(plan.object.source, force="mesh")
    mesh.apply_scale(plan.object.scale)
    return mesh


@pytest.mark.parametrize("name,size", CASES)
def test_feasible_grasp_frames_are_proper_and_the_open_hand_is_clear(name, size):
    plan = planned(name, size)
    feasible = [l for l in plan.loops if l.grasp.feasible]
    assert feasible, plan.message
    mesh = exact_mesh(plan)
    model = HandModel(plan.gripper)
    r = plan.gripper.finger_radius
    for loop in feasible:
        g = loop.grasp
        rot = g.pose[:3, :3]
        assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-9)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-9)
        assert np.allclose(rot[:, 0], g.dir1) and np.allclose(rot[:, 1], g.dir2) and np.allclose(rot[:, 2], g.normal)
        assert 0.0 <= g.standoff <= plan.gripper.finger_radius  # the hand stands back only to clear its palm
        assert np.allclose(g.pose[:3, 3], g.origin + g.standoff * g.dir1) and np.allclose(g.pose[3], [0, 0, 0, 1])
        assert np.min(np.linalg.norm(loop.points - g.origin, axis=1)) < 1e-12  # o is a loop point
        assert abs(g.dir1 @ g.normal) < 1e-9
        # Dir1 is (o − c) in the loop plane (§V-B), turned about n by g.turn
        toward_o = g.origin - loop.points.mean(axis=0)
        toward_o -= (toward_o @ g.normal) * g.normal
        toward_o /= np.linalg.norm(toward_o)
        turned = math.degrees(math.atan2(np.cross(toward_o, g.dir1) @ g.normal, toward_o @ g.dir1))
        assert g.turn in (0.0, *FRAME_TURNS) and turned == pytest.approx(g.turn, abs=1e-6)
        # the open hand at the pose, measured here against the exact mesh
        axes, radii, palm = model.sample_points(g.pregrasp, g.pose, spacing=0.003)
        _, gap, _ = trimesh.proximity.closest_point(mesh, axes)
        assert (gap - radii).min() >= -plan.space.spacing
        if mesh.is_watertight:
            assert not mesh.contains(axes).any()
            # the palm: nothing deeper inside the mesh than one surface-sample spacing
            inside = palm[mesh.contains(palm)]
            if len(inside):
                sample_spacing = ObjectDistance(plan.object.points).spacing
                assert trimesh.proximity.closest_point(mesh, inside)[1].max() <= sample_spacing


def upright_mug_plan(**options):
    """The bundled mug, free-floating (up 'none'): the ranking's own order."""
    options.setdefault("up", "none")
    return cached_plan("mug", **options)


def plane_tilt_deg(points, gravity=np.array([0.0, 0.0, -1.0])):
    n = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][2]
    return math.degrees(math.acos(min(1.0, abs(n @ gravity))))


def test_on_an_upright_mug_the_best_loop_is_horizontal_round_the_centre_of_gravity():
    plan = upright_mug_plan()
    feasible = [l for l in plan.loops if l.grasp.feasible]
    assert len(feasible) >= 2
    best, worst = feasible[0], feasible[-1]
    assert plan.loops[0] is best
    assert plane_tilt_deg(best.points) <= 20.0
    cog = plan.object.mesh.center_mass
    assert np.linalg.norm(best.points.mean(0) - cog) < np.linalg.norm(worst.points.mean(0) - cog)


def feasible_order(plan):
    return [l for l in plan.loops if l.grasp.feasible]


def test_raising_a_weight_puts_that_criterion_first():
    """The docs: raising a weight makes its criterion decide more of the
    order. With only the tilt weight, feasible loops come out by tilt; with
    only the centre weight, by distance of their centre from the centre of
    gravity."""
    only = lambda name: {k: (1.0 if k == name else 0.0) for k in DEFAULT_WEIGHTS}
    by_tilt = feasible_order(upright_mug_plan(weights=only("tilt")))
    tilts = [l.score_terms["tilt"] for l in by_tilt]
    assert tilts == sorted(tilts)
    by_centre = feasible_order(upright_mug_plan(weights=only("centre")))
    centres = [l.score_terms["centre"] for l in by_centre]
    assert centres == sorted(centres)
    default = feasible_order(upright_mug_plan())
    assert [l.score for l in default] == sorted(l.score for l in default)


def test_a_hand_stands_back_only_as_far_as_its_palm_needs():
    """On Yoga at 0.25 m the palm at o meets the body for some loops: the
    same grasp with the hand at o is infeasible for the palm alone, and
    stood back by the reported stand-off its palm holds no mesh point."""
    from cageloop.planner.grasp import configure_standing_off
    from cageloop.planner.pipeline import grasp_checks

    plan = planned("yoga.obj", 0.25)
    stood = [l for l in plan.loops if l.grasp.feasible and l.grasp.standoff > 0]
    assert stood, "no Yoga loop needed a stand-off"
    _, distance, _ = grasp_checks(plan.object, plan.space, plan.gripper.finger_radius)
    model = HandModel(plan.gripper)
    for loop in stood:
        g = loop.grasp
        args = (loop.points, g.origin_index, math.radians(g.opening_angle / 2), plan.gripper, distance,
                -np.asarray(plan.options.gravity), plan.space.spacing, None, None)
        at_o = configure_standing_off(*args, 0.0)
        assert not at_o.feasible and at_o.reason.startswith("the palm")
        assert g.standoff == pytest.approx(at_o.palm_depth + distance.spacing)
        again = configure_standing_off(*args, g.standoff)
        assert again.feasible and np.allclose(again.pose, g.pose)
        _, _, palm = model.sample_points(g.pregrasp, g.pose)
        assert not plan.object.mesh.contains(palm).any()
