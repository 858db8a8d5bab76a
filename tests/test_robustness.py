"""Real-parameter mu (beyond the thesis) against a brute-force search over
the box of real parameters, on the designs of the thesis (each path once:
see COVERED_BY)."""
import functools

import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu.mu import mussv
from fourdof_edu.robustness import (direct_search_mu, real_blk, real_mu,
                                    worst_case_parameters)


def f_upper(M, d):
    k = len(d)
    M11, M12, M21, M22 = M[:k, :k], M[:k, k:], M[k:, :k], M[k:, k:]
    D = np.diag(d)
    return M22 + M21 @ D @ np.linalg.solve(np.eye(k) - M11 @ D, M12)


def test_real_blk_makes_uncertainty_scalars_real_and_keeps_performance():
    assert real_blk([[1, 1], [1, 1], [6, 6]]).tolist() == [[-1, 0], [-1, 0], [6, 6]]
    assert real_blk([[2, 0], [4, 5]]).tolist() == [[-2, 0], [4, 5]]
    assert real_blk([[2, 2], [4, 4]]).tolist() == [[2, 2], [4, 4]]   # a full block stays


def test_direct_search_on_a_hand_solved_case():
    # F_u = 0.5 + d/beta / (1 - 0.5 d/beta): the fixed point is beta = 1.5
    M = np.array([[0.5, 1.0], [1.0, 0.5]])
    assert direct_search_mu(M, [[-1, 0], [1, 1]]) == pytest.approx(1.5, rel=1e-5)


def test_direct_search_agrees_with_mussv_on_random_matrices():
    rng = np.random.default_rng(7)
    for _ in range(6):
        M = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4))
        blk = [[-1, 0], [-1, 0], [2, 2]]
        res = mussv(M, blk)
        beta = direct_search_mu(M, blk, points=101)
        assert res.lower * (1 - 1e-2) <= beta <= res.upper * (1 + 1e-6)


def test_direct_search_validates_its_arguments():
    with pytest.raises(ValueError, match="real scalar \\[-1, 0\\]"):
        direct_search_mu(np.eye(3), [[1, 1], [2, 2]])
    with pytest.raises(ValueError, match="repeated one \\[-2, 0\\]"):
        direct_search_mu(np.eye(3), [[-2, 0], [1, 1]])
    # the package's one wording for each mistake (_validate's helpers)
    with pytest.raises(ValueError, match="Parameter M is 3-by-3: it has 3 rows but blk needs 2"):
        direct_search_mu(np.eye(3), [[-1, 0], [1, 1]])
    with pytest.raises(ValueError, match="Parameter points is 1 but should be at least 2"):
        direct_search_mu(np.eye(2), [[-1, 0], [1, 1]], points=1)
    with pytest.raises(TypeError, match="Parameter points should be an integer"):
        direct_search_mu(np.eye(2), [[-1, 0], [1, 1]], points=True)
    with pytest.raises(TypeError, match="Parameter M should be a number or a matrix"):
        direct_search_mu("abc", [[-1, 0], [1, 1]])
    with pytest.raises(ValueError, match="Parameter M contains NaN"):
        direct_search_mu([[1.0, np.nan], [0.0, 1.0]], [[-1, 0], [1, 1]])


@functools.lru_cache(maxsize=None)
def analysis(name):
    """One design's H-infinity synthesis and real-mu analysis (computed once,
    and only for the designs a run selects: one failure names its design)."""
    d = designs.build(name)
    res = d.synthesize("hinf")
    return d, res, real_mu(d, res)


#: One design of each kind of uncertainty (input gain, the article's two
#: actuators, numerator-denominator, sensor gain) runs by default; the other
#: designs that take another path run as slow tests (CI runs both).
REPRESENTATIVE = ("article-incomplete", "pendulum-input", "pendulum-nd",
                  "pendulum-output-uncertainty")
OTHER_PATHS = ("pendulum-input-all-faults",    # the largest loop (58 states), 6x8 block
               "pendulum-sensor-faults",       # one sensor-gain scalar
               "pendulum-nd-arm-sensor",       # mu set by the performance block alone
               "pendulum-nd-combined")         # nd with the sensor faults, 6x7 block
#: Designs that retest the path of another one: the same plant and the same
#: real uncertainty (the same method of real_stability_margin, the same
#: branch of the test below), only other weights. Each maps to the case that
#: still covers it; test_every_design_is_covered checks the structures.
COVERED_BY = {"article-complete": "article-incomplete",
              "pendulum-input-low": "pendulum-input",
              "pendulum-input-low-heavy-wc": "pendulum-input",
              "pendulum-overweighted": "pendulum-input",
              "pendulum-input-const-wa": "pendulum-input",
              "pendulum-input-const-wf": "pendulum-input",
              "pendulum-sensor-faults-low": "pendulum-sensor-faults",
              "pendulum-output-faults": "pendulum-output-uncertainty",
              "pendulum-nd-theta-sensor": "pendulum-nd"}
ALL_DESIGNS = list(REPRESENTATIVE) + [pytest.param(n, marks=pytest.mark.slow)
                                      for n in OTHER_PATHS]


def test_the_representative_designs_exist():
    assert set(REPRESENTATIVE) <= set(designs.names())


def test_every_design_is_covered():
    # every design of data/designs/ is run, or retests a run one's path:
    # the same uncertainty channels (the real scalars of blk) on the same
    # kind of plant (a pendulum design is covered by a pendulum design)
    run = set(REPRESENTATIVE) | set(OTHER_PATHS)
    assert set(designs.names()) == run | set(COVERED_BY)
    assert not run & set(COVERED_BY)
    for name, by in COVERED_BY.items():
        assert by in run
        a, b = designs.build(name), designs.build(by)
        assert real_blk(a.blk)[:-1].tolist() == real_blk(b.blk)[:-1].tolist(), name
        assert name.split("-")[0] == by.split("-")[0], name


@pytest.mark.parametrize("name", ALL_DESIGNS)
def test_real_mu_is_checked_by_a_search_over_the_parameter_box(name):
    d, res, r = analysis(name)
    # real uncertainty is never worse than complex uncertainty of the same size
    assert r.peak_real <= r.peak_complex * (1 + 1e-9)
    assert r.stability_real <= r.stability_complex * (1 + 1e-9)
    # the real robust-stability margin is confirmed by the closed-loop poles
    # (real_mu raises otherwise) and never below the grid's value at omega = 0
    assert r.stability.certified
    assert r.stability_real >= abs(np.real(res.CL(0)[0, 0])) * (1 - 1e-9) or len(r.worst) > 1
    i = int(np.argmax(r.real.upper))
    M = res.CL(1j * d.omega[i])
    k = len(r.worst)
    beta = direct_search_mu(M, r.blk_real, points=201 if k == 1 else 61)
    assert r.real.lower[i] * (1 - 2e-3) <= beta <= r.real.upper[i] * (1 + 1e-6)
    if np.max(np.abs(r.worst)) == 0:
        # the performance block alone sets mu there (pendulum-nd's sensor
        # variants, mu near the bound of any controller): the lower bound's
        # perturbation leaves the parameters at 0, and the performance
        # channel's own gain must reach the bound
        blk = np.asarray(r.blk_real).reshape(-1, 2)
        nu = int(sum(abs(b[0]) for b in blk[:-1]))
        assert np.linalg.norm(M[nu:, nu:], 2) >= r.real.lower[i] * (1 - 1e-3)
        return
    # the lower bound's real parameters are a worst case at that frequency
    assert np.max(np.abs(r.worst)) == pytest.approx(1.0)
    wc = worst_case_parameters(r.real, r.blk_real)
    gain = np.linalg.norm(f_upper(M, wc / r.real.lower[i]), 2)
    assert gain >= r.real.lower[i] * (1 - 1e-3)


def test_direct_search_refuses_a_structure_with_nothing_to_search():
    # one block only: no real scalar to grid (was numpy's "need at least one
    # array to stack" from the empty meshgrid)
    for blk in ([[1, 1]], [[-1, 0]]):
        with pytest.raises(ValueError, match=r"^direct_search_mu needs at least one real "
                           r"scalar \[-1, 0\] before the last \(performance\) block, but "
                           rf"blk = \[\[{blk[0][0]}, {blk[0][1]}\]\] has a single block.*"
                           r"mussv"):
            direct_search_mu(np.eye(1), blk)
    # a real last block is not the performance block the search maximises
    with pytest.raises(ValueError, match=r"needs a last full complex \(performance\) "
                       r"block \[r, c\], but the last row of blk = \[\[-1, 0\], \[-1, 0\]\]"):
        direct_search_mu(np.eye(2), [[-1, 0], [-1, 0]])


def test_real_stability_margin_refuses_in_the_package_words():
    import control
    from fourdof_edu import _validate
    from fourdof_edu.robustness import real_stability_margin
    G = control.ss(-1.0, 1.0, 1.0, 0.0)
    # a blk that does not fit M11: check_blk's shape sentence, exactly
    blk = [[-1, 0], [-1, 0]]
    with pytest.raises(ValueError) as want:
        _validate.check_blk(blk, (1, 1), what="Parameter M11")
    with pytest.raises(ValueError) as got:
        real_stability_margin(G, blk)
    assert str(got.value) == str(want.value)
    assert str(got.value).startswith("Parameter M11 is 1-by-1: it has 1 rows but blk needs 2")
    # an unknown option: check_choice's sentence
    with pytest.raises(ValueError, match=r"^Parameter check is 'warn' but should be one of "
                       r"'raise', 'flag' \("):
        real_stability_margin(G, [[-1, 0]], check="warn")
    with pytest.raises(TypeError, match=r"^Parameter check should be one of 'raise', "
                       r"'flag' .*but got bool True"):
        real_stability_margin(G, [[-1, 0]], check=True)
    # an unstable M11: its poles, by the one formatter
    U = control.ss(np.diag([-1.0, 2.5]), np.ones((2, 1)), np.ones((1, 2)), 0.0)
    with pytest.raises(ValueError, match=r"^Parameter M11 has unstable poles at 2\.5: a "
                       r"robust-stability margin"):
        real_stability_margin(U, [[-1, 0]])
