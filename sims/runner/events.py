"""The run's control events: what a user (the live page, a script) changes while a run goes on.

A change is submitted to :class:`RunControls` from any thread (a web server's, a test's); it is
checked at once (a bad key or value is a one-line :class:`ValueError` naming the key and the
allowed values) and queued. The loop applies the queue at the next control-step boundary, before
the step: an event applied "at step n" is one the agent sees from its step n on (n control steps
done). Each applied event is one JSON line of ``events.jsonl``::

    {"step": 120, "key": "guidance.gamma", "value": 0.003, "wall": 1.25}

(``wall``: seconds since the run started), written and flushed at once, and a TensorBoard scalar
``events/<key>`` (or text, for a value that is no number) at that step. The file lives in the
checkpoint directory, the run directory (a batch of B robots shares one agent and so one list of
events; there is one ``events.jsonl`` beside ``checkpoint.pt``, not one per ``b<i>/``).

The keys (:data:`ALLOWED` says what each takes):

- ``guidance.gamma``: γ >= 0 of every robot, or ``{"robot": b, "value": g}`` of robot b;
- ``teacher.k``: the cross-motor shift k (one of ``gso_torch.teachers.K_VALUES``) from now on;
- ``teacher.switch`` (no value): the next k of the teacher's ``k_sequence`` now;
- ``teacher.enabled``: the teacher on or off (off: its targets are not used);
- ``run.pause`` (bool), ``run.step`` (n >= 1: advance n steps while paused), ``run.speed``
  (``"fast"`` or ``"realtime"``), ``checkpoint.now`` (no value), ``clip.now`` (seconds > 0: a
  GIF of the last seconds in the run dir, written by the clip callback where one runs).

The first four (:data:`STATE_KEYS`) change the trajectory: ``resume=true`` and ``replay=RUN_DIR``
reapply them at the same control steps, so a run steered by hand is rerun bit for bit. The others
are recorded but change no trajectory. :func:`read_events` reads a file back,
:func:`schedule` turns it into what a replay applies.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gso_torch.teachers import K_VALUES

from .config import ConfigError

__all__ = [
    "EVENTS_FILE",
    "ALLOWED",
    "KEYS",
    "STATE_KEYS",
    "SPEEDS",
    "RunControls",
    "check_event",
    "read_events",
    "schedule",
    "ReplayError",
    "Steering",
    "append_line",
]

EVENTS_FILE = "events.jsonl"

SPEEDS = ("fast", "realtime")

#: Every key and the values it takes (the one-line errors say this).
ALLOWED: dict[str, str] = {
    "guidance.gamma": 'a number >= 0 (every robot) or {"robot": b, "value": g} (robot b, g >= 0)',
    "teacher.k": f"one of {', '.join(map(str, K_VALUES))} (a teacher with a shift k)",
    "teacher.switch": "null (the next k of the teacher's k_sequence, now)",
    "teacher.enabled": "true or false",
    "run.pause": "true or false",
    "run.step": "an integer n >= 1 (control steps to advance while paused)",
    "run.speed": " or ".join(f'"{s}"' for s in SPEEDS),
    "checkpoint.now": "null",
    "clip.now": "a number of seconds > 0 (the clip's length)",
}
KEYS: tuple[str, ...] = tuple(ALLOWED)

#: The keys whose events change the trajectory (what resume and replay reapply).
STATE_KEYS: frozenset[str] = frozenset({"guidance.gamma", "teacher.k", "teacher.switch",
                                        "teacher.enabled"})


class ReplayError(ConfigError):
    """``replay=RUN_DIR`` or a resume cannot reapply the events (one line, the run does not start)."""


def _refuse(key: str, value: Any, why: str = "") -> ValueError:
    return ValueError(f"{key} must be {ALLOWED[key]}{why}, got {value!r}")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_event(key: str, value: Any = None, *, batch_size: int = 1, has_teacher: bool = True,
                has_k: bool = True) -> Any:
    """The event's value as the loop applies it (a float, an int, a bool, a dict or None), or a
    one-line :class:`ValueError` naming the key and what it allows.

    Args:
        key: One of :data:`KEYS`.
        value: Its value (JSON types; numpy scalars are taken as numbers).
        batch_size: B (the robot index of a per-robot γ is checked against it).
        has_teacher: The run has a teacher (``teacher.enabled`` needs one).
        has_k: The teacher has a shift k (``teacher.k`` and ``teacher.switch`` need one).
    """
    if not isinstance(key, str) or key not in ALLOWED:
        raise ValueError(f"the event key must be one of {', '.join(KEYS)}, got {key!r}")
    if hasattr(value, "item") and not isinstance(value, (dict, list, str)):
        value = value.item()  # a numpy scalar
    if key == "guidance.gamma":
        if isinstance(value, dict):
            b, g = value.get("robot"), value.get("value")
            if set(value) != {"robot", "value"} or not isinstance(b, int) or isinstance(b, bool) \
                    or not 0 <= b < batch_size or not _number(g) or float(g) < 0:  # type: ignore[arg-type]
                raise _refuse(key, value, f" with b in [0, {batch_size})")
            return {"robot": int(b), "value": float(g)}  # type: ignore[arg-type]
        if not _number(value) or value < 0:
            raise _refuse(key, value)
        return float(value)
    if key in ("teacher.k", "teacher.switch") and not has_k:
        raise ValueError(f"{key}: this run's teacher has no shift k (a cross-motor teacher with "
                         "k and no explicit perm has one)")
    if key == "teacher.enabled" and not has_teacher:
        raise ValueError(f"{key}: this run has no teacher (teacher=none)")
    if key == "teacher.k":
        if isinstance(value, bool) or not isinstance(value, int) or value not in K_VALUES:
            raise _refuse(key, value)
        return int(value)
    if key in ("teacher.enabled", "run.pause"):
        if not isinstance(value, bool):
            raise _refuse(key, value)
        return value
    if key == "run.step":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise _refuse(key, value)
        return int(value)
    if key == "run.speed":
        if value not in SPEEDS:
            raise _refuse(key, value)
        return str(value)
    if key == "clip.now":
        if not _number(value) or value <= 0:
            raise _refuse(key, value)
        return float(value)
    if value is not None:  # teacher.switch, checkpoint.now
        raise _refuse(key, value)
    return None


class RunControls:
    """The controls of one running loop: thread-safe submission, the applied events' log.

    Any thread may :meth:`submit`; the loop (one thread) takes the queue with :meth:`take` at each
    control-step boundary, applies each event and hands it back with :meth:`applied`, which
    appends it to the log (:meth:`events_since`) and to ``events.jsonl``.

    Args:
        batch_size: B robots (a per-robot γ names one of them).
        has_teacher: The run has a teacher.
        has_k: Its teacher has a shift k.
    """

    def __init__(self, batch_size: int = 1, *, has_teacher: bool = True, has_k: bool = True) -> None:
        self.batch_size = int(batch_size)
        self.has_teacher = bool(has_teacher)
        self.has_k = bool(has_k)
        self._lock = threading.Lock()
        self._queue: deque[tuple[str, Any]] = deque()
        self._log: list[dict[str, Any]] = []
        self._wake = threading.Event()

    def submit(self, key: str, value: Any = None) -> None:
        """Validate at once (ValueError, one line naming the key and the allowed values) and queue;
        applied by the loop at the next control-step boundary, then appended to events.jsonl."""
        v = check_event(key, value, batch_size=self.batch_size, has_teacher=self.has_teacher,
                        has_k=self.has_k)
        with self._lock:
            self._queue.append((key, v))
        self._wake.set()

    def events_since(self, n: int) -> list[dict[str, Any]]:
        """The applied events from the ``n``-th on (0: all), oldest first (copies)."""
        with self._lock:
            return [dict(e) for e in self._log[max(0, int(n)):]]

    def __len__(self) -> int:
        """The number of events applied so far."""
        with self._lock:
            return len(self._log)

    # -------------------------------------------------------------------------- the loop's side

    def take(self) -> list[tuple[str, Any]]:
        """The queued ``(key, value)`` pairs, oldest first; the queue is emptied."""
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
            self._wake.clear()
        return out

    def pending(self) -> bool:
        """Whether something was submitted and not yet taken (a cheap check, no lock)."""
        return bool(self._queue)

    def wait(self, timeout: float) -> None:
        """Sleep up to ``timeout`` s, less if something is submitted (the paused loop's poll)."""
        self._wake.wait(timeout)

    def applied(self, event: dict[str, Any]) -> None:
        """Append an applied event (``step``, ``key``, ``value``, ``wall``) to the log."""
        with self._lock:
            self._log.append(dict(event))

    def restore_log(self, events: Iterable[dict[str, Any]]) -> None:
        """Start the log with the events a resumed run had applied before its checkpoint."""
        with self._lock:
            self._log[:0] = [dict(e) for e in events]


def read_events(path: Path) -> list[dict[str, Any]]:
    """The events of an ``events.jsonl`` (a last line cut short by a crash is dropped)."""
    out = []
    lines = Path(path).read_text().splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines) - 1:  # written when the process died
                break
            raise ReplayError(f"gso-run: {path}: line {i + 1} is not JSON: {line[:80]!r}") from None
        if not isinstance(e, dict) or not {"step", "key", "value"} <= set(e) \
                or not isinstance(e["step"], int) or e["key"] not in ALLOWED:
            raise ReplayError(f"gso-run: {path}: line {i + 1} is no event "
                              f'({{"step": int, "key": one of {", ".join(KEYS)}, "value": ...}})')
        out.append(e)
    return out


def schedule(events: Sequence[dict[str, Any]], *, state_only: bool) -> list[dict[str, Any]]:
    """The events a replay applies, in order: the state-changing ones (``state_only``) or all,
    each ``{"step", "key", "value", "effective"}`` (``effective``: applied, not only recorded)."""
    out = []
    for e in events:
        state = e["key"] in STATE_KEYS
        if state or not state_only:
            out.append({"step": int(e["step"]), "key": e["key"], "value": e["value"],
                        "effective": state})
    return out


def append_line(f: Any, event: dict[str, Any]) -> None:
    """One event as a JSON line of an open ``events.jsonl``, flushed at once."""
    f.write(json.dumps(event, separators=(", ", ": ")) + "\n")
    f.flush()


# ------------------------------------------------------------------------------ the loop's side


def _tb_value(key: str, value: Any) -> float:
    """An applied event as one TensorBoard scalar ``events/<key>``: γ, k, the step count, the
    clip's seconds as they are; true/false as 1/0; ``run.speed`` 1 for realtime, 0 for fast;
    ``teacher.switch`` the new k; ``checkpoint.now`` 1."""
    if isinstance(value, dict):
        return float(value.get("value", 1.0))
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)):
        return float(value)
    if key == "run.speed":
        return float(value == "realtime")
    return 1.0


class Steering:
    """What the events set, applied by the loop at each control-step boundary.

    Holds the state the events change that the agent does not hold itself (γ as logged, the
    teacher on or off, pause, the steps left to advance while paused, the speed) and writes each
    applied event to ``events.jsonl``, the controls' log and TensorBoard.

    Args:
        controls: The run's controls (what users submit).
        agent: The agent (a ``GuidedAgent``: ``set_gamma``, ``set_teacher_enabled``).
        teacher: Its teacher or None (``set_k``, ``switch``, ``k_at``).
        gammas: γ per robot at the start (the configured ones).
        path: The run's ``events.jsonl``.
        recorders: One TensorBoard recorder per robot (``Recorder._writer``), or empty.
        scheduled: Events to apply at their steps (a replay's, a resumed run's own after its
            checkpoint), as :func:`schedule` gives them, in order.
        keep: Events of ``path`` already applied before the start (a resume: they stay in the
            file; the rest of it is rewritten as the run goes on).
    """

    def __init__(self, controls: RunControls, agent: Any, teacher: Any, gammas: Sequence[float],
                 path: Path, recorders: Sequence[Any] = (),
                 scheduled: Sequence[dict[str, Any]] = (), keep: Sequence[dict[str, Any]] = ()) -> None:
        self.controls = controls
        self.agent = agent
        self.teacher = teacher
        self.gammas = np.asarray(list(gammas), dtype=np.float64)
        self.recorders = list(recorders)
        self.scheduled = list(scheduled)
        self._next = 0
        self.teacher_enabled = bool(getattr(agent, "teacher_enabled", True))
        self.paused = False
        self.steps_left = 0
        self.speed = "fast"
        self.requests: list[tuple[str, Any]] = []
        """The applied ``checkpoint.now`` / ``clip.now`` events the loop (or a callback) acts on."""
        self._anchor: tuple[float, int] | None = None  # (wall, step) of realtime's start
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w") as f:  # a resume keeps the events before its checkpoint
            for e in keep:
                f.write(json.dumps(e, separators=(", ", ": ")) + "\n")
        self._file = open(path, "a")  # noqa: SIM115 - kept open for the run, closed by close()
        controls.restore_log(keep)

    @property
    def count(self) -> int:
        """Events applied so far (with a resume's earlier ones): the checkpoint stores it."""
        return len(self.controls)

    def k(self, step: int) -> int | None:
        """The teacher's k at ``step`` (None without a k)."""
        return None if self.teacher is None else self.teacher.k_at(step)

    def rederive(self, events: Sequence[dict[str, Any]]) -> None:
        """After a restore: the state the events before the checkpoint set and the agent's state
        does not hold (k's changes, the teacher on or off, γ as logged; γ itself is the agent's)."""
        for e in events:
            if e["key"] in STATE_KEYS:
                self._apply(int(e["step"]), e["key"], e["value"], agent_gamma=False)

    def boundary(self, step: int, wall: float) -> None:
        """Apply the events due at ``step``: the scheduled ones, then the submitted ones."""
        while self._next < len(self.scheduled) and self.scheduled[self._next]["step"] <= step:
            e = self.scheduled[self._next]
            self._next += 1
            if e["step"] < step:  # cannot happen: the schedule starts at the run's step
                raise ReplayError(f"gso-run: the event {e} is due before step {step}")
            self._record(step, e["key"], e["value"], wall, effective=e["effective"])
        if self.controls.pending():
            for key, value in self.controls.take():
                self._record(step, key, value, wall, effective=True)

    def _record(self, step: int, key: str, value: Any, wall: float, effective: bool) -> None:
        logged = self._apply(step, key, value) if effective else value
        event = {"step": step, "key": key, "value": logged, "wall": round(wall, 6)}
        append_line(self._file, event)
        self.controls.applied(event)
        self.tensorboard(event)

    def tensorboard(self, event: dict[str, Any]) -> None:
        """An applied event as the scalar ``events/<key>`` at its step (a per-robot γ in that
        robot's log only). A resume calls it again for the events its TensorBoard purge drops
        (after the last dump before the checkpoint)."""
        key, value, step = event["key"], event["value"], int(event["step"])
        tb = _tb_value(key, value if key != "teacher.switch" else self.k(step))
        robot = value.get("robot") if isinstance(value, dict) else None
        for b, rec in enumerate(self.recorders):
            if robot is None or robot == b:
                rec._writer.add_scalar(f"events/{key}", tb, global_step=step)

    def _apply(self, step: int, key: str, value: Any, agent_gamma: bool = True) -> Any:
        """One event's change; returns its value as recorded."""
        if key == "guidance.gamma":
            robot, g = (value["robot"], value["value"]) if isinstance(value, dict) else (None, value)
            if agent_gamma:
                self.agent.set_gamma(g, robot)
            if robot is None:
                self.gammas[:] = g
            else:
                self.gammas[robot] = g
        elif key == "teacher.k":
            self.teacher.set_k(value, step)
        elif key == "teacher.switch":
            self.teacher.switch(step)
        elif key == "teacher.enabled":
            self.agent.set_teacher_enabled(value)
            self.teacher_enabled = bool(value)
        elif key == "run.pause":
            self.paused, self.steps_left, self._anchor = bool(value), 0, None
        elif key == "run.step":
            self.steps_left += int(value)
        elif key == "run.speed":
            self.speed, self._anchor = str(value), None
        else:  # checkpoint.now, clip.now
            self.requests.append((key, value))
        return value

    def hold(self, step: int, wall: Any, stopped: Any) -> None:
        """Before control step ``step``: wait while paused (polling the controls every 50 ms,
        applying what comes, serving ``run.step``), and at realtime speed sleep until the wall
        clock reaches the simulated time. ``wall()``: seconds since the start; ``stopped()``:
        a stop was asked for (SIGINT/SIGTERM), stop waiting."""
        if self.paused:
            while self.paused and self.steps_left == 0 and not stopped():
                self.controls.wait(0.05)
                self.boundary(step, wall())
            if self.paused and self.steps_left > 0:
                self.steps_left -= 1
            self._anchor = None
        if self.speed == "realtime" and not stopped():
            now = wall()
            if self._anchor is None:
                self._anchor = (now, step)
            ahead = self._anchor[0] + (step - self._anchor[1]) * self.dt - now
            if ahead > 1e-3:
                time.sleep(ahead)

    dt: float = 0.01
    """The control period, s (set by the loop)."""

    def close(self) -> None:
        self._file.close()


#: Config keys a replay may change: how the run is watched and how long it goes, not what it does.
REPLAY_FREE = {"resume", "progress", "hydra", "live", "replay", "duration", "figure_every",
               "checkpoint_every", "experiment_name"}


def replay_events(run_dir: Path, config: dict[str, Any]) -> list[dict[str, Any]]:
    """``replay=RUN_DIR``: the state-changing events of that run, to apply at their steps.

    Raises:
        ReplayError: One line: the directory or its ``events.jsonl`` is missing, or the run was
            made with a config that differs in a key that changes the trajectory (its
            checkpoint's config against ``config``; :data:`REPLAY_FREE` may differ).
    """
    from .checkpoint import CHECKPOINT, PREVIOUS, config_differences, load_newest

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReplayError(f"gso-run: replay={run_dir}: no such directory (give the run dir that "
                          f"holds {EVENTS_FILE})")
    path = run_dir / EVENTS_FILE
    if not path.is_file():
        raise ReplayError(f"gso-run: replay={run_dir}: it holds no {EVENTS_FILE} (a run of this "
                          "gso-run writes one in its run dir, beside checkpoint.pt)")
    if not any((run_dir / f).is_file() for f in (CHECKPOINT, PREVIOUS)):
        raise ReplayError(f"gso-run: replay={run_dir}: it holds no {CHECKPOINT} (its config is "
                          "read from there)")
    old = load_newest(run_dir).get("config") or {}
    diff = [d for d in config_differences(old, config) if d.split(".")[0].split(":")[0] not in REPLAY_FREE]
    if diff:
        raise ReplayError(f"gso-run: replay={run_dir}: that run had another config "
                          f"({'; '.join(diff[:5])}); give its overrides (only "
                          f"{', '.join(sorted(REPLAY_FREE - {'hydra'}))} may differ)")
    return schedule(read_events(path), state_only=True)
