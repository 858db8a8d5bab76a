"""Tests of the weight shapes: lowpass, highpass, bandpass, makeweight.

Gains are checked by direct evaluation of C (sI - A)^-1 B + D at 0, at the
specified corner or crossover, and at infinity (the D matrix), and whole
responses against the closed-form transfer functions of the thesis weights.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fourdof_edu.weights import lowpass, highpass, bandpass, makeweight


def gain_at(W, w):
    """|W(j w)| for scalar or array w, evaluated directly."""
    w = np.atleast_1d(w)
    n = W.nstates
    return np.array([abs((W.C @ np.linalg.solve(1j * wk * np.eye(n) - W.A, W.B) + W.D)[0, 0])
                     for wk in w])


def value_at(W, s):
    n = W.nstates
    return np.array([(W.C @ np.linalg.solve(sk * np.eye(n) - W.A, W.B) + W.D)[0, 0]
                     for sk in np.atleast_1d(s)])


def assert_stable_proper_siso(W, order):
    assert (W.ninputs, W.noutputs, W.nstates) == (1, 1, order)
    assert W.isctime(strict=True)
    assert np.all(np.linalg.eigvals(W.A).real < 0)
    assert np.all(np.isfinite(W.D))


# ----------------------------------------------------------------------------
# makeweight
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("order", [1, 2, 3, 5])
@pytest.mark.parametrize("dc, wc, hf", [(100, 0.1, 0.5), (0.01, 10, 20), (1e4, 1e-3, 0),
                                        (0, 2.0, 3.0), (2.0, 1e3, 0.1)])
def test_makeweight_gains_at_zero_crossover_and_infinity(dc, wc, hf, order):
    W = makeweight(dc, wc, hf, order)
    assert_stable_proper_siso(W, order)
    assert gain_at(W, 0.0)[0] == pytest.approx(dc, rel=1e-12, abs=1e-14)
    assert gain_at(W, wc)[0] == pytest.approx(1.0, rel=1e-12)
    assert abs(W.D[0, 0]) == pytest.approx(hf, rel=1e-12, abs=1e-14)
    # monotonic between the two ends: it crosses 1 only once
    w = np.logspace(np.log10(wc) - 4, np.log10(wc) + 4, 400)
    g = gain_at(W, w)
    assert np.count_nonzero(np.diff(np.sign(g - 1))) <= 1


def test_makeweight_first_order_closed_form():
    # |W(j w)|^2 = (hf^2 w^2 + a^2 dc^2) / (w^2 + a^2); with dc=100, hf=0.5,
    # w_c = 0.1: a = 0.1 * sqrt((1 - 0.25) / (1e4 - 1)).
    a = 0.1 * np.sqrt(0.75 / 9999)
    W = makeweight(100, 0.1, 0.5)
    s = 1j * np.logspace(-6, 3, 300)
    np.testing.assert_allclose(value_at(W, s), (0.5 * s + a * 100) / (s + a), rtol=1e-12)


def test_makeweight_matches_matlab_first_order_example():
    # MATLAB: makeweight(100, 10, 0.1) is (0.1 s + 9.95)/(s + 0.0995)
    # (coefficients as MATLAB prints them, 3 significant digits)
    W = makeweight(100, 10, 0.1)
    assert W.A[0, 0] == pytest.approx(-0.0995, rel=5e-4)
    s = 1j * np.logspace(-4, 3, 50)
    np.testing.assert_allclose(value_at(W, s), (0.1 * s + 9.95) / (s + 0.0995), rtol=1e-3)


def test_makeweight_mag_keyword_sets_the_crossing_gain():
    W = makeweight(0.1, 5.0, 10.0, 2, mag=3.0)
    assert gain_at(W, 5.0)[0] == pytest.approx(3.0, rel=1e-12)
    assert gain_at(W, 0.0)[0] == pytest.approx(0.1, rel=1e-12)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(st.floats(-6, 6), st.floats(-3, 3), st.floats(-6, 6), st.integers(1, 4),
       st.booleans())
def test_makeweight_property(log_dc, log_wc, log_hf, order, rising):
    lo, hi = sorted([10 ** -abs(log_dc) * 0.999, 10 ** abs(log_hf) * 1.001])
    dc, hf = (lo, hi) if rising else (hi, lo)
    wc = 10 ** log_wc
    W = makeweight(dc, wc, hf, order)
    assert np.all(np.linalg.eigvals(W.A).real < 0)
    # A state-space value C x + D u near DC is a difference of terms of size
    # up to max(dc, hf): its absolute error is a few eps times that.
    tol = 10 * order * np.finfo(float).eps * (dc + hf)
    assert abs(gain_at(W, 0.0)[0] - dc) <= tol
    assert abs(gain_at(W, wc)[0] - 1.0) <= tol
    assert abs(W.D[0, 0]) == pytest.approx(hf, rel=1e-12)


def test_makeweight_errors():
    with pytest.raises(ValueError, match=r"dc_gain < mag < hf_gain .* or dc_gain > mag > hf_gain"):
        makeweight(0.5, 1.0, 0.9)
    with pytest.raises(ValueError, match=r"must pass through mag=1.0"):
        makeweight(1.0, 1.0, 10.0)
    with pytest.raises(ValueError, match=r"crossover is 0.0.*on or right of the imaginary axis"
                                         r".*stable and proper \(thesis 4.2.2\)"):
        makeweight(10, 0, 0.1)
    with pytest.raises(ValueError, match=r"crossover is -1.0"):
        makeweight(10, -1, 0.1)
    with pytest.raises(ValueError, match=r"hf_gain is infinite: .*improper.*1/\(s \+ 1e-4\)"):
        makeweight(0.1, 1, np.inf)
    with pytest.raises(ValueError, match=r"dc_gain is infinite: .*integrator"):
        makeweight(np.inf, 1, 0.1)
    with pytest.raises(ValueError, match=r"dc_gain is NaN"):
        makeweight(np.nan, 1, 0.1)
    with pytest.raises(ValueError, match=r"hf_gain is -2.0, but it is a gain magnitude"):
        makeweight(10, 1, -2.0)
    with pytest.raises(ValueError, match=r"order is 0 but should be at least 1 \(the number of first-order sections\)"):
        makeweight(10, 1, 0.1, 0)
    with pytest.raises(TypeError, match=r"order should be an integer \(the number of first-order sections\)"):
        makeweight(10, 1, 0.1, 1.5)
    with pytest.raises(TypeError, match=r"order should be an integer \(the number of first-order sections\)"):
        makeweight(10, 1, 0.1, True)
    with pytest.raises(TypeError, match=r"crossover should be a real number"):
        makeweight(10, "fast", 0.1)


# ----------------------------------------------------------------------------
# lowpass
# ----------------------------------------------------------------------------

def test_lowpass_is_thesis_wc():
    # thesis 5.1: first order low pass, LF gain 10, bandwidth 1e-4 rad/s
    Wc = lowpass(10, 1e-4)
    assert_stable_proper_siso(Wc, 1)
    s = 1j * np.logspace(-7, 2, 300)
    np.testing.assert_allclose(value_at(Wc, s), 10 / (1e4 * s + 1), rtol=1e-13)


def test_lowpass_is_appendix_b_wf_and_wctheta():
    # Wf = nd2sys(10, [1 .01]) = 10/(s + 0.01); Wctheta = nd2sys(50, [100 1])
    s = 1j * np.logspace(-4, 3, 200)
    np.testing.assert_allclose(value_at(lowpass(1000, 0.01), s), 10 / (s + 0.01), rtol=1e-13)
    np.testing.assert_allclose(value_at(lowpass(50, 0.01), s), 50 / (100 * s + 1), rtol=1e-13)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_lowpass_corner_and_floor(order):
    W = lowpass(10, 2.0, order)
    assert_stable_proper_siso(W, order)
    assert gain_at(W, 0.0)[0] == pytest.approx(10, rel=1e-13)
    # n poles at -2: |W(2j)| = 10 / sqrt(2)^n
    assert gain_at(W, 2.0)[0] == pytest.approx(10 / 2 ** (order / 2), rel=1e-13)
    assert W.D[0, 0] == 0.0
    V = lowpass(10, 2.0, order, hf_gain=0.01)
    assert abs(V.D[0, 0]) == pytest.approx(0.01, rel=1e-13)
    s = 1j * np.logspace(-2, 4, 100)
    d, h = 10 ** (1 / order), 0.01 ** (1 / order)
    np.testing.assert_allclose(value_at(V, s), ((h * s + 2 * d) / (s + 2)) ** order, rtol=1e-12)


def test_lowpass_errors():
    with pytest.raises(ValueError, match=r"bandwidth is 0.0.*pole on or right of the imaginary axis"):
        lowpass(10, 0.0)
    with pytest.raises(ValueError, match=r"bandwidth is -0.001.*stable and proper"):
        lowpass(10, -1e-3)
    with pytest.raises(ValueError, match=r"hf_gain=20.0 must be smaller than dc_gain=10.0"):
        lowpass(10, 1, hf_gain=20)
    with pytest.raises(ValueError, match=r"dc_gain is 0, but it must be > 0"):
        lowpass(0, 1)
    with pytest.raises(ValueError, match=r"dc_gain is infinite.*integrator.*1/\(s \+ 1e-4\)"):
        lowpass(np.inf, 1)
    with pytest.raises(ValueError, match=r"bandwidth is nan|bandwidth is NaN"):
        lowpass(1, np.nan)
    with pytest.raises(ValueError, match=r"bandwidth is inf"):
        lowpass(1, np.inf)
    with pytest.raises(TypeError, match=r"order should be an integer \(the number of first-order sections\)"):
        lowpass(1, 1, order=2.0)


# ----------------------------------------------------------------------------
# highpass
# ----------------------------------------------------------------------------

def test_highpass_is_appendix_b_wa():
    # Wa = nd2sys([1000, 1], [1, 1000], 0.0005): HF gain 0.5, LF gain 5e-7
    Wa = highpass(0.5, 1000, lf_gain=5e-7)
    assert_stable_proper_siso(Wa, 1)
    s = 1j * np.logspace(-5, 6, 300)
    # Near DC the value 5e-7 is computed as 0.5 - 0.4999995 (the D term
    # minus the dynamic term): absolute accuracy eps * 0.5, as for any
    # state-space realisation with D = 0.5, including mu-Tools' own.
    np.testing.assert_allclose(value_at(Wa, s), 0.0005 * (1000 * s + 1) / (s + 1000),
                               rtol=1e-13, atol=4 * np.finfo(float).eps * 0.5)
    assert gain_at(Wa, 0.0)[0] == pytest.approx(5e-7, rel=1e-12)


def test_highpass_thesis_article_wa_shape():
    # thesis 5.1: HF gain 1, LF gain about 5e-7
    Wa = highpass(1.0, 1000, lf_gain=5e-7)
    assert gain_at(Wa, 0.0)[0] == pytest.approx(5e-7, rel=1e-12)
    assert abs(Wa.D[0, 0]) == pytest.approx(1.0, rel=1e-15)
    g = gain_at(Wa, np.logspace(-4, 6, 200))
    assert np.all(np.diff(g) > 0)          # rises all the way: never rolls off


@pytest.mark.parametrize("order", [1, 3])
def test_highpass_corner(order):
    W = highpass(4.0, 10.0, order)
    assert_stable_proper_siso(W, order)
    assert gain_at(W, 10.0)[0] == pytest.approx(4.0 / 2 ** (order / 2), rel=1e-13)
    assert gain_at(W, 0.0)[0] == pytest.approx(0.0, abs=1e-15)
    s = 1j * np.logspace(-2, 4, 100)
    np.testing.assert_allclose(value_at(W, s), 4.0 * (s / (s + 10)) ** order, rtol=1e-12,
                               atol=10 * order * np.finfo(float).eps * 4.0)


def test_highpass_errors():
    with pytest.raises(ValueError, match=r"hf_gain is infinite.*improper \(like W = s\)"
                                         r".*s/\(1e-4 s \+ 1\)"):
        highpass(np.inf, 1)
    with pytest.raises(ValueError, match=r"corner is 0.0.*controller"):
        highpass(1, 0)
    with pytest.raises(ValueError, match=r"lf_gain=2.0 must be smaller than hf_gain=1.0"):
        highpass(1, 1, lf_gain=2)
    with pytest.raises(ValueError, match=r"lf_gain is -1.0, but it is a gain magnitude"):
        highpass(1, 1, lf_gain=-1)
    with pytest.raises(ValueError, match=r"hf_gain is NaN"):
        highpass(np.nan, 1)


# ----------------------------------------------------------------------------
# bandpass
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("order", [1, 2, 3])
def test_bandpass_peak_is_exact_and_the_maximum(order):
    W = bandpass(10.0, 1.0, 16.0, order)
    assert_stable_proper_siso(W, 2 * order)
    assert gain_at(W, 4.0)[0] == pytest.approx(10.0, rel=1e-13)
    w = np.logspace(-3, 4, 2001)
    assert gain_at(W, w).max() <= 10.0 * (1 + 1e-13)
    assert W.D[0, 0] == 0.0
    s = 1j * w[::20]
    np.testing.assert_allclose(value_at(W, s), 10 * (17 * s / ((s + 1) * (s + 16))) ** order,
                               rtol=1e-12)


def test_bandpass_like_thesis_wd():
    # Wd of Appendix B peaks just above the process bandwidth; a band pass
    # with corners at the zero/pole magnitudes 0.085 and 15 rad/s has its
    # peak at sqrt(0.085 * 15) rad/s.
    W = bandpass(0.7, 0.085, 15.0, order=2)
    assert gain_at(W, np.sqrt(0.085 * 15))[0] == pytest.approx(0.7, rel=1e-13)


def test_bandpass_errors():
    with pytest.raises(ValueError, match=r"low=2.0 must be smaller than high=1.0"):
        bandpass(1, 2, 1)
    with pytest.raises(ValueError, match=r"low is 0.0.*imaginary axis"):
        bandpass(1, 0, 1)
    with pytest.raises(ValueError, match=r"high is -5.0"):
        bandpass(1, 1, -5)
    with pytest.raises(ValueError, match=r"peak_gain is 0, but it must be > 0"):
        bandpass(0, 1, 2)
    with pytest.raises(ValueError, match=r"peak_gain is infinite"):
        bandpass(np.inf, 1, 2)
    with pytest.raises(ValueError, match=r"order is -1"):
        bandpass(1, 1, 2, -1)
