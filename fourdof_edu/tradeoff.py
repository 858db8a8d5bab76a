"""Tradeoff maps: sweep two weights and see control against diagnosis.

Thesis 6.4 and 7 say that the weights trade control against diagnosis:
weigh the control too much and the alarm fires on reference changes
(Figure 35); weigh the diagnosis too much and the control suffers. A
*tradeoff map* makes this visible. :func:`tradeoff_map` redesigns a design
on a grid of two of its slider parameters (:func:`fourdof_edu.explore.parameters`),
each point exactly as :func:`fourdof_edu.explore.explore` does it, and
records the control performance (tracking error after the reference step,
pendulum sway), the diagnosis performance (detection delay, false alarms
and false alarms on the reference) and mu. :func:`plot_tradeoff` draws one
of them as a map with the thesis' designs marked, next to the cloud of
control against diagnosis performance.

The grid points are independent, so the sweep runs in parallel over the
machine's cores (one process per core, each with single-threaded BLAS), or
on any :class:`concurrent.futures.Executor` (``executor=``), for instance a
Dask cluster's ``Client(...).get_executor()``; the result does not depend on
where the points ran (each point is the same computation; numpy and OpenBLAS
may round the last bit differently in another process). A sweep is silent unless asked for progress
(``progress=True``: a bar in a notebook, a line per design elsewhere).
"""
from __future__ import annotations

import json
import math
import multiprocessing
import os
import time
import warnings
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

import matplotlib.pyplot as plt
import numpy as np

from fourdof_edu import cache as _cache
from fourdof_edu._validate import as_real_vector, describe
from fourdof_edu.designs import load_spec, names
# (the package's name fourdof_edu.explore is the function; the module's
# names are imported from the module itself)
from fourdof_edu.explore import explore, parameter_values, parameters
# the notebook's progress bar (progress=True) is the one piece of the
# notebook front end a tradeoff map uses: it lives in widgets
from fourdof_edu.widgets import ProgressBar, in_kernel

__all__ = ["METRICS", "TradeoffMap", "tradeoff_map", "thesis_points",
           "plot_tradeoff", "ProgressBar"]

#: What each grid point records (the keys of ``explore(...).numbers``).
METRICS = ("tracking_error", "pendulum_sway", "detection_delay", "missed",
           "not_tracking", "false_alarms", "reference_alarms", "mu_peak", "gamma",
           "controller_order")

_LABELS = {
    "tracking_error": "tracking error RMS after the reference step",
    "pendulum_sway": "pendulum sway max |theta| (rad)",
    "detection_delay": "detection delay (s)",
    "missed": "missed faults",
    "not_tracking": "alarms that detect but do not track",
    "false_alarms": "false alarms",
    "reference_alarms": "false alarms on the reference",
    "all_false_alarms": "false alarms, all kinds",
    "mu_peak": "mu peak",
    "gamma": "gamma",
    "controller_order": "controller order",
}

#: Thread pools of the numerical libraries, limited to one thread in the
#: workers: the sweep already uses every core, and threads fighting over the
#: cores make it slower.
_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                     "MKL_NUM_THREADS")

#: A failed synthesis or simulation is recorded, not raised: these are the
#: errors a weight choice can cause (SynthesisError and SimulationError are
#: RuntimeErrors, AssumptionError and LinAlgError ValueErrors).
_RECORDED = (ValueError, RuntimeError, ArithmeticError)


@dataclass(frozen=True)
class TradeoffMap:
    """A sweep of a design over two weight parameters.

    Attributes
    ----------
    name : str
        The design.
    x, y : str
        The two parameters (see :func:`fourdof_edu.explore.parameters`).
    x_values, y_values : numpy.ndarray
        The grid; the arrays below have shape ``(len(y_values), len(x_values))``
        (row ``i`` is ``y_values[i]``), as ``matplotlib.pcolormesh`` wants.
    method : str
        ``'hinf'`` or ``'dk'``.
    values : dict of str -> numpy.ndarray
        One float array per entry of :data:`METRICS`; NaN where the point
        failed, where the number does not exist (the sway of a design
        without a pendulum) or where an alarm missed its fault
        (``detection_delay``).
    failed : numpy.ndarray of bool
        Where the synthesis or the simulation failed.
    messages : tuple of tuple of str
        Per point: the error of a failed point, the warnings of the others
        ('' when there were none).
    marks : dict
        Label -> ``(x, y, note)``: where the thesis' designs sit in this
        plane (:func:`thesis_points`).
    seconds : float
        Wall-clock time of the sweep.
    processes : int
        Number of processes that ran it (with an executor, its number of
        workers, 0 if it does not say).
    """

    name: str
    x: str
    y: str
    x_values: np.ndarray
    y_values: np.ndarray
    method: str
    values: dict
    failed: np.ndarray
    messages: tuple
    marks: dict = field(default_factory=dict)
    seconds: float = 0.0
    processes: int = 1

    def __repr__(self) -> str:
        # a few lines, not the arrays
        ok = int((~self.failed).sum())
        alarms = self.metric("all_false_alarms")
        mu = self.values["mu_peak"]
        lines = [f"TradeoffMap: {self.name} ({self.method}), {self.y_values.size} "
                 f"{self.y} x {self.x_values.size} {self.x}, {ok} of "
                 f"{self.failed.size} designs succeeded"]
        if ok:
            lines.append(f"  mu peak {np.nanmin(mu):.3g} to {np.nanmax(mu):.3g}; "
                         f"false alarms {np.nanmin(alarms):.0f} to "
                         f"{np.nanmax(alarms):.0f}")
        lines.append(f"  {self.seconds:.1f} s on {self.processes} process(es); "
                     "plot_tradeoff(map) draws it")
        return "\n".join(lines)

    def metric(self, key: str) -> np.ndarray:
        """One metric as a ``(len(y_values), len(x_values))`` array.

        ``key`` is an entry of :data:`METRICS` or ``'all_false_alarms'``
        (false alarms of both kinds).
        """
        if key == "all_false_alarms":
            return self.values["false_alarms"] + self.values["reference_alarms"]
        if key not in self.values:
            raise ValueError(
                f"Parameter metric should be one of {', '.join(METRICS)} or "
                f"'all_false_alarms', but got {describe(key)}.")
        return self.values[key]


def _sweep_point(task):
    """One grid point: explore without the figure, errors recorded.

    A module-level function so that worker processes (and the workers of
    any executor, which receive it pickled by reference) can run it.
    """
    name, method, point = task
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            numbers = explore(name, method=method, figure=False,
                                      **point).numbers
        except _RECORDED as err:
            return None, f"{type(err).__name__}: {err}"
    text = "; ".join(dict.fromkeys(str(w.message) for w in caught))
    return {k: numbers[k] for k in METRICS}, text


def _point_key(task) -> str:
    # one grid point is decided by the task, the design file and the
    # library's code
    name, method, point = task
    return ":".join(["tradeoff-point", name, method,
                     json.dumps(sorted(point.items())), _spec_text(name),
                     _cache.code_fingerprint()])


def _spec_text(name) -> str:
    return json.dumps(load_spec(name), sort_keys=True)


def _cached_point(task):
    """:func:`_sweep_point` through the design cache (where it is on)."""
    if _cache.location() is None:
        return _sweep_point(task)
    return _cache.cached(_point_key(task), lambda: _sweep_point(task))


def _all_cached(tasks) -> bool:
    """Whether every point of a sweep is in the design cache already."""
    return _cache.location() is not None and all(
        _cache.contains(_point_key(t)) for t in tasks)


class _TextProgress:
    """A line per finished design on a stream (stderr by default)."""

    def __init__(self, stream=None):
        self.stream = stream

    def __call__(self, done, total, point, numbers, message):
        stream = self.stream if self.stream is not None else sys.stderr
        where = ", ".join(f"{k}={v:.4g}" for k, v in point.items())
        if numbers is None:
            what = f"failed: {message}"
        else:
            what = (f"mu {numbers['mu_peak']:.3g}, false alarms "
                    f"{numbers['false_alarms']}+{numbers['reference_alarms']}")
        print(f"[{done}/{total}] {where}: {what}", file=stream, flush=True)


def _reporter(progress):
    """The callable behind ``progress=``: None when silent."""
    if progress is None or progress is False:
        return None
    if progress is True:
        if in_kernel():
            try:
                return ProgressBar("tradeoff map")
            except ImportError:
                pass          # a kernel without ipywidgets: lines instead
        return _TextProgress()
    if progress == "text":
        return _TextProgress()
    if callable(progress):
        return progress
    raise ValueError(
        "Parameter progress should be False or None (silent), True (a bar in "
        "a notebook, a line per design elsewhere), 'text' (a line per design "
        "on stderr) or a callable progress(done, total, point, numbers, "
        f"message), but got {describe(progress)}.")


def _context():
    """Where the workers come from: a fork server that has loaded the library.

    The server is a fresh interpreter started once per session with the
    thread variables at 1, which it reads when it loads numpy; each worker
    is a fork of it, so it starts at once, with the library loaded and
    single-threaded BLAS. (Forking this process would copy its thread pools,
    and spawning would load the library again in every worker of every
    sweep, which takes longer than a few grid points.)
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")     # pragma: no cover
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["fourdof_edu.explore"])
    return ctx


def _on_executor(pool, tasks, report):
    """Every task on ``pool``, the results in the order of the tasks."""
    futures = {pool.submit(_cached_point, t): n for n, t in enumerate(tasks)}
    results = [None] * len(tasks)
    # as_completed reports each point when it finishes; the results are
    # placed by their index, so the map is the serial one
    for done, fut in enumerate(as_completed(futures), start=1):
        n = futures[fut]
        results[n] = fut.result()
        if report is not None:
            report(done, len(tasks), tasks[n][2], *results[n])
    return results


def _run(tasks, processes, executor=None, report=None):
    if executor is not None:
        return _on_executor(executor, tasks, report)
    if processes == 1 or _all_cached(tasks):
        # a sweep read back from the cache takes less time than starting
        # the worker processes would
        results = []
        for n, t in enumerate(tasks, start=1):
            results.append(_cached_point(t))
            if report is not None:
                report(n, len(tasks), t[2], *results[-1])
        return results
    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    os.environ.update({k: "1" for k in _THREAD_VARIABLES})
    try:
        with ProcessPoolExecutor(max_workers=processes,
                                 mp_context=_context()) as pool:
            return _on_executor(pool, tasks, report)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _grid(values, name: str) -> np.ndarray:
    arr = as_real_vector(values, name, allow_empty=False)
    if np.any(arr <= 0):
        raise ValueError(
            f"Parameter {name} should hold positive weight parameters, but "
            f"its smallest entry is {arr.min()!r}.")
    return arr


def _check_parameter(name, value, role, params):
    if not isinstance(value, str) or value not in params:
        raise ValueError(
            f"Parameter {role} should name a weight parameter of design "
            f"{name!r}, one of {', '.join(params)}, but got {describe(value)}.")


def thesis_points(name: str, x: str, y: str) -> dict:
    """Where the thesis' designs sit in the ``(x, y)`` plane of a design.

    Every design with the same plant and interconnection as ``name`` whose
    weights can all be written in ``name``'s parameters
    (:func:`fourdof_edu.explore.parameter_values`) gives a point; its note
    lists the other parameters in which it differs. A design with a weight
    of another shape (a constant where ``name`` has a filter) is left out:
    no parameter values give it.

    Parameters
    ----------
    name : str
        The design whose parameters span the plane.
    x, y : str
        Two of its parameters.

    Returns
    -------
    dict
        ``'design (thesis section)' -> (x value, y value, note)``.

    Examples
    --------
    >>> pts = thesis_points('pendulum-input', 'Wc0_gain', 'Wc0_corner')
    >>> pts['pendulum-overweighted (6.4, Figure 35)'][:2]
    (500.0, 0.1)
    """
    params = parameters(name)
    _check_parameter(name, x, "x", params)
    _check_parameter(name, y, "y", params)
    base = load_spec(name)
    same = ("plant", "systems", "inputvar", "outputvar", "input_to", "blk")
    out = {}
    for other in names():
        spec = load_spec(other)
        if any(spec.get(k) != base.get(k) for k in same):
            continue
        pv = parameter_values(other, name)
        if None in pv.values():
            # a weight of another shape (a constant W_a, a low-pass W_d):
            # no parameter values give that design, so it is no point here
            continue
        differs = [f"{k}={v:.3g}" for k, v in pv.items()
                   if k not in (x, y) and not math.isclose(
                       v, params[k].default, rel_tol=1e-9)]
        note = ("also " + ", ".join(differs)) if differs else ""
        # 'pendulum-input (6.2.1, Figure 29)': the section and the figure
        where = ", ".join(part.strip() for part in spec["thesis"].split(",")[:2])
        out[f"{other} ({where})"] = (float(pv[x]), float(pv[y]), note)
    return out


def _check_tradeoff_args(name, x, y, x_values, y_values, method, processes,
                         executor):
    """Check :func:`tradeoff_map`'s arguments before any design.

    Returns the two grids and the number of processes.
    """
    params = parameters(name)
    _check_parameter(name, x, "x", params)
    _check_parameter(name, y, "y", params)
    if x == y:
        raise ValueError(f"Parameters x and y are both {x!r}: a map needs two "
                         "different parameters.")
    if method not in ("hinf", "dk"):
        raise ValueError(f"Parameter method should be 'hinf' or 'dk', but got "
                         f"{describe(method)}.")
    xs, ys = _grid(x_values, "x_values"), _grid(y_values, "y_values")
    if executor is not None:
        if not isinstance(executor, Executor):
            raise TypeError(
                "Parameter executor should be a concurrent.futures.Executor "
                "(e.g. dask.distributed.Client(...).get_executor()), but got "
                f"{describe(executor)}.")
        if processes is not None:
            raise ValueError(
                f"Parameters processes ({processes!r}) and executor were both "
                "given; the executor decides where the points run: leave "
                "processes out.")
    if processes is None:
        processes = os.cpu_count() or 1
    if (isinstance(processes, bool) or not isinstance(processes, (int, np.integer))
            or processes < 1):
        raise ValueError(f"Parameter processes should be a positive integer "
                         f"(or None for every core), but got {describe(processes)}.")
    return xs, ys, processes


def tradeoff_map(name: str, x: str, y: str, x_values, y_values, *,
                 method: str = "hinf", processes=None, executor=None,
                 progress=None) -> TradeoffMap:
    """Redesign a design on a grid of two weight parameters.

    Parameters
    ----------
    name : str
        A design name, see :func:`fourdof_edu.designs.names`.
    x, y : str
        Two different parameters of :func:`fourdof_edu.explore.parameters`,
        e.g. ``'Wc1_gain'`` (the arm-position weight) and ``'Wd_gain'``.
    x_values, y_values : array_like
        Positive values of each (the others keep the design file's values).
    method : {'hinf', 'dk'}
        The synthesis at each point, as in :func:`fourdof_edu.explore.explore`.
    processes : int, optional
        Number of worker processes; default ``os.cpu_count()``. With 1 the
        sweep runs in this process. Not with ``executor``.
    executor : concurrent.futures.Executor, optional
        Where the grid points run instead: any executor, e.g. a
        ``ThreadPoolExecutor``, a ``ProcessPoolExecutor`` or a Dask cluster's
        ``dask.distributed.Client(address).get_executor()``. Its workers need
        fourdof_edu installed. The caller owns it (it is not shut down).
    progress : bool, 'text' or callable, optional
        Silent by default (``None`` or ``False``), as in scripts and tests.
        ``True``: a progress bar in a Jupyter notebook (with ipywidgets), a
        line per finished design on stderr elsewhere; ``'text'``: always the
        lines. A callable is called after each design as
        ``progress(done, total, point, numbers, message)`` (``point`` the
        parameter values, ``numbers`` the metrics or None if the design
        failed, ``message`` the error or the warnings).

    Returns
    -------
    TradeoffMap
        A point whose synthesis or simulation fails is recorded in
        ``failed`` and ``messages`` (its numbers are NaN); the sweep goes on.

    Raises
    ------
    ValueError
        For an unknown design, parameter or method, equal ``x`` and ``y``,
        values that are not positive, or both ``processes`` and
        ``executor``.
    TypeError
        If ``executor`` is not a :class:`concurrent.futures.Executor`.

    Examples
    --------
    >>> m = tradeoff_map('pendulum-input', 'Wc1_gain', 'Wd_gain',
    ...                  [1.0, 30.0], [1.0], processes=1)
    >>> m.metric('reference_alarms')          # Figure 35 at Wc1_gain = 30
    array([[0., 3.]])

    With a line per design (here on stdout, to show it):

    >>> m = tradeoff_map('pendulum-input', 'Wc1_gain', 'Wd_gain', [30.0],
    ...                  [1.0], processes=1, progress=_TextProgress(sys.stdout))
    ... # doctest: +ELLIPSIS
    [1/1] Wc1_gain=30, Wd_gain=1: mu ..., false alarms 0+3

    On a Dask cluster (``pip install 'fourdof_edu[dask]'``; the address of
    its scheduler):

    >>> from dask.distributed import Client                # doctest: +SKIP
    >>> with Client('tcp://scheduler:8786') as client:     # doctest: +SKIP
    ...     m = tradeoff_map('pendulum-input', 'Wc1_gain', 'Wd_gain',
    ...                      np.logspace(0, 1.5, 20), np.logspace(-0.5, 0.5, 20),
    ...                      method='dk', executor=client.get_executor())
    """
    xs, ys, processes = _check_tradeoff_args(name, x, y, x_values, y_values,
                                             method, processes, executor)
    report = _reporter(progress)
    tasks = [(name, method, {x: float(xv), y: float(yv)})
             for yv in ys for xv in xs]
    processes = int(min(processes, len(tasks)))
    t0 = time.perf_counter()
    results = _run(tasks, processes, executor, report)
    seconds = time.perf_counter() - t0
    if executor is not None:
        processes = _workers(executor)

    shape = (ys.size, xs.size)
    values = {k: np.full(shape, np.nan) for k in METRICS}
    failed = np.zeros(shape, dtype=bool)
    messages = [["" for _ in xs] for _ in ys]
    for n, (numbers, text) in enumerate(results):
        i, j = divmod(n, xs.size)
        messages[i][j] = text
        if numbers is None:
            failed[i, j] = True
            continue
        for k in METRICS:
            v = numbers[k]
            values[k][i, j] = np.nan if v is None else float(v)
    return TradeoffMap(name=name, x=x, y=y, x_values=xs, y_values=ys,
                       method=method, values=values, failed=failed,
                       messages=tuple(tuple(row) for row in messages),
                       marks=thesis_points(name, x, y), seconds=seconds,
                       processes=processes)


def _workers(executor) -> int:
    """How many workers an executor has, as far as it says (0 if unknown)."""
    n = getattr(executor, "_max_workers", None)       # the standard pools
    if isinstance(n, int):
        return n
    client = getattr(executor, "_client", None)       # dask's ClientExecutor
    try:
        return len(client.scheduler_info()["workers"])
    except Exception:                   # any other executor: not known
        return 0


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around log-spaced centres (geometric midpoints)."""
    lv = np.log10(values)
    if lv.size == 1:
        return 10.0 ** np.array([lv[0] - 0.5, lv[0] + 0.5])
    mid = (lv[1:] + lv[:-1]) / 2
    return 10.0 ** np.concatenate(([2 * lv[0] - mid[0]], mid,
                                   [2 * lv[-1] - mid[-1]]))


def plot_tradeoff(tmap: TradeoffMap, metric: str = "all_false_alarms", ax=None,
                  *, control: str = "tracking_error",
                  diagnosis: str = "detection_delay"):
    """A tradeoff map and the control-against-diagnosis cloud.

    Left: ``metric`` over the two parameters (log axes), failed points
    crossed out, the thesis' designs marked (:func:`thesis_points`); with
    few points each cell shows its value. Right: every grid point as control
    performance (``control``, x-axis) against diagnosis performance
    (``diagnosis``, y-axis), coloured by the number of false alarms of both
    kinds; points that coincide with a thesis design are labelled. Down and
    to the left is better on both; the edge of the cloud is the tradeoff.

    Parameters
    ----------
    tmap : TradeoffMap
    metric : str
        What the map shows: an entry of :data:`METRICS` or
        ``'all_false_alarms'``.
    ax : pair of matplotlib Axes, optional
        Where to draw the map and the cloud.
    control, diagnosis : str
        The metrics on the axes of the cloud.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> m = tradeoff_map('pendulum-input', 'Wc1_gain', 'Wd_gain',
    ...                  [1.0, 30.0], [1.0], processes=1)
    >>> fig = plot_tradeoff(m)
    >>> fig.axes[0].get_legend().get_texts()[0].get_text()
    'pendulum-input (6.2.1, Figure 29)'
    """
    if not isinstance(tmap, TradeoffMap):
        raise TypeError(f"Parameter tmap should be a TradeoffMap from "
                        f"tradeoff_map(...), but got {describe(tmap)}.")
    data = tmap.metric(metric)
    cx, cy = tmap.metric(control), tmap.metric(diagnosis)
    alarms = tmap.metric("all_false_alarms")
    if ax is None:
        fig, (ax_map, ax_cloud) = plt.subplots(1, 2, figsize=(11.0, 5.2),
                                               layout="constrained")
    else:
        axes = list(ax) if isinstance(ax, (list, tuple, np.ndarray)) else None
        if axes is None or len(axes) != 2:
            raise ValueError("Parameter ax should be a pair of Axes (the map "
                             f"and the cloud), but got {describe(ax)}.")
        ax_map, ax_cloud = axes
        fig = ax_map.figure

    mesh = ax_map.pcolormesh(_edges(tmap.x_values), _edges(tmap.y_values),
                             np.ma.masked_invalid(data), cmap="viridis")
    fig.colorbar(mesh, ax=ax_map, label=_LABELS.get(metric, metric),
                 fraction=0.06, pad=0.02)
    ax_map.set_xscale("log")
    ax_map.set_yscale("log")
    X, Y = np.meshgrid(tmap.x_values, tmap.y_values)
    if data.size <= 64:
        # each cell's value, dark on the light end of the colour map
        for xv, yv, v in zip(X.ravel(), Y.ravel(), data.ravel()):
            if np.isfinite(v):
                ax_map.text(xv, yv, f"{v:.3g}", ha="center", va="center",
                            fontsize=7,
                            color="k" if mesh.norm(v) > 0.6 else "w")
    if tmap.failed.any():
        ax_map.plot(X[tmap.failed], Y[tmap.failed], "rx", ms=9, ls="none",
                    label="synthesis or simulation failed")
    markers = ["*", "P", "D", "X", "s", "^", "v", "o"]
    for k, (label, (mx, my, note)) in enumerate(tmap.marks.items()):
        ax_map.plot(mx, my, marker=markers[k % len(markers)], ms=11, ls="none",
                    color="orange", mec="k",
                    label=label + (f"\n  {note}" if note else ""))
    if tmap.marks or tmap.failed.any():
        ax_map.legend(fontsize=7, loc="upper center",
                      bbox_to_anchor=(0.5, -0.16), ncol=1, frameon=False)
    ax_map.set_xlabel(tmap.x)
    ax_map.set_ylabel(tmap.y)
    ax_map.set_title(f"{tmap.name} ({tmap.method}): {_LABELS.get(metric, metric)}",
                     fontsize=9)

    ok = ~tmap.failed & np.isfinite(cx) & np.isfinite(cy)
    sc = ax_cloud.scatter(cx[ok], cy[ok], c=alarms[ok], cmap="plasma",
                          edgecolors="k", s=36)
    fig.colorbar(sc, ax=ax_cloud, label=_LABELS["all_false_alarms"],
                 fraction=0.06, pad=0.02)
    for label, (mx, my, note) in tmap.marks.items():
        if note:          # the grid point is not that design: leave it out
            continue
        hit = (np.isclose(X, mx, rtol=1e-9) & np.isclose(Y, my, rtol=1e-9)
               & ok)
        for i, j in zip(*np.nonzero(hit)):
            ax_cloud.plot(cx[i, j], cy[i, j], marker="*", ms=14, ls="none",
                          mfc="none", mec="orange", mew=1.5)
            text = ax_cloud.annotate(label.split(" (")[0], (cx[i, j], cy[i, j]),
                                     textcoords="offset points", xytext=(-8, 8),
                                     ha="right", fontsize=7)
            text.set_in_layout(False)    # a label near the edge keeps the layout
    ax_cloud.set_xlabel(_LABELS.get(control, control))
    ax_cloud.set_ylabel(_LABELS.get(diagnosis, diagnosis))
    ax_cloud.set_title("control against diagnosis (lower left is better)",
                       fontsize=9)
    ax_cloud.grid(True, alpha=0.3)
    return fig
