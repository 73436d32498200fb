"""The plan's stamped poses and joint states in ROS's conventions, and real
plan documents against docs/plan.schema.json."""

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import cageloop
from cageloop.cli.main import main
from cageloop.core.errors import CageloopInputError
from cageloop.planner.gripper import PROFILE_DIR

SCHEMA = json.loads((Path(__file__).resolve().parents[2] / "docs" / "plan.schema.json").read_text())
#: off the hand frame's origin on every axis, so a wrong sign or axis shows
TCP = [0.03, -0.01, 0.02]


def bh8_profile(**changes) -> dict:
    """The bundled BH8-282 profile as a dict, with `changes`."""
    data = tomllib.loads((PROFILE_DIR / "bh8-282.toml").read_text())
    return {**data, **changes}


@pytest.fixture(scope="module")
def mug_plan():
    """The bundled mug, turned (--up x, so the two frames differ), planned
    with the BH8-282 and a TCP off its hand frame's origin."""
    plan = cageloop.plan("mug", resolution=40, up="x", gripper=bh8_profile(tcp_offset=TCP))
    assert any(l.grasp.feasible for l in plan.loops) and not all(l.grasp.feasible for l in plan.loops)
    return plan


def grasps(doc):
    return [loop["grasp"] for loop in doc["loops"] if "grasp" in loop]


def matrix_of(stamped) -> np.ndarray:
    """(4, 4) of a PoseStamped dict, through scipy."""
    q, p = stamped["pose"]["orientation"], stamped["pose"]["position"]
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    out[:3, 3] = [p["x"], p["y"], p["z"]]
    return out


@pytest.mark.parametrize("frame", ["world", "file"])
def test_every_grasp_carries_its_pose_as_a_unit_quaternion_and_the_tcp(mug_plan, frame):
    doc = json.loads(mug_plan.to_json(frame=frame))
    assert doc["frame_id"] == {"world": "world", "file": "object_file"}[frame]
    assert len(grasps(doc)) == len(mug_plan.loops) >= 2
    for g in grasps(doc):
        assert g["tcp_offset"] == TCP
        for matrix, stamped in ((g["pose"], g["pose_stamped"]), (g["pregrasp_pose"], g["pregrasp_pose_stamped"])):
            pose = np.asarray(matrix)
            q = stamped["pose"]["orientation"]
            quat = np.array([q["x"], q["y"], q["z"], q["w"]])
            assert abs(np.linalg.norm(quat) - 1) < 1e-8 and quat[3] >= 0
            got = matrix_of(stamped)
            np.testing.assert_allclose(got[:3, :3], pose[:3, :3], atol=1e-6)
            np.testing.assert_allclose(got[:3, 3], pose[:3, 3] + pose[:3, :3] @ TCP, atol=2e-7)
            assert stamped["header"]["frame_id"] == doc["frame_id"]
        v = g["approach_vector"]
        np.testing.assert_allclose([v["x"], v["y"], v["z"]], g["approach"]["direction"], atol=1e-7)
        assert g["approach_distance"] == g["approach"]["distance"] == 0.1
        # the pre-grasp TCP lies the approach distance back along the approach
        np.testing.assert_allclose(matrix_of(g["pose_stamped"])[:3, 3] - matrix_of(g["pregrasp_pose_stamped"])[:3, 3],
                                   0.1 * np.array([v["x"], v["y"], v["z"]]), atol=1e-6)


def test_the_two_frames_give_the_same_tcp_through_the_object_transform(mug_plan):
    world, file = (json.loads(mug_plan.to_json(frame=f)) for f in ("world", "file"))
    t = world["object_transform_stamped"]
    assert (t["header"]["frame_id"], t["child_frame_id"]) == ("world", "object")
    rotation = Rotation.from_quat([t["transform"]["rotation"][k] for k in "xyzw"]).as_matrix()
    transform = np.asarray(world["object"]["transform"])
    np.testing.assert_allclose(rotation, transform[:3, :3], atol=1e-8)
    assert not np.allclose(transform, np.eye(4))  # --up x turned the mug
    identity = file["object_transform_stamped"]["transform"]
    assert identity == {"translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    for w, f in zip(grasps(world), grasps(file)):
        for key in ("pose_stamped", "pregrasp_pose_stamped"):
            np.testing.assert_allclose(transform @ matrix_of(f[key]), matrix_of(w[key]), atol=1e-6)
        assert f["joint_state"] == w["joint_state"]


def test_joint_states_name_the_profile_joints_and_map_the_angles(mug_plan):
    table = tomllib.loads((PROFILE_DIR / "bh8-282.toml").read_text())["joints"]
    names = [table[k] if isinstance(table[k], str) else table[k]["name"]
             for k in ("spread", "F1_proximal", "F1_distal", "F2_proximal", "F2_distal", "F3_proximal", "F3_distal")]
    assert names == ["bh_j11_joint", "bh_j12_joint", "bh_j13_joint", "bh_j22_joint", "bh_j23_joint",
                     "bh_j32_joint", "bh_j33_joint"]
    hand = mug_plan.gripper
    assert [j.name for j in hand.joints] == names
    doc = json.loads(mug_plan.to_json())
    assert [j["name"] for j in doc["gripper"]["joints"]] == names
    for loop, g in zip(mug_plan.loops, grasps(doc)):
        for posture in ("pregrasp", "wrapped"):
            state = g["joint_state"][posture]
            degrees = g[posture]
            expected = [math.radians(degrees["spread"]) / 2]  # bh_j11_joint: scale 0.5
            for finger in ("F1", "F2", "F3"):
                expected += [math.radians(a) for a in degrees["fingers"][finger]]
            assert state["name"] == names
            np.testing.assert_allclose(state["position"], expected, atol=1e-5)  # degrees kept to 1e-4
            # the API: the same, from the unrounded angles
            pose = getattr(loop.grasp, posture)
            api = loop.grasp.joint_state(hand)[posture]
            exact = [math.radians(pose.spread) / 2] + [math.radians(a) for f in pose.fingers for a in f]
            assert api["name"] == names
            np.testing.assert_allclose(api["position"], exact, atol=1e-9)


def test_the_api_grasp_gives_the_json_stamped_poses(mug_plan):
    doc = json.loads(mug_plan.to_json())
    for loop, g in zip(mug_plan.loops, grasps(doc)):
        assert loop.grasp.pose_stamped(mug_plan.gripper) == g["pose_stamped"]
        assert loop.grasp.pregrasp_pose_stamped(mug_plan.gripper) == g["pregrasp_pose_stamped"]
        np.testing.assert_allclose(loop.grasp.tcp_pose(mug_plan.gripper), matrix_of(g["pose_stamped"]), atol=1e-6)


@pytest.mark.parametrize("frame", ["world", "file"])
def test_real_plans_follow_the_json_schema(mug_plan, frame):
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    doc = json.loads(mug_plan.to_json(frame=frame))
    jsonschema.Draft202012Validator(SCHEMA).validate(doc)
    broken = json.loads(json.dumps(doc))
    del grasps(broken)[0]["pose_stamped"]["pose"]["orientation"]["w"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, SCHEMA, cls=jsonschema.Draft202012Validator)


def test_frame_id_names_every_header(tmp_path, mug_plan):
    out = tmp_path / "plan.json"
    assert main(["plan", "torus", "--up", "none", "--resolution", "30", "--base-points", "150", "--quiet", "--frame-id", "base_link",
                 "--out", str(out)]) == 0
    documents = [json.loads(out.read_text())]
    # --frame file with --frame-id: the name given, not object_file
    named = dataclasses.replace(mug_plan, options=dataclasses.replace(mug_plan.options, frame_id="base_link"))
    documents += [json.loads(named.to_json(frame=f)) for f in ("world", "file")]
    for doc in documents:
        headers = [doc["object_transform_stamped"]["header"]]
        headers += [g[k]["header"] for g in grasps(doc) for k in ("pose_stamped", "pregrasp_pose_stamped")]
        assert len(headers) > 2 and all(h == {"frame_id": "base_link"} for h in headers)
        assert doc["frame_id"] == doc["options"]["frame_id"] == "base_link"
        jsonschema.validate(doc, SCHEMA, cls=jsonschema.Draft202012Validator)


def test_older_plans_are_still_read(mug_plan, tmp_path):
    """A cageloop.plan/2 document (no stamped fields) converts between the
    frames without them; the viewer takes /1, /2 and /3."""
    from cageloop.cli.view import SCHEMAS
    from cageloop.planner.report import READABLE_SCHEMAS, document_in_frame

    assert set(READABLE_SCHEMAS) == set(SCHEMAS) == {"cageloop.plan/1", "cageloop.plan/2", "cageloop.plan/3"}
    doc = json.loads(mug_plan.to_json(frame="file"))
    old = {k: v for k, v in json.loads(json.dumps(doc)).items() if k not in ("frame_id", "object_transform_stamped")}
    old["schema"] = "cageloop.plan/2"
    for g in grasps(old):
        for key in ("tcp_offset", "pose_stamped", "pregrasp_pose_stamped", "approach_vector", "approach_distance",
                    "joint_state"):
            del g[key]
    world = document_in_frame(old, "world")
    assert "frame_id" not in world and "pose_stamped" not in grasps(world)[0]
    current = document_in_frame(doc, "world")
    assert "pose_stamped" in grasps(current)[0]
    for a, b in zip(grasps(world), grasps(current)):
        np.testing.assert_allclose(a["pose"], b["pose"], atol=1e-12)
    # the simulator's reader takes both, and refuses a schema it does not know
    from cageloop.sim.candidates import candidates_from_json

    hand = mug_plan.gripper
    for a, b in zip(candidates_from_json(old, hand, np.eye(4)), candidates_from_json(doc, hand, np.eye(4))):
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)
    with pytest.raises(CageloopInputError, match="schema"):
        candidates_from_json(dict(doc, schema="cageloop.plan/9"), hand, np.eye(4))


def test_the_example_in_the_docs_runs_on_a_plan(mug_plan, tmp_path, monkeypatch):
    text = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    code = text.split("```python\n")[1].split("```")[0]
    assert len(code.strip().splitlines()) <= 12 and not any(op in code for op in (" * ", " + ", " - ", " / "))
    named = dataclasses.replace(mug_plan, options=dataclasses.replace(mug_plan.options, frame_id="base_link"))
    (tmp_path / "plan.json").write_text(named.to_json())
    monkeypatch.chdir(tmp_path)
    found = {}
    exec(compile(code, "formats.md", "exec"), found)
    assert found["target"]["header"]["frame_id"] == "base_link"
    assert set(found["target"]["pose"]) == {"position", "orientation"}
    assert found["closed_hand"]["name"][0] == "bh_j11_joint" and len(found["closed_hand"]["position"]) == 7
    assert found["object_tf"]["child_frame_id"] == "object"
