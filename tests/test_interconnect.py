"""Tests of fourdof_edu.interconnect.sysic.

Every frequency response here is evaluated independently of the code under
test: state-space blocks as C (jw I - A)^{-1} B + D with numpy.linalg.solve,
transfer functions by evaluating their polynomials, and the interconnection
itself is derived by hand from the block diagram.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import control

from conftest import random_stable_ss
from fourdof_edu.interconnect import (
    AlgebraicLoopError,
    ChannelIndexError,
    SysicError,
    SysicNameError,
    SysicSyntaxError,
    SysicWidthError,
    sysic,
)
from fourdof_edu.lti import daug, nd2sys, zp2sys

OMEGA = np.logspace(-3, 3, 30)


# ---------------------------------------------------------------------------
# Independent evaluation of frequency responses
# ---------------------------------------------------------------------------

def freq(sys, w: float) -> np.ndarray:
    """Frequency response matrix of one block at s = jw, without sysic."""
    s = 1j * w
    if isinstance(sys, control.StateSpace):
        n = sys.nstates
        if n == 0:
            return np.asarray(sys.D, dtype=complex)
        X = np.linalg.solve(s * np.eye(n) - sys.A, sys.B)
        return sys.C @ X + sys.D
    if isinstance(sys, control.TransferFunction):
        H = np.zeros((sys.noutputs, sys.ninputs), dtype=complex)
        for i in range(sys.noutputs):
            for j in range(sys.ninputs):
                H[i, j] = (np.polyval(sys.num[i][j], s) / np.polyval(sys.den[i][j], s))
        return H
    return np.atleast_2d(np.asarray(sys, dtype=complex))


def assert_response_close(H, H_ref, rtol=1e-10):
    """|H - H_ref| <= rtol * (|H_ref| + 1e-3 * largest |H_ref| of the row),
    entry by entry: relative accuracy rtol, with a floor three orders below
    it so that rounding in entries that are zero does not count."""
    H, H_ref = np.asarray(H), np.asarray(H_ref)
    assert H.shape == H_ref.shape
    row_scale = np.max(np.abs(H_ref), axis=1, keepdims=True)
    allowed = rtol * (np.abs(H_ref) + 1e-3 * row_scale)
    err = np.abs(H - H_ref)
    worst = np.unravel_index(np.argmax(err - allowed), err.shape)
    assert np.all(err <= allowed), (
        f"entry {worst}: {H[worst]} vs {H_ref[worst]} (error {err[worst]:.3g}, "
        f"allowed {allowed[worst]:.3g})")


def _match_sets(a, b, tol):
    """True if the multisets of complex numbers a and b agree to tol (relative)."""
    a, b = list(np.asarray(a)), list(np.asarray(b))
    if len(a) != len(b):
        return False
    for x in a:
        k = int(np.argmin([abs(x - y) for y in b]))
        if abs(x - b[k]) > tol * max(1.0, abs(x)):
            return False
        b.pop(k)
    return True


# ---------------------------------------------------------------------------
# The process and weights of Appendix B
# ---------------------------------------------------------------------------

def pendulum():
    """Linearised rotary pendulum of thesis 6.1, with plausible parameters.

    States theta, theta_dot, phi, phi_dot; input u (pivot acceleration,
    m/s^2); outputs theta and phi. The real parameter set comes with the
    plants module; these numbers only need to be of the right kind.
    """
    mgl_J = 40.0     # m g l_p / J_p  [1/s^2]
    ml_J = 4.1       # m l_p / J_p    [1/m]
    l_a = 0.25       # arm length     [m]
    A = [[0, 1, 0, 0], [mgl_J, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]]
    B = [[0], [ml_J], [0], [1 / l_a]]
    C = [[1, 0, 0, 0], [0, 0, 1, 0]]
    return control.ss(A, B, C, np.zeros((2, 1)))


def appendix_b_systems():
    Process = pendulum()
    Wu = 0.1
    Wa = nd2sys([1000, 1], [1, 1000], 0.0005)
    Wctheta = nd2sys([50], [100, 1])
    Wcphi = nd2sys([1], [100, 1])
    Wc = daug(Wctheta, Wcphi)
    Wd = zp2sys([-0.08 + .03j, -.08 - .03j, -.00001], [-14, -15, -15, -1, -1, -1], 6000)
    Wn = .01 * np.eye(2)
    Wf = nd2sys(10, [1, .01])
    # systemnames = ' Process Wa Wc Wd Wu Wf Wn';
    return {"Process": Process, "Wa": Wa, "Wc": Wc, "Wd": Wd,
            "Wu": Wu, "Wf": Wf, "Wn": Wn}


# The strings of Appendix B, verbatim (odd spacing included).
INPUTVAR = '[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}]'
OUTPUTVAR = '[Wu ; Wc ; Wd ; Wa ; r ;Process + Wn]'
INPUT_TO = {
    "Process": '[u +Wf + pertin ]',
    "Wf": '[ f ]',
    "Wn": '[ n ]',
    "Wu": '[ u ]',
    "Wc": '[Process(1);Process(2)-r]',
    "Wa": '[ a ]',
    "Wd": '[ a-Wf ]',
}


def appendix_b_by_hand(sy, w):
    """The 8x7 transfer matrix of the Appendix B interconnection at s = jw.

    Inputs  (columns): pertin, f, n1, n2, r, a, u.
    Outputs (rows):    Wu, Wc1, Wc2, Wd, Wa, r, y1, y2.
    Signals: the process input is uP = u + Wf f + pertin, the process output
    is [theta; phi] = G uP, and the block inputs are read off input_to.
    """
    G = freq(sy["Process"], w)[:, 0]           # [G_theta, G_phi]
    Wc = freq(sy["Wc"], w)
    Wc1, Wc2 = Wc[0, 0], Wc[1, 1]
    assert Wc[0, 1] == 0 and Wc[1, 0] == 0     # daug is diagonal
    Wa = freq(sy["Wa"], w)[0, 0]
    Wd = freq(sy["Wd"], w)[0, 0]
    Wf = freq(sy["Wf"], w)[0, 0]
    Wu = freq(sy["Wu"], w)[0, 0]
    Wn = freq(sy["Wn"], w)

    H = np.zeros((8, 7), dtype=complex)
    # column 0, pertin: enters the process input only (uP = pertin).
    H[:, 0] = [0, Wc1 * G[0], Wc2 * G[1], 0, 0, 0, G[0], G[1]]
    # column 1, f: through Wf into the process input (uP = Wf f) and,
    # with a minus sign, into Wd (a - Wf).
    H[:, 1] = [0, Wc1 * G[0] * Wf, Wc2 * G[1] * Wf, -Wd * Wf, 0, 0,
               G[0] * Wf, G[1] * Wf]
    # columns 2 and 3, n: only through Wn into the measurements.
    H[6:8, 2] = Wn[:, 0]
    H[6:8, 3] = Wn[:, 1]
    # column 4, r: into Wc's second input with a minus sign (phi - r), and
    # straight out as the fifth output channel.
    H[2, 4] = -Wc2
    H[5, 4] = 1.0
    # column 5, a: into Wd (a - Wf) and into Wa.
    H[3, 5] = Wd
    H[4, 5] = Wa
    # column 6, u: weighted by Wu, and into the process like pertin.
    H[:, 6] = [Wu, Wc1 * G[0], Wc2 * G[1], 0, 0, 0, G[0], G[1]]
    return H


# ---------------------------------------------------------------------------
# Appendix B
# ---------------------------------------------------------------------------

def test_appendix_b_matches_hand_derivation():
    sy = appendix_b_systems()
    P = sysic(sy, INPUTVAR, OUTPUTVAR, INPUT_TO, name="System")
    assert (P.ninputs, P.noutputs) == (7, 8)
    # states: Process 4, Wa 1, Wc 2, Wd 6, Wu 0, Wf 1, Wn 0
    assert P.nstates == 14
    assert P.name == "System"
    for w in OMEGA:
        assert_response_close(freq(P, w), appendix_b_by_hand(sy, w), rtol=1e-10)


def test_appendix_b_with_transfer_function_weights():
    # The same weights given as TransferFunctions (sysic realises them) and
    # the hand derivation evaluated from their polynomials. The realisation
    # of the biproper Wa loses digits at low frequency (D = 0.5 cancels
    # against its dynamic part down to 5e-7), hence the looser tolerance.
    sy = appendix_b_systems()
    sy.update(
        Wa=control.tf([0.5, 0.0005], [1, 1000]),
        Wc=control.tf([[[50], [0]], [[0], [1]]], [[[100, 1], [1]], [[1], [100, 1]]]),
        Wd=control.tf(6000 * np.real(np.poly([-0.08 + .03j, -.08 - .03j, -.00001])),
                      np.real(np.poly([-14, -15, -15, -1, -1, -1]))),
        Wf=control.tf([10], [1, .01]))
    P = sysic(sy, INPUTVAR, OUTPUTVAR, INPUT_TO)
    assert (P.ninputs, P.noutputs, P.nstates) == (7, 8, 14)
    for w in OMEGA:
        assert_response_close(freq(P, w), appendix_b_by_hand(sy, w), rtol=1e-8)


def test_appendix_b_labels_states_and_poles():
    sy = appendix_b_systems()
    P = sysic(sy, INPUTVAR, OUTPUTVAR, INPUT_TO)
    assert P.input_labels == ["pertin", "f", "n[0]", "n[1]", "r", "a", "u"]
    assert P.output_labels == ["Wu", "Wc[0]", "Wc[1]", "Wd", "Wa", "r",
                               "Process + Wn[0]", "Process + Wn[1]"]
    assert P.state_labels[:4] == ["Process_x[0]", "Process_x[1]",
                                  "Process_x[2]", "Process_x[3]"]
    assert len(set(P.state_labels)) == 14
    # The states are the blocks' states stacked in the order of `systems`;
    # no block's input depends on its own output, so each diagonal block of
    # A is that block's A, unchanged.
    k = 0
    for key in ("Process", "Wa", "Wc", "Wd", "Wf"):
        n = sy[key].nstates
        np.testing.assert_array_equal(P.A[k:k + n, k:k + n], sy[key].A)
        k += n
    # There is no loop at all, so the characteristic polynomial of the
    # interconnection is the product of those of the blocks (checked as
    # determinants on the imaginary axis, which avoids the ill-conditioned
    # triple pole of Wd).
    for w in OMEGA:
        s = 1j * w
        lhs = np.linalg.det(s * np.eye(14) - P.A)
        rhs = np.prod([np.linalg.det(s * np.eye(sy[key].nstates) - sy[key].A)
                       for key in ("Process", "Wa", "Wc", "Wd", "Wf")])
        assert abs(lhs - rhs) <= 1e-10 * abs(rhs)


def test_appendix_b_against_control_interconnect_with_dummy_block():
    # python-control's interconnect cannot pass the input r straight to an
    # output; with an identity block 'rpass' it can, and must agree.
    sy = appendix_b_systems()

    def named(sys, inputs, outputs, name):
        return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs,
                          outputs=outputs, name=name)

    blocks = [
        named(sy["Process"], "uP", ["p[0]", "p[1]"], "Process"),
        named(sy["Wa"], "a", "za", "Wa"),
        named(sy["Wd"], "ed", "zd", "Wd"),
        named(sy["Wf"], "f", "wf", "Wf"),
        named(sy["Wc"], ["p[0]", "eph"], ["zc[0]", "zc[1]"], "Wc"),
        control.ss([], [], [], [[0.1]], inputs="u", outputs="zu", name="Wu"),
        control.ss([], [], [], 0.01 * np.eye(2), inputs=["n[0]", "n[1]"],
                   outputs=["wn[0]", "wn[1]"], name="Wn"),
        control.ss([], [], [], [[1.0]], inputs="r", outputs="rout", name="rpass"),
        control.summing_junction(["u", "wf", "pertin"], "uP", name="sum_uP"),
        control.summing_junction(["p[1]", "-r"], "eph", name="sum_eph"),
        control.summing_junction(["a", "-wf"], "ed", name="sum_ed"),
        control.summing_junction(["p", "wn"], "y", dimension=2, name="sum_y"),
    ]
    ref = control.interconnect(
        blocks, inplist=["pertin", "f", "n[0]", "n[1]", "r", "a", "u"],
        outlist=["zu", "zc[0]", "zc[1]", "zd", "za", "rout", "y[0]", "y[1]"],
        check_unused=False)
    P = sysic(sy, INPUTVAR, OUTPUTVAR, INPUT_TO)
    assert ref.nstates == P.nstates
    # 1e-9: the two realisations order the states differently, and the Wa
    # entry cancels D = 0.5 against its dynamic part down to 5e-7 at low
    # frequency, so rounding of 1e-16 there is 2e-10 relative.
    for w in OMEGA:
        assert_response_close(freq(P, w), freq(ref, w), rtol=1e-9)


# ---------------------------------------------------------------------------
# Small hand-checked interconnections
# ---------------------------------------------------------------------------

def test_series_parallel_and_passthrough():
    rng = np.random.default_rng(1)
    G1 = random_stable_ss(rng, 3, 2, 2, random_margin=True)
    G2 = random_stable_ss(rng, 2, 2, 2, random_margin=True)
    P = sysic({"G1": G1, "G2": G2}, "[u{2}; r{2}]",
              "[G2; G1 + G2; G1 - r; r]",
              {"G1": "[u]", "G2": "[G1]"})
    assert (P.ninputs, P.noutputs, P.nstates) == (4, 8, 5)
    for w in OMEGA[::3]:
        g1, g2 = freq(G1, w), freq(G2, w)
        Z, I = np.zeros((2, 2)), np.eye(2)
        H = np.block([[g2 @ g1, Z],            # series: G2 G1 u
                      [g1 + g2 @ g1, Z],       # parallel sum of the two outputs
                      [g1, -I],                # difference with an external input
                      [Z, I]])                 # r passed straight through
        assert_response_close(freq(P, w), H)


def test_repeated_terms_add_up():
    G = control.tf([1], [1, 1])
    P = sysic({"G": G}, "[r]", "[r + r; G - 0.5*G + G; -r - 2*G + 3*r]", {"G": "[r]"})
    assert P.output_labels == ["r + r", "G - 1/2*G + G", "-r - 2*G + 3*r"]
    for w in OMEGA[::3]:
        g = freq(G, w)[0, 0]
        assert_response_close(freq(P, w), np.array([[2], [1.5 * g], [2 - 2 * g]]))
    # python-control does not allow '.' in signal names: labels write
    # coefficients exactly without it
    P = sysic({"G": G}, "[r]", "[2.5e-17*r; .25*G]", {"G": "[r]"})
    assert P.output_labels == ["25e-18*r", "1/4*G"]
    assert P.D[0, 0] == 2.5e-17


def test_feedback_loop_matches_control_feedback():
    G = control.ss(control.tf([2, 1], [1, 3, 2, 0.5]))
    K = control.ss(control.tf([5, 1], [1, 10]))
    P = sysic({"G": G, "K": K}, "[r]", "[G]", {"K": "[r - G]", "G": "[K]"})
    ref = control.feedback(G * K, 1)
    assert P.nstates == G.nstates + K.nstates
    assert _match_sets(np.linalg.eigvals(P.A), ref.poles(), tol=1e-9)
    for w in OMEGA:
        assert_response_close(freq(P, w), freq(ref, w))


def test_mimo_loop_matches_frequency_domain_loop_equations():
    # Three blocks with D matrices and a loop through all of them, solved at
    # each frequency from the same loop equations written with the block
    # responses: (I - Gd L) y = Gd M w.
    rng = np.random.default_rng(7)
    A = random_stable_ss(rng, 3, 2, 2, random_margin=True)
    B = random_stable_ss(rng, 2, 1, 2, random_margin=True)
    C = random_stable_ss(rng, 1, 2, 1, random_margin=True)
    P = sysic({"A": A, "B": B, "C": C}, "[w{2}; v]",
              "[A(2); B + C(1); w(1) - 0.5*C(2)]",
              {"A": "[w(1) - 0.3*C(1); v + B]", "B": "[A([2 1])]", "C": "[0.2*A(1) + v]"})
    # Signal vector y = [yA(2); yB(1); yC(2)], inputs [w1 w2 v].
    L = np.zeros((5, 5))
    L[0, 3] = -0.3           # A input 1 <- -0.3 C(1)
    L[1, 2] = 1.0            # A input 2 <- B
    L[2, 1] = 1.0            # B input 1 <- A(2)
    L[3, 0] = 1.0            # B input 2 <- A(1)
    L[4, 0] = 0.2            # C input   <- 0.2 A(1)
    M = np.zeros((5, 3))
    M[0, 0] = 1.0            # A input 1 <- w(1)
    M[1, 2] = 1.0            # A input 2 <- v
    M[4, 2] = 1.0            # C input   <- v
    Pz = np.zeros((3, 5))
    Pz[0, 1] = 1.0           # A(2)
    Pz[1, 2] = 1.0           # B
    Pz[1, 3] = 1.0           # + C(1)
    Pz[2, 4] = -0.5          # -0.5 C(2)
    Qz = np.zeros((3, 3))
    Qz[2, 0] = 1.0           # w(1)
    for w in OMEGA[::2]:
        Gd = np.zeros((5, 5), dtype=complex)
        Gd[0:2, 0:2] = freq(A, w)
        Gd[2:3, 2:4] = freq(B, w)
        Gd[3:5, 4:5] = freq(C, w)
        y = np.linalg.solve(np.eye(5) - Gd @ L, Gd @ M)
        assert_response_close(freq(P, w), Pz @ y + Qz, rtol=1e-9)


def test_channel_selection_and_reordering():
    rng = np.random.default_rng(3)
    G = random_stable_ss(rng, 4, 3, 1, random_margin=True)
    P = sysic({"G": G}, "[u]",
              "[G(3); G([2 1]); G(2:3); G(1,3); G([1, 3]); G(1:2:3); -2*G(2)]",
              {"G": "[u]"})
    rows = [2, 1, 0, 1, 2, 0, 2, 0, 2, 0, 2, 1]
    assert P.noutputs == len(rows)
    assert P.output_labels[:3] == ["G(3)", "G([2 1])[0]", "G([2 1])[1]"]
    assert P.output_labels[-1] == "-2*G(2)"
    for w in OMEGA[::3]:
        H = freq(G, w)[rows]
        H[-1] *= -2
        assert_response_close(freq(P, w), H)


def test_vector_inputs_and_their_selection():
    rng = np.random.default_rng(4)
    G = random_stable_ss(rng, 3, 2, 2, random_margin=True)
    P = sysic({"G": G}, "[n{3}; u{2}]", "[G + n(1:2); n(3); n([3 1])]",
              {"G": "[u(2); u(1)]"})
    assert P.input_labels == ["n[0]", "n[1]", "n[2]", "u[0]", "u[1]"]
    for w in OMEGA[::3]:
        g = freq(G, w)
        H = np.zeros((5, 5), dtype=complex)
        H[0:2, 0:2] = np.eye(2)
        H[0:2, 3:5] = g[:, ::-1]       # G's inputs are u(2), u(1)
        H[2, 2] = 1
        H[3, 2] = 1
        H[4, 0] = 1
        assert_response_close(freq(P, w), H)


def test_constants_as_systems():
    G = control.tf([1], [1, 1])
    K = control.tf([[[1]], [[2]]], [[[1, 2]], [[1, 3]]])    # 2x1 TransferFunction
    P = sysic({"G": G, "K": K, "a": 2.5, "B": np.array([[1.0, -1.0]]),
               "Wn": 0.01 * np.eye(2), "l": [[3.0, 4.0]]},
              "[u; n{2}]", "[a; B; Wn; l]",
              {"G": "[u]", "K": "[G]", "a": "[G]", "B": "[K]", "Wn": "[n]", "l": "[n]"})
    assert P.nstates == 3
    for w in OMEGA[::3]:
        g = freq(G, w)[0, 0]
        k = freq(K, w)[:, 0]
        H = np.zeros((5, 3), dtype=complex)
        H[0, 0] = 2.5 * g
        H[1, 0] = (k[0] - k[1]) * g
        H[2:4, 1:3] = 0.01 * np.eye(2)
        H[4, 1:3] = [3.0, 4.0]
        assert_response_close(freq(P, w), H)


def test_optional_width_and_brackets():
    rng = np.random.default_rng(5)
    G = random_stable_ss(rng, 2, 1, 2, random_margin=True)
    a = sysic({"G": G}, "[r{1}; u{1}]", "[G - r]", {"G": "[u; r]"})
    b = sysic({"G": G}, "r; u", "G-r", {"G": "u;r"})
    for part in "ABCD":
        np.testing.assert_array_equal(getattr(a, part), getattr(b, part))


def test_well_posed_feedthrough_loop():
    # G = (s+2)/(s+1) has D = 1 and K = 3 is static: the loop u = K (r - G u)
    # goes through D of both, with I - D L = 1 + 3 = 4, which is invertible.
    G = control.tf([1, 2], [1, 1])
    P = sysic({"G": G, "K": 3.0}, "[r]", "[G; K]", {"G": "[K]", "K": "[r - G]"})
    for w in OMEGA:
        g = freq(G, w)[0, 0]
        assert_response_close(freq(P, w), np.array([[3 * g / (1 + 3 * g)],
                                                    [3 / (1 + 3 * g)]]))
    # the closed-loop pole: 1 + 3 (s+2)/(s+1) = 0  ->  s = -7/4
    np.testing.assert_allclose(np.linalg.eigvals(P.A), [-7 / 4], rtol=1e-12)


def test_well_posed_mimo_feedthrough_loop():
    rng = np.random.default_rng(11)
    G = random_stable_ss(rng, 3, 2, 2, random_margin=True)
    K = random_stable_ss(rng, 2, 2, 2, random_margin=True)
    P = sysic({"G": G, "K": K}, "[r{2}]", "[G]", {"G": "[K]", "K": "[r - G]"})
    for w in OMEGA[::2]:
        gk = freq(G, w) @ freq(K, w)
        assert_response_close(freq(P, w), np.linalg.solve(np.eye(2) + gk, gk), rtol=1e-9)


def test_algebraic_loop_is_reported_with_its_subsystems():
    # G = (s+2)/(s+1) has D = 1; with K = 1 and positive feedback the loop
    # gain through the D matrices is exactly 1.
    G = control.tf([1, 2], [1, 1])
    W = control.tf([1, 0], [1, 5])                       # outside the loop, D = 1
    with pytest.raises(AlgebraicLoopError) as err:
        sysic({"W": W, "G": G, "K": 1.0}, "[r]", "[W]",
              {"W": "[G]", "G": "[K]", "K": "[r + G]"})
    assert set(err.value.subsystems) == {"G", "K"}
    msg = str(err.value)
    assert "algebraic loop" in msg and "G" in msg and "K" in msg
    assert "W," not in msg and "W)" not in msg
    assert isinstance(err.value, ValueError)


def test_numerically_singular_loop_is_an_algebraic_loop():
    G = control.tf([1, 2], [1, 1])
    with pytest.raises(AlgebraicLoopError, match="G, K"):
        sysic({"G": G, "K": 1 + 1e-15}, "[r]", "[G]", {"G": "[K]", "K": "[r + G]"})
    # a loop gain close to, but clearly not, 1 is well posed
    P = sysic({"G": G, "K": 1 - 1e-6}, "[r]", "[G]", {"G": "[K]", "K": "[r + G]"})
    g = freq(G, 1.0)[0, 0]
    k = 1 - 1e-6
    assert_response_close(freq(P, 1.0), np.array([[g * k / (1 - g * k)]]), rtol=1e-8)


def test_self_loop_through_own_feedthrough():
    with pytest.raises(AlgebraicLoopError) as err:
        sysic({"K": 1.0}, "[r]", "[K]", {"K": "[K]"})
    assert err.value.subsystems == ("K",)


# ---------------------------------------------------------------------------
# Error messages
# ---------------------------------------------------------------------------

def _appendix(**changes):
    """Appendix B arguments with some of them replaced."""
    args = dict(systems=appendix_b_systems(), inputvar=INPUTVAR,
                outputvar=OUTPUTVAR, input_to=dict(INPUT_TO))
    args.update(changes)
    return args


def test_unknown_name_suggests_close_match():
    with pytest.raises(SysicNameError) as err:
        sysic(**_appendix(outputvar='[Wu ; Wc ; Wd ; Wa ; r ;Proces + Wn]'))
    msg = str(err.value)
    assert "'Proces'" in msg and "Did you mean 'Process'" in msg
    assert "position 24" in msg
    assert isinstance(err.value, KeyError)
    assert not msg.startswith('"')           # not quoted as KeyError would


def test_unknown_name_in_input_to():
    to = dict(INPUT_TO, Wd='[ a-Wff ]')
    with pytest.raises(SysicNameError, match=r"input_to\['Wd'\].*'Wff'.*Did you mean 'Wf'"):
        sysic(**_appendix(input_to=to))


def test_width_mismatch_in_sum_names_terms_and_widths():
    with pytest.raises(SysicWidthError) as err:
        sysic(**_appendix(outputvar='[Wu ; Wc ; Wd ; Wa ; r ;Process + r]'))
    msg = str(err.value)
    assert "Process (width 2) + r (width 1)" in msg
    assert "channel 6" in msg and "Process(1)" in msg


def test_width_mismatch_with_selection_and_minus():
    to = dict(INPUT_TO, Wc='[Process(1);Process(1:2)-r]')
    with pytest.raises(SysicWidthError, match=r"Process\(1:2\) \(width 2\) - r \(width 1\)"):
        sysic(**_appendix(input_to=to))


@pytest.mark.parametrize("expr, needle", [
    ("[Process(3)]", "Process(3) selects channel 3, but Process has 2 outputs"),
    ("[Process(0)]", "Process(0) selects channel 0, but Process has 2 outputs"),
    ("[Process(1:3)]", "selects channel 3, but Process has 2 outputs"),
    ("[n(3)]", "n(3) selects channel 3, but n has 2 channels"),
])
def test_channel_index_out_of_range(expr, needle):
    with pytest.raises(ChannelIndexError) as err:
        sysic(**_appendix(outputvar=expr))
    assert needle in str(err.value)
    assert "1-based" in str(err.value)
    assert isinstance(err.value, IndexError)


def test_missing_input_to_entry():
    to = dict(INPUT_TO)
    del to["Wd"]
    with pytest.raises(SysicNameError, match=r"no entry for subsystem 'Wd' \(1 input\)"):
        sysic(**_appendix(input_to=to))


def test_input_to_entry_for_unknown_subsystem():
    with pytest.raises(SysicNameError, match=r"'Wx', which is not a subsystem"):
        sysic(**_appendix(input_to=dict(INPUT_TO, Wx='[ a ]')))
    with pytest.raises(SysicNameError, match=r"Drop the prefix: use the key 'Wd'"):
        sysic(**_appendix(input_to=dict(INPUT_TO, input_to_Wd='[ a ]')))


def test_input_to_width_differs_from_number_of_inputs():
    with pytest.raises(SysicWidthError) as err:
        sysic(**_appendix(input_to=dict(INPUT_TO, Process='[u; pertin]')))
    msg = str(err.value)
    assert "gives 2 signals" in msg and "subsystem Process has 1 input" in msg
    with pytest.raises(SysicWidthError, match="gives 1 signal .*Wn has 2 inputs"):
        sysic(**_appendix(input_to=dict(INPUT_TO, Wn='[ r ]')))
    with pytest.raises(SysicWidthError, match="gives 0 signals .*Wn has 2 inputs"):
        sysic(**_appendix(input_to=dict(INPUT_TO, Wn='[ ]')))


def test_duplicate_input_names():
    with pytest.raises(SysicNameError, match=r"'r' is declared twice \(positions 26 and 45\)"):
        sysic(**_appendix(inputvar='[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}; r]'))


def test_name_both_input_and_subsystem():
    with pytest.raises(SysicNameError, match="'Wu' is both an external input and .*subsystem"):
        sysic(**_appendix(inputvar='[pertin{1} ; f{1} ; n{2}; r{1}; a{1} ; u{1}; Wu]'))


@pytest.mark.parametrize("which, text, position, needle", [
    ("outputvar", "[Wu ; Wc ;; Wd]", 10, "expected a signal name"),
    ("outputvar", "[Wu ; Wc ; Wd", 13, "the end of the string"),
    ("outputvar", "[Wu ; Wc ; Wd]]", 14, "nothing after the closing ']'"),
    ("outputvar", "[Wu ; Wc Wd]", 9, "expected '+', '-', ';' or ']'"),
    ("outputvar", "[Wu ; 2 Wc]", 8, "a number must multiply a signal"),
    ("outputvar", "[Wu ; Process(1.5)]", 14, "whole channel number"),
    ("outputvar", "[Wu ; Process()]", 14, "channel numbers inside ( )"),
    ("outputvar", "[Wu ; Process(2:1)]", 14, "selects no channel"),
    ("outputvar", "[Wu ; Process(1]", 15, "')'"),
    ("outputvar", "[Wu ; Wc & Wd]", 9, "unexpected character '&'"),
    ("outputvar", "[Wu , Wc]", 4, "separated by ';'"),
    ("inputvar", "[r, u]", 2, "separated by ';'"),
    ("inputvar", "[r{0}; u]", 3, "width of at least 1"),
    ("inputvar", "[r{x}; u]", 3, "positive integer width"),
    ("inputvar", "[n(2); u]", 2, "curly braces"),
    ("inputvar", "[n{2; u]", 4, "'}'"),
    ("inputvar", "[r; 2]", 4, "name of an input"),
])
def test_syntax_errors_give_the_position(which, text, position, needle):
    with pytest.raises(SysicSyntaxError) as err:
        sysic(**_appendix(**{which: text}))
    assert err.value.position == position
    msg = str(err.value)
    assert needle in msg and f"position {position}" in msg
    assert msg.startswith(which)
    # the caret line points at the position under the echoed string
    lines = msg.splitlines()
    assert lines[-2].strip() == text and lines[-1].index("^") - 4 == position


def test_empty_strings():
    with pytest.raises(SysicError, match="inputvar is an empty string"):
        sysic(**_appendix(inputvar=""))
    with pytest.raises(SysicError, match="outputvar is an empty string"):
        sysic(**_appendix(outputvar="   "))
    with pytest.raises(SysicError, match=r"input_to\['Wf'\] is an empty string"):
        sysic(**_appendix(input_to=dict(INPUT_TO, Wf="")))
    with pytest.raises(SysicError, match="declares no inputs"):
        sysic(**_appendix(inputvar="[ ]"))
    with pytest.raises(SysicError, match="lists no outputs"):
        sysic(**_appendix(outputvar="[]"))


def test_type_errors():
    with pytest.raises(TypeError, match="not their names"):
        sysic(" Process Wa Wc Wd Wu Wf Wn", INPUTVAR, OUTPUTVAR, INPUT_TO)
    with pytest.raises(TypeError, match="Parameter inputvar should be a string"):
        sysic(**_appendix(inputvar=["r", "u"]))
    with pytest.raises(TypeError, match="Parameter input_to should be a dict"):
        sysic(**_appendix(input_to="[u]"))
    with pytest.raises(TypeError, match=r"systems\['Wu'\]"):
        sysic(**_appendix(systems=dict(appendix_b_systems(), Wu="0.1")))
    with pytest.raises(SysicError, match="not a valid signal name"):
        sysic(**_appendix(systems=dict(appendix_b_systems(), **{"W u": 1.0})))


def test_repeated_output_channels_get_distinct_labels():
    G = control.tf([1], [1, 1])
    P = sysic({"G": G}, "[r]", "[r; r; G]", {"G": "[r]"})
    assert P.noutputs == 3
    assert P.output_labels == ["r", "r#2", "G"]


@pytest.mark.parametrize("coef", ["1e999", "-1e400", "2e308"])
def test_an_overflowing_coefficient_is_not_finite_not_an_algebraic_loop(coef):
    """float('1e999') is inf; sysic says so, naming the string and the number."""
    G = control.tf([1], [1, 1])
    with pytest.raises(SysicSyntaxError, match=rf"outputvar: the coefficient "
                       rf"{re.escape(coef.lstrip('-'))} is not finite") as err:
        sysic({"G": G}, "[r; u]", f"[{coef}*r - G; G]", {"G": "[u]"})
    assert not isinstance(err.value, AlgebraicLoopError)
    with pytest.raises(SysicSyntaxError, match="input_to\\['G'\\].*not finite"):
        sysic({"G": G}, "[r; u]", "[G]", {"G": f"[u - {coef.lstrip('-')}*r]"})
    # the largest finite double is still a coefficient (and 1.7e308 * r builds)
    P = sysic({"G": G}, "[r; u]", "[1.7e308*r; G]", {"G": "[u]"})
    assert P.D[0, 0] == 1.7e308
