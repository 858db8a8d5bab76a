"""Exercise checkers: each accepts a correct answer and rejects a wrong one
with a message that says what is wrong in engineering terms.

The correct answers are built independently of the checkers' references:
closed forms (peaks of second-order systems, DC gains of observers, weight
crossovers), an SVD at the peak frequency, the C-parametrisation written out
with python-control algebra, and the thesis' own designs as the lead measured
them (designs_api notes: pendulum-input raises no reference alarm,
pendulum-overweighted does, thesis Figure 35)."""
import types

import numpy as np
import pytest
import control

import fourdof_edu as fd
from fourdof_edu import designs
from fourdof_edu.diagnosis import observer_residual
from fourdof_edu.exercises import (
    Feedback, check_alarm_isolation, check_assumptions_fixed,
    check_c_parametrisation, check_destabilising_delta, check_hinf_norm,
    check_low_frequency_tracking, check_mu_bounds, check_no_reference_alarm,
    check_pendulum_upright, check_reduced_controller, check_residual_generator,
    check_sampling_period, check_tradeoff_choice, check_weight_design,
    check_fault_scenario, check_largest, check_mu_prediction)
from fourdof_edu.norms import h2norm
from fourdof_edu.simulate import Scenario, Fault, step, ramp


def run(a1, a2, t=np.linspace(0, 300, 3001)):
    return types.SimpleNamespace(t=t, a=np.column_stack([a1(t), a2(t)]))


def bump(t0):
    return lambda t: np.exp(-((t - t0) / 5.0) ** 2)


# ----------------------------------------------------------------------------
# check_alarm_isolation and Feedback (chapter 07)
# ----------------------------------------------------------------------------

def test_isolation_checker_accepts_an_isolated_fault():
    fb = check_alarm_isolation(run(bump(150), lambda t: 0.05 * bump(150)(t)), 0, (100, 300))
    assert fb.passed and "isolated" in fb.message
    assert bool(fb) is True and repr(fb).startswith("PASSED")


def test_isolation_checker_names_the_false_alarm_and_the_fix():
    fb = check_alarm_isolation(run(bump(150), lambda t: 0.6 * bump(150)(t)), 0, (100, 300))
    assert not fb.passed
    assert "alarm 2 reaches 60%" in fb.message and "false alarm" in fb.message
    assert "W_f" in fb.message and "W_n" in fb.message
    assert repr(fb).startswith("NOT YET")


def test_isolation_checker_notices_an_alarm_that_does_not_react():
    fb = check_alarm_isolation(run(lambda t: 0 * t, bump(150)), 0, (100, 300))
    assert not fb.passed and "hardly reacts" in fb.message


def test_isolation_checker_notices_the_wrong_alarm_tracking_the_fault():
    # the answer's alarms are swapped: alarm 2 follows the fault of alarm 1
    fb = check_alarm_isolation(run(lambda t: 0.02 * bump(150)(t), bump(150)), 0, (100, 300))
    assert not fb.passed and "the wrong alarm" in fb.message and "which fault" in fb.message


def test_isolation_checker_ignores_what_happens_outside_the_window():
    # a large alarm-2 excursion before the fault is not the fault's doing
    fb = check_alarm_isolation(run(bump(150), bump(20)), 0, (100, 300))
    assert fb.passed


def test_isolation_checker_validates_its_arguments():
    sim = run(bump(150), bump(150))
    with pytest.raises(TypeError, match="Parameter sim should be a simulation"):
        check_alarm_isolation(object(), 0, (0, 1))
    with pytest.raises(ValueError, match="Parameter alarm should be an alarm index in 0..1"):
        check_alarm_isolation(sim, 2, (100, 300))
    with pytest.raises(ValueError, match="Parameter window .* holds no time point"):
        check_alarm_isolation(sim, 0, (400, 500))


def test_feedback_is_a_frozen_record():
    fb = Feedback(False, "try again")
    with pytest.raises(Exception):
        fb.passed = True


# ----------------------------------------------------------------------------
# check_residual_generator (chapter 01)
# ----------------------------------------------------------------------------

G1 = control.ss(-1.0, 1.0, 1.0, 0.0)          # 1/(s + 1)


def observer(G, L, B_u=None):
    """r = y - C xhat with xhat' = A xhat + B_u u + L (y - C xhat): by hand."""
    A, B, C = G.A, G.B if B_u is None else B_u, G.C
    return control.ss(A - L @ C, np.hstack([B, L]), -C, np.hstack([0 * G.D, np.eye(G.noutputs)]))


def test_residual_checker_accepts_an_observer_with_the_right_dc_gain():
    R = observer(G1, np.array([[3.0]]))              # error pole at -4
    # a constant actuator fault: r(0) = C (L C - A)^-1 B = 1/4
    fb = check_residual_generator(R, G1, fault=("actuator", 0), dc_gain=[0.25],
                                  settling_time=1.0)
    assert fb.passed, fb.message
    assert "ignores u" in fb.message and "settles in about 1 s" in fb.message
    # the library's observer is the same residual generator
    assert check_residual_generator(observer_residual(G1, poles=[-4]), G1,
                                    fault=("actuator", 0), dc_gain=[0.25]).passed


def test_residual_checker_notices_a_residual_that_sees_the_control_signal():
    R = observer(G1, np.array([[3.0]]), B_u=np.zeros((1, 1)))   # B u forgotten
    fb = check_residual_generator(R, G1)
    assert not fb.passed
    assert "reacts to the control signal" in fb.message and "false alarms" in fb.message


def test_residual_checker_names_slow_unstable_and_miscalibrated_residuals():
    slow = check_residual_generator(observer(G1, np.array([[0.0]])), G1, settling_time=1.0)
    assert not slow.passed and "too slow" in slow.message and "4 s" in slow.message
    unstable = check_residual_generator(observer(G1, np.array([[-2.0]])), G1)
    assert not unstable.passed and "unstable (pole at 1)" in unstable.message
    scaled = check_residual_generator(4 * observer(G1, np.array([[3.0]])), G1,
                                      fault=("actuator", 0), dc_gain=[0.25])
    assert not scaled.passed and "shows 1 instead of 0.25" in scaled.message


def test_residual_checker_notices_a_cross_alarm():
    # two decoupled first-order channels, but the alarms are mixed by a static matrix
    G = fd.daug(fd.nd2sys([1], [1, 1]), fd.nd2sys([1], [1, 2]))
    R = observer(G, np.diag([3.0, 3.0]))         # error poles -4 and -5
    M0 = np.diag([1 / 4, 1 / 5])                 # DC fault-to-residual gains, by hand
    good = np.linalg.inv(M0) * R
    assert check_residual_generator(good, G, fault=("actuator", 0), dc_gain=[1, 0]).passed
    mixed = np.array([[1, 0], [0.5, 1]]) @ np.linalg.inv(M0) * R
    fb = check_residual_generator(mixed, G, fault=("actuator", 0), dc_gain=[1, 0])
    assert not fb.passed and "cross alarm" in fb.message and "residual 2" in fb.message


def test_residual_checker_validates_its_arguments():
    R = observer(G1, np.array([[3.0]]))
    with pytest.raises(ValueError, match="Parameter R has 1 inputs but should have"):
        check_residual_generator(control.ss(-1, 1, 1, 0), G1)
    with pytest.raises(ValueError, match="Parameter dc_gain needs fault"):
        check_residual_generator(R, G1, dc_gain=[1])
    with pytest.raises(ValueError, match="Parameter dc_gain has 2 entries"):
        check_residual_generator(R, G1, fault=("actuator", 0), dc_gain=[1, 0])
    with pytest.raises(ValueError, match="Parameter settling_time"):
        check_residual_generator(R, G1, settling_time=-1)


# ----------------------------------------------------------------------------
# check_c_parametrisation (chapter 02)
# ----------------------------------------------------------------------------

G2 = fd.nd2sys([2], [1, 3, 2])
# alarm a = y/(s + 1), PI control u = (1 + 1/s)(r - y), one shared integrator
K2 = fd.FourDOF(control.ss([[0, 0], [0, -1]], [[1, -1], [0, 1]], [[0, 1], [1, 0]],
                           [[0, 0], [1, -1]]), n_r=1, n_y=1, n_a=1, n_u=1)


def c_blocks(sign):
    """The thesis 3.3.1 formulas written out with python-control (sign=+1)."""
    K11, K12, K21, K22 = K2.K11, K2.K12, K2.K21, K2.K22
    So = control.feedback(1, G2 * K22, sign=sign)
    return [[K11 + K12 * So * G2 * K21, K12 * So], [So * K21, So * K22]]


def test_c_checker_accepts_the_formulas_written_out():
    fb = check_c_parametrisation(c_blocks(+1), K2, G2)
    assert fb.passed, fb.message
    assert "C is stable" in fb.message and "k_from_c(C, G) gives back K" in fb.message
    # and the library's own answer, as a FourDOF
    assert check_c_parametrisation(fd.c_from_k(K2, G2), K2, G2).passed


def test_c_checker_names_the_sign_mistake_and_the_forgotten_loop():
    fb = check_c_parametrisation(c_blocks(-1), K2, G2)
    assert not fb.passed
    assert "C12 is not K12 (I - G K22)^-1" in fb.message
    assert "negative-feedback formula" in fb.message and "positive feedback" in fb.message
    same = check_c_parametrisation(K2, K2, G2)
    assert not same.passed and "yours equals K12" in same.message


def test_c_checker_names_only_the_wrong_block():
    blocks = c_blocks(+1)
    blocks[1][1] = 2 * blocks[1][1]
    fb = check_c_parametrisation(blocks, K2, G2)
    assert not fb.passed
    assert "C22 is not" in fb.message and "C11 is not" not in fb.message
    # a direction and a rounded size, not the right value
    assert "about 100 % too large" in fb.message and "should be" not in fb.message


def test_c_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="Parameter G has unstable poles at 1"):
        check_c_parametrisation(c_blocks(+1), K2, fd.nd2sys([1], [1, -1]))
    with pytest.raises(ValueError, match=r"Parameter C\[0\]\[1\] \(C12\) has 1 outputs and 2"):
        blocks = c_blocks(+1)
        blocks[0][1] = control.ss(-1, [[1, 1]], 1, [[0, 0]])
        check_c_parametrisation(blocks, K2, G2)
    with pytest.raises(TypeError, match="2x2 nested list"):
        check_c_parametrisation([1, 2, 3], K2, G2)


# ----------------------------------------------------------------------------
# check_hinf_norm (chapter 03)
# ----------------------------------------------------------------------------

ZETA = 0.01
G3 = fd.nd2sys([1], [1, 2 * ZETA, 1]) * control.ss([], [], [], [[1.0, 0.5], [0.3, 1.0]])
NORM3 = np.linalg.norm([[1.0, 0.5], [0.3, 1.0]], 2) / (2 * ZETA * np.sqrt(1 - ZETA**2))


def test_norm_checker_accepts_the_closed_form():
    fb = check_hinf_norm(NORM3, G3)
    assert fb.passed, fb.message


def test_norm_checker_explains_a_grid_value():
    w = np.logspace(-2, 2, 500)
    grid = max(np.linalg.norm(G3(1j * x), 2) for x in w)
    assert grid < 0.9 * NORM3                    # the grid misses the narrow peak
    fb = check_hinf_norm(grid, G3)
    assert not fb.passed and "below the norm" in fb.message and "grid" in fb.message
    assert "Hamiltonian" in fb.message


def test_norm_checker_recognises_the_frobenius_norm():
    frob = np.linalg.norm([[1.0, 0.5], [0.3, 1.0]]) / (2 * ZETA * np.sqrt(1 - ZETA**2))
    fb = check_hinf_norm(frob, G3)
    assert not fb.passed and "above the norm" in fb.message and "Frobenius" in fb.message


ENTRY3 = 1 / (2 * ZETA * np.sqrt(1 - ZETA**2))        # the largest entry, |g| alone


@pytest.mark.parametrize("label, value, cause", [
    # 1/(2 zeta): the gain at the natural frequency, sqrt(1 - zeta^2) dropped
    ("no sqrt(1 - zeta^2)", np.linalg.norm([[1.0, 0.5], [0.3, 1.0]], 2) / (2 * ZETA),
     "natural frequency"),
    ("SISO thinking", ENTRY3, "single entry"),
    ("sum of the entries", 2.8 * ENTRY3, "sum over the entries"),
    ("bisection stopped early, upper end", NORM3 * (1 + 2e-4), "upper end of a bisection"),
    ("bisection stopped early, lower end", NORM3 * (1 - 2e-4), "lower end of a bisection"),
    ("DC gain", np.linalg.norm([[1.0, 0.5], [0.3, 1.0]], 2), "DC gain"),
])
def test_norm_checker_names_the_cause_of_each_typical_mistake(label, value, cause):
    fb = check_hinf_norm(value, G3)
    assert not fb.passed and cause in fb.message, (label, fb.message)
    # and it does not give the norm away
    assert f"{NORM3:.4g}" not in fb.message and f"{NORM3:.3g}" not in fb.message


def test_norm_checker_recognises_the_h2_norm():
    h2 = h2norm(G3)
    # independent: ||g M0||_2^2 = ||M0||_F^2 / (4 zeta) for g = 1/(s^2 + 2 zeta s + 1)
    assert abs(h2 - np.linalg.norm([[1.0, 0.5], [0.3, 1.0]]) / np.sqrt(4 * ZETA)) < 1e-8 * h2
    fb = check_hinf_norm(h2, G3)
    assert not fb.passed and "H2 norm" in fb.message and "frequency grid" not in fb.message


def test_norm_checker_says_the_size_coarsely():
    fb = check_hinf_norm(ENTRY3, G3)                 # 29 % low
    assert "about 30 % below" in fb.message


def test_norm_checker_on_an_unstable_system():
    unstable = fd.nd2sys([1], [1, -1])
    assert check_hinf_norm(np.inf, unstable).passed
    fb = check_hinf_norm(1.0, unstable)       # |1/(jw - 1)| peaks at 1
    assert not fb.passed and "infinite" in fb.message and "L-infinity" in fb.message
    assert not check_hinf_norm(np.inf, G3).passed


def test_norm_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="a norm is a number >= 0"):
        check_hinf_norm(-1.0, G3)
    with pytest.raises(TypeError, match="Parameter value should be a real number"):
        check_hinf_norm("big", G3)
    with pytest.raises(ValueError, match="Parameter rtol"):
        check_hinf_norm(1.0, G3, rtol=2)


# ----------------------------------------------------------------------------
# check_destabilising_delta (chapter 04)
# ----------------------------------------------------------------------------

# M = 2 / (s^2 + 0.4 s + 1) [1 0.5; 0 1]: peak at sqrt(1 - 2 zeta^2), zeta = 0.2
M4 = fd.nd2sys([2], [1, 0.4, 1]) * control.ss([], [], [], [[1.0, 0.5], [0.0, 1.0]])
W4 = np.sqrt(1 - 2 * 0.2**2)


def svd_delta(scale=1.0, extra=0.0):
    U, s, Vh = np.linalg.svd(M4(1j * W4))
    v1, u1, v2, u2 = Vh[0].conj(), U[:, 0], Vh[1].conj(), U[:, 1]
    return scale * np.outer(v1, u1.conj()) / s[0] + extra * np.outer(v2, u2.conj()), s[0]


def test_delta_checker_accepts_the_svd_construction():
    Delta, s1 = svd_delta()
    fb = check_destabilising_delta(M4, Delta)
    assert fb.passed, fb.message
    assert f"{1 / s1:.6g}" in fb.message and "tight" in fb.message


def test_delta_checker_accepts_a_real_constant_delta_at_dc():
    M = control.ss(-1.0, 1.0, 2.0, 0.0)
    fb = check_destabilising_delta(M, [[0.5]])
    assert fb.passed and "s = 0" in fb.message


def test_delta_checker_rejects_wrong_direction_too_small_and_too_large():
    _, s1 = svd_delta()
    wrong_dir = check_destabilising_delta(M4, np.eye(2) / s1)
    assert not wrong_dir.passed and "stays invertible" in wrong_dir.message
    small = check_destabilising_delta(M4, svd_delta(0.5)[0])
    assert not small.passed and "smaller than 1/||M||_inf" in small.message
    large = check_destabilising_delta(M4, svd_delta(1.0, extra=2.0 / s1)[0])
    assert not large.passed and "larger than 1/||M||_inf" in large.message


def test_delta_checker_rejects_an_unstable_perturbation():
    Delta = fd.nd2sys([1], [1, -1]) * control.ss([], [], [], np.eye(2))
    fb = check_destabilising_delta(M4, Delta)
    assert not fb.passed and "Delta is unstable" in fb.message


def test_delta_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="Parameter Delta has shape"):
        check_destabilising_delta(M4, np.eye(3))
    with pytest.raises(ValueError, match="Parameter M is unstable"):
        check_destabilising_delta(fd.nd2sys([1], [1, -1]), 1.0)
    with pytest.raises(ValueError, match="Parameter Delta has 1 outputs"):
        check_destabilising_delta(M4, control.ss(-1, [[1, 1]], 1, [[0, 0]]))


# ----------------------------------------------------------------------------
# check_weight_design (chapters 04 and 10)
# ----------------------------------------------------------------------------

# (0.5 s + 10)/(s + 1): DC 10, HF 0.5, |W(jw)| = 1 at w^2 = 99 / 0.75
W_ERR = fd.nd2sys([0.5, 10], [1, 1])
W_ERR_CROSS = np.sqrt(99 / 0.75)


def test_weight_checker_accepts_a_weight_that_meets_its_specification():
    fb = check_weight_design(W_ERR, dc_gain=10, crossover=W_ERR_CROSS, hf_gain=0.5,
                             role="error", rtol=1e-6)
    assert fb.passed, fb.message
    assert f"{W_ERR_CROSS:.3g} rad/s" in fb.message


def test_weight_checker_speaks_of_steady_state_error_and_bandwidth():
    fb = check_weight_design(W_ERR, dc_gain=20, crossover=W_ERR_CROSS / 2, role="error")
    assert not fb.passed
    assert "steady-state control error would be allowed up to 10 % instead of 5 %" in fb.message
    assert "2 times faster than specified" in fb.message


def test_weight_checker_control_and_noise_weights_must_not_roll_off():
    low_pass = fd.nd2sys([1], [1, 1])
    fb = check_weight_design(low_pass, role="control")
    assert not fb.passed and "rolls off" in fb.message and "punished at all frequencies" in fb.message
    noise = check_weight_design(low_pass, role="noise")
    assert not noise.passed and "noise-free" in noise.message
    assert check_weight_design(fd.nd2sys([1, 5e-5], [1, 100]), role="control").passed


def test_weight_checker_refuses_integrators_unstable_and_improper_weights():
    integ = check_weight_design(fd.nd2sys([1], [1, 0]))
    assert not integ.passed and "integrator" in integ.message and "1/(s + 1e-4)" in integ.message
    unst = check_weight_design(fd.nd2sys([1], [1, -2]))
    assert not unst.passed and "unstable (pole at 2)" in unst.message
    improper = check_weight_design(control.tf([1, 0], [1]))
    assert not improper.passed and "improper" in improper.message


def test_weight_checker_uncertainty_role():
    fb = check_weight_design(fd.makeweight(0.05, 20, 2), dc_gain=0.1, role="uncertainty")
    assert not fb.passed and "5 % instead of 10 %" in fb.message and "optimistic" in fb.message


def test_weight_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="Parameter role should be one of"):
        check_weight_design(W_ERR, role="sensor")
    with pytest.raises(ValueError, match="Parameter W should be a SISO weight"):
        check_weight_design(np.eye(2))
    with pytest.raises(ValueError, match="Parameter crossover should be finite and > 0"):
        check_weight_design(W_ERR, crossover=0)


# ----------------------------------------------------------------------------
# check_assumptions_fixed (chapter 05)
# ----------------------------------------------------------------------------

G5 = fd.nd2sys([10], [1, 11, 10])


def plant5(We, Wn):
    return fd.sysic({"G": G5, "We": We, "Wu": 0.1, "Wn": Wn, "Wd": fd.nd2sys([1], [1, 1]),
                     "Wa": 0.01},
                    inputvar="[f; n; r; a; u]", outputvar="[We; Wu; Wd; Wa; r; G + Wn]",
                    input_to={"G": "[u + f]", "We": "[G - r]", "Wu": "[u]", "Wn": "[n]",
                              "Wd": "[a - f]", "Wa": "[a]"})


def test_assumption_checker_accepts_a_repaired_plant_and_verifies_it():
    fb = check_assumptions_fixed(plant5(fd.nd2sys([1], [1, 1e-3]), 0.01), 2, 2)
    assert fb.passed, fb.message
    assert "A1 to A4 hold" in fb.message and "stable" in fb.message


def test_assumption_checker_passes_on_the_synthesis_message():
    no_noise = check_assumptions_fixed(plant5(fd.nd2sys([1], [1, 0]), 0.0), 2, 2)
    assert not no_noise.passed and "A2" in no_noise.message and "W_n" in no_noise.message
    integrator = check_assumptions_fixed(plant5(fd.nd2sys([1], [1, 0]), 0.01), 2, 2)
    assert not integrator.passed and "A1" in integrator.message
    assert "1/s -> 1/(s + 1e-4)" in integrator.message


def test_assumption_checker_names_an_unpenalised_control():
    P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
                   [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    fb = check_assumptions_fixed(P[[0, 2], :], 1, 1)     # the control output removed
    assert not fb.passed and "A2" in fb.message


def test_assumption_checker_validates_its_arguments():
    with pytest.raises(TypeError, match="Parameter P should be"):
        check_assumptions_fixed("P", 1, 1)


# ----------------------------------------------------------------------------
# check_mu_bounds (chapter 06)
# ----------------------------------------------------------------------------

# det(I - M diag(d1, d2)) = (1 - d1)(1 - d2) - d1 d2 for M = [[1, 10], [0.1, 1]],
# so with |d1| = |d2| = d the smallest root is d = 1/2: mu = 2 (sigma_max is 10.1)
M6 = np.array([[1.0, 10.0], [0.1, 1.0]])
BLK6 = [[1, 1], [1, 1]]


def test_mu_checker_accepts_the_hand_computed_value():
    fb = check_mu_bounds(M6, BLK6, 2.0, 2.0)
    assert fb.passed, fb.message
    d = np.linalg.det(np.eye(2) - M6 @ np.diag([0.5, 0.5]))
    assert abs(d) < 1e-12                       # the perturbation behind the value


def test_mu_checker_rejects_the_unstructured_bound_and_a_false_upper_bound():
    smax = np.linalg.norm(M6, 2)
    fb = check_mu_bounds(M6, BLK6, smax, smax)
    assert not fb.passed and "not a lower bound" in fb.message and "sigma_max(M)" in fb.message
    fb = check_mu_bounds(M6, BLK6, 1.0, 1.5)
    assert not fb.passed and "not an upper bound" in fb.message and "commutes" in fb.message


def test_mu_checker_names_the_spectral_radius():
    # three complex scalars: rho(M) <= mu (Q = I), so rho is not an upper bound here
    rng = np.random.default_rng(6)
    M = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    rho = max(abs(np.linalg.eigvals(M)))
    fb = check_mu_bounds(M, [[1, 1]] * 3, rho, rho)
    assert not fb.passed and "spectral radius" in fb.message


def _mu_seed25():
    rng = np.random.default_rng(25)
    M0 = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    D0 = np.diag([1.0, 10.0, 0.1])
    return D0 @ M0 @ np.linalg.inv(D0)


def test_mu_checker_teaches_local_maxima_where_a_single_start_fails():
    # the data of exercise 06: rho(Q M) has a local maximum that a single start
    # of Nelder-Mead from Q = I stops at, far below mu
    import scipy.optimize
    M = _mu_seed25()

    def rho(th):
        return max(abs(np.linalg.eigvals(np.exp(1j * np.r_[th, 0.0])[:, None] * M)))

    opts = dict(xatol=1e-10, fatol=1e-12)
    single = -scipy.optimize.minimize(lambda th: -rho(th), np.zeros(2), method="Nelder-Mead",
                                      options=opts).fun
    # independent global maximum: a dense phase grid, refined from its best point
    th = np.linspace(0, 2 * np.pi, 121)
    best = max(((a, b) for a in th for b in th), key=rho)
    brute = -scipy.optimize.minimize(lambda t: -rho(t), best, method="Nelder-Mead",
                                     options=opts).fun
    assert single < 0.95 * brute                     # the single start really is stuck
    fb = check_mu_bounds(M, [[1, 1]] * 3, single, brute)
    assert not fb.passed and "local maxima" in fb.message and "grid of phases" in fb.message
    assert f"{brute:.4g}" not in fb.message         # no value given away
    assert check_mu_bounds(M, [[1, 1]] * 3, brute, brute).passed


def test_mu_checker_asks_for_tight_bounds():
    fb = check_mu_bounds(M6, BLK6, 1.5, 2.5)
    assert not fb.passed and "valid but about 20 % too high" in fb.message
    assert "valid but about 20 % too low" in fb.message and "2.0" not in fb.message
    assert check_mu_bounds(M6, BLK6, 1.5, 2.5, rtol=0.3).passed
    inverted = check_mu_bounds(M6, BLK6, 2.0, 1.9)
    assert not inverted.passed and "above your upper bound" in inverted.message


def test_mu_checker_does_not_claim_an_optimiser_was_used():
    # a hand-picked (no optimiser) lower bound: rho(M), Q = I, which is valid and below mu
    M = _mu_seed25()
    rho = max(abs(np.linalg.eigvals(M)))
    fb = check_mu_bounds(M, [[1, 1]] * 3, rho, rho * 10)
    assert not fb.passed and "too low" in fb.message, fb.message
    assert "a local optimiser from a single start stops" not in fb.message
    assert "if you used a local optimiser" in fb.message, fb.message


def test_mu_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="Parameter M has shape"):
        check_mu_bounds(np.ones((2, 2, 2)), BLK6, 1, 2)
    with pytest.raises(ValueError, match="Parameter lower is"):
        check_mu_bounds(M6, BLK6, -1, 2)
    with pytest.raises((ValueError, TypeError)):
        check_mu_bounds(M6, [[3, 3]], 1, 2)     # blk does not fit M


# ----------------------------------------------------------------------------
# check_pendulum_upright, check_no_reference_alarm (chapters 07, 08)
# ----------------------------------------------------------------------------

T8 = np.linspace(0, 50, 5001)


def pendulum_run(theta):
    return types.SimpleNamespace(t=T8, y=np.column_stack([theta, 0 * T8]))


def test_upright_checker():
    ok = check_pendulum_upright(pendulum_run(0.05 * np.exp(-(T8 - 5) ** 2)))
    assert ok.passed and "0.05 rad" in ok.message
    tilted = check_pendulum_upright(pendulum_run(0.2 * np.exp(-(T8 - 5) ** 2)))
    assert not tilted.passed and "0.2 rad" in tilted.message and "linearised" in tilted.message
    fell = check_pendulum_upright(pendulum_run(np.clip(T8 - 10, 0, 3)))
    assert not fell.passed and "fell" in fell.message
    blew = check_pendulum_upright(pendulum_run(np.where(T8 > 20, np.nan, 0.0)))
    assert not blew.passed and "blew up" in blew.message
    # a diverging loop (a sampling period too long): no absurd angle, and the
    # advice is about the loop, not about the weights
    diverged = check_pendulum_upright(pendulum_run(1e-3 * np.exp(T8)))
    assert not diverged.passed and "unstable" in diverged.message
    assert "sampling period" in diverged.message and "degrees" not in diverged.message


def test_upright_checker_validates_its_arguments():
    with pytest.raises(TypeError, match="fields t and y"):
        check_pendulum_upright(types.SimpleNamespace(t=T8))
    with pytest.raises(ValueError, match="Parameter angle should be an output index"):
        check_pendulum_upright(pendulum_run(0 * T8), angle=2)


def alarm_run(a):
    return types.SimpleNamespace(t=T8, a=a[:, None])


def test_reference_alarm_checker_judges_the_change_after_the_step():
    tracking = 0.9 * (T8 > 15)                  # a fault alarm that stays up
    tau = np.clip(T8 - 35, 0, None)
    kick = tau * np.exp(-tau)                   # the alarm's answer to the step, peak 1/e
    quiet = alarm_run(tracking + 0.01 * kick)
    assert check_no_reference_alarm(quiet, 0.01, 35, 5).passed
    loud = alarm_run(tracking + 0.05 * kick)
    fb = check_no_reference_alarm(loud, 0.01, 35, 5)
    assert not fb.passed and "false alarm on a reference change" in fb.message
    assert "W_c" in fb.message and "W_d" in fb.message and "t = 35" in fb.message


def test_reference_alarm_checker_names_the_alarm_that_fires():
    tau = np.clip(T8 - 35, 0, None)
    kick = tau * np.exp(-tau)
    sim = types.SimpleNamespace(t=T8, a=np.column_stack([0.001 * kick, 0.05 * kick]))
    fb = check_no_reference_alarm(sim, [0.01, 0.01], 35, 5)
    assert not fb.passed and "alarm 2 crosses" in fb.message and "alarm 1 crosses" not in fb.message


def test_reference_alarm_checker_on_the_thesis_designs():
    # thesis 6.2.1 (no reference alarm) against 6.4, Figure 35 (a false alarm at t = 35)
    for name, expected in (("pendulum-input", True), ("pendulum-overweighted", False)):
        d = designs.build(name)
        sim = d.simulate(d.synthesize("hinf"))
        fb = check_no_reference_alarm(sim, d.threshold(sim), 35, 5)
        assert fb.passed is expected, (name, fb.message)


def test_reference_alarm_checker_validates_its_arguments():
    sim = alarm_run(0 * T8)
    with pytest.raises(ValueError, match="Parameter reference_time = 60 is outside"):
        check_no_reference_alarm(sim, 0.1, 60, 5)
    with pytest.raises(ValueError, match="Parameter threshold should be finite and > 0"):
        check_no_reference_alarm(sim, 0.0, 35, 5)
    with pytest.raises(ValueError, match="Parameter window"):
        check_no_reference_alarm(sim, 0.1, 35, -1)
    with pytest.raises(ValueError, match="Parameter sim.a contains NaN"):
        check_no_reference_alarm(alarm_run(np.where(T8 > 36, np.nan, 0.0)), 0.1, 35, 5)


# ----------------------------------------------------------------------------
# check_low_frequency_tracking (chapter 09)
# ----------------------------------------------------------------------------

FAULT9 = np.clip((T8 - 5) / 10, 0, 1)


def lf_run(a, gain=1.1):
    return types.SimpleNamespace(t=T8, f=FAULT9[:, None], a=a[:, None],
                                 scenario=types.SimpleNamespace(input_gain=gain))


def test_tracking_checker_accepts_an_alarm_at_the_fault_level():
    fb = check_low_frequency_tracking(lf_run(FAULT9 / 1.1), (25, 50))
    assert fb.passed and "tracks the fault's level" in fb.message
    assert "f/1.1" in fb.message                 # the model error is explained


def test_tracking_checker_recognises_a_band_pass_alarm_and_an_offset():
    band = check_low_frequency_tracking(lf_run(np.gradient(FAULT9, T8)), (25, 50))
    assert not band.passed and "changes only" in band.message and "low-pass W_d" in band.message
    off = check_low_frequency_tracking(lf_run(0.7 * FAULT9), (25, 50))
    assert not off.passed and "30% off" in off.message


def test_tracking_checker_notices_an_alarm_that_settles_too_late():
    slow = FAULT9 / 1.1 * (1 - np.exp(-np.clip(T8 - 5, 0, None) / 15))
    fb = check_low_frequency_tracking(lf_run(slow), (25, 50))
    assert not fb.passed and "does not settle" in fb.message and "t = 25" in fb.message


def test_tracking_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="zero in the window"):
        check_low_frequency_tracking(lf_run(FAULT9), (0, 4))
    with pytest.raises(ValueError, match="Parameter fault should be a fault column index"):
        check_low_frequency_tracking(lf_run(FAULT9), (25, 50), fault=1)
    with pytest.raises(ValueError, match="t_start < t_stop"):
        check_low_frequency_tracking(lf_run(FAULT9), (50, 25))


# ----------------------------------------------------------------------------
# check_tradeoff_choice (chapter 10)
# ----------------------------------------------------------------------------

def test_tradeoff_checker_lower_diagnosis_band_removes_the_false_alarm():
    # thesis 6.2.2: with W_d at lower frequencies a larger control weight gives
    # no false alarm on the reference change, at the price of a slower alarm
    ow = designs.build("pendulum-overweighted")
    low = designs.build("pendulum-input-low")
    keep = {"Wc": ow.weights["Wc"]}
    fixed = designs.build("pendulum-overweighted", Wd=low.weights["Wd"])
    fb = check_tradeoff_choice(fixed, keep=keep, max_delay=1.5)
    assert fb.passed, fb.message
    assert "no alarm on the reference change" in fb.message and "upright" in fb.message
    slow = check_tradeoff_choice(fixed.synthesize("hinf"), keep=keep, max_delay=0.5)
    assert not slow.passed and "later than the required 0.5 s" in slow.message


def test_tradeoff_checker_names_the_reference_alarm_of_figure_35():
    fb = check_tradeoff_choice(designs.build("pendulum-overweighted"), max_delay=1.5)
    assert not fb.passed and "on the reference change" in fb.message and "W_c" in fb.message


def test_tradeoff_checker_refuses_to_give_up_the_control_weight():
    ow = designs.build("pendulum-overweighted")
    fb = check_tradeoff_choice(designs.build("pendulum-input"), keep={"Wc": ow.weights["Wc"]})
    assert not fb.passed and "you changed Wc" in fb.message


def test_tradeoff_checker_advice_respects_the_weight_the_task_keeps():
    # exercise 10 unchanged: the advice must not be "change W_c" when keep= forbids it
    ow = designs.build("pendulum-overweighted")
    fb = check_tradeoff_choice(ow, keep={"Wc": ow.weights["Wc"]}, max_delay=1.5)
    assert not fb.passed and "on the reference change" in fb.message
    assert "W_c smaller" not in fb.message and "keeps W_c" in fb.message, fb.message
    # and that advice is one the checker accepts: the same W_c with the thesis' slower W_d
    # (6.2.2, pendulum-input-low) is not refused for changing W_c
    low = designs.build("pendulum-overweighted",
                        Wd=designs.build("pendulum-input-low").weights["Wd"])
    assert "you changed" not in check_tradeoff_choice(low, keep={"Wc": ow.weights["Wc"]},
                                                      max_delay=1.5).message


def test_tradeoff_checker_validates_its_arguments():
    with pytest.raises(TypeError, match="Parameter design should be a Design"):
        check_tradeoff_choice("pendulum-input")
    with pytest.raises(ValueError, match="Parameter keep names 'Wz'"):
        check_tradeoff_choice(designs.build("pendulum-input"), keep={"Wz": 1.0})
    with pytest.raises(ValueError, match="Parameter max_false_alarms"):
        check_tradeoff_choice(designs.build("pendulum-input"), max_false_alarms=-1)


# ----------------------------------------------------------------------------
# check_reduced_controller, check_sampling_period (chapter 11)
# ----------------------------------------------------------------------------

K6 = control.ss(-np.diag([1.0, 2, 3, 4, 5, 6]), np.ones((6, 1)), np.ones((1, 6)), 0)
K3 = control.ss(-np.diag([1.0, 2, 3]), np.ones((3, 1)), np.ones((1, 3)), 0)
OMEGA = np.concatenate([[0.0], np.logspace(-2, 2, 41)])


def test_reduction_checker_with_mu_values():
    assert check_reduced_controller(K6, K3, 0.83, 0.85).passed
    fb = check_reduced_controller(K6, K3, 0.83, 0.95)
    assert not fb.passed and "+14.5%" in fb.message and "Hankel" in fb.message
    same = check_reduced_controller(K6, K6, 0.83, 0.83)
    assert not same.passed and "nothing was reduced" in same.message


def test_reduction_checker_computes_mu_from_closed_loops():
    # one complex scalar block: mu = |CL(jw)|, which peaks at DC: 0.8 and 0.82
    full_cl, red_cl = fd.nd2sys([0.8], [1, 1]), fd.nd2sys([0.82], [1, 1])
    fb = check_reduced_controller(K6, K3, full_cl, red_cl, blk=[[1, 1]], omega=OMEGA)
    assert fb.passed and "0.8 -> 0.82" in fb.message
    unstable = check_reduced_controller(K6, K3, full_cl, fd.nd2sys([0.1], [1, -1]),
                                        blk=[[1, 1]], omega=OMEGA)
    assert not unstable.passed and "unstable" in unstable.message and "means nothing" in unstable.message


def test_reduction_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="give blk and omega"):
        check_reduced_controller(K6, K3, fd.nd2sys([0.8], [1, 1]), 0.8)
    with pytest.raises(ValueError, match="Parameter reduced has 2 inputs"):
        check_reduced_controller(K6, control.ss(-1, [[1, 1]], 1, [[0, 0]]), 1, 1)
    with pytest.raises(ValueError, match="Parameter mu_full is an unstable closed loop"):
        check_reduced_controller(K6, K3, fd.nd2sys([1], [1, -1]), 0.8, blk=[[1, 1]], omega=OMEGA)


def test_sampling_checker_states_the_rule():
    ok = check_sampling_period(0.01, 10.0)
    assert ok.passed and "0.05 <= omega_c Ts <= 0.2" in ok.message
    slow = check_sampling_period(0.05, 10.0)          # omega_c Ts = 0.5
    assert not slow.passed and "too large" in slow.message and "14.3 degrees" in slow.message
    assert "0.02 s" not in slow.message               # the limit itself is not given away
    fast = check_sampling_period(0.001, 10.0)
    assert not fast.passed and "smaller than needed" in fast.message and "ill-conditioned" in fast.message
    # milliseconds typed as seconds: 5 instead of 0.005
    units = check_sampling_period(5.0, 10.0)
    assert not units.passed and "phase margin" in units.message


def test_sampling_checker_validates_its_arguments():
    with pytest.raises(ValueError, match="Parameter Ts should be finite and > 0"):
        check_sampling_period(0, 10)
    with pytest.raises(ValueError, match="low should be below high"):
        check_sampling_period(0.01, 10, low=0.3, high=0.2)


# ----------------------------------------------------------------------------
# check_fault_scenario (chapter 08)
# ----------------------------------------------------------------------------

TASK8 = dict(location="actuator", channel=0, time=5, size=1.5, abrupt=True, input_gain=1.1,
             reference=(35, 1.0), t_end=50, dt=0.01)


def scenario8(fault=Fault("actuator", 0, step(5, 1.5)), **kw):
    args = dict(t_end=50, dt=0.01, reference=(step(35, 1.0),), faults=(fault,), input_gain=1.1)
    args.update(kw)
    return Scenario(**args)


def test_scenario_checker_accepts_the_task():
    fb = check_fault_scenario(scenario8(), **TASK8)
    assert fb.passed, fb.message


@pytest.mark.parametrize("label, answer, cause", [
    ("the thesis' ramp over 5-15 s", scenario8(Fault("actuator", 0, ramp(5, 15, 1.5))),
     "that is a ramp"),
    ("a sensor fault", scenario8(Fault("sensor", 0, step(5, 1.5))), "acts on sensor 1"),
    ("the nominal plant", scenario8(input_gain=1.0), "the plant is nominal"),
    ("no reference step", scenario8(reference=()), "no reference change"),
    ("a late fault", scenario8(Fault("actuator", 0, step(15, 1.5))), "starts later"),
    ("a fault too small", scenario8(Fault("actuator", 0, step(5, 1.0))), "smaller than the test asks"),
])
def test_scenario_checker_names_each_mistake(label, answer, cause):
    fb = check_fault_scenario(answer, **TASK8)
    assert not fb.passed and cause in fb.message, (label, fb.message)


@pytest.mark.parametrize("final", [-1.5, -1.0, 4.5, 3.0, 0.1])
def test_scenario_checker_says_the_size_as_a_ratio_of_magnitudes_and_the_sign_apart(final):
    # the truth, computed here: q = |final| / |size| and the sign of final * size
    size = TASK8["size"]
    q, flipped = abs(final) / abs(size), final * size < 0
    msg = check_fault_scenario(scenario8(Fault("actuator", 0, step(5, final))), **TASK8).message
    assert ("opposite sign" in msg) == flipped, msg
    if np.isclose(q, 1):
        assert "right size" in msg and "smaller" not in msg and "larger" not in msg, msg
    elif q >= 1.5:
        assert f"about {q:g} times as large" in msg, msg
    elif q >= 0.5:
        pct = int(float(f"{100 * (1 - q):.1g}"))
        assert f"about {pct} % smaller" in msg, msg
    else:
        assert f"1/{1 / q:.2g}" in msg, msg
    assert "200 %" not in msg and "100 %" not in msg, msg


def test_scenario_checker_advice_for_a_sensor_fault_is_about_where_it_acts():
    fb = check_fault_scenario(scenario8(Fault("sensor", 0, step(5, 1.5))), **TASK8)
    assert "plant input" in fb.message
    assert "threshold" not in fb.message and "noise" not in fb.message


def test_scenario_checker_validates_its_arguments():
    with pytest.raises(TypeError, match="Parameter scenario should be"):
        check_fault_scenario("step", **TASK8)
    with pytest.raises(ValueError, match="Parameter location should be"):
        check_fault_scenario(scenario8(), **dict(TASK8, location="plant"))


# ----------------------------------------------------------------------------
# check_largest (chapters 08, 11)
# ----------------------------------------------------------------------------

def test_largest_checker_both_halves():
    calls = []

    def works(x):                     # the requirement holds up to 2.05
        calls.append(x)
        return Feedback(x <= 2.05, "requirement")

    assert check_largest(2.0, works, step=0.1).passed and calls == [2.0, 2.1]
    low = check_largest(1.5, works, step=0.1, name="step size")
    assert not low.passed and "not yet the largest" in low.message and "Go up" in low.message
    high = check_largest(2.5, works, step=0.1)
    assert not high.passed and "already fails" in high.message and "go down" in high.message
    # a value in the wrong unit (mrad typed as rad): far past the limit
    units = check_largest(2000.0, works, step=0.1)
    assert not units.passed and "already fails" in units.message
    # a DetectionCheck-like result and a bool are understood too
    ok = types.SimpleNamespace(ok=True, message="fine")
    assert not check_largest(1.0, lambda x: ok, step=0.1).passed
    assert check_largest(1.0, lambda x: x < 1.05, step=0.1).passed


def test_largest_checker_validates_its_arguments():
    with pytest.raises(TypeError, match="Parameter works should be a function"):
        check_largest(1.0, 3, step=0.1)
    with pytest.raises(ValueError, match="Parameter step"):
        check_largest(1.0, lambda x: True, step=0)
    with pytest.raises(TypeError, match="should return a Feedback"):
        check_largest(1.0, lambda x: "yes", step=0.1)


# ----------------------------------------------------------------------------
# check_mu_prediction (chapter 07)
# ----------------------------------------------------------------------------

# a band pass with peak 2 at 1 rad/s (|W(j1)| = 2 exactly), scaled by 2.5: peak 5
WD7 = 2.5 * fd.nd2sys([2.0, 0], [1, 1, 1])


def test_mu_prediction_checker_accepts_the_peak_of_wd():
    assert check_mu_prediction(5.0, 5.02, WD7, scale=2.5).passed


@pytest.mark.parametrize("label, predicted, cause", [
    ("the old mu", 5.02 / 2.5, "before W_d was scaled"),
    ("scaled twice", 5.02 * 2.5, "applied twice"),
    ("below the do-nothing limit", 4.0, "below the peak of |W_d|"),
])
def test_mu_prediction_checker_names_each_mistake(label, predicted, cause):
    fb = check_mu_prediction(predicted, 5.02, WD7, scale=2.5)
    assert not fb.passed and cause in fb.message, (label, fb.message)
    assert "5.02" not in fb.message


# ----------------------------------------------------------------------------
# every checker: a placeholder answer is "not attempted yet", not an error
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("call", [
    lambda: check_residual_generator(None, G1),
    lambda: check_c_parametrisation(None, K2, G2),
    lambda: check_hinf_norm(None, G3),
    lambda: check_destabilising_delta(M4, None),
    lambda: check_weight_design(None, dc_gain=1),
    lambda: check_assumptions_fixed(None, 1, 1),
    lambda: check_mu_bounds(M6, BLK6, None, None),
    lambda: check_alarm_isolation(None, 0, (0, 1)),
    lambda: check_pendulum_upright(None),
    lambda: check_no_reference_alarm(None, 0.1, 35, 5),
    lambda: check_low_frequency_tracking(None, (25, 50)),
    lambda: check_tradeoff_choice(None),
    lambda: check_reduced_controller(K6, None, 0.8, None),
    lambda: check_sampling_period(None, 10.0),
    lambda: check_fault_scenario(None, **TASK8),
    lambda: check_largest(None, lambda x: True, step=0.1),
    lambda: check_mu_prediction(None, 5.0, WD7),
])
def test_checkers_report_a_placeholder_as_not_attempted(call):
    fb = call()
    assert isinstance(fb, Feedback) and not fb.passed
    assert fb.message.startswith("not attempted yet")


# ----------------------------------------------------------------------------
# the chapters: inline exercises start unattempted, navigation links
# ----------------------------------------------------------------------------

import json
import pathlib
import re

COURSE = pathlib.Path(__file__).resolve().parents[1] / "course"
# chapter -> the placeholder of its inline exercise
INLINE = {"00_start_here": "my_answer = None", "01_monitoring_and_diagnosis": "my_poles = None",
          "03_norms": "my_answer = None", "04_small_gain_and_uncertainty": "Delta_a = None",
          "05_hinf_synthesis": "P_ex = None", "07_article_example": "my_mu_prediction = None",
          "08_pendulum_designs": "Wc_answer = None", "10_choosing_weights": "my_weights = None",
          "11_beyond_the_thesis": "my_std = None"}
# every notebook of the course: each chapter and each part of a split chapter
# (02 ... part2, 08b, A ... part2), globbed, so a new part is covered when it lands
NAV = sorted(p.stem for p in COURSE.glob("*.ipynb"))


@pytest.mark.parametrize("name", sorted(INLINE))
def test_chapter_exercise_starts_unattempted_and_is_judged_by_a_checker(name):
    cells = json.loads((COURSE / f"{name}.ipynb").read_text())["cells"]
    code = ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
    k = next(i for i, src in enumerate(code) if INLINE[name] in src)
    # the placeholder is not overwritten by a worked answer further down
    var = INLINE[name].split(" = ")[0]
    later = "\n".join(code[k + 1:])
    assert not re.search(rf"^\s*{var}\s*=(?!=)", later, re.M), f"{name}: {var} is assigned after the placeholder"
    assert "fourdof_edu.exercises import" in "\n".join(code), f"{name}: no checker"


@pytest.mark.parametrize("name", NAV)
def test_chapter_links_to_its_neighbours_and_its_exercise(name):
    cells = json.loads((COURSE / f"{name}.ipynb").read_text())["cells"]
    nav = ["".join(c["source"]) for c in cells if c.get("id") in ("nav-top", "nav-bottom")]
    assert len(nav) == 2, f"{name}: navigation at the top and at the bottom"
    order = sorted(p.stem for p in COURSE.glob("*.ipynb"))
    k = order.index(name)
    for text in nav:
        targets = re.findall(r"\]\(([^)]+)\)", text)
        for t in targets:
            assert (COURSE / t).exists(), f"{name}: broken link {t}"
        if k > 0:
            assert f"({order[k - 1]}.ipynb)" in text and "previous" in text
        if k + 1 < len(order):
            assert f"({order[k + 1]}.ipynb)" in text and "next" in text
        # a part of a chapter (08b, 02 ... part2) links to its chapter's exercise
        own = sorted((COURSE / "exercises").glob(f"{name[:2]}_*_exercise.ipynb")) \
            if name[:2].isdigit() else []
        if own:
            assert any(f"exercises/{e.name}" in targets for e in own), \
                f"{name}: no link to its exercise {own[0].name}"
        else:
            assert "exercises/README.md" in targets, f"{name}: no link to the exercises"


# ----------------------------------------------------------------------------
# the exercise notebooks' graded cells (run here cell by cell, without nbgrader)
# ----------------------------------------------------------------------------

import ast

EXERCISES = COURSE / "exercises"


def exercise_cells(prefix):
    """grade_id (or cell id) -> source of the exercise notebook ``prefix``_*."""
    path = next(EXERCISES.glob(f"{prefix}_*_exercise.ipynb"))
    cells = json.loads(path.read_text())["cells"]
    return {(c["metadata"].get("nbgrader", {}).get("grade_id") or c.get("id")): "".join(c["source"])
            for c in cells if c["cell_type"] == "code"}


def run_cell(src, ns):
    """Run one cell; the AssertionError message (what nbgrader's feedback shows) or None."""
    try:
        exec(compile(src, "<cell>", "exec"), ns)
    except AssertionError as exc:
        return str(exc)
    return None


def hidden_asserts():
    for path in sorted(EXERCISES.glob("*_exercise.ipynb")):
        for c in json.loads(path.read_text())["cells"]:
            src = "".join(c["source"])
            m = re.search(r"### BEGIN HIDDEN TESTS\n(.*?)### END HIDDEN TESTS", src, re.S)
            if m:
                for node in ast.walk(ast.parse(m.group(1))):
                    if isinstance(node, ast.Assert):
                        yield f"{path.name[:2]} {c['metadata']['nbgrader']['grade_id']}", node


def test_every_hidden_assert_says_what_is_wrong_and_what_to_try():
    found = 0
    for where, node in hidden_asserts():
        found += 1
        assert node.msg is not None, f"{where}: a hidden assert without a message ({ast.unparse(node)})"
        text = "".join(v.value for v in ast.walk(node.msg)
                       if isinstance(v, ast.Constant) and isinstance(v.value, str))
        # "what is wrong: what to try" (or "...; ..."): two parts, the second an instruction
        parts = re.split(r": |; ", text, maxsplit=1)
        assert len(parts) == 2 and len(parts[1].split()) >= 4, f"{where}: says only what is wrong: {text!r}"
    assert found >= 15


@pytest.mark.parametrize("prefix, graded", [
    ("01", ["ex01-test-decoupled_and_fast", "ex01-test-isolated", "ex01-test-simulation"]),
    ("02", ["ex02-test-c_parameter", "ex02-test-table1"]),
])
def test_a_blank_answer_is_reported_as_not_attempted_by_every_graded_cell(prefix, graded):
    cells = exercise_cells(prefix)
    ns = {}
    for gid, src in cells.items():
        if "### BEGIN SOLUTION" in src:
            src = src.split("### BEGIN SOLUTION")[0]          # the placeholder the student gets
        msg = run_cell(src, ns)                               # any other error fails the test
        if gid in graded:
            assert msg is not None and msg.startswith("not attempted yet"), (gid, msg)
            graded.remove(gid)
    assert not graded


def test_ex09_an_unusable_weight_is_reported_by_the_graded_cells_not_a_name_error():
    cells = exercise_cells("09")
    ns = {}
    run_cell(cells["ex09-03"], ns)
    ns["answer"] = fd.nd2sys([1], [1, -1])                   # unstable: the design refuses it
    with pytest.raises(Exception) as direct:                  # what the library says, independently
        designs.build("pendulum-nd", Wd=ns["answer"])
    assert run_cell(cells["ex09-08"], ns) is None             # the ungraded cell does not raise
    for gid in ("ex09-test-tracking", "ex09-test-steady_state"):
        msg = run_cell(cells[gid], ns)
        assert msg is not None and msg.startswith("your W_d could not be used"), (gid, msg)
        assert str(direct.value).strip().rstrip(".") in msg and "what to" not in msg
        assert "Traceback" not in msg and "File \"" not in msg


SCENARIOS8_NOT_ASKED = {   # each passes the run's own checks (reviewer's run08.py), none is the task
    "a tiny fault": scenario8(Fault("actuator", 0, step(5, 0.1))),
    "the thesis ramp": designs.build("pendulum-input").scenario(),
    "a fault at 20 s": scenario8(Fault("actuator", 0, step(20, 1.5))),
    "no reference step": scenario8(reference=()),
}


@pytest.mark.parametrize("label", sorted(SCENARIOS8_NOT_ASKED))
def test_ex08_the_run_earns_its_points_only_for_the_asked_scenario(label):
    cells = exercise_cells("08")
    answer = SCENARIOS8_NOT_ASKED[label]
    assert not check_fault_scenario(answer, **TASK8).passed          # not the task, independently
    ns = {"answer": answer, "sim": types.SimpleNamespace(), "why_not": None}
    exec("from fourdof_edu.exercises import check_fault_scenario", ns)
    msg = run_cell(cells["ex08-test-run"], ns)
    assert msg is not None and "Check 1" in msg, msg


def test_ex07_no_reference_alarm_earns_the_point_only_with_the_asked_isolation():
    cells = exercise_cells("07")
    # like the starting design W_n = 0.2: quiet at the reference step (t = 10 s), but the fault
    # at 200 s moves both alarms (alarm 2 at 60 % of alarm 1: not isolated)
    sim = run(bump(200), lambda t: 0.6 * bump(200)(t))
    assert not check_alarm_isolation(sim, alarm=0, window=(100, 300)).passed
    assert check_no_reference_alarm(sim, 0.5, reference_time=10, window=50).passed
    ns = {"sim": sim, "why_not": None, "answer": types.SimpleNamespace(threshold=lambda s: 0.5)}
    exec("from fourdof_edu.exercises import check_alarm_isolation, check_no_reference_alarm", ns)
    msg = run_cell(cells["ex07-test-reference"], ns)
    assert msg is not None and "isolates the fault" in msg, msg


# ----------------------------------------------------------------------------
# one rule for every numeric answer: a number, not a bool or a string
# ----------------------------------------------------------------------------

G_NORM1 = fd.nd2sys([1], [1, 1])     # 1/(s + 1): H-infinity norm 1 at DC, by hand


@pytest.mark.parametrize("label, call", [
    ("hinf str", lambda v: check_hinf_norm(v, G_NORM1)),
    ("mu lower str", lambda v: check_mu_bounds(M6, BLK6, v, 2.0)),
    ("mu upper str", lambda v: check_mu_bounds(M6, BLK6, 2.0, v)),
    ("largest str", lambda v: check_largest(v, lambda x: True, step=0.1)),
    ("sampling str", lambda v: check_sampling_period(v, 10.0)),
])
@pytest.mark.parametrize("value", ["1", True])
def test_numeric_answers_refuse_strings_and_bools_alike(label, call, value):
    with pytest.raises(TypeError, match=r"should be a (real )?number") as err:
        call(value)
    assert repr(value) in str(err.value) or str(value) in str(err.value), (label, str(err.value))


def test_true_is_not_a_norm_of_one():
    assert abs(fd.hinfnorm(G_NORM1)[0] - 1) < 1e-9          # the norm really is 1
    assert check_hinf_norm(1.0, G_NORM1).passed
    with pytest.raises(TypeError, match="bool True"):
        check_hinf_norm(True, G_NORM1)


@pytest.mark.parametrize("call", [
    lambda: check_hinf_norm(float("nan"), G_NORM1),
    lambda: check_mu_bounds(M6, BLK6, float("nan"), 2.0),
    lambda: check_largest(float("nan"), lambda x: True, step=0.1),
])
def test_a_nan_answer_says_what_to_do(call):
    with pytest.raises(ValueError, match="NaN comes from an earlier step") as err:
        call()
    assert "print its intermediate values" in str(err.value)


def test_a_matlab_style_weight_and_a_flat_c_list_are_named():
    with pytest.raises(TypeError, match=r"pair \(num, den\).*fd.nd2sys\(num, den\)"):
        check_weight_design(([1, 0.1], [1, 20]), dc_gain=0.1)
    # the same numbers as a system are judged, not refused (|W(0)| = 0.1/20, by hand)
    assert "not attempted" not in check_weight_design(fd.nd2sys([1, 0.1], [1, 20]), dc_gain=0.005).message
    with pytest.raises(TypeError, match=r"flat list of 4: give it as two rows, \[\[C11, C12\], \[C21, C22\]\]"):
        check_c_parametrisation([K2.K11, K2.K12, K2.K21, K2.K22], K2, G2)
