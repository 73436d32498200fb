"""Writing output files whole or not at all, and checking targets early."""

from __future__ import annotations

import math
import os
import re
import stat
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..core.errors import CageloopInputError


#: How other formats than meshes and clouds begin, to name what a wrong file is.
FOREIGN_SIGNATURES = ((b"\x1f\x8b", "a gzip archive"), (b"PK\x03\x04", "a zip archive"),
                      (b"\x89PNG", "a PNG image"), (b"\xff\xd8\xff", "a JPEG image"), (b"%PDF", "a PDF document"),
                      (b"\x7fELF", "a program (ELF)"), (b"BZh", "a bzip2 archive"), (b"\xfd7zXZ", "an xz archive"))


def check_input_file(path, name: str) -> None:
    """Raise CageloopInputError (one line) unless `path` is a readable,
    non-empty regular file: a FIFO or a device would block or never end, a
    symbolic link is followed (a broken or looping one is named so)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        broken = " (a broken symbolic link)" if path.is_symlink() else ""
        raise CageloopInputError(f"cannot read '{name}': no such file{broken}") from None
    except OSError as exc:
        raise CageloopInputError(f"cannot read '{name}': {(exc.strerror or str(exc)).lower()}") from None
    if stat.S_ISDIR(info.st_mode):
        raise CageloopInputError(f"cannot read '{name}': is a directory")
    if not stat.S_ISREG(info.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "a device" if
                stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "a socket" if
                stat.S_ISSOCK(info.st_mode) else "not a regular file")
        raise CageloopInputError(f"cannot read '{name}': it is {kind}, not a regular file")
    if info.st_size == 0:
        raise CageloopInputError(f"cannot read '{name}': the file is empty")
    try:
        with open(path, "rb") as handle:
            head = handle.read(8)
    except OSError as exc:
        raise CageloopInputError(f"cannot read '{name}': {(exc.strerror or str(exc)).lower()}") from None
    for magic, what in FOREIGN_SIGNATURES:
        if head.startswith(magic):
            raise CageloopInputError(f"cannot read '{name}': it is {what}, not a mesh or a point cloud")


def write_stdout(text: str) -> None:
    """Write `text` to standard output; a closed or failing stdout (a full
    disk, /dev/full) is a CageloopInputError, a reader that left
    (BrokenPipeError) is passed on for the exit code 141."""
    if sys.stdout is None:
        raise CageloopInputError("cannot write to standard output: it is closed (use --out FILE)")
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise CageloopInputError(f"cannot write to standard output: {exc.strerror or exc} (use --out FILE)") from None


def write_target_check(path: str) -> None:
    """Fail early, before any work, when `path` cannot be written: its
    folder is missing or read-only, or it names a directory, a device or a
    FIFO (an output is a regular file; a symbolic link is followed and its
    target written)."""
    target = Path(os.path.realpath(path))
    folder = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise CageloopInputError(f"cannot write '{path}': it is a directory")
    if target.exists() and not target.is_file():
        raise CageloopInputError(f"cannot write '{path}': it is a device or a FIFO, not a regular file")
    if not folder.is_dir():
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' is not writable")


def check_outputs(outputs: dict, inputs=()) -> None:
    """Fail early, before any work, when an output target cannot be written,
    is empty, names the same file as another output, or is one of the
    `inputs` (which it would overwrite).

    outputs : {option name: path or None}, e.g. ``{"--out": "plan.json"}``;
    inputs : paths (or None, or a bundled shape's name) read by the command.
    """
    seen = {}
    for name, path in outputs.items():
        if path is None:
            continue
        if not str(path).strip():
            raise CageloopInputError(f"{name} needs a file name, got an empty one")
        write_target_check(path)
        key = os.path.abspath(path)
        if key in seen:
            raise CageloopInputError(f"{seen[key]} and {name} both name '{path}': one would overwrite the other")
        seen[key] = name
        for source in inputs:
            if source and _same_file(source, path):
                raise CageloopInputError(f"{name} '{path}' is the input file: writing it would overwrite the input")


def check_picture_targets(png: str | None, html: str | None) -> None:
    """Refuse a ``--png`` target not named .png, or an ``--html`` one not
    named .html/.htm: the file would hold another format than its name says."""
    for option, path, suffixes in (("--png", png, (".png",)), ("--html", html, (".html", ".htm"))):
        if path and Path(path).suffix.lower() not in suffixes:
            raise CageloopInputError(f"{option} writes {suffixes[0][1:].upper()}: name the file "
                                     f"{' or '.join(suffixes)}, got '{path}'")


def _same_file(a, b) -> bool:
    """Whether paths a and b name one existing file (hard and symbolic links too)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # either does not exist (yet)
        return False


#: Temporary files being written by :func:`write_atomically` right now.
_PENDING: set = set()


def remove_pending() -> None:
    """Remove the temporary files of the outputs being written, so that a
    process ended mid-write (:mod:`cageloop.cli.interrupt`) leaves none."""
    for tmp in list(_PENDING):
        Path(tmp).unlink(missing_ok=True)


def write_atomically(path: str, text: str | bytes) -> None:
    """Write `text` (str, or bytes such as a PNG) to `path` via a temporary
    file in the same folder; a symbolic link is followed (its target is
    replaced, the link kept), a device or FIFO refused."""
    target = Path(os.path.realpath(path))
    if target.is_dir():
        raise CageloopInputError(f"cannot write '{path}': it is a directory")
    if target.exists() and not target.is_file():
        raise CageloopInputError(f"cannot write '{path}': it is a device or a FIFO, not a regular file")
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise CageloopInputError(f"cannot write '{path}': folder '{folder}' does not exist")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise CageloopInputError(f"cannot write '{path}': {exc.strerror or exc}") from None
    _PENDING.add(tmp)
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
    finally:
        _PENDING.discard(tmp)


def _umask() -> int:
    """The process's file-creation mask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def json_ready(value):
    """`value` with floats to 6 significant digits (non-finite ones None)
    and numpy scalars as Python numbers, through dicts, lists and tuples:
    what result documents record."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(f"{float(value):.6g}") if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def compact_json(text: str) -> str:
    """Put innermost lists of numbers (points, bounds) or of names without
    spaces (joint names), and the {x, y, z}, {x, y, z, w} and {frame_id}
    objects of the stamped poses on one line."""
    number = r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"
    pattern = re.compile(r"\[\s*(" + number + r"(?:,\s*" + number + r")*)\s*\]")
    text = pattern.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
    item = lambda key: rf'"{key}":\s*{number}'  # noqa: E731
    xyz = re.compile(r"\{\s*(" + r",\s*".join(item(k) for k in "xyz") + r"(?:,\s*" + item("w") + r")?)\s*\}")
    text = xyz.sub(lambda m: "{" + ", ".join(x.strip() for x in m.group(1).split(",")) + "}", text)
    name = r'"[^"\s,\\]*"'
    names = re.compile(r"\[\s*(" + name + r"(?:,\s*" + name + r")*)\s*\]")
    text = names.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text)
    return re.sub(r'\{\s*("frame_id":\s*' + name + r")\s*\}", r"{\1}", text)
