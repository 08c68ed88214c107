"""The presets against the authors' reference implementation (docs/algorithm.md section 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from gso_torch import CrossMotorCoupling, SeMoX, Sox
from tests._reference import LCG, load_reference

TOL = 1e-9


def make(name: str, kernel: str = "auto"):
    if name in ("sox_open", "sox_closed"):
        return Sox(4, 4, teaching=False, gamma=0.01, init_feedback=1.0, dtype=torch.float64, kernel=kernel)
    if name == "soxteach_closed":
        return Sox(4, 4, teaching=True, gamma=0.01, init_feedback=1.0, dtype=torch.float64, kernel=kernel)
    if name == "semox_closed":
        return SeMoX(4, 4, c_init=1.1, gamma_teach=0.0, gamma_cont=0.005, dtype=torch.float64, kernel=kernel)
    if name == "semoxcmc_closed":
        s = SeMoX(4, 4, c_init=1.1, gamma_teach=0.01, gamma_cont=0.005, dtype=torch.float64, kernel=kernel)
        return CrossMotorCoupling(s, perm=[(i + 1 + 4 // 2) % 4 for i in range(4)], threshold=0.4)
    raise KeyError(name)


NAMES = ["sox_open", "sox_closed", "soxteach_closed", "semox_closed", "semoxcmc_closed"]


@pytest.mark.parametrize("kernel", ["numpy", "torch"])
@pytest.mark.parametrize("name", NAMES)
def test_preset_reproduces_reference_trajectory(name, kernel):
    X, Y, mats = load_reference(name)
    agent = make(name, kernel)
    for t in range(len(X)):
        y = agent.step(torch.tensor(X[t]))
        if name == "soxteach_closed":
            agent.set_motor_teaching(torch.roll(y, -1))
        np.testing.assert_allclose(y.numpy(), Y[t], rtol=0, atol=TOL, err_msg=f"step {t}")
    ctrl = agent.agent if isinstance(agent, CrossMotorCoupling) else agent
    # final matrices are printed with 11 significant digits
    np.testing.assert_allclose(ctrl.controller.C[0].detach().numpy(), mats["C"], atol=1e-9)
    h = mats.get("h", mats.get("H"))
    np.testing.assert_allclose(ctrl.controller.h[0].detach().numpy(), h[:, 0], atol=1e-9)
    if "A" in mats:
        np.testing.assert_allclose(ctrl.model.A[0].detach().numpy(), mats["A"], atol=1e-9)


def _stream(kind: str, n: int, agent, steps: int):
    """Regenerate an input stream of the README (open or closed loop) while driving the agent."""
    lcg, xs, ys = LCG(), [], []
    x_prev, y_prev = np.zeros(n), np.zeros(n)
    for t in range(steps):
        if kind == "open":
            x = np.array([0.8 * math.sin(0.07 * t + 2 * math.pi * i / n) + 0.05 * lcg() for i in range(n)])
        else:
            x = np.array([0.8 * y_prev[i] + 0.1 * x_prev[i] + 0.05 * y_prev[(i + 1) % n] + 0.05 * lcg()
                          for i in range(n)])
        y = agent.step(torch.tensor(x)).numpy()
        xs.append(x)
        ys.append(y)
        x_prev, y_prev = x, y
    return np.array(xs), np.array(ys)


@pytest.mark.parametrize("kind", ["open", "closed"])
def test_regenerated_stream_matches_recorded_input(kind):
    """Our LCG stream generator gives the recorded sensor values: the streams are understood."""
    X, Y, _ = load_reference(f"sox_{kind}")
    xs, ys = _stream(kind, 4, make(f"sox_{kind}"), 300)
    np.testing.assert_allclose(xs, X[:300], atol=1e-11)
    np.testing.assert_allclose(ys, Y[:300], atol=TOL)


@pytest.mark.parametrize("preset", ["sox", "semox"])
def test_other_streams_n13_autograd_vs_closed_form_and_float32(preset):
    """At n = m = 13 on the closed-loop stream: independent code paths agree."""
    if preset == "sox":
        a = Sox(13, 13, teaching=True, gamma=0.01)
        b = Sox(13, 13, teaching=True, gamma=0.01, backend="autograd")
    else:
        a = SeMoX(13, 13, c_init=1.0, gamma_cont=0.005, gamma_teach=0.01)
        b = None
    xs, ys = _stream("closed", 13, a, 400)
    if b is not None:
        yb = np.array([b.step(torch.tensor(x)).numpy() for x in xs])
        np.testing.assert_allclose(yb, ys, atol=1e-10)
    c32 = (Sox(13, 13, teaching=True, gamma=0.01, dtype=torch.float32) if preset == "sox"
           else SeMoX(13, 13, c_init=1.0, gamma_cont=0.005, gamma_teach=0.01, dtype=torch.float32))
    y32 = np.array([c32.step(torch.tensor(x, dtype=torch.float32)).numpy() for x in xs[:200]])
    assert y32.dtype == np.float32
    np.testing.assert_allclose(y32, ys[:200], atol=2e-3)


def test_semox_fused_kernel_equals_losses_plus_guidance_optimizer():
    """One SeMoX learning step = the closed-form direction of ``motor_time_loop_error`` plus
    ``guided_step`` with the motor-space metric (Eq. 9), the reference composition."""
    from gso_torch.kernels import motor_tle_descent_closed_form
    from gso_torch.linalg import clip, outer
    from gso_torch.optim import guided_step, motor_space_metric

    a = SeMoX(5, 5, c_init=0.9, gamma_teach=0.01, gamma_cont=0.005, batch_size=2, buffer_size=3)
    rng = np.random.default_rng(3)
    for _ in range(4):
        a.step(torch.tensor(rng.uniform(-0.5, 0.5, (2, 5))))
    a.set_motor_teaching(torch.tensor(rng.uniform(-0.9, 0.9, (2, 5))))
    K, M = a.controller, a.model
    C, H, A, B = (t.detach().clone() for t in (K.C, K.h, M.A, M.b))
    x, y_prev, target = a.x_prev.clone(), a.y_prev.clone(), a.teach_target.clone()
    x_now = torch.tensor(rng.uniform(-0.5, 0.5, (2, 5)))
    y_now = a.step(x_now)
    # the same step, composed from the library's pieces
    xi = x_now - (A @ y_prev.unsqueeze(-1)).squeeze(-1) - B
    cf = motor_tle_descent_closed_form(C, H, A, x, xi, reg_eye=1e-3 * torch.eye(5, dtype=torch.float64))
    f = 0.1 / torch.sqrt((cf["v"] ** 2).sum(-1) + 1e-6)
    P = motor_space_metric(cf["gp"].unsqueeze(-1) * cf["R"])
    delta = 0.005 * (y_prev - y_now) * cf["gp"] + 0.01 * (target - y_prev) * cf["gp"]
    params = [C.clone(), H.clone()]
    guided_step(params, [-2 * cf["dC"], -2 * cf["dh"]], [-2 * outer(delta, x), -2 * delta],
                lr=0.1, gamma=1.0, clips=[0.01, 0.1], metric=P, scale=f, joint_clip=True)
    torch.testing.assert_close(K.C.detach(), params[0], atol=1e-14, rtol=0)
    torch.testing.assert_close(K.h.detach(), params[1], atol=1e-14, rtol=0)
    fA = 0.1 / torch.sqrt((xi * xi).sum(-1) + 1e-6)
    A_expected = A + clip(0.1 * fA[:, None, None] * outer(xi, y_prev), 0.01)
    torch.testing.assert_close(M.A.detach(), A_expected, atol=1e-14, rtol=0)
