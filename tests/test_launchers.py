"""Scale-out: a small sweep on a local Ray instance gives the same results as the local run."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from tests.test_run import gso_run

SWEEP = ["-m", "experiment=fig4_quick", "duration=1.5", "progress=false", "figure_every=0",
         "guidance.gamma=0,0.003", "seed=1,2"]


def _metrics(sweep: Path) -> dict[tuple[float, int], dict]:
    out = {}
    for f in sorted(sweep.glob("*/metrics.json")):
        m = json.loads(f.read_text())
        out[(m["gamma"], m["seed"])] = m
    return out


@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None,
                    reason="hydra-ray-launcher not installed (pip install gso-torch[ray])")
def test_ray_local_sweep_equals_joblib_sweep(tmp_path: Path) -> None:
    runs = {}
    for launcher in ("joblib", "ray_local"):
        sweep = tmp_path / launcher
        extra = ["hydra.launcher.n_jobs=2"] if launcher == "joblib" else [
            "hydra.launcher.ray.init.num_cpus=2", "+hydra.launcher.ray.init.include_dashboard=false"]
        r = gso_run(*SWEEP, f"hydra/launcher={launcher}", f"hydra.sweep.dir={sweep}", *extra,
                    cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        runs[launcher] = _metrics(sweep)
    assert len(runs["joblib"]) == 4 and runs["joblib"].keys() == runs["ray_local"].keys()
    for key, m in runs["joblib"].items():
        other = runs["ray_local"][key]
        for k in ("mean_v", "mean_abs_v", "dist", "mean_abs_omega_z", "sim_seconds", "status"):
            assert m[k] == other[k], (key, k)
