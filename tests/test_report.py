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

from sims.report import load_reference, load_runs, main, report

REPO = Path(__file__).resolve().parent.parent
DT = 0.01


def fake_run(d: Path, exp: str, gamma: float, seed: int, *, segments: int = 13,
             connections: int | None = None, steps: int = 3000, switch_steps: int = 500) -> None:
    """A run directory as gso-run writes it, with a known metrics.json (k switches 0 -> 1 -> 0
    ... every ``switch_steps``)."""
    rng = np.random.default_rng(seed)
    k = (np.arange(steps) // switch_steps % 2).astype(np.int8)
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


def by_hand(sweep: Path, key: str) -> dict[float, dict[str, tuple[float, float, int]]]:
    """Mean, std (ddof 1) and n of each measure per swept value, from the files fake_run wrote."""
    groups: dict[float, list[dict]] = {}
    for d in sorted(p.parent for p in sweep.glob("*/metrics.json")):
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        m = json.loads((d / "metrics.json").read_text())
        with np.load(d / "timeseries.npz") as z:
            m["mean_v_2nd_half"] = float(z["v"][z["v"].size // 2:].mean())
        section, name = key.split(".")
        value = cfg[section][name] if cfg[section][name] is not None else cfg["robot"]["segments"]
        groups.setdefault(float(value), []).append(m)
    out = {}
    for value, ms in sorted(groups.items()):
        out[value] = {}
        for col in ms[0]:
            xs = [m[col] for m in ms if isinstance(m[col], float)]
            if xs:
                std = float(np.std(xs, ddof=1)) if len(xs) > 1 else 0.0
                out[value][col] = (float(np.mean(xs)), std, len(xs))
        cov0 = next(iter(out.values()))["area_coverage"]
        cov = out[value]["area_coverage"]
        out[value]["coverage_rel_pct"] = (100 * cov[0] / cov0[0], 100 * cov[1] / cov0[0], cov[2])
    return out


def errorbars(ax) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Our mean ± std curves of a sweep panel, by label: (x, mean, std) as drawn."""
    out = {}
    for c in ax.containers:
        line, _, (bars, *_) = c.lines
        if line.get_gid() is None and c.get_label():  # ours (the reference's have a gid)
            segs = np.array([s for s in bars.get_segments()])
            out[c.get_label()] = (np.asarray(line.get_xdata(), float),
                                  np.asarray(line.get_ydata(), float),
                                  (segs[:, 1, 1] - segs[:, 0, 1]) / 2)
    return out


def trailing_by_hand(v: np.ndarray, w: int) -> np.ndarray:
    """Mean of each full window of w samples, ending at sample w − 1, w, …"""
    c = np.concatenate([[0.0], np.cumsum(v)])
    return (c[w:] - c[:-w]) / w


#: The panels of each sweep figure: (file, [[(label, column), ...] per axis]).
PANELS = {
    "fig2": ("fig2a.png", [[("area coverage (% of γ = 0)", "coverage_rel_pct")],
                           [("⟨|ω_z|⟩ (rad/s)", "mean_abs_omega_z")]]),
    "fig4": ("fig4a.png", [[("⟨v⟩ (m/s)", "mean_v"), ("⟨|v|⟩ (m/s)", "mean_abs_v"),
                            ("⟨v⟩, 2nd half (m/s)", "mean_v_2nd_half")], [("tts (s)", "tts")]]),
    "fig5": ("fig5a.png", [[("⟨|v|⟩ (m/s)", "mean_abs_v")], [("ρ(v, k)", "rho_vk")]]),
    "fig6a": ("fig6a.png", [[("dist (segment lengths)", "dist")], [("tts (s)", "tts")]]),
    "fig6b": ("fig6b.png", [[("dist (segment lengths)", "dist")], [("tts (s)", "tts")]]),
}
KEYS = {"fig2": "guidance.gamma", "fig4": "guidance.gamma", "fig5": "guidance.gamma",
        "fig6a": "teacher.connections", "fig6b": "robot.segments"}


@pytest.mark.parametrize("exp", ["fig2", "fig4", "fig5", "fig6a", "fig6b"])
def test_report_draws_each_figure(tmp_path: Path, exp: str, figures: dict) -> None:
    """Each figure and table shows the sweep's data: the means and stds of every panel, the
    table's rows and the panels over time, against the same numbers computed here from the
    runs' files."""
    sweep = tmp_path / "sweep"
    n = 0
    steps = 7000 if exp == "fig4" else 3000  # fig4b's 1-min window needs runs over 60 s
    for i, gamma in enumerate((0.0, 0.01, 0.1) if exp in ("fig2", "fig4", "fig5") else (0.003,) * 2):
        for seed in (1, 2):
            fake_run(sweep / str(n), exp, gamma, seed, segments=13 if exp != "fig6b" else 6 + 4 * i,
                     connections=(0, 13)[i] if exp == "fig6a" else None, steps=steps)
            n += 1
    res = report(sweep)
    assert res["experiment"] == exp and res["notes"] == []
    out = sweep / "report"
    want = {"fig2": {"fig2a.png", "fig2b.png"}, "fig4": {"fig4a.png", "fig4b.png"},
            "fig5": {"fig5a.png", "fig5b.png"}, "fig6a": {"fig6a.png"}, "fig6b": {"fig6b.png"}}[exp]
    assert set(figures) == want and {p.name for p in out.glob("*.png")} == want
    expected = by_hand(sweep, KEYS[exp])
    values = sorted(expected)
    assert len(values) == 3 if exp in ("fig2", "fig4", "fig5") else len(values) == 2
    name, panels = PANELS[exp]
    axes = figures[name].axes
    assert len(axes) == len(panels)
    for ax, panel in zip(axes, panels, strict=True):
        drawn = errorbars(ax)
        assert set(drawn) == {label for label, _ in panel}, name
        for label, col in panel:
            x, mean, std = drawn[label]
            np.testing.assert_allclose(x, values)
            np.testing.assert_allclose(mean, [expected[v][col][0] for v in values], rtol=1e-9)
            np.testing.assert_allclose(std, [expected[v][col][1] for v in values], atol=1e-9)
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert [float(r["value"]) for r in rows] == values and all(int(r["n"]) == 2 for r in rows)
    for r in rows:
        for col, (mean, std, count) in expected[float(r["value"])].items():
            if col in ("sim_seconds", "wall_seconds"):
                continue
            assert float(r[f"{col}_mean"]) == pytest.approx(mean, rel=1e-9), col
            assert float(r[f"{col}_std"]) == pytest.approx(std, abs=1e-9), col
            assert int(r[f"{col}_n"]) == count, col
    md = (out / "summary.md").read_text()
    assert md.startswith(f"# {exp}: {KEYS[exp]}")
    assert [line.split(" | ")[0].strip("| ") for line in md.splitlines() if line.startswith("| ")][1:] \
        == [f"{v:g}" for v in values]
    if exp == "fig2":  # one trajectory per γ (0, 0.01, 0.1), seed 1: com_xy as recorded
        ax_titles = [ax.get_title() for ax in figures["fig2b.png"].axes]
        assert ax_titles == [f"γ = {g}, seed 1" for g in (0.0, 0.01, 0.1)]
        for ax, d in zip(figures["fig2b.png"].axes, ("0", "2", "4"), strict=True):
            (line,) = ax.lines
            with np.load(sweep / d / "timeseries.npz") as z:
                np.testing.assert_array_equal(line.get_xydata(), z["com_xy"])
    if exp in ("fig4", "fig5"):  # the runs at γ_S 0.01 (nearest 0.003): their trailing means
        name, w = ("fig4b.png", 6000) if exp == "fig4" else ("fig5b.png", 1000)
        (ax,) = figures[name].axes
        assert ax.get_title() == f"Fig. {exp[3:]}b (γ_S = 0.01)"
        curves = {line.get_label(): line for line in ax.lines if not line.get_label().startswith("_")}
        for seed, d in ((1, "2"), (2, "3")):
            with np.load(sweep / d / "timeseries.npz") as z:
                tm, t = trailing_by_hand(z["v"], w), np.arange(w, z["v"].size + 1) * DT
                k, t_k = z["k"], z["t"]
            stride = max(1, tm.size // 3000)
            np.testing.assert_allclose(curves[f"seed {seed}"].get_ydata(), tm[::stride], rtol=1e-9,
                                       atol=1e-12)
            np.testing.assert_allclose(curves[f"seed {seed}"].get_xdata(), t[::stride])
            if exp == "fig5" and seed == 1:  # D = 2k − 1 of the first run
                d_line = curves["D = 2k − 1"]
                np.testing.assert_array_equal(d_line.get_ydata(), (2.0 * k - 1)[::10])
                np.testing.assert_allclose(d_line.get_xdata(), t_k[::10])
        assert set(curves) == {"seed 1", "seed 2"} | ({"D = 2k − 1"} if exp == "fig5" else set())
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
    """A 2 × 2 multirun of gso-run (fig4_quick: γ_S 0 and 0.01, MuJoCo; seeds 1, 2; 2 s each)
    through the joblib launcher."""
    sweep = tmp_path / "sweep"
    r = subprocess.run([sys.executable, "-m", "sims.runner", "-m", "experiment=fig4_quick", "duration=2",
                        "seed=1,2", "progress=false", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == f"Sweep done. Report: gso-report {sweep}"
    assert "pybullet build time" not in r.stdout + r.stderr and "argv[0]" not in r.stdout
    runs = load_runs(sweep)
    assert len(runs) == 4 and all(run.overrides for run in runs)
    assert {run.path.name for run in runs} == {f"seed={s},gamma={g},duration=2"  # seed, γ first
                                               for g in ("0", "0.01") for s in (1, 2)}
    r = subprocess.run([sys.executable, "-m", "sims.report", str(sweep)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (sweep / "report" / "fig4a.png").exists() and (sweep / "report" / "fig4b.png").exists()
    # 2-s runs: fig4b's 1-min window draws nothing, and the output and summary.md say so
    assert "gso-report: note: fig4b.png has no curve: its 60-s window is longer" in r.stdout
    assert "Note: fig4b.png has no curve" in (sweep / "report" / "summary.md").read_text()
    rows = list(csv.DictReader(open(sweep / "report" / "summary.csv")))
    assert [float(x["value"]) for x in rows] == [0.0, 0.01]
    for row, g in zip(rows, ("0", "0.01"), strict=True):  # the runs' own numbers
        vs = [json.loads((sweep / f"seed={s},gamma={g},duration=2" / "metrics.json").read_text())
              ["mean_v"] for s in (1, 2)]
        assert float(row["mean_v_mean"]) == pytest.approx(np.mean(vs), rel=1e-9)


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


def test_report_completes_an_earlier_report_with_new_runs(tmp_path: Path, capsys) -> None:
    """The first piece's runs are gone, its report is kept: that report plus the runs of the
    second piece give the table of one sweep over both, and the panel over time of a value whose
    runs are gone is left as the earlier report drew it."""
    one, part_a, part_b = tmp_path / "one", tmp_path / "a", tmp_path / "b"
    for exp in ("fig2", "fig4"):
        for i, gamma in enumerate((0.0, 0.003, 0.01, 0.1)):
            for seed in (1, 2):
                fake_run(one / exp / f"{i}{seed}", exp, gamma, seed)
                fake_run((part_a if gamma < 0.005 else part_b) / exp / f"{i}{seed}", exp, gamma, seed)
        report(one / exp, tmp_path / "whole" / exp)
        kept = tmp_path / "kept" / exp
        report(part_a / exp, kept)  # the earlier report; then its runs are deleted
        fig_b = kept / ("fig2b.png" if exp == "fig2" else "fig4b.png")
        before = fig_b.read_bytes()
        main([str(kept), str(part_b / exp), "--out", str(kept)])
        read = lambda d: (d / "summary.csv").read_text()  # noqa: E731
        assert read(kept) == read(tmp_path / "whole" / exp)
        if exp == "fig4":  # γ_S 0.003's runs are in the summary only: fig4b is not redrawn
            assert fig_b.read_bytes() == before
            assert "fig4b.png not redrawn: guidance.gamma=0.003" in capsys.readouterr().out
    rows = list(csv.DictReader(open(tmp_path / "kept" / "fig2" / "summary.csv")))
    assert [float(r["coverage_rel_pct_mean"]) for r in rows][0] == 100.0  # against γ = 0 of part a
    assert float(rows[-1]["coverage_rel_pct_mean"]) > 100.0


def test_report_refuses_a_value_given_twice(tmp_path: Path, capsys) -> None:
    for seed in (1, 2):
        fake_run(tmp_path / "a" / str(seed), "fig4", 0.003, seed)
        fake_run(tmp_path / "b" / str(seed), "fig4", 0.003, seed)
    report(tmp_path / "a", tmp_path / "kept")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "kept"), str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert "guidance.gamma=0.003 is in both" in err and "summary.csv" in err
    fake_run(tmp_path / "c" / "1", "fig5", 0.01, 1)
    with pytest.raises(SystemExit):
        main([str(tmp_path / "kept"), str(tmp_path / "c")])
    assert "several experiments" in capsys.readouterr().err


# ------------------------------------------------------------------ the reference beside ours

REF = "reference (LPZRobots, ODE)"


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> dict:
    """The figures gso-report writes, by file name (kept as they are saved)."""
    from matplotlib.figure import Figure

    saved: dict = {}
    savefig = Figure.savefig

    def keep(self, fname, *args, **kwargs):
        saved[Path(fname).name] = self
        return savefig(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return saved


def legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend is not None else []


def ref_artists(ax, entry: str | None = None) -> list:
    """The artists drawn for reference entries (gid = the entry's id), or for one entry."""
    ids = {e["id"] for e in load_reference()["entries"]} if entry is None else {entry}
    return [a for a in (*ax.lines, *ax.collections, *ax.patches) if a.get_gid() in ids]


def sweep(root: Path, exp: str, gammas, seeds=(1, 2), **kw) -> Path:
    for i, gamma in enumerate(gammas):
        for seed in seeds:
            fake_run(root / f"{i}_{seed}", exp, gamma, seed, **kw)
    return root


def test_reference_file_loads_with_its_fields() -> None:
    tomllib = pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli")

    ref = load_reference()
    assert ref["sources"]["lpzrobots"]["label"] == REF
    assert "guidingCMC/Armband_new" in ref["sources"]["lpzrobots"]["text"]
    assert "docs/fidelity.md" in ref["sources"]["lpzrobots"]["text"]
    by_id = {e["id"]: e for e in ref["entries"]}
    assert set(by_id) == {"fig4a_speed", "fig4a_start", "fig4b_course", "fig5b_reversal",
                          "fig6a_full_performance", "fig6a_reference_dist", "fig6a_reference_tts",
                          "fig6b_reference_dist", "fig6b_reference_tts"}
    for e in ref["entries"]:
        assert {"robot", "m", "controller", "duration_s", "seeds"} <= set(e["protocol"]), e["id"]
        assert e["measure"] and e["label"].startswith(ref["sources"][e["source"]]["label"])
    speed = by_id["fig4a_speed"]
    assert speed["protocol"]["duration_s"] == 1200 and speed["protocol"]["seeds"] == [1, 2, 3]
    assert {d["x"] for d in speed["data"]} == {0.0, 0.001, 0.003, 0.01}
    assert all(len(d["values"]) == 3 for d in speed["data"])
    # our sign: k = 1 rolls forward (v > 0), k = 0 backward
    assert all(v > 0 for d in speed["data"] if d["k"] == 1 for v in d["values"])
    assert all(v < 0 for d in speed["data"] if d["k"] == 0 for v in d["values"])
    assert by_id["fig5b_reversal"]["data"] == {"from_s": 27, "to_s": 47, "then_v": 2.0}
    assert by_id["fig6a_full_performance"]["source"] == "paper"
    for entry in ("fig6a_reference_dist", "fig6a_reference_tts"):  # the reference, l of m coupled
        assert by_id[entry]["label"].startswith(REF) and by_id[entry]["protocol"]["duration_s"] == 600
        assert all({"x", "mean", "std", "n"} <= set(d) and 0 <= d["x"] <= 13 for d in by_id[entry]["data"])
    for entry in ("fig6b_reference_dist", "fig6b_reference_tts"):  # the reference, m plates, l = m
        assert by_id[entry]["source"] == "lpzrobots_segments" and by_id[entry]["protocol"]["duration_s"] == 600
        assert {d["x"] for d in by_id[entry]["data"]} <= {6, 8, 10, 13, 16, 20, 25, 30, 40}
    # shipped with the package
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert "data/*.yaml" in pyproject["tool"]["setuptools"]["package-data"]["sims"]
    assert (REPO / "sims" / "data" / "reference.yaml").exists()


def test_reference_file_errors(tmp_path: Path) -> None:
    def check(change, match: str) -> None:
        doc = yaml.safe_load((REPO / "sims" / "data" / "reference.yaml").read_text())
        change(doc["entries"][0])  # fig4a_speed
        bad = tmp_path / "ref.yaml"
        bad.write_text(yaml.safe_dump(doc))
        with pytest.raises(ValueError, match=match):
            load_reference(bad)

    check(lambda e: e.pop("measure"), "'fig4a_speed' lacks measure")
    check(lambda e: e["protocol"].pop("seeds"), "'fig4a_speed' lacks protocol.seeds")
    check(lambda e: e.update(kind="stars"), "kind must be one of .*'points'.*got 'stars'")
    check(lambda e: e.update(source="blog"), "source must be one of .*'lpzrobots'.*got 'blog'")
    check(lambda e: e.pop("columns"), "'fig4a_speed' of kind 'points' lacks columns")


def test_fig4a_draws_the_reference_beside_ours(tmp_path: Path, figures: dict) -> None:
    report(sweep(tmp_path, "fig4", (0.0, 0.003, 0.01)))
    speed, start = figures["fig4a.png"].axes
    assert any(t.startswith(REF) for t in legend_texts(speed))
    assert "⟨v⟩, 2nd half (m/s)" in legend_texts(speed)  # ours, the reference's measure
    (points,) = ref_artists(speed, "fig4a_speed")
    assert points.get_label() in legend_texts(speed)
    xy = sorted(zip(points.get_xdata(), points.get_ydata(), strict=True))
    assert len(xy) == 21  # 0, 0.001, 0.003, 0.01 inside [0, 0.01]: 3 seeds, both k where guided
    assert [y for x, y in xy if x == 0.0] == [-0.33, 0.03, 0.23]
    assert [y for x, y in xy if x == 0.01] == [2.81, 2.88, 2.90, 2.91, 2.99, 2.99]  # v·D
    (bars,) = ref_artists(start, "fig4a_start")
    assert bars.get_label().startswith(REF) and bars.get_label() in legend_texts(start)
    ends = sorted((float(s[0][0]), float(s[0][1]), float(s[1][1])) for s in bars.get_segments())
    assert ends == [(0.0, 580.0, 1034.0), (0.001, 200.0, 330.0), (0.003, 57.0, 125.0),
                    (0.01, 40.0, 96.0)]


def test_reference_only_inside_the_swept_range(tmp_path: Path, figures: dict) -> None:
    report(sweep(tmp_path / "a", "fig4", (0.0005, 0.002)))
    speed, start = figures["fig4a.png"].axes
    (points,) = ref_artists(speed)
    assert set(points.get_xdata()) == {0.001} and len(points.get_xdata()) == 6
    assert len(ref_artists(start)[0].get_segments()) == 1
    # no reference γ_S in the sweep's range: nothing drawn, nothing crashes
    report(sweep(tmp_path / "b", "fig4", (0.02, 0.05)), tmp_path / "b_out")
    for ax in figures["fig4a.png"].axes:
        assert ref_artists(ax) == [] and not any(REF in t for t in legend_texts(ax))
    assert ref_artists(figures["fig4b.png"].axes[0]) == []  # γ_S 0.02, not the reference's 0.003


@pytest.mark.parametrize("exp", ["fig2", "fig5"])
def test_no_reference_where_it_has_no_number(tmp_path: Path, figures: dict, exp: str) -> None:
    report(sweep(tmp_path, exp, (0.0, 0.003)))
    names = {"fig2": ("fig2a.png", "fig2b.png"), "fig5": ("fig5a.png",)}[exp]
    for name in names:
        assert figures[name].axes, name  # drawn (a KeyError if it was not)
        for ax in figures[name].axes:
            assert ref_artists(ax) == [], name
            assert not any(t.startswith((REF, "paper")) for t in legend_texts(ax)), name


def test_fig4b_guides_within_the_runs(tmp_path: Path, figures: dict) -> None:
    report(sweep(tmp_path, "fig4", (0.0, 0.003), steps=40000))  # 400 s
    ax = figures["fig4b.png"].axes[0]
    (guides,) = ref_artists(ax)
    assert guides.get_label() == f"{REF}, read off its runs" and guides.get_label() in legend_texts(ax)
    segs = [[tuple(map(float, p)) for p in s] for s in guides.get_segments()]
    assert segs == [[(180.0, 1.9), (360.0, 1.9)], [(360.0, 0.8), (400.0, 0.8)]]


def test_fig5b_shades_the_reversal_after_each_switch(tmp_path: Path, figures: dict) -> None:
    report(sweep(tmp_path, "fig5", (0.0, 0.003), steps=18000, switch_steps=6000))  # switches at 60, 120 s
    ax = figures["fig5b.png"].axes[0]
    drawn = ref_artists(ax, "fig5b_reversal")
    spans = [a for a in drawn if a in ax.patches]
    assert sorted((round(p.get_x(), 6), round(p.get_x() + p.get_width(), 6)) for p in spans) \
        == [(87.0, 107.0), (147.0, 167.0)]
    guides = [a for a in drawn if a in ax.collections]
    segs = sorted(tuple(map(float, s.ravel())) for c in guides for s in c.get_segments())
    assert segs == [(107.0, 2.0, 120.0, 2.0), (167.0, -2.0, 180.0, -2.0)]  # the new way: D·2 m/s
    assert sum(t.startswith(REF) for t in legend_texts(ax)) == 2  # one legend entry each


def test_fig6a_marks_the_papers_l(tmp_path: Path, figures: dict) -> None:
    for i, l in enumerate((0, 4, 13)):
        fake_run(tmp_path / "a" / str(i), "fig6a", 0.003, 1, connections=l)
        fake_run(tmp_path / "b" / str(i), "fig6a", 0.003, 1, connections=min(l, 5))
    report(tmp_path / "a")
    for ax in figures["fig6a.png"].axes:
        (guide,) = ref_artists(ax, "fig6a_full_performance")
        assert list(guide.get_xdata()) == [8.0, 8.0]
        assert "paper (Martius & Herrmann 2011): full performance from l ≈ 8" in legend_texts(ax)
    report(tmp_path / "b")  # l up to 5: the guide is outside the sweep
    assert all(ref_artists(ax, "fig6a_full_performance") == [] for ax in figures["fig6a.png"].axes)


@pytest.mark.parametrize("exp, swept", [("fig6a", "connections"), ("fig6b", "segments")])
def test_fig6_draws_the_references_runs_beside_ours(tmp_path: Path, figures: dict, exp: str,
                                                    swept: str) -> None:
    """The reference's mean ± std per l or m (kind mean_std) in each panel: a marker at each mean
    and a bar from mean − std to mean + std, inside the swept range only (6 … 13)."""
    for i, value in enumerate((6, 8, 13)):
        fake_run(tmp_path / str(i), exp, 0.003, 2, **{swept: value})
    report(tmp_path)
    by_id = {e["id"]: e for e in load_reference()["entries"]}
    for ax, entry in zip(figures[f"{exp}.png"].axes, (f"{exp}_reference_dist", f"{exp}_reference_tts"),
                         strict=True):
        want = sorted((float(d["x"]), float(d["mean"]), float(d["std"]))
                      for d in by_id[entry]["data"] if 6 <= d["x"] <= 13)
        assert want and by_id[entry]["label"] in legend_texts(ax)
        drawn = ref_artists(ax, entry)
        (marks,) = [a for a in drawn if a in ax.lines and a.get_marker() == "s"]
        assert sorted(zip(marks.get_xdata(), marks.get_ydata(), strict=True)) == [w[:2] for w in want]
        (bars,) = [a for a in drawn if a in ax.collections]
        ends = sorted((float(s[0][0]), float(s[0][1]), float(s[1][1])) for s in bars.get_segments())
        assert np.allclose(ends, [(x, m - sd, m + sd) for x, m, sd in want])
        lo, hi = ax.get_ylim()
        assert all(lo <= m - sd and m + sd <= hi for _, m, sd in want)  # the bars lie inside the axes


def test_fig5_reports_the_reversal_times(tmp_path: Path) -> None:
    """A switching sweep's table gives each run's median reversal time and its missed reversals:
    a ring that follows each switch at once reverses in 0 s, one that never moves misses all three
    switches (each counted as its 15-s phase)."""
    for gamma in (0.0, 0.1):
        for seed in (1, 2):
            fake_run(tmp_path / "sweep" / f"{gamma}-{seed}", "fig5", gamma, seed, steps=6000,
                     switch_steps=1500)
    rows = {r["value"]: r for r in report(tmp_path / "sweep")["rows"]}
    assert rows[0.1]["reversal_s_mean"] == 0.0 and rows[0.1]["missed_reversals_mean"] == 0.0
    assert rows[0.0]["reversal_s_mean"] == 15.0 and rows[0.0]["missed_reversals_mean"] == 3.0
    md = (tmp_path / "sweep" / "report" / "summary.md").read_text()
    assert "reversal_s" in md and "missed_reversals" in md


def test_report_merges_a_summary_written_before_a_column(tmp_path: Path) -> None:
    """An earlier report without the reversal columns merges with new runs that have them."""
    for seed in (1, 2):
        fake_run(tmp_path / "a" / str(seed), "fig5", 0.0, seed, steps=6000, switch_steps=1500)
        fake_run(tmp_path / "b" / str(seed), "fig5", 0.1, seed, steps=6000, switch_steps=1500)
    report(tmp_path / "a", tmp_path / "kept")
    path = tmp_path / "kept" / "summary.csv"
    rows = list(csv.DictReader(open(path)))
    old = [c for c in rows[0] if not c.startswith(("reversal_s", "missed_reversals"))]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=old, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    main([str(tmp_path / "kept"), str(tmp_path / "b"), "--out", str(tmp_path / "merged")])
    merged = list(csv.DictReader(open(tmp_path / "merged" / "summary.csv")))
    assert [r["reversal_s_n"] for r in merged] == ["0", "2"]
    assert "| — |" in (tmp_path / "merged" / "summary.md").read_text()


def figure_texts(fig) -> str:
    """Every text of a figure: its suptitle, the axes' titles and the figure's free texts."""
    texts = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    texts += [ax.get_title(loc) for ax in fig.axes for loc in ("left", "center", "right")]
    return "\n".join([*texts, *(t.get_text() for t in fig.texts)])


#: what each figure says of the runs: ours (fake runs of 70 s, 2 per value), the reference's
#: (sims/data/reference.yaml's protocols), the paper's
PROTOCOLS = {
    "fig2": {"fig2a.png": ["ours: 6 runs (2 per value) × 70 s", "paper: 5 per value × 1200 s"],
             "fig2b.png": ["ours: 6 runs × 70 s", "paper: 5 per value × 1200 s"]},
    "fig4": {"fig4a.png": ["ours: 6 runs (2 per value) × 70 s", "reference: 3 seeds × 1200 s",
                           "paper: 5 per value × 1800 s"],
             "fig4b.png": ["ours: 2 runs × 70 s", "reference: 3 seeds × 1200 s",
                           "paper: 5 per value × 1800 s"]},
    "fig5": {"fig5a.png": ["ours: 6 runs (2 per value) × 70 s", "paper: 5 per value × 1800 s"],
             "fig5b.png": ["ours: 2 runs × 70 s", "reference: 3 seeds × 1200 s",
                           "paper: 5 per value × 1800 s"]},
    "fig6a": {"fig6a.png": ["ours: 4 runs (2 per value) × 70 s", "reference: 20 seeds × 600 s",
                            "paper: 20 per value × 600 s"]},
    "fig6b": {"fig6b.png": ["ours: 4 runs (2 per value) × 70 s",
                            "reference: 600-s runs, seeds 1-20 for m <= 20, 1-5 for larger m",
                            "paper: 20 per value × 600 s"]},
}


@pytest.mark.parametrize("exp", sorted(PROTOCOLS))
def test_each_figure_names_the_runs_beside_the_references(tmp_path: Path, exp: str,
                                                         figures: dict) -> None:
    """Every figure says how many runs of how long it shows, beside the reference's and the
    paper's protocol (a quick sweep is not read as the paper's)."""
    n = 0
    for i, gamma in enumerate((0.0, 0.01, 0.1) if exp in ("fig2", "fig4", "fig5") else (0.003,) * 2):
        for seed in (1, 2):
            fake_run(tmp_path / str(n), exp, gamma, seed, steps=7000,
                     segments=13 if exp != "fig6b" else 6 + 4 * i,
                     connections=(0, 13)[i] if exp == "fig6a" else None)
            n += 1
    report(tmp_path)
    assert set(figures) == set(PROTOCOLS[exp])
    for name, want in PROTOCOLS[exp].items():
        text = figure_texts(figures[name])
        for part in want:
            assert part in text, (name, part, text)
        fig = figures[name]  # the title's lines fit the figure (not clipped at its edges)
        box = fig._suptitle.get_window_extent(fig._get_renderer())
        assert 0 <= box.x0 and box.x1 <= fig.bbox.width, (name, box, fig._suptitle.get_text())
