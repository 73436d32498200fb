"""Pictures of a plan (issue 3): their geometry helpers, labels, legend,
scale and layout, and a picture target refused before planning."""

import numpy as np
import pytest

from cageloop.cli.main import main
from cageloop.stages.space import level_surface
from cageloop.viz import pictures as viz

FAST = ["--up", "none", "--resolution", "30", "--base-points", "100", "--quiet"]


# ---------------------------------------------------------------- errors


def test_plan_refuses_an_unwritable_picture_before_planning(tmp_path, capsys):
    assert main(["plan", "torus", *FAST, "--html", str(tmp_path / "no" / "p.html")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "does not exist" in err


# ---------------------------------------------------------------- helpers


def test_decimate_reduces_faces_deterministically():
    from cageloop.io.shapes import torus

    mesh = torus()
    v, f = viz.decimate(mesh.vertices, mesh.faces, 2000)
    assert 500 < len(f) <= 2000 and f.max() < len(v)
    assert np.ptp(v, axis=0) == pytest.approx(np.ptp(mesh.vertices, axis=0), rel=0.05)
    v2, f2 = viz.decimate(mesh.vertices, mesh.faces, 2000)
    assert np.array_equal(f, f2) and np.array_equal(v, v2)
    v3, f3 = viz.decimate(mesh.vertices, mesh.faces, 10 ** 9)
    assert len(f3) == len(mesh.faces)


def test_tube_surrounds_its_polyline():
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), 0 * t], axis=1)
    v, f = viz.tube(ring, 0.1, closed=True, sides=8)
    assert v.shape == (320, 3) and f.shape == (640, 3)
    assert np.allclose(np.abs(np.linalg.norm(v[:, :2], axis=1) - 1) ** 2 + v[:, 2] ** 2, 0.01, atol=2e-3)
    v, f = viz.tube(np.array([[0, 0, 0], [0, 0, 1.0]]), 0.5, sides=6)
    assert len(v) == 14 and len(f) == 12 + 12 and f.max() < len(v)


def test_level_surface_is_the_level_set():
    axis = np.linspace(-1, 1, 21)
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    field = np.sqrt(x ** 2 + y ** 2 + z ** 2)
    v, f = level_surface(field, np.array([-1.0, -1.0, -1.0]), 0.1, 0.5)
    assert np.linalg.norm(v, axis=1) == pytest.approx(0.5, abs=0.01)
    assert level_surface(field, np.zeros(3), 0.1, 5.0) is None


def test_camera_is_a_rotation_looking_from_its_direction():
    for d in ([0, 0, 1], [1, 2, 3], [0, 0.01, -1]):
        rot = viz.camera(np.array(d, float))
        assert np.allclose(rot @ rot.T, np.eye(3)) and np.linalg.det(rot) == pytest.approx(1)
        assert np.allclose(rot[2], np.array(d) / np.linalg.norm(d))


def test_loop_labels_carry_the_margin_when_the_plan_measured_it():
    doc = {"loops": [{"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "length": 3.414, "margin": 0.003},
                     {"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "margin": None}]}
    from cageloop.planner.hands import load_gripper

    measured, unmeasured = viz.scene_loops(doc, load_gripper("bh8-282"))
    assert viz.loop_label(0, measured) == "loop 1: 3.414 m, stable, no grasp, margin 3.0 mm"
    assert viz.loop_facts(unmeasured) == "3.414 m, stable, no grasp"


def test_the_legend_names_every_drawn_loop_and_fades_infeasible_ones():
    """Seven loops: the best and the next four (PNG_LOOPS) each get their
    own entry in their own colour with their facts; an infeasible one is
    dashed and faded; the two not drawn are counted; a cloud's object
    entry says it is points."""
    ring = np.array([[np.cos(t), np.sin(t), 0.0] for t in np.linspace(0, 2 * np.pi, 12, endpoint=False)])
    loops = [viz.SceneLoop(ring * (1 + k), 6.0 * (1 + k), feasible=k != 2) for k in range(7)]
    cloud = viz.Scene("t", ring, None, None, None, np.zeros((0, 3)), loops, 0.0125, 0.13)
    handles = viz._legend_handles(cloud)
    labels = [h.get_label() for h in handles]
    assert labels[0] == "object (cloud points)"
    drawn = [h for h in handles if h.get_label().startswith(("best loop", "loop "))]
    assert [h.get_label() for h in drawn] == ["best " + viz.loop_label(0, loops[0])] + [
        viz.loop_label(k, loops[k]) for k in range(1, viz.PNG_LOOPS)]
    assert [h.get_color() for h in drawn] == [viz.loop_colour(k) for k in range(viz.PNG_LOOPS)]
    assert [h.get_linestyle() for h in drawn] == ["-", "-", "--", "-", "-"]
    assert "infeasible grasp" in drawn[2].get_label()
    assert "(2 more in the JSON)" in labels
    assert len(set(viz.loop_colour(k) for k in range(10))) == 10  # the default ten loops, no colour repeated


def test_the_legend_names_the_offset_the_surface_is_drawn_at():
    """r itself, r and an extra clearance above it (a scan's, or
    --clearance), the surface-loop baseline's fraction of r below it."""
    def label(level):
        return viz.Scene("t", np.zeros((1, 3)), None, None, None, np.zeros((0, 3)), [], 0.0125, 0.13,
                         level).offset_label
    assert label(None) == label(0.0125) == "offset surface S_r (r = 12.5 mm)"
    assert label(0.0145) == "offset surface at 14.5 mm (r and the extra clearance the plan keeps)"
    assert label(0.0025) == "offset surface at 2.5 mm (surface-loop baseline)"


def test_the_panels_share_one_scale_and_the_bar_is_a_round_length():
    """Two panels drawing 0.1 m and 0.3 m wide things get the same metres
    per pixel in x and in y; the bar is 1, 2 or 5 × 10^k m near a fifth of
    the width."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4))
    axes = [fig.add_subplot(1, 2, i + 1) for i in range(2)]
    fig.subplots_adjust(left=0.0, right=1.0, top=1.0, bottom=0.0, wspace=0.0)
    width = viz._share_scale(axes, [np.array([[0.0, 0.0], [0.1, 0.05]]), np.array([[1.0, 1.0], [1.3, 1.02]])])
    for ax in axes:
        box = ax.get_position()
        per_px_x = np.ptp(ax.get_xlim()) / (box.width * 10)
        per_px_y = np.ptp(ax.get_ylim()) / (box.height * 4)
        assert per_px_x == pytest.approx(per_px_y) and np.ptp(ax.get_xlim()) == pytest.approx(width)
    assert width == pytest.approx(0.3 * 1.06)
    assert [viz.scale_bar_length(w) for w in (0.3, 0.5, 1.2, 0.012)] == [0.05, 0.1, 0.2, 0.002]


# ---------------------------------------------------------------- figure helpers: palm, depth, faces


def test_palm_rims_are_circles_of_the_palm_radius_a_thickness_apart():
    axis = np.array([0.0, 0.6, 0.8])
    loop = viz.SceneLoop(points=np.zeros((4, 3)), length=0.0, palm=(np.array([0.1, 0.0, 0.2]), axis, 0.04, 0.015))
    face, back = viz.palm_rims(loop, samples=36)
    assert face.shape == back.shape == (36, 3)
    assert np.allclose(np.linalg.norm(face - [0.1, 0.0, 0.2], axis=1), 0.04)
    assert np.allclose((face - [0.1, 0.0, 0.2]) @ axis, 0.0)       # the rim lies in the palm's face
    assert np.allclose(back - face, 0.015 * axis)                  # the back rim, one thickness behind
    assert viz.palm_rims(viz.SceneLoop(points=np.zeros((4, 3)), length=0.0)) is None


def test_covered_finds_the_triangle_over_a_point_whichever_way_it_winds():
    tri = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    assert viz._covered(tri, np.array([0.2, 0.2]))
    assert viz._covered(tri[:, ::-1], np.array([0.2, 0.2]))         # clockwise
    assert not viz._covered(tri, np.array([0.6, 0.6]))              # beyond the hypotenuse
    assert not viz._covered(np.zeros((0, 3, 2)), np.array([0.0, 0.0]))


def test_long_faces_are_split_to_the_edge_limit_with_the_area_kept():
    import trimesh

    wall = trimesh.creation.box([0.01, 0.1, 0.1])                  # twelve faces, edges up to 0.14 m
    vertices, faces = viz.split_long_faces(wall.vertices, wall.faces, 0.02)
    split = trimesh.Trimesh(vertices, faces, process=False)
    assert split.edges_unique_length.max() <= 0.02 + 1e-12
    assert split.area == pytest.approx(wall.area, rel=1e-12)
    assert len(faces) > 10 * len(wall.faces)


def test_a_saddle_behind_the_object_is_drawn_as_a_grey_ghost_on_top():
    """A sphere's far side hides a saddle behind it (the ghost colour is
    drawn), and the same saddle in front of it is black, with no ghost."""
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    ring = np.stack([0.08 * np.cos(t := np.linspace(0, 2 * np.pi, 64, endpoint=False)), 0.08 * np.sin(t),
                     np.zeros(64)], axis=1)

    def ghost_markers(depth):
        loop = viz.SceneLoop(points=ring, length=0.5, critical=np.array([0.0, 0.0, depth]))
        scene = viz.Scene(title="ball", points=ball.vertices, vertices=ball.vertices, faces=ball.faces,
                          offset=None, bases=np.zeros((0, 3)), loops=[loop], r=0.005, h=0.1)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4, 4), dpi=100)
        ax = fig.add_subplot(1, 1, 1)
        extent = viz._draw_view(ax, scene, "", viz.camera(np.array([0.0, 0.0, 1.0])), hand=False)
        ax.set_xlim(extent[:, 0].min(), extent[:, 0].max())
        ax.set_ylim(extent[:, 1].min(), extent[:, 1].max())
        markers = [c for c in ax.collections if len(c.get_offsets()) == 1 and len(c.get_edgecolor())]
        return sum(np.allclose(c.get_edgecolor()[0][:3], viz._rgba(viz.GHOST_COLOUR)[:3]) for c in markers)  # "x": unfilled

    assert ghost_markers(-0.07) == 1        # behind the ball, seen from +z
    assert ghost_markers(+0.07) == 0        # in front of it


def test_world_axis_labels_that_would_overlap_are_pushed_apart_across_their_arrows():
    left = np.array([-1.0, 0.0])
    labels = {"x": (np.array([0.0, 0.0]), left), "y": (np.array([0.01, 0.0]), left),
              "z": (np.array([1.0, 1.0]), np.array([0.0, 1.0]))}
    spread = viz._spread_labels(labels, gap=0.1)
    assert np.linalg.norm(spread["x"][0] - spread["y"][0]) >= 0.1
    assert abs(spread["x"][0][0] - spread["y"][0][0]) == pytest.approx(0.01)   # moved across, not along
    assert np.array_equal(spread["z"][0], labels["z"][0])                       # far ones stay
