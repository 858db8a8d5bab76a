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
* the method and its settings (``iterations``, ``order``, and the
  stopping rules ``target`` and ``rtol``);
* the source code of the library and the versions of numpy, scipy and
  python-control (a changed algorithm is a different result; the version
  number alone does not change while the library is being developed).

Anything that is not in the key cannot change the result; a change of any
of these (one weight's gain, a grid point, a line of ``hinf.py``) is a
different key, so a stale result cannot be returned.

Where the cache lives
---------------------
``FOURDOF_EDU_CACHE`` names the folder; unset or empty, it is
``$XDG_CACHE_HOME/fourdof_edu`` (``~/.cache/fourdof_edu``). ``off`` (or
``0``, ``none``, ``false``, ``no``; any case) switches the cache off. The
results go into a subfolder ``results`` of it, one file per key.
:func:`location` gives the folder.
CI points it at a fresh, empty folder, so every design of the test run is
computed at least once there. :func:`clear` empties it.

A folder that cannot be written (a read-only home, a locked-down grading
sandbox, a lecturer's pre-filled shared cache) does not stop a chapter:
the results already stored in it are still read, the others are computed
and not stored (no lock is taken either), and a :class:`CacheWarning`
says once per process and folder which folder it is (the one
``FOURDOF_EDU_CACHE`` names, or the default), that new results are not
stored there and how to choose another folder or switch the cache off;
the warning points at the user's call (the first caller outside this
package), not at this module. Where the folder cannot even be made,
every result is computed as with the cache off, with the same warning.
An entry that cannot be read back (truncated, foreign, unreadable, or stored under
another key) is computed again, never returned.

What is not cached, and so always computed: a value that cannot be
pickled; an analysis by a function defined in a notebook or as a lambda
(:func:`call`: its code may change under the same name); a scenario with
such a function in it. The library's code enters the key as it was when
the package was imported: after editing the library, restart the kernel.

Why not :class:`joblib.Memory` itself: it keys on a function's arguments
and code, while our key is explicit (it must hold the design's content,
not the identity of the objects passed); and on a corrupt entry it would
call the function again with whatever arguments it was given. The store
below uses joblib's persistence (:func:`joblib.dump`, :func:`joblib.load`:
numpy arrays written efficiently) under our key, written atomically, so
two processes filling the same cache cannot leave a half-written file.

Two processes that need the same key at the same time (the test command's
workers, a tradeoff map's) compute it once: the first takes a lock on the
key (an advisory ``flock`` on ``<entry>.lock``; POSIX only, elsewhere each
computes), the second waits for it and reads the stored value. A lock is
released when its process ends, however it ends; a wait longer than
:data:`LOCK_WAIT` seconds gives up and computes.
"""
from __future__ import annotations

import contextlib
import copyreg
import hashlib
import json
import os
import pickle
import re
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

try:                    # POSIX: a lock per key, so parallel workers compute once
    import fcntl
except ImportError:     # Windows: no lock; two processes may compute the same key
    fcntl = None

import control
import joblib
import numpy as np
import scipy

__all__ = ["location", "clear", "design_key", "call", "code_fingerprint",
           "cached", "contains", "CacheWarning"]

#: Values of FOURDOF_EDU_CACHE that switch the cache off (any case; the
#: module docstring, location() and README's cache section list them all).
_OFF = ("off", "0", "none", "false", "no")
#: Seconds a process waits for another one computing the same key before it
#: computes the value itself (longer than the slowest design, a few minutes;
#: a bound, so a stuck or cyclic wait cannot hang a run).
LOCK_WAIT = 900.0
#: Seconds between two attempts to take a busy lock.
_LOCK_POLL = 0.05


class CacheWarning(UserWarning):
    """The design cache folder cannot be written: new results are computed, not stored."""


# the folders already warned about in this process: one warning each, not
# one per design (a chapter asks for dozens)
_WARNED = set()


def _origin() -> str:
    """Where :func:`location`'s folder comes from, for a message."""
    if os.environ.get("FOURDOF_EDU_CACHE", "").strip():
        return "set by FOURDOF_EDU_CACHE"
    if os.environ.get("XDG_CACHE_HOME"):
        return ("the default, $XDG_CACHE_HOME/fourdof_edu: FOURDOF_EDU_CACHE "
                "is not set")
    return "the default: FOURDOF_EDU_CACHE is not set"


def _reason(base: Path, error: OSError) -> str:
    """``error`` in words, with the part of ``base`` that failed (the
    ``results`` subfolder, an entry's folder), not a temporary file's name."""
    text = error.strerror or str(error)
    if not os.path.isdir(base):       # the folder itself cannot be made: why
        above = base
        while not os.path.lexists(above) and above.parent != above:
            above = above.parent
        if os.path.lexists(above) and not os.path.isdir(above):
            return f"{str(above)!r} is a file, not a folder"
        return f"{text}: it does not exist and cannot be made"
    if error.filename:
        failed = Path(os.fsdecode(error.filename))
        if failed.name.startswith((".probe-", ".tmp-")):
            failed = failed.parent
        try:
            inside = failed.relative_to(base)
        except ValueError:          # above the folder (a parent that is a file)
            return f"{text}: {str(failed)!r}"
        if inside.parts:
            return f"{text} in its subfolder {inside.as_posix()!r}"
    return text


def _user_stacklevel() -> int:
    """The ``stacklevel`` that makes a warning point at the first frame
    outside this package: the user's call (a notebook cell, a script), not
    a line of the library. ``warnings.warn``'s ``skip_file_prefixes`` does
    this from Python 3.12 on; the package supports 3.10."""
    frame, level = sys._getframe(1), 1      # level 1: the caller of warn
    while frame is not None and _in_package(frame.f_code.co_filename):
        frame, level = frame.f_back, level + 1
    return level


def _in_package(filename: str) -> bool:
    return os.path.realpath(filename).startswith(str(_PACKAGE) + os.sep)


def _warn_unwritable(base: Path, error: OSError, reading: bool) -> None:
    """Say once per process and folder that new results are not stored in
    ``base`` (the folder the user configured), and whether stored ones are
    read."""
    if str(base) in _WARNED:
        return
    _WARNED.add(str(base))
    if reading:
        what = ("so the results stored there are read, but new ones are "
                "computed and not stored: a second run computes them again")
    else:
        what = ("so results are computed but not stored: a second run "
                "computes them again")
    warnings.warn(
        f"The design cache folder {str(base)!r} ({_origin()}) cannot be "
        f"written ({_reason(base, error)}), {what}. Set FOURDOF_EDU_CACHE "
        f"to a writable folder, or to 'off' to switch the cache off (and "
        f"this warning with it).", CacheWarning, stacklevel=_user_stacklevel())


def location() -> Path | None:
    """The cache folder, or None when the cache is off.

    ``FOURDOF_EDU_CACHE`` if set (``off``, ``0``, ``none``, ``false`` or
    ``no``, in any case: None), else
    ``$XDG_CACHE_HOME/fourdof_edu``, else ``~/.cache/fourdof_edu``. The
    folder need not exist yet (it is made when the first result is stored)
    nor be writable (then stored results are read and new ones computed,
    not stored, with a :class:`CacheWarning`).

    Examples
    --------
    >>> import os
    >>> os.environ["FOURDOF_EDU_CACHE"] = "/tmp/my-designs"
    >>> print(location())
    /tmp/my-designs
    >>> os.environ["FOURDOF_EDU_CACHE"] = "off"
    >>> location() is None
    True
    >>> del os.environ["FOURDOF_EDU_CACHE"]
    """
    env = os.environ.get("FOURDOF_EDU_CACHE", "").strip()
    if env:
        if env.lower() in _OFF:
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
    # and labels; rebuild it from them. A generic name ('sys[45]') is not
    # kept: the new process numbers its own systems.
    name = None if re.fullmatch(r"sys\[\d+\]", sys.name or "") else sys.name
    return _statespace, (sys.A, sys.B, sys.C, sys.D, sys.dt,
                         list(sys.input_labels), list(sys.output_labels),
                         list(sys.state_labels), name)


# registered for this exact class only (copyreg dispatches on the type)
copyreg.pickle(control.StateSpace, _reduce_statespace)


def _folder() -> tuple[Path | None, bool]:
    """``(results folder, writable)``: the folder created and checked
    writable; ``(folder, False)`` when it exists but cannot be written (its
    entries are read, nothing is stored; a CacheWarning, once);
    ``(None, False)`` when the cache is off or the folder cannot be made."""
    base = location()
    if base is None:
        return None, False
    folder = base / "results"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
    except OSError as e:
        # a read-only home, a grading sandbox or a lecturer's shared cache
        # must not stop a chapter: read what is there, store nothing, say so
        reading = os.path.isdir(folder)
        _warn_unwritable(base, e, reading)
        return (folder if reading else None), False
    return folder, True


def _path(folder: Path, key: str) -> Path:
    digest = hashlib.sha256(key.encode()).hexdigest()
    return folder / digest[:2] / f"{digest}.joblib"


def contains(key: str) -> bool:
    """Whether a value is stored under ``key`` (False when the cache is off)."""
    folder, _ = _folder()
    return folder is not None and os.path.exists(_path(folder, key))


def _load(path: Path, key: str):
    """``(True, value)`` stored under ``key`` at ``path``, else ``(False, None)``."""
    # os.path.exists, not Path.exists: a folder the user may not enter is
    # False here, not a PermissionError
    if os.path.exists(path):
        try:
            stored_key, value = joblib.load(path)
            if stored_key == key:
                return True, value
        except Exception:      # a truncated, foreign or unreadable file: compute again
            pass
    return False, None


@contextlib.contextmanager
def _key_lock(path: Path):
    """Hold ``path``'s lock file while a value is computed, if locks exist
    (and the lock file can be made: otherwise compute without it)."""
    if fcntl is None:
        yield
        return
    lock = path.with_name(path.name + ".lock")
    try:
        f = open(lock, "a")
    except OSError:             # the probe passed, yet this file cannot be made
        yield
        return
    with f:
        deadline = time.monotonic() + LOCK_WAIT
        while True:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    f = None    # give up waiting: compute without the lock
                    break
                time.sleep(_LOCK_POLL)
            except OSError:     # a file system without flock (some NFS)
                f = None
                break
        try:
            yield
        finally:
            if f is not None:
                fcntl.flock(f, fcntl.LOCK_UN)


def cached(key: str, compute):
    """The value stored under ``key``, or ``compute()`` stored there.

    Parameters
    ----------
    key : str
        Must hold everything that decides the value (see
        :func:`design_key`).
    compute : callable
        Called without arguments when the key is not stored (or its file
        cannot be read back); its value is stored if it can be pickled.

    Examples
    --------
    >>> import os, tempfile
    >>> os.environ["FOURDOF_EDU_CACHE"] = tempfile.mkdtemp()
    >>> cached("example", lambda: 41 + 1), cached("example", lambda: 0)
    (42, 42)
    >>> del os.environ["FOURDOF_EDU_CACHE"]
    """
    folder, writable = _folder()
    if folder is None:
        return compute()
    path = _path(folder, key)
    found, value = _load(path, key)
    if found:
        return value
    if not writable:            # read-only (warned): compute, take no lock, store nothing
        return compute()
    try:
        path.parent.mkdir(exist_ok=True)
    except OSError as e:        # e.g. a full disk or a quota since the probe
        _warn_unwritable(folder.parent, e, reading=True)
        return compute()
    with _key_lock(path):
        found, value = _load(path, key)    # another process may have stored it
        if found:
            return value
        value = compute()
        _store(path, key, value)
    return value


def _store(path: Path, key: str, value) -> None:
    """Write ``(key, value)`` to ``path`` atomically, if it can be pickled;
    a write that fails (full disk, ``path`` taken by a folder) is a
    CacheWarning, not an error: the value is computed and correct."""
    try:
        pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:          # not picklable (a closure, a widget): not stored
        return
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            joblib.dump((key, value), f)
        os.replace(tmp, path)      # atomic: a reader sees the old file or the new
    except OSError as e:
        _warn_unwritable(path.parent.parent.parent, e, reading=True)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def clear() -> None:
    """Remove every cached result."""
    base = location()
    if base is not None and (base / "results").exists():
        shutil.rmtree(base / "results")


_PACKAGE = Path(__file__).resolve().parent


def _fingerprint_now(package: Path = _PACKAGE) -> str:
    """The digest of the ``*.py`` files of ``package`` (their names and
    contents, not their paths or times) and of the dependencies' versions."""
    h = hashlib.sha256()
    for path in sorted(Path(package).glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    for module in (np, scipy, control):
        h.update(f"{module.__name__}={module.__version__}".encode())
    return h.hexdigest()


# taken when the package is imported (fourdof_edu/__init__ imports every
# module, this one among them): the code that runs is the code of the key,
# even if the files change on disk later (a git pull, a colleague's edit)
_FINGERPRINT = _fingerprint_now()


def _code_fingerprint() -> str:
    return _FINGERPRINT


def code_fingerprint() -> str:
    """A digest of the library's source code and of numpy, scipy and control's versions.

    Taken when the package was imported. Part of every key: results
    computed by other code are never returned.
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


def design_fingerprint(design) -> str:
    """A digest of everything a design decides: plant, weights, filters, file."""
    h = hashlib.sha256()
    for part in (design.P, design.alarm_filter, design.alarm_target, design.blk,
                 design.omega, [design.nmeas, design.ncon], design.spec,
                 _code_fingerprint()):
        _update(h, part)
    return h.hexdigest()


def design_key(design, method: str, settings: dict) -> str:
    """The cache key of one synthesis of ``design``.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    method : str
        ``'dk'``, ``'hinf'`` or ``'h2'``.
    settings : dict
        The method's settings (``iterations``, ``order``, ``target``,
        ``rtol``), as used: integers, floats or None.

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
    for part in (design_fingerprint(design), method,
                 {k: _setting(v) for k, v in settings.items()}):
        _update(h, part)
    return h.hexdigest()


def _setting(value):
    """A setting as the key holds it: ``np.int64(2)`` and ``2`` are one key
    (``target`` and ``rtol`` come as floats from their checks, so ``1`` and
    ``1.0`` are too); a float is kept exactly (its repr round-trips)."""
    if value is None:
        return None
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    return float(value)


def result_token(result) -> str:
    """A digest of a designed controller's content (not of its cache key).

    A result changed with :func:`dataclasses.replace` (another ``K``) is
    another token.
    """
    h = hashlib.sha256()
    for part in (result.K_raw, result.K.K, result.method):
        _update(h, part)
    return h.hexdigest()


def _library_function(func) -> bool:
    return (getattr(func, "__module__", "") or "").startswith("fourdof_edu") \
        and "<" not in getattr(func, "__qualname__", "<")


def _function_token(func) -> str | None:
    """What identifies ``func`` in a key, or None if it cannot be trusted.

    A library function is its name (the code fingerprint holds its code).
    A module-level function of another module is its name and its compiled
    code. A lambda, a nested function or one defined in a notebook
    (``__main__``) may change under the same name: not cached.
    """
    qualname = getattr(func, "__qualname__", "")
    module = getattr(func, "__module__", "") or ""
    if _library_function(func):
        return f"{module}.{qualname}"
    code = getattr(func, "__code__", None)
    if code is None or "<" in qualname or module == "__main__":
        return None
    return f"{module}.{qualname}:" + hashlib.sha256(
        code.co_code + repr(code.co_consts).encode()).hexdigest()


def _trusted(value) -> bool:
    """Whether ``value`` holds no function that could change under its name."""
    seen = set()

    def walk(v, depth=0):
        if depth > 6 or id(v) in seen:
            return True
        seen.add(id(v))
        if callable(v) and not isinstance(v, type) and hasattr(v, "__code__"):
            return _library_function(v)
        if isinstance(v, (list, tuple, set, frozenset)):
            return all(walk(x, depth + 1) for x in v)
        if isinstance(v, dict):
            return all(walk(x, depth + 1) for x in v.values())
        fields = getattr(v, "__dataclass_fields__", None)
        if fields:
            return all(walk(getattr(v, f, None), depth + 1) for f in fields)
        return True
    return walk(value)


def argument_token(value) -> str | None:
    """A digest of an argument's content, or None if it cannot be keyed.

    Uses :func:`joblib.hash` (content, not identity); an argument holding a
    lambda or a notebook function is not keyed (see :func:`_function_token`).
    """
    if not _trusted(value):
        return None
    token = getattr(value, "cache_key", None)
    if isinstance(token, str) and token:
        return token
    try:
        return joblib.hash(value)
    except Exception:           # not picklable: cannot be keyed
        return None


def call(func, design, result, *args, **kwargs):
    """``func(design, result, *args, **kwargs)``, through the design cache.

    For the analyses of a designed controller that take seconds and are
    decided by the design, the controller and the other arguments: the
    reduction search (:func:`fourdof_edu.implementation.reduce_controller`),
    real-parameter mu (:func:`fourdof_edu.robustness.real_mu`). The key is
    the function, the design's content (:func:`design_fingerprint`), the
    controller's content (:func:`result_token`) and the other arguments'
    content. A function defined in a notebook or as a lambda, or an
    argument that holds one, is always computed (its code may change under
    the same name).

    Parameters
    ----------
    func : callable
        A function of ``(design, result, ...)``.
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
    >>> from fourdof_edu.robustness import real_mu
    >>> d = build('pendulum-overweighted')
    >>> r = d.synthesize('hinf')
    >>> call(real_mu, d, r).peak_real <= call(real_mu, d, r).peak_complex
    True
    """
    def compute():
        return func(design, result, *args, **kwargs)
    named = {k: argument_token(v) for k, v in sorted(kwargs.items())}
    parts = ([_function_token(func)] + [argument_token(a) for a in args]
             + [None if t is None else f"{k}={t}" for k, t in named.items()])
    if location() is None or any(p is None for p in parts) \
            or not hasattr(result, "K_raw"):
        return compute()
    key = ":".join(["call", *parts, design_fingerprint(design), result_token(result)])
    return cached(key, compute)
