"""Load the reference trajectories of the authors' implementation (tests/data, see its README)."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

DATA = Path(__file__).parent / "data"


def load_reference(name: str) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """``(x [T, n], y [T, m], final matrices)`` of ``lpz_<name>_n4.csv.gz``."""
    rows, mats, current = [], {}, None
    with gzip.open(DATA / f"lpz_{name}_n4.csv.gz", "rt") as fh:
        for line in fh:
            if line.startswith("#"):
                body = line[1:].strip()
                if "(" in body and "x" in body and body.split()[0].isalpha() and "controller" not in body:
                    current = body.split()[0]
                    mats[current] = []
                elif current is not None and body and body[0] in "+-0123456789. ":
                    mats[current].append([float(v) for v in body.split()])
                continue
            rows.append([float(v) for v in line.split(",")])
    a = np.asarray(rows)
    n = (a.shape[1] - 1) // 2
    return a[:, 1 : 1 + n], a[:, 1 + n :], {k: np.asarray(v) for k, v in mats.items()}


class LCG:
    """The reference streams' generator (tests/data/README: 64-bit LCG, s0 = 12345)."""

    def __init__(self, seed: int = 12345) -> None:
        self.s = seed

    def __call__(self) -> float:
        self.s = (self.s * 6364136223846793005 + 1442695040888963407) % 2**64
        return ((self.s >> 11) / 2**53) * 2 - 1
