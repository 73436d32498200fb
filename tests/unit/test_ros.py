"""Poses and joint targets in ROS's conventions (cageloop.planner.ros and the
profiles' [joints] and tcp_offset), and bad frame ids and profiles refused."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cageloop.cli.main import main
from cageloop.core.errors import CageloopInputError
from cageloop.planner.gripper import PROFILE_DIR, HandPose
from cageloop.planner.hands import load_gripper

#: off the hand frame's origin on every axis, so a wrong sign or axis shows
TCP = [0.03, -0.01, 0.02]


def bh8_profile(**changes) -> dict:
    """The bundled BH8-282 profile as a dict, with `changes`."""
    data = tomllib.loads((PROFILE_DIR / "bh8-282.toml").read_text())
    return {**data, **changes}


def test_a_mapping_with_offset_sign_and_scale_and_the_defaults():
    pose = HandPose(60.0, [(90.0, 10.0), (45.0, 0.0), (0.0, 30.0)])
    sdh = load_gripper("sdh2").joint_state(pose)
    assert sdh["name"] == ["sdh_knuckle_joint", "sdh_finger_22_joint", "sdh_finger_23_joint", "sdh_finger_12_joint",
                           "sdh_finger_13_joint", "sdh_thumb_2_joint", "sdh_thumb_3_joint"]
    # the SDH's proximal 0 points straight out of the palm: cageloop's 90
    np.testing.assert_allclose(sdh["position"], np.radians([30, 0, 10, -45, 0, -90, 30]), atol=1e-9)
    data = bh8_profile(joints={"F2_distal": {"name": "tip2", "sign": -1, "offset": 0.25}, "F1_proximal": "knuckle1"})
    custom = load_gripper(data).joint_state(pose)
    assert custom["name"] == ["spread", "knuckle1", "F1_distal", "F2_proximal", "tip2", "F3_proximal", "F3_distal"]
    np.testing.assert_allclose(custom["position"], [*np.radians([60, 90, 10, 45]), 0.25, *np.radians([0, 30])],
                               atol=1e-9)
    # the overrides keep the mapping and the TCP
    hand = load_gripper(bh8_profile(tcp_offset=TCP)).with_overrides(finger_radius=0.01)
    assert hand.tcp_offset == tuple(TCP) and hand.joints == load_gripper("bh8-282").joints


@pytest.mark.parametrize("frame_id", ["", "base link", "/base_link", "object"])
def test_a_bad_frame_id_is_refused(frame_id, capsys):
    assert main(["plan", "torus", "--resolution", "30", "--frame-id", frame_id, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cageloop: error: frame-id")


BAD_PROFILES = {
    "unknown joint": ('[joints]\nF4_proximal = "j4"\n', "unknown [joints] key(s) F4_proximal"),
    "unknown field": ('[joints]\nspread = { name = "s", gain = 2 }\n', "unknown [joints] spread field(s) gain"),
    "bad sign": ('[joints]\nspread = { name = "s", sign = 2 }\n', "sign must be 1 or -1"),
    "same name": ('[joints]\nF1_proximal = "j"\nF2_proximal = "j"\n', "names j for more than one joint"),
    "short tcp": ("tcp_offset = [0.0, 0.1]\n", "tcp_offset must be 3 numbers"),
    "text tcp": ('tcp_offset = ["0", 0, 0]\n', "tcp_offset must be 3 numbers"),
    "far tcp": ("tcp_offset = [0.0, 0.0, 50.0]\n", "give metres"),
}


def profile_file(folder: Path, extra: str) -> Path:
    """A BH8-282-like profile with `extra` TOML: top-level keys above its tables."""
    text = 'name = "test-hand"\nfinger_radius = 0.0125\nfinger_length = 0.13\n'
    tables = '[[finger]]\nname = "F1"\nbase = [0.025, 0.025]\nspreads = true\n' \
             '[[finger]]\nname = "F2"\nbase = [0.025, -0.025]\nspreads = true\n' \
             '[[finger]]\nname = "F3"\nbase = [-0.025, 0.0]\n'
    top, _, table = extra.partition("[joints]")
    path = folder / "hand.toml"
    path.write_text(text + top + tables + ("[joints]" + table if table else ""))
    return path


@pytest.mark.parametrize("case", sorted(BAD_PROFILES))
def test_a_bad_joint_table_or_tcp_offset_is_refused_in_one_line(case, tmp_path, capsys):
    extra, words = BAD_PROFILES[case]
    path = profile_file(tmp_path, extra)
    with pytest.raises(CageloopInputError, match=re.escape(words)):
        load_gripper(str(path))
    out = tmp_path / "plan.json"
    assert main(["plan", "torus", "--gripper", str(path), "--resolution", "30", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cageloop: error: gripper profile") and words in err[0], err
    assert not out.exists()


def test_the_command_exits_2_for_a_bad_profile(tmp_path):
    for case in ("unknown joint", "short tcp"):
        path = profile_file(tmp_path, BAD_PROFILES[case][0])
        run = subprocess.run([sys.executable, "-m", "cageloop", "plan", "torus", "--gripper", str(path), "--quiet"],
                             capture_output=True, text=True, timeout=300)
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 2 and len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
        assert run.stdout == ""


def test_a_profile_without_joints_uses_cageloop_names(tmp_path):
    hand = load_gripper(str(profile_file(tmp_path, "")))
    assert [j.name for j in hand.joints] == ["spread", "F1_proximal", "F1_distal", "F2_proximal", "F2_distal",
                                             "F3_proximal", "F3_distal"]
    assert hand.tcp_offset == (0.0, 0.0, 0.0)
    state = hand.joint_state(HandPose(20.0, [(10.0, 5.0)] * 3))
    np.testing.assert_allclose(state["position"], np.radians([20, 10, 5, 10, 5, 10, 5]), atol=1e-9)
