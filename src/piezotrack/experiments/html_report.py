"""Markdown reports as one self-contained HTML page (images embedded as base64).

A small converter for the subset of Markdown the experiment reports use, so
that no Markdown package is needed:

* ATX headings (``#`` … ``######``);
* paragraphs (consecutive non-blank lines);
* pipe tables (a header row, a ``|---|`` separator row, body rows);
* images ``![alt](file.png)``, read from ``base_dir`` and embedded as
  ``data:`` URIs (a missing file raises :class:`~piezotrack.errors.DataError`);
* bullet lists (``- item``, one line each);
* fenced code blocks (```` ``` ````) and inline code spans (`` `code` ``);
* ``**bold**`` and links ``[text](url)``.

Everything else is text: it is HTML-escaped and passed through.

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
import re
from pathlib import Path

from piezotrack.errors import DataError
from piezotrack.io.atomic import atomic_write_text

__all__ = ["markdown_to_html", "write_html"]

_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")
_BOLD = re.compile(r"\*\*(.+?)\*\*")
_CODE = re.compile(r"`([^`]+)`")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_SEPARATOR = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")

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


class _Inline:
    """Inline Markdown → HTML, with images resolved against a folder."""

    def __init__(self, base_dir: Path | None) -> None:
        self.base_dir = base_dir

    def image(self, alt: str, src: str) -> str:
        if re.match(r"^(data:|https?:)", src):
            uri = src
        else:
            path = (self.base_dir or Path.cwd()) / src
            if not path.is_file():
                raise DataError(f"the report refers to the image {src}, but {path} does not exist")
            mime = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
            uri = f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img alt="{html.escape(alt, quote=True)}" src="{uri}">'

    def __call__(self, text: str) -> str:
        # Code spans first: nothing inside them is interpreted.
        parts = _CODE.split(text)
        out = []
        for i, part in enumerate(parts):
            if i % 2:
                out.append(f"<code>{html.escape(part)}</code>")
                continue
            pieces, last = [], 0
            for m in _IMAGE.finditer(part):
                pieces.append(self._plain(part[last : m.start()]))
                pieces.append(self.image(m.group(1), m.group(2)))
                last = m.end()
            pieces.append(self._plain(part[last:]))
            out.append("".join(pieces))
        return "".join(out)

    @staticmethod
    def _plain(text: str) -> str:
        text = html.escape(text, quote=False)
        text = _BOLD.sub(r"<strong>\1</strong>", text)
        return _LINK.sub(lambda m: f'<a href="{html.escape(m.group(2), quote=True)}">{m.group(1)}</a>', text)


def _cells(row: str) -> list[str]:
    row = row.strip()
    if row.startswith("|"):
        row = row[1:]
    if row.endswith("|"):
        row = row[:-1]
    return [c.strip() for c in row.split("|")]


def markdown_to_html(text: str, *, base_dir: str | os.PathLike | None = None, title: str | None = None) -> str:
    """A complete HTML page for Markdown ``text`` (see the module notes for the subset).

    Parameters
    ----------
    text : str
        The Markdown.
    base_dir : path-like, optional
        Folder that relative image paths are read from (default: the current folder).
    title : str, optional
        The page title; by default the first heading's text.

    Returns
    -------
    str
        The page, with every image embedded.
    """
    inline = _Inline(Path(base_dir) if base_dir is not None else None)
    lines = text.splitlines()
    body: list[str] = []
    first_heading = None
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if not stripped:
            i += 1
            continue
        if stripped.startswith("```"):
            code = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                code.append(lines[i])
                i += 1
            i += 1
            body.append("<pre><code>" + html.escape("\n".join(code)) + "</code></pre>")
            continue
        m = _HEADING.match(stripped)
        if m:
            level = len(m.group(1))
            first_heading = first_heading or m.group(2)
            body.append(f"<h{level}>{inline(m.group(2))}</h{level}>")
            i += 1
            continue
        if stripped.startswith("|") and i + 1 < len(lines) and _SEPARATOR.match(lines[i + 1].strip()):
            header = _cells(stripped)
            rows = []
            i += 2
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            table = [
                "<table>",
                "<thead><tr>" + "".join(f"<th>{inline(c)}</th>" for c in header) + "</tr></thead>",
                "<tbody>",
            ]
            for row in rows:
                table.append("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>")
            table.append("</tbody></table>")
            body.append("\n".join(table))
            continue
        if re.match(r"^[-*]\s+", stripped):
            items = []
            while i < len(lines) and re.match(r"^[-*]\s+", lines[i].strip()):
                items.append(re.sub(r"^[-*]\s+", "", lines[i].strip()))
                i += 1
                # continuation lines of an item (indented, not a new item)
                while (
                    i < len(lines)
                    and lines[i].startswith("  ")
                    and lines[i].strip()
                    and not re.match(r"^[-*]\s+", lines[i].strip())
                ):
                    items[-1] += " " + lines[i].strip()
                    i += 1
            body.append("<ul>\n" + "\n".join(f"<li>{inline(it)}</li>" for it in items) + "\n</ul>")
            continue
        para = []
        while i < len(lines) and lines[i].strip():
            s = lines[i].strip()
            if (
                _HEADING.match(s)
                or s.startswith("```")
                or re.match(r"^[-*]\s+", s)
                or (s.startswith("|") and i + 1 < len(lines) and _SEPARATOR.match(lines[i + 1].strip()))
            ):
                break
            para.append(s)
            i += 1
        body.append(f"<p>{inline(' '.join(para))}</p>")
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
            *body,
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
