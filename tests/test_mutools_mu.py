"""Tests of the mu-Tools forms ``mu``, ``unwrapd`` and ``musynfit``
(``fourdof_edu._mutools_mu``) and of the Appendix B DK-iteration script.

References: ``fourdof_edu.mu.mussv`` for the bounds (the port must not
change them), the identities ``upper = sigma_max(dl M dr^-1)`` and
``mu(D M D^-1) = mu(M)`` for a D that commutes with the structure,
``det(I - M pvec) = 0``, frequency responses evaluated by a plain linear
solve, and ``fit_dscale_info`` for the fitted magnitudes.
"""

from __future__ import annotations

import numpy as np
import pytest
import control

from conftest import random_stable_ss

from fourdof_edu._mutools_mu import mu, unwrapd, musynfit
from fourdof_edu._validate import lower_lft
from fourdof_edu.dscale import fit_dscale_info
from fourdof_edu.mu import mussv
from fourdof_edu.mutools import hinfsyn, frsp, mmult, minv
from fourdof_edu.lti import nd2sys, zp2sys, daug
from fourdof_edu.interconnect import sysic
from fourdof_edu.norms import hinfnorm


def response(sys, omega):
    return np.array([sys.C @ np.linalg.solve(1j * w * np.eye(sys.nstates) - sys.A, sys.B)
                     + sys.D for w in omega])


OMEGA = np.logspace(-2, 2, 25)


@pytest.mark.parametrize("blk", [[[1, 1], [1, 1], [2, 2]], [[2, 0], [1, 1], [1, 2]]])
def test_mu_reproduces_mussv_on_a_varying_matrix(blk):
    rng = np.random.default_rng(11)
    n = sum(c if c else r for r, c in blk)
    m = sum(r for r, c in blk)
    G = random_stable_ss(rng, 3, n, m)
    bnds, dvec, sens, pvec = mu(frsp(G, OMEGA), blk)
    ref = mussv(G, blk, OMEGA)
    assert bnds.frdata.shape == (1, 2, OMEGA.size)
    np.testing.assert_array_equal(bnds.omega, OMEGA)
    np.testing.assert_allclose(bnds.frdata[0, 0].real, ref.upper, rtol=1e-9)
    np.testing.assert_allclose(bnds.frdata[0, 1].real, ref.lower, rtol=1e-9)
    # pvec destabilises: I - M pvec singular at every frequency
    M = response(G, OMEGA)
    for k in range(OMEGA.size):
        if bnds.frdata[0, 1, k].real > 0:
            smin = np.linalg.svd(np.eye(n) - M[k] @ pvec.frdata[..., k], compute_uv=False)[-1]
            assert smin < 1e-8 * (1 + np.linalg.norm(M[k], 2))
    # sensitivities: one per block, nonnegative, 0 for the last
    s = sens.frdata[0].real
    assert s.shape == (len(blk), OMEGA.size) and np.all(s >= 0) and np.all(s[-1] == 0)


@pytest.mark.parametrize("blk", [[[1, 1], [1, 1], [2, 2]], [[2, 0], [1, 1], [1, 2]],
                                 [[1, 2], [3, 0]]])
def test_unwrapd_gives_scales_that_attain_the_upper_bound(blk):
    rng = np.random.default_rng(5)
    n = sum(c if c else r for r, c in blk)
    m = sum(r for r, c in blk)
    G = random_stable_ss(rng, 2, n, m)
    Mf = frsp(G, OMEGA)
    bnds, dvec, sens, pvec = mu(Mf, blk)
    dl, dr = unwrapd(dvec, blk)
    assert dl.frdata.shape == (n, n, OMEGA.size) and dr.frdata.shape == (m, m, OMEGA.size)
    ref = mussv(G, blk, OMEGA)
    np.testing.assert_allclose(np.moveaxis(dl.frdata, -1, 0), ref.dl, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.moveaxis(dr.frdata, -1, 0), ref.dr, rtol=1e-12, atol=1e-14)
    for k in range(OMEGA.size):
        Mt = dl.frdata[..., k] @ Mf.frdata[..., k] @ np.linalg.inv(dr.frdata[..., k])
        assert np.linalg.norm(Mt, 2) == pytest.approx(bnds.frdata[0, 0, k].real, rel=1e-9)


def test_constant_matrices_stay_constant():
    M = np.array([[1.0, 10.0], [0.0, 1.0]])
    bnds, dvec, sens, pvec = mu(M, [[1, 1], [1, 1]])
    assert isinstance(bnds, np.ndarray) and bnds.shape == (1, 2)
    # known matrix: sigma_max = 10.1, but mu with diagonal blocks is rho = 1
    np.testing.assert_allclose(bnds, [[1.0, 1.0]], rtol=1e-6)
    dl, dr = unwrapd(dvec, [[1, 1], [1, 1]])
    assert np.linalg.norm(dl @ M @ np.linalg.inv(dr), 2) == pytest.approx(1.0, rel=1e-6)
    assert abs(np.linalg.det(np.eye(2) - M @ pvec)) < 1e-9


def test_errors_name_the_argument():
    G = nd2sys(1, [1, 1])
    with pytest.raises(TypeError, match="frsp"):
        mu(G, [[1, 1]])
    with pytest.raises(ValueError, match="Row 0 of parameter blk is"):
        mu(np.eye(2), [[0, 3]])
    with pytest.raises(TypeError, match="options"):
        mu(np.eye(2), [[1, 1], [1, 1]], options=3)
    bnds, dvec, sens, pvec = mu(frsp(daug(G, G), OMEGA), [[1, 1], [1, 1]])
    with pytest.raises(ValueError, match="single row of 3"):
        unwrapd(dvec, [[1, 1], [1, 1], [1, 1]])
    with pytest.raises(ValueError, match="'first'"):
        musynfit("second", dvec, sens, [[1, 1], [1, 1]], 1, 1)
    with pytest.raises(ValueError, match="order has 2 entries but should have 1"):
        musynfit("first", dvec, sens, [[1, 1], [1, 1]], 1, 1, order=[1, 1])
    with pytest.raises(TypeError, match="nmeas"):
        musynfit("first", dvec, sens, [[1, 1], [1, 1]], 1.5, 1)
    # a negative count is a wrong value, not a wrong type (issue 16)
    with pytest.raises(ValueError, match="Parameter nmeas is -1 but should be at least 0"):
        musynfit("first", dvec, sens, [[1, 1], [1, 1]], -1, 1)


def test_musynfit_structure_and_fit():
    rng = np.random.default_rng(3)
    G = random_stable_ss(rng, 4, 4, 4)
    blk = [[1, 1], [1, 1], [2, 2]]
    bnds, dvec, sens, pvec = mu(frsp(G, OMEGA), blk)
    nmeas, ncon = 2, 1
    dsysL, dsysR = musynfit("first", dvec, sens, blk, nmeas, ncon, order=2)
    assert (dsysL.noutputs, dsysL.ninputs) == (4 + nmeas,) * 2
    assert (dsysR.noutputs, dsysR.ninputs) == (4 + ncon,) * 2
    for D in (dsysL, dsysR, minv(dsysL), minv(dsysR)):
        assert np.max(np.linalg.eigvals(D.A).real) < 0     # stable, minimum phase
    L, R = response(dsysL, OMEGA), response(dsysR, OMEGA)
    # identity on the performance block and the controller channels
    np.testing.assert_allclose(L[:, 2:, 2:], np.broadcast_to(np.eye(4), (OMEGA.size, 4, 4)), atol=1e-12)
    np.testing.assert_allclose(R[:, 2:, 2:], np.broadcast_to(np.eye(3), (OMEGA.size, 3, 3)), atol=1e-12)
    # the same scalar d_i on both sides of a 1x1 block, diagonal
    np.testing.assert_allclose(L[:, :2, :2], R[:, :2, :2], rtol=1e-12)
    assert np.allclose(L[:, 0, 1], 0) and np.allclose(L[:, 1, 0], 0)
    # each d_i is fit_dscale_info's fit of the data (relative to the last block)
    ref = mussv(G, blk, OMEGA)
    for i in range(2):
        data = np.abs(ref.dl[:, i, i]) / np.abs(ref.dl[:, 2, 2])
        fit = fit_dscale_info(OMEGA, data, 2, weights=sens.frdata[0, i].real)
        np.testing.assert_allclose(np.abs(L[:, i, i]), fit.fitted_magnitude, rtol=1e-7)
        assert np.max(np.abs(20 * np.log10(np.abs(L[:, i, i]) / data))) == pytest.approx(
            fit.error_db_max, rel=1e-6, abs=1e-9)


def test_musynfit_with_a_previous_fit_multiplies_the_scales():
    rng = np.random.default_rng(8)
    G = random_stable_ss(rng, 3, 3, 3)
    blk = [[1, 1], [2, 2]]
    bnds, dvec, sens, pvec = mu(frsp(G, OMEGA), blk)
    prev, _ = musynfit("first", dvec, sens, blk, 1, 1, order=1)
    new, _ = musynfit(prev, dvec, sens, blk, 1, 1, order=3)
    ref = mussv(G, blk, OMEGA)
    data = np.abs(ref.dl[:, 0, 0]) / np.abs(ref.dl[:, 1, 1])
    total = data * np.abs(response(prev, OMEGA)[:, 0, 0])
    fit = fit_dscale_info(OMEGA, total, 3, weights=sens.frdata[0, 0].real)
    np.testing.assert_allclose(np.abs(response(new, OMEGA)[:, 0, 0]), fit.fitted_magnitude,
                               rtol=1e-7)


# ----------------------------------------------------------------------------
# thesis Appendix B: hinfsyn -> frsp -> mu -> musynfit -> mmult, on the
# pendulum stand-in of course/00_start_here.ipynb
# ----------------------------------------------------------------------------

def appendix_b_system():
    g = 9.81
    L_rod, l_a = 0.129, 0.085
    b_u = 3 / (2 * L_rod)
    a_g = g * b_u
    Process = control.ss([[0, 1, 0, 0], [a_g, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
                         [[0], [b_u], [0], [1 / l_a]], [[1, 0, 0, 0], [0, 0, 1, 0]],
                         [[0], [0]])
    Wu = 0.1
    Wa = nd2sys([1000, 1], [1, 1000], 0.0005)
    Wc = daug(nd2sys([50], [100, 1]), nd2sys([1], [100, 1]))
    Wd = zp2sys([-0.08 + 0.03j, -0.08 - 0.03j, -1e-5], [-14, -15, -15, -1, -1, -1], 6000)
    Wn = 0.01 * np.eye(2)
    Wf = nd2sys(10, [1, 0.01])
    return sysic(
        {"Process": Process, "Wa": Wa, "Wc": Wc, "Wd": Wd, "Wu": Wu, "Wf": Wf, "Wn": Wn},
        inputvar="[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}]",
        outputvar="[Wu ; Wc ; Wd ; Wa ; r ;Process + Wn]",
        input_to={"Process": "[u +Wf + pertin ]", "Wf": "[ f ]", "Wn": "[ n ]", "Wu": "[ u ]",
                  "Wc": "[Process(1);Process(2)-r]", "Wa": "[ a ]", "Wd": "[ a-Wf ]"})


def test_appendix_b_dk_script_runs_end_to_end():
    System = appendix_b_system()
    Nmeas, Ncon = 3, 2
    blk = [[1, 1], [4, 4]]
    omega = np.logspace(-3, 3, 30)

    Knew, Gnew, *_ = hinfsyn(System, Nmeas, Ncon, 90, 110, 0.1)
    Gnewg = frsp(Gnew, omega)
    bndsnew, dvec, sens, pvec = mu(Gnewg, blk)
    # D = I is one admissible scaling: mu <= sigma_max(Gnew) <= ||Gnew||_inf
    sig = np.linalg.svd(np.moveaxis(Gnewg.frdata, -1, 0), compute_uv=False)[:, 0]
    mu1 = bndsnew.frdata[0, 0].real
    assert np.all(mu1 <= sig * (1 + 1e-9)) and mu1.max() < hinfnorm(Gnew)[0]
    assert np.all(bndsnew.frdata[0, 1].real <= mu1 * (1 + 1e-8))

    # the order is asked interactively by mu-Tools; 2 here
    dsyslnew, dsysr = musynfit("first", dvec, sens, blk, Nmeas, Ncon, order=2)
    muic = mmult(dsyslnew, System, minv(dsysr))
    assert (muic.noutputs, muic.ninputs) == (System.noutputs, System.ninputs)

    # second iteration, with the thesis' gamma range
    Knew2, Gnew2, gfin2, *_ = hinfsyn(muic, Nmeas, Ncon, .5, 2, .01)
    assert 0.5 <= gfin2 <= 2
    # mu is invariant under D-scales that commute with the structure, so the
    # scaled closed loop Gnew2 and the unscaled one F_l(System, Knew2) have
    # the same mu, and it is below gfin2 (D = I on the scaled loop)
    CL2 = lower_lft(System, Knew2, Nmeas, Ncon)
    assert np.max(np.linalg.eigvals(CL2.A).real) < 0
    b_scaled, *_ = mu(frsp(Gnew2, omega), blk)
    b_plain, *_ = mu(frsp(CL2, omega), blk)
    np.testing.assert_allclose(b_scaled.frdata[0, 0].real, b_plain.frdata[0, 0].real, rtol=1e-5)
    assert b_plain.frdata[0, 0].real.max() <= gfin2 * (1 + 1e-3)
    # the D-scales did their job: robust performance improved
    assert b_plain.frdata[0, 0].real.max() < mu1.max()
