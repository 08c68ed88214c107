"""Tests of the robots in every engine: behaviour, frames, batching, determinism, input checks.

One suite parametrised over the engine (and the robot kind where a test applies to both); MuJoCo
cases are skipped where ``mujoco`` is not installed. MuJoCo-only checks: tests/test_mujoco.py.
"""

from __future__ import annotations

import importlib.util
import math
import re

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from sims.robots import (
    FORWARD_WAVE_D,
    Armband,
    RobotLike,
    RobotState,
    TwoWheeled,
    armband_description,
    make_robot,
)
from sims.robots.arena import ArenaSpec, obstacle_layout
from sims.robots.base import quat_to_mats

HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None
ENGINES = [
    "pybullet",
    pytest.param("mujoco", marks=pytest.mark.skipif(not HAS_MUJOCO, reason="mujoco not installed")),
]
#: Robot b of a batch vs the same robot alone (same lane, seed + b), largest state difference over
#: 300 steps of random commands: PyBullet is bit-identical; MuJoCo's solver (one problem per
#: island) differs by round-off in a larger model, measured 6e-9 (ARMBAND m = 13), 2e-14 (TWOWHEELED).
BATCH_TOL = {"pybullet": 1e-9, "mujoco": 1e-7}


def wave(m: int, t: int, f: float, d: int) -> np.ndarray:
    """Open-loop travelling wave of wave number 2: y_i = sin(2π f t − 4π i D / m)."""
    i = np.arange(m)
    return np.sin(2 * math.pi * f * t * 0.01 - 4 * math.pi * i * d / m)


def run_wave(m: int, f: float, d: int, seconds: float, engine: str, batch: int = 1) -> dict:
    """Drive ARMBAND open loop; return mean v (after 3 s), worst gap, COM height range, tilt."""
    robot = Armband(segments=m, batch_size=batch, engine=engine)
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
            rot = quat_to_mats(s.link_poses[:, :, 3:])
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
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("d", [1, -1])
def test_armband_13_wave_rolls_both_ways(d: int, engine: str) -> None:
    check_rolling(run_wave(13, 0.5, d, 20.0, engine), d)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("d", [1, -1])
def test_armband_40_wave_rolls_both_ways(d: int, engine: str) -> None:
    check_rolling(run_wave(40, 0.25, d, 15.0, engine), d)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("m", [13, 40])
@pytest.mark.parametrize("d", [1, -1])
def test_armband_wave_30_minutes(m: int, d: int, engine: str) -> None:
    check_rolling(run_wave(m, 0.25, d, 1800.0, engine), d)


@pytest.mark.parametrize("engine", ENGINES)
def test_forward_wave_moves_towards_plus_x(engine: str) -> None:
    """The open-loop forward wave: v > 0 and the centre of mass moves to +x, frame and world."""
    robot = Armband(segments=13, engine=engine)
    robot.reset(seed=0)
    x0 = robot.state().com[0, 0]
    vs = []
    for t in range(1000):
        robot.step(wave(13, t, 0.5, FORWARD_WAVE_D)[None])
        vs.append(robot.state().v[0])
    s = robot.state()
    assert np.mean(vs[300:]) > 0.3 and s.com[0, 0] - x0 > 3.0
    assert abs(s.heading[0]) < 0.5  # heading is the forward direction: +x
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("m", [3, 6, 64])
def test_armband_small_and_large_build_and_run(m: int, engine: str) -> None:
    robot = Armband(segments=m, engine=engine)
    x = robot.reset(seed=1)
    assert x.shape == (1, m) and x.dtype == torch.float64
    for t in range(100):
        x = robot.step(wave(m, t, 0.25, 1)[None])
    s = robot.state()
    assert torch.isfinite(x).all() and s.closure_gap[0] < 0.05
    assert s.link_poses.shape == (1, m, 7)
    robot.close()


def run_chatter(seconds: float, engine: str, m: int = 13) -> float:
    robot = Armband(segments=m, engine=engine)
    robot.reset(seed=3)
    rng = np.random.default_rng(0)
    worst = 0.0
    top = max(2.0, robot.description.circumradius + 0.5)  # no flight
    for t in range(int(seconds / 0.01)):
        robot.step(rng.uniform(-1.0, 1.0, (1, m)))
        if t % 10 == 0:
            s = robot.state()
            worst = max(worst, float(s.closure_gap[0]))
            assert np.all(np.isfinite(s.com)) and s.com[0, 2] < top
    robot.close()
    return worst


@pytest.mark.parametrize("engine", ENGINES)
def test_armband_chatter_keeps_ring_intact(engine: str) -> None:
    assert run_chatter(10.0, engine) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_armband_chatter_10_minutes(engine: str) -> None:
    assert run_chatter(600.0, engine) < 0.05


@pytest.mark.parametrize("engine", ENGINES)
def test_armband_rest_sags(engine: str) -> None:
    robot = Armband(segments=13, wiring=False, engine=engine)
    robot.reset(seed=0)
    z0 = robot.state().com[0, 2]
    for _ in range(300):
        robot.step(np.zeros((1, 13)))
    z = robot.state().com[0, 2]
    assert 0.8 < z0 < 0.95 and 0.15 < z < 0.6
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_armband_has_no_handedness(engine: str) -> None:
    """The ring is mirror-symmetric: at rest (y = 0, 8 s) joint j mirrors joint m − 1 − j, and the
    small waves (amplitude 0.4, 0.5 Hz, where rolling starts) roll both ways alike
    (docs/fidelity.md: a chiral ring favoured one direction of guidance)."""
    robot = Armband(segments=13, wiring=False, engine=engine)
    robot.reset(seed=0)
    for _ in range(800):
        robot.step(np.zeros((1, 13)))
    q = robot.joint_angles()[0]
    np.testing.assert_allclose(q, q[::-1], atol=0.03)
    speeds = []
    for d in (1, -1):
        robot.reset(seed=0)
        vs = []
        for t in range(2000):
            robot.step(0.4 * wave(13, t, 0.5, d)[None])
            if t >= 1000:
                vs.append(robot.state().v[0])
        speeds.append(abs(float(np.mean(vs))))
    robot.close()
    assert min(speeds) > 1.0 and abs(speeds[0] - speeds[1]) < 0.1 * max(speeds), speeds


def test_pybullet_plate_boxes_at_the_plate_centres() -> None:
    """PyBullet places a link's shapes relative to its link frame (on the hinge): each plate's
    collision box must sit at the plate's centre of mass."""
    robot = Armband(segments=13, wiring=False)
    robot.reset(seed=0)
    robot.bare_step()
    c, body = robot.backend.client, robot.backend.bodies[0]
    for link in range(12):
        lo, hi = (np.array(a) for a in c.getAABB(body, link))
        np.testing.assert_allclose((lo + hi) / 2, c.getLinkState(body, link)[0], atol=1e-3)
    robot.close()


# ---------------------------------------------------------------- maps, sensors, wiring
@pytest.mark.parametrize("engine", ENGINES)
def test_armband_unclipped_sensors_report_past_the_target_range(engine: str) -> None:
    """At rest (y = 0, 3 s) the ring sags: its lowest joints bend past θmin, towards the stop. The
    clipped sensors read −1 there; the reference's unclipped ones (clip_sensors=False) read the
    angle through the same map, down to the stop's −1.19."""
    sv = armband_description(13).servo_spec
    reads = {}
    for clip in (True, False):
        robot = Armband(segments=13, wiring=False, engine=engine, clip_sensors=clip)
        robot.reset(seed=0)
        for _ in range(300):
            robot.step(np.zeros((1, 13)))
        q, reads[clip] = robot.joint_angles()[0], robot.sensors()[0]
        robot.close()
    assert q.min() < sv.theta_min  # the sag
    np.testing.assert_allclose(reads[False], [sv.sensor(a) for a in q], atol=1e-12)
    assert reads[False].min() < -1.0 and reads[False].min() >= sv.sensor(sv.stop_low) - 0.05
    assert reads[True].min() == -1.0
    with pytest.raises(ValueError, match="clip_sensors"):
        Armband(segments=13, clip_sensors="no")  # type: ignore[arg-type]


@settings(max_examples=50, deadline=None)
@given(st.integers(3, 64), st.floats(-1.0, 1.0))
def test_servo_target_sensor_round_trip(m: int, y: float) -> None:
    sv = armband_description(m).servo_spec
    assert sv.sensor(sv.target(y)) == pytest.approx(y, abs=1e-12)
    assert sv.target(-1.0) == pytest.approx(-2 * math.pi / m)
    assert sv.target(1.0) == pytest.approx(math.pi / 3)


@pytest.mark.parametrize("engine", ENGINES)
def test_armband_sensors_in_range_and_wiring(engine: str) -> None:
    """Under random motor values the sensors stay within the map of the hard stops (the default,
    unclipped like the reference's) or within [−1, 1] (clip_sensors=True), and the wired x within
    the efference copy's and the noise's share of that."""
    sv = armband_description(13).servo_spec
    past = 0.2  # rad the joints may press into the soft stops (measured 0.09 PyBullet, 0.12 MuJoCo)
    unclipped = (sv.sensor(sv.stop_low - past), sv.sensor(sv.stop_high + past))
    for clip, (lo, hi) in ((False, unclipped), (True, (-1.0, 1.0))):
        robot = Armband(engine=engine, segments=13, efference_weight=0.75, sensor_noise=0.05,
                        clip_sensors=clip)
        robot.reset(seed=0)
        rng = np.random.default_rng(1)
        y = rng.uniform(-1, 1, (1, 13))
        seen = []
        for _ in range(200):
            x = robot.step(y).numpy()
            s = robot.sensors()
            seen.append(s)
            assert lo <= s.min() and s.max() <= hi, (clip, s)
            assert np.all(np.abs(x) <= 0.75 + 0.25 * (max(-lo, hi) + 0.05 * 5))
            y = rng.uniform(-1, 1, (1, 13))
        robot.close()
        if not clip:
            assert np.abs(np.array(seen)).max() > 1.0  # random targets drive some joint past ±1
    # bare wiring: x is exactly the scaled sensor
    bare = Armband(engine=engine, segments=13, wiring=False)
    bare.reset(seed=0)
    x = bare.step(np.zeros((1, 13))).numpy()
    np.testing.assert_array_equal(x, bare.sensors())
    bare.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_efference_copy_weight(engine: str) -> None:
    robot = Armband(engine=engine, segments=13, efference_weight=0.75, sensor_noise=0.0)
    robot.reset(seed=0)
    y = np.full((1, 13), 0.5)
    x = robot.step(y).numpy()
    np.testing.assert_allclose(x, 0.75 * y + 0.25 * robot.sensors(), atol=1e-15)
    robot.close()


# ---------------------------------------------------------------- batching and determinism
KINDS = [("armband", {"segments": 13}), ("twowheeled", {})]


def _trajectory(robot, ys: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Sensor values [T+1, B, n] and states (com, v, heading) [T+1, B, 5] under commands ys."""
    xs = [robot.reset(seed=seed).numpy()]
    states = []
    for t in range(len(ys) + 1):
        s = robot.state()
        states.append(np.concatenate([s.com, s.v[:, None], s.heading[:, None]], axis=1))
        if t < len(ys):
            xs.append(robot.step(ys[t]).numpy())
    return np.stack(xs), np.stack(states)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(("kind", "kwargs"), KINDS)
def test_batched_equals_alone(kind: str, kwargs: dict, engine: str) -> None:
    """Robot b of a batch (seed s) = the same robot alone in lane b with seed s + b, and every
    robot of the batch starts at the same coordinates (its lane / arena centre)."""
    steps, bsz, seed = 300, 3, 5
    batch = make_robot(kind, engine, batch_size=bsz, **kwargs)
    ys = np.random.default_rng(2).uniform(-1, 1, (steps, bsz, batch.n_motors))
    xb, sb = _trajectory(batch, ys, seed)
    batch.close()
    np.testing.assert_allclose(sb[0], np.repeat(sb[0, :1], bsz, axis=0), atol=1e-12)
    assert np.abs(sb[0, :, :2]).max() < 1e-9  # centred on its own origin
    tol = BATCH_TOL[engine]
    for b in range(bsz):
        alone = make_robot(kind, engine, lane_offset=b, **kwargs)
        xs, ss = _trajectory(alone, ys[:, b : b + 1], seed + b)
        alone.close()
        np.testing.assert_allclose(ss[:, 0], sb[:, b], atol=tol, rtol=0)
        np.testing.assert_allclose(xs[:, 0], xb[:, b], atol=tol, rtol=0)


@pytest.mark.parametrize("engine", ENGINES)
def test_armband_batched_at_another_lane(engine: str) -> None:
    """A ring in another lane differs only by round-off: positions never depend on the lane."""
    steps, m = 300, 13
    ys = np.random.default_rng(2).uniform(-1, 1, (steps, 1, m))
    _, s0 = _trajectory(Armband(segments=m, engine=engine), ys, 1)
    _, s7 = _trajectory(Armband(segments=m, lane_offset=7, engine=engine), ys, 1)
    np.testing.assert_allclose(s0, s7, atol=1e-7, rtol=0)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(("kind", "kwargs"), KINDS)
def test_robots_satisfy_the_protocol(kind: str, kwargs: dict, engine: str) -> None:
    robot = make_robot(kind, engine, batch_size=2, **kwargs)
    assert isinstance(robot, RobotLike) and robot.engine == engine
    assert robot.origins.shape == (2, 3) and robot.control_dt == 0.01
    robot.close()
    robot.close()  # idempotent


@pytest.mark.parametrize("engine", ENGINES)
def test_same_seed_identical_and_reset_rebuilds(engine: str) -> None:
    def rollout(robot) -> tuple[np.ndarray, RobotState]:
        xs = [robot.reset(seed=11).numpy()]
        for t in range(100):
            xs.append(robot.step(wave(13, t, 0.5, 1)[None]).numpy())
        return np.stack(xs), robot.state()

    robot = Armband(engine=engine, segments=13)
    a, sa = rollout(robot)
    b, sb = rollout(robot)  # the same object: reset rebuilds the world
    other = Armband(engine=engine, segments=13)
    c, sc = rollout(other)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    np.testing.assert_array_equal(sa.link_poses, sb.link_poses)
    np.testing.assert_array_equal(sa.link_poses, sc.link_poses)
    robot.close()
    other.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_physics_state_round_trip(engine: str) -> None:
    robot = Armband(engine=engine, segments=13)
    robot.reset(seed=0)
    for t in range(20):
        robot.step(wave(13, t, 0.5, 1)[None])
    snap = robot.get_physics_state()
    xa = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    robot.set_physics_state(snap)
    xb = [robot.step(wave(13, t, 0.5, 1)[None]).numpy() for t in range(20, 40)]
    np.testing.assert_allclose(np.stack(xa), np.stack(xb), atol=1e-9)
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_state_fields_and_attributes(engine: str) -> None:
    robot = Armband(engine=engine, segments=13, batch_size=2)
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


def drive_on(robot: TwoWheeled, y: list[float], steps: int) -> tuple[np.ndarray, RobotState]:
    """Like :func:`drive`, without the reset."""
    x = None
    for _ in range(steps):
        x = robot.step(np.array([y]))
    assert x is not None
    return x.numpy(), robot.state()


@pytest.mark.parametrize("engine", ENGINES)
def test_twowheeled_straight_and_turn(engine: str) -> None:
    robot = TwoWheeled(engine=engine, arena="plane", wiring=False)
    drive(robot, [0.5, 0.5], 150)
    v = []  # the body's pendulum swings v by ±0.1 m/s in MuJoCo: its mean over the last 0.5 s
    for _ in range(50):
        x, s = drive_on(robot, [0.5, 0.5], 1)
        v.append(s.v[0])
    assert np.mean(v) == pytest.approx(0.5 * 12 * 0.25, rel=0.05)
    assert abs(s.heading[0]) < 0.05 and abs(s.com[0, 1]) < 0.1 and s.com[0, 0] > 2.0
    np.testing.assert_allclose(x, [[0.5, 0.5]], atol=0.02)  # sensors = wheel speed / 12
    x, s = drive(robot, [-0.5, -0.5], 200)
    assert s.v[0] < -1.0 and s.com[0, 0] < -2.0
    x, s = drive(robot, [0.5, -0.5], 100)
    assert s.omega_z[0] < -2.0 and np.hypot(*s.com[0, :2]) < 0.3  # turns on the spot
    x, s = drive(robot, [-0.5, 0.5], 100)
    assert s.omega_z[0] > 2.0
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_twowheeled_stops_at_wall(engine: str) -> None:
    robot = TwoWheeled(engine=engine, arena="obstacles", n_obstacles=0, arena_size=6.0, wiring=False)
    x, s = drive(robot, [1.0, 1.0], 600)
    inner = robot.arena_bounds[1]
    assert s.com[0, 0] < inner - 0.2  # body against the wall, not through it
    assert s.com[0, 0] > inner - 1.0
    assert abs(s.v[0]) < 0.2
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_twowheeled_drives_after_a_flip(engine: str) -> None:
    """Rolled over past 100°, the robot keeps its wheels on the ground and drives on.

    (PyBullet: it lands on its back; MuJoCo: it rolls on onto its wheels.) The capsule is centred
    on the axle and thinner than the wheels, so the robot upside down is the same robot. A capsule lifted off the axle instead rests on the ground after the flip with
    both wheels in the air (measured 0.0 m/s in PyBullet, 0.6 in MuJoCo): the stranding of the
    fig2 runs at ε = 0.01 (docs/fidelity.md, 3f).
    """
    robot = TwoWheeled(engine=engine, arena="plane", wiring=False)
    robot.reset(seed=0)

    def tilt() -> float:  # angle of the body's z axis from the vertical, degrees
        return math.degrees(math.acos(quat_to_mats(robot.state().link_poses[:, 0, 3:])[0, 2, 2]))

    roll = np.zeros((3, 3))
    roll[0, 0] = 25.0  # N·m about the driving axis on the body: more than weight × half-track
    robot.apply_external(roll)
    steps = 0
    while tilt() < 100.0 and steps < 300:
        robot.step(np.zeros((1, 2)))
        steps += 1
    robot.apply_external(None)
    assert tilt() >= 100.0, "the torque did not roll the robot over"
    for _ in range(200):  # let it land
        robot.step(np.zeros((1, 2)))
    start = robot.state().com[0, :2].copy()
    _, s = drive_on(robot, [0.5, 0.5], 200)
    assert abs(s.v[0]) == pytest.approx(0.5 * 12 * 0.25, rel=0.1)
    assert np.hypot(*(s.com[0, :2] - start)) > 2.0
    robot.close()


def test_obstacle_layout_seeded() -> None:
    a = obstacle_layout(ArenaSpec(obstacle_seed=1))
    b = obstacle_layout(ArenaSpec(obstacle_seed=1))
    c = obstacle_layout(ArenaSpec(obstacle_seed=2))
    assert a == b and a != c and len(a) == 15
    for o in a:
        assert abs(o.x) + o.hx <= 4.0 + 1e-9 and abs(o.y) + o.hy <= 4.0 + 1e-9


# ---------------------------------------------------------------- bad input
def bad_value_message(kwargs: dict, allowed: str) -> str:
    """The one-line message for a bad value: the key, the allowed values, the value given."""
    ((name, value),) = kwargs.items()
    return f"^{re.escape(name)} must .*{re.escape(allowed)}.*, got {re.escape(repr(value))}$"


@pytest.mark.parametrize(
    ("kwargs", "allowed"),
    [
        ({"segments": 2}, "[3, 128]"),
        ({"segments": 13.5}, "an integer in [3, 128]"),
        ({"batch_size": 0}, "[1, 4096]"),
        ({"physics_dt": 0.003}, "divide control_dt=0.01 into whole substeps"),
        ({"efference_weight": 1.0}, "[0, 1)"),
        ({"sensor_noise": -0.1}, "[0.0, 1.0]"),
        ({"servo_kp": 0.0}, "(0.0, 10000.0]"),
        ({"speed_cap": -1.0}, "(0.0, 1000.0]"),
        ({"lane_spacing": 1.0}, "[2.0, 10000.0]"),
    ],
)
@pytest.mark.parametrize("engine", ENGINES)
def test_armband_bad_arguments(kwargs: dict, allowed: str, engine: str) -> None:
    with pytest.raises(ValueError, match=bad_value_message(kwargs, allowed)):
        Armband(engine=engine, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "allowed"),
    [
        ({"arena": "maze"}, "('obstacles', 'plane')"),
        ({"arena_size": 0.5}, "[2.0, 1000.0]"),
        ({"n_obstacles": -1}, "[0, 1000]"),
        ({"max_wheel_speed": 0.0}, "(0.0, 1000.0]"),
        ({"noise": "pink"}, "'coloured' or 'white'"),
    ],
)
@pytest.mark.parametrize("engine", ENGINES)
def test_twowheeled_bad_arguments(kwargs: dict, allowed: str, engine: str) -> None:
    with pytest.raises(ValueError, match=bad_value_message(kwargs, allowed)):
        TwoWheeled(engine=engine, **kwargs)


@pytest.mark.parametrize("engine", ENGINES)
def test_bad_motor_vectors(engine: str) -> None:
    robot = Armband(engine=engine, segments=5)
    with pytest.raises(RuntimeError, match=re.escape("call reset(seed) before step(y)")):
        robot.step(np.zeros((1, 5)))
    with pytest.raises(ValueError, match="^" + re.escape("seed must be in [0, inf], got -1")):
        robot.reset(seed=-1)
    robot.reset(seed=0)
    with pytest.raises(ValueError, match="^" + re.escape("y must have shape [1, 5], got [1, 4]")):
        robot.step(np.zeros((1, 4)))
    with pytest.raises(ValueError, match="^y contains NaN or inf"):
        robot.step(np.full((1, 5), np.nan))
    x = robot.step(torch.full((1, 5), 3.0))  # out of range: clipped, accepted
    assert torch.isfinite(x).all()
    robot.close()
    tw = TwoWheeled(engine=engine, arena="plane")
    tw.reset(seed=0)
    with pytest.raises(ValueError, match="^" + re.escape("y must have shape [1, 2], got [1, 3]")):
        tw.step(np.zeros(3))
    tw.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_too_many_obstacles(engine: str) -> None:
    robot = TwoWheeled(engine=engine, arena_size=3.0, n_obstacles=50)
    with pytest.raises(ValueError, match="n_obstacles"):
        robot.reset(seed=0)
    robot.close()


def kick(robot: Armband) -> None:
    """Throw the ring: base velocity (30, 0, 5) m/s, spin 20 rad/s about y."""
    be = robot.backend
    if robot.engine == "pybullet":
        be.client.resetBaseVelocity(be.bodies[0], [30.0, 0.0, 5.0], [0.0, 20.0, 0.0])
    else:
        be.data.qvel[:6] = [30.0, 0.0, 5.0, 0.0, 20.0, 0.0]
        be.mujoco.mj_forward(be.model, be.data)


@pytest.mark.parametrize("engine", ENGINES)
def test_speed_cap_limits_link_speeds(engine: str) -> None:
    robot = Armband(engine=engine, segments=13, speed_cap=10.0)
    robot.reset(seed=0)
    kick(robot)
    robot.step(np.zeros((1, 13)))
    assert robot.speed_cap_hits.tolist() == [1]  # per robot of the batch
    assert robot.link_speeds().max() <= 10.0 + 1e-9
    free = Armband(engine=engine, segments=13, speed_cap=None)
    free.reset(seed=0)
    kick(free)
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
    assert yaml._target_ == f"sims.robots.{cls.__name__}" == schema._target_
    assert set(yaml.keys()) - {"_target_"} == params
    assert {f.name for f in dataclasses.fields(schema)} - {"_target_"} == params
    for f in dataclasses.fields(schema):  # same defaults in schema, yaml and constructor
        if f.name != "_target_":
            assert yaml[f.name] == f.default == inspect.signature(cls).parameters[f.name].default
    robot = instantiate(OmegaConf.merge(OmegaConf.structured(schema), yaml))
    assert isinstance(robot, cls) and robot.engine == "pybullet"
    robot.close()


@pytest.mark.parametrize("engine", ENGINES)
def test_engine_picked_by_config(compose_cfg, engine: str) -> None:
    from hydra.utils import instantiate

    for name, cls in (("armband", Armband), ("twowheeled", TwoWheeled)):
        cfg = compose_cfg(f"robot={name}", f"robot.engine={engine}", hydra=False)
        robot = instantiate(cfg.robot, batch_size=2, _convert_="all")
        assert isinstance(robot, cls) and robot.engine == engine and robot.batch_size == 2
        robot.reset(seed=0)
        robot.step(np.zeros((2, robot.n_motors)))
        robot.close()


def test_unknown_kind_or_engine() -> None:
    with pytest.raises(ValueError, match="engine"):
        make_robot("armband", "ode")
    with pytest.raises(ValueError, match="engine"):
        TwoWheeled(engine="ode")
    with pytest.raises(ValueError, match="kind"):
        make_robot("octopus")
    with pytest.raises(ValueError, match="integrator"):
        Armband(integrator="RK4")  # PyBullet has no integrator choice
