"""Checkpoints and resume of a run: the motor log, atomic checkpoint files, output-dir checks.

Physics restore is *rebuild and replay* (docs/reliability.md): PyBullet is deterministic only
when the world is rebuilt and the same commands are replayed, so every motor command y sent to
the robot is kept, float64, in an append-only file ``motors.f64`` in the run dir (rows of
``[B, m]``). A checkpoint is written after those rows are flushed and fsynced; it holds the
agent's state_dict, the series up to its step and the sensor vector x at that step. Resuming
rebuilds the robot with ``reset(seed)``, replays the recorded rows without the agent (the
robot's noise generators are seeded by reset, so they draw the same noise), checks that the
replayed x equals the stored x bit for bit and only then loads the agent.

Two checkpoints are kept: a new one is written beside the newest, which becomes the previous
(``checkpoint.pt``, ``checkpoint.prev.pt``), and resume takes the newest that is readable: it
loads with ``torch.load(weights_only=True)`` (only tensors, numpy arrays and plain Python types:
a foreign pickled object is refused, never built) and its content checksum matches.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import random
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .config import ConfigError

__all__ = [
    "MOTORS",
    "CHECKPOINT",
    "PREVIOUS",
    "LAST_GOOD",
    "ResumeError",
    "MotorLog",
    "write_checkpoint",
    "load_checkpoint",
    "checkpoint_files",
    "load_newest",
    "resume_note",
    "checksum",
    "rng_state",
    "set_rng_state",
    "check_output_dir",
    "finished_status",
    "config_differences",
]

MOTORS = "motors.f64"
CHECKPOINT = "checkpoint.pt"
PREVIOUS = "checkpoint.prev.pt"
LAST_GOOD = "checkpoint_last_good.pt"
UNREADABLE_SUFFIX = ".unreadable"

#: The key of the content checksum inside a checkpoint (:func:`checksum` of everything else).
CHECKSUM_KEY = "sha256"

log = logging.getLogger(__name__)


def _numpy_globals() -> list[Any]:
    """What pickled numpy arrays and dtypes reference (the module path differs in numpy 1 and 2)."""
    reconstruct = np.zeros(1).__reduce__()[0]
    dtypes = (np.float64, np.float32, np.float16, np.int64, np.int32, np.int16, np.int8,
              np.uint64, np.uint32, np.uint16, np.uint8, np.bool_)
    return [reconstruct, np.ndarray, np.dtype, *{type(np.dtype(t)) for t in dtypes}]


#: The only non-torch globals a checkpoint may reference: the run's own types (numpy arrays in
#: ``x``, ``alive``, ``end`` and numpy's RNG state). Anything else is refused on load.
SAFE_GLOBALS: list[Any] = _numpy_globals()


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


def _feed(h: Any, obj: Any) -> None:
    """Feed ``obj`` into the hash ``h`` by content (type, shape and bytes), the same before
    ``torch.save`` and after ``torch.load``."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous().reshape(-1)
        h.update(f"T{t.dtype}{tuple(obj.shape)}".encode())
        h.update(t.view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, np.ndarray):
        h.update(f"N{obj.dtype.str}{obj.shape}".encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}".encode())
        for k, v in obj.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__[0]}{len(obj)}".encode())
        for v in obj:
            _feed(h, v)
    else:
        h.update(f"{type(obj).__name__}:{obj!r};".encode())


def checksum(payload: dict[str, Any]) -> str:
    """SHA-256 of a checkpoint's content (all keys but :data:`CHECKSUM_KEY`).

    ``torch.load`` does not check what it reads: of 302 four-byte overwrites spread over a
    23 kB checkpoint, 129 loaded without an error (in the tensors' bytes and in the pickled
    strings), so a damaged checkpoint would resume a wrong state. The checksum catches them.
    """
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in payload.items() if k != CHECKSUM_KEY})
    return h.hexdigest()


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # a platform without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_checkpoint(path: Path, payload: dict[str, Any], keep_previous: bool = True) -> None:
    """Write ``payload`` (with its :func:`checksum`) to ``path``, keeping the one it replaces.

    ``torch.save`` to ``path.tmp`` and fsync; then the checkpoint at ``path`` (if any) is
    renamed to :data:`PREVIOUS` beside it and the new one renamed onto ``path`` (each rename
    atomic). A kill at any point leaves at least one complete checkpoint: between the two
    renames only the previous one is there (and a complete ``.tmp``, ignored by resume).

    Args:
        path: The checkpoint (``RUN_DIR/checkpoint.pt``).
        payload: The state (tensors, numpy arrays, plain Python types: what :func:`load_checkpoint`
            accepts).
        keep_previous: Rotate the checkpoint at ``path`` to :data:`PREVIOUS` (else overwrite it).
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save({**payload, CHECKSUM_KEY: checksum(payload)}, f)
        f.flush()
        os.fsync(f.fileno())
    if keep_previous and path.exists():
        os.replace(path, path.with_name(PREVIOUS))
    os.replace(tmp, path)
    _fsync_dir(path.parent)


class _Unreadable(Exception):
    """Why one checkpoint file cannot be used (one line)."""


def _refusal(e: pickle.UnpicklingError) -> str:
    """The one line of torch's weights-only refusal that names what was refused."""
    text = str(e)
    m = re.search(r"GLOBAL ([\w.]+)", text)
    if m:
        return (f"it holds a pickled object that is not part of a checkpoint ({m.group(1)}), "
                "refused by torch.load(weights_only=True) and not built")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and "Weights only load failed" not in ln
             and "weights_only" not in ln and "torch.load" not in ln]
    return f"UnpicklingError: {lines[0] if lines else text.splitlines()[0]}"


def _read(path: Path) -> dict[str, Any]:
    """One checkpoint file, loaded weights-only and checked against its checksum."""
    try:
        with torch.serialization.safe_globals(SAFE_GLOBALS):
            ck = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as e:
        raise _Unreadable(_refusal(e)) from None
    except Exception as e:  # noqa: BLE001 - any failure to read is the same to the user
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise _Unreadable(f"{type(e).__name__}: {first}") from None
    if not isinstance(ck, dict):
        raise _Unreadable(f"it holds a {type(ck).__name__}, not a checkpoint's dict")
    want = ck.pop(CHECKSUM_KEY, None)
    if want is None:
        raise _Unreadable("it has no checksum (damaged, or written by an older gso-run)")
    if checksum(ck) != want:
        raise _Unreadable("its content does not match its checksum (damaged)")
    return ck


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Load one checkpoint written by :func:`write_checkpoint` (weights-only, checksum checked).

    Raises:
        ResumeError: One line naming the file and why it cannot be used (unreadable, damaged, or
            holding a foreign pickled object, which is refused without being built).
    """
    try:
        return _read(Path(path))
    except _Unreadable as e:
        raise ResumeError(f"gso-run: cannot resume: {path} is unreadable ({e})") from None


def checkpoint_files(run_dir: Path) -> list[Path]:
    """The checkpoints of ``run_dir`` that exist, newest first (:data:`CHECKPOINT`, :data:`PREVIOUS`)."""
    return [p for p in (Path(run_dir) / CHECKPOINT, Path(run_dir) / PREVIOUS) if p.is_file()]


def load_newest(run_dir: Path) -> dict[str, Any]:
    """The newest readable checkpoint of ``run_dir`` (:func:`load_checkpoint`'s checks).

    If :data:`CHECKPOINT` is unreadable and :data:`PREVIOUS` is not, the previous one is
    returned and the unreadable one is renamed to ``checkpoint.pt.unreadable`` (kept to look
    at), so that the resumed run's next checkpoint keeps the one it resumed from as the previous.
    The series and the motor log need nothing: they are append-only and the loop cuts or
    rewrites them from the checkpoint's step on.

    Returns:
        The payload, with ``file`` (the path it was read from) and ``skipped`` (one line per
        newer checkpoint that could not be used) added.

    Raises:
        ResumeError: No checkpoint is readable (one line naming both files and why).
    """
    run_dir = Path(run_dir)
    skipped: list[str] = []
    for path in (run_dir / CHECKPOINT, run_dir / PREVIOUS):
        if not path.is_file():
            skipped.append(f"{path} is missing")
            continue
        try:
            ck = _read(path)
        except _Unreadable as e:
            skipped.append(f"{path} is unreadable ({e})")
            continue
        if path.name != CHECKPOINT and (run_dir / CHECKPOINT).is_file():
            os.replace(run_dir / CHECKPOINT, run_dir / (CHECKPOINT + UNREADABLE_SUFFIX))
        for why in skipped:
            log.warning("%s; resuming from %s", why, path)
        ck["file"], ck["skipped"] = str(path), skipped
        return ck
    raise ResumeError(f"gso-run: cannot resume: no readable checkpoint: {'; '.join(skipped)}")


def resume_note(ck: dict[str, Any]) -> str:
    """Which checkpoint a resume uses and why, for the run's message (``checkpoint.prev.pt:
    the newest, checkpoint.pt, is unreadable (...)``)."""
    name = Path(ck.get("file", CHECKPOINT)).name
    skipped = [w for w in ck.get("skipped", ()) if not w.endswith("is missing")]
    return f"{name}, the newest readable: {'; '.join(skipped)}" if skipped else name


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
    (``run_dir`` holds ``b<i>/``) that holds for every ``b<i>/metrics.json`` (a run split over
    worker processes, sims.runner.workers, may have one worker's robots finished and another's
    interrupted), and the status returned is robot 0's. A robot's own directory (``b<i>``) is
    that robot alone.
    """
    run_dir = Path(run_dir)
    p = _metrics_file(run_dir)
    if p is None:
        return None
    files = [p] if p.parent == run_dir else \
        [q / "metrics.json" for q in run_dir.glob("b*") if q.name[1:].isdigit()]
    statuses = [_status(f) for f in files]
    if any(st is None or st.startswith("interrupted") for st in statuses):
        return None
    return _status(p)


def _status(metrics: Path) -> str | None:
    """The status in a metrics.json (None: missing or unreadable)."""
    try:
        return str(json.loads(metrics.read_text())["status"])
    except (OSError, ValueError, KeyError):
        return None


#: Keys a resume may change: how the run is watched, not what it does (``live.*``: a run steered
#: from the page resumes without one; its events are in events.jsonl; ``workers``: the split is
#: checked on its own, sims.runner.workers).
_IGNORED = {"resume", "progress", "hydra", "live", "workers"}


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
