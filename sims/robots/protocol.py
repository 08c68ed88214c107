"""What a robot is to the runner, the Gymnasium env and the benchmarks: :class:`RobotLike`."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
import torch

from .base import RobotState
from .description import ArmbandDescription, TwoWheeledDescription

__all__ = ["RobotLike", "RobotState"]


@runtime_checkable
class RobotLike(Protocol):
    """B robots of one kind, stepped together (B = 1 is the same code path).

    Frames: every position a robot reports (``state().com``, ``state().link_poses``) is relative to
    that robot's own frame (its lane or arena centre, ``origins[b]`` in the world), in every engine,
    so robots of a batch start at the same coordinates and ``arena_bounds`` holds for each. Forward
    (``state().v > 0``) is +x of that frame. Callers never re-offset.
    """

    n_sensors: int
    n_motors: int
    batch_size: int
    control_dt: float
    #: Plate length of a ring (m), ``None`` for robots without segments.
    segment_length: float | None
    #: The free floor ``(x_min, x_max, y_min, y_max)`` in the robot's frame, or ``None``.
    arena_bounds: tuple[float, float, float, float] | None
    #: Per robot [B], the control steps since the last reset at which the speed cap acted.
    speed_cap_hits: np.ndarray

    @property
    def description(self) -> ArmbandDescription | TwoWheeledDescription:
        """The engine-neutral description the robot was built from (renderers draw it)."""

    @property
    def origins(self) -> np.ndarray: ...

    def reset(self, seed: int | None = 0) -> torch.Tensor: ...

    def step(self, y: torch.Tensor | np.ndarray) -> torch.Tensor: ...

    def state(self) -> RobotState: ...

    def close(self) -> None: ...
