"""Reading results folders without loading them whole (pyarrow).

- :func:`run_index`: one row per run, from the Parquet footers alone: a run file's key
  columns (method, change, seed, swept values) are constant, so their statistics
  (min = max) give their values without reading any data page.
- :func:`read_curves`: the per-episode curves of chosen runs as (R, T) arrays, only the
  columns asked for.
- :func:`load_results`: a filtered view (methods, detectors, change kinds and starts,
  a seed range, an episode range, columns) as a pandas DataFrame, reading only the files
  and rows that match: what a notebook needs to look at part of a huge folder.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Per-episode columns: never constant in a run, never in the index.
CURVE_COLUMNS = ("episode", "steps", "detections", "truncated", "wall_end_x", "entropy",
                 "plan_updates")


def run_files(folder: str | Path) -> list[Path]:
    """The run files of a results folder (the store's listing)."""
    from dynrl_cli.experiment import store

    return store.run_files(folder)


def _stat_value(v: Any) -> Any:
    return v.decode() if isinstance(v, bytes) else v


def _footer(path: Path) -> list[dict[str, Any]] | None:
    """The constant columns of one run file from its footer, or None when some column is
    not constant in it (a file with several runs) and the data must be read."""
    import pyarrow.parquet as pq

    md = pq.read_metadata(path)
    row: dict[str, Any] = {"file": str(path), "episodes": md.num_rows}
    schema = md.schema
    for i in range(md.num_columns):
        name = schema.column(i).name
        if name in CURVE_COLUMNS:
            continue
        vals: set[Any] = set()
        for g in range(md.num_row_groups):
            c = md.row_group(g).column(i)
            st = c.statistics
            if st is None:
                return None
            if st.null_count == c.num_values:
                vals.add(None)
            elif st.has_min_max and st.null_count == 0 and st.min == st.max:
                vals.add(_stat_value(st.min))
            else:
                return None
        if len(vals) != 1:
            return None
        row[name] = vals.pop()
    return [row]


def _read_keys(path: Path) -> list[dict[str, Any]]:
    """The constant columns of each run in a file, reading its data (the slow path)."""
    import pyarrow.parquet as pq

    names = [n for n in pq.read_schema(path).names if n not in CURVE_COLUMNS]
    t = pq.read_table(path, columns=names).to_pandas()
    rows = []
    for key, part in t.groupby("run_key", sort=True):
        r = {c: part[c].iloc[0] for c in names}
        r.update({"file": str(path), "episodes": len(part), "run_key": key})
        rows.append(r)
    return rows


def index_rows(folders: Iterable[str | Path]) -> list[dict[str, Any]]:
    """:func:`run_index` as a list of dicts (no pandas), sorted by run key.

    Raises:
        FileNotFoundError: a folder without run files.
    """
    rows: list[dict[str, Any]] = []
    for folder in folders:
        files = run_files(folder)
        if not files:
            raise FileNotFoundError(f"no results under {Path(folder) / 'runs'}")
        for p in files:
            got = _footer(p)
            for r in got if got is not None else _read_keys(p):
                r["folder"] = str(folder)
                rows.append(r)
    return sorted(rows, key=lambda r: str(r.get("run_key")))


def run_index(folders: Iterable[str | Path]) -> Any:
    """One row per run of the folders (a pandas DataFrame): its constant columns, ``file``,
    ``folder`` and ``episodes`` (rows), sorted by run key.

    Raises:
        FileNotFoundError: a folder without run files.
    """
    import pandas as pd

    return pd.DataFrame(index_rows(folders))


def read_curves(files: Sequence[str], keys: Sequence[str], columns: Sequence[str], episodes: int,
                dtypes: dict[str, Any]) -> dict[str, np.ndarray]:
    """The curves of runs (``files[i]`` holds run ``keys[i]``) as arrays of shape
    (R, ``episodes``), ordered by episode; only ``columns`` are read."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    out = {c: np.empty((len(files), episodes), dtype=dtypes.get(c, np.float64)) for c in columns}
    for i, (f, k) in enumerate(zip(files, keys, strict=True)):
        pf = pq.ParquetFile(f)
        t = pf.read(columns=["run_key", "episode", *columns], use_threads=False)
        if _footer(Path(f)) is None and t.num_rows:  # a file of several runs: keep this one's rows
            t = t.filter(pc.equal(t.column("run_key"), k))
        ep = _numpy(t.column("episode"))
        order = np.argsort(ep, kind="stable") if np.any(np.diff(ep) < 0) else slice(None)
        for c in columns:
            out[c][i] = _numpy(t.column(c))[order][:episodes]
    return out


def _numpy(col: Any) -> np.ndarray:
    """A numeric or boolean Arrow column as numpy, straight from its buffers (Arrow's own
    conversion imports pandas, some 45 MB, for nothing here); nulls take the slow path."""
    import pyarrow as pa

    a = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if a.null_count or not (pa.types.is_integer(a.type) or pa.types.is_floating(a.type)
                            or pa.types.is_boolean(a.type)):
        return np.asarray(a.to_numpy(zero_copy_only=False))
    buf = a.buffers()[1]
    if pa.types.is_boolean(a.type):
        bits = np.unpackbits(np.frombuffer(buf, dtype=np.uint8), bitorder="little")
        return bits[a.offset:a.offset + len(a)].astype(bool)
    dt = np.dtype(a.type.to_pandas_dtype())
    return np.frombuffer(buf, dtype=dt, count=len(a), offset=a.offset * dt.itemsize)


def _as_list(v: Any) -> list[Any] | None:
    if v is None:
        return None
    return [v] if isinstance(v, str | int | float) else list(v)


def load_results(path: str | Path | Sequence[str | Path], *, methods: Any = None, detectors: Any = None,
                 kinds: Any = None, starts: Any = None, seeds: Any = None,
                 episodes: tuple[int, int] | range | None = None,
                 columns: Sequence[str] | None = None) -> Any:
    """A filtered view of one or more results folders as a pandas DataFrame, one row per
    episode, sorted by run key and episode.

    Args:
        path: a results folder (or several, read as one table).
        methods, detectors, kinds, starts: keep runs whose ``method``, ``detector``,
            ``change_kind``, ``change_start`` is one of these (a value or a list).
        seeds: ``(lo, hi)`` or a ``range``: keep seeds lo <= s < hi (as for episodes);
            or a list of seeds.
        episodes: ``(lo, hi)`` or a ``range``: keep episodes lo <= e < hi.
        columns: the columns to return (default: all; a name no file has is left out).

    Only the matching run files are opened (chosen from their footers), and only the
    matching rows and asked columns are read.

    Raises:
        FileNotFoundError: a folder without run files.
        dynrl_cli.experiment.store.ResultsReadError: a run file that does not read back
            (the message names it and the fix).
    """
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    folders = [path] if isinstance(path, str | Path) else list(path)
    rows = _index_checked(folders)
    keep = np.ones(len(rows), dtype=bool)
    for col, want in (("method", methods), ("detector", detectors), ("change_kind", kinds),
                      ("change_start", starts)):
        w = _as_list(want)
        if w is not None:
            keep &= np.array([r.get(col) in w for r in rows], dtype=bool)
    if seeds is not None:
        sd = np.array([r.get("seed", -1) for r in rows])
        if isinstance(seeds, tuple) and len(seeds) == 2:
            keep &= (sd >= seeds[0]) & (sd < seeds[1])
        else:
            keep &= np.isin(sd, list(seeds))
    files = list(dict.fromkeys(r["file"] for r, k in zip(rows, keep, strict=True) if k))
    if not files:
        return pd.DataFrame(columns=list(columns) if columns else None)
    flt = None
    if episodes is not None:
        lo, hi = (episodes.start, episodes.stop) if isinstance(episodes, range) else episodes
        flt = [("episode", ">=", int(lo)), ("episode", "<", int(hi))]
    tables = []
    for f in files:
        try:
            cols = None
            if columns:
                have = set(pq.read_schema(f).names)
                cols = [c for c in columns if c in have]
            tables.append(pq.read_table(f, columns=cols, filters=flt))
        except (pa.ArrowException, OSError) as exc:
            raise _damaged(f, exc) from None
    table = pa.concat_tables(tables, promote_options="default")
    if "run_key" in table.column_names and "episode" in table.column_names:
        table = table.sort_by([("run_key", "ascending"), ("episode", "ascending")])
    return table.to_pandas()


def _damaged(f: str | Path, exc: BaseException) -> OSError:
    from dynrl_cli.experiment.store import ResultsReadError

    first = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
    return ResultsReadError(f"{f} is damaged ({first}); delete it and run the same command again to "
                            "recompute it")


def _index_checked(folders: Sequence[str | Path]) -> list[dict[str, Any]]:
    """:func:`index_rows`, naming a run file whose footer does not read back."""
    import pyarrow as pa

    try:
        return index_rows(folders)
    except (pa.ArrowException, OSError) as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        import pyarrow.parquet as pq

        for folder in folders:
            for f in run_files(folder):
                try:
                    pq.read_metadata(f)
                except Exception as e:  # pyarrow raises several kinds for a damaged file
                    raise _damaged(f, e) from None
        raise
