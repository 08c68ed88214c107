"""The model-file robot (``robot=model robot.file=...``, sims.robots.model, sims.robots.modelfile):
two files from installed packages (Unitree's A1 URDF from pybullet_data, Gymnasium's swimmer MJCF)
build in each engine that reads them, step, resume bit for bit, batch like one robot alone; the
wiring; the bad inputs; every controller and the cross-motor teacher with an explicit map."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from conftest import CONF
from hydra import compose, initialize_config_dir
from test_reliability import assert_same_run
from test_robots import BATCH_TOL, _trajectory

import sims.runner.cli as R
from sims.robots import ModelRobot, ShapeSpec
from sims.robots.model import chain_teacher_map

pytestmark = pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="mujoco not installed")

URDF = "pkg://pybullet_data/a1/a1.urdf"  # 12 limited hinges, floating base
MJCF = "pkg://gymnasium/envs/mujoco/assets/swimmer.xml"  # 2 motor actuators, 3 passive root joints
#: (file, engine, motors): each file in each engine that reads it.
CASES = [(URDF, "mujoco", 12), (URDF, "pybullet", 12), (MJCF, "mujoco", 2)]
IDS = ["a1-mujoco", "a1-pybullet", "swimmer-mujoco"]


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


@pytest.mark.parametrize(("file", "engine", "m"), CASES, ids=IDS)
def test_builds_steps_and_reports_finite_states(file: str, engine: str, m: int) -> None:
    robot = ModelRobot(file, engine=engine, batch_size=2)
    assert (robot.n_motors, robot.n_sensors) == (m, m)
    x = robot.reset(seed=1)
    assert x.shape == (2, m)
    ys = np.random.default_rng(0).uniform(-1, 1, (40, 2, m))
    for y in ys:
        x = robot.step(y)
    st = robot.state()
    L = len(robot.model.links)
    assert st.link_poses.shape == (2, L, 7) and x.shape == (2, m)
    for a in (x.numpy(), st.com, st.com_vel, st.v, st.heading, st.omega_z, st.link_poses):
        assert np.isfinite(a).all()
    assert np.abs(st.com[:, :2]).max() < 2.0  # stayed near its own frame's origin
    shapes = robot.model.shapes
    assert shapes and all(isinstance(s, ShapeSpec) and 0 <= s.link < L for s in shapes)
    robot.close()
    both = ModelRobot(file, engine=engine, sensors="angles+velocities", sensor_noise=0.0)
    assert (both.n_motors, both.n_sensors) == (m, 2 * m)
    x = both.reset(seed=0)
    y = np.full((1, m), 0.3)
    x = both.step(y).numpy()
    s = both.sensors()
    # the efference copy mixes into the m angle channels only
    np.testing.assert_allclose(x[:, :m], 0.75 * y + 0.25 * s[:, :m], atol=1e-12)
    np.testing.assert_allclose(x[:, m:], s[:, m:], atol=1e-12)
    both.close()


@pytest.mark.parametrize(("file", "engine", "m"), CASES, ids=IDS)
def test_batched_equals_alone(file: str, engine: str, m: int) -> None:
    """tests/test_robots.py's batched == alone over the model kind: robot b of a batch (seed s) =
    the same robot alone in lane b with seed s + b, and each starts on its own frame's origin."""
    steps, bsz, seed = 100, 3, 5
    batch = ModelRobot(file, engine=engine, batch_size=bsz)
    ys = np.random.default_rng(2).uniform(-1, 1, (steps, bsz, m))
    xb, sb = _trajectory(batch, ys, seed)
    batch.close()
    np.testing.assert_allclose(sb[0], np.repeat(sb[0, :1], bsz, axis=0), atol=1e-9)
    assert np.abs(sb[0, :, :2]).max() < 1e-9  # centred on its own origin
    for b in range(bsz):
        alone = ModelRobot(file, engine=engine, lane_offset=b)
        xs, ss = _trajectory(alone, ys[:, b : b + 1], seed + b)
        alone.close()
        np.testing.assert_allclose(ss[:, 0], sb[:, b], atol=BATCH_TOL[engine], rtol=0)
        np.testing.assert_allclose(xs[:, 0], xb[:, b], atol=BATCH_TOL[engine], rtol=0)


@pytest.mark.parametrize(("file", "engine", "m"), CASES, ids=IDS)
def test_one_joint_at_its_limit_moves_exactly_one_sensor_to_one(file: str, engine: str, m: int) -> None:
    robot = ModelRobot(file, engine=engine, wiring=False)
    robot.reset(seed=0)
    lo = np.array([x.low for x in robot.model.motors])
    hi = np.array([x.high for x in robot.model.motors])
    mid = (lo + hi) / 2
    robot.set_joint_angles(mid[None])
    np.testing.assert_allclose(robot.sensors(), 0.0, atol=1e-9)
    for j in range(m):
        for limit, sign in ((hi, 1.0), (lo, -1.0)):
            q = mid.copy()
            q[j] = limit[j]
            robot.set_joint_angles(q[None])
            s = robot.sensors()[0]
            moved = np.flatnonzero(np.abs(s) > 1e-9)
            assert moved.tolist() == [j], (j, s)
            assert s[j] == pytest.approx(sign, abs=1e-9)
    robot.close()


def test_both_engines_read_a_urdf_alike() -> None:
    """MuJoCo and PyBullet map the same joints and links: at the same joint angles every link
    frame has the same orientation (the kinematics; the positions differ by the links MuJoCo
    fuses), and the sensors at rest are the same."""
    from sims.robots.geometry import quat_to_mats

    q = None
    rots, xs = [], []
    for engine in ("mujoco", "pybullet"):
        robot = ModelRobot(URDF, engine=engine, wiring=False)
        xs.append(robot.reset(seed=0).numpy())
        if q is None:
            lo = np.array([x.low for x in robot.model.motors])
            hi = np.array([x.high for x in robot.model.motors])
            q = np.random.default_rng(3).uniform(lo, hi)[None]
        robot.set_joint_angles(q)
        rot = quat_to_mats(robot.state().link_poses[0, :, 3:])
        rots.append(np.einsum("ji,ljk->lik", rot[0], rot))  # each link relative to the root
        robot.close()
    np.testing.assert_allclose(xs[0], xs[1], atol=1e-6)
    np.testing.assert_allclose(rots[0], rots[1], atol=1e-6)


def test_servo_defaults_follow_the_subtree_inertia() -> None:
    """kp = (2π·5 Hz)² I, kd = 1.4 / (2π·5 Hz), per joint; robot.servo_kp etc. set every joint."""
    robot = ModelRobot(URDF)
    omega = 2 * np.pi * 5.0
    for x in robot.model.motors:
        assert x.kind == "servo" and x.kp == pytest.approx(omega**2 * x.inertia)
        assert x.kd == pytest.approx(1.4 / omega) and x.max_torque >= x.kp * (x.high - x.low) / 2
    hips = [x.inertia for x in robot.model.motors if x.joint.endswith("hip_joint")]
    lower = [x.inertia for x in robot.model.motors if x.joint.endswith("lower_joint")]
    assert min(hips) > 2 * max(lower)  # a hip moves a whole leg, a knee only the shank
    robot.close()
    fixed = ModelRobot(URDF, servo_kp=7.0, servo_kd=0.02, max_torque=3.0)
    assert {(x.kp, x.kd, x.max_torque) for x in fixed.model.motors} == {(7.0, 0.02, 3.0)}
    fixed.close()


def test_chain_teacher_map_copies_the_neighbour() -> None:
    assert chain_teacher_map(4) == [1, 2, 3, 0]
    assert chain_teacher_map(1) == [0]


# ------------------------------------------------------------------ through gso-run


def _killed_at(step_at: int):
    orig = R.build

    def killing_build(c):
        robot, agent, teacher = orig(c)
        step, n = robot.step, [0]

        def counted(y):
            n[0] += 1
            if n[0] == step_at:
                os.kill(os.getpid(), signal.SIGINT)
            return step(y)

        robot.step = counted
        return robot, agent, teacher

    return orig, killing_build


@pytest.mark.parametrize(("file", "engine"), [
    (MJCF, "mujoco"), pytest.param(URDF, "pybullet", marks=pytest.mark.slow),  # three runs: 15 s
], ids=["swimmer-mujoco", "a1-pybullet"])
def test_interrupted_and_resumed_is_bitwise(tmp_path, monkeypatch, file: str, engine: str) -> None:
    args = ("robot=model", f"robot.file={file}", f"robot.engine={engine}", "guidance.gamma=0.01",
            "duration=1.2", "seed=3", "figure_every=0", "progress=false", "checkpoint_every=0.5")
    R.run(cfg(*args), tmp_path / "ref")
    orig, killing = _killed_at(73)
    monkeypatch.setattr(R, "build", killing)
    R.run(cfg(*args), tmp_path / "run")
    st = json.loads((tmp_path / "run" / "metrics.json").read_text())["status"]
    assert st == "interrupted at t=0.73s (SIGINT)"
    monkeypatch.setattr(R, "build", orig)
    R.run(cfg(*args, "resume=true"), tmp_path / "run")
    assert_same_run(tmp_path / "ref", tmp_path / "run")


def _drive(c, steps: int = 60) -> tuple[np.ndarray, object]:
    """The robot, agent and teacher gso-run builds from ``c``, stepped ``steps`` control steps
    (the loop without its recorder): the last motor values and the teacher."""
    from sims.runner.assemble import build

    robot, agent, teacher = build(c)
    x = robot.reset(seed=0)
    for _ in range(steps):
        y = agent.step(x)
        x = robot.step(y)
    st = robot.state()
    robot.close()
    assert np.isfinite(x.numpy()).all() and np.isfinite(st.com).all() and np.isfinite(st.v).all()
    return y.numpy(), teacher


@pytest.mark.parametrize("controller", sorted(p.stem for p in (CONF / "controller").glob("*.yaml")))
def test_runs_under_every_controller(controller: str) -> None:
    y, _ = _drive(cfg("robot=model", f"robot.file={MJCF}", f"controller={controller}", "guidance.gamma=0.01"))
    assert y.shape == (1, 2) and np.isfinite(y).all() and np.abs(y).max() <= 1.0


@pytest.mark.parametrize("teacher", sorted(p.stem for p in (CONF / "teacher").glob("*.yaml")))
def test_runs_with_every_teacher(teacher: str) -> None:
    y, _ = _drive(cfg("robot=model", f"robot.file={MJCF}", f"teacher={teacher}", "guidance.gamma=0.01",
                      "robot.sensors=angles+velocities"), steps=30)
    assert y.shape == (1, 2) and np.isfinite(y).all()


def test_cross_motor_teacher_takes_an_explicit_map_or_the_robots_default() -> None:
    from sims.runner.assemble import build

    perm = [11, *range(11)]
    for given, want in ((perm, perm), (None, chain_teacher_map(12))):
        over = [] if given is None else [f"teacher.permutation=[{','.join(map(str, given))}]"]
        robot, _, teacher = build(cfg("robot=model", f"robot.file={URDF}", "teacher=cross_motor", *over))
        assert teacher is not None and teacher.sources() == [[j] for j in want]
        robot.close()
    _, teacher = _drive(cfg("robot=model", f"robot.file={MJCF}", "teacher=cross_motor",
                            "teacher.permutation=[1,0]", "teacher.threshold=0", "guidance.gamma=0.05"))
    assert teacher.sources() == [[1], [0]]


NO_MOTOR = """<mujoco><worldbody><body pos="0 0 1"><freejoint/><geom type="box" size=".1 .1 .1"/>
</body></worldbody></mujoco>"""
SITE_ACTUATOR = """<mujoco><worldbody><body pos="0 0 1"><freejoint/><geom type="box" size=".1 .1 .1"/>
<site name="s"/><body pos=".2 0 0"><joint name="h" type="hinge" range="-1 1"/>
<geom type="box" size=".1 .1 .1"/></body></body></worldbody>
<actuator><general site="s" gear="0 0 1 0 0 0"/></actuator></mujoco>"""


@pytest.mark.parametrize(
    ("args", "start", "allowed"),
    [
        ([], "invalid value robot.file='': no model file given", "allowed: an MJCF (.xml) or URDF (.urdf) file"),
        (["robot.file=no/such/robot.urdf"], "invalid value robot.file='no/such/robot.urdf': no such file", ""),
        ([f"robot.file={MJCF}", "robot.engine=pybullet"], "invalid value robot.file=", "engine=mujoco for this file"),
        (["robot.file=model.txt"], "invalid value robot.file=", "allowed: .xml (MJCF) or .urdf (URDF)"),
        (["robot.file=pkg://no_such_package/x.urdf"], "invalid value robot.file=", "pkg://<installed package>"),
        (["robot.file=no_motor.xml"], "invalid value robot.file=", "the model has no motor joint"),
        (["robot.file=site_actuator.xml"], "invalid value robot.file=", "drives a site, which the wiring cannot drive"),
        ([f"robot.file={MJCF}", "teacher.permutation=[0,1,0]"], "invalid value teacher.permutation=[0, 1, 0]; ",
         "allowed: null (the robot's default map) or a list of 2 motor indices in [0, 2)"),
        ([f"robot.file={MJCF}", "teacher.permutation=[0,5]"], "invalid value teacher.permutation=[0, 5]; ",
         "a list of 2 motor indices in [0, 2)"),
        ([f"robot.file={MJCF}", "robot.sensors=torques"], "invalid value robot.sensors must be one of", ""),
    ],
)
def test_bad_input_is_one_line(monkeypatch, capsys, tmp_path, args: list[str], start: str, allowed: str) -> None:
    (tmp_path / "no_motor.xml").write_text(NO_MOTOR)
    (tmp_path / "site_actuator.xml").write_text(SITE_ACTUATOR)
    (tmp_path / "model.txt").write_text("not a model")
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.setattr("sys.argv", ["gso-run", "robot=model", *args, "duration=0.1", f"hydra.run.dir={out}"])
    with pytest.raises(SystemExit) as e:
        R.main()
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert e.value.code == 1
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"gso-run: {start}") and allowed in lines[0], lines[0]
    assert not out.exists()


def test_demonstration_derives_a_map_from_a_passive_push(tmp_path) -> None:
    """experiment=demonstration pushes a model robot (no ring needed) and derives π from it."""
    from sims.runner.demonstration import run_demonstration

    c = cfg("experiment=demonstration", "robot=model", "robot.file=pkg://gymnasium/envs/mujoco/assets/half_cheetah.xml",
            "duration=0.3", "demonstration.duration=3", "demonstration.servos=following",
            "demonstration.torque=40", "demonstration.min_activity=0.005", "progress=false")
    m = run_demonstration(c, tmp_path)
    perm = m["demonstration"]["perm"]
    assert sorted(perm) == list(range(6)) and m["status"] == "completed"


def test_model_config_matches_the_constructor() -> None:
    import dataclasses
    import inspect

    from omegaconf import OmegaConf

    from sims.robots.configs import ModelConfig

    yaml = OmegaConf.load(Path(CONF) / "robot" / "model.yaml")
    params = set(inspect.signature(ModelRobot.__init__).parameters) - {"self"}
    assert set(yaml.keys()) - {"_target_"} == params == {f.name for f in dataclasses.fields(ModelConfig)} - {"_target_"}
    for f in dataclasses.fields(ModelConfig):
        if f.name != "_target_":
            assert yaml[f.name] == f.default == inspect.signature(ModelRobot).parameters[f.name].default
