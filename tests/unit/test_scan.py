"""Simulated depth cameras (cageloop.sim.scan): camera geometry, the noise
model, and `cageloop scan`'s bad options and summary."""

import math

import numpy as np
import pytest
import trimesh

from cageloop.cli.main import main
from cageloop.io.clouds import read_cloud
from cageloop.io.shapes import sphere
from cageloop.sim.scan import NoiseModel, camera_ring, look_at, render, scan_mesh


# ---------------------------------------------------------------- cameras

def test_cameras_look_at_the_object_with_an_xtion_like_image():
    cams = camera_ring([0, 0, 0], views=2, distance=0.8, elevation_deg=30)
    front, back = cams
    assert np.allclose(front.position, [0, -0.8 * math.cos(math.radians(30)), 0.4])
    assert np.allclose(back.position * [1, -1, 1], front.position)
    for cam in cams:
        assert np.allclose(cam.rotation.T @ cam.rotation, np.eye(3))
        assert np.allclose(cam.forward, -cam.position / 0.8)
        assert cam.rotation[2, 0] == pytest.approx(0, abs=1e-12)  # image rows stay horizontal
        assert (cam.width, cam.height) == (640, 480)
        assert cam.fx == pytest.approx(577.3, abs=0.1) and cam.fy == pytest.approx(579.4, abs=0.1)
    rays = front.rays()
    assert rays.shape == (640 * 480, 3)
    corner = np.degrees(np.arccos(rays @ front.forward)).max()
    assert corner == pytest.approx(math.degrees(math.atan(math.hypot(math.tan(math.radians(29)),
                                                                     math.tan(math.radians(22.5))))), abs=0.1)


def test_noiseless_returns_lie_on_the_mesh_and_grazing_ones_are_dropped():
    ball = sphere(0.05)
    cam = look_at([0, -0.8, 0], [0, 0, 0])
    pts, depth, incidence, dirs, normals = render(ball, cam)
    assert len(pts) > 1000
    assert np.abs(np.linalg.norm(pts, axis=1) - 0.05).max() < 2e-4  # faceting only
    assert np.degrees(incidence).max() <= 75.0
    assert np.allclose(depth, (pts - cam.position) @ cam.forward)
    # the visible cap ends at 75° incidence: its rim is below the silhouette
    assert np.degrees(np.arccos(-pts[:, 1] / 0.05)).max() < 80
    near = look_at([0, -0.3, 0], [0, 0, 0])  # closer than the 0.5 m minimum range
    assert len(render(ball, near)[0]) == 0


def test_depth_noise_follows_the_structured_light_model():
    plane = trimesh.creation.box([0.4, 0.01, 0.3])  # its face toward the camera, 1 m away
    cam = look_at([0, -1.005, 0], [0, 0, 0])
    exact, depth, incidence, _, _ = render(plane, cam, stride=2)
    scan = scan_mesh(plane, cameras=[cam], stride=2, seed=1)
    error = (scan.points - exact) @ cam.forward
    expected = NoiseModel().sigma(depth, incidence)
    assert np.std(error) == pytest.approx(np.sqrt(np.mean(expected**2)), rel=0.05)
    assert np.sqrt(np.mean(expected**2)) == pytest.approx(0.0012 + 0.0019 * 0.6**2, rel=0.05)
    # --noise adds σ = noise × size (0.4 m) in quadrature
    noisy = scan_mesh(plane, cameras=[cam], stride=2, seed=1, noise=0.01)
    assert np.std((noisy.points - exact) @ cam.forward) == pytest.approx(
        np.sqrt(np.mean(expected**2) + 0.004**2), rel=0.05)
    # lateral noise across the rays: 0.8 px × depth / focal length, in each image axis
    rays = exact - cam.position
    across = np.cross(noisy.points - exact, rays / np.linalg.norm(rays, axis=1, keepdims=True))
    expected_lateral = NoiseModel().lateral(depth, incidence, cam.fx)
    assert np.sqrt(np.mean(np.sum(across**2, axis=1)) / 2) == pytest.approx(
        np.sqrt(np.mean(expected_lateral**2)), rel=0.05)
    assert np.sqrt(np.mean(expected_lateral**2)) == pytest.approx(0.8 * 1.0 / cam.fx, rel=0.05)
    # a noiseless sensor returns the exact hits
    quiet = scan_mesh(plane, cameras=[cam], stride=2, seed=1, sensor=NoiseModel(0, 0, 0, 0, 0, 0))
    assert np.abs(quiet.points - exact).max() < 1e-12


@pytest.mark.parametrize("args,expected", [
    (["--table", "-1"], "table"),
    (["--keep-table"], "--table GAP"),
    (["--views", "0"], "views"), (["--noise", "-0.1"], "noise"), (["--distance", "0"], "distance"),
    (["--elevation", "95"], "elevation"), (["--up", "sideways"], "up"), (["--front", "z"], "front"),
    (["--stride", "0"], "stride"), (["--distance", "20"], "no camera sees"),
])
def test_bad_scan_options_end_in_one_line_and_exit_2(tmp_path, capsys, args, expected):
    out = tmp_path / "x.ply"
    assert main(["scan", "torus", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cageloop: error:") and expected in err[0]
    assert not out.exists()


def test_scan_refuses_an_output_that_is_not_a_cloud(tmp_path, capsys):
    assert main(["scan", "torus", "--out", str(tmp_path / "x.obj")]) == 2
    assert "expected a .ply" in capsys.readouterr().err


# ---------------------------------------------------------------- pillar (paper Fig. 8, bottom row)


def test_scan_summary_counts_the_views_it_used(tmp_path, capsys):
    """The summary line gives the points of each view, in the singular for
    one view."""
    for views, words in ((1, "from 1 view ("), (2, "from 2 views (")):
        out = tmp_path / f"sphere-{views}.ply"
        assert main(["scan", "sphere", "--views", str(views), "--out", str(out)]) == 0
        line = capsys.readouterr().err.strip()
        counts = line.split(words)[1].split(")")[0].split(", ")
        assert len(counts) == views and sum(map(int, counts)) == len(read_cloud(out).points), line
