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
  simulated together;
* :func:`table1_forms`, :func:`table2_forms`: thesis Tables 1 and 2
  written out as formulas, evaluated point by point (chapter 02, part 2);
* :func:`plot_mu_against_sigma`, :func:`plot_dk_iterations`,
  :func:`plot_real_mu`: the figures of chapter 06;
* :func:`signal_groups`, :func:`variant_row`, :func:`variant_table`,
  :func:`fault_to_alarm_gains`, :func:`plot_fault_to_alarm`: the
  bookkeeping and figures of chapter 07;
* :func:`true_runs`, :func:`hold_decisions`, :func:`alarm_run_like`: the
  decision-logic bookkeeping of chapter 08b.
"""

from __future__ import annotations

import functools
import types

import control
import matplotlib.pyplot as plt
import numpy as np
import scipy.signal

from fourdof_edu.fourdof import FourDOF, c_from_k, closed_loop_maps
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug
from fourdof_edu.norms import sigma
from fourdof_edu.plotting import plot_mu

__all__ = ["fresp", "assert_close", "static", "four_dof", "closed_loop_poles",
           "same_poles", "random_stable", "article_controller", "without_alarm",
           "inverse_with_lowpass", "imc_control_part", "observer_run",
           "table1_forms", "table2_forms", "plot_mu_against_sigma",
           "plot_dk_iterations", "plot_real_mu", "signal_groups", "variant_row",
           "variant_table", "fault_to_alarm_gains", "plot_fault_to_alarm",
           "true_runs", "hold_decisions", "alarm_run_like"]


def fresp(sys, s):
    """``C (sI - A)^-1 B + D`` at each complex point ``s``, by a dense solve.

    Independent of the library's algebra on purpose (``s = 1j * omega`` on
    the imaginary axis). Returns an array of shape ``(len(s), outputs,
    inputs)``.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    if not n:
        return np.broadcast_to(D + 0j, (s.size,) + D.shape).copy()
    # one batched LAPACK solve for all points: the same dense solve at each
    pencils = s[:, None, None] * np.eye(n) - A
    return C @ np.linalg.solve(pencils, np.broadcast_to(B, (s.size,) + B.shape)) + D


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


@functools.lru_cache(maxsize=32)
def _observer_gain(Ae_bytes, Ce_bytes, n, p, poles):
    """The observer gain of :func:`article_controller`, by pole placement.

    Kept per plant and poles: it does not depend on the control gains, and
    chapter 02 sweeps those over many values (``place_poles`` iterates and
    is the slow part of building the controller).
    """
    Ae = np.frombuffer(Ae_bytes).reshape(n, n)
    Ce = np.frombuffer(Ce_bytes).reshape(p, n)
    L = scipy.signal.place_poles(Ae.T, Ce.T, poles).gain_matrix.T
    L.setflags(write=False)
    return L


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
    L = _observer_gain(Ae.tobytes(), Ce.tobytes(), Ae.shape[0], Ce.shape[0],
                       tuple(observer_poles))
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


def _sensitivities(Gs, K22):
    """``S_o, S_i, H_o, H_i`` at each point from the responses of G and K22."""
    Iy, Iu = np.eye(Gs.shape[1]), np.eye(Gs.shape[2])
    So, Si = np.linalg.inv(Iy - Gs @ K22), np.linalg.inv(Iu - K22 @ Gs)
    return So, Si, Iy - So, Iu - Si


def table1_forms(G, K, s):
    """Thesis Table 1: every nominal closed-loop map in K-form and in C-form.

    Each formula is evaluated point by point from the responses of ``G``,
    the blocks of ``K`` and those of ``C = c_from_k(K, G)`` (by
    :func:`fresp`, a dense solve), so that the result is independent of
    :func:`fourdof_edu.fourdof.closed_loop_maps`, which closes the loop in
    state space. With ``S_o = (I - G K22)^-1``, ``S_i = (I - K22 G)^-1``,
    ``H_o = -G K22 S_o`` and ``H_i = -K22 G S_i``:

    ======== ======================= ===============
    map      K-form                  C-form
    ======== ======================= ===============
    T_yr     S_o G K21               G C21
    T_yn_o   -H_o                    G C22
    T_yn_i   S_o G                   G (C22 G + I)
    T_yw     S_o                     G C22 + I
    T_ar     K11 + K12 S_o G K21     C11
    T_an_i   K12 G S_i               C12 G
    T_an_o   K12 S_o                 C12
    T_aw     K12 S_o                 C12
    T_ur     S_i K21                 C21
    T_un_i   S_i                     I + C22 G
    T_un_o   S_i K22                 C22
    T_uw     K22 S_o                 C22
    ======== ======================= ===============

    The maps from the plant input ``u`` are not in the thesis' table; Table
    2 needs them.

    Parameters
    ----------
    G : control.StateSpace
        The plant.
    K : FourDOF
        A controller that stabilises ``G``.
    s : array_like of complex
        The points (``1j * omega`` on the imaginary axis).

    Returns
    -------
    dict
        ``name: (K-form, C-form)``, each an array of shape ``(len(s), rows,
        columns)``.

    Examples
    --------
    >>> from fourdof_edu.plants import tyler_morari
    >>> G = tyler_morari()
    >>> forms = table1_forms(G, article_controller(G), [0.1j, 1j])
    >>> k_form, c_form = forms["T_yr"]
    >>> k_form.shape, bool(np.allclose(k_form, c_form))
    ((2, 2, 2), True)
    """
    Cp = c_from_k(K, G)
    Gs = fresp(G, s)
    K11, K12, K21, K22 = (fresp(b, s) for b in (K.K11, K.K12, K.K21, K.K22))
    C11, C12, C21, C22 = (fresp(b, s) for b in (Cp.K11, Cp.K12, Cp.K21, Cp.K22))
    Iy, Iu = np.eye(G.noutputs), np.eye(G.ninputs)
    So, Si, Ho, _ = _sensitivities(Gs, K22)
    return {
        "T_yr": (So @ Gs @ K21, Gs @ C21),
        "T_yn_o": (-Ho, Gs @ C22),
        "T_yn_i": (So @ Gs, Gs @ (C22 @ Gs + Iu)),
        "T_yw": (So, Gs @ C22 + Iy),
        "T_ar": (K11 + K12 @ So @ Gs @ K21, C11),
        "T_an_i": (K12 @ Gs @ Si, C12 @ Gs),
        "T_an_o": (K12 @ So, C12),
        "T_aw": (K12 @ So, C12),
        "T_ur": (Si @ K21, C21),
        "T_un_i": (Si, Iu + C22 @ Gs),
        "T_un_o": (Si @ K22, C22),
        "T_uw": (K22 @ So, C22),
    }


def table2_forms(G, K, Delta, s):
    """Thesis Table 2: the closed-loop maps of a perturbed plant from the nominal ones.

    Each row is exact for the perturbation form in its label only (thesis
    Figure 9), with ``D`` the perturbation:

    ============= ========================================== ==========================
    plant         perturbed map                              maps ``oi``
    ============= ========================================== ==========================
    G(I+D)        (I + H_i D)^-1 T_oi                        un_i, un_o, uw, ur
    G(I+D)^-1     T_oi (I + D S_i)^-1                        an_i, yn_i
    G(I+D)^-1     T_ar - T_an_i (I + D S_i)^-1 D T_ur        ar
    (I+D)G        T_oi (I + D H_o)^-1                        yw, un_o, uw, an_o, aw
    (I+D)^-1G     (I + S_o D)^-1 T_oi                        yn_o, yn_i, yr
    (I+D)^-1G     T_ar - T_an_o D (I + S_o D)^-1 T_yr        ar
    ============= ========================================== ==========================

    The nominal maps ``T_oi`` come from
    :func:`fourdof_edu.fourdof.closed_loop_maps`, the sensitivities and the
    perturbation from :func:`fresp` at the points ``s``.

    Parameters
    ----------
    G : control.StateSpace
        The nominal plant (square).
    K : FourDOF
        A controller that stabilises ``G``.
    Delta : control.StateSpace
        The perturbation, as square as ``G``.
    s : array_like of complex
        The points.

    Returns
    -------
    list of tuple
        ``(plant label, oi, perturbed map)``, the map an array of shape
        ``(len(s), rows, columns)``; the labels are those of the table.

    Examples
    --------
    The first row against the loop closed on the perturbed plant itself:

    >>> from fourdof_edu.plants import tyler_morari
    >>> G = tyler_morari()
    >>> K = article_controller(G)
    >>> Delta = static(0.1 * np.eye(2))
    >>> plant, oi, table = table2_forms(G, K, Delta, [0.5j])[0]
    >>> plant, oi
    ('G(I+D)', 'un_i')
    >>> direct = closed_loop_maps(G * static(1.1 * np.eye(2)), K)["T_un_i"]
    >>> bool(np.allclose(fresp(direct, [0.5j]), table))
    True
    """
    q = {name: fresp(sys, s) for name, sys in closed_loop_maps(G, K).items()}
    Dj = fresp(Delta, s)
    So, Si, Ho, Hi = _sensitivities(fresp(G, s), fresp(K.K22, s))
    inv, I = np.linalg.inv, np.eye(G.ninputs)
    rows = [("G(I+D)", oi, inv(I + Hi @ Dj) @ q["T_" + oi]) for oi in ("un_i", "un_o", "uw", "ur")]
    rows += [("G(I+D)^-1", oi, q["T_" + oi] @ inv(I + Dj @ Si)) for oi in ("an_i", "yn_i")]
    rows += [("G(I+D)^-1", "ar", q["T_ar"] - q["T_an_i"] @ inv(I + Dj @ Si) @ Dj @ q["T_ur"])]
    rows += [("(I+D)G", oi, q["T_" + oi] @ inv(I + Dj @ Ho))
             for oi in ("yw", "un_o", "uw", "an_o", "aw")]
    rows += [("(I+D)^-1G", oi, inv(I + So @ Dj) @ q["T_" + oi]) for oi in ("yn_o", "yn_i", "yr")]
    rows += [("(I+D)^-1G", "ar", q["T_ar"] - q["T_an_o"] @ Dj @ inv(I + So @ Dj) @ q["T_yr"])]
    return rows


# --- drawing helpers of chapter 06 (mu and DK-iteration) -------------------

def plot_mu_against_sigma(mu_results, CL, ax=None):
    """mu bounds beside the largest singular value of the same closed loop.

    The mu bounds are drawn by :func:`fourdof_edu.plotting.plot_mu`; the
    largest singular value of ``CL`` (the unstructured view, an upper
    bound on every mu of ``CL``) is added dashed, on the grid of the first
    result. Chapter 06, section 4.

    Parameters
    ----------
    mu_results : MuResult, list or dict {label: MuResult}
        mu computed over a frequency grid, as for ``plot_mu``.
    CL : control.StateSpace
        The closed loop whose mu the results are.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, control
    >>> from fourdof_edu.mu import mussv
    >>> M = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [2.0]], np.zeros((2, 2)))
    >>> res = mussv(M, [[1, 1], [1, 1]], np.logspace(-2, 2, 20))
    >>> fig = plot_mu_against_sigma({"diagonal": res}, M)
    >>> fig.axes[0].lines[-1].get_label()
    'largest singular value (unstructured)'
    """
    fig = plot_mu(mu_results, ax=ax)
    ax = fig.axes[0] if ax is None else ax
    first = (list(mu_results.values())[0] if isinstance(mu_results, dict)
             else mu_results[0] if isinstance(mu_results, (list, tuple)) else mu_results)
    omega = np.asarray(first.omega, float)
    ax.semilogx(omega, sigma(CL, omega)[:, 0], "k--", lw=1.2,
                label="largest singular value (unstructured)")
    ax.legend(fontsize=8)
    return fig


def plot_dk_iterations(result, axes=None):
    """A DK-iteration at a glance: mu per iteration and the first D-scale fits.

    Left: the mu upper bound of every iteration (``result.history``) with
    the line mu = 1. Right: the optimal D-scale magnitudes of the first
    iteration (dots) and their fitted transfer functions (lines), one
    colour per scale. Chapter 06, section 5.

    Parameters
    ----------
    result : fourdof_edu.dk.DKResult
        Its ``mu.omega`` is the grid of every ``history[k].mu_upper``.
    axes : pair of matplotlib Axes, optional
        Where to draw; a new 1x2 figure is made if omitted.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import types, numpy as np
    >>> w = np.logspace(-1, 1, 5)
    >>> fit = types.SimpleNamespace(omega=w, magnitude=w, fitted_magnitude=w, order=1)
    >>> it = types.SimpleNamespace(iteration=1, mu_upper=0 * w + 0.9, dscale_fits=(fit,))
    >>> res = types.SimpleNamespace(mu=types.SimpleNamespace(omega=w), history=(it,))
    >>> fig = plot_dk_iterations(res)
    >>> [len(ax.lines) for ax in fig.axes]     # mu and mu = 1; data and fit
    [2, 2]
    """
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    else:
        fig = axes[0].figure
    omega = np.asarray(result.mu.omega, float)
    for h in result.history:
        axes[0].semilogx(omega, h.mu_upper, label=f"iteration {h.iteration}")
    axes[0].axhline(1, color="k", lw=0.8, label=r"$\mu = 1$")
    axes[0].set_xlabel(r"$\omega$ [rad/s]")
    axes[0].set_ylabel(r"$\mu$ upper bound")
    axes[0].legend()
    for i, f in enumerate(result.history[0].dscale_fits):
        axes[1].loglog(f.omega, f.magnitude, "o", ms=3, color=f"C{i}",
                       label=f"$d_{i + 1}$ data (iteration 1)")
        axes[1].loglog(f.omega, f.fitted_magnitude, "-", color=f"C{i}",
                       label=f"$d_{i + 1}$ fit, order {f.order}")
    axes[1].set_xlabel(r"$\omega$ [rad/s]")
    axes[1].set_ylabel("D-scale")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_real_mu(complex_mu, real_mu, margin, M, ax=None):
    """Complex mu, real mu on a grid, and real mu where it really lives.

    A scalar real parameter's mu is nonzero only where ``M(j w)`` is real:
    at ``w = 0`` and at the crossings that
    :func:`fourdof_edu.robustness.real_stability_margin` finds. The grid
    curves come from ``mussv``; the crossings are drawn as red squares at
    ``|Re M(j w)|`` and the value at ``w = 0`` as a triangle at the left
    edge of the grid (a log axis has no 0). Chapter 06, section 6.

    Parameters
    ----------
    complex_mu, real_mu : MuResult
        mu of ``M`` with a complex and with a real scalar block, on one grid.
    margin : RealStabilityMargin
        Its ``frequencies`` (0 included) are the candidate frequencies.
    M : control.StateSpace
        The scalar loop, as a SISO system.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import types, numpy as np, control
    >>> M = control.ss(control.tf([-2], [1, 3, 3, 3]))
    >>> w = np.logspace(-1, 1, 5)
    >>> mu = types.SimpleNamespace(omega=w, upper=np.abs(M(1j * w)).ravel())
    >>> rs = types.SimpleNamespace(frequencies=np.array([0.0, np.sqrt(3)]))
    >>> fig = plot_real_mu(mu, mu, rs, M)
    >>> len(fig.axes[0].lines)
    4
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.2))
    else:
        fig = ax.figure
    w = np.asarray(complex_mu.omega, float)
    cross = np.asarray(margin.frequencies, float)
    cross = cross[cross > 0]
    at = lambda x: complex(np.squeeze(M(x)))
    ax.semilogx(w, complex_mu.upper, label="complex: $|M(j\\omega)|$")
    ax.semilogx(w, real_mu.upper, "o-", ms=3, label="real, upper bound on the grid")
    ax.semilogx(cross, [abs(at(1j * c).real) for c in cross], "rs",
                label="real, at the crossings")
    ax.semilogx([w[0]], [abs(at(0).real)], "r<", ms=9,
                label=r"real at $\omega = 0$ (drawn at the left edge)")
    ax.set_xlabel(r"$\omega$ [rad/s]")
    ax.set_ylabel(r"$\mu$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# --- bookkeeping and drawing of chapter 07 (the article example) -----------

def signal_groups(var):
    """Column (or row) indices of each signal group of a ``sysic`` variable list.

    Chapter 07 picks the closed loop's columns by name instead of by number.

    Parameters
    ----------
    var : str
        A ``sysic`` ``inputvar`` such as ``"[pertin{2}; f{2}; n{2}]"``; a
        name without ``{k}`` counts once.

    Returns
    -------
    dict
        ``{name: [indices]}`` in the order of ``var``.

    Examples
    --------
    >>> signal_groups("[pertin{2}; f{2}; n{2}; r{2}; a{2}; u{2}]")["n"]
    [4, 5]
    >>> signal_groups("[w; u{2}]")
    {'w': [0], 'u': [1, 2]}
    """
    if not (isinstance(var, str) and var.strip().startswith("[") and var.strip().endswith("]")):
        raise ValueError(f"Parameter var should be a sysic variable list like '[w{{2}}; u]', "
                         f"got {var!r}.")
    groups, start = {}, 0
    for item in var.strip()[1:-1].split(";"):
        name, _, count = item.strip().partition("{")
        n = int(count.rstrip("}")) if count else 1
        groups[name.strip()] = list(range(start, start + n))
        start += n
    return groups


def variant_row(design, result, evaluation, isolated, fault_start=100.0):
    """The numbers by which chapter 07 judges one weight variant of a design.

    Parameters
    ----------
    design : Design
        The design (its name is not used; kept so that a row says what it is of).
    result : DesignResult
        Its synthesis (``mu_peak``).
    evaluation : Evaluation
        Its simulation: ``sim`` (``t``, ``a``, ``y``), ``metrics`` and ``ideal``.
    isolated : bool
        Whether alarm 1 isolates the fault (chapter 07 passes
        ``check_alarm_isolation(sim, alarm=0, window=(100, 300)).passed``).
    fault_start : float, optional
        When the fault starts (s); output 2 is judged over the 20 s before it.

    Returns
    -------
    dict
        ``design``, ``res``, ``mu``; ``ratio`` (alarm 2's peak / alarm 1's
        peak during the fault); ``isolated``; ``ref_alarms`` (alarm episodes
        on the reference, all alarms); ``alarm_error`` (alarm 1's relative
        L2 error against its ideal alarm during the fault); ``y2_gap``
        (output 2's largest distance to its reference, -1, before the fault).

    Examples
    --------
    >>> import types, numpy as np
    >>> t = np.linspace(0, 200, 201)
    >>> a = np.column_stack([np.where(t >= 100, 1.0, 0.0), np.where(t >= 100, 0.05, 0.0)])
    >>> sim = types.SimpleNamespace(t=t, a=a, y=np.column_stack([0 * t, 0 * t - 0.9]))
    >>> ev = types.SimpleNamespace(sim=sim, ideal=a, metrics=types.SimpleNamespace(
    ...     channels=[types.SimpleNamespace(reference_alarms=[])] * 2))
    >>> row = variant_row(None, types.SimpleNamespace(mu_peak=1.1), ev, isolated=True)
    >>> [round(float(row[k]), 3) for k in ("ratio", "ref_alarms", "alarm_error", "y2_gap")]
    [0.05, 0.0, 0.0, 0.1]
    """
    t, a = evaluation.sim.t, evaluation.sim.a
    fault = t >= fault_start
    peak = np.abs(a[fault]).max(axis=0)
    ideal = evaluation.ideal[fault, 0]
    before = (t >= fault_start - 20) & (t < fault_start)
    return dict(design=design, res=result, mu=result.mu_peak, ratio=peak[1] / peak[0],
                isolated=bool(isolated),
                ref_alarms=sum(len(c.reference_alarms) for c in evaluation.metrics.channels),
                alarm_error=np.linalg.norm(a[fault, 0] - ideal) / np.linalg.norm(ideal),
                y2_gap=np.abs(evaluation.sim.y[before, 1] + 1).max())


def variant_table(rows):
    """A Markdown table of :func:`variant_row` results, one line per variant.

    Parameters
    ----------
    rows : dict {label: row}

    Returns
    -------
    str

    Examples
    --------
    >>> row = dict(mu=1.1, ratio=0.05, isolated=True, ref_alarms=0, alarm_error=0.04, y2_gap=0.1)
    >>> print(variant_table({"file": row}).splitlines()[-1])
    | file | 1.100 | 0.050 | yes | 0 | 0.04 | 0.10 |
    """
    lines = [f"| {k} | {v['mu']:.3f} | {v['ratio']:.3f} | {'yes' if v['isolated'] else 'no'} | "
             f"{v['ref_alarms']} | {v['alarm_error']:.2f} | {v['y2_gap']:.2f} |"
             for k, v in rows.items()]
    return ("| weights | mu | alarm 2 / alarm 1 in the fault | isolated | alarms on the reference "
            "| alarm 1's relative error | output 2's distance to its reference before the fault |\n"
            "|---|---|---|---|---|---|---|\n" + "\n".join(lines))


def fault_to_alarm_gains(G, K, omega):
    """``|T_af_i(j w)|``: the gain from each actuator fault to each alarm.

    Parameters
    ----------
    G : control.StateSpace
    K : FourDOF
    omega : array_like
        Frequencies (rad/s).

    Returns
    -------
    numpy.ndarray
        Shape (alarms, actuators, len(omega)): entry ``[k, j]`` is alarm k's
        gain from a fault on actuator j (thesis Table 1).

    Examples
    --------
    >>> from fourdof_edu.plants import tyler_morari
    >>> G = tyler_morari()
    >>> fault_to_alarm_gains(G, article_controller(G), [0.1, 1.0]).shape
    (2, 2, 2)
    """
    omega = np.asarray(omega, float)
    return np.abs(closed_loop_maps(G, K)["T_af_i"](1j * omega))


def plot_fault_to_alarm(gains, omega, styles=("--", "-", ":", "-."), ax=None):
    """Actuator 1 to alarm 1 (black) and to alarm 2 (red), one line style per controller.

    Parameters
    ----------
    gains : dict {label: array}
        :func:`fault_to_alarm_gains` of each controller.
    omega : array_like
        Their frequencies (rad/s).
    styles : sequence of str, optional
        Line styles, one per controller in the order of ``gains``.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> w = np.logspace(-1, 1, 4)
    >>> fig = plot_fault_to_alarm({"a": np.ones((2, 2, 4))}, w)
    >>> [line.get_label() for line in fig.axes[0].lines]
    ['a: actuator 1 -> alarm 1', 'a: actuator 1 -> alarm 2']
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4))
    else:
        fig = ax.figure
    for (label, H), ls in zip(gains.items(), styles):
        ax.loglog(omega, H[0, 0], "k" + ls, label=f"{label}: actuator 1 -> alarm 1")
        ax.loglog(omega, H[1, 0], "C3" + ls, label=f"{label}: actuator 1 -> alarm 2")
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("gain")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return fig


# --- decision logic bookkeeping of chapter 08b ------------------------------

def true_runs(mask):
    """The runs of True in a boolean array, as (first, last) index pairs.

    Chapter 08b lists when a decision stood, e.g. "decided 'sensor 1'
    from 2.30 s to 3.26 s".

    Parameters
    ----------
    mask : array_like of bool, 1-D

    Returns
    -------
    list of (int, int)
        Inclusive index ranges, in order.

    Examples
    --------
    >>> [(int(i), int(j)) for i, j in true_runs([0, 1, 1, 0, 1])]
    [(1, 2), (4, 4)]
    >>> true_runs([False, False])
    []
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 1:
        raise ValueError(f"Parameter mask should be a 1-D boolean array, got shape {mask.shape}.")
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[0::2], edges[1::2] - 1))


def hold_decisions(t, decided, T):
    """A decision is reported once it has stood for T seconds, until it changes.

    The *hold time* of chapter 08b, written out sample by sample so that a
    student can follow it (``decision_logic(..., hold=T)`` is the library's).

    Parameters
    ----------
    t : array_like
        Sample times (s), increasing.
    decided : array_like of int
        The decided fault at each sample, -1 for none.
    T : float
        Hold time (s).

    Returns
    -------
    numpy.ndarray
        Like ``decided``, with -1 during the first ``T`` seconds of every
        stretch of one decision.

    Examples
    --------
    >>> t = np.arange(6.0)
    >>> hold_decisions(t, np.array([-1, 0, 0, 0, 1, 1]), 1.5).tolist()
    [-1, -1, -1, 0, -1, -1]
    """
    t, decided = np.asarray(t, float), np.asarray(decided)
    out = np.full_like(decided, -1)
    change = np.flatnonzero(np.diff(decided)) + 1
    for i, j in zip(np.r_[0, change], np.r_[change - 1, len(decided) - 1]):
        if decided[i] >= 0:
            idx = np.arange(i, j + 1)
            out[idx[t[idx] >= t[i] + T]] = decided[i]
    return out


def alarm_run_like(sim, alarms):
    """A simulation record with ``sim``'s time, reference and faults but other alarms.

    ``alarm_metrics`` scores a run; chapter 08b scores logical alarms (1
    where a fault is decided) against the same faults as the raw alarms.

    Parameters
    ----------
    sim : SimulationResult
        Supplies ``t``, ``r``, ``f`` and ``fault_locations``.
    alarms : array_like
        The alarms, shape (len(sim.t), number of alarms).

    Returns
    -------
    types.SimpleNamespace

    Examples
    --------
    >>> sim = types.SimpleNamespace(t=np.arange(3.0), r=None, f=None, fault_locations=None)
    >>> alarm_run_like(sim, np.zeros((3, 2))).a.shape
    (3, 2)
    """
    alarms = np.asarray(alarms, float)
    if alarms.shape[0] != len(sim.t):
        raise ValueError(f"Parameter alarms should have one row per sample ({len(sim.t)}), "
                         f"got shape {alarms.shape}.")
    return types.SimpleNamespace(t=sim.t, r=sim.r, f=sim.f, a=alarms,
                                 fault_locations=sim.fault_locations)
