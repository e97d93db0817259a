"""The memo of the world's answers: kept on disk per version of the sources, refused
within ``known_only``, and the answering process that needs neither numba nor Pymunk
once a room's answers are kept."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dynrl_cli.analysis import facts


@pytest.fixture
def memo(tmp_path: Path):  # type: ignore[no-untyped-def]
    facts.forget()
    with facts.persisting(tmp_path):
        yield tmp_path
    facts.forget()


def test_a_kept_answer_is_read_not_computed(memo: Path) -> None:
    calls: list[int] = []
    assert facts.ask("q", ("room", 1.5), lambda: calls.append(1) or {"a": 2.0}) == {"a": 2.0}
    assert len(calls) == 1 and len(list(memo.glob("*.pkl"))) == 1
    facts.forget()  # a new process: only the disk remembers
    assert facts.ask("q", ("room", 1.5), lambda: calls.append(1) or {"a": -1.0}) == {"a": 2.0}
    assert len(calls) == 1
    facts.forget()
    assert facts.ask("q", ("room", 2.5), lambda: calls.append(1) or 7) == 7  # another key: computed
    assert len(calls) == 2


def test_a_damaged_or_foreign_file_is_computed_again(memo: Path) -> None:
    facts.ask("q", ("k",), lambda: 1)
    (path,) = memo.glob("*.pkl")
    path.write_bytes(b"\x80not a pickle")
    facts.forget()
    assert facts.ask("q", ("k",), lambda: 2) == 2
    import pickle

    path.write_bytes(pickle.dumps(("('q', 'other')", 99)))  # the file of another key
    facts.forget()
    assert facts.ask("q", ("k",), lambda: 3) == 3


def test_known_only_refuses_what_is_not_known(memo: Path) -> None:
    facts.install({("q", "known"): 5})
    with facts.known_only():
        assert facts.ask("q", ("known",), lambda: 0) == 5
        with pytest.raises(facts.NotYet):
            facts.ask("q", ("unknown",), lambda: 0)
    assert facts.ask("q", ("unknown",), lambda: 4) == 4  # outside it: computed


def test_the_folder_is_per_version_and_can_be_switched_off(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from dynrl_cli import _jitcache

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = _jitcache.facts_folder()
    assert folder == tmp_path / "dynrl" / "facts" / _jitcache.fingerprint() and folder.is_dir()
    monkeypatch.setenv("DYNRL_FACTS_CACHE", "off")
    assert _jitcache.facts_folder() is None


def test_with_answers_kept_the_answering_process_loads_neither_numba_nor_pymunk(tmp_path: Path) -> None:
    """The second time a folder's questions are asked, every answer comes from the disk:
    the same answers, and no numba, Pymunk or SciPy in the process."""
    from dynrl_cli.analysis.synthetic import write_synthetic

    d = tmp_path / "r"
    write_synthetic(d, seeds=2, starts=(20,), episodes=40, duration=10, nochange=True)
    code = ("import pickle, sys\n"
            "from dynrl_cli.analysis import helper\n"
            "from dynrl_cli.analysis.common import MetricParams\n"
            "from dynrl_cli.analysis.classify import ClassifyParams\n"
            f"b = helper.answer_for({str(d)!r}, [], MetricParams(), ClassifyParams())\n"
            "print(sorted(m for m in ('numba', 'pymunk', 'scipy') if m in sys.modules))\n"
            "sys.stdout.flush(); sys.stdout.buffer.write(b)\n")
    env = {**__import__("os").environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=600, env=env)
    assert first.returncode == 0, first.stderr.decode()
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=600, env=env)
    assert second.returncode == 0, second.stderr.decode()
    line1, _, data1 = first.stdout.partition(b"\n")
    line2, _, data2 = second.stdout.partition(b"\n")
    assert b"numba" in line1 and line2 == b"[]"
    import pickle

    a, b = pickle.loads(data1), pickle.loads(data2)
    assert set(a) == set(b) and all(repr(a[k]) == repr(b[k]) for k in a)
