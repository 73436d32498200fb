"""Hands from MJCF and URDF (cageloop.planner.hand_import): the measured Gripper
of hands written for the tests (tests/e2e/hands/) against closed-form answers,
its kinematics against MuJoCo's, planning and simulating with it, and bad
input as one line and exit 2."""

import json
import math
import shutil
import subprocess
import sys
from dataclasses import fields, replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

import cageloop
from cageloop.cli.main import main
from cageloop.core.errors import CageloopInputError
from cageloop.planner.gripper import HandModel, make_gripper
from cageloop.planner.hands import load_gripper
from cageloop.planner.hand_import import import_hand, measure_hand

HANDS = Path(__file__).with_name("hands")
BARRETT = HANDS / "barrett_like.xml"
TWO_MJCF = HANDS / "two_finger.xml"
TWO_URDF = HANDS / "two_finger.urdf"
FAST = ["--up", "none", "--resolution", "30", "--base-points", "150", "--quiet"]
#: Fields that say where a hand comes from, not what it is.
PROVENANCE = {"name", "joints", "source", "actuation"}


def test_the_barrett_like_hand_measures_as_the_bh8_282_profile():
    """barrett_like.xml is built to bh8-282's dimensions (its comment): every
    value the planner and the simulator use comes back, within 1e-6."""
    hand, profile = import_hand(BARRETT), load_gripper("bh8-282")
    assert hand.name == "barrett-like"
    assert hand.finger_radius == pytest.approx(0.0125, abs=1e-6)
    assert hand.finger_length == pytest.approx(0.13, abs=1e-6)  # 0.070 + 0.0475 + 0.0125
    assert hand.links == pytest.approx((0.070, 0.058), abs=1e-6)  # axis to axis; distal axis to the tip site
    for f in fields(hand):
        if f.name not in PROVENANCE:
            assert getattr(hand, f.name) == pytest.approx(getattr(profile, f.name), abs=1e-6), f.name
    act = hand.actuation
    assert (act.hand_mass, act.proximal_torque, act.distal_torque, act.spread_torque) == pytest.approx(
        (1.2, 1.5, 0.8, 2.0), abs=1e-9)  # body masses; forcerange x gear (the spread's gear is 2)
    assert act.holding_torque == (2.5, 1.1)  # the mapping's [actuation]
    assert "holding_torque: the mapping's [actuation]" in act.source and "defaults" not in act.source
    assert "distal_coupling (joint equalities)" in hand.source and "defaulted" not in hand.source


def test_the_barrett_like_hands_joints_map_to_its_own_names_and_senses():
    """The spread hinge turns one finger by half the spread; finger 3's
    hinges turn the other way (sign -1), its ranges negative, and its
    limits still read 0 to 220 and 0 to 100 degrees."""
    joints = {j.key: j for j in import_hand(BARRETT).joints}
    assert [(k, j.name, j.sign, j.scale, j.offset) for k, j in joints.items()] == [
        ("spread", "j11", 1, 0.5, 0.0), ("F1_proximal", "j12", 1, 1.0, 0.0), ("F1_distal", "j13", 1, 1.0, 0.0),
        ("F2_proximal", "j22", 1, 1.0, 0.0), ("F2_distal", "j23", 1, 1.0, 0.0),
        ("F3_proximal", "j32", -1, 1.0, 0.0), ("F3_distal", "j33", -1, 1.0, 0.0)]


def test_the_two_finger_box_hand_measures_its_closed_form_values():
    """Box fingers 0.024 m thick in the flexion plane and 0.020 m along the
    hinge, standing straight out of a box palm with a flange behind it."""
    hand = import_hand(TWO_MJCF)
    assert hand.name == "two-finger" and hand.fingers == 2
    assert hand.finger_radius == pytest.approx(0.010, abs=1e-9)  # half the smaller cross-section
    assert hand.finger_length == pytest.approx(math.hypot(0.05 + 0.04, 0.012), abs=1e-9)  # the far corner
    assert hand.links == pytest.approx((0.05, 0.04 - 0.010), abs=1e-9)  # distal: its reach less r
    assert hand.palm_radius == pytest.approx(math.hypot(0.05, 0.02), abs=1e-9)  # the disc over the box
    assert hand.palm_thickness == pytest.approx(0.03 + 0.02, abs=1e-9)  # box and flange
    assert [(f.name, f.base, f.spreads) for f in hand.finger_layout] == [
        ("F1", pytest.approx((0.04, 0.0)), False), ("F2", pytest.approx((-0.04, 0.0)), False)]
    assert hand.tcp_offset == pytest.approx((-0.1, 0.0, 0.0))  # 0.1 m in front of the palm face
    assert hand.proximal_limits == pytest.approx((0.0, 120.0)) and hand.distal_limits == pytest.approx((0.0, 90.0))
    assert hand.distal_coupling == 0.0
    # at rest the fingers stand straight out (cageloop's 90 degrees): offsets of a quarter turn
    assert [(j.key, j.sign, j.offset) for j in hand.joints] == [
        ("F1_proximal", -1, pytest.approx(math.pi / 2)), ("F1_distal", -1, 0.0),
        ("F2_proximal", 1, pytest.approx(-math.pi / 2)), ("F2_distal", 1, 0.0)]
    rest = [f.rest for f in measure_hand(TWO_MJCF).fingers]
    assert rest == [pytest.approx((0.0, 90.0, 0.0))] * 2
    act = hand.actuation
    geoms = 0.1 * 0.04 * 0.03 + math.pi * 0.03**2 * 0.02 + 2 * 0.024 * 0.02 * (0.05 + 0.04)  # m^3
    assert act.hand_mass == pytest.approx(1000 * geoms, abs=1e-8)  # MuJoCo's default density
    assert (act.proximal_torque, act.distal_torque) == (2.0, 1.0)  # the joints' actuatorfrcrange
    assert "spread_torque, holding_torque: cageloop's defaults" in act.source
    assert "defaulted: distal_coupling" in hand.source


def test_the_urdf_of_the_two_finger_hand_measures_as_its_mjcf():
    """The same hand in URDF (boxes, a cylinder, a TCP link on a fixed
    joint, efforts for torques), read with the same mapping."""
    mjcf, urdf = import_hand(TWO_MJCF), import_hand(TWO_URDF)
    for f in fields(mjcf):
        if f.name not in {"source", "actuation"}:
            assert getattr(urdf, f.name) == pytest.approx(getattr(mjcf, f.name), abs=1e-9), f.name
    assert urdf.actuation.hand_mass == pytest.approx(mjcf.actuation.hand_mass, abs=1e-6)
    assert (urdf.actuation.proximal_torque, urdf.actuation.distal_torque) == (2.0, 1.0)
    assert "two_finger.urdf (URDF)" in urdf.source


#: model → (rest pose mapping changes, the distal body and its tip point in that body's frame, per finger)
TIPS = {
    BARRETT: {"F1": ("F1_dist", (0.058, 0, 0)), "F2": ("F2_dist", (0.058, 0, 0)), "F3": ("F3_dist", (0.058, 0, 0))},
    TWO_MJCF: {"F1": ("f1_dist", (0, 0, 0.03)), "F2": ("f2_dist", (0, 0, 0.03))},
    TWO_URDF: {"F1": ("f1_dist", (0, 0, 0.03)), "F2": ("f2_dist", (0, 0, 0.03))},
}
BENT = {"pose": {"j11": 0.2, "j21": 0.2, "j12": 0.3, "j22": 0.3, "j32": -0.3}}


def _mapping(model: Path, **changes) -> dict:
    import tomllib

    return {**tomllib.loads(model.with_suffix(".toml").read_text()), **changes}


@pytest.mark.parametrize("model, changes", [(BARRETT, {}), (BARRETT, BENT), (TWO_MJCF, {}), (TWO_URDF, {})],
                         ids=["barrett", "barrett-measured-bent", "two-finger-mjcf", "two-finger-urdf"])
def test_the_imported_kinematics_are_the_models(model, changes):
    """For any joint angles within the limits, the model's joints set
    through the imported joint maps put MuJoCo's joint axes and fingertips
    where cageloop's HandModel puts them, in the measured hand frame; also
    when the hand is measured in a bent rest pose (offsets from qpos)."""
    measured = measure_hand(model, _mapping(model, **changes))
    g, frame = measured.gripper, measured.frame
    spec = mujoco.MjSpec.from_file(str(model))
    spec.compiler.fusestatic = False
    m = spec.compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(8):
        spread = rng.uniform(*g.spread_limits)
        angles = [(rng.uniform(*g.proximal_limits), rng.uniform(*g.distal_limits)) for _ in g.finger_layout]
        degrees = {f"{f.name}_spread": spread for f in g.finger_layout}
        for f, (p, q) in zip(g.finger_layout, angles):
            degrees[f"{f.name}_proximal"], degrees[f"{f.name}_distal"] = p, q
        d.qpos[:] = m.qpos0
        for j in measured.model_joints:
            d.qpos[m.jnt_qposadr[m.joint(j.name).id]] = j.position(degrees[j.key])
        mujoco.mj_kinematics(m, d)
        hand = lambda p: frame[:3, :3].T @ (p - frame[:3, 3])
        for f, finger_angles in zip(g.finger_layout, angles):
            expected = HandModel(g).finger_points(f, spread, list(finger_angles))
            joints = {j.key: j.name for j in measured.model_joints}
            got = [hand(d.xanchor[m.joint(joints[f"{f.name}_{role}"]).id]) for role in ("proximal", "distal")]
            body, tip = TIPS[model][f.name]
            b = m.body(body).id
            got.append(hand(d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(tip, float)))
            assert np.abs(np.array(got) - expected).max() < 1e-9, (f.name, spread, finger_angles)


def test_a_hand_measured_in_another_rest_pose_is_the_same_gripper():
    """Measured with spread and proximal joints turned (a pose table), the
    Barrett-like hand is the same Gripper: lengths are taken from the
    proximal axis and offsets include the rest values."""
    bent = measure_hand(BARRETT, _mapping(BARRETT, **BENT))
    assert [f.rest for f in bent.fingers] == [pytest.approx((math.degrees(0.4), math.degrees(0.3), 0.0))] * 2 + [
        pytest.approx((0.0, math.degrees(0.3), 0.0))]
    _assert_same_hand(bent.gripper, import_hand(BARRETT))


def _assert_same_hand(a, b):
    """Every field of Grippers `a` and `b` but their sources within 1e-9."""
    for f in fields(a):
        if f.name not in ("source", "actuation"):
            assert getattr(a, f.name) == pytest.approx(getattr(b, f.name), abs=1e-9), f.name
    assert replace(a.actuation, source="") == replace(b.actuation, source="")


def test_an_imported_hand_is_a_profile_again():
    """Gripper.to_profile: the dict a JSON request to cageloop serve may
    carry, whose make_gripper is the same hand."""
    for hand in (import_hand(BARRETT), import_hand(TWO_URDF), load_gripper("sdh2")):
        profile = hand.to_profile()
        assert make_gripper(json.loads(json.dumps(profile))) == hand


def test_a_plan_with_the_imported_barrett_has_the_bh8_282_loops(tmp_path):
    """Same object, same options: the loops planned with the hand read from
    barrett_like.xml (command line) are the bh8-282 profile's (API)."""
    out = tmp_path / "plan.json"
    assert main(["plan", "torus", "--gripper", str(BARRETT), *FAST, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["gripper"]["name"] == "barrett-like" and doc["gripper"]["finger_radius"] == pytest.approx(0.0125)
    assert [j["name"] for j in doc["gripper"]["joints"]] == ["j11", "j12", "j13", "j22", "j23", "j32", "j33"]
    reference = cageloop.plan("torus", gripper="bh8-282", up="none", resolution=30, base_points=150)
    assert len(doc["loops"]) == len(reference.loops) > 0
    assert [l["length"] for l in doc["loops"]] == pytest.approx([l.length for l in reference.loops], abs=1e-9)


def _run(*args):
    proc = subprocess.run([sys.executable, "-m", "cageloop", *args], capture_output=True, text=True, timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


def test_simulate_runs_trials_with_imported_hands(tmp_path):
    """cageloop simulate: the Barrett-like hand lifts the mug with a plan
    made with it at a low resolution; the two-finger URDF, its mapping
    given with --gripper-map from elsewhere, runs a top-down trial."""
    plan_json, sim_json = tmp_path / "plan.json", tmp_path / "sim.json"
    code, _, err = _run("plan", "mug", "--gripper", str(BARRETT), "--resolution", "30", "--base-points", "150",
                        "--quiet", "--out", str(plan_json))
    assert code == 0, err
    code, _, err = _run("simulate", "mug", "--gripper", str(BARRETT), "--plan", str(plan_json), "--trials", "1",
                        "--quiet", "--out", str(sim_json))
    assert code == 0, err
    doc = json.loads(sim_json.read_text())
    assert doc["gripper"] == "barrett-like" and len(doc["trials"]) == 1
    assert doc["trials"][0]["success"], doc["trials"][0]["detail"]
    urdf = tmp_path / "hand.urdf"
    shutil.copy(TWO_URDF, urdf)  # no mapping beside it
    code, _, err = _run("simulate", "sphere", "--method", "topdown", "--gripper", str(urdf), "--gripper-map",
                        str(TWO_URDF.with_suffix(".toml")), "--trials", "1", "--quiet", "--out", str(sim_json))
    assert code == 0, err
    doc = json.loads(sim_json.read_text())
    assert doc["gripper"] == "two-finger" and len(doc["trials"]) == 1 and doc["trials"][0]["failure"] in (
        None, "collision on approach", "no closure", "dropped during lift", "slipped in the hand", "no grasp")


def test_batch_plans_with_an_imported_hand_and_resumes(tmp_path):
    """cageloop batch --gripper FILE.urdf --gripper-map FILE: the plans are
    the measured hand's, and a second run finds them done for that hand."""
    out = tmp_path / "out"
    args = ["batch", "torus", "--out", str(out), "--gripper", str(TWO_URDF), "--gripper-map",
            str(TWO_URDF.with_suffix(".toml")), "--backend", "process", "--workers", "1", "--up", "none",
            "--resolution", "24", "--base-points", "60", "--quiet"]
    code, stdout, err = _run(*args)
    assert code == 0, err
    doc = json.loads((out / "torus.json").read_text())
    assert doc["gripper"]["name"] == "two-finger" and doc["gripper"]["finger_radius"] == pytest.approx(0.01)
    assert doc["gripper"]["finger_length"] == pytest.approx(math.hypot(0.09, 0.012), abs=1e-9)
    code, stdout, err = _run(*args)
    assert code == 0, err
    assert stdout.splitlines()[1].split()[:4] == ["1", "0", "1", "0"]  # objects, planned, skipped, failed


def _bad_hands(tmp: Path) -> dict:
    """case → (gripper argument, extra options, words of the message)."""
    alone = tmp / "alone" / "hand.xml"
    alone.parent.mkdir()
    shutil.copy(BARRETT, alone)
    wrong_joint = tmp / "wrong_joint.xml"
    shutil.copy(BARRETT, wrong_joint)
    wrong_joint.with_suffix(".toml").write_text(
        BARRETT.with_suffix(".toml").read_text().replace('["j22", "j23"]', '["j22", "j99"]'))
    bare = tmp / "bare.xml"  # finger 2's distal capsule collides with nothing
    bare.write_text(BARRETT.read_text().replace(
        '<geom type="capsule" fromto="0 0 0 0.0475 0 0" size="0.0125" mass="0.06"/>\n            <site name="F2_tip"',
        '<geom type="capsule" fromto="0 0 0 0.0475 0 0" size="0.0125" mass="0.06" contype="0" conaffinity="0"/>'
        '\n            <site name="F2_tip"'))
    shutil.copy(BARRETT.with_suffix(".toml"), bare.with_suffix(".toml"))
    meshless = tmp / "meshless.urdf"
    meshless.write_text(TWO_URDF.read_text().replace(
        '<geometry><box size="0.024 0.02 0.04"/></geometry>', '<geometry><mesh filename="meshes/tip.stl"/></geometry>',
        1))
    shutil.copy(TWO_URDF.with_suffix(".toml"), meshless.with_suffix(".toml"))
    typo = tmp / "typo.toml"
    typo.write_text('approch = "z"\n' + TWO_URDF.with_suffix(".toml").read_text())
    broken = tmp / "broken.xml"
    broken.write_text("<mujoco><worldbody><body></mujoco>")
    shutil.copy(BARRETT.with_suffix(".toml"), broken.with_suffix(".toml"))
    return {
        "no mapping": (str(alone), [], "needs a mapping"),
        "a joint not in the model": (str(wrong_joint), [], "no joint 'j99' in the model"),
        "a finger without collision geometry": (str(bare), [], "F2's distal link has no collision geometry"),
        "a missing URDF mesh": (str(meshless), [], "mesh file 'meshes/tip.stl' is missing"),
        "a mapping with an unknown key": (str(TWO_MJCF), ["--gripper-map", str(typo)], "unknown key(s) approch"),
        "a missing mapping file": (str(TWO_MJCF), ["--gripper-map", str(tmp / "none.toml")], "no such file"),
        "a mapping for a profile": ("bh8-282", ["--gripper-map", str(typo)], "goes with a hand model"),
        "a mapping given as the gripper": (str(BARRETT.with_suffix(".toml")), [], "is a hand mapping"),
        "a model MuJoCo cannot read": (str(broken), [], "cannot read hand model"),
    }


def test_bad_hands_are_one_line_and_exit_2(tmp_path, capsys):
    for case, (gripper, extra, words) in _bad_hands(tmp_path).items():
        assert main(["plan", "torus", "--gripper", gripper, *extra, *FAST]) == 2, case
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cageloop: error: ") and words in lines[0], (case, lines)
    code, out, err = _run("simulate", "mug", "--gripper", str(tmp_path / "alone" / "hand.xml"), "--quiet")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "needs a mapping" in err


def test_bad_hands_raise_one_line_from_the_api(tmp_path):
    for case, (gripper, extra, words) in _bad_hands(tmp_path).items():
        mapping = extra[1] if extra else None
        with pytest.raises(CageloopInputError) as info:
            if mapping is None:
                cageloop.plan("torus", gripper=gripper, up="none", resolution=30, base_points=150)
            else:
                load_gripper(gripper, mapping)
        assert words in str(info.value) and "\n" not in str(info.value), case


def test_a_keyframe_and_collision_groups_choose_the_pose_and_the_geoms(tmp_path):
    """``pose`` may name a keyframe (the same bent pose as the table form
    gives the same Gripper); ``collision_groups`` chooses the geoms
    measured: group 0 holds every capsule and the palm, group 1 only the
    palm's badge, which leaves the fingers without collision geometry."""
    keyed = tmp_path / "keyed.xml"
    qpos = "0.2 0.3 0 0.2 0.3 0 -0.3 0"  # j11 j12 j13 j21 j22 j23 j32 j33
    keyed.write_text(BARRETT.read_text().replace("</mujoco>", f'<keyframe><key name="bent" qpos="{qpos}"/>'
                                                              f"</keyframe>\n</mujoco>"))
    straight = import_hand(BARRETT)
    for hand in (import_hand(keyed, _mapping(BARRETT, pose="bent")),
                 import_hand(BARRETT, _mapping(BARRETT, collision_groups=[0]))):
        _assert_same_hand(hand, straight)
    with pytest.raises(CageloopInputError, match="no keyframe 'open'"):
        import_hand(keyed, _mapping(BARRETT, pose="open"))
    with pytest.raises(CageloopInputError, match=r"link has no collision geometry \(geoms of group 1\)"):
        import_hand(BARRETT, _mapping(BARRETT, collision_groups=[1]))
