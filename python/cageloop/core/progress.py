"""Progress on stderr for long work (tqdm), silent when disabled."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager

from tqdm import tqdm


class Progress:
    """Stage timer and optional progress bar.

    ``timings`` collects seconds per stage whether or not anything is shown,
    read from `clock` (seconds, ``time.perf_counter`` by default). Bars are
    drawn only on a terminal, so logs and pipes stay clean.
    """

    def __init__(self, enabled: bool = False, stream=None, clock=time.perf_counter):
        self.clock = clock
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.timings: dict = {}
        self._bar = None

    @contextmanager
    def stage(self, name: str, total: int | None = None):
        """Time a stage; with `total`, show a bar advanced by :meth:`update`."""
        start = self.clock()
        if self.enabled:
            self._bar = tqdm(total=total, desc=f"{name:<16}", file=self.stream, leave=False,
                             bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}]" if total else "{desc} [{elapsed}]")
        try:
            yield self
        finally:
            # a stage run twice (a scan planned again without its extra clearance) counts both runs
            self.timings[name] = self.timings.get(name, 0.0) + self.clock() - start
            if self._bar is not None:
                self._bar.close()
                self._bar = None

    def update(self, done: int, total: int) -> None:
        """Set the current bar to `done` of `total`."""
        if self._bar is not None:
            self._bar.total = total
            self._bar.n = done
            self._bar.refresh()

    def note(self, text: str) -> None:
        """Write one line between the bars (when shown), e.g. why stages run again."""
        if self.enabled:
            tqdm.write(text, file=self.stream)
