"""mu-Tools style constructors for linear systems: ``nd2sys``, ``zp2sys``, ``daug``.

MATLAB mu-Tools (thesis Appendix A) builds every weight and plant of the
thesis with three commands:

* ``nd2sys(num, den, gain)`` -- a SISO system from numerator and denominator
  coefficients, e.g. the fault weight ``Wf = nd2sys(10, [1 .01])``;
* ``zp2sys(zeros, poles, gain)`` -- a SISO system from its zeros and poles,
  e.g. the diagnostic weight ``Wd`` of Appendix B;
* ``daug(sys1, sys2, ...)`` -- the block-diagonal augmentation of systems,
  e.g. ``Wc = daug(Wctheta, Wcphi)``.

Here they return continuous-time ``control.StateSpace`` objects.

``zp2sys`` never multiplies the factors out into polynomials. Appendix B's
``Wd`` has zeros at ``-1e-5`` and poles at ``-15``: its polynomial
coefficients span many decades, and a companion-form realisation of the
expanded polynomials loses digits. Instead the system is realised as a
cascade (series connection) of first- and second-order *real* sections, one
per real pole or complex-conjugate pole pair, each carrying at most as many
zeros as it has poles. Each section's coefficients take a few arithmetic
operations on the zeros and poles, so building the model loses no digits.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import control

from ._validate import as_statespace, as_real_vector, describe

__all__ = ["nd2sys", "zp2sys", "daug"]

#: Two complex numbers are taken as a conjugate pair when
#: ``|a - conj(b)| <= _PAIR_RTOL * max(|a|, 1)``, and a number counts as real
#: when ``|imag| <= _PAIR_RTOL * max(|a|, 1)``.
_PAIR_RTOL = 1e-8


# ----------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------

def _ss(A, B, C, D) -> control.StateSpace:
    """Continuous-time StateSpace from arrays; the shapes follow from A and D."""
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    A = np.asarray(A, dtype=float)
    n = A.shape[0] if A.size else 0
    return control.StateSpace(A.reshape(n, n),
                              np.asarray(B, dtype=float).reshape(n, m),
                              np.asarray(C, dtype=float).reshape(p, n), D, 0)


def _as_gain(gain, name: str = "gain") -> float:
    """A real, finite scalar gain, or a TypeError/ValueError naming it."""
    arr = np.asarray(gain)
    if (isinstance(gain, bool) or arr.size != 1 or arr.dtype.kind not in "iuf"):
        raise TypeError(
            f"Parameter {name} should be a real number, but got "
            f"{describe(gain)}.")
    value = float(arr.item())
    if not np.isfinite(value):
        raise ValueError(f"Parameter {name} should be finite, but got {value!r}.")
    return value


def cascade(systems, gain: float = 1.0) -> control.StateSpace:
    """Series connection: ``systems[0]`` acts first, ``systems[-1]`` last.

    Public to the package (``weights`` and ``mutools`` build on it), not
    exported. ``gain`` scales the output, after all sections (``C`` and
    ``D`` of the result).

    Written out (rather than calling ``control.series``) so that the state
    ordering is the cascade order, which makes the structure easy to see::

        A = [[A1, 0], [B2 C1, A2]],  B = [[B1], [B2 D1]],
        C = [D2 C1, C2],             D = D2 D1.
    """
    A, B, C, D = (np.zeros((0, 0)), np.zeros((0, systems[0].ninputs)),
                  np.zeros((systems[0].ninputs, 0)), np.eye(systems[0].ninputs))
    for s in systems:
        n1, n2 = A.shape[0], s.nstates
        A = np.block([[A, np.zeros((n1, n2))], [s.B @ C, s.A]])
        B = np.vstack([B, s.B @ D])
        C = np.hstack([s.D @ C, s.C])
        D = s.D @ D
    return control.StateSpace(A, B, gain * C, gain * D, 0)


# ----------------------------------------------------------------------------
# nd2sys
# ----------------------------------------------------------------------------

def nd2sys(num, den, gain=1.0) -> control.StateSpace:
    """SISO system from numerator and denominator coefficients (mu-Tools ``nd2sys``).

    Returns ``gain * num(s) / den(s)`` as a continuous-time state-space
    model in controllable canonical form.

    Parameters
    ----------
    num, den : float or sequence of float
        Polynomial coefficients, highest power of ``s`` first, as in MATLAB:
        ``[1, 0.01]`` is ``s + 0.01``. A scalar is a constant polynomial.
        Leading zeros are ignored (``[0, 1, 2]`` is ``s + 2``).
    gain : float, optional
        Factor multiplying the transfer function (default 1).

    Returns
    -------
    control.StateSpace
        A 1-input, 1-output continuous-time system with ``deg den`` states
        (no states for a constant).

    Raises
    ------
    ValueError
        If the denominator is zero, the transfer function is improper
        (``deg num > deg den``), or a coefficient is not finite.

    Examples
    --------
    The fault weight of thesis Appendix B, ``Wf = nd2sys(10, [1 .01])``,
    is 10/(s + 0.01), with DC gain 1000:

    >>> Wf = nd2sys(10, [1, .01])
    >>> round(float(Wf(0).real), 6)
    1000.0
    >>> nd2sys([1000, 1], [1, 1000], 0.0005).nstates
    1
    """
    num = np.trim_zeros(as_real_vector(num, "num"), "f")
    den = np.trim_zeros(as_real_vector(den, "den"), "f")
    gain = _as_gain(gain)
    if den.size == 0:
        raise ValueError(
            "Parameter den is zero (all coefficients are 0): a transfer "
            "function needs a nonzero denominator, e.g. den=[1, 1] for s + 1.")
    if num.size == 0:
        # The zero transfer function: no dynamics are needed to realise it.
        return _ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[0.0]])
    if num.size > den.size:
        raise ValueError(
            f"nd2sys: the transfer function is improper: numerator degree "
            f"{num.size - 1} > denominator degree {den.size - 1} "
            f"(num={num.tolist()}, den={den.tolist()}). A state-space model "
            "exists only for proper transfer functions; add poles far above "
            "the frequencies of interest, e.g. s -> s/(1e-3 s + 1).")
    # Make den monic and num as long as den: den = s^n + a_{n-1} s^{n-1} + ...
    num = np.concatenate([np.zeros(den.size - num.size), num]) * gain / den[0]
    den = den / den[0]
    n = den.size - 1
    d = num[0]
    if n == 0:
        return _ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[d]])
    # Strictly proper remainder: num(s)/den(s) = d + r(s)/den(s).
    r = num[1:] - d * den[1:]
    # Controllable canonical form, states x1 = y/den, x2 = s x1, ...
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[:0:-1]
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    C = r[::-1].reshape(1, n)
    return _ss(A, B, C, [[d]])


# ----------------------------------------------------------------------------
# zp2sys
# ----------------------------------------------------------------------------

def _split_conjugates(values: np.ndarray, name: str):
    """Split ``values`` into real numbers and complex pairs (one per pair).

    Returns ``(reals, pairs)`` where ``pairs`` holds the member with positive
    imaginary part of each pair, made exactly conjugate (the mean of the two
    given members). Raises ``ValueError`` naming an unpaired value.
    """
    scale = np.maximum(np.abs(values), 1.0)
    is_real = np.abs(values.imag) <= _PAIR_RTOL * scale
    reals = np.sort(values[is_real].real)
    upper = [v for v in values[~is_real] if v.imag > 0]
    lower = [v for v in values[~is_real] if v.imag < 0]
    pairs = []
    for v in sorted(map(complex, upper), key=lambda z: (z.real, z.imag)):
        if lower:
            dist = [abs(w - np.conj(v)) for w in lower]
            k = int(np.argmin(dist))
        if not lower or dist[k] > _PAIR_RTOL * max(abs(v), 1.0):
            raise ValueError(
                f"Parameter {name}: the complex value {v!r} has no complex "
                f"conjugate partner ({v.conjugate()!r} is missing). A real "
                "system has its complex zeros and poles in conjugate pairs; "
                f"add {v.conjugate()!r} to {name}.")
        w = lower.pop(k)
        pairs.append(complex((v.real + w.real) / 2, (v.imag - w.imag) / 2))
    if lower:
        v = complex(lower[0])
        raise ValueError(
            f"Parameter {name}: the complex value {v!r} has no complex "
            f"conjugate partner ({v.conjugate()!r} is missing). A real system "
            "has its complex zeros and poles in conjugate pairs; add "
            f"{v.conjugate()!r} to {name}.")
    return reals, pairs


def _section(zeros_real, zero_pair, poles_real, pole_pair) -> control.StateSpace:
    """One real section prod(s - z) / prod(s - p) of order 1 or 2 (monic).

    Zeros: up to as many as poles, given as real numbers and/or one complex
    pair (member with positive imaginary part). Poles: one real, two real, or
    one complex pair.
    """
    # Numerator coefficients [b2, b1, b0] of b2 s^2 + b1 s + b0.
    if zero_pair is not None:
        b = np.array([1.0, -2.0 * zero_pair.real, abs(zero_pair) ** 2])
    elif len(zeros_real) == 2:
        z1, z2 = zeros_real
        b = np.array([1.0, -(z1 + z2), z1 * z2])
    elif len(zeros_real) == 1:
        b = np.array([0.0, 1.0, -zeros_real[0]])
    else:
        b = np.array([0.0, 0.0, 1.0])

    if pole_pair is None and len(poles_real) == 1:
        p = poles_real[0]
        # (b1 s + b0)/(s - p) = b1 + (b0 + b1 p)/(s - p)
        return _ss([[p]], [[1.0]], [[b[2] + b[1] * p]], [[b[1]]])

    if pole_pair is not None:
        sigma, omega = pole_pair.real, pole_pair.imag
        # Real modal form: A = [[sigma, omega], [-omega, sigma]], B = [0, 1]^T,
        # so (sI - A)^{-1} B = [omega, s - sigma]^T / den(s).
        A = np.array([[sigma, omega], [-omega, sigma]])
        a1, a0 = -2.0 * sigma, sigma ** 2 + omega ** 2
        r1, r0 = b[1] - b[0] * a1, b[2] - b[0] * a0
        C = np.array([[(r0 + r1 * sigma) / omega, r1]])
    else:
        p1, p2 = poles_real
        # Two first-order lags in series: x1 = u/(s - p1), x2 = x1/(s - p2),
        # so (sI - A)^{-1} B = [s - p2, 1]^T / den(s). Works for p1 = p2.
        A = np.array([[p1, 0.0], [1.0, p2]])
        a1, a0 = -(p1 + p2), p1 * p2
        r1, r0 = b[1] - b[0] * a1, b[2] - b[0] * a0
        C = np.array([[r1, r0 + r1 * p2]])
    B = np.array([[0.0], [1.0]]) if pole_pair is not None else np.array([[1.0], [0.0]])
    return _ss(A, B, C, [[b[0]]])


def _take_nearest(pool: list, target: complex) -> complex:
    k = int(np.argmin([abs(x - target) for x in pool]))
    return pool.pop(k)


def zp2sys(zeros, poles, gain=1.0) -> control.StateSpace:
    """SISO system from its zeros and poles (mu-Tools ``zp2sys``).

    Returns ``gain * prod(s - z_i) / prod(s - p_j)``: the gain multiplies the
    *monic* form, so ``zp2sys([-1], [-10], 6000)`` is 6000 (s + 1)/(s + 10),
    whose DC gain is 600.

    The system is realised as a cascade of real first-order sections (one
    per real pole) and second-order sections (one per complex pole pair, or
    a pair of real poles when a complex zero pair needs two poles). A
    complex zero pair goes with the nearest complex pole pair (or, when none
    is left, the two nearest real poles); a real zero goes with the nearest
    real pole (or, when none is left, shares a complex pole pair). The
    polynomials are never expanded, which keeps weights such as the thesis'
    ``Wd`` (zeros at 1e-5, poles at 15) accurate over all decades.

    Parameters
    ----------
    zeros, poles : sequence of complex
        Zeros and poles; may be empty. Complex values must come in conjugate
        pairs, so that the system is real: ``a`` and ``b`` are a pair when
        ``|a - conj(b)| <= 1e-8 * max(|a|, 1)`` (the pair is then made
        exactly conjugate), and a value whose imaginary part is below that
        tolerance is taken as real.
    gain : float, optional
        Factor multiplying the monic form (default 1).

    Returns
    -------
    control.StateSpace
        A 1-input, 1-output continuous-time system with ``len(poles)`` states.

    Raises
    ------
    ValueError
        If there are more zeros than poles (improper), a complex value has no
        conjugate partner, or a value is not finite.

    Examples
    --------
    >>> G = zp2sys([-1], [-10], 6000)
    >>> round(float(G(0).real), 9)
    600.0

    The diagnostic weight of thesis Appendix B, a band pass filter:

    >>> Wd = zp2sys([-0.08+.03j, -.08-.03j, -.00001],
    ...             [-14, -15, -15, -1, -1, -1], 6000)
    >>> Wd.nstates
    6
    """
    zeros = as_real_vector(zeros, "zeros", allow_complex=True)
    poles = as_real_vector(poles, "poles", allow_complex=True)
    gain = _as_gain(gain)
    if zeros.size > poles.size:
        raise ValueError(
            f"zp2sys: the transfer function is improper: {zeros.size} zeros "
            f"but only {poles.size} poles. A state-space model exists only "
            "for proper transfer functions (at most as many zeros as poles); "
            "add poles far above the frequencies of interest.")
    zr, zc = _split_conjugates(zeros, "zeros")
    pr, pc = _split_conjugates(poles, "poles")
    zr, zc, pr, pc = list(zr), list(zc), list(pr), list(pc)
    if not poles.size:
        return _ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[gain]])

    sections = []
    # 1. Complex zero pairs need two poles: a complex pole pair if any is
    #    left, else the two nearest real poles (enough exist, because there
    #    are at least as many poles as zeros).
    for z in sorted(zc, key=abs):
        if pc:
            sections.append(_section([], z, [], _take_nearest(pc, z)))
        else:
            p1 = _take_nearest(pr, z)
            p2 = _take_nearest(pr, z)
            sections.append(_section([], z, [p1, p2], None))
    # 2. Real zeros go with the nearest real pole, else share a complex pole
    #    pair (two zeros at most per pair).
    zr_left = []
    for z in sorted(zr, key=abs):
        if pr:
            sections.append(_section([z], None, [_take_nearest(pr, z)], None))
        else:
            zr_left.append(z)
    while zr_left:
        p = _take_nearest(pc, zr_left[0])
        take, zr_left = zr_left[:2], zr_left[2:]
        sections.append(_section(take, None, [], p))
    # 3. Poles without zeros.
    sections += [_section([], None, [], p) for p in pc]
    sections += [_section([], None, [p], None) for p in pr]

    # The gain scales the output, after all sections.
    return cascade(sections, gain)


# ----------------------------------------------------------------------------
# daug
# ----------------------------------------------------------------------------

def daug(*systems) -> control.StateSpace:
    """Block-diagonal augmentation of systems (mu-Tools ``daug``).

    ``daug(G1, G2, ..., GN)`` maps ``[u1; u2; ...; uN]`` to
    ``[G1 u1; G2 u2; ...; GN uN]``: its transfer matrix is
    ``diag(G1, G2, ..., GN)`` and its states are those of ``G1``, then
    ``G2``, and so on (thesis Appendix A, Figure 36).

    Parameters
    ----------
    *systems : StateSpace, TransferFunction, float or array_like
        At least one system. Numbers and 1-D/2-D arrays are static gains
        (a number is 1x1, a 1-D array is a row); transfer functions are
        realised (exactly, not minimally).

    Returns
    -------
    control.StateSpace
        Continuous-time system with ``sum(G.ninputs)`` inputs,
        ``sum(G.noutputs)`` outputs and ``sum(G.nstates)`` states.

    Examples
    --------
    The control weight of thesis Appendix B:

    >>> Wc = daug(nd2sys(50, [100, 1]), nd2sys(1, [100, 1]))
    >>> Wc.noutputs, Wc.ninputs, Wc.nstates
    (2, 2, 2)
    >>> daug(0.1, np.eye(2)).D
    array([[0.1, 0. , 0. ],
           [0. , 1. , 0. ],
           [0. , 0. , 1. ]])
    """
    if not systems:
        raise ValueError(
            "daug needs at least one system, e.g. daug(W1, W2) or daug(0.1, W).")
    parts = [as_statespace(s, f"systems[{k}] (argument {k + 1} of daug)")
             for k, s in enumerate(systems)]
    A = scipy.linalg.block_diag(*[s.A for s in parts])
    B = scipy.linalg.block_diag(*[s.B for s in parts])
    C = scipy.linalg.block_diag(*[s.C for s in parts])
    D = scipy.linalg.block_diag(*[s.D for s in parts])
    n = sum(s.nstates for s in parts)
    p = sum(s.noutputs for s in parts)
    m = sum(s.ninputs for s in parts)
    # block_diag of empty blocks can collapse a dimension: reshape explicitly.
    return control.StateSpace(np.reshape(A, (n, n)), np.reshape(B, (n, m)),
                              np.reshape(C, (p, n)), np.reshape(D, (p, m)), 0)
