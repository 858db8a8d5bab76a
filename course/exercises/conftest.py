"""Collection of the exercise notebooks: the source notebooks run once, in the nbgrader test.

``tests/test_nbgrader.py`` grades a submission made of the solutions: the
notebooks it autogrades are these source notebooks cell for cell (the
solutions and the hidden tests back in place), and it checks that they are
(the same code cells) and that every cell runs without an error, which is
what nbval would check here. So nbval does not run them a second time when
it collects ``course/``: that run cost eleven more kernels, each importing
control, scipy.signal and matplotlib before the first check.

A notebook named on the command line still runs under nbval, as the author
of an exercise does while writing it::

    .venv/bin/python -m pytest -n 0 course/exercises/03_norms_exercise.ipynb

``solutions/chapter_exercises.ipynb`` (the answers to the chapters' inline
exercises, not graded by nbgrader) is collected as usual. nbgrader's
configuration leaves ``*.py`` out of the student release.
"""

collect_ignore_glob = ["[0-9][0-9]_*_exercise.ipynb"]
