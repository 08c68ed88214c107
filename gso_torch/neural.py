"""Deep controllers in the guided homeokinetic loop, and the agent that learns them (docs/neural.md).

The paper's controller is ``y = tanh(C x + h)`` (Eq. 2) and its learning rules (Eqs. 8–9) are
written for the matrix C. :mod:`gso_torch.autograd_rule` holds the same rules for any controller
module ``K_θ: x [B, n] -> y [B, m]`` and any forward model ``M_φ(y, x)``, by autograd;
:mod:`gso_torch.deep_kernel` holds them in closed form for this package's MLPs (the loop
Jacobian of tanh layers is a product of ``diag(1 − a²) W``). :class:`DeepSox` runs either.

A controller is a module whose parameters all have the robot index first (``[B, ...]``: each
robot has its own), with ``forward(x [B, n]) -> y [B, m]`` in [−1, 1] and, preferably,
``preactivation(x) -> z`` with ``y = tanh(z)``. :class:`gso_torch.Controller` (Eq. 2) and
:class:`MLPController` are such modules; :class:`VmapController` makes one from any single-robot
``nn.Module`` (B copies of its parameters, run with ``torch.func.functional_call`` and ``vmap``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol, cast

import torch
from torch import Tensor, nn
from torch.func import functional_call, stack_module_state, vmap

from ._checks import (
    batch_len,
    check_bool,
    check_choice,
    check_items,
    is_integer,
    non_negative,
    per_robot,
    positive_int,
)
from ._types import PerRobot
from .agent import Agent
from .autograd_rule import controller_parameters, sox_step_autograd
from .controller import Controller
from .deep_kernel import DeepArrays, deep_sox_step, mlp_act
from .kernels import NUMPY
from .linalg import mv
from .models import ForwardModel, LinearForwardModel, MLPForwardModel
from .sox import Sox

__all__ = [
    "ControllerModule",
    "MLPController",
    "VmapController",
    "DeepSox",
]

DTYPES = {"float32": torch.float32, "float64": torch.float64}
BACKENDS = ("auto", "autograd")
KERNELS = ("auto", "numpy", "torch")


class ControllerModule(Protocol):
    """What the general learning rules need of a controller (any ``nn.Module`` of this shape).

    Every parameter has the robot index first (``[B, ...]``); robots never share a parameter.
    ``preactivation`` is optional: without it the guidance step is pulled back through y with
    ``z = atanh(y)`` (see :func:`preactivation_pullback`).
    """

    n_sensors: int
    n_motors: int
    batch_size: int

    def __call__(self, x: Tensor) -> Tensor: ...

    def named_parameters(self) -> Any: ...


# ----------------------------------------------------------------------------- controllers


class _StackedLinear(nn.Module):
    """B independent affine maps ``u [B, i] -> W u + b [B, o]`` (one weight matrix per robot).

    The forward works with or without the robot index (``W [o, i]``, ``u [i]`` inside ``vmap``).
    """

    def __init__(self, weight: Tensor, bias: Tensor) -> None:
        super().__init__()
        self.weight = nn.Parameter(weight)
        self.bias = nn.Parameter(bias)

    def forward(self, u: Tensor) -> Tensor:
        return mv(self.weight, u) + self.bias


class MLPController(nn.Module):
    """A batch of B deep controllers ``y = tanh(z)``, ``z = C x + h + W_out φ(x)``.

    ``φ`` is a stack of hidden tanh layers ``u_k = tanh(W_k u_{k−1} + b_k)`` (``u_0 = x``) with
    the widths ``hidden``. Each robot has its own weights (``[B, ...]``).

    Initialisation (so that a fresh controller is the paper's ``tanh(c_init x)`` as closely as
    the architecture allows):

    - ``skip=True`` (default): C = c_init·I (the rectangular identity), h = 0, hidden weights
      small random (uniform in ±1/√fan_in, from a generator seeded by ``seed``: no global RNG),
      hidden biases 0 and ``W_out = 0``. The network starts as exactly ``tanh(c_init x)`` and
      learns the rest, as the residual of :class:`~gso_torch.MLPForwardModel` does.
    - ``skip=False``: no linear path. The first layer is ``a·I`` (rectangular) plus
      ``init_noise``-scaled random entries, deeper hidden layers ``I`` plus noise and the output
      layer ``(c_init / a)·I``; with the small gain ``a = init_gain`` the tanh units work near
      their linear point, so ``z = c_init x (1 − O(a² x²))`` on the first ``min(n, widths)``
      channels (|y − tanh(c_init x)| < 0.01 for |x| ≤ 1 at a = 0.1). The units outside the
      identity path get random input weights (scale ``init_noise``) so that they do not stay
      dead; the identity path's rows get none, so they do not disturb the start.

    Args:
        n_sensors: n.
        n_motors: m.
        batch_size: B robots.
        hidden: hidden-layer widths (at least one layer), e.g. ``(32,)`` or ``(64, 64)``.
        c_init: the initial feedback strength (the paper's C = c_init·I).
        skip: keep the linear path ``C x``.
        init_gain: a, the first layer's gain without the skip path.
        init_noise: scale of the random part of the weights without the skip path.
        seed: seed of the initialisation (all robots of a batch start alike).
        dtype, device: parameter dtype and device.

    Shapes: ``forward(x: [B, n]) -> y: [B, m]``; :meth:`gain` ``-> [B, m, n]``.
    """

    #: the forward broadcasts over extra leading dimensions (``[k, B, n]``): its Jacobians are
    #: one replicated backward pass (:mod:`gso_torch.autograd_rule`)
    broadcasts = True

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        batch_size: int = 1,
        *,
        hidden: Sequence[int] = (32,),
        c_init: float = 1.0,
        skip: bool = True,
        init_gain: float = 0.1,
        init_noise: float = 0.01,
        seed: int = 0,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        self.batch_size = positive_int("batch_size", batch_size)
        widths = [int(w) for w in hidden] if not isinstance(hidden, int) else [hidden]
        if not widths:
            raise ValueError("hidden must name at least one hidden-layer width, got []")
        for w in widths:
            positive_int("hidden", w)
        if not math.isfinite(c_init):
            raise ValueError(f"c_init must be a finite number, got {c_init!r}")
        non_negative("init_noise", init_noise)
        if not (isinstance(init_gain, (int, float)) and math.isfinite(init_gain) and init_gain > 0):
            raise ValueError(f"init_gain must be a finite number > 0, got {init_gain!r}")
        self.hidden = tuple(widths)
        self.skip = bool(skip)
        self.c_init = float(c_init)
        gen = torch.Generator(device="cpu").manual_seed(int(seed))
        B, n, m = batch_size, n_sensors, n_motors

        def rand(o: int, i: int, scale: float) -> Tensor:
            r = (torch.rand((o, i), generator=gen, dtype=torch.float64) * 2 - 1) * scale
            return r.to(dtype=dtype, device=device)

        def eye(o: int, i: int) -> Tensor:
            return torch.eye(o, i, dtype=dtype, device=device)

        def stack(w: Tensor) -> Tensor:
            return w.expand(B, *w.shape).clone()

        layers = []
        d_in = n
        for k, w in enumerate(widths):
            if skip:
                W = rand(w, d_in, 1.0 / math.sqrt(d_in))
            else:  # the identity path's rows stay exact; the other units get the noise
                W = (init_gain if k == 0 else 1.0) * eye(w, d_in)
                W[min(w, d_in):] = rand(w - min(w, d_in), d_in, init_noise)
            layers.append(_StackedLinear(stack(W), torch.zeros(B, w, dtype=dtype, device=device)))
            d_in = w
        self.layers = nn.ModuleList(layers)
        if skip:
            self.C = nn.Parameter(stack(self.c_init * eye(m, n)))
            w_out = torch.zeros(m, d_in, dtype=dtype, device=device)
        else:
            w_out = (self.c_init / init_gain) * eye(m, d_in)
        self.W_out = nn.Parameter(stack(w_out))
        self.h = nn.Parameter(torch.zeros(B, m, dtype=dtype, device=device))

    def features(self, x: Tensor) -> Tensor:
        """``φ(x)``: the last hidden layer's activity ``[B, widths[-1]]``."""
        u = x
        for layer in self.layers:
            u = torch.tanh(layer(u))
        return u

    def preactivation(self, x: Tensor) -> Tensor:
        """``z = C x + h + W_out φ(x)`` (without ``C x`` if ``skip=False``)."""
        z = mv(self.W_out, self.features(x)) + self.h
        if self.skip:
            z = z + mv(self.C, x)
        return z

    def forward(self, x: Tensor) -> Tensor:
        """``y = tanh(z)``, in (−1, 1)."""
        return torch.tanh(self.preactivation(x))

    @torch.no_grad()
    def gain(self) -> Tensor:
        """The network's linear gain ``[B, m, n]``: ``C + W_out W_L ⋯ W_1`` (tanh'(0) = 1).

        It is ``∂z/∂x`` at ``x = 0`` while the hidden biases are 0, and the paper's C for a
        network whose output weights are 0 (a fresh one with ``skip=True``).
        """
        G: Tensor = self.W_out
        for layer in reversed(list(self.layers)):
            G = G @ cast(_StackedLinear, layer).weight
        return G + self.C if self.skip else G.clone()

    def damping_targets(self) -> dict[str, Tensor]:
        """The cubic damping's targets (Sox, docs/algorithm.md section 2): C toward 1.2·I."""
        if not self.skip:
            return {}
        eye = torch.eye(self.n_motors, self.n_sensors, dtype=self.C.dtype, device=self.C.device)
        return {"C": 1.2 * eye}


class VmapController(nn.Module):
    """B robots' copies of any single-robot module, run with ``functional_call`` and ``vmap``.

    ``template`` maps one robot's sensors ``[n]`` to its motor preactivation ``z [m]``; the
    controller's output is ``y = tanh(z)``. Each robot gets its own copy of the template's
    parameters (all start equal), stored stacked ``[B, ...]`` as this module's parameters.

    Args:
        template: e.g. ``nn.Sequential(nn.Linear(n, 64), nn.Tanh(), nn.Linear(64, m))``.
        n_sensors, n_motors: n and m (checked against the template's output).
        batch_size: B.
        dtype, device: parameter dtype and device.
    """

    def __init__(
        self,
        template: nn.Module,
        n_sensors: int,
        n_motors: int,
        batch_size: int = 1,
        *,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(template, nn.Module):
            raise ValueError(f"template must be an nn.Module, got {type(template).__name__}")
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        self.batch_size = positive_int("batch_size", batch_size)
        base = copy.deepcopy(template).to(dtype=dtype, device=device)
        params, buffers = stack_module_state([base] * batch_size)
        self._names = list(params)
        self._buffers_names = list(buffers)
        for name, p in params.items():
            self.register_parameter(name.replace(".", "__"), nn.Parameter(p.detach().clone()))
        for name, b in buffers.items():
            self.register_buffer(name.replace(".", "__"), b.detach().clone())
        self.__dict__["_template"] = base  # the structure only (not a submodule)
        self._template: nn.Module
        z = self._single_z(0, torch.zeros(n_sensors, dtype=dtype, device=device))
        if z.shape != (n_motors,):
            raise ValueError(
                f"template maps [{n_sensors}] to {list(z.shape)}, the controller needs [{n_motors}]"
            )

    def _stacked(self) -> tuple[dict[str, Tensor], dict[str, Tensor]]:
        p = {n: getattr(self, n.replace(".", "__")) for n in self._names}
        b = {n: getattr(self, n.replace(".", "__")) for n in self._buffers_names}
        return p, b

    def _single_z(self, b: int, x: Tensor) -> Tensor:
        p, bufs = self._stacked()
        return functional_call(self._template, ({k: v[b] for k, v in p.items()},
                                                {k: v[b] for k, v in bufs.items()}), (x,))

    def preactivation(self, x: Tensor) -> Tensor:
        """``z_b = template(θ_b; x_b)`` for every robot b, ``[B, m]``."""
        p, bufs = self._stacked()

        def one(pb: dict[str, Tensor], bb: dict[str, Tensor], xb: Tensor) -> Tensor:
            return functional_call(self._template, (pb, bb), (xb,))

        return vmap(one)(p, bufs, x)

    def forward(self, x: Tensor) -> Tensor:
        return torch.tanh(self.preactivation(x))


# ----------------------------------------------------------------------------- the agent


def _dtype(value: torch.dtype | str) -> torch.dtype:
    if isinstance(value, str):
        if value not in DTYPES:
            raise ValueError(f"dtype must be one of {sorted(DTYPES)}, got {value!r}")
        return DTYPES[value]
    return value


class DeepSox(Agent):
    """Sox (docs/algorithm.md section 2) for any differentiable controller and forward model.

    Call t with ``x_t`` returns ``y_t = K(x_t)`` computed before learning. Learning, from call 10
    on, with ``x = x_{t−1}``, the motor values sent ``y_s = y_{t−1}`` and ``x' = x_t``:

    1. ``ξ = x' − M(y_s, x)``; ``L = ∂M(K(x), x)/∂x``; ``E = ‖L⁻¹ξ‖²`` (Eq. 7).
    2. model: for :class:`~gso_torch.LinearForwardModel` Sox's rule (causeaware ``ŷ``, cubic
       damping, ``clip_0.1``); for any other model ``φ += clip_0.1(ε_A (−½ ∂‖ξ‖²/∂φ))``.
    3. controller (Eq. 8), every parameter θ: ``θ += clip_0.05(ε_C (−½ ∂E/∂θ))``, then the cubic
       damping toward the controller's ``damping_targets()`` (C₀ = 1.2·I for C).
    4. guidance (Eq. 9), while a target is pending and γ > 0:
       ``θ += clip_0.05(γ ε_C (∂z/∂θ)ᵀ P δ)`` with ``P = J_yᵀ (LLᵀ)⁻¹ J_y`` (J_y after the model
       step), ``δ = (y^G − y_s) ⊙ g'`` and ``∂z/∂θ`` at the parameters before step 3
       (:func:`guidance_direction`).

    With ``controller=Controller`` (``tanh(Cx + h)``) and the linear model this is the Sox preset
    exactly (tested to 1e-10 in float64); with the defaults it is an :class:`MLPController` and
    the :class:`~gso_torch.MLPForwardModel`.

    The step is :func:`gso_torch.autograd_rule.sox_step_autograd` (the one ``Sox(backend=
    "autograd")`` runs) for any modules, and for the package's MLPs (an :class:`MLPController`
    and an :class:`~gso_torch.MLPForwardModel`) by default the same rule in closed form,
    :func:`gso_torch.deep_kernel.deep_sox_step` (equal to 1e-10, tested; ~10x faster at B = 1).

    The buffer ``C`` ``[B, m, n]`` is the controller's linear gain (``gain()``, for the paper's
    controller its C), refreshed every learning step: what a runner draws as the controller
    matrix and bounds by its largest-parameter check.

    Args:
        n_sensors: n ≥ 1.
        n_motors: m ≥ 1.
        teaching: enable guidance (targets are ignored otherwise).
        gamma: γ ≥ 0, a float or one value per robot.
        init_feedback: c_init of the default controller (``C = c_init·I``).
        hidden: hidden widths of the default :class:`MLPController`.
        skip: the default controller's linear path ``C x``.
        seed: seed of the default controller's initialisation.
        controller: None (an :class:`MLPController`), a controller module with B robots, or a
            factory ``(n, m, batch_size=, dtype=, device=) -> module``.
        model: None (an :class:`~gso_torch.MLPForwardModel` of width ``model_hidden``), a
            :class:`~gso_torch.ForwardModel` with B robots, or a factory as for ``controller``.
        model_hidden: width of the default model's hidden layer.
        eps_c: ε_C, controller step (along −½ × gradient), per robot.
        eps_a: ε_A, model step, per robot.
        damping: d, the cubic damping (and the linear model's decay of S and b).
        causeaware: c_a for the linear model (None: 0.01 with the extended model, 0 without).
        extended_model: the default models' ``S x`` term.
        batch_size: B robots (None: set by the first call).
        backend: ``"auto"`` (the closed form for the package's MLPs, else autograd) or
            ``"autograd"``.
        kernel: for the closed form, ``"auto"`` (numpy views on CPU, torch elsewhere),
            ``"numpy"`` or ``"torch"``.
        nonfinite: ``"raise"`` or ``"hold"`` for NaN/Inf sensor values.
        dtype: ``torch.float32``/``torch.float64`` or ``"float32"``/``"float64"``.
        device: as usual.
    """

    learn_from = 10
    controller: nn.Module  # type: ignore[assignment]  # any controller, not only Eq. 2
    model: nn.Module  # type: ignore[assignment]
    gamma: Tensor
    eps_c: Tensor
    eps_a: Tensor
    C: Tensor
    t: Tensor
    x_prev: Tensor
    y_prev: Tensor
    teach_target: Tensor
    teach_pending: Tensor
    diag_tle: Tensor
    diag_prediction_error: Tensor
    _kernel_state = DeepArrays

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        teaching: bool = False,
        gamma: PerRobot = 0.01,
        init_feedback: float = 1.0,
        *,
        hidden: Sequence[int] = (32,),
        skip: bool = True,
        seed: int = 0,
        controller: nn.Module | Callable[..., nn.Module] | None = None,
        model: ForwardModel | Callable[..., ForwardModel] | None = None,
        model_hidden: int = 32,
        eps_c: PerRobot = 0.1,
        eps_a: PerRobot = 0.1,
        damping: float = 1e-5,
        causeaware: float | None = None,
        extended_model: bool = True,
        backend: str = "auto",
        kernel: str = "auto",
        batch_size: int | None = None,
        nonfinite: str = "raise",
        dtype: torch.dtype | str = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        dt = _dtype(dtype)
        super().__init__(n_sensors, n_motors, batch_size, nonfinite=nonfinite, dtype=dt, device=device)
        self.backend = check_choice("backend", backend, BACKENDS)
        self.kernel = check_choice("kernel", kernel, KERNELS)
        self.teaching = check_bool("teaching", teaching)
        self.init_feedback = non_negative("init_feedback", init_feedback)
        widths = check_items("hidden", hidden, lambda w: is_integer(w) and w >= 1,
                             "a non-empty list of layer widths (integers >= 1)")
        self.hidden = tuple(int(w) for w in widths)
        self.skip = check_bool("skip", skip)
        self.seed = positive_int("seed", seed, minimum=0)
        self.model_hidden = positive_int("model_hidden", model_hidden)
        self.damping = non_negative("damping", damping)
        self.extended_model = check_bool("extended_model", extended_model)
        ca = (0.01 if extended_model else 0.0) if causeaware is None else causeaware
        self.causeaware = non_negative("causeaware", ca)
        self.__dict__["_controller_factory"] = controller  # not submodules: built in _build
        self.__dict__["_model_factory"] = model
        self._hyper = dict(gamma=gamma, eps_c=eps_c, eps_a=eps_a)
        longest = max(batch_len(v) for v in self._hyper.values())
        for given in (controller, model):
            if isinstance(given, nn.Module):
                longest = max(longest, int(getattr(given, "batch_size", 1)))
        if self._lazy_batch and longest > 1:  # per-robot values or given modules fix the batch
            self.batch_size, self._lazy_batch = longest, False
        self._build()

    # ------------------------------------------------------------------------------------
    def _module(self, given: Any, name: str, default: Callable[[], nn.Module]) -> nn.Module:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        if given is None:
            return default()
        if isinstance(given, nn.Module):
            dims = tuple(getattr(given, k, None) for k in ("n_sensors", "n_motors", "batch_size"))
            if dims != (n, m, B):
                raise ValueError(f"{name} has (n, m, B) = {dims}, the agent needs ({n}, {m}, {B})")
            return given.to(dtype=self.dtype, device=self._device)
        if callable(given):
            return given(n, m, batch_size=B, dtype=self.dtype, device=self._device)
        raise ValueError(f"{name} must be an nn.Module, a factory or None, got {given!r}")

    def _build(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        dt, dev = self.dtype, self._device
        self.controller = self._module(
            self._controller_factory, "controller",
            lambda: MLPController(n, m, B, hidden=self.hidden, c_init=self.init_feedback,
                                  skip=self.skip, seed=self.seed, dtype=dt, device=dev),
        )
        self.model = self._module(self._model_factory, "model", self._default_model)
        for k, v in self._hyper.items():
            self.register_buffer(k, per_robot(k, v, B, self.dtype, self._device))
        for p in self.controller.parameters():
            if p.requires_grad and (p.dim() == 0 or p.shape[0] != B):
                raise ValueError("controller: every learned parameter needs the robot index first "
                                 f"([B={B}, ...]), got shape {list(p.shape)}")
        self._make_constants()
        gain = self._gain()
        self.register_buffer("C", gain if gain is not None else torch.zeros(B, m, n, dtype=dt, device=dev))
        self._all_learned = self.backend == "auto" and all(
            p.requires_grad for k, p in self.named_parameters() if k != "model.linear.S")
        self._init_history()

    def _make_constants(self) -> None:
        """The damping targets and the linear model's A₀ as non-persistent buffers, made in the
        agent's dtype and device (again after a move: exact in the new dtype, not a cast)."""
        self._target_names: list[str | None] = []
        for i, target in enumerate(self._damping_targets()):
            name = None if target is None else f"damping_target_{i}"
            if name is not None:
                self.register_buffer(name, target, persistent=False)
            self._target_names.append(name)
        if isinstance(self.model, LinearForwardModel):
            eye = torch.eye(self.n_sensors, self.n_motors, dtype=self.dtype, device=self._device)
            self.register_buffer("A0", eye, persistent=False)

    def _default_model(self) -> nn.Module:
        """The MLP model, every robot starting as robot 0 (so a batch equals single agents)."""
        M = MLPForwardModel(self.n_sensors, self.n_motors, self.batch_size, hidden=self.model_hidden,
                            extended=self.extended_model, dtype=self.dtype, device=self._device)
        with torch.no_grad():
            for p in M.parameters():
                p.copy_(p[:1].expand_as(p).clone())
        return M

    def _damping_targets(self) -> list[Tensor | None]:
        K = self.controller
        named = dict(K.named_parameters())
        if isinstance(K, Controller):
            targets = {"C": 1.2 * torch.eye(self.n_motors, self.n_sensors, dtype=K.C.dtype,
                                            device=K.C.device)}
        else:
            fn = getattr(K, "damping_targets", None)
            targets = fn() if fn is not None else {}
        by_id = {id(named[k]): v for k, v in targets.items() if k in named}
        return [by_id.get(id(p)) for p in controller_parameters(K)]

    def _targets(self) -> list[Tensor | None]:
        return [None if k is None else self._buffers[k] for k in self._target_names]

    def _gain(self) -> Tensor | None:
        K = self.controller
        if isinstance(K, Controller):
            return K.C.detach().clone()
        fn = getattr(K, "gain", None)
        return fn().detach().clone() if fn is not None else None

    # ------------------------------------------------------------------------------------
    #: the robots whose pending target applies now (teaching, pending and γ > 0): Sox's rule
    _guidance_mask = cast(Callable[["DeepSox"], "Tensor | None"], Sox._guidance_mask)

    def _closed_form(self) -> bool:
        """The closed form applies to the package's MLPs (exactly those types) with every
        parameter learned (checked when built: freeze one, and the agent must be rebuilt)."""
        K, M = self.controller, self.model
        return self._all_learned and type(K) is MLPController and type(M) is MLPForwardModel

    def _state_arrays(self) -> dict[str, Tensor]:
        K, M = cast(MLPController, self.controller), cast(MLPForwardModel, self.model)
        out: dict[str, Tensor] = {}
        for k, layer in enumerate(K.layers):
            lin = cast(_StackedLinear, layer)
            out[f"layer{k}_W"], out[f"layer{k}_b"] = lin.weight, lin.bias
        if K.skip:
            out["C"] = K.C
            target = self._targets()[controller_parameters(K).index(K.C)]
            if target is not None:
                out["C0"] = target
        out.update(W_out=K.W_out, h=K.h, A=M.linear.A, b=M.linear.b, W1=M.inner.weight,
                   b1=M.inner.bias, W2=M.outer.weight, b2=M.outer.bias)
        if M.linear.extended:
            out["S"] = M.linear.S
        out.update(x=self.x_prev, y_s=self.y_prev, eps_c=self.eps_c, eps_a=self.eps_a,
                   gamma=self.gamma, teach_target=self.teach_target, diag_tle=self.diag_tle,
                   diag_pe=self.diag_prediction_error, gain=self.C)
        return out

    def _learn_and_act(self, x_now: Tensor) -> Tensor:
        if self._closed_form():
            o, s = self._kernel_views()
            y = mlp_act(s, x_now.detach().numpy() if o is NUMPY else x_now, ops=o)
            y_now = torch.from_numpy(y) if o is NUMPY else y
        else:
            y_now = self.controller(x_now)
        if self._t >= self.learn_from:
            self._learn(self.x_prev, self.y_prev, x_now)
        return y_now

    def _learn(self, x: Tensor, y_s: Tensor, x_next: Tensor) -> None:
        """One learning step: :func:`gso_torch.deep_kernel.deep_sox_step` for the package's MLPs
        (``x``, ``y_s`` are the history buffers its views read), else the general step by
        autograd (:func:`gso_torch.autograd_rule.sox_step_autograd`)."""
        mask = self._guidance_mask()
        if self._closed_form():
            o, s = self._kernel_views()
            guide = None if mask is None else (mask.numpy() if o is NUMPY else mask)
            deep_sox_step(s, x_next.detach().numpy() if o is NUMPY else x_next, guide=guide,
                          damping=self.damping, ops=o)
        else:
            tle, pe = sox_step_autograd(
                self.controller, self.model, x, y_s, x_next, eps_c=self.eps_c, eps_a=self.eps_a,
                gamma=self.gamma, guide=mask, teach_target=self.teach_target,
                damping=self.damping, causeaware=self.causeaware,
                damping_targets=self._targets(), A0=self._buffers.get("A0"),
            )
            self.diag_tle.copy_(tle)
            self.diag_prediction_error.copy_(pe)
            gain = self._gain()
            if gain is not None:
                self.C.copy_(gain)
        if mask is not None:
            self.teach_pending.logical_and_(~mask)

    # ------------------------------------------------------------------------------------
    def set_sensor_teaching(self, target: Tensor | Any) -> None:
        """Sensor teaching ``y^G = clip_0.95(pinv(A)(x^G − b))`` with the model's linear part.

        Raises:
            ValueError: if the model has no linear part (attributes ``A`` and ``b``).
        """
        if getattr(self.model, "A", None) is None or getattr(self.model, "b", None) is None:
            raise ValueError("set_sensor_teaching needs a model with a linear part (A and b), "
                             f"got {type(self.model).__name__}")
        super().set_sensor_teaching(target)

    def diagnostics(self) -> dict[str, Tensor]:
        """Per-robot ``[B]``: tle, prediction_error, norm_C (of the gain C), norm_A, max_param."""
        out = dict(
            tle=self.diag_tle.clone(),
            prediction_error=self.diag_prediction_error.clone(),
            norm_C=torch.linalg.matrix_norm(self.C),
        )
        A = getattr(self.model, "A", None)
        if isinstance(A, Tensor):
            out["norm_A"] = torch.linalg.matrix_norm(A.detach())
        B = self.batch_size
        out["max_param"] = torch.stack(
            [p.detach().abs().reshape(B, -1).amax(1) for p in controller_parameters(self.controller)]
        ).amax(0)
        return out
