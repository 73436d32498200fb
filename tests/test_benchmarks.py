"""Geometry helpers of the benchmark scripts, checked against closed forms
(the benchmarks' tables are only as right as these)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cageloop.shapes import torus
from cageloop.topology import circle

NOISE_SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "noise.py"


@pytest.fixture(scope="module")
def noise_bench():
    """benchmarks/noise.py as a module."""
    spec = importlib.util.spec_from_file_location("noise_bench", NOISE_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_meridian_loop_wraps_the_tube_of_a_torus(noise_bench):
    """A circle of radius 30 mm round the tube (core radius 50 mm, tube
    20 mm) in the plane y = 0 wraps one 40 mm disc of the section; the
    other disc, at x = −50 mm, lies outside the loop."""
    mesh = torus(0.05, 0.02)
    loop = circle((0.05, 0.0, 0.0), (0.0, 1.0, 0.0), 0.03)
    width, length = noise_bench.wrapped_section(mesh, loop)
    assert width == pytest.approx(0.04, abs=3e-4)
    assert length == pytest.approx(0.04, abs=3e-4)


def test_a_loop_round_a_bar_gives_its_two_widths(noise_bench):
    """A bar 10 × 30 × 200 mm cut by the plane of a loop round its middle:
    the section inside the loop is the 10 × 30 mm rectangle."""
    bar = trimesh.creation.box(extents=(0.01, 0.03, 0.2))
    loop = circle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.03)
    width, length = noise_bench.wrapped_section(bar, loop)
    assert width == pytest.approx(0.01, abs=1e-6)
    assert length == pytest.approx(0.03, abs=1e-6)


def test_a_loop_that_wraps_nothing_gives_nan(noise_bench):
    """A circle beside the bar encloses none of its section."""
    bar = trimesh.creation.box(extents=(0.01, 0.03, 0.2))
    loop = circle((0.1, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02)
    assert all(math.isnan(v) for v in noise_bench.wrapped_section(bar, loop))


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
    plan = noise_bench.cageloop.plan(mesh, seed=0, gravity=(0, 0, -1))
    cell = noise_bench.where_in(plan, plan.loops[0].points, "torus", (), size)
    assert cell.startswith("1 (")
    assert noise_bench.probe_shortening(plan.loops[0].probe) < 0.004
    outside = max(plan.unstable, key=lambda l: l.length)
    assert outside.length == pytest.approx(4 * 0.05 + 2 * math.pi * (0.02 + 0.0125), rel=0.01)
    assert noise_bench.where_in(plan, outside.points, "torus", (), size).startswith("dropped (")
    far = circle((0.0, 0.0, 0.2), (0.0, 0.0, 1.0), 0.01)
    assert noise_bench.where_in(plan, far, "torus", (), size) == "–"


def test_probe_shortening_is_the_shortest_copy_of_the_probes_that_ran(noise_bench):
    probe = {"small": (1.002, 0.999), "girth": (1.01, 0.982), "half": None, "stable": True}
    assert noise_bench.probe_shortening(probe) == pytest.approx(0.018)
    probe = {"small": (1.003, 1.001), "girth": None, "half": None, "stable": False}
    assert noise_bench.probe_shortening(probe) == pytest.approx(-0.001)


def test_check_from_resampled_reaches_every_plan_of_the_benchmark(noise_bench, monkeypatch, capsys):
    """--check-from-resampled plans with LoopParams.check_from_resampled on,
    and only while the benchmark runs (one clean torus plan, --seed-spread)."""
    import cageloop.loops

    seen = []
    real = cageloop.loops.find_loops

    def recording(space, bases, finger_length, params=None, **kw):
        seen.append(params.check_from_resampled)
        return real(space, bases, finger_length, params, **kw)

    monkeypatch.setattr(noise_bench.importlib.import_module("cageloop.pipeline"), "find_loops", recording)
    assert noise_bench.main(["--check-from-resampled", "--seed-spread", "--models", "torus", "--seeds", "0"]) == 0
    assert seen == [True]
    assert noise_bench.main(["--seed-spread", "--models", "torus", "--seeds", "0"]) == 0
    assert seen == [True, False]
    assert "torus" in capsys.readouterr().out


def test_free_space_is_on_while_the_benchmark_runs_and_only_then(noise_bench, monkeypatch):
    """--free-space fits every scan with cageloop.load.FREE_SPACE on, and
    restores the default (None: only scans that record their table)."""
    import cageloop.load

    seen = []
    monkeypatch.setattr(noise_bench, "run", lambda args: seen.append(cageloop.load.FREE_SPACE) or 0)
    assert noise_bench.main(["--free-space", "--seed-spread"]) == 0
    assert noise_bench.main(["--seed-spread"]) == 0
    assert seen == [True, None] and cageloop.load.FREE_SPACE is None


def test_tables_name_the_library_versions_they_were_measured_with(noise_bench):
    import numpy

    text = noise_bench.library_versions(("numpy", "no-such-distribution-here"))
    assert text == f"numpy {numpy.__version__}, no-such-distribution-here not installed"
    assert [part.split()[0] for part in noise_bench.library_versions().split(", ")] == list(noise_bench.MEASURED_WITH)


def test_rows_are_written_per_seed_without_loops_or_clouds(noise_bench, tmp_path):
    """--rows: one JSON row per run with its seed; the arrays (best loop,
    cloud) are left out and numpy floats become plain numbers."""
    import json

    rows = [{"model": "torus", "input": "mesh", "seed": 3, "d_best": np.float64(0.0125), "loops": 10,
             "best": np.zeros((5, 3)), "cloud": np.zeros((7, 3)), "length": float("nan")}]
    path = tmp_path / "rows.json"
    noise_bench.write_rows(rows, str(path))
    back = json.loads(path.read_text())
    assert len(back) == 1 and set(back[0]) == {"model", "input", "seed", "d_best", "loops", "length"}
    assert back[0]["d_best"] == 0.0125 and back[0]["seed"] == 3 and math.isnan(back[0]["length"])


def test_perturbed_meshes_move_along_their_normals_by_the_rms_asked(noise_bench):
    """--perturb's field: the RMS displacement over the vertices is the one
    asked, each vertex moves along its normal, the same seed gives the same
    mesh, and the field is smooth (neighbours 2 mm apart on a 50 mm sphere
    move alike: a tenth of the RMS apart on average, where a field drawn
    vertex by vertex would put them more than the RMS apart)."""
    from cageloop.shapes import sphere

    mesh = sphere(0.05)
    out, largest = noise_bench.perturbed(mesh, 0.0005, seed=3)
    move = out.vertices - mesh.vertices
    along = np.einsum("ij,ij->i", move, mesh.vertex_normals)
    assert np.sqrt((along ** 2).mean()) == pytest.approx(0.0005, rel=1e-9)
    assert np.allclose(move, along[:, None] * mesh.vertex_normals)
    assert largest == pytest.approx(np.abs(along).max()) and largest > 0.0005
    assert np.array_equal(noise_bench.perturbed(mesh, 0.0005, seed=3)[0].vertices, out.vertices)
    a, b = mesh.edges_unique.T
    assert np.linalg.norm(mesh.vertices[a] - mesh.vertices[b], axis=1).max() < 0.0025
    assert np.abs(along[a] - along[b]).mean() < 0.2 * 0.0005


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
    from cageloop.cloud import Cloud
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


@pytest.fixture(scope="module")
def plan_bench():
    """benchmarks/plan.py as a module."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "plan.py"
    spec = importlib.util.spec_from_file_location("plan_bench", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_plan_benchmark_reads_the_port_s_total_from_its_last_line(plan_bench):
    output = "loading...\n{\"model\": \"x\", \"t_offset\": 0.1, \"t_total\": 3.25}\n\n"
    assert plan_bench.port_seconds(output) == 3.25
    with pytest.raises(ValueError):
        plan_bench.port_seconds("")


def test_the_plan_benchmark_says_why_the_port_is_not_run(plan_bench, tmp_path):
    assert "--no-baseline" in plan_bench.baseline_missing(True)
    absent = tmp_path / "scipy_port.py"
    assert str(absent) in plan_bench.baseline_missing(False, absent)
    absent.write_text("")
    assert plan_bench.baseline_missing(False, absent) == ""


def test_the_port_plans_a_bundled_shape_from_an_obj_at_its_own_size(plan_bench, tmp_path):
    """The torus case gives the port the bundled torus as an OBJ file,
    scaled to its own longest extent (0.14 m: core 0.05 m, tube 0.02 m),
    and the port's command passes the case's finger radius and resolution."""
    path, size = plan_bench.port_mesh(plan_bench.CASES["torus-50"], tmp_path)
    assert path.suffix == ".obj" and path.is_file()
    assert size == pytest.approx(0.14, rel=1e-3)
    assert trimesh.load(path, force="mesh").extents.max() == pytest.approx(size)
    command = plan_bench.port_command(path, size, 0.0125, 50, Path("/somewhere/scipy_port.py"))
    assert "size=" in command[-1] and "r=0.0125" in command[-1] and "res=50" in command[-1]
    assert "'/somewhere'" in command[-1]
