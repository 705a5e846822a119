"""The site's math is MathML made at build time (docs_hooks/mathml.py): no script, no CDN.

Every formula of every page that has math (the method page above all) must convert:
no TeX left, no conversion error. Needs the ``docs`` extra (markdown, pymdownx,
latex2mathml); skipped without it.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
MKDOCS_YML = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
HOOK = ROOT / "docs_hooks" / "mathml.py"


@pytest.fixture(scope="module")
def hook():
    pytest.importorskip("latex2mathml")
    pytest.importorskip("mkdocs")
    spec = importlib.util.spec_from_file_location("piezotrack_docs_mathml", HOOK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def to_html():
    """A page's Markdown as HTML, with arithmatex as mkdocs.yml configures it (generic mode)."""
    markdown = pytest.importorskip("markdown")
    pytest.importorskip("pymdownx")

    def convert(text: str) -> str:
        md = markdown.Markdown(
            extensions=["tables", "attr_list", "pymdownx.superfences", "pymdownx.arithmatex"],
            extension_configs={"pymdownx.arithmatex": {"generic": True}},
        )
        return md.convert(text)

    return convert


def test_mkdocs_loads_no_math_script_and_runs_the_hook():
    assert "mathjax" not in MKDOCS_YML.lower() and not re.search(r"https?://\S+\.js", MKDOCS_YML)
    assert "extra_javascript" not in MKDOCS_YML
    assert re.search(r"^hooks:\n  - docs_hooks/mathml\.py$", MKDOCS_YML, re.MULTILINE)
    assert re.search(r"pymdownx\.arithmatex:\n\s+generic: true", MKDOCS_YML)
    assert '"latex2mathml' in (ROOT / "pyproject.toml").read_text(encoding="utf-8")


def pages_with_math() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if re.search(r"\\\(|\\\[", p.read_text(encoding="utf-8")))


def test_the_method_page_has_math():
    assert DOCS / "method.md" in pages_with_math()


@pytest.mark.parametrize("page", pages_with_math(), ids=lambda p: str(p.relative_to(DOCS)))
def test_every_formula_converts_to_mathml(page, hook, to_html):
    html = to_html(page.read_text(encoding="utf-8"))
    formulas = hook.ARITHMATEX.findall(html)
    if page.name == "method.md":
        assert len(formulas) >= 40, len(formulas)
    for tag, escaped in formulas:  # each one alone, so that a failure names its formula
        hook.to_mathml(hook.tex_of(tag, escaped), display=tag == "div")
    done = hook.convert_page(html)
    assert done.count("<math ") == len(formulas)
    assert done.count('display="block"') == sum(tag == "div" for tag, _ in formulas)
    assert not hook.ARITHMATEX.search(done.replace('<div class="arithmatex"><math', "<div><math"))
    text = re.sub(r"<pre.*?</pre>|<code>.*?</code>", "", done, flags=re.DOTALL)
    assert not re.search(r"\\\(|\\\)|\\\[|\\\]", text), "raw TeX delimiters left in the page"


def test_a_formula_that_does_not_convert_fails(hook):
    with pytest.raises(hook.MathError):
        hook.to_mathml(r"\frac{1}{", display=False)
    with pytest.raises(hook.MathError, match="TeX left"):
        hook.to_mathml(r"\notacommandatall x", display=False)
    page = '<p>a <span class="arithmatex">\\(x^2 &lt; y\\)</span></p>'  # arithmatex escapes the TeX
    assert hook.convert_page(page).startswith('<p>a <math xmlns="http://www.w3.org/1998/Math/MathML" display="inline">')
    assert "<mo>&#x0003C;</mo>" in hook.convert_page(page)
