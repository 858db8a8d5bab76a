"""The design cache: a key of everything that decides a result, nothing stale."""
import dataclasses
import pickle

import control
import numpy as np
import pytest

from fourdof_edu import cache
from fourdof_edu.designs import _synthesis, build


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_the_same_design_has_the_same_key():
    assert (build("pendulum-input").cache_key("dk")
            == build("pendulum-input").cache_key("dk"))


@pytest.mark.parametrize("override", [
    {"Wn": 0.002},                        # a constant weight
    {"Wa": control.tf([0.11], [1])},      # another weight's gain
    {"Wc": [control.tf([1], [1, 1]), control.tf([1], [1, 2])]},  # per channel
])
def test_changing_one_weight_changes_the_key(override):
    base = build("pendulum-input")
    assert base.cache_key("dk") != build("pendulum-input", **override).cache_key("dk")


def test_method_settings_and_grid_change_the_key():
    d = build("pendulum-input")
    keys = {d.cache_key("dk"), d.cache_key("hinf"), d.cache_key("h2"),
            d.cache_key("dk", iterations=2), d.cache_key("dk", order=2)}
    assert len(keys) == 5
    shifted = dataclasses.replace(d, omega=d.omega * (1 + 1e-12))
    assert shifted.cache_key("dk") != d.cache_key("dk")


def test_a_change_of_the_library_code_changes_the_key(monkeypatch):
    d = build("article-incomplete")
    before = d.cache_key("hinf")
    monkeypatch.setattr(cache, "_code_fingerprint", lambda: "another algorithm")
    assert d.cache_key("hinf") != before


def test_a_cached_result_is_the_computed_one(fresh_cache):
    d = build("pendulum-input")
    computed = d.synthesize("hinf", cache=False)
    first = d.synthesize("hinf")
    assert fresh_cache.exists()
    mem = cache.memory()
    key = d.cache_key("hinf")
    assert mem.cache(_synthesis, ignore=["design"]).check_call_in_cache(
        key, d, "hinf", {})
    again = build("pendulum-input").synthesize("hinf")     # read back from disk
    for result in (first, again):
        assert result.gamma == computed.gamma
        assert result.mu_peak == computed.mu_peak
        for M in "ABCD":
            np.testing.assert_array_equal(getattr(result.K_raw, M),
                                          getattr(computed.K_raw, M))
    assert again.design is not first.design        # this call's design object


def test_off_means_no_folder_and_a_computation(tmp_path, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", "off")
    assert cache.location() is None and cache.memory() is None
    r = build("article-incomplete").synthesize("hinf")
    assert np.isfinite(r.gamma)


def test_an_unwritable_folder_is_a_clear_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(blocker / "cache"))
    with pytest.raises(OSError, match="FOURDOF_EDU_CACHE"):
        build("article-incomplete").synthesize("hinf")


def test_a_statespace_survives_pickling_with_its_labels():
    sys = control.ss([[-1, 2], [0, -3]], [[1], [0]], [[1, 1]], [[0.5]],
                     inputs=["u"], outputs=["y"], states=["p", "q"], name="G")
    back = pickle.loads(pickle.dumps(sys))
    for M in "ABCD":
        np.testing.assert_array_equal(getattr(back, M), getattr(sys, M))
    assert (back.input_labels, back.output_labels, back.state_labels, back.name) == \
        (["u"], ["y"], ["p", "q"], "G")
    w = np.logspace(-1, 1, 5)
    np.testing.assert_allclose(back(1j * w), sys(1j * w), rtol=1e-14)


def test_an_evaluation_is_cached_under_its_result_and_scenario(fresh_cache):
    d = build("article-incomplete")
    r = d.synthesize("hinf")
    computed = d.evaluate(r, cache=False)
    first = d.evaluate(r)
    again = build("article-incomplete").evaluate(build("article-incomplete").synthesize("hinf"))
    assert first.cache_key and again.cache_key == first.cache_key
    for ev in (first, again):
        np.testing.assert_array_equal(ev.sim.a, computed.sim.a)
        assert ev.threshold == computed.threshold
    other = dataclasses.replace(d.scenario(), input_gain=1.05)
    assert d.evaluate(r, other).cache_key != first.cache_key


def test_call_caches_an_analysis_and_keys_its_arguments(fresh_cache):
    calls = []

    def analysis(design, result, scale, *, shift=0.0):
        calls.append(scale)
        return result.gamma * scale + shift

    # joblib stores module-level functions; make this one importable by name
    import sys
    module = sys.modules[__name__]
    module.analysis = analysis
    analysis.__qualname__ = "analysis"
    d = build("article-incomplete")
    r = d.synthesize("hinf")
    assert cache.call(analysis, d, r, 2.0) == r.gamma * 2.0
    assert cache.call(analysis, d, r, 2.0) == r.gamma * 2.0      # from the cache
    assert cache.call(analysis, d, r, 3.0, shift=1.0) == r.gamma * 3.0 + 1.0
    assert calls == [2.0, 3.0]
