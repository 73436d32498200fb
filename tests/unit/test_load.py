"""Stage 1 (load and place) and the bundled shapes."""

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from cageloop.core.errors import CageloopInputError
from cageloop.io.meshes import load_mesh
from cageloop.io.shapes import DEFAULT_OBJECTS, default_object, mug, sphere, torus


# ---------------------------------------------------------------- shapes

@pytest.mark.parametrize("name", sorted(DEFAULT_OBJECTS))
def test_default_objects_are_watertight_single_bodies(name):
    mesh = default_object(name)
    assert isinstance(mesh, trimesh.Trimesh)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward normals
    assert len(mesh.split(only_watertight=False)) == 1


def test_default_object_unknown_name_lists_known_ones():
    with pytest.raises(CageloopInputError) as info:
        default_object("teapot")
    message = str(info.value)
    assert "teapot" in message and "\n" not in message
    assert all(name in message for name in DEFAULT_OBJECTS)


def test_torus_volume_placement_and_faceting():
    core, tube = 0.05, 0.02
    mesh = torus(core, tube)
    assert mesh.volume == pytest.approx(2 * math.pi**2 * core * tube**2, rel=0.01)
    assert np.allclose(mesh.bounds, [[-0.07, -0.07, -0.02], [0.07, 0.07, 0.02]], atol=2e-4)
    # distance of face centres to the exact torus surface: the faceting error
    c = mesh.triangles_center
    error = np.abs(np.hypot(np.hypot(c[:, 0], c[:, 1]) - core, c[:, 2]) - tube)
    assert error.max() < 2e-4


def test_sphere_volume_and_faceting():
    radius = 0.05
    mesh = sphere(radius)
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * radius**3, rel=0.01)
    assert np.allclose(mesh.vertices.mean(axis=0), 0, atol=1e-12)
    error = radius - np.linalg.norm(mesh.triangles_center, axis=1)
    assert 0 < error.max() < 2e-4


def test_mug_has_an_open_handle_hole_and_an_open_cup():
    height, radius, wall, (core, tube) = 0.10, 0.04, 0.006, (0.03, 0.007)
    mesh = mug(height, radius, wall, (core, tube))
    assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 1
    genus = (2 - mesh.euler_number) // 2
    assert genus >= 1
    # the hole spans x from the wall to the inside of the ring, at z = 0
    hole = (radius, radius + core / 3 + core - tube)
    assert hole[1] - hole[0] >= 0.03
    across_y = [0, 1, 0]
    x_mid = sum(hole) / 2
    assert not mesh.ray.intersects_any([[x_mid, -1, 0]], [across_y])[0]  # through the hole
    assert mesh.ray.intersects_any([[0, -1, 0]], [across_y])[0]  # control: through the cup
    # looking down the axis, the first surface hit is the inside of the bottom
    hits, _, _ = mesh.ray.intersects_location([[0, 0, 1]], [[0, 0, -1]])
    assert hits[:, 2].max() == pytest.approx(-height / 2 + wall, abs=1e-6)
    assert not mesh.contains([[0, 0, 0]])[0]  # hollow inside


def test_mug_without_handle_has_genus_zero():
    mesh = mug(handle=None)
    assert mesh.is_watertight and mesh.euler_number == 2


@pytest.mark.parametrize("bad", [dict(radius=-0.04), dict(wall=0.05), dict(height=float("nan"))])
def test_mug_rejects_bad_parameters(bad):
    with pytest.raises(CageloopInputError):
        mug(**bad)


# ---------------------------------------------------------------- loading

@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "off", "glb"])
def test_round_trip_through_file(tmp_path, ext):
    original = torus()
    path = tmp_path / f"torus.{ext}"
    original.export(path)
    loaded = load_mesh(path)
    assert loaded.source == str(path) and loaded.scale == 1.0
    assert loaded.watertight and loaded.mesh.is_watertight
    assert np.allclose(loaded.mesh.bounds, original.bounds, rtol=0, atol=1e-6)
    assert loaded.mesh.volume == pytest.approx(original.volume, rel=1e-6)
    assert len(loaded.mesh.vertices) == len(original.vertices)  # STL's split vertices merged


def test_glb_scene_nodes_are_baked_and_concatenated(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(sphere(0.02), transform=trimesh.transformations.translation_matrix([0.1, 0, 0]))
    scene.add_geometry(sphere(0.02), transform=trimesh.transformations.translation_matrix([-0.1, 0, 0]))
    path = tmp_path / "two.glb"
    scene.export(path)
    loaded = load_mesh(path)
    assert len(loaded.mesh.split(only_watertight=False)) == 2
    assert np.allclose(loaded.mesh.bounds, [[-0.12, -0.02, -0.02], [0.12, 0.02, 0.02]], atol=1e-6)


def test_in_memory_mesh_is_cleaned_without_being_modified():
    original = torus()
    rng = np.random.default_rng(0)
    faces = original.faces.copy()
    flipped = rng.random(len(faces)) < 0.3
    faces[flipped] = faces[flipped, ::-1]
    # a triangle soup (every vertex repeated, as in an STL) with one face twice
    corners = original.vertices[faces].reshape(-1, 3)
    soup_faces = np.arange(len(corners)).reshape(-1, 3)
    soup = trimesh.Trimesh(corners, np.vstack([soup_faces, soup_faces[:1]]), process=False)
    before = soup.faces.copy()
    loaded = load_mesh(soup)
    assert np.array_equal(soup.faces, before)
    assert loaded.source == "<mesh>" and loaded.watertight
    assert len(loaded.mesh.faces) == len(faces) and len(loaded.mesh.vertices) == len(original.vertices)
    assert loaded.mesh.is_winding_consistent
    assert loaded.mesh.volume == pytest.approx(original.volume, rel=1e-9)
    # normals point away from the core circle
    c = loaded.mesh.triangles_center
    core = c * [1, 1, 0]
    core *= 0.05 / np.linalg.norm(core, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", loaded.mesh.face_normals, c - core) > 0).all()


def test_inside_out_mesh_is_turned_outward():
    original = torus()
    inverted = trimesh.Trimesh(original.vertices, original.faces[:, ::-1], process=False)
    assert inverted.volume < 0
    assert load_mesh(inverted).mesh.volume == pytest.approx(original.volume, rel=1e-9)


# ---------------------------------------------------------------- bad input

def _write(name, content):
    """Factory writing ``content`` (str or bytes) to tmp_path / name."""
    def make(tmp_path):
        path = tmp_path / name
        path.write_bytes(content.encode() if isinstance(content, str) else content)
        return path
    return make


def _cloud_ply(tmp_path):
    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(path)
    return path


def _nan_mesh(tmp_path):
    box = trimesh.creation.box()
    vertices = box.vertices.copy()
    vertices[0, 0] = np.nan
    return trimesh.Trimesh(vertices, box.faces, process=False)  # process=True drops it


def _flat_mesh(tmp_path):
    box = trimesh.creation.box()
    return trimesh.Trimesh(box.vertices * [1, 1, 0], box.faces, process=False)


BAD_INPUTS = {
    "missing file": (lambda tmp: tmp / "nope.obj", None, "no such file"),
    "directory": (lambda tmp: tmp, None, "is a directory"),
    "xyz extension": (_write("points.xyz", "0 0 0\n1 0 0\n"), None, "point-cloud file (.xyz) is not a mesh"),
    "foo extension": (_write("model.foo", "solid"), None, "unsupported file type '.foo'"),
    "garbage obj": (_write("garbage.obj", "hello world\nno obj here\n"), None, "not a valid OBJ"),
    "empty obj": (_write("empty.obj", ""), None, "empty"),
    "random stl": (_write("junk.stl", np.random.default_rng(0).bytes(4096)), None, "not a valid STL"),
    "ply point cloud": (_cloud_ply, None, "no faces (a point cloud: cageloop plan reads it; scan and simulate need a mesh)"),
    "text as ply": (_write("text.ply", "this is not a ply\n"), None,
                    "not a valid PLY file (it does not start with 'ply')"),
    "text as glb": (_write("text.glb", "this is not a glb\n"), None,
                    "not a valid GLB file (it does not start with 'glTF')"),
    "nan vertex": (_nan_mesh, None, "NaN"),
    "flat mesh": (_flat_mesh, None, "plane"),
    "size 0": (lambda tmp: torus(), 0, "size"),
    "size -1": (lambda tmp: torus(), -1, "size"),
    "size nan": (lambda tmp: torus(), float("nan"), "size"),
}


def test_load_surface_reads_a_ply_without_faces_as_a_cloud(tmp_path):
    from cageloop.surface.load import load_surface

    path = tmp_path / "cloud.ply"
    trimesh.PointCloud(trimesh.sample.sample_surface(torus(), 3000, seed=0)[0]).export(path)
    surface = load_surface(path)
    assert surface.kind == "cloud" and surface.mesh is None and len(surface.points) == 3000
    assert surface.source == str(path) and surface.scale == 1.0
    assert np.allclose(np.linalg.norm(surface.normals, axis=1), 1.0)


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_raises_one_line_error(tmp_path, case):
    make, size, expected = BAD_INPUTS[case]
    source = make(tmp_path)
    with pytest.raises(CageloopInputError) as info:
        load_mesh(source, size=size)
    message = str(info.value)
    assert "\n" not in message and message[:1].islower()
    assert expected in message
    if isinstance(source, Path):
        assert str(source) in message
