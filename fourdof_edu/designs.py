"""Every design of the thesis as data: weights, interconnection, blk, scenario.

A design is a JSON file in ``data/designs/``: the weights (each with the
reason for its numbers), the interconnection in the mu-Tools strings of
:func:`fourdof_edu.interconnect.sysic`, the block structure, the frequency
grid, the DK settings, the alarm post-filter and the simulation scenario of
the thesis. This module turns such a file into a :class:`Design`, designs its
4DOF controller (:meth:`Design.synthesize`) and simulates it
(:meth:`Design.simulate`), so that a notebook, a test and the command line
(``python -m fourdof_edu reproduce NAME``) all run the same design.

Channel conventions are those of the thesis (Figures 21 and 25, Appendix B):
the generalized plant has inputs ``[pertin; f; n; r; a; u]`` and outputs
``[z; r; y]``; the controller reads ``[r; y]`` (the last ``nmeas`` outputs)
and drives ``[a; u]`` (the last ``ncon`` inputs).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from fourdof_edu._validate import as_statespace, describe
from fourdof_edu.fourdof import FourDOF
from fourdof_edu.interconnect import sysic
from fourdof_edu.lti import daug, nd2sys, zp2sys

__all__ = ["names", "load_spec", "build", "Design", "DesignResult",
           "DESIGN_DIR"]

from fourdof_edu._data import data_path as _data_path  # noqa: E402
#: Where the design files live: ``data/designs`` at the repository root.
DESIGN_DIR = _data_path("designs")


def _design_dir() -> Path:
    if not DESIGN_DIR.is_dir():
        raise FileNotFoundError(
            f"The design files are expected in {DESIGN_DIR}, which does not "
            "exist. fourdof_edu reads its designs from the repository's data/ "
            "folder: install the package from a checkout with "
            "'pip install -e .' rather than copying the fourdof_edu folder alone.")
    return DESIGN_DIR


def names() -> list[str]:
    """Names of all designs, in thesis order.

    Returns
    -------
    list of str
        One name per file ``data/designs/NAME.json``, sorted by the thesis
        section the design reproduces.

    Examples
    --------
    >>> 'article-incomplete' in names()
    True
    """
    specs = [load_spec(p.stem) for p in _design_dir().glob("*.json")]
    return [s["name"] for s in sorted(specs, key=lambda s: (s["thesis"], s["name"]))]


def load_spec(name: str) -> dict:
    """The raw design file of ``name`` as a dictionary.

    Parameters
    ----------
    name : str
        A design name, see :func:`names`.

    Returns
    -------
    dict
        The parsed JSON, with the weights, interconnection strings, ``blk``,
        grid, scenario and the reasons for every choice (``"why"`` fields).

    Examples
    --------
    >>> spec = load_spec('article-incomplete')
    >>> spec['blk']
    [[1, 1], [1, 1], [6, 6]]
    """
    if not isinstance(name, str):
        raise TypeError(f"Parameter name should be a design name (str), but got "
                        f"{describe(name)}.")
    path = _design_dir() / f"{name}.json"
    if not path.is_file():
        known = sorted(p.stem for p in _design_dir().glob("*.json"))
        raise ValueError(f"Unknown design {name!r}. Known designs: "
                         f"{', '.join(known)}.")
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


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
    poles = W.poles() if W.nstates else np.zeros(0)
    if poles.size and np.max(poles.real) >= 0:
        raise ValueError(
            f"Weight {name} has a pole at {poles[np.argmax(poles.real)]:.3g}: a "
            "weight must be stable (thesis 4.2.2), or the H-infinity problem "
            "has no stabilising solution. Move the pole into the left half plane.")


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
            from fourdof_edu.plants import pendulum_nonlinear
            return pendulum_nonlinear()
        return self.G

    @property
    def nominal(self) -> control.StateSpace:
        """The nominal linear process from ``u`` to ``y`` (without any
        uncertainty channel): what the 4DOF controller is wrapped around."""
        if self.spec["plant"].startswith("pendulum"):
            from fourdof_edu.plants import pendulum_linear
            return pendulum_linear()
        return self.G

    # -- synthesis -----------------------------------------------------
    def synthesize(self, method: str = "dk", *, iterations=None, order=None,
                   progress: bool = False) -> "DesignResult":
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
        progress : bool
            Show the DK progress bar.

        Returns
        -------
        DesignResult
        """
        from fourdof_edu.hinf import hinfsyn
        from fourdof_edu.dk import dkiter
        from fourdof_edu.mu import mussv
        if method == "dk":
            dk = self.spec.get("dk", {})
            it = dk.get("iterations", 4) if iterations is None else iterations
            od = dk.get("order", 4) if order is None else order
            res = dkiter(self.P, self.nmeas, self.ncon, self.blk, self.omega,
                         iterations=it, order=od, progress=progress)
            K_raw, CL, mu, gamma = res.K, res.CL, res.mu, res.history[res.best_iteration - 1].gamma
            dkres, hres = res, None
        elif method == "hinf":
            hres = hinfsyn(self.P, self.nmeas, self.ncon)
            K_raw, CL, gamma = hres.K, hres.CL, hres.gamma
            mu = mussv(CL, self.blk, self.omega)
            dkres = None
        elif method == "h2":
            # the H2-optimal controller of the same interconnection (thesis 7
            # names H2 as an idea); gamma is then the H-infinity norm it reaches
            from fourdof_edu.hinf import h2syn
            from fourdof_edu.norms import hinfnorm
            hres = h2syn(self.P, self.nmeas, self.ncon)
            K_raw, CL = hres.K, hres.CL
            gamma = hinfnorm(CL)[0]
            mu = mussv(CL, self.blk, self.omega)
            dkres = None
        else:
            raise ValueError(f"Parameter method should be 'dk', 'hinf' or 'h2', "
                             f"but got {method!r}.")
        return DesignResult(design=self, K=self.controller(K_raw), K_raw=K_raw,
                            CL=CL, gamma=float(gamma), mu=mu,
                            mu_peak=float(np.max(mu.upper)), dk=dkres,
                            hinf=hres, method=method)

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
    def scenario(self):
        """The simulation scenario of the thesis for this design.

        Returns
        -------
        fourdof_edu.simulate.Scenario
        """
        from fourdof_edu.simulate import Fault, Scenario, ramp, step
        sc = self.spec["scenario"]

        def signal(entry):
            if entry is None:
                return 0.0
            if isinstance(entry, (int, float)):
                return float(entry)
            (kind, args), = entry.items()
            return {"step": step, "ramp": ramp}[kind](**args)

        refs = tuple(signal(e) for e in sc.get("reference", []))
        faults = tuple(
            Fault(location=f["location"], channel=f["channel"],
                      signal=signal({k: v for k, v in f.items()
                                     if k in ("step", "ramp")}),
                      kind=f.get("kind", "additive"))
            for f in sc.get("faults", []))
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
        for loc in self.spec.get("alarm_tracks", []):
            loc = (loc[0], loc[1])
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
        out = [control.forced_response(self.alarm_target, t, f[:, j]).outputs
               for j in range(f.shape[1])]
        return np.column_stack(out)

    def simulate(self, result: "DesignResult", scenario=None):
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
        from fourdof_edu.simulate import simulate
        K = result.K if isinstance(result, DesignResult) else result
        return simulate(self.plant, K, self.scenario() if scenario is None else scenario)

    def threshold(self, sim) -> float:
        """Alarm threshold: ``threshold_fraction`` times the ideal alarm's peak."""
        ideal = self.ideal_alarm(sim.t, sim.f)
        peak = float(np.max(np.abs(ideal))) if ideal.size else 1.0
        return self.spec.get("threshold_fraction", 0.25) * peak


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
        Peak of the mu upper bound.
    dk : fourdof_edu.dk.DKResult or None
    hinf : fourdof_edu.hinf.HinfResult or fourdof_edu.hinf.H2Result or None
    method : str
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

    @property
    def controller_order(self) -> int:
        """Number of states of the synthesised controller (without the post-filter)."""
        return int(self.K_raw.nstates)


def _linear_plant(name: str, options: dict) -> control.StateSpace:
    from fourdof_edu import plants
    if name == "tyler_morari":
        return plants.tyler_morari()
    if name == "pendulum":
        return plants.pendulum_linear()
    if name == "pendulum-nd":
        from fourdof_edu.uncertainty import numerator_denominator
        return numerator_denominator(relative=options.get("relative", 0.3))
    raise ValueError(f"The design file names an unknown plant {name!r}; "
                     "expected 'tyler_morari', 'pendulum' or 'pendulum-nd'.")


def build(name: str, **weight_overrides) -> Design:
    """Build a design from its file, optionally with some weights replaced.

    Parameters
    ----------
    name : str
        A design name (see :func:`names`).
    **weight_overrides
        Weight name -> a number or a SISO system that replaces the design
        file's weight on every channel, e.g. ``Wn=0.001``.

    Returns
    -------
    Design

    Examples
    --------
    >>> d = build('article-incomplete')
    >>> d.P.ninputs, d.P.noutputs, d.nmeas, d.ncon
    (12, 12, 4, 4)
    >>> float(build('article-complete', Wn=0.001).weights['Wn'].D[0, 0])
    0.001
    """
    spec = load_spec(name)
    unknown = sorted(set(weight_overrides) - set(spec["weights"]))
    if unknown:
        raise ValueError(
            f"Design {name!r} has no weight {', '.join(unknown)}; its weights "
            f"are {', '.join(spec['weights'])}.")
    weights, channel_weights = {}, {}
    for wname, wspec in spec["weights"].items():
        if wname in weight_overrides:
            value = weight_overrides[wname]
            # a list gives one weight per channel, anything else is replicated
            chans = ([_as_weight(v, f"{wname}[{i}]") for i, v in enumerate(value)]
                     if isinstance(value, (list, tuple)) else None)
            if chans is None:
                width = len(wspec) if isinstance(wspec, list) else int(wspec.get("width", 1))
                chans = [_as_weight(value, wname)] * width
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
    systems = {}
    plant_name = spec.get("plant_system", "G")
    for sname in spec["systems"]:
        if sname == plant_name:
            systems[sname] = G
        else:
            systems[sname] = channel_weights[sname]
    P = sysic(systems, spec["inputvar"], spec["outputvar"], spec["input_to"],
              name=name)
    sizes = spec["sizes"]
    n_a = sizes["n_a"]
    # the alarm post-filter: a product of weights (by name) and inline specs
    parts = spec.get("alarm_filter") or []
    filt = control.ss([], [], [], [[1.0]])
    for i, part in enumerate([parts] if isinstance(parts, (str, dict)) else parts):
        F = (weights[part] if isinstance(part, str)
             else _weight_from_spec(part, f"alarm_filter[{i}]"))
        _check_weight(F, "alarm_filter")
        filt = control.series(F, filt) if F.nstates or filt.nstates else F * filt
    alarm_filter = daug(*([filt] * n_a))
    # an ideal alarm: the post-filter applied to alarm_gain times the fault
    target = float(spec.get("alarm_gain", 1.0)) * filt
    om = spec["omega"]
    omega = np.logspace(om["start"], om["stop"], om["num"])
    return Design(name=spec["name"], title=spec["title"], thesis=spec["thesis"],
                  G=G, weights=weights, P=P,
                  nmeas=int(spec["nmeas"]), ncon=int(spec["ncon"]),
                  blk=np.asarray(spec["blk"], int), omega=omega,
                  n_r=sizes["n_r"], n_y=sizes["n_y"], n_a=n_a,
                  n_u=sizes["n_u"], alarm_filter=alarm_filter,
                  alarm_target=target, spec=spec)
