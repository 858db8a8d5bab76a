"""The article example (thesis chapter 5): the thesis' own numbers and why.

Thesis 5.1 reports mu 3.92 and a controller of order 30 with fourth-order
D-scale fits, but gives W_d only in words. The design file
article-incomplete calibrates W_d's gain to that mu; what these tests check
is not our own output but the argument behind the calibration:

* the lower bound ``mu >= sup_w |W_d| / sqrt(1 + sigma_min(G)^2)`` that holds
  for *every* controller of this setup, checked against a brute-force
  minimisation over all alarm filters at single frequencies;
* that the designed closed loop respects it frequency by frequency and that
  the DK-iteration reaches it (mussv's certified lower bound at the peak);
* that ``fourdof-edu reproduce`` gives the thesis' 3.92 +- 0.02 and order 30,
  where 30 is counted from the weights' orders independently of the design.
"""
import json

import numpy as np
import pytest
from scipy.optimize import minimize

from fourdof_edu import designs
from fourdof_edu.__main__ import main
from fourdof_edu.mu import mussv
from fourdof_edu.plants import tyler_morari

NAME = "article-incomplete"
THESIS_MU, THESIS_ORDER = 3.92, 30


def response(sys, w):
    """(N, p, m) frequency response on the imaginary axis."""
    w = np.asarray(w, float)
    H = np.asarray(sys(1j * w))
    if H.ndim == 1:                       # a SISO system answers with (N,)
        H = H.reshape(1, 1, -1)
    return np.moveaxis(H, -1, 0)


def sigma_min(G, w):
    return np.linalg.svd(response(G, w), compute_uv=False)[:, -1]


def diagnosis_bound(d, w):
    """|W_d| / sqrt(1 + sigma_min(G)^2) on the grid w (incomplete setup)."""
    wd = np.abs(response(d.weights["Wd"], w)[:, 0, 0])
    return wd / np.sqrt(1 + sigma_min(d.G, w) ** 2)


# -------------------------------------------------- the bound, by brute force
@pytest.mark.parametrize("w", [1e-3, 0.5])
def test_no_alarm_filter_beats_the_weak_direction_of_the_plant(w):
    """min over X of sigma_max([X G - I, X]) is 1 / sqrt(1 + sigma_min(G)^2).

    With y = G (u + f) + n and u known to the controller, the map from
    [f; n] to a - f of any controller is [X G - I, X] for some X (X = the
    closed-loop map from G f + n to a). A seeded local search over all
    complex 2x2 X, from many starts, must not go below the closed form, and
    the projection X = G^H (I + G G^H)^-1 must reach it."""
    G = response(tyler_morari(), [w])[0]
    I = np.eye(2)
    cost = lambda X: np.linalg.norm(np.hstack([X @ G - I, X]), 2)
    closed_form = 1 / np.sqrt(1 + np.linalg.svd(G, compute_uv=False)[-1] ** 2)
    X_opt = G.conj().T @ np.linalg.inv(I + G @ G.conj().T)
    assert cost(X_opt) == pytest.approx(closed_form, rel=1e-12)
    rng = np.random.default_rng(13)
    unpack = lambda v: (v[:4] + 1j * v[4:]).reshape(2, 2)
    best = np.inf
    for scale in (0.1, 1, 10, 100):                # starts of very different sizes
        v0 = rng.normal(scale=scale, size=8)
        r = minimize(lambda v: cost(unpack(v)), v0, method="Nelder-Mead",
                     options={"maxiter": 4000, "xatol": 1e-10, "fatol": 1e-12})
        best = min(best, r.fun)
        assert r.fun >= closed_form * (1 - 1e-9)       # never below the bound
    assert best == pytest.approx(closed_form, rel=1e-3)   # and the search finds it


def test_the_weak_direction_makes_the_bound_the_peak_of_wd():
    """sigma_min(G) <= 0.0103 at every frequency (its DC value, the plant's
    condition number 47): the bound is |W_d|'s peak to within 1e-4, so a
    thesis mu of 3.92 caps the thesis' own W_d peak at 3.92 (to 4 digits)."""
    G = tyler_morari()
    w = np.logspace(-6, 3, 4000)
    s = sigma_min(G, w)
    sv0 = np.linalg.svd(-G.C @ np.linalg.solve(G.A, G.B), compute_uv=False)
    assert round(sv0[0] / sv0[1]) == 47
    assert s.max() <= sv0[1] * (1 + 1e-9)
    assert np.sqrt(1 + s.max() ** 2) < 1 + 1e-4


# ----------------------------------------------------------- the design
@pytest.fixture(scope="module")
def incomplete():
    d = designs.build(NAME)
    return d, d.synthesize("dk")


def test_the_design_respects_the_bound_at_every_frequency(incomplete):
    """The closed loop of the design, evaluated directly: its W_d rows from
    [f; n] are never below the bound (a check of the bound on a real
    controller, not a property of the formula)."""
    d, res = incomplete
    w = np.logspace(-4, 2, 400)
    M = response(res.CL, w)
    # closed-loop rows: pert 0:2, Wc 2:4, Wd 4:6, Wa 6:8; columns pert 0:2, f 2:4, n 4:6, r 6:8
    wd_rows = np.linalg.svd(M[:, 4:6, 2:6], compute_uv=False)[:, 0]
    assert np.all(wd_rows >= diagnosis_bound(d, w) * (1 - 1e-6))


def test_dk_reaches_the_bound_and_mussv_certifies_it(incomplete):
    """mu_peak (refined, not a grid value) equals the bound's supremum to
    0.5 %, and at the peak mussv's lower bound (a perturbation that breaks
    robust performance) is within 1 % of it: mu is known, not only bounded."""
    d, res = incomplete
    w = np.logspace(-2, 1, 3001)
    b = diagnosis_bound(d, w)
    assert res.mu_peak >= b.max() * (1 - 1e-3)
    assert res.mu_peak == pytest.approx(b.max(), rel=5e-3)
    assert res.mu_peak_frequency == pytest.approx(w[b.argmax()], rel=0.05)
    at = mussv(res.CL, d.blk, np.array([res.mu_peak_frequency]))
    assert float(np.max(at.lower)) >= b.max() * (1 - 1e-2)
    # and the weight peaks just above the process bandwidth (its poles)
    assert np.abs(d.G.poles()).max() < res.mu_peak_frequency < 3 * np.abs(d.G.poles()).max()


def test_the_wd_gain_is_marked_as_calibrated():
    why = designs.load_spec(NAME)["weights"]["Wd"]["why"]
    assert "CALIBRATED" in why and "not derived" in why


def _counted_order(d, fit_order=4):
    """Controller order from the parts: the generalized plant's states plus
    a D-scale of order fit_order and its inverse for every scalar D of the
    structure but the last (normalised) one."""
    n_plant = d.G.nstates + sum(2 * d.weights[k].nstates for k in ("Wc", "Wa", "Wd"))
    assert n_plant == d.P.nstates
    n_d = len(d.blk) - 1
    return n_plant + 2 * fit_order * n_d


def test_thirty_is_the_sum_of_the_parts():
    d = designs.build(NAME)
    assert d.G.nstates == 2 and d.weights["Wd"].nstates == 4
    assert _counted_order(d) == THESIS_ORDER


@pytest.mark.slow
def test_reproduce_gives_the_thesis_numbers(tmp_path, capsys):
    """`fourdof-edu reproduce article-incomplete` (the command of the README):
    mu 3.92 +- 0.02 and a controller of order 30 with fourth-order fits, the
    numbers the file also records as the thesis'."""
    assert main(["reproduce", NAME, "--out", str(tmp_path)]) in (0, None)
    summ = json.loads((tmp_path / NAME / "summary.json").read_text())
    assert summ["thesis_values"]["mu"] == THESIS_MU
    assert summ["thesis_values"]["controller_order"] == THESIS_ORDER
    assert abs(summ["mu_peak"] - THESIS_MU) <= 0.02
    assert summ["controller_order"] == THESIS_ORDER == _counted_order(designs.build(NAME))
    best, = [h for h in summ["dk"]["history"]
             if h["iteration"] == summ["dk"]["best_iteration"]]
    assert best["fit_orders"] == [4, 4]
    assert best["controller_order"] == THESIS_ORDER


def test_the_mu_prediction_checker_uses_the_bound_with_the_plant():
    """check_mu_prediction(..., plant=G) judges against the bound of this
    file (recomputed here on its own grid), not only against |W_d|'s peak."""
    from fourdof_edu.exercises import check_mu_prediction
    d = designs.build(NAME)
    w = np.logspace(-3, 1, 4001)
    b = diagnosis_bound(d, w).max()
    Wd = 2.5 * d.weights["Wd"]
    assert check_mu_prediction(2.5 * b, 2.5 * b * 1.001, Wd, scale=2.5, plant=d.G).passed
    fb = check_mu_prediction(0.8 * 2.5 * b, 2.5 * b, Wd, scale=2.5, plant=d.G)
    assert not fb.passed and "sigma_min" in fb.message
    fb = check_mu_prediction(b, 2.5 * b, Wd, scale=2.5, plant=d.G)     # the unscaled mu
    assert not fb.passed and "before W_d was scaled" in fb.message


def test_the_bound_with_fault_and_noise_weights_holds_for_the_complete_setup():
    """Chapter 07 uses the bound with W_f and W_n (thesis 5.2):
    |W_d| / sqrt(|W_f|^-2 + sigma_min(G)^2 / |W_n|^2). It holds for every
    controller, so any one checks it: here a single H-infinity design of the
    complete setup, its W_d rows from [f; n] evaluated directly."""
    d = designs.build("article-complete")
    res = d.synthesize("hinf")
    w = np.logspace(-5, 2, 300)
    mag = lambda k: np.abs(response(d.weights[k], w)[:, 0, 0])
    bound = mag("Wd") / np.sqrt(mag("Wf") ** -2 + sigma_min(d.G, w) ** 2 / mag("Wn") ** 2)
    M = response(res.CL, w)
    wd_rows = np.linalg.svd(M[:, 4:6, 2:6], compute_uv=False)[:, 0]
    assert np.all(wd_rows >= bound * (1 - 1e-6))
    # and it is not vacuous: somewhere the controller comes within a factor 3 of it
    assert np.max(bound / wd_rows) > 1 / 3
