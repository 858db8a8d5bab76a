"""The weight explorer: the headless fourdof_edu.explore (parameters,
explore()) and the ipywidgets UI of fourdof_edu.widgets over it.

The parametrisation is checked against the weights' frequency responses
computed from the design files with numpy (not with our realisations), the
numbers of explore() against an independent scoring of the simulation, and
the false alarm of thesis Figure 35 against the behaviour the thesis reports.
"""
import math

import control
import matplotlib.pyplot as plt
import numpy as np
import pytest
import scipy.signal

from fourdof_edu import designs, widgets
# the module's names (fourdof_edu.explore itself is the function)
from fourdof_edu.explore import (explore, numbers_table, parameter_values,
                                 parameters, weight_values)
from fourdof_edu.diagnosis import AlarmMetrics
from fourdof_edu.hinf import SynthesisError
from fourdof_edu.mu import mussv
from fourdof_edu.norms import hinfnorm

NAME = "pendulum-input"
W = np.logspace(-4, 4, 400)


def response(sys, w=W):
    """Frequency response of a SISO system or a constant."""
    if np.isscalar(sys):
        return np.full(np.shape(w), float(sys), complex)
    return np.asarray(sys(1j * np.asarray(w))).reshape(-1)


def spec_response(wspec, s):
    """A weight of a design file evaluated from its numbers with numpy."""
    if wspec["type"] == "const":
        return np.full(s.shape, wspec["value"], complex)
    if wspec["type"] == "nd":
        return (wspec.get("gain", 1.0) * np.polyval(wspec["num"], s)
                / np.polyval(wspec["den"], s))
    z = np.array([complex(*v) for v in wspec["zeros"]])
    p = np.array([complex(*v) for v in wspec["poles"]])
    return (wspec["gain"] * np.prod(s[:, None] - z, axis=1)
            / np.prod(s[:, None] - p, axis=1))


# ------------------------------------------------------------ parameters
@pytest.mark.parametrize("name", designs.names())
def test_parameter_ranges_contain_the_defaults(name):
    params = parameters(name)
    assert params, name
    for key, p in params.items():
        assert key == p.name and p.log
        assert 0 < p.low < p.default < p.high, p
        assert p.description and p.weight
        # the default is a position of the slider (steps of 1/50 decade)
        steps = (math.log10(p.default) - math.log10(p.low)) * 50
        assert abs(steps - round(steps)) < 1e-9, p


def test_low_pass_parameters_are_dc_gain_and_corner():
    d = designs.build(NAME)
    p = parameters(NAME)
    for i in range(2):
        Wi = d.weights["Wc"][i]
        assert p[f"Wc{i}_gain"].default == pytest.approx(control.dcgain(Wi), rel=1e-12)
        assert p[f"Wc{i}_corner"].default == pytest.approx(-Wi.poles()[0].real, rel=1e-12)
    assert p["Wf_gain"].default == pytest.approx(control.dcgain(d.weights["Wf"]), rel=1e-12)
    assert p["Wu_value"].default == d.weights["Wu"].D[0, 0]
    # the band pass W_d and the high pass W_a are scaled and shifted
    assert {"Wd_gain", "Wd_shift", "Wa_gain", "Wa_shift"} <= set(p)


def test_weight_values_scale_and_shift_the_design_file_weights():
    spec = designs.load_spec(NAME)["weights"]
    k, c, g, wc = 2.5, 0.4, 120.0, 0.03
    over = weight_values(NAME, Wd_gain=k, Wd_shift=c, Wc0_gain=g,
                                 Wc0_corner=wc, Wu_value=0.2)
    assert sorted(over) == ["Wc", "Wd", "Wu"]
    s = 1j * W
    # W_d(s) -> k W_d(s / c): same shape, moved along the frequency axis
    # (evaluating a state-space model near the zero at 1e-5 rad/s costs digits)
    np.testing.assert_allclose(response(over["Wd"]),
                               k * spec_response(spec["Wd"], s / c), rtol=1e-6)
    np.testing.assert_allclose(response(over["Wc"][0]), g / (s / wc + 1), rtol=1e-10)
    # the other channel keeps the design file's weight
    np.testing.assert_allclose(response(over["Wc"][1]),
                               spec_response(spec["Wc"][1], s), rtol=1e-10)
    assert over["Wu"] == pytest.approx(0.2)
    # defaults give the design file's design: nothing to override
    defaults = {n: p.default for n, p in parameters(NAME).items()}
    assert weight_values(NAME, **defaults) == {}


@pytest.mark.parametrize("other", ["pendulum-input-low", "pendulum-overweighted"])
def test_parameter_values_give_the_other_designs_weights(other):
    """6.2.2 and 6.4 are 6.2.1 with weights moved: the parameters find how."""
    values = parameter_values(other, NAME)
    assert None not in values.values()
    d = designs.build(NAME, **weight_values(NAME, **values))
    ref = designs.build(other)
    for label, Wref in ref.siso_weights().items():
        np.testing.assert_allclose(response(d.siso_weights()[label]),
                                   response(Wref), rtol=1e-6, err_msg=label)
    # the same generalized plant, seen through its frequency response
    w = np.logspace(-3, 3, 7)
    np.testing.assert_allclose(d.P(1j * w), ref.P(1j * w), rtol=1e-7, atol=1e-12)


def test_parameter_values_of_pendulum_input_low():
    values = parameter_values("pendulum-input-low", NAME)
    # thesis 6.2.2: W_d moved down in frequency and made a bit smaller
    assert values["Wd_shift"] == pytest.approx(0.3, rel=1e-9)
    assert values["Wd_gain"] == pytest.approx(0.7, rel=1e-6)
    assert values["Wc0_gain"] == 50.0
    # a low-pass W_d (pendulum-nd) is no scale or shift of the band pass
    nd = parameter_values("pendulum-nd", NAME)
    assert nd["Wd_gain"] is None and nd["Wd_shift"] is None


# ----------------------------------------------------------------- errors
def test_unknown_parameter_names_the_designs_parameters():
    with pytest.raises(ValueError, match=r"no weight parameter 'Wc_gain'.*Wc0_gain.*Wc1_gain"):
        explore(NAME, Wc_gain=2.0)
    with pytest.raises(ValueError, match="no weight parameter 'Wq_value'"):
        weight_values(NAME, Wq_value=1.0)
    with pytest.raises(ValueError, match="Parameter Wd_gain should be finite and > 0"):
        explore(NAME, Wd_gain=-1.0)
    with pytest.raises(TypeError, match="Parameter Wd_gain should be a real number"):
        explore(NAME, Wd_gain="big")
    with pytest.raises(ValueError, match="Parameter method should be 'hinf'"):
        explore(NAME, method="h2")
    with pytest.raises(ValueError, match="Unknown design 'nope'"):
        parameters("nope")


# ---------------------------------------------------------------- explore
def _finite_numbers(res):
    n = res.numbers
    for key in ("gamma", "mu_peak", "tracking_error", "pendulum_sway"):
        assert np.isfinite(n[key]), (key, n)
    assert n["controller_order"] > 0
    # a delay, or a reason why there is none: missed, or crossed without
    # tracking (Wd_shift 10, Wf_corner 0.001: the wrong sign)
    assert np.isfinite(n["detection_delay"]) == (n["missed"] + n["not_tracking"] == 0)
    assert n["not_tracking"] == sum(t is False and d is not None for t, d in
                                    zip(n["alarm_tracks"], n["detection_delays"]))
    assert isinstance(res.metrics, AlarmMetrics)
    assert len(res.metrics.channels) == res.design.n_a
    assert np.all(np.isfinite(res.sim.a)) and np.all(np.isfinite(res.sim.y))


def test_explore_defaults_is_the_design_file_design():
    res = explore(NAME, figure=False)
    _finite_numbers(res)
    assert res.values == {n: p.default for n, p in parameters(NAME).items()}
    ref = designs.build(NAME).synthesize("hinf")
    assert res.numbers["gamma"] == pytest.approx(ref.gamma, rel=1e-9)
    assert res.numbers["mu_peak"] == pytest.approx(ref.mu_peak, rel=1e-9)
    # thesis 6.2.1: the alarm reacts to the fault, not to the reference step
    assert res.numbers["reference_alarms"] == 0
    assert res.numbers["false_alarms"] == 0


@pytest.mark.parametrize("pname", list(parameters(NAME)))
def test_explore_over_the_slider_range(pname):
    p = parameters(NAME)[pname]
    for v in (p.low, p.high):
        res = explore(NAME, figure=False, **{pname: v})
        _finite_numbers(res)
        assert res.values[pname] == v


def test_numbers_match_an_independent_scoring():
    # the over-weighted arm weight: detections and reference alarms to count
    res = explore(NAME, Wc1_gain=30.0, figure=False)
    d, sim, n = res.design, res.sim, res.numbers
    mu = mussv(res.result.CL, d.blk, d.omega)
    # the peak is refined between the grid points: at least the grid's
    # largest value, and the upper bound evaluated at its frequency
    assert n["mu_peak"] >= np.max(mu.upper) * (1 - 1e-12)
    at = mussv(res.result.CL, d.blk, [res.result.mu_peak_frequency])
    assert n["mu_peak"] == pytest.approx(float(np.max(at.upper)), rel=1e-6)
    norm, _ = hinfnorm(res.result.CL)
    assert norm <= n["gamma"] * (1 + 1e-6)
    assert n["controller_order"] == res.result.K_raw.nstates

    t, a = sim.t, np.abs(sim.a[:, 0])
    f = sim.f[:, 0]
    # the ideal alarm W_d f, here with scipy, and a quarter of its peak
    Wd = d.weights["Wd"]
    ideal = scipy.signal.lsim((Wd.A, Wd.B, Wd.C, Wd.D), f, t)[1]
    thr = 0.25 * np.max(np.abs(ideal))
    assert res.threshold == pytest.approx(thr, rel=1e-6)
    above = a > thr
    starts = t[1:][above[1:] & ~above[:-1]]
    # the fault ramps from t = 5 to 15 and the reference steps at t = 35
    assert n["false_alarms"] == np.sum(starts < 5.0) == 0
    assert n["reference_alarms"] == np.sum(starts >= 35.0) > 0
    # measured from the first sample at which the fault is nonzero
    onset = t[np.argmax(f > 0)]
    assert 5.0 < onset <= 5.0 + 0.011
    assert n["detection_delay"] == pytest.approx(t[np.argmax(above)] - onset, abs=1e-9)
    assert n["pendulum_sway"] == np.max(np.abs(sim.y[:, 0]))
    after = t >= 35.0
    e = sim.y[after, 1] - sim.r[after, 0]
    assert n["tracking_error"] == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-2)


def test_figure_shows_weights_mu_and_the_simulation():
    res = explore(NAME)
    fig = res.figure
    assert len(fig.axes) == 4
    ax_w, ax_mu, ax_y, ax_a = fig.axes
    assert ax_w.get_xscale() == "log" and ax_w.get_yscale() == "log"
    # the figure is plotting.plot_explore's (tests/test_figures.py checks
    # its drawing): one line per weight, constants included
    assert len(ax_w.lines) == len(res.design.siso_weights())
    np.testing.assert_array_equal(ax_mu.lines[0].get_ydata(), res.result.mu.upper)
    np.testing.assert_array_equal(ax_a.lines[0].get_ydata(), res.sim.a[:, 0])
    levels = {round(abs(line.get_ydata()[0]), 12) for line in ax_a.lines[1:]}
    assert levels == {round(res.threshold, 12)}
    plt.close(fig)


def test_a_cached_simulation_equals_a_computed_one(tmp_path, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(tmp_path))
    first = explore(NAME, figure=False, Wc1_gain=3.0)      # computed, stored
    assert any(tmp_path.rglob("*.joblib"))          # the design cache wrote its entries
    again = explore(NAME, figure=False, Wc1_gain=3.0)      # loaded
    fresh = explore(NAME, figure=False, Wc1_gain=3.0, cache=False)
    np.testing.assert_array_equal(again.sim.a, first.sim.a)
    np.testing.assert_array_equal(again.sim.y, first.sim.y)
    np.testing.assert_allclose(fresh.sim.a, first.sim.a, rtol=1e-12, atol=0)
    assert again.numbers == first.numbers
    # another weight is another key: not the stored run
    other = explore(NAME, figure=False, Wc1_gain=10.0)
    assert not np.allclose(other.sim.y, first.sim.y)
    with pytest.raises(TypeError, match="Parameter cache should be True or False"):
        explore(NAME, cache="yes")


# ------------------------------------------------- does the alarm track?
def _window_measures(sim, ideal, window):
    """Correlation and relative L2 error of alarm 1 against an ideal alarm,
    over the samples from ``window`` s before the fault's onset to its last
    nonzero sample (the fault window of diagnosis' module docstring)."""
    t, f = sim.t, sim.f[:, 0]
    on = np.nonzero(f != 0)[0]
    keep = (t >= t[on[0]] - window) & (t <= t[on[-1]])
    a, ai = sim.a[keep, 0], ideal[keep]
    return np.corrcoef(a, ai)[0, 1], np.linalg.norm(a - ai) / np.linalg.norm(ai)


def test_the_numbers_say_whether_the_alarm_tracks_its_fault():
    """Issue 13 section 2: crossing the threshold is not yet tracking. On
    pendulum-input the alarm follows W_d f; the measures are recomputed
    here with scipy's lsim of W_d and numpy."""
    res = explore(NAME, figure=False)
    n, d, sim = res.numbers, res.design, res.sim
    Wd = d.weights["Wd"]
    ideal = scipy.signal.lsim((Wd.A, Wd.B, Wd.C, Wd.D), sim.f[:, 0], sim.t)[1]
    corr, rel = _window_measures(sim, ideal, res.metrics.window)
    assert n["alarm_correlation"][0] == pytest.approx(corr, abs=1e-3)
    assert n["alarm_relative_error"][0] == pytest.approx(rel, abs=1e-3)
    assert corr >= 0.7 and rel <= 1.0      # the criteria of diagnosis
    assert n["alarm_tracks"] == (True,) and n["not_tracking"] == 0
    assert np.isfinite(n["detection_delay"])
    table = numbers_table(n)
    assert "alarm tracks its fault" in table and "does not track" not in table
    assert "detects and tracks fault 1" in table


def test_a_detection_that_does_not_track_is_no_success():
    """The incomplete article setup (thesis 5.1): alarm 1 crosses its
    threshold, but with the wrong shape; the table and the numbers say so."""
    res = explore("article-incomplete", figure=False)
    n, d, sim = res.numbers, res.design, res.sim
    ideal = d.ideal_alarm(sim.t, sim.f)[:, 0]
    corr, rel = _window_measures(sim, ideal, res.metrics.window)
    assert corr < 0.7 or rel > 1.0        # independently: it does not track
    assert n["detection_delays"][0] is not None and n["missed"] == 0
    assert n["alarm_tracks"][0] is False and n["not_tracking"] == 1
    # the slowest alarm's delay is no delay of a working diagnosis
    assert math.isnan(n["detection_delay"])
    # alarm 2 has no fault to track: not judged
    assert n["alarm_tracks"][1] is None
    table = numbers_table(n)
    assert "does not track its fault" in table and '">no</b>' in table
    assert "does not track it" in repr(res)


# ------------------------------------------------------- thesis Figure 35
@pytest.mark.parametrize("method", ["hinf", "dk"])
def test_one_slider_gives_the_false_alarm_of_figure_35(method):
    """Thesis 6.4: weigh the control too much and the alarm fires on the
    reference change. It is the arm-position weight W_c[1] that does it
    (the reference moves the arm): about 30 times its design value."""
    base = explore(NAME, method=method, figure=False)
    over = explore(NAME, method=method, Wc1_gain=30.0, figure=False)
    assert base.numbers["reference_alarms"] == 0
    assert over.numbers["reference_alarms"] >= 1
    assert over.numbers["false_alarms"] == 0
    # the price of the better tracking is the false alarm
    assert over.numbers["tracking_error"] < base.numbers["tracking_error"]
    ch = over.metrics.channels[0]
    assert all(35.0 <= e.start < 40.0 for e in ch.reference_alarms)


def test_weighing_the_pendulum_angle_gives_no_reference_alarm():
    p = parameters(NAME)["Wc0_gain"]
    res = explore(NAME, Wc0_gain=p.high, figure=False)
    assert res.numbers["reference_alarms"] == 0
    # the controller holds the pendulum stiller and lets the arm lag
    base = explore(NAME, figure=False)
    assert res.numbers["pendulum_sway"] < base.numbers["pendulum_sway"]
    assert res.numbers["tracking_error"] > base.numbers["tracking_error"]


# ----------------------------------------------------------------- widget
def _png(w):
    return w.output.outputs[0]["data"]["image/png"]


@pytest.fixture(scope="module")
def default_widget():
    """One explorer built with the defaults, for the tests that do not move
    its sliders (a failed redesign changes only its status line)."""
    return widgets.weight_explorer(NAME)


def test_widget_builds_sliders_and_draws_once(default_widget):
    import ipywidgets
    w = default_widget
    assert isinstance(w, ipywidgets.Widget)
    params = parameters(NAME)
    assert list(w.sliders) == list(params)
    for key, s in w.sliders.items():
        assert isinstance(s, ipywidgets.FloatLogSlider)
        assert not s.continuous_update
        assert s.value == params[key].default
        assert 10 ** s.min == pytest.approx(params[key].low)
        assert 10 ** s.max == pytest.approx(params[key].high)
    # built with the defaults: the figure and the numbers are there, and the
    # pyplot figure is closed (the widget shows it as an image)
    assert w.last is not None and w.last.values == w.values()
    assert not plt.fignum_exists(w.last.figure.number)
    assert _png(w) and "mu peak" in w.output.outputs[1]["data"]["text/html"]
    assert w.progress.value == w.progress.max


def test_widget_slider_and_buttons_redesign_and_redraw():
    w = widgets.weight_explorer(NAME)
    png, table = _png(w), w.output.outputs[1]["data"]["text/html"]
    w.sliders["Wc1_gain"].value = 30.0          # a released slider redesigns
    assert w.last.values["Wc1_gain"] == 30.0
    assert w.last.numbers["reference_alarms"] >= 1
    assert _png(w) != png
    assert w.output.outputs[1]["data"]["text/html"] != table
    w.dk_button.click()
    assert w.last.result.method == "dk" and w.last.values["Wc1_gain"] == 30.0
    assert w.last.result.dk is not None
    assert "DK redesign" in w.status.value
    w.hinf_button.click()
    assert w.last.result.method == "hinf"
    assert "H-infinity redesign" in w.status.value


def test_widget_reports_a_failed_redesign_and_keeps_the_figure(default_widget, monkeypatch):
    w = default_widget
    png, last = _png(w), w.last

    def fail(*args, **kwargs):
        raise SynthesisError("no stabilising controller at gamma = 1e6")

    monkeypatch.setattr(widgets, "explore", fail)
    assert w.redesign("hinf") is None
    assert "redesign failed" in w.status.value and "gamma = 1e6" in w.status.value
    assert _png(w) == png and w.last is last


# ----------------------------------------------------------------- layers
def _imports(module, top_level_only):
    """Modules a source file imports (parsed, not run), top level or all."""
    import ast
    import importlib.util
    path = importlib.util.find_spec(module).origin
    tree = ast.parse(open(path, encoding="utf-8").read())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


def _names_from(module, source_module):
    import ast
    import importlib.util
    path = importlib.util.find_spec(module).origin
    tree = ast.parse(open(path, encoding="utf-8").read())
    return {a.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
            and node.module == source_module for a in node.names}


def test_explore_is_headless_and_tradeoff_uses_only_the_progress_bar_of_the_widgets():
    """Issue 16: the plain explorer is below the widgets, the tradeoff maps
    compute with it, not with the UI (from widgets they take only the
    notebook's progress bar of ``progress=True``); ipywidgets waits until a
    widget is asked for."""
    every = _imports("fourdof_edu.explore", top_level_only=False)
    assert not {m for m in every if m.startswith(("ipywidgets", "IPython"))}, every
    assert not {m for m in every if m.endswith((".widgets", ".tradeoff"))}, every
    assert _names_from("fourdof_edu.tradeoff", "fourdof_edu.widgets") == {
        "ProgressBar", "in_kernel"}
    assert "fourdof_edu.explore" in _imports("fourdof_edu.tradeoff", True)
    every = _imports("fourdof_edu.tradeoff", top_level_only=False)
    assert not {m for m in every if m.startswith(("ipywidgets", "IPython"))}, every


def test_widgets_re_exports_the_moved_names():
    import sys
    from fourdof_edu import tradeoff
    ex = sys.modules["fourdof_edu.explore"]
    for name in ("Param", "ExploreResult", "parameters", "weight_values",
                 "parameter_values", "explore", "tracking_error",
                 "numbers_table"):
        assert getattr(widgets, name) is getattr(ex, name), name
    assert widgets.ProgressBar is tradeoff.ProgressBar
