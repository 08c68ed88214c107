"""Tests of the PyBullet robots (issue 3): behaviour, batching, determinism, input checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sims.robots import (
    FORWARD_WAVE_D,
    Armband,
    RobotState,
    TwoWheeled,
    armband_description,
)
from sims.robots.arena import ArenaSpec, obstacle_layout
from sims.robots.armband import _quat_to_mats


def wave(m: int, t: int, f: float, d: int) -> np.ndarray:
    """Open-loop travelling wave of wave number 2: y_i = sin(2π f t − 4π i D / m)."""
    i = np.arange(m)
    return np.sin(2 * math.pi * f * t * 0.01 - 4 * math.pi * i * d / m)


def run_wave(m: int, f: float, d: int, seconds: float, batch: int = 1) -> dict:
    """Drive ARMBAND open loop; return mean v (after 3 s), worst gap, COM height range, tilt."""
    robot = Armband(segments=m, batch_size=batch)
    robot.reset(seed=0)
    vs, gaps, zs, tilts = [], [], [], []
    for t in range(int(seconds / 0.01)):
        x = robot.step(np.repeat(wave(m, t, f, d)[None], batch, axis=0))
        if t % 10 == 0:
            s = robot.state()
            gaps.append(s.closure_gap.max())
            if t >= 300:  # after the start-up sag
                vs.append(s.v)
                zs.append(s.com[:, 2])
            rot = _quat_to_mats(s.link_poses[:, :, 3:])
            tilts.append(np.abs(rot[:, :, 2, 1].mean(axis=1)).max())  # ring axis' z component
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
    assert sign * r["v"] > 0.2, r  # rolls in the wave's direction
    assert r["gap"] < 0.05, r  # ring intact
    assert 0.1 < r["zmin"] and r["zmax"] < 2.0, r  # no collapse through the floor, no flight
    assert r["tilt"] < 0.5, r  # axis stays near horizontal: upright


# ---------------------------------------------------------------- ARMBAND behaviour
@pytest.mark.parametrize("d", [1, -1])
def test_armband_13_wave_rolls_both_ways(d: int) -> None:
    check_rolling(run_wave(13, 0.5, d, 20.0), d)


@pytest.mark.parametrize("d", [1, -1])
def test_armband_40_wave_rolls_both_ways(d: int) -> None:
    check_rolling(run_wave(40, 0.25, d, 12.0), d)


@pytest.mark.slow
@pytest.mark.parametrize("m", [13, 40])
@pytest.mark.parametrize("d", [1, -1])
def test_armband_wave_30_minutes(m: int, d: int) -> None:
    check_rolling(run_wave(m, 0.25, d, 1800.0), d)


@pytest.mark.parametrize("m", [6, 64])
def test_armband_small_and_large_build_and_run(m: int) -> None:
    robot = Armband(segments=m)
    x = robot.reset(seed=1)
    assert x.shape == (1, m) and x.dtype == torch.float64
    for t in range(100):
        x = robot.step(wave(m, t, 0.25, 1)[None])
    s = robot.state()
    assert torch.isfinite(x).all() and s.closure_gap[0] < 0.05
    assert s.link_poses.shape == (1, m, 7)
    robot.close()


def run_chatter(seconds: float) -> float:
    robot = Armband(segments=13)
    robot.reset(seed=3)
    rng = np.random.default_rng(0)
    worst = 0.0
    for t in range(int(seconds / 0.01)):
        robot.step(rng.uniform(-1.0, 1.0, (1, 13)))
        if t % 10 == 0:
            s = robot.state()
            worst = max(worst, float(s.closure_gap[0]))
            assert np.all(np.isfinite(s.com)) and s.com[0, 2] < 2.0
    robot.close()
    return worst


def test_armband_chatter_keeps_ring_intact() -> None:
    assert run_chatter(10.0) < 0.05


@pytest.mark.slow
def test_armband_chatter_10_minutes() -> None:
    assert run_chatter(600.0) < 0.05


def test_armband_rest_sags() -> None:
    robot = Armband(segments=13, wiring=False)
    robot.reset(seed=0)
    z0 = robot.state().com[0, 2]
    for _ in range(300):
        robot.step(np.zeros((1, 13)))
    z = robot.state().com[0, 2]
    assert 0.8 < z0 < 0.95 and 0.15 < z < 0.6
    robot.close()


# ---------------------------------------------------------------- maps, sensors, wiring
@settings(max_examples=50, deadline=None)
@given(st.integers(3, 64), st.floats(-1.0, 1.0))
def test_servo_target_sensor_round_trip(m: int, y: float) -> None:
    sv = armband_description(m).servo_spec
    assert sv.sensor(sv.target(y)) == pytest.approx(y, abs=1e-12)
    assert sv.target(-1.0) == pytest.approx(-2 * math.pi / m)
    assert sv.target(1.0) == pytest.approx(math.pi / 3)


def test_armband_sensors_in_range_and_wiring() -> None:
    robot = Armband(segments=13, efference_weight=0.75, sensor_noise=0.05)
    robot.reset(seed=0)
    rng = np.random.default_rng(1)
    y = rng.uniform(-1, 1, (1, 13))
    for _ in range(200):
        x = robot.step(y).numpy()
        s = robot.sensors()
        assert np.all(np.abs(s) <= 1.0)
        assert np.all(np.abs(x) <= 1.0 + 0.25 * 0.05 * 5)
        y = rng.uniform(-1, 1, (1, 13))
    # bare wiring: x is exactly the scaled sensor
    bare = Armband(segments=13, wiring=False)
    bare.reset(seed=0)
    x = bare.step(np.zeros((1, 13))).numpy()
    np.testing.assert_array_equal(x, bare.sensors())
    robot.close()
    bare.close()


def test_efference_copy_weight() -> None:
    robot = Armband(segments=13, efference_weight=0.75, sensor_noise=0.0)
    robot.reset(seed=0)
    y = np.full((1, 13), 0.5)
    x = robot.step(y).numpy()
    np.testing.assert_allclose(x, 0.75 * y + 0.25 * robot.sensors(), atol=1e-15)
    robot.close()


# ---------------------------------------------------------------- batching and determinism
def test_armband_batched_equals_looped() -> None:
    steps, m, bsz, seed = 150, 13, 3, 5
    rng = np.random.default_rng(2)
    ys = rng.uniform(-1, 1, (steps, bsz, m))
    batch = Armband(segments=m, batch_size=bsz)
    xb = [batch.reset(seed=seed)]
    xb += [batch.step(ys[t]) for t in range(steps)]
    sb = batch.state()
    batch.close()
    for b in range(bsz):
        single = Armband(segments=m, lane_offset=b)  # same world position: bitwise equal
        xs = [single.reset(seed=seed + b)]
        xs += [single.step(ys[t, b][None]) for t in range(steps)]
        ss = single.state()
        single.close()
        np.testing.assert_array_equal(torch.stack(xs)[:, 0].numpy(), torch.stack(xb)[:, b].numpy())
        np.testing.assert_array_equal(ss.v, sb.v[b : b + 1])
        np.testing.assert_array_equal(ss.link_poses[0], sb.link_poses[b])
    # at another world position only round-off differs at first (then chaos amplifies it)
    single = Armband(segments=m)
    xs = [single.reset(seed=seed + 1)] + [single.step(ys[t, 1][None]) for t in range(20)]
    np.testing.assert_allclose(
        torch.stack(xs)[:, 0].numpy(), torch.stack(xb)[:21, 1].numpy(), atol=1e-9
    )
    single.close()


def test_same_seed_identical_and_reset_rebuilds() -> None:
    def rollout(robot) -> tuple[np.ndarray, RobotState]:
        xs = [robot.reset(seed=11).numpy()]
        for t in range(100):
            xs.append(robot.step(wave(13, t, 0.5, 1)[None]).numpy())
        return np.stack(xs), robot.state()

    robot = Armband(segments=13)
    a, sa = rollout(robot)
    b, sb = rollout(robot)  # the same object: reset rebuilds the world
    other = Armband(segments=13)
    c, sc = rollout(other)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(sa.link_poses, sb.link_poses)
    np.testing.assert_array_equal(sa.link_poses, sc.link_poses)
    robot.close()
    other.close()


def test_physics_state_round_trip() -> None:
    robot = Armband(segments=13)
    robot.reset(seed=0)
    for t in range(20):
        robot.step(wave(13, t, 0.5, 1)[None])
    snap = robot.get_physics_state()
    xa = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    robot.set_physics_state(snap)
    xb = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    np.testing.assert_allclose(np.stack(xa), np.stack(xb), atol=1e-9)
    robot.close()


def test_state_fields_and_attributes() -> None:
    robot = Armband(segments=13, batch_size=2)
    robot.reset(seed=0)
    s = robot.state()
    assert s.com.shape == (2, 3) and s.com_vel.shape == (2, 3)
    assert s.v.shape == s.omega_z.shape == s.heading.shape == s.closure_gap.shape == (2,)
    assert robot.n_sensors == robot.n_motors == 13
    assert robot.control_dt == 0.01 and robot.segment_length == 0.4
    assert robot.arena_bounds is None and robot.description.segments == 13
    # positions are relative to each robot's lane: both robots start at the same coordinates
    np.testing.assert_allclose(s.com[0], s.com[1], atol=1e-9)
    np.testing.assert_allclose(robot.origins[1] - robot.origins[0], [0.0, robot.lane_spacing, 0.0])
    robot.close()


# ---------------------------------------------------------------- TWOWHEELED
def drive(robot: TwoWheeled, y: list[float], steps: int) -> tuple[np.ndarray, RobotState]:
    x = robot.reset(seed=0)
    for _ in range(steps):
        x = robot.step(np.array([y]))
    return x.numpy(), robot.state()


def test_twowheeled_straight_and_turn() -> None:
    robot = TwoWheeled(arena="plane", wiring=False)
    x, s = drive(robot, [0.5, 0.5], 200)
    assert s.v[0] == pytest.approx(0.5 * 12 * 0.25, rel=0.05)
    assert abs(s.heading[0]) < 0.05 and abs(s.com[0, 1]) < 0.1 and s.com[0, 0] > 2.0
    np.testing.assert_allclose(x, [[0.5, 0.5]], atol=0.02)  # sensors = wheel speed / 12
    x, s = drive(robot, [-0.5, -0.5], 200)
    assert s.v[0] < -1.0 and s.com[0, 0] < -2.0
    x, s = drive(robot, [0.5, -0.5], 100)
    assert s.omega_z[0] < -2.0 and np.hypot(*s.com[0, :2]) < 0.3  # turns on the spot
    x, s = drive(robot, [-0.5, 0.5], 100)
    assert s.omega_z[0] > 2.0
    robot.close()


def test_twowheeled_stops_at_wall() -> None:
    robot = TwoWheeled(arena="obstacles", n_obstacles=0, arena_size=6.0, wiring=False)
    x, s = drive(robot, [1.0, 1.0], 600)
    inner = robot.arena_bounds[1]
    assert s.com[0, 0] < inner - 0.2  # body against the wall, not through it
    assert s.com[0, 0] > inner - 1.0
    assert abs(s.v[0]) < 0.2
    robot.close()


def test_twowheeled_batched_equals_looped() -> None:
    steps, bsz = 100, 2
    rng = np.random.default_rng(0)
    ys = rng.uniform(-1, 1, (steps, bsz, 2))
    batch = TwoWheeled(batch_size=bsz)
    xb = [batch.reset(seed=3)] + [batch.step(ys[t]) for t in range(steps)]
    for b in range(bsz):
        single = TwoWheeled(lane_offset=b)
        xs = [single.reset(seed=3 + b)] + [single.step(ys[t, b][None]) for t in range(steps)]
        np.testing.assert_array_equal(torch.stack(xs)[:, 0].numpy(), torch.stack(xb)[:, b].numpy())
        single.close()
    batch.close()


def test_obstacle_layout_seeded() -> None:
    a = obstacle_layout(ArenaSpec(obstacle_seed=1))
    b = obstacle_layout(ArenaSpec(obstacle_seed=1))
    c = obstacle_layout(ArenaSpec(obstacle_seed=2))
    assert a == b and a != c and len(a) == 15
    for o in a:
        assert abs(o.x) + o.hx <= 4.0 + 1e-9 and abs(o.y) + o.hy <= 4.0 + 1e-9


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
    ],
)
def test_armband_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        Armband(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"arena": "maze"}, "arena"),
        ({"arena_size": 0.5}, "arena_size"),
        ({"n_obstacles": -1}, "n_obstacles"),
        ({"max_wheel_speed": 0.0}, "max_wheel_speed"),
        ({"noise": "pink"}, "noise"),
    ],
)
def test_twowheeled_bad_arguments(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        TwoWheeled(**kwargs)


def test_bad_motor_vectors() -> None:
    robot = Armband(segments=5)
    robot.reset(seed=0)
    with pytest.raises(ValueError, match="y"):
        robot.step(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="NaN"):
        robot.step(np.full((1, 5), np.nan))
    x = robot.step(torch.full((1, 5), 3.0))  # out of range: clipped, accepted
    assert torch.isfinite(x).all()
    robot.close()
    tw = TwoWheeled(arena="plane")
    tw.reset(seed=0)
    with pytest.raises(ValueError, match="y"):
        tw.step(np.zeros(3))
    tw.close()


def test_too_many_obstacles() -> None:
    robot = TwoWheeled(arena_size=3.0, n_obstacles=50)
    with pytest.raises(ValueError, match="n_obstacles"):
        robot.reset(seed=0)
    robot.close()


def test_speed_cap_limits_link_speeds() -> None:
    robot = Armband(segments=13, speed_cap=10.0)
    robot.reset(seed=0)
    robot.client.resetBaseVelocity(robot._bodies[0], [30.0, 0.0, 5.0], [0.0, 20.0, 0.0])
    robot.step(np.zeros((1, 13)))
    assert robot.speed_cap_hits >= 1
    assert robot.link_speeds().max() <= 10.0 + 1e-9
    free = Armband(segments=13, speed_cap=None)
    free.reset(seed=0)
    free.client.resetBaseVelocity(free._bodies[0], [30.0, 0.0, 5.0], [0.0, 20.0, 0.0])
    free.step(np.zeros((1, 13)))
    assert free.link_speeds().max() > 10.0
    robot.close()
    free.close()


@pytest.mark.parametrize(("name", "cls"), [("armband", Armband), ("twowheeled", TwoWheeled)])
def test_configs_match_constructors(name: str, cls: type) -> None:
    import dataclasses
    import inspect
    from pathlib import Path

    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from sims.robots.configs import ArmbandConfig, TwoWheeledConfig

    schema = ArmbandConfig if name == "armband" else TwoWheeledConfig
    yaml = OmegaConf.load(Path(__file__).parent.parent / "conf" / "robot" / f"{name}.yaml")
    params = set(inspect.signature(cls.__init__).parameters) - {"self"}
    factory = {"_target_", "engine"}  # the engine factory's keys (sims.robots.engines)
    assert yaml.engine == "pybullet"
    assert set(yaml.keys()) - factory == params
    assert {f.name for f in dataclasses.fields(schema)} - factory == params
    for f in dataclasses.fields(schema):  # same defaults in schema, yaml and constructor
        if f.name not in factory:
            assert yaml[f.name] == f.default == inspect.signature(cls).parameters[f.name].default
    robot = instantiate(OmegaConf.merge(OmegaConf.structured(schema), yaml))
    assert isinstance(robot, cls)
    robot.close()
