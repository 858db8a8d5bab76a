"""Checkers for the exercises of the course.

Each checker takes a student's answer (a design, a controller, a
simulation), judges it with the library's own tools and returns a
:class:`Feedback`: ``passed`` and a message in engineering terms saying what
is right or what is wrong and what to try. A notebook cell typically ends
with ``check_...(answer)``, which displays the message, or
``assert fb.passed, fb.message``.

An answer that is still the placeholder ``None`` gives
``Feedback(False, "not attempted yet: ...")`` (so that a fresh notebook runs
without errors); a wrong *answer* gives ``Feedback(False, ...)`` that names
the likely cause without giving the right value away; a malformed *call* (an
argument of the wrong type or shape, an impossible tolerance) raises a
``TypeError`` or ``ValueError`` that names the argument, as everywhere in the
library.

The exercises live in ``course/exercises/``, one notebook per chapter:

=======  =====================================  ==================================
chapter  thesis                                 checker(s)
=======  =====================================  ==================================
01       2 (monitoring and diagnosis)           :func:`check_residual_generator`
02       3 (4DOF controller)                    :func:`check_c_parametrisation`
03       4.1, 4.3.1 (norms)                     :func:`check_hinf_norm`
04       4.2 (small gain, uncertainty)          :func:`check_destabilising_delta`,
                                                :func:`check_weight_design`
05       3.4, 4.3.2 (H-infinity synthesis)      :func:`check_assumptions_fixed`
06       4.4 (mu, DK-iteration)                 :func:`check_mu_bounds`
07       5 (the article example)                :func:`check_alarm_isolation`,
                                                :func:`check_no_reference_alarm`,
                                                :func:`check_mu_prediction`
08       6.1, 6.2 (pendulum designs)            :func:`check_fault_scenario`,
                                                :func:`check_pendulum_upright`,
                                                :func:`check_no_reference_alarm`,
                                                :func:`check_largest`
09       6.3 (numerator-denominator)            :func:`check_low_frequency_tracking`
10       6.4 (choosing weights)                 :func:`check_weight_design`,
                                                :func:`check_tradeoff_choice`
11       4.5, 6.5, 7 (beyond the thesis)        :func:`check_reduced_controller`,
                                                :func:`check_sampling_period`,
                                                :func:`check_largest`
=======  =====================================  ==================================
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

import control
import numpy as np
import scipy.optimize

from fourdof_edu._validate import (as_float, as_matrix, as_positive_float, as_real_vector,
                                   as_statespace, describe, freqresp,
                                   unstable_poles)
from fourdof_edu.designs import Design, DesignResult
from fourdof_edu.diagnosis import alarm_metrics, as_residual_generator, residual_response
from fourdof_edu.fourdof import FourDOF, c_from_k, k_from_c
from fourdof_edu.hinf import AssumptionError, SynthesisError, hinfsyn
from fourdof_edu.mu import MuResult, mussv
from fourdof_edu.norms import h2norm, hinfnorm
from fourdof_edu.simulate import Scenario

__all__ = ["Feedback", "check_alarm_isolation", "check_residual_generator",
           "check_c_parametrisation", "check_hinf_norm",
           "check_destabilising_delta", "check_weight_design",
           "check_assumptions_fixed", "check_mu_bounds",
           "check_pendulum_upright", "check_no_reference_alarm",
           "check_low_frequency_tracking", "check_tradeoff_choice",
           "check_reduced_controller", "check_sampling_period",
           "check_fault_scenario", "check_largest", "check_mu_prediction",
           "check_attempt", "run_answer"]


@dataclass(frozen=True)
class Feedback:
    """The verdict of an exercise checker.

    Attributes
    ----------
    passed : bool
    message : str
        What is right, or what is wrong and what to try.

    Examples
    --------
    >>> fb = Feedback(True, "well done")
    >>> bool(fb), fb
    (True, PASSED: well done)
    """

    passed: bool
    message: str

    def __bool__(self):
        return bool(self.passed)

    def __repr__(self):
        return f"{'PASSED' if self.passed else 'NOT YET'}: {self.message}"


# ----------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------

def _alarms(sim, name="sim"):
    try:
        t = np.asarray(sim.t, float)
        a = np.asarray(sim.a, float)
    except AttributeError:
        raise TypeError(f"Parameter {name} should be a simulation result with "
                        f"fields t and a (fourdof_edu.simulate.SimResult), but "
                        f"got {describe(sim)}.") from None
    if a.ndim != 2 or a.shape[0] != t.shape[0]:
        raise ValueError(f"Parameter {name} has alarms of shape {a.shape} for "
                         f"{t.shape[0]} time points; expected ({t.shape[0]}, n_a).")
    return t, a


def _signal(sim, field, name="sim", finite=True):
    """Signal ``sim.<field>`` as an (N, k) float array (a 1-D one is a column)."""
    if not hasattr(sim, "t") or not hasattr(sim, field):
        raise TypeError(f"Parameter {name} should be a simulation result with "
                        f"fields t and {field} (fourdof_edu.simulate.SimResult), "
                        f"but got {describe(sim)}.")
    t = np.asarray(sim.t, float)
    x = np.asarray(getattr(sim, field), float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] != t.shape[0]:
        raise ValueError(f"Parameter {name}.{field} has shape {x.shape} for "
                         f"{t.shape[0]} time points; expected ({t.shape[0]}, n).")
    if finite and not np.all(np.isfinite(x)):
        raise ValueError(f"Parameter {name}.{field} contains NaN or infinite entries; "
                         "check the simulation that produced it.")
    return t, x


def _index(value, name, size, what):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or not 0 <= value < size:
        raise ValueError(f"Parameter {name} should be {what} index in 0..{size - 1}, "
                         f"but got {value!r}.")
    return int(value)


def _window(window, t, name="window"):
    try:
        lo, hi = (float(x) for x in window)
    except (TypeError, ValueError):
        raise TypeError(f"Parameter {name} should be a pair (t_start, t_stop) in "
                        f"seconds, but got {describe(window)}.") from None
    if not lo < hi:
        raise ValueError(f"Parameter {name} = ({lo:g}, {hi:g}) should have "
                         "t_start < t_stop.")
    mask = (t >= lo) & (t <= hi)
    if not mask.any():
        raise ValueError(f"Parameter {name} ({lo:g}, {hi:g}) holds no time point of "
                         f"the simulation, which runs from {t[0]:g} to {t[-1]:g} s.")
    return lo, hi, mask


def _rtol(value, name="rtol"):
    x = as_positive_float(value, name)
    if x >= 1:
        raise ValueError(f"Parameter {name} is {x!r} but should be a relative "
                         "tolerance below 1 (e.g. 0.05 for 5 %).")
    return x


# what to do about a NaN answer: it is a symptom of an earlier step, not a value
_NAN_HINT = (": a NaN comes from an earlier step of your computation (a 0/0, a log of "
             "a negative number, a failed solve); print its intermediate values to "
             "find which")


def _size(value, name, expected, what):
    """A student's number that sizes something (a bound on mu, a mu peak): finite, >= 0.

    ``expected`` names what ``value`` may be (for the TypeError), ``what`` the
    quantity (for the ValueError).
    """
    try:
        x = as_float(value, name)        # refuses True and "0.5" (float() would take them)
    except TypeError:
        raise TypeError(f"Parameter {name} should be {expected}, but got "
                        f"{describe(value)}.") from None
    if not np.isfinite(x) or x < 0:
        raise ValueError(f"Parameter {name} is {x!r}, but {what} is a finite "
                         f"number >= 0{_NAN_HINT if np.isnan(x) else ''}.")
    return x


def _poles(sys):
    return np.linalg.eigvals(sys.A) if sys.nstates else np.zeros(0, complex)


def _unstable(sys):
    # the package's one stability test (fourdof_edu._validate.unstable_poles)
    return unstable_poles(sys.A) if sys.nstates else np.zeros(0, complex)


def _fmt_s(p):
    p = complex(p)
    if abs(p.imag) <= 1e-12 * max(1.0, abs(p)):
        return f"{p.real:.3g}"
    return f"{p.real:.3g}{p.imag:+.3g}j"


def _pct(x):
    """A relative difference for a message: '2.3 %' or '4e-06'."""
    return f"{100 * x:.3g} %" if abs(x) >= 1e-3 else f"{x:.1e} (relative)"


def _fmt_c(z):
    """A complex number as magnitude and phase."""
    z = complex(z)
    return f"{abs(z):.3g} at {np.degrees(np.angle(z)):.0f} deg"


def _grid(*systems, num=400, extra=()):
    """A log grid two decades beyond the poles of ``systems``, with 0."""
    mags = np.concatenate([np.abs(_poles(s)) for s in systems] + [np.zeros(0)])
    mags = mags[mags > 0]
    lo = mags.min() / 100 if mags.size else 1e-3
    hi = mags.max() * 100 if mags.size else 1e3
    w = np.logspace(np.log10(lo), np.log10(hi), num)
    extra = [x for x in extra if np.isfinite(x) and x >= 0]
    return np.unique(np.concatenate([[0.0], w, extra]))


def _sigma_max(H):
    return np.linalg.svd(H, compute_uv=False)[..., 0]


# ----------------------------------------------------------------------------
# chapter 07 (thesis 5): isolation
# ----------------------------------------------------------------------------

def check_alarm_isolation(sim, alarm: int, window, *, max_ratio: float = 0.1,
                          min_peak: float = 0.0) -> Feedback:
    """Does alarm ``alarm`` alone react during ``window``?

    The fault of the exercise should fire its own alarm (peak above
    ``min_peak``) while every other alarm stays below ``max_ratio`` times
    that peak: the isolation asked of the article example (thesis 5.2,
    Figure 27).

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
        The simulation to judge.
    alarm : int
        0-based index of the alarm that should track the fault.
    window : (float, float)
        Time interval (s) of the fault.
    max_ratio : float, optional
        Largest allowed ratio of another alarm's peak to this alarm's peak.
    min_peak : float, optional
        Smallest acceptable peak of the tracking alarm.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np, types
    >>> t = np.linspace(0, 10, 101)
    >>> sim = types.SimpleNamespace(t=t, a=np.column_stack([np.sin(t), 0.01 * np.sin(t)]))
    >>> check_alarm_isolation(sim, 0, (0, 10)).passed
    True
    >>> check_alarm_isolation(sim, 1, (0, 10)).passed
    False
    """
    if sim is None:
        return _not_attempted("your simulation")
    t, a = _alarms(sim)
    if not (isinstance(alarm, (int, np.integer)) and 0 <= alarm < a.shape[1]):
        raise ValueError(f"Parameter alarm should be an alarm index in 0..{a.shape[1] - 1}, "
                         f"but got {alarm!r}.")
    lo, hi = (float(x) for x in window)
    mask = (t >= lo) & (t <= hi)
    if not mask.any():
        raise ValueError(f"Parameter window ({lo:g}, {hi:g}) holds no time point of "
                         f"the simulation, which runs from {t[0]:g} to {t[-1]:g} s.")
    peaks = np.abs(a[mask]).max(axis=0)
    own = peaks[alarm]
    if own <= min_peak or own == 0:
        return Feedback(False, (
            f"alarm {alarm + 1} hardly reacts to the fault (peak {own:.3g}): the "
            "controller does not see the fault at the frequencies of W_d. Give the "
            "fault more weight (W_f larger in the W_d band) or the noise less (W_n)."))
    worst = max((k for k in range(a.shape[1]) if k != alarm),
                key=lambda k: peaks[k], default=None)
    if worst is None:
        return Feedback(True, f"alarm {alarm + 1} reacts (peak {own:.3g}); there is no other alarm.")
    ratio = peaks[worst] / own
    if ratio > 1:
        return Feedback(False, (
            f"alarm {worst + 1} reacts {_about(ratio)} more strongly than alarm "
            f"{alarm + 1} to this fault: the fault shows on the wrong alarm. Check "
            "which alarm is meant to track which fault (the order of the alarm "
            "outputs a and of the diagnosis outputs W_d (a - W_f f)), and that the "
            "fault enters where the exercise says."))
    if ratio > max_ratio:
        return Feedback(False, (
            f"alarm {worst + 1} reaches {ratio:.0%} of alarm {alarm + 1}'s peak during "
            f"the fault (allowed {max_ratio:.0%}): a false alarm, the fault is not "
            "isolated. The controller cannot tell this fault from the other one at the "
            "frequencies of W_d: weight the fault more (W_f) or the measurement noise "
            "less (W_n), so that the measurements can be trusted to separate them."))
    return Feedback(True, (
        f"alarm {alarm + 1} reacts (peak {own:.3g}) and alarm {worst + 1} stays at "
        f"{ratio:.1%} of it: the fault is isolated."))


# ----------------------------------------------------------------------------
# chapter 01 (thesis 2): residual generators
# ----------------------------------------------------------------------------

def check_residual_generator(R, G, *, fault=None, dc_gain=None,
                             settling_time=None, rtol: float = 1e-6) -> Feedback:
    """Is ``R`` a residual generator of ``G`` with the required properties?

    A residual generator (thesis 2.2, Figure 4) reads the plant's input and
    measured output, ``r = R [u; y]``. It must be

    1. **stable**, so that it forgets its initial error;
    2. **blind to the control signal**, ``R_u + R_y G = 0``: for the nominal,
       fault-free plant the residual is zero whatever the controller does;
    3. optionally **fast**: its slowest pole ``p`` has ``4 / |Re p|`` (the
       2 % settling time of that mode) at most ``settling_time``;
    4. optionally **calibrated**: a constant unit ``fault`` gives the
       steady-state residual ``dc_gain`` (e.g. ``[1, 0]``: alarm 1 shows the
       fault in its own units, alarm 2 stays silent, so the fault is isolated
       at steady state).

    Parameters
    ----------
    R : control.StateSpace or control.TransferFunction
        Inputs ``[u; y]`` (``G.ninputs + G.noutputs`` of them), outputs the
        residuals or alarms.
    G : control.StateSpace or control.TransferFunction
        The plant from ``u`` to ``y``.
    fault : tuple, optional
        ``('actuator', i)`` or ``('sensor', i)``: the fault whose response is
        judged (required with ``dc_gain``).
    dc_gain : array_like, optional
        The wanted steady-state residual for a unit constant ``fault``, one
        entry per output of ``R``.
    settling_time : float, optional
        Largest acceptable ``4 / |Re p|`` of the slowest pole of ``R`` (s).
    rtol : float, optional
        Relative tolerance of the decoupling and of ``dc_gain``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import control
    >>> from fourdof_edu.diagnosis import observer_residual
    >>> G = control.ss(-1, 1, 1, 0)
    >>> R = observer_residual(G, poles=[-4])        # r = y - C xhat
    >>> check_residual_generator(R, G, fault=('actuator', 0), dc_gain=[0.25]).passed
    True
    >>> check_residual_generator(4 * R, G, fault=('actuator', 0), dc_gain=[0.25]).passed
    False
    """
    if R is None:
        return _not_attempted("your residual generator R (a control.StateSpace from "
                              "[u; y] to the alarms)")
    R, G = as_residual_generator(R, G)     # the package's one check of the pair
    m, p = G.ninputs, G.noutputs
    rtol = _rtol(rtol)
    if dc_gain is not None:
        if fault is None:
            raise ValueError("Parameter dc_gain needs fault: say which fault "
                             "('actuator', i) or ('sensor', i) it is the response to.")
        dc_gain = as_real_vector(dc_gain, "dc_gain")
        if dc_gain.size != R.noutputs:
            raise ValueError(f"Parameter dc_gain has {dc_gain.size} entries but R "
                             f"has {R.noutputs} outputs; give one per residual.")
    if settling_time is not None:
        settling_time = as_positive_float(settling_time, "settling_time")
    T = residual_response(G, R, fault) if fault is not None else None

    bad = _unstable(R)
    if bad.size:
        return Feedback(False, (
            f"the residual generator is unstable (pole at {_fmt_s(bad[0])}): even "
            "without any fault its output would grow from the smallest initial "
            "error. Its poles are those of the error dynamics A - L C: choose the "
            "observer gain L so that all of them are in the left half plane."))

    facts = []
    # the residual must not see u: R_u + R_y G = 0 on the imaginary axis
    omega = _grid(R, G)
    HR, HG = freqresp(R, omega), freqresp(G, omega)
    ok = np.all(np.isfinite(HR), axis=(1, 2)) & np.all(np.isfinite(HG), axis=(1, 2))
    leak = HR[ok][:, :, :m] + HR[ok][:, :, m:] @ HG[ok]
    scale = max(_sigma_max(HR[ok][:, :, m:] @ HG[ok]).max(),
                _sigma_max(HR[ok][:, :, :m]).max(), 1e-300)
    gains = _sigma_max(leak)
    k = int(np.argmax(gains))
    if gains[k] > rtol * scale:
        return Feedback(False, (
            f"the residual reacts to the control signal u: for the nominal plant "
            f"without any fault, u reaches the residual with gain {gains[k]:.3g} at "
            f"{omega[ok][k]:.3g} rad/s. Every move of the controller (a reference "
            "change, a disturbance being rejected) would look like a fault: false "
            "alarms. The observer must be driven by the same input as the plant: "
            "check the B u term and the sign of L in "
            "xhat' = A xhat + B u + L (y - C xhat - D u), and the output "
            "r = y - C xhat - D u."))
    facts.append(f"it ignores u (R_u + R_y G = 0 to {gains.max() / scale:.0e} relative)")

    if R.nstates:
        slowest = float(np.max(_poles(R).real))
        t_settle = 4.0 / abs(slowest)
        if settling_time is not None and t_settle > settling_time * (1 + 1e-9):
            return Feedback(False, (
                f"the residual is too slow: its slowest pole at {slowest:.3g} means "
                f"an initial error, and the transient after a fault, settle in about "
                f"4/{abs(slowest):.3g} = {t_settle:.3g} s, but the specification asks "
                f"for {settling_time:g} s. Place the observer poles left of "
                f"{-4.0 / settling_time:.3g} (faster error dynamics cost more noise "
                "in the residual)."))
        facts.append(f"it is stable and settles in about {t_settle:.3g} s "
                     f"(slowest pole {slowest:.3g})")
    else:
        facts.append("it is static")

    if T is not None:
        kind, i = fault
        where = f"{'actuator' if kind == 'actuator' else 'sensor'} {i + 1}"
        if kind == "actuator":
            # with R_u + R_y G = 0 the response R_y G e_i equals -R_u e_i, which
            # is finite at s = 0 even when G has poles there
            dc = -freqresp(R, [0.0])[0][:, i].real
        else:
            dc = freqresp(R, [0.0])[0][:, m + i].real
        resp = _sigma_max(freqresp(T, _grid(T)))
        resp = resp[np.isfinite(resp)]
        if resp.size == 0 or resp.max() <= 1e-12 * max(scale, 1):
            return Feedback(False, (
                f"the residual does not see a fault on {where} at all: its response "
                "to that fault is zero at every frequency, so the fault cannot be "
                "detected with this residual."))
        shown = np.array2string(np.round(dc, 6) + 0.0, precision=3, suppress_small=True)
        if dc_gain is not None:
            tol = rtol * max(np.abs(dc_gain).max(), 1.0)
            if np.abs(dc - dc_gain).max() > tol:
                want = np.array2string(dc_gain, precision=3, suppress_small=True)
                hints = []
                for j, (got, ref) in enumerate(zip(dc, dc_gain)):
                    if ref == 0 and abs(got) > tol:
                        hints.append(f"residual {j + 1} also shows {abs(got):.3g} of "
                                     "the fault: a cross alarm, the fault is not "
                                     "isolated at steady state")
                    elif ref != 0 and abs(got - ref) > tol:
                        hints.append(f"residual {j + 1} shows {got:.3g} instead of "
                                     f"{ref:.3g}: a threshold set in fault units "
                                     "would fire at the wrong fault size")
                return Feedback(False, (
                    f"a constant unit fault on {where} gives the steady-state residual "
                    f"{shown}, but the specification asks for {want}: "
                    + "; ".join(hints) + ". Scale the residual by a static post-filter, "
                    "the inverse of the fault-to-residual DC gain matrix (the fault "
                    "signatures of thesis 2.2)."))
        facts.append(f"a constant unit fault on {where} gives the residual {shown} "
                     "at steady state")
    return Feedback(True, "; ".join(facts) + ".")


# ----------------------------------------------------------------------------
# chapter 02 (thesis 3.3.1): C-parametrisation
# ----------------------------------------------------------------------------

def _as_4dof(value, name, sizes=None, G=None):
    """A FourDOF from a FourDOF or an LTI system (sizes from ``sizes`` or ``G``)."""
    if isinstance(value, FourDOF):
        k = value
    else:
        S = as_statespace(value, name)
        if sizes is None:
            n_r, n_a = S.ninputs - G.noutputs, S.noutputs - G.ninputs
            if n_r < 1 or n_a < 1:
                raise ValueError(
                    f"Parameter {name} has {S.ninputs} inputs and {S.noutputs} "
                    f"outputs, too few for a 4DOF controller of a plant with "
                    f"{G.noutputs} outputs and {G.ninputs} inputs; pass a FourDOF.")
            sizes = (n_r, G.noutputs, n_a, G.ninputs)
        n_r, n_y, n_a, n_u = sizes
        if S.ninputs != n_r + n_y or S.noutputs != n_a + n_u:
            raise ValueError(
                f"Parameter {name} has {S.ninputs} inputs and {S.noutputs} outputs "
                f"but should have n_r + n_y = {n_r + n_y} inputs and n_a + n_u = "
                f"{n_a + n_u} outputs, like K.")
        k = FourDOF(S, n_r, n_y, n_a, n_u)
    if sizes is not None and (k.n_r, k.n_y, k.n_a, k.n_u) != tuple(sizes):
        raise ValueError(
            f"Parameter {name} has sizes (n_r, n_y, n_a, n_u) = "
            f"{(k.n_r, k.n_y, k.n_a, k.n_u)} but K has {tuple(sizes)}.")
    return k


def _block_system(blocks, sizes, name):
    """One StateSpace from a 2x2 nested list of systems (rows [a; u], cols [r; x])."""
    n_r, n_y, n_a, n_u = sizes
    if isinstance(blocks, (list, tuple)) and len(blocks) == 4 \
            and not any(isinstance(b, (list, tuple)) for b in blocks):
        raise TypeError(f"Parameter {name} is a flat list of 4: give it as two rows, "
                        f"[[{name}11, {name}12], [{name}21, {name}22]].")
    if not (isinstance(blocks, (list, tuple)) and len(blocks) == 2
            and all(isinstance(row, (list, tuple)) and len(row) == 2 for row in blocks)):
        raise TypeError(f"Parameter {name} should be a FourDOF, a system or a 2x2 "
                        f"nested list [[C11, C12], [C21, C22]], but got {describe(blocks)}.")
    rows, cols = (n_a, n_u), (n_r, n_y)
    parts = []
    for i in range(2):
        for j in range(2):
            S = as_statespace(blocks[i][j], f"{name}[{i}][{j}]")
            if (S.noutputs, S.ninputs) != (rows[i], cols[j]):
                raise ValueError(
                    f"Parameter {name}[{i}][{j}] (C{i + 1}{j + 1}) has {S.noutputs} "
                    f"outputs and {S.ninputs} inputs but should have {rows[i]} and "
                    f"{cols[j]}.")
            parts.append((i, j, S))
    n = sum(S.nstates for _, _, S in parts)
    A = np.zeros((n, n))
    B = np.zeros((n, n_r + n_y))
    C = np.zeros((n_a + n_u, n))
    D = np.zeros((n_a + n_u, n_r + n_y))
    k = 0
    for i, j, S in parts:
        r0, c0 = (0, n_a)[i], (0, n_r)[j]
        ns = S.nstates
        A[k:k + ns, k:k + ns] = S.A
        B[k:k + ns, c0:c0 + S.ninputs] = S.B
        C[r0:r0 + S.noutputs, k:k + ns] = S.C
        D[r0:r0 + S.noutputs, c0:c0 + S.ninputs] += S.D
        k += ns
    return control.ss(A, B, C, D)


def check_c_parametrisation(C, K, G, *, rtol: float = 1e-6) -> Feedback:
    """Is ``C`` the C-parameter of the 4DOF controller ``K`` for the plant ``G``?

    Thesis 3.3.1 (Figure 8) writes a controller of a stable plant as
    ``[a; u] = C [r; x]``, driven by the residual ``x = y - G u`` of an
    internal model. With the course's positive feedback ``u = K21 r + K22 y``
    and ``S_o = (I - G K22)^-1``::

        C11 = K11 + K12 S_o G K21      C12 = K12 S_o
        C21 = (I - K22 G)^-1 K21      C22 = (I - K22 G)^-1 K22

    The answer is compared block by block with
    :func:`fourdof_edu.fourdof.c_from_k` on a frequency grid; a wrong block is
    named, with the usual mistake behind it (a sign, or forgetting the
    loop), and the round trip :func:`fourdof_edu.fourdof.k_from_c` is checked.

    Parameters
    ----------
    C : FourDOF, control.StateSpace or 2x2 nested list
        The student's C-parameter: a FourDOF, one system from ``[r; x]`` to
        ``[a; u]``, or the blocks ``[[C11, C12], [C21, C22]]``.
    K : FourDOF or control.StateSpace
        The 4DOF controller (a StateSpace is split using the sizes of ``G``).
    G : control.StateSpace or control.TransferFunction
        The stable plant from ``u`` to ``y``.
    rtol : float, optional
        Largest relative difference per block.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import control
    >>> from fourdof_edu.fourdof import FourDOF, c_from_k
    >>> G = control.ss(-1, 1, 1, 0)
    >>> K = FourDOF(control.ss([], [], [], [[0, 1], [1, -2]]), 1, 1, 1, 1)
    >>> check_c_parametrisation(c_from_k(K, G), K, G).passed
    True
    >>> check_c_parametrisation(K, K, G).passed      # C is not K
    False
    """
    if C is None:
        return _not_attempted("your C-parameter, [[C11, C12], [C21, C22]]")
    G = as_statespace(G, "G")
    k = _as_4dof(K, "K", G=G)
    sizes = (k.n_r, k.n_y, k.n_a, k.n_u)
    rtol = _rtol(rtol)
    if isinstance(C, (list, tuple)):
        c = FourDOF(_block_system(C, sizes, "C"), *sizes)
    else:
        c = _as_4dof(C, "C", sizes=sizes)
    ref = c_from_k(k, G)       # raises for an unstable G, naming the poles

    omega = _grid(G, k.K, c.K, ref.K, num=200)
    Hc, Hr = freqresp(c.K, omega), freqresp(ref.K, omega)
    Hk, Hg = freqresp(k.K, omega), freqresp(G, omega)
    ok = np.all(np.isfinite(Hc), axis=(1, 2)) & np.all(np.isfinite(Hr), axis=(1, 2)) \
        & np.all(np.isfinite(Hk), axis=(1, 2)) & np.all(np.isfinite(Hg), axis=(1, 2))
    omega, Hc, Hr, Hk, Hg = omega[ok], Hc[ok], Hr[ok], Hk[ok], Hg[ok]
    n_r, n_a = k.n_r, k.n_a
    ra, ru, cr, cx = slice(0, n_a), slice(n_a, None), slice(0, n_r), slice(n_r, None)
    K11, K12, K21, K22 = Hk[:, ra, cr], Hk[:, ra, cx], Hk[:, ru, cr], Hk[:, ru, cx]
    Iy, Iu = np.eye(k.n_y), np.eye(k.n_u)
    # the usual mistake: negative feedback, (I + G K22)^-1 instead of (I - G K22)^-1
    So_neg = np.linalg.inv(Iy + Hg @ K22)
    Si_neg = np.linalg.inv(Iu + K22 @ Hg)
    mistakes = {
        "C11": [(K11 + K12 @ So_neg @ Hg @ K21, "sign"), (K11, "K")],
        "C12": [(K12 @ So_neg, "sign"), (K12, "K")],
        "C21": [(Si_neg @ K21, "sign"), (K21, "K")],
        "C22": [(Si_neg @ K22, "sign"), (K22, "K")],
    }
    formulas = {"C11": "K11 + K12 (I - G K22)^-1 G K21", "C12": "K12 (I - G K22)^-1",
                "C21": "(I - K22 G)^-1 K21", "C22": "(I - K22 G)^-1 K22"}
    blocks = {"C11": (ra, cr), "C12": (ra, cx), "C21": (ru, cr), "C22": (ru, cx)}

    def rel(X, Y):
        scale = max(np.abs(Y).max(initial=0.0), 1e-12 * max(np.abs(Hr).max(), 1e-300))
        return np.abs(X - Y).max(initial=0.0) / scale

    problems, worst = [], 0.0
    for name, (rows, cols) in blocks.items():
        mine, right = Hc[:, rows, cols], Hr[:, rows, cols]
        err = rel(mine, right)
        worst = max(worst, err)
        if err <= rtol:
            continue
        kk = int(np.argmax(np.abs(mine - right).reshape(len(omega), -1).max(axis=1)))
        idx = np.unravel_index(np.argmax(np.abs(mine[kk] - right[kk])), mine[kk].shape)
        a, b = complex(mine[kk][idx]), complex(right[kk][idx])
        size = (f"{_about(abs(a) / abs(b) - 1)} {'too large' if abs(a) > abs(b) else 'too small'}"
                if abs(b) > 0 and abs(abs(a) / abs(b) - 1) > 1e-2 else "about the right size")
        turn = np.degrees(np.angle(a / b)) if abs(a) > 0 and abs(b) > 0 else 0.0
        phase = (f", its phase off by about {abs(turn):.0f} degrees" if abs(turn) >= 1 else "")
        text = (f"{name} is not {formulas[name]}: at {omega[kk]:.3g} rad/s yours is "
                f"{_fmt_c(a)}, {size}{phase}")
        for candidate, why in mistakes[name]:
            if rel(mine, candidate) <= max(rtol, 1e-9) and rel(candidate, right) > rtol:
                text += (" (yours is the negative-feedback formula with I + G K22; the "
                         "course uses positive feedback u = K21 r + K22 y, so the output "
                         "sensitivity is S_o = (I - G K22)^-1)" if why == "sign" else
                         f" (yours equals K{name[1:]}: C acts on the residual "
                         "x = y - G u, not on y, so the loop through the internal model "
                         "has to be taken out)")
                break
        problems.append(text)
    if problems:
        return Feedback(False, "; ".join(problems) + ". Compare with Table 1 in C-form: "
                        "T_ar = C11, T_af_i = C12 G, T_yr = G C21.")
    back = k_from_c(c, G)
    Hb = freqresp(back.K, omega)
    fin = np.all(np.isfinite(Hb), axis=(1, 2))
    trip = np.abs(Hb[fin] - Hk[fin]).max() / max(np.abs(Hk[fin]).max(), 1e-300)
    bad = _unstable(ref.K)
    stab = ("C is stable, as it must be when K stabilises G" if bad.size == 0 else
            f"C is unstable (pole at {_fmt_s(bad[0])}) because K does not stabilise G")
    return Feedback(True, (
        f"all four blocks match c_from_k (largest relative difference {worst:.1e}); "
        f"{stab}; k_from_c(C, G) gives back K to {trip:.1e}."))


# ----------------------------------------------------------------------------
# chapter 03 (thesis 4.1, 4.3.1): the H-infinity norm
# ----------------------------------------------------------------------------

def _about(x):
    """A relative size for a message, rounded to one significant digit.

    Coarse on purpose: a checker says how far off an answer is, never the
    exact value (``0.287`` -> ``'about 30 %'``).
    """
    x = abs(float(x))
    if x >= 2:
        return f"about {float(f'{x:.1g}'):g} times"
    if x >= 1e-2:
        return f"about {float(f'{100 * x:.1g}'):g} %"
    if x >= 1e-3:
        return "less than 1 %"
    return f"only about {float(f'{x:.0e}'):g} (relative)"


def _size_mismatch(final, size):
    """Say how the final value ``final`` of a signal misses ``size``.

    The magnitudes are compared as a ratio ``|final| / |size|`` (a relative
    difference of a sign-flipped value would read "200 % smaller") and the
    sign is reported on its own.
    """
    flipped = final * size < 0
    if size == 0:
        return "your fault should end at zero, but it does not"
    q = abs(final) / abs(size)
    if abs(q - 1) <= 1e-9:
        how = "with the right size but the opposite sign"
    elif q >= 1.5:
        how = f"about {float(f'{q:.2g}'):g} times as large as the test asks"
    elif q > 1:
        how = f"{_about(q - 1)} larger than the test asks"
    elif q >= 0.5:
        how = f"{_about(1 - q)} smaller than the test asks"
    else:
        how = (f"at only about 1/{float(f'{1 / q:.2g}'):g} of the size the test asks"
               if q > 0 else "at zero, not at the size the test asks")
    if flipped and abs(q - 1) > 1e-9:
        how += " (and with the opposite sign)"
    return f"your fault ends {how}"


def _not_attempted(what):
    """The feedback for an answer that is still the placeholder ``None``."""
    return Feedback(False, f"not attempted yet: replace None by {what} and run the "
                           "cell again.")


def _close(a, b, rtol):
    return np.isfinite(a) and np.isfinite(b) and abs(a - b) <= rtol * max(abs(b), 1e-300)


def check_hinf_norm(value, sys, rtol: float = 1e-6) -> Feedback:
    """Is ``value`` the H-infinity norm of ``sys`` to a relative ``rtol``?

    The reference is :func:`fourdof_edu.norms.hinfnorm` (Bruinsma-Steinbuch,
    verified). A wrong value is compared with the numbers that the usual
    mistakes produce, each computed here independently, and the message
    names the one it matches, without giving the norm away (only a
    direction and a rounded size):

    * the H2 norm, or the peak of the Frobenius norm (a different measure);
    * the largest norm of a single entry ``|G_ij|`` (SISO thinking: the
      directions in which the channels add up are ignored);
    * the sum of the entries' norms (an upper bound, not the norm);
    * the gain at the natural frequency ``|p|`` of a lightly damped mode,
      ``1/(2 zeta)`` for a second-order factor (the ``sqrt(1 - zeta^2)`` of
      the true peak dropped);
    * the DC gain;
    * a value just above or just below the norm (a bisection stopped before
      its bracket reached ``rtol``), or further below (a frequency grid).

    Parameters
    ----------
    value : float or None
        The student's norm (``inf`` for an unstable system); ``None`` means
        "not attempted yet".
    sys : control.StateSpace or control.TransferFunction or array_like
        The continuous-time system.
    rtol : float, optional
        Allowed relative error.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import control
    >>> g = control.tf([1], [1, 0.2, 1])          # peak 1/(2 zeta sqrt(1 - zeta^2))
    >>> check_hinf_norm(5.025189076296, g).passed
    True
    >>> check_hinf_norm(4.9, g).passed            # what a coarse grid sees
    False
    >>> print(check_hinf_norm(None, g))
    NOT YET: not attempted yet: replace None by your value of the norm (a number) and run the cell again.
    """
    if value is None:
        return _not_attempted("your value of the norm (a number)")
    value = as_float(value, "value")    # refuses True (a "norm" of 1) and "12.3"
    if np.isnan(value) or value < 0:
        raise ValueError(f"Parameter value is {value!r}, but a norm is a number >= 0"
                         f"{_NAN_HINT if np.isnan(value) else ''}.")
    sys = as_statespace(sys, "sys")
    rtol = _rtol(rtol)
    true, w0 = hinfnorm(sys)
    if not np.isfinite(true):
        if np.isinf(value):
            return Feedback(True, "the system is unstable, so its H-infinity norm is "
                                  "infinite: no finite input energy bound exists.")
        bad = _unstable(sys)
        pole = f" (pole at {_fmt_s(bad[0])})" if bad.size else ""
        return Feedback(False, (
            f"the system is unstable{pole}, so its H-infinity norm is infinite: "
            f"its response to a finite-energy input can grow without bound. A "
            "finite peak of |G(jw)| is the L-infinity norm of the frequency "
            "response, which says nothing about the gain of an unstable system."))
    if not np.isfinite(value):
        return Feedback(False, (
            "the system is stable, so its norm is finite: an infinite norm belongs "
            "to an unstable system or one with a pole on the imaginary axis."))
    where = "at infinite frequency" if np.isinf(w0) else f"at w = {w0:.6g} rad/s"
    err = (value - true) / true if true > 0 else value
    if abs(err) <= rtol:
        return Feedback(True, f"||G||_inf = {true:.10g}, reached {where}; yours is "
                              f"within {abs(err):.1e} of it.")
    if value < 0.5 * true:
        head = f"your value is {_about(true / max(value, 1e-300))} smaller than the norm: "
    elif value > 2 * true:
        head = f"your value is {_about(value / true)} the norm: "
    else:
        head = f"your value is {_about(err)} {'below' if err < 0 else 'above'} the norm: "
    # the numbers the usual mistakes give, each computed independently
    match = 1e-6
    h2 = h2norm(sys)
    if _close(value, h2, match):
        return Feedback(False, head + (
            "it is the H2 norm, the energy (RMS) of the impulse response, summed over "
            "all frequencies; the H-infinity norm is the worst-case gain, the peak "
            "over frequency of the largest singular value."))
    omega = _grid(sys, num=2000, extra=[w0] if np.isfinite(w0) else [])
    H = freqresp(sys, omega)
    fin = np.all(np.isfinite(H), axis=(1, 2))
    if sys.noutputs * sys.ninputs > 1:
        frob = float(np.linalg.norm(H[fin], axis=(1, 2)).max())
        if _close(value, frob, 1e-3):
            return Feedback(False, head + (
                "it is the peak of the Frobenius norm, which adds up the squares of "
                "all singular values; the H-infinity norm takes only the largest "
                "singular value at each frequency."))
        entries = [hinfnorm(sys[i, j])[0] for i in range(sys.noutputs)
                   for j in range(sys.ninputs)]
        if _close(value, max(entries), match):
            return Feedback(False, head + (
                "it is the largest norm of a single entry |G_ij|, a SISO view. A MIMO "
                "gain is the largest singular value of G(jw): an input direction that "
                "drives several channels at once can add their effects, so the norm is "
                "at least the largest entry and usually more."))
        if _close(value, sum(entries), match) or _close(
                value, float(np.abs(H[fin]).sum(axis=(1, 2)).max()), 1e-3):
            return Feedback(False, head + (
                "it is a sum over the entries of G (their norms or magnitudes added): "
                "an upper bound that assumes every channel peaks together in the worst "
                "phase. The norm is the largest singular value, which accounts for how "
                "the entries actually combine."))
    p = _poles(sys)
    for pole in p[(p.imag > 0) & (np.abs(p.real) < 0.5 * np.abs(p))]:
        wn = abs(pole)
        at_wn = float(_sigma_max(freqresp(sys, [wn]))[0])
        if _close(value, at_wn, 1e-9):
            return Feedback(False, head + (
                "it is the gain at the natural frequency |p| of the lightly damped mode, "
                "1/(2 zeta) for a second-order factor. The resonance peak sits slightly "
                "below |p|, at w0 sqrt(1 - 2 zeta^2), and is higher by the factor "
                "1/sqrt(1 - zeta^2): check the maximisation of |g(jw)| (the "
                "sqrt(1 - zeta^2) must not be dropped)."))
    dc = float(_sigma_max(freqresp(sys, [0.0]))[0])
    if _close(value, dc, 1e-6):
        return Feedback(False, head + (
            "it is the DC gain sigma_max(G(0)); the peak of the largest singular value "
            "is at another frequency."))
    if abs(err) < 1e-2:
        return Feedback(False, head + (
            f"close, but not to the required relative accuracy {rtol:.0e}. A value "
            + ("just above the norm is what the upper end of a bisection bracket gives "
               "when it is stopped too early" if err > 0 else
               "just below the norm is what the lower end of a bisection bracket (or a "
               "grid point near the peak) gives when it is stopped too early")
            + ": keep halving the bracket until (hi - lo) < rtol hi, and make the test "
            "for an imaginary-axis eigenvalue of H(gamma) use a relative tolerance."))
    if err < 0:
        return Feedback(False, head + (
            "a value below the norm is what a frequency grid gives: sigma_max(G(jw)) is "
            "only sampled, and a narrow peak (a lightly damped mode is about "
            "2 zeta w0 wide) falls between the grid points. Refine the grid around the "
            "peak, or use the Hamiltonian test: gamma is below the norm exactly when "
            "H(gamma) has an eigenvalue on the imaginary axis (thesis 4.3.1)."))
    return Feedback(False, head + (
        "no frequency reaches it, so it is not the peak of the largest singular value; "
        "check which quantity you computed (a matrix norm other than the 2-norm, a "
        "bound, or a bisection that took the wrong half)."))


# ----------------------------------------------------------------------------
# chapter 04 (thesis 4.2): small gain
# ----------------------------------------------------------------------------

def check_destabilising_delta(M, Delta, *, rtol: float = 1e-6) -> Feedback:
    """Is ``Delta`` a smallest perturbation that makes ``I - M Delta`` singular?

    The small gain theorem (thesis 4.2) is tight: a (complex constant or
    stable real-rational) ``Delta`` of size ``1 / ||M||_inf`` can make
    ``I - M(jw) Delta(jw)`` singular at the peak frequency of ``M``, and no
    smaller one can. The answer passes when ``Delta`` is stable, has size
    ``1 / ||M||_inf`` to ``rtol`` and makes ``I - M Delta`` singular (smallest
    singular value below ``rtol``) at some frequency.

    Parameters
    ----------
    M : control.StateSpace or control.TransferFunction
        The stable system seen by the perturbation (``z = M w``).
    Delta : array_like or control.StateSpace or control.TransferFunction
        The perturbation (``w = Delta z``): a constant, possibly complex,
        ``M.ninputs x M.noutputs`` matrix, or a stable LTI system of that
        size.
    rtol : float, optional
        Tolerance on the size and on the singularity.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import control, numpy as np
    >>> M = control.ss(-1, 1, 2, 0)               # 2/(s + 1), peak 2 at DC
    >>> check_destabilising_delta(M, 0.5).passed  # 1 - M(0) 0.5 = 0
    True
    >>> check_destabilising_delta(M, -0.5).passed # right size, wrong sign
    False
    """
    if Delta is None:
        return _not_attempted("your perturbation Delta (a matrix or a stable system)")
    M = as_statespace(M, "M")
    rtol = _rtol(rtol)
    gamma, w0 = hinfnorm(M)
    if not np.isfinite(gamma):
        raise ValueError("Parameter M is unstable (or has a pole on the imaginary "
                         "axis): the small gain theorem is about a stable M. Close "
                         "the nominal loop first so that M is stable.")
    if gamma == 0:
        raise ValueError("Parameter M is zero: no perturbation can close a loop "
                         "through it.")
    p, m = M.noutputs, M.ninputs
    if isinstance(Delta, (control.StateSpace, control.TransferFunction)):
        D = as_statespace(Delta, "Delta")
        if (D.noutputs, D.ninputs) != (m, p):
            raise ValueError(
                f"Parameter Delta has {D.noutputs} outputs and {D.ninputs} inputs "
                f"but should map the {p} outputs of M back to its {m} inputs "
                f"({m} outputs, {p} inputs).")
        bad = _unstable(D)
        if bad.size:
            return Feedback(False, (
                f"Delta is unstable (pole at {_fmt_s(bad[0])}): the small gain theorem "
                "allows stable perturbations only. An unstable Delta makes the loop "
                "unstable whatever its size and says nothing about robustness; build "
                "Delta from all-pass factors (a - s)/(a + s) instead."))
        size = hinfnorm(D)[0]
        lti = True
    else:
        Dc = as_matrix(Delta, "Delta")     # the package's matrix check (finite, 2-D)
        if Dc.shape != (m, p):
            raise ValueError(f"Parameter Delta has shape {Dc.shape} but should be "
                             f"({m}, {p}): from the outputs of M back to its inputs.")
        size = float(_sigma_max(Dc))
        lti = False

    def smin(w):
        Mw = freqresp(M, [w])[0]
        Dw = freqresp(D, [w])[0] if lti else Dc
        return float(np.linalg.svd(np.eye(p) - Mw @ Dw, compute_uv=False)[-1])

    omega = _grid(M, *( [D] if lti else []), num=300, extra=[w0])
    values = np.array([smin(w) for w in omega])
    k = int(np.nanargmin(values))
    w_best, s_best = omega[k], values[k]
    if s_best > rtol and 0 < k < omega.size - 1:
        # refine between the neighbours, in log frequency
        lo, hi = np.log10(max(omega[k - 1], 1e-300)), np.log10(omega[k + 1])
        res = scipy.optimize.minimize_scalar(lambda x: smin(10 ** x), bounds=(lo, hi),
                                             method="bounded", options=dict(xatol=1e-12))
        if res.fun < s_best:
            w_best, s_best = 10 ** res.x, float(res.fun)
    if np.isinf(w0):
        # the peak is at infinite frequency: look there too
        Dinf = D.D if lti else Dc
        s_inf = float(np.linalg.svd(np.eye(p) - M.D @ Dinf, compute_uv=False)[-1])
        if s_inf < s_best:
            w_best, s_best = np.inf, s_inf
    target = 1.0 / gamma
    singular = s_best <= rtol
    at = "infinite frequency" if np.isinf(w0) else f"w0 = {w0:.6g} rad/s"
    if not singular:
        text = (f"I - M Delta stays invertible at every frequency (its smallest "
                f"singular value is at least {s_best:.3g}, at {w_best:.3g} rad/s): "
                "this Delta does not destabilise the loop.")
        if size < target * (1 - rtol):
            text += (f" It is also {_about(1 - size / target)} smaller than "
                     "1/||M||_inf, and by the small gain theorem no such Delta can.")
        text += (f" Align Delta with the worst direction of M at its peak, {at}: "
                 "with the SVD M(j w0) = U S V^H, Delta = v1 u1^H / sigma1 sends the "
                 "output direction u1 back into the input direction v1.")
        return Feedback(False, text)
    if size > target * (1 + rtol):
        return Feedback(False, (
            f"I - M Delta is singular at {w_best:.6g} rad/s, but your Delta is "
            f"{_about(size / target - 1)} larger than 1/||M||_inf. "
            "The question is the smallest destabilising perturbation: it is the "
            f"robustness margin. Scale along the peak direction of M ({at})."))
    if np.isinf(w_best):
        where, pole = "at infinite frequency", ""
    elif w_best == 0:
        where, pole = "at w = 0", " the perturbed loop has a closed-loop pole at s = 0;"
    else:
        where = f"at w = {w_best:.6g} rad/s"
        pole = (f" the perturbed loop has closed-loop poles at +-j{w_best:.4g}, an "
                "undamped oscillation;")
    return Feedback(True, (
        f"||Delta|| = {size:.6g} = 1/||M||_inf and I - M Delta is singular {where} "
        f"(smallest singular value {s_best:.1e}):{pole} no smaller perturbation can do "
        "this (small gain theorem), so the bound is tight."))


# ----------------------------------------------------------------------------
# chapters 04, 05, 10 (thesis 4.2.2, 5.1, 6.4): weights
# ----------------------------------------------------------------------------

_ROLES = ("error", "control", "noise", "uncertainty", "diagnosis", "fault")


def _crossings(W, num=4001):
    """Frequencies where |W(jw)| = 1, refined by bisection in log frequency."""
    mags = np.abs(_poles(W))
    mags = mags[mags > 0]
    lo = np.log10(mags.min()) - 6 if mags.size else -6
    hi = np.log10(mags.max()) + 6 if mags.size else 6
    x = np.linspace(lo, hi, num)

    def f(xx):
        return float(np.log(np.abs(freqresp(W, [10 ** xx])[0][0, 0])))

    vals = np.log(np.abs(freqresp(W, 10 ** x)[:, 0, 0]))
    out = []
    for k in np.flatnonzero(np.diff(np.sign(vals)) != 0):
        if np.isfinite(vals[k]) and np.isfinite(vals[k + 1]):
            out.append(10 ** scipy.optimize.brentq(f, x[k], x[k + 1], xtol=1e-12))
    return out


def _refuse_coefficient_pair(W):
    """A MATLAB-style ``(num, den)`` pair is not a system: say how to build one."""
    if isinstance(W, (tuple, list)) and len(W) == 2 and all(
            isinstance(p, (list, tuple, np.ndarray)) for p in W):
        raise TypeError("Parameter W is a pair (num, den) of coefficient lists, as in "
                        "MATLAB: build the weight with fd.nd2sys(num, den).")


def check_weight_design(W, *, dc_gain=None, crossover=None, hf_gain=None,
                        role=None, rtol: float = 0.05) -> Feedback:
    """Does the weight ``W`` meet its specification, in engineering terms?

    Every weight must be stable and proper (thesis 4.2.2: not ``W = 1/s``, not
    ``W = s``). Then the gains asked for are compared: ``|W(0)|``,
    the frequency where ``|W(jw)| = 1`` and ``|W(j inf)|``, each to a
    relative ``rtol``. The ``role`` of the weight turns the numbers into
    their meaning:

    * ``'error'`` (``W_c``, ``W_e``, ``W_p`` on a control error): with the
      weighted error below 1 the error is below ``1/|W|``, so the DC gain is
      the steady-state accuracy and the crossover the control bandwidth;
    * ``'control'`` (``W_u``, ``W_a``) and ``'noise'`` (``W_n``): must not
      roll off, a control signal is punished and a measurement is noisy at
      all frequencies (thesis 6.4; assumption A2);
    * ``'uncertainty'`` (``W_I``): the relative model error at each frequency;
    * ``'diagnosis'`` (``W_d``), ``'fault'`` (``W_f``) or None: the numbers only.

    Parameters
    ----------
    W : control.StateSpace or control.TransferFunction or float
        The SISO weight.
    dc_gain, crossover, hf_gain : float, optional
        The specification: ``|W(0)|``, the frequency (rad/s) where
        ``|W(jw)| = 1`` and ``|W(j inf)|``.
    role : {'error', 'control', 'noise', 'uncertainty', 'diagnosis', 'fault'}, optional
        What the weight is for.
    rtol : float, optional
        Relative tolerance on each number (default 5 %).

    Returns
    -------
    Feedback

    Examples
    --------
    >>> from fourdof_edu.weights import makeweight
    >>> check_weight_design(makeweight(10, 0.1, 0.5), dc_gain=10, crossover=0.1,
    ...                     role='error').passed
    True
    >>> print(check_weight_design(makeweight(5, 0.1, 0.5), dc_gain=10, role='error'))
    NOT YET: W has DC gain 5 but the specification asks for 10: the steady-state control error would be allowed up to 20 % instead of 10 % (the error is bounded by 1/|W(0)|).
    """
    if role is not None and role not in _ROLES:
        raise ValueError(f"Parameter role should be one of {', '.join(_ROLES)} or "
                         f"None, but got {role!r}.")
    if W is None:
        return _not_attempted("your weight W (a SISO system)")
    rtol = _rtol(rtol)
    spec = {}
    for name, val in (("dc_gain", dc_gain), ("crossover", crossover), ("hf_gain", hf_gain)):
        if val is not None:
            spec[name] = as_positive_float(val, name, allow_zero=(name != "crossover"))
    _refuse_coefficient_pair(W)
    try:
        Wss = as_statespace(W, "W")
    except ValueError as err:
        if "improper" in str(err):
            return Feedback(False, (
                "W is improper (its numerator has a higher degree than its "
                "denominator): its gain grows without bound at high frequency and it "
                "has no state-space model, so it cannot be part of a generalized plant "
                "(thesis 4.2.2: not W = s). Add a pole far above the frequencies of "
                "interest, e.g. s -> s/(1e-3 s + 1)."))
        raise
    if Wss.ninputs != 1 or Wss.noutputs != 1:
        raise ValueError(f"Parameter W should be a SISO weight, but it has "
                         f"{Wss.ninputs} inputs and {Wss.noutputs} outputs; check one "
                         "channel at a time.")
    bad = _unstable(Wss)
    if bad.size:
        p0 = bad[np.argmin(np.abs(bad))]
        if abs(p0) <= 1e-8 * max(1.0, np.abs(_poles(Wss)).max()):
            what = ("W has a pole at s = 0 (an integrator): its DC gain is infinite, and "
                    "in the generalized plant its state is a mode on the imaginary axis "
                    "that no controller can stabilise (assumption A1; thesis 4.2.2: not "
                    "W = 1/s). Move the pole slightly into the left half plane, "
                    "1/s -> 1/(s + 1e-4): a large finite DC gain gives the same "
                    "integral action.")
        else:
            what = (f"W is unstable (pole at {_fmt_s(p0)}): its state grows whatever the "
                    "controller does, so the weighted output is unbounded and the "
                    "H-infinity problem has no stabilising solution. A weight must be "
                    "stable (thesis 4.2.2): mirror the pole into the left half plane.")
        return Feedback(False, what)
    dc = float(np.abs(freqresp(Wss, [0.0])[0][0, 0]))
    hf = float(abs(Wss.D[0, 0]))
    cross = _crossings(Wss)
    problems, facts = [], [f"|W(0)| = {dc:.3g}", f"|W(j inf)| = {hf:.3g}"]
    if cross:
        facts.append("|W| = 1 at " + ", ".join(f"{c:.3g}" for c in cross) + " rad/s")

    if role in ("control", "noise") and hf == 0 and "hf_gain" not in spec:
        problems.append(
            ("W rolls off at high frequency (|W(j inf)| = 0): a control signal must be "
             "punished at all frequencies (thesis 6.4; assumption A2, D12 of full rank). "
             "Make it biproper, e.g. a high pass (s + 5e-5)/(s + 100) that levels off"
             if role == "control" else
             "W rolls off at high frequency (|W(j inf)| = 0): the measurement would be "
             "noise-free at high frequency and the controller would trust it "
             "completely there (thesis 6.4; assumption A2, D21 of full rank). A "
             "constant, e.g. 0.01, is enough"))

    def off(got, want):
        return abs(got - want) > rtol * max(want, 1e-300) if want > 0 else got > 1e-12

    if "dc_gain" in spec and off(dc, spec["dc_gain"]):
        want = spec["dc_gain"]
        text = f"W has DC gain {dc:.3g} but the specification asks for {want:.3g}"
        if role == "error" and dc > 0 and want > 0:
            text += (f": the steady-state control error would be allowed up to "
                     f"{100 / dc:.3g} % instead of {100 / want:.3g} % (the error is "
                     "bounded by 1/|W(0)|)")
        elif role == "uncertainty":
            text += (f": you model the relative error at low frequency as "
                     f"{100 * dc:.3g} % instead of {100 * want:.3g} %"
                     + (" (optimistic: a robust-stability guarantee for this model does "
                        "not cover the real plant)" if dc < want else
                        " (pessimistic: the design will be slower than it needs to be)"))
        elif role == "control" and want > 0:
            text += (f": a constant control signal would cost {dc / want:.3g} times "
                     "what the specification intends")
        problems.append(text)
    if "crossover" in spec:
        want = spec["crossover"]
        if not cross:
            problems.append(
                f"|W| never crosses 1 (it goes from {dc:.3g} at DC to {hf:.3g} at high "
                f"frequency), but the specification asks for a crossover at {want:.3g} "
                "rad/s")
        else:
            got = min(cross, key=lambda c: abs(np.log(c / want)))
            if off(got, want):
                text = (f"|W| crosses 1 at {got:.3g} rad/s but the specification asks "
                        f"for {want:.3g} rad/s")
                if role == "error":
                    text += (f": good tracking would be demanded up to {got:.3g} rad/s, "
                             f"a loop {got / want:.3g} times "
                             + ("faster than specified (more bandwidth than the "
                                "uncertainty may allow)" if got > want else
                                "slower than specified"))
                elif role == "uncertainty":
                    text += (": the frequency where the model error reaches 100 %, "
                             "the limit of the control bandwidth, is in the wrong place")
                problems.append(text)
    if "hf_gain" in spec and off(hf, spec["hf_gain"]):
        want = spec["hf_gain"]
        text = (f"W has high-frequency gain {hf:.3g} but the specification asks for "
                f"{want:.3g}")
        if role in ("control", "noise") and hf == 0:
            text += (": W rolls off, but a " + ("control signal must be punished"
                     if role == "control" else "measurement is noisy")
                     + " at all frequencies (thesis 6.4; assumption A2)")
        elif role == "error" and hf > 0 and want > 0:
            text += (f": the error may be amplified up to {1 / hf:.3g} times at high "
                     f"frequency instead of {1 / want:.3g} (a peak-sensitivity bound)")
        elif role == "uncertainty":
            text += (f": the relative model error at high frequency is {100 * hf:.3g} % "
                     f"instead of {100 * want:.3g} %")
        problems.append(text)
    if problems:
        return Feedback(False, "; ".join(problems) + ".")
    return Feedback(True, "W is stable and proper and meets the specification: "
                    + ", ".join(facts) + ".")


# ----------------------------------------------------------------------------
# chapter 05 (thesis 4.3.2): synthesis assumptions
# ----------------------------------------------------------------------------

def check_assumptions_fixed(P, nmeas, ncon) -> Feedback:
    """Does H-infinity synthesis accept the generalized plant ``P`` now?

    Runs :func:`fourdof_edu.hinf.hinfsyn`. If an assumption A1 to A4 of
    thesis 4.3.2 fails, the feedback is the synthesis' own message: which
    assumption, where, and the usual fix (a weight on the imaginary axis, a
    control without penalty, a measurement without noise). When it
    succeeds, the closed loop is verified independently (stable and
    ``||CL||_inf <= gamma``).

    Parameters
    ----------
    P : control.StateSpace or control.TransferFunction
        The generalized plant, measurements and controls last (mu-Tools order).
    nmeas, ncon : int
        Numbers of measurements and controls.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import control
    >>> P = control.ss([[1.0]], [[0.0, 1.0]], [[1.0], [0.0], [1.0]],
    ...                [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    >>> check_assumptions_fixed(P, 1, 1).passed
    True
    >>> fb = check_assumptions_fixed(P[[0, 2], :], 1, 1)   # the control is not penalised
    >>> fb.passed, 'A2' in fb.message
    (False, True)
    """
    if P is None:
        return _not_attempted("your repaired generalized plant P")
    P = as_statespace(P, "P")
    try:
        res = hinfsyn(P, nmeas, ncon)
    except AssumptionError as err:
        return Feedback(False, f"hinfsyn refuses the plant. {err}")
    except SynthesisError as err:
        return Feedback(False, (
            "the assumptions hold, but the gamma-iteration found no controller it "
            f"could verify: {err}"))
    norm = hinfnorm(res.CL)[0]
    bad = _unstable(res.CL)
    if bad.size or not norm <= res.gamma * (1 + 1e-3):
        return Feedback(False, (
            f"hinfsyn returned, but its closed loop fails the independent check "
            f"(||CL||_inf = {norm:.6g}, gamma {res.gamma:.6g}, "
            f"{bad.size} unstable poles); report this as a bug."))
    return Feedback(True, (
        f"A1 to A4 hold: hinfsyn designs a controller of order {res.K.nstates} at "
        f"gamma = {res.gamma:.5g}, and the closed loop is stable with "
        f"||CL||_inf = {norm:.5g}."))


# ----------------------------------------------------------------------------
# chapter 06 (thesis 4.4.1): mu bounds
# ----------------------------------------------------------------------------

def check_mu_bounds(M, blk, lower, upper, *, rtol: float = 1e-3) -> Feedback:
    """Are ``lower <= mu(M) <= upper`` valid bounds, and as tight as ``mussv``'s?

    The reference is :func:`fourdof_edu.mu.mussv`, whose bounds are each
    certified (``upper = sigma_max(D M D^-1)``, ``lower = 1/sigma_max(Delta)``
    for a structured ``Delta`` with ``det(I - M Delta) = 0``). A claimed upper
    bound below ``mussv``'s certified lower bound, or a claimed lower bound
    above its certified upper bound, is wrong; a valid bound more than
    ``rtol`` looser than ``mussv``'s is not yet good enough.

    Parameters
    ----------
    M : array_like (n, m)
        A constant (complex) matrix.
    blk : array_like
        The block structure in mu-Tools form (see :func:`fourdof_edu.mu.mussv`).
    lower, upper : float
        The student's bounds.
    rtol : float, optional
        Required relative accuracy of each bound.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np
    >>> M = np.array([[1.0, 10.0], [0.1, 1.0]])      # diagonal-structure mu is 2
    >>> check_mu_bounds(M, [[1, 1], [1, 1]], 2.0, 2.0).passed
    True
    >>> check_mu_bounds(M, [[1, 1], [1, 1]], 2.0, np.linalg.norm(M, 2)).passed
    False
    """
    if lower is None or upper is None:
        return _not_attempted("your two bounds, lower and upper (numbers)")
    try:
        Mc = np.asarray(M, dtype=complex)
    except (TypeError, ValueError):
        raise TypeError(f"Parameter M should be a constant matrix, but got "
                        f"{describe(M)}.") from None
    if Mc.ndim != 2:
        raise ValueError(f"Parameter M has shape {Mc.shape} but should be a 2-D "
                         "matrix (check one frequency at a time).")
    lower = _size(lower, "lower", "a real number", "a bound on mu")
    upper = _size(upper, "upper", "a real number", "a bound on mu")
    rtol = _rtol(rtol)
    ref = mussv(Mc, blk)           # validates blk against the shape of M
    smax = float(_sigma_max(Mc))
    rho = float(np.max(np.abs(np.linalg.eigvals(Mc)))) if Mc.shape[0] == Mc.shape[1] else np.nan
    if lower > upper * (1 + 1e-12):
        return Feedback(False, f"your lower bound {lower:.6g} is above your upper bound "
                               f"{upper:.6g}: at least one of them is wrong.")
    if ref.lower > 0 and upper < ref.lower * (1 - rtol):
        is_rho = np.isfinite(rho) and abs(upper - rho) <= 1e-6 * max(rho, 1e-300)
        hint = (" Your number is rho(M), the spectral radius: with Q = I it is a lower "
                "bound for complex scalar blocks, not an upper one." if is_rho else "")
        return Feedback(False, (
            f"{upper:.6g} is not an upper bound: a structured perturbation smaller than "
            f"1/{upper:.6g} makes I - M Delta singular, so mu is larger (by "
            f"{_about(ref.lower / upper - 1)} at least). An upper bound must be "
            "sigma_max(D M D^-1) for a D that commutes with every structured Delta (one "
            "positive scalar per block, times an identity of the block's size); a D that "
            "does not commute gives a number below mu." + hint))
    if lower > ref.upper * (1 + rtol):
        hint = (" It equals sigma_max(M), which is mu for one full block: the structure "
                "(independent blocks) allows fewer perturbations, so mu is smaller."
                if abs(lower - smax) <= 1e-6 * max(smax, 1e-300) else "")
        return Feedback(False, (
            f"{lower:.6g} is not a lower bound: D-scaling proves mu is smaller (by "
            f"{_about(1 - ref.upper / lower)} at least), so no structured perturbation "
            f"of size 1/{lower:.6g} can make I - M Delta singular. A lower bound needs "
            "such a perturbation (e.g. rho(Q M) for a structured unitary Q)." + hint))
    loose = []
    if upper > ref.upper * (1 + rtol):
        loose.append(
            f"your upper bound is valid but {_about(upper / ref.upper - 1)} too high: the "
            "minimum of sigma_max(D M D^-1) over the scalings is lower. Optimise over "
            "log d (so that d stays positive) and tighten the optimiser's tolerances; "
            "the function is convex in log d, so one start is enough")
    if lower < ref.lower * (1 - rtol):
        loose.append(
            f"your lower bound is valid but {_about(1 - lower / ref.lower)} too low: a "
            "structured perturbation of smaller size exists. rho(Q M) over the phases "
            "of Q has local maxima: if you used a local optimiser from a single start, "
            "it stopped at the nearest one; a hand-picked Q is rarely the best either. "
            "Search from a grid of phases (or several starts) and refine the best")
    if loose:
        return Feedback(False, "; ".join(loose) + f" (required accuracy {rtol:.1%}).")
    gap = "no gap" if ref.upper - ref.lower <= 1e-6 * ref.upper else \
        f"mussv's own gap is {(ref.upper - ref.lower) / ref.upper:.2%}"
    return Feedback(True, (
        f"{lower:.6g} <= mu <= {upper:.6g} agrees with mussv ({ref.lower:.6g} to "
        f"{ref.upper:.6g}, {gap}); for comparison sigma_max(M) = {smax:.6g}."))


# ----------------------------------------------------------------------------
# chapter 08 (thesis 6.1, 6.2): pendulum simulations
# ----------------------------------------------------------------------------

def check_pendulum_upright(sim, *, bound: float = 0.1, angle: int = 0) -> Feedback:
    """Does the pendulum stay within ``bound`` radians of upright?

    The controllers are designed on the pendulum linearised about the upright
    position (thesis 6.1). Below 0.1 rad (5.7 degrees) ``sin(theta)`` and
    ``theta`` differ by less than 0.2 %, so the linear design is valid; far
    beyond it the nonlinear pendulum no longer behaves like the model.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
        A simulation; ``sim.y`` holds the true outputs.
    bound : float, optional
        Largest acceptable ``|theta|`` in radians.
    angle : int, optional
        Column of ``sim.y`` holding the pendulum angle.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np, types
    >>> t = np.linspace(0, 10, 101)
    >>> sim = types.SimpleNamespace(t=t, y=np.column_stack([0.01 * np.sin(t), t]))
    >>> check_pendulum_upright(sim).passed
    True
    >>> check_pendulum_upright(sim, bound=0.005).passed
    False
    """
    if sim is None:
        return _not_attempted("your simulation")
    t, y = _signal(sim, "y", finite=False)     # a blown-up run is a verdict, not an error
    bound = as_positive_float(bound, "bound")
    angle = _index(angle, "angle", y.shape[1], "an output")
    th = y[:, angle]
    if not np.all(np.isfinite(th)):
        k = int(np.argmax(~np.isfinite(th)))
        return Feedback(False, f"the simulation blew up at t = {t[k]:.3g} s (the angle "
                               "is no longer finite): the loop is unstable.")
    k = int(np.argmax(np.abs(th)))
    peak = float(abs(th[k]))
    if peak > 10 * np.pi:
        # five turns and more: not a pendulum that fell over but a loop that
        # diverges; the weights are not the first suspect, the loop itself is
        k = int(np.argmax(np.abs(th) > 10 * np.pi))
        return Feedback(False, (
            f"the loop is unstable: the pendulum angle grows without bound (past five "
            f"turns at t = {t[k]:.3g} s). Check that the controller you simulate still "
            "stabilises the loop it runs in: a sampling period too long for the loop's "
            "crossover, a controller reduced to too few states, or a sign or channel "
            "mix-up in how it is connected."))
    if peak > np.pi / 2:
        return Feedback(False, (
            f"the pendulum fell: its angle reaches {np.degrees(peak):.0f} degrees at "
            f"t = {t[k]:.3g} s. The controller did not keep it up; it was designed for "
            "the linearised pendulum and the loop has left that model. Weight the "
            "angle more (W_c on theta), ask less of the arm, or make the fault smaller."))
    if peak > bound:
        return Feedback(False, (
            f"the pendulum angle reaches {peak:.3g} rad ({np.degrees(peak):.1f} degrees) "
            f"at t = {t[k]:.3g} s, beyond {bound:g} rad: outside the range where the "
            "linearised model of the design holds (sin(theta) = theta within 0.2 % up "
            "to 0.1 rad). Weight the angle more (W_c on theta) or ask less of the arm."))
    return Feedback(True, (
        f"the pendulum stays upright: largest angle {peak:.3g} rad "
        f"({np.degrees(peak):.2f} degrees) at t = {t[k]:.3g} s, within {bound:g} rad."))


def check_no_reference_alarm(sim, threshold, reference_time, window, *,
                             alarms=None) -> Feedback:
    """Does no alarm react to the reference change at ``reference_time``?

    Within ``window`` seconds after the change, each alarm's deviation from
    its value just before the change, ``|a(t) - a(t_ref-)|``, must stay at or
    below its threshold. (The deviation, not ``|a|`` itself, so that an alarm
    that tracks a fault still present at the reference change is judged by
    what the reference does to it.) A violation is the false alarm on a
    reference change of thesis 6.4, Figure 35.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
        The simulation, with alarms ``sim.a``.
    threshold : float or array_like
        One threshold, or one per alarm (> 0).
    reference_time : float
        Time of the reference change (s).
    window : float
        How long after the change to look (s, > 0).
    alarms : sequence of int, optional
        Which alarm columns to judge (default: all).

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np, types
    >>> t = np.linspace(0, 10, 1001)
    >>> sim = types.SimpleNamespace(t=t, a=0.5 * np.exp(-(t - 6) ** 2)[:, None])
    >>> check_no_reference_alarm(sim, 1.0, 5.0, 2.0).passed
    True
    >>> check_no_reference_alarm(sim, 0.3, 5.0, 2.0).passed
    False
    """
    if sim is None:
        return _not_attempted("your simulation")
    t, a = _signal(sim, "a")
    n_a = a.shape[1]
    try:
        thr = np.broadcast_to(np.asarray(threshold, float).ravel()
                              if np.ndim(threshold) else float(threshold), (n_a,))
    except (TypeError, ValueError):
        raise ValueError(f"Parameter threshold should be a positive number or one per "
                         f"alarm ({n_a}), but got {describe(threshold)}.") from None
    if not np.all(np.isfinite(thr)) or np.any(thr <= 0):
        raise ValueError(f"Parameter threshold should be finite and > 0, but got "
                         f"{describe(threshold)}.")
    try:
        t_ref = float(reference_time)
    except (TypeError, ValueError):
        raise TypeError(f"Parameter reference_time should be a time in seconds, but "
                        f"got {describe(reference_time)}.") from None
    if not t[0] <= t_ref < t[-1]:
        raise ValueError(f"Parameter reference_time = {t_ref:g} is outside the "
                         f"simulation, which runs from {t[0]:g} to {t[-1]:g} s.")
    window = as_positive_float(window, "window")
    chans = range(n_a) if alarms is None else [
        _index(k, "alarms[...]", n_a, "an alarm") for k in alarms]
    before = t < t_ref
    base = a[before][-1] if before.any() else np.zeros(n_a)
    mask = (t >= t_ref) & (t <= t_ref + window)
    dev = np.abs(a[mask] - base)
    tt = t[mask]
    problems, facts = [], []
    for k in chans:
        over = dev[:, k] > thr[k]
        peak = float(dev[:, k].max())
        if over.any():
            i = int(np.argmax(over))
            problems.append(
                f"alarm {k + 1} crosses its threshold {thr[k]:.3g} at t = {tt[i]:.4g} s, "
                f"{tt[i] - t_ref:.3g} s after the reference change (it moves by "
                f"{peak:.3g}, {100 * peak / thr[k]:.3g} % of the threshold)")
        else:
            facts.append(f"alarm {k + 1} moves by at most {peak:.3g} "
                         f"({100 * peak / thr[k]:.2g} % of its threshold)")
    if problems:
        return Feedback(False, (
            "; ".join(problems) + ": a false alarm on a reference change (thesis 6.4, "
            "Figure 35). The control part drives the plant hard, and the model error "
            "(an uncertain gain) makes the measurements differ from what the nominal "
            "model predicts in the band of W_d, which the alarm reads as a fault. "
            "Weight the control less (W_c smaller or slower), or move W_d to lower "
            "frequencies (thesis 6.2.2)."))
    return Feedback(True, (
        f"no alarm in the {window:g} s after the reference change at t = {t_ref:g} s: "
        + "; ".join(facts) + "."))


# ----------------------------------------------------------------------------
# chapter 09 (thesis 6.3.1): low-frequency diagnosis
# ----------------------------------------------------------------------------

def check_low_frequency_tracking(sim, window, *, alarm: int = 0, fault: int = 0,
                                 level=None, rtol: float = 0.15) -> Feedback:
    """Does the alarm follow the fault's *level* during ``window``?

    Low-frequency diagnosis (thesis 6.3.1, ``W_d`` a low pass) asks the alarm
    to track the fault at all times, not only its changes. In ``window`` the
    alarm must stay within ``rtol`` (relative) of ``level``, by default the
    mean of the fault signal there, at every sample.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
        The simulation, with faults ``sim.f`` and alarms ``sim.a``.
    window : (float, float)
        Time interval (s) where the fault is (nearly) constant.
    alarm, fault : int, optional
        Columns of ``sim.a`` and ``sim.f``.
    level : float, optional
        The alarm level the fault should give (default: the fault's mean in
        the window).
    rtol : float, optional
        Allowed relative deviation of the alarm from ``level``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np, types
    >>> t = np.linspace(0, 50, 501)
    >>> f = np.clip((t - 5) / 10, 0, 1)[:, None]
    >>> run = types.SimpleNamespace(t=t, f=f, a=0.95 * f)
    >>> check_low_frequency_tracking(run, (25, 50)).passed
    True
    >>> check_low_frequency_tracking(types.SimpleNamespace(t=t, f=f, a=0 * f), (25, 50)).passed
    False
    """
    if sim is None:
        return _not_attempted("your simulation")
    t, a = _signal(sim, "a")
    _, f = _signal(sim, "f")
    alarm = _index(alarm, "alarm", a.shape[1], "an alarm")
    fault = _index(fault, "fault", f.shape[1], "a fault column")
    lo, hi, mask = _window(window, t)
    rtol = _rtol(rtol)
    if level is None:
        target = float(np.mean(f[mask, fault]))
        if target == 0:
            raise ValueError(f"The fault column {fault} is zero in the window "
                             f"({lo:g}, {hi:g}); choose a window where the fault is "
                             "present, or give level.")
    else:
        try:
            target = float(level)
        except (TypeError, ValueError):
            raise TypeError(f"Parameter level should be a number, but got "
                            f"{describe(level)}.") from None
        if not np.isfinite(target) or target == 0:
            raise ValueError(f"Parameter level should be finite and nonzero, but got "
                             f"{target!r}.")
    aw = a[mask, alarm]
    mean = float(aw.mean())
    dev = np.abs(aw - target) / abs(target)
    k = int(np.argmax(dev))
    gain = getattr(getattr(sim, "scenario", None), "input_gain", 1.0)
    model_note = ""
    if np.ndim(gain) == 0 and float(gain) != 1.0:
        g = float(gain)
        model_note = (f" Part of a steady offset is the model error: with an input gain "
                      f"of {g:g} on the plant, an alarm that explains the measurements "
                      f"with the nominal model settles near f/{g:g} = {1 / g:.2f} f.")
    if abs(mean) < 0.25 * abs(target):
        return Feedback(False, (
            f"alarm {alarm + 1} averages {mean:.3g} over {lo:g} to {hi:g} s while the "
            f"fault asks for {target:.3g}: it reacts to the fault's changes only, not "
            "to its level. That is what a band-pass W_d does (thesis 6.2.1); a "
            "low-pass W_d lets the alarm track the fault at low frequency "
            "(thesis 6.3.1), which works when the uncertainty is mild, as with the "
            "numerator-denominator model."))
    if dev[k] > rtol:
        return Feedback(False, (
            f"alarm {alarm + 1} is {dev[k]:.0%} off the level {target:.3g} at "
            f"t = {t[mask][k]:.3g} s (mean {mean:.3g} over {lo:g} to {hi:g} s; allowed "
            f"{rtol:.0%}): it does not settle on the fault's level. Widen the band of "
            "W_d at low frequency or give the fault more weight (W_f)." + model_note))
    return Feedback(True, (
        f"alarm {alarm + 1} stays within {dev.max():.0%} of {target:.3g} from {lo:g} to "
        f"{hi:g} s (mean {mean:.3g}, allowed {rtol:.0%}): it tracks the fault's level."
        + model_note))


# ----------------------------------------------------------------------------
# chapter 10 (thesis 6.4): the tradeoff
# ----------------------------------------------------------------------------

def _same_weight(A, B, name):
    """True when two weights (SISO systems or lists per channel) agree on a grid."""
    As = list(A) if isinstance(A, (list, tuple)) else [A]
    Bs = list(B) if isinstance(B, (list, tuple)) else [B]
    # one weight stands for the same weight on every channel
    if len(As) == 1 and len(Bs) > 1:
        As = As * len(Bs)
    elif len(Bs) == 1 and len(As) > 1:
        Bs = Bs * len(As)
    if len(As) != len(Bs):
        return False
    for i, (x, y) in enumerate(zip(As, Bs)):
        X = as_statespace(x, f"design.weights[{name!r}]")
        Y = as_statespace(y, f"keep[{name!r}]")
        if (X.ninputs, X.noutputs) != (Y.ninputs, Y.noutputs):
            return False
        w = _grid(X, Y, num=100)
        hx, hy = freqresp(X, w), freqresp(Y, w)
        fin = np.isfinite(hx).all(axis=(1, 2)) & np.isfinite(hy).all(axis=(1, 2))
        if np.abs(hx[fin] - hy[fin]).max() > 1e-9 * max(np.abs(hy[fin]).max(), 1e-300):
            return False
    return True


def check_tradeoff_choice(design, *, keep=None, max_delay: float = 1.0,
                          max_false_alarms: int = 0, bound: float = 0.1) -> Feedback:
    """Does a choice of weights give good control *and* good diagnosis?

    Designs the controller (one H-infinity synthesis, about a second for a
    pendulum design; a :class:`~fourdof_edu.designs.DesignResult` is used as
    it is), simulates the design's thesis scenario, scores the alarms with
    :func:`fourdof_edu.diagnosis.alarm_metrics` and asks for

    * every tracked fault detected within ``max_delay`` seconds,
    * no false alarm on a reference change (thesis 6.4, Figure 35) and at
      most ``max_false_alarms`` other false alarms,
    * for a pendulum design, the pendulum within ``bound`` rad of upright,
    * the weights named in ``keep`` unchanged (so that the tradeoff is not
      "solved" by giving up the control performance the exercise asks for).

    Parameters
    ----------
    design : fourdof_edu.designs.Design or fourdof_edu.designs.DesignResult
        The weights to judge (``designs.build(name, **weights)``), or a
        synthesised design.
    keep : dict, optional
        Weight name -> the weight (SISO system, number, or list per channel)
        that the design must still have.
    max_delay : float, optional
        Largest acceptable detection delay (s).
    max_false_alarms : int, optional
        Largest acceptable number of false alarms that are not reference alarms.
    bound : float, optional
        Largest acceptable pendulum angle (rad).

    Returns
    -------
    Feedback

    Examples
    --------
    >>> from fourdof_edu import designs
    >>> check_tradeoff_choice(designs.build('pendulum-input')).passed
    True
    >>> fb = check_tradeoff_choice(designs.build('pendulum-overweighted'))
    >>> fb.passed, 'reference change' in fb.message
    (False, True)
    """
    if design is None:
        return _not_attempted("your design, designs.build(name, **weights)")
    if isinstance(design, DesignResult):
        d, res = design.design, design
    elif isinstance(design, Design):
        d, res = design, None
    else:
        raise TypeError(f"Parameter design should be a Design (designs.build(...)) or "
                        f"a DesignResult, but got {describe(design)}.")
    max_delay = as_positive_float(max_delay, "max_delay")
    bound = as_positive_float(bound, "bound")
    if isinstance(max_false_alarms, bool) or not isinstance(max_false_alarms, numbers.Integral) \
            or max_false_alarms < 0:
        raise ValueError(f"Parameter max_false_alarms should be an integer >= 0, but "
                         f"got {describe(max_false_alarms)}.")
    if keep is not None:
        if not isinstance(keep, dict):
            raise TypeError(f"Parameter keep should be a dict weight name -> weight, "
                            f"but got {describe(keep)}.")
        for name, W in keep.items():
            if name not in d.weights:
                raise ValueError(f"Parameter keep names {name!r}, but design "
                                 f"{d.name!r} has the weights {', '.join(d.weights)}.")
            if not _same_weight(d.weights[name], W, name):
                return Feedback(False, (
                    f"you changed {name}, but the exercise asks you to keep it: the "
                    "point is to get this control performance and a good diagnosis at "
                    "the same time. Change the other weights."))
    kept = set(keep or ())
    if res is None:
        try:
            res = d.synthesize("hinf")
        except AssumptionError as err:
            return Feedback(False, f"these weights make the synthesis impossible. {err}")
        except SynthesisError as err:
            return Feedback(False, f"no controller could be verified for these weights: {err}")
    sim = d.simulate(res)
    thr = d.threshold(sim)
    m = alarm_metrics(sim, thr, alarm_for=d.alarm_for(sim.scenario),
                      ideal=d.ideal_alarm)
    problems, facts = [], []
    if d.spec.get("plant", "").startswith("pendulum"):
        up = check_pendulum_upright(sim, bound=bound)
        (facts if up.passed else problems).append(up.message.rstrip("."))
    for c in m.channels:
        k = c.channel + 1
        if c.reference_alarms:
            e = c.reference_alarms[0]
            # the advice must be one the task allows: with W_c kept, only W_d can move
            fix = ("the exercise keeps W_c, so move W_d to lower frequencies (thesis "
                   "6.2.2), where the reference response of the model error is small"
                   if "Wc" in kept else "make W_c smaller or slower, or move W_d to "
                   "lower frequencies (thesis 6.2.2)")
            problems.append(
                f"alarm {k} fires at t = {e.start:.4g} s on the reference change (peak "
                f"{e.peak:.3g}, threshold {c.threshold:.3g}): the control is emphasised "
                f"too much for this diagnosis (thesis 6.4, Figure 35); {fix}")
        if c.fault is None:
            continue
        if c.judged and c.detected and not c.tracking:
            # crossing the threshold is not yet diagnosis (issue 13 §2)
            problems.append(
                f"alarm {k} crosses its threshold but does not follow its fault: "
                "its shape or sign differs from the ideal alarm W_d f; the "
                "diagnosis weight does not dominate the band where the fault acts")
        if c.missed:
            problems.append(
                f"alarm {k} never detects its fault (peak {c.peak_while_fault:.3g} while "
                f"the fault is present, threshold {c.threshold:.3g}): the diagnosis "
                "weight W_d is too small against the others, or in the wrong band")
        elif c.detection_delay is not None and c.detection_delay > max_delay:
            problems.append(
                f"alarm {k} detects its fault after {c.detection_delay:.3g} s, later "
                f"than the required {max_delay:g} s: diagnosis at lower frequencies is "
                "slower; move W_d up in frequency or raise it")
        elif c.detection_delay is not None:
            facts.append(f"alarm {k} detects its fault after {c.detection_delay:.3g} s")
    n_false = sum(len(c.false_alarms) for c in m.channels)
    if n_false > max_false_alarms:
        first = min((e for c in m.channels for e in c.false_alarms), key=lambda e: e.start)
        problems.append(
            f"{n_false} false alarm(s) without a fault (first at t = {first.start:.4g} s "
            f"on alarm {first.channel + 1}; allowed {max_false_alarms})")
    if not any(c.reference_alarms for c in m.channels):
        facts.append("no alarm on the reference change")
    if problems:
        return Feedback(False, "; ".join(problems) + ".")
    return Feedback(True, (
        f"{'; '.join(facts)} (H-infinity design, gamma {res.gamma:.4g}, mu "
        f"{res.mu_peak:.3g}): control and diagnosis both meet the requirements."))


# ----------------------------------------------------------------------------
# chapter 11 (thesis 4.5, 6.5): reduction and sampling
# ----------------------------------------------------------------------------

def _mu_peak(value, name, blk, omega):
    """Peak of mu from a number, a MuResult or a closed loop (then also its poles)."""
    if isinstance(value, MuResult):
        return float(np.max(value.upper)), None
    if isinstance(value, (control.StateSpace, control.TransferFunction)):
        if blk is None or omega is None:
            raise ValueError(f"Parameter {name} is a closed loop: give blk and omega so "
                             "that mu can be computed from it.")
        CL = as_statespace(value, name)
        bad = _unstable(CL)
        if bad.size:
            return np.nan, bad
        return float(np.max(mussv(CL, blk, omega).upper)), None
    return _size(value, name, "a mu peak (number), a MuResult or a closed loop",
                 "a mu peak"), None


def check_reduced_controller(full, reduced, mu_full, mu_reduced, *,
                             tol: float = 0.05, blk=None, omega=None) -> Feedback:
    """Is ``reduced`` a smaller controller that keeps the robust performance?

    Thesis 4.5 and 6.5: H-infinity and DK controllers are of high order and
    must be reduced before they can be sampled and implemented. A reduction
    is good when the order drops and the peak of mu over frequency rises by
    at most ``tol`` (relative). When closed loops are given, mu is computed
    from them with :func:`fourdof_edu.mu.mussv` on ``omega``, and the reduced
    loop must be stable first: mu on a frequency grid of an unstable loop is
    a finite, meaningless number.

    Parameters
    ----------
    full, reduced : control.StateSpace or FourDOF
        The controllers (the order is the number of states).
    mu_full, mu_reduced : float, MuResult or control.StateSpace
        The mu peak of each closed loop, its MuResult, or the closed loop
        itself (then ``blk`` and ``omega`` are needed).
    tol : float, optional
        Largest acceptable relative increase of the mu peak.
    blk, omega : optional
        Block structure and frequency grid for closed-loop arguments.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import numpy as np, control
    >>> K6 = control.ss(-np.diag([1.0, 2, 3, 4, 5, 6]), np.ones((6, 1)), np.ones((1, 6)), 0)
    >>> K3 = control.ss(-np.diag([1.0, 2, 3]), np.ones((3, 1)), np.ones((1, 3)), 0)
    >>> check_reduced_controller(K6, K3, 0.83, 0.85).passed      # +2.4 %
    True
    >>> check_reduced_controller(K6, K3, 0.83, 0.95).passed      # +14 %
    False
    """
    if reduced is None or mu_reduced is None:
        return _not_attempted("your reduced controller")
    Kf = as_statespace(full.K if isinstance(full, FourDOF) else full, "full")
    Kr = as_statespace(reduced.K if isinstance(reduced, FourDOF) else reduced, "reduced")
    if (Kf.ninputs, Kf.noutputs) != (Kr.ninputs, Kr.noutputs):
        raise ValueError(f"Parameter reduced has {Kr.ninputs} inputs and {Kr.noutputs} "
                         f"outputs but the full controller has {Kf.ninputs} and "
                         f"{Kf.noutputs}; a reduced controller replaces it one for one.")
    tol = _rtol(tol, "tol")
    mf, bad_f = _mu_peak(mu_full, "mu_full", blk, omega)
    if bad_f is not None:
        raise ValueError(f"Parameter mu_full is an unstable closed loop (pole at "
                         f"{_fmt_s(bad_f[0])}); the full controller should stabilise it.")
    mr, bad_r = _mu_peak(mu_reduced, "mu_reduced", blk, omega)
    nf, nr = Kf.nstates, Kr.nstates
    if nr >= nf:
        return Feedback(False, f"the reduced controller has {nr} states and the full one "
                               f"{nf}: nothing was reduced.")
    if bad_r is not None:
        return Feedback(False, (
            f"the closed loop with the reduced controller is unstable (pole at "
            f"{_fmt_s(bad_r[0])}): mu evaluated on a frequency grid would give a finite "
            "number that means nothing for an unstable loop. The reduction removed "
            "dynamics the loop needs (often near the crossover frequency); keep more "
            "states, and keep any unstable part of the controller whole."))
    if mr > mf * (1 + tol):
        return Feedback(False, (
            f"mu rises from {mf:.4g} to {mr:.4g} ({mr / mf - 1:+.1%}, allowed "
            f"{tol:.0%}): the order-{nr} controller loses robust performance. Keep more "
            "states (look where the Hankel singular values drop) or reduce with a "
            "frequency weighting that stresses the crossover region."))
    p = np.abs(_poles(Kr))
    spread = (f"; its poles span |p| = {p.min():.2g} to {p.max():.2g} rad/s"
              if p.size else "")
    return Feedback(True, (
        f"order {nf} -> {nr}, mu {mf:.4g} -> {mr:.4g} ({mr / mf - 1:+.2%}, within "
        f"{tol:.0%}){spread}."))


def check_sampling_period(Ts, bandwidth, *, low: float = 0.05,
                          high: float = 0.2) -> Feedback:
    """Is the sampling period ``Ts`` sensible for a loop with crossover ``bandwidth``?

    The rule of thumb used in the course: ``low <= omega_c Ts <= high``, i.e.
    20 to 5 samples per radian of the crossover frequency ``omega_c``
    (0.05 to 0.2 by default). The zero-order hold delays the control signal
    by about ``Ts/2``, a phase loss of ``omega_c Ts / 2`` rad at crossover
    (1.4 to 5.7 degrees inside the rule), which eats into the phase margin
    when ``Ts`` is too long; much shorter periods cost computation and
    crowd the discrete poles at ``z = 1``, where the controller's
    coefficients become ill-conditioned.

    Parameters
    ----------
    Ts : float
        Sampling period (s).
    bandwidth : float
        Crossover frequency of the loop (rad/s).
    low, high : float, optional
        The limits of the rule on ``omega_c Ts``.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_sampling_period(0.01, 10.0).passed       # omega_c Ts = 0.1
    True
    >>> check_sampling_period(0.1, 10.0).passed        # omega_c Ts = 1
    False
    """
    if Ts is None:
        return _not_attempted("your sampling period Ts (seconds)")
    Ts = as_positive_float(Ts, "Ts")
    wc = as_positive_float(bandwidth, "bandwidth")
    low = as_positive_float(low, "low")
    high = as_positive_float(high, "high")
    if not low < high:
        raise ValueError(f"Parameters low = {low!r} and high = {high!r}: low should be "
                         "below high.")
    x = wc * Ts
    lag = np.degrees(x / 2)
    rule = f"the rule is {low:g} <= omega_c Ts <= {high:g}"
    if x > high:
        return Feedback(False, (
            f"omega_c Ts = {x:.3g} is too large: the zero-order hold delays the control "
            f"by about Ts/2, a phase loss of {lag:.1f} degrees at crossover that eats "
            f"into the phase margin (an unstable plant like the pendulum can lose "
            f"stability altogether); {rule}, so sample {_about(x / high)} faster at "
            "least."))
    if x < low:
        return Feedback(False, (
            f"omega_c Ts = {x:.3g} is smaller than needed: the phase loss is only "
            f"{lag:.2f} degrees, but the computer does {_about(low / x)} more work "
            "than necessary and the discrete poles crowd at z = 1, where the "
            f"controller's coefficients become ill-conditioned; {rule}."))
    return Feedback(True, (
        f"omega_c Ts = {x:.3g}: the zero-order hold costs about {lag:.1f} degrees of "
        f"phase at crossover; {rule}."))


# ----------------------------------------------------------------------------
# chapter 08 (thesis 6.2.1): the test scenario itself
# ----------------------------------------------------------------------------

def check_fault_scenario(scenario, *, location: str, channel: int, time: float,
                         size: float, abrupt: bool = True, input_gain=None,
                         reference=None, t_end=None, dt=None) -> Feedback:
    """Is ``scenario`` the test that was asked for?

    A simulation only answers the question its scenario asks. The fault is
    judged by where it acts (``location``, ``channel``, additive), when it
    starts (``time``), how large it ends (``size``) and, with ``abrupt``,
    whether it jumps to its full size at once (a step) rather than rising
    gradually (a ramp, the slow fault that the thesis tested). The plant
    perturbation, the reference step and the length of the run are compared
    when given. The message names each difference in terms of what the test
    would then show; it gives directions and rounded sizes, not the
    numbers of the task.

    Parameters
    ----------
    scenario : fourdof_edu.simulate.Scenario or None
        The student's scenario (``None``: not attempted yet).
    location : {'actuator', 'sensor'}
        Where the fault should act.
    channel : int
        The 0-based input or output of the fault.
    time : float
        When the fault should start (s).
    size : float
        Its final value.
    abrupt : bool, optional
        The fault should reach its final value at ``time`` (a step).
    input_gain : float, optional
        The required input gain perturbation of the plant.
    reference : (float, float), optional
        ``(time, size)`` of a step on reference channel 0.
    t_end, dt : float, optional
        Required length of the run and output sample period.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> from fourdof_edu.simulate import Scenario, Fault, step, ramp
    >>> ok = Scenario(t_end=50, dt=0.01, faults=(Fault('actuator', 0, step(5, 1.5)),))
    >>> check_fault_scenario(ok, location='actuator', channel=0, time=5, size=1.5).passed
    True
    >>> slow = Scenario(t_end=50, dt=0.01, faults=(Fault('actuator', 0, ramp(5, 15, 1.5)),))
    >>> fb = check_fault_scenario(slow, location='actuator', channel=0, time=5, size=1.5)
    >>> fb.passed, 'ramp' in fb.message
    (False, True)
    """
    if location not in ("actuator", "sensor"):
        raise ValueError(f"Parameter location should be 'actuator' or 'sensor', but "
                         f"got {location!r}.")
    if scenario is None:
        return _not_attempted("your Scenario(...)")
    if not isinstance(scenario, Scenario):
        raise TypeError(f"Parameter scenario should be a fourdof_edu.simulate.Scenario, "
                        f"but got {describe(scenario)}.")
    time = float(time)
    size = float(size)
    problems = []
    faults = scenario.faults
    if not faults:
        problems.append("the scenario has no fault: the run would show how the loop "
                        "tracks the reference, but not whether the alarm detects "
                        "anything")
    elif len(faults) > 1:
        problems.append(f"the scenario has {len(faults)} faults: with several faults "
                        "at once you cannot tell which one an alarm answers; the test "
                        "asks for one")
    else:
        f = faults[0]
        if f.location != location:
            if location == "actuator":
                problems.append(
                    f"your fault acts on sensor {f.channel + 1}: it is added to the "
                    "measurement, so it only corrupts what the controller sees, and the "
                    "plant itself is never pushed. The test asks for an actuator fault, "
                    "added to the control signal at the plant input: it moves the "
                    "pendulum and the controller has to fight it. Use "
                    "Fault('actuator', ...)")
            else:
                problems.append(
                    f"your fault acts on actuator {f.channel + 1} (the plant input); "
                    "the test asks for a sensor fault, added to a measurement")
        elif f.channel != channel:
            problems.append(f"your fault acts on {location} {f.channel + 1}; the test "
                            f"asks for {location} {channel + 1}")
        if f.kind != "additive":
            problems.append("your fault is multiplicative (it scales the signal, so it "
                            "vanishes whenever the signal is zero); the test asks for an "
                            "additive fault")
        t_stop = float(scenario.t_end)
        tt = np.linspace(0.0, t_stop, 20001)
        sig = np.asarray(f.signal(tt), float) if callable(f.signal) else \
            np.full_like(tt, float(f.signal))
        final = float(sig[-1])
        moving = np.flatnonzero(np.abs(sig) > 1e-12 * max(abs(size), 1.0))
        if moving.size == 0:
            problems.append("your fault signal is zero during the whole run")
        else:
            onset = float(tt[moving[0]])
            tol_t = max(1e-9, 2 * (tt[1] - tt[0]))
            if abs(onset - time) > tol_t:
                problems.append(
                    f"your fault starts {'later' if onset > time else 'earlier'} than "
                    "the test asks (" + ("the loop gets no time to settle on the "
                                         "reference before it" if onset < time else
                                         "part of the run is wasted") + ")")
            if abs(final - size) > 1e-9 * max(abs(size), 1.0):
                problems.append(_size_mismatch(final, size))
            if abrupt:
                # time from the onset until 90 % of the final value
                reach = np.flatnonzero(np.abs(sig) >= 0.9 * abs(final)) if final else []
                rise = float(tt[reach[0]]) - onset if len(reach) else np.inf
                if rise > max(float(scenario.dt), tol_t):
                    problems.append(
                        f"your fault rises gradually, taking {rise:.2g} s to reach 90 % "
                        "of its size: that is a ramp, the slow fault the thesis already "
                        "tested. An abrupt fault jumps to its full size at one instant "
                        "(a step); that is the harder test, because the jump kicks the "
                        "pendulum before the controller can react")
    if input_gain is not None:
        g = np.asarray(scenario.input_gain, float)
        if not np.allclose(g, float(input_gain), rtol=1e-9, atol=0):
            if np.allclose(g, 1.0):
                problems.append(
                    "the plant is nominal (input gain 1): the controller would face "
                    "exactly the model it was designed for. The test asks for the "
                    "thesis' model error, an extra gain on the plant input "
                    "(input_gain), which is what makes a reference change look like "
                    "a fault")
            else:
                problems.append("the input gain differs from the thesis' model error "
                                f"({'more' if g.max() > input_gain else 'less'} than "
                                "asked)")
    if reference is not None:
        r_time, r_size = (float(x) for x in reference)
        refs = scenario.reference
        if not refs:
            problems.append("the scenario has no reference change, so it cannot show "
                            "whether the alarm stays quiet when the operator moves the "
                            "set point")
        else:
            r = refs[0]
            tt = np.array([0.0, r_time - 1e-6, r_time, float(scenario.t_end)])
            rv = np.asarray(r(tt), float) if callable(r) else np.full(4, float(r))
            if not (abs(rv[0]) < 1e-12 and abs(rv[1]) < 1e-9
                    and abs(rv[2] - r_size) < 1e-9 and abs(rv[3] - r_size) < 1e-9):
                problems.append("the reference is not the step the test asks for "
                                "(check its time and size: step(time, size))")
    if t_end is not None and abs(float(scenario.t_end) - float(t_end)) > 1e-9:
        problems.append(f"the run is {'shorter' if scenario.t_end < t_end else 'longer'} "
                        "than asked" + (": it ends before everything the test looks at "
                                        "has happened" if scenario.t_end < t_end else ""))
    if dt is not None and abs(float(scenario.dt) - float(dt)) > 1e-12:
        problems.append(f"the output sample period is {'coarser' if scenario.dt > dt else 'finer'} "
                        "than asked" + (": a detection delay is measured in these "
                                        "samples" if scenario.dt > dt else ""))
    if problems:
        return Feedback(False, "; ".join(problems) + ".")
    return Feedback(True, (
        f"the scenario is the test asked for: an {'abrupt ' if abrupt else ''}additive "
        f"{location} fault on channel {channel + 1} of size {size:g} from t = {time:g} s"
        + (f", an input gain of {float(input_gain):g}" if input_gain is not None else "")
        + (f", a reference step at t = {reference[0]:g} s" if reference is not None else "")
        + "."))


# ----------------------------------------------------------------------------
# "the largest value that still works" (chapters 08, 11)
# ----------------------------------------------------------------------------

def _verdict(result):
    """``(ok, message)`` from a Feedback, a DetectionCheck or a bool."""
    if isinstance(result, (bool, np.bool_)):
        return bool(result), ""
    for field in ("passed", "ok"):
        if hasattr(result, field):
            return bool(getattr(result, field)), str(getattr(result, "message", ""))
    raise TypeError(f"The function given as works should return a Feedback, a "
                    f"DetectionCheck or a bool, but it returned {describe(result)}.")


def check_largest(value, works, *, step: float, name: str = "value",
                  unit: str = "") -> Feedback:
    """Is ``value`` the largest value (to ``step``) for which ``works`` holds?

    A question of the form "find the largest noise level / fault / gain that
    still meets the requirement" has two halves, and both are checked:
    ``works(value)`` must hold (the requirement is met), and
    ``works(value + step)`` must fail (a value one step larger is too
    much). Each is one run of the experiment that ``works`` performs.

    Parameters
    ----------
    value : float or None
        The student's value (``None``: not attempted yet).
    works : callable
        ``works(x)`` runs the experiment at ``x`` and returns a Feedback, a
        DetectionCheck (``.ok``) or a bool.
    step : float
        The resolution asked for (> 0).
    name, unit : str, optional
        What the value is, for the message (e.g. ``'noise level'``, ``'rad'``).

    Returns
    -------
    Feedback

    Examples
    --------
    >>> check_largest(2.0, lambda x: x <= 2.05, step=0.1).passed
    True
    >>> fb = check_largest(1.5, lambda x: x <= 2.05, step=0.1)
    >>> fb.passed, 'not yet the largest' in fb.message
    (False, True)
    """
    if value is None:
        return _not_attempted(f"your {name}")
    if not callable(works):
        raise TypeError(f"Parameter works should be a function of the value, but got "
                        f"{describe(works)}.")
    step = as_positive_float(step, "step")
    try:
        x = as_float(value, "value")     # refuses True and "1.5"
    except TypeError:
        raise TypeError(f"Parameter value should be a number (your {name}), but got "
                        f"{describe(value)}.") from None
    if not np.isfinite(x):
        raise ValueError(f"Parameter value is {x!r}; give a finite {name}"
                         f"{_NAN_HINT if np.isnan(x) else ''}.")
    u = f" {unit}" if unit else ""
    ok, msg = _verdict(works(x))
    if not ok:
        return Feedback(False, (
            f"at your {name} of {x:g}{u} the requirement already fails: {msg} "
            f"The largest {name} that works is smaller: go down."))
    ok_up, _ = _verdict(works(x + step))
    if ok_up:
        return Feedback(False, (
            f"your {name} of {x:g}{u} works, but so does {x + step:g}{u}: yours is "
            f"not yet the largest (to {step:g}{u}). Go up until the requirement fails, "
            "then step back."))
    return Feedback(True, (
        f"{x:g}{u} works and {x + step:g}{u} does not: the largest {name} to "
        f"{step:g}{u}. {msg}"))


# ----------------------------------------------------------------------------
# chapter 07 (thesis 5.1): predicting mu from the weights
# ----------------------------------------------------------------------------

def check_mu_prediction(predicted, mu_peak, Wd, *, scale=None,
                        rtol: float = 0.03, plant=None) -> Feedback:
    """Does the predicted mu peak agree with the computed one, and for the right reason?

    In the incomplete article setup (thesis 5.1) the unweighted noise is as
    large as the fault and enters where the fault's effect shows, so no
    controller gets mu below ``sup_w |W_d| / sqrt(1 + sigma_min(G)^2)``
    (chapter 07); the DK-iteration reaches that bound, which for this
    process is the peak of ``|W_d|`` to four digits (``sigma_min(G)`` stays
    below 0.011). A prediction is compared with the computed ``mu_peak``
    (from the DK-iteration of the scaled design) and, when it is off, with
    the numbers the usual slips give: the mu of the design before ``W_d``
    was scaled, a scale applied twice, or a value below the bound
    (impossible for any controller).

    Parameters
    ----------
    predicted : float or None
        The student's prediction (``None``: not attempted yet).
    mu_peak : float, MuResult or DesignResult
        The computed peak of mu of the design with the scaled ``W_d``.
    Wd : control.StateSpace or control.TransferFunction
        The (scaled) diagnosis weight of that design.
    scale : float, optional
        The factor by which ``W_d`` was scaled.
    rtol : float, optional
        Allowed relative difference.
    plant : control.StateSpace, optional
        The process G; with it the bound uses ``sigma_min(G)``, without it
        the peak of ``|W_d|`` (the bound for a process with tiny
        ``sigma_min``).

    Returns
    -------
    Feedback

    Examples
    --------
    >>> import fourdof_edu as fd
    >>> Wd = fd.nd2sys([2.0, 0], [1, 1, 1])           # peak 2 at 1 rad/s
    >>> check_mu_prediction(2.0, 2.01, Wd).passed
    True
    >>> check_mu_prediction(0.8, 2.01, Wd, scale=2.5).passed
    False
    """
    if predicted is None:
        return _not_attempted("your predicted mu peak (a number)")
    x = as_positive_float(predicted, "predicted")
    if isinstance(mu_peak, MuResult):
        mu = float(np.max(mu_peak.upper))
    elif hasattr(mu_peak, "mu_peak"):
        mu = float(mu_peak.mu_peak)
    else:
        mu = as_positive_float(mu_peak, "mu_peak")
    W = as_statespace(Wd, "Wd")
    w = _grid(W, num=2000)
    mag = _sigma_max(freqresp(W, w))
    if plant is not None:
        Gs = freqresp(as_statespace(plant, "plant"), w)
        smin = np.linalg.svd(Gs, compute_uv=False)[..., -1]
        mag = mag / np.sqrt(1 + smin ** 2)
    peak = float(np.nanmax(mag))
    what = "the bound |W_d| / sqrt(1 + sigma_min(G)^2)" if plant is not None else "the peak of |W_d|"
    if abs(x - mu) <= rtol * mu:
        return Feedback(True, (
            f"predicted {x:.4g}, computed {mu:.4g}: mu sits on {what} ({peak:.4g}), "
            "the cost of an alarm that cannot see the fault through noise of the same size "
            "in the process' weak direction."))
    head = f"your prediction is {_about((x - mu) / mu)} {'above' if x > mu else 'below'} the computed mu: "
    if scale is not None:
        k = as_positive_float(scale, "scale")
        if abs(x * k - mu) <= rtol * mu:
            return Feedback(False, head + (
                "it is the mu of the design before W_d was scaled. mu is not fixed by "
                "the plant alone here: the bound it sits on is proportional to |W_d|, "
                "so scaling W_d scales mu."))
        if abs(x - k * mu) <= rtol * mu or abs(x * k - mu * k * k) <= rtol * mu * k:
            return Feedback(False, head + (
                "the scale has been applied twice: W_d(a - f) is linear in W_d, so its "
                "cost grows by the factor once."))
    if x < peak * (1 - rtol):
        return Feedback(False, head + (
            f"it is below {what}, which no controller can beat here: whatever the alarm "
            "does with y = G f + n, the diagnosis error in the weak direction of G stays "
            "at least 1 / sqrt(1 + sigma_min^2) times the fault."))
    return Feedback(False, head + (
        "look at what limits the design: where |W_d| peaks, can the alarm see the "
        "fault at all through the unweighted noise? What does W_d(a - f) cost then?"))


# ----------------------------------------------------------------------------
# the inline exercises of the chapters
# ----------------------------------------------------------------------------

def check_attempt(answer, judge, *, what: str = "your answer") -> Feedback:
    """Judge ``answer`` with ``judge`` once it is no longer the placeholder ``None``.

    The inline exercises of the chapters start with ``my_answer = None``;
    their check cell calls ``check_attempt(my_answer, judge)``, which reports
    "not attempted yet" (without running the experiment, and without an
    error, so that the chapter runs from top to bottom) until the student
    has answered, and then returns ``judge(answer)`` as a Feedback.

    Parameters
    ----------
    answer : object or None
        The student's answer.
    judge : callable
        ``judge(answer)`` returns a Feedback, a DetectionCheck (``.ok``) or a bool.
    what : str, optional
        What the answer is, for the "not attempted yet" message.

    Returns
    -------
    Feedback

    Examples
    --------
    >>> print(check_attempt(None, lambda x: x > 0, what="a positive number"))
    NOT YET: not attempted yet: replace None by a positive number and run the cell again.
    >>> check_attempt(3, lambda x: x > 0).passed
    True
    """
    if not callable(judge):
        raise TypeError(f"Parameter judge should be a function of the answer, but got "
                        f"{describe(judge)}.")
    if answer is None:
        return _not_attempted(what)
    ok, msg = _verdict(judge(answer))
    return Feedback(ok, msg or ("the requirement holds." if ok else
                                "the requirement does not hold."))


def run_answer(answer, run, *, what: str = "your answer"):
    """Run the experiment of an answer for the check cells, keeping why it failed.

    An exercise builds and simulates the student's answer in an ungraded
    cell; if that raises, every later check cell would only see a
    ``NameError`` (or a traceback with the grader's paths). This returns the
    result, or ``None`` with the reason in plain words, so each check cell
    can start with ``assert result is not None, why_not`` and report the real
    cause.

    Parameters
    ----------
    answer : object or None
        The student's answer (``None``: not attempted, ``run`` is not called).
    run : callable
        ``run()`` builds and runs the experiment of the answer.
    what : str, optional
        What the answer is, for the message ("your W_d").

    Returns
    -------
    value : object or None
        ``run()``, or ``None`` if the answer is missing or ``run()`` raised.
    why_not : str or None
        ``None`` on success, else what went wrong and what to do.

    Examples
    --------
    >>> run_answer(None, lambda: 1)
    (None, 'not attempted yet: replace None by your answer and run the cells again.')
    >>> value, why = run_answer(-1.0, lambda: 1 / 0, what="your weight")
    >>> value is None, why
    (True, 'your weight could not be used: ZeroDivisionError: division by zero. Fix it and run the cells from your answer on again.')
    """
    if not callable(run):
        raise TypeError(f"Parameter run should be a function without arguments, but got "
                        f"{describe(run)}.")
    if answer is None:
        return None, "not attempted yet: replace None by your answer and run the cells again."
    try:
        return run(), None
    # any error of the student's answer is reported, as text only (no traceback:
    # its file paths are the grader's, not the student's)
    except Exception as exc:       # noqa: BLE001
        reason = str(exc).strip().rstrip(".") or "no message"
        return None, (f"{what} could not be used: {type(exc).__name__}: {reason}. "
                      "Fix it and run the cells from your answer on again.")
