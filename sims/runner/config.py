"""Typed configs of the runner: schemas for its groups, registered in Hydra's ConfigStore.

The YAML files in ``conf/`` name their schema first in their defaults list (e.g.
``conf/controller/semox.yaml`` starts with ``defaults: [/schema/controller@_here_: semox]``), so
a misspelt key or a value of the wrong type fails at composition, before Hydra creates a run
directory. :func:`validate` checks what composition lets through: keys added with ``+`` that
no schema has (:func:`check_keys`) and the range of every value (γ >= 0, m in 3 … 128, k in
``K_VALUES``, 0 < duration with series that fit on the disk, seed >= 0, θ in [0, 1), ...).
``gso-run`` calls it on the command line before Hydra runs (:mod:`sims.runner.preflight`) and
the runner again first thing in each job; if it fails there, the runner removes the run
directory Hydra has just created (it holds only .hydra/), so no half-written run is left. (A
Hydra callback cannot do it earlier: Hydra turns exceptions in callbacks into warnings.)

The rules (an integer >= 1, a finite number >= 0, ...) are ``gso_torch._checks``'; the values
of the controller, its model, the teacher, ``guidance.adaptive`` and γ's start are checked by
their constructors themselves (``Sox``, ``SeMoX``, ``DeepSox``, the teachers, ``AdaptiveGamma``:
:func:`_built_by` builds each at a tiny size, the teacher at the robot's n = m, and names the
refused key), the robot's segments by :data:`sims.robots.armband.SEGMENTS`, the Armband's own
range, and the robot schemas are the robots' signatures (:mod:`sims.robots.configs`).

Importing this module registers the schemas and the resolvers (``gso_gamma``,
``gso_any_positive``, ``gso_gamma_start``, ``gso_hydra_subdir``) that map ``guidance.gamma`` /
``guidance.gammas`` onto the controllers' arguments.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import torch
from hydra.core.config_store import ConfigStore
from hydra.errors import CompactHydraException
from hydra.utils import get_class
from omegaconf import II, MISSING, DictConfig, OmegaConf

from gso_torch._checks import (
    ArgumentError,
    check_int,
    is_integer,
    is_number,
    non_negative,
    positive_int,
    refusal,
)
from gso_torch.adaptive import AdaptiveGamma
from gso_torch.teachers import check_threshold
from sims.robots import configs as robot_configs
from sims.robots.armband import SEGMENTS
from sims.robots.description import PhysicsSpec

from .faults import FaultBounds

__all__ = [
    "ConfigError",
    "GuidanceConfig",
    "AdaptiveGammaConfig",
    "DemonstrationConfig",
    "MeasureConfig",
    "FaultConfig",
    "LiveConfig",
    "RunConfig",
    "SoxConfig",
    "SeMoXConfig",
    "MLPModelConfig",
    "DeepConfig",
    "DEPConfig",
    "NoTeacherConfig",
    "CrossMotorTeacherConfig",
    "PairwiseTeacherConfig",
    "MotorSignalTeacherConfig",
    "SensorTeacherConfig",
    "CrossSensorTeacherConfig",
    "check_keys",
    "validate",
    "check_overrides",
    "register",
]


class ConfigError(CompactHydraException):
    """A config value outside its allowed range; Hydra prints only this message."""


# --------------------------------------------------------------------------- top level


@dataclass
class AdaptiveGammaConfig:
    """``guidance.adaptive``: the rule of ``gso_torch.adaptive.AdaptiveGamma`` (docs/adaptive_gamma.md)."""

    gamma_min: float = 0.0005
    gamma_max: float = 0.03
    rate_up: float = 0.05
    """ln γ per second while the behaviour does not follow the teaching."""
    rate_down: float = 0.1
    """ln γ per second while guidance dominates (motor spread below spread_min)."""
    spread_min: float = 0.1
    amp_min: float = 0.3
    """rms of the motor values below which they are quiet (raise γ), not frozen."""
    change_min: float = 0.05
    """Smoothed rms change of the motor values per update (0.1 s) below which they are static (raise γ)."""
    error_max: float = 1.0
    speed_min: float = 0.3
    tau: float = 5.0
    signal: str = "teaching_error"
    """"teaching_error" (the robot's own signals) or "task_speed" (speed in the desired direction)."""
    direction: int = 1


@dataclass
class GuidanceConfig:
    """Strength of the guidance (the paper's γ, γ_S)."""

    gamma: float = II("gso_gamma_start:${guidance.adapt}")
    """Guidance factor γ >= 0, shared by all robots of the batch (with ``adapt``: γ's start).
    Not given: 0, or with ``adapt`` :data:`ADAPT_GAMMA_START` (``AdaptiveGamma``'s gamma0)."""
    gammas: list[float] | None = None
    """Optional per-robot γ for a batched run (length batch_size); overrides ``gamma``."""
    adapt: bool = False
    """Adapt γ during the run (``adaptive``'s rule, bounded by its gamma_min/gamma_max)."""
    adaptive: AdaptiveGammaConfig = field(default_factory=AdaptiveGammaConfig)


@dataclass
class DemonstrationConfig:
    """``experiment=demonstration``: phase 1 of teaching by demonstration (docs/demonstration.md)."""

    direction: int = 1
    """+1: the ring is rolled forward, −1: backward."""
    duration: float = 40.0
    """Simulated seconds of the demonstration (phase 2 lasts ``duration`` of the top level)."""
    torque: float = 8.0
    """The push, N·m about the ring axis (all plates together)."""
    servos: str = "holding"
    """"holding" (servo targets at rest) or "following" (targets = measured angles, compliant)."""
    lag: int = 1
    """Lag of the correlations, control steps."""
    estimator: str = "circulant"
    """"circulant" (one shift for all channels) or "argmax" (each channel its own source)."""
    min_activity: float = 0.05
    """Least mean sensor std: below it the demonstration showed too little motion."""
    teach_space: str = "sensor"
    """"sensor": cross-sensor teaching (the paper's proposal); "motor": the π as cross-motor coupling."""
    threshold: float = 0.0
    """θ of the derived teacher."""


@dataclass
class MeasureConfig:
    """Parameters of the measures (stated again in metrics.json)."""

    tts_threshold: float = 0.2
    """tts: speed threshold in m/s in the guided direction."""
    tts_window_s: float = 10.0
    """tts: window length in seconds."""
    coverage_boxes: int = 300
    """Area coverage: boxes per side of the arena floor."""


@dataclass
class FaultConfig(FaultBounds):
    """The fault checks' bounds (:class:`~sims.runner.faults.FaultBounds`) and the disk check."""

    min_free_mb: float = 50.0
    """Free space the run dir's disk must have at the start, MB."""


@dataclass
class LiveConfig:
    """``live.*``: the live page of a run (``live=true``; docs/running.md, docs/live.md)."""

    enabled: bool = False
    """Serve the page while the run goes on (``live=true`` is short for ``live.enabled=true``)."""
    host: str = "127.0.0.1"
    """The interface the page binds; another than localhost needs the access token."""
    port: int = 8080
    """The TCP port of the page, 1 … 65535."""
    token: str | None = None
    """The access token the page and its API require; null: generated when ``host`` is not
    localhost (printed once in the URL), none on localhost."""
    update_hz: float = 20.0
    """Updates of the page per wall-clock second (> 0)."""


@dataclass
class RunConfig:
    """The top-level config of ``gso-run`` (groups: robot, controller, teacher, experiment)."""

    experiment_name: str = "default"
    """Name of the experiment (fig2, fig4, ...); gso-report picks its figure from it."""
    robot: Any = MISSING
    """The robot (group ``robot``, schemas in sims.robots.configs)."""
    controller: Any = MISSING
    """The controller (group ``controller``)."""
    teacher: Any = MISSING
    """The teacher (group ``teacher``; ``none`` for plain homeokinesis)."""
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    demonstration: DemonstrationConfig | None = None
    """Set by ``experiment=demonstration``: phase 1 (the ring rolled passively) before the run."""
    measures: MeasureConfig = field(default_factory=MeasureConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    resume: bool = False
    """Continue the run in hydra.run.dir from its checkpoint.pt (skip it if it finished)."""
    replay: str | None = None
    """A run directory whose ``events.jsonl`` this run reapplies at the same control steps."""
    live: LiveConfig = field(default_factory=LiveConfig)
    duration: float = 60.0
    """Simulated seconds."""
    seed: int = 0
    """Seed of the run (robot i of a batch gets seed + i)."""
    batch_size: int = 1
    """Robots simulated together in one process with one batched agent."""
    workers: int | None = None
    """Processes a batch is split over (sims.runner.workers); None: one per core for a single
    run (at most batch_size), 1 in a multirun job."""
    log_every: int = 10
    """Control steps between two TensorBoard dumps (10 = 0.1 s)."""
    figure_every: float = 60.0
    """Simulated seconds between two figures (C heat map, trajectory); 0 = only at the end."""
    checkpoint_every: float = 300.0
    """Simulated seconds between checkpoints; 0 = only at the end."""
    timeseries_every: int = 10
    """Decimation of x and y in timeseries.npz (t, v, com, k, omega_z are kept at full rate)."""
    progress: bool = True
    """Show a progress bar (only on a TTY)."""


# --------------------------------------------------------------------------- controller


@dataclass
class MLPModelConfig:
    """The MLP forward model (n_sensors, n_motors, batch_size come from the robot)."""

    _target_: str = "gso_torch.MLPForwardModel"
    hidden: int = 32
    extended: bool = True


@dataclass
class SoxConfig:
    """``gso_torch.Sox``; ``gamma`` and ``teaching`` follow ``guidance``."""

    _target_: str = "gso_torch.Sox"
    teaching: Any = "${gso_any_positive:${guidance.gamma},${guidance.gammas}}"
    gamma: Any = "${gso_gamma:${guidance.gamma},${guidance.gammas}}"
    init_feedback: float = 1.0
    eps_c: float = 0.1
    eps_a: float = 0.1
    damping: float = 1e-5
    causeaware: float = 0.01
    extended_model: bool = True
    model: Any = None
    device: str = "cpu"
    """Torch device of the agent, e.g. cuda (the robots stay on the CPU; docs/running.md)."""
    nonfinite: str = "hold"
    """NaN/Inf sensor values: "hold" the last finite value and count it, or "raise" (stop)."""


@dataclass
class SeMoXConfig:
    """``gso_torch.SeMoX``; ``gamma_teach`` follows ``guidance`` (defaults: docs/robots.md)."""

    _target_: str = "gso_torch.SeMoX"
    c_init: float = 0.5
    eps_c: float = 0.1
    eps_a: float = 0.1
    gamma_teach: Any = "${gso_gamma:${guidance.gamma},${guidance.gammas}}"
    gamma_cont: float = 0.005
    root_error: int = 3
    device: str = "cpu"
    """Torch device of the agent, e.g. cuda (the robots stay on the CPU; docs/running.md)."""
    nonfinite: str = "hold"
    """NaN/Inf sensor values: "hold" the last finite value and count it, or "raise" (stop)."""


# --------------------------------------------------------------------------- controller=deep
# gso_torch.DeepSox: Sox's rules for a deep controller and the MLP model (docs/neural.md).


@dataclass
class DeepConfig:
    """``gso_torch.DeepSox`` (an ``MLPController`` and the MLP model); ``gamma``/``teaching``
    follow ``guidance``."""

    _target_: str = "gso_torch.DeepSox"
    teaching: Any = "${gso_any_positive:${guidance.gamma},${guidance.gammas}}"
    gamma: Any = "${gso_gamma:${guidance.gamma},${guidance.gammas}}"
    init_feedback: float = 1.0
    """c_init: the controller starts as tanh(c_init x)."""
    hidden: list[int] = field(default_factory=lambda: [32])
    """Hidden-layer widths of the controller, e.g. [64, 64]."""
    skip: bool = True
    """Keep the linear path C x beside the hidden layers."""
    seed: int = 0
    """Seed of the controller's initialisation."""
    model_hidden: int = 32
    """Width of the MLP forward model's hidden layer."""
    eps_c: float = 0.1
    eps_a: float = 0.1
    damping: float = 1e-5
    causeaware: float = 0.01
    extended_model: bool = True
    dtype: str = "float64"
    """float64 or float32."""
    device: str = "cpu"
    """Torch device of the agent, e.g. cuda (the robots stay on the CPU; docs/running.md)."""
    nonfinite: str = "hold"
    """NaN/Inf sensor values: "hold" the last finite value and count it, or "raise" (stop)."""


# --------------------------------------------------------------------------- controller=dep
# gso_torch.DEP: differential extrinsic plasticity (Der & Martius 2015; docs/dep.md).


@dataclass
class DEPConfig:
    """``gso_torch.DEP``; ``gamma_teach`` follows ``guidance`` (defaults: DEP-RL's, docs/dep.md)."""

    _target_: str = "gso_torch.DEP"
    kappa: float = 100.0
    """κ > 0, the gain of y = tanh(κ q + h)."""
    tau: int = 20
    """τ, control steps of the correlation window (or time constant)."""
    time_dist: int = 5
    """Δt, control steps between the two correlated velocities."""
    smoothing: float = 2.0
    """s >= 1, the sensors' running average (1 = none)."""
    bias_rate: float = 2e-5
    bias_decay: float = 1e-3
    normalisation: str = "independent"
    """independent (per motor row), global or none."""
    q_norm: str = "l2"
    """l2, max or none."""
    averaging: str = "window"
    """window (DEP-RL's) or exponential (the paper's)."""
    model_scale: float = 1.0
    """The inverse model M = model_scale [I 0] (1 for servo robots; DEP-RL's muscles: -1)."""
    gamma_teach: Any = "${gso_gamma:${guidance.gamma},${guidance.gammas}}"
    device: str = "cpu"
    """Torch device of the agent, e.g. cuda (the robots stay on the CPU; docs/running.md)."""
    nonfinite: str = "hold"
    """NaN/Inf sensor values: "hold" the last finite value and count it, or "raise" (stop)."""


# --------------------------------------------------------------------------- teacher


@dataclass
class NoTeacherConfig:
    """No teacher: plain homeokinesis."""

    _target_: Any = None


@dataclass
class CrossMotorTeacherConfig:
    """``CrossMotorTeacher``: π(i) = (i + k + ⌊m/2⌋) mod m on ``connections`` motors."""

    _target_: str = "gso_torch.teachers.CrossMotorTeacher"
    k: int = 1
    """Shift k in ``gso_torch.teachers.K_VALUES`` (1 = forward)."""
    connections: int | None = None
    """Number l of cross-motor connections, equally spaced; null = all m."""
    switch_every: int | None = None
    """Control steps between switches of k through ``k_sequence``; null = fixed k."""
    k_sequence: list[int] = field(default_factory=lambda: [0, 1])
    threshold: float = 0.4
    permutation: list[int] | None = None
    """Explicit map: motor i is taught by motor permutation[i]; null = the robot's default (the
    ARMBAND's ring formula with k, a model robot's ``default_teacher_map``)."""


@dataclass
class PairwiseTeacherConfig:
    """``PairwiseTeacher``: symmetric motor pairs (TWOWHEELED: π = (1, 0))."""

    _target_: str = "gso_torch.teachers.PairwiseTeacher"
    threshold: float = 0.0


@dataclass
class MotorSignalTeacherConfig:
    """``MotorSignalTeacher``: a sine ``amplitude · sin(2π frequency t dt + phase)`` per motor.

    ``dt`` is the robot's ``control_dt``, passed when the teacher is built.
    """

    _target_: str = "gso_torch.teachers.MotorSignalTeacher"
    amplitude: float = 0.8
    frequency: float = 0.5
    """Hz."""
    phase: float = 0.0


@dataclass
class SensorTeacherConfig:
    """``SensorTeacher``: a fixed sensor target (null = all zeros, n_sensors values)."""

    _target_: str = "gso_torch.teachers.SensorTeacher"
    target: list[float] | None = None


@dataclass
class CrossSensorTeacherConfig:
    """``CrossSensorTeacher``: the cross-motor permutation applied to the sensors.

    ``perm`` null: π(i) = (i + k + ⌊n/2⌋) mod n over the n sensors.
    """

    _target_: str = "gso_torch.teachers.CrossSensorTeacher"
    perm: list[int] | None = None
    k: int = 1
    threshold: float = 0.0


# --------------------------------------------------------------------------- validation

#: γ's start value of ``guidance.adapt=true`` without ``guidance.gamma``: the default ``gamma0``
#: of :class:`gso_torch.adaptive.AdaptiveGamma` (docs/adaptive_gamma.md).
ADAPT_GAMMA_START: float = inspect.signature(AdaptiveGamma).parameters["gamma0"].default

#: Largest ``measures.coverage_boxes`` (the visited-box grid is boxes² bytes per robot).
MAX_COVERAGE_BOXES = 3000


def _fail(key: str, value: Any, allowed: str) -> None:
    raise ConfigError(f"gso-run: invalid value {key}={value!r}; allowed: {allowed}")


_number = is_number
_integer = is_integer


def _checked(key: str, check: Callable[..., Any], value: Any, *args: Any) -> None:
    """One of ``gso_torch._checks``' rules on ``value``, its refusal naming ``key``."""
    try:
        check(key, value, *args)
    except ArgumentError as e:
        _fail(key, value, e.allowed)


def _schema_of(node: DictConfig) -> type | None:
    """The schema dataclass of a config node: its structured type, or the schema whose
    ``_target_`` it names (the robots' YAML files); None for nodes without one."""
    t = OmegaConf.get_type(node)
    if t is not None and dataclasses.is_dataclass(t):
        return t
    target = node.get("_target_") if "_target_" in node else None
    for schema in (robot_configs.ArmbandConfig, robot_configs.TwoWheeledConfig, robot_configs.ModelConfig,
                   robot_configs.SnakeConfig, robot_configs.HexapodConfig):
        if target == getattr(schema, "_target_", None):
            return schema
    return None


def check_keys(cfg: DictConfig, path: str = "", schema: type | None = RunConfig) -> None:
    """Every key of ``cfg`` (also one added with ``+``) is a field of its node's schema.

    Raises:
        ConfigError: Naming the first unknown key and the valid keys at its level.
    """
    if schema is None:
        return
    allowed = [f.name for f in dataclasses.fields(schema)]
    for key in map(str, cfg):
        if not path and key == "hydra":
            continue
        if key not in allowed:
            where = path.rstrip(".") or "the top level"
            raise ConfigError(f"gso-run: unknown key {path}{key}; valid keys at {where}: "
                              f"{', '.join(k for k in allowed if k != '_target_')}")
        child = cfg._get_node(key)
        if isinstance(child, DictConfig) and not child._is_none():
            check_keys(child, f"{path}{key}.", _schema_of(child))


def _disk_bytes(path: str | os.PathLike[str] = ".") -> float:
    """Free disk space where the run writes (the working directory; inf if unknown)."""
    try:
        return float(shutil.disk_usage(path).free)
    except OSError:
        return math.inf


def _check_duration(cfg: DictConfig, segments: int | None) -> None:
    """duration > 0, and the run's files (series and motor log, streamed to disk as the run
    goes, then timeseries.npz) fit on the disk: memory does not depend on the duration."""
    if not _number(cfg.duration) or cfg.duration <= 0:
        _fail("duration", cfg.duration, "a number of simulated seconds > 0")
    steps = cfg.duration / PhysicsSpec.control_dt
    m = segments or 2
    # per robot-step: v, omega_z, com_xy (float64) in the series and again in timeseries.npz,
    # the motor log (m float64), sensors + motors (float32) every timeseries_every steps, twice
    per_step = cfg.batch_size * (2 * 32 + 8 * m + 2 * 4 * 2 * m / cfg.timeseries_every) + 2
    disk = _disk_bytes()
    if steps * per_step > disk:
        limit = disk / per_step * PhysicsSpec.control_dt
        _fail("duration", cfg.duration,
              f"simulated seconds in (0, {limit:.4g}]: the series and motor log of "
              f"batch_size={cfg.batch_size} robot(s) must fit in the {disk / 2**30:.0f} GiB free "
              "on this disk")


def validate(cfg: DictConfig) -> None:
    """Check the keys and the ranges of a composed config.

    Args:
        cfg: The composed config (with or without the ``hydra`` node).

    Raises:
        ConfigError: Naming the first unknown key, or the first key whose value is out of range
            and the allowed values.
    """
    check_keys(cfg)
    for key in ("batch_size", "log_every", "timeseries_every"):
        _checked(key, positive_int, cfg[key])
    workers = cfg.get("workers")
    if workers is not None and (not _integer(workers) or workers < 1):
        _fail("workers", workers, "null (one per core, at most batch_size) or an integer >= 1")
    if not _integer(cfg.seed) or not 0 <= cfg.seed <= 2**32 - cfg.batch_size:
        _fail("seed", cfg.seed, f"an integer in 0 … 2**32 - batch_size = {2**32 - cfg.batch_size}")
    for key in ("figure_every", "checkpoint_every"):
        if not _number(cfg[key]) or cfg[key] < 0:
            _fail(key, cfg[key], "simulated seconds >= 0 (0 = only at the end)")
    g = cfg.guidance
    _checked("guidance.gamma", non_negative, g.gamma)
    if g.gammas is not None:
        if len(g.gammas) != cfg.batch_size:
            _fail("guidance.gammas", list(g.gammas), f"a list of batch_size={cfg.batch_size} numbers")
        if not all(_number(x) and x >= 0 for x in g.gammas):
            _fail("guidance.gammas", list(g.gammas), "finite numbers >= 0")
    if g.adapt:
        _check_adaptive(g)
    if cfg.get("demonstration") is not None:
        _check_demonstration(cfg.demonstration, cfg.batch_size)
        if cfg.resume:
            _fail("resume", cfg.resume, "false with experiment=demonstration (run it again: it is short)")
    m = cfg.measures
    if not _number(m.tts_threshold) or m.tts_threshold < 0:
        _fail("measures.tts_threshold", m.tts_threshold, "a speed in m/s >= 0")
    if not _number(m.tts_window_s) or m.tts_window_s <= 0:
        _fail("measures.tts_window_s", m.tts_window_s, "seconds > 0")
    if not _integer(m.coverage_boxes) or not 1 <= m.coverage_boxes <= MAX_COVERAGE_BOXES:
        _fail("measures.coverage_boxes", m.coverage_boxes, f"an integer in 1 … {MAX_COVERAGE_BOXES}")
    f = cfg.faults
    for field_ in dataclasses.fields(FaultBounds):
        if not _number(f[field_.name]) or f[field_.name] <= 0:
            _fail(f"faults.{field_.name}", f[field_.name], "a finite number > 0")
    if not _number(f.min_free_mb) or f.min_free_mb < 0:
        _fail("faults.min_free_mb", f.min_free_mb, "a number of MB >= 0")
    _check_live(cfg)

    robot = cfg.robot
    segments = robot.get("segments") if isinstance(robot, DictConfig) else None
    if segments is not None and isinstance(robot, DictConfig) and _schema_of(robot) is robot_configs.ArmbandConfig:
        _checked("robot.segments", check_int, segments, *SEGMENTS)  # the Armband's own range
    if isinstance(robot, DictConfig):
        engines = ("pybullet", "mujoco")
        if robot.get("engine", "pybullet") not in engines:
            _fail("robot.engine", robot.get("engine"), " or ".join(engines))
        _check_physics(robot, segments)
    _check_duration(cfg, segments)
    _check_controller(cfg.controller, cfg.batch_size)
    _check_teacher(cfg.teacher, _robot_size(robot))


def _check_live(cfg: DictConfig) -> None:
    """``live.*`` and ``replay`` (the directory itself is read by the runner, sims.runner.events)."""
    live = cfg.get("live")
    if live is not None:
        if not isinstance(live.host, str) or not live.host:
            _fail("live.host", live.host, "an interface name or address, e.g. 127.0.0.1")
        if not _integer(live.port) or not 1 <= live.port <= 65535:
            _fail("live.port", live.port, "an integer in 1 … 65535")
        if live.token is not None and (not isinstance(live.token, str) or not live.token):
            _fail("live.token", live.token, "a non-empty string, or null (generated off localhost)")
        if not _number(live.update_hz) or live.update_hz <= 0:
            _fail("live.update_hz", live.update_hz, "updates per second > 0")
    replay = cfg.get("replay")
    if replay is not None:
        if not isinstance(replay, str) or not replay:
            _fail("replay", replay, "a run directory (with events.jsonl), or null")
        if cfg.resume:
            _fail("replay", replay, "null with resume=true (a resumed run reapplies its own events)")
        if cfg.get("demonstration") is not None:
            _fail("replay", replay, "null with experiment=demonstration")


def _plain(value: Any) -> Any:
    """A config value as plain Python (lists and dicts resolved)."""
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def _constructed(prefix: str, node: DictConfig, build: Callable[[], Any],
                 names: dict[str, tuple[str, Any]] | None = None) -> None:
    """Leave the value checks of ``node`` to the constructor that ``build`` calls: its refusal
    (``gso_torch._checks``: ``NAME must be ALLOWED, got VALUE``) names ``prefix.NAME``, or the
    key ``names`` gives for an argument under another name."""
    try:
        build()
    except (ValueError, TypeError) as e:
        found = refusal(e)
        if found is None:
            raise ConfigError(f"gso-run: invalid {prefix} config: {e}") from None
        name, allowed = found
        key, value = (names or {}).get(name, (f"{prefix}.{name}", _plain(node.get(name))))
        _fail(key, value, allowed)


def _built_by(prefix: str, node: DictConfig, dims: dict[str, Any], fixed: dict[str, Any] | None = None) -> None:
    """Build ``node``'s ``_target_`` with its values (``fixed`` in place of some), and the
    ``dims`` its signature takes; the refusal names the key (:func:`_constructed`)."""
    try:
        cls = get_class(str(node._target_))
    except Exception:  # noqa: BLE001 - Hydra raises several kinds for a name it cannot import
        _fail(f"{prefix}._target_", node._target_, "an importable class")
        return
    params = inspect.signature(cls).parameters
    kwargs = {str(k): _plain(node[k]) for k in node if k != "_target_"}
    kwargs.update({k: v for k, v in (fixed or {}).items() if k in kwargs})
    kwargs.update({k: v for k, v in dims.items() if k in params})
    _constructed(prefix, node, partial(cls, **kwargs))


def _robot_size(robot: Any) -> int | None:
    """n = m of the robot where the config tells it (ARMBAND: its segments, TWOWHEELED: 2)."""
    if not isinstance(robot, DictConfig):
        return None
    if _schema_of(robot) is robot_configs.TwoWheeledConfig:
        return 2
    if _schema_of(robot) is robot_configs.ModelConfig:
        return _model_description(robot).n_motors
    if _schema_of(robot) is robot_configs.HexapodConfig:
        return 18
    if _schema_of(robot) is robot_configs.SnakeConfig:  # a chain of segments has segments - 1 hinges
        segments = robot.get("segments")
        return int(segments) - 1 if _integer(segments) else None
    segments = robot.get("segments")
    return int(segments) if _integer(segments) else None


def _model_description(robot: DictConfig) -> Any:
    """The description a model-file robot's config reads (sims.robots.modelfile), read once per
    config; a missing file, a format its engine cannot read, no motor joint or an actuator the
    wiring cannot drive is one line naming robot.file (or the key refused)."""
    from sims.robots.modelfile import read_model

    args = {k: _plain(robot.get(k)) for k in ("sensors", "physics_dt", "servo_kp", "servo_kd",
                                               "max_torque", "max_speed", "speed_cap") if k in robot}
    try:
        return read_model(_plain(robot.get("file")), str(robot.get("engine", "mujoco")), **args)
    except ImportError as e:
        raise ConfigError(f"gso-run: robot=model reads its file with MuJoCo: {e}") from None
    except (ValueError, TypeError) as e:
        text = str(e)
        raise ConfigError(f"gso-run: invalid value {text}" if text.startswith("robot.")
                          else f"gso-run: invalid value robot.{text}") from None


def _check_permutation(value: Any, size: int | None) -> None:
    """``teacher.permutation``: null, or motor i's source for every motor, each in [0, m)."""
    if value is None:
        return
    n = "m" if size is None else str(size)
    allowed = f"null (the robot's default map) or a list of {n} motor indices in [0, {n})"
    if not isinstance(value, list) or not value or not all(_integer(v) for v in value):
        _fail("teacher.permutation", value, allowed)
    if size is not None and (len(value) != size or not all(0 <= v < size for v in value)):
        _fail("teacher.permutation", value, allowed)


def _check_adaptive(g: DictConfig) -> None:
    """``guidance.adaptive`` and γ's start: the checks of :class:`AdaptiveGamma` itself."""
    kwargs = {str(k): g.adaptive[k] for k in g.adaptive}
    key = "guidance.gamma" if g.gammas is None else "guidance.gammas"
    for x in [g.gamma] if g.gammas is None else list(g.gammas):
        _constructed("guidance.adaptive", g.adaptive, partial(AdaptiveGamma, 1, gamma0=x, **kwargs),
                     {"gamma0": (key, x)})


def _check_demonstration(d: DictConfig, batch_size: int) -> None:
    if d.direction not in (-1, 1):
        _fail("demonstration.direction", d.direction, "1 (forward) or -1 (backward)")
    if not _number(d.duration) or d.duration <= 0:
        _fail("demonstration.duration", d.duration, "simulated seconds > 0")
    if not _number(d.torque) or d.torque < 0:
        _fail("demonstration.torque", d.torque, "N·m >= 0")
    if d.servos not in ("holding", "following"):
        _fail("demonstration.servos", d.servos, "holding or following")
    if not _integer(d.lag) or d.lag < 1:
        _fail("demonstration.lag", d.lag, "an integer >= 1 (control steps)")
    if d.estimator not in ("circulant", "argmax"):
        _fail("demonstration.estimator", d.estimator, "circulant or argmax")
    if not _number(d.min_activity) or d.min_activity < 0:
        _fail("demonstration.min_activity", d.min_activity, "a finite number >= 0")
    if d.teach_space not in ("sensor", "motor"):
        _fail("demonstration.teach_space", d.teach_space, "sensor or motor")
    try:
        check_threshold(d.threshold)  # the teacher's own rule (it becomes the teacher's θ)
    except ArgumentError as e:
        _fail("demonstration.threshold", d.threshold, e.allowed)
    if batch_size != 1:
        _fail("batch_size", batch_size, "1 with experiment=demonstration")


def _check_device(value: Any) -> None:
    """``controller.device``: a device string torch parses, that exists and holds values."""
    allowed = "cpu, cuda, cuda:<index> or another device this torch has (docs/running.md)"
    try:
        device = torch.device(value) if isinstance(value, str) else None
    except (RuntimeError, ValueError):
        device = None
    if device is None or device.type == "meta":  # meta tensors hold no values to run on
        _fail("controller.device", value, allowed)
        return
    if device.type == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ConfigError(f"gso-run: invalid value controller.device={value!r}: no CUDA device "
                              "is available on this machine; allowed: cpu")
        if device.index is not None and device.index >= count:
            _fail("controller.device", value, f"cpu, cuda or cuda:0 … cuda:{count - 1}")
    elif device.type != "cpu":
        try:
            torch.empty(1, device=device)
        except (RuntimeError, AssertionError):
            _fail("controller.device", value, allowed)


def _check_controller(ctrl: DictConfig, batch_size: int) -> None:
    """The controller's values, checked by its constructor (and the model's by the model's), at
    n = m = 2 on the CPU: the checks depend neither on the robot's size nor on the device, which
    :func:`_check_device` checks."""
    if "device" in ctrl:
        _check_device(ctrl.device)
    if ctrl.get("_target_") is None:
        return
    dims = {"n_sensors": 2, "n_motors": 2, "batch_size": batch_size}
    model = ctrl.get("model")
    if isinstance(model, DictConfig) and model.get("_target_") is not None:
        _built_by("controller.model", model, {**dims, "batch_size": 1})
    _built_by("controller", ctrl, dims, {"model": None, "device": "cpu"})


def _check_teacher(t: DictConfig, size: int | None) -> None:
    """The teacher's values, checked by its constructor at the robot's n = m (unknown: large
    enough for the teacher's own connections)."""
    if t.get("_target_") is None:
        return
    if "permutation" in t:
        _check_permutation(_plain(t.permutation), size)
        t = OmegaConf.masked_copy(t, [str(k) for k in t if k != "permutation"])
    if size is None:
        given = t.get("connections")
        size = max(2, int(given)) if _integer(given) else 2
    _built_by("teacher", t, {"n_sensors": size, "n_motors": size, "dt": PhysicsSpec.control_dt})


def _check_physics(robot: DictConfig, segments: Any) -> None:
    """physics_dt: divides the robots' control step, and (ARMBAND) within the servo stability limit."""
    dt = robot.get("physics_dt")
    if dt is None:
        return
    control_dt = PhysicsSpec.control_dt
    if not _number(dt) or dt <= 0 or dt > control_dt:
        _fail("robot.physics_dt", dt, f"null (auto) or seconds in (0, {control_dt}]")
    n = control_dt / dt
    if abs(n - round(n)) > 1e-9:
        _fail("robot.physics_dt", dt, f"null (auto) or {control_dt}/k for an integer k "
              f"({control_dt:g}, {control_dt / 2:g}, {control_dt / 4:g}, ...): the control step must be "
              "whole substeps")
    target = str(robot.get("_target_", "")).lower()
    if not target.endswith("armband") or robot.get("engine", "pybullet") != "pybullet" or "mujoco" in target:
        return  # the stiffness limit below is PyBullet's ARMBAND calibration
    try:
        from sims.robots.armband import STIFFNESS_STEP_LIMIT, auto_physics_dt
        from sims.robots.description import armband_description
    except ImportError:  # the robots package without the calibration: nothing to check against
        return
    try:
        desc = armband_description(
            int(segments if segments is not None else 13),
            servo_kp=float(robot.get("servo_kp", 5.0)),
            servo_scaling_exponent=float(robot.get("servo_scaling_exponent", 1.5)),
        )
    except (TypeError, ValueError):
        return  # the robot's own checks name the bad key
    kp = desc.servo_spec.kp
    if kp * dt * dt > STIFFNESS_STEP_LIMIT:
        limit = auto_physics_dt(desc)
        raise ConfigError(
            f"gso-run: invalid value robot.physics_dt={dt!r}: above the stable limit {limit:g} s "
            f"for kp={kp:.3g} N·m/rad (m={desc.segments}; "
            f"kp·dt² must be <= {STIFFNESS_STEP_LIMIT:g}); use physics_dt=null (auto) or <= {limit:g}"
        )


# --------------------------------------------------------------------------- registration


def _gso_gamma(gamma: float, gammas: Any) -> Any:
    return list(gammas) if gammas is not None else gamma


def _gso_gamma_start(adapt: Any) -> float:
    """``guidance.gamma`` when not given: 0, or with ``guidance.adapt`` γ's default start."""
    return ADAPT_GAMMA_START if bool(adapt) else 0.0


def _gso_any_positive(gamma: float, gammas: Any) -> bool:
    values = list(gammas) if gammas is not None else [gamma]
    return any(float(v) > 0 for v in values)


def _gso_hydra_subdir(resume: Any) -> str | None:
    """Hydra's output_subdir: ``.hydra``, or none on ``resume=true`` (the run dir stays as it was)."""
    return None if bool(resume) else ".hydra"


#: Overrides left out of a sweep job's directory name (they do not tell the jobs apart).
_NOT_IN_JOB_NAME = ("experiment", "resume", "progress")
#: Overrides named first in a sweep job's name, in this order (what usually tells jobs apart).
_FIRST_IN_JOB_NAME = ("seed", "gamma", "gammas", "k", "k_sequence", "segments", "connections")


def _gso_job_name(num: Any, override_dirname: Any) -> str:
    """A sweep job's directory (and TensorBoard run) name from its overrides:
    ``guidance.gamma=0.003,seed=2`` -> ``seed=2,gamma=0.003`` (the last part of each key); the
    keys of :data:`_FIRST_IN_JOB_NAME` first, in that order, then the others in Hydra's (by
    name): TensorBoard's run list cuts a long name at its end, where Hydra's order put the
    seed. The job number where no override is left."""
    parts = []
    for item in str(override_dirname or "").split(","):
        key, eq, value = item.partition("=")
        if not eq or key.lstrip("+~") in _NOT_IN_JOB_NAME:
            continue
        parts.append(f"{key.lstrip('+~').rsplit('.', 1)[-1]}={value}".replace("/", "_"))
    first = {key: i for i, key in enumerate(_FIRST_IN_JOB_NAME)}
    parts.sort(key=lambda part: first.get(part.partition("=")[0], len(first)))  # stable
    return ",".join(parts) or str(num)


def check_overrides(cfg: DictConfig, overrides: Sequence[str]) -> None:
    """Refuse a command-line override that another key of ``cfg`` makes void.

    ``teacher.k`` with ``teacher.switch_every`` set: k then follows ``teacher.k_sequence``.

    Raises:
        ConfigError: Naming the overridden key, the key that overrides it and what to set.
    """
    keys = {o.partition("=")[0].lstrip("+~") for o in overrides}
    t = cfg.get("teacher")
    if "teacher.k" in keys and t is not None and t.get("switch_every") is not None:
        raise ConfigError(
            f"gso-run: teacher.k={t.get('k')} has no effect with teacher.switch_every="
            f"{t.switch_every}: k follows teacher.k_sequence={list(t.k_sequence)}; for a fixed k "
            "set teacher.switch_every=null, or give the values as teacher.k_sequence=[...]"
        )


def register() -> None:
    """Register the schemas and resolvers (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="run_schema", node=RunConfig)
    # under schema/, so that the group listings (`controller=...`) show only the real options
    for group, name, node in (
        ("controller", "sox", SoxConfig),
        ("controller", "semox", SeMoXConfig),
        ("controller", "mlp_model", MLPModelConfig),
        ("controller", "deep", DeepConfig),
        ("controller", "dep", DEPConfig),
        ("teacher", "none", NoTeacherConfig),
        ("teacher", "cross_motor", CrossMotorTeacherConfig),
        ("teacher", "pairwise", PairwiseTeacherConfig),
        ("teacher", "motor_signal", MotorSignalTeacherConfig),
        ("teacher", "sensor", SensorTeacherConfig),
        ("teacher", "cross_sensor", CrossSensorTeacherConfig),
    ):
        cs.store(group=f"schema/{group}", name=name, node=node)
    for name, fn in (("gso_gamma", _gso_gamma), ("gso_any_positive", _gso_any_positive),
                     ("gso_gamma_start", _gso_gamma_start),
                     ("gso_hydra_subdir", _gso_hydra_subdir), ("gso_job_name", _gso_job_name)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
    robot_configs.register()


register()
