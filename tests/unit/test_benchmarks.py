"""Geometry helpers of the benchmark scripts, checked against closed forms
(the benchmarks' tables are only as right as these), and the tuning every
plan of a benchmark takes."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cageloop.core.topology import circle
from cageloop.io.shapes import torus
from conftest import BENCHMARKS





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


def test_probe_shortening_is_the_shortest_copy_of_the_probes_that_ran(noise_bench):
    probe = {"small": (1.002, 0.999), "girth": (1.01, 0.982), "half": None, "stable": True}
    assert noise_bench.probe_shortening(probe) == pytest.approx(0.018)
    probe = {"small": (1.003, 1.001), "girth": None, "half": None, "stable": False}
    assert noise_bench.probe_shortening(probe) == pytest.approx(-0.001)


def test_the_tuning_options_become_the_tuning_of_the_plans(noise_bench):
    """--check-from-resampled and --free-space give the plans'
    cageloop.Tuning; without them it is the planner's default."""
    import cageloop

    args = noise_bench.parse_args(["--check-from-resampled", "--free-space"])
    tuning = noise_bench.plan_tuning(args.check_from_resampled, args.free_space)
    assert tuning.loops.check_from_resampled and tuning.free_space is True
    args = noise_bench.parse_args([])
    assert noise_bench.plan_tuning(args.check_from_resampled, args.free_space) == cageloop.Tuning()


def plan_calls_without_tuning(path: Path) -> list:
    """Lines of `path` where cageloop.plan is called, or made a
    functools.partial of, without a ``tuning`` keyword."""
    tree = ast.parse(path.read_text())
    is_plan = lambda node: ast.unparse(node) == "cageloop.plan"  # noqa: E731
    missing = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        partial = ast.unparse(node.func) == "functools.partial" and node.args and is_plan(node.args[0])
        if (is_plan(node.func) or partial) and "tuning" not in {k.arg for k in node.keywords}:
            missing.append(node.lineno)
    return missing


@pytest.mark.parametrize("script", ["noise.py", "grasp_success.py"])
def test_every_plan_of_a_benchmark_takes_its_tuning(script):
    assert plan_calls_without_tuning(BENCHMARKS / script) == []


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
    from cageloop.io.shapes import sphere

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
