"""The hand a plan or a command asks for, by whatever the user gives.

A profile (a built-in name, a .toml/.json file, a dict:
:func:`cageloop.planner.gripper.load_profile`) or an MJCF (.xml) or URDF
(.urdf) hand measured from its collision geometry with its mapping
(:func:`cageloop.planner.hand_import.import_hand`). This module sits above
both, so that neither imports the other.
"""

from __future__ import annotations

import os

from ..core.errors import CageloopInputError
from .gripper import PROFILE_DIR, Gripper, load_profile
from .hand_import import import_hand, is_hand_model


def load_gripper(name_or_path, mapping=None) -> Gripper:
    """A built-in profile by name, a profile file (.toml or .json), a
    profile dict (keys as in the files, :func:`cageloop.planner.gripper.make_gripper`),
    or an MJCF (.xml) or URDF (.urdf) hand measured with its `mapping` (a
    TOML file or a dict; None: the .toml beside the model)."""
    is_path = isinstance(name_or_path, (str, os.PathLike))
    model = is_path and is_hand_model(name_or_path) and not (PROFILE_DIR / f"{name_or_path}.toml").is_file()
    if mapping is not None and not model:
        raise CageloopInputError("a gripper mapping goes with a hand model: an MJCF (.xml) or URDF (.urdf) file")
    if model:
        return import_hand(name_or_path, mapping)
    return load_profile(name_or_path)
