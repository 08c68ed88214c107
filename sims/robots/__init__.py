"""PyBullet robots of the paper: ARMBAND (ring of hinged plates) and TWOWHEELED (Nimm2)."""

from .armband import Armband
from .base import RobotState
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
from .twowheeled import TwoWheeled

__all__ = [
    "Armband",
    "TwoWheeled",
    "RobotState",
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
