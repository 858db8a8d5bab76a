"""Real-parameter robust stability without grid artefacts (issue 12, section 4).

Real mu jumps in frequency, so a grid misses omega = 0 and the frequencies
where the uncertainty loop is real. Every margin here is checked against
something that does not use the frequency method: Routh's criterion on a
characteristic polynomial solved by hand, the poles of the physically
perturbed pendulum loop, a brute-force grid over the parameter box, and the
mixed-mu bounds of mussv.
"""
import warnings

import control
import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu.fourdof import is_stabilising
from fourdof_edu.mu import mussv
from fourdof_edu import robustness
from fourdof_edu.robustness import (RealMarginMismatch, direct_search_mu,
                                    pole_sweep_margin, real_mu,
                                    real_stability_margin)

s = control.tf("s")


def gain_loop(k):
    """M = -T for L = k / (s + 1)^3 and the real gain error u -> (1 + delta) u."""
    L = k / (s + 1) ** 3
    return control.ss(-L / (1 + L))


def routh_stable(k, delta):
    # (s + 1)^3 + k (1 + delta) = s^3 + 3 s^2 + 3 s + 1 + k (1 + delta), by hand
    a0 = 1 + k * (1 + delta)
    return a0 > 0 and 3 * 3 > a0


# -- textbook cases ----------------------------------------------------------

def test_margin_at_zero_frequency_matches_routh():
    # k = 2: stable for -1.5 < delta < 3, the nearer end is at omega = 0
    m = real_stability_margin(gain_loop(2), [[-1, 0]], np.logspace(-2, 1, 40))
    assert m.margin == pytest.approx(1.5, rel=1e-9)
    assert m.mu == pytest.approx(2 / 3, rel=1e-9) and m.frequency == 0.0
    assert m.delta[0] == pytest.approx(-1.5, rel=1e-9)
    assert routh_stable(2, -1.5 * (1 - 1e-6)) and not routh_stable(2, -1.5 * (1 + 1e-6))
    assert m.sweep_margin == pytest.approx(1.5, rel=1e-6) and m.certified


def test_jump_at_a_phase_crossover_between_grid_points():
    # k = 6: stable for -7/6 < delta < 1/3; the limit is the Nyquist crossing
    # L(j sqrt 3) = -6/8, where M = -T = 3 is real, and sqrt 3 is not on the grid
    w = np.logspace(-2, 1, 30)
    assert np.min(np.abs(w - np.sqrt(3))) > 0.05
    m = real_stability_margin(gain_loop(6), [[-1, 0]], w)
    assert m.frequency == pytest.approx(np.sqrt(3), rel=1e-9)
    assert m.mu == pytest.approx(3.0, rel=1e-9) and m.margin == pytest.approx(1 / 3, rel=1e-9)
    assert routh_stable(6, (1 / 3) * (1 - 1e-6)) and not routh_stable(6, (1 / 3) * (1 + 1e-6))
    assert m.sweep_margin == pytest.approx(1 / 3, rel=1e-6)
    # the grid alone sees only the neighbourhood of omega = 0: |T(0)| = 6/7
    assert m.grid_mu < 0.9
    assert np.max(mussv(gain_loop(6), [[-1, 0]], w).upper) < 0.9


def test_the_closed_loop_poles_confirm_the_crossing_independently():
    k = 6
    for delta, stable in ((1 / 3 - 1e-6, True), (1 / 3 + 1e-6, False),
                          (-7 / 6 + 1e-6, True), (-7 / 6 - 1e-6, False)):
        poles = np.roots([1, 3, 3, 1 + k * (1 + delta)])
        assert (np.max(poles.real) < 0) == stable


def test_a_lightly_damped_loop_whose_crossing_falls_between_grid_points():
    # a resonance at 3.3 rad/s with 2 % damping behind a lag: M11 is real only
    # at isolated frequencies inside one grid cell
    w0, z = 3.3, 0.02
    M = control.ss(-2.0 * w0 ** 2 / (s ** 2 + 2 * z * w0 * s + w0 ** 2) * 1 / (0.2 * s + 1))
    grid = np.logspace(-2, 2, 25)
    m = real_stability_margin(M, [[-1, 0]], grid)
    # independent: scan the closed-loop poles of 1 - delta M(s) on a fine delta grid
    A, B, C, D = (np.asarray(x) for x in (M.A, M.B, M.C, M.D))
    ds = np.linspace(-1.5 * m.margin, 1.5 * m.margin, 30001)
    stable = np.array([np.max(np.linalg.eigvals(A + d * B @ C).real) < 0 for d in ds])
    first = np.min(np.abs(ds[~stable]))
    assert first == pytest.approx(m.margin, rel=2e-4)
    assert m.grid_mu < 0.5 * m.mu           # the grid misses most of it
    assert np.min(np.abs(grid - m.frequency) / m.frequency) > 0.05


# -- two real parameters -----------------------------------------------------

def test_two_scalars_per_frequency_lies_between_the_mussv_bounds():
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(40):
        M = rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2)) * rng.choice([0, 1])
        exact, d = robustness._two_scalars(M)
        res = mussv(M, [[-1, 0], [-1, 0]])
        assert exact <= res.upper * (1 + 1e-6)
        assert exact >= res.lower * (1 - 1e-6)
        if exact > 0:
            assert abs(np.linalg.det(np.eye(2) - M @ np.diag(d))) < 1e-8
            assert np.max(np.abs(d)) == pytest.approx(1 / exact)
            checked += 1
    assert checked >= 20


def two_parameter_loop():
    # a 2x2 loop with two real gain errors: G = [[1/(s+1), 2/(s+2)], [0.5/(s+3), 1/(s+1)]]
    # under unit negative feedback with the gains (1 + d_i) on the inputs
    G = control.ss(control.tf([[[1], [2]], [[0.5], [1]]],
                              [[[1, 1], [1, 2]], [[1, 3], [1, 1]]]))
    K = 3.0 * np.eye(2)
    L = G * K
    T = control.feedback(L, np.eye(2))          # input-side T for K scalar: K G (I + K G)^-1
    return control.ss(-T)


def test_two_parameter_margin_against_a_brute_force_grid_of_the_box():
    M = two_parameter_loop()
    m = real_stability_margin(M, [[-1, 0], [-1, 0]], np.logspace(-2, 2, 40))
    assert m.method == "two-scalars" and m.certified
    A, B, C, D = (np.asarray(x) for x in (M.A, M.B, M.C, M.D))

    def unstable(d1, d2):
        Dl = np.diag([d1, d2])
        Acl = A + B @ Dl @ np.linalg.solve(np.eye(2) - D @ Dl, C)
        return np.max(np.linalg.eigvals(Acl).real) > 0

    g = np.linspace(-1, 1, 81)
    inner = 0.999 * m.margin
    assert not any(unstable(inner * a, inner * b) for a in g for b in g)
    # the destabilising point lies on the boundary: a dense walk along the
    # boundary of the slightly larger box finds instability
    outer = 1.01 * m.margin
    edge = np.linspace(-1, 1, 2001)
    walk = [(1, e) for e in edge] + [(-1, e) for e in edge] + [(e, 1) for e in edge] + [(e, -1) for e in edge]
    assert any(unstable(outer * a, outer * b) for a, b in walk)


def test_a_missed_crossing_is_an_error_not_a_footnote(monkeypatch):
    # make the frequency method blind to the crossings: the pole sweep must catch it
    monkeypatch.setattr(robustness, "_siso_crossings", lambda *a, **k: np.array([0.0]))
    with pytest.raises(RealMarginMismatch, match="disagree"):
        real_stability_margin(gain_loop(6), [[-1, 0]], np.logspace(-2, 1, 30))
    with pytest.warns(RuntimeWarning, match="disagree"):
        m = real_stability_margin(gain_loop(6), [[-1, 0]], np.logspace(-2, 1, 30), check="flag")
    assert not m.certified and m.sweep_margin == pytest.approx(1 / 3, rel=1e-6)


def test_pole_sweep_ignores_rounding_jitter_of_ill_conditioned_poles():
    # a nearly defective pair (1e-6 apart, kappa ~ 1e8) that the uncertainty hardly
    # moves, next to a well-conditioned loop with margin 1/3 (the k = 6 loop)
    M = gain_loop(6)
    A = np.block([[M.A, np.zeros((3, 2))], [np.zeros((2, 3)), np.array([[-1e-5, 1.0], [0, -1e-5 - 1e-9]])]])
    B = np.vstack([M.B, [[1e-9], [1e-9]]])
    C = np.hstack([M.C, [[1e-9, 1e-9]]])
    t, d = pole_sweep_margin(A, B, C, M.D, [1], 1.0)
    assert t == pytest.approx(1 / 3, rel=1e-6)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"Parameter M11 is 1-by-1: it has 1 rows but blk needs 2"):
        real_stability_margin(gain_loop(2), [[-1, 0], [-1, 0]])
    with pytest.raises(ValueError, match="Parameter check"):
        real_stability_margin(gain_loop(2), [[-1, 0]], check="ignore")
    with pytest.raises(ValueError, match="Parameter M11 has unstable poles at 1"):
        real_stability_margin(control.ss(1.0, 1.0, 1.0, 0.0), [[-1, 0]])
    with pytest.raises(ValueError, match="Parameter omega"):
        real_stability_margin(gain_loop(2), [[-1, 0]], [-1.0, 1.0])


# -- the designs -------------------------------------------------------------

@pytest.fixture(scope="module")
def pendulum_input():
    d = designs.build("pendulum-input")
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for method in ("hinf", "dk"):
            res = d.synthesize(method)
            out[method] = (res, real_mu(d, res))
    return d, out


@pytest.mark.parametrize("method", ["hinf", "dk"])
def test_pendulum_input_margin_is_the_physical_gain_limit(pendulum_input, method):
    # the design's uncertainty is u -> (1 + 0.1 delta) u: close the loop of the
    # 4DOF controller around the pendulum with that real input gain
    d, out = pendulum_input
    res, r = out[method]
    m = r.stability
    assert m.certified and m.method == "crossings"
    assert r.stability_real == m.mu
    # issue 12: the grid said |M11(0)| = 0.1, the poles say far more
    assert m.grid_mu == pytest.approx(0.1, rel=1e-3)
    assert m.mu > 0.15
    delta = m.delta[0]
    assert abs(delta) == pytest.approx(m.margin, rel=1e-9)
    G0 = d.nominal
    assert is_stabilising((1 + 0.1 * delta * (1 - 1e-3)) * G0, res.K)
    assert not is_stabilising((1 + 0.1 * delta * (1 + 1e-3)) * G0, res.K)
    # the other direction holds much longer
    assert is_stabilising((1 - 0.1 * delta) * G0, res.K)
    # complex mu at the same frequency is never below the real one
    assert r.stability_real <= r.stability_complex * (1 + 1e-9)


def test_pendulum_input_robust_performance_at_zero_frequency(pendulum_input):
    # omega = 0 is now evaluated: mussv's bounds there against the brute-force search
    d, out = pendulum_input
    res, r = out["hinf"]
    M0 = np.real(res.CL(0))
    beta = direct_search_mu(M0, r.blk_real, points=401)
    res0 = mussv(M0, r.blk_real)
    assert res0.lower * (1 - 2e-3) <= beta <= res0.upper * (1 + 1e-6)
    assert r.peak_real >= res0.upper * (1 - 1e-12)


def test_limit_at_infinite_frequency_with_a_direct_feedthrough():
    # M = 0.8 - 0.5/(s+1): real only at omega = 0 (M = 0.3) and at infinity (M = 0.8).
    # 1 - delta M = 0 gives the pole s = -1 - 0.5 delta / (1 - 0.8 delta), by hand:
    # it leaves through -infinity at delta = 1.25 and comes back from +infinity
    M = control.ss(0.8 - 0.5 / (s + 1))
    m = real_stability_margin(M, [[-1, 0]], np.logspace(-2, 2, 30))
    assert m.frequency == np.inf and m.mu == pytest.approx(0.8) and m.margin == pytest.approx(1.25)
    assert m.sweep_margin == pytest.approx(1.25, rel=1e-6) and m.certified
    pole = lambda d: -1 - 0.5 * d / (1 - 0.8 * d)
    assert pole(1.25 - 1e-6) < 0 < pole(1.25 + 1e-6)
    assert all(pole(d) < 0 for d in np.linspace(-1.25, 1.2, 50))
    # a static loop has no poles: it fails only by losing well-posedness
    m0 = real_stability_margin(control.ss([], [], [], [[0.8]]), [[-1, 0]], [1.0])
    assert m0.margin == pytest.approx(1.25) and m0.sweep_margin == pytest.approx(1.25, rel=1e-6)


def test_repeated_and_three_real_scalars_on_decoupled_loops():
    # decoupled loops: the margin is the smallest of the single loops' margins,
    # here the k = 6 loop's 1/3 at its phase crossover sqrt 3 (Routh, above)
    from fourdof_edu.lti import daug
    w = np.logspace(-2, 1, 30)
    rep = real_stability_margin(daug(gain_loop(6), gain_loop(2)), [[-2, 0]], w)
    assert rep.method == "crossings" and rep.certified
    assert rep.margin == pytest.approx(1 / 3, rel=1e-9) and rep.frequency == pytest.approx(np.sqrt(3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # mussv's power iteration (see report)
        three = real_stability_margin(daug(gain_loop(6), gain_loop(2), gain_loop(4)),
                                      [[-1, 0], [-1, 0], [-1, 0]], w)
    assert three.method == "mussv" and three.certified
    assert three.margin == pytest.approx(1 / 3, rel=2e-3)
    assert three.sweep_margin == pytest.approx(1 / 3, rel=1e-6)


def test_a_slow_pole_crossing_at_zero_is_found_exactly():
    # A pole at -1e-5 beside a fast, large part (||A_cl|| ~ 1e6): the pole
    # crosses s = 0 so slowly that an eigenvalue test cannot see it inside
    # its rounding slack for a while. The crossing is where
    # det(1 - M(0) delta) = 0, i.e. delta = 1 / M(0) (found by the lead on
    # article-incomplete, 0.26 % late before).
    from fourdof_edu.robustness import pole_sweep_margin
    A = np.diag([-1e-5, -1e6])
    B = np.array([[1.0], [1e3]])
    C = np.array([[0.5e-5, 1e3]])
    D = np.zeros((1, 1))
    M0 = (D + C @ np.linalg.solve(-A, B))[0, 0]          # 0.5 + 1 = 1.5
    margin, delta = pole_sweep_margin(A, B, C, D, [1], 2.0)
    assert np.isclose(margin, 1 / M0, rtol=1e-9)
    closed = A + B @ (delta[None] * C)
    assert abs(np.linalg.eigvals(closed).real.max()) < 1e-12
