"""Tests of the shared input checks in fourdof_edu._validate."""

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
