"""Checkpoints and resume of a run: the motor log, atomic checkpoint files, output-dir checks.

Physics restore is *rebuild and replay* (docs/reliability.md): PyBullet is deterministic only
when the world is rebuilt and the same commands are replayed, so every motor command y sent to
the robot is kept, float64, in an append-only file ``motors.f64`` in the run dir (rows of
``[B, m]``). A checkpoint is written after those rows are flushed and fsynced; it holds the
agent's state_dict, the series up to its step and the sensor vector x at that step. Resuming
rebuilds the robot with ``reset(seed)``, replays the recorded rows without the agent (the
robot's noise generators are seeded by reset, so they draw the same noise), checks that the
replayed x equals the stored x bit for bit and only then loads the agent.
"""

from __future__ import annotations

import json
import os
import random
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .config import ConfigError

__all__ = [
    "MOTORS",
    "CHECKPOINT",
    "LAST_GOOD",
    "ResumeError",
    "MotorLog",
    "write_checkpoint",
    "load_checkpoint",
    "rng_state",
    "set_rng_state",
    "check_output_dir",
    "finished_status",
    "config_differences",
]

MOTORS = "motors.f64"
CHECKPOINT = "checkpoint.pt"
LAST_GOOD = "checkpoint_last_good.pt"


class ResumeError(ConfigError):
    """A run cannot be resumed (missing or inconsistent files); Hydra prints only the message."""


class MotorLog:
    """The append-only file of the motor commands sent to the robot, float64 rows ``[B, m]``.

    Rows are buffered in a preallocated array (one store per step, ``log[i] = y``) and written
    with :meth:`flush` (at each dump); :meth:`sync` also fsyncs (before each checkpoint).

    Args:
        path: The file (``RUN_DIR/motors.f64``).
        batch_size, n_motors: Shape of a row.
        capacity: Rows buffered between two flushes (the loop flushes every ``log_every`` steps).
        start: Steps already in the file (resume); the file is cut to that length. 0 = new file.
    """

    def __init__(self, path: Path, batch_size: int, n_motors: int, capacity: int, start: int = 0) -> None:
        self.path = Path(path)
        self.row_bytes = batch_size * n_motors * 8
        self.buf = np.zeros((capacity, batch_size, n_motors), dtype=np.float64)
        self.start = start  # step of buf[0]
        if start == 0:
            self._f = open(self.path, "wb")  # noqa: SIM115 - kept open for the run
        else:
            size = self.path.stat().st_size if self.path.exists() else 0
            if size < start * self.row_bytes:
                raise ResumeError(
                    f"gso-run: cannot resume: {self.path} holds {size // self.row_bytes} motor rows, "
                    f"the checkpoint needs {start}"
                )
            os.truncate(self.path, start * self.row_bytes)
            self._f = open(self.path, "ab")  # noqa: SIM115

    def flush(self, steps: int) -> None:
        """Write the buffered rows of steps ``[start, steps)`` to the file (no fsync)."""
        n = steps - self.start
        if n > 0:
            self._f.write(self.buf[:n].tobytes())
            self.start = steps

    def sync(self, steps: int) -> None:
        """:meth:`flush`, then flush Python's buffer and fsync the file."""
        self.flush(steps)
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    @staticmethod
    def read(path: Path, steps: int, batch_size: int, n_motors: int) -> np.ndarray:
        """The first ``steps`` rows of a motor file, ``[steps, B, m]``."""
        need = steps * batch_size * n_motors
        a = np.fromfile(path, dtype=np.float64, count=need) if steps else np.zeros(0)
        if a.size != need:
            raise ResumeError(
                f"gso-run: cannot resume: {path} holds {a.size // max(1, batch_size * n_motors)} "
                f"motor rows, the checkpoint needs {steps}"
            )
        return a.reshape(steps, batch_size, n_motors)


def write_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """``torch.save`` to ``path.tmp``, fsync, then ``os.replace`` onto ``path`` (atomic)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(payload, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load a checkpoint written by :func:`write_checkpoint` (a clear error if unreadable)."""
    try:
        return torch.load(path, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure is the same to the user
        raise ResumeError(f"gso-run: cannot resume: {path} is unreadable ({type(e).__name__}: {e})") from None


def rng_state() -> dict[str, Any]:
    """The process-global RNG states (torch, numpy, random)."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "random": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["random"])


def check_output_dir(run_dir: Path, min_free_mb: float) -> None:
    """Fail early, with one message, if ``run_dir`` is not writable or its disk is nearly full.

    Raises:
        ConfigError: Naming the directory and what is wrong.
    """
    run_dir = Path(run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        probe = run_dir / ".gso_write_probe"
        with open(probe, "wb") as f:
            f.write(b"0" * 4096)
            f.flush()
            os.fsync(f.fileno())
        probe.unlink()
    except OSError as e:
        raise ConfigError(
            f"gso-run: the output directory {run_dir} is not writable ({e.strerror or e}); "
            "choose another with hydra.run.dir=DIR (or hydra.sweep.dir=DIR for -m)"
        ) from None
    free_mb = shutil.disk_usage(run_dir).free / 1e6
    if free_mb < min_free_mb:
        raise ConfigError(
            f"gso-run: only {free_mb:.0f} MB free on the disk of {run_dir}, a run needs at least "
            f"{min_free_mb:g} MB (faults.min_free_mb); free space or choose another hydra.run.dir"
        )


def _metrics_file(run_dir: Path) -> Path | None:
    for p in (run_dir / "metrics.json", run_dir / "b0" / "metrics.json"):
        if p.is_file():
            return p
    return None


def finished_status(run_dir: Path) -> str | None:
    """The status of a finished run in ``run_dir`` (None: absent, interrupted or unreadable).

    Finished = metrics.json exists and its status is not ``interrupted ...``; for a batched run
    every ``b<i>/metrics.json`` must exist.
    """
    p = _metrics_file(Path(run_dir))
    if p is None:
        return None
    try:
        status = str(json.loads(p.read_text())["status"])
    except (OSError, ValueError, KeyError):
        return None
    if status.startswith("interrupted"):
        return None
    if p.parent.name == "b0":
        if not all((q / "metrics.json").is_file() for q in p.parent.parent.glob("b*")):
            return None
    return status


_IGNORED = {"resume", "progress", "hydra"}


def config_differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two resolved configs (resume/progress ignored)."""
    out = []
    for key in sorted(set(old) | set(new), key=str):
        if not prefix and key in _IGNORED:
            continue
        a, b = old.get(key, "<missing>"), new.get(key, "<missing>")
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} -> {b!r}")
    return out
