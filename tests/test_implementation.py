"""Reduced and sampled controllers with measurement noise (beyond the thesis)."""
import warnings

import control
import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu._validate import lower_lft
from fourdof_edu.implementation import (SAMPLING_RATIO, compare_alarms, implement,
                                        measurement_noise, reduce_controller,
                                        sample_controller, sampling_period)
from fourdof_edu.mu import mussv


@pytest.fixture(scope="module")
def pend():
    d = designs.build("pendulum-input")
    res = d.synthesize("dk")
    ev = d.evaluate(res)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        im = implement(d, res, ev)
    return d, res, ev, im


def test_the_reduced_controller_is_the_lowest_order_that_keeps_mu_and_alarms(pend):
    d, res, ev, im = pend
    red = im.reduced
    assert red.n_unstable <= red.order < res.controller_order
    assert red.K_raw.nstates == red.order
    # mu recomputed independently on the reduced closed loop
    CL = lower_lft(d.P, red.K_raw, d.nmeas, d.ncon)
    assert np.max(np.linalg.eigvals(CL.A).real) < 0
    mu = mussv(CL, d.blk, d.omega)
    assert np.max(mu.upper) <= 1.05 * res.mu_peak
    assert compare_alarms(red.metrics, ev.metrics).within(0.10)
    # every lower order failed a criterion
    for entry in red.tried:
        if entry["order"] < red.order:
            assert not (entry["stable"] and entry["mu_ok"] and entry["alarms_ok"])
    assert [e["order"] for e in red.tried] == list(range(red.n_unstable, red.order + 1))


def test_sampling_period_follows_its_rule(pend):
    d, res, ev, im = pend
    Ts, wb = sampling_period(d, im.reduced.K)
    assert Ts == pytest.approx(SAMPLING_RATIO / wb)
    # wb is the larger of the loop crossover and the alarm filter's upper
    # 3 dB corner, found here on an independent grid
    G, K22 = d.nominal, im.reduced.K.K22
    w = np.logspace(-2, 4, 4000)
    loop = np.array([np.linalg.norm(K22(1j * x) @ G(1j * x), 2) for x in w])
    wc = w[np.nonzero(loop >= 1)[0][-1]]
    F = np.abs(d.alarm_target(1j * w)).ravel()
    wa = w[np.nonzero(F >= F.max() / np.sqrt(2))[0][-1]]
    assert wb == pytest.approx(max(wc, wa), rel=0.02)
    assert Ts == im.Ts and im.sim_sampled.t[-1] == pytest.approx(d.scenario().t_end)


def test_sample_controller_is_control_sample_system_and_validates():
    K = control.ss([[-1.0, 0.0], [1.0, -3.0]], [[1.0, 0.0], [0.0, 1.0]],
                   [[1.0, 0.0], [0.0, 1.0]], np.zeros((2, 2)))
    for m in ("tustin", "zoh"):
        Kd = sample_controller(K, 0.05, m)
        ref = control.sample_system(K, 0.05, method=m)
        np.testing.assert_allclose(Kd.A, ref.A, atol=1e-14)
        assert Kd.dt == 0.05
    # the package's one wording (_validate.as_positive_float)
    with pytest.raises(ValueError, match=r"Parameter Ts should be finite and > 0, but got 0\.0\."):
        sample_controller(K, 0.0)
    with pytest.raises(TypeError, match="Parameter Ts should be a real number, but got bool True"):
        sample_controller(K, True)
    with pytest.raises(ValueError, match="Parameter method should be 'tustin' or 'zoh'"):
        sample_controller(K, 0.1, "euler")


def test_the_sampled_controller_keeps_the_pendulum_up_and_detects_the_fault(pend):
    d, res, ev, im = pend
    sim, m = im.sim_sampled, im.metrics_sampled
    assert np.abs(sim.y[:, 0]).max() < 0.1
    assert abs(sim.y[sim.t > 48, 1].mean() - 1) < 0.1
    ch = m.channels[0]
    assert ch.detection_delay is not None and ch.detection_delay < 1.0
    assert not ch.false_alarms and not ch.reference_alarms
    # the threshold was raised above the design's to clear the noise
    assert im.threshold[0] >= d.threshold(sim)


def test_the_noise_is_the_stated_band_limited_seeded_noise(pend):
    d, res, ev, im = pend
    nz = measurement_noise()
    assert (float(np.max(nz.std)), nz.bandwidth, nz.seed) == (3e-4, 50.0, 0)
    sim = im.sim_sampled
    # y_m = y + noise here (no sensor fault, unit sensor gain)
    noise = sim.y_m - sim.y
    rms = np.sqrt(np.mean(noise ** 2, axis=0))
    assert np.all(np.abs(rms / 3e-4 - 1) < 0.1)
    assert np.all(np.abs(ev.sim.y_m - ev.sim.y) < 1e-12)   # the full run is noise-free


def test_implementation_does_not_go_through_the_command_line():
    """The design layer evaluates designs; implementation.py uses it, not the CLI."""
    import ast
    import fourdof_edu.implementation as impl
    tree = ast.parse(open(impl.__file__, encoding="utf-8").read())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m and m.endswith("__main__") for m in imported), imported


def test_implement_checks_a_given_reduced_controller(pend):
    d, res, ev, im = pend
    # a reduced controller computed once can be passed (a study over noise
    # levels); anything else is refused before any simulation
    with pytest.raises(TypeError, match="Parameter reduced should be the ReducedController"):
        implement(d, res, ev, reduced=im.reduced.K)
