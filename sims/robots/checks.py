"""The argument checks of the robots' constructors: a value or a ``ValueError`` that names the
argument, the allowed range and the value given (``gso_torch._checks``, the one home of the
checks, does the work: an :class:`~gso_torch._checks.ArgumentError`)."""

from __future__ import annotations

import math
from typing import Any

from gso_torch import _checks

__all__ = ["check_int", "check_float"]


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """Return ``value`` as int or raise ValueError naming ``name`` and the allowed range."""
    return _checks.check_int(name, value, low, high)


def check_float(
    name: str, value: Any, low: float, high: float = math.inf, *, low_open: bool = False
) -> float:
    """Return ``value`` as float or raise ValueError naming ``name`` and the allowed range."""
    return _checks.check_float(name, value, low, high, low_open=low_open)
