"""The Python API: run an experiment or a sweep, load a results folder, as pandas tables.

Exposed at the package top level (``dynrl_cli.run``, ``dynrl_cli.sweep``,
``dynrl_cli.load_results``); the ``dynrl run`` and ``dynrl sweep`` commands call
:func:`run_to_dir` and :func:`sweep_to_dir`, the same code, and only print.

``config`` is a YAML file or a mapping with the same keys; ``overrides`` maps dotted keys
to values (``{"episodes": 300, "agent.method": "QL"}``), as ``--set KEY=VALUE`` does on
the command line (a list of ``"KEY=VALUE"`` strings, values parsed as YAML, is accepted
too). Bad input raises :class:`~dynrl_cli.config.ConfigError`,
:class:`~dynrl_cli.world.layout.LayoutError` or
:class:`~dynrl_cli.experiment.store.ResultsDirError` (all ``ValueError``) with the
message the CLI prints.
"""

from __future__ import annotations

import contextlib
import difflib
import json
import logging
import math
import re
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

    from dynrl_cli.config import RunConfig
    from dynrl_cli.experiment.runner import PreparedConfig
    from dynrl_cli.experiment.sweep import Sweep

Overrides = Mapping[str, Any] | Sequence[str] | None
Echo = Callable[[str], None]

log = logging.getLogger("dynrl_cli")


class DynrlWarning(UserWarning):
    """A warning of the Python API: legal input that is probably not meant (a change that
    never happens within the episodes run, say). The command line prints the same text
    as ``warning: ...``."""


def _quiet_echo(_msg: str) -> None:
    return None


def plain_value(value: Any, where: str) -> Any:
    """``value`` as the plain YAML value it stands for: a numpy scalar as its number, a
    ``Path`` as its text, a tuple or numpy array as a list; a set is refused (it has no
    order), as is any other object.

    Raises:
        ConfigError: naming ``where``.
    """
    from dynrl_cli.config import ConfigError
    from dynrl_cli.yamlio import show

    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, Mapping):
        return {str(k): plain_value(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, set | frozenset):
        raise ConfigError(f"{where}: a set has no order; give a list (got {show(value)})")
    if isinstance(value, list | tuple):
        return [plain_value(v, f"{where}[{i}]") for i, v in enumerate(value)]
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - a core dependency
        np = None  # type: ignore[assignment]
    if np is not None and isinstance(value, np.generic):
        return plain_value(value.item(), where)
    if np is not None and isinstance(value, np.ndarray):
        return plain_value(value.tolist(), where)
    raise ConfigError(f"{where}: {type(value).__name__} is not a config value; give a number, "
                      f"text, a flag or a list (got {show(value)})")


def _yaml_text(value: Any) -> str:
    """A plain value as YAML text that reads back as the same value (JSON, with the
    non-finite floats in YAML's words so that they are refused as such)."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    return json.dumps(value)


def _python_echo(msg: str) -> None:
    """Where the Python API's notes and warnings go: ``warning: ...`` lines to
    :mod:`warnings` (as :class:`DynrlWarning`), everything else to the ``dynrl_cli``
    logger at INFO."""
    if msg.startswith("warning: "):
        warnings.warn(_python_terms(msg.removeprefix("warning: ")), DynrlWarning, stacklevel=4)
    else:
        log.info("%s", _python_terms(msg.removeprefix("note: ")))


def _python_terms(msg: str) -> str:
    """A message worded for the command line, in the Python API's terms: the argument
    names instead of the flags (``--set agent.tau`` -> ``overrides['agent.tau']``)."""
    msg = re.sub(r"--set ([A-Za-z0-9_.]+)(=\S*)?", lambda m: f"overrides[{m[1]!r}]", msg)
    msg = re.sub(r"\bwith --set\b", "with overrides", msg)
    msg = re.sub(r"--set\b", "overrides", msg)
    for flag, arg in (("--out", "out"), ("--force", "force=True"), ("--workers", "workers"),
                      ("--scheduler", "scheduler"), ("--config", "config")):
        msg = re.sub(rf"(?<![\w-]){flag}\b", arg, msg)
    return msg


@contextlib.contextmanager
def _in_python_terms() -> Iterator[None]:
    """Re-raise a user error of the library (a ``ValueError``) with its message in
    :func:`_python_terms`, as the same exception type."""
    try:
        yield
    except ValueError as exc:
        if exc.args and isinstance(exc.args[0], str):
            exc.args = (_python_terms(exc.args[0]), *exc.args[1:])
        raise


def override_strings(overrides: Overrides) -> list[str]:
    """``overrides`` as ``--set`` strings: a mapping's values (made plain by
    :func:`plain_value`) are written as JSON, which YAML reads back as the same value."""
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [f"{k}={_yaml_text(plain_value(v, f'overrides[{k!r}]'))}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        return [overrides]
    return [str(o) for o in overrides]


# ---------------------------------------------------------------------------------------
# Error messages: "did you mean" and --set named as such


def _model_at(loc: Sequence[str], root: Any = None) -> Any:
    """The config model class at a dotted location of ``root`` (RunConfig by default;
    None if not a section)."""
    from pydantic import BaseModel

    from dynrl_cli.config import RunConfig

    model: Any = RunConfig if root is None else root
    for part in loc:
        f = model.model_fields.get(part)
        ann = getattr(f, "annotation", None)
        if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
            return None
        model = ann
    return model


def suggest_keys(message: str, root: Any = None) -> str:
    """Add "did you mean ...?" to each ``unknown key`` line of a config error, from the
    keys the schema (``root``, RunConfig by default) has at that place. In a sweep file
    (``root`` its schema), a top-level key that is a run setting is told to go under
    ``set:``."""
    from dynrl_cli.config import RunConfig

    out = []
    for line in message.split("\n"):
        m = re.match(r"^(?P<head>.*?\s)?(?P<loc>[A-Za-z0-9_.]+): unknown key$", line)
        if m:
            parts = m["loc"].split(".")
            if root is not None and len(parts) == 1 and parts[0] in RunConfig.model_fields:
                out.append(line + f" (a run setting: put it under set:, as set: {{{parts[0]}: ...}})")
                continue
            # a sweep file's own keys, else (a base-config line, e.g. from --set) the run's
            model = _model_at(parts[:-1], root) or (_model_at(parts[:-1]) if root is not None else None)
            if model is not None:
                close = difflib.get_close_matches(parts[-1], list(model.model_fields), n=1, cutoff=0.6)
                if close:
                    line += f" (did you mean {'.'.join([*parts[:-1], close[0]])}?)"
        out.append(line)
    return "\n".join(out)


def _validate(data: dict[str, Any], where: str, sets: list[str]) -> RunConfig:
    """Validate a run config; a problem in a field that ``--set`` gave is reported
    against that ``--set`` rather than the file."""
    from pydantic import ValidationError

    from dynrl_cli.config import ConfigError, RunConfig, format_validation_error

    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        text = format_validation_error(exc, where)
        lines = text.split("\n")
        keys = [s.split("=", 1)[0].strip() for s in sets]
        errors = exc.errors()
        if len(lines) == len(errors):
            for i, e in enumerate(errors):
                loc = ".".join(str(x) for x in e["loc"])
                # the --set names this field, a key in it, or goes through it (an unknown section)
                key = next((k for k in reversed(keys) if loc == k or loc.startswith(k + ".")
                            or k.startswith(loc + ".")), None)
                if key is not None and lines[i].startswith(where + ": "):
                    rest = lines[i][len(where) + 2:]
                    if rest.startswith(key + ": "):  # the key is the field: name it once
                        rest = rest[len(key) + 2:]
                    lines[i] = f"--set {key}: {rest}"
        raise ConfigError(suggest_keys("\n".join(lines))) from None


def load_config(config: str | Path | Mapping[str, Any], overrides: Overrides = None,
                allow_empty: bool = True) -> tuple[RunConfig, Path]:
    """A run config from a file or a mapping, with overrides; and the folder relative
    layout paths are taken from (the file's folder, or the working directory).

    With ``allow_empty=False`` (``dynrl run``) an empty file is refused: it would run the
    whole default experiment, which is rarely what an empty file means."""
    from dynrl_cli.config import ConfigError, apply_overrides, read_yaml

    sets = override_strings(overrides)
    if isinstance(config, Mapping):
        data, where, base = plain_value(dict(config), "config"), "config", Path.cwd()
    else:
        from dynrl_cli import packaged

        p = packaged.find(config)
        if not p.is_file() and not p.exists():
            raise ConfigError(f"config file not found: {p}{packaged.hint()}")
        data, where, base = read_yaml(p), str(p), p.resolve().parent
        if not data and not allow_empty:
            raise ConfigError(f"{p} is empty; write at least one key (e.g. name: my-run; every "
                              "other key has a default, see dynrl config show)")
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must hold a mapping of keys to values")
    data = apply_overrides(data, sets)
    return _validate(data, where, sets), base


# ---------------------------------------------------------------------------------------
# dynrl run


@dataclass
class RunOutcome:
    """What :func:`run_to_dir` did: where, which config, how much work."""

    out: Path
    prepared: PreparedConfig
    runs_total: int
    runs_done_before: int
    steps: int
    seconds: float


def run_to_dir(config: str | Path | Mapping[str, Any], *, overrides: Overrides = None,
               out: str | Path | None = None, force: bool = False, quiet: bool = True,
               echo: Echo = _quiet_echo) -> RunOutcome:
    """Run every seed of a config into a results folder (see ``dynrl run``); seeds already
    complete there are skipped, damaged ones recomputed. ``echo`` gets the notes and
    warnings the CLI prints on stderr.

    Raises:
        ConfigError, LayoutError, ResultsDirError, ResultsReadError, LockedError, OSError:
            bad input, a folder that holds other results or is in use, a failed write.
        RunInterrupted: on Ctrl-C (or SIGTERM in the CLI), with what is saved.
    """
    from dynrl_cli._version import __version__
    from dynrl_cli.config import checked_path, config_warnings
    from dynrl_cli.experiment import runner, store
    from dynrl_cli.experiment.parallel import write_run
    from dynrl_cli.progress import EpisodeProgress
    from dynrl_cli.world.layout import layout_warnings

    cfg, base = load_config(config, overrides, allow_empty=False)
    prep = runner.prepare(cfg, base)
    for w in config_warnings(cfg) + layout_warnings(prep.layout, f"layout {prep.layout_path.name}"):
        echo(f"warning: {w}")
    out_p = checked_path(out) if out is not None else Path("results") / f"{cfg.name}-{prep.hash}"
    saved = {"dynrl_version": __version__, "config_hash": prep.hash, "config": prep.resolved()}
    store.check_results_dir(out_p, saved, force)  # before the runs are built, nothing created
    runs = prep.runs()
    n_saved = 0
    t0 = time.perf_counter()
    steps = 0
    try:
        with store.open_results(out_p, saved, force, {r.key: r.spec.episodes for r in runs}) as opened:
            for key, why in sorted(opened.damaged.items()):
                echo(f"note: {store.run_path(out_p, key)} was damaged ({why}); it is recomputed")
            n_saved = len(opened.done)
            todo = [r for r in runs if r.key not in opened.done]
            if opened.done:
                echo(f"{len(opened.done)} of {len(runs)} runs already in {out_p}")

            def on_result(r: runner.PreparedRun, res: Any) -> None:
                nonlocal n_saved
                write_run(out_p, r, res)  # its manifest row, snapshots, then the Parquet
                n_saved += 1

            total_eps = sum(r.spec.episodes for r in todo)
            try:
                with EpisodeProgress(total_eps, len(todo), label=cfg.name, quiet=quiet) as bar:
                    runner.execute(todo, on_result, on_progress=bar.update)
                steps, t0 = bar.steps, bar.t0
            finally:
                store.rebuild_manifest(out_p)  # the folder's manifest, as a sweep writes it
    except KeyboardInterrupt as exc:
        raise RunInterrupted(f"{n_saved} of {len(runs)} runs are saved in {out_p}",
                             terminated=type(exc).__name__ == "Terminated") from None
    seconds = time.perf_counter() - t0
    write_facts(out_p, echo)
    return RunOutcome(out_p, prep, len(runs), len(runs) - len(todo), steps, seconds)


def write_facts(out: Path, echo: Echo = _quiet_echo) -> None:
    """What the analysis needs of the world (references, closure, ground truth, fig. 1's
    rollouts), computed here, where the engine is loaded, and written into ``out`` as
    ``facts.json`` (:mod:`dynrl_cli.analysis.worldfacts`), so ``dynrl plot`` only reads."""
    from dynrl_cli.analysis.common import ResultsError
    from dynrl_cli.analysis.gather import write_for

    try:
        write_for(out)
    except ResultsError as exc:  # the results are saved; plot computes the facts then
        echo(f"note: the world's facts of {out} were not written ({exc})")


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM, ``terminated``) during a run or sweep; ``saved`` says what is
    kept, for the message that tells how to resume."""

    def __init__(self, saved: str, terminated: bool = False) -> None:
        super().__init__(saved)
        self.saved = saved
        self.terminated = terminated


def run(config: str | Path | Mapping[str, Any], *, overrides: Overrides = None,
        out: str | Path | None = None, force: bool = False, progress: bool = False
        ) -> pd.DataFrame:
    """Run one experiment (every seed of ``config``) and return its per-episode table.

    Args:
        config: a run config YAML file, or a mapping with its keys.
        overrides: dotted keys to values, e.g. ``{"episodes": 300, "seeds": [0, 1]}``.
        out: the results folder (default ``results/NAME-HASH``, as ``dynrl run``).
        force: replace results of a different config in ``out``.
        progress: show the progress bar on stderr.

    Returns:
        The table of :func:`load_results` for ``out``.

    Warnings (a change that never happens within the episodes, say) are issued as
    :class:`DynrlWarning`; notes go to the ``dynrl_cli`` logger. Errors name this
    function's arguments (``overrides['agent.tau']``, ``out``).
    """
    with _in_python_terms():
        res = run_to_dir(config, overrides=overrides, out=out, force=force, quiet=not progress,
                         echo=_python_echo)
    return load_results(res.out)


# ---------------------------------------------------------------------------------------
# dynrl sweep


@dataclass
class SweepOutcome:
    """What :func:`sweep_to_dir` did."""

    out: Path
    sweep: Sweep
    runs_total: int
    steps: int
    seconds: float


@contextlib.contextmanager
def _sweep_file(config: str | Path | Mapping[str, Any]) -> Iterator[Path]:
    """A sweep given as a mapping is written to a temporary file (its ``base`` taken
    from the working directory)."""
    if not isinstance(config, Mapping):
        from dynrl_cli import packaged
        from dynrl_cli.config import ConfigError

        p = packaged.find(config)
        if not p.exists():
            raise ConfigError(f"sweep file not found: {p}{packaged.hint()}")
        yield p
        return
    import yaml

    data = plain_value(dict(config), "config")
    if isinstance(data.get("base"), str) and not Path(data["base"]).is_absolute():
        from dynrl_cli import packaged

        here = Path.cwd() / data["base"]
        data["base"] = str((here if here.is_file() else packaged.find(data["base"])).resolve())
    with tempfile.TemporaryDirectory(prefix="dynrl-sweep-") as d:
        # a fixed file name: the sweep's name is checked by the loader, never used as a path
        p = Path(d) / "sweep.yaml"
        p.write_text(yaml.safe_dump(data, sort_keys=False))
        yield p


def load_sweep(config: str | Path | Mapping[str, Any], overrides: Overrides = None) -> Sweep:
    """A validated sweep from a file or a mapping, with overrides of its base."""
    from dynrl_cli.config import ConfigError
    from dynrl_cli.experiment import sweep as sweep_mod

    sets = override_strings(overrides)
    with _sweep_file(config) as p:
        try:
            return sweep_mod.load_sweep(p, sets)
        except ConfigError as exc:
            raise ConfigError(suggest_keys(_name_sets(str(exc), sets),
                                           root=sweep_mod.SweepFile)) from None


def _name_sets(message: str, sets: list[str]) -> str:
    """Lines of a sweep's base-config error about a field a ``--set`` gave, named by
    that ``--set`` (as ``dynrl run`` does) instead of the sweep file."""
    keys = [s.split("=", 1)[0].strip() for s in sets]
    out = []
    for line in message.split("\n"):
        m = re.match(r"^.+ with --set: (?P<loc>[A-Za-z0-9_.]+): (?P<rest>.*)$", line)
        key = None if m is None else next(
            (k for k in reversed(keys) if m["loc"] == k or m["loc"].startswith(k + ".")
             or k.startswith(m["loc"] + ".")), None)
        if m is not None and key is not None:
            line = f"--set {key}: " + (m["rest"] if m["loc"] == key else f"{m['loc']}: {m['rest']}")
        out.append(line)
    return "\n".join(out)


def sweep_to_dir(config: str | Path | Mapping[str, Any], *, out: str | Path | None,
                 workers: int | None = None, scheduler: str | None = None,
                 overrides: Overrides = None, force: bool = False, quiet: bool = True,
                 echo: Echo = _quiet_echo, default_out: str = "name") -> SweepOutcome:
    """Run the runs of a sweep not yet in ``out`` (see ``dynrl sweep``).

    Without ``out`` the folder is ``results/NAME`` (``default_out="name"``, as ``dynrl
    sweep``) or ``results/NAME-HASH`` (``"hash"``, as ``dynrl run`` of a sweep, so that a
    trial with other settings never lands in the folder of the full sweep).

    Raises:
        ConfigError, LayoutError, ResultsDirError, SweepError: bad input, a folder that
            holds other results, a failed worker or cluster.
    """
    from dynrl_cli.config import checked_path, config_warnings
    from dynrl_cli.experiment import parallel, runner, store
    from dynrl_cli.experiment import sweep as sweep_mod
    from dynrl_cli.progress import EpisodeProgress
    from dynrl_cli.world.layout import layout_warnings

    sw = load_sweep(config, overrides)
    warned: set[str] = set()
    for p in sw.points:
        lay = f"layout {p.prepared.layout_path.name}"
        for w in config_warnings(p.prepared.cfg) + layout_warnings(p.prepared.layout, lay):
            if w not in warned:
                warned.add(w)
                echo(f"warning: grid point ({p.label() or 'base'}): {w}" if p.values and
                     w.startswith("change") else f"warning: {w}")
    out_p = (checked_path(out) if out is not None else
             Path("results") / (f"{sw.name}-{sw.hash}" if default_out == "hash" else sw.name))
    sweep_mod.check_dir(out_p, sw, force)
    client: Any = None
    if scheduler is not None:
        client = parallel.connect(scheduler)

    def backend(o: Path, runs: list[runner.PreparedRun], prog: parallel.Progress) -> None:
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

        def on_todo(todo: list[runner.PreparedRun]) -> None:
            if len(todo) < n_total:
                echo(f"{n_total - len(todo)} of {n_total} runs already in {out_p}")
            reused = len(todo) - len(runner.same_runs(todo))
            if reused:
                echo(f"{reused} runs compute exactly what another run of this sweep "
                     "computes (QL ignores the detector's settings): each is computed "
                     "once and written under every key")
            eps = sum(r.spec.episodes for r in todo)
            bars.append(stack.enter_context(
                EpisodeProgress(eps, len(todo), label=sw.name, quiet=quiet or not todo,
                                dask=client is not None,
                                workers=0 if client is not None else
                                min(len(todo), workers or sweep_mod.default_workers()))))

        def on_progress(steps: int, episodes: int, runs: int) -> None:
            bars[0].update(steps, episodes, runs)

        try:
            sweep_mod.run_sweep(sw, out_p, backend, force=force, on_progress=on_progress,
                                on_todo=on_todo, on_note=lambda m: echo(f"note: {m}"))
        except KeyboardInterrupt as exc:
            for bar in bars:
                bar.stopped = True  # its last line says "stopped", not "done"
            stack.close()  # stop the progress bar (and the cluster client) before the message
            n_done = len(store.completed_keys(out_p))
            raise RunInterrupted(f"{n_done} of {n_total} runs are saved in {out_p}",
                                 terminated=type(exc).__name__ == "Terminated") from None
    steps = bars[0].steps if bars else 0
    seconds = time.perf_counter() - t0
    write_facts(out_p, echo)
    return SweepOutcome(out_p, sw, n_total, steps, seconds)


def sweep(config: str | Path | Mapping[str, Any], *, out: str | Path,
          workers: int | None = None, scheduler: str | None = None,
          overrides: Overrides = None, force: bool = False, progress: bool = False
          ) -> pd.DataFrame:
    """Run a sweep (every grid point times every seed) and return its table.

    Args:
        config: a sweep YAML file, or a mapping with its keys (``base`` relative to the
            working directory).
        out: the results folder; runs already complete there are not run again.
        workers: worker processes (default: the number of CPUs; 1 runs in this process).
        scheduler: a Dask scheduler address, e.g. ``tcp://10.0.0.5:8786``.
        overrides: dotted keys of the base config to values.
        force: replace results of a different sweep in ``out``.
        progress: show the progress bar on stderr.

    Warnings and errors as for :func:`run`.
    """
    with _in_python_terms():
        res = sweep_to_dir(config, out=out, workers=workers, scheduler=scheduler,
                           overrides=overrides, force=force, quiet=not progress, echo=_python_echo)
    return load_results(res.out)


# ---------------------------------------------------------------------------------------
# Reading results


def column_name(name: str) -> str:
    """The name :func:`load_results` gives a column: a swept key's dots become
    underscores (``agent.method`` -> ``agent_method``), so it needs no quoting in
    ``DataFrame.query`` or SQL."""
    return name.replace(".", "_")


def load_results(path: str | Path | Sequence[str | Path], *, methods: Any = None, detectors: Any = None,
                 kinds: Any = None, starts: Any = None, seeds: Any = None,
                 episodes: tuple[int, int] | range | None = None,
                 columns: Sequence[str] | None = None) -> pd.DataFrame:
    """The runs of a results folder (``dynrl run`` or ``dynrl sweep``; or several folders,
    read as one table) as one pandas table, one row per episode, sorted by run and episode;
    or the part of it the filters keep.

    One column per quantity: those of ``DIR/runs/*.parquet`` (their names, types and
    units: the column dictionary of the page "Analyse results in Python"), and for a
    sweep its swept keys that no record column already holds (a swept ``agent.method``
    is the ``method`` column, ``change.start_episode`` is ``change_start``,
    ``change.kind`` is ``change_kind``, ``change.duration_episodes`` is
    ``change_duration``), named with underscores for dots (:func:`column_name`).

    Args:
        methods, detectors, kinds, starts: keep the runs whose ``method``, ``detector``,
            ``change_kind`` or ``change_start`` is one of these (a value or a list).
        seeds: the seeds to keep: ``(lo, hi)`` or a ``range`` (lo <= s < hi, as for
            ``episodes``), or a list.
        episodes: ``(lo, hi)`` or a ``range``: keep the episodes lo <= e < hi.
        columns: the columns to read (their names on disk, dotted for a swept key).

    Only the run files that match are opened (chosen from their Parquet footers, which
    hold each run's method, change and seed), and only the rows and columns asked are
    read, so a notebook can look at part of a folder far larger than memory.

    Raises:
        FileNotFoundError: when the folder holds no finished run.
        ResultsReadError: a run file that does not read back (named, with the fix).
    """
    from dynrl_cli.analysis.results import load_results as filtered

    df = filtered(path, methods=methods, detectors=detectors, kinds=kinds, starts=starts, seeds=seeds,
                  episodes=episodes, columns=columns)
    for c, rec in SAME_AS_RECORD.items():
        if c in df.columns and rec in df.columns and (df[c].astype(str) == df[rec].astype(str)).all():
            df = df.drop(columns=c)  # (different values never come from runs dynrl wrote: kept)
    return df.rename(columns={c: column_name(c) for c in df.columns if "." in c})


#: Swept keys whose value a record column already holds: :func:`load_results` keeps the
#: record column only.
SAME_AS_RECORD = {"agent.method": "method", "change.start_episode": "change_start",
                  "change.kind": "change_kind", "change.duration_episodes": "change_duration"}
