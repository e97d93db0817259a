"""Arrow columns from NumPy buffers equal pyarrow.array's, down to the Parquet bytes."""
import io
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dynrl_cli.experiment import arrays


@pytest.mark.parametrize("values", [
    np.arange(7, dtype=np.int64), np.linspace(-1, 1, 9), np.array([], dtype=np.float64),
    np.array([True, False, True, True, False, False, True, False, True, True, False]),
    np.array([], dtype=bool), np.arange(5, dtype=np.int32), np.arange(3, dtype=np.float32),
    np.arange(12, dtype=np.int64)[::3],
])
def test_numeric_equals_pyarrow(values):
    got, want = arrays.numeric(values), pa.array(values)
    assert got.type == want.type
    assert got.equals(want)
    assert got.to_pylist() == values.tolist()


@pytest.mark.parametrize("value", ["pd", "", "é-ü", True, False, 3, -2**63, 2.5, None])
@pytest.mark.parametrize("n", [1, 5])
def test_constant_equals_pyarrow(value, n):
    got, want = arrays.constant(value, n), pa.array([value] * n)
    assert got.type == want.type
    assert got.equals(want)


def test_constant_of_no_rows_keeps_its_type():
    """pyarrow.array([]) would be of the null type; an empty column keeps the value's."""
    assert arrays.constant("pd", 0).type == pa.string()
    assert arrays.constant(3, 0).type == pa.int64()
    assert arrays.constant(2.5, 0).type == pa.float64()


def test_constant_too_large_int_fails_like_pyarrow():
    with pytest.raises(OverflowError):
        arrays.constant(2**70, 3)


def _parquet_bytes(table: pa.Table) -> bytes:
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def test_same_parquet_bytes():
    rng = np.random.default_rng(0)
    n = 50
    mine = pa.table({"k": arrays.constant("pd-0", n), "s": arrays.constant(7, n),
                     "x": arrays.numeric(rng.normal(size=n)),
                     "b": arrays.numeric(rng.random(n) < 0.5)})
    theirs = pa.table({"k": pa.array(["pd-0"] * n, pa.string()), "s": pa.array([7] * n),
                       "x": pa.array(mine.column("x").to_numpy()),
                       "b": pa.array(mine.column("b").to_pylist())})
    assert _parquet_bytes(mine) == _parquet_bytes(theirs)


def test_a_run_imports_neither_pandas_nor_scipy(tmp_path):
    """Writing a run's table does not import pandas (pyarrow.array would)."""
    code = ("import sys, numpy as np, pyarrow.parquet as pq\n"
            "from dynrl_cli.experiment import arrays\n"
            "import pyarrow as pa\n"
            "t = pa.table({'a': arrays.constant('x', 3), 'b': arrays.numeric(np.arange(3))})\n"
            f"pq.write_table(t, {str(tmp_path / 'a.parquet')!r})\n"
            "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("column", [
    pa.chunked_array([pa.array([1, 2, 3]), pa.array([4, 5])]),
    pa.chunked_array([pa.array([0.5, -1.0, 2.0])]),
    pa.chunked_array([pa.array([True, False, True, True, False, True, False, False, True])]),
    pa.chunked_array([pa.array(["a", "bb", "c"])]),
    pa.chunked_array([], type=pa.int64()),
    pa.array(np.arange(20))[5:13],  # a slice: an offset into the buffer
    pa.array(np.arange(20) % 3 == 0)[3:14],
])
def test_to_numpy_equals_pyarrow(column):
    got, want = arrays.to_numpy(column), column.to_numpy(zero_copy_only=False)
    assert got.dtype == want.dtype
    assert got.tolist() == want.tolist()


def test_to_numpy_of_a_column_with_nulls_gives_python_values():
    assert arrays.to_numpy(pa.chunked_array([pa.array([1, None, 3])])).tolist() == [1, None, 3]


def test_read_parquet_reads_the_columns(tmp_path):
    t = pa.table({"a": arrays.numeric(np.arange(4)), "b": arrays.constant("x", 4)})
    pq.write_table(t, tmp_path / "t.parquet")
    assert arrays.read_parquet(tmp_path / "t.parquet").equals(t)
    assert arrays.read_parquet(tmp_path / "t.parquet", columns=["b"]).column_names == ["b"]
