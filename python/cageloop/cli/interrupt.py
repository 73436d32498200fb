"""Ctrl-C and SIGTERM end a ``cageloop`` command at once, cleanly.

Python's own SIGINT handling raises KeyboardInterrupt in the main thread,
which a library may catch (trimesh's optional imports catch every
exception: a Ctrl-C during start-up would be lost and the command would run
to its end) and which waits for whatever the main thread is doing. The
handler installed here does not raise (except inside
:func:`raising_keyboard_interrupt`): it removes the temporary files of any
output being written (:func:`cageloop.io.files.remove_pending`), kills the
worker processes this process started (a batch's or simulate's pool, which
would otherwise go on planning and hold the command's output pipes open),
runs the clean-ups registered with :func:`on_interrupt` (a local Ray
started for a batch), says so in one line and ends the process with 128 + the signal
number (130 for SIGINT, 143 for SIGTERM). It runs as soon as the main
thread next executes Python code, so the delay is that of the longest
single native call in progress. Outputs are written whole or not at all.

Only the command line installs it (:func:`install`): a program that
imports cageloop keeps its own signal handling.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from contextlib import contextmanager

_CLEANUPS: list = []
_RAISING = [0]  # depth of raising_keyboard_interrupt() blocks
_WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}


def install() -> None:
    """Handle SIGINT and SIGTERM as the module docstring says (main
    thread only; a signal the parent set to be ignored stays ignored)."""
    for signum in _WORDS:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, _end)


@contextmanager
def raising_keyboard_interrupt():
    """Within this block Ctrl-C raises KeyboardInterrupt as Python's own
    handler does, for code that shuts its worker pool down itself and then
    ends with 130 (a batch's process pool: killed from outside, its queues
    would be left to the resource tracker, which warns about them)."""
    _RAISING[0] += 1
    try:
        yield
    finally:
        _RAISING[0] -= 1


def on_interrupt(cleanup) -> None:
    """Run ``cleanup()`` before the process ends on a signal."""
    _CLEANUPS.append(cleanup)


def forget(cleanup) -> None:
    """No longer run ``cleanup()`` on a signal (its work is done)."""
    if cleanup in _CLEANUPS:
        _CLEANUPS.remove(cleanup)


def _end(signum, frame) -> None:
    if signum == signal.SIGINT and _RAISING[0]:
        raise KeyboardInterrupt
    from ..io.files import remove_pending

    remove_pending()
    for child in multiprocessing.active_children():  # a batch's or simulate's worker pool
        child.kill()
    for cleanup in reversed(_CLEANUPS):
        try:
            cleanup()
        except Exception:  # ending anyway: a failed clean-up must not keep the process alive
            pass
    os.write(2, f"cageloop: {_WORDS.get(signum, 'stopped')}\n".encode())
    os._exit(128 + signum)
