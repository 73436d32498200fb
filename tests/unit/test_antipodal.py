"""The antipodal friction-grasp baseline (cageloop.sim.antipodal) on real
geometry: a box's best grasp is across two opposite faces with the hand's
closing axis along it, a sphere's grasps go through its centre, the hand's
span bounds the widths and the open hand clears the object (the grasp
in MuJoCo: tests/e2e/test_antipodal.py)."""

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from cageloop.planner.gripper import HandModel

from cageloop.planner.hands import load_gripper
from cageloop.planner.scene import APPROACH
from cageloop.sim.antipodal import (antipodal_grasps, axis_offsets, clear_depth, close_finger, finger_chains,
                                    hand_span, open_hand, ranked_pairs)

HAND = load_gripper("bh8-282")
BOX = (0.06, 0.04, 0.10)


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box(BOX)


@pytest.fixture(scope="module")
def box_grasps(box):
    return antipodal_grasps(box, HAND)


def test_best_box_grasp_is_across_two_opposite_faces(box_grasps):
    assert box_grasps
    best = box_grasps[0]
    p1, p2 = best.points
    half = np.array(BOX) / 2
    on_face = lambda p: np.flatnonzero(np.isclose(np.abs(p), half, atol=1e-6))  # noqa: E731
    (k,), (k2,) = on_face(p1), on_face(p2)
    assert k == k2 and np.sign(p1[k]) == -np.sign(p2[k])
    width = np.linalg.norm(p1 - p2)
    assert k in (0, 1) and abs(width - BOX[k]) < 0.001
    cone = math.degrees(math.acos(abs(p1 - p2)[k] / width))  # the axis against both faces' normals ±e_k
    assert cone < 2.0 and math.degrees(best.score) < 2.0


def test_box_hand_frame_closes_along_the_grasp_axis(box_grasps):
    for cand in box_grasps[:5]:
        rot = cand.pose[:3, :3]
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-9)
        p1, p2 = cand.points
        axis = (p1 - p2) / np.linalg.norm(p1 - p2)
        assert abs(rot[:, 0] @ axis) < 1e-9  # Dir1 ⟂ the grasp axis
        np.testing.assert_allclose(rot[:, 1], axis, atol=1e-9)  # the fingers close along the hand's y
        local = (cand.points - cand.pose[:3, 3]) @ rot
        assert (local[:, 0] < 0).all()  # the contacts lie in front of the palm face
    assert box_grasps[0].pose[:3, 0] @ [0, 0, 1] > 0.99  # from above: the box's 0.04/0.06 axes are horizontal


def test_sphere_grasps_go_through_the_centre():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    grasps = antipodal_grasps(sphere, HAND)
    assert grasps
    pts = np.array([c.points for c in grasps])
    np.testing.assert_allclose(np.linalg.norm(pts[:, 0] - pts[:, 1], axis=1), 0.06, atol=0.001)
    assert axis_offsets(pts[:, 0], pts[:, 1], np.zeros(3)).max() < 0.001


def test_same_seed_same_candidates(box):
    a, b = antipodal_grasps(box, HAND, seed=3, limit=10), antipodal_grasps(box, HAND, seed=3, limit=10)
    assert len(a) == len(b) > 0
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.pose, y.pose)
        np.testing.assert_array_equal(x.points, y.points)
        assert x.label == y.label and x.score == y.score
    other = antipodal_grasps(box, HAND, seed=4, limit=10)
    assert not np.array_equal(a[0].points, other[0].points)  # the seed is used


def test_widths_beyond_the_hands_span_give_no_grasp():
    # open BH8-282: fingers at y = ±0.025 and 0.128 long, 12.5 mm radius
    assert hand_span(HAND) == pytest.approx(0.025 + 0.025 + 2 * 0.128 - 0.025)
    assert antipodal_grasps(trimesh.creation.box([0.5, 0.5, 0.5]), HAND) == []
    assert len(ranked_pairs(trimesh.creation.box([0.27] * 3), HAND, 0.5, 200, 0, 0.005)[0]) > 0
    assert len(ranked_pairs(trimesh.creation.box([0.29] * 3), HAND, 0.5, 200, 0, 0.005)[0]) == 0


def test_open_hand_stands_off_above_the_box_top():
    """From above, the open BH8's fingers lie flat across the palm face, a
    finger radius thick: the palm must stand top + r + clearance above the
    box's centre (0.05 + 0.0125 + 0.005 m)."""
    box = trimesh.creation.box(BOX)
    pts = np.vstack([trimesh.sample.sample_surface(box, 5000, seed=0)[0], box.vertices])
    rot = np.column_stack([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # Dir1 = +z, closing along x
    assert clear_depth(pts @ rot, HandModel(HAND), open_hand(HAND), 0.005) == pytest.approx(0.0675, abs=1e-9)


@pytest.mark.parametrize("size", [BOX, (0.04, 0.05, 0.30)])
def test_open_hand_clears_the_box_and_the_fingers_reach_the_contacts(size):
    """At the grasp pose and on the way in, no finger capsule or palm point
    is in the box; and every contact is within a finger's length of the
    palm face. The 0.30 m box's middle is out of the fingers' reach from
    above (top + r + clearance = 0.1675 m above it > 0.128 m + r): its
    grasps must be nearer its top."""
    box = trimesh.creation.box(size)
    grasps = antipodal_grasps(box, HAND, limit=5)
    assert grasps
    model = HandModel(HAND)
    for cand in grasps:
        depth = (cand.pose[:3, 3] - cand.points) @ cand.pose[:3, 0]  # below the palm face along −Dir1
        assert (depth <= sum(HAND.links) + HAND.finger_radius).all(), f"{cand.label}: contacts {depth} m deep"
        for shift in (0.0, 0.5 * APPROACH, APPROACH):
            frame = cand.pose.copy()
            frame[:3, 3] += shift * frame[:3, 0]
            axes, radii, palm = model.sample_points(cand.pregrasp, frame)
            inside = trimesh.proximity.signed_distance(box, axes)  # > 0 inside
            assert (inside < -radii).all(), f"{cand.label}: a finger {1000 * (inside + radii).max():.1f} mm into the box"
            assert not box.contains(palm).any()
            assert (trimesh.proximity.signed_distance(box, palm) < 0).all()


def test_hollow_tube_is_grasped_across_its_outside():
    """A tube (radii 25 and 30 mm, 80 mm long): the first exit of a ray
    into the side wall is the wall's inside, 5 mm on (too thin for the
    fingers); the outermost exit is the far side of the tube, 60 mm."""
    tube = trimesh.creation.annulus(0.025, 0.03, 0.08)
    widths = {}
    for far in ("first", "outermost"):
        p1, _, p2, _, _ = ranked_pairs(tube, HAND, 0.5, 400, 0, 0.005, far)
        widths[far] = np.linalg.norm(p1 - p2, axis=1)
    assert not (np.abs(widths["first"] - 0.06) < 0.001).any()
    across = np.abs(widths["outermost"] - 0.06) < 0.001
    assert across.sum() > 50 and (across | (np.abs(widths["outermost"] - 0.08) < 0.001)).all()


def _lowest_closed_finger(model, cand, tree) -> float:
    """Lowest z (m) of the finger axes once the hand closed on the object
    alone (no table), kinematically."""
    low = np.inf
    for finger in HAND.finger_layout:
        p, d, _ = close_finger(model, finger, cand.pregrasp.spread, cand.pose, tree)
        chain = finger_chains(model, finger, cand.pregrasp.spread, np.array([p]), np.array([d]))[0]
        low = min(low, float((chain @ cand.pose[:3, :3].T + cand.pose[:3, 3])[:, 2].min()))
    return low


def test_on_a_table_the_fingers_close_on_the_object_above_it():
    """A 35 mm ball resting on a table at z = 0: told of the table, the
    planner stands the hand off so that the closing fingers rest on the
    ball a finger radius above the table; not told, some would close into it."""
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.035)
    ball.apply_translation([0, 0, 0.035])
    tree = cKDTree(trimesh.sample.sample_surface(ball, 20000, seed=1)[0])
    model = HandModel(HAND)
    on_table = antipodal_grasps(ball, HAND, table=0.0, limit=10)
    assert on_table
    assert min(_lowest_closed_finger(model, c, tree) for c in on_table) > HAND.finger_radius
    free = antipodal_grasps(ball, HAND, limit=10)
    assert min(_lowest_closed_finger(model, c, tree) for c in free) < HAND.finger_radius


def test_a_ring_lying_flat_is_grasped_across_its_outer_rim():
    """A ring lying flat (tube radius 6 mm round a 30 mm circle): only rays
    kept level reach the far rim at the same height, so its grasp comes
    from the level rays of :func:`contact_pairs`; width 2 (30 + 6) mm. On
    a table no finger reaches under 12 mm of height; held up on a fixture
    (no table), the fingers close on the rim."""
    ring = trimesh.creation.torus(0.03, 0.006, major_sections=64, minor_sections=24)
    ring.apply_translation([0.0, 0.0, 0.006])
    assert antipodal_grasps(ring, HAND, seed=0, table=0.0) == []
    grasps = antipodal_grasps(ring, HAND, seed=0, table=None)
    assert grasps
    p1, p2 = grasps[0].points
    assert np.linalg.norm(p1 - p2) == pytest.approx(0.072, abs=0.001)
    assert abs(p1[2] - p2[2]) < 0.002 and math.degrees(grasps[0].score) < math.degrees(math.atan(0.5))


def test_reach_model_is_the_hand_models_kinematics():
    model = HandModel(HAND)
    prox, dist = np.array([0.0, 45.0, 90.0, 130.0]), np.array([0.0, 10.0, 0.0, 60.0])
    for finger in HAND.finger_layout:
        for spread in (0.0, 60.0):
            chains = finger_chains(model, finger, spread, prox, dist)
            for c, p, d in zip(chains, prox, dist):
                np.testing.assert_allclose(c, model.finger_points(finger, spread, (p, d)), atol=1e-12)
