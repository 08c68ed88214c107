"""The agent on another device than the robots (``controller.device``, docs/running.md).

This machine may have no GPU: the tests run the runner's device code path on the CPU. The
transfer between the robots' CPU and the agent's device is replaced by a copying fake that counts
its calls, so a per-robot transfer, or a tensor reaching the agent or the robot without passing
it, shows. ``benchmarks/gpu_check.py`` checks the same on a machine with a CUDA device.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

import sims.runner.cli as cli
import sims.runner.loop as loop
from sims.runner import config as _config
from sims.runner.cli import run

REPO = Path(__file__).resolve().parent.parent
B, SECONDS, LOG_EVERY = 4, 0.5, 10
STEPS = int(round(SECONDS / 0.01))


def _overrides(*extra: str) -> tuple[str, ...]:
    return ("robot=fake_ring", "controller=semox", "teacher=cross_motor", f"batch_size={B}",
            "guidance.gammas=[0,0.003,0.01,0.02]", f"duration={SECONDS}", f"log_every={LOG_EVERY}",
            "figure_every=0", "progress=false", *extra)


class _Counted:
    """A fake :func:`sims.runner.loop.transfer` that copies (as a real device move does) and
    records, per calling function of the loop, the shape of each tensor moved and where to."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[int, ...], torch.device]] = []
        self.moved: set[int] = set()

    def __call__(self, t: torch.Tensor, device: torch.device) -> torch.Tensor:
        self.calls.append((sys._getframe(1).f_code.co_name, tuple(t.shape), device))
        out = t.clone()
        self.moved.add(id(out))
        return out

    def per_site(self) -> Counter[str]:
        return Counter(site for site, _, _ in self.calls)


def test_one_transfer_in_and_one_out_per_control_step(compose_cfg, monkeypatch, tmp_path: Path) -> None:
    """B = 4 with controller.device=cpu given: per control step one [4, n] batch goes to the agent
    and one [4, m] batch comes back (not 4 of each); the agent gets only moved sensors and the
    robot only moved motors; the diagnostics come back once per dump."""
    counted = _Counted()
    monkeypatch.setattr(loop, "transfer", counted)
    seen: dict[str, int] = {"agent": 0, "robot": 0}
    real_build = cli.build

    def build(cfg: Any) -> Any:
        robot, agent, teacher = real_build(cfg)
        agent_step, robot_step = agent.step, robot.step

        def checked_agent_step(x: torch.Tensor) -> torch.Tensor:
            assert id(x) in counted.moved, "the agent got sensors that were not transferred"
            seen["agent"] += 1
            return agent_step(x)

        def checked_robot_step(y: torch.Tensor) -> torch.Tensor:
            assert id(y) in counted.moved, "the robot got motors that were not transferred back"
            seen["robot"] += 1
            return robot_step(y)

        monkeypatch.setattr(agent, "step", checked_agent_step)
        monkeypatch.setattr(robot, "step", checked_robot_step)
        return robot, agent, teacher

    monkeypatch.setattr(cli, "build", build)
    run(compose_cfg(*_overrides("controller.device=cpu"), hydra=False), tmp_path)
    assert seen == {"agent": STEPS, "robot": STEPS}
    step_calls = [(shape, dev) for site, shape, dev in counted.calls if site == "_control_step"]
    n = m = 4  # the fake ring: 4 sensors, 4 motors
    assert len(step_calls) == 2 * STEPS, counted.per_site()
    assert step_calls[0::2] == [((B, n), torch.device("cpu"))] * STEPS  # in: the agent's device
    assert step_calls[1::2] == [((B, m), torch.device("cpu"))] * STEPS  # out: the robots' CPU
    assert counted.per_site()["_on_host"] == STEPS // LOG_EVERY  # once per dump, all diagnostics
    # and nothing else but the figure's C and the count of held values, once each at the end
    assert counted.per_site() == {"_control_step": 2 * STEPS, "_on_host": STEPS // LOG_EVERY,
                                  "_figures": 1, "_finish": 1}
    assert json.loads((tmp_path / "b0" / "metrics.json").read_text())["steps"] == STEPS


def _outputs(d: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    ts = dict(np.load(d / "timeseries.npz"))
    m = json.loads((d / "metrics.json").read_text())
    for key in ("wall_seconds", "realtime_factor"):
        m.pop(key)
    return ts, m


@pytest.mark.parametrize("extra", [
    ("controller=semox", "guidance.adapt=true", "guidance.gamma=0.003", "guidance.gammas=null"),
    ("controller=sox",),
    ("controller=deep", "controller.hidden=[8]", "controller.model_hidden=8"),
], ids=["semox-adaptive", "sox", "deep"])
def test_explicit_cpu_device_gives_bitwise_the_default_series(compose_cfg, tmp_path: Path,
                                                              extra: tuple[str, ...]) -> None:
    """controller.device=cpu (and cpu:0, a device object unequal to the tensors' cpu: the copying
    branch of the transfer) gives the same series and metrics, bit for bit, as the default, for
    each agent kind with a teacher."""
    run(compose_cfg(*_overrides(*extra), hydra=False), tmp_path / "default")
    for device in ("cpu", "cpu:0"):
        run(compose_cfg(*_overrides(*extra, f"controller.device={device}"), hydra=False), tmp_path / device)
        for b in range(B):
            want_ts, want_m = _outputs(tmp_path / "default" / f"b{b}")
            got_ts, got_m = _outputs(tmp_path / device / f"b{b}")
            assert got_ts.keys() == want_ts.keys()
            for key, want in want_ts.items():
                assert got_ts[key].tobytes() == want.tobytes(), (device, b, key)
            assert got_m == want_m, device


@pytest.mark.parametrize(("value", "words"), [
    ("gpu", "allowed: cpu, cuda"),
    ("meta", "allowed: cpu, cuda"),
    ("cuda:x", "allowed: cpu, cuda"),
    ("7", "allowed: cpu, cuda"),
])
def test_a_device_torch_does_not_have_is_refused(compose_cfg, value: str, words: str) -> None:
    cfg = compose_cfg(*_overrides(f"controller.device={value}"), hydra=False)
    with pytest.raises(_config.ConfigError, match="controller.device") as err:
        _config.validate(cfg)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_cuda_is_checked_against_the_devices_there_are(compose_cfg, monkeypatch) -> None:
    """With one (pretended) CUDA device, cuda and cuda:0 pass, cuda:1 names the valid indices;
    without one, cuda says that none is available."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    for ok in ("cuda", "cuda:0"):
        _config.validate(compose_cfg(*_overrides(f"controller.device={ok}"), hydra=False))
    with pytest.raises(_config.ConfigError, match=r"controller.device='cuda:1'.*cuda:0 … cuda:0"):
        _config.validate(compose_cfg(*_overrides("controller.device=cuda:1"), hydra=False))
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 0)
    with pytest.raises(_config.ConfigError, match="controller.device='cuda': no CUDA device is available"):
        _config.validate(compose_cfg(*_overrides("controller.device=cuda"), hydra=False))


def _python(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_gso_run_with_cuda_and_no_cuda_says_so_in_one_line(tmp_path: Path) -> None:
    out = tmp_path / "outputs" / "run"
    r = _python("-m", "sims.runner", "controller=semox", "controller.device=cuda", "duration=1",
                f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode != 0
    ours = [line for line in r.stderr.splitlines() if "controller.device" in line]
    assert len(ours) == 1 and "no CUDA device is available" in ours[0], r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert not (tmp_path / "outputs").exists()


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_gpu_check_without_cuda_exits_non_zero_with_one_line(tmp_path: Path) -> None:
    r = _python(str(REPO / "benchmarks" / "gpu_check.py"), cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "gpu_check: no CUDA device is available (torch.cuda.is_available() is False); "
        "run it on a machine with one"], r.stderr


def test_gpu_check_runs_its_twins_on_the_cpu(tmp_path: Path) -> None:
    """The script's code path with --device cpu: every agent kind and its twin agree exactly."""
    r = _python(str(REPO / "benchmarks" / "gpu_check.py"), "--device", "cpu", "--steps", "30",
                "--loop-seconds", "0", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if line.startswith("  ")]
    assert len(rows) == 3 and all("max |dy| 0" in line and "ok" in line for line in rows), r.stdout
