"""Teaching by demonstration (gso_torch.demonstration, sims.runner.demonstration)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from test_reliability import cfg

import sims.runner.cli as R
from gso_torch.demonstration import DemonstrationError, derive_coupling, lagged_correlations
from gso_torch.teachers import cross_motor_permutation
from sims.runner.config import ConfigError, validate
from sims.runner.demonstration import DemonstrationFailed

# The corrected (mirror-symmetric) ring rolls almost rigidly under the push: a 6-plate ring's joint
# sensors vary by ~0.04 in 3 s, below the default min_activity, so this pipeline test lowers it.
SMALL = ("experiment=demonstration", "robot.segments=6", "demonstration.duration=3",
         "demonstration.min_activity=0.02", "duration=1",
         "figure_every=0", "progress=false", "seed=2")


def wave(n: int, shift: int, T: int = 2000, seed: int = 0) -> np.ndarray:
    """x_i(t) = sin(2π (shift·t + i)/n) + noise: channel i repeats channel i + shift one step later."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None]
    i = np.arange(n)[None, :]
    return np.sin(2 * np.pi * (shift * t + i) / n) + 0.05 * rng.standard_normal((T, n))


@pytest.mark.parametrize("shift", [1, 3, 4])
def test_circulant_estimator_finds_the_travelling_wave(shift) -> None:
    c = derive_coupling(wave(7, shift), lag=1)
    assert c.shift == shift and c.perm == [(i + shift) % 7 for i in range(7)]
    assert c.corr.shape == (7, 7) and int(np.argmax(c.shift_scores[1:])) + 1 == shift
    a = derive_coupling(wave(7, shift), lag=1, estimator="argmax")
    assert a.perm == c.perm


def test_lagged_correlations_are_pearson() -> None:
    x = np.random.default_rng(1).standard_normal((500, 3))
    corr = lagged_correlations(x, 2)
    assert corr[1, 0] == pytest.approx(np.corrcoef(x[2:, 1], x[:-2, 0])[0, 1])


def relay(perm: list[int], a: float = 0.8, T: int = 20000, seed: int = 0) -> np.ndarray:
    """x_i(t) = a x_{perm[i]}(t − 1) + e_i(t), e white: each sensor repeats its source one step
    later. Stationary, all channels of variance 1 / (1 − a²); closed form of the lagged
    correlations: corr(x_i(t), x_j(t − 1)) = a where j = perm[i], else 0."""
    e = np.random.default_rng(seed).standard_normal((T, len(perm)))
    x = np.zeros_like(e)
    for t in range(1, T):
        x[t] = a * x[t - 1, perm] + e[t]
    return x[100:]  # past the start


@pytest.mark.parametrize("perm", [[3, 0, 4, 1, 2], [2, 3, 4, 5, 6, 0, 1], [1, 0, 3, 2]])
def test_a_relay_gives_its_permutation(perm: list[int]) -> None:
    x = relay(perm)
    n = len(perm)
    want = np.zeros((n, n))
    want[np.arange(n), perm] = 0.8
    np.testing.assert_allclose(lagged_correlations(x, 1), want, atol=0.03)
    assert derive_coupling(x, 1, estimator="argmax").perm == perm
    s = perm[0]
    circulant = perm == [(i + s) % n for i in range(n)]
    c = derive_coupling(x, 1)
    if circulant:
        assert c.shift == s and c.perm == perm
        assert c.shift_scores[s] == pytest.approx(0.8, abs=0.03)
    else:  # no one shift explains it: the scores are the mean of its 1-of-n entries per shift
        np.testing.assert_allclose(c.shift_scores, [0.8 * np.mean([(i + t) % n == perm[i]
                                                                   for i in range(n)])
                                                    for t in range(n)], atol=0.03)


def test_no_motion_is_a_clear_error() -> None:
    still = 0.3 + 0.001 * np.random.default_rng(0).standard_normal((400, 5))
    with pytest.raises(DemonstrationError, match="too little motion"):
        derive_coupling(still, 1, min_activity=0.05)
    with pytest.raises(DemonstrationError, match="samples"):
        derive_coupling(wave(5, 1, T=5), 1)


def shift_by_hand(x: np.ndarray, lag: int) -> int:
    """The circulant estimator written out: the s ≠ 0 maximising mean_i corr(x_i(t), x_{i+s}(t − lag))."""
    n = x.shape[1]
    score = {s: np.mean([np.corrcoef(x[lag:, i], x[:-lag, (i + s) % n])[0, 1] for i in range(n)])
             for s in range(1, n)}
    return max(score, key=score.__getitem__)


# ARMBAND m = 13 pushed 1 s (docs/demonstration.md, "A poor demonstration": still the right π)
PUSHED = ("experiment=demonstration", "robot.segments=13", "demonstration.duration=1", "duration=1",
          "figure_every=0", "progress=false", "seed=2")


@pytest.mark.parametrize(("direction", "k"), [(1, 1), (-1, 0)])
def test_demonstration_run_derives_a_coupling_and_runs_the_guided_phase(tmp_path, direction,
                                                                       k) -> None:
    """Pushed forward the ring shows the paper's k = 1 permutation (s = 7), backward k = 0 (s = 6):
    the mode-2 deformation puts s = 6 and 7 close, the direction is in which one wins."""
    m = R.run(cfg(*PUSHED, f"demonstration.direction={direction}"), tmp_path)
    d = m["demonstration"]
    assert direction * d["mean_v"] > 0.1  # the push rolled the ring the demonstrated way
    z = np.load(tmp_path / "demonstration.npz")
    assert z["x"].shape == (100, 1, 13) and z["corr"].shape == (13, 13)
    assert np.ptp(z["x"]) > 0.1  # real recorded sensors, not zeros
    s = shift_by_hand(z["x"][:, 0], 1)
    assert s == 6 + k and d["shift"] == s and d["k_equivalent"] == k
    assert d["perm"] == list(z["perm"]) == [(i + s) % 13 for i in range(13)]
    assert cross_motor_permutation(13, k) == d["perm"]
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["mean_v_guided"] == saved["mean_v"] and saved["steps"] == 100  # phase 2 ran
    acc = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    tags = acc.Tags()
    assert {"demonstration/velocity", "behaviour/1_velocity_armband"} <= set(tags["scalars"])  # both phases
    assert {"demonstration/lagged_correlation", "demonstration/chosen_pi"} <= set(tags["images"])


def test_too_little_motion_stops_with_one_line_and_keeps_the_data(tmp_path) -> None:
    with pytest.raises(DemonstrationFailed, match="too little motion") as e:
        R.run(cfg(*SMALL, "demonstration.torque=0"), tmp_path)
    assert "\n" not in str(e.value) and "demonstration.npz" in str(e.value)
    z = np.load(tmp_path / "demonstration.npz")
    assert z["x"].shape == (300, 1, 6) and not (tmp_path / "metrics.json").exists()


@pytest.mark.parametrize("override, key", [
    ("demonstration.direction=0", "demonstration.direction"),
    ("demonstration.servos=limp", "demonstration.servos"),
    ("demonstration.lag=0", "demonstration.lag"),
    ("batch_size=2", "batch_size"),
    ("resume=true", "resume"),
])
def test_bad_demonstration_values_are_config_errors(override, key) -> None:
    with pytest.raises(ConfigError, match=key):
        validate(cfg(*SMALL, override))


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_rolling_torque_rolls_the_ring_the_asked_way(engine) -> None:
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    from sims.robots import Armband
    from sims.runner.demonstration import rolling_torques

    robot = Armband(segments=6, engine=engine)
    try:
        for sign in (1.0, -1.0):
            robot.reset(seed=0)
            for _ in range(150):
                robot.apply_external(rolling_torques(robot, np.array([8.0 * sign])))
                robot.step(np.zeros((1, 6)))
            assert sign * float(robot.state().v[0]) > 0.1
        robot.apply_external(None)
        with pytest.raises(ValueError, match="torques must have shape"):
            robot.apply_external(np.zeros((2, 3)))
    finally:
        robot.close()
