"""The robots of the paper: ARMBAND (ring of hinged plates) and TWOWHEELED (Nimm2), in any engine.

``Armband(..., engine="pybullet" | "mujoco")`` and ``TwoWheeled(...)`` are the robots; the engine
backends (:mod:`sims.robots.engines`) only do the physics. docs/robots.md, docs/mujoco.md.
"""

from typing import Any

from .armband import Armband
from .base import CONTROL_DT, BatchedRobot, RobotState
from .catalogue import Hexapod, HexapodSpec, Snake, SnakeSpec
from .description import (
    FORWARD_WAVE_D,
    ROLL_SIGN,
    ArmbandDescription,
    PhysicsSpec,
    PlateSpec,
    ServoSpec,
    TwoWheeledDescription,
    WheelSpec,
    WiringSpec,
    armband_description,
    twowheeled_description,
)
from .engines import ENGINES
from .model import ModelRobot
from .modelfile import ModelDescription, MotorSpec, ShapeSpec, read_model
from .protocol import RobotLike
from .twowheeled import TwoWheeled

__all__ = [
    "Armband",
    "TwoWheeled",
    "ModelRobot",
    "Snake",
    "Hexapod",
    "SnakeSpec",
    "HexapodSpec",
    "ModelDescription",
    "MotorSpec",
    "ShapeSpec",
    "read_model",
    "BatchedRobot",
    "RobotLike",
    "RobotState",
    "CONTROL_DT",
    "ENGINES",
    "KINDS",
    "make_robot",
    "ROLL_SIGN",
    "FORWARD_WAVE_D",
    "ArmbandDescription",
    "TwoWheeledDescription",
    "PhysicsSpec",
    "PlateSpec",
    "ServoSpec",
    "WheelSpec",
    "WiringSpec",
    "armband_description",
    "twowheeled_description",
]

#: The robot kinds and their classes.
KINDS: dict[str, type[BatchedRobot]] = {"armband": Armband, "twowheeled": TwoWheeled, "model": ModelRobot,
                                      "snake": Snake, "hexapod": Hexapod}


def make_robot(kind: str, engine: str = "pybullet", **kwargs: Any) -> BatchedRobot:
    """Build robot ``kind`` (``"armband"`` or ``"twowheeled"``) in ``engine``.

    Raises:
        ValueError: For an unknown ``kind`` or ``engine``.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {tuple(KINDS)}, got {kind!r}")
    return KINDS[kind](engine=engine, **kwargs)
