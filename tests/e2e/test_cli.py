"""The command line contract of the design notes, on real plans: JSON
schema, exit codes, one-line errors, no partial output, byte-identical
repeat runs."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cageloop.cli.main import main
from cageloop.io.shapes import torus
from cageloop.stages.loops import LoopParams

FAST = ["--up", "none", "--resolution", "30", "--base-points", "150", "--quiet"]


def run_cli(*args):
    """Run the installed entry point in a subprocess: (code, stdout, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "cageloop", *args], capture_output=True, text=True, timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


def without_timings(text: str) -> dict:
    doc = json.loads(text)
    doc.pop("timings", None)
    return doc


def test_plan_writes_the_contracted_json(tmp_path):
    out = tmp_path / "plan.json"
    assert main(["plan", "torus", *FAST, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["schema"] == "cageloop.plan/3"
    assert doc["object"]["scale"] == 1.0
    assert doc["gripper"]["finger_radius"] == 0.0125 and doc["gripper"]["finger_length"] == 0.13
    assert 1 <= len(doc["loops"]) <= 10
    for loop in doc["loops"]:
        pts = np.asarray(loop["points"])
        assert pts.shape[1] == 3 and not np.allclose(pts[0], pts[-1])
        closed = np.vstack([pts, pts[:1]])
        assert abs(np.linalg.norm(np.diff(closed, axis=0), axis=1).sum() - loop["length"]) < 1e-5
    # best first: feasible grasps before infeasible ones, each group by score
    keys = [(not l["feasible"], l["score"]) for l in doc["loops"]]
    assert keys == sorted(keys)
    for loop in doc["loops"]:
        assert set(loop["score_terms"]) == {"centre", "tilt", "length", "stability", "support"}
        # the torus's loops are stable: the girth probe ran, no copy came back shorter
        probe = loop["stability_probe"]
        assert set(probe) == {"small", "girth", "half"}
        assert min(probe["small"] + probe["girth"]) >= 1 - LoopParams().probe_shortening
        assert np.asarray(loop["grasp"]["pose"]).shape == (4, 4)
        assert loop["margin"] is None  # measured only with --margins
    assert doc["options"]["margins"] is False and doc["options"]["min_margin"] is None


def test_plan_margins_are_measured_on_request(tmp_path):
    out = tmp_path / "plan.json"
    assert main(["plan", "torus", *FAST, "--margins", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["options"]["margins"] is True
    # the torus hole leaves 17.5 mm of slack: every loop reaches the largest step
    assert [l["margin"] for l in doc["loops"]] == [pytest.approx(0.48 * 0.0125)] * len(doc["loops"])
    assert "margins" in doc["timings"]


def test_same_command_and_seed_give_identical_json(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        assert main(["plan", "torus", *FAST, "--seed", "3", "--out", str(out)]) == 0
    assert without_timings(a.read_text()) == without_timings(b.read_text())
    # byte-identical up to the timings block, which comes last
    head = lambda p: p.read_text().split('"timings"')[0]
    assert head(a) == head(b)


def test_size_and_gripper_overrides_are_recorded(tmp_path):
    mesh = tmp_path / "torus.stl"
    torus(0.05, 0.02).export(mesh)
    out = tmp_path / "plan.json"
    assert main(["plan", str(mesh), "--size", "0.28", "--finger-radius", "0.01", "--finger-length", "0.12",
                 *FAST, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["object"]["scale"] == pytest.approx(2.0, rel=1e-6)
    assert doc["gripper"]["finger_radius"] == 0.01 and doc["gripper"]["finger_length"] == 0.12
    for loop in doc["loops"]:
        assert loop["length"] <= 4 * 0.12


def bad_inputs(tmp):
    garbage = tmp / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    nan_mesh = tmp / "nan.obj"
    nan_mesh.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    flat = tmp / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    huge = tmp / "huge.xyz"  # a sphere 1e300 across: squared distances overflow
    np.savetxt(huge, 1e300 * np.random.default_rng(0).normal(size=(2000, 3)))
    no_radius = tmp / "no_radius.toml"
    no_radius.write_text('name = "x"\nfinger_length = 0.1\n')
    return [
        ["plan", str(tmp / "missing.obj")],
        ["plan", str(garbage)],
        ["plan", str(nan_mesh)],
        ["plan", str(flat)],
        ["plan", "torus", "--size", "0"],
        ["plan", "torus", "--size", "-2"],
        ["plan", "torus", "--finger-radius", "-0.01"],
        ["plan", "torus", "--finger-length", "nan"],
        ["plan", "torus", "--resolution", "3"],
        ["plan", "torus", "--resolution", "999"],
        ["plan", "torus", "--base-points", "0"],
        ["plan", "torus", "--gripper", "no-such-hand"],
        ["plan", "torus", "--resolution", "lots"],
        ["plan", "torus", "--min-margin", "0.01"],  # above 0.48 r = 6 mm: never measured
        ["plan", "torus", "--min-margin", "-0.001"],
        ["plan", "torus", "--min-margin", "nan"],
        ["plan", "torus", "--table-height", "nan"],
        ["plan", "torus", "--table-height", "low"],
        ["plan", "torus", "--table-height", "auto"],  # a mesh: no table to find
        ["plan", "torus", "--scan-clearance", "-0.001"],
        ["plan", "torus", "--scan-clearance", "inf"],
        ["plan", "torus", "--clearance", "-0.001"],
        ["plan", "torus", "--clearance", "nan"],
        ["plan", "torus", "--clearance", "1"],  # no loop of at most 4h keeps 1 m
        ["plan", "torus", "--clearance", "0.002", "--scan-clearance", "0.002"],
        ["plan", "torus", "--out", str(tmp / "no" / "such" / "dir.json")],
        ["plan", str(huge)],
        ["plan", "torus", "--size", "1e9"],
        ["plan", "torus", "--size", "1e-5"],  # 10 µm: below r / 100, no S_r on the grid
        ["plan", "torus", "--table-height", "0.5"],  # above the whole 40 mm torus
        ["plan", "torus", "--gripper", str(no_radius)],
        ["plan", "torus", "--png", str(tmp / "figure.jpg")],
        ["scan", "torus", "--out", str(tmp / "x.ply"), "--seed", "-3"],
        ["scan", "sphere", "--out", str(tmp / "x.ply"), "--stride", "64"],
        ["plan"],
        ["fly"],
    ]


def test_bad_input_ends_in_one_line_and_exit_2(tmp_path):
    for args in bad_inputs(tmp_path):
        code, out, err = run_cli(*args, *(["--out", str(tmp_path / "x.json")] if "--out" not in args and args[:1] == ["plan"] and len(args) > 1 else []))
        assert code == 2, (args, code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cageloop: error:"), (args, err)
        assert "Traceback" not in err
        assert not (tmp_path / "x.json").exists()


def test_the_api_to_json_is_exactly_the_cli_output(tmp_path):
    import cageloop

    out = tmp_path / "plan.json"
    assert main(["plan", "torus", *FAST, "--out", str(out)]) == 0
    api = cageloop.plan("torus", resolution=30, base_points=150, up="none").to_json()
    assert api.split('"timings"')[0] == out.read_text().split('"timings"')[0]


def test_outputs_that_would_overwrite_the_input_or_each_other_are_refused(tmp_path):
    """--out naming the input file, or --out and --png naming one file, end
    in exit 2 before any work: the input is left as it was, no file made."""
    mesh = tmp_path / "torus.stl"
    torus(0.05, 0.02).export(mesh)
    before = mesh.read_bytes()
    cases = [
        (["plan", str(mesh), "--out", str(mesh)], "is the input file"),
        (["plan", "torus", "--out", str(tmp_path / "a.json"), "--png", str(tmp_path / "a.json")], "both name"),
        (["plan", "torus", "--out", ""], "empty"),
    ]
    for args, words in cases:
        code, out, err = run_cli(*args, "--quiet")
        assert code == 2 and words in err and len(err.strip().splitlines()) == 1, (args, err)
    assert mesh.read_bytes() == before and not (tmp_path / "a.json").exists()
    plan_json = tmp_path / "p.json"
    assert main(["plan", "torus", *FAST, "--out", str(plan_json)]) == 0
    code, _, err = run_cli("view", str(plan_json), "--png", str(plan_json))
    assert code == 2 and "is the input file" in err
    json.loads(plan_json.read_text())  # still the plan


def test_a_reader_that_closes_stdout_early_ends_the_command_quietly():
    """``cageloop plan torus | head -c 0``: exit 141 as Unix tools, no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "cageloop", "plan", "torus", *FAST], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the plan is written
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=600) == 141 and err == ""


def test_an_object_in_millimetres_is_warned_about(tmp_path, capsys):
    """A 130 mm torus in a file in millimetres reads as 130 m across: the
    hand (4h = 0.52 m) wraps no loop round it, and the warning says which
    --size makes it metres; read at that size it has loops and no warning."""
    path = tmp_path / "torus_mm.stl"
    torus(0.05, 0.015).apply_scale(1000.0).export(path)
    out = tmp_path / "plan.json"
    assert main(["plan", str(path), "--up", "none", "--resolution", "30", "--base-points", "100", "--out", str(out)]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if line.startswith("cageloop: warning: ")]
    assert len(warned) == 1 and "130 m across" in warned[0] and "--size 0.13" in warned[0]
    doc = json.loads(out.read_text())
    assert doc["loops"] == [] and doc["warnings"] == [warned[0][len("cageloop: warning: "):]]
    assert main(["plan", str(path), "--up", "none", "--size", "0.13", "--resolution", "30", "--base-points", "100",
                 "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["loops"] and doc["warnings"] == []


def test_an_object_smaller_than_the_finger_is_warned_about():
    """A 10 mm sphere (a 10 cm one in a file in centimetres) is less than the
    BH8's finger radius, 12.5 mm, across."""
    import cageloop
    from cageloop.io.shapes import sphere

    plan = cageloop.plan(sphere(0.005), resolution=30, base_points=50)
    assert len(plan.warnings) == 1 and "10 mm across, less than the finger radius (12.5 mm)" in plan.warnings[0]
