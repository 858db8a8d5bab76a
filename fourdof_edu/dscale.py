"""D-scale fitting: step 3 of DK-iteration (thesis 4.4.2).

:func:`fit_dscale` (mu-Tools ``musynfit``, thesis Appendix A) approximates
the frequency-by-frequency D-scales of a mu analysis by a dynamic system
D(s); :mod:`fourdof_edu.dk` runs the loop around it.

Fitting a D-scale
-----------------
Step 2 yields only the *magnitude* ``d_k = |D(j w_k)|`` at the grid
frequencies: a D-scale commutes with the uncertainty block, so any phase
(and any sign) would do. Step 4 needs a system D(s) such that both D(s) and
D(s)^-1 are stable and proper: D must be **stable, minimum phase and
biproper** (as many zeros as poles, nonzero D-term). Only its magnitude
matters, so the fit is a magnitude-only fit, and the phase follows from
minimum phase.

The D-scales of a DK-iteration span many decades (frequencies of 1e-4 to
1e4 rad/s, magnitudes of 1e-3 to 1e3), and the error that matters is the
*relative* one, so the fit is made on the logarithm of the magnitude:

``log-ls`` (default)
    minimise ``sum_k (weights_k * (log|D(j w_k)| - log d_k))**2``;
``log-chebyshev``
    minimise ``max_k weights_k * |log|D(j w_k)| - log d_k|`` (minimax in dB).

The fit runs in two stages.

*Initial fits (linear).* ``|D(jw)|^2 = F(w^2)`` is a rational function of
``lambda = w^2`` with ``n`` poles and ``n`` zeros. Vector fitting
(Gustavsen and Semlyen, 1999) finds the poles of ``F`` from the data
``d_k^2`` by a sequence of linear least-squares problems, the
Sanathanan-Koerner iteration written in a partial-fraction basis, which
(unlike the monomial basis) stays well conditioned over many decades; the
zeros of ``F`` are found the same way, as the poles of ``1/F``. Spectral
factorisation then maps every root ``r`` of F in the lambda-plane to the
left half-plane root ``s = -sqrt(-r)`` of D(s). Two more starts need no
linear fit: poles and zeros spread along the frequency axis, and a fit
grown one pole-zero pair at a time from the best constant.

*Refinement (nonlinear).* D(s) is written as a gain times a cascade of
sections ``(s/w)^2 + 2 zeta (s/w) + 1`` (and one ``s/w + 1`` when the order
is odd) in its numerator and denominator, parametrised by ``log w`` and
``log zeta``. Every value of these parameters gives roots strictly in the
open left half-plane (a damping ``zeta > 1`` gives two real roots), so the
log-magnitude error is minimised by ``scipy.optimize.least_squares`` over
parameters that cannot leave the set of stable, minimum-phase systems. The
bound ``zeta >= 1e-3`` keeps every root away from the imaginary axis, and
bounds plus a penalty keep the roots within two decades of the data's
frequency range. Each start is refined briefly and the best one to
convergence. The log-Chebyshev fit then minimises the largest error by
sequential linear programming, from the least-squares fit and from the
best constant.

*Realisation.* The result is built as a cascade of biproper first- and
second-order sections, never as expanded polynomials, then balanced
(equal, diagonal Gramians) when that is well defined, and checked on a
dense frequency grid against the factored magnitude formula. The balanced
form keeps general-purpose frequency-response evaluators (SLICOT tb05ad
in python-control) accurate on D-scales spanning many decades.

A fit of order ``n`` has ``2 n + 1`` free parameters (so it needs at least
``2 n + 2`` points) and is never worse than the best constant. mu-Tools'
``musynfit`` asks for the order interactively; here the caller passes it
(``dkiter`` passes its own).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
import control

from ._validate import (as_real_vector, check_choice, check_count,
                        check_frequencies, describe,
                        freqresp)
from .lti import cascade

__all__ = ["DScaleFitResult", "fit_dscale", "fit_dscale_info"]

#: Largest order of a fitted D-scale (mu-Tools allows up to about this too).
MAX_ORDER = 8
#: The fitting criteria of :func:`fit_dscale_info`.
METHODS = ("log-ls", "log-chebyshev")

# Every fitted section has damping zeta >= _ZETA_MIN, which keeps its roots
# clear of the imaginary axis (relative damping of at least 1e-3).
_ZETA_MIN = 1e-3
# Roots stay within this factor beyond the data's frequency range: a D-scale
# has no business far beyond it, and far roots would make the augmented
# plant of step 4 stiff. Natural frequencies are box-bounded to that range;
# the real roots of an overdamped section are kept in it by a penalty (see
# _root_excess).
_FREQ_MARGIN = 1e2
# Weight of the penalty on roots beyond the range in the log-Chebyshev cost
# (a root 10 % beyond costs as much as 0.87 dB more of largest error).
_CHEB_PENALTY = 10.0
# Function evaluations allowed to each starting point before the best one
# is refined to convergence. The brief refinements only rank the starts
# (an order-4 fit refines 15 of them: 3 linear starts and 12 in
# _grow_order), and with 60 evaluations they were the largest share of a
# DK-iteration's time. On the six D-scale data sets of the first iteration
# of pendulum-input, pendulum-nd, pendulum-output-uncertainty and
# article-complete, 15 evaluations picked a start that converged to the
# same least-squares cost (6 digits) as 60 did; 20 keeps a margin
# (benchmarks/dk.py --profile measures the time).
_START_BUDGET = 20
# A complex number counts as real when |imag| <= _REAL_TOL * |value|.
_REAL_TOL = 1e-9
# Largest span of the fitted magnitudes, in decades (max/min <= 1e12): a
# realisation of D(s) loses about eps * max|D| / min|D| of relative accuracy
# (see _realise), 1e-4 at this span, and no D-scale of a DK-iteration needs
# more (dkiter pulls its scales together and clips them, see fourdof_edu.dk).
_MAG_DECADES = 12.0
# Relative error of the realisation against the factored magnitude formula
# beyond which _realise reports a bug, on top of the unavoidable
# _REALISE_SLACK * eps * (max|D| / min|D|) over the checked band.
_REALISE_TOL = 1e-6
_REALISE_SLACK = 1e3
_REALISE_TOL_MAX = 1e-3     # ... but never more than this


@dataclass(frozen=True)
class DScaleFitResult:
    """Result of :func:`fit_dscale_info`.

    Attributes
    ----------
    system : control.StateSpace
        The fitted D-scale: SISO, continuous time, ``order`` states, stable,
        minimum phase and biproper (nonzero D-term).
    error_db_max, error_db_rms : float
        Largest and root-mean-square error ``20 log10(fitted/magnitude)`` over
        the data points, in dB (unweighted, whatever the fit's weights).
    omega, magnitude : numpy.ndarray
        The data that were fitted (frequencies in rad/s, magnitudes).
    fitted_magnitude : numpy.ndarray
        ``|system(j omega)|`` at the data frequencies.
    order : int
        Number of states of ``system`` (the order that was asked for).
    method : str
        The criterion that was minimised, ``'log-ls'`` or ``'log-chebyshev'``.
    """

    system: control.StateSpace
    error_db_max: float
    error_db_rms: float
    omega: np.ndarray
    magnitude: np.ndarray
    fitted_magnitude: np.ndarray
    order: int
    method: str


# ----------------------------------------------------------------------------
# input checking
# ----------------------------------------------------------------------------

def check_order(order) -> int:
    """The order of one D-scale fit, 0 to :data:`MAX_ORDER` (the package's
    one count check, :func:`fourdof_edu._validate.check_count`)."""
    return check_count(
        order, "order", "the poles and zeros of a D-scale fit", low=0,
        high=MAX_ORDER,
        hint="Higher-order D-scales make the augmented plant and the "
        "controller of DK-iteration grow by twice the order per scale; fit a "
        "smoother D-scale or reduce the controller afterwards.")


def _check_data(omega, magnitude, order, weights, method):
    """Validated ``(omega, magnitude, order, weights, method)``."""
    # a logarithmic frequency axis: no 0, increasing
    omega = check_frequencies(omega, allow_zero=False, increasing=True)
    if magnitude is None:
        raise TypeError("Parameter magnitude should be a sequence of real "
                        "numbers, but got None.")
    if np.iscomplexobj(np.asarray(magnitude)):
        raise TypeError(
            "Parameter magnitude should contain real, positive magnitudes, but "
            f"got {describe(np.asarray(magnitude))}. A D-scale fit uses the "
            "magnitude only: pass np.abs(values).")
    magnitude = as_real_vector(magnitude, "magnitude", allow_empty=False)
    if magnitude.size != omega.size:
        raise ValueError(
            f"Parameter magnitude has length {magnitude.size} but should have "
            f"the same length as omega ({omega.size}): one magnitude per "
            "frequency.")
    bad = np.flatnonzero(magnitude <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"Parameter magnitude should contain only positive values, but "
            f"magnitude[{k}] = {float(magnitude[k])!r}. A D-scale is a positive "
            "gain; its logarithm is fitted, so zero is not allowed either: "
            "drop those frequencies or pass np.abs(values).")
    span = np.log10(magnitude.max()) - np.log10(magnitude.min())
    if span > _MAG_DECADES:
        raise ValueError(
            f"Parameter magnitude spans {span:.3g} decades (from "
            f"{float(magnitude.min()):.3g} to {float(magnitude.max()):.3g}), but "
            f"fit_dscale accepts at most {_MAG_DECADES:g} decades "
            f"(max/min <= 1e{_MAG_DECADES:g}): a state-space D(s) in double "
            "precision loses about eps * max/min of its relative accuracy. "
            "Clip the magnitudes first, e.g. m = np.exp(np.median(np.log(mag))); "
            "np.clip(mag, m / 1e5, m * 1e5) (mussv returns extreme D-scales "
            "where the infimum of its bound is approached only as a scale "
            "goes to 0; there the scale does not matter).")
    n = check_order(order)
    if weights is None:
        weights = np.ones_like(omega)
    else:
        weights = as_real_vector(weights, "weights")
        if weights.size != omega.size:
            raise ValueError(
                f"Parameter weights has length {weights.size} but should have "
                f"the same length as omega ({omega.size}), or be None.")
        bad = np.flatnonzero(weights < 0)
        if bad.size:
            k = int(bad[0])
            raise ValueError(
                f"Parameter weights should be >= 0, but weights[{k}] = "
                f"{float(weights[k])!r}. A weight multiplies the error at its "
                "frequency; use 0 to ignore a point.")
        weights = weights / weights.max() if weights.max() > 0 else weights
    n_used = int(np.count_nonzero(weights > 0))
    needed = 2 * n + 2
    if n_used < needed:
        where = "data points" if n_used == omega.size else "points with a positive weight"
        raise ValueError(
            f"A fit of order {n} has {2 * n + 1} free parameters ({n} poles, "
            f"{n} zeros and a gain), so it needs at least {needed} {where}, "
            f"but there are {n_used}. Lower the order or use more "
            "frequencies.")
    check_choice(method, "method", METHODS,
                 "the fit's error measure: least squares or Chebyshev on the "
                 "log-magnitude")
    return omega, magnitude, n, weights, method


# ----------------------------------------------------------------------------
# the model: log|D(jw)| of a cascade of sections
# ----------------------------------------------------------------------------
#
# Frequencies are normalised by w0, the geometric centre of the data, and
# x = log(w / w0). Parameter vector, for order n = 2 q + f (f = 0 or 1):
#
#   theta = [kappa,                          log of the DC gain
#            log w, log zeta  (q times),     numerator second-order sections
#            log w            (f times),     numerator first-order section
#            log w, log zeta  (q times),     denominator second-order sections
#            log w            (f times)]     denominator first-order section
#
# with sections normalised to unit DC gain: (s/w)^2 + 2 zeta (s/w) + 1 and
# s/w + 1. Then log|D(jw)| = kappa + sum(numerator) - sum(denominator).

def _layout(n: int):
    q, f = divmod(n, 2)
    half = 2 * q + f
    return q, f, half


def _section_terms(x, logw, logz):
    """log|section(jw)| and its derivatives w.r.t. log w and log zeta.

    ``logz`` is None for a first-order section ``s/w + 1``.
    """
    u2 = np.exp(2.0 * (x - logw))                    # (w / w_section)^2
    if logz is None:
        value = 0.5 * np.log1p(u2)
        return value, -u2 / (1.0 + u2), None
    z2 = np.exp(2.0 * logz)
    Q = (1.0 - u2) ** 2 + 4.0 * z2 * u2              # |section(jw)|^2
    value = 0.5 * np.log(Q)
    d_logw = (2.0 * u2 * (1.0 - u2) - 4.0 * z2 * u2) / Q
    d_logz = 4.0 * z2 * u2 / Q
    return value, d_logw, d_logz


def _model(theta, x, n, jac=False):
    """log|D(jw)| at x = log(w/w0); with ``jac`` also d/d theta.

    The second-order sections of each half are evaluated together, one
    array operation for all of them (this function and its Jacobian are
    most of the work of every least-squares step); the terms are summed in
    the order of the sections.
    """
    q, f, half = _layout(n)
    value = np.full_like(x, theta[0])
    J = np.zeros((x.size, theta.size)) if jac else None
    if jac:
        J[:, 0] = 1.0
    for sign, start in ((1.0, 1), (-1.0, 1 + half)):
        if q:
            k = start + 2 * np.arange(q)
            u2 = np.exp(2.0 * (x[:, None] - theta[k][None, :]))   # (N, q)
            z2 = np.exp(2.0 * theta[k + 1])[None, :]
            Q = (1.0 - u2) ** 2 + 4.0 * z2 * u2                     # |section(jw)|^2
            v = 0.5 * np.log(Q)
            for i in range(q):
                value += sign * v[:, i]
            if jac:
                J[:, k] = sign * ((2.0 * u2 * (1.0 - u2) - 4.0 * z2 * u2) / Q)
                J[:, k + 1] = sign * (4.0 * z2 * u2 / Q)
        if f:
            k = start + 2 * q
            v, dw, _ = _section_terms(x, theta[k], None)
            value += sign * v
            if jac:
                J[:, k] = sign * dw
    return (value, J) if jac else value


def _bounds(n, x):
    """Box bounds on theta (see _ZETA_MIN, _FREQ_MARGIN)."""
    q, f, half = _layout(n)
    lo_w = x[0] - np.log(_FREQ_MARGIN)
    hi_w = x[-1] + np.log(_FREQ_MARGIN)
    log_zeta_max = 0.5 * (hi_w - lo_w) - np.log(2.0)
    lo, hi = [-np.inf], [np.inf]
    for _ in range(2):
        lo += [lo_w, np.log(_ZETA_MIN)] * q + [lo_w] * f
        hi += [hi_w, log_zeta_max] * q + [hi_w] * f
    return np.array(lo), np.array(hi)


def _roots_to_theta_half(roots, n):
    """Section parameters (one half of theta) from n left half-plane roots.

    Complex pairs give one section each; real roots are paired, in order of
    size, into sections with zeta >= 1; an odd one out is the first-order
    section. Returns None if the roots do not fit that layout.
    """
    q, f, _ = _layout(n)
    roots = np.asarray(roots, dtype=complex)
    is_real = np.abs(roots.imag) <= _REAL_TOL * np.abs(roots)
    reals = np.sort(-roots[is_real].real)            # positive corner frequencies
    pairs = [r for r in roots[~is_real] if r.imag > 0]
    quads = []
    for r in pairs:
        w = abs(r)
        quads.append((w, -r.real / w))
    if 2 * len(pairs) + len(reals) != n or len(reals) % 2 != f:
        return None
    if f:
        # The first-order section takes the real root whose removal leaves
        # neighbours that are closest to each other (small zeta); the rest
        # are paired up in order.
        def spread(k):
            rest = np.log(np.delete(reals, k))
            return np.max(rest[1::2] - rest[0::2], initial=0.0)
        k = min(range(len(reals)), key=spread)
        first = reals[k]
        reals = np.delete(reals, k)
    for a, b in zip(reals[0::2], reals[1::2]):
        quads.append((np.sqrt(a * b), (a + b) / (2.0 * np.sqrt(a * b))))
    quads.sort()
    half = []
    for w, z in quads[:q]:
        half += [np.log(w), np.log(max(z, 1e-300))]
    if f:
        half.append(np.log(first))
    return half


def _clip(theta, n, x):
    lo, hi = _bounds(n, x)
    # Stay a hair inside the box: least_squares wants a strictly feasible start.
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    return np.clip(theta, lo + 1e-9 * span, hi - 1e-9 * span)


def _theta_from_roots(zeros, poles, n, x, target, wts):
    """Full theta from zeros and poles (None if they do not fit the layout).

    The gain is fitted in closed form."""
    num = _roots_to_theta_half(zeros, n)
    den = _roots_to_theta_half(poles, n)
    if num is None or den is None:
        return None
    theta = _clip(np.array([0.0] + num + den), n, x)
    e = target - _model(theta, x, n)
    theta[0] = np.sum(wts ** 2 * e) / np.sum(wts ** 2)
    return theta


def _theta_to_roots(theta, n):
    """(zeros, poles) of D(s) in the normalised frequency, as complex arrays."""
    q, f, half = _layout(n)
    out = []
    for start in (1, 1 + half):
        roots = []
        for i in range(q):
            w, z = np.exp(theta[start + 2 * i]), np.exp(theta[start + 2 * i + 1])
            if z >= 1.0:
                # two real roots with product w^2, each computed without
                # cancellation
                big = w * (z + np.sqrt(z * z - 1.0))
                roots += [-big, -w * w / big]
            else:
                im = w * np.sqrt(1.0 - z * z)
                roots += [complex(-z * w, im), complex(-z * w, -im)]
        if f:
            roots.append(-np.exp(theta[start + 2 * q]))
        out.append(np.array(roots, dtype=complex))
    return out[0], out[1]


# ----------------------------------------------------------------------------
# stage 1: vector fitting of |D(jw)|^2 as a rational function of lambda = w^2
# ----------------------------------------------------------------------------

def _split_poles(a):
    """Real poles and one member (imag > 0) of each complex pair."""
    a = np.asarray(a, dtype=complex)
    is_real = np.abs(a.imag) <= _REAL_TOL * np.abs(a)
    return a[is_real].real, a[~is_real & (a.imag > 0)]


def _pf_basis(lam, reals, pairs):
    """Real partial-fraction basis: 1/(lam - a) and, per pair, 2 Re, -2 Im."""
    cols = [1.0 / (lam - a) for a in reals]
    for a in pairs:
        g = 1.0 / (lam - a)
        cols += [2.0 * g.real, -2.0 * g.imag]
    return np.column_stack(cols) if cols else np.zeros((lam.size, 0))


def _pf_state_matrices(reals, pairs):
    """Real (A, b) with c^T (lam I - A)^-1 b equal to the basis above."""
    blocks, b = [], []
    for a in reals:
        blocks.append(np.array([[a]]))
        b.append(1.0)
    for a in pairs:
        blocks.append(np.array([[a.real, a.imag], [-a.imag, a.real]]))
        b += [2.0, 0.0]
    return scipy.linalg.block_diag(*blocks), np.array(b)


def _reflect_positive_real(r):
    """Move lambda-roots off the positive real axis (not spectrally factorable)."""
    r = np.asarray(r, dtype=complex).copy()
    bad = (np.abs(r.imag) <= _REAL_TOL * np.abs(r)) & (r.real >= 0)
    r[bad] = -np.maximum(np.abs(r[bad]), 1e-300)
    return r


def _lstsq_scaled(M, rhs):
    """Least squares with unit-norm columns (the basis spans many decades)."""
    scale = np.linalg.norm(M, axis=0)
    scale[scale == 0] = 1.0
    sol = np.linalg.lstsq(M / scale, rhs, rcond=None)[0]
    return sol / scale


def _vector_fit_poles(lam, F, wts, n, start_poles, iterations=15):
    """Poles (in lambda) of a rational fit F(lam) ~ d + sum r_i/(lam - a_i).

    Vector fitting: each step solves one linear least-squares problem for
    sigma(lam) F(lam) ~ p(lam), with sigma = 1 + sum rt_i/(lam - a_i) and
    p = d + sum r_i/(lam - a_i), and moves the poles a_i to the zeros of
    sigma (the Sanathanan-Koerner iteration in a partial-fraction basis).
    Rows are weighted by wts/F, so the relative error of F, about twice
    the error in log|D|, is minimised.
    """
    a = np.asarray(start_poles, dtype=complex)
    row = wts / F
    for _ in range(iterations):
        reals, pairs = _split_poles(a)
        Phi = _pf_basis(lam, reals, pairs)
        M = np.hstack([Phi, np.ones((lam.size, 1)), -F[:, None] * Phi]) * row[:, None]
        rt = _lstsq_scaled(M, F * row)[n + 1:]
        A, b = _pf_state_matrices(reals, pairs)
        new = _reflect_positive_real(np.linalg.eigvals(A - np.outer(b, rt)))
        if not np.all(np.isfinite(new)):
            return None
        done = np.allclose(np.sort_complex(new), np.sort_complex(a), rtol=1e-9, atol=0)
        a = new
        if done:
            break
    return a


def _spectral_factor(lam_roots):
    """Left half-plane s-roots with -s^2 = lambda-root (one per lambda-root)."""
    s = -np.sqrt(-np.asarray(lam_roots, dtype=complex))
    # sqrt returns Re >= 0, and Re = 0 only for a positive real lambda-root,
    # which was reflected before; keep even a tiny real part negative.
    s.real = np.minimum(s.real, -1e-300)
    return s


def _initial_guesses(x, target, wts, n):
    """Starting parameter vectors for the refinement.

    The poles of |D|^2 come from vector fitting |D|^2 and its zeros from
    vector fitting 1/|D|^2 (the zeros are the poles of the inverse): pole
    relocation is accurate over many decades, while the zeros of a fitted
    partial-fraction sum are not.
    """
    lam = np.exp(2.0 * x)
    F = np.exp(2.0 * target)
    corners = np.linspace(x[0], x[-1], n + 2)[1:-1]
    real_start = -np.exp(2.0 * corners)
    # Complex starting poles (advised for resonant data): conjugate pairs in
    # the lambda-plane at the corner magnitudes, i.e. lightly damped s-poles.
    cplx = []
    for c in corners[: n - n % 2: 2]:
        r = np.exp(2.0 * c) * np.exp(0.9j * np.pi)
        cplx += [r, np.conj(r)]
    if n % 2:
        cplx.append(real_start[-1])
    starts = []
    for start in (real_start, np.array(cplx)):
        with np.errstate(all="ignore"):
            poles = _vector_fit_poles(lam, F, wts, n, start)
            zeros = _vector_fit_poles(lam, 1.0 / F, wts, n, start)
        if poles is None or zeros is None:
            continue
        theta = _theta_from_roots(_spectral_factor(zeros), _spectral_factor(poles),
                                  n, x, target, wts)
        if theta is not None:
            starts.append(theta)
    # A start that needs no linear fit: poles and zeros interleaved along the
    # frequency axis, each zero below or above its pole following the data's
    # overall slope.
    slope = np.polyfit(x, target, 1, w=wts + 1e-300)[0]
    shift = 0.25 * (x[-1] - x[0]) / (n + 1) * (-1.0 if slope > 0 else 1.0)
    starts.append(_theta_from_roots(-np.exp(corners + shift) + 0j,
                                    -np.exp(corners - shift) + 0j,
                                    n, x, target, wts))
    return starts


# ----------------------------------------------------------------------------
# stage 2: nonlinear refinement
# ----------------------------------------------------------------------------

def _root_excess(theta, x, n, jac=False):
    """How far the roots of each second-order section reach beyond the range.

    The box bounds keep every natural frequency w within the data's range
    widened by _FREQ_MARGIN, but an overdamped section has real roots near
    2 zeta w and w / (2 zeta), which can lie far outside. Its roots lie
    within exp(log w +- asinh(zeta)) (asinh(zeta) >= arccosh(zeta), and it is
    smooth); the excess of that interval over the range, positive when it
    sticks out, is penalised.
    """
    q, f, half = _layout(n)
    lo = x[0] - np.log(_FREQ_MARGIN)
    hi = x[-1] + np.log(_FREQ_MARGIN)
    g, rows = [], []
    for start in (1, 1 + half):
        for i in range(q):
            k = start + 2 * i
            zeta = np.exp(theta[k + 1])
            reach = np.arcsinh(zeta)
            d_reach = zeta / np.sqrt(1.0 + zeta * zeta)
            for sign, edge in ((1.0, hi), (-1.0, lo)):
                g.append(sign * (theta[k] - edge) + reach)
                row = np.zeros(theta.size)
                row[k], row[k + 1] = sign, d_reach
                rows.append(row)
    g = np.array(g)
    if jac:
        return g, np.array(rows).reshape(len(rows), theta.size)
    return g


def _ls_residuals(theta, x, target, wts, n, jac=False):
    """Weighted log errors, then the penalty on roots beyond the range.

    With ``jac``, their Jacobian instead.
    """
    mu = 10.0 * np.sqrt(np.sum(wts ** 2))
    if not jac:
        e = wts * (_model(theta, x, n) - target)
        return np.concatenate([e, mu * np.maximum(_root_excess(theta, x, n), 0.0)])
    v, J = _model(theta, x, n, jac=True)
    g, G = _root_excess(theta, x, n, jac=True)
    active = (g > 0)[:, None]
    return np.vstack([wts[:, None] * J, mu * G * active])


def _ls_cost(theta, x, target, wts, n):
    return float(np.sum(_ls_residuals(theta, x, target, wts, n) ** 2))


def _refine_ls(theta0, x, target, wts, n, budget=None):
    """Least-squares refinement; ``budget`` caps the function evaluations."""
    lo, hi = _bounds(n, x)
    res = scipy.optimize.least_squares(
        lambda t: _ls_residuals(t, x, target, wts, n),
        theta0, jac=lambda t: _ls_residuals(t, x, target, wts, n, jac=True),
        bounds=(lo, hi), method="trf",
        x_scale="jac", ftol=1e-15, xtol=1e-15, gtol=1e-15,
        max_nfev=budget or 100 * theta0.size)
    return res.x


def _grow_order(x, target, wts, n):
    """Order-n fit built up one pole-zero pair at a time (a robust start).

    From the fit of order k - 1, a real zero and a real pole are added near
    the frequency of largest error: half a decade either side of it, in
    both orders, or both on it. The last start cancels, so it has the cost
    of order k - 1 and the refined fit of order k is never worse than that
    of order k - 1 (nor, in the end, than the best constant).
    """
    zeros = poles = np.zeros(0, dtype=complex)
    for k in range(1, n + 1):
        if k > 1:
            theta = _theta_from_roots(zeros, poles, k - 1, x, target, wts)
            e = wts * (_model(theta, x, k - 1) - target)
        else:
            e = wts * (target - np.sum(wts ** 2 * target) / np.sum(wts ** 2))
        xc = x[int(np.argmax(np.abs(e)))]
        best = None
        for shift in (0.5 * np.log(10.0), -0.5 * np.log(10.0), 0.0):
            z = np.append(zeros, -np.exp(xc + shift))
            p = np.append(poles, -np.exp(xc - shift))
            theta = _theta_from_roots(z, p, k, x, target, wts)
            if theta is None:
                continue
            theta = _refine_ls(theta, x, target, wts, k, budget=_START_BUDGET)
            cost = _ls_cost(theta, x, target, wts, k)
            if best is None or cost < best[0]:
                best = (cost, theta)
        zeros, poles = _theta_to_roots(best[1], k)
    return best[1]


def _chebyshev_cost(theta, x, target, wts, n):
    """Largest weighted log error plus the penalty on roots beyond the range."""
    e = wts * (_model(theta, x, n) - target)
    return float(np.max(np.abs(e))
                 + _CHEB_PENALTY * np.sum(np.maximum(_root_excess(theta, x, n), 0.0)))


def _refine_chebyshev(theta0, x, target, wts, n, iterations=100):
    """Minimise max_k wts_k |e_k| by sequential linear programming.

    At each step the errors are linearised, e + J step, and the linear
    program "minimise t subject to -t <= e + J step <= t" is solved (HiGHS)
    inside a trust region |step_i| <= radius (plus, with slack variables,
    the linearised penalty on roots beyond the range); the step is kept when
    the true cost falls, and the radius adapts to how well the linearisation
    predicted that fall.
    """
    lo, hi = _bounds(n, x)
    p = theta0.size
    N = x.size
    theta = theta0.copy()
    f = _chebyshev_cost(theta, x, target, wts, n)
    radius = 0.5
    for _ in range(iterations):
        v, J = _model(theta, x, n, jac=True)
        e, J = wts * (v - target), wts[:, None] * J
        g, G = _root_excess(theta, x, n, jac=True)
        m = g.size
        # variables: step (p), t, slack (m); minimise t + penalty * sum(slack)
        cost = np.concatenate([np.zeros(p), [1.0], np.full(m, _CHEB_PENALTY)])
        ones, zeros = np.ones((N, 1)), np.zeros((N, m))
        A_ub = np.vstack([np.hstack([J, -ones, zeros]),
                          np.hstack([-J, -ones, zeros]),
                          np.hstack([G, np.zeros((m, 1)), -np.eye(m)])])
        b_ub = np.concatenate([-e, e, -g])
        bounds = (list(zip(np.maximum(-radius, lo - theta), np.minimum(radius, hi - theta)))
                  + [(0.0, None)] * (1 + m))
        res = scipy.optimize.linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=bounds,
                                     method="highs")
        if res.status != 0:
            break
        predicted = f - res.fun
        if predicted <= 1e-8 * f:
            break
        step = res.x[:p]
        trial = theta + step
        f_trial = _chebyshev_cost(trial, x, target, wts, n)
        ratio = (f - f_trial) / predicted
        if ratio > 1e-2:
            theta, f = trial, f_trial
            if ratio > 0.75:
                radius = min(2.0 * radius, 4.0)
        else:
            radius = 0.25 * np.max(np.abs(step))
            if radius < 1e-12:
                break
    return theta


# ----------------------------------------------------------------------------
# realisation
# ----------------------------------------------------------------------------

def _section_ss(num, den):
    """Biproper section num(s)/den(s) as (A, B, C, D), num and den unit-DC.

    ``num`` and ``den`` are (w, zeta) for second order or (w, None) for first
    order. The section's DC gain is ``(w_num / w_den)^(order/2)``, so that its
    DC gain times its high-frequency gain is one (its gain is about one over
    its band), and its states are scaled so that B and C have equal norms.
    """
    (wz, zz), (wp, zp) = num, den
    if zp is None:
        # g (s/wz + 1)/(s/wp + 1) with g = sqrt(wz/wp):
        # = g wp/wz + g (1 - wp/wz) wp/(s + wp)
        g = np.sqrt(wz / wp)
        d = g * wp / wz
        rem = g * (1.0 - wp / wz) * wp             # residue at -wp
        beta = np.sqrt(abs(rem))
        A = np.array([[-wp]])
        B = np.array([[beta]])
        C = np.array([[rem / beta if beta else 0.0]])
        return A, B, C, np.array([[d]])
    # g ((s/wz)^2 + 2 zz s/wz + 1) / ((s/wp)^2 + 2 zp s/wp + 1), g = wz/wp,
    # written as d + (b1 s + b0)/(s^2 + 2 zp wp s + wp^2).
    g = wz / wp
    d = g * (wp / wz) ** 2
    b1 = g * wp ** 2 * (2.0 * zz / wz) - d * 2.0 * zp * wp
    b0 = g * wp ** 2 - d * wp ** 2
    # Scaled companion form: x1' = wp x2, x2' = -wp x1 - 2 zp wp x2 + u, so
    # that X1 = wp U/den, X2 = s U/den and the entries of A are wp and
    # 2 zp wp (no wp^2 as in the companion form).
    A = np.array([[0.0, wp], [-wp, -2.0 * zp * wp]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[b0 / wp, b1]])
    nc = np.linalg.norm(C)
    if nc > 0:
        t = np.sqrt(nc)                            # x -> x / t
        B, C = B * t, C / t
    return A, B, C, np.array([[d]])


def _sections(theta, n):
    """Biproper sections (A, B, C, D) of D(s), in normalised frequency."""
    q, f, half = _layout(n)
    num = [(np.exp(theta[1 + 2 * i]), np.exp(theta[2 + 2 * i])) for i in range(q)]
    den = [(np.exp(theta[1 + half + 2 * i]), np.exp(theta[2 + half + 2 * i]))
           for i in range(q)]
    # Pair numerator and denominator sections in order of natural frequency,
    # so each biproper section has a nearby zero pair and pole pair.
    pairs = list(zip(sorted(num), sorted(den)))
    if f:
        pairs.append(((np.exp(theta[2 * q + 1]), None),
                      (np.exp(theta[half + 2 * q + 1]), None)))
    sections = [_section_ss(a, b) for a, b in pairs]
    # Share the overall DC gain exp(kappa) evenly among the sections.
    dc = np.prod([s[3][0, 0] - (s[2] @ np.linalg.solve(s[0], s[1]))[0, 0]
                  for s in sections])
    share = (np.exp(theta[0]) / dc) ** (1.0 / len(sections))
    return [(A, B * np.sqrt(share), C * np.sqrt(share), D * share)
            for A, B, C, D in sections]


def _series(sections):
    """Cascade (A, B, C, D) of the sections (lti.cascade: sections[0] acts
    first, A block lower triangular)."""
    chain = cascade([control.StateSpace(*sec, 0) for sec in sections])
    return chain.A, chain.B, chain.C, chain.D


def _balanced(A, B, C, D):
    """Balanced realisation (square-root method), or None if ill-defined.

    A cascade is exact but, when its sections have large gains, its A is
    far from normal and general-purpose evaluators (Hessenberg-based, as in
    SLICOT tb05ad) lose digits on it. The balanced realisation, with equal
    diagonal Gramians, is the best-conditioned one. It is ill-defined when
    a pole and a zero (almost) cancel, which a D-scale fit of too high an
    order produces; the cascade is kept then.
    """
    with np.errstate(all="ignore"):
        try:
            P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
            Q = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
            factors = []
            for G in (P, Q):
                lam, V = np.linalg.eigh(0.5 * (G + G.T))
                if lam.min() <= 1e-13 * lam.max():
                    return None
                factors.append(V * np.sqrt(lam))
            Lc, Lo = factors
            U, hsv, Vt = np.linalg.svd(Lo.T @ Lc)
        except (np.linalg.LinAlgError, ValueError, scipy.linalg.LinAlgError):
            return None
    if not np.all(np.isfinite(hsv)) or hsv.min() <= 1e-12 * hsv.max():
        return None
    scale = hsv ** -0.5
    T = Lc @ Vt.T * scale                  # x_cascade = T x_balanced
    Ti = (U * scale).T @ Lo.T              # inverse of T
    return Ti @ A @ T, Ti @ B, C @ T, D


def _check_sections(sections) -> None:
    """Every section and its inverse stable: D(s) stable, minimum phase, biproper.

    The poles of a cascade are those of its sections and so are its zeros,
    so checking the (well scaled) 1x1 and 2x2 sections is exact where the
    eigenvalues of the whole matrix, whose entries span many decades, would
    not be.
    """
    for A, B, C, D in sections:
        d = D[0, 0]
        ok = (np.isfinite(d) and d > 0
              and np.all(np.linalg.eigvals(A).real < 0)
              and np.all(np.linalg.eigvals(A - B @ C / d).real < 0))
        if not ok:
            raise RuntimeError(
                "fit_dscale produced a section that is not stable, minimum "
                "phase and biproper; this is a bug, please report the data "
                "that caused it.")


def _realise(theta, n, x, w0, level) -> control.StateSpace:
    """The StateSpace of theta, in rad/s, checked against the model.

    Built in normalised frequency as a cascade of sections, balanced when
    that is well defined, and checked on a dense grid against the factored
    magnitude formula; then scaled back to rad/s (s = w0 s') and to the
    magnitude level.
    """
    if n == 0:
        return control.StateSpace(np.zeros((0, 0)), np.zeros((0, 1)),
                                  np.zeros((1, 0)), [[level * np.exp(theta[0])]], 0)
    sections = _sections(theta, n)
    _check_sections(sections)
    chain = _series(sections)
    # A dense grid reaching past every root, and including every root
    # frequency (lightly damped peaks).
    # The check covers the data's band and a decade beyond (where a D-scale
    # is used); roots far outside it shape |D| only where nothing uses it.
    zeros, poles = _theta_to_roots(theta, n)
    lo, hi = x[0] - np.log(10.0), x[-1] + np.log(10.0)
    corners = np.log(np.abs(np.concatenate([zeros, poles])))
    corners = corners[(corners > lo) & (corners < hi)]
    xd = np.sort(np.concatenate([x, corners, np.linspace(lo, hi, 400)]))
    exact = np.exp(_model(theta, xd, n))
    tol = min(max(_REALISE_TOL, _REALISE_SLACK * np.finfo(float).eps
                  * exact.max() / exact.min()), _REALISE_TOL_MAX)

    def rel_error(abcd):
        A, B, C, D = abcd
        h = np.abs(_evaluate(control.StateSpace(A, B, C, D, 0), np.exp(xd)))
        return np.max(np.abs(h / exact - 1.0))

    # A state space computes y = C x + D u: where |D(jw)| is far below its
    # high-frequency gain the two terms cancel, so a realisation loses about
    # eps * max|D| / min|D| of relative accuracy. Prefer the balanced one
    # unless it is clearly less accurate; anything beyond 1e-6 is a bug.
    best, error = chain, rel_error(chain)
    balanced = _balanced(*chain)
    if balanced is not None and np.all(np.isfinite(balanced[0])):
        A, B, C, D = balanced
        stable = (np.all(np.linalg.eigvals(A).real < 0)
                  and np.all(np.linalg.eigvals(A - B @ C / D[0, 0]).real < 0))
        error_bal = rel_error(balanced)
        if stable and error_bal <= max(10.0 * error, 1e-12):
            best, error = balanced, error_bal
    if not error < tol:
        # y = C x + D u cancels where |D(jw)| is far below |D(inf)|: an
        # error of that size is the data's (too steep for the order: the fit
        # put its roots far out), not a bug
        cancel = _REALISE_SLACK * np.finfo(float).eps * max(
            exact.max(), abs(np.prod([sec[3][0, 0] for sec in sections]))) / exact.min()
        if error <= cancel:
            raise ValueError(
                f"Parameter magnitude changes too fast for a D-scale of order "
                f"{n}: the best fit has |D(j w)| varying by a factor "
                f"{cancel / (_REALISE_SLACK * np.finfo(float).eps):.2g} near the "
                "data, and no state-space realisation in double precision "
                f"reproduces it (relative error {error:.2g}). Clip the "
                "magnitudes to a narrower range (e.g. 6 decades) or raise the "
                "order.")
        raise RuntimeError(
            "fit_dscale: the state-space realisation does not reproduce the "
            f"fitted magnitude (largest relative difference {error:.2e}); this "
            "is a bug, please report the data that caused it.")
    A, B, C, D = best
    # s = w0 s': A -> w0 A and w0 shared between B and C, which keeps a
    # balanced realisation balanced; the level multiplies the output.
    k = np.sqrt(w0 * level)
    return control.StateSpace(w0 * A, k * B, k * C, level * D, 0)


def _chebyshev_constant(target, wts):
    """The constant c minimising max_k wts_k |c - target_k| (a small LP)."""
    keep = wts > 0
    t, w = target[keep], wts[keep]
    # variables (c, s): minimise s subject to w (c - t) <= s, w (t - c) <= s
    A = np.vstack([np.column_stack([w, -np.ones_like(w)]),
                   np.column_stack([-w, -np.ones_like(w)])])
    b = np.concatenate([w * t, -w * t])
    res = scipy.optimize.linprog([0.0, 1.0], A_ub=A, b_ub=b,
                                 bounds=[(None, None), (0, None)], method="highs")
    if res.status != 0:                                 # pragma: no cover
        return 0.5 * (t.min() + t.max())
    return float(res.x[0])


def _evaluate(sys: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """Frequency response of a SISO StateSpace at j omega (the package's
    evaluator, :func:`fourdof_edu._validate.freqresp`)."""
    return freqresp(sys, omega)[:, 0, 0]


# ----------------------------------------------------------------------------
# public functions
# ----------------------------------------------------------------------------

def fit_dscale_info(omega, magnitude, order, *, weights=None,
                    method="log-ls") -> DScaleFitResult:
    """Fit a stable, minimum-phase, biproper system to D-scale magnitudes.

    Step 3 of DK-iteration (thesis 4.4.2; mu-Tools ``musynfit``, Appendix A):
    find D(s) of the given order whose magnitude ``|D(j omega)|`` matches
    ``magnitude`` on a logarithmic scale. The fit is a vector fit of
    ``|D|^2`` followed by a nonlinear refinement over the poles and zeros,
    parametrised so that they always stay in the open left half-plane (see
    the module documentation).

    Parameters
    ----------
    omega : array_like
        Frequencies in rad/s, positive and strictly increasing.
    magnitude : array_like
        Positive D-scale magnitudes, one per frequency.
    order : int
        Number of poles (and zeros) of the fit, from 0 to 8. Order 0 fits a
        constant: the geometric mean of the magnitudes (``'log-ls'``) or the
        geometric mean of their extremes (``'log-chebyshev'``). A fit of order
        ``n`` needs at least ``2 n + 2`` points.
    weights : array_like, optional
        Nonnegative weights, one per frequency, multiplying the log error at
        that frequency (mu-Tools passes the sensitivity of mu to the
        D-scale). Default: all ones.
    method : {'log-ls', 'log-chebyshev'}, optional
        Minimise the sum of squares of the weighted log-magnitude errors
        (default) or their largest absolute value.

    Returns
    -------
    DScaleFitResult
        The system and the fit error in dB, see :class:`DScaleFitResult`.

    Raises
    ------
    TypeError, ValueError
        If an argument is malformed; the message names the argument.

    See Also
    --------
    fit_dscale : the same fit, returning only the system.

    Examples
    --------
    Magnitudes of a known stable, minimum-phase system are recovered:

    >>> import numpy as np
    >>> w = np.logspace(-2, 2, 40)
    >>> d = np.abs((1j * w + 0.1) / (1j * w + 2.0)) * 3.0
    >>> fit = fit_dscale_info(w, d, 1)
    >>> fit.error_db_max < 1e-8
    True
    >>> bool(fit.system.poles().real.max() < 0), fit.order
    (True, 1)
    """
    omega, magnitude, n, wts, method = _check_data(omega, magnitude, order,
                                                   weights, method)
    # Normalise: x = log(w/w0) with w0 the geometric centre of the data, and
    # the log magnitudes relative to their mean, so every parameter is O(1).
    w0 = np.sqrt(omega[0] * omega[-1])
    x = np.log(omega / w0)
    level = np.mean(np.log(magnitude))
    target = np.log(magnitude) - level

    if n == 0:
        if method == "log-ls":
            kappa = np.sum(wts ** 2 * target) / np.sum(wts ** 2)
        else:
            kappa = _chebyshev_constant(target, wts)
        theta = np.array([kappa])
    else:
        # Every start gets a short refinement; the best is then refined fully.
        candidates = [_refine_ls(t, x, target, wts, n, budget=_START_BUDGET)
                      for t in _initial_guesses(x, target, wts, n)]
        candidates.append(_grow_order(x, target, wts, n))
        theta = min(candidates, key=lambda t: _ls_cost(t, x, target, wts, n))
        theta = _refine_ls(theta, x, target, wts, n)
        if method == "log-chebyshev":
            # Start from the least-squares fit and from the best constant
            # (a zero on every pole), so the result is never worse than
            # either.
            corners = -np.exp(np.linspace(x[0], x[-1], n + 2)[1:-1]) + 0j
            flat = _theta_from_roots(corners, corners, n, x, target, wts)
            flat[0] = _chebyshev_constant(target, wts)
            starts = [theta, flat]
            theta = min([*starts, *(_refine_chebyshev(t, x, target, wts, n) for t in starts)],
                        key=lambda t: _chebyshev_cost(t, x, target, wts, n))
    system = _realise(theta, n, x, w0, np.exp(level))
    fitted = np.abs(_evaluate(system, omega))
    err_db = 20.0 * np.log10(fitted / magnitude)
    return DScaleFitResult(
        system=system,
        error_db_max=float(np.max(np.abs(err_db))),
        error_db_rms=float(np.sqrt(np.mean(err_db ** 2))),
        omega=omega, magnitude=magnitude, fitted_magnitude=fitted,
        order=n, method=method)


def fit_dscale(omega, magnitude, order, *, weights=None,
               method="log-ls") -> control.StateSpace:
    """Stable, minimum-phase, biproper system fitting D-scale magnitudes.

    The system of :func:`fit_dscale_info` (which also reports the fit
    error); see there for the method and the parameters.

    Parameters
    ----------
    omega, magnitude, order, weights, method
        As for :func:`fit_dscale_info`: increasing positive frequencies in
        rad/s, one positive magnitude each, the order (0 to 8, at least
        ``2 order + 2`` points), optional weights and the criterion.

    Returns
    -------
    control.StateSpace
        SISO, continuous time, ``order`` states; D(s) and D(s)^-1 are both
        stable and proper.

    Examples
    --------
    >>> import numpy as np
    >>> w = np.logspace(-3, 3, 61)
    >>> d = np.sqrt((w**2 + 1e-2) / (w**2 + 1e2))       # a D-scale from 0.01 to 1
    >>> D = fit_dscale(w, d, 1)
    >>> D.nstates, round(float(abs(D(1j * 1e-3))), 4), round(float(D.D[0, 0]), 4)
    (1, 0.01, 1.0)
    """
    return fit_dscale_info(omega, magnitude, order, weights=weights,
                           method=method).system


