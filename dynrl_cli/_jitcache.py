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

Numba deserialises Python objects from its index files, so whoever can write the cache
folder can run code in every dynrl process. The folders are created with mode 0700 and used only when they are
private: every folder from ``dynrl`` down owned by this user, not a symlink and not
writable by group or others (it is then closed to them, mode 0700), and every entry this
user's regular file or folder. Otherwise a fresh private folder is used for this process,
with a warning on stderr.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import stat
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


def _private_dir(path: Path) -> None:
    """Create ``path`` (mode 0700) if it does not exist; its parents must exist."""
    with contextlib.suppress(FileExistsError):
        os.mkdir(path, 0o700)


def _not_private(path: Path, folder: bool) -> str | None:
    """Why ``path`` could have been written by someone else, or None: a symlink, not a
    regular file or folder, owned by another user, or (a folder on the way to the cache)
    writable by group or others."""
    st = os.lstat(path)
    if stat.S_ISLNK(st.st_mode):
        return f"{path} is a symlink"
    if not (stat.S_ISDIR(st.st_mode) or stat.S_ISREG(st.st_mode)):
        return f"{path} is not a regular file"
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"{path} is owned by another user (uid {st.st_uid})"
    if folder and st.st_mode & 0o022:
        return f"{path} is writable by {'group' if st.st_mode & 0o020 else 'others'}"
    return None


def cache_problem(folder: Path, root: Path) -> str | None:
    """Why the cache ``folder`` is not private, or None when it is safe to load code from.

    The folders from ``dynrl`` (``root``'s parent) down to ``folder`` must be this user's
    and writable by nobody else; they are then closed to group and others (mode 0700),
    so that what numba writes inside, whatever the umask, is out of anyone else's reach.
    Every entry inside must be this user's regular file or folder (no symlink, FIFO or
    device: nothing planted before the folders were closed).
    """
    for d in (root.parent, root, folder):
        why = _not_private(d, folder=True)
        if why:
            return why
        if os.lstat(d).st_mode & 0o077:
            os.chmod(d, 0o700)  # nobody else could write it: close it
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            try:
                why = _not_private(Path(dirpath) / name, folder=False)
            except FileNotFoundError:  # another process's temporary file, gone already
                continue
            if why:
                return why
    return None


def _fresh_folder(why: str) -> str | None:
    """A new private folder for this process's compiled code (and its worker processes',
    which inherit it), removed when this process ends; after a warning."""
    import atexit
    import tempfile

    try:
        fresh = tempfile.mkdtemp(prefix="dynrl-numba-")  # mode 0700
    except OSError:
        return None
    atexit.register(shutil.rmtree, fresh, ignore_errors=True)
    sys.stderr.write(f"warning: numba's cache folder is not private ({why}): its code is not "
                     f"loaded; compiling into a fresh private folder, {fresh}, this time\n")
    return fresh


def configure() -> str | None:
    """Point numba's cache at the folder of this version of the sources; return it (None
    when the user's ``NUMBA_CACHE_DIR`` is kept or no folder could be written). A folder
    that is not private (:func:`cache_problem`) is not used: a fresh private one is,
    with a warning."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    try:
        root = cache_root()
        folder = root / fingerprint()
        root.parent.parent.mkdir(parents=True, exist_ok=True)
        for d in (root.parent, root, folder):
            _private_dir(d)
        why = cache_problem(folder, root)
        if why is None:
            os.utime(folder)  # marks it as used, for the clean-up below
            probe = folder / f".probe-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
    except (OSError, RuntimeError):  # RuntimeError: no home folder
        return None
    if why is not None:
        fresh = _fresh_folder(why)
        if fresh is None:
            return None
        os.environ["NUMBA_CACHE_DIR"] = fresh
        if "numba" in sys.modules:
            sys.modules["numba"].config.CACHE_DIR = fresh
        return fresh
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
