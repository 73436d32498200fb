"""Ctrl-C and SIGTERM end a command at once (cageloop.cli.interrupt): exit
130 or 143, one line on stderr, and no output file or temporary file left,
whether the signal comes while the libraries load or while a plan runs."""

import signal
import subprocess
import sys
import time

import pytest

COMMAND = [sys.executable, "-m", "cageloop", "plan", "mug", "--gripper", "bh8-282", "--resolution", "80"]  # several seconds
#: seconds after the start at which the signal is sent: during the imports,
#: during the load and fit, during the loop search
DELAYS = (0.4, 1.2, 2.0)


def run_and_signal(tmp_path, signum: int, delay: float) -> tuple:
    """(exit status, stderr lines, files left in tmp_path) of a plan that
    gets `signum` `delay` seconds after it started."""
    out = tmp_path / "plan.json"
    proc = subprocess.Popen([*COMMAND, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path)
    time.sleep(delay)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err.strip().splitlines(), sorted(p.name for p in tmp_path.iterdir())


@pytest.mark.parametrize("delay", DELAYS)
def test_ctrl_c_ends_the_plan_with_130_and_writes_nothing(tmp_path, delay):
    code, lines, left = run_and_signal(tmp_path, signal.SIGINT, delay)
    if code == 0:
        pytest.skip(f"the plan finished within {delay} s, before the signal")
    assert code == 130 and lines[-1] == "cageloop: interrupted"
    assert not any("Traceback" in line for line in lines)
    assert left == []


def test_sigterm_ends_the_plan_with_143_and_writes_nothing(tmp_path):
    code, lines, left = run_and_signal(tmp_path, signal.SIGTERM, 1.2)
    if code == 0:
        pytest.skip("the plan finished within 1.2 s, before the signal")
    assert code == 143 and lines[-1] == "cageloop: terminated"
    assert left == []
