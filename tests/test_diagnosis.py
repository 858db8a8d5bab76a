"""Tests of fourdof_edu.diagnosis: alarm scoring, decision logic, observers.

The alarm tests use synthetic signals whose crossings are known in closed
form; the observer tests compare with python-control simulations
(``forced_response``), explicit matrix formulas on a frequency grid, the
matrix exponential, and SLICOT's Riccati solver (``control.lqe``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg
import control

from fourdof_edu.diagnosis import (
    AlarmMetrics, alarm_metrics, check_detection, decision_logic,
    observer_gain, observer_residual, residual_response,
    threshold_from_fault_free)
from fourdof_edu.plants import tyler_morari
from conftest import random_stable_ss


@dataclass(frozen=True)
class Run:
    """A stand-in for simulate.SimResult with only the fields we read."""
    t: np.ndarray
    r: np.ndarray
    f: np.ndarray
    a: np.ndarray
    fault_locations: tuple | None = None


def _ramp(t, t0, t1, height=1.0):
    return height * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def _pulse(t, center, width, height):
    """A triangular pulse: exceeds ``level`` on a known interval."""
    return height * np.clip(1 - np.abs(t - center) / width, 0.0, None)


# ----------------------------------------------------------------------------
# episodes and detection delay
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("t0, lag, slope, thr",
                         [(10.0, 0.0, 1.0, 0.25), (10.0037, 1.3, 0.2, 0.05),
                          (3.21, 0.5, 5.0, 2.0), (25.5, 4.0, 0.01, 0.003)])
def test_detection_delay_of_a_ramp_to_the_grid_resolution(t0, lag, slope, thr):
    dt = 0.01
    t = np.arange(0.0, 40.0, dt)
    f = np.clip(t - t0, 0.0, None)                       # ramp fault from t0
    a = slope * np.clip(t - t0 - lag, 0.0, None)         # alarm lags by `lag`
    m = alarm_metrics(Run(t, np.zeros_like(t), f, a), thr)
    exact = lag + thr / slope                            # |a| = thr here
    c = m.channels[0]
    assert c.detection_delay is not None and not c.missed
    # the first sample above threshold is at most one step after the crossing,
    # and the onset sample at most one step after t0
    assert abs(c.detection_delay - exact) <= 1.000001 * dt
    assert [e.kind for e in c.detections] == ["detection"]
    assert c.false_alarms == () and c.reference_alarms == ()
    assert c.detections[0].start == pytest.approx(t[np.argmax(a > thr)])


def test_episode_classification_on_a_constructed_run():
    dt = 0.05
    t = np.arange(0.0, 100.0 + dt / 2, dt)               # window = 10 s
    r = np.where(t >= 5.0, 1.0, 0.0)                     # reference step at 5
    f = _ramp(t, 20.0, 25.0) - _ramp(t, 40.0, 45.0)      # fault 20..45
    a = (_pulse(t, 2.0, 0.5, 2.0)                        # noise blip: false
         + _pulse(t, 7.0, 1.0, 2.0)                      # after r step: reference
         + _pulse(t, 23.0, 2.0, 2.0)                     # during the ramp: detection
         + _pulse(t, 47.0, 1.0, 2.0)                     # 2 s after the fault went: detection
         + _pulse(t, 70.0, 1.0, 2.0))                    # long after everything: false
    m = alarm_metrics(Run(t, r, f, a), 1.0)
    c = m.channels[0]
    starts = lambda eps: [round(e.start, 6) for e in eps]
    # each pulse exceeds 1 on (center - width/2, center + width/2)
    assert starts(c.false_alarms) == [1.8, 69.55]
    assert starts(c.reference_alarms) == [6.55]
    assert starts(c.detections) == [22.05, 46.55]
    assert [e.kind for e in c.false_alarms] == ["false", "false"]
    assert c.reference_alarms[0].kind == "reference"
    assert c.detections[0].stop == pytest.approx(23.95)
    assert c.detections[0].peak == pytest.approx(2.0)
    onset = t[np.argmax(f > 0)]                          # first nonzero sample
    assert onset == pytest.approx(20.05)
    assert c.detection_delay == pytest.approx(22.05 - onset)
    assert c.n_false_alarms == 3 and m.n_false_alarms == 3
    assert m.window == pytest.approx(10.0)
    # peaks while present (20.05 .. 55) and absent
    assert c.peak == pytest.approx(2.0)
    assert c.peak_while_fault == pytest.approx(2.0)
    assert c.peak_without_fault == pytest.approx(2.0)


def test_window_decides_between_reference_and_false():
    dt = 0.1
    t = np.arange(0.0, 60.0, dt)
    r = np.where(t >= 10.0, -1.0, 0.0)
    a = _pulse(t, 16.0, 1.0, 3.0)                        # 6 s after the step
    run = Run(t, r, np.zeros_like(t), a)
    assert alarm_metrics(run, 1.0, window=7.0).channels[0].reference_alarms
    c = alarm_metrics(run, 1.0, window=5.0).channels[0]
    assert not c.reference_alarms and len(c.false_alarms) == 1
    # default window: 10 % of the run (5.99 s) -> too short for 6 s
    assert alarm_metrics(run, 1.0).window == pytest.approx(0.1 * (t[-1] - t[0]))


def test_reference_change_against_fault_change_priority():
    dt = 0.1
    t = np.arange(0.0, 100.0, dt)
    # a step fault at 10 that stays; a reference step at 50
    f = np.where(t >= 10.0, 1.0, 0.0)
    r = np.where(t >= 50.0, 1.0, 0.0)
    # height 3: above 1 for |t - center| < 2/3 width
    a = _pulse(t, 52.0, 1.0, 3.0) + _pulse(t, 11.0, 0.5, 3.0)
    c = alarm_metrics(Run(t, r, f, a), 1.0, window=5.0).channels[0]
    # the fault is present but constant at 52 s and the reference changed
    # later than the fault: a false alarm on the reference change
    assert [e.start for e in c.reference_alarms] == [pytest.approx(51.4)]
    assert [e.start for e in c.detections] == [pytest.approx(10.7)]
    # a fault that changes while the reference has just changed: detection
    f2 = _ramp(t, 50.0, 60.0)
    c2 = alarm_metrics(Run(t, r, f2, a), 1.0, window=5.0).channels[0]
    assert [e.start for e in c2.detections] == [pytest.approx(51.4)]
    assert c2.detection_delay == pytest.approx(51.4 - 50.1)
    # the blip at 11 s is before this fault: a false alarm
    assert [e.start for e in c2.false_alarms] == [pytest.approx(10.7)]


def test_a_run_starts_from_rest():
    # a reference (or fault) that is nonzero at t[0] is a step at t[0]
    t = np.arange(0.0, 50.0, 0.1)
    a = _pulse(t, 2.0, 1.0, 2.0)
    c = alarm_metrics(Run(t, np.ones_like(t), 0 * t, a), 1.0).channels[0]
    assert [e.start for e in c.reference_alarms] == [pytest.approx(1.6)]
    c = alarm_metrics(Run(t, 0 * t, np.ones_like(t), a), 1.0).channels[0]
    assert c.detection_delay == pytest.approx(1.6)
    # both step at t[0]: the fault is as recent as the reference -> detection
    c = alarm_metrics(Run(t, np.ones_like(t), np.ones_like(t), a), 1.0).channels[0]
    assert len(c.detections) == 1 and not c.reference_alarms


def test_missed_detection_and_no_fault():
    t = np.linspace(0, 10, 101)
    f = np.where(t >= 5, 1.0, 0.0)
    a = 0.1 * f
    c = alarm_metrics(Run(t, 0 * t, f, a), 0.5).channels[0]
    assert c.missed and c.detection_delay is None
    assert c.peak_while_fault == pytest.approx(0.1)
    assert c.peak_without_fault == 0.0
    c = alarm_metrics(Run(t, 0 * t, 0 * t, a), 0.05).channels[0]
    assert not c.missed and c.detection_delay is None
    assert len(c.false_alarms) == 1 and c.peak_while_fault == 0.0


def test_alarm_for_mapping_and_alarm_without_fault():
    t = np.linspace(0, 10, 101)
    f = np.column_stack([np.where(t >= 2, 1.0, 0.0), np.zeros_like(t)])
    a = np.column_stack([np.zeros_like(t), np.where(t >= 3, 1.0, 0.0),
                         np.where(t >= 3, 1.0, 0.0)])
    m = alarm_metrics(Run(t, 0 * t, f, a), 0.5, alarm_for=[1, 0, None])
    c0, c1, c2 = m.channels
    assert (c0.fault, c1.fault, c2.fault) == (1, 0, None)
    assert c1.detection_delay == pytest.approx(1.0)
    assert c2.detection_delay is None and not c2.missed
    assert len(c2.false_alarms) == 1
    # default mapping: alarm k tracks fault k, alarms beyond n_f track none
    d = alarm_metrics(Run(t, 0 * t, f, a), 0.5)
    assert [c.fault for c in d.channels] == [0, 1, None]
    assert d.channels[0].missed


# ----------------------------------------------------------------------------
# isolation
# ----------------------------------------------------------------------------

def _two_fault_run(cross: float):
    dt = 0.1
    t = np.arange(0.0, 100.0, dt)
    f = np.column_stack([_ramp(t, 10, 20) - _ramp(t, 25, 26),   # fault 0: 10..26
                         _ramp(t, 60, 70) - _ramp(t, 75, 76)])  # fault 1: 60..76
    a = np.column_stack([_pulse(t, 15, 3, 2.0),                 # alarm 0 on fault 0
                         _pulse(t, 65, 3, 2.0) + _pulse(t, 16, 3, cross)])
    return Run(t, np.zeros_like(t), f, a,
               fault_locations=(("actuator", 0), ("actuator", 1)))


def test_isolation_matrix_of_two_faults():
    m = alarm_metrics(_two_fault_run(cross=1.5), 1.0, window=5.0)
    np.testing.assert_array_equal(m.isolation, [[True, False], [True, True]])
    assert not m.isolated and m.tested.tolist() == [True, True]
    # the cross alarm is a false alarm of channel 1 (its fault is absent)
    assert [round(e.start, 6) for e in m.channels[1].false_alarms] == [15.1]
    clean = alarm_metrics(_two_fault_run(cross=0.5), 1.0, window=5.0)
    np.testing.assert_array_equal(clean.isolation, [[True, False], [False, True]])
    assert clean.isolated
    assert clean.fault_locations == (("actuator", 0), ("actuator", 1))


def test_isolation_ignores_samples_where_two_faults_overlap():
    dt = 0.1
    t = np.arange(0.0, 100.0, dt)
    f = np.column_stack([_ramp(t, 10, 20), _ramp(t, 30, 40)])   # both stay on
    a = np.column_stack([_pulse(t, 15, 3, 2.0), _pulse(t, 35, 3, 2.0)
                         + _pulse(t, 36, 3, 0.0)])
    a[:, 0] += _pulse(t, 36, 2, 2.0)       # alarm 0 fires while both are on
    m = alarm_metrics(Run(t, 0 * t, f, a), 1.0, window=5.0)
    # fault 1 never occurs alone (fault 0 stays on): untested column
    assert m.tested.tolist() == [True, False]
    np.testing.assert_array_equal(m.isolation[:, 1], [False, False])
    assert m.isolated


def test_isolated_is_false_when_no_fault_occurs():
    t = np.linspace(0, 10, 101)
    m = alarm_metrics(Run(t, 0 * t, np.zeros((101, 2)), np.zeros((101, 2))), 1.0)
    assert not m.isolated and not m.tested.any()


def test_as_dict_is_json_and_complete():
    m = alarm_metrics(_two_fault_run(cross=1.5), [1.0, 1.0], window=5.0)
    d = json.loads(json.dumps(m.as_dict(), allow_nan=False))
    assert d["isolation"] == [[True, False], [True, True]]
    assert d["isolated"] is False and d["n_false_alarms"] == 1
    assert d["fault_locations"] == [["actuator", 0], ["actuator", 1]]
    ch = d["channels"][1]
    assert ch["false_alarms"][0]["kind"] == "false"
    assert ch["detection_delay"] == pytest.approx(m.channels[1].detection_delay)
    assert set(ch) >= {"channel", "fault", "threshold", "detection_delay",
                       "missed", "false_alarms", "reference_alarms", "peak",
                       "peak_while_fault", "peak_without_fault",
                       "correlation", "relative_error", "sign_consistent",
                       "tracking", "tracking_judged"}


# ----------------------------------------------------------------------------
# thresholds from fault-free runs
# ----------------------------------------------------------------------------

def _noisy_residual_run(seed, fault=None, t_end=200.0, sigma=1e-3):
    """Tyler-Morari plant, observer residual as alarm, noise, fixed input."""
    G = tyler_morari()
    R = observer_residual(G)
    t = np.arange(0.0, t_end, 0.1)
    u = np.column_stack([np.where(t >= 10, 1.0, 0.0), 0.5 * np.sin(0.05 * t)])
    f = np.zeros((t.size, 2)) if fault is None else fault(t)
    y = control.forced_response(G, t, (u + f).T).outputs.T
    n = sigma * np.random.default_rng(seed).standard_normal(y.shape)
    res = control.forced_response(R, t, np.hstack([u, y + n]).T).outputs.T
    r = np.where(t >= 50, 1.0, 0.0)[:, None]             # a reference change
    return Run(t, r, f, res)


def test_fault_free_run_has_no_episodes_above_its_own_threshold():
    run = _noisy_residual_run(seed=3)
    for margin in (1.0, 1.5, 2.0):
        thr = threshold_from_fault_free(run, margin=margin)
        np.testing.assert_allclose(thr, margin * np.abs(run.a).max(axis=0),
                                   rtol=1e-15)
        m = alarm_metrics(run, thr)
        for c in m.channels:
            assert c.detections == c.false_alarms == c.reference_alarms == ()
        assert m.n_false_alarms == 0
    # just below the largest fault-free value the same run fires
    below = 0.999 * np.abs(run.a).max(axis=0)
    assert alarm_metrics(run, below).n_false_alarms >= 2


def test_threshold_floor():
    t = np.linspace(0, 1, 11)
    run = Run(t, 0 * t, 0 * t, np.column_stack([0 * t, 0.01 + 0 * t]))
    np.testing.assert_allclose(threshold_from_fault_free(run, floor=0.1),
                               [0.1, 0.1])
    np.testing.assert_allclose(
        threshold_from_fault_free(run, margin=20.0, floor=0.1), [0.1, 0.2])


def test_threshold_from_one_realisation_detects_the_ramp_on_another():
    thr = threshold_from_fault_free(_noisy_residual_run(seed=1), margin=2.0)
    faulty = _noisy_residual_run(
        seed=2, fault=lambda t: np.column_stack([_ramp(t, 100, 150),
                                                 np.zeros_like(t)]))
    m = alarm_metrics(faulty, thr)
    # the residual is a vector: both components see actuator 0
    assert m.isolation[:, 0].all()
    assert m.channels[0].detection_delay is not None
    assert m.channels[0].detection_delay < 50


# ----------------------------------------------------------------------------
# decision logic
# ----------------------------------------------------------------------------

def _sensor_fault_run():
    """6.2.4-like: sensor-1 fault fires alarms 1 and 2, sensor-2 only 2."""
    dt = 0.1
    t = np.arange(0.0, 60.0, dt)
    f = np.column_stack([_ramp(t, 2, 12) - _ramp(t, 15, 16),
                         _ramp(t, 25, 35) - _ramp(t, 38, 39)])
    a = np.column_stack([_pulse(t, 7, 4, 2.0),
                         _pulse(t, 7, 4, 2.0) + _pulse(t, 30, 4, 2.0)])
    return Run(t, np.zeros_like(t), f, a)


def test_decision_logic_removes_the_cross_false_alarm_of_6_2_4():
    run = _sensor_fault_run()
    raw = alarm_metrics(run, 1.0, window=5.0)
    assert not raw.isolated and raw.isolation[1, 0]       # alarm 2 on sensor 1
    d = decision_logic(run, 1.0, [[1, 1], [0, 1]])
    t = run.t
    both = (np.abs(t - 7) < 2) & (np.abs(np.abs(t - 7) - 2) > 1e-9)
    only2 = (np.abs(t - 30) < 2) & (np.abs(np.abs(t - 30) - 2) > 1e-9)
    assert np.all(d.decided[both] == 0) and np.all(d.decided[only2] == 1)
    assert np.all(d.decided[~(both | only2)] == -1)
    np.testing.assert_array_equal(d.logical[:, 0], d.decided == 0)
    np.testing.assert_array_equal(d.pattern, np.abs(run.a) > 1.0)
    assert not d.unmatched.any()
    logical = alarm_metrics(d.as_alarm_run(run), 0.5, window=5.0)
    assert logical.isolated and logical.n_false_alarms == 0
    assert logical.channels[1].detection_delay == pytest.approx(28.1 - 25.1)


def test_decision_logic_unmatched_pattern():
    t = np.arange(4.0)
    a = np.array([[1, 0], [0, 1], [1, 1], [0, 0]], dtype=float)
    d = decision_logic(Run(t, 0 * t, np.zeros((4, 2)), a), [0.5, 0.5],
                       [[1, 0], [1, 1]])
    assert d.decided.tolist() == [0, -1, 1, -1]
    assert d.unmatched.tolist() == [False, True, False, False]


# ----------------------------------------------------------------------------
# observer residuals
# ----------------------------------------------------------------------------

def _pendulum_like():
    """Unstable, double-integrator plant (the linear pendulum's structure)."""
    A = np.array([[0, 1, 0, 0], [30.0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]])
    B = np.array([[0], [3.0], [0], [4.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    return control.ss(A, B, C, np.zeros((2, 1)))


PLANTS = {"tyler_morari": (tyler_morari, [-0.9, -1.4]),
          "pendulum_like": (_pendulum_like, [-8, -9, -6 + 1j, -6 - 1j]),
          "random_D": (lambda: random_stable_ss(7, 3, 2, 2), [-2.0, -3.0, -4.0])}


@pytest.mark.parametrize("name", PLANTS)
def test_residual_decays_from_a_wrong_initial_state_for_any_input(name):
    make, poles = PLANTS[name]
    G = make()
    R = observer_residual(G, poles=poles)
    L = observer_gain(G, poles=poles)
    n, m, p = G.nstates, G.ninputs, G.noutputs
    # plant followed by the residual generator: u -> [u; y] -> r
    Gaug = control.ss(G.A, G.B, np.vstack([np.zeros((m, n)), G.C]),
                      np.vstack([np.eye(m), G.D]))
    loop = control.series(Gaug, R)
    assert np.array_equal(loop.A[:n, :n], G.A)          # plant states first
    slowest = max(np.linalg.eigvals(G.A - L @ G.C).real)
    t = np.linspace(0.0, 8.0 / abs(slowest), 801)        # 8 time constants
    rng = np.random.default_rng(11)
    u = np.array([np.sin(w * t + ph) for w, ph in rng.uniform(0.3, 3, (m, 2))])
    x0 = rng.standard_normal(n)
    X0 = np.concatenate([x0, np.zeros(n)])               # observer starts at 0
    sim = control.forced_response(loop, t, u, X0=X0, return_x=True)
    res = sim.outputs.reshape(p, -1)
    # exact: r(t) = C exp((A - L C) t) x0 whatever u is
    expected = np.array([G.C @ scipy.linalg.expm((G.A - L @ G.C) * tk) @ x0
                         for tk in t]).T
    scale = np.abs(res).max()
    assert scale > 0.1 * np.linalg.norm(G.C @ x0)
    # r = C x - C xhat: round-off grows with the plant state (unstable plants)
    size = max(1.0, np.abs(G.C @ sim.states[:n]).max())
    np.testing.assert_allclose(res, expected, rtol=0, atol=1e-9 * size)
    assert np.abs(res[:, -1]).max() <= 1e-2 * scale
    # the plant itself is not at rest: the input drove it
    assert np.abs(G.C @ sim.states[:n, -1]).max() > 10 * np.abs(res[:, -1]).max()


@pytest.mark.parametrize("name", PLANTS)
def test_fault_to_residual_transfer_on_a_frequency_grid(name):
    make, poles = PLANTS[name]
    G = make()
    R = observer_residual(G, poles=poles)
    A, B, C, D = G.A, G.B, G.C, G.D
    m, p = G.ninputs, G.noutputs
    L = R.B[:, m:]                                      # the y block is L
    np.testing.assert_allclose(L, observer_gain(G, poles=poles), rtol=1e-12)
    # independently built with python-control: plant with input u + f
    Gf = control.ss(A, np.hstack([B, B]),
                    np.vstack([np.zeros((m, G.nstates)), C]),
                    np.vstack([np.hstack([np.eye(m), np.zeros((m, m))]),
                               np.hstack([D, D])]))
    chain = control.series(Gf, R)                       # [u; f] -> r
    omega = np.logspace(-3, 2, 60)
    I = np.eye(G.nstates)
    for w in omega:
        s = 1j * w
        formula = C @ np.linalg.solve(s * I - A + L @ C, B - L @ D) + D
        sens = np.eye(p) - C @ np.linalg.solve(s * I - A + L @ C, L)
        H = chain(s)
        np.testing.assert_allclose(H[:, m:], formula, atol=1e-9 * max(1, abs(formula).max()))
        np.testing.assert_allclose(H[:, :m], 0, atol=1e-9 * max(1, abs(formula).max()))
        for i in range(m):
            Ti = residual_response(G, R, ("actuator", i))(s).reshape(p)
            np.testing.assert_allclose(Ti, formula[:, i],
                                       atol=1e-9 * max(1, abs(formula).max()))
        for i in range(p):
            Ti = residual_response(G, R, ("sensor", i))(s).reshape(p)
            np.testing.assert_allclose(Ti, sens[:, i], atol=1e-9 * max(1, abs(sens).max()))


@pytest.mark.parametrize("name", PLANTS)
def test_observer_poles_are_the_requested_ones(name):
    make, poles = PLANTS[name]
    G = make()
    R = observer_residual(G, poles=poles)
    L = observer_gain(G, poles=poles)
    got = np.sort_complex(np.linalg.eigvals(G.A - L @ G.C))
    np.testing.assert_allclose(got, np.sort_complex(np.array(poles, complex)),
                               rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(np.sort_complex(R.poles()), got, rtol=1e-9)
    assert R.input_labels == [f"u[{i}]" for i in range(G.ninputs)] + \
        [f"y[{i}]" for i in range(G.noutputs)]
    assert R.output_labels == [f"r[{i}]" for i in range(G.noutputs)]


def test_default_poles_follow_the_stated_rule():
    G = tyler_morari()
    lam = np.linalg.eigvals(G.A)
    R = observer_residual(G)
    np.testing.assert_allclose(np.sort(R.poles().real), np.sort(3 * lam.real),
                               rtol=1e-9)
    # pendulum-like: eigenvalues +-sqrt(30), 0, 0 -> 3 * (-sqrt 30, -0.1 sqrt 30),
    # each repeated pair spread by 10 %
    Gp = _pendulum_like()
    got = np.sort(observer_residual(Gp).poles().real)
    a = np.sqrt(30.0)
    np.testing.assert_allclose(got, np.sort([-3 * a, -3.3 * a, -0.3 * a, -0.33 * a]),
                               rtol=1e-7)
    # oscillatory plant: the imaginary parts are scaled too
    Go = control.ss([[0, 1], [-4, 0]], [[0], [1]], [[1, 0]], 0)
    got = np.sort_complex(observer_residual(Go).poles())
    np.testing.assert_allclose(got, np.sort_complex([-0.6 - 6j, -0.6 + 6j]), rtol=1e-7)


def test_kalman_gain_matches_slicot_lqe():
    G = tyler_morari()
    Qw = np.array([[0.02, 0.005], [0.005, 0.01]])
    Rv = np.diag([1e-4, 4e-4])
    L = observer_gain(G, kalman=(Qw, Rv))
    L_ref, P_ref, _ = control.lqe(G.A, np.eye(2), G.C, Qw, Rv, method="slycot")
    np.testing.assert_allclose(L, L_ref, rtol=1e-8)
    R = observer_residual(G, kalman=(Qw, Rv))
    np.testing.assert_allclose(R.B[:, 2:], L_ref, rtol=1e-8)
    assert np.all(R.poles().real < 0)
    # the Kalman path accepts a stable unobservable mode and leaves it alone
    Gu = control.ss(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, 0.0]], 0)
    Lu = observer_gain(Gu, kalman=(np.eye(2), [[1.0]]))
    assert np.isclose(np.linalg.eigvals(Gu.A - Lu @ Gu.C), -2.0).any()


def test_static_plant_residual_is_y_minus_D_u():
    R = observer_residual(np.array([[2.0, 1.0]]))
    assert R.nstates == 0
    np.testing.assert_array_equal(R.D, [[-2.0, -1.0, 1.0]])


def test_ramp_fault_residual_settles_at_the_dc_gain():
    G = tyler_morari()
    R = observer_residual(G, poles=[-0.5, -0.8])
    L = R.B[:, 2:]
    t = np.arange(0.0, 200.0, 0.05)
    f = np.column_stack([np.zeros_like(t), _ramp(t, 20, 40)])
    y = control.forced_response(G, t, f.T).outputs
    res = control.forced_response(R, t, np.vstack([0 * f.T, y])).outputs
    dc = G.C @ np.linalg.solve(-G.A + L @ G.C, G.B[:, 1])
    np.testing.assert_allclose(res[:, -1], dc, rtol=1e-6)


# ----------------------------------------------------------------------------
# the exercise checker
# ----------------------------------------------------------------------------

def test_check_detection_messages():
    t = np.arange(0, 20, 0.5)
    f = np.where(t >= 5, 1.0, 0.0)
    ok = check_detection(alarm_metrics(Run(t, 0 * t, f, np.where(t >= 6, 1.0, 0)), 0.5),
                         fault=0, max_delay=2)
    assert ok.ok and bool(ok) and "after 1 s" in str(ok)
    late = check_detection(alarm_metrics(Run(t, 0 * t, f, np.where(t >= 9, 1.0, 0)), 0.5),
                           fault=0, max_delay=2)
    assert not late and "after 4 s, later than the required 2 s" in late.message
    a = np.where(t >= 6, 1.0, 0) + np.where(t == 1, 1.0, 0)
    noisy = check_detection(alarm_metrics(Run(t, 0 * t, f, a), 0.5), fault=0,
                            max_delay=2)
    assert not noisy and "1 false alarm (allowed 0)" in noisy.message
    assert "alarm 1 at t = 1 s" in noisy.message
    assert check_detection(alarm_metrics(Run(t, 0 * t, f, a), 0.5), fault=0,
                           max_delay=2, max_false_alarms=1).ok
    missed = check_detection(alarm_metrics(Run(t, 0 * t, f, 0.1 * f), 0.5),
                             fault=0, max_delay=2)
    assert not missed and "alarm 1 never detects fault 1" in missed.message


# ----------------------------------------------------------------------------
# every error path
# ----------------------------------------------------------------------------

T = np.linspace(0, 1, 11)
GOOD = Run(T, 0 * T, np.zeros((11, 2)), np.zeros((11, 2)))


@pytest.mark.parametrize("sim, match", [
    (SimpleNamespace(t=T, r=0 * T, a=0 * T), "has no f"),
    (SimpleNamespace(t=T, f=0 * T, a=0 * T), "has no r"),
    (Run(T[:1], 0 * T[:1], 0 * T[:1], 0 * T[:1]), "single sample"),
    (Run(T[::-1], 0 * T, 0 * T, 0 * T), "strictly increasing"),
    (Run(T, np.zeros((10, 1)), 0 * T, 0 * T), r"sim.r has shape \(10, 1\)"),
    (Run(T, 0 * T, np.zeros((11, 2, 1)), 0 * T), r"sim.f has shape"),
    (Run(T, 0 * T, 0 * T, np.zeros((11, 0))), "no columns"),
    (Run(T, 0 * T, 0 * T, np.full(11, np.nan)), "NaN"),
    (Run(T, 0 * T, np.zeros((11, 2)), 0 * T, fault_locations=(("actuator", 0),)),
     "fault_locations has 1 entries"),
    (Run(T, 0 * T, 0 * T, ["a"] * 11), "Parameter sim.a should hold numbers"),
])
def test_alarm_metrics_rejects_malformed_runs(sim, match):
    with pytest.raises((TypeError, ValueError), match=match):
        alarm_metrics(sim, 1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(threshold=0.0), "finite and > 0"),
    (dict(threshold=-1.0), "finite and > 0"),
    (dict(threshold=[1.0, 2.0, 3.0]), "one entry per alarm channel \\(2\\)"),
    (dict(threshold=None), "positive number"),
    (dict(threshold="high"), "positive number"),
    (dict(threshold=object()), "positive number"),
    (dict(threshold=1.0, alarm_for=[0]), "alarm_for has 1 entries"),
    (dict(threshold=1.0, alarm_for=[0, 2]), r"alarm_for\[1\] = 2"),
    (dict(threshold=1.0, alarm_for=[0, 1.5]), r"alarm_for\[1\] should be"),
    (dict(threshold=1.0, alarm_for=[True, 0]), r"alarm_for\[0\] should be"),
    (dict(threshold=1.0, alarm_for=3), "should be a sequence"),
    (dict(threshold=1.0, window=0.0), "window should be finite and > 0"),
    (dict(threshold=1.0, window=-2), "window should be finite and > 0"),
])
def test_alarm_metrics_rejects_bad_arguments(kwargs, match):
    threshold = kwargs.pop("threshold")
    with pytest.raises((TypeError, ValueError), match=match):
        alarm_metrics(GOOD, threshold, **kwargs)


def test_threshold_from_fault_free_errors():
    faulty = Run(T, 0 * T, np.column_stack([0 * T, T > 0.5]), np.ones((11, 2)))
    with pytest.raises(ValueError, match=r"not fault free: fault column 1 is nonzero from t = 0.6"):
        threshold_from_fault_free(faulty)
    ones = Run(T, 0 * T, np.zeros((11, 2)), np.column_stack([np.ones(11), 0 * T]))
    with pytest.raises(ValueError, match="Alarm 1 is identically zero"):
        threshold_from_fault_free(ones)
    with pytest.raises(ValueError, match="margin should be >= 1"):
        threshold_from_fault_free(ones, margin=0.5, floor=1)
    with pytest.raises(ValueError, match="margin should be finite and > 0"):
        threshold_from_fault_free(ones, margin=-1, floor=1)
    with pytest.raises(ValueError, match="floor should be finite and >= 0"):
        threshold_from_fault_free(ones, floor=-1)


@pytest.mark.parametrize("signatures, match", [
    ([[1, 1]], r"shape \(1, 2\) but should be \(2, 2\)"),
    ([[1, 2], [0, 1]], "only 0 and 1"),
    ([[1, 1], [0, 0]], "Row 1 of parameter signatures is all zero"),
    ([[0, 1], [0, 1]], "Faults 0 and 1 have the same signature"),
    ("abc", "Parameter signatures should be a number or a matrix"),
])
def test_decision_logic_rejects_bad_signatures(signatures, match):
    with pytest.raises((TypeError, ValueError), match=match):
        decision_logic(GOOD, 1.0, signatures)


def test_decision_logic_other_errors():
    with pytest.raises(ValueError, match="finite and > 0"):
        decision_logic(GOOD, 0.0, [[1, 0], [0, 1]])
    with pytest.raises(ValueError, match="no columns"):
        decision_logic(Run(T, 0 * T, np.zeros((11, 0)), 0 * T), 1.0, np.zeros((0, 1)))
    d = decision_logic(GOOD, 1.0, [[1, 0], [0, 1]])
    other = Run(T + 1, 0 * T, np.zeros((11, 2)), np.zeros((11, 2)))
    with pytest.raises(ValueError, match="different time grid"):
        d.as_alarm_run(other)


def test_observer_rejects_an_undetectable_plant_and_names_the_mode():
    # the second state is unstable (s = +0.5) and not seen by y
    G = control.ss(np.diag([-1.0, 0.5]), [[1.0], [1.0]], [[1.0, 0.0]], 0)
    for kwargs in ({}, dict(poles=[-2, -3]), dict(kalman=(np.eye(2), [[1.0]]))):
        with pytest.raises(ValueError, match=r"not detectable: its mode at s = 0.5 "
                           r"is unobservable.*No observer can make that residual converge"):
            observer_gain(G, **kwargs)
    # an integrator that y does not see is undetectable too
    Gi = control.ss(np.diag([-1.0, 0.0]), [[1.0], [1.0]], [[1.0, 0.0]], 0)
    with pytest.raises(ValueError, match="mode at s = 0 is unobservable"):
        observer_residual(Gi)


def test_observer_rejects_pole_placement_of_a_stable_unobservable_mode():
    G = control.ss(np.diag([-1.0, -2.0]), [[1.0], [1.0]], [[1.0, 0.0]], 0)
    with pytest.raises(ValueError, match="mode of G at s = -2 is unobservable.*cannot move"):
        observer_gain(G, poles=[-3, -4])


@pytest.mark.parametrize("kwargs, match", [
    (dict(poles=[-1.0]), "poles has 1 entries but the plant has 2 states"),
    (dict(poles=[-1 + 1j, -2]), "not closed under complex conjugation"),
    (dict(poles=[-1.0, 0.5]), r"^Parameter poles has unstable poles at 0\.5: the residual"),
    (dict(poles=[-1.0, 0.0]), "^Parameter poles has unstable poles at 0: "),
    (dict(poles=[-1.0, np.nan]), "NaN"),
    (dict(poles=[-1.0, -1.0], ), None),                  # 2 outputs: allowed
    (dict(poles=[-1.0, -2.0], kalman=(np.eye(2), np.eye(2))), "not both"),
    (dict(kalman=np.eye(2)), "pair \\(Qw, Rv\\)"),
    (dict(kalman=(np.eye(3), np.eye(2))), r"Qw\) has shape \(3, 3\)"),
    (dict(kalman=(np.eye(2), np.eye(3))), r"Rv\) has shape \(3, 3\)"),
    (dict(kalman=(np.array([[1, 1], [0, 1.0]]), np.eye(2))), "symmetric"),
    (dict(kalman=(-np.eye(2), np.eye(2))), "positive semidefinite"),
    (dict(kalman=(np.eye(2), np.diag([1.0, 0.0]))), "positive definite"),
    (dict(kalman=(np.eye(2), "x")), "real \\(2, 2\\) matrix"),
    (dict(kalman=(np.full((2, 2), np.nan), np.eye(2))), "NaN"),
])
def test_observer_gain_argument_errors(kwargs, match):
    G = tyler_morari()
    if match is None:
        L = observer_gain(G, **kwargs)
        np.testing.assert_allclose(np.linalg.eigvals(G.A - L @ G.C), [-1, -1], atol=1e-7)
        return
    with pytest.raises((TypeError, ValueError), match=match):
        observer_gain(G, **kwargs)


def test_observer_repeated_pole_beyond_the_number_of_outputs():
    G = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0)
    with pytest.raises(ValueError, match="at most 1 time"):
        observer_gain(G, poles=[-2, -2])


def test_kalman_without_a_stabilising_solution():
    # a marginally stable mode that Qw does not excite
    G = control.ss(np.diag([0.0, -1.0]), [[1.0], [1.0]], [[1.0, 1.0]], 0)
    with pytest.raises(ValueError, match="Make Qw positive definite"):
        observer_gain(G, kalman=(np.diag([0.0, 1.0]), [[1.0]]))


def test_kalman_gain_that_does_not_stabilise_names_the_poles():
    # an undamped oscillator with no process noise: the filter never corrects
    G = control.ss([[0, 1.0], [-1.0, 0]], [[0], [1.0]], [[1.0, 0]], 0)
    with pytest.raises(ValueError, match=r"leaves A - L C with unstable poles at 0\+1j, 0-1j: "):
        observer_gain(G, kalman=(np.zeros((2, 2)), [[1.0]]))


def test_solver_failures_are_reported(monkeypatch):
    import scipy.signal

    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("Failed to find a finite solution.")
    G = tyler_morari()
    monkeypatch.setattr(scipy.linalg, "solve_continuous_are", fail)
    with pytest.raises(ValueError, match="Riccati equation has no stabilising solution"):
        observer_gain(G, kalman=(np.eye(2), np.eye(2)))
    monkeypatch.setattr(scipy.signal, "place_poles", fail)
    with pytest.raises(ValueError, match=r"Pole placement failed for poles \[-1, -2\]: "):
        observer_gain(G, poles=[-1, -2])


def test_observer_argument_types():
    with pytest.raises(TypeError, match="Parameter G should be"):
        observer_residual("plant")
    with pytest.raises(ValueError, match="static"):
        observer_gain(np.eye(2), poles=[-1])


def test_residual_response_errors():
    G = tyler_morari()
    R = observer_residual(G)
    with pytest.raises(ValueError, match="R has 3 inputs but should have"):
        residual_response(G, control.ss([[-1.0]], np.ones((1, 3)), np.ones((2, 1)),
                                        np.zeros((2, 3))), ("actuator", 0))
    with pytest.raises(TypeError, match="should be a pair"):
        residual_response(G, R, "actuator 0")
    with pytest.raises(ValueError, match=r"^Parameter fault\[0\] is 'process' but should "
                       r"be one of 'actuator', 'sensor' \(where the fault acts\)\.$"):
        residual_response(G, R, ("process", 0))
    with pytest.raises(ValueError, match="has 2 sensors"):
        residual_response(G, R, ("sensor", 2))
    with pytest.raises(ValueError, match="index True"):
        residual_response(G, R, ("actuator", True))


def test_check_detection_errors():
    t = np.arange(0, 5, 0.5)
    m = alarm_metrics(Run(t, 0 * t, 0 * t, 0 * t), 1.0)
    with pytest.raises(TypeError, match="AlarmMetrics"):
        check_detection({"channels": []}, fault=0, max_delay=1)
    with pytest.raises(ValueError, match="max_delay should be finite and > 0"):
        check_detection(m, fault=0, max_delay=0)
    with pytest.raises(ValueError, match="max_false_alarms should be an integer"):
        check_detection(m, fault=0, max_delay=1, max_false_alarms=-1)
    with pytest.raises(ValueError, match="fault column 0 to 0"):
        check_detection(m, fault=1, max_delay=1)
    msg = check_detection(m, fault=0, max_delay=1).message
    assert "does not occur in this run" in msg
    m2 = alarm_metrics(Run(t, 0 * t, 0 * t, 0 * t), 1.0, alarm_for=[None])
    assert "no alarm tracks fault 1" in check_detection(m2, fault=0, max_delay=1).message
    assert isinstance(m2, AlarmMetrics)


def test_decision_logic_hold_joins_alarms_that_cross_at_different_times():
    """Alarm 2 crosses 0.3 s before alarm 1 during a fault with signature
    (1, 1): without a hold the first 0.3 s read as the other fault; a 1 s
    latch makes the two alarms one pattern as soon as both have fired."""
    from types import SimpleNamespace
    t = np.arange(0.0, 10.0, 0.1)
    a1 = ((t >= 2.3) & (t < 4.0)).astype(float)
    a2 = (((t >= 2.0) & (t < 2.6)) | ((t >= 3.0) & (t < 3.5))).astype(float)
    run = SimpleNamespace(t=t, r=np.zeros(t.size), f=np.zeros((t.size, 2)),
                          a=np.column_stack([a1, a2]))
    raw = decision_logic(run, 0.5, [[1, 1], [0, 1]])
    held = decision_logic(run, 0.5, [[1, 1], [0, 1]], hold=1.0)
    both = (t >= 2.3) & (t < 4.0)
    # without the hold: sensor-2 decisions before alarm 1 fires and in the gap
    assert np.any(raw.decided[(t >= 2.0) & (t < 2.3)] == 1)
    assert np.all(raw.decided[(t >= 2.65) & (t < 2.95)] == -1)    # pattern (1, 0) matches nothing
    # with it: once both have fired, one decision (fault 0) for the whole episode
    assert np.all(held.decided[both] == 0)
    # the latch ends `hold` after the last crossing
    assert np.all(held.decided[t >= 5.05] == -1)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "1", True])
def test_decision_logic_rejects_a_bad_hold(bad):
    from types import SimpleNamespace
    t = np.arange(0.0, 1.0, 0.1)
    run = SimpleNamespace(t=t, r=np.zeros(t.size), f=np.zeros((t.size, 2)),
                          a=np.zeros((t.size, 2)))
    with pytest.raises(ValueError, match="Parameter hold should be a time"):
        decision_logic(run, 0.5, [[1, 1], [0, 1]], hold=bad)


# ----------------------------------------------------------------------------
# tracking: the alarm against the ideal alarm over the fault window
# ----------------------------------------------------------------------------

def _band_pass_step(t, t0, a=0.5, b=2.0, height=3.0):
    """Step response from t0 of height (b - a) s / ((s + a)(s + b)): a pulse
    that rises and decays to zero, like W_d f for a band-pass W_d."""
    tau = np.clip(t - t0, 0.0, None)
    return height * (np.exp(-a * tau) - np.exp(-b * tau))


def _tracking_run(alarm_of_ideal, t0=20.0):
    t = np.arange(0.0, 60.0, 0.05)
    f = (t >= t0) * 1.0
    ideal = _band_pass_step(t, t0)
    return Run(t, 0 * t, f, alarm_of_ideal(t, ideal)), ideal


def _fault_window_mask(t, t0, window):
    # independent of the library: the lead-in before the onset, then to the
    # end of the run (the fault stays on)
    return t >= t0 - window


def test_an_alarm_equal_to_the_ideal_one_tracks_exactly():
    run, ideal = _tracking_run(lambda t, i: i.copy())
    c = alarm_metrics(run, 0.3, ideal=ideal).channels[0]
    assert c.detected and c.sign_consistent and c.tracking and c.judged
    assert c.correlation == pytest.approx(1.0, abs=1e-12)
    assert c.relative_error == 0.0
    assert "detects and tracks fault 1" in c.verdict()


def test_the_negative_of_the_ideal_alarm_is_detected_but_does_not_track():
    run, ideal = _tracking_run(lambda t, i: -i)
    m = alarm_metrics(run, 0.3, ideal=ideal)
    c = m.channels[0]
    assert c.detected and c.detections and not c.missed
    assert not c.sign_consistent and not c.tracking
    assert c.correlation == pytest.approx(-1.0, abs=1e-12)
    assert c.relative_error == pytest.approx(2.0, rel=1e-12)    # ||-2 i|| / ||i||
    # a detection that does not track never reads as a success
    text = c.verdict()
    assert "does not track" in text and "wrong sign" in text
    assert "detects" not in text
    assert "does not track" in repr(m)
    assert m.tracking.tolist() == [False] and m.sign_consistent.tolist() == [False]


def test_a_scaled_copy_has_the_scale_as_its_error():
    run, ideal = _tracking_run(lambda t, i: 0.5 * i)
    c = alarm_metrics(run, 0.3, ideal=ideal).channels[0]
    assert c.relative_error == pytest.approx(0.5, rel=1e-12)
    assert c.correlation == pytest.approx(1.0, abs=1e-12)
    assert c.tracking      # right shape and sign, half the size: within 1


@pytest.mark.parametrize("lag", [0.5, 2.0, 6.0])
def test_a_delayed_copy_has_numpys_correlation_and_error(lag):
    t0, window = 20.0, 5.0
    run, ideal = _tracking_run(lambda t, i: _band_pass_step(t, 20.0 + lag), t0)
    m = alarm_metrics(run, 0.3, ideal=ideal, window=window)
    c = m.channels[0]
    inside = _fault_window_mask(run.t, t0, window)
    x, y = run.a[inside], ideal[inside]
    assert c.correlation == pytest.approx(np.corrcoef(x, y)[0, 1], rel=1e-10)
    assert c.relative_error == pytest.approx(
        np.sqrt(np.sum((x - y) ** 2) / np.sum(y ** 2)), rel=1e-10)
    assert c.sign_consistent          # a delay does not flip the sign
    # the longer the lag, the worse the match, and the verdict follows the
    # named constants exactly
    from fourdof_edu.diagnosis import (TRACKING_MAX_RELATIVE_ERROR,
                                       TRACKING_MIN_CORRELATION)
    assert c.tracking == (c.correlation >= TRACKING_MIN_CORRELATION
                          and c.relative_error <= TRACKING_MAX_RELATIVE_ERROR)
    assert m.correlation[0] == c.correlation


def test_tracking_degrades_with_the_lag():
    corr, err = [], []
    for lag in (0.0, 1.0, 3.0, 9.0):
        run, ideal = _tracking_run(lambda t, i: _band_pass_step(t, 20.0 + lag))
        c = alarm_metrics(run, 0.3, ideal=ideal).channels[0]
        corr.append(c.correlation)
        err.append(c.relative_error)
    assert np.all(np.diff(corr) < 0) and np.all(np.diff(err) > 0)
    assert corr[0] == pytest.approx(1.0) and err[-1] > 1.0


def test_sign_is_judged_at_the_ideal_alarms_own_first_crossing():
    # a biphasic ideal alarm (a positive lobe, then a negative one); the alarm
    # is the same shape 1.5 s later, so when it first crosses, the ideal alarm
    # is already in its negative lobe: the rule compares with the sign the
    # ideal alarm announced the fault with (positive), so it is consistent
    t = np.arange(0.0, 40.0, 0.01)
    t0, thr = 10.0, 0.2

    def biphasic(start):
        tau = np.clip(t - start, 0.0, None)
        return 4.0 * tau * np.exp(-tau) * (1 - tau)

    ideal = biphasic(t0)
    a = biphasic(t0 + 1.5)
    k = int(np.argmax(np.abs(a) > thr))
    assert a[k] > 0 and ideal[k] < 0       # the situation described above
    run = Run(t, 0 * t, (t >= t0) * 1.0, a)
    c = alarm_metrics(run, thr, ideal=ideal).channels[0]
    assert c.sign_consistent
    assert not alarm_metrics(Run(t, 0 * t, run.f, -a), thr,
                             ideal=ideal).channels[0].sign_consistent


def test_tracking_not_judged_without_an_ideal_alarm():
    run, ideal = _tracking_run(lambda t, i: i.copy())
    m = alarm_metrics(run, 0.3)
    c = m.channels[0]
    assert c.detected and not c.judged and not m.ideal_known
    assert np.isnan(c.correlation) and np.isnan(c.relative_error)
    assert not c.sign_consistent and not c.tracking
    assert "not judged" in repr(m) and "pass ideal=" in repr(m)
    assert "tracking not judged" in c.verdict()
    d = json.loads(json.dumps(m.as_dict(), allow_nan=False))
    ch = d["channels"][0]
    assert ch["correlation"] is None and ch["relative_error"] is None
    assert ch["tracking"] is False and ch["tracking_judged"] is False
    assert d["ideal_known"] is False


def test_tracking_arrays_have_one_entry_per_alarm_and_nan_where_unknown():
    # alarm 1 tracks fault 1, alarm 2 tracks no fault, alarm 3 tracks fault 2
    # which never occurs
    run, ideal = _tracking_run(lambda t, i: i.copy())
    t = run.t
    f = np.column_stack([run.f, 0 * t])
    a = np.column_stack([ideal, 0 * t, 0 * t])
    m = alarm_metrics(Run(t, 0 * t, f, a), 0.3, alarm_for=[0, None, 1],
                      ideal=np.column_stack([ideal, 0 * t]))
    assert m.ideal_known
    assert m.tracking.tolist() == [True, False, False]
    assert m.sign_consistent.tolist() == [True, False, False]
    assert m.correlation[0] == pytest.approx(1.0) and np.isnan(m.correlation[1:]).all()
    assert m.relative_error[0] == 0.0 and np.isnan(m.relative_error[1:]).all()
    assert [c.judged for c in m.channels] == [True, False, False]


def test_a_missed_fault_is_judged_and_does_not_track():
    run, ideal = _tracking_run(lambda t, i: 0.05 * i)
    c = alarm_metrics(run, 0.3, ideal=ideal).channels[0]
    assert c.missed and c.judged and not c.tracking and not c.sign_consistent
    assert c.relative_error == pytest.approx(0.95, rel=1e-12)
    assert "misses fault 1" in c.verdict()


def test_ideal_as_a_function_or_a_field_of_the_run():
    run, ideal = _tracking_run(lambda t, i: 0.8 * i)
    calls = []

    def ideal_alarm(t, f):
        calls.append((t.shape, f.shape))
        return _band_pass_step(t, 20.0)[:, None] * f.any(axis=0)[None, :]

    direct = alarm_metrics(run, 0.3, ideal=ideal).channels[0]
    by_function = alarm_metrics(run, 0.3, ideal=ideal_alarm).channels[0]
    field = SimpleNamespace(t=run.t, r=run.r, f=run.f, a=run.a, ideal=ideal)
    by_field = alarm_metrics(field, 0.3).channels[0]
    assert calls == [(run.t.shape, (run.t.size, 1))]
    for c in (by_function, by_field):
        assert c.relative_error == pytest.approx(direct.relative_error, rel=1e-14)
        assert c.correlation == pytest.approx(direct.correlation, rel=1e-14)
        assert c.tracking == direct.tracking


@pytest.mark.parametrize("ideal, match", [
    (np.zeros((10, 1)), r"ideal has shape \(10, 1\)"),
    (np.zeros((11, 3)), "ideal has 3 column"),
    (np.full((11, 2), np.nan), "ideal contains NaN"),
    ([["x"] * 2] * 11, "Parameter ideal should hold numbers"),
    (lambda t, f: np.zeros((t.size, 1)), r"ideal\(t, f\) has 1 column"),
])
def test_alarm_metrics_rejects_a_bad_ideal_alarm(ideal, match):
    with pytest.raises((TypeError, ValueError), match=match):
        alarm_metrics(GOOD, 1.0, ideal=ideal)


@pytest.mark.slow
def test_article_incomplete_alarm_1_detects_but_does_not_track():
    """Thesis 5.1, the incomplete article setup: alarm 1 crosses its threshold
    after the actuator-1 fault starts, but with the wrong sign and a shape far
    from W_d f. The ideal alarm is recomputed here with scipy's lsim, and the
    two measures with numpy over the fault window, independently of
    alarm_metrics."""
    import scipy.signal
    from fourdof_edu import designs
    from fourdof_edu.diagnosis import (TRACKING_MAX_RELATIVE_ERROR,
                                       TRACKING_MIN_CORRELATION)
    d = designs.build("article-incomplete")
    ev = d.evaluate(d.synthesize("dk"))
    sim = ev.sim
    j = d.alarm_for(sim.scenario)[0]
    assert j == 0
    W = d.alarm_target
    _, ideal, _ = scipy.signal.lsim((W.A, W.B, W.C, W.D), sim.f[:, j], sim.t)
    m = alarm_metrics(sim, ev.threshold, alarm_for=d.alarm_for(sim.scenario),
                      ideal=d.ideal_alarm)
    c = m.channels[0]
    assert c.detected and c.judged
    assert not c.tracking, c.verdict()
    assert "does not track" in c.verdict()
    onset = sim.t[np.argmax(np.abs(sim.f[:, j]) > 0)]
    inside = sim.t >= onset - 0.1 * (sim.t[-1] - sim.t[0])   # the fault stays on
    x, y = sim.a[inside, 0], np.ravel(ideal)[inside]
    rel = np.linalg.norm(x - y) / np.linalg.norm(y)
    corr = np.corrcoef(x, y)[0, 1]
    assert c.relative_error == pytest.approx(rel, rel=1e-6)
    assert c.correlation == pytest.approx(corr, rel=1e-6, abs=1e-6)
    # why it does not track, each reason measured independently
    first = np.flatnonzero((sim.t >= onset) & (np.abs(sim.a[:, 0]) > ev.threshold))[0]
    ideal_first = np.flatnonzero((sim.t >= onset) & (np.abs(np.ravel(ideal)) > ev.threshold))[0]
    wrong_sign = np.sign(sim.a[first, 0]) != np.sign(np.ravel(ideal)[ideal_first])
    assert c.sign_consistent == (not wrong_sign)
    assert wrong_sign or corr < TRACKING_MIN_CORRELATION or rel > TRACKING_MAX_RELATIVE_ERROR
    # Design.evaluate judges tracking itself, with the same result
    assert ev.metrics.ideal_known
    assert ev.metrics.tracking.tolist() == m.tracking.tolist() == [False, False]
    assert ev.metrics.relative_error[0] == pytest.approx(c.relative_error, rel=1e-12)
    assert "does not track" in repr(ev)


def test_check_detection_refuses_a_detection_that_does_not_track():
    t = np.arange(0.0, 10.0, 0.5)
    f = (t >= 5) * 1.0
    right = Run(t, 0 * t, f, np.where(t >= 6, 1.0, 0.0))
    flipped = Run(t, 0 * t, f, -right.a)
    # without the ideal alarm the sign is not judged and both pass
    assert check_detection(alarm_metrics(flipped, 0.5), fault=0, max_delay=2).ok
    # with it, the flipped alarm is refused and says why; the right one
    # passes or is refused for a measured reason, never for the sign
    bad = check_detection(alarm_metrics(flipped, 0.5, ideal=f), fault=0, max_delay=2)
    assert not bad.ok and "does not track" in bad.message and "wrong sign" in bad.message
    exact = Run(t, 0 * t, f, f.copy())
    assert check_detection(alarm_metrics(exact, 0.5, ideal=f), fault=0, max_delay=2).ok


def test_a_constant_ideal_alarm_leaves_the_correlation_undefined():
    # the fault is on from the first sample, so the window has no lead-in and
    # the ideal alarm (the fault itself) is constant there: Pearson's
    # correlation is undefined, the alarm is judged but cannot track
    t = np.arange(0.0, 10.0, 0.5)
    f = np.ones_like(t)
    c = alarm_metrics(Run(t, 0 * t, f, f.copy()), 0.5, ideal=f).channels[0]
    assert c.judged and np.isnan(c.correlation) and c.relative_error == 0.0
    assert c.sign_consistent and not c.tracking
    assert "correlation undefined" in c.verdict()
