"""mussv against SLICOT ab13md (slycot): time and upper-bound accuracy.

Run from the repository root:

    .venv/bin/python benchmarks/mu.py            # all rows (a few minutes)
    .venv/bin/python benchmarks/mu.py --quick    # the 61-frequency rows
    .venv/bin/python benchmarks/mu.py --issue17  # distillation + mixed, median of 5

Each row is the frequency response of a seeded random stable system (``n``
inputs and outputs, 8 states) on a logarithmic grid, with a block structure
that ab13md supports (square complex full blocks, 1-by-1 real blocks). For
each row the two codes run interleaved on the same matrices, three times,
and the fastest run of each is kept:

* ``ours (upper)``: the upper-bound part of ``mussv`` alone, comparable with
  ab13md, which computes only that;
* ``ours (all)``: the complete ``mussv``, which also computes and verifies
  the lower bound and its perturbation;
* ``ab13md``: slycot.ab13md at every frequency, cold start (``x`` not
  passed); ``ab warm`` passes the previous frequency's ``x``. Both run in a
  subprocess under a time limit and are timed inside it: with the warm start
  SLICOT loops forever at some frequencies ("hangs" in the table).

Accuracy is ``(ours - ab13md) / ab13md`` of the upper bounds: negative means
our bound is lower (better; both are valid bounds). ``gap`` is
``(upper - lower) / upper`` of mussv.

slycot is used here and in the tests only; the library never imports it.
"""

import os
import sys

# small dense problems: one BLAS thread, or the timings wander (DESIGN.md)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir))
from fourdof_edu import mu  # noqa: E402


def random_response(n, nfreq, seed, states=8):
    """Frequency response (nfreq, n, n) of a seeded random stable system."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((states, states))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(states)
    B = rng.standard_normal((states, n))
    C = rng.standard_normal((n, states))
    D = 0.3 * rng.standard_normal((n, n))
    omega = np.logspace(-2, 2, nfreq)
    s = 1j * omega
    G = C @ np.linalg.solve(s[:, None, None] * np.eye(states) - A, B) + D
    return G, omega


def ab13md_blocks(blk):
    nblock = np.array([abs(r) for r, c in blk])
    itype = np.array([1 if r < 0 else 2 for r, c in blk])
    return nblock, itype


_AB13MD_SCRIPT = """
import sys, time, numpy as np, slycot
G = np.load(sys.argv[1])
nblock, itype = np.load(sys.argv[2]), np.load(sys.argv[3])
warm = sys.argv[4] == "warm"
out = np.empty(G.shape[0])
x = None
t0 = time.perf_counter()
for k, M in enumerate(G):
    if warm and x is not None:
        out[k], _, _, x = slycot.ab13md(M, nblock, itype, x)
    else:
        out[k], _, _, x = slycot.ab13md(M, nblock, itype)
elapsed = time.perf_counter() - t0
np.save(sys.argv[5], np.append(out, elapsed))
"""


def run_ab13md(G, blk, warm, timeout=120):
    """ab13md over the stack in a subprocess (SLICOT can loop forever: with
    the warm start ``x`` it does on some of these grids), timed inside it.
    Returns ``(seconds, bounds)`` or ``(None, None)`` if it did not return."""
    nblock, itype = ab13md_blocks(blk)
    with tempfile.TemporaryDirectory() as tmp:
        paths = [os.path.join(tmp, f) for f in ("G.npy", "nb.npy", "it.npy", "out.npy")]
        np.save(paths[0], G)
        np.save(paths[1], nblock)
        np.save(paths[2], itype)
        try:
            subprocess.run([sys.executable, "-c", _AB13MD_SCRIPT, *paths[:3],
                            "warm" if warm else "cold", paths[3]],
                           check=True, timeout=timeout, capture_output=True)
        except subprocess.TimeoutExpired:
            return None, None
        res = np.load(paths[3])
    return res[-1], res[:-1]


def run_upper(G, blk):
    st = mu._Structure(blk)
    return mu._upper_bounds(G, st).upper


def timed(fun, *args):
    t0 = time.perf_counter()
    out = fun(*args)
    return time.perf_counter() - t0, out


ROWS = [
    # (n, blk, frequencies)
    (4, [[1, 1], [1, 1], [2, 2]], 61),
    (10, [[1, 1], [1, 1], [2, 2], [6, 6]], 61),
    (10, [[1, 1], [1, 1], [8, 8]], 61),
    (4, [[-1, 0], [-1, 0], [2, 2]], 61),
    (4, [[1, 1], [1, 1], [2, 2]], 500),
    (10, [[1, 1], [1, 1], [2, 2], [6, 6]], 500),
    (20, [[2, 2], [3, 3], [5, 5], [10, 10]], 61),
    (20, [[2, 2], [3, 3], [5, 5], [10, 10]], 200),
    (8, [[-1, 0], [-1, 0], [1, 1], [1, 1], [4, 4]], 61),
]


def distillation_response(omega=None):
    """The 4x4 robust-performance closed loop of Skogestad and
    Postlethwaite's distillation column (section 8.12.4, the plant of
    benchmarks/dk.py) with the inverse-based controller K = (0.7/s) G^-1
    (dkpy's docstring example; its mu peak is about 5.77), on 61
    frequencies in [1e-3, 1e3] rad/s."""
    import control
    from dk import distillation                      # benchmarks/dk.py
    from fourdof_edu.lti import daug, nd2sys
    omega = np.logspace(-3, 3, 61) if omega is None else omega
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    k = nd2sys([75 * 0.7, 0.7], [1, 0])              # 0.7 (75 s + 1) / s
    K = daug(k, k) * control.ss([], [], [], np.linalg.inv(G0))
    N = distillation().lft(K)
    return np.moveaxis(N(1j * omega), -1, 0), omega


def issue17(repeats=5):
    """Issue 17's comparison: the complete mussv (both bounds, checked
    perturbation) and its upper bound alone against ab13md (cold start,
    called in this process), interleaved, median of ``repeats``, on the
    distillation column's robust-performance problem and on the 4x4 mixed
    row whose upper bound RESULTS.md reported at 1.4x ab13md."""
    import slycot
    sys.path.insert(0, os.path.dirname(__file__))
    cases = [("distillation RP, inverse-based K", distillation_response()[0],
              [[1, 1], [1, 1], [2, 2]]),
             ("mixed 4x4 (ROWS[3], seed 3)", random_response(4, 61, 3)[0],
              [[-1, 0], [-1, 0], [2, 2]]),
             ("complex 4x4 (ROWS[0], seed 0)", random_response(4, 61, 0)[0],
              [[1, 1], [1, 1], [2, 2]])]
    print(f"{'case':<34} | {'mussv':>8} {'upper':>8} {'ab13md':>8} | "
          f"{'mussv/ab':>8} {'upper/ab':>8} | {'peak ours':>10} {'rel. diff max':>13} "
          f"{'gap max':>8}")
    for name, G, blk in cases:
        nblock, itype = ab13md_blocks(blk)
        t = {"all": [], "up": [], "ab": []}
        for _ in range(repeats):
            dt, res = timed(mu.mussv, G, blk)
            t["all"].append(dt)
            dt, ub = timed(run_upper, G, blk)
            t["up"].append(dt)
            dt, ab = timed(lambda: np.array([slycot.ab13md(M, nblock, itype)[0] for M in G]))
            t["ab"].append(dt)
        m = {k: float(np.median(v)) for k, v in t.items()}
        rel = (res.upper - ab) / ab
        gap = (res.upper - res.lower) / res.upper
        print(f"{name:<34} | {m['all']*1e3:6.1f}ms {m['up']*1e3:6.1f}ms {m['ab']*1e3:6.1f}ms | "
              f"{m['all']/m['ab']:8.2f} {m['up']/m['ab']:8.2f} | {res.upper.max():10.6f} "
              f"{rel.max():13.1e} {gap.max():8.1e}")
        assert np.allclose(ub, res.upper, rtol=1e-12, atol=0)


def main(quick=False):
    rows = [r for r in ROWS if r[2] == 61] if quick else ROWS
    header = (f"{'n':>3} {'blk':<34} {'N':>4} | {'ours upper':>10} "
              f"{'ours all':>9} {'ab13md':>8} {'ab warm':>8} | "
              f"{'up/ab time':>10} | {'rel. diff max':>13} {'median':>9} "
              f"{'#worse':>6} | {'gap max':>8} {'median':>8}")
    print(header)
    print("-" * len(header))
    for seed, (n, blk, nfreq) in enumerate(rows):
        G, omega = random_response(n, nfreq, seed)
        best = {"up": np.inf, "all": np.inf, "ab": np.inf, "abw": np.inf}
        hang = False
        for _ in range(3):
            t, ub = timed(run_upper, G, blk)
            best["up"] = min(best["up"], t)
            t, res = timed(mu.mussv, G, blk)
            best["all"] = min(best["all"], t)
            t, ab = run_ab13md(G, blk, False)
            best["ab"] = min(best["ab"], t)
            if not hang:
                t, abw = run_ab13md(G, blk, True)
                if t is None:
                    hang = True          # once is enough to know
                else:
                    best["abw"] = min(best["abw"], t)
        rel = (res.upper - ab) / ab
        worse = int(np.sum(rel > 1e-6))
        gap = (res.upper - res.lower) / res.upper
        warm = " hangs" if hang else f"{best['abw']*1e3:6.0f}ms"
        print(f"{n:>3} {str(blk):<34} {nfreq:>4} | {best['up']*1e3:8.0f}ms "
              f"{best['all']*1e3:7.0f}ms {best['ab']*1e3:6.0f}ms "
              f"{warm:>8} | {best['up']/best['ab']:10.2f} | "
              f"{rel.max():13.1e} {np.median(rel):9.1e} {worse:>6} | "
              f"{gap.max():8.1e} {np.median(gap):8.1e}")
        # the upper bound of the upper-only run is the one of mussv
        assert np.allclose(ub, res.upper, rtol=1e-12, atol=0)


if __name__ == "__main__":
    if "--issue17" in sys.argv:
        issue17()
    else:
        main(quick="--quick" in sys.argv)
