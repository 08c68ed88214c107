"""Type aliases shared by the library."""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor

__all__ = ["PerRobot"]

#: A hyperparameter that may differ per robot of a batch: a float, a sequence of B floats, or a
#: tensor of shape [B].
PerRobot = float | Sequence[float] | Tensor
