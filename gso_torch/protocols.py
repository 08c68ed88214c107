"""The interfaces between the parts, as :class:`typing.Protocol`s.

The runner (``sims``) is written against these, never against a concrete class: any object with
these members is an agent or a teacher, the presets of this package and the test doubles alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from torch import Tensor

__all__ = ["AgentLike", "TeacherLike"]


@runtime_checkable
class AgentLike(Protocol):
    """A controller that learns while it acts: sensors in, motor values in [−1, 1] out.

    ``x`` is ``[n]`` or ``[B, n]``; the result has the same leading shape with ``m`` columns.
    """

    @property
    def n_sensors(self) -> int: ...

    @property
    def n_motors(self) -> int: ...

    @property
    def batch_size(self) -> int: ...

    def step(self, x: Tensor | np.ndarray) -> Tensor: ...

    def set_motor_teaching(self, target: Tensor | np.ndarray) -> None: ...

    def set_sensor_teaching(self, target: Tensor | np.ndarray) -> None: ...

    def last_motor_values(self) -> Tensor: ...

    def diagnostics(self) -> dict[str, Tensor]: ...

    def state_dict(self) -> Mapping[str, Any]: ...

    def load_state_dict(self, state_dict: Mapping[str, Any]) -> Any: ...


@runtime_checkable
class TeacherLike(Protocol):
    """A source of problem-specific targets (the paper's section 3).

    ``space`` is ``"motor"`` (targets ``[B, m]`` for the next learning step) or ``"sensor"``
    (targets ``[B, n]``). ``t`` counts control steps. ``k_at(t)`` is the cross-motor direction
    signal k(t) (``None`` for teachers without one).
    """

    space: str

    def __call__(
        self, t: int, last_y: Tensor, x: Tensor, last_x: Tensor | None = None
    ) -> Tensor | None: ...

    def k_at(self, t: int) -> int | None: ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


if TYPE_CHECKING:  # the type checker holds the library's classes to these Protocols
    from .semox import SeMoX
    from .sox import Sox
    from .teachers import Teacher
    from .wrappers import CrossMotorCoupling, GuidedAgent

    def _conforms(
        sox: Sox, semox: SeMoX, guided: GuidedAgent, cmc: CrossMotorCoupling, teacher: Teacher
    ) -> tuple[AgentLike, AgentLike, AgentLike, AgentLike, TeacherLike]:
        return sox, semox, guided, cmc, teacher
