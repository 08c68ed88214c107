"""Full-rate series on disk: memory flat in the run's length.

A :class:`Column` is the rows ``[T, ...]`` of one series in a file of the run's checkpoint
directory, mapped into memory (``mmap``) and grown in chunks as the run goes: the loop writes
``column.a[t] = value`` and reads slices of ``column.a`` as of a numpy array, the operating
system writes the pages to the file, and :meth:`Column.release` drops the pages the loop no
longer needs from the process's memory (they stay in the file and come back on a read). So the
resident memory of a run does not grow with its duration; the disk holds the series, and
``timeseries.npz`` is written from the files at the end.
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

import numpy as np

from .checkpoint import ResumeError

__all__ = ["Column", "SERIES_DIR", "CHUNK_ROWS"]

#: The columns' folder inside the checkpoint directory (removed when the run completes).
SERIES_DIR = "series"

#: Rows mapped at first; the mapping doubles when the run passes its end.
CHUNK_ROWS = 1 << 16

_PAGE = mmap.PAGESIZE


class Column:
    """Rows of shape ``row`` and ``dtype`` in ``path``, for at most ``rows`` rows in all.

    Args:
        path: The file (created, or reopened with ``keep`` rows kept).
        rows: The most rows the run can write (the mapping never grows past it).
        row: The shape of one row.
        dtype: The element type.
        keep: Rows of an existing file to keep (resume); 0: a new, empty file.

    Attributes:
        a: The mapped rows ``[capacity, *row]`` (a plain ndarray over the mapping).
    """

    def __init__(self, path: Path, rows: int, row: tuple[int, ...], dtype: np.dtype | type,
                 keep: int = 0) -> None:
        self.path = Path(path)
        self.rows = max(1, int(rows))
        self.row = tuple(row)
        self.dtype = np.dtype(dtype)
        self.row_bytes = int(np.prod(self.row, dtype=np.int64)) * self.dtype.itemsize
        self._mm: mmap.mmap | None = None
        if keep == 0:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "wb"):
                pass
        elif not self.path.is_file() or self.path.stat().st_size < keep * self.row_bytes:
            have = self.path.stat().st_size // max(self.row_bytes, 1) if self.path.is_file() else 0
            raise ResumeError(f"gso-run: cannot resume: {self.path} holds {have} rows of the series, "
                              f"the checkpoint needs {keep}")
        self.capacity = 0
        self.a = np.zeros((0, *self.row), dtype=self.dtype)
        self.grow(max(keep, 1))

    def grow(self, need: int) -> None:
        """Map at least ``need`` rows (doubling, from :data:`CHUNK_ROWS`, up to ``rows``)."""
        if need <= self.capacity:
            return
        cap = max(self.capacity, min(CHUNK_ROWS, self.rows))
        while cap < need:
            cap *= 2
        cap = min(max(cap, need), self.rows)
        nbytes = max(cap * self.row_bytes, 1)
        with open(self.path, "r+b") as f:
            if os.fstat(f.fileno()).st_size < nbytes:
                os.ftruncate(f.fileno(), nbytes)  # sparse: disk is used as rows are written
            mm = mmap.mmap(f.fileno(), nbytes)
        self.a = np.frombuffer(mm, dtype=self.dtype, count=cap * int(np.prod(self.row, dtype=np.int64))
                               ).reshape(cap, *self.row)
        self._mm = mm  # the previous mapping goes with the last view of it
        self.capacity = cap

    def flush(self) -> None:
        """Write the mapped pages to the file now (``msync``)."""
        if self._mm is not None:
            self._mm.flush()

    def release(self, upto: int) -> None:
        """Drop the pages of rows ``[0, upto)`` from this process's memory (they stay in the
        file; a later read maps them in again)."""
        if self._mm is None or upto <= 0:
            return
        end = (min(upto, self.capacity) * self.row_bytes) // _PAGE * _PAGE
        if end > 0:
            self._mm.madvise(mmap.MADV_DONTNEED, 0, end)

    def remove(self) -> None:
        """Delete the file (the mapping stays valid for views still held)."""
        self.path.unlink(missing_ok=True)
