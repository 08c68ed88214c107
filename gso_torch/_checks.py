"""Argument checks that raise ``ValueError`` naming the argument (never ``assert``).

The one home of the argument checks of the library and of the simulator (``sims.robots.checks``
delegates here; ``sims`` may import ``gso_torch``, never the reverse). Every refusal reads
``NAME must be ALLOWED, got VALUE`` and is an :class:`ArgumentError` carrying the three, so a
caller that knows the argument under another name (the runner's ``controller.eps_c``) can say it
in its own words (:func:`refusal` reads the same from a plain ``ValueError`` of that form).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Collection, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ._types import PerRobot


class ArgumentError(ValueError):
    """A refused argument: ``name``, what is ``allowed`` and the ``value`` given."""

    def __init__(self, name: str, allowed: str, value: Any, message: str | None = None) -> None:
        super().__init__(message or f"{name} must be {allowed}, got {value!r}")
        self.name, self.allowed, self.value = name, allowed, value


_REFUSAL = re.compile(r"^(?P<name>[A-Za-z_]\w*) must (?:be )?(?P<allowed>.+), got (?P<value>.*)$", re.S)


def refusal(error: BaseException) -> tuple[str, str] | None:
    """``(name, allowed)`` of a refused argument (an :class:`ArgumentError`, or a ``ValueError``
    reading ``NAME must be ALLOWED, got VALUE``); None for any other error."""
    if isinstance(error, ArgumentError):
        return error.name, error.allowed
    m = _REFUSAL.match(str(error)) if isinstance(error, ValueError) else None
    return (m["name"], m["allowed"]) if m else None


def is_number(value: Any) -> bool:
    """A finite real number (not a bool)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)) \
        and math.isfinite(value)


def is_integer(value: Any) -> bool:
    """An integer (Python or numpy, not a bool)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as int in ``[low, high]`` (high None: unbounded), or an :class:`ArgumentError`."""
    span = f"[{low}, {high or 'inf'}]"
    if not is_integer(value):
        raise ArgumentError(name, f"an integer in {span}", value)
    if value < low or (high is not None and value > high):
        raise ArgumentError(name, f"in {span}", value, f"{name} must be in {span}, got {value}")
    return int(value)


def check_float(
    name: str, value: Any, low: float, high: float = math.inf, *, low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float in ``[low, high]`` (``(low, …`` with ``low_open``, ``…, high)``
    with ``high_open``), or an :class:`ArgumentError`."""
    span = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    if isinstance(value, (bool, np.bool_, str)):
        raise ArgumentError(name, f"a number in {span}", value)
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(name, f"a number in {span}", value) from None
    bad_low = f <= low if low_open else f < low
    bad_high = f >= high if high_open else f > high
    if not math.isfinite(f) or bad_low or bad_high:
        raise ArgumentError(name, f"in {span}", value)
    return f


def finite(name: str, value: Any) -> float:
    """``value`` as a finite float (any sign), or an :class:`ArgumentError`."""
    if not is_number(value):
        raise ArgumentError(name, "a finite number", value)
    return float(value)


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is a bool (Python or numpy), or an :class:`ArgumentError`."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentError(name, "true or false", value)
    return bool(value)


def check_items(name: str, value: Any, ok: Callable[[Any], bool], allowed: str) -> list[Any]:
    """``value`` as a list: a non-empty sequence (not a string) whose every item is ``ok``, or an
    :class:`ArgumentError` saying ``allowed``."""
    if isinstance(value, (np.ndarray, Tensor)) and value.ndim == 1:
        value = value.tolist()
    items = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    if not items or not all(ok(v) for v in items):
        raise ArgumentError(name, allowed, items if items is not None else value)
    return items


def check_choice(name: str, value: Any, choices: Collection[Any]) -> Any:
    """``value`` if it is one of ``choices``, or an :class:`ArgumentError` listing them."""
    if value not in choices:
        raise ArgumentError(name, f"one of {tuple(choices)}", value)
    return value


def positive_int(name: str, value: int, minimum: int = 1) -> int:
    if not is_integer(value) or value < minimum:
        raise ArgumentError(name, f"an integer >= {minimum}", value)
    return int(value)


def non_negative(name: str, value: float) -> float:
    if not is_number(value) or value < 0:
        raise ArgumentError(name, "a finite number >= 0", value)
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
        raise ArgumentError(name, "a number or a sequence of numbers", value)
    if t.numel() == 1 and batch_size != 1:
        t = t.expand(batch_size).clone()
    if t.numel() != batch_size:
        raise ValueError(f"{name} has {t.numel()} values but the batch has {batch_size} robots")
    if not bool(torch.isfinite(t).all()) or bool((t < 0).any()):
        raise ArgumentError(name, "a finite number >= 0 (or one per robot)", value)
    return t


def batch_len(v: PerRobot) -> int:
    """How many robots a per-robot hyperparameter names (1 for a plain number)."""
    if isinstance(v, Tensor):
        return max(v.numel(), 1)
    if isinstance(v, (list, tuple)):
        return max(len(v), 1)
    return 1
