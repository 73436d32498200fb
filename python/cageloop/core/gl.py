"""MuJoCo, imported with an off-screen GL backend chosen first.

MuJoCo reads ``MUJOCO_GL`` when it is imported, so every module that
needs it imports it through :func:`import_mujoco`: the simulator (which
renders ``--frames``) and the hand reader (which only compiles models)
then agree on the backend whichever comes first.
"""

from __future__ import annotations

import os
import sys

_LOADED: tuple | None = None


def import_mujoco() -> tuple:
    """(the mujoco module, '' or why pictures cannot be rendered).

    ``MUJOCO_GL`` defaults to ``egl`` (off-screen). Where that backend's
    library is missing, mujoco is imported again with rendering disabled
    and the reason is returned, so physics still runs."""
    global _LOADED
    if _LOADED is not None:
        return _LOADED
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
        error = ""
    except (AttributeError, OSError, ImportError) as exc:  # the GL backend's library is missing: no pictures
        if os.environ.get("MUJOCO_GL", "").lower() in ("", "disable", "disabled", "off", "false", "0"):
            raise
        error = f"MUJOCO_GL={os.environ['MUJOCO_GL']}: {type(exc).__name__}: {exc}"
        for name in [n for n in sys.modules if n.split(".")[0] in ("mujoco", "OpenGL")]:
            del sys.modules[name]
        os.environ["MUJOCO_GL"] = "disable"
        import mujoco
    _LOADED = (mujoco, error)
    return _LOADED
