"""Time every chapter of the course cold and warm, as the test command and a
student run it.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/course.py [--exercises] [NOTEBOOK ...]

Three passes over the notebooks, one after the other, all with one design
cache (``FOURDOF_EDU_CACHE`` set to a new, empty folder at the start):

* **cold (nbval)**: each notebook in its own ``pytest --nbval-lax
  --nbval-current-env`` process (pytest start and kernel start included), the
  chapters in course order, so a chapter may reuse what an earlier one
  computed, as it does for a student working through the course and in the
  test command (CI starts from an empty cache too);
* **warm (nbval)**: the same again with that cache: a student's second Run All
  as the test command sees it;
* **warm Run All**: each notebook executed top to bottom in a fresh kernel by
  nbclient (the engine behind JupyterLab's "Restart Kernel and Run All" and
  ``jupyter execute``): kernel start, every cell, kernel shutdown; no pytest,
  no output comparison. This is what a student waits for.

Issue 17's budgets: no chapter over 30 s warm, the whole course within 2
minutes. The table goes to standard output in Markdown, for
benchmarks/RESULTS.md.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUDGET_CHAPTER = 30.0       # s, warm (issue 17)
BUDGET_COURSE = 120.0       # s, warm, the whole course (issue 17)


def run_nbval(nb: Path, cache: str) -> tuple[float, str]:
    env = dict(os.environ, FOURDOF_EDU_CACHE=cache)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-n", "0", "--nbval-lax", "--nbval-current-env", str(nb)],
                         cwd=ROOT, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    out = res.stdout.strip().splitlines()
    return dt, (out[-1] if out else res.stderr[-200:]).strip("= ")


RUN_ALL = """
import sys, nbformat
from nbclient import NotebookClient
path = sys.argv[1]
nb = nbformat.read(path, as_version=4)
NotebookClient(nb, timeout=1800, kernel_name="python3",
               resources={"metadata": {"path": sys.argv[2]}}).execute()
"""


def run_all(nb: Path, cache: str) -> tuple[float, str]:
    """Run All in a fresh kernel; the clock includes the nbclient process'
    start (about 0.3 s: nbformat and nbclient imports), as a student's
    Run All includes the front end's work."""
    env = dict(os.environ, FOURDOF_EDU_CACHE=cache)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", RUN_ALL, str(nb), str(nb.parent)],
                         cwd=ROOT, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    return dt, "ran" if res.returncode == 0 else "FAILED: " + res.stderr.strip()[-200:]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", help="default: every chapter of course/")
    ap.add_argument("--exercises", action="store_true",
                    help="also the exercise notebooks of course/exercises/")
    args = ap.parse_args(argv)
    books = ([Path(b).resolve() for b in args.notebooks] if args.notebooks
             else sorted((ROOT / "course").glob("*.ipynb")))
    if args.exercises:
        books += sorted((ROOT / "course" / "exercises").glob("*.ipynb"))
    with tempfile.TemporaryDirectory(prefix="fourdof-course-cache-") as cache:
        cold = {nb: run_nbval(nb, cache) for nb in books}
        warm = {nb: run_nbval(nb, cache) for nb in books}
        runall = {nb: run_all(nb, cache) for nb in books}
    print("| notebook | cold, nbval (s) | warm, nbval (s) | warm, Run All (s) | result (warm nbval) |")
    print("|---|---:|---:|---:|---|")
    for nb in books:
        ra = f"{runall[nb][0]:.1f}" + ("" if runall[nb][1] == "ran" else " FAILED")
        print(f"| `{nb.relative_to(ROOT)}` | {cold[nb][0]:.1f} | {warm[nb][0]:.1f} "
              f"| {ra} | {warm[nb][1]} |")
    tc, tw, tr = (sum(v[0] for v in d.values()) for d in (cold, warm, runall))
    print(f"| **all** | **{tc:.1f}** | **{tw:.1f}** | **{tr:.1f}** | |")
    for nb in books:
        if runall[nb][1] != "ran":
            print(f"\nRun All of {nb.name}: {runall[nb][1]}")
    slow = [nb.name for nb in books
            if max(warm[nb][0], runall[nb][0]) > BUDGET_CHAPTER]
    print(f"\nwarm over {BUDGET_CHAPTER:.0f} s: {', '.join(slow) if slow else 'none'}")
    print(f"the whole course warm: {tr:.1f} s as Run All, {tw:.1f} s under nbval "
          f"(budget {BUDGET_COURSE:.0f} s)")


if __name__ == "__main__":
    main()
