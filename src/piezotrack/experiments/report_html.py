"""Markdown reports as one self-contained HTML page (images embedded as base64).

The Markdown is rendered by markdown-it-py (CommonMark with pipe tables);
this module only embeds the images, as ``data:`` URIs read from the report's
folder (a missing file raises :class:`~piezotrack.errors.DataError`), and
wraps the body in a page with a small style sheet.

Examples
--------
>>> html = markdown_to_html("# Title\\n\\nSome `code` and **bold**.\\n\\n| a | b |\\n|---|---|\\n| 1 | 2 |")
>>> "<h1>Title</h1>" in html and "<code>code</code>" in html and "<td>2</td>" in html
True
>>> "<strong>bold</strong>" in html
True
"""

from __future__ import annotations

import base64
import html
import mimetypes
import os
from collections.abc import Iterator
from pathlib import Path

from markdown_it import MarkdownIt
from markdown_it.token import Token

from piezotrack.errors import DataError
from piezotrack.io.atomic import atomic_write_text

__all__ = ["markdown_to_html", "write_html"]

STYLE = """\
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 60rem;
       margin: 2rem auto; padding: 0 1rem; line-height: 1.45; color: #222; }
h1, h2, h3 { line-height: 1.2; } h2 { border-bottom: 1px solid #ddd; padding-bottom: .2rem; }
table { border-collapse: collapse; margin: 1rem 0; font-size: .9rem; }
th, td { border: 1px solid #ccc; padding: .25rem .55rem; text-align: left; }
th { background: #f3f3f3; } tr:nth-child(even) td { background: #fafafa; }
code { background: #f2f2f2; padding: 0 .2rem; border-radius: 3px; font-size: .9em; }
pre { background: #f2f2f2; padding: .6rem; overflow-x: auto; } pre code { padding: 0; }
img { max-width: 100%; height: auto; display: block; margin: .5rem 0; }
"""


def _data_uri(src: str, base_dir: Path) -> str:
    """``src`` itself when it is a URL or data URI, else the file's bytes as a data URI."""
    if src.startswith(("data:", "http:", "https:")):
        return src
    path = base_dir / src
    if not path.is_file():
        raise DataError(f"the report refers to the image {src}, but {path} does not exist")
    mime = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _images(tokens: list[Token]) -> Iterator[Token]:
    """Every image token, inline ones included."""
    for token in tokens:
        if token.type == "image":
            yield token
        if token.children:
            yield from _images(token.children)


def markdown_to_html(text: str, *, base_dir: str | os.PathLike | None = None, title: str | None = None) -> str:
    """A complete HTML page for Markdown ``text``.

    Parameters
    ----------
    text : str
        The Markdown (CommonMark and pipe tables).
    base_dir : path-like, optional
        Folder that relative image paths are read from (default: the current folder).
    title : str, optional
        The page title; by default the first heading's text.

    Returns
    -------
    str
        The page, with every image embedded.

    Raises
    ------
    DataError
        If an image the Markdown refers to does not exist.
    """
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(text)
    folder = Path(base_dir) if base_dir is not None else Path.cwd()
    for image in _images(tokens):
        image.attrSet("src", _data_uri(str(image.attrGet("src") or ""), folder))
    first_heading = next((tokens[i + 1].content for i, t in enumerate(tokens) if t.type == "heading_open"), None)
    page_title = html.escape(title or first_heading or "report")
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{page_title}</title>",
            f"<style>\n{STYLE}</style>",
            "</head>",
            "<body>",
            md.renderer.render(tokens, md.options, {}),
            "</body>",
            "</html>",
            "",
        ]
    )


def write_html(markdown_path: str | os.PathLike, html_path: str | os.PathLike | None = None) -> Path:
    """Convert a Markdown file to a self-contained HTML file beside it (or at ``html_path``).

    Images are read relative to the Markdown file's folder. Written atomically.
    """
    source = Path(markdown_path)
    target = Path(html_path) if html_path is not None else source.with_suffix(".html")
    page = markdown_to_html(source.read_text(encoding="utf-8"), base_dir=source.parent)
    atomic_write_text(target, page)
    return target
