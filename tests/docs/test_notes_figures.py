"""No figure in docs/notes/ (or docs/results.md) is typed by hand: every measurement comes from a record.

The notes pages keep the research narrative (what was tried, why, what was concluded) and
the commands that measure it; their figures are included from the pages that
``benchmarks/render_results.py`` renders from ``benchmarks/records/*.json``
(``--8<-- "docs/results/<script>.md:table-1"``) or linked there. :func:`hand_typed`
finds what looks like a typed measurement in a page, outside the snippet includes, code
blocks and inline code (commands and settings written as code):

* a table row with a cell that starts with a number (a typed table);
* a number with a physical unit (µm, nm, V, Hz, ms, s, %, x, ...), alone or as a range or
  list of numbers (``0.5–10 Hz``, ``5 / 15 / 30 / 50 rad/s``);
* a decimal number with three or more decimals (``0.0512``), with or without a unit.

What may stay is :data:`ALLOWED`: declared settings of the current code (the model rate,
the sensor noise the twin is configured with, the test sines' frequencies, ...), targets,
and definitions, each phrase as it is written in the pages.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOTES = ROOT / "docs" / "notes"
RESULTS = ROOT / "docs" / "results"

#: Phrases with a number and a unit that are no measurement, and why. Each is matched whole.
ALLOWED: dict[str, str] = {
    # the twin and its loop as configured (src/piezotrack/twin/config.py, presets/*.toml)
    "0.05 µm": "the reference twin's sensor noise, sensor.noise_rms_um = 0.05 (a setting)",
    "10 kHz": "the reference twin's loop rate, sampling.rate_hz",
    "100 µs": "the cycle of a 10 kHz loop (a definition)",
    "10 µs": "the twin's integration step, rate_hz x substeps",
    "2, 5 and 20 kHz": "the loop rates benchmarks/loop_rates.py sets",
    "0.5 ms": "the paper preset's sensor delay, delay_samples = 5 at 10 kHz",
    "−30 V": "the controller's lower voltage limit (limits of the loop)",
    # the learned model's defaults (src/piezotrack/learn/defaults.py, trajectories/excitation.py)
    "500 Hz": "DEFAULT_MODEL_RATE_HZ",
    "1 kHz": "the paper's model rate (a --model-rate setting, --variants 1khz-*)",
    "2 kHz": "a --model-rate setting (the fast model, tune's search space)",
    "8 ms": "DEFAULT_WINDOW_MS",
    "40 recordings of 4 s": "piezotrack excite's default --count 40 --duration 4 (busy_training --full)",
    "24 recordings of 3 s": "closed_lstm_ablations.py's default size (--count 24 --duration 3)",
    "500 to 2000 µm/s": "the excitation specs' speeds (trajectories/excitation.py)",
    "500 and 2000 µm/s": "the excitation specs' speeds, as set",
    "250 and 2000": "the earlier excitation specs' speeds, as set",
    "2000 µm/s": "DEFAULT_VELOCITY_UM_S",
    "1600 µm/s": "the excite speed of an earlier run (a setting)",
    "0.5–10 Hz": "the multisine test's band (benchmarks/tune_preset.py)",
    # the tests: the paper's sines and the scoring windows (experiments/paper.py, envelope.py)
    "5 rad/s": "a test sine of the paper",
    "15 rad/s": "a test sine of the paper",
    "30 rad/s": "a test sine of the paper",
    "50 rad/s": "a test sine of the paper",
    "5 and 15 rad/s": "test sines of the paper",
    "15 and 30 rad/s": "test sines of the paper",
    "30 and 50 rad/s": "test sines of the paper",
    "5, 15 and 30 rad/s": "test sines of the paper",
    "15, 30 and 50 rad/s": "test sines of the paper",
    "5 / 15 / 30 / 50 rad/s": "the paper's four test sines",
    "5 and 30 rad/s": "test sines of the paper",
    "5 to 50 rad/s": "the range of the paper's test sines",
    "5–30 rad/s": "the range of the paper's test sines",
    "15–50 rad/s": "the range of the paper's test sines",
    "5 and 50 rad/s": "test sines of the paper",
    "8 Hz": "the 50 rad/s sine's frequency (a definition)",
    "50 ms": "TAIL_S, the desired trajectory's tail past the scored part",
    "3 s": "the held-out trajectory's length in open_loop_identify.py (a setting)",
    # targets and bounds (issues, tests), not measurements
    "10x": "the issue's target: at least 10x below PID",
    "0.015 µm": "issue 26's target for the reference twin's true-position erms",
    "1.5x": "the issue's target: within 1.5x of the noise floor",
    "within 5 %": "tests/twin/test_pi_tracking.py's and test_paper_preset.py's bound",
    "within 25 %": "the issue's target for PI-PISMC",
    "25 %": "the issue's target for PI-PISMC",
    "±10 %": "the model's stroke: the data's range plus 10 % each way (a setting)",
    "10 %": "the model's stroke margin (a setting)",
    "2 %": "issue 11's fast-tracking target",
    "1 %": "issue 11's goal",
    "±150 V": "the actuator's voltage range (a setting)",
    "−20 V": "the old clip of the actuator model (a setting, now removed)",
    "20 → 40 µm": "the feasibility check's step (a setting)",
    "40, 80 or 160": "tune_preset.py's epoch choices",
    "25 to 60 Hz": "amplifier corners that were set, not measured",
    "1 or 1.5 ms": "sensor delays that were set, not measured",
    "80 or 115 Hz": "amplifier corners that were set, not measured",
    "8 to 150 Hz": "the fast-tracking tests' frequencies (benchmarks/tracking_bandwidth.py)",
    "150 Hz": "the fast model's requested bandwidth / a test frequency (a setting)",
    "20 Hz": "a test frequency of benchmarks/tracking_bandwidth.py",
    "50 Hz": "a test frequency of benchmarks/tracking_bandwidth.py",
    "20, 50 and 75 Hz": "test frequencies of issue 11's list",
    "100 and 150 Hz": "test frequencies of issue 11's list",
    "0.5 s": "the fast-tracking tests' settle window (a setting)",
    "2 s": "the rest before a run (a setting of the experiment)",
    "10 µm": "the amplitude of a test sine (a setting)",
    "5 µm": "the amplitude of a test sine (a setting)",
    "2 µm": "the amplitude of a test sine (a setting)",
    "0 µm": "a position (the bottom of the stroke)",
}

_UNIT = (
    r"(?:µm²|µm/s|um/s|µm|um|nm|mm|mV|kV|V/µm|V/s|V|kHz|MHz|Hz|rad/s|ms|µs|us|ns|s|min|%|x|×|1/s)"
    r"(?![\w/²])"
)
_NUM = r"[-−+±]?\d+(?:[.,]\d+)*(?:e[-+]?\d+)?"
_JOIN = r"(?:\s*(?:–|-|/|,|,? or|,? and|to|…|\.\.)\s*)"
#: A number (or range or list of numbers) with a unit.
NUMBER_WITH_UNIT = re.compile(rf"(?<![\w.]){_NUM}(?:{_JOIN}{_NUM})*\s?(?:→\s?{_NUM}\s?)?{_UNIT}")
#: A decimal with three or more decimals: a measured figure, with or without a unit.
LONG_DECIMAL = re.compile(r"(?<![\w.])\d+\.\d{3,}(?![\w.])")


def prose(text: str) -> str:
    """``text`` less what is not typed prose: fenced code, inline code, snippet includes, link targets,
    HTML comments."""
    text = re.sub(r"^(```|~~~).*?^\1\s*$", "", text, flags=re.MULTILINE | re.DOTALL)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.DOTALL)
    text = re.sub(r"^\s*-+8<-+.*$", "", text, flags=re.MULTILINE)
    text = re.sub(r"``.+?``|`[^`\n]+`", "", text)  # inline code, on one line
    text = re.sub(r"`[^`]+`", "", text)  # inline code wrapped over two lines
    text = re.sub(r"\]\([^)]*\)", "]", text)
    return text


_PHRASES = sorted({re.sub(r"\s+", " ", a) for a in ALLOWED}, key=len, reverse=True)


def _allowed(flat: str, start: int, end: int) -> bool:
    """Whether ``flat[start:end]`` lies inside an occurrence of an allowed phrase that holds all of it."""
    for phrase in _PHRASES:
        for m in re.finditer(re.escape(phrase), flat[max(0, start - len(phrase)) : end + len(phrase)]):
            where = max(0, start - len(phrase)) + m.start()
            if where <= start and end <= where + len(phrase):
                return True
    return False


def hand_typed(text: str) -> list[str]:
    """What in a Markdown page looks like a measurement typed by hand (empty: none)."""
    found = []
    body = prose(text)
    for line in body.splitlines():
        cells = [c.strip().strip("*").strip() for c in line.strip().strip("|").split("|")]
        if line.lstrip().startswith("|") and any(re.match(r"[-−+±~(]?\d", c) for c in cells):
            found.append(f"table row: {line.strip()}")
    flat = re.sub(r"\s+", " ", body)
    for m in NUMBER_WITH_UNIT.finditer(flat):
        if not _allowed(flat, m.start(), m.end()):
            found.append(f"number with a unit: {m.group(0)!r} in ...{flat[max(0, m.start() - 40) : m.end() + 20]}...")
    for m in LONG_DECIMAL.finditer(flat):
        if not _allowed(flat, m.start(), m.end()):
            found.append(f"figure: {m.group(0)!r} in ...{flat[max(0, m.start() - 40) : m.end() + 20]}...")
    return found


def pages() -> list[Path]:
    """The notes pages and the results summary (docs/results/ itself is rendered, not typed)."""
    return [*sorted(NOTES.glob("*.md")), ROOT / "docs" / "results.md"]


def test_there_are_notes_pages():
    assert len(pages()) >= 14


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT / "docs")))
def test_no_hand_typed_measurement(page):
    found = hand_typed(page.read_text(encoding="utf-8"))
    assert not found, f"{page.name}: include the figure from its record (docs/results/) instead:\n" + "\n".join(found)


INCLUDE = re.compile(r'^-+8<-+\s+"(?P<path>[^":]+)(?::(?P<section>[\w-]+))?"\s*$', re.MULTILINE)


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(ROOT / "docs")))
def test_every_include_is_a_section_of_a_rendered_record(page):
    """An include names a rendered results page (generated from a committed record) and one of its sections."""
    for m in INCLUDE.finditer(page.read_text(encoding="utf-8")):
        target = ROOT / m["path"]
        assert target.parent == RESULTS, m.group(0)
        assert target.is_file(), f"{page.name}: {m['path']} is not rendered (commit its record and render)"
        assert m["section"], f"{page.name}: include one section of {m['path']}, not the whole page"
        assert f"<!-- --8<-- [start:{m['section']}] -->" in target.read_text(encoding="utf-8"), m.group(0)


# What the pages held before their figures came from records (docs/notes/ at commit be4427c): the check
# must find these.
OLD = [
    "| 2 kHz | 1000 Hz | 8,8 steps | 250 Hz | 0.0551 (0.389) | 0.0559 (1.168) | 0.0547 (2.342) | 162 |",
    "alone is 0.05 µm rms. The same run with the excitation's fastest references\n"
    "at 1600 µm/s instead of 2000 gave 0.0686 / 0.0664 / 0.0725 µm at 50 rad/s",
    "took 41 s and gave 0.0537 / 0.0558 / 0.0620 / 0.0726 µm.",
    "(0.0162 against 0.0256), 0.001 µm worse at 5 rad/s.",
    "PID is within 3.4 % at every frequency",
    "there the flow is 33–222x below PID",
    "gave 2.34 µs median float32 native (1.79 µs per 100 µs loop cycle)",
    "Training took 81–154 s per model with two trainings side by side",
    "The median true-position erms at 50 rad/s is 0.0169 µm, the worst seed's 0.0206.",
]


@pytest.mark.parametrize("text", OLD, ids=range(len(OLD)))
def test_the_check_finds_a_typed_figure(text):
    assert hand_typed(text), text


def test_the_check_leaves_includes_code_and_settings_alone():
    page = (
        "A 500 Hz model at the 0.05 µm noise floor, 5 rad/s; `--set creep.a1=0.1785` and `0.0512 µm`.\n\n"
        '--8<-- "docs/results/loop_rates.md:table-1"\n\n'
        "```text\n| 1 | 0.0534 µm |\n|---|---|\n```\n\n<!-- 12.5 ms -->\n[a link](../results/x_0.25s.md)\n"
    )
    assert hand_typed(page) == []


def test_the_old_pages_fail_the_check():
    """Every notes page with figures, as it stood before this check (commit be4427c), fails it."""
    old = subprocess.run(
        ["git", "-C", str(ROOT), "ls-tree", "--name-only", "be4427c", "docs/notes/"], capture_output=True, text=True
    )
    if old.returncode != 0:
        pytest.skip("the commit be4427c is not in this checkout's history")
    names = [n for n in old.stdout.split() if n.endswith(".md") and not n.endswith("index.md")]
    assert len(names) == 13, names
    for name in names:
        text = subprocess.run(
            ["git", "-C", str(ROOT), "show", f"be4427c:{name}"], capture_output=True, text=True, check=True
        ).stdout
        assert len(hand_typed(text)) >= 3, name
