"""benchmarks/reliability.py keeps working (a handful of cases), and its
independent checks do fail on wrong answers (so a clean table means
something).

The full 1000-case run is a benchmark, not a test; here each solver runs on
two seeds through the real child-process harness, and the checks are fed
deliberately wrong results.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPT = os.path.join(os.path.dirname(HERE), "benchmarks", "reliability.py")


@pytest.fixture(scope="module")
def rel():
    spec = importlib.util.spec_from_file_location("reliability", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def worker(rel):
    w = rel.Worker()
    yield w
    w.stop()


@pytest.mark.parametrize("solver, seed", [("hinfnorm", 1), ("hinfnorm", 3), ("hinfsyn", 2),
                                          ("mussv", 0), ("mussv", 5)])
def test_cases_run_through_the_harness(rel, worker, solver, seed):
    r = rel.run_case(worker, solver, seed)
    assert "generator_error" not in r
    for tool in ("ours", "ref"):
        assert r[tool]["status"] in ("ok", "wrong", "crash", "hang", "n/a", "check_failed")
        # the reference checks themselves must work on these cases
        assert r[tool]["status"] != "check_failed", r[tool].get("error")
    if solver in rel.INDEP:
        assert r["indep"]["status"] == "ok"


def test_generators_are_seeded(rel):
    a, b = rel.case_hinfsyn(7), rel.case_hinfsyn(7)
    assert np.array_equal(a["P"].A, b["P"].A) and np.array_equal(a["P"].D, b["P"].D)
    m1, m2 = rel.case_mussv(13), rel.case_mussv(13)
    assert m1["blk"] == m2["blk"] and np.array_equal(m1["M"], m2["M"])


def test_norm_check_rejects_a_wrong_value(rel):
    # G = 1/(s + 1): norm 1 at w = 0
    A, B, C, D = (np.array([[x]]) for x in (-1.0, 1.0, 1.0, 0.0))
    assert rel.check_norm_value(A, B, C, D, 1.0, 0.0) == []
    low = rel.check_norm_value(A, B, C, D, 0.999, 0.0)
    assert any("below the dense grid" in w for w in low)
    assert any("Hamiltonian" in w for w in low)
    high = rel.check_norm_value(A, B, C, D, 1.01, 0.0)
    assert any("not attained" in w for w in high)
    assert rel.check_norm_value(A, B, C, D, math.inf, 0.0)


def test_hinfsyn_cross_checks_reject_a_high_gamma(rel):
    out = dict(indep=dict(result=dict(ric_lo=0.99, ric_hi=1.0, parrott=0.5, pscale=1.0)),
               ref=dict(status="ok", result=dict(gamma=1.0), facts=dict(stable=True, norm=1.0)),
               ours=dict(status="ok", result=dict(gamma=1.2, gamma_lower=1.1),
                         facts=dict(stable=True, norm=1.19)))
    rel.combine_hinfsyn(out)
    why = " ".join(out["ours"]["why"])
    assert out["ours"]["status"] == "wrong"
    assert "above the best known optimum" in why and "gamma_lower" in why
    assert out["ref"]["status"] == "ok"


def test_riccati_optimum_of_a_textbook_problem(rel):
    """Full information-free check: P = [[1/(s+1), 1], [1, 0]]-like static
    case where the optimum is the Parrott bound: z = w + u, y = w."""
    import control
    P = control.ss([[-1.0]], [[0.0, 1.0]], [[0.0], [1.0]], [[1.0, 1.0], [1.0, 0.0]])
    # u = -y cancels w exactly: the optimum is 0 (not attained), the
    # bisection must report a tiny upper end
    lo, hi = rel.riccati_optimum(P, 1, 1)
    assert hi < 1e-3


def test_mussv_checks_reject_wrong_bounds(rel):
    rng = np.random.default_rng(0)
    M = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    blk = [[3, 3]]
    smax = np.linalg.norm(M, 2)
    case = dict(M=M, blk=blk)
    eye = rel._cplx(np.eye(3)[None])
    zero = rel._cplx(np.zeros((1, 3, 3)))
    res = dict(upper=[0.9 * smax], lower=[0.0], delta=zero, dl=eye, dr=eye)
    why, _ = rel.check_mussv("ours", case, res)
    assert any("below the sigma_max" in w for w in why)
    # a lower bound whose perturbation does not make I - M delta singular
    res = dict(upper=[smax], lower=[smax], delta=rel._cplx(np.eye(3)[None] / smax), dl=eye, dr=eye)
    why, _ = rel.check_mussv("ours", case, res)
    assert any("not singular" in w for w in why)
    # the sampled lower bound is valid: never above sigma_max for one full block
    assert rel.sampled_lower(M, blk, rng, 20) <= smax * (1 + 1e-12)


def test_ab13md_padding_keeps_mu(rel):
    """A non-square full block padded with zeros: same mu (one full block:
    sigma_max)."""
    import slycot
    rng = np.random.default_rng(1)
    M = rng.standard_normal((1, 2)) + 1j * rng.standard_normal((1, 2))   # block [2, 1]
    Z, nb, it = rel.ab13md_args(M[None], [[2, 1]])
    assert Z.shape == (1, 2, 2)
    val = slycot.ab13md(np.asfortranarray(Z[0]), nb, it)[0]
    assert abs(val - np.linalg.norm(M, 2)) < 1e-8 * val
