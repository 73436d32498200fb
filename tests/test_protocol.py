"""The simulation protocol (cageloop.protocol) and how trials apply it.

Wilson intervals against their closed form, the named levels as the issue
of the benchmark fixes them, the perceived pose moved exactly by the drawn
error, tilt only for standing objects, and the CLI's options."""

import math
import subprocess
import sys

import numpy as np
import pytest

from cageloop.protocol import (FRICTION_LEVELS, PERCEPTION_LEVELS, SHAKE, Perception, SimProtocol,
                               perception_level, wilson_interval)


def test_wilson_interval_matches_its_closed_form():
    lo, hi = wilson_interval(10, 10)
    z = 1.959964
    assert hi == 1.0
    assert lo == pytest.approx(10 / (10 + z * z), abs=1e-9)  # p = 1: lower end n / (n + z²)
    assert lo == pytest.approx(0.7225, abs=1e-4)
    lo, hi = wilson_interval(0, 50)
    assert lo == 0.0 and hi == pytest.approx(z * z / (50 + z * z), abs=1e-9)
    lo, hi = wilson_interval(25, 50)
    assert lo == pytest.approx(1 - hi, abs=1e-12) and 0.36 < lo < 0.37
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_named_levels_are_the_protocol_s():
    assert [round(p.position, 4) for p in PERCEPTION_LEVELS] == [0.0, 0.005, 0.01, 0.02]
    assert [round(math.degrees(p.yaw), 6) for p in PERCEPTION_LEVELS] == [0, 5, 10, 15]
    assert all(p.tilt == pytest.approx(p.yaw / 3) for p in PERCEPTION_LEVELS)
    assert FRICTION_LEVELS == (1.0, 0.5, 0.2)
    assert SHAKE.amplitude == 0.03 and SHAKE.frequency == 2.0 and SHAKE.angle == pytest.approx(math.radians(20))
    moderate = SimProtocol().with_levels(perception=2, friction=1, shake=True)
    assert moderate.perception == perception_level(2) and moderate.friction == 0.5 and moderate.shake == SHAKE
    assert moderate.describe()["levels"] == {"perception": 2, "friction": 1, "shake": True}
    assert SimProtocol().describe()["levels"] == {"perception": None, "friction": 0, "shake": False}


@pytest.mark.parametrize("bad", [dict(friction=0.0), dict(friction=float("nan")), dict(timestep=0.5),
                                 dict(perception=Perception(position=-1.0)), dict(shift=2.0)])
def test_nonsense_protocols_are_refused(bad):
    with pytest.raises(ValueError):
        SimProtocol(**bad)
    with pytest.raises(ValueError):
        SimProtocol().with_levels(perception=4)


def test_perceived_pose_moves_the_centre_of_mass_by_the_drawn_error():
    from cageloop import sim

    com = np.array([0.01, -0.02, 0.05])
    true = sim.rigid(sim.rot_z(30.0), [0.1, 0.2, 0.0])
    pivot = true[:3, :3] @ com + true[:3, 3]
    seen = sim.perceived_pose(true, com, (0.004, -0.003, math.radians(7.0), 0.3, math.radians(4.0)))
    moved = seen[:3, :3] @ com + seen[:3, 3]
    assert np.allclose(moved - pivot, [0.004, -0.003, 0.0], atol=1e-12)
    turn = seen[:3, :3] @ true[:3, :3].T
    assert math.degrees(math.acos(np.clip((np.trace(turn) - 1) / 2, -1, 1))) == pytest.approx(
        math.degrees(math.acos(math.cos(math.radians(7)) * math.cos(math.radians(4)))), abs=0.05)
    flat = sim.perceived_pose(true, com, (0.0, 0.0, 0.0))
    assert np.allclose(flat, true)


def test_trial_motions_tilt_only_standing_objects_and_keep_the_other_draws():
    from cageloop import sim

    proto = SimProtocol().with_levels(perception=3)
    lying, standing = sim.trial_motions(20, 5, proto, stands=False), sim.trial_motions(20, 5, proto, stands=True)
    assert all(m[2][4] == 0.0 for m in lying)
    tilts = np.array([m[2][4] for m in standing])
    assert np.std(tilts) == pytest.approx(proto.perception.tilt, rel=0.5) and np.any(tilts != 0)
    assert [m[:2] for m in lying] == [m[:2] for m in standing]
    assert [m[2][:3] for m in lying] == [m[2][:3] for m in standing]
    xy = np.array([m[2][:2] for m in standing]).ravel()
    assert np.std(xy) == pytest.approx(0.02, rel=0.4)
    exact = sim.trial_motions(5, 5, SimProtocol().with_levels(perception=0), stands=True)
    assert all(m[2] == (0.0, 0.0, 0.0, m[2][3], 0.0) for m in exact)


@pytest.mark.parametrize("args, words", [(["--friction", "-1"], "--friction"), (["--timestep", "1"], "--timestep"),
                                         (["--jobs", "0"], "--jobs")])
def test_bad_protocol_options_end_with_one_line(args, words, tmp_path):
    out = tmp_path / "sim.json"
    run = subprocess.run([sys.executable, "-m", "cageloop", "simulate", "sphere", "--trials", "1", "--out", str(out),
                          *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], run.stderr
    assert not out.exists()
