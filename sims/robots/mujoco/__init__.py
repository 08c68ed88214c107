"""The robots of the paper in MuJoCo (issue 8): same descriptions, same interface as PyBullet.

``MujocoArmband`` and ``MujocoTwoWheeled`` take the constructor arguments of
:class:`sims.robots.Armband` and :class:`sims.robots.TwoWheeled` and build MJCF from the same
engine-agnostic descriptions (:mod:`sims.robots.description`). Importing this package never needs
``mujoco``; constructing a robot does (``pip install gso-torch[mujoco]``).
"""

from ._engine import INSTALL_HINT, require_mujoco
from .armband import MujocoArmband
from .twowheeled import MujocoTwoWheeled

__all__ = ["MujocoArmband", "MujocoTwoWheeled", "INSTALL_HINT", "require_mujoco"]
