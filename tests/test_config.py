"""Every config composes, is typed and validated; bad values are named with their allowed range."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from hydra.utils import instantiate
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

import gso_torch
from gso_torch import teachers
from sims.robots.armband import Armband
from sims.runner.cli import build, config_dir
from sims.runner.config import ConfigError, validate

CONF = Path(__file__).resolve().parent.parent / "conf"
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
SWEEPS = {
    "fig2": {"guidance.gamma", "seed"},
    "fig4": {"guidance.gamma", "seed"},
    "fig5": {"guidance.gamma", "seed"},
    "fig6a": {"teacher.connections", "seed"},
    "fig6b": {"robot.segments", "seed"},
}


def test_all_experiments_present() -> None:
    for name in SWEEPS:
        assert name in EXPERIMENTS and f"{name}_quick" in EXPERIMENTS
    assert "demo" in EXPERIMENTS


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_and_validates(compose_cfg, name: str) -> None:
    cfg = compose_cfg(f"experiment={name}")
    validate(cfg)
    for key in cfg:  # every interpolation resolves (the hydra node needs a running job)
        if key != "hydra":
            OmegaConf.to_container(OmegaConf.create({key: cfg[key]}), resolve=False)
            OmegaConf.select(cfg, key, throw_on_resolution_failure=True)
            if OmegaConf.is_config(cfg[key]):
                OmegaConf.to_container(cfg[key], resolve=True)
    base = name.removesuffix("_quick")
    if base in SWEEPS:
        assert set(cfg.hydra.sweeper.params) == SWEEPS[base]
        assert cfg.experiment_name == base
    if name.endswith("_quick"):
        assert cfg.duration <= 600  # simulated s: past the effect's onset, a few minutes of 2 cores
    robot = cfg.robot._target_
    expected = {"fig2": "twowheeled", "snake_guided": "snake", "hexapod_guided": "hexapod"}
    assert robot.lower().endswith(expected.get(base, "armband"))


def test_paper_parameters(compose_cfg) -> None:
    cfg = compose_cfg("experiment=fig5")
    assert cfg.teacher.switch_every == 30000 and list(cfg.teacher.k_sequence) == [0, 1]
    assert cfg.duration == 1800
    # c_init: the reference's 0.5 (conf/controller/semox.yaml, docs/fidelity.md section 4)
    assert cfg.controller.c_init == 0.5 and cfg.controller.gamma_cont == 0.005
    assert cfg.robot.clip_sensors is False  # the reference's unclipped sensors
    demo = compose_cfg("experiment=demo")
    assert demo.robot.segments == 13 and demo.teacher.k == 1 and demo.guidance.gamma > 0


def test_guidance_maps_onto_the_controller(compose_cfg) -> None:
    semox = compose_cfg("controller=semox", "guidance.gamma=0.003")
    assert semox.controller.gamma_teach == 0.003
    sox = compose_cfg("controller=sox", "guidance.gamma=0")
    assert sox.controller.gamma == 0 and sox.controller.teaching is False
    sox = compose_cfg("controller=sox", "guidance.gamma=0.01")
    assert sox.controller.teaching is True
    batched = compose_cfg("controller=sox", "batch_size=2", "guidance.gammas=[0,0.1]")
    assert list(batched.controller.gamma) == [0, 0.1] and batched.controller.teaching is True


@pytest.mark.parametrize("controller", ["sox", "semox", "sox_mlp"])
@pytest.mark.parametrize("teacher", ["none", "cross_motor", "pairwise", "motor_signal", "sensor", "cross_sensor"])
def test_every_group_instantiates(compose_cfg, controller: str, teacher: str) -> None:
    robot = "fake_wheeled" if teacher == "pairwise" else "fake_ring"  # pairwise: two motors
    cfg = compose_cfg(f"robot={robot}", f"controller={controller}", f"teacher={teacher}", "guidance.gamma=0.01")
    validate(cfg)
    robot, agent, t = build(cfg)
    assert (t is None) == (teacher == "none")
    x = robot.reset(seed=0)
    for _ in range(3):
        x = robot.step(agent.step(x))
    assert x.shape == (1, robot.n_sensors)


def test_robot_configs_instantiate(compose_cfg) -> None:
    for robot in ("armband", "twowheeled"):
        cfg = compose_cfg(f"robot={robot}")
        assert cfg.robot._target_.startswith("sims.robots.")
    r = instantiate(compose_cfg("robot=armband", "robot.segments=5").robot, batch_size=1)
    assert r.n_motors == 5


@pytest.mark.parametrize(
    "override",
    ["controller.nonexisting=1", "bogus=3", "teacher.k=one", "duration=abc", "guidance.gamma=[1]"],
)
def test_wrong_key_or_type_fails_at_composition(compose_cfg, override: str) -> None:
    with pytest.raises((ConfigCompositionException, ValidationError, ConfigKeyError)):
        compose_cfg(override)


def test_unknown_group_option(compose_cfg) -> None:
    with pytest.raises(Exception, match="Available options in 'controller'"):
        compose_cfg("controller=nonexisting")


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("guidance.gamma=-0.1", "guidance.gamma"),
        ("robot.segments=2", "robot.segments"),
        ("teacher.k=2", "teacher.k"),
        ("teacher.k_sequence=[0,3]", "teacher.k_sequence"),
        ("duration=0", "duration"),
        ("duration=-5", "duration"),
        ("batch_size=0", "batch_size"),
        ("teacher.connections=14", "teacher.connections"),
        ("controller.eps_c=-1", "controller.eps_c"),
    ],
)
def test_range_errors_name_the_key(compose_cfg, override: str, key: str) -> None:
    cfg = compose_cfg("robot=armband", "robot.segments=13", "teacher=cross_motor", override)
    with pytest.raises(ConfigError, match=f"{key}=.*allowed: "):
        validate(cfg)


def test_gammas_length_checked(compose_cfg) -> None:
    cfg = compose_cfg("batch_size=3", "guidance.gammas=[0,0.1]")
    with pytest.raises(ConfigError, match="guidance.gammas"):
        validate(cfg)


def test_config_dir(monkeypatch, tmp_path) -> None:
    assert config_dir() == CONF
    monkeypatch.setenv("GSO_CONF_DIR", str(tmp_path))
    assert config_dir() == tmp_path.resolve()


def _plugin(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


@pytest.mark.parametrize(
    ("launcher", "plugin", "target"),
    [
        ("joblib", "hydra_plugins.hydra_joblib_launcher", "JoblibLauncher"),
        ("ray_local", "hydra_plugins.hydra_ray_launcher", "RayLauncher"),
        ("slurm", "hydra_plugins.hydra_submitit_launcher", "SlurmLauncher"),
    ],
)
def test_launchers_compose(compose_cfg, launcher: str, plugin: str, target: str) -> None:
    if not _plugin(plugin):
        pytest.skip(f"{plugin} not installed (pip install the matching extra: see docs/running.md)")
    cfg = compose_cfg(f"hydra/launcher={launcher}")
    assert cfg.hydra.launcher._target_.endswith(target)


def test_joblib_is_the_default_launcher(compose_cfg) -> None:
    cfg = compose_cfg()
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == -1


@pytest.mark.parametrize(
    ("override", "key", "valid"),
    [
        ("+nosuchkey=1", "nosuchkey", "valid keys at the top level: experiment_name, robot,"),
        ("+guidance.gama=0.01", "guidance.gama", "valid keys at guidance: gamma, gammas"),
        ("+controller.eps=0.1", "controller.eps", "valid keys at controller: c_init, eps_c,"),
        ("+teacher.kk=1", "teacher.kk", "valid keys at teacher: k, connections,"),
        ("+faults.max_spd=3", "faults.max_spd", "valid keys at faults: max_param,"),
        ("+robot.segmnts=5", "robot.segmnts", "valid keys at robot: engine, segments,"),
    ],
)
def test_unknown_keys_added_with_plus_are_named(compose_cfg, override: str, key: str, valid: str) -> None:
    cfg = compose_cfg(override)
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    msg = str(e.value)
    assert msg.startswith(f"gso-run: unknown key {key}; ") and valid in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("seed=-1", "seed"),
        ("duration=1e12", "duration"),
        ("duration=inf", "duration"),
        ("figure_every=inf", "figure_every"),
        ("checkpoint_every=nan", "checkpoint_every"),
        ("log_every=0", "log_every"),
        ("timeseries_every=0", "timeseries_every"),
        ("measures.coverage_boxes=100000", "measures.coverage_boxes"),
        ("measures.tts_threshold=-1", "measures.tts_threshold"),
        ("measures.tts_window_s=0", "measures.tts_window_s"),
        ("faults.max_param=inf", "faults.max_param"),
        ("faults.min_free_mb=-1", "faults.min_free_mb"),
        ("controller.c_init=nan", "controller.c_init"),
        ("teacher.threshold=-0.1", "teacher.threshold"),
        ("teacher.switch_every=0", "teacher.switch_every"),
    ],
)
def test_every_value_is_checked_with_one_line(compose_cfg, override: str, key: str) -> None:
    cfg = compose_cfg("robot=armband", "robot.segments=13", "teacher=cross_motor", override)
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    msg = str(e.value)
    assert msg.startswith(f"gso-run: invalid value {key}=") and "; allowed: " in msg
    assert "\n" not in msg


def test_duration_that_fits_is_accepted(compose_cfg) -> None:
    validate(compose_cfg("duration=1800", "batch_size=8"))  # fig4's runs


def test_bad_constructor_value_is_a_config_error(compose_cfg) -> None:
    cfg = compose_cfg("robot=fake_ring", "controller=semox", "controller.root_error=7")
    with pytest.raises(ConfigError, match="^gso-run: invalid controller or teacher config: "):
        build(cfg)


# ------------------------------------------------------------------ the command line: one line each

@pytest.mark.parametrize(
    ("args", "start", "allowed"),
    [
        (["guidance.gama=0.01"], "unknown key guidance.gama; ",
         "valid keys at guidance: gamma, gammas, adapt, adaptive"),
        (["+guidance.gama=0.01"], "unknown key guidance.gama; ", "valid keys at guidance: gamma, gammas"),
        (["teacher=cross_motor", "teacher.kk=3"], "unknown key teacher.kk; ", "valid keys at teacher: k, "),
        (["robot=armbandd"], "unknown option robot=armbandd; ", "options of robot: "),  # each option listed: below
        (["controller=nonexisting"], "unknown option controller=nonexisting; ", "semox, sox"),
        (["seed=1.5"], "invalid value seed=1.5; ", "allowed: an integer"),
        (["duration=abc"], "invalid value duration=abc; ", "allowed: a number"),
        (["guidance.gammas=[0.1,"], "invalid value guidance.gammas=[0.1,; ", "allowed: a list [a,b,...] of numbers"),
        (["guidance.gammas=[a,b]"], "invalid value guidance.gammas=[a,b]; ", "allowed: a list [a,b,...] of numbers"),
        (["teacher.threshold=1.5"], "invalid value teacher.threshold=1.5; ", "allowed: a number in [0, 1)"),
        (["teacher.threshold=1"], "invalid value teacher.threshold=1", "allowed: a number in [0, 1)"),
        (["guidance.gamma=-1"], "invalid value guidance.gamma=-1", "allowed: a finite number >= 0"),
        (["controller=sox", "controller.init_feedback=nan"], "invalid value controller.init_feedback=nan; ",
         "allowed: a finite number >= 0"),
        (["controller=semox", "controller.c_init=nan"], "invalid value controller.c_init=nan; ",
         "allowed: a finite number >= 0"),
        (["controller=semox", "controller.root_error=7"], "invalid value controller.root_error=7; ",
         "allowed: one of (0, 1, 2, 3)"),
        (["controller=deep", "controller.hidden=[]"], "invalid value controller.hidden=[]; ",
         "allowed: a non-empty list of layer widths"),
        (["teacher=cross_motor", "teacher.k_sequence=[]"], "invalid value teacher.k_sequence=[]; ",
         "allowed: a non-empty list of -1, 0, 1"),
        (["teacher=cross_motor", "teacher.k_sequence=[5]"], "invalid value teacher.k_sequence=[5]; ",
         "allowed: a non-empty list of -1, 0, 1"),
        (["teacher=cross_motor", "teacher.threshold=1.0"], "invalid value teacher.threshold=1.0; ",
         "allowed: a number in [0, 1)"),
        (["robot=armband", "robot.segments=200"], "invalid value robot.segments=200; ", "allowed: in [3, 128]"),
        (["guidance.gamma=0.001,0.002"], "guidance.gamma=0.001,0.002 is a sweep: ", "add -m"),
        (["-m", "guidance.gamma=0.001,-1"], "invalid value guidance.gamma=-1", "allowed: a finite number >= 0"),
    ],
)
def test_bad_command_line_is_one_line_of_ours(
    monkeypatch, capsys, tmp_path, args: list[str], start: str, allowed: str
) -> None:
    """Each bad key, group option or value: one line on stderr that names it and what is
    allowed, exit status 1, and no run (or sweep) directory."""
    from sims.runner import cli

    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.setattr("sys.argv", ["gso-run", *args, "duration=0.1", f"hydra.run.dir={out}",
                                     f"hydra.sweep.dir={out}"])
    with pytest.raises(SystemExit) as e:
        cli.main()
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert e.value.code == 1
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"gso-run: {start}") and allowed in lines[0], lines[0]
    assert captured.out == "" and list(tmp_path.iterdir()) == []
    if "unknown option" in start:  # every option of the group: its YAML files in conf/
        group = start.split()[2].split("=")[0]
        for option in (CONF / group).glob("*.yaml"):
            assert f" {option.stem}," in lines[0] or lines[0].endswith(f" {option.stem}")


def test_constructor_refusal_is_one_line_without_hydras_job_line(tmp_path) -> None:
    """A value only the constructor refuses (in the job): our line alone, no run directory."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "sims.runner", "robot=armband", "robot.servo_kd=-1",
                        "duration=0.1", f"hydra.run.dir={out}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0] == "gso-run: invalid robot config: servo_kd must be in [0.0, 10.0], got -1"
    assert not out.exists()


def test_adapt_without_gamma_starts_from_the_documented_default(compose_cfg) -> None:
    """guidance.adapt=true alone starts γ at AdaptiveGamma's gamma0 (docs/running.md)."""
    import inspect

    from gso_torch.adaptive import AdaptiveGamma

    start = inspect.signature(AdaptiveGamma).parameters["gamma0"].default
    cfg = compose_cfg("robot=fake_ring", "controller=sox", "guidance.adapt=true")
    validate(cfg)
    assert cfg.guidance.gamma == start == 0.003
    assert cfg.controller.gamma == start and cfg.controller.teaching is True
    _, agent, _ = build(cfg)
    assert agent.gamma_schedule.gamma.tolist() == [start]
    assert compose_cfg("robot=fake_ring").guidance.gamma == 0.0  # without adapt: no guidance
    given = compose_cfg("guidance.adapt=true", "guidance.gamma=0.001")
    assert given.guidance.gamma == 0.001


@pytest.mark.parametrize("value", ["1", "1.5", "-0.1"])
@pytest.mark.parametrize("teacher", ["cross_motor", "pairwise", "cross_sensor"])
def test_threshold_outside_unit_interval_is_refused(compose_cfg, teacher: str, value: str) -> None:
    cfg = compose_cfg(f"teacher={teacher}", f"teacher.threshold={value}")
    with pytest.raises(ConfigError, match=r"^gso-run: invalid value teacher.threshold=.*; allowed: a number in \[0, 1\)"):
        validate(cfg)
    validate(compose_cfg(f"teacher={teacher}", "teacher.threshold=0.99"))


# ------------------------------------------------------------------ one place for the checks


@pytest.mark.parametrize(
    ("overrides", "key", "build"),
    [
        (["controller=sox", "controller.init_feedback=nan"], "controller.init_feedback",
         lambda: gso_torch.Sox(2, 2, init_feedback=float("nan"))),
        (["controller=sox", "controller.init_feedback=-1"], "controller.init_feedback",
         lambda: gso_torch.Sox(2, 2, init_feedback=-1.0)),
        (["controller=semox", "controller.c_init=nan"], "controller.c_init",
         lambda: gso_torch.SeMoX(2, 2, c_init=float("nan"))),
        (["controller=deep", "controller.init_feedback=-1"], "controller.init_feedback",
         lambda: gso_torch.DeepSox(2, 2, init_feedback=-1.0)),
        (["controller=deep", "controller.hidden=[0]"], "controller.hidden",
         lambda: gso_torch.DeepSox(2, 2, hidden=[0])),
        (["controller=deep", "controller.seed=-1"], "controller.seed", lambda: gso_torch.DeepSox(2, 2, seed=-1)),
        (["controller=sox_mlp", "controller.model.hidden=0"], "controller.model.hidden",
         lambda: gso_torch.MLPForwardModel(2, 2, hidden=0)),
        (["teacher=cross_motor", "teacher.k_sequence=[]"], "teacher.k_sequence",
         lambda: teachers.CrossMotorTeacher(13, k_sequence=[])),
        (["teacher=cross_motor", "teacher.k_sequence=[5]"], "teacher.k_sequence",
         lambda: teachers.CrossMotorTeacher(13, k_sequence=[5])),
        (["teacher=cross_motor", "teacher.threshold=1.0"], "teacher.threshold",
         lambda: teachers.CrossMotorTeacher(13, threshold=1.0)),
        (["teacher=cross_motor", "teacher.connections=14"], "teacher.connections",
         lambda: teachers.CrossMotorTeacher(13, connections=14)),
        (["teacher=motor_signal", "teacher.amplitude=nan"], "teacher.amplitude",
         lambda: teachers.MotorSignalTeacher(n_motors=13, amplitude=float("nan"))),
        (["teacher=cross_sensor", "teacher.k=2"], "teacher.k",
         lambda: teachers.CrossSensorTeacher(k=2, n_sensors=13)),
        (["teacher=cross_sensor", "teacher.perm=[0,1]"], "teacher.perm",
         lambda: teachers.CrossSensorTeacher([0, 1], n_sensors=13)),
        (["teacher=sensor", "teacher.target=[0.1,0.2]"], "teacher.target",
         lambda: teachers.SensorTeacher([0.1, 0.2], n_sensors=13)),
        (["robot=armband", "robot.segments=200"], "robot.segments",
         lambda: Armband(segments=200)),
    ],
)
def test_controller_teacher_and_robot_values_are_the_constructors_checks(
    compose_cfg, overrides: list[str], key: str, build
) -> None:
    """validate keeps no copy of the constructors' checks: a value the constructor refuses is
    refused with the key named and what is allowed in the constructor's own words."""
    from gso_torch._checks import refusal

    with pytest.raises(ValueError) as own:
        build()
    found = refusal(own.value)
    assert found is not None and found[0] == key.rsplit(".", 1)[-1], own.value
    cfg = compose_cfg("robot=armband", "robot.segments=13", *overrides)
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    msg = str(e.value)
    assert msg.startswith(f"gso-run: invalid value {key}=") and msg.endswith(f"; allowed: {found[1]}"), msg
    assert "\n" not in msg



@pytest.mark.parametrize(
    ("override", "key", "kwargs"),
    [
        ("guidance.adaptive.tau=0", "guidance.adaptive.tau", {"tau": 0.0}),
        ("guidance.adaptive.rate_up=-1", "guidance.adaptive.rate_up", {"rate_up": -1.0}),
        ("guidance.adaptive.signal=x", "guidance.adaptive.signal", {"signal": "x"}),
        ("guidance.adaptive.direction=2", "guidance.adaptive.direction", {"direction": 2}),
        ("guidance.adaptive.gamma_max=0.0001", "guidance.adaptive.gamma_max", {"gamma_max": 0.0001}),
        ("guidance.gamma=0.5", "guidance.gamma", {"gamma0": 0.5}),
    ],
)
def test_adaptive_values_are_checked_by_adaptive_gamma(compose_cfg, override: str, key: str, kwargs: dict) -> None:
    """The config names the key; what is allowed is AdaptiveGamma's own refusal, word for word."""
    from gso_torch._checks import refusal
    from gso_torch.adaptive import AdaptiveGamma

    with pytest.raises(ValueError) as own:
        AdaptiveGamma(1, **kwargs)
    found = refusal(own.value)
    assert found is not None and found[0] == next(iter(kwargs))
    with pytest.raises(ConfigError) as e:
        validate(compose_cfg("guidance.adapt=true", override))
    assert str(e.value).startswith(f"gso-run: invalid value {key}=")
    assert str(e.value).endswith(f"; allowed: {found[1]}")


def test_robot_checks_are_the_librarys() -> None:
    """sims.robots.checks delegates to gso_torch._checks: one implementation, one error type."""
    from gso_torch._checks import ArgumentError
    from sims.robots.checks import check_float, check_int

    with pytest.raises(ArgumentError) as e:
        check_int("segments", 2, 3, 128)
    assert (e.value.name, e.value.allowed, str(e.value)) == ("segments", "in [3, 128]", "segments must be in [3, 128], got 2")
    with pytest.raises(ArgumentError, match=r"^servo_kp must be in \(0.0, 10.0\], got 0.0$"):
        check_float("servo_kp", 0.0, 0.0, 10.0, low_open=True)


def test_robot_schema_is_the_constructors_signature() -> None:
    """The robot schemas are read from the constructors (no hand copy): a new argument, type or
    default is a config key with that type and default."""
    import dataclasses

    from sims.robots.configs import schema_of

    class Robot:
        def __init__(self, size: int = 3, gain: float | None = None, mode: str = "a",
                     table: dict | None = None, engine: str = "pybullet", **extra: object) -> None:
            pass

    schema = schema_of(Robot, "x.Robot")
    fields = {f.name: (f.type, f.default) for f in dataclasses.fields(schema)}
    assert list(fields) == ["_target_", "engine", "size", "gain", "mode", "table"]
    assert fields["size"] == (int, 3) and fields["gain"] == (float | None, None)
    assert fields["table"][0] is object or str(fields["table"][0]) == "typing.Any"
    cfg = OmegaConf.structured(schema)
    with pytest.raises(ValidationError):
        cfg.size = "big"

    class NoDefault:
        def __init__(self, size: int) -> None:
            pass

    with pytest.raises(TypeError, match="size"):
        schema_of(NoDefault, "x.NoDefault")
