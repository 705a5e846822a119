"""A mkdocs hook: the TeX that ``pymdownx.arithmatex`` (generic mode) leaves in a page becomes MathML.

``pymdownx.arithmatex`` with ``generic: true`` writes inline math as
``<span class="arithmatex">\\(...\\)</span>`` and display math as
``<div class="arithmatex">\\[...\\]</div>`` and leaves the typesetting to a script in
the browser. This hook converts each of them when the site is built, with the
pure-Python ``latex2mathml`` package (the ``docs`` extra), into MathML, which
browsers render natively (MathML Core): the site needs no script and no CDN, at
build time or when it is read.

A formula that ``latex2mathml`` cannot convert, or one whose MathML still holds a
TeX command (``\\name``), fails the build with the page and the formula.

Wired in by ``mkdocs.yml``::

    hooks:
      - docs_hooks/mathml.py
"""

from __future__ import annotations

import html
import re
from typing import Any

from latex2mathml.converter import convert
from mkdocs.exceptions import PluginError

#: An arithmatex element: its tag (span: inline, div: display) and its escaped TeX.
ARITHMATEX = re.compile(r'<(?P<tag>span|div) class="arithmatex">(?P<tex>.*?)</(?P=tag)>', re.DOTALL)

#: The delimiters arithmatex keeps around the TeX in generic mode.
_DELIMITERS = {"span": (r"\(", r"\)"), "div": (r"\[", r"\]")}

#: A TeX command left in the MathML: latex2mathml passed something through unconverted.
_LEFT_OVER = re.compile(r"\\[A-Za-z]+")


class MathError(ValueError):
    """A formula that did not convert to MathML."""


def tex_of(tag: str, escaped: str) -> str:
    """The bare TeX of one arithmatex element (its HTML escapes undone, its delimiters removed)."""
    tex = html.unescape(escaped).strip()
    start, end = _DELIMITERS[tag]
    if tex.startswith(start) and tex.endswith(end):
        tex = tex[len(start) : -len(end)]
    return tex.strip()


def to_mathml(tex: str, *, display: bool) -> str:
    """``tex`` as a MathML ``<math>`` element; :class:`MathError` if it does not convert cleanly."""
    try:
        mathml = convert(tex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises its own and plain Python errors alike
        raise MathError(f"cannot convert {tex!r}: {type(exc).__name__}: {exc}") from exc
    left = _LEFT_OVER.findall(html.unescape(re.sub(r"<[^>]+>", " ", mathml)))
    if left:
        raise MathError(f"{tex!r} converts with TeX left in it: {', '.join(sorted(set(left)))}")
    return mathml


def convert_page(page_html: str) -> str:
    """Every arithmatex element of ``page_html`` replaced by its MathML (display math in a ``div``)."""

    def one(match: re.Match[str]) -> str:
        tag = match["tag"]
        mathml = to_mathml(tex_of(tag, match["tex"]), display=tag == "div")
        return f'<div class="arithmatex">{mathml}</div>' if tag == "div" else mathml

    return ARITHMATEX.sub(one, page_html)


def on_page_content(html_text: str, page: Any, config: Any, files: Any) -> str:
    """mkdocs' hook: the page's HTML with its math as MathML."""
    try:
        return convert_page(html_text)
    except MathError as exc:
        raise PluginError(f"{page.file.src_uri}: {exc}") from exc
