"""Lazy access to the optional ``mujoco`` package (``pip install gso-torch[mujoco]``)."""

from __future__ import annotations

import os
from types import ModuleType

__all__ = ["require_mujoco", "INSTALL_HINT"]

INSTALL_HINT = "the MuJoCo robots need the optional extra: pip install gso-torch[mujoco]"


def require_mujoco() -> ModuleType:
    """Import and return ``mujoco``, or raise ImportError with the install hint.

    Sets ``MUJOCO_GL=egl`` as a default (an existing value wins) before the first import, so the
    offscreen renderer works headless where EGL exists.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(INSTALL_HINT) from exc
    return mujoco
