"""Helpers that the chapters of the course share, kept out of their reading flow.

Chapter 02 (and its second part) checks every identity of thesis chapter 3
against an *independent* evaluation, builds a hand-made 4DOF controller
for the article plant and an internal-model (IMC) controller. The code for
that lives here so that the notebooks show calls and their explanation:

* :func:`fresp`, :func:`assert_close`, :func:`same_poles`: the independent
  checks (a dense solve at each frequency, a relative comparison, pole sets
  matched one by one), deliberately not the library's own evaluators;
* :func:`static`, :func:`four_dof`, :func:`random_stable`,
  :func:`closed_loop_poles`: small builders;
* :func:`article_controller`, :func:`without_alarm`,
  :func:`inverse_with_lowpass`, :func:`imc_control_part`: the controllers
  of chapter 02, sections 1 and 3;
* :func:`observer_run`: chapter 01's plant and observer residual
  simulated together.
"""

from __future__ import annotations

import types

import control
import numpy as np
import scipy.signal

from fourdof_edu.fourdof import FourDOF, closed_loop_maps
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug

__all__ = ["fresp", "assert_close", "static", "four_dof", "closed_loop_poles",
           "same_poles", "random_stable", "article_controller", "without_alarm",
           "inverse_with_lowpass", "imc_control_part", "observer_run"]


def fresp(sys, s):
    """``C (sI - A)^-1 B + D`` at each complex point ``s``, by a dense solve.

    Independent of the library's algebra on purpose (``s = 1j * omega`` on
    the imaginary axis). Returns an array of shape ``(len(s), outputs,
    inputs)``.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(si * np.eye(n) - A, B) + D if n else D + 0j
                     for si in np.atleast_1d(s)])


def assert_close(X, Y, tol=1e-9):
    """Assert that ``X`` equals ``Y`` up to ``tol`` relative to the size of ``Y``.

    Returns the largest deviation.
    """
    X, Y = np.asarray(X), np.asarray(Y)
    err = float(np.abs(X - Y).max())
    assert err <= tol * max(1.0, float(np.abs(Y).max())), f"deviation {err:.3g}"
    return err


def static(D):
    """A constant gain matrix as a StateSpace without states."""
    D = np.atleast_2d(np.asarray(D, dtype=float))
    return control.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])),
                      np.zeros((D.shape[0], 0)), D)


def four_dof(K11, K12, K_u, n_r):
    """The 4DOF controller ``[a; u] = [K11 K12; K_u] [r; y]`` as one system.

    An alarm part (``K11``: r -> a, ``K12``: y -> a) and a control part
    ``K_u``: [r; y] -> u, realised as ONE system so that K21 and K22 may
    share states (an integrator, say).
    """
    P = daug(K11, K12, K_u)                  # inputs [r; y; r; y], outputs [a; a; u]
    n_y, n_a, n_u = K12.ninputs, K11.noutputs, K_u.noutputs
    E = np.eye(n_r + n_y)
    copy_in = np.vstack([E[:n_r], E[n_r:], E])                     # [r; y] -> [r; y; r; y]
    add_out = np.block([[np.eye(n_a), np.eye(n_a), np.zeros((n_a, n_u))],
                        [np.zeros((n_u, 2 * n_a)), np.eye(n_u)]])  # [a1; a2; u] -> [a1 + a2; u]
    K = control.ss(P.A, P.B @ copy_in, add_out @ P.C, add_out @ P.D @ copy_in)
    return FourDOF(K, n_r, n_y, n_a, n_u)


def closed_loop_poles(G, K):
    """Poles of the loop of ``G`` and ``K``: every closed-loop map holds all its states."""
    return np.linalg.eigvals(closed_loop_maps(G, K)["T_yr"].A)


def same_poles(p, q, tol=1e-8):
    """Whether ``p`` and ``q`` hold the same numbers in any order, matched one by one."""
    p, q = list(np.asarray(p, complex)), list(np.asarray(q, complex))
    if len(p) != len(q):
        return False
    for x in p:
        k = int(np.argmin([abs(x - y) for y in q]))
        if abs(x - q[k]) > tol * max(1.0, abs(x)):
            return False
        q.pop(k)
    return True


def random_stable(rng, n, p, m):
    """A random stable system: the eigenvalues of A shifted left of -0.5.

    ``rng`` is a ``numpy.random.Generator`` (seeded by the caller).
    """
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    return control.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                      0.3 * rng.standard_normal((p, m)))


def article_controller(G, k_r=0.05, k_y=0.05, tau=2.0,
                       observer_poles=(-0.6, -0.7, -0.8, -0.9)):
    """The hand-made 4DOF controller of chapter 02 for a square 2x2 plant.

    Control part: an integral controller decoupled at DC,
    ``u_c = G(0)^-1 xi``, ``xi' = k_r r - k_y y_f``, on the measurement
    filtered by ``y_f' = (y_m - y_f) / tau``. Alarm part: an observer of the
    plant extended by a constant actuator fault (state ``[x; f]``), run on
    ``u_c`` and ``y_m`` with its poles at ``observer_poles``; the alarm is
    the fault estimate.

    Returns
    -------
    FourDOF
        States ``[y_f; xi; x_hat; f_hat]``, inputs ``[r; y_m]``, outputs
        ``[a; u_c]``.
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C))
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    G0inv = np.linalg.inv(G.dcgain())
    # the extended model of the observer: state [x; f], f a constant actuator fault
    Ae = np.block([[A, B], [Z2, Z2]])
    Be = np.vstack([B, Z2])
    Ce = np.hstack([C, Z2])
    L = scipy.signal.place_poles(Ae.T, Ce.T, observer_poles).gain_matrix.T
    AK = np.block([[-I2 / tau, Z2, np.zeros((2, 4))],
                   [-k_y * I2, Z2, np.zeros((2, 4))],
                   [np.zeros((4, 2)), Be @ G0inv, Ae - L @ Ce]])
    BK = np.block([[Z2, I2 / tau],
                   [k_r * I2, Z2],
                   [np.zeros((4, 2)), L]])
    CK = np.block([[np.zeros((2, 6)), I2],                   # a = f_hat
                   [Z2, G0inv, np.zeros((2, 4))]])           # u_c = G(0)^-1 xi
    return FourDOF(control.ss(AK, BK, CK, np.zeros((4, 4))), n_r=2, n_y=2, n_a=2, n_u=2)


def without_alarm(K):
    """The same controller with its alarm rows zeroed: a 2DOF controller."""
    Ks = K.K
    C = np.vstack([0 * Ks.C[:K.n_a], Ks.C[K.n_a:]])
    D = np.vstack([0 * Ks.D[:K.n_a], Ks.D[K.n_a:]])
    return FourDOF(control.ss(Ks.A, Ks.B, C, D), K.n_r, K.n_y, K.n_a, K.n_u)


def inverse_with_lowpass(G, lam):
    """``Q = G^-1 lam / (s + lam)`` for a plant with square, invertible B and C.

    Stable and proper for the article plant (no zeros, D = 0).
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C))
    n = A.shape[0]
    Bi, Ci = np.linalg.inv(B), np.linalg.inv(C)
    return control.ss(-lam * np.eye(n), Ci, -lam * Bi @ (lam * np.eye(n) + A), lam * Bi @ Ci)


def imc_control_part(Q):
    """The control part ``[C21 C22] = [Q, -Q]`` of an IMC controller, as one system."""
    return control.ss(Q.A, np.hstack([Q.B, -Q.B]), Q.C, np.hstack([Q.D, -Q.D]))


def observer_run(G, R, t, u, *, f=None, theta=None, gain=None, sigma=0.0, seed=0,
                 alarm=None):
    """Simulate a plant and an observer residual generator together (chapter 01).

    The plant receives ``(1 + theta) u + f`` (through an optional actuator
    gain error ``gain``), the residual generator ``R`` receives the
    commanded ``u`` and the measured ``y + n`` (white noise of standard
    deviation ``sigma``, seeded), optionally followed by a static alarm
    matrix ``alarm``. Both are one system (connected with ``sysic``) and are
    integrated together by ``control.forced_response``.

    Parameters
    ----------
    G : control.StateSpace
        The plant, ``n_u`` inputs.
    R : control.StateSpace
        Residual generator with inputs ``[u; y]``.
    t : array_like
        Time points in seconds.
    u : ndarray, shape (len(t), n_u)
        The commanded input.
    f, theta : ndarray, shape (len(t), n_u), optional
        Additive and multiplicative actuator faults (default none).
    gain : sequence of float, optional
        Actuator gain error: the plant is ``G diag(gain)``.
    sigma : float
        Standard deviation of the measurement noise.
    seed : int
        Seed of the noise.
    alarm : ndarray, optional
        Static matrix applied to the residual (default the identity).

    Returns
    -------
    types.SimpleNamespace
        ``t``, ``r`` (a zero reference column), ``f`` (the injected fault,
        ``f + theta u``: the additive equivalent of a multiplicative fault),
        ``a`` (alarms), ``y`` and ``fault_locations``: the fields that
        :func:`fourdof_edu.diagnosis.alarm_metrics` reads.
    """
    t = np.asarray(t, dtype=float)
    N, n_u = t.size, G.ninputs
    u = np.asarray(u, dtype=float)
    f = np.zeros((N, n_u)) if f is None else np.asarray(f, dtype=float)
    theta = np.zeros((N, n_u)) if theta is None else np.asarray(theta, dtype=float)
    u_true = (1 + theta) * u + f
    Gp = G if gain is None else G * np.diag(gain)
    W = np.eye(R.noutputs) if alarm is None else np.asarray(alarm, dtype=float)
    n_y = G.noutputs
    both = sysic({"G": Gp, "R": R, "W": W}, f"[u_true{{{n_u}}}; u{{{n_u}}}; n{{{n_y}}}]",
                 "[W; G]", {"G": "[u_true]", "R": "[u; G + n]", "W": "[R]"})
    noise = sigma * np.random.default_rng(seed).standard_normal((N, n_y))
    out = control.forced_response(both, t, np.hstack([u_true, u, noise]).T).outputs.T
    n_a = W.shape[0]
    return types.SimpleNamespace(
        t=t, r=np.zeros((N, 1)), f=f + theta * u, a=out[:, :n_a], y=out[:, n_a:],
        fault_locations=tuple(("actuator", k) for k in range(n_u)))
