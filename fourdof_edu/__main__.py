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
``--force``.

The designs run in parallel, one worker process per design at a time:
``--jobs N`` processes (default: the CPUs this process may use,
``len(os.sched_getaffinity(0))`` or ``os.cpu_count()``, and never more than
the designs given). The workers come from a fork server (not a fork of this
process: its matplotlib and BLAS state stay here), draw with matplotlib's
Agg backend and run single-threaded BLAS (``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` are 1 unless already set). A
worker keeps a design's progress lines and prints them as one block when the
design finishes, so the lines of two designs never interleave. The files
written are the same as with ``--jobs 1``, which runs the designs one after
another in this process, printing as it goes; only the times
(``run_time``, the DK history's ``seconds``) and the provenance (date, the
command) differ.

Exit status: 0 when every design is written; 1 when a design cannot be
synthesised or simulated (one line ``error: design NAME: ...`` on stderr,
no empty folder left; the designs after it are not started, those already
running in other workers are finished and written); 2 for a bad argument,
design file or output folder (nothing computed); 130 on Ctrl-C (the workers
are stopped).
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
import shlex
import signal
import sys
import tempfile
import threading
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

import fourdof_edu
from fourdof_edu import designs, plotting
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
    """Create and try ``out/NAME`` for every design; :class:`UsageError` if not usable."""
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
    for f in folders:
        try:
            f.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=f):
                pass
        except OSError as e:
            raise UsageError(f"cannot write into the output folder {f}: "
                             f"{e.strerror or e}; choose a writable --out folder.") from None
    return folders


def reproduce(name: str, out: Path, *, force=False, log=print, design=None,
              command=None) -> dict:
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
    folder, = _check_folder(out, [name], force)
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
    log(f"[{name}] wrote {folder}: {', '.join(written)}")
    return summ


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


def _run_serial(chosen, built, args, command, prog) -> int:
    """The designs one after another in this process, printing as they go."""
    for n in chosen:
        try:
            reproduce(n, args.out, force=args.force, design=built[n], command=command)
        except DESIGN_ERRORS as e:
            # a design that cannot be computed is a result to report, not a
            # crash: one line naming the design, and no empty folder left
            _report_failure(prog, args.out, n, f"{type(e).__name__}: {e}")
            return 1
    return 0


def _report_failure(prog, out, name, message) -> None:
    folder = Path(out) / name
    if folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()
    print(f"{prog}: error: design {name}: {message}", file=sys.stderr, flush=True)


def _worker_init() -> None:
    """A worker process: figures into files only; Ctrl-C is the parent's.

    The parent stops the workers when interrupted; a worker that raised
    KeyboardInterrupt on its own would lose its design's lines. (A worker of
    our fork server has Ctrl-C blocked already; this covers a server started
    before, by a tradeoff map in the same process, and spawned workers.)
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    matplotlib.use("Agg")


def _reproduce_in_worker(name, out, force, command):
    """One design in a worker: ``(name, printed, warnings, error or None)``.

    Everything the design prints (its progress lines on stdout, warnings on
    stderr) is kept and handed back, so the parent prints it as one block.
    """
    printed, stderr = io.StringIO(), io.StringIO()
    error = None
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(stderr):
            try:
                reproduce(name, out, force=force, command=command)
            except DESIGN_ERRORS as e:
                error = f"{type(e).__name__}: {e}"
    except BaseException:
        # a bug: what the design printed, then the parent raises the traceback
        sys.stdout.write(printed.getvalue())
        sys.stderr.write(stderr.getvalue())
        raise
    return name, printed.getvalue(), stderr.getvalue(), error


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


def _pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` workers forked from a fork server that has loaded the command line.

    The server is a fresh interpreter (started once, with the thread
    variables already set, which numpy reads when it loads); each worker is
    a fork of it, so it starts at once with the library loaded. Forking this
    process would copy its matplotlib and BLAS thread state; spawning would
    import the library again for every worker. The server is started with
    Ctrl-C blocked, which it and the workers it forks inherit: the parent
    alone handles Ctrl-C, and stops them.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("spawn")     # pragma: no cover
    else:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["fourdof_edu.__main__"])
        # (the resource tracker first: starting it unblocks Ctrl-C again)
        multiprocessing.resource_tracker.ensure_running()
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
    return ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                               initializer=_importable(_worker_init))


@contextlib.contextmanager
def _ctrl_c_held():
    """Ctrl-C held back (not lost) while the workers start, then raised.

    Starting a worker waits for the fork server to load the library; a
    parent interrupted then would leave the server to fork a worker for a
    pool that is gone (which prints a traceback). Held back, the Ctrl-C is
    raised once the workers exist, and they are stopped.
    """
    if threading.current_thread() is not threading.main_thread():
        yield                                       # pragma: no cover
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _stop_workers(pool) -> None:
    """Terminate the pool's worker processes now (Ctrl-C, a crash)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(5)
    pool.shutdown(wait=False, cancel_futures=True)


def _run_parallel(chosen, args, command, prog, jobs) -> int:
    """The designs on ``jobs`` worker processes, each design's lines as one block."""
    print(f"reproducing {len(chosen)} designs on {jobs} processes (each design's "
          "lines are printed when it finishes)", flush=True)
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    for k in THREAD_VARIABLES:
        os.environ.setdefault(k, "1")       # read by the fork server's numpy
    status, finished, pool = 0, False, None
    try:
        with _ctrl_c_held():
            pool = _pool(jobs)
            worker = _importable(_reproduce_in_worker)
            futures = [pool.submit(worker, n, args.out, args.force, command)
                       for n in chosen]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=futures.index):
                name, printed, stderr, error = fut.result()
                sys.stdout.write(printed)
                sys.stdout.flush()
                sys.stderr.write(stderr)
                if error is not None:
                    _report_failure(prog, args.out, name, error)
                    status = 1
                    # as --jobs 1: no design after a failed one is started
                    pending = {f for f in pending if not f.cancel()}
        finished = True
    finally:
        if pool is not None and finished:
            pool.shutdown(wait=True)
        elif pool is not None:          # Ctrl-C or a crash: stop the others now
            _stop_workers(pool)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return status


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
        130 when interrupted.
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
        _check_folder(args.out, chosen, args.force)
    except (UsageError, ValueError, TypeError, FileNotFoundError) as e:
        return fail(e)
    matplotlib.use("Agg")   # files only: the command line never opens windows
    command = " ".join([prog, *map(shlex.quote, argv)])
    t0 = time.perf_counter()
    try:
        if jobs == 1:
            status = _run_serial(chosen, built, args, command, prog)
        else:
            status = _run_parallel(chosen, args, command, prog, jobs)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    if status:
        return status
    print(f"done: {len(chosen)} design(s) in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
