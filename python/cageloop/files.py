"""Writing output files whole or not at all, and checking targets early."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from .errors import CageloopInputError


def write_target_check(path: str) -> None:
    """Fail early, before any work, when `path` cannot be written."""
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise CageloopInputError(f"cannot write '{path}': it is a directory")
    if not folder.is_dir():
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' is not writable")


def write_atomically(path: str, text: str | bytes) -> None:
    """Write `text` (str, or bytes such as a PNG) to `path` via a temporary
    file in the same folder."""
    target = Path(path)
    if target.is_dir():
        raise CageloopInputError(f"cannot write '{path}': it is a directory")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' does not exist")
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode of a new file
        with os.fdopen(fd, "wb" if isinstance(text, bytes) else "w") as out:
            out.write(text)
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise CageloopInputError(f"cannot write '{path}': {exc.strerror}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    """The process's file-creation mask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def compact_json(text: str) -> str:
    """Put innermost lists of numbers (points, bounds) on one line."""
    number = r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"
    pattern = re.compile(r"\[\s*(" + number + r"(?:,\s*" + number + r")*)\s*\]")
    return pattern.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
