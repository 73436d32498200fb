"""Point clouds: file formats, normal estimation and orientation, noise,
stray points, loading through load_surface, the fit on a large cloud, and
bad input."""

import struct
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from cageloop.cli.main import main
from cageloop.cloud.normals import (
    estimate_normals, neighbourhood_size, noise_level, project_to_planes, undo_shrinkage,
)
from cageloop.cloud.orient import orient_by_propagation, orient_toward_viewpoints
from cageloop.cloud.stray import stray_points
from cageloop.core.errors import CageloopInputError
from cageloop.io.clouds import MIN_POINTS, Cloud, check_cloud, ply_has_faces, read_cloud, write_cloud
from cageloop.io.shapes import sphere, torus
from cageloop.surface.load import load_surface
from conftest import torus_cloud



def sample_cloud(with_views=True):
    points, normals = torus_cloud(500)
    view = (points[:, 1] > 0).astype(int) if with_views else None
    vps = np.array([[0.0, -0.8, 0.4], [0.0, 0.8, 0.4]]) if with_views else None
    return Cloud(points, normals, vps, view)


# ---------------------------------------------------------------- files

@pytest.mark.parametrize("name,binary", [("c.ply", True), ("c.ply", False), ("c.pcd", True),
                                         ("c.pcd", False), ("c.xyz", False), ("c.npy", True)])
def test_round_trip_keeps_points_and_normals_exactly(tmp_path, name, binary):
    cloud = sample_cloud()
    write_cloud(tmp_path / name, cloud, binary=binary)
    back = read_cloud(tmp_path / name)
    assert back.source == str(tmp_path / name)
    assert np.array_equal(back.points, cloud.points)
    assert np.array_equal(back.normals, cloud.normals)
    if name.endswith((".ply", ".pcd")):  # XYZ and NPY cannot hold view points
        assert np.array_equal(back.viewpoints, cloud.viewpoints)
        assert np.array_equal(back.view, cloud.view)


def test_cloud_without_normals_round_trips_without_normals(tmp_path):
    points, _ = torus_cloud(300)
    for name in ("a.ply", "a.pcd", "a.xyz", "a.npy"):
        write_cloud(tmp_path / name, Cloud(points))
        back = read_cloud(tmp_path / name)
        assert back.normals is None and back.viewpoints is None
        assert np.array_equal(back.points, points)


def test_our_ply_is_standard_and_foreign_plys_are_read(tmp_path):
    cloud = sample_cloud()
    write_cloud(tmp_path / "ours.ply", cloud)
    other = trimesh.load(tmp_path / "ours.ply")  # another reader skips the viewpoint element
    assert np.allclose(other.vertices, cloud.points)
    # a float32 cloud written by trimesh, and a big-endian one written by hand
    trimesh.PointCloud(cloud.points).export(tmp_path / "trimesh.ply")
    back = read_cloud(tmp_path / "trimesh.ply")
    assert np.allclose(back.points, cloud.points, atol=1e-8) and back.normals is None
    head = (b"ply\nformat binary_big_endian 1.0\ncomment made by hand\nelement vertex 3\n"
            b"property float x\nproperty float y\nproperty float z\nproperty float nx\n"
            b"property float ny\nproperty float nz\nproperty uchar red\nelement face 0\n"
            b"property list uchar int vertex_indices\nend_header\n")
    rows = [(1, 2, 3, 0, 0, 1, 7), (4, 5, 6, 0, 1, 0, 8), (7, 8, 9.5, 1, 0, 0, 9)]
    body = b"".join(struct.pack(">6fB", *row) for row in rows)
    (tmp_path / "be.ply").write_bytes(head + body)
    assert not ply_has_faces(tmp_path / "be.ply")
    back = read_cloud(tmp_path / "be.ply")
    assert np.array_equal(back.points, [[1, 2, 3], [4, 5, 6], [7, 8, 9.5]])
    assert np.array_equal(back.normals, [[0, 0, 1], [0, 1, 0], [1, 0, 0]])


def _compressed_pcd(points, normals=None) -> bytes:
    """A PCD file as PCL's savePCDFileBinaryCompressed writes it: each
    field's float32 values one field after another, LZF-compressed, after
    the compressed and uncompressed sizes (two little-endian uint32)."""
    import lzf

    columns = [points[:, i] for i in range(3)] + ([] if normals is None else [normals[:, i] for i in range(3)])
    names = "x y z" + ("" if normals is None else " normal_x normal_y normal_z")
    raw = b"".join(np.asarray(c, "<f4").tobytes() for c in columns)
    packed = lzf.compress(raw, len(raw) + len(raw) // 16 + 64)  # float noise hardly compresses
    k = len(columns)
    head = (f"VERSION 0.7\nFIELDS {names}\nSIZE {' '.join(['4'] * k)}\nTYPE {' '.join(['F'] * k)}\n"
            f"COUNT {' '.join(['1'] * k)}\nWIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {len(points)}\nDATA binary_compressed\n").encode()
    return head + np.array([len(packed), len(raw)], "<u4").tobytes() + packed


def _garbled(data: bytes) -> bytes:
    """`data` with the first 64 bytes after its header's DATA line set to 0xff
    (the sizes are kept)."""
    at = data.index(b"binary_compressed\n") + len("binary_compressed\n") + 8
    return data[:at] + b"\xff" * 64 + data[at + 64:]


def test_pcl_binary_compressed_pcd_is_read(tmp_path):
    """The points and normals of a cloud written as PCL compresses it come
    back as the float32 values written."""
    points, normals = torus_cloud(3000, seed=2)
    (tmp_path / "c.pcd").write_bytes(_compressed_pcd(points, normals))
    back = read_cloud(tmp_path / "c.pcd")
    assert np.array_equal(back.points, points.astype(np.float32))
    assert np.array_equal(back.normals, normals.astype(np.float32)) and back.viewpoints is None


def test_foreign_pcd_xyz_and_npy_are_read(tmp_path):
    pcd = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb normal_x normal_y normal_z curvature\n"
           "SIZE 4 4 4 4 4 4 4 4\nTYPE F F F F F F F F\nCOUNT 1 1 1 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\n"
           "VIEWPOINT 0.1 0.2 0.3 1 0 0 0\nPOINTS 2\nDATA ascii\n"
           "1 2 3 4.2e+06 0 0 1 0.01\n4 5 6 4.2e+06 0 1 0 0.02\n")
    (tmp_path / "a.pcd").write_text(pcd)
    back = read_cloud(tmp_path / "a.pcd")
    assert np.array_equal(back.points, [[1, 2, 3], [4, 5, 6]])
    assert np.array_equal(back.normals, [[0, 0, 1], [0, 1, 0]])
    assert np.array_equal(back.viewpoints, [[0.1, 0.2, 0.3]])  # a VIEWPOINT that is not the default
    # an organised binary cloud: NaN marks pixels without a return
    data = np.array([[0, 0, 1], [np.nan] * 3, [1, 1, 2], [np.nan] * 3], dtype="<f4")
    head = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 2\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n").encode()
    (tmp_path / "org.pcd").write_bytes(head + data.tobytes())
    back = read_cloud(tmp_path / "org.pcd")
    assert np.array_equal(back.points, [[0, 0, 1], [1, 1, 2]]) and back.viewpoints is None
    (tmp_path / "a.xyz").write_text("# x y z\n1, 2, 3\n4\t5 6  # a comment\n\n7 8 9\n")
    assert np.array_equal(read_cloud(tmp_path / "a.xyz").points, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    np.save(tmp_path / "a.npy", np.arange(12, dtype=np.float32).reshape(4, 3))
    assert np.array_equal(read_cloud(tmp_path / "a.npy").points, np.arange(12).reshape(4, 3))


def test_a_ply_with_faces_is_a_mesh_and_without_faces_a_cloud(tmp_path):
    torus().export(tmp_path / "mesh.ply")
    trimesh.PointCloud(torus_cloud(2000)[0]).export(tmp_path / "cloud.ply")
    assert ply_has_faces(tmp_path / "mesh.ply") and not ply_has_faces(tmp_path / "cloud.ply")
    mesh = load_surface(tmp_path / "mesh.ply", count=3000)
    cloud = load_surface(tmp_path / "cloud.ply", count=3000)
    assert mesh.kind == "mesh" and mesh.mesh is not None
    assert cloud.kind == "cloud" and cloud.mesh is None and len(cloud.points) == 2000


# ---------------------------------------------------------------- normals

def test_estimated_normals_match_the_exact_ones_up_to_sign():
    points, exact = torus_cloud(6000)
    normals = estimate_normals(points, k=30)
    cos = np.abs(np.einsum("ij,ij->i", normals, exact))
    assert np.median(cos) > 0.999 and np.percentile(cos, 5) > 0.99


def test_propagation_orients_every_normal_outward():
    points, exact = torus_cloud(6000)
    normals = orient_by_propagation(points, estimate_normals(points, k=30))
    assert (np.einsum("ij,ij->i", normals, exact) > 0).all()
    ball = trimesh.sample.sample_surface(sphere(0.05), 3000, seed=1)[0]
    normals = orient_by_propagation(ball, estimate_normals(ball))
    assert (np.einsum("ij,ij->i", normals, ball) > 0).all()


def test_viewpoints_orient_normals_toward_the_sensor():
    points, exact = torus_cloud(3000)
    flipped = estimate_normals(points) * np.where(np.arange(len(points)) % 2, 1, -1)[:, None]
    vps = np.array([[0.0, -0.8, 0.4], [0.0, 0.8, 0.4]])
    # each point seen by the camera on its side, from above, at most 75° off its normal
    view = (points[:, 1] > 0).astype(int)
    to = vps[view] - points
    seen = np.einsum("ij,ij->i", exact, to / np.linalg.norm(to, axis=1, keepdims=True)) > np.cos(np.radians(75))
    out = orient_toward_viewpoints(points, flipped, vps, view)
    assert (np.einsum("ij,ij->i", out, exact)[seen] > 0).all()
    out = orient_toward_viewpoints(points, flipped, vps)  # no per-point views: the nearest one
    assert (np.einsum("ij,ij->i", out, exact)[seen] > 0).all()


def test_neighbourhood_grows_with_noise_and_projection_removes_most_of_it():
    clean, _ = torus_cloud(20000)
    noisy, _ = torus_cloud(20000, noise=0.004)
    assert neighbourhood_size(clean) == 30
    k = neighbourhood_size(noisy)
    assert k > 30
    denoised, _ = project_to_planes(noisy, k)

    def error(p):  # distance to the exact torus
        return np.abs(np.hypot(np.hypot(p[:, 0], p[:, 1]) - 0.05, p[:, 2]) - 0.02)

    assert np.median(error(denoised)) < 0.5 * np.median(error(noisy))


def thin_torus_cloud(tube: float, noise: float, core: float = 0.1, count: int = 20000, seed: int = 0):
    """:func:`torus_cloud` samples (n, 3) of a torus about z (radii metres)
    with isotropic Gaussian noise (m), and the normals (n, 3) of the true
    torus at each noisy sample's closest point: its direction from the core
    circle, which an offset point needs."""
    points, _ = torus_cloud(count, seed, noise, core=core, tube=tube)
    on_core = points * [1.0, 1.0, 0.0]
    on_core = core * on_core / np.linalg.norm(on_core, axis=1, keepdims=True)
    away = points - on_core
    return points, away / np.linalg.norm(away, axis=1, keepdims=True)


def test_a_limb_thinner_than_the_noise_gets_its_normals_from_its_axis():
    # Yoga's limb is 10.4 × 12.5 mm across under σ = 6 mm at noise 0.03:
    # the 240-point planes cut along such a tube at random angles
    points, exact = thin_torus_cloud(0.005, 0.006)
    k = neighbourhood_size(points)
    _, normals = project_to_planes(points, k, tubes=True)
    planes = estimate_normals(points, k)

    def degrees_off(n):
        return np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", n, exact)), 0.0, 1.0)))

    changed = np.abs(np.einsum("ij,ij->i", normals, planes)) < 0.9999
    assert changed.mean() > 0.2
    assert np.median(degrees_off(normals)[changed]) < 0.5 * np.median(degrees_off(planes)[changed])
    assert np.median(degrees_off(normals)) < np.median(degrees_off(planes)) - 5.0
    # a tube thicker than the noise keeps its plane normals
    points, _ = thin_torus_cloud(0.02, 0.002, core=0.05)
    k = neighbourhood_size(points)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", project_to_planes(points, k, tubes=True)[1],
                                                estimate_normals(points, k))), 1.0, atol=1e-9)


@pytest.mark.parametrize("sigma", [0.0005, 0.001, 0.002])
def test_noise_level_reads_the_gaussian_noise_of_a_cloud(sigma):
    noisy, _ = torus_cloud(20000, seed=5, noise=sigma)
    estimate = noise_level(noisy, neighbourhood_size(noisy))
    # isotropic σ in 3D is σ along the normal; the tube's curvature adds
    # its sag (0.1 mm on the clean cloud)
    assert sigma * 0.85 < estimate < sigma * 1.15 + 1e-4


def test_stray_points_are_the_ones_off_the_sheet():
    """A 0.2 m square sampled 2 mm apart with 40 points planted 5–15 mm above
    it: all 40 are strays, and of the square's points only some on its open
    edge (whose neighbourhoods are half as wide) and none inside."""
    rng = np.random.default_rng(3)
    grid = np.stack(np.meshgrid(np.arange(100), np.arange(100), indexing="ij"), -1).reshape(-1, 2) * 0.002
    sheet = np.column_stack([grid + rng.normal(scale=0.0003, size=grid.shape), np.zeros(len(grid))])
    planted = np.column_stack([rng.uniform(0.02, 0.18, (40, 2)), rng.uniform(0.005, 0.015, 40)])
    strays = stray_points(np.vstack([sheet, planted]))
    assert strays[len(sheet):].all()
    on_sheet = strays[:len(sheet)].reshape(100, 100)
    assert not on_sheet[5:-5, 5:-5].any()
    assert on_sheet.mean() <= 0.05


def test_stray_filter_removes_most_points_denoising_left_far_off_a_noisy_torus():
    noisy, _ = torus_cloud(20000, seed=2, noise=0.005)
    denoised, _ = project_to_planes(noisy, neighbourhood_size(noisy))
    error = np.abs(np.hypot(np.hypot(denoised[:, 0], denoised[:, 1]) - 0.05, denoised[:, 2]) - 0.02)
    strays = stray_points(denoised)
    far = error > 0.006  # more than the noise off the true surface after denoising
    assert far.sum() >= 50
    assert strays[far].mean() >= 0.6
    assert strays[~far].mean() <= 0.2


def test_undoing_the_projections_shrinkage_restores_a_noisy_spheres_radius():
    """Projected onto neighbourhood planes, a sphere of 30 mm with 2 mm
    noise comes out about 0.36 mm too small (the plane of a cap lies under
    it); moved back by undo_shrinkage its mean radius is within 0.05 mm."""
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    noisy = 0.03 * directions + rng.normal(scale=0.002, size=directions.shape)
    k = neighbourhood_size(noisy)
    denoised, normals = project_to_planes(noisy, k)
    normals *= np.sign(np.einsum("ij,ij->i", normals, denoised))[:, None]  # outward
    before = np.linalg.norm(denoised, axis=1) - 0.03
    after = np.linalg.norm(undo_shrinkage(denoised, normals, k), axis=1) - 0.03
    assert before.mean() < -0.00025
    assert abs(after.mean()) < 0.00005
    assert np.sqrt(np.mean(after ** 2)) < np.sqrt(np.mean(before ** 2))


def rough_sheet(z=0.0, seed=0):
    """A 0.12 m square sampled 1.5 mm apart, 1 mm RMS rough in z."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(np.arange(80), np.arange(80), indexing="ij"), -1).reshape(-1, 2) * 0.0015
    jitter = rng.normal(scale=0.0003, size=grid.shape)
    return np.column_stack([grid + jitter, z + rng.normal(scale=0.001, size=len(grid))])


def test_offsets_tolerating_roughness_reach_r_but_still_stop_between_plates():
    from scipy.spatial import cKDTree
    from cageloop.surface.offset import offset_tolerance, safe_offsets

    r, sheet = 0.0125, rough_sheet()
    inner = np.all(np.abs(sheet[:, :2] - 0.06) < 0.03, axis=1)  # away from the edges
    up = np.tile([0.0, 0.0, 1.0], (inner.sum(), 1))
    tree = cKDTree(sheet)
    by_spacing, by_roughness = offset_tolerance(sheet, tree), offset_tolerance(sheet, tree, 2.0)
    assert by_roughness > by_spacing  # 2 × ~0.9 mm of roughness against a 1.4 mm spacing
    cut = safe_offsets(sheet[inner], up, r, tree, by_spacing)
    kept = safe_offsets(sheet[inner], up, r, tree, by_roughness)
    assert np.median(cut) < 0.8 * r and np.median(kept) == r
    # a second plate 15 mm above, facing it: the offsets stop about halfway
    plates = np.vstack([sheet, rough_sheet(0.015, seed=1)])
    tree = cKDTree(plates)
    tol = offset_tolerance(plates, tree, 2.0)
    d = safe_offsets(sheet[inner], up, r, tree, tol)
    assert d.max() <= 0.5 * (0.015 + tol) + 0.002 < r


# ---------------------------------------------------------------- load_surface

def test_load_surface_scales_a_cloud_and_its_viewpoints(tmp_path):
    cloud = sample_cloud()
    write_cloud(tmp_path / "c.ply", cloud)
    plain = load_surface(tmp_path / "c.ply")
    scaled = load_surface(tmp_path / "c.ply", size=0.28)
    assert plain.scale == 1.0 and plain.kind == "cloud" and plain.source == str(tmp_path / "c.ply")
    factor = 0.28 / np.ptp(cloud.points, axis=0).max()
    assert scaled.scale == pytest.approx(factor, rel=1e-12)
    assert np.allclose(scaled.bounds, plain.bounds * factor)
    assert np.allclose(scaled.viewpoints, cloud.viewpoints * factor)
    assert np.allclose(np.linalg.norm(scaled.normals, axis=1), 1.0)


def test_load_surface_thins_large_clouds_deterministically():
    points, normals = torus_cloud(8000)
    a = load_surface(np.hstack([points, normals]), count=3000, seed=4)
    b = load_surface(np.hstack([points, normals]), count=3000, seed=4)
    assert len(a.points) == 3000 and np.array_equal(a.points, b.points)
    assert np.allclose(a.bounds, [points.min(axis=0), points.max(axis=0)])


def test_large_cloud_uses_the_reduced_centre_set_and_fits_the_true_offset():
    from cageloop.surface.offset import fit_offset_field

    points, _ = torus_cloud(100000, seed=3)  # no normals: estimated
    surface = load_surface(points)
    assert len(surface.points) == 20000
    r = 0.0125
    f = fit_offset_field(surface.points, surface.normals, r, 1000, constraints=surface.constraints)
    assert len(f.centres) <= 2000 + len(surface.constraints[0])
    exact, normals = torus_cloud(2000, seed=9)  # other points of the exact torus
    assert np.percentile(np.abs(f(exact)), 95) < 5e-4
    assert np.percentile(np.abs(f(exact + r * normals) - r), 95) < 1e-3
    assert f.accuracy["surface_p95"] < 5e-4


# ---------------------------------------------------------------- bad input

def _points(n=500, seed=0):
    return torus_cloud(n, seed)[0]


def _file(name, content):
    def make(tmp):
        path = tmp / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        return path
    return make


def _cloud_file(name, cloud):
    def make(tmp):
        write_cloud(tmp / name, cloud)
        return tmp / name
    return make


def _with(points=None, normals=None):
    p = _points() if points is None else points
    return Cloud(p, normals)


_nan = _points()
_nan[7, 1] = np.nan
_inf = _points()
_inf[3, 0] = np.inf
_zero_normals = torus_cloud(500)[1]
_zero_normals[10] = 0.0
_plane = _points() * [1, 1, 0]
_line = np.outer(np.linspace(0, 1, 500), [1, 2, 3])

BAD = {
    "too few points": (_cloud_file("few.ply", _with(_points()[: MIN_POINTS - 1])), f"at least {MIN_POINTS}"),
    "duplicates only": (_cloud_file("dup.xyz", _with(np.repeat(_points()[:20], 10, axis=0))), "distinct points"),
    "plane": (_cloud_file("plane.npy", _with(_plane)), "plane"),
    "line": (_cloud_file("line.pcd", _with(_line)), "line"),
    "nan": (_cloud_file("nan.ply", _with(_nan)), "NaN or infinite coordinates"),
    "inf": (_cloud_file("inf.xyz", _with(_inf)), "NaN or infinite coordinates"),
    "zero normals": (_cloud_file("zero.ply", _with(normals=_zero_normals)), "zero length"),
    "obj text as ply": (_file("fake.ply", "v 0 0 0\nv 1 0 0\n"), "not a valid PLY"),
    "ply as pcd": (lambda tmp: (write_cloud(tmp / "x.ply", _with()), (tmp / "x.ply").rename(tmp / "x.pcd"))[1],
                   "not a valid PCD"),
    "text as npy": (_file("fake.npy", "1 2 3\n4 5 6\n"), "not a valid NPY"),
    "binary as xyz": (_file("fake.xyz", np.random.default_rng(0).bytes(2048)), "not a valid XYZ"),
    "xyz four columns": (_file("four.xyz", "1 2 3 4\n5 6 7 8\n"), "expected 3"),
    "xyz words": (_file("words.xyz", "1 2 3\n4 five 6\n"), "not a number"),
    "npy wrong shape": (lambda tmp: (np.save(tmp / "w.npy", np.zeros((10, 4))), tmp / "w.npy")[1], "N×3"),
    "truncated ply": (lambda tmp: (write_cloud(tmp / "t.ply", _with()),
                                   (tmp / "t.ply").write_bytes((tmp / "t.ply").read_bytes()[:-100]),
                                   tmp / "t.ply")[2], "ends inside"),
    "compressed pcd without sizes": (_file("c.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                                    "COUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
                                                    "DATA binary_compressed\n"), "has no sizes"),
    "compressed pcd cut short": (lambda tmp: (tmp / "cut.pcd").write_bytes(_compressed_pcd(_points())[:-40])
                                 and tmp / "cut.pcd", "ends inside"),
    "compressed pcd garbled": (lambda tmp: (tmp / "g.pcd").write_bytes(_garbled(_compressed_pcd(_points())))
                               and tmp / "g.pcd", "does not decompress"),
    "pcd of another data mode": (_file("z.pcd", "VERSION 0.7\nFIELDS x y z\nPOINTS 1\nDATA zip\n"),
                                 "not supported"),
    "empty xyz": (_file("empty.xyz", ""), "empty"),
    "zero support normal": (_cloud_file("zs.ply", Cloud(_points(), support=np.array([0.0, 0.0, 0.0, 1.0]))),
                            "support plane"),
    "support words in pcd": (_file("sw.pcd", "# support 0 0 one 0\nVERSION 0.7\nFIELDS x y z\nPOINTS 0\n"
                                             "DATA ascii\n"), "does not hold numbers"),
}


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_cloud_raises_one_line_naming_the_file(tmp_path, case):
    make, expected = BAD[case]
    path = make(tmp_path)
    with pytest.raises(CageloopInputError) as info:
        load_surface(path)
    message = str(info.value)
    assert "\n" not in message and message[:1].islower()
    assert expected in message and str(path) in message


def test_bad_cloud_in_memory_is_refused():
    with pytest.raises(CageloopInputError, match="plane"):
        check_cloud(Cloud(_plane))
    with pytest.raises(CageloopInputError, match="N×3 or N×6"):
        load_surface(np.zeros((100, 5)))


def test_bad_clouds_end_in_one_line_and_exit_2_on_the_command_line(tmp_path, capsys):
    for case in sorted(BAD):
        path = BAD[case][0](tmp_path)
        assert main(["plan", str(path), "--quiet", "--out", str(tmp_path / "x.json")]) == 2, case
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("cageloop: error:"), (case, err)
        assert not (tmp_path / "x.json").exists()
    # and in a real process: no traceback
    proc = subprocess.run([sys.executable, "-m", "cageloop", "plan", str(BAD["nan"][0](tmp_path))],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
