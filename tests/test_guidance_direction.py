"""The key behaviour of the paper on our ARMBAND, with the calibration of conf/.

ARMBAND m = 13 under SeMoX + cross-motor coupling, built from the same configs as ``gso-run``:
with a medium γ_S it starts rolling within a few simulated minutes, forward for k = 1 and backward
for k = 0, for every seed; with γ = 0 it does not start in that time (the reference simulation
needed 10–17 min), so no direction is selected. The unmarked test is CI's small variant (2 seeds,
3.5 min); the slow one runs 4 seeds for 5 min.

The fast guided mode (docs/fidelity.md): with γ_S = 0.01 the ring rolls fast and keeps its 13 motor
values spread (a travelling wave), never falling into the synchronised still state (all motors at
one value, spread ≈ 0.03); and after a switch of k it rolls the new way within a bound. Their
unmarked tests are short; the slow ones run the paper's protocols (10-min runs, k switched every
5 min at γ_S = 0.003), and one runs the fast mode in MuJoCo at a fine step both ways (within 20 %
of each other).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sims.runner.cli import build


def _trace(
    compose_cfg, k: int, gamma: float, seconds: float, seeds: int, seed: int = 1, *extra: str
) -> tuple[np.ndarray, np.ndarray]:
    """Speeds v [T, B] and the spread of the motor values (std across motors) [T, B]."""
    cfg = compose_cfg("robot=armband", "robot.segments=13", "controller=semox",
                      "teacher=cross_motor", f"teacher.k={k}", f"guidance.gamma={gamma}",
                      f"batch_size={seeds}", f"seed={seed}", *extra, hydra=False)
    robot, agent, _ = build(cfg)
    torch.set_num_threads(1)
    x = robot.reset(seed=seed)
    steps = int(seconds / robot.control_dt)
    v = np.zeros((steps, seeds))
    spread = np.zeros((steps, seeds))
    for t in range(steps):
        y = agent.step(x)
        x = robot.step(y)
        st = robot.state()
        v[t] = st.v
        spread[t] = y.detach().numpy().reshape(seeds, -1).std(axis=1)
        assert st.closure_gap.max() < 0.1, "ring broke"
    robot.close()
    return v, spread


def _run(compose_cfg, k: int, gamma: float, seconds: float, seeds: int) -> np.ndarray:
    return _trace(compose_cfg, k, gamma, seconds, seeds)[0]


def _check(compose_cfg, seconds: float, seeds: int) -> None:
    last = int(60 / 0.01)  # the last simulated minute
    fwd = _run(compose_cfg, k=1, gamma=0.003, seconds=seconds, seeds=seeds)[-last:].mean(0)
    bwd = _run(compose_cfg, k=0, gamma=0.003, seconds=seconds, seeds=seeds)[-last:].mean(0)
    free = _run(compose_cfg, k=1, gamma=0.0, seconds=seconds, seeds=seeds)[-last:].mean(0)
    print(f"last-minute mean v: k=1 {fwd}, k=0 {bwd}, gamma=0 {free}")
    assert (fwd > 0.2).all(), fwd
    assert (bwd < -0.2).all(), bwd
    assert (np.abs(free) < 0.1).all(), free


def test_guidance_selects_the_rolling_direction(compose_cfg):
    _check(compose_cfg, seconds=210.0, seeds=2)


@pytest.mark.slow
def test_guidance_selects_the_rolling_direction_more_seeds(compose_cfg):
    _check(compose_cfg, seconds=300.0, seeds=4)


def _windows(a: np.ndarray, seconds: float) -> np.ndarray:
    """Means over consecutive windows of ``seconds`` along axis 0 (incomplete tail dropped)."""
    n = int(round(seconds / 0.01))
    w = a.shape[0] // n
    return a[: w * n].reshape(w, n, *a.shape[1:]).mean(axis=1)


#: Latest onset (first 10-s mean of v·D above 0.2 m/s) the fast-mode guards accept, s: γ_S 0.01
#: with the reference's c_init 0.5 starts after 42–53 s (docs/fidelity.md) and, on the quick
#: guard's seeds 41 and 42, after 50 and 110 s (the reference: 30–43 s).
ONSET_MAX_S = 150.0


def _fast_mode(compose_cfg, k: int, seconds: float, seeds: int, seed: int,
               tail_s: float) -> list[str]:
    """Runs the fast-mode protocol and returns, per robot, what it missed ('' where it met all:
    an onset by ONSET_MAX_S, the last ``tail_s`` above 1.45 m/s the way k says, and after the
    onset the motor spread above 0.2 and every minute above 0.3 m/s)."""
    v, spread = _trace(compose_cfg, k, 0.01, seconds, seeds, seed)
    sign = 1.0 if k == 1 else -1.0
    tens_v = _windows(sign * v, 10.0)
    tens = _windows(spread, 10.0)
    started = tens_v > 0.2
    misses = []
    for b in range(seeds):
        if not started[:, b].any():
            misses.append(f"seed {seed + b}: never started (10-s means {tens_v[:, b].round(2)})")
            continue
        o = int(started[:, b].argmax())  # the first started 10-s window
        fast = float(sign * v[-int(round(tail_s / 0.01)):, b].mean())
        lowest = float(tens[o + 1:, b].min()) if o + 1 < tens.shape[0] else np.inf
        minutes = _windows(sign * v[int((o + 1) * 10.0 / 0.01):, b], 60.0)
        print(f"k={k} seed {seed + b}: onset {o * 10.0:.0f} s, last {tail_s:.0f} s v "
              f"{sign * fast:.2f}, lowest 10-s spread after it {lowest:.2f}, minutes {minutes.round(2)}")
        miss = [f"onset {o * 10.0:.0f} s > {ONSET_MAX_S:.0f} s"] if o * 10.0 > ONSET_MAX_S else []
        if fast <= 1.45:  # the reference: 2.7–3.1 m/s
            miss.append(f"last {tail_s:.0f} s at {fast:.2f} m/s <= 1.45")
        if lowest <= 0.2:  # synchronised (frozen: ≈ 0.03)
            miss.append(f"motor spread fell to {lowest:.2f} <= 0.2")
        if (minutes <= 0.3).any():  # a frozen minute after the start
            miss.append(f"minutes after the onset {minutes.round(2)} not all > 0.3 m/s")
        misses.append(f"seed {seed + b}: {', '.join(miss)}" if miss else "")
    return misses


def test_strong_guidance_rolls_fast_with_spread_motors(compose_cfg):
    misses = _fast_mode(compose_cfg, k=1, seconds=180.0, seeds=2, seed=41, tail_s=60.0)
    assert not any(misses), misses


#: The one known miss of the 10-min guard (docs/fidelity.md section 5): seed 52, k = 0 starts at
#: 150 s, rolls −1.45 m/s and slows to −0.5 m/s over 7 min with the motor spread at 0.08.
KNOWN_SLOW_MODE = (0, 52)


@pytest.mark.slow
@pytest.mark.parametrize("k", [1, 0])
def test_strong_guidance_rolls_fast_both_ways_for_minutes(compose_cfg, k):
    # The target's protocol: 10 min, the 2nd half's mean, seeds 51-53. Every robot must meet it
    # but the known one, which must still miss it: once it meets it, KNOWN_SLOW_MODE goes.
    misses = _fast_mode(compose_cfg, k=k, seconds=600.0, seeds=3, seed=51, tail_s=300.0)
    unexpected = [m for b, m in enumerate(misses) if m and (k, 51 + b) != KNOWN_SLOW_MODE]
    assert not unexpected, unexpected
    if k == KNOWN_SLOW_MODE[0]:
        assert misses[KNOWN_SLOW_MODE[1] - 51], (
            f"seed {KNOWN_SLOW_MODE[1]}, k = {k} meets the target now: remove KNOWN_SLOW_MODE "
            "and update docs/fidelity.md section 5")


#: MuJoCo's step at which the fast mode's two directions are resolved with ``implicit``
#: (docs/fidelity.md 3(k)): forward at 0.0025 s 2.2-2.7 m/s against 3.9-4.4 backward, at
#: 0.00125 s 19-21 % apart, at 0.000625 s 10-12 %; the finest step is section 5's truth, run with
#: ``implicit`` whatever ARMBAND's default integrator.
FINE_MUJOCO_DT = 0.000625


@pytest.mark.slow
def test_mujoco_fast_mode_rolls_both_ways_alike_at_a_fine_step(compose_cfg):
    # γ_S 0.01, 10 min, seeds 51-53 per direction: every robot rolls the way k says and the two
    # directions' 2nd-half means are within 20 % of each other (the target of docs/fidelity.md 5).
    halves = {}
    for k in (1, 0):
        v, _ = _trace(compose_cfg, k, 0.01, 600.0, 3, 51, "robot.engine=mujoco",
                      f"robot.physics_dt={FINE_MUJOCO_DT}", "robot.integrator=implicit")
        halves[k] = (1.0 if k == 1 else -1.0) * v[v.shape[0] // 2:].mean(0)
    print(f"2nd-half v·D: k=1 {halves[1].round(2)}, k=0 {halves[0].round(2)}")
    assert (halves[1] > 1.45).all() and (halves[0] > 1.45).all(), halves
    fwd, bwd = float(halves[1].mean()), float(halves[0].mean())
    assert abs(fwd - bwd) <= 0.2 * max(fwd, bwd), (fwd, bwd)


def _reversals(compose_cfg, gamma: float, every_s: float, seconds: float, seeds: int, seed: int) -> np.ndarray:
    """Seconds from each switch of k (0 → 1 → 0 …) to the first 10-s mean of v·D above 0.3 m/s
    (inf: not reached before the next switch), [switches, B]."""
    every = int(round(every_s / 0.01))
    v, _ = _trace(compose_cfg, 0, gamma, seconds, seeds, seed,
                  f"teacher.switch_every={every}", "teacher.k_sequence=[0,1]")
    out = []
    for s in range(every, v.shape[0], every):
        d = 1.0 if (s // every) % 2 == 1 else -1.0
        seg = v[s:s + every] * d
        w = int(round(10.0 / 0.01))
        csum = np.cumsum(np.vstack([np.zeros((1, seeds)), seg]), axis=0)
        means = (csum[w:] - csum[:-w]) / w
        hit = means > 0.3
        out.append(np.where(hit.any(0), hit.argmax(0) * 0.01, np.inf))
    return np.array(out)


#: Bound of the quick switch test, s: γ_S 0.01, k 0 → 1 after 60 s; measured 23.6 and 25.6 s
#: (seeds 61, 62; the reference needs 21–37 s at γ_S 0.003).
REVERSAL_QUICK_S = 45.0


def test_a_switch_of_k_reverses_quickly(compose_cfg):
    rev = _reversals(compose_cfg, gamma=0.01, every_s=60.0, seconds=120.0, seeds=2, seed=61)
    print(f"reversal after the switch, s: {rev}")
    assert (rev <= REVERSAL_QUICK_S).all(), rev


@pytest.mark.slow
def test_switching_every_5_min_reverses_within_120_s(compose_cfg):
    # 720 s: the last switch (at 600 s) gets the 120 s the bound allows.
    rev = _reversals(compose_cfg, gamma=0.003, every_s=300.0, seconds=720.0, seeds=2, seed=71)
    print(f"reversal after the switch, s: {rev}")
    assert (rev <= 120.0).all() and np.median(rev) <= 75.0, rev
