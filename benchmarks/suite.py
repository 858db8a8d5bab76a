"""Time the README test command, as CI runs it: a fresh design cache each run.

Run from the repository root (nothing else running, for a fair figure):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/suite.py [--runs 3]

Each run executes the pytest part of the command that ``.ci/run`` reads from
README.md (the line after ``<!-- test-command -->``): the venv and the
``pip install`` before it are done once, beforehand, and are not timed (the
budget is the suite's). The pytest invocation is the README's, with
``FOURDOF_EDU_CACHE`` set to a new empty folder (as ``.ci/run`` does) and
``-q --junitxml=...`` added so the time of every file is known. It prints,
in Markdown for benchmarks/RESULTS.md:

* the wall time of each run, their median, the tests passed/failed,
  where the cores' time went during the run (busy, idle, and the steal time
  the hypervisor gave to other machines, /proc/stat), and the machine's
  speed just before it (``import fourdof_edu`` in a fresh process, median
  of 3: 1.6 to 2.0 s on this machine on 2026-12-20, and the suite's time
  moved with it);
* the slowest files of the last run (sum of their tests' times);

and rewrites ``tests/durations.json`` (file -> seconds, from the last run),
which ``tests/ordering.py`` reads to hand the longest files out first: a
tracked file, so commit it with the measurement it comes from (the order it
sets is the order of the next run, not of the runs just timed).

Issue 17's budget: the command within 5 minutes on this 2-core machine.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_command() -> str:
    """The README's test command, found as .ci/run finds it."""
    lines = (ROOT / "README.md").read_text().splitlines()
    k = lines.index("<!-- test-command -->") + 1
    while lines[k].startswith("```"):
        k += 1
    return lines[k]


def pytest_part(cmd: str) -> str:
    """The pytest invocation of the command (the venv install is done once)."""
    return cmd[cmd.index(".venv/bin/python -m pytest"):]


def file_of(case: ET.Element) -> str:
    """The file a JUnit test case belongs to, as a path from the root."""
    name = case.get("classname", "")
    if ".ipynb" in name:                      # nbval: course.11_x.ipynb
        stem = name[:name.index(".ipynb")]
        parts = stem.split(".")
        return "/".join(parts[:-1] + [parts[-1] + ".ipynb"]) if len(parts) > 1 else stem
    parts = name.split(".")
    # tests.test_x[.Class] or fourdof_edu.module (a doctest)
    for k in range(len(parts), 0, -1):
        cand = ROOT.joinpath(*parts[:k]).with_suffix(".py")
        if cand.exists():
            return str(cand.relative_to(ROOT))
    return name


def cpu_times() -> list[float]:
    """The machine's CPU seconds so far (all cores), from /proc/stat's first
    line: user, nice, system, idle, iowait, irq, softirq, steal (Linux)."""
    with open("/proc/stat") as f:
        fields = f.readline().split()[1:9]
    return [int(v) / os.sysconf("SC_CLK_TCK") for v in fields]


def cpu_share(before: list[float], after: list[float]) -> str:
    """Where the cores' time went during a run: busy (user + system), idle,
    and steal (time the hypervisor gave to other machines: a run with much
    steal is slow for reasons outside this repository)."""
    d = [b - a for a, b in zip(before, after)]
    total = sum(d) or 1.0
    busy = d[0] + d[1] + d[2] + d[5] + d[6]
    return (f"busy {100 * busy / total:.0f} %, idle {100 * (d[3] + d[4]) / total:.0f} %, "
            f"steal {100 * d[7] / total:.0f} %")


def calibration() -> float:
    """Seconds for ``import fourdof_edu`` in a fresh interpreter, the median
    of 3: the machine's speed at the moment. Most of a run is processes
    that start this way (kernels, the CLI, nbgrader), and this shared
    machine's speed drifts by half within a day without steal time showing,
    so runs are compared with this number beside them."""
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import fourdof_edu"], cwd=ROOT, check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def durations(junit: Path) -> dict[str, float]:
    per = collections.Counter()
    for case in ET.parse(junit).getroot().iter("testcase"):
        per[file_of(case)] += float(case.get("time", 0.0))
    return dict(per)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    cmd = pytest_part(test_command())
    walls, results, shares, speeds, last = [], [], [], [], {}
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="fourdof-suite-") as tmp:
            junit = Path(tmp) / "junit.xml"
            env = dict(os.environ, FOURDOF_EDU_CACHE=str(Path(tmp) / "cache"))
            speeds.append(calibration())
            t0, c0 = time.perf_counter(), cpu_times()
            res = subprocess.run(f"{cmd} -q --junitxml={junit}", shell=True, cwd=ROOT,
                                 env=env, capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            shares.append(cpu_share(c0, cpu_times()))
            tail = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else res.stderr[-300:]
            results.append(re.sub(r"=+", "", tail).strip())
            last = durations(junit)
            print(f"run {run + 1}: {walls[-1]:.1f} s, {results[-1]} ({shares[-1]}; "
                  f"import fourdof_edu {speeds[-1]:.2f} s before)", file=sys.stderr)
            for line in res.stdout.splitlines():        # what failed, for the record
                if line.startswith(("FAILED", "ERROR")):
                    print(f"  {line}", file=sys.stderr)
    load = os.getloadavg()
    print(f"`{cmd}` ({args.runs} runs, fresh design cache each; load average after: "
          f"{load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f})\n")
    print("| run | wall (s) | result | the cores during the run | import fourdof_edu "
          "before (s) |\n|---|---:|---|---|---:|")
    for k, (w, r, c, v) in enumerate(zip(walls, results, shares, speeds), 1):
        print(f"| {k} | {w:.1f} | {r} | {c} | {v:.2f} |")
    print(f"| **median** | **{statistics.median(walls):.1f}** | | | |\n")
    total = sum(last.values())
    print(f"Slowest files of the last run (sum of their tests' times; all files: "
          f"{total:.0f} s on {os.cpu_count()} cores):\n")
    print("| file | s |\n|---|---:|")
    for name, t in sorted(last.items(), key=lambda kv: -kv[1])[:15]:
        print(f"| `{name}` | {t:.1f} |")
    (ROOT / "tests" / "durations.json").write_text(
        json.dumps({k: round(v, 2) for k, v in sorted(last.items())}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
