"""The house's import rules, read from the sources with ``ast`` (nothing is imported).

- No import circle among dynrl_cli's modules (imports inside functions count: a circle
  through a lazy import is still a circle a reader has to untangle).
- Imports run downwards only. Layers, top to bottom::

      cli (dynrl_cli.cli.*)                 the command line
      api, bench*, the package's __init__   the library's front (top-level modules)
      analysis                              reading results, metrics, figures
      experiment; env, vector_env           configs -> runs -> results; the Gymnasium envs
      agents, world                         the learner, the detector; the room
      config, yamlio, _jitcache, _version,  the schema and helpers everything may use
      _gymreg

  The package itself (its ``__init__``, which re-exports the API) is in the front layer
  like any top-level module: below it, the version comes from ``dynrl_cli._version``.

  A module may import its own layer or any lower one. ``if TYPE_CHECKING:`` imports are
  exempt from the layering (they are never executed) but not from the circle check.

Run ``python tests/test_imports.py`` to print the graph's layers and any violation.
"""

from __future__ import annotations

import ast
import functools
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "dynrl_cli"

#: Lowest first. A module not named here is in the layer of its top-level package
#: (``dynrl_cli.world.layout`` -> ``world``), or ``front`` when it is a top-level module.
RANK = {"base": 0, "world": 1, "agents": 1, "experiment": 2, "env": 2, "analysis": 3, "front": 4,
        "cli": 5}
#: Top-level modules everything may import: the schema, the YAML reader, lazy helpers.
#: ``_envspec`` (the env's registration arguments) and ``agents.registry`` (the names of
#: the Python detectors, which the config checks) are leaves: they import nothing of the
#: package at import time (the registry imports its factories when one is made).
BASE = {"dynrl_cli.config", "dynrl_cli.yamlio", "dynrl_cli._jitcache", "dynrl_cli._version", "dynrl_cli._gymreg",
        "dynrl_cli._envspec", "dynrl_cli.agents.registry", "dynrl_cli.packaged"}
#: The Gymnasium envs: built on world and agents, used by analysis (its rollouts).
ENV = {"dynrl_cli.env", "dynrl_cli.vector_env"}


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer(mod: str) -> str:
    if mod in BASE:
        return "base"
    if mod in ENV:
        return "env"
    parts = mod.split(".")
    if len(parts) >= 2 and parts[1] in RANK and parts[1] != "front":
        return parts[1]
    return "front"


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(path: Path, modules: set[str]) -> list[tuple[str, int, bool]]:
    """(imported dynrl_cli module, line, only under TYPE_CHECKING) for each import in
    ``path``; ``from pkg import name`` counts as importing ``pkg.name`` when that is a module."""
    tree = ast.parse(path.read_text(), str(path))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for sub in node.body:
                for n in ast.walk(sub):
                    typing_only.add(id(n))
    out = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            names = [f"{src}.{a.name}" if f"{src}.{a.name}" in modules else src for a in node.names]
        for n in names:
            # the longest dynrl_cli module that the name is, or is inside
            while n and n not in modules:
                n = n.rpartition(".")[0]
            if n and n != me:
                out.append((n, node.lineno, id(node) in typing_only))
    return out


@functools.cache
def graph() -> tuple[dict[str, set[str]], list[str]]:
    """The import graph (every import, lazy ones included) and the layering violations."""
    files = sorted(PKG.rglob("*.py"))
    modules = {module_name(f) for f in files}
    edges: dict[str, set[str]] = {m: set() for m in modules}
    bad = []
    for f in files:
        me = module_name(f)
        for dep, line, typing_only in imports_of(f, modules):
            edges[me].add(dep)
            if typing_only:
                continue
            if RANK[layer(dep)] > RANK[layer(me)]:
                bad.append(f"{f.relative_to(PKG.parent)}:{line}: {me} ({layer(me)}) imports "
                           f"{dep} ({layer(dep)}), a higher layer")
    return edges, bad


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The import circles: each strongly connected component of more than one module
    (Tarjan), as a sorted list of its modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _describe(comp: list[str], edges: dict[str, set[str]]) -> str:
    inside = set(comp)
    links = [f"{a} -> {b}" for a in comp for b in sorted(edges[a] & inside)]
    return "circle: " + "; ".join(links)


def test_no_import_circles() -> None:
    edges, _ = graph()
    found = cycles(edges)
    assert not found, "\n".join(_describe(c, edges) for c in found)


def test_imports_run_downwards_only() -> None:
    _, bad = graph()
    assert not bad, "\n".join(bad)


def test_the_checker_sees_a_circle_and_an_upward_import() -> None:
    """The checker itself: a made-up graph with a circle is reported, a chain is not."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert layer("dynrl_cli.experiment.store") == "experiment"
    assert layer("dynrl_cli.cli.run") == "cli"
    assert layer("dynrl_cli.api") == "front" and layer("dynrl_cli.config") == "base"
    assert RANK[layer("dynrl_cli.cli.common")] > RANK[layer("dynrl_cli.experiment.parallel")]


def test_the_graph_is_the_packages() -> None:
    """The parser finds the imports that are there (so an empty graph cannot pass)."""
    edges, _ = graph()
    assert "dynrl_cli.experiment.store" in edges["dynrl_cli.experiment.runner"]
    assert "dynrl_cli.cli.common" in edges["dynrl_cli.cli.run"]  # from dynrl_cli.cli.common import ...
    assert "dynrl_cli.api" in edges["dynrl_cli.cli.run"]  # imported inside the command


if __name__ == "__main__":
    e, b = graph()
    for c in cycles(e):
        print(_describe(c, e))
    for line in b:
        print(line)
    print(f"{len(e)} modules, {sum(len(v) for v in e.values())} imports, {len(cycles(e))} circles, "
          f"{len(b)} upward imports")
