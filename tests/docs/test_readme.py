"""The README stays a short user guide whose test command is the one CI runs."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")

DEMO_COMMAND = "pip install -e . && piezotrack demo --out demo-report"
TEST_COMMAND = 'pip install -e ".[test]" && python -m pytest'


def test_readme_is_short():
    assert len(README.splitlines()) <= 200


def test_readme_has_the_two_commands():
    assert f"```bash\n{DEMO_COMMAND}\n```" in README
    assert f"```bash\n{TEST_COMMAND}\n```" in README


def test_ci_runs_the_readme_test_command_then_builds_the_docs():
    """.ci/run's test line is the README's command (pip run as ``python -m pip --quiet``, pytest ``-q``)."""
    lines = [ln for ln in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines() if ln and ln[0] != "#"]
    ci_form = "python -m " + TEST_COMMAND.replace("pip install", "pip install --quiet") + " -q"
    assert ci_form in lines
    docs = 'python -m pip install --quiet -e ".[docs]" && mkdocs build --strict --site-dir .ci-site'
    assert lines.index(ci_form) < lines.index(docs)


def test_readme_cites_the_paper_and_links_the_docs():
    assert "doi:[10.1016/j.neucom.2021.10.012]" in README
    for page in ("docs/tutorials/twin.md", "docs/tutorials/closed_loop_rig.md", "docs/results.md", "docs/method.md"):
        assert f"]({page})" in README, page
        assert (ROOT / page).exists(), page


def test_readme_links_point_at_files():
    import re

    for target in re.findall(r"\]\(([^)#]+)\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


def test_one_spelling_of_micrometres():
    docs = [README, *(p.read_text(encoding="utf-8") for p in (ROOT / "docs").rglob("*.md"))]
    for text in docs:
        assert "μm" not in text  # U+03BC (Greek mu); the docs write U+00B5 (micro sign)
