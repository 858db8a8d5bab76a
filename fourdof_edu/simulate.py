"""Closed-loop simulation of a plant and a 4DOF controller.

The simulations of thesis chapters 5 and 6 (Figures 23-24, 27, 29-35): a
plant, a 4DOF controller and a *scenario* of references, actuator and sensor
faults, gain perturbations and measurement noise. The plant may be linear (a
``control.StateSpace``) or nonlinear (:class:`NonlinearPlant`, e.g. the
rotary pendulum of thesis 6.1); the controller may be continuous or sampled
(a discrete-time StateSpace, going past thesis 6.5).

Signal conventions
------------------
They are those of :func:`fourdof_edu.fourdof.closed_loop_maps` and of the
Appendix B interconnection of the thesis (``Process input = u + Wf f +
pertin``, the fault and the gain perturbation act at the plant input):

* controller, positive feedback: ``[a; u_c] = K [r; y_m]`` with ``K`` the
  ``FourDOF(...).K`` from ``[r; y]`` to ``[a; u]``;
* plant input: ``u_p = input_gain * u_c + f_a`` for an additive actuator
  fault, ``u_p = input_gain * u_c * (1 + f_a)`` for a multiplicative one;
* plant: ``x' = A x + B u_p``, ``y = C x + D u_p`` (or ``x' = rhs(t, x,
  u_p)``, ``y = output(x)``); ``y`` is the *true* output;
* measurement: ``y_m = output_gain * y + f_s + n`` (additive sensor fault)
  or ``y_m = output_gain * y * (1 + f_s) + n`` (multiplicative), with the
  noise ``n`` of :class:`Noise`.

All products are per channel. Several faults on one channel add up (two
multiplicative ones give the factor ``1 + f_1 + f_2``). Without gain
perturbation, faults or noise, ``y``, ``a`` and ``u_c`` are exactly what
``closed_loop_maps`` predicts (``T_yr``, ``T_ar``, ``T_af_i``, ...). The
plant starts at ``scenario.x0`` (zero by default), the controller at zero.

Integration methods
-------------------
``'foh'`` (linear plant, continuous controller, additive faults): the closed
loop is one LTI system ``z' = A_cl z + B_cl w`` driven by the exogenous
vector ``w = [r; f; n]``. References and faults given as
:class:`PiecewiseLinear` are exactly linear between their breakpoints, and
the noise is linear between its samples, so with the integration knots at
the union of the output grid, the breakpoints and the noise samples, the
first-order-hold formula ``z_{k+1} = Phi z_k + G0 w_k^+ + G1 w_{k+1}^-`` is
exact. ``Phi, G0, G1`` come from one matrix exponential
``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])`` per distinct step length
``h`` (scaling and squaring copes with controller poles spread over ten
decades, thesis 4.5); a jump of a step signal is exact because the step
before it uses the left value ``w^-`` and the step after it the right value
``w^+``. A plain callable signal is sampled at the knots and so is
interpolated linearly between them (an error of order ``dt**2``).

``'Radau'``, ``'BDF'``, ``'LSODA'`` (nonlinear plant or multiplicative
faults, which make the loop nonlinear or time-varying): ``scipy``'s stiff
solvers on the states ``[x; x_K]`` of the whole loop, with the analytic
Jacobian of the linear parts and the plant's ``jacobian`` (or central
finite differences). The run is split at every breakpoint of the signals, so
no step straddles a ramp's kink or a jump; the results are read at the
output times (``t_eval``).

``'etdrk4'`` (the same loops with measurement noise): noise has a kink at
every sample, and an adaptive solver that honours its tolerance crawls from
kink to kink (a 20 s noisy pendulum run took minutes). The fourth-order
exponential Runge-Kutta method of Cox and Matthews steps from sample to
sample instead. On each piece between breakpoints it writes the loop as
``z' = L z + N(t, z)`` with ``L`` the loop's Jacobian at the start of the
piece, integrates the stiff linear part exactly through the phi-functions
of ``L h`` (one augmented matrix exponential per step length), and the
remainder ``N`` (the plant's nonlinearity, the drift of the gains along a
ramp, the inputs, all smooth within a step) to fourth order. Steps are
split further so that ``h rho <= 0.05``, ``rho`` the spectral radius of the
plant's linearisation and of the drift ``J - L`` over the piece. On a
linear loop it is exact.

Sampled controller (a StateSpace with ``dt = Ts > 0``, e.g. from
``control.sample_system``): at every ``t_k = k Ts`` the controller reads
``r(t_k)`` and ``y_m(t_k)`` (right values: a step at ``t_k`` is seen at
``t_k``), updates its state and outputs ``[a; u_c]``, which are held until
``t_{k+1}``. In between, the plant is integrated with its piecewise-linear
input: exactly (``'foh'``) for a linear plant, by classical fourth-order
Runge-Kutta (``'rk4'``) with substeps of at most ``0.1 / rho`` (``rho`` the
spectral radius of the plant's linearisation at ``x0``) for a nonlinear
one, or by ``solve_ivp`` per interval (``'Radau'``, ...). Noise and sensor
faults matter only where the controller samples them, so they add no
integration knots.

Noise is a first-order low pass of white noise (an Ornstein-Uhlenbeck
process): its samples at the spacing ``T_n`` are drawn *exactly*,
``n_{k+1} = phi n_k + sqrt(1 - phi**2) std e_k`` with ``phi = exp(-bandwidth
T_n)`` and ``n_0`` from the stationary law, so each sample has RMS ``std``
and the spectrum has its corner at ``bandwidth`` rad/s. ``T_n = dt / m``
with the smallest integer ``m`` such that ``bandwidth * T_n <= 0.05`` (about
125 samples per period of the corner frequency), so every output time is a
sample. Between samples the noise is linear, which lowers its
time-averaged mean square by the factor ``1 - (1 - phi)/3``, at most 1.6 %
(0.8 % in RMS). A continuous loop with noise costs about one step per
sample; with a nonlinear plant a sampled controller is much cheaper
(thesis 6.5 makes the same point).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.signal
import control

from fourdof_edu._validate import (WellPosednessError, as_float,
                                   as_positive_float, as_real_vector,
                                   as_statespace, check_count,
                                   check_choice, check_well_posed, describe,
                                   format_poles, unstable_poles)
from fourdof_edu.fourdof import FourDOF

__all__ = ["PiecewiseLinear", "step", "ramp", "constant", "Fault", "Noise",
           "Scenario", "NonlinearPlant", "SimResult", "simulate",
           "SimulationError", "UnstableLoopWarning"]

# A closed-loop pole counts as unstable by _validate.unstable_poles (the rule
# of fourdof.is_stabilising).
#: Noise samples: bandwidth * T_n <= _NOISE_STEP.
_NOISE_STEP = 0.05
#: More noise samples than this would not fit a reasonable run.
_MAX_NOISE_SAMPLES = 5_000_000
#: RK4 substeps: h * rho <= _RK4_STEP (rho the plant's spectral radius).
_RK4_STEP = 0.1
#: ETDRK4 steps: h * rho <= _ETD_STEP (rho also of J - L, see _run_etd).
_ETD_STEP = 0.05
#: Times closer than _MERGE_TOL * dt are one knot.
_MERGE_TOL = 1e-9
#: Steps whose lengths differ by less than this (relative) share one expm.
_STEP_TOL = 1e-12
#: Knots per chunk of the FOH recursion (bounds the memory of noisy runs).
_CHUNK = 50_000
_LOCATIONS = ("actuator", "sensor")
_KINDS = ("additive", "multiplicative")
_STIFF = ("Radau", "BDF", "LSODA")
_ESCAPE = 1e12   # states this many times the initial ones mean an escape
_METHODS = ("auto", "foh", "etdrk4", "rk4") + _STIFF


class SimulationError(RuntimeError):
    """The simulation failed: a solver gave up or the result is not finite.

    Examples
    --------
    >>> issubclass(SimulationError, RuntimeError)
    True
    """


class UnstableLoopWarning(UserWarning):
    """The simulated closed loop is unstable (its poles are named).

    A student may simulate an unstable loop on purpose, so :func:`simulate`
    warns instead of raising.

    Examples
    --------
    >>> import warnings, control
    >>> K = FourDOF(control.ss([], [], [], [[0, 0], [0, 3]]), 1, 1, 1, 1)
    >>> sc = Scenario(t_end=1.0, dt=0.5)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     res = simulate(control.ss(-1, 1, 1, 0), K, sc)
    >>> caught[0].category.__name__
    'UnstableLoopWarning'
    """


# ----------------------------------------------------------------------------
# signals
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class PiecewiseLinear:
    """A piecewise-linear signal, exact to integrate because its kinks are known.

    Parameters
    ----------
    times : sequence of float
        Breakpoints in increasing order. A time may appear twice in a row:
        that is a *jump*, the first of its two values is the left limit and
        the second the value from that time on (the signal is continuous
        from the right).
    values : sequence of float
        The value at each breakpoint. The signal is linear between
        breakpoints, ``values[0]`` before the first and ``values[-1]`` after
        the last.

    Calling the signal evaluates it: ``sig(t)`` returns an array shaped like
    ``t`` (a float for a scalar). Signals can be added, subtracted and
    scaled by numbers, e.g. ``step(10) - step(20)`` for a pulse.

    Examples
    --------
    >>> s = PiecewiseLinear((0.0, 1.0, 1.0, 2.0), (0.0, 1.0, 3.0, 3.0))
    >>> s([0.5, 1.0, 5.0])
    array([0.5, 3. , 3. ])
    >>> s.breakpoints, s.jumps
    ((0.0, 1.0, 2.0), (1.0,))
    """

    times: tuple
    values: tuple

    def __post_init__(self):
        t = as_real_vector(self.times, "times", allow_empty=False)
        v = as_real_vector(self.values, "values", allow_empty=False)
        if t.size != v.size:
            raise ValueError(
                f"Parameter values has {v.size} entries but times has "
                f"{t.size}; give one value per breakpoint.")
        d = np.diff(t)
        if np.any(d < 0):
            k = int(np.argmax(d < 0))
            raise ValueError(
                f"Parameter times must be increasing, but times[{k + 1}] = "
                f"{t[k + 1]!r} < times[{k}] = {t[k]!r}; sort the breakpoints.")
        if np.any((d[1:] == 0) & (d[:-1] == 0)):
            k = int(np.argmax((d[1:] == 0) & (d[:-1] == 0)))
            raise ValueError(
                f"Parameter times has the time {t[k]!r} three times; a time "
                "may appear at most twice (a jump: left value, then right "
                "value).")
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "values", tuple(float(x) for x in v))

    @property
    def breakpoints(self) -> tuple:
        """The distinct breakpoint times, in increasing order."""
        return tuple(sorted(set(self.times)))

    @property
    def jumps(self) -> tuple:
        """The times at which the signal jumps (a repeated time)."""
        t = self.times
        return tuple(t[k] for k in range(len(t) - 1) if t[k] == t[k + 1])

    def _eval(self, t, side: str) -> np.ndarray:
        """Right (``side='right'``) or left (``'left'``) value at ``t``."""
        T = np.asarray(self.times)
        V = np.asarray(self.values)
        t = np.asarray(t, dtype=float)
        # T[i0] <= t < T[i1] (right) or T[i0] < t <= T[i1] (left): the
        # interval never has zero length, so a jump takes the proper side
        idx = np.searchsorted(T, t, side=side)
        i0 = np.clip(idx - 1, 0, T.size - 1)
        i1 = np.clip(idx, 0, T.size - 1)
        span = T[i1] - T[i0]
        frac = np.where(span > 0, (t - T[i0]) / np.where(span > 0, span, 1.0),
                        0.0)
        return V[i0] + (V[i1] - V[i0]) * frac

    def __call__(self, t):
        out = self._eval(t, "right")
        return float(out) if out.ndim == 0 else out

    def left(self, t):
        """The left limit at ``t`` (differs from ``sig(t)`` only at a jump).

        Examples
        --------
        >>> step(2.0).left(2.0), step(2.0)(2.0)
        (0.0, 1.0)
        """
        out = self._eval(t, "left")
        return float(out) if out.ndim == 0 else out

    # -- arithmetic: the sum of two signals breaks where either does -------
    def __add__(self, other):
        if isinstance(other, numbers.Real):
            return PiecewiseLinear(self.times,
                                   tuple(v + float(other) for v in self.values))
        if not isinstance(other, PiecewiseLinear):
            return NotImplemented
        times, values = [], []
        for tb in sorted(set(self.times) | set(other.times)):
            lft = self.left(tb) + other.left(tb)
            rgt = self(tb) + other(tb)
            if lft != rgt:
                times += [tb, tb]
                values += [lft, rgt]
            else:
                times.append(tb)
                values.append(rgt)
        return PiecewiseLinear(tuple(times), tuple(values))

    __radd__ = __add__

    def __mul__(self, other):
        if not isinstance(other, numbers.Real):
            return NotImplemented
        return PiecewiseLinear(self.times,
                               tuple(float(other) * v for v in self.values))

    __rmul__ = __mul__

    def __neg__(self):
        return -1.0 * self

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other


def _finite(value, name: str) -> float:
    x = as_float(value, name)
    if not np.isfinite(x):
        raise ValueError(f"Parameter {name} should be finite, but got {x!r}.")
    return x


def step(time, size=1.0, initial=0.0) -> PiecewiseLinear:
    """A step of ``size`` at ``time`` from the level ``initial``.

    The jump is exact: ``initial`` up to (and excluding) ``time``,
    ``initial + size`` from ``time`` on (thesis 5.1: "a step change from 0
    to -1 at t=10" is ``step(10, -1)``).

    Parameters
    ----------
    time : float
        When the step occurs.
    size : float, default 1.0
        The height of the step.
    initial : float, default 0.0
        The level before the step.

    Returns
    -------
    PiecewiseLinear

    Examples
    --------
    >>> s = step(10, -1.0)
    >>> s([9.99, 10.0, 50.0])
    array([ 0., -1., -1.])
    """
    t = _finite(time, "time")
    s, i = _finite(size, "size"), _finite(initial, "initial")
    return PiecewiseLinear((t, t), (i, i + s))


def ramp(start, stop, size=1.0, initial=0.0) -> PiecewiseLinear:
    """A ramp from ``initial`` at ``start`` to ``initial + size`` at ``stop``.

    Constant before ``start`` and after ``stop`` (thesis 6.2.1: "a ramp from
    0 to 1 starting at t=5 and stopping at t=15" is ``ramp(5, 15)``).

    Parameters
    ----------
    start, stop : float
        Where the ramp starts and stops, ``start < stop``.
    size : float, default 1.0
        The total rise.
    initial : float, default 0.0
        The level before the ramp.

    Returns
    -------
    PiecewiseLinear

    Examples
    --------
    >>> f = ramp(100, 200)
    >>> f([50, 150, 250])
    array([0. , 0.5, 1. ])
    """
    t0, t1 = _finite(start, "start"), _finite(stop, "stop")
    if not t1 > t0:
        raise ValueError(
            f"Parameter stop ({t1!r}) must be larger than start ({t0!r}); for "
            "an instantaneous change use step(time, size).")
    s, i = _finite(size, "size"), _finite(initial, "initial")
    return PiecewiseLinear((t0, t1), (i, i + s))


def constant(value) -> PiecewiseLinear:
    """A constant signal.

    Parameters
    ----------
    value : float

    Returns
    -------
    PiecewiseLinear

    Examples
    --------
    >>> constant(2.5)(7.0)
    2.5
    """
    return PiecewiseLinear((0.0,), (_finite(value, "value"),))


def _as_signal(value, name: str):
    """A PiecewiseLinear or a callable; a number becomes a constant."""
    if isinstance(value, PiecewiseLinear):
        return value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return constant(_finite(value, name))
    if callable(value):
        return value
    raise TypeError(
        f"Parameter {name} should be a signal: a PiecewiseLinear (step, ramp, "
        f"constant), a callable sig(t) or a number, but got {describe(value)}.")


def _sample_signal(sig, t: np.ndarray, side: str, name: str) -> np.ndarray:
    """Values of a signal at the times ``t`` (left or right values)."""
    if isinstance(sig, PiecewiseLinear):
        return sig._eval(t, side)
    try:
        out = np.asarray(sig(t), dtype=float)
        if out.shape != t.shape:
            raise ValueError
    except Exception:
        # not vectorised: call it time by time
        try:
            out = np.array([float(sig(float(tt))) for tt in t])
        except Exception as err:
            raise TypeError(
                f"Parameter {name} is a callable, but calling it at a time t "
                f"failed ({err!r}); it must return a real number for a float "
                "t.") from None
    if not np.all(np.isfinite(out)):
        k = int(np.argmax(~np.isfinite(out)))
        raise ValueError(f"Parameter {name} returned {out[k]!r} at t = "
                         f"{t[k]!r}; a signal must be finite.")
    return out


# ----------------------------------------------------------------------------
# the scenario
# ----------------------------------------------------------------------------

def _as_index(value, name: str) -> int:
    return check_count(value, name, "a 0-based channel index", low=0)


def _as_gain(value, name: str):
    """A float, or a tuple of floats for a per-channel value."""
    if isinstance(value, numbers.Real) or (isinstance(value, np.ndarray)
                                           and value.ndim == 0):
        return _finite(value, name)
    vec = as_real_vector(value, name, allow_empty=False)
    return tuple(float(x) for x in vec)


@dataclass(frozen=True)
class Fault:
    """An actuator or sensor fault.

    Parameters
    ----------
    location : {'actuator', 'sensor'}
        Where the fault acts: on a plant input (actuator) or on a
        measurement (sensor).
    channel : int
        The 0-based index of that input or output.
    signal : PiecewiseLinear or callable or float
        The fault signal ``f(t)``; a number is a constant fault.
    kind : {'additive', 'multiplicative'}, default 'additive'
        Additive: ``u_p = input_gain u_c + f`` (``y_m = output_gain y + f``);
        multiplicative: ``u_p = input_gain u_c (1 + f)`` (``y_m =
        output_gain y (1 + f)``).

    Examples
    --------
    The actuator fault of thesis 5.1, a ramp on input 1 from t = 100 to 200:

    >>> f = Fault('actuator', 0, ramp(100, 200))
    >>> f.kind, f.signal(150.0)
    ('additive', 0.5)
    """

    location: str
    channel: int
    signal: object
    kind: str = "additive"

    def __post_init__(self):
        check_choice(self.location, "location", _LOCATIONS, "where the fault acts")
        object.__setattr__(self, "channel", _as_index(self.channel, "channel"))
        object.__setattr__(self, "signal", _as_signal(self.signal, "signal"))
        check_choice(self.kind, "kind", _KINDS, "how the fault enters its channel")


@dataclass(frozen=True)
class Noise:
    """Band-limited measurement noise: white noise through a first-order low pass.

    Parameters
    ----------
    std : float or sequence of float
        The RMS of the noise on each sensor (one number for all, or one per
        measured output), >= 0.
    bandwidth : float
        The corner frequency of the low pass in rad/s (> 0).
    seed : int, default 0
        Seed of ``np.random.default_rng``: the same seed gives the same
        noise, and a longer run extends it.

    Examples
    --------
    >>> Noise(std=0.01, bandwidth=50.0, seed=3)
    Noise(std=0.01, bandwidth=50.0, seed=3)
    """

    std: object
    bandwidth: float
    seed: int = 0

    def __post_init__(self):
        std = _as_gain(self.std, "std")
        if np.any(np.asarray(std) < 0):
            raise ValueError(f"Parameter std should be >= 0 (an RMS value), "
                             f"but got {std!r}.")
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "bandwidth",
                           as_positive_float(self.bandwidth, "bandwidth"))
        if isinstance(self.seed, bool) or not isinstance(self.seed,
                                                         numbers.Integral) \
                or self.seed < 0:
            raise TypeError(f"Parameter seed should be a non-negative integer, "
                            f"but got {describe(self.seed)}.")
        object.__setattr__(self, "seed", int(self.seed))


@dataclass(frozen=True)
class Scenario:
    """What happens during a simulation: references, faults, perturbations, noise.

    Parameters
    ----------
    t_end : float
        Length of the run (s), > 0.
    dt : float
        Output sample period, ``0 < dt <= t_end``. The results are reported
        at ``0, dt, 2 dt, ..., t_end`` and at every breakpoint of the
        reference and fault signals in between (so that a step shows at its
        time).
    reference : tuple, default ()
        One signal per reference channel of the controller
        (:class:`PiecewiseLinear`, callable or number); ``()`` for zero
        references. A single signal is taken as a 1-tuple.
    faults : tuple of Fault, default ()
    input_gain : float or sequence of float, default 1.0
        Gain perturbation at the plant input (thesis 6.2.1: "an extra gain
        of 1.1 on the input"), one number or one per input.
    output_gain : float or sequence of float, default 1.0
        Sensor gain perturbation (thesis 6.2.3), one number or one per output.
    noise : Noise or None, default None
        Measurement noise added to ``y_m``.
    x0 : sequence of float or None, default None
        Initial plant state (zero by default); the controller starts at zero.

    Examples
    --------
    The article example of thesis 5.1 (Figures 23 and 24):

    >>> sc = Scenario(t_end=300, dt=0.5, reference=(0.0, step(10, -1.0)),
    ...               faults=(Fault('actuator', 0, ramp(100, 200)),))
    >>> sc.breakpoints
    (0.0, 10.0, 100.0, 200.0)
    """

    t_end: float
    dt: float
    reference: tuple = ()
    faults: tuple = ()
    input_gain: object = 1.0
    output_gain: object = 1.0
    noise: Noise | None = None
    x0: object = None

    def __post_init__(self):
        t_end = as_positive_float(self.t_end, "t_end")
        dt = as_positive_float(self.dt, "dt")
        if dt > t_end:
            raise ValueError(f"Parameter dt ({dt!r}) is larger than t_end "
                             f"({t_end!r}); choose 0 < dt <= t_end.")
        ref = self.reference
        if isinstance(ref, PiecewiseLinear) or callable(ref) or (
                isinstance(ref, numbers.Real) and not isinstance(ref, bool)):
            ref = (ref,)
        if not isinstance(ref, (tuple, list)):
            raise TypeError(f"Parameter reference should be a tuple of "
                            f"signals (one per reference channel), but got "
                            f"{describe(ref)}.")
        ref = tuple(_as_signal(s, f"reference[{k}]") for k, s in enumerate(ref))
        faults = self.faults
        if isinstance(faults, Fault):
            faults = (faults,)
        if not isinstance(faults, (tuple, list)):
            raise TypeError(f"Parameter faults should be a tuple of Fault, but "
                            f"got {describe(faults)}.")
        for k, f in enumerate(faults):
            if not isinstance(f, Fault):
                raise TypeError(f"Parameter faults[{k}] should be a Fault, but "
                                f"got {describe(f)}.")
        if self.noise is not None and not isinstance(self.noise, Noise):
            raise TypeError(f"Parameter noise should be a Noise or None, but "
                            f"got {describe(self.noise)}.")
        x0 = self.x0
        if x0 is not None:
            x0 = tuple(float(v) for v in as_real_vector(x0, "x0"))
        for name, val in (("t_end", t_end), ("dt", dt), ("reference", ref),
                          ("faults", tuple(faults)), ("x0", x0),
                          ("input_gain", _as_gain(self.input_gain,
                                                  "input_gain")),
                          ("output_gain", _as_gain(self.output_gain,
                                                   "output_gain"))):
            object.__setattr__(self, name, val)

    @property
    def breakpoints(self) -> tuple:
        """Breakpoints of the piecewise-linear references and faults in
        ``[0, t_end]``, with 0 (the times at which a run is split)."""
        pts = {0.0}
        for s in self.reference + tuple(f.signal for f in self.faults):
            if isinstance(s, PiecewiseLinear):
                pts.update(b for b in s.breakpoints if 0.0 <= b <= self.t_end)
        return tuple(sorted(pts))


@dataclass(frozen=True)
class NonlinearPlant:
    """A nonlinear plant ``x' = rhs(t, x, u)``, ``y = output(x)``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, u) -> dx/dt`` with ``x`` of shape ``(n_states,)`` and
        ``u`` of shape ``(n_u,)``.
    output : callable
        ``output(x) -> y`` of shape ``(n_y,)``; no direct feedthrough from u.
    n_states, n_u, n_y : int
        Numbers of states, inputs and outputs.
    jacobian : callable or None, default None
        ``jacobian(t, x, u) -> (df/dx, df/du)`` of shapes ``(n, n)`` and
        ``(n, n_u)``; central finite differences when None.
    name : str, default 'plant'

    Examples
    --------
    A pendulum-like plant (thesis 6.1) and its linearisation at the origin:

    >>> import numpy as np
    >>> def rhs(t, x, u):
    ...     return np.array([x[1], 9.0 * np.sin(x[0]) + 2.0 * u[0] * np.cos(x[0])])
    >>> P = NonlinearPlant(rhs, lambda x: x[:1], n_states=2, n_u=1, n_y=1)
    >>> lin = P.linearize()
    >>> np.round(lin.A, 6), np.round(lin.B, 6)
    (array([[0., 1.],
           [9., 0.]]), array([[0.],
           [2.]]))
    """

    rhs: Callable
    output: Callable
    n_states: int
    n_u: int
    n_y: int
    jacobian: Callable | None = None
    name: str = "plant"

    def __post_init__(self):
        for nm in ("rhs", "output"):
            if not callable(getattr(self, nm)):
                raise TypeError(f"Parameter {nm} should be a callable, but got "
                                f"{describe(getattr(self, nm))}.")
        if self.jacobian is not None and not callable(self.jacobian):
            raise TypeError(f"Parameter jacobian should be a callable or None, "
                            f"but got {describe(self.jacobian)}.")
        for nm in ("n_states", "n_u", "n_y"):
            v = getattr(self, nm)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral) \
                    or v < 1:
                raise ValueError(f"Parameter {nm} should be a positive "
                                 f"integer, but got {describe(v)}.")
            object.__setattr__(self, nm, int(v))

    def linearize(self, x=None, u=None, t=0.0) -> control.StateSpace:
        """The linearisation ``(df/dx, df/du, d output/dx, 0)`` at ``(x, u)``.

        Parameters
        ----------
        x, u : sequence of float or None
            The operating point (zero by default).
        t : float, default 0.0

        Returns
        -------
        control.StateSpace

        Examples
        --------
        >>> import numpy as np
        >>> P = NonlinearPlant(lambda t, x, u: -x + u, lambda x: 2 * x, 1, 1, 1)
        >>> lin = P.linearize()
        >>> float(lin.A[0, 0]), float(lin.C[0, 0])
        (-1.0, 2.0)
        """
        p = _PlantModel.from_nonlinear(self)
        x = np.zeros(p.n) if x is None else as_real_vector(x, "x")
        u = np.zeros(p.n_u) if u is None else as_real_vector(u, "u")
        if x.size != p.n or u.size != p.n_u:
            raise ValueError(f"Parameter x has {x.size} entries and u "
                             f"{u.size}, but the plant has {p.n} states and "
                             f"{p.n_u} inputs.")
        p.check(x)
        Fx, Fu = p.jac(float(t), x, u)
        return control.StateSpace(Fx, Fu, p.hx(x), np.zeros((p.n_y, p.n_u)))


@dataclass(frozen=True)
class SimResult:
    """The result of :func:`simulate`, one row per output time.

    Attributes
    ----------
    t : ndarray (N,)
    r : ndarray (N, n_r)
        References.
    f : ndarray (N, n_f)
        The fault signals as applied, one column per fault in scenario order.
    y : ndarray (N, n_y)
        True plant outputs.
    y_m : ndarray (N, n_y)
        Measured outputs ``output_gain * y + sensor faults + noise``.
    u : ndarray (N, n_u)
        The controller's control output ``u_c`` (before the gain
        perturbation and the actuator faults).
    a : ndarray (N, n_a)
        Alarm outputs.
    x : ndarray (N, n_states)
        Plant states.
    scenario : Scenario
    fault_locations : tuple
        ``(location, channel)`` of each column of ``f``.
    method : str
        The integration method used.

    Examples
    --------
    >>> import control
    >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -1]]), 1, 1, 1, 1)
    >>> res = simulate(control.ss(-1, 1, 1, 0), K, Scenario(2.0, 1.0, (1.0,)))
    >>> res.as_table()[0]
    ['t_s', 'r1', 'y1', 'u1', 'a1']
    """

    t: np.ndarray
    r: np.ndarray
    f: np.ndarray
    y: np.ndarray
    y_m: np.ndarray
    u: np.ndarray
    a: np.ndarray
    x: np.ndarray
    scenario: Scenario
    fault_locations: tuple
    method: str = ""

    def as_table(self, units=None):
        """Header and data: columns ``t_s, r1.., f1.., y1.., u1.., a1..``.

        Channels are numbered from 1. Time is always in seconds (``t_s``);
        the other columns carry their unit when ``units`` gives it.

        Parameters
        ----------
        units : dict, optional
            Signal kind (``'r'``, ``'f'``, ``'y'``, ``'u'``, ``'a'``) -> one
            unit per column, e.g. ``{'y': ['rad', 'rad']}`` (as
            :meth:`fourdof_edu.designs.Design.units` gives). A unit becomes
            a suffix: ``y1_rad``, ``u1_m_per_s2`` for ``'m/s^2'``; ``'1'``
            (dimensionless) and kinds not given add none.

        Returns
        -------
        header : list of str
        data : ndarray (N, 1 + n_r + n_f + n_y + n_u + n_a)

        Examples
        --------
        >>> import control
        >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -1]]), 1, 1, 1, 1)
        >>> res = simulate(control.ss(-1, 1, 1, 0), K, Scenario(2.0, 1.0))
        >>> header, data = res.as_table()
        >>> data.shape
        (3, 5)
        >>> res.as_table(units={'y': ['rad'], 'u': ['m/s^2']})[0]
        ['t_s', 'r1', 'y1_rad', 'u1_m_per_s2', 'a1']
        """
        units = {} if units is None else units
        if not isinstance(units, dict):
            raise TypeError(f"Parameter units should be a dict (signal kind -> "
                            f"units), but got {describe(units)}.")
        header = ["t_s"]
        blocks = [self.t[:, None]]
        for name in ("r", "f", "y", "u", "a"):
            arr = getattr(self, name)
            given = units.get(name)
            if given is not None and len(given) != arr.shape[1]:
                raise ValueError(
                    f"Parameter units[{name!r}] should give {arr.shape[1]} "
                    f"unit(s), one per column {name}1.., but gives {len(given)}.")
            header += [f"{name}{k + 1}{_unit_suffix(given[k] if given else '1')}"
                       for k in range(arr.shape[1])]
            blocks.append(arr)
        return header, np.hstack(blocks)

    def to_csv(self, path, units=None) -> Path:
        """Write :meth:`as_table` to a CSV file with a header line.

        Parameters
        ----------
        path : str or path-like
        units : dict, optional
            The column units, see :meth:`as_table`.

        Returns
        -------
        pathlib.Path

        Examples
        --------
        >>> import control, tempfile, os
        >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -1]]), 1, 1, 1, 1)
        >>> res = simulate(control.ss(-1, 1, 1, 0), K, Scenario(2.0, 1.0))
        >>> p = res.to_csv(os.path.join(tempfile.mkdtemp(), 'run.csv'))
        >>> p.read_text().splitlines()[0]
        't_s,r1,y1,u1,a1'
        """
        header, data = self.as_table(units)
        path = Path(path)
        np.savetxt(path, data, delimiter=",", header=",".join(header),
                   comments="", fmt="%.12g")
        return path


def _unit_suffix(unit: str) -> str:
    """``'m/s^2'`` -> ``'_m_per_s2'``: a column-name suffix; none for ``'1'``."""
    if unit in ("1", ""):
        return ""
    return "_" + unit.replace("/", "_per_").replace("^", "").replace(" ", "_")


# ----------------------------------------------------------------------------
# the plant and the controller seen by the integrators
# ----------------------------------------------------------------------------

def _fd_jacobian(fun, x: np.ndarray, n_out: int) -> np.ndarray:
    """Central finite differences of ``fun`` at ``x``."""
    J = np.empty((n_out, x.size))
    for i in range(x.size):
        h = np.cbrt(np.finfo(float).eps) * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        J[:, i] = (np.asarray(fun(xp), dtype=float)
                   - np.asarray(fun(xm), dtype=float)) / (2 * h)
    return J


class _PlantModel:
    """``x' = f(t, x, u)``, ``y = h0(x) + D u`` with Jacobians, for every path."""

    def __init__(self, n, n_u, n_y, f, h0, jac, hx, D, lin=None, name="plant"):
        self.n, self.n_u, self.n_y = n, n_u, n_y
        self.f, self.h0, self.jac, self.hx = f, h0, jac, hx
        self.D = D
        self.lin = lin            # (A, B, C, D) for a linear plant, else None
        self.name = name

    @classmethod
    def from_statespace(cls, G: control.StateSpace):
        A, B, C, D = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D))
        n = A.shape[0]
        A, B, C = A.reshape(n, n), B.reshape(n, D.shape[1]), C.reshape(D.shape[0], n)
        return cls(n, D.shape[1], D.shape[0],
                   f=lambda t, x, u: A @ x + B @ u, h0=lambda x: C @ x,
                   jac=lambda t, x, u: (A, B), hx=lambda x: C, D=D,
                   lin=(A, B, C, D), name="linear plant")

    @classmethod
    def from_nonlinear(cls, P: NonlinearPlant):
        n, nu, ny = P.n_states, P.n_u, P.n_y

        def f(t, x, u):
            return np.asarray(P.rhs(t, x, u), dtype=float)

        def h0(x):
            return np.asarray(P.output(x), dtype=float)

        if P.jacobian is not None:
            def jac(t, x, u):
                Fx, Fu = P.jacobian(t, x, u)
                return (np.asarray(Fx, dtype=float).reshape(n, n),
                        np.asarray(Fu, dtype=float).reshape(n, nu))
        else:
            def jac(t, x, u):
                Fx = _fd_jacobian(lambda xx: f(t, xx, u), x, n)
                Fu = _fd_jacobian(lambda uu: f(t, x, uu), u, n)
                return Fx, Fu

        return cls(n, nu, ny, f, h0, jac,
                   hx=lambda x: _fd_jacobian(h0, x, ny),
                   D=np.zeros((ny, nu)), name=P.name)

    def check(self, x0: np.ndarray):
        """Call the user's functions once and check what they return."""
        if self.lin is not None:
            return
        u0 = np.zeros(self.n_u)
        for what, fun, shape in (
                ("rhs(0, x0, 0)", lambda: self.f(0.0, x0, u0), (self.n,)),
                ("output(x0)", lambda: self.h0(x0), (self.n_y,))):
            try:
                out = fun()
            except Exception as err:
                raise TypeError(f"Parameter plant: calling its {what} failed "
                                f"({err!r}).") from None
            if out.shape != shape:
                raise ValueError(
                    f"Parameter plant: its {what} returned an array of shape "
                    f"{out.shape} but should return shape {shape} (n_states "
                    f"= {self.n}, n_y = {self.n_y}).")
            if not np.all(np.isfinite(out)):
                raise ValueError(f"Parameter plant: its {what} returned "
                                 "non-finite values.")
        try:
            self.jac(0.0, x0, u0)
        except Exception as err:
            raise ValueError(
                f"Parameter plant: its jacobian(0, x0, 0) failed ({err!r}); it "
                f"must return (df/dx, df/du) of shapes ({self.n}, {self.n}) "
                f"and ({self.n}, {self.n_u}).") from None


def _as_plant(plant) -> _PlantModel:
    if hasattr(plant, "plant") and not isinstance(
            plant, (control.StateSpace, control.TransferFunction,
                    NonlinearPlant)):
        plant = plant.plant
    if isinstance(plant, NonlinearPlant):
        return _PlantModel.from_nonlinear(plant)
    if isinstance(plant, (control.StateSpace, control.TransferFunction)):
        return _PlantModel.from_statespace(
            as_statespace(plant, "plant", allow_static=False))
    raise TypeError(
        f"Parameter plant should be a control.StateSpace, a NonlinearPlant or "
        f"a design with a .plant attribute, but got {describe(plant)}.")


@dataclass
class _Controller:
    """The partitioned controller ``[a; u_c] = K [r; y_m]``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    n_r: int
    n_a: int
    Ts: float | None            # None: continuous time

    def __post_init__(self):
        r, a = self.n_r, self.n_a
        self.n = self.A.shape[0]
        self.Br, self.By = self.B[:, :r], self.B[:, r:]
        self.Ca, self.Cu = self.C[:a], self.C[a:]
        self.Dar, self.Day = self.D[:a, :r], self.D[:a, r:]
        self.Dur, self.Duy = self.D[a:, :r], self.D[a:, r:]


def _as_controller(controller, plant: _PlantModel, n_r, n_a) -> _Controller:
    if isinstance(controller, FourDOF):
        K, sizes = controller.K, (controller.n_r, controller.n_y,
                                  controller.n_a, controller.n_u)
        for nm, given, v in (("n_r", n_r, sizes[0]), ("n_a", n_a, sizes[2])):
            if given is not None and given != v:
                raise ValueError(f"Parameter {nm} = {given} contradicts the "
                                 f"FourDOF controller's {nm} = {v}.")
        if sizes[1] != plant.n_y or sizes[3] != plant.n_u:
            raise ValueError(
                f"Parameter controller has n_y = {sizes[1]} measurements and "
                f"n_u = {sizes[3]} controls, but the plant has {plant.n_y} "
                f"outputs and {plant.n_u} inputs; they must match.")
        n_r, n_a = sizes[0], sizes[2]
    else:
        if not isinstance(controller, (control.StateSpace,
                                       control.TransferFunction)) \
                and hasattr(controller, "K"):
            controller = controller.K          # e.g. a synthesis result
        K = as_statespace(controller, "controller", allow_discrete=True)
        nr = K.ninputs - plant.n_y
        na = K.noutputs - plant.n_u
        if nr < 0 or na < 0:
            raise ValueError(
                f"Parameter controller has {K.ninputs} inputs and "
                f"{K.noutputs} outputs, but for a plant with {plant.n_u} "
                f"inputs and {plant.n_y} outputs it needs n_r + {plant.n_y} "
                f"inputs ([r; y_m]) and n_a + {plant.n_u} outputs ([a; u]).")
        for nm, given, v in (("n_r", n_r, nr), ("n_a", n_a, na)):
            if given is not None and given != v:
                raise ValueError(
                    f"Parameter {nm} = {given}, but the controller's "
                    f"{K.ninputs} inputs and {K.noutputs} outputs with the "
                    f"plant's {plant.n_y} outputs and {plant.n_u} inputs give "
                    f"{nm} = {v}.")
        n_r, n_a = nr, na
    Ts = None
    if not K.isctime(strict=False) or (K.nstates == 0 and K.dt not in (0, None)):
        if K.dt is True or not K.dt > 0:
            raise ValueError(
                "Parameter controller is a discrete-time system without a "
                f"sampling period (dt={K.dt}); build it with a numeric "
                "period, e.g. control.sample_system(K, Ts).")
        Ts = float(K.dt)
    n = K.nstates
    A = np.asarray(K.A, dtype=float).reshape(n, n)
    B = np.asarray(K.B, dtype=float).reshape(n, K.ninputs)
    C = np.asarray(K.C, dtype=float).reshape(K.noutputs, n)
    D = np.asarray(K.D, dtype=float).reshape(K.noutputs, K.ninputs)
    return _Controller(A, B, C, D, n_r, n_a, Ts)


# ----------------------------------------------------------------------------
# the exogenous signals w = [r; f; n]
# ----------------------------------------------------------------------------

class _Exogenous:
    """The exogenous vector ``w = [r; f; n]`` and where each part enters.

    ``Er w`` is the reference, ``Ea w`` (``Es w``) the additive actuator
    (sensor) part and ``Ma w`` (``Ms w``) the multiplicative one; the noise
    columns, if any, are last and enter through ``Es``.
    """

    def __init__(self, scenario: Scenario, n_r, n_u, n_y):
        sc = scenario
        ref = sc.reference if sc.reference else tuple(constant(0.0)
                                                      for _ in range(n_r))
        self.signals = list(ref) + [f.signal for f in sc.faults]
        self.names = ([f"scenario.reference[{k}]" for k in range(len(ref))]
                      + [f"scenario.faults[{k}].signal"
                         for k in range(len(sc.faults))])
        n_f = len(sc.faults)
        n_n = n_y if sc.noise is not None else 0
        self.n_r, self.n_f, self.n_n = n_r, n_f, n_n
        nw = n_r + n_f + n_n
        self.nw = nw
        self.Er = np.zeros((n_r, nw))
        self.Er[:, :n_r] = np.eye(n_r)
        self.Ea, self.Ma = np.zeros((n_u, nw)), np.zeros((n_u, nw))
        self.Es, self.Ms = np.zeros((n_y, nw)), np.zeros((n_y, nw))
        for k, f in enumerate(sc.faults):
            target = {("actuator", "additive"): self.Ea,
                      ("actuator", "multiplicative"): self.Ma,
                      ("sensor", "additive"): self.Es,
                      ("sensor", "multiplicative"): self.Ms}[(f.location,
                                                              f.kind)]
            target[f.channel, n_r + k] = 1.0
        if n_n:
            self.Es[:, n_r + n_f:] = np.eye(n_y)
        self.multiplicative = bool(self.Ma.any() or self.Ms.any())
        self.pl = np.array([isinstance(s, PiecewiseLinear)
                            for s in self.signals] + [False] * n_n, dtype=bool)
        self.noise_t = None              # noise sample times and values
        self.noise_v = None

    def set_noise(self, times: np.ndarray, values: np.ndarray):
        self.noise_t, self.noise_v = times, values
        self.Tn = times[1] - times[0] if times.size > 1 else 1.0

    def at(self, t: np.ndarray, side: str = "right") -> np.ndarray:
        """``w`` at the times ``t`` (left or right values), shape (N, nw)."""
        W = np.empty((t.size, self.nw))
        for k, (sig, name) in enumerate(zip(self.signals, self.names)):
            W[:, k] = _sample_signal(sig, t, side, name)
        if self.n_n:
            base = self.n_r + self.n_f
            for j in range(self.n_n):
                W[:, base + j] = np.interp(t, self.noise_t, self.noise_v[:, j])
        return W

    def on_segment(self, b0: float, b1: float) -> Callable:
        """``w(t)`` for ``b0 <= t <= b1``, where the piecewise-linear
        signals have no breakpoint: they are linear from their right value
        at ``b0`` to their left value at ``b1``."""
        w0 = self.at(np.array([b0]), "right")[0]
        w1 = self.at(np.array([b1]), "left")[0]
        pl = self.pl
        slope = np.where(pl, (w1 - w0) / (b1 - b0), 0.0)
        others = [(k, self.signals[k]) for k in range(len(self.signals))
                  if not pl[k]]
        base, n_n = self.n_r + self.n_f, self.n_n
        nt, nv, Tn = self.noise_t, self.noise_v, getattr(self, "Tn", 1.0)

        def w(t):
            out = w0 + slope * (t - b0)
            for k, sig in others:
                out[k] = float(sig(t))
            if n_n:
                # noise samples are equally spaced: interpolate directly
                i = min(max(int((t - nt[0]) / Tn), 0), nt.size - 2)
                s = (t - nt[i]) / (nt[i + 1] - nt[i])
                out[base:] = nv[i] + s * (nv[i + 1] - nv[i])
            return out

        return w


def _noise_samples(noise: Noise, t_end: float, dt: float, n_y: int):
    """Exact samples of the first-order filtered white noise (see module doc)."""
    std = np.broadcast_to(np.asarray(noise.std, dtype=float), (n_y,)) \
        if np.ndim(noise.std) == 0 else np.asarray(noise.std, dtype=float)
    if std.size != n_y:
        raise ValueError(
            f"Parameter scenario.noise.std has {std.size} entries but the "
            f"plant has {n_y} outputs; give one RMS value per sensor or one "
            "number for all.")
    wb = noise.bandwidth
    m = max(1, math.ceil(dt * wb / _NOISE_STEP - 1e-9))
    Tn = dt / m
    K = math.ceil(t_end / Tn - 1e-9)
    if K + 1 > _MAX_NOISE_SAMPLES:
        raise ValueError(
            f"Parameter scenario.noise.bandwidth = {wb!r} rad/s needs "
            f"{K + 1} noise samples over t_end = {t_end!r} s (spacing "
            f"{Tn:.3g} s <= {_NOISE_STEP}/bandwidth), more than "
            f"{_MAX_NOISE_SAMPLES}; lower the bandwidth or shorten the run.")
    times = np.arange(K + 1) * Tn
    rng = np.random.default_rng(noise.seed)
    e = rng.standard_normal((K + 1, n_y))
    phi = math.exp(-wb * Tn)
    vals = np.empty_like(e)
    vals[0] = e[0]                               # stationary start
    if K:
        vals[1:] = scipy.signal.lfilter([math.sqrt(1 - phi * phi)], [1.0, -phi],
                                        e[1:], axis=0, zi=phi * e[:1])[0]
    return times, vals * std


# ----------------------------------------------------------------------------
# time grids
# ----------------------------------------------------------------------------

def _union(groups, tol: float):
    """Merge sorted time sets whose members closer than ``tol`` coincide.

    ``groups`` is a list of ``(times, priority)``; a merged time takes the
    value of its highest-priority member (breakpoints are exact, grids are
    not). Returns the merged times and, per group, the index of each member.
    """
    ts = np.concatenate([np.asarray(g, dtype=float) for g, _ in groups])
    pr = np.concatenate([np.full(len(g), p, dtype=float) for g, p in groups])
    order = np.argsort(ts, kind="stable")
    tsort = ts[order]
    new = np.concatenate([[True], np.diff(tsort) > tol])
    cid = np.cumsum(new) - 1
    ncl = int(cid[-1]) + 1
    # representative: the highest priority, then the smallest time
    rep_order = np.lexsort((tsort, -pr[order], cid))
    first = np.concatenate([[True], np.diff(cid[rep_order]) > 0])
    merged = np.empty(ncl)
    merged[cid[rep_order][first]] = tsort[rep_order][first]
    where = np.empty(ts.size, dtype=int)
    where[order] = cid
    out, start = [], 0
    for g, _ in groups:
        out.append(where[start:start + len(g)])
        start += len(g)
    return merged, out


def _output_times(sc: Scenario, tol: float) -> np.ndarray:
    """``0, dt, ..., t_end`` and the signals' breakpoints in between."""
    N = int(math.floor(sc.t_end / sc.dt + 1e-9))
    grid = np.arange(N + 1) * sc.dt
    if grid[-1] > sc.t_end:
        grid[-1] = sc.t_end
    elif sc.t_end - grid[-1] > _MERGE_TOL * sc.dt:
        grid = np.append(grid, sc.t_end)
    return _union([(grid, 1.0), (np.array(sc.breakpoints), 2.0)], tol)[0]


# ----------------------------------------------------------------------------
# the loop algebra (the same formulas in every path)
# ----------------------------------------------------------------------------

class _NotWellPosed(WellPosednessError):
    """The algebraic loop through the feedthroughs has no unique solution."""


def _require_well_posed(Duy: np.ndarray, DG: np.ndarray, where: str) -> None:
    """The package's one well-posedness test on ``I - D_K22 DG`` (``DG`` the
    plant's feedthrough with the input and output gains), in its own words
    plus which feedthroughs form the loop."""
    try:
        check_well_posed(Duy, DG, f"simulate{where}")
    except WellPosednessError as err:
        raise _NotWellPosed(
            f"{err} The loop runs through the feedthrough of the plant "
            "(parameter plant, its D matrix, times input_gain and output_gain) "
            "and of the controller (parameter controller, its D from y to u)."
        ) from None


def _loop_matrices(plant: _PlantModel, K: _Controller, gi, go,
                   ex: _Exogenous):
    """The linear loop ``z' = A_cl z + B_cl w`` with ``z = [x; x_K]`` and the
    outputs ``[y; y_m; u_c; a] = C_out z + D_out w`` (a linear plant).

    Every signal is written as a row block acting on ``[x; x_K; w]``.
    """
    A, B, C, D = plant.lin
    n, nk, nw = plant.n, K.n, ex.nw
    Gi, Go = np.diag(gi), np.diag(go)
    _require_well_posed(K.Duy, Go @ D @ Gi, "")
    M = np.eye(plant.n_u) - K.Duy @ Go @ D @ Gi

    def row(x=None, k=None, w=None, rows=None):
        out = np.zeros((rows, n + nk + nw))
        if x is not None:
            out[:, :n] = x
        if k is not None:
            out[:, n:n + nk] = k
        if w is not None:
            out[:, n + nk:] = w
        return out

    nu, ny = plant.n_u, plant.n_y
    # u_c solves M u_c = Duy Go (C x + D Ea w) + Cu x_K + (Dur Er + Duy Es) w
    Lu = np.linalg.solve(M, row(K.Duy @ Go @ C, K.Cu,
                                K.Dur @ ex.Er + K.Duy @ (Go @ D @ ex.Ea + ex.Es),
                                rows=nu))
    Lup = Gi @ Lu + row(w=ex.Ea, rows=nu)
    Ly = row(x=C, rows=ny) + D @ Lup
    Lym = Go @ Ly + row(w=ex.Es, rows=ny)
    Lr = row(w=ex.Er, rows=K.n_r)
    La = row(k=K.Ca, rows=K.n_a) + K.Dar @ Lr + K.Day @ Lym
    Ldx = row(x=A, rows=n) + B @ Lup
    Ldk = row(k=K.A, rows=nk) + K.Br @ Lr + K.By @ Lym
    L = np.vstack([Ldx, Ldk])
    O = np.vstack([Ly, Lym, Lu, La])
    return L[:, :n + nk], L[:, n + nk:], O[:, :n + nk], O[:, n + nk:]


class _Loop:
    """The loop at one instant, for the stiff and the sampled paths.

    The exogenous vector enters through its *parts* ``(r, f_a, f_s, g_i,
    g_o)``: the reference, the additive actuator and sensor signals and the
    effective input and output gains (perturbation times ``1 + f`` of the
    multiplicative faults).
    """

    def __init__(self, plant: _PlantModel, K: _Controller, ex: _Exogenous,
                 gi, go):
        self.p, self.K, self.ex = plant, K, ex
        self.gi0, self.go0 = gi, go
        self.has_d = bool(np.any(plant.D))
        # an algebraic loop only when both feedthroughs are nonzero
        self.d_loop = self.has_d and bool(np.any(K.Duy))

    def parts(self, W):
        """The parts of ``w`` (one vector or a stack of rows)."""
        ex = self.ex
        gi, go = self.gi0, self.go0
        if ex.multiplicative:
            gi = gi * (1.0 + W @ ex.Ma.T)
            go = go * (1.0 + W @ ex.Ms.T)
        elif np.ndim(W) == 2:
            gi = np.broadcast_to(gi, (W.shape[0], gi.size))
            go = np.broadcast_to(go, (W.shape[0], go.size))
        return W @ ex.Er.T, W @ ex.Ea.T, W @ ex.Es.T, gi, go

    def signals(self, t, x, xk, r, fa, fs, gi, go):
        """``u_c, u_p, y, y_m, a`` and the loop matrix ``M`` (or None)."""
        p, K = self.p, self.K
        y0 = p.h0(x)
        yf = y0 + p.D @ fa if self.has_d else y0
        rhs = K.Cu @ xk + K.Dur @ r + K.Duy @ (go * yf + fs)
        M = None
        if self.d_loop:
            DG = go[:, None] * p.D * gi[None, :]
            _require_well_posed(K.Duy, DG, f" at t = {t!r}")
            M = np.eye(p.n_u) - K.Duy @ DG
            uc = np.linalg.solve(M, rhs)
        else:
            uc = rhs
        up = gi * uc + fa
        y = y0 + p.D @ up if self.has_d else y0
        ym = go * y + fs
        a = K.Ca @ xk + K.Dar @ r + K.Day @ ym
        return uc, up, y, ym, a, M

    def controller_next(self, xk, r, ym):
        """``x_K'`` (continuous) or ``x_K[k+1]`` (sampled)."""
        K = self.K
        return K.A @ xk + K.Br @ r + K.By @ ym

    def jacobian(self, t, x, xk, parts):
        """d z' / d z of the whole loop (``z = [x; x_K]``)."""
        p, K = self.p, self.K
        gi, go = parts[3], parts[4]
        uc, up, y, ym, a, M = self.signals(t, x, xk, *parts)
        Fx, Fu = p.jac(t, x, up)
        H = p.hx(x)
        Ux = K.Duy @ (go[:, None] * H)
        Uk = K.Cu
        if M is not None:
            Ux, Uk = np.linalg.solve(M, Ux), np.linalg.solve(M, Uk)
        Upx, Upk = gi[:, None] * Ux, gi[:, None] * Uk
        Ymx = go[:, None] * (H + p.D @ Upx)
        Ymk = go[:, None] * (p.D @ Upk)
        return np.block([[Fx + Fu @ Upx, Fu @ Upk],
                         [K.By @ Ymx, K.A + K.By @ Ymk]])


# ----------------------------------------------------------------------------
# stability check (a warning, not an error)
# ----------------------------------------------------------------------------

def _check_well_posed_along(loop: _Loop, sc: Scenario):
    """With multiplicative faults the loop matrix ``M(t) = I - D_K22 g_o(t)
    D g_i(t)`` changes along the run. Between breakpoints the gains are
    linear in t, so ``det M`` is a polynomial of low degree: a sign change
    or a zero on 64 points per piece shows that the loop becomes singular.
    """
    if not (loop.d_loop and loop.ex.multiplicative):
        return
    bps = np.array(sc.breakpoints + (sc.t_end,))
    bps = np.unique(bps[bps <= sc.t_end])
    for b0, b1 in zip(bps[:-1], bps[1:]):
        ts = np.linspace(b0, b1, 65)
        W = np.vstack([loop.ex.at(ts[:-1], "right"),
                       loop.ex.at(ts[-1:], "left")])
        _r, _fa, _fs, gi, go = loop.parts(W)
        D, Duy = loop.p.D, loop.K.Duy
        DG = go[:, :, None] * D[None] * gi[:, None, :]          # (65, ny, nu)
        det = np.linalg.det(np.eye(D.shape[1]) - Duy[None] @ DG)
        # a sign change of det M between two samples: M was singular there
        crossed = np.flatnonzero(np.sign(det) != np.sign(det[0]))
        for j in range(crossed[0] if crossed.size else ts.size):
            _require_well_posed(Duy, DG[j], f" at t = {ts[j]:.6g}")
        if crossed.size:
            j = int(crossed[0])
            raise _NotWellPosed(
                f"simulate at t = {ts[j - 1]:.6g} to {ts[j]:.6g}: the "
                "interconnection is not well posed: det(I - D_K22 * "
                "output_gain * D * input_gain) changes sign between these "
                "times, so the loop matrix is singular in between and the loop "
                "equations have no unique solution there. The loop runs "
                "through the feedthrough of the plant (parameter plant, its D "
                "matrix, times input_gain and output_gain) and of the "
                "controller (parameter controller, its D from y to u); make "
                "one of them strictly proper.")


def _warn_if_unstable(plant: _PlantModel, K: _Controller, gi, go, x0):
    """Warn when the loop is unstable with the scenario's gain perturbations.

    A nonlinear plant is linearised at ``x0`` or, failing that, at the
    origin, if one of them is an equilibrium with ``u = 0`` (else nothing is
    checked). A sampled loop is checked in discrete time, with the plant
    ZOH-discretised at the controller's period.
    """
    if plant.lin is not None:
        Fx, Fu, H, D = plant.lin
    else:
        u0 = np.zeros(plant.n_u)
        for xe in (x0, np.zeros(plant.n)):
            if np.linalg.norm(plant.f(0.0, xe, u0)) <= 1e-9 * (
                    1 + np.linalg.norm(xe)):
                Fx, Fu = plant.jac(0.0, xe, u0)
                H, D = plant.hx(xe), plant.D
                break
        else:
            return
    n, nu = plant.n, plant.n_u
    if K.Ts is not None:
        # x[k+1] = Ad x[k] + Bd u_p[k] (ZOH); the loop algebra is unchanged
        E = scipy.linalg.expm(np.block([[Fx, Fu], [np.zeros((nu, n + nu))]])
                              * K.Ts)
        Fx, Fu = E[:n, :n], E[:n, n:]
    Gi, Go = np.diag(gi), np.diag(go)
    _require_well_posed(K.Duy, Go @ D @ Gi, "")
    M = np.eye(nu) - K.Duy @ Go @ D @ Gi
    Ux = np.linalg.solve(M, K.Duy @ Go @ H)
    Uk = np.linalg.solve(M, K.Cu)
    Acl = np.block([[Fx + Fu @ Gi @ Ux, Fu @ Gi @ Uk],
                    [K.By @ Go @ (H + D @ Gi @ Ux), K.A + K.By @ Go @ D @ Gi @ Uk]])
    bad = unstable_poles(Acl, dt=K.Ts)
    what = "poles" if K.Ts is None else "poles (discrete time, |z| >= 1)"
    if bad.size:
        where = ("" if plant.lin is not None
                 else " (linearised at an equilibrium with u = 0)")
        warnings.warn(
            f"The closed loop{where} is unstable with this scenario's "
            f"input_gain and output_gain: its unstable {what} are "
            f"[{format_poles(bad)}]. The simulation runs anyway; expect "
            "growing signals (and check the controller if this is not on "
            "purpose).", UnstableLoopWarning, stacklevel=3)


# ----------------------------------------------------------------------------
# path 1: linear plant, continuous controller, exact first-order hold
# ----------------------------------------------------------------------------

def _foh_matrices(A: np.ndarray, B: np.ndarray, h: float):
    """``Phi, G0, G1`` of ``z(h) = Phi z(0) + G0 w(0) + G1 w(h)`` for ``w``
    linear on ``[0, h]`` (one augmented matrix exponential)."""
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * h
    M[:n, n:n + m] = B * h
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi, F1, F2 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    return Phi, F1 - F2, F2


def _step_groups(h: np.ndarray, tol: float):
    """Group the step lengths that differ by less than ``tol`` (rounding of
    the grid ``k * dt``): a list of (mean length, indices). The mean keeps
    the total length of each group, so no time drift builds up."""
    if h.size == 0:
        return []
    order = np.argsort(h, kind="stable")
    hs = h[order]
    cid = np.cumsum(np.concatenate([[0], np.diff(hs) > tol]))
    return [(float(hs[cid == g].mean()), np.sort(order[cid == g]))
            for g in range(int(cid[-1]) + 1)]


def _propagate_run(Phi: np.ndarray, z0: np.ndarray, V: np.ndarray):
    """The states after each step of ``z_{k+1} = Phi z_k + V_k``.

    A long run is cut into about sqrt(L) blocks of about sqrt(L) steps
    (lifting): the forced response of every block from a zero start is
    stepped for all blocks at once, then the block starts are chained, then
    the free response ``Phi^j z_start`` is added. That is the same
    arithmetic as stepping one by one, in about 3 sqrt(L) vectorised steps
    instead of L Python steps.
    """
    L, n = V.shape
    if L < 64:
        out = np.empty((L, n))
        z = z0
        for k in range(L):
            z = Phi @ z + V[k]
            out[k] = z
        return out
    b = math.isqrt(L - 1) + 1
    nb = -(-L // b)
    Vb = np.zeros((nb * b, n))
    Vb[:L] = V
    Vb = Vb.reshape(nb, b, n)
    PT = Phi.T
    S = np.empty((nb, b, n))
    s = np.zeros((nb, n))
    for j in range(b):                    # forced responses, all blocks
        s = s @ PT + Vb[:, j]
        S[:, j] = s
    Phib = np.linalg.matrix_power(Phi, b)
    starts = np.empty((nb, n))
    z = z0
    for i in range(nb):                   # chain the block starts
        starts[i] = z
        z = Phib @ z + S[i, b - 1]
    q = starts
    for j in range(b):                    # add the free responses
        q = q @ PT
        S[:, j] += q
    return S.reshape(nb * b, n)[:L]


def _propagate(z0, Phis, which, V):
    """``z_{k+1} = Phis[which[k]] z_k + V_k``: all states, shape (L + 1, n)."""
    L, n = V.shape
    Z = np.empty((L + 1, n))
    Z[0] = z0
    if L == 0:
        return Z
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(which)) + 1, [L]])
    z = z0
    with np.errstate(over="ignore", invalid="ignore"):
        for c0, c1 in zip(cuts[:-1], cuts[1:]):      # runs of equal steps
            Z[c0 + 1:c1 + 1] = _propagate_run(Phis[which[c0]], z, V[c0:c1])
            z = Z[c1]
    return Z


def _run_foh(plant, K, ex, gi, go, x0, sc, out_t, tol):
    Acl, Bcl, Cout, Dout = _loop_matrices(plant, K, gi, go, ex)
    groups = [(out_t, 2.0)]
    if ex.n_n:
        groups.append((ex.noise_t[ex.noise_t <= sc.t_end + tol], 0.0))
    knots, (out_idx, *_rest) = _union(groups, tol)
    knots = knots[knots <= knots[out_idx[-1]]]
    h = np.diff(knots)
    grp = _step_groups(h, 64 * np.finfo(float).eps * max(sc.t_end, 1.0))
    which = np.empty(h.size, dtype=int)
    mats = []
    for g, (hg, idx) in enumerate(grp):
        mats.append(_foh_matrices(Acl, Bcl, hg))
        which[idx] = g
    Phis = [m[0] for m in mats]
    nz = Acl.shape[0]
    z = np.concatenate([x0, np.zeros(K.n)])
    Z = np.empty((out_idx.size, nz))
    Z[0] = z                              # out_idx[0] == 0: t = 0
    # the recursion in chunks, so that a noisy run needs bounded memory
    for c0 in range(0, h.size, _CHUNK):
        c1 = min(c0 + _CHUNK, h.size)
        tk = knots[c0:c1 + 1]
        WR, WL = ex.at(tk[:-1], "right"), ex.at(tk[1:], "left")
        wc = which[c0:c1]
        V = np.empty((c1 - c0, nz))
        for g, (_Phi, G0, G1) in enumerate(mats):
            sel = np.flatnonzero(wc == g)
            if sel.size:
                V[sel] = WR[sel] @ G0.T + WL[sel] @ G1.T
        Zc = _propagate(z, Phis, wc, V)
        keep = (out_idx > c0) & (out_idx <= c1)
        Z[keep] = Zc[out_idx[keep] - c0]
        z = Zc[-1]
    t = knots[out_idx]
    W = ex.at(t, "right")
    with np.errstate(over="ignore", invalid="ignore"):
        O = Z @ Cout.T + W @ Dout.T
    ny, nu = plant.n_y, plant.n_u
    y, ym = O[:, :ny], O[:, ny:2 * ny]
    uc, a = O[:, 2 * ny:2 * ny + nu], O[:, 2 * ny + nu:]
    return t, W, y, ym, uc, a, Z[:, :plant.n]


# ----------------------------------------------------------------------------
# path 2: stiff integrator on the whole loop
# ----------------------------------------------------------------------------

def _run_stiff(plant, K, ex, gi, go, x0, sc, out_t, tol, method, rtol, atol):
    loop = _Loop(plant, K, ex, gi, go)
    n, nk = plant.n, K.n
    bps = np.array(sc.breakpoints + (sc.t_end,))
    bnds, (out_idx, b_idx) = _union([(out_t, 2.0), (bps, 2.0)], tol)
    t_out = bnds[out_idx]
    seg = np.unique(bnds[b_idx])
    seg = seg[seg <= t_out[-1]]
    if seg[-1] < t_out[-1]:
        seg = np.append(seg, t_out[-1])
    N = t_out.size
    Z = np.empty((N, n + nk))
    ny, nu = plant.n_y, plant.n_u
    sig = dict(y=np.empty((N, ny)), ym=np.empty((N, ny)),
               uc=np.empty((N, nu)), a=np.empty((N, K.n_a)))
    W = np.empty((N, ex.nw))
    z = np.concatenate([x0, np.zeros(nk)])
    for i in range(seg.size - 1):
        b0, b1 = seg[i], seg[i + 1]
        w = ex.on_segment(b0, b1)
        last = i == seg.size - 2
        sel = np.flatnonzero((t_out >= b0) & ((t_out < b1) | last))

        def fun(t, zz, w=w):
            x, xk = zz[:n], zz[n:]
            parts = loop.parts(w(t))
            uc, up, y, ym, a, _M = loop.signals(t, x, xk, *parts)
            return np.concatenate([plant.f(t, x, up),
                                   loop.controller_next(xk, parts[0], ym)])

        def jac(t, zz, w=w):
            return loop.jacobian(t, zz[:n], zz[n:], loop.parts(w(t)))

        t_eval = np.append(t_out[sel], b1) if (sel.size == 0
                                               or t_out[sel[-1]] < b1) \
            else t_out[sel]
        t_eval = np.clip(t_eval, b0, b1)
        sol = _solve_ivp(fun, b0, b1, z, method, t_eval=t_eval, jac=jac,
                         rtol=rtol, atol=atol)
        z = sol.y[:, -1]
        for j, k in enumerate(sel):
            zz = sol.y[:, j]
            wt = w(t_out[k])
            uc, up, y, ym, a, _M = loop.signals(t_out[k], zz[:n], zz[n:],
                                                *loop.parts(wt))
            Z[k], W[k] = zz, wt
            sig["y"][k], sig["ym"][k], sig["uc"][k], sig["a"][k] = y, ym, uc, a
    return t_out, W, sig["y"], sig["ym"], sig["uc"], sig["a"], Z[:, :n]


def _solve_ivp(fun, t0, t1, z, method, **kw):
    """``solve_ivp`` whose failures (also an overflow inside the solver)
    become a SimulationError that says where."""
    # LSODA, unlike Radau, creeps on towards a finite escape time with ever
    # smaller steps: stop it once the states are beyond any physical size.
    bound = _ESCAPE * (1.0 + float(np.max(np.abs(z), initial=0.0)))

    def escape(t, zz):
        return bound - float(np.max(np.abs(zz), initial=0.0))
    escape.terminal = True
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            sol = scipy.integrate.solve_ivp(fun, (t0, t1), z, method=method,
                                            events=escape, **kw)
        ok, message = sol.success, sol.message
        if ok and sol.status == 1:
            ok, message = False, (f"the states grew beyond {bound:.3g} at "
                                  f"t = {float(sol.t_events[0][0]):.9g}.")
    except _NotWellPosed:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        sol, ok, message = None, False, repr(err)
    if not ok:
        raise SimulationError(
            f"The {method} solver failed between t = {float(t0):.9g} and "
            f"{float(t1):.9g}: "
            f"{message} The loop may be unstable (see the "
            "UnstableLoopWarning), or its poles too far apart for these "
            "tolerances; try method='BDF' or 'LSODA', or looser rtol/atol.")
    return sol


def _spectral_radius(plant: _PlantModel, x0) -> float:
    """The spectral radius of the plant's linearisation at x0 (u = 0): the
    fixed-step methods keep ``h * rho <= _RK4_STEP``."""
    Fx, _ = plant.jac(0.0, x0, np.zeros(plant.n_u))
    return float(np.abs(np.linalg.eigvals(Fx)).max()) if Fx.size else 0.0


def _phi_functions(L: np.ndarray, h: float):
    """``exp(L h), phi_1, phi_2, phi_3`` at ``L h`` and ``exp(L h/2),
    phi_1(L h/2)``: the first block row of the exponential of
    ``[[L h, I, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]]``."""
    n = L.shape[0]
    I = np.eye(n)
    M = np.zeros((4 * n, 4 * n))
    M[:n, :n] = L * h
    for k in range(3):
        M[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] = I
    E = scipy.linalg.expm(M)[:n]
    E0, P1, P2, P3 = (E[:, k * n:(k + 1) * n] for k in range(4))
    M2 = np.zeros((2 * n, 2 * n))
    M2[:n, :n] = L * (h / 2)
    M2[:n, n:] = I
    E2 = scipy.linalg.expm(M2)[:n]
    return E0, P1 - 3 * P2 + 4 * P3, P2 - 2 * P3, 4 * P3 - P2, E2[:, :n], \
        E2[:, n:]


def _run_etd(plant, K, ex, gi, go, x0, sc, out_t, tol):
    """Continuous loop with noise: exponential Runge-Kutta (ETDRK4).

    ``z' = L z + N(t, z)`` with ``L`` the loop's Jacobian at the start of
    each piece between breakpoints: the stiff linear part (the controller,
    the linear plant) is integrated exactly by the phi-functions of ``L h``,
    the remainder ``N`` (the plant's nonlinearity, the change of the gains
    along a ramp, the inputs) to fourth order. Each step spans at most one
    noise sample interval, where every piecewise-linear input is linear, and
    ``h`` times the spectral radius of the plant and of ``J - L`` at the end
    of the piece stays below ``_ETD_STEP``.
    """
    loop = _Loop(plant, K, ex, gi, go)
    n, nk = plant.n, K.n
    groups = [(out_t, 2.0)]
    if ex.n_n:
        groups.append((ex.noise_t[ex.noise_t <= out_t[-1] + tol], 0.0))
    knots, (out_idx, *_n) = _union(groups, tol)
    knots = knots[knots <= knots[out_idx[-1]]]
    WR, WL = ex.at(knots, "right"), ex.at(knots, "left")
    z = np.concatenate([x0, np.zeros(nk)])
    rho_plant = _spectral_radius(plant, x0)
    bps = np.array(sc.breakpoints)
    piece = np.searchsorted(bps, knots[:-1] + tol, side="right") - 1
    calls = [(k, sig) for k, sig in enumerate(ex.signals) if not ex.pl[k]]
    f = plant.f

    def N(t, zz, w):
        parts = loop.parts(w)
        uc, up, y, ym, a, _M = loop.signals(t, zz[:n], zz[n:], *parts)
        dz = np.concatenate([f(t, zz[:n], up),
                             loop.controller_next(zz[n:], parts[0], ym)])
        return dz - L @ zz

    def w_at(j, s, t):
        """w inside the interval j, a fraction s of the way."""
        w = WR[j] + (WL[j + 1] - WR[j]) * s
        for k, sig in calls:
            w[k] = float(sig(t))
        return w

    h = np.diff(knots)
    Z = np.full((out_idx.size, n + nk), np.nan)   # NaN if the run blows up
    is_out = np.full(knots.size, -1)
    is_out[out_idx] = np.arange(out_idx.size)
    Z[0] = z
    with np.errstate(over="ignore", invalid="ignore"):
        for j in range(h.size):
            t0, hj = knots[j], h[j]
            if j == 0 or piece[j] != piece[j - 1]:
                if not np.all(np.isfinite(z)):
                    break                     # reported by simulate()
                # a new piece: linearise here, and see how far the loop
                # drifts from that by the end of the piece
                last = np.searchsorted(piece, piece[j], side="right")
                L = loop.jacobian(t0, z[:n], z[n:], loop.parts(WR[j]))
                J1 = loop.jacobian(knots[last], z[:n], z[n:],
                                   loop.parts(WL[last]))
                rho_n = float(np.abs(np.linalg.eigvals(J1 - L)).max()) \
                    if L.size else 0.0
                rho = max(rho_plant, rho_n)
                phis = {}
            m = max(1, math.ceil(hj * rho / _ETD_STEP - 1e-9))
            hs = hj / m
            key = round(hs / (64 * np.finfo(float).eps * max(sc.t_end, 1)))
            if key not in phis:
                phis[key] = _phi_functions(L, hs)
            E, F1, F2, F3, E2, P12 = phis[key]
            for i in range(m):
                ta = t0 + i * hs
                sa, sm, sb = i / m, (i + 0.5) / m, (i + 1) / m
                wa, wm, wb = w_at(j, sa, ta), w_at(j, sm, ta + hs / 2), \
                    w_at(j, sb, ta + hs)
                Nu = N(ta, z, wa)
                Ez = E2 @ z
                a_ = Ez + (hs / 2) * (P12 @ Nu)
                Na = N(ta + hs / 2, a_, wm)
                b_ = Ez + (hs / 2) * (P12 @ Na)
                Nb = N(ta + hs / 2, b_, wm)
                c_ = E2 @ a_ + (hs / 2) * (P12 @ (2 * Nb - Nu))
                Nc = N(ta + hs, c_, wb)
                z = E @ z + hs * (F1 @ Nu + 2 * (F2 @ (Na + Nb)) + F3 @ Nc)
            if is_out[j + 1] >= 0:
                Z[is_out[j + 1]] = z
    t = knots[out_idx]
    W = WR[out_idx]
    sig = [np.empty((t.size, d)) for d in (plant.n_y, plant.n_y, plant.n_u,
                                           K.n_a)]
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(t.size):
            uc, up, y, ym, a, _M = loop.signals(t[k], Z[k, :n], Z[k, n:],
                                                *loop.parts(W[k]))
            for arr, v in zip(sig, (y, ym, uc, a)):
                arr[k] = v
    return (t, W, *sig, Z[:, :n])


# ----------------------------------------------------------------------------
# path 3: sampled controller, zero-order hold
# ----------------------------------------------------------------------------

def _run_sampled(plant, K, ex, gi, go, x0, sc, out_t, tol, method, rtol, atol):
    loop = _Loop(plant, K, ex, gi, go)
    Ts = K.Ts
    n_s = int(math.floor(sc.t_end / Ts + 1e-9))
    inst = np.arange(n_s + 1) * Ts
    knots, (out_idx, inst_idx) = _union([(out_t, 2.0), (inst, 1.0)], tol)
    knots = knots[knots <= knots[out_idx[-1]]]
    is_out = np.zeros(knots.size, dtype=bool)
    is_out[out_idx] = True
    is_inst = np.zeros(knots.size, dtype=bool)
    is_inst[inst_idx[inst_idx < knots.size]] = True
    WR, WL = ex.at(knots, "right"), ex.at(knots, "left")
    R, FA, FS, GI, GO = loop.parts(WR)
    _r, FAL, _s, GIL, _o = loop.parts(WL)
    n, nu = plant.n, plant.n_u
    N = out_idx.size
    X, UC, A_out = np.empty((N, n)), np.empty((N, nu)), np.empty((N, K.n_a))
    h = np.diff(knots)
    if method == "foh":
        grp = _step_groups(h, 64 * np.finfo(float).eps * max(sc.t_end, 1.0))
        which = np.empty(h.size, dtype=int)
        mats = []
        for g, (hg, idx) in enumerate(grp):
            mats.append(_foh_matrices(plant.lin[0], plant.lin[1], hg))
            which[idx] = g
    elif method == "rk4":
        rho = _spectral_radius(plant, x0)
    x = x0.copy()
    xk = np.zeros(K.n)
    uc = np.zeros(nu)
    a = np.zeros(K.n_a)
    pos = 0
    f = plant.f
    with np.errstate(over="ignore", invalid="ignore"):
        for j in range(knots.size):
            t = knots[j]
            if is_inst[j]:
                # the controller samples r and y_m, outputs [a; u_c], updates
                uc, _up, _y, ym, a, _M = loop.signals(
                    t, x, xk, R[j], FA[j], FS[j], GI[j], GO[j])
                xk = loop.controller_next(xk, R[j], ym)
            if is_out[j]:
                X[pos], UC[pos], A_out[pos] = x, uc, a
                pos += 1
            if j == knots.size - 1:
                break
            # the plant input is linear on [t_j, t_{j+1}] (u_c is held)
            up0 = GI[j] * uc + FA[j]
            up1 = GIL[j + 1] * uc + FAL[j + 1]
            hj = h[j]
            if method == "foh":
                Phi, G0, G1 = mats[which[j]]
                x = Phi @ x + G0 @ up0 + G1 @ up1
            elif method == "rk4":
                m = max(1, math.ceil(hj * rho / _RK4_STEP - 1e-9))
                hs = hj / m
                du = (up1 - up0) / hj
                for s in range(m):
                    ts = t + s * hs
                    ua = up0 + du * (s * hs)
                    um = ua + du * (0.5 * hs)
                    ub = ua + du * hs
                    k1 = f(ts, x, ua)
                    k2 = f(ts + 0.5 * hs, x + 0.5 * hs * k1, um)
                    k3 = f(ts + 0.5 * hs, x + 0.5 * hs * k2, um)
                    k4 = f(ts + hs, x + hs * k3, ub)
                    x = x + (hs / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            else:
                du = (up1 - up0) / hj

                def fun(tt, xx, t0=t, up0=up0, du=du):
                    return f(tt, xx, up0 + du * (tt - t0))

                def jac(tt, xx, t0=t, up0=up0, du=du):
                    return plant.jac(tt, xx, up0 + du * (tt - t0))[0]

                x = _solve_ivp(fun, t, knots[j + 1], x, method, jac=jac,
                               rtol=rtol, atol=atol,
                               t_eval=[knots[j + 1]]).y[:, -1]
    # the outputs between instants: y from the plant state, u_c and a held
    o = out_idx
    UP = GI[o] * UC + FA[o]
    if plant.lin is not None:
        Y = X @ plant.lin[2].T + UP @ plant.D.T
    else:
        Y = np.array([plant.h0(xx) for xx in X]).reshape(N, plant.n_y)
    YM = GO[o] * Y + FS[o]
    return knots[o], WR[o], Y, YM, UC, A_out, X


# ----------------------------------------------------------------------------
# simulate
# ----------------------------------------------------------------------------

def _channel_vector(value, size: int, name: str, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(size, float(arr))
    if arr.size != size:
        raise ValueError(f"Parameter {name} has {arr.size} entries but the "
                         f"plant has {size} {what}; give one number or one "
                         f"per {what[:-1]}.")
    return arr.copy()


def _choose_method(method, plant, K, ex):
    check_choice(method, "method", _METHODS, "the integrator of the simulation")
    linear = plant.lin is not None
    if K.Ts is None:
        if method == "auto":
            if linear and not ex.multiplicative:
                return "foh"
            # noise puts a kink in the inputs at every sample: an adaptive
            # solver would crawl, a fixed-step exponential integrator does not.
            # Without noise LSODA: DK controllers can have poles near 1e6
            # rad/s, where Radau's Newton iterations were seen to stall
            # (minutes for a pendulum run that LSODA does in 0.3 s).
            return "etdrk4" if ex.n_n else "LSODA"
        if method == "foh" and not linear:
            raise ValueError("Parameter method='foh' needs a linear plant (a "
                             "StateSpace); for a NonlinearPlant use "
                             "method='auto' or 'Radau'.")
        if method == "foh" and ex.multiplicative:
            raise ValueError(
                "Parameter method='foh' cannot simulate multiplicative faults "
                "(they make the loop time-varying); use method='auto' or "
                "'Radau'.")
        if method == "rk4":
            raise ValueError(
                "Parameter method='rk4' is for sampled controllers only (a "
                "fixed step is unsafe for a stiff continuous loop); use "
                "method='auto' or 'Radau'.")
        return method
    if method == "etdrk4":
        raise ValueError("Parameter method='etdrk4' is for continuous "
                         "controllers; a sampled controller uses 'foh', "
                         "'rk4' or a scipy solver.")
    if method == "auto":
        return "foh" if linear else "rk4"
    if method == "foh" and not linear:
        raise ValueError("Parameter method='foh' needs a linear plant (a "
                         "StateSpace); for a NonlinearPlant with a sampled "
                         "controller use method='auto' ('rk4') or 'Radau'.")
    return method


def simulate(plant, controller, scenario, *, method="auto", rtol=1e-8,
             atol=1e-10, n_r=None, n_a=None) -> SimResult:
    """Simulate a plant with a 4DOF controller through a scenario.

    The conventions and the integration methods are described in the
    module docstring: ``[a; u_c] = K [r; y_m]`` (positive feedback),
    ``u_p = input_gain * u_c + f_a``, ``y_m = output_gain * y + f_s + n``.

    Parameters
    ----------
    plant : control.StateSpace or NonlinearPlant or object with ``.plant``
        A continuous-time linear plant (a feedthrough ``D`` is allowed), a
        nonlinear plant, or a design whose ``.plant`` is one of these.
    controller : FourDOF or control.StateSpace
        The controller from ``[r; y_m]`` to ``[a; u_c]``: a
        :class:`~fourdof_edu.fourdof.FourDOF`, or a StateSpace (continuous,
        or discrete with a numeric ``dt`` for a sampled controller) whose
        sizes follow from the plant, or an object with a ``.K``.
    scenario : Scenario
    method : {'auto', 'foh', 'etdrk4', 'rk4', 'Radau', 'BDF', 'LSODA'}
        'auto' (the default) takes the exact 'foh' for a linear plant
        without multiplicative faults, 'LSODA' for the other continuous
        loops, 'etdrk4' for those with noise, and for a sampled controller
        'foh' (linear plant) or 'rk4' (nonlinear plant).
    rtol, atol : float
        Tolerances of the scipy solvers (not used by 'foh', 'etdrk4' and
        'rk4', whose steps are fixed by the output grid, the breakpoints,
        the noise samples and the plant's speed).
    n_r, n_a : int, optional
        Numbers of references and alarms, to check a StateSpace controller.

    Returns
    -------
    SimResult

    Raises
    ------
    TypeError, ValueError
        For a wrong argument (named in the message).
    SimulationError
        When a solver fails or the result is not finite.

    Warns
    -----
    UnstableLoopWarning
        When the closed loop is unstable (the run goes on).

    Examples
    --------
    A first-order plant with integral action, ``u = (1/s)(r - y)``:

    >>> import control, numpy as np
    >>> G = control.ss(-1, 1, 1, 0)
    >>> K = FourDOF(control.ss(0, [[1, -1]], [[0], [1]], [[0, 0], [0, 0]]),
    ...             n_r=1, n_y=1, n_a=1, n_u=1)
    >>> res = simulate(G, K, Scenario(t_end=30, dt=0.1, reference=(step(1),)))
    >>> res.method, round(float(res.y[-1, 0]), 6)
    ('foh', 1.0)
    """
    p = _as_plant(plant)
    for nm, v in (("n_r", n_r), ("n_a", n_a)):
        if v is not None and (isinstance(v, bool)
                              or not isinstance(v, numbers.Integral) or v < 0):
            raise ValueError(f"Parameter {nm} should be a non-negative "
                             f"integer, but got {describe(v)}.")
    K = _as_controller(controller, p, n_r, n_a)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"Parameter scenario should be a Scenario, but got "
                        f"{describe(scenario)}.")
    sc = scenario
    rtol = as_positive_float(rtol, "rtol")
    atol = as_positive_float(atol, "atol")
    if sc.reference and len(sc.reference) != K.n_r:
        raise ValueError(
            f"Parameter scenario.reference has {len(sc.reference)} signals "
            f"but the controller has n_r = {K.n_r} reference inputs; give one "
            "signal per reference channel, or () for zero references.")
    for k, f in enumerate(sc.faults):
        size = p.n_u if f.location == "actuator" else p.n_y
        what = "inputs" if f.location == "actuator" else "outputs"
        if f.channel >= size:
            raise ValueError(
                f"Parameter scenario.faults[{k}].channel is {f.channel} but "
                f"the plant has {size} {what} ({f.location} channels 0.."
                f"{size - 1}).")
    gi = _channel_vector(sc.input_gain, p.n_u, "scenario.input_gain", "inputs")
    go = _channel_vector(sc.output_gain, p.n_y, "scenario.output_gain",
                         "outputs")
    if sc.x0 is None:
        x0 = np.zeros(p.n)
    else:
        x0 = np.asarray(sc.x0, dtype=float)
        if x0.size != p.n:
            raise ValueError(f"Parameter scenario.x0 has {x0.size} entries but "
                             f"the plant has {p.n} states.")
    p.check(x0)
    ex = _Exogenous(sc, K.n_r, p.n_u, p.n_y)
    meth = _choose_method(method, p, K, ex)
    tol = max(_MERGE_TOL * sc.dt, 8 * np.finfo(float).eps * sc.t_end)
    out_t = _output_times(sc, tol)
    if sc.noise is not None:
        ex.set_noise(*_noise_samples(sc.noise, sc.t_end, sc.dt, p.n_y))
    _warn_if_unstable(p, K, gi, go, x0)
    _check_well_posed_along(_Loop(p, K, ex, gi, go), sc)
    if K.Ts is not None:
        run = _run_sampled(p, K, ex, gi, go, x0, sc, out_t, tol, meth, rtol,
                           atol)
    elif meth == "foh":
        run = _run_foh(p, K, ex, gi, go, x0, sc, out_t, tol)
    elif meth == "etdrk4":
        run = _run_etd(p, K, ex, gi, go, x0, sc, out_t, tol)
    else:
        run = _run_stiff(p, K, ex, gi, go, x0, sc, out_t, tol, meth, rtol,
                         atol)
    t, W, y, ym, uc, a, x = run
    for name, arr in (("y", y), ("y_m", ym), ("u", uc), ("a", a), ("x", x)):
        if not np.all(np.isfinite(arr)):
            k = int(np.argmax(~np.all(np.isfinite(arr), axis=1)))
            raise SimulationError(
                f"The simulation produced non-finite values of {name} from t "
                f"= {t[k]:.6g} on. The closed loop is probably unstable (see "
                "the UnstableLoopWarning) or the plant left its valid range; "
                "check the controller and the scenario, or shorten t_end.")
    return SimResult(t=t, r=W[:, :K.n_r].copy(),
                     f=W[:, K.n_r:K.n_r + ex.n_f].copy(), y=y, y_m=ym, u=uc,
                     a=a, x=x, scenario=sc,
                     fault_locations=tuple((f.location, f.channel)
                                           for f in sc.faults),
                     method=meth)
