"""Physics engines under the robots: the :class:`EngineBackend` interface and the engine registry.

A backend holds only what the engine does: build the world from a robot's description, apply
targets, advance physics steps, read raw body poses, velocities and joint states, save/restore,
render, close. Everything that is the robot (argument checks, sensor and target maps, wiring,
frames, state) lives in :mod:`sims.robots.armband` and :mod:`sims.robots.twowheeled`. Adding an
engine is one module here plus a line in :data:`ENGINES` (docs/robots.md, "Engines").
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..description import ArmbandDescription, TwoWheeledDescription

__all__ = [
    "ENGINES",
    "MODEL_ENGINES",
    "EngineBackend",
    "World",
    "Links",
    "Description",
    "backend_class",
    "check_engine",
]

#: Known physics engines and the module of each backend (imported only when used).
ENGINES: dict[str, str] = {
    "pybullet": "sims.robots.engines.pybullet",
    "mujoco": "sims.robots.engines.mujoco",
}

#: The paper robots' descriptions (a model-file robot's :class:`~sims.robots.modelfile.ModelDescription`
#: travels in the same :class:`World` and gets its own backend: :func:`backend_class`).
Description = ArmbandDescription | TwoWheeledDescription

#: The backend module of each engine for a robot read from a model file (sims.robots.modelfile).
MODEL_ENGINES: dict[str, str] = {
    "pybullet": "sims.robots.engines.pybullet_model",
    "mujoco": "sims.robots.engines.mujoco_model",
}


@dataclass(frozen=True)
class World:
    """What a backend builds: B robots of ``description``, robot b's frame at world
    ``origins[b]`` (its arena copy, if any, centred there), never colliding with each other.

    Attributes:
        description: The robot (geometry, actuators, physics numbers).
        origins: World position [B, 3] of each robot's frame.
        arena: The arena (:class:`~sims.robots.arena.ArenaSpec`) around each robot, or None.
        gui: Open the engine's interactive viewer where it has one (and a display exists).
        integrator: The engine's own integrator option (None: the engine's default; an engine
            without a choice rejects any other value).
        threads: Threads stepping the B robots where the engine can step them apart (MuJoCo;
            None: one per core of the machine, at most B; 1: the calling thread); an engine with
            one world steps it in the calling thread whatever the value.
    """

    description: Description
    origins: np.ndarray
    arena: Any = None
    gui: bool = False
    integrator: str | None = None
    threads: int | None = None


@dataclass(frozen=True)
class Links:
    """Raw world-frame readings of the links of B robots (L links each, in the robot's order).

    ARMBAND: the m plates (plate 0 first). TWOWHEELED: body, left wheel, right wheel.

    Attributes:
        pos: Centre of mass of each link, m, [B, L, 3].
        quat: Orientation (x, y, z, w) of each link, [B, L, 4].
        lin: Linear velocity of each link's centre of mass, m/s, [B, L, 3].
        ang: Angular velocity of each link, rad/s, [B, L, 3].
    """

    pos: np.ndarray
    quat: np.ndarray
    lin: np.ndarray
    ang: np.ndarray


class EngineBackend(Protocol):
    """What a robot needs from a physics engine; constructed as ``Backend(world)`` (:class:`World`)."""

    #: How the last frame was drawn (``"pybullet"``, ``"mujoco"``, ``"raster"``) or ``None``.
    render_backend: str | None

    def build(self) -> None:
        """(Re)build the world in its initial configuration (every robot at rest at its origin)."""

    def step(self, targets: np.ndarray | None, n: int) -> None:
        """Apply actuator ``targets`` [B, J] (servo angles, rad, or wheel speeds, rad/s) and
        advance ``n`` physics steps (``None``: keep the last targets, or none in force)."""

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] (N·m) on the links, in the order of
        :meth:`links`, through every physics step until the next call (``None``: none)."""

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """Angles (rad) and velocities (rad/s) of the actuated joints, [B, J] each."""

    def links(self) -> Links:
        """Poses and velocities of all links (world frame)."""

    def link_velocities(self) -> np.ndarray:
        """Linear velocities [B, L, 3] of the links' centres of mass (a cheaper :meth:`links`)."""

    def scale_velocities(self, b: int, factor: float) -> None:
        """Multiply all generalised velocities of robot ``b`` by ``factor``."""

    def save(self) -> Any:
        """A snapshot of the physics state (within this process)."""

    def restore(self, snapshot: Any) -> None:
        """Return to a snapshot of :meth:`save`."""

    def render(
        self, target: np.ndarray, distance: float, width: int, height: int, yaw: float, pitch: float
    ) -> np.ndarray | None:
        """An RGB frame [H, W, 3] uint8 looking at world ``target`` from ``distance`` (yaw about
        +z from the +y view, pitch, degrees), or ``None`` where the engine cannot draw."""

    def look_at(self, target: np.ndarray) -> None:
        """Point an interactive viewer (if any) at world ``target``."""

    def close(self) -> None:
        """Release the engine's resources (idempotent)."""


def check_engine(engine: Any) -> str:
    """Return ``engine`` or raise ValueError naming the known engines."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ValueError(f"engine must be one of {tuple(ENGINES)}, got {engine!r}")
    return engine


def backend_class(engine: str, description: Any = None) -> Any:
    """The backend class of ``engine`` for ``description`` (imports that engine's module only
    now): a :class:`~sims.robots.modelfile.ModelDescription` gets the model-file backend
    (:data:`MODEL_ENGINES`), every other robot its engine's own (:data:`ENGINES`).

    Raises:
        ValueError: For an unknown ``engine``.
    """
    # the description says which (sims.robots.modelfile imports the engines, not the reverse)
    modules = MODEL_ENGINES if getattr(description, "backend_kind", None) == "model" else ENGINES
    return importlib.import_module(modules[check_engine(engine)]).Backend


