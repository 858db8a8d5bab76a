"""Seeded property tests of hinfnorm and hinfsyn (issue 12, deliverables).

Hypothesis draws the shape of each case (sizes, stable or unstable,
lightly damped modes, D terms, scaling) and a seed; numpy builds the
matrices from the seed. ``derandomize=True`` makes every run draw the same
cases, so a failure is reproducible and the run is deterministic.

Every result is checked by an independent method:

* hinfnorm (100 cases): SLICOT's ab13dd; a dense frequency grid (a lower
  bound, evaluated by python-control); the value is attained at the
  returned frequency; unstable systems give inf.
* hinfsyn (100 cases): the controller stabilises the closed loop built by
  python-control's LFT; the norm of that loop, evaluated in extended
  precision at SLICOT ab13dd's peak frequency, is at most the reported
  gamma; gamma lies within tol (plus the reported back-off) of an optimum
  found independently by bisection with scipy's Riccati solver, and
  gamma_lower is below that optimum.
"""

from __future__ import annotations

import numpy as np
import pytest
import control
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import shifted_a

from fourdof_edu.hinf import hinfsyn
from fourdof_edu.norms import hinfnorm
from test_hinf_certified import (ab13dd, exact_sigma_max, python_control_loop,
                                 scipy_optimum)

N_CASES = 100
TOL = 1e-3

PROPERTY = settings(derandomize=True, max_examples=N_CASES, deadline=None,
                    database=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow])

_STATS = {"hinfnorm": [], "hinfsyn": []}


def random_a(rng, n, kind):
    """A real n x n A: 'stable', 'unstable' (rightmost pole in (0.05, 1))
    or 'resonant' (lightly damped pairs, damping 1e-3 to 1e-1)."""
    if kind == "resonant":
        blocks = []
        while sum(b.shape[0] for b in blocks) < n:
            w, z = 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(-3, -1)
            blocks.append(np.array([[-z * w, w], [-w, -z * w]]))
        A = np.zeros((n, n))
        k = 0
        for b in blocks:
            m = min(b.shape[0], n - k)
            A[k:k + m, k:k + m] = b[:m, :m] if m == 2 else [[-abs(b[0, 0]) - 0.1]]
            k += m
        T = rng.standard_normal((n, n)) + 2 * np.eye(n)
        return np.linalg.solve(T, A @ T)
    # the unstable draws are today's bit for bit; stable: the rightmost
    # real part is uniform on (-1, -0.05) as before, drawn as -1 + 0.95 u
    # instead of -0.05 - 0.95 u
    return shifted_a(rng, n, (0.05, 1.0) if kind == "unstable" else (-1.0, -0.05))


# ---------------------------------------------------------------------------
# hinfnorm
# ---------------------------------------------------------------------------

@st.composite
def norm_cases(draw):
    return dict(seed=draw(st.integers(0, 2 ** 31 - 1)),
                n=draw(st.integers(1, 8)),
                p=draw(st.integers(1, 3)), m=draw(st.integers(1, 3)),
                kind=draw(st.sampled_from(["stable", "stable", "resonant", "unstable"])),
                with_d=draw(st.booleans()),
                log_scale=draw(st.integers(-3, 3)))


def build_system(case):
    rng = np.random.default_rng(case["seed"])
    n, p, m = case["n"], case["p"], case["m"]
    A = random_a(rng, n, case["kind"])
    s = 10.0 ** case["log_scale"]
    B = rng.standard_normal((n, m)) * s
    C = rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) * s if case["with_d"] else np.zeros((p, m))
    return control.ss(A, B, C, D)


@PROPERTY
@given(norm_cases())
def test_hinfnorm_against_ab13dd_and_a_grid(case):
    G = build_system(case)
    value, w = hinfnorm(G)
    if np.max(G.poles().real) > 0:
        assert value == np.inf
        _STATS["hinfnorm"].append(0.0)
        return
    ref, ref_peak = ab13dd(G, peak=True)
    # attained at the returned frequency
    assert abs(exact_sigma_max(G, w) / value - 1) <= 1e-9
    if abs(value / ref - 1) > 1e-8:
        # disagreement: SLICOT's peak, evaluated to about eps, decides
        assert exact_sigma_max(G, ref_peak) <= value * (1 + 1e-9), (value, ref)
        assert value > ref            # ours is attained: SLICOT is refuted
        _STATS["ab13dd refuted"] = _STATS.get("ab13dd refuted", 0) + 1
    # a dense grid over the band of the poles never exceeds it
    mags = np.abs(G.poles())
    omega = np.concatenate([[0.0], np.geomspace(mags.min() / 100, mags.max() * 100, 400)])
    resp = np.asarray(G(1j * omega)).reshape(G.noutputs, G.ninputs, omega.size)
    grid = max(np.linalg.norm(resp[:, :, k], 2) for k in range(omega.size))
    assert grid <= value * (1 + 1e-9), (grid, value)
    _STATS["hinfnorm"].append(abs(value / ref - 1))


# ---------------------------------------------------------------------------
# hinfsyn
# ---------------------------------------------------------------------------

@st.composite
def synthesis_cases(draw):
    m2, p2 = draw(st.integers(1, 2)), draw(st.integers(1, 2))
    extra_w, extra_z = draw(st.integers(0, 2)), draw(st.integers(0, 2))
    if extra_w == 0 and extra_z == 0:
        # both D12 and D21 square: z can be cancelled exactly, gamma = 0
        extra_w = 1
    return dict(seed=draw(st.integers(0, 2 ** 31 - 1)), n=draw(st.integers(1, 5)),
                m2=m2, p2=p2, m1=p2 + extra_w, p1=m2 + extra_z,
                kind=draw(st.sampled_from(["stable", "unstable", "unstable", "resonant"])),
                d11=draw(st.booleans()), d22=draw(st.booleans()),
                log_scale=draw(st.integers(-2, 2)))


def build_plant(case):
    rng = np.random.default_rng(case["seed"])
    n, m1, m2, p1, p2 = (case[k] for k in ("n", "m1", "m2", "p1", "p2"))
    A = random_a(rng, n, case["kind"])
    s = 10.0 ** case["log_scale"]
    B = np.hstack([rng.standard_normal((n, m1)) * s, rng.standard_normal((n, m2))])
    C = np.vstack([rng.standard_normal((p1, n)), rng.standard_normal((p2, n)) * s])
    D = np.zeros((p1 + p2, m1 + m2))
    D[:p1, m1:] = rng.standard_normal((p1, m2)) + np.eye(p1, m2)
    D[p1:, :m1] = (rng.standard_normal((p2, m1)) + np.eye(p2, m1)) * s
    if case["d11"]:
        D[:p1, :m1] = 0.5 * rng.standard_normal((p1, m1)) * s
    if case["d22"]:
        D[p1:, m1:] = 0.5 * rng.standard_normal((p2, m2))
    return control.ss(A, B, C, D), p2, m2


@PROPERTY
@given(synthesis_cases())
def test_hinfsyn_verified_and_near_an_independent_optimum(case):
    P, nmeas, ncon = build_plant(case)
    res = hinfsyn(P, nmeas, ncon)
    CL = python_control_loop(P, res.K, nmeas, ncon)
    assert np.max(CL.poles().real) < 0
    norm, peak = ab13dd(CL, peak=True)
    assert exact_sigma_max(CL, peak) <= res.gamma * (1 + 1e-12)
    assert abs(res.gamma / norm - 1) <= 1e-5
    ref = scipy_optimum(P, nmeas, ncon, hi=res.gamma * (1 + 1e-3), rtol=1e-7)
    assert ref * (1 - 1e-5) <= res.gamma, (ref, res.gamma)
    assert res.gamma <= ref * (1 + TOL) * (1 + res.backoff) * (1 + 1e-5), (ref, res)
    assert res.gamma_lower <= ref * (1 + 1e-5), (ref, res.gamma_lower)
    _STATS["hinfsyn"].append(res.gamma / ref - 1)


def test_property_counts_and_margins(capsys):
    """At least N_CASES cases each ran (when the module runs as a whole),
    and the achieved gamma is close to the independent optimum."""
    excess = _STATS["hinfsyn"]
    with capsys.disabled():
        if excess:
            print(f"\nhinfsyn: {len(excess)} cases, gamma / optimum - 1: median "
                  f"{np.median(excess):.1e}, max {max(excess):.1e}; hinfnorm: "
                  f"{len(_STATS['hinfnorm'])} cases, largest difference from "
                  f"ab13dd {max(_STATS['hinfnorm'] or [0]):.1e} "
                  f"(ab13dd refuted on {_STATS.get('ab13dd refuted', 0)})")
    if excess:
        assert len(excess) >= N_CASES and len(_STATS["hinfnorm"]) >= N_CASES
        assert np.median(excess) <= TOL
