"""Where numba keeps dynrl's compiled code: one folder per version of the sources.

Numba's on-disk cache (``cache=True``) keys a compiled function on its own source file.
The engine's kernel calls functions from other modules (the Boltzmann policy, the
detectors, the Pymunk round), and numba compiles those into the kernel; when only one of
them changes, the kernel's cache entry still looks valid and the old code would run. For
research code that is a trap: edit the detector, and the numbers come from the previous
one.

So, unless the user chose a folder with ``NUMBA_CACHE_DIR``, dynrl points numba at
``$XDG_CACHE_HOME/dynrl/numba/<fingerprint>`` (``~/.cache`` without XDG), where the
fingerprint hashes every Python source of the package and numba's version. Any edit gives
a new folder and a fresh compile; folders unused for 30 days are removed. If the cache
folder cannot be written, numba's default (``__pycache__`` beside the sources) is left.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

_STALE_S = 30 * 24 * 3600


def fingerprint(package_dir: Path | None = None) -> str:
    """A short hash of the package's Python sources (paths and contents) and numba's version
    (the installed package's is computed once per process)."""
    if package_dir is None:
        return _own_fingerprint()
    return _hash_sources(package_dir)


@functools.lru_cache(maxsize=1)
def _own_fingerprint() -> str:
    return _hash_sources(Path(__file__).resolve().parent)


def _hash_sources(root: Path) -> str:
    h = hashlib.sha256()
    with contextlib.suppress(PackageNotFoundError):  # numba is a core dependency
        h.update(version("numba").encode())
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dynrl" / "numba"


def configure() -> str | None:
    """Point numba's cache at the folder of this version of the sources; return it (None
    when the user's ``NUMBA_CACHE_DIR`` is kept or no folder could be written)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        root = cache_root()
        folder = root / fingerprint()
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # marks it as used, for the clean-up below
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except (OSError, RuntimeError):  # RuntimeError: no home folder
        return None
    # the environment variable, not only numba.config: numba re-reads its environment
    # when it compiles, and worker processes inherit it
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # imported before dynrl: its config is already read
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    _remove_stale(root, keep=folder)
    return str(folder)


def _remove_stale(root: Path, keep: Path) -> None:
    now = time.time()
    for d in root.iterdir():
        try:
            if d != keep and d.is_dir() and now - d.stat().st_mtime > _STALE_S:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:  # pragma: no cover - another process removed it first
            pass
