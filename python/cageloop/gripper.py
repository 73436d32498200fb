"""Gripper profiles: hands are data (TOML or JSON files), not code.

A profile gives at least ``name``, ``finger_radius`` (m, the sweep radius r
of a finger: half its thickness) and ``finger_length`` (m, h). Built-in
profiles live in ``cageloop/grippers/``; ``--gripper`` also takes a path.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import CageloopInputError

PROFILE_DIR = Path(__file__).with_name("grippers")


@dataclass(frozen=True)
class Gripper:
    """A multi-finger hand as the planner sees it.

    Attributes
    ----------
    name : str
    finger_radius : float
        r, metres: loops keep this clearance from the object.
    finger_length : float
        h, metres: loops are at most 4h long, distance fields swept to 2h.
    fingers : int
    """

    name: str
    finger_radius: float
    finger_length: float
    fingers: int = 3

    def with_overrides(self, finger_radius=None, finger_length=None) -> "Gripper":
        """A copy with r and/or h replaced (validated)."""
        r = self.finger_radius if finger_radius is None else finger_radius
        h = self.finger_length if finger_length is None else finger_length
        return make_gripper(self.name, r, h, self.fingers)


def make_gripper(name: str, finger_radius, finger_length, fingers=3) -> Gripper:
    """Validated Gripper."""
    for label, v in (("finger radius", finger_radius), ("finger length", finger_length)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or v <= 0:
            raise CageloopInputError(f"{label} must be a positive number of metres, got {v!r}")
    if not isinstance(fingers, int) or fingers < 2:
        raise CageloopInputError(f"a gripper needs at least 2 fingers, got {fingers!r}")
    if finger_radius >= finger_length:
        raise CageloopInputError(f"finger radius {finger_radius} m is not smaller than finger length {finger_length} m")
    return Gripper(str(name), float(finger_radius), float(finger_length), fingers)


def builtin_names() -> list:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_gripper(name_or_path: str) -> Gripper:
    """A built-in profile by name, or a profile file (.toml or .json)."""
    path = PROFILE_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        path = Path(name_or_path)
        if path.suffix.lower() not in (".toml", ".json") or not path.is_file():
            raise CageloopInputError(
                f"unknown gripper '{name_or_path}': use one of {', '.join(builtin_names())} or a .toml/.json profile")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CageloopInputError(f"cannot read gripper profile '{path}': {exc}") from None
    try:
        return make_gripper(data.get("name", path.stem), data["finger_radius"], data["finger_length"],
                            data.get("fingers", 3))
    except KeyError as exc:
        raise CageloopInputError(f"gripper profile '{path}' lacks {exc.args[0]}") from None
