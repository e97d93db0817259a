"""Compare two results folders record for record: every run's per-episode table and every
snapshot array must be bit-identical (the Parquet metadata may differ in wording only if
the resolved config is the same). Exit 0 when identical, 1 otherwise.

    python docs/scripts/compare_results.py results/check-before results/check-after
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq


def compare(a: Path, b: Path) -> list[str]:
    problems: list[str] = []
    for sub, suffix in (("runs", ".parquet"), ("snapshots", ".npz")):
        na = {p.name for p in (a / sub).glob("*" + suffix)}
        nb = {p.name for p in (b / sub).glob("*" + suffix)}
        if na != nb:
            problems.append(f"{sub}: {len(na ^ nb)} files in only one folder")
        for name in sorted(na & nb):
            if suffix == ".parquet":
                ta, tb = pq.read_table(a / sub / name), pq.read_table(b / sub / name)
                if not ta.equals(tb):
                    problems.append(f"{sub}/{name}: records differ")
            else:
                with np.load(a / sub / name) as za, np.load(b / sub / name) as zb:
                    if set(za.files) != set(zb.files) or any(
                            not np.array_equal(za[k], zb[k]) for k in za.files):
                        problems.append(f"{sub}/{name}: arrays differ")
    return problems


def main() -> int:
    a, b = Path(sys.argv[1]), Path(sys.argv[2])
    problems = compare(a, b)
    n = len(list((a / "runs").glob("*.parquet")))
    for p in problems[:20]:
        print(p)
    print(f"{n} runs compared: " + ("identical" if not problems else f"{len(problems)} differ"))
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
