"""What the analysis needs of the world, written with the results: ``DIR/facts.json``.

The references (shortest paths before and after a change, its closure episode), the
ground-truth affected states, the states that can reach the goal, the wall's progress at
snapshot episodes and fig. 1's greedy and behaviour rollouts are computed by the world's
functions (:mod:`dynrl_cli.world.geometry`, :mod:`~dynrl_cli.world.closure`,
:mod:`~dynrl_cli.world.groundtruth`, :mod:`~dynrl_cli.world.schedule`, the env), which
need numba and Pymunk. The process that ran the engine computes them at its end
(:func:`dynrl_cli.analysis.gather.write_for`, called by ``dynrl run`` and ``dynrl sweep``) and writes them into the
results folder; ``dynrl plot`` and ``dynrl findings`` then only read them, and load
neither numba nor Pymunk.

A results folder written before facts were kept has no such file: ``dynrl plot``
computes its facts once (that process then loads the engine) and writes them beside the
results, with a note. The file is JSON (schema: docs/sweep.md, "facts.json"):
each fact is a *question*, its *key* (the arguments it depends on, the room named by the
hash of its layout) and its *answer*.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dynrl_cli.experiment import store

if TYPE_CHECKING:
    from dynrl_cli.world.layout import Layout

#: The file, in the results folder.
FILE = store.FACTS
#: What the file says it is, and the version of its schema.
FORMAT = "dynrl-facts"
VERSION = 1
QUESTIONS = ("lengths", "reference", "affected", "reachable", "progress", "fig1")


def layout_id(layout: Layout) -> str:
    """The room's name in the facts: a hash of its full definition."""
    return hashlib.sha256(layout.model_dump_json().encode()).hexdigest()[:16]


def num(x: float) -> float | str:
    """A float as JSON (exact: Python writes the shortest repr); NaN and infinities as the
    strings ``"nan"``, ``"inf"``, ``"-inf"``."""
    x = float(x)
    return x if math.isfinite(x) else str(x)


def unnum(v: float | int | str) -> float:
    return float(v)


def _key_text(question: str, key: dict[str, Any]) -> str:
    return json.dumps([question, key], sort_keys=True)


class Facts:
    """The facts of one or more results folders, by question and key.

    :meth:`answer` returns the answer read from the files, else computes it (with the
    world's functions) and keeps it in :attr:`computed`, to be written (:func:`save`).
    """

    def __init__(self, entries: Iterable[dict[str, Any]] = (), layouts: dict[str, Any] | None = None) -> None:
        self.read: dict[str, dict[str, Any]] = {}
        for e in entries:
            self.read[_key_text(e["question"], e["key"])] = e
        self.layouts: dict[str, Any] = dict(layouts or {})
        self.computed: dict[str, dict[str, Any]] = {}

    def answer(self, question: str, key: dict[str, Any], compute: Callable[[], Any],
               encode: Callable[[Any], Any], decode: Callable[[Any], Any]) -> Any:
        """The answer to ``question`` with ``key``: read (``decode``d) if known, else
        ``compute()``d, ``encode``d and kept in :attr:`computed`."""
        k = _key_text(question, key)
        hit = self.computed.get(k) or self.read.get(k)
        if hit is not None:
            try:
                return decode(hit["answer"])
            except (KeyError, TypeError, ValueError, IndexError):  # a damaged entry: computed again
                pass
        value = compute()
        self.computed[k] = {"question": question, "key": key, "answer": encode(value)}
        return decode(self.computed[k]["answer"])  # the same value as read back later

    def layout(self, layout: Layout) -> str:
        """The room's id, remembering its definition for the file."""
        lid = layout_id(layout)
        if lid not in self.layouts:
            self.layouts[lid] = json.loads(layout.model_dump_json())
        return lid


def read(folders: Sequence[Path]) -> Facts:
    """The facts of ``folders`` (their ``facts.json``; a folder without one, or with one
    this version does not read, adds none)."""
    entries: list[dict[str, Any]] = []
    layouts: dict[str, Any] = {}
    for d in folders:
        data = _load(Path(d) / FILE)
        if data is not None:
            entries += data["facts"]
            layouts.update(data.get("layouts") or {})
    return Facts(entries, layouts)


def _load(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("version") != VERSION \
            or not isinstance(data.get("facts"), list):
        return None
    return data


def save(folder: Path, facts: Facts, note: str | None = None) -> Path:
    """Add the computed facts to ``folder``'s file (atomically; the facts already there
    are kept); returns the file. ``note`` says how they were computed."""
    from dynrl_cli._version import __version__

    path = folder / FILE
    old = _load(path) or {}
    rows = {_key_text(e["question"], e["key"]): e for e in old.get("facts", [])}
    rows.update(facts.computed)
    used = {e["key"]["layout"] for e in rows.values() if "layout" in e["key"]}
    layouts = {**(old.get("layouts") or {}), **{k: v for k, v in facts.layouts.items() if k in used}}
    notes = list(old.get("notes") or [])
    if note and note not in notes:
        notes.append(note)
    head = {"format": FORMAT, "version": VERSION, "written_by": f"dynrl {__version__}",
            "schema": "docs/sweep.md#factsjson", "notes": notes,
            "layouts": {k: layouts[k] for k in sorted(layouts)}}
    # one fact a line: readable, and a diff of two folders' facts is a diff of lines
    text = json.dumps(head, indent=1)[:-2] + ',\n "facts": [\n'
    text += ",\n".join("  " + json.dumps(rows[k]) for k in sorted(rows)) + "\n ]\n}\n"
    store.write_text(text, path)
    return path


# ---------------------------------------------------------------------------------------
# Encodings of the answers


def encode_mask(m: np.ndarray) -> dict[str, Any]:
    m = np.asarray(m, dtype=bool)
    return {"n_states": int(m.size), "states": [int(i) for i in np.flatnonzero(m)]}


def decode_mask(a: dict[str, Any]) -> np.ndarray:
    m = np.zeros(int(a["n_states"]), dtype=bool)
    m[np.asarray(a["states"], dtype=np.int64)] = True
    return m
