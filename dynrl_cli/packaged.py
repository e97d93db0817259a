"""The configs, sweeps and layouts that ship with dynrl, found by name.

They are package data (``dynrl_cli/configs/``, the repository's ``configs/`` folder), so a
wheel installed anywhere runs ``dynrl run paper`` or ``dynrl layout paper`` from any
folder. A command's config argument is taken, in order, as:

1. a file that exists (``my.yaml``, ``configs/pd.yaml`` in a clone);
2. the name of a packaged config: ``paper`` (``configs/paper.yaml``), ``no_change``
   (``configs/sweeps/no_change.yaml``), ``react/core``; ``.yaml`` may be given or not,
   and a leading ``configs/`` is ignored, so the documentation's paths work outside a
   clone too. Layouts are looked up under ``configs/layouts/`` first.

Nothing here reads a file's contents (whether a file is a sweep is
:func:`dynrl_cli.config.is_sweep`), and nothing of the package is imported: a leaf, which
the config's reader uses for a layout given by name. :func:`find` returns a path (the packaged file, or
the argument unchanged when nothing matches, so the caller's "file not found" names what
the user wrote).
"""

from __future__ import annotations

from pathlib import Path

#: The packaged configs: ``dynrl_cli/configs`` (in a clone, the top-level ``configs/``).
CONFIGS = Path(__file__).resolve().parent / "configs"

#: Sub-folders searched for a bare name, after the top level, in this order.
_CONFIG_DIRS = ("", "sweeps", "study", "react")
_LAYOUT_DIRS = ("layouts",)


def _candidates(name: str, dirs: tuple[str, ...]) -> list[Path]:
    stem = name.removeprefix("./").removeprefix("configs/")
    files = [stem] if stem.endswith((".yaml", ".yml")) else [stem + ".yaml", stem]
    return [CONFIGS / d / f for d in dirs for f in files]


def find(arg: str | Path, layout: bool = False) -> Path:
    """The file a config (or, with ``layout``, a layout) argument names: the path itself
    when it exists, else the packaged file of that name, else ``Path(arg)`` unchanged."""
    p = Path(arg)
    if p.is_file() or p.is_absolute():
        return p
    dirs = _LAYOUT_DIRS + _CONFIG_DIRS if layout else _CONFIG_DIRS + _LAYOUT_DIRS
    for cand in _candidates(str(arg), dirs):
        if cand.is_file():
            return cand
    return p


def names(layout: bool = False) -> list[str]:
    """The names :func:`find` knows: packaged layouts (``layout``) or configs and sweeps."""
    if not CONFIGS.is_dir():
        return []
    if layout:
        return sorted(p.stem for p in (CONFIGS / "layouts").glob("*.yaml"))
    out = []
    for d in _CONFIG_DIRS:
        for p in sorted((CONFIGS / d).glob("*.yaml") if d else CONFIGS.glob("*.yaml")):
            rel = p.relative_to(CONFIGS).with_suffix("").as_posix()
            short = p.stem
            # a bare stem when it is the first match for that stem, else its folder too
            out.append(short if find(short) == p else rel)
    return out


def hint(layout: bool = False) -> str:
    """The sentence a "not found" message ends with: which names ship."""
    known = names(layout)
    if not known:
        return ""
    what = "layouts" if layout else "configs"
    return f" (nor one of the {what} that ship with dynrl: {', '.join(known)})"
