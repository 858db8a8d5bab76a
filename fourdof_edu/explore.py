"""The headless weight explorer: move a weight, redesign, simulate, score.

Choosing the weights is the hard part of the method (thesis 6.4 and 7). This
module gives every design of :mod:`fourdof_edu.designs` a few *slider
parameters* derived from its weights, and a plain function that redesigns,
simulates and scores the design for any choice of them. It runs without a
notebook: the widget of :mod:`fourdof_edu.widgets` and the sweeps of
:mod:`fourdof_edu.tradeoff` are both built on it, and tests and scripts
call it directly.

* :func:`parameters` lists the parameters of a design, each with its
  default (the design file's weight), a slider range and what it means;
* :func:`weight_values` turns parameter values into weight overrides for
  :func:`fourdof_edu.designs.build`, and :func:`parameter_values` says which
  values give another design's weights;
* :func:`explore` builds the design with the weights the parameters give,
  synthesises the 4DOF controller (a fast H-infinity design or a full
  DK-iteration), simulates the thesis scenario, scores the alarm with
  :func:`fourdof_edu.diagnosis.alarm_metrics` (detection, false alarms and
  whether each alarm tracks its fault) and, if asked, draws one figure: the
  weights (Figure 22 style), mu over frequency, and the simulation;
* :func:`numbers_table` shows its numbers as a small HTML table.

How a weight becomes parameters. Each SISO weight (one per channel for
per-channel weights such as the pendulum's ``Wc = [W_theta, W_phi]``, whose
parameters are then called ``Wc0_...`` and ``Wc1_...``) is described by
what the thesis changes when it tunes it:

* a first-order low pass ``k / (tau s + 1)`` (``W_c``, ``W_f``):
  ``_gain``, its DC gain, and ``_corner``, its corner frequency in rad/s;
* any other shape (the band pass ``W_d``, the high pass ``W_a``):
  ``_gain``, a factor that multiplies the weight, and ``_shift``, a
  frequency scale factor ``c`` that moves the weight along the frequency
  axis without changing its shape, ``W(s) -> W(s / c)`` (every zero and pole
  times ``c``), as the thesis moves ``W_d`` up and down in 6.2.2;
* a constant (``W_u``, ``W_n``, ``W_y``): ``_value``.

Every parameter maps to a factor and a frequency scale of the design file's
weight, so the defaults give back exactly the design of the file; for
instance ``pendulum-input`` with ``Wd_shift=0.3, Wd_gain=0.7`` is the weight
of ``pendulum-input-low`` (thesis 6.2.2).
"""
from __future__ import annotations

import html
import math
import time
from dataclasses import dataclass, field

import numpy as np

from fourdof_edu._validate import as_positive_float, describe
from fourdof_edu.designs import build, load_spec
from fourdof_edu.lti import nd2sys, zp2sys
from fourdof_edu.plotting import plot_explore

__all__ = ["Param", "ExploreResult", "parameters", "weight_values",
           "parameter_values", "explore", "tracking_error", "numbers_table"]

#: Slider ranges, in decades either side of the design file's value: gains
#: get one and a half (the false alarm of thesis Figure 35 needs the arm
#: weight about 30 times larger), corner frequencies, frequency shifts and
#: constants one. The slider steps (in decades) divide the range, so the
#: default is a slider position.
_DECADES = {"gain": 1.5, "corner": 1.0, "shift": 1.0, "value": 1.0}
#: Slider steps per decade (the widget's step is 1 / STEPS_PER_DECADE).
STEPS_PER_DECADE = 50
#: A slider value this close to the default (relative) is the default: a
#: browser recomputes 10**exponent and may miss it by a rounding error.
_DEFAULT_RTOL = 1e-9


@dataclass(frozen=True)
class Param:
    """One slider parameter of a design's weights.

    Attributes
    ----------
    name : str
        E.g. ``'Wc0_gain'``: weight, channel (for per-channel weights) and
        role (``gain``, ``corner``, ``shift`` or ``value``).
    default : float
        The value that gives the design file's weight.
    low, high : float
        The slider range.
    log : bool
        Whether the slider is logarithmic (all weight parameters are).
    description : str
        What the parameter does, in engineering terms.
    weight : str
        The weight it belongs to, as in :meth:`Design.siso_weights`
        (``'Wc[0]'``, ``'Wd'``).
    """

    name: str
    default: float
    low: float
    high: float
    log: bool = True
    description: str = ""
    weight: str = ""


# ----------------------------------------------------------------------------
# weights <-> parameters
# ----------------------------------------------------------------------------

def _low_pass(wspec: dict):
    """(DC gain, corner) of a first-order low pass ``k / (a s + b)``, else None."""
    if wspec.get("type") != "nd":
        return None
    num = np.trim_zeros(np.asarray(wspec["num"], float), "f")
    den = np.trim_zeros(np.asarray(wspec["den"], float), "f")
    if num.size != 1 or den.size != 2 or den[1] == 0 or den[1] / den[0] <= 0:
        return None
    dc = float(wspec.get("gain", 1.0) * num[0] / den[1])
    if dc <= 0:
        return None
    return dc, float(den[1] / den[0])


def _siso_specs(spec: dict):
    """(weight name, channel or None, SISO spec) of every weight in the file."""
    for wname, wspec in spec["weights"].items():
        if isinstance(wspec, list):
            for i, c in enumerate(wspec):
                yield wname, i, c
        else:
            yield wname, None, wspec


def _prefix(wname, channel):
    return wname if channel is None else f"{wname}{channel}"


def _label(wname, channel):
    return wname if channel is None else f"{wname}[{channel}]"


def _range(default, role):
    decades = _DECADES[role]
    return (10.0 ** (math.log10(default) - decades),
            10.0 ** (math.log10(default) + decades))


def _params_of(wname, channel, wspec) -> list:
    pre, lab = _prefix(wname, channel), _label(wname, channel)
    kind = wspec.get("type")
    out = []

    def add(role, default, text):
        lo, hi = _range(default, role)
        out.append(Param(f"{pre}_{role}", float(default), lo, hi, True,
                         f"{lab}: {text}", lab))

    if kind == "const":
        value = float(wspec["value"])
        if value <= 0:
            return out       # a zero weight has no scale to move
        add("value", value, "the constant weight")
    elif _low_pass(wspec) is not None:
        dc, corner = _low_pass(wspec)
        add("gain", dc, "DC gain of the low pass")
        add("corner", corner, "corner frequency of the low pass (rad/s)")
    elif kind in ("nd", "zp"):
        add("gain", 1.0, "factor on the whole weight")
        add("shift", 1.0, "frequency scale: every zero and pole times this "
                          "factor, the shape kept (W(s) -> W(s / c))")
    return out


def parameters(name: str) -> dict:
    """The slider parameters of a design's weights.

    Parameters
    ----------
    name : str
        A design name, see :func:`fourdof_edu.designs.names`.

    Returns
    -------
    dict of str -> Param
        In the order of the design file's weights. The module docstring
        explains the parametrisation.

    Examples
    --------
    >>> p = parameters('pendulum-input')
    >>> list(p)[:5]
    ['Wu_value', 'Wa_gain', 'Wa_shift', 'Wc0_gain', 'Wc0_corner']
    >>> p['Wc0_gain'].default, p['Wc0_corner'].default    # 50 / (100 s + 1)
    (50.0, 0.01)
    >>> p['Wd_shift'].low, p['Wd_shift'].high
    (0.1, 10.0)
    """
    spec = load_spec(name)
    out = {}
    for wname, channel, wspec in _siso_specs(spec):
        for p in _params_of(wname, channel, wspec):
            out[p.name] = p
    return out


def _check_values(name: str, params: dict, values: dict) -> dict:
    unknown = sorted(set(values) - set(params))
    if unknown:
        raise ValueError(
            f"Design {name!r} has no weight parameter "
            f"{', '.join(repr(u) for u in unknown)}; its parameters are "
            f"{', '.join(params)} (see fourdof_edu.explore.parameters"
            f"({name!r})).")
    return {k: as_positive_float(v, k) for k, v in values.items()}


def _scaled_weight(wspec: dict, factor: float, shift: float):
    """``factor * W(s / shift)`` for the SISO weight described by ``wspec``."""
    kind = wspec["type"]
    if kind == "const":
        return factor * float(wspec["value"])
    if kind == "nd":
        # W(s / c): the coefficient of s^k is divided by c^k
        num = np.trim_zeros(np.asarray(wspec["num"], float), "f")
        den = np.trim_zeros(np.asarray(wspec["den"], float), "f")
        num = num / shift ** np.arange(num.size - 1, -1, -1)
        den = den / shift ** np.arange(den.size - 1, -1, -1)
        return nd2sys(num, den, factor * float(wspec.get("gain", 1.0)))
    zeros = [complex(*z) * shift for z in wspec["zeros"]]
    poles = [complex(*p) * shift for p in wspec["poles"]]
    # zeros and poles times c give c^(nz - np) W(s / c): undo that factor
    gain = factor * float(wspec["gain"]) * shift ** (len(poles) - len(zeros))
    return zp2sys(zeros, poles, gain)


def weight_values(name: str, **values) -> dict:
    """The weight overrides that parameter values stand for.

    Parameters
    ----------
    name : str
        A design name.
    **values : float
        Parameter values by name (see :func:`parameters`); the others keep
        their defaults.

    Returns
    -------
    dict
        Weight name -> a number, a SISO StateSpace or a list of them (one per
        channel), ready for :func:`fourdof_edu.designs.build`. Weights whose
        parameters all keep their defaults are left out, so that
        ``build(name, **weight_values(name))`` is the design file's design.

    Examples
    --------
    >>> w = weight_values('pendulum-input', Wc0_gain=500.0)
    >>> list(w)                      # only W_c changes, on both channels
    ['Wc']
    >>> import control
    >>> float(control.dcgain(w['Wc'][0])), float(control.dcgain(w['Wc'][1]))
    (500.0, 1.0)
    """
    params = parameters(name)
    values = _check_values(name, params, values)
    spec = load_spec(name)
    overrides = {}
    for wname, wspec in spec["weights"].items():
        chans = wspec if isinstance(wspec, list) else [wspec]
        changed, built = False, []
        for i, cspec in enumerate(chans):
            label = _label(wname, i if isinstance(wspec, list) else None)
            factor, shift = 1.0, 1.0
            for p in params.values():
                if p.weight != label:
                    continue
                v = values.get(p.name, p.default)
                if math.isclose(v, p.default, rel_tol=_DEFAULT_RTOL):
                    continue
                changed = True
                role = p.name.rsplit("_", 1)[1]
                if role == "corner":
                    shift = v / p.default
                elif role == "shift":
                    shift = v
                else:            # gain, value: a factor on the weight
                    factor = v / p.default
            built.append(_scaled_weight(cspec, factor, shift))
        if changed:
            overrides[wname] = built if isinstance(wspec, list) else built[0]
    return overrides


def _response(wspec: dict, s: np.ndarray) -> np.ndarray:
    """Frequency response of a SISO weight spec at the points ``s``."""
    kind = wspec["type"]
    if kind == "const":
        return np.full(s.shape, float(wspec["value"]), complex)
    if kind == "nd":
        return (float(wspec.get("gain", 1.0)) * np.polyval(wspec["num"], s)
                / np.polyval(wspec["den"], s))
    zeros = np.array([complex(*z) for z in wspec["zeros"]])
    poles = np.array([complex(*p) for p in wspec["poles"]])
    return (float(wspec["gain"]) * np.prod(s[:, None] - zeros, axis=1)
            / np.prod(s[:, None] - poles, axis=1))


def _poles(wspec: dict) -> np.ndarray:
    if wspec["type"] == "zp":
        return np.array([complex(*p) for p in wspec["poles"]])
    if wspec["type"] == "nd":
        return np.roots(np.trim_zeros(np.asarray(wspec["den"], float), "f"))
    return np.zeros(0)


def _factor_and_shift(base: dict, other: dict):
    """``(k, c)`` with ``other(s) = k base(s / c)``, or None if there is none."""
    pb, po = _poles(base), _poles(other)
    if pb.size != po.size:
        return None
    c = 1.0
    if pb.size:
        mb, mo = np.sort(np.abs(pb)), np.sort(np.abs(po))
        if np.any(mb == 0) or np.any(mo == 0):
            return None
        c = float(np.exp(np.median(np.log(mo / mb))))
    # check on a grid well beyond every corner: same shape up to k and c
    w = np.logspace(-6, 6, 61)
    ratio = _response(other, 1j * w) / _response(base, 1j * w / c)
    k = ratio[w.size // 2]
    if not (np.isfinite(k) and abs(k.imag) <= 1e-9 * abs(k) and k.real > 0
            and np.allclose(ratio, k, rtol=1e-6, atol=0.0)):
        return None
    return float(k.real), c


def parameter_values(name: str, base: str) -> dict:
    """Design ``name``'s weights as slider values of design ``base``.

    Many designs of the thesis are another design with a weight moved: the
    lower-frequency diagnosis of 6.2.2 is 6.2.1 with ``W_d`` shifted down,
    the over-weighted control of 6.4 is 6.2.1 with a larger, faster
    ``W_c``. This function says by how much, in ``base``'s parameters.

    Parameters
    ----------
    name : str
        The design to express.
    base : str
        The design whose parameters (:func:`parameters`) are used.

    Returns
    -------
    dict of str -> float or None
        Every parameter of ``base``; None where ``name``'s weight has a
        different shape (or ``name`` has no such weight), so that no slider
        value gives it.

    Examples
    --------
    >>> v = parameter_values('pendulum-input-low', 'pendulum-input')
    >>> round(v['Wd_shift'], 6), round(v['Wd_gain'], 6), v['Wc0_gain']
    (0.3, 0.7, 50.0)
    >>> v = parameter_values('pendulum-overweighted', 'pendulum-input')
    >>> v['Wc0_gain'], v['Wc0_corner'], v['Wc1_gain'], v['Wc1_corner']
    (500.0, 0.1, 10.0, 0.1)
    """
    params = parameters(base)
    other_weights = load_spec(name)["weights"]
    out = {}
    for wname, channel, bspec in _siso_specs(load_spec(base)):
        ospec = other_weights.get(wname)
        if isinstance(ospec, list):
            if channel is not None:
                ospec = ospec[channel] if channel < len(ospec) else None
            else:
                # one weight on every channel: the other's channels must agree
                same = all({k: v for k, v in c.items() if k != "why"}
                           == {k: v for k, v in ospec[0].items() if k != "why"}
                           for c in ospec)
                ospec = ospec[0] if same else None
        found = {}
        if ospec is not None:
            if bspec["type"] == "const" and ospec["type"] == "const":
                found["value"] = float(ospec["value"])
            elif _low_pass(bspec) is not None:
                if _low_pass(ospec) is not None:
                    found["gain"], found["corner"] = _low_pass(ospec)
            else:
                ks = _factor_and_shift(bspec, ospec)
                if ks is not None:
                    found["gain"], found["shift"] = ks
        for p in params.values():
            if p.weight == _label(wname, channel):
                out[p.name] = found.get(p.name.rsplit("_", 1)[1])
    return out


# ----------------------------------------------------------------------------
# the plain function
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class ExploreResult:
    """What :func:`explore` computed for one choice of weights.

    Attributes
    ----------
    design : fourdof_edu.designs.Design
        The design with the chosen weights.
    result : fourdof_edu.designs.DesignResult
        The synthesised controller, its closed loop, gamma and mu.
    sim : fourdof_edu.simulate.SimResult
        The thesis scenario simulated with that controller.
    metrics : fourdof_edu.diagnosis.AlarmMetrics
        The alarm scored against ``threshold``.
    threshold : float
        The design's alarm threshold (:meth:`Design.threshold`).
    figure : matplotlib.figure.Figure or None
        Weights, mu and simulation (None with ``figure=False``).
    numbers : dict
        The key numbers, see :func:`explore`.
    values : dict
        Every parameter's value (the chosen ones and the defaults).
    seconds : dict
        Wall-clock time of each stage: synthesis, simulation, metrics, figure.
    """

    design: object
    result: object
    sim: object
    metrics: object
    threshold: float
    figure: object
    numbers: dict
    values: dict
    seconds: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        # a few lines, not the design, the runs and the figure
        n = self.numbers
        defaults = parameters(self.design.name)
        moved = {k: v for k, v in self.values.items()
                 if k in defaults and not math.isclose(
                     v, defaults[k].default, rel_tol=_DEFAULT_RTOL)}
        where = ", ".join(f"{k}={v:.4g}" for k, v in moved.items()) or "defaults"
        lines = [f"ExploreResult: {self.design.name} ({self.result.method}) "
                 f"with {where}",
                 f"  gamma {n['gamma']:.4g}, mu peak {n['mu_peak']:.4g}, "
                 f"controller order {n['controller_order']}, false alarms "
                 f"{n['false_alarms']} + {n['reference_alarms']} on the "
                 "reference"]
        lines += [f"  {v}" for v in n["alarm_verdicts"]]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        return numbers_table(self.numbers)


def _reference_step_time(sim) -> float | None:
    """Time of the first reference change of a run, None without one."""
    r = np.asarray(sim.r, float).reshape(len(sim.t), -1)
    if r.size == 0:
        return None
    moved = np.any(np.abs(r - r[0]) > 1e-12 * max(1.0, np.abs(r).max()), axis=1)
    if not moved.any():
        return None
    return float(np.asarray(sim.t)[np.argmax(moved)])


def tracking_error(sim, n_y: int) -> float:
    """RMS of the tracked outputs' error after the first reference step.

    The references are tracked by the last ``n_r`` outputs (the arm position
    of the pendulum, both outputs of the article plant), as in the
    interconnections of the design files (``Process(2) - r``); the RMS is
    the time average ``sqrt(1/T int |y - r|^2 dt)`` over the samples from
    the first reference change to the end (the whole run without one), so
    it does not depend on how the simulation grid is spaced.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
    n_y : int
        Number of plant outputs.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0, 2, 201)
    >>> r = (t >= 1.0)[:, None] * 1.0
    >>> y = np.column_stack([0 * t, r[:, 0] - 0.5])    # arm always 0.5 low
    >>> round(tracking_error(SimpleNamespace(t=t, r=r, y=y), 2), 12)
    0.5
    """
    t = np.asarray(sim.t, float)
    r = np.asarray(sim.r, float).reshape(t.size, -1)
    y = np.asarray(sim.y, float).reshape(t.size, -1)
    n_r = r.shape[1]
    e = y[:, n_y - n_r:n_y] - r
    t0 = _reference_step_time(sim)
    keep = t >= (t[0] if t0 is None else t0)
    tk, ek = t[keep], np.sum(e[keep] ** 2, axis=1)
    if tk.size < 2:
        return float(np.sqrt(ek.mean()))
    return float(np.sqrt(np.trapezoid(ek, tk) / (tk[-1] - tk[0])))


def _tracking(metrics):
    """Per alarm: (tracks, correlation, relative error), None where not judged.

    :func:`fourdof_edu.diagnosis.alarm_metrics` compares each alarm with the
    ideal alarm ``W_d f`` over the fault window (thesis 6.2: the alarm should
    *be* the weighted fault, not merely cross a threshold); where it could
    not judge (no fault for that alarm, or the fault does not occur) the
    three are None.
    """
    chans = metrics.channels
    return (tuple(bool(c.tracking) if c.judged else None for c in chans),
            tuple(float(c.correlation) if c.judged else None for c in chans),
            tuple(float(c.relative_error) if c.judged else None for c in chans))


def _numbers(design, result, sim, metrics) -> dict:
    chans = metrics.channels
    tracks, corr, rel = _tracking(metrics)
    assigned = [k for k, c in enumerate(chans) if c.fault is not None]
    missed = sum(chans[k].missed for k in assigned)
    # an alarm that crosses its threshold without following its fault
    # (wrong sign, wrong shape) is no detection to be proud of
    not_tracking = sum(1 for k in assigned
                       if not chans[k].missed and tracks[k] is False)
    worst = [chans[k].detection_delay for k in assigned
             if chans[k].detection_delay is not None]
    pendulum = design.spec["plant"].startswith("pendulum")
    return {
        "gamma": float(result.gamma),
        "mu_peak": float(result.mu_peak),
        "controller_order": int(result.controller_order),
        "detection_delays": tuple(c.detection_delay for c in chans),
        # the slowest alarm that has a fault; NaN when one of them never
        # detects, or detects without tracking its fault
        "detection_delay": (float(max(worst))
                            if worst and not missed and not not_tracking
                            else float("nan")),
        "missed": int(missed),
        "not_tracking": int(not_tracking),
        "alarm_tracks": tracks,
        "alarm_correlation": corr,
        "alarm_relative_error": rel,
        "alarm_verdicts": tuple(c.verdict() for c in chans),
        "false_alarms": int(sum(len(c.false_alarms) for c in chans)),
        "reference_alarms": int(sum(len(c.reference_alarms) for c in chans)),
        "tracking_error": tracking_error(sim, design.n_y),
        "pendulum_sway": (float(np.max(np.abs(np.asarray(sim.y)[:, 0])))
                          if pendulum else None),
    }


def explore(name: str, *, method: str = "hinf", progress=False,
            figure: bool = True, on_stage=None, callback=None,
            cache: bool = True, **weights) -> ExploreResult:
    """Redesign a design with other weights, simulate it and score its alarm.

    Parameters
    ----------
    name : str
        A design name, see :func:`fourdof_edu.designs.names`.
    method : {'hinf', 'dk'}
        ``'hinf'``: one H-infinity design of the unscaled plant (fast, a
        fraction of a second for the pendulum); ``'dk'``: the design file's
        full DK-iteration (seconds).
    progress : bool
        Print the DK-iteration's progress, a line per iteration
        (``method='dk'`` only; default silent).
    figure : bool
        Draw the figure (turn it off to compute numbers only). It is a
        pyplot figure: a notebook shows it at the end of the cell.
    on_stage : callable, optional
        Called as ``on_stage(done, total, text)`` before each stage
        (synthesis, simulation, scoring, figure) and once at the end, e.g. to
        move a progress bar.
    callback : callable, optional
        ``method='dk'`` only: called with each iteration's
        :class:`fourdof_edu.dk.DKIteration` record (the widget's bar uses it).
    cache : bool
        Look the synthesis and the simulation up in, and store them into,
        the design cache (:mod:`fourdof_edu.cache`; ``FOURDOF_EDU_CACHE=off``
        switches it off everywhere). Its key holds everything that decides
        them, so a cached result equals a computed one.
    **weights : float
        Parameter values by name, see :func:`parameters`; the others keep
        the design file's values.

    Returns
    -------
    ExploreResult
        With ``numbers``: ``gamma``, ``mu_peak`` (peak of the mu upper bound,
        refined between the points of the design's grid),
        ``controller_order``, ``detection_delays`` (per alarm channel, None
        where it does not detect), ``alarm_tracks``, ``alarm_correlation``,
        ``alarm_relative_error`` (per alarm: whether it tracks its fault, its
        correlation and relative L2 error against the ideal alarm ``W_d f``,
        see :func:`fourdof_edu.diagnosis.alarm_metrics`; None where not
        judged), ``alarm_verdicts`` (per alarm, one line in words),
        ``detection_delay`` (the slowest alarm that has a fault; NaN if one
        misses its fault or detects it without tracking it), ``missed``,
        ``not_tracking`` (alarms that cross their threshold but do not track
        their fault), ``false_alarms``, ``reference_alarms`` (false alarms on
        a reference change, Figure 35), ``tracking_error``
        (:func:`tracking_error`: the reference tracking of the control, not
        the alarm's) and ``pendulum_sway`` (largest ``|theta|`` in rad for a
        pendulum design, else None).

    Raises
    ------
    ValueError
        For an unknown design, parameter or method, or a value that is not
        positive; errors of the synthesis (e.g.
        :class:`fourdof_edu.hinf.AssumptionError`) pass through.

    Examples
    --------
    >>> res = explore('pendulum-input', figure=False)
    >>> res.numbers['reference_alarms'], res.numbers['controller_order']
    (0, 14)
    >>> res = explore('pendulum-input', Wc0_gain=500.0, Wc0_corner=0.1,
    ...               figure=False)
    >>> res.design.weights['Wc'][0].nstates
    1
    """
    params, overrides = _check_explore_args(name, method, on_stage, callback,
                                            cache, weights)
    values = {k: float(weights.get(k, p.default)) for k, p in params.items()}
    stage = on_stage or (lambda done, total, text: None)
    total = 4 if figure else 3
    seconds = {}

    t0 = time.perf_counter()
    stage(0, total, "H-infinity synthesis" if method == "hinf" else "DK-iteration")
    design = build(name, **overrides)
    if method == "dk":
        result = design.synthesize(method, progress=bool(progress),
                                   callback=callback, cache=cache)
    else:
        result = design.synthesize(method, cache=cache)
    seconds["synthesis"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    stage(1, total, "simulation and alarm metrics")
    # the design layer's evaluation (the thesis scenario simulated, its
    # threshold, each alarm judged against its ideal alarm W_d f), read from
    # the design cache when it has been computed before
    evaluation = design.evaluate(result, cache=cache)
    sim, threshold, metrics = evaluation.sim, evaluation.threshold, evaluation.metrics
    seconds["simulation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    stage(2, total, "scoring")
    numbers = _numbers(design, result, sim, metrics)
    seconds["metrics"] = time.perf_counter() - t0

    fig = None
    if figure:
        t0 = time.perf_counter()
        stage(3, total, "figure")
        fig = plot_explore(design, result, sim, threshold, numbers)
        seconds["figure"] = time.perf_counter() - t0
    stage(total, total, "done")
    return ExploreResult(design=design, result=result, sim=sim,
                         metrics=metrics, threshold=float(threshold),
                         figure=fig, numbers=numbers, values=values,
                         seconds=seconds)


def _check_explore_args(name, method, on_stage, callback, cache, weights):
    """Check :func:`explore`'s arguments before any synthesis.

    Returns the design's parameters and the weight overrides the values
    stand for.
    """
    if method not in ("hinf", "dk"):
        raise ValueError(f"Parameter method should be 'hinf' (fast) or 'dk' "
                         f"(full DK-iteration), but got {describe(method)}.")
    for label, fn in (("on_stage", on_stage), ("callback", callback)):
        if fn is not None and not callable(fn):
            raise TypeError(f"Parameter {label} should be a function (or "
                            f"None), but got {describe(fn)}.")
    if not isinstance(cache, bool):
        raise TypeError(f"Parameter cache should be True or False, but got "
                        f"{describe(cache)}.")
    if callback is not None and method != "dk":
        raise ValueError("Parameter callback is called once per DK-iteration: "
                         "give it with method='dk' only (an H-infinity design "
                         "has no iterations).")
    params = parameters(name)
    return params, weight_values(name, **weights)


# ----------------------------------------------------------------------------
# the numbers as a table
# ----------------------------------------------------------------------------

def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, tuple):
        return ", ".join(_fmt(v) for v in value)
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _delays(numbers: dict) -> str:
    """Each alarm's detection delay, marked where the alarm does not track.

    A delay alone would make an alarm that crosses its threshold with the
    wrong sign or shape look like a success.
    """
    tracks = numbers.get("alarm_tracks") or (None,) * len(numbers["detection_delays"])
    cells = []
    for delay, ok in zip(numbers["detection_delays"], tracks):
        text = _fmt(delay)
        if delay is not None and ok is False:
            text += ' <b style="color:#b00">(does not track its fault)</b>'
        cells.append(text)
    return ", ".join(cells)


def _tracks(numbers: dict) -> str:
    """Per alarm: yes/no (correlation, relative error) against W_d f."""
    cells = []
    for ok, c, e in zip(numbers["alarm_tracks"], numbers["alarm_correlation"],
                        numbers["alarm_relative_error"]):
        if ok is None:
            cells.append("-")
            continue
        word = "yes" if ok else '<b style="color:#b00">no</b>'
        cells.append(f"{word} ({c:.2f}, {e:.2f})")
    return ", ".join(cells)


#: (key of the numbers, label, how to show it): one row each, in this order.
_ROWS = [("gamma", "gamma (H-infinity level)", None),
         ("mu_peak", "mu peak", None),
         ("controller_order", "controller order", None),
         ("detection_delays", "detection delay per alarm (s)", _delays),
         ("alarm_tracks", "alarm tracks its fault (correlation, relative "
                          "error against W_d f)", _tracks),
         ("false_alarms", "false alarms", None),
         ("reference_alarms", "false alarms on the reference", None),
         ("tracking_error", "tracking error RMS after the step", None),
         ("pendulum_sway", "pendulum sway max |theta| (rad)", None),
         ("alarm_verdicts", "the alarms in words",
          lambda n: "<br>".join(html.escape(v) for v in n["alarm_verdicts"]))]


def numbers_table(numbers: dict) -> str:
    """The numbers of an :class:`ExploreResult` as a small HTML table.

    Parameters
    ----------
    numbers : dict
        ``ExploreResult.numbers`` (rows whose key is missing are left out).

    Returns
    -------
    str
        HTML. An alarm that detects without tracking its fault is marked in
        the delay row and in the tracking row.

    Examples
    --------
    >>> '<td>mu peak</td><td>0.83</td>' in numbers_table({'mu_peak': 0.83})
    True
    >>> html = numbers_table({'detection_delays': (15.5,),
    ...                       'alarm_tracks': (False,),
    ...                       'alarm_correlation': (0.31,),
    ...                       'alarm_relative_error': (3.0,)})
    >>> 'does not track' in html and 'no</b> (0.31, 3.00)' in html
    True
    """
    rows = "".join(
        f"<tr><td>{label}</td><td>{_fmt(numbers[key]) if show is None else show(numbers)}"
        "</td></tr>"
        for key, label, show in _ROWS if key in numbers)
    return f"<table>{rows}</table>"

