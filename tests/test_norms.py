"""Tests of fourdof_edu.norms.

References, all independent of the code under test:

* SLICOT ``ab13dd`` through ``control.linfnorm`` (H-infinity norm) and
  SLICOT ``ab13bd`` through ``control.norm(..., 2, method='slycot')`` (H2);
* frequency responses evaluated directly, ``C (jwI - A)^-1 B + D`` with
  ``numpy.linalg.solve`` on the realisation as given, and their SVDs;
* dense frequency grids, closed-form norms of first- and second-order
  systems, Parseval's identity by numerical integration;
* identities: scaling, the triangle inequality, submultiplicativity.

``ab13dd`` is called directly, without a subprocess: on every system here
(orders up to 60, damping down to 1e-8) it returned in under 20 ms when this
file was written; only ``sb10ad`` (synthesis) is known to hang.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.stats
import control
from hypothesis import given, settings, strategies as st

from conftest import random_modal_stable_ss

from fourdof_edu import norms
from fourdof_edu.norms import (HinfNormInfo, ImaginaryAxisPoleWarning,
                               h2norm, hamiltonian, hinfnorm, hinfnorm_info,
                               sigma)



# ---------------------------------------------------------------------------
# test systems and an independent evaluation of their responses
# ---------------------------------------------------------------------------

def modal_system(seed, n, p, m, *, d_zero=False, min_damping=1e-3):
    """conftest.random_modal_stable_ss with this file's spread of modes:
    70 % of the modes complex pairs, damping log-uniform down to 1e-3,
    natural frequencies over three decades; D = 0 with ``d_zero``."""
    return random_modal_stable_ss(seed, n, p, m, min_damping=min_damping,
                                  complex_fraction=0.7, d_scale=0.0 if d_zero else 1.0)


def response(sys, w):
    """G(jw) of a StateSpace, by a plain dense solve."""
    n = sys.nstates
    if n == 0:
        return np.asarray(sys.D, dtype=complex)
    return sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B) + sys.D


def smax(sys, w):
    """sigma_max(G(jw)); at w = inf the high-frequency gain."""
    if np.isinf(w):
        return np.linalg.norm(sys.D, 2)
    return np.linalg.svd(response(sys, w), compute_uv=False)[0]


def grid_max(sys, points=2000):
    """Peak of sigma_max over a log grid plus DC and the pole frequencies."""
    poles = sys.poles()
    lo = max(np.abs(poles).min() * 1e-3, 1e-6)
    hi = np.abs(poles).max() * 1e3
    w = np.concatenate(([0.0], np.geomspace(lo, hi, points),
                        np.abs(poles.imag), np.abs(poles)))
    M = 1j * w[:, None, None] * np.eye(sys.nstates) - sys.A
    G = sys.C @ np.linalg.solve(M, sys.B) + sys.D       # batched dense solves
    return np.linalg.svd(G, compute_uv=False)[:, 0].max()


def second_order(zeta, w0=1.0):
    """w0^2 / (s^2 + 2 zeta w0 s + w0^2): peak 1 / (2 zeta sqrt(1 - zeta^2))."""
    return control.ss(control.tf([w0 ** 2], [1, 2 * zeta * w0, w0 ** 2]))


# 210 cases: orders 1 to 60, SISO, square and non-square MIMO, D = 0 and
# D != 0, a third of them lightly damped (damping down to 1e-5)
def _cases():
    rng = np.random.default_rng(20240601)
    cases = []
    for k in range(210):
        n = 1 + (k * 7) % 60
        p, m = [(1, 1), (2, 2), (3, 1), (1, 4), (4, 3), (4, 4)][k % 6]
        cases.append(dict(seed=int(rng.integers(2 ** 31)), n=n, p=p, m=m,
                          d_zero=bool(k % 2), min_damping=1e-5 if k % 3 == 0 else 1e-3))
    return cases


CASES = _cases()


# ---------------------------------------------------------------------------
# against SLICOT ab13dd, the returned peak, and a dense grid
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES, ids=lambda c: f"n{c['n']}-{c['p']}x{c['m']}-s{c['seed'] % 1000}")
def test_hinfnorm_matches_slicot_ab13dd(case):
    G = modal_system(**case)
    ref, _ = control.linfnorm(G, tol=1e-12)
    value, peak = hinfnorm(G)
    assert abs(value - ref) <= 1e-8 * ref
    # the returned peak frequency realises the value
    assert abs(smax(G, peak) - value) <= 1e-8 * value


def test_slicot_comparison_covers_the_requested_range():
    ns = {c["n"] for c in CASES}
    assert len(CASES) >= 200 and min(ns) == 1 and max(ns) == 60
    shapes = {(c["p"], c["m"]) for c in CASES}
    assert (1, 1) in shapes and any(p != m for p, m in shapes)
    assert {c["d_zero"] for c in CASES} == {True, False}


@pytest.mark.parametrize("case", CASES[::10], ids=lambda c: f"n{c['n']}-s{c['seed'] % 1000}")
def test_hinfnorm_against_dense_grid(case):
    G = modal_system(**case)
    value, peak = hinfnorm(G)
    g = grid_max(G)
    # no grid point may exceed the norm ...
    assert g <= value * (1 + 1e-10)
    # ... and the grid comes close to it (it contains the pole frequencies)
    assert g >= value * (1 - 2e-2)
    # the peak is a local maximum of sigma_max
    if np.isfinite(peak) and peak > 0:
        local = [smax(G, peak * (1 + d)) for d in (-1e-6, 1e-6)]
        assert max(local) <= value * (1 + 1e-10)


def test_peak_at_infinity_and_at_dc():
    # (2s + 1)/(s + 1): the gain rises to 2 at high frequency
    assert hinfnorm(control.tf([2, 1], [1, 1])) == pytest.approx((2.0, np.inf))
    # 1/(s + 1): the peak is the DC gain
    value, peak = hinfnorm(control.tf([1], [1, 1]))
    assert value == pytest.approx(1.0, rel=1e-12) and peak == 0.0


def test_transfer_function_input_mimo():
    G = control.tf([[[1], [2, 0]], [[1, 1], [3]]],
                   [[[1, 1], [1, 2, 4]], [[1, 3, 1], [1, 0.5]]])
    value, peak = hinfnorm(G)
    ref, _ = control.linfnorm(G, tol=1e-12)     # realised by slycot td04ad
    assert value == pytest.approx(ref, rel=1e-8)
    H = np.array([[1 / (1j * peak + 1), 2j * peak / ((1j * peak) ** 2 + 2j * peak + 4)],
                  [(1j * peak + 1) / ((1j * peak) ** 2 + 3j * peak + 1), 3 / (1j * peak + 0.5)]])
    assert np.linalg.svd(H, compute_uv=False)[0] == pytest.approx(value, rel=1e-9)


# ---------------------------------------------------------------------------
# lightly damped modes: must converge, to the analytic value
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("zeta", [1e-6, 1e-8])
@pytest.mark.parametrize("w0", [1e-3, 1.0, 1e4])
def test_lightly_damped_siso_converges_to_analytic_peak(zeta, w0):
    G = second_order(zeta, w0)
    info = hinfnorm_info(G)
    exact = 1 / (2 * zeta * np.sqrt(1 - zeta ** 2))
    # G(jw) itself is known only to about eps / zeta near the resonance
    assert info.value == pytest.approx(exact, rel=100 * np.finfo(float).eps / zeta)
    assert info.peak_frequency == pytest.approx(w0, rel=1e-6)
    assert info.status == "converged" and info.iterations <= 5
    assert abs(smax(G, info.peak_frequency) - info.value) <= 1e-8 * info.value


@pytest.mark.parametrize("zeta", [1e-6, 1e-8])
@pytest.mark.parametrize("method", ["bs", "bisection"])
def test_lightly_damped_mimo_converges(zeta, method):
    rng = np.random.default_rng(7)
    A = np.zeros((8, 8))
    for i, w0 in enumerate([0.5, 1.0, 3.0, 10.0]):
        re, im = -zeta * w0, w0 * np.sqrt(1 - zeta ** 2)
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[re, im], [-im, re]]
    Q = scipy.stats.ortho_group.rvs(8, random_state=rng)
    G = control.ss(Q @ A @ Q.T, rng.standard_normal((8, 3)),
                   rng.standard_normal((2, 8)), rng.standard_normal((2, 3)))
    ref, _ = control.linfnorm(G, tol=1e-12)
    info = hinfnorm_info(G, method=method)
    assert info.value == pytest.approx(ref, rel=100 * np.finfo(float).eps / zeta)
    assert abs(smax(G, info.peak_frequency) - info.value) <= 1e-8 * info.value
    assert info.iterations < norms._MAX_ITERATIONS


def test_many_lightly_damped_modes_at_close_frequencies():
    # 20 modes with damping 1e-6 packed within 1 % in frequency. SLICOT
    # ab13dd fails on this one (SlycotArithmeticError: QR did not converge),
    # so the reference is a fine grid around every mode.
    rng = np.random.default_rng(11)
    n = 40
    modes = np.linspace(1.0, 1.01, 20)
    A = np.zeros((n, n))
    for i, w0 in enumerate(modes):
        re, im = -1e-6 * w0, w0
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[re, im], [-im, re]]
    Q = scipy.stats.ortho_group.rvs(n, random_state=rng)
    G = control.ss(Q @ A @ Q.T, rng.standard_normal((n, 2)),
                   rng.standard_normal((2, n)), 0)
    value, peak = hinfnorm(G)
    w = np.concatenate([w0 + np.linspace(-5e-6, 5e-6, 1001) for w0 in modes])
    fine = sigma(G, w)[:, 0].max()    # sigma itself is checked against numpy below
    assert value * (1 - 1e-5) <= fine <= value * (1 + 1e-10)
    assert abs(smax(G, peak) - value) <= 1e-8 * value


def test_grid_misses_a_lightly_damped_peak():
    # the reason for level sets: 1000 log-spaced points see a fraction of it
    G = second_order(1e-6, w0=1.2345)
    value, _ = hinfnorm(G)
    grid = sigma(G, np.logspace(-2, 2, 1000))[:, 0].max()
    assert grid < 0.01 * value


def test_defective_a_matrix_uses_exact_evaluation():
    # a Jordan block: the modal form is unusable (V singular)
    n = 40
    A = -np.eye(n) + np.diag(np.ones(n - 1), 1)
    rng = np.random.default_rng(3)
    G = control.ss(A, rng.standard_normal((n, 2)), rng.standard_normal((2, n)), 0)
    ref, _ = control.linfnorm(G, tol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        value, peak = hinfnorm(G)
    assert value == pytest.approx(ref, rel=1e-8)
    assert abs(smax(G, peak) - value) <= 1e-8 * value


# ---------------------------------------------------------------------------
# the two methods, and the record of the iteration
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(12))
def test_bisection_agrees_with_bruinsma_steinbuch(seed):
    G = modal_system(seed, n=3 + 3 * seed, p=2, m=3, d_zero=seed % 2 == 0)
    bs = hinfnorm_info(G)
    bi = hinfnorm_info(G, method="bisection")
    assert bi.value == pytest.approx(bs.value, rel=3e-10)
    # the final bracket is tight and contains the value
    assert bi.upper_bounds[-1] - bi.lower_bounds[-1] <= 1e-10 * bi.lower_bounds[-1]
    for info in (bs, bi):
        assert info.lower_bounds[-1] <= info.value * (1 + 1e-15)
        assert info.value <= info.upper_bounds[-1]
        assert len(info.levels) == len(info.crossings) == info.iterations
        assert np.all(np.diff(info.lower_bounds) >= 0)
        assert np.all(np.diff(info.upper_bounds) <= 0)
    # each level is correctly classified: above the norm iff no crossing
    for gamma, crossed in zip(bi.levels, bi.crossings):
        if abs(gamma - bs.value) > 1e-9 * bs.value:
            assert crossed == (gamma < bs.value)
    assert bs.iterations < bi.iterations


def test_info_is_a_frozen_dataclass():
    info = hinfnorm_info(second_order(0.1))
    assert isinstance(info, HinfNormInfo)
    with pytest.raises(AttributeError):
        info.value = 0.0
    assert (info.value, info.peak_frequency) == hinfnorm(second_order(0.1))
    assert info.method == "bs"


@pytest.mark.parametrize("tol", [1e-2, 1e-4, 1e-6, 1e-8])
def test_tolerance_is_relative_accuracy(tol):
    G = modal_system(5, 20, 3, 2)
    ref, _ = control.linfnorm(G, tol=1e-12)
    # slack 1e-10: G(jw) itself carries rounding errors of that order here
    for method in ("bs", "bisection"):
        value, peak = hinfnorm(G, tol=tol, method=method)
        assert ref * (1 - tol - 1e-10) <= value <= ref * (1 + 1e-10)
        assert smax(G, peak) == pytest.approx(value, rel=1e-12)


def test_iteration_cap_raises_instead_of_looping(monkeypatch):
    monkeypatch.setattr(norms, "_MAX_ITERATIONS", 0)
    with pytest.raises(RuntimeError, match="did not converge in 0 level tests"):
        hinfnorm(second_order(0.1))
    with pytest.raises(RuntimeError, match="method='bisection'"):
        hinfnorm(second_order(0.1), method="bisection")


# ---------------------------------------------------------------------------
# infinite norms, static and zero systems
# ---------------------------------------------------------------------------

def test_unstable_system_has_infinite_norm():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        value, peak = hinfnorm(control.tf([1], [1, -1]))
    assert value == np.inf and np.isnan(peak)
    assert hinfnorm_info(control.tf([1], [1, -1, 4])).status == "unstable"


@pytest.mark.parametrize("den, w_pole", [([1, 0], 0.0), ([1, 0, 4], 2.0),
                                         ([1, 1, 9, 9], 3.0)])
def test_imaginary_axis_pole_is_reported(den, w_pole):
    # 1/s, 1/(s^2 + 4) and 1/((s + 1)(s^2 + 9))
    G = control.tf([1], den)
    with pytest.warns(ImaginaryAxisPoleWarning, match="on the imaginary axis"):
        value, peak = hinfnorm(G)
    assert value == np.inf
    assert peak == pytest.approx(w_pole, abs=1e-12)
    with pytest.warns(ImaginaryAxisPoleWarning):
        assert hinfnorm_info(G).status == "imaginary-axis pole"


def test_static_system_norm_is_largest_singular_value():
    D = np.array([[1.0, 2.0], [3.0, 4.0], [0.5, -1.0]])
    assert hinfnorm(D) == (pytest.approx(np.linalg.svd(D)[1][0], rel=1e-14), 0.0)
    assert hinfnorm(-3.0) == (3.0, 0.0)
    assert hinfnorm(control.ss([], [], [], [[2.5, 0.0]]))[0] == 2.5
    assert hinfnorm_info(D).status == "static"


def test_zero_system():
    G = control.ss([[-1.0, 0.0], [0.0, -2.0]], np.zeros((2, 1)), [[1.0, 1.0]], 0)
    assert hinfnorm(G) == (0.0, 0.0)
    assert h2norm(G) == 0.0


# ---------------------------------------------------------------------------
# properties (hypothesis, derandomised so that runs are reproducible)
# ---------------------------------------------------------------------------

systems = st.builds(
    lambda seed, n, shape, d_zero: modal_system(seed, n, *shape, d_zero=d_zero),
    st.integers(0, 10 ** 6), st.integers(1, 12),
    st.sampled_from([(1, 1), (2, 2), (2, 3)]), st.booleans())


@settings(derandomize=True, max_examples=25, deadline=None)
@given(G=systems, a=st.floats(-1e3, 1e3).filter(lambda a: abs(a) > 1e-3))
def test_scaling(G, a):
    assert hinfnorm(a * G)[0] == pytest.approx(abs(a) * hinfnorm(G)[0], rel=1e-9)


@settings(derandomize=True, max_examples=20, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n1=st.integers(1, 10), n2=st.integers(1, 10))
def test_submultiplicative_and_triangle(seed, n1, n2):
    G1 = modal_system(seed, n1, 2, 2)
    G2 = modal_system(seed + 1, n2, 2, 2)
    g1, g2 = hinfnorm(G1)[0], hinfnorm(G2)[0]
    assert hinfnorm(G1 * G2)[0] <= g1 * g2 * (1 + 1e-9)
    assert hinfnorm(G1 + G2)[0] <= (g1 + g2) * (1 + 1e-9)


@settings(derandomize=True, max_examples=20, deadline=None)
@given(G=systems, w=st.floats(0, 1e3))
def test_norm_bounds_every_frequency(G, w):
    assert smax(G, w) <= hinfnorm(G)[0] * (1 + 1e-10)


# ---------------------------------------------------------------------------
# the Hamiltonian
# ---------------------------------------------------------------------------

def test_hamiltonian_is_the_thesis_matrix_for_d_zero():
    G = modal_system(1, 5, 2, 3, d_zero=True)
    gamma = 2.5
    expected = np.block([[G.A, G.B @ G.B.T / gamma],
                         [-G.C.T @ G.C / gamma, -G.A.T]])
    np.testing.assert_allclose(hamiltonian(G, gamma), expected, rtol=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_hamiltonian_eigenvalues_cross_the_axis_at_the_norm(seed):
    G = modal_system(seed, 4 + 2 * seed, 3, 2, d_zero=seed % 2 == 1)
    value, _ = control.linfnorm(G, tol=1e-12)
    J = np.block([[np.zeros((G.nstates,) * 2), np.eye(G.nstates)],
                  [-np.eye(G.nstates), np.zeros((G.nstates,) * 2)]])
    # above the norm: no eigenvalue near the imaginary axis
    H = hamiltonian(G, 1.01 * value)
    assert np.abs(np.linalg.eigvals(H).real).min() > 1e-8 * np.abs(H).max()
    np.testing.assert_allclose(J @ H, (J @ H).T, atol=1e-12 * np.abs(H).max())
    # below it: imaginary eigenvalues jw where gamma is a singular value of G(jw)
    gamma = 0.99 * value
    lam = np.linalg.eigvals(hamiltonian(G, gamma))
    on_axis = lam[np.abs(lam.real) < 1e-8 * np.abs(lam).max()]
    assert on_axis.size >= 2
    for w in np.abs(on_axis.imag):
        sv = np.linalg.svd(response(G, w), compute_uv=False)
        assert np.min(np.abs(sv - gamma)) <= 1e-7 * gamma


def test_hamiltonian_needs_gamma_above_sigma_max_of_d():
    G = control.ss([[-1.0]], [[1.0]], [[1.0]], [[2.0]])
    with pytest.raises(ValueError, match=r"must exceed sigma_max\(D\) = 2.0"):
        hamiltonian(G, 2.0)
    with pytest.raises(ValueError, match="Parameter gamma should be finite and > 0"):
        hamiltonian(G, -1.0)


# ---------------------------------------------------------------------------
# H2 norm
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(8))
def test_h2norm_matches_slicot_ab13bd(seed):
    G = modal_system(seed, 2 + 5 * seed, 1 + seed % 3, 1 + seed % 2, d_zero=True)
    ref = control.norm(G, 2, method="slycot")
    assert h2norm(G) == pytest.approx(ref, rel=1e-9)


def test_h2norm_parseval_by_frequency_integration():
    # ||G||_2^2 = (1/pi) int_0^inf ||G(jw)||_F^2 dw, for a MIMO system
    G = modal_system(42, 6, 2, 2, d_zero=True, min_damping=0.05)
    poles = np.abs(G.poles())

    def integrand(w):
        return np.sum(np.abs(response(G, w)) ** 2)

    breaks = np.sort(np.concatenate(([0.0], poles, 10 * poles.max() * np.ones(1))))
    total = sum(scipy.integrate.quad(integrand, a, b, limit=200, epsabs=0,
                                     epsrel=1e-12)[0]
                for a, b in zip(breaks[:-1], breaks[1:]))
    total += scipy.integrate.quad(integrand, breaks[-1], np.inf, limit=200)[0]
    assert h2norm(G) == pytest.approx(np.sqrt(total / np.pi), rel=1e-8)


def test_h2norm_closed_forms_and_infinite_cases():
    # 1/(s + a): ||.||_2 = 1/sqrt(2a); w0^2/(s^2 + 2 z w0 s + w0^2): sqrt(w0/(4 z))
    assert h2norm(control.tf([1], [1, 4])) == pytest.approx(np.sqrt(1 / 8), rel=1e-13)
    assert h2norm(second_order(0.3, 2.0)) == pytest.approx(np.sqrt(2.0 / 1.2), rel=1e-12)
    assert h2norm(control.tf([1, 0], [1, 1])) == np.inf            # D != 0
    assert h2norm(control.tf([1], [1, -1])) == np.inf              # unstable
    assert h2norm(np.zeros((2, 2))) == 0.0
    assert h2norm(np.ones((2, 2))) == np.inf
    with pytest.warns(ImaginaryAxisPoleWarning, match="H2 norm is infinite"):
        assert h2norm(control.tf([1], [1, 0, 1])) == np.inf


# ---------------------------------------------------------------------------
# singular values
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("n, p, m", [(3, 2, 2), (10, 1, 3), (30, 4, 3), (60, 3, 5)])
def test_sigma_matches_svd_of_direct_evaluation(n, p, m):
    G = modal_system(n, n, p, m)
    omega = np.concatenate(([0.0], np.logspace(-2, 3, 300)))
    sv = sigma(G, omega)
    assert sv.shape == (omega.size, min(p, m))
    expected = np.array([np.linalg.svd(response(G, w), compute_uv=False)
                         for w in omega])
    np.testing.assert_allclose(sv, expected, rtol=1e-9,
                               atol=1e-12 * expected.max())
    assert np.all(np.diff(sv, axis=1) <= 0)


def test_sigma_special_cases():
    assert sigma(np.diag([3.0, 1.0]), [0.0, 5.0]).tolist() == [[3.0, 1.0]] * 2
    G = control.tf([1], [1, 0, 1])                       # pole at s = j
    sv = sigma(G, [0.0, 1.0, 2.0])
    assert sv[1, 0] == np.inf and sv[0, 0] == pytest.approx(1.0)
    # an empty or negative grid is refused in the words of every function
    # that takes frequencies (_validate.check_frequencies)
    with pytest.raises(ValueError, match=r"Parameter omega is empty"):
        sigma(G, [])
    with pytest.raises(ValueError, match=r"should hold frequencies >= 0 .* "
                       r"omega\[0\] = -0\.7 \(1 of its 1 entry is negative\)"):
        sigma(G, [-0.7])


# ---------------------------------------------------------------------------
# error messages
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("func", [hinfnorm, hinfnorm_info, h2norm,
                                  lambda s: sigma(s, [1.0]),
                                  lambda s: hamiltonian(s, 1.0)])
def test_wrong_type_is_rejected(func):
    with pytest.raises(TypeError, match="Parameter sys should be a control.StateSpace"):
        func("not a system")


@pytest.mark.parametrize("func", [hinfnorm, h2norm, lambda s: sigma(s, [1.0]),
                                  lambda s: hamiltonian(s, 1.0)])
def test_discrete_time_is_rejected(func):
    Gd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1)
    with pytest.raises(ValueError, match="discrete-time system .* control.d2c"):
        func(Gd)


@pytest.mark.parametrize("tol, err, match", [
    (0.0, ValueError, "tol should be finite and > 0"),
    (-1e-3, ValueError, "tol should be finite and > 0"),
    (np.nan, ValueError, "tol should be finite and > 0"),
    (1.0, ValueError, r"1e-14 <= tol < 1"),
    (1e-16, ValueError, "double precision"),
    ("small", TypeError, "tol should be a real number"),
])
def test_bad_tol_is_rejected(tol, err, match):
    with pytest.raises(err, match=match):
        hinfnorm(second_order(0.1), tol=tol)


@pytest.mark.parametrize("method", ["newton", "BS", None, 1])
def test_bad_method_is_rejected(method):
    # check_choice's wording: ValueError for an unknown string, TypeError otherwise
    exc = ValueError if isinstance(method, str) else TypeError
    with pytest.raises(exc, match="Parameter method .*should be one of 'bs', 'bisection'"):
        hinfnorm(second_order(0.1), method=method)


def test_bad_omega_is_rejected():
    with pytest.raises(ValueError, match="Parameter omega has shape"):
        sigma(second_order(0.1), np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"omega should hold finite frequencies "
                       r"\(rad/s\), but omega\[1\] = nan"):
        sigma(second_order(0.1), [1.0, np.nan])
    with pytest.raises(TypeError, match="omega should be a sequence of real frequencies"):
        sigma(second_order(0.1), ["a"])


# ---------------------------------------------------------------------------
# slycot stays a test dependency: tests/test_layers.py (no module imports it,
# and every numerics module runs with slycot unimportable)
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# plotting: draws what norms computes, into a given axes, returns the figure
# ---------------------------------------------------------------------------

def test_plot_sigma_draws_the_singular_values():
    import matplotlib.pyplot as plt
    from fourdof_edu.plotting import plot_sigma
    G = modal_system(4, 6, 3, 2)
    omega = np.logspace(-1, 2, 50)
    fig, ax = plt.subplots()
    try:
        out = plot_sigma([G, second_order(0.1)], omega=omega, ax=ax, labels=["G", "g"])
        assert out is fig and len(ax.lines) == 3        # 2 for G, 1 for g
        np.testing.assert_allclose(ax.lines[0].get_ydata(), sigma(G, omega)[:, 0])
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
        with pytest.raises(ValueError, match="labels has 1 entries but there are 2"):
            plot_sigma([G, G], labels=["only one"])
        with pytest.raises(ValueError, match=r"Parameter omega should hold frequencies > 0"):
            plot_sigma(G, omega=[0.0, 1.0])
    finally:
        plt.close("all")


def test_plot_weights_and_hamiltonian_eigenvalues():
    import matplotlib.pyplot as plt
    from fourdof_edu.plotting import plot_hamiltonian_eigenvalues, plot_weights
    s = control.tf("s")
    Wc = 10 / (1e4 * s + 1)
    try:
        diag = control.ss(control.append(control.ss(Wc), control.ss(Wc)))
        fig = plot_weights({"W_c": diag, "W_a": (s + 5e-7) / (s + 1)},
                           omega=np.logspace(-6, 2, 40))
        ax = fig.axes[0]
        assert len(ax.lines) == 2                 # equal diagonal entries once
        w = np.logspace(-6, 2, 40)
        np.testing.assert_allclose(ax.lines[0].get_ydata(), 10 / np.abs(1e4j * w + 1),
                                   rtol=1e-10)
        with pytest.raises(ValueError, match="not diagonal"):
            plot_weights(modal_system(1, 3, 2, 2))
        G = second_order(0.4, 1.5)
        fig = plot_hamiltonian_eigenvalues(G, [2.0, 1.0])
        offsets = fig.axes[0].collections[1].get_offsets()
        lam = np.linalg.eigvals(hamiltonian(G, 1.0))
        np.testing.assert_allclose(np.sort_complex(offsets[:, 0] + 1j * offsets[:, 1]),
                                   np.sort_complex(lam), atol=1e-12)
        with pytest.raises(ValueError, match="static gain"):
            plot_hamiltonian_eigenvalues(np.eye(2), [1.0])
    finally:
        plt.close("all")


def test_a_flat_peak_next_to_the_climbs_point_is_not_skipped():
    """Regression (found by the reduce tests): the difference between a
    40-state system and its balanced truncation to 32 states has a very flat
    maximum; the level test once trusted the climb's point, which sat a hair
    below the level next to an ill-conditioned crossing, to vouch for its
    whole interval, and returned a norm 2.3e-6 too low."""
    from fourdof_edu import reduce as R
    G = random_modal_stable_ss(108, 40, 2, 3)     # test_reduce's draws, bit for bit
    a = R._split(G, R.DEFAULT_RTOL)
    b = R._split(R.balred(G, 32), R.DEFAULT_RTOL)
    diff = R._difference(a.As, a.Bs, a.Cs, a.D, b.As, b.Bs, b.Cs, b.D)
    value, w = hinfnorm(diff)
    grid = np.linspace(0.45, 0.47, 4001)
    H = np.array([diff.C @ np.linalg.solve(1j * x * np.eye(diff.nstates) - diff.A, diff.B)
                  + diff.D for x in grid])
    peak = np.linalg.svd(H, compute_uv=False)[:, 0].max()
    assert value >= peak * (1 - 1e-10)
    assert value == pytest.approx(hinfnorm(diff, method="bisection")[0], rel=1e-9)
