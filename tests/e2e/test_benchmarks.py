"""The benchmark scripts' plans: the noise benchmark's seed spread and
verdicts on the torus, its tuning options in a run, and a clearance that
keeps Fertility's best loop under noise."""

import math

import pytest
import trimesh

from cageloop.core.topology import circle





def test_the_torus_best_loop_is_the_same_meridian_for_every_seed(noise_bench):
    """--seed-spread on the benchmark torus (core 0.05 m, tube 0.02 m): every
    seed's best loop is a meridian of the offset torus, 2π(0.02 + r) long,
    wrapping the 40 mm tube, and two seeds' best loops (turned onto each
    other about the axis) lie within 0.01 of the size."""
    spread = noise_bench.seed_spread("torus", [0, 1])
    assert spread["missing"] == 0
    assert spread["pairs"][0] < 0.01
    for length in spread["lengths"]:
        assert length == pytest.approx(2 * math.pi * (0.02 + 0.0125), rel=0.01)
    for width, long_side in spread["wraps"]:
        assert width == pytest.approx(0.04, abs=1e-3) and long_side == pytest.approx(0.04, abs=1e-3)


def test_verdicts_find_a_torus_loop_in_its_plan_and_among_the_dropped(noise_bench):
    """--verdicts on the benchmark torus: its best loop (a meridian) is rank 1
    of its own plan with no probe copy shorter by the probe's threshold,
    the longest dropped loop (round both tube sections in one plane,
    4 × 50 mm + 2π(a + r) long: a girth maximum) is found among the
    dropped loops, and a circle far from every loop is found nowhere."""
    mesh = noise_bench.model("torus")[0]
    size = float(mesh.extents.max())
    plan = noise_bench.cageloop.plan(mesh, seed=0, gravity=(0, 0, -1), up="none")
    cell = noise_bench.where_in(plan, plan.loops[0].points, "torus", (), size)
    assert cell.startswith("1 (")
    assert noise_bench.probe_shortening(plan.loops[0].probe) < 0.004
    outside = max(plan.unstable, key=lambda l: l.length)
    assert outside.length == pytest.approx(4 * 0.05 + 2 * math.pi * (0.02 + 0.0125), rel=0.01)
    assert noise_bench.where_in(plan, outside.points, "torus", (), size).startswith("dropped (")
    far = circle((0.0, 0.0, 0.2), (0.0, 0.0, 1.0), 0.01)
    assert noise_bench.where_in(plan, far, "torus", (), size) == "–"


def test_the_benchmark_runs_with_the_tuning_options(noise_bench, capsys):
    """One clean torus plan (--seed-spread) with both tuning options on."""
    argv = ["--check-from-resampled", "--free-space", "--seed-spread", "--models", "torus", "--seeds", "0"]
    assert noise_bench.main(argv) == 0
    assert "torus" in capsys.readouterr().out


def test_with_a_clearance_fertilitys_noisy_cloud_keeps_the_clean_meshs_best_loop(noise_bench):
    """Fertility at 0.20 m, seed 2, the benchmark's cloud at noise 0.01 of
    the size: at r alone the clean mesh's best loop threads a passage with
    2–3 mm of slack, which the cloud's fit narrows, and the cloud's best
    loop was another, 0.19 of the size away (docs/results/noise.md). With 4 mm of
    clearance for both plans no loop needs that passage, and the cloud's
    best loop is within 0.05 of the size of the mesh's (the bound of
    benchmarks/noise.py). The cloud keeps 4 mm less a quarter of its
    estimated noise (plan.CLEARANCE_PER_NOISE), and each loop of both plans
    is at least r plus the clearance used, less one voxel, from the true
    mesh."""
    import cageloop
    from cageloop.io.clouds import Cloud
    from conftest import model_path

    model_path("fertility.obj")
    mesh, _, up, _ = noise_bench.model("fertility")
    gravity = tuple(-u for u in up)
    clean = cageloop.plan(mesh, seed=2, gravity=gravity, clearance=0.004)
    noisy = cageloop.plan(Cloud(noise_bench.noisy_cloud(mesh, 0.01, 2)), seed=2, gravity=gravity, clearance=0.004)
    size = float(mesh.extents.max())
    planes = noise_bench.symmetry_planes("fertility")
    apart = noise_bench.loop_apart("fertility", noisy.loops[0].points, clean.loops[0].points, planes, size)
    assert apart <= 0.05
    noise = noisy.object.cloud_info["noise"]
    assert clean.offset.r == pytest.approx(clean.gripper.finger_radius + 0.004)
    assert noisy.offset.r == pytest.approx(noisy.gripper.finger_radius + 0.004 - 0.25 * noise)
    for plan in (clean, noisy):
        need = plan.offset.r - plan.space.spacing
        assert min(trimesh.proximity.closest_point(mesh, l.points)[1].min() for l in plan.loops) >= need
