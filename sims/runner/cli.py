"""``gso-run``: one run (or, with ``-m``, a sweep) of a robot under a guided agent.

    gso-run robot=armband robot.segments=13 controller=semox teacher=cross_motor \\
        teacher.k=1 guidance.gamma=0.003 duration=300 seed=7 hydra.run.dir=DIR
    gso-run -m experiment=fig4          # a paper sweep, local parallel jobs (joblib)
    python -m sims.runner.cli experiment=demo

The config directory: ``$GSO_CONF_DIR`` if set, else the repository's ``conf/`` found from this
file's location (``<repo>/sims/runner/cli.py`` -> ``<repo>/conf``); that is what an editable install
(``pip install -e .``) gives. An installed console script does not find configs relative to the
working directory, so the path is made absolute here, when ``main`` is called.

``@hydra.main`` only calls :func:`run`, a plain function of the composed config; the robot, agent,
teacher and the loop's spec come from :mod:`sims.runner.assemble` (:func:`build` is importable
from here too), as for the demonstration (:mod:`sims.runner.demonstration`). ``main`` also
silences PyBullet's import banner, resolves ``--cfg`` output (``--resolve``), leaves Hydra's
``HYDRA_FULL_ERROR`` hint off the one-line errors, and a multirun ends with the ``gso-report``
command for its sweep (:class:`ReportHint`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from sims._stdio import import_quietly
from sims.plots import plot_run

from . import checkpoint as _ck
from . import config as _config  # registers schemas and resolvers
from . import events as _events
from . import preflight as _preflight
from . import workers as _workers
from .assemble import build, container, run_configs, run_spec
from .callbacks import RunCallback
from .demonstration import run_demonstration
from .loop import simulate

__all__ = ["config_dir", "build", "run", "main", "final_line", "ReportHint", "GROUPS"]

log = logging.getLogger(__name__)

_HYDRA_FILES = {"config.yaml", "hydra.yaml", "overrides.yaml"}

#: The user-facing config groups of ``conf/`` and their line in ``gso-run --help``.
GROUPS = {
    "robot": "the simulated robot (docs/robots.md)",
    "controller": "the self-organising controller: semox (ARMBAND), sox, sox_mlp, deep (an MLP)",
    "teacher": "the guidance: which teaching signal, e.g. cross_motor (k), pairwise, none",
    "experiment": "a paper figure's setup and sweep (fig2 ... fig6b, *_quick: 20 s) or the demo",
}


def _help_groups() -> str:
    """The groups of :data:`GROUPS` with their options (the files in ``conf/<group>/``)."""
    lines = []
    for group, line in GROUPS.items():
        options = sorted(p.stem for p in (config_dir() / group).glob("*.yaml"))
        lines.append(f"  {group:<11} {line}\n  {'':<11} {', '.join(options)}")
    return "\n".join(lines)


if not OmegaConf.has_resolver("gso_help_groups"):
    OmegaConf.register_new_resolver("gso_help_groups", _help_groups)


def config_dir() -> Path:
    """The config directory: ``$GSO_CONF_DIR`` or ``<repo>/conf`` next to this package."""
    env = os.environ.get("GSO_CONF_DIR")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "conf"
    return path.resolve()


def final_line(m: dict[str, Any], robots: int = 1) -> str:
    """The last line of a run: status and the rounded main measures of robot 0.

    ``n/a`` where a measure does not apply (ρ without a switching k, coverage without an arena).
    """
    def num(key: str, fmt: str, unit: str = "") -> str:
        v = m.get(key)
        return "n/a" if v is None or not math.isfinite(v) else f"{v:{fmt}}{unit}"

    who = f" (robot 0 of {robots})" if robots > 1 else ""
    return (f"gso-run: {m.get('status')}{who}, {m.get('sim_seconds', 0.0):.0f} s simulated: "
            f"v = {num('mean_v', '+.3f', ' m/s')}, |v| = {num('mean_abs_v', '.3f', ' m/s')}, "
            f"ρ(v,k) = {num('rho_vk', '+.2f')}, coverage = {num('area_coverage', '.2f', ' %')}")


def _note_idle_teacher(cfg: DictConfig, agent: Any, teacher: Any) -> None:
    """Warn when a teacher is chosen but every robot's guidance factor is 0 (the default of
    ``guidance.gamma``): its targets then change nothing, which a new user rarely means."""
    if teacher is None or cfg.guidance.get("adapt", False):
        return
    gammas = [v for k, v in agent.state_dict().items()
              if k.rsplit(".", 1)[-1] in ("gamma", "gamma_teach") and v.ndim == 1]
    if gammas and all(float(g.abs().max()) == 0.0 for g in gammas):
        log.warning("teacher=%s with guidance.gamma=0: its targets have no effect "
                    "(guide with e.g. guidance.gamma=0.003)", type(teacher).__name__)


def _one_torch_thread() -> None:
    """One intra-op thread for torch unless ``OMP_NUM_THREADS`` says otherwise: an agent's
    tensors are small (n, m ≤ 64), where torch's thread pool costs more than it gives (DEP's step:
    0.35 ms on one thread, 12 ms with the default on this 2-core machine), and a sweep runs one
    process per core anyway."""
    if "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(1)


def run(cfg: DictConfig, run_dir: str | Path, sweep_job: bool = False,
        callbacks: Sequence[RunCallback] = (), *,
        robot_dirs: Sequence[Path] | None = None) -> dict[str, Any]:
    """Run the experiment described by ``cfg`` and write everything into ``run_dir``.

    With ``batch_size`` B > 1 robot b's outputs go into ``run_dir/b<b>/`` (config.yaml,
    metrics.json, timeseries.npz, tb/); the batched agent's checkpoint stays in ``run_dir``.
    With ``workers`` W > 1 the batch is split over W processes (:mod:`sims.runner.workers`):
    the same files, the checkpoints in ``run_dir/workers/<i>/``.

    Args:
        cfg: The composed config (validated again here).
        run_dir: Output directory (Hydra's run or job directory).
        sweep_job: A job of a multirun: the TensorBoard command is left to the sweep's end
            (:class:`ReportHint`, over the whole sweep dir).
        callbacks: Run callbacks for the loop (:mod:`sims.runner.callbacks`), after the live
            page's (``live.enabled``).
        robot_dirs: A worker of a split run (:mod:`sims.runner.workers`): its robots'
            directories, whose config.yaml the parent wrote; ``run_dir`` is the worker's own.

    Returns:
        The metrics of robot 0.
    """
    _config.validate(cfg)
    _one_torch_thread()
    if cfg.get("demonstration") is not None:  # experiment=demonstration (docs/demonstration.md)
        return run_demonstration(cfg, run_dir)
    run_dir = Path(run_dir)
    B = int(cfg.batch_size)
    run_dirs = [run_dir] if B == 1 else [run_dir / f"b{b}" for b in range(B)]
    if robot_dirs is not None:
        run_dirs = list(robot_dirs)
    resume = None
    if cfg.get("resume", False):
        done = _ck.finished_status(run_dir)
        if done is not None:
            print(f"gso-run: {run_dir} already completed (status: {done}); nothing to do")
            return json.loads((run_dirs[0] / "metrics.json").read_text())
        if _ck.checkpoint_files(run_dir):
            resume = _load_resume(cfg, run_dir)
    _ck.check_output_dir(run_dir, float(cfg.faults.min_free_mb))
    if robot_dirs is None:
        W, why = _workers.plan(cfg, run_dir, sweep_job, has_callbacks=bool(callbacks))
        if why is not None:
            print(why)
        if W > 1:
            return _run_split(cfg, run_dir, W, sweep_job)
    replayed = _events.replay_events(Path(cfg.replay), container(cfg)) if cfg.get("replay") else []
    run_cfgs = run_configs(cfg, B)
    robot, agent, teacher = build(cfg)
    _note_idle_teacher(cfg, agent, teacher)
    if robot_dirs is None:
        _write_robot_configs(run_dirs, run_cfgs, keep=resume is not None)
    else:
        for d in run_dirs:
            d.mkdir(parents=True, exist_ok=True)
    spec = run_spec(cfg, run_cfgs, run_dirs, checkpoint_dir=run_dir)
    spec.replay = replayed
    controls = _events.RunControls(B, has_teacher=teacher is not None,
                                   has_k=teacher is not None and teacher.k_at(0) is not None)
    if cfg.get("live") is not None and cfg.live.enabled:
        callbacks = [*_live_callbacks(cfg, controls, run_dirs, robot), *callbacks]
    if resume is not None:
        log.info("resuming %s from step %d (t=%.2fs) of %s", run_dir, resume["step"],
                 resume["sim_seconds"], _ck.resume_note(resume))
        print(f"gso-run: resuming {run_dir} from t={resume['sim_seconds']:.2f}s "
              f"of {_ck.resume_note(resume)} "
              f"(replaying {resume['step']} recorded motor steps first)")
    log.info("run dir %s: %d robot(s), %.0f simulated s", run_dir, B, spec.duration)
    try:
        simulate(robot, agent, teacher, spec, resume=resume, callbacks=callbacks, controls=controls)
    finally:
        robot.close()
    plots = [plot_run(d) for d in run_dirs]
    if robot_dirs is not None:  # a worker: the parent prints the run's last lines
        m0: dict[str, Any] = json.loads((run_dirs[0] / "metrics.json").read_text())
        log.info("done: status %s (robot %s)", m0["status"], run_dirs[0].name)
        return m0
    return _report(run_dir, run_dirs, plots, sweep_job)


def _write_robot_configs(run_dirs: Sequence[Path], run_cfgs: Sequence[dict[str, Any]],
                         keep: bool) -> None:
    """Each robot's directory and its config.yaml (the config it has alone: ``workers``, how a
    batch is split, changes nothing in it); ``keep``: a resume keeps those written."""
    for d, c in zip(run_dirs, run_cfgs, strict=True):
        d.mkdir(parents=True, exist_ok=True)
        if not keep:
            (d / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create({**c, "workers": None})))


def _run_split(cfg: DictConfig, run_dir: Path, workers: int, sweep_job: bool) -> dict[str, Any]:
    """:func:`run` of a batch split over ``workers`` processes (:mod:`sims.runner.workers`)."""
    B = int(cfg.batch_size)
    run_dirs = [run_dir / f"b{b}" for b in range(B)]
    resumed = cfg.get("resume", False) and all((d / "config.yaml").is_file() for d in run_dirs)
    _write_robot_configs(run_dirs, run_configs(cfg, B), keep=resumed)
    _workers.run_split(run, cfg, run_dir, workers)
    return _report(run_dir, run_dirs, [d / "run.png" for d in run_dirs], sweep_job)


def _report(run_dir: Path, run_dirs: Sequence[Path], plots: Sequence[Path],
            sweep_job: bool) -> dict[str, Any]:
    """The last lines of a run (its files, robot 0's measures); returns robot 0's metrics."""
    B = len(run_dirs)
    m0 = json.loads((run_dirs[0] / "metrics.json").read_text())
    log.info("done: status %s", m0["status"])
    print(f"TensorBoard logs: {run_dir}" + ("/tb" if B == 1 else "/b*/tb"))
    print(f"Plot: {plots[0]}" + (f" (and {len(plots) - 1} more)" if B > 1 else ""))
    print(f"Metrics: {run_dirs[0] / 'metrics.json'}")
    if not sweep_job:
        print(f"Open TensorBoard: tensorboard --logdir {run_dir}")
    print(final_line(m0, B))
    return m0


def _live_callbacks(cfg: DictConfig, controls: _events.RunControls, run_dirs: list[Path],
                    robot: Any) -> list[RunCallback]:
    """``live.enabled``: the page's callback (``sims.live.make_live_callback``) and the clip
    callback (``sims.clips.ClipCallback``, for ``clip.now``).

    Both modules sit above the runner (they import its callbacks and events), so they are
    imported here by name when asked for, as Hydra instantiates a ``_target_``: with
    ``live.enabled=false`` nothing of them is imported, and the runner has no import of them.
    """
    import importlib

    live = importlib.import_module("sims.live")
    clips = importlib.import_module("sims.clips")
    return [live.make_live_callback(cfg.live, controls, run_dirs), clips.ClipCallback(robot)]


def _load_resume(cfg: DictConfig, run_dir: Path) -> dict[str, Any]:
    """The checkpoint of ``run_dir``, checked against ``cfg`` (same config but resume/progress)."""
    ck = _ck.load_newest(run_dir)  # the newest readable of checkpoint.pt, checkpoint.prev.pt
    if ck.get("series") is None or ck.get("x") is None:
        raise _ck.ResumeError(f"gso-run: cannot resume: {ck['file']} holds no resume "
                              "data (a completed run's, or an older gso-run's); start the run again")
    old = ck.get("config") or {}
    new = container(cfg)
    diff = _ck.config_differences(old, new)
    if diff:
        raise _ck.ResumeError(
            f"gso-run: cannot resume {run_dir}: its checkpoint was written with another config "
            f"({'; '.join(diff[:5])}); give the same overrides (and the same sweep dir for -m)"
        )
    if not (run_dir / _ck.MOTORS).is_file() and int(ck["step"]) > 0:
        raise _ck.ResumeError(f"gso-run: cannot resume: {run_dir / _ck.MOTORS} (the recorded motor "
                              "commands the physics is replayed from) is missing")
    return ck


def remove_fresh_run_dir(run_dir: Path) -> bool:
    """Remove ``run_dir`` if it holds only what Hydra wrote before the task started.

    That is ``.hydra/{config,hydra,overrides}.yaml`` and an empty job log. Its parent goes too
    if that leaves it empty (the date folder of the default run dir).

    Returns:
        Whether the directory was removed.
    """
    if not run_dir.is_dir():
        return False
    for p in run_dir.iterdir():
        if p.name == ".hydra" and p.is_dir():
            if any(q.name not in _HYDRA_FILES for q in p.iterdir()):
                return False
        elif not (p.suffix == ".log" and p.is_file() and p.stat().st_size == 0):
            return False
    shutil.rmtree(run_dir)
    parent = run_dir.parent
    try:
        if parent != Path.cwd() and not any(parent.iterdir()):
            parent.rmdir()
    except OSError:
        pass
    return True


def _task(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        _config.validate(cfg)
        _config.check_overrides(cfg, list(HydraConfig.get().overrides.task))
        if not (cfg.resume and _ck.finished_status(run_dir) is not None):
            _ck.check_output_dir(run_dir, float(cfg.faults.min_free_mb))
        run(cfg, run_dir, sweep_job=HydraConfig.get().mode == RunMode.MULTIRUN)
    except _config.ConfigError:
        logging.shutdown()
        remove_fresh_run_dir(run_dir)
        raise


class ReportHint(Callback):
    """Hydra callback (``hydra.callbacks.report_hint``): a multirun's last lines are the
    TensorBoard command over its whole sweep dir (once, instead of one per job) and the
    ``gso-report`` command for it.

    Ray forwards its jobs' output to this process asynchronously, so it can arrive after the
    launcher has returned: with Ray running, these lines wait until that stream has been quiet
    for ``quiet_s`` (at most ``max_wait_s``)."""

    def __init__(self, quiet_s: float = 1.0, max_wait_s: float = 10.0) -> None:
        self.quiet_s = float(quiet_s)
        self.max_wait_s = float(max_wait_s)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        ray = sys.modules.get("ray")
        if ray is not None and getattr(ray, "is_initialized", lambda: False)():
            _wait_until_quiet(self.quiet_s, self.max_wait_s)
        sweep = config.hydra.sweep.dir
        print(f"Open TensorBoard: tensorboard --logdir {sweep}", flush=True)
        print(f"Sweep done. Report: gso-report {sweep}", flush=True)


class _Watched:
    """``sys.stdout``/``sys.stderr`` that notes the time of its last write."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self.last = time.monotonic()

    def write(self, text: str) -> int:
        self.last = time.monotonic()
        return self._stream.write(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _wait_until_quiet(quiet_s: float, max_wait_s: float) -> None:
    """Return once nothing was written to stdout or stderr for ``quiet_s`` seconds (Ray's log
    thread writes its jobs' lines there), or after ``max_wait_s``."""
    out, err = _Watched(sys.stdout), _Watched(sys.stderr)
    sys.stdout, sys.stderr = out, err
    try:
        start = time.monotonic()
        while time.monotonic() - start < max_wait_s:
            idle = time.monotonic() - max(out.last, err.last)
            if idle >= quiet_s:
                break
            time.sleep(min(0.1, quiet_s - idle))
    finally:
        sys.stdout, sys.stderr = out._stream, err._stream


def _cfg_part(argv: list[str]) -> str | None:
    """The value of ``--cfg``/``-c`` in ``argv`` (job, hydra, all), or None."""
    for i, a in enumerate(argv):
        if a.startswith("--cfg="):
            return a.split("=", 1)[1]
        if a in ("--cfg", "-c") and i + 1 < len(argv):
            return argv[i + 1]
    return None


class _NoHydraHint:
    """``sys.stderr`` without Hydra's "Set the environment variable HYDRA_FULL_ERROR=1" line
    (the errors of gso-run are one line that names the key; HYDRA_FULL_ERROR=1 still works)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        if "HYDRA_FULL_ERROR" in text:
            return len(text)
        return self._stream.write(text)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


_JOB_ERROR = "Error executing job with overrides: "


class _OneLineErrors:
    """``sys.stderr`` without Hydra's ``Error executing job with overrides: [...]`` line before
    a message of ours (``gso-run: ...``), so that it is the one line; in a multirun the job's
    overrides are appended to it. Before any other text the line is written as it was."""

    def __init__(self, stream: Any, multirun: bool) -> None:
        self._stream = stream
        self._multirun = multirun
        self._held: str | None = None

    def write(self, text: str) -> int:
        if self._held is not None:
            held, self._held = self._held, None
            if text.startswith("gso-run:"):
                if self._multirun:
                    return self._stream.write(f"{text.rstrip()} (the job with overrides {held})\n")
                return self._stream.write(text)
            self._stream.write(f"{_JOB_ERROR}{held}\n")
        if text.startswith(_JOB_ERROR):
            self._held = text[len(_JOB_ERROR):].strip()
            return len(text)
        return self._stream.write(text)

    def release(self) -> None:
        """Write a held line that no message followed."""
        if self._held is not None:
            self._stream.write(f"{_JOB_ERROR}{self._held}\n")
            self._held = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _ray_plain_output() -> None:
    """Ray's forwarded job output (``-m hydra/launcher=ray_local``) as plain lines: no colour
    codes where stdout is not a terminal (a redirected log), and no de-duplication, which
    folds the jobs' lines that differ only in their numbers into one ``[repeated 2x]`` line.
    An environment that sets ``RAY_COLOR_PREFIX`` or ``RAY_DEDUP_LOGS`` keeps its own."""
    if not sys.stdout.isatty():
        os.environ.setdefault("RAY_COLOR_PREFIX", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")


def main() -> None:
    """Console entry point ``gso-run`` (a Hydra app over ``conf/``).

    The command line is checked first (:func:`sims.runner.preflight.check_command_line`): a bad
    key, group option or value is one line on stderr, exit status 1, and no run directory.
    """
    import_quietly("pybullet")
    _ray_plain_output()
    if _cfg_part(sys.argv[1:]) in ("job", "all") and "--resolve" not in sys.argv:
        sys.argv.append("--resolve")  # (Hydra cannot resolve the hydra part on its own)
    stderr = sys.stderr
    sys.argv[1:] = _preflight.expand_shorthands(sys.argv[1:])  # live=true
    try:
        _preflight.check_command_line(sys.argv[1:], config_dir())
    except _config.ConfigError as e:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(e, file=stderr)
        sys.exit(1)
    one_line = _OneLineErrors(_NoHydraHint(stderr), multirun=bool({"-m", "--multirun"} & set(sys.argv[1:])))
    sys.stderr = one_line
    try:
        hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="config")(_task)()
    finally:
        one_line.release()
        sys.stderr = stderr


if __name__ == "__main__":
    main()
