"""A short ARMBAND run with the live page, in a thread, for tests/test_live*.py and the
screenshot script (scripts/live_screenshot.py).

The run is built as ``gso-run`` builds it (sims.runner.assemble) and run by the loop
(``simulate``) with the page's callback and a recorder of the γ in force at every step; the test
steers it through the page's HTTP API or a real browser.
"""

from __future__ import annotations

import json
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
from hydra import compose, initialize_config_dir

from sims.runner.callbacks import RunCallback, RunView

CONF = Path(__file__).resolve().parent.parent / "conf"

#: The run's config: the done-when command of issue 27, short.
BASE = ("robot=armband", "teacher=cross_motor", "guidance.gamma=0", "progress=false",
        "figure_every=0")


def compose_run(*overrides: str) -> Any:
    """The composed config (no hydra node) of ``BASE`` plus ``overrides``."""
    from sims.runner.config import register

    register()  # the schemas (conftest does it too; outside pytest nobody else does)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=[*BASE, *overrides])


class GammaLog(RunCallback):
    """γ of robot 0 and the step, after every control step (what the run steps with)."""

    def __init__(self) -> None:
        self.gammas: list[float] = []

    def on_step(self, run: RunView) -> None:
        self.gammas.append(float(run.gammas[0]))


class LiveRun:
    """``cfg`` run in a thread with the live page on a free port (``.page``, ``.base`` its URL).

    Args:
        cfg: The composed config.
        run_dir: The run directory.
        live: Serve the page (else the run only, e.g. a replay).
        replay: A run dir whose events.jsonl this run reapplies (``replay=RUN_DIR``).
        token: The page's access token (None: none on localhost).
    """

    def __init__(self, cfg: Any, run_dir: Path, *, live: bool = True,
                 replay: Path | None = None, token: str | None = None) -> None:
        from omegaconf import OmegaConf

        from sims.runner import assemble
        from sims.runner.events import EVENTS_FILE, RunControls, read_events, schedule

        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        B = int(cfg.batch_size)
        run_cfgs = assemble.run_configs(cfg, B)
        self.robot, self.agent, self.teacher = assemble.build(cfg)
        (self.run_dir / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(run_cfgs[0])))
        self.spec = assemble.run_spec(cfg, run_cfgs, [self.run_dir], checkpoint_dir=self.run_dir)
        if replay is not None:
            self.spec.replay = schedule(read_events(Path(replay) / EVENTS_FILE), state_only=True)
        has_k = getattr(self.teacher, "k_at", None) is not None
        self.controls = RunControls(B, has_teacher=self.teacher is not None, has_k=has_k)
        self.log = GammaLog()
        self.page: Any = None
        callbacks: list[RunCallback] = [self.log]
        if live:
            from sims.live import make_live_callback

            self.page = make_live_callback(
                {"host": "127.0.0.1", "port": 0, "token": token, "update_hz": 20.0},
                self.controls, [self.run_dir], echo=False)
            callbacks.append(self.page)
            self.base = f"http://127.0.0.1:{self.page.port}"
        self.error: BaseException | None = None
        self._callbacks = callbacks
        self.thread = threading.Thread(target=self._main, daemon=True)

    def _main(self) -> None:
        from sims.runner.loop import simulate

        try:
            simulate(self.robot, self.agent, self.teacher, self.spec, callbacks=self._callbacks,
                     controls=self.controls)
        except BaseException as e:  # re-raised by join()
            self.error = e
        finally:
            self.robot.close()

    def start(self) -> LiveRun:
        self.thread.start()
        return self

    def join(self, timeout: float = 120.0) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the run did not finish"
        if self.error is not None:
            raise self.error

    # ------------------------------------------------------------------ the API
    def state(self) -> dict[str, Any]:
        with urllib.request.urlopen(self.base + "/api/state", timeout=10) as r:
            return json.loads(r.read())

    def event(self, key: str, value: Any = None) -> None:
        data = json.dumps({"key": key, "value": value}).encode()
        req = urllib.request.Request(self.base + "/api/event", data=data, method="POST")
        with urllib.request.urlopen(req, timeout=10) as r:
            assert json.loads(r.read())["ok"]

    def wait_step(self, n: int, timeout: float = 60.0) -> dict[str, Any]:
        """Poll the API until the run has done ``n`` steps (its state then)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            s = self.state()
            if s.get("step", 0) >= n:
                return s
            if not self.thread.is_alive():
                self.join(0)
                raise AssertionError(f"the run ended before step {n}")
            time.sleep(0.02)
        raise AssertionError(f"the run did not reach step {n} in {timeout} s")


def events(run_dir: Path) -> list[dict[str, Any]]:
    """The run's applied events (events.jsonl)."""
    from sims.runner.events import EVENTS_FILE, read_events

    return read_events(Path(run_dir) / EVENTS_FILE)


def series(run_dir: Path) -> dict[str, np.ndarray]:
    """The run's timeseries.npz arrays."""
    with np.load(Path(run_dir) / "timeseries.npz") as z:
        return {k: z[k] for k in z.files}
