"""The guidance optimizer: Eq. 9 as a torch.optim.Optimizer."""

from __future__ import annotations

import pytest
import torch

from gso_torch import Controller, GuidedHomeokinesis, LinearForwardModel, guided_step
from gso_torch.kernels import tle_descent_closed_form
from gso_torch.losses import motor_teaching_error, time_loop_error
from gso_torch.optim import motor_space_metric, sensor_space_metric


def setup(B=3, n=4, m=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    K, M = Controller(n, m, B), LinearForwardModel(n, m, B)
    with torch.no_grad():
        K.C.add_(0.2 * torch.randn(B, m, n, generator=g, dtype=torch.float64))
        M.A.add_(0.2 * torch.randn(B, n, m, generator=g, dtype=torch.float64))
    x = 0.5 * torch.randn(B, n, generator=g, dtype=torch.float64)
    xi = 0.1 * torch.randn(B, n, generator=g, dtype=torch.float64)
    yG = 0.5 * torch.randn(B, m, generator=g, dtype=torch.float64)
    return K, M, x, xi, yG


def test_gamma_zero_is_exactly_the_unguided_rule():
    K, M, x, xi, yG = setup()
    C0, h0 = K.C.detach().clone(), K.h.detach().clone()
    cf = tle_descent_closed_form(C0, h0, M.A.detach(), M.S.detach(), x, xi)
    P = sensor_space_metric(M.A.detach(), torch.linalg.inv(cf["L"]))
    results = []
    for guided in (False, True):
        with torch.no_grad():
            K.C.copy_(C0)
            K.h.copy_(h0)
        opt = GuidedHomeokinesis([{"params": [K.C]}, {"params": [K.h]}], lr=0.1, gamma=0.0, clip=0.05)
        opt.zero_grad()
        time_loop_error(K, M, x, xi).sum().backward()
        gG = torch.autograd.grad(motor_teaching_error(K, x, yG).sum(), [K.C, K.h]) if guided else None
        opt.step(guidance_grads=gG, metric=P if guided else None)
        results.append((K.C.detach().clone(), K.h.detach().clone()))
    assert torch.equal(results[0][0], results[1][0]) and torch.equal(results[0][1], results[1][1])
    # and that rule is Eq. 8 with the closed-form gradient
    torch.testing.assert_close(results[0][0], C0 + (0.1 * cf["dC"]).clamp(-0.05, 0.05), atol=1e-15, rtol=0)
    torch.testing.assert_close(results[0][1], h0 + (0.1 * cf["dh"]).clamp(-0.05, 0.05), atol=1e-15, rtol=0)


def test_guidance_step_is_gamma_eps_P_delta_x():
    K, M, x, xi, yG = setup()
    C0 = K.C.detach().clone()
    opt = GuidedHomeokinesis([K.C], lr=0.1, gamma=0.01, clip=10.0)
    y = K(x).detach()
    delta = (yG - y) * (1 - y * y)
    gG = torch.autograd.grad(motor_teaching_error(K, x, yG).sum(), [K.C])
    Lm = (1 - y * y).unsqueeze(-1) * (K.C.detach() @ M.A.detach())
    P = motor_space_metric(Lm)
    opt.step(guidance_grads=gG, metric=P)  # no p.grad: no TLE step
    expected = C0 + 0.01 * 0.1 * (P @ delta.unsqueeze(-1)) * x.unsqueeze(-2)
    torch.testing.assert_close(K.C.detach(), expected, atol=1e-15, rtol=1e-12)


def test_step_without_gradients_changes_nothing_and_per_robot_gamma():
    K, M, x, xi, yG = setup()
    C0 = K.C.detach().clone()
    opt = GuidedHomeokinesis([K.C], lr=0.1, gamma=torch.tensor([0.0, 0.01, 0.0], dtype=torch.float64))
    opt.step()
    assert torch.equal(K.C.detach(), C0)
    gG = torch.autograd.grad(motor_teaching_error(K, x, yG).sum(), [K.C])
    opt.step(guidance_grads=gG)
    changed = (K.C.detach() != C0).flatten(1).any(1)
    assert changed.tolist() == [False, True, False]


def test_joint_clip_scale_and_damping():
    p = torch.zeros(1, 2, 2, dtype=torch.float64)
    g = torch.full((1, 2, 2), -4.0, dtype=torch.float64)  # -½ g = 2
    guided_step([p], [g], [g], lr=0.1, gamma=1.0, clips=[0.25], scale=0.5, joint_clip=True)
    assert torch.allclose(p, torch.full_like(p, 0.25))  # 0.1 (scaled) + 0.2 (guidance), clipped
    q = torch.zeros(1, 2, dtype=torch.float64)
    guided_step([q], [None], None, lr=0.1, gamma=0.0, clips=[1.0], damping=[0.5],
                damping_targets=[torch.ones(1, 2, dtype=torch.float64)])
    assert torch.allclose(q, torch.full_like(q, 0.5))


def test_state_dict_round_trip_and_bad_values():
    """An optimizer loaded from another's state_dict takes the other's step (its ε, γ and
    clip), not the one its own arguments would give."""

    def one_step(opt: GuidedHomeokinesis, K: Controller, M: LinearForwardModel, x, xi, yG):
        opt.zero_grad()
        time_loop_error(K, M, x, xi).sum().backward()
        gG = torch.autograd.grad(motor_teaching_error(K, x, yG).sum(), [K.C, K.h])
        opt.step(guidance_grads=gG)
        return K.C.detach().clone(), K.h.detach().clone()

    def fresh(**kw):
        K, M, x, xi, yG = setup()
        return GuidedHomeokinesis([{"params": [K.C]}, {"params": [K.h]}], **kw), K, M, x, xi, yG

    saved = dict(lr=0.1, gamma=0.5, clip=0.01)
    opt, *rest = fresh(**saved)
    want = one_step(opt, *rest)
    loaded, *rest = fresh(lr=0.5)
    loaded.load_state_dict(fresh(**saved)[0].state_dict())
    got = one_step(loaded, *rest)
    own, *rest = fresh(lr=0.5)
    other = one_step(own, *rest)
    for w, g, o in zip(want, got, other, strict=True):
        assert torch.equal(g, w)
        assert not torch.allclose(o, w)  # the arguments alone would step elsewhere
    K, *_ = setup()
    for kw, name in [({"lr": -1.0}, "lr"), ({"gamma": -0.1}, "gamma"), ({"clip": 0.0}, "clip"),
                     ({"damping": -1.0}, "damping")]:
        with pytest.raises(ValueError, match=name):
            GuidedHomeokinesis([K.C], **kw)
