"""Autograd gradients of every loss against the closed forms of docs/algorithm.md, in float64."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gso_torch import Controller, LinearForwardModel, MLPForwardModel
from gso_torch.kernels import (
    NUMPY,
    linear_loop_jacobian,
    motor_tle_descent_closed_form,
    tle_descent_closed_form,
)
from gso_torch.linalg import mv, outer
from gso_torch.losses import (
    loop_jacobian,
    motor_teaching_error,
    motor_time_loop_error,
    prediction_error,
    sensor_target_to_motor,
    sensor_teaching_error,
    time_loop_error,
)


def random_modules(B, n, m, seed=0, extended=True):
    g = torch.Generator().manual_seed(seed)
    w = 0.3 * (4 / max(n, m)) ** 0.5  # keep the conditioning of L alike for every size
    K = Controller(n, m, B)
    M = LinearForwardModel(n, m, B, extended=extended)
    with torch.no_grad():
        K.C.copy_(torch.eye(m, n) + w * torch.randn(B, m, n, generator=g, dtype=torch.float64))
        K.h.copy_(0.2 * torch.randn(B, m, generator=g, dtype=torch.float64))
        M.A.copy_(torch.eye(n, m) + w * torch.randn(B, n, m, generator=g, dtype=torch.float64))
        if extended:
            M.S.copy_(0.1 * torch.randn(B, n, n, generator=g, dtype=torch.float64))
        M.b.copy_(0.1 * torch.randn(B, n, generator=g, dtype=torch.float64))
    x = 0.5 * torch.randn(B, n, generator=g, dtype=torch.float64)
    xi = 0.1 * torch.randn(B, n, generator=g, dtype=torch.float64)
    return K, M, x, xi


SHAPES = [(1, 4, 4), (5, 4, 4), (3, 13, 13), (4, 6, 3), (2, 3, 5)]


@pytest.mark.parametrize("B,n,m", SHAPES)
def test_loop_jacobian_autograd_equals_AGC_plus_S(B, n, m):
    K, M, x, _ = random_modules(B, n, m)
    L = loop_jacobian(K, M, x)
    y = K(x).detach()
    expected = linear_loop_jacobian(K.C.detach(), M.A.detach(), M.S.detach(), y)
    torch.testing.assert_close(L.detach(), expected, atol=1e-13, rtol=0)


@pytest.mark.parametrize("B,n,m", SHAPES)
def test_time_loop_error_gradient_equals_closed_form(B, n, m):
    K, M, x, xi = random_modules(B, n, m)
    E = time_loop_error(K, M, x, xi)
    gC, gh = torch.autograd.grad(E.sum(), [K.C, K.h])
    cf = tle_descent_closed_form(K.C.detach(), K.h.detach(), M.A.detach(), M.S.detach(), x, xi)
    torch.testing.assert_close(-0.5 * gC, cf["dC"], atol=1e-12, rtol=0)
    torch.testing.assert_close(-0.5 * gh, cf["dh"], atol=1e-12, rtol=0)
    # E = ||L^-1 xi||^2 = xi^T (L L^T)^-1 xi for square invertible L
    L = cf["L"]
    quad = (xi.unsqueeze(-2) @ torch.linalg.solve(L @ L.transpose(-1, -2), xi.unsqueeze(-1))).reshape(B)
    torch.testing.assert_close(E.detach(), quad, atol=1e-12, rtol=1e-10)


@pytest.mark.parametrize("B,n,m", [(1, 4, 4), (5, 4, 4), (3, 13, 13)])
def test_motor_time_loop_error_gradient_equals_semox_direction(B, n, m):
    K, M, x, xi = random_modules(B, n, m, extended=False)
    E = motor_time_loop_error(K, M, x, xi)
    gC, gh = torch.autograd.grad(E.sum(), [K.C, K.h])
    cf = motor_tle_descent_closed_form(K.C.detach(), K.h.detach(), M.A.detach(), x, xi, clipped=False)
    torch.testing.assert_close(-0.5 * gC, cf["dC"], atol=1e-12, rtol=1e-10)
    torch.testing.assert_close(-0.5 * gh, cf["dh"], atol=1e-12, rtol=1e-10)


def test_motor_tle_reference_direction_tends_to_exact_gradient_as_regulariser_vanishes():
    K, M, x, xi = random_modules(2, 4, 4, extended=False)
    xi = 0.05 * xi  # small errors: the clips are inactive, only the regulariser differs
    args = (K.C.detach(), K.h.detach(), M.A.detach(), x, xi)
    exact = motor_tle_descent_closed_form(*args, clipped=False)["dC"]
    eye = torch.eye(4, dtype=torch.float64)
    rel = [
        ((motor_tle_descent_closed_form(*args, reg_eye=r * eye)["dC"] - exact).norm() / exact.norm()).item()
        for r in (1e-3, 1e-5, 1e-7)
    ]
    assert rel[0] > rel[1] > rel[2] and rel[2] < 1e-4


@pytest.mark.parametrize("B,n,m", SHAPES)
def test_motor_teaching_error_gradient_is_delta_x(B, n, m):
    K, _, x, _ = random_modules(B, n, m)
    target = 0.9 * torch.rand(B, m, dtype=torch.float64) * 2 - 0.9
    E = motor_teaching_error(K, x, target)
    gC, gh = torch.autograd.grad(E.sum(), [K.C, K.h])
    y = K(x).detach()
    delta = (target - y) * (1 - y * y)
    torch.testing.assert_close(-0.5 * gC, outer(delta, x), atol=1e-13, rtol=0)
    torch.testing.assert_close(-0.5 * gh, delta, atol=1e-13, rtol=0)


@pytest.mark.parametrize("B,n,m", [(1, 4, 4), (3, 6, 3)])
def test_prediction_error_gradient_is_xi_y(B, n, m):
    K, M, x, _ = random_modules(B, n, m)
    y = K(x).detach()
    x_next = torch.randn(B, n, dtype=torch.float64)
    E = prediction_error(M, y, x, x_next)
    gA, gS, gb = torch.autograd.grad(E.sum(), [M.A, M.S, M.b])
    xi = (x_next - M(y, x)).detach()
    torch.testing.assert_close(-0.5 * gA, outer(xi, y), atol=1e-13, rtol=0)
    torch.testing.assert_close(-0.5 * gS, outer(xi, x), atol=1e-13, rtol=0)
    torch.testing.assert_close(-0.5 * gb, xi, atol=1e-13, rtol=0)


def test_sensor_teaching_error_is_motor_teaching_of_mapped_target():
    K, M, x, _ = random_modules(2, 4, 4)
    xg = M.b.detach() + 0.05 * torch.randn(2, 4, dtype=torch.float64)
    yg = sensor_target_to_motor(M.A.detach(), M.b.detach(), xg)
    torch.testing.assert_close(mv(M.A.detach(), yg) + M.b.detach(), xg, atol=1e-12, rtol=0)  # |yg|<0.95 here
    torch.testing.assert_close(sensor_teaching_error(K, M, x, xg), motor_teaching_error(K, x, yg))


def test_mlp_loop_jacobian_matches_finite_differences_and_tle_is_differentiable():
    B, n, m = 2, 5, 3
    K = Controller(n, m, B)
    M = MLPForwardModel(n, m, B, hidden=8)
    with torch.no_grad():
        M.outer.weight.normal_(0, 0.3, generator=torch.Generator().manual_seed(1))
    x = 0.3 * torch.randn(B, n, dtype=torch.float64)
    L = loop_jacobian(K, M, x).detach()
    h = 1e-6
    fd = torch.zeros(B, n, n, dtype=torch.float64)
    with torch.no_grad():
        for j in range(n):
            e = torch.zeros(n, dtype=torch.float64)
            e[j] = h
            fd[:, :, j] = (M(K(x + e), x + e) - M(K(x - e), x - e)) / (2 * h)
    torch.testing.assert_close(L, fd, atol=1e-8, rtol=0)
    xi = 0.1 * torch.randn(B, n, dtype=torch.float64)
    E = time_loop_error(K, M, x, xi)
    gC, gh = torch.autograd.grad(E.sum(), [K.C, K.h])
    assert torch.isfinite(gC).all() and gC.abs().sum() > 0
    # the TLE's gradient through the autograd Jacobian against central differences in C
    h = 1e-6
    for (b, i, j) in [(0, 0, 0), (1, 2, 4), (0, 1, 3)]:
        with torch.no_grad():
            K.C[b, i, j] += h
            ep = time_loop_error(K, M, x, xi)[b].item()
            K.C[b, i, j] -= 2 * h
            em = time_loop_error(K, M, x, xi)[b].item()
            K.C[b, i, j] += h
        assert abs((ep - em) / (2 * h) - gC[b, i, j].item()) < 1e-6 * max(1.0, abs(gC[b, i, j].item()))


@pytest.mark.parametrize("B,n,m", [(3, 4, 4), (2, 6, 3), (2, 3, 5)])
def test_closed_forms_equal_in_numpy_and_torch(B, n, m):
    K, M, x, xi = random_modules(B, n, m)
    C, h, A, S = (t.detach() for t in (K.C, K.h, M.A, M.S))
    reg = 1e-3 * torch.eye(m, dtype=torch.float64)
    pairs = [
        (tle_descent_closed_form(C, h, A, S, x, xi),
         tle_descent_closed_form(C.numpy(), h.numpy(), A.numpy(), S.numpy(), x.numpy(), xi.numpy(), ops=NUMPY)),
        (motor_tle_descent_closed_form(C, h, A, x, xi, reg_eye=reg),
         motor_tle_descent_closed_form(C.numpy(), h.numpy(), A.numpy(), x.numpy(), xi.numpy(),
                                       reg_eye=reg.numpy(), ops=NUMPY)),
    ]
    for t_out, n_out in pairs:
        assert set(t_out) == set(n_out)
        for k in t_out:
            np.testing.assert_allclose(n_out[k], t_out[k].numpy(), atol=1e-12, rtol=1e-12, err_msg=k)


def test_sox_step_equals_autograd_losses_with_guided_step():
    """One Sox learning step with a teaching target (the closed forms of ``sox_step``) equals
    the step composed from autograd: ``time_loop_error`` and ``motor_teaching_error``
    differentiated, the model step, and ``guided_step`` with the sensor-space metric (Eq. 9)."""
    from gso_torch import Sox
    from gso_torch.kernels import sox_model_step
    from gso_torch.linalg import pinv
    from gso_torch.optim import guided_step, sensor_space_metric

    B, n = 2, 5
    a = Sox(n, n, teaching=True, gamma=0.05, batch_size=B, kernel="numpy")
    rng = np.random.default_rng(7)
    for _ in range(12):
        a.step(torch.tensor(rng.uniform(-0.5, 0.5, (B, n))))
    a.set_motor_teaching(torch.tensor(rng.uniform(-0.9, 0.9, (B, n))))
    K = Controller(n, n, B)
    M = LinearForwardModel(n, n, B)
    with torch.no_grad():
        for dst, src in ((K.C, a.controller.C), (K.h, a.controller.h), (M.A, a.model.A),
                         (M.S, a.model.S), (M.b, a.model.b)):
            dst.copy_(src)
    x, y_s, target = a.x_prev.clone(), a.y_prev.clone(), a.teach_target.clone()
    x_next = torch.tensor(rng.uniform(-0.5, 0.5, (B, n)))
    a.step(x_next)
    # the same step from the autograd losses
    xi = (x_next - M(y_s, x)).detach()
    gC, gh = torch.autograd.grad(time_loop_error(K, M, x, xi).sum(), [K.C, K.h])
    Linv = torch.linalg.inv(loop_jacobian(K, M, x).detach())
    with torch.no_grad():
        y = K(x)
        sox_model_step(M.A, M.S, M.b, x, xi, y + 0.01 * mv(pinv(M.A), xi),
                       eps_a=a.eps_a, damping=1e-5, A0=a.A0)
    y_eval = K(x) + (y_s - K(x)).detach()  # E_G at the motor values sent, through K
    gG = torch.autograd.grad(((target - y_eval) ** 2).sum(), [K.C, K.h])
    with torch.no_grad():
        guided_step([K.C, K.h], [gC, gh], gG, lr=0.1, gamma=0.05, clips=[0.05, 0.05],
                    metric=sensor_space_metric(M.A, Linv), damping=[1e-5, 0.0],
                    damping_targets=[a.C0, None])
    for mine, theirs in ((K.C, a.controller.C), (K.h, a.controller.h), (M.A, a.model.A),
                         (M.S, a.model.S), (M.b, a.model.b)):
        torch.testing.assert_close(mine.detach(), theirs.detach(), atol=1e-13, rtol=0)
    assert not bool(a.teach_pending.any())  # the target was consumed
