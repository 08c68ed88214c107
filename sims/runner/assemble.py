"""Assembling one run from a composed config, for ``gso-run`` (:func:`sims.runner.cli.run`) and
the demonstration (:func:`sims.runner.demonstration.run_demonstration`).

:func:`build` instantiates the robot, the agent and the teacher; :func:`run_configs` gives the
resolved config of each robot of the batch as if it had been run alone (its ``config.yaml``);
:func:`run_spec` the :class:`~sims.runner.loop.RunSpec` of the loop. Both entry points import
this module, and it imports neither of them.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.errors import InstantiationException
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from gso_torch import GuidedAgent
from gso_torch.adaptive import AdaptiveGamma
from gso_torch.protocols import AgentLike, TeacherLike
from sims._stdio import import_quietly
from sims.robots.protocol import RobotLike

from . import config as _config  # registers schemas and resolvers
from .faults import FAULT_KEYS, FaultBounds
from .loop import RunSpec

__all__ = ["build", "container", "run_configs", "hparams", "fault_bounds", "run_spec"]


def _accepted(target: str, available: dict[str, Any]) -> dict[str, Any]:
    """The subset of ``available`` keyword arguments that ``target``'s constructor takes."""
    params = inspect.signature(get_class(target)).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return dict(available)
    return {k: v for k, v in available.items() if k in params}


def container(node: DictConfig) -> dict[str, Any]:
    """A config node as a plain dict, interpolations resolved."""
    c = OmegaConf.to_container(node, resolve=True)
    if not isinstance(c, dict):
        raise TypeError(f"expected a config node, got {type(c).__name__}")
    return {str(k): v for k, v in c.items()}


def _refused(part: str, e: Exception) -> _config.ConfigError:
    """A constructor's refusal as a one-line ConfigError (Hydra wraps it: show its cause)."""
    cause = e.__cause__ if isinstance(e, InstantiationException) and e.__cause__ else e
    return _config.ConfigError(f"gso-run: invalid {part} config: {cause}")


def build(cfg: DictConfig) -> tuple[RobotLike, AgentLike, TeacherLike | None]:
    """Instantiate robot, agent and teacher from a composed config.

    Returns:
        ``(robot, agent, teacher)``; ``teacher`` is ``None`` for ``teacher=none``.

    Raises:
        ConfigError: A constructor refused a value (its message names the argument).
    """
    import_quietly("pybullet")  # its build banner, printed from C
    B = int(cfg.batch_size)
    try:
        robot = instantiate(cfg.robot, batch_size=B, _convert_="all")
    except (ValueError, TypeError, InstantiationException) as e:
        raise _refused("robot", e) from None
    dims = {"n_sensors": robot.n_sensors, "n_motors": robot.n_motors, "batch_size": B}
    try:
        ctrl_cfg = container(cfg.controller)
        model_cfg = ctrl_cfg.pop("model", None)
        extra: dict[str, Any] = {}
        if model_cfg is not None:
            extra["model"] = instantiate(model_cfg, **_accepted(model_cfg["_target_"], dims))
        ctrl = instantiate(ctrl_cfg, **_accepted(ctrl_cfg["_target_"], dims), **extra)
        teacher = None
        if cfg.teacher.get("_target_") is not None:
            t_cfg = container(cfg.teacher)
            if "permutation" in t_cfg:  # the cross-motor map: given, or the robot's default
                perm = t_cfg.pop("permutation")
                if perm is None and hasattr(robot, "default_teacher_map"):
                    perm = robot.default_teacher_map()
                if perm is not None:
                    t_cfg["perm"] = perm
            t_dims = {**dims, "dt": float(robot.control_dt)}
            teacher = instantiate(t_cfg, **_accepted(t_cfg["_target_"], t_dims))
    except (ValueError, TypeError, InstantiationException) as e:
        robot.close()
        raise _refused("controller or teacher", e) from None
    sched = _gamma_schedule(cfg, B, robot.n_motors)
    return robot, GuidedAgent(ctrl, teacher, gamma_schedule=sched), teacher


def _gamma_schedule(cfg: DictConfig, B: int, n_motors: int) -> Any:
    """``guidance.adapt=true``: the adaptive γ (gso_torch.adaptive, docs/adaptive_gamma.md)."""
    if not cfg.guidance.get("adapt", False):
        return None
    g = cfg.guidance
    sched = AdaptiveGamma(B, gamma0=float(g.gamma), n_motors=n_motors, **container(g.adaptive))
    if g.gammas is not None:
        sched.gamma.copy_(sched.gamma.new_tensor([float(x) for x in g.gammas]))
    return sched


def run_configs(cfg: DictConfig, B: int) -> list[dict[str, Any]]:
    """One resolved config per robot of the batch, as if each had been run alone."""
    base = container(cfg)
    gammas = base["guidance"]["gammas"] or [base["guidance"]["gamma"]] * B
    out = []
    for b in range(B):
        c = container(cfg)
        c["seed"] = base["seed"] + b
        c["batch_size"] = 1
        c["guidance"] = {**c["guidance"], "gamma": float(gammas[b]), "gammas": None}
        for key in ("gamma", "gamma_teach"):
            if key in c["controller"]:
                c["controller"][key] = float(gammas[b])
        if "teaching" in c["controller"]:
            c["controller"]["teaching"] = float(gammas[b]) > 0
        out.append(c)
    return out


def hparams(c: dict[str, Any]) -> dict[str, Any]:
    """The HParams columns of one run (sims.runner.recorder.HPARAM_COLUMNS), as in force:
    with ``teacher.switch_every`` set, k follows ``k_sequence`` (``k`` is left empty)."""
    t = c["teacher"]
    switching = t.get("switch_every") is not None
    keys = {
        "experiment": c.get("experiment_name"),
        "robot": c["robot"].get("_target_", "").rsplit(".", 1)[-1].lower(),
        "engine": c["robot"].get("engine"),
        "segments": c["robot"].get("segments"),
        "controller": c["controller"].get("_target_", "").rsplit(".", 1)[-1],
        "teacher": (t.get("_target_") or "none").rsplit(".", 1)[-1],
        "k": None if switching else t.get("k"),
        "k_sequence": ",".join(map(str, t.get("k_sequence") or [])) if switching else None,
        "switch_every": t.get("switch_every"),
        "connections": t.get("connections"),
        "gamma": c["guidance"]["gamma"],
        "seed": c["seed"],
        "duration": c["duration"],
    }
    return {k: v for k, v in keys.items() if v is not None}


def fault_bounds(cfg: DictConfig) -> FaultBounds:
    """The run's ``faults.*`` bounds (sims.runner.faults)."""
    return FaultBounds(**{k: float(cfg.faults[k]) for k in FAULT_KEYS})


def run_spec(cfg: DictConfig, run_cfgs: Sequence[dict[str, Any]], run_dirs: Sequence[Path],
             checkpoint_dir: Path) -> RunSpec:
    """The loop's :class:`~sims.runner.loop.RunSpec` of a run of ``cfg``.

    Args:
        cfg: The composed config.
        run_cfgs: One config per robot (:func:`run_configs`): their γ and HParams.
        run_dirs: One output directory per robot.
        checkpoint_dir: Where the batch's checkpoint goes.
    """
    return RunSpec(
        duration=float(cfg.duration),
        seed=int(cfg.seed),
        gammas=[c["guidance"]["gamma"] for c in run_cfgs],
        run_dirs=list(run_dirs),
        checkpoint_dir=Path(checkpoint_dir),
        log_every=int(cfg.log_every),
        figure_every=float(cfg.figure_every),
        checkpoint_every=float(cfg.checkpoint_every),
        timeseries_every=int(cfg.timeseries_every),
        progress=bool(cfg.progress),
        tts_threshold=float(cfg.measures.tts_threshold),
        tts_window_s=float(cfg.measures.tts_window_s),
        coverage_boxes=int(cfg.measures.coverage_boxes),
        hparams=[hparams(c) for c in run_cfgs],
        extra_checkpoint={"config": container(cfg)},
        faults=fault_bounds(cfg),
        device=str(cfg.controller.get("device", "cpu")),
    )
