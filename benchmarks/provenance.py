"""Where a benchmark's numbers come from: the commit they were measured at.

Light on purpose (the standard library only), so a benchmark that only
sends requests, as benchmarks/serve.py does, can record it too."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's short commit hash, with "(with uncommitted changes)"
    when tracked files differ from it; "unknown" outside git."""
    try:
        done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return done.stdout.strip() + (" (with uncommitted changes)" if dirty else "") or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
