"""``cageloop batch``: many objects through the real command line, on local
Ray and on the process pool; resume, failures, bad input, Ctrl-C."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
import trimesh

import cageloop
from cageloop.cli.batch import BatchOptions, Job, finished_plan, job_id
from cageloop.planner.hands import load_gripper

FAST = ["--up", "none", "--resolution", "24", "--base-points", "60"]
FAST_KWARGS = dict(resolution=24, base_points=60, up="none")
# a subprocess that cannot import Ray, as on a machine without it
NO_RAY = ["-c", "import sys; sys.modules['ray'] = None\nfrom cageloop.cli.main import main; sys.exit(main(sys.argv[1:]))"]


def run_cli(*args, python_args=("-m", "cageloop")):
    """The command line in a subprocess: (code, stdout, stderr)."""
    proc = subprocess.run([sys.executable, *python_args, *args], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def summary_rows(folder):
    with open(folder / "summary.csv", newline="") as handle:
        return {row["id"]: row for row in csv.DictReader(handle)}


def plan_files(folder):
    """{file name: text} of the plans in `folder`."""
    return {p.name: p.read_text() for p in sorted(folder.glob("*.json"))}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A folder with one good mesh (a box) and one corrupt PLY, and the
    command-line inputs: the two bundled shapes and that folder."""
    folder = tmp_path_factory.mktemp("objects")
    trimesh.creation.box((0.06, 0.05, 0.04)).export(folder / "box.stl")
    (folder / "broken.ply").write_bytes(bytes(range(256)) * 4)  # does not even start with 'ply'
    (folder / "notes.md").write_text("not an object: a folder contributes its object files only\n")
    return folder, ["torus", "sphere", str(folder)]


def run_batch_once(tmp_path_factory, inputs, name, *options):
    folder, args = inputs
    out = tmp_path_factory.mktemp(name) / "out"  # created by the batch
    code, stdout, stderr = run_cli("batch", *args, "--out", str(out), *FAST, "--quiet", *options)
    return {"out": out, "code": code, "stdout": stdout, "stderr": stderr,
            "rows": summary_rows(out) if out.is_dir() else {}, "plans": plan_files(out) if out.is_dir() else {}}


@pytest.fixture(scope="module")
def ray_run(tmp_path_factory, inputs):
    pytest.importorskip("ray", reason="the Ray backend needs ray (pip install 'cageloop[ray]')")
    return run_batch_once(tmp_path_factory, inputs, "ray", "--backend", "ray", "--workers", "2")


@pytest.fixture(scope="module")
def process_run(tmp_path_factory, inputs):
    return run_batch_once(tmp_path_factory, inputs, "process", "--backend", "process")


def box_id(inputs):
    return job_id(str((inputs[0] / "box.stl")))


def check_batch(run, inputs):
    """What every backend's run of `inputs` writes and prints."""
    assert run["code"] == 0, run["stderr"]
    # --quiet, and no worker's output or traceback; Ray may log once that it made its
    # local cluster's token (~/.ray/auth_token): a line of Ray's own, '[date I pid] file.cc:N: ...'
    assert not [l for l in run["stderr"].splitlines() if not re.match(r"\[[^]]*\] \w+\.cc:\d+: ", l)]
    out, box, broken = run["out"], box_id(inputs), job_id(str((inputs[0] / "broken.ply")))
    assert set(run["plans"]) == {"torus.json", "sphere.json", f"{box}.json"}
    for text in run["plans"].values():
        doc = json.loads(text)
        assert doc["schema"] == "cageloop.plan/3" and doc["loops"] and "timings" not in doc
    rows = run["rows"]
    assert list(rows) == sorted(rows, key=lambda i: rows[i]["source"])  # the order of gather: by source
    assert {i: rows[i]["status"] for i in rows} == {"torus": "ok", "sphere": "ok", box: "ok", broken: "failed"}
    assert "not a valid PLY file" in rows[broken]["message"] and rows[broken]["loops"] == ""
    failure = json.loads((out / "failed" / f"{broken}.json").read_text())
    assert failure["source"] == str((inputs[0] / "broken.ply")) and "not a valid PLY" in failure["error"]
    torus, torus_plan = rows["torus"], json.loads(run["plans"]["torus.json"])
    assert int(torus["loops"]) == len(torus_plan["loops"]) >= 1 and float(torus["seconds"]) > 0
    assert int(torus["feasible_loops"]) == sum(l["feasible"] for l in torus_plan["loops"])
    assert float(torus["best_length_m"]) == torus_plan["loops"][0]["length"]
    header, values = run["stdout"].splitlines()[:2]
    assert header.split()[:4] == ["objects", "planned", "skipped", "failed"]
    assert values.split()[:4] == ["4", "3", "0", "1"]
    assert f"failed: {broken}" in run["stdout"]


def test_ray_batch_plans_every_object_and_records_the_broken_one(ray_run, inputs):
    check_batch(ray_run, inputs)


def test_process_pool_batch_plans_every_object_and_records_the_broken_one(process_run, inputs):
    check_batch(process_run, inputs)


def test_a_batch_plan_is_the_plan_of_cageloop_plan(process_run):
    direct = cageloop.plan("torus", **FAST_KWARGS).to_json(timings=False)
    assert process_run["plans"]["torus.json"] == direct


def test_ray_and_process_pool_write_identical_plans(ray_run, process_run):
    assert ray_run["plans"] == process_run["plans"]


def test_a_second_run_skips_the_plans_and_retries_the_failure(ray_run, inputs):
    out = ray_run["out"]
    before = {name: (out / name).stat().st_mtime_ns for name in ray_run["plans"]}
    folder, args = inputs
    code, stdout, stderr = run_cli("batch", *args, "--out", str(out), *FAST, "--quiet", "--backend", "ray")
    assert code == 0, stderr
    assert {name: (out / name).stat().st_mtime_ns for name in before} == before  # not rewritten
    rows = summary_rows(out)
    assert sorted(r["status"] for r in rows.values()) == ["failed", "skipped", "skipped", "skipped"]
    for i, row in rows.items():  # rebuilt from the plan files, seconds kept from the first run
        if row["status"] == "skipped":
            assert row == {**ray_run["rows"][i], "status": "skipped"}
    assert stdout.splitlines()[1].split()[:4] == ["4", "0", "3", "1"]


def test_resume_plans_again_when_the_options_differ(process_run, inputs):
    hand, out = load_gripper("bh8-282"), process_run["out"]
    torus = Job("torus", "torus")
    same = BatchOptions(**FAST_KWARGS)
    assert finished_plan(out, torus, same, hand) is not None
    for other in (BatchOptions(resolution=24, base_points=60, seed=1), BatchOptions(resolution=25, base_points=60),
                  BatchOptions(**FAST_KWARGS, size=0.3), BatchOptions(**FAST_KWARGS, max_loops=3)):
        assert finished_plan(out, torus, other, hand) is None
    assert finished_plan(out, torus, same, hand.with_overrides(0.01, None)) is None  # another finger
    assert finished_plan(out, Job("torus", "sphere"), same, hand) is None  # another source under that id


def test_without_ray_the_process_pool_plans_and_says_so(tmp_path):
    (tmp_path / "list.txt").write_text("# objects of this test\n\nsphere\n")
    out = tmp_path / "out"
    code, stdout, stderr = run_cli("batch", str(tmp_path / "list.txt"), "--out", str(out), *FAST, python_args=NO_RAY)
    assert code == 0, stderr
    assert stderr.startswith("cageloop: Ray is not installed: planning on 1 local processes")
    assert len(stderr.splitlines()) == 1
    assert summary_rows(out)["sphere"]["status"] == "ok"


def test_address_without_ray_is_bad_input(tmp_path):
    code, stdout, stderr = run_cli("batch", "torus", "--out", str(tmp_path / "out"), "--address", "auto",
                                   python_args=NO_RAY)
    assert code == 2 and stdout == ""
    assert stderr == "cageloop: error: address needs Ray, which is not installed: pip install 'cageloop[ray]'\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["empty folder", "glob matching nothing", "out is a file", "bad option",
                                  "unknown shape"])
def test_bad_input_exits_2_with_one_line(tmp_path, case):
    (tmp_path / "empty").mkdir()
    (tmp_path / "file.txt").write_text("torus\n")
    args = {"empty folder": [str(tmp_path / "empty")],
            "glob matching nothing": [str(tmp_path / "*.obj")],
            "out is a file": ["torus", "--out", str(tmp_path / "file.txt")],
            "bad option": ["torus", "--resolution", "3"],
            "unknown shape": ["teapot"]}[case]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    code, stdout, stderr = run_cli("batch", *args)
    assert code == 2 and stdout == ""
    assert stderr.startswith("cageloop: error: ") and len(stderr.splitlines()) == 1
    assert "Traceback" not in stderr
    assert not (tmp_path / "out").exists()


def test_ctrl_c_exits_130_and_leaves_no_partial_file(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cageloop", "batch", "mug", "torus", "sphere", "--resolution", "70",
                             "--out", str(out), "--backend", "process"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True,
                            start_new_session=True,  # its own group, as a terminal's Ctrl-C reaches
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(3.0)  # started, and still planning (three objects at 70³ take several seconds each)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and stderr == "cageloop: interrupted\n"
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]  # no temporary file
