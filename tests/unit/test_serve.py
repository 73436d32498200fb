"""cageloop serve without a server: its options are the planner's, and a
missing FastAPI or a bad setting ends with one line."""

import inspect
import os
import subprocess
import sys

import pytest


def environment(**extra) -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), **extra)


# ---------------------------------------------------------------- without a server


def test_the_network_options_are_the_planners():
    """Every option a request may give is a parameter of cageloop.plan
    (but ``frame``, of Plan.to_json); the server's files and terminal
    (obstacles, progress) are not among them."""
    from cageloop.cli.serve import OPTIONS
    from cageloop.planner.pipeline import Plan, plan

    parameters = set(inspect.signature(plan).parameters)
    assert set(OPTIONS) - {"frame"} <= parameters
    assert not {"obstacles", "progress", "source"} & set(OPTIONS)
    assert "frame" in inspect.signature(Plan.to_json).parameters


def test_serve_without_fastapi_says_what_to_install():
    code = ("import sys; sys.modules['fastapi'] = None\n"
            "from cageloop.cli.main import main\nsys.exit(main(['serve']))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment(),
                          timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "install cageloop[serve]" in lines[0], done.stderr


@pytest.mark.parametrize("option, value, words", [
    ("--workers", "0", "workers"), ("--queue", "-1", "queue"), ("--timeout", "0", "timeout"),
    ("--max-request-mb", "-1", "max-request-mb"), ("--max-resolution", "2", "max-resolution"),
    ("--port", "70000", "port")])
def test_a_bad_setting_ends_with_one_line_and_exit_2(option, value, words):
    done = subprocess.run([sys.executable, "-m", "cageloop", "serve", option, value], capture_output=True,
                          text=True, env=environment(), timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr
