"""Balanced truncation of controllers, unstable part kept whole.

The H-infinity and DK-iteration controllers of the thesis have high order
(section 4.5: around thirty states, with poles spread over ten decades) and
the thesis could not reduce them (section 6.5). This module does it with
square-root balanced truncation, in four steps:

1. **Split** ``G = Gs + Gu`` (:func:`stable_unstable_split`): an ordered real
   Schur form puts the stable poles first, and a Sylvester equation removes
   the coupling between the two diagonal blocks. ``Gu`` holds the unstable
   poles *and* the poles on (or numerically on) the imaginary axis, such as
   the integrators of a controller. Truncation never touches ``Gu``.
2. **Gramians** of the stable part, as Cholesky factors computed directly
   (Hammarling's method on the Schur form), never as the Gramians
   themselves: from explicit Gramians the error of ``sigma_k`` grows like
   ``eps (sigma_1 / sigma_k)^2``, so every value below about ``1e-8``
   of the largest would be lost.
3. **Hankel singular values** ``sigma_k`` are the singular values of
   ``Lo^T Lc`` (:func:`hankel_singular_values`).
4. **Truncation** (:func:`balred`): the square-root formulas (Tombs and
   Postlethwaite; Laub, Heath, Paige and Ward) build the balanced
   realisation of the ``r`` leading states directly from the factors. The H-infinity error of the stable
   part is at most ``2 (sigma_{r+1} + ... + sigma_n)``.

What floating point can guarantee. The bound is about exact arithmetic.
In double precision three things round, and on a DK controller each of
them can exceed a small bound (measured on the pendulum-input DK
controller, 22 states, Hankel singular values 2.6e7 .. 1.9e-10, bound of
order 20: 4.8e-7, checked in 50-digit mpmath):

* the products ``Tl A Tr``, ``Tl B``, ``C Tr``: done plainly they moved
  the DC gain (5.2e7, a pole at 3.7e-5 rad/s) by 1.2e-3. They are computed
  with compensated dot products (Ogita, Rump and Oishi), as if in twice the
  precision and rounded once: the truncation then meets its bound to
  ``~n eps sigma_1`` (mpmath: 4.7769e-7 against 4.7761e-7);
* the split ``G = Gs + Gu`` (a Schur similarity): exact only to
  ``~eps ||A||`` in ``A``, which moved that DC gain by about 3e2. Nothing
  in double precision does better for such a realisation; the result
  states it as ``split_error`` (measured), beside ``error_bound``;
* a new split of the *reduced* system, when its error is measured:
  :func:`reduction_error` reads a :class:`ReductionResult`'s blocks
  instead (a StateSpace split again measured 2.9).

Two precautions make this work on DK controllers. The state scaling is
balanced first (LAPACK ``dgebal``, a diagonal similarity by powers of 2,
exact in floating point): rounding errors scale with ``||A||``, and in a DK
controller, with poles from ``-1e5`` to ``-4e-5`` and entries of ``C`` up to
``1e7``, the unbalanced realisation makes them 300 times larger (measured on
the pendulum controller of thesis 6.2.1: the response of the reduced
controller was off by ``2e-5`` of its peak without balancing, ``8e-8``
with it). And a pole counts as "unstable or integrating" when its real part
is within a stated tolerance of the axis (see
:func:`stable_unstable_split`): a pole at ``-1e-9`` next to one at ``-1e5``
cannot be told from an integrator in floating point, and its Gramian would
be numerically infinite.

Only numpy and scipy are used; SLICOT (``ab09ad``, ``ab09md``) is the
reference in the tests, never a run-time dependency.

References: M. S. Tombs and I. Postlethwaite, "Truncated balanced
realization of a stable non-minimal state-space system", Int. J. Control
46 (1987); A. J. Laub, M. T. Heath, C. C. Paige and R. C. Ward, "Computation
of system balancing transformations", IEEE TAC 32 (1987); S. J. Hammarling,
"Numerical solution of the stable, non-negative definite Lyapunov
equation", IMA J. Numer. Anal. 2 (1982); K. Glover, "All optimal Hankel-norm
approximations", Int. J. Control 39 (1984) for the error bound.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import control

from fourdof_edu._validate import (ExactResponse, as_float, as_statespace,
                                   balance_states, check_choice, check_count,
                                   check_frequencies, describe, format_poles,
                                   largest_singular_values)
from fourdof_edu.norms import hinfnorm, sigma

__all__ = ["hankel_singular_values", "stable_unstable_split", "balred",
           "balred_info",
           "reduction_error", "ReductionResult", "ReductionWarning"]

_EPS = np.finfo(float).eps
# A pole p counts as unstable-or-integrating when Re p >= -rtol * ||A||_1
# (balanced A). 1e-12 is about 4500 rounding errors of the fastest pole:
# below it the computed sign of Re p is not trustworthy for an eigenvalue of
# even mildly ill-conditioned A, and the Lyapunov equation of that mode has
# condition number above 1e12.
DEFAULT_RTOL = 1e-12
# The block-diagonalising similarity [[I, X], [0, I]] amplifies rounding by
# about |X|; beyond this the split is refused and the closest stable pole is
# kept with the unstable part instead. A double integrator torn by rounding
# into +-delta (delta ~ sqrt(eps) ||A||) gives |X| ~ 1 / (2 sqrt(eps)) ~ 3e7.
_MAX_SPLIT_COUPLING = 1e6
_METHODS = ("sqrt",)
# Dekker's splitting constant 2^27 + 1 (TwoProduct without an FMA)
_DEKKER = 134217729.0
# reduction_error: two unstable parts are "the same" when their responses on
# a circle around all their poles agree to this relative accuracy.
_SAME_PART_RTOL = 1e-6


class ReductionWarning(UserWarning):
    """The reduction could not give exactly what was asked (order, split)."""


@dataclass(frozen=True)
class ReductionResult:
    """A reduced system and the numbers that describe the truncation.

    Attributes
    ----------
    system : control.StateSpace
        The reduced system. Its first ``n_unstable`` states are the
        unstable-or-integrating part of the original, unchanged (in real
        Schur form); the others are the balanced truncation of the stable
        part.
    hsv : ndarray
        All Hankel singular values of the stable part of the original
        system, descending.
    order : int
        Number of states of ``system`` (``n_unstable`` plus the kept stable
        states).
    n_unstable : int
        Number of unstable-or-integrating states, kept whole.
    error_bound : float
        ``2 * sum(discarded)``: in exact arithmetic an upper bound on
        ``||Gs - Gs_reduced||_inf``, the truncation error of the stable part
        as split (the unstable parts are identical and cancel). The
        truncation itself is computed to a few rounding errors of the
        balanced realisation (compensated products); measure it with
        ``reduction_error(sys, result)``.
    discarded : ndarray
        The Hankel singular values of the truncated states.
    split_error : float
        How far the computed split ``Gs + Gu`` is from ``G`` itself:
        ``max sigma_max(G - Gs - Gu)`` over a frequency grid spanning the
        poles (and 0 when ``G`` is finite there), each term evaluated
        directly. The split is a similarity computed in floating point,
        exact only to ``~eps ||A||`` in ``A``; a slow pole next to fast ones
        turns that into an absolute error of the response. So
        ``||G - G_reduced|| <= error_bound + split_error`` up to the grid,
        and ``split_error`` is the floor of any reduction of this
        realisation in double precision (a stable ``G`` is "split" too:
        its Schur form is such a similarity).
    """

    system: control.StateSpace
    hsv: np.ndarray
    order: int
    n_unstable: int
    error_bound: float
    discarded: np.ndarray
    split_error: float = 0.0

    @property
    def original_order(self) -> int:
        """Number of states of the original system."""
        return self.n_unstable + int(self.hsv.size)

    def __repr__(self) -> str:
        # a few lines, not the matrices: print(result) in a notebook or a log
        kept = self.order - self.n_unstable
        lines = [
            f"ReductionResult: {self.original_order} -> {self.order} states "
            f"({self.n_unstable} unstable or integrating kept whole, "
            f"{kept} balanced)",
            f"  error bound ||G - G_r||_inf <= {self.error_bound:.4g} "
            f"(2 x the sum of {self.discarded.size} discarded Hankel "
            "singular values)",
            f"  split G = Gs + Gu exact to {self.split_error:.3g} (rounding), "
            "so ||G - G_r||_inf <= bound + that",
        ]
        if self.hsv.size:
            lines.append(f"  Hankel singular values kept {_few(self.hsv[:kept])}, "
                         f"discarded {_few(self.discarded)}")
        lines.append("  .system: the reduced StateSpace")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        kept = self.order - self.n_unstable
        rows = [("original states", self.original_order),
                ("reduced states", self.order),
                ("unstable or integrating, kept whole", self.n_unstable),
                ("balanced states kept", kept),
                ("error bound ||G - G_r||_inf", f"{self.error_bound:.4g}"),
                ("split G = Gs + Gu exact to", f"{self.split_error:.3g}"),
                ("largest discarded Hankel singular value",
                 f"{self.discarded[0]:.4g}" if self.discarded.size else "-"),
                ("smallest kept Hankel singular value",
                 f"{self.hsv[kept - 1]:.4g}" if kept else "-")]
        body = "".join(f"<tr><td>{k}</td><td>{v}</td></tr>" for k, v in rows)
        return ("<table><caption>ReductionResult (balanced truncation)"
                f"</caption>{body}</table>")


def _few(values: np.ndarray, edge: int = 3) -> str:
    """``'0.297, 0.0468'``, or the first and last few of a long array."""
    parts = [f"{v:.3g}" for v in values]
    if len(parts) > 2 * edge + 1:
        parts = parts[:edge] + ["..."] + parts[-edge:]
    return "[" + ", ".join(parts) + f"] ({len(values)})"


# --------------------------------------------------------------------------
# step 1: the stable/unstable split
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class _Split:
    """G = Gs + Gu in block-diagonal coordinates (stable block first)."""

    As: np.ndarray      # real quasi-upper-triangular (Schur form)
    Bs: np.ndarray
    Cs: np.ndarray
    Au: np.ndarray      # real quasi-upper-triangular
    Bu: np.ndarray
    Cu: np.ndarray
    D: np.ndarray


def _check_rtol(rtol):
    x = as_float(rtol, "rtol")
    if not np.isfinite(x) or x < 0 or x >= 1:
        raise ValueError(
            f"Parameter rtol should be in [0, 1) (a tolerance relative to "
            f"||A||), but got {x!r}; the default is {DEFAULT_RTOL}.")
    return x


def _pair_partner(wi, j):
    """Index of the complex conjugate of pole j in dgees order (or j)."""
    if wi[j] > 0:
        return j + 1
    if wi[j] < 0:
        return j - 1
    return j


def _split(ss, rtol):
    A, B, C, D = balance_states(ss)
    n = A.shape[0]
    if n == 0:
        z = np.zeros((0, 0))
        return _Split(z, B, C, z, B, C, D)
    T0, _, wr, wi, Z0, _, info = scipy.linalg.lapack.dgees(
        lambda re, im: 0, A, compute_v=1, sort_t=0)
    if info != 0:
        raise np.linalg.LinAlgError(
            f"The real Schur form of A could not be computed (LAPACK dgees "
            f"info={info}); check that A is finite and not badly scaled.")
    poles = wr + 1j * wi
    axis_tol = rtol * float(np.abs(A).sum(axis=0).max())     # rtol ||A||_1
    keep = poles.real >= -axis_tol
    while True:
        ns = int(np.count_nonzero(~keep))
        T, Z, X = T0, Z0, np.zeros((ns, n - ns))
        if ns in (0, n):
            break
        # stable poles to the top-left; dtrsen moves 2x2 blocks as a whole
        T, Z, _, _, m, _, _, info = scipy.linalg.lapack.dtrsen(
            (~keep).astype(np.int32), T0, Z0, job="N")
        if info != 0 or m != ns:
            raise np.linalg.LinAlgError(
                "The stable and unstable poles could not be separated in the "
                f"Schur form (LAPACK dtrsen info={info}): some poles are too "
                "close to each other. Try a larger rtol.")
        # T = [[T11, T12], [0, T22]]; with T11 X - X T22 = -T12 the
        # similarity [[I, X], [0, I]] makes T block diagonal
        T11, T12, T22 = T[:ns, :ns], T[:ns, ns:], T[ns:, ns:]
        X, xscale, info = scipy.linalg.lapack.dtrsyl(T11, T22, -T12, isgn=-1)
        X = X / xscale
        if info == 0 and np.abs(X).max() <= _MAX_SPLIT_COUPLING:
            break
        # The split is ill-conditioned: a stable pole sits almost on top of
        # a kept one (rounding tears a double integrator into +-1e-8). Keep
        # the closest stable pole (and its conjugate) too, and try again.
        stable = np.flatnonzero(~keep)
        dist = np.abs(poles[stable][:, None] - poles[keep][None, :]).min(axis=1)
        j = stable[np.argmin(dist)]
        keep[j] = keep[_pair_partner(wi, j)] = True
    Bt, Ct = Z.T @ B, C @ Z
    As, Au = T[:ns, :ns], T[ns:, ns:]
    Bs = Bt[:ns] - X @ Bt[ns:]
    Cu = Ct[:, :ns] @ X + Ct[:, ns:]
    return _Split(As, Bs, Ct[:, :ns], Au, Bt[ns:], Cu, D)


def stable_unstable_split(sys, *, rtol=DEFAULT_RTOL):
    """Additive decomposition ``G = Gs + Gu`` into stable and unstable parts.

    The poles are sorted in an ordered real Schur form ``A = Z T Z^T``
    (stable ones first) and the coupling block of ``T`` is removed by
    solving a Sylvester equation, so ``G`` becomes a parallel connection of
    ``Gs`` and ``Gu``. A pole ``p`` belongs to ``Gu`` when

    * ``Re p >= -rtol * ||A||_1``, where ``A`` is first balanced by a
      diagonal scaling (``||A||_1`` bounds the fastest pole): unstable
      poles, integrators and poles so slow, next to the fastest ones, that
      floating point cannot tell them from integrators; or
    * it is stable but so close to such a pole that the two cannot be
      separated accurately: the block-diagonalising similarity would
      amplify rounding errors more than ``1e6`` times. Rounding splits a
      double integrator into ``+-1e-8`` (a triple one into three poles
      ``~1e-5`` around 0); this rule keeps all of them in ``Gu``.

    This split asks whether a mode's Gramian can be computed, a question
    relative to ``||A||``, like the norms' axis rule (see
    :func:`fourdof_edu.norms.hinfnorm`'s Notes) and unlike
    ``_validate.unstable_poles``' absolute ``STAB_TOL`` margin ("is the
    loop safely stable?"): ``1/(s + 1e-11)`` alone is stable here (its
    Hankel singular value ``5e10`` is exact, and ``balred(G, 0)`` discards
    it with the error bound ``1e11``, its H-infinity norm), although
    ``unstable_poles`` calls its pole unstable.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system.
    rtol : float, optional
        The tolerance of the first rule, relative to ``||A||_1``. Default
        ``1e-12``, about 4500 rounding errors of the fastest pole; ``0``
        gives the strict split ``Re p < 0`` of SLICOT (``ab09md`` with
        ``alpha=0``), up to the second rule.

    Returns
    -------
    Gs : control.StateSpace
        The poles with ``Re p < -rtol ||A||_1``, except those the second
        rule moved to ``Gu``; it carries the feedthrough ``D``.
    Gu : control.StateSpace
        The remaining poles, strictly proper (``D = 0``).

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 1]) + control.tf([1], [1, 0])   # 1/(s+1) + 1/s
    >>> Gs, Gu = stable_unstable_split(G)
    >>> Gs.poles(), Gu.poles()
    (array([-1.+0.j]), array([0.+0.j]))
    >>> round(float(Gs(0.0).real), 12), round(float(Gu(1.0).real), 12)
    (1.0, 1.0)
    """
    ss = as_statespace(sys, "sys")
    sp = _split(ss, _check_rtol(rtol))
    p, m = sp.D.shape
    return (control.StateSpace(sp.As, sp.Bs, sp.Cs, sp.D),
            control.StateSpace(sp.Au, sp.Bu, sp.Cu, np.zeros((p, m))))


# --------------------------------------------------------------------------
# step 2: Cholesky factors of the Gramians (Hammarling)
# --------------------------------------------------------------------------

def _hammarling(T, B):
    """Upper triangular ``U`` with ``U U^H = P``, ``T P + P T^H + B B^H = 0``.

    ``T`` is complex upper triangular and stable. Partition off the last
    state, ``T = [[T1, t], [0, alpha]]``, ``B = [[B1], [b^H]]`` and
    ``U = [[U1, u], [0, tau]]``. The three blocks of the equation give, with
    ``s = sqrt(-2 Re alpha)`` and ``b = ||b|| bhat``:

    * ``tau = ||b|| / s``;
    * ``(T1 + conj(alpha) I) u = -(s B1 bhat + tau t)``, a triangular solve;
    * ``T1 P1 + P1 T1^H + B1' B1'^H = 0`` with ``B1' = B1 - s u bhat^H``,
      the same problem one state smaller.

    The factor is built without ever forming ``P``, so its small singular
    values keep their accuracy (Hammarling 1982).
    """
    n = T.shape[0]
    B = np.asarray(B, dtype=complex)
    if B.shape[1] > n:
        # B B^H = R^H R: only n columns are needed
        B = scipy.linalg.qr(B.conj().T, mode="r")[0][:n].conj().T
    U = np.zeros((n, n), dtype=complex)
    trtrs = scipy.linalg.lapack.ztrtrs
    for k in range(n - 1, -1, -1):
        alpha = T[k, k]
        beta = np.sqrt(np.vdot(B[k], B[k]).real)
        s = np.sqrt(-2.0 * alpha.real)
        tau = beta / s
        U[k, k] = tau
        if k == 0:
            break
        if beta == 0.0:                 # nothing enters this state directly
            B = B[:k]
            continue
        bhat = B[k] / beta              # the row bhat^H
        rhs = -(s * (B[:k] @ bhat.conj()) + tau * T[:k, k])
        M = T[:k, :k].copy()
        M.flat[::k + 1] += np.conj(alpha)
        u, info = trtrs(M, rhs)         # upper triangular solve
        if info != 0:                   # pragma: no cover (T is stable)
            raise np.linalg.LinAlgError(
                "A Lyapunov equation of the stable part is singular "
                "(two poles with lambda_i + conj(lambda_j) = 0).")
        U[:k, k] = u
        B = B[:k] - s * (u[:, None] * bhat[None, :])
    return U


def _real_factor(L):
    """Real ``R`` with ``R R^T = L L^H`` for a complex ``L`` whose product is real.

    ``L L^H = Re(L) Re(L)^T + Im(L) Im(L)^T`` (the imaginary part vanishes),
    so ``[Re L, Im L]`` is a real factor; a QR decomposition compresses it
    back to ``n`` columns without squaring it.
    """
    n = L.shape[0]
    M = np.hstack([L.real, L.imag])
    R = scipy.linalg.qr(M.T, mode="r")[0][:n]
    return R.T


def _gramian_factors(As, Bs, Cs):
    """Real ``Lc``, ``Lo`` with ``P = Lc Lc^T``, ``Q = Lo Lo^T`` of (As, Bs, Cs).

    The complex Schur form ``As = W T W^H`` is triangular, which
    Hammarling's recursion needs. The observability
    equation ``T^H Q + Q T + C^H C = 0`` is the controllability one for
    ``J T^H J`` (``J`` reverses the order of the states), again triangular.
    """
    # (As is already quasi-triangular: the QR iteration of zgees only has
    # to split its 2x2 blocks, which is ten times faster than rsf2csf)
    T, _, _, W, _, info = scipy.linalg.lapack.zgees(
        lambda x: 0, As.astype(complex), compute_v=1, sort_t=0)
    if info != 0:                                       # pragma: no cover
        raise np.linalg.LinAlgError(
            f"The complex Schur form of the stable part failed (LAPACK zgees "
            f"info={info}).")
    Uc = _hammarling(T, W.conj().T @ Bs)
    J = slice(None, None, -1)
    Ct = Cs @ W
    Uo = _hammarling(T.conj().T[J, J], Ct.conj().T[J])
    return _real_factor(W @ Uc), _real_factor(W @ Uo[J])


def _hsv_and_svd(sp):
    Lc, Lo = _gramian_factors(sp.As, sp.Bs, sp.Cs)
    U, hsv, Vt = scipy.linalg.svd(Lo.T @ Lc, lapack_driver="gesvd")
    return hsv, Lc, Lo, U, Vt


def hankel_singular_values(sys, *, rtol=DEFAULT_RTOL):
    """Hankel singular values of the stable part of a system, descending.

    ``sigma_k = sqrt(lambda_k(P Q))`` with the Gramians of the stable part
    ``Gs`` (see :func:`stable_unstable_split` for which poles count as
    stable): ``A P + P A^T + B B^T = 0`` and ``A^T Q + Q A + C^T C = 0``.
    They are computed as the singular values of ``Lo^T Lc``, where
    ``P = Lc Lc^T`` and ``Q = Lo Lo^T`` are obtained as Cholesky factors
    directly (Hammarling's method), which keeps small values accurate.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system. Unstable and integrating poles are allowed;
        they have no Hankel singular values.
    rtol : float, optional
        Tolerance of the stable/unstable split (see
        :func:`stable_unstable_split`).

    Returns
    -------
    ndarray
        One value per state of the stable part (so fewer than
        ``sys.nstates`` when there are unstable poles; empty when all poles
        are unstable or integrating). A value that is zero up to rounding
        marks an uncontrollable or unobservable stable mode.

    Examples
    --------
    >>> import control
    >>> hankel_singular_values(control.tf([1], [1, 1])).round(12)     # P = Q = 1/2
    array([0.5])
    >>> hankel_singular_values(control.tf([1], [1, -1]))              # unstable only
    array([], dtype=float64)
    >>> hsv = hankel_singular_values(control.tf([1], [1, 3, 2]))     # 1/((s+1)(s+2))
    >>> bool(np.allclose(hsv, [(17**0.5 + 3) / 24, (17**0.5 - 3) / 24]))
    True
    """
    ss = as_statespace(sys, "sys")
    sp = _split(ss, _check_rtol(rtol))
    if sp.As.shape[0] == 0:
        return np.zeros(0)
    return _hsv_and_svd(sp)[0]


# --------------------------------------------------------------------------
# steps 3 and 4: truncation
# --------------------------------------------------------------------------

def _check_order(order, n):
    return check_count(order, "order", "the number of states to keep", low=0,
                       high=n, hint=f"sys has {n} state{'' if n == 1 else 's'}.")


def balred(sys, order, *, method="sqrt", rtol=DEFAULT_RTOL):
    """Balanced truncation to ``order`` states: the reduced system.

    Like :func:`control.balred`, this returns the reduced system itself;
    :func:`balred_info` returns it with the Hankel singular values, the
    discarded ones and the error bound. The unstable and integrating part is
    kept whole (see :func:`balred_info` for the method).

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system, for instance a DK-iteration controller.
    order : int
        Number of states of the result, *including* the unstable or
        integrating states, which are kept.
    method : {'sqrt'}, optional
        Square-root balanced truncation (the only method).
    rtol : float, optional
        Tolerance of the stable/unstable split (see
        :func:`stable_unstable_split`).

    Returns
    -------
    control.StateSpace
        The reduced system, ``balred_info(sys, order).system``.

    Raises
    ------
    ValueError
        If ``order`` is outside ``[n_unstable, sys.nstates]``.

    Warns
    -----
    ReductionWarning
        If fewer states are numerically controllable and observable than
        asked for (the result then has fewer states).

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 3, 2])                 # 1/((s+1)(s+2))
    >>> Gr = balred(G, 1)
    >>> Gr.nstates
    1
    >>> round(reduction_error(G, Gr), 6)               # 2 sigma_2, see balred_info
    0.093592
    """
    return _balred(sys, order, method, rtol).system


def balred_info(sys, order, *, method="sqrt", rtol=DEFAULT_RTOL):
    """Balanced truncation to ``order`` states, with its numbers.

    The same reduction as :func:`balred`, which returns only the system;
    this returns a :class:`ReductionResult` with the Hankel singular values,
    the discarded ones and the error bound.

    The system is split into ``G = Gs + Gu`` (:func:`stable_unstable_split`);
    ``Gu`` (unstable poles and integrators) is kept unchanged and ``Gs`` is
    reduced by square-root balanced truncation: with the Gramian factors
    ``P = Lc Lc^T``, ``Q = Lo Lo^T`` and the SVD
    ``Lo^T Lc = U diag(sigma) V^T``, the ``r`` kept states are
    ``x_r = Tl x`` with ``Tl = S^-1/2 U_r^T Lo^T``, ``Tr = Lc V_r S^-1/2``
    (``S = diag(sigma_1..sigma_r)``, ``Tl Tr = I``), and
    ``(Ar, Br, Cr) = (Tl A Tr, Tl B, C Tr)``; ``D`` is kept.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system, for instance a DK-iteration controller.
    order : int
        Number of states of the result, *including* the ``n_unstable``
        states of ``Gu``: ``n_unstable <= order <= sys.nstates``.
    method : {'sqrt'}, optional
        ``'sqrt'`` (the only one): square-root balanced truncation, which
        returns the balanced realisation of the kept states (SLICOT
        ``ab09ad`` with ``job='B'``). The balancing-free variant
        (``job='N'``) was left out: tried on the DK controller of thesis
        6.2.1, its reduced responses were up to 1000 times further from
        the square-root ones than the realisation's own rounding level, and
        SLICOT's version could not serve as a reference (it corrupts memory
        in slycot 0.7.1).
    rtol : float, optional
        Tolerance of the stable/unstable split (see
        :func:`stable_unstable_split`).

    Returns
    -------
    ReductionResult
        ``system`` (StateSpace, what :func:`balred` returns), ``hsv``,
        ``order``, ``n_unstable``,
        ``error_bound`` (``2 * sum(discarded)``, which bounds the stable
        parts' ``||Gs - Gs_r||_inf``), ``discarded`` and ``split_error``
        (how exact the split ``G = Gs + Gu`` is: the floor of
        ``||G - G_r||_inf`` in double precision, see the module notes).

    Raises
    ------
    ValueError
        If ``order`` is outside ``[n_unstable, sys.nstates]``.

    Warns
    -----
    ReductionWarning
        If the stable part has fewer than ``order - n_unstable`` states that
        are numerically controllable and observable (Hankel singular value
        above ``n_s * eps * sigma_1``, as in SLICOT): the result then has
        that smaller order, ``result.order``.

    Notes
    -----
    Balanced truncation preserves stability, and the bound
    ``||Gs - Gs_r||_inf <= 2 (sigma_{r+1} + ... + sigma_n)`` holds. It
    matches the dominant dynamics across frequency, not at DC (use a
    residualisation for that); :func:`reduction_error` measures the actual
    error (pass it this result, not its ``system``: see there).

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 3, 2])                 # 1/((s+1)(s+2))
    >>> res = balred_info(G, 1)
    >>> res.order, res.n_unstable, res.hsv.round(6)
    (1, 0, array([0.296796, 0.046796]))
    >>> round(res.error_bound, 6)                      # 2 sigma_2
    0.093592
    >>> round(reduction_error(G, res.system), 6)       # dropping one state attains it
    0.093592
    >>> print(res)                                     # doctest: +ELLIPSIS
    ReductionResult: 2 -> 1 states (0 unstable or integrating kept whole, 1 balanced)
      error bound ||G - G_r||_inf <= 0.09359 (2 x the sum of 1 discarded Hankel singular values)
      split G = Gs + Gu exact to ... (rounding), so ||G - G_r||_inf <= bound + that
      Hankel singular values kept [0.297] (1), discarded [0.0468] (1)
      .system: the reduced StateSpace

    With an integrator, the order counts it: it is kept, not reduced.

    >>> K = control.tf([1], [1, 0]) + control.tf([1], [1, 3, 2])
    >>> balred_info(K, 2).n_unstable
    1
    >>> balred(K, 0)
    Traceback (most recent call last):
    ...
    ValueError: Parameter order is 0 but sys has 1 unstable or integrating poles (at 0) that truncation must keep; ask for order >= 1.
    """
    return _balred(sys, order, method, rtol)


def _two_sum(a, b):
    """``s + e == a + b`` exactly, ``s = fl(a + b)`` (Knuth's TwoSum)."""
    s = a + b
    z = s - a
    return s, (a - (s - z)) + (b - z)


def _two_product(a, b):
    """``p + e == a * b`` exactly, ``p = fl(a * b)`` (Dekker's TwoProduct)."""
    p = a * b
    ah, bh = a * _DEKKER, b * _DEKKER
    ah, bh = ah - (ah - a), bh - (bh - b)        # the high 26 bits
    al, bl = a - ah, b - bh
    return p, al * bl - (((p - ah * bh) - al * bh) - ah * bl)


def _dot2(X, Y):
    """``X @ Y`` as ``hi + lo``, as accurate as in twice the precision.

    Ogita, Rump and Oishi's Dot2 ("Accurate sum and dot product", SIAM J.
    Sci. Comput. 26, 2005), one column of ``X`` at a time: every product and
    every partial sum is split into its rounded value and its exact error,
    and the errors are summed separately.
    """
    hi = np.zeros((X.shape[0], Y.shape[1]))
    lo = np.zeros_like(hi)
    for k in range(X.shape[1]):
        p, e = _two_product(X[:, k, None], Y[None, k, :])
        hi, q = _two_sum(hi, p)
        lo += q + e
    return hi, lo


def _accurate_product(X, Y, Z=None):
    """``X @ Y`` (or ``X @ Y @ Z``) computed by :func:`_dot2`, rounded once.

    Falls back to the plain product when the splitting could overflow
    (entries above ``1e290``: not a realisation anyone reduces).
    """
    mats = [X, Y] if Z is None else [X, Y, Z]
    if max((np.abs(M).max() if M.size else 0.0) for M in mats) > 1e290:
        return X @ Y if Z is None else X @ Y @ Z        # pragma: no cover
    hi, lo = _dot2(X, Y)
    if Z is None:
        return hi + lo
    # (hi + lo) @ Z: the small part needs no compensation
    hi2, lo2 = _dot2(hi, Z)
    return hi2 + (lo2 + lo @ Z)


def _balred(sys, order, method, rtol):
    """The reduction behind :func:`balred` and :func:`balred_info`."""
    ss = as_statespace(sys, "sys")
    order = _check_order(order, ss.nstates)
    check_choice(method, "method", _METHODS,
                 "square-root balanced truncation, the only method")
    sp = _split(ss, _check_rtol(rtol))
    nu, ns = sp.Au.shape[0], sp.As.shape[0]
    if order < nu:
        raise ValueError(
            f"Parameter order is {order} but sys has {nu} unstable or "
            f"integrating poles (at {format_poles(np.linalg.eigvals(sp.Au))}) "
            f"that truncation must keep; ask for order >= {nu}.")
    r = order - nu
    if ns:
        hsv, Lc, Lo, U, Vt = _hsv_and_svd(sp)
        nmin = int(np.count_nonzero(hsv > ns * _EPS * hsv[0])) if hsv[0] > 0 else 0
    else:
        hsv, nmin = np.zeros(0), 0
    if r > nmin:
        warnings.warn(
            f"The stable part of sys has only {nmin} states that are "
            f"numerically controllable and observable (of {ns}); the result "
            f"has order {nu + nmin} instead of {order}.",
            ReductionWarning, stacklevel=3)     # the caller of balred(_info)
        r = nmin
    if r:
        # the square-root formulas: Tl Tr = I, and (Tl A Tr, Tl B, C Tr) is
        # balanced with Gramians diag(sigma_1..sigma_r)
        root = 1.0 / np.sqrt(hsv[:r])
        Tl = (U[:, :r] * root).T @ Lo.T
        Tr = (Lc @ Vt[:r].T) * root
        # Compensated products (twice the working precision, then rounded
        # once): plain Tl @ As @ Tr makes errors ~eps ||Tl|| ||As|| ||Tr||
        # in every entry, and the slowest mode of a DK controller cannot
        # take that (pendulum-input, 21 stable states, order 20: the DC
        # gain 5.2e7 came out wrong by 1.2e-3, 2500 x the bound 4.8e-7).
        Ar = _accurate_product(Tl, sp.As, Tr)
        Br = _accurate_product(Tl, sp.Bs)
        Cr = _accurate_product(sp.Cs, Tr)
    else:
        Ar, Br, Cr = np.zeros((0, 0)), np.zeros((0, sp.D.shape[1])), np.zeros((sp.D.shape[0], 0))
    A = scipy.linalg.block_diag(sp.Au, Ar)
    B = np.vstack([sp.Bu, Br])
    C = np.hstack([sp.Cu, Cr])
    discarded = hsv[r:].copy()
    return ReductionResult(system=control.StateSpace(A, B, C, sp.D),
                           hsv=hsv, order=nu + r, n_unstable=nu,
                           error_bound=float(2.0 * discarded.sum()),
                           discarded=discarded,
                           split_error=_split_defect(ss, sp))


def _split_defect(ss, sp, points=200):
    """``max sigma_max(G - Gs - Gu)`` on a grid: how exact the split is.

    Each term is evaluated directly by dense LU solves (at most ten
    frequencies at a time: ExactResponse's dense path), checked against
    mpmath on the pendulum-input DK controller to three digits.
    """
    if sp.Au.shape[0] + sp.As.shape[0] == 0:
        return 0.0
    parts = [ExactResponse(*balance_states(ss)),
             ExactResponse(sp.As, sp.Bs, sp.Cs, sp.D),
             ExactResponse(sp.Au, sp.Bu, sp.Cu, np.zeros_like(sp.D))]
    mag = np.abs(np.linalg.eigvals(parts[0].A))
    mag = mag[mag > 0]
    lo, hi = (mag.min() / 10, mag.max() * 10) if mag.size else (0.1, 10.0)
    omega = np.concatenate([[0.0], np.geomspace(lo, hi, points)])
    worst = 0.0
    for k in range(0, omega.size, 10):
        G, Gs, Gu = (f(omega[k:k + 10]) for f in parts)
        with np.errstate(invalid="ignore"):    # inf - inf at a pole on the axis
            E = G - Gs - Gu
        ok = np.all(np.isfinite(E), axis=(1, 2))   # skip poles on the axis
        if np.any(ok):
            worst = max(worst, float(largest_singular_values(E[ok]).max()))
    return worst


# --------------------------------------------------------------------------
# measuring the error
# --------------------------------------------------------------------------

def _difference(A1, B1, C1, D1, A2, B2, C2, D2):
    """G1 - G2 as a parallel connection."""
    return control.StateSpace(scipy.linalg.block_diag(A1, A2),
                              np.vstack([B1, B2]), np.hstack([C1, -C2]),
                              D1 - D2)


def _same_unstable_part(a, b):
    """Whether two strictly proper parts have the same transfer function.

    Each entry of the difference is a rational function of degree at most
    ``k = n_a + n_b`` with a numerator of degree below ``k``: if it vanishes
    at ``k`` points it is zero. It is sampled at ``2k + 8`` points of a
    circle that encloses every pole of both parts, where it is evaluated
    accurately.
    """
    if a.Au.shape[0] == 0 and b.Au.shape[0] == 0:
        return True
    k = a.Au.shape[0] + b.Au.shape[0]
    poles = np.concatenate([np.linalg.eigvals(a.Au), np.linalg.eigvals(b.Au)])
    radius = 2.0 * np.abs(poles).max()
    if radius == 0.0:                   # integrators only: any circle will do
        radius = 1.0
    s = radius * np.exp(2j * np.pi * (np.arange(2 * k + 8) + 0.5) / (2 * k + 8))

    def resp(A, B, C):
        if A.shape[0] == 0:
            return np.zeros((s.size,) + (C.shape[0], B.shape[1]), dtype=complex)
        M = s[:, None, None] * np.eye(A.shape[0]) - A
        return C @ np.linalg.solve(M, B)

    Ga, Gb = resp(a.Au, a.Bu, a.Cu), resp(b.Au, b.Bu, b.Cu)
    size = max(np.abs(Ga).max(), np.abs(Gb).max())
    return np.abs(Ga - Gb).max() <= _SAME_PART_RTOL * size


def _result_split(result):
    """The split of a :class:`ReductionResult`'s system, read off its blocks.

    Its first ``n_unstable`` states are ``Gu`` and the others the balanced
    ``Gs_r``, with exactly zero coupling. Splitting it again would apply a
    new Schur form in floating point, whose rounding (``~eps ||A||``) moves
    the DC gain of a slow mode by far more than a small bound: on the
    pendulum-input DK controller, 2.9 against a bound of ``4.8e-7``.
    ``None`` when the blocks are coupled (the system was edited).
    """
    S, nu = result.system, result.n_unstable
    A, B, C = (np.asarray(X, dtype=float) for X in (S.A, S.B, S.C))
    if np.any(A[:nu, nu:]) or np.any(A[nu:, :nu]):
        return None
    return _Split(A[nu:, nu:], B[nu:], C[:, nu:], A[:nu, :nu], B[:nu],
                  C[:, :nu], np.asarray(S.D, dtype=float))


def reduction_error(full, reduced, omega=None, *, rtol=DEFAULT_RTOL):
    """H-infinity norm of ``full - reduced``, computed on the stable parts.

    When both systems have the same unstable-or-integrating part (as
    :func:`balred` guarantees) it cancels exactly in ``full - reduced``;
    evaluating the difference directly would subtract two huge numbers near
    an integrator, so the stable parts are subtracted instead:
    ``||Gs - Gs_r||_inf`` by :func:`fourdof_edu.norms.hinfnorm`.

    Parameters
    ----------
    full : StateSpace, TransferFunction or array_like
        The original system.
    reduced : StateSpace, TransferFunction, array_like or ReductionResult
        The reduced system. Pass the :class:`ReductionResult` itself when
        you have it: its stable part is then read off its block-diagonal
        realisation, exactly. A StateSpace is split again, and that new
        Schur form rounds: when the poles span many decades the measurement
        then cannot resolve errors below about ``eps ||A|| / |slowest pole|``
        times the DC gain (2.9 on a DK controller whose bound is
        ``4.8e-7``; compare ``result.split_error``).
    omega : array_like, optional
        Frequencies (rad/s). If given, the peak of the largest singular
        value of the difference over this grid is returned instead of the
        norm (a lower bound on it, a check independent of the Hamiltonian
        method).
    rtol : float, optional
        Tolerance of the stable/unstable split (see
        :func:`stable_unstable_split`).

    Returns
    -------
    float
        The error. ``inf`` without ``omega`` when the unstable parts differ
        (their difference is unstable); with ``omega`` the grid peak of the
        full difference is then evaluated directly.

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 0]) + control.tf([2], [1, 2])  # 1/s + 2/(s+2)
    >>> reduction_error(G, control.tf([1], [1, 0]))           # drops 2/(s+2)
    1.0
    >>> reduction_error(G, control.tf([1], [1, 1]))           # wrong integrator
    inf
    """
    ss = as_statespace(full, "full")
    known = None
    if isinstance(reduced, ReductionResult):
        known = _result_split(reduced)
        reduced = reduced.system
    ssr = as_statespace(reduced, "reduced")
    if (ssr.noutputs, ssr.ninputs) != (ss.noutputs, ss.ninputs):
        raise ValueError(
            f"Parameter reduced has {ssr.noutputs} outputs and {ssr.ninputs} "
            f"inputs but should have the shape of full, {ss.noutputs} outputs "
            f"and {ss.ninputs} inputs.")
    if omega is not None:
        omega = check_frequencies(omega)
    rtol = _check_rtol(rtol)
    a = _split(ss, rtol)
    b = known if known is not None else _split(ssr, rtol)
    if _same_unstable_part(a, b):
        diff = _difference(a.As, a.Bs, a.Cs, a.D, b.As, b.Bs, b.Cs, b.D)
        if omega is None:
            return float(hinfnorm(diff)[0])
    else:
        if omega is None:
            return np.inf
        diff = _difference(ss.A, ss.B, ss.C, ss.D, ssr.A, ssr.B, ssr.C, ssr.D)
    values = sigma(diff, omega)
    return float(values[:, 0].max()) if values.size else 0.0
