"""Every core in one run: a batch split over worker processes (``workers=N``, issue 28).

Robot b of a batch is, bit for bit, the robot alone with ``seed=S+b robot.lane_offset=b``
(:func:`sims.runner.assemble.run_configs`), and the batched agent is independent per robot. So a
batch of B robots can be split into W contiguous, nearly equal lane ranges, each run by the
one-process path (:func:`sims.runner.cli.run`) in its own process, and nothing changes but the
wall time: MuJoCo's thread pool (``robot.threads``) steps only ``mj_step`` in parallel, while the
agent, the robot's Python work and the loop stay serial under the GIL; processes run all of it
on every core, in either engine.

Worker i of lanes ``lo … hi-1`` runs with ``batch_size = hi - lo``, ``seed = seed + lo``,
``robot.lane_offset = lane_offset + lo``, ``guidance.gammas`` sliced, ``workers = 1``,
``robot.threads = 1`` (unless set), no progress bar; its robots write into the parent's
``run_dir/b<lo+j>/`` (exactly the directories of a one-process run, their ``config.yaml``
written by the parent) and its batch-level files (checkpoint, motor log, events.jsonl, its log
``worker.log``) into ``run_dir/workers/<i>/``. ``run_dir/workers/split.json`` records the split
for resume.

``workers: null`` (the default) is one worker per core (at most ``batch_size``) for a single run
and 1 in a multirun job (the launcher already runs one job per core). The batch stays in one
process (:func:`plan` says why) with the live page, ``replay``, a non-CPU ``controller.device``,
run callbacks given to :func:`sims.runner.cli.run`, or a robot without ``lane_offset``.
"""

from __future__ import annotations

import copy
import json
import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from hydra.errors import CompactHydraException
from omegaconf import DictConfig, open_dict

from sims.robots.engines.mujoco import machine_cores

from . import checkpoint as _ck
from .callbacks import RunCallback
from .config import ConfigError
from .recorder import write_json

__all__ = ["WORKERS_DIR", "SPLIT_FILE", "WORKER_LOG", "WorkerFailed", "plan", "lane_ranges",
           "worker_config", "run_split"]

log = logging.getLogger(__name__)

#: The workers' batch-level directories: ``run_dir/workers/<i>/``.
WORKERS_DIR = "workers"
#: The split of a run (``{"batch_size": B, "lanes": [[lo, hi], ...]}``), in :data:`WORKERS_DIR`.
SPLIT_FILE = "split.json"
#: A worker's stdout, stderr and log records, in its directory.
WORKER_LOG = "worker.log"

#: How often the parent looks at its workers (their progress, their exit), seconds.
_POLL_S = 0.2


class WorkerFailed(CompactHydraException):
    """A worker process exited with an error; Hydra prints only this message (exit status 1)."""


def lane_ranges(batch_size: int, workers: int) -> list[tuple[int, int]]:
    """``workers`` contiguous ranges ``(lo, hi)`` covering lanes 0 … batch_size-1, sizes that
    differ by at most one (the larger ones first)."""
    base, extra = divmod(batch_size, workers)
    out, lo = [], 0
    for i in range(workers):
        hi = lo + base + (1 if i < extra else 0)
        out.append((lo, hi))
        lo = hi
    return out


def _recorded_split(run_dir: Path) -> list[tuple[int, int]] | None:
    """The lane ranges of an earlier split run in ``run_dir`` (None: it was not split)."""
    path = run_dir / WORKERS_DIR / SPLIT_FILE
    if not path.is_file():
        return None
    return [(int(lo), int(hi)) for lo, hi in json.loads(path.read_text())["lanes"]]


def plan(cfg: DictConfig, run_dir: Path, sweep_job: bool, has_callbacks: bool) -> tuple[int, str | None]:
    """How many processes run the batch of ``cfg``, and why it is not split where it could be.

    Returns:
        ``(W, why)``: W >= 1 worker processes (1: the one-process path); ``why`` is the line to
        print when the batch stays in one process though more than one worker was asked for or
        would be automatic (None otherwise).

    Raises:
        ConfigError: ``resume=true`` with a ``workers`` other than the interrupted run's split.
    """
    B = int(cfg.batch_size)
    asked = cfg.get("workers")
    why = _one_process_reason(cfg, has_callbacks)
    if cfg.get("resume", False):
        recorded = _recorded_split(run_dir)
        if recorded is None and _ck.checkpoint_files(run_dir):
            recorded = [(0, B)]  # a one-process run
        if recorded is not None:
            if asked is not None and min(int(asked), B) != len(recorded):
                raise ConfigError(
                    f"gso-run: cannot resume {run_dir} with workers={asked}: it was run on "
                    f"{len(recorded)} worker process(es); resume with workers={len(recorded)} "
                    "(or leave workers out)")
            if len(recorded) > 1 and why is not None:
                raise ConfigError(
                    f"gso-run: cannot resume {run_dir} here: it was run on {len(recorded)} "
                    f"worker processes (workers={len(recorded)}), and {why}")
            return len(recorded), None
    wanted = (1 if sweep_job else machine_cores()) if asked is None else int(asked)
    if min(wanted, B) == 1:
        return 1, None
    if why is not None:
        return 1, f"gso-run: {B} robots in one process (workers=1): {why}"
    return min(wanted, B), None


def _one_process_reason(cfg: DictConfig, has_callbacks: bool) -> str | None:
    """Why the batch of ``cfg`` cannot be split (None: it can)."""
    if cfg.get("live") is not None and cfg.live.enabled:
        return "the live page serves one process (live.enabled)"
    if cfg.get("replay"):
        return "replay reapplies its events to one batch"
    if str(cfg.controller.get("device", "cpu")) != "cpu":
        return f"controller.device={cfg.controller.device} (one process holds the device)"
    if has_callbacks:
        return "run callbacks live in this process"
    if "lane_offset" not in cfg.robot:
        return "the robot has no lane_offset (its robots cannot be placed alone)"
    return None


def worker_config(cfg: DictConfig, lo: int, hi: int) -> DictConfig:
    """The config of the worker of lanes ``lo … hi-1``: the same run for those robots."""
    c = copy.deepcopy(cfg)
    with open_dict(c):
        c.batch_size = hi - lo
        c.seed = int(cfg.seed) + lo
        c.robot.lane_offset = int(cfg.robot.lane_offset) + lo
        if cfg.guidance.gammas is not None:
            c.guidance.gammas = list(cfg.guidance.gammas)[lo:hi]
        c.workers = 1
        if "threads" in c.robot and c.robot.threads is None:
            c.robot.threads = 1  # the cores are the workers'
        c.progress = False
    return c


#: A worker's slot in the shared array before it can take a signal (the parent holds it back).
_STARTING = -1.0


class _EarlySignals:
    """SIGINT/SIGTERM that reach a worker before its loop has its own handlers: noted, and sent
    again when the loop starts (:class:`_SimTime`), so the loop stops at its first step and
    writes its checkpoint and outputs, as at any later step."""

    def __init__(self) -> None:
        self.signum: int | None = None
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._note)

    def _note(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum

    def resend(self) -> None:
        if self.signum is not None:
            os.kill(os.getpid(), self.signum)


class _SimTime(RunCallback):
    """A worker's simulated seconds, stored in its slot of the parent's shared array."""

    def __init__(self, shared: Any, slot: int, early: _EarlySignals) -> None:
        self.shared, self.slot, self.early = shared, slot, early

    def on_start(self, view: Any) -> None:
        self.early.resend()  # the loop's handlers are installed now

    def on_step(self, view: Any) -> None:
        self.shared[self.slot] = view.t


def _worker_main(run: Callable[..., Any], cfg: DictConfig, run_dir: str, lo: int, hi: int,
                 index: int, shared: Any, batch_size: int) -> None:
    """A worker process: ``run`` (:func:`sims.runner.cli.run`, passed in: cli imports this
    module) of lanes ``lo … hi-1`` of a batch of ``batch_size``, its output in its log."""
    os.setpgrp()  # a terminal's Ctrl-C reaches the parent only, which forwards it once
    early = _EarlySignals()
    shared[index] = 0.0  # the parent may forward signals now

    wdir = Path(run_dir) / WORKERS_DIR / str(index)
    with open(wdir / WORKER_LOG, "a") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
    sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, force=True,
                        format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s")
    robot_dirs = [Path(run_dir) / f"b{lo + j}" for j in range(hi - lo)]
    try:
        run(cfg, wdir, robot_dirs=robot_dirs, callbacks=[_SimTime(shared, index, early)])
    except CompactHydraException as e:  # a one-line error (e.g. a resume refused)
        print(e, file=sys.stderr)
        sys.exit(1)
    for j, d in enumerate(robot_dirs):  # robot j of this worker is robot lo + j of the batch
        path = d / "metrics.json"
        m = json.loads(path.read_text())
        m["batch_index"], m["batch_size"] = lo + j, batch_size
        write_json(path, m)
    log.info("worker %d (lanes %d-%d): %.1f CPU s", index, lo, hi - 1, time.process_time())


@dataclass
class _Worker:
    index: int
    lo: int
    hi: int
    process: Any = None

    @property
    def lanes(self) -> str:
        return f"{self.lo}-{self.hi - 1}" if self.hi - self.lo > 1 else f"{self.lo}"


def _done(run_dir: Path, w: _Worker) -> bool:
    """Every robot of worker ``w`` finished (resume skips it)."""
    return all(_ck.finished_status(run_dir / f"b{b}") is not None for b in range(w.lo, w.hi))


def run_split(run: Callable[..., Any], cfg: DictConfig, run_dir: Path, workers: int) -> None:
    """Run the batch of ``cfg`` on ``workers`` processes; the robots' files are in
    ``run_dir/b<b>/`` as a one-process run writes them.

    Each worker calls ``run`` (:func:`sims.runner.cli.run`, which has written the robots'
    ``config.yaml``) for its lanes. SIGINT and SIGTERM are forwarded to the workers, which
    stop, checkpoint and write what they have.

    Raises:
        WorkerFailed: A worker exited with an error (after the others have finished): which one,
            its exit code, the last line of its log and the log's path.
    """
    B = int(cfg.batch_size)
    lanes = lane_ranges(B, workers)
    wroot = run_dir / WORKERS_DIR
    for i in range(workers):
        (wroot / str(i)).mkdir(parents=True, exist_ok=True)
    write_json(wroot / SPLIT_FILE, {"batch_size": B, "lanes": [list(r) for r in lanes]})
    ws = [_Worker(i, lo, hi) for i, (lo, hi) in enumerate(lanes)]
    print(f"gso-run: {B} robots on {workers} worker processes "
          f"(lanes {', '.join(w.lanes for w in ws)}); their logs: {wroot}/<i>/{WORKER_LOG}", flush=True)
    ctx = mp.get_context("spawn")
    shared = ctx.Array("d", [_STARTING] * workers, lock=False)
    todo = [w for w in ws if not (cfg.get("resume", False) and _done(run_dir, w))]
    for w in ws:
        if w not in todo:
            shared[w.index] = float(cfg.duration)
            print(f"gso-run: worker {w.index} (lanes {w.lanes}) already completed", flush=True)
    for w in todo:
        w.process = ctx.Process(target=_worker_main, name=f"gso-worker-{w.index}",
                                args=(run, worker_config(cfg, w.lo, w.hi), str(run_dir), w.lo, w.hi,
                                      w.index, shared, B))
    _wait(todo, shared, cfg)
    log.info("%d workers done; this process: %.1f CPU s", len(todo), time.process_time())
    failed = [w for w in todo if w.process.exitcode != 0]
    if failed:
        raise WorkerFailed("; ".join(_failure(run_dir, w) for w in failed))


def _failure(run_dir: Path, w: _Worker) -> str:
    path = run_dir / WORKERS_DIR / str(w.index) / WORKER_LOG
    try:
        lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    except OSError:
        lines = []
    last = f": {lines[-1].strip()}" if lines else ""
    return (f"gso-run: worker {w.index} (lanes {w.lanes}) failed with exit code "
            f"{w.process.exitcode}{last} (its log: {path}); the other robots' data is kept")


def _wait(todo: Sequence[_Worker], shared: Any, cfg: DictConfig) -> None:
    """Start the workers and wait for all of them: one progress bar (the slowest worker's
    simulated time), SIGINT/SIGTERM forwarded to each worker still running (held back while a
    worker is still starting, before it has its handlers)."""
    from .loop import _progress

    pending: dict[int, int] = {}  # worker index -> a signal not yet forwarded

    def forward(signum: int, frame: FrameType | None) -> None:
        for w in todo:
            if shared[w.index] == _STARTING:
                pending[w.index] = signum
            elif w.process.is_alive():
                os.kill(w.process.pid, signum)

    previous = {}
    if threading.current_thread() is threading.main_thread():  # (signals reach only that one)
        previous = {sig: signal.signal(sig, forward) for sig in (signal.SIGINT, signal.SIGTERM)}
    bar = _progress(bool(cfg.progress), float(cfg.duration))
    try:
        for w in todo:
            w.process.start()
        while any(w.process.is_alive() for w in todo):
            for w in todo:
                w.process.join(_POLL_S / len(todo))
                if w.index in pending and shared[w.index] != _STARTING and w.process.is_alive():
                    os.kill(w.process.pid, pending.pop(w.index))
            if bar is not None:
                bar.n = round(max(0.0, min(shared[:])), 2)
                bar.refresh()
        for w in todo:
            w.process.join()
            if w.process.exitcode != 0:
                log.error("worker %d (lanes %s) exited with code %s", w.index, w.lanes,
                          w.process.exitcode)
    finally:
        if bar is not None:
            bar.close()
        for sig, h in previous.items():
            signal.signal(sig, h)
