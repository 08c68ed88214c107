"""gso-report: figures and tables from a sweep (synthetic runs for every figure, one real sweep)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from sims.report import load_runs, main, report

REPO = Path(__file__).resolve().parent.parent
DT = 0.01


def fake_run(d: Path, exp: str, gamma: float, seed: int, *, segments: int = 13,
             connections: int | None = None, steps: int = 3000) -> None:
    """A run directory as gso-run writes it, with a known metrics.json."""
    rng = np.random.default_rng(seed)
    k = (np.arange(steps) // 500 % 2).astype(np.int8)
    v = 10 * gamma * (2.0 * k - 1) + 0.05 * rng.normal(size=steps)
    cov = 3.0 + 100 * gamma + seed * 0.1
    d.mkdir(parents=True)
    (d / ".hydra").mkdir()
    (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([f"guidance.gamma={gamma}", f"seed={seed}"]))
    cfg = {"experiment_name": exp, "seed": seed, "guidance": {"gamma": gamma},
           "robot": {"segments": segments}, "teacher": {"connections": connections}}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    m = {"mean_v": float(v.mean()), "mean_abs_v": float(np.abs(v).mean()), "rho_vk": 0.5 + gamma,
         "dist": 2.0 * segments, "tts": None if seed == 1 else 10.0 * seed, "area_coverage": cov,
         "mean_abs_omega_z": 1.0 - gamma, "sim_seconds": steps * DT, "wall_seconds": 1.0,
         "status": "completed"}
    (d / "metrics.json").write_text(json.dumps(m))
    np.savez_compressed(d / "timeseries.npz", t=np.arange(1, steps + 1) * DT, dt=DT, v=v, k=k,
                        com_xy=np.cumsum(rng.normal(size=(steps, 2)), 0) * 0.01,
                        omega_z=rng.normal(size=steps))


@pytest.mark.parametrize("exp", ["fig2", "fig4", "fig5", "fig6a", "fig6b"])
def test_report_draws_each_figure(tmp_path: Path, exp: str) -> None:
    sweep = tmp_path / "sweep"
    n = 0
    for i, gamma in enumerate((0.0, 0.01, 0.1) if exp in ("fig2", "fig4", "fig5") else (0.003,) * 2):
        for seed in (1, 2):
            fake_run(sweep / str(n), exp, gamma, seed, segments=13 if exp != "fig6b" else 6 + 4 * i,
                     connections=(0, 13)[i] if exp == "fig6a" else None)
            n += 1
    res = report(sweep)
    assert res["experiment"] == exp
    out = sweep / "report"
    pngs = {p.name for p in out.glob("*.png")}
    want = {"fig2": {"fig2a.png", "fig2b.png"}, "fig4": {"fig4a.png", "fig4b.png"},
            "fig5": {"fig5a.png", "fig5b.png"}, "fig6a": {"fig6a.png"}, "fig6b": {"fig6b.png"}}[exp]
    assert want <= pngs
    for p in pngs:
        assert (out / p).stat().st_size > 5000
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == len(res["rows"]) >= 2
    assert all(int(r["n"]) == 2 for r in rows)
    assert (out / "summary.md").read_text().startswith(f"# {exp}")
    if exp == "fig2":
        r0, r2 = res["rows"][0], res["rows"][-1]
        assert r0["coverage_rel_pct_mean"] == pytest.approx(100.0)
        assert r2["coverage_rel_pct_mean"] == pytest.approx(100 * 13.15 / 3.15)
    if exp == "fig6a":
        assert [r["value"] for r in res["rows"]] == [0, 13]
        assert res["rows"][0]["tts_n"] == 1 and res["rows"][0]["tts_mean"] == 20.0


def test_report_errors(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path)])
    assert e.value.code == 2 and "no runs" in capsys.readouterr().err
    fake_run(tmp_path / "0", "fig4", 0.0, 1)
    fake_run(tmp_path / "1", "fig5", 0.0, 1)
    with pytest.raises(SystemExit):
        main([str(tmp_path)])
    assert "several experiments" in capsys.readouterr().err


def test_report_from_a_real_sweep(tmp_path: Path) -> None:
    """A 2 × 2 multirun of gso-run (fig4_quick, 2 simulated s each) through the joblib launcher."""
    sweep = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "sims.runner", "-m", "experiment=fig4_quick", "duration=2",
                        "progress=false", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == f"Sweep done. Report: gso-report {sweep}"
    assert "pybullet build time" not in r.stdout + r.stderr and "argv[0]" not in r.stdout
    runs = load_runs(sweep)
    assert len(runs) == 4 and all(run.overrides for run in runs)
    assert {run.path.name for run in runs} == {f"duration=2,gamma={g},seed={s}"
                                               for g in ("0", "0.003") for s in (1, 2)}
    r = subprocess.run([sys.executable, "-m", "sims.report", str(sweep)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (sweep / "report" / "fig4a.png").exists() and (sweep / "report" / "fig4b.png").exists()
    # 2-s runs: fig4b's 1-min window draws nothing, and the output and summary.md say so
    assert "gso-report: note: fig4b.png has no curve: its 60-s window is longer" in r.stdout
    assert "Note: fig4b.png has no curve" in (sweep / "report" / "summary.md").read_text()
    rows = list(csv.DictReader(open(sweep / "report" / "summary.csv")))
    assert [float(x["value"]) for x in rows] == [0.0, 0.003]


def test_summary_footnote_explains_the_columns_shown(tmp_path: Path) -> None:
    for n, (gamma, seed) in enumerate([(0.0, 1), (0.01, 2)]):
        fake_run(tmp_path / str(n), "fig5", gamma, seed)
    res = report(tmp_path)
    md = (tmp_path / "report" / "summary.md").read_text()
    header = md.splitlines()[2]
    shown = [c.strip() for c in header.strip("|").split("|")][2:-1]
    assert "against_k_pct" in shown
    for col in shown:
        assert f"\n- {col}: " in md, col
    assert "below −0.1 m/s" in md and res["notes"] == []


def test_empty_panel_is_reported(tmp_path: Path, capsys) -> None:
    for n, (gamma, seed) in enumerate([(0.0, 1), (0.003, 2)]):
        fake_run(tmp_path / str(n), "fig4", gamma, seed, steps=500)  # 5 s < fig4b's 1 min
    main([str(tmp_path)])
    out = capsys.readouterr().out
    assert "note: fig4b.png has no curve: its 60-s window is longer than the runs (5 s" in out
    assert "Note: fig4b.png has no curve" in (tmp_path / "report" / "summary.md").read_text()
    rows = list(csv.DictReader(open(tmp_path / "report" / "summary.csv")))
    assert all(r["against_k_pct_n"] == "0" for r in rows)  # no 10-s window in 5 s: no value


def test_sweep_axis_ticks_at_the_swept_values() -> None:
    from matplotlib.figure import Figure

    from sims.report import _errorbar

    rows = [{"value": v, "mean_v_mean": 0.1, "mean_v_std": 0.0} for v in (0.0, 0.0003, 0.001, 0.003)]
    ax = Figure().add_subplot()
    _errorbar(ax, rows, "mean_v", "⟨v⟩ (m/s)", log_x=True)
    assert list(ax.get_xticks()) == [0.0, 0.0003, 0.001, 0.003]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "0.0003", "0.001", "0.003"]


def test_report_merges_sweep_directories(tmp_path: Path, capsys) -> None:
    """A sweep run in two pieces (split by sweep points) gives the table of one sweep over both."""
    one, part_a, part_b = tmp_path / "one", tmp_path / "a", tmp_path / "b"
    for i, gamma in enumerate((0.0, 0.01, 0.1)):
        for seed in (1, 2):
            fake_run(one / f"{i}{seed}", "fig4", gamma, seed)
            fake_run((part_a if gamma < 0.05 else part_b) / f"{i}{seed}", "fig4", gamma, seed)
    whole = report(one, tmp_path / "whole")
    main([str(part_a), str(part_b), "--out", str(tmp_path / "merged")])
    assert "fig4: 3 values of guidance.gamma" in capsys.readouterr().out
    read = lambda d: (tmp_path / d / "summary.csv").read_text()  # noqa: E731
    assert read("merged") == read("whole") and len(whole["rows"]) == 3
    assert len(load_runs([part_a, part_b])) == 6
