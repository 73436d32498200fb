"""Tightening's convergence check on Fertility's plan: a level checked from
its resampled loop reports loops that are fixed points."""

from cageloop.stages.loops import LoopParams, is_loop, min_loop_length, tighten


def fertility_plan_loop_changes(check_from_resampled: bool) -> list:
    """Relative length changes of Fertility's loops (0.20 m, y up, seed 3)
    when each reported loop is tightened once more, planned with
    ``LoopParams.check_from_resampled`` as given."""
    from conftest import model_path

    import cageloop
    from cageloop.io.meshes import load_mesh

    mesh = load_mesh(model_path("fertility.obj"), size=0.20).mesh
    p = LoopParams(check_from_resampled=check_from_resampled)
    plan = cageloop.plan(mesh, seed=3, gravity=(0, -1, 0), tuning=cageloop.Tuning(loops=p))
    # a repaired loop was tightened in the field corrected by the exact
    # distance (cageloop.stages.verify.repair), so it is no fixed point of this one
    loops = [l for l in plan.loops if not l.repaired]
    assert loops
    space = plan.space
    again = tighten(space, [l.points for l in loops], p.vertex_spacing_voxels * space.spacing, 2, p,
                    min_loop_length(space.r))
    assert all(is_loop(t) for t in again)
    return [abs(t["length"] - l.length) / l.length for l, t in zip(loops, again)]


def test_a_level_checked_from_its_resampled_loop_reports_loops_that_are_still():
    """A converged loop is a fixed point of tightening: checked from the
    loop as resampled for the level (not from the previous level's length,
    which can agree by chance while the loop is still jagged), every
    loop of Fertility (seed 3) changes by less than 1% when tightened
    again."""
    assert max(fertility_plan_loop_changes(True)) < 0.01
