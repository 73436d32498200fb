"""The empty space outside a cloud (cageloop.cloud.outside): normal signs,
two-sided sheets, and the centre of the enclosed solid."""

import numpy as np
import trimesh

from cageloop.cloud.normals import estimate_normals
from cageloop.cloud.orient import orient_without_views
from cageloop.cloud.outside import classify_sides, solid_centroid
from cageloop.io.clouds import Cloud
from cageloop.io.shapes import torus
from cageloop.surface.load import load_surface
from cageloop.surface.offset import fit_surface_offset

R_FINGER = 0.0125


def torus_samples(count=20000, seed=0):
    mesh = torus(0.05, 0.02)
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return points, mesh.face_normals[faces]


def test_an_inside_out_cloud_is_turned_outward():
    points, exact = torus_samples()
    estimated = estimate_normals(points)
    inward = -estimated * np.sign(np.einsum("ij,ij->i", estimated, exact))[:, None]
    normals, two_sided, how = orient_without_views(points, inward)
    assert how == "outside"
    assert (np.einsum("ij,ij->i", normals, exact) > 0).mean() > 0.999
    assert not two_sided.any()  # the tube (2 cm) has an inside everywhere


def test_random_signs_are_flipped_back_where_decided():
    points, exact = torus_samples()
    signs = np.where(np.random.default_rng(1).random(len(points)) < 0.5, -1.0, 1.0)[:, None]
    sides = classify_sides(points, exact * signs)
    assert sides.enclosed and sides.decided.mean() > 0.95
    fixed = np.where(sides.flip[:, None], -exact * signs, exact * signs)
    ok = np.einsum("ij,ij->i", fixed, exact) > 0
    assert ok[sides.decided].all()


def plate_cloud(count=20000, thickness=0.002, noise=0.0005, seed=0):
    """Samples (n, 3) of a 12 × 6 cm plate, thinner than the noise can resolve."""
    plate = trimesh.creation.box((0.12, 0.06, thickness))
    points, _ = trimesh.sample.sample_surface(plate, count, seed=seed)
    return points + np.random.default_rng(seed).normal(scale=noise, size=points.shape)


def test_a_thin_plate_is_two_sided_and_its_offset_surface_lies_on_both_faces():
    surface = load_surface(Cloud(plate_cloud()))
    assert surface.two_sided is not None and surface.two_sided.mean() > 0.8
    f = fit_surface_offset(surface, R_FINGER)
    probes = np.array([[x, y, s * R_FINGER] for x in (-0.03, 0.0, 0.03) for y in (-0.01, 0.01) for s in (1, -1)])
    assert np.abs(f(probes) - R_FINGER).max() < 0.0015
    # without the back offsets one face has no offset surface at r: the check can fail
    surface.two_sided = None
    f = fit_surface_offset(surface, R_FINGER)
    assert np.abs(f(probes) - R_FINGER).max() > 0.005


def dumbbell():
    """A 4 cm and a 2 cm ball joined by a rod: the solid's centre of mass
    and the mean of area-uniform samples are 1 cm apart."""
    big = trimesh.creation.icosphere(4, 0.04)
    small = trimesh.creation.icosphere(4, 0.02)
    small.apply_translation([0.1, 0, 0])
    rod = trimesh.creation.cylinder(0.006, 0.042, sections=32)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    rod.apply_translation([0.06, 0, 0])
    volumes = np.array([big.volume, small.volume, rod.volume])
    exact = (volumes[:, None] * np.array([[0, 0, 0], [0.1, 0, 0], [0.06, 0, 0]])).sum(0) / volumes.sum()
    return trimesh.util.concatenate([big, small, rod]), exact


def test_centre_of_the_enclosed_solid_is_the_centre_of_mass_not_of_the_surface():
    mesh, exact = dumbbell()
    points, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    assert np.linalg.norm(points.mean(axis=0) - exact) > 0.008
    assert np.linalg.norm(solid_centroid(points) - exact) < 0.002


def test_the_solid_of_a_sheet_is_the_sheet():
    points = plate_cloud()
    points[:, 0] = np.where(points[:, 0] > 0, points[:, 0] * 0.5, points[:, 0])  # denser for x > 0
    assert np.linalg.norm(solid_centroid(points) - [-0.015, 0, 0]) < 0.002  # the plate now spans x in [-0.06, 0.03]


def slab_cloud(thickness=0.005, count=20000, seed=0):
    """Noiseless samples of a 10 × 6 cm slab, both faces resolved."""
    slab = trimesh.creation.box((0.10, 0.06, thickness))
    return trimesh.sample.sample_surface(slab, count, seed=seed)


def test_a_thin_part_sampled_on_both_faces_is_not_a_sheet():
    points, faces = slab_cloud()
    normals = trimesh.creation.box((0.10, 0.06, 0.005)).face_normals[faces]
    sides = classify_sides(points, normals)
    faces_up = np.abs(normals[:, 2]) > 0.9
    assert sides.both_outside[faces_up].mean() > 0.9  # the grid cannot resolve 5 mm ...
    assert sides.two_sided[faces_up].mean() < 0.02  # ... but the far face is in the samples


def test_back_offsets_cut_short_by_a_far_face_are_not_used():
    from cageloop.surface.load import Surface
    from cageloop.surface.offset import FitParams

    points, faces = slab_cloud()
    normals = trimesh.creation.box((0.10, 0.06, 0.005)).face_normals[faces]
    bounds = np.array([points.min(axis=0), points.max(axis=0)])
    forced = Surface(points, normals, bounds, 1.0, "<slab>", "mesh", two_sided=np.ones(len(points), bool))
    centre = np.zeros((1, 3))
    assert fit_surface_offset(forced, R_FINGER)(centre)[0] < 0  # inside the slab
    ungated = FitParams(back_offset_min=0.0)
    assert fit_surface_offset(forced, R_FINGER, params=ungated)(centre)[0] > 0  # the gate is what keeps it inside
