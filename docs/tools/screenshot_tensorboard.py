"""Regenerate docs/tensorboard.png: TensorBoard's first screen over two short runs, headless.

    python docs/tools/screenshot_tensorboard.py                 # two 20-s runs, then the shot
    python docs/tools/screenshot_tensorboard.py --logdir outputs/ --out /tmp/tb.png

Without ``--logdir`` it runs ``gso-run`` twice into a temporary directory: an ARMBAND (m = 6)
whose k switches every 5 s (so ρ(v, k) is defined) and a TWOWHEELED in its arena (coverage).
Then it serves the log dir with TensorBoard on 127.0.0.1 (a free port), takes a screenshot of
its start page (charts drawn as SVG, ``?forceSVG=true``, so none is caught half drawn) with headless Chromium (``apt-get install chromium``; ``--chromium`` for another
binary) at 1920 × 1080, stops the server and writes a palette PNG (small enough for the repo).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
RUNS = {
    "armband_k_switched": ["robot=armband", "robot.segments=6", "teacher=cross_motor",
                           "teacher.switch_every=500", "guidance.gamma=0.003"],
    "twowheeled": ["robot=twowheeled", "controller=sox", "teacher=pairwise", "guidance.gamma=0.01"],
}


def make_runs(root: Path, duration: float) -> None:
    """The two short runs of the screenshot under ``root``."""
    for name, overrides in RUNS.items():
        cmd = [sys.executable, "-m", "sims.runner", *overrides, f"duration={duration:g}",
               "figure_every=10", "progress=false", f"hydra.run.dir={root / name}"]
        subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(url: str, timeout: float = 60.0) -> None:
    """Until ``url`` answers with a body that is not an empty JSON object."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.read().strip() not in (b"", b"{}", b"[]"):
                    return
        except OSError:
            pass
        time.sleep(0.5)
    raise TimeoutError(f"TensorBoard did not answer {url} within {timeout:g} s")


def screenshot(logdir: Path, out: Path, chromium: str, size: tuple[int, int]) -> None:
    port = free_port()
    tb = subprocess.Popen([sys.executable, "-m", "tensorboard.main", "--logdir", str(logdir),
                           "--host", "127.0.0.1", "--port", str(port)],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(f"http://127.0.0.1:{port}/data/runs")
        time.sleep(2.0)  # the multiplexer's first full load
        raw = out.with_suffix(".raw.png")
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                        "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                        "--hide-scrollbars", "--run-all-compositor-stages-before-draw",
                        f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=60000",
                        f"--screenshot={raw}", f"http://127.0.0.1:{port}/?forceSVG=true"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=180)
    finally:
        tb.terminate()
        tb.wait(timeout=30)
    from PIL import Image

    with Image.open(raw) as im:
        im.convert("RGB").quantize(colors=64).save(out, optimize=True)
    raw.unlink()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--logdir", type=Path, default=None, help="serve these logs (default: two new runs)")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "tensorboard.png")
    p.add_argument("--duration", type=float, default=20.0, help="simulated s per run (no --logdir)")
    p.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    p.add_argument("--size", default="1920x1080", help="window size WIDTHxHEIGHT")
    args = p.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        logdir = args.logdir
        if logdir is None:
            logdir = Path(tmp) / "outputs"
            make_runs(logdir, args.duration)
        screenshot(logdir, args.out, args.chromium, (w, h))
    print(f"{args.out} ({args.out.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
