"""The common surface of every agent: ``step(x) -> y``, teaching, diagnostics, state."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from ._checks import positive_int
from .controller import Controller
from .kernels import NUMPY, ArrayOps, ops_for
from .models import ForwardModel

__all__ = ["Agent", "NONFINITE_POLICIES"]

#: What an agent does with a NaN or Inf sensor value: ``"raise"`` a ValueError, or ``"hold"``
#: the robot's last finite value of that channel and count it (``nonfinite_count``).
NONFINITE_POLICIES = ("raise", "hold")


class Agent(nn.Module):
    """Base class of the presets: batching, input checks, the motor history and teaching targets.

    Subclasses implement ``_learn_and_act(x: [B, n]) -> y: [B, m]`` under ``torch.no_grad``.

    Batching: a ``[n]`` input is one robot and gives ``[m]``; ``[B, n]`` gives ``[B, m]``. With
    ``batch_size=None`` the first call fixes B (the parameters are replicated before any
    learning); with an explicit ``batch_size`` every call must match it.
    """

    #: learning starts at this call (the first calls only fill the history)
    learn_from: int = 0

    # set by the subclasses' _build (modules) and _init_history (buffers)
    controller: Controller
    model: ForwardModel
    t: Tensor
    x_prev: Tensor
    y_prev: Tensor
    teach_target: Tensor
    teach_pending: Tensor
    nonfinite_count: Tensor
    diag_tle: Tensor
    diag_prediction_error: Tensor

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        batch_size: int | None,
        *,
        nonfinite: str = "raise",
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        if batch_size is not None:
            positive_int("batch_size", batch_size)
        if nonfinite not in NONFINITE_POLICIES:
            raise ValueError(f"nonfinite must be one of {NONFINITE_POLICIES}, got {nonfinite!r}")
        if dtype not in (torch.float32, torch.float64):
            raise ValueError(f"dtype must be torch.float32 or torch.float64, got {dtype}")
        self.nonfinite = nonfinite
        self.dtype = dtype
        self._device = torch.device(device) if device is not None else torch.device("cpu")
        self._lazy_batch = batch_size is None
        self.batch_size = batch_size or 1
        self._t = 0  # python mirror of the buffer t (no device sync per step)
        self._view_cache: tuple[ArrayOps, Any] | None = None
        self._np_hist: SimpleNamespace | None = None

    # --- state shared by all agents -------------------------------------------------------
    def _init_history(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        dt, dev = self.dtype, self._device
        self.register_buffer("t", torch.zeros((), dtype=torch.int64))
        self.register_buffer("x_prev", torch.zeros(B, n, dtype=dt, device=dev))
        self.register_buffer("y_prev", torch.zeros(B, m, dtype=dt, device=dev))
        self.register_buffer("teach_target", torch.zeros(B, m, dtype=dt, device=dev))
        self.register_buffer("teach_pending", torch.zeros(B, dtype=torch.bool, device=dev))
        self.register_buffer("nonfinite_count", torch.zeros(B, dtype=torch.int64, device=dev))
        self.register_buffer("diag_tle", torch.zeros(B, dtype=dt, device=dev))
        self.register_buffer("diag_prediction_error", torch.zeros(B, dtype=dt, device=dev))
        self._unbatched = False
        self._t = 0
        self._drop_caches()

    # --- the kernels' view of the state ------------------------------------------------------
    #: the kernel's state class (:class:`~gso_torch.kernels.SoxArrays`, ...), filled from
    #: :meth:`_state_arrays`
    _kernel_state: Callable[..., Any] | None = None

    def _state_arrays(self) -> dict[str, Tensor]:
        """Name -> tensor of everything a learning kernel reads or updates in place."""
        return {}

    #: the kernel's array library: ``"auto"`` (numpy views on CPU, torch elsewhere), ``"numpy"``
    #: or ``"torch"`` (the presets take it as an argument)
    kernel: str = "auto"

    def _kernel_views(self) -> tuple[ArrayOps, Any]:
        """The kernel's namespace and its state: numpy views sharing memory with this module's
        tensors, or the tensors themselves (:func:`~gso_torch.kernels.ops_for`).

        Cached: the cache holds views of this module's own tensors, so every operation that
        replaces them (``.to()``/``.float()``/``.cuda()`` through :meth:`_apply`, ``deepcopy`` and
        pickling through :meth:`__getstate__`, ``load_state_dict``, a rebuild) drops it.
        """
        cache = self._view_cache
        if cache is None:
            assert self._kernel_state is not None
            ops = ops_for(self.x_prev, self.kernel)
            arrays = {
                k: (v.detach().numpy() if ops is NUMPY else v.detach())
                for k, v in self._state_arrays().items()
            }
            cache = (ops, self._kernel_state(**arrays))
            self.__dict__["_view_cache"] = cache
        return cache

    def _drop_caches(self) -> None:
        self.__dict__["_view_cache"] = None
        self.__dict__["_np_hist"] = None

    def _apply(self, fn, recurse=True):
        """``.to()``, ``.float()``, ``.double()``, ``.cuda()``, ...: move, then follow the move.

        The agent's dtype and device are read back from its tensors (inputs are converted to
        them), and the views of the old tensors are dropped.
        """
        out = super()._apply(fn, recurse)
        ref = self._buffers.get("x_prev")
        if ref is not None:
            if ref.dtype not in (torch.float32, torch.float64):
                raise ValueError(f"dtype must be torch.float32 or torch.float64, got {ref.dtype}")
            self.__dict__["dtype"] = ref.dtype
            self.__dict__["_device"] = ref.device
            self._make_constants()
        self._drop_caches()
        return out

    def _make_constants(self) -> None:
        """(Re)create the constants that are not state (non-persistent buffers) in the agent's
        dtype and device: after a move they are exact in the new dtype, not a cast of the old."""

    def __getstate__(self) -> dict[str, Any]:
        """Pickling and ``deepcopy`` carry the tensors, never views of them (rebuilt on use)."""
        state = dict(super().__getstate__())
        state["_view_cache"] = None
        state["_np_hist"] = None
        return state

    def _history_arrays(self) -> SimpleNamespace | None:
        """Numpy views (sharing memory) of the history and teaching buffers on CPU, else None.

        The per-step bookkeeping (history copies, step counter, teaching targets) writes through
        them: the same values as the tensor ops, without eager torch's per-operation overhead.
        """
        h = self._np_hist
        if h is None or h.owner is not self._buffers.get("x_prev"):  # rebuilt or moved: renew
            if self._device.type != "cpu" or self.x_prev.device.type != "cpu":
                return None
            h = SimpleNamespace(
                owner=self.x_prev, t=self.t.numpy(), x_prev=self.x_prev.numpy(), y_prev=self.y_prev.numpy(),
                teach_target=self.teach_target.numpy(), teach_pending=self.teach_pending.numpy(),
            )
            self.__dict__["_np_hist"] = h
        return h

    def _build(self) -> None:
        """(Re)create parameters and buffers for ``self.batch_size`` robots."""
        raise NotImplementedError

    def _resize(self, batch_size: int) -> None:
        if batch_size == self.batch_size:
            return
        if not self._lazy_batch or self._t != 0:
            raise ValueError(
                f"x has batch size {batch_size} but the agent was built for {self.batch_size} "
                "robots (pass batch_size=... to the constructor)"
            )
        self.batch_size = batch_size
        self._build()

    # --- input ----------------------------------------------------------------------------
    def _as_batch(self, x: Tensor | np.ndarray, name: str, width: int) -> Tensor:
        if not isinstance(x, Tensor):
            try:
                x = torch.as_tensor(np.asarray(x, dtype=np.float64))
            except (TypeError, ValueError) as err:
                raise ValueError(f"{name} must be a tensor or array of numbers: {err}") from None
        x = x.to(dtype=self.dtype, device=self._device)
        if x.dim() == 1:
            if x.shape[0] != width:
                raise ValueError(f"{name} must have shape [{width}] or [B, {width}], got {list(x.shape)}")
            return x.unsqueeze(0)
        if x.dim() != 2 or x.shape[1] != width:
            raise ValueError(f"{name} must have shape [{width}] or [B, {width}], got {list(x.shape)}")
        return x

    def _prepare(self, x: Tensor | np.ndarray) -> Tensor:
        if (
            type(x) is Tensor and x.dtype is self.dtype and x.is_cpu and self._np_hist is not None
            and x.shape == self.x_prev.shape and not x.requires_grad
            and bool(np.isfinite(x.numpy()).all())
        ):  # the common case of a control loop: a finite [B, n] batch, as built
            self.__dict__["_unbatched"] = False
            return x
        xb = self._as_batch(x, "x", self.n_sensors)
        unbatched = (x.dim() if isinstance(x, Tensor) else np.ndim(x)) == 1
        self._resize(xb.shape[0])
        if xb.shape[0] != self.batch_size:
            raise ValueError(f"x has batch size {xb.shape[0]}, the agent has {self.batch_size} robots")
        finite = torch.isfinite(xb)
        if not bool(finite.all()):
            if self.nonfinite == "raise":
                bad = (~finite).nonzero().tolist()
                raise ValueError(
                    f"x contains NaN or Inf at [robot, channel] {bad[:5]} "
                    "(construct the agent with nonfinite='hold' to hold the last value instead)"
                )
            self.nonfinite_count.add_((~finite).sum(-1))
            xb = torch.where(finite, xb, self.x_prev)
        self._unbatched = unbatched
        return xb

    def _out(self, y: Tensor) -> Tensor:
        return y[0] if self._unbatched else y

    # --- public surface -------------------------------------------------------------------
    def step(self, x: Tensor | np.ndarray) -> Tensor:
        """One control step: read sensors ``x`` (``[n]`` or ``[B, n]``), learn, return motors ``y``."""
        xb = self._prepare(x)
        with torch.no_grad():
            y = self._learn_and_act(xb)
            h = self._history_arrays()
            if h is not None and y.is_cpu:
                h.x_prev[...] = xb.detach().numpy()
                h.y_prev[...] = y.detach().numpy()
                h.t += 1
            else:
                self.x_prev.copy_(xb)
                self.y_prev.copy_(y)
                self.t.add_(1)
            self.__dict__["_t"] = self._t + 1
        return self._out(y)  # every kernel returns a new tensor: no alias of the history

    def _learn_and_act(self, x: Tensor) -> Tensor:
        raise NotImplementedError

    def last_motor_values(self) -> Tensor:
        """The motor values returned by the last :meth:`step` (zeros before the first)."""
        return self._out(self.y_prev.clone())

    def last_sensor_values(self) -> Tensor:
        """The sensor values passed to the last :meth:`step` (after the non-finite policy)."""
        return self._out(self.x_prev.clone())

    def set_motor_teaching(self, target: Tensor | np.ndarray) -> None:
        """Set a motor target ``y^G`` (``[m]`` or ``[B, m]``) for the next learning step only.

        The target is clipped to [−0.95, 0.95]; it is consumed by the learning step that uses it.
        """
        if (
            type(target) is Tensor and target.dtype is self.dtype and target.is_cpu
            and target.shape == self.y_prev.shape and not target.requires_grad
        ):  # the common case of a control loop: a [B, m] batch as built, checked in numpy
            tb = target
            finite = bool(np.isfinite(target.numpy()).all())
        else:
            tb = self._as_batch(target, "target", self.n_motors)
            finite = bool(torch.isfinite(tb).all())
        if not finite:
            raise ValueError("target contains NaN or Inf")
        if tb.shape[0] != self.batch_size:
            self._resize(tb.shape[0])
        self._set_teaching(tb)

    def _set_teaching(self, target: Tensor) -> None:
        """Set a checked ``[B, m]`` (or ``[1, m]``) target: clip_0.95, pending for all robots."""
        h = self._history_arrays()
        if h is not None and target.is_cpu and target.dtype is self.dtype:
            np.clip(target.detach().numpy(), -0.95, 0.95, out=h.teach_target)
            h.teach_pending[...] = True
            return
        if target.shape[0] == self.batch_size:
            torch.clamp(target, -0.95, 0.95, out=self.teach_target)
        else:
            self.teach_target.copy_(target.clamp(-0.95, 0.95).expand(self.batch_size, -1))
        self.teach_pending.fill_(True)

    def set_sensor_teaching(self, target: Tensor | np.ndarray) -> None:
        """Sensor teaching: ``y^G = clip_0.95(pinv(A)(x^G − b))`` with the current A, b
        (docs/algorithm.md section 2, item 3), used as a motor target by the next learning step."""
        from .losses import sensor_target_to_motor

        xb = self._as_batch(target, "target", self.n_sensors)
        if not bool(torch.isfinite(xb).all()):
            raise ValueError("target contains NaN or Inf")
        with torch.no_grad():
            model: Any = self.model  # the models linear in y have A and b
            y_target = sensor_target_to_motor(model.A, model.b, xb.expand(self.batch_size, -1))
        self.set_motor_teaching(y_target)

    def diagnostics(self) -> dict[str, Tensor]:
        """Per-robot values ``[B]`` of the last learning step: tle, prediction_error, norm_C, norm_A."""
        model: Any = self.model
        return dict(
            tle=self.diag_tle.clone(),
            prediction_error=self.diag_prediction_error.clone(),
            norm_C=torch.linalg.matrix_norm(self.controller.C.detach()),
            norm_A=torch.linalg.matrix_norm(model.A.detach()),
        )

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        t = state_dict.get("x_prev")
        if t is None:
            t = next((v for k, v in state_dict.items() if k.endswith(".x_prev")), None)
        if t is not None and t.shape[0] != self.batch_size:
            if not self._lazy_batch:
                raise ValueError(
                    f"state_dict holds {t.shape[0]} robots, this agent has {self.batch_size}"
                )
            self.batch_size = t.shape[0]
            self._build()
        result = super().load_state_dict(state_dict, strict=strict, assign=assign)
        self._t = int(self.t)
        self._drop_caches()
        return result
