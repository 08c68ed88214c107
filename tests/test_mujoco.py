"""Tests of the MuJoCo robots (issue 8): the PyBullet robots' guards, cross-engine agreement,
the guided protocol, rendering, configs. Skipped as a whole without ``mujoco``."""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering
pytest.importorskip("mujoco")

from sims.robots import FORWARD_WAVE_D, Armband, RobotState, armband_description  # noqa: E402
from sims.robots.armband import _quat_to_mats  # noqa: E402
from sims.robots.mujoco import (  # noqa: E402
    INSTALL_HINT,
    MujocoArmband,
    MujocoTwoWheeled,
    make_robot,
    rasterise_poses,
    render_frame,
)

# ---------------------------------------------------------------- helpers (as tests/test_robots.py)


def wave(m: int, t: int, f: float, d: int) -> np.ndarray:
    """Open-loop travelling wave of wave number 2: y_i = sin(2π f t − 4π i D / m)."""
    i = np.arange(m)
    return np.sin(2 * math.pi * f * t * 0.01 - 4 * math.pi * i * d / m)


def run_wave(m: int, f: float, d: int, seconds: float, cls=MujocoArmband, batch: int = 1) -> dict:
    """Drive ARMBAND open loop; mean v (after 3 s), worst gap, COM height range, worst tilt."""
    robot = cls(segments=m, batch_size=batch)
    robot.reset(seed=0)
    vs, gaps, zs, tilts = [], [], [], []
    for t in range(int(seconds / 0.01)):
        x = robot.step(np.repeat(wave(m, t, f, d)[None], batch, axis=0))
        if t % 10 == 0:
            s = robot.state()
            gaps.append(s.closure_gap.max())
            if t >= 300:
                vs.append(s.v)
                zs.append(s.com[:, 2])
            rot = _quat_to_mats(s.link_poses[:, :, 3:])
            tilts.append(np.abs(rot[:, :, 2, 1].mean(axis=1)).max())
            assert torch.isfinite(x).all()
    robot.close()
    return {
        "v": float(np.mean(vs)),
        "gap": float(max(gaps)),
        "zmin": float(np.min(zs)),
        "zmax": float(np.max(zs)),
        "tilt": float(max(tilts)),
    }


def check_rolling(r: dict, d: int) -> None:
    sign = 1.0 if d == FORWARD_WAVE_D else -1.0
    assert sign * r["v"] > 0.2, r
    assert r["gap"] < 0.05, r
    assert 0.1 < r["zmin"] and r["zmax"] < 2.0, r
    assert r["tilt"] < 0.5, r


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
    model = robot.model
    sv = armband_description(m).servo_spec  # m-scaled servo
    assert model.nu == 2 * m and model.neq == 2
    np.testing.assert_allclose(model.actuator_gainprm[:, 0], sv.kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 1], -sv.kp)
    np.testing.assert_allclose(model.actuator_biasprm[:, 2], -sv.kp * sv.kd)
    np.testing.assert_allclose(model.actuator_forcerange, [[-sv.max_torque, sv.max_torque]] * 2 * m)
    np.testing.assert_allclose(model.jnt_range[1 : m + 1], [[sv.stop_low, sv.stop_high]] * m)
    total = robot.description.plate.mass * m
    assert model.body_subtreemass[1] == pytest.approx(total)
    assert model.opt.timestep == {13: 0.005, 40: 0.0025}[m]
    assert robot.physics.substeps == {13: 2, 40: 4}[m]
    x = robot.reset(seed=0)
    s = robot.state()
    assert s.closure_gap.max() < 1e-9  # built closed
    assert s.com[0, 2] == pytest.approx(robot.description.circumradius, abs=0.05)
    assert x.shape == (2, m)
    robot.close()


# ---------------------------------------------------------------- cross-engine agreement
#: PyBullet's ring rolls 5–13 % faster with D = +1 than with D = −1; MuJoCo's is symmetric (it rolls
#: without slip) and matches the slower direction: measured in docs/mujoco.md.
_PB_FAST = pytest.mark.xfail(
    reason="PyBullet's D=+1 at 0.5 Hz is 13 % faster than its own D=-1 and than MuJoCo "
    "(docs/mujoco.md); agreement 14–15 %",
    strict=False,
)


@pytest.mark.parametrize(
    ("f", "d"),
    [(0.25, 1), (0.25, -1), pytest.param(0.5, 1, marks=_PB_FAST), (0.5, -1)],
)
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


# ---------------------------------------------------------------- ARMBAND behaviour
@pytest.mark.parametrize("d", [1, -1])
def test_armband_13_wave_rolls_both_ways(d: int) -> None:
    check_rolling(run_wave(13, 0.5, d, 20.0), d)


@pytest.mark.parametrize("d", [1, -1])
def test_armband_40_wave_rolls_both_ways(d: int) -> None:
    check_rolling(run_wave(40, 0.25, d, 15.0), d)


@pytest.mark.slow
@pytest.mark.parametrize("m", [13, 40])
@pytest.mark.parametrize("d", [1, -1])
def test_armband_wave_30_minutes(m: int, d: int) -> None:
    check_rolling(run_wave(m, 0.25, d, 1800.0), d)


@pytest.mark.parametrize("m", [3, 6, 64])
def test_armband_small_and_large_build_and_run(m: int) -> None:
    robot = MujocoArmband(segments=m)
    x = robot.reset(seed=1)
    assert x.shape == (1, m) and x.dtype == torch.float64
    for t in range(100):
        x = robot.step(wave(m, t, 0.25, 1)[None])
    s = robot.state()
    assert torch.isfinite(x).all() and s.closure_gap[0] < 0.05
    assert s.link_poses.shape == (1, m, 7)
    robot.close()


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


@pytest.mark.parametrize("m", [13, 40])
def test_armband_chatter_keeps_ring_intact(m: int) -> None:
    assert run_chatter(10.0, m) < 0.05


@pytest.mark.slow
def test_armband_chatter_10_minutes() -> None:
    assert run_chatter(600.0) < 0.05


def test_armband_rest_sags() -> None:
    robot = MujocoArmband(segments=13, wiring=False)
    robot.reset(seed=0)
    z0 = robot.state().com[0, 2]
    for _ in range(300):
        robot.step(np.zeros((1, 13)))
    z = robot.state().com[0, 2]
    assert 0.8 < z0 < 0.95 and 0.15 < z < 0.6
    robot.close()


# ---------------------------------------------------------------- sensors and wiring
def test_armband_sensors_in_range_and_wiring() -> None:
    robot = MujocoArmband(segments=13, efference_weight=0.75, sensor_noise=0.05)
    robot.reset(seed=0)
    rng = np.random.default_rng(1)
    y = rng.uniform(-1, 1, (1, 13))
    for _ in range(200):
        x = robot.step(y).numpy()
        s = robot.sensors()
        assert np.all(np.abs(s) <= 1.0)
        assert np.all(np.abs(x) <= 1.0 + 0.25 * 0.05 * 5)
        y = rng.uniform(-1, 1, (1, 13))
    bare = MujocoArmband(segments=13, wiring=False)
    bare.reset(seed=0)
    x = bare.step(np.zeros((1, 13))).numpy()
    np.testing.assert_array_equal(x, bare.sensors())
    robot.close()
    bare.close()


def test_efference_copy_weight_and_noise_same_as_pybullet() -> None:
    robot = MujocoArmband(segments=13, efference_weight=0.75, sensor_noise=0.0)
    robot.reset(seed=0)
    y = np.full((1, 13), 0.5)
    x = robot.step(y).numpy()
    np.testing.assert_allclose(x, 0.75 * y + 0.25 * robot.sensors(), atol=1e-15)
    robot.close()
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


# ---------------------------------------------------------------- batching and determinism
def test_armband_batched_equals_looped() -> None:
    """Robot b of a batch vs a single robot in lane b: equal to round-off at first, then chaos.

    Unlike PyBullet's, MuJoCo's constraint solver (Newton, one problem per island) does not give
    bit-identical numbers in a larger model: the first step already differs by ~1e-9
    (docs/mujoco.md). The wiring noise, which depends only on the seed, is bit-identical.
    """
    steps, m, bsz, seed = 20, 13, 3, 5
    rng = np.random.default_rng(2)
    ys = rng.uniform(-1, 1, (steps, bsz, m))
    batch = MujocoArmband(segments=m, batch_size=bsz)
    xb = [batch.reset(seed=seed)] + [batch.step(ys[t]) for t in range(steps)]
    sb = batch.state()
    batch.close()
    for b in range(bsz):
        single = MujocoArmband(segments=m, lane_offset=b)
        xs = [single.reset(seed=seed + b)] + [single.step(ys[t, b][None]) for t in range(steps)]
        ss = single.state()
        single.close()
        np.testing.assert_allclose(
            torch.stack(xs)[:, 0].numpy(), torch.stack(xb)[:, b].numpy(), atol=1e-6
        )
        np.testing.assert_allclose(ss.v, sb.v[b : b + 1], atol=1e-6)
        np.testing.assert_allclose(ss.link_poses[0], sb.link_poses[b], atol=1e-6)
    # the robots of a batch are independent: robot 0 alone in a batch of 1 or of 3 (bare wiring)
    a = MujocoArmband(segments=m, batch_size=3, wiring=False)
    a.reset(seed=0)
    ya = np.zeros((3, m))
    ya[0] = ys[0, 0]
    for _ in range(10):
        xa = a.step(ya)
    one = MujocoArmband(segments=m, wiring=False)
    one.reset(seed=0)
    for _ in range(10):
        x1 = one.step(ya[:1])
    np.testing.assert_allclose(xa[:1].numpy(), x1.numpy(), atol=1e-6)
    a.close()
    one.close()


def test_same_seed_identical_and_reset_rebuilds() -> None:
    def rollout(robot) -> tuple[np.ndarray, RobotState]:
        xs = [robot.reset(seed=11).numpy()]
        for t in range(100):
            xs.append(robot.step(wave(13, t, 0.5, 1)[None]).numpy())
        return np.stack(xs), robot.state()

    robot = MujocoArmband(segments=13)
    a, sa = rollout(robot)
    b, sb = rollout(robot)
    other = MujocoArmband(segments=13)
    c, sc = rollout(other)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(sa.link_poses, sb.link_poses)
    np.testing.assert_array_equal(sa.link_poses, sc.link_poses)
    robot.close()
    other.close()


def test_physics_state_round_trip() -> None:
    robot = MujocoArmband(segments=13)
    robot.reset(seed=0)
    for t in range(20):
        robot.step(wave(13, t, 0.5, 1)[None])
    snap = robot.get_physics_state()
    xa = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    robot.set_physics_state(snap)
    xb = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    np.testing.assert_array_equal(np.stack(xa), np.stack(xb))
    robot.close()


def test_state_fields_and_attributes() -> None:
    robot = MujocoArmband(segments=13, batch_size=2)
    robot.reset(seed=0)
    s = robot.state()
    assert s.com.shape == (2, 3) and s.com_vel.shape == (2, 3)
    assert s.v.shape == s.omega_z.shape == s.heading.shape == s.closure_gap.shape == (2,)
    assert s.link_poses.shape == (2, 13, 7)
    assert robot.n_sensors == robot.n_motors == 13 and robot.batch_size == 2
    assert robot.control_dt == 0.01 and robot.segment_length == 0.4
    assert robot.arena_bounds is None and robot.description.segments == 13
    np.testing.assert_allclose(np.linalg.norm(s.link_poses[:, :, 3:], axis=2), 1.0)
    robot.close()
    robot.close()  # idempotent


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


def test_twowheeled_straight_and_turn() -> None:
    robot = MujocoTwoWheeled(arena="plane", wiring=False)
    x, s = drive(robot, [0.5, 0.5], 200)
    assert s.v[0] == pytest.approx(0.5 * 12 * 0.25, rel=0.05)
    assert abs(s.heading[0]) < 0.05 and abs(s.com[0, 1]) < 0.1 and s.com[0, 0] > 2.0
    np.testing.assert_allclose(x, [[0.5, 0.5]], atol=0.02)
    x, s = drive(robot, [-0.5, -0.5], 200)
    assert s.v[0] < -1.0 and s.com[0, 0] < -2.0
    x, s = drive(robot, [0.5, -0.5], 100)
    assert s.omega_z[0] < -2.0 and np.hypot(*s.com[0, :2]) < 0.3
    x, s = drive(robot, [-0.5, 0.5], 100)
    assert s.omega_z[0] > 2.0
    robot.close()


def test_twowheeled_stops_at_wall() -> None:
    robot = MujocoTwoWheeled(arena="obstacles", n_obstacles=0, arena_size=6.0, wiring=False)
    x, s = drive(robot, [1.0, 1.0], 600)
    inner = robot.arena_bounds[1]
    assert inner - 1.0 < s.com[0, 0] < inner - 0.2
    assert abs(s.v[0]) < 0.2
    robot.close()


def test_twowheeled_obstacles_block() -> None:
    robot = MujocoTwoWheeled(arena="obstacles", wiring=False)
    model = robot.model
    assert sum(n.startswith("a0_wall") for n in _geom_names(model)) == 4 + 15
    x, s = drive(robot, [1.0, 1.0], 1500)  # 15 s straight at 3 m/s: must stop at something
    lo, hi = robot.arena_bounds[0], robot.arena_bounds[1]
    assert lo < s.com[0, 0] < hi and lo < s.com[0, 1] < hi
    robot.close()


def _geom_names(model) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]


def test_twowheeled_batched_equals_looped() -> None:
    steps, bsz = 100, 2
    rng = np.random.default_rng(0)
    ys = rng.uniform(-1, 1, (steps, bsz, 2))
    batch = MujocoTwoWheeled(batch_size=bsz)
    xb = [batch.reset(seed=3)] + [batch.step(ys[t]) for t in range(steps)]
    for b in range(bsz):
        single = MujocoTwoWheeled(lane_offset=b)
        xs = [single.reset(seed=3 + b)] + [single.step(ys[t, b][None]) for t in range(steps)]
        np.testing.assert_allclose(
            torch.stack(xs)[:, 0].numpy(), torch.stack(xb)[:, b].numpy(), atol=1e-6
        )
        single.close()
    batch.close()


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
    frame = render_frame(robot, 1, width=160, height=120)
    assert robot.render_backend in ("mujoco", "raster")
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 5
    raster = rasterise_poses(robot.description, robot.state().link_poses[0], width=160, height=120)
    assert raster.shape == (120, 160, 3) and raster.std() > 5
    with pytest.raises(ValueError, match="b must"):
        render_frame(robot, 2)
    robot.close()
    tw = MujocoTwoWheeled(arena="obstacles")
    tw.reset(seed=0)
    assert render_frame(tw, width=64, height=48).std() > 5
    assert rasterise_poses(tw.description, tw.state().link_poses[0]).std() > 5
    tw.close()


def test_gym_env() -> None:
    from sims.robots.mujoco.gym_env import MujocoRobotEnv, register_mujoco_envs

    register_mujoco_envs()
    import gymnasium as gym

    env = gym.make("gso/MujocoArmband-v0", max_steps=5, render_mode="rgb_array", segments=7)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (7,)
    for _ in range(5):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert trunc and not term and np.isfinite(reward) and "v" in info
    assert env.render().std() > 0
    env.close()
    env2 = MujocoRobotEnv("twowheeled", max_steps=3, arena="plane")
    a, _ = env2.reset(seed=0)
    b, _ = env2.reset(seed=0)
    np.testing.assert_array_equal(a, b)
    env2.close()
    with pytest.raises(ValueError, match="robot"):
        MujocoRobotEnv("hexapod")


def test_metrics_on_mujoco_states() -> None:
    from sims.metrics import area_coverage, mean_velocity, time_to_start

    robot = MujocoArmband(segments=13)
    robot.reset(seed=0)
    vs = []
    for t in range(1000):
        robot.step(wave(13, t, 0.5, FORWARD_WAVE_D)[None])
        vs.append(robot.state().v[0])
    v = np.array(vs)
    assert mean_velocity(v) > 0.5
    assert time_to_start(v, 0.01, 1.0, threshold=0.2, window_s=2.0) is not None
    robot.close()
    tw = MujocoTwoWheeled(arena="obstacles")
    tw.reset(seed=0)
    xy = []
    for _ in range(200):
        tw.step(np.array([[0.6, 0.4]]))
        xy.append(tw.state().com[0, :2])
    assert area_coverage is not None and np.ptp(np.array(xy), axis=0).max() > 0.5
    tw.close()


def test_factory_and_hydra_configs(compose_cfg) -> None:
    from hydra.utils import instantiate

    assert isinstance(make_robot("armband", "mujoco", segments=5), MujocoArmband)
    assert isinstance(make_robot("armband", "pybullet", segments=5), Armband)
    with pytest.raises(ValueError, match="engine"):
        make_robot("armband", "ode")
    with pytest.raises(ValueError, match="kind"):
        make_robot("hexapod")
    # robot=armband robot.engine=... picks the engine through the factory
    for engine, cls in (("mujoco", MujocoArmband), ("pybullet", Armband)):
        cfg = compose_cfg("robot=armband", f"robot.engine={engine}", "robot.segments=5", hydra=False)
        robot = instantiate(cfg.robot, batch_size=2, _convert_="all")
        assert isinstance(robot, cls) and robot.batch_size == 2
        robot.close()
    cfg = compose_cfg("robot=twowheeled", "robot.engine=mujoco", hydra=False)
    robot = instantiate(cfg.robot, batch_size=1, _convert_="all")
    assert isinstance(robot, MujocoTwoWheeled)
    robot.close()
    for name, cls in (("armband_mujoco", MujocoArmband), ("twowheeled_mujoco", MujocoTwoWheeled)):
        cfg = compose_cfg(f"robot={name}", hydra=False)
        robot = instantiate(cfg.robot, batch_size=2, _convert_="all")
        assert isinstance(robot, cls) and robot.batch_size == 2
        robot.reset(seed=0)
        robot.step(np.zeros((2, robot.n_motors)))
        robot.close()


def test_same_parameters_and_config_keys_as_pybullet() -> None:
    import inspect
    from pathlib import Path

    import yaml

    from sims.robots import TwoWheeled

    conf = Path(__file__).resolve().parent.parent / "conf" / "robot"
    for pb_cls, mj_cls, name in (
        (Armband, MujocoArmband, "armband"),
        (TwoWheeled, MujocoTwoWheeled, "twowheeled"),
    ):
        pb = inspect.signature(pb_cls).parameters
        mj = inspect.signature(mj_cls).parameters
        assert set(pb) <= set(mj) and set(mj) - set(pb) == {"integrator"}
        for key, par in pb.items():
            assert mj[key].default == par.default, key
        a = yaml.safe_load((conf / f"{name}.yaml").read_text())
        b = yaml.safe_load((conf / f"{name}_mujoco.yaml").read_text())
        assert b["_target_"] == f"sims.robots.mujoco.{mj_cls.__name__}"
        assert a["engine"] == "pybullet"  # robot.engine=mujoco switches the shared config
        assert set(a) - {"physics_dt", "engine"} <= set(b) and set(b) - set(a) == {"integrator"}


def test_missing_mujoco_says_how_to_install(monkeypatch) -> None:
    from sims.robots.mujoco import _engine

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install gso-torch\[mujoco\]"):
        _engine.require_mujoco()
    assert "gso-torch[mujoco]" in INSTALL_HINT


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"segments": 2}, "segments"),
        ({"segments": 13.5}, "segments"),
        ({"batch_size": 0}, "batch_size"),
        ({"physics_dt": 0.003}, "physics_dt"),
        ({"efference_weight": 1.0}, "efference_weight"),
        ({"sensor_noise": -0.1}, "sensor_noise"),
        ({"servo_kp": 0.0}, "servo_kp"),
        ({"speed_cap": -1.0}, "speed_cap"),
        ({"integrator": "verlet"}, "integrator"),
        ({"lane_spacing": 1.0}, "lane_spacing"),
    ],
)
def test_armband_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        MujocoArmband(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"arena": "maze"}, "arena"),
        ({"arena_size": 0.5}, "arena_size"),
        ({"n_obstacles": -1}, "n_obstacles"),
        ({"max_wheel_speed": 0.0}, "max_wheel_speed"),
        ({"noise": "pink"}, "noise"),
        ({"integrator": "verlet"}, "integrator"),
    ],
)
def test_twowheeled_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        MujocoTwoWheeled(**kwargs)


def test_bad_motor_vectors() -> None:
    robot = MujocoArmband(segments=5)
    with pytest.raises(RuntimeError, match="reset"):
        robot.step(np.zeros((1, 5)))
    robot.reset(seed=0)
    with pytest.raises(ValueError, match="y"):
        robot.step(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="NaN"):
        robot.step(np.full((1, 5), np.nan))
    with pytest.raises(ValueError, match="seed"):
        robot.reset(seed=-1)
    x = robot.step(torch.full((1, 5), 3.0))
    assert torch.isfinite(x).all()
    robot.close()
    tw = MujocoTwoWheeled(arena="plane")
    tw.reset(seed=0)
    with pytest.raises(ValueError, match="y"):
        tw.step(np.zeros(3))
    tw.close()


def test_too_many_obstacles() -> None:
    robot = MujocoTwoWheeled(arena_size=3.0, n_obstacles=50)
    with pytest.raises(ValueError, match="n_obstacles"):
        robot.reset(seed=0)
    robot.close()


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
