"""Arenas: an empty plane, or a walled square with seeded random box obstacles.

The layout is pure data (:func:`obstacle_layout`), computed from the arena's own seed, so every
robot of a batch (and every reset) gets the same arena; each engine backend turns it into static
bodies at each robot's origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_float, check_int

__all__ = ["ARENAS", "ArenaSpec", "Obstacle", "obstacle_layout", "arena_spec", "arena_boxes", "Box"]

#: Known arena kinds.
ARENAS = ("obstacles", "plane")


@dataclass(frozen=True)
class ArenaSpec:
    """An arena.

    Attributes:
        kind: ``"obstacles"`` (walled square with boxes) or ``"plane"`` (empty, unbounded).
        size: Inner side length of the walled square, m.
        n_obstacles: Number of boxes.
        obstacle_seed: Seed of the layout (independent of the robot's reset seed).
        obstacle_size: (min, max) side length of a box, m.
        obstacle_height: m.
        wall_height: m.
        wall_thickness: m.
        min_gap: Smallest free gap between two boxes, or a box and a wall, m.
        clear_radius: Free radius around the start point (the arena centre), m.
        friction: Coulomb friction of walls and boxes (combined with the robot's by product).
    """

    kind: str = "obstacles"
    size: float = 10.0
    n_obstacles: int = 15
    obstacle_seed: int = 0
    obstacle_size: tuple[float, float] = (0.3, 1.0)
    obstacle_height: float = 0.5
    wall_height: float = 0.5
    wall_thickness: float = 0.2
    min_gap: float = 1.0
    clear_radius: float = 1.5
    friction: float = 1.0

    @property
    def bounds(self) -> tuple[float, float, float, float] | None:
        """(xmin, xmax, ymin, ymax) of the free floor around the origin, or None for a plane."""
        if self.kind == "plane":
            return None
        h = self.size / 2
        return (-h, h, -h, h)


def arena_spec(arena: str, arena_size: float, n_obstacles: int, obstacle_seed: int) -> ArenaSpec:
    """Validate user arguments and build an :class:`ArenaSpec`."""
    if arena not in ARENAS:
        raise ValueError(f"arena must be one of {ARENAS}, got {arena!r}")
    return ArenaSpec(
        kind=arena,
        size=check_float("arena_size", arena_size, 2.0, 1000.0),
        n_obstacles=check_int("n_obstacles", n_obstacles, 0, 1000),
        obstacle_seed=check_int("obstacle_seed", obstacle_seed, 0),
    )


@dataclass(frozen=True)
class Obstacle:
    """A box: centre (x, y), half extents (hx, hy), yaw (rad)."""

    x: float
    y: float
    hx: float
    hy: float
    yaw: float


def obstacle_layout(spec: ArenaSpec) -> list[Obstacle]:
    """Place ``spec.n_obstacles`` axis-aligned boxes by seeded rejection sampling.

    Every box keeps ``min_gap`` to the walls and (along x or y) to every other box, and stays out
    of the square of half side ``clear_radius`` around the start point.

    Raises:
        ValueError: If the boxes do not fit (``n_obstacles`` too large for ``arena_size``).
    """
    if spec.kind == "plane" or spec.n_obstacles == 0:
        return []
    rng = np.random.default_rng(spec.obstacle_seed)
    lo, hi = spec.obstacle_size
    half = spec.size / 2
    if spec.n_obstacles * (lo + spec.min_gap) ** 2 > (spec.size - spec.min_gap) ** 2:
        raise ValueError(
            f"n_obstacles={spec.n_obstacles} boxes cannot fit in arena_size={spec.size} "
            f"with gaps of {spec.min_gap} m"
        )
    for _attempt in range(50):  # restart from scratch when the boxes jam
        placed: list[Obstacle] = []
        tries = 0
        while len(placed) < spec.n_obstacles and tries < 200 * spec.n_obstacles:
            tries += 1
            hx, hy = rng.uniform(lo / 2, hi / 2, 2)
            lx, ly = half - spec.min_gap - hx, half - spec.min_gap - hy
            if lx <= 0 or ly <= 0:
                continue
            x = float(rng.uniform(-lx, lx))
            y = float(rng.uniform(-ly, ly))
            # free square around the start point, then axis-aligned gaps to every placed box
            if abs(x) - hx < spec.clear_radius and abs(y) - hy < spec.clear_radius:
                continue
            if any(
                max(abs(x - o.x) - hx - o.hx, abs(y - o.y) - hy - o.hy) < spec.min_gap
                for o in placed
            ):
                continue
            placed.append(Obstacle(x, y, float(hx), float(hy), 0.0))
        if len(placed) == spec.n_obstacles:
            return placed
    raise ValueError(
        f"n_obstacles={spec.n_obstacles} boxes do not fit in arena_size={spec.size} "
        f"with gaps of {spec.min_gap} m"
    )


#: A static box of an arena: centre (x, y), half extents (x, y), yaw (rad), height (m).
Box = tuple[tuple[float, float], tuple[float, float], float, float]


def arena_boxes(spec: ArenaSpec, offset: tuple[float, float]) -> list[Box]:
    """The four walls, then the obstacles, of ``spec`` centred at ``offset`` (none on a plane)."""
    if spec.kind == "plane":
        return []
    ox, oy = offset
    h = spec.size / 2
    t = spec.wall_thickness
    walls = [
        ((ox, oy + h + t / 2), (h + t, t / 2)),
        ((ox, oy - h - t / 2), (h + t, t / 2)),
        ((ox + h + t / 2, oy), (t / 2, h + t)),
        ((ox - h - t / 2, oy), (t / 2, h + t)),
    ]
    boxes: list[Box] = [(p, e, 0.0, spec.wall_height) for p, e in walls]
    boxes += [
        ((ox + o.x, oy + o.y), (o.hx, o.hy), o.yaw, spec.obstacle_height)
        for o in obstacle_layout(spec)
    ]
    return boxes
