"""Every number in a chapter's prose comes from a computed value.

The course's rule: a number written in a markdown cell is either built into
Markdown by a code cell from results, or asserted in a code cell *before* the
markdown cell that quotes it (``assert abs(mu - 3.92) < 0.02``,
``np.isclose(order, 30)``, a ``check_*`` call). This test reads every
chapter, finds each number in the prose, and fails when no earlier code line
that asserts or checks something contains that number.

What is not a quoted result, and so exempt:

* references: a chapter, section, figure, table, equation, page, appendix,
  exercise or step number ("thesis 6.2.4", "Figure 22", "(4.12)");
* years, and integers from 0 to 10 used as counts ("two inputs", "4 DOF");
* text in code spans, maths (``$...$``), link targets and HTML comments;
* numbers a cell declares explicitly, with its reason, in an HTML comment
  ``<!-- prose-numbers: 6.1 6.4 (numbered items of this list) -->``. The
  comment is visible to every reviewer of the source, so an exemption is a
  decision someone wrote down, not an accident.

The exercises are not checked: their prose states the task's data.
"""
from __future__ import annotations

import ast
import json
import math
import re
from pathlib import Path

import pytest

COURSE = Path(__file__).resolve().parents[1] / "course"
CHAPTERS = sorted(COURSE.glob("*.ipynb"))

# A number in prose: 12, 3.92, .5, 1e-10, 30 %, -15. Not part of a word or an
# identifier (W_2, H2, x1, 4DOF), not a version or section tail (2.1.3).
_NUMBER = re.compile(
    r"(?<![\w.\-^/])[-\u2212]?(?:\d+(?:\.\d+)*(?:[eE][-+\u2212]?\d+)?|\.\d+)"
    r"(?:\s*%)?(?![\w.]\d|\w)")
_REF_WORDS = (r"thesis|chapters?|sections?|sec\.|figures?|figs?\.|tables?|"
              r"eqs?\.|equations?|pages?|pp?\.|\u00a7|appendix|app\.|"
              r"exercises?|cells?|steps?|parts?|issues?|versions?|python|"
              r"theorems?|lemmas?|examples?|ex\.|assumptions?|notebooks?|"
              r"problems?|items?|S&P|Skogestad|Zhou")
_SEP = r"(?:\s*(?:,|;|and|or|to|-|\u2013|&)\s*)"
_REF_GROUP = re.compile(
    rf"(?:{_REF_WORDS})\s*\(?[A-Z]?\d+(?:\.\d+)*[a-z]?\)?"
    rf"(?:{_SEP}\(?[A-Z]?\d+(?:\.\d+)*[a-z]?\)?)*", re.I)
_EQ_REF = re.compile(r"\(\d+(?:\.\d+)+\)")      # (4.12): an equation
_SECTION = re.compile(r"(?<![\w.])\d+\.\d+\.\d+(?:\.\d+)*")   # 6.2.4
_EXEMPT = re.compile(r"<!--\s*prose-numbers:(.*?)-->", re.S)
_CODE_NUMBER = re.compile(
    r"(?<![\w.])(?:\d+(?:_\d+)*(?:\.\d*)?(?:[eE][-+]?\d+)?|\.\d+)")
_ASSERTING = re.compile(r"assert|isclose|allclose|check|approx|raises",
                        re.I)


def _prose(markdown: str) -> str:
    """The markdown's running text: code, maths, links and comments out."""
    text = _EXEMPT.sub(" ", markdown)
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"```.*?```", " ", text, flags=re.S)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.S)
    text = re.sub(r"\$[^$]*\$", " ", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    text = re.sub(r"\[\d+[a-z]?\s*\u00b7", "[", text)     # a link to "08 · ..."
    text = re.sub(r"<[^>]+>", " ", text)
    text = re.sub(r"^\s*#+\s*\d+(?:\.\d+)*\.?", "#", text, flags=re.M)
    text = re.sub(r"^\s*\d+\.\s", " ", text, flags=re.M)   # list numbers
    text = re.sub(r"10\^\{?([-+\u2212]?\d+)\}?", r"1e\1", text)
    text = _REF_GROUP.sub(" ", text)
    text = _EQ_REF.sub(" ", text)
    text = _SECTION.sub(" ", text)
    return text


def _value(token: str) -> tuple[float, bool]:
    percent = token.endswith("%")
    token = token.rstrip("% ").replace("\u2212", "-")
    return abs(float(token)), percent


def prose_numbers(markdown: str) -> list[tuple[str, float, bool]]:
    """The numbers of one markdown cell that must come from a computation."""
    declared = set()
    for found in _EXEMPT.findall(markdown):
        declared.update(_NUMBER.findall(found))
    numbers = []
    for match in _NUMBER.finditer(_prose(markdown)):
        token = match.group(0).strip()
        if token in declared or token.rstrip("% ") in declared:
            continue
        try:
            value, percent = _value(token)
        except ValueError:
            continue
        integer = re.fullmatch(r"-?\d+", token.replace("\u2212", "-"))
        if integer and not percent and (value <= 10 or 1900 <= value <= 2100):
            continue
        numbers.append((token, value, percent))
    return numbers


#: A call that checks: assert_allclose, np.isclose, pytest.approx, check_*.
_CHECKING_CALL = re.compile(r"assert|isclose|allclose|check|approx|raises", re.I)


def _constants(node: ast.AST) -> set[float]:
    """The numeric literals inside ``node`` (a format spec is text, not one)."""
    return {abs(float(n.value)) for n in ast.walk(node)
            if isinstance(n, ast.Constant) and isinstance(n.value, (int, float))
            and not isinstance(n.value, bool)}


def _call_name(call: ast.Call) -> str:
    f = call.func
    return f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")


def asserted_numbers(code: str) -> set[float]:
    """Numeric literals that `code` asserts or checks.

    Those in the condition of an ``assert`` statement, and those among the
    arguments of a checking call (``np.isclose``, ``assert_allclose``,
    ``pytest.approx``, a ``check_*`` function). Not a number that merely
    stands on the same line (a format width ``:10s``, a ``100 * s``
    beside a call). A cell that does not parse (an IPython magic) is read
    line by line, as before.
    """
    try:
        tree = ast.parse(code)
    except SyntaxError:
        values = set()
        for line in code.splitlines():
            if _ASSERTING.search(line):
                for literal in _CODE_NUMBER.findall(line):
                    values.add(abs(float(literal.replace("_", ""))))
        return values
    values: set[float] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assert):
            values |= _constants(node.test)
        elif isinstance(node, ast.Call) and _CHECKING_CALL.search(_call_name(node)):
            for arg in [*node.args, *(k.value for k in node.keywords)]:
                values |= _constants(arg)
    return values


def _matches(value: float, percent: bool, known: set[float]) -> bool:
    wanted = [value, value / 100] if percent else [value]
    return any(math.isclose(w, k, rel_tol=1e-9, abs_tol=0.0)
               for w in wanted for k in known)


def unbacked_numbers(notebook: dict) -> list[str]:
    """Each prose number no earlier assertion backs, as 'cell N: token'."""
    known: set[float] = set()
    missing = []
    for index, cell in enumerate(notebook["cells"]):
        source = "".join(cell["source"])
        if cell["cell_type"] == "code":
            known |= asserted_numbers(source)
        elif cell["cell_type"] == "markdown":
            for token, value, percent in prose_numbers(source):
                if not _matches(value, percent, known):
                    missing.append(f"cell {index}: {token!r}")
    return missing


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_every_prose_number_is_computed(path):
    missing = unbacked_numbers(json.loads(path.read_text()))
    assert not missing, (
        f"{path.name} quotes numbers in markdown that no earlier code cell "
        f"asserts: {', '.join(missing)}. Assert each value in a code cell "
        "before the text (or build the Markdown from the result); a "
        "reference number can be declared in the cell as "
        "<!-- prose-numbers: N (why) -->.")


def _notebook(*cells):
    return {"cells": [{"cell_type": kind, "source": [text]}
                      for kind, text in cells]}


def test_an_unasserted_number_fails():
    nb = _notebook(("code", "mu = f()"), ("markdown", "The peak is 3.92."))
    assert unbacked_numbers(nb) == ["cell 1: '3.92'"]


def test_an_assert_before_the_text_backs_it():
    nb = _notebook(("code", "assert abs(mu - 3.92) < 0.02\n"
                            "assert np.isclose(p, 0.3)"),
                   ("markdown", "The peak is 3.92, with order 30 and 30 %."),
                   ("code", "assert order == 30"))
    assert unbacked_numbers(nb) == ["cell 1: '30'"]


def test_an_assert_after_the_text_does_not_count():
    nb = _notebook(("markdown", "The spread is 1e10."),
                   ("code", "assert spread > 1e10"))
    assert unbacked_numbers(nb) == ["cell 0: '1e10'"]


def test_references_counts_and_declared_numbers_are_exempt():
    nb = _notebook(("markdown",
                    "As thesis 6.2.4 and Figures 22 and 26 show (4.12), two "
                    "inputs, in 2009 and section 5.1, `x = 47`, $W_2$."
                    "<!-- prose-numbers: 0.77 (a thesis quote, checked in "
                    "chapter 08) --> It reads 0.77."))
    assert unbacked_numbers(nb) == []


def test_an_assert_of_a_negated_or_power_form_backs_it():
    nb = _notebook(("code", "assert np.all(poles.real < -15)\n"
                            "assert spread > 1e10"),
                   ("markdown", "Poles at -15, a spread of 10^10."))
    assert unbacked_numbers(nb) == []


def test_a_format_width_or_a_neighbour_on_the_line_does_not_back_a_number():
    nb = _notebook(("code", 'print(f"{form:10s} {assert_close(a, b):9.1e}")\n'
                            "x = 100 * s; check(x)"),
                   ("markdown", "A 10 % error and 100 points, 9.1 in all."))
    assert unbacked_numbers(nb) == ["cell 1: '10 %'", "cell 1: '100'", "cell 1: '9.1'"]


def test_a_checking_call_backs_its_arguments():
    nb = _notebook(("code", "np.testing.assert_allclose(mu, 3.92, rtol=0.01)\n"
                            "assert order == pytest.approx(30)"),
                   ("markdown", "mu is 3.92 and the order 30, within 0.01."))
    assert unbacked_numbers(nb) == []
