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

With ``--isolated`` a fourth pass runs each notebook's Run All alone from
an empty cache of its own (**cold alone**): what a student waits who opens
that chapter first.

A warm pass that stores new cache entries was not warm: the script counts
the entries before and after each pass and says so, and it checks that the
library's code (``fourdof_edu.cache.code_fingerprint``, part of every key)
did not change while it ran (an edit of the package makes every entry
stale).

Issue 17's budgets: no chapter over 30 s warm, the whole course within 2
minutes (warm). The table goes to standard output in Markdown, for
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


def entries(cache: str) -> int:
    """The number of results stored in the cache folder."""
    return sum(1 for _ in Path(cache).rglob("*.joblib"))


def fingerprint() -> str:
    """The library's code fingerprint, as a fresh process computes it."""
    return subprocess.run(
        [sys.executable, "-c", "from fourdof_edu import cache; print(cache.code_fingerprint())"],
        cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("notebooks", nargs="*", help="default: every chapter of course/")
    ap.add_argument("--exercises", action="store_true",
                    help="also the exercise notebooks of course/exercises/")
    ap.add_argument("--isolated", action="store_true",
                    help="also each notebook's Run All alone from an empty cache")
    args = ap.parse_args(argv)
    books = ([Path(b).resolve() for b in args.notebooks] if args.notebooks
             else sorted((ROOT / "course").glob("*.ipynb")))
    if args.exercises:
        books += sorted((ROOT / "course" / "exercises").glob("*.ipynb"))
    code = fingerprint()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from suite import calibration          # the machine's speed, as suite.py reports it
    speed = calibration()
    stored = {}
    with tempfile.TemporaryDirectory(prefix="fourdof-course-cache-") as cache:
        passes = {}
        for name, runner in (("cold", run_nbval), ("warm", run_nbval),
                             ("runall", run_all)):
            n0 = entries(cache)
            passes[name] = {nb: runner(nb, cache) for nb in books}
            stored[name] = entries(cache) - n0
    cold, warm, runall = passes["cold"], passes["warm"], passes["runall"]
    alone = {}
    if args.isolated:
        for nb in books:
            with tempfile.TemporaryDirectory(prefix="fourdof-course-alone-") as own:
                alone[nb] = run_all(nb, own)
    head = "| notebook | cold, nbval (s) | warm, nbval (s) | warm, Run All (s) |"
    rule = "|---|---:|---:|---:|"
    if alone:
        head, rule = head + " cold alone, Run All (s) |", rule + "---:|"
    print(head + " result (warm nbval) |")
    print(rule + "---|")

    def cell(res):
        return f"{res[0]:.1f}" + ("" if res[1] in ("ran",) or "passed" in res[1]
                                  else " FAILED")

    for nb in books:
        row = (f"| `{nb.relative_to(ROOT)}` | {cold[nb][0]:.1f} | {warm[nb][0]:.1f} "
               f"| {cell(runall[nb])} |")
        if alone:
            row += f" {cell(alone[nb])} |"
        print(f"{row} {warm[nb][1]} |")
    tc, tw, tr = (sum(v[0] for v in d.values()) for d in (cold, warm, runall))
    total = f"| **all** | **{tc:.1f}** | **{tw:.1f}** | **{tr:.1f}** |"
    if alone:
        total += f" **{sum(v[0] for v in alone.values()):.1f}** |"
    print(total + " |")
    for label, d in (("Run All", runall), ("cold alone", alone)):
        for nb in d:
            if d[nb][1] != "ran":
                print(f"\n{label} of {nb.name}: {d[nb][1]}")
    print(f"\nthe machine before the passes: import fourdof_edu {speed:.2f} s "
          "(median of 3, as benchmarks/suite.py reports it)")
    print(f"cache entries stored: cold pass {stored['cold']}, warm nbval pass "
          f"{stored['warm']}, warm Run All pass {stored['runall']}"
          + ("" if stored["warm"] == stored["runall"] == 0
             else " (A WARM PASS COMPUTED: its times are not warm times)"))
    if fingerprint() != code:
        print("THE LIBRARY'S CODE CHANGED DURING THE RUN: the cache keys changed, "
              "the warm passes were not warm; run again on a tree nobody edits")
    slow = [nb.name for nb in books
            if max(warm[nb][0], runall[nb][0]) > BUDGET_CHAPTER]
    print(f"warm over {BUDGET_CHAPTER:.0f} s: {', '.join(slow) if slow else 'none'}")
    if alone:
        slow = [nb.name for nb in books if alone[nb][0] > BUDGET_CHAPTER]
        print(f"cold alone over {BUDGET_CHAPTER:.0f} s: {', '.join(slow) if slow else 'none'}")
    what = "the whole course" if not args.notebooks else f"these {len(books)} notebooks"
    verdict = "within" if tr <= BUDGET_COURSE else "OVER"
    print(f"{what} warm: {tr:.1f} s as Run All ({verdict} the {BUDGET_COURSE:.0f} s budget), "
          f"{tw:.1f} s under nbval (one pytest process per notebook)")


if __name__ == "__main__":
    main()
