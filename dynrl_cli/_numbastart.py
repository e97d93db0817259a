"""Numba's first use in a process, without SciPy's linear algebra.

When numba first compiles or loads compiled code, it imports ``numba.np.arraymath``,
which checks at once whether BLAS is there by importing ``scipy.linalg`` (about 0.3 s,
a tenth of a warm ``dynrl run``). dynrl's compiled code uses no BLAS. So while that
module runs, ``scipy.linalg`` is hidden (only if nothing imported it yet), and numba's
answer becomes a lazy one: the first numba function that asks whether BLAS is there (for
``np.dot`` of floats) does the same check then, importing SciPy. Numba's behaviour is
unchanged; only the moment SciPy is imported moves, from numba's start to the first use
of BLAS (``tests/test_arrays.py``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from dynrl_cli import _lazygym

_MODULE = "numba.np.arraymath"
_HIDDEN = "scipy.linalg"


class _LazyCheck:
    """Truthy as numba's own BLAS check, which runs on first use."""

    def __init__(self, check: Callable[[], bool]) -> None:
        self._check = check
        self._answer: bool | None = None

    def __bool__(self) -> bool:
        if self._answer is None:
            self._answer = bool(self._check())
        return self._answer


def _hide() -> Callable[[], None]:
    if _HIDDEN in sys.modules:
        return lambda: None
    sys.modules[_HIDDEN] = None  # type: ignore[assignment]  # import raises ImportError

    def show() -> None:
        if _HIDDEN in sys.modules and sys.modules[_HIDDEN] is None:
            del sys.modules[_HIDDEN]
    return show


def _make_lazy() -> None:
    module = sys.modules[_MODULE]
    check = getattr(module, "_check_blas", None)
    if check is not None and getattr(module, "_HAVE_BLAS", True) is False:
        module._HAVE_BLAS = _LazyCheck(check)  # type: ignore[attr-defined]


def install() -> None:
    """Arrange the above for numba's first use (nothing is imported now)."""
    if _MODULE not in sys.modules:
        _lazygym.after_import(_MODULE, _make_lazy, before=_hide)
