"""Speed and accuracy of fourdof_edu.reduce.balred against SLICOT ab09ad.

Compared, on the same seeded random stable systems (2 outputs, 3 inputs,
the shape of the pendulum DK controllers) of order n = 10, 30, 60, in one
process, with the calls interleaved (reference, ours, reference, ours, ...)
so that a change in the machine's load hits both alike:

* SLICOT ``ab09ad`` through ``control.balred(G, r)`` (``job='B'``,
  ``equil='N'``, square-root balanced truncation; the reference);
* ``fourdof_edu.reduce.balred(G, r)`` (square root, Hammarling factors).

Each system is reduced to ``r = n // 3`` states. Times are medians over
repeats. Accuracy:

* "HSV rel." is the largest ``|sigma_ours - sigma_ab09ad| / sigma_ab09ad``
  over the Hankel singular values above ``1e-10 sigma_1`` (from
  ``slycot.ab09ad`` directly, which returns them), and "HSV abs." the
  largest difference over all of them divided by ``sigma_1``; the same
  relative difference against SLICOT with its own equilibration
  (``equil='S'``) is given too (control.balred does not equilibrate, which
  matters for the badly scaled DK controller);
* "response" is the largest ``|G_r,ours(jw) - G_r,ab09ad(jw)|`` entry on a
  dense grid (2000 points, 1e-3 to 1e4 rad/s) divided by the largest entry
  of ``G(jw)``: both are balanced truncations of one system, so they
  differ by rounding only.

Optionally (``--dk``) the 22-state DK controller of the pendulum design
(``designs.build('pendulum-input')``, one unstable pole) is added, which
``control.balred`` sends to ``ab09md`` (stable part reduced, unstable part
kept, as ours); it is reduced to 12 states.

Run from the repository root:

    .venv/bin/python benchmarks/reduce.py

(``--quick`` for a smoke run, ``--help`` for the options). The script sets
OPENBLAS_NUM_THREADS=1 before numpy is imported: on a small shared machine
multithreaded BLAS makes timings of small dense problems wander.
"""

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import control  # noqa: E402
import slycot  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from fourdof_edu.reduce import balred, hankel_singular_values  # noqa: E402

OUTPUTS, INPUTS = 2, 3


def random_stable(rng, n, p, m):
    """Stable system: random modes over three decades (damping 1e-2..1)
    mixed by an orthogonal plus mildly non-normal similarity."""
    A = np.zeros((n, n))
    i = 0
    while i < n:
        w0 = 10 ** rng.uniform(-1, 2)
        if i + 1 < n and rng.random() < 0.5:
            z = 10 ** rng.uniform(-2, 0)
            re, im = -z * w0, w0 * np.sqrt(1 - z * z)
            A[i:i + 2, i:i + 2] = [[re, im], [-im, re]]
            i += 2
        else:
            A[i, i] = -w0
            i += 1
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ (np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n))
    A = np.linalg.solve(T, A @ T)
    return control.ss(A, rng.standard_normal((n, m)),
                      rng.standard_normal((p, n)), rng.standard_normal((p, m)))


def response(G, w):
    n = G.nstates
    M = 1j * w[:, None, None] * np.eye(n) - G.A
    return G.C @ np.linalg.solve(M, G.B) + G.D


def reference_hsv(G, equil="N"):
    """Hankel singular values of the stable part, from SLICOT."""
    n, m, p = G.nstates, G.ninputs, G.noutputs
    if np.all(np.linalg.eigvals(G.A).real < 0):
        return slycot.ab09ad("C", "B", equil, n, m, p, G.A, G.B, G.C,
                             nr=n, tol=0.0)[-1]
    out = slycot.ab09md("C", "B", equil, n, m, p, G.A, G.B, G.C, alpha=0.0,
                        nr=n, tol=0.0)
    return out[5][:out[4]]


def timed(func):
    t = time.perf_counter()
    out = func()
    return time.perf_counter() - t, out


def compare(systems, r, repeats):
    """Times and agreement of control.balred and ours on a list of systems."""
    w = np.logspace(-3, 4, 2000)
    t_ref = np.zeros((len(systems), repeats))
    t_ours = np.zeros((len(systems), repeats))
    hsv_rel, hsv_abs, hsv_rel_s, resp = [], [], [], []
    for k, G in enumerate(systems):
        for j in range(repeats):
            t_ref[k, j], Gr_ref = timed(lambda: control.balred(G, r))
            t_ours[k, j], res = timed(lambda: balred(G, r))
        ref = reference_hsv(G)
        ours = hankel_singular_values(G)
        big = ref > 1e-10 * ref[0]
        hsv_rel.append(np.max(np.abs(ours - ref)[big] / ref[big]))
        hsv_abs.append(np.max(np.abs(ours - ref)) / ref[0])
        ref_s = reference_hsv(G, "S")
        big = ref_s > 1e-10 * ref_s[0]
        hsv_rel_s.append(np.max(np.abs(ours - ref_s)[big] / ref_s[big]))
        scale = np.abs(response(G, w)).max()
        resp.append(np.abs(response(res, w)
                           - response(Gr_ref, w)).max() / scale)
    med_ref, med_ours = np.median(t_ref, axis=1), np.median(t_ours, axis=1)
    return dict(
        t_ref=np.median(med_ref), t_ours=np.median(med_ours),
        ratio=np.median(med_ours / med_ref),
        ratio_min=np.min(med_ours / med_ref),
        ratio_max=np.max(med_ours / med_ref),
        hsv_rel=max(hsv_rel), hsv_abs=max(hsv_abs), hsv_rel_s=max(hsv_rel_s),
        resp=max(resp),
        spread=np.median(np.std(t_ours, axis=1) / med_ours))


def run(sizes, n_systems, repeats, seed, dk):
    rng = np.random.default_rng(seed)
    rows = []
    for n in sizes:
        systems = [random_stable(rng, n, OUTPUTS, INPUTS)
                   for _ in range(n_systems)]
        row = compare(systems, n // 3, repeats)
        row.update(name=f"random, n = {n}", r=n // 3, count=n_systems)
        rows.append(row)
        print(f"n = {n} done", file=sys.stderr, flush=True)
    if dk:
        from fourdof_edu import designs
        K = designs.build("pendulum-input").synthesize("dk").K_raw
        row = compare([K], 12, repeats)
        row.update(name=f"DK controller, n = {K.nstates}", r=12, count=1)
        rows.append(row)
        print("DK controller done", file=sys.stderr, flush=True)
    return rows


def table(rows):
    head = ("| systems | r | count | control.balred (ab09ad) ms | ours ms | "
            "ours/ab09ad (median; min, max) | HSV rel. | HSV abs. / sigma_1 | "
            "HSV rel. (equil='S') | response |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for x in rows:
        lines.append(
            f"| {x['name']} | {x['r']} | {x['count']} | "
            f"{1e3 * x['t_ref']:.3g} | {1e3 * x['t_ours']:.3g} | "
            f"{x['ratio']:.2f}; {x['ratio_min']:.2f}, {x['ratio_max']:.2f} | "
            f"{x['hsv_rel']:.1e} | {x['hsv_abs']:.1e} | "
            f"{x['hsv_rel_s']:.1e} | {x['resp']:.1e} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 60])
    parser.add_argument("--systems", type=int, default=6)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--seed", type=int, default=2025)
    parser.add_argument("--dk", action="store_true",
                        help="add the 22-state DK controller of the pendulum")
    parser.add_argument("--quick", action="store_true",
                        help="2 systems, 2 repeats (a smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.systems, args.repeats = 2, 2
    warnings.simplefilter("ignore")     # SLICOT's "order set to nmin" notes
    start = time.time()
    rows = run(args.sizes, args.systems, args.repeats, args.seed, args.dk)
    print(f"date: {datetime.date.today().isoformat()}; machine: "
          f"{platform.machine()}, {os.cpu_count()} cores, "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}, "
          f"control {control.__version__}, slycot {slycot.__version__}; "
          f"OPENBLAS_NUM_THREADS=1; {args.repeats} repeats per system, "
          f"seed {args.seed}; wall time {time.time() - start:.0f} s")
    print()
    print(table(rows))
    print()
    print("median relative spread of our repeated timings: " + ", ".join(
        f"{x['name']}: {100 * x['spread']:.0f}%" for x in rows))


if __name__ == "__main__":
    main()
