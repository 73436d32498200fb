"""Bad arguments to the Python API end in one CageloopInputError line that
names what is wrong, not a TypeError or IndexError from deep inside (the
command line's exit 2 relies on it too)."""

import numpy as np
import pytest

import cageloop
from cageloop.core.errors import CageloopInputError
from cageloop.io.clouds import Cloud
from cageloop.io.shapes import torus
from cageloop.planner.hands import load_gripper
from cageloop.sim.scan import scan_mesh
from cageloop.surface.load import load_surface

POINTS = np.random.default_rng(0).normal(size=(500, 3))
PROFILE = {"finger_radius": 0.0125, "finger_length": 0.13}

BAD_CALLS = {
    "gripper as a list": (lambda: load_gripper(["bh8-282"]), "gripper must be"),
    "gripper as None": (lambda: load_gripper(None), "gripper must be"),
    "profile with a word for a link": (lambda: load_gripper({**PROFILE, "links": ["a", 0.05]}), "malformed"),
    "finger base of one number": (
        lambda: load_gripper({**PROFILE, "finger": [{"base": [0.0]}, {"base": [0.0, 0.02]}]}), "base must be 2"),
    "normals for other points": (lambda: load_surface(Cloud(POINTS, np.ones((10, 3)))), "normals must be an N×3"),
    "normals of two columns": (lambda: load_surface(Cloud(POINTS, np.ones((500, 2)))), "normals must be an N×3"),
    "view points of two columns": (lambda: load_surface(Cloud(POINTS, viewpoints=np.zeros((2, 2)))), "M×3"),
    "views for other points": (
        lambda: load_surface(Cloud(POINTS, viewpoints=np.zeros((1, 3)), view=np.zeros(10, int))), "views must be"),
    "fractional views": (
        lambda: load_surface(Cloud(POINTS, viewpoints=np.ones((1, 3)), view=np.full(500, 0.7))), "whole numbers"),
    "an array of words": (lambda: load_surface(np.array([["a", "b", "c"]] * 30)), "real numbers"),
    "no samples": (lambda: load_surface("torus", count=0), "count must be"),
    "a fraction of a sample": (lambda: load_surface("torus", count=1.5), "count must be"),
    "a negative seed": (lambda: load_surface("torus", seed=-1), "seed must be"),
    "a table of two numbers": (lambda: load_surface("torus", support=[1, 2]), "table's plane"),
    "scan of a name": (lambda: scan_mesh("mug"), "trimesh.Trimesh"),
    "scan up of two numbers": (lambda: scan_mesh(torus(0.05, 0.02), up=(0, 1)), "three numbers"),
    "scan sensor by name": (lambda: scan_mesh(torus(0.05, 0.02), sensor="kinect"), "NoiseModel"),
    "scan with no neighbours": (lambda: scan_mesh(torus(0.05, 0.02), normal_neighbours=0), "normal_neighbours"),
    "scan with True views": (lambda: scan_mesh(torus(0.05, 0.02), views=True), "views must be"),
    "tuning as a dict": (lambda: cageloop.plan("torus", tuning={"free_space": True}), "tuning must be"),
}


@pytest.mark.parametrize("case", sorted(BAD_CALLS))
def test_a_bad_argument_raises_one_clear_line(case):
    call, words = BAD_CALLS[case]
    with pytest.raises(CageloopInputError) as info:
        call()
    message = str(info.value)
    assert words in message and "\n" not in message, message
