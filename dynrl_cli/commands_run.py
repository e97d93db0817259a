"""``dynrl run``: every seed of one config, written to one results folder.

Called by the ``run`` command of :mod:`dynrl_cli.cli`. Every failure ends in one
``error:`` line per problem (see :mod:`dynrl_cli.cli_errors`); Ctrl-C and SIGTERM keep
the finished runs and print how to resume.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import typer

from dynrl_cli import __version__
from dynrl_cli.cli_errors import fail, interrupted, note, os_error, sigterm_as_interrupt, warn


def run_command(config: Path, out: Path | None, set_: list[str], quiet: bool, force: bool) -> None:
    from dynrl_cli.config import ConfigError, config_warnings, load_run_config
    from dynrl_cli.experiment import lock, runner, store
    from dynrl_cli.experiment.summary import format_summary, summarize
    from dynrl_cli.experiment.sweep import remove_stale_temp_files
    from dynrl_cli.progress import EpisodeProgress
    from dynrl_cli.world.layout import LayoutError, layout_warnings

    try:
        cfg, base = load_run_config(config, set_, allow_empty=False)
        prep = runner.prepare(cfg, base)
    except (ConfigError, LayoutError) as exc:
        fail(str(exc))
    for w in config_warnings(cfg) + layout_warnings(prep.layout, f"layout {prep.layout_path.name}"):
        warn(w)
    out = out or Path("results") / f"{cfg.name}-{prep.hash}"
    saved = {"dynrl_version": __version__, "config_hash": prep.hash, "config": prep.resolved()}
    try:
        store.check_results_dir(out, saved, force)  # before anything is created
    except store.ResultsDirError as exc:
        fail(str(exc))
    runs = prep.runs()
    n_saved = 0
    with sigterm_as_interrupt():
        try:
            out.mkdir(parents=True, exist_ok=True)
            with lock.results_lock(out):
                store.check_results_dir(out, saved, force)  # again, now that no one else writes
                old = store.config_or_damaged(out)
                if force and (old is None or not store.same_config(old, saved)):
                    store.clear_results(out)
                remove_stale_temp_files(out)
                store.write_yaml(saved, out / store.CONFIG)
                done, damaged = store.check_runs(out, {r.key: r.spec.episodes for r in runs})
                for key, why in sorted(damaged.items()):
                    note(f"{store.run_path(out, key)} was damaged ({why}); it is recomputed")
                n_saved = len(done)
                todo = [r for r in runs if r.key not in done]
                if done:
                    typer.echo(f"{len(done)} of {len(runs)} runs already in {out}", err=True)

                def on_result(r: runner.PreparedRun, res: Any) -> None:
                    nonlocal n_saved
                    runner.write_result(out, res, r.config_hash, r.columns)
                    n_saved += 1

                total_eps = sum(r.spec.episodes for r in todo)
                with EpisodeProgress(total_eps, len(todo), label=cfg.name, quiet=quiet) as bar:
                    runner.execute(todo, on_result, on_progress=bar.update)
                table = store.read_results(out)
        except (store.ResultsDirError, store.ResultsReadError) as exc:
            fail(str(exc))
        except lock.LockedError as exc:
            fail(str(exc))
        except OSError as exc:
            fail(os_error(exc, "create" if not out.is_dir() else "write"))
        except KeyboardInterrupt as exc:
            interrupted(exc, f"{n_saved} of {len(runs)} runs are saved in {out}")
    typer.echo(format_summary(summarize(table)))
    if bar.steps:
        dt = max(1e-9, time.perf_counter() - bar.t0)
        typer.echo(f"{bar.steps:,} agent steps in {dt:.1f} s ({bar.steps / dt:,.0f}/s); "
                   f"results in {out}")
    else:
        typer.echo(f"results in {out}")
