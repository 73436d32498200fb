"""Progress on stderr: bars and notes only on a terminal, stage timings always."""

import io

from cageloop.core.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_notes_are_written_on_a_terminal_only():
    shown, piped = Terminal(), io.StringIO()
    Progress(True, shown).note("planning again at r alone")
    Progress(True, piped).note("planning again at r alone")
    Progress(False, Terminal()).note("never")
    assert shown.getvalue() == "planning again at r alone\n"
    assert piped.getvalue() == ""


def test_a_stage_run_twice_counts_both_runs():
    """A scan planned again without its extra clearance runs its stages
    twice; the plan's timings add both runs (each stage here takes one
    tick of a clock that advances by one second per reading)."""
    import itertools

    clock = itertools.count()
    prog = Progress(False, clock=lambda: float(next(clock)))
    for _ in range(2):
        with prog.stage("offset surface"):
            pass
    with prog.stage("loops"):
        pass
    assert prog.timings == {"offset surface": 2.0, "loops": 1.0}
