"""Time every chapter of the course cold and warm, as the test command runs it.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/course.py [--exercises] [NOTEBOOK ...]

Each notebook runs in its own ``pytest --nbval-lax --nbval-current-env``
process (kernel start included), one after the other, twice:

* **cold**: with a fresh, empty design cache (``FOURDOF_EDU_CACHE`` set to a
  new folder), the chapters in course order, so a chapter may reuse what an
  earlier one computed, as it does for a student working through the course
  and in the test command (CI starts from an empty cache too);
* **warm**: the same again with that cache: a student's second Run All.

Issue 17's budgets: no chapter over 30 s warm, the course within 2 minutes.
The table goes to standard output in Markdown, for benchmarks/RESULTS.md.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(nb: Path, cache: str) -> tuple[float, str]:
    env = dict(os.environ, FOURDOF_EDU_CACHE=cache)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-n", "0", "--nbval-lax", "--nbval-current-env", str(nb)],
                         cwd=ROOT, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    out = res.stdout.strip().splitlines()
    return dt, (out[-1] if out else res.stderr[-200:]).strip("= ")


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
        cold = {nb: run(nb, cache) for nb in books}
        warm = {nb: run(nb, cache) for nb in books}
    print("| notebook | cold (s) | warm (s) | result (warm) |")
    print("|---|---:|---:|---|")
    for nb in books:
        print(f"| `{nb.relative_to(ROOT)}` | {cold[nb][0]:.1f} | {warm[nb][0]:.1f} | {warm[nb][1]} |")
    tc = sum(v[0] for v in cold.values())
    tw = sum(v[0] for v in warm.values())
    print(f"| **all** | **{tc:.1f}** | **{tw:.1f}** | |")
    slow = [nb.name for nb in books if warm[nb][0] > 30]
    print(f"\nwarm over 30 s: {', '.join(slow) if slow else 'none'}")


if __name__ == "__main__":
    main()
