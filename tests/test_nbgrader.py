"""The exercises as nbgrader assignments: release, autograde, feedback.

One temporary nbgrader course (the repository's configuration,
``course/nbgrader/nbgrader_config.py``, with its root moved to a temporary
folder) serves every test of this module:

1. ``nbgrader generate_assignment exercises`` writes the student release of
   all eleven exercises; it must contain no solution and no hidden test;
2. two students submit: ``right`` with the solutions of the source
   notebooks, ``wrong`` with a typical mistake per exercise (each chosen so
   that a checker has to name its cause);
3. ``nbgrader autograde exercises`` grades every submission into the SQLite
   gradebook (one call, as the lecturer runs it), and ``nbgrader
   generate_feedback`` writes the HTML feedback;
4. the scores are read back from the gradebook: full marks for ``right``,
   the expected partial or zero score (cell by cell) for ``wrong``, and the
   feedback of ``wrong`` quotes the checker's explanation.

The autograded notebooks of ``right`` are the source notebooks cell for cell
(the solutions and the hidden tests back in place), run in nbgrader's own
kernel: :func:`test_right_submission_is_the_source_and_runs_without_error`
checks both, so this module is also the run of the source notebooks (nbval
does not run them a second time: the ``--ignore-glob`` in pyproject.toml).
Each notebook costs a fresh kernel, whose imports (control, scipy.signal,
matplotlib) are most of the time of the light exercises; the designs of
exercises 07 to 11 go through the design cache (``FOURDOF_EDU_CACHE`` is
inherited by nbgrader's kernels), so the wrong submission reuses what the
right one computed.

The expected scores of the wrong submissions follow from which check cells
each mistake must fail (listed per exercise below); they are not outputs of
our code but the grading the exercises are designed to give.

nbgrader runs ``alembic`` through PATH, so every call gets the venv's
``bin/`` first on PATH.
"""
from __future__ import annotations

import html
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time
import warnings

import pytest

import nbgrader  # noqa: F401,E402  (part of the test extra; a missing nbgrader is a failure, not a skip)

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG = ROOT / "course" / "nbgrader" / "nbgrader_config.py"
SOURCE = ROOT / "course" / "exercises"
NOTEBOOKS = sorted(p.stem for p in SOURCE.glob("*.ipynb"))
ASSIGNMENT = "exercises"
VENV_BIN = os.path.dirname(sys.executable)
ENV = dict(os.environ, PATH=VENV_BIN + os.pathsep + os.environ["PATH"],
           OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"))


def _sol(nb, name):
    """The source text of answer cell ``name`` of exercise ``nb`` (solution included)."""
    cells = json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]
    key = nb[:2]
    for c in cells:
        if c.get("metadata", {}).get("nbgrader", {}).get("grade_id") == f"ex{key}-answer-{name}":
            return "".join(c["source"])
    raise KeyError(f"{nb}: no answer cell {name}")


def _swap(nb, name, old, new):
    """The solution of ``nb``/``name`` with one piece replaced: a near miss."""
    text = _sol(nb, name)
    assert old in text, f"{nb}/{name}: the solution no longer contains {old!r}"
    return text.replace(old, new)


# exercise -> (answer cells of the wrong submission, the check cells it must
# fail, a phrase of the checker's explanation that its feedback must quote)
WRONG = {
    "01_monitoring_and_diagnosis_exercise": (
        # the raw observer residual, without the static post-filter M0^-1
        {"R": _swap("01_monitoring_and_diagnosis_exercise", "R",
                    "answer = np.linalg.inv(M0) * R", "answer = R")},
        {"isolated", "simulation"}, "static post-filter"),
    "02_four_dof_controller_exercise": (
        # the negative-feedback sensitivities of a textbook, (1 + G K22)^-1
        {"C": _sol("02_four_dof_controller_exercise", "C").replace("sign=+1", "sign=-1")},
        {"c_parameter", "table1"}, "negative-feedback formula"),
    "03_norms_exercise": (
        # the resonance peak 1/(2 zeta) with sqrt(1 - zeta^2) dropped
        {"norm": "answer = np.linalg.norm(M0, 2) / (2 * zeta)"},
        {"norm", "closed_form"}, "natural frequency"),
    "04_small_gain_and_uncertainty_exercise": (
        # the right size in the wrong direction; part 2 right
        {"Delta": "answer = np.eye(2) / gamma", "W": _sol("04_small_gain_and_uncertainty_exercise", "W")},
        {"delta", "loop_gain"}, "stays invertible"),
    "05_hinf_synthesis_exercise": (
        # half a repair: the noise added, the integrator kept
        {"P": "answer = plant(We=fd.nd2sys([1], [1, 0]), Wn=0.01)"},
        {"synthesis", "intent"}, "A1"),
    "06_mu_and_dk_iteration_exercise": (
        # the lower bound from a single start of the optimiser: a local maximum
        {"bounds": _swap("06_mu_and_dk_iteration_exercise", "bounds",
                         "start = max(((a, b) for a in grid for b in grid), key=rho)",
                         "start = np.zeros(2)")},
        {"bounds", "brute_force"}, "local maxima"),
    "07_article_example_exercise": (
        # the starting design, noise weight unchanged: its quiet reference step is not
        # the asked improvement either, so check_reference fails too
        {"design": 'answer = designs.build("article-complete", Wn=0.2)'},
        {"isolation", "reference", "maps"}, "the fault is not isolated"),
    "08_pendulum_designs_exercise": (
        # the thesis' slow ramp instead of an abrupt step, and a step size that is
        # not the largest. The run itself passes (the ramp is the easier test: the
        # pendulum stays up, the alarm detects, no reference alarm), which is why the
        # scenario is checked on its own
        {"scenario": _swap("08_pendulum_designs_exercise", "scenario",
                           "step(5, 1.5)", "ramp(5, 15, 1.5)"),
         "largest": "answer_largest = 1.5"},
        {"scenario", "run", "signals", "largest"}, "that is a ramp"),
    "09_numerator_denominator_exercise": (
        # the band pass of the 6.2.1 design
        {"Wd": 'answer = designs.build("pendulum-input").weights["Wd"]'},
        {"weight", "tracking", "steady_state"}, "changes only"),
    "10_choosing_weights_exercise": (
        # a low-pass alarm weight "against noise"; part 2 right
        {"Wa": "answer_Wa = fd.nd2sys([0.5], [1, 1])",
         "design": _sol("10_choosing_weights_exercise", "design")},
        {"alarm_weight", "alarm_weight_gains"}, "rolls off"),
    "11_beyond_the_thesis_exercise": (
        # too many states removed (the loop stays stable, mu rises too much), and a
        # sampling period twice the rule's limit (the sampled pendulum is lost)
        {"reduced": _swap("11_beyond_the_thesis_exercise", "reduced",
                          "balanced_truncation(K_full, 15)", "balanced_truncation(K_full, 8)"),
         "Ts": "answer_Ts = 0.4 / wc"},
        {"reduction", "sampling", "sampled_run"}, "too large"),
}


def _command(root, *args):
    return [sys.executable, "-m", "nbgrader", *args, f"--NbGrader.config_file={CONFIG}",
            f"--CourseDirectory.root={root}"]


BLANK = "03_norms_exercise"


def nbgrader(root, *args):
    """Run one nbgrader command on the course at ``root``; fail with its log."""
    out = subprocess.run(_command(root, *args), cwd=root, env=ENV, capture_output=True,
                         text=True, timeout=1800)
    assert out.returncode == 0, f"{' '.join(args)} failed:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}"
    return out.stdout + out.stderr


def _grade_id(cell):
    return cell.get("metadata", {}).get("nbgrader", {}).get("grade_id", "")


def _submit(root, student, answers):
    """Copy the release into submitted/<student>/ with answer cells replaced."""
    release = root / "release" / ASSIGNMENT
    dest = root / "submitted" / student / ASSIGNMENT
    dest.mkdir(parents=True)
    for nb, cells in answers.items():
        data = json.loads((release / f"{nb}.ipynb").read_text())
        for cell in data["cells"]:
            gid = _grade_id(cell)
            name = gid.split("-answer-")[-1] if "-answer-" in gid else None
            if name is not None and cells is not None:
                assert name in cells, f"{nb}: no answer for cell {name}"
                cell["source"] = cells[name]
        (dest / f"{nb}.ipynb").write_text(json.dumps(data, indent=1))
    (dest / "timestamp.txt").write_text("2026-01-01 12:00:00.000000 UTC")


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    """A temporary nbgrader course: released, submitted, autograded, with feedback."""
    root = tmp_path_factory.mktemp("nbgrader_course")
    seconds = {}                            # reported in the log, never asserted
    t0 = time.perf_counter()
    log = nbgrader(root, "generate_assignment", ASSIGNMENT, "--force")
    seconds["release"] = time.perf_counter() - t0
    answer_names = {}
    for nb in NOTEBOOKS:
        cells = json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]
        answer_names[nb] = [_grade_id(c).split("-answer-")[1] for c in cells
                            if "-answer-" in _grade_id(c)]
    right = {nb: {name: _sol(nb, name) for name in names} for nb, names in answer_names.items()}
    _submit(root, "right", right)
    _submit(root, "wrong", {nb: WRONG[nb][0] for nb in NOTEBOOKS})
    # a student who hands in the release untouched (one notebook is enough)
    _submit(root, "blank", {BLANK: None})
    t0 = time.perf_counter()
    log += nbgrader(root, "autograde", ASSIGNMENT, "--force")      # every student
    seconds["autograde"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    log += nbgrader(root, "generate_feedback", ASSIGNMENT, "--force")
    seconds["feedback"] = time.perf_counter() - t0
    from nbgrader.api import Gradebook
    scores = {}
    path = os.environ["PATH"]
    os.environ["PATH"] = ENV["PATH"]        # the gradebook checks its schema with alembic
    try:
        with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
            for student in ("right", "wrong"):
                for nb in NOTEBOOKS:
                    sub = gb.find_submission_notebook(nb, ASSIGNMENT, student)
                    cells = {g.name.split("-test-")[1]: (g.score, g.max_score) for g in sub.grades}
                    scores[student, nb] = (sub.score, sub.max_score, cells)
            sub = gb.find_submission_notebook(BLANK, ASSIGNMENT, "blank")
            scores["blank", BLANK] = (sub.score, sub.max_score, {})
    finally:
        os.environ["PATH"] = path
    scores["seconds"] = seconds
    return root, scores, log


def test_every_exercise_is_an_nbgrader_source_notebook():
    assert len(NOTEBOOKS) == 11 and set(WRONG) == set(NOTEBOOKS)
    for nb in NOTEBOOKS:
        cells = json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]
        meta = [c["metadata"].get("nbgrader", {}) for c in cells]
        tests = [m for m in meta if m.get("grade")]
        answers = [m for m in meta if m.get("solution")]
        text = "".join("".join(c["source"]) for c in cells)
        assert answers and tests, f"{nb}: needs answer cells and graded test cells"
        assert all(m.get("points", 0) > 0 and m.get("locked") for m in tests), nb
        assert "### BEGIN SOLUTION" in text and "### BEGIN HIDDEN TESTS" in text, nb
        assert "fourdof_edu.exercises import" in text, f"{nb}: the tests call the checkers"


def test_readme_points_are_the_notebooks_points():
    readme = (SOURCE / "README.md").read_text()
    for nb in NOTEBOOKS:
        row = re.search(rf"^\| \[`{nb}`\].*\| (\d+) \|$", readme, re.M)
        assert row, f"course/exercises/README.md has no row for {nb}"
        cells = json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]
        points = sum(c["metadata"].get("nbgrader", {}).get("points", 0) for c in cells)
        assert int(row.group(1)) == points, f"{nb}: README says {row.group(1)}, the notebook {points}"


def test_the_documented_release_command_is_the_tested_one():
    readme = (SOURCE / "README.md").read_text()
    command = re.search(r"^(.*nbgrader generate_assignment exercises .*)$", readme, re.M)
    assert command, "course/exercises/README.md should give the release command"
    assert f"--NbGrader.config_file={CONFIG.relative_to(ROOT)}" in command.group(1)
    assert "$PWD/.venv/bin" in command.group(1)      # nbgrader changes directory: PATH absolute


def test_release_contains_no_solution_and_no_hidden_test(course):
    root, _, log = course
    release = root / "release" / ASSIGNMENT
    assert sorted(p.stem for p in release.glob("*.ipynb")) == NOTEBOOKS
    assert sorted(p.name for p in release.iterdir()) == [f"{nb}.ipynb" for nb in NOTEBOOKS], \
        "the release holds the notebooks only (no solutions/, no README, no scripts)"
    for nb in NOTEBOOKS:
        source = json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]
        text = (release / f"{nb}.ipynb").read_text()
        for marker in ("BEGIN SOLUTION", "END SOLUTION", "BEGIN HIDDEN TESTS", "END HIDDEN TESTS"):
            assert marker not in text, f"{nb}: the release still contains {marker}"
        # no line of a solution region or of a hidden test survives
        secret = []
        for cell in source:
            src = "".join(cell["source"])
            for begin, end in (("### BEGIN SOLUTION", "### END SOLUTION"),
                               ("### BEGIN HIDDEN TESTS", "### END HIDDEN TESTS")):
                for block in re.findall(re.escape(begin) + r"(.*?)" + re.escape(end), src, re.S):
                    secret += [ln.strip() for ln in block.splitlines()
                               if len(ln.strip()) > 12 and not ln.strip().startswith("#")]
        assert secret, f"{nb}: found no solution text to look for"
        released = "\n".join("".join(c["source"]) for c in json.loads(text)["cells"])
        leaked = [ln for ln in secret if ln in released]
        assert not leaked, f"{nb}: the release shows solution or hidden-test lines {leaked}"
        # the answer cells are unattempted placeholders, which the checkers report
        answers = [c for c in json.loads(text)["cells"] if "-answer-" in _grade_id(c)]
        assert answers and all("= None" in "".join(c["source"]) for c in answers), nb


def _report(scores, capsys):
    lines = [f"{'exercise':42s} {'right':>9s} {'wrong':>9s}  failed checks of the wrong submission"]
    for nb in NOTEBOOKS:
        r, w = scores["right", nb], scores["wrong", nb]
        failed = sorted(k for k, (s, m) in w[2].items() if s < m)
        lines.append(f"{nb:42s} {r[0]:4g}/{r[1]:<4g} {w[0]:4g}/{w[1]:<4g}  {', '.join(failed)}")
    took = ", ".join(f"{k} {v:.0f} s" for k, v in scores["seconds"].items())
    lines.insert(0, "nbgrader autograde, course/exercises (release: no solutions, no hidden tests)")
    lines.append(f"({took}; {2 * len(NOTEBOOKS) + 1} notebooks graded, each in a fresh kernel "
                 "that first imports control, scipy.signal and matplotlib)")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # a worker's output never reaches the log; its warnings do (the warnings
        # summary). A builtin class: xdist re-creates the warning in the controller
        warnings.warn("not a problem, the grading report:\n" + "\n".join(lines), UserWarning,
                      stacklevel=1)
    else:
        with capsys.disabled():
            print("\n" + "\n".join(lines))


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_right_submission_gets_full_marks(course, nb):
    _, scores, _ = course
    score, max_score, cells = scores["right", nb]
    assert max_score > 0
    lost = {k: v for k, v in cells.items() if v[0] < v[1]}
    assert score == max_score and not lost, f"{nb}: the solution loses points in {lost}"


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_right_submission_is_the_source_and_runs_without_error(course, nb):
    # what nbval checked on the source notebooks (every cell runs, none raises),
    # now checked on the notebook nbgrader graded: the same code cells, in order
    root, _, _ = course
    graded = json.loads((root / "autograded" / "right" / ASSIGNMENT / f"{nb}.ipynb").read_text())
    source = json.loads((SOURCE / f"{nb}.ipynb").read_text())

    def code(cells):
        return ["".join(c["source"]).rstrip() for c in cells if c["cell_type"] == "code"]

    assert code(graded["cells"]) == code(source["cells"]), \
        f"{nb}: the graded right submission is not the source notebook"
    for k, cell in enumerate(c for c in graded["cells"] if c["cell_type"] == "code"):
        assert cell.get("execution_count"), f"{nb}: code cell {k} did not run"
        errors = [o for o in cell.get("outputs", []) if o.get("output_type") == "error"]
        assert not errors, f"{nb}: code cell {k} raised {errors[0].get('ename')}: {errors[0].get('evalue')}"


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_wrong_submission_gets_the_expected_score(course, nb):
    _, scores, _ = course
    score, max_score, cells = scores["wrong", nb]
    must_fail = WRONG[nb][1]
    assert set(cells) >= must_fail, f"{nb}: unknown check cells {must_fail - set(cells)}"
    expected = sum(m for k, (s, m) in cells.items() if k not in must_fail)
    got = {k for k, (s, m) in cells.items() if s < m}
    assert got == must_fail, f"{nb}: the wrong submission fails {sorted(got)}, expected {sorted(must_fail)}"
    assert score == expected < max_score


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_feedback_quotes_the_checker(course, nb):
    root, _, _ = course
    page = root / "feedback" / "wrong" / ASSIGNMENT / f"{nb}.html"
    assert page.exists(), f"{nb}: no feedback was generated"
    text = html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))
    text = re.sub(r"\s+", " ", text)
    phrase = WRONG[nb][2]
    assert phrase in text, f"{nb}: the feedback does not explain the mistake ({phrase!r})"
    right = root / "feedback" / "right" / ASSIGNMENT / f"{nb}.html"
    assert "PASSED" in html.unescape(right.read_text())


def test_an_untouched_release_scores_zero_and_says_not_attempted(course):
    root, scores, _ = course
    score, max_score, _ = scores["blank", BLANK]
    assert score == 0 < max_score
    page = root / "feedback" / "blank" / ASSIGNMENT / f"{BLANK}.html"
    assert "not attempted yet" in html.unescape(page.read_text())


def test_scores_table(course, capsys):
    """Print the scores of every exercise into the test log (and check the totals)."""
    _, scores, _ = course
    _report(scores, capsys)
    assert all(scores["right", nb][0] == scores["right", nb][1] for nb in NOTEBOOKS)


def _hidden_lines(nb):
    lines = []
    for cell in json.loads((SOURCE / f"{nb}.ipynb").read_text())["cells"]:
        src = "".join(cell["source"])
        for block in re.findall(r"### BEGIN HIDDEN TESTS(.*?)### END HIDDEN TESTS", src, re.S):
            lines += [ln.strip() for ln in block.splitlines()
                      if len(ln.strip()) > 12 and not ln.strip().startswith("#")]
    return lines


@pytest.mark.parametrize("nb", NOTEBOOKS)
def test_feedback_shows_no_hidden_test(course, nb):
    # the feedback goes to the students: nbgrader's default keeps the hidden
    # tests in it (exercise 03's would show the closed form of the answer),
    # and a failed cell's traceback quotes them too
    root, _, _ = course
    hidden = _hidden_lines(nb)
    assert hidden, f"{nb}: found no hidden test to look for"
    for student in ("wrong", "right", "blank"):
        page = root / "feedback" / student / ASSIGNMENT / f"{nb}.html"
        if not page.exists():
            continue                      # 'blank' handed in one notebook only
        text = html.unescape(re.sub(r"<[^>]+>", "", page.read_text()))
        leaked = [ln for ln in hidden if ln in text]
        assert not leaked, f"{nb}: {student}'s feedback shows hidden-test lines {leaked[:3]}"


def _readme_snippet():
    text = (SOURCE / "README.md").read_text()
    m = re.search(r"\*\*Scores per exercise\.\*\*.*?```python\n(.*?)```", text, re.S)
    assert m, "README: no per-exercise score snippet"
    return m.group(1)


def test_a_late_notebook_is_skipped_and_the_readme_says_what_to_do(course, capsys):
    """The README's account of a late hand-in, and its per-exercise score snippet, run here."""
    root, scores, _ = course
    late = next(nb for nb in NOTEBOOKS if nb != BLANK)
    dest = root / "submitted" / "blank" / ASSIGNMENT / f"{late}.ipynb"
    # a right answer (the source itself), so that "not graded" (0) differs from "graded" (full)
    shutil.copy(SOURCE / f"{late}.ipynb", dest)
    log = nbgrader(root, "autograde", ASSIGNMENT)                 # as after a first grading
    assert "Skipping existing assignment" in log
    readme = (SOURCE / "README.md").read_text()
    assert "Skipping existing assignment" in readme and "--student=alice --force" in readme
    code = _readme_snippet().replace("sqlite:///build/nbgrader/gradebook.db",
                                     f"sqlite:///{root / 'gradebook.db'}")
    path = os.environ["PATH"]
    os.environ["PATH"] = ENV["PATH"]        # the gradebook checks its schema with alembic
    try:
        capsys.readouterr()
        exec(compile(code, "README snippet", "exec"), {})
        lines = capsys.readouterr().out.splitlines()
    finally:
        os.environ["PATH"] = path
    # the snippet's per-exercise lines are the gradebook's scores read by the fixture
    for student in ("right", "wrong"):
        for nb in NOTEBOOKS:
            score, max_score, _ = scores[student, nb]
            assert any(l.startswith(f"{student} {nb} {score:g}/{max_score:g} (") for l in lines), \
                (student, nb, lines[:3])
    # the late notebook is not graded: it keeps the 0 of "No submitted file", all cells 0
    late_line = next(l for l in lines if l.startswith(f"blank {late} "))
    assert late_line.startswith(f"blank {late} 0/{scores['right', late][1]:g} (")
    assert any(l.startswith(f"blank {BLANK} 0/") for l in lines)
