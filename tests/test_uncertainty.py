"""Tests of the uncertainty models and the LFT (fourdof_edu.uncertainty).

References, all independent of the code under test: python-control's own
feedback/series/parallel algebra, StateSpace.lft and interconnect; sysic
with the strings of thesis Appendix B; the perturbed plants written out
directly (scaled B, C, D matrices, or b'/(s^2 - g b') evaluated as complex
numbers) on dense frequency grids.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug, nd2sys
from fourdof_edu.plants import (PendulumParameters, numerator_denominator,
                                numerator_denominator_blk, pendulum_linear,
                                tyler_morari)
from fourdof_edu.uncertainty import (WellPosednessError, additive,
                                     input_multiplicative, lft,
                                     output_multiplicative)

from conftest import random_stable_ss

OMEGA = np.logspace(-2, 3, 300)


def response(sys, omega=OMEGA):
    """Frequency response, shape (p, m, N)."""
    return np.asarray(sys(1j * np.asarray(omega), squeeze=False))


def assert_same_response(got, expected, rtol=1e-10, omega=OMEGA):
    g, e = response(got, omega), (response(expected, omega)
                                  if not isinstance(expected, np.ndarray) else expected)
    assert g.shape == e.shape
    # error relative to the largest entry at each frequency
    scale = np.maximum(np.max(np.abs(e), axis=(0, 1)), 1e-300)
    err = np.max(np.abs(g - e), axis=(0, 1)) / scale
    k = int(np.argmax(err))
    assert err[k] <= rtol, (f"relative error {err[k]:.3g} > {rtol:g} at "
                            f"omega = {omega[k]:.4g} rad/s")


def named(sys, inputs, outputs):
    return control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs)


def blocks(P, n1_out, n1_in):
    """P11, P12, P21, P22 with the first n1_out outputs and n1_in inputs."""
    p, m = P.noutputs, P.ninputs
    r1, r2 = list(range(n1_out)), list(range(n1_out, p))
    c1, c2 = list(range(n1_in)), list(range(n1_in, m))
    return P[r1, c1], P[r1, c2], P[r2, c1], P[r2, c2]


# ---------------------------------------------------------------------------
# lft against python-control
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_upper_lft_equals_python_control_feedback_algebra(seed):
    # F_u(P, Delta) = P22 + P21 Delta (I - P11 Delta)^-1 P12, built from
    # python-control's feedback (positive), series and parallel; both P and
    # Delta have direct feedthrough, so the loop is algebraic at infinity.
    rng = np.random.default_rng(seed)
    nu, ny = 1 + seed % 2, 1 + (seed // 2) % 2      # Delta is nu-by-ny
    P = random_stable_ss(rng, 3 + seed % 3, ny + 2, nu + 1, d_scale=0.5, random_margin=True)
    Delta = random_stable_ss(rng, 1 + seed % 2, nu, ny, d_scale=0.5, random_margin=True)
    P11, P12, P21, P22 = blocks(P, ny, nu)
    reference = P22 + P21 * control.feedback(Delta, P11, sign=1) * P12
    got = lft(P, Delta)
    assert (got.ninputs, got.noutputs) == (1, 2)
    assert got.nstates == P.nstates + Delta.nstates
    assert_same_response(got, reference)


@pytest.mark.parametrize("seed", range(6))
def test_lower_lft_equals_python_control_lft_and_feedback(seed):
    rng = np.random.default_rng(100 + seed)
    nu, ny = 1 + seed % 2, 1 + (seed // 2) % 2      # K is nu-by-ny
    P = random_stable_ss(rng, 2 + seed % 4, 2 + ny, 1 + nu, d_scale=0.5, random_margin=True)
    K = random_stable_ss(rng, 2, nu, ny, d_scale=0.5, random_margin=True)
    got = lft(P, K, upper=False)
    # python-control's own lower LFT (Skogestad's definition, positive feedback)
    assert_same_response(got, P.lft(K, nu=nu, ny=ny))
    P11, P12, P21, P22 = blocks(P, P.noutputs - ny, P.ninputs - nu)
    assert_same_response(got, P11 + P12 * control.feedback(K, P22, sign=1) * P21)
    assert got.nstates == P.nstates + K.nstates


def test_upper_and_lower_lft_equal_interconnect_by_signal_names():
    # control.interconnect cannot solve algebraic loops, so here the loop
    # is broken by a strictly proper Delta (and K).
    rng = np.random.default_rng(7)
    P = named(random_stable_ss(rng, 4, 3, 3, d_scale=0.5, random_margin=True), ["w[0]", "w[1]", "e"], ["z[0]", "z[1]", "f"])
    Delta = named(random_stable_ss(rng, 2, 2, 2, d_scale=0.0, random_margin=True),
                  ["z[0]", "z[1]"], ["w[0]", "w[1]"])
    ref = control.interconnect([P, Delta], inplist=["e"], outlist=["f"])
    got = lft(P, Delta)
    assert_same_response(got, ref)
    assert got.input_labels == ["e"] and got.output_labels == ["f"]

    K = named(random_stable_ss(rng, 2, 1, 1, d_scale=0.0, random_margin=True), ["f"], ["e"])
    ref = control.interconnect([P, K], inplist=["w[0]", "w[1]"],
                               outlist=["z[0]", "z[1]"])
    got = lft(P, K, upper=False)
    assert_same_response(got, ref)
    assert got.input_labels == ["w[0]", "w[1]"]
    assert got.output_labels == ["z[0]", "z[1]"]


def test_lft_of_a_transfer_function_and_a_static_delta():
    P = control.tf([[[1.0], [2.0, 0.0]], [[1.0, 0.0], [1.0, 1.0]]],
                   [[[1.0, 1.0], [1.0, 4.0]], [[1.0, 2.0], [1.0, 5.0]]])
    got = lft(P, 0.7)
    H = response(P)
    expected = H[1, 1] + H[1, 0] * 0.7 / (1 - H[0, 0] * 0.7) * H[0, 1]
    np.testing.assert_allclose(response(got)[0, 0], expected, rtol=1e-11)


def test_lft_with_zero_delta_is_the_nominal_plant():
    rng = np.random.default_rng(3)
    P = random_stable_ss(rng, 4, 3, 3, d_scale=0.5, random_margin=True)
    P11, P12, P21, P22 = blocks(P, 1, 2)
    assert_same_response(lft(P, np.zeros((2, 1))), P22, rtol=1e-13)
    # lower LFT with K = 0 leaves P11
    assert_same_response(lft(P, np.zeros((1, 1)), upper=False), P[[0, 1], [0, 1]],
                         rtol=1e-13)


def test_constant_and_complex_matrix_lft_is_the_system_lft_at_one_frequency():
    rng = np.random.default_rng(11)
    P = random_stable_ss(rng, 3, 3, 3, d_scale=0.5, random_margin=True)
    Delta = random_stable_ss(rng, 2, 2, 1, d_scale=0.5, random_margin=True)            # 2 outputs, 1 input: nu=2, ny=1
    w = 1.7
    Pw = np.asarray(P(1j * w))
    Dw = np.asarray(Delta(1j * w)).reshape(2, 1)
    expected = np.asarray(lft(P, Delta)(1j * w)).reshape(2, 1)
    got = lft(Pw, Dw)
    assert got.dtype == complex and got.shape == (2, 1)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # lower: Delta closes the last 2 inputs and the last output -> 2-by-1
    expected_lower = np.asarray(lft(P, Delta, upper=False)(1j * w)).reshape(2, 1)
    np.testing.assert_allclose(lft(Pw, Dw, upper=False), expected_lower, rtol=1e-12)
    # real matrices in, real matrix out
    assert lft(np.eye(3) * 0.5, [[1.0]]).dtype == float


# ---------------------------------------------------------------------------
# well-posedness
# ---------------------------------------------------------------------------

def test_ill_posed_loops_are_reported():
    P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.5, 0.0], [0.0, 0.25]])
    with pytest.raises(WellPosednessError, match="I - P11 Delta: the interconnection is not well posed"):
        lft(P, 2.0)                      # 1 - 0.5 * 2 = 0
    with pytest.raises(WellPosednessError, match="I - P22 Delta"):
        lft(P, 4.0, upper=False)         # 1 - 0.25 * 4 = 0
    with pytest.raises(ValueError):      # a WellPosednessError is a ValueError
        lft(np.array([[1.0, 2.0], [3.0, 4.0]]), 1.0)
    # close to, but not at, the singular loop: accepted, with the pole
    # -1 + 1.999 / (1 - 0.5 * 1.999) = 3997 that the near-singular loop makes
    G = lft(P, 1.999)
    np.testing.assert_allclose(G.poles(), [3997.0], rtol=1e-9)
    # a system Delta: only the feedthrough matters
    Delta = control.ss([[-3.0]], [[1.0]], [[1.0]], [[2.0]])
    with pytest.raises(WellPosednessError):
        lft(P, Delta)


# ---------------------------------------------------------------------------
# validation of lft
# ---------------------------------------------------------------------------

@pytest.fixture
def P3():
    return random_stable_ss(np.random.default_rng(5), 2, 3, 3, d_scale=0.5, random_margin=True)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(Delta="small"), TypeError, r"Parameter Delta should be"),
    (dict(Delta=[["a"]]), TypeError, r"Parameter Delta should hold numbers"),
    (dict(Delta=np.zeros((4, 1))), ValueError, r"Delta has 1 inputs and 4 outputs"),
    (dict(Delta=np.zeros((3, 3))), ValueError, r"would close every input"),
    (dict(Delta=np.zeros((1, 1)), nu=2), ValueError, r"Parameter nu is 2 but should be exactly 1 \(the outputs of Delta\)"),
    (dict(Delta=np.zeros((1, 2)), ny=1), ValueError, r"Parameter ny is 1 but should be exactly 2 \(the inputs of Delta\)"),
    (dict(Delta=0.1, nu=1.0), TypeError, r"Parameter nu should be an integer"),
    (dict(Delta=0.1, upper="yes"), TypeError, r"Parameter upper should be True"),
    (dict(Delta=0.1j), TypeError, r"complex matrix, but P is a system"),
    (dict(Delta=[[np.nan]]), ValueError, r"NaN or infinite"),
    (dict(Delta=np.zeros((1, 1, 1))), ValueError, r"at most 2-D"),
    (dict(Delta=control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1)), ValueError,
     r"discrete-time"),
])
def test_lft_validation(P3, kwargs, error, message):
    with pytest.raises(error, match=message):
        lft(P3, **kwargs)


def test_lft_validation_of_p_and_matrix_sizes():
    with pytest.raises(TypeError, match="Parameter P should be"):
        lft("plant", 0.1)
    with pytest.raises(TypeError, match="Parameter P should be"):
        lft(control.frd([1.0, 2.0], [1.0, 2.0]), 0.1)
    with pytest.raises(ValueError, match=r"Delta has shape \(3, 1\) but P has shape \(2, 2\)"):
        lft(np.eye(2), np.ones((3, 1)))
    with pytest.raises(ValueError, match="would close every output"):
        lft(control.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]]), 0.5)


# ---------------------------------------------------------------------------
# multiplicative and additive uncertainty
# ---------------------------------------------------------------------------

def mimo_plant():
    """The Tyler-Morari plant of chapter 5 with a direct feedthrough added."""
    G = tyler_morari()
    D = np.array([[0.3, -0.1], [0.05, 0.2]])
    return control.ss(G.A, G.B, G.C, D, inputs=G.input_labels, outputs=G.output_labels)


@pytest.mark.parametrize("d", [(-1.0, 1.0), (0.4, -0.7), (1.0, 1.0)])
def test_input_multiplicative_scales_the_input_matrix(d):
    G = mimo_plant()
    Pu = input_multiplicative(G, 0.1)
    assert Pu.input_labels == ["pertin[0]", "pertin[1]", "u[0]", "u[1]"]
    assert Pu.output_labels == ["pertout[0]", "pertout[1]", "y[0]", "y[1]"]
    scale = np.diag(1 + 0.1 * np.asarray(d))
    expected = control.ss(G.A, G.B @ scale, G.C, G.D @ scale)
    got = lft(Pu, np.diag(d))
    np.testing.assert_allclose(got.A, expected.A, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got.B, expected.B, rtol=0, atol=1e-15)
    np.testing.assert_allclose(got.D, expected.D, rtol=0, atol=1e-15)
    assert_same_response(got, expected)
    assert got.input_labels == ["u[0]", "u[1]"] and got.output_labels == ["y[0]", "y[1]"]


def test_input_multiplicative_with_zero_delta_and_a_dynamic_weight():
    G = mimo_plant()
    W = nd2sys([1.0, 0.2], [0.1, 1.0], 0.1)       # 10 % at low, 100 % at high frequency
    Pu = input_multiplicative(G, W)
    assert Pu.nstates == G.nstates + 2             # W on each of the two inputs
    assert_same_response(lft(Pu, np.zeros((2, 2))), G, rtol=1e-13)
    d = np.array([[0.3, -0.5], [0.8, 0.1]])       # a full Delta, too
    Hg, Hw = response(G), response(W)[0, 0]
    expected = np.einsum("ijk,jlk->ilk", Hg, np.eye(2)[:, :, None] + d[:, :, None] * Hw)
    assert_same_response(lft(Pu, d), expected)


def test_input_multiplicative_is_appendix_b_sysic():
    # Appendix B: input_to_Process = '[u + Wf + pertin]', outputvar starts
    # with Wu (= 0.1 u); without the fault and the other weights:
    G = pendulum_linear()
    ref = sysic({"Process": G, "Wu": 0.1}, "[pertin{1}; u{1}]", "[Wu; Process]",
                {"Process": "[u + pertin]", "Wu": "[u]"})
    Pu = input_multiplicative(G, 0.1)
    assert Pu.input_labels == ["pertin", "u"]
    assert Pu.output_labels == ["pertout", "theta", "phi"]
    assert_same_response(Pu, ref, rtol=1e-13)
    np.testing.assert_array_equal(Pu.D, ref.D)


@pytest.mark.parametrize("d", [(-1.0, 1.0), (0.4, -0.7)])
def test_output_multiplicative_scales_the_output_matrix(d):
    G = mimo_plant()
    Pu = output_multiplicative(G, np.diag([0.1, 0.2]))
    scale = np.diag(1 + np.array([0.1, 0.2]) * np.asarray(d))
    expected = control.ss(G.A, G.B, scale @ G.C, scale @ G.D)
    got = lft(Pu, np.diag(d))
    assert_same_response(got, expected)
    assert_same_response(lft(Pu, np.zeros((2, 2))), G, rtol=1e-13)


def test_output_multiplicative_with_a_dynamic_weight_and_sysic():
    G = pendulum_linear()
    W = nd2sys([1.0, 1.0], [0.01, 1.0], 0.1)
    Pu = output_multiplicative(G, W)
    ref = sysic({"G": G, "W": daug(W, W)}, "[pertin{2}; u{1}]", "[G; G + W]",
                {"G": "[u]", "W": "[pertin]"})
    assert_same_response(Pu, ref, rtol=1e-12, omega=np.logspace(-1, 3, 200))
    d = np.array([[0.5, 0.0], [0.0, -0.9]])
    Hg, Hw = response(G), response(W)[0, 0]
    expected = np.einsum("ijk,jlk->ilk", np.eye(2)[:, :, None] + Hw * d[:, :, None], Hg)
    assert_same_response(lft(Pu, d), expected)


def test_additive_uncertainty():
    G = mimo_plant()
    Pu = additive(G, 0.2)
    d = np.array([[0.3, -0.4], [0.1, 0.9]])
    expected = response(G) + (0.2 * d)[:, :, None]
    assert_same_response(lft(Pu, d), expected)
    assert_same_response(lft(Pu, np.zeros((2, 2))), G, rtol=1e-13)


@pytest.mark.parametrize("builder", [input_multiplicative, output_multiplicative, additive])
def test_weight_and_plant_validation(builder):
    G = mimo_plant()
    with pytest.raises(ValueError, match=r"weight has 3 inputs and 3 outputs, but G has 2"):
        builder(G, np.eye(3))
    with pytest.raises(ValueError, match="NaN or infinite"):
        builder(G, np.nan)
    with pytest.raises(TypeError, match="Parameter weight"):
        builder(G, True)
    with pytest.raises(TypeError, match="Parameter weight"):
        builder(G, "ten percent")
    with pytest.raises(TypeError, match="Parameter G"):
        builder("G", 0.1)
    with pytest.raises(TypeError, match="Parameter G"):
        builder(2.0, 0.1)


# ---------------------------------------------------------------------------
# numerator-denominator uncertainty (thesis 6.3, Figure 33)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("params", [None, PendulumParameters(
    m=0.3, J_p=0.05, l_p=0.35, l_a=0.21, g=9.7)])
@pytest.mark.parametrize("d", [-1.0, -0.6, -0.13, 0.0, 0.5, 1.0])
def test_numerator_denominator_is_the_perturbed_pendulum(params, d):
    q = params or PendulumParameters.from_json()
    Pu = numerator_denominator(params, relative=0.3)
    G = lft(Pu, d)
    b = q.b_u * (1 + 0.3 * d)
    s = 1j * OMEGA
    H = response(G)
    np.testing.assert_allclose(H[0, 0], b / (s ** 2 - q.g * b), rtol=1e-9)
    np.testing.assert_allclose(H[1, 0], 1 / (q.l_a * s ** 2), rtol=1e-9)
    poles = np.sort(G.poles().real)
    np.testing.assert_allclose(poles, [-np.sqrt(q.g * b), 0, 0, np.sqrt(q.g * b)],
                               rtol=0, atol=1e-9 * np.sqrt(q.a_g))


def test_numerator_denominator_nominal_and_structure():
    Pu = numerator_denominator()
    assert Pu.input_labels == ["pertin", "u"]
    assert Pu.output_labels == ["pertout", "theta", "phi"]
    # one uncertainty channel: Figure 33's g makes a single scalar enough
    assert (Pu.ninputs, Pu.noutputs) == (2, 3)
    G0 = lft(Pu, 0.0)
    G = pendulum_linear()
    for got, expected in zip((G0.A, G0.B, G0.C, G0.D), (G.A, G.B, G.C, G.D)):
        np.testing.assert_array_equal(got, expected)
    assert G0.input_labels == ["u"] and G0.output_labels == ["theta", "phi"]
    np.testing.assert_array_equal(numerator_denominator_blk(), [[1, 1]])
    np.testing.assert_array_equal(numerator_denominator_blk(real=True), [[-1, 0]])


def test_numerator_denominator_relative_size():
    q = PendulumParameters.from_json()
    for rel in (0.05, 0.3, 0.9):
        G = lft(numerator_denominator(relative=rel), -1.0)
        np.testing.assert_allclose(complex(G(10j)[0, 0]),
                                   q.b_u * (1 - rel) / (-100 - q.g * q.b_u * (1 - rel)),
                                   rtol=1e-12)


def test_numerator_denominator_complex_delta_at_a_frequency():
    # The thesis' mu-Tools could only use complex blocks: a complex delta of
    # modulus 1 is a complex perturbation of b_u, evaluated as a matrix LFT.
    q = PendulumParameters.from_json()
    Pu = numerator_denominator()
    w, d = 3.0, np.exp(0.8j)
    got = lft(np.asarray(Pu(1j * w)), np.array([[d]]))
    b = q.b_u * (1 + 0.3 * d)
    np.testing.assert_allclose(got[0, 0], b / ((1j * w) ** 2 - q.g * b), rtol=1e-12)


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(relative=0.0), ValueError, r"Parameter relative should be finite and > 0"),
    (dict(relative=-0.3), ValueError, r"Parameter relative should be finite and > 0"),
    (dict(relative=1.0), ValueError, r"relative is 1.0 but should be below 1"),
    (dict(relative=np.nan), ValueError, r"relative"),
    (dict(relative="30 %"), TypeError, r"relative"),
    (dict(relative=True), TypeError, r"relative"),
    (dict(p="qube"), TypeError, r"PendulumParameters or None"),
])
def test_numerator_denominator_validation(kwargs, error, message):
    with pytest.raises(error, match=message):
        numerator_denominator(**kwargs)


def test_numerator_denominator_blk_validation():
    with pytest.raises(TypeError, match="Parameter real should be True or False"):
        numerator_denominator_blk(real="yes")
