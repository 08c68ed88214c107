"""The figures of a sweep: panels over the swept value (mean ± std), panels over time, the
trajectories of Fig. 2b, each with the reference numbers that belong to it. matplotlib is
imported where a figure is drawn (the package imports without it)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sims import metrics as M

from .data import PAPER_PROTOCOL, Run
from .stats import _direction, _param_value, _run_direction


def _errorbar(ax, rows, col: str, label: str, log_x: bool) -> None:
    x = np.array([r["value"] for r in rows])
    m = np.array([r[f"{col}_mean"] for r in rows])
    s = np.array([r[f"{col}_std"] for r in rows])
    ax.errorbar(x, m, yerr=s, marker="o", capsize=3, label=label)
    if log_x and np.any(x > 0):
        pos = x[x > 0]
        ax.set_xscale("symlog", linthresh=float(pos.min()))
        ax.set_xticks(x, [f"{v:g}" for v in x], rotation=45 if x.size > 4 else 0)
        ax.minorticks_off()
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)


def _span(values: Sequence[float], unit: str = "") -> str:
    lo, hi = min(values), max(values)
    return f"{lo:g}{unit}" if math.isclose(lo, hi) else f"{lo:g}–{hi:g}{unit}"


def _seeds(seeds: Any) -> str:
    return f"{len(seeds)}" if isinstance(seeds, (list, tuple)) else str(seeds)


def protocol_line(fig: str, runs: Sequence[Run], rows: Sequence[Mapping[str, Any]] = (),
                  refs: Sequence[Mapping[str, Any]] = ()) -> str:
    """How long and how many our runs were beside the reference's and the paper's, e.g.
    "ours: 4 runs (2 per value) × 90 s; reference: 3 seeds × 1200 s; paper: 5 per value × 1800 s".

    Ours from the runs' simulated seconds (rows of an earlier summary add their n, duration
    unknown); the reference's from the ``protocol`` of the entries ``refs`` (sims/data/reference.yaml,
    the authors' simulation); the paper's from :data:`sims.report.data.PAPER_PROTOCOL` of ``fig`` ("fig4a" → fig4)."""
    n = sum(int(r.get("n", 0)) for r in rows) if rows else len(runs)
    per = [int(r["n"]) for r in rows if "n" in r]
    secs = [float(r.metrics["sim_seconds"]) for r in runs if r.metrics.get("sim_seconds") is not None]
    ours = f"ours: {n} run{'s' if n != 1 else ''}"
    if per and len(per) > 1:
        ours += f" ({_span(per)} per value)"
    ours += f" × {_span([round(x) for x in secs], ' s')}" if secs else " (duration not in the summary)"
    parts = [ours]
    protos = {(float(e["protocol"]["duration_s"]), _seeds(e["protocol"]["seeds"]))
              for e in refs if e["source"] != "paper"}  # the paper's: below
    if protos:
        parts.append("reference: " + ", ".join(f"{seeds} seeds × {d:g} s" if seeds.isdigit()
                                                else f"{d:g}-s runs, seeds {seeds.split(' (')[0]}"
                                                for d, seeds in sorted(protos)))
    paper = PAPER_PROTOCOL.get(fig) or PAPER_PROTOCOL.get(fig[:-1])
    if paper:
        parts.append(f"paper: {paper[0]} per value × {paper[1]:g} s")
    return "; ".join(parts)


def _suptitle(fig: Any, title: str, protocol: str = "", fontsize: float | None = None) -> None:
    """``title`` over ``protocol`` as the figure's title, the protocol's parts (``"; "``-separated,
    :func:`protocol_line`) broken into lines that fit the figure's width."""
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties

    size = FontProperties(size=fontsize or rcParams["figure.titlesize"]).get_size_in_points()
    width = max(20, int(fig.get_figwidth() * 72 / (0.6 * size)))  # characters, conservatively
    lines: list[str] = []
    for part in protocol.split("; ") if protocol else ():
        if lines and len(lines[-1]) + 2 + len(part) <= width:
            lines[-1] += "; " + part
        else:
            lines.append(part)
    fig.suptitle("\n".join([title, *lines] if title else lines),
                 **({"fontsize": fontsize} if fontsize else {}))


def _draw_sweep_refs(ax: Any, entries: Sequence[Mapping[str, Any]], x_range: tuple[float, float],
                     sign: float = 1.0) -> int:
    """Draw the reference entries of a sweep panel whose x lies in ``x_range`` (the swept values'
    span; nothing is drawn outside it). ``points`` are drawn as v·D (D = 2k − 1 of the entry's k,
    v where k is null), times ``sign`` (the D of our runs); ``mean_std`` as it is (mean ± std
    of the reference's runs, like ours). Each artist's gid is the entry's id.
    Returns the number of artists drawn."""
    from matplotlib.transforms import offset_copy

    lo, hi = x_range
    inside = lambda x: lo <= float(x) <= hi  # noqa: E731
    drawn = 0
    for e in entries:
        data = e["data"]
        if e["kind"] == "points":
            pts = [(float(d["x"]), sign * _direction(d.get("k")) * float(v))
                   for d in data if inside(d["x"]) for v in d["values"]]
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, ls="none", marker="D", ms=5, mfc="none", color="k", alpha=0.8,
                        label=e["label"], gid=e["id"])
                drawn += 1
        elif e["kind"] == "mean_std":
            rows = [(float(d["x"]), float(d["mean"]), float(d["std"])) for d in data if inside(d["x"])]
            if rows:
                xs, means, stds = zip(*rows, strict=True)
                beside = offset_copy(ax.transData, fig=ax.figure, x=5, units="points")  # not over ours
                bars = ax.errorbar(xs, means, yerr=stds, ls="none", marker="s", ms=6, mfc="none",
                                   color="k", capsize=3, alpha=0.8, label=e["label"], transform=beside)
                for artist in (bars.lines[0], *bars.lines[1], *bars.lines[2]):
                    artist.set_gid(e["id"])
                # drawn through an offset transform, which autoscaling ignores: the bars' data limits
                ax.update_datalim([(x, m + s) for x, m, s in rows] + [(x, m - s) for x, m, s in rows])
                ax.autoscale_view()
                drawn += 1
        elif e["kind"] == "ranges":
            bars = [(float(d["x"]), *map(float, d["range"])) for d in data if inside(d["x"])]
            if bars:
                xs, lows, highs = zip(*bars, strict=True)
                ax.vlines(xs, lows, highs, colors="k", lw=6, alpha=0.25, label=e["label"],
                          gid=e["id"])
                drawn += 1
        elif e["kind"] == "vline" and inside(data["x"]):
            ax.axvline(float(data["x"]), color="k", ls=":", lw=1.2, label=e["label"], gid=e["id"])
            drawn += 1
    return drawn


def _sweep_figure(rows, panels, xlabel: str, title: str, path: Path, log_x: bool,
                  refs: Sequence[Mapping[str, Any]] = (), sign: float = 1.0,
                  protocol: str = "") -> Any:
    """The sweep's panels (mean ± std per swept value), each with the reference entries whose
    ``columns`` it shows; ``protocol`` (:func:`protocol_line`) is the title's second line.
    Returns the figure (already written to ``path``)."""
    from matplotlib.figure import Figure

    xs = [float(r["value"]) for r in rows if math.isfinite(float(r["value"]))]
    x_range = (min(xs), max(xs)) if xs else (math.inf, -math.inf)
    fig = Figure(figsize=(5 * len(panels), 3.6), layout="constrained")
    for i, group in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        for col, label in group:
            _errorbar(ax, rows, col, label, log_x)
        cols = {col for col, _ in group}
        drawn = _draw_sweep_refs(ax, [e for e in refs if cols & set(e.get("columns", ()))],
                                 x_range, sign)
        if len(group) > 1 or drawn:
            ax.legend(fontsize=7 if drawn else None)
            names = [label.rsplit(" (", 1) for _, label in group]
            units = {n[1] for n in names if len(n) == 2}
            if len(units) == 1 and all(len(n) == 2 for n in names):
                ax.set_ylabel(", ".join(n[0] for n in names) + f" ({units.pop()}")
            else:
                ax.set_ylabel(", ".join(label for _, label in group))
        ax.set_xlabel(xlabel)
    _suptitle(fig, title, protocol)
    fig.savefig(path, dpi=120)
    return fig


def _nearest(values: Sequence[float], want: float) -> float:
    """The swept value closest to ``want`` on a log scale (0 only where no other is swept)."""
    vals = sorted(set(values))
    nonzero = [v for v in vals if v > 0] or vals
    return min(nonzero, key=lambda v: abs(math.log(v / want)) if v > 0 else math.inf)


def _time_panel(runs: list[Run], rows: list[dict[str, Any]], key: str, want: float,
                window_s: float, title: str, path: Path, with_d: bool,
                refs: Sequence[Mapping[str, Any]]) -> str:
    """The panel over time of the first 3 runs at the swept value nearest ``want`` (over every
    row, runs and earlier summaries alike), with their :func:`protocol_line` beside the
    reference's (``refs``). Returns a note, or "" where the panel is complete."""
    best = _nearest([float(r["value"]) for r in rows], want)
    chosen = [r for r in runs if _param_value(r, key) == best][:3]
    if not chosen:
        return (f"{path.name} not redrawn: {key}={best:g} has its runs only in an earlier summary "
                f"(a panel over time needs the runs; a {path.name} already here is kept)")
    protocol = protocol_line(path.stem, chosen, refs=refs)
    return _time_figure(chosen, window_s, title, path, with_d, refs, protocol) or ""


def _draw_time_refs(ax: Any, entries: Sequence[Mapping[str, Any]], ts: Mapping[str, np.ndarray],
                    t_end: float, sign: float) -> int:
    """Draw the reference entries of a time figure within [0, ``t_end``]: ``guides`` at v·``sign``,
    ``after_switch`` after each switch of k in ``ts`` (one of the runs). Each artist's gid is the
    entry's id. Returns the number of artists drawn."""
    drawn = 0
    for e in entries:
        data = e["data"]
        if e["kind"] == "guides":
            segs = [(sign * float(g["v"]), float(g["from_s"]),
                     min(t_end, float(g["to_s"]) if g.get("to_s") is not None else t_end),
                     str(g.get("label", ""))) for g in data]
            segs = [sg for sg in segs if sg[1] < sg[2]]
            if segs:
                ys, a, b, _ = zip(*segs, strict=True)
                ax.hlines(ys, a, b, colors="k", linestyles="--", lw=1.2,
                          label=f"{e['label']}, read off its runs", gid=e["id"])
                for y, x0, _, text in segs:
                    ax.annotate(text, (x0, y), xytext=(2, 2), textcoords="offset points",
                                fontsize=7, va="bottom")
                drawn += 1
        elif e["kind"] == "after_switch" and "k" in ts and ts["k"].size > 1:
            k = np.asarray(ts["k"])
            dt = float(ts["dt"])
            idx = np.flatnonzero(np.diff(k) != 0) + 1
            t_sw = [float(i) * dt for i in idx]
            d_new = M.direction_signal(k[idx])
            lo, hi, then_v = float(data["from_s"]), float(data["to_s"]), data.get("then_v")
            spans = guides = 0
            for j, t0 in enumerate(t_sw):
                nxt = min(t_sw[j + 1] if j + 1 < len(t_sw) else t_end, t_end)
                if t0 + lo >= nxt:
                    continue
                ax.axvspan(t0 + lo, min(t0 + hi, nxt), color="0.5", alpha=0.25, lw=0,
                           label=(f"{e['label']}: reversal {lo:g}–{hi:g} s after a switch"
                                  if spans == 0 else "_nolegend_"), gid=e["id"])
                spans += 1
                if then_v is not None and t0 + hi < nxt:
                    ax.hlines(float(then_v) * float(d_new[j]), t0 + hi, nxt, colors="0.3",
                              linestyles="-.", lw=1.2,
                              label=(f"{e['label']}: then about {float(then_v):g} m/s the new way"
                                     if guides == 0 else "_nolegend_"), gid=e["id"])
                    guides += 1
            drawn += spans + guides
    return drawn


def _time_figure(runs: list[Run], window_s: float, title: str, path: Path, with_d: bool,
                 refs: Sequence[Mapping[str, Any]] = (), protocol: str = "") -> str | None:
    """v's trailing mean over ``window_s`` (:func:`sims.metrics.trailing_mean`, drawn from the
    first full window on) for each run, and D = 2k − 1; the reference entries of ``refs`` whose
    ``gamma`` is the runs' γ_S, within the runs' duration; ``protocol`` above the title.

    Returns:
        ``None``, or why the panel is empty (no run is as long as the window).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.add_subplot()
    empty = None
    longest = 0.0
    curves = 0
    for r in runs:
        ts = r.series()
        dt = float(ts["dt"])
        w = max(1, int(round(window_s / dt)))
        longest = max(longest, ts["v"].size * dt)
        if ts["v"].size < w:
            continue
        tm = M.trailing_mean(ts["v"], w)[w - 1:]
        t = (np.arange(tm.size) + w) * dt
        stride = max(1, tm.size // 3000)
        ax.plot(t[::stride], tm[::stride], lw=0.8, label=f"seed {r.get('seed')}")
        curves += 1
    if with_d and runs and "k" in runs[0].series():
        ts = runs[0].series()
        ax.step(ts["t"][::10], M.direction_signal(ts["k"])[::10], "k--", lw=0.8, where="post",
                label="D = 2k − 1")
    if curves == 0:
        empty = (f"{path.name} has no curve: its {window_s:g}-s window is longer than the runs "
                 f"({longest:g} s simulated); run the sweep for longer than {window_s:g} s")
        ax.text(0.5, 0.5, "no curve:\n" + empty.split(": ", 1)[1], transform=ax.transAxes,
                ha="center", va="center", wrap=True)
    g = runs[0].get("guidance.gamma") if runs else None
    drawn = 0
    if runs and g is not None:
        mine = [e for e in refs if math.isclose(float(e["gamma"]), float(g), rel_tol=1e-9)]
        if mine:
            drawn = _draw_time_refs(ax, mine, runs[0].series(), longest,
                                    _run_direction(runs[0]))
    ax.set_title(f"{title} (γ_S = {g})")
    if protocol:
        _suptitle(fig, "", protocol, fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"v, {M.trailing_label(window_s)} (m/s)")
    ax.axhline(0, color="gray", lw=0.5)
    if curves or with_d or drawn:
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    return empty


def _draw_arena(ax: Any, run: Run) -> None:
    """The run's walls and obstacles (grey), as its robot config built them, in the robot's frame."""
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    from sims.robots.arena import arena_boxes, arena_spec

    if run.get("robot.arena") is None:
        return
    spec = arena_spec(str(run.get("robot.arena")), float(run.get("robot.arena_size") or 10.0),
                      int(run.get("robot.n_obstacles") or 0), int(run.get("robot.obstacle_seed") or 0))
    for (cx, cy), (hx, hy), yaw, _ in arena_boxes(spec, (0.0, 0.0)):
        rot = Affine2D().rotate_around(cx, cy, yaw) + ax.transData
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.6", lw=0, transform=rot))


def _trajectories(runs: list[Run], path: Path) -> None:
    """Fig. 2b: one trajectory each at γ = 0, 0.01 and 0.1 (the first seed), with the sweep's
    :func:`protocol_line`."""
    from matplotlib.figure import Figure

    chosen = []
    for g in (0.0, 0.01, 0.1):
        rs = [r for r in runs if r.get("guidance.gamma") == g] or []
        if rs:
            chosen.append(min(rs, key=lambda r: r.get("seed") or 0))
    if not chosen:
        chosen = runs[:3]
    fig = Figure(figsize=(4 * len(chosen), 4), layout="constrained")
    for i, r in enumerate(chosen):
        ax = fig.add_subplot(1, len(chosen), i + 1)
        xy = r.series()["com_xy"]
        stride = max(1, xy.shape[0] // 20000)
        _draw_arena(ax, r)
        ax.plot(xy[::stride, 0], xy[::stride, 1], lw=0.5)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"γ = {r.get('guidance.gamma')}, seed {r.get('seed')}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    _suptitle(fig, "Fig. 2b: trajectories", protocol_line(path.stem, runs))
    fig.savefig(path, dpi=120)
