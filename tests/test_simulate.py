"""Tests of the closed-loop simulator (fourdof_edu.simulate).

The references are independent of the simulator: python-control's
forced_response and scipy's lsim (their own first-order-hold code), scipy's
Radau on equations written out here, closed-form responses, the closed-loop
maps of fourdof.closed_loop_maps (thesis Table 1) and a discrete-time loop
closed here by hand around control.sample_system.
"""

import types
import warnings

import numpy as np
import pytest
import control
import scipy.integrate
import scipy.linalg
import scipy.signal

from fourdof_edu import WellPosednessError
from fourdof_edu.fourdof import FourDOF, closed_loop_maps, is_stabilising
from fourdof_edu.simulate import (PiecewiseLinear, step, ramp, constant, Fault,
                                  Noise, Scenario, NonlinearPlant, SimResult,
                                  simulate, SimulationError,
                                  UnstableLoopWarning)

from conftest import random_stable_ss


# ---------------------------------------------------------------- helpers

def peak_gain(sys, omega):
    """Largest entry magnitude of the frequency response on a grid."""
    return max(np.abs(sys(1j * w)).max() for w in omega)


def rand_loop(seed, n_r=1, n_y=2, n_a=2, n_u=2, plant_d=0.0, k_d=0.0,
              nk=4):
    """A random stable plant and a small-gain (hence stabilising) 4DOF K."""
    rng = np.random.default_rng(seed)
    G = random_stable_ss(rng, 3, n_y, n_u, margin=0.5, d_scale=plant_d)
    Kr = random_stable_ss(rng, nk, n_a + n_u, n_r + n_y, margin=0.3, d_scale=k_d)
    Kss = control.ss(Kr.A, Kr.B, 0.2 * Kr.C, Kr.D)
    # scale the feedback part so that ||K22|| ||G|| < 1 on a grid
    w = np.logspace(-3, 3, 400)
    g = peak_gain(G, w)
    k22 = peak_gain(Kss[n_a:, n_r:], w)
    C, D = Kss.C.copy(), Kss.D.copy()
    s = 0.5 / max(g * k22 * n_y * n_u, 1e-300)
    C[n_a:] *= min(s, 1.0)
    D[n_a:] *= min(s, 1.0)
    K = FourDOF(control.ss(Kss.A, Kss.B, C, D), n_r, n_y, n_a, n_u)
    assert is_stabilising(G, K)
    return G, K


def maps_system(G, K):
    """One StateSpace from [r; f_i; f_o] to [y; a; u_p] built from the
    Table 1 maps of closed_loop_maps (all share the closed-loop A)."""
    T = closed_loop_maps(G, K)
    A = T["T_yr"].A
    for name in ("T_yn_i", "T_yn_o", "T_ar", "T_af_i", "T_af_o", "T_ur",
                 "T_un_i", "T_un_o"):
        assert np.array_equal(T[name].A, A)
    # f_i enters like n_i and f_o like n_o (thesis Figure 6)
    rows = [("T_yr", "T_yn_i", "T_yn_o"), ("T_ar", "T_af_i", "T_af_o"),
            ("T_ur", "T_un_i", "T_un_o")]
    B = np.hstack([T[n].B for n in rows[0]])
    C = np.vstack([T[r[0]].C for r in rows])
    D = np.vstack([np.hstack([T[n].D for n in r]) for r in rows])
    return control.ss(A, B, C, D)


def close(X, Y, rtol, atol=0.0):
    X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
    assert X.shape == Y.shape, (X.shape, Y.shape)
    err = np.abs(X - Y).max(initial=0.0)
    bound = rtol * max(1.0, np.abs(Y).max(initial=0.0)) + atol
    assert err <= bound, f"max error {err:.3e} > {bound:.3e}"
    return err


def stiff_modes(n, lo, hi):
    """Stable A: poles log-spaced from -lo to -hi, with a few complex pairs."""
    p = -np.logspace(np.log10(lo), np.log10(hi), n)
    A = np.diag(p)
    for k in range(0, n - 1, 6):
        A[k, k + 1], A[k + 1, k] = 0.5 * abs(p[k]), -0.5 * abs(p[k])
    return A


def stiff_loop(seed=0, n=20):
    """A stable 2x2 plant and a 4DOF K with poles from 1e-5 to 1e4 rad/s."""
    rng = np.random.default_rng(seed)
    G = control.ss([[-0.1536, 0.1914], [-0.1583, -0.5311]],
                   [[-0.2290, 0.1701], [-0.1719, -0.0166]],
                   [[0.1301, -0.0210], [0.2538, -0.1714]], np.zeros((2, 2)))
    A = stiff_modes(n, 1e-5, 1e4)
    sc = np.sqrt(np.abs(np.diag(A)))
    B = rng.standard_normal((n, 4)) * sc[:, None]
    C = 0.1 * rng.standard_normal((4, n)) * sc[None, :]
    k22 = peak_gain(control.ss(A, B[:, 2:], C[2:], 0),
                    np.logspace(-7, 6, 600))
    C[2:] *= 0.3 / k22
    K = FourDOF(control.ss(A, B, C, np.zeros((4, 4))), 2, 2, 2, 2)
    assert is_stabilising(G, K)
    return G, K


def lqg_pendulum(a=40.0, b=4.0, c=5.0):
    """A pendulum-like plant th'' = a sin th + b u cos th, ph'' = c u
    (thesis 6.1 with made-up numbers), its linearisation and an
    observer-based stabilising 4DOF controller designed here (reference on
    the arm angle, the alarm reads the observer residual)."""
    def rhs(t, x, u):
        return np.array([x[1], a * np.sin(x[0]) + b * u[0] * np.cos(x[0]),
                         x[3], c * u[0]])

    def jac(t, x, u):
        Fx = np.zeros((4, 4))
        Fx[0, 1] = Fx[2, 3] = 1.0
        Fx[1, 0] = a * np.cos(x[0]) - b * u[0] * np.sin(x[0])
        return Fx, np.array([[0.0], [b * np.cos(x[0])], [0.0], [c]])

    A = np.array([[0, 1, 0, 0], [a, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0.0]])
    B = np.array([[0], [b], [0], [c]], dtype=float)
    C = np.array([[1, 0, 0, 0], [0, 0, 1, 0]], dtype=float)
    X = scipy.linalg.solve_continuous_are(A, B, np.diag([10, 1, 10, 1]),
                                          np.eye(1))
    F = B.T @ X
    Y = scipy.linalg.solve_continuous_are(A.T, C.T, np.eye(4),
                                          1e-2 * np.eye(2))
    L = Y @ C.T / 1e-2
    # xhat' = (A - BF - LC) xhat + B F2 r + L y ; u = -F xhat + F2 r
    Ak = A - B @ F - L @ C
    Bk = np.hstack([B * F[0, 2], L])
    Ck = np.vstack([-C[1:2], -F])            # alarm: -(arm estimate)
    Dk = np.array([[0.0, 0.0, 1.0], [F[0, 2], 0.0, 0.0]])
    K = FourDOF(control.ss(Ak, Bk, Ck, Dk), 1, 2, 1, 1)
    plant = NonlinearPlant(rhs, lambda x: x[[0, 2]], 4, 1, 2, jacobian=jac,
                           name="pendulum")
    lin = control.ss(A, B, C, np.zeros((2, 1)))
    assert is_stabilising(lin, K)
    return plant, lin, K, rhs


def radau_segments(fun, jac, z0, bounds, t_out, rtol=1e-11, atol=1e-13):
    """Independent Radau on [bounds[i], bounds[i+1]] pieces; returns the
    states at t_out (the segment ends are always integrated to)."""
    Z = np.empty((t_out.size, z0.size))
    z = z0
    for i in range(len(bounds) - 1):
        b0, b1 = bounds[i], bounds[i + 1]
        last = i == len(bounds) - 2
        sel = np.flatnonzero((t_out >= b0) & ((t_out < b1) | last))
        te = t_out[sel]
        extra = te.size == 0 or te[-1] < b1     # integrate to b1 in any case
        if extra:
            te = np.append(te, b1)
        sol = scipy.integrate.solve_ivp(
            lambda t, zz: fun(t, zz, b0, b1), (b0, b1), z, method="Radau",
            jac=(lambda t, zz: jac(t, zz)) if jac else None,
            t_eval=te, rtol=rtol, atol=atol)
        assert sol.success
        Z[sel] = (sol.y[:, :-1] if extra else sol.y).T
        z = sol.y[:, -1]
    return Z


# ---------------------------------------------------------------- signals

def test_piecewise_linear_values_and_jumps():
    s = PiecewiseLinear((1.0, 2.0, 2.0, 4.0), (0.0, 2.0, -1.0, 1.0))
    t = np.array([0.0, 1.5, 2.0, 3.0, 4.0, 9.0])
    assert np.array_equal(s(t), [0.0, 1.0, -1.0, 0.0, 1.0, 1.0])
    assert s.left(2.0) == 2.0 and s(2.0) == -1.0       # right-continuous
    assert s.breakpoints == (1.0, 2.0, 4.0) and s.jumps == (2.0,)
    assert isinstance(s(1.5), float)


def test_step_ramp_constant_match_their_definitions():
    assert step(10, -1.0)(9.999999) == 0.0 and step(10, -1.0)(10.0) == -1.0
    assert step(3, 2.0, initial=1.0)([0, 3, 5]).tolist() == [1.0, 3.0, 3.0]
    r = ramp(5, 15)
    assert r([0, 5, 10, 15, 20]).tolist() == [0, 0, 0.5, 1, 1]
    assert ramp(100, 200, 2.0, 1.0)(150.0) == 2.0
    assert constant(-3.0)([-1.0, 0.0, 1e6]).tolist() == [-3.0] * 3


def test_signal_arithmetic_keeps_jumps_and_kinks():
    pulse = step(1.0) - step(2.0)
    t = np.linspace(-1, 4, 501)
    assert np.array_equal(pulse(t), step(1.0)(t) - step(2.0)(t))
    assert pulse.jumps == (1.0, 2.0)
    s = 2 * ramp(0, 1) + step(0.5) + 1.0
    assert np.allclose(s(t), 2 * ramp(0, 1)(t) + step(0.5)(t) + 1.0,
                       rtol=0, atol=1e-15)
    assert s.left(0.5) == 2.0 and s(0.5) == 3.0


@pytest.mark.parametrize("args, match", [
    (((0.0, 1.0), (1.0,)), "values"),
    (((1.0, 0.0), (0.0, 0.0)), "times"),
    (((1.0, 1.0, 1.0), (0.0, 1.0, 2.0)), "times"),
    (((), ()), "times"),
    (((0.0, np.nan), (0.0, 0.0)), "times"),
])
def test_piecewise_linear_rejects_bad_breakpoints(args, match):
    with pytest.raises((ValueError, TypeError), match=match):
        PiecewiseLinear(*args)


def test_signal_constructors_reject_bad_arguments():
    with pytest.raises(ValueError, match="stop"):
        ramp(5, 5)
    with pytest.raises(TypeError, match="time"):
        step("soon")
    with pytest.raises(ValueError, match="size"):
        step(1.0, np.inf)
    with pytest.raises(TypeError, match="value"):
        constant(None)


# ---------------------------------------------------------------- exactness

def test_exact_step_and_ramp_responses_off_the_grid():
    # y' = -y + r (G = 1/(s+1), u = r): y = 1 - exp(-(t - t0)) after a step
    G = control.ss(-1.0, 1.0, 1.0, 0.0)
    K = FourDOF(control.ss([], [], [], [[0.0, 0.0], [1.0, 0.0]]), 1, 1, 1, 1)
    t0 = 1.0 / 3.0
    res = simulate(G, K, Scenario(3.0, 0.1, reference=(step(t0),)))
    assert np.any(res.t == t0)                   # the jump is an output time
    expect = np.where(res.t >= t0, 1 - np.exp(-(res.t - t0)), 0.0)
    close(res.y[:, 0], expect, 1e-14)
    assert res.r[res.t == t0, 0] == 1.0
    # a ramp from t0 to t1 with slope 1/(t1 - t0)
    t1 = 1.7
    res = simulate(G, K, Scenario(3.0, 0.1, reference=(ramp(t0, t1),)))
    T = t1 - t0
    s = np.clip(res.t - t0, 0.0, None)
    during = (s - 1 + np.exp(-s)) / T                # t0 <= t <= t1
    y1 = (T - 1 + np.exp(-T)) / T
    after = 1 + (y1 - 1) * np.exp(-(res.t - t1))     # t >= t1
    expect = np.where(res.t <= t1, during, after)
    close(res.y[:, 0], expect, 1e-13)
    # the stiff path follows the same formulas
    res_r = simulate(G, K, Scenario(3.0, 0.1, reference=(ramp(t0, t1),)),
                     method="Radau")
    close(res_r.y[:, 0], expect, 1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_foh_agrees_with_forced_response(seed):
    G, K = rand_loop(seed)
    sc = Scenario(20.0, 0.01, reference=(ramp(1.0, 3.0, 2.0),),
                  faults=(Fault("actuator", 1, ramp(5.0, 12.0)),
                          Fault("sensor", 0, ramp(8.0, 8.5, -0.5))))
    res = simulate(G, K, sc)
    assert res.method == "foh"
    t = res.t
    assert np.allclose(np.diff(t), 0.01)         # all breakpoints on the grid
    U = np.zeros((1 + 2 + 2, t.size))
    U[0] = ramp(1.0, 3.0, 2.0)(t)
    U[1 + 1] = ramp(5.0, 12.0)(t)
    U[3 + 0] = ramp(8.0, 8.5, -0.5)(t)
    out = control.forced_response(maps_system(G, K), t, U).outputs.T
    close(res.y, out[:, :2], 1e-10)
    close(res.a, out[:, 2:4], 1e-10)
    close(res.u, out[:, 4:] - U[1:3].T, 1e-10)   # u_c = u_p - f_i
    close(res.y_m, out[:, :2] + U[3:].T, 1e-10)


def test_foh_with_feedthrough_agrees_with_lsim():
    # D in the plant and in the controller: the algebraic loop is solved
    G, K = rand_loop(7, plant_d=0.4, k_d=0.3)
    assert np.abs(G.D).max() > 0 and np.abs(K.K.D[2:, 1:]).max() > 0
    sc = Scenario(15.0, 0.02, reference=(ramp(0.5, 2.0),),
                  faults=(Fault("actuator", 0, ramp(4.0, 6.0)),
                          Fault("sensor", 1, ramp(9.0, 10.0, 0.3))))
    res = simulate(G, K, sc)
    t = res.t
    U = np.vstack([ramp(0.5, 2.0)(t), ramp(4.0, 6.0)(t), 0 * t, 0 * t,
                   ramp(9.0, 10.0, 0.3)(t)])
    S = maps_system(G, K)
    _, out, _ = scipy.signal.lsim((S.A, S.B, S.C, S.D), U.T, t)
    close(res.y, out[:, :2], 1e-9)
    close(res.a, out[:, 2:4], 1e-9)
    close(res.u, out[:, 4:] - U[1:3].T, 1e-9)


def test_foh_on_a_stiff_loop_agrees_with_radau():
    # controller poles from 1e-5 to 1e4 rad/s (thesis 4.5)
    G, K = stiff_loop()
    poles = np.abs(np.linalg.eigvals(K.K.A))
    assert poles.min() < 2e-5 and poles.max() > 5e3
    sc = Scenario(150.0, 0.5, reference=(0.0, ramp(10.0, 12.0, -1.0)),
                  faults=(Fault("actuator", 0, ramp(50.0, 100.0)),))
    res = simulate(G, K, sc)
    S = maps_system(G, K)
    A, B, C = S.A, S.B[:, :4], S.C[:4]

    def w(t):
        return np.array([0.0, ramp(10.0, 12.0, -1.0)(t),
                         ramp(50.0, 100.0)(t), 0.0])

    Z = radau_segments(lambda t, z, b0, b1: A @ z + B @ w(t),
                       lambda t, z: A, np.zeros(A.shape[0]),
                       [0.0, 10.0, 12.0, 50.0, 100.0, 150.0], res.t,
                       rtol=1e-10, atol=1e-13)
    out = Z @ C.T
    close(res.y, out[:, :2], 1e-8)
    close(res.a, out[:, 2:], 1e-8)
    # and the simulator's own stiff path agrees too
    res_r = simulate(G, K, sc, method="Radau")
    close(res_r.y, res.y, 1e-7)
    close(res_r.a, res.a, 1e-7)


def test_superposition_of_reference_and_fault():
    G, K = rand_loop(3)
    ref = (step(2.005, 1.5),)                    # off the output grid
    flt = (Fault("actuator", 0, ramp(4.0, 9.0)), Fault("sensor", 1,
                                                       step(6.0, 0.2)))
    both = simulate(G, K, Scenario(20.0, 0.01, reference=ref, faults=flt))
    only_r = simulate(G, K, Scenario(20.0, 0.01, reference=ref))
    only_f = simulate(G, K, Scenario(20.0, 0.01, faults=flt))
    # the off-grid step time is an output time of two of the three runs
    assert both.t.size == only_r.t.size == only_f.t.size + 1
    t = np.intersect1d(np.intersect1d(both.t, only_r.t), only_f.t)
    i_b, i_r, i_f = (np.searchsorted(s.t, t) for s in (both, only_r, only_f))
    assert t.size == only_f.t.size
    for name in ("y", "y_m", "u", "a", "x"):
        total = getattr(both, name)[i_b]
        parts = getattr(only_r, name)[i_r] + getattr(only_f, name)[i_f]
        close(total, parts, 1e-10)


def test_steady_state_matches_closed_loop_dc_gains():
    """y(end) = T_yr(0) r and a(end) = T_af_i(0) f: the simulator and
    closed_loop_maps use the same conventions."""
    G, K = rand_loop(5)
    T = closed_loop_maps(G, K)

    def dc(S):
        return S.C @ np.linalg.solve(-S.A, S.B) + S.D

    poles = np.linalg.eigvals(T["T_yr"].A)
    t_end = 40.0 / min(-poles.real)              # e^-40 of the slowest mode
    r = np.array([0.7])
    res = simulate(G, K, Scenario(t_end, t_end / 100, reference=(0.7,)))
    close(res.y[-1], dc(T["T_yr"]) @ r, 1e-8)
    close(res.a[-1], dc(T["T_ar"]) @ r, 1e-8)
    f = -0.4
    res = simulate(G, K, Scenario(t_end, t_end / 100,
                                  faults=(Fault("actuator", 1, f),)))
    close(res.a[-1], dc(T["T_af_i"])[:, 1] * f, 1e-8)
    close(res.y[-1], dc(T["T_yn_i"])[:, 1] * f, 1e-8)
    res = simulate(G, K, Scenario(t_end, t_end / 100,
                                  faults=(Fault("sensor", 0, f),)))
    close(res.a[-1], dc(T["T_af_o"])[:, 0] * f, 1e-8)


def test_initial_state_response_is_the_free_response():
    G, K = rand_loop(11)
    x0 = np.array([0.3, -1.0, 0.5])
    res = simulate(G, K, Scenario(10.0, 0.05, x0=x0))
    S = maps_system(G, K)
    # the plant states come first in closed_loop_maps (K has no D here,
    # so the plant block of the closed-loop A is the plant's A)
    assert np.array_equal(S.A[:3, :3], G.A)
    z0 = np.zeros(S.nstates)
    z0[:3] = x0
    Z = np.array([scipy.linalg.expm(S.A * t) @ z0 for t in res.t])
    close(res.y, Z @ S.C[:2].T, 1e-10)
    close(res.x, Z[:, :3], 1e-10)


# ---------------------------------------------------------------- nonlinear

def test_linear_rhs_as_nonlinear_plant_reproduces_the_exact_result():
    G, K = rand_loop(2)
    A, B, C = G.A, G.B, G.C
    P = NonlinearPlant(lambda t, x, u: A @ x + B @ u, lambda x: C @ x,
                       n_states=3, n_u=2, n_y=2)
    sc = Scenario(20.0, 0.05, reference=(step(1.0),),
                  faults=(Fault("actuator", 0, ramp(5.0, 10.0)),
                          Fault("sensor", 1, step(12.0, 0.5))))
    exact = simulate(G, K, sc)
    res = simulate(P, K, sc)
    assert res.method == "LSODA" and exact.method == "foh"
    for name in ("y", "y_m", "u", "a", "x"):
        close(getattr(res, name), getattr(exact, name), 1e-7)
    for m in ("BDF", "LSODA"):
        close(simulate(P, K, sc, method=m).y, exact.y, 1e-6)


def test_small_pendulum_motion_approaches_the_linearisation():
    plant, lin, K, _ = lqg_pendulum()
    lin_a = plant.linearize()
    close(lin_a.A, lin.A, 1e-12)
    close(lin_a.B, lin.B, 1e-12)
    errs = []
    for eps in (2e-3, 4e-3):
        sc = Scenario(12.0, 0.02, reference=(step(1.0, eps),),
                      faults=(Fault("actuator", 0, ramp(4.0, 6.0, eps)),))
        nl = simulate(plant, K, sc, rtol=1e-10, atol=1e-14)
        li = simulate(lin, K, sc)
        scale = np.abs(li.y).max()
        errs.append(np.abs(nl.y - li.y).max() / scale)
    # the neglected terms are cubic: the relative error grows like eps^2
    assert errs[0] < 1e-4
    assert 3.0 < errs[1] / errs[0] < 5.0, errs


def test_jacobian_and_finite_differences_agree():
    plant, lin, K, rhs = lqg_pendulum()
    fd = NonlinearPlant(rhs, lambda x: x[[0, 2]], 4, 1, 2)      # no jacobian
    x = np.array([0.2, -0.3, 0.1, 0.4])
    u = np.array([0.7])
    a_lin, f_lin = plant.linearize(x, u), fd.linearize(x, u)
    close(f_lin.A, a_lin.A, 1e-8)
    close(f_lin.B, a_lin.B, 1e-8)
    sc = Scenario(15.0, 0.05, reference=(step(1.0, 0.1),),
                  faults=(Fault("actuator", 0, ramp(5.0, 8.0, 0.2)),),
                  x0=(0.02, 0, 0, 0))
    close(simulate(fd, K, sc).y, simulate(plant, K, sc).y, 1e-7)


# ---------------------------------------------------------------- gains, faults

def test_input_gain_equals_scaled_input_matrix():
    G, K = rand_loop(4, plant_d=0.3)
    sc = Scenario(10.0, 0.05, reference=(step(0.5),), input_gain=1.1,
                  faults=(Fault("sensor", 0, ramp(2.0, 4.0)),))
    res = simulate(G, K, sc)
    G11 = control.ss(G.A, 1.1 * G.B, G.C, 1.1 * G.D)
    ref = simulate(G11, K, Scenario(10.0, 0.05, reference=(step(0.5),),
                                    faults=sc.faults))
    for name in ("y", "y_m", "u", "a", "x"):
        close(getattr(res, name), getattr(ref, name), 1e-12)
    # per-channel gains too
    res = simulate(G, K, Scenario(10.0, 0.05, reference=(step(0.5),),
                                  input_gain=(1.1, 0.8)))
    Gs = control.ss(G.A, G.B * [1.1, 0.8], G.C, G.D * [1.1, 0.8])
    close(res.y, simulate(Gs, K, Scenario(10.0, 0.05,
                                          reference=(step(0.5),))).y, 1e-12)


def test_output_gain_scales_the_measurement_only():
    G, K = rand_loop(6)
    sc = Scenario(10.0, 0.05, reference=(step(0.5),), output_gain=0.9)
    res = simulate(G, K, sc)
    Gs = control.ss(G.A, G.B, 0.9 * G.C, 0.9 * G.D)
    ref = simulate(Gs, K, Scenario(10.0, 0.05, reference=(step(0.5),)))
    close(res.y_m, ref.y, 1e-12)                 # the controller sees 0.9 y
    close(res.y, ref.y / 0.9, 1e-12)             # the true output is y
    close(res.u, ref.u, 1e-12)
    close(res.a, ref.a, 1e-12)


def test_sensor_fault_equals_an_extra_plant_input():
    """y_m = y + f_s: the same as a plant with an extra input d feeding
    the measured output straight through, driven as an actuator fault."""
    G, K = rand_loop(8)
    fs = ramp(3.0, 7.0, 0.8)
    res = simulate(G, K, Scenario(12.0, 0.02, reference=(step(1.0),),
                                  faults=(Fault("sensor", 1, fs),)))
    Dx = np.zeros((2, 3))
    Dx[1, 2] = 1.0
    Gx = control.ss(G.A, np.hstack([G.B, np.zeros((3, 1))]), G.C, Dx)
    Kk = K.K
    Kx = FourDOF(control.ss(Kk.A, Kk.B, np.vstack([Kk.C, np.zeros((1, 4))]),
                            np.vstack([Kk.D, np.zeros((1, 3))])), 1, 2, 2, 3)
    ext = simulate(Gx, Kx, Scenario(12.0, 0.02, reference=(step(1.0),),
                                    faults=(Fault("actuator", 2, fs),)))
    close(res.y_m, ext.y, 1e-12)
    close(res.u, ext.u[:, :2], 1e-12)
    close(res.a, ext.a, 1e-12)
    close(res.f[:, 0], fs(res.t), 0)


def test_multiplicative_faults_against_an_independent_solver():
    G, K = rand_loop(9, k_d=0.3)
    fa, fs = ramp(2.0, 6.0, -0.5), step(7.0, 0.3)
    sc = Scenario(9.0, 0.05, reference=(step(1.0),), input_gain=1.1,
                  output_gain=(1.0, 0.95),
                  faults=(Fault("actuator", 0, fa, "multiplicative"),
                          Fault("sensor", 1, fs, "multiplicative"),
                          Fault("actuator", 1, ramp(3.0, 4.0, 0.2))))
    res = simulate(G, K, sc)
    assert res.method == "LSODA"
    A, B, C = G.A, G.B, G.C
    Ak, Bk, Ck, Dk = K.K.A, K.K.B, K.K.C, K.K.D
    gi0, go0 = np.array([1.1, 1.1]), np.array([1.0, 0.95])

    def loop(t, z):
        x, xk = z[:3], z[3:]
        r = np.array([step(1.0)(t)])
        go = go0 * np.array([1.0, 1.0 + fs(t)])
        ym = go * (C @ x)
        v = np.concatenate([r, ym])
        au = Ck @ xk + Dk @ v
        gi = gi0 * np.array([1.0 + fa(t), 1.0])
        up = gi * au[2:] + np.array([0.0, ramp(3.0, 4.0, 0.2)(t)])
        return np.concatenate([A @ x + B @ up, Ak @ xk + Bk @ v]), ym, au

    bounds = [0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 7.0, 9.0]

    def fun(t, z, b0, b1):
        # evaluate inside the segment so that steps take the proper side
        return loop(min(max(t, b0 + 1e-13), b1 - 1e-13), z)[0]

    Z = radau_segments(fun, None, np.zeros(7), bounds, res.t, rtol=1e-10,
                       atol=1e-13)
    close(res.x, Z[:, :3], 1e-7)
    close(res.y, Z[:, :3] @ C.T, 1e-7)
    ym = np.array([loop(t, z)[1] for t, z in zip(res.t, Z)])
    au = np.array([loop(t, z)[2] for t, z in zip(res.t, Z)])
    close(res.y_m, ym, 1e-7)
    close(res.u, au[:, 2:], 1e-7)
    close(res.a, au[:, :2], 1e-7)


# ---------------------------------------------------------------- sampled controllers

def discrete_loop(G, Kd, Ts, n_steps, r, f_act):
    """The sampled loop closed by hand: plant ZOH-discretised by
    control.sample_system, controller difference equations, strictly
    proper plant; r[k], f_act[k] are the samples (constant between them)."""
    Gd = control.sample_system(G, Ts, "zoh")
    x = np.zeros(Gd.nstates)
    xk = np.zeros(Kd.nstates)
    n_a = Kd.noutputs - G.ninputs
    Y, U, A = [], [], []
    for k in range(n_steps + 1):
        y = Gd.C @ x
        v = np.concatenate([r[k], y])
        out = Kd.C @ xk + Kd.D @ v
        a, u = out[:n_a], out[n_a:]
        xk = Kd.A @ xk + Kd.B @ v
        x = Gd.A @ x + Gd.B @ (u + f_act[k])
        Y.append(y)
        U.append(u)
        A.append(a)
    return np.array(Y), np.array(U), np.array(A)


def test_sampled_controller_equals_a_discrete_loop():
    G, K = rand_loop(10, k_d=0.2)
    Ts = 0.05
    Kd = control.sample_system(K.K, Ts, "zoh")
    # steps at sampling instants are constant between them: ZOH is exact
    sc = Scenario(10.0, Ts, reference=(step(0.5, 1.0),),
                  faults=(Fault("actuator", 1, step(3.0, -0.4)),))
    res = simulate(G, Kd, sc)
    assert res.method == "foh"
    n = 200
    tk = np.arange(n + 1) * Ts
    close(res.t, tk, 1e-15)
    k = np.arange(n + 1)
    r = np.where(k >= 10, 1.0, 0.0)[:, None]             # step at 10 Ts
    f = np.column_stack([0 * tk, np.where(k >= 60, -0.4, 0.0)])
    Y, U, A = discrete_loop(G, Kd, Ts, n, r, f)
    close(res.y, Y, 1e-9)
    close(res.u, U, 1e-9)
    close(res.a, A, 1e-9)


def test_sampled_controller_converges_to_the_continuous_one():
    G, K = rand_loop(12)
    sc = Scenario(12.0, 0.04, reference=(step(0.4),),
                  faults=(Fault("actuator", 0, ramp(4.0, 8.0)),))
    cont = simulate(G, K, sc)
    errs = []
    for Ts in (0.02, 0.01, 0.005):
        res = simulate(G, control.sample_system(K.K, Ts, "zoh"), sc)
        close(res.t, cont.t, 1e-12)
        errs.append(np.abs(res.y - cont.y).max())
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert errs[-1] < 1e-2 * np.abs(cont.y).max()
    assert np.all((ratios > 1.7) & (ratios < 2.3)), (errs, ratios)   # O(Ts)


def test_sampled_controller_holds_between_instants():
    G, K = rand_loop(13)
    Ts = 0.1
    res = simulate(G, control.sample_system(K.K, Ts, "zoh"),
                   Scenario(2.0, 0.025, reference=(step(0.0),)))
    # within each sampling interval the four outputs share one u and a
    for k in range(20):
        block = (res.t >= k * Ts - 1e-12) & (res.t < (k + 1) * Ts - 1e-12)
        assert block.sum() == 4
        assert np.ptp(res.u[block], axis=0).max() == 0.0
        assert np.ptp(res.a[block], axis=0).max() == 0.0
    assert np.ptp(res.y[(res.t > 0.1) & (res.t < 0.2)], axis=0).max() > 0


def test_sampled_controller_on_the_nonlinear_pendulum():
    plant, lin, K, _ = lqg_pendulum()
    Ts = 0.005
    Kd = control.sample_system(K.K, Ts, "zoh")
    sc = Scenario(3.0, 0.01, reference=(step(0.5, 0.2),),
                  faults=(Fault("actuator", 0, ramp(1.5, 2.5, 0.3)),),
                  input_gain=1.1)
    rk4 = simulate(plant, Kd, sc)
    assert rk4.method == "rk4"
    radau = simulate(plant, Kd, sc, method="Radau", rtol=1e-10, atol=1e-13)
    close(rk4.y, radau.y, 1e-7)
    close(rk4.u, radau.u, 1e-7)
    # and it is close to the continuous controller
    cont = simulate(plant, K, sc)
    assert np.abs(rk4.y - cont.y).max() < 0.05 * np.abs(cont.y).max()


# ---------------------------------------------------------------- noise

def zero_controller(n_y, n_u, n_a=1):
    return FourDOF(control.ss([], [], [], np.zeros((n_a + n_u, 1 + n_y))),
                   1, n_y, n_a, n_u)


def test_noise_is_deterministic_and_reaches_only_the_measurement():
    G, _ = rand_loop(1)
    K0 = zero_controller(2, 2)
    sc = Scenario(20.0, 0.01, noise=Noise((0.01, 0.02), 20.0, seed=4))
    a, b = simulate(G, K0, sc), simulate(G, K0, sc)
    assert np.array_equal(a.y_m, b.y_m)
    c = simulate(G, K0, Scenario(20.0, 0.01, noise=Noise((0.01, 0.02), 20.0,
                                                          seed=5)))
    assert np.abs(a.y_m - c.y_m).max() > 1e-3
    assert np.array_equal(a.y, np.zeros_like(a.y))     # open loop: y stays 0
    assert np.abs(a.y_m).max() > 0.01
    # a longer run extends the same noise
    d = simulate(G, K0, Scenario(30.0, 0.01, noise=Noise((0.01, 0.02), 20.0,
                                                         seed=4)))
    close(d.y_m[:a.t.size], a.y_m, 0, 1e-15)
    # with feedback the noise reaches y through the controller
    G1, K1 = rand_loop(1)
    e = simulate(G1, K1, sc)
    assert np.abs(e.y).max() > 0


def test_noise_rms_and_corner_frequency():
    G, _ = rand_loop(1)
    K0 = zero_controller(2, 2)
    wb, std = 10.0, np.array([0.02, 0.05])
    sc = Scenario(2000.0, 0.01, noise=Noise(tuple(std), wb, seed=1))
    n = simulate(G, K0, sc).y_m
    rms = np.sqrt(np.mean(n ** 2, axis=0))
    assert np.all(np.abs(rms / std - 1) < 0.03), rms / std
    # autocorrelation of a first-order low pass: exp(-wb tau)
    for lag in (5, 10, 20):                       # tau = 0.05, 0.1, 0.2 s
        rho = np.mean(n[lag:] * n[:-lag], axis=0) / np.mean(n ** 2, axis=0)
        assert np.all(np.abs(rho - np.exp(-wb * lag * 0.01)) < 0.03), rho
    # the spectrum is S0 / (1 + (w / wb)^2) (Welch): P (1 + (w / wb)^2) is
    # the same constant at low frequencies and around the corner
    f, P = scipy.signal.welch(n[:, 1], fs=100.0, nperseg=8192)
    w = 2 * np.pi * f
    flat = P * (1 + (w / wb) ** 2)
    low = flat[(w > 0.02 * wb) & (w < 0.2 * wb)].mean()
    corner = flat[(w > 0.5 * wb) & (w < 2 * wb)].mean()
    assert abs(corner / low - 1) < 0.1, corner / low


def test_noise_in_every_path_is_the_same_signal():
    G, K = rand_loop(14)
    sc = Scenario(3.0, 0.05, reference=(step(1.0),),
                  noise=Noise(0.01, 5.0, seed=2))
    foh = simulate(G, K, sc)
    radau = simulate(G, K, sc, method="Radau")
    close(radau.y, foh.y, 1e-7)
    close(radau.y_m, foh.y_m, 1e-7)
    # ETDRK4 is exact on a linear loop, also with a stiff controller
    Gs, Ks = stiff_loop()
    sc2 = Scenario(20.0, 0.05, reference=(0.0, step(1.0)),
                   faults=(Fault("actuator", 1, ramp(5.0, 8.0)),),
                   noise=Noise((0.01, 0.02), 5.0, seed=3))
    exact = simulate(Gs, Ks, sc2)
    etd = simulate(Gs, Ks, sc2, method="etdrk4")
    for name in ("y", "y_m", "u", "a"):
        close(getattr(etd, name), getattr(exact, name), 1e-10)
    # the sampled controller sees the same noise samples at its instants
    Kd = control.sample_system(K.K, 0.05, "zoh")
    s = simulate(G, Kd, sc)
    close(s.y_m - s.y, foh.y_m - foh.y, 1e-12)


def test_etdrk4_on_a_noisy_nonlinear_loop_agrees_with_radau():
    plant, lin, K, _ = lqg_pendulum()
    sc = Scenario(1.2, 0.02, reference=(step(0.2, 0.3),), input_gain=1.1,
                  faults=(Fault("actuator", 0, ramp(0.3, 0.9, 0.5),
                                "multiplicative"),
                          Fault("sensor", 1, step(0.7, 0.05))),
                  noise=Noise((1e-3, 2e-3), 5.0, seed=7), x0=(0.01, 0, 0, 0))
    etd = simulate(plant, K, sc)
    assert etd.method == "etdrk4"
    radau = simulate(plant, K, sc, method="Radau", rtol=1e-11, atol=1e-14)
    for name in ("y", "y_m", "u", "a", "x"):
        close(getattr(etd, name), getattr(radau, name), 1e-8)


# ---------------------------------------------------------------- results

def test_result_fields_table_and_csv(tmp_path):
    G, K = rand_loop(0)
    sc = Scenario(2.0, 0.5, reference=(step(0.25),),
                  faults=(Fault("actuator", 1, 0.1), Fault("sensor", 0,
                                                            ramp(0, 1))))
    res = simulate(G, K, sc)
    assert isinstance(res, SimResult)
    assert res.t.tolist() == [0.0, 0.25, 0.5, 1.0, 1.5, 2.0]
    assert res.r.shape == (6, 1) and res.f.shape == (6, 2)
    assert res.y.shape == res.y_m.shape == (6, 2)
    assert res.u.shape == (6, 2) and res.a.shape == (6, 2)
    assert res.x.shape == (6, 3)
    assert res.fault_locations == (("actuator", 1), ("sensor", 0))
    assert res.scenario is sc
    close(res.f[:, 1], ramp(0, 1)(res.t), 0)
    header, data = res.as_table()
    assert header == ["t_s", "r1", "f1", "f2", "y1", "y2", "u1", "u2",
                      "a1", "a2"]
    close(data, np.column_stack([res.t, res.r, res.f, res.y, res.u, res.a]),
          0)
    path = res.to_csv(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(header) and len(lines) == 7
    close(np.loadtxt(path, delimiter=",", skiprows=1), data, 1e-11)


def test_output_grid_with_t_end_off_the_grid():
    G, K = rand_loop(0)
    res = simulate(G, K, Scenario(1.05, 0.1, reference=(ramp(0.33, 0.7),)))
    expect = sorted(set(np.round(np.arange(11) * 0.1, 12)) | {0.33, 0.7,
                                                              1.05})
    close(res.t, expect, 1e-12)


def test_plain_statespace_controller_and_design_objects():
    G, K = rand_loop(0)
    sc = Scenario(5.0, 0.1, reference=(step(1.0),))
    ref = simulate(G, K, sc)
    res = simulate(types.SimpleNamespace(plant=G), K.K, sc, n_r=1, n_a=2)
    close(res.y, ref.y, 0)
    res = simulate(G, types.SimpleNamespace(K=K.K), sc)
    close(res.a, ref.a, 0)
    # a 1DOF feedback controller without reference or alarm
    fb = simulate(G, K.K22, Scenario(5.0, 0.1, x0=(1.0, 0.0, 0.0)))
    assert fb.r.shape == (51, 0) and fb.a.shape == (51, 0)


def test_unstable_loop_warns_with_its_poles():
    G = control.ss(-1.0, 1.0, 1.0, 0.0)
    K = FourDOF(control.ss([], [], [], [[0, 0], [0, 3.0]]), 1, 1, 1, 1)
    with pytest.warns(UnstableLoopWarning, match=r"\[2\]"):
        res = simulate(G, K, Scenario(1.0, 0.1, x0=(1.0,)))
    close(res.y[:, 0], np.exp(2 * res.t), 1e-12)
    # gain perturbations count: stable nominally, unstable with 1.6 * 0.7
    K2 = FourDOF(control.ss([], [], [], [[0, 0], [0, 0.7]]), 1, 1, 1, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(G, K2, Scenario(1.0, 0.1))
    with pytest.warns(UnstableLoopWarning, match="input_gain"):
        simulate(G, K2, Scenario(1.0, 0.1, input_gain=1.6))
    # a sampled loop is judged in discrete time
    Kd = control.ss([], [], [], [[0, 0], [0, 3.0]], 0.1)
    with pytest.warns(UnstableLoopWarning, match="discrete"):
        simulate(G, Kd, Scenario(1.0, 0.1))


def test_non_finite_result_raises():
    G = control.ss(200.0, 1.0, 1.0, 0.0)
    K = FourDOF(control.ss([], [], [], np.zeros((2, 2))), 1, 1, 1, 1)
    with pytest.warns(UnstableLoopWarning):
        with pytest.raises(SimulationError, match="non-finite"):
            simulate(G, K, Scenario(10.0, 0.5, x0=(1.0,)))
    # x' = x (x - 1) from x0 = 2 escapes to infinity at t = ln 2
    blow = NonlinearPlant(lambda t, x, u: x * (x - 1), lambda x: x, 1, 1, 1)
    K0 = FourDOF(control.ss([], [], [], np.zeros((2, 2))), 1, 1, 1, 1)
    with pytest.raises(SimulationError, match="solver failed"):
        simulate(blow, K0, Scenario(2.0, 0.1, x0=(2.0,)))


# ---------------------------------------------------------------- validation

G0 = control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
K0 = FourDOF(control.ss([], [], [], np.zeros((3, 3))), 1, 2, 1, 2)


def good(**kw):
    base = dict(t_end=1.0, dt=0.1)
    base.update(kw)
    return Scenario(**base)


@pytest.mark.parametrize("make, exc, match", [
    (lambda: Scenario(0.0, 0.1), ValueError, "t_end"),
    (lambda: Scenario(1.0, 0.0), ValueError, "dt"),
    (lambda: Scenario(1.0, -0.1), ValueError, "dt"),
    (lambda: Scenario(1.0, 2.0), ValueError, "dt"),
    (lambda: Scenario(1.0, 0.1, reference="step"), TypeError, "reference"),
    (lambda: Scenario(1.0, 0.1, reference=(object(),)), TypeError,
     r"reference\[0\]"),
    (lambda: Scenario(1.0, 0.1, faults=("x",)), TypeError, r"faults\[0\]"),
    (lambda: Scenario(1.0, 0.1, faults=3), TypeError, "faults"),
    (lambda: Scenario(1.0, 0.1, noise=0.1), TypeError, "noise"),
    (lambda: Scenario(1.0, 0.1, input_gain=np.nan), ValueError, "input_gain"),
    (lambda: Scenario(1.0, 0.1, output_gain="x"), TypeError, "output_gain"),
    (lambda: Scenario(1.0, 0.1, x0=[[1.0]]), ValueError, "x0"),
    (lambda: Fault("motor", 0, 1.0), ValueError, "location"),
    # _validate.check_choice's sentence (one wording for an unknown option)
    (lambda: Fault("motor", 0, 1.0), ValueError,
     r"^Parameter location is 'motor' but should be one of 'actuator', 'sensor' "
     r"\(where the fault acts\)\.$"),
    (lambda: Fault("actuator", 0, 1.0, kind="times"), ValueError,
     r"^Parameter kind is 'times' but should be one of 'additive', 'multiplicative'"),
    (lambda: Fault("actuator", -1, 1.0), ValueError, "channel"),
    (lambda: Fault("actuator", 0.5, 1.0), TypeError, "channel"),
    (lambda: Fault("actuator", 0, "ramp"), TypeError, "signal"),
    (lambda: Fault("actuator", 0, 1.0, "bias"), ValueError, "kind"),
    (lambda: Noise(-0.1, 10.0), ValueError, "std"),
    (lambda: Noise(0.1, 0.0), ValueError, "bandwidth"),
    (lambda: Noise(0.1, 10.0, seed=-1), TypeError, "seed"),
    (lambda: Noise(0.1, 10.0, seed=1.5), TypeError, "seed"),
    (lambda: NonlinearPlant(3, lambda x: x, 1, 1, 1), TypeError, "rhs"),
    (lambda: NonlinearPlant(lambda t, x, u: x, None, 1, 1, 1), TypeError,
     "output"),
    (lambda: NonlinearPlant(lambda t, x, u: x, lambda x: x, 0, 1, 1),
     ValueError, "n_states"),
    (lambda: NonlinearPlant(lambda t, x, u: x, lambda x: x, 1, 1, 1,
                            jacobian=1), TypeError, "jacobian"),
])
def test_scenario_parts_reject_bad_arguments(make, exc, match):
    with pytest.raises(exc, match=match):
        make()


@pytest.mark.parametrize("call, exc, match", [
    (lambda: simulate("G", K0, good()), TypeError, "plant"),
    (lambda: simulate(control.ss(-1, 1, 1, 0, 0.1), K0, good()), ValueError,
     "plant"),
    (lambda: simulate(G0, "K", good()), TypeError, "controller"),
    (lambda: simulate(G0, FourDOF(control.ss([], [], [], np.zeros((2, 2))),
                                  1, 1, 1, 1), good()), ValueError,
     "controller"),
    (lambda: simulate(G0, np.zeros((1, 1)), good()), ValueError,
     "controller"),
    (lambda: simulate(G0, K0.K, good(), n_r=2), ValueError, "n_r"),
    (lambda: simulate(G0, K0, good(), n_a=3), ValueError, "n_a"),
    (lambda: simulate(G0, K0.K, good(), n_a=-1), ValueError, "n_a"),
    (lambda: simulate(G0, control.ss([], [], [], np.zeros((3, 3)), True),
                      good()), ValueError, "controller"),
    (lambda: simulate(G0, K0, (1.0, 0.1)), TypeError, "scenario"),
    (lambda: simulate(G0, K0, good(reference=(1.0, 2.0))), ValueError,
     "scenario.reference"),
    (lambda: simulate(G0, K0, good(faults=(Fault("actuator", 2, 1.0),))),
     ValueError, r"scenario.faults\[0\].channel"),
    (lambda: simulate(G0, K0, good(faults=(Fault("actuator", 0, 1.0),
                                           Fault("sensor", 5, 1.0)))),
     ValueError, r"scenario.faults\[1\].channel"),
    (lambda: simulate(G0, K0, good(input_gain=(1.0, 1.0, 1.0))), ValueError,
     "scenario.input_gain"),
    (lambda: simulate(G0, K0, good(output_gain=(1.0,) * 3)), ValueError,
     "scenario.output_gain"),
    (lambda: simulate(G0, K0, good(x0=(1.0,))), ValueError, "scenario.x0"),
    (lambda: simulate(G0, K0, good(noise=Noise((0.1,) * 3, 1.0))),
     ValueError, "scenario.noise.std"),
    (lambda: simulate(G0, K0, Scenario(1e4, 0.1, noise=Noise(0.1, 1e4))),
     ValueError, "scenario.noise.bandwidth"),
    (lambda: simulate(G0, K0, good(reference=(lambda t: "x",))), TypeError,
     r"scenario.reference\[0\]"),
    (lambda: simulate(G0, K0, good(reference=(lambda t: np.nan + 0 * np.asarray(t),))),
     ValueError, r"scenario.reference\[0\]"),
    (lambda: simulate(G0, K0, good(), method="euler"), ValueError, "method"),
    # an unknown option: _validate.check_choice's sentence (one wording)
    (lambda: simulate(G0, K0, good(), method="euler"), ValueError,
     r"^Parameter method is 'euler' but should be one of 'auto', 'foh', 'etdrk4', "
     r"'rk4', .*\(the integrator of the simulation\)\.$"),
    (lambda: simulate(G0, K0, good(), method=3), TypeError,
     r"^Parameter method should be one of 'auto', .*but got int 3\.$"),
    (lambda: simulate(G0, K0, good(), method="rk4"), ValueError, "method"),
    (lambda: simulate(G0, control.ss([], [], [], np.zeros((3, 3)), 0.1),
                      good(), method="etdrk4"), ValueError, "method"),
    (lambda: simulate(G0, K0, good(faults=(Fault("actuator", 0, 1.0,
                                                 "multiplicative"),)),
                      method="foh"), ValueError, "method"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: -x, lambda x: x, 2, 2,
                                     2), K0, good(), method="foh"),
     ValueError, "method"),
    (lambda: simulate(G0, K0, good(), rtol=0.0), ValueError, "rtol"),
    (lambda: simulate(G0, K0, good(), atol=-1.0), ValueError, "atol"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: x[:1], lambda x: x, 2,
                                     2, 2), K0, good()), ValueError,
     r"plant: its rhs"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: x, lambda x: x[:1], 2,
                                     2, 2), K0, good()), ValueError,
     r"plant: its output"),
    (lambda: simulate(NonlinearPlant(lambda t, x: x, lambda x: x, 2, 2, 2),
                      K0, good()), TypeError, r"plant: calling its rhs"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: np.full(2, np.inf), lambda x: x, 2,
                                     2, 2), K0, good(x0=(1.0, 1.0))),
     ValueError, "plant: its rhs.*non-finite"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: -x, lambda x: x, 2, 2, 2,
                                     jacobian=lambda t, x, u: np.eye(3)),
                      K0, good()), ValueError, "plant: its jacobian"),
    (lambda: simulate(NonlinearPlant(lambda t, x, u: -x, lambda x: x, 2, 2,
                                     2),
                      control.ss([], [], [], np.zeros((3, 3)), 0.1), good(),
                      method="foh"), ValueError, "method='foh'"),
])
def test_simulate_rejects_bad_arguments(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_algebraic_loop_is_rejected():
    G = control.ss(-1.0, 1.0, 1.0, 1.0)                  # D = 1
    K = FourDOF(control.ss([], [], [], [[0, 0], [0, 1.0]]), 1, 1, 1, 1)
    # the package's one well-posedness test and wording, then which loop it is
    with pytest.raises(WellPosednessError, match="simulate: the interconnection is not well "
                       "posed.*The loop runs through the feedthrough of the plant.*controller"):
        simulate(G, K, Scenario(1.0, 0.1))
    # a gain perturbation that makes I - D_K D g singular is caught too
    K2 = FourDOF(control.ss([], [], [], [[0, 0], [0, 0.5]]), 1, 1, 1, 1)
    with pytest.raises(ValueError, match="not well posed"):
        simulate(G, K2, Scenario(1.0, 0.1, input_gain=2.0))


def test_loop_that_becomes_ill_posed_during_the_run():
    # a multiplicative actuator fault takes the gain through D_K D g = 1
    G = control.ss(-1.0, 1.0, 1.0, 1.0)
    K = FourDOF(control.ss([], [], [], [[0, 0], [0, 0.25]]), 1, 1, 1, 1)
    sc = Scenario(2.0, 0.1, faults=(Fault("actuator", 0, ramp(0.5, 1.5, 4.0),
                                          "multiplicative"),))
    # nominally well posed and stable (u = (x + u) / 4), singular at g = 4
    with pytest.raises(WellPosednessError, match=r"simulate at t = [\d.]+ to [\d.]+: the "
                       "interconnection is not well posed"):
        simulate(G, K, sc)


def test_linearize_checks_the_operating_point():
    P = NonlinearPlant(lambda t, x, u: -x + u, lambda x: x, 2, 2, 2)
    with pytest.raises(ValueError, match="Parameter x has 3 entries"):
        P.linearize(x=np.zeros(3))
    lin = P.linearize(x=(1.0, 2.0), u=(0.5, 0.5))
    close(lin.A, -np.eye(2), 1e-9)
    close(lin.B, np.eye(2), 1e-9)


def test_a_discrete_controller_without_a_sampling_period_asks_for_one():
    """dt=True means 'discrete, period unspecified': the message says that and
    what to do, instead of asking for a continuous-time system."""
    G, K = rand_loop(3)
    Kd = control.sample_system(K.K, 0.1, method="zoh")
    unspecified = control.ss(Kd.A, Kd.B, Kd.C, Kd.D, True)
    sc = Scenario(1.0, 0.1, reference=(step(0.2),))
    with pytest.raises(ValueError, match=r"discrete-time system without a sampling "
                       r"period \(dt=True\).*numeric period") as err:
        simulate(G, unspecified, sc, n_r=1, n_a=2)
    assert "continuous-time" not in str(err.value)
    # the same controller with its period runs
    res = simulate(G, Kd, sc, n_r=1, n_a=2)
    assert res.t[-1] == pytest.approx(1.0)


def test_csv_header_carries_units_and_counts_from_one(tmp_path):
    G, K = rand_loop(4)
    sc = Scenario(0.5, 0.25, reference=(step(0.1),),
                  faults=(Fault("actuator", 1, step(0.2)), Fault("sensor", 0, 0.5,
                                                                  kind="multiplicative")))
    res = simulate(G, K, sc)
    units = {"r": ["rad"], "f": ["m/s^2", "1"], "y": ["rad", "V"],
             "u": ["m/s^2", "N m"], "a": ["m/s^2", "1"]}
    header, data = res.as_table(units)
    assert header == ["t_s", "r1_rad", "f1_m_per_s2", "f2", "y1_rad", "y2_V",
                      "u1_m_per_s2", "u2_N_m", "a1_m_per_s2", "a2"]
    path = res.to_csv(tmp_path / "run.csv", units=units)
    assert path.read_text().splitlines()[0] == ",".join(header)
    np.testing.assert_allclose(np.loadtxt(path, delimiter=",", skiprows=1), data,
                               rtol=1e-11)
    with pytest.raises(ValueError, match=r"units\['y'\] should give 2 unit\(s\).*gives 1"):
        res.as_table({"y": ["rad"]})
    with pytest.raises(TypeError, match="Parameter units should be a dict"):
        res.as_table(["rad"])
