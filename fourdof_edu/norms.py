"""System norms: H-infinity, H2, singular values and the Hamiltonian test.

This module follows thesis section 4.1 (definitions) and 4.3.1 (how the
H-infinity norm is computed). For a stable system
``G(s) = C (sI - A)^-1 B + D``

* the H-infinity norm is the peak over frequency of the largest singular
  value, ``||G||_inf = sup_w sigma_max(G(jw))``;
* ``gamma`` is a singular value of ``G(jw)`` exactly when ``jw`` is an
  eigenvalue of the Hamiltonian matrix ``H(gamma)`` (:func:`hamiltonian`), so
  ``||G||_inf < gamma`` if and only if ``H(gamma)`` has no eigenvalue on the
  imaginary axis.

:func:`hinfnorm` turns that test into an algorithm in two ways: plain
bisection on ``gamma`` (``method='bisection'``, the method of the thesis), and
the Bruinsma-Steinbuch level-set iteration (``method='bs'``, the default),
which reads the crossing frequencies off the imaginary eigenvalues, evaluates
the frequency response between them and converges quadratically.

Two kinds of frequency-response evaluation are used. An *exact* one (a
backward-stable linear solve per frequency) produces every number that is
returned or used to decide a test. A *fast* one (the modal form
``sum_k c_k b_k^T / (jw - lambda_k)``, used only when the eigenvectors of
``A`` are well conditioned) only searches for where to look; anything it
cannot decide with a safe margin is re-evaluated exactly.

Only numpy and scipy are used; SLICOT (``slycot``) serves as the reference in
the tests, never at run time.
"""

from __future__ import annotations

import bisect
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from control import StateSpace

from fourdof_edu._validate import (ExactResponse, as_positive_float,
                                   as_statespace, balance_states,
                                   check_choice, check_frequencies, describe,
                                   format_poles,
                                   largest_singular_values)

__all__ = ["hinfnorm", "hinfnorm_info", "HinfNormInfo", "h2norm", "sigma",
           "hamiltonian", "ImaginaryAxisPoleWarning"]

_EPS = np.finfo(float).eps
# From this order on, hinfnorm searches with the modal form (when its
# eigenvectors are well conditioned); below it exact solves are as cheap.
_MODAL_MIN_ORDER = 25
# The modal form is used for searching only if cond(V) of the eigenvector
# matrix is below this; otherwise every evaluation is exact.
_MODAL_MAX_COND = 1e8
# Bruinsma-Steinbuch needs a handful of level tests; the cap only turns a
# numerical pathology into a clear error instead of an endless loop.
_MAX_ITERATIONS = 100
_METHODS = ("bs", "bisection")
# hinfnorm climbs from the initial guesses whose sigma_max is at least this
# fraction of the best one (at most three of them).
_START_FRACTION = 0.5
# Up to this order eigenvalues are computed by calling LAPACK dgeev directly.
_DIRECT_LAPACK_MAX_ORDER = 64


class ImaginaryAxisPoleWarning(UserWarning):
    """A pole lies on (or numerically on) the imaginary axis."""


@dataclass(frozen=True)
class HinfNormInfo:
    """The H-infinity norm and how it was found (see :func:`hinfnorm_info`).

    Attributes
    ----------
    value : float
        The norm, realised by ``sigma_max(G(j*peak_frequency))`` and within
        relative accuracy ``tol`` of the true norm. ``inf`` for an unstable
        system or one with a pole on the imaginary axis.
    peak_frequency : float
        Frequency (rad/s) of the peak: ``0.0`` for a static system, ``inf``
        when the peak is the high-frequency gain ``sigma_max(D)``, the pole
        frequency for a pole on the imaginary axis, ``nan`` when unstable.
    method : str
        ``'bs'`` or ``'bisection'``.
    iterations : int
        Number of Hamiltonian eigenvalue problems solved.
    levels : tuple of float
        The levels ``gamma`` tested, in order.
    crossings : tuple of bool
        For each level, whether ``H(gamma)`` had (verified) imaginary-axis
        eigenvalues, i.e. whether ``gamma`` was below the norm.
    lower_bounds, upper_bounds : tuple of float
        The bracket on the norm after each level test (``upper_bounds`` is
        ``inf`` until a level without crossings is found).
    initial_lower_bound : float
        The lower bound from the frequency search before the first test.
    status : str
        ``'converged'``, ``'static'``, ``'zero'``, ``'unstable'`` or
        ``'imaginary-axis pole'``.
    """

    value: float
    peak_frequency: float
    method: str
    iterations: int
    levels: tuple
    crossings: tuple
    lower_bounds: tuple
    upper_bounds: tuple
    initial_lower_bound: float
    status: str


# --------------------------------------------------------------------------
# frequency response evaluation (the exact one is _validate.ExactResponse)
# --------------------------------------------------------------------------

class _ModalResponse:
    """Fast ``G(jw) = sum_k c_k b_k^T / (jw - lambda_k) + D``, for searching.

    With ``A = V diag(lambda) V^-1``, ``c_k`` are the columns of ``C V`` and
    ``b_k^T`` the rows of ``V^-1 B``: each frequency costs ``O(n p m)``
    instead of a linear solve. The price is an error that grows with
    ``cond(V)``, so its values are only trusted outside :meth:`margin`.
    """

    def __init__(self, poles, V, A_norm, B, C, D):
        lapack = scipy.linalg.lapack
        lu, piv, info = lapack.zgetrf(V)
        self.cond = np.inf
        if info != 0:               # V singular: A is defective
            return
        rcond, _ = lapack.zgecon(lu, np.abs(V).sum(axis=0).max())
        self.cond = 1.0 / rcond if rcond > 0 else np.inf
        self.Bt, _ = lapack.zgetrs(lu, piv, B.astype(complex))
        self.poles = poles
        self.A_norm = A_norm
        self.Ct = C @ V
        self.D = D
        # |c_k| |b_k|: the size of each modal term, for the error estimate
        self._size = (np.linalg.norm(self.Ct, axis=0)
                      * np.linalg.norm(self.Bt, axis=1))

    def _resolvent(self, omega):
        return 1.0 / ((1j * np.asarray(omega, dtype=float))[:, None]
                      - self.poles[None, :])

    def sigma_max(self, omega):
        r = self._resolvent(omega)
        G = (self.Ct[None, :, :] * r[:, None, :]) @ self.Bt + self.D
        return largest_singular_values(G)

    def margin(self, omega, smax):
        """Relative error allowance of the values ``smax`` at ``omega``.

        Eigenvalue and eigenvector errors are about ``eps ||A|| cond(V)``;
        they are amplified near a pole (``1 / |jw - lambda|``) and by
        cancellation among the modal terms; a factor 100 covers the rest.
        """
        r = np.abs(self._resolvent(omega))
        terms = r @ self._size
        near = self.A_norm * r.max(axis=1)
        return 100 * _EPS * self.cond * (1 + near) * terms / np.maximum(
            smax, np.finfo(float).tiny)


def _axis_tolerance(A):
    """Distance from the imaginary axis below which a pole counts as on it.

    An eigenvalue computed by QR carries an error of a few ``eps ||A||``.
    """
    return 100 * _EPS * _norm1(A)


def _norm1(M):
    """``||M||_1`` (largest column sum) of a C-ordered real matrix."""
    if M.size == 0:
        return 0.0
    # M.T is Fortran-ordered, so LAPACK reads it without a copy; the
    # infinity norm of M.T is the 1-norm of M
    return scipy.linalg.lapack.dlange("I", M.T)


def _sigma_max_static(D):
    return float(np.linalg.norm(D, 2)) if D.size else 0.0


def _eigvals(M):
    """Eigenvalues of a real square matrix (complex array).

    Small matrices go straight to LAPACK ``dgeev``: numpy's wrapper costs
    about as much as the eigenvalue problem itself at order 10 to 20, and
    hinfnorm solves two of them. Large ones use numpy, which also sizes
    the workspace for blocked code.
    """
    if M.shape[0] > _DIRECT_LAPACK_MAX_ORDER:
        return np.linalg.eigvals(M).astype(complex, copy=False)
    wr, wi, _, _, info = scipy.linalg.lapack.dgeev(M, compute_vl=0,
                                                     compute_vr=0)
    if info != 0:
        return np.linalg.eigvals(M)    # raises LinAlgError, with its message
    return wr + 1j * wi


# --------------------------------------------------------------------------
# the Hamiltonian
# --------------------------------------------------------------------------

class _HamiltonianParts:
    """The gamma-independent pieces that every H(gamma) needs.

    For ``D != 0`` the SVD ``D = U diag(s) V^T`` is computed once: then
    ``R^-1 = V diag(1 / (gamma^2 - s^2)) V^T`` and likewise ``S^-1`` with
    ``U``, so each level costs three small products instead of three
    linear solves. ``sigma_max_D`` is ``s[0]``.
    """

    def __init__(self, A, B, C, D):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.d_is_zero = not D.any()
        if self.d_is_zero:
            self.BBt, self.CtC = B @ B.T, C.T @ C
            self.sigma_max_D = 0.0
            return
        U, s, Vt, info = scipy.linalg.lapack.dgesdd(D)
        if info != 0:
            U, s, Vt = np.linalg.svd(D)     # raises LinAlgError if need be
        self.sigma_max_D = float(s[0])
        p, m = D.shape
        # zero singular values pad s to the sizes of D^T D (m) and D D^T (p)
        self.s_m = np.zeros(m)
        self.s_m[:s.size] = s
        self.s_p = np.zeros(p)
        self.s_p[:s.size] = s
        self.BV = B @ Vt.T                  # n x m
        self.UtC = U.T @ C                  # p x n
        k = s.size
        self.BVk, self.sk, self.UtCk = self.BV[:, :k], s, self.UtC[:k]

    def __call__(self, gamma):
        """H(gamma) of :func:`hamiltonian`."""
        A = self.A
        n = A.shape[0]
        H = np.empty((2 * n, 2 * n))
        if self.d_is_zero:
            H[:n, :n] = A
            H[:n, n:] = self.BBt / gamma
            H[n:, :n] = self.CtC / -gamma
        else:
            # gamma^2 - s^2 as a product: no cancellation near gamma = s
            r = 1.0 / ((gamma - self.s_m) * (gamma + self.s_m))
            q = 1.0 / ((gamma - self.s_p) * (gamma + self.s_p))
            # B R^-1 D^T C = (B V) diag(s / (gamma^2 - s^2)) (U^T C)
            H[:n, :n] = A + (self.BVk * (self.sk * r[:self.sk.size])
                             ) @ self.UtCk
            H[:n, n:] = (self.BV * (gamma * r)) @ self.BV.T
            H[n:, :n] = (self.UtC.T * (-gamma * q)) @ self.UtC
        H[n:, n:] = -H[:n, :n].T
        return H


def hamiltonian(sys, gamma):
    r"""Hamiltonian matrix of the H-infinity norm test (thesis 4.3.1).

    For ``G(s) = C (sI - A)^-1 B + D`` and ``gamma > sigma_max(D)`` let
    ``R = gamma^2 I - D^T D`` and ``S = gamma^2 I - D D^T``. Then

    .. math::

        H(\gamma) = \begin{bmatrix} A + B R^{-1} D^T C & \gamma B R^{-1} B^T \\
                    -\gamma C^T S^{-1} C & -(A + B R^{-1} D^T C)^T
                    \end{bmatrix},

    which for ``D = 0`` is exactly the matrix of thesis 4.3.1,
    ``[[A, B B^T / gamma], [-C^T C / gamma, -A^T]]``.

    ``jw`` is an eigenvalue of ``H(gamma)`` exactly when ``gamma`` is a
    singular value of ``G(jw)``. Hence, for a stable ``G`` and
    ``gamma > sigma_max(D)``: ``||G||_inf < gamma`` if and only if
    ``H(gamma)`` has no eigenvalue on the imaginary axis.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system.
    gamma : float
        Level, larger than ``sigma_max(D)``.

    Returns
    -------
    ndarray, shape (2n, 2n)
        The Hamiltonian matrix, in the state coordinates of ``sys``.

    Raises
    ------
    ValueError
        If ``gamma <= sigma_max(D)`` (then ``R`` is singular or indefinite).

    Examples
    --------
    >>> import numpy as np, control
    >>> G = control.tf([1], [1, 1])           # ||G||_inf = 1, at w = 0
    >>> on_axis = lambda H: bool(np.any(abs(np.linalg.eigvals(H).real) < 1e-9))
    >>> on_axis(hamiltonian(G, 0.5)), on_axis(hamiltonian(G, 2.0))
    (True, False)
    """
    ss = _as_real_system(sys, "sys")
    gamma = as_positive_float(gamma, "gamma")
    A, B, C, D = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C, ss.D))
    parts = _HamiltonianParts(A, B, C, D)
    sd = parts.sigma_max_D
    if gamma <= sd:
        raise ValueError(
            f"Parameter gamma is {gamma!r} but must exceed sigma_max(D) = "
            f"{sd!r}: below it gamma^2 I - D^T D is not positive definite and "
            "the Hamiltonian is undefined. Choose a larger gamma.")
    return parts(gamma)


# --------------------------------------------------------------------------
# H-infinity norm
# --------------------------------------------------------------------------

def _as_real_system(sys, name="sys"):
    """``as_statespace`` for the norms, refusing complex data first.

    A complex numpy array would otherwise be cast to its real part (numpy
    only emits a ComplexWarning) and give a wrong norm silently; the
    norms here are those of real systems, so complex data is an error.
    """
    data = ([sys.A, sys.B, sys.C, sys.D] if isinstance(sys, StateSpace)
            else [sys] if isinstance(sys, np.ndarray) else [])
    for M in data:
        M = np.asarray(M)
        if np.iscomplexobj(M) and np.any(M.imag):
            raise TypeError(
                f"Parameter {name} has complex entries ({describe(sys)}), but "
                "a real system is expected: the norms here are those of "
                "real systems (real A, B, C, D). For the largest singular "
                "value of a complex matrix M use "
                "numpy.linalg.norm(M, 2); for a system, build it with real "
                "matrices.")
    if isinstance(sys, np.ndarray) and np.iscomplexobj(sys):
        sys = sys.real              # complex dtype, zero imaginary part
    return as_statespace(sys, name)


def _check_tol(tol):
    tol = as_positive_float(tol, "tol")
    if not 1e-14 <= tol < 1:
        raise ValueError(
            f"Parameter tol is {tol!r} but should satisfy 1e-14 <= tol < 1: "
            "it is the relative accuracy of the norm, and double precision "
            "cannot deliver much better than 1e-14. Use e.g. tol=1e-10.")
    return tol


def _check_method(method):
    return check_choice(
        method, "method", _METHODS,
        "'bs': Bruinsma-Steinbuch, the default; 'bisection': the plain "
        "Hamiltonian bisection of thesis 4.3.1")


def _crossing_candidates(hamiltonian, gamma):
    """Frequencies w >= 0 where jw may be an eigenvalue of H(gamma), sorted.

    An eigenvalue counts as a candidate if its real part is below
    ``10 sqrt(eps) ||H||``: two imaginary eigenvalues about to merge and
    leave the axis are perturbed by ``O(sqrt(eps) ||H||)``, so a tighter
    test could miss a true crossing, while a looser one only adds
    candidates, which the caller verifies anyway.
    """
    H = hamiltonian(gamma)
    threshold = 10 * np.sqrt(_EPS) * _norm1(H)
    lam = _eigvals(H)
    near = lam[np.abs(lam.real) <= threshold]
    # eigenvalues come in pairs -conj(lam), lam: w = |Im lam| once each
    return np.array(sorted(set(np.abs(near.imag).tolist())))


#: A known value settles a crossing interval only if it is this much
#: (relatively) below the level being tested.
_KNOWN_GAP = 1e-3


def _probe_points(candidates, known=()):
    """Where sigma_max must be evaluated for a sorted set of candidates.

    ``sigma_max - gamma`` keeps its sign between consecutive crossings, so
    one value in each interval ``(c_{k-1}, c_k)`` (with ``c_{-1} = 0``)
    tells whether ``sigma_max`` exceeds ``gamma`` anywhere (Bruinsma and
    Steinbuch, 1990, take the midpoints). Spurious candidates only
    subdivide the intervals, which keeps that true. An interval that
    already holds an exactly evaluated frequency from ``known`` well inside
    it (more than a thousandth of its width from either end) needs no new
    evaluation; the midpoints of the others are returned.
    """
    c = candidates.tolist()
    covered = [False] * len(c)
    lower = [0.0] + c[:-1]
    for w in known:
        k = bisect.bisect_left(c, w)        # c[k-1] < w <= c[k]
        if k < len(c) and w < c[k]:
            # only a point well inside settles the interval: a crossing next
            # to a near-double eigenvalue (gamma just below a local peak) is
            # computed to about sqrt(eps), and a known point within that
            # distance may lie on the wrong side of the true crossing
            margin = max(1e-3 * (c[k] - lower[k]), 1e-8 * c[k])
            if w - lower[k] > margin and c[k] - w > margin:
                covered[k] = True
    return np.array([0.5 * (lo + hi) for lo, hi, done in zip(lower, c, covered)
                     if not done and hi > lo])


def _climb(evaluate, w, h, lower, upper, rtol, f=None, sides=None, rounds=8):
    """Climb to the local peaks of sigma_max near the frequencies ``w``.

    For each start ``w[i]`` with step ``h[i]``, kept inside
    ``[lower, upper]`` (two numbers), every round evaluates ``sigma_max``
    (the function ``evaluate``) at ``w - h``, ``w`` and ``w + h``, all
    starts in one batch. Values known before the first round are not
    evaluated again: ``f[i]`` at ``w[i]`` and, for the starts ``i`` in the
    dict ``sides``, ``sides[i] = (value at w - h, value at w + h)``. If the
    parabola through the three values of ``1 / sigma_max^2`` has its
    minimum at most ``4h`` away, ``w`` moves there and ``h`` becomes the
    step just taken: Newton's method with difference quotients, which
    converges quadratically. (Near a resonance ``G ~ r / (jw - lambda)``,
    ``1 / |G|^2`` *is* a parabola in ``w``, so the first step lands close
    to the peak.) Otherwise ``w`` moves to the higher neighbour and ``h``
    doubles. A start stops when the parabola promises a relative gain
    below ``rtol / 10``; when its model error is already below
    ``sqrt(rtol) / 10``, the next round evaluates only the new ``w`` and
    stops there. A start is dropped when it is 10 % below the best one.
    This is only a speed-up: correctness rests on the level tests.

    Returns the best point seen for each start and its value (arrays).
    """
    k = len(w)
    lower, upper = float(lower), float(upper)
    h = [float(x) for x in h]
    best_f = [-np.inf] * k

    def clip(x):
        # sigma_max(-w) = sigma_max(w), hence abs()
        return min(max(abs(x), lower), upper)

    w = [clip(float(x)) for x in w]
    best_w = list(w)
    active = list(range(k))
    # starts whose value at w is known (the first round, if f is given)
    centre = {} if f is None else {i: float(x) for i, x in enumerate(f)}
    # starts on their final Newton step: only w itself is evaluated
    final = set()
    sides = {} if sides is None or f is None else dict(sides)
    for _ in range(rounds):
        pts = []
        for i in active:
            if i in final:
                pts.append(w[i])
            elif i in sides:
                pass
            elif i in centre:
                pts += [clip(w[i] - h[i]), clip(w[i] + h[i])]
            else:
                pts += [clip(w[i] - h[i]), w[i], clip(w[i] + h[i])]
        vals = evaluate(np.array(pts)).tolist() if pts else []
        going, pos = [], 0
        for i in active:
            if i in final:
                if vals[pos] > best_f[i]:
                    best_f[i], best_w[i] = vals[pos], w[i]
                pos += 1
                continue
            if i in sides:
                wl, wc, wr = clip(w[i] - h[i]), w[i], clip(w[i] + h[i])
                (fl, fr), f = sides.pop(i), centre.pop(i)
            elif i in centre:
                (wl, wr), (fl, fr) = pts[pos:pos + 2], vals[pos:pos + 2]
                wc, f = w[i], centre.pop(i)
                pos += 2
            else:
                (wl, wc, wr), (fl, f, fr) = pts[pos:pos + 3], vals[pos:pos + 3]
                pos += 3
            top = max((fl, wl), (f, wc), (fr, wr))
            if top[0] > best_f[i]:
                best_f[i], best_w[i] = top
            if min(fl, f, fr) <= 0.0:           # G vanishes here: no model
                w[i], h[i] = top[1], 2 * h[i]
                going.append(i)
                continue
            q, ql, qr = 1 / f ** 2, 1 / fl ** 2, 1 / fr ** 2
            curv = ql - 2 * q + qr
            offset = 0.5 * h[i] * (ql - qr) / curv if curv > 0 else np.inf
            if abs(offset) <= 4 * h[i]:
                q_min = max(q - (ql - qr) ** 2 / (8 * curv), 1e-300)
                gain = math.sqrt(min(q, ql, qr) / q_min) - 1
                w[i] = clip(w[i] + offset)
                h[i] = max(abs(offset), 1e-12 * w[i])
                if gain > 0.1 * rtol:
                    going.append(i)
                    # the parabola's error after this step is about the
                    # square of gain plus its relative curvature over h:
                    # once that is below rtol / 100, one point suffices
                    if gain + curv / q <= 0.1 * math.sqrt(rtol):
                        final.add(i)
            else:                               # uphill, with a longer step
                w[i] = clip(w[i] + (h[i] if fr > fl else -h[i]))
                h[i] *= 2
                going.append(i)
        top_f = max(best_f)
        active = [i for i in going if best_f[i] >= 0.9 * top_f]
        if not active:
            break
    return np.array(best_w), np.array(best_f)


def _initial_guesses(poles, max_modes=16):
    """Frequencies where the peak is likely, with a first step for each.

    A lightly damped pole ``lambda`` makes a peak near ``Im(lambda)`` of
    half-width about ``|Re(lambda)|``; a well damped one at most a bump
    near ``|lambda|``. The step is a fraction of the half-width (the
    climb's first parabola is then accurate), and two guesses closer than
    it count as the same peak. The level-set iteration cannot resolve a
    peak much narrower than ``sqrt(eps)`` relative to its height, so
    starting at the pole frequencies is what makes systems with damping
    1e-6 or 1e-8 converge. DC (``w = 0``) is always a guess.
    """
    # plain Python: a few dozen poles, and numpy's per-call cost would
    # dominate at the small orders where this matters
    modes, reals, smallest = [], [], np.inf
    for lam in poles.tolist():
        mag = abs(lam)
        smallest = min(smallest, mag)
        if lam.imag > 0:
            re = -lam.real
            zeta = re / mag
            # a light mode peaks within about zeta * re of Im(lam): a first
            # step of that size (kept in [0.02, 0.25] re) lets the parabola
            # of the climb land close to the top at once
            modes.append((zeta, lam.imag if zeta < 0.5 else mag,
                          max(min(max(zeta, 0.02), 0.25) * re, 1e-12 * mag)))
        elif lam.imag == 0:
            reals.append(mag)
    modes.sort()                                # least damped first
    w = [0.0] + [m[1] for m in modes[:max_modes]]
    h = [0.5 * smallest] + [m[2] for m in modes[:max_modes]]
    if reals:                                   # the median real pole
        reals.sort()
        w.append(reals[len(reals) // 2])
        h.append(0.5 * reals[len(reals) // 2])
    return np.array(w), np.maximum(np.array(h), 1e-300)


class _Norm:
    """State of one H-infinity norm computation (shared by both methods)."""

    def __init__(self, A, B, C, D, poles, V, tol):
        self.tol = tol
        self.hamiltonian = _HamiltonianParts(A, B, C, D)
        self.exact = ExactResponse(A, B, C, D)
        self.search = self.exact
        if A.shape[0] >= _MODAL_MIN_ORDER:
            # for small systems exact dense solves are as cheap as the modal
            # form plus the verification it needs
            modal = _ModalResponse(poles, V, np.abs(A).sum(axis=0).max(),
                                   B, C, D)
            if modal.cond <= _MODAL_MAX_COND:
                self.search = modal
        self.poles = poles
        self.levels, self.crossings, self.lowers, self.uppers = [], [], [], []
        self.sd = self.hamiltonian.sigma_max_D
        self.lb, self.w = self.sd, np.inf
        # every frequency evaluated exactly so far, and its value: a level
        # test needs no new evaluation in a crossing interval that holds one
        # of them clearly below the level
        self.known, self.known_f = [], []

    def offer(self, w, exact_values):
        """Record exact values at ``w``; raise the lower bound to the best."""
        if len(w) == 0:
            return
        self.known.extend(np.asarray(w, dtype=float).tolist())
        self.known_f.extend(np.asarray(exact_values, dtype=float).tolist())
        k = int(np.asarray(exact_values).argmax())
        if exact_values[k] > self.lb:
            self.lb, self.w = float(exact_values[k]), float(w[k])

    def evaluate(self, w):
        """Search values at ``w`` (recorded when they are exact)."""
        f = self.search.sigma_max(w)
        if self.search is self.exact:
            self.offer(w, f)
        return f

    def verify(self, w, f, threshold=np.inf):
        """Exact values at the best point and at all that may reach threshold.

        ``f`` are fast values at ``w``. Those that could be at or above
        ``threshold`` within their error margin are re-evaluated exactly,
        and so is the best one (to raise the lower bound); the others are
        certainly below ``threshold`` and are dropped.
        """
        w = np.asarray(w, dtype=float)
        if self.search is self.exact:
            return w, f                     # recorded by evaluate already
        margin = self.search.margin(w, f)
        keep = f * (1 + margin) >= threshold
        keep[np.argmax(f)] = True
        w, f = w[keep], self.exact.sigma_max(w[keep])
        self.offer(w, f)
        return w, f

    def initial_bound(self, climb=True):
        """Lower bound from the likely peaks (climbed to the top if asked)."""
        w, h = _initial_guesses(self.poles)
        if not climb:
            self.verify(w, self.evaluate(w))
            return
        # the first guess after DC (the least damped mode) is most often the
        # peak: its neighbours go into the same batch, so that its first
        # climbing step needs no evaluation of its own
        k = min(1, w.size - 1)
        # (abs: sigma_max(-w) = sigma_max(w), as in _climb)
        f = self.evaluate(np.concatenate((w, [abs(w[k] - h[k]), w[k] + h[k]])))
        f, side = f[:-2], (f[-2], f[-1])
        # climb from the best three guesses, one per peak, leaving out those
        # far below the best (the climb drops them after one round anyway)
        starts, least = [], _START_FRACTION * f.max()
        for i in np.argsort(f)[::-1].tolist():
            if f[i] < least:
                break
            if all(abs(w[i] - w[j]) > h[j] for j in starts):
                starts.append(i)
                if len(starts) == 3:
                    break
        sides = {starts.index(k): side} if k in starts else None
        w, f = _climb(self.evaluate, w[starts], h[starts], 0.0, np.inf,
                      self.tol, f=f[starts], sides=sides)
        self.verify(w, f)

    def level_test(self, gamma):
        """Verified test: is ``gamma`` below the norm? Records the level."""
        cands = _crossing_candidates(self.hamiltonian, gamma)
        # an exact value above gamma has been seen already (bisection)
        reached = self.lb > gamma
        if cands.size and not reached:
            # a point near the level (the peak found so far, or a flat
            # stretch of sigma_max) cannot vouch for its interval: there the
            # crossings are ill-conditioned and may be missing from cands
            known = [w for w, f in zip(self.known, self.known_f)
                     if f < (1 - _KNOWN_GAP) * gamma]
            pts = _probe_points(cands, known)
            if pts.size:
                f = self.evaluate(pts)
                _, fx = self.verify(pts, f, threshold=gamma)
                reached = bool(fx.max() > gamma)
        self.levels.append(float(gamma))
        self.crossings.append(reached)
        return reached, cands

    def record(self, lower, upper):
        self.lowers.append(float(lower))
        self.uppers.append(float(upper))

    def bruinsma_steinbuch(self):
        for _ in range(_MAX_ITERATIONS):
            gamma = (1 + self.tol) * self.lb
            reached, cands = self.level_test(gamma)
            if not reached:
                self.record(self.lb, gamma)
                return
            # climb inside the crossing interval that holds the new bound
            lo = cands[cands < self.w].max(initial=0.0)
            hi = cands[cands > self.w].min(initial=np.inf)
            h = 0.25 * (hi - lo) if np.isfinite(hi) else 0.5 * self.w
            if h > 0:
                # the search's value at the start is the exact lb if exact
                f0 = [self.lb] if self.search is self.exact else None
                w, f = _climb(self.evaluate, [self.w], [h], lo, hi, self.tol,
                              f=f0)
                self.verify(w, f)
            self.record(self.lb, np.inf)
        raise RuntimeError(_no_convergence(self.lb, np.inf, "bs"))

    def bisection(self):
        lo, hi = self.lb, 2 * self.lb
        # find an upper bound by doubling
        for _ in range(_MAX_ITERATIONS):
            reached, _ = self.level_test(hi)
            if not reached:
                break
            lo, hi = hi, 2 * hi
            self.record(lo, np.inf)
        else:
            raise RuntimeError(_no_convergence(lo, np.inf, "bisection"))
        self.record(lo, hi)
        for _ in range(_MAX_ITERATIONS):
            if hi - lo <= self.tol * lo:
                return
            gamma = 0.5 * (lo + hi)
            # level_test counts a value above gamma seen earlier (rounding
            # can hide it from the Hamiltonian when gamma is within ~1e-13
            # of the norm)
            reached, _ = self.level_test(gamma)
            lo, hi = (gamma, hi) if reached else (lo, gamma)
            self.record(lo, hi)
        raise RuntimeError(_no_convergence(lo, hi, "bisection"))


def _no_convergence(lower, upper, method):
    return (f"hinfnorm (method={method!r}) did not converge in "
            f"{_MAX_ITERATIONS} level tests; the norm lies in [{lower!r}, "
            f"{upper!r}]. The system is probably badly scaled or has poles "
            "extremely close to the imaginary axis: rescale its inputs, "
            "outputs and states, or use a larger tol.")


def hinfnorm_info(sys, tol=1e-10, method="bs"):
    """H-infinity norm together with the record of the iteration.

    Same computation as :func:`hinfnorm` (see there for the conventions on
    unstable, marginally stable and static systems); returns a
    :class:`HinfNormInfo` with the levels tested and the bracket after each
    test, so the iteration can be shown and compared.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system (a constant is a static gain).
    tol : float, optional
        Relative accuracy, ``1e-14 <= tol < 1``.
    method : {'bs', 'bisection'}, optional
        Bruinsma-Steinbuch level-set iteration or plain bisection.

    Returns
    -------
    HinfNormInfo

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 0.2, 1])      # resonance, damping 0.1
    >>> bs = hinfnorm_info(G)
    >>> bi = hinfnorm_info(G, method='bisection')
    >>> round(bs.value, 8), round(bi.value, 8)
    (5.02518908, 5.02518908)
    >>> bs.iterations < bi.iterations
    True
    """
    value, freq, status, norm = _hinfnorm(sys, tol, method, stacklevel=3)
    if norm is None:                    # no level test was needed
        return HinfNormInfo(value, freq, method, 0, (), (), (), (), value,
                            status)
    return HinfNormInfo(value, freq, method, len(norm.levels),
                        tuple(norm.levels), tuple(norm.crossings),
                        tuple(norm.lowers), tuple(norm.uppers),
                        norm.initial, status)


def _hinfnorm(sys, tol, method, stacklevel):
    """The computation behind hinfnorm and hinfnorm_info.

    Returns ``(value, peak_frequency, status, norm)``, ``norm`` being the
    :class:`_Norm` with the record of the iteration, or None when the
    answer needed no level test (static, unstable, ...).
    """
    ss = _as_real_system(sys, "sys")
    tol = _check_tol(tol)
    method = _check_method(method)
    A, B, C, D = balance_states(ss)
    if A.shape[0] == 0:
        return _sigma_max_static(D), 0.0, "static", None
    if A.shape[0] >= _MODAL_MIN_ORDER:
        poles, V = np.linalg.eig(A)     # V for the modal search
    else:
        poles, V = _eigvals(A), None

    # a pole on the imaginary axis first: the response is unbounded there
    axis_tol = _axis_tolerance(A)
    on_axis = np.abs(poles.real) <= axis_tol
    if on_axis.any():
        pole = poles[on_axis][np.argmax(poles[on_axis].imag)]
        warnings.warn(
            f"sys has a pole at s = {format_poles(pole)}, on the imaginary axis (|Re| <= "
            f"{axis_tol:.2g}): its frequency response is unbounded at w = "
            f"{abs(pole.imag):.6g} rad/s, so the H-infinity norm is infinite.",
            ImaginaryAxisPoleWarning, stacklevel=stacklevel)
        return np.inf, float(abs(pole.imag)), "imaginary-axis pole", None
    if poles.real.max() > 0:
        return np.inf, np.nan, "unstable", None

    norm = _Norm(A, B, C, D, poles, V, tol)
    # plain bisection starts from the pole frequencies as they are, to show
    # the method of thesis 4.3.1 on its own
    norm.initial_bound(climb=(method == "bs"))
    if norm.lb == 0.0:
        # G vanished wherever we looked; a rational G of order n (and D = 0)
        # that is zero at n distinct frequencies is identically zero
        grid = np.geomspace(1e-2, 1e2, A.shape[0]) * max(np.abs(poles).max(), 1.0)
        vals = norm.exact.sigma_max(grid)
        if not np.any(vals > 0):
            return 0.0, 0.0, "zero", None
        norm.offer(grid, vals)
    norm.initial = norm.lb
    if method == "bs":
        norm.bruinsma_steinbuch()
    else:
        norm.bisection()
    return norm.lb, norm.w, "converged", norm


def hinfnorm(sys, tol=1e-10, method="bs"):
    """H-infinity norm of a continuous-time system (thesis 4.1, 4.3.1).

    ``||G||_inf = sup_w sigma_max(G(jw))`` for a stable ``G``.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system; a number or matrix is a static gain.
    tol : float, optional
        Relative accuracy, ``1e-14 <= tol < 1``: the true norm lies in
        ``[value, value * (1 + tol)]`` (up to the rounding errors of
        evaluating ``G(jw)``).
    method : {'bs', 'bisection'}, optional
        ``'bs'``: Bruinsma-Steinbuch level-set iteration (quadratically
        convergent, the default). ``'bisection'``: plain bisection on
        ``gamma`` with the Hamiltonian test of thesis 4.3.1 (for teaching;
        about 35 eigenvalue problems at ``tol=1e-10``).

    Returns
    -------
    value : float
        The norm. It is attained: ``sigma_max(G(j*peak_frequency))`` equals
        ``value`` up to rounding.
    peak_frequency : float
        Where the peak is attained, in rad/s; ``inf`` if the peak is the
        high-frequency gain ``sigma_max(D)``, ``0.0`` for a static system.

    Notes
    -----
    * An unstable system (a pole with positive real part) has an infinite
      H-infinity norm: ``(inf, nan)`` is returned, without a warning. (Its
      L-infinity norm, the peak of the frequency response, may be finite;
      this function does not compute it.)
    * A pole on the imaginary axis, or within ``100 eps ||A||_1`` of it,
      makes the frequency response unbounded: ``(inf, w_pole)`` is returned,
      ``w_pole`` being the pole's frequency, and an
      :class:`ImaginaryAxisPoleWarning` names the pole.
    * The axis rule here is not the ``STAB_TOL`` margin of
      :func:`fourdof_edu._validate.unstable_poles`, on purpose: that one
      answers "is this loop safely stable?", this one "is the norm finite,
      and what is it?". A
      strictly stable pole counts as stable here unless it is within the
      eigenvalue's rounding error (``100 eps ||A||_1``) of the axis, and
      the norm of a strictly stable system is its true, finite value:
      ``1/(s + 1e-11)`` has norm ``1e11`` although ``unstable_poles`` calls
      its pole unstable (tests/test_validate.py checks both).
    * Lightly damped modes (damping down to about 1e-8) converge: the
      iteration starts at the pole frequencies, treats near-imaginary
      eigenvalues of ``H`` as candidates and verifies each by evaluating
      ``sigma_max``, so every level test makes progress; after 100 tests it
      raises ``RuntimeError`` rather than loop.
    * A static system has norm ``sigma_max(D)``.
    * Stability is judged by the eigenvalues of the realisation's ``A``, so
      uncontrollable or unobservable modes count (as in ``control.norm``);
      remove them first if they do not belong to the system.

    Examples
    --------
    >>> import control
    >>> hinfnorm(control.tf([1], [1, 1]))            # peak at DC
    (1.0, 0.0)
    >>> value, w = hinfnorm(control.tf([1], [1, 0.2, 1]))
    >>> round(value, 6), round(w, 6)       # 1/(2 zeta sqrt(1-zeta^2)), sqrt(1-2 zeta^2)
    (5.025189, 0.989949)
    >>> hinfnorm(control.tf([1], [1, -1]))           # unstable
    (inf, nan)
    """
    value, freq, _, _ = _hinfnorm(sys, tol, method, stacklevel=3)
    return value, freq


# --------------------------------------------------------------------------
# H2 norm and singular values
# --------------------------------------------------------------------------

def h2norm(sys):
    """H2 norm of a continuous-time system, from the controllability Gramian.

    ``||G||_2^2 = (1/2pi) int trace(G(jw)^H G(jw)) dw = trace(C P C^T)``
    where ``P`` solves ``A P + P A^T + B B^T = 0``.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system.

    Returns
    -------
    float
        The norm; ``inf`` when ``D != 0`` (the integral diverges), when the
        system is unstable, or when a pole is on the imaginary axis (an
        :class:`ImaginaryAxisPoleWarning` then names it). ``0.0`` for
        ``G = 0``. "On the axis" is :func:`hinfnorm`'s rule (within
        ``100 eps ||A||_1``), not ``unstable_poles``' ``STAB_TOL`` margin:
        a strictly stable system has its true, finite norm
        (``1/(s + 1e-11)``: ``sqrt(1 / 2e-11)``; see :func:`hinfnorm`'s
        Notes).

    Examples
    --------
    >>> import control
    >>> round(h2norm(control.tf([1], [1, 1])), 12)     # sqrt(1/2)
    0.707106781187
    >>> h2norm(control.tf([1, 0], [1, 1]))              # D = 1
    inf
    """
    ss = _as_real_system(sys, "sys")
    A, B, C, D = balance_states(ss)
    if A.shape[0]:
        poles = np.linalg.eigvals(A)
        axis_tol = _axis_tolerance(A)
        on_axis = np.abs(poles.real) <= axis_tol
        if np.any(on_axis):
            warnings.warn(
                f"sys has a pole at s = {format_poles(poles[on_axis][0])}, on the "
                f"imaginary axis (|Re| <= {axis_tol:.2g}): the H2 norm is "
                "infinite.", ImaginaryAxisPoleWarning, stacklevel=2)
            return np.inf
        if np.any(poles.real > 0):
            return np.inf
    if np.any(D):
        return np.inf
    if A.shape[0] == 0:
        return 0.0
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    # rounding can push a tiny (or zero) trace below zero
    return float(np.sqrt(max(float(np.trace(C @ P @ C.T)), 0.0)))


def sigma(sys, omega):
    """Singular values of the frequency response ``G(j omega)``.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system.
    omega : array_like
        Frequencies in rad/s (1-D, nonempty, finite, >= 0).

    Returns
    -------
    ndarray, shape (len(omega), min(p, m))
        Singular values in descending order, one row per frequency; ``inf``
        where ``j omega`` is a pole.

    Examples
    --------
    >>> import control
    >>> G = control.ss([[-1.0]], [[1.0, 0.0]], [[1.0], [0.0]], [[0, 0], [0, 2]])
    >>> sigma(G, [0.0])                     # diag(1/(s+1), 2) at s = 0
    array([[2., 1.]])
    """
    ss = _as_real_system(sys, "sys")
    omega = check_frequencies(omega)
    A, B, C, D = balance_states(ss)
    p, m = D.shape
    out = np.zeros((omega.size, min(p, m)))
    if min(p, m) == 0:
        return out
    response = ExactResponse(A, B, C, D)
    # chunks keep the memory of the batched solves bounded; at a pole the
    # solve breaks down (inf or nan) and the singular values are infinite
    with np.errstate(divide="ignore", invalid="ignore"):
        for start in range(0, omega.size, 512):
            idx = np.arange(start, min(start + 512, omega.size))
            G = response(omega[idx])
            finite = np.all(np.isfinite(G), axis=(1, 2))
            out[idx[~finite]] = np.inf
            if np.any(finite):
                out[idx[finite]] = np.linalg.svd(G[finite], compute_uv=False)
    return out
