"""hinfsyn and hinfnorm give certified answers (issue 12 sections 1 and 5,
issue 15 sections 4 and 6).

What each group proves, and against what:

* Riccati solutions that are zero in exact arithmetic are accepted. When
  there are as many penalised outputs as controls (D12 square) the control
  Riccati solution is X = 0 for a stable A - B2 D12^-1 C1; when there are
  as many exogenous inputs as measurements (D21 square, e.g. w is only
  measurement noise) the filter solution is Y = 0. Rounding gives them
  eigenvalues of +-1e-16, which a test relative to ||X|| alone rejected.
  Checked on seeded plants of both kinds against SLICOT sb10ad (in a child
  process with a time limit: it can hang) and against an independent
  bisection with scipy's Riccati solver (QZ on the extended pencil).
* The lower bound ``gamma_lower`` is never contradicted: no verified
  controller (ours at other levels, SLICOT's at a fixed gamma) does
  better than it.
* Textbook mixed-sensitivity problems: Skogestad and Postlethwaite,
  Example 2.11 (optimal gamma 1.3659, the value python-control's own
  mixsyn test checks), and S/KS and S/KS/T problems built with
  ``control.augw``, against SLICOT and the scipy bisection.
* ``gamma`` is the achieved closed-loop norm: never below SLICOT's ab13dd
  norm of a closed loop built by python-control, nor below a dense
  frequency grid; the design level and the back-off are reported.
* Review findings: a fragile controller (a pole at +2.6e9, its loop moved
  0.3 % by one ulp of K) is rejected and gamma bounds F_l(P, K) evaluated
  from the frequency responses; a tiny tol keeps the gap at ~1e-5 with
  bounded trials; a MIMO TransferFunction P is realised minimally; a
  feasible gmin is worded as such.
* The tolerance floor, the message naming Y, bad inputs (complex arrays,
  systems without enough channels), the short printing, the unpacking and
  the stack level of ImaginaryAxisPoleWarning.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
import control

import fourdof_edu as fd
from fourdof_edu.hinf import hinfsyn, h2syn
from fourdof_edu.norms import ImaginaryAxisPoleWarning, hinfnorm, hinfnorm_info, h2norm

from conftest import random_generalized_plant
from test_hinf import SlicotRunner

TOL = 1e-3                 # hinfsyn's default relative bracket


# ---------------------------------------------------------------------------
# Plants
# ---------------------------------------------------------------------------

def square_plant(seed, square):
    """A seeded plant whose D12 (square='D12') or D21 (square='D21') is
    square, so that X = 0 (or Y = 0) solves its Riccati equation when
    A - B2 D12^-1 C1 (or A - B1 D21^-1 C2) is stable; 1 to 6 states, A
    mildly unstable or stable."""
    rng = np.random.default_rng(1000 + seed + (0 if square == "D12" else 500))
    n = int(rng.integers(1, 7))
    m2, p2 = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    # only one of the two square: with both, z can be cancelled exactly
    # (full information and full control) and the optimum is gamma = 0
    if square == "D12":
        p1, m1 = m2, p2 + int(rng.integers(1, 3))
    else:
        m1, p1 = p2, m2 + int(rng.integers(1, 3))
    P = random_generalized_plant(rng, n, m1, m2, p1, p2, rightmost=(-1, 0.5),
                                 d12_offset=2, d21_offset=2,
                                 d11_scale=0.3 * (seed % 3 == 1))
    return P, p2, m2


def mixed_sensitivity(name):
    """S/KS (and S/KS/T) problems built by control.augw: w is the reference,
    z = [W1 S w; W2 K S w (; W3 T w)], y = e = w - G u. Since w enters the
    measurement directly and only there, D21 = 1 and Y = 0 for a stable G."""
    s = control.tf([1, 0], 1)
    problems = {
        # Skogestad and Postlethwaite, Multivariable Feedback Control,
        # Example 2.11 (as in python-control's test of mixsyn)
        "SP2.11": (200 / (10 * s + 1) / (0.05 * s + 1) ** 2,
                   (s / 1.5 + 10) / (s + 10 * 1e-4), control.tf(1, 1), None),
        "double_lag": (1 / (s + 1) ** 2, (s / 2 + 1) / (s + 1e-2),
                       control.tf(0.1, 1), None),
        "nonminimum_phase": ((1 - s) / ((s + 1) * (s + 2)),
                             (s / 2 + 0.5) / (s + 5e-3), control.tf(0.2, 1), None),
        "resonance": (5 / (s ** 2 + 0.4 * s + 4), (s / 1.5 + 1) / (s + 1e-3),
                      control.tf(0.3, 1), None),
        "S_KS_T_lag": (1 / (s + 1) ** 2, (s / 2 + 1) / (s + 1e-2),
                       control.tf(0.05, 1), (s + 1) / (0.05 * s + 2)),
        "S_KS_T_fast": (10 / ((s + 0.5) * (s / 20 + 1)), (s / 1.8 + 3) / (s + 3e-3),
                        control.tf(0.1, 1), (s / 10 + 1) / (s / 1000 + 1)),
    }
    G, W1, W2, W3 = problems[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)   # augw uses connect()
        P = control.augw(G, W1, W2, W3) if W3 is not None else control.augw(G, W1, W2)
    return control.ss(P.A, P.B, P.C, P.D)


MIXED = ["SP2.11", "double_lag", "nonminimum_phase", "resonance",
         "S_KS_T_lag", "S_KS_T_fast"]


# ---------------------------------------------------------------------------
# Independent references (none of them uses fourdof_edu.hinf)
# ---------------------------------------------------------------------------

def blocks(P, nmeas, ncon):
    A, B, C, D = (np.asarray(M, float) for M in (P.A, P.B, P.C, P.D))
    p1, m1 = C.shape[0] - nmeas, B.shape[1] - ncon
    return (A, B[:, :m1], B[:, m1:], C[:p1], C[p1:], D[:p1, :m1], D[:p1, m1:],
            D[p1:, :m1], D[p1:, m1:])


def _care(A, B, C1, D1, gamma, m1):
    """Stabilizing solution of the general H-infinity Riccati equation
    A'X + XA + C1'C1 - (XB + C1'D1) R^-1 (B'X + D1'C1) = 0,
    R = D1'D1 - diag(gamma^2 I, 0), by scipy (QZ of the extended pencil),
    checked here: scipy does not check its own answer."""
    n = A.shape[0]
    R = D1.T @ D1
    R[:m1, :m1] -= gamma ** 2 * np.eye(m1)
    S = C1.T @ D1
    try:
        X = scipy.linalg.solve_continuous_are(A, B, C1.T @ C1, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    X = (X + X.T) / 2
    K = np.linalg.solve(R, B.T @ X + S.T)
    res = A.T @ X + X @ A + C1.T @ C1 - (X @ B + S) @ K
    # the residual against the size of the terms (C1'C1 does not vanish
    # when X does), and the closed-loop matrix must be stable
    size = (np.linalg.norm(C1) ** 2 + 2 * np.linalg.norm(A) * np.linalg.norm(X)
            + np.linalg.norm(X @ B + S) * np.linalg.norm(K))
    if np.linalg.norm(res) > 1e-8 * size:
        return None
    if np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
        return None
    # X >= 0 up to rounding on the scale the data give X (about
    # ||C1||^2 / ||A|| for a small X), not only relative to ||X||
    scale = max(np.linalg.norm(X), np.linalg.norm(C1) ** 2 / max(np.linalg.norm(A), 1e-300))
    if np.linalg.eigvalsh(X).min() < -1e-8 * scale:
        return None
    return X


def parrott_d11(P, nmeas, ncon):
    """No controller beats the part of D11 that u and y cannot reach."""
    A, B1, B2, C1, C2, D11, D12, D21, D22 = blocks(P, nmeas, ncon)
    U, s, _ = np.linalg.svd(D12)
    _, s2, Vh = np.linalg.svd(D21)
    top = U[:, D12.shape[1]:].T @ D11
    left = D11 @ Vh[D21.shape[0]:].T
    return max(np.linalg.norm(top, 2) if top.size else 0.0,
               np.linalg.norm(left, 2) if left.size else 0.0)


def scipy_feasible(P, nmeas, ncon, gamma):
    """The Riccati theorem (Zhou, Doyle and Glover 17.1) with scipy's solver."""
    A, B1, B2, C1, C2, D11, D12, D21, D22 = blocks(P, nmeas, ncon)
    if gamma <= parrott_d11(P, nmeas, ncon):
        return False
    X = _care(A, np.hstack([B1, B2]), C1, np.hstack([D11, D12]), gamma, B1.shape[1])
    if X is None:
        return False
    Y = _care(A.T, np.vstack([C1, C2]).T, B1.T, np.vstack([D11, D21]).T, gamma,
              C1.shape[0])
    if Y is None:
        return False
    return bool(np.max(np.abs(np.linalg.eigvals(X @ Y))) < gamma ** 2)


def scipy_optimum(P, nmeas, ncon, hi, rtol=1e-7):
    """Optimal gamma by bisection on scipy_feasible, from a feasible hi."""
    grow = 0
    while not scipy_feasible(P, nmeas, ncon, hi):
        hi *= 2
        grow += 1
        assert grow < 30, "scipy finds no feasible gamma"
    lo = max(parrott_d11(P, nmeas, ncon), hi * 1e-6)
    # hi is usually a near-optimal gamma: a level 1 % below it that scipy
    # shows infeasible starts the bisection there (some 10 fewer steps to
    # the same rtol); otherwise it starts from the wide bracket
    probe = hi / 1.01
    if probe > lo and not scipy_feasible(P, nmeas, ncon, probe):
        lo = probe
    while hi > lo * (1 + rtol):
        g = np.sqrt(lo * hi)
        if scipy_feasible(P, nmeas, ncon, g):
            hi = g
        else:
            lo = g
    return hi


def python_control_loop(P, K, nmeas, ncon):
    """The closed loop by python-control's LFT, not ours."""
    Kss = control.ss(K.A, K.B, K.C, K.D)
    return control.ss(P.A, P.B, P.C, P.D).lft(Kss, nu=ncon, ny=nmeas)


def ab13dd(sys, peak=False):
    """SLICOT's H-infinity norm of a stable system (and its frequency).

    tol=1e-10 as in control.linfnorm: with tol=1e-12 (or 0) ab13dd returns
    sigma(D) for some plain two-state systems, 2 % below the norm."""
    slycot = pytest.importorskip("slycot")      # the oracle, imported lazily
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    out = slycot.ab13dd("C", "I", "N", "D", n, B.shape[1], C.shape[0],
                        A, np.eye(n), B, C, D, tol=1e-10)
    return (float(out[0]), float(out[1])) if peak else float(out[0])


def exact_sigma_max(sys, w):
    """sigma_max(G(jw)) of the realization as stored, to about eps: the
    linear solve is refined with residuals in long double. (Double
    precision alone is off by 1e-8 on near-optimal closed loops, whose
    A has condition 1e10; so is SLICOT's ab13dd.)"""
    A, B, C, D = (np.asarray(M, float) for M in (sys.A, sys.B, sys.C, sys.D))
    if not np.isfinite(w):
        return float(np.linalg.norm(D, 2))
    M = 1j * w * np.eye(A.shape[0]) - A
    X = scipy.linalg.solve(M, B + 0j)
    for _ in range(4):
        R = B.astype(np.clongdouble) - M.astype(np.clongdouble) @ X.astype(np.clongdouble)
        X = X + scipy.linalg.solve(M, R.astype(complex))
    G = C.astype(np.longdouble) @ X.astype(np.clongdouble) + D
    return float(np.linalg.svd(G.astype(complex), compute_uv=False)[0])


def grid_peak(sys, omega):
    """max over a frequency grid of sigma_max(G(jw)), a lower bound on the
    norm, by python-control's frequency response."""
    resp = sys(1j * omega)
    G = np.asarray(resp).reshape(sys.noutputs, sys.ninputs, omega.size)
    return max(np.linalg.norm(G[:, :, k], 2) for k in range(omega.size))


def check_controller(P, res, nmeas, ncon):
    """The controller stabilises, and res.gamma is what it achieves."""
    CL = python_control_loop(P, res.K, nmeas, ncon)
    assert np.max(CL.poles().real) < 0
    norm, peak = ab13dd(CL, peak=True)
    # gamma is the verified norm: not below the exact value of the loop at
    # SLICOT's peak frequency, and as large as SLICOT's norm to the
    # accuracy of evaluating an ill-conditioned loop in double precision
    assert exact_sigma_max(CL, peak) <= res.gamma * (1 + 1e-12), (peak, res.gamma)
    assert abs(res.gamma / norm - 1) <= 1e-5, (norm, res.gamma)
    assert res.gamma <= res.gamma_design * (1 + TOL)
    return norm


# ---------------------------------------------------------------------------
# SLICOT sb10ad in a child process (it can hang), with a CPU-time limit per call
# ---------------------------------------------------------------------------

def sb10ad(jobs):
    """SLICOT on [(P, nmeas, ncon, gamma or 0)]: the controller at gamma
    (job 4), or the optimum's for 0; one child process for all, a call over
    the CPU-time limit recorded as hung (test_hinf.SlicotRunner)."""
    return SlicotRunner(jobs, "sb10ad").all()


def slicot_controller(out):
    return control.ss(*[np.array(M, float).reshape(np.shape(M)) if np.size(M) else
                        np.zeros((0, 0)) for M in out["K"]])


# ---------------------------------------------------------------------------
# Zero Riccati solutions, lower bounds, SLICOT and scipy
# ---------------------------------------------------------------------------

SQUARE_CASES = [(seed, kind) for kind in ("D12", "D21") for seed in range(8)]


@pytest.fixture(scope="module")
def square_slicot():
    """SLICOT on every square case: its optimum; its controller at 1.05
    times our gamma (job 4), for the lower-bound check; and, where its
    optimum is below our lower bound, its controller between the two,
    which must then fail."""
    plants = [square_plant(seed, kind) for seed, kind in SQUARE_CASES]
    ours = [hinfsyn(P, nmeas, ncon) for P, nmeas, ncon in plants]
    jobs = [(P, nmeas, ncon, 0.0) for P, nmeas, ncon in plants]
    jobs += [(P, nmeas, ncon, 1.05 * r.gamma) for (P, nmeas, ncon), r in zip(plants, ours)]
    out = sb10ad(jobs)
    n = len(plants)
    optimum, suboptimal = out[:n], out[n:]
    # where SLICOT's optimum is below our lower bound, ask it for a
    # controller between the two: if it delivered one, our bound were false
    lower = [i for i in range(n) if optimum[i]["ok"]
             and optimum[i]["gamma"] < ours[i].gamma_lower]
    own = dict(zip(lower, sb10ad([
        (*plants[i], np.sqrt(optimum[i]["gamma"] * ours[i].gamma_lower))
        for i in lower]))) if lower else {}
    return plants, ours, optimum, suboptimal, own


def slicot_refutes_itself(P, nmeas, ncon, out):
    """SLICOT's controller at a level (job 4) does not deliver it: it
    failed, or its closed loop is unstable or above the level."""
    if not out["ok"]:
        return True
    CL = python_control_loop(P, slicot_controller(out), nmeas, ncon)
    return bool(np.max(CL.poles().real) >= 0 or ab13dd(CL) > out["gamma"])


_SLICOT_VERDICTS = {}


@pytest.mark.parametrize("case", range(len(SQUARE_CASES)))
def test_zero_riccati_solution_gives_the_optimum(case, square_slicot):
    plants, ours, optimum, _, own = square_slicot
    (P, nmeas, ncon), res = plants[case], ours[case]
    seed, kind = SQUARE_CASES[case]
    check_controller(P, res, nmeas, ncon)
    ref = scipy_optimum(P, nmeas, ncon, hi=res.gamma)
    # the achieved norm is at least the optimum and within tol plus the
    # back-off of it; the lower bound is below it
    assert ref * (1 - 1e-6) <= res.gamma <= ref * (1 + TOL) * (1 + res.backoff) * (1 + 1e-6)
    assert res.gamma_lower <= ref * (1 + 1e-6)
    sl = optimum[case]
    if not sl["ok"]:
        _SLICOT_VERDICTS[case] = "failed"
    elif case in own:
        # SLICOT reports an optimum below our lower bound: refuted twice, by
        # the scipy Riccati test and by SLICOT's own controller above it
        assert not scipy_feasible(P, nmeas, ncon, sl["gamma"] * (1 + TOL))
        assert slicot_refutes_itself(P, nmeas, ncon, own[case])
        _SLICOT_VERDICTS[case] = "refuted"
    else:
        # SLICOT's optimum agrees with the scipy bisection and with us
        assert abs(sl["gamma"] / ref - 1) <= 1e-4, (sl["gamma"], ref)
        assert abs(res.gamma / sl["gamma"] - 1) <= TOL * (1 + res.backoff) + 1e-4
        _SLICOT_VERDICTS[case] = "agrees"
    # the zero solution itself, where it is zero in exact arithmetic
    A, B1, B2, C1, C2, D11, D12, D21, D22 = blocks(P, nmeas, ncon)
    if kind == "D12" and not np.any(D11):
        Az = A - B2 @ np.linalg.solve(D12, C1)
        if np.max(np.linalg.eigvals(Az).real) < 0:
            assert np.linalg.norm(res.X) <= 1e-10 * (1 + np.linalg.norm(res.Y))
    if kind == "D21" and not np.any(D11):
        Az = A - np.linalg.solve(D21.T, B1.T).T @ C2
        if np.max(np.linalg.eigvals(Az).real) < 0:
            assert np.linalg.norm(res.Y) <= 1e-10 * (1 + np.linalg.norm(res.X))


def test_slicot_summary(square_slicot, capsys):
    """SLICOT agrees on most square cases (the others are refuted above)."""
    verdicts = list(_SLICOT_VERDICTS.values())
    with capsys.disabled():
        print(f"\nsquare D12/D21 cases vs sb10ad: {verdicts.count('agrees')} agree, "
              f"{verdicts.count('refuted')} SLICOT refuted, {verdicts.count('failed')} failed")
    if len(verdicts) == len(SQUARE_CASES):
        assert verdicts.count("agrees") >= len(SQUARE_CASES) // 2


@pytest.mark.parametrize("case", range(len(SQUARE_CASES)))
def test_no_verified_controller_beats_the_lower_bound(case, square_slicot):
    """gamma_lower claims infeasibility: SLICOT's controller at 1.05 gamma
    (verified here) and ours designed at other levels must not beat it."""
    plants, ours, _, suboptimal, _ = square_slicot
    (P, nmeas, ncon), res = plants[case], ours[case]
    sl = suboptimal[case]
    if sl["ok"]:
        CL = python_control_loop(P, slicot_controller(sl), nmeas, ncon)
        if np.max(CL.poles().real) < 0:
            assert ab13dd(CL) > res.gamma_lower
    for factor in (1.01, 1.3, 3.0):
        other = hinfsyn(P, nmeas, ncon, gmax=factor * res.gamma)
        assert other.gamma > res.gamma_lower
        assert other.gamma_lower < res.gamma
        assert abs(other.gamma / res.gamma - 1) <= 3 * TOL


def test_history_shows_the_second_opinion():
    """A gamma counts as infeasible only when a test in other state
    coordinates fails too; gamma_lower is one of those."""
    P, nmeas, ncon = square_plant(3, "D21")
    res = hinfsyn(P, nmeas, ncon)
    confirmed = [t.gamma for t in res.history if t.phase == "confirm" and not t.feasible]
    assert res.gamma_lower in confirmed + [0.0]
    for t in res.history:
        if t.phase == "confirm":
            assert t.detail.startswith("in reordered, rescaled states")


# ---------------------------------------------------------------------------
# Mixed sensitivity: textbook and control.augw problems
# ---------------------------------------------------------------------------

def test_skogestad_postlethwaite_example_2_11():
    """Optimal gamma 1.3659 (python-control's mixsyn test, from Skogestad
    and Postlethwaite); previously 'no gamma up to 1.47e+12 is feasible'."""
    P = mixed_sensitivity("SP2.11")
    res = hinfsyn(P, 1, 1)
    check_controller(P, res, 1, 1)
    textbook = 1.3659                            # four decimals: +-5e-5
    assert textbook - 5e-5 <= res.gamma <= (textbook + 5e-5) * (1 + TOL)
    assert res.gamma_lower < textbook + 5e-5
    # w enters only the measurement and G is stable: Y = 0 exactly
    assert np.linalg.norm(res.Y) <= 1e-12 * np.linalg.norm(res.X)
    # feasibility is monotone now: any gmax gives the same optimum (before,
    # 1.4-3, 5, 8 and 20 were 'infeasible' and gmax=10 gave 4.47)
    for gmax in (1.37, 1.4, 2, 3, 4, 5, 8, 10, 20):
        r = hinfsyn(P, 1, 1, gmax=gmax)
        assert textbook - 5e-5 <= r.gamma <= (textbook + 5e-5) * (1 + TOL), gmax
        assert r.gamma_lower < textbook + 5e-5, gmax


@pytest.fixture(scope="module")
def mixed_slicot():
    return dict(zip(MIXED, sb10ad([(mixed_sensitivity(k), 1, 1, 0.0) for k in MIXED])))


@pytest.mark.parametrize("name", MIXED)
def test_mixed_sensitivity_against_slicot_and_scipy(name, mixed_slicot):
    P = mixed_sensitivity(name)
    res = hinfsyn(P, 1, 1)
    norm = check_controller(P, res, 1, 1)
    # (python-control's frequency response and ab13dd differ by 1e-9 on
    # these loops, whose poles span 1e-3 to 1e4)
    assert norm >= grid_peak(res.CL, np.logspace(-4, 4, 400)) * (1 - 1e-7)
    ref = scipy_optimum(P, 1, 1, hi=res.gamma)
    assert ref * (1 - 1e-6) <= res.gamma <= ref * (1 + 2 * TOL)
    assert res.gamma_lower <= ref * (1 + 1e-6)
    sl = mixed_slicot[name]
    assert sl["ok"], sl["error"]
    assert abs(sl["gamma"] / ref - 1) <= 1e-5, (sl["gamma"], ref)
    assert sl["gamma"] * (1 - 1e-6) <= res.gamma <= sl["gamma"] * (1 + 2 * TOL)


# ---------------------------------------------------------------------------
# The design phase: back-off, achieved norm
# ---------------------------------------------------------------------------

BACKOFFS = (0.0, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0)


def lightly_damped_plant(seed):
    """A 10- to 14-state plant with lightly damped, unstable and fast
    modes, where the central controller near the optimum is ill
    conditioned (it has a pole that runs off to infinity there)."""
    rng = np.random.default_rng(5000 + seed)
    n = int(rng.integers(10, 15))
    modes = []
    while sum(len(m) for m in modes) < n:
        w, z = 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(-3, -1)
        modes.append(np.array([[0, w], [-w, -2 * z * w]]))
    A = scipy.linalg.block_diag(*modes)[:n, :n].copy()
    A[-1, -1] = rng.uniform(0.1, 1.0)            # one unstable real mode
    T = rng.standard_normal((n, n)) + 3 * np.eye(n)
    A = np.linalg.solve(T, A @ T)
    B = rng.standard_normal((n, 3))
    C = rng.standard_normal((3, n))
    D = np.array([[0, 0, 1.0], [0, 0, 0.1], [0.2, 0.05, 0]])
    D[:2, :2] = 0.0
    return control.ss(A, B, C, D), 1, 1


@pytest.mark.parametrize("seed", range(4))
def test_design_backs_off_geometrically_and_keeps_the_lowest(seed):
    P, nmeas, ncon = lightly_damped_plant(seed)
    res = hinfsyn(P, nmeas, ncon)
    check_controller(P, res, nmeas, ncon)
    design = [t for t in res.history if t.phase == "design"]
    levels = [t.gamma / res.gamma_riccati - 1 for t in design]
    # the levels tried are the documented back-offs, in order; every one
    # below the accepted one failed, and the accepted one is the last
    assert all(any(abs(b - x) <= 1e-12 * (1 + x) for x in BACKOFFS) for b in levels)
    assert levels == sorted(levels)
    assert all(not t.feasible for t in design[:-1]) and design[-1].feasible
    assert res.gamma_design == design[-1].gamma
    assert res.backoff == pytest.approx(levels[-1], abs=1e-12)
    # how far from the optimum: an independent optimum estimate
    ref = scipy_optimum(P, nmeas, ncon, hi=res.gamma)
    assert ref * (1 - 1e-6) <= res.gamma <= ref * (1 + TOL) * (1 + res.backoff) * (1 + 1e-6)
    # designing at a single level above the optimum verifies too, and the
    # default is not far above what that achieves (before, 41 % above)
    for b in (1e-3, 1e-2):
        g = res.gamma_riccati * (1 + b)
        single = hinfsyn(P, nmeas, ncon, gmin=g, gmax=g * (1 + 1e-9))
        check_controller(P, single, nmeas, ncon)
        assert res.gamma <= single.gamma * (1 + 2 * TOL) or res.backoff > b


def test_achieved_norm_is_reported_not_the_design_level():
    """On a strongly unstable two-state plant the closed-loop norm of the
    central controller came out above the level it was designed for (the
    controller has a pole near -1e6); gamma is now the norm achieved."""
    rng = np.random.default_rng(22022)
    worst = 0.0
    for _ in range(6):
        A = 3.5 * np.eye(2) + 0.05 * rng.standard_normal((2, 2))
        B = rng.standard_normal((2, 3))
        C = rng.standard_normal((3, 2))
        D = np.array([[0, 0.2, 0.1], [0, 0.5, 1.3], [-1.2, 0.7, 0.9]]) + 0.1 * rng.standard_normal((3, 3))
        D[:2, 0] = 0.0
        P = control.ss(A, B, C, D)
        res = hinfsyn(P, 1, 2)
        norm = check_controller(P, res, 1, 2)
        # a dense grid, each point evaluated to about eps (double precision
        # alone is 1e-6 off on these loops, whose A has condition 1e11)
        grid = np.concatenate([[0.0], np.logspace(-3, 4, 200)])
        assert max(exact_sigma_max(res.CL, w) for w in grid) <= res.gamma * (1 + 1e-12)
        worst = max(worst, norm / res.gamma_design - 1)
        assert res.gamma_lower < res.gamma
    assert worst < TOL


# ---------------------------------------------------------------------------
# Tolerance floor, messages, bad input
# ---------------------------------------------------------------------------

def first_order():
    """z = [x + w; u], y = x + w for x' = x + u: optimum sqrt(5)."""
    return control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                      [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])


@pytest.mark.parametrize("tol", [1e-15, 1e-11, 0.0, 1.0])
def test_tolerance_floor(tol):
    with pytest.raises(ValueError, match="tol"):
        hinfsyn(first_order(), 1, 1, tol=tol)


def test_finest_tolerance_gives_a_clean_verified_result():
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # no warning escapes
        res = hinfsyn(first_order(), 1, 1, tol=1e-10)
    check_controller(first_order(), res, 1, 1)
    assert res.gamma_lower < np.sqrt(5) <= res.gamma <= np.sqrt(5) * (1 + 1e-3)
    assert res.gamma_riccati <= res.gamma_lower * (1 + 1e-10)


def test_filter_messages_name_y():
    """Every failing trial of the filter stage speaks of Y, never of X
    (and the control stage of X, never of Y)."""
    import re
    seen = set()
    for seed in range(6):
        for kind in ("D12", "D21"):
            P, nmeas, ncon = square_plant(seed, kind)
            res = hinfsyn(P, nmeas, ncon)
            for t in res.history:
                if t.stage == "Y":
                    seen.add("Y")
                    assert t.detail.startswith("filter Riccati") or "filter Riccati" in t.detail
                    assert not re.search(r"\bX", t.detail), t.detail
                if t.stage == "X":
                    seen.add("X")
                    assert not re.search(r"\bY", t.detail), t.detail
    assert seen == {"X", "Y"}
    # and through the error for an infeasible gmax
    P = mixed_sensitivity("double_lag")
    with pytest.raises(ValueError, match="gmax") as info:
        hinfsyn(P, 1, 1, gmax=0.5)
    if "filter Riccati" in str(info.value):
        assert not re.search(r"filter Riccati: X", str(info.value))


@pytest.mark.parametrize("value", [np.array([[1 + 1j]]), np.array([[1j, 0], [0, 2]]),
                                   np.array([1 - 2j])])
def test_hinfnorm_rejects_complex_arrays(value):
    with pytest.raises(TypeError, match="sys has complex entries"):
        hinfnorm(value)
    with pytest.raises(TypeError, match="complex"):
        hinfnorm_info(value)


def test_complex_dtype_with_zero_imaginary_part_is_real():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert hinfnorm(np.array([[3 + 0j, 0], [0, -4 + 0j]]))[0] == pytest.approx(4.0, rel=1e-15)


@pytest.mark.parametrize("P", [
    control.ss(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0))),
    control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]),
    control.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 1.0]]),
], ids=["empty", "siso", "one_output"])
def test_hinfsyn_on_systems_without_enough_channels(P):
    with pytest.raises(ValueError) as info:
        hinfsyn(P, 1, 1)
    text = str(info.value)
    assert "Parameter P" in text and "at least two outputs" in text
    assert "-1" not in text


# ---------------------------------------------------------------------------
# Printing, unpacking, warnings
# ---------------------------------------------------------------------------

def test_result_prints_short_and_unpacks_like_python_control():
    P = mixed_sensitivity("SP2.11")
    res = hinfsyn(P, 1, 1)
    text = repr(res)
    assert len(str(res).splitlines()) <= 15 and len(text) < 1000
    assert f"{res.gamma:.6g}" in text and "optimum" in text
    assert f"{res.K.nstates} states" in text
    html = res._repr_html_()
    assert html.startswith("<table>") and f"{res.gamma:.6g}" in html
    K, CL, gam, rcond = res
    assert K is res.K and CL is res.CL and gam == res.gamma
    # rcond: the two Riccati solves; Y = 0 here is taken exactly
    assert rcond.shape == (2,) and np.all((0 < rcond) & (rcond <= 1))
    # the same four things python-control returns, of the same kinds
    Ks, CLs, gams, rconds = control.hinfsyn(P, 1, 1)
    assert type(K) is type(Ks) and type(CL) is type(CLs)
    assert abs(gam / gams - 1) <= 2 * TOL
    assert np.ndim(rcond) == np.ndim(rconds) == 1


def test_h2_result_prints_short():
    P = control.ss([[1.0]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    res = h2syn(P, 1, 1)
    assert len(repr(res).splitlines()) <= 15
    assert f"{res.norm:.6g}" in repr(res) and "<table>" in res._repr_html_()


def test_imaginary_axis_warning_points_at_the_callers_line():
    integrator = control.tf([1], [1, 0])
    for call in (hinfnorm, hinfnorm_info, h2norm, fd.hinfnorm):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            call(integrator)
        axis = [w for w in caught if issubclass(w.category, ImaginaryAxisPoleWarning)]
        assert len(axis) == 1, call
        assert axis[0].filename == __file__, (call, axis[0].filename)


# ---------------------------------------------------------------------------
# Review findings: fragile controllers, small tol, TransferFunction P, gmin
# ---------------------------------------------------------------------------

def repro_plant_22():
    """Plant of /work/shared/repro/repro_hinfsyn_norm_above_gamma.py: at the
    Riccati optimum the central controller has a pole at +2.6e9 and its
    loop depends on the last digits of K (gamma was 1.9e-4 below the exact
    ||F_l(P, K)||)."""
    A = np.array([[3.5885275930808356, -0.05661450329491811], [0.03611831527093897, 3.5619464675850967]])
    B = np.array([[-0.1864665589681284, -0.14965820725947204, -0.9163083875866972], [0.08824809465042335, 0.11234383070268639, -0.6124321305694915]])
    C = np.array([[1.8688624102804132, -0.0629581459681206], [0.1328513871317251, -1.3123179055930323], [0.3438647609612926, -1.7003336744679682]])
    D = np.array([[-0.0, 0.1947057665913686, 0.13852248166326667], [-0.0, 0.45307613468458263, 1.2599225641365115], [-1.2360347803521254, 0.7087657977015464, 0.8697376908772718]])
    return control.ss(A, B, C, D)


def hand_lft_response(P, K, nmeas, ncon, w):
    """F_l(P(jw), K(jw)) from the two frequency responses (numpy, no
    state-space product), the solves refined in long double."""
    def resp(S):
        A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (S.A, S.B, S.C, S.D))
        if S.nstates == 0:
            return D.astype(complex)
        M = 1j * w * np.eye(A.shape[0]) - A
        X = np.linalg.solve(M, B.astype(complex))
        for _ in range(3):
            R = B.astype(np.clongdouble) - M.astype(np.clongdouble) @ X.astype(np.clongdouble)
            X = X + np.linalg.solve(M, R.astype(complex))
        return (C.astype(np.longdouble) @ X.astype(np.clongdouble) + D).astype(complex)
    G, Kw = resp(P), resp(K)
    nz, nw = G.shape[0] - nmeas, G.shape[1] - ncon
    P11, P12, P21, P22 = G[:nz, :nw], G[:nz, nw:], G[nz:, :nw], G[nz:, nw:]
    return P11 + P12 @ Kw @ np.linalg.solve(np.eye(nmeas) - P22 @ Kw, P21)


def test_fragile_controller_is_rejected_and_gamma_bounds_the_loop():
    """The returned K is not fragile: a relative change of its matrices
    (1e-13, scaled to one ulp) moves the loop by less than 3e-5, and gamma
    bounds F_l(P, K) evaluated from the frequency responses (independent of
    hinfsyn's state-space product) on a dense grid; the rejected levels say
    why ('fragile')."""
    P = repro_plant_22()
    res = hinfsyn(P, 1, 2)
    check_controller(P, res, 1, 2)
    grid = np.concatenate([[0.0], np.logspace(-4, 6, 300)])
    peak = max(np.linalg.norm(hand_lft_response(P, res.K, 1, 2, w), 2) for w in grid)
    assert peak <= res.gamma * (1 + 1e-6)
    rng = np.random.default_rng(7)
    for _ in range(3):
        K2 = control.ss(*(M * (1 + 1e-13 * rng.choice([-1, 1], size=np.shape(M)))
                          for M in (res.K.A, res.K.B, res.K.C, res.K.D)))
        moved = max(np.linalg.norm(hand_lft_response(P, K2, 1, 2, w)
                                   - hand_lft_response(P, res.K, 1, 2, w), 2)
                    for w in (0.0, 1.0, 100.0))
        # per unit relative change, times eps: what rounding K alone does
        # (hinfsyn accepts 1e-5 from two random draws; before: 3e-4, and a
        # one-ulp change moved the norm by 0.3 %)
        assert moved / (1e-13 * res.gamma) * np.finfo(float).eps <= 3e-5
    fragile = [t for t in res.history if t.phase == "design" and t.test == "fragile"]
    assert fragile and all("fragile" in t.detail for t in fragile)
    assert np.max(np.abs(res.K.poles())) < 1e8       # the +2.6e9 pole is gone
    assert res.gamma_lower < res.gamma


@pytest.mark.parametrize("tol", [1e-6, 1e-8, 1e-10])
def test_small_tol_stays_bounded_and_is_not_worse(tol):
    """S&P Example 2.11: a tiny tol was rejected at the Riccati level by a
    verification tolerance equal to tol (gap 1e-4 at tol 1e-8, 6556 trials
    at 1e-10). The gap stays at the verification's resolution (~1e-5), the
    trials bounded, and the result agrees with the textbook value."""
    P = mixed_sensitivity("SP2.11")
    res = hinfsyn(P, 1, 1, tol=tol)
    check_controller(P, res, 1, 1)
    assert res.gap <= 2e-5
    assert len(res.history) <= np.log2(1 / tol) * 3 + 30
    textbook = 1.3659
    assert textbook - 5e-5 <= res.gamma <= (textbook + 5e-5) * (1 + 2e-5)
    # the printout resolves the bracket
    lo, hi = repr(res).split("optimum in")[1].split("\n")[0].strip(" (]").split(", ")
    assert float(lo) < float(hi)


def test_tol_message_recommends_a_value_that_works():
    import re
    with pytest.raises(ValueError, match="tol") as err:
        hinfsyn(first_order(), 1, 1, tol=1e-12)
    rec = [float(x) for x in re.findall(r"tol=([0-9.e-]+)", str(err.value))]
    assert rec
    P = mixed_sensitivity("SP2.11")
    for t in rec:
        res = hinfsyn(P, 1, 1, tol=t)
        assert res.gap <= max(t, 1e-5) * 1.5


def test_transfer_function_plant_is_realised_minimally():
    """hinfsyn(control.tf(P)) of the docstring example: the entry-by-entry
    realisation has two copies of the pole at s = 1 (A1 failed); the
    optimum is sqrt(5) as for the state-space P."""
    P = first_order()
    Ptf = control.tf(P)
    res = hinfsyn(Ptf, 1, 1)
    assert res.gamma_lower < np.sqrt(5) <= res.gamma <= np.sqrt(5) * (1 + 1e-3)
    # the closed loop is the loop of the transfer function P with K
    for w in (0.0, 0.5, 3.0):
        F = hand_lft_response(control.ss(P.A, P.B, P.C, P.D), res.K, 1, 1, w)
        G = np.atleast_2d(res.CL(1j * w))
        assert np.allclose(F, G, rtol=1e-9)


def test_feasible_gmin_is_worded_as_gmin():
    res = hinfsyn(first_order(), 1, 1, gmin=3)
    assert res.at_gmin and "gmin" in repr(res) and "back-off" not in repr(res)
    res = hinfsyn(first_order(), 1, 1)
    assert not res.at_gmin and "back-off" in repr(res)


# ---------------------------------------------------------------------------
# A non-minimal realisation must not change the answer
# ---------------------------------------------------------------------------

def _with_hidden_copy(P, shift=0.0):
    """P with a copy of its own modes (A + shift I) that the outputs do not
    see: what stacking systems by hand produces. Same transfer function."""
    A, B, C, D = P.A, P.B, P.C, P.D
    n = A.shape[0]
    A2 = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), A + shift * np.eye(n)]])
    B2 = np.vstack([B, B])
    C2 = np.hstack([C, np.zeros_like(C)])
    return control.ss(A2, B2, C2, D)


def test_duplicated_stable_modes_do_not_change_gamma():
    # The distillation column of Skogestad and Postlethwaite 8.12.4 built
    # block by block: 16 states for a 6-state problem. The copies are stable
    # modes that no input reaches or no output sees, so the optimum is the
    # minimal plant's; before, they made every central controller near the
    # optimum fragile (1.44 for 1.18, then no verified controller at all).
    from test_mu_certified import distillation_minimal, distillation_stacked
    P, Pm = distillation_stacked(), distillation_minimal()
    assert (P.nstates, Pm.nstates) == (16, 6)
    w = np.logspace(-3, 3, 7)
    assert np.allclose(P(1j * w), Pm(1j * w))           # same transfer function
    ref, res = hinfsyn(Pm, 2, 2), hinfsyn(P, 2, 2)
    assert abs(res.gamma / ref.gamma - 1) <= 2 * TOL
    check_controller(P, res, 2, 2)                      # verified on P as given
    # an easy textbook case stays as it was
    Q = mixed_sensitivity("SP2.11")
    assert abs(hinfsyn(_with_hidden_copy(Q), 1, 1).gamma / hinfsyn(Q, 1, 1).gamma - 1) <= 2 * TOL


def test_unstable_hidden_mode_is_not_removed():
    # an unobservable unstable copy is a closed-loop pole whatever K does:
    # no stabilising controller exists, and A1 must say so
    P = mixed_sensitivity("double_lag")
    Pn = _with_hidden_copy(P, shift=1.5)               # copies at -1 + 1.5 = +0.5
    assert np.max(np.linalg.eigvals(Pn.A).real) > 0.4
    with pytest.raises(fd.AssumptionError) as err:
        hinfsyn(Pn, 1, 1)
    assert err.value.assumption == "A1"


def test_optimum_zero_is_not_called_fragile():
    # Square, invertible D12 and D21 with minimum-phase P12 and P21: the
    # controller can cancel P11 exactly, the optimum is 0 and the achieved
    # norm is rounding (1e-15). The frequency-domain check must measure that
    # against the size of the cancelling terms, not relative to 1e-15 (which
    # called every controller fragile: "No verified controller").
    rng = np.random.default_rng(7)
    A = -np.diag([1.0, 2.0])
    B1, B2 = 0.3 * rng.standard_normal((2, 2)), 0.3 * rng.standard_normal((2, 1))
    C1, C2 = 0.3 * rng.standard_normal((1, 2)), 0.3 * rng.standard_normal((2, 2))
    assert np.max(np.linalg.eigvals(A - B2 @ C1).real) < 0      # P12 minimum phase
    assert np.max(np.linalg.eigvals(A - B1 @ C2).real) < 0      # P21 minimum phase
    D = np.block([[np.array([[0.8, -0.5]]), np.eye(1)], [np.eye(2), np.zeros((2, 1))]])
    P = control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]), D)
    res = hinfsyn(P, 2, 1)
    CL = python_control_loop(P, res.K, 2, 1)
    assert np.max(CL.poles().real) < 0
    assert res.gamma <= 1e-8                  # the optimum is zero
    w = np.logspace(-3, 3, 25)
    assert np.max(np.abs(CL(1j * w))) <= res.gamma * (1 + 1e-6) + 1e-14
