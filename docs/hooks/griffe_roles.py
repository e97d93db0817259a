"""Griffe extension for the API pages: reStructuredText roles in docstrings become links.

The sources write cross-references as Sphinx roles (``:class:`~dynrl_cli.env.X```,
``:func:`identity```), which mkdocstrings would show as raw text. Before rendering, each
role is resolved in the scope of the object whose docstring holds it (so relative names
and imported names work) and replaced by a Markdown autoref, ``[`X`][dynrl_cli.env.X]``,
which mkdocs-autorefs turns into a link. A name that resolves to nothing the API pages
render (a private or external object) becomes plain code, so the strict build never
meets a dangling reference. ``~`` shows the last component only, as in Sphinx.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|data|attr|exc|obj|const):`(~?)([^`<>]+)`")
API_DIR = Path(__file__).resolve().parents[1] / "api"


def rendered_modules(api_dir: Path = API_DIR) -> list[str]:
    """The modules the API pages render (``::: module`` lines of ``docs/api/*.md``)."""
    mods = []
    for p in sorted(api_dir.glob("*.md")):
        mods += re.findall(r"^:::\s*([\w.]+)", p.read_text(), flags=re.M)
    return mods


class RolesToAutorefs(griffe.Extension):
    """Rewrite the roles of every docstring of the loaded package (see the module doc)."""

    def __init__(self) -> None:
        super().__init__()
        self.modules = rendered_modules()

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        self._loader = loader
        self._walk(pkg)

    def _walk(self, obj: griffe.Object) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(lambda m: self._link(obj, m), obj.docstring.value)
        for member in obj.members.values():
            if not member.is_alias:
                self._walk(member)  # type: ignore[arg-type]

    def _resolve(self, obj: griffe.Object, target: str) -> str | None:
        if target.split(".")[0] == obj.package.name:
            return target
        first, _, rest = target.partition(".")
        try:
            full = obj.resolve(first)
        except (griffe.NameResolutionError, Exception):  # noqa: BLE001 - unresolvable: no link
            return None
        return f"{full}.{rest}" if rest else full

    def _linkable(self, full: str) -> bool:
        mod = next((m for m in self.modules if full == m or full.startswith(m + ".")), None)
        if mod is None:
            return False
        if any(part.startswith("_") for part in full[len(mod):].split(".") if part):
            return False
        try:
            self._loader.modules_collection[full]
        except Exception:  # noqa: BLE001 - not an object griffe knows
            return False
        return True

    def _link(self, obj: griffe.Object, m: re.Match[str]) -> str:
        target = m[2].strip().rstrip("()")
        shown = target.rsplit(".", 1)[-1] if m[1] else target
        full = self._resolve(obj, target)
        if full is not None and self._linkable(full):
            return f"[`{shown}`][{full}]"
        return f"`{shown}`"
