"""The antipodal friction-grasp baseline (cageloop.sim.antipodal) holds a
box in MuJoCo."""

import pytest
import trimesh

pytest.importorskip("mujoco", reason="the grasp-and-lift trials need mujoco")

from cageloop.planner.gripper import HandModel  # noqa: E402

from cageloop.planner.hands import load_gripper
from cageloop.sim.antipodal import antipodal_grasps  # noqa: E402

HAND = load_gripper("bh8-282")


def test_antipodal_grasp_lifts_a_box_in_mujoco():
    pytest.importorskip("coacd", reason="the simulator's convex decomposition needs coacd")
    from cageloop.sim import trials as sim

    obj = sim.prepare_object(trimesh.creation.box([0.05, 0.05, 0.08]), up="z")
    cands = antipodal_grasps(obj.mesh, HAND, table=0.0)  # the rest frame: the table top is z = 0
    cand, reason = sim.choose(HandModel(HAND), obj, cands)
    assert reason == "" and cand.label.startswith("antipodal")
    result = sim.run_trial(obj, HAND, cand)
    print(f"{cand.label}: {result.detail}, {result.contacts} finger links touching")
    assert result.success, result.detail
