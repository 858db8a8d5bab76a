"""H-infinity and H2 synthesis by Riccati equations (thesis sections 3.4, 4.3.2).

The generalized plant ``P`` of the standard problem (thesis Figure 10) is::

    dx/dt = A  x + B1  w + B2  u
        z = C1 x + D11 w + D12 u
        y = C2 x + D21 w + D22 u

with the measurements ``y`` the LAST ``nmeas`` outputs and the controls ``u``
the LAST ``ncon`` inputs of ``P``, as in mu-Tools. ``hinfsyn`` finds the
smallest gamma for which a controller ``u = K y`` with ``||T_zw|| < gamma``
exists (gamma-iteration) and returns the central controller; ``h2syn``
returns the H2-optimal (LQG-like) controller.

How ``hinfsyn`` works, step by step (each step is one function below):

1. check the problem: sizes, then the assumptions A1 to A4 of section 4.3.2
   (``_check_assumptions``); an ill-posed problem raises ``AssumptionError``
   at once, naming the assumption and the usual fix;
2. bring the plant to the normalized form of Glover and Doyle (1988),
   (Zhou, Doyle and Glover, "Robust and Optimal Control", ch. 16-17):
   ``D22`` is removed by loop shifting (and put back into the controller at
   the end), ``D12 = [0; I]`` and ``D21 = [0, I]`` by an SVD of each, which
   rotates ``z`` and ``w`` (that does not change any norm) and scales ``u``
   and ``y`` (that does not change what a controller can achieve); the
   states are then balanced by a diagonal similarity (``_normalize``);
3. for a trial gamma, solve the two Riccati equations through their
   Hamiltonian matrices with an ordered real Schur decomposition (refined
   by Newton steps on the Riccati equation when the subspace is not
   accurate enough) and run the feasibility tests one by one, each with
   its own name (``_riccati``, ``_feasibility``). Every acceptance test is
   relative to the sizes of the terms that build the Hamiltonian
   (``_Terms``), which do not vanish with the solution: with as many
   penalised outputs as controls, or noise that enters only the
   measurements (``D21`` square, ``control.augw``'s mixed sensitivity), X
   or Y is zero in exact arithmetic and must pass; ``rho(XY)`` is taken
   from a symmetric form (``_spectral_radius``);
4. bracket gamma between a lower bound (the Parrott bound of ``D11``, or a
   gamma found infeasible) and an upper bound (``gmax``, or doubled until
   feasible) (``_bracket``), then bisect geometrically (``_bisect``). A
   single test can be flipped by rounding, so before the lower end of the
   final bracket counts as infeasible it is tested once more in other
   state coordinates (``_Search.confirm``, ``_second_opinion``); if that
   passes, the bisection goes on below it. Every trial is kept in
   ``history``;
5. build the central controller at the smallest gamma the Riccati tests
   accepted, backed off geometrically (``_BACKOFFS``: 0, 1e-5, 1e-4, 1e-3,
   1e-2, 3e-2, ... relative) until one verifies (``_design_phase``):
   transform it back to the caller's coordinates and check that the closed
   loop is stable and that its H-infinity norm, computed independently by
   ``fourdof_edu.norms.hinfnorm`` (and, for an ill-conditioned loop, its
   peak searched again in extended precision, ``_refined_peak``), is at
   most ``gamma_design * (1 + max(tol, _VERIFY_TOL))`` (``_design``).
   Then the loop is checked in the frequency domain, independently of
   its state-space product: ``F_l(P(jw), K(jw))`` from the two frequency
   responses at 0, the peak and the corners of the poles, and the
   fragility of K (how much the loop moves under a seeded relative
   perturbation of K's matrices: near the optimum the central controller
   has a pole that runs off to 1e9, and its loop then depends on the last
   digits of K). If the disagreement plus eps times the fragility (the
   "doubt") is above ``_LOOP_TOL`` the level fails as ``'fragile'`` and
   the next one is tried (``_loop_agreement``). The result's ``gamma`` is
   the verified norm raised by the doubt. If every level is fragile, the
   lowest one within 10 times the smallest doubt seen is returned, its
   gamma raised by its doubt (the history says so). If no level passes,
   ``SynthesisError`` is raised: a wrong controller is never returned;
6. a verified norm below a gamma claimed infeasible disproves the claim:
   it is dropped (phase ``'refuted'`` in the history) and the bisection is
   run again below the achieved norm, so ``gamma_lower`` is never
   contradicted by the returned controller (``hinfsyn``).

General ``D11 != 0`` is handled by the Glover-Doyle formulas themselves: the
Riccati equations and the controller contain ``D11``, and gamma must exceed
the Parrott bound ``max(sigma([D1111, D1112]), sigma([D1111; D1121]))``,
the part of ``D11`` no controller can change.

The thesis' Riccati equations beside the general ones
-----------------------------------------------------
Thesis 4.3.2 states the equations for the simplified problem (``D11 = 0``,
``D22 = 0``, and implicitly ``D12 = [0; I]``, ``D21 = [0, I]`` with
``D12' C1 = 0`` and ``B1 D21' = 0``)::

    0 = X A + A' X + C1' C1 - X (B2 B2' - gamma^-2 B1 B1') X
    0 = A Y + Y A' + B1 B1' - Y (C2' C2 - gamma^-2 C1' C1) Y

with ``X, Y >= 0``, ``rho(X Y) < gamma^2`` (the thesis writes
``gamma^2 Y^-1 - X > 0``) and ``A - (B2 B2' - gamma^-2 B1 B1') X`` stable.
``X`` is the stabilising solution of the Hamiltonian::

    H_X = [ A         gamma^-2 B1 B1' - B2 B2' ]
          [ -C1' C1   -A'                      ]

This module solves the general form (Zhou, Doyle and Glover 17.1;
``_x_hamiltonian``), which holds for any ``D11`` and any full-rank
``D12``, ``D21``::

    H_X = [ A  0 ; -C1'C1  -A' ] - [ B ; -C1' D1. ] R^-1 [ D1.' C1 , B' ]
    R   = D1.' D1. - diag(gamma^2 I, 0),  B = [B1 B2],  D1. = [D11 D12]

and the same for ``Y`` with the dual data (``A'``, ``[C1; C2]'``, ``B1'``,
``[D11; D21]'``). With the thesis' assumptions ``D1.' C1 = 0`` and
``R^-1 = diag(-gamma^-2 I, I)``, so the second term is
``[B R^-1 B' ; 0] = [B2 B2' - gamma^-2 B1 B1' ; 0]`` and the general
``H_X`` is the thesis' one term for term (``tests/test_hinf.py`` checks this
on a plant that meets the assumptions). The tests of step 3 (``_riccati``,
``_feasibility``) are the thesis' conditions: a stabilising solution,
``X >= 0``, ``Y >= 0`` and ``rho(X Y) < gamma^2`` (``_spectral_radius``).
"""

from __future__ import annotations

import html
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import control

from ._validate import (ExactResponse, WellPosednessError, as_positive_float,
                        as_statespace, balance_states, check_ordered,
                        check_partition, check_well_posed, format_poles,
                        describe, indexed_labels, lower_lft, unique_labels,
                        unstable_poles)
from .norms import hinfnorm, h2norm, ImaginaryAxisPoleWarning

__all__ = ["hinfsyn", "h2syn", "HinfResult", "H2Result", "GammaTrial",
           "AssumptionError", "SynthesisError"]

_EPS = np.finfo(float).eps

# Tolerances, each used in one place and explained there.
_AXIS_TOL = 1e-10        # |Re s| below this * scale counts as "on the axis"
_CLUSTER_TOL = 1e-5      # eigenvalues this close (* scale) form one cluster
_PBH_TOL = 1e-9          # relative rank tolerance of the PBH tests
_RANK_TOL = 1e-12        # relative rank tolerance for D12 and D21
_HAM_AXIS_TOL = 1e2 * _EPS   # Hamiltonian eigenvalue on the axis, * ||H||
_COMPLEMENT_TOL = 1e-13  # smallest acceptable reciprocal condition of X1
# The next three are relative to sizes that do not vanish with X (the
# terms that build the Hamiltonian, _Terms): an X that is zero in exact
# arithmetic comes out at +-1e-16 and must pass.
_SYMMETRY_TOL = 1e-6     # asymmetry of X = X2 X1^-1 accepted as is
_RESIDUAL_TOL = 1e-10    # Riccati residual (backward error) of an accepted X
_NEWTON_STEPS = 6        # at most this many Newton refinement steps
_PSD_TOL = 1e-8          # negative eigenvalue still counted as >= 0
_ZCOND_TOL = 1e-10       # reciprocal condition of I - Y X / gamma^2 to design
_GAMMA_CAP = 2.0 ** 40   # doubling stops after this factor: no controller
_GAMMA_FLOOR = 2.0 ** -40  # halving stops after this factor: gamma ~ 0
# hinfsyn's tol is the relative width of the final gamma bracket. Below
# 1e-10 the bracket is finer than the verification can resolve (hinfnorm
# at _NORM_TOL) and than the Riccati tests near the optimum, which rounding
# decides there: a finer tol only produced ill-conditioned controllers.
_TOL_FLOOR = 1e-10
_NORM_TOL = 1e-10        # relative accuracy of the verifying hinfnorm
# Design levels tried, relative to the smallest gamma the Riccati tests
# accepted: near the optimum the central controller is ill conditioned
# (I - YX/gamma^2 nearly singular), so the design backs off geometrically
# and keeps the lowest level whose controller verifies.
_BACKOFFS = (0.0, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0)
# A bisection whose lower end the second opinion finds feasible goes on
# below it at most this often; then it steps down (_step_down).
_MAX_FLIPS = 4
_MAX_ROUNDS = 3          # bisect again at most this often after a refutation
# An ill-conditioned closed loop (double-precision sigma_max off by more
# than 1e-12 at its peak) has its peak searched again in extended
# precision: this many grid points over the band of its poles, then this
# many golden-section steps (a bracket of 2 grid steps shrinks by 1e-5).
_PEAK_GRID = 80
_PEAK_STEPS = 25
# A verified controller is also checked in the frequency domain, from P(jw)
# and K(jw) without the closed-loop state space, at these many points
# between its poles (plus 0, the peak and the pole corners), and its
# fragility measured by _FRAGILITY_DRAWS seeded relative perturbations of
# size _FRAGILITY_DELTA of K's matrices. The doubt on its norm is the
# disagreement of the two evaluations (relative to the norm) plus eps times
# the fragility (what rounding K alone can do); it fails as 'fragile' if
# the doubt is above _LOOP_TOL, and passes with gamma raised by the doubt.
_CHECK_POINTS = 5
_FRAGILITY_DRAWS = 2
_FRAGILITY_DELTA = 1e-12
_FRAGILITY_SEED = 20261220
_LOOP_TOL = 1e-5
# F_l(P(jw), K(jw)) from the responses is itself only accurate to about
# this many eps times the size of its terms (which cancel near a pole of P
# on the axis): differences below that are not counted.
_FORMULA_NOISE = 100
#: A closed loop below this fraction of the size of the terms that cancel
#: in it (P11 against P12 K (I - P22 K)^-1 P21) is zero to working
#: precision; the frequency-domain check then measures against the terms.
_ZERO_LOOP_REL = 1e-9
# If every level is fragile, the lowest level whose doubt is below this and
# within 10 times the smallest doubt seen is returned (its gamma raised by
# the doubt) rather than none.
_FRAGILE_LAST_RESORT = 1e-4
# The verified norm may exceed the design level by max(tol, this): the
# rounding level of the norm of a near-optimal (ill-conditioned) loop. A
# finer bisection tol must not make the verification stricter than it can
# resolve (before, tol=1e-8 rejected every controller near the optimum).
_VERIFY_TOL = 1e-5


class AssumptionError(ValueError):
    """A synthesis assumption (A1 to A4 of thesis section 4.3.2) fails.

    The message names the assumption, where it fails and the usual fix.
    ``assumption`` holds the short name (``'A1'``, ``'A2'``, ``'A3'``,
    ``'A4'`` or ``'D11'`` for h2syn).
    """

    def __init__(self, assumption: str, message: str):
        super().__init__(f"Assumption {assumption} fails: {message}")
        self.assumption = assumption


class SynthesisError(RuntimeError):
    """The gamma-iteration could not produce a verified controller."""


@dataclass(frozen=True)
class GammaTrial:
    """One gamma tried by ``hinfsyn``.

    Attributes
    ----------
    gamma : float
        The gamma tried.
    feasible : bool
        True if all Riccati tests passed (a controller with norm < gamma
        exists); for ``phase == 'design'`` True also requires that the
        controller passed its checks.
    phase : str
        ``'bracket'`` (searching bounds), ``'bisection'``, ``'confirm'``
        (a failed test run once more in other state coordinates: a gamma
        counts as infeasible only if this fails too), ``'design'``
        (building and verifying the controller) or ``'refuted'`` (an
        infeasible verdict that the verified controller disproves).
    stage : str or None
        Where it failed: ``'D11'`` (Parrott bound), ``'X'`` (control
        Riccati), ``'Y'`` (filter Riccati), ``'coupling'`` (rho(XY)) or
        ``'controller'``; None if it passed.
    test : str or None
        The failing test: ``'parrott'``, ``'imaginary_axis'``,
        ``'complementarity'``, ``'symmetry'``, ``'positive_semidefinite'``,
        ``'spectral_radius'``, ``'ill_conditioned'``, ``'unstable'``,
        ``'norm_above_gamma'``, ``'norm_failed'``, ``'fragile'``; None if
        it passed.
    detail : str
        One sentence with the numbers behind the verdict.
    """

    gamma: float
    feasible: bool
    phase: str
    stage: str | None
    test: str | None
    detail: str


def _norm2(M):
    return float(np.linalg.norm(M, 2)) if np.size(M) else 0.0


def _fmt(x, digits=6):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _html_table(title, rows):
    """A two-column HTML table for notebooks (values already formatted)."""
    body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                   f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return (f"<table><caption style='text-align:left'><b>"
            f"{html.escape(title)}</b></caption>{body}</table>")


class _TableRepr:
    """A result's repr (aligned rows) and notebook HTML table, from its
    ``_rows()`` and ``_TITLE``."""

    _TITLE = ""

    def __repr__(self):
        rows = self._rows()
        width = max(len(k) for k, _ in rows)
        return "\n".join([self._TITLE] +
                          [f"  {k:<{width}}  {v}" for k, v in rows])

    def _repr_html_(self):
        return _html_table(self._TITLE, self._rows())


@dataclass(frozen=True, repr=False)
class HinfResult(_TableRepr):
    """Result of ``hinfsyn``.

    Prints as a few lines (gamma achieved, the bracket on the optimum, the
    controller order) and as a table in a notebook. Unpacks like
    python-control's ``K, CL, gam, rcond = control.hinfsyn(P, nmeas, ncon)``.

    Attributes
    ----------
    K : control.StateSpace
        The central controller, from the measurements y to the controls u of
        ``P`` (in the caller's signal coordinates).
    CL : control.StateSpace
        The closed loop from w to z.
    gamma : float
        What the returned controller achieves, verified: the H-infinity
        norm of ``CL`` computed by ``fourdof_edu.norms.hinfnorm`` after
        checking that ``CL`` is stable, rounded up to the top of that
        norm's certified bracket (relative accuracy ``1e-10``) and raised
        by the doubt of the frequency-domain check of ``F_l(P, K)`` (its
        disagreement with ``CL`` plus eps times the controller's
        fragility, at most ``1e-5`` unless every level was fragile), so
        the true ``||F_l(P, K)||_inf`` of the returned ``K`` is not above
        ``gamma``.
    X, Y : numpy.ndarray
        Stabilizing solutions of the control and filter Riccati equations at
        ``gamma_design``, in the state coordinates of ``P``.
    hamx, hamy : numpy.ndarray
        The Hamiltonian matrices of these two Riccati equations at
        ``gamma_design``.
    history : tuple of GammaTrial
        Every gamma tried, in order.
    gamma_lower : float
        A lower bound on the optimal gamma: the largest gamma the Riccati
        tests showed infeasible twice (in two state coordinate systems),
        or the Parrott bound of ``D11``. It is never above ``gamma``: a
        claim that the verified controller disproves is dropped.
    gamma_design : float
        The level the central controller was built for (``gamma`` is at
        most ``gamma_design * (1 + max(tol, 1e-5))``, usually a little
        below it; 1e-5 is the resolution of the verification).
    gamma_riccati : float
        The smallest gamma the Riccati tests accepted, the optimum to
        ``tol``: ``gamma_lower < gamma_opt <= gamma_riccati``. The
        controller is built at or above it (``backoff``), where it is well
        conditioned.
    rcond : numpy.ndarray
        ``[rcond_X, rcond_Y]``: reciprocal 1-norm condition numbers of the
        two linear solves that give the Riccati solutions at
        ``gamma_design``, ``X = X2 X1^-1`` and ``Y = Y2 Y1^-1`` (``X1``,
        ``Y1`` from the stable invariant subspaces of ``hamx`` and
        ``hamy``); 1 for a solution taken exactly (zero). Small values mean
        an inaccurate X or Y. (SLICOT's sb10ad returns four numbers, two of
        them for the same solves.)
    at_gmin : bool
        True if ``gmin`` was feasible and the controller was designed at
        it: ``gamma_riccati`` is then ``gmin``, not the optimum.

    Notes
    -----
    ``backoff = gamma_design / gamma_riccati - 1`` says how far above the
    Riccati optimum the controller was built; ``gap = gamma / gamma_lower
    - 1`` how far the achieved norm may be from the optimum.
    """

    _TITLE = "HinfResult (hinfsyn)"

    K: control.StateSpace
    CL: control.StateSpace
    gamma: float
    X: np.ndarray
    Y: np.ndarray
    hamx: np.ndarray
    hamy: np.ndarray
    history: tuple
    gamma_lower: float = 0.0
    gamma_design: float = np.nan
    gamma_riccati: float = np.nan
    rcond: np.ndarray = None
    at_gmin: bool = False

    @property
    def backoff(self) -> float:
        """``gamma_design / gamma_riccati - 1``: the relative back-off of
        the design level above the smallest gamma the Riccati tests
        accepted."""
        return float(self.gamma_design / self.gamma_riccati - 1)

    @property
    def gap(self) -> float:
        """``gamma / gamma_lower - 1``: at most this far (relatively) is the
        achieved norm from the optimum (``inf`` without a lower bound)."""
        return (float(self.gamma / self.gamma_lower - 1)
                if self.gamma_lower > 0 else np.inf)

    def __iter__(self):
        """``K, CL, gam, rcond = hinfsyn(...)`` as in python-control."""
        return iter((self.K, self.CL, self.gamma, self.rcond))

    def _rows(self):
        counts = {}
        for t in self.history:
            counts[t.phase] = counts.get(t.phase, 0) + 1
        trials = ", ".join(f"{v} {k}" for k, v in counts.items())
        rc = ("-" if self.rcond is None else
              ", ".join(f"{x:.2g}" for x in np.ravel(self.rcond)))
        # enough digits to tell the ends of the bracket apart
        width = (self.gamma / self.gamma_lower - 1 if self.gamma_lower > 0
                 else 1.0)
        digits = 6 if not width < 1e-4 else min(
            15, 3 + int(np.ceil(-np.log10(max(width, 1e-15)))))
        design = (f"{_fmt(self.gamma_design, digits)} (gmin, feasible: the "
                  "optimum is at or below it)" if self.at_gmin else
                  f"{_fmt(self.gamma_design, digits)} (back-off "
                  f"{self.backoff:.1e} above the Riccati optimum)")
        return [
            ("gamma (achieved ||CL||_inf, verified)",
             _fmt(self.gamma, digits)),
            ("optimum in", f"({_fmt(self.gamma_lower, digits)}, "
                           f"{_fmt(min(self.gamma_riccati, self.gamma), digits)}]"),
            ("designed for gamma", design),
            ("controller", f"{self.K.nstates} states, {self.K.ninputs} "
                           f"inputs y, {self.K.noutputs} outputs u"),
            ("closed loop", f"{self.CL.nstates} states, stable, "
                            f"{self.CL.ninputs} inputs w, "
                            f"{self.CL.noutputs} outputs z"),
            ("rcond X, Y", rc),
            ("gamma trials", f"{len(self.history)} ({trials})"),
        ]



@dataclass(frozen=True, repr=False)
class H2Result(_TableRepr):
    """Result of ``h2syn``.

    Prints as a few lines and as a table in a notebook.

    Attributes
    ----------
    K : control.StateSpace
        The H2-optimal controller from y to u.
    CL : control.StateSpace
        The closed loop from w to z.
    norm : float
        ``||CL||_2``, computed by ``fourdof_edu.norms.h2norm``.
    X, Y : numpy.ndarray
        The stabilizing solutions of the control and filter Riccati
        equations, in the state coordinates of ``P``.
    """

    _TITLE = "H2Result (h2syn)"

    K: control.StateSpace
    CL: control.StateSpace
    norm: float
    X: np.ndarray
    Y: np.ndarray

    def _rows(self):
        return [
            ("norm (||CL||_2)", _fmt(self.norm)),
            ("controller", f"{self.K.nstates} states, {self.K.ninputs} "
                           f"inputs y, {self.K.noutputs} outputs u"),
            ("closed loop", f"{self.CL.nstates} states, stable, "
                            f"{self.CL.ninputs} inputs w, "
                            f"{self.CL.noutputs} outputs z"),
            ("||X||, ||Y||", f"{_fmt(_norm2(self.X), 3)}, "
                             f"{_fmt(_norm2(self.Y), 3)}"),
        ]



# ---------------------------------------------------------------------------
# The plant: partition, checks, normalization
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class _Plant:
    """State-space data of a generalized plant, partitioned."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    @property
    def sizes(self):
        """(n, m1, m2, p1, p2): states, w, u, z, y."""
        return (self.A.shape[0], self.B1.shape[1], self.B2.shape[1],
                self.C1.shape[0], self.C2.shape[0])


def _partition(P, nmeas, ncon) -> _Plant:
    n = P.nstates
    p, m = P.noutputs, P.ninputs
    m1, p1 = m - ncon, p - nmeas
    A = np.asarray(P.A, float).reshape(n, n)
    B = np.asarray(P.B, float).reshape(n, m)
    C = np.asarray(P.C, float).reshape(p, n)
    D = np.asarray(P.D, float).reshape(p, m)
    return _Plant(A, B[:, :m1], B[:, m1:], C[:p1], C[p1:],
                  D[:p1, :m1], D[:p1, m1:], D[p1:, :m1], D[p1:, m1:])


def _labels(labels, start, stop, kind):
    """The names of channels ``start:stop`` of P, repeated names made
    distinct (:func:`unique_labels`); ``kind[0]``, ... if P has none."""
    names = list(labels)[start:stop]
    if len(names) != stop - start:
        names = indexed_labels(kind, stop - start)
    return unique_labels(names)


def _quote(names):
    return ", ".join(f"'{x}'" for x in names)


def _near_axis(eigs, scale):
    """Mask of eigenvalues on (or numerically at) the imaginary axis.

    A simple eigenvalue on the axis is computed with a real part of order
    eps * scale. A defective one (the double pole of 1/s^2) splits into a
    small cluster of size sqrt(eps * scale) around it, whose mean is still
    accurate: so both single eigenvalues and cluster means are tested.
    """
    eigs = np.asarray(eigs, complex)
    tol = _AXIS_TOL * scale
    mask = np.abs(eigs.real) <= tol
    radius = _CLUSTER_TOL * scale
    for i, lam in enumerate(eigs):
        if mask[i]:
            continue
        near = np.abs(eigs - lam) <= radius
        if near.sum() > 1 and abs(eigs[near].real.mean()) <= tol:
            mask |= near
    return mask


def _format_s(lam, on_axis=False):
    """'s = -0.01' or 's = 0+2j' (the package's format_poles, 3 digits);
    on_axis drops the rounding-level real part."""
    lam = complex(lam)
    re = 0.0 if on_axis else lam.real
    im = 0.0 if abs(lam.imag) <= 1e-9 * max(1.0, abs(lam)) else lam.imag
    return f"s = {format_poles(complex(re, im), digits=3)}"


def _staircase(A, B, tol):
    """Orthogonal controllability staircase of (A, B), as in SLICOT tb01ud.

    The states are rotated block by block so that each block is reached from
    the previous one; what remains when no more directions are reached (a
    singular value of the coupling block at most ``tol``) is the
    uncontrollable part. Returns ``(Q' A Q, Q, done)``: the first ``done``
    rotated states are the controllable ones.
    """
    n = A.shape[0]
    Q = np.eye(n)
    At, Bk, done = A.copy(), B, 0
    while done < n and Bk.size:
        U, sv, _ = np.linalg.svd(Bk, full_matrices=True)
        r = int(np.sum(sv > tol))
        if r == 0:
            break
        Qi = np.eye(n)
        Qi[done:, done:] = U
        At, Q = Qi.T @ At @ Qi, Q @ Qi
        Bk = At[done + r:, done:done + r]
        done += r
    return At, Q, done


def _uncontrollable_eigenvalues(A, B, scale):
    """Eigenvalues of the uncontrollable part of (A, B) (``_staircase``)."""
    At, _, done = _staircase(A, B, _PBH_TOL * scale)
    n = A.shape[0]
    return np.linalg.eigvals(At[done:, done:]) if done < n else np.zeros(0, complex)


def _pbh_defect(A, M, lam, scale, side):
    """PBH test at lam: the direction in which [A - lam I, M] (side='right',
    controllability) or [A - lam I; M] (side='left', observability) loses
    rank, or None if it has full rank.

    The direction is a singular vector of the pencil, not an eigenvector:
    for repeated eigenvalues (the double integrator of the arm plus an
    integrator in a weight) eigenvectors are ill-determined, singular
    vectors are not.
    """
    n = A.shape[0]
    if side == "right":
        pencil = np.hstack([A - lam * np.eye(n), M])
        U, s, _ = np.linalg.svd(pencil)
        return U[:, -1] if s[-1] <= _PBH_TOL * scale else None
    pencil = np.vstack([A - lam * np.eye(n), M])
    _, s, Vh = np.linalg.svd(pencil)
    return Vh[-1].conj() if s[-1] <= _PBH_TOL * scale else None


def _mode_states(vec, T, labels, left):
    """State names where a PBH direction is large (caller's coordinates)."""
    v = (vec / T) if left else (vec * T)
    mag = np.abs(v)
    if mag.max() == 0:
        return []
    idx = np.flatnonzero(mag >= 0.1 * mag.max())
    return [labels[i] for i in idx[:6]]


def _check_sizes(Pl, P, nmeas, ncon):
    n, m1, m2, p1, p2 = Pl.sizes
    if p1 < m2:
        raise AssumptionError(
            "A2", f"P has {p1} penalised outputs z but {m2} controls u: D12 "
            f"({p1}x{m2}) cannot have full column rank. Every control needs "
            "its own penalty: add a weighted copy of each control to z "
            "(a weight W_u on u, W_a on the alarm a).")
    if m1 < p2:
        raise AssumptionError(
            "A2", f"P has {m1} exogenous inputs w but {p2} measurements y: "
            f"D21 ({p2}x{m1}) cannot have full row rank. Every measurement "
            "needs its own noise: add a noise input with a weight W_n on "
            "each measurement.")


def _check_d12_d21(Pl, P):
    n, m1, m2, p1, p2 = Pl.sizes
    u_names = _labels(P.input_labels, m1, m1 + m2, "u")
    y_names = _labels(P.output_labels, p1, p1 + p2, "y")
    s12 = np.linalg.svd(Pl.D12, compute_uv=False)
    if s12[0] == 0 or s12[-1] <= _RANK_TOL * s12[0]:
        zero = [u_names[j] for j in range(m2) if not np.any(Pl.D12[:, j])]
        which = (f"the control input(s) {_quote(zero)} of P have no direct "
                 "penalty in z at all" if zero else
                 f"the penalties on the controls are linearly dependent "
                 f"(singular values of D12: {np.array2string(s12, precision=3)})")
        raise AssumptionError(
            "A2", f"D12 does not have full column rank: {which}. Every "
            "control signal needs a nonzero penalty at high frequency (a "
            "biproper weight, not one that rolls off). In a 4DOF design the "
            "alarm signal a is a control signal too and must be penalised at "
            "all frequencies: add a weight W_a on a (or W_u on u) whose "
            "high-frequency gain is nonzero.")
    s21 = np.linalg.svd(Pl.D21, compute_uv=False)
    if s21[0] == 0 or s21[-1] <= _RANK_TOL * s21[0]:
        zero = [y_names[i] for i in range(p2) if not np.any(Pl.D21[i, :])]
        which = (f"the measurement(s) {_quote(zero)} of P are not corrupted "
                 "directly by any exogenous input" if zero else
                 f"the noise on the measurements is linearly dependent "
                 f"(singular values of D21: {np.array2string(s21, precision=3)})")
        raise AssumptionError(
            "A2", f"D21 does not have full row rank: {which}. Every "
            "measurement needs noise at all frequencies: add a noise input "
            "with a weight W_n (a constant is fine, e.g. 0.01) on each "
            "measurement. The reference r counts as a measurement and is "
            "its own exogenous input.")


def _check_assumptions(Pl, Pn, T, P):
    """A1, A3, A4 on the normalized, balanced plant Pn (T: its state scaling).

    All four assumptions are invariant under the normalization, so they are
    checked where the numbers are best scaled.
    """
    n, m1, m2, p1, p2 = Pn.sizes
    if n == 0:
        return
    labels = _labels(P.state_labels, 0, n, "x")
    A = Pn.A
    scale = max(1.0, np.linalg.norm(np.block([[A, Pn.B1, Pn.B2],
                                              [Pn.C1, Pn.D11, Pn.D12],
                                              [Pn.C2, Pn.D21, Pn.D22]]), 1))
    lam = np.linalg.eigvals(A)
    axis = _near_axis(lam, scale)
    candidates = np.flatnonzero((lam.real > 0) | axis)

    # A1: PBH tests on the eigenvalues that are unstable or on the axis.
    for name, M, side in (("stabilizable", Pn.B2, "right"),
                          ("detectable", Pn.C2, "left")):
        for i in candidates:
            vec = _pbh_defect(A, M, lam[i], scale, side)
            if vec is None:
                continue
            where = _mode_states(vec, T, labels, left=(side == "right"))
            mode = _format_s(lam[i], on_axis=axis[i])
            if name == "stabilizable":
                what = (f"(A, B2) is not stabilizable: the mode at {mode} "
                        "cannot be moved by the controls u")
                fix = ("a weight has a pole on the imaginary axis (an "
                       "integrator 1/s?) whose state the controls cannot "
                       "move: one on an exogenous input (W_f, W_n, a "
                       "disturbance model), or one on a penalised output "
                       "(W_c, W_d) that u cannot drive independently of the "
                       "plant. Move the pole slightly into the left half "
                       "plane, e.g. 1/s -> 1/(s + 1e-4)" if axis[i] else
                       "check that the controls reach the unstable part of "
                       "the plant (B2 of the interconnection)")
            else:
                what = (f"(C2, A) is not detectable: the mode at {mode} is "
                        "not seen by the measurements y")
                fix = ("a weight on a penalised output (W_c, W_d) has a pole "
                       "on the imaginary axis (an integrator 1/s?) and its "
                       "state is invisible to the controller: move the pole "
                       "slightly into the left half plane, e.g. "
                       "1/s -> 1/(s + 1e-4)" if axis[i] else
                       "check that the measurements see the unstable part "
                       "of the plant (C2 of the interconnection)")
            states = (f" It involves the state(s) {_quote(where)}."
                      if where else "")
            raise AssumptionError("A1", f"{what}.{states} Usual fix: {fix}.")

    # A3: the zeros of (A, B2, C1, D12). With D12 = [0; I] they are the
    # unobservable modes of (A - B2 C1[last m2 rows], C1[first p1-m2 rows]).
    Az = A - Pn.B2 @ Pn.C1[p1 - m2:]
    zeros3 = _uncontrollable_eigenvalues(Az.T, Pn.C1[:p1 - m2].T, scale)
    # A4: the zeros of (A, B1, C2, D21); with D21 = [0, I] they are the
    # uncontrollable modes of (A - B1[last p2 cols] C2, B1[first m1-p2 cols]).
    Aw = A - Pn.B1[:, m1 - p2:] @ Pn.C2
    zeros4 = _uncontrollable_eigenvalues(Aw, Pn.B1[:, :m1 - p2], scale)
    for name, zeros, pencil, fix in (
            ("A3", zeros3, "[A - jwI, B2; C1, D12] (from the controls u to the "
             "penalised outputs z)",
             "a weight has a pole or zero on the imaginary axis (an integrator "
             "1/s, or a weight on u or a that is zero at s = 0?): move it "
             "slightly into the left half plane, e.g. s -> s + 1e-4"),
            ("A4", zeros4, "[A - jwI, B1; C2, D21] (from the exogenous inputs w "
             "to the measurements y)",
             "a weight has a pole or zero on the imaginary axis (an integrator "
             "1/s in a disturbance or noise model, or a noise weight that is "
             "zero at s = 0?): move it slightly into the left half plane, "
             "e.g. s -> s + 1e-4")):
        bad = zeros[_near_axis(zeros, scale)] if zeros.size else zeros
        if bad.size:
            where = ", ".join(_format_s(z, on_axis=True) for z in bad[:4])
            raise AssumptionError(
                name, f"the pencil {pencil} loses rank on the imaginary axis: "
                f"invariant zero(s) at {where}. Usual fix: {fix}.")


def _balance(A, B, C):
    """Diagonal state scaling T (powers of 2) balancing [A, B; C, 0].

    Row i and column i of the state part are scaled by 1/T[i] and T[i] until
    the norms of row i of [A, B] and of column i of [A; C] (diagonal
    excluded) are about equal, as SLICOT tb01id does. Powers of 2 keep the
    scaling exact in floating point.
    """
    n = A.shape[0]
    T = np.ones(n)
    if n == 0:
        return T
    A = np.abs(A) * (1 - np.eye(n))
    B, C = np.abs(B), np.abs(C)
    for _ in range(60):
        changed = False
        for i in range(n):
            # column i of T^-1 A T and C T, row i of T^-1 A T and T^-1 B
            c = np.sum(A[:, i] * T[i] / T) + np.sum(C[:, i]) * T[i]
            r = np.sum(A[i, :] * T / T[i]) + np.sum(B[i, :]) / T[i]
            if c == 0 or r == 0:
                continue
            f = 2.0 ** np.round(0.5 * np.log2(r / c))
            if f != 1 and (c * f + r / f) < 0.95 * (c + r):
                T[i] *= f
                changed = True
        if not changed:
            break
    return T


@dataclass(frozen=True)
class _Normalized:
    """The plant in the coordinates of the Riccati formulas, and the way back.

    ``u = Ru @ u_n``, ``y_n = Ly @ y``, ``x = T * x_n`` (T diagonal); z and w
    are rotated orthogonally, which changes no norm.
    """

    plant: _Plant
    Ru: np.ndarray
    Ly: np.ndarray
    T: np.ndarray
    D22: np.ndarray
    parrott: float


def _normalize(Pl: _Plant) -> _Normalized:
    n, m1, m2, p1, p2 = Pl.sizes
    # D12 = U [S; 0] V': rotate z so that D12's range comes last, scale u.
    U, s, Vt = np.linalg.svd(Pl.D12, full_matrices=True)
    Theta = np.vstack([U[:, m2:].T, U[:, :m2].T])
    Ru = Vt.T / s
    # D21 = U [S, 0] V': rotate w so that D21's row space comes last, scale y.
    U2, s2, Vt2 = np.linalg.svd(Pl.D21, full_matrices=True)
    PhiT = np.hstack([Vt2[p2:].T, Vt2[:p2].T])       # w = PhiT @ w_n
    Ly = (U2 / s2).T
    B1 = Pl.B1 @ PhiT
    B2 = Pl.B2 @ Ru
    C1 = Theta @ Pl.C1
    C2 = Ly @ Pl.C2
    D11 = Theta @ Pl.D11 @ PhiT
    D12 = np.vstack([np.zeros((p1 - m2, m2)), np.eye(m2)])
    D21 = np.hstack([np.zeros((p2, m1 - p2)), np.eye(p2)])
    T = _balance(Pl.A, np.hstack([B1, B2]), np.vstack([C1, C2]))
    A = Pl.A * T[None, :] / T[:, None]
    B1, B2 = B1 / T[:, None], B2 / T[:, None]
    C1, C2 = C1 * T[None, :], C2 * T[None, :]
    # Parrott: the rows of D11 that u cannot reach and the columns that y
    # cannot see set a floor under any achievable gamma.
    top, left = D11[:p1 - m2, :], D11[:, :m1 - p2]
    parrott = max(np.linalg.norm(top, 2) if top.size else 0.0,
                  np.linalg.norm(left, 2) if left.size else 0.0)
    plant = _Plant(A, B1, B2, C1, C2, D11, D12, D21, np.zeros((p2, m2)))
    return _Normalized(plant, Ru, Ly, T, Pl.D22.copy(), float(parrott))


def _pointwise_parrott(Pl: _Plant, npoints=40):
    """Frequency-wise Parrott bound of the normalized plant, on a grid.

    For any stabilizing K the closed loop at s = jw is
    P11 + P12 Q P21 with the constant matrix Q = K (I - P22 K)^-1 (jw), and
    no matrix Q makes it smaller than the part of P11 outside the range of
    P12 and the row space of P21 (Parrott's theorem). So
    gamma_opt >= max_w max(sigma(U12perp' P11), sigma(P11 V21perp)).
    It is only used as a first guess for the bracket: near a pole of P on
    the imaginary axis the difference is computed with cancellation.
    """
    n, m1, m2, p1, p2 = Pl.sizes
    if n == 0:
        return 0.0
    lam = np.abs(np.linalg.eigvals(Pl.A))
    lam = lam[lam > 0]
    lo, hi = (lam.min(), lam.max()) if lam.size else (1.0, 1.0)
    omega = np.logspace(np.log10(lo) - 1, np.log10(hi) + 1, npoints)
    B = np.hstack([Pl.B1, Pl.B2])
    C = np.vstack([Pl.C1, Pl.C2])
    D = np.block([[Pl.D11, Pl.D12], [Pl.D21, Pl.D22]])
    G = ExactResponse(*balance_states((Pl.A, B, C, D)))(omega)
    # a grid point on a pole (response inf) gives no bound: skipped
    G = G[np.all(np.isfinite(G), axis=(1, 2))]
    G11, G12, G21 = G[:, :p1, :m1], G[:, :p1, m1:], G[:, p1:, :m1]
    U, s, _ = np.linalg.svd(G12)                    # all frequencies at once
    _, s2, Vh = np.linalg.svd(G21)
    r = np.sum(s > _RANK_TOL * np.maximum(s[:, :1], 1.0), axis=1)
    r2 = np.sum(s2 > _RANK_TOL * np.maximum(s2[:, :1], 1.0), axis=1)
    best = 0.0
    for rank, rank2 in set(zip(r.tolist(), r2.tolist())):   # usually one pair
        at = (r == rank) & (r2 == rank2)
        top = U[at][:, :, rank:].conj().transpose(0, 2, 1) @ G11[at]
        left = G11[at] @ Vh[at][:, rank2:].conj().transpose(0, 2, 1)
        for M in (top, left):
            best = max(best, float(np.max(_norms2(M), initial=0.0)))
    return best


# ---------------------------------------------------------------------------
# Riccati equations through the Hamiltonian
# ---------------------------------------------------------------------------

def _x_hamiltonian(A, B, C1, D1, gamma, m1, terms=False):
    """Hamiltonian of the X Riccati equation in its general form (ZDG 17.1).

    H = [A 0; -C1'C1 -A'] - [B; -C1'D1] R^-1 [D1'C1, B'] with
    R = D1'D1 - diag(gamma^2 I_m1, 0), B = [B1, B2], D1 = [D11, D12].
    With m1 = 0 (no w) this is the Hamiltonian of the H2 / LQR equation.
    The filter (Y) Hamiltonian is this one for the dual data.
    With ``terms=True`` also returns the sizes of the terms that build its
    blocks (``_Terms``), the scale of the acceptance tests.
    """
    R = D1.T @ D1
    R[:m1, :m1] -= gamma ** 2 * np.eye(m1)
    DC = D1.T @ C1
    S = np.linalg.solve(R, np.hstack([DC, B.T]))   # R^-1 [D1'C1, B']
    n = A.shape[0]
    Ah = A - B @ S[:, :n]
    H = np.block([[Ah, -B @ S[:, n:]],
                  [-C1.T @ C1 + C1.T @ D1 @ S[:, :n], -Ah.T]])
    if not terms:
        return H
    # ||R^-1|| (Frobenius, a bound on the 2-norm) from the small R; the
    # Frobenius norms of the factors bound those of the products
    rinv = np.linalg.norm(np.linalg.inv(R)) if R.size else 0.0
    fro = np.linalg.norm
    return H, _Terms(a=float(fro(A) + fro(B) * rinv * fro(DC)),
                     g=float(fro(B) ** 2 * rinv),
                     q=float(fro(C1) ** 2 + fro(DC) ** 2 * rinv))


@dataclass(frozen=True)
class _Terms:
    """Sizes of the terms that build the blocks of a Hamiltonian.

    ``H = [A_h, -G; -Q, -A_h']`` is assembled from products that can
    cancel: with noise entering only through the measurements
    (``D21 = I``), ``Q = B1 B1' - B1 D21' D21 B1'`` of the filter equation
    is zero in exact arithmetic, so Y = 0 when A is stable. Rounding errors
    are relative to the terms, not to their difference, and a test scaled
    by ``||Q||`` or ``||X||`` alone is decided by rounding. These sizes do
    not vanish with the solution; every acceptance test of ``_riccati`` is
    relative to them.
    """

    a: float        # size of the terms of A_h
    g: float        # size of the terms of G
    q: float        # size of the terms of Q

    @staticmethod
    def of(H):
        """Sizes read off the blocks of H (when the terms are not known)."""
        n = H.shape[0] // 2
        fro = np.linalg.norm
        return _Terms(float(fro(H[:n, :n])), float(fro(H[:n, n:])),
                      float(fro(H[n:, :n])))

    def residual_scale(self, xnorm):
        """How large the terms of A'X + XA - XGX + Q are for this ||X||."""
        return self.q + 2 * self.a * xnorm + self.g * xnorm ** 2

    def x_scale(self):
        """The size of solution the data can produce: the positive root of
        g x^2 + 2 a x - q = 0, the scalar equation with these sizes (about
        q / 2a when G is small, sqrt(q / g) when A is). Zero only if every
        term of Q is zero."""
        if self.q == 0:
            return 0.0
        return self.q / (self.a + np.sqrt(self.a ** 2 + self.g * self.q))


@dataclass(frozen=True)
class _Ric:
    X: np.ndarray | None
    test: str | None
    detail: str
    rcond: float = 1.0      # reciprocal condition of X1 in X = X2 X1^-1


def _riccati_residual(A, G, Q, X, terms=None):
    """Residual of A'X + XA - XGX + Q = 0 and its size relative to the terms.

    The denominator is the size the terms can have for this ||X||,
    including the terms that cancel in Q (``_Terms``), so the ratio is a
    normwise backward error that does not blow up when X and Q are zero in
    exact arithmetic: about how much, relatively, the data must change for
    X to be exact.
    """
    R = A.T @ X + X @ A - X @ G @ X + Q
    xn = np.linalg.norm(X, "fro")
    own = (np.linalg.norm(Q, "fro") + 2 * np.linalg.norm(A, "fro") * xn
           + np.linalg.norm(G, "fro") * xn ** 2)
    scale = max(own, terms.residual_scale(xn)) if terms is not None else own
    return R, float(np.linalg.norm(R, "fro") / max(scale, np.finfo(float).tiny))


def _newton_refine(A, G, Q, X, rel, terms=None):
    """Newton (Kleinman) steps on the Riccati equation, starting from X.

    Each step solves the Lyapunov equation Ac' N + N Ac = -R(X) with
    Ac = A - G X and sets X <- X + N; then R(X + N) = -N G N, so the error
    is squared at each step (quadratic convergence) as long as Ac stays
    stable. G may be indefinite (H-infinity), which only costs the global
    monotonicity that the LQR case (G >= 0) has. Returns the X with the
    smallest residual found and that residual.
    """
    best, best_rel = X, rel
    R = _riccati_residual(A, G, Q, X, terms)[0]
    for _ in range(_NEWTON_STEPS):
        Ac = A - G @ X
        if not np.max(np.linalg.eigvals(Ac).real) < 0:
            break                # Newton is only defined from a stabilizing X
        try:
            N = scipy.linalg.solve_continuous_lyapunov(Ac.T, -R)
        except (np.linalg.LinAlgError, ValueError):
            break
        X = X + (N + N.T) / 2
        R, rel = _riccati_residual(A, G, Q, X, terms)
        if not rel < best_rel:
            break                # stagnation at the accuracy of the solver
        best, best_rel = X, rel
        if rel <= _EPS:
            break
    return best, best_rel


def _unpaired(eigs):
    """Index of an eigenvalue of a Hamiltonian that is its own partner.

    s is unpaired when every other eigenvalue is farther from -conj(s) than
    s itself (distance 2 |Re s|): numerically it lies on the imaginary axis.
    Returns the unpaired eigenvalue closest to the axis, or None.
    """
    eigs = np.asarray(eigs, complex)
    mirror = -eigs.conj()
    dist = np.abs(eigs[None, :] - mirror[:, None])   # dist[i, j] = |s_j + conj(s_i)|
    np.fill_diagonal(dist, np.inf)
    bad = np.flatnonzero(dist.min(axis=1) > 2 * np.abs(eigs.real))
    if bad.size == 0:
        return None
    return int(bad[np.argmin(np.abs(eigs[bad].real))])


def _riccati(H, name="X", terms=None) -> _Ric:
    """Stabilizing solution of the Riccati equation with Hamiltonian H.

    With H = [A, -G; -Q, -A'] the equation is A'X + XA - XGX + Q = 0, and
    [I; X] must span the stable invariant subspace of H. ``name`` is the
    solution's name in the messages (``'X'`` control, ``'Y'`` filter);
    ``terms`` the sizes of the terms that built H (``_Terms``; read off H
    when not given): every test below is relative to them, so that a
    solution that is zero in exact arithmetic passes. The tests, in the
    order in which they can fail:

    1. ``imaginary_axis``: H has no eigenvalue on the imaginary axis, so the
       stable subspace has dimension n; an eigenvalue counts as on the axis
       if its real part is at rounding level, or if it has no partner
       -conj(s) (see ``_unpaired``);
    2. ``complementarity``: that subspace [X1; X2] has X1 invertible (the
       subspace is complementary to [0; I]) and well conditioned;
    3. ``symmetry``: X = X2 X1^-1 is symmetric, as every true solution is,
       and it solves the Riccati equation (small relative residual) with
       A - G X stable. A computed subspace is only accurate to about
       eps * ||H|| / (gap between the stable and the unstable eigenvalues),
       which for weights whose corners span many decades can be 1e-4: then
       X is refined by Newton's method on the Riccati equation itself, and
       the test fails only if the refined X still does not solve it (or is
       not stabilizing). The stabilizing solution is unique, so an X that
       solves the equation and makes A - G X stable is that solution, however
       inaccurate the subspace it started from;
    4. ``positive_semidefinite``: X >= 0, to ``_PSD_TOL`` times the larger
       of ||X|| and the size of solution the data can produce
       (``_Terms.x_scale``): an X that is zero in exact arithmetic comes
       out with eigenvalues of +-1e-16 and must pass.
    """
    n = H.shape[0] // 2
    if n == 0:
        return _Ric(np.zeros((0, 0)), None, "no states")
    terms = _Terms.of(H) if terms is None else terms
    xs = terms.x_scale()
    # No balancing of H here: the states were already balanced by a
    # diagonal similarity of the plant (_normalize), which is a symplectic
    # scaling of H that keeps X as it is. Balancing H once more (the
    # symplectic balancing of scipy's solve_continuous_are) weighs in the
    # blocks G and Q, whose scales have nothing to do with those of X: with
    # time constants over ten decades (a D-scale of DK-iteration) it made
    # X1 ill conditioned (cond 1e10, X asymmetric by 1e-4) and turned a
    # real pair +-0.01 into a complex pair next to the axis, so that a
    # feasible gamma looked infeasible.
    hnorm = np.linalg.norm(H, 1)
    try:
        Tq, Z, sdim = scipy.linalg.schur(H, output="real", sort="lhp")
    except np.linalg.LinAlgError:
        # LAPACK found that reordering moved an eigenvalue across the axis:
        # it is on the axis to working precision.
        Tq, Z, sdim = scipy.linalg.schur(H, output="real")[0], None, -1
    eigs = scipy.linalg.eigvals(Tq)
    margin = np.min(np.abs(eigs.real))
    if margin <= _HAM_AXIS_TOL * hnorm or sdim != n:
        k = int(np.argmin(np.abs(eigs.real)))
        count = ("" if sdim == n or margin <= _HAM_AXIS_TOL * hnorm else
                 f"; {max(sdim, 0)} eigenvalues were ordered as stable, not "
                 f"{n}")
        return _Ric(None, "imaginary_axis",
                    f"the Hamiltonian has an eigenvalue at {_format_s(eigs[k])} "
                    f"(|Re| = {margin:.2g}, ||H|| = {hnorm:.2g}{count}): no "
                    "stabilizing solution")
    # The eigenvalues of a Hamiltonian come in pairs s, -conj(s); a simple
    # eigenvalue on the axis is its own partner. Rounding moves it off the
    # axis by eps * ||H|| * (its condition number), which can be far more
    # than the tolerance above, and it is then miscounted as stable or
    # unstable. It shows itself by having no partner: no other eigenvalue
    # is as close to -conj(s) as s itself is.
    k = _unpaired(eigs)
    if k is not None:
        return _Ric(None, "imaginary_axis",
                    f"the Hamiltonian has an eigenvalue at {_format_s(eigs[k])} "
                    "with no partner -conj(s) among the other eigenvalues: it "
                    "is on the imaginary axis up to rounding (|Re| = "
                    f"{abs(eigs[k].real):.2g}, ||H|| = {hnorm:.2g}): no "
                    "stabilizing solution")
    X1, X2 = Z[:n, :n], Z[n:, :n]
    rc = 1.0 / np.linalg.cond(X1, 1)
    if not rc > _COMPLEMENT_TOL:
        return _Ric(None, "complementarity",
                    f"{name}1 of the stable subspace is singular (rcond "
                    f"{rc:.2g}): {name} is infinite", rc)
    A, G, Q = H[:n, :n], -H[:n, n:], -H[n:, :n]
    G, Q = (G + G.T) / 2, (Q + Q.T) / 2
    if not np.any(Q):
        # Q = 0 exactly: X = 0 solves the equation, and it is the
        # stabilizing solution because A is stable (the stable subspace of
        # H = [A, -G; 0, -A'] is then [I; 0]); take it exactly rather than
        # from a rounded subspace
        X = np.zeros((n, n))
        if np.max(np.linalg.eigvals(A).real) < 0:
            return _Ric(X, None, f"Q = 0 and A stable: {name} = 0 exactly", rc)
    X = np.linalg.solve(X1.T, X2.T).T
    size = max(np.linalg.norm(X, 1), xs, np.finfo(float).tiny)
    asym = np.linalg.norm(X - X.T, 1) / size
    X = (X + X.T) / 2
    rel = _riccati_residual(A, G, Q, X, terms)[1]
    refined = ""
    if asym > _SYMMETRY_TOL or rel > _RESIDUAL_TOL:
        rel0 = rel
        X, rel = _newton_refine(A, G, Q, X, rel, terms)
        refined = (f"; {name}2 {name}1^-1 had asymmetry {asym:.2g} and "
                   f"residual {rel0:.2g}, Newton refinement reached {rel:.2g}")
    stable = n == 0 or np.max(np.linalg.eigvals(A - G @ X).real) < 0
    if not (rel <= _RESIDUAL_TOL and stable):
        why = (f"relative Riccati residual {rel:.2g} > {_RESIDUAL_TOL:g}"
               if rel > _RESIDUAL_TOL else f"A - G {name} is not stable")
        return _Ric(None, "symmetry",
                    f"{name} = {name}2 {name}1^-1 is not a reliable solution "
                    f"({why}; ||{name} - {name}'|| / ||{name}|| = {asym:.2g} "
                    f"before symmetrizing{refined})", rc)
    xnorm = np.linalg.norm(X, 1)
    lmin = np.linalg.eigvalsh(X).min()
    floor = _PSD_TOL * max(xnorm, xs)
    if lmin < -floor:
        return _Ric(None, "positive_semidefinite",
                    f"{name} has a negative eigenvalue {lmin:.3g} (||{name}|| "
                    f"= {xnorm:.3g}, tolerance {floor:.2g} from the size "
                    f"{max(xnorm, xs):.3g} the data give {name}): {name} is "
                    "not positive semidefinite", rc)
    return _Ric(X, None, f"||{name}|| = {xnorm:.3g}, smallest eigenvalue "
                         f"{lmin:.3g}, residual {rel:.2g}{refined}", rc)


def _hamiltonians(Pl: _Plant, gamma, terms=False):
    """(H_X, H_Y) of the general H-infinity Riccati equations at gamma;
    with ``terms=True`` ((H_X, terms), (H_Y, terms))."""
    n, m1, m2, p1, p2 = Pl.sizes
    Hx = _x_hamiltonian(Pl.A, np.hstack([Pl.B1, Pl.B2]), Pl.C1,
                        np.hstack([Pl.D11, Pl.D12]), gamma, m1, terms)
    Hy = _x_hamiltonian(Pl.A.T, np.vstack([Pl.C1, Pl.C2]).T, Pl.B1.T,
                        np.vstack([Pl.D11, Pl.D21]).T, gamma, p1, terms)
    return Hx, Hy


@dataclass(frozen=True)
class _Solution:
    gamma: float
    X: np.ndarray
    Y: np.ndarray
    rcond: tuple = (1.0, 1.0)     # of X1 and Y1 in X = X2 X1^-1, Y = Y2 Y1^-1


def _spectral_radius(X, Y):
    """rho(XY) for symmetric positive semidefinite X and Y.

    XY has the eigenvalues of the symmetric X^1/2 Y X^1/2, which a
    symmetric eigensolver gets to full normwise accuracy; the eigenvalues
    of the product itself can come out complex and inaccurate when X or
    Y is ill conditioned. (Rounding-level negative eigenvalues of X, which
    the PSD test accepted, are set to zero in X^1/2.)
    """
    if not X.size:
        return 0.0
    lam, V = np.linalg.eigh(X)
    half = (V * np.sqrt(np.maximum(lam, 0.0))) @ V.T
    return float(max(np.linalg.eigvalsh(half @ Y @ half).max(), 0.0))


def _feasibility(Pn: _Normalized, gamma):
    """Run the feasibility tests at gamma: (stage, test, detail, solution)."""
    if not gamma > Pn.parrott:
        return ("D11", "parrott",
                f"gamma = {gamma:.6g} is not above the Parrott bound "
                f"{Pn.parrott:.6g} of D11", None)
    (Hx, tx), (Hy, ty) = _hamiltonians(Pn.plant, gamma, terms=True)
    rx = _riccati(Hx, "X", tx)
    if rx.X is None:
        return "X", rx.test, "control Riccati: " + rx.detail, None
    ry = _riccati(Hy, "Y", ty)
    if ry.X is None:
        return "Y", ry.test, "filter Riccati: " + ry.detail, None
    X, Y = rx.X, ry.X
    rho = _spectral_radius(X, Y)
    if not rho < gamma ** 2:
        return ("coupling", "spectral_radius",
                f"rho(XY) = {rho:.6g} is not below gamma^2 = {gamma ** 2:.6g}",
                None)
    return (None, None,
            f"all tests pass: rho(XY) / gamma^2 = {rho / gamma ** 2:.4f}",
            _Solution(gamma, X, Y, (rx.rcond, ry.rcond)))


def _second_opinion(Pn: _Normalized):
    """The normalized plant in other state coordinates, and the way back.

    The states are put in reverse order and rescaled by factors between 1
    and 2 that are not powers of 2, x = S x_new. Nothing changes in exact
    arithmetic (X_new = S' X S, Y_new = S^-1 Y S^-T), but every rounding
    error does: a test that rounding decided fails here only by chance.
    Returns (plant in new coordinates, function mapping a solution back).
    """
    N = Pn.plant
    n = N.A.shape[0]
    t = 1.0 + np.arange(n) / (n + np.pi)          # 1 <= t < 2, not 2^k
    order = np.arange(n)[::-1]
    S = np.eye(n)[:, order] * t[None, :]          # x = S x_new
    Si = (np.eye(n)[:, order] / t[None, :]).T      # S^-1
    plant = _Plant(Si @ N.A @ S, Si @ N.B1, Si @ N.B2, N.C1 @ S, N.C2 @ S,
                   N.D11, N.D12, N.D21, N.D22)
    other = _Normalized(plant, Pn.Ru, Pn.Ly, Pn.T, Pn.D22, Pn.parrott)

    def back(sol):
        X = Si.T @ sol.X @ Si
        Y = S @ sol.Y @ S.T
        return _Solution(sol.gamma, (X + X.T) / 2, (Y + Y.T) / 2, sol.rcond)
    return other, back


class _Search:
    """The feasibility tests of one hinfsyn call, with their record.

    Feasibility is monotone in gamma in exact arithmetic, but a test that
    rounding decides can flip anywhere, and one false 'infeasible' would
    make the bisection converge to it and report a false lower bound. So a
    gamma claimed infeasible (the lower end of the final bracket) is first
    tested once more in other state coordinates (``confirm``,
    ``_second_opinion``); it counts as shown infeasible only if both tests
    fail. (Confirming that one gamma is enough: every gamma below a gamma
    that is infeasible is infeasible too.)
    """

    def __init__(self, Pn: _Normalized, history: list):
        self.Pn, self.history = Pn, history
        self.failed = []             # gammas whose test failed once
        self.infeasible = []         # gammas shown infeasible (both tests)
        self.feasible = {}           # gamma -> _Solution
        self._other = None

    def test(self, gamma, phase):
        gamma = float(gamma)
        stage, test, detail, sol = _feasibility(self.Pn, gamma)
        self.history.append(GammaTrial(gamma, sol is not None, phase, stage,
                                       test, detail))
        if sol is not None:
            self.feasible[gamma] = sol
        elif stage == "D11":         # exact: no second opinion needed
            self.infeasible.append(gamma)
        else:
            self.failed.append(gamma)
        return sol

    def confirm(self, gamma):
        """Second opinion on a failed gamma: None if it fails again (it is
        then shown infeasible), else the solution found."""
        if gamma in self.infeasible:
            return None
        if self._other is None:
            self._other = _second_opinion(self.Pn)
        other, back = self._other
        stage, test, detail, sol = _feasibility(other, gamma)
        self.history.append(GammaTrial(
            gamma, sol is not None, "confirm", stage, test,
            "in reordered, rescaled states: " + detail))
        self.failed.remove(gamma)
        if sol is None:
            self.infeasible.append(gamma)
            return None
        sol = back(sol)
        self.feasible[gamma] = sol
        return sol

    def lower_bound(self, below=np.inf):
        """The largest gamma shown infeasible below ``below`` (or the
        Parrott bound, itself a proven lower bound)."""
        shown = [g for g in self.infeasible if g < below]
        return max(shown + [self.Pn.parrott])


# ---------------------------------------------------------------------------
# The central controller
# ---------------------------------------------------------------------------

def _central(Pl: _Plant, sol: _Solution):
    """Central controller of the normalized plant (ZDG Theorem 17.1, Q = 0).

    Returns (Ak, Bk, Ck, Dk) and the reciprocal condition of
    I - Y X / gamma^2.
    """
    n, m1, m2, p1, p2 = Pl.sizes
    g2 = sol.gamma ** 2
    X, Y = sol.X, sol.Y
    B = np.hstack([Pl.B1, Pl.B2])
    C = np.vstack([Pl.C1, Pl.C2])
    D1 = np.hstack([Pl.D11, Pl.D12])
    Dd = np.vstack([Pl.D11, Pl.D21])
    R = D1.T @ D1
    R[:m1, :m1] -= g2 * np.eye(m1)
    Rt = Dd @ Dd.T
    Rt[:p1, :p1] -= g2 * np.eye(p1)
    F = -np.linalg.solve(R, D1.T @ Pl.C1 + B.T @ X)
    L = -np.linalg.solve(Rt, Dd @ Pl.B1.T + C @ Y).T
    a, b = m1 - p2, p1 - m2          # sizes of the parts u and y cannot touch
    F12, F2 = F[a:m1], F[m1:]
    L12, L2 = L[:, b:p1], L[:, p1:]
    D1111, D1112 = Pl.D11[:b, :a], Pl.D11[:b, a:]
    D1121, D1122 = Pl.D11[b:, :a], Pl.D11[b:, a:]
    G1 = g2 * np.eye(b) - D1111 @ D1111.T
    G2 = g2 * np.eye(a) - D1111.T @ D1111
    D11h = -D1121 @ D1111.T @ np.linalg.solve(G1, D1112) - D1122
    D12h = np.linalg.cholesky(np.eye(m2) - D1121 @ np.linalg.solve(G2, D1121.T))
    D21h = np.linalg.cholesky(np.eye(p2) - D1112.T @ np.linalg.solve(G1, D1112)).T
    Zinv = np.eye(n) - Y @ X / g2
    rcond = 1.0 / np.linalg.cond(Zinv, 1) if n else 1.0
    B2h = np.linalg.solve(Zinv, Pl.B2 + L12) @ D12h
    C2h = -D21h @ (Pl.C2 + F12)
    B1h = -np.linalg.solve(Zinv, L2) + B2h @ np.linalg.solve(D12h, D11h)
    D21inv_C2h = np.linalg.solve(D21h, C2h)
    C1h = F2 + D11h @ D21inv_C2h
    Ah = Pl.A + B @ F + B1h @ D21inv_C2h
    return (Ah, B1h, C1h, D11h), rcond


def _to_caller(Kn, Pn: _Normalized):
    """Controller of the normalized plant -> controller of the caller's P.

    u = Ru u_n and y_n = Ly y give K0 = Ru K_n Ly for the plant without D22;
    the loop shift y0 = y - D22 u then gives K = K0 (I + D22 K0)^-1.
    """
    Ak, Bk, Ck, Dk = Kn
    Bk, Ck, Dk = Bk @ Pn.Ly, Pn.Ru @ Ck, Pn.Ru @ Dk @ Pn.Ly
    D22 = Pn.D22
    if np.any(D22):
        # the package's one well-posedness test (I + Dk D22 = I - (-Dk) D22);
        # an ill-posed candidate controller is not an error here: the
        # caller records the gamma level as failed and moves on
        try:
            check_well_posed(-Dk, D22, "hinfsyn: I + Dk D22")
        except WellPosednessError:
            return None
        Minv = np.linalg.inv(np.eye(Dk.shape[0]) + Dk @ D22)
        Ak = Ak - Bk @ D22 @ Minv @ Ck
        Bk = Bk - Bk @ D22 @ Minv @ Dk
        Ck = Minv @ Ck
        Dk = Minv @ Dk
    return Ak, Bk, Ck, Dk


def _closed_loop(P, Pl: _Plant, K):
    """Matrices of z = F_l(P, K) w, state [x; x_K], by the package's
    ``lower_lft``; None if the loop is not well posed (for a candidate
    controller that is a failed design level, not the caller's error)."""
    n, m1, m2, p1, p2 = Pl.sizes
    try:
        CL = lower_lft(P, control.StateSpace(*K), p2, m2)
    except WellPosednessError:
        return None
    return CL.A, CL.B, CL.C, CL.D


def _systems(P, Pl, K, CLm):
    n, m1, m2, p1, p2 = Pl.sizes
    y_names = _labels(P.output_labels, p1, p1 + p2, "y")
    u_names = _labels(P.input_labels, m1, m1 + m2, "u")
    w_names = _labels(P.input_labels, 0, m1, "w")
    z_names = _labels(P.output_labels, 0, p1, "z")
    Ksys = control.StateSpace(*K, inputs=y_names, outputs=u_names)
    CL = control.StateSpace(*CLm, inputs=w_names, outputs=z_names)
    return Ksys, CL


# ---------------------------------------------------------------------------
# Public functions
# ---------------------------------------------------------------------------

def _reject_complex(P):
    """A real plant is expected: complex matrices would be cast to their
    real part silently further down."""
    mats = ((P.A, P.B, P.C, P.D) if isinstance(P, control.StateSpace)
            else ())
    if any(np.iscomplexobj(M) and np.any(np.imag(M)) for M in mats):
        raise TypeError(
            f"Parameter P has complex matrices ({describe(P)}), but a real "
            "generalized plant is expected: H-infinity synthesis here is "
            "for real systems. Build P from real A, B, C, D.")


def _controllable_part(A, B, C, tol):
    """(A, B, C) restricted to the controllable subspace of (A, B), by the
    orthogonal staircase (``_staircase``)."""
    At, Q, done = _staircase(A, B, tol)
    Bt, Ct = Q.T @ B, C @ Q
    return At[:done, :done], Bt[:done], Ct[:, :done]


def _minimal_from_tf(Ptf, S):
    """A minimal realisation of the transfer function Ptf, from its
    entry-by-entry realisation S: the uncontrollable, then the
    unobservable part removed (orthogonal staircases). Returned only if
    its frequency response equals Ptf's at a few points; else S."""
    A, B, C, D = (np.asarray(M, float) for M in (S.A, S.B, S.C, S.D))
    if A.size == 0:
        return S
    tol = _PBH_TOL * max(1.0, np.linalg.norm(np.block([[A, B], [C, D]]), 1))
    A1, B1, C1 = _controllable_part(A, B, C, tol)
    A2, C2t, B2t = _controllable_part(A1.T, C1.T, B1.T, tol)
    M = control.StateSpace(A2.T, B2t.T, C2t.T, D)
    if M.nstates == S.nstates:
        return S
    poles = np.abs(np.linalg.eigvals(A))
    for w in (0.37, 1.9, 13.0, float(np.max(poles)) * 1.3 + 0.1):
        ref = Ptf(1j * w)
        got = M(1j * w)
        if not np.allclose(np.atleast_2d(got), np.atleast_2d(ref),
                           rtol=1e-8, atol=1e-10 * (1 + np.abs(ref).max())):
            return S
    return M


def _without_stable_hidden_modes(P):
    """P with its uncontrollable and unobservable modes removed, when all of
    them are stable; else P itself.

    A generalized plant built by stacking systems (or by ``control.append``
    and feedback by hand) duplicates their modes. The copies are modes that
    no input reaches or no output sees: the transfer function, and so the
    optimal gamma, does not depend on them, but the Riccati equations and
    the central controller do, and become ill-conditioned near the optimum
    (a stacked distillation column plant gave gamma 1.44 for an optimum of
    1.18). A removed mode is a closed-loop pole whatever the controller, so
    only stable ones may go: an unstable hidden mode stays, and assumption
    A1 then names it. The reduction is kept only if it reproduces P's
    frequency response (checked in :func:`_minimal_from_tf`).
    """
    if P.nstates == 0:
        return P
    M = _minimal_from_tf(P, P)
    if M.nstates == P.nstates:
        return P
    full = list(np.linalg.eigvals(np.asarray(P.A, float)))
    for lam in np.linalg.eigvals(np.asarray(M.A, float)):
        full.pop(int(np.argmin(np.abs(np.asarray(full) - lam))))
    removed = np.asarray(full)
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(np.asarray(P.A, float))))))
    if removed.size and np.max(removed.real) < -_HIDDEN_MODE_MARGIN * scale:
        return control.StateSpace(M.A, M.B, M.C, M.D, P.dt if P.dt else 0)
    return P


#: A hidden mode is removed only if it is this far (relative to the fastest
#: mode) inside the left half plane: one on or near the axis is not
#: "stable" in any sense a closed loop could rely on, so it stays and the
#: assumption check speaks about it.
_HIDDEN_MODE_MARGIN = 1e-8


def _prepare(P, nmeas, ncon):
    from_tf = isinstance(P, control.TransferFunction) and (
        P.ninputs > 1 or P.noutputs > 1)
    _reject_complex(P)
    Porig = P
    P = as_statespace(P, "P", allow_static=False)
    if P.noutputs < 2 or P.ninputs < 2:
        raise ValueError(
            f"Parameter P is {describe(P)}, but a generalized plant needs at "
            "least two outputs (the penalised outputs z, then the "
            "measurements y) and two inputs (the exogenous inputs w, then "
            "the controls u). Build P with fourdof_edu.sysic or "
            "control.augw from the plant and its weights.")
    # checked before the realisation work below (which keeps the inputs and
    # outputs and changes only the states)
    nmeas, ncon = check_partition(P, nmeas, ncon)
    if from_tf:
        # entry by entry, a pole shared by several entries is copied: the
        # copies are modes u cannot reach or y cannot see (assumption A1
        # would fail on a well-posed problem)
        P = _minimal_from_tf(Porig, P)
    else:
        P = _without_stable_hidden_modes(P)
    Pl = _partition(P, nmeas, ncon)
    _check_sizes(Pl, P, nmeas, ncon)
    _check_d12_d21(Pl, P)
    Pn = _normalize(Pl)
    try:
        _check_assumptions(Pl, Pn.plant, Pn.T, P)
    except AssumptionError as err:
        if not (from_tf and err.assumption == "A1"):
            raise
        # A MIMO transfer function is realised entry by entry: a pole shared
        # by several entries is copied, and the copies in the w columns are
        # modes that u cannot reach.
        raise AssumptionError("A1", str(err).split(": ", 1)[1] + (
            " Note: P was given as a MIMO transfer function, whose "
            "state-space realisation (entry by entry) is not minimal: a pole "
            "shared by several entries is copied, and an uncancelled common "
            "factor (such as s/s) stays as a mode; such copies are modes "
            "the controls cannot reach or the measurements cannot see. "
            "Build P in state space instead (fourdof_edu.sysic, "
            "control.ss).")) from None
    return P, Pl, Pn


def _to_caller_riccati(Pn, X, Y):
    T = Pn.T
    return X / T[:, None] / T[None, :], Y * T[:, None] * T[None, :]


def _check_hinfsyn_args(tol, gmin, gmax):
    """hinfsyn's scalar arguments, checked before any work (as SciPy's
    ``_are_validate_args``): returns ``tol, gmin, gmax`` as floats or None."""
    tol = as_positive_float(tol, "tol")
    if not _TOL_FLOOR <= tol < 1:
        raise ValueError(
            f"Parameter tol is {tol!r} but should satisfy {_TOL_FLOOR:g} <= "
            "tol < 1: it is the relative width of the final bracket on the "
            "optimal gamma. Closer to the optimum the Riccati tests are "
            "decided by rounding and the central controller is ill "
            "conditioned, so a finer tol cannot give a better controller. "
            "Use e.g. tol=1e-3 (the default) or tol=1e-5; below "
            f"{_VERIFY_TOL:g} the achieved gamma is limited by the "
            "verification's own resolution, not by tol.")
    if gmin is not None:
        gmin = as_positive_float(gmin, "gmin")
    if gmax is not None:
        gmax = as_positive_float(gmax, "gmax")
    # gmin == gmax is allowed: that one gamma is tested (feasible: done at
    # gmin; infeasible: the gmax error)
    check_ordered(gmin, gmax)
    return tol, gmin, gmax


def hinfsyn(P, nmeas, ncon, gmin=None, gmax=None, tol=1e-3) -> HinfResult:
    """H-infinity (sub)optimal controller by Riccati gamma-iteration.

    Finds, by bisection on gamma, the smallest gamma (to a relative
    accuracy ``tol``) for which the Riccati tests say a stabilizing
    controller ``u = K y`` with ``||F_l(P, K)||_inf < gamma`` exists, builds
    the central controller at the lowest level at or above it whose
    controller verifies, and returns it with the norm it achieves.

    Parameters
    ----------
    P : control.StateSpace or control.TransferFunction
        The generalized plant, continuous time (a MIMO transfer function is
        realised minimally first). The last ``nmeas`` outputs
        are the measurements y and the last ``ncon`` inputs the controls u
        (mu-Tools convention); the other inputs are w, the other outputs z.
    nmeas : int
        Number of measurements (controller inputs).
    ncon : int
        Number of controls (controller outputs).
    gmin, gmax : float, optional
        Bounds of the gamma search. ``gmax`` must be feasible (else
        ``ValueError``); if ``gmin`` is feasible the controller is designed
        at ``gmin`` (the optimum is then at or below ``gmin``). Without
        them a lower bound comes from ``D11`` (Parrott) and an upper bound
        is found by doubling.
    tol : float, optional
        Relative width of the final bracket on the optimum,
        ``1e-10 <= tol < 1``: ``gamma_riccati <= gamma_lower * (1 + tol)``
        (unless the bracket search stopped at ``gmin``). Below about
        ``1e-5`` the achieved ``gamma`` is limited by the verification's
        resolution (``gap`` about 1e-5 at worst), not by ``tol``; where
        rounding decides the Riccati tests over a band wider than ``tol``
        the bisection stops refining and steps down instead, so the number
        of trials stays bounded. Note: mu-Tools' ``tol`` is absolute.

    Returns
    -------
    HinfResult
        ``K, CL, gamma`` (the verified achieved norm), ``X, Y, hamx, hamy,
        history``, ``gamma_lower``, ``gamma_design``, ``gamma_riccati``,
        ``rcond``; it unpacks as ``K, CL, gamma, rcond``.

    Raises
    ------
    AssumptionError
        If A1 to A4 of thesis section 4.3.2 fail (names the assumption and
        the fix), or the sizes cannot satisfy them.
    ValueError
        If ``gmax`` is infeasible or no gamma up to a cap is feasible, or
        for bad arguments (checked before any computation).
    SynthesisError
        If no controller could be verified (closed loop stable,
        ``hinfnorm(CL) <= gamma_design * (1 + max(tol, 1e-5))``, and the
        frequency-domain check of ``F_l(P, K)`` agrees).

    Notes
    -----
    The Riccati equations and the central controller are the general ones
    of Glover and Doyle (1988) in the form of Zhou, Doyle and Glover,
    "Robust and Optimal Control" (1996), Theorem 17.1; D22 is removed by
    loop shifting (section 17.2). For ``D11 = D12' C1 = 0``,
    ``B1 D21' = 0`` the equations reduce to those of thesis section 4.3.2.

    The design levels tried are ``gamma_riccati * (1 + b)`` for
    ``b = 0, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 0.1, ...``; ``backoff`` of the
    result is the ``b`` used. The achieved norm is at least the optimum,
    so ``gamma_lower < gamma`` always; a lower-bound claim that a verified
    controller contradicts is dropped, and the bisection is run again
    below the achieved norm.

    Examples
    --------
    An unstable first-order plant ``G = 1/(s - 1)`` with a penalty on the
    tracking error and on the control (mixed sensitivity, static weights);
    the optimal gamma is ``sqrt(5)``:

    >>> import control
    >>> from fourdof_edu.hinf import hinfsyn
    >>> # states x; inputs [w, u]; outputs [z1 = y, z2 = u, y = x + w]
    >>> P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
    ...                [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    >>> res = hinfsyn(P, nmeas=1, ncon=1)
    >>> bool(res.gamma_lower < 5 ** 0.5 < res.gamma <= res.gamma_lower * 1.001)
    True
    >>> bool(max(res.CL.poles().real) < 0)
    True
    >>> K, CL, gam, rcond = res          # as python-control's hinfsyn
    >>> gam == res.gamma, rcond.shape
    (True, (2,))
    >>> [t.phase for t in res.history][-1]
    'design'
    """
    tol, gmin, gmax = _check_hinfsyn_args(tol, gmin, gmax)
    P, Pl, Pn = _prepare(P, nmeas, ncon)
    history = []
    search = _Search(Pn, history)
    glo, best = _bracket(search, gmin, gmax)
    at_gmin = gmin is not None and best.gamma == gmin
    if not at_gmin:
        glo, best = _bisect(search, glo, best, tol)
    ceiling = gmax if gmax is not None else np.inf
    found = None
    for _ in range(_MAX_ROUNDS):
        outcome = _design_phase(P, Pl, Pn, search, best, tol, ceiling)
        if outcome is not None and (found is None or outcome[4] < found[4]):
            found = outcome
        if found is None:
            break
        # the verified norm is a certificate: every gamma above it is
        # feasible, so an 'infeasible' verdict up there was false
        achieved = found[4] * (1 + _NORM_TOL)
        refuted = sorted(g for g in search.infeasible if g > achieved)
        if not refuted:
            break
        for g in refuted:
            search.infeasible.remove(g)
            history.append(GammaTrial(
                g, True, "refuted", None, None,
                f"a verified controller achieves ||CL|| = {found[4]:.6g} < "
                f"{g:.6g}: this gamma is feasible, its failed tests were "
                "decided by rounding"))
        if at_gmin:
            break
        glo = search.lower_bound(below=achieved)
        top = min([g for g in search.feasible if g > glo] or [best.gamma])
        glo, best = _bisect(search, glo, search.feasible[top], tol)
    if found is None:
        designs = [t for t in history if t.phase == "design"]
        raise SynthesisError(
            "No verified controller: every design level from "
            f"{designs[0].gamma:.6g} to {designs[-1].gamma:.6g} gave an "
            "ill-conditioned or unverified central controller; last: "
            f"{history[-1].detail}. Try a larger gmax or rescale the weights.")
    g, sol, Ksys, CL, norm, riccati = found
    achieved = float(norm * (1 + _NORM_TOL))
    X, Y = _to_caller_riccati(Pn, sol.X, sol.Y)
    hamx, hamy = _hamiltonians(Pl, g)
    return HinfResult(Ksys, CL, achieved, X, Y, hamx, hamy, tuple(history),
                      float(search.lower_bound(below=norm)), float(g),
                      float(riccati), np.array(sol.rcond, dtype=float),
                      bool(at_gmin and g == gmin))


def _bracket(search, gmin, gmax):
    """Step 4a: a gamma shown infeasible (or the Parrott floor) and a
    feasible solution above it: (glo, solution)."""
    Pn = search.Pn
    glo = Pn.parrott
    best = None
    if gmin is not None and gmin > glo:
        best = search.test(gmin, "bracket")
        if best is None:
            glo = gmin
    if best is None and gmax is not None:
        best = search.test(gmax, "bracket")
        if best is None:
            last = search.history[-1]
            raise ValueError(
                f"Parameter gmax = {gmax!r} is infeasible: no stabilizing "
                f"controller achieves it ({last.stage} Riccati stage, test "
                f"'{last.test}': {last.detail}). Raise gmax or leave it None.")
    elif best is None:
        # first guess: just above the frequency-wise Parrott bound (a lower
        # bound in exact arithmetic), never below twice the proven floor
        guess = 1.1 * _pointwise_parrott(Pn.plant)
        g = max(2 * glo, guess) if max(glo, guess) > 0 else 1.0
        start = g
        while True:
            best = search.test(g, "bracket")
            if best is not None:
                break
            glo = g
            g *= 2
            if g > start * _GAMMA_CAP:
                last = search.history[-1]
                raise ValueError(
                    f"No gamma up to {glo:.3g} is feasible: the last trial "
                    f"failed in the {last.stage} stage, test '{last.test}' "
                    f"({last.detail}). The problem is probably badly posed "
                    "(a mode or zero very close to the imaginary axis, or "
                    "huge weights); check the weights or give gmax.")
    if glo == 0 and not (gmin is not None and best.gamma == gmin):
        # halve until infeasible, to get a lower bracket
        g, floor = best.gamma / 2, best.gamma * _GAMMA_FLOOR
        while glo == 0 and g >= floor:
            sol = search.test(g, "bracket")
            if sol is None:
                glo = g
            else:
                best = sol
                g /= 2
    return glo, best


def _bisect(search, glo, best, tol):
    """Step 4b: geometric bisection between glo (failed) and the feasible
    best.gamma until their ratio is below 1 + tol; then the final glo is
    confirmed (``_Search.confirm``). If the second opinion finds it
    feasible, the bisection goes on below it, from the next lower failed
    gamma. Returns (glo shown infeasible or the Parrott bound, best)."""
    stop = np.sqrt(1 + tol)
    flips = 0
    while True:
        while glo > 0 and best.gamma > glo * stop:
            g = np.sqrt(glo * best.gamma)
            sol = search.test(g, "bisection")
            if sol is None:
                glo = g
            else:
                best = sol
        if glo <= search.Pn.parrott or glo not in search.failed:
            return glo, best
        sol = search.confirm(glo)
        if sol is None:
            return glo, best
        best = sol
        flips += 1
        if flips >= _MAX_FLIPS:
            return _step_down(search, best, tol)
        glo = max([g for g in search.failed + search.infeasible
                   if g < best.gamma] + [search.Pn.parrott])


def _step_down(search, best, tol):
    """The tests flip near the optimum (rounding decides them over a band
    wider than tol): instead of bisecting on (thousands of trials at
    tol = 1e-10), step down from the best feasible gamma by 2, 4, 8, ...
    times tol until a gamma fails twice. At most ~60 steps."""
    step = max(tol, _EPS)
    while True:
        g = best.gamma / (1 + 2 * step)
        if g <= search.Pn.parrott:
            return search.Pn.parrott, best
        sol = search.test(g, "bisection")
        if sol is None:
            sol = search.confirm(g)
            if sol is None:
                return g, best
        best = sol
        step *= 2


def _design_phase(P, Pl, Pn, search, best, tol, ceiling):
    """Step 5: the central controller at best.gamma * (1 + b) for the
    back-offs b of _BACKOFFS (capped at ``ceiling``), lowest first; the
    first one that verifies is returned as (gamma, solution, K, CL, norm,
    best.gamma), or None."""
    base = best.gamma
    levels = [base * (1 + b) for b in _BACKOFFS]
    levels = [g for g in levels if g <= ceiling] or [base]
    if np.isfinite(ceiling) and levels[-1] < ceiling:
        levels.append(ceiling)
    spares = []
    for g in levels:
        sol = best if g == base else search.feasible.get(g)
        if sol is None:
            sol = search.test(g, "design")
            if sol is None:   # not in exact arithmetic: feasibility is monotone
                continue
        verdict = _design(P, Pl, Pn, sol, tol)
        if isinstance(verdict, _Fragile):
            if verdict.doubt <= _FRAGILE_LAST_RESORT:
                spares.append((verdict, g, sol))
            verdict = verdict.reason
        if isinstance(verdict, str):
            search.history.append(GammaTrial(float(g), False, "design",
                                             "controller",
                                             verdict.split(":")[0], verdict))
            continue
        Ksys, CL, norm = verdict
        search.history.append(GammaTrial(
            float(g), True, "design", None, None,
            f"closed loop stable, ||CL|| = {norm:.6g} (verified), "
            f"{g / base - 1:.1e} above the Riccati optimum {base:.6g}"))
        return g, sol, Ksys, CL, norm, base
    if spares:
        # the plant itself can make every loop fragile (gamma 2e5 on an
        # ill-posed plant): the lowest level within 10 times the smallest
        # doubt seen, its gamma raised by its doubt
        least = min(f.doubt for f, _, _ in spares)
        frag, g, sol = min((x for x in spares
                            if x[0].doubt <= max(_LOOP_TOL, 10 * least)),
                           key=lambda x: x[1])
        search.history.append(GammaTrial(
            float(g), True, "design", None, None,
            f"last resort, every level was fragile: the least fragile "
            f"controller, ||CL|| = {frag.norm:.6g} including its doubt "
            f"{frag.doubt:.1g} ({frag.reason})"))
        return g, sol, frag.K, frag.CL, frag.norm, base
    return None


def _refined_sigma_max(sysm, w, steps=3):
    """sigma_max(C (jwI - A)^-1 B + D) with the solve refined in extended
    precision: the residual B - (jwI - A) X is computed in long double
    (numpy's clongdouble) and corrected by double-precision solves, which
    makes X accurate to about eps even when jwI - A is ill conditioned
    (mixed-precision iterative refinement). ``w = inf`` gives sigma(D)."""
    A, B, C, D = sysm
    if not np.isfinite(w) or A.size == 0:
        return float(np.linalg.norm(D, 2)) if D.size else 0.0
    return float(_refined_sigma_maxes(sysm, [w], steps)[0])


def _refined_sigma_maxes(sysm, ws, steps=3):
    """``_refined_sigma_max`` at finite frequencies ``ws`` at once (inf
    where jwI - A is singular)."""
    G, ok = _refined_responses(sysm, ws, steps)
    out = np.full(G.shape[0], np.inf)
    out[ok] = _norms2(G[ok])
    return out


def _fastest(A):
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if np.size(A) else 0.0


def _norms2(G):
    """The spectral norm of each matrix of an (N, p, m) stack (0 if empty):
    what ``_norm2`` gives for each, by one batched SVD."""
    if G.shape[0] == 0 or G.shape[1] == 0 or G.shape[2] == 0:
        return np.zeros(G.shape[0])
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def _solve_each(M, B=None):
    """``solve(M[k], B[k])`` (``inv(M[k])`` without B) for a stack, and
    which ``M[k]`` were regular: one batched LAPACK call unless some matrix
    is singular, then one call each."""
    op = np.linalg.inv if B is None else np.linalg.solve
    args = (M,) if B is None else (M, B)
    ok = np.ones(M.shape[0], dtype=bool)
    try:
        return op(*args), ok
    except np.linalg.LinAlgError:
        X = np.zeros(M.shape if B is None else B.shape, dtype=np.result_type(*args))
        for k in range(M.shape[0]):
            try:
                X[k] = op(*(a[k] for a in args))
            except np.linalg.LinAlgError:
                ok[k] = False
        return X, ok


def _refined_responses(sysm, ws, steps=2):
    """``C (jwI - A)^-1 B + D`` at each of the frequencies ``ws``, the solve
    refined in extended precision (as in ``_refined_sigma_max``): an (N, p,
    m) stack and a mask of the frequencies where ``jwI - A`` is regular
    (elsewhere the entries are meaningless). All frequencies go through
    one batched solve per refinement step."""
    A, B, C, D = (np.asarray(M, float) for M in sysm)
    ws = np.asarray(ws, dtype=float).reshape(-1)
    N = ws.size
    if A.size == 0:
        return (np.broadcast_to(D.astype(complex), (N,) + D.shape).copy(),
                np.ones(N, dtype=bool))
    n = A.shape[0]
    M = 1j * ws[:, None, None] * np.eye(n) - A
    Bc = np.broadcast_to(B.astype(complex), (N,) + B.shape)
    X, ok = _solve_each(M, Bc)
    M, X = M[ok], X[ok]
    Ml, Bl = M.astype(np.clongdouble), B.astype(np.clongdouble)
    for _ in range(steps):
        R = Bl - Ml @ X.astype(np.clongdouble)
        X = X + np.linalg.solve(M, R.astype(complex))
    G = np.zeros((N,) + D.shape, dtype=complex)
    G[ok] = (C.astype(np.longdouble) @ X.astype(np.clongdouble) + D).astype(complex)
    return G, ok


def _plant_responses(Pl: _Plant, ws):
    """P(jw) of the partitioned plant at the frequencies ``ws``, refined."""
    return _refined_responses((Pl.A, np.hstack([Pl.B1, Pl.B2]),
                               np.vstack([Pl.C1, Pl.C2]),
                               np.block([[Pl.D11, Pl.D12], [Pl.D21, Pl.D22]])), ws)


def _loop_responses(Pl: _Plant, K, ws, plant):
    """F_l(P(jw), K(jw)) = P11 + P12 K (I - P22 K)^-1 P21 from the two
    frequency responses at the frequencies ``ws``, without forming the
    closed-loop state space; ``plant`` is ``_plant_responses(Pl, ws)``.

    Returns ``(F, terms, ok)``: the loops, the size of the terms that cancel
    in each (its own rounding level: large next to a pole of P on or near
    the imaginary axis, an integrator) and the mask of the frequencies
    where both responses and the loop exist and are finite."""
    n, m1, m2, p1, p2 = Pl.sizes
    Pw, ok = plant
    Kw, okK = _refined_responses(K, ws)
    ok = ok & okK
    P11, P12, P21, P22 = Pw[:, :p1, :m1], Pw[:, :p1, m1:], Pw[:, p1:, :m1], Pw[:, p1:, m1:]
    S, okS = _solve_each(np.eye(p2) - P22[ok] @ Kw[ok])
    KS = np.zeros(Kw.shape, dtype=complex)
    KS[ok] = Kw[ok] @ S
    ok[ok] = okS
    F = P11 + P12 @ KS @ P21
    ok &= np.all(np.isfinite(F), axis=(1, 2)) & np.all(np.isfinite(KS), axis=(1, 2))
    terms = np.zeros(ws.size)
    terms[ok] = (_norms2(P11[ok]) + _norms2(P12[ok]) * _norms2(KS[ok])
                 * _norms2(P21[ok]))
    return F, terms, ok


def _check_frequencies(K, CLm, peak):
    """Where the loop is compared in the frequency domain: 0, the peak,
    the corners of the controller's fastest and slowest poles and of the
    closed loop's fastest pole, and a few points between."""
    ws = [0.0]
    if np.isfinite(peak):
        ws.append(float(peak))
    mags = []
    for A in (K[0], CLm[0]):
        if A.size:
            m = np.abs(np.linalg.eigvals(A))
            mags.extend(m[m > 0])
    if mags:
        lo, hi = min(mags), max(mags)
        ws.extend([lo, hi])
        if hi > lo:
            ws.extend(np.geomspace(lo, hi, _CHECK_POINTS))
    return sorted(set(float(x) for x in ws))


def _loop_agreement(Pl: _Plant, K, CLm, peak, norm):
    """Frequency-domain check of the closed loop, independent of its
    state-space product, and the fragility of the controller.

    Returns (disagreement, fragility, where) with
    ``disagreement = max_w ||F_l(P, K)(jw) - CL(jw)|| / norm`` and
    ``fragility = max_w ||F_l(P, K + dK)(jw) - F_l(P, K)(jw)|| / (delta
    norm)`` for a seeded random relative perturbation ``dK`` of size
    ``delta = _FRAGILITY_DELTA`` of every entry of K's matrices: the
    relative change of the loop per unit relative change of K. Rounding
    K to double precision alone changes the loop by about eps times that,
    which no norm computation can see. (Near the optimum the central
    controller has a pole that runs off to 1e9: the loop then depends on
    the last digits of K.) Every response is evaluated at all check
    frequencies at once; P's once for K and its perturbations.
    """
    rng = np.random.default_rng(_FRAGILITY_SEED)
    Kp = [[np.asarray(M, float) * (1 + _FRAGILITY_DELTA
                                   * rng.choice([-1.0, 1.0], size=np.shape(M)))
           for M in K] for _ in range(_FRAGILITY_DRAWS)]
    ws = np.array(_check_frequencies(K, CLm, peak))
    plant = _plant_responses(Pl, ws)
    F, terms, ok = _loop_responses(Pl, K, ws, plant)
    G, okG = _refined_responses(CLm, ws)
    # a pole of P or K at jw (an integrator at w = 0): that point is skipped
    points = np.flatnonzero(ok & okG & np.all(np.isfinite(G), axis=(1, 2)))
    if not points.size:
        return np.inf, np.inf, np.nan
    # Relative to the norm, unless the loop is (nearly) zero: where the
    # optimum is 0 (square D12 and D21: K cancels P11 exactly) the norm is
    # rounding, 1e-15, and "relative to it" would call every controller
    # fragile. Below _ZERO_LOOP_REL of the terms that cancel, the loop is
    # measured against those terms instead.
    scale = max(norm, _ZERO_LOOP_REL * float(terms[points].max()),
                np.finfo(float).tiny)
    # only what exceeds the formula's own rounding counts
    noise = _FORMULA_NOISE * _EPS * terms[points]
    apart = np.maximum(_norms2(F[points] - G[points]) - noise, 0.0) / scale
    moved = []
    for Ki in Kp:
        Fi, _, oki = _loop_responses(Pl, Ki, ws, plant)
        change = np.full(points.size, np.inf)      # inf: that loop failed
        good = oki[points]
        change[good] = np.maximum(
            _norms2(Fi[points[good]] - F[points[good]]) - noise[good], 0.0)
        moved.append(change / (_FRAGILITY_DELTA * scale))
    disagree, frag, where = 0.0, 0.0, 0.0
    for j, k in enumerate(points):
        if apart[j] > disagree:
            disagree, where = float(apart[j]), float(ws[k])
        for change in moved:
            if not np.isfinite(change[j]):
                return disagree, np.inf, float(ws[k])
            frag = max(frag, float(change[j]))
    return disagree, frag, where


def _refined_peak(sysm, w, norm):
    """The peak of sigma_max evaluated in extended precision.

    At hinfnorm's peak frequency first; if that agrees with the double
    precision value to 1e-12 the loop is well conditioned and that is it.
    Otherwise the double-precision curve is noisy at the 1e-8 level, and on
    a flat peak its maximum can lie far from the true one: the refined
    curve is sampled over the band of the poles (all points at once) and
    its best point refined by golden-section search (in log frequency).
    """
    exact = _refined_sigma_max(sysm, w)
    if not np.isfinite(exact) or abs(exact - norm) <= 1e-12 * norm:
        return exact
    mags = np.abs(np.linalg.eigvals(sysm[0]))
    mags = mags[mags > 0]
    lo, hi = (mags.min() / 10, mags.max() * 10) if mags.size else (1e-3, 1e3)
    grid = np.geomspace(lo, hi, _PEAK_GRID)
    vals = _refined_sigma_maxes(sysm, grid)
    best = max(exact, _refined_sigma_max(sysm, 0.0), float(np.max(vals)))
    k = int(np.argmax(vals))
    a, b = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, grid.size - 1)])
    f = lambda x: _refined_sigma_max(sysm, float(np.exp(x)))
    r = (np.sqrt(5) - 1) / 2
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(_PEAK_STEPS):
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
    return max(best, fc, fd)


def _design(P, Pl, Pn, sol, tol):
    """Central controller at sol.gamma, back in the caller's coordinates,
    and its verification. Returns (K, CL, norm) or a reason string."""
    try:
        Kn, rcond = _central(Pn.plant, sol)
    except np.linalg.LinAlgError as err:      # a Cholesky factor or Z
        return f"ill_conditioned: the controller formulas failed ({err})"
    if rcond < _ZCOND_TOL:
        return (f"ill_conditioned: I - Y X / gamma^2 has reciprocal condition "
                f"{rcond:.2g}")
    K = _to_caller(Kn, Pn)
    if K is None:
        return "ill_conditioned: the D22 loop shift is singular"
    if not all(np.all(np.isfinite(M)) for M in K):
        return "ill_conditioned: the controller has non-finite entries"
    CLm = _closed_loop(P, Pl, K)
    if CLm is None:
        return "ill_conditioned: the closed loop is not well posed (I - Dk D22)"
    if not all(np.all(np.isfinite(M)) for M in CLm):
        return "ill_conditioned: the closed loop has non-finite entries"
    bad = unstable_poles(CLm[0])
    if bad.size:
        return (f"unstable: closed-loop pole at {_format_s(bad[np.argmax(bad.real)])}")
    Ksys, CL = _systems(P, Pl, K, CLm)
    # hinfnorm warns about a pole it counts as on the axis (relative to a
    # huge ||A|| of an ill-conditioned controller): here that is a verdict
    # on a candidate, recorded in the history, not news for the caller
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ImaginaryAxisPoleWarning)
        try:
            norm, peak = hinfnorm(CL, tol=_NORM_TOL)
        except RuntimeError as err:
            return f"norm_failed: the closed-loop norm could not be computed ({err})"
    axis = [w for w in caught if issubclass(w.category, ImaginaryAxisPoleWarning)]
    if axis or not np.isfinite(norm):
        why = str(axis[0].message) if axis else "the norm is infinite"
        return f"ill_conditioned: the closed loop is numerically unstable ({why})"
    # Near the optimum the closed loop is ill conditioned (a controller
    # pole runs off to -1e6): sigma_max(CL(jw)) in double precision is then
    # off by up to 1e-8 relative. The peak is evaluated once more with
    # iterative refinement in extended precision, and gamma is raised by
    # the larger value and by the difference, so it is not below the norm
    # of the returned realization.
    exact = _refined_peak(CLm, peak, norm)
    if np.isfinite(exact) and exact > 0:
        norm = max(norm, exact) * (1 + abs(exact - norm) / exact)
    # The state-space product CL and its norm can be exact for the rounded
    # product and still miss F_l(P, K) of the returned matrices when the
    # loop is fragile: check it in the frequency domain from P(jw) and
    # K(jw), and measure how much the loop moves with the last digits of K.
    disagree, frag, where = _loop_agreement(Pl, K, CLm, peak, norm)
    doubt = disagree + frag * _EPS
    if not norm * (1 + doubt) <= sol.gamma * (1 + max(tol, _VERIFY_TOL)):
        return (f"norm_above_gamma: ||CL|| = {norm:.9g} (+ {doubt:.1g} "
                "relative for the frequency-domain check) > gamma (1 + "
                f"max(tol, {_VERIFY_TOL:g})) = "
                f"{sol.gamma * (1 + max(tol, _VERIFY_TOL)):.9g}")
    # what the checks could not resolve is added to the bound
    norm = norm * (1 + doubt)
    if not doubt <= _LOOP_TOL:
        why = (f"fragile: the loop F_l(P(jw), K(jw)) evaluated from the "
               f"frequency responses differs from the state-space product "
               f"by {disagree:.2g} relative (largest at w = {where:.3g}), "
               f"and a relative change of the controller's matrices changes "
               f"the loop by {frag:.2g} times that, so rounding K alone can "
               f"move ||CL|| by about {frag * _EPS:.1g}: together "
               f"{doubt:.1g} > {_LOOP_TOL:g} (controller poles up to "
               f"{_fastest(K[0]):.2g} rad/s)")
        return _Fragile(why, Ksys, CL, float(norm), doubt)
    return Ksys, CL, float(norm)


@dataclass(frozen=True)
class _Fragile:
    """A controller that passed every check but the fragility test: kept
    as a last resort (``_design_phase``)."""

    reason: str
    K: control.StateSpace
    CL: control.StateSpace
    norm: float
    doubt: float


def h2syn(P, nmeas, ncon) -> H2Result:
    """H2-optimal controller from two Riccati equations.

    Minimizes ``||F_l(P, K)||_2`` over stabilizing controllers: the LQG
    problem with the weights of the generalized plant. The control Riccati
    equation gives the state feedback F, the filter Riccati equation the
    observer gain L, and ``K = [A + B2 F + L C2 | -L; F | 0]`` in the
    normalized coordinates (Zhou, Doyle and Glover, ch. 14).

    Parameters
    ----------
    P : control.StateSpace or control.TransferFunction
        The generalized plant; measurements and controls last, as in
        ``hinfsyn``. ``D11`` must be zero (a closed loop with a direct
        feedthrough from w to z has an infinite H2 norm).
    nmeas, ncon : int
        Number of measurements and of controls.

    Returns
    -------
    H2Result
        ``K, CL, norm, X, Y``; ``norm = h2norm(CL)``.

    Raises
    ------
    AssumptionError
        A1 to A4 as in ``hinfsyn``, or ``D11 != 0`` (assumption ``'D11'``).
    SynthesisError
        If the result cannot be verified (closed loop stable, finite norm).

    Examples
    --------
    >>> import control
    >>> from fourdof_edu.hinf import h2syn
    >>> # x' = x + w1 + u;  z = [x; u];  y = x + w2
    >>> P = control.ss([[1.0]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
    ...                [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    >>> res = h2syn(P, nmeas=1, ncon=1)
    >>> x = 1 + 2 ** 0.5       # both Riccati equations: 2 X - X^2 + 1 = 0
    >>> bool(abs(res.X[0, 0] - x) < 1e-12 and abs(res.Y[0, 0] - x) < 1e-12)
    True
    >>> round(res.norm, 6)     # sqrt(B1' X B1 + F Y F'), F = -X
    4.060207
    """
    P, Pl, Pn = _prepare(P, nmeas, ncon)
    n, m1, m2, p1, p2 = Pl.sizes
    if np.any(Pl.D11):
        raise AssumptionError(
            "D11", "D11 (from w to z) is not zero, so every closed loop has a "
            "direct feedthrough from w to z and an infinite H2 norm. Make the "
            "weights on the penalised outputs strictly proper (roll off at "
            "high frequency), or use hinfsyn.")
    N = Pn.plant
    Hx = _x_hamiltonian(N.A, N.B2, N.C1, N.D12, 0.0, 0)
    Hy = _x_hamiltonian(N.A.T, N.C2.T, N.B1.T, N.D21.T, 0.0, 0)
    rx, ry = _riccati(Hx), _riccati(Hy)
    for name, r in (("control", rx), ("filter", ry)):
        if r.X is None:
            raise SynthesisError(
                f"The {name} Riccati equation of the H2 problem has no "
                f"stabilizing solution ({r.test}: {r.detail}) although A1 to "
                "A4 passed: the problem is numerically on the edge of "
                "ill-posed (check near-imaginary-axis modes and zeros).")
    X, Y = rx.X, ry.X
    # Normalized D12 = [0; I], D21 = [0, I]: F = -(B2'X + D12'C1),
    # L = -(Y C2' + B1 D21').
    F = -(N.B2.T @ X + N.D12.T @ N.C1)
    L = -(Y @ N.C2.T + N.B1 @ N.D21.T)
    Kn = (N.A + N.B2 @ F + L @ N.C2, -L, F, np.zeros((m2, p2)))
    K = _to_caller(Kn, Pn)
    CLm = _closed_loop(P, Pl, K) if K is not None else None
    if CLm is None:
        raise SynthesisError("The H2 controller gives an ill-posed loop.")
    bad = unstable_poles(CLm[0])
    if bad.size:
        raise SynthesisError(
            f"The H2 controller does not stabilize the loop (pole at "
            f"{_format_s(bad[np.argmax(bad.real)])}): numerical failure.")
    Ksys, CL = _systems(P, Pl, K, CLm)
    norm = float(h2norm(CL))
    if not np.isfinite(norm):
        raise SynthesisError("The H2 closed loop has an infinite norm.")
    Xc, Yc = _to_caller_riccati(Pn, X, Y)
    return H2Result(Ksys, CL, norm, Xc, Yc)
