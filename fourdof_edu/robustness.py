"""Real-parameter robustness: mu with real uncertainty blocks (beyond the thesis).

The input and sensor gain errors of thesis chapters 5 and 6 are real
numbers: a gain is 0.9 to 1.1 times its nominal value, not a complex
number. mu-Tools at the time treated them as complex (thesis 4.5), which is
conservative. This module analyses a design both ways and checks the real
answer against a brute-force search over the box of real parameters.

Robust performance with real parametric uncertainty ``delta`` (the first
blocks of ``blk``) and a full complex performance block is, at each
frequency, the fixed point of the worst-case gain (main loop theorem)::

    mu(M) = beta   where   max_{|delta_i| <= 1} sigma_max(F_u(M, delta / beta)) = beta

:func:`direct_search_mu` finds that ``beta`` by bisection with a dense grid
over the box; :func:`real_mu` computes the mixed-mu bounds of
:func:`fourdof_edu.mu.mussv` with real and with complex blocks.

Robust *stability* against real parameters alone is a different animal:
real mu is discontinuous in frequency (for one real scalar it is
``|M11(jw)|`` where ``M11(jw)`` is real and 0 elsewhere), so a log grid
sees an artefact, usually ``|M11|`` near ``omega = 0``.
:func:`real_stability_margin` evaluates it at ``omega = 0``, at infinity and
at the frequencies where it jumps (root finding), and confirms the margin
by :func:`pole_sweep_margin`, which closes the real parameters around the
loop and bisects on the real parts of the closed-loop poles; a
disagreement raises :class:`RealMarginMismatch`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import control
from scipy.linalg import block_diag, eig
from scipy.optimize import brentq, minimize_scalar

from fourdof_edu._validate import (WELL_POSED_TOL, ExactResponse,
                                   WellPosednessError, as_matrix,
                                   as_positive_float, as_statespace,
                                   check_blk, check_choice, check_count,
                                   check_frequencies, check_well_posed,
                                   describe, format_poles, freqresp,
                                   largest_singular_values, unstable_poles)
from fourdof_edu.mu import mussv

__all__ = ["real_blk", "RealMuResult", "real_mu", "direct_search_mu",
           "worst_case_parameters", "RealMargin", "RealMarginMismatch",
           "real_stability_margin", "pole_sweep_margin"]


def real_blk(blk) -> np.ndarray:
    """The block structure with every uncertainty block made a real scalar.

    Every block but the last (the performance block) that is a 1x1 complex
    block ``[1, 1]`` or a repeated complex scalar ``[k, 0]`` becomes the real
    scalar ``[-1, 0]`` / ``[-k, 0]``; full blocks larger than 1x1 stay
    complex (a real full block is not a mu-Tools structure).

    Parameters
    ----------
    blk : array_like (nblocks, 2)

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> real_blk([[1, 1], [1, 1], [6, 6]]).tolist()
    [[-1, 0], [-1, 0], [6, 6]]
    """
    check_blk(blk)
    b = np.array(blk, dtype=int).reshape(-1, 2).copy()
    for i in range(len(b) - 1):
        if (b[i, 0] == 1 and b[i, 1] == 1) or (b[i, 0] > 0 and b[i, 1] == 0):
            b[i] = [-abs(b[i, 0]), 0]
    return b


def _n_real_scalars(blk) -> int:
    """The number of real scalars before the last (performance) block.

    ``blk`` is read by the package's one parser
    (:func:`fourdof_edu._validate.check_blk`); this says what
    :func:`direct_search_mu` can search on top of that."""
    blocks = check_blk(blk)
    for i, b in enumerate(blocks[:-1]):
        if b.kind == "real" and b.r != 1:
            raise ValueError("direct_search_mu handles single real scalars "
                             f"[-1, 0] only, but blk has a repeated one [-{b.r}, 0] "
                             f"(row {i}); give each repeated parameter as its own "
                             "rows [-1, 0].")
        if b.kind != "real":
            row = [b.r, 0] if b.kind == "complex" else [b.r, b.c]
            raise ValueError(f"direct_search_mu needs every block but the last to be a "
                             f"real scalar [-1, 0], but blk has {row} (row {i}).")
    return len(blocks) - 1


def _check_searchable(blk) -> None:
    """What :func:`direct_search_mu` needs beyond :func:`_n_real_scalars`: at
    least one real scalar to search over, and a complex performance block
    last (its ``sigma_max`` is what the search maximises)."""
    blocks = check_blk(blk)
    rows = np.asarray(blk, int).reshape(-1, 2).tolist()
    if len(blocks) < 2:
        raise ValueError(
            "direct_search_mu needs at least one real scalar [-1, 0] before the "
            f"last (performance) block, but blk = {rows} has a single block and "
            "so nothing to search; for complex blocks only use "
            "fourdof_edu.mu.mussv(M, blk), which computes mu without a grid.")
    if blocks[-1].kind == "real":
        raise ValueError(
            "direct_search_mu needs a last full complex (performance) block "
            f"[r, c], but the last row of blk = {rows} is the real scalar "
            f"{blocks[-1].text()}; add the performance channel as a full block, "
            "or use fourdof_edu.mu.mussv(M, blk) for real blocks only.")


def direct_search_mu(M, blk, *, points=201, tol=1e-6) -> float:
    """mu of one matrix with real scalars and a full performance block, by brute force.

    Bisection on ``beta`` for the fixed point of the worst-case gain
    ``max sigma_max(F_u(M, delta / beta))`` over a grid of ``points`` values
    per real parameter in ``[-1, 1]`` (vertices included). A grid finds the
    worst case from below, so the result approaches mu from below; it is an
    independent check of :func:`fourdof_edu.mu.mussv`'s bounds.

    Parameters
    ----------
    M : array_like (n, m)
        Complex matrix, e.g. a closed loop at one frequency, channels ordered
        as ``blk``.
    blk : array_like
        ``k`` rows ``[-1, 0]`` (real scalars) and a last full complex block.
    points : int, optional
        Grid points per real parameter (``points**k`` evaluations).
    tol : float, optional
        Relative tolerance of the bisection.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[0.5, 1.0], [1.0, 0.5]])
    >>> round(direct_search_mu(M, [[-1, 0], [1, 1]]), 4)
    1.5
    """
    M = as_matrix(M, "M")
    k = _n_real_scalars(blk)
    check_blk(blk, M.shape)
    points = check_count(points, "points", "grid points per real parameter, "
                         "the vertices -1 and 1 included", low=2)
    tol = as_positive_float(tol, "tol")
    _check_searchable(blk)
    M11, M12, M21, M22 = M[:k, :k], M[:k, k:], M[k:, :k], M[k:, k:]
    axes = np.meshgrid(*([np.linspace(-1.0, 1.0, points)] * k), indexing="ij")
    D = np.stack([a.ravel() for a in axes], axis=1)          # (P, k) grid of the box

    def worst(beta):
        d = D / beta
        # F_u = M22 + M21 diag(d) (I - M11 diag(d))^-1 M12, for every grid point
        loop = M11[None] * d[:, None, :]
        lhs = np.eye(k)[None] - loop
        # the loop itself breaks where I - M11 diag(d) is singular: the test
        # of _validate.check_well_posed (smallest singular value against
        # WELL_POSED_TOL (1 + ||M11 diag(d)||)), for the whole grid at once;
        # where ||M11 diag(d)||_F < 1/2 the smallest singular value is above
        # 1/2 and the test passes without an SVD (most points, near mu)
        near = np.flatnonzero((loop.real ** 2 + loop.imag ** 2).sum(axis=(1, 2)) >= 0.25)
        if near.size:
            smin = np.linalg.svd(lhs[near], compute_uv=False)[:, -1]
            if np.any(smin <= WELL_POSED_TOL * (1 + largest_singular_values(loop[near]))):
                return np.inf
        X = np.linalg.solve(lhs, np.broadcast_to(M12, (len(d),) + M12.shape))
        F = M22[None] + (M21[None] * d[:, None, :]) @ X
        return float(np.max(largest_singular_values(F)))

    lo, hi = 0.0, max(1.0, float(np.linalg.norm(M, 2)))
    while worst(hi) > hi:          # cannot happen for hi >= ||M|| but be safe
        hi *= 2
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if mid == 0:
            break
        if worst(mid) >= mid:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def worst_case_parameters(mu_result, blk) -> np.ndarray:
    """The real parameters of the lower bound's perturbation at the mu peak.

    :func:`fourdof_edu.mu.mussv` returns with its lower bound a perturbation
    ``delta`` that makes ``I - M delta`` singular. Its real scalars, scaled
    so that the largest has magnitude 1, point to the corner of the
    parameter box where the design is worst: e.g. an input gain of
    ``1 + 0.1 * d``.

    Parameters
    ----------
    mu_result : fourdof_edu.mu.MuResult
        Over a frequency grid, with real blocks.
    blk : array_like
        The structure used (real scalars first).

    Returns
    -------
    numpy.ndarray
        One value in ``[-1, 1]`` per real scalar.
    """
    k = _n_real_scalars(blk)
    lower = np.atleast_1d(mu_result.lower)
    i = int(np.argmax(lower))
    delta = np.asarray(mu_result.delta)
    delta = delta[i] if delta.ndim == 3 else delta
    d = np.real(np.diag(delta)[:k])
    scale = np.max(np.abs(d)) if d.size else 0.0
    return d / scale if scale > 0 else d


# --------------------------------------------------------------------------
# Robust stability against real parameters, without grid artefacts

class RealMarginMismatch(RuntimeError):
    """The frequency-domain real margin and the closed-loop pole sweep disagree.

    Raised by :func:`real_stability_margin` (and so by :func:`real_mu`) when
    the two independent answers differ by more than the tolerance: one of
    them has missed a destabilising parameter, and no margin can be trusted.
    """


@dataclass(frozen=True)
class RealMargin:
    """Robust stability against real parameters, computed two ways.

    Attributes
    ----------
    mu : float
        Real mu of the uncertainty channels: the supremum over all
        frequencies, ``omega = 0`` and ``omega = inf`` included, evaluated
        where it can jump (see :func:`real_stability_margin`).
    frequency : float
        Where ``mu`` is attained (rad/s; ``0.0`` or ``numpy.inf`` possible).
    margin : float
        ``1 / mu``: the factor by which the box of real parameters can grow
        before the loop can lose stability (``inf`` if ``mu`` is 0).
    delta : numpy.ndarray
        Real parameters (one per scalar) on the boundary of the box scaled by
        ``margin`` that make ``I - M11 Delta`` singular at ``frequency``.
    sweep_margin : float or None
        The smallest scale of the box at which a closed-loop pole reaches the
        imaginary axis, found by a sweep of the real parameters with the
        closed-loop poles (``None`` if not swept).
    sweep_delta : numpy.ndarray or None
        The destabilising parameters of the sweep.
    grid_mu : float
        Real mu on the frequency grid alone, the number a plain grid
        evaluation reports (often close to ``|M11(0)|``, or an artefact),
        kept for comparison: the upper bound of :func:`fourdof_edu.mu.mussv`
        on the grid, for two real scalars the exact value at each grid
        point (which that bound approaches, at a fraction of the cost).
    frequencies : numpy.ndarray
        The frequencies evaluated besides the grid (0, infinity, the roots
        found).
    method : str
        ``'crossings'`` (one real scalar), ``'two-scalars'`` (two real
        scalars) or ``'mussv'`` (any other structure: mussv's upper bound at
        the frequencies above).
    certified : bool
        True if the pole sweep confirmed ``mu`` within the tolerance. False
        with the ``'mussv'`` method when the bound lies above the sweep by
        more than the tolerance: the true margin is then between
        ``margin`` (safe) and ``sweep_margin``.
    """

    mu: float
    frequency: float
    margin: float
    delta: np.ndarray
    sweep_margin: object
    sweep_delta: object
    grid_mu: float
    frequencies: np.ndarray
    method: str
    certified: bool


def _real_scalar_sizes(blk):
    """Sizes ``r`` of the blocks if every block is a real scalar ``[-r, 0]``, else None."""
    b = np.asarray(blk, int).reshape(-1, 2)
    if np.all((b[:, 0] < 0) & (b[:, 1] == 0)):
        return [int(-r) for r in b[:, 0]]
    return None


def _response(A, B, C, D):
    """``x -> C (jx I - A)^-1 B + D`` at one frequency (``x = inf`` gives ``D``).

    The package's one evaluator (:class:`fourdof_edu._validate.ExactResponse`),
    set up once per system because the root finders below call it one
    frequency at a time.
    """
    exact = ExactResponse(A, B, C, D)
    # the scans, root finders and refinements below ask for the same
    # frequencies several times (a scan point, then again among the
    # candidates): each is computed once (read-only, so that no caller can
    # change the stored matrix)
    memo = {}

    def at(x):
        x = float(x)
        G = memo.get(x)
        if G is None:
            G = D.astype(complex) if not np.isfinite(x) else exact(x)[0]
            G.setflags(write=False)
            memo[x] = G
        return G
    return at


def _memo(f):
    """``f`` of one float, each value computed once."""
    memo = {}

    def g(x):
        x = float(x)
        if x not in memo:
            memo[x] = f(x)
        return memo[x]
    return g


#: Grid values of real mu that agree to this relative accuracy are one
#: plateau (rounding noise on a flat stretch is not a peak).
_PLATEAU_RTOL = 1e-9


def _local_maxima(values):
    """Brackets ``(lo, hi)`` (grid indices) around each local maximum of ``values``.

    Consecutive values equal to ``_PLATEAU_RTOL`` form one run; a positive
    run whose neighbouring runs are both lower is a local maximum,
    bracketed from the point before it to the point after it. (Testing
    each point against its two neighbours instead finds a "maximum" at
    every wiggle of the rounding noise on a plateau: 166 of them on
    pendulum-output-uncertainty, where real mu is 0.1 over decades.)
    """
    v = np.asarray(values, float)
    n = v.size
    runs = []
    s = 0
    for k in range(1, n + 1):
        if k == n or abs(v[k] - v[s]) > _PLATEAU_RTOL * max(abs(v[s]), abs(v[k])):
            runs.append((s, k - 1))
            s = k
    out = []
    for j, (s, e) in enumerate(runs):
        if v[s] <= 0 or (s == 0 and e == 0) or (s == n - 1):
            continue                  # no room for a bracket at a lone end point
        left = j == 0 or v[runs[j - 1][1]] < v[s]
        right = j == len(runs) - 1 or v[runs[j + 1][0]] < v[e]
        if left and right:
            out.append((max(s - 1, 0), min(e + 1, n - 1)))
    return out


def _scan_grid(A, omega):
    """A dense log grid that covers the loop's dynamics and the given grid."""
    ev = np.abs(np.linalg.eigvals(A)) if A.shape[0] else np.array([1.0])
    ev = ev[ev > 0]
    lo = min(np.min(ev) if ev.size else 1.0, np.min(omega[omega > 0], initial=1.0))
    hi = max(np.max(ev) if ev.size else 1.0, np.max(omega, initial=1.0))
    grid = np.logspace(np.log10(lo) - 2, np.log10(hi) + 2, 2000)
    return np.unique(np.r_[grid, omega[omega > 0]])


def _siso_crossings(A, b, c, d, scan):
    """Frequencies ``w >= 0`` where ``m(jw) = c (jwI - A)^-1 b + d`` is real.

    Two independent root finders, united: (1) the invariant zeros on the
    imaginary axis of ``h(s) = m(s) - m(-s)``, which is ``2j Im m(jw)`` on the
    axis (a real system has ``m(-jw) = conj m(jw)``); they are generalized
    eigenvalues of its Rosenbrock pencil, so no grid is involved and a
    touching zero (a double root) is found as well; (2) sign changes of
    ``Im m(jw)`` on the dense scan grid, refined by Brent's method.
    """
    n = A.shape[0]
    found = [0.0]
    if n == 0:
        return np.array(found)
    AH = block_diag(A, -A)
    S = np.block([[AH, np.r_[b, b]], [np.c_[c, c], np.zeros((1, 1))]])
    E = block_diag(np.eye(2 * n), np.zeros((1, 1)))
    z = eig(S, E, right=False)
    z = z[np.isfinite(z)]
    size = 1.0 + np.linalg.norm(A, 1)
    axis = z[np.abs(z.real) <= 1e-5 * np.abs(z) + 1e-9 * size]
    found += [float(abs(v.imag)) for v in axis]

    response = _response(A, b, c, d)

    def im(w):
        return float(np.imag(response(w)[0, 0]))

    vals = np.array([im(w) for w in scan])
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        found.append(brentq(im, scan[i], scan[i + 1], xtol=1e-14, rtol=1e-13))
    out = []
    for w in found:
        if w > 0:      # sharpen a pencil root where Im changes sign around it
            a, bb = w * (1 - 1e-6), w * (1 + 1e-6)
            ia, ib = im(a), im(bb)
            if ia * ib < 0:
                w = brentq(im, a, bb, xtol=1e-15, rtol=1e-14)
        out.append(w)
    out = np.sort(np.array(out))
    keep = np.r_[True, np.diff(out) > 1e-12 * np.maximum(out[1:], 1e-300)]
    return out[keep]


def _one_scalar(M, r):
    """Real mu of a real scalar repeated ``r`` times: the largest real eigenvalue.

    ``det(I - delta M) = 0`` with real ``delta`` needs ``1 / delta`` to be a
    real eigenvalue of ``M``. An eigenvalue counts as real if its imaginary
    part is below ``1e-7`` of its size (the crossings are found to rounding
    level, so a true crossing passes and a near miss errs on the safe side).
    """
    lam = np.linalg.eigvals(np.atleast_2d(M)) if r > 1 else np.atleast_1d(M[0, 0])
    real = lam[np.abs(lam.imag) <= 1e-7 * np.abs(lam)]
    if real.size == 0:
        return 0.0, np.zeros(1)
    i = int(np.argmax(np.abs(real.real)))
    v = float(real.real[i])
    return abs(v), np.array([1.0 / v]) if v else np.zeros(1)


def _real_quadratic_roots(a, b, c):
    """Real roots of ``a x^2 + b x + c`` (a double root once), stably."""
    if a == 0:
        return [-c / b] if b else []
    disc = b * b - 4 * a * c
    if disc < 0:
        return []
    q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
    if q == 0:
        return [0.0]
    return [q / a, c / q]


def _two_scalars(M):
    """Exact real mu of a 2x2 ``M`` with two real scalars ``diag(d1, d2)``.

    ``det(I - M diag(d)) = 1 - a d1 - b d2 + c d1 d2`` (``a = M11``, ``b = M22``,
    ``c = det M``). For complex data, ``d2 = (1 - a d1) / (b - c d1)`` is real
    exactly where ``q(d1) = Im((1 - a d1) conj(b - c d1))`` vanishes, a real
    quadratic: at most two solutions. Where the data are real (``omega = 0``,
    infinity) the solutions form a hyperbola, and the square
    ``max |d_i| <= rho`` first touches it at a corner ``d2 = +-d1`` (along the
    hyperbola ``d1`` is monotone in ``d2``, so it cannot touch a side
    tangentially) or where it crosses an axis; these candidates are solved
    for directly. Returns ``(mu, d)`` with ``max |d| = 1 / mu``.
    """
    a, b, c = M[0, 0], M[1, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    scale = max(abs(a), abs(b), abs(c), 1e-300)
    cands = []
    alpha, beta, gamma = np.imag(a * np.conj(c)), -np.imag(a * np.conj(b) + np.conj(c)), -np.imag(b)
    degenerate = max(abs(alpha) / scale ** 2, abs(beta) / scale ** 2 + abs(beta) / scale,
                     abs(gamma) / scale) < 1e-11
    if not degenerate:
        for d1 in _real_quadratic_roots(alpha, beta, gamma):
            den = b - c * d1
            if abs(den) > 1e-14 * scale * (1 + abs(d1)):
                cands.append((d1, float(np.real((1 - a * d1) / den))))
        # d1 free when 1 - a d1 = 0 = b - c d1 is a line d1 = 1/a (then d2 = 0 is nearest)
    else:
        for s in (1.0, -1.0):                      # corners d2 = s d1
            for x in np.roots([s * c, -(a + s * b), 1.0]) if abs(c) > 0 else (
                    [1.0 / (a + s * b)] if abs(a + s * b) > 0 else []):
                if abs(np.imag(x)) <= 1e-9 * (1 + abs(x)):
                    cands.append((float(np.real(x)), s * float(np.real(x))))
        if abs(a) > 0:
            cands.append((float(np.real(1 / a)), 0.0))
        if abs(b) > 0:
            cands.append((0.0, float(np.real(1 / b))))
    best, dbest = 0.0, np.zeros(2)
    for d in cands:
        d = np.array(d)
        rho = np.max(np.abs(d))
        if not np.isfinite(rho) or rho == 0:
            continue
        res = abs(1 - a * d[0] - b * d[1] + c * d[0] * d[1])
        if res > 1e-7 * (1 + abs(a * d[0]) + abs(b * d[1]) + abs(c * d[0] * d[1])):
            continue                                # not singular: a spurious root
        if 1 / rho > best:
            best, dbest = 1 / rho, d
    return best, dbest


def _close_real_loop(A, B1, C1, D11, delta):
    """``A + B1 Delta (I - D11 Delta)^-1 C1``: the poles' matrix of the loop
    closed with the real parameters ``delta`` (one per channel).

    The one closed-loop formula of this module. ``None`` where there is no
    such loop: ``I - D11 Delta`` is singular by the package's one
    well-posedness test (:func:`fourdof_edu._validate.check_well_posed`),
    or ``det(I - D11 Delta)``, which is 1 at ``Delta = 0``, is not positive:
    a pole has passed through infinity and come back from the right (a
    static loop has no poles at all: its only way to fail is this one).
    """
    delta = np.asarray(delta, float)
    if not np.any(D11):
        return A + (B1 * delta) @ C1
    Dl = np.diag(delta)
    try:
        check_well_posed(D11, Dl, "the real parameters' loop")
    except WellPosednessError:
        return None
    L = np.eye(delta.size) - D11 @ Dl
    if np.linalg.det(L) <= 0:
        return None
    return A + B1 @ Dl @ np.linalg.solve(L, C1)


def _closed_loop_abscissa(A, B1, C1, D11, delta, top=None):
    """How far the closed loop with the real parameters ``delta`` is from instability.

    The largest real part of the poles of ``A + B1 Delta (I - D11 Delta)^-1 C1``
    (``inf`` where there is no such loop, see :func:`_close_real_loop`),
    where a pole in the right half
    plane counts only by what exceeds its rounding uncertainty
    ``10 kappa eps ||A_cl||`` (``kappa`` its eigenvalue condition number).
    DK loops carry nearly cancelled, nearly defective pole clusters left by
    the D-scale fits and the weights (``kappa`` of 1e10 is common): their
    computed eigenvalues jitter across the imaginary axis although the
    parameters cannot move them (their residues in ``M11`` nearly cancel),
    and a plain eigenvalue test would report instability for parameters of
    1e-5. A crossing pole of the loop is well conditioned, so it is found
    to full accuracy. ``top``, if given, is the largest real part of the
    poles, already computed (see :func:`_abscissas`).
    """
    Acl = _close_real_loop(A, B1, C1, D11, delta)
    if Acl is None:
        return np.inf
    if A.shape[0] == 0:
        return -np.inf
    if top is None:
        top = float(np.max(np.linalg.eigvals(Acl).real))
    if top < 0:
        return top
    lam, vl, vr = eig(Acl, left=True, right=True)
    kappa = (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
             / np.maximum(np.abs(np.sum(vl.conj() * vr, axis=0)), 1e-300))
    slack = 10 * kappa * np.finfo(float).eps * np.linalg.norm(Acl, 1)
    return float(np.max(np.where(lam.real > 0, lam.real - slack, lam.real)))


def _abscissas(A, B1, C1, D11, deltas):
    """:func:`_closed_loop_abscissa` for each row of ``deltas``.

    Without a feedthrough ``D11`` the loops are ``A + (B1 * delta) C1``: their
    eigenvalues are computed as one stack (one LAPACK call per matrix, no
    Python per matrix); only a row whose largest real part is not negative
    goes through the rounding test of :func:`_closed_loop_abscissa`.
    """
    if np.any(D11) or A.shape[0] == 0:
        return np.array([_closed_loop_abscissa(A, B1, C1, D11, d) for d in deltas])
    Acl = A[None] + (B1[None] * deltas[:, None, :]) @ C1[None]
    tops = np.linalg.eigvals(Acl).real.max(axis=1)
    for j in np.flatnonzero(tops >= 0):
        tops[j] = _closed_loop_abscissa(A, B1, C1, D11, deltas[j], top=tops[j])
    return tops


def _crossing_frequency(A, B1, C1, D11, sizes, delta):
    """The frequency at which the pole of the loop closed with ``delta`` (just
    beyond the sweep's margin) crosses the imaginary axis."""
    d = np.repeat(np.asarray(delta, float), sizes) * (1 + 1e-9)
    if A.shape[0] == 0:
        return np.inf
    Acl = _close_real_loop(A, B1, C1, D11, d)
    if Acl is None:
        return np.inf                     # through infinity
    lam = np.linalg.eigvals(Acl)
    return float(abs(lam[np.argmax(lam.real)].imag))


#: Scale points of a ray whose closed-loop poles are computed together.
_SCAN_CHUNK = 16


def pole_sweep_margin(A, B1, C1, D11, sizes, t_max, *, steps=None, rays=32):
    """Smallest scale of the real parameter box at which the closed loop goes unstable.

    The direct check of a real robust-stability margin: close the
    uncertainty channels with the actual real parameters and look at the
    closed-loop poles. Along each ray ``t c`` (``c`` on the boundary of the
    unit box, its corners included; for one parameter the two directions
    +1 and -1) the largest real part of the poles is scanned on ``steps``
    points of ``(0, t_max]`` and the first sign change is bisected. The
    minimum over the rays is refined by a bounded search over the direction.

    Parameters
    ----------
    A, B1, C1, D11 : numpy.ndarray
        State space of the closed loop from the uncertainty inputs to the
        uncertainty outputs (the other channels do not matter for stability);
        stable. A pole counts as unstable only if its real part exceeds
        its own rounding uncertainty (see ``_closed_loop_abscissa``).
    sizes : list of int
        Repetitions ``r`` of the real scalars ``[-r, 0]``.
    t_max : float
        Largest scale swept.
    steps, rays : int, optional
        Scan points per ray (default 400 for one parameter, 150 for more)
        and rays on the box boundary (two parameters or more).

    Returns
    -------
    margin : float
        ``inf`` if the loop stays stable up to ``t_max``.
    delta : numpy.ndarray
        The destabilising parameters (one per scalar).
    """
    k = len(sizes)
    rep = np.repeat(np.arange(k), sizes)
    if _closed_loop_abscissa(A, B1, C1, D11, np.zeros(rep.size)) > 0:
        raise ValueError("The nominal closed loop is not stable: a robust-stability "
                         "margin is only defined around a stable loop.")

    def alpha(t, c):
        return _closed_loop_abscissa(A, B1, C1, D11, t * c[rep])

    # A pole crossing at s = 0 is exact without eigenvalues: it happens where
    # det(I - M(0) t diag(c)) = 0, i.e. at t = 1/lambda for each real positive
    # eigenvalue lambda of M(0) diag(c). A slow pole (the DK loops' poles near
    # -1e-5) crosses so slowly that its real part stays inside the eigenvalue
    # rounding slack of _closed_loop_abscissa for a while, and the scan alone
    # would put the crossing late (0.26 % on article-incomplete).
    M0 = D11 + C1 @ np.linalg.solve(-A, B1) if A.shape[0] else D11

    def at_zero(c):
        lam = np.linalg.eigvals(M0 * c[rep])
        real = lam[(np.abs(lam.imag) <= 1e-9 * np.abs(lam)) & (lam.real > 0)].real
        return float(1 / real.max()) if real.size else np.inf

    if steps is None:
        steps = 400 if k == 1 else 150
    ts = np.linspace(0, t_max, steps + 1)[1:]
    ts = np.unique(np.r_[np.geomspace(t_max * 1e-6, t_max, 60), ts])

    def first(c, t_stop=np.inf):
        # the first scale along the ray t c at which a pole crosses; inf if
        # none up to t_stop (a ray beyond the best one found cannot win)
        t0 = at_zero(c)
        t_stop = min(t_stop, t0 if t0 <= t_max else np.inf)
        crossing = scan_ray(c, t_stop)
        return min(crossing, t0) if t0 <= t_max else crossing

    def scan_ray(c, t_stop):
        # the points examined are those whose predecessor lies below t_stop,
        # in chunks of _SCAN_CHUNK (one stacked eigenvalue call each)
        if not t_stop > 0:
            return np.inf
        last = min(int(np.searchsorted(ts, t_stop, side="left")), ts.size - 1)
        for start in range(0, last + 1, _SCAN_CHUNK):
            chunk = ts[start:min(start + _SCAN_CHUNK, last + 1)]
            hit = np.flatnonzero(_abscissas(A, B1, C1, D11, chunk[:, None] * c[rep]) > 0)
            if hit.size:
                j = start + int(hit[0])
                lo, hi = (ts[j - 1] if j else 0.0), ts[j]
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    if alpha(mid, c) > 0:
                        hi = mid
                    else:
                        lo = mid
                    if hi - lo <= 1e-12 * hi:
                        break
                return hi
        return np.inf

    if k == 1:
        dirs = [np.array([1.0]), np.array([-1.0])]
        tt = [first(c) for c in dirs]
        i = int(np.argmin(tt))
        return float(tt[i]), tt[i] * dirs[i]

    if k == 2:
        ds = [np.array([1.0, u]) for u in np.linspace(-1, 1, rays // 4 + 1)] \
            + [np.array([-1.0, u]) for u in np.linspace(-1, 1, rays // 4 + 1)] \
            + [np.array([u, 1.0]) for u in np.linspace(-1, 1, rays // 4 + 1)] \
            + [np.array([u, -1.0]) for u in np.linspace(-1, 1, rays // 4 + 1)]
    else:   # every vertex plus random points of the faces (seeded)
        rng = np.random.default_rng(0)
        verts = np.array(np.meshgrid(*([[-1.0, 1.0]] * k))).reshape(k, -1).T
        faces = rng.uniform(-1, 1, size=(rays, k))
        faces[np.arange(rays), rng.integers(0, k, rays)] = rng.choice([-1.0, 1.0], rays)
        ds = list(verts) + list(faces)
    tt = np.full(len(ds), np.inf)
    for j, c in enumerate(ds):
        tt[j] = first(c, np.min(tt))
    i = int(np.argmin(tt))
    best_t, best_c = tt[i], ds[i]
    if k == 2 and np.isfinite(best_t):
        # refine over the direction on the face of the best ray; a corner
        # lies on two faces, and the minimum may be on either of them
        c0 = ds[i]
        step = 2.0 / (rays // 4)
        for face in np.flatnonzero(np.abs(c0) == 1.0):
            other = 1 - int(face)

            def along(u, other=other):
                c = c0.copy()
                c[other] = np.clip(u, -1, 1)
                return min(first(c, best_t), 2 * best_t)
            u0 = c0[other]
            r = minimize_scalar(along, bounds=(max(-1, u0 - step), min(1, u0 + step)),
                                method="bounded", options={"xatol": 1e-6})
            if r.fun < best_t:
                best_c = c0.copy()
                best_c[other] = np.clip(r.x, -1, 1)
                best_t = float(r.fun)
    return float(best_t), best_t * best_c


def _check_margin_args(M11, blk, omega, check, rtol):
    """real_stability_margin's arguments, checked before any work (as SciPy's
    ``_are_validate_args``): the system, the block matrix, the tolerance and
    the grid, each by the package's one check (``_validate``)."""
    sys = as_statespace(M11, "M11")
    check_blk(blk)
    as_positive_float(rtol, "rtol")
    # the package's one shape check of M against blk (mussv and mu_peak use it)
    check_blk(blk, (sys.noutputs, sys.ninputs), what="Parameter M11")
    b = np.asarray(blk, int).reshape(-1, 2)
    check_choice(check, "check", ("raise", "flag"),
                 "what a disagreement of the two margins does")
    # no grid (None, or an empty one): only 0, infinity and the roots are evaluated
    w = (np.zeros(0) if omega is None or (isinstance(omega, (list, tuple, np.ndarray))
                                          and np.size(omega) == 0)
         else check_frequencies(omega))
    bad = unstable_poles(sys.A)
    if bad.size:
        raise ValueError(f"Parameter M11 has unstable poles at {format_poles(bad)}: a "
                         "robust-stability margin is only defined around a stable "
                         "closed loop. Stabilise the nominal loop first.")
    return sys, b, w


def _pole_on_axis(A, B1, C1, D11, delta, sizes, freq, rtol=1e-6) -> bool:
    """Whether the real parameters ``delta`` put a pole of the loop at ``j freq``."""
    if not np.isfinite(freq) or delta is None or np.size(delta) != len(sizes):
        return False
    Acl = _close_real_loop(A, B1, C1, D11, np.repeat(np.asarray(delta, float), sizes))
    if Acl is None:
        return False
    lam = np.linalg.eigvals(Acl)
    return bool(np.min(np.abs(lam - 1j * freq)) <= rtol * max(1.0, freq))


def real_stability_margin(M11, blk, omega=None, *, sweep=True, rtol=2e-3,
                          check="raise") -> RealMargin:
    """Real mu of the uncertainty channels, evaluated where it lives, and confirmed by poles.

    Real mu is discontinuous in frequency: for one real scalar it is
    ``|M11(jw)|`` where ``M11(jw)`` is real and 0 elsewhere, so a log grid
    usually sees nothing but the neighbourhood of ``omega = 0`` (which it
    does not contain either). This function evaluates it

    * at ``omega = 0`` and at ``omega = inf`` (``M11(inf) = D11``);
    * for one real scalar, at every frequency where ``M11(jw)`` has a real
      eigenvalue: for a 1x1 block the imaginary-axis zeros of
      ``M11(s) - M11(-s)`` (a generalized eigenvalue problem, no grid) united
      with the sign changes of ``Im M11`` on a dense grid (Brent's method);
      for a repeated scalar ``[-r, 0]``, the sign changes of the imaginary
      parts of the eigenvalues of ``M11(jw)`` on the dense grid;
    * for two real scalars, exactly at every frequency of a dense grid
      (a real quadratic, see ``_two_scalars``); between its jumps, which
      happen only where the quadratic's discriminant changes sign (found by
      Brent's method and evaluated), real mu is continuous, and each local
      maximum of the grid is refined by a bounded search;
    * for any other structure, by the upper bound of
      :func:`fourdof_edu.mu.mussv` at 0, infinity and the dense grid, for
      three or more real scalars also at the crossings of each diagonal
      channel and at the frequency where the sweep's pole crosses; certified
      only if that bound meets the sweep (complex blocks in the uncertainty
      cannot be swept: never certified).

    The margin is then confirmed by :func:`pole_sweep_margin`: the real
    parameters themselves are closed around the loop, the box is scaled,
    and the first scale where a pole reaches the imaginary axis is found by
    bisection on the poles' real parts.

    Parameters
    ----------
    M11 : control.StateSpace
        The closed loop from the uncertainty inputs to the uncertainty
        outputs (stable).
    blk : array_like
        Block structure of the uncertainty alone, e.g. ``[[-1, 0]]``.
    omega : array_like, optional
        The design's grid: evaluated too, and used for ``grid_mu``.
    sweep : bool, optional
        Confirm by the pole sweep (only for real scalar structures).
    rtol : float, optional
        Largest relative disagreement between the two margins.
    check : {'raise', 'flag'}
        On a contradiction (the sweep destabilises the loop inside the
        margin, or the exact methods and the sweep disagree) raise
        :class:`RealMarginMismatch` (default) or return with
        ``certified=False`` and a warning. mussv's bound above the sweep is
        not a contradiction: ``certified`` is False and the two margins
        bracket the true one.

    Returns
    -------
    RealMargin

    Raises
    ------
    RealMarginMismatch
        If ``check='raise'`` and the pole sweep disagrees with the
        frequency-domain margin by more than ``rtol``.
    ValueError
        Sizes that do not match ``blk``, an unstable ``M11``, bad ``omega``
        or ``check``.

    Notes
    -----
    What can still be missed, and what guards it: two sign changes of
    ``Im M11`` (or of the discriminant) closer together than the dense grid's
    spacing are invisible to the scan; for one 1x1 scalar the pencil finds
    them anyway, and in every case the pole sweep, which uses no frequency
    at all, would disagree and raise. The sweep itself scans each ray on a
    fixed grid of scales, so a window of instability narrower than
    ``t_max / steps`` could escape it; then the frequency method would
    disagree. The dense grid spans two decades beyond the loop's poles
    and the design grid on each side.

    Examples
    --------
    A loop ``L = 2/(s+1)^3`` with a real gain error ``(1 + delta)``: the
    closed loop ``(s+1)^3 + 2 (1 + delta)`` is stable for
    ``-1.5 < delta < 3`` (Routh), so the margin is 1.5 and real mu 2/3,
    attained at ``omega = 0``:

    >>> import control
    >>> s = control.tf('s')
    >>> L = 2 / (s + 1) ** 3
    >>> m = real_stability_margin(control.ss(-L / (1 + L)), [[-1, 0]], [0.1, 1, 10])
    >>> round(m.mu, 6), m.frequency, round(m.margin, 6), round(m.sweep_margin, 6)
    (0.666667, 0.0, 1.5, 1.5)
    """
    sys, b, w = _check_margin_args(M11, blk, omega, check, rtol)
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    sizes = _real_scalar_sizes(b)
    fr = _response(A, B, C, D)
    two = _memo(lambda x: _two_scalars(fr(x)))
    if not w.size:
        grid_mu = 0.0
    elif sizes == [1, 1]:      # exact per frequency, and much cheaper than mussv's bound
        grid_mu = max(two(x)[0] for x in w)
    else:
        grid_mu = float(np.max(mussv(sys, b, w, lower=False).upper))
    scan = _scan_grid(A, w)
    extra = [0.0] + ([np.inf] if np.any(D) else [])

    if sizes is not None and len(sizes) == 1:
        method = "crossings"
        if sizes[0] == 1:
            extra += list(_siso_crossings(A, B, C, D, scan))
        else:   # a repeated scalar: sign changes of Im of every eigenvalue on the scan
            # eigenvalues are tracked by sorting on the real part, which can
            # swap them; the dense scan and the sweep below guard against it
            ev = np.array([np.sort_complex(np.linalg.eigvals(fr(x))) for x in scan])
            for j in range(ev.shape[1]):
                im = ev[:, j].imag
                for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
                    extra.append(brentq(lambda x: np.sort_complex(np.linalg.eigvals(fr(x)))[j].imag,
                                        scan[i], scan[i + 1], xtol=1e-14))
        freqs = np.unique(np.r_[extra])
        vals = [_one_scalar(fr(x), sizes[0]) for x in freqs]
    elif sizes is not None and sizes == [1, 1]:
        method = "two-scalars"

        def disc(x):
            M = fr(x)
            a, bb, c = M[0, 0], M[1, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
            al, be, ga = np.imag(a * np.conj(c)), -np.imag(a * np.conj(bb) + np.conj(c)), -np.imag(bb)
            return float(be * be - 4 * al * ga)
        dv = np.array([disc(x) for x in scan])
        for i in np.flatnonzero(np.sign(dv[:-1]) * np.sign(dv[1:]) < 0):
            r = brentq(disc, scan[i], scan[i + 1], xtol=1e-15, rtol=1e-14)
            extra += [r, r * (1 - 1e-9), r * (1 + 1e-9)]
        mus = np.array([two(x)[0] for x in scan])
        for lo, hi in _local_maxima(mus):       # refine each local maximum of the grid
            r = minimize_scalar(lambda lx: -two(10 ** lx)[0],
                                bounds=(np.log10(scan[lo]), np.log10(scan[hi])),
                                method="bounded", options={"xatol": 1e-10})
            extra.append(10 ** r.x)
        freqs = np.unique(np.r_[extra, scan])
        vals = [two(x) for x in freqs]
    else:
        method = "mussv"
        if sizes is not None and all(r == 1 for r in sizes):
            # where one parameter alone can act (the others at 0)
            for j in range(len(sizes)):
                extra += list(_siso_crossings(A, B[:, j:j + 1], C[j:j + 1], D[j:j + 1, j:j + 1], scan))
        freqs = np.unique(np.r_[extra, scan])
        stack = np.array([fr(x) for x in freqs])
        res = mussv(stack, b, lower=False)       # the upper bound is all that is used
        vals = [(float(u), np.zeros(len(b))) for u in np.atleast_1d(res.upper)]
    i = int(np.argmax([v[0] for v in vals]))
    mu_val, dvec = float(vals[i][0]), np.asarray(vals[i][1], float)
    if method == "mussv":      # an upper bound: the grid's value is one too
        mu_val = max(mu_val, grid_mu)
    freq = float(freqs[i])
    margin = 1 / mu_val if mu_val > 0 else np.inf
    sweep_margin = sweep_delta = None
    certified = False
    if sweep and sizes is not None:
        t_max = 1.5 * margin if np.isfinite(margin) else 1e4
        sweep_margin, sweep_delta = pole_sweep_margin(A, B, C, D, sizes, t_max)
        mu_sweep = 1 / sweep_margin if np.isfinite(sweep_margin) else 0.0
        if method == "mussv" and np.isfinite(sweep_margin):
            # the bound must hold where the sweep's pole crosses, too: evaluate it there
            wx = _crossing_frequency(A, B, C, D, sizes, sweep_delta)
            ux = float(np.atleast_1d(mussv(fr(wx)[None], b, lower=False).upper)[0])
            if ux > mu_val:
                mu_val, freq, margin = ux, wx, 1 / ux
                extra.append(wx)
        certified = abs(mu_sweep - mu_val) <= rtol * max(mu_val, mu_sweep)
        # mussv's value is an upper bound and the sweep's a lower one (a
        # parameter it found destabilises): a bound above the sweep is
        # conservatism, the true margin lies between the two, and the margin
        # returned (1/mu) is the safe end. Only a sweep above the bound, or
        # any disagreement of the exact methods, is a contradiction.
        bracketed = method == "mussv" and mu_sweep <= mu_val * (1 + rtol)
        if not certified and method != "mussv" and mu_val > mu_sweep:
            # the sweep found its crossing later than the exact method: it
            # counts a pole as unstable only beyond the eigenvalue rounding
            # slack, which is large for a loop of large gains (||A_cl| of
            # 1e10 for an H-infinity controller). Confirm the exact method's
            # parameters directly: closed around the loop, they must put a
            # pole on the axis at the frequency found.
            certified = _pole_on_axis(A, B, C, D, dvec, sizes, freq)
        if not certified and not bracketed:
            msg = (f"Real robust-stability margins disagree: real mu {mu_val:.6g} at "
                   f"{freq:.6g} rad/s (margin {margin:.6g}) but the closed-loop poles "
                   f"reach the imaginary axis at a box scale of {sweep_margin:.6g} "
                   f"(mu {mu_sweep:.6g}, parameters {np.round(sweep_delta, 6).tolist()}). "
                   f"One of the two missed a destabilising parameter; do not use either.")
            if check == "raise":
                raise RealMarginMismatch(msg)
            warnings.warn(msg, RuntimeWarning, stacklevel=2)
    return RealMargin(mu=mu_val, frequency=freq, margin=margin,
                      delta=dvec, sweep_margin=sweep_margin, sweep_delta=sweep_delta,
                      grid_mu=grid_mu, frequencies=np.unique(np.r_[extra]),
                      method=method, certified=bool(certified))


@dataclass(frozen=True)
class RealMuResult:
    """Robust performance and stability of a design with real and with complex blocks.

    Attributes
    ----------
    real, complex : fourdof_edu.mu.MuResult
        Bounds on the frequency grid with the uncertainty blocks as real
        scalars and as complex blocks (as the thesis could compute them).
    blk_real, blk_complex : numpy.ndarray
    peak_real, peak_complex : float
        Peaks of the upper bounds over the grid, ``omega = 0``, infinity
        (where the loop has a direct feedthrough) and the frequency where
        the real robust-stability mu peaks.
    peak_real_frequency : float
        Where ``peak_real`` is attained.
    conservatism : float
        ``peak_complex / peak_real``: how much the complex model overstates
        the real uncertainty.
    worst : numpy.ndarray
        Worst-case real parameters (see :func:`worst_case_parameters`).
    stability_real : float
        Real mu of the uncertainty channels alone (robust stability), from
        :func:`real_stability_margin`: evaluated at 0, infinity and where it
        jumps, and confirmed by a sweep of the closed-loop poles.
    stability_complex : float
        The same with complex blocks, over the grid, ``omega = 0``, infinity
        (with a feedthrough) and ``stability.frequency``, so never below the
        real value.
    stability_real_grid : float
        What a grid evaluation of the real robust-stability mu reports (the
        artefact this module used to return), for comparison.
    stability : RealMargin
        The full robust-stability result: frequency, margin, destabilising
        parameters, the pole sweep's margin.
    """

    real: object
    complex: object
    blk_real: np.ndarray
    blk_complex: np.ndarray
    peak_real: float
    peak_complex: float
    conservatism: float
    worst: np.ndarray
    stability_real: float
    stability_complex: float
    peak_real_frequency: float = np.nan
    stability_real_grid: float = np.nan
    stability: object = None


def real_mu(design, result, omega=None, *, check="raise", rtol=2e-3) -> RealMuResult:
    """Analyse a synthesised design with real and with complex uncertainty.

    Robust performance: mixed mu (:func:`fourdof_edu.mu.mussv`) on the grid
    and at ``omega = 0`` (and infinity where the closed loop has a direct
    feedthrough). Robust stability: :func:`real_stability_margin` on the
    uncertainty channels, confirmed by a sweep of the closed-loop poles
    over the box of real parameters; a disagreement raises
    :class:`RealMarginMismatch` (``check='raise'``) or is flagged
    (``check='flag'``: ``stability.certified`` is False, with a warning).

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
    omega : array_like, optional
        Frequencies; default the design's grid.
    check : {'raise', 'flag'}, optional
    rtol : float, optional
        Tolerance of the agreement between the margin and the pole sweep.

    Returns
    -------
    RealMuResult

    Examples
    --------
    >>> from fourdof_edu import designs
    >>> d = designs.build('pendulum-input')
    >>> r = real_mu(d, d.synthesize('hinf'))
    >>> bool(r.peak_real <= r.peak_complex * (1 + 1e-9)), r.stability.certified
    (True, True)
    """
    w = design.omega if omega is None else np.asarray(omega, float)
    bc = np.asarray(design.blk, int)
    br = real_blk(bc)
    CL = result.CL
    H = freqresp(CL, w, "result.CL")                    # (N, z, w)
    mc = mussv(H, bc, w)
    mr = mussv(H, br, w)
    # robust stability: the uncertainty channels only
    nw = int(sum(abs(r) for r, c in bc[:-1]))
    nz = int(sum(c if c else abs(r) for r, c in bc[:-1]))
    M11 = control.ss(CL.A, CL.B[:, :nw], CL.C[:nz, :], CL.D[:nz, :nw])
    rs = real_stability_margin(M11, br[:-1], w, rtol=rtol, check=check)
    # off the grid: omega = 0, infinity (if D is not 0) and the frequency of
    # the real robust-stability peak, for robust performance (the
    # performance block smooths mixed mu, but a grid misses these points)
    # and for the complex robust-stability mu (never below the real one at
    # the same frequency)
    extra = np.unique([0.0, rs.frequency if np.isfinite(rs.frequency) else 0.0])
    He = freqresp(CL, extra, "result.CL")
    if np.any(CL.D):
        He = np.concatenate([He, CL.D[None].astype(complex)])
        extra = np.r_[extra, np.inf]
    ue_r = np.atleast_1d(mussv(He, br, lower=False).upper)
    ue_c = np.atleast_1d(mussv(He, bc, lower=False).upper)
    H11 = np.concatenate([H[:, :nz, :nw], He[:, :nz, :nw]])
    sc = float(np.max(mussv(H11, bc[:-1], lower=False).upper))
    allr = np.r_[mr.upper, ue_r]
    allw = np.r_[w, extra]
    j = int(np.argmax(allr))
    pr = float(allr[j])
    pc = float(max(np.max(mc.upper), np.max(ue_c)))
    return RealMuResult(real=mr, complex=mc, blk_real=br, blk_complex=bc,
                        peak_real=pr, peak_complex=pc,
                        conservatism=pc / pr if pr > 0 else np.inf,
                        worst=worst_case_parameters(mr, br),
                        stability_real=rs.mu, stability_complex=sc,
                        peak_real_frequency=float(allw[j]),
                        stability_real_grid=rs.grid_mu, stability=rs)
