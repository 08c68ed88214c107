"""The measures of sims/metrics.py on synthetic series with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sims import metrics

DT = 0.01


def test_means() -> None:
    v = np.array([1.0, -1.0, 2.0, -2.0])
    assert metrics.mean_velocity(v) == 0.0
    assert metrics.mean_abs(v) == 1.5


def test_rho_vk_perfect_and_constant() -> None:
    k = np.repeat([0, 1, 0, 1], 100)
    v = 0.7 * metrics.direction_signal(k)
    assert metrics.rho_vk(v, k) == pytest.approx(1.0)
    assert metrics.rho_vk(-v + 3.0, k) == pytest.approx(-1.0)
    assert metrics.rho_vk(v, np.ones(400, dtype=int)) is None  # D constant
    assert metrics.rho_vk(np.zeros(400), k) is None  # v constant


def test_rho_vk_independent_is_small() -> None:
    rng = np.random.default_rng(0)
    k = np.repeat(np.arange(200) % 2, 50)
    assert abs(metrics.rho_vk(rng.normal(size=k.size), k)) < 0.05


def test_rho_vk_known_value() -> None:
    # v = D + noise with var(noise) = var(D) = 1 -> rho = 1/sqrt(2)
    k = np.tile([0, 1], 50_000)
    rng = np.random.default_rng(1)
    v = metrics.direction_signal(k) + rng.normal(size=k.size)
    assert metrics.rho_vk(v, k) == pytest.approx(2**-0.5, abs=0.01)


def test_sliding_mean() -> None:
    v = np.arange(6, dtype=float)
    np.testing.assert_allclose(metrics.sliding_mean(v, 3), [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(metrics.sliding_mean(v, 1), v)
    assert metrics.sliding_mean(v, 7).size == 0
    with pytest.raises(ValueError, match="window"):
        metrics.sliding_mean(v, 0)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=1, max_size=60), st.integers(1, 60))
def test_sliding_mean_matches_naive(values: list[float], window: int) -> None:
    v = np.array(values)
    got = metrics.sliding_mean(v, window)
    want = [v[i : i + window].mean() for i in range(len(v) - window + 1)]
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_area_coverage_known_boxes() -> None:
    # 10 x 10 floor, 10 x 10 boxes of 1 m: a straight line along y = 0.5 visits one row.
    x = np.linspace(0.0, 9.99, 1000)
    xy = np.stack([x, np.full_like(x, 0.5)], axis=1)
    assert metrics.area_coverage(xy, (0, 10), (0, 10), boxes=10) == pytest.approx(10.0)
    # staying put visits one box; samples outside the floor count for nothing
    still = np.tile([[3.2, 7.7]], (50, 1))
    assert metrics.area_coverage(still, (0, 10), (0, 10), boxes=10) == pytest.approx(1.0)
    outside = np.tile([[-1.0, 20.0]], (5, 1))
    assert metrics.area_coverage(outside, (0, 10), (0, 10), boxes=10) == 0.0


def test_area_coverage_full_and_paper_grid() -> None:
    g = (np.arange(300) + 0.5) / 300 * 6.0 - 3.0
    xx, yy = np.meshgrid(g, g)
    xy = np.stack([xx.ravel(), yy.ravel()], axis=1)
    assert metrics.area_coverage(xy, (-3, 3), (-3, 3)) == pytest.approx(100.0)
    assert metrics.area_coverage(xy[:900], (-3, 3), (-3, 3)) == pytest.approx(1.0)


def test_distance() -> None:
    v = np.full(1000, 0.4)  # 0.4 m/s for 10 s = 4 m = 10 segment lengths
    assert metrics.distance(v, DT, 0.4) == pytest.approx(10.0)
    assert metrics.distance(-v, DT, 0.4) == pytest.approx(-10.0)


def test_time_to_start_step() -> None:
    # at rest for 30 s, then 0.5 m/s: the first 10-s window whose mean exceeds 0.2 starts at
    # t0 with mean = 0.5 * (t0 + 10 - 30) / 10 > 0.2, i.e. t0 > 24 s
    v = np.concatenate([np.zeros(3000), np.full(6000, 0.5)])
    tts = metrics.time_to_start(v, DT)
    assert tts == pytest.approx(24.01, abs=0.011)
    assert metrics.time_to_start(v, DT, threshold=0.6) is None
    assert metrics.time_to_start(-v, DT) is None  # wrong direction
    assert metrics.time_to_start(-v, DT, direction=-1.0) == pytest.approx(tts)
    # a shorter window starts earlier
    assert metrics.time_to_start(v, DT, window_s=1.0) == pytest.approx(29.41, abs=0.011)


def test_time_to_start_follows_switching_direction() -> None:
    k = np.repeat([0, 1], 2000)
    v = 0.5 * metrics.direction_signal(k)
    assert metrics.time_to_start(v, DT, direction=metrics.direction_signal(k)) == 0.0


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="one-dimensional"):
        metrics.mean_velocity(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="empty"):
        metrics.mean_abs(np.zeros(0))
    with pytest.raises(ValueError, match="same length"):
        metrics.rho_vk(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        metrics.area_coverage(np.zeros(3), (0, 1), (0, 1))


def test_second_half_mean_and_windows_against():
    from sims.metrics import second_half_mean, windows_against

    v = np.concatenate([np.zeros(100), np.ones(100)])
    assert second_half_mean(v) == 1.0
    dt = 0.1  # 10-s windows are 100 samples
    v = np.concatenate([np.full(100, 0.5), np.full(100, -0.5), np.full(100, -0.05), np.full(100, 0.5)])
    assert windows_against(v, dt, 1.0) == 0.25  # one window against, one too slow to count
    assert windows_against(v, dt, -1.0) == 0.5
    d = np.concatenate([np.ones(200), -np.ones(200)])
    assert windows_against(v, dt, d) == 0.5


def test_reversal_times_per_switch():
    from sims.metrics import reversal_times

    dt = 0.1  # 10-s windows are 100 samples
    k = np.repeat([0, 1, 0, 1], 300)  # switches at 30, 60 and 90 s, phases of 30 s
    v = np.where(k == 1, 1.0, -1.0)
    v[300:350] = -1.0  # after the 1st switch 5 s more the old way
    v[900:] = -1.0  # the last switch is never followed
    got = reversal_times(v, dt, k)
    assert [p for p, _ in got] == [30.0, 30.0, 30.0]
    assert got[0][1] == pytest.approx(1.6)  # window [1.6, 11.6): 34 samples −1, 66 +1 → 0.32
    assert got[1][1] == 0.0
    assert got[2][1] is None
    assert reversal_times(v, dt, np.ones_like(k)) == []  # no switch, no reversal
    with pytest.raises(ValueError, match="shape"):
        reversal_times(v, dt, k[:-1])
