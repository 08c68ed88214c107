"""A sweep's dist and tts from the reference's own runs: the ``data`` of the ``mean_std`` entries
of ``sims/data/reference.yaml`` (Fig. 6a: ``fig6a_reference_dist``, ``fig6a_reference_tts``).

Each run is a reference run folder as :mod:`benchmarks.fidelity` reads it (LPZRobots
``guidingCMC/Armband_new`` run with ``-f N '{+x[ +y[}'``: a controller log and a track file), its
swept value in its name (``--pattern``, a regular expression whose first group is the value;
default ``l(\\d+)_s\\d+``: ``l8_s3`` is l = 8, seed 3). The measures are ours
(docs/reproduction/README.md): dist is ∫v dt in segment lengths (0.4 m), v the centre of mass's
speed along the rolling direction (the reference's −x; its ring keeps to that axis within 1 %);
tts the first t at which the 10-s mean of v·D exceeds 0.2 m/s, over the runs that started (``n``
of ``of``). Prints the two entries' ``data`` as YAML. Run:
``python -m benchmarks.reference_sweep FOLDER [FOLDER ...] [--pattern REGEX] [--k 1]``.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.fidelity import load, summarise

__all__ = ["measure", "sweep_data", "main"]

SEGMENT_LENGTH = 0.4


def measure(folder: str | Path, k: int = 1) -> tuple[float, float | None]:
    """(dist in segment lengths, tts in s or None) of one reference run."""
    tr = load(folder)
    d = 1.0 if k == 1 else -1.0
    dist = float(d * tr.v.sum() * tr.dt_v / SEGMENT_LENGTH)
    onset = summarise(tr, k)["onset_s"]
    return dist, None if onset is None else float(onset)  # type: ignore[arg-type]


def _mean_std(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=np.float64)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def sweep_data(folders: list[str | Path], pattern: str = r"l(\d+)_s\d+",
               k: int = 1) -> dict[str, list[dict[str, float | int]]]:
    """Per swept value: dist's and tts's mean, std, n (and tts's ``of``, the runs)."""
    regex = re.compile(pattern)
    by_value: dict[float, list[tuple[float, float | None]]] = defaultdict(list)
    for f in folders:
        m = regex.search(Path(f).name)
        if m is None:
            raise ValueError(f"run folder {f} does not match --pattern {pattern!r}")
        by_value[float(m.group(1))].append(measure(f, k))
    dist, tts = [], []
    for x in sorted(by_value):
        runs = by_value[x]
        mean, std = _mean_std([r[0] for r in runs])
        dist.append({"x": x, "mean": round(mean, 1), "std": round(std, 1), "n": len(runs)})
        started = [r[1] for r in runs if r[1] is not None]
        if started:
            mean, std = _mean_std(started)
            tts.append({"x": x, "mean": round(mean, 1), "std": round(std, 1), "n": len(started),
                        "of": len(runs)})
    return {"dist": dist, "tts": tts}


def main(argv: list[str] | None = None) -> None:
    """Print the YAML ``data`` of the dist and tts entries."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", nargs="+", help="reference run folders")
    ap.add_argument("--pattern", default=r"l(\d+)_s\d+", help="regex, group 1 = the swept value")
    ap.add_argument("--k", type=int, default=1, help="the runs' fixed k")
    a = ap.parse_args(argv)
    data = sweep_data(a.folders, a.pattern, a.k)
    for column, rows in data.items():
        print(f"{column}:")
        for r in rows:
            print("  - {" + ", ".join(f"{key}: {val:g}" for key, val in r.items()) + "}")


if __name__ == "__main__":
    main()
