"""Time every design of the thesis: DK-iteration, simulation, and the CLI.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/designs.py

Prints, per design, the DK-iteration time (synthesis + mu + fits), the
simulation time of the thesis scenario, mu, the controller order and the
simulation method, then the wall time of ``python -m fourdof_edu reproduce
--all`` in a subprocess (figures and files included). The design cache is
off throughout: these are the computations' times. Targets (issues 5
and 6): each pendulum DK design under 20 s; the two article designs
reproduced under a minute; ``reproduce --all`` under 3 minutes.
"""
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from fourdof_edu import designs  # noqa: E402


def main():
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
    for args in (["article-incomplete", "article-complete"], ["--all"]):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "fourdof_edu", "reproduce", *args,
                            "--out", tmp], check=True, capture_output=True,
                           env=dict(os.environ, FOURDOF_EDU_CACHE="off"))
            print(f"reproduce {' '.join(args)}: {time.perf_counter() - t0:.1f} s "
                  "(a fresh process: imports, designs, figures, files)")


if __name__ == "__main__":
    main()
