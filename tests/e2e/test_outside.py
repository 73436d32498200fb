"""The empty space outside a cloud on a shared model: Tucano's noisy cloud
is planned as its mesh is."""

import numpy as np
import trimesh

from cageloop.io.clouds import Cloud


def test_tucano_cloud_is_no_longer_turned_inside_out():
    """Propagation alone flipped 93% of Tucano's normals at noise 0.01 and
    its best loop was 47 mm from the object; checked against the outside,
    the cloud's best loop is the mesh's."""
    from conftest import cached_plan, model_path

    import cageloop
    from cageloop.io.meshes import load_mesh

    path = model_path("tucano.obj")
    mesh = load_mesh(path, size=0.25).mesh
    points, _ = trimesh.sample.sample_surface(mesh, 20000, seed=0)
    points = points + np.random.default_rng(1).normal(scale=0.01 * 0.25, size=points.shape)
    cloud_plan = cageloop.plan(Cloud(points))
    mesh_plan = cached_plan(path, size=0.25, up="none")  # the cloud's frame: the file's
    assert cloud_plan.object.cloud_info["normals_from"] == "outside"
    a, b = cloud_plan.loops[0].points, mesh_plan.loops[0].points
    gap = 0.5 * (trimesh.PointCloud(b).kdtree.query(a)[0].mean() + trimesh.PointCloud(a).kdtree.query(b)[0].mean())
    assert gap / 0.25 < 0.05
    clearance = trimesh.proximity.closest_point(mesh, a)[1].min()
    assert clearance >= cloud_plan.gripper.finger_radius - cloud_plan.space.spacing
