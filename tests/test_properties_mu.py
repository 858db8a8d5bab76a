"""Seeded property tests of mussv and dkiter (issue 12, deliverables).

Deterministic: hypothesis runs with ``derandomize=True`` (the same examples
on every run) and the batch cases use fixed seeds. Every result is checked
by a method that does not share mussv's optimiser:

mussv (more than 100 cases)
    * its certificates recomputed from scratch: ``lower <= upper``; the
      returned ``delta`` is structured, ``sigma_max(delta) = 1 / lower`` and
      ``I - M delta`` is singular; the upper bound is the value of the
      D(-G)-scaled matrix it returns;
    * exact values where mu is known: one full block (``sigma_max``), one
      repeated complex scalar (spectral radius), two full complex blocks
      (``min_d sigma_max(D M D^-1)`` by a scipy scalar search), and real
      mu of real 2x2 matrices with two real scalars by brute force;
    * SLICOT ``ab13md`` (slycot, in a subprocess under a time limit) for the
      upper bound on square complex full blocks and 1x1 real blocks.

dkiter (100 small DK problems)
    * the returned closed loop is stable and is F_l(P, K) (frequency
      responses, no state space);
    * the reported, refined mu peak equals the two-block D-scale bound at its
      frequency (scipy), is at least every value of mussv on a dense grid,
      and the best iteration is the one with the lowest refined peak.
"""

from __future__ import annotations

import subprocess
import sys

import control
import numpy as np
import pytest
import scipy.optimize
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import crandn, random_stable_ss

from fourdof_edu.dk import dkiter
from fourdof_edu.mu import mussv

SETTINGS = settings(derandomize=True, deadline=None, database=None, max_examples=110,
                    suppress_health_check=list(HealthCheck))

# Tolerances (relative), with their reasons:
# the upper bound is recomputed from its scales in double precision
UPPER_RECOMPUTE_TOL = 1e-9
# mussv's own acceptance of a singular I - M delta (see mu._SINGULAR_TOL)
SINGULAR_TOL = 1e-8
# exact mu from an independent optimiser (scipy's bounded search to 1e-12
# in log d; mussv stops at rounding level): both converge to 1e-7
EXACT_TOL = 1e-7
# ab13md stops at 100 sqrt(eps); ours may be lower, never higher than this
AB13MD_TOL = 1e-6

STRUCTURES = [
    [[2, 2]],                         # one full block: sigma_max
    [[3, 0]],                         # one repeated complex scalar: rho
    [[1, 1], [2, 2]],                 # two full blocks: D-scale bound exact
    [[1, 1], [1, 2]],                 # two full, non-square
    [[2, 0], [1, 1]],                 # repeated complex + full
    [[1, 1], [1, 1], [1, 1]],         # three 1x1 complex
    [[-1, 0], [-1, 0]],               # two real scalars
    [[-2, 0], [1, 1]],                # repeated real + full (mixed)
    [[-1, 0], [2, 2]],                # real + full (mixed)
    [[-1, 0], [1, 0], [1, 1]],        # real, complex scalar, full (mixed)
]


def sizes(blk):
    rows = sum(abs(r) if c == 0 else c for r, c in blk)
    cols = sum(abs(r) for r, c in blk)
    return rows, cols


def check_certificates(M, blk, res):
    """lower <= upper; delta structured, of norm 1/lower, singular; the
    upper bound equals the bound of its own scales."""
    n, m = M.shape
    up, lo = float(res.upper), float(res.lower)
    assert 0 <= lo <= up * (1 + 1e-8)
    Mt = res.dl @ M @ np.linalg.inv(res.dr)
    if any(r < 0 for r, c in blk):
        H = Mt.conj().T @ Mt + 1j * (res.g @ Mt - (res.g @ Mt).conj().T)
        value = np.sqrt(max(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[-1], 0.0))
    else:
        value = np.linalg.norm(Mt, 2)
    assert value == pytest.approx(up, rel=UPPER_RECOMPUTE_TOL, abs=1e-300)
    # D-scales commute with the structure: block diagonal, and D = I is one
    # choice, so the bound is at most sigma_max(M)
    assert up <= np.linalg.norm(M, 2) * (1 + 1e-9)
    if lo == 0:
        assert not np.any(res.delta)
        return
    d = res.delta
    assert np.linalg.norm(d, 2) == pytest.approx(1 / lo, rel=1e-8)
    smin = np.linalg.svd(np.eye(n) - M @ d, compute_uv=False)[-1]
    assert smin <= SINGULAR_TOL * (1 + np.linalg.norm(M @ d, 2))
    r0 = c0 = 0
    mask = np.zeros(d.shape, bool)
    for r, c in blk:
        rr, cc = (abs(r), abs(r)) if c == 0 else (r, c)
        sub = d[r0:r0 + rr, c0:c0 + cc]
        if c == 0:                    # a repeated scalar: s I
            s = sub[0, 0]
            assert np.allclose(sub, s * np.eye(rr), atol=1e-10 * max(abs(s), 1e-300))
            if r < 0:
                assert abs(s.imag) <= 1e-12 * max(abs(s), 1e-300)
        mask[r0:r0 + rr, c0:c0 + cc] = True
        r0, c0 = r0 + rr, c0 + cc
    assert not np.any(d[~mask])


def two_full_block_mu(M, blk):
    """min over d of sigma_max(diag(d I, I) M diag(I / d, I)) for two full
    blocks blk = [[r1, c1], [r2, c2]]: mu itself (Doyle 1982)."""
    (r1, c1), _ = blk
    n, m = M.shape

    def f(t):
        dl = np.r_[np.full(c1, np.exp(t)), np.ones(n - c1)]
        dr = np.r_[np.full(r1, np.exp(-t)), np.ones(m - r1)]
        return np.linalg.norm(dl[:, None] * M * dr[None, :], 2)

    return scipy.optimize.minimize_scalar(f, bounds=(-40, 40), method="bounded",
                                          options=dict(xatol=1e-12)).fun


def brute_real_mu_2x2(M):
    """Real mu of a real 2x2 M with two real scalars: 1 / min max(|d1|, |d2|)
    over det(I - M diag(d1, d2)) = 1 - a d1 - b d2 + c d1 d2 = 0. On the
    zero set d2 = (1 - a d1) / (b - c d1): minimise max(|d1|, |d2|) over d1
    on a dense grid, polished by a bounded search, and the two axes."""
    a, b, c = M[0, 0], M[1, 1], np.linalg.det(M)
    best = np.inf
    for d in (1 / a if a else np.inf, 1 / b if b else np.inf):
        best = min(best, abs(d))      # one scalar alone closes the loop
    h = lambda t: max(abs(t), abs((1 - a * t) / (b - c * t)) if b != c * t else np.inf)
    ts = np.concatenate([-np.geomspace(1e-4, 1e4, 20001), np.geomspace(1e-4, 1e4, 20001)])
    with np.errstate(divide="ignore", invalid="ignore"):
        vals = np.maximum(np.abs(ts), np.abs((1 - a * ts) / (b - c * ts)))
    k = int(np.nanargmin(vals))
    lo, hi = sorted((ts[max(k - 1, 0)], ts[min(k + 1, ts.size - 1)]))
    r = scipy.optimize.minimize_scalar(h, bounds=(lo, hi), method="bounded",
                                       options=dict(xatol=1e-14))
    best = min(best, vals[k], r.fun)
    return 0.0 if not np.isfinite(best) else 1.0 / best


@SETTINGS
@given(seed=st.integers(0, 2 ** 32 - 1), which=st.integers(0, len(STRUCTURES) - 1),
       scale=st.sampled_from([1e-3, 1.0, 1e3]))
def test_mussv_properties(seed, which, scale):
    blk = STRUCTURES[which]
    rng = np.random.default_rng(seed)
    n, m = sizes(blk)
    real_only = all(r < 0 for r, c in blk)
    M = (rng.standard_normal((n, m)) if real_only else crandn(rng, n, m)) * scale
    res = mussv(M, blk)
    check_certificates(M, blk, res)
    up, lo = res.upper, res.lower
    if blk == [[2, 2]]:
        assert up == pytest.approx(np.linalg.norm(M, 2), rel=EXACT_TOL)
        assert lo == pytest.approx(up, rel=EXACT_TOL)
    elif blk == [[3, 0]]:
        rho = np.max(np.abs(np.linalg.eigvals(M)))
        assert lo == pytest.approx(rho, rel=EXACT_TOL)
        assert up >= rho * (1 - 1e-12)
    elif len(blk) == 2 and all(c > 0 for r, c in blk):
        exact = two_full_block_mu(M, blk)
        assert up == pytest.approx(exact, rel=EXACT_TOL)
        assert lo == pytest.approx(exact, rel=1e-6)
    elif real_only:
        exact = brute_real_mu_2x2(M)
        assert lo <= exact * (1 + 1e-6) and up >= exact * (1 - 1e-6)
        assert lo == pytest.approx(exact, rel=1e-5)     # real M: exact corners


# ---------------------------------------------------------------------------
# against SLICOT ab13md, on a seeded batch

AB13MD_BLKS = [[[1, 1], [2, 2]], [[1, 1], [1, 1], [1, 1]], [[2, 2], [1, 1], [1, 1]],
               [[-1, 0], [2, 2]], [[-1, 0], [-1, 0], [1, 1]]]
AB13MD_PER_STRUCTURE = 8

_AB13MD = """
import sys, numpy as np, slycot
d = np.load(sys.argv[1])
out = {}
for key in d.files:
    if key.startswith("M"):
        i = key[1:]
        out["u" + i] = np.array([slycot.ab13md(M, d["nb" + i], d["it" + i])[0] for M in d[key]])
np.savez(sys.argv[2], **out)
"""


@pytest.fixture(scope="module")
def ab13md_cases(tmp_path_factory):
    rng = np.random.default_rng(20261219)
    arrays, mats = {}, {}
    for i, blk in enumerate(AB13MD_BLKS):
        n, _ = sizes(blk)
        mats[i] = crandn(rng, AB13MD_PER_STRUCTURE, n, n)
        arrays[f"M{i}"] = mats[i]
        arrays[f"nb{i}"] = np.array([abs(r) for r, c in blk])
        arrays[f"it{i}"] = np.array([1 if r < 0 else 2 for r, c in blk])
    tmp = tmp_path_factory.mktemp("ab13md_props")
    np.savez(tmp / "in.npz", **arrays)
    subprocess.run([sys.executable, "-c", _AB13MD, str(tmp / "in.npz"), str(tmp / "out.npz")],
                   check=True, timeout=300)
    out = np.load(tmp / "out.npz")
    return {i: (mats[i], out[f"u{i}"]) for i in mats}


@pytest.mark.parametrize("i", range(len(AB13MD_BLKS)), ids=[str(b) for b in AB13MD_BLKS])
def test_mussv_upper_bound_against_ab13md(i, ab13md_cases):
    blk = AB13MD_BLKS[i]
    Ms, ab = ab13md_cases[i]
    res = mussv(Ms, blk)
    rel = (res.upper - ab) / np.maximum(ab, 1e-300)
    assert np.all(rel <= AB13MD_TOL), rel
    if not any(r < 0 for r, c in blk):
        assert np.all(rel >= -AB13MD_TOL), rel       # complex: the same optimum
    for M, k in zip(Ms, range(len(Ms))):
        one = mussv(M, blk)
        check_certificates(M, blk, one)


# ---------------------------------------------------------------------------
# dkiter: 100 small DK problems

DK_CASES = 100
DK_OMEGA = np.logspace(-2, 2, 16)
DK_DENSE = np.logspace(-2, 2, 61)
# The refined peak is a local search: on a flat ridge with two maxima the
# grid does not separate (seen: 4.5e-6 apart, relative) it may take the lower
# one; a missed resonance would be off by far more.
DENSE_TOL = 2e-5


def dk_problem(seed):
    """A random 2-state plant with one measurement and one control, one 1x1
    uncertainty block and a 1x1 or 1x2 performance block (two full blocks:
    mu is the D-scale bound, computable independently)."""
    rng = np.random.default_rng([12, 2026, seed])
    perf_in = 1 + seed % 2
    nw, nz = 1 + perf_in, 2
    # rightmost pole at -(0.05 + U[0, 1)); its D is drawn and replaced below
    G = random_stable_ss(rng, 2, nz + 1, nw + 1, margin=0.05, random_margin=True,
                         d_scale=0.0)
    A, B, C = G.A, G.B, G.C
    D = np.zeros((nz + 1, nw + 1))
    D[:nz, nw] = rng.standard_normal(nz) + np.sign(rng.standard_normal(nz))  # D12 full rank
    D[nz, :nw] = rng.standard_normal(nw) + 0.5                                 # D21 full rank
    return control.ss(A, B, C, D), [[1, 1], [perf_in, 1]]


def frequency_response(sys, w):
    return np.array([sys.C @ np.linalg.solve(1j * x * np.eye(sys.nstates) - sys.A, sys.B)
                     + sys.D for x in np.atleast_1d(w)])


@pytest.fixture(scope="module")
def dk_results():
    out = []
    for seed in range(DK_CASES):
        P, blk = dk_problem(seed)
        # every third problem runs a second (D-scaled) design
        res = dkiter(P, 1, 1, blk, DK_OMEGA, iterations=1 + (seed % 3 == 0), order=1)
        out.append((seed, P, blk, res))
    return out


def test_dkiter_closed_loops_are_stable_lfts(dk_results):
    for seed, P, blk, res in dk_results:
        assert np.max(np.linalg.eigvals(res.CL.A).real) < 0, seed
        w = DK_OMEGA[::5]
        Pj, Kj = frequency_response(P, w), frequency_response(res.K, w)
        nz, nw = P.noutputs - 1, P.ninputs - 1
        lft = (Pj[:, :nz, :nw] + Pj[:, :nz, nw:] @ Kj
               @ np.linalg.solve(np.eye(1) - Pj[:, nz:, nw:] @ Kj, Pj[:, nz:, :nw]))
        np.testing.assert_allclose(frequency_response(res.CL, w), lft, rtol=1e-7,
                                   atol=1e-9 * np.abs(lft).max(), err_msg=str(seed))


def test_dkiter_refined_peaks_are_exact_and_above_the_dense_grid(dk_results):
    for seed, P, blk, res in dk_results:
        peaks = [h.mu_peak for h in res.history]
        assert res.best_iteration == int(np.argmin(peaks)) + 1, seed
        assert res.mu_peak == min(peaks)
        dense = mussv(res.CL, blk, DK_DENSE).upper
        assert res.mu_peak >= dense.max() * (1 - DENSE_TOL), (seed, res.mu_peak, dense.max())
        assert res.mu_peak >= res.peak.grid_upper
        M = frequency_response(res.CL, res.mu_peak_frequency)[0]
        assert res.mu_peak == pytest.approx(two_full_block_mu(M, blk), rel=1e-6), seed
