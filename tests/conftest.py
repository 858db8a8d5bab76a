"""Shared test helpers and fixtures.

* :func:`random_stable_ss` (fixture ``random_stable``): THE seeded random
  stable state-space system of the test suite. Import the function
  (``from conftest import random_stable_ss``) where a module-level helper
  needs it, or take the fixture in a test.
* :func:`random_generalized_plant` (fixture ``random_generalized``): THE
  seeded random generalized plant for ``hinfsyn``/``dkiter`` tests
  (z, y from w, u with D12 and D21 drawn so A1 to A4 hold generically).
* :func:`random_modal_stable_ss`: THE seeded random stable system with
  placed modes (resonances over decades, damping down to ``min_damping``;
  built from :func:`modal_a` and :func:`mix`), for peak searches and model
  reduction. :func:`crandn`: a complex Gaussian array.
* fixture ``slycot``: the SLICOT oracle module, imported lazily with
  :func:`pytest.importorskip`. A test module never imports slycot at top
  level: it takes this fixture (or passes it on to its helpers), so that
  ``pytest -m "not slycot"`` collects and runs the suite on a machine
  without slycot (``tests/test_layers.py`` checks that collection).
* :func:`run_without_slycot`: runs Python code in a subprocess in which
  ``import slycot`` fails (``sys.modules['slycot'] = None``, as on a machine
  without it), and returns its standard output. slycot is a test oracle
  only; ``tests/test_layers.py::test_numerics_run_without_slycot`` uses this
  on every numerics module.

The markers ``slow`` and ``slycot`` are registered in ``pyproject.toml``.
A test that takes the ``slycot`` fixture (directly or through another
fixture), or whose source calls the oracle (``slycot.ab13dd``, a bare
``ab13dd(``/``sb10ad(`` of a module passed in, ``method="slycot"``,
``control.linfnorm``, ``control.hinfsyn``, a
``_slicot...`` helper) gets the ``slycot`` marker
automatically (:func:`pytest_collection_modifyitems`), so ``-m "not
slycot"`` runs the suite on a machine without the oracle.
"""
from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys

# The test command runs one worker per core (pytest-xdist); BLAS threads on
# top of that would oversubscribe the cores (OpenBLAS's threads spin while
# they wait). Set before numpy is first imported in this process (pytest's
# plugins do not import it); the kernels nbval starts inherit it. An explicit
# setting of the variable is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import control      # noqa: E402  (after the thread settings above)
import numpy as np  # noqa: E402
import pytest       # noqa: E402

import ordering     # tests/ordering.py: the longest files first

#: The preamble that makes slycot unimportable in a subprocess.
BLOCK_SLYCOT = "import sys; sys.modules['slycot'] = None\n"


def random_stable_ss(rng, n, p, m, *, d_scale=1.0, margin=0.5,
                     random_margin=False) -> control.StateSpace:
    """A seeded random stable system: ``A`` shifted so that Re(eig A) <= -margin.

    Parameters
    ----------
    rng : numpy.random.Generator or int
        The generator (or a seed for one). The draws are, in this order:
        ``A`` (n x n), then (if ``random_margin``) one uniform number added
        to the margin, then ``B`` (n x m), ``C`` (p x n), ``D`` (p x m); ``D``
        is always drawn and multiplied by ``d_scale`` (0 gives D = 0), so
        the stream does not depend on ``d_scale``.
    n, p, m : int
        States, outputs, inputs.
    d_scale : float, optional
        Scale of the feedthrough ``D`` (default 1).
    margin : float, optional
        Distance of the rightmost pole from the imaginary axis (default 0.5).
    random_margin : bool, optional
        Add ``rng.random()`` to the margin (poles further left by a random
        amount in [0, 1)).
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    A = rng.standard_normal((n, n))
    shift = margin + (rng.random() if random_margin else 0.0)
    if n:
        A -= (np.linalg.eigvals(A).real.max() + shift) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = d_scale * rng.standard_normal((p, m))
    return control.ss(A, B, C, D)


@pytest.fixture
def random_stable():
    """The factory :func:`random_stable_ss` (call it with a seed or a generator)."""
    return random_stable_ss


def crandn(rng, *shape):
    """A complex Gaussian array: ``standard_normal(shape) + 1j standard_normal(shape)``
    (the real part drawn first)."""
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def modal_a(rng, n, lo=-1.0, hi=2.0, *, min_damping=1e-2, complex_above=0.0,
            complex_fraction=0.5):
    """A block-diagonal stable ``A`` of real poles and complex pairs.

    Per mode, in this order: the natural frequency ``w0 = 10**uniform(lo,
    hi)``; (if another state is left and ``w0 > complex_above``) one uniform
    number, a complex pair when it is below ``complex_fraction``; for a pair
    its damping ``z = 10**uniform(log10(min_damping), 0)``, poles
    ``-z w0 +- j w0 sqrt(1 - z^2)``; else the real pole ``-w0``.
    """
    A = np.zeros((n, n))
    i = 0
    while i < n:
        w0 = 10 ** rng.uniform(lo, hi)
        if i + 1 < n and w0 > complex_above and rng.random() < complex_fraction:
            z = 10 ** rng.uniform(np.log10(min_damping), 0)
            re, im = -z * w0, w0 * np.sqrt(1 - z * z)
            A[i:i + 2, i:i + 2] = [[re, im], [-im, re]]
            i += 2
        else:
            A[i, i] = -w0
            i += 1
    return A


def mix(rng, A):
    """``T^-1 A T`` for a similarity ``T`` that is orthogonal (QR of a Gaussian
    matrix) plus a mild non-normal part, so ``A`` is not block diagonal."""
    n = A.shape[0]
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ (np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n))
    return np.linalg.solve(T, A @ T)


def random_modal_stable_ss(seed, n, p, m, *, lo=-1.0, hi=2.0, min_damping=1e-2,
                           complex_fraction=0.5, complex_above=0.0,
                           d_scale=1.0) -> control.StateSpace:
    """A seeded random stable system with a known spread of modes.

    Unlike :func:`random_stable_ss` (a Gaussian ``A`` shifted left), the
    poles are placed: natural frequencies log-uniform over ``[10^lo,
    10^hi]`` rad/s, lightly damped pairs down to ``min_damping``
    (:func:`modal_a`), mixed by :func:`mix`. This is what peak searches and
    model reduction need: resonances over decades.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        A seed (``default_rng(seed)``) or the generator itself (named
        ``seed`` so that the tests' case dicts ``dict(seed=..., n=..., p=...,
        m=...)`` can be passed as keywords). The draws are, in this order:
        the modes (:func:`modal_a`), the similarity (:func:`mix`), ``B`` (n x
        m), ``C`` (p x n), ``D`` (p x m, always drawn, times ``d_scale``).
    n, p, m : int
        States, outputs, inputs.
    lo, hi, min_damping, complex_fraction, complex_above : float, optional
        The modes (:func:`modal_a`).
    d_scale : float, optional
        Scale of the feedthrough (0 gives D = 0).
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    A = mix(rng, modal_a(rng, n, lo, hi, min_damping=min_damping,
                         complex_above=complex_above, complex_fraction=complex_fraction))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = d_scale * rng.standard_normal((p, m))
    return control.ss(A, B, C, D)


def shifted_a(rng, n, rightmost):
    """A Gaussian ``n x n`` matrix shifted by a multiple of the identity so
    that its rightmost eigenvalue has real part ``rightmost`` (a float), or
    one drawn uniformly from the pair ``rightmost = (low, high)`` (drawn
    after ``A``). Stable or unstable, as the interval says."""
    A = rng.standard_normal((n, n))
    top = rng.uniform(*rightmost) if np.ndim(rightmost) else rightmost
    A -= (np.max(np.linalg.eigvals(A).real) - top) * np.eye(n)
    return A


def random_generalized_plant(rng, n, m1, m2, p1, p2, *, rightmost=(-1.0, 1.0),
                             a_shift=None, d12_offset=0.0, d21_offset=0.0,
                             d11_scale=0.0, d22_scale=0.0) -> control.StateSpace:
    """A seeded random generalized plant ``[z; y] = P [w; u]`` for synthesis tests.

    D12 (z from u) and D21 (y from w) are drawn full (generically full rank,
    so the assumptions A1 to A4 of hinfsyn hold generically); D11 and D22
    are zero unless a scale is given.

    Parameters
    ----------
    rng : numpy.random.Generator or int
        The generator (or a seed for one). The draws are, in this order:
        ``A`` (n x n); (if ``a_shift`` is None and ``rightmost`` is a pair)
        one uniform number, the rightmost pole's real part; ``B``
        (n x (m1+m2)); ``C`` ((p1+p2) x n); D12 (p1 x m2); D21 (p2 x m1);
        then D11 (p1 x m1) only if ``d11_scale`` and D22 (p2 x m2) only if
        ``d22_scale`` is nonzero.
    n : int
        States.
    m1, m2 : int
        Disturbance inputs w and control inputs u (``ncon = m2``).
    p1, p2 : int
        Performance outputs z and measurements y (``nmeas = p2``).
    rightmost : float or (float, float), optional
        Real part of A's rightmost eigenvalue, or the interval it is drawn
        from uniformly (default (-1, 1): mildly unstable or stable). A is
        shifted by a multiple of the identity to put it there.
    a_shift : float, optional
        Instead of ``rightmost``: ``A = randn(n, n) / sqrt(n) - a_shift I``
        (eigenvalues roughly in a unit disc around ``-a_shift``).
    d12_offset, d21_offset : float, optional
        Added times ``eye`` to D12 and D21 (keeps them away from rank loss).
    d11_scale, d22_scale : float, optional
        Scale of a random D11 and D22 (default 0: zero, and not drawn).

    Returns
    -------
    control.StateSpace
        ``n`` states, ``m1 + m2`` inputs, ``p1 + p2`` outputs.
    """
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)
    if a_shift is not None:
        A = rng.standard_normal((n, n)) / np.sqrt(n) - a_shift * np.eye(n)
    else:
        A = shifted_a(rng, n, rightmost)
    B = rng.standard_normal((n, m1 + m2))
    C = rng.standard_normal((p1 + p2, n))
    D = np.zeros((p1 + p2, m1 + m2))
    D[:p1, m1:] = rng.standard_normal((p1, m2)) + d12_offset * np.eye(p1, m2)
    D[p1:, :m1] = rng.standard_normal((p2, m1)) + d21_offset * np.eye(p2, m1)
    if d11_scale:
        D[:p1, :m1] = d11_scale * rng.standard_normal((p1, m1))
    if d22_scale:
        D[p1:, m1:] = d22_scale * rng.standard_normal((p2, m2))
    return control.ss(A, B, C, D)


@pytest.fixture
def random_generalized():
    """The factory :func:`random_generalized_plant`."""
    return random_generalized_plant


@pytest.fixture(scope="session")
def slycot():
    """The slycot module (the SLICOT oracle); the test is skipped without it.

    Imported here, lazily, so that no test module imports slycot at top
    level: ``pytest -m "not slycot"`` then collects every module on a
    machine without slycot. A test that takes this fixture is marked
    ``slycot`` automatically.
    """
    return pytest.importorskip("slycot")


def run_without_slycot(code: str, timeout: float = 300) -> str:
    """Run ``code`` in a fresh interpreter where ``import slycot`` fails.

    Returns the standard output; a non-zero exit fails the calling test
    with the subprocess' standard error.
    """
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-c", BLOCK_SLYCOT + code],
                         capture_output=True, text=True, timeout=timeout, env=env)
    if out.returncode != 0:
        pytest.fail(f"the code failed without slycot:\n{out.stderr[-3000:]}")
    return out.stdout


#: What a test that really calls the oracle contains: a slycot routine, a
#: python-control method that runs SLICOT, or one of the tests' SLICOT helpers.
_ORACLE = re.compile(r"slycot\.\w|method=[\"']slycot|linfnorm|control\.hinfsyn|"
                     r"_slicot|slicot_|\bab13dd\(|\bsb10ad\(", re.IGNORECASE)


def pytest_configure(config):
    ordering.keep_our_order(config)


def pytest_collection_modifyitems(config, items):
    """Mark the tests that use the SLICOT oracle with ``slycot``; order the files.

    The files are handed out longest first (``tests/ordering.py``).
    """
    ordering.longest_first(items)
    for item in items:
        func = getattr(item, "function", None)
        if func is None or item.get_closest_marker("slycot"):
            continue
        if "slycot" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slycot)
            continue
        try:
            source = inspect.getsource(func)
        except (OSError, TypeError):
            continue
        if _ORACLE.search(source):
            item.add_marker(pytest.mark.slycot)
