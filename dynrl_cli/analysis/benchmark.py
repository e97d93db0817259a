"""Time and peak memory of the analysis against the number of runs (docs/metrics.md,
"Large results folders"). Every measurement runs in its own process, so its peak
resident memory is its own.

    python -m dynrl_cli.analysis.benchmark plot DIR [DIR ...]     # dynrl plot of each folder
    python -m dynrl_cli.analysis.benchmark engines DIR            # the columnar engines compared

``plot`` runs ``dynrl plot`` (with this package) on each folder; make folders of any size
with ``python -m dynrl_cli.analysis.synthetic``. ``engines`` times the three reads the
analysis needs with pyarrow (the dependency used), and with DuckDB and Polars when they
are installed: the run index (one row per run), one group's curves as arrays, and a
filtered view as a pandas DataFrame.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dynrl_cli.experiment import store

KEYS = ["run_key", "method", "change_kind", "change_start", "change_duration", "seed"]
CURVES = ["run_key", "episode", "steps", "detections", "truncated", "entropy"]


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _task_pyarrow(d: Path, task: str) -> int:
    """The analysis's own code paths (dynrl_cli.analysis.results)."""
    from dynrl_cli.analysis import results as R

    if task == "index":  # from the files' footers: a run's key columns are constant (min = max)
        return len(R.index_rows([d]))
    keys = sorted(p.stem for p in store.run_files(d))[:20]
    if task == "group":
        got = R.read_curves([str(store.run_path(d, k)) for k in keys], keys, CURVES[2:], 5000, {})
        return int(got["steps"].sum())
    return len(R.load_results(d, methods="PD", starts=500, seeds=(0, 10), episodes=(0, 1000)))


def _task_duckdb(d: Path, task: str) -> int:
    import duckdb

    glob = str(store.run_path(d, "*"))
    con = duckdb.connect()
    if task == "index":
        return len(con.execute(f"select {', '.join(KEYS)} from read_parquet('{glob}', union_by_name=true) "
                               "where episode = 0").fetchall())
    keys = sorted(p.stem for p in store.run_files(d))[:20]
    if task == "group":
        files = ", ".join(f"'{d / 'runs' / k}.parquet'" for k in keys)
        return int(con.execute(f"select sum(steps) from read_parquet([{files}])").fetchone()[0])
    q = (f"select * from read_parquet('{glob}', union_by_name=true) where method = 'PD' and change_start = 500 "
         "and seed <= 9 and episode < 1000")
    return len(con.execute(q).df())


def _task_polars(d: Path, task: str) -> int:
    import polars as pl

    lf = pl.scan_parquet(str(store.run_path(d, "*")), missing_columns="insert", extra_columns="ignore")
    if task == "index":
        return lf.filter(pl.col("episode") == 0).select(KEYS).collect().height
    keys = sorted(p.stem for p in store.run_files(d))[:20]
    if task == "group":
        g = pl.scan_parquet([str(store.run_path(d, k)) for k in keys]).select(CURVES).collect()
        return int(g["steps"].sum())
    f = ((pl.col("method") == "PD") & (pl.col("change_start") == 500) & (pl.col("seed") <= 9)
         & (pl.col("episode") < 1000))
    return len(lf.filter(f).collect().to_pandas())


def _child(engine: str, d: Path, task: str) -> None:
    fn = {"pyarrow": _task_pyarrow, "duckdb": _task_duckdb, "polars": _task_polars}[engine]
    t0 = time.perf_counter()
    n = fn(d, task)
    print(json.dumps({"engine": engine, "task": task, "seconds": round(time.perf_counter() - t0, 3),
                      "peak_mb": round(_peak_mb(), 1), "result": n}))


def _measure(cmd: list[str]) -> dict[str, Any]:
    """Run ``cmd``; its wall time, its own peak resident memory (``wait4``) and output."""
    import tempfile

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        dt = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {"seconds": round(dt, 2), "peak_mb": round(usage.ru_maxrss / 1024.0, 1), "rc": proc.returncode,
                "stdout": out.read(), "stderr": err.read()[-2000:]}


def bench_plot(dirs: Sequence[Path], extra: Sequence[str] = ()) -> list[dict[str, Any]]:
    """``dynrl plot`` of each folder in a fresh process: runs, seconds, its peak RSS (MB)."""
    rows = []
    for d in dirs:
        runs = len(list(store.run_files(d)))
        out = d.parent / f"{d.name}-bench-figures"
        m = _measure([sys.executable, "-m", "dynrl_cli.cli", "plot", str(d), "--out", str(out), *extra])
        rows.append({"folder": str(d), "runs": runs, "seconds": m["seconds"], "peak_mb": m["peak_mb"],
                     "rc": m["rc"]})
        print(json.dumps(rows[-1]), flush=True)
        if m["rc"]:
            print(m["stderr"], file=sys.stderr)
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    p = sub.add_parser("plot")
    p.add_argument("dirs", type=Path, nargs="+")
    p.add_argument("--param", "-p", action="append", default=[])
    e = sub.add_parser("engines")
    e.add_argument("dir", type=Path)
    e.add_argument("--only", nargs="*", default=["pyarrow", "duckdb", "polars"])
    c = sub.add_parser("_child")
    c.add_argument("engine")
    c.add_argument("dir", type=Path)
    c.add_argument("task")
    a = ap.parse_args(argv)
    if a.mode == "_child":
        _child(a.engine, a.dir, a.task)
    elif a.mode == "plot":
        bench_plot(sorted(a.dirs, key=lambda d: len(list(store.run_files(d)))),
                   [x for p_ in a.param for x in ("--param", p_)])
    else:
        for engine in a.only:
            for task in ("index", "group", "filter"):
                m = _measure([sys.executable, "-m", "dynrl_cli.analysis.benchmark", "_child", engine,
                              str(a.dir), task])
                got = json.loads(m["stdout"]) if m["rc"] == 0 else {"engine": engine, "task": task,
                                                                     "error": m["stderr"].strip()[-300:]}
                got["process_peak_mb"] = m["peak_mb"]
                print(json.dumps(got), flush=True)


if __name__ == "__main__":
    main()
