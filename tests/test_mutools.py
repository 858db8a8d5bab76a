"""Tests of the mu-Tools porting layer.

References: direct evaluation of C (jwI - A)^-1 B + D, products and sums of
frequency responses, the identity G^-1 G = I, eigenvalues from numpy, and
transmission zeros from SLICOT's AB08ND (through slycot, a test-only
dependency) and from hand-derived examples.
"""

from __future__ import annotations

import io
import contextlib
import os
import subprocess
import sys

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
import control
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from conftest import random_generalized_plant, random_stable_ss

from fourdof_edu import lti, mutools, weights
from fourdof_edu.mutools import (pck, unpck, mmult, madd, msub, minv, sel, frsp, vplot,
                                 spoles, szeros, see, nd2sys, zp2sys, daug, hinfsyn, h2syn)


def resp(sys, w):
    """G(jw) directly, shape (p, m, len(w))."""
    w = np.atleast_1d(w)
    n = sys.nstates
    out = [sys.C @ np.linalg.solve(1j * wk * np.eye(n) - sys.A, sys.B) + sys.D if n
           else sys.D.astype(complex) for wk in w]
    return np.moveaxis(np.array(out), 0, 2)


W = np.logspace(-2, 2, 37)


# ----------------------------------------------------------------------------
# pck / unpck
# ----------------------------------------------------------------------------

def test_pck_unpck_round_trip_and_copies():
    rng = np.random.default_rng(0)
    A, B, C, D = (rng.standard_normal(s) for s in [(3, 3), (3, 2), (4, 3), (4, 2)])
    G = pck(A, B, C, D)
    assert isinstance(G, control.StateSpace) and G.isctime(strict=True)
    A2, B2, C2, D2 = unpck(G)
    for X, Y in zip((A, B, C, D), (A2, B2, C2, D2)):
        np.testing.assert_array_equal(X, Y)
    A2[0, 0] = 99.0
    assert G.A[0, 0] == A[0, 0]


def test_pck_default_d_and_vectors():
    G = pck([[-1, 0], [0, -2]], [1, 1], [1, 0])
    assert G.B.shape == (2, 1) and G.C.shape == (1, 2)
    np.testing.assert_array_equal(G.D, [[0.0]])
    np.testing.assert_allclose(resp(G, [0.0])[0, 0, 0], 1.0, rtol=1e-15)
    H = pck(-1, [1, 2], [1, 3])                        # one state, two inputs, two outputs
    assert (H.nstates, H.ninputs, H.noutputs) == (1, 2, 2)
    K = pck([], [], [], [[1, 2]])
    assert K.nstates == 0 and K.D.shape == (1, 2)


def test_pck_errors():
    with pytest.raises(ValueError, match=r"Parameter A has shape \(2, 3\) but should be square"):
        pck(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"Parameter B has shape \(3, 1\) but should be \(2, m\)"):
        pck(np.eye(2), np.zeros((3, 1)), np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"Parameter C has shape \(1, 3\) but should be \(p, 2\)"):
        pck(np.eye(2), np.zeros((2, 1)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match=r"Parameter D has shape \(2, 2\) but should be \(1, 1\)"):
        pck(np.eye(2), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"Parameter A contains NaN"):
        pck([[np.nan]], [[1]], [[1]])
    with pytest.raises(ValueError, match=r"Parameter D is needed when A is empty"):
        pck([], [], [])
    with pytest.raises(TypeError, match=r"Parameter sys should be"):
        unpck("Process")


# ----------------------------------------------------------------------------
# mmult, madd, msub
# ----------------------------------------------------------------------------

def test_mmult_is_series_product_in_mu_tools_order():
    rng = np.random.default_rng(1)
    a, b, c = random_stable_ss(rng, 3, 2, 3), random_stable_ss(rng, 2, 3, 1), random_stable_ss(rng, 4, 1, 2)
    P = mmult(a, b, c)
    assert (P.noutputs, P.ninputs, P.nstates) == (2, 2, 9)
    Ha, Hb, Hc = resp(a, W), resp(b, W), resp(c, W)
    ref = np.einsum("ijk,jlk,lmk->imk", Ha, Hb, Hc)
    np.testing.assert_allclose(resp(P, W), ref, rtol=1e-10, atol=1e-12)


def test_mmult_constants_scalars_and_transfer_functions():
    M = np.array([[1.0, 2.0], [3.0, 4.0]])
    N = np.array([[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(mmult(M, N), M @ N)        # not N @ M
    np.testing.assert_array_equal(mmult(2, M, 3), 6 * M)
    G = control.tf([1], [1, 1])
    P = mmult(2.0, G, nd2sys([1, 0], [1, 10]))
    s = 1j * W
    np.testing.assert_allclose(resp(P, W)[0, 0], 2 / (s + 1) * s / (s + 10), rtol=1e-12)
    Q = mmult(np.ones((2, 1)), G)
    np.testing.assert_allclose(resp(Q, W)[:, 0], np.vstack([1 / (s + 1)] * 2), rtol=1e-12)


def test_mmult_with_frequency_responses():
    rng = np.random.default_rng(2)
    a, b = random_stable_ss(rng, 3, 2, 2), random_stable_ss(rng, 2, 2, 2)
    F = mmult(frsp(a, W), b, 1j)
    assert isinstance(F, control.FrequencyResponseData)
    np.testing.assert_allclose(F.frdata, 1j * np.einsum("ijk,jlk->ilk", resp(a, W), resp(b, W)),
                               rtol=1e-12)
    np.testing.assert_array_equal(F.omega, W)


def test_mmult_errors():
    a = random_stable_ss(np.random.default_rng(3), 2, 2, 3)
    with pytest.raises(ValueError, match=r"argument 1 has 3 inputs but argument 2 .* has 2 outputs"):
        mmult(a, np.ones((2, 1)))
    with pytest.raises(ValueError, match=r"different frequency grid"):
        mmult(frsp(a, W), frsp(np.eye(3), W[:-1]))
    with pytest.raises(ValueError, match=r"mmult needs at least one argument"):
        mmult()
    with pytest.raises(TypeError, match=r"argument 2 of mmult"):
        mmult(a, "K")
    with pytest.raises(TypeError, match=r"complex number"):
        mmult(a, 2j)


def test_madd_msub_against_response_sums():
    rng = np.random.default_rng(4)
    a, b, c = random_stable_ss(rng, 3, 2, 2), random_stable_ss(rng, 1, 2, 2), random_stable_ss(rng, 2, 2, 2, d_scale=0.0)
    S = madd(a, b, c)
    assert S.nstates == 6
    np.testing.assert_allclose(resp(S, W), resp(a, W) + resp(b, W) + resp(c, W), rtol=1e-11, atol=1e-13)
    Dm = msub(a, b, np.eye(2))
    np.testing.assert_allclose(resp(Dm, W), resp(a, W) - resp(b, W) - np.eye(2)[:, :, None],
                               rtol=1e-11, atol=1e-13)
    G = madd(nd2sys(1, [1, 1]), 1)
    np.testing.assert_allclose(resp(G, W)[0, 0], (1j * W + 2) / (1j * W + 1), rtol=1e-13)
    F = msub(frsp(a, W), a)
    assert np.max(np.abs(F.frdata)) < 1e-13
    np.testing.assert_array_equal(madd(np.eye(2), 2 * np.eye(2)), 3 * np.eye(2))


def test_madd_errors():
    a = random_stable_ss(np.random.default_rng(5), 2, 2, 2)
    with pytest.raises(ValueError, match=r"madd: argument 2 is 1x1 .* argument 1 is 2x2.*np.eye"):
        madd(a, 1.0)
    with pytest.raises(ValueError, match=r"msub: argument 3 is 2x3"):
        msub(a, a, np.ones((2, 3)))


# ----------------------------------------------------------------------------
# minv
# ----------------------------------------------------------------------------

def test_minv_times_sys_is_identity():
    rng = np.random.default_rng(6)
    G = random_stable_ss(rng, 4, 3, 3)
    Gi = minv(G)
    np.testing.assert_allclose(resp(mmult(Gi, G), W), np.repeat(np.eye(3)[:, :, None], W.size, 2),
                               atol=1e-10)
    np.testing.assert_allclose(resp(mmult(G, Gi), W), np.repeat(np.eye(3)[:, :, None], W.size, 2),
                               atol=1e-10)
    # poles of the inverse are the zeros of G (matched pairwise: a sorted
    # conjugate pair may come in either order)
    assert_same_zeros(spoles(Gi), szeros(G), rtol=1e-9)


def test_minv_constants_and_frequency_responses():
    M = np.array([[2.0, 1.0], [0.0, 4.0]])
    np.testing.assert_allclose(minv(M) @ M, np.eye(2), atol=1e-15)
    assert isinstance(minv(M), np.ndarray)
    G = random_stable_ss(np.random.default_rng(7), 3, 2, 2)
    F = minv(frsp(G, W))
    assert isinstance(F, control.FrequencyResponseData)
    prod = np.einsum("ijk,jlk->ilk", F.frdata, resp(G, W))
    np.testing.assert_allclose(prod, np.repeat(np.eye(2)[:, :, None], W.size, 2), atol=1e-11)
    Gi = minv(control.tf([1, 2], [1, 1]))
    np.testing.assert_allclose(resp(Gi, W)[0, 0], (1j * W + 1) / (1j * W + 2), rtol=1e-13)


def test_minv_errors():
    with pytest.raises(ValueError, match=r"feedthrough matrix D of the system is singular.*improper"):
        minv(nd2sys(1, [1, 1]))
    with pytest.raises(ValueError, match=r"only a square system can be inverted"):
        minv(np.ones((2, 3)))
    with pytest.raises(ValueError, match=r"the matrix is singular"):
        minv(np.ones((2, 2)))
    F = frsp(nd2sys([1, 0], [1, 1]), [0.0, 1.0])
    with pytest.raises(ValueError, match=r"response matrix at omega = 0 is singular"):
        minv(F)
    with pytest.raises(ValueError, match=r"frequency response is 1x2"):
        minv(frsp(np.ones((1, 2)), [1.0]))


# ----------------------------------------------------------------------------
# sel
# ----------------------------------------------------------------------------

def test_sel_picks_one_based_entries():
    rng = np.random.default_rng(8)
    G = random_stable_ss(rng, 3, 4, 3)
    H = resp(G, W)
    S = sel(G, [3, 1], 2)
    assert S.nstates == 3
    np.testing.assert_allclose(resp(S, W), H[[2, 0]][:, [1]], rtol=1e-13)
    np.testing.assert_allclose(resp(sel(G, ":", [1, 1]), W), H[:, [0, 0]], rtol=1e-13)
    F = sel(frsp(G, W), 4, ":")
    assert isinstance(F, control.FrequencyResponseData)
    np.testing.assert_allclose(F.frdata, H[[3]], rtol=1e-13)
    np.testing.assert_array_equal(sel(np.arange(6.0).reshape(2, 3), 2, [1, 3]), [[3.0, 5.0]])
    np.testing.assert_allclose(resp(sel(G, range(2, 4), np.array([3])), W), H[1:3][:, [2]],
                               rtol=1e-13)


def test_sel_errors():
    G = random_stable_ss(np.random.default_rng(9), 2, 2, 3)
    with pytest.raises(ValueError, match=r"outputs contains 0, but channel numbers are 1-based"):
        sel(G, 0, 1)
    with pytest.raises(ValueError, match=r"inputs contains 4, but the system has only 3"):
        sel(G, 1, [1, 4])
    with pytest.raises(ValueError, match=r"the only string accepted is ':'"):
        sel(G, "1:2", 1)
    with pytest.raises(TypeError, match=r"outputs should hold integer channel numbers"):
        sel(G, 1.5, 1)
    with pytest.raises(ValueError, match=r"inputs contains -1"):
        sel(G, 1, -1)
    with pytest.raises(ValueError, match=r"outputs is empty"):
        sel(G, [], 1)


# ----------------------------------------------------------------------------
# frsp and vplot
# ----------------------------------------------------------------------------

def test_frsp_matches_direct_evaluation_and_keeps_order():
    rng = np.random.default_rng(10)
    G = random_stable_ss(rng, 5, 2, 3)
    omega = np.array([3.0, 0.1, 0.0, 10.0])                  # not sorted
    F = frsp(G, omega)
    assert isinstance(F, control.FrequencyResponseData)
    np.testing.assert_array_equal(F.omega, omega)
    np.testing.assert_allclose(F.frdata, resp(G, omega), rtol=1e-13)
    F2 = frsp(3.0, [1.0, 2.0])
    np.testing.assert_array_equal(F2.frdata, np.full((1, 1, 2), 3.0))
    Wd = zp2sys([-0.08 + .03j, -.08 - .03j, -.00001], [-14, -15, -15, -1, -1, -1], 6000)
    w = np.logspace(-3, 3, 30)
    s = 1j * w
    ref = 6000 * (s + 0.08 - .03j) * (s + 0.08 + .03j) * (s + 1e-5) / ((s + 14) * (s + 15) ** 2 * (s + 1) ** 3)
    np.testing.assert_allclose(frsp(Wd, w).frdata[0, 0], ref, rtol=1e-12)


def test_frsp_errors():
    G = nd2sys(1, [1, 0, 1])                                   # poles at +-1j
    with pytest.raises(ValueError, match=r"pole at s = 0\+1j .* omega = 1.0"):
        frsp(G, [0.5, 1.0])
    with pytest.raises(ValueError, match=r"omega should hold frequencies >= 0"):
        frsp(nd2sys(1, [1, 1]), [-1.0, 1.0])
    with pytest.raises(ValueError, match=r"Parameter omega is empty"):
        frsp(nd2sys(1, [1, 1]), [])
    with pytest.raises(ValueError, match=r"discrete-time"):
        frsp(control.ss([[0.5]], [[1]], [[1]], [[0]], 0.1), [1.0])


@pytest.fixture
def close_figures():
    yield
    plt.close("all")


@pytest.mark.parametrize("spec, xscale, yscale", [
    ("iv,d", "linear", "linear"), ("liv,m", "log", "linear"), ("liv,lm", "log", "log"),
    ("liv,ld", "log", "log"), ("iv,m", "linear", "linear"), ("liv,p", "log", "linear")])
def test_vplot_axes_and_plotted_values(spec, xscale, yscale, close_figures):
    G = random_stable_ss(np.random.default_rng(11), 2, 2, 2)
    F = frsp(G, W)
    fig = vplot(spec, F)
    assert isinstance(fig, matplotlib.figure.Figure)
    ax = fig.axes[0]
    assert (ax.get_xscale(), ax.get_yscale()) == (xscale, yscale)
    lines = ax.get_lines()
    assert len(lines) == 4                                      # every entry
    H = resp(G, W)
    quantity = spec.split(",")[1]
    for line, (i, j) in zip(lines, [(0, 0), (0, 1), (1, 0), (1, 1)]):
        np.testing.assert_allclose(line.get_xdata(), W)
        expected = {"d": H[i, j].real, "ld": H[i, j].real, "m": np.abs(H[i, j]),
                    "lm": np.abs(H[i, j]),
                    "p": np.degrees(np.unwrap(np.angle(H[i, j])))}[quantity]
        np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-12)


def test_vplot_bode_nyquist_styles_and_ax(close_figures):
    g1 = frsp(nd2sys(1, [1, 1]), W)
    g2 = frsp(nd2sys(10, [1, 10]), W)
    fig = vplot("bode", g1, "--", g2)
    assert len(fig.axes) == 2
    assert fig.axes[0].get_yscale() == "log" and fig.axes[1].get_xscale() == "log"
    assert fig.axes[0].get_lines()[0].get_linestyle() == "--"
    np.testing.assert_allclose(fig.axes[1].get_lines()[0].get_ydata(),
                               -np.degrees(np.arctan(W)), rtol=1e-12)
    fig2, ax = plt.subplots()
    assert vplot("nyq", g1, ax=ax) is fig2
    line = ax.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata() + 1j * line.get_ydata(), 1 / (1j * W + 1), rtol=1e-12)
    fig3 = vplot(g1)                                             # default 'iv,d'
    assert fig3.axes[0].get_xscale() == "linear"
    fig4 = vplot("liv,lm", (W, np.abs(g1.frdata[0, 0])))         # (omega, data) tuple
    np.testing.assert_allclose(fig4.axes[0].get_lines()[0].get_ydata(), np.abs(1 / (1j * W + 1)))


def test_vplot_errors(close_figures):
    g = frsp(nd2sys(1, [1, 1]), W)
    with pytest.raises(ValueError, match=r"Parameter axis_spec is 'liv,xx' but should be one of"):
        vplot("liv,xx", g)
    with pytest.raises(TypeError, match=r"is a system; .* frsp\(sys, omega\)"):
        vplot("liv,lm", nd2sys(1, [1, 1]))
    with pytest.raises(ValueError, match=r"needs at least one frequency response"):
        vplot("liv,lm")
    with pytest.raises(ValueError, match=r"line style '--', which must follow the data"):
        vplot("liv,lm", "--", g)
    fig, ax = plt.subplots()
    with pytest.raises(ValueError, match=r"ax must be a pair of axes"):
        vplot("bode", g, ax=ax)
    with pytest.raises(ValueError, match=r"data should have shape \(37,\)"):
        vplot("liv,lm", (W, np.ones(5)))


# ----------------------------------------------------------------------------
# spoles and szeros
# ----------------------------------------------------------------------------

def test_spoles_are_sorted_eigenvalues():
    rng = np.random.default_rng(12)
    G = random_stable_ss(rng, 7, 2, 2)
    np.testing.assert_allclose(spoles(G), np.sort_complex(np.linalg.eigvals(G.A)), rtol=1e-12)
    assert spoles(np.eye(2)).size == 0
    np.testing.assert_allclose(spoles(control.tf([1], [1, 3, 2])), [-2, -1], rtol=1e-14)


def slicot_zeros(slycot, sys):
    """Invariant zeros from SLICOT AB08ND, as python-control computes them
    (``slycot``: the module, from the fixture)."""
    A, B, C, D = (np.array(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    out = slycot.ab08nd(n, m, p, A, B, C, D, ldwork=max(1, 10 * (n + m + p) ** 2))
    nu = out[0]
    if nu == 0:
        return np.zeros(0, dtype=complex)
    z = scipy.linalg.eigvals(out[8][:nu, :nu], out[9][:nu, :nu])
    return z[np.isfinite(z)]


def assert_same_zeros(z, ref, rtol):
    assert len(z) == len(ref), (z, ref)
    if len(z):
        cost = np.abs(z[:, None] - ref[None, :])
        r, c = linear_sum_assignment(cost)
        assert np.all(cost[r, c] <= rtol * np.maximum(1.0, np.abs(ref[c]))), (z, ref)


def test_szeros_against_slicot_on_random_systems(slycot):
    rng = np.random.default_rng(13)
    for trial in range(300):
        n, m, p = rng.integers(1, 9), rng.integers(1, 5), rng.integers(1, 5)
        A, B, C = (rng.standard_normal(s) for s in [(n, n), (n, m), (p, n)])
        kind = trial % 3
        if kind == 0:
            D = np.zeros((p, m))
        elif kind == 1:
            D = rng.standard_normal((p, m))
        else:                                  # rank-deficient feedthrough
            r = rng.integers(0, min(p, m) + 1)
            D = rng.standard_normal((p, r)) @ rng.standard_normal((r, m))
        G = control.ss(A, B, C, D)
        assert_same_zeros(szeros(G), slicot_zeros(slycot, G), rtol=1e-8)
    # larger systems: square, tall, fat, with and without feedthrough
    for n, m, p, with_d in [(30, 3, 3, False), (40, 2, 4, False), (40, 4, 2, True),
                            (25, 5, 5, True), (50, 1, 1, False)]:
        A = rng.standard_normal((n, n)) / np.sqrt(n) - np.eye(n)
        G = control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                       rng.standard_normal((p, m)) if with_d else np.zeros((p, m)))
        assert_same_zeros(szeros(G), slicot_zeros(slycot, G), rtol=1e-9)


def test_szeros_agrees_with_python_control_on_square_systems(slycot):   # G.zeros() is SLICOT ab08nd
    rng = np.random.default_rng(14)
    for _ in range(20):
        G = random_stable_ss(rng, 6, 3, 3, d_scale=0.0)
        assert_same_zeros(szeros(G), np.asarray(G.zeros(), dtype=complex), rtol=1e-8)


def test_szeros_hand_known_siso_and_zeros_at_infinity():
    np.testing.assert_allclose(szeros(zp2sys([-1, -2], [-3, -4, -5])), [-2, -1], rtol=1e-12)
    # relative degree 3: all zeros at infinity, no finite ones
    assert szeros(zp2sys([], [-1, -1, -1])).size == 0
    assert szeros(nd2sys(1, [1, 3, 3, 1])).size == 0
    np.testing.assert_allclose(szeros(nd2sys([1, 1], [1, 6, 12, 8])), [-1], rtol=1e-12)
    Wd = zp2sys([-0.08 + .03j, -.08 - .03j, -.00001], [-14, -15, -15, -1, -1, -1], 6000)
    assert_same_zeros(szeros(Wd), np.array([-0.08 - .03j, -.08 + .03j, -1e-5]), rtol=1e-9)
    assert szeros(np.eye(2)).size == 0


def test_szeros_square_mimo_and_nonsquare_hand_known():
    G = daug(zp2sys([-1], [-2]), zp2sys([-3, 4], [-5, -6]))
    np.testing.assert_allclose(szeros(G), [-3, -1, 4], rtol=1e-12)
    # [(s+2)/(s+1); (s+2)/(s+3)]: normal rank 1, loses rank only at s = -2
    T = pck([[-1, 0], [0, -3]], [[1], [1]], [[1, 0], [0, -1]], [[1], [1]])
    np.testing.assert_allclose(szeros(T), [-2], rtol=1e-12)
    # the fat transpose [(s+2)/(s+1), (s+2)/(s+3)] has the same zero
    F = pck(T.A.T, T.C.T, T.B.T, T.D.T)
    assert (F.noutputs, F.ninputs) == (1, 2)
    np.testing.assert_allclose(szeros(F), [-2], rtol=1e-12)
    # a generic tall 3x2 system has no zeros
    assert szeros(random_stable_ss(np.random.default_rng(15), 5, 3, 2)).size == 0


def test_szeros_decoupling_zeros_and_degenerate_inputs(slycot):
    # an uncontrollable mode at -2 is an invariant zero (input-decoupling)
    G = pck([[-1, 0], [0, -2]], [[1], [0]], [[1, 1]])
    np.testing.assert_allclose(szeros(G), [-2], rtol=1e-12)
    assert_same_zeros(szeros(G), slicot_zeros(slycot, G), rtol=1e-10)
    # two identical inputs: the pencil has the column space of the square
    # system with one copy removed, so the zeros are eig(A - B D^-1 C) of
    # that square system. (SLICOT, with its rank decisions, can miss them
    # when D is close to singular; here we check against the exact answer.)
    rng = np.random.default_rng(16)
    A, B, C, D = (rng.standard_normal(s) for s in [(6, 6), (6, 3), (2, 6), (2, 3)])
    B[:, 1], D[:, 1] = B[:, 0], D[:, 0]
    sq = [0, 2]
    expected = np.linalg.eigvals(A - B[:, sq] @ np.linalg.solve(D[:, sq], C))
    assert_same_zeros(szeros(control.ss(A, B, C, D)), expected, rtol=1e-9)


def test_szeros_is_deterministic():
    G = random_stable_ss(np.random.default_rng(17), 20, 3, 4, d_scale=0.0)
    z1, z2 = szeros(G), szeros(G)
    np.testing.assert_array_equal(z1, z2)


# ----------------------------------------------------------------------------
# hinfsyn and h2syn
# ----------------------------------------------------------------------------

# SLICOT (sb10ad through control.hinfsyn) can hang on some plants, so it is
# always run in a subprocess with a time limit; only its gamma is used (its
# controller, designed at the optimum, is not trusted: see DESIGN.md).
_SLICOT_GAMMAS = r"""
import pickle, sys
import control
plants = pickle.load(open(sys.argv[1], 'rb'))
out = []
for A, B, C, D, nmeas, ncon in plants:
    out.append(float(control.hinfsyn(control.ss(A, B, C, D), nmeas, ncon)[2]))
pickle.dump(out, open(sys.argv[2], 'wb'))
"""


def slicot_gammas(plants, tmp_path, timeout=120):
    """Optimal gammas of SLICOT for [(P, nmeas, ncon), ...], in a subprocess."""
    import pickle
    src, dst = tmp_path / "plants.pkl", tmp_path / "gammas.pkl"
    with open(src, "wb") as f:
        pickle.dump([(P.A, P.B, P.C, P.D, nm, nc) for P, nm, nc in plants], f)
    # one BLAS thread: on a loaded machine threaded OpenBLAS makes SLICOT crawl
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    try:
        out = subprocess.run([sys.executable, "-c", _SLICOT_GAMMAS, str(src), str(dst)],
                             capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail(f"SLICOT (control.hinfsyn) did not finish in {timeout} s")
    assert out.returncode == 0, out.stderr
    with open(dst, "rb") as f:
        return pickle.load(f)


def random_plant(rng, n, m1, m2, p1, p2, d11=True):
    """A generalized plant that satisfies A1 to A4 (generically), mildly unstable."""
    return random_generalized_plant(rng, n, m1, m2, p1, p2, a_shift=0.7,
                                    d11_scale=0.3 * d11)


def appendix_b_system():
    """The Appendix B interconnection with the illustrative pendulum of course/00."""
    L_rod, l_a = 0.129, 0.085
    b_u = 3 / (2 * L_rod)
    a_g = 9.81 * b_u
    Process = pck([[0, 1, 0, 0], [a_g, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
                  [[0], [b_u], [0], [1 / l_a]], [[1, 0, 0, 0], [0, 0, 1, 0]])
    from fourdof_edu.interconnect import sysic
    systems = {
        "Process": Process,
        "Wa": nd2sys([1000, 1], [1, 1000], 0.0005),
        "Wc": daug(nd2sys([50], [100, 1]), nd2sys([1], [100, 1])),
        "Wd": zp2sys([-0.08 + .03j, -.08 - .03j, -.00001], [-14, -15, -15, -1, -1, -1], 6000),
        "Wu": 0.1, "Wf": nd2sys(10, [1, .01]), "Wn": .01 * np.eye(2)}
    return sysic(systems, inputvar="[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}]",
                 outputvar="[Wu ; Wc ; Wd ; Wa ; r ;Process + Wn]",
                 input_to={"Process": "[u +Wf + pertin ]", "Wf": "[ f ]", "Wn": "[ n ]",
                           "Wu": "[ u ]", "Wc": "[Process(1);Process(2)-r]",
                           "Wa": "[ a ]", "Wd": "[ a-Wf ]"})


def assert_verified(P, nmeas, ncon, k, g, gfin):
    """k stabilises P, g is the closed loop F_l(P, k), and ||g|| <= gfin (SLICOT)."""
    assert k.ninputs == nmeas and k.noutputs == ncon
    ref = P.lft(k, nu=ncon, ny=nmeas)
    assert np.max(ref.poles().real) < 0
    np.testing.assert_allclose(resp(g, W), resp(ref, W), rtol=1e-7, atol=1e-9)
    norm = control.linfnorm(g, tol=1e-10)[0]
    assert norm <= gfin * (1 + 1e-6), (norm, gfin)


def test_hinfsyn_absolute_tol_against_slicot(tmp_path, slycot):
    rng = np.random.default_rng(42)
    cases = [(random_plant(rng, n, 2, 1, 2, 1, d11=bool(k % 2)), 1, 1)
             for k, n in enumerate((2, 3, 4, 5, 6, 8))]
    # (no D11 in the two-channel case: on this plant with its D11, SLICOT
    # through control.hinfsyn reports gamma = 0.29 although the frequency-wise
    # Parrott bound is 3.98 and the verified optimum about 14.09)
    cases.append((random_plant(rng, 5, 3, 2, 3, 2, d11=False), 2, 2))
    gopt = slicot_gammas(cases, tmp_path)
    for (P, nmeas, ncon), g0 in zip(cases, gopt):
        for tol in (0.05 * g0, 1e-3 * g0):
            gmin, gmax = 0.5 * g0, 3 * g0
            k, g, gfin, ax, ay, hamx, hamy = hinfsyn(P, nmeas, ncon, gmin, gmax, tol)
            # mu-Tools' promise: within tol (absolute) of the optimum
            assert g0 * (1 - 1e-9) <= gfin <= g0 + tol, (g0, gfin, tol)
            assert_verified(P, nmeas, ncon, k, g, gfin)
            assert k.nstates == P.nstates
        # no bounds and no tol: the library's relative 1e-3
        gfin = hinfsyn(P, nmeas, ncon)[2]
        assert g0 * (1 - 1e-9) <= gfin <= g0 * (1 + 1.1e-3)


def test_hinfsyn_riccati_outputs():
    P = random_plant(np.random.default_rng(31), 4, 2, 1, 2, 1, d11=False)
    k, g, gfin, X, Y, hamx, hamy = hinfsyn(P, 1, 1, 0, 100, 0.01)
    n = P.nstates
    for H, S in ((hamx, X), (hamy, Y)):
        assert H.shape == (2 * n, 2 * n) and S.shape == (n, n)
        np.testing.assert_allclose(S, S.T, atol=1e-10 * np.abs(S).max())
        assert np.linalg.eigvalsh(S).min() >= -1e-9 * np.abs(S).max()
        # [I; S] spans the stable invariant subspace of H: H [I; S] = [I; S] M
        IS = np.vstack([np.eye(n), S])
        M = np.linalg.lstsq(IS, H @ IS, rcond=None)[0]
        np.testing.assert_allclose(H @ IS, IS @ M, atol=1e-8 * np.linalg.norm(H) * max(1, np.abs(S).max()))
        assert np.max(np.linalg.eigvals(M).real) < 0
    # the coupling condition of thesis 4.3.2
    assert np.max(np.abs(np.linalg.eigvals(X @ Y))) < gfin ** 2


def test_hinfsyn_gmin_above_optimum_and_gmin_zero(slycot):    # the oracle: control.linfnorm (SLICOT ab13dd)
    P = random_plant(np.random.default_rng(32), 3, 2, 1, 2, 1)
    gopt = hinfsyn(P, 1, 1, tol=1e-6, gmax=1e3)[2]
    k, g, gfin, *_ = hinfsyn(P, 1, 1, 2 * gopt, 4 * gopt, 0.1)
    assert gfin == 2 * gopt                      # designed at gmin, as mu-Tools ends there
    assert_verified(P, 1, 1, k, g, gfin)
    gfin0 = hinfsyn(P, 1, 1, 0, 4 * gopt, 1e-3 * gopt)[2]
    assert gopt * (1 - 1e-9) <= gfin0 <= gopt * (1 + 1.1e-3)


def test_hinfsyn_appendix_b_call(slycot):    # the oracle: control.linfnorm (SLICOT ab13dd)
    System = appendix_b_system()
    Nmeas, Ncon = 3, 2
    Knew, Gnew, gfin, *_ = hinfsyn(System, Nmeas, Ncon, 90, 110, 0.1)
    # gamma_opt >= 100: to keep the arm (a double integrator) bounded the
    # control must cancel the input fault at DC, u = -Wf(0) f = -1000 f, and
    # Wu = 0.1 then gives |z| = 100 |f|.
    assert 100 <= gfin <= 100 + 0.1
    assert (Knew.ninputs, Knew.noutputs, Knew.nstates) == (3, 2, System.nstates)
    assert_verified(System, Nmeas, Ncon, Knew, Gnew, gfin)
    assert abs(resp(Gnew, [0.0])[0, 1, 0]) == pytest.approx(100, rel=1e-6)   # f -> Wu at DC


def test_hinfsyn_verbose_prints_every_trial():
    from fourdof_edu.hinf import hinfsyn as library_hinfsyn
    P = random_plant(np.random.default_rng(33), 3, 2, 1, 2, 1)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        gfin = hinfsyn(P, 1, 1, 0.1, 100, 0.05, verbose=True)[2]
    lines = buf.getvalue().splitlines()
    history = library_hinfsyn(P, 1, 1, gmin=0.1, gmax=100, tol=0.05 / 100).history
    assert lines[0] == "Test bounds: 0.1 < gamma <= 100"
    assert len(lines) == len(history) + 3
    assert lines[-1] == f"Gamma value achieved: {gfin:.6g}"
    for line, trial in zip(lines[2:], history):
        assert float(line.split()[0]) == pytest.approx(trial.gamma, rel=1e-5)
        assert (" p " in line) == trial.feasible
    with contextlib.redirect_stdout(io.StringIO()) as quiet:
        hinfsyn(P, 1, 1, 0.1, 100, 0.05)
    assert quiet.getvalue() == ""


def test_hinfsyn_errors():
    from fourdof_edu.hinf import AssumptionError
    P = random_plant(np.random.default_rng(34), 3, 2, 1, 2, 1)
    gopt = hinfsyn(P, 1, 1)[2]
    with pytest.raises(ValueError, match="gmax"):
        hinfsyn(P, 1, 1, 0.1 * gopt, 0.5 * gopt, 0.01)
    with pytest.raises(ValueError, match="gmin should not be greater than gmax"):
        hinfsyn(P, 1, 1, 10, 1, 0.01)
    with pytest.raises(ValueError, match="Parameter tol .* absolute .* Give gmax"):
        hinfsyn(P, 1, 1, tol=0.01)
    with pytest.raises(ValueError, match="Parameter tol"):
        hinfsyn(P, 1, 1, 1, 10, -0.1)
    with pytest.raises(ValueError, match="Parameter ricmethd is 1"):
        hinfsyn(P, 1, 1, 1, 10, 0.01, 1)
    with pytest.raises(ValueError, match="Parameter epr = 1e-10 of mu-Tools is not ported"):
        hinfsyn(P, 1, 1, 1, 10, 0.01, 2, 1e-10)
    with pytest.raises(ValueError, match="Parameter epp"):
        hinfsyn(P, 1, 1, 1, 10, 0.01, 2, None, 1e-6)
    with pytest.raises(TypeError, match="Parameter gmin should be a real number"):
        hinfsyn(P, 1, 1, "90", 110, 0.1)
    assert hinfsyn(P, 1, 1, 0.5 * gopt, 2 * gopt, 0.01, 2)[2] > 0      # ricmethd = 2 is fine
    # an assumption error passes through unchanged: no penalty on u (D12 = 0)
    D = P.D.copy()
    D[:2, 2] = 0.0
    Q = control.ss(P.A, P.B, P.C, D)
    with pytest.raises(AssumptionError, match="A2"):
        hinfsyn(Q, 1, 1)


def test_h2syn_against_slicot_and_its_identities(slycot):
    rng = np.random.default_rng(35)
    for trial in range(12):
        n = int(rng.integers(2, 8))
        m2, p2 = int(rng.integers(1, 3)), int(rng.integers(1, 3))
        m1, p1 = p2 + int(rng.integers(0, 2)), m2 + int(rng.integers(0, 2))
        P = random_plant(rng, n, m1, m2, p1, p2, d11=False)
        if trial % 3 == 0:                      # a D22 does not change the costs
            D = P.D.copy()
            D[p1:, m1:] = 0.3 * rng.standard_normal((p2, m2))
            P = control.ss(P.A, P.B, P.C, D)
        k, g, norms, kfi, gfi, hamx, hamy = h2syn(P, p2, m2)
        fi, oef, dfl, fc = norms
        ref = P.lft(control.h2syn(P, p2, m2), nu=m2, ny=p2)     # SLICOT sb10hd
        h2_ref = np.sqrt(np.trace(ref.C @ control.lyap(ref.A, ref.B @ ref.B.T) @ ref.C.T))
        np.testing.assert_allclose(np.hypot(fi, oef), h2_ref, rtol=1e-7)
        np.testing.assert_allclose(np.hypot(dfl, fc), h2_ref, rtol=1e-7)
        np.testing.assert_allclose(resp(g, W), resp(P.lft(k, nu=m2, ny=p2), W), rtol=1e-7, atol=1e-9)
        # state feedback: stabilising, and [I; X] spans the stable subspace of hamx
        AF = P.A + P.B[:, m1:] @ kfi
        assert np.max(np.linalg.eigvals(AF).real) < 0
        np.testing.assert_allclose(gfi.A, AF)
        for H in (hamx, hamy):
            ev = np.linalg.eigvals(H)
            assert np.sum(ev.real < 0) == n and np.sum(ev.real > 0) == n
        # the full-information closed loop costs FI: ||gfi||_2 by a Gramian
        Wc = control.lyap(gfi.A, gfi.B @ gfi.B.T)
        np.testing.assert_allclose(np.sqrt(np.trace(gfi.C @ Wc @ gfi.C.T)), fi, rtol=1e-8)


def test_h2syn_errors():
    from fourdof_edu.hinf import AssumptionError
    P = random_plant(np.random.default_rng(36), 3, 2, 1, 2, 1, d11=True)
    with pytest.raises(AssumptionError, match="D11"):
        h2syn(P, 1, 1)
    with pytest.raises(ValueError, match="Parameter ricmethd is -2"):
        h2syn(P, 1, 1, -2)


# ----------------------------------------------------------------------------
# see, re-exports, no slycot at run time
# ----------------------------------------------------------------------------

def test_see_prints_the_matrices():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        out = see(pck([[-1.5]], [[2.0]], [[3.0]], [[4.0]]))
    assert out is None
    text = buf.getvalue()
    assert text.startswith("StateSpace: 1 state, 1 input, 1 output")
    for name, val in (("A", "-1.5"), ("B", "2."), ("C", "3."), ("D", "4.")):
        assert f"{name} =\n[[{val}]]" in text
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        see(frsp(nd2sys(1, [1, 1]), [0.0, 1.0]))
        see(np.eye(2))
    text = buf.getvalue()
    assert "2 frequency points" in text and "omega = 1 rad/s" in text and "[[0.5-0.5j]]" in text
    assert "Constant: 2x2" in text


def test_reexports_are_the_lti_functions():
    assert mutools.nd2sys is lti.nd2sys
    assert mutools.zp2sys is lti.zp2sys
    assert mutools.daug is lti.daug
    from fourdof_edu import hinf
    assert mutools._hinf is hinf          # hinfsyn and h2syn call the library
    for name in ("hinfsyn", "h2syn", "mu", "unwrapd", "musynfit"):
        assert name in mutools.__doc__


# Running without slycot: tests/test_layers.py::test_numerics_run_without_slycot
# (one check for every numerics module and mutools).
