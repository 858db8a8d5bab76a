"""Input checking and the shared building blocks (layer 1 of ARCHITECTURE.md).

Every public function of the library passes its arguments through these
helpers first, so that a wrong argument fails at once with a message that
names the argument, says what was expected, what was given and what to do,
instead of a traceback from deep inside numpy or python-control. The same
mistake is therefore rejected in the same words everywhere.

Besides the checks, this module holds the few numerical building blocks that
every layer above needs, so that each exists exactly once:

* :data:`STAB_TOL`, :func:`unstable_poles` and :func:`unstable_of` -- the
  one stability test (of a system's A, or of poles at hand);
* :func:`freqresp` (and :class:`ExactResponse` behind it) -- the one
  frequency-response evaluator, ``(N, p, m)`` arrays, ``inf`` at a pole;
* :func:`lower_lft` and :func:`check_well_posed` -- the one lower LFT
  (python-control's ``StateSpace.lft`` after our well-posedness test);
* :func:`check_count` -- the one check of a count (signals, an order, a
  number of iterations);
* :func:`check_partition` -- the one check of ``nmeas``/``ncon`` against a
  generalized plant;
* :func:`check_frequencies` -- the one check of a frequency grid;
* :func:`as_float` -- the one conversion of a real number (``bool`` refused);
* :func:`check_blk` (and :class:`Block`) -- the one parser of a mu-Tools
  block structure;
* :func:`indexed_labels` and :func:`unique_labels` -- the one label helper;
* :func:`as_matrix` -- the one check of a constant matrix;
* :func:`balance_states` -- the diagonal state scaling done before any
  eigenvalue or Schur computation.

These names have no leading underscore: they are public to the package
(other modules import them) but not exported from ``fourdof_edu``.
"""

from __future__ import annotations

import numbers
import operator

import numpy as np
import scipy.linalg
import scipy.linalg.lapack
import scipy.signal
import control

__all__ = ["as_statespace", "as_real_vector", "as_float", "as_positive_float",
           "as_matrix",
           "describe", "check_count", "indexed_labels", "unique_labels",
           "STAB_TOL", "unstable_poles", "unstable_of", "freqresp", "ExactResponse",
           "largest_singular_values", "balance_states", "lower_lft",
           "check_well_posed", "WellPosednessError", "WELL_POSED_TOL",
           "check_partition", "check_frequencies", "check_blk", "Block",
           "check_choice", "format_poles", "check_stable_weight",
           "check_ordered"]

#: A pole ``p`` of a continuous-time system is stable when
#: ``Re(p) < -STAB_TOL * max(1, |p|)``, of a discrete-time one when
#: ``|p| < 1 - STAB_TOL``. The margin is relative, because an eigenvalue of
#: size ``|p|`` carries a rounding error of order ``eps * |p|``; a pole closer
#: to the boundary than that is not called stable.
STAB_TOL = 1e-10

#: A loop ``I - D1 D2`` counts as singular (not well posed) when its smallest
#: singular value is below ``WELL_POSED_TOL * (1 + ||D1 D2||)``: the closed
#: loop would have gains of order 1e12 or more (sysic's algebraic-loop test
#: uses the same bound).
WELL_POSED_TOL = 1e-12

# G(jw) at N frequencies by batched dense solves while N * n is below this,
# otherwise through a Schur form of A computed once (crossover measured).
_DENSE_MAX_WORK = 1500
# The Schur path is used only while it agrees with direct solves to this
# relative accuracy at a few probe frequencies (ExactResponse._schur_agrees).
_SCHUR_RTOL = 1e-8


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
    elif (allow_static and isinstance(sys, (numbers.Number, np.ndarray, list, tuple))
          and not isinstance(sys, (bool, np.bool_))):
        # a static gain: the one check of a constant matrix (real here: the
        # systems of the package are real-rational)
        return _static(as_matrix(sys, name, allow_complex=False))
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


def as_float(value, name: str) -> float:
    """Return ``value`` as a float (NaN and inf pass: the caller checks the range).

    ``bool`` is refused (``True`` is not a tolerance or a gain, and
    ``float(True)`` would silently be 1.0), and so is a string
    (``float("1e-3")`` would parse it).
    """
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise TypeError(
            f"Parameter {name} should be a real number, but got "
            f"{describe(value)}.")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TypeError(
            f"Parameter {name} should be a real number, but got "
            f"{describe(value)}.") from None


def as_positive_float(value, name: str, *, allow_zero: bool = False,
                      below: float | None = None, hint: str = "") -> float:
    """Return ``value`` as a float > 0 (or >= 0, and < ``below``), or raise.

    The one wording for a tolerance or a gain out of its range:
    ``ValueError`` "Parameter tol should be finite and > 0, but got -1."
    (with ``below=1``: "... finite, >= 0 and < 1, ..."), followed by
    ``hint`` (a full sentence saying what the argument is or what to use;
    may be empty). The value is shown as given (``0`` for ``0``, a numpy
    scalar as its Python number); a bool or a string is refused by
    :func:`as_float`.
    """
    x = as_float(value, name)
    if (not np.isfinite(x) or x < 0 or (x == 0 and not allow_zero)
            or (below is not None and x >= below)):
        bound = ">= 0" if allow_zero else "> 0"
        bound = (f"finite, {bound} and < {below:g}" if below is not None
                 else f"finite and {bound}")
        given = value.item() if isinstance(value, np.generic) else value
        shown = repr(given) if isinstance(given, (int, float)) else repr(x)
        extra = f" {hint}" if hint else ""
        raise ValueError(f"Parameter {name} should be {bound}, but got {shown}.{extra}")
    return x


def as_matrix(value, name: str, *, allow_complex: bool = True,
              shape=None) -> np.ndarray:
    """Return a number or 1-D/2-D array as a finite 2-D float (or complex) matrix.

    A 1-D array is a row, as in MATLAB. ``shape`` (a pair, ``None`` for any
    size in that dimension) is checked when given. Raises a ``TypeError`` or
    ``ValueError`` that names the argument.
    """
    if isinstance(value, bool) or not isinstance(
            value, (numbers.Number, np.ndarray, list, tuple)):
        raise TypeError(
            f"Parameter {name} should be a number or a matrix (a numpy array "
            f"or nested lists), but got {describe(value)}.")
    try:
        arr = np.asarray(value)
        if arr.dtype.kind not in "biufc":
            raise TypeError
    except (TypeError, ValueError):
        raise TypeError(f"Parameter {name} should hold numbers, but got "
                        f"{describe(value)}.") from None
    if arr.dtype.kind == "c" and not allow_complex:
        if np.any(arr.imag != 0):
            raise TypeError(
                f"Parameter {name} has complex entries, but a real matrix is "
                "expected here; pass its real part explicitly if that is what "
                "you mean.")
        arr = arr.real
    arr = arr.astype(complex if arr.dtype.kind == "c" else float)
    if arr.ndim > 2:
        raise ValueError(f"Parameter {name} has shape {arr.shape} but a constant "
                         "must be a scalar, a vector or a matrix (at most 2-D).")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Parameter {name} contains NaN or infinite entries.")
    arr = np.atleast_2d(arr)
    if shape is not None:
        want = tuple("any" if k is None else k for k in shape)
        if any(k is not None and k != got for k, got in zip(shape, arr.shape)):
            raise ValueError(
                f"Parameter {name} has shape {arr.shape} but should have shape "
                f"({want[0]}, {want[1]}).")
    return arr


def check_choice(value, name: str, choices, what: str = ""):
    """Return ``value`` if it is one of the option strings ``choices``.

    The one wording for an unknown option (``method=``, ``kind=``, ...):
    ``ValueError`` "Parameter method is 'x' but should be one of 'bs',
    'sqrt' (WHAT)." and, for a non-string, ``TypeError`` "Parameter method
    should be one of 'bs', 'sqrt' (WHAT), but got int 3.". ``what`` (may be
    empty) says what the option chooses.
    """
    choices = tuple(choices)
    listed = ", ".join(repr(c) for c in choices)
    want = f"one of {listed}" if len(choices) > 1 else listed
    tail = f" ({what})" if what else ""
    if not isinstance(value, str):
        raise TypeError(f"Parameter {name} should be {want}{tail}, but got "
                        f"{describe(value)}.")
    if value not in choices:
        raise ValueError(f"Parameter {name} is {value!r} but should be "
                         f"{want}{tail}.")
    return value


def check_ordered(low, high, names=("gmin", "gmax"),
                  what: str = "the bounds of the gamma search") -> None:
    """Refuse ``low > high`` (both already checked numbers, or None).

    The one sentence: "Parameters gmin = 2.0 and gmax = 1.0 (WHAT): gmin
    should not be greater than gmax; swap them." Equal bounds pass.
    """
    if low is not None and high is not None and low > high:
        a, b = names
        raise ValueError(f"Parameters {a} = {low!r} and {b} = {high!r} ({what}): "
                         f"{a} should not be greater than {b}; swap them.")


def format_poles(poles, digits: int = 6) -> str:
    """Poles as text for a message: real ones as ``-1.5``, complex ``-1.5+2j``.

    The one pole formatter of every "has unstable poles ..." message;
    ``digits`` significant digits, entries joined by ", ".
    """
    out = []
    for p in np.atleast_1d(np.asarray(poles, dtype=complex)).ravel():
        re, im = float(p.real), float(p.imag)
        if im == 0:
            out.append(f"{re:.{digits}g}")
        else:
            out.append(f"{re:.{digits}g}{im:+.{digits}g}j")
    return ", ".join(out)


# ----------------------------------------------------------------------------
# counts and labels
# ----------------------------------------------------------------------------

def check_count(value, name: str, what: str, *, low: int = 1, high=None,
                hint: str = "") -> int:
    """Return ``value`` as an int in ``[low, high]`` (a number of signals, ...).

    Parameters
    ----------
    value : int
        The count to check (``bool`` is refused: ``True`` is not a count).
    name : str
        The argument's name, as the caller's signature spells it.
    what : str
        What the number counts, e.g. ``"the measurements, the last outputs
        of P"``; it goes into the message.
    low, high : int, optional
        The allowed range (``high=None``: no upper bound).
    hint : str, optional
        A sentence added to a range error: why the range is what it is and
        what to do.

    Raises
    ------
    TypeError
        If ``value`` is not an integer.
    ValueError
        If it lies outside ``[low, high]``; when the range is empty
        (``high < low``, e.g. a plant with one output has no room for both a
        measurement and an error signal) the message says that no value can
        work instead of "between 1 and 0".
    """
    if isinstance(value, bool):
        n = None
    else:
        try:
            n = operator.index(value)
        except TypeError:
            n = None
    if n is None:
        use = ""
        if (isinstance(value, numbers.Real) and not isinstance(value, bool)
                and np.isfinite(value) and float(value).is_integer()):
            use = f"; use {name}={int(value)}"
        raise TypeError(f"Parameter {name} should be an integer ({what}), but "
                        f"got {describe(value)}{use}.")
    extra = f" {hint}" if hint else ""
    if high is not None and high < low:
        raise ValueError(
            f"Parameter {name} is {n}, but no value can work here: {what} "
            f"must be at least {low} and at most {high}.{extra}")
    if n < low or (high is not None and n > high):
        if high is None:
            bound = f"at least {low}"
        elif high == low:
            bound = f"exactly {low}"
        else:
            bound = f"between {low} and {high}"
        raise ValueError(f"Parameter {name} is {n} but should be {bound} "
                         f"({what}).{extra}")
    return int(n)


def check_partition(P, nmeas, ncon, *, names=("nmeas", "ncon"),
                    pname: str = "P") -> tuple[int, int]:
    """Return ``(nmeas, ncon)`` checked against the generalized plant ``P``.

    The one check of how a generalized plant is split: the measurements
    ``y`` are the last ``nmeas`` outputs and the controls ``u`` the last
    ``ncon`` inputs (mu-Tools' order), and at least one output ``z`` and
    one input ``w`` must remain, so ``0 < nmeas < P.noutputs`` and
    ``0 < ncon < P.ninputs``. Both are checked by :func:`check_count`
    (``bool`` and ``1.0`` are refused), so every function that takes a
    plant and its partition rejects the same mistake in the same words.

    Parameters
    ----------
    P : StateSpace, TransferFunction or array_like
        The plant (anything with ``noutputs``/``ninputs``, or a matrix whose
        shape is outputs x inputs).
    nmeas, ncon : int
        The numbers of measurements and controls.
    names : pair of str, optional
        The caller's names of the two counts.
    pname : str, optional
        The caller's name of the plant.

    Raises
    ------
    TypeError
        If a count is not an integer.
    ValueError
        If a count is out of range; the message gives the plant's outputs
        and inputs and what to do.
    """
    if hasattr(P, "noutputs"):
        p, m = P.noutputs, P.ninputs
    else:
        p, m = np.shape(np.atleast_2d(P))[:2]
    shape = f"{pname} has {p} outputs and {m} inputs"
    counts = []
    for value, name, total, side, what, rest, order in (
            (nmeas, names[0], p, "outputs", "measurements", "output z", "[z; y]"),
            (ncon, names[1], m, "inputs", "controls", "input w", "[w; u]")):
        counts.append(check_count(
            value, name, f"the {what} {order[-2]}, the last {name} {side} of "
            f"{pname}", high=total - 1,
            hint=f"{shape}, and at least one {rest} must remain: correct "
            f"{name}, or order the {side} of {pname} as {order} (mu-Tools "
            f"puts the {what} last)."))
    return counts[0], counts[1]


def _first(mask):
    """(index of the first true entry, number of true entries) of a mask."""
    bad = np.flatnonzero(mask)
    return (int(bad[0]) if bad.size else None), int(bad.size)


def _of(bad: int, total: int) -> str:
    """'1 of its 5 entries is' / '2 of its 5 entries are' (for a message)."""
    return f"{bad} of its {total} {'entry' if total == 1 else 'entries'} " + (
        "is" if bad == 1 else "are")


def check_frequencies(omega, name: str = "omega", *, allow_zero: bool = True,
                      increasing: bool = False) -> np.ndarray:
    """Return a frequency grid (rad/s) as a 1-D float array, or raise.

    The one check of a frequency argument: a nonempty 1-D sequence of
    finite, real, nonnegative numbers (positive when ``allow_zero`` is
    false, e.g. for a fit on a logarithmic axis), strictly increasing when
    ``increasing`` is true. Messages print plain numbers (``-1.0``, never
    ``np.float64(-1.0)``) and name the first offending entry.

    Parameters
    ----------
    omega : array_like of float
        The frequencies.
    name : str, optional
        The caller's name of the argument.
    allow_zero : bool, optional
        Whether 0 rad/s is allowed (default True).
    increasing : bool, optional
        Whether the grid must be strictly increasing (default False: any
        order, repeats allowed).

    Raises
    ------
    TypeError
        If ``omega`` is not a sequence of real numbers.
    ValueError
        If it is empty, not 1-D, not finite, negative (or zero), or not
        increasing when that is asked for.
    """
    if (omega is None or isinstance(omega, (bool, np.bool_, str, bytes))
            or np.iscomplexobj(omega)
            or (isinstance(omega, np.ndarray) and omega.dtype.kind not in "biuf")):
        # None and object arrays: np.asarray(None, dtype=float) would be nan
        raise TypeError(
            f"Parameter {name} should be a sequence of real frequencies "
            f"(rad/s), but got {describe(omega)}.")
    try:
        w = np.atleast_1d(np.asarray(omega, dtype=float))
    except (TypeError, ValueError):
        raise TypeError(
            f"Parameter {name} should be a sequence of real frequencies "
            f"(rad/s), but got {describe(omega)}.") from None
    if w.ndim != 1:
        raise ValueError(
            f"Parameter {name} has shape {w.shape} but should be a 1-D "
            "sequence of frequencies (rad/s), e.g. np.logspace(-2, 2, 61).")
    if w.size == 0:
        raise ValueError(
            f"Parameter {name} is empty but needs at least one frequency "
            "(rad/s), e.g. np.logspace(-2, 2, 61).")
    k, count = _first(~np.isfinite(w))
    if count:
        raise ValueError(
            f"Parameter {name} should hold finite frequencies (rad/s), but "
            f"{name}[{k}] = {float(w[k])!r} ({_of(count, w.size)} NaN or "
            "infinite): drop them, or use e.g. np.logspace(-2, 2, 61).")
    k, count = _first(w < 0)
    if count:
        raise ValueError(
            f"Parameter {name} should hold frequencies >= 0 (rad/s; the "
            f"response is evaluated at s = j*{name}), but {name}[{k}] = "
            f"{float(w[k])!r} ({_of(count, w.size)} negative): drop them, "
            "or use e.g. np.logspace(-2, 2, 61).")
    k, count = _first(w == 0)
    if count and not allow_zero:
        raise ValueError(
            f"Parameter {name} should hold frequencies > 0 here (rad/s; a "
            f"logarithmic frequency axis has no 0), but {name}[{k}] = 0.0: "
            "drop it, or use e.g. np.logspace(-2, 2, 61).")
    k, count = _first(np.diff(w) <= 0)
    if count and increasing:
        raise ValueError(
            f"Parameter {name} should be strictly increasing, but "
            f"{name}[{k + 1}] = {float(w[k + 1])!r} <= {name}[{k}] = "
            f"{float(w[k])!r}: sort it (np.sort) and drop repeated "
            "frequencies.")
    return w


def indexed_labels(base: str, width: int) -> list[str]:
    """Signal names of a channel: ``'r'`` for one signal, ``'n[0]', 'n[1]'`` for several.

    This is how ``sysic`` and python-control name the signals of a vector
    channel.
    """
    return [base] if width == 1 else [f"{base}[{k}]" for k in range(width)]


def unique_labels(labels) -> list[str]:
    """Make repeated labels distinct: ``['x', 'x', 'x']`` -> ``['x', 'x#2', 'x#3']``.

    python-control silently merges repeated signal names, which would corrupt
    the labels of a system; the k-th occurrence of a name gets ``#k``.
    """
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        label = str(label)
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label}#{seen[label]}")
    return out


# ----------------------------------------------------------------------------
# stability
# ----------------------------------------------------------------------------

def unstable_poles(sys, dt=None) -> np.ndarray:
    """The poles of ``sys`` (a StateSpace, or a square matrix A) that are not stable.

    Continuous time: ``Re(p) >= -STAB_TOL * max(1, |p|)``; discrete time
    (a StateSpace with ``dt > 0``, or a matrix with ``dt`` given and
    nonzero): ``|p| >= 1 - STAB_TOL``. A pole on the boundary counts as
    unstable. An empty array means stable.

    This is the package's test of "safely stable" (a weight, a closed
    loop, an observer). The norms and the reduction ask another question,
    whether a value is finite and computable, with a rule relative to
    ``||A||`` (see :func:`fourdof_edu.norms.hinfnorm`'s Notes): a pole at
    ``-1e-11`` is unstable here, yet ``1/(s + 1e-11)`` has the finite
    H-infinity norm ``1e11``.
    """
    if isinstance(sys, control.StateSpace):
        discrete = not sys.isctime(strict=False)
        A = sys.A
    else:
        discrete = bool(dt)
        A = np.asarray(sys, float)
    if A.size == 0:
        return np.zeros(0, dtype=complex)
    return unstable_of(np.linalg.eigvals(A), discrete=discrete)


def check_stable_weight(W, what: str) -> None:
    """Refuse a weight with a pole that is not stable (:func:`unstable_poles`).

    The one sentence for an unstable weight (``designs`` and
    ``uncertainty``): "{what} has unstable poles at 1, 0.5+2j: a weight must
    be stable (thesis 4.2.2), or the H-infinity problem has no stabilising
    solution. Move the poles into the left half plane." ``what`` is the
    subject, e.g. ``"Parameter weight"`` or ``"Weight Wu"``.
    """
    poles = unstable_poles(W)
    if poles.size:
        raise ValueError(
            f"{what} has unstable poles at {format_poles(poles)}: a weight must "
            "be stable (thesis 4.2.2), or the H-infinity problem has no "
            "stabilising solution. Move the poles into the left half plane.")


def unstable_of(poles, *, discrete: bool = False) -> np.ndarray:
    """The entries of ``poles`` that are not stable by the :data:`STAB_TOL` rule.

    The one stability rule, for poles already at hand (user-given observer
    poles, the unobservable modes of a Kalman design): continuous time
    ``Re(p) >= -STAB_TOL * max(1, |p|)``, discrete time
    ``|p| >= 1 - STAB_TOL``. :func:`unstable_poles` applies it to the
    eigenvalues of ``A``. An empty array means stable.
    """
    p = np.atleast_1d(np.asarray(poles, dtype=complex)).ravel()
    if discrete:
        return p[np.abs(p) >= 1 - STAB_TOL]
    return p[p.real >= -STAB_TOL * np.maximum(1.0, np.abs(p))]


# ----------------------------------------------------------------------------
# frequency response
# ----------------------------------------------------------------------------

def balance_states(sys):
    """``A, B, C, D`` of ``sys`` with the states scaled so that A is balanced.

    LAPACK ``dgebal`` scales by powers of 2 (no rounding), so that rows and
    columns of A have similar norms. A diagonal similarity leaves G(s)
    unchanged and makes the eigenvalue, Schur and linear-system computations
    that follow far better conditioned when the poles span many decades.
    Accepts a StateSpace or a tuple ``(A, B, C, D)``; returns new arrays.
    """
    if isinstance(sys, (tuple, list)):
        A, B, C, D = (np.array(x, dtype=float) for x in sys)
    else:
        A, B, C, D = (np.array(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return A, B, C, D
    _, _, _, scale, info = scipy.linalg.lapack.dgebal(A, scale=1, permute=0)
    if info != 0:                                       # pragma: no cover
        raise np.linalg.LinAlgError(f"LAPACK dgebal failed (info={info}).")
    A = A * scale[None, :] / scale[:, None]
    return A, B / scale[:, None], C * scale[None, :], D


def largest_singular_values(G) -> np.ndarray:
    """sigma_max of each matrix of an (N, p, m) stack.

    The largest eigenvalue of the (small) Gram matrix G^H G is sigma_max^2
    to full relative accuracy, and eigvalsh is much cheaper than an SVD per
    frequency.
    """
    _, p, m = G.shape
    if p == 1 or m == 1:
        return np.sqrt((G.real ** 2 + G.imag ** 2).sum(axis=(1, 2)))
    if p == m == 2:
        # closed form: the larger eigenvalue of the 2 x 2 Gram matrix
        # [[g11, g12], [conj(g12), g22]] is (g11 + g22 + hypot(g11 - g22,
        # 2 |g12|)) / 2, a sum of nonnegative terms (no cancellation, unlike
        # the form with det G, which loses half the digits when the two
        # singular values are close); many times faster than eigvalsh on a
        # large stack. Each matrix is scaled by its largest entry first, so
        # that the squares neither overflow nor underflow; an infinite
        # entry (a pole on the axis) gives inf.
        big = np.abs(G).max(axis=(1, 2))
        scale = np.where((big > 0) & np.isfinite(big), big, 1.0)
        with np.errstate(invalid="ignore"):
            H = G / scale[:, None, None]
            a, b, c, d = H[:, 0, 0], H[:, 0, 1], H[:, 1, 0], H[:, 1, 1]
            g11 = a.real ** 2 + a.imag ** 2 + c.real ** 2 + c.imag ** 2
            g22 = b.real ** 2 + b.imag ** 2 + d.real ** 2 + d.imag ** 2
            g12 = np.abs(a.conj() * b + c.conj() * d)
            out = scale * np.sqrt((g11 + g22 + np.hypot(g11 - g22, 2 * g12)) / 2)
        return np.where(np.isinf(big), np.inf, out)
    Gh = G.conj().transpose(0, 2, 1)
    gram = Gh @ G if m <= p else G @ Gh
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[:, -1], 0.0))


class ExactResponse:
    """``G(s) = C (sI - A)^-1 B + D`` on the imaginary axis, backward stable.

    ``ExactResponse(A, B, C, D)(omega)`` is the (N, p, m) complex array of
    ``G(j omega)`` (``G(exp(j omega dt))`` when ``dt`` is given). A few
    frequencies use one batched dense solve. For many, ``A`` is reduced once
    to complex Schur form ``A = Z T Z^H`` (``T`` upper triangular); each
    frequency then costs a triangular solve, done by back substitution for
    all frequencies at once. (The Schur form costs about as much as ten
    dense solves.)

    Where ``s`` is exactly a pole of the realisation (the solve is singular)
    every entry at that frequency is ``inf``: infinite, never an exception
    and never NaN, so that callers test ``np.isfinite`` and report the pole
    in their own words.
    """

    def __init__(self, A, B, C, D, dt=0):
        self.A, self.B, self.C, self.D = A, B, C, D
        self.dt = dt
        self.n = A.shape[0]
        self._eye = np.eye(self.n)
        self._schur = None
        self._minus_A = self._B_complex = None      # for _sigma_max_at

    def _points(self, omega):
        if self.dt:
            dt = 1.0 if self.dt is True else float(self.dt)   # True: unspecified
            return np.exp(1j * omega * dt)
        return 1j * omega

    def __call__(self, omega):
        """Return the (N, p, m) complex array of G at ``omega``."""
        omega = np.asarray(omega, dtype=float).reshape(-1)
        N = omega.size
        p, m = self.D.shape
        if self.n == 0:
            return np.broadcast_to(self.D.astype(complex), (N, p, m)).copy()
        s = self._points(omega)
        if self._schur is False or (self._schur is None and (
                N <= 10 or N * self.n <= _DENSE_MAX_WORK)):
            return _dense_response(self.A, self.B, self.C, self.D, s)
        if self._schur is None:
            T, Z = scipy.linalg.schur(self.A, output="real", check_finite=False)
            T, Z = scipy.linalg.rsf2csf(T, Z, check_finite=False)
            self._schur = (T, Z.conj().T @ self.B, self.C @ Z)
            if not self._schur_agrees():
                self._schur = False
                return _dense_response(self.A, self.B, self.C, self.D, s)
        return self._schur_response(s)

    def _schur_agrees(self):
        """Does the Schur path agree with direct solves at a few probes?

        The Schur form is backward stable relative to ``||A||``; on a stiff,
        graded loop (``||A||`` ~ 1e9, a pole at 1e-6) that error, seen
        through ``(sI - T)^-1`` at low frequency, can be larger than the
        response itself, while a direct LU solve of ``sI - A`` stays
        accurate (MU's case: 19 times the response at 1e-3 rad/s). Probed
        at frequencies from the slowest to the fastest pole (where the
        failure shows); if any disagrees by more than ``_SCHUR_RTOL`` the
        object uses direct solves from then on.
        """
        mags = np.abs(np.linalg.eigvals(self.A))
        mags = mags[mags > 0]
        lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
        probe = np.logspace(np.log10(lo) - 1, np.log10(hi) + 1, 5)
        s = self._points(probe)
        fast, direct = self._schur_response(s), _dense_response(
            self.A, self.B, self.C, self.D, s)
        ok = np.isfinite(direct)
        scale = np.abs(np.where(ok, direct, 0)).max(axis=(1, 2), initial=0.0)
        err = np.abs(np.where(ok, fast - direct, 0)).max(axis=(1, 2), initial=0.0)
        return bool(np.all(err <= _SCHUR_RTOL * np.maximum(scale, np.finfo(float).tiny)))

    def _schur_response(self, s):
        """G at the points ``s`` from the complex Schur form, (N, p, m)."""
        N = s.size
        p, m = self.D.shape
        T, Bt, Ct = self._schur
        n = self.n
        pivots = s[:, None] - np.diag(T)[None, :]           # (N, n)
        at_pole = np.any(pivots == 0, axis=1)
        pivots[at_pole] = 1.0                   # those frequencies are set below
        # row i of (sI - T) X = Bt:  X_i = (Bt_i + sum_{k>i} T_ik X_k) / (s - T_ii)
        X = np.empty((n, N * m), dtype=complex)
        for i in range(n - 1, -1, -1):
            rhs = np.tile(Bt[i], N)
            if i < n - 1:
                rhs += T[i, i + 1:] @ X[i + 1:]
            X[i] = rhs / np.repeat(pivots[:, i], m)
        G = (Ct @ X).reshape(p, N, m).transpose(1, 0, 2) + self.D
        G[at_pole] = np.inf
        return G

    def sigma_max(self, omega):
        """Largest singular value of G at each frequency of ``omega``."""
        omega = np.asarray(omega, dtype=float).reshape(-1)
        if (omega.size == 1 and self.n and min(self.D.shape)
                and self._schur is None and not self.dt):
            return np.array([self._sigma_max_at(float(omega[0]))])
        return largest_singular_values(self(omega))

    def _sigma_max_at(self, w):
        """sigma_max(G(jw)) at one frequency, by LAPACK directly.

        A search (hinfnorm's climb and level tests) often needs a single
        value; numpy's batched solve and eigvalsh cost several times more
        for one matrix.
        """
        if self._minus_A is None:
            self._minus_A = -self.A.astype(complex)
            self._B_complex = np.asfortranarray(self.B, dtype=complex)
        M = self._minus_A.copy()
        M.flat[::self.n + 1] += 1j * w
        _, _, X, info = scipy.linalg.lapack.zgesv(M, self._B_complex)
        if info > 0:                    # j*w is a pole: G is infinite there
            return np.inf
        G = self.C @ X + self.D
        _, s, _, info = scipy.linalg.lapack.zgesdd(G, compute_uv=0)
        if info != 0:                   # the SVD did not converge (rare)
            return float(np.linalg.svd(G, compute_uv=False)[0])
        return float(s[0])


#: Frequencies per batched solve in :func:`_dense_response` (bounds the
#: memory of the (chunk, n, n) stack).
_DENSE_CHUNK = 256


def _dense_response(A, B, C, D, s) -> np.ndarray:
    """``C (s_k I - A)^-1 B + D`` by one LU solve per point (batched), (N, p, m).

    Backward stable at each point (partial pivoting on ``s_k I - A``
    itself). Where ``s_k`` is exactly a pole (the solve is singular) the
    whole matrix at that point is ``inf``.
    """
    N, n = s.size, A.shape[0]
    p, m = D.shape
    if n == 0:
        return np.broadcast_to(D.astype(complex), (N, p, m)).copy()
    eye = np.eye(n)
    G = np.empty((N, p, m), dtype=complex)
    for lo in range(0, N, _DENSE_CHUNK):
        M = s[lo:lo + _DENSE_CHUNK, None, None] * eye - A
        try:
            G[lo:lo + _DENSE_CHUNK] = C @ np.linalg.solve(M, B) + D
        except np.linalg.LinAlgError:
            # s hit a pole exactly somewhere: G is infinite there
            for k in range(M.shape[0]):
                try:
                    G[lo + k] = C @ np.linalg.solve(M[k], B) + D
                except np.linalg.LinAlgError:
                    G[lo + k] = np.inf
    return G


def _tf_response(sys: control.TransferFunction, s: np.ndarray) -> np.ndarray:
    """A TransferFunction at the points ``s``, from its polynomials (no realisation)."""
    p, m = sys.noutputs, sys.ninputs
    G = np.empty((s.size, p, m), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(p):
            for j in range(m):
                num = np.polyval(np.asarray(sys.num[i][j], dtype=float), s)
                den = np.polyval(np.asarray(sys.den[i][j], dtype=float), s)
                G[:, i, j] = np.where(den != 0, num / np.where(den != 0, den, 1),
                                      np.inf)
    G[~np.all(np.isfinite(G), axis=(1, 2))] = np.inf
    return G


def freqresp(sys, omega, name: str = "sys") -> np.ndarray:
    """Frequency response ``G(j omega)`` as an ``(len(omega), p, m)`` complex array.

    The one frequency-response evaluator of the package (python-control's
    ``frequency_response`` returns ``(p, m, N)`` and may need slycot; this
    needs numpy and scipy only).

    * Axis order: frequency first, ``G[k]`` is the ``p x m`` matrix at
      ``omega[k]`` (the order of a numpy stack; transpose with
      ``np.moveaxis(G, 0, -1)`` for python-control's order).
    * A pole on the axis: where ``j omega`` is exactly a pole of the
      realisation every entry at that frequency is ``inf`` (never an
      exception, never NaN); a caller that must refuse it tests
      ``np.isfinite`` and names the pole in its own message.
    * Discrete time (``dt > 0``): evaluated at ``exp(j omega dt)``.
    * A TransferFunction is evaluated from its polynomials; anything else
      :func:`as_statespace` accepts (a StateSpace, a constant) from its
      state-space matrices after :func:`balance_states`, by one LU solve of
      ``(sI - A)`` per frequency (batched). Not through the Schur form of
      :class:`ExactResponse`: on an ill-conditioned closed loop (28 states,
      ``||A||`` ~ 1e9, a pole at 1e-6) the triangular solves were off by
      40 % where every direct solve agreed to 1e-6 (MU's case).

    Parameters
    ----------
    sys : StateSpace, TransferFunction, number or array_like
        The system.
    omega : float or array_like of float
        Frequencies in rad/s (finite; 0 is allowed).
    name : str, optional
        The caller's name of ``sys``, for error messages.
    """
    omega = as_real_vector(omega, "omega")
    if isinstance(sys, control.TransferFunction):
        dt = 0 if sys.isctime(strict=False) else sys.dt
        s = (np.exp(1j * omega * (1.0 if dt is True else float(dt)))
             if dt else 1j * omega)
        return _tf_response(sys, s)
    ss = as_statespace(sys, name, allow_discrete=True)
    dt = 0 if ss.isctime(strict=False) else ss.dt
    s = (np.exp(1j * omega * (1.0 if dt is True else float(dt))) if dt
         else 1j * omega)
    return _dense_response(*balance_states(ss), s)


# ----------------------------------------------------------------------------
# lower LFT
# ----------------------------------------------------------------------------

class WellPosednessError(ValueError):
    """``I - D1 D2`` (a loop at infinite frequency) is singular: the loop has no solution."""


def check_well_posed(D1, D2, where: str) -> None:
    """Raise :class:`WellPosednessError` if ``I - D1 @ D2`` is (numerically) singular.

    ``D1`` and ``D2`` are the feedthrough matrices around a loop; ``where``
    names the loop for the message (e.g. ``"lft: I - P11 Delta"``).
    """
    loop = np.asarray(D1) @ np.asarray(D2)
    if loop.size == 0:
        return
    smin = np.linalg.svd(np.eye(loop.shape[0]) - loop, compute_uv=False).min()
    scale = 1.0 + np.linalg.norm(loop, 2)
    if smin <= WELL_POSED_TOL * scale:
        raise WellPosednessError(
            f"{where}: the interconnection is not well posed: the loop matrix "
            f"is singular at infinite frequency (smallest singular value "
            f"{smin:.2g} relative to {scale:.3g}), so the loop equations have "
            "no unique solution. The direct feedthrough around the loop must "
            "not have an eigenvalue 1: make one of the two systems strictly "
            "proper (no D matrix) or change the connection.")


def lower_lft(P, K, nmeas: int, ncon: int, *, name: str = "P",
              kname: str = "K", where=None) -> control.StateSpace:
    """``F_l(P, K)``: close ``u = K y`` around the last inputs and outputs of ``P``.

    Positive feedback, measurements ``y`` the last ``nmeas`` outputs and
    controls ``u`` the last ``ncon`` inputs of ``P`` (mu-Tools' order)::

        F_l(P, K) = P11 + P12 K (I - P22 K)^-1 P21

    The states are ``[x_P; x_K]``. After the checks below, the algebra is
    python-control's ``StateSpace.lft``.

    Parameters
    ----------
    P : StateSpace or TransferFunction
        The generalised plant.
    K : StateSpace, TransferFunction or matrix
        The controller, ``ncon`` outputs and ``nmeas`` inputs.
    nmeas, ncon : int
        Numbers of measurements and controls (checked by
        :func:`check_partition`: at least 1, and at least one output and one
        input of ``P`` stay open).
    name, kname : str, optional
        The caller's names of ``P`` and ``K`` for the messages.
    where : str, optional
        What the loop is, for the well-posedness message (default
        ``"lower_lft(P, K)"``).

    Raises
    ------
    TypeError, ValueError
        A wrong argument, named.
    WellPosednessError
        If ``I - D22 D_K`` is singular (the loop has no solution).
    """
    P = as_statespace(P, name, allow_discrete=True)
    K = as_statespace(K, kname, allow_discrete=True)
    nmeas, ncon = check_partition(P, nmeas, ncon, pname=name)
    if (K.ninputs, K.noutputs) != (nmeas, ncon):
        raise ValueError(
            f"Parameter {kname} has {K.ninputs} inputs and {K.noutputs} outputs "
            f"but should map the nmeas={nmeas} measurements to the ncon={ncon} "
            f"controls of {name}: give a controller with {nmeas} inputs and "
            f"{ncon} outputs, or correct nmeas and ncon.")
    check_well_posed(P.D[P.noutputs - nmeas:, P.ninputs - ncon:], K.D,
                     where or f"lower_lft({name}, {kname})")
    return P.lft(K, ncon, nmeas)


# ----------------------------------------------------------------------------
# the block structure of mu (appended by NUM2: the one parser of ``blk``)
# ----------------------------------------------------------------------------

class Block:
    """One row of a mu-Tools block structure ``blk``, as :func:`check_blk` reads it.

    Attributes
    ----------
    kind : str
        ``'full'`` (full complex ``r``-by-``c`` block), ``'complex'``
        (complex scalar repeated ``r`` times) or ``'real'`` (real scalar
        repeated ``r`` times).
    r, c : int
        Rows and columns of ``Delta_i``: it meets ``r`` columns and ``c``
        rows of ``M`` (``r == c`` for a repeated scalar).
    start : int
        Offset of the block in the square coordinates where every block is
        padded to ``size = max(r, c)`` (mussv's algorithms work there).
    size : int
        ``max(r, c)``.
    """

    __slots__ = ("kind", "r", "c", "start", "size")

    def __init__(self, kind: str, r: int, c: int, start: int = 0):
        self.kind, self.r, self.c = kind, int(r), int(c)
        self.start, self.size = int(start), max(int(r), int(c))

    def __repr__(self):
        return f"Block({self.kind!r}, r={self.r}, c={self.c}, start={self.start})"

    def __eq__(self, other):
        return (isinstance(other, Block) and (self.kind, self.r, self.c, self.start)
                == (other.kind, other.r, other.c, other.start))

    def __hash__(self):
        return hash((self.kind, self.r, self.c, self.start))

    def text(self) -> str:
        """The row as the user wrote it, with its meaning."""
        if self.kind == "full":
            return f"[{self.r}, {self.c}] (full {self.r}-by-{self.c})"
        sign = "-" if self.kind == "real" else ""
        return f"[{sign}{self.r}, 0] (repeated {self.kind} scalar)"


def check_blk(blk, shape=None, *, what: str = "Parameter M") -> list:
    """Check a mu-Tools block structure and return its rows as :class:`Block`.

    The one parser of ``blk`` in the package (mussv, mu_peak, dkiter,
    scaled_plant and the mu-Tools layer all call it), so that a wrong
    ``blk`` is rejected in the same words everywhere.

    Parameters
    ----------
    blk : array_like of int, shape (nblocks, 2)
        One row ``[r, c]`` per block: ``r, c >= 1`` a full complex
        ``r``-by-``c`` block, ``[k, 0]`` a complex scalar repeated ``k``
        times, ``[-k, 0]`` a real scalar repeated ``k`` times. A single row
        may be given as ``[r, c]``.
    shape : tuple of int, optional
        ``(rows, columns)`` of the matrix the structure must fit (``M`` is
        ``sum(c)``-by-``sum(r)``: for a block ``[r, c]``, ``Delta_i`` is
        ``r``-by-``c``); checked when given.
    what : str, optional
        How the message names that matrix (default ``"Parameter M"``).

    Returns
    -------
    list of Block

    Raises
    ------
    TypeError
        If ``blk`` does not hold numbers.
    ValueError
        If it has the wrong shape, non-integer entries, a row that is no
        block, or does not fit ``shape``.
    """
    hint = ("one row [r, c] per block, e.g. blk=[[1, 1], [2, 2]] for a 1-by-1 "
            "and a 2-by-2 full complex block")
    arr = None
    if not isinstance(blk, (str, bytes)) and blk is not None:
        try:
            arr = np.asarray(blk)
        except (TypeError, ValueError):      # ragged lists and the like
            arr = None
    if arr is None or arr.dtype.kind not in "biufc":
        raise TypeError(
            "Parameter blk should be an integer array with two columns "
            f"(mu-Tools block structure: {hint}), but got {describe(blk)}.")
    if arr.ndim == 1 and arr.shape == (2,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise ValueError(
            f"Parameter blk has shape {arr.shape} but should be (nblocks, 2): "
            f"{hint}.")
    if arr.dtype.kind == "c" or not np.all(np.isfinite(arr)):
        raise ValueError(
            f"Parameter blk must hold finite real integers, but got {arr.tolist()}.")
    if not np.all(arr == np.round(arr)):
        bad = [list(row) for row in arr.tolist() if any(v != round(v) for v in row)]
        raise ValueError(
            f"Parameter blk must hold integers, but rows {bad} do not; a block "
            "size counts rows and columns.")
    blocks, start = [], 0
    for i, (r, c) in enumerate(arr.astype(int).tolist()):
        if c == 0 and r > 0:
            b = Block("complex", r, r, start)
        elif c == 0 and r < 0:
            b = Block("real", -r, -r, start)
        elif r > 0 and c > 0:
            b = Block("full", r, c, start)
        else:
            raise ValueError(
                f"Row {i} of parameter blk is [{r}, {c}], which is not a block: "
                "use [r, c] with r, c >= 1 (full complex r-by-c block), [k, 0] "
                "(complex scalar repeated k times) or [-k, 0] (real scalar "
                "repeated k times).")
        blocks.append(b)
        start += b.size
    if shape is not None:
        n, m = (int(k) for k in shape)
        nrows, ncols = sum(b.c for b in blocks), sum(b.r for b in blocks)
        if (n, m) != (nrows, ncols):
            parts = []
            if n != nrows:
                parts.append(f"{n} rows but blk needs {nrows} (the sum of the "
                             "column sizes c of the blocks)")
            if m != ncols:
                parts.append(f"{m} columns but blk needs {ncols} (the sum of "
                             "the row sizes r of the blocks)")
            raise ValueError(
                f"{what} is {n}-by-{m}: it has " + " and ".join(parts)
                + f". blk = {arr.tolist()} describes "
                + ", ".join(b.text() for b in blocks)
                + f"; Delta is {ncols}-by-{nrows} and the matrix must be "
                f"{nrows}-by-{ncols} (mu-Tools convention: for a block "
                "[r, c], Delta_i is r-by-c).")
    return blocks
