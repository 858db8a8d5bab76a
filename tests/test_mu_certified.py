"""Certified mu numbers (issue 12, sections 2, 3 and the fit_dscale item of 5).

* mussv on a long grid never fails where its points succeed alone, and the
  batch agrees with the points computed alone;
* every reported mu peak is refined between grid points (``mu_peak``, and
  dkiter's history), checked against a dense grid and against independent
  computations: ``hinfnorm`` (one full block: mu = sigma_max) and
  ``min_d sigma_max(D M D^-1)`` by scipy (two full complex blocks: mu equals
  its D-scale bound);
* a realisation of the generalized plant does not decide whether a DK design
  runs (the distillation column entered with duplicated modes);
* fit_dscale on absurd magnitude ranges gives a clear error, no LAPACK noise.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import control
import scipy.linalg
import scipy.optimize

from conftest import random_stable_ss

import fourdof_edu.dk as dkmod
import fourdof_edu.dscale as dscalemod
from fourdof_edu._validate import lower_lft
from fourdof_edu.dk import DKIteration, dkiter
from fourdof_edu.dscale import fit_dscale
from fourdof_edu.hinf import hinfsyn
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug, nd2sys
from fourdof_edu.mu import MuPeak, MuResult, mu_peak, mussv
from fourdof_edu.norms import hinfnorm

DIST_BLK = [[1, 1], [1, 1], [2, 2]]


def distillation_parts():
    """Skogestad and Postlethwaite 8.12.4: the column G (2 inputs, 2 outputs),
    the input uncertainty weight Wi and the performance weight Wp."""
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    G = daug(nd2sys([1], [75, 1]), nd2sys([1], [75, 1])) * control.ss([], [], [], G0)
    wi = nd2sys([1, 0.2], [0.5, 1])
    wp = nd2sys([10, 1], [10, 1e-5], 0.5)
    return G, daug(wi, wi), daug(wp, wp)


def distillation_minimal():
    G, Wi, Wp = distillation_parts()
    return sysic({"G": G, "Wi": Wi, "Wp": Wp},
                 inputvar="[ud{2}; w{2}; u{2}]", outputvar="[Wi; Wp; -G - w]",
                 input_to={"G": "[u + ud]", "Wi": "[u]", "Wp": "[G + w]"})


def _hcat(*systems):
    S = [control.ss(s) for s in systems]
    return control.StateSpace(scipy.linalg.block_diag(*[s.A for s in S]),
                              scipy.linalg.block_diag(*[s.B for s in S]),
                              np.hstack([s.C for s in S]), np.hstack([s.D for s in S]))


def _vcat(*systems):
    S = [control.ss(s) for s in systems]
    return control.StateSpace(scipy.linalg.block_diag(*[s.A for s in S]),
                              np.vstack([s.B for s in S]),
                              scipy.linalg.block_diag(*[s.C for s in S]),
                              np.vstack([s.D for s in S]))


def distillation_stacked():
    """The same generalized plant, built block by block as
    [[0, 0, Wi], [Wp G, Wp, Wp G], [-G, -I, -G]] without removing the
    duplicated modes (16 states instead of 6)."""
    G, Wi, Wp = distillation_parts()
    Z = control.ss([], [], [], np.zeros((2, 2)))
    Id = control.ss([], [], [], np.eye(2))
    return _vcat(_hcat(Z, Z, Wi), _hcat(Wp * G, Wp, Wp * G), _hcat(-G, -Id, -G))


def response(sys, w):
    return np.array([sys.C @ np.linalg.solve(1j * x * np.eye(sys.nstates) - sys.A, sys.B)
                     + sys.D for x in np.atleast_1d(w)])


def two_block_mu(M, r1):
    """mu of M for two full complex blocks, the first meeting r1 rows and
    columns... here: min over d of sigma_max(diag(d I, I) M diag(1/d I, I))
    (mu equals this bound for two full blocks), by a bounded scalar search
    on log d (the function is convex in log d)."""
    n, m = M.shape

    def f(t):
        dl = np.r_[np.full(r1[1], np.exp(t)), np.ones(n - r1[1])]
        dr = np.r_[np.full(r1[0], np.exp(-t)), np.ones(m - r1[0])]
        return np.linalg.norm(dl[:, None] * M * dr[None, :], 2)

    res = scipy.optimize.minimize_scalar(f, bounds=(-30, 30), method="bounded",
                                         options=dict(xatol=1e-12))
    return res.fun


# ---------------------------------------------------------------------------
# section 2: long grids


@pytest.fixture(scope="module")
def distillation_first_loop():
    """The closed loop of the first (plain H-infinity) DK design."""
    P = distillation_minimal()
    return lower_lft(P, hinfsyn(P, 2, 2).K, 2, 2)


def test_mussv_long_grid_runs_and_agrees_with_single_points(distillation_first_loop):
    # 301 log-spaced points in [1e-3, 1e3]: the warm start used to extrapolate
    # the drift of the D-scales' overall factor until exp overflowed
    CL = distillation_first_loop
    w = np.logspace(-3, 3, 301)
    res = mussv(CL, DIST_BLK, omega=w)
    assert np.all(np.isfinite(res.upper)) and np.all(res.lower <= res.upper * (1 + 1e-8))
    for k in range(0, w.size, 25):
        alone = mussv(CL, DIST_BLK, omega=w[k:k + 1])
        assert res.upper[k] == pytest.approx(alone.upper[0], rel=1e-6)
    # the scales are normalised: the last full block has d = 1 everywhere
    np.testing.assert_allclose(np.abs(res.dl[:, -1, -1]), 1.0, rtol=1e-12)


def test_mussv_survives_scales_that_go_to_zero_along_the_grid():
    # a block triangular M(jw) whose infimum is approached only as a D-scale
    # goes to 0, on a long grid: the bound is still right (sigma of the
    # diagonal blocks here, max(|a|, |b|)) and nothing overflows
    w = np.logspace(-3, 3, 600)
    a = 1.0 / (1j * w + 1.0)
    b = 2.0 / (1j * w + 3.0)
    c = 50.0 * np.exp(1j * w)
    stack = np.zeros((w.size, 2, 2), complex)
    stack[:, 0, 0], stack[:, 1, 1], stack[:, 0, 1] = a, b, c
    res = mussv(stack, [[1, 1], [1, 1]])
    exact = np.maximum(np.abs(a), np.abs(b))
    assert np.all(res.upper >= exact * (1 - 1e-9))
    np.testing.assert_allclose(res.upper, exact, rtol=1e-5)


@pytest.mark.parametrize("blk", [[[1, 0], [3, 0]], [[1, 1], [3, 0]], [[2, 0], [1, 1], [2, 0]]],
                         ids=str)
def test_mussv_rank_one_with_repeated_scalars_is_exact(blk):
    # for M = a b^H, mu is the sum over the blocks of |b_i^H a_i| (repeated
    # complex scalar) or |a_i| |b_i| (full block) (Young and Doyle); the
    # optimal Hermitian D of a repeated block is nearly singular, and its
    # rounding once made the upper bound fall below mu
    rng = np.random.default_rng([12, len(blk)])
    sizes = [abs(r) for r, c in blk]
    n = sum(sizes)
    for _ in range(6):
        a = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        b = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        exact, i = 0.0, 0
        for (r, c), k in zip(blk, sizes):
            ai, bi = a[i:i + k], b[i:i + k]
            exact += np.linalg.norm(ai) * np.linalg.norm(bi) if c else abs(np.vdot(bi, ai))
            i += k
        M = np.outer(a, b.conj())
        res = mussv(M, blk)
        assert res.upper >= exact * (1 - 1e-9)       # a bound, never below mu
        assert res.upper == pytest.approx(exact, rel=1e-6)
        assert res.lower == pytest.approx(exact, rel=1e-6)
        rec = np.linalg.norm(res.dl @ M @ np.linalg.inv(res.dr), 2)
        assert rec == pytest.approx(res.upper, rel=1e-7)


@pytest.mark.parametrize("n", [41, 61])
def test_dkiter_runs_on_a_nonminimal_realisation(n):
    # the textbook DK problem with duplicated modes (16 states for 6): a
    # realisation must not decide whether the design runs
    P = distillation_stacked()
    w = np.logspace(-3, 3, n)
    assert P.nstates == 16
    np.testing.assert_allclose(response(P, w[::10]), response(distillation_minimal(), w[::10]),
                               rtol=1e-9, atol=1e-12)
    res = dkiter(P, 2, 2, DIST_BLK, w, iterations=3, order=4)
    assert np.max(np.linalg.eigvals(res.CL.A).real) < 0
    assert np.isfinite(res.mu_peak) and res.mu_peak >= np.max(res.mu.upper)
    # the first design is as good as on the minimal realisation (S&P: 1.18)
    assert res.history[0].gamma == pytest.approx(1.18, abs=0.01)
    assert res.mu_peak <= res.history[0].mu_peak
    # mu is a property of the closed loop: an independent evaluation agrees
    again = mussv(res.CL, DIST_BLK, w)
    np.testing.assert_allclose(again.upper, res.mu.upper, rtol=1e-6)


def test_minimal_plant_removes_duplicated_modes_only():
    P = distillation_stacked()
    w = np.logspace(-3, 3, 61)
    Pm = dkmod._minimal_plant(P, w)
    assert Pm.nstates == 6                           # the sysic plant's order
    np.testing.assert_allclose(response(Pm, w[::7]), response(P, w[::7]), rtol=1e-8, atol=1e-10)
    P0 = distillation_minimal()
    assert dkmod._minimal_plant(P0, w) is P0         # minimal: left as it is


def test_dkiter_on_301_frequencies():
    P = distillation_minimal()
    res = dkiter(P, 2, 2, DIST_BLK, np.logspace(-3, 3, 301), iterations=3, order=4)
    # Skogestad and Postlethwaite report mu of about 1.02 after 3 iterations
    assert 0.97 <= res.mu_peak <= 1.05
    assert res.mu_peak < res.history[0].mu_peak - 0.1


# ---------------------------------------------------------------------------
# section 3: refined peaks


def test_mu_peak_one_full_block_is_the_hinf_norm():
    # one full block: mu = sigma_max, so the peak is the H-infinity norm;
    # the resonances lie between the points of a coarse grid
    rng = np.random.default_rng(12)
    # modes: damping 0.01 at 1 rad/s, 4e-4 at 7.3 rad/s, and a real one
    A = scipy.linalg.block_diag([[-0.01, 1.0], [-1.0, -0.01]],
                                [[-0.003, 7.3], [-7.3, -0.003]], [[-2.0]])
    sys = control.ss(A, rng.standard_normal((5, 2)), rng.standard_normal((2, 5)),
                     np.zeros((2, 2)))
    w = np.logspace(-1, 2, 15)
    pk = mu_peak(sys, [[2, 2]], w)
    norm = hinfnorm(sys)[0]
    assert pk.upper == pytest.approx(norm, rel=1e-6)
    assert pk.grid_upper < 0.5 * norm                 # the grid missed it
    assert pk.lower == pytest.approx(pk.upper, rel=1e-8)
    assert isinstance(pk, MuPeak) and "rad/s" in repr(pk)


@pytest.mark.parametrize("seed", range(2))
def test_mu_peak_two_full_blocks_against_dense_grid_and_scipy(seed):
    # two full complex blocks [1 x 1] and [1 x 2]: mu equals its D-scale
    # bound, computed independently by a scalar search over d
    # stable, lightly damped (rightmost pole at -0.05)
    sys = random_stable_ss([12, 3, seed], 4, 3, 2, d_scale=0.1, margin=0.05)
    blk = [[1, 1], [1, 2]]
    w = np.logspace(-2, 2, 25)
    pk = mu_peak(sys, blk, w)
    dense = np.logspace(-2, 2, 1501)
    dmax = np.max(mussv(sys, blk, dense).upper)
    assert pk.upper >= dmax * (1 - 1e-9)              # never below the dense grid
    assert pk.upper <= dmax * (1 + 1e-2)              # and no higher than its gaps allow
    assert pk.upper >= pk.grid_upper
    M = response(sys, pk.frequency)[0]
    assert pk.upper == pytest.approx(two_block_mu(M, (1, 1)), rel=1e-7)
    assert pk.lower <= pk.upper * (1 + 1e-8) and pk.lower >= 0.999 * pk.upper


def test_mu_peak_accepts_the_grid_result_and_checks_its_arguments():
    sys = control.tf([1], [1, 0.02, 1])
    w = np.logspace(-1, 1, 10)
    res = mussv(sys, [[1, 1]], w)
    a = mu_peak(sys, [[1, 1]], w, result=res)
    b = mu_peak(sys, [[1, 1]], w)
    assert a.upper == b.upper and a.frequency == b.frequency
    assert a.upper == pytest.approx(1 / (0.02 * np.sqrt(1 - 0.01 ** 2)), rel=1e-8)
    with pytest.raises(ValueError, match="strictly increasing"):
        mu_peak(sys, [[1, 1]], w[::-1])
    with pytest.raises(TypeError, match="Parameter sys"):
        mu_peak(response(control.ss(sys), w), [[1, 1]], w)
    with pytest.raises(ValueError, match="Parameter result"):
        mu_peak(sys, [[1, 1]], w, result=mussv(sys, [[1, 1]], w[:5]))


def resonant_dk_problem():
    """A DK problem whose mu peaks between two grid points: the performance
    channel z2 = R(s) w2 holds a resonance (damping 0.01 at 1 rad/s) that no
    controller can touch, so M = diag(M11(K), R) and mu = max(|M11|, |R|);
    the grid logspace(-2, 2, 40) has no point within 10 % of 1 rad/s."""
    # states: plant x, resonance (r1, r2); inputs [w1, w2, u]; outputs [z1, z2, y]
    A = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, -1.0, -0.02]])
    B = np.array([[1.0, 0, 1.0], [0, 0, 0], [0, 1.0, 0]])
    C = np.array([[0.2, 0, 0], [0, 1.0, 0], [1.0, 0, 0]])
    D = np.array([[0, 0, 0.5], [0, 0, 0], [0.1, 0, 0]])
    return control.ss(A, B, C, D), control.tf([1], [1, 0.02, 1])


def test_dkiter_reports_the_peak_between_grid_points():
    P, R = resonant_dk_problem()
    w = np.logspace(-2, 2, 40)
    assert np.min(np.abs(w - 1.0)) > 0.1
    seen = []
    res = dkiter(P, 1, 1, [[1, 1], [1, 1]], w, iterations=2, order=1,
                 callback=seen.append)
    peak_R = hinfnorm(R)[0]                           # 1 / (2 zeta sqrt(1 - zeta^2))
    assert seen == list(res.history) and all(isinstance(h, DKIteration) for h in seen)
    for h in res.history:
        assert h.peak.grid_upper < 0.2 * peak_R       # the grid sees a fifth of it
        assert h.mu_peak == pytest.approx(peak_R, rel=1e-6)
        assert h.mu_peak_frequency == pytest.approx(np.sqrt(1 - 2 * 0.01 ** 2), rel=1e-5)
    assert res.mu_peak == pytest.approx(peak_R, rel=1e-6)
    assert res.mu_peak_frequency == res.peak.frequency


def test_dkiter_best_iteration_and_peak_against_a_dense_grid():
    P = distillation_minimal()
    w = np.logspace(-3, 3, 41)
    res = dkiter(P, 2, 2, DIST_BLK, w, iterations=3, order=4)
    peaks = [h.mu_peak for h in res.history]
    assert res.best_iteration == int(np.argmin(peaks)) + 1
    assert res.mu_peak == min(peaks)
    dense = np.logspace(-3, 3, 601)
    assert res.mu_peak >= np.max(mussv(res.CL, DIST_BLK, dense).upper) * (1 - 1e-7)


# ---------------------------------------------------------------------------
# printing, silence, stopping rule


def test_results_print_briefly():
    P, _ = resonant_dk_problem()
    res = dkiter(P, 1, 1, [[1, 1], [1, 1]], np.logspace(-2, 2, 40), iterations=2, order=1)
    text = repr(res)
    assert len(text.splitlines()) <= 15 and f"{res.mu_peak:.6g}" in text
    assert "<table>" in res._repr_html_()
    assert len(repr(res.history[0]).splitlines()) == 1
    mu = res.mu
    assert len(repr(mu).splitlines()) <= 10 and "<table>" in mu._repr_html_()
    single = mussv(np.array([[1.0, 10.0], [0.1, 1.0]]), [[1, 1], [1, 1]])
    assert repr(single).count("\n") == 0 and "2 <= mu <= 2" in repr(single)


def test_shape_rule_of_mussv_results():
    M = np.array([[1.0, 2.0], [0.5, 1.0]])
    one = mussv(M, [[1, 1], [1, 1]])
    assert isinstance(one.upper, float) and isinstance(one.lower, float)
    assert one.dl.shape == (2, 2) and one.delta.shape == (2, 2)
    stack1 = mussv(M[None], [[1, 1], [1, 1]])
    assert stack1.upper.shape == (1,) and stack1.dl.shape == (1, 2, 2)
    sys = control.ss([[-1.0]], [[1.0, 0.0]], [[1.0], [0.0]], M)
    lti1 = mussv(sys, [[1, 1], [1, 1]], omega=[1.0])
    assert lti1.upper.shape == (1,) and lti1.lower.shape == (1,)


def test_dkiter_is_silent_and_imports_no_widgets(capsys):
    P, _ = resonant_dk_problem()
    dkiter(P, 1, 1, [[1, 1], [1, 1]], np.logspace(-2, 2, 40), iterations=1, order=1)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    for module in (dkmod, dscalemod):
        source = inspect.getsource(module)
        assert "ipywidgets" not in source and "IPython" not in source


def test_dkiter_target_none_goes_on_while_mu_improves():
    # a milder performance weight: mu < 1 is reached; the default stops there,
    # target=None goes on while the refined peak improves
    G, Wi, Wp = distillation_parts()
    Wp = Wp * 0.5
    P = sysic({"G": G, "Wi": Wi, "Wp": Wp},
              inputvar="[ud{2}; w{2}; u{2}]", outputvar="[Wi; Wp; -G - w]",
              input_to={"G": "[u + ud]", "Wi": "[u]", "Wp": "[G + w]"})
    w = np.logspace(-3, 3, 41)
    stop = dkiter(P, 2, 2, DIST_BLK, w, iterations=4, order=2)
    on = dkiter(P, 2, 2, DIST_BLK, w, iterations=4, order=2, target=None)
    assert stop.stop_reason == "mu below 1" and stop.mu_peak < 1
    # strictly: more designs and a lower refined peak (>= and <= would pass
    # if target=None changed nothing)
    assert len(on.history) > len(stop.history)
    assert on.mu_peak < stop.mu_peak
    assert on.stop_reason in ("no improvement", "iteration limit")
    with pytest.raises(ValueError, match="target"):
        dkiter(P, 2, 2, DIST_BLK, w, target=-1.0)
    with pytest.raises(TypeError, match="callback"):
        dkiter(P, 2, 2, DIST_BLK, w, callback=3)


# ---------------------------------------------------------------------------
# section 5: fit_dscale on magnitudes over 600 decades


def test_fit_dscale_huge_range_is_a_clear_error_without_lapack_noise(capfd):
    w = np.logspace(-2, 2, 20)
    with pytest.raises(ValueError, match=r"Parameter magnitude spans 600 decades.*at most 12"):
        fit_dscale(w, np.logspace(-300, 300, 20), 2)
    out = capfd.readouterr()
    assert "DLASCL" not in out.err and out.out == ""


def test_fit_dscale_wide_but_accepted_range_fits():
    # 10 decades (within the accepted 12) of a realisable shape: recovered
    w = np.logspace(-3, 3, 60)
    d = np.abs(((1j * w + 1e-2) / (1j * w + 1e2)) ** 2) * 1e-1
    span = np.log10(d.max() / d.min())
    assert 7 < span < 12
    sys = fit_dscale(w, d, 2)
    np.testing.assert_allclose(np.abs(response(sys, w)[:, 0, 0]), d, rtol=1e-4)


def test_mu_peak_walks_past_the_end_of_a_pole_bracket():
    # Two resonances close together (50.9 and 54.2 rad/s, damping 0.03 and
    # 0.014) on a 16-point grid: the best sample of the second pole's
    # bracket was its first one, on the slope of the first peak, and the
    # search stopped there (1.1884 reported, 1.1988 true). The seeded case
    # is the reliability benchmark's dkiter seed 695.
    import importlib.util
    import pathlib
    path = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "reliability.py"
    spec = importlib.util.spec_from_file_location("reliability_695", path)
    R = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(R)
    c = R.case_dkiter(695)
    res = dkiter(c["P"], c["nmeas"], c["ncon"], c["blk"], c["omega"],
                 iterations=c["iterations"], order=c["order"])
    poles = np.linalg.eigvals(res.CL.A)
    light = poles[(poles.imag > 0) & (-poles.real / np.abs(poles) < 0.1)]
    dense = np.unique(np.concatenate([np.linspace(p.imag - 3, p.imag + 3, 301) for p in light]))
    truth = float(np.max(mussv(res.CL, c["blk"], dense).upper))
    assert res.mu_peak >= truth * (1 - 1e-5), (res.mu_peak, truth)
