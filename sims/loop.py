"""The closed loop of one (batched) run: robot ↔ agent, series, metrics, logs, checkpoint.

``simulate`` runs B robots with one batched agent; B = 1 is the same code path. The per-step
work is the agent step, the robot step and three stores into preallocated numpy arrays;
everything else (TensorBoard, running measures, figures, progress bar) happens every
``log_every`` steps on slices of those arrays.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from . import metrics as M
from .checkpoint import (
    CHECKPOINT,
    LAST_GOOD,
    MOTORS,
    MotorLog,
    ResumeError,
    rng_state,
    set_rng_state,
    write_checkpoint,
)
from .recorder import Recorder

__all__ = ["RunSpec", "Series", "simulate", "compute_metrics", "floor_ranges"]

log = logging.getLogger(__name__)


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
    faults: dict[str, float] = field(default_factory=dict)
    """Bounds of the fault checks (keys of FAULT_DEFAULTS); missing keys take the defaults."""


@dataclass
class Series:
    """Full-rate series of B robots, [T, B, ...] (only the first ``steps`` rows are filled)."""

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
    """Per robot: number of valid steps (< steps where that robot diverged)."""
    status: list[str] = field(default_factory=list)


def floor_ranges(bounds: Any) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The arena floor as ``((x_min, x_max), (y_min, y_max))`` from ``robot.arena_bounds``.

    Accepts ``((x_min, x_max), (y_min, y_max))``, ``(x_min, x_max, y_min, y_max)`` (what
    ``sims.robots`` gives) or an object
    with ``x_min``/``x_max``/``y_min``/``y_max`` attributes; ``None`` stays ``None``.
    """
    if bounds is None:
        return None
    if all(hasattr(bounds, a) for a in ("x_min", "x_max", "y_min", "y_max")):
        return (float(bounds.x_min), float(bounds.x_max)), (float(bounds.y_min), float(bounds.y_max))
    a = np.asarray(bounds, dtype=np.float64)
    if a.shape == (2, 2):
        return (float(a[0, 0]), float(a[0, 1])), (float(a[1, 0]), float(a[1, 1]))
    if a.shape == (4,):
        return (float(a[0]), float(a[1])), (float(a[2]), float(a[3]))
    raise ValueError(f"arena_bounds has an unknown layout: {bounds!r}")


def _offset(robot: Any, b: int) -> tuple[float, float]:
    """Robot b's start point (its arena's centre) in world coordinates; (0, 0) if unknown."""
    fn = getattr(robot, "robot_offset", None)
    return tuple(map(float, fn(b))) if fn is not None else (0.0, 0.0)


def _controller_matrix(agent: Any) -> torch.Tensor | None:
    """The controller matrix C [B, m, n] from the agent's state_dict (for the heat map)."""
    for key, value in agent.state_dict().items():
        if (key == "C" or key.endswith(".C")) and isinstance(value, torch.Tensor) and value.ndim == 3:
            return value
    return None


def simulate(robot: Any, agent: Any, teacher: Any, spec: RunSpec,
             resume: dict[str, Any] | None = None) -> Series:
    """Run the closed loop for ``spec.duration`` simulated seconds and write all outputs.

    Args:
        robot: A batched robot (``reset``, ``step``, ``state``, ``control_dt`` ...).
        agent: A batched agent (``step``, ``diagnostics``, ``state_dict``).
        teacher: The teacher (or ``None``); ``teacher.k_at(t)`` is logged if it exists.
        spec: Durations, output directories (one per robot) and logging settings.
        resume: A checkpoint payload (``checkpoint.pt`` of this run): the world is rebuilt and the
            recorded motor commands replayed, then the loop goes on from its step.

    Returns:
        The filled :class:`Series`; metrics.json, timeseries.npz, tb/ and checkpoint.pt have
        been written.

    SIGINT and SIGTERM (main thread only) stop the loop at the end of the current step; the
    checkpoint, metrics.json (status ``interrupted at t=...``) and TensorBoard are written.
    """
    B = robot.batch_size
    dt = float(robot.control_dt)
    T = max(1, int(round(spec.duration / dt)))
    every = spec.timeseries_every
    has_k = teacher is not None and getattr(teacher, "k_at", lambda t: None)(0) is not None
    floor = floor_ranges(getattr(robot, "arena_bounds", None))
    s = Series(
        dt=dt,
        # np.full, not np.zeros: the pages are touched now, so memory use is flat during the run
        v=np.full((T, B), 0.0),
        com_xy=np.full((T, B, 2), 0.0),
        omega_z=np.full((T, B), 0.0),
        k=np.full(T, 0, dtype=np.int8) if has_k else None,
        x=np.full((T // every + 1, B, robot.n_sensors), 0.0, dtype=np.float32),
        y=np.full((T // every + 1, B, robot.n_motors), 0.0, dtype=np.float32),
        every=every,
        end=np.full(B, -1, dtype=np.int64),
        status=["completed"] * B,
    )
    gammas = np.asarray(spec.gammas, dtype=np.float64)
    run_stats = _RunningStats(B, floor, spec.coverage_boxes)
    fig_steps = int(round(spec.figure_every / dt)) if spec.figure_every > 0 else 0
    ckpt_steps = int(round(spec.checkpoint_every / dt)) if spec.checkpoint_every > 0 else 0
    w10, w60 = int(round(10.0 / dt)), int(round(60.0 / dt))
    alive = np.ones(B, dtype=bool)
    faults = {**FAULT_DEFAULTS, **(spec.faults or {})}

    offsets = np.array([_offset(robot, b) for b in range(B)])  # each robot's own arena/lane
    spec.checkpoint_dir.mkdir(parents=True, exist_ok=True)
    motors_path = spec.checkpoint_dir / MOTORS
    x = robot.reset(seed=spec.seed)
    t0, last_dump, wall_before = 0, 0, 0.0
    if resume is not None:
        x = _restore(robot, agent, resume, s, run_stats, alive, motors_path, spec, T)
        t0 = s.steps
        last_dump = s.steps if s.steps == T else (s.steps // spec.log_every) * spec.log_every
        wall_before = float(resume.get("wall_seconds", 0.0))
    recs = [Recorder(d / "tb", step_seconds=dt, purge_step=last_dump + 1 if resume else None)
            for d in spec.run_dirs]
    motors = MotorLog(motors_path, B, robot.n_motors, capacity=max(spec.log_every, 1), start=t0)
    mbuf = torch.from_numpy(motors.buf)
    checks = _FaultChecks(agent, B, faults)
    dead = None  # torch bool [B, 1] once a robot is stopped: its motors are held at zero
    if not alive.all():
        dead = torch.from_numpy(~alive)[:, None]
    bar = _progress(spec.progress, spec.duration)
    if bar is not None and t0:
        bar.n = round(t0 * dt, 2)
    stop = _StopSignals()
    ctx = _LoopContext(agent, spec, s, motors, recs, x)
    wall0 = time.perf_counter()
    t = t0
    try:
        stop.install()
        for t in range(t0, T):
            # ---- the loop: agent, robot, state -> preallocated arrays
            y = agent.step(x)
            if t % every == 0:
                s.x[t // every] = x.detach().numpy()
                s.y[t // every] = y.detach().numpy()
            if not torch.isfinite(y).all():
                y = _freeze_diverged(y, alive, s, t, "diverged (non-finite motor values)")
                dead = torch.from_numpy(~alive)[:, None]
            if dead is not None:
                y = y.masked_fill(dead, 0.0)
            mbuf[t - motors.start] = y
            x = robot.step(y)
            st = robot.state()
            s.v[t] = st.v
            s.com_xy[t] = st.com[:, :2] - offsets
            s.omega_z[t] = st.omega_z
            if has_k:
                s.k[t] = teacher.k_at(t)
            s.steps = t + 1
            # ---- decimated: logs, running measures, faults, figures, checkpoints, progress
            if s.steps % spec.log_every == 0 or s.steps == T:
                diag = _dump(recs, s, last_dump, s.steps, run_stats, agent, gammas, w10, w60)
                last_dump = s.steps
                motors.flush(s.steps)
                if checks.run(diag, st, alive, s, ctx):
                    dead = torch.from_numpy(~alive)[:, None]
                    if not alive.any():
                        log.error("all robots stopped at t=%.2fs; ending the run", s.steps * dt)
                        break
                if bar is not None:
                    _update_bar(bar, s, dt, wall0, w10)
            if fig_steps and s.steps % fig_steps == 0:
                _figures(recs, agent, s, floor)
            if ckpt_steps and s.steps % ckpt_steps == 0:
                ctx.x = x
                _checkpoint(ctx, alive)
            if stop.signum is not None:
                break
    except KeyboardInterrupt:  # a SIGINT that reached us outside the handler (not main thread)
        stop.signum = signal.SIGINT
    except (ValueError, RuntimeError) as e:  # the robot refused (e.g. blew up): keep the data
        msg = f"error at t={s.steps * dt:.2f}s: {e}"
        log.error("%s", msg)
        s.status = [msg if a else st_ for a, st_ in zip(alive, s.status, strict=True)]
    finally:
        stop.restore()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0 + wall_before
    interrupted = stop.signum is not None
    if interrupted:
        why = f"interrupted at t={s.steps * dt:.2f}s ({signal.Signals(stop.signum).name})"
        log.warning("%s: checkpoint and outputs written; resume with resume=true", why)
        s.status = [why if a else st_ for a, st_ in zip(alive, s.status, strict=True)]
    ended = s.end.copy()
    s.end = np.where(s.end < 0, s.steps, s.end)

    if s.steps > 0:
        _figures(recs, agent, s, floor)
    ctx.x = x
    ctx.wall = wall
    _checkpoint(ctx, alive, end=ended, final=True)
    motors.close()
    nonfinite = _nonfinite_counts(agent, B)
    for b, d in enumerate(spec.run_dirs):
        m = compute_metrics(s, b, robot, has_k, spec)
        m["wall_seconds"] = wall
        m["realtime_factor"] = (s.steps * dt / wall) if wall > 0 else None
        m["batch_index"], m["batch_size"] = b, B
        m["gamma"] = float(gammas[b])
        m["seed"] = spec.seed + b
        m["nonfinite_sensor_values"] = nonfinite[b]
        _save_series(d / "timeseries.npz", s, b)
        _write_json(d / "metrics.json", m)
        if not interrupted:
            recs[b].hparams(spec.hparams[b] if spec.hparams else {"gamma": float(gammas[b])}, m)
        recs[b].close()
    if all(st_ == "completed" for st_ in s.status):
        motors_path.unlink(missing_ok=True)  # only needed to resume
    return s


FAULT_DEFAULTS = {"max_param": 1e3, "max_prediction_error": 1e4, "max_closure_gap": 0.5,
                  "max_speed": 50.0}


class _StopSignals:
    """SIGINT/SIGTERM handlers that only set a flag; the previous handlers come back after."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._prev: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:  # noqa: ARG002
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


@dataclass
class _LoopContext:
    """What a checkpoint needs from the loop."""

    agent: Any
    spec: RunSpec
    s: Series
    motors: MotorLog
    recs: list
    x: Any
    wall: float = 0.0
    faulted: bool = False


def _checkpoint(ctx: _LoopContext, alive: np.ndarray, end: np.ndarray | None = None,
                final: bool = False) -> None:
    """Motor rows fsynced, TensorBoard flushed, then checkpoint.pt written atomically.

    The final checkpoint of a run whose robots all completed has no series (``None``): the run
    is not resumed (its motor log is deleted) and timeseries.npz holds them.
    """
    s, spec = ctx.s, ctx.spec
    ctx.motors.sync(s.steps)
    for r in ctx.recs:
        r.flush()
    n, nd = s.steps, (s.steps + s.every - 1) // s.every
    x = ctx.x.detach().numpy() if isinstance(ctx.x, torch.Tensor) else np.asarray(ctx.x)
    payload = {
        "agent": ctx.agent.state_dict(),
        "step": n,
        "sim_seconds": n * s.dt,
        "seed": spec.seed,
        "gammas": list(map(float, spec.gammas)),
        "run_dirs": [str(p) for p in spec.run_dirs],
        "x": np.array(x, dtype=np.float64),
        "series": None if final and all(st == "completed" for st in s.status) else {
            "v": s.v[:n], "com_xy": s.com_xy[:n], "omega_z": s.omega_z[:n],
            "k": None if s.k is None else s.k[:n],
            "x": s.x[:nd], "y": s.y[:nd],
        },
        "alive": alive.copy(),
        "end": (s.end if end is None else end).copy(),
        "status": list(s.status),
        "wall_seconds": ctx.wall,
        "rng": rng_state(),
        **spec.extra_checkpoint,
    }
    write_checkpoint(spec.checkpoint_dir / CHECKPOINT, payload)


def _restore(robot, agent, ck: dict, s: Series, rs: _RunningStats, alive: np.ndarray,
             motors_path: Path, spec: RunSpec, T: int) -> torch.Tensor:
    """Replay the recorded motors on the rebuilt robot, check x, then restore agent and series."""
    n = int(ck["step"])
    B, m = robot.batch_size, robot.n_motors
    if n > T:
        raise ResumeError(f"gso-run: cannot resume: the checkpoint is at step {n}, the run has {T}")
    rows = MotorLog.read(motors_path, n, B, m)
    t0 = time.perf_counter()
    x = None
    for t in range(n):
        x = robot.step(rows[t])
    if n:
        log.info("resume: replayed %d steps (%.1f s simulated) in %.1f s", n, n * s.dt,
                 time.perf_counter() - t0)
        got = x.detach().numpy()
        want = np.asarray(ck["x"], dtype=np.float64)
        if got.shape != want.shape or got.tobytes() != want.tobytes():
            diff = float(np.nanmax(np.abs(got - want))) if got.shape == want.shape else math.nan
            raise ResumeError(
                f"gso-run: cannot resume: replaying {n} recorded motor steps did not reproduce the "
                f"checkpoint's sensor values (max |dx| = {diff:.3g}); the robot, its config or the "
                "PyBullet build differ from the run that wrote the checkpoint"
            )
    else:
        x = robot.reset(seed=spec.seed)
    agent.load_state_dict(ck["agent"])
    set_rng_state(ck["rng"])
    ser = ck["series"]
    nd = ser["x"].shape[0]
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
        rs.update(s.v[a:b], d, s.com_xy[a:b])
    return x


class _FaultChecks:
    """Per-robot checks after each dump: agent parameters, prediction error, physics."""

    def __init__(self, agent: Any, B: int, bounds: dict[str, float]) -> None:
        self.B = B
        self.bounds = bounds
        self.C = _controller_matrix(agent)
        self.tensors = [v for v in agent.state_dict().values()
                        if isinstance(v, torch.Tensor) and v.is_floating_point()
                        and v.ndim >= 1 and v.shape[0] == B]

    def run(self, diag: dict[str, np.ndarray], st: Any, alive: np.ndarray, s: Series,
            ctx: _LoopContext) -> bool:
        """Stop the robots that fail a check; True if any was stopped now."""
        B, lim = self.B, self.bounds
        why: list[str | None] = [None] * B
        bad = np.zeros(B, dtype=bool)
        for v in self.tensors:
            bad |= ~torch.isfinite(v.reshape(B, -1)).all(1).numpy()
        for b in np.flatnonzero(bad):
            why[b] = "diverged: non-finite agent parameters"
        if self.C is not None:
            cmax = self.C.detach().abs().reshape(B, -1).amax(1).numpy()
            for b in np.flatnonzero(cmax > lim["max_param"]):
                why[b] = why[b] or f"diverged: max |C| = {cmax[b]:.3g} > faults.max_param = {lim['max_param']:g}"
        pe = diag.get("prediction_error")
        if pe is not None:
            pe = np.broadcast_to(pe, (B,))
            for b in np.flatnonzero(~(pe <= lim["max_prediction_error"])):
                why[b] = why[b] or (f"diverged: prediction error {pe[b]:.3g} > "
                                    f"faults.max_prediction_error = {lim['max_prediction_error']:g}")
        com = np.asarray(st.com, dtype=np.float64)
        for b in np.flatnonzero(~np.isfinite(com).all(1)):
            why[b] = why[b] or "physics blow-up: non-finite centre of mass"
        gap = getattr(st, "closure_gap", None)
        if gap is not None:
            gap = np.broadcast_to(np.asarray(gap, dtype=np.float64), (B,))
            for b in np.flatnonzero(~(gap <= lim["max_closure_gap"])):
                why[b] = why[b] or (f"physics blow-up: ring closure gap {gap[b]:.3g} m > "
                                    f"faults.max_closure_gap = {lim['max_closure_gap']:g} m")
        vel = getattr(st, "com_vel", None)
        if vel is not None:
            speed = np.linalg.norm(np.asarray(vel, dtype=np.float64).reshape(B, -1), axis=1)
            for b in np.flatnonzero(~(speed <= lim["max_speed"])):
                why[b] = why[b] or (f"physics blow-up: centre-of-mass speed {speed[b]:.3g} m/s > "
                                    f"faults.max_speed = {lim['max_speed']:g} m/s")
        new = [b for b in range(B) if why[b] is not None and alive[b]]
        if not new:
            return False
        if not ctx.faulted:
            ctx.faulted = True
            ck = ctx.spec.checkpoint_dir / CHECKPOINT
            if ck.exists():
                shutil.copy2(ck, ctx.spec.checkpoint_dir / LAST_GOOD)
        for b in new:
            alive[b] = False
            s.end[b] = s.steps
            s.status[b] = f"{why[b]} at t={s.steps * s.dt:.2f}s"
            log.error("robot %d stopped: %s (its data up to there is kept; last good checkpoint: %s)",
                      b, s.status[b], ctx.spec.checkpoint_dir / LAST_GOOD)
        return True


def _nonfinite_counts(agent: Any, B: int) -> list[int]:
    ctrl = getattr(agent, "controller", agent)
    c = getattr(ctrl, "nonfinite_count", None)
    if c is None:
        return [0] * B
    return [int(v) for v in np.broadcast_to(c.detach().reshape(-1).numpy(), (B,))]


def _write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def compute_metrics(s: Series, b: int, robot: Any, has_k: bool, spec: RunSpec) -> dict[str, Any]:
    """metrics.json of robot ``b`` from the series (exactly what timeseries.npz holds)."""
    n = int(s.end[b])
    dt = s.dt
    out: dict[str, Any] = {
        "status": s.status[b],
        "sim_seconds": n * dt,
        "steps": n,
        "control_dt": dt,
    }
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
    out["mean_v"] = M.mean_velocity(v)
    out["mean_abs_v"] = M.mean_abs(v)
    out["mean_abs_omega_z"] = M.mean_abs(wz)
    if has_k:
        out["rho_vk"] = M.rho_vk(v, s.k[:n])
    seg = getattr(robot, "segment_length", None)
    if seg is not None:
        out["dist"] = M.distance(v, dt, seg)
        kw = {"threshold": spec.tts_threshold, "window_s": spec.tts_window_s}
        if has_k:
            out["tts"] = M.time_to_start(v, dt, direction=M.direction_signal(s.k[:n]), **kw)
        else:
            both = [M.time_to_start(v, dt, direction=d, **kw) for d in (1.0, -1.0)]
            both = [x for x in both if x is not None]
            out["tts"] = min(both) if both else None
    floor = floor_ranges(getattr(robot, "arena_bounds", None))
    if floor is not None:
        out["area_coverage"] = M.area_coverage(s.com_xy[:n, b], *floor, boxes=spec.coverage_boxes)
    return out


# ------------------------------------------------------------------------------ helpers


class _RunningStats:
    """Running sums for rho(v, k) and the visited-box grid, updated on each dump's slice."""

    def __init__(self, B: int, floor: Any, boxes: int) -> None:
        self.n = 0
        self.sv = np.zeros(B)
        self.svv = np.zeros(B)
        self.svd = np.zeros(B)
        self.sd = 0.0
        self.sdd = 0.0
        self.floor = floor
        self.boxes = boxes
        self.grid = np.zeros((B, boxes * boxes), dtype=bool) if floor is not None else None

    def update(self, v: np.ndarray, d: np.ndarray | None, xy: np.ndarray) -> None:
        self.n += v.shape[0]
        self.sv += v.sum(0)
        self.svv += (v * v).sum(0)
        if d is not None:
            self.svd += d @ v
            self.sd += float(d.sum())
            self.sdd += float(d @ d)
        if self.grid is not None:
            (x0, x1), (y0, y1) = self.floor
            ix = np.floor((xy[..., 0] - x0) / (x1 - x0) * self.boxes).astype(np.int64)
            iy = np.floor((xy[..., 1] - y0) / (y1 - y0) * self.boxes).astype(np.int64)
            ok = (ix >= 0) & (ix < self.boxes) & (iy >= 0) & (iy < self.boxes)
            for b in range(self.grid.shape[0]):
                self.grid[b, ix[ok[:, b], b] * self.boxes + iy[ok[:, b], b]] = True

    def rho(self) -> np.ndarray:
        n = self.n
        cov = self.svd - self.sv * self.sd / n
        var_v = self.svv - self.sv**2 / n
        var_d = self.sdd - self.sd**2 / n
        with np.errstate(invalid="ignore", divide="ignore"):
            r = cov / np.sqrt(var_v * var_d)
        return np.where((var_d > 1e-12) & (var_v > 1e-12), r, np.nan)

    def coverage(self) -> np.ndarray:
        return 100.0 * self.grid.mean(axis=1)


def _dump(recs, s: Series, a: int, b: int, rs: _RunningStats, agent, gammas, w10, w60) -> dict:
    v = s.v[a:b]
    d = M.direction_signal(s.k[a:b]) if s.k is not None else None
    rs.update(v, d, s.com_xy[a:b])
    vel = v.mean(0)
    v10 = s.v[max(0, b - w10) : b].mean(0)
    v60 = s.v[max(0, b - w60) : b].mean(0)
    wz = np.abs(s.omega_z[a:b]).mean(0)
    rho = rs.rho() if d is not None else None
    cov = rs.coverage() if rs.grid is not None else None
    diag = {k: val.detach().reshape(-1).numpy() for k, val in agent.diagnostics().items()}
    for i, r in enumerate(recs):
        r.record("motion/velocity", vel[i])
        r.record("motion/v_mean_10s", v10[i])
        r.record("motion/v_mean_1min", v60[i])
        r.record("motion/abs_omega_z", wz[i])
        r.record("guidance/gamma", gammas[i])
        if d is not None:
            r.record("guidance/k", s.k[b - 1])
            r.record("guidance/rho_vk", rho[i])
        if cov is not None:
            r.record("motion/area_coverage", cov[i])
        for key, val in diag.items():
            r.record(f"learning/{key}", val[i] if val.size > 1 else val[0])
        r.dump(b)
    return diag


def _figures(recs, agent, s: Series, floor) -> None:
    C = _controller_matrix(agent)
    n = s.steps
    stride = max(1, n // 4000)
    for i, r in enumerate(recs):
        if C is not None:
            r.heatmap("learning/C", C[i].detach().numpy(), n, title=f"C at t = {n * s.dt:.0f} s")
        r.trajectory("motion/trajectory", s.com_xy[:n:stride, i], n, bounds=floor)


def _save_series(path: Path, s: Series, b: int) -> None:
    n = int(s.end[b])
    nd = (n + s.every - 1) // s.every
    arrays = {
        "t": np.arange(1, n + 1) * s.dt,
        "dt": np.float64(s.dt),
        "v": s.v[:n, b],
        "com_xy": s.com_xy[:n, b],
        "omega_z": s.omega_z[:n, b],
        "t_xy": np.arange(nd) * s.every * s.dt,
        "x": s.x[:nd, b],
        "y": s.y[:nd, b],
    }
    if s.k is not None:
        arrays["k"] = s.k[:n]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def _freeze_diverged(y: torch.Tensor, alive: np.ndarray, s: Series, t: int, why: str) -> torch.Tensor:
    bad = (~torch.isfinite(y).all(dim=-1)).numpy()
    for b in np.flatnonzero(bad & alive):
        alive[b] = False
        s.end[b] = t
        s.status[b] = f"{why} at t={t * s.dt:.2f}s"
    return torch.where(torch.isfinite(y), y, torch.zeros_like(y))


def _progress(enabled: bool, duration: float):
    if not enabled or not sys.stderr.isatty():
        return None
    import shutil

    from tqdm import tqdm

    cols = shutil.get_terminal_size((100, 20)).columns  # a pty may report width 0
    return tqdm(total=round(duration, 2), unit="sim s", leave=True, ncols=cols,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}<{remaining}{postfix}]")


def _update_bar(bar, s: Series, dt: float, wall0: float, w10: int) -> None:
    if s.steps % 100 and s.steps != s.v.shape[0]:
        return
    sim = s.steps * dt
    wall = time.perf_counter() - wall0
    v10 = float(s.v[max(0, s.steps - w10) : s.steps].mean())
    bar.n = round(sim, 2)
    bar.set_postfix_str(f"rtf {sim / wall if wall > 0 else math.inf:.1f}x, v10s {v10:+.2f} m/s",
                        refresh=True)
