"""Short rendered clips of guided runs (GIFs for docs/reproduction), from the experiment configs.

    python -m sims.clips rolling  docs/reproduction/armband_rolling.gif
    python -m sims.clips switch   docs/reproduction/armband_switch.gif

``rolling``: ARMBAND m = 13, k = 1, γ_S = 0.003 (the demo's configs); the clip shows 30 simulated
seconds once the ring rolls. ``switch``: k = 0 (backward) until 150 s, then k = 1; the clip spans the switch.
The run records link poses every few control steps; :func:`sims.render.render_poses` draws them.
"""

from __future__ import annotations

import argparse
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra import compose, initialize_config_dir

from .render import render_poses
from .runner import config as _config  # noqa: F401  (registers the schemas)
from .runner.callbacks import RunCallback, RunView
from .runner.cli import build, config_dir

CLIPS = {
    # name: (overrides, simulated seconds, clip window (s), seconds between frames)
    "rolling": (["teacher.k=1", "guidance.gamma=0.003"], 210.0, (170.0, 200.0), 0.2),
    "switch": (["teacher.k=0", "teacher.switch_every=15000", "guidance.gamma=0.003"], 230.0,
               (140.0, 230.0), 0.5),
}


def record(overrides: list[str], seconds: float, window: tuple[float, float], every_s: float):
    """Run the configured ARMBAND; return (description, poses [T, L, 7], v over the window)."""
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=demo", "seed=1", *overrides])
    robot, agent, _ = build(cfg)
    torch.set_num_threads(1)
    dt = robot.control_dt
    every = max(1, int(round(every_s / dt)))
    x = robot.reset(seed=int(cfg.seed))
    poses, vs = [], []
    for t in range(int(seconds / dt)):
        x = robot.step(agent.step(x))
        if window[0] <= t * dt < window[1] and t % every == 0:
            st = robot.state()
            poses.append(st.link_poses[0].copy())
            vs.append(float(st.v[0]))
    desc = robot.description
    robot.close()
    return desc, np.array(poses), np.array(vs)


class ClipCallback(RunCallback):
    """A run callback that keeps the last ``keep_s`` simulated seconds of link poses (a frame
    every ``every_s``) and, on each applied ``clip.now`` event (:mod:`sims.runner.events`),
    writes a GIF of its last seconds into each robot's run dir: ``clip_t<seconds>s.gif``.

    ``gso-run ... live=true`` adds it. The run waits while the GIF is drawn (a few seconds for
    a clip of 30 s at the default 10 frames per second and 240 x 180 pixels).
    """

    def __init__(self, robot: Any, *, keep_s: float = 60.0, every_s: float = 0.1,
                 width: int = 240, height: int = 180) -> None:
        self.description = robot.description
        self.every = max(1, int(round(every_s / float(robot.control_dt))))
        self.fps = 1.0 / (self.every * float(robot.control_dt))
        self.frames: deque[np.ndarray] = deque(maxlen=max(1, int(keep_s * self.fps)))
        self.size = (width, height)
        self.seen = 0
        self.written: list[Path] = []

    def on_start(self, run: RunView) -> None:
        self.seen = len(run.controls)  # a resume's earlier clips are not drawn again

    def on_step(self, run: RunView) -> None:
        if run.step % self.every:
            return
        st = run.state
        if st is not None:
            self.frames.append(np.array(st.link_poses, copy=True))
        if len(run.controls) > self.seen:
            events = run.controls.events_since(self.seen)
            self.seen += len(events)
            for e in events:
                if e["key"] == "clip.now" and self.frames:
                    self.write(run, float(e["value"]))

    def write(self, run: RunView, seconds: float) -> list[Path]:
        """The last ``seconds`` of frames as one GIF per robot; returns the paths."""
        n = max(1, min(len(self.frames), int(round(seconds * self.fps))))
        poses = np.stack(list(self.frames)[-n:])  # [T, B, L, 7]
        out = []
        for b, d in enumerate(run.run_dirs):
            path = Path(d) / f"clip_t{run.t:.1f}s.gif"
            out.append(render_poses(self.description, poses[:, b], path, fps=self.fps,
                                    width=self.size[0], height=self.size[1]))
        self.written += out
        return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("clip", choices=sorted(CLIPS))
    p.add_argument("path", type=Path, help=".gif or .mp4")
    p.add_argument("--width", type=int, default=240)
    p.add_argument("--height", type=int, default=180)
    args = p.parse_args(argv)
    overrides, seconds, window, every_s = CLIPS[args.clip]
    desc, poses, vs = record(overrides, seconds, window, every_s)
    render_poses(desc, poses, args.path, fps=min(25.0, 5.0 / every_s), width=args.width,
                 height=args.height)
    print(f"{args.path}: {len(poses)} frames of t = {window[0]:g}-{window[1]:g} s, "
          f"mean v {vs.mean():+.2f} m/s (first half {vs[: len(vs) // 2].mean():+.2f}, "
          f"second half {vs[len(vs) // 2:].mean():+.2f})")


if __name__ == "__main__":
    main()
