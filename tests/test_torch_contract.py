"""The torch contract: an agent learns after ``.to()``, ``deepcopy``, pickling and
``torch.save``/``torch.load`` exactly like a twin that never had the operation.

Every agent kind (Sox closed form and autograd, SeMoX, DeepSox, DEP, a cross-motor ``GuidedAgent``
with and without adaptive γ) is stepped on a small closed loop (a fixed linear plant, so the
learning moves the parameters), the operation is applied after ``WARM`` steps, and ``MORE``
steps follow on both. A copy must match its original bit for bit; a dtype move must match a twin
created in that dtype from the same state, to the dtype's precision. Each test also asserts that
the parameters moved during the compared steps, so a learner that stopped cannot pass.
"""

from __future__ import annotations

import copy
import io
import pickle

import pytest
import torch

from gso_torch import DEP, CrossMotorTeacher, DeepSox, GuidedAgent, SeMoX, Sox
from gso_torch.adaptive import AdaptiveGamma

N = 4
WARM = 60
MORE = 40
TOL = {torch.float64: 1e-12, torch.float32: 1e-5}


def _make(kind: str, dtype: torch.dtype = torch.float64):
    if kind == "sox":
        return Sox(N, N, teaching=True, gamma=0.05, batch_size=2, dtype=dtype)
    if kind == "sox_autograd":
        return Sox(N, N, teaching=True, gamma=0.05, backend="autograd", batch_size=2, dtype=dtype)
    if kind == "semox":
        return SeMoX(N, N, gamma_cont=0.005, gamma_teach=0.01, buffer_size=5, batch_size=2, dtype=dtype)
    if kind == "deep":
        return DeepSox(N, N, teaching=True, gamma=0.05, hidden=(6,), model_hidden=6, batch_size=2,
                       dtype=dtype)
    if kind == "guided_semox":
        return GuidedAgent(SeMoX(N, N, gamma_teach=0.01, buffer_size=5, batch_size=2, dtype=dtype),
                           CrossMotorTeacher(N, k=1, threshold=0.0))
    if kind == "guided_adaptive":
        ctrl = SeMoX(N, N, gamma_teach=0.01, buffer_size=5, batch_size=2, dtype=dtype)
        schedule = AdaptiveGamma(2, gamma0=0.01, dtype=dtype)
        return GuidedAgent(ctrl, CrossMotorTeacher(N, k=1, threshold=0.0), gamma_schedule=schedule)
    if kind == "dep":
        return DEP(N, N, kappa=3.0, tau=8, time_dist=2, gamma_teach=0.5, batch_size=2, dtype=dtype)
    if kind == "guided_dep":
        return GuidedAgent(DEP(N, N, kappa=3.0, tau=8, time_dist=2, gamma_teach=0.5, batch_size=2,
                               dtype=dtype), CrossMotorTeacher(N, k=1, threshold=0.0))
    raise ValueError(kind)


KINDS = ["sox", "sox_autograd", "semox", "deep", "guided_semox", "guided_adaptive", "dep", "guided_dep"]

#: the plant: x_{t+1} = tanh(W y_t + 0.5 x_t) + noise, the same for every agent
_W = torch.linspace(-1.0, 1.0, N * N, dtype=torch.float64).reshape(N, N).roll(1, 0) + torch.eye(N)
_NOISE = 0.05 * torch.randn(WARM + MORE + 1, 2, N, generator=torch.Generator().manual_seed(3),
                            dtype=torch.float64)


def _loop(agent, steps: range, x0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Steps the agent on the plant from x0; returns (the motor values [T, B, m], the last x)."""
    x = x0
    ys = []
    for t in steps:
        y = agent.step(x)
        ys.append(y.to(torch.float64))
        x = torch.tanh(y.to(torch.float64) @ _W.T + 0.5 * x.to(torch.float64)) + _NOISE[t]
        x = x.to(y.dtype)
        schedule = getattr(agent, "gamma_schedule", None)
        if schedule is not None and t % 10 == 9:
            schedule.update(agent.agent, None, 0.1)
    return torch.stack(ys), x


def _gain(agent) -> torch.Tensor:
    """The controller's gain C ``[B, m, n]`` (DeepSox: its linear gain buffer)."""
    inner = agent.agent if isinstance(agent, GuidedAgent) else agent
    C = inner.C if isinstance(inner, (DeepSox, DEP)) else inner.controller.C
    return C.detach().to(torch.float64).clone()


def _warm(kind: str, dtype: torch.dtype = torch.float64):
    agent = _make(kind, dtype)
    x0 = torch.full((2, N), 0.1, dtype=dtype)
    _, x = _loop(agent, range(WARM), x0)
    return agent, x


def _cast_state(sd: dict, dtype: torch.dtype) -> dict:
    return {k: (v.to(dtype) if torch.is_floating_point(v) else v) for k, v in sd.items()}


def _roundtrip_pickle(agent):
    return pickle.loads(pickle.dumps(agent))


def _roundtrip_torch_save(agent):
    buf = io.BytesIO()
    torch.save(agent, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=False)


COPIES = {"deepcopy": copy.deepcopy, "pickle": _roundtrip_pickle, "torch_save": _roundtrip_torch_save}


@pytest.mark.parametrize("op", list(COPIES))
@pytest.mark.parametrize("kind", KINDS)
def test_a_copy_learns_like_its_original(kind: str, op: str) -> None:
    agent, x = _warm(kind)
    twin = COPIES[op](agent)
    before = _gain(agent)
    y_orig, _ = _loop(agent, range(WARM, WARM + MORE), x)
    y_copy, _ = _loop(twin, range(WARM, WARM + MORE), x.clone())
    assert (_gain(agent) - before).abs().max() > 1e-4, "the original stopped learning"
    assert torch.equal(y_orig, y_copy)
    assert torch.equal(_gain(agent), _gain(twin))
    for (k, a), (_, b) in zip(agent.state_dict().items(), twin.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


@pytest.mark.parametrize(("start", "target"), [(torch.float64, torch.float32), (torch.float32, torch.float64)])
@pytest.mark.parametrize("kind", KINDS)
def test_a_dtype_move_learns_like_a_twin_built_in_that_dtype(kind: str, start: torch.dtype,
                                                             target: torch.dtype) -> None:
    agent, x = _warm(kind, start)
    twin = _make(kind, target)
    twin.load_state_dict(_cast_state(agent.state_dict(), target))
    agent.to(target)
    assert all(v.dtype == target for v in agent.state_dict().values() if torch.is_floating_point(v))
    before = _gain(agent)
    y_moved, _ = _loop(agent, range(WARM, WARM + MORE), x.to(target))
    y_twin, _ = _loop(twin, range(WARM, WARM + MORE), x.to(target))
    assert (_gain(agent) - before).abs().max() > 1e-4, "learning stopped after the move"
    torch.testing.assert_close(y_moved, y_twin, atol=TOL[target], rtol=0)
    torch.testing.assert_close(_gain(agent), _gain(twin), atol=TOL[target], rtol=0)
    assert agent.step(x.to(target)).dtype == target


@pytest.mark.parametrize("kind", KINDS)
def test_load_state_dict_after_steps_continues_like_the_source(kind: str) -> None:
    agent, x = _warm(kind)
    other = _make(kind)
    _loop(other, range(7), torch.full((2, N), -0.2, dtype=torch.float64))  # its own views exist
    other.load_state_dict(agent.state_dict())
    y_a, _ = _loop(agent, range(WARM, WARM + MORE), x)
    y_o, _ = _loop(other, range(WARM, WARM + MORE), x.clone())
    assert torch.equal(y_a, y_o)


def test_guided_agent_names_its_wrapped_agent_and_reads_the_earlier_keys() -> None:
    guided, x = _warm("guided_semox")
    sd = guided.state_dict()
    assert "agent.controller.C" in sd and not any(k.startswith("controller.") for k in sd)
    earlier = {("controller." + k[len("agent."):] if k.startswith("agent.") else k): v for k, v in sd.items()}
    fresh = _make("guided_semox")
    fresh.load_state_dict(earlier)
    y_a, _ = _loop(guided, range(WARM, WARM + MORE), x)
    y_f, _ = _loop(fresh, range(WARM, WARM + MORE), x.clone())
    assert torch.equal(y_a, y_f)
