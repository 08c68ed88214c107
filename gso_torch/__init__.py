"""gso-torch: guided self-organisation of robot behaviour (Martius & Herrmann, ECAL 2011).

The library holds the math only (torch, no simulator): the homeokinetic controller, forward
models, the time-loop and problem-specific errors, the guidance optimizer, teachers and the
presets that compose them into agents with ``step(x) -> y``.
"""

from .agent import Agent
from .controller import Controller
from .dep import DEP
from .models import ForwardModel, LinearForwardModel, MLPForwardModel
from .neural import DeepSox, MLPController, VmapController
from .optim import GuidedHomeokinesis, guided_step
from .semox import SeMoX
from .sox import Sox
from .teachers import (
    CrossMotorTeacher,
    CrossSensorTeacher,
    MotorSignalTeacher,
    PairwiseTeacher,
    SensorTeacher,
    Teacher,
)
from .wrappers import CrossMotorCoupling, GuidedAgent

__all__ = [
    "Agent",
    "Controller",
    "DEP",
    "ForwardModel",
    "LinearForwardModel",
    "MLPForwardModel",
    "DeepSox",
    "MLPController",
    "VmapController",
    "GuidedHomeokinesis",
    "guided_step",
    "Sox",
    "SeMoX",
    "CrossMotorCoupling",
    "GuidedAgent",
    "Teacher",
    "MotorSignalTeacher",
    "CrossMotorTeacher",
    "PairwiseTeacher",
    "SensorTeacher",
    "CrossSensorTeacher",
]

__version__ = "0.1.0"
