"""The catalogue robots (sims/robots/catalogue.py): snake and hexapod.

Their two model files describe one robot (MuJoCo reads the MJCF, PyBullet the URDF: joint count,
axes, ranges, masses, shapes), the generated file is cached by content, and the robots built on the
model-file robot step, stay finite, have the right sensor and motor counts in both engines, run
batched as alone and resume bit for bit through gso-run.
"""

from __future__ import annotations

import importlib.util
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sims.robots.catalogue import (
    TRIPOD_LEG_MAP,
    Hexapod,
    HexapodSpec,
    Snake,
    SnakeSpec,
    hexapod_teacher_map,
    model_file,
    snake_teacher_map,
    total_mass,
)

mujoco = pytest.importorskip("mujoco")
pybullet = pytest.importorskip("pybullet")

SPECS = {
    "snake": SnakeSpec(),
    "snake_alternating": SnakeSpec(segments=6, hinges="alternating"),
    "hexapod": HexapodSpec(),
}


def _mujoco_joints(path):
    """(name, axis in the world at q = 0, range) of every hinge, and the total mass, read by MuJoCo."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    out = [(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j), d.xaxis[j].copy(), m.jnt_range[j].copy())
           for j in hinges]
    return out, float(m.body_mass.sum()), m


def _pybullet_joints(path):
    """The same read by PyBullet from the URDF, with the world positions of the links' shapes."""
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(path), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        out, mass = [], pybullet.getDynamicsInfo(body, -1, physicsClientId=cid)[0]
        for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
            info = pybullet.getJointInfo(body, j, physicsClientId=cid)
            assert info[2] == pybullet.JOINT_REVOLUTE
            # PyBullet gives the axis in the child's inertial frame: turn it into the world at q = 0
            orn = pybullet.getLinkState(body, j, physicsClientId=cid)[1]
            rot = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
            out.append((info[1].decode(), rot @ np.array(info[13]), np.array([info[8], info[9]])))
            mass += pybullet.getDynamicsInfo(body, j, physicsClientId=cid)[0]
        return out, mass
    finally:
        pybullet.disconnect(cid)


@pytest.mark.parametrize("name", sorted(SPECS))
def test_mjcf_and_urdf_describe_the_same_robot(name, tmp_path):
    spec = SPECS[name]
    mj, mj_mass, m = _mujoco_joints(model_file(spec, "mjcf", tmp_path))
    pb, pb_mass = _pybullet_joints(model_file(spec, "urdf", tmp_path))
    assert len(mj) == len(pb) == spec.n_joints
    assert [n for n, _, _ in mj] == [n for n, _, _ in pb]
    for (_, ax_mj, r_mj), (_, ax_pb, r_pb) in zip(mj, pb, strict=True):
        np.testing.assert_allclose(ax_mj, ax_pb, atol=1e-9)
        np.testing.assert_allclose(r_mj, r_pb, atol=1e-9)
    assert mj_mass == pytest.approx(pb_mass, rel=1e-9)
    assert mj_mass == pytest.approx(total_mass(spec.links()), rel=1e-9)
    # the URDF compiled by MuJoCo puts every shape where the MJCF does, and both rest on the ground
    mu = mujoco.MjModel.from_xml_path(str(model_file(spec, "urdf", tmp_path)))
    d, du = mujoco.MjData(m), mujoco.MjData(mu)
    mujoco.mj_forward(m, d)
    mujoco.mj_forward(mu, du)
    np.testing.assert_allclose(np.sort(d.geom_xpos, 0), np.sort(du.geom_xpos, 0), atol=1e-9)
    np.testing.assert_allclose(np.sort(m.geom_size, 0), np.sort(mu.geom_size, 0), atol=1e-9)
    lowest = min(float(d.geom_xpos[g, 2] - (m.geom_size[g, 0] if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX
                                              else m.geom_size[g, 2])) for g in range(m.ngeom))
    if name == "hexapod":  # the feet are the shins' lower caps; the box is above
        lowest = min(float(d.geom_xpos[g, 2] - m.geom_size[g, 0] - m.geom_size[g, 1] * math.sin(spec.knee_bend))
                     for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE)
    assert lowest == pytest.approx(0.0, abs=1e-9)
    # friction: the same coefficient in both files
    mu_urdf = {float(e.get("value")) for e in ET.parse(model_file(spec, "urdf", tmp_path)).iter("lateral_friction")}
    assert mu_urdf == {spec.friction} and set(m.geom_friction[:, 0]) == {spec.friction}


def test_the_authors_dimensions_are_the_defaults():
    snake, hexapod = SnakeSpec(), HexapodSpec()
    assert (snake.segments, snake.n_joints, snake.segment_length, snake.radius) == (14, 13, 0.8, 0.16)
    assert total_mass(snake.links()) == pytest.approx(1.4)
    assert total_mass(hexapod.links()) == pytest.approx(1.0 + 6 * 1e-3)  # body 0.7, legs 0.3, connectors
    axes = [link.axis for link in snake.links()[1:]]
    assert set(axes) == {(0.0, 0.0, 1.0)}  # planar: every hinge vertical
    alt = [link.axis for link in SnakeSpec(hinges="alternating").links()[1:]]
    assert alt[0::2] == [(0.0, 0.0, 1.0)] * 7 and alt[1::2] == [(0.0, 1.0, 0.0)] * 6


def test_model_file_is_cached_by_content(tmp_path):
    a = model_file(SnakeSpec(), "mjcf", tmp_path)
    assert model_file(SnakeSpec(), "mjcf", tmp_path) == a
    b = model_file(SnakeSpec(segments=5), "mjcf", tmp_path)
    assert b != a and a.read_text() == SnakeSpec().to_mjcf() and b.read_text() == SnakeSpec(segments=5).to_mjcf()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_teacher_maps():
    assert snake_teacher_map(13) == [(i + 1) % 13 for i in range(13)]
    assert snake_teacher_map(13, 8)[0] == 8
    m = hexapod_teacher_map()
    assert sorted(m) == list(range(18))
    # the authors' map (legs back to front, right = even): two tripod cycles, back right -> front
    # right -> middle left -> back right and back left -> front left -> middle right -> back left
    assert TRIPOD_LEG_MAP == (4, 5, 1, 0, 3, 2)
    assert [m[3 * leg] // 3 for leg in range(6)] == [4, 5, 1, 0, 3, 2]
    assert all(m[3 * leg + j] % 3 == j for leg in range(6) for j in range(3))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SnakeSpec(segments=1), "segments must be"),
        (lambda: SnakeSpec(hinges="twisted"), "hinges must be one of 'planar', 'alternating'"),
        (lambda: HexapodSpec(knee_range=0.0), "knee_range must be"),
    ],
)
def test_bad_specs_are_one_line(make, message):
    with pytest.raises(ValueError, match=message) as err:
        make()
    assert "\n" not in str(err.value)


# ------------------------------------------------------------------------------ the robots
ENGINES = ["mujoco", pytest.param("pybullet", marks=pytest.mark.skipif(
    importlib.util.find_spec("sims.robots.engines.pybullet_model") is None,
    reason="the model robot's PyBullet backend is not there"))]
ROBOTS = {"snake": (Snake, {"segments": 6}, 5), "hexapod": (Hexapod, {}, 18)}


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    """Generated model files go to the test's own folder."""
    monkeypatch.setenv("GSO_MODEL_CACHE", str(tmp_path / "models"))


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
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_robot_builds_steps_and_stays_on_the_ground(name, engine):
    cls, kwargs, m = ROBOTS[name]
    robot = cls(engine=engine, **kwargs)
    assert (robot.n_sensors, robot.n_motors) == (m, m)
    assert robot.file.endswith(".xml" if engine == "mujoco" else ".urdf")
    ys = np.random.default_rng(1).uniform(-1, 1, (150, 1, m))
    xs, states = _trajectory(robot, ys, 3)
    if engine == "mujoco":  # the ground contacts take the spec's friction (not MuJoCo's larger of two)
        data = robot.backend._datas[0]
        assert data.ncon > 0
        np.testing.assert_allclose(data.contact.friction[:data.ncon, 0], robot.spec.friction)
    else:  # PyBullet: the file's friction on every link (times the ground's 1.0)
        c, body = robot.backend.client, robot.backend.bodies[0]
        for link in range(-1, c.getNumJoints(body)):
            assert c.getDynamicsInfo(body, link)[1] == pytest.approx(robot.spec.friction)
    robot.close()
    assert np.isfinite(xs).all() and np.isfinite(states).all()
    assert np.abs(xs).max() <= 1.0 + 1e-12 and np.ptp(xs[:, 0], axis=0).min() > 0.01  # every sensor moves
    com_z = states[:, 0, 2]
    assert 0.0 < com_z.min() and com_z.max() < 1.0  # on the ground, neither sunk nor thrown
    assert sorted(robot.default_teacher_map()) == list(range(m))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_batched_equals_alone(name):
    """Robot b of a batch (seed s) = the same robot alone in lane b with seed s + b (MuJoCo: one
    MjData per robot, so bit for bit)."""
    cls, kwargs, m = ROBOTS[name]
    steps, bsz, seed = 120, 2, 5
    batch = cls(batch_size=bsz, **kwargs)
    ys = np.random.default_rng(2).uniform(-1, 1, (steps, bsz, m))
    xb, sb = _trajectory(batch, ys, seed)
    for b in range(bsz):
        alone = cls(lane_offset=b, **kwargs)
        xa, sa = _trajectory(alone, ys[:, b:b + 1], seed + b)
        np.testing.assert_array_equal(xa[:, 0], xb[:, b])
        np.testing.assert_array_equal(sa[:, 0], sb[:, b])
    assert np.abs(sb[-1, 0] - sb[-1, 1]).max() > 1e-6  # the two robots did differ


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_guided_run_resumes_bit_for_bit(name, tmp_path, monkeypatch):
    """gso-run robot=<name>, cross-motor teacher with the robot's default map: interrupted at
    step 63 (SIGINT) and resumed = the uninterrupted run (metrics, time series, TensorBoard)."""
    import os
    import signal

    from test_reliability import assert_same_run, cfg

    import sims.runner.cli as R

    orig = R.build

    def killing_build(c):
        robot, agent, teacher = orig(c)
        step, n = robot.step, [0]

        def counted(y):
            n[0] += 1
            if n[0] == 63:
                os.kill(os.getpid(), signal.SIGINT)
            return step(y)

        robot.step = counted
        return robot, agent, teacher

    size = ["robot.segments=6"] if name == "snake" else []
    args = (f"experiment={name}_guided", *size, "duration=1.0", "seed=3", "figure_every=0",
            "progress=false", "checkpoint_every=0.5")
    R.run(cfg(*args), tmp_path / "ref")
    monkeypatch.setattr(R, "build", killing_build)
    R.run(cfg(*args), tmp_path / "run")
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["status"].startswith("interrupted")
    monkeypatch.setattr(R, "build", orig)
    R.run(cfg(*args, "resume=true"), tmp_path / "run")
    assert_same_run(tmp_path / "ref", tmp_path / "run")
