"""Results on disk: atomic Parquet files, one per run, read back as one table.

This is the only module that knows the layout of a results directory::

    DIR/config.yaml            the resolved config and the package version
    DIR/runs/<key>.parquet     one row per episode of run <key>
    DIR/snapshots/<key>.npz    Q-tables and per-state detection counts at chosen episodes,
                               and every detection of the run as (episode, state)
    DIR/manifest.d/<key>.json  the manifest row of run <key>, written before its Parquet
    DIR/manifest.jsonl         the manifest: the rows of the finished runs, rebuilt whole
    DIR/.lock                  the folder's lock (:mod:`dynrl_cli.experiment.lock`)
    DIR/.dynrl-results         the marker: this folder was made by dynrl (see below)

A folder is taken as a results folder only when it is new, empty, or marked: it holds
the marker, or (folders of earlier versions) a ``config.yaml`` that dynrl wrote. Any
other non-empty folder is refused, so that dynrl never writes into, nor with ``--force``
deletes from, a folder it did not make; and ``--force`` deletes only files of the names
dynrl gives them (``runs/<key>.parquet``, ``snapshots/<key>.npz``, ...), never a whole
sub-folder.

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
import contextvars
import errno
import functools
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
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
#: The marker file of a results folder (written by dynrl when it first opens the folder).
MARKER = ".dynrl-results"
#: The name of a run's files: ``<config hash>-s<seed>``.
_RUN_KEY = re.compile(r"[0-9a-f]{12}-s[0-9]+")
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
    ("plan_updates", pa.int64()),  # planning updates of the episode; tables before it lack it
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


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Write ``path`` by ``write(tmp)`` to a hidden temporary file in the same folder,
    then rename it: a reader never sees half a file, a killed writer leaves none. The
    folder must exist. Not synced to disk (a figure is drawn again, a run is not)."""
    _atomic_write(path, write, make_parent=False, sync=False)


#: The staging folder of the writes of this thread (a Dask task's), or None: see :func:`staged`.
_STAGING: contextvars.ContextVar[Path | None] = contextvars.ContextVar("dynrl_staging", default=None)
#: Prefix of the staging folders of a Dask sweep in its results folder.
STAGING_PREFIX = ".staging-"


@contextlib.contextmanager
def staged(folder: Path) -> Iterator[None]:
    """Within the block (in this thread), every file is first written in ``folder`` and
    then renamed into place. The sweep that made ``folder`` fences its tasks off by
    renaming it away (:func:`fence`): from then on no write of theirs can land, whether
    the task is still running on a cluster worker or not."""
    token = _STAGING.set(folder)
    try:
        yield
    finally:
        _STAGING.reset(token)


def new_staging(out: Path) -> Path:
    """A fresh staging folder in ``out`` for one sweep's tasks (see :func:`staged`)."""
    import uuid

    d = out / f"{STAGING_PREFIX}{uuid.uuid4().hex}"
    d.mkdir()
    return d


def fence(staging: Path) -> None:
    """Fence off the tasks writing through ``staging``: rename it away (atomic: a write
    that has not yet been renamed into place now fails), then delete it."""
    import shutil

    dead = staging.with_name(staging.name + ".fenced")
    try:
        os.rename(staging, dead)
    except FileNotFoundError:
        return
    shutil.rmtree(dead, ignore_errors=True)


def fence_all(out: Path) -> int:
    """Fence off the tasks of every earlier sweep of ``out`` (a client killed with its
    tasks still running on a cluster); returns how many staging folders there were."""
    import shutil

    n = 0
    if out.is_dir():
        for d in out.glob(f"{STAGING_PREFIX}*"):
            if not d.is_dir() or d.is_symlink():
                continue
            if d.name.endswith(".fenced"):
                shutil.rmtree(d, ignore_errors=True)
            else:
                fence(d)
            n += 1
    return n


def _atomic_write(path: Path, write: Callable[[str], None], make_parent: bool = True,
                  sync: bool = True) -> None:
    staging = _STAGING.get()
    # staged: the temporary file is made first (it fails once the staging folder is
    # fenced off), so a fenced task creates nothing, not even a folder
    folder = _made(path.parent) if make_parent and staging is None else path.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                   dir=staging if staging is not None else folder)
    except OSError as exc:
        if staging is not None or exc.errno is None or (exc.filename is not None and Path(exc.filename) == folder):
            raise  # it names the folder already
        raise OSError(exc.errno, exc.strerror, str(path)) from None  # name the file meant, not its temporary
    os.close(fd)
    if staging is not None:
        try:
            _made(path.parent)
        except BaseException:
            os.unlink(tmp)
            raise
    try:
        os.chmod(tmp, file_mode())  # mkstemp makes it 0600: readable by the owner only
        write(tmp)
        if sync:
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (tmp, None) and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, str(path)) from None  # name the file meant
        raise


def _made(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return folder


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


#: The arrays every snapshot file holds.
SNAPSHOT_ARRAYS = ("episodes", "q", "detections")


def snapshot_problem(out: Path, key: str) -> str | None:
    """Why the snapshot file of run ``key`` is damaged, or None when it is whole or absent
    (folders copied without their snapshots stay usable): it must open as a zip with the
    arrays of :data:`SNAPSHOT_ARRAYS`, each member within the file (a truncated or
    overwritten file fails here; the contents' checksums are verified when it is read)."""
    import zipfile

    p = snapshot_path(out, key)
    if not p.exists():
        return None
    try:
        with zipfile.ZipFile(p) as z:
            names = {n.removesuffix(".npy") for n in z.namelist()}
            missing = [a for a in SNAPSHOT_ARRAYS if a not in names]
            if missing:
                return f"its snapshot file lacks {', '.join(missing)}"
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        return f"its snapshot file is damaged ({str(exc)[:60] or type(exc).__name__})"
    return None


def read_snapshot(path: Path, names: Sequence[str]) -> dict[str, np.ndarray] | None:
    """The arrays ``names`` of a snapshot file (None when it lacks one of them).

    Raises:
        ResultsReadError: the file is damaged (named, with the fix).
    """
    import zipfile

    try:
        with np.load(path) as z:
            if not set(names) <= set(z.files):
                return None
            return {k: np.asarray(z[k]) for k in names}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        first = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
        raise ResultsReadError(f"{path} is damaged ({first}); delete it and run the same command "
                               "again to recompute its run") from None


def check_runs(out: Path, expected: Mapping[str, int]) -> tuple[set[str], dict[str, str]]:
    """Sort the result files of ``out`` for the runs ``expected`` (key -> episodes).

    Returns the keys of the finished runs and, for each damaged file, why; the damaged
    files (and their manifest rows) are deleted, so they are recomputed and never read.
    """
    done, bad = set(), {}
    for key in completed_keys(out) & set(expected):
        why = run_problem(out, key, expected[key]) or snapshot_problem(out, key)
        if why is None:
            done.add(key)
            continue
        bad[key] = why
        for f in (run_path(out, key), manifest_row_path(out, key), snapshot_path(out, key)):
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
    """A saved config without what does not change the runs it describes: the package
    version, the layout's file path (its content is in the config hash), the label
    ``name``, the order of the seeds, and a sweep file's own text and hash (their effect
    is in the resolved base and the points, whose config hashes cover the layouts)."""
    if isinstance(d, dict):
        return {k: (sorted(v, key=repr) if k == "seeds" and isinstance(v, list) else _comparable(v, k))
                for k, v in d.items()
                if k != "dynrl_version" and not (parent == "world" and k == "layout")
                and not (parent in ("", "config", "base") and k == "name")
                and not (parent == "" and k in ("sweep", "sweep_hash"))}
    if isinstance(d, list):
        return [_comparable(v, parent) for v in d]
    return d


def same_config(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two saved configs describe the same experiment (see :func:`_comparable`)."""
    return bool(_comparable(a) == _comparable(b))


def config_difference(old: dict[str, Any], new: dict[str, Any], most: int = 3) -> str:
    """What differs between two saved configs, as ``KEY: OLD there, NEW asked; ...``
    (at most ``most`` keys, the rest counted)."""
    from dynrl_cli.config import flatten
    from dynrl_cli.yamlio import show

    a, b = flatten(_comparable(old)), flatten(_comparable(new))
    keys = [k for k in list(a) + [k for k in b if k not in a] if a.get(k, "(none)") != b.get(k, "(none)")]
    # the hashes and a sweep's points follow from the rest: name them only when alone
    keys = [k for k in keys if k not in ("config_hash", "sweep_hash", "points")] or keys
    parts = [f"{k}: {show(a.get(k, '(none)'))} there, {show(b.get(k, '(none)'))} asked" for k in keys[:most]]
    if len(keys) > most:
        parts.append(f"and {len(keys) - most} more")
    return "; ".join(parts)


def is_marked(out: Path) -> bool:
    """Whether ``out`` is a folder dynrl made: it has the marker, or (earlier versions) a
    ``config.yaml`` dynrl wrote."""
    if (out / MARKER).is_file():
        return True
    try:
        old = read_config(out)
    except DamagedConfigError:
        return False
    return old is not None and "dynrl_version" in old


def foreign_problem(out: Path) -> str | None:
    """Why ``out`` cannot be used as a results folder (a non-empty folder dynrl did not
    make), or None."""
    if not out.is_dir() or is_marked(out):
        return None
    try:
        # the lock is taken before the marker is written: it alone is no content
        entries = sorted(p.name for p in out.iterdir() if p.name != lock.LOCK)
    except OSError as exc:
        return f"cannot list it: {exc.strerror or exc}"
    if not entries:
        return None
    return (f"--out {out} is not empty ({', '.join(entries[:3])}{', ...' if len(entries) > 3 else ''}) "
            f"and is not a dynrl results folder (it has no {MARKER}); give a new or empty folder "
            "(--force does not apply: dynrl deletes only files it wrote)")


def mark(out: Path) -> None:
    """Write the marker of a results folder (once)."""
    if not (out / MARKER).is_file():
        from dynrl_cli._version import __version__

        write_text(json.dumps({"written_by": "dynrl", "version": __version__}) + "\n", out / MARKER)


def check_results_dir(out: Path, saved: dict[str, Any], force: bool) -> None:
    """Refuse to mix results of different configs in one folder (unless ``force``).

    ``saved`` is what will be written as ``config.yaml``; the package version is not
    compared, so a folder can be resumed after an upgrade.

    Raises:
        ResultsDirError: when ``out`` is not a folder, or holds other results.
    """
    if out.exists() and not out.is_dir():
        raise ResultsDirError(f"--out {out} exists and is not a folder")
    foreign = foreign_problem(out)
    if foreign:
        raise ResultsDirError(foreign)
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
        raise ResultsDirError(f"{out} holds results of a different config "
                              f"({config_difference(old, saved)}); use another --out, "
                              "or --force to replace them" + _recomputed(old, saved))


def _recomputed(old: dict[str, Any], new: dict[str, Any]) -> str:
    """A note when ``--force`` would delete runs identical to runs asked for: the same
    config hash with other seeds."""
    h_old, h_new = old.get("config_hash"), new.get("config_hash")
    if h_old is None or h_old != h_new:
        return ""
    s_old = set((old.get("config") or {}).get("seeds") or [])
    s_new = set((new.get("config") or {}).get("seeds") or [])
    same = len(s_old & s_new)
    return (f" (--force would also recompute the {same} runs of the seeds both share, "
            "which are identical)") if same else ""


def config_or_damaged(out: Path) -> dict[str, Any] | None:
    """:func:`read_config`, with a damaged file read as no config (for ``--force``)."""
    try:
        return read_config(out)
    except DamagedConfigError:
        return None


def clear_results(out: Path) -> int:
    """Remove the runs and snapshots of a results folder (for ``--force``): only files
    of the names dynrl gives them (and their temporary files), never anything else in
    those folders; a sub-folder left empty is removed. Returns the files deleted."""
    n = 0
    for sub, suffix in ((RUNS, ".parquet"), (SNAPSHOTS, ".npz"), (MANIFEST_ROWS, ".json")):
        d = out / sub
        if not d.is_dir() or d.is_symlink():
            continue
        for f in d.iterdir():
            ours = f.name.endswith(suffix) and _RUN_KEY.fullmatch(f.name[: -len(suffix)])
            temp = f.name.startswith(".") and f.name.endswith(".tmp")
            if (ours or temp) and f.is_file() and not f.is_symlink():
                with contextlib.suppress(FileNotFoundError):
                    f.unlink()
                    n += 1
        with contextlib.suppress(OSError):
            d.rmdir()  # only when empty
    for name in (MANIFEST, FACTS):
        with contextlib.suppress(FileNotFoundError):
            (out / name).unlink()
    return n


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
        fence_all(out)  # tasks of a killed Dask client must not write under this lock
        remove_stale_temp_files(out)
        mark(out)
        write_yaml(saved, config_path(out))
        done, damaged = check_runs(out, expected)
        yield OpenedResults(out, done, damaged)


def os_error(exc: OSError, doing: str = "write", runs: bool = True) -> str:
    """One line for a failed file operation: which file, and what the OS said. ``runs``:
    the command writes runs (``run``, ``sweep``), which a rerun resumes; else (``plot``,
    ``findings``) a rerun starts again."""
    name = exc.filename if exc.filename is not None else "a file"
    if exc.errno == errno.ENOSPC:
        if not runs:
            return (f"no space left on the device while writing {name}: free some space and "
                    "run the same command again")
        return (f"no space left on the device while writing {name}; finished runs are saved: "
                "free some space and run the same command to resume")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"cannot {doing} {name}: {exc.strerror} (check the folder's permissions, or use another --out)"
    return f"cannot {doing} {name}: {exc.strerror or exc}"

