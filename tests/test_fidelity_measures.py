"""The fidelity measures (benchmarks/fidelity.py) on synthetic runs with known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.fidelity import load, spatial_mode, summarise, wave


def _npz(path: Path, v: np.ndarray, y: np.ndarray, k: np.ndarray | None = None) -> Path:
    com = np.zeros((len(y), 3)) + 0.4
    if k is None:
        np.savez(path, v=v, y=y, com=com)
    else:
        np.savez(path, v=v, y=y, com=com, k=k)
    return path


def test_frozen_minutes_spread_and_second_half(tmp_path: Path) -> None:
    T = 6000 * 4  # 4 minutes at 100 Hz
    v = np.concatenate([np.full(6000, 1.0), np.full(6000, 2.0), np.zeros(6000), np.full(6000, 2.0)])
    y = np.tile(np.linspace(-0.5, 0.5, 13), (T // 10, 1))
    s = summarise(load(_npz(tmp_path / "a.npz", v, y)), k=1)
    assert s["v_per_min"] == [1.0, 2.0, 0.0, 2.0]
    assert s["frozen_minutes"] == 1
    assert s["v_2nd_half"] == pytest.approx(1.0)
    spread = s["spread_per_min"]
    assert isinstance(spread, list)
    assert spread[0] == pytest.approx(np.linspace(-0.5, 0.5, 13).std(), abs=1e-3)
    assert s["com_z_per_min"] == [0.4, 0.4, 0.4, 0.4]
    assert s["onset_s"] == 0.0


def test_reversal_after_a_switch_of_k(tmp_path: Path) -> None:
    n = 12000
    k = np.concatenate([np.zeros(n // 2, np.int8), np.ones(n // 2, np.int8)])
    v = np.full(n, -1.0)
    v[n // 2 + 3000:] = 1.0  # the new direction is reached 30 s after the switch
    y = np.zeros((n // 10, 13))
    s = summarise(load(_npz(tmp_path / "b.npz", v, y, k)), k=0)
    rev = s["reversal_s"]
    assert isinstance(rev, list) and len(rev) == 1
    # the window [t, t + 10 s) has mean 2f − 1 with f its share after 30 s: 0.3 at f = 0.65
    assert rev[0] == pytest.approx(26.5, abs=0.05)


@pytest.mark.parametrize(("hz", "number"), [(1.5, 2), (0.8, -1), (2.2, 3)])
def test_wave_frequency_number_and_distance_per_cycle(tmp_path: Path, hz: float, number: int) -> None:
    m, T = 13, 6000 * 2  # 2 minutes at 100 Hz, y every 10 steps
    t = np.arange(T // 10) * 0.1
    i = np.arange(m)
    # y_i = 0.5 sin(2π f t + 2π n i / m) (motor i + 1 leads) + a slow drift the measure must ignore (below 0.3 Hz)
    y = 0.5 * np.sin(2 * np.pi * hz * t[:, None] + 2 * np.pi * number * i / m) + 0.3 * np.sin(0.05 * t)[:, None]
    v = np.full(T, 3.0)
    w = wave(load(_npz(tmp_path / "w.npz", v, y)))
    assert w is not None
    assert w["wave_hz"] == pytest.approx(hz, abs=1 / 60)  # the 2nd half's resolution
    assert w["wave_number"] == pytest.approx(number, abs=0.05)
    assert w["m_per_cycle"] == pytest.approx(3.0 / w["wave_hz"], abs=0.01)
    assert wave(load(_npz(tmp_path / "s.npz", v[:1000], y[:100]))) is None  # under 10 s


def test_common_mode_and_spatial_mode_2(tmp_path: Path) -> None:
    m, T = 13, 6000 * 2
    i = np.arange(m)
    wave2 = 0.4 * np.cos(2 * np.pi * 2 * i / m + 0.3)  # two waves around the ring
    y = np.vstack([np.tile(wave2 - 0.1, (T // 20, 1)),  # minute 1: the wave about −0.1
                   np.full((T // 20, m), -0.5)])        # minute 2: synchronised at −0.5
    assert spatial_mode(y[:1], 2)[0] == pytest.approx(0.4)
    assert spatial_mode(y[:1], 1)[0] == pytest.approx(0.0, abs=1e-12)
    s = summarise(load(_npz(tmp_path / "c.npz", np.ones(T), y)), k=1)
    assert s["motor_mean_per_min"] == [-0.1, -0.5]
    assert s["mode2_per_min"] == [0.4, 0.0]


def _reference_run(folder: Path, start_s: float, speed: float, minutes: int = 10) -> Path:
    """A reference run folder: still until ``start_s``, then rolling at ``speed`` towards −x (its
    k = 1 direction); the centre of mass every 0.5 s, the controller log every second."""
    folder.mkdir()
    t = np.arange(0.0, minutes * 60.0 + 0.25, 0.5)
    x = -speed * np.clip(t - start_s, 0.0, None)
    np.savetxt(folder / "sliderWheelie_30_track_uni_2026-01-01_00-00-00.log",
               np.column_stack([t, x, np.zeros_like(t), np.full_like(t, 0.3)]), header="C t x y z")
    tc = np.arange(0.0, minutes * 60.0, 1.0)
    xy = np.tile(np.linspace(-0.5, 0.5, 26), (len(tc), 1))
    np.savetxt(folder / "r_sliderWheelie_30.log", np.column_stack([tc, xy]), header="C t x y")
    return folder


def test_reference_sweep_dist_and_tts(tmp_path: Path) -> None:
    from benchmarks.reference_sweep import sweep_data

    runs = [_reference_run(tmp_path / "l8_s1", 100.0, 1.0), _reference_run(tmp_path / "l8_s2", 200.0, 1.0),
            _reference_run(tmp_path / "l13_s1", 50.0, 2.0), _reference_run(tmp_path / "l0_s1", 0.0, 0.0)]
    data = sweep_data(runs)
    dist = {d["x"]: d for d in data["dist"]}
    # ∫v dt in segment lengths (0.4 m): 500 m and 400 m at l = 8, 1100 m at l = 13
    assert dist[8.0]["mean"] == pytest.approx((500 + 400) / 2 / 0.4, rel=2e-3) and dist[8.0]["n"] == 2
    assert dist[13.0]["mean"] == pytest.approx(1100 / 0.4, rel=2e-3)
    assert dist[0.0]["mean"] == 0.0
    tts = {d["x"]: d for d in data["tts"]}
    assert set(tts) == {8.0, 13.0}  # l = 0 never started
    # the 10-s window from t holds v > 0.2 m/s on average once t > start − 8 s
    assert tts[8.0]["mean"] == pytest.approx(142.0, abs=1.0) and (tts[8.0]["n"], tts[8.0]["of"]) == (2, 2)
    with pytest.raises(ValueError, match="does not match --pattern"):
        sweep_data([tmp_path / "l8_s1"], pattern=r"m(\d+)")
