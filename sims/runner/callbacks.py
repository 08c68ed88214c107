"""Run callbacks: the one extension point of the loop (stable-baselines3's callbacks as model).

:func:`sims.runner.loop.simulate` calls every callback of its list at four fixed points:

- ``on_start(run)``: once, the outputs open, before the first control step (after a resume's
  replay: ``run.step`` is the checkpoint's step);
- ``on_step(run)``: after every control step (``run.step`` = steps done, 1, 2, ...);
- ``on_dump(run, diag)``: every ``log_every`` steps (and at the last), after the TensorBoard dump,
  with the agent's diagnostics of that dump (numpy ``[B]`` arrays: tle, prediction_error, ...);
- ``on_end(run)``: once, after the final outputs (metrics.json, timeseries.npz) are written.

Each hook gets the same :class:`RunView`, a read-only view of the running loop. A callback may
read anything there and submit changes through ``run.controls`` (applied at the next control-step
boundary and recorded, :mod:`sims.runner.events`); it must not change the robot, the agent or the
series itself, or the run is no longer what its events say. The loop's own figures and
periodic checkpoints are a callback on the same list, first; the TensorBoard dump comes just
before ``on_dump``. A callback that raises a ``ValueError`` or ``RuntimeError`` stops the run like
an error of the robot (status ``error at t=...``, its data kept: fault injection in tests).

The live page (``live=true``, ``sims.live``) is one such callback; tests inject their own
(``simulate(..., callbacks=[...])`` or ``sims.runner.cli.run(cfg, dir, callbacks=[...])``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from sims.robots.protocol import RobotLike, RobotState

    from .events import RunControls

__all__ = ["RunCallback", "RunView", "CallbackList"]


class RunView:
    """A read-only view of the running loop, given to every hook (attributes read the loop's state
    when asked: nothing is copied per step).

    Attributes:
        step: Control steps done.
        t: Simulated seconds done (``step * dt``).
        dt: The control period, s.
        batch_size: B robots.
        wall: Wall-clock seconds since the run started (a resumed run counts its earlier part).
        robot: The batched robot (``RobotLike``); read only (``robot.state()`` is the latest
            state, also in ``state``).
        agent: The agent (a ``GuidedAgent`` from ``gso-run``).
        teacher: Its teacher, or None.
        state: The latest ``RobotState`` (None before the first step).
        x: ``[B, n_sensors]`` float64, the sensors the next step's agent reads.
        y: ``[B, n_motors]`` float64, the motor values of the last step (zeros before the first).
        v: ``[B]``, the velocity of the last step (m/s; zeros before the first).
        gammas: ``[B]``, γ in force now.
        k: The cross-motor shift k in force now (the next control step's), or None (no
            teacher with a k).
        teacher_enabled: Whether the teacher's targets are used (``teacher.enabled``).
        paused: The loop waits at a control-step boundary (``run.pause``).
        speed: ``"fast"`` (as fast as it goes) or ``"realtime"`` (simulated time follows the wall
            clock).
        real_time_factor: Simulated over wall seconds since the start (or the resume).
        controls: The run's :class:`~sims.runner.events.RunControls` (submit changes there).
        run_dirs: One output directory per robot (``b<i>/`` of a batch).
        checkpoint_dir: The run directory (``checkpoint.pt``, ``events.jsonl``).
        series: The run's ``Series`` (``sims.runner.loop``): ``series.v[:step]``,
            ``series.com_xy[:step]``, ``series.omega_z[:step]``, ``series.k[:step]`` (or None)
            at full rate, ``series.x``/``series.y`` every ``series.every`` steps. The rows
            ``[:step]`` are valid; rows before ``step - 8000`` may have been released from
            memory (a read maps them in again from the file, slower): read trailing windows.
    """

    __slots__ = ("_r",)

    def __init__(self, run: Any) -> None:
        self._r = run  # the loop's run state (sims.runner.loop._Run)

    @property
    def step(self) -> int:
        return int(self._r.s.steps)

    @property
    def t(self) -> float:
        return self._r.s.steps * self._r.s.dt

    @property
    def dt(self) -> float:
        return float(self._r.s.dt)

    @property
    def batch_size(self) -> int:
        return int(self._r.robot.batch_size)

    @property
    def wall(self) -> float:
        return time.perf_counter() - self._r.wall0

    @property
    def robot(self) -> RobotLike:
        return self._r.robot

    @property
    def agent(self) -> Any:
        return self._r.agent

    @property
    def teacher(self) -> Any:
        return self._r.teacher

    @property
    def state(self) -> RobotState | None:
        return self._r.st

    @property
    def x(self) -> np.ndarray:
        return self._r.x.detach().numpy()

    @property
    def y(self) -> np.ndarray:
        y = self._r.y
        if y is None:
            return np.zeros((self.batch_size, self._r.robot.n_motors))
        return y.detach().numpy()

    @property
    def v(self) -> np.ndarray:
        st = self._r.st
        return np.zeros(self.batch_size) if st is None else np.asarray(st.v)

    @property
    def gammas(self) -> np.ndarray:
        return self._r.steer.gammas.copy()

    @property
    def k(self) -> int | None:
        return self._r.steer.k(self._r.s.steps)

    @property
    def teacher_enabled(self) -> bool:
        return bool(self._r.steer.teacher_enabled)

    @property
    def paused(self) -> bool:
        return bool(self._r.steer.paused)

    @property
    def speed(self) -> str:
        return str(self._r.steer.speed)

    @property
    def real_time_factor(self) -> float:
        r = self._r
        wall = time.perf_counter() - r.wall_resumed
        done = (r.s.steps - r.start_step) * r.s.dt
        return done / wall if wall > 0 else 0.0

    @property
    def controls(self) -> RunControls:
        return self._r.steer.controls

    @property
    def run_dirs(self) -> list[Path]:
        return list(self._r.spec.run_dirs)

    @property
    def checkpoint_dir(self) -> Path:
        return Path(self._r.spec.checkpoint_dir)

    @property
    def series(self) -> Any:
        return self._r.s


class RunCallback:
    """Base class of a run callback: every hook is a no-op; override the ones you need."""

    def on_start(self, run: RunView) -> None:
        """Once, before the first control step (outputs open; a resume has replayed its steps)."""

    def on_step(self, run: RunView) -> None:
        """After every control step (``run.step`` = steps done)."""

    def on_dump(self, run: RunView, diag: dict[str, np.ndarray]) -> None:
        """Every ``log_every`` steps, after the TensorBoard dump; ``diag``: the agent's
        diagnostics of that dump (numpy arrays)."""

    def on_end(self, run: RunView) -> None:
        """Once, after the final outputs are written (also after an interruption or an error)."""


class CallbackList(RunCallback):
    """Several callbacks called in order, as one; the hooks a callback does not override are
    skipped (``on_step`` costs nothing per step for a callback without one)."""

    def __init__(self, callbacks: list[RunCallback] | tuple[RunCallback, ...] = ()) -> None:
        for c in callbacks:
            if not isinstance(c, RunCallback):
                raise TypeError(f"callbacks must be RunCallback instances, got {type(c).__name__}")
        self.callbacks = list(callbacks)
        self._step = [c.on_step for c in self.callbacks
                      if type(c).on_step is not RunCallback.on_step]

    def on_start(self, run: RunView) -> None:
        for c in self.callbacks:
            c.on_start(run)

    def on_step(self, run: RunView) -> None:
        for f in self._step:
            f(run)

    def on_dump(self, run: RunView, diag: dict[str, np.ndarray]) -> None:
        for c in self.callbacks:
            c.on_dump(run, diag)

    def on_end(self, run: RunView) -> None:
        for c in self.callbacks:
            c.on_end(run)
