"""Every design of the thesis as data: weights, interconnection, blk, scenario.

A design is a JSON file in ``data/designs/``: the weights (each with the
reason for its numbers), the interconnection in the mu-Tools strings of
:func:`fourdof_edu.interconnect.sysic`, the block structure, the frequency
grid, the DK settings, the alarm post-filter and the simulation scenario of
the thesis. This module turns such a file into a :class:`Design`, designs its
4DOF controller (:meth:`Design.synthesize`), simulates it and scores its
alarms (:meth:`Design.evaluate`), so that a notebook, a test and the command
line (``fourdof-edu reproduce NAME``) all run the same design.

Channel conventions are those of the thesis (Figures 21 and 25, Appendix B):
the generalized plant has inputs ``[pertin; f; n; r; a; u]`` and outputs
``[z; r; y]``; the controller reads ``[r; y]`` (the last ``nmeas`` outputs)
and drives ``[a; u]`` (the last ``ncon`` inputs).

The design file format
----------------------
Every file is checked when it is read (:func:`load_spec`); a missing or
malformed key raises :class:`DesignFileError` naming the file and the key.
Required keys (there are no silent defaults for them):

``name`` (str, the file name without ``.json``), ``title``, ``thesis`` (str:
the sections it follows, also the sort key of :func:`names`);
``plant`` (``'tyler_morari'``, ``'pendulum'`` or ``'pendulum-nd'``);
``sizes`` (``n_r``, ``n_y``, ``n_a``, ``n_u``: positive integers);
``weights`` (name -> one weight, or a list of one weight per channel; a
weight is ``{"type": "nd", "num": [...], "den": [...], "gain": g}``,
``{"type": "zp", "zeros": [[re, im], ...], "poles": [...], "gain": g}`` or
``{"type": "const", "value": v}``, with ``"width"``, the number of channels,
default 1); ``systems``, ``inputvar``, ``outputvar``, ``input_to`` (the
:func:`~fourdof_edu.interconnect.sysic` description); ``nmeas = n_r + n_y``,
``ncon = n_a + n_u``; ``blk`` (list of ``[rows, cols]`` blocks);
``omega`` (``start``, ``stop``: exponents of 10, ``num`` >= 2 points);
``dk`` (``iterations`` >= 1, ``order`` >= 0); ``alarm_filter`` (a weight
name, an inline weight, a list of those, or ``null`` for no filter);
``scenario`` (``t_end``, ``dt`` in s; ``reference``: one entry per
reference, ``null``, a number, ``{"step": {"time", "size"}}`` or
``{"ramp": {"start", "stop", "size"}}``; ``faults``: each with
``location`` ``'actuator'`` or ``'sensor'``, ``channel`` and a ``step`` or
``ramp``); ``threshold_fraction`` (in (0, 1]); ``thesis_values`` (dict,
may be empty); ``alarm_tracks`` (one ``[location, channel]`` or ``null``
per alarm). Channels in the file are 0-based, like
:class:`fourdof_edu.simulate.Fault`; every output of the library (figures,
messages, ``simulation.csv``, ``summary.json``) numbers them from 1.

Optional keys with a stated default: ``plant_system`` (the name of the
process in ``systems``, default ``'G'``), ``plant_options`` (``{}``),
``alarm_gain`` (1), ``output_scale`` and ``output_labels`` (one per output,
for figures), the scenario's ``input_gain`` and ``output_gain`` (1) and a
fault's ``kind`` (``'additive'``), the scenario's ``method`` (``'auto'``:
the integration method of :func:`fourdof_edu.simulate.simulate`) and
``alarm_filters`` (one post-filter per alarm, each in ``alarm_filter``'s
format, when the alarms need different ones; default: ``alarm_filter`` on
every alarm). Keys ending in ``why`` explain a choice and are not read.
"""
from __future__ import annotations

import dataclasses
import html
import inspect
import json
import math
import numbers
import re
from dataclasses import dataclass, field

import control
import numpy as np

from fourdof_edu import cache as _cache
from fourdof_edu._validate import (as_statespace, check_count, describe,
                                   format_poles, unstable_poles)
from fourdof_edu.diagnosis import alarm_metrics
from fourdof_edu.dk import DK_RTOL, check_rtol, check_target, dkiter
from fourdof_edu.fourdof import FourDOF
from fourdof_edu.hinf import h2syn, hinfsyn
from fourdof_edu.interconnect import SysicError, sysic
from fourdof_edu.lti import daug, nd2sys, zp2sys
from fourdof_edu.mu import mu_peak as refined_peak
from fourdof_edu.mu import mussv
from fourdof_edu.norms import hinfnorm
from fourdof_edu import plants
from fourdof_edu.plants import numerator_denominator
from fourdof_edu.simulate import Fault, Scenario, ramp, simulate, step

__all__ = ["names", "scan", "load_spec", "build", "Design", "DesignResult",
           "Evaluation", "DesignFileError", "DESIGN_DIR"]

from fourdof_edu._data import data_path as _data_path  # noqa: E402
#: Where the design files live: ``data/designs`` at the repository root.
DESIGN_DIR = _data_path("designs")

#: A design name: letters, digits, '-' and '_', never a path.
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")
_PLANTS = ("tyler_morari", "pendulum", "pendulum-nd")
#: The integration methods of fourdof_edu.simulate.simulate a scenario may name.
_SIM_METHODS = ("auto", "foh", "etdrk4", "rk4", "Radau", "BDF", "LSODA")


class DesignFileError(ValueError):
    """A design file that cannot be read or misses or mistypes a key.

    Attributes
    ----------
    path : str
        The file.
    key : str or None
        The key, dotted for nested ones (``'sizes.n_a'``,
        ``'scenario.faults[0].channel'``).
    """

    def __init__(self, path, key, message):
        self.path, self.key = str(path), key
        where = f"key {key!r} " if key else ""
        super().__init__(f"Design file {path}: {where}{message} (the file format "
                         "is in help(fourdof_edu.designs)).")


def _design_dir():
    # read the module attribute at call time: tests and scripts monkeypatch it
    folder = DESIGN_DIR
    if not folder.is_dir():
        raise FileNotFoundError(
            f"The design files are expected in {folder}, which does not "
            "exist. They are package data of fourdof_edu: reinstall the "
            "package (pip install fourdof_edu, or pip install -e . in a "
            "checkout) rather than copying the fourdof_edu folder alone.")
    return folder


def _known() -> list[str]:
    """The design names present as files, without reading them."""
    return sorted(p.name[:-len(".json")] for p in _design_dir().iterdir()
                  if p.name.endswith(".json") and p.is_file())


def _check_name(name) -> str:
    """``name`` if it names a design file; a clear error otherwise."""
    if not isinstance(name, str):
        raise TypeError(f"Parameter name should be a design name (str), but got "
                        f"{describe(name)}. Known designs: {', '.join(_known())}.")
    if not _NAME.fullmatch(name):
        raise ValueError(
            f"Parameter name should be a design name (letters, digits, '-' "
            f"and '_'), not a path or a file name, but got {name!r}. Known "
            f"designs: {', '.join(_known())}.")
    if name not in _known():
        raise ValueError(f"Unknown design {name!r}. Known designs: "
                         f"{', '.join(_known())}.")
    return name


def names() -> list[str]:
    """Names of all designs, in thesis order.

    Every design file is read and checked (:func:`load_spec`).

    Returns
    -------
    list of str
        One name per file ``data/designs/NAME.json``, sorted by the thesis
        section the design reproduces.

    Raises
    ------
    DesignFileError
        A design file is malformed; the message names the file and the key.

    Examples
    --------
    >>> 'article-incomplete' in names()
    True
    """
    specs = [load_spec(n) for n in _known()]
    return [s["name"] for s in sorted(specs, key=lambda s: (s["thesis"], s["name"]))]


def scan() -> tuple[list[str], list[DesignFileError]]:
    """Read every design file, keeping going past bad ones.

    For tools that list the designs (the command line's ``list``): one bad
    file is reported, not fatal for the others.

    Returns
    -------
    names : list of str
        The designs whose files are valid, in thesis order (as :func:`names`).
    errors : list of DesignFileError
        One per invalid file; each message names the file and the key.

    Examples
    --------
    >>> good, bad = scan()
    >>> bad
    []
    """
    specs, errors = [], []
    for n in _known():
        try:
            specs.append(load_spec(n))
        except DesignFileError as e:
            errors.append(e)
        except ValueError as e:
            # a file whose name is not a design name (e.g. 'my design.json')
            errors.append(DesignFileError(_design_dir() / f"{n}.json", None,
                                          f"has no valid design name: {e}"))
    return ([s["name"] for s in sorted(specs, key=lambda s: (s["thesis"], s["name"]))],
            errors)


def load_spec(name: str) -> dict:
    """The design file of ``name`` as a dictionary, checked.

    Parameters
    ----------
    name : str
        A design name, see :func:`names` (a name, not a path).

    Returns
    -------
    dict
        The parsed JSON, with the weights, interconnection strings, ``blk``,
        grid, scenario and the reasons for every choice (``"why"`` fields).

    Raises
    ------
    ValueError
        ``name`` is not the name of a design file.
    DesignFileError
        The file is not valid JSON or misses or mistypes a key (see the
        module docstring for the format).

    Examples
    --------
    >>> spec = load_spec('article-incomplete')
    >>> spec['blk']
    [[1, 1], [1, 1], [6, 6]]
    """
    path = _design_dir() / f"{_check_name(name)}.json"
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise DesignFileError(path, None, f"is not valid JSON: {e}") from None
    _validate_spec(spec, path, name)
    return spec


# ------------------------------------------------------------------ checks
def _is_number(x) -> bool:
    return (isinstance(x, numbers.Real) and not isinstance(x, bool)
            and math.isfinite(x))


def _is_int(x, low=0) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= low


class _Checker:
    """Checks one design file; every failure names the file and the key."""

    def __init__(self, spec, path):
        self.spec, self.path = spec, path

    def fail(self, key, message):
        raise DesignFileError(self.path, key, message)

    def get(self, d, key, prefix="", *, optional=False, default=None):
        full = f"{prefix}{key}"
        if not isinstance(d, dict):
            self.fail(prefix.rstrip(".") or None, f"should be an object, but is {describe(d)}")
        if key not in d:
            if optional:
                return default
            self.fail(full, "is missing")
        return d[key]

    def of(self, value, key, test, expected):
        if not test(value):
            self.fail(key, f"should be {expected}, but is {value!r}")
        return value

    def weight(self, w, key):
        kind = self.get(w, "type", f"{key}.")
        if kind == "nd":
            for part in ("num", "den"):
                self.of(self.get(w, part, f"{key}."), f"{key}.{part}",
                        lambda v: isinstance(v, list) and v and all(map(_is_number, v)),
                        "a non-empty list of numbers (polynomial coefficients)")
            self.of(self.get(w, "gain", f"{key}.", optional=True, default=1.0),
                    f"{key}.gain", _is_number, "a number")
        elif kind == "zp":
            for part in ("zeros", "poles"):
                self.of(self.get(w, part, f"{key}."), f"{key}.{part}",
                        lambda v: isinstance(v, list) and all(
                            isinstance(z, list) and len(z) == 2
                            and all(map(_is_number, z)) for z in v),
                        "a list of [real, imaginary] pairs")
            self.of(self.get(w, "gain", f"{key}."), f"{key}.gain", _is_number, "a number")
        elif kind == "const":
            self.of(self.get(w, "value", f"{key}."), f"{key}.value", _is_number, "a number")
        else:
            self.fail(f"{key}.type", f"should be 'nd', 'zp' or 'const', but is {kind!r}")

    def signal(self, entry, key):
        if entry is None or _is_number(entry):
            return
        if not (isinstance(entry, dict) and len(entry) == 1
                and next(iter(entry)) in ("step", "ramp")):
            self.fail(key, f"should be null, a number, {{\"step\": {{...}}}} or "
                      f"{{\"ramp\": {{...}}}}, but is {entry!r}")
        (kind, args), = entry.items()
        need = ("time",) if kind == "step" else ("start", "stop")
        for arg in need:
            self.of(self.get(args, arg, f"{key}.{kind}."), f"{key}.{kind}.{arg}",
                    _is_number, "a time in seconds")
        extra = set(args) - set(need) - {"size", "initial"}
        if extra:
            self.fail(f"{key}.{kind}", f"has unknown entries {sorted(extra)}; a "
                      f"{kind} takes {', '.join(need)}, size and initial")


def _validate_scenario(c, sc, n):
    """The ``scenario`` of a design file: times, references, faults, gains."""
    t_end = c.of(c.get(sc, "t_end", "scenario."), "scenario.t_end",
                 lambda v: _is_number(v) and v > 0, "a positive time in seconds")
    c.of(c.get(sc, "dt", "scenario."), "scenario.dt",
         lambda v: _is_number(v) and 0 < v <= t_end,
         f"a sample period in seconds, 0 < dt <= t_end = {t_end}")
    refs = c.of(c.get(sc, "reference", "scenario."), "scenario.reference",
                lambda v: isinstance(v, list) and len(v) in (0, n["n_r"]),
                f"a list of n_r = {n['n_r']} entries (or empty: no reference)")
    for k, entry in enumerate(refs):
        c.signal(entry, f"scenario.reference[{k}]")
    faults = c.of(c.get(sc, "faults", "scenario."), "scenario.faults",
                  lambda v: isinstance(v, list), "a list of faults")
    width = {"actuator": n["n_u"], "sensor": n["n_y"]}
    for k, f in enumerate(faults):
        key = f"scenario.faults[{k}]"
        loc = c.of(c.get(f, "location", f"{key}."), f"{key}.location",
                   lambda v: v in width, "'actuator' or 'sensor'")
        c.of(c.get(f, "channel", f"{key}."), f"{key}.channel",
             lambda v: _is_int(v, 0) and v < width[loc],
             f"a 0-based {loc} channel below {width[loc]}")
        c.of(c.get(f, "kind", f"{key}.", optional=True, default="additive"),
             f"{key}.kind", lambda v: v in ("additive", "multiplicative"),
             "'additive' or 'multiplicative'")
        shapes = [s for s in ("step", "ramp") if s in f]
        if len(shapes) != 1:
            c.fail(key, "needs exactly one signal, 'step' or 'ramp'")
        c.signal({shapes[0]: f[shapes[0]]}, key)
    for key in ("input_gain", "output_gain"):
        c.of(c.get(sc, key, "scenario.", optional=True, default=1.0),
             f"scenario.{key}", _is_number, "a number")
    c.of(c.get(sc, "method", "scenario.", optional=True, default="auto"),
         "scenario.method", lambda v: v in _SIM_METHODS,
         " or ".join(repr(m) for m in _SIM_METHODS) + " (simulate's method)")


def _validate_spec(spec, path, name):
    """Every key the library reads, checked once when the file is read."""
    c = _Checker(spec, path)
    if not isinstance(spec, dict):
        c.fail(None, f"should hold a JSON object, but holds {describe(spec)}")
    text = lambda v: isinstance(v, str) and v.strip() != ""
    c.of(c.get(spec, "name"), "name", lambda v: v == name,
         f"the file name without .json, {name!r}")
    for key in ("title", "thesis"):
        c.of(c.get(spec, key), key, text, "a non-empty string")
    c.of(c.get(spec, "plant"), "plant", lambda v: v in _PLANTS,
         " or ".join(repr(p) for p in _PLANTS))
    plant_system = c.of(c.get(spec, "plant_system", optional=True, default="G"),
                        "plant_system", text, "the name of the process in systems")
    c.of(c.get(spec, "plant_options", optional=True, default={}), "plant_options",
         lambda v: isinstance(v, dict), "an object")
    sizes = c.get(spec, "sizes")
    n = {k: c.of(c.get(sizes, k, "sizes."), f"sizes.{k}", lambda v: _is_int(v, 1),
                 "a positive integer")
         for k in ("n_r", "n_y", "n_a", "n_u")}
    weights = c.of(c.get(spec, "weights"), "weights",
                   lambda v: isinstance(v, dict) and v, "a non-empty object")
    for wname, w in weights.items():
        if isinstance(w, list):
            c.of(w, f"weights.{wname}", bool, "a non-empty list of weights")
            for i, part in enumerate(w):
                c.weight(part, f"weights.{wname}[{i}]")
        else:
            c.weight(w, f"weights.{wname}")
            c.of(w.get("width", 1), f"weights.{wname}.width",
                 lambda v: _is_int(v, 1), "a positive integer")
    systems = c.of(c.get(spec, "systems"), "systems",
                   lambda v: isinstance(v, list) and v and all(map(text, v)),
                   "a non-empty list of names")
    for sname in systems:
        c.of(sname, "systems", lambda v: v == plant_system or v in weights,
             f"{plant_system!r} (plant_system) or a weight name "
             f"({', '.join(weights)})")
    for key in ("inputvar", "outputvar"):
        c.of(c.get(spec, key), key, text, "a sysic string such as '[r{2}; u{2}]'")
    input_to = c.of(c.get(spec, "input_to"), "input_to",
                    lambda v: isinstance(v, dict) and all(map(text, v.values())),
                    "an object: subsystem name -> sysic string")
    c.of(sorted(input_to), "input_to", lambda v: v == sorted(systems),
         f"one entry per subsystem in systems ({', '.join(sorted(systems))})")
    for key, total in (("nmeas", n["n_r"] + n["n_y"]), ("ncon", n["n_a"] + n["n_u"])):
        c.of(c.get(spec, key), key, lambda v, t=total: _is_int(v, 1) and v == t,
             f"{total} (n_r + n_y for nmeas, n_a + n_u for ncon, from sizes)")
    c.of(c.get(spec, "blk"), "blk",
         lambda v: isinstance(v, list) and v and all(
             isinstance(b, list) and len(b) == 2 and all(isinstance(x, int) and
                                                         not isinstance(x, bool) for x in b)
             and b[0] != 0 for b in v),
         "a non-empty list of [rows, cols] integer pairs (mu-Tools blk)")
    om = c.get(spec, "omega")
    start, stop = (c.of(c.get(om, k, "omega."), f"omega.{k}", _is_number,
                        "a number (an exponent of 10, rad/s)") for k in ("start", "stop"))
    c.of(stop, "omega.stop", lambda v: v > start, f"larger than omega.start = {start}")
    c.of(c.get(om, "num", "omega."), "omega.num", lambda v: _is_int(v, 2),
         "an integer of at least 2")
    dk = c.get(spec, "dk")
    c.of(c.get(dk, "iterations", "dk."), "dk.iterations", lambda v: _is_int(v, 1),
         "a positive integer")
    c.of(c.get(dk, "order", "dk."), "dk.order", lambda v: _is_int(v, 0),
         "a non-negative integer")
    def post_filter(filt, name):
        for i, part in enumerate(filt if isinstance(filt, list) else
                                 [] if filt is None else [filt]):
            key = name if not isinstance(filt, list) else f"{name}[{i}]"
            if isinstance(part, str):
                c.of(part, key, lambda v: v in weights and not isinstance(weights[v], list),
                     f"the name of a one-weight entry of weights ({', '.join(weights)})")
            else:
                c.weight(part, key)

    post_filter(c.get(spec, "alarm_filter"), "alarm_filter")
    per_alarm = c.get(spec, "alarm_filters", optional=True, default=None)
    if per_alarm is not None:
        c.of(per_alarm, "alarm_filters",
             lambda v: isinstance(v, list) and len(v) == n["n_a"],
             f"a list of n_a = {n['n_a']} post-filters, one per alarm (each in "
             "alarm_filter's format)")
        for k, entry in enumerate(per_alarm):
            post_filter(entry, f"alarm_filters[{k}]")
    c.of(c.get(spec, "alarm_gain", optional=True, default=1.0), "alarm_gain",
         _is_number, "a number")
    _validate_scenario(c, c.get(spec, "scenario"), n)
    width = {"actuator": n["n_u"], "sensor": n["n_y"]}
    c.of(c.get(spec, "threshold_fraction"), "threshold_fraction",
         lambda v: _is_number(v) and 0 < v <= 1, "a number in (0, 1]")
    c.of(c.get(spec, "thesis_values"), "thesis_values",
         lambda v: isinstance(v, dict), "an object (may be empty)")
    c.of(c.get(spec, "alarm_tracks"), "alarm_tracks",
         lambda v: isinstance(v, list) and len(v) == n["n_a"] and all(
             t is None or (isinstance(t, list) and len(t) == 2 and t[0] in width
                           and _is_int(t[1], 0) and t[1] < width[t[0]]) for t in v),
         f"a list of n_a = {n['n_a']} entries, each [location, 0-based channel] "
         "or null (the fault each alarm tracks)")
    for key in ("output_scale", "output_labels"):
        c.of(c.get(spec, key, optional=True, default=[1] * n["n_y"]), key,
             lambda v: isinstance(v, list) and len(v) == n["n_y"],
             f"a list of n_y = {n['n_y']} entries")


def _weight_from_spec(spec: dict, name: str) -> control.StateSpace:
    """One SISO weight from its JSON description."""
    kind = spec.get("type")
    if kind == "nd":
        return nd2sys(spec["num"], spec["den"], spec.get("gain", 1.0))
    if kind == "zp":
        zeros = [complex(*z) for z in spec["zeros"]]
        poles = [complex(*p) for p in spec["poles"]]
        return zp2sys(zeros, poles, spec["gain"])
    if kind == "const":
        return control.ss([], [], [], [[float(spec["value"])]])
    raise ValueError(f"Weight {name} of the design file has type {kind!r}; "
                     "expected 'nd', 'zp' or 'const'.")


def _as_weight(value, name: str) -> control.StateSpace:
    """A weight given by the user: a number or a SISO system."""
    if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
        return control.ss([], [], [], [[float(value)]])
    W = as_statespace(value, name)
    if W.ninputs != 1 or W.noutputs != 1:
        raise ValueError(
            f"Parameter {name} should be a SISO weight (it is applied to every "
            f"channel of its signal), but it has {W.ninputs} inputs and "
            f"{W.noutputs} outputs. Give one SISO weight.")
    return W


def _check_weight(W: control.StateSpace, name: str):
    poles = unstable_poles(W)           # the package's one stability test
    if poles.size:
        raise ValueError(
            f"Weight {name} has unstable poles at {format_poles(poles)}: a "
            "weight must be stable (thesis 4.2.2), or the H-infinity problem "
            "has no stabilising solution. Move the poles into the left half plane.")


@dataclass(frozen=True)
class Design:
    """A design problem of the thesis, ready to synthesise and simulate.

    Attributes
    ----------
    name, title, thesis : str
        Design name, a one-line title and the thesis sections it follows.
    G : control.StateSpace
        The linear process model that enters the interconnection (for the
        numerator-denominator design of thesis 6.3 it carries the
        uncertainty channel first; :attr:`nominal` is the plain process).
    plant : control.StateSpace or object
        The process used in simulation (the linear model, or a nonlinear
        plant for the pendulum).
    weights : dict
        Weight name -> SISO ``control.StateSpace`` applied to each channel
        of its signal, or a list of them, one per channel (the pendulum's
        ``Wc`` weighs the angle and the arm position differently).
    P : control.StateSpace
        The generalized plant built from the interconnection strings.
    nmeas, ncon : int
        Numbers of measurements ``[r; y]`` and controls ``[a; u]``.
    blk : numpy.ndarray
        mu-Tools block structure: uncertainty blocks first, performance last.
    omega : numpy.ndarray
        Frequency grid (rad/s) for mu and the D-scale fits.
    n_r, n_y, n_a, n_u : int
        Sizes of the 4DOF controller.
    alarm_filter : control.StateSpace
        ``n_a x n_a`` post-filter applied to the alarm outputs.
    alarm_target : control.StateSpace
        SISO filter that maps a physical fault to what an ideal alarm shows:
        ``alarm_gain`` (1, or 80 in thesis 6.2.4) times the alarm
        post-filter. Used to scale thresholds and to judge tracking.
        With ``alarm_filters`` (one post-filter per alarm) it is the first
        alarm's.
    alarm_targets : tuple of control.StateSpace
        One target per alarm (all equal to :attr:`alarm_target` unless the
        design file gives ``alarm_filters``).
    spec : dict
        The design file, with every choice and its reason.
    """

    name: str
    title: str
    thesis: str
    G: control.StateSpace
    weights: dict
    P: control.StateSpace
    nmeas: int
    ncon: int
    blk: np.ndarray
    omega: np.ndarray
    n_r: int
    n_y: int
    n_a: int
    n_u: int
    alarm_filter: control.StateSpace
    alarm_target: control.StateSpace
    spec: dict = field(repr=False)
    alarm_targets: tuple = field(default=(), repr=False)

    def siso_weights(self) -> dict:
        """Every distinct SISO weight by label (``'Wc[0]'`` for per-channel ones)."""
        out = {}
        for name, W in self.weights.items():
            if isinstance(W, list):
                out.update({f"{name}[{i}]": Wi for i, Wi in enumerate(W)})
            else:
                out[name] = W
        return out

    @property
    def plant(self):
        """The process used in simulation: the linear model for the article,
        the nonlinear model of thesis 6.1 for the pendulum."""
        if self.spec["plant"].startswith("pendulum"):
            return plants.pendulum_nonlinear()
        return self.G

    @property
    def nominal(self) -> control.StateSpace:
        """The nominal linear process from ``u`` to ``y`` (without any
        uncertainty channel): what the 4DOF controller is wrapped around."""
        if self.spec["plant"].startswith("pendulum"):
            return plants.pendulum_linear()
        return self.G

    # -- synthesis -----------------------------------------------------
    def synthesize(self, method: str = "dk", *, iterations=None, order=None,
                   target=1.0, rtol=DK_RTOL, progress: bool = False,
                   callback=None, cache: bool = True) -> "DesignResult":
        """Design the 4DOF controller.

        Parameters
        ----------
        method : {'dk', 'hinf', 'h2'}
            ``'dk'``: DK-iteration (:func:`fourdof_edu.dk.dkiter`) with the
            design's settings; ``'hinf'``: one H-infinity design
            (:func:`fourdof_edu.hinf.hinfsyn`) of the unscaled plant;
            ``'h2'``: the H2-optimal controller (:func:`fourdof_edu.hinf.h2syn`)
            of the same plant, whose ``gamma`` is the H-infinity norm of its
            closed loop.
        iterations, order : int, optional
            Override the design file's DK settings.
        target : float or None, optional
            DK-iteration stops as soon as the refined mu peak is below it
            (default 1); None: no target, go on while mu improves by
            ``rtol``. See :func:`~fourdof_edu.dk.dkiter`'s stopping rules.
        rtol : float, optional
            The relative improvement of the mu peak below which
            DK-iteration stops, ``0 <= rtol < 1`` (default
            ``fourdof_edu.dk.DK_RTOL``). ``target`` and ``rtol`` are checked
            by :func:`fourdof_edu.dk.check_target` and
            :func:`~fourdof_edu.dk.check_rtol`, dkiter's own checks, so a
            wrong one is refused in dkiter's words. With ``method='hinf'``
            or ``'h2'`` the DK settings (``iterations``, ``order``, and
            ``target``, ``rtol`` other than their defaults) are refused,
            each named.
        progress : bool
            Show the DK progress bar.
        callback : callable, optional
            Passed to :func:`~fourdof_edu.dk.dkiter` (called once per
            iteration with its record) where dkiter supports it. A design
            with a callback is always computed, never read from the cache.
        cache : bool
            Look the result up in, and store it into, the design cache
            (:mod:`fourdof_edu.cache`; ``FOURDOF_EDU_CACHE=off`` switches it
            off everywhere). The key holds everything that decides the
            result, so a cached result equals a computed one.

        Returns
        -------
        DesignResult
        """
        if method not in ("dk", "hinf", "h2"):
            raise ValueError(f"Parameter method should be 'dk', 'hinf' or 'h2', "
                             f"but got {method!r}.")
        if not isinstance(cache, bool):
            raise TypeError(f"Parameter cache should be True or False, but got "
                            f"{describe(cache)}.")
        settings = self._settings(method, iterations, order, target, rtol)
        # a callback watches the iterations happen, so it gets a computation;
        # otherwise the result is looked up by everything that decides it
        if not cache or callback is not None or _cache.location() is None:
            return self._synthesize(method, settings, progress, callback)
        result = _cache.cached("synthesize:" + _cache.design_key(self, method, settings),
                               lambda: self._synthesize(method, settings))
        # the cached result was built from an equal design; hand back this one
        return dataclasses.replace(result, design=self)

    def _settings(self, method, iterations, order, target=1.0, rtol=DK_RTOL) -> dict:
        """The DK settings as used (checked: they enter the cache key)."""
        if method != "dk":
            # target and rtol at their defaults change nothing; any other
            # value asks for a DK setting that this method would ignore
            # (checked first, in dkiter's words, then named)
            given = [name for name, set_ in (
                ("iterations", iterations is not None),
                ("order", order is not None),
                ("target", check_target(target) != 1.0),
                ("rtol", check_rtol(rtol) != DK_RTOL)) if set_]
            if given:
                names = (given[0] if len(given) == 1 else
                         ", ".join(given[:-1]) + " and " + given[-1])
                one = len(given) == 1
                raise ValueError(
                    f"Parameter{'' if one else 's'} {names} "
                    f"set{'s' if one else ''} the DK-iteration, but method is "
                    f"{method!r}: leave {'it' if one else 'them'} out, or use "
                    f"method='dk'.")
            return {}
        dk = self.spec["dk"]
        return {"iterations": dk["iterations"] if iterations is None else
                check_count(iterations, "iterations", "DK iterations", low=1),
                "order": dk["order"] if order is None else
                check_count(order, "order", "the D-scale fits' order", low=0),
                # the stopping rules decide how many designs are made, so the
                # result: both enter the key, checked as dkiter checks them
                "target": check_target(target), "rtol": check_rtol(rtol)}

    def cache_key(self, method: str = "dk", *, iterations=None, order=None,
                  target=1.0, rtol=DK_RTOL) -> str:
        """The key under which :meth:`synthesize` caches this design's result.

        Everything that decides the result is in it (see
        :mod:`fourdof_edu.cache`): two designs with the same key have the
        same result, and changing any weight changes the key.

        Examples
        --------
        >>> build('pendulum-input').cache_key('hinf') == build('pendulum-input', Wn=0.002).cache_key('hinf')
        False
        """
        return _cache.design_key(self, method,
                                 self._settings(method, iterations, order, target, rtol))

    def _synthesize(self, method, settings, progress=False, callback=None):
        if method == "dk":
            it, od = settings["iterations"], settings["order"]
            stops = {"target": settings["target"], "rtol": settings["rtol"]}
            # dkiter's reporting keywords are changing (a progress bar, then a
            # callback): pass each only where this dkiter has it
            params = inspect.signature(dkiter).parameters
            extra = {}
            if "progress" in params:
                extra["progress"] = progress
            if callback is not None and "callback" in params:
                extra["callback"] = callback
            res = dkiter(self.P, self.nmeas, self.ncon, self.blk, self.omega,
                         iterations=it, order=od, **stops, **extra)
            best = res.history[res.best_iteration - 1]
            K_raw, CL, mu, gamma = res.K, res.CL, res.mu, best.gamma
            # dkiter refines the peak between grid points and chose the best
            # iteration by it
            peak = getattr(res, "peak", None)
            if peak is None:
                peak = refined_peak(CL, self.blk, self.omega, result=mu)
            dkres, hres = res, None
        else:
            if method == "hinf":
                hres = hinfsyn(self.P, self.nmeas, self.ncon)
                K_raw, CL, gamma = hres.K, hres.CL, hres.gamma
            else:
                # the H2-optimal controller of the same interconnection (thesis
                # 7 names H2 as an idea); gamma is then the H-infinity norm it reaches
                hres = h2syn(self.P, self.nmeas, self.ncon)
                K_raw, CL = hres.K, hres.CL
                gamma = hinfnorm(CL)[0]
            mu = mussv(CL, self.blk, self.omega)
            # the peak between the grid points, not the grid's maximum
            peak = refined_peak(CL, self.blk, self.omega, result=mu)
            dkres = None
        return DesignResult(design=self, K=self.controller(K_raw), K_raw=K_raw,
                            CL=CL, gamma=float(gamma), mu=mu,
                            mu_peak=float(peak.upper), dk=dkres, hinf=hres,
                            method=method, mu_peak_frequency=float(peak.frequency),
                            peak=peak,
                            cache_key=_cache.design_key(self, method, settings))

    def controller(self, K_raw) -> FourDOF:
        """The delivered 4DOF controller: ``diag(alarm_filter, I) K_raw``.

        Parameters
        ----------
        K_raw : control.StateSpace
            A controller of the generalized plant, ``[r; y] -> [a; u]``.

        Returns
        -------
        FourDOF
            The same controller with the alarm post-filter on its alarm rows.
        """
        K_raw = as_statespace(K_raw, "K_raw")
        post = daug(self.alarm_filter, np.eye(self.n_u))
        K = control.series(K_raw, post) if K_raw.nstates or post.nstates else post * K_raw
        return FourDOF(K, n_r=self.n_r, n_y=self.n_y, n_a=self.n_a, n_u=self.n_u)

    # -- simulation ----------------------------------------------------
    def scenario(self) -> Scenario:
        """The simulation scenario of the thesis for this design.

        Returns
        -------
        fourdof_edu.simulate.Scenario
        """
        sc = self.spec["scenario"]

        def signal(entry):
            if entry is None:
                return 0.0
            if isinstance(entry, (int, float)):
                return float(entry)
            (kind, args), = entry.items()
            return {"step": step, "ramp": ramp}[kind](**args)

        refs = tuple(signal(e) for e in sc["reference"])
        faults = tuple(
            Fault(location=f["location"], channel=f["channel"],
                  signal=signal({k: v for k, v in f.items() if k in ("step", "ramp")}),
                  kind=f.get("kind", "additive"))
            for f in sc["faults"])
        return Scenario(t_end=float(sc["t_end"]), dt=float(sc["dt"]),
                        reference=refs, faults=faults,
                        input_gain=sc.get("input_gain", 1.0),
                        output_gain=sc.get("output_gain", 1.0))

    def alarm_for(self, scenario) -> list:
        """Which fault column of a simulation each alarm channel tracks.

        Alarm ``k`` tracks the fault at ``spec['alarm_tracks'][k]`` (e.g.
        ``['actuator', 0]``); ``None`` where the scenario has no such fault.
        """
        locs = [(f.location, f.channel) for f in scenario.faults]
        out = []
        for loc in self.spec["alarm_tracks"]:
            loc = None if loc is None else (loc[0], loc[1])
            out.append(locs.index(loc) if loc in locs else None)
        return out

    def ideal_alarm(self, t, f) -> np.ndarray:
        """What a perfect alarm shows for the fault signal ``f`` on grid ``t``.

        The alarm target filter (usually ``W_d``) applied to each column of
        ``f``; used to scale thresholds and to judge how well an alarm tracks.
        """
        f = np.atleast_2d(np.asarray(f, float).T).T
        if f.shape[1] == 0:
            return f
        targets = [self.alarm_target] * f.shape[1]
        if self.alarm_targets:
            # one post-filter per alarm: fault j is judged by the target of the
            # alarm that tracks it in the design's scenario
            for k, j in enumerate(self.alarm_for(self.scenario())):
                if j is not None and j < f.shape[1]:
                    targets[j] = self.alarm_targets[k]
        out = [control.forced_response(targets[j], t, f[:, j]).outputs
               for j in range(f.shape[1])]
        return np.column_stack(out)

    def simulate(self, result, scenario=None):
        """Simulate a designed controller on this design's plant.

        Parameters
        ----------
        result : DesignResult or FourDOF
            From :meth:`synthesize` (or a 4DOF controller).
        scenario : fourdof_edu.simulate.Scenario, optional
            Default: the thesis scenario, :meth:`scenario`.

        Returns
        -------
        fourdof_edu.simulate.SimResult
        """
        K = result.K if isinstance(result, DesignResult) else result
        # the design file may name the integrator (etdrk4 for stiff loops)
        return simulate(self.plant, K, self.scenario() if scenario is None else scenario,
                        method=self.spec["scenario"].get("method", "auto"))

    def threshold(self, sim, ideal=None) -> float:
        """Alarm threshold: ``threshold_fraction`` times the ideal alarm's peak.

        ``ideal``, the ideal alarm of ``sim`` if already computed
        (:meth:`ideal_alarm`; a simulation of the fault weights).
        """
        if ideal is None:
            ideal = self.ideal_alarm(sim.t, sim.f)
        peak = float(np.max(np.abs(ideal))) if ideal.size else 1.0
        return self.spec["threshold_fraction"] * peak

    def evaluate(self, result, scenario=None, *, cache: bool = True) -> "Evaluation":
        """Simulate a designed controller and score its alarms.

        Parameters
        ----------
        result : DesignResult or FourDOF
            From :meth:`synthesize`, or a 4DOF controller of this design
            (e.g. a reduced one).
        scenario : fourdof_edu.simulate.Scenario, optional
            Default: the thesis scenario, :meth:`scenario`.
        cache : bool
            Read the evaluation of a :class:`DesignResult` from the design
            cache (:mod:`fourdof_edu.cache`) under its result's key and the
            scenario, or store it there.

        Returns
        -------
        Evaluation
            The simulation, the threshold (:meth:`threshold`), the alarm
            metrics (:func:`fourdof_edu.diagnosis.alarm_metrics`, each alarm
            scored against the fault of ``alarm_tracks``) and the ideal alarm.
        """
        if not isinstance(result, (DesignResult, FourDOF)):
            raise TypeError(f"Parameter result should be a DesignResult (from "
                            f"Design.synthesize) or a FourDOF controller, but got "
                            f"{describe(result)}.")
        sc = self.scenario() if scenario is None else scenario
        if not isinstance(sc, Scenario):
            raise TypeError(f"Parameter scenario should be a "
                            f"fourdof_edu.simulate.Scenario or None, but got "
                            f"{describe(sc)}.")
        if not isinstance(cache, bool):
            raise TypeError(f"Parameter cache should be True or False, but got "
                            f"{describe(cache)}.")
        scenario_token = _cache.argument_token(sc) if cache else None
        if (scenario_token is None or not isinstance(result, DesignResult)
                or _cache.location() is None):
            # a scenario with a notebook function in it, a bare controller,
            # or the cache off: computed
            return self._evaluate(result, sc)
        # the run is decided by this design (threshold, alarm targets, plant),
        # the controller's content and the scenario
        key = ":".join(["evaluate", _cache.design_fingerprint(self),
                        _cache.result_token(result), scenario_token])
        return _cache.cached(key, lambda: dataclasses.replace(
            self._evaluate(result, sc), cache_key=key))

    def _evaluate(self, result, sc) -> "Evaluation":
        sim = self.simulate(result, sc)
        # each alarm is judged by whether it tracks its fault's ideal alarm,
        # not only by whether it crosses the threshold
        ideal = self.ideal_alarm(sim.t, sim.f)
        threshold = self.threshold(sim, ideal)
        metrics = alarm_metrics(sim, threshold, alarm_for=self.alarm_for(sc),
                                ideal=ideal)
        return Evaluation(sim=sim, threshold=threshold, metrics=metrics,
                          ideal=ideal)

    def units(self, scenario=None) -> dict:
        """The unit of every simulated signal, per signal kind.

        Parameters
        ----------
        scenario : fourdof_edu.simulate.Scenario, optional
            Default: the thesis scenario (it decides the fault columns).

        Returns
        -------
        dict
            ``'t'``: ``'s'``; ``'r'``, ``'f'``, ``'y'``, ``'u'``, ``'a'``: one
            unit per column, ``'1'`` for a dimensionless signal (the article
            model is normalised). A reference has the unit of the output it
            is compared with (the last ``n_r`` outputs), a fault that of the
            input or output it acts on (a multiplicative fault is
            dimensionless), an alarm that of the fault it tracks.

        Examples
        --------
        >>> build('pendulum-input').units()['y']
        ['rad', 'rad']
        """
        sc = self.scenario() if scenario is None else scenario
        u_units, y_units = plants.signal_units(self.spec["plant"])
        where = {"actuator": u_units, "sensor": y_units}
        f_units = [("1" if f.kind == "multiplicative" else where[f.location][f.channel])
                   for f in sc.faults]
        a_units = [("1" if t is None else where[t[0]][t[1]])
                   for t in self.spec["alarm_tracks"]]
        return {"t": "s", "r": list(y_units[len(y_units) - self.n_r:]),
                "f": f_units, "y": list(y_units), "u": list(u_units), "a": a_units}

    def __repr__(self):
        return (f"<Design {self.name!r}: {self.title} (thesis {self.thesis}); "
                f"P {self.P.noutputs}x{self.P.ninputs} with {self.P.nstates} "
                f"states, nmeas {self.nmeas}, ncon {self.ncon}, "
                f"{len(self.omega)} frequencies>")


@dataclass(frozen=True)
class Evaluation:
    """A designed controller simulated in a scenario, its alarms scored.

    Returned by :meth:`Design.evaluate`.

    Attributes
    ----------
    sim : fourdof_edu.simulate.SimResult
    threshold : float
        The alarm threshold (:meth:`Design.threshold`).
    metrics : fourdof_edu.diagnosis.AlarmMetrics
    ideal : numpy.ndarray
        What a perfect alarm shows for each fault column (:meth:`Design.ideal_alarm`).
    """

    sim: object
    threshold: float
    metrics: object
    ideal: np.ndarray = field(repr=False)
    #: The design cache's key of this evaluation ("" if it was not cached).
    cache_key: str = field(default="", repr=False)

    def __repr__(self):
        m = self.metrics
        head = (f"Evaluation: {self.sim.t.size} samples to t = {self.sim.t[-1]:g} s, "
                f"threshold {self.threshold:.4g}, {m.n_false_alarms} false alarm(s), "
                f"isolated {m.isolated}")
        # one line per alarm: a detection that does not track says so
        return "\n".join([head] + [f"  {v}" for v in m.verdicts()])


@dataclass(frozen=True)
class DesignResult:
    """A synthesised design.

    Attributes
    ----------
    design : Design
    K : FourDOF
        The delivered 4DOF controller (alarm post-filter included).
    K_raw : control.StateSpace
        The controller as synthesised, without the alarm post-filter.
    CL : control.StateSpace
        Closed loop ``F_l(P, K_raw)`` from the exogenous inputs to ``z``.
    gamma : float
        H-infinity level of the (last scaled) synthesis.
    mu : fourdof_edu.mu.MuResult
        mu bounds of ``CL`` over ``design.omega``.
    mu_peak : float
        Peak of the mu upper bound over the range of ``design.omega``,
        refined between the grid points (:func:`fourdof_edu.mu.mu_peak`).
    dk : fourdof_edu.dk.DKResult or None
    hinf : fourdof_edu.hinf.HinfResult or fourdof_edu.hinf.H2Result or None
    method : str
    mu_peak_frequency : float
        Where :attr:`mu_peak` is reached (rad/s).
    peak : fourdof_edu.mu.MuPeak
        The refined peak: also the lower bound there and the grid's maximum.
    """

    design: Design
    K: FourDOF
    K_raw: control.StateSpace
    CL: control.StateSpace
    gamma: float
    mu: object
    mu_peak: float
    dk: object
    hinf: object
    method: str
    mu_peak_frequency: float = float("nan")
    peak: object = field(default=None, repr=False)
    #: The design cache's key of this result (:meth:`Design.cache_key`): what
    #: analyses of it (:meth:`Design.evaluate`, :func:`fourdof_edu.cache.call`)
    #: are cached under.
    cache_key: str = field(default="", repr=False)

    @property
    def controller_order(self) -> int:
        """Number of states of the synthesised controller (without the post-filter)."""
        return int(self.K_raw.nstates)

    def _lines(self) -> list[tuple[str, str]]:
        d = self.design
        rows = [("design", f"{d.name}: {d.title} (thesis {d.thesis})"),
                ("method", {"dk": "DK-iteration", "hinf": "H-infinity",
                            "h2": "H2"}[self.method]),
                ("gamma", f"{self.gamma:.4g}"),
                ("mu peak", f"{self.mu_peak:.4g} at {self.mu_peak_frequency:.3g} rad/s"
                            + ("" if self.peak is None else
                               f" (lower bound {self.peak.lower:.4g} there)")),
                ("controller", f"{self.controller_order} states "
                               f"({self.K.K.nstates} with the alarm post-filter), "
                               f"[r; y] ({d.nmeas}) -> [a; u] ({d.ncon})")]
        if self.dk is not None:
            rows.append(("DK", f"iteration {self.dk.best_iteration} of "
                               f"{len(self.dk.history)} kept" +
                         (f"; {self.dk.stop_reason}" if self.dk.stop_reason else "")))
        return rows

    def __repr__(self):
        # the fields hold full state-space models (142,000 characters for a
        # DK design); a result prints as its few numbers, like a report
        head, *rest = self._lines()
        return "\n".join([f"DesignResult {head[1]}"]
                         + [f"  {k}: {v}" for k, v in rest])

    def _repr_html_(self):
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>"
                       for k, v in self._lines())
        return f"<table><caption>DesignResult</caption>{rows}</table>"


def _linear_plant(name: str, options: dict) -> control.StateSpace:
    if name == "tyler_morari":
        return plants.tyler_morari()
    if name == "pendulum":
        return plants.pendulum_linear()
    if name == "pendulum-nd":
        return numerator_denominator(relative=options.get("relative", 0.3))
    raise ValueError(f"The design file names an unknown plant {name!r}; "
                     f"expected {' or '.join(map(repr, _PLANTS))}.")


def _override(wname, value, wspec) -> list:
    """The per-channel weights of a user's override of weight ``wname``."""
    width = len(wspec) if isinstance(wspec, list) else int(wspec.get("width", 1))
    if isinstance(value, (list, tuple)):
        # a list gives one weight per channel, anything else is replicated
        if len(value) != width:
            raise ValueError(
                f"Parameter {wname} should be one SISO weight for all channels "
                f"or a list of {width} (one per channel of the signal {wname} "
                f"weighs), but got a list of {len(value)}. Give one weight, or "
                f"{width} of them.")
        return [_as_weight(v, f"{wname}[{i}]") for i, v in enumerate(value)]
    return [_as_weight(value, wname)] * width


def build(name: str, **weight_overrides) -> Design:
    """Build a design from its file, optionally with some weights replaced.

    Parameters
    ----------
    name : str
        A design name (see :func:`names`): a name, not a path.
    **weight_overrides
        Weight name -> a number or a SISO system that replaces the design
        file's weight on every channel, e.g. ``Wn=0.001``, or a list of
        them, one per channel.

    Returns
    -------
    Design

    Raises
    ------
    ValueError
        An unknown design or weight, a weight of the wrong size or an
        unstable weight.
    DesignFileError
        The design file is malformed (the message names the file and key).

    Examples
    --------
    >>> d = build('article-incomplete')
    >>> d.P.ninputs, d.P.noutputs, d.nmeas, d.ncon
    (12, 12, 4, 4)
    >>> float(build('article-complete', Wn=0.001).weights['Wn'].D[0, 0])
    0.001
    """
    spec = load_spec(name)
    path = _design_dir() / f"{name}.json"
    unknown = sorted(set(weight_overrides) - set(spec["weights"]))
    if unknown:
        raise ValueError(
            f"Design {name!r} has no weight {', '.join(unknown)}; its weights "
            f"are {', '.join(spec['weights'])}.")
    weights, channel_weights = {}, {}
    for wname, wspec in spec["weights"].items():
        if wname in weight_overrides:
            chans = _override(wname, weight_overrides[wname], wspec)
        else:
            chans = ([_weight_from_spec(c, f"{wname}[{i}]") for i, c in enumerate(wspec)]
                     if isinstance(wspec, list)
                     else [_weight_from_spec(wspec, wname)] * int(wspec.get("width", 1)))
        same = all(W is chans[0] for W in chans)
        for i, W in enumerate(chans[:1] if same else chans):
            _check_weight(W, wname if same else f"{wname}[{i}]")
        weights[wname] = chans[0] if same else chans
        channel_weights[wname] = (
            float(chans[0].D[0, 0]) * np.eye(len(chans))
            if all(W is chans[0] and W.nstates == 0 for W in chans)
            else daug(*chans))
    G = _linear_plant(spec["plant"], spec.get("plant_options", {}))
    plant_name = spec.get("plant_system", "G")
    systems = {sname: G if sname == plant_name else channel_weights[sname]
               for sname in spec["systems"]}
    try:
        P = sysic(systems, spec["inputvar"], spec["outputvar"], spec["input_to"],
                  name=name)
    except SysicError as e:
        raise DesignFileError(path, "inputvar, outputvar, input_to",
                              f"the interconnection does not build: {e}") from e
    # the block structure must cover the uncertainty and performance channels
    # exactly; found here, not after a DK-iteration
    blk = np.asarray(spec["blk"], int)
    rows = np.abs(blk[:, 0])
    cols = np.where(blk[:, 1] == 0, rows, blk[:, 1])
    if (P.ninputs - spec["ncon"], P.noutputs - spec["nmeas"]) != (rows.sum(), cols.sum()):
        raise DesignFileError(
            path, "blk", f"covers {rows.sum()} inputs w and {cols.sum()} outputs z, "
            f"but the interconnection has {P.ninputs - spec['ncon']} and "
            f"{P.noutputs - spec['nmeas']} (its inputs and outputs less ncon and nmeas)")
    sizes = spec["sizes"]
    n_a = sizes["n_a"]
    # the alarm post-filter: a product of weights (by name) and inline specs
    def post_filter(parts, name):
        filt = control.ss([], [], [], [[1.0]])
        for i, part in enumerate([parts] if isinstance(parts, (str, dict)) else parts or []):
            F = (weights[part] if isinstance(part, str)
                 else _weight_from_spec(part, f"{name}[{i}]"))
            _check_weight(F, name)
            filt = control.series(F, filt) if F.nstates or filt.nstates else F * filt
        return filt

    filt = post_filter(spec["alarm_filter"], "alarm_filter")
    per_alarm = spec.get("alarm_filters")
    filters = ([post_filter(e, f"alarm_filters[{k}]") for k, e in enumerate(per_alarm)]
               if per_alarm is not None else [filt] * n_a)
    alarm_filter = daug(*filters)
    # an ideal alarm: the post-filter applied to alarm_gain times the fault
    gain = float(spec.get("alarm_gain", 1.0))
    targets = tuple(gain * F for F in filters)
    target = targets[0] if per_alarm is not None else gain * filt
    om = spec["omega"]
    omega = np.logspace(om["start"], om["stop"], om["num"])
    design = Design(name=spec["name"], title=spec["title"], thesis=spec["thesis"],
                    G=G, weights=weights, P=P,
                    nmeas=int(spec["nmeas"]), ncon=int(spec["ncon"]),
                    blk=blk, omega=omega,
                    n_r=sizes["n_r"], n_y=sizes["n_y"], n_a=n_a,
                    n_u=sizes["n_u"], alarm_filter=alarm_filter,
                    alarm_target=target, spec=spec,
                    alarm_targets=targets if per_alarm is not None else ())
    try:
        # the scenario is built now so that a bad one fails before any synthesis
        design.scenario()
    except (TypeError, ValueError) as e:
        raise DesignFileError(path, "scenario", f"does not make a Scenario: {e}") from e
    return design
