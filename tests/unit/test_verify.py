"""Loops checked against the object itself (cageloop.stages.verify):
resampling, a thin wall between clear vertices, the tolerance, and a
cloud's allowance for noise."""

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.core.topology import circle
from cageloop.stages.verify import ObjectClearance, clearance_tolerance, required_clearance, resample_closed


R_BH8 = 0.0125


def test_resampling_keeps_the_vertices_and_bounds_the_gaps():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    dense = resample_closed(square, 0.3)
    assert len(dense) == 16  # four sides of length 1, four pieces each
    assert all(any(np.allclose(v, d) for d in dense) for v in square)
    ring = np.vstack([dense, dense[:1]])
    assert np.linalg.norm(np.diff(ring, axis=0), axis=1).max() <= 0.3 + 1e-12


def test_a_segment_through_a_thin_wall_between_clear_vertices_is_caught():
    # a 2 mm wall; the loop's vertices are all 40 mm from it, but the long
    # segments between them cross it
    wall = trimesh.creation.box([0.002, 0.2, 0.2])
    obj = cageloop.surface.load.load_surface(wall, None, 2000, 0)
    loop = np.array([[-0.04, 0.0, -0.04], [-0.04, 0.0, 0.04], [0.04, 0.0, 0.04], [0.04, 0.0, -0.04]])
    check = ObjectClearance(obj)
    assert check(loop).min() > 0.038  # vertices alone look clear
    assert check.clearance(loop, R_BH8) < 0.0  # a checked point lies in the wall


def test_the_tolerance_is_at_most_a_millimetre_and_five_percent_of_r():
    assert clearance_tolerance(0.0125) == pytest.approx(0.000625)
    assert clearance_tolerance(0.05) == pytest.approx(0.001)


def test_a_cloud_loop_is_measured_to_its_samples_with_room_for_the_noise():
    obj = cageloop.surface.load.load_surface("sphere", None, 4000, 0)
    obj.kind, obj.mesh, obj.cloud_info = "cloud", None, {"noise": 0.001}
    check = ObjectClearance(obj)
    centre = obj.points.mean(axis=0)
    radius = float(np.linalg.norm(obj.points - centre, axis=1).mean())
    loop = circle(centre, [0, 0, 1], radius + 0.02, 200)
    assert check.kind == "cloud"
    assert check.clearance(loop, R_BH8) == pytest.approx(0.02, abs=0.0015)
    assert required_clearance(check, R_BH8) == pytest.approx(R_BH8 - clearance_tolerance(R_BH8) - 0.002)
