"""Command line: ``fourdof-edu reproduce NAME [NAME ...] --out DIR [--jobs N]``.

Also ``python -m fourdof_edu ...``. ``fourdof-edu list`` lists the designs,
``fourdof-edu --version`` prints the version.

For each design it synthesises the controller (DK-iteration with the
design's settings), simulates the thesis scenario and writes ``DIR/NAME/``:

``weights.png``, ``mu.png``, ``scenario.png``, ``simulation.png``
    thesis-style figures (weights as in Figure 22, mu bounds, the reference
    and fault of Figure 23, outputs on top and alarms below);
``summary.json``
    gamma, mu peak, controller order, the DK history and the alarm metrics,
    with per alarm whether it *tracks* its fault (``correlation``,
    ``relative_error``, ``sign_consistent``, ``tracking`` against the ideal
    alarm ``W_d f``; a threshold crossing alone is not a success) and one
    line in words per alarm (``alarm_verdicts``); a ``units`` block (the
    unit of every quantity and of every CSV column), a ``definitions``
    block (what the tracking fields mean) and a ``provenance`` block
    (package and dependency versions, the date in UTC and the command);
``simulation.csv``
    columns ``t_s``, then ``r1..``, ``f1..``, ``y1..``, ``u1..``, ``a1..``
    with their unit as a suffix (``y1_rad``, ``u1_m_per_s2``; none for a
    dimensionless signal);
``simulation_reduced.csv``, ``simulation_sampled.csv``, ``implementation.png``
    the same scenario with the reduced controller, and with the reduced
    controller sampled (zero-order hold) under seeded measurement noise
    (:mod:`fourdof_edu.implementation`; its numbers are in
    ``summary.json["implementation"]``).

Channels, alarms and faults are numbered from 1 in every output (the
figures, the messages, the CSV columns and ``summary.json``). Numbers in
``summary.json`` are rounded to 8 significant digits.

Every argument, every design file and the output folder are checked before
any computation: a problem is one line ``error: ...`` on stderr and exit
status 2. A folder that already holds files is never overwritten without
``--force``. The design folders are not made up front: each design is
written into a hidden folder beside its own, ``DIR/.NAME.partial-PID``, and
renamed to ``DIR/NAME`` when complete (with ``--force``, an old folder is
replaced only then), so a design that fails, is stopped or never starts
leaves no folder, empty or half-written. The design cache folder is checked
once too: if it cannot be written, one line ``warning: ...`` says so (the
worker processes do not repeat it).

The designs run in parallel, one worker process per design at a time:
``--jobs N`` processes (``N`` in digits; default: the CPUs this process may
use, ``len(os.sched_getaffinity(0))`` or ``os.cpu_count()``, and never more
than the designs given). At most ``N`` designs are handed to the workers at
a time, the next one when one finishes. The workers come from a fork server
(not a fork of this process: its matplotlib and BLAS state stay here), draw
with matplotlib's Agg backend and run single-threaded BLAS
(``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` are 1
unless already set). A worker keeps a design's progress lines and hands
them back when the design finishes; they are printed as one block under a
line ``done K of N: NAME (T s)`` (``failed ...`` for a design that failed),
so the lines of two designs never interleave. The files written are the
same as with ``--jobs 1``, which runs the designs one after another in this
process, printing as it goes; only the times (``run_time``, the DK
history's ``seconds``) and the provenance (date, the command) differ.

Stopping: Ctrl-C, SIGTERM and SIGHUP stop the workers and remove the
folders of the designs they were writing; one line on stderr says which
designs were written and which were stopped or not started (``interrupted:
written pendulum-input; stopped pendulum-nd``). Nothing outlives the
command: if this process is killed outright (SIGKILL, the out-of-memory
killer), each worker notices within about half a second that it has ended
(also while it is not yet reaped), removes its unfinished folder and exits;
the fork server and the resource tracker end with the last worker. No design
is written afterwards, and the command's stdout and stderr are closed.

Exit status: 0 when every design is written; 1 when a design cannot be
synthesised or simulated (one line ``error: design NAME: ...`` on stderr,
no folder left for it; the designs after it are not started, those already
running in other workers are finished and written); 2 for a bad argument,
design file or output folder (nothing computed); 130 on Ctrl-C, 143 on
SIGTERM and 129 on SIGHUP (128 + the signal's number; the workers are
stopped).
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib.metadata
import io
import json
import math
import multiprocessing
import multiprocessing.forkserver
import multiprocessing.resource_tracker
import os
import platform
import re
import select
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

import fourdof_edu
from fourdof_edu import cache, designs, plotting
from fourdof_edu.diagnosis import (TRACKING_MAX_RELATIVE_ERROR,
                                   TRACKING_MIN_CORRELATION)
from fourdof_edu.implementation import implement
from fourdof_edu.hinf import AssumptionError, SynthesisError
from fourdof_edu.simulate import SimulationError

#: Significant digits of the numbers in summary.json: enough for every
#: quantity reported, and no binary noise such as 115.60000000000001.
DIGITS = 8

#: The distributions whose versions summary.json records.
DEPENDENCIES = ("numpy", "scipy", "control", "matplotlib")

#: A design that fails with one of these is reported (exit status 1), not a crash.
DESIGN_ERRORS = (SynthesisError, AssumptionError, SimulationError)

#: The numerical libraries' thread pools, one thread in each worker process
#: (unless the user set them): the workers already use the cores, and BLAS
#: threads fighting over them make every design slower.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class UsageError(Exception):
    """A bad argument, design file or output folder, found before any work."""


def _round(x: float) -> float:
    return float(f"{x:.{DIGITS}g}") if x != 0 else 0.0


def _jsonable(x):
    """``x`` with numpy types made plain and floats rounded to :data:`DIGITS`."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer, int)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return _round(x) if math.isfinite(x) else str(x)
    return x


def _count_from_one(metrics: dict) -> dict:
    """An ``AlarmMetrics.as_dict()`` with alarms, faults and channels from 1.

    The library indexes from 0 (Python); the files count from 1 like the
    CSV columns (``a1``, ``f1``) and the figures.
    """
    def fix(x):
        if isinstance(x, dict):
            out = {}
            for k, v in x.items():
                if k in ("channel", "fault") and isinstance(v, (int, np.integer)) \
                        and not isinstance(v, bool):
                    out[k] = int(v) + 1
                elif k == "fault_locations" and v is not None:
                    out[k] = [[loc[0], int(loc[1]) + 1] for loc in v]
                else:
                    out[k] = fix(v)
            return out
        if isinstance(x, list):
            return [fix(v) for v in x]
        return x
    return fix(metrics)


def provenance(command: str | None = None) -> dict:
    """Package and dependency versions, the date (UTC) and the command."""
    deps = {}
    for dist in DEPENDENCIES:
        try:
            deps[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            deps[dist] = None
    return {"package": "fourdof_edu", "version": fourdof_edu.__version__,
            "python": platform.python_version(), "dependencies": deps,
            "date": datetime.datetime.now(datetime.timezone.utc)
                    .isoformat(timespec="seconds"),
            "command": command}


def csv_columns(design, sim) -> tuple[list[str], dict]:
    """The CSV header of a run of ``design`` and the unit of each column."""
    units = design.units(sim.scenario)
    header, _ = sim.as_table(units)
    flat = [units["t"]] + [u for k in ("r", "f", "y", "u", "a") for u in units[k]]
    return header, dict(zip(header, flat))


def _units(design, sim) -> dict:
    _, columns = csv_columns(design, sim)
    alarm = sorted(set(design.units(sim.scenario)["a"])) or ["1"]
    alarm = alarm[0] if len(alarm) == 1 else "the unit of each alarm (see the CSV columns)"
    y = sorted(set(design.units(sim.scenario)["y"]))
    return {
        "gamma": "1", "mu_peak": "1", "mu_peak_lower_bound": "1",
        "mu_peak_on_grid": "1", "mu_lower_peak": "1",
        "mu_peak_frequency": "rad/s",
        "threshold": alarm,
        "alarm_metrics": {"detection_delay": "s", "start": "s", "stop": "s",
                          "window": "s", "peak": alarm, "threshold": alarm,
                          "peak_while_fault": alarm, "peak_without_fault": alarm,
                          "correlation": "1", "relative_error": "1"},
        "dk.history": {"gamma": "1", "mu_peak": "1", "mu_peak_frequency": "rad/s",
                       "seconds": "s"},
        "implementation": {"sampling_period": "s", "bandwidth": "rad/s",
                           "sampled_threshold": alarm,
                           "noise.std": y[0] if len(y) == 1 else "the unit of each output",
                           "noise.bandwidth": "rad/s"},
        "run_time": "s",
        "simulation.csv": columns,
        # the reduced and sampled runs are the same signals, so the same columns
        "simulation_reduced.csv": columns,
        "simulation_sampled.csv": columns,
        "numbering": "alarms, faults and channels count from 1, as in the CSV "
                     "columns (a1 is the first alarm, f1 the first fault)",
    }


def definitions() -> dict:
    """What the alarm fields of ``summary.json`` mean, in words."""
    return {
        "fault_window": "for each alarm, the samples from `window` s before its "
                        "fault first becomes nonzero to the last sample where the "
                        "fault is present (nonzero, or changed within `window` s)",
        "ideal_alarm": "what a perfect alarm shows for its fault: the alarm target "
                       "filter (W_d, times alarm_gain) applied to the fault signal",
        "correlation": "Pearson correlation of the alarm with its ideal alarm over "
                       "the fault window; null where not judged",
        "relative_error": "||a - a_ideal||_2 / ||a_ideal||_2 over the fault window "
                          "(1 for an alarm that stays at zero); null where not judged",
        "sign_consistent": "the alarm's first detection has the sign of the ideal "
                           "alarm at its own first threshold crossing",
        "tracking": "detected and sign_consistent and correlation >= "
                    f"{TRACKING_MIN_CORRELATION:g} and relative_error <= "
                    f"{TRACKING_MAX_RELATIVE_ERROR:g}; a detection that does not "
                    "track crosses its threshold for the wrong reason",
        "tracking_judged": "whether an ideal alarm was known (the alarm tracks a "
                           "fault that occurs in the run)",
    }


def summary(design, result, evaluation, seconds=None, *, command=None) -> dict:
    """The JSON summary of one reproduced design (plain types, rounded)."""
    mu = result.mu
    out = {
        "name": design.name, "title": design.title, "thesis": design.thesis,
        "method": result.method,
        "gamma": result.gamma,
        "mu_peak": result.mu_peak,
        "mu_peak_frequency": result.mu_peak_frequency,
        "mu_peak_lower_bound": None if result.peak is None else result.peak.lower,
        "mu_peak_on_grid": float(np.max(mu.upper)),
        "mu_lower_peak": float(np.max(mu.lower)),
        "controller_order": result.controller_order,
        "controller_order_with_alarm_filter": int(result.K.K.nstates),
        "threshold": evaluation.threshold,
        "alarm_metrics": _count_from_one(evaluation.metrics.as_dict()),
        "alarm_verdicts": evaluation.metrics.verdicts(),
        "thesis_values": design.spec.get("thesis_values", {}),
        "units": _units(design, evaluation.sim),
        "definitions": definitions(),
        "provenance": provenance(command),
    }
    if result.dk is not None:
        out["dk"] = {
            "best_iteration": result.dk.best_iteration,
            "stop_reason": result.dk.stop_reason,
            "history": [{"iteration": h.iteration, "gamma": h.gamma,
                         "mu_peak": h.mu_peak,
                         "mu_peak_frequency": h.mu_peak_frequency,
                         "fit_orders": list(h.fit_orders),
                         "controller_order": h.controller_order,
                         "seconds": h.seconds} for h in result.dk.history],
        }
    if seconds is not None:
        out["run_time"] = seconds
    return _jsonable(out)


def write_figures(design, result, evaluation, folder: Path) -> list[str]:
    """Write the four thesis-style figures of a design into ``folder``."""
    sim = evaluation.sim
    figs = {
        # constants too (drawn flat), each labelled by its channel's name
        "weights.png": plotting.plot_weights(plotting.design_weights(design),
                                             omega=design.omega),
        "mu.png": plotting.plot_mu({design.name: result.mu}),
        "scenario.png": plotting.plot_scenario(sim),
        "simulation.png": plotting.plot_simulation(
            sim, output_scale=design.spec.get("output_scale"),
            output_labels=design.spec.get("output_labels"),
            threshold=evaluation.threshold),
    }
    for fname, fig in figs.items():
        plotting.suptitle(fig, f"{design.name}: {design.title}")
        fig.savefig(folder / fname, dpi=110)
        plt.close(fig)
    return list(figs)


def write_implementation_figure(design, evaluation, impl, folder: Path) -> str:
    """Full, reduced and sampled-with-noise runs: every output and every alarm."""
    runs = {"full": evaluation.sim,
            f"reduced ({impl.reduced.order} states)": impl.reduced.sim,
            f"sampled, Ts = {impl.Ts:.3g} s, noise": impl.sim_sampled}
    threshold = {"": evaluation.threshold}
    # the sampled run is scored against its own threshold (noise raises it)
    if not np.allclose(impl.threshold, evaluation.threshold):
        threshold["sampled"] = impl.threshold
    fig = plotting.plot_implementation(
        runs, output_scale=design.spec.get("output_scale"),
        output_labels=design.spec.get("output_labels"), threshold=threshold)
    plotting.suptitle(fig, f"{design.name}: full, reduced and sampled controllers")
    fig.savefig(folder / "implementation.png", dpi=110)
    plt.close(fig)
    return "implementation.png"


def write_csv(design, sim, path: Path) -> None:
    """One run as CSV: a header of names with units, then one row per sample."""
    sim.to_csv(path, units=design.units(sim.scenario))


def _tracking_count(metrics) -> str:
    """'1 of 2 alarms track their fault', or why tracking was not judged."""
    judged = [c for c in metrics.channels if c.judged]
    if not judged:
        return "alarm tracking not judged (no ideal alarm)"
    n = sum(c.tracking for c in judged)
    if len(judged) == 1:
        return f"{n} of 1 alarm tracks its fault"
    return f"{n} of {len(judged)} alarms track their fault"


def _iteration_line(name, rec) -> str:
    get = (rec.get if isinstance(rec, dict) else lambda k: getattr(rec, k, None))
    fmt = lambda v: "?" if v is None else f"{v:.4g}"
    return (f"[{name}]   iteration {get('iteration')}: gamma {fmt(get('gamma'))}, "
            f"mu peak {fmt(get('mu_peak'))}, controller order {get('controller_order')}")


def _check_folder(out: Path, chosen, force: bool) -> list[Path]:
    """Check ``out`` and ``out/NAME`` for every design; :class:`UsageError` if not usable.

    ``out`` is created (and a file tried in it); the design folders are not:
    each is written as a hidden sibling ``out/.NAME.partial-PID`` and renamed
    into place when complete. Returns the folders created (``out`` and the
    parents it needed), the outermost last.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder; give a folder "
                         "(it is created if it does not exist).")
    folders = [out / n for n in chosen]
    not_dirs = [str(f) for f in folders if f.exists() and not f.is_dir()]
    if not_dirs:
        raise UsageError(f"{', '.join(not_dirs)} exist(s) as a file, not a folder; "
                         "remove it or choose another --out folder.")
    busy = [str(f) for f in folders if f.is_dir() and any(f.iterdir())]
    if busy and not force:
        raise UsageError(f"{', '.join(busy)} already hold(s) files; pass --force "
                         "to overwrite them, or choose another --out folder.")
    created = []
    above = out
    while not os.path.lexists(above) and above.parent != above:
        created.append(above)
        above = above.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as e:
        raise UsageError(f"cannot write into the output folder {out}: "
                         f"{e.strerror or e}; choose a writable --out folder.") from None
    return created


def _partial_folder(out, name: str, pid: int | None = None) -> Path:
    """Where design ``name`` is written until complete: ``out/.NAME.partial-PID``."""
    return Path(out) / f".{name}.partial-{os.getpid() if pid is None else pid}"


def _put_in_place(work: Path, folder: Path) -> None:
    """Rename the complete folder ``work`` to ``folder``.

    An existing ``folder`` (empty, or replaced with --force) is moved aside
    first and removed only once the new one is in place.
    """
    old = None
    if os.path.lexists(folder):
        old = work.with_name(work.name.replace(".partial-", ".old-", 1))
        shutil.rmtree(old, ignore_errors=True)
        os.rename(folder, old)
    try:
        os.rename(work, folder)
    except BaseException:
        if old is not None:
            os.rename(old, folder)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def reproduce(name: str, out: Path, *, force=False, log=print, design=None,
              command=None, partial=None) -> dict:
    """Design, simulate and write one design's folder ``out/name``.

    Parameters
    ----------
    name : str
        A design name.
    out : path-like
        The output folder; ``out/name`` is created.
    force : bool
        Overwrite a folder that already holds files.
    log : callable
        Called with one line of progress at a time.
    design : fourdof_edu.designs.Design, optional
        ``designs.build(name)`` if already built.
    command : str, optional
        The command line, recorded in ``summary.json``.
    partial : path-like, optional
        The folder to write into until the design is complete (default
        ``out/.NAME.partial-PID``); it is then renamed to ``out/name``
        (replacing an old one only then), and removed if the design fails.

    Returns
    -------
    dict
        The summary written to ``summary.json``.

    Raises
    ------
    UsageError
        The name or the output folder is not usable (before any computation).
    """
    try:
        design = designs.build(name) if design is None else design
    except (ValueError, TypeError) as e:
        raise UsageError(str(e)) from None
    _check_folder(out, [name], force)
    folder = Path(out) / name
    work = Path(partial) if partial is not None else _partial_folder(out, name)
    shutil.rmtree(work, ignore_errors=True)     # left by a killed run of this pid
    work.mkdir()
    try:
        summ, written = _write_design(name, design, work, log, command)
        _put_in_place(work, folder)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    log(f"[{name}] wrote {folder}: {', '.join(written)}")
    return summ


def _write_design(name, design, folder: Path, log, command) -> tuple[dict, list[str]]:
    """Design, simulate and write one design's files into ``folder``."""
    t0 = time.perf_counter()
    log(f"[{name}] DK-iteration ({design.P.nstates} plant states, "
        f"{len(design.omega)} frequencies)")
    seen = []

    def on_iteration(rec, *args, **kwargs):
        seen.append(rec)
        log(_iteration_line(name, rec))

    result = design.synthesize("dk", callback=on_iteration)
    if not seen:        # a dkiter without callbacks: report afterwards
        for h in result.dk.history:
            log(_iteration_line(name, h))
    log(f"[{name}] simulating the thesis scenario")
    evaluation = design.evaluate(result)
    for line in evaluation.metrics.verdicts():
        log(f"[{name}]   {line}")
    log(f"[{name}] reducing, sampling and simulating with noise")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the open-loop-unstable pendulum warns
        impl = implement(design, result, evaluation)
    log(f"[{name}] reduced to order {impl.reduced.order} (mu {impl.reduced.mu_peak:.4g}); "
        f"sampled at Ts = {impl.Ts:.3g} s ({impl.method})")
    for line in impl.metrics_sampled.verdicts():
        log(f"[{name}]   sampled with noise: {line}")
    written = []
    for fname, sim in (("simulation.csv", evaluation.sim),
                       ("simulation_reduced.csv", impl.reduced.sim),
                       ("simulation_sampled.csv", impl.sim_sampled)):
        write_csv(design, sim, folder / fname)
        written.append(fname)
    written += write_figures(design, result, evaluation, folder)
    written.append(write_implementation_figure(design, evaluation, impl, folder))
    summ = summary(design, result, evaluation,
                   seconds=time.perf_counter() - t0, command=command)
    impl_dict = impl.as_dict()
    for key in ("reduced_alarm_metrics", "sampled_alarm_metrics"):
        impl_dict[key] = _count_from_one(impl_dict[key])
    impl_dict["reduced_alarm_verdicts"] = impl.reduced.metrics.verdicts()
    impl_dict["sampled_alarm_verdicts"] = impl.metrics_sampled.verdicts()
    summ["implementation"] = _jsonable(impl_dict)
    with open(folder / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(summ, fh, indent=2, allow_nan=False)
    written.append("summary.json")
    log(f"[{name}] mu {result.mu_peak:.4g}, controller order "
        f"{result.controller_order}, {_tracking_count(evaluation.metrics)} "
        f"({summ['run_time']:.1f} s)")
    return summ, written


def _parser(prog: str) -> argparse.ArgumentParser:
    # the help must not read the design files (a broken or missing file must
    # not take --help down with it): names are checked after parsing
    parser = argparse.ArgumentParser(
        prog=prog, description="Reproduce the designs of the thesis.")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {fourdof_edu.__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="design, simulate and write figures")
    rep.add_argument("names", nargs="*", metavar="NAME",
                     help="design names (see the 'list' command)")
    rep.add_argument("--all", action="store_true", help="every design")
    rep.add_argument("--out", required=True, type=Path, help="output folder")
    rep.add_argument("--force", action="store_true",
                     help="overwrite folders that already hold files")
    # checked after parsing (one line naming --jobs, not argparse's usage)
    rep.add_argument("--jobs", metavar="N", default=None,
                     help="worker processes (default: the CPUs this process may "
                          "use, at most one per design); 1 runs the designs one "
                          "after another in this process")
    sub.add_parser("list", help="list the design names")
    return parser


def _chosen(args) -> list[str]:
    """The designs to run, every name and file checked; :class:`UsageError` if not."""
    if args.all and args.names:
        raise UsageError("give design names or --all, not both.")
    if args.all:
        good, bad = designs.scan()
        if bad:
            raise UsageError(str(bad[0]))
        return good
    if not args.names:
        raise UsageError("give design names or --all (see the 'list' command).")
    twice = sorted({n for n in args.names if args.names.count(n) > 1})
    if twice:
        raise UsageError(f"design {', '.join(twice)} given more than once; give "
                         "each design once.")
    for n in args.names:
        try:
            designs.load_spec(n)
        except (ValueError, TypeError) as e:
            raise UsageError(str(e)) from None
    return list(args.names)


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity), else the machine's."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):       # not on every platform
        return os.cpu_count() or 1


def _jobs(value: str | None, designs_given: int) -> int:
    """``--jobs`` checked: the number of processes to use; :class:`UsageError` if bad."""
    # digits only: int() would also take '2_0' (20), ' 2' and other scripts' digits
    n = None if value is None else (int(value) if re.fullmatch(r"[0-9]+", value) else 0)
    if n is not None and n < 1:
        raise UsageError(
            f"--jobs should be a whole number of worker processes, 1 or more, but "
            f"got {value!r}; give for example --jobs {available_cpus()} (the CPUs "
            "this process may use, the default), or --jobs 1 to run the designs "
            "one after another in this process.")
    return max(1, min(available_cpus() if n is None else n, designs_given))


class _Signalled(BaseException):
    """SIGTERM or SIGHUP received: stop as on Ctrl-C (exit status 128 + signal)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _Run:
    """Which designs are written, running and waiting, and the stopping signals.

    While a run is on, SIGINT (Ctrl-C), SIGTERM and SIGHUP in this process
    stop it: the first raises KeyboardInterrupt or :class:`_Signalled` (while
    held, once the workers exist), a second one during the clean-up is
    ignored so the clean-up finishes.
    """
    SIGNALS = tuple(getattr(signal, s) for s in ("SIGINT", "SIGTERM", "SIGHUP")
                    if hasattr(signal, s))

    def __init__(self, chosen):
        self.waiting = list(chosen)
        self.running, self.written = [], []
        self.signum = None
        self._quiet = False

    def _handler(self, signum, frame):
        if self.signum is not None:
            return                          # already stopping
        self.signum = signum
        if not self._quiet:
            self._raise()

    def _raise(self):
        if self.signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise _Signalled(self.signum)

    @contextlib.contextmanager
    def handling(self):
        """The stopping signals handled here, the previous handlers back after."""
        if threading.current_thread() is not threading.main_thread():
            yield                                   # pragma: no cover
            return
        previous = {s: signal.signal(s, self._handler) for s in self.SIGNALS}
        try:
            yield
        finally:
            for s, h in previous.items():
                signal.signal(s, h)

    @contextlib.contextmanager
    def held(self):
        """A stopping signal held back (not lost) while the workers start, then raised.

        Starting a worker waits for the fork server to load the library; a
        parent stopped then would leave the server to fork a worker for a
        pool that is gone (which prints a traceback). Held back, the signal
        is raised once the workers exist, and they are stopped.
        """
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False
        if self.signum is not None:
            self._raise()

    def stopping(self) -> None:
        """The clean-up has begun: a further signal is only recorded."""
        self._quiet = True

    def start(self, name) -> None:
        self.waiting.remove(name)
        self.running.append(name)

    def finish(self, name, written: bool) -> None:
        self.running.remove(name)
        if written:
            self.written.append(name)

    def stopped_message(self) -> str:
        """'written A; stopped B; not started C' (the groups that are not empty)."""
        parts = [f"{what} {', '.join(names)}" for what, names in
                 (("written", self.written), ("stopped", self.running),
                  ("not started", self.waiting)) if names]
        return "; ".join(parts) or "nothing started"


def _run_serial(chosen, built, args, command, prog, run) -> int:
    """The designs one after another in this process, printing as they go."""
    for n in chosen:
        run.start(n)
        try:
            reproduce(n, args.out, force=args.force, design=built[n], command=command)
        except DESIGN_ERRORS as e:
            # a design that cannot be computed is a result to report, not a
            # crash: one line naming the design, and no folder left
            run.finish(n, written=False)
            _report_failure(prog, n, f"{type(e).__name__}: {e}")
            return 1
        run.finish(n, written=True)
    return 0


def _report_failure(prog, name, message) -> None:
    print(f"{prog}: error: design {name}: {message}", file=sys.stderr, flush=True)


#: In a worker: the partial folder of the design it is writing, for the
#: watchdog to remove if the main process goes away.
_WRITING = {}


def _main_ended(main_pid: int, pidfd: int | None) -> bool:
    """Whether the main process has ended, also if it is not yet reaped.

    A killed main process stays a zombie until whoever started it waits
    for it, and a zombie still answers ``kill(pid, 0)``; a grading script
    that reads our output to the end before it waits would then wait for
    ever (each worker holds the fork server's pipe from the main process,
    so the server, our parent, does not end before us either). A pidfd
    (Linux 5.3 and later) is readable once the process has ended; without
    one, ``/proc/PID/stat`` shows a zombie, and ``kill(pid, 0)`` the rest.
    """
    if pidfd is not None:
        return bool(select.select([pidfd], [], [], 0)[0])
    try:
        os.kill(main_pid, 0)
    except ProcessLookupError:
        return True
    except OSError:         # exists, not ours to signal
        pass
    try:
        with open(f"/proc/{main_pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except (OSError, IndexError):
        return False


def _watch_parent(main_pid: int, ppid: int, every: float = 0.5) -> None:
    """End this worker (its partial folder removed) once the main process is gone.

    Covers what no signal handler can: the main process killed by SIGKILL or
    the out-of-memory killer. Without this the worker would finish its
    design, write it after the command ended and keep the command's
    stdout and stderr open. Checked every ``every`` seconds: the main
    process has ended, or our parent (the fork server) has.
    """
    try:
        pidfd = os.pidfd_open(main_pid)
    except (AttributeError, OSError):       # not Linux, an old kernel
        pidfd = None
    while os.getppid() == ppid and not _main_ended(main_pid, pidfd):
        time.sleep(every)
    for work in list(_WRITING.values()):
        shutil.rmtree(work, ignore_errors=True)
    os._exit(1)


def _worker_init(main_pid: int, cache_warned: bool) -> None:
    """A worker process: figures into files only; Ctrl-C and hang-up are the parent's.

    The parent stops the workers when interrupted; a worker that raised
    KeyboardInterrupt on its own would lose its design's lines. (A worker of
    our fork server has Ctrl-C and hang-up blocked already; this covers a
    server started before, by a tradeoff map in the same process, and
    spawned workers.) A daemon thread ends the worker when the main
    process is gone. The cache folder's warning, once shown by the main
    process, is not repeated by each worker.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    matplotlib.use("Agg")
    if cache_warned:
        warnings.filterwarnings("ignore", category=cache.CacheWarning)
    threading.Thread(target=_watch_parent, args=(main_pid, os.getppid()),
                     name="fourdof-edu-watch-parent", daemon=True).start()


def _reproduce_in_worker(name, out, force, command, partial):
    """One design in a worker: ``(name, printed, warnings, error or None, seconds)``.

    Everything the design prints (its progress lines on stdout, warnings on
    stderr) is kept and handed back, so the parent prints it as one block.
    """
    printed, stderr = io.StringIO(), io.StringIO()
    error = None
    t0 = time.perf_counter()
    _WRITING[name] = partial
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(stderr):
            try:
                reproduce(name, out, force=force, command=command, partial=partial)
            except DESIGN_ERRORS as e:
                error = f"{type(e).__name__}: {e}"
    except BaseException:
        # a bug: what the design printed, then the parent raises the traceback
        sys.stdout.write(printed.getvalue())
        sys.stderr.write(stderr.getvalue())
        raise
    finally:
        _WRITING.pop(name, None)
    return name, printed.getvalue(), stderr.getvalue(), error, time.perf_counter() - t0


def _importable(fn):
    """``fn`` under a name a worker process can import.

    ``python -m fourdof_edu`` runs this file as the module ``__main__``, and
    multiprocessing does not import a package's ``__main__`` into its worker
    processes (spawn and forkserver skip it), so a function pickled as
    ``__main__.fn`` would not be found there. Pickled under the module's own
    name, ``fourdof_edu.__main__.fn``, it is: the worker imports this file by
    that name (the ``__name__`` guard at the end keeps it from running).
    """
    spec = globals().get("__spec__")
    if fn.__module__ != "__main__" or spec is None or spec.name == "__main__":
        return fn
    here = sys.modules["__main__"]
    module = sys.modules.setdefault(spec.name, here)
    if module is not here:              # also imported by its name: use that copy
        return getattr(module, fn.__name__)
    fn.__module__ = spec.name
    return fn


def _pool(jobs: int, cache_warned: bool) -> ProcessPoolExecutor:
    """``jobs`` workers forked from a fork server that has loaded the command line.

    The server is a fresh interpreter (started once, with the thread
    variables already set, which numpy reads when it loads); each worker is
    a fork of it, so it starts at once with the library loaded. Forking this
    process would copy its matplotlib and BLAS thread state; spawning would
    import the library again for every worker. The server is started with
    Ctrl-C and hang-up blocked, which it and the workers it forks inherit:
    the parent alone handles them, and stops the workers. Each worker ends
    when this process is gone, however it ended (:func:`_watch_parent`);
    the server ends once its pipe from us is closed, by us and by every
    worker (each holds it), and the resource tracker after them.
    """
    held_signals = {signal.SIGINT} | ({signal.SIGHUP} if hasattr(signal, "SIGHUP") else set())
    if "forkserver" not in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("spawn")     # pragma: no cover
    else:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["fourdof_edu.__main__"])
        # (the resource tracker first: starting it unblocks Ctrl-C again)
        multiprocessing.resource_tracker.ensure_running()
        held = signal.pthread_sigmask(signal.SIG_BLOCK, held_signals)
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                               initializer=_importable(_worker_init),
                               initargs=(os.getpid(), cache_warned))


def _stop_workers(pool) -> None:
    """Terminate the pool's worker processes now (Ctrl-C, SIGTERM, a crash)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(5)
    pool.shutdown(wait=False, cancel_futures=True)


def _run_parallel(chosen, args, command, prog, jobs, run, cache_warned=False) -> int:
    """The designs on ``jobs`` worker processes, each design's lines as one block.

    At most ``jobs`` designs are handed to the pool at a time (the next when
    one finishes), so after a failure no design is started: a
    ProcessPoolExecutor hands out one call more than it has workers, and
    that one can no longer be cancelled.
    """
    total = len(chosen)
    print(f"reproducing {total} designs on {jobs} processes (each design's "
          "lines are printed when it finishes)", flush=True)
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    for k in THREAD_VARIABLES:
        os.environ.setdefault(k, "1")       # read by the fork server's numpy
    status, finished, pool, futures = 0, False, None, {}
    worker = _importable(_reproduce_in_worker)

    def start_next():
        name = run.waiting[0]
        run.start(name)
        futures[pool.submit(worker, name, args.out, args.force, command,
                            str(_partial_folder(args.out, name)))] = name

    try:
        with run.held():
            pool = _pool(jobs, cache_warned)
            while run.waiting and len(futures) < jobs:
                start_next()
        count = 0
        while futures:
            done, _ = wait(futures, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: chosen.index(futures[f])):
                del futures[fut]
                name, printed, stderr, error, seconds = fut.result()
                count += 1
                run.finish(name, written=error is None)
                print(f"{'done' if error is None else 'failed'} {count} of {total}: "
                      f"{name} ({seconds:.1f} s)")
                sys.stdout.write(printed)
                sys.stdout.flush()
                sys.stderr.write(stderr)
                if error is not None:
                    _report_failure(prog, name, error)
                    status = 1
            # as --jobs 1: no design after a failed one is started
            while status == 0 and run.waiting and len(futures) < jobs:
                start_next()
        finished = True
    finally:
        if not finished:
            run.stopping()
        if pool is not None and finished:
            pool.shutdown(wait=True)
        elif pool is not None:          # stopped or a crash: stop the others now
            _stop_workers(pool)
            for name in run.running:    # what the stopped workers had begun
                shutil.rmtree(_partial_folder(args.out, name), ignore_errors=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return status


def _check_cache(prog: str) -> bool:
    """The design cache folder checked once, before any design: True if it warned.

    An unwritable folder is one line ``warning: ...`` on stderr here, not one
    CacheWarning in every worker process (the workers are told not to repeat
    it). The user's warning filters still apply (``-W error`` makes it an
    error, ``ignore`` hides it).
    """
    shown = []
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, cache.CacheWarning):
            shown.append(message)
            print(f"{prog}: warning: {message}", file=sys.stderr, flush=True)
        else:
            previous(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.showwarning = show
        # contains() makes the folder check every cache use makes first (and
        # its warning, once per process and folder); the key does not matter
        cache.contains("fourdof-edu reproduce: cache folder check")
    return bool(shown)


def _prog() -> str:
    """How the user called us: ``python -m fourdof_edu`` runs this very file."""
    try:
        as_module = Path(sys.argv[0]).resolve() == Path(__file__).resolve()
    except (IndexError, OSError):
        as_module = False
    return "python -m fourdof_edu" if as_module else "fourdof-edu"


def main(argv=None) -> int:
    """Entry point of ``fourdof-edu`` and ``python -m fourdof_edu``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 1 when a design cannot be synthesised or simulated, 2
        for a bad argument, design file or output folder (nothing computed),
        130 when interrupted (Ctrl-C), 128 + the signal's number for SIGTERM
        (143) and SIGHUP (129).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    prog = _prog()
    try:
        args = _parser(prog).parse_args(argv)
    except SystemExit as e:          # --help, --version, or argparse's own error
        return int(e.code or 0)

    def fail(message) -> int:
        print(f"{prog}: error: {message}", file=sys.stderr)
        return 2

    if args.command == "list":
        try:
            good, bad = designs.scan()
        except FileNotFoundError as e:      # no design folder at all
            return fail(e)
        for n in good:
            print(n)
        for e in bad:
            print(f"{prog}: error: {e}", file=sys.stderr)
        return 2 if bad else 0
    try:
        jobs = _jobs(args.jobs, 1)      # checked first, before the design files
        chosen = _chosen(args)
        jobs = _jobs(args.jobs, len(chosen))
        built = {}
        for n in chosen:
            built[n] = designs.build(n)   # cheap; a bad interconnection fails now
        created = _check_folder(args.out, chosen, args.force)
    except (UsageError, ValueError, TypeError, FileNotFoundError) as e:
        return fail(e)
    try:
        cache_warned = _check_cache(prog)
    except cache.CacheWarning as e:     # the user's -W error
        return fail(e)
    matplotlib.use("Agg")   # files only: the command line never opens windows
    command = " ".join([prog, *map(shlex.quote, argv)])
    t0 = time.perf_counter()
    run = _Run(chosen)
    status = None
    try:
        with run.handling():
            try:
                if jobs == 1:
                    status = _run_serial(chosen, built, args, command, prog, run)
                else:
                    status = _run_parallel(chosen, args, command, prog, jobs, run,
                                           cache_warned)
            except BrokenProcessPool:
                if run.signum is None:      # a worker died on its own: a bug
                    raise
    except KeyboardInterrupt:
        status = None
    except _Signalled:
        status = None
    finally:
        if status != 0:
            for folder in created:          # the --out folders we made, if still empty
                with contextlib.suppress(OSError):
                    folder.rmdir()
    if status is None:                      # stopped by a signal
        signum = run.signum or signal.SIGINT
        how = ("interrupted" if signum == signal.SIGINT
               else f"stopped by {signal.Signals(signum).name}")
        print(f"{prog}: {how}: {run.stopped_message()}", file=sys.stderr, flush=True)
        return 128 + signum
    if status:
        return status
    print(f"done: {len(chosen)} design(s) in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
