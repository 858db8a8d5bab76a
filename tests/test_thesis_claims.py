"""The thesis' claims about its designs (issue 13 §4), measured.

Each claim of thesis chapters 4.5 and 6 that the main designs do not show is
a design file of its own (``data/designs/pendulum-*.json``) and a test here
that compares it with the design it varies. Alarms are judged by whether
they *track* their fault (:func:`fourdof_edu.diagnosis.alarm_metrics` with the
ideal alarm: detection, sign, correlation and relative error against
``W_d f``), by their false alarms, and the designs by their mu. Where a claim
does not hold for our designs, the test asserts what we measure instead, and
says so; chapters 08 and 09 report the same numbers.

The designs are synthesised once per module (and cached on disk by
:meth:`fourdof_edu.designs.Design.synthesize`).
"""
import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu.diagnosis import (TRACKING_MAX_RELATIVE_ERROR,
                                   TRACKING_MIN_CORRELATION, alarm_metrics)

#: "The pendulum stays up": the true angle never leaves +-0.1 rad.
UPRIGHT = 0.1


class _Run:
    """One design, synthesised and simulated in its thesis scenario."""

    def __init__(self, name):
        self.design = d = designs.build(name)
        self.result = d.synthesize("dk")
        ev = d.evaluate(self.result)
        self.sim, self.threshold = ev.sim, ev.threshold
        # the alarms judged against the ideal alarm W_d f of their fault
        self.metrics = alarm_metrics(ev.sim, ev.threshold,
                                     alarm_for=d.alarm_for(d.scenario()),
                                     ideal=d.ideal_alarm)
        self.mu = self.result.mu_peak


@pytest.fixture(scope="module")
def run():
    """``run(name)``: the design's run, computed on first use."""
    done = {}

    def get(name):
        if name not in done:
            done[name] = _Run(name)
        return done[name]
    return get


def _useless(ch):
    """An alarm that does not do its job: not tracking, or false alarms."""
    return (not ch.tracking) or bool(ch.false_alarms) or bool(ch.reference_alarms)


# ------------------------------------------------------------------ 6.2.2
def test_6_2_2_heavier_w_c_raises_no_reference_alarm_with_the_lower_w_d(run):
    """Thesis 6.2.2: with the lower W_d, the heavy W_c of Figure 35 raises no
    false alarm at the reference step; with 6.2.1's W_d it does (6.4)."""
    heavy_low, heavy = run("pendulum-input-low-heavy-wc"), run("pendulum-overweighted")
    w = np.logspace(-3, 3, 7)
    for W1, W2 in zip(heavy_low.design.weights["Wc"], heavy.design.weights["Wc"]):
        np.testing.assert_allclose(W1(1j * w), W2(1j * w), rtol=1e-12)   # the same W_c
    low = heavy_low.metrics.channels[0]
    assert not low.reference_alarms and not low.false_alarms
    assert low.tracking
    assert heavy.metrics.channels[0].reference_alarms      # Figure 35
    assert np.abs(heavy_low.sim.y[:, 0]).max() < UPRIGHT


# ------------------------------------------------------------------ 6.2.4
@pytest.mark.slow
def test_6_2_4_moving_w_d_lower_does_not_make_our_sensor_alarms_useless(run):
    """Thesis 6.2.4: 'moving W_d to lower frequencies as in 6.2.2 renders the
    alarm signals useless'. Measured: it does not, for our design: with the
    W_d of 6.2.2 on both sensor alarms both still track their faults without
    false alarms; what the lower W_d costs is speed (both detect later). The
    claim does not hold here (chapter 08b says so)."""
    band, low = run("pendulum-sensor-faults"), run("pendulum-sensor-faults-low")
    for b, l in zip(band.metrics.channels, low.metrics.channels):
        assert b.tracking and l.tracking
        assert not _useless(l)
        assert l.detection_delay > 2 * b.detection_delay


@pytest.mark.slow
def test_6_2_4_uncertainty_and_faults_both_on_the_output(run):
    """Thesis 6.2.4: with the uncertainty and the faults on the output 'the
    pendulum could be kept upright, but good position control seemed
    impossible; the alarm signals showed a strange behaviour'. Measured with
    6.2.4's weights and 6.2.3's sensor-gain uncertainty: the pendulum stays
    up; the true arm ends off its reference by the arm-sensor bias, but so
    does 6.2.4's (the bias is unobservable either way); the setup is harder
    than 6.2.4 in mu and alarm 2 raises false alarms that 6.2.4's does not."""
    out, inp = run("pendulum-output-faults"), run("pendulum-sensor-faults")
    assert np.abs(out.sim.y[:, 0]).max() < UPRIGHT
    # the arm ends near reference - bias (1 - 1), its error the whole bias
    for r in (out, inp):
        assert abs(r.sim.y[-1, 1] - r.sim.r[-1, 0]) > 0.9
    o1, o2 = out.metrics.channels
    assert o1.tracking and not _useless(o1)
    assert out.mu > inp.mu
    assert len(o2.false_alarms) > len(inp.metrics.channels[1].false_alarms)


# ------------------------------------------------------------------ 6.3.1
@pytest.mark.slow
def test_6_3_1_a_pendulum_sensor_fault_is_tracked_at_its_level(run):
    """Thesis 6.3.1: low-frequency tracking of a pendulum-angle sensor fault
    'worked just as good' as the actuator fault."""
    theta, act = run("pendulum-nd-theta-sensor"), run("pendulum-nd")
    c = theta.metrics.channels[0]
    assert c.tracking and not c.false_alarms and not c.reference_alarms
    assert abs(theta.sim.a[np.searchsorted(theta.sim.t, 34.9), 0] - 1) < 0.02
    assert act.metrics.channels[0].tracking
    assert np.abs(theta.sim.y[theta.sim.t < 35, 0]).max() < 0.05


@pytest.mark.slow
def test_6_3_1_an_arm_sensor_fault_cannot_be_tracked_at_low_frequency(run):
    """Thesis 6.3.1: 'a low frequency tracking of a fault on the arm position
    sensor was not possible'. The bias is unobservable, so the column of f
    at s = 0 is fixed for every controller and mu >= 510."""
    arm = run("pendulum-nd-arm-sensor")
    W = arm.design.weights
    bound = abs(W["Wf"].dcgain()) * np.hypot(abs(W["Wc"][1].dcgain()), abs(W["Wd"].dcgain()))
    assert bound == pytest.approx(510, rel=1e-3)
    assert arm.mu >= bound * (1 - 1e-3)
    assert not arm.metrics.channels[0].tracking
    assert abs(arm.sim.a[-1, 0]) < 0.2                # the alarm forgets the bias


@pytest.mark.slow
def test_6_3_1_the_combined_diagnosis_raises_false_alarms_on_the_arm_alarm(run):
    """Thesis 6.3.1: a combined diagnosis (low pass for the pendulum-angle
    sensor, band pass for the arm sensor) 'did not work well - it was
    difficult to avoid false alarms on the alarm signal for the arm
    position'. Measured: the low-pass alarm tracks; the band-pass arm alarm
    raises false alarms and does not track, while the band pass on both
    sensors (6.2.4) makes the same alarm track without them."""
    comb, band = run("pendulum-nd-combined"), run("pendulum-sensor-faults")
    a1, a2 = comb.metrics.channels
    assert a1.tracking and not a1.false_alarms
    assert a2.false_alarms or a2.reference_alarms
    assert not a2.tracking
    b2 = band.metrics.channels[1]
    assert b2.tracking and not b2.false_alarms and not b2.reference_alarms


# ------------------------------------------------------------------ 6.4
def test_6_4_a_small_constant_w_a_barely_changes_the_results(run):
    """Thesis 6.4: 'choosing W_a to be a small constant does not alter the
    simulation results very much'."""
    const, ref = run("pendulum-input-const-wa"), run("pendulum-input")
    c, r = const.metrics.channels[0], ref.metrics.channels[0]
    assert c.tracking and r.tracking
    assert not c.false_alarms and not c.reference_alarms
    assert abs(c.detection_delay - r.detection_delay) < 0.05
    assert abs(const.mu - ref.mu) < 0.05 * ref.mu
    # the alarms differ by a few percent of the ideal alarm's peak
    scale = np.abs(ref.sim.a).max()
    assert np.abs(const.sim.a - ref.sim.a).max() < 0.2 * scale
    assert np.abs(const.sim.y[:, 1] - ref.sim.y[:, 1]).max() < 0.05


def test_6_4_a_constant_w_f_makes_robust_performance_harder(run):
    """Thesis 6.4: a constant W_f 'makes it harder to achieve robust
    performance'. Measured: mu rises (a little: the constant has the low
    pass's gain where W_d listens) and the alarm stops tracking, because a
    constant W_f no longer asks the design to estimate the slow fault."""
    const, ref = run("pendulum-input-const-wf"), run("pendulum-input")
    assert const.mu > ref.mu
    assert ref.metrics.channels[0].tracking
    assert not const.metrics.channels[0].tracking
    assert const.metrics.channels[0].relative_error > TRACKING_MAX_RELATIVE_ERROR


@pytest.mark.slow
def test_6_4_sensors_and_actuator_cannot_be_diagnosed_at_the_same_time(run):
    """Thesis 6.4: 'impossible to get a good diagnosis on both sensors and the
    actuator at the same time'. Three alarms on one design: mu far above the
    sensor-only design's, and at least one alarm that the specialised
    designs (6.2.1 for the actuator, 6.2.4 for the sensors) make track does
    not track."""
    both = run("pendulum-input-all-faults")
    sensors, actuator = run("pendulum-sensor-faults"), run("pendulum-input")
    assert both.mu > 2 * sensors.mu
    specialised = [sensors.metrics.channels[0], sensors.metrics.channels[1],
                   actuator.metrics.channels[0]]
    assert all(ch.tracking for ch in specialised)
    assert any(_useless(ch) for ch in both.metrics.channels)
    assert sum(ch.tracking for ch in both.metrics.channels) < 3


# ------------------------------------------------------------------ 4.5
#: The designs whose controllers are compared with thesis 4.5's "differences
#: of an order of 10^10 in magnitude are not unusual".
SPREAD_DESIGNS = ["pendulum-input", "pendulum-input-low", "pendulum-overweighted",
                  "pendulum-sensor-faults"]


def pole_spread(K):
    """Largest over smallest magnitude of the nonzero poles of ``K``."""
    p = np.abs(np.linalg.eigvals(K.A))
    p = p[p > 1e-12 * max(1.0, p.max())]
    return p.max() / p.min()


def test_4_5_controller_poles_span_many_decades(run):
    """Thesis 4.5: the poles of a DK controller span up to 10^10. Measured:
    between 10^7 and 10^10 for the pendulum designs, each confirmed by the
    poles of the closed loop being stable (the extremes are real modes of the
    controller, not rounding)."""
    spreads = {}
    for name in SPREAD_DESIGNS:
        r = run(name)
        spreads[name] = pole_spread(r.result.K_raw)
        assert np.all(np.linalg.eigvals(r.result.CL.A).real < 0)
    assert all(1e7 < s < 1e10 for s in spreads.values()), spreads
    assert max(spreads.values()) > 1e9


# ------------------------------------------------- the design-file keys used
def test_a_design_file_can_give_each_alarm_its_own_post_filter():
    """pendulum-nd-combined: alarm 1 low pass, alarm 2 band pass times a high
    pass times a scale (alarm_filters); each fault's ideal alarm is its
    alarm's target."""
    d = designs.build("pendulum-nd-combined")
    w = np.logspace(-3, 2, 9)
    low = 4 / (1j * w + 4)
    spec_bp = d.spec["alarm_filters"][1][0]
    band = designs.build("pendulum-input").weights["Wd"]
    hp = (1j * w) ** 2 / ((1j * w) ** 2 + 1j * w + 0.25)
    np.testing.assert_allclose(d.alarm_filter[0, 0](1j * w), low, rtol=1e-10)
    scale = d.spec["alarm_filters"][1][2]["value"]           # a scale for one threshold
    np.testing.assert_allclose(d.alarm_filter[1, 1](1j * w), scale * band(1j * w).ravel() * hp,
                               rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(d.alarm_filter[0, 1](1j * w), 0, atol=1e-14)
    assert spec_bp["gain"] == 6000
    # the ideal alarm of each fault column: that fault's alarm's filter
    t = np.linspace(0, 20, 2001)
    f = np.column_stack([np.clip(t - 2, 0, 1), np.clip(t - 5, 0, 1)])
    ideal = d.ideal_alarm(t, f)
    lp = 4 * (t - 2 - (1 - np.exp(-4 * np.clip(t - 2, 0, None))) / 4) * (t >= 2)
    lp = lp - 4 * (t - 3 - (1 - np.exp(-4 * np.clip(t - 3, 0, None))) / 4) * (t >= 3)
    np.testing.assert_allclose(ideal[:, 0], lp / 4, atol=2e-3)       # 4/(s+4) of a unit ramp-step
    assert abs(ideal[-1, 1]) < 1e-2 * np.abs(ideal[:, 1]).max()      # a band pass forgets a level
    # a design without alarm_filters keeps one target for every fault
    one = designs.build("pendulum-sensor-faults")
    assert one.alarm_targets == ()


def test_alarm_filters_and_the_scenario_method_are_checked(tmp_path, monkeypatch):
    import json
    import shutil
    folder = tmp_path / "designs"
    shutil.copytree(designs.DESIGN_DIR, folder)
    monkeypatch.setattr(designs, "DESIGN_DIR", folder)
    path = folder / "pendulum-nd-combined.json"
    spec = json.loads(path.read_text())
    spec["alarm_filters"] = spec["alarm_filters"][:1]
    path.write_text(json.dumps(spec))
    with pytest.raises(designs.DesignFileError, match="alarm_filters.*n_a = 2"):
        designs.load_spec("pendulum-nd-combined")
    spec["alarm_filters"] = [["Wq"], []]
    path.write_text(json.dumps(spec))
    with pytest.raises(designs.DesignFileError, match=r"alarm_filters\[0\]\[0\]"):
        designs.load_spec("pendulum-nd-combined")
    path = folder / "pendulum-nd-theta-sensor.json"
    spec = json.loads(path.read_text())
    spec["scenario"]["method"] = "euler"
    path.write_text(json.dumps(spec))
    with pytest.raises(designs.DesignFileError, match="scenario.method.*etdrk4"):
        designs.load_spec("pendulum-nd-theta-sensor")
