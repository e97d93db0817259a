"""MkDocs hook: generate the reference pages from the code at build time.

A page asks for generated text with a marker comment on a line of its own; the hook
replaces it in ``on_page_markdown``:

- ``<!-- dynrl:config-reference -->``: every field of :class:`dynrl_cli.config.RunConfig`,
  walked recursively: dotted path, type, default, allowed values (from the ``Field``
  constraints ``ge``/``gt``/``le``/``lt`` and ``Literal`` types) and description; then the
  complete default config as YAML.
- ``<!-- dynrl:layout-reference -->``: the same for the layout file schema
  (:class:`dynrl_cli.world.layout.Layout`).
- ``<!-- dynrl:cli-reference -->``: every command of the Typer app, from
  ``typer.main.get_command(app)``: usage, help text and a table of its options. (The
  tables are built from the parameters, not from ``get_help``: with rich installed,
  Typer prints the help to the terminal instead of returning it.)
- ``<!-- dynrl:make-paper -->``: the recipe of the Makefile's ``paper`` target.

Nothing is copied by hand, so the pages follow the code. The functions are importable
(``tests/test_docs.py`` checks the config reference against the schema); they use
no dataclasses, since MkDocs need not register a hook module in ``sys.modules``.
"""

from __future__ import annotations

import inspect
import json
import re
import types
import typing
from collections.abc import Iterator
from enum import Enum
from pathlib import Path
from typing import Any, Literal, NamedTuple, Union

import annotated_types as at
import yaml
from pydantic import BaseModel
from pydantic.fields import FieldInfo

REPO = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------------------------------
# pydantic schema -> tables


class FieldRow(NamedTuple):
    """One leaf field of a schema, ready to print."""

    path: str
    type: str
    default: str
    allowed: str
    description: str


class Section(NamedTuple):
    """A model of the schema (the top level or a nested section) and its leaf fields."""

    path: str
    model: type[BaseModel]
    rows: tuple[FieldRow, ...]
    optional: bool = False


def _models_in(tp: Any) -> list[type[BaseModel]]:
    """The pydantic models a field's annotation holds (``X``, ``X | None``, ...)."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [tp]
    if typing.get_origin(tp) in (Union, types.UnionType):
        return [m for a in typing.get_args(tp) for m in _models_in(a)]
    return []


def type_name(tp: Any) -> str:
    """A short readable name of an annotation: ``int``, ``list[int] | None``, ``str``."""
    if tp is type(None):
        return "null"
    origin = typing.get_origin(tp)
    if origin is Literal:
        kinds = sorted({type(a).__name__ for a in typing.get_args(tp)})
        return " | ".join(kinds)
    if origin in (Union, types.UnionType):
        return " | ".join(type_name(a) for a in typing.get_args(tp))
    if origin is typing.Annotated:
        return type_name(typing.get_args(tp)[0])
    if origin is not None:
        args = ", ".join(type_name(a) for a in typing.get_args(tp))
        name = getattr(origin, "__name__", str(origin))
        return f"{name}[{args}]" if args else name
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _num(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, int) and abs(v) >= 10_000:
        return f"{v:,}"
    return str(v)


def allowed_values(info: FieldInfo) -> str:
    """The range a field allows, from its annotation and ``Field`` constraints."""
    literals = _literals(info.annotation)
    if literals:
        return "one of " + ", ".join(f"`{v}`" for v in literals)
    lo: Any = None
    hi: Any = None
    lo_open = hi_open = False
    extra: list[str] = []
    for m in info.metadata:
        if isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Ge):
            lo, lo_open = m.ge, False
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, at.Le):
            hi, hi_open = m.le, False
        elif isinstance(m, at.MinLen):
            extra.append(f"at least {m.min_length} item(s)")
        elif isinstance(m, at.MaxLen):
            extra.append(f"at most {m.max_length} item(s)")
        elif isinstance(m, at.MultipleOf):
            extra.append(f"a multiple of {_num(m.multiple_of)}")
        else:
            extra.append(str(m))
    if lo is not None and hi is not None:
        rng = f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"
    elif lo is not None:
        rng = f"{'>' if lo_open else '≥'} {_num(lo)}"
    elif hi is not None:
        rng = f"{'<' if hi_open else '≤'} {_num(hi)}"
    else:
        rng = ""
    return "; ".join([r for r in [rng, *extra] if r]) or "any"


def _literals(tp: Any) -> list[Any]:
    if typing.get_origin(tp) is Literal:
        return list(typing.get_args(tp))
    if typing.get_origin(tp) in (Union, types.UnionType):
        return [v for a in typing.get_args(tp) for v in _literals(a)]
    return []


def default_value(info: FieldInfo) -> Any:
    """The field's default (a factory is called); ``...`` when the field is required."""
    if info.is_required():
        return ...
    return info.get_default(call_default_factory=True)


def _show(v: Any) -> str:
    if v is ...:
        return "*required*"
    if isinstance(v, BaseModel):
        v = v.model_dump(mode="json")
    if isinstance(v, list) and len(v) > 6 and v == list(range(v[0], v[0] + len(v))):
        return f"`[{v[0]}, {v[1]}, ..., {v[-1]}]`"
    return f"`{json.dumps(v)}`"


def schema_sections(model: type[BaseModel], prefix: str = "", optional: bool = False) -> list[Section]:
    """The model and its nested sections, depth first, each with its leaf fields.

    A section whose annotation admits ``None`` (``X | None = None``) is ``optional``.
    """
    rows: list[FieldRow] = []
    nested: list[Section] = []
    for name, info in model.model_fields.items():
        key = info.alias or name
        path = f"{prefix}{key}"
        subs = _models_in(info.annotation)
        if subs:
            absent_ok = not info.is_required() and default_value(info) is None
            for sub in subs:
                nested.extend(schema_sections(sub, f"{path}.", optional=absent_ok))
            continue
        rows.append(FieldRow(
            path=path,
            type=type_name(info.annotation),
            default=_show(default_value(info)),
            allowed=allowed_values(info),
            description=" ".join((info.description or "").split()),
        ))
    return [Section(prefix.rstrip("."), model, tuple(rows), optional), *nested]


def leaf_paths(sections: list[Section]) -> list[str]:
    """Every dotted field path of the sections, in order."""
    return [r.path for s in sections for r in s.rows]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def schema_markdown(model: type[BaseModel], heading: str = "##") -> str:
    """A Markdown section per model, each with a table of its leaf fields."""
    out: list[str] = []
    for sec in schema_sections(model):
        title = f"`{sec.path}`" if sec.path else "Top level"
        out.append(f"{heading} {title}\n")
        doc = inspect.getdoc(sec.model)
        if doc:
            out.append(doc.split("\n\n")[0].replace("\n", " ") + f" (`{sec.model.__name__}`)\n")
        if sec.optional:
            out.append(f"Optional: leave `{sec.path}` out (the default, `null`) or give all of its "
                       "required keys.\n")
        if not sec.rows:
            continue
        out.append("| key | type | default | allowed | description |")
        out.append("|---|---|---|---|---|")
        for r in sec.rows:
            out.append(f"| `{r.path}` | {_cell(r.type)} | {_cell(r.default)} | {_cell(r.allowed)} "
                       f"| {_cell(r.description)} |")
        out.append("")
    return "\n".join(out)


class _FlowLists(yaml.SafeDumper):
    """Block-style mappings, flow-style lists, as ``dynrl config show`` prints them."""


_FlowLists.add_representer(
    list, lambda d, v: d.represent_sequence("tag:yaml.org,2002:seq", v, flow_style=True))


def config_reference() -> str:
    """The Markdown of the run config reference (schema tables and the defaults as YAML)."""
    from dynrl_cli.config import RunConfig

    defaults = yaml.dump(RunConfig().model_dump(mode="json"), Dumper=_FlowLists, sort_keys=False)
    return (schema_markdown(RunConfig)
            + "\n## Every default, as one file\n\n"
              "The config that an empty YAML file resolves to (`dynrl config show empty.yaml`):\n\n"
              f"```yaml\n{defaults}```\n")


def layout_reference() -> str:
    """The Markdown of the layout file reference."""
    from dynrl_cli.world.layout import Layout

    return schema_markdown(Layout, heading="###")


# ---------------------------------------------------------------------------------------
# Typer app -> CLI reference


def _escape(text: str) -> str:
    """Plain help text as Markdown text: emphasis and link characters escaped, ``<``/``>``
    as entities (``results/<name>`` is not an HTML tag). Backticks stay: help texts may
    quote commands as code spans."""
    text = re.sub(r"([\\*_\[\]#])", r"\\\1", text)
    return text.replace("<", "&lt;").replace(">", "&gt;")


def help_markdown(text: str) -> str:
    """A command's help text as Markdown: indented paragraphs become shell code blocks."""
    out: list[str] = []
    for para in re.split(r"\n\s*\n", inspect.cleandoc(text)):
        lines = para.splitlines()
        if all(ln.startswith("    ") for ln in lines):
            out.append("```bash\n" + "\n".join(ln[4:] for ln in lines) + "\n```")
        elif para.strip() == "Example:":
            out.append("**Example:**")
        else:
            out.append(_escape(" ".join(ln.strip() for ln in lines)))
    return "\n\n".join(out)


def _annotation(p: Any) -> Any:
    """The Python type of a parameter (Typer keeps it; plain click has ``p.type``)."""
    td = getattr(p, "type_descriptor", None)
    return getattr(td, "annotation", None)


def _param_type(p: Any) -> str:
    if getattr(p, "is_flag", False):
        return "flag"
    ann = _annotation(p)
    multiple = bool(getattr(p, "multiple", False))
    if typing.get_origin(ann) is list:
        ann, multiple = typing.get_args(ann)[0], True
    if typing.get_origin(ann) in (Union, types.UnionType):
        ann = next((a for a in typing.get_args(ann) if a is not type(None)), ann)
    if isinstance(ann, type) and issubclass(ann, Enum):
        name = "one of " + ", ".join(f"`{m.value}`" for m in ann)
    elif isinstance(ann, type):
        name = {"str": "text", "Path": "path"}.get(ann.__name__, ann.__name__)
    else:
        t = getattr(p, "type", None)
        name = getattr(t, "name", "text")
    lo, hi = getattr(p, "min", None), getattr(p, "max", None)
    bounds = [b for b in (f"≥ {lo}" if lo is not None else "", f"≤ {hi}" if hi is not None else "") if b]
    if bounds:
        name += " " + ", ".join(bounds)
    if multiple:
        name += ", repeatable"
    return name


def _param_default(p: Any) -> str:
    d = p.default
    if d is None or callable(d) or p.required or getattr(p, "show_default", True) is False:
        return ""
    if isinstance(d, Enum):
        d = d.value
    if isinstance(d, bool):
        return "on" if d else "off"
    if isinstance(d, list | tuple):
        return "" if not d else f"`{' '.join(map(str, d))}`"
    return f"`{d}`"


def _param_names(p: Any) -> str:
    if getattr(p, "param_type_name", "option") == "argument":
        return f"`{p.metavar or p.name.upper()}`"
    metavar = "" if getattr(p, "is_flag", False) or not p.metavar else f" {p.metavar}"
    return ", ".join(f"`{n}{metavar}`" for n in [*p.opts, *getattr(p, "secondary_opts", [])])


def _is_group(cmd: Any) -> bool:
    return hasattr(cmd, "list_commands")


def _commands(group: Any, ctx: Any) -> Iterator[tuple[Any, Any]]:
    """Every visible (sub)command of ``group`` with its context, depth first."""
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        if cmd is None or getattr(cmd, "hidden", False):
            continue
        sub = type(ctx)(cmd, info_name=name, parent=ctx)
        yield cmd, sub
        if _is_group(cmd):
            yield from _commands(cmd, sub)


def command_markdown(cmd: Any, ctx: Any, heading: str = "##") -> str:
    """One command: its usage line, help text and a table of its arguments and options."""
    usage = " ".join([ctx.command_path, *cmd.collect_usage_pieces(ctx)])
    out = [f"{heading} `{ctx.command_path}`\n", f"```text\nUsage: {usage}\n```\n"]
    if cmd.help:
        out.append(help_markdown(cmd.help) + "\n")
    params = [p for p in cmd.get_params(ctx) if not getattr(p, "hidden", False)]
    if params:
        out.append("| argument / option | type | default | help |")
        out.append("|---|---|---|---|")
        for p in params:
            helptext = _escape(" ".join((getattr(p, "help", None) or "").split()))
            if p.required:
                helptext = f"**Required.** {helptext}"
            out.append(f"| {_param_names(p)} | {_cell(_param_type(p))} | {_cell(_param_default(p))} "
                       f"| {_cell(helptext)} |")
        out.append("")
    if _is_group(cmd):
        subs = [f"[`{c.command_path}`](#{_anchor(c.command_path)})" for _, c in _commands(cmd, ctx)]
        out.append("Commands: " + ", ".join(subs) + "\n")
    return "\n".join(out)


def _anchor(title: str) -> str:
    # MkDocs' default toc slug of a heading that is only a code span
    return re.sub(r"[^\w\- ]", "", title).strip().lower().replace(" ", "-")


def _root() -> tuple[Any, Any]:
    import typer
    import typer.main

    from dynrl_cli.cli import app

    root = typer.main.get_command(app)
    return root, typer.Context(root, info_name="dynrl")


def cli_reference() -> str:
    """The Markdown of the CLI reference: the root command, then every subcommand."""
    root, ctx = _root()
    parts = [command_markdown(root, ctx)]
    if _is_group(root):
        parts += [command_markdown(cmd, sub) for cmd, sub in _commands(root, ctx)]
    return "\n".join(parts)


def command_paths() -> list[str]:
    """``dynrl`` and every (sub)command path of the app, e.g. ``dynrl config show``."""
    root, ctx = _root()
    return ["dynrl", *(sub.command_path for _, sub in (_commands(root, ctx) if _is_group(root) else []))]


# ---------------------------------------------------------------------------------------
# Makefile -> the commands `make paper` runs


def make_recipe(target: str, makefile: Path = REPO / "Makefile") -> list[str]:
    """The recipe lines of ``target`` in ``makefile`` (``$(VAR)`` left as written)."""
    lines = makefile.read_text().splitlines()
    out: list[str] = []
    inside = False
    for ln in lines:
        if re.match(rf"^{re.escape(target)}\s*:(?!=)", ln):
            inside = True
            continue
        if inside:
            if ln.startswith("\t"):
                out.append(ln[1:].strip())
            elif ln.strip() and not ln.startswith("#"):
                break  # the next rule or assignment (blank and comment lines do not end it)
    return out


def make_paper() -> str:
    """The Makefile's ``paper`` recipe as a shell block."""
    body = "\n".join(make_recipe("paper")) or "# (the Makefile has no paper target)"
    return f"```bash\n{body}\n```\n"


# ---------------------------------------------------------------------------------------
# the hook

GENERATORS = {
    "<!-- dynrl:config-reference -->": config_reference,
    "<!-- dynrl:layout-reference -->": layout_reference,
    "<!-- dynrl:cli-reference -->": cli_reference,
    "<!-- dynrl:make-paper -->": make_paper,
}


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace every generator marker of the page by its generated Markdown."""
    for marker, generate in GENERATORS.items():
        if marker in markdown:
            markdown = markdown.replace(marker, generate())
    return markdown
