"""DK-iteration benchmark: time and final mu of ``dkiter`` on the textbook
problem of Skogestad and Postlethwaite, "Multivariable Feedback Control",
2nd ed., section 8.12.4 (Tables 8.1 and 8.2): the distillation column with
diagonal input uncertainty and a 2x2 performance block, D-scales of order 4,
61 frequencies in [1e-3, 1e3] rad/s.

Run:  OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/dk.py

Profile (issue 17, "DK itself"): one pendulum design's DK-iteration under
cProfile, where the time goes, old code against new in ONE process:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/dk.py --profile \
        [--design pendulum-input] [--old REV] [--repeats 3]

``--old REV`` (default: the commit before the D-scale fit was sped up) is
loaded from git as a second copy of ``fourdof_edu/dscale.py``; the new
code is the working tree. Both run the same ``dkiter`` (only the D-scale
fit differs), interleaved, and the table gives the median wall-clock time
without the profiler, the share of each step under cProfile, and mu per
iteration (both verified the same way: mussv on the closed loop, peak
refined by mu_peak).

Reference figures for the same problem (not run here): dkpy's documentation
(decargroup/dkpy, doc/examples.rst) reports mu = 1.0133 (or 1.0368 in
another version) after 3 iterations; the issue reports about 80 s for a
dkpy DK design on this machine. Targets of issue 4: under 8 s.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib.util
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import control

import fourdof_edu.dk as dk
from fourdof_edu import designs
from fourdof_edu.dk import dkiter
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug, nd2sys


def distillation():
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    G = daug(nd2sys([1], [75, 1]), nd2sys([1], [75, 1])) * control.ss([], [], [], G0)
    wi = nd2sys([1, 0.2], [0.5, 1])
    wp = nd2sys([10, 1], [10, 1e-5], 0.5)
    return sysic({"G": G, "Wi": daug(wi, wi), "Wp": daug(wp, wp)},
                 inputvar="[ud{2}; w{2}; u{2}]", outputvar="[Wi; Wp; -G - w]",
                 input_to={"G": "[u + ud]", "Wi": "[u]", "Wp": "[G + w]"})


def main(repeats=3):
    P = distillation()
    blk = [[1, 1], [1, 1], [2, 2]]
    omega = np.logspace(-3, 3, 61)
    print("dkiter on Skogestad & Postlethwaite 8.12.4 (distillation, order-4 D-scales, 61 frequencies)")
    print(f"{'iterations':>10} {'best time [s]':>14} {'final mu':>10} {'K order':>8}  mu per iteration")
    for iterations in (3, 4):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = dkiter(P, 2, 2, blk, omega, iterations=iterations, order=4, progress=False)
            times.append(time.perf_counter() - t0)
        peaks = " ".join(f"{h.mu_peak:.4f}" for h in res.history)
        print(f"{iterations:>10} {min(times):>14.2f} {res.mu_peak:>10.4f} {res.K.nstates:>8}  {peaks}")


# the commit whose dscale.py is the "old" fit of --profile: the split of
# dk.py, before the start budget of the fit was cut (60 -> 20 evaluations)
OLD_REV = "c814fc4"

# what the profile table reports: cumulative time of these functions
STEPS = [("step 1: hinfsyn", "hinf.py", "hinfsyn"),
         ("step 2: mussv (grid)", "mu.py", "mussv"),
         ("step 2: mu_peak (refinement)", "mu.py", "mu_peak"),
         ("step 3: D-scale fits", "dscale.py", "fit_dscale_info"),
         ("  of which _grow_order", "dscale.py", "_grow_order"),
         ("step 3: _flatten_scales", "dk.py", "_flatten_scales"),
         ("step 4: scaled_plant", "dk.py", "scaled_plant")]


def _load_old_dscale(rev):
    """fourdof_edu/dscale.py at ``rev`` as a module of the package."""
    root = Path(__file__).resolve().parents[1]
    text = subprocess.run(["git", "show", f"{rev}:fourdof_edu/dscale.py"], cwd=root,
                          capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "dscale_old.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("fourdof_edu._dscale_old", path)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "fourdof_edu"
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _run(design, fit):
    """dkiter on the design with ``fit`` as its D-scale fit."""
    saved = dk.fit_dscale_info
    dk.fit_dscale_info = fit
    try:
        spec = design.spec["dk"]
        return dkiter(design.P, design.nmeas, design.ncon, design.blk, design.omega,
                      iterations=spec["iterations"], order=spec["order"])
    finally:
        dk.fit_dscale_info = saved


def _shares(stats, total):
    out = {}
    for label, filename, func in STEPS:
        # the old copy of dscale.py is loaded from dscale_old.py
        names = ("/" + filename, "/" + filename.replace(".py", "_old.py"))
        cum = sum(v[3] for (f, _, name), v in stats.stats.items()
                  if name == func and f.endswith(names))
        out[label] = cum
    out["total (under cProfile)"] = total
    return out


def profile(name="pendulum-input", old_rev=OLD_REV, repeats=3):
    design = designs.build(name)
    old = _load_old_dscale(old_rev)
    from fourdof_edu import dscale as new
    versions = [(f"old ({old_rev})", old.fit_dscale_info), ("new", new.fit_dscale_info)]
    wall = {label: [] for label, _ in versions}
    results = {}
    for _ in range(repeats):                  # interleaved
        for label, fit in versions:
            t0 = time.perf_counter()
            results[label] = _run(design, fit)
            wall[label].append(time.perf_counter() - t0)
    shares = {}
    for label, fit in versions:
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        _run(design, fit)
        prof.disable()
        shares[label] = _shares(pstats.Stats(prof), time.perf_counter() - t0)
    labels = [label for label, _ in versions]
    print(f"dkiter on {name} ({design.spec['dk']}), OPENBLAS_NUM_THREADS=1, "
          f"median of {repeats} interleaved runs")
    print("| | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * len(labels))
    print("| wall clock, median (no profiler) | " + " | ".join(
        f"{np.median(wall[k]):.2f} s" for k in labels) + " |")
    print("| mu per iteration (refined peak) | " + " | ".join(
        ", ".join(f"{h.mu_peak:.4f}" for h in results[k].history) for k in labels) + " |")
    for row in shares[labels[0]]:
        cells = []
        for k in labels:
            tot = shares[k]["total (under cProfile)"]
            v = shares[k][row]
            cells.append(f"{v:.2f} s ({100 * v / tot:.0f} %)")
        print(f"| {row} | " + " | ".join(cells) + " |")
    return wall, results, shares


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", action="store_true",
                        help="profile one pendulum design's DK, old fit against new")
    parser.add_argument("--design", default="pendulum-input")
    parser.add_argument("--old", default=OLD_REV, help="git revision of the old dscale.py")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.profile:
        profile(args.design, args.old, args.repeats)
    else:
        main()
