"""``dynrl sweep``: a grid of config values times seeds, run locally or on Dask, one table.

Registered on the app in :mod:`dynrl_cli.cli`. Thin wiring: the work is in
:mod:`dynrl_cli.experiment.sweep` and :mod:`dynrl_cli.experiment.parallel`.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer

if TYPE_CHECKING:

    from dynrl_cli.experiment.runner import PreparedRun
    from dynrl_cli.experiment.sweep import Sweep

SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="Override a key of the base config (dotted path; value parsed as YAML), "
         "e.g. --set episodes=300 or --set seeds=[0,1]. Keys in the grid cannot be set.")]


def fail(msg: str) -> NoReturn:
    from dynrl_cli.cli_errors import fail as _fail

    _fail(msg)


def sweep(
    config: Annotated[Path, typer.Option("--config", "-c", help="Sweep YAML file.")],
    out: Annotated[Path | None, typer.Option(
        "--out", "-o", help="Results folder (default: results/<sweep name>).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", min=1,
        help="Worker processes (default: the number of CPUs; 1 runs in this process). "
             "With --scheduler: parallel slots to plan tasks for (default: the cluster's threads).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", metavar="ADDRESS",
        help="Run on a Dask cluster, e.g. tcp://10.0.0.5:8786 (needs the 'dask' extra, and a "
             "results folder all workers can see).")] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace results of a different config in --out.")] = False,
) -> None:
    """Run a sweep: every point of a grid of config values, times every seed.

    A sweep file names a base run config (relative to the sweep file) and the
    keys to vary, e.g. base: pd.yaml, grid: {agent.method: [QL, PD],
    change.start_episode: [50, 500, 1500]}, seeds: [0, 1, 2]. See docs/sweep.md.

    Writes one table for the whole sweep: DIR/config.yaml (the sweep, its
    resolved base, the package version), one Parquet file per run under
    DIR/runs/ (with a column per swept key) and DIR/manifest.jsonl. Runs
    already complete in DIR are skipped: the same command resumes a stopped
    or killed sweep.

    Example:

        dynrl sweep --config configs/paper.yaml --workers 8 --set episodes=1000
    """
    from dynrl_cli import cli_errors
    from dynrl_cli.config import ConfigError, config_warnings
    from dynrl_cli.experiment import parallel, runner, store
    from dynrl_cli.experiment import sweep as sweep_mod
    from dynrl_cli.progress import EpisodeProgress
    from dynrl_cli.world.layout import LayoutError, layout_warnings

    try:
        sw = sweep_mod.load_sweep(config, set_ or [])
    except (ConfigError, LayoutError) as exc:
        fail(str(exc))
    warned: set[str] = set()
    for p in sw.points:
        lay = f"layout {p.prepared.layout_path.name}"
        for w in config_warnings(p.prepared.cfg) + layout_warnings(p.prepared.layout, lay):
            if w not in warned:
                warned.add(w)
                cli_errors.warn(f"grid point ({p.label() or 'base'}): {w}" if p.values and
                                w.startswith("change") else w)
    out = out or Path("results") / sw.name
    try:
        sweep_mod.check_dir(out, sw, force)
    except store.ResultsDirError as exc:
        fail(str(exc))

    client: Any = None
    if scheduler is not None:
        try:
            client = parallel.connect(scheduler)
        except parallel.SweepError as exc:
            fail(str(exc))

    def backend(o: Path, runs: list[PreparedRun], prog: parallel.Progress) -> None:
        if client is not None:
            parallel.run_dask(o, runs, prog, client, workers)
        else:
            parallel.run_local(o, runs, prog, workers or sweep_mod.default_workers())

    n_total = sum(len(p.prepared.cfg.seeds) for p in sw.points)
    bars: list[EpisodeProgress] = []
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if client is not None:
            stack.callback(client.close)

        def on_todo(todo: list[PreparedRun]) -> None:
            if len(todo) < n_total:
                typer.echo(f"{n_total - len(todo)} of {n_total} runs already in {out}", err=True)
            reused = len(todo) - len(runner.same_runs(todo))
            if reused:
                typer.echo(f"{reused} runs compute exactly what another run of this sweep "
                           "computes (QL ignores the detector's settings): each is computed "
                           "once and written under every key", err=True)
            eps = sum(r.spec.episodes for r in todo)
            bars.append(stack.enter_context(
                EpisodeProgress(eps, len(todo), label=sw.name, quiet=quiet or not todo)))

        def on_progress(steps: int, episodes: int, runs: int) -> None:
            bars[0].update(steps, episodes, runs)

        try:
            with cli_errors.sigterm_as_interrupt():
                sweep_mod.run_sweep(sw, out, backend, force=force, on_progress=on_progress,
                                    on_todo=on_todo, on_note=cli_errors.note)
        except (store.ResultsDirError, parallel.SweepError, store.ResultsReadError) as exc:
            stack.close()
            fail(str(exc))
        except OSError as exc:
            stack.close()
            fail(cli_errors.os_error(exc, "write" if out.is_dir() else "create"))
        except KeyboardInterrupt as exc:
            stack.close()  # stop the progress bar before printing
            n_done = len(store.completed_keys(out))
            cli_errors.interrupted(exc, f"{n_done} of {n_total} runs are saved in {out}")
    text, n_rows = format_points(sw, out)
    typer.echo(text)
    steps = bars[0].steps if bars else 0
    dt = max(1e-9, time.perf_counter() - t0)
    rate = f"{steps:,} agent steps in {dt:.1f} s ({steps / dt:,.0f}/s); " if steps else ""
    typer.echo(f"{rate}{n_total} runs, {n_rows:,} rows in {out}")


SUMMARY_COLUMNS = ["run_key", "method", "change_kind", "change_start", "change_duration", "seed",
                   "episode", "steps", "detections", "truncated"]


def format_points(sw: Sweep, out: Path, window: int = 100) -> tuple[str, int]:
    """One line per grid point: its swept values and mean steps per episode over runs.

    Reads one point's runs at a time (only the columns it needs), so the memory it takes
    does not grow with the size of the sweep. Returns the text and the rows read.
    """
    from dynrl_cli.experiment import store
    from dynrl_cli.experiment.summary import summarize

    labels = [", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in p.values) or "(base)"
              for p in sw.points]
    width = max([len(s) for s in labels] + [5])
    lines = [f"mean steps per episode over runs, in windows of {window} episodes:",
             f"{'point':<{width}} {'runs':>4} {'before':>8} {'after end':>9} {'last':>8} "
             f"{'det/run':>8} {'trunc':>6}"]
    n_rows = 0
    for label, p in zip(labels, sw.points, strict=True):
        try:
            sub = store.read_results(out, SUMMARY_COLUMNS, pattern=f"{p.prepared.hash}-s*")
        except FileNotFoundError:
            continue
        n_rows += sub.num_rows
        r = summarize(sub, window)[0]
        lines.append(f"{label:<{width}} {r['runs']:>4} {r['steps_before']:>8.1f} "
                     f"{r['steps_after_end']:>9.1f} {r['steps_last']:>8.1f} "
                     f"{r['detections_per_run']:>8.1f} {r['truncated']:>6}")
    return "\n".join(lines), n_rows
