"""The pendulum designs of thesis chapter 6, simulated on the nonlinear model.

Each test checks a behaviour the thesis reports (Figures 29 to 35) on the
simulation of the DK-designed controller: the pendulum stays up, the alarm
reacts to faults and not to references, the over-weighted design raises the
false alarm of Figure 35, the sensor-fault design shows the false alarm of
Figure 32 and decision logic removes it, and the arm-sensor bias is not
observable.
"""
import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu.diagnosis import decision_logic
from fourdof_edu.plants import pendulum_linear

#: The six pendulum designs of thesis chapter 6 with a figure of their own;
#: the variants that test single claims are in tests/test_thesis_claims.py.
PENDULUM = ["pendulum-input", "pendulum-input-low", "pendulum-output-uncertainty",
            "pendulum-sensor-faults", "pendulum-nd", "pendulum-overweighted"]

#: "The pendulum stays up": the true angle never leaves +-0.1 rad (5.7 deg),
#: well inside the range where sin(theta) ~ theta (1.7 percent error).
UPRIGHT = 0.1


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in PENDULUM:
        d = designs.build(name)
        res = d.synthesize("dk")
        out[name] = (d, res, d.evaluate(res))
    return out


def window(sim, lo, hi):
    return (sim.t >= lo) & (sim.t <= hi)


def test_all_six_designs_of_chapter_6_exist():
    assert set(PENDULUM) <= set(designs.names())
    assert all(designs.load_spec(n)["plant"].startswith("pendulum") for n in PENDULUM)


@pytest.mark.parametrize("name", PENDULUM)
def test_the_pendulum_stays_up_on_the_nonlinear_model(runs, name):
    d, res, ev = runs[name]
    sim = ev.sim
    assert sim.method != "foh"                       # the nonlinear model was used
    assert np.all(np.isfinite(sim.y))
    assert np.abs(sim.y[:, 0]).max() < UPRIGHT
    assert np.abs(sim.y[-50:, 0]).max() < 0.01 * UPRIGHT   # and settles upright
    # the closed loop of the linear model is stable too
    assert np.all(np.linalg.eigvals(res.CL.A).real < 0)


@pytest.mark.parametrize("name", PENDULUM)
def test_the_arm_follows_its_reference(runs, name):
    d, res, ev = runs[name]
    sim, sc = ev.sim, d.scenario()
    t_ref = sc.reference[0].breakpoints[0]
    end = window(sim, sim.t[-1] - 2, sim.t[-1])
    phi = sim.y[end, 1].mean()
    expected = 1.0
    if name == "pendulum-output-uncertainty":
        expected = 1 / 1.1        # the controller regulates the arm sensor, which reads 1.1 phi
    if name == "pendulum-sensor-faults":
        expected = 1.0 - 1.0      # minus the unobservable arm-sensor bias (see below)
    assert abs(phi - expected) < 0.15, (t_ref, phi)


def test_6_2_1_alarm_reacts_to_fault_changes_not_to_the_reference(runs):
    """Figure 29: the alarm is large when the fault changes, not at t = 35."""
    d, res, ev = runs["pendulum-input"]
    ch = ev.metrics.channels[0]
    assert ch.detection_delay is not None and ch.detection_delay < 1.0
    assert not ch.reference_alarms and not ch.false_alarms
    sim = ev.sim
    a = np.abs(sim.a[:, 0])
    # alarm episodes start at the two kinks of the ramp (t = 5 and t = 15)
    starts = [e.start for e in ch.detections]
    assert any(5 <= s < 6 for s in starts) and any(15 <= s < 16 for s in starts)
    # while the fault stays constant the alarm is quiet again
    quiet = window(sim, 25, 34)
    assert a[quiet].max() < 0.1 * a.max()


def test_6_4_overweighted_control_raises_a_false_alarm_at_the_reference(runs):
    """Figure 35: W_c faster and larger than in 6.2.1 -> false alarm at t = 35."""
    d, res, ev = runs["pendulum-overweighted"]
    ch = ev.metrics.channels[0]
    assert ch.reference_alarms
    assert all(35 <= e.start < 40 for e in ch.reference_alarms)
    # and that false alarm is as large as half the fault's alarm
    assert max(e.peak for e in ch.reference_alarms) > 0.5 * max(e.peak for e in ch.detections)


def test_6_2_2_diagnosis_at_lower_frequencies_detects_later(runs):
    """Figure 30: W_d moved down in frequency: slower, smoother alarm."""
    fast = runs["pendulum-input"][2].metrics.channels[0].detection_delay
    slow = runs["pendulum-input-low"][2].metrics.channels[0]
    assert slow.detection_delay is not None and slow.detection_delay > 2 * fast
    assert not slow.reference_alarms and not slow.false_alarms


def test_6_2_3_sensor_uncertainty_design_detects_the_actuator_fault(runs):
    d, res, ev = runs["pendulum-output-uncertainty"]
    ch = ev.metrics.channels[0]
    assert ch.detection_delay is not None and ch.detection_delay < 1.0
    assert not ch.reference_alarms and not ch.false_alarms


def test_6_2_4_alarm_1_isolates_the_sensor_1_fault(runs):
    """Figure 32: alarm 1 (sensor 1) is clean and tracks; alarm 2 (sensor 2)
    detects its fault, and a false alarm of alarm 2, if our design raises
    one (the thesis' design did, ours need not: another DK result of the
    same setup), falls in the sensor-1 fault."""
    d, res, ev = runs["pendulum-sensor-faults"]
    m = ev.metrics
    a1, a2 = m.channels
    assert a1.fault == 0 and a2.fault == 1
    assert a1.detection_delay is not None and a1.detection_delay < 1.0
    assert a1.tracking and not a1.false_alarms and not a1.reference_alarms
    assert a2.detection_delay is not None                  # it sees sensor 2's fault
    assert all(2 <= e.start <= 25 for e in a2.false_alarms)
    assert bool(m.isolation[0, 0]) and not bool(m.isolation[0, 1])
    assert bool(m.isolation[1, 0]) == bool(a2.false_alarms)   # alarm 2 fired for sensor 1 iff false alarms


def test_6_2_4_decision_logic_decides_the_right_sensor(runs):
    """A signature table: a sensor-1 fault fires alarm 1 (and alarm 2 if it
    raised false alarms there), a sensor-2 fault only alarm 2. With each
    alarm held for 2 s (so that the two alarms of one fault form one
    pattern) the decided fault during the sensor-1 fault is sensor 1, never
    sensor 2, and during the sensor-2 ramp sensor 2, never sensor 1."""
    d, res, ev = runs["pendulum-sensor-faults"]
    sim, thr = ev.sim, ev.threshold
    f1 = window(sim, 2, 22)          # the sensor-1 fault and its settling
    f2 = window(sim, 25, 45)
    fires2 = bool(np.any(np.abs(sim.a[f1, 1]) > thr))
    signatures = [[1, int(fires2)], [0, 1]]
    dec = decision_logic(sim, thr, signatures, hold=2.0)
    assert np.count_nonzero(dec.decided[f1] == 1) == 0
    assert np.count_nonzero(dec.decided[f1] == 0) > 0
    assert np.count_nonzero(dec.decided[f2] == 1) > 0
    assert np.count_nonzero(dec.decided[f2] == 0) == 0
    # a wrong table (sensor 1 expected to fire alarm 2 too when it does not,
    # or not when it does) never decides sensor 1: the table matters
    wrong = decision_logic(sim, thr, [[1, int(not fires2)], [0, 1]], hold=2.0)
    assert np.count_nonzero(wrong.decided[f1] == 0) < np.count_nonzero(dec.decided[f1] == 0)


def augmented_with_sensor_bias(sensor):
    """The pendulum with a constant bias state b on one sensor: y_k += b."""
    G = pendulum_linear()
    n = G.nstates
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = G.A
    C = np.hstack([G.C, np.zeros((2, 1))])
    C[sensor, n] = 1.0
    return A, C


def obs_rank(A, C):
    n = A.shape[0]
    O = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
    s = np.linalg.svd(O, compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


def test_6_2_4_the_arm_sensor_bias_is_unobservable_and_the_angle_bias_is_not():
    """Thesis 6.2.4: a bias on a double integrator cannot be observed."""
    A, C = augmented_with_sensor_bias(1)
    assert obs_rank(A, C) == A.shape[0] - 1
    A, C = augmented_with_sensor_bias(0)
    assert obs_rank(A, C) == A.shape[0]


def test_6_2_4_the_true_arm_is_off_by_the_arm_sensor_bias(runs):
    """The loop holds the MEASURED arm angle, so the true arm ends at minus
    the (unobservable) bias before the reference step and at reference minus
    bias after it; the thesis shows true angles for this reason."""
    d, res, ev = runs["pendulum-sensor-faults"]
    sim = ev.sim
    before = window(sim, 50, 55)
    assert abs(sim.y[before, 1].mean() + 1.0) < 0.15
    assert abs(sim.y_m[before, 1].mean()) < 0.15            # the sensor reads ~0
    end = window(sim, sim.t[-1] - 2, sim.t[-1])
    assert abs(sim.y[end, 1].mean() - 0.0) < 0.15
    assert abs(sim.y_m[end, 1].mean() - 1.0) < 0.15


def test_6_3_low_frequency_diagnosis_tracks_the_fault_level(runs):
    """Figure 34: with the ND uncertainty the alarm follows the fault at all
    times, not only its changes."""
    d, res, ev = runs["pendulum-nd"]
    sim, ch = ev.sim, ev.metrics.channels[0]
    late = window(sim, 20, 34)                  # fault constant at 1, before the reference
    level = sim.a[late, 0].mean()
    # the plant input is 1.1 u + f: the alarm estimates the fault in units of
    # the nominal input, f / 1.1 in steady state
    assert abs(level - 1 / 1.1) < 0.05
    assert not ch.reference_alarms and not ch.false_alarms
