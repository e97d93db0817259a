"""The runs of ``dynrl findings``, each reduced to the few window sums the findings use.

The findings (:mod:`dynrl_cli.analysis.findings`) need, per run, sums of its steps and
detections over a handful of episode windows (the influence window after each change
start and the pre-change window, the detection windows, the no-change rate windows).
:func:`read_runs` reads a folder variant by variant: the run index (Parquet footers) says
which windows each run needs, then each run's ``steps``, ``detections`` and ``episode``
columns are read, summed over its windows and dropped. Memory follows the number of runs
times a few numbers, not the table. :func:`runs_from_frame` gives the same from a pandas
table (the library's earlier entry point).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The columns that make a run (with its ``run_key`` where the table has one).
IDENTITY = ("method", "change_kind", "change_start", "change_duration", "seed")
#: PD's no-change detection rate windows (finding F5).
LATE = ((1500, 3000), (3000, 5000))
#: A window "to the end of the run" (episodes after the change start).
END = 10 ** 9
#: The influence windows findings 1 and 2 are also reported over (episodes after t_ES;
#: :data:`END`: to the last episode), fixed before looking at the data.
WINDOWS = (200, 500, 1000, 2000, END)


def as_windows(window: int | Sequence[int]) -> tuple[int, ...]:
    """One influence window or several, as a tuple."""
    return (int(window),) if isinstance(window, int | np.integer) else tuple(int(w) for w in window)


def window_name(w: int) -> str:
    """``"1000"``, or ``"end"`` for :data:`END`."""
    return "end" if w >= END else str(w)


@dataclass
class Run:
    """One run: what it is and the sums over the windows it was asked for."""

    method: str
    kind: str
    start: int
    duration: int
    seed: int
    episodes: int
    """Rows of the run (its episodes 0 .. episodes - 1)."""
    last: int = -1
    """Its largest episode number."""
    sums: dict[tuple[str, int, int], tuple[float, int]] = field(default_factory=dict)
    """(column, lo, hi) -> (sum over lo <= episode < hi, rows counted)."""
    where: tuple[str, dict[str, Any] | None] = ("", None)
    """Its file and, for a file of several runs, the identity values that select its rows."""
    borrowed_from: str = ""
    """The reference variant this (QL) run was taken from (:func:`read_runs`), if any."""

    @property
    def changes(self) -> bool:
        return self.kind != "none"

    def sum(self, col: str, lo: int, hi: int) -> tuple[float, int]:
        return self.sums.get((col, int(lo), int(hi)), (0.0, 0))


def needs(runs: Sequence[Run], window: int | Sequence[int]) -> list[set[tuple[str, int, int]]]:
    """The windows each run of one variant is summed over (see the module docstring), for
    one influence window or several."""
    changed = [r for r in runs if r.changes]
    dur = changed[0].duration if changed else 175
    out: list[set[tuple[str, int, int]]] = [set() for _ in runs]
    # influence is measured against QL's no-change run of the same seed, for every method
    ctl = [i for i, r in enumerate(runs) if not r.changes and r.method == "QL"]
    for i, r in enumerate(runs):
        if r.changes:
            s = r.start
            out[i].add(("steps", max(0, s - 100), s))
            for w in as_windows(window):
                out[i].add(("steps", s, s + w))
                for j in ctl:
                    if runs[j].seed == r.seed:
                        hi = min(s + w, r.episodes, runs[j].episodes)
                        out[i].add(("steps", s, hi))
                        out[j].add(("steps", s, hi))
            if r.method == "PD":
                out[i] |= {("detections", s, s + dur + 200), ("detections", 0, s)}
        elif r.method == "PD":
            out[i] |= {("detections", lo, hi) for lo, hi in LATE}
    return out


def reduce(run: Run, episode: np.ndarray, cols: dict[str, np.ndarray], want: Iterable[tuple[str, int, int]]) -> None:
    """Fill ``run.sums`` for ``want`` from its rows."""
    ep = np.asarray(episode)
    run.last = int(ep.max()) if ep.size else -1
    for col, lo, hi in want:
        m = (ep >= lo) & (ep < hi)
        run.sums[(col, lo, hi)] = (float(np.asarray(cols[col])[m].sum()), int(m.sum()))


def _value(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def runs_from_frame(df: Any, window: int | Sequence[int], by: str | None = None) -> Iterator[tuple[Any, list[Run]]]:
    """(variant, its runs) of a pandas table with the columns of :data:`IDENTITY`,
    ``episode``, ``steps`` and ``detections``, variants in sorted order."""
    keys = [c for c in ("run_key", *IDENTITY) if c in df.columns]
    variants = [("all", df)] if by is None else list(df.groupby(by))
    for name, d in variants:
        runs, parts = [], []
        for key, part in d.groupby(keys, sort=False):
            k = dict(zip(keys, key if isinstance(key, tuple) else (key,), strict=True))
            runs.append(Run(str(k["method"]), str(k["change_kind"]), int(k["change_start"]),
                            int(k["change_duration"]), int(k["seed"]), len(part)))
            parts.append(part)
        for r, part, want in zip(runs, parts, needs(runs, window), strict=True):
            reduce(r, part.episode.to_numpy(), {"steps": part.steps.to_numpy(np.float64),
                                                 "detections": part.detections.to_numpy(np.float64)}, want)
        yield _value(name), runs


def by_columns(by: str | None) -> list[str]:
    """The columns of ``--by``: none, one, or several separated by commas."""
    return [c.strip() for c in (by or "").split(",") if c.strip()]


def _name(row: dict[str, Any], cols: Sequence[str]) -> Any:
    """A run's variant: ``"all"`` without columns, the value of one column, or the values
    of several joined by "/" (missing if any is missing)."""
    if not cols:
        return "all"
    vals = [row.get(c) for c in cols]
    if len(cols) == 1:
        return vals[0]
    return None if any(_missing(v) for v in vals) else "/".join(str(_value(v)) for v in vals)


def _metas(folder: Path, by: str | None) -> list[tuple[Any, Run]]:
    """(variant, run without sums) of every run of a folder, from the footers (a file of
    several runs is read for its identity columns)."""
    import pyarrow.parquet as pq

    from dynrl_cli.analysis.results import _footer, run_files

    cols = by_columns(by)
    out: list[tuple[Any, Run]] = []
    for f in run_files(folder):
        got = _footer(f)
        if got is not None:
            row = got[0]
            if any(c not in row for c in IDENTITY):
                raise KeyError(sorted(c for c in IDENTITY if c not in row)[0])
            v = _name(row, cols)
            out.append((v, Run(str(row["method"]), str(row["change_kind"]), int(row["change_start"]),
                               int(row["change_duration"]), int(row["seed"]), int(row["episodes"]),
                               where=(str(f), None))))
            continue
        names = set(pq.read_schema(f).names)
        ident = [c for c in ("run_key", *IDENTITY) if c in names] + [c for c in cols if c in names]
        t = pq.read_table(f, columns=ident).to_pylist()
        seen: dict[tuple[Any, ...], int] = {}
        for row in t:
            k = tuple(row[c] for c in ident)
            seen[k] = seen.get(k, 0) + 1
        for k, n in seen.items():
            row = dict(zip(ident, k, strict=True))
            v = _name(row, cols)
            out.append((v, Run(str(row["method"]), str(row["change_kind"]), int(row["change_start"]),
                               int(row["change_duration"]), int(row["seed"]), n, where=(str(f), row))))
    return out


def split_kinds(by_variant: dict[Any, list[Run]]) -> dict[Any, list[Run]]:
    """A variant whose runs change the world in several ways becomes one variant per
    change kind (named "variant/kind"), each with the variant's no-change runs: a finding
    is about one kind of change."""
    out: dict[Any, list[Run]] = {}
    for v, runs in by_variant.items():
        kinds = sorted({r.kind for r in runs if r.changes})
        if len(kinds) <= 1:
            out[v] = runs
            continue
        for k in kinds:
            out[f"{v}/{k}"] = [r for r in runs if r.kind == k or not r.changes]
    return out


def borrow_reference(by_variant: dict[Any, list[Run]], reference: str) -> dict[Any, list[Run]]:
    """Give each variant without QL runs of its own the QL runs of the ``reference``
    variant (its name, or names starting with "reference/") with the same change kind,
    start and duration, and its QL no-change runs: the common reference of a sweep whose
    rows are detector and reaction settings and whose QL runs are a row of their own (or
    another folder's). Copies, so each variant sums them over its own windows."""
    from dataclasses import replace

    if not reference:
        return by_variant
    ref = [r for v, runs in by_variant.items() if str(v) == reference or str(v).startswith(f"{reference}/")
           for r in runs if r.method == "QL"]
    if not ref:
        return by_variant
    out: dict[Any, list[Run]] = {}
    for v, runs in by_variant.items():
        changes = {(r.kind, r.start, r.duration) for r in runs if r.changes}
        if any(r.method == "QL" for r in runs) or not changes:
            out[v] = runs
            continue
        extra = [replace(r, sums={}, borrowed_from=reference) for r in ref
                 if (r.kind, r.start, r.duration) in changes or not r.changes]
        out[v] = runs + extra
    return out


def read_runs(folders: Sequence[str | Path], window: int | Sequence[int], by: str | None = None, reference: str = ""
              ) -> Iterator[tuple[Any, list[Run]]]:
    """(variant, its runs with their sums) of the folders read as one table, one variant
    at a time, in sorted order of the variants (runs without a value of ``by`` left out).
    ``by``: one column or several, comma-separated; a variant of several change kinds is
    split by kind (:func:`split_kinds`); variants without QL runs take the ``reference``
    variant's (:func:`borrow_reference`).

    Raises:
        KeyError: a run file without one of the :data:`IDENTITY` columns (named).
    """
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from dynrl_cli.analysis.results import _numpy

    metas = [m for d in folders for m in _metas(Path(d), by)]
    by_variant: dict[Any, list[Run]] = {}
    for v, r in metas:
        if not _missing(v):
            by_variant.setdefault(_value(v), []).append(r)
    by_variant = borrow_reference(split_kinds(by_variant), reference)
    for v in sorted(by_variant, key=lambda x: (str(type(x)), x)):
        runs = by_variant[v]
        for r, want in zip(runs, needs(runs, window), strict=True):
            f, sel = r.where
            t = pq.read_table(f, columns=["episode", "steps", "detections", *(sel or {})])
            for c, val in (sel or {}).items():
                t = t.filter(pc.equal(t.column(c), val))
            reduce(r, _numpy(t.column("episode")), {c: _numpy(t.column(c)).astype(np.float64)
                                                    for c in ("steps", "detections")}, want)
        yield v, runs


# ---------------------------------------------------------------------------------------
# dynrl findings: several results folders, checked, then read variant by variant


class ResultsInputError(ValueError):
    """Results folders that cannot be read for a table; the message is for the user."""


#: The columns the findings read (and the variants' column, when present).
FINDINGS_COLUMNS = frozenset({"method", "change_kind", "change_start", "change_duration", "seed",
                              "episode", "steps", "detections"})


def read_folders(dirs: Sequence[str | Path], by: str | None, window: int | Sequence[int], reference: str = ""
                  ) -> tuple[list[Any], str | None]:
    """Every run of ``dirs`` reduced to the window sums the findings use, variant by
    variant (no table in memory), and the column naming the variants (``by``, or
    ``variant`` when the runs have it).

    Every run file's footer is read first, so a damaged file is named before any data
    is read.

    Raises:
        ResultsInputError: a folder missing or without runs, a damaged run file, a
            missing column, or ``by`` not a column.
    """
    import pyarrow.parquet as pq

    from dynrl_cli.experiment import store

    names: set[str] = set()
    for d in map(Path, dirs):
        if not d.is_dir():
            raise ResultsInputError(f"results folder not found: {d}")
        files = store.run_files(d)
        if not files:
            raise ResultsInputError(f"no results under {d / store.RUNS}")
        for f in files:  # footers only: name a damaged file before reading any data
            try:
                pq.read_metadata(f)
            except Exception as exc:  # pyarrow raises several kinds for a damaged file
                first = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
                raise ResultsInputError(
                    f"cannot read the results in {d}: {f} is damaged ({first}); delete it and run "
                    "the same command again to recompute it") from None
        names |= set(pq.read_schema(files[0]).names)
    missing = FINDINGS_COLUMNS - names
    if missing:
        raise ResultsInputError(f"results lack the columns {sorted(missing)}")
    col = by or ("variant" if "variant" in names else None)
    unknown = [c for c in by_columns(col) if c not in names]
    if col is not None and (unknown or not by_columns(col)):
        raise ResultsInputError(f"--by {(unknown or [col])[0]}: no such column (have: {', '.join(sorted(names))})")
    try:  # variant by variant, each run reduced to its window sums
        variants = list(read_runs([Path(d) for d in dirs], window, col, reference))
    except FileNotFoundError as exc:
        raise ResultsInputError(str(exc)) from None
    except (OSError, ValueError, KeyError) as exc:  # a damaged run file
        first = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
        raise ResultsInputError(
            f"cannot read the results in {', '.join(str(d) for d in dirs)}: {first}") from None
    return variants, col
