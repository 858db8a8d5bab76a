"""Input checking shared by every module.

Every public function of the library passes its arguments through these
helpers first, so that a wrong argument fails at once with a message that
names the argument, says what was expected, what was given and what to do,
instead of a traceback from deep inside numpy or python-control.
"""

from __future__ import annotations

import numbers

import numpy as np
import control

__all__ = ["as_statespace", "as_real_vector", "as_positive_float", "describe"]


def describe(value) -> str:
    """Short description of a value for an error message."""
    if isinstance(value, control.StateSpace):
        return (f"a StateSpace with {value.nstates} states, "
                f"{value.ninputs} inputs and {value.noutputs} outputs")
    if isinstance(value, control.TransferFunction):
        return (f"a TransferFunction with {value.ninputs} inputs and "
                f"{value.noutputs} outputs")
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _static(D) -> control.StateSpace:
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    return control.StateSpace(np.zeros((0, 0)), np.zeros((0, m)),
                              np.zeros((p, 0)), D)


def _cancel_common_roots(num, den, rtol=1e-9):
    """Remove zero/pole pairs that coincide to ``rtol`` (e.g. s/s from ss2tf).

    The tolerance is tight on purpose: a weight may place a zero close to a
    pole deliberately, and only factors that are really common are removed.
    """
    if num.size < 2 or den.size < 2:
        return num, den
    zeros = list(np.roots(num))
    poles = list(np.roots(den))
    kept = []
    for z in zeros:
        match = [k for k, p in enumerate(poles)
                 if abs(z - p) <= rtol * max(1.0, abs(z))]
        if match:
            poles.pop(match[0])
        else:
            kept.append(z)
    if len(kept) == len(zeros):
        return num, den
    gain = num[0] / den[0]
    return (np.atleast_1d(gain * np.real(np.poly(kept))),
            np.atleast_1d(np.real(np.poly(poles))))


def _realise_tf(sys: control.TransferFunction) -> control.StateSpace:
    """State-space realisation of a (MIMO) transfer function without slycot.

    Each entry is realised on its own (scipy's controllable canonical form)
    and the entries are stacked: the realisation is not minimal for MIMO
    systems, but it is exact, which is what a weight or a plant needs here.
    """
    import scipy.signal

    p, m = sys.noutputs, sys.ninputs
    blocks_A, blocks_B, blocks_C = [], [], []
    D = np.zeros((p, m))
    for i in range(p):
        for j in range(m):
            num = np.atleast_1d(np.asarray(sys.num[i][j], dtype=float))
            den = np.atleast_1d(np.asarray(sys.den[i][j], dtype=float))
            num = np.trim_zeros(num, "f")
            if num.size == 0:
                continue
            den = np.trim_zeros(den, "f")
            if num.size > den.size:
                raise ValueError(
                    f"entry ({i}, {j}) of the transfer function is improper "
                    f"(numerator degree {num.size - 1} > denominator degree "
                    f"{den.size - 1}); a state-space model needs a proper "
                    "transfer function: add far-away poles to make it proper")
            num, den = _cancel_common_roots(num, den)
            if den.size == 1:
                # a constant entry is pure feedthrough: no state for it
                D[i, j] = num[-1] / den[0] if num.size == 1 else 0.0
                continue
            a, b, c, d = scipy.signal.tf2ss(num, den)
            D[i, j] = d.item() if d.size else 0.0
            n = a.shape[0]
            blocks_A.append(a)
            bb = np.zeros((n, m))
            bb[:, j] = b[:, 0]
            cc = np.zeros((p, n))
            cc[i, :] = c[0, :]
            blocks_B.append(bb)
            blocks_C.append(cc)
    if not blocks_A:
        return _static(D)
    import scipy.linalg
    A = scipy.linalg.block_diag(*blocks_A)
    B = np.vstack(blocks_B)
    C = np.hstack(blocks_C)
    return control.StateSpace(A, B, C, D)


def as_statespace(sys, name: str = "sys", *, allow_static: bool = True,
                  allow_discrete: bool = False) -> control.StateSpace:
    """Return ``sys`` as a continuous-time ``control.StateSpace``.

    Accepts StateSpace and TransferFunction objects and, when
    ``allow_static`` is true, numbers and 1-D/2-D arrays (static gains).
    Raises a ``TypeError`` or ``ValueError`` that names the argument.
    """
    if isinstance(sys, control.StateSpace):
        ss = sys
    elif isinstance(sys, control.TransferFunction):
        try:
            ss = _realise_tf(sys)
        except ValueError as err:
            raise ValueError(f"Parameter {name}: {err}") from None
        if not sys.isctime(strict=False):
            ss = control.StateSpace(ss.A, ss.B, ss.C, ss.D, sys.dt)
    elif isinstance(sys, (numbers.Number, np.ndarray, list, tuple)) and allow_static:
        raw = np.asarray(sys) if not isinstance(sys, numbers.Number) else np.asarray([sys])
        if np.iscomplexobj(raw) and np.any(np.imag(raw) != 0):
            # casting to float would silently drop the imaginary part
            raise TypeError(
                f"Parameter {name} has complex entries, but a static gain must be "
                "real (the systems here are real-rational); pass the real system "
                "it comes from, or its real part explicitly if that is what you mean.")
        try:
            D = np.asarray(np.real(np.asarray(sys)) if np.iscomplexobj(raw) else sys, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(
                f"Parameter {name} should be a system or a real constant, but "
                f"got {describe(sys)}; its entries could not be read as real "
                "numbers.") from None
        if D.ndim > 2:
            raise ValueError(
                f"Parameter {name} has shape {D.shape} but a static system must "
                "be a scalar, a vector or a matrix (at most 2-D).")
        if not np.all(np.isfinite(D)):
            raise ValueError(
                f"Parameter {name} contains NaN or infinite entries: a static "
                "gain must be finite.")
        return _static(D)
    else:
        allowed = "a control.StateSpace or control.TransferFunction"
        if allow_static:
            allowed += ", a number or a numpy array (a static gain)"
        raise TypeError(
            f"Parameter {name} should be {allowed}, but got {describe(sys)}. "
            "Build a system with control.ss(A, B, C, D), control.tf(num, den) "
            "or fourdof_edu.nd2sys(num, den).")
    if ss.nstates and not allow_discrete and not ss.isctime(strict=False):
        if ss.dt is True:
            # dt=True is python-control's "sampled, period unknown": no period
            # means neither d2c nor a sampled simulation can be done with it.
            raise ValueError(
                f"Parameter {name} is a discrete-time system with an "
                "unspecified sampling period (dt=True), but a continuous-time "
                "system is expected here. Give the sampling period as a number "
                "(control.ss(A, B, C, D, 0.01)); a sampled controller goes to "
                "simulate() directly, as a StateSpace with a numeric dt, not "
                "wrapped in FourDOF.")
        raise ValueError(
            f"Parameter {name} is a discrete-time system (dt={ss.dt}) but a "
            "continuous-time system is expected here; convert it with "
            "control.d2c or build the continuous model (a sampled controller "
            "goes to simulate() directly as a StateSpace).")
    for part, mat in (("A", ss.A), ("B", ss.B), ("C", ss.C), ("D", ss.D)):
        if not np.all(np.isfinite(mat)):
            raise ValueError(
                f"Parameter {name} has NaN or infinite entries in its {part} "
                "matrix; check how the system was built.")
    return ss


def as_real_vector(values, name: str, *, allow_empty: bool = True,
                   allow_complex: bool = False) -> np.ndarray:
    """Return ``values`` as a 1-D float (or complex) array, or raise."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=complex if allow_complex else float))
    except (TypeError, ValueError):
        kind = "complex" if allow_complex else "real"
        raise TypeError(
            f"Parameter {name} should be a sequence of {kind} numbers, but got "
            f"{describe(values)}.") from None
    if arr.ndim != 1:
        raise ValueError(
            f"Parameter {name} has shape {arr.shape} but should be a 1-D "
            "sequence of numbers.")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"Parameter {name} is empty but needs at least one entry.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Parameter {name} contains NaN or infinite entries.")
    return arr


def as_positive_float(value, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float > 0 (or >= 0), or raise."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TypeError(
            f"Parameter {name} should be a real number, but got "
            f"{describe(value)}.") from None
    if not np.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"Parameter {name} should be finite and {bound}, but got {x!r}.")
    return x
