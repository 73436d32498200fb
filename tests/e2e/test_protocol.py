"""How trials apply the simulation protocol (cageloop.sim.protocol, MuJoCo):
the perceived pose moved exactly by the drawn error, tilt only for standing
objects, friction, shaking, held joints, unstable trials and the CLI's
options."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cageloop.sim.protocol import SHAKE, SimProtocol, wilson_interval


def test_perceived_pose_moves_the_centre_of_mass_by_the_drawn_error():
    from cageloop.sim import trials as sim

    com = np.array([0.01, -0.02, 0.05])
    true = sim.rigid(sim.rot_z(30.0), [0.1, 0.2, 0.0])
    pivot = true[:3, :3] @ com + true[:3, 3]
    seen = sim.perceived_pose(true, com, (0.004, -0.003, math.radians(7.0), 0.3, math.radians(4.0)))
    moved = seen[:3, :3] @ com + seen[:3, 3]
    assert np.allclose(moved - pivot, [0.004, -0.003, 0.0], atol=1e-12)
    turn = seen[:3, :3] @ true[:3, :3].T
    assert math.degrees(math.acos(np.clip((np.trace(turn) - 1) / 2, -1, 1))) == pytest.approx(
        math.degrees(math.acos(math.cos(math.radians(7)) * math.cos(math.radians(4)))), abs=0.05)
    flat = sim.perceived_pose(true, com, (0.0, 0.0, 0.0))
    assert np.allclose(flat, true)


def test_trial_motions_tilt_only_standing_objects_and_keep_the_other_draws():
    from cageloop.sim import trials as sim

    proto = SimProtocol().with_levels(perception=3)
    lying, standing = sim.trial_motions(20, 5, proto, stands=False), sim.trial_motions(20, 5, proto, stands=True)
    assert all(m[2][4] == 0.0 for m in lying)
    tilts = np.array([m[2][4] for m in standing])
    assert np.std(tilts) == pytest.approx(proto.perception.tilt, rel=0.5) and np.any(tilts != 0)
    assert [m[:2] for m in lying] == [m[:2] for m in standing]
    assert [m[2][:3] for m in lying] == [m[2][:3] for m in standing]
    xy = np.array([m[2][:2] for m in standing]).ravel()
    assert np.std(xy) == pytest.approx(0.02, rel=0.4)
    exact = sim.trial_motions(5, 5, SimProtocol().with_levels(perception=0), stands=True)
    assert all(m[2] == (0.0, 0.0, 0.0, m[2][3], 0.0) for m in exact)


@pytest.mark.parametrize("args, words", [(["--friction", "-1"], "--friction"), (["--timestep", "1"], "--timestep"),
                                         (["--jobs", "0"], "--jobs")])
def test_bad_protocol_options_end_with_one_line(args, words, tmp_path):
    out = tmp_path / "sim.json"
    run = subprocess.run([sys.executable, "-m", "cageloop", "simulate", "sphere", "--trials", "1", "--out", str(out),
                          *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], run.stderr
    assert not out.exists()


# ---------------------------------------------------------------- in MuJoCo

@pytest.fixture(scope="module")
def box():
    pytest.importorskip("mujoco", reason="MuJoCo is not installed")
    pytest.importorskip("coacd", reason="CoACD is not installed")
    import trimesh

    from cageloop.sim import trials as sim

    return sim.prepare_object(trimesh.creation.box([0.04, 0.06, 0.20]), up="z", mass=0.2)  # taller than the fingers reach


def _topdown_trial(box, protocol):
    from cageloop.planner.hands import load_gripper
    from cageloop.sim import trials as sim

    hand = load_gripper("bh8-282")
    cand = sim.topdown_candidate(box, hand)
    trial = sim.Trial(box, hand, np.eye(4), cand, protocol=protocol)
    return trial, trial.run()


@pytest.mark.parametrize("mu", [1.0, 0.2])
def test_the_hand_s_contacts_use_the_protocol_s_friction(box, mu):
    trial, (ok, why, *_rest) = _topdown_trial(box, SimProtocol(friction=mu))
    hand = trial.hand_geoms
    pairs = [c for c in trial.data.contact[:trial.data.ncon] if {int(c.geom1), int(c.geom2)} & hand]
    assert pairs, why
    assert all(c.friction[0] == pytest.approx(mu) for c in pairs)


def test_a_shaking_trial_moves_and_turns_the_wrist_and_ends_still(box):
    from cageloop.sim import trials as sim

    protocol = SimProtocol(shake=SHAKE)
    trial, _ = _topdown_trial(box, protocol)
    assert trial.model.joint("arm_turn").id >= 0
    seen = {"x": [], "turn": []}
    original = trial.step

    def watching(seconds, control=None, watch=False):
        def spy(s):
            control(s)
            seen["x"].append(float(trial.data.ctrl[trial.act["arm_x"]]))
            seen["turn"].append(float(trial.data.ctrl[trial.act["arm_turn"]]))
        original(seconds, spy if control is not None else None, watch)

    trial.step = watching
    trial.shake(np.zeros(3), SHAKE)
    assert max(seen["x"]) == pytest.approx(SHAKE.amplitude, rel=0.01)
    assert min(seen["x"]) == pytest.approx(-SHAKE.amplitude, rel=0.01)
    assert max(seen["turn"]) == pytest.approx(SHAKE.angle, rel=0.01)
    assert trial.data.ctrl[trial.act["arm_turn"]] == 0.0
    plain = sim.Trial(box, trial.hand, np.eye(4), trial.grasp, protocol=SimProtocol())
    with pytest.raises(KeyError):
        plain.model.joint("arm_turn")


def test_held_finger_joints_give_way_only_past_the_profile_s_holding_torque(box):
    trial, (ok, why, *_rest) = _topdown_trial(box, SimProtocol())
    hold = trial.hand.actuation.holding_torque
    assert hold is not None
    for f in trial.hand.finger_layout:
        for k in range(len(trial.hand.links)):
            i = trial.act[f"{f.name}_j{k}"]
            assert list(trial.model.actuator_forcerange[i]) == pytest.approx([-hold[k], hold[k]])
    assert ok, why


def test_the_result_states_the_protocol_mass_and_interval(tmp_path):
    pytest.importorskip("mujoco", reason="MuJoCo is not installed")
    pytest.importorskip("coacd", reason="CoACD is not installed")
    import json

    out = tmp_path / "sim.json"
    run = subprocess.run([sys.executable, "-m", "cageloop", "simulate", "mug", "--method", "topdown", "--trials", "4",
                          "--perception", "1", "--friction", "0.5", "--shake", "--jobs", "2", "--quiet",
                          "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    proto = doc["settings"]["protocol"]
    assert proto["levels"] == {"perception": 1, "friction": 1, "shake": True}
    assert proto["perception"]["position"] == 0.005 and proto["friction"] == 0.5
    assert doc["object"]["mass"] > 0
    lo, hi = wilson_interval(doc["successes"], len(doc["trials"]))
    assert doc["success_interval"] == [pytest.approx(lo, abs=1e-6), pytest.approx(hi, abs=1e-6)]
    serial = subprocess.run([sys.executable, "-m", "cageloop", "simulate", "mug", "--method", "topdown", "--trials",
                             "4", "--perception", "1", "--friction", "0.5", "--shake", "--quiet"],
                            capture_output=True, text=True, timeout=600)
    strip = lambda d: [{k: v for k, v in t.items() if k != "wall_seconds"} for t in d["trials"]]
    assert strip(json.loads(serial.stdout)) == strip(doc)  # 2 processes give the trials of 1


def test_a_friction_grasp_that_holds_at_mu_1_drops_the_box_when_slippery(box):
    _, (held, why, *_rest) = _topdown_trial(box, SimProtocol(friction=1.0))
    assert held, why
    _, (held, why, *_rest) = _topdown_trial(box, SimProtocol(friction=0.02))
    assert not held and why in ("dropped during lift", "slipped in the hand")


def test_a_trial_that_goes_numerically_unstable_is_not_judged_as_a_grasp(box):
    from cageloop.planner.hands import load_gripper
    from cageloop.sim import trials as sim

    hand = load_gripper("bh8-282")
    cand = sim.topdown_candidate(box, hand)
    trial = sim.Trial(box, hand, np.eye(4), cand)
    assert not trial.went_unstable()
    trial.data.qfrc_applied[trial.model.joint("object").dofadr[0]] = 1e30  # a force no integrator survives
    with sim.mujoco_warnings() as warnings:
        trial.step(0.01)
    assert trial.went_unstable() and "unstable" in warnings[0]
    assert not Path("MUJOCO_LOG.TXT").exists()  # collected, not written into the working folder
