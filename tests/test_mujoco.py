"""MuJoCo-only checks: the model mirrors the description, cross-engine agreement, the m = 40 ring
under chatter, rendering, the guided protocol. The behaviour both engines share is tested once in
tests/test_robots.py. Skipped as a whole without ``mujoco``."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import torch

pytest.importorskip("mujoco")

from sims.render import rasterise_poses  # noqa: E402
from sims.robots import (  # noqa: E402
    FORWARD_WAVE_D,
    Armband,
    RobotState,
    TwoWheeled,
    armband_description,  # noqa: E402
)
from sims.robots.engines.mujoco import INSTALL_HINT  # noqa: E402


def MujocoArmband(**kw) -> Armband:  # noqa: N802 - reads like the class it builds
    return Armband(engine="mujoco", **kw)


def MujocoTwoWheeled(**kw) -> TwoWheeled:  # noqa: N802
    return TwoWheeled(engine="mujoco", **kw)


def wave(m: int, t: int, f: float, d: int) -> np.ndarray:
    """Open-loop travelling wave of wave number 2: y_i = sin(2π f t − 4π i D / m)."""
    i = np.arange(m)
    return np.sin(2 * math.pi * f * t * 0.01 - 4 * math.pi * i * d / m)


def mean_speed(robot, m: int, f: float, d: int, t0: float = 20.0, t1: float = 40.0) -> float:
    """Mean rolling speed over [t0, t1] s of the open-loop wave (sampled every 0.1 s)."""
    robot.reset(seed=0)
    vs = []
    for t in range(int(round(t1 / 0.01))):
        robot.step(wave(m, t, f, d)[None])
        if t * 0.01 >= t0 and t % 10 == 0:
            vs.append(robot.state().v[0])
    robot.close()
    return float(np.mean(vs))


# ---------------------------------------------------------------- the model mirrors the description
@pytest.mark.parametrize("m", [13, 40])
def test_model_matches_description(m: int) -> None:
    robot = MujocoArmband(segments=m, batch_size=2)
    model = robot.backend.model  # one ring; the batch is B data of it
    sv = armband_description(m).servo_spec  # m-scaled servo
    assert model.nu == m and model.neq == 1 and len(robot.backend.datas) == 2
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], sv.kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -sv.kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 2], -sv.kp * sv.kd)
    np.testing.assert_allclose(model.actuator_forcerange, [[-sv.max_torque, sv.max_torque]] * m)
    np.testing.assert_allclose(model.jnt_range[1 : m + 1], [[sv.stop_low, sv.stop_high]] * m)
    total = robot.description.plate.mass * m
    assert model.body_subtreemass[1] == pytest.approx(total)
    assert model.opt.timestep == {13: 0.00125, 40: 0.00125}[m]
    assert robot.physics.substeps == {13: 8, 40: 8}[m]
    x = robot.reset(seed=0)
    s = robot.state()
    assert s.closure_gap.max() < 1e-9  # built closed
    assert s.com[0, 2] == pytest.approx(robot.description.circumradius, abs=0.05)
    assert x.shape == (2, m)
    robot.close()


# ---------------------------------------------------------------- cross-engine agreement
#: Both rings are mirror-symmetric (docs/fidelity.md §3d): at 0.5 Hz PyBullet 1.33 / 1.34 m/s
#: (D = −1 / +1), MuJoCo 1.32.
@pytest.mark.parametrize(("f", "d"), [(0.25, 1), (0.25, -1), (0.5, 1), (0.5, -1)])
def test_wave_speed_agrees_with_pybullet(f: float, d: int) -> None:
    mj = mean_speed(MujocoArmband(segments=13), 13, f, d)
    pb = mean_speed(Armband(segments=13), 13, f, d)
    assert np.sign(mj) == np.sign(pb)
    assert abs(mj - pb) <= 0.10 * abs(pb), (mj, pb)


@pytest.mark.slow
@pytest.mark.parametrize("d", [1, -1])
def test_wave_speed_agrees_with_pybullet_40(d: int) -> None:
    mj = mean_speed(MujocoArmband(segments=40), 40, 0.25, d)
    pb = mean_speed(Armband(segments=40), 40, 0.25, d)
    assert abs(mj - pb) <= 0.10 * abs(pb), (mj, pb)


def run_chatter(seconds: float, m: int = 13) -> float:
    robot = MujocoArmband(segments=m)
    robot.reset(seed=3)
    rng = np.random.default_rng(0)
    worst = 0.0
    top = max(2.0, robot.description.circumradius + 0.5)  # no flight (PyBullet test: 2.0)
    for t in range(int(seconds / 0.01)):
        robot.step(rng.uniform(-1.0, 1.0, (1, m)))
        if t % 10 == 0:
            s = robot.state()
            worst = max(worst, float(s.closure_gap[0]))
            assert np.all(np.isfinite(s.com)) and s.com[0, 2] < top
    robot.close()
    return worst


def test_armband_40_chatter_keeps_ring_intact() -> None:
    assert run_chatter(10.0, 40) < 0.05


def test_noise_same_as_pybullet() -> None:
    # the noise stream is the engine-independent part of the wiring: x − w y − (1 − w) s agrees
    mj, pb = MujocoArmband(segments=5), Armband(segments=5)
    res = []
    for r in (mj, pb):
        r.reset(seed=4)
        out = []
        for t in range(5):
            yy = wave(5, t, 0.5, 1)[None]
            x = r.step(yy).numpy()
            out.append((x - 0.75 * yy) / 0.25 - r.sensors())
        res.append(np.stack(out))
        r.close()
    np.testing.assert_allclose(res[0], res[1], atol=1e-12)


def test_state_matches_pybullet_at_start() -> None:
    mj, pb = MujocoArmband(segments=13), Armband(segments=13)
    mj.reset(seed=0)
    pb.reset(seed=0)
    a, b = mj.state(), pb.state()
    np.testing.assert_allclose(a.com, b.com, atol=1e-9)
    np.testing.assert_allclose(a.link_poses[..., :3], b.link_poses[..., :3], atol=1e-9)
    np.testing.assert_allclose(
        np.abs(a.link_poses[..., 3:]), np.abs(b.link_poses[..., 3:]), atol=1e-9
    )
    np.testing.assert_allclose(mj.sensors(), pb.sensors(), atol=1e-9)
    mj.close()
    pb.close()


# ---------------------------------------------------------------- TWOWHEELED
def drive(robot, y: list[float], steps: int) -> tuple[np.ndarray, RobotState]:
    x = robot.reset(seed=0)
    for _ in range(steps):
        x = robot.step(np.array([y]))
    return x.numpy(), robot.state()


def test_twowheeled_obstacles_block() -> None:
    robot = MujocoTwoWheeled(arena="obstacles", wiring=False)
    model = robot.backend.model
    assert sum(n.startswith("a0_wall") for n in _geom_names(model)) == 4 + 15
    x, s = drive(robot, [1.0, 1.0], 1500)  # 15 s straight at 3 m/s: must stop at something
    lo, hi = robot.arena_bounds[0], robot.arena_bounds[1]
    assert lo < s.com[0, 0] < hi and lo < s.com[0, 1] < hi
    robot.close()


def _geom_names(model) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]


def test_twowheeled_sensors_in_range() -> None:
    robot = MujocoTwoWheeled(arena="plane")
    robot.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        x = robot.step(rng.uniform(-1, 1, (1, 2))).numpy()
        assert np.all(np.abs(robot.sensors()) <= 1.0) and np.all(np.abs(x) <= 1.05 + 1e-12)
    robot.close()


# ---------------------------------------------------------------- render, gym, metrics, configs
def test_rendered_frames_not_blank() -> None:
    robot = MujocoArmband(segments=13, batch_size=2)
    robot.reset(seed=0)
    for t in range(50):
        robot.step(np.repeat(wave(13, t, 0.5, 1)[None], 2, axis=0))
    frame = robot.render(1, width=160, height=120)
    assert robot.render_backend in ("mujoco", "raster")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 5
    raster = rasterise_poses(robot.description, robot.state().link_poses[0], width=160, height=120)
    assert raster.shape == (120, 160, 3) and raster.std() > 5
    with pytest.raises(ValueError, match="b must"):
        robot.render(2)
    robot.close()
    tw = MujocoTwoWheeled(arena="obstacles")
    tw.reset(seed=0)
    assert tw.render(width=64, height=48).std() > 5
    assert rasterise_poses(tw.description, tw.state().link_poses[0]).std() > 5
    tw.close()


def test_metrics_on_mujoco_states() -> None:
    """The measures on MuJoCo's states: the forward wave rolls the ring forward, tts is the start
    of the first window whose mean exceeds the threshold (found here by hand); the wheeled
    robot's 2-s arc covers the boxes its centre passed through (counted here by hand), as many
    as on PyBullet to 15 %."""
    from sims.metrics import area_coverage, mean_velocity, time_to_start

    robot = MujocoArmband(segments=13)
    robot.reset(seed=0)
    vs = []
    for t in range(1000):
        robot.step(wave(13, t, 0.5, FORWARD_WAVE_D)[None])
        vs.append(robot.state().v[0])
    v = np.array(vs)
    assert mean_velocity(v) == pytest.approx(v.mean()) and v.mean() > 0.5
    # the wave drives the ring from the first step: at 0.2 m/s over 2 s it has started at once,
    # it takes 0.2-0.6 s to exceed 1.5 m/s over 0.5 s, and it never rolls backward
    assert time_to_start(v, 0.01, 1.0, threshold=0.2, window_s=2.0) == 0.0
    tts = time_to_start(v, 0.01, 1.0, threshold=1.5, window_s=0.5)
    window_means = np.convolve(v, np.ones(50) / 50, mode="valid")  # [i]: the mean over [i, i + 50)
    first = int(np.flatnonzero(window_means > 1.5)[0])
    assert tts == pytest.approx(first * 0.01) and 0.2 < tts < 0.6
    assert time_to_start(v, 0.01, -1.0, threshold=0.2, window_s=2.0) is None
    robot.close()
    coverage = {}
    for engine in ("mujoco", "pybullet"):
        tw = TwoWheeled(engine=engine, arena="obstacles")
        tw.reset(seed=0)
        xy = []
        for _ in range(200):
            tw.step(np.array([[0.6, 0.4]]))
            xy.append(tw.state().com[0, :2].copy())
        x0, x1, y0, y1 = tw.arena_bounds
        tw.close()
        xy = np.array(xy)
        box = (x1 - x0) / 300
        cells = {(int((x - x0) // box), int((y - y0) // box)) for x, y in xy}
        coverage[engine] = area_coverage(xy, (x0, x1), (y0, y1))
        assert coverage[engine] == pytest.approx(100.0 * len(cells) / 300**2)
        path = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        assert 2.0 < path < 3.0  # 2 s at (0.6 + 0.4) / 2 · 3 m/s = 1.5 m/s, less the start
        # a continuous path visits at least one box per box width it spans, and the samples
        # (1.5 cm apart, the boxes 3.3 cm) at most one new box each
        assert np.ptp(xy, axis=0).max() / box <= len(cells) <= len(xy)
    assert coverage["mujoco"] == pytest.approx(coverage["pybullet"], rel=0.15)


def test_missing_mujoco_says_how_to_install(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install gso-torch\[mujoco\]"):
        Armband(engine="mujoco")
    assert "gso-torch[mujoco]" in INSTALL_HINT


def test_mujoco_is_imported_only_for_engine_mujoco() -> None:
    import subprocess

    code = (
        "import sys, sims.robots, sims.gym_env; sims.gym_env.register_envs(); "
        "r = sims.robots.Armband(segments=5); r.reset(); assert 'mujoco' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("integrator", ["implicit", "implicitfast", "RK4", "Euler"])
def test_integrators(integrator: str) -> None:
    robot = MujocoArmband(segments=5, integrator=integrator)
    robot.reset(seed=0)
    robot.step(np.zeros((1, 5)))
    assert robot.backend.integrator == integrator
    robot.close()


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("kind", [Armband, TwoWheeled])
def test_bad_integrator(kind: type) -> None:
    with pytest.raises(ValueError, match="integrator"):
        kind(engine="mujoco", integrator="verlet")


# ---------------------------------------------------------------- guided protocol (Fig. 5 set-up)
def run_guided(k: int, seconds: float, seed: int = 0, batch: int = 2, m: int = 13) -> dict:
    """SeMoX + cross-motor coupling (γ 0.003) on MuJoCo ARMBAND; robot b has noise seed seed + b.

    Returns the speed series [T/10, B] (every 0.1 s), the worst closure gap and the onset
    (``time_to_start``, 10-s window, 0.2 m/s) of each robot in the guided direction.
    """
    from gso_torch import GuidedAgent, SeMoX
    from gso_torch.teachers import CrossMotorTeacher
    from sims.metrics import time_to_start

    torch.manual_seed(seed)
    robot = MujocoArmband(segments=m, batch_size=batch)
    ctrl = SeMoX(m, m, c_init=0.5, gamma_cont=0.005, gamma_teach=0.003, batch_size=batch)
    agent = GuidedAgent(ctrl, CrossMotorTeacher(m, k=k, threshold=0.4))
    x = robot.reset(seed=seed)
    vs, gap = [], 0.0
    with torch.no_grad():
        for t in range(int(round(seconds / 0.01))):
            x = robot.step(agent.step(x))
            if t % 10 == 0:
                s = robot.state()
                vs.append(s.v.copy())
                gap = max(gap, float(s.closure_gap.max()))
    robot.close()
    v = np.array(vs)
    direction = 2 * k - 1
    onset = [time_to_start(v[:, b], 0.1, direction) for b in range(batch)]
    return {"v": v, "gap": gap, "onset": onset, "direction": direction}


def test_guided_smoke() -> None:
    r = run_guided(1, 10.0)
    assert np.all(np.isfinite(r["v"])) and r["gap"] < 0.05
    assert r["v"].shape == (100, 2)


@pytest.mark.slow
@pytest.mark.parametrize("k", [1, 0])
def test_guided_rolls_the_way_k_says(k: int) -> None:
    r = run_guided(k, 600.0)
    late = r["v"][-2000:].mean(axis=0)  # the last 200 s
    print(f"k={k}: mean v last 200 s {late}, onset {r['onset']}, worst gap {r['gap']:.4f}")
    assert r["gap"] < 0.05
    assert np.all(r["direction"] * late > 0.1), late
