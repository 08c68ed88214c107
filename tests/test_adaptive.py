"""The adaptive guidance factor (gso_torch.adaptive, docs/adaptive_gamma.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from test_reliability import BASE, assert_same_run, cfg, kill_at

import sims.runner.cli as R
from gso_torch import SeMoX
from gso_torch.adaptive import AdaptiveGamma
from gso_torch.wrappers import GuidedAgent
from sims.runner.config import ConfigError, validate

QUIET = dict(spread=0.01, amp=0.05, error=0.0)  # robot at rest: not following
FROZEN = dict(spread=0.02, amp=0.45, error=0.0)  # synchronised at one value: guidance dominates
FOLLOWING = dict(spread=0.4, amp=0.6, error=0.2)
LAGGING = dict(spread=0.4, amp=0.6, error=2.0)


def run(sched: AdaptiveGamma, signals: dict, seconds: float, speed=None, dt: float = 0.1) -> list[float]:
    return [float(sched.step(signals["spread"], signals["amp"], signals["error"], speed, dt)[0])
            for _ in range(int(round(seconds / dt)))]


@pytest.mark.parametrize("signals, direction", [(QUIET, 1), (LAGGING, 1), (FROZEN, -1), (FOLLOWING, 0)])
def test_reacts_in_the_documented_direction(signals, direction) -> None:
    s = AdaptiveGamma(gamma0=0.003, gamma_min=0.0001, gamma_max=0.03, rate_up=0.05, rate_down=0.2)
    g = run(s, signals, 10.0)
    assert np.sign(round(g[-1] - 0.003, 12)) == direction
    if direction:  # multiplicative: ln γ moves at the configured rate
        rate = 0.05 if direction > 0 else 0.2
        assert math.log(g[-1] / 0.003) == pytest.approx(direction * rate * 10.0, rel=0.05)


def test_a_static_pattern_is_not_following() -> None:
    s = AdaptiveGamma(gamma0=0.003, rate_up=0.05)
    for _ in range(50):
        s.step(FOLLOWING["spread"], FOLLOWING["amp"], FOLLOWING["error"], None, 0.1, change=0.3)
    assert float(s.gamma[0]) == 0.003  # moving and matching the teaching: γ stays
    for _ in range(100):
        s.step(FOLLOWING["spread"], FOLLOWING["amp"], FOLLOWING["error"], None, 0.1, change=0.0)
    assert float(s.gamma[0]) > 0.003


def test_update_reads_the_change_of_the_motor_values() -> None:
    ctrl = SeMoX(4, 4, batch_size=1, gamma_teach=0.003)
    s = AdaptiveGamma(gamma0=0.003, n_motors=4, rate_up=0.05, spread_min=0.0, amp_min=0.0)
    ctrl.y_prev.copy_(torch.tensor([[0.5, -0.5, 0.5, -0.5]], dtype=torch.float64))
    ctrl.teach_target.copy_(ctrl.y_prev)
    s.update(ctrl, None, 0.1)  # first update: change unknown, not static, error 0: γ stays
    assert float(s.gamma[0]) == 0.003 and not bool(s.known[4])
    assert all(bool(torch.isfinite(v).all()) for v in s.state_dict().values() if v.is_floating_point())
    s.update(ctrl, None, 0.1)  # nothing moved: static -> up
    assert float(s.change[0]) < 1e-3 and float(s.gamma[0]) > 0.003


def test_task_speed_variant_raises_only_while_too_slow() -> None:
    s = AdaptiveGamma(gamma0=0.003, signal="task_speed", speed_min=0.3, rate_up=0.05)
    assert run(s, FOLLOWING, 5.0, speed=0.0)[-1] > 0.003
    g = float(s.gamma[0])
    assert run(s, FOLLOWING, 30.0, speed=1.0)[-1] == pytest.approx(g, rel=0.3)  # smoothed, then held
    assert float(s.gamma[0]) <= g * 1.3
    assert run(s, FROZEN, 30.0, speed=1.0)[-1] < g  # frozen wins over speed


def test_gamma_stays_within_bounds() -> None:
    s = AdaptiveGamma(gamma0=0.003, gamma_min=0.001, gamma_max=0.01, rate_up=1.0, rate_down=1.0)
    up = run(s, LAGGING, 60.0)
    assert max(up) == 0.01 and all(0.001 <= g <= 0.01 for g in up)
    down = run(s, FROZEN, 60.0)
    assert min(down) == 0.001 and all(0.001 <= g <= 0.01 for g in down)


def test_writes_gamma_into_the_controller_in_place() -> None:
    ctrl = SeMoX(5, 5, batch_size=2, gamma_teach=0.003)
    buf = ctrl.gamma_teach
    agent = GuidedAgent(ctrl, None, gamma_schedule=AdaptiveGamma(2, gamma0=0.002))
    assert ctrl.gamma_teach is buf and torch.equal(buf, torch.full((2,), 0.002, dtype=buf.dtype))
    agent.gamma_schedule.update(ctrl, None, 0.1)  # robot at rest: quiet -> up
    assert bool((ctrl.gamma_teach > 0.002).all())
    assert torch.equal(ctrl.gamma_teach, agent.gamma_schedule.gamma)


@pytest.mark.parametrize("kw, match", [
    (dict(gamma_min=0.0), "gamma_min"), (dict(gamma_max=0.0001), "gamma_max"),
    (dict(gamma0=0.5), "gamma0"), (dict(signal="tle"), "signal"), (dict(direction=0), "direction"),
])
def test_bad_arguments_name_the_argument(kw, match) -> None:
    with pytest.raises(ValueError, match=match):
        AdaptiveGamma(**kw)


def test_config_checks() -> None:
    with pytest.raises(ConfigError, match="guidance.gamma"):
        validate(cfg("guidance.adapt=true", "guidance.gamma=0.5"))
    with pytest.raises(ConfigError, match="guidance.adaptive.signal"):
        validate(cfg("guidance.adapt=true", "guidance.gamma=0.003", "guidance.adaptive.signal=x"))


ADAPT = ("guidance.adapt=true", "guidance.gamma=0.003", "guidance.adaptive.rate_up=2.0",
         "guidance.adaptive.rate_down=2.0", "guidance.adaptive.tau=0.3")


def test_interrupted_and_resumed_is_bitwise(tmp_path, monkeypatch) -> None:
    ref, run_dir = tmp_path / "ref", tmp_path / "run"
    R.run(cfg(*BASE, *ADAPT), ref)
    m = json.loads((ref / "metrics.json").read_text())
    assert m["status"] == "completed"  # every buffer finite: the fault checks pass
    assert m["gamma_final"] != 0.003 and 0.0005 <= m["gamma_mean"] <= 0.03  # γ moved, in bounds
    kill_at(monkeypatch, 137)
    R.run(cfg(*BASE, *ADAPT), run_dir)
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    R.run(cfg(*BASE, *ADAPT, "resume=true"), run_dir)
    assert_same_run(ref, run_dir)  # metrics (γ mean, final), series and the γ(t) scalars
