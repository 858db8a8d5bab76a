"""DK-iteration: mu-synthesis by the four steps of thesis 4.4.2.

DK-iteration looks for the controller K and the D-scales that minimise the
mu upper bound ``sup_w sigma_max(D M D^-1)`` of the closed loop ``M``. The
thesis (4.4.2) writes it as four steps, repeated until mu converges or
mu < 1 (:func:`dkiter`'s Notes give its stopping rules, which the user
sets with ``iterations``, ``target`` and ``rtol``):

1. fix D and find K with H-infinity theory;
2. fix K and optimise the D-scales D(j w) at every frequency;
3. approximate these D(j w) by a dynamic system D(s);
4. include D(s) and D^-1(s) into the plant, and go back to step 1.

How :func:`dkiter` runs them (each step is one function below, and the loop
in :func:`dkiter` labels each call with its step):

1. ``_synthesis_step``: :func:`fourdof_edu.hinf.hinfsyn` on the D-scaled
   plant (the unscaled one first). If a fitted D-scale makes the scaled
   plant fail the synthesis, the D-scales are fitted again one order lower;
2. ``_analysis_step``: the closed loop of the ORIGINAL plant and
   :func:`fourdof_edu.mu.mussv` on the grid, whose D-scales are the optimum
   at each frequency, with the peak refined between grid points
   (:func:`fourdof_edu.mu.mu_peak`): the honest mu of this design, whatever
   the fitted D-scales did;
3. ``_fit_step``: each block's D-scale magnitudes relative to the
   performance block's (``_block_scales``), pulled together where mu does
   not depend on them (``_flatten_scales``), clipped (``_clip_scales``) and
   fitted by a stable, minimum-phase, biproper D(s)
   (:func:`fourdof_edu.dscale.fit_dscale_info`, mu-Tools ``musynfit``);
4. :func:`scaled_plant`: ``diag(D_L, I) P diag(D_R^-1, I)``.

The D-scale fit itself lives in :mod:`fourdof_edu.dscale` (import
:func:`~fourdof_edu.dscale.fit_dscale` and its kin from there).

Conventions (mu-Tools', as in hinfsyn): ``P`` has inputs ``[w; u]`` and
outputs ``[z; y]``, the measurements y the last ``nmeas`` outputs and the
controls u the last ``ncon`` inputs; ``blk`` is the block structure of ALL
of w -> z, the uncertainty blocks first and the performance block LAST
(Appendix B: ``blk = [1 1; 4 4]``). A block ``[r, c]`` meets c outputs z
and r inputs w. The D-scales of step 4 are applied to the original plant:
they are total scales, not increments, because step 2 analyses the
unscaled closed loop.
"""

from __future__ import annotations

import dataclasses
import html
import time
from dataclasses import dataclass

import numpy as np
import control

from ._validate import (as_positive_float, as_statespace, check_blk, check_count,
                        check_frequencies, check_partition, describe, freqresp,
                        lower_lft, unstable_poles)
from .dscale import check_order, fit_dscale_info
from .hinf import hinfsyn
from .lti import daug
from .mu import mussv, mu_peak

__all__ = ["DKIteration", "DKResult", "dkiter", "scaled_plant"]

#: Default of :func:`dkiter`'s ``rtol``: the relative decrease of the refined
#: mu peak, against the best so far, below which the iteration stops.
DK_RTOL = 1e-3
# The D-scale data of every block are clipped to this many decades either
# side of their median before the fit (see _clip_scales).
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
        Why the iteration stopped: ``'mu below T'`` (T the ``target``, e.g.
        ``'mu below 1'``), ``'no improvement'`` (also for a single block:
        nothing to scale) or ``'iteration limit'``; the rules are in
        :func:`dkiter`'s Notes.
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


def check_orders(order, nscaled):
    """One fit order per scaled block (all blocks but the last)."""
    if np.ndim(order) == 0:
        n = check_order(order)
        return (n,) * nscaled
    orders = list(order)
    if len(orders) != nscaled:
        raise ValueError(
            f"Parameter order has {len(orders)} entries but should have "
            f"{nscaled}: one fit order per block of blk except the last (the "
            "performance block, whose scale is 1), or a single integer.")
    return tuple(check_order(o) for o in orders)


def _siso_inverse(d: control.StateSpace) -> control.StateSpace:
    """D(s)^-1 of a biproper SISO system (stable because D is minimum phase)."""
    dinv = 1.0 / d.D[0, 0]
    return control.StateSpace(d.A - d.B @ d.C * dinv, d.B * dinv,
                              -d.C * dinv, [[dinv]])


def _check_loop_blk(P, nmeas, ncon, blk):
    """The blocks of ``blk``, which must cover ALL of w -> z of ``P`` (the
    uncertainty blocks and, last, the performance block)."""
    return check_blk(
        blk, (P.noutputs - nmeas, P.ninputs - ncon),
        what=f"The closed loop w -> z of P (P without its nmeas = {nmeas} "
             f"measurements and ncon = {ncon} controls)")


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
    P = as_statespace(P, "P")
    nmeas, ncon = check_partition(P, nmeas, ncon)
    blocks = _check_loop_blk(P, nmeas, ncon, blk)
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
    return scales / scales[-1]


def _clip_scales(scales):
    """Scales clipped to _DK_CLIP_DECADES either side of each block's median.

    mussv's scales are extreme where its bound's infimum is approached only
    as a scale goes to 0 or infinity; there the scale does not matter
    (_flatten_scales has already moved them where it could), and fit_dscale
    accepts at most _MAG_DECADES decades.
    """
    logd = np.log(scales)
    mid = np.median(logd, axis=1, keepdims=True)
    room = _DK_CLIP_DECADES * np.log(10.0)
    return np.exp(np.clip(logd, mid - room, mid + room))


# The D-scales of step 2 are the minimisers of sigma_max(D M D^-1) at each
# frequency, but where that bound hardly depends on a scale (a closed loop
# that is block triangular at low frequencies, say) the minimiser runs off
# towards 0 or infinity for no gain. pendulum-nd's (thesis 6.3) span 9.2
# decades, flat at 10^6.5 below 5e-3 rad/s where mu = ||M22|| does not see
# the scale; fitted, they put D(s)'s poles near 6e-3 rad/s with a gain of
# 1e6, hinfsyn rejected every scaled plant (assumption A1: a mode judged to
# be at s = 0) down to order 3, and the order-0 fallback gave mu 57.
# _flatten_scales therefore pulls each block's scales into _DK_FLAT_DECADES
# either side of their median, frequency by frequency, only as far as the
# bound at that frequency rises by at most _DK_FLAT_RTOL (relative): where
# the scale matters it is kept. Measured on pendulum-nd: 2 decades (a span
# of 5.1) fits to 0.8 dB at order 4 and gives mu 0.500 after one scaled
# design; 3 decades fit to 1.7 dB and give the same mu; 4 decades already
# fail the synthesis at order 4. Designs whose scales lie within the band
# are not changed at all.
_DK_FLAT_RTOL = 1e-2
_DK_FLAT_DECADES = 2.0
# bisection steps on the fraction of the way to the band (2^-40 of it)
_DK_FLAT_STEPS = 40


def _scaled_sigma(M, blocks, logd):
    """sigma_max(D_L M D_R^-1) at every frequency, with D = diag(d_i I) and
    log d given per block and frequency (array (nblocks, N))."""
    rows = np.concatenate([np.repeat(logd[i][:, None], b.c, axis=1)
                           for i, b in enumerate(blocks)], axis=1)
    cols = np.concatenate([np.repeat(logd[i][:, None], b.r, axis=1)
                           for i, b in enumerate(blocks)], axis=1)
    S = M * np.exp(rows[:, :, None] - cols[:, None, :])
    return np.linalg.svd(S, compute_uv=False)[:, 0]


def _flatten_scales(M, blocks, scales, rtol=None):
    """Scales (nblocks, N) moved into ``_DK_FLAT_DECADES`` decades of each
    block's median where that keeps sigma_max(D M D^-1) within ``1 + rtol``
    of its value at the given scales, frequency by frequency.

    ``M`` is the closed loop's response (N, sum c, sum r). log sigma_max(D M
    D^-1) is convex in log d (Sezginer and Overton, 1990), so for one block,
    the others fixed, the scales that keep it below a level form an interval
    containing the given scale; each block in turn moves, by bisection, to
    the point of that interval nearest to the band. Every move keeps the
    bound below the level, so the result does too. The last block (the
    performance block) keeps d = 1.
    """
    rtol = _DK_FLAT_RTOL if rtol is None else rtol
    logd = np.log(scales)
    level = _scaled_sigma(M, blocks, logd) * (1.0 + rtol)
    for i in range(len(blocks) - 1):          # the last block keeps d = 1
        start = logd[i].copy()
        mid = np.median(start)
        room = _DK_FLAT_DECADES * np.log(10.0)
        goal = np.clip(start, mid - room, mid + room)
        trial = logd.copy()
        trial[i] = goal
        ok = _scaled_sigma(M, blocks, trial) <= level
        lo, hi = np.zeros_like(start), np.ones_like(start)   # fraction of the way
        lo[ok] = 1.0
        for _ in range(_DK_FLAT_STEPS):
            mid = 0.5 * (lo + hi)
            trial[i] = start + mid * (goal - start)
            good = _scaled_sigma(M, blocks, trial) <= level
            lo = np.where(good, mid, lo)
            hi = np.where(good, hi, mid)
        logd[i] = start + lo * (goal - start)
    # scales that did not move are returned as given (not exp(log(d)))
    return np.where(logd == np.log(scales), scales, np.exp(logd))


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
    # the strictly proper parts (D is shared); a pole on the axis gives inf,
    # and the comparison below fails on the NaN: P is kept
    zero = np.zeros_like(D)
    full = freqresp(control.StateSpace(A, B, C, zero), w, "P")
    red = (freqresp(control.StateSpace(Am, Bm, Cm, zero), w, "P") if Am.size
           else np.zeros_like(full))
    with np.errstate(invalid="ignore"):
        if not np.max(np.abs(full - red)) <= _MINREAL_CHECK * max(np.max(np.abs(full)),
                                                                  _TINY_NORM):
            return P
    return control.StateSpace(Am, Bm, Cm, D)


_TINY_NORM = 1e-300



# ----------------------------------------------------------------------------
# the four steps
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class _Fits:
    """The D-scale data of step 3 (array (nblocks, N)) and their fits (one
    per block but the last)."""
    scales: np.ndarray
    fits: tuple

    @property
    def systems(self):
        return [f.system for f in self.fits]


def _synthesis_step(Ps, Pmin, nmeas, ncon, blk, omega, data):
    """Step 1: fix D, find K: ``hinfsyn`` on the scaled plant ``Ps``.

    Returns ``(hinfsyn result, data)``. A fitted D-scale can put roots far
    outside the data's range and make the scaled plant too stiff for the
    synthesis, or put a root of D(s) so close to s = 0 that the scaled plant
    fails an assumption the original plant met (an uncontrollable mode "on"
    the axis); then the D-scales ``data`` are fitted again one order lower,
    down to constants, and the ``data`` actually used are returned.
    """
    while True:
        try:
            return hinfsyn(Ps, nmeas, ncon), data
        except (ValueError, RuntimeError):
            used = tuple(f.order for f in data.fits) if data is not None else ()
            if not used or max(used) == 0:
                raise
            fits = tuple(fit_dscale_info(omega, data.scales[i], max(n - 1, 0))
                         for i, n in enumerate(used))
            data = _Fits(data.scales, fits)
            Ps = scaled_plant(Pmin, nmeas, ncon, blk, data.systems)


def _analysis_step(P, K, nmeas, ncon, blk, omega, it):
    """Step 2: fix K, optimise D(j w) at every frequency: ``(CL, mussv
    result, refined peak)`` of the closed loop of the ORIGINAL plant."""
    CL = lower_lft(P, K, nmeas, ncon)
    if unstable_poles(CL).size:
        raise RuntimeError(         # cannot happen: D(s) is outside the loop
            f"Iteration {it}: the controller does not stabilise the "
            "original plant although it stabilises the scaled one.")
    mres = mussv(CL, blk, omega)
    # the peak between grid points too: the grid's maximum can be far below
    # the closed loop's mu (a resonance between two points)
    return CL, mres, mu_peak(CL, blk, omega, result=mres)


def _fit_step(CL, mres, blocks, omega, orders) -> _Fits:
    """Step 3: approximate each block's D(j w) by a dynamic system D(s)."""
    scales = _block_scales(mres, blocks, omega)
    scales = _clip_scales(_flatten_scales(freqresp(CL, omega), blocks, scales))
    return _Fits(scales, tuple(fit_dscale_info(omega, scales[i], n)
                               for i, n in enumerate(orders)))


# ----------------------------------------------------------------------------
# the loop
# ----------------------------------------------------------------------------

def _progress_line(rec):
    """The plain text line ``progress=True`` prints for one iteration."""
    return (f"DK-iteration {rec.iteration}: gamma {rec.gamma:.4g}, mu peak "
            f"{rec.mu_peak:.4f} at {rec.mu_peak_frequency:.3g} rad/s, controller "
            f"order {rec.controller_order} ({rec.seconds:.1f} s)")


#: What :func:`check_target` adds to a refused ``target``.
TARGET_HINT = ("target is the mu peak below which DK-iteration stops (1: robust "
               "performance reached); use target=None for no target (go on "
               "while mu improves by more than rtol).")
#: What :func:`check_rtol` adds to a refused ``rtol``.
RTOL_HINT = ("rtol is the relative improvement of the mu peak below which "
             "DK-iteration stops (0.01: stop when a design lowers the peak by "
             "less than 1 %; an improvement of 100 % or more can never be "
             "reached); use rtol=0 to go on while mu decreases at all.")


def check_target(target):
    """dkiter's ``target``: a float > 0, or None (no target).

    The one check of ``target`` (:func:`dkiter` and
    :meth:`fourdof_edu.designs.Design.synthesize` call it), so both refuse
    a wrong one in the same words.
    """
    if target is None:
        return None
    return as_positive_float(target, "target", hint=TARGET_HINT)


def check_rtol(rtol):
    """dkiter's ``rtol``: a float ``0 <= rtol < 1`` (0: go on while the peak
    decreases at all; 1 or more would ask every design to lower the peak by
    100 % or more, so every run would stop after its second design).

    The one check of ``rtol`` (:func:`dkiter` and
    :meth:`fourdof_edu.designs.Design.synthesize` call it).
    """
    return as_positive_float(rtol, "rtol", allow_zero=True, below=1.0,
                             hint=RTOL_HINT)


def _check_dkiter_args(P, nmeas, ncon, blk, omega, iterations, order, callback,
                       target, rtol):
    """dkiter's arguments, checked and converted before any computation:
    ``(P, nmeas, ncon, blocks, omega, iterations, orders, target, rtol)``."""
    P = as_statespace(P, "P", allow_static=False)
    nmeas, ncon = check_partition(P, nmeas, ncon)
    blocks = _check_loop_blk(P, nmeas, ncon, blk)
    # the D-scales are fitted on a logarithmic frequency axis
    omega = check_frequencies(omega, allow_zero=False, increasing=True)
    iterations = check_count(iterations, "iterations",
                             "the largest number of controller designs")
    orders = check_orders(order, len(blocks) - 1)
    if orders and omega.size < 2 * max(orders) + 2:
        raise ValueError(
            f"Parameter omega has {omega.size} frequencies, but a D-scale fit "
            f"of order {max(orders)} needs at least {2 * max(orders) + 2}; use "
            "more frequencies (e.g. np.logspace(-3, 3, 61)) or a lower order.")
    if callback is not None and not callable(callback):
        raise TypeError("Parameter callback should be callable (it is called "
                        "with each iteration's DKIteration record) or None, but "
                        f"got {describe(callback)}.")
    return (P, nmeas, ncon, blocks, omega, iterations, orders, check_target(target),
            check_rtol(rtol))


def dkiter(P, nmeas, ncon, blk, omega, iterations=4, order=4, callback=None, *,
           target=1.0, rtol=DK_RTOL, progress=False) -> DKResult:
    """mu-synthesis by DK-iteration (thesis 4.4.2).

    Repeats the four steps of thesis 4.4.2 (see the module documentation,
    one function per step): (1) an H-infinity controller for the D-scaled
    plant (:func:`fourdof_edu.hinf.hinfsyn`); (2) the mu bounds of the
    closed loop of the ORIGINAL plant over ``omega``
    (:func:`fourdof_edu.mu.mussv`), with the peak refined between grid
    points (:func:`fourdof_edu.mu.mu_peak`); (3) a fit of each block's
    optimal D-scale by a stable, minimum-phase D(s) (:func:`fit_dscale_info`);
    (4) the scaled plant ``diag(D_L, I) P diag(D_R^-1, I)``
    (:func:`scaled_plant`).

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
        H-infinity design). Default 4. One of the three stopping rules (see
        Notes), with ``target`` and ``rtol``.
    order : int or sequence of int, optional
        Order (0 to 8) of every fitted D-scale, or one order per block except
        the last. Default 4.
    callback : callable, optional
        Called once per iteration, right after it, with its
        :class:`DKIteration` record (e.g. to print or draw progress). Default
        None: nothing is reported.
    target : float or None, optional
        Stop as soon as the refined mu peak is below ``target`` (a float
        > 0; default 1: robust performance reached). ``None``: no target, go
        on while the peak improves by ``rtol`` (see Notes), which can lower
        mu below 1 further.
    rtol : float, optional
        Relative improvement of the refined mu peak, against the best so
        far, below which the iteration stops with ``'no improvement'`` (a
        float ``0 <= rtol < 1``; default ``DK_RTOL = 1e-3``). A larger
        ``rtol`` stops sooner; 0 goes on while the peak decreases at all;
        1 or more is refused (an improvement of 100 % or more can never be
        reached, so every run would stop after its second design).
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
    The stopping rules, checked after each design in this order, with the
    ``stop_reason`` each gives:

    1. the refined mu peak is below ``target`` (skipped when ``target`` is
       None): ``'mu below T'``, e.g. ``'mu below 1'`` for the default;
    2. the peak did not decrease by more than ``rtol`` relative to the best
       peak so far (``peak >= best * (1 - rtol)``), or ``blk`` has a single
       block (nothing to scale, so another design would be the same):
       ``'no improvement'``;
    3. ``iterations`` designs are done: ``'iteration limit'``.

    Whatever stopped it, the best iteration's controller, by refined peak,
    is returned (DK-iteration is not guaranteed to decrease mu: the fitted
    D-scales are approximations), so a design that did not improve costs
    time but never a worse result.

    If the synthesis fails on a scaled plant (a fitted D-scale with roots
    far outside ``omega`` can make it too stiff), the D-scales are fitted
    again one order lower, down to constants; ``fit_orders`` in the history
    shows the orders that were used.

    Only D-scales are used. For full blocks a scalar ``d_i`` is fitted; a
    repeated scalar block (complex or real) is scaled by a scalar ``d_i I``
    (the geometric mean of the eigenvalues of its optimal Hermitian D), a
    restriction of the optimal scaling. Before the fit, each block's
    D-scale data are pulled to within two decades of their median wherever
    that raises the bound at that frequency by at most 1 % (where mu does
    not depend on a scale, mussv's optimum runs off towards 0 or infinity,
    and a D(s) spanning many decades makes the scaled plant too stiff to
    synthesise: pendulum-nd, thesis 6.3), then clipped to five decades
    around their median. Real blocks get no G-scales in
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

    The stopping rules: the default stops at once here (mu < 1 already);
    with no target it goes on while mu improves; a large ``rtol`` stops it
    as soon as an improvement is smaller than that:

    >>> w = np.logspace(-2, 2, 30)
    >>> on = dkiter(P, 1, 1, [[1, 1], [1, 1]], w, iterations=3, order=1, target=None)
    >>> res.stop_reason, len(on.history), on.stop_reason, bool(on.mu_peak < res.mu_peak)
    ('mu below 1', 3, 'iteration limit', True)
    >>> dkiter(P, 1, 1, [[1, 1], [1, 1]], w, iterations=3, order=1, target=None,
    ...        rtol=0.5).stop_reason
    'no improvement'
    """
    (P, nmeas, ncon, blocks, omega, iterations, orders, target,
     rtol) = _check_dkiter_args(P, nmeas, ncon, blk, omega, iterations, order,
                                callback, target, rtol)
    # the synthesis works on a minimal realisation (duplicated modes removed);
    # mu is computed on the closed loop of the plant as given
    Pmin = _minimal_plant(P, omega)
    history, best, data = [], None, None
    Ps, reason = Pmin, "iteration limit"
    for it in range(1, iterations + 1):
        t0 = time.perf_counter()
        # step 1: fix D (none in the first iteration), find K by H-infinity
        hres, used = _synthesis_step(Ps, Pmin, nmeas, ncon, blk, omega, data)
        if used is not data:          # refitted one order lower: record that
            history[-1] = dataclasses.replace(
                history[-1], fit_orders=tuple(f.order for f in used.fits),
                dscale_fits=used.fits,
                fit_errors_db=tuple(f.error_db_max for f in used.fits))
        # step 2: fix K, optimise D(j w) at every frequency; mu of the design
        CL, mres, pk = _analysis_step(P, hres.K, nmeas, ncon, blk, omega, it)
        peak = float(pk.upper)
        improved = best is None or peak < best[0] * (1 - rtol)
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
            # step 3: approximate each D(j w) by a dynamic system D(s)
            data = _fit_step(CL, mres, blocks, omega, orders)
            fits = data.fits
            # step 4: include D(s) and D(s)^-1 into the plant
            Ps = scaled_plant(Pmin, nmeas, ncon, blk, data.systems)
        rec = DKIteration(
            iteration=it, gamma=float(hres.gamma), mu_peak=peak,
            mu_peak_frequency=float(pk.frequency),
            mu_lower_peak=float(np.max(mres.lower)),
            fit_orders=tuple(f.order for f in fits),
            fit_errors_db=tuple(f.error_db_max for f in fits),
            controller_order=int(hres.K.nstates),
            seconds=time.perf_counter() - t0,
            mu_upper=np.asarray(mres.upper, dtype=float), dscale_fits=fits, peak=pk)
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
