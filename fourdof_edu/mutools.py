"""mu-Tools in Python: the commands of thesis Appendix A with their names and
argument orders, each a thin, documented call into python-control objects.

mu-Tools stores three kinds of objects: CONSTANT matrices, SYSTEM matrices
(state-space models) and VARYING matrices (responses on a frequency grid).
Here they are numpy arrays, ``control.StateSpace`` and
``control.FrequencyResponseData``, and each function returns the kind it was
given, like mu-Tools (a constant in, a constant out)::

    mu-Tools                        Python (this module)
    ------------------------------  ------------------------------------------
    sys = pck(A, B, C, D)           sys = pck(A, B, C, D)
    [A, B, C, D] = unpck(sys)       A, B, C, D = unpck(sys)
    sys = nd2sys(num, den, gain)    sys = nd2sys(num, den, gain)
    sys = zp2sys(zeros, poles, k)   sys = zp2sys(zeros, poles, k)
    sys = daug(s1, s2, ..., sN)     sys = daug(s1, s2, ..., sN)
    out = mmult(m1, m2, ..., mN)    out = mmult(m1, m2, ..., mN)
    out = madd(m1, m2, ...)         out = madd(m1, m2, ...)
    out = msub(m1, m2, ...)         out = msub(m1, m2, ...)
    out = minv(sys)                 out = minv(sys)
    out = sel(sys, [1 2], ':')      out = sel(sys, [1, 2], ':')
    out = frsp(sys, omega)          out = frsp(sys, omega)
    vplot('liv,lm', g1, g2)         fig = vplot('liv,lm', g1, g2)
    out = spoles(sys)               out = spoles(sys)
    out = szeros(sys)               out = szeros(sys)
    see(sys)                        see(sys)
    sysic                           fourdof_edu.interconnect.sysic(...)
    [k, g, gfin, ax, ay, hamx, hamy] = hinfsyn(p, nmeas, ncon, gmin, gmax, tol)
                                    k, g, gfin, ax, ay, hamx, hamy = hinfsyn(...)
    [k, g, norms, kfi, gfi, hamx, hamy] = h2syn(p, nmeas, ncon)
                                    k, g, norms, kfi, gfi, hamx, hamy = h2syn(...)

Indices in ``sel`` are 1-based, as in MATLAB, so that code ported from the
thesis keeps its numbers. MATLAB returns as many outputs as are asked for;
Python returns them all, so ``[Knew, Gnew] = hinfsyn(...)`` of Appendix B
becomes ``Knew, Gnew, *_ = hinfsyn(...)``. ``hinfsyn`` and ``h2syn`` are thin
calls into :mod:`fourdof_edu.hinf`; mu-Tools' ``tol`` is an absolute gamma
tolerance, mapped to the library's relative one (see :func:`hinfsyn`).

``mu``, ``unwrapd`` and ``musynfit`` (structured singular value bounds,
D-scales and their fit for DK-iteration, thesis 4.4) live in
:mod:`fourdof_edu._mutools_mu` and are re-exported here.
"""

from __future__ import annotations

import functools
import numbers

import numpy as np
import scipy.linalg
import control
import matplotlib.pyplot as plt

from ._validate import (as_matrix, as_statespace, as_real_vector, as_float, as_positive_float,
                        check_choice, check_frequencies, check_ordered,
                        format_poles,
                        describe, freqresp)
from .lti import nd2sys, zp2sys, daug, cascade
from fourdof_edu import hinf as _hinf
from fourdof_edu.norms import h2norm as _h2norm
from ._mutools_mu import mu, unwrapd, musynfit

__all__ = [
    "pck", "unpck", "nd2sys", "zp2sys", "daug",
    "mmult", "madd", "msub", "minv", "sel",
    "frsp", "vplot", "spoles", "szeros", "see", "hinfsyn", "h2syn",
    "mu", "unwrapd", "musynfit",
]

_FRD = control.FrequencyResponseData

#: D matrices (or frequency-response matrices) with a condition number above
#: this are treated as singular by ``minv``.
_MINV_MAX_COND = 1e12


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------

def _is_constant(x) -> bool:
    return isinstance(x, (numbers.Number, np.ndarray, list, tuple)) and not isinstance(x, bool)


def _is_scalar(x) -> bool:
    """A Python/numpy number or 0-d array: a scalar factor, not a matrix."""
    if isinstance(x, (bool, np.bool_)):
        return False
    return isinstance(x, numbers.Number) or (isinstance(x, np.ndarray) and x.ndim == 0)


def _constant(x, name: str) -> np.ndarray:
    """A real constant as a 2-D float array (1-D is a row, as in MATLAB)."""
    return as_statespace(x, name).D.copy()


def _freqresp(sys, omega: np.ndarray, name: str) -> np.ndarray:
    """G(j omega) as a (noutputs, ninputs, len(omega)) complex array (mu-Tools'
    axis order), from the package's one evaluator; a pole on the axis is an
    error here, because a varying matrix with an infinite entry is useless."""
    G = freqresp(sys, omega, name)
    bad = ~np.all(np.isfinite(G), axis=(1, 2))
    if np.any(bad):
        w = float(omega[np.flatnonzero(bad)[0]])
        raise ValueError(
            f"Parameter {name} has a pole at s = {format_poles(1j * w)} (on the imaginary "
            f"axis): its frequency response is infinite at omega = {w}. "
            "Remove that frequency from omega.")
    return np.moveaxis(G, 0, -1)


def _scalar(x, name: str, allow_complex: bool):
    value = complex(x)
    if not np.isfinite(value):
        raise ValueError(f"Parameter {name} is {x!r}; a scalar factor must be finite.")
    if value.imag == 0:
        return value.real
    if not allow_complex:
        raise TypeError(
            f"Parameter {name} is the complex number {x!r}; systems and "
            "constants here are real (complex numbers are allowed only with "
            "frequency responses).")
    return value


def _operands(mats, fname: str):
    """Classify the arguments of mmult/madd/msub.

    Returns ``(kind, items, omega)``: kind is 'constant', 'system' or
    'varying' (the kind of the result); items are 2-D arrays, StateSpace
    objects or (p, m, N) response arrays, and Python numbers stay scalars.
    """
    if not mats:
        raise ValueError(f"{fname} needs at least one argument.")
    names = [f"mats[{k}] (argument {k + 1} of {fname})" for k in range(len(mats))]
    omega = None
    for x, name in zip(mats, names):
        if not isinstance(x, _FRD):
            continue
        if omega is None:
            omega = np.asarray(x.omega, dtype=float)
        elif x.omega.shape != omega.shape or not np.allclose(x.omega, omega, rtol=1e-12, atol=0):
            raise ValueError(
                f"Parameter {name} is a frequency response on a different "
                f"frequency grid ({x.omega.size} points from "
                f"{x.omega.min():g} to {x.omega.max():g}) than an earlier "
                f"argument ({omega.size} points from {omega.min():g} to "
                f"{omega.max():g}); compute all responses with the same "
                "omega in frsp.")
    if omega is not None:
        kind = "varying"
    elif all(_is_constant(x) for x in mats):
        kind = "constant"
    else:
        kind = "system"
    items = []
    for x, name in zip(mats, names):
        if _is_scalar(x):
            items.append(_scalar(x, name, allow_complex=kind == "varying"))
        elif isinstance(x, _FRD):
            items.append(np.asarray(x.frdata, dtype=complex))
        elif kind == "varying":
            items.append(_freqresp(as_statespace(x, name), omega, name))
        elif kind == "constant":
            items.append(_constant(x, name))
        else:
            items.append(as_statespace(x, name))
    return kind, items, omega


def _shape(item):
    if isinstance(item, control.StateSpace):
        return item.noutputs, item.ninputs
    return item.shape[:2]


def _scaled(item, c):
    if isinstance(item, control.StateSpace):
        return control.StateSpace(item.A, item.B, c * item.C, c * item.D, 0)
    return c * item


# ----------------------------------------------------------------------------
# building systems
# ----------------------------------------------------------------------------

def pck(A, B, C, D=None) -> control.StateSpace:
    """State-space system from its matrices (mu-Tools ``pck``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        A 1-D array is read as a column when ``n > 1`` (one input).
    C : array_like, shape (p, n)
        A 1-D array is read as a row (one output).
    D : array_like, shape (p, m), optional
        Default zero. A scalar is accepted for a 1x1 ``D``.

    Returns
    -------
    control.StateSpace
        Continuous-time system ``dx/dt = A x + B u, y = C x + D u``.

    Raises
    ------
    ValueError
        If a shape does not match, naming the matrix and the expected shape.

    Examples
    --------
    >>> G = pck([[-1, 0], [0, -2]], [[1], [1]], [[1, 1]])
    >>> G.nstates, G.ninputs, G.noutputs
    (2, 1, 1)
    >>> round(float(G(0).real), 12)
    1.5
    """
    # a 1-D B, C or D is read below by what fits A (as_matrix makes it a row)
    flat = {k: np.ndim(x) < 2 for k, x in (("B", B), ("C", C), ("D", D))}
    A = as_matrix(A, "A", allow_complex=False)
    B = as_matrix(B, "B", allow_complex=False)
    C = as_matrix(C, "C", allow_complex=False)
    if B.shape[0] == 1 and flat["B"]:
        B = B.ravel()
    if C.shape[0] == 1 and flat["C"]:
        C = C.ravel()
    if A.size == 0:
        if D is None:
            raise ValueError(
                "Parameter D is needed when A is empty: a system without "
                "states is the constant D.")
        return as_statespace(as_matrix(D, "D", allow_complex=False), "D")
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"Parameter A has shape {A.shape} but should be square (n, n).")
    n = A.shape[0]
    # 1-D B and C: read them the only way that fits A (B a column when n > 1,
    # C a row), so that pck(A, [0, 1], [1, 0]) does the obvious thing.
    if B.ndim < 2:
        B = B.reshape(n, -1) if (n > 1 and B.size == n) else B.reshape(1, -1)
    if C.ndim < 2:
        C = C.reshape(1, -1) if C.size == n else C.reshape(-1, 1)
    if B.shape[0] != n:
        raise ValueError(
            f"Parameter B has shape {B.shape} but should be ({n}, m): one row "
            f"per state, since A is {n}x{n}.")
    if C.shape[1] != n:
        raise ValueError(
            f"Parameter C has shape {C.shape} but should be (p, {n}): one "
            f"column per state, since A is {n}x{n}.")
    p, m = C.shape[0], B.shape[1]
    D = np.zeros((p, m)) if D is None else as_matrix(D, "D", allow_complex=False)
    if flat["D"] and D.size == p * m:
        D = D.reshape(p, m)
    if D.shape != (p, m):
        raise ValueError(
            f"Parameter D has shape {D.shape} but should be ({p}, {m}): "
            f"{p} outputs (rows of C) by {m} inputs (columns of B).")
    return control.StateSpace(A, B, C, D, 0)


def unpck(sys):
    """The matrices ``(A, B, C, D)`` of a system (mu-Tools ``unpck``).

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        A constant gives empty ``A``, ``B`` and ``C``.

    Returns
    -------
    A, B, C, D : numpy.ndarray
        Copies, so changing them does not change ``sys``.

    Examples
    --------
    >>> A, B, C, D = unpck(nd2sys(10, [1, .01]))
    >>> A, B, C, D
    (array([[-0.01]]), array([[1.]]), array([[10.]]), array([[0.]]))
    """
    ss = as_statespace(sys, "sys")
    return ss.A.copy(), ss.B.copy(), ss.C.copy(), ss.D.copy()


# ----------------------------------------------------------------------------
# algebra
# ----------------------------------------------------------------------------

def mmult(*mats):
    """Product of systems, mu-Tools order: ``mmult(a, b, c) = a b c`` (``c`` acts first).

    This is the series connection of thesis Appendix A, Figure 37: the
    input goes into the last argument, whose output feeds the one before,
    and so on. ``mmult(dsysl, System, minv(dsysr))`` of Appendix B is
    ``dsysl * System * dsysr^-1``.

    Parameters
    ----------
    *mats : StateSpace, TransferFunction, FrequencyResponseData, array_like or number
        Neighbours must fit: ``mats[k].ninputs == mats[k + 1].noutputs``.
        A Python number scales the product. If any argument is a frequency
        response, all are evaluated on its frequency grid.

    Returns
    -------
    StateSpace, FrequencyResponseData or numpy.ndarray
        A frequency response if any argument was one, else a StateSpace if
        any argument was a system, else a constant matrix.

    Examples
    --------
    >>> G = nd2sys(1, [1, 1])
    >>> H = mmult(2, G, nd2sys([1, 0], [1, 10]))   # 2 * G(s) * s/(s+10)
    >>> s = 1j
    >>> abs(complex(H(s)) - 2 / (s + 1) * s / (s + 10)) < 1e-15
    True
    """
    kind, items, omega = _operands(mats, "mmult")
    # Numbers commute with everything: collect them into one factor.
    scale = 1.0
    factors = []
    for k, x in enumerate(items):
        if isinstance(x, (float, complex)):
            scale = scale * x
        else:
            factors.append((k, x))
    if not factors:
        return np.array([[scale]])
    for (k1, left), (k2, right) in zip(factors, factors[1:]):
        if _shape(left)[1] != _shape(right)[0]:
            raise ValueError(
                f"mmult: argument {k1 + 1} has {_shape(left)[1]} inputs but "
                f"argument {k2 + 1} (which feeds it) has {_shape(right)[0]} "
                "outputs; in mmult(a, b) the outputs of b go into a, so "
                "a.ninputs must equal b.noutputs.")
    mats_only = [x for _, x in factors]
    if kind == "constant":
        return scale * functools.reduce(np.matmul, mats_only)
    if kind == "varying":
        out = functools.reduce(lambda X, Y: np.einsum("ijk,jlk->ilk", X, Y), mats_only)
        return _FRD(scale * out, omega)
    # The last argument acts first: it is the first section of the series.
    return _scaled(cascade(mats_only[::-1]), scale)


def _sum(mats, signs, fname):
    kind, items, omega = _operands(mats, fname)
    # A number is a 1x1 constant.
    if kind == "varying":
        items = [np.full((1, 1, omega.size), x, dtype=complex)
                 if isinstance(x, (float, complex)) else x for x in items]
    elif kind == "constant":
        items = [np.array([[x]]) if isinstance(x, float) else x for x in items]
    else:
        items = [as_statespace(x) if isinstance(x, float) else x for x in items]
    shapes = [_shape(x) for x in items]
    for k, shp in enumerate(shapes[1:], start=1):
        if shp != shapes[0]:
            raise ValueError(
                f"{fname}: argument {k + 1} is {shp[0]}x{shp[1]} (outputs x "
                f"inputs) but argument 1 is {shapes[0][0]}x{shapes[0][1]}; "
                "only systems of the same size can be added. A number is a "
                "1x1 constant: for c times the identity write c * np.eye(n).")
    if kind in ("constant", "varying"):
        total = sum(sgn * x for sgn, x in zip(signs, items))
        return total if kind == "constant" else _FRD(total, omega)
    # Parallel connection: the states of all terms side by side, outputs added.
    p, m = shapes[0]
    n = sum(x.nstates for x in items)
    A = np.reshape(scipy.linalg.block_diag(*[x.A for x in items]), (n, n))
    B = np.reshape(np.vstack([x.B for x in items]), (n, m))
    C = np.reshape(np.hstack([sgn * x.C for sgn, x in zip(signs, items)]), (p, n))
    D = sum(sgn * x.D for sgn, x in zip(signs, items))
    return control.StateSpace(A, B, C, D, 0)


def madd(*mats):
    """Sum of systems of equal size (mu-Tools ``madd``): ``madd(a, b) = a + b``.

    Parameters
    ----------
    *mats : StateSpace, TransferFunction, FrequencyResponseData, array_like or number
        All with the same numbers of outputs and inputs (a number is 1x1).

    Returns
    -------
    StateSpace, FrequencyResponseData or numpy.ndarray
        The parallel connection (states of all arguments side by side), a
        frequency response if any argument was one, or a constant.

    Examples
    --------
    >>> G = madd(nd2sys(1, [1, 1]), 1)          # 1/(s+1) + 1 = (s+2)/(s+1)
    >>> round(float(G(0).real), 12)
    2.0
    """
    return _sum(mats, [1.0] * len(mats), "madd")


def msub(*mats):
    """Difference of systems (mu-Tools ``msub``): ``msub(a, b, c) = a - b - c``.

    Parameters and return value as :func:`madd`.

    Examples
    --------
    >>> G = msub(1, nd2sys(1, [1, 1]))          # 1 - 1/(s+1) = s/(s+1)
    >>> round(abs(complex(G(0))), 12)
    0.0
    """
    return _sum(mats, [1.0] + [-1.0] * (len(mats) - 1), "msub")


def minv(sys):
    """Inverse of a constant, a system or a frequency response (mu-Tools ``minv``).

    For a system ``G = (A, B, C, D)`` with invertible ``D`` the inverse is
    ``(A - B D^-1 C, B D^-1, -D^-1 C, D^-1)``; its poles are the zeros of
    ``G``. A frequency response is inverted point by point.

    Parameters
    ----------
    sys : StateSpace, TransferFunction, FrequencyResponseData or array_like
        Square. A system needs an invertible ``D``: a strictly proper system
        has an improper inverse, which has no state-space model.

    Returns
    -------
    StateSpace, FrequencyResponseData or numpy.ndarray
        Of the same kind as ``sys``.

    Raises
    ------
    ValueError
        If ``sys`` is not square or its ``D`` (or a response matrix) is
        singular or numerically so (condition number above 1e12).

    Examples
    --------
    >>> G = nd2sys([1, 2], [1, 1])              # (s+2)/(s+1)
    >>> Gi = minv(G)                            # (s+1)/(s+2)
    >>> round(float(Gi(0).real), 12)
    0.5
    """
    if isinstance(sys, _FRD):
        H = np.asarray(sys.frdata, dtype=complex)
        if H.shape[0] != H.shape[1]:
            raise ValueError(
                f"minv: the frequency response is {H.shape[0]}x{H.shape[1]} "
                "but only a square one can be inverted.")
        for k in range(H.shape[2]):
            c = np.linalg.cond(H[:, :, k])
            if not c < _MINV_MAX_COND:
                raise ValueError(
                    f"minv: the response matrix at omega = {sys.omega[k]:g} is "
                    f"singular (condition number {c:.3g}); the inverse does not "
                    "exist there. Remove that frequency or regularise the data.")
        Hi = np.linalg.inv(np.moveaxis(H, 2, 0))
        return _FRD(np.moveaxis(Hi, 0, 2), sys.omega)
    constant = _is_constant(sys)
    ss = as_statespace(sys, "sys")
    D = ss.D
    if D.shape[0] != D.shape[1]:
        raise ValueError(
            f"minv: sys has {ss.noutputs} outputs and {ss.ninputs} inputs but "
            "only a square system can be inverted.")
    c = np.linalg.cond(D) if D.size else 1.0
    if not c < _MINV_MAX_COND:
        what = "matrix" if constant else "feedthrough matrix D of the system"
        raise ValueError(
            f"minv: the {what} is singular (condition number {c:.3g}), so the "
            "inverse does not exist" + ("." if constant else
            " as a proper system (a strictly proper G has an improper "
            "inverse, like 1/(s+1) -> s+1). Add a small feedthrough, e.g. "
            "madd(G, 1e-6 * np.eye(n)), or invert the frequency response "
            "frsp(G, omega) instead."))
    Di = np.linalg.inv(D)
    if constant:
        return Di
    return control.StateSpace(ss.A - ss.B @ Di @ ss.C, ss.B @ Di, -Di @ ss.C, Di, 0)


def _indices(spec, size: int, name: str) -> list[int]:
    """1-based MATLAB-style index spec -> 0-based list."""
    if isinstance(spec, str):
        if spec.strip() == ":":
            return list(range(size))
        raise ValueError(
            f"Parameter {name} is the string {spec!r}; the only string "
            "accepted is ':' (all channels). Give 1-based indices as an int "
            "or a list, e.g. [1, 3].")
    values = [spec] if np.ndim(spec) == 0 else list(np.ravel(spec))
    out = []
    for v in values:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Integral, np.integer)):
            raise TypeError(
                f"Parameter {name} should hold integer channel numbers, but "
                f"contains {describe(v)}.")
        v = int(v)
        if v == 0:
            raise ValueError(
                f"Parameter {name} contains 0, but channel numbers are "
                f"1-based as in MATLAB: the first channel is 1, the last {size}.")
        if not 1 <= v <= size:
            raise ValueError(
                f"Parameter {name} contains {v}, but the system has only "
                f"{size} of these channels (numbered 1 to {size}).")
        out.append(v - 1)
    if not out:
        raise ValueError(f"Parameter {name} is empty; select at least one channel.")
    return out


def sel(sys, outputs, inputs):
    """Select outputs and inputs of a system (mu-Tools ``sel``), 1-based.

    ``sel(G, [1, 3], 2)`` keeps outputs 1 and 3 and input 2, exactly as in
    MATLAB. Indices may repeat and come in any order; ``':'`` selects all.

    Parameters
    ----------
    sys : StateSpace, TransferFunction, FrequencyResponseData or array_like
    outputs, inputs : int, sequence of int, or ':'
        1-based channel numbers.

    Returns
    -------
    StateSpace, FrequencyResponseData or numpy.ndarray
        Of the same kind as ``sys``; a system keeps all its states.

    Examples
    --------
    >>> G = daug(nd2sys(1, [1, 1]), nd2sys(2, [1, 2]), 3)
    >>> sel(G, [2, 3], ':').D
    array([[0., 0., 0.],
           [0., 0., 3.]])
    """
    if isinstance(sys, _FRD):
        H = np.asarray(sys.frdata)
        rows = _indices(outputs, H.shape[0], "outputs")
        cols = _indices(inputs, H.shape[1], "inputs")
        return _FRD(H[np.ix_(rows, cols)], sys.omega)
    constant = _is_constant(sys)
    ss = as_statespace(sys, "sys")
    rows = _indices(outputs, ss.noutputs, "outputs")
    cols = _indices(inputs, ss.ninputs, "inputs")
    if constant:
        return ss.D[np.ix_(rows, cols)]
    return control.StateSpace(ss.A, ss.B[:, cols], ss.C[rows, :],
                              ss.D[np.ix_(rows, cols)], 0)


# ----------------------------------------------------------------------------
# analysis
# ----------------------------------------------------------------------------

def frsp(sys, omega) -> control.FrequencyResponseData:
    """Frequency response on a grid (mu-Tools ``frsp``).

    Evaluates ``G(j w) = C (j w I - A)^-1 B + D`` at every ``w`` in
    ``omega`` (rad/s), keeping the order of ``omega``.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system (a constant gives a flat response).
    omega : sequence of float
        Frequencies in rad/s, >= 0, e.g. ``np.logspace(-3, 3, 30)``.

    Returns
    -------
    control.FrequencyResponseData
        ``.frdata`` has shape ``(noutputs, ninputs, len(omega))`` and
        ``.omega`` is ``omega``.

    Raises
    ------
    ValueError
        If a frequency is negative or not finite, or hits a pole on the
        imaginary axis.

    Examples
    --------
    >>> G = frsp(nd2sys(1, [1, 1]), [0, 1])
    >>> np.round(G.frdata[0, 0], 12)
    array([1. +0.j , 0.5-0.5j])
    """
    ss = as_statespace(sys, "sys")
    omega = check_frequencies(omega)
    return _FRD(_freqresp(ss, omega, "sys"), omega)


_VPLOT_SPECS = {
    # spec: (x scale, y scale, quantity, y label)
    "iv,d": ("linear", "linear", "real", "data (real part)"),
    "iv,m": ("linear", "linear", "mag", "magnitude"),
    "iv,lm": ("linear", "log", "mag", "magnitude"),
    "iv,p": ("linear", "linear", "phase", "phase (deg)"),
    "liv,d": ("log", "linear", "real", "data (real part)"),
    "liv,ld": ("log", "log", "real", "data (real part)"),
    "liv,m": ("log", "linear", "mag", "magnitude"),
    "liv,lm": ("log", "log", "mag", "magnitude"),
    "liv,p": ("log", "linear", "phase", "phase (deg)"),
}
_VPLOT_OTHER = ("bode", "nyq", "ri")
_LINESTYLES = ("-", "--", "-.", ":")


def _vplot_data(items):
    """Split vplot's arguments into (omega, (p, m, N) data, fmt) triples."""
    out = []
    for k, x in enumerate(items):
        if isinstance(x, str):
            if not out or out[-1][2] is not None:
                raise ValueError(
                    f"vplot: argument {k + 2} is the line style {x!r}, which "
                    "must follow the data it styles, e.g. "
                    "vplot('liv,lm', g1, '--', g2, '-.').")
            out[-1] = (out[-1][0], out[-1][1], x)
            continue
        if isinstance(x, _FRD):
            out.append((np.asarray(x.omega, float), np.asarray(x.frdata), None))
        elif isinstance(x, tuple) and len(x) == 2:
            w = as_real_vector(x[0], f"argument {k + 2} (omega)")
            data = np.asarray(x[1])
            if data.ndim == 1:
                data = data.reshape(1, 1, -1)
            if data.ndim != 3 or data.shape[2] != w.size:
                raise ValueError(
                    f"vplot: argument {k + 2} is (omega, data) with data of shape "
                    f"{np.shape(x[1])}; data should have shape ({w.size},) or "
                    f"(p, m, {w.size}) to match omega.")
            out.append((w, data, None))
        elif isinstance(x, (control.StateSpace, control.TransferFunction)):
            raise TypeError(
                f"vplot: argument {k + 2} is a system; vplot plots frequency "
                "responses (VARYING matrices). Compute one first with "
                "frsp(sys, omega).")
        else:
            raise TypeError(
                f"vplot: argument {k + 2} should be a FrequencyResponseData "
                f"(from frsp) or an (omega, data) tuple, but got {describe(x)}.")
    if not out:
        raise ValueError("vplot needs at least one frequency response to plot.")
    return out


def vplot(axis_spec, *frds, ax=None):
    """Plot frequency responses entry by entry (mu-Tools ``vplot``).

    Every entry ``(i, j)`` of every response is drawn as one line, labelled
    with its 1-based indices; the k-th response uses the k-th line style
    (solid, dashed, dash-dot, dotted), like mu-Tools.

    Parameters
    ----------
    axis_spec : str
        One of ``'iv,d'`` (real part vs frequency), ``'iv,m'`` (magnitude),
        ``'iv,lm'`` (log magnitude), ``'iv,p'`` (phase in degrees), the same
        with ``'liv,'`` for a logarithmic frequency axis, ``'liv,ld'``
        (real data on log-log axes, e.g. mu bounds), ``'bode'`` (log
        magnitude and phase, two axes) and ``'nyq'`` or ``'ri'`` (imaginary
        vs real part). If it is not a string it is taken as the first
        response and the spec is ``'iv,d'``, the mu-Tools default.
    *frds : FrequencyResponseData or (omega, data) tuples
        Responses to plot, each optionally followed by a matplotlib format
        string for its lines (``vplot('liv,lm', g1, '--', g2)``). ``data``
        has shape ``(N,)`` or ``(p, m, N)``.
    ax : matplotlib Axes, optional
        Axes to draw in (a pair of axes for ``'bode'``); a new figure is made
        if omitted.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> g = frsp(nd2sys(1, [1, 1]), np.logspace(-2, 2, 50))
    >>> fig = vplot('liv,lm', g)
    >>> fig.axes[0].get_yscale()
    'log'
    """
    if not isinstance(axis_spec, str):
        frds = (axis_spec,) + frds
        axis_spec = "iv,d"
    spec = axis_spec.replace(" ", "").lower()
    if spec not in _VPLOT_SPECS and spec not in _VPLOT_OTHER:
        # the one wording, naming the spelling the user gave
        check_choice(axis_spec, "axis_spec",
                     list(_VPLOT_SPECS) + list(_VPLOT_OTHER),
                     "the mu-Tools vplot axis layout; spaces and case are "
                     "ignored")
    data = _vplot_data(frds)

    if spec == "bode":
        if ax is None:
            fig, axes = plt.subplots(2, 1, sharex=True)
        else:
            axes = np.ravel(ax)
            if axes.size != 2:
                raise ValueError("vplot('bode', ...): ax must be a pair of "
                                 "axes (magnitude, phase).")
            fig = axes[0].figure
    else:
        if ax is None:
            fig, ax = plt.subplots()
        elif np.ndim(ax) != 0:
            raise ValueError(f"vplot({axis_spec!r}, ...): ax must be a single Axes.")
        axes = [ax]
        fig = ax.figure

    nlines = sum(d.shape[0] * d.shape[1] for _, d, _ in data)
    for k, (w, H, fmt) in enumerate(data):
        style = fmt if fmt is not None else _LINESTYLES[k % len(_LINESTYLES)]
        for i in range(H.shape[0]):
            for j in range(H.shape[1]):
                h = H[i, j, :]
                label = f"{k + 1}: ({i + 1},{j + 1})" if len(data) > 1 else f"({i + 1},{j + 1})"
                if spec in ("nyq", "ri"):
                    axes[0].plot(h.real, h.imag, style, label=label)
                elif spec == "bode":
                    axes[0].plot(w, np.abs(h), style, label=label)
                    axes[1].plot(w, np.degrees(np.unwrap(np.angle(h))), style, label=label)
                else:
                    _, _, quantity, _ = _VPLOT_SPECS[spec]
                    y = {"real": h.real, "mag": np.abs(h),
                         "phase": np.degrees(np.unwrap(np.angle(h)))}[quantity]
                    axes[0].plot(w, y, style, label=label)

    if spec in ("nyq", "ri"):
        axes[0].set_xlabel("real part")
        axes[0].set_ylabel("imaginary part")
        axes[0].axhline(0, color="0.8", lw=0.5)
        axes[0].axvline(0, color="0.8", lw=0.5)
    elif spec == "bode":
        for a in axes:
            a.set_xscale("log")
        axes[0].set_yscale("log")
        axes[0].set_ylabel("magnitude")
        axes[1].set_ylabel("phase (deg)")
        axes[1].set_xlabel("frequency (rad/s)")
    else:
        xs, ys, _, ylabel = _VPLOT_SPECS[spec]
        axes[0].set_xscale(xs)
        axes[0].set_yscale(ys)
        axes[0].set_xlabel("frequency (rad/s)")
        axes[0].set_ylabel(ylabel)
    if 1 < nlines <= 12:
        axes[0].legend(fontsize="small")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    return fig


def spoles(sys) -> np.ndarray:
    """Poles of a system: the eigenvalues of ``A`` (mu-Tools ``spoles``).

    Returns
    -------
    numpy.ndarray of complex
        Sorted by real part, then imaginary part; empty for a constant.

    Examples
    --------
    >>> spoles(zp2sys([], [-1, -2+1j, -2-1j]))
    array([-2.-1.j, -2.+1.j, -1.+0.j])
    """
    ss = as_statespace(sys, "sys")
    if ss.nstates == 0:
        return np.zeros(0, dtype=complex)
    return np.sort_complex(scipy.linalg.eigvals(ss.A))


def _reduce(A, B, C, D, tol):
    """Emami-Naeini/Van Dooren ``reduce`` (see :func:`szeros`).

    Returns a system with the same finite zeros, fewer (or as many) states
    and a D of full row rank. Only orthogonal transformations are used.
    """
    while True:
        p = C.shape[0]
        # (a) Output combinations that are identically zero (rows of [C D]
        #     that depend on the others) are equations 0 = 0: drop them.
        CD = np.hstack([C, D])
        U, s, _ = np.linalg.svd(CD)
        r = int(np.sum(s > tol))
        if r < p:
            CD = U[:, :r].T @ CD
            C, D, p = CD[:, :C.shape[1]], CD[:, C.shape[1]:], r
        if p == 0:
            return A, B, C, D
        # (b) Row compression of D: Q D = [0; Dt], Dt of full row rank sigma.
        U, s, _ = np.linalg.svd(D)
        sigma = int(np.sum(s > tol))
        if sigma == p:
            return A, B, C, D
        Q = U.T[::-1]
        Cq, Dq = Q @ C, Q @ D
        C1, C2, Dt = Cq[:p - sigma], Cq[p - sigma:], Dq[p - sigma:]
        # (c) At a zero, C1 x = 0. Since [C D] has full row rank, C1 has full
        #     row rank rho = p - sigma: with C1 V = [0, Chat], Chat invertible,
        #     the last rho coordinates of V^T x vanish and can be removed.
        n = A.shape[0]
        rho = min(p - sigma, n)
        if rho == 0:
            return A, B, C2, Dt
        _, _, V1t = np.linalg.svd(C1)
        V = V1t.T[:, ::-1]
        At, Bt, C2t = V.T @ A @ V, V.T @ B, C2 @ V
        k = n - rho
        # With x2 = 0, the state equations of x2 lose the eigenvalue and
        # become output equations A21 x1 + B2 u = 0.
        A, B = At[:k, :k], Bt[:k]
        C = np.vstack([At[k:, :k], C2t[:, :k]])
        D = np.vstack([Bt[k:], Dt])


def szeros(sys) -> np.ndarray:
    """Transmission (invariant) zeros of a system (mu-Tools ``szeros``).

    The zeros are the finite values ``s`` where the Rosenbrock system pencil

    .. math::

        S(s) = \\begin{bmatrix} A - sI & B \\\\ C & D \\end{bmatrix}

    loses rank below its normal rank. For square systems with invertible
    ``D`` they are the eigenvalues of ``A - B D^{-1} C``; in general the
    pencil is first reduced, with orthogonal transformations only, by the
    method of Emami-Naeini and Van Dooren (Automatica 18, 1982), the method
    of SLICOT's AB08ND:

    1. ``reduce``: drop output combinations that vanish identically (rows
       of ``[C D]`` that depend on the others), row-compress ``D`` by an
       SVD, and remove the states that the rows of ``C`` meeting the zero
       rows of ``D`` force to zero; repeat until ``D`` has full row rank;
    2. the same on the dual system ``(A^T, C^T, B^T, D^T)``, after which
       ``D`` is square and invertible, of the size of the normal rank;
    3. a column compression ``[C D] W = [0 Df]`` and the generalized
       eigenvalues of the square pencil ``([A B] W, [I 0] W)`` (QZ).

    This handles square and non-square systems, zeros at infinity (which
    are removed in steps 1 and 2) and degenerate systems. The zeros are
    those of the given realisation: uncontrollable or unobservable modes
    show up as (decoupling) zeros, as in mu-Tools and SLICOT. A MIMO
    TransferFunction is realised entry by entry, which is not minimal, so
    pass a StateSpace (e.g. built with ``daug`` or ``pck``) instead. Rank decisions
    use the tolerance ``sqrt((n+p)(n+m)) * eps * ||S||_F``. The result is
    deterministic: the same system always gives the same zeros (the thesis,
    section 6.5, saw mu-Tools' ``szeros`` return different zeros on two
    consecutive calls).

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system; a constant has no zeros.

    Returns
    -------
    numpy.ndarray of complex
        The finite zeros, sorted by real part then imaginary part (conjugate
        pairs are exact).

    Examples
    --------
    >>> szeros(zp2sys([-1, -2], [-3, -4, -5]))
    array([-2.+0.j, -1.+0.j])

    A 2x1 system [(s+2)/(s+1); (s+2)/(s+3)] loses rank only at s = -2:

    >>> G = pck([[-1, 0], [0, -3]], [[1], [1]], [[1, 0], [0, -1]], [[1], [1]])
    >>> np.round(szeros(G), 12)
    array([-2.+0.j])
    """
    ss = as_statespace(sys, "sys")
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    S = np.block([[A, B], [C, D]])
    tol = np.sqrt((n + p) * (n + m)) * np.finfo(float).eps * max(np.linalg.norm(S), 1e-300)
    # Steps 1 and 2: the system, then its dual.
    A, B, C, D = _reduce(A, B, C, D, tol)
    A, B, C, D = _reduce(A.T, C.T, B.T, D.T, tol)
    n = A.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    k = D.shape[0]
    if k == 0:
        return np.sort_complex(scipy.linalg.eigvals(A))
    # Step 3: [C D] W = [0 Df] from a QR factorisation of [C D]^T.
    Q, _ = np.linalg.qr(np.hstack([C, D]).T, mode="complete")
    W = Q[:, ::-1]
    AB = np.hstack([A, B]) @ W
    E = np.hstack([np.eye(n), np.zeros((n, B.shape[1]))]) @ W
    z = scipy.linalg.eigvals(AB[:, :n], E[:, :n])
    return np.sort_complex(z[np.isfinite(z)])


def see(sys) -> None:
    """Print a system's matrices A, B, C, D (mu-Tools ``see``).

    A frequency response is printed point by point, a constant as itself.

    Examples
    --------
    >>> see(nd2sys(10, [1, .01]))
    StateSpace: 1 state, 1 input, 1 output (continuous time)
    A =
    [[-0.01]]
    B =
    [[1.]]
    C =
    [[10.]]
    D =
    [[0.]]
    """
    def plural(k, word):
        return f"{k} {word}" + ("" if k == 1 else "s")

    if isinstance(sys, _FRD):
        H = np.asarray(sys.frdata)
        print(f"FrequencyResponseData: {plural(H.shape[0], 'output')}, "
              f"{plural(H.shape[1], 'input')}, {plural(H.shape[2], 'frequency point')}")
        for k, w in enumerate(sys.omega):
            print(f"omega = {w:g} rad/s")
            print(np.array2string(H[:, :, k], precision=5))
        return None
    constant = _is_constant(sys)
    ss = as_statespace(sys, "sys")
    if constant:
        print(f"Constant: {ss.noutputs}x{ss.ninputs}")
        print(np.array2string(ss.D, precision=5))
        return None
    print(f"StateSpace: {plural(ss.nstates, 'state')}, {plural(ss.ninputs, 'input')}, "
          f"{plural(ss.noutputs, 'output')} (continuous time)")
    for name, M in (("A", ss.A), ("B", ss.B), ("C", ss.C), ("D", ss.D)):
        print(f"{name} =")
        print(np.array2string(M, precision=5, max_line_width=100))
    return None


# ----------------------------------------------------------------------------
# synthesis
# ----------------------------------------------------------------------------

def _not_ported(name, value, why):
    if value is not None:
        raise ValueError(
            f"Parameter {name} = {value!r} of mu-Tools is not ported: {why} "
            f"Leave {name} out.")


def _check_ricmethd(ricmethd):
    # mu-Tools' default (2) is a real Schur decomposition with balancing,
    # which is exactly what fourdof_edu.hinf does; the eigenvector methods
    # (1, -1) and the unbalanced variant (-2) are not offered.
    if ricmethd is not None and ricmethd != 2:
        raise ValueError(
            f"Parameter ricmethd is {ricmethd!r}, but only 2 (real Schur "
            "decomposition with balancing, the mu-Tools default) is "
            "available: fourdof_edu.hinf always solves the Riccati equations "
            "that way. Leave ricmethd out or pass 2.")


#: Limits of the relative gamma tolerance that an absolute mu-Tools ``tol``
#: is mapped to: below 1e-10 the bisection would only chase rounding errors,
#: above 0.5 it would not bisect at all.
_REL_TOL_RANGE = (1e-10, 0.5)


def _relative_tol(tol, gmax):
    """mu-Tools' absolute gamma tolerance -> the library's relative one."""
    if tol is None:
        return 1e-3
    tol = as_positive_float(tol, "tol")
    if gmax is None:
        raise ValueError(
            f"Parameter tol = {tol!r} is, as in mu-Tools, an absolute "
            "tolerance on gamma, and needs gmax to be turned into the "
            "library's relative one. Give gmax too, or leave tol out "
            "(then gamma is found to a relative accuracy of 1e-3).")
    lo, hi = _REL_TOL_RANGE
    return min(max(tol / gmax, lo), hi)


def _real_number(value, name):
    value = as_float(value, name)       # the package's one check (bool refused)
    if not np.isfinite(value):
        raise ValueError(f"Parameter {name} is {value!r} but should be finite.")
    return value


def _print_iteration(res, gmin, gmax):
    low = "-" if gmin is None else f"{gmin:.4g}"
    high = "-" if gmax is None else f"{gmax:.4g}"
    print(f"Test bounds: {low} < gamma <= {high}")
    print(f"  {'gamma':>12}  {'phase':9}  p/f  reason")
    for t in res.history:
        verdict = "p" if t.feasible else "f"
        reason = "" if t.feasible else f"{t.stage}: {t.test}"
        print(f"  {t.gamma:12.6g}  {t.phase:9}  {verdict:^3}  {reason}")
    print(f"Gamma value achieved: {res.gamma:.6g}")


def hinfsyn(p, nmeas, ncon, gmin=None, gmax=None, tol=None, ricmethd=None,
            epr=None, epp=None, *, verbose=False):
    """H-infinity controller by gamma-iteration (mu-Tools ``hinfsyn``).

    ``[k, g, gfin, ax, ay, hamx, hamy] = hinfsyn(p, nmeas, ncon, gmin, gmax, tol)``
    of thesis Appendix A, as a thin call into
    :func:`fourdof_edu.hinf.hinfsyn`, which finds the smallest gamma by
    bisection, builds the central controller and verifies it (closed loop
    stable, ``||g||_inf <= gfin`` up to the tolerance) before returning.

    Parameters
    ----------
    p : control.StateSpace or control.TransferFunction
        The interconnection (generalized plant). As in mu-Tools the last
        ``nmeas`` outputs are the measurements and the last ``ncon`` inputs
        the controls.
    nmeas, ncon : int
        Numbers of measurements (controller inputs) and of controls
        (controller outputs); ``Nmeas = 3``, ``Ncon = 2`` in Appendix B.
    gmin, gmax : float, optional
        Bounds of the gamma-iteration. ``gmax`` must be achievable: mu-Tools
        then prints "Gamma max ... is too small" and returns empty matrices,
        here a ``ValueError`` says so. If the optimum lies below ``gmin``,
        the controller is designed at ``gmin`` (mu-Tools ends within
        ``tol`` of ``gmin``). ``gmin <= 0`` means no lower bound. Left out,
        the bounds are found automatically. With ``gmin == gmax`` the
        optimum at or below ``gmax`` is found (mu-Tools would design at
        ``gmax`` itself).
    tol : float, optional
        The stopping tolerance of mu-Tools. The thesis (Appendix A) and the
        mu-Tools help call it a *relative* difference between the last two
        gamma values, but the mu-Tools code stops when
        ``|gamma_tried - gamma_infeasible| < tol``: an *absolute*
        difference. It is mapped to the library's relative tolerance
        ``tol / gmax`` (kept within 1e-10 and 0.5), so that the returned
        ``gfin`` is within ``tol`` of a gamma proven infeasible, as in
        mu-Tools (unless the optimum is below ``gmin``, or the controller
        had to be designed further up to be well conditioned, which the
        ``history`` of :func:`fourdof_edu.hinf.hinfsyn` shows). It needs
        ``gmax``. Left out, the library's relative 1e-3 is used.
    ricmethd : {2}, optional
        Riccati method. Only 2, the mu-Tools default (real Schur
        decomposition with balancing), exists here.
    epr, epp : None
        mu-Tools' thresholds for "on the imaginary axis" and "positive
        semidefinite" are not ported (the library uses its own relative
        tests, recorded per gamma in ``history``); passing them raises.
    verbose : bool, optional
        Print the iteration, one line per gamma tried, like mu-Tools does
        by default.

    Returns
    -------
    k : control.StateSpace
        The central controller from the ``nmeas`` measurements to the
        ``ncon`` controls; it has as many states as ``p``.
    g : control.StateSpace
        The closed loop from the remaining inputs to the remaining outputs.
    gfin : float
        The gamma the controller was designed for.
    ax, ay : numpy.ndarray
        The stabilizing solutions X and Y of the two Riccati equations at
        ``gfin``. (mu-Tools returns them as VARYING matrices over every
        gamma tried; the verdict for every gamma is in the ``history`` of
        :func:`fourdof_edu.hinf.hinfsyn` instead.)
    hamx, hamy : numpy.ndarray
        The two Hamiltonian matrices at ``gfin``.

    Raises
    ------
    fourdof_edu.hinf.AssumptionError
        If an assumption A1 to A4 of thesis section 4.3.2 fails (the message
        names it and the usual fix). It is a ``ValueError``.
    ValueError
        If ``gmax`` is not achievable, for bad sizes or arguments.
    fourdof_edu.hinf.SynthesisError
        If no controller could be verified.

    Examples
    --------
    The unstable plant ``1/(s - 1)``, with its output and the control both
    penalised and noise on the measurement:

    >>> import control
    >>> P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
    ...                [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    >>> k, g, gfin, ax, ay, hamx, hamy = hinfsyn(P, 1, 1, 1, 10, 0.01)
    >>> k.nstates, bool(1 < gfin < 10)
    (1, True)
    >>> bool(max(spoles(g).real) < 0)
    True
    """
    _check_ricmethd(ricmethd)
    _not_ported("epr", epr, "whether a Hamiltonian eigenvalue is on the "
                "imaginary axis is decided by a relative test in "
                "fourdof_edu.hinf.")
    _not_ported("epp", epp, "whether X and Y are positive semidefinite is "
                "decided by a relative test in fourdof_edu.hinf.")
    if gmin is not None:
        gmin = _real_number(gmin, "gmin")
        gmin = gmin if gmin > 0 else None
    if gmax is not None:
        gmax = as_positive_float(gmax, "gmax")
    check_ordered(gmin, gmax)
    if gmin is not None and gmin == gmax:
        gmin = None
    rel = _relative_tol(tol, gmax)
    res = _hinf.hinfsyn(p, nmeas, ncon, gmin=gmin, gmax=gmax, tol=rel)
    if verbose:
        _print_iteration(res, gmin, gmax)
    return res.K, res.CL, res.gamma_design, res.X, res.Y, res.hamx, res.hamy


def _h2_cost(A, B, C):
    """||C (sI - A)^-1 B||_2 of a stable strictly proper system."""
    return float(_h2norm(control.StateSpace(A, B, C, np.zeros((C.shape[0], B.shape[1])))))


def h2syn(p, nmeas, ncon, ricmethd=None):
    """H2-optimal controller (mu-Tools ``h2syn``).

    ``[k, g, norms, kfi, gfi, hamx, hamy] = h2syn(p, nmeas, ncon)``, a thin
    call into :func:`fourdof_edu.hinf.h2syn` (two Riccati equations, the
    LQG controller of the weighted problem).

    Parameters
    ----------
    p : control.StateSpace or control.TransferFunction
        The interconnection, measurements and controls last. ``D11`` must
        be zero (otherwise every closed loop has an infinite H2 norm).
    nmeas, ncon : int
        Numbers of measurements and of controls.
    ricmethd : {2}, optional
        As in :func:`hinfsyn`: only the mu-Tools default exists.

    Returns
    -------
    k : control.StateSpace
        The H2-optimal controller from the measurements to the controls.
    g : control.StateSpace
        The closed loop.
    norms : numpy.ndarray
        ``[FI, OEF, DFL, FC]`` as in mu-Tools: the H2 costs of the full
        information, output estimation, disturbance feedforward and full
        control problems, with
        ``||g||_2 = sqrt(FI**2 + OEF**2) = sqrt(DFL**2 + FC**2)``
        (Zhou, Doyle and Glover, "Robust and Optimal Control", sec. 14.5).
    kfi : numpy.ndarray
        The optimal state feedback ``u = kfi x`` (full information).
    gfi : control.StateSpace
        The closed loop under that state feedback, from w to z.
    hamx, hamy : numpy.ndarray
        The Hamiltonian matrices of the control and filter Riccati
        equations, whose stable invariant subspaces are spanned by
        ``[I; X]`` and ``[I; Y]``.

    Raises
    ------
    fourdof_edu.hinf.AssumptionError
        If A1 to A4 fail or ``D11 != 0``.

    Examples
    --------
    >>> import control
    >>> # x' = x + w1 + u;  z = [x; u];  y = x + w2
    >>> P = control.ss([[1.0]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
    ...                [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    >>> k, g, norms, kfi, gfi, hamx, hamy = h2syn(P, 1, 1)
    >>> np.round(kfi, 6)                      # -(1 + sqrt(2))
    array([[-2.414214]])
    >>> fi, oef, dfl, fc = norms
    >>> bool(abs(np.hypot(fi, oef) - np.hypot(dfl, fc)) < 1e-9)
    True
    """
    _check_ricmethd(ricmethd)
    res = _hinf.h2syn(p, nmeas, ncon)
    P = as_statespace(p, "p")
    n, m, pout = P.nstates, P.ninputs, P.noutputs
    m2, p2 = int(ncon), int(nmeas)
    m1, p1 = m - m2, pout - p2
    A = P.A
    B1, B2 = P.B[:, :m1], P.B[:, m1:]
    C1, C2 = P.C[:p1], P.C[p1:]
    D12, D21 = P.D[:p1, m1:], P.D[p1:, :m1]
    X, Y = res.X, res.Y
    # The Riccati data in the caller's coordinates: R = D12'D12 and
    # Rt = D21 D21' are the control and noise "weights" of the LQG problem.
    R, Rt = D12.T @ D12, D21 @ D21.T
    F = -np.linalg.solve(R, B2.T @ X + D12.T @ C1)          # state feedback
    L = -np.linalg.solve(Rt, C2 @ Y + D21 @ B1.T).T         # observer gain
    AF, CF = A + B2 @ F, C1 + D12 @ F
    AL, BL = A + L @ C2, B1 + L @ D21
    # The four sub-costs (ZDG sec. 14.5, Theorems 14.7-14.8) in the caller's
    # scaling of u and y: S'S = R, N N' = Rt.
    S = np.linalg.cholesky(R).T
    N = np.linalg.cholesky(Rt)
    norms = np.array([_h2_cost(AF, B1, CF), _h2_cost(AL, BL, S @ F),
                      _h2_cost(AF, L @ N, CF), _h2_cost(AL, BL, C1)])
    gfi = control.StateSpace(AF, B1, CF, P.D[:p1, :m1], 0)
    # Hamiltonians of the two Riccati equations (with the cross terms).
    Ax = A - B2 @ np.linalg.solve(R, D12.T @ C1)
    Qx = C1.T @ (np.eye(p1) - D12 @ np.linalg.solve(R, D12.T)) @ C1
    hamx = np.block([[Ax, -B2 @ np.linalg.solve(R, B2.T)], [-Qx, -Ax.T]])
    Ay = A - B1 @ D21.T @ np.linalg.solve(Rt, C2)
    Qy = B1 @ (np.eye(m1) - D21.T @ np.linalg.solve(Rt, D21)) @ B1.T
    hamy = np.block([[Ay.T, -C2.T @ np.linalg.solve(Rt, C2)], [-Qy, -Ay]])
    return res.K, res.CL, norms, F, gfi, hamx, hamy
