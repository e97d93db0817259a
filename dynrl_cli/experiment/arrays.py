"""Arrow columns built straight from NumPy buffers.

``pyarrow.array`` (and ``pyarrow.scalar``) check every argument against pandas' types,
which imports pandas, about 0.3 s, in a process that never needs it: a ``dynrl run``
writes a few numeric and constant columns per run. These build the same arrays (equal
values, types and Parquet bytes) from buffers, so a run or a sweep worker does not import
pandas. Anything else falls back to ``pyarrow.array``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa

_NUMERIC = {np.dtype(np.int64): pa.int64(), np.dtype(np.float64): pa.float64(),
            np.dtype(np.int32): pa.int32(), np.dtype(np.float32): pa.float32()}


def numeric(values: np.ndarray) -> pa.Array:
    """A 1-d int64/float64/int32/float32/bool NumPy array as an Arrow array (no nulls)."""
    arr = np.ascontiguousarray(values)
    if arr.ndim != 1:
        raise ValueError(f"a column must be 1-d, got shape {arr.shape}")
    if arr.dtype == np.bool_:
        bits = np.packbits(arr, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), len(arr), [None, pa.py_buffer(bits)])
    typ = _NUMERIC.get(arr.dtype)
    if typ is None:
        return pa.array(arr)
    return pa.Array.from_buffers(typ, len(arr), [None, pa.py_buffer(arr)])


def constant(value: Any, n: int) -> pa.Array:
    """``n`` copies of one Python value (str, bool, int, float) as an Arrow array, of
    the type ``pyarrow.array([value] * n)`` would infer."""
    if isinstance(value, str):
        data = value.encode("utf-8")
        offsets = np.arange(n + 1, dtype=np.int32) * len(data)
        if n and int(offsets[-1]) != len(data) * n:  # past int32: let pyarrow choose
            return pa.array([value] * n)
        return pa.Array.from_buffers(pa.string(), n, [None, pa.py_buffer(offsets),
                                                      pa.py_buffer(data * n)])
    if isinstance(value, bool):
        return numeric(np.full(n, value, dtype=np.bool_))
    if isinstance(value, int) and -2**63 <= value < 2**63:
        return numeric(np.full(n, value, dtype=np.int64))
    if isinstance(value, float):
        return numeric(np.full(n, value, dtype=np.float64))
    return pa.array([value] * n)


_FROM_ARROW = {pa.int64(): np.int64, pa.float64(): np.float64, pa.int32(): np.int32,
               pa.float32(): np.float32}


def to_numpy(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """A column as a NumPy array, as ``column.to_numpy()`` gives it (which imports
    pandas): numeric columns without nulls from their buffers, booleans unpacked, any
    other column as an object array of Python values (so a null is ``None``, where
    pyarrow would give a float NaN; a run's columns have no nulls)."""
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    typ = column.type
    if any(c.null_count for c in chunks) or (typ not in _FROM_ARROW and typ != pa.bool_()):
        return np.array(column.to_pylist(), dtype=object)
    parts = []
    for c in chunks:
        buf = c.buffers()[1]
        if typ == pa.bool_():
            bits = np.frombuffer(buf, dtype=np.uint8) if buf is not None else np.zeros(0, np.uint8)
            parts.append(np.unpackbits(bits, bitorder="little")[c.offset:c.offset + len(c)]
                         .astype(bool))
        else:
            dt = np.dtype(_FROM_ARROW[typ])
            parts.append(np.frombuffer(buf, dtype=dt, count=len(c), offset=c.offset * dt.itemsize)
                         if len(c) else np.zeros(0, dt))
    if not parts:
        return np.zeros(0, bool if typ == pa.bool_() else _FROM_ARROW[typ])
    return np.concatenate(parts) if len(parts) > 1 else parts[0].copy()


def read_parquet(path: Any, columns: list[str] | None = None) -> pa.Table:
    """One Parquet file as a table (``pyarrow.parquet.read_table`` goes through the
    dataset layer, which imports pandas)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as f:
        return f.read(columns=columns)
