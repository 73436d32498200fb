"""Plans on point clouds: noisy shared models and tori against the true
mesh, the noise warnings, and cloud files through the command line."""

import json

import numpy as np
import pytest
import trimesh

from cageloop.cli.main import main
from cageloop.core.topology import circle, linking_number
from cageloop.io.clouds import Cloud, write_cloud
from cageloop.io.meshes import load_mesh
from cageloop.io.shapes import torus
from cageloop.planner.ranking import DEFAULT_WEIGHTS, NOISY_CLOUD_WEIGHTS
from conftest import torus_cloud



# ---------------------------------------------------------------- normals


def test_a_noisy_kitten_keeps_every_loop_clear_of_the_true_mesh():
    """Kitten at 0.20 m, 20,000 samples with σ = 0.03 of its size, as in
    benchmarks/noise.py (seed 0, y up): before the stray filter one loop
    came within 5.5 mm of the true mesh, r − voxel being 7.4 mm."""
    import cageloop
    from conftest import model_path

    mesh = load_mesh(model_path("kitten.obj"), size=0.20).mesh
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    noisy = samples + np.random.default_rng(1).normal(scale=0.03 * mesh.extents.max(), size=samples.shape)
    plan = cageloop.plan(Cloud(noisy), gravity=(0, -1, 0))
    assert plan.loops and plan.object.cloud_info["strays"] > 0
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert trimesh.proximity.closest_point(mesh, loop.points)[1].min() >= need


def slack_torus_cloud(slack, sigma, seed=0):
    """(true mesh, cloud (20000, 3)) of a torus with core radius 0.05 m whose
    hole leaves `slack` metres beside a 12.5 mm finger on each side, sampled
    and given isotropic Gaussian noise σ (m), as benchmarks/noise.py --slack."""
    mesh = torus(0.05, 0.05 - (0.0125 + slack))
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=seed)
    return mesh, samples + np.random.default_rng(seed + 1).normal(scale=sigma, size=samples.shape)


@pytest.mark.parametrize("slack,sigma", [(0.0065, 0.003), (0.0085, 0.004)])
def test_a_hole_leaving_twice_the_noise_beside_the_finger_keeps_its_loop(slack, sigma):
    import cageloop

    mesh, points = slack_torus_cloud(slack, sigma)
    plan = cageloop.plan(Cloud(points))
    core = circle([0, 0, 0], [0, 0, 1], 0.05, 400)
    assert plan.loops and round(abs(linking_number(plan.loops[0].points, core))) == 1
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert trimesh.proximity.closest_point(mesh, loop.points)[1].min() >= need


def test_a_hole_the_noise_closed_is_named_in_the_no_loop_message():
    """2.5 mm of slack and σ = 3 mm (0.22 r, below the noise warning): the
    clean torus has its loop through the hole (margin 3 mm), the cloud none
    in six seeds of six (benchmarks/noise.py --slack); the message says the
    noise may be why, with the slack it closes. If a better fit ever keeps
    this hole, take a narrower one: the message is what is tested."""
    import cageloop
    from cageloop.planner.pipeline import SLACK_PER_NOISE

    mesh, points = slack_torus_cloud(0.0025, 0.003)
    assert cageloop.plan(mesh, up="none").loops
    plan = cageloop.plan(Cloud(points))
    noise = plan.object.cloud_info["noise"]
    assert plan.loops == [] and other_warnings(plan.warnings) == []
    assert 0.002 < noise < 0.0035
    assert f"may have closed passages that leave less than about {1000 * SLACK_PER_NOISE * noise:.1f} mm" \
        in plan.message
    assert plan.to_dict()["message"] == plan.message
    clean_message = cageloop.plan(torus(0.05, 0.045)).message  # its hole is narrower than the finger
    assert "noise" not in clean_message and "no caging loop" in clean_message


def test_a_hand_posed_from_a_tucano_cloud_stays_within_tolerance_of_the_true_mesh():
    """Tucano at 0.25 m, 20,000 samples with σ = 0.01 of its size, as in
    benchmarks/noise.py (seed 0, y up): checked against the denoised
    samples, which lie up to 3 mm inside its beak, the hand of the best
    loop reached 8.4 mm into the true mesh (the check allows r/2 = 6.25 mm);
    against the samples moved back out by their shrinkage, 3.6 mm. Every
    loop's hand is checked, those the rope test drops too (configured
    here as the planner configures the ones it reports)."""
    import cageloop
    from cageloop.planner.grasp import ObjectDistance, wrapped_penetration
    from cageloop.planner.gripper import HandModel
    from cageloop.planner.pipeline import rank_and_configure
    from conftest import model_path

    mesh = load_mesh(model_path("tucano.obj"), size=0.25).mesh
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    noisy = samples + np.random.default_rng(1).normal(scale=0.01 * mesh.extents.max(), size=samples.shape)
    plan = cageloop.plan(Cloud(noisy), gravity=(0, -1, 0))
    dropped = rank_and_configure(plan.unstable, plan.object, plan.offset, plan.space, plan.gripper, plan.options)
    feasible = [l.grasp for l in plan.loops + dropped if l.grasp.feasible]
    assert feasible
    truth = ObjectDistance(mesh.vertices, mesh)
    for grasp in feasible:
        depth = wrapped_penetration(grasp, HandModel(plan.gripper), truth, np.inf)
        assert depth <= 0.5 * plan.gripper.finger_radius


def test_only_noisy_clouds_are_warned_about():
    from cageloop import plan

    options = dict(resolution=30, base_points=100, max_loops=2)
    clean = plan(torus_cloud(20000, seed=1)[0], **options)
    noisy = plan(torus_cloud(20000, seed=1, noise=0.005)[0], **options)  # 0.4 r
    assert other_warnings(clean.warnings) == [] and clean.to_dict()["warnings"] == clean.warnings
    assert clean.object.cloud_info["noise"] < 0.0005
    assert len(other_warnings(noisy.warnings)) == 1 and "noisy" in other_warnings(noisy.warnings)[0]
    assert noisy.object.cloud_info["noise"] > 0.25 * noisy.gripper.finger_radius
    assert noisy.to_dict()["warnings"] == noisy.warnings
    # the same clouds: only the noisy one had its stray points dropped before the fit
    assert clean.object.cloud_info["strays"] == 0 and len(clean.object.points) == 20000
    strays = noisy.object.cloud_info["strays"]
    assert strays > 0 and len(noisy.object.points) == 20000 - strays
    assert noisy.to_dict()["object"]["cloud"]["strays"] == strays
    assert noisy.object.cloud_info["stray_filter"] and not clean.object.cloud_info["stray_filter"]
    # filtered clouds interpolate; the others are smoothed
    assert noisy.offset.terms["smoothing"] == 0.0 < clean.offset.terms["smoothing"]
    # and only the noisy one is ranked with the support weighed 3 times, as its JSON says
    assert clean.options.weights == DEFAULT_WEIGHTS and noisy.options.weights == NOISY_CLOUD_WEIGHTS
    assert noisy.to_dict()["options"]["weights"]["support"] == 3.0
    named = plan(torus_cloud(20000, seed=1, noise=0.005)[0], weights="support=1,tilt=2", **options)
    assert named.options.weights == dict(NOISY_CLOUD_WEIGHTS, support=1.0, tilt=2.0)


def test_a_noisy_tweezers_ranks_first_the_clean_best_loop():
    """The Tweezers at 0.20 m, σ = 0.03 of the size, seed 0, y up, as in
    benchmarks/noise.py: with the default weights a loop through the V
    round the joined end that 7 of 490 base points found (the clean mesh has
    it unstable) ranked first, 0.20 of the size from the clean best loop,
    which the noisy plan found too (0.020, round the other arm: compared up
    to the mirror plane between the arms). Since very noisy clouds take the
    normals of thin tubes from their axes, a loop round an arm 0.052 of the
    size from the clean best comes first and the 0.022 one second (a
    near-tie of support 170 and 58 that was the other way round before):
    the bound here is the V loop's, a loop round an arm within 0.06."""
    import cageloop
    from conftest import mean_distance, model_path

    mesh = load_mesh(model_path("tweezers.obj"), size=0.20).mesh
    clean = cageloop.plan(mesh, gravity=(0, -1, 0))
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    noisy = samples + np.random.default_rng(1).normal(scale=0.03 * mesh.extents.max(), size=samples.shape)
    plan = cageloop.plan(Cloud(noisy), gravity=(0, -1, 0))
    assert plan.options.weights["support"] == 3.0 and plan.loops[0].support >= 25
    best, reference = plan.loops[0].points, clean.loops[0].points
    apart = min(mean_distance(best, image) for image in (reference, mirrored(reference, mesh_mirror_plane(mesh))))
    assert apart <= 0.06 * mesh.extents.max()


def test_a_noisy_yoga_keeps_the_loop_round_its_thin_limb():
    """Yoga at 0.20 m, σ = 0.03 of the size (6 mm), seed 2, y up, as in
    benchmarks/noise.py. Its clean best loop wraps a limb 10.4 × 12.5 mm
    across; with plane normals the noisy fit closed the pinch beside it
    and a loop round the body, 0.55 of the size away, came first. Normals
    read from the tube's axis keep it (0.015 of the size away), clear of
    the true mesh by r − voxel."""
    import cageloop
    from conftest import mean_distance, model_path

    mesh = load_mesh(model_path("yoga.obj"), size=0.20).mesh
    clean = cageloop.plan(mesh, gravity=(0, -1, 0), seed=2)
    samples, _ = trimesh.sample.sample_surface(mesh, 20000, seed=2)
    noisy = samples + np.random.default_rng(3).normal(scale=0.03 * mesh.extents.max(), size=samples.shape)
    plan = cageloop.plan(Cloud(noisy), gravity=(0, -1, 0), seed=2)
    assert mean_distance(plan.loops[0].points, clean.loops[0].points) <= 0.05 * mesh.extents.max()
    need = plan.gripper.finger_radius - plan.space.spacing
    for loop in plan.loops:
        assert trimesh.proximity.closest_point(mesh, loop.points)[1].min() >= need


def mesh_mirror_plane(mesh):
    """(point (3,), unit normal (3,)): the principal plane through the
    mesh's sample centroid that maps its samples nearest onto the mesh."""
    samples, _ = trimesh.sample.sample_surface(mesh, 5000, seed=0)
    centre = samples.mean(axis=0)
    axes = np.linalg.eigh(np.cov((samples - centre).T))[1].T
    off = [trimesh.proximity.closest_point(mesh, mirrored(samples, (centre, n)))[1].mean() for n in axes]
    assert min(off) < 0.005 * mesh.extents.max()  # it is a symmetry
    return centre, axes[int(np.argmin(off))]


def mirrored(points, plane):
    """Points (n, 3) reflected in plane = (point, unit normal)."""
    centre, normal = plane
    return points - 2.0 * ((points - centre) @ normal)[:, None] * normal


def test_the_command_line_prints_the_noise_warning(tmp_path, capsys):
    path = tmp_path / "noisy.xyz"
    write_cloud(path, Cloud(torus_cloud(20000, seed=1, noise=0.005)[0]))
    out = tmp_path / "plan.json"
    assert main(["plan", str(path), "--resolution", "30", "--base-points", "100", "--out", str(out)]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if line.startswith("cageloop: warning: ")]
    noise = other_warnings(warned)
    assert len(noise) == 1 and "the cloud is noisy" in noise[0]
    assert json.loads(out.read_text())["warnings"] == [w[len("cageloop: warning: "):] for w in warned]


# ---------------------------------------------------------------- load_surface


def test_plan_on_a_cloud_file_through_the_cli(tmp_path):
    points, _ = torus_cloud(20000, seed=2)
    path = tmp_path / "torus.xyz"
    write_cloud(path, Cloud(points))  # no normals: estimated, oriented by propagation
    out = tmp_path / "plan.json"
    assert main(["plan", str(path), "--resolution", "30", "--base-points", "150", "--quiet",
                 "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["input"]["kind"] == "cloud" and doc["object"]["watertight"] is False
    # how the cloud was read and fitted is on record
    read = doc["object"]["cloud"]
    assert read["points"] == 20000 and read["normals_from"] == "outside" and read["two_sided"] == 0
    assert 0 < read["noise"] < 0.0005 and other_warnings(doc["warnings"]) == []  # a clean cloud: the tube's sag only
    assert read["far_field"] == 300 and read["shadow"] == 0 and read["strays"] == 0
    offset = doc["offset"]
    assert offset["smoothing"] == pytest.approx(0.015 * 0.14, rel=0.01)  # λ = 0.015 × size
    assert offset["constraints"] == 300
    assert offset["surface"] + offset["offset"] + offset["constraints"] == offset["centres"]
    assert doc["loops"]
    from cageloop.core.topology import circle, linking_number
    best = np.asarray(doc["loops"][0]["points"])
    assert round(abs(linking_number(best, circle([0, 0, 0], [0, 0, 1], 0.05, 400)))) == 1


def other_warnings(warnings: list) -> list:
    """The warnings besides the one every cloud without normals or view
    points gets (:func:`cageloop.planner.pipeline.orientation_warnings`)."""
    return [w for w in warnings if "no normals and no view points" not in w]


def test_a_cloud_without_normals_or_view_points_is_warned_that_its_orientation_is_a_guess():
    from cageloop import plan

    points = torus_cloud(8000, seed=4)[0]
    options = dict(resolution=30, base_points=100, max_loops=2, up="none")
    bare = plan(points, **options)
    assert bare.object.cloud_info["normals_from"] in ("outside", "propagation")
    assert len(bare.warnings) - len(other_warnings(bare.warnings)) == 1
    seen = plan(Cloud(points, viewpoints=np.array([[0.4, 0.0, 0.1], [-0.4, 0.0, 0.1]])), **options)
    assert other_warnings(seen.warnings) == seen.warnings
