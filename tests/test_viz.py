"""Pictures of a plan (issue 3): ``plan --png/--html``, ``cageloop view``,
their geometry helpers and their error contract."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from cageloop.cli.main import main
from cageloop.stages.space import level_surface
from cageloop.viz import pictures as viz

FAST = ["--resolution", "30", "--base-points", "100", "--quiet"]


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """A small torus plan with its JSON, PNG and HTML."""
    folder = tmp_path_factory.mktemp("drawn")
    paths = {k: folder / f"torus.{k}" for k in ("json", "png", "html")}
    assert main(["plan", "torus", *FAST, "--out", str(paths["json"]), "--png", str(paths["png"]),
                 "--html", str(paths["html"])]) == 0
    return paths


def image(path):
    from matplotlib.image import imread

    return imread(str(path))[:, :, :3]


def run_cli(*args, cwd=None):
    proc = subprocess.run([sys.executable, "-m", "cageloop", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)
    return proc.returncode, proc.stdout, proc.stderr


# ---------------------------------------------------------------- PNG and HTML


def test_png_is_a_figure_of_the_right_size_and_not_blank(drawn):
    assert drawn["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    pixels = image(drawn["png"])
    assert pixels.shape[:2] == (600, 1500)
    assert pixels.std() > 0.1
    # each of the three panels has drawing in it
    for k in range(3):
        panel = pixels[80:460, 500 * k:500 * (k + 1)]
        assert (panel < 0.9).any(axis=2).mean() > 0.1
    # the best loop's red and the frame arrows' colours are there
    for colour in (viz.BEST_COLOUR, *viz.AXIS_COLOURS):
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255
        assert (np.abs(pixels - rgb).max(axis=2) < 0.02).sum() > 20, colour
    assert drawn["png"].stat().st_size < 300_000


def test_html_is_self_contained_with_one_trace_per_loop(drawn):
    text = drawn["html"].read_text(encoding="utf-8")
    assert 'src="http' not in text and "<script src" not in text
    assert "Plotly.newPlot" in text and len(text) > 1_000_000  # plotly.js inline
    doc = json.loads(drawn["json"].read_text())
    names = re.findall(r'"name":"(loop \d+: [^"]*)"', text)
    assert len(names) == len(doc["loops"]) >= 1
    assert [int(n.split()[1][:-1]) for n in names] == list(range(1, len(doc["loops"]) + 1))
    for item in ("object", "offset surface S_r", "base points", "saddles", "hand 1 in its grasp pose",
                 "hand frame 1"):
        assert f'"name":"{item}' in text


def test_html_figure_has_one_toggleable_trace_per_item(drawn):
    from cageloop.cli.view import read_plan, scene_from_document

    scene = scene_from_document(read_plan(str(drawn["json"])), str(drawn["json"]))
    fig = viz.html_figure(scene)
    names = [t.name for t in fig.data]
    assert len(names) == len(set(names))
    assert all(t.showlegend is not False for t in fig.data)
    loops = [t for t in fig.data if t.name.startswith("loop ")]
    assert len(loops) == len(scene.loops) and all(t.mode == "lines" for t in loops)
    # the best grasp's hand and frame are shown, the others start hidden
    hands = [t for t in fig.data if t.name.startswith("hand ")]
    assert [t.visible for t in hands[:2]] == [True, True]
    assert all(t.visible == "legendonly" for t in hands[2:])


def test_view_redraws_the_same_pictures_from_the_saved_plan(drawn, tmp_path):
    png, page = tmp_path / "v.png", tmp_path / "v.html"
    code, out, err = run_cli("view", str(drawn["json"]), "--png", str(png), "--html", str(page))
    assert code == 0, err
    assert out == "" and len(err.splitlines()) == 1
    # the same loops, hands, object and S_r (re-fitted with the recorded options): the same bytes
    assert png.read_bytes() == drawn["png"].read_bytes()
    assert page.read_bytes() == drawn["html"].read_bytes()


def test_view_finds_a_relative_input_beside_the_plan(tmp_path, monkeypatch):
    from cageloop.io.shapes import torus

    torus(0.04, 0.012).export(tmp_path / "ring.obj")
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "ring.obj", *FAST, "--max-loops", "2", "--out", "plan.json"]) == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["view", "../plan.json", "--png", "ring.png", "--quiet"]) == 0
    assert image(elsewhere / "ring.png").std() > 0.1


# ---------------------------------------------------------------- errors


def bad_plans(drawn, folder):
    """(name, file, extra args) of view inputs that must be refused."""
    good = json.loads(drawn["json"].read_text())
    cases = {"missing.json": None, "notjson.json": "{ not json", "list.json": "[1, 2]",
             "schema.json": dict(good, schema="cageloop.plan/0"),
             "nosource.json": dict(good, input={"source": str(folder / "gone.obj"), "kind": "mesh"}),
             "noloops.json": {k: v for k, v in good.items() if k != "loops"},
             "badpoints.json": dict(good, loops=[dict(good["loops"][0], points=[[0, 0], [1, 1]])]),
             "badscale.json": dict(good, object=dict(good["object"], scale=-1)),
             "offsetlist.json": dict(good, offset=[1]),
             "badoffset.json": dict(good, offset=dict(good["offset"], r=-1)),
             "changed.json": dict(good, object=dict(good["object"], scale=2.0))}
    out = []
    for name, content in cases.items():
        path = folder / name
        if content is not None:
            path.write_text(content if isinstance(content, str) else json.dumps(content))
        out.append((name, path))
    return out


def test_bad_view_input_exits_2_with_one_line_and_writes_nothing(drawn, tmp_path, capsys):
    inputs, outputs = tmp_path / "in", tmp_path / "out"
    inputs.mkdir()
    outputs.mkdir()
    for name, path in bad_plans(drawn, inputs):
        code = main(["view", str(path), "--png", str(outputs / "a.png"), "--html", str(outputs / "a.html")])
        out, err = capsys.readouterr()
        assert code == 2, (name, err)
        assert out == "" and len(err.strip().splitlines()) == 1 and err.startswith("cageloop: error: "), (name, err)
        assert list(outputs.iterdir()) == [], name
    # and through the installed entry point: no traceback
    code, out, err = run_cli("view", str(inputs / "notjson.json"), "--png", str(outputs / "a.png"))
    assert code == 2 and err.startswith("cageloop: error: cannot read plan") and len(err.splitlines()) == 1


def test_view_needs_something_to_draw_and_a_writable_target(drawn, tmp_path, capsys):
    assert main(["view", str(drawn["json"])]) == 2
    assert "nothing to draw" in capsys.readouterr().err
    assert main(["view", str(drawn["json"]), "--png", str(tmp_path / "no" / "a.png")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and len(err.splitlines()) == 1


def test_view_takes_the_hand_profile_when_the_plan_names_no_built_in_one(drawn, tmp_path, capsys):
    doc = json.loads(drawn["json"].read_text())
    doc["gripper"]["name"] = "my-hand"
    plan = tmp_path / "custom.json"
    plan.write_text(json.dumps(doc))
    assert main(["view", str(plan), "--png", str(tmp_path / "a.png")]) == 2
    assert "--gripper" in capsys.readouterr().err
    assert main(["view", str(plan), "--png", str(tmp_path / "a.png"), "--gripper", "bh8-282", "--quiet"]) == 0
    assert (tmp_path / "a.png").read_bytes() == drawn["png"].read_bytes()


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


def test_cloud_scene_draws_points(drawn):
    from cageloop.cli.view import read_plan, scene_from_document

    scene = scene_from_document(read_plan(str(drawn["json"])), str(drawn["json"]))
    scene.vertices = scene.faces = None  # as for a point cloud: no mesh
    png = viz.render_png(scene)
    assert png[:4] == b"\x89PNG"
    assert any(t.name == "object (points)" for t in viz.html_figure(scene).data)


def test_loop_labels_carry_the_margin_when_the_plan_measured_it():
    doc = {"loops": [{"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "length": 3.414, "margin": 0.003},
                     {"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "margin": None}]}
    from cageloop.planner.gripper import load_gripper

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


def test_the_table_is_drawn_where_the_plan_put_it_and_the_view_redraws_it():
    """A torus on a table 20 mm below its centre: the scene's table square
    lies in that plane under the torus, the legend names it, and the scene
    rebuilt from the JSON (cageloop view) has the same table."""
    import json

    import cageloop

    plan = cageloop.plan("torus", resolution=30, base_points=100, table_height=-0.02)
    scene = viz.scene_from_plan(plan)
    np.testing.assert_allclose(scene.support, [0.0, 0.0, 1.0, -0.02], atol=1e-12)
    corners, faces = viz.table_mesh(scene)
    np.testing.assert_allclose(corners[:, 2], -0.02, atol=1e-12)
    assert faces.shape == (2, 3) and np.allclose(corners.mean(axis=0)[:2], scene.points.mean(axis=0)[:2])
    assert any("table top" in h.get_label() for h in viz._legend_handles(scene))
    np.testing.assert_allclose(scene.gravity, [0.0, 0.0, -1.0])  # drawn as "g" in every panel
    np.testing.assert_allclose(json.loads(plan.to_json())["scene"]["support"], scene.support, atol=1e-7)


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
