"""The runs of the plan on N workers: longest first, one progress bar, resumable.

:func:`schedule` starts the tasks in order of their predicted cost, longest first (longest
processing time first: the long runs of the big rings do not end up alone at the end), keeps
``jobs`` of them running while any is left, and returns each one's exit status and wall time. It
knows processes only through :class:`Handle` (``poll``, ``interrupt``, ``wait``), so a test drives
it with fake runs and a fake clock.

:class:`GsoRun` starts a task as a ``gso-run`` process (``python -m sims.runner``) with
``hydra.run.dir=<out>/<figure>/<task>`` and ``resume=true``: a finished run is skipped by
gso-run itself, an interrupted one continues from its checkpoint (bit for bit,
docs/reliability.md), a missing one starts. Its output goes to ``<out>/<figure>/logs/<task>.log``.
The process gets SIGINT when this one dies (Linux ``PR_SET_PDEATHSIG``), so even a ``kill -9`` of
``gso-reproduce`` leaves checkpointed runs behind, not orphans. :func:`run_state` tells a finished
run (kept), an unfinished one with a checkpoint (resumed) and a new one apart.

:class:`Progress` is the one bar (tqdm): runs done / total, robot-hours done / total, and the time
left from the predicted costs (a running task counts as done in proportion to its elapsed time,
up to 95 % of its prediction).
"""

from __future__ import annotations

import heapq
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

from .plan import Task, task_dir

__all__ = ["Handle", "Result", "schedule", "GsoRun", "Progress", "run_state", "makespan",
           "gso_run_command"]


class Handle(Protocol):
    """A started run."""

    def poll(self) -> int | None:
        """The exit status, or None while it runs."""
        ...

    def interrupt(self) -> None:
        """Ask it to stop cleanly (SIGINT: gso-run checkpoints and writes what it has)."""
        ...

    def wait(self) -> int:
        """Wait for the end; the exit status."""
        ...


@dataclass(frozen=True)
class Result:
    """How one task ended."""

    task: Task
    returncode: int
    wall: float                    #: seconds from its start to its end (this clock)
    cpu: float | None = None       #: CPU seconds the process used (user + system), if known
    #: (Unix time, CPU seconds so far) of the process, sampled while it ran (Linux), if known
    samples: tuple[tuple[float, float], ...] = ()


def makespan(costs: Sequence[float], jobs: int) -> float:
    """The wall time of ``costs`` (seconds of one worker each) on ``jobs`` workers, each next
    task (longest first) on the first free worker: what :func:`schedule` does."""
    free = [0.0] * max(1, jobs)
    for c in sorted(costs, reverse=True):
        t = heapq.heappop(free)
        heapq.heappush(free, t + c)
    return max(free) if costs else 0.0


def schedule(tasks: Sequence[Task], jobs: int, start: Callable[[Task], Handle],
             cost: Callable[[Task], float], *, clock: Callable[[], float] = time.monotonic,
             sleep: Callable[[float], None] = time.sleep, poll_s: float = 0.5,
             progress: Progress | None = None) -> list[Result]:
    """Run ``tasks`` on ``jobs`` workers, longest predicted ``cost`` first.

    On KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the command line) every running
    task is interrupted and waited for, then the KeyboardInterrupt goes on: the runs are left
    checkpointed, and the same command continues them.

    Returns:
        One :class:`Result` per task, in the order they ended.
    """
    queue = sorted(tasks, key=cost, reverse=True)
    running: dict[int, tuple[Task, Handle, float]] = {}
    results: list[Result] = []
    nxt = 0
    try:
        while nxt < len(queue) or running:
            while nxt < len(queue) and len(running) < max(1, jobs):
                task = queue[nxt]
                running[nxt] = (task, start(task), clock())
                if progress is not None:
                    progress.started(task)
                nxt += 1
            for i, (task, handle, t0) in list(running.items()):
                rc = handle.poll()
                if rc is not None:
                    del running[i]
                    res = Result(task, rc, clock() - t0, getattr(handle, "cpu_seconds", None),
                                 tuple(getattr(handle, "cpu_samples", ())))
                    results.append(res)
                    if progress is not None:
                        progress.finished(res)
            if progress is not None:
                progress.tick([(t, clock() - t0) for t, _, t0 in running.values()])
            if running and (nxt >= len(queue) or len(running) >= max(1, jobs)):
                sleep(poll_s)
    except KeyboardInterrupt:
        for _, handle, _ in running.values():
            handle.interrupt()
        for _, handle, _ in running.values():
            handle.wait()
        raise
    return results


def run_state(run_dir: Path, robots: int = 1) -> str:
    """``"done"`` (gso-run's finished status and a metrics.json for each of the ``robots``:
    kept), ``"partial"`` (a checkpoint: resumed) or ``"new"``."""
    from sims.runner import checkpoint as _ck

    run_dir = Path(run_dir)
    each = [run_dir] if robots == 1 else [run_dir / f"b{b}" for b in range(robots)]
    if _ck.finished_status(run_dir) is not None and all((d / "metrics.json").is_file() for d in each):
        return "done"
    if run_dir.is_dir() and _ck.checkpoint_files(run_dir):
        return "partial"
    return "new"


def gso_run_command(task: Task, run_dir: Path, resume: bool = True) -> list[str]:
    """The ``gso-run`` command line of ``task`` in ``run_dir``."""
    if "'" in str(run_dir):
        raise ValueError(f"gso-reproduce: the output path {run_dir} holds a quote ('); choose "
                         "another --out")
    # quoted: the task names hold "=" and "," (Hydra's override grammar)
    cmd = [sys.executable, "-m", "sims.runner", *task.overrides, f"hydra.run.dir='{run_dir}'"]
    return cmd + (["resume=true"] if resume else [])


def _die_with_parent() -> None:  # pragma: no cover (runs in the child)
    """SIGINT to this child when gso-reproduce dies (Linux); elsewhere nothing."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGINT)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class _Process:
    def __init__(self, cmd: list[str], log: Path) -> None:
        log.parent.mkdir(parents=True, exist_ok=True)
        self._log: IO[bytes] = open(log, "ab")
        self.cpu_samples: list[tuple[float, float]] = []
        self._p = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True,
                                   preexec_fn=_die_with_parent if sys.platform == "linux" else None)

    #: CPU seconds (user + system) of the ended process, from its rusage (None before)
    cpu_seconds: float | None = None

    def _sample(self) -> None:
        """Append (Unix time, CPU seconds so far) of the running process (Linux's /proc)."""
        try:
            fields = Path(f"/proc/{self._p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
        except (OSError, ValueError, IndexError):
            return
        self.cpu_samples.append((time.time(), cpu))

    def poll(self) -> int | None:
        if self._p.returncode is None:
            self._sample()
        if self._p.returncode is None and hasattr(os, "wait4"):
            try:
                pid, status, ru = os.wait4(self._p.pid, os.WNOHANG)
            except ChildProcessError:
                pid = 0
            if pid:
                self._p.returncode = os.waitstatus_to_exitcode(status)
                self.cpu_seconds = ru.ru_utime + ru.ru_stime
        rc = self._p.poll()
        if rc is not None:
            self._log.close()
        return rc

    def interrupt(self) -> None:
        if self._p.poll() is None:
            self._p.send_signal(signal.SIGINT)

    def wait(self) -> int:
        rc = self._p.wait()
        self._log.close()
        return rc


class GsoRun:
    """Starts a task as a ``gso-run`` process in ``<out>/<figure>/<task>`` (module doc)."""

    def __init__(self, out: Path, resume: bool = True) -> None:
        self.out = Path(out)
        self.resume = resume

    def log_file(self, task: Task) -> Path:
        return self.out / task.figure / "logs" / f"{task.name}.log"

    def __call__(self, task: Task) -> Handle:
        return _Process(gso_run_command(task, task_dir(self.out, task), self.resume),
                        self.log_file(task))


def _hours(s: float) -> str:
    return f"{s / 3600:.1f}"


class Progress:
    """The one progress bar of a reproduction (module doc).

    Args:
        tasks: Every task of the plan, finished ones included.
        done: The tasks already finished before this invocation.
        cost: The predicted cost of a task (seconds of one worker).
        file: Where the bar goes (default stderr); off (lines per finished run instead) when it
            is not a terminal, or with ``bar=False``.
    """

    def __init__(self, tasks: Sequence[Task], done: Sequence[Task], cost: Callable[[Task], float],
                 file: Any = None, bar: bool | None = None) -> None:
        self.cost = cost
        self.total_runs = sum(t.robots for t in tasks)
        self.total_rs = sum(t.robot_seconds for t in tasks)
        self.runs = sum(t.robots for t in done)
        self.rs = sum(t.robot_seconds for t in done)
        self.failed: list[Result] = []
        self._todo = sum(cost(t) for t in tasks if t not in set(done))
        self._finished_cost = 0.0
        self._file = file if file is not None else sys.stderr
        use_bar = bar if bar is not None else bool(getattr(self._file, "isatty", lambda: False)())
        self._bar: Any = None
        if use_bar:
            from tqdm import tqdm

            self._bar = tqdm(total=round(self._todo, 1), file=self._file, unit="s",
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed} < {remaining}",
                             mininterval=1.0)
            self._bar.set_description_str(self._desc())

    def _desc(self) -> str:
        return (f"runs {self.runs}/{self.total_runs}, robot-h {_hours(self.rs)}/"
                f"{_hours(self.total_rs)}")

    def started(self, task: Task) -> None:
        pass

    def finished(self, res: Result) -> None:
        self.runs += res.task.robots
        self.rs += res.task.robot_seconds
        self._finished_cost += self.cost(res.task)
        if res.returncode != 0:
            self.failed.append(res)
        line = (f"gso-reproduce: {res.task.figure}/{res.task.name} "
                f"{'finished' if res.returncode == 0 else f'FAILED (exit {res.returncode})'} "
                f"after {res.wall:.0f} s; {self._desc()}")
        if self._bar is not None:
            self._bar.write(line, file=self._file)
        else:
            print(line, file=self._file, flush=True)

    def tick(self, running: Sequence[tuple[Task, float]]) -> None:
        if self._bar is None:
            return
        partial = sum(min(elapsed, 0.95 * self.cost(t)) for t, elapsed in running)
        self._bar.n = round(min(self._todo, self._finished_cost + partial), 1)
        self._bar.set_description_str(self._desc(), refresh=False)
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
