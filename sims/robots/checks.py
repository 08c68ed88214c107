"""The argument checks of the robots' constructors: a value or a ``ValueError`` that names the
argument, the allowed range and the value given."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_int", "check_float"]


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """Return ``value`` as int or raise ValueError naming ``name`` and the allowed range."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer in [{low}, {high or 'inf'}], got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be in [{low}, {high or 'inf'}], got {value}")
    return int(value)


def check_float(
    name: str, value: Any, low: float, high: float = math.inf, *, low_open: bool = False
) -> float:
    """Return ``value`` as float or raise ValueError naming ``name`` and the allowed range."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}") from None
    bad_low = f <= low if low_open else f < low
    if not math.isfinite(f) or bad_low or f > high:
        lo = "(" if low_open else "["
        raise ValueError(f"{name} must be in {lo}{low}, {high}], got {value!r}")
    return f
