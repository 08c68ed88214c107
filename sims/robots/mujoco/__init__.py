"""The robots of the paper in MuJoCo (issue 8): same descriptions, same interface as PyBullet.

``MujocoArmband`` and ``MujocoTwoWheeled`` take the constructor arguments of
:class:`sims.robots.Armband` and :class:`sims.robots.TwoWheeled` and build MJCF from the same
engine-agnostic descriptions (:mod:`sims.robots.description`). Importing this package never needs
``mujoco``; constructing a robot does (``pip install gso-torch[mujoco]``). :func:`make_robot`
picks the engine (``engine="pybullet"`` or ``"mujoco"``). See docs/mujoco.md.
"""

from ..engines import ENGINES, armband, make_robot, twowheeled
from ._engine import INSTALL_HINT, require_mujoco
from .armband import MujocoArmband
from .render import rasterise_poses, render_frame
from .twowheeled import MujocoTwoWheeled

__all__ = [
    "MujocoArmband",
    "MujocoTwoWheeled",
    "ENGINES",
    "make_robot",
    "armband",
    "twowheeled",
    "render_frame",
    "rasterise_poses",
    "INSTALL_HINT",
    "require_mujoco",
]
