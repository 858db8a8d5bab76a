"""The chapters read as text: one sitting per notebook, short code cells.

Issue 16's rule for the course, made checkable:

* a notebook has at most :data:`MAX_CELLS` cells (a longer chapter is split
  into parts, as 02, 08 and 09 are), so one part fits one sitting;
* a code cell has at most :data:`MAX_CODE_LINES` lines of code. Blank lines,
  comments and ``assert`` statements are not counted: the asserts are the
  prose-number rule's checks (``tests/test_prose_numbers.py``) and belong
  beside the call they check. Drawing and bookkeeping that need more go into
  the library (``fourdof_edu.plotting``, ``fourdof_edu.course_helpers``);
* a code cell has at most :data:`MAX_ASSERTS` assert statements, so the
  line limit cannot be met by turning code into asserts: the checks of a
  paragraph stand in the cell just before it, paragraph by paragraph.

The exercises are not checked: a student's answer cell may be long.
"""
from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

COURSE = Path(__file__).resolve().parents[1] / "course"
CHAPTERS = sorted(COURSE.glob("*.ipynb"))

#: One sitting: the longest chapter part had 44 cells when this was written.
MAX_CELLS = 50
#: A cell a student reads at a glance: one call and what it prints or draws.
MAX_CODE_LINES = 15
#: The checks before one paragraph (the prose-number rule), not a page of them.
MAX_ASSERTS = 8


def code_lines(source: str) -> int:
    """Lines of code in a cell, not counting blanks, comments and asserts.

    A cell that does not parse (IPython magics) counts every non-blank,
    non-comment line.
    """
    lines = source.splitlines()
    try:
        tree = ast.parse(source)
    except SyntaxError:
        counted = range(1, len(lines) + 1)
    else:
        counted = set()
        for node in tree.body:
            if not isinstance(node, ast.Assert):
                counted.update(range(node.lineno, node.end_lineno + 1))
    return sum(1 for k in counted
               if lines[k - 1].strip() and not lines[k - 1].lstrip().startswith("#"))


def assert_count(source: str) -> int:
    """Top-level assert statements of a cell (0 if it does not parse)."""
    try:
        return sum(isinstance(node, ast.Assert) for node in ast.parse(source).body)
    except SyntaxError:
        return 0


def long_cells(notebook: dict) -> list[tuple[int, int]]:
    """``(cell index, lines)`` of every code cell over the limit."""
    return [(i, n) for i, cell in enumerate(notebook["cells"])
            if cell["cell_type"] == "code"
            and (n := code_lines("".join(cell["source"]))) > MAX_CODE_LINES]


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_a_chapter_fits_one_sitting(path):
    cells = json.loads(path.read_text())["cells"]
    assert len(cells) <= MAX_CELLS, (
        f"{path.name} has {len(cells)} cells, at most {MAX_CELLS}: split it into "
        f"parts (as 08, 08b, 08c) or trim it")


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_code_cells_are_short(path):
    bad = long_cells(json.loads(path.read_text()))
    assert not bad, (
        f"{path.name}: code cells over {MAX_CODE_LINES} lines of code "
        f"(cell index, lines): {bad}; move drawing and bookkeeping into "
        f"fourdof_edu.plotting or fourdof_edu.course_helpers, or split the cell")


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_a_cell_checks_one_paragraph_not_a_page(path):
    cells = json.loads(path.read_text())["cells"]
    bad = [(i, n) for i, c in enumerate(cells) if c["cell_type"] == "code"
           and (n := assert_count("".join(c["source"]))) > MAX_ASSERTS]
    assert not bad, (
        f"{path.name}: code cells with more than {MAX_ASSERTS} asserts (cell index, "
        f"asserts): {bad}; put each paragraph's checks in the cell just before it")


def test_asserts_are_counted():
    assert assert_count("assert a\nx = 1\nassert b, 'why'\n") == 2


def test_the_counter_ignores_blanks_comments_and_asserts():
    src = "x = 1\n\n# why\nassert x == 1, (\n  'long'\n)\ny = f(x,\n      2)\n"
    assert code_lines(src) == 3


def test_a_long_cell_is_found():
    nb = {"cells": [{"cell_type": "markdown", "source": ["text"]},
                    {"cell_type": "code", "source": ["a = 1\n"] * (MAX_CODE_LINES + 1)}]}
    assert long_cells(nb) == [(1, MAX_CODE_LINES + 1)]


def test_a_magic_cell_is_counted_line_by_line():
    assert code_lines("%matplotlib inline\nx = 1\n") == 2
