"""MkDocs hook: render the equations to MathML at build time, so they need no script.

``pymdownx.arithmatex`` (generic mode) wraps inline math as
``<span class="arithmatex">\\(...\\)</span>`` and display math as
``<div class="arithmatex">\\[...\\]</div>``; this hook converts the TeX inside with
``latex2mathml`` (a pure-Python dependency of the docs build) into MathML, which
browsers render natively. The site then shows its equations offline, from ``file://``
too, with no MathJax or KaTeX download.
"""

from __future__ import annotations

import html
import re
from typing import Any

from latex2mathml.converter import convert

SPAN = re.compile(r'<span class="arithmatex">\\\((.+?)\\\)</span>', re.S)
DIV = re.compile(r'<div class="arithmatex">\\\[(.+?)\\\]</div>', re.S)


def to_mathml(tex: str, display: bool) -> str:
    return convert(html.unescape(tex).strip(), display="block" if display else "inline")


def render_math(text: str) -> str:
    """Every arithmatex span and div of ``text`` as MathML."""
    text = DIV.sub(lambda m: f'<div class="arithmatex">{to_mathml(m[1], True)}</div>', text)
    return SPAN.sub(lambda m: f'<span class="arithmatex">{to_mathml(m[1], False)}</span>', text)


def on_page_content(html_text: str, page: Any, config: Any, files: Any) -> str:
    return render_math(html_text)
