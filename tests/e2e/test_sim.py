"""Stage 11: the MuJoCo grasp-and-lift simulator (cageloop.sim.trials).

The simulator must be able to say yes (the mug's best cageloop grasp
holds) and no (the same hand placed beside the mug closes on nothing); its
hand must be the interference check's hand (MuJoCo sites = finger_points);
the mug's convex decomposition must keep the handle hole open."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("coacd")

from cageloop.core.errors import CageloopInputError  # noqa: E402
from cageloop.planner.gripper import HandModel  # noqa: E402
from cageloop.planner.hands import load_gripper
from cageloop.sim import trials as sim  # noqa: E402
from cageloop.sim.candidates import Candidate, candidates_from_plan  # noqa: E402
from cageloop.sim.decompose import Decomposition, mug_hole_probe, probe_points  # noqa: E402
from cageloop.sim.protocol import SimProtocol  # noqa: E402
from cageloop.sim.scene import ObjectBody, scene_model, scene_spec  # noqa: E402

HAND = load_gripper("bh8-282")


@pytest.fixture(scope="module")
def mug():
    return sim.prepare_object("mug")


@pytest.fixture(scope="module")
def mug_candidates(mug):
    return sim.plan_candidates(mug, HAND, "cageloop")


def test_mjcf_kinematics_match_finger_points():
    import mujoco
    import trimesh

    box = trimesh.creation.box([0.05] * 3)
    body = ObjectBody([(box.vertices, box.faces)], 0.1, np.zeros(3), np.eye(3) * 1e-4)
    rot = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    pos = np.array([0.3, 0.1, 0.5])
    model = scene_model(body, [2, 0, 0.025], [1, 0, 0, 0], HAND, pos, rot)
    data = mujoco.MjData(model)
    hm = HandModel(HAND)
    postures = [(0.0, [(0, 0)] * 3), (40.0, [(30, 60), (90, 10), (150, 90)]), (180.0, [(220, 100), (5, 0), (57, 76)])]
    for spread, angles in postures:
        for f, a in zip(HAND.finger_layout, angles):
            if f.spreads:
                data.joint(f"{f.name}_spread").qpos = math.radians(spread) / 2
            for k in range(len(HAND.links)):
                data.joint(f"{f.name}_j{k}").qpos = math.radians(a[k])
        mujoco.mj_kinematics(model, data)
        for f, a in zip(HAND.finger_layout, angles):
            want = hm.finger_points(f, spread, a) @ rot.T + pos
            got = np.array([data.site(f"{f.name}_j0").xpos, data.site(f"{f.name}_j1").xpos,
                            data.site(f"{f.name}_tip").xpos])
            np.testing.assert_allclose(got, want, atol=1e-9)


def test_scene_spec_composes_and_the_fixture_holds_the_object_in_the_air():
    """A box 0.3 m above the table: welded by the fixture it stays put; with
    the weld released it falls onto a geom added to the spec after
    scene_spec built it; the spec's MJCF dump loads as the same scene."""
    import mujoco
    import trimesh

    box = trimesh.creation.box([0.05] * 3)
    body = ObjectBody([(box.vertices, box.faces)], 0.1, np.zeros(3), np.eye(3) * 1e-4)
    spec = scene_spec(body, [0, 0, 0.3], [1, 0, 0, 0], HAND, np.array([0.5, 0, 0.3]), np.eye(3), fixture=True)
    spec.worldbody.add_geom(name="shelf", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.01], pos=[0, 0, 0.15])
    model = spec.compile()
    dump = mujoco.MjModel.from_xml_string(spec.to_xml())
    assert (dump.nbody, dump.ngeom, dump.njnt, dump.nu, dump.neq) == (model.nbody, model.ngeom, model.njnt, model.nu, 1)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=250)
    assert abs(data.body("object").xpos[2] - 0.3) < 1e-3
    data.eq_active[0] = 0
    mujoco.mj_step(model, data, nstep=500)
    assert abs(data.body("object").xpos[2] - (0.16 + 0.025)) < 2e-3  # resting on the shelf


def test_mug_decomposition_keeps_the_handle_hole_open(mug):
    fid = mug.fidelity
    assert not fid["convex"] and fid["parts"] > 3
    assert fid["probes"] == 1 and fid["probes_blocked"] == []
    # independently of the recorded result: no part meets the segment through the hole
    a, b = mug_hole_probe()
    a, b = (mug.rest[:3, :3] @ p + mug.rest[:3, 3] for p in (a, b))
    assert not Decomposition(mug.body.parts).contains(probe_points(a, b)).any()
    assert abs(fid["volume_error"]) < 0.25 and fid["hausdorff"] < 0.012


def test_fidelity_measures_the_parts_outer_surface_not_where_they_meet():
    """A 0.10 × 0.06 × 0.06 m box as two halves 10 µm apart (CoACD's cut
    planes meet so): the faces where they meet are 30 mm inside the box,
    but the union's outer surface is the box's own."""
    import trimesh

    from cageloop.sim.decompose import fidelity

    box = trimesh.creation.box([0.10, 0.06, 0.06])
    halves = []
    for side in (-1, 1):
        half = trimesh.creation.box([0.05 - 1e-5, 0.06, 0.06])
        half.apply_translation([side * (0.025 + 0.5e-5), 0.0, 0.0])
        halves.append((np.asarray(half.vertices), np.asarray(half.faces)))
    fid = fidelity(box, Decomposition(halves))
    assert fid["hausdorff"] < 0.005 and fid["mean_distance"] < 0.001  # 20,000 samples: about 1 mm apart
    assert abs(fid["volume_error"]) < 1e-3


def test_pliers_decomposition_leaves_the_finger_holes_free():
    """The pliers are a closed mesh: CoACD must decompose them as they are,
    not its remesh on 5 mm cells, which filled 36% of the free space
    between the handles (parts' volume +41.6% of the mesh's)."""
    import trimesh

    from cageloop.io import shapes
    from cageloop.sim.decompose import decompose

    mesh = shapes.pliers()
    mesh.apply_scale(0.25 / mesh.extents.max())
    x, y = np.meshgrid(np.linspace(-0.16, -0.03, 131), np.linspace(-0.03, 0.03, 61))
    plane = np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]  # the handles' mid-plane
    free = plane[trimesh.proximity.ProximityQuery(mesh).signed_distance(plane) < -0.0015]
    dec = decompose(mesh)
    assert len(free) > 500
    assert dec.contains(free).mean() < 0.15
    assert 0.0 < dec.fidelity["volume_error"] < 0.2
    assert dec.fidelity["preprocess"] == "off"


def test_sensible_mug_grasp_succeeds(mug, mug_candidates):
    cand, reason = sim.choose(HandModel(HAND), mug, mug_candidates)
    assert reason == "" and cand.feasible
    for angle in (0.0, 130.0):
        result = sim.run_trial(mug, HAND, cand, angle=angle, shift=(0.01, -0.005))
        assert result.success, result.detail
        assert result.failure is None and result.rise > SimProtocol().min_rise
        assert result.displacement_norm < SimProtocol().max_slip


def test_hand_beside_the_mug_fails(mug, mug_candidates):
    cand, _ = sim.choose(HandModel(HAND), mug, mug_candidates)
    beside = Candidate(cand.index, cand.pose.copy(), cand.pregrasp, cand.wrapped, cand.length)
    beside.pose[:3, 3] += 0.20 * cand.pose[:3, 1]  # 20 cm along Dir2: the fingers close on nothing
    result = sim.run_trial(mug, HAND, beside, angle=40.0)
    assert not result.success
    assert result.failure == "no closure"


def test_executing_a_grasp_the_planner_failed_says_so(mug, mug_candidates):
    cand, _ = sim.choose(HandModel(HAND), mug, mug_candidates)
    failed = Candidate(cand.index, cand.pose, cand.pregrasp, cand.wrapped, cand.length, feasible=False,
                           label="cageloop loop 0")
    res = sim.simulate(None, trials=1, obj=mug, candidates=[failed])
    assert res.message.endswith("the grasp executed (cageloop loop 0) is one the planner's interference check failed")
    assert "planner's" not in sim.simulate(None, trials=1, obj=mug, candidates=[cand]).message


def test_pushing_through_the_mug_is_a_collision(mug, mug_candidates):
    cand, _ = sim.choose(HandModel(HAND), mug, mug_candidates)
    inside = Candidate(cand.index, cand.pose.copy(), cand.pregrasp, cand.wrapped, cand.length)
    inside.pose[:3, 3] -= 0.05 * cand.pose[:3, 0]  # grasp pose 5 cm into the mug
    result = sim.run_trial(mug, HAND, inside)
    assert not result.success and result.failure == "collision on approach"


def test_a_plan_without_loops_fails_as_no_grasp_not_as_a_collision(mug):
    res = sim.simulate(None, trials=2, obj=mug, candidates=[])
    assert res.success_rate == 0.0
    assert [t.failure for t in res.trials] == ["no grasp", "no grasp"]
    assert res.message.endswith("the planner found no grasp")


def test_simulate_cli_writes_the_contracted_json(tmp_path):
    out = tmp_path / "sim.json"
    run = subprocess.run([sys.executable, "-m", "cageloop", "simulate", "mug", "--trials", "2", "--out", str(out),
                          "--quiet"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    doc = json.loads(out.read_text())
    assert doc["schema"] == "cageloop.sim/1"
    assert 0.0 <= doc["success_rate"] <= 1.0 and len(doc["trials"]) == 2
    for t in doc["trials"]:
        for key in ("angle", "loop", "success", "failure", "displacement"):
            assert key in t
        assert isinstance(t["success"], bool) and len(t["displacement"]) == 3
        assert t["failure"] is None if t["success"] else t["failure"] in (
            "collision on approach", "no closure", "dropped during lift", "slipped in the hand", "no grasp")
    assert doc["trials"][0]["angle"] != doc["trials"][1]["angle"]
    assert doc["decomposition"]["probes_blocked"] == []


def test_simulate_a_given_plan(tmp_path, mug):
    plan_json = tmp_path / "plan.json"
    run = subprocess.run([sys.executable, "-m", "cageloop", "plan", "mug", "--quiet", "--out", str(plan_json)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    doc = json.loads(plan_json.read_text())
    res = sim.simulate("mug", trials=1, plan_doc=doc, obj=mug)
    assert res.trials[0].success, res.trials[0].detail
    # the same plan for a mug twice the size (another --size) is refused
    doc["object"]["bounds"] = (2 * np.asarray(doc["object"]["bounds"])).tolist()
    with pytest.raises(CageloopInputError, match="another object or size"):
        sim.simulate("mug", trials=1, plan_doc=doc, obj=mug)


def test_a_hand_planned_with_a_clearance_still_lifts_the_mug(mug):
    """--clearance 0.004: the mug's loops keep r + 4 mm from it, so the
    wrapped hand sits looser, and it still lifts the mug (benchmarks/
    grasp_success.py --methods cageloop --clearance 0.004: 10 of 10)."""
    from cageloop import plan

    looser = plan(mug.mesh.copy(), gripper=HAND, seed=0, clearance=0.004)
    assert looser.offset.r == pytest.approx(HAND.finger_radius + 0.004)
    cand, reason = sim.choose(HandModel(HAND), mug, candidates_from_plan(looser, "cageloop", np.eye(4)))
    assert reason == "" and cand.feasible
    for angle in (0.0, 200.0):
        result = sim.run_trial(mug, HAND, cand, angle=angle, shift=(-0.01, 0.005))
        assert result.success, result.detail


def test_grasp_planned_from_a_scan_lifts_the_true_mug(mug):
    """The unknown-object experiment: the hand is planned from a two-view
    scan of the mug resting on the table (what the cameras saw, with sensor
    noise, the table's plane fitted and cut out) and executed on the true
    mug (benchmarks/grasp_success.py --methods scan: 10 of 10 trials)."""
    from cageloop import plan
    from cageloop.sim.scan import scan_mesh

    scanned = plan(scan_mesh(mug.mesh, views=2, seed=0, table=0.0).to_cloud(), gripper=HAND, seed=0)
    assert scanned.object.kind == "cloud" and scanned.loops
    cand, reason = sim.choose(HandModel(HAND), mug, candidates_from_plan(scanned, "cageloop", np.eye(4)))
    assert reason == "" and cand.feasible
    for angle in (0.0, 200.0):
        result = sim.run_trial(mug, HAND, cand, angle=angle, shift=(-0.01, 0.005))
        assert result.success, result.detail


@pytest.mark.parametrize("args, words", [
    (["/nonexistent/thing.obj"], "cannot read"),
    (["mug", "--trials", "0"], "trials"),
    (["mug", "--plan", "BAD"], "not JSON"),
    (["mug", "--plan", "EMPTY"], "no loop"),
])
def test_simulate_bad_input_is_one_line_exit_2(tmp_path, args, words):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    empty = tmp_path / "empty.json"
    empty.write_text('{"loops": []}')
    args = [str(bad) if a == "BAD" else str(empty) if a == "EMPTY" else a for a in args]
    run = subprocess.run([sys.executable, "-m", "cageloop", "simulate", *args, "--quiet"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cageloop: error:") and words in lines[0]


def test_trial_motions_are_seeded_and_spread():
    a, b = sim.trial_motions(10, 3), sim.trial_motions(10, 3)
    assert a == b
    angles = [m[0] for m in a]
    assert all(k * 36 <= x < (k + 1) * 36 for k, x in enumerate(angles))
    assert all(math.hypot(*m[1]) <= SimProtocol().shift for m in a)


def test_a_hand_approaching_turned_lifts_the_mug_by_its_handle():
    """The mug's loops through its handle (0.125 m) get no feasible hand
    from the frame of §V-B; with Dir1 turned in the loop plane
    (grasp.FRAME_TURNS) some do. Presented on a fixture 0.25 m up (on the
    table the hand would meet it), the first of them holds
    (`cageloop simulate mug --fixture 0.25` with that loop first: 10 of 10)."""
    from cageloop import plan

    on_stand = sim.prepare_object("mug", stand=(0.0, 0.25))
    planned = plan(on_stand.mesh.copy(), gripper=HAND, seed=0, up="z", table_height=0.0)  # the simulated table
    turned = [i for i, l in enumerate(planned.loops) if l.grasp.feasible and l.grasp.turn != 0.0]
    assert turned, [(l.length, l.grasp.turn, l.grasp.reason) for l in planned.loops]
    loop = planned.loops[turned[0]]
    assert loop.length < 0.2  # round the handle, not the body (0.33 m)
    cand = candidates_from_plan(planned, "cageloop", np.eye(4))[turned[0]]
    chosen, reason = sim.choose(HandModel(HAND), on_stand, [cand])
    assert chosen is cand and reason == ""  # clear of the table, free approach
    for angle in (0.0, 200.0):
        result = sim.run_trial(on_stand, HAND, cand, angle=angle, shift=(-0.01, 0.005))
        assert result.success, result.detail


def test_a_grasp_with_a_finger_that_cannot_flex_gives_way_to_one_whose_fingers_all_wrap():
    """The big pliers of Table I (0.25 m, 0.3 kg, on the benchmark's
    fixture): from the best loop's widest cone F1 lies beside the palm over
    the pivot disc and cannot flex without entering it, so the cage rests on
    F2 and F3 alone (``checks["fingers_open"]``); the grasp kept is the next
    origin's, where all three wrap, and it holds the pliers in ten lift
    trials (the idle-finger grasp let them sag 34–35 mm in two of ten)."""
    import cageloop
    from cageloop.io import shapes
    from cageloop.planner.grasp import configure
    from cageloop.planner.pipeline import grasp_checks

    obj = sim.prepare_object(shapes.pliers(), 0.25, mass=0.3, name="big-pliers", stand=(0.02, 0.25))
    plan = cageloop.plan(obj.mesh.copy(), gripper=HAND, seed=0, up="z", table_height=0.0)  # the simulated table
    best = plan.loops[0]
    assert best.grasp.feasible and best.grasp.checks["fingers_open"] == []
    _, distance, cone_samples = grasp_checks(plan.object, plan.space, HAND.finger_radius)
    widest = configure(best.points, plan.offset, HAND, cone_samples, distance, -np.asarray(plan.options.gravity),
                       plan.space.spacing, candidates=1)
    assert widest.feasible and widest.checks["fingers_open"] == ["F1"]
    assert widest.origin_index != best.grasp.origin_index
    result = sim.simulate(None, method="cageloop", trials=10, seed=0, obj=obj,
                          candidates=candidates_from_plan(plan, "cageloop", np.eye(4)))
    assert result.success_rate == 1.0, result.message
    assert max(t.displacement_norm for t in result.trials) < SimProtocol().max_slip
