"""Grasp configuration's parts on closed-form cases (§V-B): the exact mesh
distance, crossing finger chains, the palm's depth, the grown distance and
the fit's uncertainty, and ranking by the §III-A criteria."""

import math

import numpy as np
import pytest
import trimesh

from cageloop.planner.grasp import ObjectDistance
from cageloop.planner.gripper import HandModel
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


def box_samples(lo, hi, step=0.002):
    """Samples on the surface of the box lo..hi (3,), metres, about `step` apart."""
    axes = [np.arange(lo[a], hi[a] + 1e-12, step) for a in range(3)]
    out = []
    for a in range(3):
        b, c = [k for k in range(3) if k != a]
        grid = np.stack(np.meshgrid(axes[b], axes[c], indexing="ij"), -1).reshape(-1, 2)
        for face in (lo[a], hi[a]):
            pts = np.empty((len(grid), 3))
            pts[:, a], pts[:, b], pts[:, c] = face, grid[:, 0], grid[:, 1]
            out.append(pts)
    return np.vstack(out)


def test_a_straight_finger_reaches_into_a_box_by_its_closed_form_depth():
    """F3 of the BH8-282 (base y = -0.025 m) straight out of the palm (90°,
    distal 0) runs along -x to its tip at x = -0.128 m. A box whose face is
    at x = -0.133 m lies 5 mm beyond the tip: the capsule (r = 12.5 mm)
    reaches r - 5 mm = 7.5 mm into it; open (0°) the finger lies in the palm
    plane, 0.133 m from the face, and clears it; and the closing search
    from 90° stops where the link's depth is no more than the threshold."""
    from cageloop.planner.hands import load_gripper
    from cageloop.planner.grasp import finger_penetration

    hand = load_gripper("bh8-282")
    model = HandModel(hand)
    box = box_samples(np.array([-0.20, -0.10, -0.05]), np.array([-0.133, 0.05, 0.05]), step=0.0025)
    distance = ObjectDistance(box)
    assert finger_penetration(model, 2, [90.0, 0.0], np.eye(4), distance) == pytest.approx(0.0075, abs=1e-9)
    assert finger_penetration(model, 2, [0.0, 0.0], np.eye(4), distance) == 0.0
    # the proximal link alone (0.070 m) ends 0.063 m short of the face
    assert finger_penetration(model, 2, [90.0], np.eye(4), distance) == 0.0


def test_the_closing_search_stops_each_finger_at_a_wall():
    """A wall of samples at x = -0.05 m in front of the palm: every finger's
    proximal link (0.070 m) swings towards it from the open hand and stops
    where its far end is r - threshold from the wall,
    0.070·sin(a) = 0.05 - (r - threshold), within the angle search's
    bisection (5° steps, three halvings) and the wall's 2.5 mm sampling.
    There every distal angle (0-100°) leads into the wall, so the distal
    links stay at their lower limit."""
    from cageloop.planner.hands import load_gripper
    from cageloop.planner.grasp import finger_penetration, wrap_pose

    hand = load_gripper("bh8-282")
    model = HandModel(hand)
    ys, zs = np.meshgrid(np.arange(-0.2, 0.2, 0.0025), np.arange(-0.1, 0.1, 0.0025))
    wall = np.column_stack([np.full(ys.size, -0.05), ys.ravel(), zs.ravel()])
    distance = ObjectDistance(wall)
    # a loop far beyond the wall: nothing stops the fingers but the wall
    loop = np.array([[0.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [-2.0, 0.0, 0.0], [-1.0, -1.0, 0.0]])
    threshold = 0.003
    wrapped = wrap_pose(model, loop, 0, np.eye(4), distance, threshold)
    expected = math.degrees(math.asin((0.05 - (hand.finger_radius - threshold)) / hand.links[0]))
    for finger, (proximal, distal) in zip(hand.finger_layout, wrapped.fingers):
        assert expected - 5.0 / 8 - 1.0 <= proximal <= expected + 1.0, finger.name
        index = hand.finger_layout.index(finger)
        assert finger_penetration(model, index, [proximal], np.eye(4), distance) <= threshold
        assert finger_penetration(model, index, [proximal + 1.0], np.eye(4), distance) > threshold
        assert distal == hand.distal_limits[0]


def test_the_core_sample_distance_is_scipy_s_ckdtree_bit_for_bit():
    """The closing search's nearest-sample distances (Rust k-d tree) are
    the numbers cKDTree gives, also grown by per-sample uncertainties."""
    from scipy.spatial import cKDTree

    from cageloop import _core

    rng = np.random.default_rng(3)
    samples = rng.normal(scale=0.05, size=(5000, 3))
    points = rng.normal(scale=0.06, size=(2000, 3))
    tree = cKDTree(samples)
    assert np.array_equal(_core.SampleDistance(samples).distance(points), tree.query(points)[0])
    uncertainty = rng.uniform(0.0, 0.004, len(samples))
    dist, rows = tree.query(points, k=8)
    grown = _core.SampleDistance(samples, uncertainty).distance(points, grown=True)
    assert np.array_equal(grown, (dist - uncertainty[rows]).min(axis=1))


def test_hand_samples_lie_on_the_finger_axes_and_fill_the_palm():
    """The interference check's points: every axis sample lies on a finger
    link of the posed hand, at most the spacing from the next, and the palm
    points lie within the palm cylinder behind its face."""
    from cageloop.planner.gripper import HandPose
    from cageloop.planner.hands import load_gripper

    hand = load_gripper("bh8-282")
    model = HandModel(hand)
    pose = np.eye(4)
    pose[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [1.0, 2.0, 3.0])[:3, :3]
    pose[:3, 3] = [0.1, -0.2, 0.3]
    posture = HandPose(30.0, [(40.0, 20.0), (60.0, 10.0), (80.0, 0.0)])
    axes, radii, palm = model.sample_points(posture, pose, spacing=0.004)
    assert np.all(radii == hand.finger_radius) and len(radii) == len(axes)
    caps = model.capsules(posture, pose)
    def to_link(p):
        return min(np.linalg.norm(np.cross(p - a, b - a)) / np.linalg.norm(b - a) for a, b, _ in caps)
    assert max(to_link(p) for p in axes) < 1e-12
    gaps = np.linalg.norm(np.diff(axes, axis=0), axis=1)
    # a finger's links join (the distal starts where the proximal ends):
    # farther apart only from one finger's tip to the next finger's base
    assert np.sum(gaps > 0.004 + 1e-12) == len(hand.finger_layout) - 1
    centre, axis, radius, thickness = model.palm(pose)
    along = (palm - centre) @ axis
    across = np.linalg.norm((palm - centre) - along[:, None] * axis, axis=1)
    assert along.min() == pytest.approx(0.0, abs=1e-12) and along.max() == pytest.approx(thickness)
    assert across.max() <= radius + 1e-12


def test_the_widest_cone_at_a_point_above_a_plane_is_bounded_by_the_plane_s_edge():
    """A point 10 mm above a disc of samples (radius 50 mm), cone axis
    straight up: within a reach of 0.2 m every sample lies below the point,
    the nearest direction to the axis is towards the disc's rim, so the
    free cone's half-angle is π/2 + atan(0.01 / 0.05); with a reach of
    5 mm no sample counts and the cone is the whole sphere (π)."""
    from cageloop import _core
    from cageloop.planner.grasp import cone_openings

    radius = np.linspace(0.0, 0.05, 51)
    angle = np.linspace(0.0, 2 * np.pi, 180, endpoint=False)
    disc = np.array([[r * math.cos(a), r * math.sin(a), 0.0] for r in radius for a in angle])
    tree = _core.SampleDistance(disc)
    point, up = np.array([[0.0, 0.0, 0.01]]), np.array([[0.0, 0.0, 1.0]])
    assert cone_openings(point, up, tree, 0.2)[0] == pytest.approx(math.pi / 2 + math.atan(0.01 / 0.05))
    assert cone_openings(point, up, tree, 0.005)[0] == pytest.approx(math.pi)
