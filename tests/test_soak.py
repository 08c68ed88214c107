"""Soak: 8 batched runs with checkpoints (and one interrupt + resume); memory flat, no fd leak.

The slow test: 8 batched ARMBAND robots, 30 simulated minutes, a checkpoint every
simulated minute (``pytest -m slow tests/test_soak.py``, about half an hour on one core). The
unmarked variant runs the same code on the fake ring for 30 simulated seconds.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from conftest import CONF
from hydra import compose, initialize_config_dir

import sims.runner.cli as R

PAGE = os.sysconf("SC_PAGE_SIZE")
_LIBC = ctypes.CDLL(ctypes.util.find_library("c") or None)
_MALLOC_TRIM = getattr(_LIBC, "malloc_trim", None)  # glibc only


def rss_mb() -> float:
    """Resident memory after collecting cyclic garbage and handing free heap pages back to the OS:
    neither what the allocator keeps cached after a figure or a checkpoint (a 15-18 MB step, kept
    or returned at random) nor the figures' reference cycles that wait for Python's next full
    collection (a saw of +10 MB per checkpoint period for two or three periods, then -25 MB) is
    live memory, and a leak is."""
    gc.collect()
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE / 1e6


def n_fds() -> int:
    """Open file descriptors, without matplotlib's font files (its font cache keeps them open
    for the life of the process once the first figure is drawn: not a per-run leak)."""
    n = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            target = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:  # the fd of the listing itself
            continue
        n += "mpl-data/fonts" not in target
    return n


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def soak(tmp_path: Path, monkeypatch, args: tuple[str, ...], every: int, interrupt_at: int) -> dict:
    """Run ``args`` with RSS and open fds sampled every ``every`` steps; SIGTERM at
    ``interrupt_at``, then resume. Returns the samples of the resumed part and the fd counts."""
    samples: list[tuple[int, float, int]] = []
    orig = R.build

    def sampling_build(c):
        robot, agent, teacher = orig(c)
        step, n = robot.step, [0]

        def sampled(y):
            n[0] += 1
            if n[0] % every == 0:
                samples.append((n[0], rss_mb(), n_fds()))
            if n[0] == interrupt_at:
                os.kill(os.getpid(), signal.SIGTERM)
            return step(y)

        robot.step = sampled
        return robot, agent, teacher

    monkeypatch.setattr(R, "build", sampling_build)
    fds0 = n_fds()
    R.run(cfg(*args), tmp_path)
    status = json.loads((tmp_path / "b0" / "metrics.json").read_text())["status"]
    assert status.startswith("interrupted")
    fds_between = n_fds()
    first = len(samples)
    resume_from, interrupt_at = interrupt_at, -1
    R.run(cfg(*args, "resume=true"), tmp_path)
    fds1 = n_fds()
    for b in range(8):
        assert json.loads((tmp_path / f"b{b}" / "metrics.json").read_text())["status"] == "completed"
    replayed = samples[first:]  # the resumed run: the replay (no outputs open yet), then the loop
    return {"samples": [x for x in replayed if x[0] > resume_from], "fds": (fds0, fds_between, fds1)}


def check_flat(res: dict, max_growth_mb: float) -> None:
    fds0, fds_between, fds1 = res["fds"]
    assert fds_between == fds0 and fds1 == fds0, res["fds"]  # every file and client closed
    s = np.array(res["samples"], dtype=np.float64)
    # open files during the run: checkpoint temp files and writer threads come and go (a sample
    # can land while one is open), but no leak: the level a run sits at does not rise, and the
    # transients stay a few files above it
    q = max(1, len(s) // 4)
    fds = s[:, 2]
    assert np.median(fds[-q:]) <= np.median(fds[:q]), f"open files grew: {fds.tolist()}"
    assert fds.max() - fds.min() <= 4, f"open files changed by more than transients: {fds.tolist()}"
    # memory: no growth per step. Live memory may still alternate with the checkpoints and
    # figures (a step that lasts one checkpoint period, then goes), and matplotlib fills its
    # caches at the first figures. A leak lifts the floor; an alternation does not, so compare
    # the lowest sample of the second and the last quarter of the run (each spans several
    # checkpoint periods).
    q = len(s) // 4
    growth = s[-q:, 1].min() - s[q : 2 * q, 1].min()
    steps = s[-1, 0] - s[q, 0]
    assert growth < max_growth_mb, (
        f"RSS floor grew {growth:.1f} MB over {steps:.0f} steps: {np.round(s[:, 1], 1).tolist()}")


def test_soak_short(tmp_path, monkeypatch) -> None:
    import sims.runner.loop as L
    import sims.runner.series as S

    # the series' chunks and releases at the scale of this short run, as in a long one
    monkeypatch.setattr(S, "CHUNK_ROWS", 200)
    monkeypatch.setattr(L, "RELEASE_EVERY", 200)
    monkeypatch.setattr(L, "RELEASE_KEEP", 100)
    args = ("robot=fake_ring", "batch_size=8", "duration=30", "checkpoint_every=3",
            "figure_every=3", "progress=false")
    res = soak(tmp_path, monkeypatch, args, every=25, interrupt_at=567)
    # without a leak, live memory (rss_mb) stayed within 398.7-399.6 MB over the whole resumed run;
    # a leak of 2 kB per robot-step (8 robots), e.g. a few [m] float64 vectors kept per robot and
    # step, lifted the floor by 17-24 MB, so 6 MB catches about 0.6 kB per robot-step
    check_flat(res, max_growth_mb=6.0)


def _samples(leak_mb_per_step: float) -> dict:
    """Synthetic samples shaped as the fake ring's: every 25 steps over 2500 steps, live memory
    alternating by 10 MB each checkpoint period (300 steps), 11 open files."""
    steps = np.arange(25, 2525, 25)
    rss = 400.0 + 10.0 * ((steps // 300) % 2) + leak_mb_per_step * steps
    return {"samples": [(int(n), float(r), 11) for n, r in zip(steps, rss, strict=True)],
            "fds": (11, 11, 11)}


def test_check_flat_ignores_the_alternation_and_catches_a_leak() -> None:
    check_flat(_samples(0.0), max_growth_mb=12.0)
    with pytest.raises(AssertionError, match="RSS floor grew"):
        check_flat(_samples(8 * 2e-3), max_growth_mb=12.0)  # 2 kB per robot-step, 8 robots


@pytest.mark.slow
def test_soak_armband_8x30min(tmp_path, monkeypatch) -> None:
    """``GSO_SOAK_DURATION=120`` gives a shorter variant on the real robot (default 1800 s)."""
    duration = float(os.environ.get("GSO_SOAK_DURATION", "1800"))
    steps = int(duration * 100)
    args = ("robot=armband", "robot.segments=13", "teacher.k=1", "guidance.gamma=0.003",
            "batch_size=8", f"duration={duration:g}", f"checkpoint_every={duration / 30:g}",
            f"figure_every={duration / 30:g}", "progress=false")
    res = soak(tmp_path, monkeypatch, args, every=max(1, steps // 200), interrupt_at=int(steps * 0.3) + 21)
    check_flat(res, max_growth_mb=20.0)


def test_series_stream_to_disk_memory_flat(tmp_path, monkeypatch) -> None:
    """A run 30× longer than the series' first mapping (small chunks here): the columns grow and
    leave memory as the run goes, RSS stays flat, and timeseries.npz equals the one of a run
    mapped in one piece."""
    import sims.runner.loop as L
    import sims.runner.series as S

    args = ("robot=fake_ring", "batch_size=8", "duration=60", "progress=false", "figure_every=0")
    R.run(cfg(*args), tmp_path / "one")
    monkeypatch.setattr(S, "CHUNK_ROWS", 200)
    monkeypatch.setattr(L, "RELEASE_EVERY", 200)
    monkeypatch.setattr(L, "RELEASE_KEEP", 100)
    samples: list[float] = []
    orig = R.build

    def sampling_build(c):
        robot, agent, teacher = orig(c)
        step, n = robot.step, [0]

        def sampled(y):
            n[0] += 1
            if n[0] % 100 == 0:
                samples.append(rss_mb())
                if n[0] == 3000:
                    cols = sorted(p.name for p in (tmp_path / "chunks" / "series").iterdir())
                    assert cols == ["com_xy.bin", "k.bin", "omega_z.bin", "v.bin", "x.bin", "y.bin"]
            return step(y)

        robot.step = sampled
        return robot, agent, teacher

    monkeypatch.setattr(R, "build", sampling_build)
    R.run(cfg(*args), tmp_path / "chunks")
    assert not (tmp_path / "chunks" / "series").exists()
    for b in range(8):
        one = np.load(tmp_path / "one" / f"b{b}" / "timeseries.npz")
        chunked = np.load(tmp_path / "chunks" / f"b{b}" / "timeseries.npz")
        assert sorted(one.files) == sorted(chunked.files)
        for key in one.files:
            assert one[key].tobytes() == chunked[key].tobytes(), key
    s = np.array(samples)
    q = len(s) // 4
    assert np.median(s[-q:]) - np.median(s[q : 2 * q]) < 8.0, s.tolist()
