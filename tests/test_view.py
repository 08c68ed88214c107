"""What a user meets: TensorBoard's layout and HParams table, the figures, the CLI's messages.

The HParams table is read back through the TensorBoard HParams plugin's own HTTP API (what the
dashboard asks), over the event files of runs of different robots and experiments.
"""

from __future__ import annotations

import importlib.util
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sims import metrics as M
from sims.runner import cli as CLI
from sims.runner import config as C
from sims.runner.cli import GROUPS, ReportHint, _cfg_part, final_line, run
from sims.runner.recorder import (
    FINAL_TAG,
    HPARAM_COLUMNS,
    HPARAM_FIRST,
    METRIC_COLUMNS,
    Recorder,
    layout_for,
)
from sims.runner.recorder import tag as tb_tag

REPO = Path(__file__).resolve().parent.parent
FAST = ("duration=2", "progress=false", "log_every=10")


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    env["PYTHONPATH"] = f"{REPO}{os.pathsep}{env.get('PYTHONPATH', '')}"
    return subprocess.run([sys.executable, "-m", "sims.runner", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def hparams_api(logdir: Path) -> tuple[dict, dict]:
    """(experiment, session groups) as the HParams plugin serves them to the dashboard."""
    from tensorboard.backend.event_processing import data_provider
    from tensorboard.backend.event_processing import plugin_event_multiplexer as pem
    from tensorboard.plugins import base_plugin
    from tensorboard.plugins.hparams import hparams_plugin
    from werkzeug import Request
    from werkzeug.test import Client

    mux = pem.EventMultiplexer()
    mux.AddRunsFromDirectory(str(logdir))
    mux.Reload()
    ctx = base_plugin.TBContext(logdir=str(logdir), multiplexer=mux,
                                data_provider=data_provider.MultiplexerDataProvider(mux, str(logdir)))
    apps = hparams_plugin.HParamsPlugin(ctx).get_plugin_apps()

    def app(environ, start_response):
        return apps[Request(environ).path](environ, start_response)

    client = Client(app)
    exp = json.loads(client.post("/experiment", json={"experimentName": ""}).get_data())
    statuses = ["STATUS_UNKNOWN", "STATUS_SUCCESS", "STATUS_FAILURE", "STATUS_RUNNING"]
    groups = json.loads(client.post("/session_groups", json={
        "experimentName": "", "allowedStatuses": statuses, "colParams": [], "startIndex": 0,
        "sliceSize": 100}).get_data())
    return exp, groups


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> Path:
    """A ring (cross-motor k switched) and a wheeled robot (pairwise) under one log dir."""
    from hydra import compose, initialize_config_dir  # robot=fake_*: registered by conftest

    root = tmp_path_factory.mktemp("logs")
    for name, overrides in (
        ("ring", ("robot=fake_ring", "teacher=cross_motor", "teacher.switch_every=50",
                  "experiment_name=fig5", "guidance.gamma=0.003", "figure_every=2")),
        ("wheeled", ("robot=fake_wheeled", "controller=sox", "teacher=pairwise",
                     "experiment_name=fig2", "guidance.gamma=0.01", "figure_every=1")),
    ):
        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
            cfg = compose(config_name="config", overrides=[*overrides, *FAST])
        run(cfg, root / name)
    return root


def test_hparams_one_column_set_across_robots_and_experiments(two_runs: Path) -> None:
    exp, groups = hparams_api(two_runs)
    names = [h["name"] for h in exp["hparamInfos"]]  # the tab's order: HPARAM_FIRST, then by name
    assert names == [*HPARAM_FIRST, *sorted(set(HPARAM_COLUMNS) - set(HPARAM_FIRST))]
    assert [m["name"]["tag"] for m in exp["metricInfos"]] == [FINAL_TAG + k for k in METRIC_COLUMNS]
    assert not {"batch_index", "batch_size", "seed", "control_dt"} & {
        m["displayName"] for m in exp["metricInfos"]}
    rows = {g["name"]: g for g in groups["sessionGroups"]}
    assert set(rows) == {"ring/tb", "wheeled/tb"}
    ring, wheeled = rows["ring/tb"]["hparams"], rows["wheeled/tb"]["hparams"]
    assert ring["experiment"] == "fig5" and wheeled["experiment"] == "fig2"
    # k switches: k_sequence and switch_every are in force, the fixed k is empty
    assert ring["k_sequence"] == "0,1" and ring["switch_every"] == "50" and "k" not in ring
    assert ring["segments"] == "4" and "segments" not in wheeled  # empty cell, same column
    # integers as integers: the dashboard prints a number with five digits (7 -> "7.0000"),
    # so the integer columns are the integer's string; γ stays a number (its axis is continuous)
    types = {h["name"]: h["type"] for h in exp["hparamInfos"]}
    for row in (ring, wheeled):
        for k, v in row.items():
            assert (types[k] == "DATA_TYPE_FLOAT64") == (HPARAM_COLUMNS[k] is float), k
            if HPARAM_COLUMNS[k] is int:
                assert isinstance(v, str) and v == str(int(v)), (k, v)
    assert ring["seed"] == "0" and wheeled["gamma"] == pytest.approx(0.01)
    values = {name: {m["name"]["tag"][len(FINAL_TAG):]: m["value"] for m in g["sessions"][0]["metricValues"]}
              for name, g in rows.items()}
    ring_m = json.loads((two_runs / "ring" / "metrics.json").read_text())
    assert values["ring/tb"]["rho_vk"] == pytest.approx(ring_m["rho_vk"], abs=1e-6)
    assert "area_coverage" in values["wheeled/tb"] and "area_coverage" not in values["ring/tb"]


def test_tensorboard_tags_layout_and_images(two_runs: Path) -> None:
    layout = layout_for("fakerobot")  # the fake robots' kind (conftest.FakeRobot)
    layout_tags = {t for cat in layout.values() for chart in cat.values() for t in chart[1]}
    for name in ("ring", "wheeled"):
        acc = EventAccumulator(str(two_runs / name / "tb"), size_guidance={"scalars": 0, "images": 0})
        acc.Reload()
        tags = acc.Tags()
        assert not [t for t in tags["scalars"] if t.startswith("hparam/")]
        live = {t for t in tags["scalars"] if not t.startswith(FINAL_TAG)}
        shown = {t for t in live if t.split("/")[0] in ("behaviour", "motion", "guidance")}
        assert shown <= layout_tags, shown - layout_tags
        assert "behaviour/1_velocity_fakerobot" in live  # the loop names the robot kind
        # one image per figure step, also where the last figure step is the end of the run
        for tag in ("learning/C", "motion/trajectory"):
            steps = [e.step for e in acc.Images(tag)]
            assert len(steps) == len(set(steps)) and steps[-1] == 200, (tag, steps)
        # the one windowed mean: the logged value at each dump is the trailing mean there
        v = np.load(two_runs / name / "timeseries.npz")["v"]
        for key, window_s in M.WINDOWS_S.items():
            ev = acc.Scalars(f"motion/v_trailing_{key}_fakerobot")
            want = M.trailing_mean(v, int(round(window_s / 0.01)))[[e.step - 1 for e in ev]]
            np.testing.assert_allclose([e.value for e in ev], want, rtol=1e-5, atol=1e-7)


def test_trailing_mean_is_the_one_window() -> None:
    v = np.arange(10.0)
    np.testing.assert_allclose(M.trailing_mean(v, 3), [0, 0.5, 1, 2, 3, 4, 5, 6, 7, 8])
    for end in (1, 2, 5, 10):
        assert M.window_mean(v, end, 3) == pytest.approx(M.trailing_mean(v, 3)[end - 1])
    assert M.trailing_label(10.0) == "10-s trailing mean"
    with pytest.raises(ValueError, match="window"):
        M.trailing_mean(v, 0)


def test_help_names_the_app_groups_and_examples(tmp_path: Path) -> None:
    r = cli("--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert out.startswith("gso-run: ") and "powered by Hydra" not in out
    for group in GROUPS:
        assert f"\n  {group} " in out
    robots = ", ".join(sorted(f.stem for f in (REPO / "conf" / "robot").glob("*.yaml")))
    assert "armband" in robots and robots in out and "schema/" not in out
    assert "== Examples ==" in out and "gso-run -m experiment=fig4_quick" in out
    for noise in ("pybullet build time", "argv[0]"):
        assert noise not in out + r.stderr


def test_cfg_is_resolved_and_errors_have_no_hydra_hint(tmp_path: Path) -> None:
    r = cli("--cfg", "job", "experiment=fig4", "guidance.gamma=0.003", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "gamma_teach: 0.003" in r.stdout and "${" not in r.stdout
    r = cli("+guidance.gama=0.01", cwd=tmp_path)
    assert r.returncode == 1
    assert "unknown key guidance.gama" in r.stderr and "HYDRA_FULL_ERROR" not in r.stderr


def test_teacher_k_with_switch_every_is_refused(tmp_path: Path, compose_cfg) -> None:
    cfg = compose_cfg("experiment=fig5", hydra=False)
    with pytest.raises(C.ConfigError, match=r"teacher.k=1 has no effect with teacher.switch_every"):
        C.check_overrides(compose_cfg("experiment=fig5", "teacher.k=1", hydra=False),
                          ["experiment=fig5", "teacher.k=1"])
    C.check_overrides(cfg, ["experiment=fig5"])  # the experiment's own k: not refused
    C.check_overrides(compose_cfg("teacher.k=-1", hydra=False), ["teacher.k=-1"])  # fixed k
    r = cli("experiment=fig5", "teacher.k=1", "duration=1", f"hydra.run.dir={tmp_path / 'r'}",
            cwd=tmp_path)
    assert r.returncode == 1 and "k follows teacher.k_sequence=[0, 1]" in r.stderr
    assert not (tmp_path / "r").exists()


def test_sweep_job_names_say_the_parameters() -> None:
    name = C._gso_job_name
    assert name(3, "experiment=fig4_quick,guidance.gamma=0.003,seed=2") == "seed=2,gamma=0.003"
    # the seed (then γ) first: TensorBoard's run list cuts a long name at its end
    assert name(3, "duration=0.5,experiment=fig4_quick,figure_every=0,guidance.gamma=0.01,seed=1") \
        == "seed=1,gamma=0.01,duration=0.5,figure_every=0"
    assert name(3, "resume=true,robot.segments=13,teacher.connections=4") == "segments=13,connections=4"
    assert name(5, "") == "5" and name(0, "experiment=fig4") == "0"
    assert name(1, "+robot.mesh=a/b") == "mesh=a_b"


def test_final_line_and_report_hint(capsys) -> None:
    m = {"status": "completed", "sim_seconds": 20.0, "mean_v": 0.123456, "mean_abs_v": 0.5,
         "rho_vk": None, "area_coverage": 1.23456}
    assert final_line(m) == ("gso-run: completed, 20 s simulated: v = +0.123 m/s, |v| = 0.500 m/s, "
                             "ρ(v,k) = n/a, coverage = 1.23 %")
    assert "(robot 0 of 3)" in final_line(m, 3)
    ReportHint().on_multirun_end(OmegaConf.create({"hydra": {"sweep": {"dir": "multirun/x/1"}}}))
    # the sweep's one TensorBoard command (its jobs print none), then the report command
    assert capsys.readouterr().out.strip().splitlines()[-2:] == [
        "Open TensorBoard: tensorboard --logdir multirun/x/1",
        "Sweep done. Report: gso-report multirun/x/1"]


def test_cfg_part() -> None:
    """``--cfg job``/``all`` gets ``--resolve``; ``--cfg hydra`` cannot be resolved on its own."""
    assert _cfg_part(["--cfg", "job", "experiment=fig4"]) == "job"
    assert _cfg_part(["-c", "all"]) == "all" and _cfg_part(["--cfg=hydra"]) == "hydra"
    assert _cfg_part(["experiment=fig4"]) is None and _cfg_part(["--cfg"]) is None


def test_behaviour_group_sorts_velocity_rho_coverage(two_runs: Path) -> None:
    """TensorBoard sorts a group's charts by name: the README's order, v, ρ(v, k), coverage."""
    behaviour = set()
    for name in ("ring", "wheeled"):
        acc = EventAccumulator(str(two_runs / name / "tb"), size_guidance={"scalars": 0})
        acc.Reload()
        behaviour |= {t for t in acc.Tags()["scalars"] if t.startswith("behaviour/")}
    assert sorted(behaviour) == [tb_tag("behaviour/velocity", "fakerobot"), tb_tag("behaviour/rho_vk"),
                                 tb_tag("behaviour/area_coverage")]
    assert [t.split("/")[1].split("_", 1)[1] for t in sorted(behaviour)] == [
        "velocity_fakerobot", "rho_vk", "area_coverage"]
    # the Custom Scalars layout lists its charts in the same order, its own tags
    charts = list(layout_for("fakerobot")["behaviour and guidance"].values())
    assert [c[1][0] for c in charts[:3]] == sorted(behaviour)


def test_velocity_chart_per_robot_kind(tmp_path: Path) -> None:
    """Runs of two robot kinds under one log dir: a velocity chart (and axis) each, in the
    Scalars and Time Series dashboards (one tag per kind) and in Custom Scalars (the merged
    layout as the plugin serves it)."""
    from tensorboard.backend.event_processing import data_provider
    from tensorboard.backend.event_processing import plugin_event_multiplexer as pem
    from tensorboard.plugins import base_plugin
    from tensorboard.plugins.custom_scalar.custom_scalars_plugin import CustomScalarsPlugin

    for kind, v in (("armband", 0.1), ("twowheeled", 2.0)):
        with Recorder(tmp_path / kind / "tb", step_seconds=0.01, robot=kind) as rec:
            for step in (10, 20):
                rec.record("behaviour/velocity", v)
                rec.record("motion/v_trailing_10s", v)
                rec.record("guidance/gamma", 0.003)
                rec.dump(step)
    tags = {}
    for kind in ("armband", "twowheeled"):
        acc = EventAccumulator(str(tmp_path / kind / "tb"), size_guidance={"scalars": 0})
        acc.Reload()
        tags[kind] = set(acc.Tags()["scalars"])
    assert tags["armband"] == {"behaviour/1_velocity_armband", "motion/v_trailing_10s_armband",
                               "guidance/gamma"}
    assert tags["twowheeled"] - tags["armband"] == {"behaviour/1_velocity_twowheeled",
                                                     "motion/v_trailing_10s_twowheeled"}
    mux = pem.EventMultiplexer()
    mux.AddRunsFromDirectory(str(tmp_path))
    mux.Reload()
    ctx = base_plugin.TBContext(logdir=str(tmp_path), multiplexer=mux,
                                data_provider=data_provider.MultiplexerDataProvider(mux, str(tmp_path)))
    plugin = CustomScalarsPlugin(ctx)
    from tensorboard import context as tb_context

    merged = json.loads(plugin.layout_impl(tb_context.RequestContext(), ""))
    cats = {c["title"]: c["chart"] for c in merged["category"]}
    velocity = [c for c in cats["behaviour and guidance"] if c["title"].startswith("velocity")]
    assert len(velocity) == 2, velocity
    for chart, kind in zip(velocity, ("armband", "twowheeled"), strict=True):
        assert kind in chart["title"]
        regexes = chart["multiline"]["tag"]
        assert all(t.endswith("_" + kind) for t in regexes), regexes
        other = "twowheeled" if kind == "armband" else "armband"
        assert not any(re_match(r, t) for r in regexes for t in tags[other] - tags[kind])


def re_match(regex: str, tag_name: str) -> bool:
    import re

    return re.search(regex, tag_name) is not None


def test_hparams_integers_as_integer_strings(tmp_path: Path) -> None:
    with Recorder(tmp_path, step_seconds=0.01) as rec:
        rec.hparams({"seed": 7.0, "k": -1, "gamma": 0.003, "duration": 20.0}, {"mean_v": 0.1})
        with pytest.raises(ValueError, match=r"hparams seed=7.5 .*whole number"):
            rec.hparams({"seed": 7.5}, {})
    exp, groups = hparams_api(tmp_path)
    row = groups["sessionGroups"][0]["hparams"]
    assert row["seed"] == "7" and row["k"] == "-1"
    assert row["gamma"] == pytest.approx(0.003) and row["duration"] == 20.0


def test_sweep_job_prints_no_tensorboard_command_of_its_own(compose_cfg, tmp_path: Path,
                                                             capsys) -> None:
    cfg = compose_cfg("robot=fake_ring", "duration=0.2", "progress=false", "figure_every=0",
                      hydra=False)
    run(cfg, tmp_path / "single")
    assert f"Open TensorBoard: tensorboard --logdir {tmp_path / 'single'}" in capsys.readouterr().out
    run(cfg, tmp_path / "job", sweep_job=True)
    out = capsys.readouterr().out
    assert "Open TensorBoard" not in out and f"TensorBoard logs: {tmp_path / 'job'}/tb" in out


def test_report_hint_waits_for_rays_forwarded_output(monkeypatch, capsys) -> None:
    """Ray prints its jobs' lines from a thread of this process, after the launcher returned:
    the sweep's last lines wait for them (here a thread that writes 0.3 s late)."""
    import threading
    import types

    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(is_initialized=lambda: True))

    def late_job_line() -> None:
        import time

        time.sleep(0.3)
        print("(_run_job pid=1) gso-run: completed", file=sys.stdout, flush=True)

    t = threading.Thread(target=late_job_line)
    t.start()
    ReportHint(quiet_s=0.6, max_wait_s=5).on_multirun_end(
        OmegaConf.create({"hydra": {"sweep": {"dir": "multirun/x/1"}}}))
    t.join()
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "(_run_job pid=1) gso-run: completed"
    assert lines[-1] == "Sweep done. Report: gso-report multirun/x/1"


def test_ray_output_plain_where_stdout_is_no_terminal(monkeypatch) -> None:
    for key in ("RAY_COLOR_PREFIX", "RAY_DEDUP_LOGS"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(sys, "stdout", io.StringIO())  # a redirected stdout: not a tty
    CLI._ray_plain_output()
    assert os.environ["RAY_COLOR_PREFIX"] == "0" and os.environ["RAY_DEDUP_LOGS"] == "0"
    monkeypatch.setenv("RAY_COLOR_PREFIX", "1")  # the user's own setting is kept
    CLI._ray_plain_output()
    assert os.environ["RAY_COLOR_PREFIX"] == "1"


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None,
                    reason="hydra-ray-launcher not installed (pip install gso-torch[ray])")
def test_ray_sweep_log_is_plain_and_ends_with_the_summary(tmp_path: Path) -> None:
    """A Ray sweep with its output redirected (as ``gso-run -m ... > log``): no colour codes, every
    job's lines (none folded into "[repeated 2x]"), and the sweep's lines last."""
    sweep = tmp_path / "sweep"
    r = cli("-m", "experiment=fig4_quick", "duration=0.3", "progress=false", "figure_every=0",
            "guidance.gamma=0.01", "seed=1,2", "hydra/launcher=ray_local", f"hydra.sweep.dir={sweep}",
            "hydra.launcher.ray.init.num_cpus=2", "+hydra.launcher.ray.init.include_dashboard=false",
            cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout
    assert "\x1b[" not in out + r.stderr and "repeated" not in out
    assert out.count("gso-run: completed") == 2 and out.count("Open TensorBoard") == 1
    assert out.strip().splitlines()[-2:] == [f"Open TensorBoard: tensorboard --logdir {sweep}",
                                             f"Sweep done. Report: gso-report {sweep}"]
    assert {p.name for p in sweep.iterdir() if p.is_dir()} == {
        "seed=1,gamma=0.01,duration=0.3,figure_every=0", "seed=2,gamma=0.01,duration=0.3,figure_every=0"}
