"""DEP (gso_torch.DEP, docs/dep.md) against a plain numpy implementation of the paper's rule.

The reference below is written from the equations (Der & Martius, PNAS 2015, as docs/dep.md
states them), one robot at a time with numpy and explicit loops, so that the batched torch
agent is checked against an independent transcription, not against itself.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from gso_torch import DEP, CrossMotorTeacher, GuidedAgent
from gso_torch._checks import ArgumentError
from gso_torch.teachers import cross_motor_permutation
from sims.runner.cli import run
from tests.test_run import check_metrics_match_series, scalars

N = 5
STEPS = 300
REG = 1e-32


class NumpyDEP:
    """One robot: the paper's DEP with the choices docs/dep.md states, in numpy."""

    def __init__(self, n, m, kappa=100.0, tau=20, time_dist=5, smoothing=2.0, bias_rate=2e-5,
                 bias_decay=1e-3, normalisation="independent", q_norm="l2", averaging="window",
                 model_scale=1.0, gamma_teach=0.0):
        self.kappa, self.tau, self.d, self.s = kappa, tau, time_dist, smoothing
        self.beta, self.delta, self.norm, self.qn, self.avg = bias_rate, bias_decay, normalisation, q_norm, averaging
        self.gamma = gamma_teach
        self.M = np.zeros((m, n))
        for i in range(min(n, m)):
            self.M[i, i] = model_scale
        self.C = np.zeros((m, n))
        self.h = np.zeros(m)
        self.xdots: list[np.ndarray] = []  # ẋ_0, ẋ_1, ...
        self.mus: list[np.ndarray] = []
        self.x_bar = None
        self.y1 = np.zeros(m)  # y_{t−1}
        self.G = np.zeros((m, n))  # the teaching matrix
        self.target = None  # pending

    def teach(self, target):
        self.target = np.clip(target, -0.95, 0.95)

    def step(self, x):
        x = np.asarray(x, dtype=np.float64)
        if self.target is not None:  # the delta rule of the teaching error, with x̄_{t−1}, y_{t−1}
            if self.x_bar is not None:
                self.G = self.G + self.gamma * np.outer(self.target - self.y1, self.x_bar)
            self.target = None
        if self.x_bar is None:
            x_bar, xdot = x.copy(), np.zeros_like(x)
        else:
            x_bar = self.x_bar + (x - self.x_bar) / self.s
            xdot = x_bar - self.x_bar
        self.x_bar = x_bar
        mu = self.M @ xdot
        self.xdots.append(xdot)
        self.mus.append(mu)
        t = len(self.xdots) - 1
        if self.avg == "window":
            C = np.zeros_like(self.C)
            for s in range(self.tau):
                if t - s - self.d >= 0:
                    C += np.outer(self.mus[t - s], self.xdots[t - s - self.d])
            self.C = C
        else:
            old = self.xdots[t - self.d] if t - self.d >= 0 else np.zeros_like(xdot)
            self.C = self.C + (np.outer(mu, old) - self.C) / self.tau
        R = self.C @ self.M.T
        if self.norm == "independent":
            Cn = np.array([self.C[i] / (np.sqrt(np.sum(R[i] ** 2)) + REG) for i in range(len(R))])
        elif self.norm == "global":
            Cn = self.C / (np.sqrt(np.sum(R**2)) + REG)
        else:
            Cn = self.C
        self.h = self.h - np.clip(self.beta * self.y1, -0.05, 0.05) - self.delta * self.h
        q = (Cn + self.G) @ x_bar
        if self.qn == "l2":
            q = q / (np.sqrt(np.sum(q**2)) + REG)
        elif self.qn == "max":
            q = q / (np.max(np.abs(q)) + REG)
        y = np.tanh(self.kappa * q + self.h)
        self.y1 = y
        return y


def plant(y: np.ndarray, x: np.ndarray, t: int, B: int, n: int) -> np.ndarray:
    """A servo-like plant (x follows y, with a slow drift and noise), the same for both."""
    m = y.shape[-1]
    W = np.eye(n, m) + 0.2 * np.roll(np.eye(n, m), 1, axis=0)
    noise = 0.02 * np.random.default_rng(t).standard_normal((B, n))
    return 0.6 * x + 0.4 * np.tanh(y @ W.T) + noise


def targets(t: int, B: int, m: int) -> np.ndarray | None:
    """Teaching targets at most steps (with gaps, so that runs of targets restart)."""
    if t % 7 == 3:
        return None
    return np.sin(0.1 * t + np.arange(m))[None, :] * np.linspace(0.5, 1.2, B)[:, None]


CASES = [
    dict(),
    dict(averaging="exponential", tau=8, time_dist=2),
    dict(normalisation="global", q_norm="max", kappa=3.0, smoothing=1.0),
    dict(normalisation="none", q_norm="none", kappa=0.7, time_dist=0, bias_rate=0.01),
    dict(kappa=5.0, model_scale=-1.0, bias_rate=0.02),
]


@pytest.mark.parametrize("teach", [False, True])
@pytest.mark.parametrize("kw", CASES, ids=[str(c) for c in CASES])
@pytest.mark.parametrize(("n", "m"), [(N, N), (7, 4), (3, 6)])
def test_equals_the_numpy_reference(kw: dict, n: int, m: int, teach: bool) -> None:
    B = 2
    gamma = 0.05 if teach else 0.0
    if teach:  # the taught motors of m > n follow G alone: at κ = 100 the closed loop amplifies
        kw = {**kw, "kappa": min(kw.get("kappa", 100.0), 5.0)}  # rounding ~κ-fold per step
    agent = DEP(n, m, gamma_teach=gamma, batch_size=B, **kw)
    refs = [NumpyDEP(n, m, gamma_teach=gamma, **kw) for _ in range(B)]
    x = np.full((B, n), 0.1) + 0.05 * np.arange(n)
    worst = 0.0
    for t in range(STEPS):
        if teach and (tg := targets(t, B, m)) is not None:
            agent.set_motor_teaching(torch.from_numpy(tg))
            for b in range(B):
                refs[b].teach(tg[b])
        y = agent.step(torch.from_numpy(x)).numpy()
        y_ref = np.stack([r.step(x[b]) for b, r in enumerate(refs)])
        worst = max(worst, float(np.abs(y - y_ref).max()))
        x = plant(y, x, t, B, n)
    assert worst < 1e-12
    C_ref = np.stack([r.C for r in refs])
    np.testing.assert_allclose(agent.C.numpy(), C_ref, atol=1e-12, rtol=0)
    np.testing.assert_allclose(agent.h.numpy(), np.stack([r.h for r in refs]), atol=1e-12, rtol=0)
    assert float(np.abs(C_ref).max()) > 1e-3, "the correlations stayed zero: a vacuous comparison"


def test_the_teaching_term_moves_the_rule() -> None:
    # the same run with and without teaching differs: the reference test's teaching branch bites
    runs = []
    for gamma in (0.0, 0.5):
        agent = DEP(N, N, kappa=5.0, gamma_teach=gamma, batch_size=1)
        x = np.full((1, N), 0.1)
        for t in range(100):
            if (tg := targets(t, 1, N)) is not None:
                agent.set_motor_teaching(torch.from_numpy(tg))
            y = agent.step(torch.from_numpy(x)).numpy()
            x = plant(y, x, t, 1, N)
        runs.append(agent.C.clone())
    assert (runs[0] - runs[1]).abs().max() > 1e-3


def test_batched_equals_alone() -> None:
    kappas, gammas = [2.0, 5.0, 50.0], [0.0, 0.3, 1.0]
    batch = DEP(N, N, kappa=kappas, gamma_teach=gammas)
    assert batch.batch_size == 3
    alone = [DEP(N, N, kappa=k, gamma_teach=g) for k, g in zip(kappas, gammas, strict=True)]
    x = np.full((3, N), 0.1) + 0.01 * np.arange(3)[:, None]
    for t in range(200):
        tg = targets(t, 3, N)
        if tg is not None:
            batch.set_motor_teaching(torch.from_numpy(tg))
            for b, a in enumerate(alone):
                a.set_motor_teaching(torch.from_numpy(tg[b]))
        y = batch.step(torch.from_numpy(x)).numpy()
        y_alone = np.stack([a.step(torch.from_numpy(x[b])).numpy() for b, a in enumerate(alone)])
        np.testing.assert_allclose(y, y_alone, atol=1e-12, rtol=0)
        x = plant(y, x, t, 3, N)
    for b, a in enumerate(alone):
        for key, v in a.state_dict().items():
            if v.dim() > 0:  # the step counter t is shared
                torch.testing.assert_close(batch.state_dict()[key][b], v[0], atol=1e-12, rtol=0)


@pytest.mark.parametrize("normalisation", ["independent", "global", "none"])
@pytest.mark.parametrize("q_norm", ["l2", "max", "none"])
def test_no_motion_gives_finite_motor_values(normalisation: str, q_norm: str) -> None:
    # constant sensors: ẋ = 0, C = 0, R = 0, q = 0; every normalisation divides by ϵ only
    agent = DEP(N, N, normalisation=normalisation, q_norm=q_norm, bias_rate=0.01, batch_size=2)
    x = torch.full((2, N), 0.3, dtype=torch.float64)
    for _ in range(50):
        y = agent.step(x)
        assert torch.isfinite(y).all()
    assert float(agent.C.abs().max()) == 0.0
    assert torch.isfinite(agent.C_norm).all() and float(agent.C_norm.abs().max()) == 0.0
    assert all(torch.isfinite(v).all() for v in agent.diagnostics().values())


@pytest.mark.parametrize("normalisation", ["independent", "global"])
def test_a_zero_row_of_C_gives_finite_motor_values(normalisation: str) -> None:
    # motor 2 has a zero row of M: its row of C stays zero, its normalisation divides 0 by ϵ
    agent = DEP(N, N, kappa=5.0, normalisation=normalisation, batch_size=1)
    agent.M[0, 2] = 0.0
    x = np.full((1, N), 0.1)
    for t in range(100):
        y = agent.step(torch.from_numpy(x))
        assert torch.isfinite(y).all()
        x = plant(y.numpy(), x, t, 1, N)
    assert float(agent.C[0, 2].abs().max()) == 0.0 and float(agent.C.abs().max()) > 1e-4
    assert torch.isfinite(agent.C_norm).all()
    # the other rows are normalised: ‖(C̃ Mᵀ)_i‖ = 1 per row (independent)
    if normalisation == "independent":
        R = agent.C_norm[0] @ agent.M[0].T
        norms = torch.linalg.vector_norm(R, dim=-1)
        torch.testing.assert_close(norms[[0, 1, 3, 4]], torch.ones(4, dtype=torch.float64))


def test_inverse_model_shape_when_sensors_and_motors_differ() -> None:
    wide, tall = DEP(7, 4, model_scale=-1.0, batch_size=2), DEP(3, 6, batch_size=1)
    assert wide.M.shape == (2, 4, 7) and tall.M.shape == (1, 6, 3)
    torch.testing.assert_close(wide.M[1], -torch.eye(4, 7, dtype=torch.float64))
    torch.testing.assert_close(tall.M[0], torch.eye(6, 3, dtype=torch.float64))
    assert wide.step(torch.randn(2, 7, dtype=torch.float64)).shape == (2, 4)
    assert tall.step(torch.randn(3, dtype=torch.float64)).shape == (6,)


def test_sensor_teaching_maps_through_the_inverse_model() -> None:
    agent = DEP(3, 3, model_scale=-1.0, batch_size=1)
    agent.set_sensor_teaching(torch.tensor([0.2, -2.0, 0.5], dtype=torch.float64))
    torch.testing.assert_close(agent.teach_target[0], torch.tensor([-0.2, 0.95, -0.5], dtype=torch.float64))
    assert bool(agent.teach_pending.all())


def test_resume_from_state_dict_is_exact() -> None:
    def make():
        return GuidedAgent(DEP(N, N, kappa=5.0, gamma_teach=0.5, batch_size=2), CrossMotorTeacher(N, k=1, threshold=0.0))

    a = make()
    x = np.full((2, N), 0.1)
    for t in range(80):
        x = plant(a.step(torch.from_numpy(x)).numpy(), x, t, 2, N)
    b = make()
    b.load_state_dict(a.state_dict())
    xa, xb = x.copy(), x.copy()
    for t in range(80, 160):
        ya, yb = a.step(torch.from_numpy(xa)).numpy(), b.step(torch.from_numpy(xb)).numpy()
        assert np.array_equal(ya, yb)
        xa, xb = plant(ya, xa, t, 2, N), plant(yb, xb, t, 2, N)
    assert float(a.agent.C.abs().max()) > 1e-4
    for (k, v), (_, w) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.equal(v, w), k


def test_teaching_is_one_delta_rule_step_and_is_consumed() -> None:
    agent = DEP(2, 2, gamma_teach=0.5, batch_size=1)
    x = torch.tensor([0.4, -0.2], dtype=torch.float64)
    y0 = agent.step(x)  # no motion: y = tanh(h) = 0
    agent.set_motor_teaching(torch.tensor([0.5, -0.5], dtype=torch.float64))
    agent.step(x)
    expected = 0.5 * torch.outer(torch.tensor([0.5, -0.5], dtype=torch.float64) - y0, x)
    torch.testing.assert_close(agent.G[0], expected, atol=1e-15, rtol=0)
    assert not bool(agent.teach_pending.any())
    agent.step(x)  # no target: G stays
    torch.testing.assert_close(agent.G[0], expected, atol=1e-15, rtol=0)
    # the taught matrix acts: y = tanh(κ (G x̄)/‖G x̄‖) (C̃ = 0 without motion)
    q = expected @ x
    torch.testing.assert_close(agent.last_motor_values(), torch.tanh(100.0 * q / q.norm()))


def test_cross_motor_teaching_grows_the_taught_coupling() -> None:
    # y^G_i = y_{π(i)}: the delta rule grows G_{i, π(i)} (Eqs. 11–13's coupling) on a servo plant
    teacher = CrossMotorTeacher(N, k=1, threshold=0.0)
    agent = GuidedAgent(DEP(N, N, kappa=3.0, gamma_teach=0.05, batch_size=1), teacher)
    x = np.full((1, N), 0.1) + 0.1 * np.arange(N)
    for t in range(400):
        y = agent.step(torch.from_numpy(x)).numpy()
        x = 0.5 * x + 0.5 * y + 0.05 * np.random.default_rng(t).standard_normal((1, N))
    G = agent.agent.G[0]
    perm = cross_motor_permutation(N, 1)
    coupled = torch.stack([G[i, perm[i]] for i in range(N)])
    off = G.clone()
    off[range(N), perm] = 0.0
    assert bool((coupled > 0).all()) and float(coupled.mean()) > 2 * float(off.abs().mean()), G


@pytest.mark.parametrize(("kw", "key"), [
    (dict(kappa=0.0), "kappa"), (dict(tau=0), "tau"), (dict(time_dist=-1), "time_dist"),
    (dict(smoothing=0.5), "smoothing"), (dict(bias_rate=-1.0), "bias_rate"),
    (dict(bias_decay=2.0), "bias_decay"), (dict(normalisation="row"), "normalisation"),
    (dict(q_norm="l1"), "q_norm"), (dict(averaging="mean"), "averaging"),
    (dict(model_scale=float("nan")), "model_scale"), (dict(gamma_teach=-0.1), "gamma_teach"),
])
def test_bad_arguments_are_refused_naming_the_key(kw: dict, key: str) -> None:
    with pytest.raises((ArgumentError, ValueError)) as err:
        DEP(3, 3, **kw)
    msg = str(err.value)
    assert msg.startswith(key) and "\n" not in msg, msg


def test_gso_run_with_dep_end_to_end(compose_cfg, tmp_path: Path) -> None:
    cfg = compose_cfg("robot=fake_ring", "controller=dep", "teacher=cross_motor", "teacher.k=1",
                      "guidance.gamma=0.5", "controller.kappa=5", "batch_size=2", "duration=2",
                      "seed=3", "figure_every=1", "progress=false", hydra=False)
    run(cfg, tmp_path)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert ckpt is not None
    for b in range(2):
        d = tmp_path / f"b{b}"
        m = check_metrics_match_series(d)
        assert m["status"] == "completed" and m["gamma"] == 0.5
        cfg_b = (d / "config.yaml").read_text()
        assert "gso_torch.DEP" in cfg_b and "gamma_teach: 0.5" in cfg_b
        tags = scalars(d / "tb")
        for tag in ("learning/tle", "learning/prediction_error", "learning/norm_C", "learning/norm_A",
                    "learning/sensor_speed", "behaviour/1_velocity_fakerobot"):
            assert tag in tags and np.isfinite(tags[tag]).all(), tag
        assert tags["learning/norm_C"].max() > 0
        assert json.loads((d / "metrics.json").read_text())["nonfinite_sensor_values"] == 0
    # docs/dep.md's table is read from such run directories
    from benchmarks.dep_table import row

    line = row("dep", tmp_path)
    assert line.startswith("| dep | 2 |") and line.count("|") == 9, line


@pytest.mark.parametrize("teacher", ["none", "cross_motor", "pairwise", "motor_signal", "sensor", "cross_sensor"])
def test_controller_dep_takes_every_teacher(compose_cfg, teacher: str) -> None:
    from sims.runner.assemble import build
    from sims.runner.config import validate

    robot_name = "fake_wheeled" if teacher == "pairwise" else "fake_ring"
    cfg = compose_cfg(f"robot={robot_name}", "controller=dep", f"teacher={teacher}", "guidance.gamma=0.01")
    validate(cfg)
    robot, agent, t = build(cfg)
    assert (t is None) == (teacher == "none")
    assert isinstance(agent.agent, DEP) and float(agent.agent.gamma_teach[0]) == 0.01
    x = robot.reset(seed=0)
    for _ in range(30):  # DEP's motors move from step Δt + 2 on, then teachers' targets differ
        x = robot.step(agent.step(x))
    assert torch.isfinite(x).all()
    if teacher != "none":
        assert float(agent.agent.G.abs().max()) > 0, "the teacher's targets did not reach G"


@pytest.mark.parametrize(("override", "key"), [
    ("controller.kappa=-1", "controller.kappa"), ("controller.normalisation=rows", "controller.normalisation"),
    ("controller.tau=0", "controller.tau"),
])
def test_bad_dep_values_are_one_line_naming_the_key(compose_cfg, override: str, key: str) -> None:
    from sims.runner.config import ConfigError, validate

    with pytest.raises(ConfigError) as err:
        validate(compose_cfg("robot=fake_ring", "controller=dep", override))
    msg = str(err.value)
    assert key in msg and "\n" not in msg, msg


def test_adaptive_gamma_sets_deps_gamma(compose_cfg, tmp_path: Path) -> None:
    cfg = compose_cfg("robot=fake_ring", "controller=dep", "teacher=cross_motor", "guidance.adapt=true",
                      "controller.kappa=5", "duration=1", "progress=false", hydra=False)
    run(cfg, tmp_path)
    m = check_metrics_match_series(tmp_path)
    assert m["status"] == "completed"
    gammas = scalars(tmp_path / "tb")["guidance/gamma"]
    assert np.isfinite(gammas).all() and gammas[0] > 0
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["agent"]
    assert torch.equal(state["agent.gamma_teach"], state["gamma_schedule.gamma"].to(state["agent.gamma_teach"].dtype))
