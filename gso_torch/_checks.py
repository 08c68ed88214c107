"""Argument checks that raise ``ValueError`` naming the argument (never ``assert``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from ._types import PerRobot


def positive_int(name: str, value: int, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return value


def non_negative(name: str, value: float) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def per_robot(
    name: str, value: PerRobot, batch_size: int, dtype: torch.dtype, device: torch.device | None
) -> Tensor:
    """A non-negative hyperparameter as a ``[B]`` tensor (a float is broadcast to all robots)."""
    if isinstance(value, Tensor):
        t = value.detach().to(dtype=dtype, device=device).reshape(-1)
    elif isinstance(value, Sequence) and not isinstance(value, str):
        t = torch.tensor([float(v) for v in value], dtype=dtype, device=device)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        t = torch.full((batch_size,), float(value), dtype=dtype, device=device)
    else:
        raise ValueError(f"{name} must be a number or a sequence of numbers, got {value!r}")
    if t.numel() == 1 and batch_size != 1:
        t = t.expand(batch_size).clone()
    if t.numel() != batch_size:
        raise ValueError(f"{name} has {t.numel()} values but the batch has {batch_size} robots")
    if not bool(torch.isfinite(t).all()) or bool((t < 0).any()):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return t


def batch_len(v: PerRobot) -> int:
    """How many robots a per-robot hyperparameter names (1 for a plain number)."""
    if isinstance(v, Tensor):
        return max(v.numel(), 1)
    if isinstance(v, (list, tuple)):
        return max(len(v), 1)
    return 1
