"""Hostile input ends with one clear line and exit code 2 before any work.

Non-regular files as input (a FIFO would block forever), links that are
broken or loop, other formats under a mesh's name, clouds whose headers
declare more than the reader allocates, outputs that are devices, and a
gripper file that is missing."""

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


def test_a_missing_gripper_file_is_named_as_a_missing_file():
    one_line(cageloop("plan", "torus", "--gripper", "no/such/hand.toml", timeout=60), "no such file")
