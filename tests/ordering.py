"""The test command's order: the longest files first, so both cores end together.

Used by ``tests/conftest.py`` (its hooks call :func:`keep_our_order` and
:func:`longest_first`).

``pytest -n auto --dist loadfile`` (the README's command) hands whole files
to the workers, one at a time, in the order of the collection. Left to
itself, pytest-xdist sorts the files by their number of tests, which puts
the browser check (one test, 25 s) and the chapters (a dozen cells, up to a
minute) last: one core then works alone at the end. Here the files are
ordered by their measured time instead (``tests/durations.json``, written by
``benchmarks/suite.py`` from a run of the command), longest first; a file
not measured yet counts as the mean of those measured. The order of the
tests inside a file is kept, so a notebook's cells run in sequence.

(It is not a root ``conftest.py``: that would put the checkout on
``sys.path``, and CI's minimum-versions step must test the installed
package.) Only the order changes: every worker collects the same tests in the same
order (pytest-xdist checks this), and a serial run is not affected.
"""
from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DURATIONS = ROOT / "tests" / "durations.json"


def keep_our_order(config):
    """Turn off pytest-xdist's sort of the files by their number of tests."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def _measured() -> dict[str, float]:
    try:
        return {k: float(v) for k, v in json.loads(DURATIONS.read_text()).items()}
    except (OSError, ValueError, AttributeError):
        return {}


def longest_first(items):
    """Sort ``items`` by their file's measured time, longest first (stable)."""
    measured = _measured()
    if not measured:
        return
    unknown = sum(measured.values()) / len(measured)
    first_seen: dict[str, int] = {}
    for item in items:
        first_seen.setdefault(str(Path(item.path).relative_to(ROOT))
                              if Path(item.path).is_relative_to(ROOT) else str(item.path),
                              len(first_seen))

    def key(item):
        path = Path(item.path)
        name = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
        return (-measured.get(name, unknown), first_seen[name])

    items.sort(key=key)     # stable: a file's tests keep their order
