"""Ranking by margin (cageloop.planner.pipeline.prefer_margin) on made-up loops."""

def test_prefer_margin_ranks_thin_loops_after_the_others_and_keeps_the_rest_of_the_order():
    from types import SimpleNamespace

    from cageloop.planner.pipeline import prefer_margin

    def loop(name, margin, feasible=True, unseen=False, reaches=True):
        return SimpleNamespace(name=name, margin=margin, unseen=unseen,
                               grasp=SimpleNamespace(feasible=feasible, checks={"approach_clear": reaches}))

    ranked = [loop("a", 0.003), loop("b", 0.006), loop("c", 0.002), loop("d", 0.004),
              loop("e", 0.006, unseen=True), loop("g", 0.006, feasible=False, reaches=False),
              loop("f", 0.006, feasible=False)]
    order = [l.name for l in prefer_margin(ranked, 0.004)]
    # feasibility, then whether the hand reaches its loop, then unseen, as
    # before; within each, margin ≥ 4 mm first, then the ranking
    assert order == ["b", "d", "a", "c", "e", "f", "g"]
    assert [l.name for l in prefer_margin(ranked, 0.0)] == ["a", "b", "c", "d", "e", "f", "g"]
