"""Tests of the shared input checks in fourdof_edu._validate."""

import importlib
import re
import sys

import numpy as np
import control
import pytest

from fourdof_edu._validate import as_statespace, as_real_vector, as_positive_float
from fourdof_edu.fourdof import FourDOF


def _response(sys, s):
    return np.asarray(sys(s)).reshape(sys.noutputs, sys.ninputs)


def test_constant_transfer_function_has_no_state():
    ss = as_statespace(control.tf([2.5], [1]))
    assert ss.nstates == 0
    assert ss.D[0, 0] == 2.5


def test_exact_common_factor_is_cancelled():
    # s/s is what control.ss2tf produces for a state that cancels; it must
    # not become a spurious pole at the origin
    ss = as_statespace(control.tf([1, 0], [1, 0]))
    assert ss.nstates == 0 and ss.D[0, 0] == 1.0
    ss = as_statespace(control.tf([2, 2], [1, 3, 2]))  # 2(s+1)/((s+1)(s+2))
    assert ss.nstates == 1
    assert np.allclose(np.linalg.eigvals(ss.A), [-2.0])


def test_near_cancellation_is_kept():
    # a weight may put a zero deliberately close to a pole
    ss = as_statespace(control.tf([1, 1.001], [1, 1]))
    assert ss.nstates == 1


def test_mimo_transfer_function_response():
    G = control.tf([[[1], [2.0]], [[1, 0], [1, 3]]],
                   [[[1, 2], [1]], [[1, 0], [1, 4, 5]]])
    ss = as_statespace(G)
    assert ss.nstates == 3  # 1/(s+2) and (s+3)/(s^2+4s+5); the constants and s/s need none
    for w in [0.01, 0.7, 3.0, 100.0]:
        assert np.allclose(_response(ss, 1j * w), _response(G, 1j * w), rtol=1e-12)


def test_static_gains():
    assert as_statespace(3.0).D.shape == (1, 1)
    assert as_statespace(np.eye(2)).D.shape == (2, 2)
    assert as_statespace([1.0, 2.0]).D.shape == (1, 2)


@pytest.mark.parametrize("bad, match", [
    ("abc", "Parameter G should be a control.StateSpace"),
    (np.zeros((2, 2, 2)), r"Parameter G has shape \(2, 2, 2\)"),
    (np.array([1.0, np.nan]), "Parameter G contains NaN"),
    (control.tf([1, 2, 3], [1, 1]), "Parameter G: entry \\(0, 0\\) .* is improper"),
])
def test_as_statespace_errors(bad, match):
    with pytest.raises((TypeError, ValueError), match=match):
        as_statespace(bad, "G")


def test_discrete_time_rejected():
    with pytest.raises(ValueError, match="discrete-time system"):
        as_statespace(control.ss([[0.5]], [[1]], [[1]], [[0]], 0.1), "K")


def test_vectors_and_floats():
    assert as_real_vector([1, 2], "x").shape == (2,)
    with pytest.raises(ValueError, match="Parameter x has shape"):
        as_real_vector([[1, 2], [3, 4]], "x")
    with pytest.raises(ValueError, match="Parameter tol should be finite and > 0"):
        as_positive_float(-1, "tol")
    with pytest.raises(TypeError, match="Parameter tol should be a real number"):
        as_positive_float("a", "tol")


@pytest.mark.parametrize("value, shown", [
    (0, "0"), (-1, "-1"), (-1.0, "-1.0"), (np.int64(-2), "-2"),
    (np.float64(-0.25), "-0.25"), (float("nan"), "nan"), (float("inf"), "inf")])
def test_as_positive_float_shows_the_value_as_given(value, shown):
    with pytest.raises(ValueError) as err:
        as_positive_float(value, "tol")
    assert str(err.value) == f"Parameter tol should be finite and > 0, but got {shown}."


def test_as_positive_float_bound_below_and_hint():
    assert as_positive_float(0, "rtol", allow_zero=True, below=1.0) == 0.0
    assert as_positive_float(0.5, "rtol", allow_zero=True, below=1.0) == 0.5
    with pytest.raises(ValueError) as err:
        as_positive_float(1, "rtol", allow_zero=True, below=1.0, hint="Use 0.1.")
    assert str(err.value) == ("Parameter rtol should be finite, >= 0 and < 1, but got 1. "
                              "Use 0.1.")
    with pytest.raises(ValueError) as err:
        as_positive_float(-3, "gain", hint="It is a gain.")
    assert str(err.value) == "Parameter gain should be finite and > 0, but got -3. It is a gain."


def test_unspecified_sampling_period_named():
    # dt=True has no period: the message must say so and say what to pass,
    # not only "continuous-time expected".
    K = control.ss([[0.5]], [[1.0, 0.0]], [[1.0], [0.0]], [[0.0, 0.0], [0.0, 0.0]], True)
    with pytest.raises(ValueError, match=r"unspecified sampling period \(dt=True\)"):
        as_statespace(K, "K")
    with pytest.raises(ValueError, match="Parameter K .*dt=True"):
        FourDOF(K, n_r=1, n_y=1, n_a=1, n_u=1)


@pytest.mark.parametrize("bad", [np.array([[1 + 1j]]), [[0.5, 2j]], 1j])
def test_complex_static_gain_rejected(bad):
    # np.asarray(..., dtype=float) would keep only the real part, silently
    with pytest.raises(TypeError, match="Parameter G has complex entries|should be a system or a real"):
        as_statespace(bad, "G")


def test_complex_array_with_zero_imaginary_part_is_real():
    assert as_statespace(np.array([[2.0 + 0j]]), "G").D[0, 0] == 2.0


# ----------------------------------------------------------------------------
# the shared building blocks (ARCHITECTURE.md, "One of each building block")
# ----------------------------------------------------------------------------

from fourdof_edu import _validate as v                       # noqa: E402
from conftest import random_stable_ss                         # noqa: E402


def dense(sys, omega):
    """Independent reference: one solve per frequency, no balancing."""
    n = sys.nstates
    return np.array([sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B) + sys.D
                     for w in omega])


@pytest.mark.parametrize("N", [3, 400])          # dense path and Schur path
def test_freqresp_matches_a_direct_solve(N):
    G = random_stable_ss(7, 6, 2, 3)
    w = np.logspace(-2, 2, N)
    H = v.freqresp(G, w)
    assert H.shape == (N, 2, 3)
    np.testing.assert_allclose(H, dense(G, w), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("N", [2, 400])
def test_freqresp_is_inf_exactly_at_an_axis_pole(N):
    # poles at 0 and +-2j, evaluated exactly there: inf, no warning, no NaN
    A = np.zeros((3, 3))
    A[1:, 1:] = [[0.0, 2.0], [-2.0, 0.0]]
    G = control.ss(A, np.ones((3, 1)), np.ones((1, 3)), 0)
    w = np.r_[0.0, 2.0, np.linspace(0.1, 1.9, N - 2)]
    with np.errstate(all="raise"):
        H = v.freqresp(G, w)
    assert np.all(np.isinf(H[:2])) and not np.any(np.isnan(H))
    assert np.all(np.isfinite(H[2:]))


def test_freqresp_discrete_and_transfer_function():
    G = random_stable_ss(3, 3, 1, 1)
    Gd = control.c2d(G, 0.1)
    w = np.linspace(0.1, 20, 7)
    z = np.exp(1j * w * 0.1)
    ref = np.array([Gd.C @ np.linalg.solve(zk * np.eye(3) - Gd.A, Gd.B) + Gd.D for zk in z])
    np.testing.assert_allclose(v.freqresp(Gd, w), ref, rtol=1e-10)
    T = control.tf([1.0, 2.0], [1.0, 0.0, 4.0])          # poles +-2j
    H = v.freqresp(T, [1.0, 2.0])
    assert H[0, 0, 0] == pytest.approx((1j + 2) / (3.0)) and np.isinf(H[1, 0, 0])


def test_lower_lft_equals_the_pointwise_formula():
    P = random_stable_ss(11, 5, 4, 5, d_scale=0.3)
    K = random_stable_ss(12, 3, 2, 2, d_scale=0.3)
    CL = v.lower_lft(P, K, 2, 2)
    assert CL.nstates == 8 and (CL.noutputs, CL.ninputs) == (2, 3)
    w = np.logspace(-1, 1, 5)
    for Pw, Kw, Fw in zip(dense(P, w), dense(K, w), dense(CL, w)):
        P11, P12, P21, P22 = Pw[:2, :3], Pw[:2, 3:], Pw[2:, :3], Pw[2:, 3:]
        ref = P11 + P12 @ Kw @ np.linalg.solve(np.eye(2) - P22 @ Kw, P21)
        np.testing.assert_allclose(Fw, ref, rtol=1e-9)


def test_lower_lft_rejects_mistakes_by_name():
    P = random_stable_ss(1, 2, 3, 3)
    K = random_stable_ss(2, 1, 1, 1)
    with pytest.raises(ValueError, match=r"Parameter nmeas is 4 but should be between 1 and 2 \(the measurements y"):
        v.lower_lft(P, K, 4, 1)
    with pytest.raises(TypeError, match=r"Parameter ncon should be an integer"):
        v.lower_lft(P, K, 1, 1.0)
    with pytest.raises(ValueError, match=r"Parameter K has 1 inputs and 1 outputs but should map"):
        v.lower_lft(P, K, 2, 1)
    loop = control.ss([], [], [], [[1.0]])          # u = y with y = u: singular
    Pl = control.ss([], [], [], [[0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(v.WellPosednessError, match="not well posed"):
        v.lower_lft(Pl, loop, 1, 1)


def test_check_count_words():
    assert v.check_count(np.int64(3), "n", "things") == 3
    with pytest.raises(TypeError, match=r"Parameter n should be an integer \(things\), but got bool"):
        v.check_count(True, "n", "things")
    with pytest.raises(ValueError, match=r"Parameter n is 0 but should be at least 1 \(things\)\."):
        v.check_count(0, "n", "things")
    with pytest.raises(ValueError, match=r"should be exactly 2"):
        v.check_count(3, "n", "things", low=2, high=2)
    # an empty range (a plant with one output has no room for z and y)
    with pytest.raises(ValueError, match=r"no value can work here") as err:
        v.check_count(1, "nmeas", "the measurements", high=0, hint="P has 1 output.")
    assert "between 1 and 0" not in str(err.value)


def test_check_partition_words():
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])          # 3 outputs, 2 inputs
    assert v.check_partition(P, np.int64(2), 1) == (2, 1)
    assert v.check_partition(np.zeros((3, 2)), 2, 1) == (2, 1)    # a matrix: its shape
    with pytest.raises(ValueError, match=r"^Parameter nmeas is 3 but should be between 1 and 2 "
                       r"\(the measurements y, the last nmeas outputs of P\)\. P has 3 outputs "
                       r"and 2 inputs, and at least one output z must remain"):
        v.check_partition(P, 3, 1)
    with pytest.raises(ValueError, match=r"^Parameter nu is 0 .* the last nu inputs of G\)\. "
                       r"G has 3 outputs"):
        v.check_partition(P, 1, 0, names=("ny", "nu"), pname="G")
    with pytest.raises(TypeError, match=r"but got float 1\.0; use ncon=1\.$"):
        v.check_partition(P, 1, 1.0)
    # one output: no room for z and y, said as such (not "between 1 and 0")
    with pytest.raises(ValueError, match=r"no value can work here"):
        v.check_partition(np.zeros((1, 2)), 1, 1)


def test_check_frequencies_words():
    w = v.check_frequencies([3, 0, 1])                  # any order, 0 allowed
    assert w.dtype == float and w.tolist() == [3.0, 0.0, 1.0]
    cases = [
        (dict(omega=[1.0, -2.0, -1.0]), ValueError,
         r"^Parameter omega should hold frequencies >= 0 \(rad/s; the response is evaluated "
         r"at s = j\*omega\), but omega\[1\] = -2\.0 \(2 of its 3 entries are negative\)"),
        (dict(omega=np.array([np.inf])), ValueError,
         r"^Parameter omega should hold finite frequencies \(rad/s\), but omega\[0\] = inf "
         r"\(1 of its 1 entry is NaN or infinite\)"),
        (dict(omega=[0.0, 1.0], allow_zero=False), ValueError,
         r"^Parameter omega should hold frequencies > 0 here .* omega\[0\] = 0\.0"),
        (dict(omega=[1.0, 1.0], increasing=True), ValueError,
         r"^Parameter omega should be strictly increasing, but omega\[1\] = 1\.0 <= "
         r"omega\[0\] = 1\.0"),
        (dict(omega=[]), ValueError, r"^Parameter omega is empty"),
        (dict(omega=np.ones((2, 2))), ValueError, r"^Parameter omega has shape \(2, 2\)"),
        (dict(omega=None), TypeError, r"^Parameter omega should be a sequence of real "
         r"frequencies \(rad/s\), but got NoneType None\.$"),
        (dict(omega=[1j]), TypeError, r"^Parameter omega should be a sequence of real"),
        (dict(omega="1, 2"), TypeError, r"^Parameter omega should be a sequence of real"),
        (dict(omega=np.array([None, 1.0])), TypeError, r"dtype object"),
    ]
    for kwargs, error, text in cases:
        with pytest.raises(error, match=text) as err:
            v.check_frequencies(**kwargs)
        assert "np.float64" not in str(err.value)
    with pytest.raises(ValueError, match=r"^Parameter grid should hold"):
        v.check_frequencies(np.array([-1.0]), "grid")


def test_as_float_refuses_bool_and_text():
    assert v.as_float(np.float32(0.5), "x") == 0.5 and v.as_float(3, "x") == 3.0
    for bad in (True, np.bool_(False), "1e-3"):
        with pytest.raises(TypeError, match=r"^Parameter x should be a real number, but got "):
            v.as_float(bad, "x")
    with pytest.raises(TypeError, match=r"^Parameter tol should be a real number, but got "
                       r"bool True\.$"):
        v.as_positive_float(True, "tol")


def test_unstable_of_is_the_rule_of_unstable_poles():
    # the boundary is relative: -1e-12 is on the axis to rounding, -1e-9 is not
    poles = np.array([-1.0, 1j, -1e-12, -1e-9, 0.5, -1e3 + 1e-8j])
    assert v.unstable_of(poles).tolist() == [1j, -1e-12, 0.5]
    A = np.diag(poles.real) + 0j
    np.testing.assert_array_equal(np.sort_complex(v.unstable_poles(A.real)),
                                  np.sort_complex(v.unstable_of(poles.real)))
    assert v.unstable_of([0.5, 1 - 1e-11, -1.2], discrete=True).tolist() == [1 - 1e-11, -1.2]
    assert v.unstable_of([]).size == 0


def test_largest_singular_values_against_svd():
    """The 2 x 2 closed form and the Gram path against LAPACK's SVD: close
    singular values (where a form through det G would lose half the
    digits), extreme scales, zero, and inf at a pole."""
    rng = np.random.default_rng(3)
    Q = np.linalg.qr(rng.standard_normal((500, 2, 2)) + 1j * rng.standard_normal((500, 2, 2)))[0]
    W = np.linalg.qr(rng.standard_normal((500, 2, 2)))[0]
    S = np.zeros((500, 2, 2))
    S[:, 0, 0], S[:, 1, 1] = 1.0, 1.0 - 10.0 ** rng.uniform(-16, -2, 500)
    stacks = [Q @ S @ W, rng.standard_normal((300, 2, 2)),
              rng.standard_normal((300, 2, 2)) + 1j * rng.standard_normal((300, 2, 2)),
              rng.standard_normal((50, 3, 2)) + 1j * rng.standard_normal((50, 3, 2)),
              rng.standard_normal((50, 1, 4))]
    extreme = rng.standard_normal((6, 2, 2)) + 0j
    extreme[:2] *= 1e-150
    extreme[2:4] *= 1e150
    extreme[4] = 0.0
    stacks.append(extreme)
    for G in stacks:
        ref = np.linalg.svd(G, compute_uv=False)[:, 0]
        np.testing.assert_allclose(v.largest_singular_values(G), ref, rtol=4 * np.finfo(float).eps,
                                   atol=0)
    G = np.array([[[np.inf, 0], [0, 1]], [[1, 2], [3, 4]]], dtype=complex)
    out = v.largest_singular_values(G)
    assert out[0] == np.inf and out[1] == pytest.approx(np.linalg.norm(G[1], 2), rel=1e-15)


def test_labels_and_stability():
    assert v.indexed_labels("r", 1) == ["r"]
    assert v.indexed_labels("n", 2) == ["n[0]", "n[1]"]
    assert v.unique_labels(["x", "y", "x", "x"]) == ["x", "y", "x#2", "x#3"]
    eps = v.STAB_TOL
    A = np.diag([-1.0, -0.1 * eps, 0.0])
    np.testing.assert_array_equal(v.unstable_poles(A), [-0.1 * eps, 0.0])
    Gd = control.ss(np.diag([0.5, 1.0]), np.ones((2, 1)), np.ones((1, 2)), 0, 0.1)
    np.testing.assert_array_equal(v.unstable_poles(Gd), [1.0])


def test_balance_states_keeps_the_response():
    G = control.ss([[-1e-3, 1e4], [0.0, -1e3]], [[1e-3], [1e3]], [[1e2, 1e-2]], [[0.0]])
    A, B, C, D = v.balance_states(G)
    w = np.logspace(-4, 4, 9)
    np.testing.assert_allclose(dense(control.ss(A, B, C, D), w), dense(G, w), rtol=1e-12)


# ---------------------------------------------------------------------------
# One wording per mistake (issue 16). For each mistake, EVERY public function
# that takes the argument rejects it with the sentence of the one helper in
# _validate (check_partition, check_frequencies, check_count, as_float,
# as_positive_float, as_statespace, check_blk): the same sentence modulo the
# argument's name and what the number counts. A row is a mistake; a case is
# (function, call). The reference sentence is the helper's own message for
# the same bad value wherever the sentence cannot depend on the function
# (frequencies, blk, tol, a bool for a float, a plant's partition); otherwise
# (a count, a non-system) it is the helper's template as a regular expression.
# ---------------------------------------------------------------------------

def test_a_pole_at_minus_1e_11_in_each_stability_rule():
    """Two documented rules: unstable_poles' STAB_TOL margin ("safely
    stable?") calls the pole unstable; the norms and the reduction ("is the
    value finite and computable?", relative to ||A||) treat the strictly
    stable system as stable and give its closed-form values."""
    from fourdof_edu import norms, reduce
    a = 1e-11
    G = control.ss(-a, 1.0, 1.0, 0.0)            # 1/(s + a)
    np.testing.assert_allclose(v.unstable_poles(G), [-a])
    norm, peak = norms.hinfnorm(G)
    assert abs(norm - 1 / a) <= 1e-9 / a and peak == 0.0     # |G(0)| = 1/a
    assert abs(norms.h2norm(G) - np.sqrt(1 / (2 * a))) <= 1e-9 * np.sqrt(1 / (2 * a))
    info = reduce.balred_info(G, 0)
    assert info.n_unstable == 0                  # truncated as a stable mode
    np.testing.assert_allclose(info.hsv, [1 / (2 * a)], rtol=1e-9)   # b c / (2 a)
    np.testing.assert_allclose(info.error_bound, 1 / a, rtol=1e-9)  # 2 x sum, = the norm
    assert reduce.balred(G, 0).nstates == 0


def _plants():
    """The small plants of the table: P (3 outputs, 2 inputs) for hinfsyn,
    Pd (3 x 3, blk [[1, 1], [1, 1]]) for DK-iteration, G = 1/(s + 1)."""
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    Pd = control.ss([[-1.0]], [[1.0, 0.5, 1.0]], [[1.0], [1.0], [1.0]],
                    [[0, 0, 0.1], [0, 0, 0.1], [0, 1.0, 0]])
    G = control.ss(-1.0, 1.0, 1.0, 0.0)
    return P, Pd, G


BLK = [[1, 1], [1, 1]]
W = np.logspace(-1, 1, 11)        # enough for dkiter's default order 4


def _message(call):
    """(exception type, message) of a call that must fail."""
    try:
        call()
    except Exception as err:                    # noqa: BLE001 - reported below
        return type(err), str(err)
    return type(None), "(no error: the call returned)"


def _helper_message(call):
    kind, text = _message(call)
    return kind, re.escape(text)


def _mutools_dvec():
    """dvec and sens of mutools.mu on a 2-block problem (for musynfit/unwrapd)."""
    import fourdof_edu.mutools as mt
    M = control.ss([[-1.0]], [[1.0, 1.0]], [[2.0], [1.0]], [[0.0, 0.0], [0.0, 0.5]])
    _, dvec, sens, _ = mt.mu(mt.frsp(M, np.logspace(-2, 2, 20)), BLK)
    return dvec, sens


def _one_wording_rows():
    """{mistake: (expected type, expected regex or None, [(case, call, regex or None)])}.

    A case's own regex (when the expected one depends on the case, e.g. the
    plant's shape) overrides the row's.
    """
    import fourdof_edu as f
    import fourdof_edu.mutools as mt
    from fourdof_edu import dk, dscale, mu, norms, reduce, robustness, weights
    from fourdof_edu.uncertainty import lft
    P, Pd, G = _plants()
    K11 = control.ss([], [], [], [[1.0]])
    rows = {}

    # a non-system where a system is expected: as_statespace's sentence
    # "Parameter X should be <what is accepted>, but got str 'abc'."
    rows["non-system"] = (TypeError, r"Parameter (P|p|sys|M|M11|full|Delta|G|systems\[0\])"
                          r"( \(argument 1 of \w+\))? should be .+, but got str 'abc'[.;]"
                          r"( .+)?", [
        ("hinfsyn", lambda: f.hinfsyn("abc", 1, 1), None),
        ("h2syn", lambda: f.h2syn("abc", 1, 1), None),
        ("mutools.hinfsyn", lambda: mt.hinfsyn("abc", 1, 1, 0, 10, 0.01), None),
        ("mutools.h2syn", lambda: mt.h2syn("abc", 1, 1), None),
        ("dkiter", lambda: f.dkiter("abc", 1, 1, BLK, W), None),
        ("scaled_plant", lambda: dk.scaled_plant("abc", 1, 1, BLK, [1.0]), None),
        ("hinfnorm", lambda: f.hinfnorm("abc"), None),
        ("hinfnorm_info", lambda: norms.hinfnorm_info("abc"), None),
        ("h2norm", lambda: f.h2norm("abc"), None),
        ("sigma", lambda: f.sigma("abc", W), None),
        ("lft", lambda: lft("abc", 0.5), None),
        ("lft Delta", lambda: lft(control.ss(-1, [[1, 1]], [[1], [1]], 0), "abc"), None),
        ("lower_lft", lambda: v.lower_lft("abc", G, 1, 1), None),
        ("balred", lambda: f.balred("abc", 1), None),
        ("balred_info", lambda: reduce.balred_info("abc", 1), None),
        ("hankel_singular_values", lambda: f.hankel_singular_values("abc"), None),
        ("stable_unstable_split", lambda: reduce.stable_unstable_split("abc"), None),
        ("reduction_error", lambda: reduce.reduction_error("abc", G), None),
        ("mussv", lambda: f.mussv("abc", BLK), None),
        ("mu_peak", lambda: mu.mu_peak("abc", BLK, W), None),
        ("mutools.frsp", lambda: mt.frsp("abc", W), None),
        ("direct_search_mu", lambda: robustness.direct_search_mu("abc", [[1, 1]]), None),
        ("daug", lambda: f.daug("abc"), None),
        ("input_multiplicative", lambda: f.input_multiplicative("abc", 0.1), None),
        ("closed_loop_maps", lambda: f.closed_loop_maps(
            "abc", FourDOF(np.zeros((2, 2)), 1, 1, 1, 1)), None),
    ])

    # nmeas/ncon that are not integers: check_count's sentence
    bool_count = r"Parameter (nmeas|ncon|nu|ny) should be an integer \(.+\), but got bool True\."
    rows["nmeas=True"] = (TypeError, bool_count, [
        ("hinfsyn", lambda: f.hinfsyn(P, True, 1), None),
        ("hinfsyn ncon", lambda: f.hinfsyn(P, 1, True), None),
        ("h2syn", lambda: f.h2syn(P, True, 1), None),
        ("mutools.hinfsyn", lambda: mt.hinfsyn(P, True, 1, 0, 10, 0.01), None),
        ("mutools.h2syn", lambda: mt.h2syn(P, True, 1), None),
        ("dkiter", lambda: f.dkiter(Pd, True, 1, BLK, W), None),
        ("scaled_plant", lambda: dk.scaled_plant(Pd, True, 1, BLK, [1.0]), None),
        ("lower_lft", lambda: v.lower_lft(P, K11, True, 1), None),
        ("lft nu", lambda: lft(P, np.eye(1), nu=True, ny=1), None),
        ("musynfit", lambda: mt.musynfit("first", *_mutools_dvec(), BLK, True, 1), None),
    ])
    rows["nmeas=1.0"] = (TypeError, r"Parameter (nmeas|ncon) should be an integer \(.+\), "
                         r"but got float 1\.0; use (nmeas|ncon)=1\.", [
        ("hinfsyn", lambda: f.hinfsyn(P, 1.0, 1), None),
        ("h2syn", lambda: f.h2syn(P, 1, 1.0), None),
        ("mutools.hinfsyn", lambda: mt.hinfsyn(P, 1.0, 1, 0, 10, 0.01), None),
        ("dkiter", lambda: f.dkiter(Pd, 1.0, 1, BLK, W), None),
        ("scaled_plant", lambda: dk.scaled_plant(Pd, 1.0, 1, BLK, [1.0]), None),
        ("lower_lft", lambda: v.lower_lft(P, K11, 1.0, 1), None),
        ("musynfit", lambda: mt.musynfit("first", *_mutools_dvec(), BLK, 1.0, 1), None),
    ])

    # nmeas/ncon out of range for the plant: check_partition's sentence,
    # exactly, for the plant the function was given
    def partition(plant, nmeas, ncon, pname="P"):
        return _helper_message(lambda: v.check_partition(plant, nmeas, ncon, pname=pname))[1]
    for label, (nm, nc) in {"nmeas=-1": (-1, 1), "nmeas too large": (5, 1),
                            "ncon too large": (1, 2)}.items():
        ncd = 3 if nc == 2 else nc             # Pd has 3 inputs: 3 is too many
        rows[label] = (ValueError, None, [
            ("hinfsyn", lambda nm=nm, nc=nc: f.hinfsyn(P, nm, nc), partition(P, nm, nc)),
            ("h2syn", lambda nm=nm, nc=nc: f.h2syn(P, nm, nc), partition(P, nm, nc)),
            ("mutools.hinfsyn", lambda nm=nm, nc=nc: mt.hinfsyn(P, nm, nc, 0, 10, 0.01),
             partition(P, nm, nc) + "|" + partition(P, nm, nc, "p")),
            ("mutools.h2syn", lambda nm=nm, nc=nc: mt.h2syn(P, nm, nc),
             partition(P, nm, nc) + "|" + partition(P, nm, nc, "p")),
            ("dkiter", lambda nm=nm, nc=ncd: f.dkiter(Pd, nm, nc, BLK, W),
             partition(Pd, nm, ncd)),
            ("scaled_plant", lambda nm=nm, nc=ncd: dk.scaled_plant(Pd, nm, nc, BLK, [1.0]),
             partition(Pd, nm, ncd)),
            ("lower_lft", lambda nm=nm, nc=nc: v.lower_lft(P, K11, nm, nc),
             partition(P, nm, nc)),
        ])

    # a count below its range: check_count's sentence
    below = (r"Parameter (order|iterations|nu|nmeas) is -1 but should be (at least \d+|"
             r"between \d+ and \d+|exactly \d+) \(.+\)\.( .+)?")
    rows["count=-1"] = (ValueError, below, [
        ("balred order", lambda: f.balred(G, -1), None),
        ("balred_info order", lambda: reduce.balred_info(G, -1), None),
        ("lowpass order", lambda: weights.lowpass(1, 1, order=-1), None),
        ("highpass order", lambda: weights.highpass(1, 1, order=-1), None),
        ("bandpass order", lambda: weights.bandpass(1, 0.1, 10, order=-1), None),
        ("makeweight order", lambda: weights.makeweight(10, 1, 0.1, -1), None),
        ("dkiter order", lambda: f.dkiter(Pd, 1, 1, BLK, W, order=-1), None),
        ("dkiter iterations", lambda: f.dkiter(Pd, 1, 1, BLK, W, iterations=-1), None),
        ("fit_dscale order", lambda: dscale.fit_dscale(W, np.ones(W.size), -1), None),
        ("fit_dscale_info order", lambda: dscale.fit_dscale_info(W, np.ones(W.size), -1), None),
        ("musynfit order", lambda: mt.musynfit("first", *_mutools_dvec(), BLK, 1, 1,
                                               order=-1), None),
        ("musynfit nmeas", lambda: mt.musynfit("first", *_mutools_dvec(), BLK, -1, 1), None),
        ("lft nu", lambda: lft(P, np.eye(1), nu=-1, ny=1), None),
    ])
    bool_order = r"Parameter (order|iterations) should be an integer \(.+\), but got bool True\."
    rows["count=True"] = (TypeError, bool_order, [
        ("balred order", lambda: f.balred(G, True), None),
        ("balred_info order", lambda: reduce.balred_info(G, True), None),
        ("lowpass order", lambda: weights.lowpass(1, 1, order=True), None),
        ("highpass order", lambda: weights.highpass(1, 1, order=True), None),
        ("bandpass order", lambda: weights.bandpass(1, 0.1, 10, order=True), None),
        ("makeweight order", lambda: weights.makeweight(10, 1, 0.1, True), None),
        ("dkiter order", lambda: f.dkiter(Pd, 1, 1, BLK, W, order=True), None),
        ("dkiter iterations", lambda: f.dkiter(Pd, 1, 1, BLK, W, iterations=True), None),
        ("fit_dscale order", lambda: dscale.fit_dscale(W, np.ones(W.size), True), None),
        ("fit_dscale_info order", lambda: dscale.fit_dscale_info(W, np.ones(W.size), True), None),
        ("musynfit order", lambda: mt.musynfit("first", *_mutools_dvec(), BLK, 1, 1,
                                               order=True), None),
    ])

    # tol=-1: as_positive_float's sentence, exactly
    tol_text = _helper_message(lambda: v.as_positive_float(-1, "tol"))[1]
    rows["tol=-1"] = (ValueError, tol_text, [
        ("hinfsyn", lambda: f.hinfsyn(P, 1, 1, tol=-1), None),
        ("mutools.hinfsyn", lambda: mt.hinfsyn(P, 1, 1, 0, 10, -1), None),
        ("hinfnorm", lambda: f.hinfnorm(G, tol=-1), None),
        ("hinfnorm_info", lambda: norms.hinfnorm_info(G, tol=-1), None),
        ("direct_search_mu", lambda: robustness.direct_search_mu(np.eye(1), [[1, 1]],
                                                                 tol=-1), None),
    ])

    # DK-iteration's stopping rules out of range: as_positive_float's
    # sentence with dk's hint (dk.check_rtol, dk.check_target: the checks
    # dkiter and Design.synthesize share), exactly, the value as given
    design = importlib.import_module("fourdof_edu.designs").build("article-incomplete")
    for label, kw, text in [
            ("rtol=-1", {"rtol": -1}, _helper_message(lambda: v.as_positive_float(
                -1, "rtol", allow_zero=True, below=1.0, hint=dk.RTOL_HINT))[1]),
            ("rtol=1.5", {"rtol": 1.5}, _helper_message(lambda: v.as_positive_float(
                1.5, "rtol", allow_zero=True, below=1.0, hint=dk.RTOL_HINT))[1]),
            ("target=0", {"target": 0}, _helper_message(lambda: v.as_positive_float(
                0, "target", hint=dk.TARGET_HINT))[1])]:
        rows[label] = (ValueError, text, [
            ("dkiter", lambda kw=kw: f.dkiter(Pd, 1, 1, BLK, W, **kw), None),
            ("Design.synthesize", lambda kw=kw: design.synthesize("dk", **kw), None),
            ("Design.synthesize hinf", lambda kw=kw: design.synthesize("hinf", **kw), None),
            ("Design.cache_key", lambda kw=kw: design.cache_key("dk", **kw), None),
        ])

    # a bool where a real number is wanted: as_float's sentence, exactly
    def real(name):
        return _helper_message(lambda: v.as_float(True, name))[1]
    rows["bool for a float"] = (TypeError, None, [
        ("hinfsyn gmin", lambda: f.hinfsyn(P, 1, 1, gmin=True), real("gmin")),
        ("hinfsyn gmax", lambda: f.hinfsyn(P, 1, 1, gmax=True), real("gmax")),
        ("hinfsyn tol", lambda: f.hinfsyn(P, 1, 1, tol=True), real("tol")),
        ("mutools.hinfsyn gmax", lambda: mt.hinfsyn(P, 1, 1, 0, True, 0.01), real("gmax")),
        ("hinfnorm tol", lambda: f.hinfnorm(G, tol=True), real("tol")),
        ("balred rtol", lambda: f.balred(G, 1, rtol=True), real("rtol")),
        ("lowpass dc_gain", lambda: weights.lowpass(True, 1), real("dc_gain")),
        ("makeweight crossover", lambda: weights.makeweight(10, True, 0.1), real("crossover")),
        ("dkiter target", lambda: f.dkiter(Pd, 1, 1, BLK, W, target=True), real("target")),
        ("dkiter rtol", lambda: f.dkiter(Pd, 1, 1, BLK, W, rtol=True), real("rtol")),
        ("direct_search_mu tol", lambda: robustness.direct_search_mu(
            np.eye(1), [[1, 1]], tol=True), real("tol")),
        ("real_stability_margin rtol", lambda: robustness.real_stability_margin(
            G, [[-1, 0]], W, rtol=True), real("rtol")),
    ])

    # frequencies: check_frequencies's sentence, exactly (the same array)
    for label, bad in {"omega negative": np.array([-1.0, 1.0, 2.0]),
                       "omega NaN": np.array([0.5, np.nan, 2.0])}.items():
        text = _helper_message(lambda bad=bad: v.check_frequencies(bad))[1]
        rows[label] = (ValueError, text, [
            ("mussv", lambda bad=bad: f.mussv(G, [[1, 1]], bad), None),
            ("mu_peak", lambda bad=bad: mu.mu_peak(G, [[1, 1]], bad), None),
            ("dkiter", lambda bad=bad: f.dkiter(Pd, 1, 1, BLK, bad), None),
            ("fit_dscale", lambda bad=bad: dscale.fit_dscale(bad, np.ones(3), 0), None),
            ("fit_dscale_info", lambda bad=bad: dscale.fit_dscale_info(bad, np.ones(3), 0),
             None),
            ("sigma", lambda bad=bad: f.sigma(G, bad), None),
            ("reduction_error", lambda bad=bad: reduce.reduction_error(G, G, bad), None),
            ("mutools.frsp", lambda bad=bad: mt.frsp(G, bad), None),
            ("real_stability_margin", lambda bad=bad: robustness.real_stability_margin(
                G, [[-1, 0]], bad), None),
        ])

    # an unknown option string: check_choice's sentence
    rows["option 'x'"] = (ValueError, r"Parameter (method|axis_spec|check) is 'x' but should "
                          r"be (one of )?'[^']+'(, '[^']+')* \(.+\)\.", [
        ("hinfnorm", lambda: f.hinfnorm(G, method="x"), None),
        ("hinfnorm_info", lambda: norms.hinfnorm_info(G, method="x"), None),
        ("balred", lambda: f.balred(G, 1, method="x"), None),
        ("balred_info", lambda: reduce.balred_info(G, 1, method="x"), None),
        ("fit_dscale", lambda: dscale.fit_dscale(W, np.ones(W.size), 0, method="x"), None),
        ("fit_dscale_info", lambda: dscale.fit_dscale_info(W, np.ones(W.size), 0,
                                                           method="x"), None),
        ("mutools.vplot", lambda: mt.vplot("x", mt.frsp(G, W)), None),
        ("real_stability_margin", lambda: robustness.real_stability_margin(
            G, [[-1, 0]], W, check="x"), None),
    ])
    rows["option 3"] = (TypeError, r"Parameter (method|check) should be (one of )?'[^']+'"
                        r"(, '[^']+')* \(.+\), but got int 3\.", [
        ("hinfnorm", lambda: f.hinfnorm(G, method=3), None),
        ("hinfnorm_info", lambda: norms.hinfnorm_info(G, method=3), None),
        ("balred", lambda: f.balred(G, 1, method=3), None),
        ("balred_info", lambda: reduce.balred_info(G, 1, method=3), None),
        ("fit_dscale", lambda: dscale.fit_dscale(W, np.ones(W.size), 0, method=3), None),
        ("fit_dscale_info", lambda: dscale.fit_dscale_info(W, np.ones(W.size), 0,
                                                           method=3), None),
        ("real_stability_margin", lambda: robustness.real_stability_margin(
            G, [[-1, 0]], W, check=3), None),
    ])

    # NaN in a constant matrix: as_matrix's sentence, exactly (no pole hint:
    # no system was evaluated)
    nan2 = np.array([[np.nan, 0.0], [0.0, 1.0]])
    rows["NaN constant"] = (ValueError, r"Parameter (M|matin|P|Delta|M11|A) contains NaN or "
                            r"infinite entries\.", [
        ("mussv", lambda: f.mussv(nan2, BLK), None),
        ("mutools.mu", lambda: mt.mu(nan2, BLK), None),
        ("direct_search_mu", lambda: robustness.direct_search_mu(nan2, [[-1, 0], [1, 1]]),
         None),
        ("real_stability_margin", lambda: robustness.real_stability_margin(
            nan2, [[-1, 0], [-1, 0]]), None),
        ("lft", lambda: lft(nan2, 0.5), None),
        ("lft Delta", lambda: lft(control.ss(-1, [[1, 1]], [[1], [1]], 0),
                                  np.array([[np.nan]])), None),
        ("mutools.pck", lambda: mt.pck(nan2, [[1], [1]], [[1, 1]]), None),
        ("as_statespace", lambda: v.as_statespace(nan2, "M"), None),
    ])

    # a discrete-time system where a continuous one is expected: as_statespace's
    Gd = control.ss(-0.5, 1.0, 1.0, 0.0, 0.1)
    rows["discrete-time"] = (ValueError, r"Parameter (sys|M|M11|G|P) is a discrete-time "
                             r"system \(dt=0\.1\) but a continuous-time system is expected "
                             r"here; .+", [
        ("mussv", lambda: f.mussv(Gd, [[1, 1]], W), None),
        ("mu_peak", lambda: mu.mu_peak(Gd, [[1, 1]], W), None),
        ("sigma", lambda: f.sigma(Gd, W), None),
        ("hinfnorm", lambda: f.hinfnorm(Gd), None),
        ("hinfnorm_info", lambda: norms.hinfnorm_info(Gd), None),
        ("h2norm", lambda: f.h2norm(Gd), None),
        ("mutools.frsp", lambda: mt.frsp(Gd, W), None),
        ("balred", lambda: f.balred(Gd, 1), None),
        ("real_stability_margin", lambda: robustness.real_stability_margin(
            Gd, [[-1, 0]], W), None),
    ])

    # an unstable weight: check_stable_weight's sentence, exactly (designs'
    # weights say the same with "Weight NAME")
    unstable = control.ss(1.0, 1.0, 1.0, 0.0)
    kind, text = _helper_message(lambda: v.check_stable_weight(unstable, "Parameter weight"))
    rows["unstable weight"] = (kind, text, [
        ("input_multiplicative", lambda: f.input_multiplicative(G, unstable), None),
        ("output_multiplicative", lambda: f.output_multiplicative(G, unstable), None),
        ("additive", lambda: f.additive(G, unstable), None),
    ])

    # blk that does not fit the matrix: check_blk's shape sentence, naming the argument
    fit = [[-1, 0], [-1, 0]]
    G1 = control.ss(-1.0, 1.0, 1.0, 0.0)
    rows["blk does not fit"] = (ValueError, None, [
        (case, call, re.escape(_message(lambda: v.check_blk(fit, (1, 1),
                                                             what=f"Parameter {arg}"))[1]))
        for case, arg, call in [
            ("mussv", "M", lambda: f.mussv(np.eye(1), fit)),
            ("mu_peak", "sys", lambda: mu.mu_peak(G1, fit, W)),
            ("real_stability_margin", "M11",
             lambda: robustness.real_stability_margin(G1, fit)),
        ]])

    # unstable poles where a stable system is needed: "X has unstable poles at
    # {format_poles(...)}: ..."
    rows["unstable poles"] = (ValueError, r"(Parameter \w+|Weight \w+) has unstable poles at "
                              r"(1|2|0\.5): .+", [
        ("real_stability_margin", lambda: robustness.real_stability_margin(
            control.ss(2.0, 1.0, 1.0, 0.0), [[-1, 0]]), None),
        ("designs.build", lambda: importlib.import_module("fourdof_edu.designs").build(
            "article-complete", Wn=control.tf([1], [1, -1])), None),
        ("input_multiplicative", lambda: f.input_multiplicative(
            G, control.ss(1.0, 1.0, 1.0, 0.0)), None),
    ])

    # a zero frequency where a logarithmic axis needs omega > 0: exactly
    # check_frequencies(..., allow_zero=False)'s sentence
    kind, text = _helper_message(lambda: v.check_frequencies([0.0, 1.0], allow_zero=False))
    rows["omega=0 on a log axis"] = (kind, text, [
        ("plot_sigma", lambda: importlib.import_module("fourdof_edu.plotting").plot_sigma(
            G, omega=[0.0, 1.0]), None),
        ("fit_dscale", lambda: dscale.fit_dscale([0.0, 1.0], np.ones(2), 0), None),
    ])

    # simulate's option strings: check_choice's sentence
    sim = sys.modules["fourdof_edu.simulate"]
    rows["option (simulate)"] = (ValueError, r"Parameter (location|kind) is '\w+' but should be "
                                 r"one of '[^']+', '[^']+' \(.+\)\.", [
        ("Fault location", lambda: sim.Fault("motor", 0, 1.0), None),
        ("Fault kind", lambda: sim.Fault("actuator", 0, 1.0, kind="times"), None),
    ])

    # gmin above gmax: check_ordered's sentence, exactly
    kind, text = _helper_message(lambda: v.check_ordered(2.0, 1.0))
    rows["gmin > gmax"] = (kind, text, [
        ("hinfsyn", lambda: f.hinfsyn(P, 1, 1, gmin=2.0, gmax=1.0), None),
        ("mutools.hinfsyn", lambda: mt.hinfsyn(P, 1, 1, 2.0, 1.0, 0.01), None),
    ])

    # a block structure that is not one: check_blk's sentence, exactly
    for label, bad in {"blk=True": True, "blk negative": [[-1, 1], [1, 1]],
                       "blk not integer": [[1.5, 1], [1, 1]]}.items():
        kind, text = _helper_message(lambda bad=bad: v.check_blk(bad))
        rows[label] = (kind, text, [
            ("mussv", lambda bad=bad: f.mussv(np.eye(2), bad), None),
            ("mu_peak", lambda bad=bad: mu.mu_peak(control.ss(-1, [[1, 1]], [[1], [1]], 0),
                                                   bad, W), None),
            ("dkiter", lambda bad=bad: f.dkiter(Pd, 1, 1, bad, W), None),
            ("scaled_plant", lambda bad=bad: dk.scaled_plant(Pd, 1, 1, bad, [1.0]), None),
            ("mutools.mu", lambda bad=bad: mt.mu(np.eye(2), bad), None),
            ("mutools.unwrapd", lambda bad=bad: mt.unwrapd(_mutools_dvec()[0], bad), None),
            ("mutools.musynfit", lambda bad=bad: mt.musynfit("first", *_mutools_dvec(),
                                                             bad, 1, 1), None),
            ("direct_search_mu", lambda bad=bad: robustness.direct_search_mu(np.eye(2), bad),
             None),
            ("real_stability_margin", lambda bad=bad: robustness.real_stability_margin(
                np.eye(2), bad), None),
            ("real_blk", lambda bad=bad: robustness.real_blk(bad), None),
        ])
    return rows


def _one_wording_cases():
    rows = _one_wording_rows()
    return [pytest.param(mistake, case, id=f"{mistake}-{case}")
            for mistake, (_, _, cases) in rows.items() for case, _, _ in cases]


class _Rows(dict):
    def __repr__(self):                 # keeps a failure's report short
        return f"<{len(self)} rows>"


@pytest.fixture(scope="module")
def one_wording_rows():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _Rows(_one_wording_rows())


@pytest.mark.parametrize("mistake, case", _one_wording_cases())
def test_one_wording_per_mistake(one_wording_rows, mistake, case):
    """Every public function taking the argument: the helper's sentence."""
    kind, row_regex, cases = one_wording_rows[mistake]
    call, regex = next((c, r) for name, c, r in cases if name == case)
    regex = regex or row_regex
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got_kind, text = _message(call)
    assert "np.float64" not in text, text
    same = got_kind is kind and re.fullmatch(regex, text, flags=re.S) is not None
    assert same, (
        f"{case} for '{mistake}' says {got_kind.__name__}: {text!r}; the one "
        f"wording is {kind.__name__}: {regex!r}")


def stiff_graded(seed, n=28):
    """A graded, non-normal loop with poles from 1e-6 to 1e9 rad/s and one
    slow unstable pole (like MU's ill-conditioned DK closed loop)."""
    rng = np.random.default_rng(seed)
    speeds = np.logspace(-6, 9, n)
    A = -np.diag(speeds)
    for i in range(n):
        for j in range(max(0, i - 3), i):
            A[i, j] = 3 * rng.standard_normal() * np.sqrt(speeds[i] * speeds[j])
    A[0, 0] = 6.5e-3
    B = rng.standard_normal((n, 4)) * np.sqrt(speeds)[:, None]
    C = 1e-4 * rng.standard_normal((4, n)) * np.sqrt(speeds)[None, :]
    return control.ss(A, B, C, np.zeros((4, 4)))


def _extended_precision(G, x, digits=40):
    """G(jx) by an mpmath LU solve with ``digits`` digits: the truth."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = digits
    n, (p, m) = G.nstates, G.D.shape
    M = mpmath.matrix(n, n)
    for i in range(n):
        for j in range(n):
            M[i, j] = (1j * x if i == j else 0) - mpmath.mpf(float(G.A[i, j]))
    out = np.zeros((p, m), complex)
    for c in range(m):
        X = mpmath.lu_solve(M, mpmath.matrix([float(b) for b in G.B[:, c]]))
        for r in range(p):
            out[r, c] = complex(mpmath.fsum(mpmath.mpf(float(G.C[r, i])) * X[i]
                                            for i in range(n)) + float(G.D[r, c]))
    return out


def test_freqresp_on_an_ill_conditioned_loop_is_accurate():
    # against 40-digit arithmetic: the balanced Schur path was off by 0.5 %
    # here (19 times the response on MU's DK closed loop), an unbalanced
    # direct solve by 0.1 % at 1e-3 rad/s; freqresp (balanced, direct) 1e-13
    G = stiff_graded(2)
    w = np.array([1e-3, 1e-1, 10.0])
    H = v.freqresp(G, w)
    for k, x in enumerate(w):
        T = _extended_precision(G, x)
        assert np.abs(H[k] - T).max() <= 1e-10 * np.abs(T).max(), x


def test_exact_response_falls_back_to_direct_solves_when_its_schur_path_disagrees():
    # many frequencies (the Schur path) on MU-like stiff loops: the result
    # matches freqresp's direct solves to the Schur tolerance
    for seed in range(5):
        G = stiff_graded(seed)
        w = np.logspace(-3, 3, 400)
        ref = v.freqresp(G, w)
        fast = v.ExactResponse(*v.balance_states(G))(w)
        assert np.abs(fast - ref).max() <= 1e-7 * np.abs(ref).max(), seed
    # and on an ordinary system it keeps the Schur form
    E = v.ExactResponse(*v.balance_states(random_stable_ss(4, 40, 2, 2)))
    H = E(np.logspace(-2, 2, 500))
    assert E._schur is not False
    np.testing.assert_allclose(H, dense(random_stable_ss(4, 40, 2, 2), np.logspace(-2, 2, 500)),
                               rtol=1e-8, atol=1e-12)
