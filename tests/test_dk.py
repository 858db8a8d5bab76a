"""Tests of DK-iteration (``dkiter``, ``scaled_plant``; the D-scale fit is
tested in test_dscale.py).

References are independent of the code under test: the frequency-response
LFT of the plant and controller, SLICOT ``sb10ad`` (through python-control,
in a subprocess), published values of Skogestad and Postlethwaite's
distillation example, brute-force scans of the scaled bound, and the
nominal-performance H-infinity optimum as a lower bound on mu.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import control


# ============================================================================
# DK-iteration, dkiter
# ============================================================================
#
# Literature problem: Skogestad and Postlethwaite, "Multivariable Feedback
# Control", 2nd ed. (2005), section 8.12.4, Tables 8.1 (p. 325, the MATLAB
# generalized plant) and 8.2 (the DK-iteration): the distillation column
# G(s) = 1/(75 s + 1) [[87.8, -86.4], [108.2, -109.6]] with diagonal input
# uncertainty w_I = (s + 0.2)/(0.5 s + 1) and performance weight
# w_P = 0.5 (10 s + 1)/(10 s + 1e-5) (the book's code, the integrator moved
# slightly off the axis), blk = [1 1; 1 1; 2 2], D-scales of order 4.
#
# Published values used here, with the reason for each tolerance:
# * the first design is the plain H-infinity one: its gamma is compared with
#   SLICOT sb10ad (python-control's hinfsyn, in a subprocess) to 1e-3, the
#   relative accuracy our hinfsyn designs at;
# * the final mu: Table 8.2 of the book is usually quoted as ending at
#   mu = 0.974 after three iterations with 4th-order fits (the book's text
#   itself could not be re-checked while writing this test), and dkpy
#   (decargroup/dkpy, doc/examples.rst, which reproduces Table 8.2 with 3
#   iterations, 4th-order fits, 61 frequencies in [1e-3, 1e3]) reports
#   mu = 1.0133 and, in another version, 1.0368. DK-iteration is not unique
#   (D-scale fits, synthesis tolerance, frequency grid), so the test asks
#   for a final peak in [0.97, 1.04], well below the 1.18 of the first,
#   plain H-infinity design. (We reach 1.0288 after 3 designs and 1.0243
#   after 4.)

from fourdof_edu._validate import check_blk
from fourdof_edu.dk import DK_RTOL, DKIteration, DKResult, dkiter, scaled_plant
from fourdof_edu.mu import mussv
from fourdof_edu.lti import nd2sys, daug
from fourdof_edu.interconnect import sysic

SP_BLK = [[1, 1], [1, 1], [2, 2]]
SP_OMEGA = np.logspace(-3, 3, 61)


def skogestad_distillation(wp_gain=0.5):
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    G = daug(nd2sys([1], [75, 1]), nd2sys([1], [75, 1])) * control.ss([], [], [], G0)
    wi = nd2sys([1, 0.2], [0.5, 1])
    wp = nd2sys([10, 1], [10, 1e-5], wp_gain)
    return sysic({"G": G, "Wi": daug(wi, wi), "Wp": daug(wp, wp)},
                 inputvar="[ud{2}; w{2}; u{2}]",
                 outputvar="[Wi; Wp; -G - w]",
                 input_to={"G": "[u + ud]", "Wi": "[u]", "Wp": "[G + w]"})


def lft_response(P, K, nmeas, ncon, omega):
    """F_l(P, K)(jw) from the frequency responses of P and K (no state space)."""
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    out = []
    for w in omega:
        Pj = P.C @ np.linalg.solve(1j * w * np.eye(P.nstates) - P.A, P.B) + P.D
        Kj = K.C @ np.linalg.solve(1j * w * np.eye(K.nstates) - K.A, K.B) + K.D
        P11, P12 = Pj[:nz, :nw], Pj[:nz, nw:]
        P21, P22 = Pj[nz:, :nw], Pj[nz:, nw:]
        out.append(P11 + P12 @ Kj @ np.linalg.solve(np.eye(nmeas) - P22 @ Kj, P21))
    return np.array(out)


def response(sys, omega):
    return np.array([sys.C @ np.linalg.solve(1j * w * np.eye(sys.nstates) - sys.A, sys.B)
                     + sys.D for w in omega])


def slicot_gamma(P, nmeas, ncon, timeout=60):
    """Optimal gamma of SLICOT sb10ad (via python-control), in a subprocess."""
    code = (
        "import json, sys, numpy as np, control\n"
        "d = json.loads(sys.stdin.read())\n"
        "P = control.ss(*(np.array(d[k]) for k in 'ABCD'))\n"
        "K, CL, gam, rcond = control.hinfsyn(P, d['nmeas'], d['ncon'])\n"
        "print(json.dumps(float(gam)))\n")
    data = {k: getattr(P, k).tolist() for k in "ABCD"}
    data.update(nmeas=nmeas, ncon=ncon)
    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(data),
                         capture_output=True, text=True, timeout=timeout, check=True)
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def sp_run():
    P = skogestad_distillation()
    return P, dkiter(P, 2, 2, SP_BLK, SP_OMEGA, iterations=4, order=4, progress=False)


def test_dkiter_skogestad_distillation_published_values(sp_run):
    P, res = sp_run
    first = res.history[0]
    # first design: plain H-infinity, gamma as SLICOT's
    assert first.gamma == pytest.approx(slicot_gamma(P, 2, 2), rel=1.5e-3)
    assert first.mu_peak == pytest.approx(1.18, abs=0.01)
    # published DK result (see the header of this section for the sources)
    assert 0.97 <= res.mu_peak <= 1.04
    assert res.mu_peak < first.mu_peak - 0.1


def test_dkiter_mu_decreases_and_history_is_consistent(sp_run):
    P, res = sp_run
    h = res.history
    assert isinstance(res, DKResult) and all(isinstance(r, DKIteration) for r in h)
    assert [r.iteration for r in h] == list(range(1, len(h) + 1))
    peaks = [r.mu_peak for r in h]
    assert all(b < a for a, b in zip(peaks, peaks[1:]))
    assert res.best_iteration == h[int(np.argmin(peaks))].iteration
    assert res.stop_reason in ("iteration limit", "no improvement", "mu below 1")
    for r in h:
        # the refined peak: never below the grid's maximum, inside its range
        assert r.mu_peak == r.peak.upper and r.mu_peak_frequency == r.peak.frequency
        assert r.mu_peak >= r.mu_upper.max()
        assert r.peak.grid_upper == r.mu_upper.max()
        assert SP_OMEGA[0] <= r.mu_peak_frequency <= SP_OMEGA[-1]
        assert r.mu_lower_peak <= r.mu_peak * (1 + 1e-8)
        assert r.seconds > 0
    # a fit follows every design but the last; 4th order on the two
    # uncertainty blocks, none on the performance block
    for r in h[:-1]:
        assert r.fit_orders == (4, 4) and len(r.fit_errors_db) == 2
        assert all(e == f.error_db_max for e, f in zip(r.fit_errors_db, r.dscale_fits))
    assert h[-1].fit_orders == () and h[-1].dscale_fits == ()
    # controller order: P's states plus, per 1x1 block, the fit on each side
    assert h[0].controller_order == P.nstates
    for prev, r in zip(h, h[1:]):
        assert r.controller_order == P.nstates + sum(2 * n for n in prev.fit_orders)
    assert res.K.nstates == h[res.best_iteration - 1].controller_order


def test_dkiter_mu_is_that_of_the_returned_closed_loop(sp_run):
    P, res = sp_run
    # CL is the closed loop of the ORIGINAL plant with K (frequency-response LFT)
    w = SP_OMEGA[::6]
    np.testing.assert_allclose(response(res.CL, w), lft_response(P, res.K, 2, 2, w),
                               rtol=1e-8, atol=1e-10)
    assert np.max(np.linalg.eigvals(res.CL.A).real) < 0
    again = mussv(res.CL, SP_BLK, SP_OMEGA)
    np.testing.assert_allclose(res.mu.upper, again.upper, rtol=1e-9)
    assert res.mu_peak == pytest.approx(res.history[res.best_iteration - 1].mu_peak, rel=1e-12)


def test_dkiter_mu_is_below_the_gamma_of_the_scaled_design(sp_run):
    # mu(CL) <= sigma_max(D_L CL D_R^-1) <= gamma at every frequency, for any
    # D that commutes with the structure: the scaled design's gamma bounds mu
    P, res = sp_run
    for r in res.history:
        assert r.mu_peak <= r.gamma * (1 + 2e-3)


def test_scaled_plant_closes_to_the_scaled_closed_loop(sp_run):
    P, res = sp_run
    fits = [f.system for f in res.history[0].dscale_fits]
    Ps = scaled_plant(P, 2, 2, SP_BLK, fits)
    w = np.logspace(-2, 2, 7)
    K = res.K
    d = np.array([[complex(f(1j * x)) for f in fits] for x in w])
    DL = [np.diag([d[k, 0], d[k, 1], 1, 1]) for k in range(w.size)]
    DRinv = [np.diag([1 / d[k, 0], 1 / d[k, 1], 1, 1]) for k in range(w.size)]
    expected = [DL[k] @ M @ DRinv[k] for k, M in enumerate(lft_response(P, K, 2, 2, w))]
    np.testing.assert_allclose(lft_response(Ps, K, 2, 2, w), expected, rtol=1e-8, atol=1e-10)


def test_dkiter_stops_when_mu_is_below_one():
    # a milder performance weight: robust performance is achievable
    P = skogestad_distillation(wp_gain=0.25)
    res = dkiter(P, 2, 2, SP_BLK, SP_OMEGA, iterations=4, order=2, progress=False)
    assert res.stop_reason == "mu below 1"
    assert res.history[-1].mu_peak < 1 and res.mu_peak < 1
    assert all(r.mu_peak >= 1 for r in res.history[:-1])
    assert np.max(mussv(res.CL, SP_BLK, SP_OMEGA).upper) < 1


@pytest.fixture(scope="module")
def stopping_runs():
    """The milder column (w_P halved: mu < 1 from the first, plain H-infinity
    design) under each stopping rule, 4 designs at most."""
    P = skogestad_distillation(wp_gain=0.25)

    def run(**kw):
        return dkiter(P, 2, 2, SP_BLK, SP_OMEGA, iterations=4, order=2, **kw)
    return {"default": run(), "no target": run(target=None),
            "no target, rtol 0.5": run(target=None, rtol=0.5)}


def test_dkiter_without_a_target_goes_on_while_mu_improves(stopping_runs):
    stop, on = stopping_runs["default"], stopping_runs["no target"]
    # the default stops at the first design, whose mu is already below 1
    assert stop.stop_reason == "mu below 1" and len(stop.history) == 1
    assert stop.mu_peak < 1
    # no target: more designs and a strictly lower refined peak (each of its
    # designs improved by more than DK_RTOL, so it ran to the limit)
    assert len(on.history) > len(stop.history)
    assert on.mu_peak < stop.mu_peak * (1 - DK_RTOL)
    assert on.stop_reason == "iteration limit" and len(on.history) == 4
    assert on.best_iteration > 1
    # the first design is the same plain H-infinity design in both
    assert on.history[0].mu_peak == stop.history[0].mu_peak


def test_dkiter_a_large_rtol_stops_sooner(stopping_runs):
    loose, fine = stopping_runs["no target, rtol 0.5"], stopping_runs["no target"]
    # the second design improves on the first by a few percent: more than
    # the default rtol = 1e-3, less than 50 %
    first, second = (h.mu_peak for h in fine.history[:2])
    assert DK_RTOL < 1 - second / first < 0.5
    assert loose.stop_reason == "no improvement" and len(loose.history) == 2
    assert len(loose.history) < len(fine.history)
    # rtol decides only when to stop: the same designs up to there
    for a, b in zip(loose.history, fine.history):
        assert a.mu_peak == pytest.approx(b.mu_peak, rel=1e-9)
    assert loose.mu_peak > fine.mu_peak


RTOL_WORDS = (r"rtol is the relative improvement of the mu peak below which DK-iteration "
              r"stops \(0\.01: stop when a design lowers the peak by less than 1 %; an "
              r"improvement of 100 % or more can never be reached\); use rtol=0 to go on "
              r"while mu decreases at all\.")


@pytest.mark.parametrize("rtol, exc, match", [
    (-1e-3, ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but got -0\.001\. "
     + RTOL_WORDS),
    (-1, ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but got -1\. "
     + RTOL_WORDS),                                    # as given, not -1.0
    (np.float64(-0.5), ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but "
     r"got -0\.5\. " + RTOL_WORDS),                   # not "np.float64(-0.5)"
    (float("nan"), ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but got "
     r"nan\. " + RTOL_WORDS),
    # an improvement of 100 % or more can never be reached: every run would
    # stop after its second design
    (1, ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but got 1\. "
     + RTOL_WORDS),
    (1.5, ValueError, r"Parameter rtol should be finite, >= 0 and < 1, but got 1\.5\. "
     + RTOL_WORDS),
    (True, TypeError, r"Parameter rtol should be a real number, but got bool True\."),
    ("1e-3", TypeError, r"Parameter rtol should be a real number, but got str '1e-3'\."),
])
def test_dkiter_rtol_is_checked_before_any_design(rtol, exc, match):
    with pytest.raises(exc) as err:
        dkiter(skogestad_distillation(), 2, 2, SP_BLK, SP_OMEGA, rtol=rtol)
    assert re.fullmatch(match, str(err.value)), str(err.value)


TARGET_WORDS = (r"target is the mu peak below which DK-iteration stops \(1: robust "
                r"performance reached\); use target=None for no target \(go on while mu "
                r"improves by more than rtol\)\.")


@pytest.mark.parametrize("target, exc, match", [
    (0, ValueError, r"Parameter target should be finite and > 0, but got 0\. " + TARGET_WORDS),
    (-1, ValueError, r"Parameter target should be finite and > 0, but got -1\. "
     + TARGET_WORDS),
    (-0.5, ValueError, r"Parameter target should be finite and > 0, but got -0\.5\. "
     + TARGET_WORDS),
    (float("inf"), ValueError, r"Parameter target should be finite and > 0, but got inf\. "
     + TARGET_WORDS),
    (True, TypeError, r"Parameter target should be a real number, but got bool True\."),
])
def test_dkiter_target_is_checked_before_any_design(target, exc, match):
    with pytest.raises(exc) as err:
        dkiter(skogestad_distillation(), 2, 2, SP_BLK, SP_OMEGA, target=target)
    assert re.fullmatch(match, str(err.value)), str(err.value)


def test_dkiter_rtol_just_below_one_is_accepted():
    assert dkmod.check_rtol(0.999) == 0.999 and dkmod.check_rtol(0) == 0.0
    assert dkmod.check_target(None) is None and dkmod.check_target(2) == 2.0


def test_dkiter_rtol_zero_goes_on_while_mu_decreases_at_all():
    # the small two-block problem of dkiter's docstring: three designs, each
    # lower than the last, so rtol = 0 runs to the limit
    P = control.ss([[-1.0]], [[0.5, 1.0, 1.0]], [[0.5], [1.0], [1.0]],
                   [[0.0, 0.0, 0.5], [0.0, 0.0, 0.1], [0.0, 0.1, 0.0]])
    w = np.logspace(-2, 2, 30)
    res = dkiter(P, 1, 1, [[1, 1], [1, 1]], w, iterations=3, order=1,
                 target=None, rtol=0)
    peaks = [h.mu_peak for h in res.history]
    assert res.stop_reason == "iteration limit" and len(peaks) == 3
    assert peaks[0] > peaks[1] > peaks[2]
    assert dkiter(P, 1, 1, [[1, 1], [1, 1]], w, iterations=3, order=1,
                  target=0.3).stop_reason == "mu below 0.3"


def test_dkiter_single_full_block_is_one_hinf_design(capsys):
    # one full block over all of w -> z: no D-scale to fit, mu = sigma_max,
    # the iteration stops after the H-infinity design; progress prints a
    # plain line per iteration
    P = skogestad_distillation()
    res = dkiter(P, 2, 2, [[4, 4]], SP_OMEGA, iterations=3, progress=True)
    assert len(res.history) == 1 and res.stop_reason == "no improvement"
    sig = np.linalg.svd(response(res.CL, SP_OMEGA), compute_uv=False)[:, 0]
    np.testing.assert_allclose(res.mu.upper, sig, rtol=1e-6)
    assert res.mu_peak <= res.history[0].gamma * (1 + 2e-3)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "DK-iteration 1" in out and "mu peak" in out
    assert "\r" not in out


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(blk=[[1, 1], [1, 1], [1, 1]]), ValueError, r"closed loop w -> z of P .* is 4-by-4: it has 4 rows but blk needs 3"),
    (dict(blk=[[1, 1], [0, 2], [2, 2]]), ValueError, "Row 1 of parameter blk is \\[0, 2\\]"),
    (dict(blk=[[1.5, 1], [1, 1], [2, 2]]), ValueError, "integers"),
    (dict(blk="full"), TypeError, "blk"),
    (dict(omega=np.logspace(3, -3, 61)), ValueError, "strictly increasing"),
    (dict(omega=np.r_[0.0, np.logspace(-3, 3, 60)]), ValueError, "frequencies > 0 here"),
    (dict(omega=np.logspace(-3, 3, 9)), ValueError, "needs at least 10"),
    (dict(iterations=0), ValueError, "iterations is 0"),
    (dict(iterations=2.5), TypeError, "iterations"),
    (dict(order=9), ValueError, "order is 9 but should be between 0 and 8"),
    (dict(order=[4, 4, 4]), ValueError, "order has 3 entries but should have 2"),
    (dict(nmeas=True), TypeError, "nmeas"),
    (dict(nmeas=6), ValueError, "at least one output z must remain"),
])
def test_dkiter_error_messages(kwargs, exc, match):
    args = dict(P=skogestad_distillation(), nmeas=2, ncon=2, blk=SP_BLK,
                omega=SP_OMEGA, iterations=2, order=4, progress=False)
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        dkiter(**args)


# ============================================================================
# D-scales where mu does not depend on them (issue 13, pendulum-nd)
# ============================================================================

from fourdof_edu import designs
from fourdof_edu.hinf import hinfsyn
import fourdof_edu.dk as dkmod


def brute_sigma(M, blocks, d):
    """sigma_max(D_L M D_R^-1) of one matrix, D built entry by entry."""
    left = np.concatenate([[di] * b.c for di, b in zip(d, blocks)])
    right = np.concatenate([[di] * b.r for di, b in zip(d, blocks)])
    return np.linalg.norm(np.diag(left) @ M @ np.diag(1 / right), 2)


def test_flattened_scales_keep_the_bound_and_move_towards_a_constant():
    rng = np.random.default_rng(7)
    blocks = check_blk([[1, 1], [2, 1], [2, 3]])
    N = 25
    M = rng.standard_normal((N, 5, 5)) + 1j * rng.standard_normal((N, 5, 5))
    # frequencies where the loop is block triangular (z_1 does not see the
    # other inputs): there block 1's scale can go to infinity at no cost
    M[:10, 0, 1:] = 0.0
    scales = np.vstack([10 ** rng.uniform(-3, 3, N), 10 ** rng.uniform(-1, 1, N), np.ones(N)])
    flat = dkmod._flatten_scales(M, blocks, scales, rtol=1e-2)
    for k in range(N):
        before = brute_sigma(M[k], blocks, scales[:, k])
        after = brute_sigma(M[k], blocks, flat[:, k])
        assert after <= before * (1 + 1e-2) * (1 + 1e-12)
    # each scale moved towards its block's median, never past it
    med = np.median(np.log(scales), axis=1)
    for i in range(2):
        lb, la = np.log(scales[i]), np.log(flat[i])
        assert np.all(np.abs(la - med[i]) <= np.abs(lb - med[i]) + 1e-12)
        assert np.all((la - lb) * (med[i] - lb) >= -1e-12)
    np.testing.assert_array_equal(flat[-1], 1.0)
    # the point of flattening: less spread than the raw scales
    assert np.ptp(np.log(flat[0])) < np.ptp(np.log(scales[0]))


def test_flattening_stops_at_the_edge_of_the_allowed_interval():
    # 2x2 matrices with 1x1 blocks: sigma_max(D M D^-1) depends on d through
    # d M12 and M21 / d only. Frequencies 0 and 1: block triangular, any
    # large d is optimal, their scale 1e6 sets the median. Frequency 2 has
    # an interior optimum d*; pulled towards the band around 1e6, it stops
    # where a brute-force scan of log d finds the bound 1 % above its value
    # at d*.
    M = np.array([[[0.3, 0.0], [0.5, 1.0]], [[0.3, 0.0], [0.5, 1.0]],
                  [[0.3, 2.0], [0.5, 1.0]]], dtype=complex)
    blocks = check_blk([[1, 1], [1, 1]])
    xs = np.linspace(-10, 10, 40001)
    sig = np.array([brute_sigma(M[2], blocks, [np.exp(x), 1.0]) for x in xs])
    dstar = np.exp(xs[np.argmin(sig)])
    s = np.array([[1e6, 1e6, dstar], [1, 1, 1]])
    flat = dkmod._flatten_scales(M, blocks, s, rtol=1e-2)
    np.testing.assert_allclose(flat[0, :2], 1e6)          # inside the band already
    goal = np.log(1e6) - dkmod._DK_FLAT_DECADES * np.log(10.0)
    ok = (sig <= sig.min() * 1.01) & (xs <= goal)
    edge = xs[ok].max()                                  # moving up from d*
    assert np.log(dstar) < edge < goal                    # the bound stops it
    assert np.log(flat[0, 2]) == pytest.approx(edge, abs=2e-3)
    assert brute_sigma(M[2], blocks, flat[:, 2]) <= sig.min() * 1.01 * (1 + 1e-9)


def test_scales_within_the_band_are_not_moved():
    # designs whose D-scales already lie within _DK_FLAT_DECADES of their
    # median get exactly the D-scales they got before the remedy
    rng = np.random.default_rng(3)
    blocks = check_blk([[1, 1], [1, 1], [2, 2]])
    M = rng.standard_normal((30, 4, 4)) + 1j * rng.standard_normal((30, 4, 4))
    # spread over less than the band's half-width either side of 1: every
    # scale is within the band around any median of them
    room = 0.49 * dkmod._DK_FLAT_DECADES
    scales = np.vstack([10 ** rng.uniform(-room, room, (2, 30)), np.ones((1, 30))])
    np.testing.assert_array_equal(dkmod._flatten_scales(M, blocks, scales), scales)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pendulum-input", "article-incomplete"])
def test_flattening_does_not_worsen_designs_that_worked_before(name, monkeypatch):
    # the same design with the D-scales as mussv returns them (the remedy
    # switched off) and as dkiter now fits them: no worse than before
    d = designs.build(name)
    args = (d.P, d.nmeas, d.ncon, d.blk, d.omega)
    kw = dict(iterations=d.spec["dk"]["iterations"], order=d.spec["dk"]["order"])
    now = dkiter(*args, **kw)
    monkeypatch.setattr(dkmod, "_flatten_scales", lambda M, blocks, scales: scales)
    before = dkiter(*args, **kw)
    assert now.mu_peak <= before.mu_peak * (1 + 1e-3)
    assert now.history[0].mu_peak == pytest.approx(before.history[0].mu_peak, rel=1e-12)


@pytest.fixture(scope="module")
def nd_run():
    d = designs.build("pendulum-nd")
    return d, d.synthesize("dk", cache=False)


def test_pendulum_nd_dk_lowers_mu_below_the_first_design(nd_run):
    # issue 13 section 3: DK used to keep iteration 1 (mu 2.55); the D-scales
    # span about 9 decades where mu does not depend on them
    d, r = nd_run
    h = r.dk.history
    assert len(h) >= 2 and r.dk.best_iteration >= 2
    first, best = h[0], h[r.dk.best_iteration - 1]
    assert r.mu_peak == best.mu_peak < first.mu_peak
    # verified independently of the refinement: the first design's mu is at
    # least its certified lower bound (a destabilising perturbation), the
    # final one at most its upper bound on a 20 times finer grid plus the
    # refined peak's margin
    fine = np.logspace(np.log10(d.omega[0]), np.log10(d.omega[-1]), 20 * d.omega.size)
    final = mussv(r.CL, d.blk, fine)
    assert np.max(final.upper) <= r.mu_peak * (1 + 1e-6)
    assert first.mu_lower_peak > 2.0 * r.mu_peak
    # thesis 6.3: robust performance reached with 30 % uncertainty
    assert r.mu_peak < 1


def test_pendulum_nd_final_mu_is_the_nominal_performance_limit(nd_run):
    # mu >= sigma_max of the performance block alone for ANY controller, and
    # the best such controller (H-infinity on the plant without the
    # uncertainty channel) reaches gamma_nom: the DK result cannot be below
    # it, and it comes within 1 % of it
    d, r = nd_run
    P = d.P
    Pn = control.StateSpace(P.A, P.B[:, 1:], P.C[1:], P.D[1:, 1:])
    nominal = hinfsyn(Pn, d.nmeas, d.ncon).gamma
    assert nominal * (1 - 2e-3) <= r.mu_peak <= nominal * 1.01
