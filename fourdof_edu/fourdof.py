"""The four-degree-of-freedom (4DOF) controller of thesis chapter 3.

A 4DOF controller ``K`` maps the reference and the measurements to an alarm
(diagnostic) signal and the control signal (thesis 3.1)::

    [a]   [K11  K12] [r]        K11: r -> a    K12: y -> a
    [u] = [K21  K22] [y]        K21: r -> u    K22: y -> u

With ``K11 = K12 = 0`` it is an ordinary two-degree-of-freedom controller.

Signal conventions (thesis Figures 6 and 8, fixed so that Tables 1 and 2 of
the thesis hold exactly; every function of this module uses them):

* the controller applies **positive feedback**, ``u_c = K21 r + K22 y_m``, so
  that the output sensitivity is ``S_o = (I - G K22)^{-1}`` as the thesis
  writes it (a conventional negative-feedback controller ``K_neg`` is
  ``K22 = -K_neg``);
* the plant input is ``u = u_c + n_i + f_i`` (input noise ``n_i`` and actuator
  fault ``f_i`` are added to the controller's command);
* the plant output is ``y = G u + w`` (``w`` an output disturbance);
* the controller measures ``y_m = y + n_o + f_o`` (measurement noise ``n_o``
  and sensor fault ``f_o``);
* the alarm is ``a = K11 r + K12 y_m``.

The C-parametrisation (thesis 3.3.1, Figure 8) writes the same controller as
``[a; u_c] = C [r; x]`` driven by the residual ``x = y_m - G u_c`` of an
implicit internal model of the (stable) plant. Every stable ``C`` gives a
stabilising ``K`` and every stabilising ``K`` a stable ``C``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import control

from ._validate import (as_statespace, check_count, format_poles, freqresp,
                        lower_lft, unstable_poles)

__all__ = ["FourDOF", "standard_problem", "c_from_k", "k_from_c",
           "closed_loop_maps", "is_stabilising"]

#: ``is_2dof``: the alarm rows count as zero when their frequency response is
#: below this fraction of the largest response of the whole controller.
_ZERO_RTOL = 1e-9


# ----------------------------------------------------------------------------
# small state-space helpers (explicit algebra, no slycot)
# ----------------------------------------------------------------------------

def _ss(A, B, C, D) -> control.StateSpace:
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    A = np.atleast_2d(np.asarray(A, dtype=float)) if np.size(A) else np.zeros((0, 0))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, m)
    C = np.asarray(C, dtype=float).reshape(p, n)
    return control.StateSpace(A, B, C, D)


def _select(sys: control.StateSpace, rows, cols) -> control.StateSpace:
    """Subsystem from output indices ``rows`` to input indices ``cols``."""
    rows, cols = np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)
    return _ss(sys.A, sys.B[:, cols], sys.C[rows, :], sys.D[np.ix_(rows, cols)])


def _as_size(value, name: str) -> int:
    return check_count(value, name, "a number of signals")


# ----------------------------------------------------------------------------
# the controller
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class FourDOF:
    """A 4DOF controller: a StateSpace ``K`` from ``[r; y]`` to ``[a; u]``.

    Parameters
    ----------
    K : control.StateSpace or control.TransferFunction or array_like
        The controller with ``n_r + n_y`` inputs (reference first, then
        measurements) and ``n_a + n_u`` outputs (alarms first, then
        controls). Positive feedback: ``u = K21 r + K22 y``.
    n_r, n_y, n_a, n_u : int
        Numbers of references, measurements, alarms and controls (each >= 1).

    Attributes
    ----------
    K11, K12, K21, K22 : control.StateSpace
        The blocks r -> a, y -> a, r -> u, y -> u (each keeps all states of
        ``K``, so the realisation is not minimal).
    is_2dof : bool
        True when the alarm rows ``[K11 K12]`` are zero (thesis 3.1).

    Examples
    --------
    >>> import numpy as np, control
    >>> K = control.ss(-1, [[1, 2]], [[0], [3]], [[0, 0], [0, 0]])
    >>> k = FourDOF(K, n_r=1, n_y=1, n_a=1, n_u=1)
    >>> k.K22.ninputs, k.K22.noutputs, k.is_2dof
    (1, 1, True)
    """

    K: control.StateSpace
    n_r: int
    n_y: int
    n_a: int
    n_u: int

    def __post_init__(self):
        sizes = {n: _as_size(getattr(self, n), n)
                 for n in ("n_r", "n_y", "n_a", "n_u")}
        K = as_statespace(self.K, "K")
        nin, nout = sizes["n_r"] + sizes["n_y"], sizes["n_a"] + sizes["n_u"]
        if K.ninputs != nin or K.noutputs != nout:
            raise ValueError(
                f"Parameter K has {K.ninputs} inputs and {K.noutputs} outputs "
                f"but should have n_r + n_y = {nin} inputs ([r; y]) and "
                f"n_a + n_u = {nout} outputs ([a; u]); check the sizes or "
                "the order of the channels.")
        object.__setattr__(self, "K", K)
        for n, v in sizes.items():
            object.__setattr__(self, n, v)

    def _block(self, out: str, inp: str) -> control.StateSpace:
        rows = (range(self.n_a) if out == "a"
                else range(self.n_a, self.n_a + self.n_u))
        cols = (range(self.n_r) if inp == "r"
                else range(self.n_r, self.n_r + self.n_y))
        return _select(self.K, list(rows), list(cols))

    @property
    def K11(self) -> control.StateSpace:
        """Reference to alarm, r -> a."""
        return self._block("a", "r")

    @property
    def K12(self) -> control.StateSpace:
        """Measurement to alarm, y -> a."""
        return self._block("a", "y")

    @property
    def K21(self) -> control.StateSpace:
        """Reference to control (feedforward), r -> u."""
        return self._block("u", "r")

    @property
    def K22(self) -> control.StateSpace:
        """Measurement to control (positive feedback), y -> u."""
        return self._block("u", "y")

    @property
    def is_2dof(self) -> bool:
        """True when ``K11 = K12 = 0``: the alarm output is identically zero.

        Judged by the frequency response, so alarm rows that read only
        uncontrollable states count as zero: the response of ``[K11 K12]``
        at infinite frequency (the D matrix) and on a logarithmic grid two
        decades beyond the controller's poles must stay below ``1e-9`` times
        the largest response of the whole ``K``.
        """
        K = self.K
        if K.nstates == 0:
            resp = K.D[None, :, :]
        else:
            # a grid two decades beyond the slowest and fastest pole
            mags = np.abs(np.linalg.eigvals(K.A))
            mags = mags[mags > 0]
            lo = mags.min() / 100 if mags.size else 1e-3
            hi = mags.max() * 100 if mags.size else 1e3
            omega = np.logspace(np.log10(lo), np.log10(hi), 300)
            resp = np.concatenate([K.D[None, :, :], freqresp(K, omega)])
        scale = np.abs(resp).max(initial=0.0)
        alarm = np.abs(resp[:, :self.n_a, :]).max(initial=0.0)
        return bool(alarm <= _ZERO_RTOL * scale)


def _as_fourdof(K, G: control.StateSpace, name: str) -> FourDOF:
    """Accept a FourDOF, or a StateSpace whose sizes follow from G."""
    if isinstance(K, FourDOF):
        k = K
    else:
        Kss = as_statespace(K, name)
        n_r, n_a = Kss.ninputs - G.noutputs, Kss.noutputs - G.ninputs
        if n_r < 1 or n_a < 1:
            raise ValueError(
                f"Parameter {name} has {Kss.ninputs} inputs and "
                f"{Kss.noutputs} outputs, but for a plant G with "
                f"{G.ninputs} inputs and {G.noutputs} outputs a 4DOF "
                f"controller needs more than {G.noutputs} inputs ([r; y]) and "
                f"more than {G.ninputs} outputs ([a; u]). Pass a FourDOF to "
                "state the sizes explicitly.")
        k = FourDOF(Kss, n_r, G.noutputs, n_a, G.ninputs)
    if k.n_y != G.noutputs or k.n_u != G.ninputs:
        raise ValueError(
            f"Parameter {name} has n_y = {k.n_y} measurements and n_u = "
            f"{k.n_u} controls, but the plant G has {G.noutputs} outputs and "
            f"{G.ninputs} inputs; they must match.")
    return k


def _require_stable(G: control.StateSpace, func: str):
    bad = unstable_poles(G)
    if bad.size:
        raise ValueError(
            f"Parameter G has unstable poles at {format_poles(bad)}: {func} "
            "needs a stable plant (the C-parametrisation of thesis 3.3.1 holds "
            "for stable plants only). Stabilise the plant first or use a "
            "coprime-factor (Youla) parametrisation.")


def _loop_through_g(k: FourDOF, G: control.StateSpace, sign: float,
                    what: str) -> FourDOF:
    """Feed the u output of k back through sign*G into its y input."""
    n_r, n_y, n_a, n_u = k.n_r, k.n_y, k.n_a, k.n_u
    K = k.K
    # augmented system: inputs [r; x; v] with y_in = x + v,
    # outputs [a; u; u] (the last u is the measurement seen by G)
    Bin = np.hstack([K.B, K.B[:, n_r:]])
    Din = np.hstack([K.D, K.D[:, n_r:]])
    Cout = np.vstack([K.C, K.C[n_a:, :]])
    Dout = np.vstack([Din, Din[n_a:, :]])
    P = _ss(K.A, Bin, Cout, Dout)
    Gs = _ss(G.A, G.B, sign * G.C, sign * G.D)
    return FourDOF(lower_lft(P, Gs, n_u, n_y, where=f"the loop of {what}"),
                   n_r, n_y, n_a, n_u)


def c_from_k(K, G) -> FourDOF:
    """C-parameter of a 4DOF controller for a stable plant (thesis 3.3.1).

    ``C`` maps ``[r; x]`` to ``[a; u]`` where ``x = y - G u`` is the residual
    of the implicit internal model (Figure 8). With the positive-feedback
    convention ``u = K21 r + K22 y`` and ``S_o = (I - G K22)^{-1}``::

        C11 = K11 + K12 (I - G K22)^{-1} G K21    C12 = K12 (I - G K22)^{-1}
        C21 = (I - K22 G)^{-1} K21               C22 = (I - K22 G)^{-1} K22

    It is realised as ``K`` with ``G`` in positive feedback from ``u`` to
    ``y``: its states are those of ``K`` and ``G``, and its A matrix is the
    closed-loop A matrix, so ``C`` is stable exactly when ``K`` stabilises
    ``G``.

    Parameters
    ----------
    K : FourDOF or control.StateSpace
        The controller; a StateSpace is split using the sizes of ``G``.
    G : control.StateSpace or control.TransferFunction or array_like
        The stable plant from ``u`` to ``y``.

    Returns
    -------
    FourDOF
        ``C`` with the same channel sizes as ``K``.

    Raises
    ------
    ValueError
        If ``G`` is unstable (the poles are named), the sizes do not match,
        or the loop is not well posed.

    Examples
    --------
    >>> import control
    >>> G = control.ss(-1, 1, 1, 0)
    >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -2]]), 1, 1, 1, 1)
    >>> C = c_from_k(K, G)
    >>> bool((C.K.poles().real < 0).all())   # K = -2 stabilises G
    True
    """
    G = as_statespace(G, "G")
    k = _as_fourdof(K, G, "K")
    _require_stable(G, "c_from_k")
    return _loop_through_g(k, G, +1.0, "c_from_k")


def k_from_c(C, G) -> FourDOF:
    """4DOF controller from its C-parameter for a stable plant (thesis 3.3.1).

    ``K`` is ``C`` with the internal model in its input, ``x = y - G u``::

        K11 = C11 - C12 G (I + C22 G)^{-1} C21    K12 = C12 (I + G C22)^{-1}
        K21 = (I + C22 G)^{-1} C21               K22 = (I + C22 G)^{-1} C22

    ``K`` is in the positive-feedback convention ``u = K21 r + K22 y``. Every
    stable ``C`` gives a ``K`` that stabilises ``G``; the realisation holds
    the states of ``C`` and of the internal model ``G``.

    Parameters
    ----------
    C : FourDOF or control.StateSpace
        The C-parameter from ``[r; x]`` to ``[a; u]``.
    G : control.StateSpace or control.TransferFunction or array_like
        The stable plant from ``u`` to ``y``.

    Returns
    -------
    FourDOF
        ``K`` with the same channel sizes as ``C``.

    Raises
    ------
    ValueError
        If ``G`` is unstable (the poles are named), the sizes do not match,
        or the loop is not well posed.

    Examples
    --------
    >>> import control
    >>> G = control.ss(-1, 1, 1, 0)
    >>> C = FourDOF(control.ss([], [], [], [[0, 1], [1, -2]]), 1, 1, 1, 1)
    >>> K = k_from_c(C, G)
    >>> is_stabilising(G, K)
    True
    """
    G = as_statespace(G, "G")
    c = _as_fourdof(C, G, "C")
    _require_stable(G, "k_from_c")
    return _loop_through_g(c, G, -1.0, "k_from_c")


# ----------------------------------------------------------------------------
# closed loop
# ----------------------------------------------------------------------------

#: exogenous inputs of the closed loop, in order, with the size they take
_EXO = ("r", "n_i", "n_o", "w", "f_i", "f_o")


def _closed_loop(G: control.StateSpace, k: FourDOF) -> control.StateSpace:
    """The loop of Figure 6 with inputs [r; n_i; n_o; w; f_i; f_o] and
    outputs [y; a; u] (u is the plant input, y the plant output)."""
    n_r, n_y, n_a, n_u = k.n_r, k.n_y, k.n_a, k.n_u
    n = G.nstates
    widths = dict(r=n_r, n_i=n_u, n_o=n_y, w=n_y, f_i=n_u, f_o=n_y)
    nexo = sum(widths.values())
    # open loop P: inputs [exo; a; u_c], outputs [y; a; u; r; y_m]
    nin, nout = nexo + n_a + n_u, n_y + n_a + n_u + n_r + n_y
    E = {}                              # input name -> selector (width x nin)
    col = 0
    for name in _EXO + ("a", "u_c"):
        wdt = widths.get(name, n_a if name == "a" else n_u)
        sel = np.zeros((wdt, nin))
        sel[:, col:col + wdt] = np.eye(wdt)
        E[name], col = sel, col + wdt
    Uu = E["u_c"] + E["n_i"] + E["f_i"]         # plant input u
    Dy = G.D @ Uu + E["w"]                       # y = C x + D u + w
    Dym = Dy + E["n_o"] + E["f_o"]               # y_m = y + n_o + f_o
    B = G.B @ Uu
    C = np.vstack([G.C, np.zeros((n_a + n_u + n_r, n)), G.C])
    D = np.vstack([Dy, E["a"], Uu, E["r"], Dym])
    P = _ss(G.A, B.reshape(n, nin), C.reshape(nout, n), D)
    return lower_lft(P, k.K, n_r + n_y, n_a + n_u,
                     where="the loop of closed_loop_maps")


def is_stabilising(G, K) -> bool:
    """True when the 4DOF controller ``K`` internally stabilises ``G``.

    The loop of thesis Figure 6 is internally stable when the A matrix of the
    closed loop (states of ``G`` and ``K``) has all eigenvalues in the open
    left half plane. Since ``a`` does not feed back, this depends on ``K22``
    only, and on the unstable modes of ``K11, K12, K21`` (thesis 3.2).

    Parameters
    ----------
    G : control.StateSpace or control.TransferFunction or array_like
        The plant from ``u`` to ``y`` (need not be stable).
    K : FourDOF or control.StateSpace
        The controller (positive feedback ``u = K21 r + K22 y``); a
        StateSpace is split using the sizes of ``G``.

    Returns
    -------
    bool
        True when every closed-loop pole ``p`` has
        ``Re(p) < -1e-10 max(1, |p|)``.

    Examples
    --------
    >>> import control
    >>> G = control.ss(-1, 1, 1, 0)
    >>> K = FourDOF(control.ss([], [], [], [[0, 0], [0, 3]]), 1, 1, 1, 1)
    >>> is_stabilising(G, K)       # positive feedback with gain 3 > 1
    False
    """
    G = as_statespace(G, "G")
    k = _as_fourdof(K, G, "K")
    return unstable_poles(_closed_loop(G, k)).size == 0


def closed_loop_maps(G, K) -> dict:
    """Closed-loop transfer matrices of a 4DOF loop by name (thesis Table 1).

    The loop of Figures 6 and 8, built once with every exogenous input:

    * plant input ``u = u_c + n_i + f_i`` with the controller command
      ``u_c = K21 r + K22 y_m`` (positive feedback);
    * plant output ``y = G u + w``;
    * measurement ``y_m = y + n_o + f_o``;
    * alarm ``a = K11 r + K12 y_m``.

    With ``S_o = (I - G K22)^{-1}`` and ``S_i = (I - K22 G)^{-1}`` this gives
    exactly Table 1: ``T_yr = S_o G K21``, ``T_yn_o = S_o G K22 = -H_o``,
    ``T_yn_i = S_o G``, ``T_yw = S_o``, ``T_ar = K11 + K12 S_o G K21``,
    ``T_an_i = T_af_i = K12 G S_i``, ``T_an_o = T_aw = T_af_o = K12 S_o``;
    and for Table 2 ``T_ur = S_i K21``, ``T_un_i = S_i``, ``T_un_o = T_uw =
    S_i K22`` (``u`` is the plant input, which includes ``n_i``; this makes
    the ``un_i`` row of Table 2 exact).

    Parameters
    ----------
    G : control.StateSpace or control.TransferFunction or array_like
        The plant from ``u`` to ``y`` (need not be stable).
    K : FourDOF or control.StateSpace
        The controller; a StateSpace is split using the sizes of ``G``.

    Returns
    -------
    dict of str to control.StateSpace
        Keys ``'T_yr', 'T_yn_o', 'T_yn_i', 'T_yw', 'T_ar', 'T_an_i',
        'T_an_o', 'T_aw', 'T_af_i', 'T_af_o', 'T_ur', 'T_un_i', 'T_un_o',
        'T_uw'``; ``T_xz`` maps signal ``z`` to signal ``x``. Each realisation
        holds all closed-loop states (not minimal). The maps are meaningful
        only when ``is_stabilising(G, K)``; this function does not check it.

    Examples
    --------
    >>> import control, numpy as np
    >>> G = control.ss(-1, 1, 1, 0)
    >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -2]]), 1, 1, 1, 1)
    >>> T = closed_loop_maps(G, K)
    >>> round(float(np.real(T['T_yw'](0))), 12)   # S_o(0) = 1 / (1 + 2)
    0.333333333333
    """
    G = as_statespace(G, "G")
    k = _as_fourdof(K, G, "K")
    cl = _closed_loop(G, k)
    widths = dict(r=k.n_r, n_i=k.n_u, n_o=k.n_y, w=k.n_y, f_i=k.n_u, f_o=k.n_y)
    cols, start = {}, 0
    for name in _EXO:
        cols[name] = list(range(start, start + widths[name]))
        start += widths[name]
    rows = dict(y=list(range(k.n_y)),
                a=list(range(k.n_y, k.n_y + k.n_a)),
                u=list(range(k.n_y + k.n_a, k.n_y + k.n_a + k.n_u)))
    pairs = [("y", "r"), ("y", "n_o"), ("y", "n_i"), ("y", "w"),
             ("a", "r"), ("a", "n_i"), ("a", "n_o"), ("a", "w"),
             ("a", "f_i"), ("a", "f_o"),
             ("u", "r"), ("u", "n_i"), ("u", "n_o"), ("u", "w")]
    return {f"T_{o}{i}": _select(cl, rows[o], cols[i]) for o, i in pairs}


# ----------------------------------------------------------------------------
# the standard problem
# ----------------------------------------------------------------------------

def standard_problem(G11, G12, G21, G22, *, n_r: int, n_a: int
                     ) -> control.StateSpace:
    """The 4DOF problem as a standard problem (thesis 3.4.1, Figure 11).

    From a plant ``z = G11 d + G12 u``, ``y = G21 d + G22 u`` build::

                 d    r    a    u
        z   [  G11    0    0  G12 ]
        a   [    0    0    I    0 ]
        r   [    0    I    0    0 ]
        y   [  G21    0    0  G22 ]

    Inputs ``[d; r; a; u]`` and outputs ``[z; a; r; y]``: the exogenous
    inputs are ``[d; r]``, the regulated outputs ``[z; a]``, the controls
    ``[a; u]`` (the last ``n_a + n_u`` inputs) and the measurements
    ``[r; y]`` (the last ``n_r + n_y`` outputs), as ``hinfsyn`` expects. A
    controller of this problem is a 4DOF controller; the closed loop with
    ``u = K y`` (positive feedback, as ``T_zw`` in thesis 3.4) is
    ``[z; a] = T [d; r]``.

    If the four blocks are slices of one realisation (same A, and matching
    B and C parts, e.g. from ``P[rows, cols]``) its states are shared;
    otherwise the four blocks are realised side by side, so a mode shared by
    several blocks appears more than once (harmless when it is stable, not
    stabilisable when it is unstable: pass slices of one realisation).

    Parameters
    ----------
    G11, G12, G21, G22 : control.StateSpace or control.TransferFunction or array_like
        The blocks d -> z, u -> z, d -> y, u -> y.
    n_r, n_a : int
        Numbers of references and alarms (the sizes of the identity blocks).

    Returns
    -------
    control.StateSpace
        The plant G-tilde with ``nz + n_a + n_r + ny`` outputs and
        ``nd + n_r + n_a + nu`` inputs.

    Examples
    --------
    >>> import control
    >>> P = standard_problem(control.ss(-1, 1, 1, 0), 0.0, 1.0,
    ...                      control.ss(-2, 1, 1, 0), n_r=1, n_a=1)
    >>> P.ninputs, P.noutputs, P.nstates
    (4, 4, 2)
    >>> P.D[1:3, 1:3]
    array([[0., 1.],
           [1., 0.]])
    """
    blocks = {}
    for name, g in (("G11", G11), ("G12", G12), ("G21", G21), ("G22", G22)):
        blocks[name] = as_statespace(g, name)
    n_r, n_a = _as_size(n_r, "n_r"), _as_size(n_a, "n_a")
    g11, g12, g21, g22 = (blocks[n] for n in ("G11", "G12", "G21", "G22"))
    for a, b, what in (("G11", "G12", "outputs"), ("G21", "G22", "outputs"),
                       ("G11", "G21", "inputs"), ("G12", "G22", "inputs")):
        na = getattr(blocks[a], "n" + what)
        nb = getattr(blocks[b], "n" + what)
        if na != nb:
            raise ValueError(
                f"Parameter {b} has {nb} {what} but {a} has {na}; blocks in "
                f"the same {'row' if what == 'outputs' else 'column'} of "
                f"[[G11, G12], [G21, G22]] must have the same number of "
                f"{what}.")
    nz, nd = g11.noutputs, g11.ninputs
    ny, nu = g22.noutputs, g22.ninputs
    shared = (all(g.A.shape == g11.A.shape and np.array_equal(g.A, g11.A)
                  for g in (g12, g21, g22))
              and np.array_equal(g11.B, g21.B) and np.array_equal(g12.B, g22.B)
              and np.array_equal(g11.C, g12.C) and np.array_equal(g21.C, g22.C))
    if shared:
        A = g11.A
        Bd, Bu = g11.B, g12.B
        Cz, Cy = g11.C, g21.C
    else:
        A = scipy.linalg.block_diag(g11.A, g12.A, g21.A, g22.A)
        ns = [g.nstates for g in (g11, g12, g21, g22)]
        off = np.cumsum([0] + ns)
        Bd = np.zeros((off[-1], nd))
        Bu = np.zeros((off[-1], nu))
        Cz = np.zeros((nz, off[-1]))
        Cy = np.zeros((ny, off[-1]))
        Bd[off[0]:off[1]], Cz[:, off[0]:off[1]] = g11.B, g11.C
        Bu[off[1]:off[2]], Cz[:, off[1]:off[2]] = g12.B, g12.C
        Bd[off[2]:off[3]], Cy[:, off[2]:off[3]] = g21.B, g21.C
        Bu[off[3]:off[4]], Cy[:, off[3]:off[4]] = g22.B, g22.C
    n = A.shape[0]
    B = np.hstack([Bd, np.zeros((n, n_r + n_a)), Bu])
    C = np.vstack([Cz, np.zeros((n_a + n_r, n)), Cy])
    D = np.zeros((nz + n_a + n_r + ny, nd + n_r + n_a + nu))
    D[:nz, :nd], D[:nz, nd + n_r + n_a:] = g11.D, g12.D
    D[nz:nz + n_a, nd + n_r:nd + n_r + n_a] = np.eye(n_a)
    D[nz + n_a:nz + n_a + n_r, nd:nd + n_r] = np.eye(n_r)
    D[nz + n_a + n_r:, :nd], D[nz + n_a + n_r:, nd + n_r + n_a:] = g21.D, g22.D
    return _ss(A, B, C, D)
