"""cageloop: caging loops in shape embedding space (Liu et al., ICRA 2018).

Plan cage grasps for a multi-finger hand around an object it has never seen:
``cageloop.plan(mesh_or_path, gripper="bh8-282", size=0.2)``.
"""

from .errors import CageloopInputError
from .gripper import Gripper, load_gripper
from .plan import Plan, plan

__all__ = ["plan", "Plan", "Gripper", "load_gripper", "CageloopInputError"]
__version__ = "0.1.0"
