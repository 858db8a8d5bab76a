"""Structured singular value (mu): upper and lower bounds (thesis 4.4.1).

For a matrix ``M`` and a set of block-diagonal perturbations ``Delta`` with a
prescribed structure, ``mu(M)`` is ``1 / min{ sigma_max(Delta) :
det(I - M Delta) = 0 }`` (zero if no structured ``Delta`` makes ``I - M Delta``
singular). Computing it exactly is NP-hard, so, like mu-Tools, :func:`mussv`
returns two bounds, ``lower <= mu(M) <= upper``, each with a certificate:

* the **upper bound** comes with D-scales (and, for real blocks, G-scales)
  that prove ``I - M Delta`` nonsingular for every structured
  ``sigma_max(Delta) < 1 / upper``;
* the **lower bound** comes with a structured ``delta`` of size
  ``sigma_max(delta) = 1 / lower`` that makes ``I - M delta`` singular.

Block structure (mu-Tools convention)
-------------------------------------
``blk`` has one row per block, ``Delta = diag(Delta_1, Delta_2, ...)``:

========== =============================================================
``[r, c]`` full complex block ``Delta_i`` of size r-by-c (``c >= 1``)
``[k, 0]`` repeated complex scalar ``delta_i * I_k``
``[-k, 0]`` repeated real scalar ``delta_i * I_k``, ``delta_i`` real
========== =============================================================

``Delta`` is then ``(sum r)``-by-``(sum c)`` and ``M`` must be
``(sum c)``-by-``(sum r)`` so that ``M Delta`` is square (for the scalar
blocks ``r = c = k``). ``[1, 1]`` and ``[1, 0]`` are the same 1-by-1 complex
block. This is the convention of mu-Tools ``mu`` and of MATLAB's ``mussv``
(whose documentation calls ``[r c]`` an "r-by-c complex full-block
perturbation").

Upper bound: D- and G-scales
----------------------------
For every ``D`` that commutes with the structure and is positive definite
(``d_i I`` on a full block, a Hermitian positive definite matrix on a
repeated scalar block), ``mu(M) <= sigma_max(D M D^-1)``: the D-scales of
thesis Figure 18. With real blocks the bound of Fan, Tits and Doyle (1991)
adds a Hermitian ``G`` on the real blocks: with ``Mt = D M D^-1``,

    mu(M)^2 <= lambda_max( Mt^H Mt + j (G Mt - Mt^H G) )          (*)

which is ``sigma_max(Mt)^2`` when ``G = 0``. The bound is minimised over
``D`` and ``G`` (a quasi-convex problem: every local minimum is global). At
the optimum the largest eigenvalue of (*) is often multiple and the function
is not differentiable there, so it is minimised through the smooth
approximation ``f_mu = mu log sum_i exp(lambda_i / mu)`` (which exceeds
``lambda_max`` by at most ``mu log n``) by a trust-region Newton method with
exact second derivatives, following the minimiser as ``mu`` goes to zero
with a predictor step (a path-following method). Where the maximum is simple
(common, though not universal: in the distillation column's robust
performance problem it is double at every frequency) this is Newton's method on
``lambda_max`` and converges in a few steps; it stops when the Newton
decrement is at rounding level, or right after a full Newton step from a
decrement below 1e-9 (relative) that the quadratic model predicted to 1e-3
(quadratic convergence puts the next decrement far below rounding). Each
frequency starts from the best of the previous frequency's scales (warm
start), their linear and quadratic extrapolation along the grid, and
balanced scales (Perron vectors as in Safonov, and Osborne's iteration at
the first frequency). For purely complex structures with diagonal scales
the same method first runs on all frequencies at once (a line search in
place of the trust region), and only the frequencies it does not finish go
through the frequency-by-frequency loop. When every scale is diagonal
(full blocks and 1-by-1 scalars, the structures of SLICOT ab13md) the
derivatives are formed from a few K-by-K products in the log-scales and G
entries of the single indices, then mapped to the parameters. The returned bound is recomputed from the
returned scales, so it is a bound whatever the optimiser did. With real
blocks the infimum is often approached only as a D-scale goes to zero while
G grows; the iteration then stops when it stalls, or where the matrix of
(*) would exceed 1e7 times its top eigenvalue (beyond that, rounding would
blur the bound by more than 1e-9): a valid, slightly conservative bound.

Lower bound: power iteration and a local search
-----------------------------------------------
The lower bound starts with the power iteration of Packard, Fan and Doyle
(1988) for complex blocks, with the projected update of Young and Doyle
(1997) for the real ones, run on all matrices at once from several starts
(the top eigenvector of (*) mapped back through D, the dominant eigenvector
of ``M``, and seeded random vectors). For complex structures the first start
comes from the upper bound's optimum: a combination of the top singular
vectors with equal block norms (closed form for a double singular value
and two or three full blocks), where the bounds meet; it runs alone first,
and the other starts only where the bounds stay more than 1e-9 apart. A fixed point gives a structured ``Q``
of norm 1 with ``M Q a = beta a``. For complex structures the perturbation
is ``delta = Q e^(-j phi) / rho`` with ``rho e^(j phi)`` the dominant
eigenvalue of ``M Q``, so that ``M delta`` has the eigenvalue 1 exactly.

With real blocks the phases of the real scalars cannot be rotated, so the
real scalars ``x`` are fixed and the complex blocks close the loop through
the remaining matrix ``F(x)`` (an LFT): ``lower(x) = min(1 / max|x_i|,
rho_c(F(x)))``. It is maximised over ``x`` from the power iteration's real
scalars (scaled along their direction, then Nelder-Mead), and, when that
stays below the upper bound, from the corners of the box of real scalars;
the searches of all matrices of a stack run in lockstep (batched linear
algebra), each matrix also starting from the previous one's solution.
For purely real structures a real eigenvalue of ``M diag(x)`` is needed:
the corners with one scalar free are searched exactly (a polynomial root
problem; for a rank-one ``M`` the optimum is of that form).

Every ``delta`` is checked: block structure, ``sigma_min(I - M delta)`` at
rounding level and ``sigma_max(delta) = 1 / lower``; ``lower <= upper`` is
checked too, and a violation raises ``RuntimeError`` instead of returning a
wrong number. With real blocks mu can be discontinuous: for purely real
structures and complex ``M`` a destabilising real perturbation often does
not exist or is not found, and ``lower`` is 0 (an honest, if useless, lower
bound) with ``delta`` zero; a perturbation that is singular only to rounding
level but exceeds the certified upper bound (data that is real up to
rounding, where mu jumps) is discarded the same way.

References: Doyle (1982); Packard and Doyle, "The complex structured singular
value", Automatica 29(1), 1993; Fan, Tits and Doyle, IEEE TAC 36(1), 1991;
Young and Doyle, IEEE TAC 42(1), 1997.
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np
import scipy.linalg.lapack
import scipy.optimize
import control

from fourdof_edu._validate import (ExactResponse, as_matrix, as_real_vector,
                                   as_statespace,
                                   balance_states, check_blk, check_frequencies,
                                   describe, freqresp)

__all__ = ["mussv", "MuResult", "mu_peak", "MuPeak"]

_TINY = np.finfo(float).tiny

# Upper bound: smoothing parameter of f_mu relative to lambda_max, at the
# start and at the end (the end value bounds the optimality error of the
# returned bound by about _MU_END * log(n), relative).
_MU_START = 1e-2
_MU_END = 1e-13
_MU_REDUCTION = 1e-3        # mu shrinks by this factor per predictor step
_MU_PATIENCE = 10           # ... or, nearly centred, after this many
_MAX_NEWTON = 200           # cap per frequency; the bound stays valid anyway
# Newton's method: eigenvalues of the Hessian below this (relative) are
# raised to it in the convergence measure
_HESS_FLOOR = 1e-14
# Newton's method stops after a full Newton step taken from a decrement
# below _EARLY_DEC (relative) whose decrease the quadratic model predicted
# to within _EARLY_RATIO (see _upper_one)
_EARLY_DEC = 1e-9
_EARLY_RATIO = 1e-3
# Newton's method: the tests of convergence and of the path (relative to
# lambda_max, "scale", or to the smoothing mu) in _upper_one
_NEWTON_TOL = 1e-14         # Newton decrement at rounding level: converged
_MU_END_SLACK = 1e-6        # mu counts as final within this (scale drifts)
_CENTRED = 1e-3             # decrement <= this * mu: near the minimiser of f_mu
_NEARLY_CENTRED = 1e-2      # ... or this, after _MU_PATIENCE iterations
# weights below _ACTIVE_WEIGHT change f_mu and its derivatives by less than
# 1e-16 relative (those eigenvalues are left out of the derivatives); below
# _SMOOTH_WEIGHT in total, f_mu is lambda_max to rounding ("smooth")
_ACTIVE_WEIGHT = 1e-18
_SMOOTH_WEIGHT = 1e-17
# the scale of the tolerances follows lambda_max down, but by at most this
# factor per iteration (a bound that collapses towards 0 must not make every
# test pass at once)
_SCALE_DRIFT = 1e-3
# Stagnation: an infimum approached only as a D-scale goes to 0 (with real
# blocks) is reached slowly: after _STALL_START iterations, stop when the
# last _STALL_WINDOW gained less than _STALL_GAIN relative
_STALL_START = 30
_STALL_WINDOW = 20
_STALL_GAIN = 1e-8
# Trust region (the textbook constants of More and Sorensen's method):
# start and largest radius in the metric of _trust_region_trials (log D, so
# 10 is a factor e^10), shrink by _SHRINK when the model predicted the
# decrease poorly (ratio < _POOR_RATIO), grow by _GROW when well
# (> _GOOD_RATIO) on the boundary (within _ON_BOUNDARY of the radius);
# accept any step with ratio > _ACCEPT_RATIO; give up after _MAX_TRIALS
# shrinks or below _RADIUS_MIN
_RADIUS_START = 1.0
_RADIUS_MAX = 10.0
_RADIUS_MIN = 1e-14
_SHRINK = 0.25
_GROW = 2.0
_POOR_RATIO = 0.25
_GOOD_RATIO = 0.75
_ON_BOUNDARY = 0.9
_ACCEPT_RATIO = 1e-4
_MAX_TRIALS = 40
# A step on the boundary that the model predicted to within _EXTEND_RATIO is
# extended to _EXTEND_FACTOR times its length while the extended step's
# ratio stays in [_EXTEND_LOW, _EXTEND_HIGH] (the quadratic model still
# right to about a third) and f_mu keeps falling
_EXTEND_RATIO = 0.9
_EXTEND_FACTOR = 4.0
_EXTEND_LOW = 0.75
_EXTEND_HIGH = 1.33
# Balanced starts: every block norm gets this fraction of the largest added
# (so the Perron vectors exist and are positive); Osborne's iteration is a
# start only, a few sweeps to 1e-3 in log d are enough
_IRREDUCIBLE = 1e-14
_OSBORNE_SWEEPS = 30
_OSBORNE_TOL = 1e-3
# Lower bound: power iterations, and how many random starts beside the
# deterministic ones.
_POWER_ITERATIONS = 100
_RANDOM_STARTS = 3
# For complex structures the upper bound's certificate gives a start at (or
# next to) the fixed point: it runs alone first, at most
# _SEED_POWER_ITERATIONS times, and the other starts run only where it
# leaves the bounds more than _LOWER_GAP (relative) apart: a gap that small
# is invisible in any printed result (6 significant digits), while the
# extra starts cost as much as the rest of mussv.
_SEED_POWER_ITERATIONS = 30
_LOWER_GAP = 1e-9
# A top singular value of the optimally scaled matrix counts as double
# (see _subspace_vectors) when sigma_2^2 >= (1 - _DOUBLE_TOL) sigma_1^2: the
# optimiser leaves the two within about _MU_END of each other, far inside.
_DOUBLE_TOL = 1e-6
_SEED = 20240613
# Mixed real/complex structures (_mixed_lower_batch): lower(x) is searched
# along directions d as x = d / t over _SCAN_POINTS values of t in
# _SCAN_RANGE * ||M|| (_FINE_SCAN_POINTS for the corners of the real box),
# each grid maximum refined to the crossing rho_c(F(d / t)) = t in at most
# _CROSSING_ITERATIONS regula-falsi steps (it converges superlinearly; 60 is
# a cap, not a budget). A start within _MIXED_MEETS (relative) of the upper
# bound is kept as it is: polishing gains at most that, far below the
# 6 printed digits, and the polish is the expensive step. Otherwise the
# best start is polished by Nelder-Mead with scipy's method: a first
# simplex of edge _NM_SIMPLEX * max|x0|, _NM_FEV_PER_DIM * (n + 1) function
# values, stopped when the simplex is within _NM_XATOL * max|x0| and its
# values within _NM_FATOL * lower(x0) (the budget usually ends it first);
# _NM_SIGMA is scipy's shrink factor.
_MIXED_MEETS = 1e-6
_SCAN_RANGE = (1e-3, 1e3)
_SCAN_POINTS = 13
_FINE_SCAN_POINTS = 49
_CROSSING_ITERATIONS = 60
_NM_SIMPLEX = 0.05
_NM_FEV_PER_DIM = 40
_NM_XATOL = 1e-11
_NM_FATOL = 1e-13
_NM_SIGMA = 0.5
# Acceptance of a destabilising perturbation (relative to 1 + ||M delta||).
_SINGULAR_TOL = 1e-8
_CONSISTENCY_TOL = 1e-8     # lower <= upper * (1 + this)
# G-scales are kept below _G_CAP * ||M||: a larger G only exploits
# imaginary parts of relative size 1 / _G_CAP, i.e. data that is real up to
# rounding, where mu is discontinuous.
_G_CAP = 1e8
# With G-scales the matrix of (*) can be much larger than its top
# eigenvalue (G cancels the growth of a column of D M D^-1 as a D-scale
# goes to 0), and its computed eigenvalues then carry rounding errors of the
# order of eps * ||H||: scales are accepted only while the "condition"
# (||Mt||_F^2 + 2 ||G Mt||_F) / |lambda_max| stays below _COND_CAP, which
# keeps the rounding of the bound below about 1e-9 relative; a start (e.g.
# the previous frequency's scales) must be below _START_COND, to leave room.
_COND_CAP = 1e7
_START_COND = 1e5
# Full Hermitian D-scales (repeated scalar blocks of size > 1) are applied
# as products E M E^-1, which lose about eps * cond(E) of relative accuracy
# (diagonal scales scale entries exactly and need no cap): the optimiser
# accepts only scales with cond(E) <= _D_COND_CAP, keeping the rounding of
# the bound below about 1e-8 relative.
_D_COND_CAP = 1e8
# A warm start extrapolated along a grid moves each log D-scale by at most
# this much from the previous frequency's (a factor e^3 = 20): the optimal
# scales of neighbouring grid points differ far less, and an unbounded
# extrapolation of a jump (a D-scale that goes to 0 or infinity at one
# frequency) overflows within a few frequencies.
_EXTRAP_MAX = 3.0


@dataclass(frozen=True)
class MuResult:
    """Bounds on mu with their certificates (see :func:`mussv`).

    Shapes follow ONE rule: the result has a frequency (or stack) axis
    exactly when the input has one. For a single matrix (a 2-D array)
    ``upper`` and ``lower`` are Python floats and ``dl``, ``dr``, ``delta``,
    ``g`` have no leading axis; for a stack (3-D array, even of one matrix),
    an LTI system on a grid or a FrequencyResponseData they are arrays with
    a leading axis of length ``N`` (one per matrix or frequency), also for
    ``N = 1``. ``np.atleast_1d(res.upper)`` treats both alike. ``n = sum
    c`` (rows of ``M``) and ``m = sum r`` (columns).

    Attributes
    ----------
    upper : float or ndarray (N,)
        Upper bound, ``sqrt(max(0, lambda_max(Mt^H Mt + j(g Mt - (g Mt)^H))))``
        with ``Mt = dl M dr^-1``; for purely complex structures ``g = 0`` and
        this is ``sigma_max(dl M dr^-1)``.
    lower : float or ndarray (N,)
        Lower bound, ``1 / sigma_max(delta)``; 0 where no destabilising
        perturbation was found.
    dl, dr : ndarray (n, n) and (m, m), or (N, n, n) and (N, m, m)
        Left and right D-scales (mu-Tools ``unwrapd``): block diagonal,
        ``d_i I_c`` / ``d_i I_r`` on a full ``[r, c]`` block, the same
        Hermitian positive definite matrix on both sides of a repeated scalar
        block. Normalised so that the last full block has ``d = 1`` (if there
        is no full block, the last block has determinant 1).
    delta : ndarray (m, n) or (N, m, n)
        Structured perturbation with ``det(I - M delta) = 0`` and
        ``sigma_max(delta) = 1 / lower`` (zero where ``lower`` is 0).
    omega : ndarray (N,) or None
        Frequencies (rad/s) of an LTI input, the given ``omega`` of a stack,
        else None.
    g : ndarray (m, n) or (N, m, n)
        G-scales of the real blocks in scaled coordinates, placed like
        ``delta`` (zero on complex blocks and everywhere for purely complex
        structures); see ``upper``.
    """

    upper: object
    lower: object
    dl: np.ndarray
    dr: np.ndarray
    delta: np.ndarray
    omega: object
    g: np.ndarray

    def _summary(self):
        """(headline, rows) for the reprs: rows of (label, lower, upper)."""
        if np.ndim(self.upper) == 0:
            return (f"MuResult: {self.lower:.6g} <= mu <= {self.upper:.6g} "
                    f"(one matrix)", [])
        up, lo = np.asarray(self.upper), np.asarray(self.lower)
        k = int(np.argmax(up))
        where = (f"at {float(self.omega[k]):.6g} rad/s" if self.omega is not None
                 else f"at matrix {k}")
        gap = np.max((up - lo) / np.where(up > 0, up, 1.0))
        head = (f"MuResult: {up.size} points, peak upper bound {up[k]:.6g} {where} "
                f"(lower {lo[k]:.6g} there), largest relative gap {gap:.2g}")
        rows = []
        show = range(up.size) if up.size <= 6 else sorted({0, k, up.size - 1})
        for i in show:
            label = (f"{float(self.omega[i]):.6g} rad/s" if self.omega is not None
                     else f"matrix {i}")
            rows.append((label, float(lo[i]), float(up[i])))
        return head, rows

    def __repr__(self):
        head, rows = self._summary()
        lines = [head]
        if rows:
            lines.append("  point                 lower       upper")
            lines += [f"  {a:<18} {b:10.6g}  {c:10.6g}" for a, b, c in rows]
            lines.append("  (the grid's maximum; mu_peak() refines it between grid points)")
        return "\n".join(lines)

    def _repr_html_(self):
        head, rows = self._summary()
        body = "".join(f"<tr><td>{html.escape(a)}</td><td>{b:.6g}</td><td>{c:.6g}</td></tr>"
                       for a, b, c in rows)
        table = ("<table><thead><tr><th>point</th><th>lower</th><th>upper</th>"
                 f"</tr></thead><tbody>{body}</tbody></table>") if rows else ""
        return f"<p>{html.escape(head)}</p>{table}"


# --------------------------------------------------------------------------
# Block structure


class _Structure:
    """The block structure and the coordinates the algorithms work in.

    Non-square full blocks are padded with zeros to square ones: ``M`` is
    embedded into a ``K``-by-``K`` matrix ``Mp`` (zero rows and columns where
    a block is padded), which changes neither mu nor the bounds.
    """

    def __init__(self, blk):
        self.blocks = check_blk(blk)
        self.nrows = sum(b.c for b in self.blocks)     # rows of M
        self.ncols = sum(b.r for b in self.blocks)     # columns of M
        self.K = sum(b.size for b in self.blocks)
        rows, cols = [], []
        for b in self.blocks:
            rows.extend(range(b.start, b.start + b.c))
            cols.extend(range(b.start, b.start + b.r))
        self.row_index = np.array(rows, dtype=int)     # M rows in Mp
        self.col_index = np.array(cols, dtype=int)     # M columns in Mp
        self.block_of = np.repeat(np.arange(len(self.blocks)),
                                  [b.size for b in self.blocks])
        self.starts = np.array([b.start for b in self.blocks])
        self.kinds = np.array([b.kind for b in self.blocks])
        self.has_real = bool(np.any(self.kinds == "real"))
        full = [i for i, b in enumerate(self.blocks) if b.kind == "full"]
        self.norm_block = full[-1] if full else len(self.blocks) - 1
        self._bases()
        self._units()

    def _bases(self):
        """Count the scale parameters and prepare their directions.

        The D-scales move as ``E <- expm(sum theta_k B_k) E`` with Hermitian
        block-diagonal ``B_k`` (the identity on a full block, any Hermitian
        direction on a repeated scalar block), which keeps ``E`` in the
        commutant of the structure. Scaling all of D at once changes
        nothing, so one block, the reference, drops its identity direction
        (see :meth:`directions`). ``C_k`` are the Hermitian directions of G
        on the real blocks.
        """
        self.pd = sum(1 if b.kind == "full" else b.size ** 2
                      for b in self.blocks) - 1
        self.pg = sum(b.size ** 2 for b in self.blocks if b.kind == "real")
        # with only full blocks and 1-by-1 scalars every direction is a
        # diagonal matrix: then products with B_k, C_k are elementwise
        self.diagonal = all(b.kind == "full" or b.size == 1 for b in self.blocks)
        self._directions = {}

    def directions(self, ref):
        """The directions with block ``ref`` as the reference (cached)."""
        if ref not in self._directions:
            self._directions[ref] = _Directions(self, ref)
        return self._directions[ref]

    def block_scales(self, E):
        """Size of each block of the D-scale ``E`` (to pick the reference)."""
        if self.diagonal:
            return np.abs(np.diag(E)[self.starts])
        return np.array([np.linalg.norm(E[b.start:b.start + b.size,
                                          b.start:b.start + b.size], 2)
                         for b in self.blocks])

    def _units(self):
        """Groups scaled together by the balanced start: a full block, or a
        single entry of a repeated scalar block (diagonal D there)."""
        edges = []
        for b in self.blocks:
            if b.kind == "full":
                edges.append(b.start)
            else:
                edges.extend(range(b.start, b.start + b.size))
        self.unit_starts = np.array(edges, dtype=int)
        self.unit_sizes = np.diff(np.append(self.unit_starts, self.K))

    def pad(self, M):
        """Embed (..., nrows, ncols) matrices into (..., K, K)."""
        Mp = np.zeros(M.shape[:-2] + (self.K, self.K), dtype=complex)
        Mp[..., self.row_index[:, None], self.col_index[None, :]] = M
        return Mp

    def unpad_delta(self, Dp):
        """Padded (..., K, K) perturbation -> (..., ncols, nrows) delta."""
        return Dp[..., self.col_index[:, None], self.row_index[None, :]]

    def text(self):
        return ", ".join(b.text() for b in self.blocks)


class _Directions:
    """Directions of the D- and G-scales with one reference block, whose
    overall size stays fixed (it loses its identity direction).

    The G-scales are kept in the coordinates of the unscaled matrix divided
    by the reference block's D (see :func:`_move`). With the largest block
    as the reference, a D-scale that tends to zero (an infimum that is not
    attained, common with real blocks) is approached along a straight line
    in these coordinates, which Newton's method follows quickly.
    """

    def __init__(self, st, ref):
        K = st.K
        Bs, Cs = [], []
        for i, b in enumerate(st.blocks):
            sl = slice(b.start, b.start + b.size)
            if b.kind == "full":
                if i != ref:
                    B = np.zeros((K, K), complex)
                    B[sl, sl] = np.eye(b.size)
                    Bs.append(B)
                continue
            basis = _hermitian_basis(b.size)
            for E in basis[1:] if i == ref else basis:
                B = np.zeros((K, K), complex)
                B[sl, sl] = E
                Bs.append(B)
            if b.kind == "real":
                for E in basis:
                    C = np.zeros((K, K), complex)
                    C[sl, sl] = E
                    Cs.append(C)
        self.pd, self.pg = len(Bs), len(Cs)
        p = self.pd + self.pg
        self.B = np.zeros((p, K, K), complex)
        self.C = np.zeros((p, K, K), complex)
        if Bs:
            self.B[:self.pd] = Bs
        if Cs:
            self.C[self.pd:] = Cs
        self.BD = self.B[:self.pd]
        self.CG = self.C[self.pd:]
        self.diagonal = st.diagonal
        if self.diagonal:
            self.bdiag = np.real(np.einsum("kii->ki", self.B))
            self.cdiag = np.real(np.einsum("kii->ki", self.C))

    def bmul(self, V):
        """``B_k @ V`` for all k: (p, K) for a vector, (p, K, n) for a matrix."""
        if self.diagonal:
            return self.bdiag[:, :, None] * V if V.ndim == 2 else self.bdiag * V
        return self.B @ V

    def cmul(self, V):
        """``C_k @ V`` for all k (zero for the D-directions)."""
        if self.diagonal:
            return self.cdiag[:, :, None] * V if V.ndim == 2 else self.cdiag * V
        return self.C @ V

    def direction(self, d):
        """``T = sum d_k B_k`` (Hermitian, K-by-K) and ``sum d_k C_k``."""
        if self.diagonal:
            return (np.diag(d[:self.pd] @ self.bdiag[:self.pd]).astype(complex),
                    np.diag(d[self.pd:] @ self.cdiag[self.pd:]).astype(complex))
        return (np.tensordot(d[:self.pd], self.BD, axes=1),
                np.tensordot(d[self.pd:], self.CG, axes=1))


def _hermitian_basis(r):
    """Real basis of the r-by-r Hermitian matrices, identity-like first.

    The first element is ``E_00``; dropping it leaves a complement of the
    identity (used to fix the overall scale of D).
    """
    out = []
    for a in range(r):
        E = np.zeros((r, r), complex)
        E[a, a] = 1.0
        out.append(E)
    s = 1.0 / np.sqrt(2.0)
    for a in range(r):
        for b in range(a + 1, r):
            E = np.zeros((r, r), complex)
            E[a, b] = E[b, a] = s
            out.append(E)
            E = np.zeros((r, r), complex)
            E[a, b], E[b, a] = 1j * s, -1j * s
            out.append(E)
    return out


# --------------------------------------------------------------------------
# Input


def _as_stack(M, omega, name="M"):
    """Return ``(stack (N, n, m) complex, omega or None, single)``; ``name``
    is the argument's name in messages."""
    if isinstance(M, control.FrequencyResponseData):
        if omega is not None:
            w = as_real_vector(omega, "omega")
            if w.shape != M.omega.shape or not np.allclose(w, M.omega, rtol=0,
                                                             atol=0):
                raise ValueError(
                    "Parameter omega was given for a FrequencyResponseData M, "
                    "which is evaluated at its own frequencies "
                    f"({M.omega.size} of them); leave omega=None.")
        data = np.asarray(M.frdata if hasattr(M, "frdata") else M.fresp)
        stack = np.moveaxis(data, -1, 0).astype(complex)
        _check_finite(stack, name, M.omega)
        return stack, np.array(M.omega, dtype=float), False
    if isinstance(M, (control.StateSpace, control.TransferFunction)):
        if omega is None:
            raise ValueError(
                f"Parameter omega is required when {name} is an LTI system (got "
                f"{describe(M)}): pass the frequencies in rad/s, e.g. "
                "omega=np.logspace(-2, 2, 61).")
        if isinstance(M, control.StateSpace):
            # finite A, B, C, D; continuous time (sigma's and the norms' sentence)
            M = as_statespace(M, name)
        elif not all(np.all(np.isfinite(np.asarray(p, dtype=float)))
                     for rows in (M.num, M.den) for row in rows for p in row):
            raise ValueError(
                f"Parameter {name} has NaN or infinite coefficients in its "
                "transfer function; check how it was built.")
        else:
            as_statespace(M, name)      # the same continuous-time check
        w = check_frequencies(omega)
        stack = freqresp(M, w, name)
        _check_finite(stack, name, w, evaluated=True)
        return stack, w, False
    try:
        arr = np.asarray(M)
    except Exception:
        arr = None
    if arr is None or not (np.issubdtype(arr.dtype, np.number)
                           or arr.dtype == bool):
        raise TypeError(
            "Parameter M should be a matrix (n, m), a stack of matrices "
            "(N, n, m), a control.StateSpace / TransferFunction (with omega) "
            f"or a control.FrequencyResponseData, but got {describe(M)}.")
    if arr.ndim not in (2, 3):
        raise ValueError(
            f"Parameter M has shape {arr.shape} but should be a matrix (n, m) "
            "or a stack of matrices (N, n, m).")
    single = arr.ndim == 2
    if single:
        as_matrix(arr, name)        # the package's sentence for NaN / inf
    stack = arr.astype(complex)[None] if single else arr.astype(complex)
    if stack.shape[0] == 0:
        raise ValueError("Parameter M is an empty stack (N = 0 matrices).")
    w = None
    if omega is not None:
        w = as_real_vector(omega, "omega")
        if w.size != stack.shape[0]:
            raise ValueError(
                f"Parameter omega has {w.size} entries but M is a stack of "
                f"{stack.shape[0]} matrices; give one frequency per matrix or "
                "omega=None.")
    _check_finite(stack, name, w)
    return stack, w, single


def _response_function(sys):
    """``omega -> G(j omega)`` as (N, p, m) for repeated evaluation (the
    package's one evaluator, :func:`fourdof_edu._validate.freqresp`, with
    the balanced realisation computed once); a pole on the axis gives
    infinite entries (reported by the caller)."""
    if isinstance(sys, control.TransferFunction):
        return lambda omega: freqresp(sys, omega, "sys")
    ss = as_statespace(sys, "sys")
    return ExactResponse(*balance_states(ss))


def _check_finite(stack, name, omega, evaluated=False):
    """as_matrix's sentence for a NaN / inf entry, saying where in the stack;
    the pole hint only when a system was evaluated (``evaluated``)."""
    bad = ~np.all(np.isfinite(stack), axis=(1, 2))
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        where = (f"at omega = {float(omega[k])!r} rad/s (index {k})"
                 if omega is not None else f"in matrix {k} of the stack")
        try:
            as_matrix(stack[k], name)
        except ValueError as err:
            text = str(err)[:-1]            # "Parameter M contains NaN or infinite entries"
        hint = (": a pole on the imaginary axis gives an infinite frequency "
                "response; move the frequency or the pole" if evaluated else "")
        raise ValueError(f"{text} {where}{hint}.")


# --------------------------------------------------------------------------
# Upper bound


def _hmat(Mt, Gt):
    """The Hermitian matrix of (*): ``Mt^H Mt + j (Gt Mt - Mt^H Gt)``."""
    H = Mt.conj().T @ Mt
    if Gt is not None:
        GM = Gt @ Mt
        H = H + 1j * (GM - GM.conj().T)
    return 0.5 * (H + H.conj().T)


def _eig_desc(H):
    """Eigenvalues (descending) and eigenvectors of a Hermitian matrix,
    from its upper triangle. LAPACK zheevd is called directly: numpy's
    wrapper costs as much as the decomposition of a small matrix."""
    if not np.all(np.isfinite(H)):
        # (LAPACK would print "illegal value" noise and return garbage)
        raise np.linalg.LinAlgError("the matrix of the bound is not finite")
    lam, X, info = scipy.linalg.lapack.zheevd(H)
    if info != 0:
        lam, X = np.linalg.eigh(H, UPLO="U")
    return lam[::-1], X[:, ::-1]


def _eigh_sym(A):
    """``np.linalg.eigh`` of a real symmetric matrix (upper triangle) by
    LAPACK dsyevd directly."""
    ev, V, info = scipy.linalg.lapack.dsyevd(A)
    if info != 0:
        ev, V = np.linalg.eigh(A, UPLO="U")
    return ev, V


def _balanced_starts(Mp, st):
    """Diagonal D-scales for every matrix of a padded (N, K, K) stack, as
    (N, K) positive vectors: from the Perron vectors of each matrix
    (Safonov), or, where they fail, from Osborne's iteration, and from
    Osborne's iteration for the first matrix (which has no warm start) as
    a second candidate, returned separately (None if not computed).

    Both work on the matrix ``F`` of block Frobenius norms between the
    units (full blocks, or single entries of scalar blocks): Perron scaling
    ``D = diag(sqrt(y / x))`` from the right and left Perron vectors ``x``,
    ``y`` of ``F``, and Osborne's iteration, which minimises
    ``||D M D^-1||_F``. The Perron vectors of all matrices are computed at
    once (batched eigen-decompositions).
    """
    N = Mp.shape[0]
    us = st.unit_starts
    u = us.size
    if u == 1:
        return np.ones((N, st.K)), None
    A2 = np.abs(Mp) ** 2
    F2 = np.add.reduceat(np.add.reduceat(A2, us, axis=1), us, axis=2)
    # irreducible (a positive matrix has positive Perron vectors)
    F2 = F2 + _IRREDUCIBLE * np.maximum(F2.max(axis=(1, 2)), _TINY)[:, None, None]
    ev, V = np.linalg.eig(np.sqrt(F2))
    k = np.argmax(ev.real, axis=1)
    x = np.abs(np.take_along_axis(V, k[:, None, None], axis=2)[:, :, 0])
    try:
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:             # a defective one: one by one
        Vi = np.full_like(V, np.nan)
        for n in range(N):
            try:
                Vi[n] = np.linalg.inv(V[n])
            except np.linalg.LinAlgError:
                pass
    y = np.abs(np.take_along_axis(Vi, k[:, None, None], axis=1)[:, 0, :])  # left Perron
    ok = np.all(x > 0, axis=1) & np.all(y > 0, axis=1)
    d = np.sqrt(np.where(ok[:, None], y, 1.0) / np.where(ok[:, None], x, 1.0))
    for n in np.flatnonzero(~ok):
        d[n] = _osborne(F2[n])
    first = _osborne(F2[0]) if ok[0] else None

    def expand(dv):
        dd = dv[..., np.repeat(np.arange(u), st.unit_sizes)]
        return dd / dd[..., st.starts[st.norm_block], None]

    return expand(d), None if first is None else expand(first)


def _osborne(F2):
    """Osborne's iteration on squared block norms ``F2``: the diagonal
    ``d`` that (nearly) minimises ``||D F D^-1||_F``."""
    F2 = F2.copy()
    np.fill_diagonal(F2, 0.0)
    logd = np.zeros(F2.shape[0])
    for _ in range(_OSBORNE_SWEEPS):
        d2 = np.exp(2 * logd)
        row = (F2 / d2[None, :]).sum(axis=1) * d2
        col = (F2 * d2[:, None]).sum(axis=0) / d2
        # row * t + col / t (t = the change of d_i^2) is least at
        # t = sqrt(col / row): d_i changes by (col / row)^(1/4)
        step = 0.25 * np.log(col / row)
        logd += step
        if np.max(np.abs(step)) < _OSBORNE_TOL:
            break
    return np.exp(logd)


def _smoothed(lam, mu):
    """``f_mu`` and its weights ``w_i = exp(lambda_i / mu) / sum(...)``."""
    e = np.exp((lam - lam[0]) / mu)
    s = e.sum()
    return lam[0] + mu * np.log(s), e / s


def _move(E, Einv, Gt, d, P):
    """Scales after a step ``d`` in the directions ``P``: ``E <- expm(T) E``,
    and ``G`` kept in the unscaled coordinates (``Gt`` is G seen through the
    current scaling, ``E^-H G E^-1``)."""
    T, dG = P.direction(d)
    if P.diagonal:
        t = np.real(np.diag(T))
        eT, eTi = np.exp(t), np.exp(-t)
        E, Einv = eT[:, None] * E, Einv * eTi[None, :]
        if Gt is not None:
            Gt = (Gt + dG) * eTi[:, None] * eTi[None, :]
        return E, Einv, Gt
    s, V = np.linalg.eigh(T)
    eT = (V * np.exp(s)) @ V.conj().T
    eTi = (V * np.exp(-s)) @ V.conj().T
    E, Einv = eT @ E, Einv @ eTi
    if Gt is not None:
        Gn = eTi @ (Gt + dG) @ eTi
        Gt = 0.5 * (Gn + Gn.conj().T)
    return E, Einv, Gt


def _derivatives(Mt, Gt, X, nq, P):
    """First and second derivatives of the eigenvalues of (*).

    Returns ``Y`` (p, K, K) with ``Y[k] = X^H (dH/dtheta_k) X`` and ``S``
    (nq, p, p) with ``S[a, k, l] = x_a^H (d2H/dtheta_k dtheta_l) x_a`` for
    the ``nq`` largest eigenvalues, for the directions ``P``. The scales move
    as in :func:`_move`, so at ``theta = 0``: ``dMt_k = B_k Mt - Mt B_k`` and
    ``dGt_k = C_k - B_k Gt - Gt B_k``.
    """
    p = P.pd + P.pg
    U = Mt @ X
    BX = P.bmul(X)
    AX = P.bmul(U) - Mt @ BX                  # dMt_k X
    AU = AX.conj().transpose(0, 2, 1) @ U
    Y = AU + AU.conj().transpose(0, 2, 1)
    if Gt is not None:
        GX = Gt @ X
        CX = P.cmul(X)
        BGX = P.bmul(GX)
        # Z_k = X^H (dGt_k Mt + Gt dMt_k) X
        Z = (CX.conj().transpose(0, 2, 1) @ U
             - BX.conj().transpose(0, 2, 1) @ (Gt @ U)
             - BGX.conj().transpose(0, 2, 1) @ U
             + GX.conj().T @ AX)
        Y = Y + 1j * (Z - Z.conj().transpose(0, 2, 1))
    # second derivatives along the top nq eigenvectors, as p x p Gram
    # matrices of B_k-images of a few vectors
    S = np.empty((nq, p, p))
    MtH = Mt.conj().T

    def gram(a, b):                           # G[k, l] = a_k^H b_l
        return a.conj() @ b.T

    def sym(G):
        return G + G.T

    for a in range(nq):
        x, u = X[:, a], U[:, a]
        bx, bu = BX[:, :, a], P.bmul(u)
        bv = P.bmul(MtH @ u)
        mbx = bx @ Mt.T                       # rows: Mt B_k x
        ax = bu - mbx                         # rows: dMt_k x
        # u^H Mt_kl x with Mt_kl = {B_k,B_l}/2 Mt + Mt {B_k,B_l}/2
        #                           - B_k Mt B_l - B_l Mt B_k
        s2 = (0.5 * sym(gram(bu, bu)) + 0.5 * sym(gram(bv, bx))
              - sym(gram(bu, mbx)))
        val = 2 * np.real(s2) + 2 * np.real(gram(ax, ax))
        if Gt is not None:
            g = Gt @ x
            gu = Gt @ u
            bg = P.bmul(g)
            cx = P.cmul(x)
            cu = P.cmul(u)
            bgu = P.bmul(gu)
            gbu = bu @ Gt.T                   # rows: Gt B_k u
            bgv = P.bmul(MtH @ g)
            gbx = bx @ Gt.T                   # rows: Gt B_k x
            # x^H Gt_kl Mt x, Gt_kl the second derivative of Gt
            z = (0.5 * sym(gram(bx, bgu)) + 0.5 * sym(gram(bg, bu))
                 + sym(gram(bx, gbu))
                 - sym(gram(bx, cu)) - sym(gram(cx, bu)))
            # x^H dGt_k dMt_l x (both orders)
            gkx = cx - bg - gbx
            z = z + sym(gram(gkx, ax))
            # x^H Gt Mt_kl x
            z = z + (0.5 * sym(gram(bg, bu)) + 0.5 * sym(gram(bgv, bx))
                     - sym(gram(bg, mbx)))
            val = val - 2 * np.imag(z)
        S[a] = val
    return Y, S


class _GeneralScales:
    """Scales as matrices, for any structure: a state is ``(E, Einv, Gt)``
    (``Gt`` None without real blocks), moved by :func:`_move` and
    differentiated by :func:`_derivatives`."""

    def __init__(self, st):
        self.st = st

    def from_diagonal(self, dd):
        """The state of diagonal D-scales ``dd`` and G = 0."""
        K = self.st.K
        return (np.diag(dd).astype(complex), np.diag(1.0 / dd).astype(complex),
                np.zeros((K, K), complex) if self.st.pg else None)

    def evaluate(self, Mp, state):
        E, Einv, Gt = state
        Mt = E @ Mp @ Einv
        lam, X = _eig_desc(_hmat(Mt, Gt))
        return Mt, lam, X

    def move(self, state, d, P):
        return _move(*state, d, P)

    def derivatives(self, Mt, state, X, wq, P):
        """``Y[k, a, b] = x_a^H (dH/dtheta_k) x_b`` for the ``nq = len(wq)``
        largest eigenvalues ``a`` and all ``b``, and ``sum_a wq_a S_a`` with
        the second derivatives ``S_a`` of :func:`_derivatives`."""
        nq = wq.size
        Y, S = _derivatives(Mt, state[2], X, nq, P)
        return Y[:, :nq], (wq @ S.reshape(nq, -1)).reshape(S.shape[1:])

    def block_scales(self, state):
        return self.st.block_scales(state[0])

    def size(self, Mt, state):
        """``||Mt||_F^2 + 2 ||Gt Mt||_F``, which bounds ``||H||_2``."""
        return np.vdot(Mt, Mt).real + 2.0 * np.linalg.norm(state[2] @ Mt)

    def condition(self, state):
        """Condition number of the D-scale ``E`` (see ``_D_COND_CAP``)."""
        sv = np.linalg.svd(state[0], compute_uv=False)
        return sv[0] / sv[-1] if sv[-1] > 0 else np.inf

    def g_size(self, state):
        """Largest |eigenvalue| of ``Gt`` (the size of a G step)."""
        return np.abs(np.linalg.eigvalsh(state[2])).max()

    def g_unscaled(self, state):
        """``||G||_2`` in the unscaled coordinates, ``G = E^H Gt E``."""
        E, _, Gt = state
        return np.linalg.norm(E.conj().T @ Gt @ E, 2)


class _DiagonalScales:
    """Scales as vectors, when every direction is diagonal (full blocks and
    1-by-1 scalars: all the structures ab13md supports).

    A state is ``(e, g)``: ``E = diag(e)`` with ``e > 0`` and ``Gt =
    diag(g)`` with real ``g`` (None without real blocks). The scaled matrix
    ``Mt = E M E^-1`` has entries ``m_ij e_i / e_j``, so a step moves the
    log-scale of every index, ``tau_i``, and the G entry of every real
    index, ``gamma_i``, and the bound (*) depends on the parameters only
    through these "atoms": ``tau = B^T theta``, ``gamma = C^T theta`` with
    the constant diagonals ``B``, ``C`` of the directions. The derivatives
    are taken with respect to the atoms in closed form (elementwise
    products and a few K-by-K matrix products, instead of one product per
    direction) and mapped to the parameters by the chain rule, which is
    exact because the map is linear.
    """

    def __init__(self, st):
        self.st = st
        self._maps = {}

    def atom_map(self, P):
        """(p, K) or (p, 2K) matrix from atom to parameter derivatives
        (the G atoms of complex indices have zero columns)."""
        key = id(P)
        if key not in self._maps:
            A = P.bdiag if self.st.pg == 0 else np.concatenate(
                [P.bdiag, P.cdiag], axis=1)
            self._maps[key] = np.ascontiguousarray(A)
        return self._maps[key]

    def from_diagonal(self, dd):
        return dd, np.zeros(self.st.K) if self.st.pg else None

    def evaluate(self, Mp, state):
        e, g = state
        Mt = (e[:, None] * Mp) / e
        H = Mt.conj().T @ Mt
        if g is not None:
            GM = g[:, None] * Mt
            H += 1j * (GM - GM.conj().T)
        # (zheevd reads the upper triangle: no need to symmetrise H)
        lam, X = _eig_desc(H)
        return Mt, lam, X

    def move(self, state, d, P):
        e, g = state
        tau = d @ P.bdiag
        if g is None:
            return e * np.exp(tau), None
        return e * np.exp(tau), (g + d @ P.cdiag) * np.exp(-2.0 * tau)

    def block_scales(self, state):
        return state[0][self.st.starts]

    def size(self, Mt, state):
        """``||Mt||_F^2 + 2 ||Gt Mt||_F``, which bounds ``||H||_2``."""
        return np.vdot(Mt, Mt).real + 2.0 * np.linalg.norm(state[1][:, None] * Mt)

    def g_size(self, state):
        return np.abs(state[1]).max()

    def g_unscaled(self, state):
        e, g = state
        return np.abs(e * e * g).max()

    def derivatives(self, Mt, state, X, wq, P):
        """First derivatives ``Y`` and weighted second derivatives, as
        :meth:`_GeneralScales.derivatives`, through the atoms.

        With ``U = Mt X``, ``V = Mt^H U`` and ``W = Mt^H Gt X``, the first
        derivatives are outer products of rows: ``x_a^H dH/dtau_i x_b =
        2 conj(U_ia) U_ib - conj(X_ia) V_ib - conj(V_ia) X_ib + j (conj(X_ia)
        (W_ib - g_i U_ib) + (g_i conj(U_ia) - conj(W_ia)) X_ib)`` and
        ``x_a^H dH/dgamma_i x_b = j (conj(X_ia) U_ib - conj(U_ia) X_ib)``.
        The second derivatives ``x_a^H (d2H) x_a``, summed with the weights
        ``wq``, need only the K-by-K matrices ``Oxx = sum_a w_a conj(x_a)
        x_a^T`` and ``Oux = sum_a w_a conj(u_a) x_a^T``: the derivative of
        ``Mt x`` in ``tau_i`` is ``e_i u_i - Mt e_i x_i``, and
        ``d2H/dgamma2 = 0``.
        """
        g = state[1]
        K = Mt.shape[0]
        nq = wq.size
        MtH = Mt.conj().T
        U = Mt @ X
        V = MtH @ U
        Xc, Uc = X.conj(), U.conj()
        Xq, Uq = Xc[:, :nq, None], Uc[:, :nq, None]
        # Y[k, a, b] = x_a^H (dH/d atom_k) x_b for the first nq a
        Yt = (Uq * (2.0 * U)[:, None, :] - Xq * V[:, None, :]
              - V[:, :nq, None].conj() * X[:, None, :])
        x, xc, u = X[:, :nq].T, Xc[:, :nq].T, U[:, :nq].T
        Oxx = (wq[:, None] * xc).T @ x
        Oux = (wq[:, None] * u.conj()).T @ x
        MO = Mt * Oux
        dd = wq @ (np.abs(u) ** 2 + np.real(V[:, :nq].T.conj() * x))
        if g is not None:
            W = MtH @ (g[:, None] * X)
            gU = g[:, None] * U
            Yt += 1j * (Xq * (W - gU)[:, None, :]
                        + (g[:, None] * Uc - W.conj())[:, :nq, None] * X[:, None, :])
            Y = np.concatenate([Yt, 1j * (Xq * U[:, None, :] - Uq * X[:, None, :])])
            MOc = MO - 1j * g[:, None] * (Mt * Oxx)
            dd -= wq @ (g * np.imag(xc * u) + np.imag(W[:, :nq].T.conj() * x))
        else:
            Y, MOc = Yt, MO
        # sum_a w_a Pm_a^H Pm_a with Pm_a = diag(u_a) - Mt diag(x_a)
        PP = np.real((MtH @ Mt) * Oxx - MO - MO.conj().T)
        Z = np.real(MOc)
        Stt = 2.0 * (PP - Z - Z.T)
        Stt.reshape(-1)[::K + 1] += 2.0 * dd + 2.0 * (wq @ np.abs(u) ** 2)
        if g is None:
            S = Stt
        else:
            # d2 / dtau_i dgamma_j: 2 Im(conj(x_j) Mt_ji x_i), plus
            # 2 Im(conj(x_j) u_j) on i = j
            Stg = 2.0 * np.imag(Mt * Oxx).T
            Stg = np.ascontiguousarray(Stg)
            Stg.reshape(-1)[::K + 1] += 2.0 * (wq @ np.imag(xc * u))
            S = np.zeros((2 * K, 2 * K))
            S[:K, :K] = Stt
            S[:K, K:] = Stg
            S[K:, :K] = Stg.T
        A = self.atom_map(P)
        Yp = (A @ Y.reshape(A.shape[1], -1)).reshape((A.shape[0], nq, K))
        return Yp, A @ S @ A.T


def _scales_for(st):
    return _DiagonalScales(st) if st.diagonal else _GeneralScales(st)


def _try_evaluate(sc, Mp, state):
    """``sc.evaluate(Mp, state)``, or None where the scales or the bound are
    not finite or the eigensolver fails (a step or a start too far out:
    ``exp`` overflows and the matrix of (*) holds inf or NaN). A caller
    treats None as a rejected step or a discarded start, never as a bound."""
    if not all(x is None or np.all(np.isfinite(x)) for x in state):
        return None
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            out = sc.evaluate(Mp, state)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        return None
    Mt, lam, X = out
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(Mt))
            and np.all(np.isfinite(X))):
        return None
    return out


def _unreliable(st, sc, Mt, lam, state):
    """Scales whose bound rounding would blur: see ``_COND_CAP`` (only G
    can make H much larger than lambda_max) and ``_D_COND_CAP`` (full
    Hermitian D-scales)."""
    if not st.diagonal and sc.condition(state) > _D_COND_CAP:
        return True
    return bool(st.pg) and sc.size(Mt, state) > _COND_CAP * abs(lam[0])


def _best_start(Mp, st, starts, sc):
    """``(lam, X, Mt, state)`` of the start with the smallest
    ``lambda_max``, among those that evaluate and leave room to move (see
    ``_START_COND``); the first start if none does (the balanced starts
    have G = 0, so they always leave room)."""
    best = None
    for state in starts:
        ev = _try_evaluate(sc, Mp, state)
        if ev is None:
            continue                   # a start that overflows: not a start
        Mt, lam, X = ev
        close = st.pg and sc.size(Mt, state) > _START_COND * abs(lam[0])
        close = close or (not st.diagonal and sc.condition(state) > _D_COND_CAP)
        if (best is None or lam[0] < best[0][0]) and not close:
            best = (lam, X, Mt, state)
    if best is None:
        Mt, lam, X = sc.evaluate(Mp, starts[0])
        best = (lam, X, Mt, starts[0])
    return best


def _newton_model(sc, Mt, state, lam, X, mu, P, p):
    """The smoothed function ``f_mu`` at the current scales, its weights
    ``w``, gradient, Hessian, the eigenvalue gradients ``dY`` of the
    ``nq`` active eigenvalues, and the eigendecomposition of the Hessian."""
    f0, w = _smoothed(lam, mu)
    # only the nq eigenvalues of non-negligible weight count (the others
    # change f_mu and its derivatives by less than 1e-16 relative)
    nq = max(1, int(np.count_nonzero(w > _ACTIVE_WEIGHT)))
    wq, lq = w[:nq], lam[:nq]
    Y, Sw = sc.derivatives(Mt, state, X, wq, P)
    dY = np.real(Y[:, np.arange(nq), np.arange(nq)])
    grad = dY @ wq
    # Hessian of the spectral function f_mu (Daleckii-Krein): divided
    # differences of the weights between eigenvalue pairs (a, b), a
    # active; a pair with b inactive stands for (b, a) too ...
    D = lq[:, None] - lam[None, :]
    aD = np.abs(D)
    big = np.where(D > 0, wq[:, None], w[None, :])   # weight of the larger
    Gam = np.where(aD > 0, -big * np.expm1(-aD / mu) / np.where(aD > 0, aD, 1.0), 0.0)
    Gam[:, nq:] *= 2.0
    Yf = Y.reshape(p, -1)
    hess = np.real((Yf * Gam.reshape(-1)) @ Yf.conj().T)
    # ... the weighted covariance of the eigenvalue gradients ...
    dc = dY - grad[:, None]
    hess += (dc * wq) @ dc.T / mu
    # ... and the second derivatives of H itself
    hess += Sw
    hess = 0.5 * (hess + hess.T)
    return f0, w, wq, lq, dY, grad, hess, _eigh_sym(hess)


def _upper_one(Mp, st, starts, sc=None, gcap=None):
    """Minimise the upper bound (*) for one padded matrix.

    ``starts`` is a list of candidate states of ``sc`` (a
    :class:`_DiagonalScales` or :class:`_GeneralScales`); the one with the
    smallest ``lambda_max`` is used; ``gcap`` bounds G (see ``_G_CAP``).
    Returns ``(state, iterations)``.

    Path following on the smoothing ``mu`` of f_mu: Newton steps (in a trust
    region, :func:`_trust_region_trials`) until the minimiser of f_mu is
    nearly reached ("centred"), then a smaller ``mu`` and a predictor step
    along the path, until ``mu`` reaches ``_MU_END`` (or f_mu is
    lambda_max to rounding: "smooth") and the Newton decrement is at
    rounding level.
    """
    sc = sc or _scales_for(st)
    lam, X, Mt, state = _best_start(Mp, st, starts, sc)
    p = st.pd + st.pg
    if p == 0 or lam[0] <= 0:
        return state, 0
    scale = abs(lam[0])
    mu = _MU_START * scale
    radius = _RADIUS_START
    if gcap is None:
        gcap = _G_CAP * max(np.linalg.norm(Mp, 2), _TINY)
    history = []
    it = at_mu = 0
    for it in range(1, _MAX_NEWTON + 1):
        if st.has_real and lam[0] < 0:
            break                              # bound 0: mu(M) = 0
        # stagnation: an infimum approached only as a D-scale goes to 0
        # (it happens with real blocks) is reached slowly
        history.append(lam[0])
        if (it > _STALL_START
                and history[-_STALL_WINDOW - 1] - lam[0] <= _STALL_GAIN * abs(lam[0])):
            break
        scale = max(abs(lam[0]), scale * _SCALE_DRIFT, _TINY)
        mu = min(mu, _MU_START * scale)       # the smoothing follows lambda down
        P = st.directions(int(np.argmax(sc.block_scales(state))))
        f0, w, wq, lq, dY, grad, hess, (ev, V) = _newton_model(
            sc, Mt, state, lam, X, mu, P, p)
        gv = V.T @ grad
        # Newton decrement with |eigenvalues| (the convergence measure) and
        # the derivative of the minimiser of f_mu with respect to mu
        evp = np.maximum(np.abs(ev), _HESS_FLOOR * max(np.abs(ev).max(), scale))
        dec = np.sum(gv ** 2 / evp)
        smooth = w[1:].sum() < _SMOOTH_WEIGHT     # f_mu = lambda_max here
        # mu at its end value (up to the drift of scale as lambda falls)
        final = mu <= _MU_END * scale * (1 + _MU_END_SLACK)
        if (smooth or final) and dec <= _NEWTON_TOL * scale:
            break                              # converged
        at_mu += 1
        centred = dec <= _CENTRED * mu or (at_mu > _MU_PATIENCE
                                           and dec <= _NEARLY_CENTRED * mu)
        if not smooth and not final and centred:
            # close enough to the minimiser of f_mu (or nearly so and no
            # closer after _MU_PATIENCE iterations: the minimiser may lie at
            # infinity): reduce mu, and predict the new minimiser (it moves
            # by -hess^-1 d(grad)/d(mu))
            mun = max(mu * _MU_REDUCTION, _MU_END * scale)
            lbar = wq @ lq
            dgdmu = -(dY * (wq * (lq - lbar))).sum(axis=1) / mu ** 2
            step = (mu - mun) * (V @ ((V.T @ dgdmu) / evp))
            new = sc.move(state, step, P)
            trial = _try_evaluate(sc, Mp, new)
            if (trial is not None
                    and _smoothed(trial[1], mun)[0] < _smoothed(lam, mun)[0]
                    and not _unreliable(st, sc, trial[0], trial[1], new)):
                state, (Mt, lam, X) = new, trial
            mu, at_mu = mun, 0
            continue
        out = _trust_region_trials(Mp, st, sc, state, P, f0, grad, hess, (ev, V),
                                   mu, radius, gcap, scale)
        accepted, newton, new, trial, f1, w1, ratio, radius = out
        if not accepted:
            if final:
                break
            mu, at_mu = max(mu * _MU_REDUCTION, _MU_END * scale), 0
            radius = _RADIUS_START
            continue
        state, (Mt, lam, X) = new, trial
        if (newton and (smooth or final) and dec <= _EARLY_DEC * scale
                and abs(ratio - 1.0) <= _EARLY_RATIO
                and (final or w1[1:].sum() < _SMOOTH_WEIGHT)):
            # a full Newton step from a small decrement, predicted by the
            # quadratic model to within _EARLY_RATIO: Newton's method
            # converges quadratically here, so the next decrement would be
            # of the order of dec^2 / scale, far below the test above
            break
    return state, it


def _trust_region_trials(Mp, st, sc, state, P, f0, grad, hess, eig_h, mu, radius,
                         gcap, scale):
    """One trust-region Newton step of :func:`_upper_one`: trial steps
    that shrink the region until one decreases f_mu enough, then, if the
    model predicted a step on the boundary well, longer steps along the
    same model. Returns ``(accepted, newton, state, evaluation, f_mu,
    weights, ratio, radius)``."""
    p = grad.size
    # the metric |d log D|, |d G| / gscale is fixed for this step, so is
    # the eigendecomposition of the scaled Hessian
    metric = np.ones(p)
    if st.pg:
        metric[st.pd:] = 1.0 / max(sc.g_size(state), np.sqrt(scale))
        eig = _eigh_sym(hess / metric[:, None] / metric[None, :])
    else:
        eig = eig_h

    def attempt(d):
        """(new state, its evaluation) or None if it is not acceptable."""
        new = sc.move(state, d, P)
        if st.pg and sc.g_unscaled(new) > gcap:
            # an unbounded G would exploit imaginary parts at rounding
            # level of data that is real up to rounding (see _G_CAP)
            return None
        trial = _try_evaluate(sc, Mp, new)
        if trial is None or _unreliable(st, sc, trial[0], trial[1], new):
            return None
        return new, trial

    accepted = newton = False
    new = trial = w1 = None
    f1 = ratio = np.nan
    size = 0.0
    for _ in range(_MAX_TRIALS):
        d, newton = _trust_region_step(grad, metric, radius, eig)
        pred = -(grad @ d + 0.5 * d @ hess @ d)
        if not pred > 0:
            radius *= _SHRINK
            continue
        got = attempt(d)
        if got is None:
            radius = _SHRINK * np.linalg.norm(metric * d)
            continue
        new, trial = got
        f1, w1 = _smoothed(trial[1], mu)
        ratio = (f0 - f1) / pred
        size = np.linalg.norm(metric * d)
        if ratio < _POOR_RATIO:
            radius = _SHRINK * size
        elif ratio > _GOOD_RATIO and size > _ON_BOUNDARY * radius:
            radius = min(_GROW * radius, _RADIUS_MAX)
        if ratio > _ACCEPT_RATIO:
            accepted = True
            break
        if radius < _RADIUS_MIN:
            break
    while accepted and not newton and ratio >= _EXTEND_RATIO and radius < _RADIUS_MAX:
        # the model predicted a step on the boundary well: try a longer one
        # from the same model before computing a new one (an iteration
        # costs derivatives; a trial costs one eigh)
        d2, newton2 = _trust_region_step(grad, metric, _EXTEND_FACTOR * size, eig)
        pred2 = -(grad @ d2 + 0.5 * d2 @ hess @ d2)
        got = attempt(d2) if pred2 > 0 else None
        if got is None:
            break
        f2, w2 = _smoothed(got[1][1], mu)
        ratio2 = (f0 - f2) / pred2
        if not (_EXTEND_LOW <= ratio2 <= _EXTEND_HIGH and f2 < f1):
            break
        (new, trial), newton, f1, w1, ratio = got, newton2, f2, w2, ratio2
        size = np.linalg.norm(metric * d2)
        radius = min(max(radius, _GROW * size), _RADIUS_MAX)
    return accepted, newton, new, trial, f1, w1, ratio, radius


def _trust_region_step(grad, metric, radius, eig):
    """Minimise ``grad.d + d.hess.d / 2`` subject to ``|metric * d| <= radius``.

    ``eig = (ev, V)`` is the eigendecomposition of the Hessian in the scaled
    variables ``metric * d``. The step is ``-(H + nu I)^-1 g`` with
    ``nu = 0`` if that is inside the region and ``H`` positive definite (a
    Newton step: the second result is True), else with the
    ``nu >= max(0, -lambda_min(H))`` that puts it on the boundary (More and
    Sorensen), found by safeguarded Newton on the secular equation.
    """
    ev, V = eig
    gv = V.T @ (grad / metric)
    gnorm = np.sqrt(gv @ gv)
    if gnorm == 0:
        return np.zeros_like(grad), False
    if ev[0] > 0:
        x = -gv / ev
        if np.sqrt(x @ x) <= radius:
            return (V @ x) / metric, True
    # |x(nu)| decreases from infinity (at nu = lo) to 0; it is below the
    # radius from nu = hi on
    lo = max(0.0, -ev[0])
    hi = lo + gnorm / radius + abs(ev).max()
    nu = hi
    g2 = gv * gv
    for _ in range(100):
        t = 1.0 / (ev + nu)
        nx = np.sqrt(g2 @ (t * t))
        if abs(nx - radius) <= 1e-6 * radius:
            break
        if nx > radius:
            lo = nu
        else:
            hi = nu
        # Newton on 1/|x(nu)| = 1/radius, kept inside the bracket
        dnx = -(g2 @ (t * t * t)) / nx
        nu_new = nu + (1.0 / nx - 1.0 / radius) * nx ** 2 / dnx if dnx < 0 else hi
        nu = nu_new if lo < nu_new < hi else 0.5 * (lo + hi)
        if hi - lo <= 1e-15 * hi:
            break
    x = -gv / (ev + nu)
    nx = np.sqrt(x @ x)
    if nx > radius:
        x *= radius / nx
    return (V @ x) / metric, False


# The batched path (purely complex structures with diagonal scales): the
# same smoothed Newton method as _upper_one, on all matrices at once, with a
# backtracking line search instead of the trust region. A matrix it does not
# finish goes to _upper_one (warm started, as before), so the batch never
# costs accuracy: it only takes the common case out of the Python loop.
_BATCH_ITERATIONS = 40      # then the remaining matrices go to _upper_one
_BATCH_MAX_STEP = 10.0      # largest step in the log-scales (a factor e^10)
_BATCH_BACKTRACKS = 12      # step halvings before a step counts as failed
_ARMIJO = 1e-4              # sufficient decrease, a fraction of the model's


def _batch_evaluate(Mp, e):
    """``Mt = E M E^-1``, descending eigenvalues and eigenvectors of
    ``Mt^H Mt`` for (n, K) positive scales ``e``, and a mask of the finite
    ones (a non-finite matrix is evaluated as zero and masked out)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        Mt = e[:, :, None] * Mp / e[:, None, :]
        H = Mt.conj().transpose(0, 2, 1) @ Mt
    ok = np.all(np.isfinite(H), axis=(1, 2)) & np.all(np.isfinite(e), axis=1)
    H[~ok] = 0.0
    lam, X = np.linalg.eigh(H)
    return Mt, lam[:, ::-1], X[:, :, ::-1], ok


def _batch_smoothed(lam, mu):
    """:func:`_smoothed` for (n, K) eigenvalues and (n,) smoothing."""
    E = np.exp((lam - lam[:, :1]) / mu[:, None])
    s = E.sum(axis=1)
    return lam[:, 0] + mu * np.log(s), E / s[:, None]


def _batch_derivatives(Mt, lam, X, w, mu, A):
    """Gradient (n, p), Hessian (n, p, p) of f_mu and the eigenvalue
    gradients dY (n, p, K), for diagonal complex scales: the formulas of
    :meth:`_DiagonalScales.derivatives` (all K eigenvalues weighted, no G)
    and the Hessian assembly of :func:`_upper_one`, batched. ``A`` maps the
    atoms (log-scales of the indices) to the parameters."""
    K = Mt.shape[1]
    diag = np.eye(K, dtype=bool)
    MtH = Mt.conj().transpose(0, 2, 1)
    U = Mt @ X
    V = MtH @ U
    Xc, Uc = X.conj(), U.conj()
    # Yt[n, i, a, b] = x_a^H (dH / dtau_i) x_b
    Yt = (Uc[:, :, :, None] * (2.0 * U)[:, :, None, :]
          - Xc[:, :, :, None] * V[:, :, None, :]
          - V.conj()[:, :, :, None] * X[:, :, None, :])
    XT = X.transpose(0, 2, 1)
    Oxx = (Xc * w[:, None, :]) @ XT
    MO = Mt * ((Uc * w[:, None, :]) @ XT)
    u2 = np.abs(U) ** 2
    dd = np.einsum("nia,na->ni", 2.0 * u2 + np.real(V.conj() * X), w)
    PP = np.real((MtH @ Mt) * Oxx - MO - MO.conj().transpose(0, 2, 1))
    Z = np.real(MO)
    Stt = 2.0 * (PP - Z - Z.transpose(0, 2, 1))
    Stt[:, diag] += 2.0 * dd
    Yp = np.einsum("ki,niab->nkab", A, Yt)
    dY = np.real(np.einsum("nkaa->nka", Yp))
    grad = np.einsum("nka,na->nk", dY, w)
    # Daleckii-Krein divided differences (their limit w / mu for a tie)
    D = lam[:, :, None] - lam[:, None, :]
    aD = np.abs(D)
    big = np.where(D > 0, w[:, :, None], w[:, None, :])
    m3 = mu[:, None, None]
    Gam = np.where(aD > 0, -big * np.expm1(-aD / m3) / np.where(aD > 0, aD, 1.0),
                   big / m3)
    Gam[:, diag] = 0.0
    hess = np.real(np.einsum("nkab,nlab,nab->nkl", Yp, Yp.conj(), Gam))
    dc = dY - grad[:, :, None]
    hess += np.einsum("nka,na,nla->nkl", dc, w, dc) / m3
    hess += A @ Stt @ A.T
    return grad, 0.5 * (hess + hess.transpose(0, 2, 1)), dY


class _Batch:
    """The state of the batched minimisation: scales ``e`` (N, K), their
    evaluation, the smoothing ``mu`` and the bookkeeping of
    :func:`_upper_one`, per matrix."""

    def __init__(self, Mp, e0):
        self.Mp, self.e = Mp, e0.copy()
        self.Mt, self.lam, self.X, ok = _batch_evaluate(Mp, self.e)
        N = e0.shape[0]
        self.done = np.zeros(N, bool)
        # not for the batch: non-finite starts, and M = 0 (bound 0)
        self.bad = ~ok | ~(self.lam[:, 0] > 0)
        self.scale = np.maximum(np.abs(self.lam[:, 0]), _TINY)
        self.mu = _MU_START * self.scale
        self.at_mu = np.zeros(N, int)
        self.iterations = np.zeros(N, int)

    def accept(self, rows, e, ev, mask):
        """Take the new scales ``e`` (evaluated as ``ev``) where ``mask``."""
        g = rows[mask]
        self.e[g] = e[mask]
        self.Mt[g], self.lam[g], self.X[g] = (x[mask] for x in ev[:3])


def _upper_batch(Mp, st, e0):
    """Minimise the upper bound for all matrices of a padded (N, K, K)
    stack at once (purely complex structure, diagonal scales), from the
    balanced scales ``e0`` (N, K). Returns ``(e, finished, iterations)``:
    the scales and a mask of the matrices that met :func:`_upper_one`'s
    convergence test; the others are for :func:`_upper_one`."""
    A = st.directions(st.norm_block).bdiag           # (p, K)
    b = _Batch(Mp, e0)
    for _ in range(_BATCH_ITERATIONS):
        act = np.flatnonzero(~b.done & ~b.bad)
        if act.size == 0:
            break
        b.iterations[act] += 1
        lam = b.lam[act]
        sc = np.maximum(np.maximum(np.abs(lam[:, 0]), b.scale[act] * _SCALE_DRIFT), _TINY)
        b.scale[act] = sc
        mu = np.minimum(b.mu[act], _MU_START * sc)
        f0, w = _batch_smoothed(lam, mu)
        grad, hess, dY = _batch_derivatives(b.Mt[act], lam, b.X[act], w, mu, A)
        ev, V = np.linalg.eigh(hess)
        gv = np.einsum("nkj,nk->nj", V, grad)
        evp = np.maximum(np.abs(ev), _HESS_FLOOR * np.maximum(
            np.abs(ev).max(axis=1), sc)[:, None])
        dec = np.sum(gv ** 2 / evp, axis=1)
        smooth = w[:, 1:].sum(axis=1) < _SMOOTH_WEIGHT
        final = mu <= _MU_END * sc * (1 + _MU_END_SLACK)
        conv = (smooth | final) & (dec <= _NEWTON_TOL * sc)
        b.done[act[conv]] = True
        b.at_mu[act] += 1
        centred = (dec <= _CENTRED * mu) | ((b.at_mu[act] > _MU_PATIENCE)
                                            & (dec <= _NEARLY_CENTRED * mu))
        predict = ~conv & ~smooth & ~final & centred
        mu_next = mu.copy()
        r = np.flatnonzero(predict)
        if r.size:
            mu_next[r] = _batch_predictor(b, act[r], lam[r], w[r], mu[r], sc[r],
                                          dY[r], V[r], evp[r], A)
        r = np.flatnonzero(~conv & ~predict)
        if r.size:
            mu_next[r] = _batch_newton(b, act[r], f0[r], grad[r], hess[r], V[r], gv[r],
                                       ev[r], evp[r], dec[r], smooth[r], final[r],
                                       mu[r], sc[r], A)
        b.mu[act] = mu_next
    return b.e, b.done & ~b.bad, b.iterations


def _batch_predictor(b, rows, lam, w, mu, sc, dY, V, evp, A):
    """Reduce mu on centred rows and predict the new minimiser (as in
    :func:`_upper_one`); returns the new mu."""
    mun = np.maximum(mu * _MU_REDUCTION, _MU_END * sc)
    lbar = np.einsum("na,na->n", w, lam)
    dgdmu = -np.einsum("nka,na->nk", dY, w * (lam - lbar[:, None])) / mu[:, None] ** 2
    step = (mu - mun)[:, None] * np.einsum(
        "nkj,nj->nk", V, np.einsum("nkj,nk->nj", V, dgdmu) / evp)
    with np.errstate(over="ignore", invalid="ignore"):
        e = b.e[rows] * np.exp(step @ A)
    ev = _batch_evaluate(b.Mp[rows], e)
    with np.errstate(over="ignore", invalid="ignore"):
        better = ev[3] & (_batch_smoothed(ev[1], mun)[0] < _batch_smoothed(lam, mun)[0])
    b.accept(rows, e, ev, better)
    b.at_mu[rows] = 0
    return mun


def _batch_newton(b, rows, f0, grad, hess, V, gv, ev, evp, dec, smooth, final, mu,
                  sc, A):
    """A (modified) Newton step with backtracking on f_mu for each row; a
    row whose step fails reduces mu (at the final mu it is left to
    :func:`_upper_one`), and a full, well-predicted Newton step from a small
    decrement finishes a row (the early stop of :func:`_upper_one`).
    Returns the new mu."""
    n = rows.size
    d = -np.einsum("nkj,nj->nk", V, gv / evp)
    nd = np.linalg.norm(d, axis=1)
    d *= np.minimum(1.0, _BATCH_MAX_STEP / np.maximum(nd, _TINY))[:, None]
    newton = (ev[:, 0] > 0) & (nd <= _BATCH_MAX_STEP)
    pred = -(np.einsum("nk,nk->n", grad, d) + 0.5 * np.einsum("nk,nkl,nl->n", d, hess, d))
    t = np.ones(n)
    accepted = np.zeros(n, bool)
    f1 = np.full(n, np.inf)
    w_top = np.ones(n)
    todo = np.arange(n)
    for _ in range(_BATCH_BACKTRACKS):
        if todo.size == 0:
            break
        with np.errstate(over="ignore", invalid="ignore"):
            e = b.e[rows[todo]] * np.exp((t[todo, None] * d[todo]) @ A)
        out = _batch_evaluate(b.Mp[rows[todo]], e)
        with np.errstate(over="ignore", invalid="ignore"):
            fa, wa = _batch_smoothed(out[1], mu[todo])
        fa = np.where(out[3], fa, np.inf)
        good = (fa < f0[todo]) & (
            fa <= f0[todo] - _ARMIJO * t[todo] * np.maximum(pred[todo], 0.0))
        gi = todo[good]
        accepted[gi] = True
        f1[gi], w_top[gi] = fa[good], wa[good, 0]
        b.accept(rows[todo], e, out, good)
        todo = todo[~good]
        t[todo] *= 0.5
    mu_next = mu.copy()
    failed = ~accepted
    b.bad[rows[failed & final]] = True          # for _upper_one
    red = failed & ~final
    mu_next[red] = np.maximum(mu[red] * _MU_REDUCTION, _MU_END * sc[red])
    b.at_mu[rows[red]] = 0
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = (f0 - f1) / np.where(pred > 0, pred, np.inf)
    early = (accepted & newton & (t == 1.0) & (smooth | final)
             & (dec <= _EARLY_DEC * sc) & (np.abs(ratio - 1.0) <= _EARLY_RATIO)
             & (final | (1.0 - w_top < _SMOOTH_WEIGHT)))
    b.done[rows[early]] = True
    return mu_next


def _hermitian_scales(E, Gt, st):
    """Replace each block of ``E`` by the Hermitian factor of its polar
    decomposition ``E_i = U_i D_i`` (same bound: ``D M D^-1`` is ``E M E^-1``
    up to a unitary similarity) and normalise. Returns ``(Dp, Dpinv, Gt)``."""
    K = st.K
    Dp = np.zeros((K, K), complex)
    Dpi = np.zeros((K, K), complex)
    Ut = np.zeros((K, K), complex)
    for b in st.blocks:
        sl = slice(b.start, b.start + b.size)
        Eb = E[sl, sl]
        if b.kind == "full":
            d = abs(Eb[0, 0])
            Dp[sl, sl] = d * np.eye(b.size)
            Dpi[sl, sl] = np.eye(b.size) / d
            Ut[sl, sl] = (Eb[0, 0] / d) * np.eye(b.size)
        else:
            W, s, Vh = np.linalg.svd(Eb)
            Dp[sl, sl] = (Vh.conj().T * s) @ Vh
            Dpi[sl, sl] = (Vh.conj().T / s) @ Vh
            Ut[sl, sl] = W @ Vh
    nb = st.blocks[st.norm_block]
    sl = slice(nb.start, nb.start + nb.size)
    if nb.kind == "full":
        c = Dp[nb.start, nb.start].real
    else:
        c = np.exp(np.mean(np.log(np.linalg.eigvalsh(Dp[sl, sl]))))
    Dp, Dpi = Dp / c, Dpi * c
    if Gt is not None:
        Gt = Ut.conj().T @ Gt @ Ut
        Gt = 0.5 * (Gt + Gt.conj().T)
    return Dp, Dpi, Gt


# --------------------------------------------------------------------------
# Lower bound


class _PowerIteration:
    """Batched power iteration over matrices and starts.

    Vectors ``b, a, z, w`` live in the padded coordinates; ``a`` and ``z``
    meet the rows of ``Mp`` (columns of Delta), ``b`` and ``w`` its columns.
    A fixed point satisfies ``Mp b = beta a``, ``Mp^H z = beta w``,
    ``b = Q a``, ``z = Q^H w`` with ``Q`` structured of norm 1, so that
    ``Mp Q`` has the eigenvalue ``beta``.
    """

    def __init__(self, st):
        self.st = st
        k = st.block_of
        self.full = st.kinds[k] == "full"
        self.cscal = st.kinds[k] == "complex"
        self.real = st.kinds[k] == "real"
        self.bstarts = st.starts
        self.real_blocks = np.flatnonzero(st.kinds == "real")

    def seg(self, v):
        return np.add.reduceat(v, self.bstarts, axis=-1)

    def expand(self, v):
        return v[..., self.st.block_of]

    def run(self, Mp, b, w, q, iterations=_POWER_ITERATIONS):
        """Iterate from ``b, w`` (shape (N, S, K)) and real scalars ``q``
        (N, S, nblocks), at most ``iterations`` times. Returns final
        ``a, w, q, beta``.

        Each (matrix, start) pair stops on its own once it has converged
        (``beta`` to 1e-13 relative, the vectors to 1e-11), so one slow
        start does not keep the converged ones iterating."""
        N, S, K = b.shape
        tiny = 1e-300
        rows = np.repeat(np.arange(N), S)
        b = b.reshape(N * S, K)
        w = w.reshape(N * S, K)
        q = q.reshape(N * S, -1).copy()
        b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), tiny)
        w = w / np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), tiny)
        a = np.zeros_like(b)
        beta = np.zeros(N * S)
        act = np.arange(N * S)
        step = 1.0
        it = 0
        for it in range(iterations):
            M = Mp[rows[act]]
            ba_, wa, qa = b[act], w[act], q[act]
            aa = (M @ ba_[:, :, None])[:, :, 0]               # Mp b
            bna = np.linalg.norm(aa, axis=-1)
            aa = aa / np.maximum(bna, tiny)[:, None]
            z = self._z(aa, wa, qa)
            w_new = (z[:, None, :].conj() @ M)[:, 0, :].conj()  # Mp^H z
            bw = np.linalg.norm(w_new, axis=-1)
            w_new = w_new / np.maximum(bw, tiny)[:, None]
            qa = self._update_q(aa, w_new, z, qa, step)
            b_new = self._b(aa, w_new, qa)
            dw = np.linalg.norm(w_new - wa, axis=-1)
            db = np.linalg.norm(b_new - ba_, axis=-1)
            beta_new = np.minimum(bna, bw)
            conv = ((np.abs(beta_new - beta[act]) <= 1e-13 * np.maximum(beta_new, tiny))
                    & (np.maximum(dw, db) < 1e-11))
            a[act], w[act], b[act], q[act], beta[act] = aa, w_new, b_new, qa, beta_new
            act = act[~conv]
            if act.size == 0:
                break
        self.iterations = it + 1
        return (a.reshape(N, S, K), w.reshape(N, S, K), q.reshape(N, S, -1),
                beta.reshape(N, S))

    def _z(self, a, w, q):
        na = np.sqrt(self.seg(np.abs(a) ** 2))
        nw = np.sqrt(self.seg(np.abs(w) ** 2))
        c = self.seg(np.conj(w) * a)               # w_i^H a_i
        ratio = self.expand(nw / np.maximum(na, 1e-300))
        phase = self.expand(c / np.maximum(np.abs(c), 1e-300))
        qe = self.expand(q)
        return np.where(self.full, ratio * a,
                        np.where(self.cscal, phase * w, qe * w))

    def _b(self, a, w, q):
        # the mirror image of the z step: the roles of a and w swap
        return self._z(w, a, q)

    def _update_q(self, a, w, z, q, step):
        if self.real_blocks.size == 0:
            return q
        # projected ascent on the real eigenvalue: d beta / d q_i has the
        # sign of Re(w_i^H a_i) (Young and Doyle)
        g = np.real(self.seg(np.conj(w) * a))
        qn = q.copy()
        rb = self.real_blocks
        qn[..., rb] = np.clip(q[..., rb] + step * g[..., rb], -1.0, 1.0)
        return qn

    def structured_q(self, a, w, q):
        """Q (..., K, K) of norm 1 from final vectors."""
        st = self.st
        shape = a.shape[:-1]
        Q = np.zeros(shape + (st.K, st.K), dtype=complex)
        for i, blk in enumerate(st.blocks):
            sl = slice(blk.start, blk.start + blk.size)
            ai, wi = a[..., sl], w[..., sl]
            if blk.kind == "full":
                na = np.linalg.norm(ai, axis=-1)
                nw = np.linalg.norm(wi, axis=-1)
                ok = (na > 1e-300) & (nw > 1e-300)
                den = np.where(ok, na * nw, 1.0)
                Qi = wi[..., :, None] * np.conj(ai)[..., None, :] / den[..., None, None]
                # a zero vector gives no direction: any unit rank one will do
                e = np.zeros((blk.size, blk.size), complex)
                e[0, 0] = 1.0
                Qi = np.where(ok[..., None, None], Qi, e)
            elif blk.kind == "complex":
                c = np.sum(np.conj(ai) * wi, axis=-1)
                ph = np.where(np.abs(c) > 1e-300, c / np.maximum(np.abs(c), 1e-300), 1.0)
                Qi = ph[..., None, None] * np.eye(blk.size)
            else:
                Qi = q[..., i][..., None, None] * np.eye(blk.size)
            Q[..., sl, sl] = Qi
        return Q


def _unit_norm(Dp, st):
    """sigma_max of a padded structured perturbation, block by block."""
    out = np.zeros(Dp.shape[:-2])
    for b in st.blocks:
        sl_r = slice(b.start, b.start + b.r)
        sl_c = slice(b.start, b.start + b.c)
        nb = np.linalg.norm(Dp[..., sl_r, sl_c], ord=2, axis=(-2, -1))
        out = np.maximum(out, nb)
    return out


def _complex_candidates(Mp, Q):
    """For each (N, S) structured Q of a purely complex structure: the
    spectral radius of ``Mp Q`` and the perturbation ``Q e^{-j phi} / rho``
    that gives ``Mp delta`` the eigenvalue 1."""
    MQ = Mp[:, None] @ Q
    ev = np.linalg.eigvals(MQ)
    k = np.argmax(np.abs(ev), axis=-1)
    lam = np.take_along_axis(ev, k[..., None], axis=-1)[..., 0]
    rho = np.abs(lam)
    safe = np.where(rho > 0, rho, 1.0)
    Dp = Q * (np.conj(lam) / safe ** 2)[..., None, None]
    return rho, Dp


class _MixedLower:
    """Lower bound for a structure with real blocks, one matrix at a time.

    With the real scalars fixed at ``x`` (``Delta_r = diag(x_i I)``), the
    loop closes through the complex blocks only, seen through the LFT
    ``F(x) = Mcc + Mcr Delta_r (I - Mrr Delta_r)^-1 Mrc``; a complex
    perturbation ``Delta_c`` with ``det(I - F Delta_c) = 0`` then makes
    ``I - M diag(Delta_r, Delta_c)`` singular, so
    ``lower(x) = min(1 / max|x_i|, rho_c(F(x)))``, where ``rho_c`` is a
    complex lower bound of ``F`` (exact for a single complex block). This
    class forms ``F(x)``, its complex part and the perturbation of one
    matrix; ``lower(x)`` itself is evaluated for all matrices at once by
    :class:`_MixedStack`, which the searches of :func:`_mixed_lower_batch`
    use.
    """

    def __init__(self, Mp, st):
        kinds = st.kinds[st.block_of]
        self.st = st
        self.R = np.flatnonzero(kinds == "real")
        self.Cx = np.flatnonzero(kinds != "real")
        self.rblocks = np.flatnonzero(st.kinds == "real")
        self.r_of = np.searchsorted(st.starts[self.rblocks], st.starts[
            st.block_of[self.R]])          # real block of each real index
        self.Mp = Mp
        R, Cx = self.R, self.Cx
        self.Mrr = Mp[np.ix_(R, R)]
        self.Mrc, self.Mcr = Mp[np.ix_(R, Cx)], Mp[np.ix_(Cx, R)]
        self.Mcc = Mp[np.ix_(Cx, Cx)]
        cblocks = [b for b in st.blocks if b.kind != "real"]
        self.single = cblocks[0].kind if len(cblocks) == 1 else None
        self.Qc = None

    def F(self, x):
        dr = x[self.r_of]
        A = np.eye(self.R.size) - self.Mrr * dr[None, :]
        return self.Mcc + (self.Mcr * dr[None, :]) @ np.linalg.solve(A, self.Mrc)

    def complex_part(self, F):
        """``(rho_c, Delta_c)``: a complex perturbation of size 1/rho_c
        with ``det(I - F Delta_c) = 0``."""
        if self.single == "full":
            U, s, Vh = np.linalg.svd(F)
            if s[0] <= 0:
                return 0.0, None
            return s[0], np.outer(Vh[0].conj(), U[:, 0].conj()) / s[0]
        if self.single == "complex":
            ev = np.linalg.eigvals(F)
            lam = ev[np.argmax(np.abs(ev))]
        else:
            ev = np.linalg.eigvals(F @ self.Qc)
            lam = ev[np.argmax(np.abs(ev))]
        rho = abs(lam)
        if rho <= 0:
            return 0.0, None
        Q = np.eye(F.shape[0]) if self.single == "complex" else self.Qc
        return rho, Q * (np.conj(lam) / rho ** 2)

    def perturbation(self, x):
        """Padded perturbation for ``x``, or None."""
        try:
            rho, Dc = self.complex_part(self.F(x))
        except np.linalg.LinAlgError:
            return None
        if Dc is None:
            return None
        Dp = np.zeros_like(self.Mp)
        Dp[self.R, self.R] = x[self.r_of]
        Dp[np.ix_(self.Cx, self.Cx)] = Dc
        return Dp


def _real_candidates(ml, directions):
    """Real perturbations ``diag(x) / lam`` (``max|x| = 1``) with
    ``det(lam I - M diag(x)) = 0`` and ``lam`` real, for a purely real
    structure.

    Besides the given directions, every corner ``x`` of the box with one
    1-by-1 block left free is searched exactly: ``x_k = r`` enters
    ``det(lam I - M diag(x))`` affinely, ``P(lam) + r (P1(lam) - P(lam))``
    with the characteristic polynomials ``P`` (``r = 0``) and ``P1``
    (``r = 1``), so a real ``lam`` with a real ``r`` is a real root of
    ``Im(P(lam) conj(P(lam) - P1(lam)))``. (For a rank-one ``M`` the optimal
    real perturbation has this form, a vertex of a linear program.)
    Returns a list of ``(x, lam)``.
    """
    M = ml.Mrr
    out = []

    def real_eigs(x):
        ev = np.linalg.eigvals(M * x[ml.r_of][None, :])
        ok = np.abs(ev.imag) <= 1e-12 * np.maximum(np.abs(ev), _TINY)
        return [e.real for e in ev[ok] if e.real != 0]

    for x in directions:
        out.extend((x, lam) for lam in real_eigs(x))
    nrb = ml.rblocks.size
    if nrb > 6:
        return out
    sizes = np.bincount(ml.r_of, minlength=nrb)
    scale = max(np.linalg.norm(M, 2), _TINY)
    for signs in np.array(np.meshgrid(*[[-1.0, 1.0]] * nrb)).reshape(nrb, -1).T:
        if signs[0] < 0:
            continue                        # -x gives -lam: same |lam|
        out.extend((signs, lam) for lam in real_eigs(signs))
        for k in np.flatnonzero(sizes == 1):
            x0 = signs.copy()
            x0[k] = 0.0
            x1 = x0.copy()
            x1[k] = 1.0
            p = np.poly(M * x0[ml.r_of][None, :])
            p1 = np.poly(M * x1[ml.r_of][None, :])
            qq = p - p1
            f = np.imag(np.convolve(p, np.conj(qq)))
            if np.max(np.abs(f)) <= 1e-13 * max(np.max(np.abs(np.convolve(
                    np.abs(p), np.abs(qq)))), _TINY):
                continue                    # real data: the corners suffice
            f = np.trim_zeros(f, "f")
            if f.size < 2:
                continue
            for lam in np.roots(f):
                if abs(lam.imag) > 1e-9 * max(abs(lam), scale * 1e-12):
                    continue
                lam = lam.real
                den = np.polyval(qq, lam)
                if lam == 0 or den == 0:
                    continue
                r = np.polyval(p, lam) / den
                if abs(r.real) <= 1.0 + 1e-12 and abs(r.imag) <= 1e-8 * max(abs(r), 1.0):
                    x = x0.copy()
                    x[k] = np.clip(r.real, -1.0, 1.0)
                    out.append((x, lam))
    return out


def _real_lower(Mp, Qs, st, upper):
    """Lower bound, padded perturbation and real scalars ``x`` for a purely
    real structure: the loop needs a real eigenvalue of ``M diag(x)``.

    ``Qs`` are power-iteration results; their real scalars are the
    directions given to :func:`_real_candidates`, which adds the corners of
    the real box. The largest candidate that is singular to rounding level
    and not above the certified upper bound (see :func:`_lower_bounds`)
    is returned.
    """
    ml = _MixedLower(Mp, st)
    qs = [np.real(np.diag(Q)[st.starts[ml.rblocks]]) for Q in Qs]
    cands = [q / np.max(np.abs(q)) for q in qs if np.max(np.abs(q)) > 0]
    found = sorted(_real_candidates(ml, cands), key=lambda c: -abs(c[1]))
    for x, lam in found:
        Dp = np.zeros_like(Mp)
        Dp[ml.R, ml.R] = (x / lam)[ml.r_of]
        if (abs(lam) <= upper * (1 + _CONSISTENCY_TOL)
                and _singular_enough(Mp, Dp)):
            return abs(lam), Dp, x / lam
    return 0.0, None, None


class _MixedStack:
    """``lower(x)`` of :class:`_MixedLower` for many matrices at once.

    Row ``p`` of a call evaluates ``x[p]`` on matrix ``idx[p]`` of the
    stack, so that the searches of all frequencies (the scans of t along a
    direction and the Nelder-Mead polish) run in lockstep, one batched
    linear-algebra call per step instead of one small call per point.
    ``Qc`` (N, nc, nc) is each matrix's complex part of the power iteration's
    Q (needed only for more than one complex block).
    """

    def __init__(self, Mp, st, Qc=None):
        kinds = st.kinds[st.block_of]
        self.R = np.flatnonzero(kinds == "real")
        self.Cx = np.flatnonzero(kinds != "real")
        rblocks = np.flatnonzero(st.kinds == "real")
        self.r_of = np.searchsorted(st.starts[rblocks], st.starts[st.block_of[self.R]])
        R, Cx = self.R, self.Cx
        self.Mrr = Mp[:, R[:, None], R[None, :]]
        self.Mrc = Mp[:, R[:, None], Cx[None, :]]
        self.Mcr = Mp[:, Cx[:, None], R[None, :]]
        self.Mcc = Mp[:, Cx[:, None], Cx[None, :]]
        cblocks = [b for b in st.blocks if b.kind != "real"]
        self.single = cblocks[0].kind if len(cblocks) == 1 else None
        self.Qc = Qc

    def rhos(self, idx, xs):
        """``rho_c(F(x))`` for rows ``xs`` on matrices ``idx``, and where it
        is defined (``I - Mrr Delta_r`` nonsingular)."""
        dr = xs[:, self.r_of]
        A = np.eye(self.R.size)[None] - self.Mrr[idx] * dr[:, None, :]
        ok = np.abs(np.linalg.det(A)) > 1e-300
        A[~ok] = np.eye(self.R.size)
        F = self.Mcc[idx] + (self.Mcr[idx] * dr[:, None, :]) @ np.linalg.solve(
            A, self.Mrc[idx])
        if self.single == "full":
            # norm(F, 2) without its wrapper: the same LAPACK call
            rho = np.linalg.svd(F, compute_uv=False)[:, 0]
        elif self.single == "complex":
            rho = np.abs(np.linalg.eigvals(F)).max(axis=1)
        else:
            rho = np.abs(np.linalg.eigvals(F @ self.Qc[idx])).max(axis=1)
        return rho, ok

    def values(self, idx, xs):
        """``lower(x)`` (0 where ``I - Mrr Delta_r`` is singular)."""
        rho, ok = self.rhos(idx, xs)
        xmax = np.max(np.abs(xs), axis=1)
        out = np.where(xmax * rho <= 1.0, rho, 1.0 / np.maximum(xmax, _TINY))
        return np.where(ok, out, 0.0)


def _scan_batch(ms, idx, dirs, ts):
    """Best scaling ``x = d / t`` of each direction (rows of ``dirs``, max
    |d| = 1, on matrices ``idx``) over the grid ``ts`` (rows: one grid per
    direction), then, where ``h(t) = rho_c(F(d / t)) - t`` changes sign
    around the best grid point, the crossing (where ``lower`` peaks) by the
    Illinois variant of regula falsi, all directions in lockstep. Returns
    ``(values, xs)``."""
    P, T = ts.shape
    rows = np.repeat(np.arange(P), T)
    vals = ms.values(idx[rows], dirs[rows] / ts.reshape(-1)[:, None]).reshape(P, T)
    k = np.argmax(vals, axis=1)
    ar = np.arange(P)
    best_v = vals[ar, k]
    best_x = dirs / ts[ar, k][:, None]
    lo = ts[ar, np.maximum(k - 1, 0)]
    hi = ts[ar, np.minimum(k + 1, T - 1)]
    r2, ok2 = ms.rhos(np.concatenate([idx, idx]),
                      np.concatenate([dirs / lo[:, None], dirs / hi[:, None]]))
    h_lo, h_hi = r2[:P] - lo, r2[P:] - hi
    act = np.flatnonzero(ok2[:P] & ok2[P:] & (h_lo > 0) & (h_hi < 0))
    side = np.zeros(P, int)
    bracketed = act.copy()
    for _ in range(_CROSSING_ITERATIONS):
        if act.size == 0:
            break
        t = (lo[act] * h_hi[act] - hi[act] * h_lo[act]) / (h_hi[act] - h_lo[act])
        r_t, okt = ms.rhos(idx[act], dirs[act] / t[:, None])
        h_t = r_t - t
        up = okt & (h_t > 0)
        down = okt & ~(h_t > 0)
        a_up, a_dn = act[up], act[down]
        lo[a_up], h_lo[a_up] = t[up], h_t[up]
        h_hi[a_up[side[a_up] == 1]] *= 0.5
        side[a_up] = 1
        hi[a_dn], h_hi[a_dn] = t[down], h_t[down]
        h_lo[a_dn[side[a_dn] == -1]] *= 0.5
        side[a_dn] = -1
        done = ~okt | (hi[act] - lo[act] <= 1e-14 * hi[act]) | (h_t == 0)
        act = act[~done]
    if bracketed.size:
        xb = dirs[bracketed] / lo[bracketed][:, None]
        v = ms.values(idx[bracketed], xb)
        better = v > best_v[bracketed]
        best_v[bracketed[better]] = v[better]
        best_x[bracketed[better]] = xb[better]
    return best_v, best_x


def _nelder_mead_batch(ms, idx, x0):
    """Nelder-Mead on ``-lower(x)`` from each row of ``x0`` (on matrices
    ``idx``), all problems in lockstep: the method, initial simplex, budget
    and stopping tests of ``scipy.optimize.minimize(method="Nelder-Mead")``
    as :meth:`_MixedLower.improve` called it, step for step (an
    evaluation beyond the budget ends the problem's iteration unfinished,
    as scipy's does). Returns the best x of each row (``x0`` if nothing
    was better)."""
    P, n = x0.shape
    scale = np.maximum(np.max(np.abs(x0), axis=1), 1e-300)
    sim = np.repeat(x0[:, None, :], n + 1, axis=1)
    sim[:, 1:, :] += _NM_SIMPLEX * scale[:, None, None] * np.eye(n)[None]
    fsim = -ms.values(np.repeat(idx, n + 1), sim.reshape(-1, n)).reshape(P, n + 1)
    f0 = fsim[:, 0].copy()                     # -lower(x0)
    xatol = _NM_XATOL * scale
    fatol = _NM_FATOL * np.maximum(-f0, 1e-300)
    maxfev = _NM_FEV_PER_DIM * n + _NM_FEV_PER_DIM
    fc = np.full(P, n + 1)
    ar = np.arange(P)

    def sort(rows):
        o = np.argsort(fsim[rows], axis=1)
        sim[rows] = np.take_along_axis(sim[rows], o[:, :, None], axis=1)
        fsim[rows] = np.take_along_axis(fsim[rows], o, axis=1)

    sort(ar)
    running = np.ones(P, bool)
    while True:
        act = np.flatnonzero(running & (fc < maxfev))
        if act.size == 0:
            break
        conv = ((np.max(np.abs(sim[act, 1:] - sim[act, :1]), axis=(1, 2)) <= xatol[act])
                & (np.max(np.abs(fsim[act, :1] - fsim[act, 1:]), axis=1) <= fatol[act]))
        running[act[conv]] = False
        act = act[~conv]
        if act.size == 0:
            break
        xbar = np.add.reduce(sim[act, :-1], 1) / n
        worst = sim[act, -1]
        xr = 2.0 * xbar - worst
        fxr = -ms.values(idx[act], xr)
        fc[act] += 1
        f_first, f_second, f_last = fsim[act, 0], fsim[act, -2], fsim[act, -1]
        expand = fxr < f_first
        accept = ~expand & (fxr < f_second)
        outside = ~expand & ~accept & (fxr < f_last)
        inside = ~expand & ~accept & ~outside
        # accepted reflections
        sim[act[accept], -1], fsim[act[accept], -1] = xr[accept], fxr[accept]
        # second points: expansion, outside or inside contraction
        second = expand | outside | inside
        budget = fc[act] < maxfev
        do = second & budget                    # the others stop unfinished
        xs = np.where(expand[:, None], 3.0 * xbar - 2.0 * worst,
                      np.where(outside[:, None], 1.5 * xbar - 0.5 * worst,
                               0.5 * xbar + 0.5 * worst))
        fs = np.full(act.size, np.inf)
        if np.any(do):
            fs[do] = -ms.values(idx[act[do]], xs[do])
            fc[act[do]] += 1
        e_new = do & expand & (fs < fxr)
        e_ref = do & expand & ~(fs < fxr)
        o_ok = do & outside & (fs <= fxr)
        i_ok = do & inside & (fs < f_last)
        shrink = do & ((outside & ~o_ok) | (inside & ~i_ok))
        for mask, pts, vals in ((e_new, xs, fs), (e_ref, xr, fxr), (o_ok, xs, fs),
                                (i_ok, xs, fs)):
            sim[act[mask], -1], fsim[act[mask], -1] = pts[mask], vals[mask]
        srows = act[shrink]
        stopped = np.zeros(srows.size, bool)
        for j in range(1, n + 1):
            go = ~stopped
            sim[srows[go], j] = sim[srows[go], 0] + _NM_SIGMA * (sim[srows[go], j]
                                                                 - sim[srows[go], 0])
            ev = go & (fc[srows] < maxfev)
            stopped |= go & ~ev                 # scipy stops here, f stale
            if np.any(ev):
                fsim[srows[ev], j] = -ms.values(idx[srows[ev]], sim[srows[ev], j])
                fc[srows[ev]] += 1
        sort(act)
    best = np.argmin(fsim, axis=1)
    fval = fsim[ar, best]
    x = sim[:, 0]
    return np.where((-fval >= -f0)[:, None], x, x0)


class _MixedSearch:
    """The searches of :func:`_mixed_lower_batch` (see there) over a stack:
    the set-up (per-matrix LFT pieces, the directions and their scans, the
    value at ``x = 0``) in the constructor, one pass over some matrices in
    :meth:`run`."""

    def __init__(self, Mp, Q, order, st, upper):
        N = Mp.shape[0]
        ml0 = _MixedLower(Mp[0], st)
        self.Mp, self.st, self.upper = Mp, st, upper
        self.nrb = ml0.rblocks.size
        rstarts = st.starts[ml0.rblocks]
        Qc = None
        if ml0.single is None:
            Qc = Q[np.arange(N), order[:, 0]][:, ml0.Cx[:, None], ml0.Cx[None, :]]
        self.ms = _MixedStack(Mp, st, Qc)
        self.norms = np.linalg.norm(Mp, ord=2, axis=(1, 2))
        self.todo = [n for n in range(N) if np.any(Mp[n])]       # M = 0: mu = 0
        # directions: the real scalars of the two best power-iteration
        # results, and the saturated pattern of the best one (often the
        # optimum)
        self.dirs, didx, dvec = {}, [], []
        self.mls = {}
        for n in self.todo:
            qs = [np.real(np.diagonal(Q[n, s])[rstarts]) for s in order[n][:2]]
            d = [q / np.max(np.abs(q)) for q in qs if np.max(np.abs(q)) > 0]
            self.dirs[n] = d
            ds = d + ([np.where(d[0] >= 0, 1.0, -1.0)] if d else [])
            didx += [n] * len(ds)
            dvec += ds
            self.mls[n] = _MixedLower(Mp[n], st)
            if Qc is not None:
                self.mls[n].Qc = Qc[n]
        self.scan = {n: [] for n in self.todo}
        if didx:
            didx = np.array(didx)
            ts = np.geomspace(*_SCAN_RANGE, _SCAN_POINTS)[None, :] * self.norms[didx][:, None]
            v, x = _scan_batch(self.ms, didx, np.array(dvec), ts)
            for p, n in enumerate(didx):
                self.scan[n].append((v[p], x[p]))
        self.zero = np.zeros(self.nrb)
        self.v0 = dict(zip(self.todo, self.ms.values(
            np.array(self.todo, int), np.zeros((len(self.todo), self.nrb)))))
        self.fine = {}

    def accepted(self, n, res):
        """Does the result pass the checks of :func:`_lower_bounds`?"""
        low, Dp, _ = res
        return (Dp is not None and low > 0 and _singular_enough(self.Mp[n], Dp)
                and low <= self.upper[n] * (1 + _CONSISTENCY_TOL))

    def run(self, rows, xprev_of):
        """Results for matrices ``rows``; ``xprev_of[n]`` is the x_prev of
        matrix n, or, with ``xprev_of`` None, the matrices run in order with
        the stand-in of :func:`_mixed_lower_batch`. Returns, per matrix, a
        list: the result, the x_prev used, whether it was one of the starts
        used, and the value a start needed to be used."""
        info, starts_of, pending = {}, {}, []
        x_prev = None
        for n in rows:
            if xprev_of is not None:
                x_prev = xprev_of[n]
            prev = None
            starts = [(self.v0[n], self.zero)]
            if x_prev is not None:
                prev = (self.ms.values(np.array([n]), x_prev[None])[0], x_prev)
                starts.append(prev)
            starts += self.scan[n]
            starts.sort(key=lambda item: -item[0])
            starts_of[n] = (starts, prev)
            info[n] = [None, x_prev, prev is not None and starts[0] is prev, starts[0][0]]
            if starts[0][0] >= self.upper[n] * (1 - _MIXED_MEETS):
                # the scaled power-iteration result meets the upper bound already
                x = starts[0][1]
                Dp = self.mls[n].perturbation(x)
                if Dp is not None:
                    info[n][0] = (1.0 / _unit_norm(Dp, self.st), Dp, x)
                    if self.accepted(n, info[n][0]):
                        x_prev = x
                    continue
            pending.append(n)
            x_prev = starts[0][1]              # the polish starts here
        best = {n: (0.0, None, None) for n in pending}
        self._polish(best, pending, [starts_of[n][0][0][1] for n in pending])
        below = [n for n in pending if best[n][0] < self.upper[n] * (1 - _MIXED_MEETS)]
        if below and self.nrb <= 4:
            self._fine_scans(below)
            prow, x0s = [], []
            for n in below:
                starts, prev = starts_of[n]
                more = sorted(starts[1:] + self.fine[n], key=lambda item: -item[0])[:3]
                prow += [n] * len(more)
                x0s += [item[1] for item in more]
                info[n][2] |= any(item is prev for item in more)
                info[n][3] = min(info[n][3], more[-1][0])
            self._polish(best, prow, x0s)
        for n in pending:
            if best[n][0] < self.upper[n] * (1 - _MIXED_MEETS):
                # the real blocks alone may close the loop (Delta_c = 0) where
                # I - Mrr Delta_r is singular, which F(x) does not see
                ml = self.mls[n]
                for x, lam in _real_candidates(ml, self.dirs[n]):
                    if abs(lam) > best[n][0]:
                        Dp = np.zeros_like(self.Mp[n])
                        Dp[ml.R, ml.R] = (x / lam)[ml.r_of]
                        best[n] = (abs(lam), Dp, x / lam)
            info[n][0] = best[n]
        return info

    def _polish(self, best, rows, x0s):
        """Nelder-Mead from ``x0s`` on matrices ``rows``; keep the best
        verified-size perturbation of each matrix in ``best``."""
        if not rows:
            return
        xs = _nelder_mead_batch(self.ms, np.array(rows), np.array(x0s))
        for n, x in zip(rows, xs):
            Dp = self.mls[n].perturbation(x)
            if Dp is not None:
                low = 1.0 / _unit_norm(Dp, self.st)
                if low > best[n][0]:
                    best[n] = (low, Dp, x)

    def _fine_scans(self, rows):
        """Scans of every corner of the box of real scalars (the sign
        patterns) on the fine grid, once per matrix."""
        new = [n for n in rows if n not in self.fine]
        if not new:
            return
        nrb = self.nrb
        signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * nrb)).reshape(nrb, -1).T
        sidx = np.repeat(new, signs.shape[0])
        fine = (np.geomspace(*_SCAN_RANGE, _FINE_SCAN_POINTS)[None, :]
                * self.norms[sidx][:, None])
        v, x = _scan_batch(self.ms, sidx, np.tile(signs, (len(new), 1)), fine)
        for k, n in enumerate(new):
            s = slice(k * signs.shape[0], (k + 1) * signs.shape[0])
            self.fine[n] = list(zip(v[s], x[s]))


def _mixed_lower_batch(Mp, Q, order, st, upper):
    """Lower bound, padded perturbation and real scalars ``x`` of every
    matrix of a structure with real and complex blocks: a list of
    ``(low, Dp, x)`` (``Dp`` None where nothing was found).

    ``Q`` (N, S, K, K) are the power iteration's results and ``order`` ranks
    them by ``beta``. For each matrix, the starts are ``x = 0``, the
    previous matrix's accepted solution ``x_prev``, and each direction
    (the real scalars of the two best results, and the saturated sign
    pattern of the best one) scaled by a scan of ``t`` in ``x = d / t``. If
    the best start is within ``_MIXED_MEETS`` of ``upper`` it is the result;
    otherwise it is polished by Nelder-Mead on ``lower(x)``, and if that
    stays below ``upper`` (up to four real blocks) every corner of the box
    of real scalars is scanned as a direction too and the three best of the
    remaining starts are polished; last, the real blocks alone are tried
    (:func:`_real_candidates`). The scans and polishes of all matrices run
    in lockstep (:func:`_scan_batch`, :func:`_nelder_mead_batch`).

    This is the frequency-by-frequency search of the previous version
    (``_mixed_candidate``, with scipy's Nelder-Mead), with the same results
    up to the rounding of batched linear algebra, including ``x_prev``,
    which for a matrix that needs polishing is known only after the
    batched polish. The first pass takes the best start before the polish
    in its place; then every matrix whose ``x_prev`` changed, and on which
    it can change the result (it was one of the starts used, or would now
    rank among them), runs again, all such matrices at once, until no
    ``x_prev`` changes. The earliest such matrix is exact after each pass,
    so this ends; in practice after a few passes on a few matrices.
    """
    search = _MixedSearch(Mp, Q, order, st, upper)
    todo = search.todo
    out = [(0.0, None, None)] * Mp.shape[0]
    if not todo:
        return out
    info = search.run(todo, None)
    ok = {n: search.accepted(n, info[n][0]) for n in todo}
    for _ in range(len(todo)):
        # the x_prev each matrix should have had, from the results so far
        true, x_prev = {}, None
        for n in todo:
            true[n] = x_prev
            if ok[n]:
                x_prev = info[n][0][2]
        changed = [n for n in todo if not (
            (true[n] is None and info[n][1] is None)
            or (true[n] is not None and info[n][1] is not None
                and np.array_equal(true[n], info[n][1])))]
        cand = [n for n in changed if true[n] is not None]
        val = dict(zip(cand, search.ms.values(np.array(cand, int),
                                              np.array([true[n] for n in cand])))
                   if cand else [])
        redo = [n for n in changed if info[n][2] or val.get(n, -np.inf) >= info[n][3]]
        # a matrix that needs no rerun has the result it would have with
        # the true x_prev: record that one as used
        for n in changed:
            info[n][1] = true[n]
        if not redo:
            break
        info.update(search.run(redo, true))
        ok.update({n: search.accepted(n, info[n][0]) for n in redo})
    for n in todo:
        out[n] = info[n][0]
    return out


def _lower_bounds(Mp, st, seeds, upper):
    """Best verified lower bound and padded perturbation for each matrix.

    ``seeds`` is a list of (b, w) start vector arrays of shape (N, K), the
    first from the upper bound's certificate; ``upper`` (N,) tells the
    searches when to stop looking. For complex structures the first seed
    runs alone first (it usually is at the fixed point already), and only
    the matrices where it leaves a gap above ``_LOWER_GAP`` get the other
    starts.
    """
    N, K = Mp.shape[0], st.K
    rng = np.random.default_rng(_SEED)
    randoms = [(rng.standard_normal((N, K)) + 1j * rng.standard_normal((N, K)),
                rng.standard_normal((N, K)) + 1j * rng.standard_normal((N, K)))
               for _ in range(_RANDOM_STARTS)]
    lower = np.zeros(N)
    Dbest = np.zeros((N, K, K), complex)
    pit = _PowerIteration(st)
    if not st.has_real:
        b, w = seeds[0]
        lower, Dbest = _complex_lower(Mp, st, pit, b[:, None], w[:, None],
                                      _SEED_POWER_ITERATIONS)
        todo = np.flatnonzero(lower < upper * (1 - _LOWER_GAP))
        if todo.size == 0:
            return lower, Dbest
        starts = [(x[todo], y[todo]) for x, y in list(seeds) + randoms]
        b = np.stack([x for x, _ in starts], axis=1)
        w = np.stack([y for _, y in starts], axis=1)
        low, D = _complex_lower(Mp[todo], st, pit, b, w, _POWER_ITERATIONS)
        better = low > lower[todo]
        lower[todo[better]], Dbest[todo[better]] = low[better], D[better]
        return lower, Dbest
    starts = list(seeds) + randoms
    b = np.stack([x for x, _ in starts], axis=1)
    w = np.stack([y for _, y in starts], axis=1)
    S = b.shape[1]
    q = np.zeros((N, S, len(st.blocks)))
    # real scalars start from the sign of Re(w_i^H b_i)
    g = np.real(pit.seg(np.conj(w) * b))
    q[..., pit.real_blocks] = np.where(g[..., pit.real_blocks] >= 0, 1.0, -1.0)
    a, w, q, beta = pit.run(Mp, b, w, q)
    Q = pit.structured_q(a, w, q)
    order = np.argsort(-beta, axis=1)
    if np.any(st.kinds != "real"):
        # real and complex blocks: the searches of all matrices in lockstep
        found = _mixed_lower_batch(Mp, Q, order, st, upper)
    else:
        found = [_real_lower(Mp[n], [Q[n, s] for s in order[n][:2]], st, upper[n])
                 if np.any(Mp[n]) else (0.0, None, None)      # M = 0: mu = 0
                 for n in range(N)]
    for n, (low, Dp, _) in enumerate(found):
        if Dp is None or not low > 0 or not _singular_enough(Mp[n], Dp):
            continue
        if low > upper[n] * (1 + _CONSISTENCY_TOL):
            # singular only to rounding level, yet above a certified upper
            # bound: mu jumps here (real data up to rounding); no lower bound
            continue
        lower[n], Dbest[n] = low, Dp
    return lower, Dbest


def _complex_lower(Mp, st, pit, b, w, iterations):
    """Power iteration from (N, S, K) starts for a purely complex structure,
    then per matrix the candidate of the largest spectral radius that makes
    ``I - Mp delta`` singular to rounding level (checked for all matrices at
    once, candidate rank by candidate rank). Returns ``(lower, Dp)``."""
    N, S, K = b.shape
    a, w, q, _ = pit.run(Mp, b, w, np.zeros((N, S, len(st.blocks))), iterations)
    rho, Dp = _complex_candidates(Mp, pit.structured_q(a, w, q))
    order = np.argsort(-rho, axis=1)
    lower = np.zeros(N)
    Dbest = np.zeros((N, K, K), complex)
    pending = np.arange(N)
    for rank in range(S):
        s = order[pending, rank]
        positive = rho[pending, s] > 0
        pending, s = pending[positive], s[positive]
        if pending.size == 0:
            break
        cand = Dp[pending, s]
        ok = _singular_batch(Mp[pending], cand)
        lower[pending[ok]] = 1.0 / _unit_norm(cand[ok], st)
        Dbest[pending[ok]] = cand[ok]
        pending = pending[~ok]
    return lower, Dbest


def _singular_batch(Mp, Dp):
    """:func:`_singular_enough` for stacks (n, K, K)."""
    MD = Mp @ Dp
    smin = np.linalg.svd(np.eye(Mp.shape[-1]) - MD, compute_uv=False)[..., -1]
    return smin <= _SINGULAR_TOL * (1.0 + np.linalg.norm(MD, ord=2, axis=(-2, -1)))


def _singular_enough(Mp, Dp):
    """Is ``I - Mp Dp`` singular to rounding level?"""
    A = np.eye(Mp.shape[0]) - Mp @ Dp
    s = np.linalg.svd(A, compute_uv=False)
    return s[-1] <= _SINGULAR_TOL * (1.0 + np.linalg.norm(Mp @ Dp, 2))


# --------------------------------------------------------------------------
# Public function


def mussv(M, blk, omega=None, *, lower=True) -> MuResult:
    """Upper and lower bounds on the structured singular value mu.

    mu-Tools ``mu`` / MATLAB ``mussv`` for a constant matrix, a stack of
    matrices or an LTI system on a frequency grid (thesis 4.4.1, Appendix A).

    Parameters
    ----------
    M : array_like (n, m) or (N, n, m), control.StateSpace, control.TransferFunction or control.FrequencyResponseData
        The matrix, a stack of matrices, or a continuous-time system
        evaluated at ``s = j*omega`` (a FrequencyResponseData is used at its
        own frequencies; a discrete-time system is refused with the sentence
        of :func:`sigma` and the norms: pass its response as a stack). ``n = sum c`` and ``m = sum r`` over the blocks.
    blk : array_like (nblocks, 2) of int
        Block structure in mu-Tools form: ``[r, c]`` full complex r-by-c,
        ``[k, 0]`` repeated complex scalar, ``[-k, 0]`` repeated real scalar
        (see the module documentation). A single row may be given as
        ``[r, c]``.
    omega : array_like (N,), optional
        Frequencies in rad/s; required for StateSpace and TransferFunction
        input, optional labels for a stack, not allowed to differ from the
        frequencies of a FrequencyResponseData.
    lower : bool, optional
        Compute the lower bound and its perturbation (default). With
        ``lower=False`` only the upper bound and its scales are computed
        (step 3 below is skipped: it can cost most of the time with real
        blocks); ``lower`` is then NaN and ``delta`` is None.

    Returns
    -------
    MuResult
        Floats and arrays without a frequency axis for a single matrix
        (2-D ``M``), arrays with a leading axis of length ``N`` for a stack,
        a system or a FrequencyResponseData (see :class:`MuResult`):
        ``upper``, ``lower``, the D-scales ``dl`` and ``dr``
        (``upper = sigma_max(dl M dr^-1)`` for complex structures), the
        destabilising ``delta`` (``det(I - M delta) = 0``,
        ``sigma_max(delta) = 1 / lower``), ``omega``, and the G-scales ``g``
        of the real blocks.

    Raises
    ------
    ValueError, TypeError
        Bad ``blk``, sizes of ``M`` that do not match ``blk``, NaN or
        infinite entries, or a missing ``omega`` for an LTI system.
    RuntimeError
        If a computed bound fails its own check (an internal error; the
        message gives the numbers).

    Notes
    -----
    Facts that help to read the results: for one full block mu is
    ``sigma_max(M)``; for one repeated complex scalar block it is the
    spectral radius; for ``2S + F <= 3`` (S repeated scalar and F full complex
    blocks, Doyle 1982) mu equals its upper bound, so ``lower`` meets
    ``upper``. ``mu(alpha M) = |alpha| mu(M)`` for complex ``alpha`` with
    complex blocks, but only for real ``alpha`` with real blocks (a complex
    factor turns ``M`` against the real perturbations).

    How ``mussv`` works, step by step (each step is one function below):

    1. check the arguments (``_check_mussv_args``): ``blk``
       (``fourdof_edu._validate.check_blk`` -> ``_Structure``, which pads non-square full blocks
       to square ones) and ``M``, evaluating a system on the grid with the
       package's one frequency-response evaluator (``_as_stack``,
       ``fourdof_edu._validate.freqresp``, ``_check_finite``,
       ``check_blk(blk, shape)``);
    2. upper bound (``_upper_bounds``): balanced starts for every matrix
       (``_balanced_starts``, ``_osborne``); for purely complex structures
       with diagonal scales, the smoothed Newton minimisation on all
       matrices at once (``_upper_batch`` with ``_batch_derivatives``,
       ``_batch_predictor``, ``_batch_newton``); then, matrix by matrix
       along the grid, every matrix the batch did not finish (and every
       matrix of the other structures): warm starts from the previous
       matrix and their guarded extrapolation (``_extrapolated``), the
       smoothed trust-region Newton minimisation (``_upper_one`` with
       ``_best_start``, ``_newton_model``, ``_trust_region_trials``,
       ``_trust_region_step``, and ``_DiagonalScales`` or
       ``_GeneralScales``), every evaluation guarded (``_try_evaluate``,
       ``_unreliable``: a non-finite or badly conditioned start or step is
       discarded), a cold restart where a warm one fails
       (``_cold_starts``); the scales normalised at every matrix
       (``_normalised``) and returned Hermitian (``_final_scales``,
       ``_hermitian_scales``), with start vectors for the lower bound from
       the optimum's top singular subspace (``_subspace_vectors``);
    3. lower bound (``_lower_bounds``): the power iteration
       (``_PowerIteration``) on all matrices and starts at once; for
       complex structures (``_complex_lower``, ``_complex_candidates``,
       ``_singular_batch``) the upper bound's start alone first and the
       other starts only where the bounds stay apart; with real blocks
       the searches of ``_mixed_lower_batch`` on all matrices at once
       (``_MixedStack``, ``_scan_batch``, ``_nelder_mead_batch``,
       ``_MixedLower``, ``_real_candidates``), or, for purely real
       structures, ``_real_lower``;
    4. check every certificate and raise if one fails (``_verify``,
       ``_check_structure``).

    The peak over frequency between grid points is :func:`mu_peak`'s job.

    For purely complex structures with diagonal scales every matrix of a
    stack is first minimised at once (the same method, batched); the
    matrices this leaves unfinished, and all matrices of the other
    structures, are processed in order, each warm started from the previous
    one (never at the cost of failing: a matrix whose warm start fails is
    started again cold, as if it were alone). When the infimum of the upper
    bound is only approached as a D-scale goes to zero or infinity (e.g. a block
    triangular ``M``), the returned scales are extreme (the bound is still
    valid); clip them before fitting D-scales in a DK-iteration. With real
    blocks mu may be discontinuous in ``M`` and ``lower`` may be 0.

    Examples
    --------
    >>> import numpy as np
    >>> from fourdof_edu.mu import mussv
    >>> M = np.array([[1.0, 10.0], [0.1, 1.0]])
    >>> round(float(np.linalg.norm(M, 2)), 3)   # unstructured: a large gain
    10.1
    >>> res = mussv(M, [[1, 1], [1, 1]])          # diagonal uncertainty
    >>> round(res.upper, 9), round(res.lower, 9)
    (2.0, 2.0)
    >>> np.round(res.dl.real, 6)      # D M D^-1 = [[1, 1], [1, 1]]
    array([[0.1, 0. ],
           [0. , 1. ]])
    >>> bool(np.allclose(np.linalg.det(np.eye(2) - M @ res.delta), 0))
    True
    """
    st, stack, w, single = _check_mussv_args(M, blk, omega)
    if not isinstance(lower, (bool, np.bool_)):
        raise TypeError(f"Parameter lower should be True or False (compute the "
                        f"lower bound too, or not), but got {describe(lower)}.")
    up = _upper_bounds(stack, st)
    if not lower:
        if single:
            return MuResult(float(up.upper[0]), float("nan"), up.dl[0], up.dr[0],
                            None, w, up.g[0])
        return MuResult(up.upper, np.full(up.upper.shape, np.nan), up.dl, up.dr,
                        None, w, up.g)
    Mp = st.pad(stack)
    # lower bound: power iteration from the upper bound's vector, from the
    # dominant eigenvector of M, and from seeded random vectors
    ev, V = np.linalg.eig(Mp)
    k = np.argmax(np.abs(ev), axis=-1)
    evs = np.take_along_axis(V, k[:, None, None], axis=-1)[..., 0]
    lower, Dbest = _lower_bounds(Mp, st, [up.seeds, (evs, evs)], up.upper)
    delta = st.unpad_delta(Dbest)
    _verify(stack, delta, lower, up.upper, st)
    if single:
        return MuResult(float(up.upper[0]), float(lower[0]), up.dl[0],
                        up.dr[0], delta[0], w, up.g[0])
    return MuResult(up.upper, lower, up.dl, up.dr, delta, w, up.g)


def _check_mussv_args(M, blk, omega):
    """Check mussv's arguments before any computation; returns the
    structure, the (N, n, m) stack, the frequencies (or None) and whether
    ``M`` was a single matrix."""
    st = _Structure(blk)
    stack, w, single = _as_stack(M, omega)
    check_blk(blk, stack.shape[1:])
    return st, stack, w, single


@dataclass(frozen=True)
class _UpperResult:
    upper: np.ndarray
    dl: np.ndarray
    dr: np.ndarray
    g: np.ndarray
    seeds: tuple
    iterations: np.ndarray


def _upper_bounds(stack, st):
    """Upper bounds and scales for a (N, n, m) stack, frequency by frequency.

    Each matrix starts from the best of the balanced scales, the scales of
    the previous matrix and (with diagonal scales) their extrapolation from
    the previous two and three matrices (a warm start along a frequency
    grid). The bound is recomputed from the returned scales in the caller's
    coordinates.
    """
    N = stack.shape[0]
    Mp = st.pad(stack)
    sc = _scales_for(st)
    balanced, first = _balanced_starts(Mp, st)
    gcaps = _G_CAP * np.maximum(np.linalg.norm(Mp, ord=2, axis=(1, 2)), _TINY)
    states = []
    iterations = np.zeros(N, dtype=int)
    finished = np.zeros(N, bool)
    if st.diagonal and not st.pg and st.pd > 0:
        # the common case at once; _upper_one takes what it leaves
        e_batch, finished, iterations = _upper_batch(Mp, st, balanced)
    for n in range(N):
        if finished[n]:
            states.append(_normalised((e_batch[n], None), sc, st))
            continue
        starts = [sc.from_diagonal(balanced[n])]
        if st.diagonal and not st.pg and st.pd > 0 and np.all(np.isfinite(e_batch[n])):
            starts.append((e_batch[n], None))
        if n == 0 and first is not None:
            starts.append(sc.from_diagonal(first))
        if n >= 1:
            starts.append(states[-1])
        if st.diagonal and n >= 2:
            starts.extend(_extrapolated(states, st))
        try:
            state, its = _upper_one(Mp[n], st, starts, sc, gcaps[n])
            iterations[n] += its
            ok = _try_evaluate(sc, Mp[n], state) is not None
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            ok = False
        if not ok:
            # a batch must not fail where its matrices succeed alone: start
            # again cold, from exactly the starts of a single matrix
            state, iterations[n] = _upper_one(Mp[n], st, _cold_starts(Mp[n], st, sc),
                                              sc, gcaps[n])
        states.append(_normalised(state, sc, st))
    Dps, Dpis, Gts = _final_scales(states, sc, st)
    # start vectors for the lower bound: the top eigenvector x of (*)
    # mapped back through D (b = D^-1 x, w = D^H x)
    MtP = Dps @ Mp @ Dpis
    H = MtP.conj().transpose(0, 2, 1) @ MtP
    if st.pg:
        GM = Gts @ MtP
        H = H + 1j * (GM - GM.conj().transpose(0, 2, 1))
    _, X = np.linalg.eigh(0.5 * (H + H.conj().transpose(0, 2, 1)))
    x = X[:, :, -1]
    if not st.pg:
        x = _subspace_vectors(MtP, st, x)
    seeds_b = (Dpis @ x[:, :, None])[:, :, 0]
    seeds_w = (Dps.conj().transpose(0, 2, 1) @ x[:, :, None])[:, :, 0]
    # the certificate in the caller's coordinates
    dl = Dps[:, st.row_index[:, None], st.row_index[None, :]]
    dr = Dps[:, st.col_index[:, None], st.col_index[None, :]]
    drinv = Dpis[:, st.col_index[:, None], st.col_index[None, :]]
    g = Gts[:, st.col_index[:, None], st.row_index[None, :]]
    Mt = dl @ stack @ drinv
    if st.has_real:
        MtH = Mt.conj().transpose(0, 2, 1)
        GM = g @ Mt
        H = MtH @ Mt + 1j * (GM - GM.conj().transpose(0, 2, 1))
        H = 0.5 * (H + H.conj().transpose(0, 2, 1))
        upper = np.sqrt(np.maximum(np.linalg.eigvalsh(H)[:, -1], 0.0))
    else:
        upper = np.linalg.norm(Mt, ord=2, axis=(1, 2))
    return _UpperResult(upper, dl, dr, g, (seeds_b, seeds_w), iterations)


def _subspace_vectors(MtP, st, x):
    """Start vectors for the lower bound from the upper bound's optimum.

    At the optimal D-scales of a complex structure, with ``Mt V = sigma U``
    for the top singular vectors, a combination ``v = V c``, ``u = U c``
    with ``||u_i|| = ||v_i||`` on every full block gives the perturbation
    ``Delta_i = v_i u_i^H / (sigma ||u_i||^2)`` of norm ``1 / sigma`` that
    makes ``I - Mt Delta`` singular: the bounds meet. For a simple top
    singular value ``c = 1`` (the optimality condition of the scales); for
    a double one (common: the distillation column's robust performance
    problem has it at every frequency) and at most three full blocks, the
    two conditions ``c^H Q_i c = 0`` with ``Q_i = U_i^H U_i - V_i^H V_i``
    are solved in closed form: ``c`` makes the first vanish in the
    eigenvector basis of ``Q_1`` (its angle), the second by its phase. The
    power iteration then starts at (or next to) its fixed point. Other
    matrices keep ``x``, the top eigenvector of (*)."""
    full = [b for b in st.blocks if b.kind == "full"]
    if len(full) != len(st.blocks) or not 2 <= len(full) <= 3:
        return x
    U, s, Vh = np.linalg.svd(MtP)
    double = s[:, 1] ** 2 >= (1.0 - _DOUBLE_TOL) * s[:, 0] ** 2
    if not np.any(double):
        return x
    rows = np.flatnonzero(double)
    U2 = U[rows, :, :2]
    V2 = Vh[rows, :2, :].conj().transpose(0, 2, 1)

    def form(b):
        sl = slice(b.start, b.start + b.size)
        Ub, Vb = U2[:, sl], V2[:, sl]
        return Ub.conj().transpose(0, 2, 1) @ Ub - Vb.conj().transpose(0, 2, 1) @ Vb

    alpha, W = np.linalg.eigh(form(full[0]))
    spread = alpha[:, 1] - alpha[:, 0]
    # zero in the range of the first form (as the optimum guarantees)
    ok = (alpha[:, 0] <= 0) & (alpha[:, 1] >= 0) & (spread > 0)
    c2 = np.clip(alpha[:, 1] / np.where(ok, spread, 1.0), 0.0, 1.0)
    s2 = 1.0 - c2
    H2 = (W.conj().transpose(0, 2, 1) @ form(full[1]) @ W if len(full) == 3
          else np.zeros_like(W))
    h11, h22, h12 = H2[:, 0, 0].real, H2[:, 1, 1].real, H2[:, 0, 1]
    amp = 2.0 * np.abs(h12) * np.sqrt(c2 * s2)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.where(amp > 0, -(h11 * c2 + h22 * s2) / amp, 1.0)
    phi = np.arccos(np.clip(cosine, -1.0, 1.0)) - np.angle(h12)
    cw = np.stack([np.sqrt(c2), np.exp(1j * phi) * np.sqrt(s2)], axis=1)
    v = (V2 @ (W @ cw[:, :, None]))[:, :, 0]
    x = x.copy()
    x[rows[ok]] = v[ok]
    return x


def _normalised(state, sc, st):
    """The same scales with the reference block's D at 1.

    ``D M D^-1`` and the G-scales seen through D (``Gt``) do not change when
    D is multiplied by a constant, so the bound does not either; but the
    optimiser moves the overall factor freely (its reference block changes),
    and along a grid that drift would be extrapolated with the scales until
    ``exp`` overflows. Normalising every frequency's scales removes it.
    """
    if st.diagonal:
        e, g = state
        return e / e[st.starts[st.norm_block]], g
    E, Einv, Gt = state
    c = st.block_scales(E)[st.norm_block]
    return E / c, Einv * c, Gt


def _extrapolated(states, st):
    """Warm starts from the (normalised) scales of the last two and three
    matrices of a grid: linear and quadratic extrapolation of log D and G,
    each guarded (finite, and no farther than ``_EXTRAP_MAX`` in log D and
    in G relative to its size from the last matrix's scales)."""
    n = len(states)
    out = []
    e0, g0 = states[-1]
    for c in ([2.0, -1.0], [3.0, -3.0, 1.0])[:min(n, 3) - 1]:
        last = states[:-len(c) - 1:-1]
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            logs = sum(ci * np.log(h[0]) for ci, h in zip(c, last))
            step = np.clip(logs - np.log(e0), -_EXTRAP_MAX, _EXTRAP_MAX)
            e = e0 * np.exp(step)
            gs = None
            if st.pg:
                gs = sum(ci * h[1] for ci, h in zip(c, last))
                room = _EXTRAP_MAX * max(np.abs(g0).max(), _TINY)
                gs = g0 + np.clip(gs - g0, -room, room)
        if np.all(np.isfinite(e)) and np.all(e > 0) and (
                gs is None or np.all(np.isfinite(gs))):
            out.append((e, gs))
    return out


def _cold_starts(Mp1, st, sc):
    """The starts of a single matrix (no warm start): balanced scales and
    Osborne's iteration."""
    balanced, first = _balanced_starts(Mp1[None], st)
    starts = [sc.from_diagonal(balanced[0])]
    if first is not None:                        # (a (K,) vector: one matrix)
        starts.append(sc.from_diagonal(first))
    return starts


def _final_scales(states, sc, st):
    """(N, K, K) Hermitian, normalised D-scales, their inverses and the
    G-scales (zero without real blocks) from the optimiser's states."""
    N, K = len(states), st.K
    Gts = np.zeros((N, K, K), complex)
    if st.diagonal:
        # positive diagonal scales are Hermitian already: just normalise
        e = np.array([s[0] for s in states])
        e = e / e[:, st.starts[st.norm_block], None]
        idx = np.arange(K)
        Dps = np.zeros((N, K, K), complex)
        Dpis = np.zeros((N, K, K), complex)
        Dps[:, idx, idx] = e
        Dpis[:, idx, idx] = 1.0 / e
        if st.pg:
            Gts[:, idx, idx] = np.array([s[1] for s in states])
        return Dps, Dpis, Gts
    Dps = np.zeros((N, K, K), complex)
    Dpis = np.zeros((N, K, K), complex)
    for n, (E, _, Gt) in enumerate(states):
        Dps[n], Dpis[n], Gt = _hermitian_scales(E, Gt, st)
        if Gt is not None:
            Gts[n] = Gt
    return Dps, Dpis, Gts


def _verify(stack, delta, lower, upper, st):
    """The checks promised in the documentation, on all matrices at once;
    raise (naming the first failing index) if one fails."""
    n = stack.shape[1]
    zero = lower == 0
    stray = np.flatnonzero(zero & np.any(delta != 0, axis=(1, 2)))
    if stray.size:
        raise RuntimeError(
            f"internal error in mussv: lower bound 0 with a nonzero "
            f"perturbation at index {stray[0]}")
    idx = np.flatnonzero(~zero)
    if idx.size == 0:
        return
    D, lo, M = delta[idx], lower[idx], stack[idx]
    size = np.linalg.norm(D, ord=2, axis=(1, 2))
    bad = np.flatnonzero(np.abs(size * lo - 1) > 1e-8)
    if bad.size:
        j = bad[0]
        raise RuntimeError(
            f"internal error in mussv: sigma_max(delta) = {size[j]!r} but "
            f"1/lower = {1 / lo[j]!r} at index {idx[j]}")
    MD = M @ D
    smin = np.linalg.svd(np.eye(n) - MD, compute_uv=False)[:, -1]
    scale = 1.0 + np.linalg.norm(MD, ord=2, axis=(1, 2))
    bad = np.flatnonzero(smin > _SINGULAR_TOL * scale)
    if bad.size:
        j = bad[0]
        raise RuntimeError(
            f"internal error in mussv: I - M delta is not singular at "
            f"index {idx[j]}: smallest singular value {smin[j]!r} "
            f"(relative {smin[j] / scale[j]!r})")
    bad = np.flatnonzero(lo > upper[idx] * (1 + _CONSISTENCY_TOL))
    if bad.size:
        j = bad[0]
        raise RuntimeError(
            f"internal error in mussv: lower bound {lo[j]!r} exceeds "
            f"upper bound {upper[idx[j]]!r} at index {idx[j]}")
    _check_structure(D, st, idx)


def _check_structure(delta, st, index):
    """Block diagonal, and repeated (real) scalars where the structure says
    so, for a stack ``delta`` (n, m, p) of the matrices ``index``."""
    off = delta.copy()
    r0 = c0 = 0
    for b in st.blocks:
        blk = delta[:, r0:r0 + b.r, c0:c0 + b.c]
        if b.kind != "full":
            d = blk[:, 0, 0]
            ref = np.maximum(np.abs(d), _TINY)
            bad = np.linalg.norm(blk - d[:, None, None] * np.eye(b.r), axis=(1, 2)) > 1e-10 * ref
            if b.kind == "real":
                bad |= np.abs(d.imag) > 1e-12 * ref
            if np.any(bad):
                raise RuntimeError(
                    f"internal error in mussv: block {b.text()} of delta is "
                    f"not a repeated scalar at index {index[np.flatnonzero(bad)[0]]}")
        off[:, r0:r0 + b.r, c0:c0 + b.c] = 0
        r0 += b.r
        c0 += b.c
    bad = np.any(off != 0, axis=(1, 2))
    if np.any(bad):
        raise RuntimeError(
            f"internal error in mussv: delta is not block diagonal at index "
            f"{index[np.flatnonzero(bad)[0]]}")


# --------------------------------------------------------------------------
# The peak over frequency, refined between grid points

# Local maxima of the grid's upper bound that are refined: the highest
# _PEAK_CANDIDATES of those above _PEAK_FRACTION times the grid's maximum
# (a smooth peak far below the maximum cannot overtake it between two grid
# points; a sharp one is found from the pole frequencies).
_PEAK_CANDIDATES = 8
_PEAK_FRACTION = 0.5
# Closed-loop poles with damping below _LIGHT_DAMPING (the least damped
# _PEAK_POLES of them) can make peaks narrower than a grid spacing (a
# damping of 0.3 already hid a 6 % higher peak behind a dip of a 16-point
# grid): a bracket of _PEAK_WIDTHS half-widths |Re p| around Im p (within a
# factor 2) is searched for each.
_LIGHT_DAMPING = 0.7
_PEAK_POLES = 10
_PEAK_WIDTHS = 4.0
# Each bracket is first sampled at _PEAK_SAMPLES log-spaced points and the
# bounded search runs between the neighbours of the best sample: the upper
# bound need not be unimodal in a bracket (a flat ridge with two maxima, a
# resonance bump next to a dip).
_PEAK_SAMPLES = 5
# A sampled bracket is refined only if its best sample is within this
# fraction of the best value so far (a bump more than 2 % lower between
# samples a third of a grid interval apart cannot overtake it).
_REFINE_FRACTION = 0.98
# Bounded scalar search (Brent) on log(omega), to a tolerance relative to
# the bracket's width: a bracket spans about 8 half-widths of the peak it
# holds (4 either side of a pole, or two grid intervals around a grid
# maximum, which a peak narrower than them would not make), so a tolerance
# of 1e-5 of the width puts the frequency within about 1e-4 half-widths and
# the peak value within about 1e-8 relative of the maximum (the error is
# quadratic), however sharp the peak; 1e-8 and 1e-5 bound it absolutely.
# (A fixed 1e-8 gave the same peaks with 20 % more evaluations.)
_PEAK_XATOL_REL = 1e-5
_PEAK_XATOL = (1e-8, 1e-5)
_PEAK_MAXITER = 60
# Within this distance in log(omega) (5 % in frequency) of the point
# evaluated last, its scales alone start the next evaluation (Brent's steps
# soon become that small): the bound's optimum is the same, and the cold
# starts (Perron and Osborne balancing) cost 40 % of the search. On 46 closed
# loops (40 DK problems of test_properties_mu, 6 pendulum designs) the peaks
# stayed equal to 2e-10 relative.
_WARM_ONLY = 0.05


@dataclass(frozen=True)
class MuPeak:
    """The peak over frequency of the mu upper bound, refined between grid
    points (see :func:`mu_peak`).

    Attributes
    ----------
    upper : float
        Largest mu upper bound found: the grid's maximum or higher, the value
        of the upper bound at ``frequency`` (a certified bound there).
    frequency : float
        Where it is reached (rad/s).
    lower : float
        mu lower bound at ``frequency`` (so ``lower <= mu <= upper`` there:
        the peak of mu itself is at least ``lower``).
    grid_upper, grid_frequency : float
        The maximum over the grid and its frequency, for comparison.
    evaluations : int
        Number of frequencies evaluated beyond the grid.
    """

    upper: float
    frequency: float
    lower: float
    grid_upper: float
    grid_frequency: float
    evaluations: int

    def __repr__(self):
        return (f"MuPeak(upper={self.upper:.6g} at {self.frequency:.6g} rad/s, "
                f"lower={self.lower:.6g}; grid maximum {self.grid_upper:.6g} "
                f"at {self.grid_frequency:.6g} rad/s)")


def _pole_frequencies(sys, lo, hi):
    """``(omega_p, half_width)`` of the lightly damped poles of ``sys``
    with ``lo <= omega_p <= hi``, least damped first."""
    if isinstance(sys, control.TransferFunction):
        poles = np.asarray(sys.poles(), dtype=complex)
    else:
        A = np.asarray(sys.A, dtype=float)
        poles = np.linalg.eigvals(A) if A.size else np.zeros(0, complex)
    out = []
    for p in poles:
        mag = abs(p)
        if p.imag <= 0 or mag == 0:
            continue
        zeta = -p.real / mag
        if zeta < _LIGHT_DAMPING and lo <= p.imag <= hi:
            out.append((zeta, p.imag, max(abs(p.real), 1e-12 * mag)))
    out.sort()
    return [(w, h) for _, w, h in out[:_PEAK_POLES]]


def mu_peak(sys, blk, omega, *, result=None) -> MuPeak:
    """Peak over frequency of the mu upper bound of a system, refined
    between the points of a grid.

    The maximum of ``mussv(sys, blk, omega).upper`` over the grid can be far
    below the peak between grid points (a resonance narrower than the grid
    spacing). As :func:`fourdof_edu.norms.hinfnorm` does for
    ``sigma_max``, this function

    1. takes the upper bound on the grid (``result``, or computes it);
    2. locates its local maxima and searches between their neighbours
       (bounded Brent search on ``log omega``) for the highest ones;
    3. adds the frequencies of the lightly damped poles of ``sys`` inside
       the grid's range and searches a few half-widths around each;
    4. returns the highest upper bound found, its frequency, and the lower
       bound there.

    Every value is the upper bound at a frequency (certified by its
    D-scales), so ``upper`` is at least the grid's maximum; it is a local
    search, so a peak between grid points that is neither near a local
    maximum of the grid nor at a lightly damped pole can still be missed.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        The system (e.g. a closed loop ``F_l(P, K)``).
    blk : array_like (nblocks, 2) of int
        Block structure, as for :func:`mussv`.
    omega : array_like (N,)
        The grid (rad/s), nonnegative and strictly increasing; the search
        stays inside ``[omega[0], omega[-1]]``.
    result : MuResult, optional
        ``mussv(sys, blk, omega)`` if already computed (it is not
        recomputed; it must be for this grid).

    Returns
    -------
    MuPeak
        ``upper``, ``frequency``, ``lower``, and the grid's maximum.

    Examples
    --------
    A resonance between two grid points:

    >>> import control, numpy as np
    >>> G = control.tf([1], [1, 0.02, 1])            # damping 0.01 at 1 rad/s
    >>> w = np.logspace(-1, 1, 10)                    # no point near 1 rad/s
    >>> pk = mu_peak(G, [[1, 1]], w)
    >>> round(pk.upper, 4), round(pk.frequency, 4), pk.grid_upper < 5
    (50.0025, 0.9999, True)
    """
    st, w, result = _check_mu_peak_args(sys, blk, omega, result)
    up = np.asarray(result.upper, dtype=float)
    upper_at = _UpperAt(sys, st)
    k0 = int(np.argmax(up))
    best_u, best_w = float(up[k0]), float(w[k0])
    lo_w, hi_w = w[0], w[-1]
    # sample every bracket first; then refine, most promising first, those
    # whose samples come within _REFINE_FRACTION of the best value so far
    sampled = []
    brackets = []
    for a, b in _peak_brackets(sys, up, w, best_u):
        if a <= 0:
            a = b * 1e-6 if a == 0 and b > 0 else a  # log axis: start above 0
        if 0 < a < b:
            brackets.append((a, b))
    # the first samples of every bracket at once (mussv's batched path)
    upper_at.prefill(np.concatenate(
        [np.linspace(np.log(a), np.log(b), _PEAK_SAMPLES) for a, b in brackets]
        or [np.zeros(0)]))
    for a, b in brackets:
        top, x_best, xa, xb = _sample_bracket(upper_at, a, b, lo_w, hi_w)
        sampled.append((top, xa, xb))
        if top > best_u:
            best_u, best_w = top, float(np.exp(x_best))
    sampled.sort(key=lambda item: -item[0])
    for top, xa, xb in sampled:
        if top < _REFINE_FRACTION * best_u:
            break
        res = scipy.optimize.minimize_scalar(
            lambda x: -upper_at(x), bounds=(xa, xb), method="bounded",
            options=dict(xatol=float(np.clip(_PEAK_XATOL_REL * (xb - xa), *_PEAK_XATOL)),
                         maxiter=_PEAK_MAXITER))
        if -res.fun > best_u:
            best_u, best_w = -res.fun, float(np.exp(res.x))
    for x, val in upper_at.cache.items():        # every evaluated point counts
        if val > best_u:
            best_u, best_w = val, float(np.exp(x))
    if not np.isfinite(best_u):
        raise ValueError(
            f"Parameter sys has a pole on the imaginary axis at about "
            f"{best_w!r} rad/s inside the grid's range: mu is infinite there.")
    lower = float(np.asarray(result.lower)[k0])
    if best_w != float(w[k0]):
        at = mussv(sys, blk, np.array([best_w]))
        # the same bound, with its checks; if rounding puts it below the
        # grid's maximum (a point next to a grid point), the grid's stands
        if float(at.upper[0]) > float(up[k0]):
            best_u, lower = float(at.upper[0]), float(at.lower[0])
        else:
            best_u, best_w = float(up[k0]), float(w[k0])
    else:
        best_u = float(up[k0])
    return MuPeak(upper=best_u, frequency=best_w, lower=lower,
                  grid_upper=float(up[k0]), grid_frequency=float(w[k0]),
                  evaluations=len(upper_at.cache))


def _check_mu_peak_args(sys, blk, omega, result):
    """Check mu_peak's arguments before any long computation; returns the
    structure, the grid and the grid's MuResult (computed if not given)."""
    if not isinstance(sys, (control.StateSpace, control.TransferFunction)):
        raise TypeError(
            "Parameter sys should be a control.StateSpace or "
            f"control.TransferFunction (the peak is searched between grid "
            f"points), but got {describe(sys)}; for sampled data use "
            "np.max(mussv(M, blk).upper).")
    st = _Structure(blk)
    w = check_frequencies(omega, increasing=True)   # the peak lies between points
    if result is not None and (not isinstance(result, MuResult)
                               or np.ndim(result.upper) != 1
                               or np.size(result.upper) != w.size):
        raise ValueError(
            "Parameter result should be the MuResult of mussv(sys, blk, "
            f"omega) for these {w.size} frequencies, but got "
            f"{describe(result)}.")
    _as_stack(sys, w[:1], "sys")                 # validates sys (finite, ...)
    check_blk(blk, freqresp(sys, w[:1], "sys").shape[1:], what="Parameter sys")
    if result is None:
        result = mussv(sys, blk, w)
    return st, w, result


class _UpperAt:
    """The upper bound of ``sys`` at ``omega = exp(x)``, cached by ``x``;
    ``inf`` at a pole on the axis."""

    def __init__(self, sys, st):
        self.response = _response_function(sys)
        self.st = st
        self.sc = _scales_for(st)
        self.cache = {}
        self.warm = []                           # the last point's scales
        self.warm_x = None                       # ... and its log-frequency

    def prefill(self, xs):
        """Evaluate many points at once (the grid path of
        :func:`_upper_bounds`: batched for complex diagonal structures,
        warm started along ``xs`` otherwise) and cache them."""
        xs = np.unique(np.asarray(xs, dtype=float))
        xs = xs[[x not in self.cache for x in xs]] if xs.size else xs
        if xs.size == 0:
            return
        stack = self.response(np.exp(xs))
        finite = np.all(np.isfinite(stack), axis=(1, 2))
        for x in xs[~finite]:
            self.cache[x] = np.inf               # a pole on the axis
        if np.any(finite):
            values = _upper_bounds(stack[finite], self.st).upper
            for x, v in zip(xs[finite], values):
                self.cache[x] = float(v)

    def __call__(self, x):                       # x = log(omega)
        if x in self.cache:
            return self.cache[x]
        st, sc = self.st, self.sc
        stack = self.response(np.array([np.exp(x)]))
        if not np.all(np.isfinite(stack)):
            self.cache[x] = np.inf               # a pole on the axis
            return np.inf
        Mp = st.pad(stack)[0]
        # the scales of the point evaluated last: the search moves in small
        # steps, and from nearby scales the optimum is found sooner. Far
        # from that point (or with none) the cold starts are added.
        if self.warm and abs(x - self.warm_x) <= _WARM_ONLY:
            starts = list(self.warm)
        else:
            starts = _cold_starts(Mp, st, sc) + self.warm[-1:]
        try:
            state, _ = _upper_one(Mp, st, starts, sc)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            state, _ = _upper_one(Mp, st, _cold_starts(Mp, st, sc), sc)
        ev = _try_evaluate(sc, Mp, state)
        val = float(np.sqrt(max(ev[1][0], 0.0))) if ev is not None else -np.inf
        if ev is not None:
            self.warm[:] = [_normalised(state, sc, st)]
            self.warm_x = x
        self.cache[x] = val
        return val


def _peak_brackets(sys, up, w, best_u):
    """Frequency brackets to search: around the grid's highest local maxima
    and around the lightly damped poles inside the grid's range."""
    brackets = []
    N = w.size
    if N >= 2:
        peaks = [k for k in range(N)
                 if (k == 0 or up[k] >= up[k - 1]) and (k == N - 1 or up[k] >= up[k + 1])
                 and up[k] >= _PEAK_FRACTION * best_u]
        peaks.sort(key=lambda k: -up[k])
        for k in peaks[:_PEAK_CANDIDATES]:
            brackets.append((w[max(k - 1, 0)], w[min(k + 1, N - 1)]))
    lo_w, hi_w = w[0], w[-1]
    for wp, h in _pole_frequencies(sys, lo_w, hi_w):
        brackets.append((max(wp - _PEAK_WIDTHS * h, lo_w, wp / 2),
                         min(wp + _PEAK_WIDTHS * h, hi_w, 2 * wp)))
    return brackets


def _sample_bracket(upper_at, a, b, lo_w, hi_w):
    """Sample ``[a, b]`` at ``_PEAK_SAMPLES`` log-spaced points; returns the
    best value, its log-frequency and the neighbours that bracket it."""
    xs = np.linspace(np.log(a), np.log(b), _PEAK_SAMPLES)
    vals = [upper_at(x) for x in xs]
    k = int(np.argmax(vals))
    # a best sample at the end of its bracket says the maximum lies
    # beyond it (two resonances close together: RELIAB dkiter seed 695
    # stopped at 51.10 rad/s on the slope of a peak at 50.88): walk
    # outwards, one spacing at a time, until the values fall again
    step = xs[1] - xs[0]
    lo_x, hi_x = np.log(max(lo_w, a * 1e-12)), np.log(hi_w)
    while k in (0, xs.size - 1) and step > 0:
        x_new = xs[0] - step if k == 0 else xs[-1] + step
        if not lo_x - 1e-12 <= x_new <= hi_x + 1e-12:
            break
        v_new = upper_at(x_new)
        if k == 0:
            xs, vals = np.r_[x_new, xs], [v_new] + vals
        else:
            xs, vals = np.r_[xs, x_new], vals + [v_new]
        k = int(np.argmax(vals))
    return vals[k], xs[k], xs[max(k - 1, 0)], xs[min(k + 1, xs.size - 1)]
