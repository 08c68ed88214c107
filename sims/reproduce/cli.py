"""``gso-reproduce``: every figure of the paper at its size, on all cores, in one command.

    gso-reproduce                          # everything, the paper's size
    gso-reproduce --write-docs             # the same, reports into docs/reproduction/ (make reproduce)
    gso-reproduce --figures fig4,fig6a     # some figures
    gso-reproduce --scale 0.1              # a quick look: fewer seeds, shorter runs
    gso-reproduce --estimate               # calibrate here, print the predicted wall time
    gso-reproduce --dry-run                # the plan, nothing run

Each run is a ``gso-run`` process (a batch of up to ``--max-batch`` seeds of one sweep value),
scheduled longest first by its measured cost on ``--jobs`` workers (default: the machine's
cores); the output tree is ``<out>/<figure>/<task>/`` (``--out``, default
``outputs/reproduce``, or ``outputs/reproduce_scale<s>`` for a scale below 1). A rerun of the same
command after Ctrl-C or a kill keeps the finished runs and continues the others from their
checkpoints. At the end ``gso-report`` writes each complete figure's summary, figure panels and
table into ``--docs`` (default ``<out>/docs``; docs/reproduction/ itself only with
``--write-docs``), with an index ``reproduce.md``: what ran, how long, each figure's table.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any

from . import calibrate as cal
from .plan import (
    DOCS_DIRS,
    FIGURE_ENGINES,
    FIGURES,
    PlanError,
    Task,
    build_plan,
    check_scale,
    engine_differences,
    parse_figures,
    task_dir,
)
from .schedule import GsoRun, Handle, Progress, pid_alive, run_state, schedule
from .verdicts import verdict_table

__all__ = ["main", "run_plan", "REPO_DOCS"]

#: The repository's docs/reproduction/ (``--write-docs``).
REPO_DOCS = Path(__file__).resolve().parents[2] / "docs" / "reproduction"

#: Keys the plan sets itself: ``--set`` may not give them.
_PLANNED = ("experiment", "seed", "batch_size", "duration", "resume", "hydra", "progress",
            "robot.lane_offset", "guidance.gamma", "teacher.connections", "robot.segments",
            "robot.threads", "workers")

_LOCK = ".gso-reproduce.lock"


def _fail(msg: str, code: int = 1) -> None:
    print(msg, file=sys.stderr)
    raise SystemExit(code)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gso-reproduce", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="docs/reproduction/README.md, section 'One command'")
    p.add_argument("--figures", default=None,
                   help=f"comma-separated, of {', '.join(FIGURES)} (default: all)")
    p.add_argument("--scale", default="1",
                   help="(0, 1]: 1 the paper's size; 0.1 a tenth of the seeds and of each run's "
                        "duration (never shorter than the figure's quick variant)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="runs at a time (default: the machine's cores)")
    p.add_argument("--max-batch", type=int, default=10,
                   help="the most seeds one run (process) holds (default 10)")
    p.add_argument("--out", default=None,
                   help="output tree (default outputs/reproduce, outputs/reproduce_scale<s> below 1)")
    p.add_argument("--docs", default=None, help="where the reports go (default <out>/docs)")
    p.add_argument("--write-docs", action="store_true",
                   help="write the reports into docs/reproduction/ itself (scale 1 only)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a gso-run override for every run (e.g. robot.engine=mujoco); repeatable")
    p.add_argument("--estimate", action="store_true",
                   help="calibrate on this machine, print the predicted wall time, run nothing else")
    p.add_argument("--dry-run", action="store_true", help="print the plan, run nothing")
    p.add_argument("--calibration-seconds", type=float, default=5.0,
                   help="simulated seconds of each short calibration run (default 5)")
    p.add_argument("--rolling-seconds", type=float, default=70.0,
                   help="simulated seconds of each engine's rolling calibration run, guided, "
                        f"timed over its last {cal.ROLLING_WINDOW:g} s (default 70; 0: none, "
                        "the short runs alone)")
    p.add_argument("--recalibrate", action="store_true",
                   help="measure the cost factors again (default: reuse <out>/calibration.json)")
    return p


def _scale(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if value != value:
        raise PlanError(f"gso-reproduce: invalid value --scale={text}; allowed: a number in (0, 1]")
    return check_scale(value)


def _check_sets(sets: list[str]) -> tuple[str, ...]:
    for s in sets:
        key, eq, _ = s.partition("=")
        key = key.lstrip("+~")
        if not eq or not key:
            raise PlanError(f"gso-reproduce: invalid --set {s!r}; allowed: KEY=VALUE, a gso-run "
                            "override (e.g. --set robot.engine=mujoco)")
        if key == "hydra" or key.startswith("hydra.") or key in _PLANNED:
            raise PlanError(f"gso-reproduce: --set {key}=... is the plan's own key; allowed: any "
                            f"gso-run key but {', '.join(_PLANNED)} (use --figures / --scale)")
    return tuple(sets)


def _check_runs(tasks: list[Task]) -> None:
    """gso-run's own preflight on each figure's first run: a bad --set is one line, here."""
    from sims.runner import config as _config
    from sims.runner import preflight
    from sims.runner.cli import config_dir

    seen: set[str] = set()
    for t in tasks:
        if t.figure in seen:
            continue
        seen.add(t.figure)
        try:
            preflight.check_command_line(list(t.overrides), config_dir())
        except _config.ConfigError as e:
            raise PlanError(f"gso-reproduce: {t.figure}: {str(e).removeprefix('gso-run: ')}") from None


def _default_out(scale: float) -> Path:
    return Path("outputs/reproduce" if scale == 1 else f"outputs/reproduce_scale{scale:g}")


def engine_lines(figures: list[str] | tuple[str, ...]) -> list[str]:
    """Each figure's engine: its overrides and why (:data:`sims.reproduce.plan.FIGURE_ENGINES`)."""
    return [f"{fig} engine: {FIGURE_ENGINES[fig].describe()}" for fig in figures]


def check_runs_on_disk(tasks: list[Task], out: Path, states: dict[Task, str]) -> None:
    """Refuse to keep or resume runs on disk made with another engine or ``--set`` than the plan's.

    Raises:
        PlanError: One line naming the first such run, what differs and how many there are.
    """
    bad = [(t, d) for t in tasks if states[t] != "new"
           for d in [engine_differences(t, task_dir(out, t))] if d]
    if bad:
        t, diff = bad[0]
        more = f" (and {len(bad) - 1} more runs)" if len(bad) > 1 else ""
        raise PlanError(f"gso-reproduce: {task_dir(out, t)} was run with another engine or --set "
                        f"than the plan's ({'; '.join(diff)}){more}; allowed: the same --set and "
                        "figure engines as those runs, or another --out")


def _print_plan(tasks: list[Task], out: Path, states: dict[Task, str],
                factors: dict[str, cal.Factor]) -> None:
    print(f"plan: {len(tasks)} runs (processes), {sum(t.robots for t in tasks)} robots, "
          f"{sum(t.robot_seconds for t in tasks) / 3600:.1f} robot-hours, into {out}")
    for fig in dict.fromkeys(t.figure for t in tasks):
        ts = [t for t in tasks if t.figure == fig]
        n = {s: sum(states[t] == s for t in ts) for s in ("done", "partial", "new")}
        print(f"{fig}: {len(ts)} runs, {sum(t.robots for t in ts)} robots × {ts[0].duration:g} s "
              f"({sum(t.robot_seconds for t in ts) / 3600:.1f} robot-h; {n['done']} done, "
              f"{n['partial']} to resume, {n['new']} new)")
        print(f"  {engine_lines([fig])[0]}")
        for t in ts:
            pred = f"{cal.predict(t, factors):8.0f} s" if t.cost_class in factors else "       ? s"
            print(f"  {states[t]:7s} {pred}  {t.name:32s} [{t.cost_class}]")


def _lock(out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    f = out / _LOCK
    if f.is_file():
        try:
            pid = int(f.read_text().split()[0])
        except (ValueError, IndexError):
            pid = -1
        if pid > 0 and pid != os.getpid() and pid_alive(pid):
            raise PlanError(f"gso-reproduce: another gso-reproduce (pid {pid}) is running on "
                            f"--out={out}; wait for it or choose another --out")
    f.write_text(f"{os.getpid()}\n")
    return f


def _calibrate(tasks: list[Task], out: Path, jobs: int, seconds: float, recalibrate: bool,
               start: Callable[[Task], Handle] | None = None,
               rolling_seconds: float = 70.0, *,
               clock: Callable[[], float] = time.monotonic,
               sleep: Callable[[float], None] = time.sleep) -> dict[str, cal.Factor]:
    """The cost factors of every class of ``tasks``: the cached ones, the others measured by a
    short run each (``start``, ``clock``, ``sleep``: the runs and the timer, injectable)."""
    factors = {} if recalibrate else cal.load_cache(out)
    need = cal.missing_classes(tasks, factors)
    if not need:
        return factors
    ctasks = [t for t in cal.calibration_tasks(tasks, seconds, rolling_seconds)
              if t.cost_class in need]
    runner = GsoRun(out, resume=False)
    dirs = {t.cost_class: task_dir(out, t) for t in ctasks}
    for d in dirs.values():
        if d.exists():
            import shutil

            shutil.rmtree(d)
    rolling = [t for t in ctasks if t.duration > seconds]
    print(f"gso-reproduce: calibrating {len(ctasks)} kind(s) of run on {jobs} worker(s), "
          f"{seconds:g} simulated s each" + (f", {len(rolling)} of them rolling (guided, "
          f"{rolling[0].duration:g} s, timed over the last {cal.ROLLING_WINDOW:g} s)"
          if rolling else "") + " ...", flush=True)
    t0 = clock()
    results = schedule(ctasks, jobs, start or runner, cost=lambda t: t.robot_seconds * _size(t),
                       clock=clock, sleep=sleep)
    try:
        new = cal.factors_from_runs(results, dirs, seconds, cal.ROLLING_WINDOW)
    except RuntimeError as e:
        bad = [r for r in results if r.returncode != 0]
        hint = f" (log: {runner.log_file(bad[0].task)})" if bad else ""
        raise PlanError(f"{e}{hint}") from None
    cal.save_cache(out, new, jobs, seconds)
    cpu = sum(r.cpu or 0.0 for r in results)
    print(f"gso-reproduce: calibrated in {clock() - t0:.0f} s wall, {cpu:.0f} CPU-s", flush=True)
    return factors | new


def _size(t: Task) -> float:
    """A calibration run's guessed relative cost (its order only): plates per ring."""
    for part in t.cost_class.split():
        if part.startswith("m="):
            return float(part[2:])
    return 1.0


def _index_sections(text: str) -> dict[str, list[str]]:
    """The figures' sections (``## <figure>`` to the next) of an index ``reproduce.md``."""
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in text.splitlines():
        if line.startswith("## "):
            current = sections.setdefault(line[3:].strip(), [])
        if current is not None:
            current.append(line)
    return sections


def _report(tasks: list[Task], out: Path, docs: Path, ran: tuple[int, float] | None) -> list[str]:
    """Each complete figure's report into ``docs``; an index ``reproduce.md`` (``ran``: the runs
    this invocation ran and their wall seconds; None: it ran none). Returns notes.

    The index's sections of the figures this invocation did not plan (``--figures``) are kept
    from the index already in ``docs``, so that reproducing one figure leaves the others' there.
    """
    from sims.report import report

    figures = tuple(dict.fromkeys(t.figure for t in tasks))
    path = docs / "reproduce.md"
    kept = {f: lines for f, lines in
            (_index_sections(path.read_text()) if path.is_file() else {}).items()
            if f in FIGURES and f not in figures}
    stamp = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    header = (f"Written {stamp}: {', '.join(figures)} from the runs under `{out}`"
              + (f"; this invocation ran {ran[0]} of its {len(tasks)} runs in "
                 f"{ran[1] / 60:.1f} min wall" if ran else "") + "."
              + (f" Kept from the index written before: "
                 f"{', '.join(f for f in FIGURES if f in kept)}." if kept else ""))
    index = ["# The reproduction's results (gso-reproduce)", "", header,
             "Each figure's table is `summary.md` of `gso-report` over its runs (mean ± std over "
             "runs); the verdicts against the paper and the reference: "
             "docs/reproduction/README.md.", ""]
    notes: list[str] = []
    sections: dict[str, list[str]] = dict(kept)
    for fig in figures:
        ts = [t for t in tasks if t.figure == fig]
        done = [t for t in ts if run_state(task_dir(out, t), t.robots) == "done"]
        if len(done) < len(ts):
            notes.append(f"{fig}: {len(ts) - len(done)} of {len(ts)} runs not finished, no report")
            sections[fig] = [f"## {fig}", "", f"Not reported: {len(ts) - len(done)} of {len(ts)} "
                             "runs not finished (rerun the command to continue them).", ""]
            continue
        dest = docs / (DOCS_DIRS[fig] if docs == REPO_DOCS else fig)
        res = report(out / fig, dest)
        statuses: dict[str, int] = {}
        for t in ts:
            for b in range(t.robots):
                d = task_dir(out, t) / (f"b{b}" if t.robots > 1 else "")
                try:
                    s = str(json.loads((d / "metrics.json").read_text())["status"]).split(":")[0]
                except (OSError, ValueError, KeyError):
                    s = "unreadable"
                statuses[s] = statuses.get(s, 0) + 1
        summary = (dest / "summary.md").read_text() if (dest / "summary.md").is_file() else ""
        where = dest.relative_to(docs) if dest.is_relative_to(docs) else dest
        sections[fig] = [
            f"## {fig}", "",
            f"Reported {stamp} from `{out / fig}`: {sum(t.robots for t in ts)} runs × "
            f"{ts[0].duration:g} s ({len(ts)} processes), engine: "
            f"{FIGURE_ENGINES[fig].describe()}; status: "
            + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())) + ".",
            f"Files: {', '.join(Path(f).name for f in res['files'])} in `{where}/`.", "",
            "Verdicts (the paper's claims as measures on this table: "
            "sims/reproduce/verdicts.py):", "", verdict_table(fig, res["rows"]), "",
            *summary.splitlines()[1:], ""]
        notes += [f"{fig}: {n}" for n in res["notes"]]
        print(f"gso-reproduce: {fig}: report in {dest}", flush=True)
    for fig in FIGURES:
        index += sections.get(fig, [])
    docs.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(index).rstrip("\n") + "\n")
    return notes


def main(argv: list[str] | None = None) -> None:
    """Console entry point ``gso-reproduce`` (module doc)."""
    args = _parser().parse_args(argv)
    try:
        figures = parse_figures(args.figures)
        scale = _scale(args.scale)
        if args.jobs < 1:
            raise PlanError(f"gso-reproduce: invalid value --jobs={args.jobs}; allowed: an integer >= 1")
        if args.calibration_seconds <= 0 or args.calibration_seconds > 600:
            raise PlanError(f"gso-reproduce: invalid value --calibration-seconds="
                            f"{args.calibration_seconds:g}; allowed: a number in (0, 600]")
        low = args.calibration_seconds + cal.ROLLING_WINDOW
        if args.rolling_seconds != 0 and not low <= args.rolling_seconds <= 600:
            raise PlanError(f"gso-reproduce: invalid value --rolling-seconds="
                            f"{args.rolling_seconds:g}; allowed: 0 (none) or a number in "
                            f"[{low:g}, 600] (--calibration-seconds + the {cal.ROLLING_WINDOW:g}-s "
                            "window)")
        if args.write_docs and scale != 1:
            raise PlanError(f"gso-reproduce: --write-docs with --scale={args.scale}: "
                            "docs/reproduction/ holds the paper-size runs only; allowed: --scale=1")
        if args.write_docs and args.docs is not None:
            raise PlanError("gso-reproduce: --write-docs and --docs both given; allowed: one of them")
        extra = _check_sets(args.set)
        tasks = build_plan(figures, scale, args.max_batch, extra)
        _check_runs(tasks)
    except PlanError as e:
        _fail(str(e))
    out = Path(args.out) if args.out else _default_out(scale)
    docs = REPO_DOCS if args.write_docs else Path(args.docs) if args.docs else out / "docs"
    states = {t: run_state(task_dir(out, t), t.robots) for t in tasks}
    if not args.estimate:
        try:
            check_runs_on_disk(tasks, out, states)
        except PlanError as e:
            _fail(str(e))
    if args.dry_run:
        _print_plan(tasks, out, states, cal.load_cache(out))
        return
    try:
        lock = _lock(out)
    except PlanError as e:
        _fail(str(e))
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        _main(args, tasks, out, docs, states)
    except PlanError as e:
        _fail(str(e))
    except KeyboardInterrupt:
        _fail("gso-reproduce: interrupted; the runs are checkpointed: the same command continues "
              "them", 130)
    finally:
        signal.signal(signal.SIGTERM, previous)
        lock.unlink(missing_ok=True)


def run_plan(tasks: list[Task], states: dict[Task, str], out: Path, jobs: int,
             factors: dict[str, cal.Factor], start: Callable[[Task], Handle] | None = None,
             **kw: Any) -> Progress:
    """Run every task of ``tasks`` not ``"done"`` in ``states`` (:func:`run_state`) on ``jobs``
    workers, longest predicted first (``start``: how a task is started, default a ``gso-run``
    process with ``resume=true``; ``kw`` goes to :func:`schedule`). Returns the progress (its
    ``failed`` results)."""
    todo = [t for t in tasks if states[t] != "done"]
    done = [t for t in tasks if states[t] == "done"]
    progress = Progress(tasks, done, lambda t: cal.predict(t, factors))
    try:
        schedule(todo, jobs, start or GsoRun(out), lambda t: cal.predict(t, factors),
                 progress=progress, **kw)
    finally:
        progress.close()
    return progress


def _interrupt(signum: int, frame: FrameType | None) -> Any:
    raise KeyboardInterrupt


def _main(args: argparse.Namespace, tasks: list[Task], out: Path, docs: Path,
          states: dict[Task, str]) -> None:
    jobs = args.jobs
    for line in engine_lines(list(dict.fromkeys(t.figure for t in tasks))):
        print(f"gso-reproduce: {line}", flush=True)
    factors = _calibrate(tasks, out, jobs, args.calibration_seconds, args.recalibrate,
                         rolling_seconds=args.rolling_seconds)
    est = cal.estimate(tasks, factors, jobs)
    print(cal.format_estimate(est, factors), flush=True)
    if args.estimate:
        return
    todo = [t for t in tasks if states[t] != "done"]
    done = [t for t in tasks if states[t] == "done"]
    left = cal.estimate(todo, factors, jobs)["total"]["wall_seconds"] if todo else 0.0
    print(f"gso-reproduce: {len(done)} of {len(tasks)} runs already finished (kept), "
          f"{sum(states[t] == 'partial' for t in tasks)} to resume, "
          f"{sum(states[t] == 'new' for t in tasks)} new; predicted {left / 60:.0f} min on {jobs} "
          f"worker(s); output {out}", flush=True)
    t0 = time.monotonic()
    progress = run_plan(tasks, states, out, jobs, factors)
    wall = time.monotonic() - t0
    print(f"gso-reproduce: {len(todo)} runs in {wall / 60:.1f} min wall "
          f"(predicted {left / 60:.1f} min)", flush=True)
    notes = _report(tasks, out, docs, (len(todo), wall) if todo else None)
    for n in notes:
        print(f"gso-reproduce: note: {n}")
    if progress.failed:
        logs = ", ".join(str(GsoRun(out).log_file(r.task)) for r in progress.failed[:3])
        _fail(f"gso-reproduce: {len(progress.failed)} run(s) failed; logs: {logs}")
    print(f"gso-reproduce: done; reports in {docs} (index: {docs / 'reproduce.md'})")


if __name__ == "__main__":
    main()
