"""Plain values taken as such by whole plans (numpy scalars, profile
dicts), and simulate refusing bad options before it prepares the object."""

import numpy as np
import pytest

import cageloop
from cageloop.core.errors import CageloopInputError
from cageloop.planner.hands import load_gripper
from cageloop.surface.load import load_surface

PROFILE = {"finger_radius": 0.0125, "finger_length": 0.13}


def test_numpy_scalars_and_profile_dicts_are_taken_as_plain_values():
    """np.float32 finger radii, a profile dict and np.int64 counts work
    like their Python equivalents; a dict profile plans as the built-in one
    with the same r and h does."""
    hand = load_gripper("bh8-282").with_overrides(np.float32(0.0125), np.float64(0.13))
    assert hand.finger_radius == pytest.approx(0.0125)
    assert load_surface("torus", count=np.int64(100)).points.shape == (100, 3)
    a = cageloop.plan("torus", gripper=PROFILE, resolution=30, base_points=100, up="none")
    assert a.gripper.finger_radius == 0.0125 and a.loops
    b = cageloop.plan("torus", gripper=PROFILE, resolution=30, base_points=100, seed=np.int64(0), up="none")
    assert [l.length for l in a.loops] == [l.length for l in b.loops]


def test_simulate_refuses_bad_options_before_preparing_the_object():
    sim = pytest.importorskip("cageloop.sim.trials", reason="simulation needs mujoco and coacd")
    for kwargs, words in ((dict(seed=-1), "seed must be"), (dict(plan_doc="plan.json"), "as a dict"),
                          (dict(bogus=3), "unknown planning option")):
        with pytest.raises(CageloopInputError, match=words):
            sim.simulate("mug", method="topdown", trials=1, **kwargs)
