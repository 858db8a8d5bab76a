"""Tests of fourdof_edu.mu: bounds on the structured singular value.

The references are independent of the code under test:

* exact values: one full block (sigma_max), one repeated complex scalar
  (spectral radius), diagonal matrices, rank-one matrices (closed formulas;
  Young 1994 for real blocks), the example of Packard and Doyle (1993) with a
  gap between mu and its upper bound (checked by brute force over the
  phases), and brute-force searches over small mixed perturbation sets;
* SLICOT ``ab13md`` (through slycot) for the upper bound, on every structure
  it supports (square complex full blocks and 1-by-1 real blocks);
* identities of mu: scaling, D-similarity, structured unitaries, and the
  equality of mu and its upper bound for 2S + F <= 3 (Doyle 1982);
* every perturbation returned is checked here again, from scratch.
"""

from __future__ import annotations

import doctest
import subprocess
import sys

import control
import numpy as np
import pytest
import scipy.optimize

from conftest import crandn, random_stable_ss

import fourdof_edu.mu as mu_module
from fourdof_edu._validate import freqresp
from fourdof_edu.mu import MuResult, mussv


def blk_sizes(blk):
    """(rows of M, columns of M) that a blk implies (mu-Tools convention)."""
    rows = sum(abs(r) if c == 0 else c for r, c in blk)
    cols = sum(abs(r) for r, c in blk)
    return rows, cols


def random_matrices(rng, blk, count):
    rows, cols = blk_sizes(blk)
    return crandn(rng, count, rows, cols)


def check_result(M, blk, res, tol_det=1e-8):
    """Re-check every certificate of a result, independently of mussv."""
    stack = np.asarray(M, dtype=complex)
    single = stack.ndim == 2
    if single:
        stack = stack[None]
    f = (lambda a: np.asarray(a)[None]) if single else np.asarray
    upper, lower = np.atleast_1d(res.upper), np.atleast_1d(res.lower)
    dl, dr, delta, g = f(res.dl), f(res.dr), f(res.delta), f(res.g)
    n, m = stack.shape[1:]
    assert dl.shape[1:] == (n, n) and dr.shape[1:] == (m, m)
    assert delta.shape[1:] == (m, n) and g.shape[1:] == (m, n)
    real_blocks = any(r < 0 for r, c in blk)
    for k in range(stack.shape[0]):
        Mk = stack[k]
        # structure of dl, dr and delta, block by block
        r0 = c0 = 0
        mask = np.zeros((m, n), bool)
        dmask_l, dmask_r = np.zeros((n, n), bool), np.zeros((m, m), bool)
        last_full = None
        for r, c in blk:
            rr, cc = (abs(r), abs(r)) if c == 0 else (r, c)
            D = delta[k, r0:r0 + rr, c0:c0 + cc]
            mask[r0:r0 + rr, c0:c0 + cc] = True
            dmask_l[c0:c0 + cc, c0:c0 + cc] = True
            dmask_r[r0:r0 + rr, r0:r0 + rr] = True
            L, R = dl[k, c0:c0 + cc, c0:c0 + cc], dr[k, r0:r0 + rr, r0:r0 + rr]
            assert np.allclose(L, L.conj().T) and np.all(np.linalg.eigvalsh(L) > 0)
            if c == 0:                       # repeated scalar: D is any Hermitian
                assert np.allclose(L, R)
                if lower[k] > 0:
                    d = D[0, 0]
                    assert np.allclose(D, d * np.eye(rr), atol=1e-12 * abs(d))
                    if r < 0:
                        assert abs(d.imag) <= 1e-12 * abs(d)
            else:                            # full block: d I on both sides
                d = L[0, 0].real
                assert np.allclose(L, d * np.eye(cc)) and np.allclose(R, d * np.eye(rr))
                last_full = d
            r0, c0 = r0 + rr, c0 + cc
        assert np.all(delta[k][~mask] == 0)
        assert np.all(dl[k][~dmask_l] == 0) and np.all(dr[k][~dmask_r] == 0)
        if last_full is not None:
            assert last_full == pytest.approx(1.0, rel=1e-12)
        # the upper bound from the returned scales
        Mt = dl[k] @ Mk @ np.linalg.inv(dr[k])
        if real_blocks:
            GM = g[k] @ Mt
            H = Mt.conj().T @ Mt + 1j * (GM - GM.conj().T)
            lam = np.linalg.eigvalsh(0.5 * (H + H.conj().T))[-1]
            ub = np.sqrt(max(lam, 0.0))
        else:
            assert np.all(g[k] == 0)
            ub = np.linalg.norm(Mt, 2)
        assert upper[k] == pytest.approx(ub, rel=1e-9, abs=1e-12 * np.linalg.norm(Mk, 2))
        # the lower bound from the returned perturbation
        if lower[k] == 0:
            assert np.all(delta[k] == 0)
            continue
        assert np.linalg.norm(delta[k], 2) == pytest.approx(1.0 / lower[k], rel=1e-10)
        A = np.eye(n) - Mk @ delta[k]
        smin = np.linalg.svd(A, compute_uv=False)[-1]
        assert smin <= tol_det * (1 + np.linalg.norm(Mk @ delta[k], 2))
        assert lower[k] <= upper[k] * (1 + 1e-8)


# ---------------------------------------------------------------------------
# exact values
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("blk", [[[3, 3]], [[2, 3]], [[3, 1]]])
def test_one_full_block_is_the_largest_singular_value(blk):
    rng = np.random.default_rng(1)
    Ms = random_matrices(rng, blk, 6)
    res = mussv(Ms, blk)
    s = np.linalg.norm(Ms, ord=2, axis=(1, 2))
    np.testing.assert_allclose(res.upper, s, rtol=1e-12)
    np.testing.assert_allclose(res.lower, s, rtol=1e-12)
    check_result(Ms, blk, res)


def test_one_repeated_complex_scalar_is_the_spectral_radius():
    rng = np.random.default_rng(2)
    for n in (2, 3, 4):
        Ms = crandn(rng, 4, n, n)
        res = mussv(Ms, [[n, 0]])
        rho = np.max(np.abs(np.linalg.eigvals(Ms)), axis=1)
        np.testing.assert_allclose(res.lower, rho, rtol=1e-12)
        np.testing.assert_allclose(res.upper, rho, rtol=1e-6)
        check_result(Ms, [[n, 0]], res)


def test_diagonal_matrices():
    # det(I - M Delta) = prod(1 - m_i delta_i): a complex scalar needs
    # |delta_i| = 1/|m_i|; a real one needs m_i real
    m = np.array([3j, 2.0, 1 + 1j, -0.5])
    M = np.diag(m)
    res = mussv(M, [[1, 1]] * 4)
    assert res.upper == pytest.approx(3.0, rel=1e-12)
    assert res.lower == pytest.approx(3.0, rel=1e-12)
    res = mussv(M, [[-1, 0], [-1, 0], [1, 1], [-1, 0]])
    assert res.upper == pytest.approx(2.0, rel=1e-9)   # 3j is not reachable
    assert res.lower == pytest.approx(2.0, rel=1e-12)
    check_result(M, [[-1, 0], [-1, 0], [1, 1], [-1, 0]], res)
    # no real entry on a real block: mu = 0 exactly
    res = mussv(np.diag([1 + 1j, 2j]), [[-1, 0], [-1, 0]])
    assert res.upper == 0.0 and res.lower == 0.0
    # a repeated complex scalar on a diagonal: the largest |m_i| of the block
    res = mussv(np.diag([1, 2j, 0.5, -4]), [[2, 0], [-1, 0], [1, 1]])
    assert res.upper == pytest.approx(4.0, rel=1e-9)
    assert res.lower == pytest.approx(4.0, rel=1e-12)


def rank_one_mu(c, real):
    """Exact mu of a rank-one M = u v^H with 1-by-1 blocks, c_i = conj(v_i) u_i.

    det(I - M Delta) = 1 - sum delta_i c_i. Complex blocks only: mu = sum |c_i|.
    With real blocks (Young, "The rank one mixed mu problem", Automatica
    1994; it follows from linear-programming duality):
    mu = min_x  sum_real |Re c_i + x Im c_i| + sqrt(1 + x^2) sum_complex |c_i|,
    a convex function of x: minimised at a breakpoint or by a 1-D search.
    """
    cr, cc = c[real], c[~real]

    def f(x):
        return np.sum(np.abs(cr.real + x * cr.imag)) + np.sqrt(1 + x * x) * np.sum(np.abs(cc))

    points = [-a.real / a.imag for a in cr if a.imag != 0] + [0.0]
    values = [f(x) for x in points]
    res = scipy.optimize.minimize_scalar(f, bracket=(-1.0, 1.0), tol=1e-14)
    return min(values + [res.fun])


def test_rank_one_complex_blocks_sum_of_products():
    rng = np.random.default_rng(3)
    for blk in ([[1, 1]] * 4, [[1, 1], [2, 2], [1, 0]]):
        rows, _ = blk_sizes(blk)
        for _ in range(3):
            u, v = crandn(rng, rows), crandn(rng, rows)
            M = np.outer(u, v.conj())
            # full blocks: mu = sum ||u_i|| ||v_i|| over the blocks
            exact, start = 0.0, 0
            for r, c in blk:
                k = abs(r)
                exact += np.linalg.norm(u[start:start + k]) * np.linalg.norm(v[start:start + k]) \
                    if c else np.abs(np.vdot(v[start:start + k], u[start:start + k]))
                start += k
            res = mussv(M, blk)
            assert res.upper == pytest.approx(exact, rel=1e-8)
            assert res.lower == pytest.approx(exact, rel=1e-8)
            check_result(M, blk, res)


@pytest.mark.parametrize("blk", [[[-1, 0]] * 3, [[-1, 0], [-1, 0], [1, 1]],
                                 [[-1, 0], [1, 1], [1, 1]],
                                 [[-1, 0], [-1, 0], [1, 1], [1, 1]]])
def test_rank_one_real_and_mixed_blocks(blk):
    rng = np.random.default_rng(4)
    real = np.array([r < 0 for r, c in blk])
    for _ in range(4):
        u, v = crandn(rng, len(blk)), crandn(rng, len(blk))
        M = np.outer(u, v.conj())
        exact = rank_one_mu(v.conj() * u, real)
        res = mussv(M, blk)
        # the perturbation found is optimal; the upper bound is a bound,
        # converging slowly when (as here) its infimum needs G -> infinity
        assert res.lower == pytest.approx(exact, rel=1e-6)
        assert exact * (1 - 1e-9) <= res.upper <= exact * (1 + 1e-4)
        check_result(M, blk, res)


def packard_doyle_matrix():
    """The example of Packard and Doyle (1993) of a gap between mu and its
    upper bound: M = U V^H with orthonormal columns, so sigma_max(M) = 1 =
    the D-scaled bound for four 1-by-1 complex blocks, while mu(M) is about
    0.87 (the mu-Tools manuals use the same example)."""
    g = 3 + np.sqrt(3)
    b = np.sqrt(3) - 1
    a_, b_, c_ = np.sqrt(2 / g), 1 / np.sqrt(g), 1 / np.sqrt(g)
    d_, f_ = -np.sqrt(b / g), (1 + 1j) * np.sqrt(1 / (g * b))
    U = np.array([[a_, 0], [b_, b_], [c_, 1j * c_], [d_, f_]])
    V = np.array([[0, a_], [b_, -b_], [c_, -1j * c_],
                  [f_ * np.exp(-0.5j * np.pi), d_ * np.exp(1j * np.pi)]])
    return U @ V.conj().T


def brute_force_scalar_mu(M):
    """mu for 1-by-1 complex blocks = max over unitary diagonal Q of rho(Q M):
    a grid over the phases (the first one is free), then Nelder-Mead."""
    n = M.shape[0]
    th = np.linspace(0, 2 * np.pi, 41)[:-1]
    grids = np.meshgrid(*[th] * (n - 1), indexing="ij")
    phases = np.stack([np.zeros_like(grids[0])] + list(grids), axis=-1)
    rho = np.abs(np.linalg.eigvals(np.exp(1j * phases)[..., :, None] * M)).max(axis=-1)
    start = [g.flat[np.argmax(rho)] for g in grids]
    fun = lambda x: -np.abs(np.linalg.eigvals(np.exp(1j * np.r_[0, x])[:, None] * M)).max()
    res = scipy.optimize.minimize(fun, start, method="Nelder-Mead",
                                  options=dict(xatol=1e-12, fatol=1e-15, maxiter=4000))
    return -res.fun


def test_packard_doyle_example_where_mu_is_below_its_upper_bound():
    M = packard_doyle_matrix()
    np.testing.assert_allclose(np.linalg.svd(M, compute_uv=False)[:2], 1.0, rtol=1e-14)
    blk = [[1, 1]] * 4
    exact = brute_force_scalar_mu(M)
    assert 0.87 < exact < 0.875
    res = mussv(M, blk)
    assert res.upper == pytest.approx(1.0, rel=1e-9)
    assert res.lower == pytest.approx(exact, rel=1e-6)
    check_result(M, blk, res)
    # the same after a diagonal similarity (the manuals' unbalanced variant)
    s = np.diag(np.random.default_rng(5).random(4) + 0.1)
    res2 = mussv(s @ M @ np.linalg.inv(s), blk)
    assert res2.upper == pytest.approx(1.0, rel=1e-9)
    assert res2.lower == pytest.approx(exact, rel=1e-6)


# ---------------------------------------------------------------------------
# against SLICOT ab13md
# ---------------------------------------------------------------------------

AB13MD_STRUCTURES = [
    [[1, 1], [1, 1], [2, 2]],
    [[1, 1], [1, 1], [1, 1], [1, 1]],
    [[2, 2], [3, 3]],
    [[1, 1], [2, 2], [1, 1], [3, 3]],
    [[1, 1]] * 6,
    [[-1, 0], [1, 1], [2, 2]],
    [[-1, 0], [-1, 0], [1, 1], [1, 1]],
    [[1, 1], [-1, 0], [2, 2], [-1, 0]],
    [[-1, 0], [-1, 0], [-1, 0], [2, 2]],
    [[-1, 0], [-1, 0], [-1, 0]],
]


_AB13MD_SCRIPT = """
import sys, numpy as np, slycot
data = np.load(sys.argv[1])
out = {}
for key in data.files:
    if key.startswith("M"):
        i = key[1:]
        nblock, itype = data["nb" + i], data["it" + i]
        out["ab" + i] = np.array([slycot.ab13md(M, nblock, itype)[0] for M in data[key]])
np.savez(sys.argv[2], **out)
"""


@pytest.fixture(scope="module")
def ab13md_reference(tmp_path_factory, slycot):
    """Upper bounds of slycot.ab13md (cold start) for every structure of
    AB13MD_STRUCTURES, computed in a subprocess under a time limit: SLICOT
    can loop forever (it does with its warm start on some grids; see
    benchmarks/mu.py)."""
    rng = np.random.default_rng(6)
    arrays, mats = {}, {}
    for i, blk in enumerate(AB13MD_STRUCTURES):
        mats[i] = random_matrices(rng, blk, 12)
        arrays[f"M{i}"] = mats[i]
        arrays[f"nb{i}"] = np.array([abs(r) for r, c in blk])
        arrays[f"it{i}"] = np.array([1 if r < 0 else 2 for r, c in blk])
    tmp = tmp_path_factory.mktemp("ab13md")
    np.savez(tmp / "in.npz", **arrays)
    subprocess.run([sys.executable, "-c", _AB13MD_SCRIPT, str(tmp / "in.npz"),
                    str(tmp / "out.npz")], check=True, timeout=300)
    out = np.load(tmp / "out.npz")
    return {i: (mats[i], out[f"ab{i}"]) for i in mats}


@pytest.mark.parametrize("i", range(len(AB13MD_STRUCTURES)),
                         ids=[str(b) for b in AB13MD_STRUCTURES])
def test_upper_bound_against_ab13md(i, ab13md_reference):
    """ab13md minimises the same Fan-Tits-Doyle bound (it supports square
    complex full blocks and 1-by-1 real blocks): the two bounds agree to
    1e-6, or ours is lower. Lower happens with real blocks when the
    infimum is only approached as a D-scale goes to zero: ab13md stops at its
    tolerance (100 sqrt(eps)) well before, by up to about 1e-2 here."""
    blk = AB13MD_STRUCTURES[i]
    Ms, ab = ab13md_reference[i]
    res = mussv(Ms, blk)
    # relative difference (ab13md and we both prove mu = 0 on some matrices)
    rel = (res.upper - ab) / np.maximum(ab, 1e-300)
    rel[(ab == 0) & (res.upper == 0)] = 0.0
    assert np.all(rel <= 1e-6), rel
    lower_than_ab = rel < -1e-6
    assert np.all(res.upper[lower_than_ab] >= res.lower[lower_than_ab])
    if not any(r < 0 for r, c in blk):
        assert not np.any(lower_than_ab)        # complex: the same optimum
    check_result(Ms, blk, res)


# ---------------------------------------------------------------------------
# exactness and brute force
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("blk", [[[2, 2], [2, 2]], [[1, 1], [3, 3]], [[1, 1], [1, 1], [2, 2]],
                                 [[1, 2], [2, 1]], [[1, 0], [2, 2]], [[2, 0], [1, 1]],
                                 [[1, 1], [2, 3], [2, 1]]], ids=str)
def test_mu_equals_upper_bound_for_2s_plus_f_at_most_3(blk):
    """Doyle (1982): with S repeated scalar and F full blocks and
    2S + F <= 3, mu equals its D-scaled upper bound; the power iteration
    should find it."""
    rng = np.random.default_rng(7)
    Ms = random_matrices(rng, blk, 10)
    res = mussv(Ms, blk)
    np.testing.assert_allclose(res.lower, res.upper, rtol=1e-6)
    check_result(Ms, blk, res)


def test_one_real_and_one_complex_scalar_against_brute_force():
    """det(I - M diag(dr, dc)) = 0 is solved for dc at every real dr; mu is
    1 / min over dr of max(|dr|, |dc|), found on a dense grid and refined."""
    rng = np.random.default_rng(8)
    for _ in range(8):
        M = crandn(rng, 2, 2)
        m11, m22, det = M[0, 0], M[1, 1], np.linalg.det(M)

        def size(dr):
            return max(abs(dr), abs((1 - m11 * dr) / (m22 - dr * det)))

        grid = np.concatenate([-np.geomspace(1e-3, 1e3, 4001)[::-1], np.geomspace(1e-3, 1e3, 4001)])
        k = int(np.argmin([size(x) for x in grid]))
        ref = scipy.optimize.minimize_scalar(
            size, bracket=(grid[k - 1], grid[k], grid[k + 1]), tol=1e-14).fun
        exact = 1 / ref
        res = mussv(M, [[-1, 0], [1, 1]])
        assert res.lower == pytest.approx(exact, rel=1e-6)
        assert res.upper >= exact * (1 - 1e-9)


def test_two_real_one_complex_scalar_against_brute_force():
    """2-D grid over the real scalars, the complex one solved for (the
    determinant is affine in it), then Nelder-Mead: the lower bound should
    find the global optimum, and the upper bound must stay above it."""
    rng = np.random.default_rng(9)
    g = np.linspace(-3, 3, 181)
    D1, D2 = np.meshgrid(g, g, indexing="ij")
    for _ in range(4):
        M = crandn(rng, 3, 3)

        def dets(d1, d2, dc):
            D = np.zeros(np.shape(d1) + (3, 3), complex)
            D[..., 0, 0], D[..., 1, 1], D[..., 2, 2] = d1, d2, dc
            return np.linalg.det(np.eye(3) - M @ D)

        a = dets(D1, D2, 0.0)
        dc = -a / (dets(D1, D2, 1.0) - a)
        size = np.maximum(np.maximum(np.abs(D1), np.abs(D2)), np.abs(dc))
        k = np.unravel_index(np.argmin(size), size.shape)

        def fun(x):
            a0 = dets(x[0], x[1], 0.0)
            return max(abs(x[0]), abs(x[1]), abs(a0 / (dets(x[0], x[1], 1.0) - a0)))

        ref = scipy.optimize.minimize(fun, [D1[k], D2[k]], method="Nelder-Mead",
                                      options=dict(xatol=1e-12, fatol=1e-14)).fun
        exact = 1 / min(ref, size[k])
        res = mussv(M, [[-1, 0], [-1, 0], [1, 1]])
        assert res.lower == pytest.approx(exact, rel=1e-5)
        assert res.upper >= exact * (1 - 1e-9)
        check_result(M, [[-1, 0], [-1, 0], [1, 1]], res)


@pytest.mark.parametrize("blk", [[[1, 1]] * 4, [[-1, 0], [1, 1], [2, 2]], [[2, 0], [-2, 0], [2, 2]],
                                 [[-2, 0], [1, 3], [2, 1]], [[3, 0], [1, 1]]], ids=str)
def test_every_perturbation_checks_out(blk):
    rng = np.random.default_rng(10)
    Ms = random_matrices(rng, blk, 6)
    res = mussv(Ms, blk)
    check_result(Ms, blk, res)
    assert np.all(res.lower > 0)     # these structures all have complex blocks


# ---------------------------------------------------------------------------
# invariances
# ---------------------------------------------------------------------------

def random_commuting_scales(rng, blk):
    """(dl, dr) commuting with the structure: d I on full blocks, any
    invertible matrix on repeated scalar blocks."""
    left, right = [], []
    for r, c in blk:
        if c == 0:
            k = abs(r)
            D = crandn(rng, k, k) + 2 * np.eye(k)
            left.append(D)
            right.append(D)
        else:
            d = np.exp(rng.standard_normal())
            left.append(d * np.eye(c))
            right.append(d * np.eye(r))
    from scipy.linalg import block_diag
    return block_diag(*left), block_diag(*right)


def random_structured_unitary(rng, blk):
    """Left unitary U with det(I - U M Delta) = det(I - M Delta' ): unitary
    c-by-c blocks on full blocks, e^{j theta} I on complex scalars, +-I on
    real ones."""
    from scipy.linalg import block_diag
    parts = []
    for r, c in blk:
        if c == 0:
            k = abs(r)
            s = rng.choice([-1.0, 1.0]) if r < 0 else np.exp(2j * np.pi * rng.random())
            parts.append(s * np.eye(k))
        else:
            Q, _ = np.linalg.qr(crandn(rng, c, c))
            parts.append(Q)
    return block_diag(*parts)


@pytest.mark.parametrize("blk", [[[1, 1], [1, 1], [2, 2]], [[1, 1]] * 4,
                                 [[2, 0], [1, 2], [1, 1]], [[-1, 0], [1, 1], [2, 2]]], ids=str)
def test_invariances(blk):
    rng = np.random.default_rng(11)
    M = random_matrices(rng, blk, 1)[0]
    base = mussv(M, blk)
    # mu(alpha M) = |alpha| mu(M): any complex alpha for complex structures,
    # a real one with real blocks (a complex alpha rotates M against the
    # real perturbations: mu and its bounds change, ab13md's too)
    alpha = -1.7 if any(r < 0 for r, c in blk) else 0.3 - 1.7j
    scaled = mussv(alpha * M, blk)
    assert scaled.upper == pytest.approx(abs(alpha) * base.upper, rel=1e-7)
    assert scaled.lower == pytest.approx(abs(alpha) * base.lower, rel=1e-7)
    # mu(dl M dr^-1) = mu(M) for scales that commute with the structure
    dl, dr = random_commuting_scales(rng, blk)
    similar = mussv(dl @ M @ np.linalg.inv(dr), blk)
    assert similar.upper == pytest.approx(base.upper, rel=1e-6)
    # mu(U M) = mu(M) for a structured unitary U
    U = random_structured_unitary(rng, blk)
    rotated = mussv(U @ M, blk)
    assert rotated.upper == pytest.approx(base.upper, rel=1e-6)
    for res in (similar, rotated):
        # the lower bounds bracket the same mu
        assert res.lower <= base.upper * (1 + 1e-8)
        assert base.lower <= res.upper * (1 + 1e-8)
    if blk == [[1, 1], [1, 1], [2, 2]]:     # exact: lower = upper for all
        assert similar.lower == pytest.approx(base.upper, rel=1e-6)
        assert rotated.lower == pytest.approx(base.upper, rel=1e-6)


# ---------------------------------------------------------------------------
# LTI input
# ---------------------------------------------------------------------------

def test_lti_input_matches_the_stacked_frequency_response():
    rng = np.random.default_rng(12)
    sys = random_stable_ss(rng, 5, 3, 3, d_scale=0.2)
    omega = np.logspace(-1, 1, 9)
    blk = [[1, 1], [2, 2]]
    res = mussv(sys, blk, omega)
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    stack = np.array([C @ np.linalg.solve(1j * w * np.eye(5) - A, B) + D for w in omega])
    ref = mussv(stack, blk)
    np.testing.assert_allclose(res.upper, ref.upper, rtol=1e-10)
    np.testing.assert_allclose(res.lower, ref.lower, rtol=1e-10)
    np.testing.assert_allclose(res.omega, omega)
    assert ref.omega is None
    assert res.dl.shape == (9, 3, 3) and res.delta.shape == (9, 3, 3)
    check_result(stack, blk, res)
    # the same through a TransferFunction and a FrequencyResponseData
    tf = control.ss2tf(control.ss(sys.A, sys.B[:, :1], sys.C[:1], sys.D[:1, :1]))
    r_tf = mussv(tf, [[1, 1]], omega)
    np.testing.assert_allclose(r_tf.upper, np.abs(stack[:, 0, 0]), rtol=1e-9)
    frd = control.frd(sys, omega)
    r_frd = mussv(frd, blk)
    np.testing.assert_allclose(r_frd.upper, ref.upper, rtol=1e-10)
    np.testing.assert_allclose(r_frd.omega, omega)
    # a stack with its frequencies as labels
    np.testing.assert_allclose(mussv(stack, blk, omega=omega).omega, omega)


def test_discrete_time_and_order_of_the_grid():
    rng = np.random.default_rng(14)
    sysd = control.c2d(random_stable_ss(rng, 4, 3, 3, d_scale=0.2), 0.05)
    omega = np.logspace(-1, 1.5, 12)
    blk = [[1, 1], [1, 1], [1, 1]]
    # mussv is for continuous-time systems (as sigma and the norms): a
    # discrete-time one is refused with their sentence
    with pytest.raises(ValueError, match="M is a discrete-time system"):
        mussv(sysd, blk, omega)
    # its response as a stack, from python-control at z = exp(j omega dt)
    ref = np.moveaxis(sysd.frequency_response(omega, squeeze=False).frdata, -1, 0)
    res = mussv(ref, blk)
    # the warm start runs along the grid; the bounds do not depend on it
    back = mussv(ref[::-1], blk)
    np.testing.assert_allclose(back.upper[::-1], res.upper, rtol=1e-9)
    np.testing.assert_allclose(back.lower[::-1], res.lower, rtol=1e-6)


def test_second_derivatives_match_finite_differences():
    """The Newton steps rest on exact first and second derivatives of the
    largest eigenvalue of (*) with respect to the scale parameters."""
    rng = np.random.default_rng(15)
    for blk in ([[1, 1], [2, 0], [-2, 0], [2, 2]], [[1, 2], [-1, 0], [2, 1]]):
        st = mu_module._Structure(blk)
        K = st.K
        Mp = st.pad(crandn(rng, st.nrows, st.ncols))
        P = st.directions(0)
        p = P.pd + P.pg
        E, Ei, Gt = mu_module._move(np.eye(K, dtype=complex), np.eye(K, dtype=complex),
                                    np.zeros((K, K), complex), 0.3 * rng.standard_normal(p), P)

        def f(theta):
            En, Ein, Gn = mu_module._move(E, Ei, Gt, theta, P)
            return np.linalg.eigvalsh(mu_module._hmat(En @ Mp @ Ein, Gn))[-1]

        Mt = E @ Mp @ Ei
        lam, X = mu_module._eig_desc(mu_module._hmat(Mt, Gt))
        Y, S = mu_module._derivatives(Mt, Gt, X, 1, P)
        grad = np.real(Y[:, 0, 0])
        R = Y[:, 0, 1:]
        hess = S[0] + 2 * np.real(np.einsum("kj,j,lj->kl", R, 1 / (lam[0] - lam[1:]), R.conj()))
        h = 1e-4
        I = np.eye(p)
        g_fd = np.array([(f(h * e) - f(-h * e)) / (2 * h) for e in I])
        H_fd = np.array([[(f(h * (a + b)) - f(h * (a - b)) - f(h * (b - a)) + f(-h * (a + b)))
                          / (4 * h * h) for b in I] for a in I])
        np.testing.assert_allclose(grad, g_fd, atol=1e-7 * np.abs(grad).max())
        np.testing.assert_allclose(hess, H_fd, atol=1e-5 * np.abs(hess).max())


DIAGONAL_STRUCTURES = [[[-1, 0], [-1, 0], [2, 2]], [[1, 1], [-1, 0], [2, 2]],
                       [[-1, 0], [-1, 0], [1, 1], [1, 1], [4, 4]], [[1, 1], [1, 1], [2, 2]],
                       [[1, 2], [-1, 0], [2, 1]]]


@pytest.mark.parametrize("blk", DIAGONAL_STRUCTURES, ids=str)
def test_diagonal_scale_derivatives(blk):
    """With only full blocks and 1-by-1 scalars the optimiser keeps the
    scales as vectors and forms the derivatives in closed form
    (_DiagonalScales): they must equal those of the general code (checked
    against finite differences above) for every reference block and several
    active eigenvalues, and the gradient and Hessian of lambda_max must match
    finite differences of the vector code itself."""
    rng = np.random.default_rng(16)
    st = mu_module._Structure(blk)
    K = st.K
    Mp = st.pad(crandn(rng, st.nrows, st.ncols))
    diag_sc, gen_sc = mu_module._DiagonalScales(st), mu_module._GeneralScales(st)
    real = st.kinds[st.block_of] == "real"
    e = np.exp(0.5 * rng.standard_normal(K))
    g = np.where(real, rng.standard_normal(K), 0.0) if st.pg else None
    state = (e, g)
    gstate = (np.diag(e).astype(complex), np.diag(1 / e).astype(complex),
              None if g is None else np.diag(g).astype(complex))
    Mt, lam, X = diag_sc.evaluate(Mp, state)
    Mt2, lam2, _ = gen_sc.evaluate(Mp, gstate)
    np.testing.assert_allclose(Mt, Mt2, rtol=1e-14, atol=1e-15 * np.abs(Mt).max())
    np.testing.assert_allclose(lam, lam2, rtol=1e-12, atol=1e-13 * lam[0])
    for ref in range(len(st.blocks)):
        P = st.directions(ref)
        for nq in (1, 2, 3):
            wq = rng.random(nq)
            Y1, S1 = diag_sc.derivatives(Mt, state, X, wq, P)
            Y2, S2 = gen_sc.derivatives(Mt, gstate, X, wq, P)
            np.testing.assert_allclose(Y1, Y2, rtol=0, atol=1e-12 * np.abs(Y2).max())
            np.testing.assert_allclose(S1, S2, rtol=0, atol=1e-12 * np.abs(S2).max())
    # finite differences of lambda_max along the vector code's own moves
    P = st.directions(0)
    p = P.pd + P.pg

    def f(theta):
        return diag_sc.evaluate(Mp, diag_sc.move(state, theta, P))[1][0]

    Y, S = diag_sc.derivatives(Mt, state, X, np.ones(1), P)
    grad = np.real(Y[:, 0, 0])
    R = Y[:, 0, 1:]
    hess = S + 2 * np.real(np.einsum("kj,j,lj->kl", R, 1 / (lam[0] - lam[1:]), R.conj()))
    h, I = 1e-4, np.eye(p)
    g_fd = np.array([(f(h * a) - f(-h * a)) / (2 * h) for a in I])
    H_fd = np.array([[(f(h * (a + b)) - f(h * (a - b)) - f(h * (b - a)) + f(-h * (a + b)))
                      / (4 * h * h) for b in I] for a in I])
    np.testing.assert_allclose(grad, g_fd, atol=1e-7 * np.abs(grad).max())
    np.testing.assert_allclose(hess, H_fd, atol=1e-5 * np.abs(hess).max())


def seeded_frequency_response(n, nfreq, seed, states=8):
    """The frequency responses of benchmarks/mu.py: a seeded random stable
    system with n inputs and outputs on omega = logspace(-2, 2, nfreq)."""
    # the same draws as benchmarks/mu.py's inline generator (A, B, C, 0.3 D)
    sys_ = random_stable_ss(seed, states, n, n, d_scale=0.3)
    return freqresp(sys_, np.logspace(-2, 2, nfreq))


def ab13md_on_stack(tmp_path, stack, blk):
    """slycot.ab13md (cold start) at every matrix, in a subprocess (the
    caller takes the ``slycot`` fixture)."""
    np.savez(tmp_path / "in.npz", M0=stack, nb0=np.array([abs(r) for r, c in blk]),
             it0=np.array([1 if r < 0 else 2 for r, c in blk]))
    subprocess.run([sys.executable, "-c", _AB13MD_SCRIPT, str(tmp_path / "in.npz"),
                    str(tmp_path / "out.npz")], check=True, timeout=300)
    return np.load(tmp_path / "out.npz")["ab0"]


@pytest.mark.parametrize("n, blk, seed", [(4, [[1, 1], [1, 1], [2, 2]], 0),
                                          (4, [[-1, 0], [-1, 0], [2, 2]], 3),
                                          (8, [[-1, 0], [-1, 0], [1, 1], [1, 1], [4, 4]], 8)],
                         ids=["complex 4x4", "mixed 4x4", "mixed 8x8"])
def test_upper_bound_along_a_frequency_grid_against_ab13md(n, blk, seed, tmp_path, slycot):
    """The rows of benchmarks/mu.py (61 frequencies, where the warm starts
    and their extrapolation along the grid are used): never above ab13md
    beyond rounding, and for the complex structure equal to it (to 1e-10,
    where ab13md stops; with real blocks ours is often lower, as ab13md
    stops at its tolerance on a slow approach); the matrix
    of (*) at the returned scales stays within the conditioning limit, so
    that the computed bound is accurate to about 1e-9 or better."""
    stack = seeded_frequency_response(n, 61, seed)
    ab = ab13md_on_stack(tmp_path, stack, blk)
    res = mussv(stack, blk)
    rel = (res.upper - ab) / ab
    assert np.all(rel <= 1e-13), rel.max()
    if not any(r < 0 for r, c in blk):
        assert np.all(rel >= -1e-10)        # the same optimum (to ab13md's accuracy)
    Mt = res.dl @ stack @ np.linalg.inv(res.dr)
    GM = res.g @ Mt
    H = Mt.conj().transpose(0, 2, 1) @ Mt + 1j * (GM - GM.conj().transpose(0, 2, 1))
    cond = np.linalg.norm(H, 2, axis=(1, 2)) / res.upper ** 2
    assert np.all(cond <= 1e7)
    check_result(stack, blk, res)


def test_result_shapes_for_a_single_matrix_and_non_square_blocks():
    rng = np.random.default_rng(13)
    blk = [[1, 2], [2, 0], [3, 1]]            # Delta is 6-by-5, M is 5-by-6
    M = random_matrices(rng, blk, 1)[0]
    assert M.shape == (5, 6)
    res = mussv(M, blk)
    assert isinstance(res, MuResult)
    assert isinstance(res.upper, float) and isinstance(res.lower, float)
    assert res.dl.shape == (5, 5) and res.dr.shape == (6, 6)
    assert res.delta.shape == (6, 5) and res.omega is None
    check_result(M, blk, res)
    with pytest.raises(AttributeError):
        res.upper = 0.0                      # frozen


def test_zero_matrix():
    res = mussv(np.zeros((3, 3)), [[1, 1], [-1, 0], [1, 0]])
    assert res.upper == 0.0 and res.lower == 0.0
    assert np.all(res.delta == 0)


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("blk, exc, match", [
    ([1, 2, 3], ValueError, r"blk has shape \(3,\) but should be \(nblocks, 2\)"),
    ([[1, 1, 1]], ValueError, r"blk has shape \(1, 3\)"),
    (np.zeros((0, 2)), ValueError, r"blk has shape \(0, 2\)"),
    ([[1.5, 1]], ValueError, r"blk must hold integers, but rows \[\[1.5, 1.0\]\]"),
    ([[0, 1]], ValueError, r"Row 0 of parameter blk is \[0, 1\], which is not a block"),
    ([[1, 1], [-1, 2]], ValueError, r"Row 1 of parameter blk is \[-1, 2\]"),
    ([[2, -1]], ValueError, r"Row 0 of parameter blk is \[2, -1\]"),
    ("[1 1]", TypeError, r"blk should be an integer array with two columns"),
    ([[np.nan, 1]], ValueError, r"blk must hold finite real integers"),
])
def test_bad_blk(blk, exc, match):
    with pytest.raises(exc, match=match):
        mussv(np.eye(2), blk)


def test_size_mismatch_names_the_dimension():
    with pytest.raises(ValueError, match=r"M is 3-by-3: it has 3 rows but blk needs 4 "
                                         r"\(the sum of the column sizes c"):
        mussv(np.eye(3), [[1, 1], [3, 3]])
    with pytest.raises(ValueError, match=r"3 columns but blk needs 2 \(the sum of the row sizes r"):
        mussv(np.ones((3, 3)), [[1, 2], [1, 1]])
    with pytest.raises(ValueError, match=r"Delta is 2-by-3 and the matrix must be 3-by-2"):
        mussv(np.ones((3, 3)), [[1, 2], [1, 1]])


def test_bad_M_and_omega():
    sys = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ValueError, match="omega is required when M is an LTI system"):
        mussv(sys, [[1, 1]])
    with pytest.raises(ValueError, match="omega is required"):
        mussv(control.tf([1], [1, 1]), [[1, 1]])
    with pytest.raises(ValueError, match="M contains NaN or infinite entries in matrix 1"):
        mussv(np.array([np.eye(2), [[np.nan, 0], [0, 1]]]), [[1, 1], [1, 1]])
    integrator = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ValueError, match=r"infinite entries at omega = 0.0 rad/s"):
        mussv(integrator, [[1, 1]], [0.0, 1.0])
    with pytest.raises(ValueError, match="M has NaN or infinite entries in its A matrix"):
        mussv(control.ss([[np.nan]], [[1.0]], [[1.0]], [[0.0]]), [[1, 1]], [1.0])
    with pytest.raises(ValueError, match="NaN or infinite coefficients in its transfer"):
        mussv(control.tf([np.inf], [1, 1]), [[1, 1]], [1.0])
    with pytest.raises(ValueError, match="omega should hold frequencies >= 0"):
        mussv(sys, [[1, 1]], [-1.0, 1.0])
    with pytest.raises(ValueError, match="omega should hold finite frequencies"):
        mussv(sys, [[1, 1]], [np.nan])
    with pytest.raises(TypeError, match="M should be a matrix"):
        mussv("M", [[1, 1]])
    with pytest.raises(ValueError, match=r"M has shape \(1, 1, 1, 1\)"):
        mussv(np.ones((1, 1, 1, 1)), [[1, 1]])
    with pytest.raises(ValueError, match="omega has 3 entries but M is a stack of 2"):
        mussv(np.ones((2, 1, 1)), [[1, 1]], omega=[1, 2, 3])
    frd = control.frd(sys, [1.0, 2.0])
    with pytest.raises(ValueError, match="evaluated at its own frequencies"):
        mussv(frd, [[1, 1]], omega=[1.0, 3.0])


# ---------------------------------------------------------------------------
# the library does not use slycot; the docstring examples run
# ---------------------------------------------------------------------------

def test_docstring_examples():
    failures, tried = doctest.testmod(mu_module, verbose=False)
    assert tried > 0 and failures == 0


def test_upper_bound_only():
    # lower=False skips the lower bound (for callers that need the upper
    # bound only, e.g. robustness' real stability margin): the same upper
    # bound and scales, computed by the same code, no lower bound
    rng = np.random.default_rng(44)
    blk = [[-1, 0], [-1, 0], [1, 1]]
    M = crandn(rng, 12, 3, 3)
    full, only = mussv(M, blk), mussv(M, blk, lower=False)
    np.testing.assert_array_equal(only.upper, full.upper)
    np.testing.assert_array_equal(only.dl, full.dl)
    np.testing.assert_array_equal(only.g, full.g)
    assert np.all(np.isnan(only.lower)) and only.delta is None
    one = mussv(M[0], blk, lower=False)
    assert one.upper == full.upper[0] and np.isnan(one.lower)
    with pytest.raises(TypeError, match="Parameter lower should be True or False"):
        mussv(M, blk, lower=1)


@pytest.mark.parametrize("blk", [[[-1, 0], [-1, 0], [2, 2]], [[-1, 0], [1, 1], [1, 1]],
                                 [[-2, 0], [-1, 0], [2, 2]],
                                 [[-1, 0], [-1, 0], [-1, 0], [-1, 0], [1, 1]]], ids=str)
def test_batched_nelder_mead_is_scipys(blk):
    """The mixed lower bound polishes all frequencies in lockstep
    (_nelder_mead_batch): each problem must end exactly where
    scipy.optimize.minimize(method="Nelder-Mead") ends with the same
    simplex, budget and tolerances, including problems that share a matrix."""
    rng = np.random.default_rng(41)
    st = mu_module._Structure(blk)
    nc = int(np.sum(st.kinds[st.block_of] != "real"))
    nr = int(np.sum(st.kinds == "real"))
    Mp = st.pad(crandn(rng, 6, st.nrows, st.ncols))
    ms = mu_module._MixedStack(Mp, st, np.broadcast_to(np.eye(nc), (6, nc, nc)))
    idx = np.array([0, 1, 2, 3, 4, 5, 0, 3])
    x0 = (rng.uniform(-1, 1, (idx.size, nr))
          / np.linalg.norm(Mp[idx], ord=2, axis=(1, 2))[:, None])
    got = mu_module._nelder_mead_batch(ms, idx, x0)
    for p, n in enumerate(idx):
        def f(x):
            return -ms.values(np.array([n]), x[None])[0]
        scale = np.max(np.abs(x0[p]))
        simplex = np.vstack([x0[p], x0[p] + mu_module._NM_SIMPLEX * scale * np.eye(nr)])
        res = scipy.optimize.minimize(f, x0[p], method="Nelder-Mead", options=dict(
            initial_simplex=simplex, maxfev=mu_module._NM_FEV_PER_DIM * (nr + 1),
            xatol=mu_module._NM_XATOL * scale, fatol=mu_module._NM_FATOL * -f(x0[p])))
        np.testing.assert_array_equal(got[p], res.x if -res.fun >= -f(x0[p]) else x0[p])


def test_batched_mixed_search_equals_the_sequential_one(monkeypatch):
    """_mixed_lower_batch runs every frequency at once, then reruns the
    frequencies whose warm start x_prev (the previous frequency's accepted
    solution) it got wrong: the result must be that of running the
    frequencies one after the other, each from the true x_prev. The case
    (four real scalars along a frequency grid) needs several reruns."""
    rng = np.random.default_rng(400)
    A = rng.standard_normal((8, 8))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(8)
    B, C = rng.standard_normal((8, 5)), rng.standard_normal((5, 8))
    D = 0.3 * rng.standard_normal((5, 5))
    s = 1j * np.logspace(-2, 2, 10)
    G = C @ np.linalg.solve(s[:, None, None] * np.eye(8) - A, B) + D
    blk = [[-1, 0]] * 4 + [[1, 1]]
    seen, runs = [], []
    batch, run = mu_module._mixed_lower_batch, mu_module._MixedSearch.run

    def spy_batch(*args):
        seen.append((args, batch(*args)))
        return seen[-1][1]

    def spy_run(self, rows, xprev_of):
        runs.append(len(rows))
        return run(self, rows, xprev_of)

    monkeypatch.setattr(mu_module, "_mixed_lower_batch", spy_batch)
    monkeypatch.setattr(mu_module._MixedSearch, "run", spy_run)
    mussv(G, blk)
    ((args, got),) = seen
    assert len(runs) > 1                        # the first pass and reruns
    search = mu_module._MixedSearch(*args)
    x_prev = None
    for n in search.todo:
        want = run(search, [n], {n: x_prev})[n][0]
        assert want[0] == got[n][0] and np.array_equal(want[2], got[n][2]), n
        if search.accepted(n, want):
            x_prev = want[2]
