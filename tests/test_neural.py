"""Any differentiable controller in the guided loop (gso_torch.neural, docs/neural.md).

The general path (autograd through the loop Jacobian, Eq. 9 pulled back by a vector-Jacobian
product) must be the closed form of docs/algorithm.md for the paper's ``tanh(Cx + h)``, its
gradients must match finite differences for a deep controller, and the deep agent must behave
as an agent of the runner: exact state, batch = singles, faults stopped with the data kept.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import CONF
from hydra import compose, initialize_config_dir
from torch import nn

import sims.runner.cli as R
from gso_torch import (
    Controller,
    DeepSox,
    LinearForwardModel,
    MLPController,
    MLPForwardModel,
    Sox,
    VmapController,
)
from gso_torch.autograd_rule import (
    controller_parameters,
    guidance_direction,
    preactivation_pullback,
    tle_gradients,
)
from gso_torch.kernels import tle_descent_closed_form
from gso_torch.linalg import mv, outer
from gso_torch.losses import loop_jacobian, time_loop_error
from gso_torch.optim import motor_space_metric, sensor_space_metric
from gso_torch.protocols import AgentLike
from sims.runner.callbacks import RunCallback, RunView

F64 = torch.float64


def paper_modules(B, n, m, seed=0, extended=True):
    """The paper's controller and the linear model at a random, well-conditioned state."""
    g = torch.Generator().manual_seed(seed)
    w = 0.3 * (4 / max(n, m)) ** 0.5
    K = Controller(n, m, B)
    M = LinearForwardModel(n, m, B, extended=extended)
    with torch.no_grad():
        K.C.copy_(torch.eye(m, n) + w * torch.randn(B, m, n, generator=g, dtype=F64))
        K.h.copy_(0.2 * torch.randn(B, m, generator=g, dtype=F64))
        M.A.copy_(torch.eye(n, m) + w * torch.randn(B, n, m, generator=g, dtype=F64))
        if extended:
            M.S.copy_(0.1 * torch.randn(B, n, n, generator=g, dtype=F64))
        M.b.copy_(0.1 * torch.randn(B, n, generator=g, dtype=F64))
    x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
    xi = 0.1 * torch.randn(B, n, generator=g, dtype=F64)
    return K, M, x, xi


def perturbed_mlp(B, n, m, hidden=(5, 4), seed=0, scale=0.3):
    """A small MLP controller and MLP model moved away from their (partly zero) initialisation."""
    g = torch.Generator().manual_seed(seed)
    K = MLPController(n, m, B, hidden=hidden, c_init=0.9)
    M = MLPForwardModel(n, m, B, hidden=4)
    with torch.no_grad():
        for p in list(K.parameters()) + list(M.parameters()):
            if p.requires_grad:
                p.add_(scale * torch.randn(p.shape, generator=g, dtype=F64))
    x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
    xi = 0.1 * torch.randn(B, n, generator=g, dtype=F64)
    return K, M, x, xi


def paper_factory(n, m, batch_size, dtype, device):
    return Controller(n, m, batch_size, dtype=dtype, device=device)


def linear_factory(extended=True):
    def make(n, m, batch_size, dtype, device):
        return LinearForwardModel(n, m, batch_size, extended=extended, dtype=dtype, device=device)

    return make


SHAPES = [(1, 4, 4), (3, 13, 13), (2, 6, 3), (2, 3, 5)]


# ------------------------------------------------------------------ general = closed form


@pytest.mark.parametrize("B,n,m", SHAPES)
def test_loop_jacobian_of_the_paper_controller_is_AGC_plus_S(B, n, m):
    K, M, x, _ = paper_modules(B, n, m)
    y = K(x).detach()
    expected = M.A.detach() @ ((1 - y * y).unsqueeze(-1) * K.C.detach()) + M.S.detach()
    torch.testing.assert_close(loop_jacobian(K, M, x).detach(), expected, atol=1e-13, rtol=0)


@pytest.mark.parametrize("B,n,m", SHAPES)
@pytest.mark.parametrize("extended", [True, False])
def test_general_tle_gradient_is_the_closed_form(B, n, m, extended):
    if not extended and n > m:
        pytest.skip("L = A G' C has rank m < n: singular without S")
    K, M, x, xi = paper_modules(B, n, m, extended=extended)
    (gC, gh), E, Linv = tle_gradients(K, M, x, xi)
    cf = tle_descent_closed_form(K.C.detach(), K.h.detach(), M.A.detach(),
                                 M.S.detach() if extended else None, x, xi)
    torch.testing.assert_close(-0.5 * gC, cf["dC"], atol=1e-10, rtol=0)
    torch.testing.assert_close(-0.5 * gh, cf["dh"], atol=1e-10, rtol=0)
    torch.testing.assert_close(E, (cf["v"] ** 2).sum(-1), atol=1e-10, rtol=0)
    torch.testing.assert_close(Linv, cf["Linv"], atol=1e-10, rtol=0)
    # and the same as differentiating the time-loop error through jacrev's L
    E2 = time_loop_error(K, M, x, xi)
    gC2, gh2 = torch.autograd.grad(E2.sum(), [K.C, K.h])
    torch.testing.assert_close(gC, gC2, atol=1e-10, rtol=0)
    torch.testing.assert_close(gh, gh2, atol=1e-10, rtol=0)


@pytest.mark.parametrize("B,n,m", SHAPES)
def test_general_guidance_is_eq9_for_both_metrics(B, n, m):
    K, M, x, xi = paper_modules(B, n, m)
    g = torch.Generator().manual_seed(5)
    y_s = torch.tanh(torch.randn(B, m, generator=g, dtype=F64))
    target = 0.9 * torch.tanh(torch.randn(B, m, generator=g, dtype=F64))
    y = K(x).detach()
    delta = (target - y_s) * (1 - y * y)
    _, _, Linv = tle_gradients(K, M, x, xi)
    Lm = (1 - y * y).unsqueeze(-1) * (K.C.detach() @ M.A.detach())
    for P in (sensor_space_metric(M.A.detach(), Linv), motor_space_metric(Lm)):
        dC, dh = guidance_direction(K, x, y_s, target, P)
        Pd = mv(P, delta)
        torch.testing.assert_close(dC, outer(Pd, x), atol=1e-12, rtol=0)
        torch.testing.assert_close(dh, Pd, atol=1e-12, rtol=0)


class OutputOnly(nn.Module):
    """``tanh(Cx + h)`` with no ``preactivation``: the pullback goes through y."""

    def __init__(self, K: Controller) -> None:
        super().__init__()
        self.inner = K
        self.n_sensors, self.n_motors, self.batch_size = K.n_sensors, K.n_motors, K.batch_size

    def forward(self, x):
        return self.inner(x)


def test_pullback_through_the_output_equals_the_preactivation_one():
    K, _, x, _ = paper_modules(3, 4, 4)
    w = torch.randn(3, 4, generator=torch.Generator().manual_seed(2), dtype=F64)
    a = preactivation_pullback(K, x, w)
    b = preactivation_pullback(OutputOnly(K), x, w)
    for u, v in zip(a, b, strict=True):
        torch.testing.assert_close(u, v, atol=1e-10, rtol=0)


@pytest.mark.parametrize("extended", [True, False])
@pytest.mark.parametrize("B,n,m", [(3, 4, 4), (2, 13, 13), (2, 5, 3)])
def test_deep_agent_with_the_paper_controller_is_sox(B, n, m, extended):
    """The whole learning step (model, Eq. 8, damping, Eq. 9) equals the closed-form Sox.

    Over 25 steps (15 learning steps) of a random open-loop stream the two agree to 1e-10
    (rounding differences grow with the steps); one step from the same state to 1e-12.
    """
    if not extended and n > m:
        pytest.skip("L = A G' C has rank m < n: singular without S")
    kw = dict(teaching=True, gamma=[0.3 * (b + 1) for b in range(B)], batch_size=B,
              extended_model=extended)
    sox = Sox(n, m, **kw)
    deep = DeepSox(n, m, controller=paper_factory, model=linear_factory(extended), **kw)
    auto = Sox(n, m, backend="autograd", **kw)  # Sox's autograd backend: DeepSox's general step
    g = torch.Generator().manual_seed(1)
    for t in range(25):
        x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
        if t % 3 == 0:
            target = torch.rand(B, m, generator=g, dtype=F64) * 2 - 1
            sox.set_motor_teaching(target)
            deep.set_motor_teaching(target)
            auto.set_motor_teaching(target)
        y1, y2 = sox.step(x), deep.step(x)
        torch.testing.assert_close(y2, y1, atol=1e-10, rtol=0)
        torch.testing.assert_close(auto.step(x), y1, atol=1e-10, rtol=0)
    assert not bool(auto.teach_pending.any())
    for a, b in ((deep.controller.C, sox.controller.C), (deep.controller.h, sox.controller.h),
                 (deep.model.A, sox.model.A), (deep.model.b, sox.model.b)):
        torch.testing.assert_close(a.detach(), b.detach(), atol=1e-10, rtol=0)
    torch.testing.assert_close(deep.diagnostics()["tle"], sox.diagnostics()["tle"], atol=0, rtol=1e-10)
    torch.testing.assert_close(deep.C, sox.controller.C.detach(), atol=1e-10, rtol=0)
    # one learning step (with guidance) from the very same state
    with torch.no_grad():
        sd = sox.state_dict()
        for k, v in deep.state_dict().items():
            if k in sd:
                v.copy_(sd[k])
    x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
    target = torch.rand(B, m, generator=g, dtype=F64) * 2 - 1
    sox.set_motor_teaching(target)
    deep.set_motor_teaching(target)
    sox.step(x)
    deep.step(x)
    for a, b in ((deep.controller.C, sox.controller.C), (deep.controller.h, sox.controller.h),
                 (deep.model.A, sox.model.A), (deep.model.S, sox.model.S), (deep.model.b, sox.model.b)):
        torch.testing.assert_close(a.detach(), b.detach(), atol=1e-12, rtol=0)


def test_vmap_controller_is_the_paper_controller_with_the_same_weights():
    B, n, m = 3, 4, 4
    K, M, x, xi = paper_modules(B, n, m)
    V = VmapController(nn.Linear(n, m), n, m, B)
    with torch.no_grad():
        V.weight.copy_(K.C)
        V.bias.copy_(K.h)
    torch.testing.assert_close(V(x), K(x), atol=1e-14, rtol=0)
    (gW, gb), _, _ = tle_gradients(V, M, x, xi)
    (gC, gh), _, _ = tle_gradients(K, M, x, xi)
    torch.testing.assert_close(gW, gC, atol=1e-10, rtol=0)
    torch.testing.assert_close(gb, gh, atol=1e-10, rtol=0)


# ------------------------------------------------------------------ a deep controller


@pytest.mark.parametrize("skip", [True, False])
def test_tle_gradient_of_an_mlp_matches_finite_differences(skip):
    B, n, m = 2, 3, 3
    K, M, x, xi = perturbed_mlp(B, n, m)
    if not skip:
        K = MLPController(n, m, B, hidden=(5, 4), skip=False, c_init=0.9)
        with torch.no_grad():
            for p in K.parameters():
                p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(3), dtype=F64))
    grads, E, _ = tle_gradients(K, M, x, xi)
    h = 1e-6
    for p, g in zip(controller_parameters(K), grads, strict=True):
        flat = p.data.view(-1)
        for i in range(0, flat.numel(), max(1, flat.numel() // 7)):
            old = flat[i].item()
            flat[i] = old + h
            ep = time_loop_error(K, M, x, xi).detach().sum()
            flat[i] = old - h
            em = time_loop_error(K, M, x, xi).detach().sum()
            flat[i] = old
            fd = (ep - em).item() / (2 * h)
            assert g.reshape(-1)[i].item() == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_cheap_tle_gradient_equals_autograd_through_the_loop_jacobian():
    K, M, x, xi = perturbed_mlp(3, 5, 4)
    grads, E, _ = tle_gradients(K, M, x, xi)
    E2 = time_loop_error(K, M, x, xi)
    ref = torch.autograd.grad(E2.sum(), controller_parameters(K))
    torch.testing.assert_close(E, E2.detach(), atol=1e-12, rtol=0)
    for a, b in zip(grads, ref, strict=True):
        torch.testing.assert_close(a, b, atol=1e-10, rtol=1e-10)


def test_mlp_controller_starts_as_tanh_cinit_x():
    x = torch.linspace(-1, 1, 21, dtype=F64)[:, None].expand(21, 5).clone()
    x[:, 1] *= -0.5
    exact = MLPController(5, 5, 21, hidden=(16, 8), c_init=0.85)
    torch.testing.assert_close(exact(x), torch.tanh(0.85 * x), atol=0, rtol=0)
    torch.testing.assert_close(exact.gain()[0], 0.85 * torch.eye(5, dtype=F64), atol=0, rtol=0)
    no_skip = MLPController(5, 5, 21, hidden=(16, 8), c_init=0.85, skip=False)
    assert (no_skip(x) - torch.tanh(0.85 * x)).abs().max() < 0.01
    narrow = MLPController(5, 5, 1, hidden=(3,), skip=False)  # 3 < n: only 3 channels pass
    assert narrow.gain()[0, 3:].abs().max() < 0.1


def test_mlp_controller_rejects_bad_arguments():
    with pytest.raises(ValueError, match="hidden"):
        MLPController(3, 3, hidden=())
    with pytest.raises(ValueError, match="hidden"):
        MLPController(3, 3, hidden=(4, 0))
    with pytest.raises(ValueError, match="init_gain"):
        MLPController(3, 3, skip=False, init_gain=0.0)
    with pytest.raises(ValueError, match="dtype"):
        DeepSox(3, 3, dtype="float16")
    with pytest.raises(ValueError, match="controller has"):
        DeepSox(3, 3, batch_size=2, controller=MLPController(3, 3, 3))


# ------------------------------------------------------------------ the deep agent


def drive(agent, steps, B, n, m, seed=0):
    g = torch.Generator().manual_seed(seed)
    ys = []
    for t in range(steps):
        x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
        if t % 2 == 0:
            agent.set_motor_teaching(0.9 * torch.tanh(torch.randn(B, m, generator=g, dtype=F64)))
        ys.append(agent.step(x))
    return torch.stack(ys)


def test_deep_agent_is_an_agent_and_its_state_dict_is_exact():
    B, n, m = 2, 4, 3
    a = DeepSox(n, m, teaching=True, gamma=0.2, batch_size=B, hidden=(6, 5))
    assert isinstance(a, AgentLike)
    drive(a, 30, B, n, m)
    b = DeepSox(n, m, teaching=True, gamma=0.2, batch_size=B, hidden=(6, 5))
    b.load_state_dict(a.state_dict())
    assert b._t == a._t == 30
    ya, yb = drive(a, 20, B, n, m, seed=7), drive(b, 20, B, n, m, seed=7)
    assert torch.equal(ya, yb)
    for (k, u), (_, v) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(u, v), k
    lazy = DeepSox(n, m, teaching=True, gamma=0.2, hidden=(6, 5))  # batch size from the state
    lazy.load_state_dict(a.state_dict())
    assert lazy.batch_size == B and torch.equal(drive(lazy, 5, B, n, m, 9), drive(a, 5, B, n, m, 9))


def test_batched_deep_agent_equals_single_ones():
    B, n, m = 3, 5, 4
    gammas = [0.0, 0.1, 0.4]
    batched = DeepSox(n, m, teaching=True, gamma=gammas, hidden=(8,))
    singles = [DeepSox(n, m, teaching=True, gamma=gv, batch_size=1, hidden=(8,)) for gv in gammas]
    g = torch.Generator().manual_seed(3)
    for _ in range(40):
        x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
        target = 0.9 * torch.tanh(torch.randn(B, m, generator=g, dtype=F64))
        batched.set_motor_teaching(target)
        y = batched.step(x)
        for b, s in enumerate(singles):
            s.set_motor_teaching(target[b])
            torch.testing.assert_close(s.step(x[b]), y[b], atol=1e-12, rtol=0)
    for b, s in enumerate(singles):
        for (k, u), (_, v) in zip(s.state_dict().items(), batched.state_dict().items(), strict=True):
            if u.dim() >= 1 and u.is_floating_point():
                torch.testing.assert_close(u[0], v[b], atol=1e-12, rtol=0, msg=k)


def test_guidance_pulls_a_deep_controller_to_its_target():
    n = m = 3
    target = torch.tensor([0.6, -0.5, 0.4], dtype=F64)
    out = {}
    for gamma in (0.0, 1.0):
        a = DeepSox(n, m, teaching=True, gamma=gamma, batch_size=1, hidden=(8,), init_feedback=0.5)
        x = torch.zeros(1, n, dtype=F64)
        for _ in range(300):
            a.set_motor_teaching(target)
            y = a.step(x + 0.01 * torch.sin(torch.arange(n, dtype=F64)))
            x = 0.8 * y
        out[gamma] = (y[0] - target).abs().max().item()
    assert out[1.0] < 0.1 < out[0.0]


def test_float32_agent_runs():
    a = DeepSox(4, 4, teaching=True, batch_size=2, dtype="float32")
    y = drive(a, 15, 2, 4, 4)
    assert y.dtype == torch.float32 and torch.isfinite(y).all()
    assert a.controller.W_out.dtype == torch.float32


# ------------------------------------------------------------------ in the runner


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


RUN = ("controller=deep", "controller.hidden=[6]", "controller.model_hidden=4", "progress=false",
       "figure_every=0")


def test_controller_deep_builds_from_the_config():
    robot, agent, teacher = R.build(cfg("robot=fake_ring", *RUN, "controller.dtype=float32",
                                        "controller.hidden=[7,5]", "guidance.gamma=0.01"))
    inner = agent.agent
    assert isinstance(inner, DeepSox) and inner.dtype == torch.float32 and inner.teaching
    assert inner.controller.hidden == (7, 5) and inner.model.hidden == 4


@pytest.mark.parametrize(
    "overrides",
    [
        ("robot=fake_ring", "teacher=none"),
        ("robot=fake_ring", "teacher=cross_motor", "guidance.gamma=0.01"),
        ("robot=fake_wheeled", "teacher=pairwise", "guidance.gamma=0.01"),
        ("robot=fake_wheeled", "teacher=motor_signal", "guidance.gamma=0.01"),
        ("robot=fake_ring", "teacher=sensor", "guidance.gamma=0.01"),
        ("robot=fake_ring", "teacher=cross_sensor", "guidance.gamma=0.01"),
    ],
)
def test_every_teacher_runs_with_controller_deep(tmp_path, overrides):
    R.run(cfg(*overrides, *RUN, "duration=0.5"), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "completed" and m["steps"] == 50


def poisoning_build(step: int, value: float, param: str = "layers.0.weight"):
    """``R.build`` whose deep agent gets ``value`` written into one parameter at ``step``."""
    orig = R.build

    def build(c):
        robot, agent, teacher = orig(c)
        inner, calls = agent.agent, [0]
        learn = inner._learn

        def poisoned(*args):
            calls[0] += 1
            if calls[0] == step:
                p = dict(inner.controller.named_parameters())[param]
                p.data[0].view(-1)[0] = value
                inner.controller.W_out.data[0] += 0.1  # let the hidden layer reach the gain
            return learn(*args)

        inner._learn = poisoned
        return robot, agent, teacher

    return build


@pytest.mark.parametrize(
    ("value", "status"),
    [(float("nan"), "diverged: non-finite agent parameters"), (1e6, "diverged: max |C| = ")],
)
def test_a_nan_or_exploding_deep_parameter_stops_the_run_with_the_data_kept(
    tmp_path, monkeypatch, value, status
):
    monkeypatch.setattr(R, "build", poisoning_build(100, value))
    R.run(cfg("robot=fake_ring", *RUN, "duration=3", "checkpoint_every=0.5"), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"].startswith(status), m["status"]
    assert 100 < m["steps"] < 300
    ts = np.load(tmp_path / "timeseries.npz")
    assert ts["v"].size == m["steps"] and np.isfinite(ts["v"]).all()
    good = torch.load(tmp_path / "checkpoint_last_good.pt", weights_only=False)
    assert good["step"] <= m["steps"] and good["status"] == ["completed"]


def test_controller_deep_run_interrupted_and_resumed_is_bitwise(tmp_path, monkeypatch):
    args = ("robot=fake_ring", *RUN, "teacher=cross_motor", "guidance.gamma=0.01", "duration=2",
            "seed=2", "checkpoint_every=0.5")
    R.run(cfg(*args), tmp_path / "ref")

    class Interrupt(RunCallback):  # fault injection as a run callback: SIGINT after step 123
        def on_step(self, run: RunView) -> None:
            if run.step == 123:
                os.kill(os.getpid(), signal.SIGINT)

    R.run(cfg(*args), tmp_path / "run", callbacks=[Interrupt()])
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"].startswith("interrupted")
    R.run(cfg(*args, "resume=true"), tmp_path / "run")
    ref, run = (Path(tmp_path / d) for d in ("ref", "run"))
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (ref, run))
    volatile = {"wall_seconds", "realtime_factor"}
    assert {k: v for k, v in ma.items() if k not in volatile} == \
        {k: v for k, v in mb.items() if k not in volatile}
    ta, tb = np.load(ref / "timeseries.npz"), np.load(run / "timeseries.npz")
    for k in ta.files:
        assert ta[k].tobytes() == tb[k].tobytes(), k


def test_fast_jacobians_equal_jacrev():
    from gso_torch.autograd_rule import fast_loop_jacobian, motor_jacobian

    K, M, x, _ = perturbed_mlp(3, 5, 4)
    torch.testing.assert_close(fast_loop_jacobian(K, M, x), loop_jacobian(K, M, x).detach(),
                               atol=1e-13, rtol=0)
    y = K(x).detach()
    ref = torch.func.jacrev(lambda yb: M(yb, x).sum(0))(y).permute(1, 0, 2)
    torch.testing.assert_close(motor_jacobian(M, y, x), ref, atol=1e-13, rtol=0)
    V = VmapController(nn.Sequential(nn.Linear(5, 6), nn.Tanh(), nn.Linear(6, 4)), 5, 4, 3)
    torch.testing.assert_close(fast_loop_jacobian(V, M, x), loop_jacobian(V, M, x).detach(),
                               atol=1e-13, rtol=0)


def test_the_examples_of_docs_neural_md_run():
    import re

    text = (Path(__file__).resolve().parent.parent / "docs" / "neural.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for code in blocks:
        scope: dict = {"__name__": "__doc_example__"}
        exec(compile(code, "docs/neural.md", "exec"), scope)
        y = scope["custom"].step(torch.zeros(13, dtype=F64))
        assert y.shape == (13,)


# ------------------------------------------------------------------ the closed form of the MLPs

MLP_CASES = [
    dict(hidden=(6,)),
    dict(hidden=(6, 5), skip=False),
    dict(hidden=(3, 7), extended_model=False),
]


def _perturbed_agents(kw, B=2, n=5, m=4, kernel="auto"):
    """A closed-form and an autograd DeepSox in the same, perturbed, state after 30 steps."""
    gam = [0.3 * (b + 1) for b in range(B)]
    cf = DeepSox(n, m, teaching=True, gamma=gam, batch_size=B, kernel=kernel, **kw)
    ag = DeepSox(n, m, teaching=True, gamma=gam, batch_size=B, backend="autograd", **kw)
    assert cf._closed_form() and not ag._closed_form()
    drive(cf, 30, B, n, m, seed=4)
    g = torch.Generator().manual_seed(8)
    with torch.no_grad():
        for p in list(cf.controller.parameters()) + list(cf.model.parameters()):
            if p.requires_grad:
                p.add_(0.2 * torch.randn(p.shape, generator=g, dtype=F64))
    ag.load_state_dict(cf.state_dict())
    return cf, ag, g


@pytest.mark.parametrize("kernel", ["numpy", "torch"])
@pytest.mark.parametrize("kw", MLP_CASES)
def test_closed_form_step_of_the_mlps_is_the_autograd_step(kw, kernel):
    """One learning step (model, Eq. 8, damping, Eq. 9) from the same state: the closed form of
    gso_torch.deep_kernel equals the general autograd step to rounding, every parameter."""
    B, n, m = 2, 5, 4
    cf, ag, g = _perturbed_agents(kw, B, n, m, kernel)
    x = 0.5 * torch.randn(B, n, generator=g, dtype=F64)
    target = torch.rand(B, m, generator=g, dtype=F64) * 2 - 1
    for a in (cf, ag):
        a.set_motor_teaching(target)
        a.step(x)
    before = dict(_perturbed_agents(kw, B, n, m, kernel)[0].state_dict())
    sc, sa = cf.state_dict(), ag.state_dict()
    moved = 0
    for k, v in sa.items():
        if k in ("diag_tle", "diag_prediction_error"):
            torch.testing.assert_close(sc[k], v, atol=0, rtol=1e-10, msg=k)
        elif v.is_floating_point():
            torch.testing.assert_close(sc[k], v, atol=1e-12, rtol=0, msg=k)
            moved += int(not torch.equal(before[k], v))
    assert moved >= 8  # the step changed the parameters (and C, the gain)


@pytest.mark.parametrize("kw", MLP_CASES[:1])
def test_closed_form_deep_agent_follows_the_autograd_one_over_steps(kw):
    B, n, m = 2, 5, 4
    gam = [0.3, 0.6]
    cf = DeepSox(n, m, teaching=True, gamma=gam, batch_size=B, **kw)
    ag = DeepSox(n, m, teaching=True, gamma=gam, batch_size=B, backend="autograd", **kw)
    torch.testing.assert_close(drive(cf, 40, B, n, m), drive(ag, 40, B, n, m), atol=1e-10, rtol=0)
    torch.testing.assert_close(cf.C, ag.C, atol=1e-10, rtol=0)


def test_deep_backend_and_kernel_are_checked():
    with pytest.raises(ValueError, match="backend must be one of"):
        DeepSox(3, 3, backend="closed_form")
    with pytest.raises(ValueError, match="kernel must be one of"):
        DeepSox(3, 3, kernel="jax")
    assert not DeepSox(3, 3, controller=paper_factory)._closed_form()


# ------------------------------------------------------------------ torch's contract

DEEP_KINDS = ["closed_form", "autograd"]


def _deep(kind, dtype=F64):
    backend = "auto" if kind == "closed_form" else "autograd"
    return DeepSox(4, 3, teaching=True, gamma=0.2, batch_size=2, hidden=(6,), backend=backend,
                   dtype=dtype)


def _twin_ops():
    import copy
    import io
    import pickle

    def saved(a):
        buf = io.BytesIO()
        torch.save(a, buf)
        buf.seek(0)
        return torch.load(buf, weights_only=False)

    return {"deepcopy": copy.deepcopy, "pickle": lambda a: pickle.loads(pickle.dumps(a)),
            "torch.save": saved}


@pytest.mark.parametrize("op", ["deepcopy", "pickle", "torch.save"])
@pytest.mark.parametrize("kind", DEEP_KINDS)
def test_a_copied_deep_agent_learns_as_the_original(kind, op):
    """deepcopy, pickle and torch.save of the whole agent: the copy and the original each go on
    exactly as an untouched twin (the copy shares no memory with the original)."""
    a, twin = _deep(kind), _deep(kind)
    drive(a, 12, 2, 4, 3)
    drive(twin, 12, 2, 4, 3)
    b = _twin_ops()[op](a)
    ya, yb, yt = (drive(u, 25, 2, 4, 3, seed=5) for u in (a, b, twin))
    assert torch.equal(ya, yt) and torch.equal(yb, yt)
    for (k, u), (_, v) in zip(b.state_dict().items(), twin.state_dict().items(), strict=True):
        assert torch.equal(u, v), k


@pytest.mark.parametrize("kind", DEEP_KINDS)
def test_a_deep_agent_moved_to_float32_learns_as_one_made_in_float32(kind):
    """``.to(float32)`` after some steps: the agent goes on like a twin created in float32 from
    the same state (to float32's precision), its damping targets moved with it; and back."""
    a = _deep(kind)
    drive(a, 12, 2, 4, 3)
    twin = _deep(kind, torch.float32)
    twin.load_state_dict({k: v.float() if v.is_floating_point() else v
                          for k, v in a.state_dict().items()})
    a.to(torch.float32)
    assert a.dtype == torch.float32
    assert all(b.dtype == torch.float32 for b in a.buffers() if b.is_floating_point())
    assert all(t is None or t.dtype == torch.float32 for t in a._targets())  # C toward 1.2 I
    ya, yt = drive(a, 25, 2, 4, 3, seed=5), drive(twin, 25, 2, 4, 3, seed=5)
    assert ya.dtype == torch.float32
    torch.testing.assert_close(ya, yt, atol=1e-5, rtol=0)
    a.to(torch.float64)
    assert drive(a, 5, 2, 4, 3, seed=6).dtype == F64 and a.controller.h.dtype == F64


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
@pytest.mark.parametrize("kind", DEEP_KINDS)
def test_a_deep_agent_moved_to_cuda_learns_as_on_cpu(kind):
    a, twin = _deep(kind), _deep(kind)
    drive(a, 12, 2, 4, 3)
    drive(twin, 12, 2, 4, 3)
    a.to("cuda")
    assert all(b.is_cuda for b in a.buffers())
    ya = torch.stack([a.step(x.cuda()).cpu() for x in drive_inputs(25, 2, 4, 3, 5)])
    yt = torch.stack([twin.step(x) for x in drive_inputs(25, 2, 4, 3, 5)])
    torch.testing.assert_close(ya, yt, atol=1e-10, rtol=0)


def drive_inputs(steps, B, n, m, seed):
    g = torch.Generator().manual_seed(seed)
    return [0.5 * torch.randn(B, n, generator=g, dtype=F64) for _ in range(steps)]

