"""Tests of the 4DOF theory of thesis chapter 3 (fourdof_edu.fourdof).

Every frequency response is evaluated here with plain numpy
(C (jwI - A)^{-1} B + D), and the thesis formulas (3.3.1, Tables 1 and 2) are
evaluated point by point from the responses of G, K and C, so the
state-space algebra of the library is checked against an independent
computation.
"""

import numpy as np
import pytest
import control

from conftest import random_stable_ss
from fourdof_edu import WellPosednessError
from fourdof_edu.fourdof import (FourDOF, standard_problem, c_from_k, k_from_c,
                                 closed_loop_maps, is_stabilising)

OMEGA = np.concatenate([[0.0], np.logspace(-2, 3, 40)])
SIZES = [(1, 1, 1, 1), (2, 2, 3, 2), (2, 3, 1, 2)]   # (n_r, n_y, n_a, n_u)


# ---------------------------------------------------------------- helpers

def fr(sys, omega=OMEGA):
    """Independent frequency response, shape (N, p, m)."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
                     if n else D.astype(complex) for w in omega])


def close(X, Y, tol=1e-9):
    X, Y = np.asarray(X), np.asarray(Y)
    assert X.shape == Y.shape
    err = np.abs(X - Y).max()
    assert err <= tol * max(1.0, np.abs(Y).max()), err


def setup(seed, sizes):
    """Random stable G and C, and K = k_from_c(C, G)."""
    n_r, n_y, n_a, n_u = sizes
    rng = np.random.default_rng(seed)
    G = random_stable_ss(rng, 3, n_y, n_u, d_scale=0.3, random_margin=True)
    C = FourDOF(random_stable_ss(rng, 3, n_a + n_u, n_r + n_y, d_scale=0.3, random_margin=True), n_r, n_y, n_a, n_u)
    return rng, G, C, k_from_c(C, G)


def blocks(sys4, omega=OMEGA):
    """Frequency responses of the four blocks of a FourDOF."""
    R = fr(sys4.K, omega)
    a, r = sys4.n_a, sys4.n_r
    return R[:, :a, :r], R[:, :a, r:], R[:, a:, :r], R[:, a:, r:]


def inv(X):
    return np.linalg.inv(X)


def eye(n):
    return np.eye(n)[None, :, :]


def hand_closed_loop_A(G, K):
    """Closed-loop A matrix of G with u = K22 y (positive feedback), by hand."""
    n_y, n_u = G.noutputs, G.ninputs
    Ak, Bk, Ck, Dk = K.K.A, K.K.B[:, K.n_r:], K.K.C[K.n_a:, :], K.K.D[K.n_a:, K.n_r:]
    M = inv(np.eye(n_u) - Dk @ G.D)
    # u = M (Dk Cg xg + Ck xk), y = Cg xg + Dg u
    Ux, Uk = M @ Dk @ G.C, M @ Ck
    return np.block([[G.A + G.B @ Ux, G.B @ Uk],
                     [Bk @ (G.C + G.D @ Ux), Ak + Bk @ G.D @ Uk]])


def nominal(G, K):
    """Thesis 3.3.2 quantities from frequency responses."""
    Gj = fr(G)
    K11, K12, K21, K22 = blocks(K)
    So = inv(eye(G.noutputs) - Gj @ K22)
    Si = inv(eye(G.ninputs) - K22 @ Gj)
    return dict(G=Gj, K11=K11, K12=K12, K21=K21, K22=K22, So=So, Si=Si,
                Ho=-Gj @ K22 @ So, Hi=-K22 @ Gj @ Si)


def maps_fr(G, K):
    return {k: fr(v) for k, v in closed_loop_maps(G, K).items()}


# ---------------------------------------------------------------- 3.3.1

@pytest.mark.parametrize("sizes", SIZES)
@pytest.mark.parametrize("seed", [0, 1])
def test_k_from_c_matches_formula_and_roundtrips(seed, sizes):
    n_r, n_y, n_a, n_u = sizes
    rng, G, C, K = setup(seed, sizes)
    Gj = fr(G)
    C11, C12, C21, C22 = blocks(C)
    Iu, Iy = eye(n_u), eye(n_y)
    # the K of 3.3.1 from C, point by point
    close(blocks(K)[0], C11 - C12 @ Gj @ inv(Iu + C22 @ Gj) @ C21)
    close(blocks(K)[1], C12 @ inv(Iy + Gj @ C22))
    close(blocks(K)[2], inv(Iu + C22 @ Gj) @ C21)
    close(blocks(K)[3], inv(Iu + C22 @ Gj) @ C22)
    # and the C of 3.3.1 from K
    C2 = c_from_k(K, G)
    K11, K12, K21, K22 = blocks(K)
    So, Si = inv(Iy - Gj @ K22), inv(Iu - K22 @ Gj)
    close(blocks(C2)[0], K11 + K12 @ So @ Gj @ K21)
    close(blocks(C2)[1], K12 @ So)
    close(blocks(C2)[2], Si @ K21)
    close(blocks(C2)[3], Si @ K22)
    # C -> K -> C and K -> C -> K are the identity
    close(fr(C2.K), fr(C.K))
    K2 = k_from_c(C2, G)
    close(fr(K2.K), fr(K.K))
    assert (K2.n_r, K2.n_y, K2.n_a, K2.n_u) == sizes


def test_statespace_arguments_take_sizes_from_the_plant():
    _, G, C, K = setup(3, (2, 2, 3, 2))
    C_from_ss = c_from_k(K.K, G)
    assert (C_from_ss.n_r, C_from_ss.n_a) == (2, 3)
    close(fr(C_from_ss.K), fr(C.K))
    close(fr(k_from_c(C.K, G).K), fr(K.K))


# ---------------------------------------------------------------- stability

@pytest.mark.parametrize("sizes", SIZES)
def test_every_stable_c_gives_a_stabilising_k(sizes):
    for seed in range(4):
        _, G, C, K = setup(10 + seed, sizes)
        assert np.linalg.eigvals(hand_closed_loop_A(G, K)).real.max() < 0
        assert is_stabilising(G, K)
        assert c_from_k(K, G).K.poles().real.max() < 0


def test_c_is_stable_exactly_when_k_stabilises():
    rng = np.random.default_rng(7)
    outcomes = []
    for trial in range(30):
        G = random_stable_ss(rng, 3, 2, 2, d_scale=0.3, random_margin=True)
        K = FourDOF(control.ss(random_stable_ss(rng, 2, 3, 3, d_scale=0.3, random_margin=True).A,
                               rng.standard_normal((2, 3)),
                               rng.standard_normal((3, 2)),
                               (0.5 + 2 * trial / 30) * rng.standard_normal((3, 3))),
                    1, 2, 1, 2)
        stable = np.linalg.eigvals(hand_closed_loop_A(G, K)).real.max() < 0
        C = c_from_k(K, G)
        assert (C.K.poles().real.max() < 0) == stable
        assert is_stabilising(G, K) == stable
        outcomes.append(stable)
    assert any(outcomes) and not all(outcomes)


def test_positive_feedback_beyond_unit_loop_gain_is_unstable():
    # u = k y with G(0) = 1: positive feedback destabilises for k > 1
    G = control.ss(-1.0, 1.0, 1.0, 0.0)
    for k, stable in ((0.5, True), (-5.0, True), (1.5, False)):
        K = FourDOF(np.array([[0.0, 1.0], [0.0, k]]), 1, 1, 1, 1)
        assert is_stabilising(G, K) == stable
        assert (c_from_k(K, G).K.poles().real.max() < 0) == stable
        assert np.isclose(c_from_k(K, G).K.poles().real.max(), k - 1.0)


# ---------------------------------------------------------------- Table 1

@pytest.mark.parametrize("sizes", SIZES)
@pytest.mark.parametrize("seed", [20, 21])
def test_table1_k_form_c_form_and_closed_loop_agree(seed, sizes):
    n_r, n_y, n_a, n_u = sizes
    _, G, C, K = setup(seed, sizes)
    q = nominal(G, K)
    Gj, K11, K12, K21, K22, So, Si = (q[k] for k in
                                      ("G", "K11", "K12", "K21", "K22", "So", "Si"))
    C11, C12, C21, C22 = blocks(C)
    T = maps_fr(G, K)
    Iy, Iu = eye(n_y), eye(n_u)
    table = {   # name: (K-form, C-form)
        "T_yr": (So @ Gj @ K21, Gj @ C21),
        "T_yn_o": (-q["Ho"], Gj @ C22),
        "T_yn_i": (So @ Gj, Gj @ (C22 @ Gj + Iu)),
        "T_yw": (So, Gj @ C22 + Iy),
        "T_ar": (K11 + K12 @ (So @ Gj) @ K21, C11),
        "T_an_i": (K12 @ Gj @ Si, C12 @ Gj),
        "T_an_o": (K12 @ So, C12),
        "T_aw": (K12 @ So, C12),
        # u is the plant input u_c + n_i (module docstring)
        "T_ur": (Si @ K21, C21),
        "T_un_i": (Si, Iu + C22 @ Gj),
        "T_un_o": (Si @ K22, C22),
        "T_uw": (K22 @ So, C22),
    }
    for name, (kform, cform) in table.items():
        close(kform, cform)
        close(T[name], kform)
    close(T["T_yn_i"], Gj @ Si)                     # both K-forms of T_yn_i
    close(q["Ho"] + So, np.broadcast_to(Iy, So.shape))
    close(q["Hi"] + Si, np.broadcast_to(Iu, Si.shape))
    assert set(T) == set(table) | {"T_af_i", "T_af_o"}


@pytest.mark.parametrize("seed", [30, 31, 32])
def test_identities_of_332(seed):
    _, G, C, K = setup(seed, (2, 3, 2, 2))
    T = maps_fr(G, K)
    close(T["T_af_o"], T["T_an_o"])
    close(T["T_an_o"], T["T_aw"])
    close(T["T_af_i"], T["T_an_i"])
    close(T["T_af_i"], T["T_af_o"] @ fr(G))


def test_rhp_zero_of_plant_is_in_t_af_i():
    # G = (1 - s) / (s + 1)^2 has a zero at s = 1 that T_af_i = C12 G keeps
    G = control.ss(control.tf([-1, 1], [1, 2, 1]))
    rng = np.random.default_rng(40)
    C = FourDOF(random_stable_ss(rng, 2, 2, 2, d_scale=0.3, random_margin=True), 1, 1, 1, 1)
    T = closed_loop_maps(G, k_from_c(C, G))["T_af_i"]
    assert abs(fr(T, [-1j])[0, 0, 0]) < 1e-9            # s = jw = 1
    assert abs(fr(T, [-0.5j])[0, 0, 0]) > 1e-3


# ---------------------------------------------------------------- Table 2

def perturbed(G, Delta, kind):
    A, B, C, D = G.A, G.B, G.C, G.D
    I = np.eye(Delta.shape[0])
    M = {"G(I+D)": I + Delta, "G(I+D)^-1": inv(I + Delta),
         "(I+D)G": I + Delta, "(I+D)^-1G": inv(I + Delta)}[kind]
    if kind.startswith("G"):
        return control.ss(A, B @ M, C, D @ M)
    return control.ss(A, B, M @ C, M @ D)


@pytest.mark.parametrize("seed", [50, 51])
def test_table2_perturbed_maps(seed):
    sizes = (2, 2, 2, 3)
    rng, G, C, K = setup(seed, sizes)
    q = nominal(G, K)
    T = maps_fr(G, K)
    So, Si, Ho, Hi = q["So"], q["Si"], q["Ho"], q["Hi"]
    Di = rng.standard_normal((3, 3))
    Di *= 0.2 / np.linalg.norm(Di, 2)
    Do = rng.standard_normal((2, 2))
    Do *= 0.2 / np.linalg.norm(Do, 2)
    Iu, Iy = eye(3), eye(2)

    Tp = maps_fr(perturbed(G, Di, "G(I+D)"), K)
    for oi in ("un_i", "un_o", "uw", "ur"):
        close(Tp["T_" + oi], inv(Iu + Hi @ Di) @ T["T_" + oi])

    Tp = maps_fr(perturbed(G, Di, "G(I+D)^-1"), K)
    for oi in ("an_i", "yn_i"):
        close(Tp["T_" + oi], T["T_" + oi] @ inv(Iu + Di @ Si))
    close(Tp["T_ar"], T["T_ar"] - T["T_an_i"] @ inv(Iu + Di @ Si) @ Di @ T["T_ur"])

    Tp = maps_fr(perturbed(G, Do, "(I+D)G"), K)
    for oi in ("yw", "un_o", "uw", "an_o", "aw"):
        close(Tp["T_" + oi], T["T_" + oi] @ inv(Iy + Do @ Ho))

    Tp = maps_fr(perturbed(G, Do, "(I+D)^-1G"), K)
    for oi in ("yn_o", "yn_i", "yr"):
        close(Tp["T_" + oi], inv(Iy + So @ Do) @ T["T_" + oi])
    close(Tp["T_ar"], T["T_ar"] - T["T_an_o"] @ Do @ inv(Iy + So @ Do) @ T["T_yr"])


def test_table2_inverse_rows_need_the_inverse_perturbation():
    # The an_i, yn_i, ar rows are for G(I + Delta)^{-1}. Applied to
    # G(I + Delta) they are wrong already at first order in Delta (error
    # halves with Delta), since G(I + Delta) = G(I - Delta)^{-1} + O(Delta^2):
    # with the sign of Delta flipped the error is second order (quarters).
    rng, G, C, K = setup(60, (1, 2, 1, 2))
    T = maps_fr(G, K)
    Si = nominal(G, K)["Si"]
    D0 = rng.standard_normal((2, 2))
    wrong, flipped = [], []
    for eps in (1e-2, 5e-3):
        D = eps * D0 / np.linalg.norm(D0, 2)
        Tp = maps_fr(perturbed(G, D, "G(I+D)"), K)["T_yn_i"]
        wrong.append(np.abs(Tp - T["T_yn_i"] @ inv(eye(2) + D @ Si)).max())
        flipped.append(np.abs(Tp - T["T_yn_i"] @ inv(eye(2) - D @ Si)).max())
    assert 1.8 < wrong[0] / wrong[1] < 2.2
    assert 3.5 < flipped[0] / flipped[1] < 4.5


# ---------------------------------------------------------------- 2DOF

def test_is_2dof():
    rng, G, C, K = setup(70, (2, 2, 2, 2))
    assert not K.is_2dof
    assert not C.is_2dof
    # C11 = C12 = 0 gives K11 = K12 = 0 (3.3.1)
    Cs = C.K
    C2 = FourDOF(control.ss(Cs.A, Cs.B, np.vstack([0 * Cs.C[:2], Cs.C[2:]]),
                            np.vstack([0 * Cs.D[:2], Cs.D[2:]])), 2, 2, 2, 2)
    assert C2.is_2dof
    K2 = k_from_c(C2, G)
    assert K2.is_2dof
    close(fr(K2.K11), np.zeros_like(fr(K2.K11)))
    # an alarm row that reads only an uncontrollable state is zero as a map
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])   # state 2 not driven
    Cm = np.array([[0.0, 5.0], [1.0, 0.0]])            # a reads state 2 only
    assert FourDOF(control.ss(A, B, Cm, np.zeros((2, 3))), 1, 2, 1, 1).is_2dof
    # a tiny but nonzero K12 is not a 2DOF controller
    Dm = np.zeros((2, 3))
    Dm[0, 1] = 1e-6
    assert not FourDOF(control.ss(A, B, Cm, Dm), 1, 2, 1, 1).is_2dof
    # static controllers
    assert FourDOF(np.array([[0.0, 0.0], [1.0, 2.0]]), 1, 1, 1, 1).is_2dof
    assert not FourDOF(np.array([[1.0, 0.0], [1.0, 2.0]]), 1, 1, 1, 1).is_2dof


def test_blocks_are_the_right_subsystems():
    _, G, C, K = setup(71, (2, 3, 1, 2))
    R = fr(K.K)
    close(fr(K.K11), R[:, :1, :2])
    close(fr(K.K12), R[:, :1, 2:])
    close(fr(K.K21), R[:, 1:, :2])
    close(fr(K.K22), R[:, 1:, 2:])
    assert isinstance(K.K22, control.StateSpace)


# ---------------------------------------------------------------- 3.4.1

def pointwise_lft(P, Kj, nmeas, ncon):
    P11, P12 = P[:, :-nmeas, :-ncon], P[:, :-nmeas, -ncon:]
    P21, P22 = P[:, -nmeas:, :-ncon], P[:, -nmeas:, -ncon:]
    return P11 + P12 @ Kj @ inv(eye(nmeas) - P22 @ Kj) @ P21


@pytest.mark.parametrize("shared", [False, True])
def test_standard_problem_closed_loop_is_the_4dof_loop(shared):
    rng = np.random.default_rng(80)
    nz, nd, ny, nu, n_r, n_a = 2, 3, 2, 2, 1, 2
    P = random_stable_ss(rng, 4, nz + ny, nd + nu, d_scale=0.3, random_margin=True)
    if shared:
        def sl(r, c):
            return control.ss(P.A, P.B[:, c], P.C[r, :], P.D[np.ix_(r, c)])
        z, y = list(range(nz)), list(range(nz, nz + ny))
        d, u = list(range(nd)), list(range(nd, nd + nu))
        g = (sl(z, d), sl(z, u), sl(y, d), sl(y, u))
    else:
        g = tuple(random_stable_ss(rng, 2, p, m, d_scale=0.3, random_margin=True)
                  for p, m in ((nz, nd), (nz, nu), (ny, nd), (ny, nu)))
    Gt = standard_problem(*g, n_r=n_r, n_a=n_a)
    assert (Gt.noutputs, Gt.ninputs) == (nz + n_a + n_r + ny, nd + n_r + n_a + nu)
    assert Gt.nstates == (4 if shared else 8)
    K = FourDOF(random_stable_ss(rng, 3, n_a + nu, n_r + ny, d_scale=0.3, random_margin=True), n_r, ny, n_a, nu)
    # LFT of G-tilde with K, point by point
    cl = pointwise_lft(fr(Gt), fr(K.K), n_r + ny, n_a + nu)
    # the 4DOF loop directly: z = G11 d + G12 u, y = G21 d + G22 u,
    # [a; u] = K [r; y]
    G11, G12, G21, G22 = (fr(x) for x in g)
    K11, K12, K21, K22 = blocks(K)
    Su = inv(eye(nu) - K22 @ G22)
    u_d, u_r = Su @ K22 @ G21, Su @ K21
    z_d, z_r = G11 + G12 @ u_d, G12 @ u_r
    y_d, y_r = G21 + G22 @ u_d, G22 @ u_r
    a_d, a_r = K12 @ y_d, K11 + K12 @ y_r
    direct = np.concatenate([np.concatenate([z_d, z_r], axis=2),
                             np.concatenate([a_d, a_r], axis=2)], axis=1)
    close(cl, direct)


# ---------------------------------------------------------------- errors

def test_fourdof_errors():
    K = control.ss(-1, np.ones((1, 3)), np.ones((2, 1)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"K has 3 inputs and 2 outputs but "
                       r"should have n_r \+ n_y = 4 inputs"):
        FourDOF(K, 2, 2, 1, 1)
    with pytest.raises(ValueError, match=r"n_a \+ n_u = 3 outputs"):
        FourDOF(K, 1, 2, 2, 1)
    with pytest.raises(TypeError, match=r"Parameter n_r should be an integer \(a number "
                       r"of signals\), but got float 1.0"):
        FourDOF(K, 1.0, 2, 1, 1)
    with pytest.raises(TypeError, match="Parameter n_u should be an integer \\(a number of signals\\)"):
        FourDOF(K, 1, 2, 1, True)
    with pytest.raises(ValueError, match=r"Parameter n_a is 0 but should be at least 1 "
                       r"\(a number of signals\)"):
        FourDOF(K, 1, 2, 0, 2)
    with pytest.raises(TypeError, match="Parameter K should be"):
        FourDOF("K", 1, 2, 1, 1)
    k = FourDOF(K, 1, 2, 1, 1)
    with pytest.raises(Exception):   # frozen
        k.n_r = 3


def test_unstable_plant_errors_name_the_poles():
    G = control.ss(np.diag([-1.0, 2.0]), np.ones((2, 1)), np.ones((1, 2)), 0)
    K = FourDOF(np.zeros((2, 2)), 1, 1, 1, 1)
    for func in (c_from_k, k_from_c):
        with pytest.raises(ValueError, match=rf"^Parameter G has unstable poles at 2: "
                           rf"{func.__name__} needs a stable plant"):
            func(K, G)
    with pytest.raises(ValueError, match=r"unstable poles at 0: "):
        c_from_k(K, control.ss(0.0, 1.0, 1.0, 0.0))    # an integrator
    osc = control.ss([[-1e-3, 1.0], [-1.0, 0.5]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    # the package's one pole formatter (_validate.format_poles), both poles
    lam = np.linalg.eigvals(osc.A)
    with pytest.raises(ValueError, match=r"unstable poles at 0\.2495\d*[+-]0\.96\d*j, "
                       r"0\.2495\d*[+-]0\.96\d*j: ") as err:
        k_from_c(K, osc)
    for p in lam:
        assert f"{p.real:.6g}{p.imag:+.6g}j" in str(err.value)


def test_size_mismatch_errors():
    G = control.ss(-1.0, [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]])   # 2 in, 1 out
    K = FourDOF(np.zeros((2, 2)), 1, 1, 1, 1)
    for func in (c_from_k, k_from_c, closed_loop_maps, is_stabilising):
        with pytest.raises(ValueError, match="n_u = 1 controls, but the plant "
                           "G has 1 outputs and 2 inputs"):
            if func in (c_from_k, k_from_c):
                func(K, G)
            else:
                func(G, K)
    with pytest.raises(ValueError, match="Parameter K has 2 inputs and 2 "
                       "outputs, but for a plant G with 2 inputs and 1 outputs"):
        c_from_k(np.zeros((2, 2)), G)
    with pytest.raises(TypeError, match="Parameter G should be"):
        closed_loop_maps("G", K)


def test_ill_posed_loop_error():
    K = FourDOF(np.array([[0.0, 0.0], [0.0, 1.0]]), 1, 1, 1, 1)   # u = y
    G = control.ss([], [], [], [[1.0]])                           # y = u
    with pytest.raises(WellPosednessError, match="loop of closed_loop_maps: the "
                       "interconnection is not well posed"):
        closed_loop_maps(G, K)
    with pytest.raises(ValueError, match="loop of c_from_k: the interconnection is not well posed"):
        c_from_k(K, G)
    with pytest.raises(ValueError, match="loop of k_from_c: the interconnection is not well posed"):
        k_from_c(FourDOF(np.array([[0.0, 0.0], [0.0, -1.0]]), 1, 1, 1, 1), G)


def test_standard_problem_errors():
    a = control.ss(-1, 1, 1, 0)
    two_out = control.ss(-1, 1, [[1], [1]], [[0], [0]])
    with pytest.raises(ValueError, match="Parameter G12 has 2 outputs but G11 "
                       "has 1; blocks in the same row"):
        standard_problem(a, two_out, a, a, n_r=1, n_a=1)
    with pytest.raises(ValueError, match="Parameter G21 has 2 inputs but G11 "
                       "has 1; blocks in the same column"):
        standard_problem(a, a, np.ones((1, 2)), a, n_r=1, n_a=1)
    with pytest.raises(ValueError, match="Parameter n_r is 0 but should be at least 1"):
        standard_problem(a, a, a, a, n_r=0, n_a=1)
    with pytest.raises(TypeError, match="Parameter G22 should be"):
        standard_problem(a, a, a, None, n_r=1, n_a=1)
    with pytest.raises(TypeError, match="n_a"):
        standard_problem(a, a, a, a, n_r=1)
