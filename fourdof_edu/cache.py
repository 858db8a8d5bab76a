"""A persistent cache of design results, so a second Run All is fast.

Chapters reuse the designs of earlier chapters (chapter 11 reduces all of
them), and a student runs a chapter many times. A DK design takes seconds;
loading its result takes milliseconds. :meth:`fourdof_edu.designs.Design.
synthesize` therefore keeps each result in a folder on disk, through
joblib's :class:`joblib.Memory`, under a key made of everything that decides
the result:

* the generalized plant (every weight, overridden or not, is in it), the
  alarm post-filter, ``nmeas``, ``ncon``, ``blk``, the frequency grid;
* the whole design file (its scenario, DK settings, thesis values);
* the method and its settings (``iterations``, ``order``);
* the source code of the library and the versions of numpy, scipy and
  python-control (a changed algorithm is a different result; the version
  number alone does not change while the library is being developed).

Anything that is not in the key cannot change the result; a change of any
of these (one weight's gain, a grid point, a line of ``hinf.py``) is a
different key, so a stale result cannot be returned.

Where the cache lives
---------------------
``FOURDOF_EDU_CACHE`` names the folder; unset, it is
``$XDG_CACHE_HOME/fourdof_edu`` (``~/.cache/fourdof_edu``). ``off`` (or
``0`` or ``none``) switches the cache off. CI points it at a fresh, empty
folder, so every design of the test run is computed at least once there.
:func:`clear` empties it.
"""
from __future__ import annotations

import copyreg
import functools
import hashlib
import json
import os
from pathlib import Path

import control
import joblib
import numpy as np
import scipy

__all__ = ["location", "clear", "design_key", "call", "code_fingerprint"]

#: Values of FOURDOF_EDU_CACHE that switch the cache off.
_OFF = ("off", "0", "none", "false", "no")


def location() -> Path | None:
    """The cache folder, or None when the cache is off.

    Examples
    --------
    >>> import os
    >>> os.environ["FOURDOF_EDU_CACHE"] = "off"
    >>> location() is None
    True
    >>> del os.environ["FOURDOF_EDU_CACHE"]
    """
    env = os.environ.get("FOURDOF_EDU_CACHE")
    if env is not None:
        if env.strip().lower() in _OFF:
            return None
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "fourdof_edu"


def _statespace(A, B, C, D, dt, inputs, outputs, states, name):
    return control.StateSpace(A, B, C, D, dt, inputs=inputs, outputs=outputs,
                              states=states, name=name)


def _reduce_statespace(sys):
    # python-control 0.10 keeps two lambdas on every StateSpace (its
    # nonlinear-system update and output functions), so a result holding a
    # StateSpace cannot be pickled. A StateSpace is its matrices, time base
    # and labels; rebuild it from them.
    return _statespace, (sys.A, sys.B, sys.C, sys.D, sys.dt,
                         list(sys.input_labels), list(sys.output_labels),
                         list(sys.state_labels), sys.name)


# registered for this exact class only (copyreg dispatches on the type)
copyreg.pickle(control.StateSpace, _reduce_statespace)


@functools.lru_cache(maxsize=None)
def _memory(folder: str):
    return joblib.Memory(folder, verbose=0)


def memory():
    """The :class:`joblib.Memory` of :func:`location`, or None when off."""
    folder = location()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OSError(
            f"The design cache folder {str(folder)!r} cannot be created ({e}). "
            f"Set FOURDOF_EDU_CACHE to a writable folder, or to 'off' to "
            f"compute every design afresh.") from e
    return _memory(str(folder))


def clear() -> None:
    """Remove every cached design result."""
    mem = memory()
    if mem is not None:
        mem.clear(warn=False)


@functools.lru_cache(maxsize=None)
def _code_fingerprint() -> str:
    # every module of the package, read once per process: a changed line of
    # any algorithm changes every key
    h = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    for module in (np, scipy, control):
        h.update(f"{module.__name__}={module.__version__}".encode())
    return h.hexdigest()


def code_fingerprint() -> str:
    """A digest of the library's source code and of numpy, scipy and control's versions.

    Part of every key: results computed by other code are never returned.
    """
    return _code_fingerprint()


def _update(h, value) -> None:
    if isinstance(value, control.StateSpace):
        for M in (value.A, value.B, value.C, value.D):
            M = np.ascontiguousarray(M, dtype=float)
            h.update(repr(M.shape).encode())
            h.update(M.tobytes())
        h.update(repr(value.dt).encode())
    elif isinstance(value, np.ndarray):
        M = np.ascontiguousarray(value)
        h.update(f"{M.dtype}{M.shape}".encode())
        h.update(M.tobytes())
    else:
        h.update(json.dumps(value, sort_keys=True, default=repr).encode())


def design_key(design, method: str, settings: dict) -> str:
    """The cache key of one synthesis of ``design``.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    method : str
        ``'dk'``, ``'hinf'`` or ``'h2'``.
    settings : dict
        The method's settings (``iterations``, ``order``), as used.

    Returns
    -------
    str
        A hexadecimal digest of everything that decides the result.

    Examples
    --------
    >>> from fourdof_edu.designs import build
    >>> a = design_key(build('article-incomplete'), 'hinf', {})
    >>> b = design_key(build('article-incomplete', Wu=0.02), 'hinf', {})
    >>> a == b
    False
    """
    h = hashlib.sha256()
    for part in (design.P, design.alarm_filter, design.blk, design.omega,
                 [design.nmeas, design.ncon], design.spec, method,
                 settings, _code_fingerprint()):
        _update(h, part)
    return h.hexdigest()


def _analysis(key, func, design, result, args, kwargs):
    # what the cache stores for call(): ``key`` decides the value
    return func(design, result, *args, **kwargs)


def call(func, design, result, *args, **kwargs):
    """``func(design, result, *args, **kwargs)``, through the design cache.

    For the analyses of a designed controller that take seconds and are
    decided by the design, its result and the other arguments: the
    reduction search (:func:`fourdof_edu.implementation.reduce_controller`),
    real-parameter mu (:func:`fourdof_edu.robustness.real_mu`). The key is
    the function's name, the result's key
    (:attr:`fourdof_edu.designs.DesignResult.cache_key`, which holds the
    library's source) and a hash of the other arguments; with the cache off,
    or for a result without a key, it is a plain call.

    Parameters
    ----------
    func : callable
        A module-level function of ``(design, result, ...)``.
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
    *args, **kwargs
        Passed on; hashed into the key (numbers, arrays, dataclasses).

    Returns
    -------
    Whatever ``func`` returns.

    Examples
    --------
    >>> from fourdof_edu.designs import build
    >>> from fourdof_edu.diagnosis import alarm_metrics
    >>> d = build('article-incomplete')
    >>> r = d.synthesize('hinf')
    >>> def order(design, result):
    ...     return result.controller_order
    >>> call(order, d, r) == r.controller_order
    True
    """
    mem = memory()
    key = getattr(result, "cache_key", "")
    if mem is None or not key:
        return func(design, result, *args, **kwargs)
    # an argument that is itself a cached value (an Evaluation) enters by its
    # key: a pickle of equal contents can differ in its internal sharing
    def token(x):
        return getattr(x, "cache_key", None) or x
    full = (f"{func.__module__}.{func.__qualname__}:{key}:"
            f"{joblib.hash(([token(a) for a in args], sorted((k, token(v)) for k, v in kwargs.items())))}")
    return mem.cache(_analysis, ignore=["func", "design", "result", "args", "kwargs"])(
        full, func, design, result, args, kwargs)
