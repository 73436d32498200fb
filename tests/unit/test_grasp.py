"""Grasp configuration's parts on closed-form cases (§V-B): the exact mesh
distance, crossing finger chains, the palm's depth, the grown distance and
the fit's uncertainty, and ranking by the §III-A criteria."""

import numpy as np
import pytest
import trimesh

from cageloop.planner.grasp import ObjectDistance
from cageloop.planner.ranking import DEFAULT_WEIGHTS
from cageloop.stages.verify import exact_distance


def test_exact_mesh_distance_is_the_nearest_triangle_of_all():
    """The Rust BVH query against brute force over every triangle, for
    points near and far from a torus mesh, and its closest points lie at
    the distances it reports."""
    from cageloop.io.shapes import torus
    from trimesh.triangles import closest_point

    mesh = torus(0.05, 0.02)
    rng = np.random.default_rng(3)
    points = np.vstack([rng.uniform(-0.09, 0.09, size=(150, 3)),
                        trimesh.sample.sample_surface(mesh, 150, seed=3)[0] + rng.normal(0, 1e-4, (150, 3))])
    nearest, distance, face = exact_distance(mesh).closest(points)
    for p, d, q, f in zip(points, distance, nearest, face):
        brute = np.linalg.norm(closest_point(mesh.triangles, np.repeat(p[None], len(mesh.faces), 0)) - p, axis=1)
        assert abs(d - brute.min()) < 1e-12
        assert abs(np.linalg.norm(q - p) - d) < 1e-12 and abs(brute[f] - d) < 1e-12


def test_a_weight_change_swaps_a_horizontal_offset_loop_and_a_tilted_centred_one():
    from cageloop.core.topology import circle
    from cageloop.planner.hands import load_gripper
    from cageloop.planner.ranking import loop_terms, score

    hand = load_gripper("bh8-282")
    g = np.array([0.0, 0.0, -1.0])
    level_off_centre = circle([0.0, 0.05, 0.0], [0, 0, 1], 0.05)   # horizontal, 5 cm off
    tilted_centred = circle([0.0, 0.0, 0.0], [1, 0, 1], 0.05)       # 45° tilt, centred
    terms = [loop_terms(c, 2 * np.pi * 0.05, True, hand, np.zeros(3), 0.2, g)
             for c in (level_off_centre, tilted_centred)]
    tilt_heavy = dict(DEFAULT_WEIGHTS, tilt=10.0)
    centre_heavy = dict(DEFAULT_WEIGHTS, centre=10.0)
    assert score(terms[0], tilt_heavy) < score(terms[1], tilt_heavy)
    assert score(terms[1], centre_heavy) < score(terms[0], centre_heavy)
    assert terms[0]["tilt"] == pytest.approx(0.0, abs=1e-9) and terms[1]["tilt"] == pytest.approx(0.5, abs=1e-6)
    assert terms[0]["centre"] == pytest.approx(0.25, abs=1e-6) and terms[1]["centre"] == pytest.approx(0.0, abs=1e-9)


def test_bad_weights_and_gravity_are_input_errors():
    from cageloop.core.errors import CageloopInputError
    from cageloop.planner.ranking import parse_gravity, parse_weights

    for bad in ("speed=1", "tilt=-1", "tilt=nan", "tilt"):
        with pytest.raises(CageloopInputError):
            parse_weights(bad)
    for bad in ("0,0,0", "1,2", "a,b,c"):
        with pytest.raises(CageloopInputError):
            parse_gravity(bad)
    assert parse_weights("tilt=3")["tilt"] == 3.0
    assert np.allclose(parse_gravity("0,0,-9.81"), [0, 0, -1])


def test_finger_chains_that_cross_are_found_crossing():
    """Behind a part thinner than the gap between the fingers the two sides'
    chains cross, which closes the cage though their fingertips end far
    apart (:func:`cageloop.planner.grasp.check_enclosure`)."""
    from cageloop.planner.grasp import polylines_cross

    assert polylines_cross(np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[0.0, 1.0], [1.0, 0.0]]))
    assert not polylines_cross(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 1.0]]))


def test_depth_in_cylinder_is_how_far_a_sampled_plane_reaches_into_the_palm():
    """A plane of samples at x = 0.004 crosses a palm cylinder whose face is at
    x = 0 (axis +x, radius 0.03, thickness 0.02): 4 mm deep; a plane beyond
    the back face, or one just outside the rim, is not inside at all."""
    grid = np.stack(np.meshgrid(np.linspace(-0.05, 0.05, 101), np.linspace(-0.05, 0.05, 101)), -1).reshape(-1, 2)
    def plane_at(x):
        return np.column_stack([np.full(len(grid), x), grid])
    centre, axis = np.zeros(3), np.array([1.0, 0.0, 0.0])
    assert ObjectDistance(plane_at(0.004)).depth_in_cylinder(centre, axis, 0.03, 0.02) == pytest.approx(0.004)
    assert ObjectDistance(plane_at(0.016)).depth_in_cylinder(centre, axis, 0.03, 0.02) == pytest.approx(0.004)
    assert ObjectDistance(plane_at(0.025)).depth_in_cylinder(centre, axis, 0.03, 0.02) == 0.0
    rim = np.column_stack([np.linspace(0.0, 0.02, 50), np.full(50, 0.0301), np.zeros(50)])
    assert ObjectDistance(rim).depth_in_cylinder(centre, axis, 0.03, 0.02) == 0.0


def test_grown_distance_counts_each_sample_as_a_ball_of_its_uncertainty():
    samples = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    distance = ObjectDistance(samples, uncertainty=np.array([0.0, 0.004]))
    points = np.array([[0.0, 0.01, 0.0], [0.1, 0.01, 0.0], [0.05, 0.0, 0.0]])
    assert distance(points) == pytest.approx([0.01, 0.01, 0.05])
    assert distance(points, grown=True) == pytest.approx([0.01, 0.006, 0.046])
    assert distance.approximate(points, grown=True) == pytest.approx([0.01, 0.006, 0.046])
    assert ObjectDistance(samples).approximate(points, grown=True) == pytest.approx([0.01, 0.01, 0.05])


def test_the_guess_is_uncertain_only_far_from_the_cloud_s_samples():
    """0 at the samples; half the distance beyond a voxel 10 mm off the
    sphere; the cap 0.1 m off; meshes have no guesses."""
    from cageloop.io.clouds import Cloud
    from cageloop.io.shapes import sphere
    from cageloop.planner.pipeline import GUESS_GROWTH, GUESS_MAX_FRACTION, guess_uncertainty
    from cageloop.surface.load import load_surface

    obj = load_surface(Cloud(trimesh.sample.sample_surface(sphere(0.03), 5000, seed=0)[0]))
    r, voxel = 0.0125, 0.004
    known = np.vstack([obj.points[:10], [[0.0, 0.0, 0.03 + 0.010], [0.0, 0.0, 0.03 + 0.1]]])
    u = guess_uncertainty(obj, known, voxel, r)
    assert np.all(u[:10] == 0.0)
    assert u[10] == pytest.approx(GUESS_GROWTH * (0.010 - voxel), abs=5e-4)
    assert u[11] == pytest.approx(GUESS_MAX_FRACTION * r)
    assert guess_uncertainty(load_surface(sphere(0.03)), known, voxel, r) is None
