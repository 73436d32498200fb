"""Hostile input and faults end with one clear line and exit code 2.

Non-regular files as input (a FIFO would block forever), links that are
broken or loop, other formats under a mesh's name, clouds whose headers
declare more than the reader allocates, outputs that are devices or links,
and a standard output that fails."""

import os
import struct
import subprocess
import sys

import pytest


def cageloop(*args, cwd=None, timeout=120, **kwargs):
    return subprocess.run([sys.executable, "-m", "cageloop", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, **kwargs)


def one_line(run, words):
    assert run.returncode == 2, (run.returncode, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cageloop: error:"), run.stderr
    assert words in lines[0], lines[0]


def test_a_fifo_as_input_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "object.obj"
    os.mkfifo(fifo)
    one_line(cageloop("plan", str(fifo), timeout=60), "FIFO")


@pytest.mark.parametrize("make, words", [
    (lambda d: (d / "a.obj").symlink_to(d / "b.obj") or (d / "b.obj").symlink_to(d / "a.obj"),
     "too many levels of symbolic links"),
    (lambda d: (d / "a.obj").symlink_to(d / "missing.obj"), "broken symbolic link"),
])
def test_links_that_lead_nowhere_are_named(tmp_path, make, words):
    make(tmp_path)
    one_line(cageloop("plan", str(tmp_path / "a.obj")), words)


@pytest.mark.parametrize("name, data, words", [
    ("gz.ply", b"\x1f\x8b\x08\x00" + bytes(200), "gzip archive"),
    ("picture.obj", b"\x89PNG\r\n\x1a\n" + bytes(200), "PNG image"),
    ("random.obj", bytes(range(256)) * 8, "binary data"),
    ("random.off", b"OFF\n" + bytes(300), "binary data"),
])
def test_other_formats_under_a_mesh_s_name_say_what_they_are(tmp_path, name, data, words):
    (tmp_path / name).write_bytes(data)
    one_line(cageloop("plan", str(tmp_path / name)), words)


def _pcd(points: int, body: bytes) -> bytes:
    header = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {points}\n"
              f"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA binary_compressed\n")
    return header.encode() + body


@pytest.mark.parametrize("points, body, words", [
    (15_000_000, struct.pack("<II", 100, 15_000_000 * 12) + bytes(100), "more than LZF can expand to"),
    (4_000_000_000, struct.pack("<II", 100, 0) + bytes(100), "more than the 20,000,000"),
])
def test_a_compressed_cloud_cannot_claim_more_than_it_holds(tmp_path, points, body, words):
    path = tmp_path / "bomb.pcd"
    path.write_bytes(_pcd(points, body))
    one_line(cageloop("plan", str(path), timeout=60), words)


def test_a_ply_declaring_too_many_vertices_is_refused(tmp_path):
    path = tmp_path / "huge.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 900000000\nproperty float x\n"
                     b"property float y\nproperty float z\nend_header\n" + bytes(120))
    one_line(cageloop("plan", str(path), timeout=60), "900,000,000 vertices")


def test_a_device_as_output_is_refused_before_any_work(tmp_path):
    run = cageloop("plan", "torus", "--resolution", "30", "--out", "/dev/null", timeout=60)
    one_line(run, "not a regular file")
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


def test_a_link_as_output_is_followed_and_kept(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "plan.json"
    link.symlink_to(target)
    run = cageloop("plan", "torus", "--resolution", "30", "--out", str(link), timeout=300)
    assert run.returncode == 0, run.stderr
    assert link.is_symlink() and target.read_text().startswith("{")


def test_a_full_standard_output_ends_with_one_line(tmp_path):
    with open("/dev/full", "w") as full:
        run = subprocess.run([sys.executable, "-m", "cageloop", "plan", "torus", "--resolution", "30"],
                             stdout=full, stderr=subprocess.PIPE, text=True, timeout=300)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "cageloop: error: cannot write to standard output: No space left on device (use --out FILE)"]


def test_a_closed_standard_output_ends_with_one_line():
    run = subprocess.run([sys.executable, "-c", "import sys; sys.stdout = None; from cageloop.cli.main import main; "
                          "sys.exit(main(['plan', 'torus', '--resolution', '30']))"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "cageloop: error: cannot write to standard output: it is closed (use --out FILE)"]


def test_a_missing_gripper_file_is_named_as_a_missing_file():
    one_line(cageloop("plan", "torus", "--gripper", "no/such/hand.toml", timeout=60), "no such file")


def test_plans_are_byte_identical_across_runs_and_thread_counts(tmp_path):
    """The same input, options and seed give the same JSON (timings aside)
    with 1 and 2 Rust threads and across runs."""
    import json

    docs = []
    for threads in ("1", "2", "2"):
        out = tmp_path / f"plan-{threads}-{len(docs)}.json"
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        run = cageloop("plan", "mug", "--resolution", "40", "--seed", "3", "--out", str(out), env=env, timeout=600)
        assert run.returncode == 0, run.stderr
        doc = json.loads(out.read_text())
        doc.pop("timings", None)
        docs.append(json.dumps(doc, sort_keys=True))
    assert docs[0] == docs[1] == docs[2]
