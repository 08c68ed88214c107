"""Presets: batching, save/restore, the MLP model, bad input, numerical safety."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from gso_torch import CrossMotorCoupling, DeepSox, GuidedAgent, MLPForwardModel, SeMoX, Sox
from gso_torch.teachers import CrossMotorTeacher


def closed_loop(agent, n, steps, B=None, seed=0, teach_roll=False):
    """A simple closed-loop world: x' = 0.8 y + 0.1 x + noise, per robot."""
    rng = np.random.default_rng(seed)
    shape = (n,) if B is None else (B, n)
    x, ys = np.zeros(shape), []
    for _ in range(steps):
        y = agent.step(torch.tensor(x)).numpy()
        if teach_roll:
            agent.set_motor_teaching(torch.tensor(np.roll(y, -1, axis=-1)))
        ys.append(y)
        x = 0.8 * y + 0.1 * x + 0.05 * rng.uniform(-1, 1, shape)
    return np.array(ys)


def make_agents(kind, B=None, gammas=None, kernel="auto"):
    g = 0.003 if gammas is None else gammas
    if kind == "sox":
        return Sox(6, 6, teaching=True, gamma=g, batch_size=B, kernel=kernel)
    if kind == "semox":
        return SeMoX(6, 6, c_init=0.8, gamma_cont=0.005, gamma_teach=g, batch_size=B, kernel=kernel)
    s = SeMoX(6, 6, c_init=0.8, gamma_cont=0.005, gamma_teach=g, batch_size=B, kernel=kernel)
    return GuidedAgent(s, CrossMotorTeacher(6, k=1, threshold=0.2))


@pytest.mark.parametrize("kernel", ["numpy", "torch"])
@pytest.mark.parametrize("kind", ["sox", "semox", "cmc"])
def test_batched_equals_looped_bitwise(kind, kernel):
    B, n, steps = 4, 6, 200
    gammas = [0.0, 0.001, 0.003, 0.01]
    rng = np.random.default_rng(1)
    xs = rng.uniform(-0.9, 0.9, (steps, B, n))
    batched = make_agents(kind, B=B, gammas=gammas, kernel=kernel)
    yb = np.array([batched.step(torch.tensor(x)).numpy() for x in xs])
    for b in range(B):
        single = make_agents(kind, gammas=gammas[b], kernel=kernel)
        ys = np.array([single.step(torch.tensor(x[b])).numpy() for x in xs])
        np.testing.assert_array_equal(yb[:, b], ys)


@pytest.mark.parametrize("kind", ["sox", "semox"])
def test_numpy_and_torch_kernels_agree(kind):
    ys = []
    for kernel in ("numpy", "torch"):
        a = make_agents(kind, kernel=kernel)
        ys.append(closed_loop(a, 6, 300, seed=4))
    np.testing.assert_allclose(ys[0], ys[1], atol=1e-10)


def test_lazy_batch_from_first_call():
    agent = Sox(3, 2)
    y = agent.step(torch.zeros(5, 3, dtype=torch.float64))
    assert y.shape == (5, 2) and agent.controller.C.shape == (5, 2, 3)
    with pytest.raises(ValueError, match="batch size"):
        agent.step(torch.zeros(4, 3, dtype=torch.float64))
    assert Sox(3, 2).step(torch.zeros(3, dtype=torch.float64)).shape == (2,)


@pytest.mark.parametrize("kind", ["sox", "semox", "cmc"])
def test_save_restore_continues_exactly(kind):
    a = make_agents(kind)
    closed_loop(a, 6, 120)
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    x = torch.tensor(np.linspace(-0.5, 0.5, 6))
    cont_a = [a.step(x * (i % 3)).numpy() for i in range(80)]
    b = make_agents(kind)
    buf.seek(0)
    b.load_state_dict(torch.load(buf))
    cont_b = [b.step(x * (i % 3)).numpy() for i in range(80)]
    np.testing.assert_array_equal(np.array(cont_a), np.array(cont_b))


def test_mlp_model_end_to_end_and_state_dict():
    agent = Sox(5, 5, teaching=True, gamma=0.01,
                model=lambda n, m, batch_size, dtype, device: MLPForwardModel(n, m, batch_size, hidden=16, dtype=dtype, device=device))
    assert agent.backend == "autograd"
    ys = closed_loop(agent, 5, 150, teach_roll=True)
    assert np.isfinite(ys).all() and np.abs(ys).max() <= 1
    w0 = agent.model.outer.weight.detach().clone()
    assert w0.abs().sum() > 0  # the network's output layer has learned
    b = Sox(5, 5, teaching=True, gamma=0.01,
            model=MLPForwardModel(5, 5, 1, hidden=16))
    b.load_state_dict(agent.state_dict())
    x = torch.full((5,), 0.1, dtype=torch.float64)
    np.testing.assert_array_equal(agent.step(x).numpy(), b.step(x).numpy())


def test_mlp_model_starts_as_linear_model():
    lin = Sox(4, 4)
    mlp = Sox(4, 4, model=MLPForwardModel(4, 4, 1))
    ys_lin = closed_loop(lin, 4, 30)
    ys_mlp = closed_loop(mlp, 4, 30)
    np.testing.assert_allclose(ys_lin[:11], ys_mlp[:11], atol=1e-12)  # before learning changes the net


def test_bad_input_raises_value_error_naming_argument():
    with pytest.raises(ValueError, match="n_sensors"):
        Sox(0, 2)
    with pytest.raises(ValueError, match="n_motors"):
        SeMoX(2, 0)
    with pytest.raises(ValueError, match="gamma"):
        Sox(2, 2, gamma=-0.1)
    with pytest.raises(ValueError, match="eps_c"):
        SeMoX(2, 2, eps_c=-1.0)
    with pytest.raises(ValueError, match="gamma_teach"):
        SeMoX(2, 2, gamma_teach=float("nan"))
    with pytest.raises(ValueError, match="damping"):
        Sox(2, 2, damping=-1.0)
    a = Sox(3, 2)
    with pytest.raises(ValueError, match="x must have shape"):
        a.step(torch.zeros(4, dtype=torch.float64))
    with pytest.raises(ValueError, match="x contains NaN"):
        a.step(torch.tensor([0.0, float("nan"), 0.0], dtype=torch.float64))
    with pytest.raises(ValueError, match="x contains NaN"):
        a.step(torch.tensor([0.0, float("inf"), 0.0], dtype=torch.float64))
    with pytest.raises(ValueError, match="target must have shape"):
        a.set_motor_teaching(torch.zeros(3, dtype=torch.float64))
    with pytest.raises(ValueError, match="nonfinite"):
        Sox(2, 2, nonfinite="ignore")
    with pytest.raises(ValueError, match="threshold"):
        CrossMotorCoupling(SeMoX(3, 3), threshold=-0.1)


NAN = float("nan")


@pytest.mark.parametrize(
    ("build", "name", "allowed"),
    [
        (lambda: Sox(2, 2, init_feedback=NAN), "init_feedback", "a finite number >= 0"),
        (lambda: Sox(2, 2, init_feedback=-1.0), "init_feedback", "a finite number >= 0"),
        (lambda: Sox(2, 2, teaching="yes"), "teaching", "true or false"),
        (lambda: Sox(2, 2, extended_model=None), "extended_model", "true or false"),
        (lambda: Sox(2, 2, causeaware=NAN), "causeaware", "a finite number >= 0"),
        (lambda: Sox(2, 2, eps_a=[0.1, NAN]), "eps_a", "a finite number >= 0"),
        (lambda: Sox(2, 2, backend="jax"), "backend", "one of ('closed_form', 'autograd')"),
        (lambda: Sox(2, 2, kernel="cuda"), "kernel", "one of ('auto', 'numpy', 'torch')"),
        (lambda: SeMoX(2, 2, c_init=NAN), "c_init", "a finite number >= 0"),
        (lambda: SeMoX(2, 2, c_init=-0.5), "c_init", "a finite number >= 0"),
        (lambda: SeMoX(2, 2, root_error=7), "root_error", "one of (0, 1, 2, 3)"),
        (lambda: SeMoX(2, 2, gamma_cont=-1.0), "gamma_cont", "a finite number >= 0"),
        (lambda: SeMoX(2, 2, buffer_size=-1), "buffer_size", "an integer >= 0"),
        (lambda: DeepSox(2, 2, init_feedback=NAN), "init_feedback", "a finite number >= 0"),
        (lambda: DeepSox(2, 2, hidden=[]), "hidden", "a non-empty list of layer widths"),
        (lambda: DeepSox(2, 2, hidden=[32, 0]), "hidden", "a non-empty list of layer widths"),
        (lambda: DeepSox(2, 2, seed=-1), "seed", "an integer >= 0"),
        (lambda: DeepSox(2, 2, skip="no"), "skip", "true or false"),
        (lambda: DeepSox(2, 2, model_hidden=0), "model_hidden", "an integer >= 1"),
        (lambda: DeepSox(2, 2, backend="closed_form"), "backend", "one of ('auto', 'autograd')"),
    ],
)
def test_agents_refuse_every_bad_argument(build, name, allowed):
    """Each agent's constructor checks its arguments (gso_torch._checks): NAME must be ALLOWED,
    got VALUE; sims.runner.config relies on it instead of a copy."""
    from gso_torch._checks import ArgumentError

    with pytest.raises(ArgumentError) as e:
        build()
    assert e.value.name == name and e.value.allowed.startswith(allowed), e.value
    assert str(e.value).startswith(f"{name} must ") and ", got " in str(e.value)


def test_nonfinite_hold_policy_holds_and_counts():
    a = SeMoX(3, 3, nonfinite="hold")
    x = torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64)
    a.step(x)
    a.step(torch.tensor([float("nan"), 0.5, float("inf")], dtype=torch.float64))
    np.testing.assert_array_equal(a.last_sensor_values().numpy(), [0.1, 0.5, 0.3])
    assert a.nonfinite_count.tolist() == [2]


@pytest.mark.parametrize("kind", ["sox", "semox"])
def test_singular_loop_never_gives_nan(kind):
    agent = Sox(4, 4, teaching=True, gamma=0.01) if kind == "sox" else SeMoX(4, 4, gamma_teach=0.01)
    with torch.no_grad():
        agent.controller.C.zero_()   # L = A G' C + S is singular without S; R = C A is zero
        agent.model.A.zero_()
    ys = closed_loop(agent, 4, 120, teach_roll=True)
    assert np.isfinite(ys).all()
    for p in agent.parameters():
        assert torch.isfinite(p).all()


def test_diagnostics_and_last_motor_values():
    a = SeMoX(4, 4)
    ys = closed_loop(a, 4, 80)
    d = a.diagnostics()
    assert set(d) == {"tle", "prediction_error", "norm_C", "norm_A"}
    assert all(v.shape == (1,) and torch.isfinite(v).all() for v in d.values())
    np.testing.assert_array_equal(a.last_motor_values().numpy(), ys[-1])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
def test_runs_on_cuda():
    a = SeMoX(4, 4, device="cuda")
    y = a.step(torch.zeros(4, dtype=torch.float64, device="cuda"))
    assert y.device.type == "cuda"


def test_agents_satisfy_agent_like():
    from gso_torch.protocols import AgentLike

    agents = [Sox(3, 2), SeMoX(3, 3), GuidedAgent(SeMoX(3, 3), CrossMotorTeacher(3, k=1)),
              CrossMotorCoupling(SeMoX(3, 3))]
    for agent in agents:
        assert isinstance(agent, AgentLike), type(agent).__name__
        y = agent.step(torch.zeros(1, agent.n_sensors, dtype=torch.float64))
        assert y.shape == (1, agent.n_motors) and agent.batch_size == 1
    assert not isinstance(torch.nn.Linear(2, 2), AgentLike)
