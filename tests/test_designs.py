"""The designs of the thesis: files, interconnections and required behaviour.

The article example (thesis chapter 5) is designed by DK-iteration and
simulated in the scenario of Figure 23; the tests check the behaviour the
thesis reports (Figures 24 and 27), not numbers of our own code.
"""
import dataclasses

import control
import numpy as np
import pytest

from fourdof_edu import designs
from fourdof_edu.diagnosis import alarm_metrics
from fourdof_edu.mu import mussv
from fourdof_edu.plants import tyler_morari

ARTICLE = ["article-incomplete", "article-complete"]


def freq(sys, w):
    return np.moveaxis(np.atleast_3d(sys(1j * np.asarray(w))), -1, 0)


# ---------------------------------------------------------------- files
@pytest.mark.parametrize("name", designs.names())
def test_design_file_is_complete_and_explained(name):
    spec = designs.load_spec(name)
    for key in ("name", "title", "thesis", "plant", "sizes", "weights",
                "systems", "inputvar", "outputvar", "input_to", "nmeas",
                "ncon", "blk", "omega", "scenario"):
        assert key in spec, f"{name}: missing {key}"
    assert spec["name"] == name
    for wname, w in spec["weights"].items():
        for part in (w if isinstance(w, list) else [w]):
            assert len(part.get("why", "")) > 20, f"{name}: weight {wname} has no reason"
    assert len(spec["scenario"].get("why", "")) > 20
    d = designs.build(name)
    # a block [r, c] is an r-by-c perturbation from c outputs z to r inputs w
    blk = np.asarray(spec["blk"])
    r = np.abs(blk[:, 0])
    c = np.where(blk[:, 1] == 0, r, blk[:, 1])
    assert d.P.ninputs == r.sum() + d.ncon
    assert d.P.noutputs == c.sum() + d.nmeas
    assert d.nmeas == d.n_r + d.n_y and d.ncon == d.n_a + d.n_u


def test_a_design_name_must_be_a_name_not_a_path():
    """'../designs/article-complete' names the real file through a path; it
    is refused before any file is opened, and the message lists the names."""
    for bad in ("../designs/article-complete", "article-complete.json",
                "/tmp/article-complete", "designs/article-complete", ""):
        for call in (designs.load_spec, designs.build):
            with pytest.raises(ValueError, match="not a path.*Known designs: .*article-complete"):
                call(bad)
    with pytest.raises(TypeError, match="design name.*Known designs"):
        designs.load_spec(3)


def test_a_list_of_weights_of_the_wrong_length_names_the_argument():
    """Wn weighs the two measurement-noise channels of the complete setup."""
    with pytest.raises(ValueError, match=r"Parameter Wn should be one SISO weight "
                       r"for all channels or a list of 2 .* got a list of 5"):
        designs.build("article-complete", Wn=[0.01] * 5)
    # the right length works and gives one weight per channel, as asked
    d = designs.build("article-complete", Wn=[0.01, 0.02])
    assert [float(W.D[0, 0]) for W in d.weights["Wn"]] == [0.01, 0.02]
    np.testing.assert_allclose(freq(d.P, [1.0])[0][10:12, 4:6], np.diag([0.01, 0.02]))


def test_unknown_design_and_weight_give_clear_errors():
    with pytest.raises(ValueError, match="Unknown design 'nope'.*article-complete"):
        designs.build("nope")
    with pytest.raises(ValueError, match="no weight Wq"):
        designs.build("article-complete", Wq=1.0)
    with pytest.raises(ValueError, match="^Weight Wn has unstable poles at 1: a weight "
                       "must be stable"):
        designs.build("article-complete", Wn=control.tf([1], [1, -1]))
    with pytest.raises(ValueError, match="Parameter Wc should be a SISO"):
        designs.build("article-complete", Wc=np.eye(2))


# ------------------------------------------------------ weights (thesis 5.1)
def test_article_weights_follow_the_thesis_text():
    W = designs.build("article-incomplete").weights
    G = tyler_morari()
    mag = lambda S, w: float(np.abs(S(1j * w)))
    # W_c: first-order low pass, DC gain 10, bandwidth 1e-4 rad/s
    assert mag(W["Wc"], 1e-9) == pytest.approx(10, rel=1e-6)
    assert mag(W["Wc"], 1e-4) == pytest.approx(10 / np.sqrt(2), rel=1e-9)
    # W_a: first-order high pass from about 5e-7 to 1
    assert mag(W["Wa"], 1e-9) == pytest.approx(5e-7, rel=1e-3)
    assert mag(W["Wa"], 1e6) == pytest.approx(1, rel=1e-3)
    assert W["Wa"].nstates == 1
    # W_d: band pass peaking just above the process bandwidth
    w = np.logspace(-4, 2, 3000)
    m = np.abs(W["Wd"](1j * w))
    bw = np.abs(G.poles()).max()
    assert bw < w[m.argmax()] < 3 * bw
    assert m[0] < 1e-3 * m.max() and m[-1] < 1e-3 * m.max()
    assert W["Wu"].D[0, 0] == 0.1


def test_the_complete_setup_keeps_the_weights_of_5_1():
    """Thesis 5.2 adds W_f and W_n to the weights of Figure 22; it does not
    change them: the same W_c, W_a, W_d and W_u in both article files,
    compared as frequency responses."""
    inc, com = (designs.build(n).weights for n in ARTICLE)
    w = np.logspace(-6, 3, 200)
    for name in ("Wc", "Wa", "Wd", "Wu"):
        np.testing.assert_allclose(freq(com[name], w), freq(inc[name], w), rtol=1e-12, atol=0)
    assert set(com) - set(inc) == {"Wf", "Wn"}
    # W_f 'exaggerates' the fault: larger than 1 where W_d is large
    wd = np.abs(freq(com["Wd"], w)).ravel()
    band = wd > 0.5 * wd.max()
    assert np.all(np.abs(freq(com["Wf"], w)).ravel()[band] > 1)


@pytest.mark.parametrize("name", ARTICLE)
def test_article_interconnection_against_hand_derivation(name):
    """Figure 21 / Figure 25 written out by hand, compared channel by channel."""
    d = designs.build(name)
    W, G = d.weights, tyler_morari()
    complete = name == "article-complete"
    w = np.array([3e-5, 2e-3, 0.07, 0.5, 4.0])
    P = freq(d.P, w)                                 # (N, 12, 12)
    I2 = np.eye(2)
    # inputs pertin 0:2, f 2:4, n 4:6, r 6:8, a 8:10, u 10:12
    # outputs Wu 0:2, Wc 2:4, Wd 4:6, Wa 6:8, r 8:10, y 10:12
    for k, wk in enumerate(w):
        s = 1j * wk
        Gs = G(s)
        wc, wd, wa = (complex(W[n](s)) for n in ("Wc", "Wd", "Wa"))
        wf = complex(W["Wf"](s)) if complete else 1.0
        wn = complex(W["Wn"](s)) if complete else 1.0
        blocks = [
            (10, 10, Gs),              # y <- u
            (10, 0, Gs),                # y <- pertin
            (10, 2, Gs * wf),           # y <- f
            (10, 4, wn * I2),           # y <- n
            (2, 6, -wc * I2),            # Wc <- r
            (2, 10, wc * Gs),           # Wc <- u
            (2, 4, (0 if complete else wc) * I2),  # Wc <- n
            (4, 8, wd * I2),            # Wd <- a
            (4, 2, -wd * wf * I2),       # Wd <- f
            (6, 8, wa * I2),            # Wa <- a
            (0, 10, 0.1 * I2),          # Wu <- u
            (8, 6, I2),                 # r <- r
            (8, 10, 0 * I2),            # r <- u
        ]
        for ro, co, expected in blocks:
            np.testing.assert_allclose(P[k][ro:ro + 2, co:co + 2], expected, rtol=1e-9,
                                       atol=1e-12 * max(1, np.abs(expected).max()))


# ------------------------------------------------ DK designs and behaviour
@pytest.fixture(scope="module")
def article():
    out = {}
    for name in ARTICLE:
        d = designs.build(name)
        res = d.synthesize("dk")
        out[name] = (d, res, d.evaluate(res))
    return out


def window(sim, lo, hi):
    return (sim.t >= lo) & (sim.t <= hi)


def test_article_incomplete_has_mu_above_one_certified_by_the_lower_bound(article):
    d, res, _ = article["article-incomplete"]
    # recompute on a denser grid than the design's, independently of dkiter
    w = np.logspace(-6, 2, 161)
    mu = mussv(res.CL, d.blk, w)
    assert mu.lower.max() > 1.2          # a perturbation of size < 1/1.2 breaks RP
    assert np.all(mu.lower <= mu.upper * (1 + 1e-9))
    assert res.mu_peak == pytest.approx(mu.upper.max(), rel=0.05)


def test_article_incomplete_raises_a_false_alarm_on_alarm_2(article):
    """Figure 24: the actuator-1 fault shows on alarm 2 as well."""
    d, res, ev = article["article-incomplete"]
    sim, m = ev.sim, ev.metrics
    fault = window(sim, 100, 300)
    a1 = np.abs(sim.a[fault, 0]).max()
    a2 = np.abs(sim.a[fault, 1]).max()
    assert a1 > ev.threshold
    assert a2 > 0.5 * a1                          # a clear false alarm
    # alarm 1 crosses its threshold but does not track the fault (issue 13 §2)
    assert m.channels[0].detected and not m.channels[0].tracking
    ch2 = m.channels[1]
    assert ch2.fault is None                      # alarm 2 tracks no fault here
    assert any(100 <= e.start <= 300 for e in ch2.false_alarms)


def test_article_complete_isolates_the_actuator_1_fault(article):
    """Figure 27: only alarm 1 reacts to the fault, no alarm on the reference."""
    d, res, ev = article["article-complete"]
    sim, m = ev.sim, ev.metrics
    fault = window(sim, 100, 300)
    a1 = np.abs(sim.a[fault, 0]).max()
    a2 = np.abs(sim.a[fault, 1]).max()
    assert a2 < 0.1 * a1
    # no alarm on the reference step (t = 10) on either channel
    for ch in m.channels:
        assert not ch.reference_alarms
        assert not [e for e in ch.false_alarms if e.start < 100]
    assert not m.channels[1].false_alarms
    # alarm 1 detects the fault and follows what an ideal alarm would show
    ch1 = m.channels[0]
    assert ch1.detection_delay is not None and ch1.detection_delay < 30
    ideal = ev.ideal[fault, 0]
    err = np.linalg.norm(sim.a[fault, 0] - ideal) / np.linalg.norm(ideal)
    assert err < 0.3
    # judged as tracking by alarm_metrics too (sign, correlation, relative error)
    assert ch1.tracking, ch1.verdict()


def test_article_complete_tracks_the_reference(article):
    """Figure 27's top half: output 2 follows its reference step to -1, and
    "both the control and the diagnostics are better" (thesis 5.2): before
    the fault output 2 is far closer to its reference than with the
    incomplete setup."""
    d, res, ev = article["article-complete"]
    sim = ev.sim
    before = window(sim, 90, 100)
    gap = np.abs(sim.y[before, 1] + 1).max()
    assert gap < 0.35
    assert np.all(np.abs(sim.y[before, 0]) < 0.35)
    sim_inc = article["article-incomplete"][2].sim
    assert gap < 0.5 * np.abs(sim_inc.y[window(sim_inc, 90, 100), 1] + 1).min()


# ---------------------------------------------------------------- results
def test_evaluation_is_a_frozen_dataclass_and_matches_its_parts(article):
    d, res, ev = article["article-incomplete"]
    assert isinstance(ev, designs.Evaluation)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ev.threshold = 0.0
    # the same numbers as the steps it is made of, run again independently
    sim = d.simulate(res)
    np.testing.assert_array_equal(ev.sim.a, sim.a)
    assert ev.threshold == d.threshold(sim)
    m = alarm_metrics(sim, d.threshold(sim), alarm_for=d.alarm_for(d.scenario()))
    assert ([(c.fault, c.detection_delay, len(c.false_alarms)) for c in ev.metrics.channels]
            == [(c.fault, c.detection_delay, len(c.false_alarms)) for c in m.channels])
    with pytest.raises(TypeError, match="Parameter result should be a DesignResult"):
        d.evaluate(res.K_raw)


def test_design_result_prints_as_a_short_report(article):
    d, res, _ = article["article-incomplete"]
    text = repr(res)
    lines = text.splitlines()
    assert len(lines) <= 8 and len(text) < 800, text
    assert d.name in lines[0]
    # the numbers in it are the result's, read back from the text
    assert f"{res.gamma:.4g}" in text and f"{res.mu_peak:.4g}" in text
    assert f"{res.mu_peak_frequency:.3g} rad/s" in text
    assert f"{res.controller_order} states" in text
    # the peak frequency is where the reported mu peak is on the result's grid
    # or, refined, within the grid's range
    assert d.omega[0] <= res.mu_peak_frequency <= d.omega[-1]
    html = res._repr_html_()
    assert html.startswith("<table") and html.count("<tr>") == len(lines)
    assert "<" not in repr(d)[1:-1] and len(repr(d)) < 400


def test_the_reported_mu_peak_is_refined_between_grid_points(article):
    """DesignResult.mu_peak is at least the grid maximum and no dense grid
    around it finds a higher upper bound (checked with mussv directly)."""
    for name in ARTICLE:
        d, res, _ = article[name]
        assert res.mu_peak >= np.max(res.mu.upper) * (1 - 1e-12)
        w0 = res.mu_peak_frequency
        w = np.logspace(np.log10(w0) - 0.5, np.log10(w0) + 0.5, 301)
        w = w[(w >= d.omega[0]) & (w <= d.omega[-1])]
        dense = mussv(res.CL, d.blk, w)
        assert np.max(dense.upper) <= res.mu_peak * (1 + 2e-3)
        # and the value reported is an upper bound at its own frequency
        at = mussv(res.CL, d.blk, np.array([w0]))
        assert float(np.max(at.upper)) == pytest.approx(res.mu_peak, rel=2e-3)
