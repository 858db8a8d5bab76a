"""Shared test helpers and fixtures.

* :func:`random_stable_ss` (fixture ``random_stable``): THE seeded random
  stable state-space system of the test suite. Import the function
  (``from conftest import random_stable_ss``) where a module-level helper
  needs it, or take the fixture in a test.
* :func:`run_without_slycot`: runs Python code in a subprocess in which
  ``import slycot`` fails (``sys.modules['slycot'] = None``, as on a machine
  without it), and returns its standard output. slycot is a test oracle
  only; ``tests/test_layers.py::test_numerics_run_without_slycot`` uses this
  on every numerics module.

The markers ``slow`` and ``slycot`` are registered in ``pyproject.toml``.
A test whose source calls the oracle (``slycot.ab13dd``,
``method="slycot"``, ``control.linfnorm``, ``control.hinfsyn``, a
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

import control
import numpy as np
import pytest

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
                     r"_slicot|slicot_", re.IGNORECASE)


def pytest_collection_modifyitems(config, items):
    """Mark the tests that use the SLICOT oracle with ``slycot``."""
    for item in items:
        func = getattr(item, "function", None)
        if func is None or item.get_closest_marker("slycot"):
            continue
        try:
            source = inspect.getsource(func)
        except (OSError, TypeError):
            continue
        if _ORACLE.search(source):
            item.add_marker(pytest.mark.slycot)
