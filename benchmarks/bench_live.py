"""What the live page costs a run (docs/live.md): ARMBAND m = 13, B = 1, the cross-motor teacher.

After a short warm-up run, three cases of the same run (``gso-run robot=armband teacher=cross_motor guidance.gamma=0.003``
built as gso-run builds it, run by the loop at full speed), interleaved, best of ``--repeats``:

1. ``live=false``;
2. ``live=true``, no browser connected (goal: at most 5 % slower);
3. ``live=true`` with one headless Chromium on the page at the default update rate (20 Hz;
   goal: at most 25 % slower at B = 1).

It prints the wall times, the page's fixed cost (its ``on_start``, which builds the scene, and
its ``on_end``, which stops the server: about 0.1 and 0.2–0.3 s, once per run whatever its length),
the two slow-downs of the steps (the wall time less the fixed cost, over ``live=false``'s: what
the goals judge), and the page updates drawn per wall second while the browser watched. Goals
are printed met or not met, never asserted: the machine may be shared (the load is printed).
``python -m benchmarks.bench_live [--seconds S] [--repeats N]``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

CONF = Path(__file__).resolve().parent.parent / "conf"
COMMAND = ("robot=armband", "teacher=cross_motor", "guidance.gamma=0.003", "progress=false",
           "figure_every=0")


def _compose(seconds: float) -> Any:
    from hydra import compose, initialize_config_dir

    from sims.runner.config import register

    register()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=[*COMMAND, f"duration={seconds}"])


def one_run(seconds: float, live: bool, browser: Any = None) -> tuple[float, float, float]:
    """Wall seconds of the loop of one run, page updates drawn per wall second, and the wall
    seconds of the page's ``on_start`` and ``on_end`` in it (0 without the page)."""
    from sims.runner import assemble
    from sims.runner.events import RunControls
    from sims.runner.loop import simulate

    cfg = _compose(seconds)
    fixed = [0.0]
    with tempfile.TemporaryDirectory(prefix="bench_live_") as tmp:
        run_dir = Path(tmp)
        run_cfgs = assemble.run_configs(cfg, 1)
        robot, agent, teacher = assemble.build(cfg)
        spec = assemble.run_spec(cfg, run_cfgs, [run_dir], checkpoint_dir=run_dir)
        controls = RunControls(1, has_teacher=teacher is not None, has_k=True)
        callbacks = []
        page = tab = None
        if live:
            from sims.live import make_live_callback

            page = make_live_callback({"host": "127.0.0.1", "port": 0, "token": None,
                                       "update_hz": 20.0}, controls, echo=False)
            for name in ("on_start", "on_end"):
                setattr(page, name, _timed(getattr(page, name), fixed))
            callbacks.append(page)
            if browser is not None:
                tab = browser.new_page(viewport={"width": 1100, "height": 700})
                tab.goto(page.url, timeout=120_000)
                t0 = time.monotonic()
                while page.viewers() == 0 and time.monotonic() - t0 < 60:
                    time.sleep(0.05)
        try:
            t0 = time.perf_counter()
            simulate(robot, agent, teacher, spec, callbacks=callbacks, controls=controls)
            wall = time.perf_counter() - t0
        finally:
            robot.close()
            if tab is not None:
                tab.close()
        rate = page.frames / wall if page is not None else 0.0
        return wall, rate, fixed[0]


def descendants_cpu() -> float | None:
    """CPU seconds used so far by the processes below this one that are still running (the
    browser, started by Playwright's driver), from /proc (None: no /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats: dict[int, tuple[int, float]] = {}
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return None
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                text = f.read()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        stats[pid] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    me, below, frontier = os.getpid(), set(), {os.getpid()}
    while frontier:
        frontier = {pid for pid, (ppid, _) in stats.items() if ppid in frontier} - below - {me}
        below |= frontier
    return sum(stats[pid][1] for pid in below)


def _timed(method: Any, total: list[float]) -> Any:
    """``method``, adding its wall seconds to ``total[0]``."""
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - t0
    return timed


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--repeats", type=int, default=2, help="best of N per case")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    print(f"# live page cost: ARMBAND m = 13, B = 1, {args.seconds:g} simulated s per run, "
          f"best of {args.repeats} ({os.cpu_count()} cores, load "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())})")
    chromium = _chromium()
    best: dict[str, float] = {}
    fixed: dict[str, float] = {}
    frames = browser_cores = 0.0
    pw = browser = None
    if chromium is not None:
        from playwright.sync_api import sync_playwright

        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path=chromium, args=[
            "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
    try:
        one_run(min(args.seconds, 2.0), True)  # warm-up (imports, first compose), not counted
        for _ in range(args.repeats):
            for case in ("off", "live", "browser"):
                if case == "browser" and browser is None:
                    continue
                before = descendants_cpu() if case == "browser" else None
                wall, rate, page_s = one_run(args.seconds, case != "off",
                                             browser if case == "browser" else None)
                if wall - page_s < best.get(case, math.inf):  # the best of the steps
                    best[case], fixed[case] = wall - page_s, page_s
                if case == "browser":
                    frames = max(frames, rate)
                    after = descendants_cpu()
                    if before is not None and after is not None:
                        browser_cores = max(browser_cores, (after - before) / wall)
    finally:
        if browser is not None:
            browser.close()
        if pw is not None:
            pw.stop()
    off = best["off"]
    print(f"  live=false               {off:7.2f} s wall ({args.seconds / off:.2f} sim-s/s)")
    r1 = best["live"] / off
    print(f"  live=true, no browser    {best['live'] + fixed['live']:7.2f} s wall, of which the "
          f"page's start and end {fixed['live']:.2f} s; the steps x {r1:.3f}")
    print(f"  [{'met' if r1 <= 1.05 else 'NOT met':7s}] no browser: the steps at most 5 % slower "
          f"({100 * (r1 - 1):+.1f} %; with the start and end "
          f"{100 * ((best['live'] + fixed['live']) / off - 1):+.1f} %)")
    if "browser" in best:
        r2 = best["browser"] / off
        print(f"  live=true, one browser   {best['browser'] + fixed['browser']:7.2f} s wall, of "
              f"which the page's start and end {fixed['browser']:.2f} s; the steps x {r2:.3f} "
              f"({frames:.1f} page updates drawn per wall second; the browser used "
              f"{browser_cores:.2f} of the machine's {os.cpu_count()} cores)")
        print(f"  [{'met' if r2 <= 1.25 else 'NOT met':7s}] one browser at 20 Hz: the steps at most "
              f"25 % slower ({100 * (r2 - 1):+.1f} %; with the start and end "
              f"{100 * ((best['browser'] + fixed['browser']) / off - 1):+.1f} %)")
    else:
        print("  one browser: not measured (no chromium on PATH: apt-get install -y chromium)")


if __name__ == "__main__":
    main()
