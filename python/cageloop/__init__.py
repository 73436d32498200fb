"""cageloop: caging loops in shape embedding space (Liu et al., ICRA 2018).

Plan cage grasps for a multi-finger hand around an object it has never seen:
``cageloop.plan(mesh_or_path, gripper="bh8-282", size=0.2)``.

The public names load their modules on first use (PEP 562), so that the
command line starts without importing trimesh and scipy.
"""

from .core.errors import CageloopInputError

#: public name -> (module, attribute)
_PUBLIC = {
    "plan": ("planner.pipeline", "plan"),
    "Plan": ("planner.pipeline", "Plan"),
    "PlanOptions": ("planner.pipeline", "PlanOptions"),
    "Tuning": ("planner.pipeline", "Tuning"),
    "Gripper": ("planner.gripper", "Gripper"),
    "load_gripper": ("planner.hands", "load_gripper"),
    "simulate": ("sim.trials", "simulate"),
    "SimProtocol": ("sim.protocol", "SimProtocol"),
}

__all__ = [*_PUBLIC, "CageloopInputError"]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'cageloop' has no attribute {name!r}")
    import importlib

    module, attribute = _PUBLIC[name]
    value = getattr(importlib.import_module(f".{module}", __name__), attribute)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_PUBLIC))
