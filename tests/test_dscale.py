"""Tests of D-scale fitting (``fourdof_edu.dscale``: ``fit_dscale``,
``fit_dscale_info``; also importable from ``fourdof_edu.dk``).

References are independent of the code under test: magnitudes of known
zero-pole systems (product formula), frequency responses of the returned
StateSpace evaluated by python-control and by a plain linear solve, closed
forms for constant fits, SLICOT ``sb10yd`` (through slycot, run in a
subprocess under a time limit) and scipy's SLSQP on the minimax problem.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import control
import scipy.optimize
from hypothesis import HealthCheck, given, settings, strategies as st

from fourdof_edu.dscale import DScaleFitResult, fit_dscale, fit_dscale_info


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------

def zp_magnitude(zeros, poles, gain, omega):
    s = 1j * np.asarray(omega)
    num = np.prod([s - z for z in zeros], axis=0) if len(zeros) else 1.0
    den = np.prod([s - p for p in poles], axis=0) if len(poles) else 1.0
    return np.abs(gain * num / den) * np.ones(s.shape)


def solve_response(sys, omega):
    """C (jwI - A)^-1 B + D by a plain linear solve (no Hessenberg form)."""
    n = sys.nstates
    out = []
    for w in omega:
        h = sys.D[0, 0] + (sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B))[0, 0] \
            if n else sys.D[0, 0]
        out.append(h)
    return np.array(out)


def db(ratio):
    return 20 * np.log10(ratio)


def random_roots(rng, k, lo, hi, damping=(0.05, 0.5)):
    """k stable roots with corner frequencies in 10**[lo, hi]: real ones and
    conjugate pairs (some lightly damped)."""
    roots = []
    while len(roots) < k:
        w = 10 ** rng.uniform(lo, hi)
        if k - len(roots) >= 2 and rng.random() < 0.5:
            z = rng.uniform(*damping)
            r = w * complex(-z, np.sqrt(1 - z * z))
            roots += [r, r.conjugate()]
        else:
            roots.append(complex(-w, 0))
    return np.array(roots)


def assert_stable_minimum_phase_biproper(sys, order):
    assert isinstance(sys, control.StateSpace)
    assert sys.isctime(strict=True)
    assert (sys.ninputs, sys.noutputs, sys.nstates) == (1, 1, order)
    d = sys.D[0, 0]
    assert np.isfinite(d) and d != 0
    if order:
        poles = np.linalg.eigvals(sys.A)
        zeros = np.linalg.eigvals(sys.A - sys.B @ sys.C / d)
        assert np.all(poles.real < 0), poles
        assert np.all(zeros.real < 0), zeros


def sort_roots(r):
    r = np.asarray(r, dtype=complex)
    return r[np.lexsort((r.imag, np.abs(r)))]


# ----------------------------------------------------------------------------
# exact recovery
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 6])
def test_exact_recovery_of_known_systems(order):
    rng = np.random.default_rng(100 + order)
    for _ in range(3):
        zeros = random_roots(rng, order, -2, 2)
        poles = random_roots(rng, order, -2, 2)
        gain = 10 ** rng.uniform(-2, 2)
        omega = np.logspace(-3, 3, 90)
        mag = zp_magnitude(zeros, poles, gain, omega)
        fit = fit_dscale_info(omega, mag, order)
        assert fit.error_db_max < 1e-6, (zeros, poles)
        assert_stable_minimum_phase_biproper(fit.system, order)
        # Dense grid between and beyond the data points, evaluated by
        # python-control (SLICOT tb05ad when available) and a plain solve.
        dense = np.logspace(-4, 4, 1500)
        truth = zp_magnitude(zeros, poles, gain, dense)
        assert np.max(np.abs(db(np.abs(fit.system(1j * dense)) / truth))) < 1e-6
        assert np.max(np.abs(db(np.abs(solve_response(fit.system, dense)) / truth))) < 1e-6
        # A magnitude determines a minimum-phase system (up to sign): the
        # poles and zeros themselves are recovered.
        np.testing.assert_allclose(sort_roots(fit.system.poles()), sort_roots(poles),
                                   rtol=1e-5)
        np.testing.assert_allclose(abs(fit.system.D[0, 0]),
                                   gain, rtol=1e-6)


def test_exact_recovery_over_dk_ranges():
    """D-scales spanning 1e-4..1e4 rad/s and 1e-3..1e3 in magnitude."""
    zeros = [-2e-3, -1e-1, -0.4 + 2j, -0.4 - 2j, -2e3]
    poles = [-2e-4, -1e-2, -0.05 + 0.7j, -0.05 - 0.7j, -20.0]
    gain = 1e-3
    omega = np.logspace(-4, 4, 120)
    mag = zp_magnitude(zeros, poles, gain, omega)
    assert mag.max() / mag.min() > 1e4
    fit = fit_dscale_info(omega, mag, 5)
    assert fit.error_db_max < 1e-6
    dense = np.logspace(-5, 5, 2000)
    truth = zp_magnitude(zeros, poles, gain, dense)
    assert np.max(np.abs(db(np.abs(fit.system(1j * dense)) / truth))) < 1e-6
    assert_stable_minimum_phase_biproper(fit.system, 5)
    # The realisation is well scaled, not companion-like.
    assert np.linalg.norm(fit.system.A) < 1e3 * np.max(np.abs(poles))


def test_fit_dscale_returns_the_system_of_fit_dscale_info():
    omega = np.logspace(-2, 2, 30)
    mag = zp_magnitude([-0.3, -20], [-1, -4], 2.0, omega) * (1 + 0.05 * np.sin(5 * np.log(omega)))
    sys = fit_dscale(omega, mag, 2, method="log-chebyshev")
    info = fit_dscale_info(omega, mag, 2, method="log-chebyshev")
    assert isinstance(info, DScaleFitResult)
    for part in "ABCD":
        np.testing.assert_array_equal(getattr(sys, part), getattr(info.system, part))
    # The reported numbers describe the returned system.
    resp = np.abs(solve_response(info.system, omega))
    np.testing.assert_allclose(info.fitted_magnitude, resp, rtol=1e-12)
    err = db(resp / mag)
    assert info.error_db_max == pytest.approx(np.max(np.abs(err)), rel=1e-9)
    assert info.error_db_rms == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-9)
    np.testing.assert_array_equal(info.omega, omega)
    np.testing.assert_array_equal(info.magnitude, mag)
    assert info.order == 2 and info.method == "log-chebyshev"


# ----------------------------------------------------------------------------
# order 0 and constant data
# ----------------------------------------------------------------------------

def test_order_zero_is_geometric_mean_or_log_midrange():
    rng = np.random.default_rng(3)
    omega = np.logspace(-1, 1, 25)
    mag = np.exp(rng.normal(0, 1, omega.size))
    ls = fit_dscale_info(omega, mag, 0)
    cheb = fit_dscale_info(omega, mag, 0, method="log-chebyshev")
    assert ls.system.nstates == 0 and cheb.system.nstates == 0
    assert ls.system.D[0, 0] == pytest.approx(np.exp(np.mean(np.log(mag))), rel=1e-12)
    assert cheb.system.D[0, 0] == pytest.approx(np.sqrt(mag.min() * mag.max()), rel=1e-9)
    # minimax: the two extremes have equal and opposite dB errors
    assert cheb.error_db_max == pytest.approx(db(np.sqrt(mag.max() / mag.min())), rel=1e-9)
    # weighted least squares: weights multiply the log error
    wts = rng.uniform(0.1, 2.0, omega.size)
    wls = fit_dscale_info(omega, mag, 0, weights=wts)
    expected = np.exp(np.sum(wts ** 2 * np.log(mag)) / np.sum(wts ** 2))
    assert wls.system.D[0, 0] == pytest.approx(expected, rel=1e-12)


def test_weighted_chebyshev_constant_against_brute_force():
    rng = np.random.default_rng(4)
    omega = np.logspace(0, 2, 12)
    mag = np.exp(rng.normal(0, 1, omega.size))
    wts = rng.uniform(0.2, 1.0, omega.size)
    fit = fit_dscale_info(omega, mag, 0, weights=wts, method="log-chebyshev")
    c = np.log(fit.system.D[0, 0])
    grid = np.linspace(np.log(mag).min(), np.log(mag).max(), 200001)
    objective = np.max(wts[:, None] * np.abs(grid[None, :] - np.log(mag)[:, None]), axis=0)
    best = grid[np.argmin(objective)]
    assert c == pytest.approx(best, abs=2e-5)


@pytest.mark.parametrize("order", [0, 1, 2, 5, 8])
@pytest.mark.parametrize("method", ["log-ls", "log-chebyshev"])
def test_constant_magnitude_gives_a_constant_at_any_order(order, method):
    omega = np.logspace(-4, 4, 40)
    fit = fit_dscale_info(omega, np.full(omega.size, 3.7), order, method=method)
    assert_stable_minimum_phase_biproper(fit.system, order)
    dense = np.logspace(-7, 7, 2000)
    assert np.max(np.abs(db(np.abs(fit.system(1j * dense)) / 3.7))) < 1e-6


# ----------------------------------------------------------------------------
# weights and the log-Chebyshev criterion
# ----------------------------------------------------------------------------

def test_zero_weights_ignore_outliers():
    zeros, poles, gain = [-0.05, -2 + 3j, -2 - 3j], [-0.5, -0.1 + 1j, -0.1 - 1j], 0.3
    omega = np.logspace(-2, 2, 50)
    mag = zp_magnitude(zeros, poles, gain, omega)
    corrupt = mag.copy()
    corrupt[[5, 17, 33]] *= [10.0, 0.1, 3.0]
    wts = np.ones(omega.size)
    wts[[5, 17, 33]] = 0.0
    fit = fit_dscale_info(omega, corrupt, 3, weights=wts)
    assert np.max(np.abs(db(fit.fitted_magnitude / mag))) < 1e-6
    unweighted = fit_dscale_info(omega, corrupt, 3)
    assert np.max(np.abs(db(unweighted.fitted_magnitude / mag))) > 0.1


def _slsqp_minimax(fit, order):
    """Largest dB error of SLSQP on the epigraph form, started at ``fit``.

    An independent minimax solver over the zero-pole-gain of the fit (real
    and complex roots kept as they are), to compare against.
    """
    omega, mag = fit.omega, fit.magnitude
    z = fit.system.zeros() if order else []
    p = fit.system.poles()
    k = fit.system.D[0, 0]

    def pack(roots):
        out = []
        for r in roots:
            if abs(r.imag) < 1e-12 * abs(r):
                out.append(r.real)
            elif r.imag > 0:
                out += [r.real, r.imag]
        return out

    def unpack(v, template):
        roots, i = [], 0
        for r in template:
            if abs(r.imag) < 1e-12 * abs(r):
                roots.append(v[i])
                i += 1
            elif r.imag > 0:
                roots += [complex(v[i], v[i + 1]), complex(v[i], -v[i + 1])]
                i += 2
        return roots, i

    v0 = np.array(pack(z) + pack(p) + [np.log(abs(k))])

    def err(v):
        zz, i = unpack(v, z)
        pp, j = unpack(v[i:], p)
        return np.log(zp_magnitude(zz, pp, np.exp(v[-1]), omega) / mag)

    t0 = np.max(np.abs(err(v0)))
    res = scipy.optimize.minimize(
        lambda u: u[-1], np.append(v0, t0), method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda u: u[-1] - err(u[:-1])},
                     {"type": "ineq", "fun": lambda u: u[-1] + err(u[:-1])}],
        options={"maxiter": 300, "ftol": 1e-12})
    return db(np.exp(np.max(np.abs(err(res.x[:-1])))))


def test_log_chebyshev_minimises_the_largest_error():
    rng = np.random.default_rng(11)
    omega = np.logspace(-2, 2, 40)
    for order in (1, 2, 3):
        zeros = random_roots(rng, order + 1, -1.5, 1.5)
        poles = random_roots(rng, order + 1, -1.5, 1.5)
        mag = zp_magnitude(zeros, poles, 1.0, omega) * 10 ** (rng.normal(0, 0.3, omega.size) / 20)
        ls = fit_dscale_info(omega, mag, order)
        cheb = fit_dscale_info(omega, mag, order, method="log-chebyshev")
        assert_stable_minimum_phase_biproper(cheb.system, order)
        assert cheb.error_db_max <= ls.error_db_max + 1e-9
        assert ls.error_db_rms <= cheb.error_db_rms + 1e-9
        # SLSQP started at our minimax fit finds nothing noticeably better.
        assert _slsqp_minimax(cheb, order) >= cheb.error_db_max - 1e-3


# ----------------------------------------------------------------------------
# against SLICOT sb10yd
# ----------------------------------------------------------------------------

_SB10YD = r"""
import json, sys
import numpy as np, slycot, control
results = []
for data in json.loads(sys.stdin.read()):
    w, m = np.array(data["omega"]), np.array(data["magnitude"])
    out = {}
    for n in data["orders"]:
        # sb10yd fits the magnitude only (with flag=1 the phase is ignored)
        res = slycot.sb10yd(0, 1, w.size, m.copy(), np.zeros_like(m), w.copy(), n, 0.0)
        A, B, C, D = res[-4:]
        h = np.abs(control.ss(A, B, C, D)(1j * w))
        poles = np.linalg.eigvals(A) if A.size else np.zeros(0)
        out[str(n)] = {"fitted": h.tolist(), "order": int(A.shape[0]),
                       "max_pole_real": float(poles.real.max()) if poles.size else -1.0}
    results.append(out)
print(json.dumps(results))
"""


def sb10yd_fits(datasets, timeout=120):
    """sb10yd's fits of [(omega, magnitude, orders), ...], as fitted magnitudes.

    Run in a subprocess under a time limit (SLICOT calls can hang).
    """
    payload = [{"omega": list(map(float, w)), "magnitude": list(map(float, m)),
                "orders": list(orders)} for w, m, orders in datasets]
    proc = subprocess.run([sys.executable, "-c", _SB10YD], input=json.dumps(payload),
                          capture_output=True, text=True, timeout=timeout, check=True)
    return json.loads(proc.stdout)


EXACT_ZEROS = [-0.01, -0.5 + 2j, -0.5 - 2j]
EXACT_POLES = [-0.2, -0.05 + 0.5j, -0.05 - 0.5j]


@pytest.fixture(scope="module")
def sb10yd_cases():
    """Seeded data sets and sb10yd's fits of them (one subprocess for all).

    Three realistic D-scale curves (an order-4 magnitude with 0.5 dB of
    seeded noise, fitted at orders 2 to 4), then noise-free order-3 data.
    """
    rng = np.random.default_rng(2024)
    omega = np.logspace(-3, 3, 60)
    datasets = []
    for _ in range(3):
        zeros = random_roots(rng, 4, -2, 2)
        poles = random_roots(rng, 4, -2, 2)
        mag = zp_magnitude(zeros, poles, 10 ** rng.uniform(-1, 1), omega)
        datasets.append((omega, mag * 10 ** (rng.normal(0, 0.5, omega.size) / 20), (2, 3, 4)))
    w = np.logspace(-3, 2, 50)
    datasets.append((w, zp_magnitude(EXACT_ZEROS, EXACT_POLES, 2.0, w), (3,)))
    return datasets, sb10yd_fits(datasets)


def test_against_slicot_sb10yd_on_noisy_dscale_data(sb10yd_cases):
    """Our log least-squares fit has an rms dB error no larger than sb10yd's
    (which minimises an error in the squared magnitude, not in dB), and our
    log-Chebyshev fit a largest dB error no larger than sb10yd's."""
    datasets, refs = sb10yd_cases
    rows = []
    for trial, ((omega, mag, orders), ref) in enumerate(zip(datasets[:-1], refs[:-1])):
        for n in orders:
            sb = ref[str(n)]
            assert sb["order"] == n and sb["max_pole_real"] < 0
            sb_err = db(np.array(sb["fitted"]) / mag)
            sb_max, sb_rms = np.max(np.abs(sb_err)), np.sqrt(np.mean(sb_err ** 2))
            ls = fit_dscale_info(omega, mag, n)
            cheb = fit_dscale_info(omega, mag, n, method="log-chebyshev")
            rows.append((trial, n, ls.error_db_rms, sb_rms, cheb.error_db_max, sb_max,
                         ls.error_db_max))
            assert ls.error_db_rms <= sb_rms * (1 + 1e-9)
            assert cheb.error_db_max <= sb_max * (1 + 1e-9)
            assert ls.error_db_max <= 2.0 * sb_max
    print("\ntrial order  ls_rms  sb_rms  cheb_max  sb_max  ls_max  [dB]")
    for r in rows:
        print("%5d %5d  %6.3f  %6.3f  %8.3f  %6.3f  %6.3f" % r)


def test_exact_data_against_slicot_sb10yd(sb10yd_cases):
    """On noise-free data of the fitted order we are exact; sb10yd is not."""
    (omega, mag, _), ref = sb10yd_cases[0][-1], sb10yd_cases[1][-1]["3"]
    sb_max = np.max(np.abs(db(np.array(ref["fitted"]) / mag)))
    ours = fit_dscale_info(omega, mag, 3)
    print(f"\nexact order-3 data: ours {ours.error_db_max:.2e} dB, sb10yd {sb_max:.2e} dB")
    assert ours.error_db_max < 1e-8
    assert ours.error_db_max <= sb_max


# ----------------------------------------------------------------------------
# stability and minimum phase over generated data
# ----------------------------------------------------------------------------

@st.composite
def smooth_curves(draw):
    """Random smooth positive curves on a random logarithmic grid."""
    lo = draw(st.floats(-4, 0))
    span = draw(st.floats(1, 7))
    npts = draw(st.integers(18, 70))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    x = np.linspace(lo, lo + span, npts)
    logm = np.full(npts, rng.normal(0, 2))
    for _ in range(rng.integers(0, 5)):        # steps (slopes) and bumps
        c, width, height = rng.uniform(lo, lo + span), rng.uniform(0.05, 1.5), rng.normal(0, 2)
        if rng.random() < 0.5:
            logm += height * np.tanh((x - c) / width)
        else:
            logm += height * np.exp(-((x - c) / width) ** 2)
    logm += rng.normal(0, draw(st.sampled_from([0.0, 0.01, 0.1])), npts)
    order = draw(st.integers(0, min(6, (npts - 2) // 2)))
    method = draw(st.sampled_from(["log-ls", "log-ls", "log-chebyshev"]))
    return 10 ** x, np.exp(logm), order, method


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(smooth_curves())
def test_always_stable_minimum_phase_and_no_worse_than_a_constant(data):
    omega, mag, order, method = data
    fit = fit_dscale_info(omega, mag, order, method=method)
    assert_stable_minimum_phase_biproper(fit.system, order)
    assert np.all(np.isfinite(fit.fitted_magnitude)) and np.all(fit.fitted_magnitude > 0)
    np.testing.assert_allclose(fit.fitted_magnitude,
                               np.abs(solve_response(fit.system, omega)), rtol=1e-8)
    # Order n contains the constants (a zero on each pole), so its best fit
    # is never worse than the order-0 fit.
    const = fit_dscale_info(omega, mag, 0, method=method)
    if method == "log-ls":
        assert fit.error_db_rms <= const.error_db_rms + 1e-9
    else:
        assert fit.error_db_max <= const.error_db_max + 1e-9


# ----------------------------------------------------------------------------
# error messages
# ----------------------------------------------------------------------------

W = np.logspace(-1, 1, 12)
M = np.ones(12)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(omega=[]), ValueError, "Parameter omega is empty"),
    (dict(omega=np.ones((3, 4))), ValueError, r"Parameter omega has shape \(3, 4\)"),
    (dict(omega="abc"), TypeError, "Parameter omega should be a sequence of real frequencies"),
    (dict(omega=W + 1j), TypeError, "Parameter omega should be a sequence of real frequencies"),
    (dict(omega=np.r_[W[:-1], np.inf]), ValueError, "Parameter omega should hold finite frequencies"),
    (dict(omega=np.r_[0.0, W[1:]]), ValueError,
     r"omega should hold frequencies > 0 here .* omega\[0\] = 0\.0"),
    (dict(omega=np.r_[-1.0, W[1:]]), ValueError, "omega should hold frequencies >= 0"),
    (dict(omega=W[::-1]), ValueError,
     r"omega should be strictly increasing, but omega\[1\] = .* <= omega\[0\]"),
    (dict(omega=np.r_[W[:3], W[2], W[4:]]), ValueError, "strictly increasing.*repeated"),
    (dict(magnitude=M[:-1]), ValueError,
     r"Parameter magnitude has length 11 but should have the same length as omega \(12\)"),
    (dict(magnitude=M + 1j), TypeError, r"Parameter magnitude .* pass np.abs"),
    (dict(magnitude=np.r_[M[:-1], np.nan]), ValueError,
     "Parameter magnitude contains NaN or infinite"),
    (dict(magnitude=np.r_[M[:-1], 0.0]), ValueError,
     r"magnitude should contain only positive values, but magnitude\[11\] = 0\.0"),
    (dict(magnitude=-M), ValueError, r"magnitude\[0\] = -1\.0"),
    (dict(magnitude=None), TypeError, "Parameter magnitude should be a sequence"),
    (dict(order=1.5), TypeError, r"Parameter order should be an integer \(the poles and zeros"),
    (dict(order=2.0), TypeError, "Parameter order should be an integer"),
    (dict(order=True), TypeError, "Parameter order should be an integer"),
    (dict(order="2"), TypeError, "Parameter order should be an integer"),
    (dict(order=-1), ValueError, "Parameter order is -1 but should be between 0 and 8"),
    (dict(order=9), ValueError, "order is 9 but should be between 0 and 8"),
    (dict(order=6), ValueError,
     "A fit of order 6 has 13 free parameters .* at least 14 data points, but there are 12"),
    (dict(order=3, weights=np.r_[np.zeros(5), np.ones(7)]), ValueError,
     "at least 8 points with a positive weight, but there are 7"),
    (dict(weights=np.ones(11)), ValueError,
     r"Parameter weights has length 11 but should have the same length as omega \(12\)"),
    (dict(weights=np.r_[np.ones(11), -1.0]), ValueError,
     r"Parameter weights should be >= 0, but weights\[11\] = -1\.0"),
    (dict(weights=np.r_[np.ones(11), np.inf]), ValueError,
     "Parameter weights contains NaN or infinite"),
    (dict(method="ls"), ValueError,
     "Parameter method is 'ls' but should be one of 'log-ls', 'log-chebyshev'"),
    (dict(method=None), TypeError, "Parameter method should be one of .*but got NoneType None"),
])
def test_error_messages(kwargs, exc, match):
    args = dict(omega=W, magnitude=M, order=2)
    args.update(kwargs)
    omega, magnitude, order = args.pop("omega"), args.pop("magnitude"), args.pop("order")
    with pytest.raises(exc, match=match):
        fit_dscale_info(omega, magnitude, order, **args)
    with pytest.raises(exc, match=match):
        fit_dscale(omega, magnitude, order, **args)


def test_numpy_integer_order_and_lists_are_accepted():
    fit = fit_dscale_info(list(W), list(M * 2.0), np.int64(1))
    assert fit.order == 1 and fit.system.nstates == 1
    assert fit.error_db_max < 1e-9


def test_internal_checks_catch_a_wrong_realisation(monkeypatch):
    """The guards that make a realisation bug loud rather than silently wrong."""
    import fourdof_edu.dscale as dk

    omega = np.logspace(-1, 1, 20)
    mag = zp_magnitude([-2.0], [-0.5], 1.0, omega)
    good_series = dk._series
    monkeypatch.setattr(dk, "_balanced", lambda *abcd: None)
    monkeypatch.setattr(dk, "_series", lambda sections: tuple(
        m * (1.01 if k == 3 else 1.0) for k, m in enumerate(good_series(sections))))
    with pytest.raises(RuntimeError, match="does not reproduce the fitted magnitude"):
        fit_dscale(omega, mag, 1)
    monkeypatch.setattr(dk, "_series", good_series)
    good_section = dk._section_ss
    # the mirror image of each section: same DC gain, unstable pole
    monkeypatch.setattr(dk, "_section_ss", lambda num, den: tuple(
        -m if k in (0, 2) else m for k, m in enumerate(good_section(num, den))))
    with pytest.raises(RuntimeError, match="not stable, minimum phase"):
        fit_dscale(omega, mag, 1)


def test_the_fit_has_one_home():
    # issue 16: dscale is the fit's only public home; dk uses it but does not
    # re-export it
    import fourdof_edu.dk as dk
    import fourdof_edu.dscale as dscale
    assert {"fit_dscale", "fit_dscale_info", "DScaleFitResult"} <= set(dscale.__all__)
    assert not {"fit_dscale", "fit_dscale_info", "DScaleFitResult"} & set(dk.__all__)
    assert not hasattr(dk, "fit_dscale") and not hasattr(dk, "DScaleFitResult")
