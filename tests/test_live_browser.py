"""The live page in a real browser: headless Chromium driven by Playwright (docs/live.md).

The page loads, shows the robot (its plates' orange in the 3D view) and the plots, and moving the
γ slider changes the γ the run steps with from the control step its event names on. The
screenshot is kept (``live_page.png`` in the test's tmp dir; the path is printed).

Chromium is the system's (Debian's ``chromium``): where it is missing, this test installs it
with apt-get (root, as on CI's machines) and says so loudly; it never skips silently.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("viser", reason="the live page needs viser (pip install -e '.[test]')")
pytest.importorskip("playwright", reason="the browser test needs Playwright (pip install -e '.[test]')")

from _live_run import LiveRun, compose_run, events  # noqa: E402

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
#: Where the screenshot is kept past pytest's rotation of its tmp dirs (not committed).
ARTEFACTS = Path(__file__).resolve().parent.parent / "outputs" / "test_artefacts"


def _loudly(msg: str, request: pytest.FixtureRequest | None) -> None:
    """On the terminal past pytest's capture, and in the warnings summary."""
    line = f"\n{'*' * 78}\n*** {msg}\n{'*' * 78}"
    reporter = None if request is None else \
        request.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line(line, red=True, bold=True)
    else:
        print(line, file=sys.stderr, flush=True)
    warnings.warn(msg, stacklevel=2)


def system_chromium(request: pytest.FixtureRequest | None = None) -> str:
    """The system Chromium's path; installed with apt-get where missing (said loudly)."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    _loudly("tests/test_live_browser.py: no Chromium on this machine; INSTALLING IT NOW with "
            "`apt-get install -y chromium` (needs root and the Debian archive)", request)
    try:
        subprocess.run(["apt-get", "update", "-q"], check=True, capture_output=True, timeout=300)
        subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], check=True,
                       capture_output=True, timeout=600)
    except (OSError, subprocess.SubprocessError) as e:
        pytest.fail(f"the browser test needs Chromium and could not install it: {e}")
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            _loudly(f"tests/test_live_browser.py: installed Chromium at {path}", request)
            return path
    pytest.fail("apt-get install chromium ran but no chromium is on PATH")


def _orange_pixels(png: Path, width: int) -> int:
    """Pixels of the plates' orange in the 3D view (left of the GUI panel) of a screenshot."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB")).astype(int)[:, : width - 360]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r - b > 70) & (r > 120) & (g > b)).sum())


def test_page_shows_the_robot_and_plots_and_the_gamma_slider_steers_the_run(
        tmp_path: Path, request: pytest.FixtureRequest) -> None:
    from playwright.sync_api import sync_playwright

    t_start = time.monotonic()

    def lap(what: str) -> None:
        print(f"[{time.monotonic() - t_start:5.1f} s] {what}")  # shown with -s or on failure

    chromium = system_chromium(request)
    run = LiveRun(compose_run("duration=2", "seed=5"), tmp_path / "run").start()
    run.wait_step(40)
    run.event("run.pause", True)  # the browser takes its time; the run waits at a step boundary
    lap("run at step 40")
    width, height = 900, 560
    shot = tmp_path / "live_page.png"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=[
            "--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"])
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            lap("browser up")
            page.goto(run.page.url, timeout=60_000)
            lap("page loaded")
            page.get_by_text("switch k now").wait_for(timeout=60_000)
            lap("GUI shown")
            t0 = time.monotonic()
            while run.page.viewers() == 0 and time.monotonic() - t0 < 30:
                time.sleep(0.05)
            run.event("run.step", 5)  # a few steps while the page watches: it draws them
            run.event("run.step", 3)  # steps while the page watches: it draws them
            page.wait_for_function("document.body.innerText.includes('(step ')",
                                   timeout=30_000)
            lap("status drawn")
            assert page.locator("canvas").count() >= 1
            assert page.locator(".uplot").count() >= 3  # v, ρ(v,k) and γ, TLE and coverage
            # viser's "software WebGL" toast has an orange bar: hide it, count only the scene
            page.add_style_tag(content="[class*='Notification']{display:none !important}")
            page.wait_for_timeout(500)
            page.screenshot(path=str(shot), timeout=60_000)
            kept = ARTEFACTS / shot.name
            kept.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(shot, kept)
            lap("screenshot")
            print(f"\nlive page screenshot: {shot} (and {kept})")
            orange = _orange_pixels(shot, width)
            lap(f"{orange} orange pixels")
            assert orange > 2000, "no robot in the 3D view"

            second = browser.new_page(viewport={"width": width, "height": height})
            second.goto(run.page.url, timeout=60_000)
            second.get_by_text("switch k now").wait_for(timeout=60_000)
            t0 = time.monotonic()
            while run.page.viewers() < 2 and time.monotonic() - t0 < 30:
                time.sleep(0.05)
            assert run.page.viewers() == 2  # a second tab is a second viewer of the same run
            run.event("run.step", 2)
            second.wait_for_function("document.body.innerText.includes('(step ')", timeout=30_000)
            lap("second tab drawn")
            second.close()

            slider = page.get_by_role("slider").first
            assert slider.get_attribute("aria-valuenow") == "-5"  # γ = 0, the lowest position
            slider.focus()
            page.keyboard.press("End")  # log10 γ = -1: γ = 0.1
            t0 = time.monotonic()
            while not run.controls.pending() and len(run.controls) < 2 \
                    and time.monotonic() - t0 < 20:
                time.sleep(0.02)
        finally:
            browser.close()
    lap("slider moved")
    run.event("run.pause", False)
    run.join()
    lap("run done")
    ev = [e for e in events(tmp_path / "run") if e["key"] == "guidance.gamma"]
    assert [e["value"] for e in ev] == [0.1]  # 10 ** -1.0
    n = ev[0]["step"]
    g = run.log.gammas
    assert 40 <= n < len(g) and set(g[:n]) == {0.0} and set(g[n:]) == {0.1}
