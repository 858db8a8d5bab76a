"""D-scale fitting and DK-iteration (thesis sections 4.4.2 and 4.5).

DK-iteration (thesis 4.4.2) alternates four steps:

1. fix the D-scales and design a controller K by H-infinity synthesis;
2. fix K and compute, at every frequency of a grid, the D-scales that
   minimise the mu upper bound ``sigma_max(D M D^-1)``;
3. approximate each frequency-by-frequency D-scale by a dynamic system D(s);
4. absorb D(s) and D(s)^-1 into the plant, and go back to step 1.

This module holds step 3, :func:`fit_dscale` (mu-Tools ``musynfit``,
thesis Appendix A), step 4, :func:`scaled_plant`, and the loop itself,
:func:`dkiter`.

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
(and ``dkiter`` will).
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize
import control

from ._validate import as_real_vector, as_statespace, describe
from .lti import daug

__all__ = ["DScaleFitResult", "fit_dscale", "fit_dscale_info",
           "DKIteration", "DKResult", "dkiter", "scaled_plant"]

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
# is refined to convergence.
_START_BUDGET = 60
# A complex number counts as real when |imag| <= _REAL_TOL * |value|.
_REAL_TOL = 1e-9
# Largest span of the fitted magnitudes, in decades (max/min <= 1e12): a
# realisation of D(s) loses about eps * max|D| / min|D| of relative accuracy
# (see _realise), 1e-4 at this span, and no D-scale of a DK-iteration needs
# more (dkiter clips its scales to _DK_CLIP_DECADES around their median).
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

def _check_positive_increasing(omega: np.ndarray) -> None:
    bad = np.flatnonzero(omega <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"Parameter omega should contain only positive frequencies (rad/s), "
            f"but omega[{k}] = {float(omega[k])!r}. A D-scale is fitted on a "
            "logarithmic frequency axis: drop omega = 0 and negative "
            "frequencies (e.g. use np.logspace).")
    bad = np.flatnonzero(np.diff(omega) <= 0)
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"Parameter omega should be strictly increasing, but omega[{k + 1}] "
            f"= {float(omega[k + 1])!r} <= omega[{k}] = {float(omega[k])!r}. Sort the data "
            "(order = np.argsort(omega)) and drop repeated frequencies.")


def _check_order(order) -> int:
    if isinstance(order, bool):
        raise TypeError(
            f"Parameter order should be an integer from 0 to {MAX_ORDER}, "
            f"but got {describe(order)}.")
    try:
        n = operator.index(order)
    except TypeError:
        raise TypeError(
            f"Parameter order should be an integer from 0 to {MAX_ORDER}, "
            f"but got {describe(order)}; pass e.g. order=4.") from None
    if not 0 <= n <= MAX_ORDER:
        raise ValueError(
            f"Parameter order should be an integer from 0 to {MAX_ORDER}, but "
            f"got {n}. Higher-order D-scales make the augmented plant and the "
            "controller of DK-iteration grow by twice the order per scale; "
            "fit a smoother D-scale or reduce the controller afterwards.")
    return n


def _check_data(omega, magnitude, order, weights, method):
    """Validated ``(omega, magnitude, order, weights, method)``."""
    for name, value in (("omega", omega), ("magnitude", magnitude)):
        if value is None:
            raise TypeError(f"Parameter {name} should be a sequence of real "
                            "numbers, but got None.")
    if np.iscomplexobj(np.asarray(omega)):
        raise TypeError(
            "Parameter omega should contain real frequencies (rad/s), but got "
            f"{describe(np.asarray(omega))}.")
    omega = as_real_vector(omega, "omega", allow_empty=False)
    _check_positive_increasing(omega)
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
    n = _check_order(order)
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
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(
            f"Parameter method should be one of {', '.join(map(repr, METHODS))}, "
            f"but got {describe(method)}.")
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
    """log|D(jw)| at x = log(w/w0); with ``jac`` also d/d theta."""
    q, f, half = _layout(n)
    value = np.full_like(x, theta[0])
    J = np.zeros((x.size, theta.size)) if jac else None
    if jac:
        J[:, 0] = 1.0
    for sign, start in ((1.0, 1), (-1.0, 1 + half)):
        for i in range(q):
            k = start + 2 * i
            v, dw, dz = _section_terms(x, theta[k], theta[k + 1])
            value += sign * v
            if jac:
                J[:, k], J[:, k + 1] = sign * dw, sign * dz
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
    """Cascade (A, B, C, D): sections[0] acts first; A is block lower triangular."""
    A, B = np.zeros((0, 0)), np.zeros((0, 1))
    C, D = np.zeros((1, 0)), np.ones((1, 1))
    for As, Bs, Cs, Ds in sections:
        n1, n2 = A.shape[0], As.shape[0]
        A = np.block([[A, np.zeros((n1, n2))], [Bs @ C, As]])
        B = np.vstack([B, Bs @ D])
        C = np.hstack([Ds @ C, Cs])
        D = Ds @ D
    return A, B, C, D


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
    cascade = _series(sections)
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
    best, error = cascade, rel_error(cascade)
    balanced = _balanced(*cascade)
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
    """Frequency response of a SISO StateSpace at j omega."""
    if sys.nstates == 0:
        return np.full(omega.shape, sys.D[0, 0], dtype=complex)
    n = sys.nstates
    out = np.empty(omega.size, dtype=complex)
    eye = np.eye(n)
    for k, w in enumerate(omega):
        out[k] = (sys.C @ np.linalg.solve(1j * w * eye - sys.A, sys.B))[0, 0] + sys.D[0, 0]
    return out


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
    omega : array_like
        Frequencies in rad/s, positive and strictly increasing.
    magnitude : array_like
        Positive D-scale magnitudes, one per frequency.
    order : int
        Number of poles and zeros, 0 to 8 (at least ``2 order + 2`` points).
    weights : array_like, optional
        Nonnegative weights on the log error at each frequency.
    method : {'log-ls', 'log-chebyshev'}, optional
        Least squares (default) or minimax of the log-magnitude error.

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


# ----------------------------------------------------------------------------
# DK-iteration
# ----------------------------------------------------------------------------
#
# The four steps of thesis 4.4.2, with this module's conventions:
#
#   P      inputs [w; u], outputs [z; y]; y are the last nmeas outputs and u
#          the last ncon inputs (mu-Tools convention, as in hinfsyn);
#   blk    the block structure of ALL of w -> z (mu-Tools convention): the
#          uncertainty blocks first, the performance block LAST (Appendix B:
#          blk = [1 1; 4 4] is one 1x1 uncertainty block and a 4x4 full
#          performance block). A block [r, c] meets c outputs z and r
#          inputs w, so sum(c) = len(z) and sum(r) = len(w).
#
# One iteration:
#   1. K = hinfsyn(P_scaled)                 (P_scaled = P in the first one)
#   2. CL = F_l(P, K) with the ORIGINAL P, and mussv(CL, blk, omega): this is
#      the honest mu of the design, whatever the fitted D-scales did;
#   3. fit every block's D-scale d_i(j w) (divided by the performance
#      block's, so that one is 1) with fit_dscale_info;
#   4. P_scaled = diag(D_L, I_nmeas) P diag(D_R^-1, I_ncon), with
#      D_L = diag(d_i I_{c_i}) and D_R = diag(d_i I_{r_i}): the scales are
#      applied to the original plant (they are total scales, not increments,
#      because mu in step 2 is computed on the unscaled closed loop).

#: Relative decrease of the mu peak below which the iteration stops.
DK_RTOL = 1e-3
# The D-scale data of every block are clipped to this many decades either
# side of their median before the fit (see _block_scales).
_DK_CLIP_DECADES = 5.0


@dataclass(frozen=True)
class DKIteration:
    """One iteration of :func:`dkiter`.

    Attributes
    ----------
    iteration : int
        1 for the first H-infinity design (on the unscaled plant), 2 for the
        first design with fitted D-scales, and so on.
    gamma : float
        The gamma that ``hinfsyn`` reached on the (scaled) plant.
    mu_peak, mu_peak_frequency : float
        Peak of the mu upper bound of the UNSCALED closed loop ``F_l(P, K)``
        over the range of ``omega``, refined between grid points
        (:func:`fourdof_edu.mu.mu_peak`), and the frequency (rad/s) where it
        is reached.
    mu_lower_peak : float
        Peak of the mu lower bound over ``omega``.
    fit_orders : tuple of int
        Orders of the D-scales fitted after this iteration, one per block but
        the last (the performance block, scale 1); empty if no fit followed.
    fit_errors_db : tuple of float
        Largest fit error of each of these D-scales, in dB.
    controller_order : int
        Number of states of this iteration's controller.
    seconds : float
        Wall-clock time of the iteration (synthesis, mu and fits).
    mu_upper : numpy.ndarray
        The mu upper bound at every frequency of ``omega``.
    dscale_fits : tuple of DScaleFitResult
        The fits (data and fitted magnitude), empty if no fit followed.
    peak : fourdof_edu.mu.MuPeak
        The refined peak: ``upper`` (= ``mu_peak``), ``frequency``, the lower
        bound there, and the grid's maximum ``grid_upper``.
    """

    iteration: int
    gamma: float
    mu_peak: float
    mu_peak_frequency: float
    mu_lower_peak: float
    fit_orders: tuple
    fit_errors_db: tuple
    controller_order: int
    seconds: float
    mu_upper: np.ndarray
    dscale_fits: tuple
    peak: object = None

    def __repr__(self):
        grid = "" if self.peak is None else f", grid maximum {self.peak.grid_upper:.6g}"
        return (f"DKIteration({self.iteration}: gamma {self.gamma:.6g}, mu peak "
                f"{self.mu_peak:.6g} at {self.mu_peak_frequency:.4g} rad/s{grid}, "
                f"controller order {self.controller_order}, D-scale orders "
                f"{list(self.fit_orders)}, {self.seconds:.2f} s)")


@dataclass(frozen=True, repr=False)
class DKResult:
    """Result of :func:`dkiter`.

    Attributes
    ----------
    K : control.StateSpace
        The controller of the best iteration (lowest refined mu peak), from
        y to u.
    CL : control.StateSpace
        The closed loop ``F_l(P, K)`` from w to z of the ORIGINAL plant.
    mu : fourdof_edu.mu.MuResult
        ``mussv(CL, blk, omega)``, computed on ``CL`` (not taken from the
        fitted scales).
    history : tuple of DKIteration
        One record per iteration, in order.
    best_iteration : int
        The ``iteration`` number whose controller is returned.
    stop_reason : str
        ``'target reached'``, ``'no improvement'``, ``'iteration limit'`` or
        ``'nothing to scale'`` (a single block).
    peak : fourdof_edu.mu.MuPeak
        The refined mu peak of ``CL`` (see :func:`fourdof_edu.mu.mu_peak`).
    """

    K: control.StateSpace
    CL: control.StateSpace
    mu: object
    history: tuple
    best_iteration: int = 0
    stop_reason: str = ""
    peak: object = None

    @property
    def mu_peak(self) -> float:
        """Peak of the mu upper bound of ``CL``, refined between the grid
        points (``peak.upper``; the grid maximum if ``peak`` is None)."""
        if self.peak is not None:
            return float(self.peak.upper)
        return float(np.max(self.mu.upper))

    @property
    def mu_peak_frequency(self) -> float:
        """Frequency (rad/s) of :attr:`mu_peak`."""
        if self.peak is not None:
            return float(self.peak.frequency)
        return float(np.asarray(self.mu.omega)[int(np.argmax(self.mu.upper))])

    def _rows(self):
        rows = [(h.iteration, h.gamma, h.mu_peak, h.mu_peak_frequency,
                 h.controller_order) for h in self.history]
        return rows

    def __repr__(self):
        lines = [f"DKResult: mu peak {self.mu_peak:.6g} at "
                 f"{self.mu_peak_frequency:.4g} rad/s (iteration "
                 f"{self.best_iteration} of {len(self.history)}, "
                 f"{self.stop_reason}); controller order {self.K.nstates}"]
        lines.append("  iteration      gamma    mu peak   at rad/s  K order")
        for it, g, m, w, k in self._rows():
            mark = " *" if it == self.best_iteration else ""
            lines.append(f"  {it:9d} {g:10.6g} {m:10.6g} {w:10.4g} {k:8d}{mark}")
        return "\n".join(lines)

    def _repr_html_(self):
        import html
        head = html.escape(
            f"DKResult: mu peak {self.mu_peak:.6g} at {self.mu_peak_frequency:.4g} "
            f"rad/s (iteration {self.best_iteration} of {len(self.history)}, "
            f"{self.stop_reason}); controller order {self.K.nstates}")
        bold = ' style="font-weight:bold"'
        body = "".join(
            f"<tr{bold if it == self.best_iteration else ''}>"
            f"<td>{it}</td><td>{g:.6g}</td><td>{m:.6g}</td><td>{w:.4g}</td><td>{k}</td></tr>"
            for it, g, m, w, k in self._rows())
        return (f"<p>{head}</p><table><thead><tr><th>iteration</th><th>gamma</th>"
                "<th>mu peak</th><th>at rad/s</th><th>K order</th></tr></thead>"
                f"<tbody>{body}</tbody></table>")


@dataclass(frozen=True)
class _DKBlock:
    kind: str     # 'full', 'complex' or 'real'
    r: int        # inputs w the block meets (columns of M)
    c: int        # outputs z the block meets (rows of M)


def _dk_blocks(blk) -> list:
    """The rows of ``blk`` as _DKBlock, with mu-Tools' meaning."""
    hint = ("Use the mu-Tools form: one row [r, c] per block, e.g. "
            "blk=[[1, 1], [4, 4]] for a 1x1 uncertainty block and a 4x4 "
            "performance block.")
    try:
        arr = np.asarray(blk, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"Parameter blk should be an integer array of shape "
                        f"(nblocks, 2), but got {describe(blk)}. {hint}") from None
    if arr.ndim == 1 and arr.size == 2:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise ValueError(f"Parameter blk has shape {arr.shape} but should have "
                         f"shape (nblocks, 2). {hint}")
    if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
        raise ValueError(f"Parameter blk should contain integers, but got "
                         f"{arr.tolist()}. {hint}")
    blocks = []
    for i, (r, c) in enumerate(arr.astype(int)):
        if r >= 1 and c >= 1:
            blocks.append(_DKBlock("full", int(r), int(c)))
        elif c == 0 and r >= 1:
            blocks.append(_DKBlock("complex", int(r), int(r)))
        elif c == 0 and r <= -1:
            blocks.append(_DKBlock("real", int(-r), int(-r)))
        else:
            raise ValueError(
                f"Parameter blk row {i} is [{r}, {c}], which is not a block: "
                "use [r, c] with r, c >= 1 (full complex), [k, 0] (repeated "
                "complex scalar) or [-k, 0] (repeated real scalar).")
    return blocks


def _check_count(value, name, what):
    if isinstance(value, bool):
        raise TypeError(f"Parameter {name} should be a positive integer "
                        f"({what}), but got {describe(value)}.")
    try:
        n = operator.index(value)
    except TypeError:
        raise TypeError(f"Parameter {name} should be a positive integer "
                        f"({what}), but got {describe(value)}.") from None
    if n < 1:
        raise ValueError(f"Parameter {name} is {n} but should be at least 1 "
                         f"({what}).")
    return n


def _check_orders(order, nscaled):
    """One fit order per scaled block (all blocks but the last)."""
    if np.ndim(order) == 0:
        n = _check_order(order)
        return (n,) * nscaled
    orders = list(order)
    if len(orders) != nscaled:
        raise ValueError(
            f"Parameter order has {len(orders)} entries but should have "
            f"{nscaled}: one fit order per block of blk except the last (the "
            "performance block, whose scale is 1), or a single integer.")
    return tuple(_check_order(o) for o in orders)


def _lower_lft(P, K, nmeas, ncon) -> control.StateSpace:
    """``F_l(P, K)``: close u = K y around P (states [x_P; x_K])."""
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    B1, B2 = P.B[:, :nw], P.B[:, nw:]
    C1, C2 = P.C[:nz], P.C[nz:]
    D11, D12 = P.D[:nz, :nw], P.D[:nz, nw:]
    D21, D22 = P.D[nz:, :nw], P.D[nz:, nw:]
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    n, nk = P.nstates, K.nstates
    E = np.eye(ncon) - Dk @ D22
    if np.linalg.cond(E) > 1e12:
        raise RuntimeError("The closed loop is not well posed: I - D_K D22 "
                           "is singular.")
    # u = E^-1 (Dk C2 x + Ck xk + Dk D21 w)
    Cu = np.linalg.solve(E, np.hstack([Dk @ C2, Ck]))
    Du = np.linalg.solve(E, Dk @ D21)
    Cy = np.hstack([C2, np.zeros((nmeas, nk))]) + D22 @ Cu
    Dy = D21 + D22 @ Du
    Bu = np.vstack([B2, np.zeros((nk, ncon))])
    By = np.vstack([np.zeros((n, nmeas)), Bk])
    A = scipy.linalg.block_diag(P.A, Ak) + Bu @ Cu + By @ Cy
    B = np.vstack([B1, np.zeros((nk, nw))]) + Bu @ Du + By @ Dy
    C = np.hstack([C1, np.zeros((nz, nk))]) + D12 @ Cu
    D = D11 + D12 @ Du
    return control.StateSpace(A, B, C, D)


def _siso_inverse(d: control.StateSpace) -> control.StateSpace:
    """D(s)^-1 of a biproper SISO system (stable because D is minimum phase)."""
    dinv = 1.0 / d.D[0, 0]
    return control.StateSpace(d.A - d.B @ d.C * dinv, d.B * dinv,
                              -d.C * dinv, [[dinv]])


def scaled_plant(P, nmeas, ncon, blk, dscales) -> control.StateSpace:
    """Absorb D-scales into a generalized plant (step 4 of DK-iteration).

    ``P_scaled = diag(D_L, I_nmeas) P diag(D_R^-1, I_ncon)`` with
    ``D_L = diag(d_i I_{c_i})`` and ``D_R = diag(d_i I_{r_i})`` over the
    blocks ``[r_i, c_i]`` of ``blk`` (mu-Tools form, covering all of w -> z).
    The performance and controller channels are not scaled (identity), and
    the last block, the performance block, has the scale 1.

    Parameters
    ----------
    P : control.StateSpace
        Generalized plant, the last ``nmeas`` outputs and ``ncon`` inputs are
        the controller's.
    nmeas, ncon : int
        Numbers of measurements and controls.
    blk : array_like (nblocks, 2)
        Block structure of w -> z, the performance block last.
    dscales : sequence of control.StateSpace or float
        One SISO, stable, minimum-phase, biproper D-scale per block except the
        last (``len(blk) - 1`` of them).

    Returns
    -------
    control.StateSpace
        The scaled plant; its closed loop with any K is
        ``D_L F_l(P, K) D_R^-1``.

    Examples
    --------
    >>> import control, numpy as np
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 1.0], [1.0, 0.0]])
    >>> Ps = scaled_plant(P, 1, 1, [[1, 1]], [])     # one block: nothing to scale
    >>> bool(np.allclose(Ps.D, P.D))
    True
    """
    blocks = _dk_blocks(blk)
    if len(dscales) != len(blocks) - 1:
        raise ValueError(
            f"Parameter dscales has {len(dscales)} entries but should have "
            f"{len(blocks) - 1}: one per block of blk except the last (the "
            "performance block, whose scale is 1).")
    left, right = [], []
    for i, (b, d) in enumerate(zip(blocks[:-1], dscales)):
        d = as_statespace(d, f"dscales[{i}]")
        if d.ninputs != 1 or d.noutputs != 1 or abs(d.D[0, 0]) == 0:
            raise ValueError(f"Parameter dscales[{i}] should be a SISO "
                             "biproper system (nonzero D-term).")
        dinv = _siso_inverse(d)
        left += [d] * b.c
        right += [dinv] * b.r
    nz, nw = sum(b.c for b in blocks), sum(b.r for b in blocks)
    P = as_statespace(P, "P")
    if P.noutputs != nz + nmeas or P.ninputs != nw + ncon:
        raise ValueError(
            f"Parameter blk describes a closed loop with {nz} outputs z and "
            f"{nw} inputs w, but P has {P.noutputs} outputs ({nmeas} "
            f"measurements) and {P.ninputs} inputs ({ncon} controls).")
    last = blocks[-1]
    DL = daug(*left, np.eye(last.c + nmeas))
    DRinv = daug(*right, np.eye(last.r + ncon))
    return DL * P * DRinv


def _block_scales(res, blocks, omega):
    """Magnitude of each block's D-scale from mussv's dl, relative to the
    last block's, at every frequency: array (nblocks, N)."""
    dl = np.asarray(res.dl)
    scales = np.empty((len(blocks), omega.size))
    row = 0
    for i, b in enumerate(blocks):
        sub = dl[:, row:row + b.c, row:row + b.c]
        if b.kind == "full":
            scales[i] = np.abs(sub[:, 0, 0])
        else:
            # A repeated scalar may have a full Hermitian D; DK-iteration here
            # scales it by a scalar d I (which commutes too) with d the
            # geometric mean of its eigenvalues, |det D|^(1/k).
            scales[i] = np.abs(np.linalg.det(sub)) ** (1.0 / b.c)
        row += b.c
    scales = np.log(scales / scales[-1])
    # mussv's scales are extreme where its bound's infimum is approached only
    # as a scale goes to 0 or infinity; there the scale does not matter, and
    # fit_dscale accepts at most _MAG_DECADES decades: clip around the median
    mid = np.median(scales, axis=1, keepdims=True)
    room = _DK_CLIP_DECADES * np.log(10.0)
    return np.exp(np.clip(scales, mid - room, mid + room))


# Removing uncontrollable and unobservable modes of P before the synthesis:
# directions whose Krylov singular values are below _MINREAL_RTOL times the
# size of (A, B, C) count as absent; the reduction is used only if its
# frequency response matches P's on the grid to _MINREAL_CHECK (relative to
# the largest entry), so a weakly coupled but real mode is never dropped.
_MINREAL_RTOL = 1e-10
_MINREAL_CHECK = 1e-8


def _krylov_basis(A, B, tol):
    """Orthonormal basis of the smallest A-invariant subspace holding the
    range of B (the controllable subspace), by block Krylov steps with
    twice-repeated Gram-Schmidt and an SVD rank decision at each step."""
    n = A.shape[0]
    Q = np.zeros((n, 0))
    V = B
    while Q.shape[1] < n and V.size:
        for _ in range(2):                     # "twice is enough" (Kahan)
            V = V - Q @ (Q.T @ V)
        U, sv, _ = np.linalg.svd(V, full_matrices=False)
        r = int(np.count_nonzero(sv > tol))
        if r == 0:
            break
        Q = np.hstack([Q, U[:, :r]])
        V = A @ U[:, :r]
    return Q


def _minimal_plant(P, omega):
    """P without its uncontrollable and unobservable modes (the same
    transfer function), or P itself when it has none or the reduction does
    not reproduce P on ``omega``. A generalized plant built by stacking
    systems duplicates their modes; such modes make the synthesis harder
    than the problem is, and a design must not depend on the realisation."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (P.A, P.B, P.C, P.D))
    n = A.shape[0]
    if n == 0:
        return P
    tol = _MINREAL_RTOL * max(np.linalg.norm(A, 1), np.linalg.norm(B, 1),
                              np.linalg.norm(C, np.inf), _TINY_NORM)
    Q = _krylov_basis(A, B, tol)
    A1, B1, C1 = Q.T @ A @ Q, Q.T @ B, C @ Q
    Q2 = _krylov_basis(A1.T, C1.T, tol)
    if Q2.shape[1] == n:
        return P
    Am, Bm, Cm = Q2.T @ A1 @ Q2, Q2.T @ B1, C1 @ Q2
    w = np.concatenate([omega[::max(1, omega.size // 40)], omega[-1:]])
    try:
        full = np.array([C @ np.linalg.solve(1j * x * np.eye(n) - A, B) for x in w])
        red = np.array([Cm @ np.linalg.solve(1j * x * np.eye(Am.shape[0]) - Am, Bm)
                        for x in w]) if Am.size else np.zeros_like(full)
    except np.linalg.LinAlgError:
        return P
    if not np.max(np.abs(full - red)) <= _MINREAL_CHECK * max(np.max(np.abs(full)), _TINY_NORM):
        return P
    return control.StateSpace(Am, Bm, Cm, D)


_TINY_NORM = 1e-300


def _progress_line(rec):
    """The plain text line ``progress=True`` prints for one iteration."""
    return (f"DK-iteration {rec.iteration}: gamma {rec.gamma:.4g}, mu peak "
            f"{rec.mu_peak:.4f} at {rec.mu_peak_frequency:.3g} rad/s, controller "
            f"order {rec.controller_order} ({rec.seconds:.1f} s)")


def _check_target(target):
    if target is None:
        return None
    if isinstance(target, bool) or not isinstance(target, (int, float, np.integer, np.floating)):
        raise TypeError(f"Parameter target should be a positive number (stop once "
                        f"the mu peak is below it) or None, but got {describe(target)}.")
    t = float(target)
    if not (np.isfinite(t) and t > 0):
        raise ValueError(f"Parameter target should be a positive, finite number or "
                         f"None, but got {t!r}.")
    return t


def dkiter(P, nmeas, ncon, blk, omega, iterations=4, order=4, callback=None, *,
           target=1.0, progress=False) -> DKResult:
    """mu-synthesis by DK-iteration (thesis 4.4.2).

    Repeats the four steps of thesis 4.4.2: (1) an H-infinity controller for
    the D-scaled plant (:func:`fourdof_edu.hinf.hinfsyn`); (2) the mu bounds
    of the closed loop of the ORIGINAL plant over ``omega``
    (:func:`fourdof_edu.mu.mussv`), with the peak refined between grid points
    (:func:`fourdof_edu.mu.mu_peak`); (3) a fit of each block's optimal
    D-scale by a stable, minimum-phase D(s) (:func:`fit_dscale_info`); (4)
    the scaled plant ``diag(D_L, I) P diag(D_R^-1, I)`` (:func:`scaled_plant`).

    Parameters
    ----------
    P : control.StateSpace or control.TransferFunction
        Generalized plant with inputs ``[w; u]`` and outputs ``[z; y]``: the
        measurements y are the last ``nmeas`` outputs and the controls u the
        last ``ncon`` inputs (mu-Tools convention).
    nmeas, ncon : int
        Numbers of measurements and controls.
    blk : array_like (nblocks, 2) of int
        Block structure of the WHOLE map w -> z, in mu-Tools form (see
        :func:`fourdof_edu.mu.mussv`): the uncertainty blocks first and the
        performance block LAST, as in thesis Appendix B, where
        ``blk = [[1, 1], [4, 4]]`` is one 1x1 uncertainty block and a 4x4
        full performance block. ``sum(c) = len(z)`` and ``sum(r) = len(w)``.
    omega : array_like
        Frequencies (rad/s, positive, increasing) where mu is computed and
        the D-scales are fitted; every mu peak is refined between them,
        within ``[omega[0], omega[-1]]``.
    iterations : int, optional
        Largest number of controller designs (the first one is the plain
        H-infinity design). Default 4.
    order : int or sequence of int, optional
        Order (0 to 8) of every fitted D-scale, or one order per block except
        the last. Default 4.
    callback : callable, optional
        Called once per iteration, right after it, with its
        :class:`DKIteration` record (e.g. to print or draw progress). Default
        None: nothing is reported.
    target : float or None, optional
        Stop as soon as the refined mu peak is below ``target`` (default 1:
        robust performance reached). ``None``: go on while the peak improves
        (see Notes), which can lower mu below 1 further.
    progress : bool, optional
        Print one plain text line per iteration (default False: silent).

    Returns
    -------
    DKResult
        ``K`` and ``CL`` of the best iteration, ``mu = mussv(CL, blk,
        omega)`` recomputed on that closed loop, its refined ``peak``, the
        ``history`` of :class:`DKIteration` records, ``best_iteration`` and
        ``stop_reason``.

    Raises
    ------
    TypeError, ValueError
        Malformed arguments, or a ``blk`` that does not match the sizes of
        w and z.
    fourdof_edu.hinf.AssumptionError, fourdof_edu.hinf.SynthesisError
        From the synthesis step.

    Notes
    -----
    The stopping rule: the iteration stops after ``iterations`` designs, when
    the refined mu peak is below ``target`` (``stop_reason`` ``'mu below
    1'`` for the default target), or when it did not decrease by at least
    ``DK_RTOL = 1e-3`` relative to the best so far (``'no improvement'``);
    then the best iteration's controller, by refined peak, is returned
    (DK-iteration is not guaranteed to decrease mu: the fitted D-scales are
    approximations).

    If the synthesis fails on a scaled plant (a fitted D-scale with roots
    far outside ``omega`` can make it too stiff), the D-scales are fitted
    again one order lower, down to constants; ``fit_orders`` in the history
    shows the orders that were used.

    Only D-scales are used. For full blocks a scalar ``d_i`` is fitted; a
    repeated scalar block (complex or real) is scaled by a scalar ``d_i I``
    (the geometric mean of the eigenvalues of its optimal Hermitian D), a
    restriction of the optimal scaling. The D-scale data are clipped to
    five decades around their median before the fit (mussv's scales are
    extreme only where they do not matter). Real blocks get no G-scales in
    the iteration: DK-iteration with real blocks here is complex D-K
    iteration (the real blocks are treated as complex while designing),
    while ``mu`` and every ``mu_peak`` are computed with the real structure
    (mussv's mixed-mu bound with G-scales), so they are honest but the
    design may be conservative (D,G-K iteration is not implemented).

    Examples
    --------
    Robust stability and performance of a first-order plant with a 1x1
    uncertainty and a 1x1 performance channel:

    >>> import control, numpy as np
    >>> from fourdof_edu.dk import dkiter
    >>> # inputs [w1 (uncertainty), w2 (disturbance), u]; outputs [z1, z2, y]
    >>> P = control.ss([[-1.0]], [[0.5, 1.0, 1.0]], [[0.5], [1.0], [1.0]],
    ...                [[0.0, 0.0, 0.5], [0.0, 0.0, 0.1], [0.0, 0.1, 0.0]])
    >>> res = dkiter(P, 1, 1, [[1, 1], [1, 1]], np.logspace(-2, 2, 30),
    ...              iterations=2, order=1)
    >>> len(res.history) <= 2, bool(res.mu_peak <= res.history[0].mu_peak + 1e-9)
    (True, True)
    >>> bool(res.mu_peak >= np.max(res.mu.upper))    # refined: never below the grid's
    True
    """
    import dataclasses
    import time
    from fourdof_edu.hinf import hinfsyn
    from fourdof_edu.mu import mussv, mu_peak

    P = as_statespace(P, "P", allow_static=False)
    nmeas = _check_count(nmeas, "nmeas", "the number of measurements, the last outputs of P")
    ncon = _check_count(ncon, "ncon", "the number of controls, the last inputs of P")
    if nmeas >= P.noutputs or ncon >= P.ninputs:
        raise ValueError(
            f"Parameters nmeas = {nmeas} and ncon = {ncon} leave no "
            f"performance channels: P has {P.noutputs} outputs and "
            f"{P.ninputs} inputs, and w, z must not be empty.")
    blocks = _dk_blocks(blk)
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    sc, sr = sum(b.c for b in blocks), sum(b.r for b in blocks)
    if (sc, sr) != (nz, nw):
        raise ValueError(
            f"Parameter blk describes a closed loop with {sc} outputs z and "
            f"{sr} inputs w (sum of c and of r over its rows), but the closed "
            f"loop of P has {nz} outputs z (P.noutputs - nmeas = "
            f"{P.noutputs} - {nmeas}) and {nw} inputs w (P.ninputs - ncon = "
            f"{P.ninputs} - {ncon}). blk must cover ALL of w -> z: the "
            "uncertainty blocks and, last, the performance block.")
    if np.iscomplexobj(np.asarray(omega)):
        raise TypeError("Parameter omega should contain real frequencies "
                        f"(rad/s), but got {describe(np.asarray(omega))}.")
    omega = as_real_vector(omega, "omega", allow_empty=False)
    _check_positive_increasing(omega)
    iterations = _check_count(iterations, "iterations", "the largest number of controller designs")
    orders = _check_orders(order, len(blocks) - 1)
    if orders and omega.size < 2 * max(orders) + 2:
        raise ValueError(
            f"Parameter omega has {omega.size} frequencies, but a D-scale fit "
            f"of order {max(orders)} needs at least {2 * max(orders) + 2}; use "
            "more frequencies (e.g. np.logspace(-3, 3, 61)) or a lower order.")
    if callback is not None and not callable(callback):
        raise TypeError("Parameter callback should be callable (it is called "
                        "with each iteration's DKIteration record) or None, but "
                        f"got {describe(callback)}.")
    target = _check_target(target)

    # the synthesis works on a minimal realisation (duplicated modes removed);
    # mu is computed on the closed loop of the plant as given
    Pmin = _minimal_plant(P, omega)
    history, best, scales = [], None, None
    Ps, reason = Pmin, "iteration limit"
    for it in range(1, iterations + 1):
        t0 = time.perf_counter()
        while True:
            try:
                hres = hinfsyn(Ps, nmeas, ncon)
                break
            except (ValueError, RuntimeError):
                # A fitted D-scale can put roots far outside the data's range
                # and make the scaled plant too stiff for the synthesis, or put
                # a root of D(s) so close to s = 0 that the scaled plant fails
                # an assumption the original plant met (an uncontrollable mode
                # "on" the axis); then fit again one order lower (recorded in
                # the history).
                used = history[-1].fit_orders if history else ()
                if not used or max(used) == 0:
                    raise
                lower = tuple(max(n - 1, 0) for n in used)
                fits = tuple(fit_dscale_info(omega, scales[i], n)
                             for i, n in enumerate(lower))
                Ps = scaled_plant(Pmin, nmeas, ncon, blk, [f.system for f in fits])
                history[-1] = dataclasses.replace(
                    history[-1], fit_orders=lower, dscale_fits=fits,
                    fit_errors_db=tuple(f.error_db_max for f in fits))
        CL = _lower_lft(P, hres.K, nmeas, ncon)
        if CL.nstates and not np.max(np.linalg.eigvals(CL.A).real) < 0:
            raise RuntimeError(         # cannot happen: D(s) is outside the loop
                f"Iteration {it}: the controller does not stabilise the "
                "original plant although it stabilises the scaled one.")
        mres = mussv(CL, blk, omega)
        upper = np.asarray(mres.upper, dtype=float)
        # the peak between grid points too: the grid's maximum can be far
        # below the closed loop's mu (a resonance between two points)
        pk = mu_peak(CL, blk, omega, result=mres)
        peak = float(pk.upper)
        improved = best is None or peak < best[0] * (1 - DK_RTOL)
        if best is None or peak < best[0]:
            best = (peak, it, hres.K, CL, mres, pk)
        reached = target is not None and peak < target
        if reached:
            reason = f"mu below {target:g}"
        elif not improved:
            reason = "no improvement"
        more = it < iterations and improved and not reached and len(blocks) > 1
        fits = ()
        if more:
            scales = _block_scales(mres, blocks, omega)
            fits = tuple(fit_dscale_info(omega, scales[i], n)
                         for i, n in enumerate(orders))
            Ps = scaled_plant(Pmin, nmeas, ncon, blk, [f.system for f in fits])
        rec = DKIteration(
            iteration=it, gamma=float(hres.gamma), mu_peak=peak,
            mu_peak_frequency=float(pk.frequency),
            mu_lower_peak=float(np.max(mres.lower)),
            fit_orders=tuple(f.order for f in fits),
            fit_errors_db=tuple(f.error_db_max for f in fits),
            controller_order=int(hres.K.nstates),
            seconds=time.perf_counter() - t0,
            mu_upper=upper, dscale_fits=fits, peak=pk)
        history.append(rec)
        if progress:
            print(_progress_line(rec), flush=True)
        if callback is not None:
            callback(rec)
        if not more:
            if len(blocks) == 1 and not reached and it < iterations:
                reason = "no improvement"     # one block: nothing to scale
            break
    peak, it_best, K, CL, mres, pk = best
    return DKResult(K=K, CL=CL, mu=mres, history=tuple(history),
                    best_iteration=it_best, stop_reason=reason, peak=pk)
