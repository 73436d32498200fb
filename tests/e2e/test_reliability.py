"""Faults of whole plans end with one clear line: an output that is a link,
a standard output that fails or closes; and plans are byte-identical
across runs and thread counts."""

import os
import subprocess
import sys


def cageloop(*args, cwd=None, timeout=120, **kwargs):
    return subprocess.run([sys.executable, "-m", "cageloop", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, **kwargs)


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
