"""The one YAML reader of the package, and a bounded view of a rejected value.

Every YAML file dynrl reads (run configs, sweep files, layouts, a results folder's
``config.yaml``) and every ``--set`` value goes through :func:`parse_yaml`:

- safe loading only (no Python objects);
- a mapping with a repeated key is refused (YAML would keep the last value silently);
- aliases may not expand the document beyond :data:`MAX_NODES` nodes (a 1 KB file of
  nested aliases, the "billion laughs", expands to billions of values: refused at once
  instead of hanging whatever walks it later).

Problems raise :class:`YamlError` with one message wording for the whole package:
``WHAT is not valid YAML at line N: PROBLEM``.
"""

from __future__ import annotations

import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import yaml

#: Most nodes a YAML document may hold once its aliases are expanded.
MAX_NODES = 100_000
#: Deepest nesting of lists and mappings a YAML document may have.
MAX_DEPTH = 200
#: Most characters of a rejected value shown in an error message.
MAX_SHOWN = 60


class YamlError(ValueError):
    """YAML that cannot be used; the message names the file (or option) and the problem."""


class _Loader(yaml.SafeLoader):
    """SafeLoader refusing duplicate keys."""


def _mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "a mapping key must be a plain value", key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"key {show(key)} appears twice in one mapping (first at line "
                f"{seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
# YAML 1.1 (PyYAML) reads a float only with a dot and a signed exponent: 1e-3, 1.0e300 and
# 1e-05 (what json.dumps and repr write) would be strings. Read them as YAML 1.2 does.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _distinct_nodes(root: yaml.Node) -> int:
    """Nodes of the document as written (an alias counts once, as the node it names)."""
    seen: set[int] = set()
    todo = [root]
    while todo:
        node = todo.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            todo.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                todo += [k, v]
    return len(seen)


def _alias_growth(root: yaml.Node) -> int:
    """How many values the aliases add when expanded (capped just above MAX_NODES): the
    expanded size less the nodes as written, so a large plain file is not mistaken for
    one whose aliases explode."""
    written = _distinct_nodes(root)
    return _expanded_size(root, MAX_NODES + written) - written


def _expanded_size(root: yaml.Node, cap: int = MAX_NODES) -> int:
    """Nodes of the document with every alias expanded (capped just above ``cap``),
    computed on the node graph in linear time (an alias is the same node object)."""
    memo: dict[int, int] = {}
    MAX_NODES = cap  # noqa: N806 - the cap, under the module constant's name

    def size(node: yaml.Node, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise RecursionError  # reported as "nested too deeply"
        got = memo.get(id(node))
        if got is not None:
            return got
        memo[id(node)] = MAX_NODES + 1  # a cycle counts as too large
        n = 1
        if isinstance(node, yaml.SequenceNode):
            for child in node.value:
                n += size(child, depth + 1)
                if n > MAX_NODES:
                    break
        elif isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                n += size(k, depth + 1) + size(v, depth + 1)
                if n > MAX_NODES:
                    break
        n = min(n, MAX_NODES + 1)
        memo[id(node)] = n
        return n

    return size(root, 0)


def parse_yaml(text: str, what: str) -> Any:
    """Parse one YAML document; ``what`` names it in messages (a path or ``--set KEY``).

    Raises:
        YamlError: ``WHAT is not valid YAML[ at line N]: PROBLEM``.
    """
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        too_big = _alias_growth(node) > MAX_NODES
        if not too_big:
            return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or ""
        raise YamlError(f"{what} is not valid YAML{at}" + (f": {problem}" if problem else "")
                        ) from None
    except RecursionError:
        raise YamlError(f"{what} is not valid YAML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise YamlError(f"{what} is not valid YAML: {show(str(exc))}") from None
    finally:
        loader.dispose()
    raise YamlError(f"{what} is not valid YAML: its aliases expand to more than "
                    f"{MAX_NODES:,} values")


#: Largest YAML file read, in bytes.
MAX_FILE_BYTES = 64 * 2**20


def read_text(path: Path, what: str | None = None) -> str:
    """The text of ``path``; YamlError when it is not a readable text file."""
    what = what or str(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; only regular files are read
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise YamlError(f"cannot read {what}: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket")
        raise YamlError(f"{what} is not a regular file ({kind}); give a YAML file")
    with os.fdopen(fd, "rb") as fh:
        if st.st_size > MAX_FILE_BYTES:
            raise YamlError(f"{what} is larger than {MAX_FILE_BYTES // 2**20} MB; not a config file")
        try:
            raw = fh.read(MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise YamlError(f"cannot read {what}: {exc.strerror or exc}") from None
    if b"\0" in raw:
        raise YamlError(f"{what} is not a text file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise YamlError(f"{what} is not a text file") from None


def read_yaml_file(path: Path, what: str | None = None) -> Any:
    """Read and parse a YAML file (see :func:`parse_yaml`)."""
    what = what or str(path)
    return parse_yaml(read_text(path, what), what)


_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxstring = MAX_SHOWN
_repr.maxother = MAX_SHOWN
for _attr in ("maxdict", "maxlist", "maxtuple", "maxset"):
    setattr(_repr, _attr, 6)


def show(value: Any) -> str:
    """``repr(value)`` cut to at most :data:`MAX_SHOWN` characters, in bounded time
    (nested or enormous values are abbreviated with ``...``, never rendered whole)."""
    s = _repr.repr(value)
    return s if len(s) <= MAX_SHOWN else s[: MAX_SHOWN - 3] + "..."
