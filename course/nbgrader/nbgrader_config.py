"""nbgrader configuration of the course's exercises (nbgrader 0.9.x, standalone).

The source notebooks are ``course/exercises/*.ipynb``: they are one
nbgrader assignment called ``exercises`` (one notebook per chapter). They
hold the solutions between ``### BEGIN SOLUTION`` / ``### END SOLUTION``
and the hidden tests between ``### BEGIN HIDDEN TESTS`` / ``### END HIDDEN
TESTS``; nbgrader removes both from the student release.

Everything nbgrader writes (``release/``, ``submitted/``, ``autograded/``,
``feedback/``, ``gradebook.db``) goes to the course root, by default
``build/nbgrader`` at the top of the repository (ignored by git and outside
the folders that the tests collect). Another root:
``--CourseDirectory.root=/path/to/course``.

The lecturer's command, from the top of the repository, that writes the
student release to ``build/nbgrader/release/exercises``::

    PATH="$PWD/.venv/bin:$PATH" nbgrader generate_assignment exercises --NbGrader.config_file=course/nbgrader/nbgrader_config.py --force

(nbgrader runs ``alembic``, its gradebook migrations, through PATH; in an
activated venv the ``PATH=`` prefix is not needed.) See
``course/exercises/README.md`` for collecting, autograding and feedback.
"""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, os.pardir, os.pardir))
ROOT = os.path.join(REPO, "build", "nbgrader")

try:
    c = get_config()  # noqa: F821  (injected by traitlets when nbgrader loads this file)
    os.makedirs(ROOT, exist_ok=True)      # nbgrader changes into the root first
except NameError:     # imported as a plain module (pytest --doctest-modules): nothing to do
    from traitlets.config import Config
    c = Config()

c.CourseDirectory.course_id = "fourdof_edu"
c.CourseDirectory.root = ROOT
# <source_directory>/exercises/*.ipynb are the source notebooks: course/exercises
c.CourseDirectory.source_directory = os.path.join(REPO, "course")
# only the notebooks go to the students (the README and solutions/ are for the lecturer)
c.CourseDirectory.ignore = [".ipynb_checkpoints", "*.pyc", "__pycache__", "feedback", "README.md",
                            "solutions", "*.py"]

# a solution region becomes this stub: the answer stays None, which every
# checker reports as "not attempted yet" instead of raising
c.ClearSolutions.code_stub = {"python": "# YOUR CODE HERE: replace the None above by your answer"}
c.ClearSolutions.text_stub = "YOUR ANSWER HERE"

# the exercises synthesise and simulate designs: allow a few minutes per cell
c.Execute.timeout = 600

# Feedback goes to the students: it must not show the hidden tests. nbgrader's
# default feedback keeps them (its preprocessors are GetGrades and the HTML
# header only), so they are removed from the cells, and a failed check shows
# its error message (the checker's explanation) without the traceback, which
# would quote the hidden lines.
from nbconvert.preprocessors import CSSHTMLHeaderPreprocessor  # noqa: E402
from nbgrader.preprocessors import ClearHiddenTests, GetGrades, NbGraderPreprocessor  # noqa: E402


class HideTracebacks(NbGraderPreprocessor):
    """Replace the traceback of a failed graded cell by its last line."""

    def preprocess_cell(self, cell, resources, index):
        if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("grade"):
            for out in cell.get("outputs", []):
                if out.get("output_type") == "error":
                    out["traceback"] = [f"{out.get('ename')}: {out.get('evalue')}"]
        return cell, resources


c.GenerateFeedback.preprocessors = [GetGrades, ClearHiddenTests, HideTracebacks,
                                    CSSHTMLHeaderPreprocessor]
