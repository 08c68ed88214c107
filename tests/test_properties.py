"""Property-based tests (hypothesis): any finite sensor stream gives finite motors in [−1, 1]."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gso_torch import CrossMotorCoupling, SeMoX, Sox

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def streams(draw):
    n = draw(st.integers(1, 7))
    m = draw(st.integers(1, 7))
    B = draw(st.integers(1, 3))
    T = draw(st.integers(1, 70))
    scale = draw(st.sampled_from([1e-6, 1.0, 10.0, 1e6]))
    seed = draw(st.integers(0, 2**31 - 1))
    xs = np.random.default_rng(seed).uniform(-1, 1, (T, B, n)) * scale
    spikes = draw(st.lists(st.tuples(st.integers(0, T - 1), st.integers(0, B - 1), st.integers(0, n - 1), finite),
                           max_size=5))
    for t, b, i, v in spikes:
        xs[t, b, i] = v
    return n, m, B, xs


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(streams(), st.sampled_from(["sox", "semox", "cmc"]), st.floats(0, 0.1))
def test_outputs_finite_and_bounded(stream, kind, gamma):
    n, m, B, xs = stream
    if kind == "sox":
        agent = Sox(n, m, teaching=True, gamma=gamma, batch_size=B)
    elif kind == "semox":
        agent = SeMoX(n, m, gamma_teach=gamma, gamma_cont=0.005, batch_size=B, buffer_size=5)
    else:
        agent = CrossMotorCoupling(SeMoX(n, m, gamma_teach=gamma, batch_size=B, buffer_size=5))
    for x in xs:
        y = agent.step(torch.tensor(x))
        assert y.shape == (B, m)
        assert torch.isfinite(y).all() and y.abs().max() <= 1.0
        if kind == "sox":
            agent.set_motor_teaching(y.roll(1, -1))
    for p in agent.parameters():
        assert torch.isfinite(p).all()


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5),
       st.sampled_from([float("nan"), float("inf"), -float("inf")]), st.integers(0, 4))
def test_nonfinite_sensor_raises_or_holds(n, m, bad, where):
    x = torch.zeros(n, dtype=torch.float64)
    x[where % n] = bad
    with pytest.raises(ValueError, match="NaN or Inf"):
        SeMoX(n, m).step(x)
    agent = Sox(n, m, nonfinite="hold")
    y = agent.step(x)
    assert torch.isfinite(y).all() and int(agent.nonfinite_count.sum()) == 1


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.sampled_from([1, 2]),
       st.lists(st.integers(1, 6), min_size=1, max_size=3), st.integers(0, 2**31 - 1))
def test_valid_shapes_step_and_wrong_shapes_raise(n, m, B, shape, seed):
    """[B, n] gives [B, m] motors (and, for one robot, [n] gives the same motors as [m]); any
    other shape is refused with a message that names the shapes allowed and the shape given."""
    xs = torch.as_tensor(np.random.default_rng(seed).uniform(-1, 1, (3, B, n)))
    agent, unbatched = SeMoX(n, m, batch_size=B), SeMoX(n, m, batch_size=B)
    for x in xs:
        y = agent.step(x)
        assert y.shape == (B, m) and torch.isfinite(y).all() and y.abs().max() <= 1.0
        if B == 1:
            y1 = unbatched.step(x[0])
            assert y1.shape == (m,) and torch.equal(y1, y[0])
    if shape == [B, n] or (B == 1 and shape == [n]):
        return  # valid: stepped above
    if shape[-1] == n and len(shape) <= 2:
        given = shape[0] if len(shape) == 2 else 1
        want = f"x has batch size {given} but the agent was built for {B} robots"
    else:
        want = f"x must have shape [{n}] or [B, {n}], got {shape}"
    with pytest.raises(ValueError, match="^" + re.escape(want)):
        agent.step(torch.zeros(shape, dtype=torch.float64))
