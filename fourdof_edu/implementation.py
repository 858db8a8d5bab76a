"""From a synthesised controller to one you could run: reduce, sample, add noise.

The thesis stopped here (4.5, 6.5): its DK controllers had 30 states with
poles over ten decades, it could not reduce or sample them, and it could
not simulate measurement noise. This module finishes that work:

* :func:`reduce_controller` finds the lowest order whose balanced
  truncation (:func:`fourdof_edu.reduce.balred`) keeps the closed loop's mu
  within 5 % of the full design and its alarm metrics within 10 %;
* :func:`sampling_period` chooses a sampling period from the loop's
  crossover frequency, and :func:`sample_controller` discretises the 4DOF
  controller (``control.sample_system``, ZOH or Tustin);
* :func:`measurement_noise` is the seeded, band-limited sensor noise used
  with the sampled controller;
* :func:`implement` runs all three for a design.
"""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field

import control
import numpy as np

from fourdof_edu._validate import (as_positive_float, as_statespace, freqresp,
                                   largest_singular_values, unstable_poles)
from fourdof_edu.diagnosis import alarm_metrics, threshold_from_fault_free
from fourdof_edu.mu import mu_peak, mussv
from fourdof_edu.reduce import balred, hankel_singular_values
from fourdof_edu.simulate import Noise, simulate
from fourdof_edu.uncertainty import lft

__all__ = ["AlarmComparison", "compare_alarms", "ReducedController",
           "reduce_controller", "sampling_period", "sample_controller",
           "measurement_noise", "Implementation", "implement"]

#: Sampling rule: omega_c * Ts = 0.1, about 60 samples per period of the
#: loop's crossover frequency (Astrom and Wittenmark's 0.05 to 0.14 for a
#: ZOH-sampled design that should behave like the continuous one).
SAMPLING_RATIO = 0.1


@dataclass(frozen=True)
class AlarmComparison:
    """How far one run's alarm metrics are from a reference run's.

    ``delays`` and ``peaks`` are relative differences per alarm channel
    (``nan`` where the reference has no detection); ``counts_equal`` says
    whether every channel has the same numbers of false and reference
    alarms.
    """

    delays: np.ndarray
    peaks: np.ndarray
    counts_equal: bool

    def within(self, tol: float) -> bool:
        """True when every delay and peak is within ``tol`` and the counts agree."""
        rel = np.concatenate([self.delays[np.isfinite(self.delays)], self.peaks])
        return bool(self.counts_equal and np.all(rel <= tol))


def compare_alarms(metrics, reference) -> AlarmComparison:
    """Compare two :class:`fourdof_edu.diagnosis.AlarmMetrics`.

    A detection delay is compared relative to the reference delay but with
    a floor of 0.05 s (a delay of 0.26 s known to one sample of 0.01 s
    cannot be held to 10 % = 0.026 s); a missing detection where the
    reference has one counts as infinitely far.
    """
    d, p, same = [], [], True
    for c, r in zip(metrics.channels, reference.channels):
        if r.detection_delay is None:
            d.append(np.nan if c.detection_delay is None else np.inf)
        elif c.detection_delay is None:
            d.append(np.inf)
        else:
            d.append(abs(c.detection_delay - r.detection_delay)
                     / max(r.detection_delay, 0.5))
        p.append(abs(c.peak - r.peak) / r.peak if r.peak > 0 else abs(c.peak))
        same &= (len(c.false_alarms) == len(r.false_alarms)
                 and len(c.reference_alarms) == len(r.reference_alarms))
    return AlarmComparison(np.array(d, float), np.array(p, float), bool(same))


@dataclass(frozen=True)
class ReducedController:
    """The lowest-order controller that keeps mu and the alarms.

    Attributes
    ----------
    order : int
        States of the reduced synthesised controller (without the alarm
        post-filter).
    K : fourdof_edu.fourdof.FourDOF
        The delivered reduced controller (alarm post-filter included).
    K_raw : control.StateSpace
        The reduced synthesised controller.
    mu_peak : float
        Peak of the mu upper bound of the reduced closed loop.
    mu : fourdof_edu.mu.MuResult
    sim, metrics
        Its simulation of the thesis scenario and alarm metrics.
    hsv : numpy.ndarray
        Hankel singular values of the stable part of the full controller.
    n_unstable : int
        Unstable or integrating controller states, kept whole.
    tried : tuple of dict
        Every order tried: ``order``, ``stable``, ``mu_peak``, ``mu_ok``,
        ``alarms_ok``.
    """

    order: int
    K: object
    K_raw: control.StateSpace
    mu_peak: float
    mu: object
    sim: object
    metrics: object
    hsv: np.ndarray
    n_unstable: int
    tried: tuple = field(repr=False)


def _closed_loop(design, K_raw):
    """``F_l(P, K_raw)``: the design's generalized plant closed by a controller."""
    return lft(design.P, K_raw, nu=design.ncon, ny=design.nmeas, upper=False)


def reduce_controller(design, result, evaluation=None, *, mu_tol=0.05,
                      alarm_tol=0.10) -> ReducedController:
    """The lowest order whose reduced controller keeps mu and the alarms.

    Orders are tried from the smallest possible (the number of the
    controller's unstable and integrating states, which balanced truncation
    keeps whole) upwards, every one recorded; mu of the reduced loop is not
    monotone in the order, so no order is skipped. An order is accepted when the reduced controller stabilises the
    generalized plant, the mu peak over the design's grid is at most
    ``(1 + mu_tol)`` times the full design's, and in the thesis scenario
    every alarm's detection delay and peak are within ``alarm_tol`` of the
    full controller's with the same numbers of false and reference alarms.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
    evaluation : fourdof_edu.designs.Evaluation, optional
        ``design.evaluate(result)`` if already computed.
    mu_tol, alarm_tol : float, optional

    Returns
    -------
    ReducedController
        If no order below the full one passes, the full controller itself
        (``order = result.controller_order``).
    """
    ev = design.evaluate(result) if evaluation is None else evaluation
    full_order = result.controller_order
    hsv = np.asarray(hankel_singular_values(result.K_raw))
    n_unstable = full_order - hsv.size
    limit = (1 + mu_tol) * result.mu_peak
    tried = []
    # mu of the reduced loop is not monotone in the order (a truncation to
    # 18 states can pass where 19 fails), so walk up from the lowest order;
    # each try is one balred and one mussv, well under a second
    for order in range(n_unstable, full_order + 1):
        if order == full_order:
            Kr = result.K_raw
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                Kr = balred(result.K_raw, order)
        CL = _closed_loop(design, Kr)
        stable = unstable_poles(CL).size == 0     # the package's one stability test
        entry = {"order": order, "stable": stable, "mu_peak": None,
                 "mu_ok": False, "alarms_ok": None}
        tried.append(entry)
        if not stable:
            continue
        mu = mussv(CL, design.blk, design.omega)
        # the same refined peak (between grid points) as the design reports,
        # so that "keeps mu" compares like with like
        entry["mu_peak"] = float(mu_peak(CL, design.blk, design.omega, result=mu).upper)
        entry["mu_ok"] = entry["mu_peak"] <= limit or order == full_order
        if not entry["mu_ok"]:
            continue
        K = design.controller(Kr)
        evr = design.evaluate(K)
        entry["alarms_ok"] = compare_alarms(evr.metrics, ev.metrics).within(alarm_tol)
        if entry["alarms_ok"] or order == full_order:
            return ReducedController(order=order, K=K, K_raw=Kr,
                                     mu_peak=entry["mu_peak"], mu=mu,
                                     sim=evr.sim, metrics=evr.metrics,
                                     hsv=hsv, n_unstable=n_unstable,
                                     tried=tuple(tried))
    raise RuntimeError("unreachable: the full order always passes")


def _upper_corner(F, w):
    """Highest frequency where |F| is within 3 dB of its peak."""
    mag = np.abs(freqresp(F, w, "design.alarm_target")[:, 0, 0])
    return float(w[np.nonzero(mag >= mag.max() / np.sqrt(2))[0][-1]])


def sampling_period(design, K, *, ratio: float = SAMPLING_RATIO):
    """Sampling period from the bandwidths of the loop and of the alarm.

    The controller has two jobs, each with its bandwidth: the feedback
    loop's crossover ``omega_c``, the highest frequency where the loop gain
    ``sigma_max(K22(jw) G(jw))`` is at least 1, and the alarm's band, up to
    the upper 3 dB corner ``omega_a`` of the alarm post-filter (``W_d``).
    With ``omega_b = max(omega_c, omega_a)``, ``Ts = ratio / omega_b``
    (default 0.1: about 60 samples per period at that frequency). A period
    chosen from the loop alone can be far too long for the alarm: for the
    article example ``omega_c`` is 0.07 rad/s but ``W_d`` reaches 2 rad/s.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    K : fourdof_edu.fourdof.FourDOF
    ratio : float, optional

    Returns
    -------
    (float, float)
        ``Ts`` in seconds and ``omega_b`` in rad/s.
    """
    G = design.nominal
    w = np.logspace(-5, 5, 2000)
    L = freqresp(K.K22, w, "K.K22") @ freqresp(G, w, "design.nominal")
    gain = largest_singular_values(L)
    above = np.nonzero(gain >= 1)[0]
    if above.size == 0:
        raise ValueError("The loop gain sigma_max(K22 G) never reaches 1: the "
                         "controller has no feedback bandwidth to sample for.")
    wc = float(w[above[-1]])
    wa = _upper_corner(design.alarm_target, w)
    wb = max(wc, wa)
    return ratio / wb, wb


def sample_controller(K, Ts: float, method: str = "tustin") -> control.StateSpace:
    """Discretise a 4DOF controller (``control.sample_system``).

    Parameters
    ----------
    K : fourdof_edu.fourdof.FourDOF or control.StateSpace
    Ts : float
        Sampling period in seconds.
    method : {'tustin', 'zoh'}
        Tustin keeps a stable controller stable and its frequency response
        close up to about a tenth of the sampling frequency; ZOH is exact
        for piecewise-constant inputs.

    Returns
    -------
    control.StateSpace
        Discrete time, ``dt = Ts``, the same inputs ``[r; y]`` and outputs
        ``[a; u]``.

    Examples
    --------
    >>> import control
    >>> Kd = sample_controller(control.ss(-1.0, 1.0, 1.0, 0.0), 0.1, 'zoh')
    >>> float(Kd.dt), round(float(Kd.A[0, 0]), 6)
    (0.1, 0.904837)
    """
    Kss = as_statespace(getattr(K, "K", K), "K")
    Ts = as_positive_float(Ts, "Ts")        # the sampling period, seconds
    if method not in ("tustin", "zoh"):
        raise ValueError(f"Parameter method should be 'tustin' or 'zoh', but got {method!r}.")
    return control.sample_system(Kss, Ts, method=method)


def measurement_noise(std=3e-4, bandwidth=50.0, seed=0):
    """The sensor noise used with sampled controllers.

    Default: 0.3 mrad RMS on each angle, band limited at 50 rad/s, seed 0.
    The QUBE-Servo 2 of ``data/pendulum.json`` reads its angles with
    2048-line encoders in quadrature, 8192 counts per turn: a step of
    0.77 mrad, whose quantisation noise is 0.77 / sqrt(12) = 0.22 mrad RMS;
    0.3 mrad leaves some margin. (The 6.2.1 alarm still detects its fault
    at 0.3 mrad but is swamped at 1 mrad: chapter 11 shows it.)

    Returns
    -------
    fourdof_edu.simulate.Noise
    """
    return Noise(std=std, bandwidth=bandwidth, seed=seed)


@dataclass(frozen=True)
class Implementation:
    """Full, reduced and sampled versions of one design, simulated."""

    full_order: int
    reduced: ReducedController
    Ts: float
    omega_c: float          # the bandwidth omega_b that set Ts
    method: str
    K_sampled: control.StateSpace
    sim_sampled: object
    metrics_sampled: object
    noise: object
    threshold: np.ndarray

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "full_order": self.full_order,
            "reduced_order": self.reduced.order,
            "reduced_mu_peak": self.reduced.mu_peak,
            "reduced_alarm_metrics": self.reduced.metrics.as_dict(),
            "reduction_tried": list(self.reduced.tried),
            "hankel_singular_values": [float(x) for x in self.reduced.hsv],
            "sampling_period": self.Ts,
            "bandwidth": self.omega_c,
            "sampling_rule": (f"omega_b * Ts = {SAMPLING_RATIO}, omega_b the larger of "
                              "the loop crossover and the alarm filter's upper corner"),
            "sampled_threshold": [float(x) for x in self.threshold],
            "discretisation": self.method,
            "noise": {"std": float(np.max(self.noise.std)),
                      "bandwidth": self.noise.bandwidth, "seed": self.noise.seed},
            "sampled_alarm_metrics": self.metrics_sampled.as_dict(),
        }


def implement(design, result, evaluation=None, *, method="tustin",
              noise=None, reduced=None) -> Implementation:
    """Reduce, sample and simulate a design with noise.

    The reduced controller (:func:`reduce_controller`) is discretised at the
    period of :func:`sampling_period` and run in the thesis scenario with a
    zero-order hold on its outputs and the seeded band-limited noise of
    :func:`measurement_noise` on both sensors, on the design's simulation
    plant (the nonlinear pendulum for chapter 6).

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
    evaluation : optional
        ``design.evaluate(result)``, computed if not given.
    method : {'tustin', 'zoh'}, optional
        The discretisation (:func:`sample_controller`).
    noise : fourdof_edu.simulate.Noise, optional
        Default :func:`measurement_noise`.
    reduced : ReducedController, optional
        ``reduce_controller(design, result, evaluation)``, computed if not
        given. It does not depend on the noise or the discretisation: a
        study over noise levels computes it once and passes it here.

    Returns
    -------
    Implementation
    """
    if reduced is not None and not isinstance(reduced, ReducedController):
        raise TypeError("Parameter reduced should be the ReducedController of "
                        "reduce_controller(design, result), or None, but got "
                        f"{type(reduced).__name__}.")
    red = reduce_controller(design, result, evaluation) if reduced is None else reduced
    Ts, wc = sampling_period(design, red.K)
    Kd = sample_controller(red.K, Ts, method)
    nz = measurement_noise() if noise is None else noise
    sc = dataclasses.replace(design.scenario(), noise=nz)
    sim = simulate(design.plant, Kd, sc, n_r=design.n_r, n_a=design.n_a)
    # with noise the alarm is never exactly quiet: the threshold must come
    # from a fault-free run (thesis ch. 2), with another noise realisation
    # so that the threshold is not fitted to the very noise it is judged on
    free = dataclasses.replace(sc, faults=(), noise=dataclasses.replace(nz, seed=nz.seed + 1))
    sim_free = simulate(design.plant, Kd, free, n_r=design.n_r, n_a=design.n_a)
    thr = np.maximum(design.threshold(sim),
                     threshold_from_fault_free(sim_free, margin=1.5))
    m = alarm_metrics(sim, thr, alarm_for=design.alarm_for(sc),
                      ideal=design.ideal_alarm)
    return Implementation(full_order=result.controller_order, reduced=red,
                          Ts=Ts, omega_c=wc, method=method, K_sampled=Kd,
                          sim_sampled=sim, metrics_sampled=m, noise=nz,
                          threshold=np.atleast_1d(thr))
