"""Reliability of hinfnorm, hinfsyn, mussv and dkiter on seeded random cases,
side by side with python-control + SLICOT, each result judged independently.

Command (from the repository root)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/reliability.py --cases 1000

One case::

    .venv/bin/python benchmarks/reliability.py --solver hinfsyn --seed 123 --verbose

Every call of a solver (ours or SLICOT's) runs in ONE persistent child
process with a time limit; a child that does not answer in time is killed
and counted as a hang, a child that dies is a crash, and a new child takes
the next call. (SLICOT's sb10ad can hang; the machine is shared, so one
child at a time.) The same child then runs the independent checks of that
result (with their own, longer, time limit); a check that hangs or fails
is a failure of the *reference*, reported separately, not of the tool.

Tools per solver (``ours`` / ``ref``):

* hinfnorm: ``fourdof_edu.hinfnorm`` / ``control.linfnorm`` (SLICOT ab13dd).
  Checks: the value attained at the returned frequency (1e-6 relative), not
  below a dense grid (1e-8), no crossing of a Hamiltonian level test at
  ``value * (1 + 1e-6)`` confirmed by evaluation. Unstable systems: ours
  must return inf (its documented contract); ab13dd returns the
  L-infinity norm, which is checked the same way as a stable norm.
* hinfsyn: ``fourdof_edu.hinfsyn`` / ``control.hinfsyn`` (SLICOT sb10ad).
  Checks: the closed loop rebuilt independently (python-control's lft) is
  stable, its norm (evaluated on a dense grid plus ab13dd's peak
  frequency) is at most ``gamma * (1 + max(1e-6, rounding))``, gamma is
  at most ``GAMMA_MARGIN`` above the best independently known optimum (the smaller of an independent Riccati bisection with
  scipy's ``solve_continuous_are`` and relative PSD tests, and the norm
  achieved by SLICOT's controller if that is stable), gamma is not below
  the frequency-wise Parrott bound (Riccati-free), and ours' ``gamma_lower``
  claims no infeasibility that a stable controller or the Riccati
  bisection refutes.
* mussv: ``fourdof_edu.mussv`` / ``slycot.ab13md`` (upper bound only; square
  full complex blocks and 1x1 real blocks; non-square full blocks padded
  with zeros, which leaves mu unchanged; no repeated scalars: "n/a").
  Checks: lower <= upper; the returned perturbation has the block structure,
  ``sigma_max(delta) = 1/lower`` and makes ``I - M delta`` singular; the
  D-scales have the structure and reproduce the upper bound (complex
  structures); upper not below any valid lower bound (ours' verified one,
  an independent sampled one); one full block: upper = sigma_max; one
  repeated complex scalar: upper >= spectral radius; ours' upper at most
  ``MU_FACTOR`` times ab13md's.
* dkiter: ``fourdof_edu.dkiter`` / baseline: python-control has no DK
  iteration; the baseline is what a python-control user gets from the first
  step of one: ``control.hinfsyn`` on the unscaled plant, its closed loop's
  mu by ab13md on the same grid. Structures where mu equals its upper bound
  (at most three full complex blocks), so a dense grid of ab13md on the
  returned closed loop (rebuilt independently), refined by golden section
  around its maxima, gives mu's peak. Checks: closed loop stable, reported
  peak >= the dense peak * (1 - 1e-3) - 1e-9 * the plant's peak gain, ours'
  closed loop equals the rebuilt one.

Any exception on these valid inputs counts as a crash (every case is
generated to satisfy the solver's documented assumptions, with margins),
with its type and message in the per-case output.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
import traceback
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np                                  # noqa: E402
import scipy.linalg                                 # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

SOLVERS = ("hinfnorm", "hinfsyn", "mussv", "dkiter")
SOLVER_ID = {s: i + 1 for i, s in enumerate(SOLVERS)}
CALL_TIMEOUT = {"hinfnorm": 20.0, "hinfsyn": 30.0, "mussv": 60.0, "dkiter": 90.0}
CHECK_TIMEOUT = 120.0

GAMMA_MARGIN = 0.05     # hinfsyn: gamma at most 5 % above the best known optimum
NORM_TOL = 1e-6         # hinfsyn: achieved norm <= gamma * (1 + NORM_TOL)
MU_FACTOR = 1.01        # mussv: ours' upper at most 1 % above ab13md's
MU_VALID_TOL = 1e-7     # an upper bound below a valid lower bound by more: wrong
MU_ROUND = 1e-8         # lower <= upper, exact values: 10x the rounding the library documents
                        # for its bounds (D-scales conditioned up to 1e7: about 1e-9)
DK_TOL = 1e-3           # dkiter: reported peak >= dense peak * (1 - DK_TOL)


# ---------------------------------------------------------------------------
# Small independent helpers (numpy/scipy only)
# ---------------------------------------------------------------------------

def rng_for(solver, seed):
    return np.random.default_rng([SOLVER_ID[solver], int(seed)])


def freq_resp(A, B, C, D, w):
    """G(jw) for every w (inf gives D), shape (N, p, m)."""
    w = np.atleast_1d(np.asarray(w, float))
    n = A.shape[0]
    out = np.empty((w.size, C.shape[0], B.shape[1]), complex)
    fin = np.isfinite(w)
    out[~fin] = D
    idx = np.nonzero(fin)[0]
    if n == 0:
        out[idx] = D
        return out
    I = np.eye(n)
    for s in range(0, idx.size, 512):
        k = idx[s:s + 512]
        X = np.linalg.solve(1j * w[k, None, None] * I - A, np.broadcast_to(B, (k.size,) + B.shape))
        out[k] = C @ X + D
    return out


def sigma_max(G):
    return np.linalg.svd(G, compute_uv=False)[..., 0] if G.size else np.zeros(G.shape[:-2])


def dense_grid(A, extra=()):
    """Log grid over the poles' range plus the neighbourhood of each pole."""
    ev = np.linalg.eigvals(A) if A.size else np.array([1.0])
    mag = np.abs(ev)
    mag = mag[mag > 0] if np.any(mag > 0) else np.array([1.0])
    lo, hi = max(mag.min() / 100, 1e-8), mag.max() * 100
    pts = [np.logspace(np.log10(lo), np.log10(hi), 3000), [0.0], list(extra)]
    for lam in ev:
        wn = abs(lam)
        if wn == 0:
            continue
        zeta = min(max(abs(lam.real) / wn, 1e-9), 1.0)
        pts.append(abs(lam.imag) + wn * zeta * np.linspace(-4, 4, 41))
        pts.append([wn, abs(lam.imag)])
    w = np.concatenate([np.ravel(p) for p in pts])
    return np.unique(w[w >= 0])


def ham_candidates(A, B, C, D, gamma):
    """Frequencies where sigma_max(G(jw)) = gamma may hold (Hamiltonian
    eigenvalues near the imaginary axis), or None if gamma <= sigma_max(D)."""
    m, p = B.shape[1], C.shape[0]
    R = D.T @ D - gamma ** 2 * np.eye(m)
    S = D @ D.T - gamma ** 2 * np.eye(p)
    try:
        Ri = np.linalg.inv(R)
        Si = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return None
    H = np.block([[A - B @ Ri @ D.T @ C, -gamma * B @ Ri @ B.T],
                  [gamma * C.T @ Si @ C, -A.T + C.T @ D @ Ri @ B.T]])
    ev = np.linalg.eigvals(H)
    scale = np.linalg.norm(H, 1)
    near = np.abs(ev.real) <= 1e-6 * np.abs(ev) + 1e-10 * scale
    return np.unique(np.abs(ev[near].imag))


def is_stable(A):
    return A.size == 0 or bool(np.max(np.linalg.eigvals(A).real) < 0)


def lft_closed_loop(P, K, nmeas, ncon):
    """Closed loop by python-control's own LFT (not fourdof_edu's)."""
    import control
    Kss = control.ss(np.atleast_2d(K.A), K.B, K.C, K.D) if K.nstates else control.ss([], [], [], K.D)
    return control.ss(P.A, P.B, P.C, P.D).lft(Kss, nu=ncon, ny=nmeas)


def abcd(sys):
    n = sys.nstates
    A = np.asarray(sys.A, float).reshape(n, n)
    B = np.asarray(sys.B, float).reshape(n, sys.ninputs)
    C = np.asarray(sys.C, float).reshape(sys.noutputs, n)
    D = np.asarray(sys.D, float).reshape(sys.noutputs, sys.ninputs)
    return A, B, C, D


def exc_text(e):
    return f"{type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}"


# ---------------------------------------------------------------------------
# Case generators (seeded; sizes small enough for 1000 cases)
# ---------------------------------------------------------------------------

def random_a(rng, n, kind):
    """A with a chosen character: 'stable', 'light' (lightly damped modes),
    'unstable' (rightmost eigenvalue with real part in [0.05, 0.5])."""
    if kind in ("light", "very_light"):
        blocks, k = [], 0
        zlo, zhi = (-3, -1) if kind == "light" else (-7, -4)
        while k < n:
            if n - k >= 2 and rng.random() < 0.8:
                wn = 10 ** rng.uniform(-1, 2)
                zeta = 10 ** rng.uniform(zlo, zhi)
                blocks.append(np.array([[-zeta * wn, wn * np.sqrt(1 - zeta ** 2)],
                                        [-wn * np.sqrt(1 - zeta ** 2), -zeta * wn]]))
                k += 2
            else:
                blocks.append(np.array([[-10 ** rng.uniform(-1, 1)]]))
                k += 1
        Am = scipy.linalg.block_diag(*blocks)
        T = rng.standard_normal((n, n)) + 2 * np.eye(n)
        return T @ Am @ np.linalg.inv(T)
    A = rng.standard_normal((n, n)) * 10 ** rng.uniform(-0.5, 0.5)
    top = np.max(np.linalg.eigvals(A).real)
    target = rng.uniform(0.05, 0.5) if kind == "unstable" else -rng.uniform(0.05, 1.0)
    return A - (top - target) * np.eye(n)


HINFNORM_KINDS = ("stable", "light", "light_d", "unstable", "nonsquare", "very_light", "scaled")


def case_hinfnorm(seed):
    """A random system, states 1-8; kinds cycle: stable, lightly damped
    (damping 1e-3 to 1e-1), the same with D != 0, mildly unstable,
    non-square with D, very lightly damped (1e-7 to 1e-4), badly scaled
    (states scaled over 1e+-3, B and C over 1e+-2)."""
    import control
    rng = rng_for("hinfnorm", seed)
    kind = HINFNORM_KINDS[seed % len(HINFNORM_KINDS)]
    n = int(rng.integers(1, 9))
    p, m = int(rng.integers(1, 4)), int(rng.integers(1, 4))
    if kind == "nonsquare":
        while p == m:
            m = int(rng.integers(1, 5))
    akind = {"stable": "stable", "unstable": "unstable", "very_light": "very_light"}.get(kind, "light")
    A = random_a(rng, n, akind)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) if kind in ("light_d", "nonsquare") or rng.random() < 0.3 \
        else np.zeros((p, m))
    if kind == "scaled":
        T = 10 ** rng.uniform(-3, 3, n)
        A = A * T[:, None] / T[None, :]
        B = B * T[:, None] * 10 ** rng.uniform(-2, 2)
        C = C / T[None, :] * 10 ** rng.uniform(-2, 2)
    return dict(sys=control.ss(A, B, C, D), kind=kind, n=n, p=p, m=m)


def _rank_margin(M):
    s = np.linalg.svd(M, compute_uv=False)
    return s[-1] / max(s[0], 1e-300)


def plant_ok(A, B1, B2, C1, C2, D12, D21):
    """A1 to A4 with margins: stabilizable/detectable by PBH at the closed
    right half plane eigenvalues, D12/D21 full rank, and the Rosenbrock
    matrices of (A, B2, C1, D12) and (A, B1, C2, D21) of full rank on a
    frequency grid and (square case) no invariant zero near the axis."""
    n = A.shape[0]
    if _rank_margin(D12) < 0.05 or _rank_margin(D21.T) < 0.05:
        return False
    ev = np.linalg.eigvals(A)
    for lam in ev[ev.real > -1e-3]:
        if _rank_margin(np.hstack([A - lam * np.eye(n), B2]).T) < 1e-4:
            return False
        if _rank_margin(np.vstack([A - lam * np.eye(n), C2])) < 1e-4:
            return False
    w = np.concatenate([[0.0], np.logspace(-3, 3, 200), np.abs(ev.imag)])
    # [A - jwI, B1; C2, D21] of full row rank: its transpose of full column rank
    for (Ax, Bx, Cx, Dx) in ((A, B2, C1, D12), (A.T, C2.T, B1.T, D21.T)):
        R = np.broadcast_to(np.block([[Ax, Bx], [Cx, Dx]]).astype(complex), (w.size, n + Cx.shape[0], n + Bx.shape[1])).copy()
        R[:, :n, :n] -= 1j * w[:, None, None] * np.eye(n)
        sv = np.linalg.svd(R, compute_uv=False)
        if np.min(sv[:, -1] / np.maximum(sv[:, 0], 1e-300)) < 1e-5:
            return False
        if Dx.shape[0] == Dx.shape[1]:
            E = scipy.linalg.block_diag(np.eye(n), np.zeros_like(Dx))
            z = scipy.linalg.eigvals(np.block([[Ax, Bx], [Cx, Dx]]), E)
            z = z[np.isfinite(z)]
            if z.size and np.min(np.abs(z.real) / np.maximum(np.abs(z), 1e-3)) < 1e-4:
                return False
    return True


def random_plant(rng, n, m1, m2, p1, p2, akind, d11, d22):
    import control
    for _ in range(50):
        A = random_a(rng, n, akind)
        B1 = rng.standard_normal((n, m1))
        B2 = rng.standard_normal((n, m2))
        C1 = rng.standard_normal((p1, n))
        C2 = rng.standard_normal((p2, n))
        D11 = 0.5 * rng.standard_normal((p1, m1)) if d11 else np.zeros((p1, m1))
        D12 = rng.standard_normal((p1, m2))
        D21 = rng.standard_normal((p2, m1))
        D22 = 0.5 * rng.standard_normal((p2, m2)) if d22 else np.zeros((p2, m2))
        if plant_ok(A, B1, B2, C1, C2, D12, D21):
            B = np.hstack([B1, B2])
            C = np.vstack([C1, C2])
            D = np.block([[D11, D12], [D21, D22]])
            return control.ss(A, B, C, D)
    raise RuntimeError("generator: no plant satisfying A1-A4 in 50 draws")


def _plant_ok_ss(P, nmeas, ncon):
    d = parts(P, nmeas, ncon)
    return plant_ok(d["A"], d["B1"], d["B2"], d["C1"], d["C2"], d["D12"], d["D21"])


def mixsyn_plant(rng):
    """A mixed-sensitivity plant by control.augw (Skogestad-Postlethwaite
    style): G a random SISO plant of order 1-3 (stable or with one unstable
    pole), W1 = (s/M + wb)/(s + wb A), W2 a constant or a first-order
    high-pass, W3 (S/KS/T) in a third of the cases. w enters as the
    reference/noise (D21 = 1): the filter Riccati solution can be 0."""
    import control
    for _ in range(50):
        k = int(rng.integers(1, 4))
        poles = -10 ** rng.uniform(-1, 1, k)
        if rng.random() < 0.3:
            poles[0] = 10 ** rng.uniform(-1, 0)
        num = [10 ** rng.uniform(0, 2)]
        if k > 1 and rng.random() < 0.5:
            num = np.polymul(num, [1 / 10 ** rng.uniform(0, 1.5), 1])
        G = control.tf(num, np.poly(poles))
        Ms, wb, Ae = 10 ** rng.uniform(0.1, 0.5), 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(-5, -2)
        W1 = control.tf([1 / Ms, wb], [1, wb * Ae])
        W2 = control.tf([10 ** rng.uniform(-2, 0)], [1]) if rng.random() < 0.6 else \
            control.tf([1, 10 ** rng.uniform(-1, 1)], [1, 10 ** rng.uniform(1.5, 3)]) * 10 ** rng.uniform(-1, 1)
        W3 = control.tf([1, wb], [1e-2 * 10 ** rng.uniform(-1, 1), wb * 10]) if rng.random() < 1 / 3 else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            P = control.augw(G, W1, W2, W3)
        P = control.ss(P.A, P.B, P.C, P.D)
        if _plant_ok_ss(P, 1, 1):
            return P, "S/KS/T" if W3 is not None else "S/KS"
    raise RuntimeError("generator: no mixed-sensitivity plant satisfying A1-A4 in 50 draws")


HINFSYN_FAMILIES = ("random", "random", "random", "scaled", "noise_only", "mixsyn")


def case_hinfsyn(seed):
    """Families cycle with seed % 6: random plants (three of six; states 1-8,
    1-2 controls and measurements, w and z 0-2 channels more; A stable,
    lightly damped or mildly unstable; D11 and D22 zero or not), the same
    badly scaled (A times 10^(0..2.5), states scaled over 1e+-2), "noise
    only" (B1 = 0 with A stable: w enters only through D11 and D21, the
    filter Riccati solution is 0), mixed sensitivity by control.augw. All
    satisfy A1-A4 with margins."""
    import control
    rng = rng_for("hinfsyn", seed)
    fam = HINFSYN_FAMILIES[seed % len(HINFSYN_FAMILIES)]
    if fam == "mixsyn":
        P, what = mixsyn_plant(rng)
        return dict(P=P, nmeas=1, ncon=1, kind=f"mixsyn,{what}", n=P.nstates)
    n = int(rng.integers(1, 9))
    m2, p2 = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    m1, p1 = p2 + int(rng.integers(0, 3)), m2 + int(rng.integers(0, 3))
    akind = ("stable", "light", "unstable")[(seed // 6) % 3]
    d11, d22 = (seed // 18) % 4 in (1, 3), (seed // 18) % 4 in (2, 3)
    if fam == "noise_only":
        # B1 = 0 with D11 = 0 would be trivial (K = 0 gives Tzw = 0)
        akind = "stable" if akind == "unstable" else akind
        d11 = True
    for _ in range(50):
        P = random_plant(rng, n, m1, m2, p1, p2, akind, d11, d22)
        A, B, C, D = abcd(P)
        if fam == "noise_only":
            B[:, :m1] = 0.0
        elif fam == "scaled":
            T = 10 ** rng.uniform(-2, 2, n)
            f = 10 ** rng.uniform(0, 2.5)
            A, B, C = f * A * T[:, None] / T[None, :], B * T[:, None] * f, C / T[None, :]
        P = control.ss(A, B, C, D)
        # a similarity and a time scaling keep A1-A4 (checked before them);
        # B1 = 0 can break A4 only where A has imaginary-axis eigenvalues
        if fam != "noise_only" or _plant_ok_ss(P, p2, m2):
            break
    else:
        raise RuntimeError("generator: no plant satisfying A1-A4 in 50 draws")
    return dict(P=P, nmeas=p2, ncon=m2, n=n,
                kind=f"{fam},{akind},d11={int(d11)},d22={int(d22)}")


MU_CATEGORIES = ("complex", "repeated", "real", "mixed")


def random_structure(rng, cat):
    """A block structure (mu-Tools rows) of the category, total size <= 7."""
    while True:
        blk = []
        if cat == "complex":
            for _ in range(int(rng.integers(1, 5))):
                k = int(rng.integers(1, 4))
                if rng.random() < 0.25:
                    blk.append([k, int(rng.integers(1, 4))])
                else:
                    blk.append([k, k])
        elif cat == "repeated":
            blk.append([int(rng.integers(2, 4)), 0])
            for _ in range(int(rng.integers(0, 3))):
                blk.append([int(rng.integers(1, 3)), 0] if rng.random() < 0.4
                           else [int(rng.integers(1, 3))] * 2)
        elif cat == "real":
            for _ in range(int(rng.integers(1, 4))):
                blk.append([-int(rng.integers(1, 3)) if rng.random() < 0.3 else -1, 0])
        else:
            blk.append([-1, 0] if rng.random() < 0.7 else [-2, 0])
            for _ in range(int(rng.integers(1, 3))):
                r = rng.random()
                blk.append([1, 1] if r < 0.4 else [2, 2] if r < 0.6 else
                           [2, 0] if r < 0.75 else [1, 0] if r < 0.85 else [-1, 0])
        rng.shuffle(blk)
        rows = sum(abs(b[0]) if b[1] == 0 else b[1] for b in blk)
        cols = sum(abs(b[0]) for b in blk)
        if max(rows, cols) <= 7:
            return [list(map(int, b)) for b in blk]


THESIS_STRUCTURES = ([[1, 1], [1, 1], [2, 2]], [[1, 1], [4, 4]], [[1, 1], [2, 2]],
                     [[-1, 0], [1, 1], [2, 2]], [[-1, 0], [4, 4]], [[2, 2], [2, 2]])


def mu_dims(blk):
    """(rows of M, cols of M) = (sum c, sum r) with [k, 0] as k x k."""
    rows = sum(abs(b[0]) if b[1] == 0 else b[1] for b in blk)
    cols = sum(abs(b[0]) for b in blk)
    return rows, cols


def case_mussv(seed):
    """A random matrix (or, every 10th case, a random stable system on a
    frequency grid; every 40th on 801 points) and a structure: categories
    cycle complex, repeated, real, mixed; every 5th case a thesis structure
    (category by its blocks)."""
    import control
    rng = rng_for("mussv", seed)
    cat = MU_CATEGORIES[seed % 4]
    blk = random_structure(rng, cat)
    if seed % 5 == 4:
        blk = [list(b) for b in THESIS_STRUCTURES[int(rng.integers(len(THESIS_STRUCTURES)))]]
        cat = "mixed" if any(b[0] < 0 for b in blk) else "complex"
    rows, cols = mu_dims(blk)
    realdata = cat in ("real", "mixed") and rng.random() < 0.5
    out = dict(blk=blk, cat=cat, realdata=realdata)
    if seed % 10 == 9:
        # a random stable system on a grid; half of them badly scaled like a
        # D-scaled DK closed loop (states over 1e+-2, channels over 1e+-2, D = 0)
        n = int(rng.integers(2, 9))
        A = random_a(rng, n, "light" if rng.random() < 0.5 else "stable")
        B, C = rng.standard_normal((n, cols)), rng.standard_normal((rows, n))
        D = 0.3 * rng.standard_normal((rows, cols))
        scaled = rng.random() < 0.5
        if scaled:
            T = 10 ** rng.uniform(-2, 2, n)
            A = A * T[:, None] / T[None, :]
            B = B * T[:, None] * 10 ** rng.uniform(-2, 2, cols)[None, :]
            C = C / T[None, :] * 10 ** rng.uniform(-2, 2, rows)[:, None]
            D = np.zeros_like(D)
        sys = control.ss(A, B, C, D)
        N = 801 if seed % 40 == 39 else (281 if seed % 40 == 19 else 61)
        w = np.logspace(-3, 3, N)
        out.update(sys=sys, omega=w, M=freq_resp(*abcd(sys), w),
                   kind=f"{cat},lti{N}{',scaled' if scaled else ''}")
        return out
    shape = ("generic", "rank1", "triangular", "generic")[(seed // 10) % 4]
    M = rng.standard_normal((rows, cols))
    if not realdata:
        M = M + 1j * rng.standard_normal((rows, cols))
    if shape == "rank1":
        a, b = rng.standard_normal((rows, 1)), rng.standard_normal((cols, 1))
        if not realdata:
            a, b = a + 1j * rng.standard_normal((rows, 1)), b + 1j * rng.standard_normal((cols, 1))
        M = a @ b.conj().T
        out["rank1"] = (a[:, 0], b[:, 0])
    elif shape == "triangular":
        # block upper triangular: the optimal D-scales go to 0 / infinity
        for kind, r, c, i, j in blocks(blk):
            M[j + c:, i:i + r] = 0.0
    M *= 10 ** rng.uniform(-1, 1)
    if shape == "rank1":
        f = abs(M.flat[np.argmax(np.abs(M))]) / max(abs((np.outer(*out["rank1"])).flat[np.argmax(np.abs(M))]), 1e-300)
        out["rank1"] = (out["rank1"][0] * f, out["rank1"][1])
    out.update(M=M, kind=f"{cat},{'real' if realdata else 'complex'},{shape}")
    return out


def rank1_mu(a, b, blk):
    """mu of M = a b^H for a complex structure (no real blocks): det(I -
    M Delta) = 1 - b^H Delta a, and max |b^H Delta a| over the unit ball is
    the sum over blocks of ||b_i|| ||a_i|| (full) or |b_i^H a_i| (repeated
    scalar), the phases aligned; mu is that sum. None with real blocks."""
    tot = 0.0
    for kind, r, c, i, j in blocks(blk):
        if kind == "real":
            return None
        ai, bi = a[j:j + c], b[i:i + r]
        tot += np.linalg.norm(ai) * np.linalg.norm(bi) if kind == "full" else abs(np.vdot(bi, ai))
    return tot


DK_STRUCTURES = ([[1, 1], [1, 1]], [[1, 1], [1, 2]], [[1, 1], [2, 2]],
                 [[1, 1], [1, 1], [1, 1]], [[2, 2], [1, 1]], [[1, 1], [2, 1]])


def case_dkiter(seed):
    """A tiny DK problem: 2-4 states, a structure where mu equals its upper
    bound (at most three full complex blocks), 1-2 controls and
    measurements, 16 frequencies, 2 iterations, order-1 or -2 fits."""
    rng = rng_for("dkiter", seed)
    blk = [list(b) for b in DK_STRUCTURES[seed % len(DK_STRUCTURES)]]
    nw = sum(b[0] for b in blk)
    nz = sum(b[1] for b in blk)
    n = int(rng.integers(2, 5))
    ncon = int(rng.integers(1, min(2, nz) + 1))
    nmeas = int(rng.integers(1, min(2, nw) + 1))
    akind = ("stable", "light", "unstable")[(seed // 6) % 3]
    P = random_plant(rng, n, nw, ncon, nz, nmeas, akind, d11=rng.random() < 0.3, d22=False)
    order = int(rng.integers(1, 3))
    return dict(P=P, nmeas=nmeas, ncon=ncon, blk=blk, omega=np.logspace(-2, 2, 16),
                iterations=2, order=order, kind=f"{akind},blk={blk}", n=n)


CASES = dict(hinfnorm=case_hinfnorm, hinfsyn=case_hinfsyn, mussv=case_mussv, dkiter=case_dkiter)


# ---------------------------------------------------------------------------
# hinfnorm
# ---------------------------------------------------------------------------

def call_hinfnorm(tool, case):
    sys = case["sys"]
    if tool == "ours":
        import fourdof_edu as fd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v, w = fd.hinfnorm(sys)
    else:
        import control
        v, w = control.linfnorm(sys, tol=1e-10)
    return dict(value=float(v), freq=float(w))


def check_norm_value(A, B, C, D, v, w, eps=1e-6):
    """Reasons why v (claimed peak of sigma_max, attained at w) is wrong."""
    why = []
    if not np.isfinite(v):
        return ["value not finite for a system without imaginary-axis poles"]
    grid = dense_grid(A, [w] if np.isfinite(w) and w >= 0 else [])
    sg = sigma_max(freq_resp(A, B, C, D, grid))
    gmax = float(max(sg.max(), sigma_max(D[None])[0]))
    # G(jw) near a very lightly damped pole is evaluated to about
    # eps * cond(jwI - A) only: a difference below that is rounding
    wk = grid[int(np.argmax(sg))]
    noise = 10 * np.finfo(float).eps * np.linalg.cond(1j * wk * np.eye(A.shape[0]) - A) if A.size else 0.0
    if v < gmax * (1 - max(1e-8, noise)):
        why.append(f"value {v:.10g} below the dense grid's {gmax:.10g} (rounding of the evaluation {noise:.1e})")
    if not (w >= 0 or np.isinf(w)):
        why.append(f"peak frequency {w!r} is not a frequency")
    else:
        att = float(sigma_max(freq_resp(A, B, C, D, [abs(w)]))[0])
        if abs(att - v) > 1e-6 * max(v, 1e-300):
            why.append(f"not attained: sigma_max at w = {w:.6g} is {att:.10g}, value {v:.10g}")
    g = v * (1 + eps)
    cand = ham_candidates(A, B, C, D, g)
    if cand is None or (cand.size and
                        np.max(sigma_max(freq_resp(A, B, C, D, cand))) > v * (1 + eps / 2)):
        why.append(f"Hamiltonian at value*(1+{eps:g}) has a confirmed crossing")
    return why


def check_hinfnorm(tool, case, res):
    A, B, C, D = abcd(case["sys"])
    v, w = res["value"], res["freq"]
    if tool == "ours" and not is_stable(A):
        return [] if v == math.inf else [f"unstable system: expected inf, got {v!r}"]
    return check_norm_value(A, B, C, D, v, w)


# ---------------------------------------------------------------------------
# hinfsyn
# ---------------------------------------------------------------------------

def parts(P, nmeas, ncon):
    A, B, C, D = abcd(P)
    p1, m1 = C.shape[0] - nmeas, B.shape[1] - ncon
    return dict(A=A, B1=B[:, :m1], B2=B[:, m1:], C1=C[:p1], C2=C[p1:], D11=D[:p1, :m1],
                D12=D[:p1, m1:], D21=D[p1:, :m1], D22=D[p1:, m1:], m1=m1, p1=p1)


def _perp_norm(G11, G12, G21):
    U, s, _ = np.linalg.svd(G12)
    r = int(np.sum(s > 1e-12 * max(s[0], 1)))
    _, s2, Vh = np.linalg.svd(G21)
    r2 = int(np.sum(s2 > 1e-12 * max(s2[0], 1)))
    top, left = U[:, r:].conj().T @ G11, G11 @ Vh[r2:].conj().T
    return max(np.linalg.norm(top, 2) if top.size else 0.0,
               np.linalg.norm(left, 2) if left.size else 0.0)


def parrott_bound(P, nmeas, ncon, omega=()):
    """Riccati-free lower bound on every achievable gamma: at each frequency
    F_l = P11 + P12 Q P21, and no Q removes the part of P11 outside the
    range of P12 and the row space of P21."""
    d = parts(P, nmeas, ncon)
    best = _perp_norm(d["D11"], d["D12"], d["D21"])
    if len(omega):
        G = freq_resp(*abcd(P), omega)
        m1, p1 = d["m1"], d["p1"]
        for Gk in G:
            best = max(best, _perp_norm(Gk[:p1, :m1], Gk[:p1, m1:], Gk[p1:, :m1]))
    return best


def _care(A, B, C1, D1, gamma, m1):
    """Stabilizing solution of A'X + XA + C1'C1 - (XB + C1'D1) R^-1 (B'X + D1'C1)
    = 0, R = D1'D1 - diag(gamma^2 I_m1, 0), by scipy (QZ), checked: R's
    inertia, residual, closed-loop stability. None if there is none."""
    R = D1.T @ D1
    R[:m1, :m1] -= gamma ** 2 * np.eye(m1)
    ev = np.linalg.eigvalsh(R)
    # R's inertia decides the Parrott condition; when gamma is tiny against
    # D1, R is numerically singular and the test means nothing: infeasible.
    if np.sum(ev < 0) != m1 or np.min(np.abs(ev)) <= 1e-9 * max(np.max(np.abs(ev)), 1e-300):
        return None
    S = C1.T @ D1
    Q = C1.T @ C1
    try:
        X = scipy.linalg.solve_continuous_are(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    F = np.linalg.solve(R, B.T @ X + S.T)
    res = A.T @ X + X @ A + Q - (X @ B + S) @ F
    scale = 2 * np.linalg.norm(A.T @ X, 1) + np.linalg.norm(Q, 1) + np.linalg.norm((X @ B + S) @ F, 1)
    if np.linalg.norm(res, 1) > 1e-8 * max(scale, 1e-300):
        return None
    Acl = A - B @ F
    if np.max(np.linalg.eigvals(Acl).real) >= -1e-10 * max(1.0, np.linalg.norm(Acl, 1)):
        return None
    X = (X + X.T) / 2
    # PSD relative to the scale of the data (X ~ ||C1'C1|| / ||A||), not to
    # ||X||: an exactly-zero X computes as +-1e-17 and must pass.
    sx = max(np.linalg.norm(X, 2), np.linalg.norm(Q, 2) / max(np.linalg.norm(A, 2), 1e-12), 1e-300)
    if np.linalg.eigvalsh(X).min() < -1e-8 * sx:
        return None
    return X, sx


def riccati_feasible(d, gamma):
    """Zhou-Doyle-Glover Theorem 17.1 (general D11, D12, D21; D22 does not
    matter): X and Y stabilizing, PSD, rho(XY) < gamma^2."""
    A = d["A"]
    X = _care(A, np.hstack([d["B1"], d["B2"]]), d["C1"], np.hstack([d["D11"], d["D12"]]), gamma, d["m1"])
    if X is None:
        return False
    Y = _care(A.T, np.vstack([d["C1"], d["C2"]]).T, d["B1"].T,
              np.vstack([d["D11"], d["D21"]]).T, gamma, d["p1"])
    if Y is None:
        return False
    (X, sx), (Y, sy) = X, Y
    rho = np.max(np.abs(np.linalg.eigvals(X @ Y)))
    return bool(rho < gamma ** 2 * (1 - 1e-12))


def riccati_optimum(P, nmeas, ncon, rtol=1e-6, parrott=None):
    """Bisection for the optimal gamma by the Riccati test: (lo, hi), lo the
    largest gamma found infeasible (or the Parrott bound), hi the smallest
    found feasible; hi = inf if none up to 1e9."""
    d = parts(P, nmeas, ncon)
    lo = parrott_bound(P, nmeas, ncon, np.logspace(-3, 3, 121)) if parrott is None else parrott
    hi = max(2 * lo, 1.0)
    # bracket: from 1 (or twice the Parrott bound) down while feasible, up while not
    if riccati_feasible(d, hi):
        while hi / 4 > max(lo, 1e-9) and riccati_feasible(d, hi / 4):
            hi /= 4
        lo = max(lo, hi / 4)
    else:
        while not riccati_feasible(d, hi):
            lo = hi
            hi *= 4
            if hi > 1e9:
                return lo, math.inf
    while hi > lo * (1 + rtol):
        mid = math.sqrt(hi * lo) if lo > 0 else hi / 2
        if mid <= lo or mid >= hi:
            break
        if riccati_feasible(d, mid):
            hi = mid
        else:
            lo = mid
        if lo == 0 and hi < 1e-12:
            break
    return lo, hi


def call_hinfsyn(tool, case):
    P, nmeas, ncon = case["P"], case["nmeas"], case["ncon"]
    if tool == "ours":
        import fourdof_edu as fd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = fd.hinfsyn(P, nmeas, ncon)
        K = r.K
        out = dict(gamma=float(r.gamma), gamma_lower=float(getattr(r, "gamma_lower", 0.0)))
        out["CL_own"] = [a.tolist() for a in abcd(r.CL)]
    else:
        import control
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            K, CL, gam, rcond = control.hinfsyn(P, nmeas, ncon)
        out = dict(gamma=float(gam))
    out["K"] = [a.tolist() for a in abcd(K)]
    return out


def _ss(lists):
    import control
    A, B, C, D = (np.array(x, float) for x in lists)
    n = A.size and A.shape[0]
    return control.ss(A.reshape(n, n), B.reshape(n, -1), C.reshape(-1, n), D) if n \
        else control.ss([], [], [], D)


ABS_FLOOR = 1e-9      # hinfsyn: absolute tolerances, relative to the plant's gain


def plant_scale(P):
    """Peak gain of the whole plant on a log grid (and at infinity): the
    scale below which gammas are rounding (optimum 0 problems)."""
    A, B, C, D = abcd(P)
    w = np.concatenate([np.logspace(-3, 3, 121), [np.inf]])
    return float(np.max(sigma_max(freq_resp(A, B, C, D, w))))


def closed_loop_norm(CL):
    """(stable, norm, rounding, ab13dd's value): the norm is the largest
    sigma_max evaluated (dense solve) on a dense grid plus the peak frequency
    that SLICOT ab13dd returns; ab13dd's own number is not used, because on
    ill-conditioned loops (cond(jwI - A) ~ 1e9 and more) it can be off by
    1e-5 (seed 691: 15.766468 where every evaluation near its frequency,
    balanced or refined, gives 15.766389). ``rounding`` = 10 eps
    cond(jwI - A) at the peak, the accuracy of those evaluations."""
    import control
    A, B, C, D = abcd(CL)
    if not is_stable(A):
        return False, math.inf, 0.0, math.inf
    v, wv = (float(x) for x in control.linfnorm(CL, tol=1e-10))
    grid = dense_grid(A, [wv] if np.isfinite(wv) else [])
    s = sigma_max(freq_resp(A, B, C, D, grid))
    k = int(np.argmax(s))
    norm = float(max(s[k], sigma_max(D[None])[0]))
    rnd = 10 * np.finfo(float).eps * np.linalg.cond(1j * grid[k] * np.eye(A.shape[0]) - A) if A.size else 0.0
    return True, norm, float(rnd), v


def check_hinfsyn(tool, case, res):
    """Checks that do not need the other tool; returns (reasons, facts)."""
    P, nmeas, ncon = case["P"], case["nmeas"], case["ncon"]
    why, facts = [], {}
    K = _ss(res["K"])
    CL = lft_closed_loop(P, K, nmeas, ncon)
    stable, norm, rnd, v13 = closed_loop_norm(CL)
    facts["stable"], facts["norm"], facts["rounding"], facts["ab13dd"] = stable, norm, rnd, v13
    g = res["gamma"]
    floor = ABS_FLOOR * plant_scale(P)
    if not np.isfinite(g) or g <= 0:
        why.append(f"gamma {g!r} not a positive number")
    if not stable:
        why.append("closed loop (rebuilt by lft) unstable")
    elif norm > g * (1 + max(NORM_TOL, rnd)) + floor:
        why.append(f"closed-loop norm {norm:.8g} above gamma {g:.8g} ({norm / g - 1:.2e} relative)")
    if tool == "ours" and stable:
        own = _ss(res["CL_own"])
        try:
            w = np.logspace(-2, 2, 7)
            Go, Gi = freq_resp(*abcd(own), w), freq_resp(*abcd(CL), w)
            if np.max(np.abs(Go - Gi)) > 1e-6 * max(1.0, np.max(np.abs(Gi))):
                why.append("returned CL differs from the closed loop of P and K")
        except np.linalg.LinAlgError:
            why.append("returned CL cannot be evaluated")
    return why, facts


def indep_hinfsyn(case):
    P, nmeas, ncon = case["P"], case["nmeas"], case["ncon"]
    par = parrott_bound(P, nmeas, ncon, np.logspace(-3, 3, 161))
    lo, hi = riccati_optimum(P, nmeas, ncon, parrott=par)
    return dict(ric_lo=lo, ric_hi=hi, parrott=par, pscale=plant_scale(P))


def combine_hinfsyn(out):
    """Cross checks that need the reference results (in the main process)."""
    ind = out.get("indep", {}).get("result")
    ref = out.get("ref", {})
    ach = [math.inf]
    if ref.get("facts", {}).get("stable"):
        ach.append(ref["facts"]["norm"])
    if ind is None:
        return
    best = min([ind["ric_hi"]] + ach)
    out["gamma_best"] = best
    for tool in ("ours", "ref"):
        r = out.get(tool, {})
        if r.get("status") not in ("ok", "wrong"):
            continue
        g = r["result"]["gamma"]
        why = r.setdefault("why", [])
        floor = ABS_FLOOR * ind["pscale"]
        # optimality to 5 %, or to 1e-6 of the plant's gain (optimum-0 problems)
        if np.isfinite(best) and g > best * (1 + GAMMA_MARGIN) + 1e3 * floor:
            why.append(f"gamma {g:.8g} is {g / max(best, 1e-300) - 1:.3g} above the best known optimum {best:.8g}")
        if g < ind["parrott"] * (1 - 1e-6) - floor:
            why.append(f"gamma {g:.8g} below the Parrott bound {ind['parrott']:.8g}")
        r["gamma_ratio"] = g / best if np.isfinite(best) and best > 1e3 * floor else None
        if tool == "ours":
            gl = r["result"].get("gamma_lower", 0.0)
            refute = min(ach + ([r["facts"]["norm"]] if r.get("facts", {}).get("stable") else []))
            if gl > refute * (1 + 1e-9) + floor:
                why.append(f"gamma_lower {gl:.8g} claims infeasible what a stable controller achieves ({refute:.8g})")
            elif gl > ind["ric_hi"] * (1 + 1e-5) + floor:
                why.append(f"gamma_lower {gl:.8g} above the Riccati-feasible {ind['ric_hi']:.8g}")
        r["status"] = "wrong" if why else "ok"


# ---------------------------------------------------------------------------
# mussv
# ---------------------------------------------------------------------------

def blocks(blk):
    """Per block: (kind, r, c, row0, col0) in the coordinates of delta
    (m x n: rows = sum r, cols = sum c); kind 'full', 'rep' or 'real'."""
    out, i, j = [], 0, 0
    for b in blk:
        if b[1] == 0:
            k = abs(b[0])
            kind = "real" if b[0] < 0 else ("rep" if k > 1 else "full")
            out.append((kind, k, k, i, j))
            i, j = i + k, j + k
        else:
            out.append(("full", b[0], b[1], i, j))
            i, j = i + b[0], j + b[1]
    return out


def structure_defect(Delta, blk, real_ok=True):
    """Largest violation of the block structure of Delta (m x n), relative."""
    s = max(np.abs(Delta).max(), 1e-300)
    mask = np.zeros(Delta.shape, bool)
    bad = 0.0
    for kind, r, c, i, j in blocks(blk):
        mask[i:i + r, j:j + c] = True
        B = Delta[i:i + r, j:j + c]
        if kind in ("rep", "real"):
            d = np.trace(B) / r
            bad = max(bad, np.abs(B - d * np.eye(r)).max() / s)
            if kind == "real":
                bad = max(bad, abs(d.imag) / s)
    if (~mask).any():
        bad = max(bad, np.abs(Delta[~mask]).max() / s)
    return bad


def scales_defect(dl, dr, blk):
    """Violation of the D-scale structure: dl (n x n) acts on the rows of M
    (c per block), dr (m x m) on the columns (r per block); full blocks need
    d I on both sides, repeated blocks the same Hermitian D on both."""
    sl = max(np.abs(dl).max(), 1e-300)
    sr = max(np.abs(dr).max(), 1e-300)
    bad = 0.0
    ml = np.zeros(dl.shape, bool)
    mr = np.zeros(dr.shape, bool)
    for kind, r, c, i, j in blocks(blk):
        L, R = dl[j:j + c, j:j + c], dr[i:i + r, i:i + r]
        ml[j:j + c, j:j + c] = True
        mr[i:i + r, i:i + r] = True
        if kind == "full":
            d = L[0, 0]
            bad = max(bad, np.abs(L - d * np.eye(c)).max() / sl, np.abs(R - d * np.eye(r)).max() / sr)
        else:
            bad = max(bad, np.abs(L - R).max() / sl, np.abs(L - L.conj().T).max() / sl)
    if (~ml).any():
        bad = max(bad, np.abs(dl[~ml]).max() / sl)
    if (~mr).any():
        bad = max(bad, np.abs(dr[~mr]).max() / sr)
    return bad


def ab13md_args(M, blk):
    """ab13md's square padded matrix and block description, or None if the
    structure has a repeated scalar (unsupported)."""
    rowsizes, colsizes, nblock, itype = [], [], [], []
    for b in blk:
        if b[1] == 0:
            if abs(b[0]) > 1:
                return None
            nblock.append(1)
            itype.append(1 if b[0] < 0 else 2)
            rowsizes.append(1)
            colsizes.append(1)
        else:
            k = max(b)
            nblock.append(k)
            itype.append(2)
            rowsizes.append(b[1])     # rows of M this block meets
            colsizes.append(b[0])
    N = sum(nblock)
    Z = np.zeros(M.shape[:-2] + (N, N), complex)
    ri = ci = pi = 0
    for k, rs, cs in zip(nblock, rowsizes, colsizes):
        cj, pj = 0, 0
        for k2, rs2, cs2 in zip(nblock, rowsizes, colsizes):
            Z[..., pi:pi + rs, pj:pj + cs2] = M[..., ri:ri + rs, cj:cj + cs2]
            cj += cs2
            pj += k2
        ri += rs
        pi += k
    return Z, np.array(nblock), np.array(itype)


def call_mussv(tool, case):
    M, blk = case["M"], case["blk"]
    if tool == "ours":
        import fourdof_edu as fd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if "sys" in case:
                r = fd.mussv(case["sys"], blk, omega=case["omega"])
            else:
                r = fd.mussv(M, blk)
        sl = lambda a: np.asarray(a)
        return dict(upper=np.atleast_1d(sl(r.upper)).tolist(), lower=np.atleast_1d(sl(r.lower)).tolist(),
                    delta=_cplx(np.asarray(r.delta).reshape((-1,) + np.shape(r.delta)[-2:])),
                    dl=_cplx(np.asarray(r.dl).reshape((-1,) + np.shape(r.dl)[-2:])),
                    dr=_cplx(np.asarray(r.dr).reshape((-1,) + np.shape(r.dr)[-2:])))
    import slycot
    args = ab13md_args(np.asarray(M).reshape((-1,) + M.shape[-2:]), blk)
    if args is None:
        return dict(na=True)
    Z, nblock, itype = args
    up = []
    for Zk in Z:
        up.append(float(slycot.ab13md(np.asfortranarray(Zk), nblock, itype)[0]))
    return dict(upper=up)


def _cplx(a):
    return [np.real(a).tolist(), np.imag(a).tolist()]


def _uncplx(x):
    return np.array(x[0]) + 1j * np.array(x[1])


def sampled_lower(M, blk, rng, samples):
    """An independent (weak) lower bound on mu: structured Delta sampled
    (rank-one unit full blocks, unit-modulus complex scalars, real scalars at
    +-1), improved by a random local search; the bound is |lambda| /
    ||Delta|| for an eigenvalue lambda of M Delta (real lambda if the
    structure has real blocks, so that Delta/lambda stays real there).
    Complex data with real blocks: Delta real, and only real eigenvalues of
    M Delta (often none: real mu of complex data is often 0)."""
    bl = blocks(blk)
    m = sum(b[1] for b in bl)  # delta rows = sum r
    n = sum(b[2] for b in bl)
    has_real = any(b[0] == "real" for b in bl)
    realdata = np.isrealobj(M) or np.abs(M.imag).max() == 0
    cplx = not has_real or not realdata

    def make(theta):
        D = np.zeros((m, n), complex)
        k = 0
        for kind, r, c, i, j in bl:
            if kind == "real":
                D[i:i + r, j:j + c] = np.clip(theta[k], -1, 1) * np.eye(r)
                k += 1
            elif kind == "rep":
                D[i:i + r, j:j + c] = np.exp(1j * theta[k]) * np.eye(r) if not has_real \
                    else np.cos(theta[k]) * np.eye(r)
                k += 1
            else:
                u = theta[k:k + r] + (1j * theta[k + r:k + 2 * r] if not has_real else 0)
                v = theta[k + 2 * r:k + 2 * r + c] + (1j * theta[k + 2 * r + c:k + 2 * r + 2 * c] if not has_real else 0)
                nu, nv = np.linalg.norm(u), np.linalg.norm(v)
                if nu > 0 and nv > 0:
                    D[i:i + r, j:j + c] = np.outer(u / nu, v.conj() / nv)
                k += 2 * r + 2 * c
        return D

    nt = sum(1 if b[0] in ("real", "rep") else 2 * (b[1] + b[2]) for b in bl)

    def value(theta):
        D = make(theta)
        s = np.linalg.norm(D, 2)
        if s == 0:
            return 0.0
        ev = np.linalg.eigvals(M @ D)
        if has_real and not cplx:
            ev = ev[np.abs(ev.imag) <= 1e-10 * np.maximum(np.abs(ev), 1e-300)]
        elif has_real:
            return 0.0
        return float(np.abs(ev).max() / s) if ev.size else 0.0

    best, bt = 0.0, None
    for _ in range(samples):
        th = rng.standard_normal(nt)
        for idx, b in zip(range(len(bl)), bl):
            pass
        th_real = th.copy()
        k = 0
        for kind, r, c, i, j in bl:
            if kind == "real":
                th_real[k] = rng.choice([-1.0, 1.0])
                k += 1
            elif kind == "rep":
                th_real[k] = rng.uniform(0, 2 * np.pi)
                k += 1
            else:
                k += 2 * r + 2 * c
        v = value(th_real)
        if v > best:
            best, bt = v, th_real
    if bt is not None:
        step = 0.3
        for _ in range(4 * samples):
            t2 = bt + step * rng.standard_normal(nt)
            v = value(t2)
            if v > best:
                best, bt = v, t2
            else:
                step *= 0.97
    return best


def check_mussv(tool, case, res):
    """Checks of one tool alone; facts for the cross checks."""
    if res.get("na"):
        return [], {}
    M = np.asarray(case["M"]).reshape((-1,) + case["M"].shape[-2:])
    blk = case["blk"]
    up = np.asarray(res["upper"], float)
    why, facts = [], {}
    if up.shape[0] != M.shape[0] or not np.all(np.isfinite(up)) or np.any(up < 0):
        return [f"upper bounds not finite/nonnegative or wrong count: {up[:4]}"], facts
    bl = blocks(blk)
    exact = None
    if "rank1" in case and rank1_mu(*case["rank1"], blk) is not None:
        ex = rank1_mu(*case["rank1"], blk)
        if up[0] < ex * (1 - MU_ROUND):
            why.append(f"rank-one M: upper {up[0]:.10g} below mu = {ex:.10g} (exact)")
        elif up[0] > ex * (1 + 1e-5):
            why.append(f"rank-one M: upper {up[0]:.10g} above mu = {ex:.10g} (exact; the D-scale bound is exact here)")
    if len(bl) == 1 and bl[0][0] == "full":
        exact = ("sigma_max", sigma_max(M))
    elif len(bl) == 1 and bl[0][0] == "rep":
        exact = ("spectral radius", np.max(np.abs(np.linalg.eigvals(M)), axis=-1))
    if exact is not None:
        name, ex = exact
        bad = np.nonzero(up < ex * (1 - MU_ROUND))[0]
        if bad.size:
            k = bad[0]
            why.append(f"[{k}] upper {up[k]:.10g} below the {name} {ex[k]:.10g}")
        if name == "sigma_max":
            bad = np.nonzero(np.abs(up - ex) > 1e-6 * ex)[0]
            if bad.size:
                k = bad[0]
                why.append(f"[{k}] one full block: upper {up[k]:.10g} is not sigma_max {ex[k]:.10g}")
    if tool == "ref":
        return why, facts
    lo = np.asarray(res["lower"], float)
    delta, dl, dr = _uncplx(res["delta"]), _uncplx(res["dl"]), _uncplx(res["dr"])
    verified = np.zeros_like(lo)
    complex_only = not any(b[0] == "real" for b in bl)
    for k in range(M.shape[0]):
        tag = f"[{k}]" if M.shape[0] > 1 else ""
        if not (np.isfinite(lo[k]) and lo[k] >= 0):
            why.append(f"{tag} lower {lo[k]!r} not a nonnegative number")
            continue
        if lo[k] > up[k] * (1 + MU_ROUND):
            why.append(f"{tag} lower {lo[k]:.10g} > upper {up[k]:.10g}")
        if lo[k] > 0:
            D = delta[k]
            sd = np.linalg.norm(D, 2)
            n = M.shape[1]
            smin = np.linalg.svd(np.eye(n) - M[k] @ D, compute_uv=False)[-1]
            sdef = structure_defect(D, blk)
            if sdef > 1e-9:
                why.append(f"{tag} delta violates the block structure ({sdef:.1e})")
            elif abs(sd * lo[k] - 1) > 1e-6:
                why.append(f"{tag} sigma_max(delta) = {sd:.10g} but 1/lower = {1 / lo[k]:.10g}")
            elif smin > 1e-7 * (1 + np.linalg.norm(M[k], 2) * sd):
                why.append(f"{tag} I - M delta not singular (sigma_min {smin:.2e}) for lower {lo[k]:.8g}")
            else:
                verified[k] = lo[k]
        if complex_only:
            sdef = scales_defect(dl[k], dr[k], blk)
            if sdef > 1e-8:
                why.append(f"{tag} D-scales violate the structure ({sdef:.1e})")
            else:
                try:
                    cert = np.linalg.norm(dl[k] @ M[k] @ np.linalg.inv(dr[k]), 2)
                    if cert > up[k] * (1 + 1e-6) + 1e-300:
                        why.append(f"{tag} D-scales certify only {cert:.10g}, upper {up[k]:.10g}")
                except np.linalg.LinAlgError:
                    why.append(f"{tag} singular D-scale")
        if len(why) > 6:
            break
    facts["verified_lower"] = verified.tolist()
    return why, facts


def indep_mussv(case):
    M = np.asarray(case["M"]).reshape((-1,) + case["M"].shape[-2:])
    rng = np.random.default_rng([99, SOLVER_ID["mussv"], len(M)])
    samples = 60 if M.shape[0] == 1 else 3
    return dict(lower=[sampled_lower(Mk, case["blk"], rng, samples) for Mk in M])


def combine_mussv(out):
    ind = out.get("indep", {}).get("result")
    ours, ref = out.get("ours", {}), out.get("ref", {})
    lows = []
    if ind is not None:
        lows.append(np.asarray(ind["lower"]))
    if ours.get("status") in ("ok", "wrong"):
        lows.append(np.asarray(ours["facts"]["verified_lower"]))
    if not lows:
        return
    best = np.max(lows, axis=0)
    refup = None
    if ref.get("status") in ("ok", "wrong") and not ref["result"].get("na"):
        refup = np.asarray(ref["result"]["upper"])
    for tool, r in (("ours", ours), ("ref", ref)):
        if r.get("status") not in ("ok", "wrong") or r["result"].get("na"):
            continue
        up = np.asarray(r["result"]["upper"])
        why = r.setdefault("why", [])
        bad = np.nonzero(up < best * (1 - MU_VALID_TOL))[0]
        if bad.size:
            k = bad[np.argmax((best - up)[bad] / best[bad])]
            why.append(f"[{k}] upper {up[k]:.10g} below a verified lower bound {best[k]:.10g} "
                       f"({bad.size} of {up.size} points)")
        if tool == "ours" and refup is not None:
            ratio = up / np.maximum(refup, 1e-300)
            r["ratio_ab13md"] = float(np.max(ratio))
            bad = np.nonzero(ratio > MU_FACTOR)[0]
            if bad.size:
                k = bad[np.argmax(ratio[bad])]
                why.append(f"[{k}] upper {up[k]:.10g} is {ratio[k]:.4g}x ab13md's {refup[k]:.10g} "
                           f"({bad.size} of {up.size} points)")
        r["status"] = "wrong" if why else "ok"


# ---------------------------------------------------------------------------
# dkiter
# ---------------------------------------------------------------------------

def ab13md_mu(sys_abcd, blk, w):
    import slycot
    G = freq_resp(*sys_abcd, w)
    Z, nblock, itype = ab13md_args(G, blk)
    return np.array([slycot.ab13md(np.asfortranarray(Zk), nblock, itype)[0] for Zk in Z])


def dscale_bound(G, blk, sweeps=4):
    """A D-scale upper bound on mu for full blocks, batched over a stack:
    sigma_max(D M D^-1) is convex in the log-scales, minimised by golden
    section (one scale: exact) or by coordinate sweeps (two or more: a valid
    bound, possibly not the lowest). Used only to locate peaks."""
    bl = blocks(blk)
    k = len(bl)
    x = np.zeros((G.shape[0], k))

    def f(xx):
        dl = np.concatenate([np.repeat(xx[:, i:i + 1], c, axis=1) for i, (_, r, c, _, _) in enumerate(bl)], axis=1)
        dr = np.concatenate([np.repeat(xx[:, i:i + 1], r, axis=1) for i, (_, r, c, _, _) in enumerate(bl)], axis=1)
        Mt = np.exp(dl)[:, :, None] * G * np.exp(-dr)[:, None, :]
        return sigma_max(Mt)

    g = (math.sqrt(5) - 1) / 2
    for _ in range(1 if k == 2 else sweeps):
        for i in range(k - 1):
            a, b = np.full(G.shape[0], -15.0), np.full(G.shape[0], 15.0)
            for _ in range(45):
                c, d = b - g * (b - a), a + g * (b - a)
                xc, xd = x.copy(), x.copy()
                xc[:, i], xd[:, i] = c, d
                left = f(xc) < f(xd)
                b = np.where(left, d, b)
                a = np.where(left, a, c)
            x[:, i] = (a + b) / 2
    return f(x)


def dense_mu_peak(sys_abcd, blk, wmin, wmax):
    """Peak of mu (= its upper bound for these structures) over [wmin, wmax]:
    candidates from a batched D-scale bound (two blocks; 400 log-spaced
    points) or ab13md (three blocks; 120 points), plus the
    closed loop's pole frequencies; the peak reported is the largest ab13md
    value at the grid's best point and along a golden-section search
    (ab13md) around each of the two highest local maxima."""
    A = sys_abcd[0]
    ev = np.linalg.eigvals(A)
    two = len(blk) == 2
    w = np.logspace(np.log10(wmin), np.log10(wmax), 400 if two else 120)
    wp = np.abs(ev.imag)
    w = np.unique(np.concatenate([w, wp[(wp > wmin) & (wp < wmax)]]))
    # two blocks: one scale, golden section is exact and batched; more: ab13md
    mu = dscale_bound(freq_resp(*sys_abcd, w), blk) if two else ab13md_mu(sys_abcd, blk, w)
    best_w = float(w[np.argmax(mu)])
    best = float(ab13md_mu(sys_abcd, blk, [best_w])[0])
    idx = [k for k in range(len(w)) if (k == 0 or mu[k] >= mu[k - 1]) and (k == len(w) - 1 or mu[k] >= mu[k + 1])]
    idx = sorted(idx, key=lambda k: -mu[k])[:2]
    g = (math.sqrt(5) - 1) / 2
    f = lambda x: float(ab13md_mu(sys_abcd, blk, [10 ** x])[0])
    for k in idx:
        a, b = math.log10(w[max(k - 1, 0)]), math.log10(w[min(k + 1, len(w) - 1)])
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd_ = f(c), f(d)
        for _ in range(22):
            if fc > fd_:
                b, d, fd_ = d, c, fc
                c = b - g * (b - a)
                fc = f(c)
            else:
                a, c, fc = c, d, fd_
                d = a + g * (b - a)
                fd_ = f(d)
        for x, v in ((c, fc), (d, fd_)):
            if v > best:
                best, best_w = v, 10 ** x
    return best, best_w


def call_dkiter(tool, case):
    P, nmeas, ncon, blk, omega = case["P"], case["nmeas"], case["ncon"], case["blk"], case["omega"]
    if tool == "ours":
        import fourdof_edu as fd
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = fd.dkiter(P, nmeas, ncon, blk, omega, iterations=case["iterations"],
                          order=case["order"], progress=False)
        rec = [h for h in r.history if h.iteration == r.best_iteration]
        freq = float(rec[0].mu_peak_frequency) if rec else float("nan")
        return dict(mu_peak=float(r.mu_peak), freq=freq, K=[a.tolist() for a in abcd(r.K)],
                    CL_own=[a.tolist() for a in abcd(r.CL)],
                    first_mu=float(r.history[0].mu_peak), iterations=len(r.history))
    import control
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        K, CL, gam, rcond = control.hinfsyn(P, nmeas, ncon)
    out = dict(K=[a.tolist() for a in abcd(K)], gamma=float(gam))
    CLi = lft_closed_loop(P, K, nmeas, ncon)
    if is_stable(abcd(CLi)[0]):
        out["mu_peak"] = float(np.max(ab13md_mu(abcd(CLi), blk, omega)))
    else:
        out["mu_peak"] = math.inf        # mu of an unstable loop: not robustly stable
    return out


def check_dkiter(tool, case, res):
    P, nmeas, ncon, blk, omega = case["P"], case["nmeas"], case["ncon"], case["blk"], case["omega"]
    why, facts = [], {}
    CL = lft_closed_loop(P, _ss(res["K"]), nmeas, ncon)
    cl = abcd(CL)
    if not is_stable(cl[0]):
        return ["closed loop (rebuilt by lft) unstable"], facts
    peak, wpk = dense_mu_peak(cl, blk, omega[0], omega[-1])
    facts["dense_peak"], facts["dense_freq"] = peak, wpk
    mp_ = res["mu_peak"]
    # optimum-0 problems (square D12 and D21) reach mu of 1e-15: rounding
    floor = ABS_FLOOR * plant_scale(P)
    if not np.isfinite(mp_) or mp_ < peak * (1 - DK_TOL) - floor:
        # ab13md gives an upper bound; a sampled destabilising perturbation
        # at that frequency shows how much of it is certainly mu
        M = freq_resp(*cl, [wpk])[0]
        low = sampled_lower(M, blk, np.random.default_rng([7, len(M)]), 100)
        facts["confirmed_lower"] = low
        why.append(f"reported mu peak {mp_:.6g} below the closed loop's {peak:.6g} at {wpk:.4g} rad/s "
                   f"(a sampled perturbation there confirms mu >= {low:.6g})")
    if tool == "ours":
        own = abcd(_ss(res["CL_own"]))
        w = np.logspace(-2, 2, 7)
        Go, Gi = freq_resp(*own, w), freq_resp(*cl, w)
        if np.max(np.abs(Go - Gi)) > 1e-6 * max(1.0, np.max(np.abs(Gi))):
            why.append("returned CL differs from the closed loop of P and K")
    return why, facts


# ---------------------------------------------------------------------------
# The worker: one child process, each call under a time limit
# ---------------------------------------------------------------------------

CALLS = dict(hinfnorm=call_hinfnorm, hinfsyn=call_hinfsyn, mussv=call_mussv, dkiter=call_dkiter)
CHECKS = dict(hinfnorm=lambda t, c, r: (check_hinfnorm(t, c, r), {}), hinfsyn=check_hinfsyn,
              mussv=check_mussv, dkiter=check_dkiter)
INDEP = dict(hinfsyn=indep_hinfsyn, mussv=indep_mussv)
COMBINE = dict(hinfsyn=combine_hinfsyn, mussv=combine_mussv)


def pack(case):
    """python-control systems do not pickle: send their matrices."""
    import control
    return {k: ("__ss__",) + abcd(v) if isinstance(v, control.StateSpace) else v
            for k, v in case.items()}


def unpack(case):
    import control
    return {k: control.ss(*v[1:]) if isinstance(v, tuple) and v and isinstance(v[0], str) and v[0] == "__ss__" else v
            for k, v in case.items()}


def _serve(conn):
    """Child: for each (solver, tool, seed) generate the case, call, report
    'called', check, report 'done'."""
    import fourdof_edu  # noqa: F401  (imports paid once, before any timing)
    import control      # noqa: F401
    import slycot       # noqa: F401
    conn.send(("ready",))
    while True:
        task = conn.recv()
        if task is None:
            return
        solver, tool, seed, case = task
        case = unpack(case)
        t0 = time.process_time()
        w0 = time.perf_counter()
        try:
            res = INDEP[solver](case) if tool == "indep" else CALLS[solver](tool, case)
            err = None
        except Exception as e:  # noqa: BLE001 - classified by the parent
            res, err = None, exc_text(e)
            tb = traceback.format_exc(limit=6)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        conn.send(("called", cpu, wall, err, tb if err else None))
        if err is not None or tool == "indep":
            conn.send(("done", res, None, None))
            continue
        try:
            why, facts = CHECKS[solver](tool, case, res)
            cerr = None
        except Exception as e:  # noqa: BLE001
            why, facts, cerr = None, None, exc_text(e) + "\n" + traceback.format_exc(limit=6)
        conn.send(("done", res, (why, facts), cerr))


class Worker:
    def __init__(self):
        self.ctx = mp.get_context("fork")
        self.proc = None
        self.restarts = 0

    def start(self):
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_serve, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        if not self.conn.poll(120) or self.conn.recv()[0] != "ready":
            raise RuntimeError("worker did not start")

    def kill(self):
        if self.proc is not None:
            self.proc.kill()          # our own child, by its handle
            self.proc.join()
            self.proc = None
            self.restarts += 1

    def stop(self):
        if self.proc is not None:
            try:
                self.conn.send(None)
                self.proc.join(5)
            except (BrokenPipeError, OSError):
                pass
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join()
            self.proc = None

    def _recv(self, timeout):
        try:
            if self.conn.poll(timeout):
                return self.conn.recv()
        except (EOFError, OSError):
            return ("died",)
        return ("timeout",) if self.proc.is_alive() else ("died",)

    def run(self, solver, tool, seed, case):
        if self.proc is None:
            self.start()
        self.conn.send((solver, tool, seed, pack(case)))
        msg = self._recv(CALL_TIMEOUT[solver] if tool != "indep" else CHECK_TIMEOUT)
        if msg[0] != "called":
            self.kill()
            if msg[0] == "timeout":
                return dict(status="hang", error=f"no answer within {CALL_TIMEOUT[solver]:.0f} s")
            return dict(status="crash", error="the child process died")
        _, cpu, wall, err, tb = msg
        out = dict(cpu=cpu, wall=wall)
        msg = self._recv(CHECK_TIMEOUT)
        if msg[0] != "done":
            self.kill()
            out.update(status="check_failed", error=f"check {msg[0]}")
            return out
        _, res, checked, cerr = msg
        if err is not None:
            out.update(status="crash", error=err, traceback=tb)
        elif tool == "indep":
            out.update(status="ok", result=res)
        elif cerr is not None:
            out.update(status="check_failed", error=cerr, result=res)
        else:
            why, facts = checked
            out.update(status="wrong" if why else "ok", why=why, facts=facts, result=res)
        return out


# ---------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------

def run_case(worker, solver, seed):
    out = dict(solver=solver, seed=seed)
    try:
        case = CASES[solver](seed)
        out["kind"] = case.get("kind")
    except Exception as e:  # noqa: BLE001
        out["generator_error"] = exc_text(e)
        return out
    for tool in ("ref", "ours") + (("indep",) if solver in INDEP else ()):
        out[tool] = worker.run(solver, tool, seed, case)
    if solver in COMBINE:
        COMBINE[solver](out)
    if solver == "mussv" and out["ref"].get("result", {}).get("na"):
        out["ref"]["status"] = "n/a"
    return out


def summarize(rows, solver):
    """Counts per tool (and, for mussv, per block category too)."""
    groups = [("", rows)]
    if solver == "mussv":
        groups += [(f" ({c})", [r for r in rows if str(r.get("kind", "")).startswith(c + ",")])
                   for c in MU_CATEGORIES]
    lines = []
    for label, rs in groups:
        for tool in ("ours", "ref"):
            st = [r[tool]["status"] for r in rs if tool in r]
            cpu = sum(r[tool].get("cpu", 0.0) for r in rs if tool in r)
            wall = sum(r[tool].get("wall", 0.0) for r in rs if tool in r)
            lines.append(dict(tool=tool, label=label, cases=len(st) - st.count("n/a"), na=st.count("n/a"),
                              wrong=st.count("wrong"), crash=st.count("crash"), hang=st.count("hang"),
                              check_failed=st.count("check_failed"), cpu=cpu, wall=wall,
                              generator=sum("generator_error" in r for r in rs)))
    return lines


def brief(r, tool):
    x = r.get(tool, {})
    s = x.get("status", "?")
    if s == "wrong":
        return "wrong: " + "; ".join(x.get("why", []))[:400]
    if s in ("crash", "hang", "check_failed"):
        return f"{s}: {x.get('error', '')[:300]}"
    return s


TOOL_NAME = dict(hinfnorm=("fourdof_edu.hinfnorm", "control.linfnorm (ab13dd)"),
                 hinfsyn=("fourdof_edu.hinfsyn", "control.hinfsyn (sb10ad)"),
                 mussv=("fourdof_edu.mussv", "slycot.ab13md"),
                 dkiter=("fourdof_edu.dkiter", "baseline: control.hinfsyn + ab13md on the grid"))


def print_table(table):
    print("| solver | tool | cases | wrong | crashes | hangs | n/a | check failed | call s (sum of CPU) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for l in table:
        name = TOOL_NAME[l["solver"]][0 if l["tool"] == "ours" else 1]
        print(f"| {l['solver']}{l['label']} | {name} | {l['cases']} | {l['wrong']} | {l['crash']} | "
              f"{l['hang']} | {l['na']} | {l['check_failed']} | {l['cpu']:.1f} |")


def summarize_files(paths):
    """The table of --jsonl files (the last line per solver and seed counts)."""
    rows = {}
    for p in paths:
        with open(p) as fh:
            for line in fh:
                r = json.loads(line)
                rows[(r["solver"], r["seed"])] = r
    table = []
    for solver in SOLVERS:
        rs = [r for (s_, _), r in sorted(rows.items()) if s_ == solver]
        if rs:
            for line in summarize(rs, solver):
                line.update(solver=solver)
                table.append(line)
            bad = [r["seed"] for r in rs if r.get("ours", {}).get("status") not in ("ok", "n/a")]
            print(f"{solver}: {len(rs)} cases, seeds {min(r['seed'] for r in rs)}..{max(r['seed'] for r in rs)}; "
                  f"ours not ok: {bad}")
    print()
    print_table(table)
    return 0


def slim_result(res):
    """A result without its matrices (controllers, perturbations, scales)."""
    if not isinstance(res, dict):
        return res
    return {k: v for k, v in res.items() if k not in ("K", "CL_own", "delta", "dl", "dr")}


def library_version():
    """The commit of the tree under test, and whether fourdof_edu/ differs
    from it (engineers edit the shared tree while this runs)."""
    import subprocess
    try:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "fourdof_edu"],
                               capture_output=True, text=True, timeout=10).stdout.split()
        return f"commit {head}" + (f", uncommitted changes in {', '.join(dirty[1::2])}" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown (no git)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--solver", choices=SOLVERS + ("all",), default="all")
    ap.add_argument("--cases", type=int, default=1000, help="cases per solver (seeds first..first+cases-1)")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--seed", type=int, help="run this one seed only")
    ap.add_argument("--seeds", help="run these seeds only (comma-separated, or @FILE with them)")
    ap.add_argument("--verbose", action="store_true", help="print every case")
    ap.add_argument("--jsonl", help="append one JSON line per case to this file")
    ap.add_argument("--summarize", nargs="+", metavar="JSONL",
                    help="print the table of earlier runs (their --jsonl files) and stop")
    args = ap.parse_args(argv)
    if args.summarize:
        return summarize_files(args.summarize)
    solvers = SOLVERS if args.solver == "all" else (args.solver,)
    print(f"library: {library_version()}; started {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
          flush=True)
    seeds = [args.seed] if args.seed is not None else range(args.first, args.first + args.cases)
    if args.seeds:
        text = open(args.seeds[1:]).read() if args.seeds.startswith("@") else args.seeds
        seeds = [int(x) for x in text.replace(",", " ").split()]
    worker = Worker()
    fh = open(args.jsonl, "a") if args.jsonl else None
    table = []
    try:
        for solver in solvers:
            rows, t0 = [], time.perf_counter()
            for seed in seeds:
                r = run_case(worker, solver, seed)
                rows.append(r)
                if fh:
                    slim = {k: ({kk: (slim_result(vv) if kk == "result" else vv) for kk, vv in v.items()}
                                if isinstance(v, dict) else v) for k, v in r.items()}
                    fh.write(json.dumps(slim, default=float) + "\n")
                    fh.flush()
                bad = any(r.get(t, {}).get("status") not in ("ok", "n/a") for t in ("ours",))
                if args.verbose or bad or "generator_error" in r:
                    print(f"{solver} seed {seed} [{r.get('kind')}]: ours {brief(r, 'ours')} | "
                          f"ref {brief(r, 'ref')}"
                          + (f" | indep {brief(r, 'indep')}" if r.get('indep', {}).get('status') not in (None, 'ok') else "")
                          + (f" | gamma/best {r.get('ours', {}).get('gamma_ratio')}" if solver == 'hinfsyn' and args.verbose else "")
                          + (f" | GENERATOR {r['generator_error']}" if "generator_error" in r else ""),
                          flush=True)
                    if args.verbose and r.get("ours", {}).get("traceback"):
                        print(r["ours"]["traceback"])
            elapsed = time.perf_counter() - t0
            for line in summarize(rows, solver):
                line.update(solver=solver, elapsed=elapsed)
                table.append(line)
            if solver == "hinfsyn":
                ratios = [r["ours"].get("gamma_ratio") for r in rows if r.get("ours", {}).get("gamma_ratio")]
                if ratios:
                    ratios = np.array(ratios)
                    print(f"hinfsyn ours gamma / best known optimum: median {np.median(ratios):.6f}, "
                          f"max {ratios.max():.6f}, above 1e-2: {int(np.sum(ratios > 1.01))}")
            if solver == "dkiter":
                pk = [(r["ours"]["facts"]["dense_peak"], r["ref"]["facts"]["dense_peak"]) for r in rows
                      if r.get("ours", {}).get("facts", {}).get("dense_peak")
                      and r.get("ref", {}).get("facts", {}).get("dense_peak")]
                if pk:
                    q = np.array([a / b for a, b in pk])
                    print(f"dkiter: mu peak of ours' closed loop / the baseline's (both stable, "
                          f"{len(q)} cases): median {np.median(q):.3f}, max {q.max():.3f}")
            if solver == "mussv":
                ratios = [r["ours"].get("ratio_ab13md") for r in rows if r.get("ours", {}).get("ratio_ab13md")]
                if ratios:
                    print(f"mussv ours upper / ab13md: max {max(ratios):.6g}")
            print(f"{solver}: {len(rows)} cases in {elapsed:.1f} s", flush=True)
    finally:
        worker.stop()
        if fh:
            fh.close()
    print()
    print_table(table)
    print()
    for l in table:
        if l["tool"] == "ours" and not l["label"]:
            print(f"{l['solver']}: {l['elapsed']:.0f} s wall for the whole pass (calls, checks, "
                  f"references); generator failures: {l['generator']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
