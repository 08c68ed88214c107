"""Silence what third-party C code prints on the process's stdout/stderr.

PyBullet prints its build banner when the module is imported and ``argv[0]=`` when a client
connects, from C (``printf``), past Python's ``sys.stdout``: only redirecting the file
descriptors silences them.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
from collections.abc import Iterator
from types import ModuleType

__all__ = ["quiet_fds", "import_quietly"]


@contextlib.contextmanager
def quiet_fds(*fds: int) -> Iterator[None]:
    """Point the file descriptors ``fds`` (default: 1, stdout) at ``/dev/null`` inside the block.

    Python's own streams are flushed first, so nothing written before the block is lost.
    """
    fds = fds or (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(null, fd)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, s in zip(fds, saved, strict=True):
            os.dup2(s, fd)
            os.close(s)
        os.close(null)


def import_quietly(name: str) -> ModuleType | None:
    """Import module ``name`` with stdout and stderr silenced (``None`` if it is not installed).

    The module is cached in ``sys.modules``, so later imports of it print nothing either.
    """
    if name in sys.modules:
        return sys.modules[name]
    try:
        with quiet_fds(1, 2):
            return importlib.import_module(name)
    except ImportError:
        return None
