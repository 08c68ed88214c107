"""The agents on a CUDA device against CPU twins, and a closed loop with ``controller.device``.

    python benchmarks/gpu_check.py                  # on a machine with a CUDA device (~1 min)
    python benchmarks/gpu_check.py --device cpu     # the same code path anywhere (twins agree exactly)

1. Each agent kind (Sox, SeMoX, DeepSox) with a cross-motor teacher (``GuidedAgent`` and
   ``CrossMotorTeacher``), B robots, built on the device and again on the CPU from the same state
   (the CPU twin's ``state_dict`` loaded into the device one), steps ``--steps`` times beside its
   twin on the same sensor values (a small world on the CPU, driven by the CPU twin's motors).
   Printed per kind: max |dy| over all steps and max |d state| (every floating tensor of the
   state dict) at the end, against ``--tol``.
2. ``gso-run robot=armband robot.segments=13 controller=semox teacher=cross_motor`` for
   ``--loop-seconds`` simulated seconds with ``controller.device=<device>`` and then with
   ``controller.device=cpu``: their simulated seconds per wall second (metrics.json).

Exit status: 0 all within ``--tol``, 1 a difference beyond it or a run failed, 2 no CUDA device.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from gso_torch import DeepSox, GuidedAgent, SeMoX, Sox  # noqa: E402
from gso_torch.agent import Agent  # noqa: E402
from gso_torch.teachers import CrossMotorTeacher  # noqa: E402

NO_CUDA = ("gpu_check: no CUDA device is available (torch.cuda.is_available() is False); "
           "run it on a machine with one")

#: name -> (n, m, B, device) -> the bare agent with guidance on (γ per robot)
KINDS: dict[str, Callable[[int, int, int, str], Agent]] = {
    "Sox": lambda n, m, B, dev: Sox(n, m, teaching=True, gamma=0.01, batch_size=B, device=dev),
    "SeMoX": lambda n, m, B, dev: SeMoX(n, m, c_init=0.5, gamma_teach=0.003, gamma_cont=0.005,
                                        batch_size=B, device=dev),
    "DeepSox": lambda n, m, B, dev: DeepSox(n, m, teaching=True, gamma=0.01, hidden=(32,),
                                            batch_size=B, device=dev),
}


def _guided(kind: str, n: int, m: int, B: int, device: str) -> GuidedAgent:
    return GuidedAgent(KINDS[kind](n, m, B, device), CrossMotorTeacher(m, k=1, threshold=0.4))


def _state_diff(a: GuidedAgent, b: GuidedAgent) -> float:
    sb = b.state_dict()
    diffs = [float((v.detach().cpu().double() - sb[k].detach().cpu().double()).abs().max())
             for k, v in a.state_dict().items()
             if isinstance(v, torch.Tensor) and v.is_floating_point() and v.numel()]
    return max(diffs, default=0.0)


def twins(kind: str, device: str, steps: int, n: int = 13, B: int = 4) -> tuple[float, float]:
    """Max |dy| over ``steps`` steps and max |d state| at the end, device agent against CPU twin."""
    cpu, dev = _guided(kind, n, n, B, "cpu"), _guided(kind, n, n, B, device)
    dev.load_state_dict(cpu.state_dict())
    gen = torch.Generator().manual_seed(7)
    mix = torch.roll(torch.eye(n, dtype=torch.float64), 1, dims=1)  # sensor i follows motor i-1
    x = 0.1 * torch.randn(B, n, generator=gen, dtype=torch.float64)
    dy = 0.0
    for _ in range(steps):
        y_cpu = cpu.step(x)
        y_dev = dev.step(x.to(device)).cpu()
        dy = max(dy, float((y_cpu - y_dev).abs().max()))
        noise = 0.02 * torch.randn(B, n, generator=gen, dtype=torch.float64)
        x = torch.tanh(0.9 * y_cpu @ mix.T + 0.1 * x) + noise
    return dy, _state_diff(cpu, dev)


def closed_loop(device: str, seconds: float, B: int) -> float | None:
    """Simulated seconds per wall second of a short ARMBAND run on ``device`` (None: it failed)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        args = ["robot=armband", "robot.segments=13", "controller=semox", "teacher=cross_motor",
                "guidance.gamma=0.003", f"batch_size={B}", f"duration={seconds}",
                f"controller.device={device}", "progress=false", "figure_every=0",
                f"hydra.run.dir={out}"]
        r = subprocess.run([sys.executable, "-m", "sims.runner", *args], cwd=REPO,
                           capture_output=True, text=True)
        if r.returncode != 0:
            print(f"gpu_check: gso-run {' '.join(args[:-1])} failed:\n{r.stderr.strip()}", file=sys.stderr)
            return None
        metrics = json.loads(((out / "b0") if B > 1 else out).joinpath("metrics.json").read_text())
        return float(metrics["realtime_factor"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda", help="the agent's device (default cuda)")
    p.add_argument("--steps", type=int, default=300, help="steps of each agent and its twin")
    p.add_argument("--tol", type=float, default=1e-6, help="largest allowed difference (float64)")
    p.add_argument("--loop-seconds", type=float, default=5.0, help="closed loop, simulated s (0: skip)")
    p.add_argument("--batch", type=int, default=4, help="robots in the closed loop")
    args = p.parse_args(argv)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print(NO_CUDA, file=sys.stderr)
        return 2
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else args.device
    print(f"gpu_check on {args.device} ({name}), torch {torch.__version__}")
    print(f"agent and CPU twin, B = 4, n = m = 13, cross-motor teacher, {args.steps} steps:")
    failed = False
    for kind in KINDS:
        dy, ds = twins(kind, args.device, args.steps)
        ok = dy <= args.tol and ds <= args.tol
        failed |= not ok
        print(f"  {kind:8s} max |dy| {dy:.3g}, max |d state| {ds:.3g}: "
              f"{'ok' if ok else f'BEYOND --tol {args.tol:g}'}")
    if args.loop_seconds > 0:
        print(f"closed loop, ARMBAND m = 13, SeMoX, B = {args.batch}, {args.loop_seconds:g} simulated s:")
        for dev in dict.fromkeys([args.device, "cpu"]):
            rate = closed_loop(dev, args.loop_seconds, args.batch)
            failed |= rate is None
            shown = "failed" if rate is None else f"{rate:.2f} simulated s per wall s"
            print(f"  controller.device={dev}: {shown}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
