"""Tests of the shared input checks in fourdof_edu._validate."""

import re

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


NOT_A_SYSTEM = "G"


def _public_system_functions():
    """Public functions whose first argument is a system: (call, argument name)."""
    import fourdof_edu as f
    return [
        (lambda x: f.hinfnorm(x), "sys"),
        (lambda x: f.h2norm(x), "sys"),
        (lambda x: f.sigma(x, [1.0]), "sys"),
        (lambda x: f.balred(x, 1), "sys"),
        (lambda x: f.hankel_singular_values(x), "sys"),
        (lambda x: f.daug(x), "systems[0]"),
        (lambda x: f.lft(control.ss(-1, [[1, 1]], [[1], [1]], 0), x), "Delta"),
        (lambda x: f.input_multiplicative(x, 0.1), "G"),
        (lambda x: f.hinfsyn(x, 1, 1), "P"),
        (lambda x: f.h2syn(x, 1, 1), "P"),
        (lambda x: f.closed_loop_maps(x, FourDOF(np.zeros((2, 2)), 1, 1, 1, 1)), "G"),
        (lambda x: f.mutools.frsp(x, [1.0]), "sys"),
    ]


@pytest.mark.parametrize("call, name", _public_system_functions())
def test_public_functions_reject_a_non_system_in_the_same_words(call, name):
    with pytest.raises(TypeError, match=rf"^Parameter {re.escape(name)}[ ( ].*should be a "
                                        r"control\.StateSpace or control\.TransferFunction"):
        call(NOT_A_SYSTEM)


def _public_count_functions():
    """Public functions that take nmeas (a count): the same words for a bool."""
    import fourdof_edu as f
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    return [
        lambda: f.hinfsyn(P, True, 1),
        lambda: f.h2syn(P, True, 1),
        lambda: f.dkiter(P, True, 1, [[1, 2]], [1.0]),
        lambda: v.lower_lft(P, np.zeros((1, 1)), True, 1),
        lambda: f.mutools.hinfsyn(P, True, 1, 1, 10),
    ]


@pytest.mark.parametrize("call", _public_count_functions())
def test_public_functions_reject_a_bool_count_in_the_same_words(call):
    with pytest.raises(TypeError, match=r"^Parameter nmeas should be an integer \(.*\), "
                                        r"but got bool True\.$"):
        call()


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
