"""Results on disk: atomic Parquet files, one per run, read back as one table.

Layout of a results directory::

    DIR/config.yaml            the resolved config and the package version
    DIR/runs/<key>.parquet     one row per episode of run <key>
    DIR/snapshots/<key>.npz    Q-tables and per-state detection counts at chosen episodes,
                               and every detection of the run as (episode, state)

Every file is written to a hidden temporary name in the same folder and then renamed,
so a reader never sees half a file: a run is complete exactly when its Parquet exists.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

RUNS = "runs"
SNAPSHOTS = "snapshots"
CONFIG = "config.yaml"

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


def _atomic_write(path: Path, write: Callable[[str], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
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


def completed_keys(out: Path) -> set[str]:
    """Keys of the runs whose results are on disk (temporary files do not count)."""
    d = out / RUNS
    if not d.is_dir():
        return set()
    return {p.stem for p in d.glob("*.parquet") if not p.name.startswith(".")}


def read_results(out: str | Path, columns: list[str] | None = None, pattern: str = "*") -> pa.Table:
    """Runs of a results directory as one table, sorted by run and episode.

    Args:
        columns: read only these columns (those a file lacks are skipped), to save memory.
        pattern: glob of the run keys to read, e.g. ``"<config hash>-s*"`` for one point.
    """
    d = Path(out) / RUNS
    files = sorted(p for p in d.glob(f"{pattern}.parquet") if not p.name.startswith("."))
    if not files:
        raise FileNotFoundError(f"no results under {d}")
    tables = []
    for p in files:
        cols = None
        if columns is not None:
            names = set(pq.read_schema(p).names)
            cols = [c for c in columns if c in names]
        tables.append(pq.read_table(p, columns=cols))
    table = pa.concat_tables(tables, promote_options="default")
    if "run_key" in table.column_names and "episode" in table.column_names:
        table = table.sort_by([("run_key", "ascending"), ("episode", "ascending")])
    return table


def read_config(out: str | Path) -> dict[str, Any] | None:
    p = Path(out) / CONFIG
    if not p.is_file():
        return None
    data = yaml.safe_load(p.read_text())
    return data if isinstance(data, dict) else None


class ResultsDirError(ValueError):
    """A results folder that cannot take these results; the message is for the user."""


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
    old = read_config(out)
    if old is None:
        if completed_keys(out) and not force:
            raise ResultsDirError(f"{out} holds results but no config.yaml; use another --out or --force")
        return
    if not same_config(old, saved) and not force:
        raise ResultsDirError(f"{out} holds results of a different config; use another --out, "
                              "or --force to replace them")


def clear_results(out: Path) -> None:
    """Remove the runs and snapshots of a results folder (for ``--force``)."""
    import shutil

    for sub in (RUNS, SNAPSHOTS, "manifest.d"):
        shutil.rmtree(out / sub, ignore_errors=True)
