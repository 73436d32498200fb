"""The table and obstacles in the hand check (cageloop.planner.scene), and
the same scene in plan and simulate."""

import json
import math

import numpy as np
import pytest
import trimesh

import cageloop
from cageloop.io.shapes import mug
from cageloop.planner.gripper import HandModel
from cageloop.planner.hands import load_gripper
from cageloop.planner.scene import APPROACH, SCENE_MARGIN
from cageloop.sim import trials as sim
from cageloop.sim.candidates import candidates_from_plan
from cageloop.core.topology import circle, linking_number

HAND = load_gripper("bh8-282")


def y_up(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as a Y-up file stores it: its up (+z) along +y."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    return out


def lowest_hand_point(pose, hand_pose) -> float:
    """Lowest height (m) any hand sample reaches, its capsule radius below its axis."""
    axes, radii, palm = HandModel(HAND).sample_points(hand_pose, pose)
    return min(float((axes[:, 2] - radii).min()), float(palm[:, 2].min()))


@pytest.fixture(scope="module")
def y_up_plan():
    return cageloop.plan(y_up(mug()), seed=0)


def test_a_y_up_mug_is_planned_standing_on_its_table(y_up_plan):
    doc = y_up_plan.to_dict(timings=False)
    transform = np.asarray(doc["object"]["transform"])
    assert np.allclose(transform[:3, :3] @ [0, 1, 0], [0, 0, 1])
    support = doc["scene"]["support"]
    bottom = float(y_up_plan.object.mesh.vertices[:, 2].min())
    assert support[:3] == [0.0, 0.0, 1.0] and support[3] == pytest.approx(bottom, abs=1e-7)
    assert any("turned" in w for w in y_up_plan.warnings)


def test_no_feasible_hand_meets_the_table_on_its_way_in_or_wrapped(y_up_plan):
    table = y_up_plan.placement.scene.support[3]
    feasible = [l for l in y_up_plan.loops if l.grasp.feasible]
    assert feasible
    for loop in feasible:
        g = loop.grasp
        for s in np.linspace(0.0, APPROACH, 21):
            frame = g.pose.copy()
            frame[:3, 3] += s * frame[:3, 0]
            assert lowest_hand_point(frame, g.pregrasp) >= table
        assert lowest_hand_point(g.pose, g.wrapped) >= table


def test_every_loop_keeps_a_finger_off_the_table(y_up_plan):
    table = y_up_plan.placement.scene.support[3]
    low = min(float(l.points[:, 2].min()) for l in y_up_plan.loops)
    assert low >= table + HAND.finger_radius + SCENE_MARGIN - 1e-6
    assert not any("the loop passes" in l.grasp.reason for l in y_up_plan.loops)


def test_a_torus_lying_on_its_table_has_no_loop_and_the_message_says_why():
    """Every loop through a flat torus's hole would pass between the torus
    and the table: there is none, and the message says how to get one.
    Held 50 mm above the table (a fixture), its loops through the hole come
    back, each a finger's radius and the margin above the table."""
    fast = dict(resolution=30, base_points=100)
    lying = cageloop.plan("torus", **fast)
    assert lying.loops == [] and "--fixture" in lying.message and "--up none" in lying.message
    held = cageloop.plan("torus", fixture=0.05, **fast)
    table = held.placement.scene.support[3]
    core = circle([0, 0, 0], [0, 0, 1], 0.05)
    assert held.loops and round(abs(linking_number(held.loops[0].points, core))) == 1
    assert min(float(l.points[:, 2].min()) for l in held.loops) >= table + HAND.finger_radius + SCENE_MARGIN - 1e-6


def test_an_obstacle_where_the_hand_would_be_turns_it_away():
    free = cageloop.plan("mug", seed=0, up="none")
    best = next(l for l in free.loops if l.grasp.feasible)
    palm = best.grasp.pose[:3, 3] + 0.06 * best.grasp.pose[:3, 0]  # behind the palm face, where the hand comes in
    wall = trimesh.creation.box([0.03, 0.03, 0.03])
    wall.apply_translation(palm)
    blocked = cageloop.plan("mug", seed=0, up="none", obstacles=[wall])
    same = [l for l in blocked.loops if l.points.shape == best.points.shape and np.allclose(l.points, best.points)]
    assert same and not (same[0].grasp.feasible and np.allclose(same[0].grasp.pose, best.grasp.pose))
    check = cageloop.planner.scene.Obstacle.of("wall", wall)
    for loop in blocked.loops:
        if loop.grasp.feasible:
            axes, radii, palm_pts = HandModel(HAND).sample_points(loop.grasp.wrapped, loop.grasp.pose)
            assert (check.distance(axes) - radii).min() >= 0
            for frame in cageloop.planner.scene.approach_frames(loop.grasp.pose):
                axes, radii, palm_pts = HandModel(HAND).sample_points(loop.grasp.pregrasp, frame)
                assert (check.distance(axes) - radii).min() >= 0 and check.distance(palm_pts).min() >= 0
    doc = blocked.to_dict(timings=False)
    assert doc["scene"]["obstacles"][0]["name"] == "obstacle 1"
    assert np.allclose(doc["scene"]["obstacles"][0]["bounds"], wall.bounds)


def test_the_simulator_refuses_nothing_the_planner_called_feasible_for_the_table(y_up_plan, tmp_path):
    obj = sim.prepare_object(y_up(mug()), up="auto")
    doc = json.loads(y_up_plan.to_json())
    cands = sim.plan_candidates(obj, HAND, "cageloop", plan_doc=doc)
    model = HandModel(HAND)
    feasible = [c for c in cands if c.feasible]
    assert feasible
    for cand in feasible:
        assert "table" not in sim.execution_conflict(model, obj, cand)
    chosen, reason = sim.choose(model, obj, cands)
    assert reason == "" and chosen.feasible
    result = sim.run_trial(obj, HAND, chosen, angle=0.0)
    assert result.failure != "collision on approach", result.detail


def test_simulate_does_not_execute_an_infeasible_grasp_unless_asked(tmp_path):
    obj = sim.prepare_object("mug")
    plan = cageloop.plan(obj.mesh.copy(), seed=0, up="z", table_height=0.0)
    cands = [c for c in candidates_from_plan(plan, "cageloop", np.eye(4)) if not c.feasible]
    assert cands
    refused = sim.simulate(None, trials=2, obj=obj, candidates=cands)
    assert refused.success_rate == 0.0
    assert all(t.failure == "no feasible grasp" for t in refused.trials)
    assert cands[0].reason in refused.trials[0].detail
    chosen, _ = sim.choose(HandModel(HAND), obj, cands, allow_infeasible=True)
    assert chosen is not None and not chosen.feasible


def test_poses_in_the_file_frame_are_the_world_poses_turned_back(y_up_plan):
    world = json.loads(y_up_plan.to_json())
    file = json.loads(y_up_plan.to_json(frame="file"))
    assert (world["frame"], file["frame"]) == ("world", "file")
    transform = np.asarray(world["object"]["transform"])
    for w, f in zip(world["loops"], file["loops"]):
        np.testing.assert_allclose(np.asarray(f["points"]) @ transform[:3, :3].T, w["points"], atol=2e-7)
        np.testing.assert_allclose(transform @ np.asarray(f["grasp"]["pose"]), w["grasp"]["pose"], atol=2e-7)
    # the file frame of a Y-up file: the table's normal is the file's +y
    np.testing.assert_allclose(file["scene"]["support"][:3], [0, 1, 0], atol=1e-7)
    # the simulator takes either and executes the same hands
    obj = sim.prepare_object(y_up(mug()))
    a = sim.plan_candidates(obj, HAND, "cageloop", plan_doc=world)
    b = sim.plan_candidates(obj, HAND, "cageloop", plan_doc=file)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.pose, y.pose, atol=1e-6)
