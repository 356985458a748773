"""Every number in docs/*.md and README.md is checked by a named test, or is of a kind that needs none.

A number is covered by a marker naming the test that checks it: ``<!-- checked-by: tests/test_x.py::test_y -->``
on a line of its own covers the block that follows (up to the next blank line: a table, a paragraph, a list
item), at the end of a line that line alone.  The named test must exist and its file must name the page.
Exempt (:func:`numbers`): fenced code blocks and inline code (configuration literals, commands), link
targets and HTML comments, section numbers of headings, numbered-list markers, figure, table, equation and
section references, dates, versions, paper citations (a parenthesis holding a year, "et al." to the year), and
digits inside names (P1, fig10, 2f_s, 3λ).

Pages in :data:`COVERED` must have no other number; every other page is listed in :data:`UNCHECKED` with the
count of its numbers not yet covered, a ratchet: a new unchecked number fails the test, and so does a page
that got better without its count lowered here.
"""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md")) + ["README.md"]

#: Pages with every number covered or exempt.
COVERED = ["docs/examples.md", "docs/index.md", "docs/tolerances.md"]
#: Pages not yet covered: their count of numbers neither exempt nor under a marker (only ever lowered).
UNCHECKED = {"docs/budget.md": 74, "docs/capsule.md": 172, "docs/capsule_path.md": 182, "docs/design.md": 61, "docs/detector.md": 246, "docs/gravity.md": 116, "docs/noise.md": 67, "docs/robustness.md": 152, "docs/shapes.md": 105, "docs/simulation.md": 263, "docs/sweeps.md": 240, "README.md": 94}

_NUM = re.compile(r"(?<![\w.])[-+−]?\d+(?:[.,]\d+)*(?:e[-+−]?\d+)?(?![\w])")
_MARK = re.compile(r"<!--\s*checked-by:\s*(tests/[\w/]+\.py)::(\w+)\s*-->")
_STRIP = [re.compile(p, re.I) for p in (
    r"<!--.*?-->",                                                   # comments (markers)
    r"`[^`]*`",                                                      # inline code
    r"\]\([^)]*\)",                                                  # link targets
    r"https?://\S+",
    r"^\s*#+\s+\d+(?:\.\d+)*\.?",                                    # a heading's section number
    r"^\s*\d+\.\s",                                                  # a numbered-list marker
    r"\b(?:Figures?|Figs?\.|Tables?|Eqs?\.|equations?|sections?|chapter|ch\.)\s*\(?\d+[a-z]?\)?"
    r"(?:\s*(?:[-–,]|and)\s*\(?\d+[a-z]?\)?)*",                      # figure/table/equation references
    r"\b\d{4}-\d{2}-\d{2}\b",                                        # dates
    r"\b(?:v|version|Python|Drake|numpy|scipy|matplotlib|dask|Sphinx|pydrake)\s*\d+(?:\.\d+)+\b",
    r"\b\d+\.\d+\.\d+\b",                                            # versions
    r"\b[A-Z][\w-]+ et al\.?[^)]*?\b(?:19|20)\d{2}\b",               # a citation up to its year
    r"\([^()]*\b(?:19|20)\d{2}\b[^()]*\)",                           # a parenthesis holding a year
)]


def numbers(line: str) -> list:
    """The numbers of one line of Markdown text outside code, that no exemption covers."""
    for pat in _STRIP:
        line = pat.sub(" ", line)
    return _NUM.findall(line)


def unchecked(text: str) -> tuple:
    """``(unchecked, markers)``: [(line number, line)] of lines with numbers no marker covers, and every
    marker's (file, test)."""
    out, markers, fence, block = [], [], False, False
    for i, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith(("```", "~~~")):
            fence = not fence
            continue
        if fence:
            continue
        m = _MARK.search(line)
        if m:
            markers.append(m.groups())
            if line.strip() == m.group(0):
                block = True
                continue
        if not line.strip():
            block = False
            continue
        if not (block or m) and numbers(line):
            out.append((i, line))
    return out, markers


def _tests_in(path: Path) -> set:
    return {n.name for n in ast.walk(ast.parse(path.read_text(encoding="utf-8"))) if isinstance(n, ast.FunctionDef)}


def test_the_extractor_exempts_what_it_says_and_finds_the_rest():
    assert numbers("the budget total 1.05e-15 against 5e-15 at 0.3 Hz") == ["1.05e-15", "5e-15", "0.3"]
    assert numbers("## 4. Confirmation (Figure 12, Table 1, Figures 10-12, Eq. (3))") == []
    assert numbers("`duration_s: 28.0` and [docs](docs/a2.md), Drake 1.51.1, P1, fig10, 2f_s, 3λ") == []
    assert numbers("(Iafolla et al., Mem. SAIt 2008) and Tröbs and Heinzel, Measurement 39 (2006) 120") == ["39",
                                                                                                           "120"]
    assert numbers("Lorenzini et al., Nuovo Cimento 1994: a 95 s run") == ["95"]
    text = ("intro 3 m\n\n<!-- checked-by: tests/test_a.py::test_b -->\n| x | 2.5 |\n| y | 7 |\n\nafter 9\n"
            "one 4 <!-- checked-by: tests/test_c.py::test_d -->\n```\nkey: 12\n```\n")
    lines, markers = unchecked(text)
    assert [n for n, _ in lines] == [1, 7] and markers == [("tests/test_a.py", "test_b"), ("tests/test_c.py", "test_d")]


@pytest.mark.parametrize("page", PAGES)
def test_every_number_on_the_page_is_checked_or_exempt(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    lines, markers = unchecked(text)
    for file, test in markers:
        f = ROOT / file
        assert f.is_file() and test in _tests_in(f), f"{page}: marker names {file}::{test}, which does not exist"
        assert Path(page).name in f.read_text(encoding="utf-8"), f"{page}: {file} does not read this page"
    n = sum(len(numbers(ln)) for _, ln in lines)
    if page in COVERED:
        assert n == 0, f"{page}: numbers neither checked nor exempt:\n" + "\n".join(f"{i}: {ln}" for i, ln in lines)
    else:
        assert page in UNCHECKED, f"{page}: a new page must be covered (COVERED) or listed in UNCHECKED"
        assert n <= UNCHECKED[page], (f"{page}: {n - UNCHECKED[page]} new number(s) neither checked nor exempt "
                                      "(add a test and a checked-by marker):\n"
                                      + "\n".join(f"{i}: {ln}" for i, ln in lines))
        assert n == UNCHECKED[page], f"{page}: now {n} unchecked numbers; lower UNCHECKED[{page!r}] to {n}"
