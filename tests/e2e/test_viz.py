"""Pictures of real plans (issue 3): ``plan --png/--html``, ``cageloop view``
and its error contract."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from cageloop.cli.main import main
from cageloop.viz import pictures as viz

FAST = ["--up", "none", "--resolution", "30", "--base-points", "100", "--quiet"]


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


# ---------------------------------------------------------------- helpers


def test_cloud_scene_draws_points(drawn):
    from cageloop.cli.view import read_plan, scene_from_document

    scene = scene_from_document(read_plan(str(drawn["json"])), str(drawn["json"]))
    scene.vertices = scene.faces = None  # as for a point cloud: no mesh
    png = viz.render_png(scene)
    assert png[:4] == b"\x89PNG"
    assert any(t.name == "object (points)" for t in viz.html_figure(scene).data)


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
