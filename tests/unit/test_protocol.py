"""The simulation protocol (cageloop.sim.protocol) as values: Wilson
intervals against their closed form, the named levels as the benchmark
fixes them, and nonsense protocols refused."""

import math

import pytest

from cageloop.sim.protocol import (FRICTION_LEVELS, PERCEPTION_LEVELS, SHAKE, Perception, SimProtocol,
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
