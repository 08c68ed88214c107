"""docs/live.png: the live page of a guided ARMBAND run, as a headless Chromium shows it.

``python -m benchmarks.live_screenshot [--seconds S] [--out docs/live.png]``: runs
``experiment=fig4_quick`` (ARMBAND on MuJoCo, cross-motor teacher, γ = 0.01: the ring starts
within ~40 s) with the live page, pauses it after S simulated seconds through the page's API,
opens the page in the system Chromium (Playwright), switches k once so the plots show the turn,
takes the screenshot and lets the run finish. The run directory is a temporary one.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="simulated seconds before the shot")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "live.png")
    args = p.parse_args(argv)
    sys.path.insert(0, str(REPO / "tests"))
    from _live_run import LiveRun, compose_run  # the tests' helper: a live run in a thread
    from PIL import Image
    from playwright.sync_api import sync_playwright

    chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                     if shutil.which(n)), None)
    if chromium is None:
        raise SystemExit("live_screenshot: no chromium on PATH (apt-get install -y chromium)")
    steps = int(round(args.seconds / 0.01))
    with tempfile.TemporaryDirectory(prefix="live_screenshot_") as tmp:
        cfg = compose_run("experiment=fig4_quick", "guidance.gamma=0.01",
                          f"duration={args.seconds + 2}")
        run = LiveRun(cfg, Path(tmp) / "run").start()
        run.wait_step(steps - 600, timeout=3600)
        run.event("teacher.k", -1)  # the last 6 s: the turn
        run.wait_step(steps, timeout=600)
        run.event("run.pause", True)
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=[
                "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
            page = browser.new_page(viewport={"width": 1200, "height": 760})
            page.goto(run.page.url, timeout=120_000)
            page.get_by_text("switch k now").wait_for(timeout=120_000)
            page.add_style_tag(content="[class*='Notification']{display:none !important}")
            run.event("run.step", 3)
            page.wait_for_function("document.body.innerText.includes('(step ')", timeout=60_000)
            time.sleep(1.0)
            raw = Path(tmp) / "raw.png"
            page.screenshot(path=str(raw), timeout=120_000)
            browser.close()
        run.event("run.pause", False)
        run.join(timeout=600)
        img = Image.open(raw).convert("RGB")
        img = img.resize((img.width * 3 // 4, img.height * 3 // 4), Image.LANCZOS)
        img.quantize(colors=128).save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} KiB)")


if __name__ == "__main__":
    main()
