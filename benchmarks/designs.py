"""Time every design of the thesis: DK-iteration, simulation, and the CLI.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/designs.py

Prints, per design, the DK-iteration time (synthesis + mu + fits), the
simulation time of the thesis scenario, mu, the controller order and the
simulation method, then the wall time of ``python -m fourdof_edu reproduce``
in a subprocess (figures and files included): the two article designs, and
``--all`` with the default ``--jobs`` (one worker process per CPU) beside
``--all --jobs 1`` (one design after another). The design cache is off
throughout: these are the computations' times. The load average is printed
before and after (another job on the machine slows the parallel run most).
Targets (issues 5 and 6): each pendulum DK design under 20 s; the two
article designs reproduced under a minute; ``reproduce --all`` under 3
minutes.
"""
import os
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from fourdof_edu import designs  # noqa: E402


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _reproduce(args) -> float:
    """Wall time of one ``reproduce`` in a fresh process, the cache off."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "fourdof_edu", "reproduce", *args,
                        "--out", tmp], check=True, capture_output=True,
                       env=dict(os.environ, FOURDOF_EDU_CACHE="off"))
        return time.perf_counter() - t0


def main():
    cpus = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
            else os.cpu_count())
    print(f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, {cpus} CPUs, {_load()}")
    print(f"{'design':30s} {'DK s':>6s} {'sim s':>6s} {'mu':>7s} {'order':>5s}  method")
    total = 0.0
    for name in designs.names():
        d = designs.build(name)
        t0 = time.perf_counter()
        # the computation itself, not a read of the design cache
        res = d.synthesize("dk", cache=False)
        t1 = time.perf_counter()
        sim = d.simulate(res)
        t2 = time.perf_counter()
        total += t2 - t0
        print(f"{name:30s} {t1 - t0:6.2f} {t2 - t1:6.2f} {res.mu_peak:7.4f} "
              f"{res.controller_order:5d}  {sim.method}")
    print(f"{'all designs':30s} {total:6.2f}")
    print(f"({_load()})")
    two = ["article-incomplete", "article-complete"]
    print(f"reproduce {' '.join(two)}: {_reproduce(two):.1f} s (a fresh process: "
          "imports, designs, figures, files; default --jobs)")
    parallel = _reproduce(["--all"])
    serial = _reproduce(["--all", "--jobs", "1"])
    jobs = min(cpus, len(designs.names()))
    print(f"reproduce --all: {parallel:.1f} s with the default --jobs ({jobs} "
          f"processes), {serial:.1f} s with --jobs 1 ({serial / parallel:.2f}x)")
    print(f"({_load()})")


if __name__ == "__main__":
    main()
