"""Which way is up (cageloop.planner.scene): resting poses, named axes, and
the scene options' bad input."""

import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from cageloop.io.shapes import mug, sphere, torus
from cageloop.planner.scene import rest_rotation, rests_upright


def y_up(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as a Y-up file stores it: its up (+z) along +y."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    return out


def test_upright_files_keep_their_frame():
    for mesh in (mug(), torus()):
        rotation, how = rest_rotation(mesh, "auto")
        assert np.allclose(rotation, np.eye(3)) and "z axis up" in how


def test_a_y_up_mug_is_stood_up():
    stored = y_up(mug())
    assert not rests_upright(stored, np.eye(3))  # on its side it rolls onto the handle
    rotation, how = rest_rotation(stored, "auto")
    assert np.allclose(rotation @ [0, 1, 0], [0, 0, 1]) and "y axis up" in how
    assert rests_upright(stored, rotation)


def test_a_tilted_box_is_turned_onto_a_face():
    box = trimesh.creation.box([0.1, 0.06, 0.03])
    box.apply_transform(trimesh.transformations.rotation_matrix(0.5, [1, 1, 0]))
    assert not rests_upright(box, np.eye(3))
    rotation, how = rest_rotation(box, "auto")
    assert "most probable resting pose" in how and rests_upright(box, rotation)
    turned = box.vertices @ rotation.T
    low = turned[:, 2] <= turned[:, 2].min() + 1e-6
    assert low.sum() >= 3  # a face on the table, not an edge


def test_named_axes_turn_that_axis_up():
    for axis, vector in (("x", [1, 0, 0]), ("-y", [0, -1, 0]), ("z", [0, 0, 1])):
        rotation, _ = rest_rotation(None, axis)
        assert np.allclose(rotation @ vector, [0, 0, 1])
        assert np.allclose(rotation @ rotation.T, np.eye(3))


@pytest.mark.parametrize("args, words", [
    (["plan", "mug", "--up", "sideways"], "up must be one of"),
    (["plan", "mug", "--obstacle", "/nonexistent/box.obj"], "cannot read"),
    (["plan", "mug", "--up", "none", "--fixture", "0.1"], "fixture"),
    (["plan", "mug", "--fixture", "-1"], "fixture"),
    (["simulate", "mug", "--up", "up"], "up must be one of"),
])
def test_scene_options_bad_input_is_one_line_exit_2(args, words):
    run = subprocess.run([sys.executable, "-m", "cageloop", *args, "--quiet"], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cageloop: error:") and words in lines[0], lines


def test_a_torus_standing_on_its_rim_or_an_egg_on_its_tip_is_laid_down():
    """Both balance in their files' orientation but fall at the slightest
    tip: the resting pose is the one they fall into."""
    standing = torus()
    standing.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    egg = trimesh.creation.icosphere(3)
    egg.apply_scale([0.03, 0.03, 0.08])
    for mesh in (standing, egg):
        assert not rests_upright(mesh, np.eye(3))
        rotation, _ = rest_rotation(mesh, "auto")
        assert rests_upright(mesh, rotation)
        turned = mesh.vertices @ rotation.T
        assert np.ptp(turned[:, 2]) < 0.6 * np.ptp(turned, axis=0).max()  # lying, not standing
    assert rests_upright(sphere(), np.eye(3))  # a sphere's balance is neutral: kept
