"""The presets of ALGORITHM.md in one place: Sox (section 2), SeMoX (3), cross-motor coupling (4)."""

from .semox import SeMoX
from .sox import Sox
from .wrappers import CrossMotorCoupling, GuidedAgent

__all__ = ["Sox", "SeMoX", "CrossMotorCoupling", "GuidedAgent"]
