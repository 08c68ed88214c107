"""A plain float64 numpy implementation of the Sox and SeMoX rules (docs/algorithm.md sections 2–3).

It exists as the speed baseline of ``bench_agents`` and as an independent oracle: the tests hold
it equal to the torch presets. Batched over a leading dimension B with numpy's stacked linalg.
"""

from __future__ import annotations

import numpy as np


def _mv(M, v):
    return np.matmul(M, v[..., None])[..., 0]


def _outer(a, b):
    return a[..., :, None] * b[..., None, :]


def _solve(M, b):
    return np.linalg.solve(M, b[..., None])[..., 0]


class NumpySeMoX:
    """SeMoX with cross-motor teaching targets set from outside (``set_target``)."""

    def __init__(self, n, m, B=1, c_init=1.0, eps_c=0.1, eps_a=0.1, gamma_teach=0.0, gamma_cont=0.0):
        self.C = np.tile(c_init * np.eye(m, n), (B, 1, 1))
        self.H = np.zeros((B, m))
        self.A = np.tile(np.eye(n, m), (B, 1, 1))
        self.b = np.zeros((B, n))
        self.a = np.full(B, 0.2)
        self.eps_c, self.eps_a, self.gt, self.gc = eps_c, eps_a, gamma_teach, gamma_cont
        self.x_prev, self.y_prev = np.zeros((B, n)), np.zeros((B, m))
        self.target, self.pending, self.t = np.zeros((B, m)), False, 0
        self.reg = 1e-3 * np.eye(m)

    def set_target(self, target):
        self.target, self.pending = np.clip(target, -0.95, 0.95), True

    def step(self, x_now):
        y_now = np.tanh(_mv(self.C, x_now) + self.H)
        if self.t >= 51:
            x, yp = self.x_prev, self.y_prev
            xi = x_now - (_mv(self.A, yp) + self.b)
            e = np.abs(xi).mean(-1)
            self.a = 0.999 * self.a + 0.001 * e
            pain = e > 5 * self.a
            eta = np.tanh(_solve(self.A, xi))
            tZ = np.tanh(np.clip(_mv(self.C, x) + self.H, -3, 3) + np.clip(eta, -1, 1))
            gp = 1 - tZ * tZ
            zeta = eta / gp
            R = self.C @ self.A
            Rt = np.swapaxes(R, -1, -2)
            chi = _solve(R @ Rt + self.reg, zeta)
            v = np.clip(_mv(Rt, chi), -3, 3)
            rho = 2 * tZ * chi * zeta
            f = 0.1 / np.sqrt((v * v).sum(-1) + 1e-6)
            delta = self.gc * (yp - y_now) * gp
            if self.pending and self.gt:
                delta = delta + self.gt * (self.target - yp) * gp
                self.pending = False
            Lm = gp[..., None] * R
            pd = _solve(Lm @ np.swapaxes(Lm, -1, -2) + self.reg, delta)
            ec = self.eps_c
            self.C += np.clip(ec * f[:, None, None] * (_outer(chi, _mv(self.A, v)) - _outer(rho, x))
                              + _outer(ec * pd, x), -0.01, 0.01)
            self.H += np.clip(ec * f[:, None] * -rho + ec * pd, -0.1, 0.1)
            sa = np.where(pain, 0.0, self.eps_a * 0.1 / np.sqrt((xi * xi).sum(-1) + 1e-6))[:, None]
            self.A += np.clip(sa[..., None] * _outer(xi, yp), -0.01, 0.01)
            self.b += np.clip(0.2 * sa * xi, -0.01, 0.01)
        self.x_prev, self.y_prev = x_now, y_now
        self.t += 1
        return y_now


class NumpySox:
    """Sox with the extended model and motor teaching targets set from outside."""

    def __init__(self, n, m, B=1, gamma=0.0, eps_c=0.1, eps_a=0.1, damping=1e-5, causeaware=0.01):
        self.C = np.tile(np.eye(m, n), (B, 1, 1))
        self.h = np.zeros((B, m))
        self.A = np.tile(np.eye(n, m), (B, 1, 1))
        self.S = np.tile(0.05 * np.eye(n), (B, 1, 1))
        self.b = np.zeros((B, n))
        self.C0, self.A0 = 1.2 * np.eye(m, n), np.eye(n, m)
        self.g, self.ec, self.ea, self.d, self.ca = gamma, eps_c, eps_a, damping, causeaware
        self.x_prev, self.y_prev = np.zeros((B, n)), np.zeros((B, m))
        self.target, self.pending, self.t = np.zeros((B, m)), False, 0

    def set_target(self, target):
        self.target, self.pending = np.clip(target, -0.95, 0.95), True

    def step(self, x_now):
        y_now = np.tanh(_mv(self.C, x_now) + self.h)
        if self.t >= 10:
            x, ys = self.x_prev, self.y_prev
            xi = x_now - (_mv(self.A, ys) + _mv(self.S, x) + self.b)
            y = np.tanh(_mv(self.C, x) + self.h)
            gp = 1 - y * y
            L = self.A @ (gp[..., None] * self.C) + self.S
            Linv = np.linalg.inv(L)
            v = _mv(Linv, xi)
            chi = _mv(np.swapaxes(Linv, -1, -2), v)
            mu = gp * _mv(np.swapaxes(self.A, -1, -2), chi)
            zeta = _mv(self.C, v)
            eta = _solve(self.A, xi)
            yh = y + self.ca * eta
            d = self.d
            self.A += np.clip(self.ea * _outer(xi, yh), -0.1, 0.1)
            self.A += np.clip(d * (self.A0 - self.A) ** 3, -0.1, 0.1)
            self.S += np.clip(self.ea * _outer(xi, x) - 10 * d * self.S, -0.1, 0.1)
            self.b += np.clip(self.ea * xi - d * self.b, -0.1, 0.1)
            myz = mu * y * zeta
            self.C += np.clip(self.ec * (_outer(mu, v) - 2 * _outer(myz, x)), -0.05, 0.05)
            self.C += np.clip(d * (self.C0 - self.C) ** 3, -0.05, 0.05)
            self.h += np.clip(-2 * self.ec * myz, -0.05, 0.05)
            if self.pending and self.g > 0:
                LA = Linv @ self.A
                P = np.swapaxes(LA, -1, -2) @ LA
                pd = _mv(P, (self.target - ys) * gp)
                self.C += np.clip(self.g * self.ec * _outer(pd, x), -0.05, 0.05)
                self.h += np.clip(self.g * self.ec * pd, -0.05, 0.05)
                self.pending = False
        self.x_prev, self.y_prev = x_now, y_now
        self.t += 1
        return y_now
