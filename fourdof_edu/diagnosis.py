"""Alarm evaluation and classical residual generation (thesis chapter 2, 6.2).

Two halves, used throughout the course:

* **Scoring alarms.** A simulation gives the faults ``f`` that were injected
  and the alarm signals ``a`` that a diagnosis system produced. Comparing
  ``|a|`` with a threshold turns each alarm into *episodes* (runs of samples
  above the threshold). :func:`alarm_metrics` sorts every episode into a
  detection, a false alarm, or a false alarm on a reference change (thesis
  6.2.1, 6.4 and Figure 35), measures the detection delay, and records which
  alarm fires for which fault (the isolation matrix). Thresholds come from
  fault-free runs (:func:`threshold_from_fault_free`). A signature table
  (thesis 2.2, "fault signatures") turns the pattern of alarms into a
  decision (:func:`decision_logic`), the "special decision logic" that thesis
  6.2.4 asks for.

* **Residuals from an observer.** :func:`observer_residual` builds the
  residual generator of thesis Figure 4: a full-order Luenberger observer (or
  a steady-state Kalman filter) of the plant driven by ``[u; y]``, whose
  output ``y - C xhat - D u`` is zero for the nominal, fault-free plant once
  the initial error has died out, and reacts to faults.

The scoring functions read only the attributes ``t``, ``r``, ``f``, ``a``
(and ``fault_locations`` and ``ideal`` when present) of the run they are
given, so any object with those fields works: the ``SimResult`` of
:mod:`fourdof_edu.simulate`, or a ``types.SimpleNamespace`` built by hand.
Shapes: ``t (N,)``, ``r (N, n_r)``, ``f (N, n_f)``, ``a (N, n_a)``; a 1-D
``r``, ``f`` or ``a`` is read as a single column.

Definitions used by the scoring (all on the sample grid ``t``):

* an alarm *fires* at a sample where ``|a_k| > threshold_k`` (strictly); an
  *episode* is a maximal run of such samples, from its first sample
  (``start``) to its last (``stop``);
* fault ``j`` is *nonzero* where ``|f_j| > 1e-9 max|f_j|``, *changing* at
  sample ``i`` where ``|f_j[i] - f_j[i-1]|`` exceeds the same tolerance, and
  *present* where it is nonzero or has changed within the last ``window``
  seconds (so the alarm's answer to a fault that has just disappeared is not
  a false alarm);
* a *reference change* is a sample where any column of ``r`` differs from
  the previous sample by more than ``1e-9 max|r|``;
* the run is taken to start from rest: a nonzero first sample of ``r`` or
  ``f`` counts as a change at ``t[0]``.

Crossing a threshold is not yet tracking a fault: an alarm can cross it with
the wrong sign or a shape that has little to do with the fault (thesis 5.1,
the incomplete article setup). When the *ideal alarm* of each fault is known
(what a perfect alarm shows, ``W_d f`` in the thesis' setups; see the
``ideal`` argument of :func:`alarm_metrics`), every alarm that tracks a fault
is also compared with it over its *fault window*, the samples from
``window`` seconds before the fault first becomes nonzero to the last sample
where it is present (the lead-in makes a step's onset part of the shape):

* ``correlation``: Pearson's correlation of the alarm and the ideal alarm over
  the window (0 for an alarm that is constant there; NaN, and no tracking,
  when the ideal alarm is constant there);
* ``relative_error``: ``||a - a_ideal||_2 / ||a_ideal||_2`` over the window (1
  for an alarm that stays at zero);
* ``sign_consistent``: the alarm's first detection has the sign of the ideal
  alarm at the ideal alarm's own first threshold crossing in the window (at
  its largest magnitude if it never crosses);
* ``tracking``: detected, sign consistent, ``correlation >=``
  :data:`TRACKING_MIN_CORRELATION` and ``relative_error <=``
  :data:`TRACKING_MAX_RELATIVE_ERROR`.

Where the ideal alarm is unknown (not given, no tracked fault, or the fault
does not occur) the two measures are NaN and the two flags False, and the
results say "not judged".
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import scipy.linalg
import scipy.signal
import control

from fourdof_edu._validate import (as_matrix, as_positive_float, as_real_vector,
                                   as_statespace, check_choice, describe, format_poles,
                                   unstable_of, unstable_poles)

__all__ = ["AlarmEpisode", "ChannelMetrics", "AlarmMetrics", "alarm_metrics",
           "threshold_from_fault_free", "DecisionResult", "decision_logic",
           "observer_gain", "observer_residual", "residual_response",
           "as_residual_generator",
           "DetectionCheck", "check_detection",
           "TRACKING_MIN_CORRELATION", "TRACKING_MAX_RELATIVE_ERROR"]

#: A sample counts as nonzero (a fault) or as a change when it exceeds this
#: fraction of the signal's largest magnitude: exact zeros in simulated fault
#: signals stay zero, round-off does not count as a fault.
_SIGNAL_RTOL = 1e-9
#: Default window after a reference change (or a fault change), as a fraction
#: of the run length.
_DEFAULT_WINDOW_FRACTION = 0.1
#: Default observer: this many times faster than the plant.
_DEFAULT_SPEEDUP = 3.0
#: PBH rank test: [lambda I - A; C] is rank deficient when its smallest
#: singular value is below this fraction of the norm of [A; C].
_PBH_RTOL = 1e-9
#: An alarm *tracks* its fault only if its Pearson correlation with the ideal
#: alarm over the fault window is at least this. Why 0.7: its square is about
#: 0.5, so the ideal alarm's shape explains at least half of the alarm's
#: variation there; below it, more of what the alarm shows is something else
#: (another fault, the reference, the loop's own transient) than the fault.
TRACKING_MIN_CORRELATION = 0.7
#: ... and its relative L2 error against the ideal alarm over the fault window
#: is at most this. Why 1: an alarm that stays at zero has relative error
#: exactly 1, so an alarm above it is farther from the ideal than silence.
TRACKING_MAX_RELATIVE_ERROR = 1.0


# ----------------------------------------------------------------------------
# reading a run
# ----------------------------------------------------------------------------

def _columns(value, name: str, N: int) -> np.ndarray:
    """An (N, k) float array from a signal given as (N,) or (N, k).

    ``name`` is the signal's name in the messages (``'sim.a'``).
    """
    # the package's one matrix check (numbers, real, at most 2-D, finite);
    # a 1-D signal is one column here, not as_matrix's row
    arr = as_matrix(value, name, allow_complex=False)
    if np.ndim(value) == 1:
        arr = arr.T
    if arr.shape[0] != N:
        raise ValueError(
            f"Parameter {name} has shape {arr.shape} but should be "
            f"({N}, n) with one row per time sample (len(sim.t) = {N}); "
            "store one signal per column.")
    return arr


def _read_run(sim, *, need_fault: bool = True):
    """t, r, f, a (and fault_locations) of a run, validated."""
    missing = [n for n in ("t", "r", "a") + (("f",) if need_fault else ())
               if not hasattr(sim, n)]
    if missing:
        raise TypeError(
            f"Parameter sim should have the attributes t, r, f and a (like the "
            f"SimResult of fourdof_edu.simulate), but {describe(sim)} has no "
            f"{', '.join(missing)}. Build one with types.SimpleNamespace(t=..., "
            "r=..., f=..., a=...).")
    t = as_real_vector(sim.t, "sim.t", allow_empty=False)
    if t.size < 2:
        raise ValueError("Parameter sim.t has a single sample; a run needs at "
                         "least two time samples.")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(
            f"Parameter sim.t should be strictly increasing, but "
            f"t[{k + 1}] = {t[k + 1]!r} <= t[{k}] = {t[k]!r}.")
    N = t.size
    r = _columns(sim.r, "sim.r", N)
    a = _columns(sim.a, "sim.a", N)
    if a.shape[1] == 0:
        raise ValueError("Parameter sim.a has no columns: there is no alarm "
                         "signal to evaluate.")
    f = _columns(sim.f, "sim.f", N) if need_fault else None
    locations = getattr(sim, "fault_locations", None)
    if locations is not None and f is not None:
        locations = tuple(tuple(loc) if isinstance(loc, (list, tuple)) else loc
                          for loc in locations)
        if len(locations) != f.shape[1]:
            raise ValueError(
                f"Parameter sim.fault_locations has {len(locations)} entries "
                f"but sim.f has {f.shape[1]} fault columns; give one location "
                "per column, e.g. ('actuator', 0).")
    return t, r, f, a, locations


def _thresholds(threshold, n_a: int, name: str = "threshold") -> np.ndarray:
    if threshold is None or isinstance(threshold, (str, bool)):
        raise TypeError(f"Parameter {name} should be a positive number or one "
                        f"per alarm channel, but got {describe(threshold)}.")
    arr = np.atleast_1d(np.asarray(threshold, dtype=float)) \
        if _is_real_array(threshold) else None
    if arr is None:
        raise TypeError(f"Parameter {name} should be a positive number or one "
                        f"per alarm channel, but got {describe(threshold)}.")
    if arr.ndim != 1 or arr.size not in (1, n_a):
        raise ValueError(
            f"Parameter {name} has shape {np.shape(threshold)} but should be a "
            f"scalar or have one entry per alarm channel ({n_a}).")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(
            f"Parameter {name} should be finite and > 0 (an alarm fires when "
            f"|a| exceeds it), but got {arr.tolist()}. Derive it from a "
            "fault-free run with threshold_from_fault_free.")
    return np.broadcast_to(arr, (n_a,)).copy()


def _is_real_array(value) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _alarm_for(alarm_for, n_a: int, n_f: int) -> tuple:
    if alarm_for is None:
        return tuple(k if k < n_f else None for k in range(n_a))
    try:
        entries = list(alarm_for)
    except TypeError:
        raise TypeError(
            f"Parameter alarm_for should be a sequence with one fault column "
            f"(or None) per alarm, but got {describe(alarm_for)}.") from None
    if len(entries) != n_a:
        raise ValueError(
            f"Parameter alarm_for has {len(entries)} entries but there are "
            f"{n_a} alarm channels; give one fault column (or None) per alarm.")
    out = []
    for k, j in enumerate(entries):
        if j is None:
            out.append(None)
            continue
        if isinstance(j, bool) or not isinstance(j, numbers.Integral):
            raise TypeError(
                f"Parameter alarm_for[{k}] should be a fault column index or "
                f"None, but got {describe(j)}.")
        if not 0 <= j < n_f:
            raise ValueError(
                f"Parameter alarm_for[{k}] = {j} but sim.f has {n_f} fault "
                f"columns (valid indices 0 to {n_f - 1}, or None).")
        out.append(int(j))
    return tuple(out)


def _runs(mask: np.ndarray):
    """(first, last) index pairs of the runs of True in a 1-D bool array."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[0::2], edges[1::2] - 1))


def _change_mask(x: np.ndarray) -> np.ndarray:
    """Samples where any column differs from the previous sample."""
    scale = np.abs(x).max(initial=0.0)
    tol = _SIGNAL_RTOL * scale
    changed = np.zeros(x.shape[0], dtype=bool)
    if x.shape[1] and scale > 0:
        # the run starts from rest: a nonzero first sample is a step at t[0]
        changed[0] = np.any(np.abs(x[0]) > tol)
        changed[1:] = np.any(np.abs(np.diff(x, axis=0)) > tol, axis=1)
    return changed


def _last_event_time(t: np.ndarray, events: np.ndarray) -> np.ndarray:
    """At each sample, the time of the latest event at or before it (-inf)."""
    stamp = np.where(events, t, -np.inf)
    return np.maximum.accumulate(stamp)


class _FaultState:
    """Per fault column: nonzero, changing and present masks, onset."""

    def __init__(self, t, fj, window):
        scale = np.abs(fj).max(initial=0.0)
        self.occurs = scale > 0
        self.nonzero = np.abs(fj) > _SIGNAL_RTOL * scale if self.occurs \
            else np.zeros(t.size, dtype=bool)
        self.changing = _change_mask(fj[:, None])
        self.last_change = _last_event_time(t, self.changing)
        self.present = self.nonzero | (t - self.last_change <= window)
        self.onset = float(t[np.argmax(self.nonzero)]) if self.occurs else None


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class AlarmEpisode:
    """One excursion of an alarm above its threshold.

    Attributes
    ----------
    channel : int
        The alarm channel (column of ``a``).
    start, stop : float
        Times of the first and the last sample above the threshold.
    peak : float
        Largest ``|a|`` during the episode.
    kind : str
        ``'detection'`` (it starts while the tracked fault is present),
        ``'false'`` (it starts while the tracked fault is absent) or
        ``'reference'`` (it starts within the window after a reference change
        that is more recent than the last change of the tracked fault: a
        false alarm on a reference change).
    """

    channel: int
    start: float
    stop: float
    peak: float
    kind: str

    def as_dict(self) -> dict:
        return dict(channel=self.channel, start=self.start, stop=self.stop,
                    peak=self.peak, kind=self.kind)


def _fmt_num(x: float) -> str:
    return f"{x:.3g}"


@dataclass(frozen=True)
class ChannelMetrics:
    """How one alarm channel behaved in one run (see :func:`alarm_metrics`).

    Attributes
    ----------
    channel : int
        The alarm channel.
    fault : int or None
        The fault column this alarm tracks (None: an alarm with no fault).
    threshold : float
        The threshold on ``|a|``.
    detection_delay : float or None
        Start of the first detection episode minus the time the tracked fault
        first becomes nonzero; None when the fault never occurs or is never
        detected (see ``missed``). Accurate to the sample spacing.
    missed : bool
        True when the tracked fault occurs but no detection episode follows.
    detections, false_alarms, reference_alarms : tuple of AlarmEpisode
        The episodes of each kind. Every episode has exactly one kind, so a
        false alarm on a reference change is counted in ``reference_alarms``
        only; ``false_alarms`` includes the alarms caused by *other* faults
        while this channel's fault is absent.
    peak, peak_while_fault, peak_without_fault : float
        Largest ``|a|`` over the run, over the samples where the tracked fault
        is present, and over the samples where it is absent (0.0 when there
        are no such samples).
    correlation : float
        Pearson correlation of the alarm with its ideal alarm over the fault
        window (module docstring); NaN where the ideal alarm is unknown or
        constant over the window.
    relative_error : float
        ``||a - a_ideal||_2 / ||a_ideal||_2`` over the fault window; NaN
        where the ideal alarm is unknown or zero there.
    sign_consistent : bool
        The first detection has the ideal alarm's sign (False when not
        detected or not judged).
    tracking : bool
        Detected, sign consistent, ``correlation >=``
        :data:`TRACKING_MIN_CORRELATION` and ``relative_error <=``
        :data:`TRACKING_MAX_RELATIVE_ERROR`. False when not judged.
    judged : bool
        Whether the tracking measures could be computed (an ideal alarm was
        given, the channel tracks a fault, and that fault occurs).
    """

    channel: int
    fault: int | None
    threshold: float
    detection_delay: float | None
    missed: bool
    detections: tuple
    false_alarms: tuple
    reference_alarms: tuple
    peak: float
    peak_while_fault: float
    peak_without_fault: float
    correlation: float = math.nan
    relative_error: float = math.nan
    sign_consistent: bool = False
    tracking: bool = False
    judged: bool = False

    @property
    def n_false_alarms(self) -> int:
        """False alarms of both kinds (``false`` and ``reference``)."""
        return len(self.false_alarms) + len(self.reference_alarms)

    @property
    def detected(self) -> bool:
        """The tracked fault occurs and a detection episode follows its onset."""
        return self.detection_delay is not None

    def _tracking_reasons(self) -> list:
        """Why a judged channel does not track (empty when it does)."""
        why = []
        if not self.detected:
            why.append("not detected")
        elif not self.sign_consistent:
            why.append("wrong sign")
        if math.isnan(self.correlation):
            why.append("correlation undefined (the ideal alarm is constant "
                       "over the fault window)")
        elif self.correlation < TRACKING_MIN_CORRELATION:
            why.append(f"correlation {_fmt_num(self.correlation)} < "
                       f"{TRACKING_MIN_CORRELATION:g}")
        if not self.relative_error <= TRACKING_MAX_RELATIVE_ERROR:
            why.append(f"relative error {_fmt_num(self.relative_error)} > "
                       f"{TRACKING_MAX_RELATIVE_ERROR:g}")
        return why

    def verdict(self) -> str:
        """One line in words, alarms and faults counted from 1.

        A detection that does not track reads as such, never as a success.

        Examples
        --------
        >>> import numpy as np
        >>> from types import SimpleNamespace
        >>> t = np.arange(0, 10, 0.5)
        >>> f = (t >= 5) * 1.0
        >>> run = SimpleNamespace(t=t, r=0 * t, f=f, a=-f)
        >>> print(alarm_metrics(run, 0.5, ideal=f).channels[0].verdict())
        alarm 1 crosses its threshold 0 s after fault 1 starts but does not \
track it (wrong sign, correlation -1 < 0.7, relative error 2 > 1)
        """
        k = self.channel + 1
        extra = ""
        if self.n_false_alarms:
            extra = f"; {self.n_false_alarms} false alarm" + \
                ("s" if self.n_false_alarms != 1 else "")
        if self.fault is None:
            return f"alarm {k} tracks no fault" + extra
        j = self.fault + 1
        if self.missed:
            return (f"alarm {k} misses fault {j} (peak "
                    f"{_fmt_num(self.peak_while_fault)} while it is present, "
                    f"threshold {_fmt_num(self.threshold)})" + extra)
        if not self.detected:
            return f"alarm {k}: fault {j} does not occur in this run" + extra
        delay = f"{self.detection_delay:.3g} s"
        if not self.judged:
            return (f"alarm {k} crosses its threshold {delay} after fault {j} "
                    "starts; tracking not judged (no ideal alarm given)" + extra)
        if self.tracking:
            return (f"alarm {k} detects and tracks fault {j} after {delay} "
                    f"(correlation {_fmt_num(self.correlation)}, relative "
                    f"error {_fmt_num(self.relative_error)})" + extra)
        return (f"alarm {k} crosses its threshold {delay} after fault {j} "
                f"starts but does not track it "
                f"({', '.join(self._tracking_reasons())})" + extra)

    def __repr__(self) -> str:
        return f"<ChannelMetrics: {self.verdict()}>"

    def as_dict(self) -> dict:
        """A JSON-serialisable dict; NaN (not judged) becomes None."""
        def num(x):
            return None if math.isnan(x) else float(x)
        return dict(
            channel=self.channel, fault=self.fault, threshold=self.threshold,
            detection_delay=self.detection_delay, missed=self.missed,
            detections=[e.as_dict() for e in self.detections],
            false_alarms=[e.as_dict() for e in self.false_alarms],
            reference_alarms=[e.as_dict() for e in self.reference_alarms],
            peak=self.peak, peak_while_fault=self.peak_while_fault,
            peak_without_fault=self.peak_without_fault,
            correlation=num(self.correlation),
            relative_error=num(self.relative_error),
            sign_consistent=self.sign_consistent, tracking=self.tracking,
            tracking_judged=self.judged)


@dataclass(frozen=True)
class AlarmMetrics:
    """Detection, false alarms, tracking and isolation of all alarms of one run.

    Attributes
    ----------
    channels : tuple of ChannelMetrics
        One entry per alarm channel.
    isolation : numpy.ndarray of bool, shape (n_a, n_f)
        ``isolation[k, j]``: alarm ``k`` exceeded its threshold at a sample
        where fault ``j`` was present and every other fault absent.
    isolated : bool
        True when every fault that occurs alone in the run fires exactly the
        alarms that track it (``isolation[:, j]`` equals ``alarm_for == j``)
        and at least one fault occurs alone.
    tested : numpy.ndarray of bool, shape (n_f,)
        Which faults occur alone somewhere in the run (the columns of
        ``isolation`` that say anything).
    window : float
        The window (s) used for reference changes and fault changes.
    fault_locations : tuple or None
        ``sim.fault_locations`` when the run had it.
    ideal_known : bool
        Whether an ideal alarm was given, so that tracking could be judged.
    correlation, relative_error : numpy.ndarray of float, shape (n_a,)
        Per alarm, see :class:`ChannelMetrics` (NaN where not judged).
    sign_consistent, tracking : numpy.ndarray of bool, shape (n_a,)
        Per alarm, see :class:`ChannelMetrics` (False where not judged).
    """

    channels: tuple
    isolation: np.ndarray
    isolated: bool
    tested: np.ndarray
    window: float
    fault_locations: tuple | None = None
    ideal_known: bool = False

    @property
    def n_false_alarms(self) -> int:
        """All false alarms of all channels (including reference ones)."""
        return sum(c.n_false_alarms for c in self.channels)

    def _per_channel(self, name: str, dtype) -> np.ndarray:
        return np.array([getattr(c, name) for c in self.channels], dtype=dtype)

    correlation = property(lambda self: self._per_channel("correlation", float),
                           doc="ChannelMetrics.correlation of each channel.")
    relative_error = property(lambda self: self._per_channel("relative_error", float),
                              doc="ChannelMetrics.relative_error of each channel.")
    sign_consistent = property(lambda self: self._per_channel("sign_consistent", bool),
                               doc="ChannelMetrics.sign_consistent of each channel.")
    tracking = property(lambda self: self._per_channel("tracking", bool),
                        doc="ChannelMetrics.tracking of each channel.")

    def verdicts(self) -> list:
        """One line per alarm (:meth:`ChannelMetrics.verdict`)."""
        return [c.verdict() for c in self.channels]

    def __repr__(self) -> str:
        head = (f"{len(self.channels)} alarm(s), {self.n_false_alarms} false "
                f"alarm(s), isolated {self.isolated}")
        if not self.ideal_known:
            head += "; tracking not judged (no ideal alarm given: pass ideal=)"
        return f"<AlarmMetrics: {head}; " + "; ".join(self.verdicts()) + ">"

    def as_dict(self) -> dict:
        """A JSON-serialisable summary (for ``summary.json``).

        Examples
        --------
        >>> import json, numpy as np
        >>> from types import SimpleNamespace
        >>> t = np.arange(0, 10, 0.5)
        >>> run = SimpleNamespace(t=t, r=0 * t, f=(t >= 5) * 1.0,
        ...                       a=(t >= 6) * 1.0)
        >>> d = alarm_metrics(run, 0.5).as_dict()
        >>> d["channels"][0]["detection_delay"], d["isolated"]
        (1.0, True)
        >>> _ = json.dumps(d, allow_nan=False)
        """
        locs = None
        if self.fault_locations is not None:
            locs = [list(loc) if isinstance(loc, tuple) else loc
                    for loc in self.fault_locations]
        return dict(channels=[c.as_dict() for c in self.channels],
                    isolation=self.isolation.tolist(),
                    isolated=self.isolated, tested=self.tested.tolist(),
                    window=self.window, n_false_alarms=self.n_false_alarms,
                    fault_locations=locs, ideal_known=self.ideal_known,
                    tracking_criteria=dict(
                        min_correlation=TRACKING_MIN_CORRELATION,
                        max_relative_error=TRACKING_MAX_RELATIVE_ERROR))


# ----------------------------------------------------------------------------
# scoring
# ----------------------------------------------------------------------------

def _check_alarm_metrics_args(sim, threshold, alarm_for, window, ideal):
    """Validated run, thresholds, tracked faults, window and ideal alarms."""
    t, r, f, a, locations = _read_run(sim)
    n_a, n_f = a.shape[1], f.shape[1]
    thr = _thresholds(threshold, n_a)
    tracks = _alarm_for(alarm_for, n_a, n_f)
    if window is None:
        window = _DEFAULT_WINDOW_FRACTION * (t[-1] - t[0])
    else:
        window = as_positive_float(window, "window")
    ideal = _ideal_alarms(sim, ideal, t, f)
    return t, r, f, a, locations, thr, tracks, float(window), ideal


def _ideal_alarms(sim, ideal, t, f):
    """The (N, n_f) ideal alarms from ``ideal`` (or ``sim.ideal``), or None."""
    name = "ideal"
    if ideal is None:
        ideal, name = getattr(sim, "ideal", None), "sim.ideal"
    if ideal is None:
        return None
    if callable(ideal):
        ideal, name = ideal(t, f), f"{name}(t, f)"
    out = _columns(ideal, name, t.size)
    if out.shape[1] != f.shape[1]:
        raise ValueError(
            f"Parameter {name} has {out.shape[1]} column(s) but sim.f has "
            f"{f.shape[1]} fault column(s); give the ideal alarm of each fault "
            "column (e.g. Design.ideal_alarm(sim.t, sim.f)).")
    return out


def _episodes(t, magnitude, thr, fs, last_reference, window, k):
    """The episodes of alarm ``k`` sorted by kind (see :func:`alarm_metrics`)."""
    present = fs.present if fs is not None else np.zeros(t.size, dtype=bool)
    episodes = {"detection": [], "false": [], "reference": []}
    for first, last in _runs(magnitude > thr):
        ts = t[first]
        recent_ref = ts - last_reference[first] <= window
        # a fault that is changing right now has its last change at ts,
        # so it always wins against an earlier reference change
        if recent_ref and (fs is None
                           or last_reference[first] > fs.last_change[first]):
            kind = "reference"
        elif present[first]:
            kind = "detection"
        else:
            kind = "false"
        episodes[kind].append(AlarmEpisode(
            channel=k, start=float(ts), stop=float(t[last]),
            peak=float(magnitude[first:last + 1].max()), kind=kind))
    return episodes


def _fault_window(t, fs, window) -> np.ndarray:
    """From ``window`` s before the fault's onset to its last present sample."""
    last = t[np.flatnonzero(fs.present)[-1]]
    return (t >= fs.onset - window) & (t <= last)


def _tracking(t, a_k, ideal_j, fs, thr, window, first_detection) -> dict:
    """Correlation, relative error, sign consistency of one alarm (a dict)."""
    unknown = dict(correlation=math.nan, relative_error=math.nan,
                   sign_consistent=False, judged=False)
    if ideal_j is None or fs is None or not fs.occurs:
        return unknown
    inside = _fault_window(t, fs, window)
    x, y = a_k[inside], ideal_j[inside]
    norm_y = np.linalg.norm(y)
    if norm_y == 0:
        return unknown
    error = float(np.linalg.norm(x - y) / norm_y)
    dx, dy = x - x.mean(), y - y.mean()
    sx, sy = np.linalg.norm(dx), np.linalg.norm(dy)
    if sy == 0:
        corr = math.nan            # a constant ideal alarm has no shape
    elif sx == 0:
        corr = 0.0                 # a constant alarm shares none of it
    else:
        corr = float(np.clip(dx @ dy / (sx * sy), -1.0, 1.0))
    sign = False
    if first_detection is not None:
        # the sign a perfect alarm would announce the fault with: at its own
        # first crossing of the same threshold after the onset (its largest
        # magnitude if it never crosses)
        after = inside & (t >= fs.onset)
        idx = np.flatnonzero(after & (np.abs(ideal_j) > thr))
        ref = idx[0] if idx.size else np.flatnonzero(after)[
            np.argmax(np.abs(ideal_j[after]))]
        k0 = int(np.searchsorted(t, first_detection.start))
        sign = bool(np.sign(a_k[k0]) == np.sign(ideal_j[ref]) != 0)
    return dict(correlation=corr, relative_error=error,
                sign_consistent=sign, judged=True)


def _channel(t, a_k, thr_k, j, fs, last_reference, window, k, ideal):
    """The :class:`ChannelMetrics` of alarm ``k`` tracking fault ``j``."""
    magnitude = np.abs(a_k)
    present = fs.present if fs is not None else np.zeros(t.size, dtype=bool)
    episodes = _episodes(t, magnitude, thr_k, fs, last_reference, window, k)
    delay, missed, first = None, False, None
    if fs is not None and fs.occurs:
        after = [e for e in episodes["detection"] if e.start >= fs.onset]
        if after:
            first = after[0]
            delay = float(first.start - fs.onset)
        else:
            missed = True
    ideal_j = None if ideal is None or j is None else ideal[:, j]
    tr = _tracking(t, a_k, ideal_j, fs, thr_k, window, first)
    tracking = bool(tr["judged"] and delay is not None and tr["sign_consistent"]
                    and tr["correlation"] >= TRACKING_MIN_CORRELATION
                    and tr["relative_error"] <= TRACKING_MAX_RELATIVE_ERROR)
    return ChannelMetrics(
        channel=k, fault=j, threshold=float(thr_k),
        detection_delay=delay, missed=missed,
        detections=tuple(episodes["detection"]),
        false_alarms=tuple(episodes["false"]),
        reference_alarms=tuple(episodes["reference"]),
        peak=float(magnitude.max()),
        peak_while_fault=float(magnitude[present].max(initial=0.0)),
        peak_without_fault=float(magnitude[~present].max(initial=0.0)),
        tracking=tracking, **tr)


def _isolation(t, magnitude, thr, faults, tracks):
    """Isolation matrix, tested faults and the isolated verdict."""
    n_a, n_f = magnitude.shape[1], len(faults)
    firing = magnitude > thr[None, :]
    present_all = np.array([fs.present for fs in faults]).reshape(n_f, t.size)
    isolation = np.zeros((n_a, n_f), dtype=bool)
    tested = np.zeros(n_f, dtype=bool)
    for j in range(n_f):
        others = np.delete(present_all, j, axis=0).any(axis=0)
        alone = present_all[j] & ~others
        tested[j] = bool(alone.any())
        isolation[:, j] = firing[alone].any(axis=0)
    expected = np.array([[tracks[k] == j for j in range(n_f)]
                         for k in range(n_a)], dtype=bool).reshape(n_a, n_f)
    isolated = bool(tested.any()
                    and np.all(isolation[:, tested] == expected[:, tested]))
    return isolation, tested, isolated


def alarm_metrics(sim, threshold, *, alarm_for=None, window=None, ideal=None
                  ) -> AlarmMetrics:
    """Detection delays, false alarms, tracking and isolation of a run's alarms.

    An alarm fires where ``|a_k| > threshold_k``; each run of firing samples
    is an episode and gets one kind, decided at its first sample (the module
    docstring defines *present*, *changing* and *reference change*):

    1. a reference change happened within ``window`` before, later than the
       last change of the tracked fault: ``'reference'`` (the false alarm on
       a reference change of thesis 6.4, Figure 35); a fault that is
       changing at that sample has its last change there, so it is never
       outranked by a reference change;
    2. the tracked fault is present: ``'detection'``;
    3. otherwise: ``'false'`` (also when another fault caused it).

    With ``ideal`` each alarm is also compared with the ideal alarm of its
    fault (correlation, relative error, sign, and the verdict ``tracking``;
    the module docstring defines them): an alarm that crosses its threshold
    with the wrong sign or shape is a detection that does not track.

    Parameters
    ----------
    sim : object with attributes ``t, r, f, a``
        A simulation result (e.g. ``fourdof_edu.simulate.SimResult``) or any
        object with ``t (N,)``, ``r (N, n_r)``, ``f (N, n_f)``, ``a (N, n_a)``
        and optionally ``fault_locations`` and ``ideal``.
    threshold : float or array_like
        One threshold (> 0) for all alarms or one per alarm channel.
    alarm_for : sequence of int or None, optional
        ``alarm_for[k]`` is the fault column alarm ``k`` tracks, or None for
        an alarm with no fault. Default: alarm ``k`` tracks fault ``k`` (None
        for ``k >= n_f``).
    window : float, optional
        Seconds after a reference change (and after a fault change) during
        which the change is taken as the cause of an alarm, and the lead-in
        of the fault window. Default: 10 % of the run length,
        ``0.1 (t[-1] - t[0])``.
    ideal : array_like (N, n_f) or callable, optional
        The ideal alarm of each fault column (what a perfect alarm tracking
        that fault shows, ``W_d f``), or a function ``ideal(t, f)`` returning
        it, such as ``Design.ideal_alarm``. Default: ``sim.ideal`` if the run
        has it, else tracking is not judged (NaN and False).

    Returns
    -------
    AlarmMetrics
        Per channel: detection delay, missed detection, episodes by kind,
        peaks and tracking; and the isolation matrix.

    Raises
    ------
    TypeError, ValueError
        If ``sim`` lacks a field or its shapes disagree, the threshold is not
        positive or has the wrong length, ``alarm_for`` is malformed, or
        ``ideal`` does not have one finite column per fault.

    Examples
    --------
    A fault steps up at t = 5 s; the alarm follows 1 s later and also has a
    blip at t = 2 s, before the fault:

    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> t = np.arange(0, 10, 0.5)
    >>> a = (t >= 6) * 1.0 + (t == 2) * 0.8
    >>> run = SimpleNamespace(t=t, r=0 * t, f=(t >= 5) * 1.0, a=a)
    >>> m = alarm_metrics(run, 0.5)
    >>> m.channels[0].detection_delay
    1.0
    >>> [(e.start, e.kind) for e in m.channels[0].false_alarms]
    [(2.0, 'false')]

    Against the ideal alarm (here the fault itself) it detects but lags
    too much to track:

    >>> c = alarm_metrics(run, 0.5, ideal=run.f).channels[0]
    >>> bool(c.tracking), round(c.correlation, 2), round(c.relative_error, 2)
    (False, 0.52, 0.45)
    """
    t, r, f, a, locations, thr, tracks, window, ideal = \
        _check_alarm_metrics_args(sim, threshold, alarm_for, window, ideal)
    faults = [_FaultState(t, f[:, j], window) for j in range(f.shape[1])]
    last_reference = _last_event_time(t, _change_mask(r))
    channels = tuple(
        _channel(t, a[:, k], thr[k], tracks[k],
                 None if tracks[k] is None else faults[tracks[k]],
                 last_reference, window, k, ideal)
        for k in range(a.shape[1]))
    isolation, tested, isolated = _isolation(t, np.abs(a), thr, faults, tracks)
    return AlarmMetrics(channels=channels, isolation=isolation,
                        isolated=isolated, tested=tested, window=window,
                        fault_locations=locations,
                        ideal_known=ideal is not None)



def _check_threshold_args(sim, margin, floor):
    """The alarms of a fault-free run, the margin and the floor, checked."""
    t, r, f, a, _ = _read_run(sim)
    margin = as_positive_float(margin, "margin")
    if margin < 1:
        raise ValueError(
            f"Parameter margin should be >= 1, but got {margin!r}: a threshold "
            "below the largest fault-free |a| raises a false alarm on the very "
            "run it was derived from.")
    floor = as_positive_float(floor, "floor", allow_zero=True)
    if f.shape[1] and np.any(f != 0):
        j = int(np.argmax(np.any(f != 0, axis=0)))
        first = t[np.argmax(f[:, j] != 0)]
        raise ValueError(
            f"Parameter sim is not fault free: fault column {j} is nonzero from "
            f"t = {first:g}. A threshold must come from a run without faults "
            "(with noise, perturbations and reference changes), otherwise it "
            "is set by the very faults it should detect.")
    return a, margin, floor


def threshold_from_fault_free(sim, *, margin=2.0, floor=0.0) -> np.ndarray:
    """Alarm thresholds from a fault-free run: ``margin * max|a|`` per alarm.

    Why from a fault-free run: an alarm must stay quiet on everything that
    is *not* a fault, noise, model error (perturbation) and reference
    changes (thesis 2.2, Figures 2 and 3), while it must fire on faults. A
    threshold is the one knob that trades the two: lower, the faults are
    detected earlier and smaller ones at all, but the non-fault excursions
    become false alarms; higher, fewer false alarms but later or missed
    detections. Only a run without faults shows how large the alarm gets on
    its own, so that is where the threshold is measured; the ``margin``
    covers what that one run did not show (another noise realisation, a
    different perturbation). Include in the fault-free run everything the
    plant will see in operation, or the threshold will be too low.

    Parameters
    ----------
    sim : object with attributes ``t, r, f, a``
        A fault-free run: ``f`` must be identically zero.
    margin : float, optional
        Factor >= 1 on the largest fault-free ``|a|`` (default 2). A margin
        below 1 would put the threshold under a value the alarm reached
        without a fault, a certain false alarm.
    floor : float, optional
        Lower bound (>= 0) on every threshold, e.g. for a noise-free run.

    Returns
    -------
    numpy.ndarray
        One threshold (> 0) per alarm channel.

    Raises
    ------
    ValueError
        If the run contains a fault, ``margin < 1``, ``floor < 0``, or an
        alarm is identically zero and ``floor`` is 0 (the threshold would be
        0: pass a ``floor``).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 1, 11)
    >>> run = SimpleNamespace(t=t, r=0 * t, f=0 * t,
    ...                       a=np.column_stack([0.1 * np.sin(9 * t), 0 * t]))
    >>> threshold_from_fault_free(run, margin=2.0, floor=0.05).round(4)
    array([0.1955, 0.05  ])
    """
    a, margin, floor = _check_threshold_args(sim, margin, floor)
    thr = np.maximum(margin * np.abs(a).max(axis=0), floor)
    if np.any(thr <= 0):
        k = int(np.argmax(thr <= 0))
        raise ValueError(
            f"Alarm {k} is identically zero on the fault-free run, so the "
            "threshold would be 0 and any nonzero value would fire it. Pass "
            "floor > 0 (the smallest alarm level you want to act on).")
    return thr


# ----------------------------------------------------------------------------
# decision logic
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class DecisionResult:
    """Fault decisions of a signature table (see :func:`decision_logic`).

    Attributes
    ----------
    t : numpy.ndarray
        The time grid of the run.
    pattern : numpy.ndarray of bool, shape (N, n_a)
        Which alarms fire at each time.
    decided : numpy.ndarray of int, shape (N,)
        The fault whose signature equals the pattern, -1 when no alarm fires
        or the pattern matches no signature.
    unmatched : numpy.ndarray of bool, shape (N,)
        Alarms fire but in a pattern that is no fault's signature.
    logical : numpy.ndarray of bool, shape (N, n_f)
        ``logical[:, j] = decided == j``: one "logical alarm" per fault.
    signatures : numpy.ndarray of int, shape (n_f, n_a)
        The signature table used.
    """

    t: np.ndarray
    pattern: np.ndarray
    decided: np.ndarray
    unmatched: np.ndarray
    logical: np.ndarray
    signatures: np.ndarray

    def as_alarm_run(self, sim) -> SimpleNamespace:
        """The logical alarms as a run for :func:`alarm_metrics`.

        ``alarm_metrics(result.as_alarm_run(sim), 0.5)`` scores the decisions
        (logical alarm ``j`` is 1.0 where fault ``j`` is decided, else 0.0).
        """
        t, r, f, _, locations = _read_run(sim)
        if t.size != self.t.size or np.any(t != self.t):
            raise ValueError("Parameter sim has a different time grid from the "
                             "run these decisions were made on.")
        return SimpleNamespace(t=t, r=r, f=f, a=self.logical.astype(float),
                               fault_locations=locations)


def _signatures(signatures, n_f: int, n_a: int) -> np.ndarray:
    S = as_matrix(signatures, "signatures", allow_complex=False)
    if S.shape != (n_f, n_a) or np.ndim(signatures) != 2:
        raise ValueError(
            f"Parameter signatures has shape {np.shape(signatures)} but should be "
            f"({n_f}, {n_a}): one row per fault column of sim.f, one column "
            "per alarm of sim.a.")
    if not np.all((S == 0) | (S == 1)):
        raise ValueError(
            "Parameter signatures should contain only 0 and 1 (1: the fault "
            f"is expected to fire that alarm), but got {S.tolist()}.")
    S = S.astype(int)
    for j in range(n_f):
        if not S[j].any():
            raise ValueError(
                f"Row {j} of parameter signatures is all zero: a fault that "
                "fires no alarm can never be decided. Give it at least one 1.")
        for i in range(j):
            if np.array_equal(S[i], S[j]):
                raise ValueError(
                    f"Faults {i} and {j} have the same signature {S[j].tolist()}"
                    ": the alarms cannot tell them apart (they are not "
                    "isolable). Add an alarm that separates them.")
    return S


def _check_decision_logic_args(sim, thresholds, signatures, hold):
    """The run's t and a, thresholds, signature table and hold, checked."""
    t, r, f, a, _ = _read_run(sim)
    n_a, n_f = a.shape[1], f.shape[1]
    if n_f == 0:
        raise ValueError("Parameter sim.f has no columns: decision logic needs "
                         "at least one fault to decide between.")
    thr = _thresholds(thresholds, n_a, "thresholds")
    S = _signatures(signatures, n_f, n_a)
    if isinstance(hold, bool) or not isinstance(hold, (int, float, np.integer, np.floating)) \
            or not np.isfinite(hold) or hold < 0:
        raise ValueError(f"Parameter hold should be a time in seconds >= 0, but got "
                         f"{describe(hold)}.")
    return t, a, thr, S, float(hold)


def decision_logic(sim, thresholds, signatures, *, hold=0.0) -> DecisionResult:
    """Fault isolation by a table of fault signatures (thesis 2.2, 6.2.4).

    Each fault is expected to fire a known set of alarms, its *signature*.
    At every sample the alarms that fire form a pattern; the decided fault
    is the one whose signature equals the pattern (none when no alarm
    fires). In thesis 6.2.4 a fault on sensor 1 raises alarm 1 *and* a false
    alarm 2, while a fault on sensor 2 raises only alarm 2; with signatures
    ``[[1, 1], [0, 1]]`` the pattern "both alarms" is read as "sensor 1" and
    alarm 2's false alarm disappears from the logical alarms. Only the
    stationary pattern is judged: while the alarms of a fault cross their
    thresholds one after the other the pattern may briefly match another
    signature or none.

    Parameters
    ----------
    sim : object with attributes ``t, r, f, a``
        The run (``f`` is used only for its number of columns).
    thresholds : float or array_like
        One threshold (> 0) or one per alarm.
    signatures : array_like, shape (n_f, n_a)
        ``signatures[j, k] = 1`` when fault ``j`` is expected to fire alarm
        ``k``, else 0. Rows must be nonzero and distinct.
    hold : float, optional
        Seconds an alarm keeps counting as fired after it last exceeded its
        threshold (a latch, default 0). The alarms of one fault cross their
        thresholds at slightly different times and oscillate through them;
        holding each for a second or two lets them form one pattern.

    Returns
    -------
    DecisionResult
        Pattern, decided fault per sample (-1 for none), unmatched patterns
        and the logical alarms ``(N, n_f)``.

    Raises
    ------
    TypeError, ValueError
        If the run or the thresholds are malformed, or the signature table
        has the wrong shape, entries other than 0 and 1, an all-zero row or
        two equal rows (faults that cannot be told apart).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> a = np.array([[0, 0], [1, 1], [0, 1], [1, 0]], dtype=float)
    >>> run = SimpleNamespace(t=np.arange(4.0), r=np.zeros(4),
    ...                       f=np.zeros((4, 2)), a=a)
    >>> decision_logic(run, 0.5, [[1, 1], [0, 1]]).decided
    array([-1,  0,  1, -1])
    """
    t, a, thr, S, hold = _check_decision_logic_args(sim, thresholds,
                                                    signatures, hold)
    n_a, n_f = a.shape[1], S.shape[0]
    pattern = np.abs(a) > thr[None, :]
    if hold > 0:
        # latch: fired at t if it exceeded the threshold somewhere in [t - hold, t]
        held = np.zeros_like(pattern)
        for k in range(n_a):
            times = t[pattern[:, k]]
            if times.size:
                idx = np.searchsorted(times, t, side="right") - 1
                ok = idx >= 0
                held[ok, k] = t[ok] - times[idx[ok]] <= hold
        pattern = held
    match = np.all(pattern[:, None, :] == S[None, :, :].astype(bool), axis=2)
    any_alarm = pattern.any(axis=1)
    # no signature is all zero, so "no alarm" matches no row and gives -1
    decided = np.where(match.any(axis=1), np.argmax(match, axis=1), -1)
    logical = decided[:, None] == np.arange(n_f)[None, :]
    return DecisionResult(t=t, pattern=pattern, decided=decided,
                          unmatched=any_alarm & (decided < 0),
                          logical=logical, signatures=S)


# ----------------------------------------------------------------------------
# observer residuals (thesis Figure 4)
# ----------------------------------------------------------------------------

def _unobservable_modes(A: np.ndarray, C: np.ndarray) -> list:
    """Eigenvalues of A that fail the PBH rank test [lambda I - A; C]."""
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(np.vstack([A, C]), 2))
    modes = []
    for lam in np.linalg.eigvals(A):
        M = np.vstack([lam * np.eye(n) - A, C.astype(complex)])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] <= _PBH_RTOL * scale:
            modes.append(complex(lam))
    return modes


def _default_poles(A: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvals(A)
    rho = np.abs(lam).max(initial=0.0)
    sigma_min = 0.1 * rho if rho > 0 else 1.0
    poles = _DEFAULT_SPEEDUP * (-np.maximum(np.abs(lam.real), sigma_min)
                                + 1j * lam.imag)
    # spread repeated values (a conjugate pair moves together)
    out, seen = [], []
    for p in poles:
        k = sum(abs(p - q) <= 1e-9 * max(1.0, abs(p)) for q in seen)
        seen.append(p)
        out.append(p * (1 + 0.1 * k))
    out = np.array(out)
    return np.where(np.abs(out.imag) <= 1e-12 * np.abs(out), out.real, out)


def _check_poles(poles, n: int, p_out: int) -> np.ndarray:
    P = as_real_vector(poles, "poles", allow_complex=True)
    if P.size != n:
        raise ValueError(
            f"Parameter poles has {P.size} entries but the plant has {n} "
            f"states; a full-order observer needs exactly {n} poles.")
    if not np.allclose(np.sort_complex(P), np.sort_complex(P.conj()),
                       rtol=1e-10, atol=1e-12):
        raise ValueError(
            f"Parameter poles [{format_poles(P)}] is not closed under "
            "complex conjugation; a real observer gain needs every complex "
            "pole together with its conjugate.")
    bad = list(unstable_of(P))          # the package's one stability rule
    if bad:
        raise ValueError(
            f"Parameter poles has unstable poles at {format_poles(bad)}: the "
            "residual's error dynamics would not decay (it would drift without "
            "any fault). Choose poles with negative real parts.")
    for z in P:
        mult = int(np.sum(np.abs(P - z) <= 1e-9 * max(1.0, abs(z))))
        if mult > p_out:
            raise ValueError(
                f"Parameter poles places {format_poles(z)} {mult} times, but with "
                f"{p_out} output(s) pole placement can repeat a pole at most "
                f"{p_out} time(s). Spread the poles slightly.")
    return P


def _check_covariance(Q, n: int, name: str, definite: bool) -> np.ndarray:
    try:
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
    except (TypeError, ValueError):
        raise TypeError(f"Parameter {name} should be a real ({n}, {n}) matrix, "
                        f"but got {describe(Q)}.") from None
    if Q.shape != (n, n):
        raise ValueError(f"Parameter {name} has shape {Q.shape} but should be "
                         f"({n}, {n}).")
    if not np.all(np.isfinite(Q)):
        raise ValueError(f"Parameter {name} contains NaN or infinite entries.")
    scale = max(1.0, np.abs(Q).max())
    if np.abs(Q - Q.T).max() > 1e-12 * scale:
        raise ValueError(f"Parameter {name} should be symmetric (a covariance "
                         "matrix), but Q != Q.T.")
    eig = np.linalg.eigvalsh((Q + Q.T) / 2)
    if definite and eig.min() <= 0:
        raise ValueError(
            f"Parameter {name} should be positive definite (every measurement "
            f"is noisy), but its smallest eigenvalue is {eig.min():.3g}.")
    if not definite and eig.min() < -1e-12 * scale:
        raise ValueError(
            f"Parameter {name} should be positive semidefinite (a covariance "
            f"matrix), but its smallest eigenvalue is {eig.min():.3g}.")
    return (Q + Q.T) / 2


def observer_gain(G, *, poles=None, kalman=None) -> np.ndarray:
    """Observer gain ``L`` such that ``A - L C`` is stable (thesis Figure 4).

    Parameters
    ----------
    G : control.StateSpace or control.TransferFunction
        The plant ``x' = A x + B u``, ``y = C x + D u``.
    poles : array_like, optional
        The wanted eigenvalues of ``A - L C`` (``n`` of them, stable, closed
        under conjugation), placed with ``scipy.signal.place_poles``.
        Default rule: every plant eigenvalue ``s + jw`` becomes
        ``3 (-max(|s|, s_min) + jw)``, three times faster and mirrored into
        the left half plane, with ``s_min`` a tenth of the largest plant
        eigenvalue magnitude (1 rad/s if all are 0); repeated values are
        spread by 10 % so that pole placement is well defined.
    kalman : tuple (Qw, Rv), optional
        Instead of poles: the steady-state Kalman gain for state noise of
        covariance ``Qw`` (n, n), positive semidefinite, and measurement
        noise ``Rv`` (p, p), positive definite, from the filter Riccati
        equation ``A P + P A^T - P C^T Rv^-1 C P + Qw = 0``, ``L = P C^T
        Rv^-1``. (Noise of covariance ``Qu`` on the inputs is
        ``Qw = B Qu B^T``.)

    Returns
    -------
    numpy.ndarray
        ``L`` of shape (n, p).

    Raises
    ------
    ValueError
        If a mode of ``A`` is unobservable from ``y`` and not stable (no
        observer can make the residual converge), or unobservable with pole
        placement (it cannot be moved), or the poles or covariances are
        invalid, or the Kalman filter is not stabilising.

    Examples
    --------
    >>> import control, numpy as np
    >>> G = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    >>> L = observer_gain(G, poles=[-2, -3])
    >>> np.sort(np.linalg.eigvals(G.A - L @ G.C).real).round(10)
    array([-3., -2.])
    """
    G = as_statespace(G, "G")
    if poles is not None and kalman is not None:
        raise ValueError("Parameters poles and kalman are alternatives: give "
                         "observer poles or Kalman covariances, not both.")
    A, C = G.A, G.C
    n, p_out = G.nstates, G.noutputs
    if n == 0:
        if poles is not None and np.size(poles):
            raise ValueError("Parameter poles was given but the plant G is "
                             "static (no states): its observer has no poles.")
        return np.zeros((0, p_out))
    unobs = _unobservable_modes(A, C)
    undetectable = list(unstable_of(unobs))
    if undetectable:
        raise ValueError(
            f"The plant G is not detectable: its mode at s = "
            f"{format_poles(undetectable)} is unobservable from "
            "the outputs y and not stable. No observer can make that residual "
            "converge: the estimation error of this mode grows (or stays) "
            "whatever L is. Measure an output that sees the mode.")
    if kalman is None:
        return _placed_gain(A, C, poles, unobs)
    return _kalman_gain(A, C, kalman)


def _placed_gain(A, C, poles, unobs) -> np.ndarray:
    """Observer gain by pole placement (default poles: :func:`_default_poles`)."""
    n, p_out = A.shape[0], C.shape[0]
    if unobs:
        raise ValueError(
            f"The mode of G at s = {format_poles(unobs)} is "
            "unobservable from the outputs y, so pole placement cannot move "
            "it. Use a minimal realisation of G, or kalman=(Qw, Rv) (which "
            "leaves the stable unobservable mode where it is).")
    P = _default_poles(A) if poles is None else _check_poles(poles, n, p_out)
    try:
        res = scipy.signal.place_poles(A.T, C.T, P)
    except (ValueError, np.linalg.LinAlgError) as err:
        raise ValueError(f"Pole placement failed for poles "
                         f"[{format_poles(P)}]: {err}") from None
    return np.asarray(res.gain_matrix, dtype=float).T


def _check_kalman_args(kalman, n: int, p_out: int):
    """The covariances ``(Qw, Rv)`` of ``kalman=``, checked."""
    if not (isinstance(kalman, (tuple, list)) and len(kalman) == 2):
        raise TypeError(f"Parameter kalman should be a pair (Qw, Rv) of "
                        f"covariance matrices, but got {describe(kalman)}.")
    Qw, Rv = kalman
    Qw = _check_covariance(Qw, n, "kalman[0] (Qw)", definite=False)
    Rv = _check_covariance(Rv, p_out, "kalman[1] (Rv)", definite=True)
    return Qw, Rv


def _kalman_gain(A, C, kalman) -> np.ndarray:
    """Steady-state Kalman gain from the filter Riccati equation."""
    Qw, Rv = _check_kalman_args(kalman, A.shape[0], C.shape[0])
    try:
        P = scipy.linalg.solve_continuous_are(A.T, C.T, Qw, Rv)
    except (ValueError, np.linalg.LinAlgError) as err:
        raise ValueError(
            f"The Kalman filter Riccati equation has no stabilising solution "
            f"({err}); usually a mode on the imaginary axis gets no noise "
            "from Qw. Make Qw positive definite.") from None
    L = P @ C.T @ np.linalg.inv(Rv)
    bad = list(unstable_poles(A - L @ C))
    if bad:
        raise ValueError(
            f"The Kalman gain leaves A - L C with unstable poles at "
            f"{format_poles(bad)}: a mode on the imaginary axis gets no noise "
            "from Qw. Make Qw positive definite.")
    return L


def observer_residual(G, *, poles=None, kalman=None) -> control.StateSpace:
    """Residual generator from a full-order observer (thesis Figure 4).

    The observer ``xhat' = A xhat + B u + L (y - C xhat - D u)`` runs beside
    the plant on its known input ``u`` and measured output ``y``; the
    residual is the output estimation error ``r = y - C xhat - D u``. For the
    nominal plant without faults the error ``e = x - xhat`` obeys
    ``e' = (A - L C) e``, so ``r = C e`` decays to zero from any initial
    error whatever ``u`` is. An additive actuator fault ``f`` (the plant
    gets ``u + f``) gives ``e' = (A - L C) e + (B - L D) f`` and
    ``r = C e + D f``; a sensor fault ``f`` (``y + f`` is measured) gives
    ``r = (I - C (sI - A + L C)^-1 L) f``.

    Parameters
    ----------
    G : control.StateSpace or control.TransferFunction
        The plant from ``u`` to ``y``.
    poles, kalman
        How to choose the gain ``L``; see :func:`observer_gain` (default:
        poles three times faster than the plant's).

    Returns
    -------
    control.StateSpace
        Inputs ``u[0] ... u[m-1], y[0] ... y[p-1]``, outputs ``r[0] ...
        r[p-1]``; ``A - L C`` is its A matrix, so its poles are the observer
        poles, and the gain ``L`` is its B matrix's ``y`` block.

    Raises
    ------
    ValueError
        As :func:`observer_gain` (e.g. an undetectable plant).

    Examples
    --------
    >>> import control, numpy as np
    >>> G = control.ss(-1, 1, 1, 0)
    >>> R = observer_residual(G, poles=[-4])
    >>> R.ninputs, R.noutputs, R.poles().real.round(12)
    (2, 1, array([-4.]))
    >>> # the plant's own response gives a zero residual (here at DC)
    >>> H = R(0) @ np.array([1.0, G(0)])     # [R_u(0), R_y(0)] [1; G(0)]
    >>> float(abs(H[0]))
    0.0
    """
    G = as_statespace(G, "G")
    L = observer_gain(G, poles=poles, kalman=kalman)
    A, B, C, D = G.A, G.B, G.C, G.D
    m, p_out = G.ninputs, G.noutputs
    Ar = A - L @ C
    Br = np.hstack([B - L @ D, L])
    Cr = -C
    Dr = np.hstack([-D, np.eye(p_out)])
    return control.ss(Ar, Br, Cr, Dr,
                      inputs=[f"u[{i}]" for i in range(m)]
                      + [f"y[{i}]" for i in range(p_out)],
                      outputs=[f"r[{i}]" for i in range(p_out)],
                      name="residual")


def _fault_location(fault, G) -> tuple:
    if not (isinstance(fault, (tuple, list)) and len(fault) == 2):
        raise TypeError(
            f"Parameter fault should be a pair like ('actuator', 0) or "
            f"('sensor', 1), but got {describe(fault)}.")
    kind, index = fault
    check_choice(kind, "fault[0]", ("actuator", "sensor"), "where the fault acts")
    size = G.ninputs if kind == "actuator" else G.noutputs
    if isinstance(index, bool) or not isinstance(index, numbers.Integral) \
            or not 0 <= index < size:
        raise ValueError(
            f"Parameter fault has index {index!r} but the plant has {size} "
            f"{kind}s (valid indices 0 to {size - 1}).")
    return kind, int(index)


def as_residual_generator(R, G):
    """``R`` and ``G`` as StateSpace, ``R`` a residual generator of ``G``.

    The one check of the pair (used by :func:`residual_response` and by
    ``fourdof_edu.exercises.check_residual_generator``): ``R`` takes
    ``[u; y]``, the plant input first and then the measurement, so it has
    ``G.ninputs + G.noutputs`` inputs.

    Returns
    -------
    (control.StateSpace, control.StateSpace)
        ``R`` and ``G``.

    Raises
    ------
    TypeError, ValueError
        If either is not a system, or ``R`` has the wrong number of inputs.
    """
    R = as_statespace(R, "R")
    G = as_statespace(G, "G")
    m, p = G.ninputs, G.noutputs
    if R.ninputs != m + p:
        raise ValueError(
            f"Parameter R has {R.ninputs} inputs but should have G.ninputs + "
            f"G.noutputs = {m + p}: the plant input u first, then the "
            "measurement y ([u; y]), to be a residual generator of G.")
    return R, G


def residual_response(G, R, fault) -> control.StateSpace:
    """The transfer from one additive fault to the residuals.

    The fault enters the plant ``G`` and the residual generator ``R`` (inputs
    ``[u; y]``, e.g. from :func:`observer_residual`) sees ``u`` and the
    measured ``y``. An actuator fault ``i`` adds to plant input ``i``
    (``R`` still sees the commanded ``u``), so the map is ``R_y G e_i``; a
    sensor fault ``i`` adds to measured output ``i``, so the map is
    ``R_y e_i``. The command ``u`` itself drops out when ``R`` is a residual
    generator of ``G`` (``R_u + R_y G = 0``), so it is not an input here.

    Parameters
    ----------
    G : control.StateSpace or control.TransferFunction
        The plant.
    R : control.StateSpace or control.TransferFunction
        The residual generator with ``G.ninputs + G.noutputs`` inputs.
    fault : tuple
        ``('actuator', i)`` or ``('sensor', i)``.

    Returns
    -------
    control.StateSpace
        One input (the fault), ``R.noutputs`` outputs. For an actuator fault
        its realisation holds the states of ``G`` and ``R`` (not minimal).

    Examples
    --------
    >>> import control, numpy as np
    >>> G = control.ss(-1, 1, 1, 0)
    >>> R = observer_residual(G, poles=[-4])
    >>> T = residual_response(G, R, ('actuator', 0))
    >>> round(float(np.real(T(0))), 12)   # C (-A + L C)^-1 B = 1/4
    0.25
    """
    R, G = as_residual_generator(R, G)
    m = G.ninputs
    kind, i = _fault_location(fault, G)
    By, Dy = R.B[:, m:], R.D[:, m:]
    if kind == "sensor":
        return control.ss(R.A, By[:, [i]], R.C, Dy[:, [i]])
    # x' = A x + B_i f, y = C x + D_i f; R driven by y
    n, nr = G.nstates, R.nstates
    A = np.block([[G.A, np.zeros((n, nr))], [By @ G.C, R.A]])
    B = np.vstack([G.B[:, [i]], By @ G.D[:, [i]]])
    C = np.hstack([Dy @ G.C, R.C])
    D = Dy @ G.D[:, [i]]
    return control.ss(A, B, C, D)


# ----------------------------------------------------------------------------
# exercise checker
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class DetectionCheck:
    """Verdict of :func:`check_detection`: ``ok`` and a message."""

    ok: bool
    message: str

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        return self.message


def _check_detection_args(metrics, fault, max_delay, max_false_alarms):
    """The arguments of :func:`check_detection`, checked."""
    if not isinstance(metrics, AlarmMetrics):
        raise TypeError(f"Parameter metrics should be the AlarmMetrics of "
                        f"alarm_metrics(...), but got {describe(metrics)}.")
    max_delay = as_positive_float(max_delay, "max_delay")
    if isinstance(max_false_alarms, bool) or not isinstance(
            max_false_alarms, numbers.Integral) or max_false_alarms < 0:
        raise ValueError(f"Parameter max_false_alarms should be an integer "
                         f">= 0, but got {describe(max_false_alarms)}.")
    n_f = metrics.isolation.shape[1]
    if isinstance(fault, bool) or not isinstance(fault, numbers.Integral) \
            or not 0 <= fault < n_f:
        raise ValueError(f"Parameter fault should be a fault column 0 to "
                         f"{n_f - 1}, but got {describe(fault)}.")
    return max_delay, int(max_false_alarms)


def check_detection(metrics: AlarmMetrics, *, fault: int, max_delay,
                    max_false_alarms: int = 0) -> DetectionCheck:
    """Check a detection requirement and say in words how it went.

    The requirement: every alarm that tracks ``fault`` detects it within
    ``max_delay`` seconds, and all alarms together raise at most
    ``max_false_alarms`` false alarms (of either kind, including alarms
    fired by the wrong fault). Where ``metrics`` judged tracking (an ideal
    alarm was given to :func:`alarm_metrics`), a detection must also track
    its fault: crossing the threshold with the wrong sign or shape is not
    a success.

    Parameters
    ----------
    metrics : AlarmMetrics
        From :func:`alarm_metrics`.
    fault : int
        The fault column whose detection is required (0-based, like the
        columns of ``sim.f``; the messages count alarms and faults from 1,
        as the figures and the other exercise checkers do).
    max_delay : float
        Largest acceptable detection delay (s, > 0).
    max_false_alarms : int, optional
        Largest acceptable number of false alarms (default 0).

    Returns
    -------
    DetectionCheck
        ``ok`` and a message naming delays, false alarms and what to change.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> t = np.arange(0, 10, 0.5)
    >>> run = SimpleNamespace(t=t, r=0 * t, f=(t >= 5) * 1.0, a=(t >= 6) * 1.0)
    >>> print(check_detection(alarm_metrics(run, 0.5), fault=0, max_delay=2))
    OK: alarm 1 detects fault 1 after 1 s (required within 2 s); no false alarms.

    The same alarm upside down, judged against the ideal alarm:

    >>> flipped = SimpleNamespace(t=t, r=0 * t, f=run.f, a=-run.a)
    >>> m = alarm_metrics(flipped, 0.5, ideal=run.f)
    >>> check_detection(m, fault=0, max_delay=2).ok
    False
    """
    max_delay, max_false_alarms = _check_detection_args(
        metrics, fault, max_delay, max_false_alarms)
    trackers = [c for c in metrics.channels if c.fault == fault]
    problems, facts = [], []
    if not trackers:
        problems.append(f"no alarm tracks fault {fault + 1}; pass alarm_for to "
                        "alarm_metrics")
    for c in trackers:
        if c.missed:
            problems.append(
                f"alarm {c.channel + 1} never detects fault {fault + 1} (its peak "
                f"while the fault is present is {c.peak_while_fault:.3g}, the "
                f"threshold {c.threshold:.3g}): make the residual more "
                "sensitive to this fault or lower the threshold")
        elif c.detection_delay is None:
            problems.append(f"fault {fault + 1} does not occur in this run")
        elif c.judged and not c.tracking:
            problems.append(
                f"alarm {c.channel + 1} crosses its threshold after fault "
                f"{fault + 1} starts but does not track it "
                f"({', '.join(c._tracking_reasons())}): the alarm answers "
                "something other than the fault; look at its sign and shape "
                "against the ideal alarm")
        elif c.detection_delay > max_delay:
            problems.append(
                f"alarm {c.channel + 1} detects fault {fault + 1} after "
                f"{c.detection_delay:.3g} s, later than the required "
                f"{max_delay:g} s: a faster residual or a lower threshold helps")
        else:
            facts.append(f"alarm {c.channel + 1} detects fault {fault + 1} after "
                         f"{c.detection_delay:.3g} s (required within "
                         f"{max_delay:g} s)")
    n_false = metrics.n_false_alarms
    if n_false > max_false_alarms:
        where = []
        for c in metrics.channels:
            for e in c.false_alarms + c.reference_alarms:
                label = "on a reference change" if e.kind == "reference" else ""
                where.append(f"alarm {c.channel + 1} at t = {e.start:.3g} s "
                             f"(peak {e.peak:.3g} vs threshold "
                             f"{c.threshold:.3g}) {label}".rstrip())
        shown = "; ".join(where[:3]) + ("; ..." if len(where) > 3 else "")
        problems.append(
            f"{n_false} false alarm{'s' if n_false != 1 else ''} (allowed "
            f"{max_false_alarms}): {shown}; a higher threshold or a residual "
            "less sensitive to noise helps")
    else:
        facts.append("no false alarms" if n_false == 0
                     else f"{n_false} false alarm(s), allowed {max_false_alarms}")
    if problems:
        return DetectionCheck(False, "Not yet: " + "; ".join(problems) + ".")
    return DetectionCheck(True, "OK: " + "; ".join(facts) + ".")
