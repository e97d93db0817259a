"""Results on disk: atomic Parquet files, one per run, read back as one table.

This is the only module that knows the layout of a results directory::

    DIR/config.yaml            the resolved config and the package version
    DIR/runs/<key>.parquet     one row per episode of run <key>
    DIR/snapshots/<key>.npz    Q-tables and per-state detection counts at chosen episodes,
                               and every detection of the run as (episode, state)
    DIR/manifest.d/<key>.json  the manifest row of run <key>, written before its Parquet
    DIR/manifest.jsonl         the manifest: the rows of the finished runs, rebuilt whole
    DIR/.lock                  the folder's lock (:mod:`dynrl_cli.experiment.lock`)

``dynrl run`` and ``dynrl sweep`` open a folder the same way, with
:func:`open_results`: refuse other results, take the lock, clear for ``--force``,
write ``config.yaml``, sort the finished runs from the damaged ones.

Every file is written to a hidden temporary name in the same folder and then renamed,
so a reader never sees half a file. Files get the permissions the umask allows, as any
other file the user creates. A run counts as finished only when its Parquet reads back
with the expected number of episodes and agrees with its manifest row
(:func:`check_runs`); anything else is recomputed.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import json
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from dynrl_cli.experiment import arrays, lock

RUNS = "runs"
SNAPSHOTS = "snapshots"
#: What the analysis needs of the world, written at the end of a run or sweep
#: (:mod:`dynrl_cli.analysis.worldfacts`).
FACTS = "facts.json"
CONFIG = "config.yaml"
MANIFEST_ROWS = "manifest.d"  # one JSON row per finished run; not under runs/, which holds only Parquet
MANIFEST = "manifest.jsonl"
#: Key of a run's Parquet metadata that holds its resolved config, as JSON
#: (read it with :func:`read_run_config`).
CONFIG_METADATA_KEY = "dynrl.config"

#: Columns every results table has, with their Arrow types.
BASE_SCHEMA = pa.schema([
    ("run_key", pa.string()),
    ("config_hash", pa.string()),
    ("method", pa.string()),
    ("detector", pa.string()),  # "none" for QL, else detector.kind; tables before it lack it
    ("change_kind", pa.string()),
    ("change_start", pa.int64()),
    ("change_duration", pa.int64()),
    ("seed", pa.int64()),
    ("episode", pa.int64()),
    ("steps", pa.int64()),
    ("detections", pa.int64()),
    ("truncated", pa.bool_()),
    ("wall_end_x", pa.float64()),
    ("entropy", pa.float64()),
])


@functools.cache
def _umask() -> int:
    try:  # Linux: read it without changing it
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def file_mode() -> int:
    """The mode a new file gets from ``open``: 0o666 less the umask."""
    return 0o666 & ~_umask()


def _atomic_write(path: Path, write: Callable[[str], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, file_mode())  # mkstemp makes it 0600: readable by the owner only
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (tmp, None) and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(path)) from None  # name the file meant
        raise


def write_table(table: pa.Table, path: Path) -> None:
    """Write a Parquet file atomically."""
    _atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def write_text(text: str, path: Path) -> None:
    """Write a text file atomically."""
    def w(tmp: str) -> None:
        Path(tmp).write_text(text)
    _atomic_write(path, w)


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """Write a compressed ``.npz`` atomically."""
    def w(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    _atomic_write(path, w)


def write_yaml(data: Any, path: Path) -> None:
    write_text(yaml.safe_dump(data, sort_keys=False), path)


def run_path(out: Path, key: str) -> Path:
    return out / RUNS / f"{key}.parquet"


def snapshot_path(out: Path, key: str) -> Path:
    """The ``.npz`` of run ``key``'s snapshots."""
    return out / SNAPSHOTS / f"{key}.npz"


def manifest_row_path(out: Path, key: str) -> Path:
    """The manifest row of run ``key`` (its completion mark, written before its Parquet)."""
    return out / MANIFEST_ROWS / f"{key}.json"


def config_path(out: Path) -> Path:
    """The folder's ``config.yaml``."""
    return out / CONFIG


def run_files(out: str | Path, pattern: str = "*") -> list[Path]:
    """The run files of a results folder, sorted (temporary files excluded)."""
    d = Path(out) / RUNS
    return sorted(p for p in d.glob(f"{pattern}.parquet") if not p.name.startswith("."))


def completed_keys(out: Path) -> set[str]:
    """Keys of the runs whose result files are on disk (temporary files do not count);
    see :func:`check_runs` for whether they are whole."""
    d = out / RUNS
    if not d.is_dir():
        return set()
    return {p.stem for p in d.glob("*.parquet") if not p.name.startswith(".")}


def run_problem(out: Path, key: str, episodes: int) -> str | None:
    """Why the result file of run ``key`` is not a finished run of ``episodes`` episodes,
    or None when it is: it must read back (footer and the steps column), hold one row per
    episode, and agree with its manifest row (if any) on the total steps."""
    p = run_path(out, key)
    try:
        if p.stat().st_size == 0:
            return "empty file"
        meta = pq.read_metadata(p)
        if meta.num_rows != episodes:
            return f"{meta.num_rows} episodes instead of {episodes}"
        t = arrays.read_parquet(p, columns=["run_key", "steps"])
    except (pa.ArrowException, OSError) as exc:
        return f"unreadable: {str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__}"
    except KeyError:  # pragma: no cover - a column missing
        return "lacks the steps column"
    if t.num_rows and t.column("run_key")[0].as_py() != key:
        return "holds another run"
    row_file = manifest_row_path(out, key)
    if row_file.is_file():
        try:
            row = json.loads(row_file.read_text())
            want = int(row["steps"])
        except (OSError, ValueError, KeyError, TypeError):
            return "its manifest row is damaged"
        got = int(arrays.to_numpy(t.column("steps")).sum())
        if got != want:
            return f"{got} steps where its manifest row says {want}"
    return None


def check_runs(out: Path, expected: Mapping[str, int]) -> tuple[set[str], dict[str, str]]:
    """Sort the result files of ``out`` for the runs ``expected`` (key -> episodes).

    Returns the keys of the finished runs and, for each damaged file, why; the damaged
    files (and their manifest rows) are deleted, so they are recomputed and never read.
    """
    done, bad = set(), {}
    for key in completed_keys(out) & set(expected):
        why = run_problem(out, key, expected[key])
        if why is None:
            done.add(key)
            continue
        bad[key] = why
        for f in (run_path(out, key), manifest_row_path(out, key)):
            with contextlib.suppress(FileNotFoundError):
                f.unlink()
    return done, bad


class ResultsReadError(OSError):
    """A result file that does not read back; the message names it and the fix."""


def read_results(out: str | Path, columns: list[str] | None = None, pattern: str = "*") -> pa.Table:
    """Runs of a results directory as one table, sorted by run and episode.

    Args:
        columns: read only these columns (those a file lacks are skipped), to save memory.
        pattern: glob of the run keys to read, e.g. ``"<config hash>-s*"`` for one point.
    """
    d = Path(out) / RUNS
    files = run_files(out, pattern)
    if not files:
        raise FileNotFoundError(f"no results under {d}")
    tables = []
    for p in files:
        cols = None
        try:
            if columns is not None:
                names = set(pq.read_schema(p).names)
                cols = [c for c in columns if c in names]
            tables.append(arrays.read_parquet(p, columns=cols))
        except (pa.ArrowException, OSError) as exc:
            first = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
            raise ResultsReadError(
                f"{p} is damaged ({first}); delete it and run the same command again to "
                "recompute it") from None
    table = pa.concat_tables(tables, promote_options="default")
    if "run_key" in table.column_names and "episode" in table.column_names:
        table = table.sort_by([("run_key", "ascending"), ("episode", "ascending")])
    return table


class ResultsDirError(ValueError):
    """A results folder that cannot take these results; the message is for the user."""


class DamagedConfigError(OSError):
    """A results folder's ``config.yaml`` that does not read back; the message is for the user."""


def read_run_config(path: str | Path) -> dict[str, Any] | None:
    """The resolved config stored in one run's Parquet file, or None (older files)."""
    import json

    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(CONFIG_METADATA_KEY.encode())
    return json.loads(raw) if raw else None


def read_config(out: str | Path) -> dict[str, Any] | None:
    """The ``config.yaml`` of a results folder, or None when it has none.

    Raises:
        DamagedConfigError: when the file is there but damaged.
    """
    from dynrl_cli.yamlio import YamlError, read_yaml_file

    p = config_path(Path(out))
    if not p.is_file():
        return None
    try:
        data = read_yaml_file(p)
    except YamlError as exc:
        raise DamagedConfigError(f"{exc}; the folder's config.yaml is damaged: use another "
                              "--out, or --force to replace its results") from None
    if not isinstance(data, dict):
        raise DamagedConfigError(f"{p} is damaged (not a mapping): use another --out, or --force "
                              "to replace its results")
    return data


def _comparable(d: Any, parent: str = "") -> Any:
    """A saved config without what may differ between machines for the same experiment:
    the package version, and the layout's file path (its content is in the config hash)."""
    if isinstance(d, dict):
        return {k: _comparable(v, k) for k, v in d.items()
                if k != "dynrl_version" and not (parent == "world" and k == "layout")}
    if isinstance(d, list):
        return [_comparable(v, parent) for v in d]
    return d


def same_config(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two saved configs describe the same experiment (see :func:`_comparable`)."""
    return bool(_comparable(a) == _comparable(b))


def check_results_dir(out: Path, saved: dict[str, Any], force: bool) -> None:
    """Refuse to mix results of different configs in one folder (unless ``force``).

    ``saved`` is what will be written as ``config.yaml``; the package version is not
    compared, so a folder can be resumed after an upgrade.

    Raises:
        ResultsDirError: when ``out`` is not a folder, or holds other results.
    """
    if out.exists() and not out.is_dir():
        raise ResultsDirError(f"--out {out} exists and is not a folder")
    try:
        old = read_config(out)
    except DamagedConfigError as exc:
        if force:
            return
        raise ResultsDirError(str(exc)) from None
    if old is None:
        if completed_keys(out) and not force:
            raise ResultsDirError(f"{out} holds results but no config.yaml; use another --out or --force")
        return
    if not same_config(old, saved) and not force:
        raise ResultsDirError(f"{out} holds results of a different config; use another --out, "
                              "or --force to replace them")


def config_or_damaged(out: Path) -> dict[str, Any] | None:
    """:func:`read_config`, with a damaged file read as no config (for ``--force``)."""
    try:
        return read_config(out)
    except DamagedConfigError:
        return None


def clear_results(out: Path) -> None:
    """Remove the runs and snapshots of a results folder (for ``--force``)."""
    import shutil

    for sub in (RUNS, SNAPSHOTS, MANIFEST_ROWS):
        shutil.rmtree(out / sub, ignore_errors=True)
    for name in (MANIFEST, FACTS):
        with contextlib.suppress(FileNotFoundError):
            (out / name).unlink()


def remove_stale_temp_files(out: Path) -> int:
    """Delete temporary files a killed writer left behind (never read as results)."""
    n = 0
    for d in (out, out / RUNS, out / SNAPSHOTS, out / MANIFEST_ROWS):
        if d.is_dir():
            for f in d.glob(".*.tmp"):
                with contextlib.suppress(FileNotFoundError):
                    f.unlink()
                    n += 1
    return n


# ---------------------------------------------------------------------------------------
# The manifest


def write_manifest_row(out: Path, key: str, row: dict[str, Any]) -> None:
    """Write run ``key``'s manifest row (atomically; before the run's Parquet)."""
    write_text(json.dumps(row) + "\n", manifest_row_path(out, key))


def rebuild_manifest(out: Path) -> int:
    """Rewrite ``out/manifest.jsonl`` from the per-run rows of the completed runs.

    Returns the number of rows.
    """
    done = completed_keys(out)
    rows = []
    for f in sorted((out / MANIFEST_ROWS).glob("*.json")):
        if f.name.startswith(".") or f.stem not in done:
            continue
        try:
            rows.append(json.loads(f.read_text()))
        except (OSError, ValueError):  # pragma: no cover - written atomically
            continue
    rows.sort(key=lambda r: (str(r.get("finished_at", "")), str(r.get("key", ""))))
    write_text("".join(json.dumps(r) + "\n" for r in rows), out / MANIFEST)
    return len(rows)


def read_manifest(out: str | Path) -> list[dict[str, Any]]:
    """The manifest's rows; a line that is not complete JSON (truncated) is skipped."""
    p = Path(out) / MANIFEST
    if not p.is_file():
        return []
    rows = []
    for line in p.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------
# Opening a folder for writing: the one opener of dynrl run and dynrl sweep


@dataclass(frozen=True)
class OpenedResults:
    """A results folder held by :func:`open_results`: its path, the runs already
    finished there, and why each damaged result file was deleted."""

    out: Path
    done: set[str]
    damaged: dict[str, str]


@contextlib.contextmanager
def open_results(out: Path, saved: dict[str, Any], force: bool, expected: Mapping[str, int]
                 ) -> Iterator[OpenedResults]:
    """Open ``out`` to write the results whose ``config.yaml`` is ``saved``, holding its
    lock for the block.

    In order: refuse a folder of other results (before anything is created), create
    the folder, take its lock, check again (another writer may have been first),
    clear it for ``--force`` when it holds another config, delete temporary files a
    killed writer left, write ``config.yaml``, and sort the runs ``expected``
    (key -> episodes) into finished and damaged (:func:`check_runs`).

    Raises:
        ResultsDirError: when ``out`` holds results of another config and not ``force``.
        LockedError: when another process writes ``out``.
        OSError: when the folder cannot be created or written.
    """
    check_results_dir(out, saved, force)
    out.mkdir(parents=True, exist_ok=True)
    with lock.results_lock(out):
        check_results_dir(out, saved, force)
        old = config_or_damaged(out)
        if force and (old is None or not same_config(old, saved)):
            clear_results(out)
        remove_stale_temp_files(out)
        write_yaml(saved, config_path(out))
        done, damaged = check_runs(out, expected)
        yield OpenedResults(out, done, damaged)


def os_error(exc: OSError, doing: str = "write") -> str:
    """One line for a failed file operation: which file, and what the OS said."""
    name = exc.filename if exc.filename is not None else "a file"
    if exc.errno == errno.ENOSPC:
        return (f"no space left on the device while writing {name}; finished runs are saved: "
                "free some space and run the same command to resume")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"cannot {doing} {name}: {exc.strerror} (check the folder's permissions, or use another --out)"
    return f"cannot {doing} {name}: {exc.strerror or exc}"

