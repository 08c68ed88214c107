"""The plan of the whole reproduction: every figure's runs, from ``conf/experiment/<figure>.yaml``.

Each figure's experiment file names its sweep (``hydra.sweeper.params``: the swept key, e.g.
``guidance.gamma``, and ``seed``). :func:`build_plan` turns it into :class:`Task` s: one
``gso-run`` process per value of the swept key and per chunk of at most ``max_batch``
consecutive seeds, run as one batch (``batch_size = B``, ``seed`` = the chunk's first seed: robot
b gets seed + b, and ``robot.lane_offset`` = the chunk's place in the full batch, so that a
chunk's robots are those of the whole batch, bit for bit in PyBullet). The plan covers each sweep
exactly: every (value, seed) pair once.

``scale`` < 1 is a quick look: ``max(1, round(n · scale))`` seeds per value (the first ones) and
runs of ``max(quick, duration · scale)`` simulated seconds, where ``quick`` is the duration of the
figure's quick variant (``conf/experiment/<figure>_quick.yaml``), which is past that figure's
onset; a switching teacher's period shrinks with the run, but not below the quick variant's.

A task's cost is its robot-seconds times the measured cost factor of its :attr:`Task.cost_class`
(robot kind, size, engine, physics step and batch size: a ring of 40 plates costs about 5× one of
13), :mod:`sims.reproduce.calibrate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

__all__ = ["FIGURES", "FIGURE_ENGINES", "FIGURE_OVERRIDES", "ENGINE_KEYS", "Engine", "DOCS_DIRS", "Task", "PlanError", "build_plan",
           "parse_figures", "check_scale", "task_dir", "engine_differences"]

#: The paper's figures, each an experiment file ``conf/experiment/<name>.yaml`` with a sweep.
FIGURES = ("fig2", "fig4", "fig5", "fig6a", "fig6b")

@dataclass(frozen=True)
class Engine:
    """The physics a figure is reproduced with: its gso-run overrides and why (one sentence)."""

    overrides: tuple[str, ...]
    reason: str

    def describe(self) -> str:
        """``robot.engine=mujoco robot.physics_dt=0.0025: why`` (no overrides: PyBullet)."""
        return f"{' '.join(self.overrides) or 'PyBullet (the default, no overrides)'}: {self.reason}"


#: PyBullet, the default (0.005-s step): the engine this README's Figs. 2, 4 and 5 were measured with.
PYBULLET = Engine((), "docs/reproduction/README.md's tables of this figure were measured with "
                      "it; in the fast mode (γ_S >= 0.01) its ring is held by the speed cap "
                      "(docs/fidelity.md §3(k))")
#: MuJoCo at twice its default step, ARMBAND's default integrator named (so that runs on disk
#: record it): the γ_S 0.003 targets hold there and it is about 1.6× cheaper than the default step.
MUJOCO_COARSE = Engine(("robot.engine=mujoco", "robot.physics_dt=0.0025", "robot.integrator=implicitfast"),
                       "at γ_S 0.003 (these figures' γ) the γ_S 0.003 speeds and onsets and Fig. 6a's "
                       "start times hold at this step with implicitfast, the fast mode's two "
                       "directions 4 % apart; its mean speed is 31 % above PyBullet's, one point "
                       "outside the engines' 30 % (docs/fidelity.md §5); about 1.6× cheaper than "
                       "the default step")
#: MuJoCo at its default step (0.00125 s) and integrator: its ring rolls at its own speed in the
#: fast mode.
MUJOCO_DEFAULT = Engine(("robot.engine=mujoco", "robot.integrator=implicitfast"),
                        "PyBullet's ring has no fast mode of its own: the speed cap holds it (cap "
                        "at 1-24 % of control steps after the onset at γ_S 0.01), and without "
                        "the cap it blows up; MuJoCo's rolls at its own speed, closure < 3 mm, "
                        "and meets every target of docs/fidelity.md §5 at its defaults "
                        "(docs/fidelity.md §3(k))")
#: TWOWHEELED on PyBullet, the default (no ring, no fast mode).
TWOWHEELED_PYBULLET = Engine((), "docs/reproduction/README.md's Fig. 2 tables were measured "
                                 "with it")

#: The engine of each figure, the one place it is chosen (printed by --dry-run, --estimate, at
#: the start of a run and in reproduce.md; docs/reproduction/README.md, "The engine of each
#: figure"). A figure's engine is one line here, e.g. ``"fig4": PYBULLET`` for the engine its
#: README tables were measured with.
FIGURE_ENGINES: dict[str, Engine] = {
    "fig2": TWOWHEELED_PYBULLET,
    "fig4": MUJOCO_DEFAULT,
    "fig5": MUJOCO_DEFAULT,
    "fig6a": MUJOCO_COARSE,
    "fig6b": MUJOCO_COARSE,
}

#: Each figure's engine overrides (:data:`FIGURE_ENGINES`).
FIGURE_OVERRIDES: dict[str, tuple[str, ...]] = {f: e.overrides for f, e in FIGURE_ENGINES.items()}

#: The keys a run on disk must share with the plan to be kept or resumed (besides ``--set``'s):
#: the physics every figure's engine is made of.
ENGINE_KEYS = ("robot.engine", "robot.physics_dt", "robot.integrator")

#: Every run's overrides beyond its figure's: no TensorBoard figures (the report draws its own),
#: no progress bar (the runs' output is a log) and one process per core: one thread per run
#: (``robot.threads=1``) and one worker process per run (``workers=1``, given only where the
#: config has that key): the scheduler runs ``--jobs`` processes, and a batch's own threads or
#: workers on top would only share the cores; the results do not depend on them. None of them
#: depends on ``--jobs``, so a rerun with other ``--jobs`` still resumes.
_COMMON = ("figure_every=0", "progress=false", "robot.threads=1", "workers=1")

#: Where ``--write-docs`` puts each figure's report inside docs/reproduction/: the directories
#: its README cites for the paper-size runs on each figure's engine of :data:`FIGURE_ENGINES`.
#: The runs made by hand before (Figs. 4 and 5 on PyBullet: fig4_full_unclipped, fig5_full;
#: Figs. 6a and 6b with MuJoCo's ``implicit``: fig6a_full, fig6b_full) keep their directories.
DOCS_DIRS = {"fig2": "fig2", "fig4": "fig4_mujoco", "fig5": "fig5_mujoco",
             "fig6a": "fig6a_mujoco", "fig6b": "fig6b_mujoco"}


class PlanError(ValueError):
    """A bad option of the plan (one line naming the option and the allowed values)."""


@dataclass(frozen=True)
class Task:
    """One ``gso-run`` process of the plan: B robots (consecutive seeds) of one sweep value."""

    figure: str
    name: str                      #: directory name under the figure, e.g. ``gamma=0.003,seeds=1-5``
    overrides: tuple[str, ...]     #: the gso-run overrides (without hydra.run.dir and resume)
    value: tuple[tuple[str, str], ...]  #: the swept keys' values of this task
    seeds: tuple[int, ...]         #: robot b runs seed ``seeds[b]``
    duration: float                #: simulated seconds per robot
    cost_class: str                #: what its cost factor is measured for (kind, m, engine, dt, B)
    #: the resolved values of the keys a run on disk must share with the plan
    #: (:data:`ENGINE_KEYS`, the engines' and ``--set``'s keys), as YAML text
    engine: tuple[tuple[str, str], ...] = ()
    config: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def robots(self) -> int:
        return len(self.seeds)

    @property
    def robot_seconds(self) -> float:
        return self.robots * self.duration


def task_dir(out: Path, task: Task) -> Path:
    """The run directory of ``task`` under the output tree: ``<out>/<figure>/<name>``."""
    return Path(out) / task.figure / task.name


def parse_figures(text: str | None) -> tuple[str, ...]:
    """``"fig4,fig6a"`` -> ``("fig4", "fig6a")``; None or ``"all"``: every figure.

    Raises:
        PlanError: For a name not in :data:`FIGURES` (one line with the allowed names).
    """
    if text is None or text.strip() in ("", "all"):
        return FIGURES
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in FIGURES]
    if bad or not names:
        raise PlanError(f"gso-reproduce: unknown figure {','.join(bad) or repr(text)} in "
                        f"--figures={text}; allowed: {', '.join(FIGURES)} (comma-separated) or all")
    return tuple(dict.fromkeys(names))


def check_scale(scale: float) -> float:
    """The scale if it is a number in (0, 1].

    Raises:
        PlanError: Otherwise (one line naming ``--scale`` and its range).
    """
    if not isinstance(scale, (int, float)) or not math.isfinite(scale) or not 0 < scale <= 1:
        raise PlanError(f"gso-reproduce: invalid value --scale={scale}; allowed: a number in (0, 1] "
                        "(1 = the paper's size, 0.1 = a tenth of the seeds and of each run's "
                        "duration, never shorter than the figure's quick variant)")
    return float(scale)


def _value_name(key: str, value: str) -> str:
    return f"{key.rsplit('.', 1)[-1]}={value}"


def _seed_chunks(seeds: list[int], max_batch: int) -> list[tuple[int, list[int]]]:
    """Consecutive runs of ``seeds`` of at most ``max_batch``, each with its offset in ``seeds``."""
    chunks: list[tuple[int, list[int]]] = []
    i = 0
    while i < len(seeds):
        j = i + 1
        while j < len(seeds) and j - i < max_batch and seeds[j] == seeds[j - 1] + 1:
            j += 1
        chunks.append((i, seeds[i:j]))
        i = j
    return chunks


def _fmt_seconds(x: float) -> str:
    return f"{x:g}"


def _quick(conf_dir: Path, figure: str) -> dict[str, Any]:
    f = conf_dir / "experiment" / f"{figure}_quick.yaml"
    return (yaml.safe_load(f.read_text()) or {}) if f.is_file() else {}


def _cost_class(cfg: Any, batch: int, combo: list[tuple[str, str]]) -> str:
    """What a run's cost per robot-second depends on: robot kind, size, engine, step, batch."""
    given = {k[len("robot."):]: yaml.safe_load(v) for k, v in combo if k.startswith("robot.")}

    def get(key: str, default: Any = None) -> Any:
        return given[key] if key in given else cfg.robot.get(key, default)

    kind = str(get("_target_", "robot")).rsplit(".", 1)[-1].lower()
    parts = [kind]
    if get("segments") is not None:
        parts.append(f"m={int(get('segments'))}")
    parts.append(str(get("engine", "pybullet")))
    dt = get("physics_dt")
    parts.append(f"dt={dt:g}" if dt is not None else "dt=default")
    parts.append(f"B={batch}")
    return " ".join(parts)


def build_plan(figures: tuple[str, ...] = FIGURES, scale: float = 1.0, max_batch: int = 10,
               extra: tuple[str, ...] = (), conf_dir: Path | None = None) -> list[Task]:
    """Every run of ``figures`` as :class:`Task` s, in figure order (the scheduler reorders).

    Args:
        figures: Names from :data:`FIGURES`.
        scale: In (0, 1]: 1 the paper's size; smaller: fewer seeds, shorter runs (module doc).
        max_batch: The most robots (seeds) one process runs.
        extra: Overrides every run gets after the figure's own (e.g. ``robot.engine=mujoco``).
        conf_dir: The config directory (default: gso-run's, :func:`sims.runner.cli.config_dir`).

    Raises:
        PlanError: A bad figure, scale or batch size, or an experiment file without a sweep.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from sims.runner import config as _config  # noqa: F401  (registers schemas and resolvers)
    from sims.runner.cli import config_dir as _config_dir

    check_scale(scale)
    if not isinstance(max_batch, int) or max_batch < 1:
        raise PlanError(f"gso-reproduce: invalid value --max-batch={max_batch}; allowed: an integer >= 1")
    bad = [f for f in figures if f not in FIGURES]
    if bad:
        raise PlanError(f"gso-reproduce: unknown figure {','.join(bad)}; allowed: {', '.join(FIGURES)}")
    conf = Path(conf_dir) if conf_dir is not None else _config_dir()
    from omegaconf import OmegaConf

    parser = OverridesParser.create()
    tasks: list[Task] = []
    checked = _checked_keys(extra)
    with initialize_config_dir(config_dir=str(conf), version_base="1.3", job_name="gso-reproduce"):
        defaults = compose(config_name="config")
        common = [o for o in _COMMON if o.split("=", 1)[0].split(".")[0] in defaults]
        for fig in figures:
            base = [f"experiment={fig}", *FIGURE_ENGINES[fig].overrides, *common, *extra]
            cfg = compose(config_name="config", overrides=base, return_hydra_config=True)
            engine = tuple((k, _yaml_text(OmegaConf.select(cfg, k, default=None))) for k in checked)
            params = dict(cfg.hydra.sweeper.get("params") or {})
            if "seed" not in params:
                raise PlanError(f"gso-reproduce: conf/experiment/{fig}.yaml sweeps no seed "
                                "(hydra.sweeper.params.seed)")
            swept: list[tuple[str, list[str]]] = []
            seeds: list[int] = []
            for key, spec in params.items():
                (o,) = parser.parse_overrides([f"{key}={spec}"])
                values = [str(v) for v in o.sweep_string_iterator()]
                if key == "seed":
                    seeds = [int(v) for v in values]
                else:
                    swept.append((str(key), values))
            full_T = float(cfg.duration)
            quick = _quick(conf, fig)
            n_seeds, T, scaled = len(seeds), full_T, []
            if scale < 1:
                n_seeds = max(1, round(len(seeds) * scale))
                floor = min(full_T, float(quick.get("duration", 0.0)))
                T = round(max(floor, full_T * scale), 1)
                scaled.append(f"duration={_fmt_seconds(T)}")
                period = cfg.teacher.get("switch_every")
                if period is not None:
                    q = int((quick.get("teacher") or {}).get("switch_every") or 0)
                    new = min(int(period), max(q, round(int(period) * T / full_T)))
                    scaled.append(f"teacher.switch_every={new}")
            seeds = seeds[:n_seeds]
            combos: list[list[tuple[str, str]]] = [[]]
            for key, values in swept:
                combos = [c + [(key, v)] for c in combos for v in values]
            for combo in combos:
                for offset, chunk in _seed_chunks(seeds, max_batch):
                    name = ",".join([_value_name(k, v) for k, v in combo]
                                    + [f"seeds={chunk[0]}-{chunk[-1]}"])
                    ov = [*base, *scaled, *(f"{k}={v}" for k, v in combo),
                          f"seed={chunk[0]}", f"batch_size={len(chunk)}"]
                    if offset:
                        ov.append(f"robot.lane_offset={offset}")
                    tasks.append(Task(figure=fig, name=name, overrides=tuple(ov),
                                      value=tuple(combo), seeds=tuple(chunk), duration=T,
                                      cost_class=_cost_class(cfg, len(chunk), combo),
                                      engine=engine))
    return tasks


def _checked_keys(extra: tuple[str, ...]) -> tuple[str, ...]:
    """:data:`ENGINE_KEYS`, the keys of every figure's engine overrides and of ``extra``."""
    keys = [*ENGINE_KEYS, *(o.split("=", 1)[0] for e in FIGURE_ENGINES.values() for o in e.overrides),
            *(o.split("=", 1)[0].lstrip("+~") for o in extra)]
    return tuple(dict.fromkeys(keys))


def _yaml_text(value: Any) -> str:
    """A config value as one line of YAML (``null``, ``0.0025``, ``mujoco``), for comparing."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(value, (DictConfig, ListConfig)):
        value = OmegaConf.to_container(value, resolve=True)
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def engine_differences(task: Task, run_dir: Path) -> list[str]:
    """``key: on disk -> planned`` for each of ``task.engine``'s keys the run in ``run_dir`` (its
    ``config.yaml``, or its first robot's) was made with otherwise; empty where it has none."""
    run_dir = Path(run_dir)
    for f in (run_dir / "config.yaml", run_dir / "b0" / "config.yaml"):
        if f.is_file():
            try:
                disk = yaml.safe_load(f.read_text()) or {}
            except yaml.YAMLError:
                return []
            break
    else:
        return []
    out = []
    for key, planned in task.engine:
        node: Any = disk
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        have = _yaml_text(node)
        if yaml.safe_load(have) != yaml.safe_load(planned):
            out.append(f"{key}={have} on disk, {planned} planned")
    return out
