"""The closed loop of one (batched) run: robot ↔ agent, series, metrics, logs, checkpoint.

:func:`simulate` runs B robots with one batched agent; B = 1 is the same code path. Each control
step (:func:`_control_step`) is the agent step, the robot step and a few stores into the
series columns (numpy views of files streamed to disk, :mod:`sims.runner.series`); every ``log_every`` steps :func:`_decimated` logs to TensorBoard,
updates the running measures and runs the fault checks, and at its own periods draws the
figures and writes a checkpoint; :func:`_finish` writes the outputs at the end.

Positions come from ``robot.state()`` in each robot's own frame (:class:`RobotLike`): the loop
stores them as they are.

The agent may live on another device than the robots (``controller.device=cuda``): each control
step moves the whole ``[B, n]`` sensor batch to the agent's device and the ``[B, m]`` motor batch
back, one :func:`transfer` each; the teaching targets are computed by the agent on its device; the
diagnostics, fault checks, figures and checkpoints read the agent's tensors back once per dump.
On CPU every :func:`transfer` returns its tensor unchanged (no copy).
"""

from __future__ import annotations

import logging
import math
import shutil
import signal
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import torch

from gso_torch.protocols import AgentLike, TeacherLike
from sims import metrics as M
from sims._stdio import quiet_fds
from sims.robots.protocol import RobotLike, RobotState

from .callbacks import CallbackList, RunCallback, RunView
from .checkpoint import (
    CHECKPOINT,
    LAST_GOOD,
    MOTORS,
    PREVIOUS,
    MotorLog,
    ResumeError,
    rng_state,
    set_rng_state,
    write_checkpoint,
)
from .events import EVENTS_FILE, RunControls, Steering, read_events, schedule
from .faults import FaultBounds, FaultChecks, agent_tensor, freeze_diverged
from .recorder import Recorder, write_json, write_npz
from .series import SERIES_DIR, Column

__all__ = ["RunSpec", "Series", "simulate", "compute_metrics", "floor_ranges", "transfer"]

log = logging.getLogger(__name__)

Floor = tuple[tuple[float, float], tuple[float, float]]

CPU = torch.device("cpu")


@dataclass
class RunSpec:
    """What the loop needs besides the robot and the agent (plain values, no Hydra)."""

    duration: float
    seed: int
    gammas: Sequence[float]
    run_dirs: Sequence[Path]
    checkpoint_dir: Path
    log_every: int = 10
    figure_every: float = 60.0
    checkpoint_every: float = 0.0
    timeseries_every: int = 10
    progress: bool = True
    tts_threshold: float = 0.2
    tts_window_s: float = 10.0
    coverage_boxes: int = 300
    hparams: list[dict[str, Any]] = field(default_factory=list)
    extra_checkpoint: dict[str, Any] = field(default_factory=dict)
    faults: FaultBounds = field(default_factory=FaultBounds)
    device: str | None = None
    """The agent's torch device (``controller.device``); None: the device of its state."""
    replay: list[dict[str, Any]] = field(default_factory=list)
    """Events of another run to apply at their control steps (``replay=RUN_DIR``:
    :func:`sims.runner.events.schedule` of its ``events.jsonl``)."""


@dataclass
class Series:
    """Full-rate series of B robots, [T, B, ...] (only the first ``steps`` rows are filled).

    The arrays are views of :class:`~sims.runner.series.Column` files in the checkpoint
    directory, mapped for the first ``capacity`` rows (:meth:`grow` maps more) and released from
    memory as the run goes (:meth:`release`): memory stays flat for any duration.
    """

    dt: float
    v: np.ndarray
    com_xy: np.ndarray
    omega_z: np.ndarray
    k: np.ndarray | None
    x: np.ndarray
    y: np.ndarray
    every: int
    steps: int = 0
    end: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Per robot: number of valid steps (< steps where that robot stopped early)."""
    status: list[str] = field(default_factory=list)
    columns: dict[str, Column] = field(default_factory=dict)
    capacity: int = 0
    """Full-rate rows mapped now."""

    @classmethod
    def allocate(cls, robot: RobotLike, T: int, every: int, has_k: bool, directory: Path,
                 keep: int = 0) -> Series:
        """Columns for T steps of ``robot``'s B robots in ``directory`` (zeros until written);
        ``keep``: steps of existing columns to keep (resume)."""
        B, nd = robot.batch_size, T // every + 1
        kd = (keep + every - 1) // every
        shapes: dict[str, tuple[int, tuple[int, ...], Any, int]] = {
            "v": (T, (B,), np.float64, keep), "com_xy": (T, (B, 2), np.float64, keep),
            "omega_z": (T, (B,), np.float64, keep),
            "x": (nd, (B, robot.n_sensors), np.float32, kd),
            "y": (nd, (B, robot.n_motors), np.float32, kd),
        }
        if has_k:
            shapes["k"] = (T, (), np.int8, keep)
        cols = {name: Column(directory / f"{name}.bin", rows, row, dtype, keep=k)
                for name, (rows, row, dtype, k) in shapes.items()}
        empty = np.zeros(0)
        s = cls(dt=float(robot.control_dt), v=empty, com_xy=empty, omega_z=empty, k=None, x=empty,
                y=empty, every=every, end=np.full(B, -1, dtype=np.int64),
                status=["completed"] * B, columns=cols)
        s.grow(max(keep, 1))
        return s

    def grow(self, need: int) -> None:
        """Map at least ``need`` full-rate rows (and the decimated rows they imply)."""
        c = self.columns
        for name in ("v", "com_xy", "omega_z", "k"):
            if name in c:
                c[name].grow(need)
        for name in ("x", "y"):
            c[name].grow((need - 1) // self.every + 1)
        self.v, self.com_xy, self.omega_z = c["v"].a, c["com_xy"].a, c["omega_z"].a
        self.k = c["k"].a if "k" in c else None
        self.x, self.y = c["x"].a, c["y"].a
        self.capacity = min(self.v.shape[0], (self.x.shape[0] - 1) * self.every + 1)

    def flush(self) -> None:
        """Write every column's rows to its file now (before a checkpoint)."""
        for col in self.columns.values():
            col.flush()

    def release(self, upto: int) -> None:
        """Drop the full-rate rows ``[0, upto)`` (and their decimated rows) from memory."""
        for name, col in self.columns.items():
            col.release(upto // self.every if name in ("x", "y") else upto)

    def remove(self) -> None:
        """Delete the column files (the run completed: timeseries.npz holds the series)."""
        for col in self.columns.values():
            col.remove()
        for folder in {col.path.parent for col in self.columns.values()}:
            try:
                folder.rmdir()
            except OSError:  # not empty: something else lives there
                pass


def floor_ranges(bounds: tuple[float, float, float, float] | None) -> Floor | None:
    """``robot.arena_bounds`` ``(x_min, x_max, y_min, y_max)`` as ``((x_min, x_max), (y_min, y_max))``."""
    if bounds is None:
        return None
    x0, x1, y0, y1 = (float(b) for b in bounds)
    return (x0, x1), (y0, y1)


def simulate(robot: RobotLike, agent: AgentLike, teacher: TeacherLike | None, spec: RunSpec,
             resume: dict[str, Any] | None = None, callbacks: Sequence[RunCallback] = (),
             controls: RunControls | None = None) -> Series:
    """Run the closed loop for ``spec.duration`` simulated seconds and write all outputs.

    Args:
        robot: The batched robot.
        agent: The batched agent.
        teacher: The agent's teacher (or ``None``); its ``k_at(t)`` is logged if not ``None``.
        spec: Durations, output directories (one per robot) and logging settings.
        resume: A checkpoint payload (``checkpoint.pt`` of this run): the world is rebuilt and the
            recorded motor commands replayed, then the loop goes on from its step; the run's own
            events (``events.jsonl``) before it are re-derived, those after it applied again.
        callbacks: Run callbacks (:mod:`sims.runner.callbacks`), called in order after the
            loop's own (figures, periodic checkpoints) at each of their points.
        controls: Where changes are submitted while the run goes on (:mod:`sims.runner.events`);
            None: the run makes its own (``RunView.controls``).

    Returns:
        The filled :class:`Series`; metrics.json, timeseries.npz, tb/ and checkpoint.pt have
        been written.

    SIGINT and SIGTERM (main thread only) stop the loop at the end of the current step; the
    checkpoint, metrics.json (status ``interrupted at t=...``) and TensorBoard are written.
    """
    r = _Run.start(robot, agent, teacher, spec, resume, controls)
    cb = CallbackList([_Periodic(r), *callbacks])
    view = RunView(r)
    stop = _StopSignals()
    stopped = lambda: stop.signum is not None  # noqa: E731
    wall = lambda: time.perf_counter() - r.wall0  # noqa: E731
    try:
        stop.install()
        cb.on_start(view)
        for t in range(r.s.steps, r.T):
            r.steer.boundary(t, wall())
            if r.steer.requests:
                _requests(r)
            r.steer.hold(t, wall, stopped)
            if stopped():
                break
            _control_step(r, t)
            going = _decimated(r, cb, view)
            cb.on_step(view)
            if not going or stopped():
                break
    except KeyboardInterrupt:  # a SIGINT that reached us outside the handler (not main thread)
        stop.signum = signal.SIGINT
    except (ValueError, RuntimeError) as e:  # the robot refused (e.g. blew up): keep the data
        r.stop_alive(f"error at t={r.s.steps * r.s.dt:.2f}s: {e}")
    finally:
        stop.restore()
        if r.bar is not None:
            r.bar.close()
    try:
        _finish(r, stop.signum)
    finally:
        r.steer.close()
    cb.on_end(view)
    return r.s


# ------------------------------------------------------------------------------ the run's state


@dataclass
class _Run:
    """Everything one run of the loop holds."""

    robot: RobotLike
    agent: AgentLike
    teacher: TeacherLike | None
    k_source: TeacherLike | None
    """The teacher if it has a direction signal k(t), else None."""
    spec: RunSpec
    s: Series
    T: int
    floor: Floor | None
    stats: _RunningStats
    alive: np.ndarray
    motors: MotorLog
    recs: list[Recorder]
    checks: FaultChecks
    x: torch.Tensor
    device: torch.device = CPU
    """The agent's device: the sensors go there, the motors come back from it."""
    st: RobotState | None = None
    y: torch.Tensor | None = None
    """The motor values the last step sent (after the stopped robots' zeros)."""
    dead: torch.Tensor | None = None
    """bool [B, 1] once a robot is stopped: its motors are held at zero."""
    last_dump: int = 0
    cap_hits: np.ndarray | int = 0
    """The robot's ``speed_cap_hits`` at the last dump."""
    gap_max: np.ndarray | float = 0.0
    """The largest ``closure_gap`` per robot since the last dump, m."""
    wall0: float = 0.0
    wall: float = 0.0
    faulted: bool = False
    bar: Any = None
    fig_steps: int = 0
    """Control steps between figures (0: at the end only)."""
    fig_at: int = -1
    """The step the figures were last drawn at (the end draws them only if that is not it)."""
    ckpt_steps: int = 0
    """Control steps between checkpoints (0: at the end only)."""
    steer: Steering = None  # type: ignore[assignment]
    """The events' side of the loop: what they set, applied at each boundary."""
    ended: bool = False
    """Every robot was stopped at a dump: the loop ends (the end writes figures and checkpoint)."""
    start_step: int = 0
    """The step this process started from (a resume's checkpoint step)."""
    wall_resumed: float = 0.0
    """``perf_counter`` when this process's loop started (the real-time factor's origin)."""

    @classmethod
    def start(cls, robot: RobotLike, agent: AgentLike, teacher: TeacherLike | None,
              spec: RunSpec, resume: dict[str, Any] | None,
              controls: RunControls | None = None) -> _Run:
        """Allocate the series, reset (or rebuild and replay) the robot, open the outputs."""
        B, dt = robot.batch_size, float(robot.control_dt)
        T = max(1, int(round(spec.duration / dt)))
        has_k = teacher is not None and teacher.k_at(0) is not None
        streamed = resume is not None and isinstance(resume.get("series"), dict) \
            and "rows" in resume["series"]
        s = Series.allocate(robot, T, spec.timeseries_every, has_k, spec.checkpoint_dir / SERIES_DIR,
                            keep=int(resume["step"]) if streamed and resume is not None else 0)
        floor = floor_ranges(robot.arena_bounds)
        stats = _RunningStats(B, floor, spec.coverage_boxes)
        alive = np.ones(B, dtype=bool)
        spec.checkpoint_dir.mkdir(parents=True, exist_ok=True)
        with quiet_fds(1):  # PyBullet prints argv[0]= from C when it connects
            x = robot.reset(seed=spec.seed)
        last_dump, wall_before = 0, 0.0
        cap_hits: np.ndarray | int = 0
        gap_max: np.ndarray | float = 0.0
        if resume is not None:
            x, last_dump, cap_hits, gap_max = _restore(robot, agent, resume, s, stats, alive, spec, T, x)
            wall_before = float(resume.get("wall_seconds", 0.0))
        recs = [Recorder(d / "tb", step_seconds=dt, purge_step=last_dump + 1 if resume else None,
                         robot=(spec.hparams[i].get("robot") or "") if spec.hparams else "")
                for i, d in enumerate(spec.run_dirs)]
        motors = MotorLog(spec.checkpoint_dir / MOTORS, B, robot.n_motors,
                          capacity=max(spec.log_every, 1), start=s.steps)
        r = cls(robot=robot, agent=agent, teacher=teacher, k_source=teacher if has_k else None,
                spec=spec, s=s,
                T=T, floor=floor, stats=stats, alive=alive, motors=motors,
                recs=recs,
                checks=FaultChecks(agent, B, spec.faults), x=x, device=_agent_device(agent, spec.device),
                last_dump=last_dump, cap_hits=cap_hits, gap_max=gap_max,
                bar=_progress(spec.progress, spec.duration),
                fig_steps=_steps(spec.figure_every, dt), ckpt_steps=_steps(spec.checkpoint_every, dt))
        r.mark_dead()
        if r.bar is not None and s.steps:
            r.bar.n = round(s.steps * dt, 2)
        r.steer = _steering(r, controls, resume)
        r.start_step = s.steps
        r.wall_resumed = time.perf_counter()
        r.wall0 = r.wall_resumed - wall_before
        return r

    def mark_dead(self) -> None:
        """The motor mask of the stopped robots (None while all run)."""
        self.dead = None if self.alive.all() else torch.from_numpy(~self.alive)[:, None]

    def stop_robots(self, robots: Sequence[int] | np.ndarray, why: str, steps: int) -> None:
        """Stop ``robots`` (still running) with status ``why at t=...``; their data ends at ``steps``."""
        for b in robots:
            if self.alive[b]:
                self.alive[b] = False
                self.s.end[b] = steps
                self.s.status[b] = f"{why} at t={steps * self.s.dt:.2f}s"
        self.mark_dead()

    def stop_alive(self, status: str) -> None:
        """The status of every robot still running (the loop ends)."""
        log.error("%s", status)
        self.s.status = [status if a else st for a, st in zip(self.alive, self.s.status, strict=True)]


def _agent_device(agent: AgentLike, device: str | None = None) -> torch.device:
    """``device`` if given, else the device of the agent's first state tensor (CPU if none)."""
    if device is not None:
        return torch.device(device)
    for value in agent.state_dict().values():
        if isinstance(value, torch.Tensor):
            return value.device
    return CPU


def transfer(t: torch.Tensor, device: torch.device) -> torch.Tensor:
    """``t`` on ``device``: ``t`` itself where it is there already, else one copy of the batch.

    A copy to an accelerator is ``non_blocking`` (from pageable memory, as the robots' tensors
    are, the source is read before the call returns, so the robot may overwrite it); a copy to
    the CPU blocks, as its values are needed at once.
    """
    if t.device == device:
        return t
    return t.to(device, non_blocking=device.type != "cpu")


def _on_host(values: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """The agent's tensors as numpy ``[-1]`` arrays, read back in one :func:`transfer`."""
    if not values:
        return {}
    flat = [v.detach().reshape(-1) for v in values.values()]
    host = transfer(torch.cat([v.to(torch.float64) for v in flat]), CPU).numpy()
    out, i = {}, 0
    for k, v in zip(values, flat, strict=True):  # float32 values survive float64 exactly
        out[k] = host[i:i + v.numel()].astype(str(v.dtype).removeprefix("torch."))
        i += v.numel()
    return out


def _host_state(agent: AgentLike) -> Any:
    """``agent.state_dict()`` with its tensors on the CPU (the checkpoint loads anywhere)."""
    sd = agent.state_dict()
    if all(v.device == CPU for v in sd.values() if isinstance(v, torch.Tensor)):
        return sd
    out = OrderedDict((k, v.detach().cpu() if isinstance(v, torch.Tensor) else v) for k, v in sd.items())
    meta = getattr(sd, "_metadata", None)  # nn.Module's per-module versions, read by load_state_dict
    if meta is not None:
        out._metadata = meta  # type: ignore[attr-defined]
    return out


def _steps(seconds: float, dt: float) -> int:
    """A period in control steps (0 stays 0: never)."""
    return int(round(seconds / dt)) if seconds > 0 else 0


# ------------------------------------------------------------------------------ per step


def _control_step(r: _Run, t: int) -> None:
    """One control step: agent, robot, state -> the series columns."""
    s = r.s
    if t >= s.capacity:
        s.grow(t + 1)
    # one transfer of the whole batch each way (no per-robot copies); y is on the CPU from here
    y = transfer(r.agent.step(transfer(r.x, r.device)), CPU)
    yn = y.detach().numpy()
    if t % s.every == 0:
        s.x[t // s.every] = r.x.detach().numpy()
        s.y[t // s.every] = yn
    if not np.isfinite(yn).all():
        y, bad = freeze_diverged(y)
        r.stop_robots(np.flatnonzero(bad), "diverged (non-finite motor values)", t)
    if r.dead is not None:
        y = y.masked_fill(r.dead, 0.0)
    r.motors.buf[t - r.motors.start] = y.detach().numpy()
    r.y = y
    r.x = r.robot.step(y)
    st = r.st = r.robot.state()
    s.v[t] = st.v
    s.com_xy[t] = st.com[:, :2]
    s.omega_z[t] = st.omega_z
    r.gap_max = np.maximum(r.gap_max, st.closure_gap)
    if r.k_source is not None and s.k is not None:
        s.k[t] = r.k_source.k_at(t)
    s.steps = t + 1


# ------------------------------------------------------------------------------ decimated


#: Every RELEASE_EVERY control steps the series rows older than RELEASE_KEEP steps (the longest
#: running window, 1 min at 100 Hz, and then some) leave the process's memory (kept on disk).
RELEASE_EVERY = 2000
RELEASE_KEEP = 8000


def _decimated(r: _Run, cb: RunCallback, view: RunView) -> bool:
    """Logs, running measures and fault checks every ``log_every`` steps, then the callbacks'
    ``on_dump``. False: every robot is stopped, the run ends."""
    n = r.s.steps
    if n % r.spec.log_every == 0 or n == r.T:
        diag = _dump(r, r.last_dump, n)
        r.last_dump = n
        r.motors.flush(n)
        if _check_faults(r, diag) and not r.alive.any():
            log.error("all robots stopped at t=%.2fs; ending the run", n * r.s.dt)
            r.ended = True
            return False
        if r.bar is not None:
            _update_bar(r)
        cb.on_dump(view, diag)
    if n % RELEASE_EVERY == 0:
        r.s.release(n - RELEASE_KEEP)
    return True


class _Periodic(RunCallback):
    """The loop's own callback: the figures and the checkpoints at their periods (after the
    step's dump; none once the loop ends: the end writes them)."""

    def __init__(self, r: _Run) -> None:
        self.r = r

    def on_step(self, run: RunView) -> None:
        r, n = self.r, self.r.s.steps
        if r.ended:
            return
        if r.fig_steps and n % r.fig_steps == 0:
            _figures(r)
        if r.ckpt_steps and n % r.ckpt_steps == 0:
            _checkpoint(r)


def _requests(r: _Run) -> None:
    """The applied ``checkpoint.now`` events: a checkpoint at this boundary (``clip.now`` is the
    clip callback's, which reads the events)."""
    for key, _ in r.steer.requests:
        if key == "checkpoint.now":
            _checkpoint(r)
    r.steer.requests.clear()


def _steering(r: _Run, controls: RunControls | None, resume: dict[str, Any] | None) -> Steering:
    """The run's :class:`~sims.runner.events.Steering`: a replay's events scheduled; on a resume
    the run's own events before the checkpoint re-derived and those after it scheduled again."""
    spec, B = r.spec, r.robot.batch_size
    if controls is None:
        controls = RunControls(B, has_teacher=r.teacher is not None, has_k=r.k_source is not None)
    path = spec.checkpoint_dir / EVENTS_FILE
    head: list[dict[str, Any]] = []
    scheduled = list(spec.replay)
    if resume is not None:
        own = read_events(path) if path.is_file() else []
        n = int(resume.get("events", 0))
        head, tail = own[:n], own[n:]
        scheduled = [e for e in schedule(tail, state_only=False) if e["step"] >= r.s.steps]
    st = Steering(controls, r.agent, r.teacher, spec.gammas, path, r.recs, scheduled, keep=head)
    st.dt = r.s.dt
    st.rederive(head)
    for e in head:
        if e["step"] > r.last_dump:  # TensorBoard drops the steps after the last dump on resume
            st.tensorboard(e)
    return st


def _dump(r: _Run, a: int, b: int) -> dict[str, np.ndarray]:
    """Steps [a, b) into the running measures and one TensorBoard event per robot."""
    s, dt = r.s, r.s.dt
    v = s.v[a:b]
    d = M.direction_signal(s.k[a:b]) if s.k is not None else None
    r.stats.update(v, d, s.com_xy[a:b])
    # tag groups: behaviour/ (v, rho(v, k), coverage) sorts first in TensorBoard's dashboards;
    # the recorder writes these keys under tags numbered in that order (recorder.tag)
    per_robot = {
        "behaviour/velocity": v.mean(0),
        **{f"motion/v_trailing_{name}": M.window_mean(s.v, b, int(round(w / dt)))
           for name, w in M.WINDOWS_S.items()},
        "motion/abs_omega_z": np.abs(s.omega_z[a:b]).mean(0),
        "guidance/gamma": _gamma_update(r, v, b),
    }
    if s.k is not None:
        per_robot["guidance/k"] = np.full(len(r.recs), float(s.k[b - 1]))
        per_robot["behaviour/rho_vk"] = r.stats.rho()
    if r.stats.grid is not None:
        per_robot["behaviour/area_coverage"] = r.stats.coverage()
    hits = r.robot.speed_cap_hits  # the share of this dump's control steps at which the cap acted
    per_robot["motion/speed_cap_share"] = (hits - r.cap_hits) / max(b - a, 1)
    r.cap_hits = hits.copy()
    per_robot["motion/closure_gap"] = np.broadcast_to(r.gap_max, (len(r.recs),))
    r.gap_max = 0.0
    diag = _on_host(r.agent.diagnostics())
    for key, val in diag.items():
        per_robot[f"learning/{key}"] = np.broadcast_to(val, (len(r.recs),))
    keys = list(per_robot)
    B = len(r.recs)  # one conversion to Python floats for all robots, not one per value
    rows = np.stack([np.broadcast_to(np.asarray(v, dtype=np.float64), (B,)) for v in per_robot.values()],
                    axis=1).tolist()
    for rec, row in zip(r.recs, rows, strict=True):
        rec.record_many(keys, row)
        rec.dump(b)
    return diag


def _gamma_update(r: _Run, v: np.ndarray, b: int) -> np.ndarray:
    """γ per robot: the one in force (configured, or set by a ``guidance.gamma`` event), or, with
    an adaptive γ (``agent.gamma_schedule``, docs/adaptive_gamma.md), its update from this
    dump's slice ``v`` of speeds."""
    sched = getattr(r.agent, "gamma_schedule", None)
    if sched is None:
        return r.steer.gammas.copy()
    D = float(M.direction_signal(r.s.k[b - 1:b])[0]) if r.s.k is not None else float(sched.direction)
    return np.asarray(sched.update(getattr(r.agent, "agent", r.agent), D * v.mean(0), v.shape[0] * r.s.dt))


def _check_faults(r: _Run, diag: dict[str, np.ndarray]) -> bool:
    """Stop the robots that fail a fault check; True if any was stopped now."""
    if r.st is None:
        return False
    why = r.checks.reasons(diag, r.st)
    new = [b for b, w in enumerate(why) if w is not None and r.alive[b]]
    if not new:
        return False
    ckdir = r.spec.checkpoint_dir
    if not r.faulted:
        r.faulted = True
        if (ckdir / CHECKPOINT).exists():
            shutil.copy2(ckdir / CHECKPOINT, ckdir / LAST_GOOD)
    for b in new:
        r.stop_robots([b], str(why[b]), r.s.steps)
        log.error("robot %d stopped: %s (its data up to there is kept; last good checkpoint: %s)",
                  b, r.s.status[b], ckdir / LAST_GOOD)
    return True


def _figures(r: _Run) -> None:
    """The controller matrix as a heat map and the trajectory so far, per robot."""
    s, n = r.s, r.s.steps
    if n == r.fig_at:
        return
    r.fig_at = n
    C = agent_tensor(r.agent, "C", 3)
    if C is not None:
        C = transfer(C.detach(), CPU)
    stride = max(1, n // 4000)
    for i, rec in enumerate(r.recs):
        if C is not None:
            rec.heatmap("learning/C", C[i].detach().numpy(), n, title=f"C at t = {n * s.dt:.0f} s")
        rec.trajectory("motion/trajectory", s.com_xy[:n:stride, i], n, bounds=r.floor)


def _checkpoint(r: _Run, end: np.ndarray | None = None, final: bool = False) -> None:
    """Motor rows fsynced, TensorBoard flushed, then checkpoint.pt written atomically.

    The final checkpoint of a run whose robots all completed has no series (``None``): the run
    is not resumed (its motor log is deleted) and timeseries.npz holds them.
    """
    s, spec = r.s, r.spec
    r.motors.sync(s.steps)
    s.flush()
    for rec in r.recs:
        rec.flush()
    n, nd = s.steps, (s.steps + s.every - 1) // s.every
    done = final and all(st == "completed" for st in s.status)
    payload = {
        "agent": _host_state(r.agent),
        "step": n,
        "sim_seconds": n * s.dt,
        "seed": spec.seed,
        "gammas": list(map(float, spec.gammas)),
        "run_dirs": [str(p) for p in spec.run_dirs],
        "x": np.array(r.x.detach().numpy(), dtype=np.float64),
        "series": None if done else {"rows": n, "rows_xy": nd, "dir": SERIES_DIR},
        "alive": r.alive.copy(),
        "end": (s.end if end is None else end).copy(),
        "status": list(s.status),
        "wall_seconds": r.wall,
        "rng": rng_state(),
        "events": r.steer.count,
        **spec.extra_checkpoint,
    }
    write_checkpoint(spec.checkpoint_dir / CHECKPOINT, payload)


# ------------------------------------------------------------------------------ end of run


def _finish(r: _Run, signum: int | None) -> None:
    """Final figures, the final checkpoint, then metrics.json, timeseries.npz, HParams per robot."""
    s, spec = r.s, r.spec
    r.wall = time.perf_counter() - r.wall0
    if signum is not None:
        why = f"interrupted at t={s.steps * s.dt:.2f}s ({signal.Signals(signum).name})"
        log.warning("%s: checkpoint and outputs written; resume with resume=true", why)
        s.status = [why if a else st for a, st in zip(r.alive, s.status, strict=True)]
    ended = s.end.copy()
    s.end = np.where(s.end < 0, s.steps, s.end)
    if s.steps > 0:
        _figures(r)
    _checkpoint(r, end=ended, final=True)
    r.motors.close()
    B = r.robot.batch_size
    count = agent_tensor(r.agent, "nonfinite_count", 1)
    nonfinite = [0] * B if count is None else \
        [int(c) for c in np.broadcast_to(transfer(count, CPU).numpy(), (B,))]
    for b, d in enumerate(spec.run_dirs):
        m = compute_metrics(s, b, r.robot, r.k_source is not None, spec)
        m["wall_seconds"] = r.wall
        m["realtime_factor"] = (s.steps * s.dt / r.wall) if r.wall > 0 else None
        m["batch_index"], m["batch_size"] = b, B
        m["gamma"] = float(spec.gammas[b])
        sched = getattr(r.agent, "gamma_schedule", None)
        if sched is not None:  # adaptive γ (docs/adaptive_gamma.md)
            m["gamma_mean"], m["gamma_final"] = float(sched.mean_gamma()[b]), float(sched.gamma[b])
        m["seed"] = spec.seed + b
        m["nonfinite_sensor_values"] = nonfinite[b]
        write_npz(d / "timeseries.npz", _series_arrays(s, b))
        write_json(d / "metrics.json", m)
        if signum is None:
            r.recs[b].hparams(spec.hparams[b] if spec.hparams else {"gamma": m["gamma"]}, m)
        r.recs[b].close()
    if all(st == "completed" for st in s.status):
        (spec.checkpoint_dir / MOTORS).unlink(missing_ok=True)  # only needed to resume
        (spec.checkpoint_dir / PREVIOUS).unlink(missing_ok=True)  # needs the motor log
        s.remove()


def _series_arrays(s: Series, b: int) -> dict[str, np.ndarray]:
    """timeseries.npz of robot ``b``: t, v, com_xy, omega_z (and k) at full rate, x, y decimated."""
    n = int(s.end[b])
    nd = (n + s.every - 1) // s.every
    arrays: dict[str, np.ndarray] = {
        "t": np.arange(1, n + 1) * s.dt,
        "dt": np.asarray(s.dt, dtype=np.float64),
        "v": s.v[:n, b],
        "com_xy": s.com_xy[:n, b],
        "omega_z": s.omega_z[:n, b],
        "t_xy": np.arange(nd) * s.every * s.dt,
        "x": s.x[:nd, b],
        "y": s.y[:nd, b],
    }
    if s.k is not None:
        arrays["k"] = s.k[:n]
    return arrays


def compute_metrics(s: Series, b: int, robot: RobotLike, has_k: bool, spec: RunSpec) -> dict[str, Any]:
    """metrics.json of robot ``b`` from the series (exactly what timeseries.npz holds)."""
    n = int(s.end[b])
    dt = s.dt
    out: dict[str, Any] = {"status": s.status[b], "sim_seconds": n * dt, "steps": n, "control_dt": dt}
    keys = ("mean_v", "mean_abs_v", "rho_vk", "dist", "tts", "area_coverage", "mean_abs_omega_z")
    out.update(dict.fromkeys(keys))
    out["measures"] = {
        "tts_threshold": spec.tts_threshold,
        "tts_window_s": spec.tts_window_s,
        "tts_direction": "D = 2k - 1" if has_k else "either (no guided direction)",
        "coverage_boxes": spec.coverage_boxes,
    }
    if n == 0:
        return out
    v, wz = s.v[:n, b], s.omega_z[:n, b]
    k = s.k[:n] if has_k and s.k is not None else None
    out["mean_v"] = M.mean_velocity(v)
    out["mean_abs_v"] = M.mean_abs(v)
    out["mean_abs_omega_z"] = M.mean_abs(wz)
    if k is not None:
        out["rho_vk"] = M.rho_vk(v, k)
    if robot.segment_length is not None:
        out["dist"] = M.distance(v, dt, robot.segment_length)
        kw = {"threshold": spec.tts_threshold, "window_s": spec.tts_window_s}
        if k is not None:
            out["tts"] = M.time_to_start(v, dt, direction=M.direction_signal(k), **kw)
        else:
            both = [M.time_to_start(v, dt, direction=d, **kw) for d in (1.0, -1.0)]
            out["tts"] = min((x for x in both if x is not None), default=None)
    floor = floor_ranges(robot.arena_bounds)
    if floor is not None:
        out["area_coverage"] = M.area_coverage(s.com_xy[:n, b], *floor, boxes=spec.coverage_boxes)
    return out


# ------------------------------------------------------------------------------ helpers


def _restore(robot: RobotLike, agent: AgentLike, ck: dict[str, Any], s: Series,
             stats: _RunningStats, alive: np.ndarray, spec: RunSpec, T: int,
             x: torch.Tensor) -> tuple[torch.Tensor, int, np.ndarray | int, np.ndarray | float]:
    """Replay the recorded motors on the robot just reset (sensors ``x``), check the sensors
    reached, then restore agent and series.

    Returns:
        The sensors at the checkpoint's step, the step of the last dump before it, and the
        open dump window's measures as the uninterrupted loop holds them there: the robot's
        ``speed_cap_hits`` at that dump and the largest ``closure_gap`` since (re-measured on
        the replayed steps, so that the first dump after the resume is the one the
        uninterrupted run writes).
    """
    n = int(ck["step"])
    B, m = robot.batch_size, robot.n_motors
    if n > T:
        raise ResumeError(f"gso-run: cannot resume: the checkpoint is at step {n}, the run has {T}")
    last_dump = n if n == T else (n // spec.log_every) * spec.log_every
    cap_hits: np.ndarray | int = 0
    gap_max: np.ndarray | float = 0.0
    if n:
        rows = MotorLog.read(spec.checkpoint_dir / MOTORS, n, B, m)
        t0 = time.perf_counter()
        for t in range(n):
            x = robot.step(rows[t])
            if t + 1 == last_dump:
                cap_hits = np.array(robot.speed_cap_hits, copy=True)
            elif t + 1 > last_dump:  # the steps of the dump window the checkpoint cut
                gap_max = np.maximum(gap_max, robot.state().closure_gap)
        log.info("resume: replayed %d steps (%.1f s simulated) in %.1f s", n, n * s.dt,
                 time.perf_counter() - t0)
        got = x.detach().numpy()
        want = np.asarray(ck["x"], dtype=np.float64)
        if got.shape != want.shape or got.tobytes() != want.tobytes():
            diff = float(np.nanmax(np.abs(got - want))) if got.shape == want.shape else math.nan
            raise ResumeError(
                f"gso-run: cannot resume: replaying {n} recorded motor steps did not reproduce the "
                f"checkpoint's sensor values (max |dx| = {diff:.3g}); the robot, its config or the "
                "physics engine's build differ from the run that wrote the checkpoint"
            )
    agent.load_state_dict(ck["agent"])
    set_rng_state(ck["rng"])
    ser = ck["series"]
    if "rows" not in ser:  # the series in the checkpoint itself (written before the columns)
        nd = ser["x"].shape[0]
        s.grow(max(n, 1))
        s.v[:n], s.com_xy[:n], s.omega_z[:n] = ser["v"], ser["com_xy"], ser["omega_z"]
        if s.k is not None:
            s.k[:n] = ser["k"]
        s.x[:nd], s.y[:nd] = ser["x"], ser["y"]
    s.steps = n
    s.end[:] = ck["end"]
    alive[:] = ck["alive"]
    s.status[:] = [st if not a else "completed" for st, a in zip(ck["status"], alive, strict=True)]
    L = spec.log_every
    for a in range(0, (n // L) * L if n < T else n, L):  # the dumps' slices, in their order
        b = min(a + L, T)
        d = M.direction_signal(s.k[a:b]) if s.k is not None else None
        stats.update(s.v[a:b], d, s.com_xy[a:b])
    return x, last_dump, cap_hits, gap_max


class _RunningStats:
    """Running sums for rho(v, k) and the visited boxes of the coverage, fed each dump's slice."""

    def __init__(self, B: int, floor: Floor | None, boxes: int) -> None:
        self.n = 0
        self.sv = np.zeros(B)
        self.svv = np.zeros(B)
        self.svd = np.zeros(B)
        self.sd = 0.0
        self.sdd = 0.0
        self.floor = floor
        self.boxes = boxes
        self.grid = np.zeros((B, boxes * boxes), dtype=bool) if floor is not None else None
        self.visited = np.zeros(B, dtype=np.int64)  # boxes set in grid, per robot

    def update(self, v: np.ndarray, d: np.ndarray | None, xy: np.ndarray) -> None:
        self.n += v.shape[0]
        self.sv += v.sum(0)
        self.svv += (v * v).sum(0)
        if d is not None:
            self.svd += d @ v
            self.sd += float(d.sum())
            self.sdd += float(d @ d)
        if self.grid is not None and self.floor is not None:
            index, inside = M.box_index(xy, *self.floor, boxes=self.boxes)
            for b in range(self.grid.shape[0]):
                boxes_b = np.unique(index[inside[:, b], b])
                self.visited[b] += np.count_nonzero(~self.grid[b, boxes_b])
                self.grid[b, boxes_b] = True

    def rho(self) -> np.ndarray:
        """rho(v, D) per robot so far (NaN while undefined)."""
        return M.pearson_from_sums(self.n, self.sv, self.svv, self.sd, self.sdd, self.svd)

    def coverage(self) -> np.ndarray:
        """Area coverage per robot so far, percent."""
        if self.grid is None:
            return np.full(len(self.sv), np.nan)
        return 100.0 * self.visited / self.grid.shape[1]


class _StopSignals:
    """SIGINT/SIGTERM handlers that only set a flag; the previous handlers come back after."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._prev: dict[int, Any] = {}

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._prev[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        for sig, h in self._prev.items():
            signal.signal(sig, h)
        self._prev.clear()


def _progress(enabled: bool, duration: float) -> Any:
    """A tqdm bar in simulated seconds (only on a TTY), or None."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    cols = shutil.get_terminal_size((100, 20)).columns  # a pty may report width 0
    return tqdm(total=round(duration, 2), unit="sim s", leave=True, ncols=cols,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}<{remaining}{postfix}]")


def _update_bar(r: _Run) -> None:
    s = r.s
    if s.steps % 100 and s.steps != r.T:
        return
    sim = s.steps * s.dt
    wall = time.perf_counter() - r.wall0
    v10 = float(M.window_mean(s.v, s.steps, int(round(10.0 / s.dt))).mean())
    r.bar.n = round(sim, 2)
    r.bar.set_postfix_str(f"rtf {sim / wall if wall > 0 else math.inf:.1f}x, v10s {v10:+.2f} m/s",
                          refresh=True)
