"""Where a benchmark's numbers come from: the commit they were measured at
and the libraries they were measured with.

Light on purpose (the standard library only), so a benchmark that only
sends requests, as benchmarks/serve.py does, can record it too."""

from __future__ import annotations

import subprocess
from importlib.metadata import PackageNotFoundError, version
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


def library_versions(names) -> str:
    """The installed versions of the distributions `names`, as
    "numpy 2.4.6, scipy 1.17.1, …" ("not installed" for a missing one): a
    table is only reproducible with the libraries it was measured with."""

    def one(name):
        try:
            return f"{name} {version(name)}"
        except PackageNotFoundError:
            return f"{name} not installed"

    return ", ".join(one(n) for n in names)
