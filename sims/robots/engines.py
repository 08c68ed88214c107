"""Engine selection: one call that builds a robot in PyBullet (default) or in MuJoCo.

The Hydra robot configs target :func:`armband` and :func:`twowheeled` with an ``engine`` key, so
``gso-run robot=armband robot.engine=mujoco`` builds the same robot description in MuJoCo with the
rest of the config unchanged (``pip install gso-torch[mujoco]``; docs/mujoco.md).
"""

from __future__ import annotations

from typing import Any

__all__ = ["ENGINES", "make_robot", "armband", "twowheeled"]

#: Known physics engines.
ENGINES = ("pybullet", "mujoco")


def make_robot(kind: str, engine: str = "pybullet", **kwargs: Any) -> Any:
    """Build robot ``kind`` (``"armband"`` or ``"twowheeled"``) in ``engine``.

    Args:
        kind: ``"armband"`` or ``"twowheeled"``.
        engine: ``"pybullet"`` or ``"mujoco"``.
        **kwargs: The robot's constructor arguments (the same for both engines; MuJoCo also
            takes ``integrator``).

    Raises:
        ValueError: For an unknown ``kind`` or ``engine``.
    """
    if kind not in ("armband", "twowheeled"):
        raise ValueError(f"kind must be 'armband' or 'twowheeled', got {kind!r}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "mujoco":
        from .mujoco.armband import MujocoArmband
        from .mujoco.twowheeled import MujocoTwoWheeled

        return (MujocoArmband if kind == "armband" else MujocoTwoWheeled)(**kwargs)
    from .armband import Armband
    from .twowheeled import TwoWheeled

    return (Armband if kind == "armband" else TwoWheeled)(**kwargs)


def armband(engine: str = "pybullet", **kwargs: Any) -> Any:
    """ARMBAND in ``engine`` (arguments of :class:`sims.robots.Armband`)."""
    return make_robot("armband", engine, **kwargs)


def twowheeled(engine: str = "pybullet", **kwargs: Any) -> Any:
    """TWOWHEELED in ``engine`` (arguments of :class:`sims.robots.TwoWheeled`)."""
    return make_robot("twowheeled", engine, **kwargs)
