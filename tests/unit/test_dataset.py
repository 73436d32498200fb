"""The data-set benchmark (benchmarks/dataset.py): its generator gives valid
objects of the genus it declares, its clearance check flags a loop through
the mesh, and its rows and simulated subset are made as it says."""


import numpy as np
import pytest
import trimesh

from cageloop.core.topology import circle
from cageloop.io.shapes import torus

GENERATED = ["torus", "pretzel", "plate", "mug", "thin", "knot", "flat", "box", "blob", "nut"]




@pytest.fixture(scope="module")
def items(dataset_bench):
    return dataset_bench.generate(0, GENERATED)


def test_the_generator_gives_100_distinct_valid_objects_of_their_declared_genus(dataset_bench, items):
    assert len(items) >= 100
    assert len({item.name for item in items}) == len(items)
    assert {item.family for item in items} == set(GENERATED)
    for item in items:
        mesh = item.mesh
        assert mesh.is_watertight and mesh.volume > 0, item.name
        assert mesh.body_count == 1, item.name
        assert len(mesh.faces) <= 7000, item.name
        assert dataset_bench.genus_of(mesh) == item.genus, item.name
        assert len(item.holes) == item.genus, item.name  # one core per hole
        assert mesh.extents.max() == pytest.approx(1.0)
        for hole in item.holes:  # the core runs inside the material
            assert mesh.contains(hole.core).all(), item.name
            assert hole.diameter is None or hole.diameter > 0


def test_the_generator_is_deterministic_for_a_seed(dataset_bench, items):
    again = dataset_bench.generate(0, ["torus", "pretzel", "mug", "knot", "blob"])
    first = {item.name: item for item in items}
    for item in again:
        assert np.array_equal(item.mesh.vertices, first[item.name].mesh.vertices)
        assert np.array_equal(item.mesh.faces, first[item.name].mesh.faces)
    other = dataset_bench.generate(1, ["blob"])
    assert not np.array_equal(other[0].mesh.vertices, first[other[0].name].mesh.vertices)


def test_a_meridian_through_the_hole_links_the_torus_core(dataset_bench, items):
    item = next(i for i in items if i.family == "torus")
    core = item.holes[0].core
    radius = np.linalg.norm(core[0])  # the core circle's radius
    meridian = circle([radius, 0, 0], [0, 1, 0], 0.9 * radius)
    assert dataset_bench.linking(meridian, [core], 0.01) in ([1], [-1])
    beside = circle([3 * radius, 0, 0], [0, 1, 0], 0.5 * radius)
    assert dataset_bench.linking(beside, [core], 0.01) == [0]


def test_a_torus_lying_flat_has_no_hole_open_above_the_table_and_standing_it_has(dataset_bench):
    ring = trimesh.creation.torus(major_radius=0.05, minor_radius=0.015)  # lies in z = 0, axis z
    core = circle([0, 0, 0], [0, 0, 1], 0.05)
    table = [0, 0, 1, -0.015]  # the torus rests on it
    assert not dataset_bench.above_table(ring, core, table, 0.0125)
    assert dataset_bench.above_table(ring, core, None, 0.0125)
    stand = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    standing, upright_core = ring.copy().apply_transform(stand), trimesh.transform_points(core, stand)
    rim = [0, 0, 1, -0.065]  # standing on its rim: the top of the tube is 0.1 m above the table
    assert dataset_bench.above_table(standing, upright_core, rim, 0.0125)
    # held just above the table, lying flat: room under it only from 2r + margin on
    assert not dataset_bench.above_table(ring, core, [0, 0, 1, -0.015 - 0.02], 0.0125)
    assert dataset_bench.above_table(ring, core, [0, 0, 1, -0.015 - 0.03], 0.0125)


def test_the_clearance_check_flags_a_loop_through_a_thin_wall(dataset_bench):
    """A ring of 2 mm wall (outer radius 50 mm): a circle round the ring's
    rim (clearance r everywhere) passes; the same circle moved so it cuts
    through the wall between two of its points gives a clearance below
    r − tol, negative inside the wall, and counts as a false positive."""
    r = dataset_bench.R_FINGER
    tol = dataset_bench.tolerance(r)
    outer, wall, height = 0.05, 0.002, 0.03
    ring = trimesh.creation.annulus(r_min=outer - wall, r_max=outer, height=height, sections=96)
    assert ring.is_watertight
    # round the wall: a rectangle with rounded corners, r + 1 mm off every face
    gap = r + 0.001
    x0, x1 = outer - wall - gap, outer + gap
    z0, z1 = -height / 2 - gap, height / 2 + gap
    around = np.array([[x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1]])
    assert dataset_bench.loop_clearance(around, ring, r) > r - tol
    # shifted so its inner side runs in the middle of the wall: sparse corner
    # points 6 cm apart, the check resamples the sides and the closing segment
    through = around + np.array([wall / 2 + gap, 0, 0])
    clearance = dataset_bench.loop_clearance(through, ring, r)
    assert clearance < r - tol
    assert clearance < 0  # inside the wall: signed
    # every point clear of the wall, only the closing segment (last point
    # to first) crosses it
    closing = np.array([[x0, 0, 0], [x0, 0, z1], [x1, 0, z1], [x1, 0, 0]])
    assert dataset_bench.trimesh.proximity.closest_point(ring, closing)[1].min() > r - tol
    assert dataset_bench.loop_clearance(closing, ring, r) < 0


def test_a_plan_failure_is_a_row_not_a_crash(dataset_bench):
    item = dataset_bench.Item("torus-x", "torus", torus(0.05, 0.02), 1,
                      [dataset_bench.Hole(0.06, circle([0, 0, 0], [0, 0, 1], 0.05, 200))])
    # a batch's failed object: no document, its one-line error
    row = dataset_bench.evaluate(item, 0.15, 24, None, None, 0.5, "internal error: RuntimeError: boom")
    assert row["failure"] and row["error_type"] == "RuntimeError" and row["n_loops"] == 0
    assert row["seconds"] >= 0 and row["loops"] == []
    assert dataset_bench.evaluate(item, 0.15, 24, None, None, 0.5, "bad mesh")["error_type"] == "CageloopInputError"


def test_the_simulated_subset_spreads_over_families_and_needs_a_feasible_loop(dataset_bench):
    def row(name, family, feasible, size=0.15):
        return dict(object=name, family=family, size=size, failure=False, loops=[dict(feasible=feasible)])

    rows = [row("t1", "torus", True), row("t2", "torus", True), row("t3", "torus", False),
            row("m1", "mug", False), row("m2", "mug", True), row("b1", "blob", True, size=0.08)]
    assert [r["object"] for r in dataset_bench.sim_candidates(rows, 0.15, 3)] == ["t1", "m2", "t2"]
    assert [r["object"] for r in dataset_bench.sim_candidates(rows, 0.15, 10)] == ["t1", "m2", "t2"]


def test_the_rope_field_counts_loops_that_slide_off(dataset_bench):
    assert dataset_bench.slid_off({"holds": False, "length": 0.0, "reason": "it slides off"})
    assert not dataset_bench.slid_off({"holds": True, "length": 0.2, "reason": None})
    assert dataset_bench.slid_off(False) and not dataset_bench.slid_off(None) and not dataset_bench.slid_off(True)


def test_the_feature_angle_is_the_dihedral_angle_at_the_closest_point(dataset_bench):
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    face = int(np.argmax(box.face_normals[:, 2]))  # a top face
    centre = box.triangles[face].mean(axis=0)
    assert dataset_bench.feature_angle(box, centre, face) == pytest.approx(0.0, abs=1e-6)
    # on a top edge (x = 0.05, z = 0.05): the top and the side meet at 90°
    edge_faces = [f for f in range(len(box.faces))
                  if box.face_normals[f, 2] > 0.9 and np.isclose(box.triangles[f][:, 0], 0.05).sum() == 2]
    point = np.array([0.05, 0.0, 0.05])
    assert dataset_bench.feature_angle(box, point, edge_faces[0]) == pytest.approx(90.0, abs=1e-6)
