"""Tests of fourdof_edu.reduce (balanced truncation, unstable part kept).

References, all independent of the code under test:

* SLICOT ``ab09ad`` (stable systems) and ``ab09md`` (stable part of an
  unstable system), both with ``job='B'`` (square-root balanced truncation)
  and ``dico='C'``; ``ab13dd`` through ``control.linfnorm`` for the
  H-infinity norm of errors;
* textbook values: the Hankel singular values of ``k/(s+a)`` and of
  ``1/((s+1)(s+2))``, the Gramians of a balanced realisation, the error
  bound ``2 sum(discarded)``, which is attained when one state is removed;
* frequency responses evaluated directly, ``C (jwI - A)^-1 B + D`` by
  ``numpy.linalg.solve``, on dense grids.

How precisely two codes can agree is limited by the problem, not by the
codes. Rounding the data of a system to double precision (a relative
change of ~eps in each entry of A, B, C) moves its Hankel singular values
by about ``1e-13`` to ``1e-12 sigma_1`` for the random systems here
(cond(A) ~ 1e3), by ``1e-6`` relative for a dense stiff matrix and by up to
``1e-4`` relative for the small values of the DK controller. No code can
be closer to the exact values than that. So the Hankel singular values are
compared, for every value above ``1e-10 sigma_1``, to ``1e-8`` relative or
to 10 times the spread of SLICOT's own answers under such perturbations,
whichever is larger; the tests also check that the values the problem does
determine to ``1e-8`` (on the random systems here, every value above
``5e-9 sigma_1``) agree to ``1e-8`` relative.

``slycot.ab09ad`` with ``job='N'`` (balancing-free) corrupts the heap in
slycot 0.7.1 (a segmentation fault at garbage collection, reproducible), so
it is never called.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
import control

from conftest import mix, modal_a, random_modal_stable_ss

from fourdof_edu.norms import hinfnorm
from fourdof_edu.reduce import (ReductionResult, ReductionWarning, balred,
                                balred_info,
                                hankel_singular_values, reduction_error,
                                stable_unstable_split)

EPS = np.finfo(float).eps


# ---------------------------------------------------------------------------
# test systems, direct evaluation and the SLICOT references
# ---------------------------------------------------------------------------

def stiff_cascade(seed, n=30, m=3, p=2):
    """30 states, poles from 1e-6 to 1e5 rad/s, in the graded structure of
    an interconnection: each block of states is driven by the blocks just
    before it, with entries that scale with the speeds of the states
    involved (as in a sysic model of fast and slow weights in series).

    Poles below 1e-3 rad/s are real, so that every real part is at least
    1e-6 in size: well above the integrator tolerance of reduce
    (1e-12 ||A||, about 2e-7 here), so the stable/unstable split is the same
    as SLICOT's.
    """
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    speed, block = np.zeros(n), np.zeros(n, dtype=int)
    mags = np.sort(10 ** rng.uniform(-6, 5, n))[::-1]
    mags[0], mags[-1] = 1e5, 1e-6
    i = 0
    while i < n:
        w0 = mags[i]
        if i + 1 < n and w0 > 1e-3 and rng.random() < 0.4:
            z = 10 ** rng.uniform(-2, 0)
            re, im = -z * w0, w0 * np.sqrt(1 - z * z)
            A[i:i + 2, i:i + 2] = [[re, im], [-im, re]]
            speed[i:i + 2], block[i:i + 2] = w0, i
            i += 2
        else:
            A[i, i], speed[i], block[i] = -w0, w0, i
            i += 1
    g = np.sqrt(speed)
    L = np.tril(rng.standard_normal((n, n)), -1) * np.outer(g, g)
    far = np.subtract.outer(np.arange(n), np.arange(n)) > 3
    L[far | (block[:, None] == block[None, :])] = 0.0
    return control.ss(A + L, rng.standard_normal((n, m)) * g[:, None],
                      rng.standard_normal((p, n)) * g[None, :],
                      rng.standard_normal((p, m)))


def response(sys, w):
    """G(jw) for each w, (N, p, m), by a dense solve on the realisation."""
    w = np.asarray(w, dtype=float)
    n = sys.nstates
    if n == 0:
        return np.broadcast_to(sys.D.astype(complex), (w.size,) + sys.D.shape)
    M = 1j * w[:, None, None] * np.eye(n) - sys.A
    return sys.C @ np.linalg.solve(M, sys.B) + sys.D


def slicot_hsv(G, equil="N"):
    """All Hankel singular values of a stable system, by ab09ad."""
    slycot = pytest.importorskip("slycot")      # the oracle, imported lazily
    n, m, p = G.nstates, G.ninputs, G.noutputs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # "nr set to the minimal order"
        return slycot.ab09ad("C", "B", equil, n, m, p, G.A, G.B, G.C,
                             nr=n, tol=0.0)[-1]


def slicot_balred(G, r, equil="N"):
    """Square-root balanced truncation of a stable system by ab09ad."""
    slycot = pytest.importorskip("slycot")      # the oracle, imported lazily
    n, m, p = G.nstates, G.ninputs, G.noutputs
    nr, Ar, Br, Cr, _ = slycot.ab09ad("C", "B", equil, n, m, p, G.A, G.B,
                                      G.C, nr=r, tol=0.0)
    assert nr == r
    return control.ss(Ar, Br, Cr, G.D)


def slicot_md(G, r, alpha, equil="N"):
    """ab09md: truncation of the alpha-stable part, the rest kept.

    Returns the reduced system, the number of stable states and their
    Hankel singular values.
    """
    slycot = pytest.importorskip("slycot")
    n, m, p = G.nstates, G.ninputs, G.noutputs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nr, Ar, Br, Cr, ns, hsv = slycot.ab09md(
            "C", "B", equil, n, m, p, G.A, G.B, G.C, alpha=alpha, nr=r,
            tol=0.0)
    return control.ss(Ar, Br, Cr, G.D), ns, hsv[:ns]


def perturbed(G, rng, size=2 * EPS):
    """G with every entry of A, B, C changed by a relative ~eps, as rounding
    the data to double precision does."""
    def p(X):
        return X * (1 + size * rng.standard_normal(X.shape))
    return control.ss(p(G.A), p(G.B), p(G.C), G.D)


def assert_hsv_close(ours, G, reference, perturbations=3, spread=None):
    """Our Hankel singular values equal SLICOT's on every value above
    1e-10 sigma_1, to 1e-8 relative or to 10 times the spread of SLICOT's
    own answers when the data are perturbed at rounding level (whichever
    is larger; n eps sigma_1 at least). Returns the spread.

    ``reference(G)`` returns SLICOT's values. The spread is what the
    problem allows: no code can be closer to the exact values of the
    rounded data than the values move under that rounding.
    """
    ref = reference(G)
    assert ours.shape == ref.shape
    rng = np.random.default_rng(0)
    measured = np.max([np.abs(reference(perturbed(G, rng)) - ref)
                       for _ in range(perturbations)], axis=0)
    # ``spread``: a further, caller-measured disagreement of the reference
    # with itself (e.g. SLICOT with and without its own equilibration)
    spread = measured if spread is None else np.maximum(measured, spread)
    big = ref > 1e-10 * ref[0]
    tol = np.maximum(1e-8 * ref, np.maximum(10 * spread,
                                            G.nstates * EPS * ref[0]))
    assert np.all(np.abs(ours - ref)[big] <= tol[big]), (
        np.max((np.abs(ours - ref) / tol)[big]))
    return spread


RANDOM_CASES = [dict(seed=100 + k, n=n, p=p, m=m)
                for k, (n, p, m) in enumerate(
                    [(1, 1, 1), (2, 1, 1), (3, 2, 1), (6, 1, 2), (10, 3, 2),
                     (12, 2, 2), (20, 1, 1), (30, 3, 2), (40, 2, 3),
                     (60, 3, 2), (8, 5, 4), (15, 1, 6)])]


# ---------------------------------------------------------------------------
# slycot stays a test dependency
# ---------------------------------------------------------------------------

# slycot-free: tests/test_layers.py (no module imports slycot; balred and
# hankel_singular_values run with slycot unimportable).


# ---------------------------------------------------------------------------
# Hankel singular values
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("case", RANDOM_CASES,
                         ids=lambda c: f"n{c['n']}-{c['p']}x{c['m']}")
def test_hsv_match_slicot_ab09ad(case):
    G = random_modal_stable_ss(**case)
    hsv = hankel_singular_values(G)
    spread = assert_hsv_close(hsv, G, slicot_hsv)
    # ab09ad with its own equilibration gives the same values
    assert_hsv_close(hsv, G, lambda g: slicot_hsv(g, "S"))
    # the values that the problem determines to 1e-8 or better (here: all
    # above 1e-7 sigma_1, and 204 of the 207 values of these cases) agree
    # to 1e-8 relative
    ref = slicot_hsv(G)
    sharp = 10 * spread <= 1e-8 * ref
    assert np.all(sharp[ref > 1e-7 * ref[0]])
    np.testing.assert_allclose(hsv[sharp], ref[sharp], rtol=1e-8)


def test_hsv_slicot_comparison_reaches_small_values():
    """The comparison above covers values down to well below 1e-8 sigma_1."""
    smallest = min((lambda h: h[-1] / h[0])(slicot_hsv(random_modal_stable_ss(**c)))
                   for c in RANDOM_CASES if c["n"] >= 30)
    assert smallest < 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_hsv_are_the_square_roots_of_the_eigenvalues_of_PQ(seed):
    """Textbook definition, with Gramians from scipy (large values only:
    forming P and Q explicitly loses the small ones)."""
    import scipy.linalg
    G = random_modal_stable_ss(seed, 8, 2, 3)
    P = scipy.linalg.solve_continuous_lyapunov(G.A, -G.B @ G.B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(G.A.T, -G.C.T @ G.C)
    ref = np.sort(np.sqrt(np.abs(np.linalg.eigvals(P @ Q))))[::-1]
    ours = hankel_singular_values(G)
    big = ref > 1e-3 * ref[0]
    np.testing.assert_allclose(ours[big], ref[big], rtol=1e-8)


def test_hsv_textbook_values():
    # k/(s+a): P = b^2/(2a), Q = c^2/(2a), sigma = |k|/(2a)
    for k, a in [(1.0, 1.0), (3.0, 0.5), (-2.0, 1e4), (1e-3, 1e-5)]:
        np.testing.assert_allclose(
            hankel_singular_values(control.tf([k], [1, a])), [abs(k) / (2 * a)],
            rtol=1e-13)
    # 1/((s+1)(s+2)): sigma_1 - sigma_2 = 1/4, sigma_1 sigma_2 = 1/72
    np.testing.assert_allclose(
        hankel_singular_values(control.tf([1], [1, 3, 2])),
        [(17 ** 0.5 + 3) / 24, (17 ** 0.5 - 3) / 24], rtol=1e-13)


def test_hsv_are_invariant_under_similarity_and_ignore_d():
    G = random_modal_stable_ss(7, 9, 2, 2)
    rng = np.random.default_rng(0)
    T = rng.standard_normal((9, 9)) + 3 * np.eye(9)
    G2 = control.ss(np.linalg.solve(T, G.A @ T), np.linalg.solve(T, G.B),
                    G.C @ T, 5 * G.D)
    np.testing.assert_allclose(hankel_singular_values(G2),
                               hankel_singular_values(G), rtol=1e-9)


def test_hsv_of_the_stable_part_only():
    """An unstable system: the values of its stable part, as ab09md reports."""
    rng = np.random.default_rng(3)
    A = mix(rng, np.diag([-1.0, -2.0, -5.0, -10.0, -20.0, 0.5, 3.0]))
    G = control.ss(A, rng.standard_normal((7, 2)), rng.standard_normal((2, 7)),
                   0.0)
    _, ns, _ = slicot_md(G, 7, alpha=0.0)
    assert ns == 5
    assert_hsv_close(hankel_singular_values(G), G,
                     lambda g: slicot_md(g, 7, alpha=0.0)[2])


def test_hsv_empty_for_unstable_only_and_static_systems():
    assert hankel_singular_values(control.tf([1], [1, -1])).shape == (0,)
    assert hankel_singular_values(control.tf([1], [1, 0, 0])).shape == (0,)
    assert hankel_singular_values(2.0).shape == (0,)


def test_hsv_of_uncontrollable_mode_is_zero():
    G = random_modal_stable_ss(5, 6, 2, 2)
    A = np.block([[G.A, np.zeros((6, 1))], [np.zeros((1, 6)), -3.0]])
    B = np.vstack([G.B, np.zeros((1, 2))])             # mode -3 not driven
    C = np.hstack([G.C, np.ones((2, 1))])
    hsv = hankel_singular_values(control.ss(A, B, C, G.D))
    assert hsv.shape == (7,)
    assert hsv[-1] <= 10 * 7 * EPS * hsv[0]
    np.testing.assert_allclose(hsv[:6], hankel_singular_values(G), rtol=1e-9)


# ---------------------------------------------------------------------------
# the stable/unstable split
# ---------------------------------------------------------------------------

def integrator_and_unstable(seed, n_stable=8):
    """Stable modes, an integrator and a pole at +1, mixed by a similarity."""
    rng = np.random.default_rng(seed)
    A0 = modal_a(rng, n_stable, -1, 2)
    A0 = np.block([[A0, np.zeros((n_stable, 2))],
                   [np.zeros((2, n_stable)), np.diag([0.0, 1.0])]])
    n = n_stable + 2
    T = rng.standard_normal((n, n))
    B0, C0 = rng.standard_normal((n, 2)), rng.standard_normal((3, n))
    G = control.ss(np.linalg.solve(T, A0 @ T), np.linalg.solve(T, B0), C0 @ T,
                   rng.standard_normal((3, 2)))
    # the unstable part, exactly, from the block-diagonal coordinates
    Gu = control.ss(np.diag([0.0, 1.0]), B0[n_stable:], C0[:, n_stable:], 0.0)
    return G, Gu


def test_split_sums_to_the_system_and_sorts_the_poles():
    G, Gu_exact = integrator_and_unstable(1)
    Gs, Gu = stable_unstable_split(G)
    assert (Gs.nstates, Gu.nstates) == (8, 2)
    assert np.all(Gs.poles().real < 0)
    np.testing.assert_allclose(np.sort(Gu.poles().real), [0.0, 1.0], atol=1e-12)
    np.testing.assert_array_equal(Gs.D, G.D)
    np.testing.assert_array_equal(Gu.D, np.zeros_like(G.D))
    w = np.logspace(-3, 3, 400)
    full = response(G, w)
    np.testing.assert_allclose(response(Gs, w) + response(Gu, w), full,
                               rtol=1e-9, atol=1e-9 * np.abs(full).max())
    # the unstable part is the exact one, known from the block coordinates
    np.testing.assert_allclose(response(Gu, w), response(Gu_exact, w),
                               rtol=1e-9)


@pytest.mark.parametrize("chain", [2, 3])
def test_integrator_chain_is_kept_whole(chain):
    """Rounding splits the double pole at 0 into about +-1e-8 (a triple
    one into three poles ~1e-5 around 0): all of them must go to Gu, or the
    Gramian of a "stable" piece is huge and the split ill-conditioned."""
    found_torn = False
    n = 6 + chain
    for seed in range(6):
        rng = np.random.default_rng(seed)
        A0 = np.zeros((n, n))
        A0[:6, :6] = modal_a(rng, 6, -1, 1)
        for k in range(6, n - 1):
            A0[k, k + 1] = 1.0                      # a Jordan block at 0
        T = rng.standard_normal((n, n)) + 2 * np.eye(n)
        A = np.linalg.solve(T, A0 @ T)
        B0, C0 = rng.standard_normal((n, 1)), rng.standard_normal((1, n))
        G = control.ss(A, np.linalg.solve(T, B0), C0 @ T, 0.0)
        ev = np.linalg.eigvals(A)
        found_torn |= np.min(ev.real[np.abs(ev) < 1e-3]) < -1e-12 * np.abs(
            A).sum(axis=0).max()
        Gs, Gu = stable_unstable_split(G)
        assert Gu.nstates == chain
        exact = control.ss(A0[6:, 6:], B0[6:], C0[:, 6:], 0.0)
        w = np.logspace(-1, 2, 50)
        np.testing.assert_allclose(response(Gu, w), response(exact, w),
                                   rtol=1e-5)
        assert balred_info(G, chain + 2).n_unstable == chain
    # on some seeds the first rule alone would have put a piece in Gs
    assert found_torn


def test_near_zero_pole_counts_as_integrating():
    """Next to a pole at -1e5, a pole at -1e-9 cannot be told from an
    integrator (|Re p| < 1e-12 ||A||): it is kept. With rtol=0 the split
    is SLICOT's strict Re p < 0."""
    rng = np.random.default_rng(4)
    poles = [-1e5, -3e3, -50.0, -2.0, -0.1, -1e-9]
    A = mix(rng, np.diag(poles))
    G = control.ss(A, rng.standard_normal((6, 2)), rng.standard_normal((2, 6)),
                   0.0)
    Gs, Gu = stable_unstable_split(G)
    assert Gu.nstates == 1 and abs(Gu.poles()[0]) < 1e-6
    Gs0, Gu0 = stable_unstable_split(G, rtol=0.0)
    assert Gu0.nstates == 0 and Gs0.nstates == 6
    assert balred_info(G, 3).n_unstable == 1
    with pytest.raises(ValueError, match="Parameter order is 0 but sys has 1 unstable or integrating poles"):
        balred_info(G, 0)


def test_split_of_stable_and_of_unstable_systems():
    G = random_modal_stable_ss(2, 5, 2, 2)
    Gs, Gu = stable_unstable_split(G)
    assert (Gs.nstates, Gu.nstates) == (5, 0)
    Gs, Gu = stable_unstable_split(control.tf([1], [1, -1, 2]))
    assert (Gs.nstates, Gu.nstates) == (0, 2)
    Gs, Gu = stable_unstable_split(3.0)
    assert (Gs.nstates, Gu.nstates) == (0, 0) and Gs.D[0, 0] == 3.0


# ---------------------------------------------------------------------------
# truncation: against SLICOT
# ---------------------------------------------------------------------------

def orders_with_a_gap(hsv, gap=1.05):
    """Orders r whose truncation is well defined: sigma_r > 1.05 sigma_{r+1}
    (with equal values the kept subspace, and so the reduced system, is not
    unique)."""
    return [r for r in range(1, hsv.size) if hsv[r - 1] > gap * hsv[r]]


@pytest.mark.parametrize("case", RANDOM_CASES[2:10],
                         ids=lambda c: f"n{c['n']}-{c['p']}x{c['m']}")
def test_reduced_response_matches_slicot_ab09ad(case):
    """Two balanced truncations of one system are one system: the kept
    subspace is determined to about eps cond / relative gap; measured
    differences are below 1e-12 ||G||, the tolerance is 1e-10 ||G||."""
    G = random_modal_stable_ss(**case)
    w = np.logspace(-3, 4, 1500)
    scale = np.abs(response(G, w)).max()
    hsv = hankel_singular_values(G)
    orders = orders_with_a_gap(hsv)
    assert orders
    for r in orders[:: max(1, len(orders) // 4)]:
        ours = balred_info(G, r)
        assert ours.order == r and ours.system.nstates == r
        ref = slicot_balred(G, r)
        diff = np.abs(response(ours.system, w) - response(ref, w)).max()
        assert diff <= 1e-10 * scale, (r, diff / scale)


@pytest.mark.parametrize("seed", range(3))
def test_stiff_cascade_matches_slicot(seed):
    """Poles from 1e-6 to 1e5 rad/s: ab09ad and ours agree to 1e-8 on the
    Hankel singular values (measured: 6e-13 relative) and on the reduced
    response (measured: 1.3e-10 of the peak gain)."""
    G = stiff_cascade(seed)
    poles = np.abs(G.poles())
    assert poles.min() == pytest.approx(1e-6) and poles.max() == pytest.approx(1e5)
    hsv = hankel_singular_values(G)
    for equil in "NS":
        spread = assert_hsv_close(hsv, G, lambda g: slicot_hsv(g, equil))
        # the graded structure determines every value to far below 1e-8
        assert np.all(10 * spread <= 1e-8 * slicot_hsv(G, equil))
    w = np.logspace(-8, 7, 2000)
    scale = np.abs(response(G, w)).max()
    for r in orders_with_a_gap(hsv)[::4]:
        ours = balred_info(G, r).system
        ref = slicot_balred(G, r, "S")
        diff = np.abs(response(ours, w) - response(ref, w)).max()
        assert diff <= 1e-8 * scale, (r, diff / scale)


def test_dense_stiff_system_agrees_with_slicot_to_its_own_sensitivity():
    """Poles from 1e-6 to 1e5 mixed by a dense similarity: the entries of A
    (||A|| ~ 1e4) then fix the slow poles only to ~eps ||A||, and the Hankel
    singular values move by ~1e-6 when A is perturbed at rounding level,
    in SLICOT as in ours. We must agree with SLICOT to within 10 times the
    spread of SLICOT's own answers over such perturbations."""
    rng = np.random.default_rng(5)
    A = mix(rng, modal_a(rng, 30, -6, 5, complex_above=1e-3))
    G = control.ss(A, rng.standard_normal((30, 2)), rng.standard_normal((3, 30)),
                   0.0)
    spread = assert_hsv_close(hankel_singular_values(G), G,
                              lambda g: slicot_hsv(g, "S"), perturbations=4)
    ref = slicot_hsv(G, "S")
    assert np.max(spread / ref) > 1e-7       # the problem is ill-determined


# ---------------------------------------------------------------------------
# truncation: error bound and identities
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("case", RANDOM_CASES[1:9],
                         ids=lambda c: f"n{c['n']}-{c['p']}x{c['m']}")
def test_error_bound_holds_and_reduction_error_matches_slicot_ab13dd(case):
    """For every order: ||G - G_r||_inf <= 2 sum(discarded), with the norm
    from SLICOT ab13dd; and reduction_error (fourdof_edu.norms.hinfnorm on
    the stable parts) agrees with that ab13dd norm of the full difference.

    (One test for both: each needs the same reductions and the same ab13dd
    norms, which are most of the time.) The bound's slack is 1e-8 relative
    plus the absolute accuracy of any Hankel singular value or norm,
    10 n eps sigma_1 (the bound is attained for r = n - 1, see below, so
    rounding decides which side it falls on)."""
    G = random_modal_stable_ss(**case)
    n = case["n"]
    for r in range(n):
        res = balred_info(G, r)
        assert res.error_bound == pytest.approx(2 * res.hsv[r:].sum(), rel=1e-14)
        np.testing.assert_array_equal(res.discarded, res.hsv[r:])
        # ab13dd at its default tol=1e-10 was seen 2e-8 below the norm (n40,
        # r = 34: 6.691266795e-4 against 6.691266942e-4 at tol=1e-13, the
        # value sigma_max reaches on a dense grid), so ask it for more
        err = float(control.linfnorm(G - res.system, tol=1e-13)[0])
        assert err <= res.error_bound * (1 + 1e-8) + 10 * n * EPS * res.hsv[0]
        ours = reduction_error(G, res)
        if ours > err * (1 + 1e-8):
            # ab13dd below ours: seen with numpy 2.0.0, scipy 1.13.0 and
            # slycot 0.7.1 (n30, r = 22: 0.3886343 against 0.3887362; n40,
            # r = 34 after the compensated products: 6.691266788e-4 against
            # 6.691266942e-4, which sigma_max attains at our peak). Ours
            # is then right only if it is attained: sigma_max of the
            # difference, evaluated directly at our peak frequency, reaches
            # it (a lower bound on the norm that ab13dd's value is below)
            _, w_peak = hinfnorm(G - res.system)
            attained = reduction_error(G, res, omega=[w_peak])
            assert attained == pytest.approx(ours, rel=1e-8), (r, ours, attained, err)
            continue
        assert ours == pytest.approx(err, rel=1e-8, abs=10 * n * EPS * res.hsv[0]), r


@pytest.mark.parametrize("seed, n", [(1, 4), (2, 7), (3, 12)])
def test_error_bound_is_attained_when_one_state_is_removed(seed, n):
    """A known property of continuous-time balanced truncation: removing a
    single state (sigma_n simple) gives ||G - G_{n-1}||_inf = 2 sigma_n."""
    G = random_modal_stable_ss(seed, n, 2, 2)
    res = balred_info(G, n - 1)
    err = float(control.linfnorm(G - res.system)[0])
    assert err == pytest.approx(2 * res.hsv[-1], rel=1e-8,
                                abs=10 * n * EPS * res.hsv[0])


@pytest.mark.parametrize("case", RANDOM_CASES[:8],
                         ids=lambda c: f"n{c['n']}-{c['p']}x{c['m']}")
def test_full_order_gives_an_equivalent_balanced_system(case):
    import scipy.linalg
    G = random_modal_stable_ss(**case)
    n = case["n"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReductionWarning)    # G is minimal
        res = balred_info(G, n)
    assert res.order == n and res.error_bound == 0.0 and res.discarded.size == 0
    w = np.logspace(-3, 4, 600)
    full = response(G, w)
    np.testing.assert_allclose(response(res.system, w), full, rtol=1e-9,
                               atol=1e-10 * np.abs(full).max())
    # balanced: both Gramians equal diag(hsv)
    Gb = res.system
    P = scipy.linalg.solve_continuous_lyapunov(Gb.A, -Gb.B @ Gb.B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(Gb.A.T, -Gb.C.T @ Gb.C)
    for X in (P, Q):
        np.testing.assert_allclose(X, np.diag(res.hsv), rtol=0,
                                   atol=1e-9 * res.hsv[0])


@pytest.mark.parametrize("seed", range(3))
def test_truncating_a_balanced_system_keeps_its_leading_states(seed):
    """SLICOT's balanced realisation (ab09ad, nr = n): truncating it is
    taking the leading r states, and its Hankel singular values are the
    diagonal of its Gramians."""
    G = random_modal_stable_ss(seed, 10, 2, 2)
    Gb = slicot_balred(G, 10)
    np.testing.assert_allclose(hankel_singular_values(Gb),
                               hankel_singular_values(G), rtol=1e-9)
    w = np.logspace(-3, 4, 600)
    scale = np.abs(response(G, w)).max()
    for r in orders_with_a_gap(hankel_singular_values(Gb)):
        lead = control.ss(Gb.A[:r, :r], Gb.B[:r], Gb.C[:, :r], Gb.D)
        diff = np.abs(response(balred_info(Gb, r).system, w) - response(lead, w)).max()
        assert diff <= 1e-10 * scale


def test_non_minimal_system_gives_its_minimal_order_with_a_warning():
    G = random_modal_stable_ss(5, 6, 2, 2)
    A = np.block([[G.A, np.zeros((6, 1))], [np.zeros((1, 6)), -3.0]])
    B = np.vstack([G.B, np.zeros((1, 2))])             # mode -3 not driven
    C = np.hstack([G.C, np.ones((2, 1))])
    Gn = control.ss(A, B, C, G.D)
    with pytest.warns(ReductionWarning, match="only 6 states"):
        res = balred_info(Gn, 7)
    assert res.order == 6 and res.system.nstates == 6
    w = np.logspace(-3, 4, 300)
    np.testing.assert_allclose(response(res.system, w), response(G, w),
                               rtol=1e-8, atol=1e-9)


def test_reduced_system_is_stable_and_order_zero_is_the_feedthrough():
    G = random_modal_stable_ss(9, 12, 2, 3)
    for r in range(13):
        assert np.all(balred_info(G, r).system.poles().real < 0)
    res = balred_info(G, 0)
    assert res.system.nstates == 0
    np.testing.assert_array_equal(res.system.D, G.D)
    assert res.error_bound == pytest.approx(2 * hankel_singular_values(G).sum())


# ---------------------------------------------------------------------------
# unstable and integrating parts
# ---------------------------------------------------------------------------

def test_integrator_and_unstable_pole_are_kept():
    G, Gu_exact = integrator_and_unstable(2)
    n = G.nstates
    w = np.logspace(-3, 3, 500)
    for order in (2, 4, 6, 10):
        res = balred_info(G, order)
        assert res.n_unstable == 2 and res.order == order
        poles = res.system.poles()
        assert np.min(np.abs(poles)) < 1e-10                    # the integrator
        assert np.min(np.abs(poles - 1.0)) < 1e-10              # the pole at +1
        # the unstable part of the result is the unstable part of G
        _, Gu = stable_unstable_split(res.system)
        np.testing.assert_allclose(response(Gu, w), response(Gu_exact, w),
                                   rtol=1e-9)
        # the error bound holds for the stable parts (the absolute slack is
        # larger than for orthogonally mixed systems: the similarity that
        # hides the blocks has cond(T) ~ 1e2, and rounding grows with it)
        assert reduction_error(G, res) <= res.error_bound * (1 + 1e-8) + \
            1e-10 * res.hsv[0]


def test_unstable_system_matches_slicot_ab09md_like_with_like():
    """control.balred calls ab09md with alpha=0 for an unstable system, and
    order counts all states, as ours. Its split is "Re p < 0 is stable"; an
    integrator can come out at -1e-16 and then goes to the stable part.
    Like with like: ab09md with alpha = -1e-8 (between the integrator and
    the slowest stable pole, 0.1), which is where our split puts it."""
    G, _ = integrator_and_unstable(3)
    hsv = hankel_singular_values(G)
    w = np.logspace(-3, 3, 600)
    for order in [2 + r for r in orders_with_a_gap(hsv)]:
        ref, ns, _ = slicot_md(G, order, alpha=-1e-8)
        assert ns == 8
        assert_hsv_close(hsv, G, lambda g: slicot_md(g, order, -1e-8)[2])
        ours = balred_info(G, order).system
        full = response(G, w)
        diff = np.abs(response(ours, w) - response(ref, w)).max()
        assert diff <= 1e-9 * np.abs(full).max()


def test_control_balred_mishandles_integrators_and_ours_does_not(slycot):
    """What control.balred does with a system that has one integrator: on
    some seeds the integrator's computed real part is -1e-16, ab09ad then
    sees a stable system with a Hankel singular value of ~1e14 (or raises
    'not stable'). Ours counts the integrator as integrating every time."""
    outcomes = set()
    for seed in range(10):
        rng = np.random.default_rng(seed)
        A = np.linalg.solve(T := rng.standard_normal((7, 7)),
                            np.diag([-1.0, -2, -3, -4, -5, -6, 0]) @ T)
        G = control.ss(A, rng.standard_normal((7, 2)),
                       rng.standard_normal((2, 7)), 0.0)
        # control.balred takes its stable branch (ab09ad) when numpy finds
        # every real part negative, its ab09md branch (alpha=0) otherwise
        stable_branch = bool(np.all(np.linalg.eigvals(A).real < 0))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                control.balred(G, 4)
                if stable_branch:
                    big = slicot_hsv(G)[0] > 1e12
                    outcomes.add("hsv ~1e14" if big else "stable branch, ok")
        except slycot.exceptions.SlycotArithmeticError:
            outcomes.add("error")
        res = balred_info(G, 4)
        assert res.n_unstable == 1 and res.hsv.size == 6
        # like with like: SLICOT with the boundary moved off the integrator
        assert_hsv_close(res.hsv, G, lambda g: slicot_md(g, 7, -1e-8)[2])
    # these seeds show both failures of the strict split
    assert {"error", "hsv ~1e14"} <= outcomes


# ---------------------------------------------------------------------------
# a DK-iteration controller of the thesis (pendulum, section 6.2.1)
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def dk_controller():
    from fourdof_edu import designs
    d = designs.build("pendulum-input")
    return d.synthesize("dk").K_raw


def test_dk_controller_reduction(dk_controller):
    """The 22-state DK controller of the pendulum (poles from -1e5 to
    -4e-5 and one at +0.38). Its Hankel singular values span 17 decades.

    The realisation itself limits every comparison: cond(A) ~ 1e14, so its
    slow poles are fixed only to ~1e-6 relative by the entries of A, and
    SLICOT's output moves by up to ~1e-4 relative (small values) under
    rounding-level changes of A. Tolerances are 10 times those measured
    spreads; the response floor is how well SLICOT reproduces K with no
    truncation at all (measured ~1e-7 of the peak gain; ours ~8e-8)."""
    K = dk_controller
    n = K.nstates
    assert n == 22
    Gs, Gu = stable_unstable_split(K)
    assert Gu.nstates == 1 and 0.3 < Gu.poles()[0].real < 0.5
    hsv = hankel_singular_values(K)
    _, ns, _ = slicot_md(K, n, alpha=0.0, equil="S")
    assert ns == 21 and hsv.shape == (21,)
    # On this controller SLICOT's largest value moves by ~3e-6 relative
    # between its scaled and unscaled runs, more than under rounding-level
    # perturbations (~2e-7; measured after the DK-iteration changed in
    # e73a23f). The largest value is well conditioned for the explicit
    # Gramians of the stable part, an independent method, which ours
    # matches to 1e-8 (SLICOT 'S' is 2.7e-6 off, 'N' 4e-5).
    P = scipy.linalg.solve_continuous_lyapunov(Gs.A, -Gs.B @ Gs.B.T)
    Q = scipy.linalg.solve_continuous_lyapunov(Gs.A.T, -Gs.C.T @ Gs.C)
    top = np.sqrt(np.max(np.linalg.eigvals(P @ Q).real))
    assert hsv[0] == pytest.approx(top, rel=1e-7)
    between = np.abs(slicot_md(K, n, 0.0, "N")[2] - slicot_md(K, n, 0.0, "S")[2])
    assert_hsv_close(hsv, K, lambda g: slicot_md(g, n, 0.0, "S")[2],
                     perturbations=4, spread=between)

    w = np.logspace(-7, 7, 1500)
    full = response(K, w)
    peak = np.abs(full).max()
    floor = np.abs(response(slicot_md(K, n, 0.0, "S")[0], w) - full).max()
    assert floor < 1e-6 * peak
    # SLICOT's truncations carry the error of its largest Hankel singular
    # value (relative to the explicit Gramians, above): measured, its reduced
    # responses all sit ~142 (2.7e-6 of the peak gain) from ours, at every
    # order, and at orders 16 and 19 its error exceeds the bound 2 sum(
    # discarded) by that much while ours keeps it.
    slicot_rel = abs(slicot_md(K, n, 0.0, "S")[2][0] - top) / top
    for order in (4, 8, 12, 16, 19):
        res = balred_info(K, order)
        assert res.order == order and res.n_unstable == 1
        ref_sys = slicot_md(K, order, 0.0, "S")[0]
        diff = np.abs(response(res.system, w) - response(ref_sys, w)).max()
        assert diff <= 10 * floor + 5 * slicot_rel * peak, (order, diff)
        # the bound, up to the accuracy of the realisation
        assert reduction_error(K, res) <= res.error_bound + 10 * floor


# ---------------------------------------------------------------------------
# reduction_error
# ---------------------------------------------------------------------------

def test_reduction_error_on_a_grid_is_a_lower_bound_close_to_the_norm():
    G = random_modal_stable_ss(11, 10, 2, 2)
    res = balred_info(G, 4)
    norm = reduction_error(G, res)
    # the grid holds the peak frequency found by ab13dd
    w_peak = float(control.linfnorm(G - res.system)[1])
    w = np.sort(np.concatenate([np.logspace(-3, 4, 4000), [w_peak]]))
    on_grid = reduction_error(G, res.system, omega=w)
    direct = np.linalg.svd(response(G, w) - response(res.system, w),
                           compute_uv=False)[:, 0].max()
    assert on_grid == pytest.approx(direct, rel=1e-9)
    assert on_grid == pytest.approx(norm, rel=1e-8)
    # without the peak the grid value is a lower bound
    coarse = reduction_error(G, res, omega=np.logspace(-3, 4, 300))
    assert coarse <= norm * (1 + 1e-10)


def test_reduction_error_cancels_the_integrator_exactly():
    """Near w = 0 the integrator makes G(jw) ~ 1e6 at w = 1e-6; evaluated
    directly, G - G_r would lose six digits there. On the stable parts it
    does not."""
    G, _ = integrator_and_unstable(4)
    res = balred_info(G, 6)
    w = np.logspace(-6, 3, 500)
    on_grid = reduction_error(G, res, omega=w)
    Gs, _ = stable_unstable_split(G)
    Grs, _ = stable_unstable_split(res.system)
    ref = np.linalg.svd(response(Gs, w) - response(Grs, w),
                        compute_uv=False)[:, 0].max()
    assert on_grid == pytest.approx(ref, rel=1e-8)
    assert on_grid <= reduction_error(G, res) * (1 + 1e-10)


def test_reduction_error_of_different_unstable_parts_is_infinite():
    G = control.tf([1], [1, 0]) + control.tf([2], [1, 2])
    assert reduction_error(G, control.tf([1], [1, 0])) == pytest.approx(1.0)
    assert reduction_error(G, control.tf([1], [1, 1])) == np.inf
    assert reduction_error(G, control.tf([1.1], [1, 0])) == np.inf
    # with a grid: the peak of the difference evaluated directly
    w = np.array([1.0, 10.0])
    ref = np.abs(response(control.ss(G), w) - response(
        control.ss(control.tf([1], [1, 1])), w)).max()
    assert reduction_error(G, control.tf([1], [1, 1]), omega=w) == \
        pytest.approx(ref, rel=1e-12)


def test_reduction_error_of_identical_systems_is_zero():
    G = random_modal_stable_ss(12, 5, 1, 1)
    assert reduction_error(G, G) <= 1e-12 * control.linfnorm(G)[0]


# ---------------------------------------------------------------------------
# results and input validation
# ---------------------------------------------------------------------------

def test_result_is_a_frozen_dataclass():
    res = balred_info(random_modal_stable_ss(1, 4, 1, 1), 2)
    assert isinstance(res, ReductionResult)
    assert isinstance(res.system, control.StateSpace)
    with pytest.raises(AttributeError):
        res.order = 3


def test_transfer_function_input():
    G = control.tf([1, 2], [1, 3, 3, 1])
    res = balred_info(G, 2)
    assert res.system.nstates == 2
    np.testing.assert_allclose(res.hsv, slicot_hsv(control.ss(G)), rtol=1e-9)


@pytest.mark.parametrize("order, kind, text", [
    (2.5, TypeError, "Parameter order should be an integer"),
    (2.0, TypeError, "use order=2"),
    ("2", TypeError, "Parameter order should be an integer"),
    (None, TypeError, "Parameter order should be an integer"),
    (True, TypeError, "Parameter order should be an integer"),
    (-1, ValueError, "Parameter order is -1 but should be between 0 and"),
    (5, ValueError, "Parameter order is 5 but should be between 0 and .* 4"),
])
def test_bad_order_is_rejected(order, kind, text):
    with pytest.raises(kind, match=text):
        balred_info(random_modal_stable_ss(1, 4, 1, 1), order)


def test_numpy_integer_order_is_accepted():
    assert balred_info(random_modal_stable_ss(1, 4, 1, 1), np.int64(2)).order == 2


def test_order_below_the_unstable_part_is_rejected():
    G, _ = integrator_and_unstable(1)
    with pytest.raises(ValueError, match=r"^Parameter order is \d+ but sys has 2 unstable or "
                       r"integrating poles \(at [^)]+\) that truncation must keep; ask for "
                       r"order >= 2\.$"):
        balred_info(G, 1)


@pytest.mark.parametrize("func", [
    hankel_singular_values, stable_unstable_split, lambda s: balred_info(s, 1),
    lambda s: reduction_error(s, s)])
@pytest.mark.parametrize("bad", ["abc", None, {"A": 1}])
def test_non_system_is_rejected(func, bad):
    with pytest.raises(TypeError, match="Parameter (sys|full) should be"):
        func(bad)


def test_discrete_time_system_is_rejected():
    Gd = control.ss([[0.5]], [[1.0]], [[1.0]], 0.0, 0.1)
    with pytest.raises(ValueError, match="discrete-time"):
        balred_info(Gd, 1)


@pytest.mark.parametrize("kwargs, kind, text", [
    (dict(method="bfsqrt"), ValueError, "Parameter method is 'bfsqrt' but should be 'sqrt'"),
    (dict(rtol=-1.0), ValueError, "Parameter rtol should be in"),
    (dict(rtol="x"), TypeError, "Parameter rtol should be a real number"),
    (dict(rtol=np.nan), ValueError, "Parameter rtol should be in"),
])
def test_bad_keywords_are_rejected(kwargs, kind, text):
    with pytest.raises(kind, match=text):
        balred_info(random_modal_stable_ss(1, 4, 1, 1), 2, **kwargs)


def test_reduction_error_checks_shapes_and_grid():
    G = random_modal_stable_ss(1, 4, 2, 1)
    with pytest.raises(ValueError, match="Parameter reduced has 1 outputs"):
        reduction_error(G, random_modal_stable_ss(1, 2, 1, 1))
    with pytest.raises(TypeError, match="Parameter reduced should be"):
        reduction_error(G, "x")
    with pytest.raises(ValueError, match="Parameter omega is empty"):
        reduction_error(G, G, omega=[])


# ---------------------------------------------------------------------------
# balred returns a system, as control.balred does; balred_info the numbers
# ---------------------------------------------------------------------------

def test_balred_returns_the_system_of_balred_info():
    G = random_modal_stable_ss(3, 8, 2, 2)
    Gr = balred(G, 4)
    assert isinstance(Gr, control.StateSpace)
    info = balred_info(G, 4)
    for name in "ABCD":
        np.testing.assert_array_equal(getattr(Gr, name), getattr(info.system, name))
    # the same kind of answer as python-control's (SLICOT ab09ad): a system
    # of the asked order whose response agrees to rounding for a stable G
    ref = slicot_balred(G, 4)
    assert type(Gr) is type(ref) and Gr.nstates == ref.nstates == 4
    w = np.logspace(-3, 4, 400)
    scale = np.abs(response(G, w)).max()
    assert np.abs(response(Gr, w) - response(ref, w)).max() <= 1e-10 * scale


@pytest.mark.parametrize("func", [balred, balred_info])
def test_reduction_warning_points_at_the_callers_line(func):
    G = random_modal_stable_ss(5, 6, 2, 2)
    A = np.block([[G.A, np.zeros((6, 1))], [np.zeros((1, 6)), -3.0]])
    Gn = control.ss(A, np.vstack([G.B, np.zeros((1, 2))]),
                    np.hstack([G.C, np.ones((2, 1))]), G.D)
    with pytest.warns(ReductionWarning) as caught:
        func(Gn, 7)
    assert caught[0].filename == __file__


def test_reduction_result_prints_in_a_few_lines():
    G = random_modal_stable_ss(4, 30, 2, 2)
    res = balred_info(G, 10)
    text = repr(res)
    assert len(text.splitlines()) <= 6 and len(text) < 700, text
    assert "30 -> 10 states" in text
    # the numbers in it are the result's own
    assert f"{res.error_bound:.4g}" in text
    assert f"{res.discarded[0]:.3g}" in text and f"{res.hsv[0]:.3g}" in text
    html = res._repr_html_()
    assert html.startswith("<table>") and html.count("<tr>") == 8
    assert f"exact to {res.split_error:.3g}" in text
    assert f"<td>{res.split_error:.3g}</td>" in html
    assert f"<td>{res.error_bound:.4g}</td>" in html
    assert f"<td>{res.discarded[0]:.4g}</td>" in html
    assert f"<td>{res.hsv[9]:.4g}</td>" in html       # the smallest kept
    # with an integrator it says how many states were kept whole
    K = control.tf([1], [1, 0]) + control.tf([1], [1, 3, 2])
    assert "(1 unstable or integrating kept whole, 0 balanced)" in repr(balred_info(K, 1))


# ---------------------------------------------------------------------------
# Hankel singular values over more than 15 decades, checked in mpmath
# ---------------------------------------------------------------------------

def _mp_response(A, B, C, D, w, mpmath):
    """``C (jw I - A)^-1 B + D`` in 40-digit arithmetic, as complex doubles."""
    A, B, C, D = (mpmath.matrix(np.asarray(X, dtype=float).tolist())
                  for X in (A, B, C, D))
    M = mpmath.mpc(0, w) * mpmath.eye(A.rows) - A
    X = mpmath.matrix(A.rows, B.cols)
    for j in range(B.cols):
        x = mpmath.lu_solve(M, B[:, j])
        for i in range(A.rows):
            X[i, j] = x[i]
    G = C * X + D
    return np.array([[complex(G[i, j]) for j in range(G.cols)]
                     for i in range(G.rows)])


def _dk_like(seed, n=14):
    """A DK-controller-like system: poles 1e-5..1e5, one unstable, mixed.

    A graded upper triangular A (stable poles ``-1e-5 .. -1e5`` and one at
    ``+0.4``), input and output gains falling from 10 to 1e-4 along the
    states, then a random orthogonal change of state: the slow mode's DC
    gain (~1e6) is then sensitive to rounding in any Schur form, as in the
    DK controller of pendulum-input (thesis 6.2.1).
    """
    rng = np.random.default_rng(seed)
    p = np.concatenate([[0.4], -np.logspace(-5, 5, n - 1)])
    root = np.sqrt(np.abs(p))
    A = np.diag(p) + 0.3 * np.triu(rng.standard_normal((n, n)), 1) * np.outer(root, root)
    g = np.logspace(1, -4, n)
    B = rng.standard_normal((n, 2)) * g[:, None]
    C = rng.standard_normal((2, n)) * g[None, :]
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    return control.ss(Q.T @ A @ Q, Q.T @ B, C @ Q, np.zeros((2, 2)))


@pytest.mark.parametrize("seed", [0, 1])
def test_bound_and_measurement_agree_with_mpmath_over_many_decades(seed):
    """The bound, the measured error and the split's floor, against mpmath.

    Before the fix, ``reduction_error(G, result)`` re-split the reduced
    system in a new Schur form and measured 370 x the bound (seed 0:
    2.1e-6 against 5.8e-9; mpmath: 5.7e-9), and nothing said that the
    split ``G = Gs + Gu`` itself was exact only to ~1e-2 (the pendulum-input
    DK controller: bound 4.8e-7, measured 2.9, split exact to 3e2).
    """
    import mpmath                            # a test dependency (pyproject)
    G = _dk_like(seed)
    hsv = hankel_singular_values(G)
    assert hsv[0] / hsv[-1] > 1e15
    with warnings.catch_warnings():
        # the smallest values are below n eps sigma_1: fewer states result
        warnings.simplefilter("ignore", ReductionWarning)
        results = [balred_info(G, k) for k in (G.nstates, 9, 7)]
    a = stable_unstable_split(G)[0]
    floor = G.nstates * EPS * hsv[0]         # c eps sigma_1 n, with c = 1
    omega = (0.0, 1e-5, 1e-4, 1e-3, 1e-1, 1.0, 10.0)
    Gs = {w: _mp_response(a.A, a.B, a.C, a.D, w, mpmath) for w in omega}
    Gf = {w: _mp_response(G.A, G.B, G.C, G.D, w, mpmath) for w in omega}
    for res in results:
        S, nu = res.system, res.n_unstable
        stable = max(np.linalg.svd(Gs[w] - _mp_response(
            S.A[nu:, nu:], S.B[nu:], S.C[:, nu:], S.D, w, mpmath),
            compute_uv=False)[0] for w in omega)
        # the truncation of the computed stable part: within its bound
        assert stable <= res.error_bound * (1 + 1e-6) + floor, (res.order, stable)
        # the measurement resolves it (reads the result's own blocks)
        measured = reduction_error(G, res)
        assert abs(measured - stable) <= 1e-3 * stable + floor, (measured, stable)
        # G - G_r itself: within the bound plus the split's stated floor
        total = max(np.linalg.svd(Gf[w] - _mp_response(S.A, S.B, S.C, S.D, w, mpmath),
                                  compute_uv=False)[0] for w in omega)
        assert total <= res.error_bound + res.split_error, (total, res.split_error)
    # and the floor is no decoration here: the split's own rounding
    # dominates the truncation error of the highest order
    assert results[0].split_error > 100 * results[0].error_bound


def test_accurate_products_are_exact_to_a_rounding():
    """The compensated products behind balred against exact fractions."""
    from fractions import Fraction
    rng = np.random.default_rng(7)
    # entries over 12 decades with cancellation: plain matmul loses digits
    X = rng.standard_normal((5, 6)) * np.logspace(-6, 6, 6)[None, :]
    Y = rng.standard_normal((6, 4)) * np.logspace(6, -6, 6)[:, None]
    Z = rng.standard_normal((4, 3))
    # the private helper itself (imported here only: the import block at the
    # top is shared with other edits in flight)
    from fourdof_edu.reduce import _accurate_product
    got = _accurate_product(X, Y, Z)
    exact = [[float(sum(Fraction(X[i, k]) * Fraction(Y[k, l]) * Fraction(Z[l, j])
                        for k in range(6) for l in range(4)))
              for j in range(3)] for i in range(5)]
    scale = np.abs(X) @ np.abs(Y) @ np.abs(Z)
    assert np.all(np.abs(got - np.array(exact)) <= 4 * EPS * np.abs(np.array(exact)) + 1e3 * EPS ** 2 * scale)
