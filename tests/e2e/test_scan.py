"""Scans and planning on them (issue 4): determinism, round trips through
`cageloop scan`, the table, free space, the issue's done-means oracles on
two-view scans, and the pillar test of the paper's Fig. 8 (bottom row)."""

import math

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.cli.main import main
from cageloop.core.topology import circle, linking_number
from cageloop.io.clouds import read_cloud
from cageloop.io.meshes import load_mesh
from cageloop.io.shapes import torus
from cageloop.sim.scan import scan_mesh

from conftest import mean_distance, model_path

#: OBJ models have y up and their front toward +z
OBJ_UP, OBJ_FRONT = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def clearance(mesh, points):
    """Distance (n,) from points (n, 3) to the exact mesh."""
    return trimesh.proximity.closest_point(mesh, points)[1]


# ---------------------------------------------------------------- cameras


def test_scans_are_deterministic_for_a_seed():
    a = scan_mesh(torus(), seed=3)
    b = scan_mesh(torus(), seed=3)
    c = scan_mesh(torus(), seed=4)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.normals, b.normals)
    assert not np.array_equal(a.points, c.points)
    assert set(np.unique(a.view)) == {0, 1}
    # estimated normals face their camera and agree with the mesh's
    to_camera = a.viewpoints[a.view] - a.points
    assert (np.einsum("ij,ij->i", a.normals, to_camera) > 0).all()
    assert np.median(np.einsum("ij,ij->i", a.normals, a.true_normals)) > 0.99


def test_scan_command_round_trip(tmp_path):
    out = tmp_path / "torus-scan.ply"
    assert main(["scan", "torus", "--views", "2", "--noise", "0.01", "--seed", "5", "--quiet",
                 "--out", str(out)]) == 0
    back = read_cloud(out)
    direct = scan_mesh(torus(), views=2, noise=0.01, seed=5)
    assert np.array_equal(back.points, direct.points)
    assert np.array_equal(back.normals, direct.normals)
    assert np.array_equal(back.viewpoints, direct.viewpoints) and np.array_equal(back.view, direct.view)
    ascii_out = tmp_path / "torus-scan.pcd"
    assert main(["scan", "torus", "--noise", "0.01", "--seed", "5", "--ascii", "--quiet",
                 "--out", str(ascii_out)]) == 0
    again = read_cloud(ascii_out)
    assert np.array_equal(again.points, direct.points) and np.array_equal(again.normals, direct.normals)


def test_a_table_under_the_object_is_fitted_recorded_and_cut_out(tmp_path):
    """`--table 0`: the cameras see the table the mug stands on; its fitted
    plane is recorded (normal within 0.5° of up, height within 1 mm of the
    mug's bottom) and survives PLY (binary, ascii) and PCD round trips, and
    the returns nearest it, the mug's bottom millimetres, are cut out with
    it as a plane segmentation cuts them."""
    from cageloop.io.shapes import mug

    mesh = mug()
    bare, tabled = scan_mesh(mesh, views=2, seed=0), scan_mesh(mesh, views=2, seed=0, table=0.0)
    assert bare.support is None
    normal, height = tabled.support[:3], tabled.support[3]
    assert math.degrees(math.acos(normal[2])) < 0.5 and abs(height - mesh.bounds[0, 2]) < 0.001
    above = tabled.points @ normal - height
    assert above.min() > 0.002 and len(tabled.points) < len(bare.points)
    assert ((bare.points @ normal - height) < above.min()).sum() > 100
    for name, extra in (("mug.ply", []), ("mug-ascii.ply", ["--ascii"]), ("mug.pcd", [])):
        out = tmp_path / name
        assert main(["scan", "mug", "--table", "0", "--seed", "0", "--quiet", "--out", str(out), *extra]) == 0
        back = read_cloud(out)
        assert np.array_equal(back.support, tabled.support) and np.array_equal(back.points, tabled.points)


def test_a_mesh_in_millimetres_is_not_seen_and_the_message_says_why(tmp_path, capsys):
    """The torus written in millimetres is read as 140 m across: the cameras
    at 0.8 m stand inside it. The message gives the size and asks about
    units; with --size the same file scans."""
    path = tmp_path / "torus_mm.stl"
    torus(0.05, 0.02).apply_scale(1000.0).export(path)
    out = tmp_path / "x.ply"
    assert main(["scan", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "it is 140 m across and the cameras stand 0.8 m from its centre" in err and "millimetres" in err
    assert not out.exists()
    assert main(["scan", str(path), "--size", "0.14", "--quiet", "--out", str(out)]) == 0 and out.exists()


# ---------------------------------------------------------------- done means (issue 4)

def test_torus_two_view_scan_best_loop_threads_the_hole_with_clearance():
    mesh = torus(0.05, 0.02)
    scan = scan_mesh(mesh, views=2, seed=0)
    plan = cageloop.plan(scan.to_cloud())
    assert plan.object.kind == "cloud" and plan.loops, plan.message
    best = plan.loops[0]
    assert round(abs(linking_number(best.points, circle([0, 0, 0], [0, 0, 1], 0.05, 400)))) == 1
    need = plan.gripper.finger_radius - plan.space.spacing
    assert clearance(mesh, best.points).min() >= need


def test_a_scans_loops_keep_the_extra_clearance_and_a_mesh_ignores_it(tmp_path):
    """The torus scan's loops round the tube, planned with the default
    extra clearance δ (1% of the size) and without: with it they are longer
    by about 2πδ (median; the exact loop at offset ρ is 2π(a + ρ) long) and
    come about δ farther from the true torus. The plan records δ (offset.r,
    options.scan_clearance); a mesh is planned at r, with a warning when
    δ is given."""
    mesh = torus(0.05, 0.02)
    cloud = scan_mesh(mesh, views=2, seed=0).to_cloud()
    core = circle([0, 0, 0], [0, 0, 1], 0.05, 400)
    plans = [cageloop.plan(cloud), cageloop.plan(cloud, scan_clearance=0.0)]
    r = plans[0].gripper.finger_radius
    delta = plans[0].offset.r - r
    assert delta == pytest.approx(0.01 * np.ptp(plans[0].object.bounds, axis=0).max()) and plans[1].offset.r == r
    tube = [[l for l in p.loops if round(abs(linking_number(l.points, core))) == 1] for p in plans]
    assert all(len(t) >= 5 for t in tube)
    longer = np.median([l.length for l in tube[0]]) - np.median([l.length for l in tube[1]])
    assert longer == pytest.approx(2 * math.pi * delta, rel=0.3)
    farther = [np.median([clearance(mesh, l.points).min() for l in t]) for t in tube]
    assert farther[0] - farther[1] == pytest.approx(delta, abs=0.5e-3)
    assert plans[0].to_dict()["options"]["scan_clearance"] is None
    assert plans[1].to_dict()["options"]["scan_clearance"] == 0.0
    assert plans[0].to_dict()["offset"]["r"] == pytest.approx(r + delta)
    given = cageloop.plan(mesh, scan_clearance=0.003)
    assert given.offset.r == r and any("scan-clearance applies to scans" in w for w in given.warnings)
    # margins are growths beyond r + δ, in steps of the finger's r
    from cageloop.planner.pipeline import MARGIN_STEPS
    measured = cageloop.plan(cloud, margins=True, max_loops=3)
    steps = [0.0] + [k * r for k in MARGIN_STEPS]
    assert measured.loops and all(min(abs(l.margin - g) for g in steps) < 1e-12 for l in measured.loops)


def test_a_flat_ring_scanned_from_above_keeps_its_loops_through_the_hole():
    """A washer 0.14 m across and 28 mm thick, floating: the fit guesses its
    unseen bottom about a centimetre too low and S_r goes past the box of
    the returns grown by r. The grid grows on that side only (the mesh's
    grid does not), so loops can pass under the ring: a loop links the
    ring's core circle and every loop keeps r − voxel from the true ring.
    With the grid cut at the box, no loop went through the hole."""
    ring = trimesh.creation.annulus(0.042, 0.07, 0.028)
    assert not cageloop.plan(ring).space.grown.any()
    plan = cageloop.plan(scan_mesh(ring, views=2, seed=0).to_cloud())
    grown = plan.space.grown
    assert grown[0, 2] > 0 and grown[1, 2] == 0 and not grown[:, :2].any()
    core = circle([0, 0, 0], [0, 0, 1], 0.056, 400)
    assert any(round(abs(linking_number(l.points, core))) == 1 for l in plan.loops), plan.message
    need = plan.gripper.finger_radius - plan.space.spacing
    assert min(clearance(ring, l.points).min() for l in plan.loops) >= need


def test_a_scan_without_loops_names_the_unseen_side_in_its_message():
    """A 0.1 m cube floating before two cameras 30° above it: the mesh has
    its loops round four sides (0.475 m, under 4h = 0.52 m); the scan's fit
    guesses the unseen bottom lower and every loop round it is longer than
    4h, with the scans' default extra clearance and without it (the plan
    tries both). The message says which passages stay closed and that the
    extra clearance was dropped. The message is what is tested."""
    cube = trimesh.creation.box([0.1, 0.1, 0.1])
    assert cageloop.plan(cube).loops
    plan = cageloop.plan(scan_mesh(cube, views=2, seed=0).to_cloud())
    shadow = plan.object.cloud_info["shadow"]
    assert plan.loops == [] and shadow > 0
    assert plan.message.startswith("no caging loop fits the hand")
    assert f"{shadow} points just behind what the cameras saw are taken as solid" in plan.message
    assert plan.offset.r == plan.gripper.finger_radius and plan.warnings == []
    extra = 0.01 * np.ptp(plan.object.bounds, axis=0).max()
    assert (f"keeps clearance r = 0.0125 m from the scan's fit, even without the {1000 * extra:.1f} mm more that "
            "scans keep by default") in plan.message
    assert "\n" not in plan.message


def test_free_space_bounds_are_lower_bounds_reaching_under_the_object():
    """Where the two cameras saw through, the bound is at most the true
    distance to the torus (within 1 mm, a third of a cell: the sensor's
    noise), every bounded point is outside it, and some lie below it,
    where no camera saw the surface."""
    from cageloop.cloud.constraints import free_space_bounds

    mesh = torus(0.05, 0.02)
    scan = scan_mesh(mesh, views=2, seed=0)
    points, bounds = free_space_bounds(scan.points, scan.view, scan.viewpoints)
    outside = -trimesh.proximity.signed_distance(mesh, points)
    assert len(bounds) > 1000 and (outside > 0).all()
    assert (bounds <= outside + 0.001).all()
    assert (points[:, 2] < mesh.bounds[0, 2]).sum() > 100


def test_free_space_bounds_with_the_table_close_the_space_under_a_resting_mug():
    """A mug standing on a table: with the table's plane no ray sees past
    it and the mug ends at it, so the bounds stay at most the true distance
    to the mug (within 0.5 mm) and reach under its bottom, below the
    table top, where without the plane only a few grazing rays passed."""
    from cageloop.cloud.constraints import free_space_bounds
    from cageloop.io.shapes import mug

    mesh = mug()
    under = {}
    for table in (None, 0.0):
        scan = scan_mesh(mesh, views=2, seed=0, table=table)
        points, bounds = free_space_bounds(scan.points, scan.view, scan.viewpoints, support=scan.support)
        outside = -trimesh.proximity.signed_distance(mesh, points)
        assert (outside > 0).all() and (bounds <= outside + 0.0005).all()
        under[table] = int(((np.hypot(points[:, 0], points[:, 1]) < 0.03) & (points[:, 2] < mesh.bounds[0, 2])).sum())
    assert under[0.0] > 1000 > 5 * under[None]


def test_loops_from_the_scan_of_a_mug_on_a_table_stay_above_it():
    """Planned from the scan of a mug on a table, every loop keeps a finger
    of radius r the scene's margin above the table top (the grasping space
    is cut there and the tightening holds to it, :func:`above_support`), so
    none is refused for the table, and the best loop has a grasp."""
    from cageloop.planner.scene import SCENE_MARGIN
    from cageloop.io.shapes import mug

    scan = scan_mesh(mug(), views=2, seed=0, table=0.0)
    plan = cageloop.plan(scan.to_cloud(), gripper="bh8-282", seed=0)
    r, normal, height = plan.gripper.finger_radius, scan.support[:3], scan.support[3]
    low = np.array([(l.points @ normal - height).min() for l in plan.loops])
    assert plan.loops and (low >= r + SCENE_MARGIN - 1e-6).all(), low
    assert not any("the loop passes" in l.grasp.reason for l in plan.loops)
    assert plan.loops[0].grasp.feasible


def test_a_table_height_keeps_every_loop_above_the_table_under_a_mesh():
    """`table_height` for a mesh standing on a table: the free-floating
    mug has loops that come nearer the table's height than a finger could
    (round its body, at its bottom), the mug on the table none: each keeps
    r plus the scene's margin above the table top; the best has a grasp,
    and the height is recorded in the plan's options."""
    import json

    from cageloop.planner.scene import SCENE_MARGIN
    from cageloop.io.shapes import mug

    bottom = float(mug().bounds[0, 2])
    plain = cageloop.plan("mug", seed=0, up="none")  # free-floating: no table
    tabled = cageloop.plan("mug", seed=0, up="none", table_height=bottom)
    r = tabled.gripper.finger_radius
    assert min(float(l.points[:, 2].min()) for l in plain.loops) < bottom + r
    low = np.array([float(l.points[:, 2].min()) - bottom for l in tabled.loops])
    assert tabled.loops and (low >= r + SCENE_MARGIN - 1e-6).all(), low
    assert tabled.loops[0].grasp.feasible
    assert json.loads(tabled.to_json())["options"]["table_height"] == bottom


def test_a_table_height_gives_a_scan_without_one_its_free_space():
    """A scan file that records no table, planned with the table's height:
    the fit gets the free space the cameras saw down to the table, as a
    scan that records it does; without the height it gets none."""
    from cageloop.io.shapes import mug

    cloud = scan_mesh(mug(), views=2, seed=0).to_cloud()
    bottom = float(mug().bounds[0, 2])
    bare = cageloop.plan(cloud, seed=0, max_loops=3)
    tabled = cageloop.plan(cloud, seed=0, max_loops=3, table_height=bottom)
    assert bare.object.cloud_info["free_space"] == 0 and bare.object.cloud_info["support"] is None
    assert tabled.object.cloud_info["free_space"] > 1000
    assert np.allclose(tabled.object.cloud_info["support"], [0, 0, 1, bottom])


def test_the_table_in_a_raw_scan_is_found_and_cut_out():
    """A raw scan that still holds the table (`scan --table 0
    --keep-table`): find_table recovers its plane (within 0.5° and 1 mm)
    and leaves the mug, about as many points as the simulated segmentation
    leaves (within 1%); planned with table_height='auto' the plan has the
    plane, a feasible best loop and the free space; a scan with no table
    in it has none to find."""
    from cageloop.cloud.table import find_table
    from cageloop.core.errors import CageloopInputError
    from cageloop.io.shapes import mug

    mesh = mug()
    raw = scan_mesh(mesh, views=2, seed=0, table=0.0, cut_table=False)
    cut = scan_mesh(mesh, views=2, seed=0, table=0.0)
    assert raw.support is None and len(raw.points) > 10 * len(cut.points)
    kept, plane = find_table(raw.points, (0.0, 0.0, 1.0))
    assert math.degrees(math.acos(plane[2])) < 0.5 and abs(plane[3] - mesh.bounds[0, 2]) < 0.001
    assert abs(int(kept.sum()) - len(cut.points)) < 0.01 * len(cut.points)
    plan = cageloop.plan(raw.to_cloud(), gripper="bh8-282", seed=0, max_loops=3, table_height="auto")
    info = plan.object.cloud_info
    assert np.allclose(info["support"], plane) and info["table_cut"] == len(raw.points) - int(kept.sum())
    assert info["free_space"] > 0 and plan.loops[0].grasp.feasible
    with pytest.raises(CageloopInputError, match="no table found"):
        find_table(scan_mesh(torus(), views=2, seed=0).points, (0.0, 0.0, 1.0))


def test_hands_that_reach_their_loop_come_before_hands_that_meet_the_object_on_the_way_in():
    """The kettle's scan on its table has no loop with a feasible grasp;
    hands whose open fingers and palm clear the object (they only fail to
    close fully) are listed before one whose open hand meets it, though
    that one scores better (executed first, it collided on approach in 8
    of 10 Table I trials). The scan's default extra clearance (1% of the
    size, 2.3 mm) closes the scanned handle's passage, 2 mm narrower than
    the true one: the plan says so and is made at r alone; the same
    clearance asked for by name is kept, and no loop is left."""
    from cageloop.io.shapes import kettle
    from cageloop.planner.pipeline import extra_scan_clearance, reachable

    cloud = scan_mesh(kettle(), views=2, seed=0, table=0.0).to_cloud()
    plan = cageloop.plan(cloud, gripper="bh8-282", seed=0)
    assert plan.offset.r == plan.gripper.finger_radius
    assert any("no loop keeps the scan's extra clearance (2.3 mm" in w for w in plan.warnings)
    default = extra_scan_clearance(plan.object)
    insisted = cageloop.plan(cloud, gripper="bh8-282", seed=0, scan_clearance=default)
    assert insisted.loops == [] and "--scan-clearance sets it" in insisted.message
    assert insisted.offset.r == pytest.approx(plan.gripper.finger_radius + default)
    assert plan.loops and not any(l.grasp.feasible for l in plan.loops)
    clear = [reachable(l.grasp) for l in plan.loops]
    assert clear == sorted(clear, reverse=True) and any(clear) and not all(clear)
    blocked = [l for l in plan.loops if not reachable(l.grasp)]
    assert "into the object" in blocked[0].grasp.reason
    assert min(l.score for l in blocked) < max(l.score for l in plan.loops if reachable(l.grasp))


def test_free_space_gives_the_pliers_scan_its_loops_clear_of_the_true_pliers():
    """Pliers held 0.25 m above a table (Table I's fixture, not drawn): the
    scan records the table, so the fit is held to the free space the
    cameras saw under the pliers (Tuning.free_space's default): the scan gets
    loops (without it none: the test above), each r − voxel from the true
    pliers."""
    from cageloop.io.shapes import pliers

    mesh = pliers()
    mesh.apply_scale(0.25 / mesh.extents.max())
    plan = cageloop.plan(scan_mesh(mesh, views=2, seed=0, table=0.25).to_cloud())
    assert plan.loops and plan.offset.terms["free_space"] > 0
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert clearance(mesh, loop.points).min() >= need


def test_a_very_noisy_torus_scan_drops_strays_and_keeps_its_shadows_and_loop():
    """Depth noise of 0.03 of the size (4.2 mm, a third of r) on top of the
    sensor's: the stray filter runs on a cloud that says which camera saw
    each point, so the shadow constraints are built from the points it kept
    and their own views; the best loop still threads the hole with clearance."""
    mesh = torus(0.05, 0.02)
    scan = scan_mesh(mesh, views=2, seed=0, noise=0.03)
    plan = cageloop.plan(scan.to_cloud())
    info = plan.object.cloud_info
    assert info["stray_filter"] and 0 < info["strays"] < 0.2 * info["points"]
    assert info["shadow"] > 0 and plan.warnings
    best = plan.loops[0]
    assert round(abs(linking_number(best.points, circle([0, 0, 0], [0, 0, 1], 0.05, 400)))) == 1
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert clearance(mesh, loop.points).min() >= need


def test_grasps_judged_feasible_on_a_scan_are_clear_of_the_unseen_underside():
    """The grasp check sees the fitted surface where no camera looked: with
    the samples alone, 12 of 30 torus-scan grasps (seeds 0-2) passed the
    check and hit the true torus from below."""
    import copy

    from cageloop.planner.grasp import ObjectDistance, check_interference
    from cageloop.planner.gripper import HandModel

    mesh = torus(0.05, 0.02)
    scan = scan_mesh(mesh, views=2, seed=0)
    plan = cageloop.plan(scan.to_cloud())
    truth = ObjectDistance(trimesh.sample.sample_surface(mesh, 20000, seed=0)[0], mesh)
    model = HandModel(plan.gripper)
    feasible = [l.grasp for l in plan.loops if l.grasp.feasible]
    assert feasible
    for grasp in feasible:
        judged = copy.copy(grasp)
        check_interference(judged, model, truth, plan.space.spacing, 0.5 * plan.gripper.finger_radius)
        assert judged.feasible, judged.reason


@pytest.mark.parametrize("name", ["kitten.obj", "fertility.obj"])
def test_shared_models_two_view_scans_keep_clearance_from_the_true_mesh(name):
    mesh = load_mesh(model_path(name), size=0.20).mesh
    scan = scan_mesh(mesh, views=2, seed=0, up=OBJ_UP, front=OBJ_FRONT)
    plan = cageloop.plan(scan.to_cloud())
    assert plan.loops, plan.message
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert clearance(mesh, loop.points).min() >= need


def test_kittens_scan_reports_no_loop_through_a_passage_its_fit_barely_opened():
    """Kitten's two-view scan at 0.20 m, seed 2, y up, as in
    benchmarks/noise.py: the fit opens a passage under parts that hid it
    from both cameras, and the 0.269 m loop through it came 4.5 mm from
    the true mesh (r − voxel = 7.9 mm). It does not survive 1 mm of
    growth (plan.SCAN_MIN_SLACK), so it is not reported; every loop that
    is keeps r − voxel."""
    mesh = load_mesh(model_path("kitten.obj"), size=0.20).mesh
    scan = scan_mesh(mesh, views=2, seed=2, up=OBJ_UP, front=OBJ_FRONT)
    plan = cageloop.plan(scan.to_cloud(), seed=2, gravity=(0.0, -1.0, 0.0))
    assert plan.loops, plan.message
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert clearance(mesh, loop.points).min() >= need, (loop.length, plan.counts["marginal"])


def test_loops_that_close_when_the_object_grows_are_dropped_as_marginal():
    """plan.drop_marginal on a torus whose hole leaves 1.5 mm beside the
    finger: its loops through the hole survive 1 mm of growth (the fit's
    hole reads a little wide, a voxel of tightening tolerance) and none
    survives 4 mm, which closes the hole; meshes are not filtered."""
    from cageloop.planner.pipeline import drop_marginal

    r = 0.0125
    mesh = torus(0.05, 0.05 - (r + 0.0015))
    plan = cageloop.plan(mesh, up="none")
    t = np.linspace(0.0, 2 * np.pi, 200, endpoint=False)
    core = np.c_[0.05 * np.cos(t), 0.05 * np.sin(t), np.zeros_like(t)]
    assert plan.loops and all(round(abs(linking_number(l.points, core))) == 1 for l in plan.loops)
    assert plan.counts["marginal"] == 0
    kept, dropped = drop_marginal(plan.loops, plan.object, r, 0.001, plan.options)
    assert kept == plan.loops and dropped == 0
    kept, dropped = drop_marginal(plan.loops, plan.object, r, 0.004, plan.options)
    assert kept == [] and dropped == len(plan.loops)


def test_loops_left_in_a_pinch_narrower_than_a_voxel_are_not_reported():
    """The Tweezers' two-view scan, seed 1, y up, as in benchmarks/noise.py:
    one tightened loop between the arms kept vertices 2.7 mm inside S_r
    (the voxel mask was open where the field is not) and came within 6.9 mm
    of the true mesh, r − voxel being 8.0 mm. It is dropped now. Planned
    without the extra clearance of scans, with which no loop enters it."""
    mesh = load_mesh(model_path("tweezers.obj"), size=0.20).mesh
    scan = scan_mesh(mesh, views=2, seed=1, up=OBJ_UP, front=OBJ_FRONT)
    plan = cageloop.plan(scan.to_cloud(), seed=1, gravity=(0, -1, 0), scan_clearance=0.0)
    assert plan.loops and plan.counts["off_space"] >= 1
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert loop.violation <= 0.25 * plan.space.spacing
        assert clearance(mesh, loop.points).min() >= need


def test_no_loop_of_a_scan_is_held_by_the_edge_of_the_grid():
    """Fertility's two-view scan, seed 1, y up: the fit closes the unseen
    bottom with a bulge that reaches below the box of the returns grown by
    r. When the grid ended there, a horizontal loop round the bulge, held
    by the grid's floor and 33 mm from the true mesh (r = 12.5 mm), was
    reported (ranked last as ``unseen``). The grid now grows under the
    bulge: no loop comes within two voxels of the grid's faces, every loop
    passes within 1.5 r of a sample (none is ``unseen``), and the best
    keeps r − voxel to r + voxel + the scan's extra clearance from the true
    mesh."""
    mesh = load_mesh(model_path("fertility.obj"), size=0.20).mesh
    scan = scan_mesh(mesh, views=2, seed=1, up=OBJ_UP, front=OBJ_FRONT)
    plan = cageloop.plan(scan.to_cloud(), seed=1, gravity=(0, -1, 0))
    space = plan.space
    r, voxel, extra = plan.gripper.finger_radius, space.spacing, plan.offset.r - plan.gripper.finger_radius
    assert space.grown[0, 1] > 0 and extra > 0 and plan.loops
    low = space.origin + 2 * voxel
    high = space.origin + (np.asarray(space.shape) - 3) * voxel
    for loop in plan.loops:
        assert (loop.points >= low).all() and (loop.points <= high).all()
        assert not loop.unseen and loop.reach <= 1.5 * r
    best = clearance(mesh, plan.loops[0].points).min()
    assert r - voxel <= best <= r + voxel + extra
    doc = plan.to_dict()
    assert [l["unseen"] for l in doc["loops"]] == [l.unseen for l in plan.loops]


# ---------------------------------------------------------------- pillar (paper Fig. 8, bottom row)

def pillar(amplitude=0.0, detail="grooves", sections=128, rings=96):
    """A column 0.16 m tall around the z-axis: base and capital of radius
    0.04 m, a shaft of radius 0.02 m (0.032 m at its ends, so the loop
    round it has one place, the middle), and on the shaft surface detail of
    ``amplitude`` metres: 16 vertical flutes (``"grooves"``, cut inward,
    about 10 mm wide, narrower than a finger) or bumps (``"bumps"``,
    outward) in a chequer of 12 around by rows 12 mm apart. Watertight,
    outward normals."""
    theta = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    z = np.linspace(-0.08, 0.08, rings)
    shaft = 0.02 + 0.012 * (z / 0.055) ** 2
    blend = np.clip((np.abs(z) - 0.055) / 0.01, 0, 1)
    radius = shaft * (1 - blend) + 0.04 * blend
    t, zz = np.meshgrid(theta, z)
    on_shaft = (np.abs(zz) < 0.05)
    if detail == "grooves":
        relief = -amplitude * np.cos(8 * t) ** 8
    else:
        relief = amplitude * np.clip(np.cos(12 * t) * np.cos(2 * np.pi * zz / 0.012), 0, None) ** 2
    rr = radius[:, None] + relief * on_shaft
    vertices = np.column_stack([(rr * np.cos(t)).ravel(), (rr * np.sin(t)).ravel(), zz.ravel()])
    vertices = np.vstack([vertices, [[0, 0, -0.08], [0, 0, 0.08]]])
    faces = []
    idx = np.arange(rings * sections).reshape(rings, sections)
    nxt = np.roll(idx, -1, axis=1)
    quads_a, quads_b, quads_c, quads_d = idx[:-1], nxt[:-1], nxt[1:], idx[1:]
    faces.append(np.column_stack([quads_a.ravel(), quads_b.ravel(), quads_c.ravel()]))
    faces.append(np.column_stack([quads_a.ravel(), quads_c.ravel(), quads_d.ravel()]))
    bottom, top = len(vertices) - 2, len(vertices) - 1
    faces.append(np.column_stack([np.full(sections, bottom), nxt[0], idx[0]]))
    faces.append(np.column_stack([np.full(sections, top), idx[-1], nxt[-1]]))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=True)
    trimesh.repair.fix_normals(mesh)
    return mesh


def winding_about_z(points):
    """Turns of the closed polyline (n, 3) about the z-axis."""
    angle = np.arctan2(points[:, 1], points[:, 0])
    return np.diff(np.unwrap(np.append(angle, angle[0]))).sum() / (2 * np.pi)


FAST = dict(resolution=40, base_points=200)  # the oracle compares like with like


@pytest.fixture(scope="module")
def smooth_pillar_loop():
    mesh = pillar()
    assert mesh.is_watertight and mesh.volume > 0
    plan = cageloop.plan(mesh, **FAST)
    assert plan.loops, plan.message
    loop = plan.loops[0]
    assert round(winding_about_z(loop.points)) in (-1, 1)
    assert abs(loop.points[:, 2].mean()) < 0.01  # round the waist
    return loop


@pytest.mark.parametrize("detail,amplitude", [("grooves", 0.002), ("grooves", 0.005), ("grooves", 0.008),
                                              ("bumps", 0.002), ("bumps", 0.004), ("bumps", 0.006)])
def test_pillar_loops_ignore_surface_detail(smooth_pillar_loop, detail, amplitude):
    mesh = pillar(amplitude, detail)
    plan = cageloop.plan(mesh, **FAST)
    assert plan.loops, plan.message
    loop = plan.loops[0]
    assert round(winding_about_z(loop.points)) in (-1, 1)
    size = 0.16
    assert mean_distance(loop.points, smooth_pillar_loop.points) < 0.05 * size
    assert abs(loop.length - smooth_pillar_loop.length) < 0.05 * smooth_pillar_loop.length + 2 * np.pi * amplitude
    need = plan.gripper.finger_radius - plan.space.spacing
    assert clearance(mesh, loop.points).min() >= need


def test_fingers_closed_round_a_limb_no_camera_saw_stay_within_tolerance_of_the_true_yoga():
    """Yoga at 0.20 m, the noise benchmark's two-view scan (seed 1, y up):
    the best loop's fingers close round a limb with no sample within 20 mm
    of where they touch, on the fit's guess 5 mm inside the true limb; the
    hand reached 11.2 mm into the true mesh (the check allows r/2). With
    the guess grown by its uncertainty for the wrapped fingers
    (plan.guess_uncertainty): 4.4 mm."""
    from cageloop.planner.grasp import ObjectDistance, wrapped_penetration
    from cageloop.planner.gripper import HandModel

    mesh = load_mesh(model_path("yoga.obj"), size=0.20).mesh
    scan = scan_mesh(mesh, views=2, seed=1, up=OBJ_UP, front=OBJ_FRONT)
    plan = cageloop.plan(scan.to_cloud(), seed=1, gravity=(0, -1, 0))
    grasp = plan.loops[0].grasp
    assert grasp.feasible, grasp.reason
    depth = wrapped_penetration(grasp, HandModel(plan.gripper), ObjectDistance(mesh.vertices, mesh), np.inf)
    assert depth <= 0.5 * plan.gripper.finger_radius


def test_a_hand_that_cannot_close_from_the_loops_centre_approaches_turned():
    """Kitten at 0.20 m, the noise benchmark's two-view scan with seed 3 (y
    up): the clean best loop is found, but with the frame of §V-B (Dir1
    from the loop's centre) its fingertips stop 46 mm apart round a part
    43 mm wide at the one origin of four where the open hand clears the
    object, and the plan ranked first a loop 0.55 of the size away. With
    Dir1 turned in the loop plane (grasp.FRAME_TURNS; -20° here) the hand
    closes round it, within r/2 of the true mesh."""
    from cageloop.planner.grasp import ObjectDistance, configure, wrapped_penetration
    from cageloop.planner.gripper import HandModel
    from cageloop.planner.pipeline import grasp_checks
    from conftest import mean_distance

    mesh = load_mesh(model_path("kitten.obj"), size=0.20).mesh
    clean = cageloop.plan(mesh, seed=3, gravity=(0, -1, 0))
    plan = cageloop.plan(scan_mesh(mesh, views=2, seed=3, up=OBJ_UP, front=OBJ_FRONT).to_cloud(), seed=3,
                         gravity=(0, -1, 0))
    best, r = plan.loops[0], plan.gripper.finger_radius
    assert mean_distance(best.points, clean.loops[0].points) <= 0.05 * mesh.extents.max()
    assert best.grasp.feasible and best.grasp.turn != 0.0, best.grasp.reason
    truth = ObjectDistance(mesh.vertices, mesh)
    assert wrapped_penetration(best.grasp, HandModel(plan.gripper), truth, np.inf) <= 0.5 * r
    _, distance, cones = grasp_checks(plan.object, plan.space, r)
    untuned = configure(best.points, plan.offset, plan.gripper, cones, distance, np.array([0.0, 1.0, 0.0]),
                        plan.space.spacing, turns=())
    assert not untuned.feasible and untuned.turn == 0.0
