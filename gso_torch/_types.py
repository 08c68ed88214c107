"""Type aliases shared by the library."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from torch import Tensor

__all__ = ["Array", "PerRobot"]

#: A hyperparameter that may differ per robot of a batch: a float, a sequence of B floats, or a
#: tensor of shape [B].
PerRobot = float | Sequence[float] | Tensor

#: An array of the algorithm layer (:mod:`gso_torch.kernels`): a ``torch.Tensor`` or a
#: ``numpy.ndarray``, as the ``ops`` namespace it is passed with says.
Array = Any
