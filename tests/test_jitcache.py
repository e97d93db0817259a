"""Numba's cache folder follows the package sources, so an edited module is recompiled."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dynrl_cli import _jitcache


def test_fingerprint_changes_with_any_source(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "agents").mkdir(parents=True)
    (pkg / "kernel.py").write_text("def f(): return 1\n")
    (pkg / "agents" / "qlearning.py").write_text("def g(): return 2\n")
    a = _jitcache.fingerprint(pkg)
    assert _jitcache.fingerprint(pkg) == a
    # an edit in a module the kernel calls, not in the kernel's own file
    (pkg / "agents" / "qlearning.py").write_text("def g(): return 3\n")
    assert _jitcache.fingerprint(pkg) != a


def test_configure_points_numba_at_the_fingerprint_folder(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    import numba

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(numba.config, "CACHE_DIR", numba.config.CACHE_DIR)
    stale = tmp_path / "dynrl" / "numba" / "old"
    stale.mkdir(parents=True)
    os.utime(stale, (0, 0))
    folder = _jitcache.configure()
    assert folder == str(tmp_path / "dynrl" / "numba" / _jitcache.fingerprint())
    assert os.environ["NUMBA_CACHE_DIR"] == folder == numba.config.CACHE_DIR
    assert Path(folder).is_dir() and not stale.exists()  # unused for 30 days: removed


def test_configure_keeps_the_users_choice(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert _jitcache.configure() is None
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
