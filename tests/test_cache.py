"""The design cache: a key of everything that decides a result, nothing stale."""
import dataclasses
import os
import pickle
import shutil
import warnings

import control
import numpy as np
import pytest

from fourdof_edu import cache
from fourdof_edu.designs import build


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


# POSIX only: the key locks (flock) and the tests that take permissions away
posix_only = pytest.mark.skipif(cache.fcntl is None, reason="needs POSIX (flock, file modes)")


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


def test_the_stopping_rules_change_the_key():
    # target and rtol decide how many designs DK-iteration makes, so the result
    d = build("pendulum-input")
    keys = {d.cache_key("dk"), d.cache_key("dk", target=None),
            d.cache_key("dk", target=0.9), d.cache_key("dk", rtol=0.5),
            d.cache_key("dk", rtol=0.0), d.cache_key("dk", target=None, rtol=0.5)}
    assert len(keys) == 6
    # the defaults, given or not, and an integer target: one key
    assert d.cache_key("dk", target=1, rtol=1e-3) == d.cache_key("dk")


def test_synthesize_passes_the_stopping_rules_to_dkiter(fresh_cache):
    # pendulum-nd: the second design reaches mu 0.5 (chapter 09), so the
    # default stops there; without a target DK-iteration goes on
    d = build("pendulum-nd")
    stop = d.synthesize("dk")
    on = d.synthesize("dk", target=None, iterations=3)
    assert stop.dk.stop_reason == "mu below 1" and len(stop.dk.history) == 2
    assert len(on.dk.history) == 3 and on.mu_peak < stop.mu_peak
    assert on.cache_key == d.cache_key("dk", target=None, iterations=3) != stop.cache_key
    again = build("pendulum-nd").synthesize("dk", target=None, iterations=3)   # from disk
    assert len(again.dk.history) == 3 and again.mu_peak == on.mu_peak
    assert d.synthesize("dk").mu_peak == stop.mu_peak      # not served the other one


def test_a_change_of_the_library_code_changes_the_key(monkeypatch):
    d = build("article-incomplete")
    before = d.cache_key("hinf")
    monkeypatch.setattr(cache, "_code_fingerprint", lambda: "another algorithm")
    assert d.cache_key("hinf") != before


def _package_copy(folder):
    """The package's modules copied into ``folder`` (their times are new)."""
    folder.mkdir(parents=True)
    package = os.path.dirname(cache.__file__)
    for name in sorted(os.listdir(package)):
        if name.endswith(".py"):
            shutil.copy(os.path.join(package, name), folder / name)
    return folder


def test_the_code_fingerprint_is_the_content_of_the_modules(tmp_path):
    a = _package_copy(tmp_path / "a")
    b = _package_copy(tmp_path / "elsewhere" / "b")
    os.utime(b / "hinf.py", (0, 0))                  # another time only
    assert cache._fingerprint_now(a) == cache._fingerprint_now(b)
    # one byte of one module's content: another fingerprint
    text = (b / "hinf.py").read_bytes()
    i = text.index(b"gamma")
    (b / "hinf.py").write_bytes(text[:i] + b"G" + text[i + 1:])
    assert cache._fingerprint_now(a) != cache._fingerprint_now(b)
    # and back: the same again, whatever the file's time
    (b / "hinf.py").write_bytes(text)
    assert cache._fingerprint_now(a) == cache._fingerprint_now(b)


def test_a_cached_result_is_the_computed_one(fresh_cache):
    d = build("pendulum-input")
    computed = d.synthesize("hinf", cache=False)
    first = d.synthesize("hinf")
    assert cache.contains("synthesize:" + d.cache_key("hinf"))
    again = build("pendulum-input").synthesize("hinf")     # read back from disk
    for result in (first, again):
        assert result.gamma == computed.gamma
        assert result.mu_peak == computed.mu_peak
        for M in "ABCD":
            np.testing.assert_array_equal(getattr(result.K_raw, M),
                                          getattr(computed.K_raw, M))
    assert again.design is not first.design        # this call's design object


def test_a_corrupt_entry_is_computed_again(fresh_cache):
    d = build("article-incomplete")
    first = d.synthesize("hinf")
    path = next((fresh_cache / "results").rglob("*.joblib"))
    path.write_bytes(path.read_bytes()[:100])      # a truncated file
    assert d.synthesize("hinf").gamma == first.gamma


def test_an_unreadable_or_foreign_entry_is_computed_again(fresh_cache, monkeypatch):
    monkeypatch.setattr(cache, "_WARNED", set())
    path = cache._path(cache._folder()[0], "the key")
    path.parent.mkdir(parents=True)
    cache.joblib.dump(("another key", 13), path)   # a valid file of another key
    assert cache.cached("the key", lambda: 42) == 42
    assert cache.cached("the key", lambda: 0) == 42          # and stored over it
    path.unlink()
    path.mkdir()                                   # cannot be read, nor replaced
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cache.cached("the key", lambda: 7) == 7
    assert [w.category for w in caught] == [cache.CacheWarning]


def test_dk_settings_are_checked_before_they_enter_the_key():
    d = build("pendulum-input")
    assert d.cache_key("dk", iterations=np.int64(2)) == d.cache_key("dk", iterations=2)
    with pytest.raises(TypeError, match="iterations"):
        d.cache_key("dk", iterations=2.5)
    with pytest.raises(ValueError, match="method is 'hinf'"):
        d.synthesize("hinf", iterations=3)
    # the stopping rules: dkiter's checks, dkiter's words
    with pytest.raises(ValueError, match=r"Parameter rtol should be finite, >= 0 and < 1"):
        d.cache_key("dk", rtol=-0.1)
    with pytest.raises(TypeError, match="Parameter rtol should be a real number"):
        d.synthesize("dk", rtol=True)
    with pytest.raises(ValueError, match="Parameter target should be finite and > 0"):
        d.synthesize("dk", target=0)


@pytest.mark.parametrize("kw, named", [
    ({"rtol": 0.1}, "Parameter rtol sets the DK-iteration, but method is 'hinf': "
                    "leave it out, or use method='dk'."),
    ({"target": None}, "Parameter target sets the DK-iteration, but method is 'hinf': "
                       "leave it out, or use method='dk'."),
    ({"iterations": 3}, "Parameter iterations sets the DK-iteration, but method is "
                        "'hinf': leave it out, or use method='dk'."),
    ({"order": 2, "rtol": 0.1}, "Parameters order and rtol set the DK-iteration, but "
                                "method is 'hinf': leave them out, or use method='dk'."),
    ({"iterations": 2, "order": 1, "target": 0.5},
     "Parameters iterations, order and target set the DK-iteration, but method is "
     "'hinf': leave them out, or use method='dk'."),
])
def test_a_dk_setting_with_another_method_is_named_alone(kw, named):
    from fourdof_edu.dk import DK_RTOL
    d = build("article-incomplete")
    with pytest.raises(ValueError) as err:
        d.synthesize("hinf", **kw)
    assert str(err.value) == named
    with pytest.raises(ValueError) as err:
        d.cache_key("h2", **kw)
    assert str(err.value) == named.replace("'hinf'", "'h2'")
    # the defaults, given explicitly, change nothing and are not refused
    assert d.cache_key("hinf", target=1.0, rtol=DK_RTOL) == d.cache_key("hinf")


def test_off_means_no_folder_and_a_computation(tmp_path, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", "off")
    assert cache.location() is None and not cache.contains("anything")
    r = build("article-incomplete").synthesize("hinf")
    assert np.isfinite(r.gamma)


@pytest.mark.parametrize("value", ["off", "0", "none", "false", "no", "OFF", " No "])
def test_every_documented_off_value_switches_the_cache_off(value, monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", value)
    assert cache.location() is None


def _readme_cache_section():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    return text.split("### The design cache", 1)[1].split("\n## ", 1)[0]


def test_the_docs_list_exactly_the_off_values():
    """The module docstring, location() and README's cache section name
    every value of _OFF, and no other value is said to switch it off."""
    import re
    for where, text in [("cache module docstring", cache.__doc__),
                        ("cache.location", cache.location.__doc__),
                        ("README", _readme_cache_section())]:
        # the sentence that says what switches the cache off
        sentences = [t for t in re.split(r"\.\s", " ".join(text.split()))
                     if "switches the cache off" in t or ": None)" in t]
        assert len(sentences) == 1, (where, sentences)
        listed = set(re.findall(r"`+(?:FOURDOF_EDU_CACHE=)?(\w+)`+", sentences[0]))
        assert listed - {"FOURDOF_EDU_CACHE"} == set(cache._OFF), (where, sentences[0])


def _designs_in(folder, monkeypatch):
    """Two syntheses with the cache in ``folder``: (results, CacheWarnings)."""
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(folder))
    monkeypatch.setattr(cache, "_WARNED", set())     # this test's process-wide state
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")          # so "once" is the cache's doing
        results = [build("article-incomplete").synthesize("hinf"),
                   build("article-incomplete", Wu=0.02).synthesize("hinf")]
    return results, [w for w in caught if issubclass(w.category, cache.CacheWarning)]


def test_an_unwritable_folder_computes_and_warns_once(tmp_path, monkeypatch):
    # a file where the folder should be: unwritable for every user, root too
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    results, caught = _designs_in(blocker / "cache", monkeypatch)
    computed = build("article-incomplete").synthesize("hinf", cache=False)
    assert results[0].gamma == computed.gamma and np.isfinite(results[1].gamma)
    assert len(caught) == 1 and issubclass(cache.CacheWarning, UserWarning)
    text = str(caught[0].message)
    # the folder the user configured, and where it came from; not the
    # internal results subfolder
    assert f"{str(blocker / 'cache')!r} (set by FOURDOF_EDU_CACHE)" in text
    assert f"cannot be written ({str(blocker)!r} is a file, not a folder)" in text
    assert "results" not in text.replace("so results are computed", "")
    assert "computed but not stored" in text and "'off'" in text
    assert blocker.read_text() == "not a folder"
    # it points at the user's call (here, this file), not at the library
    assert caught[0].filename == __file__


def test_the_warning_names_the_default_folder_as_the_default(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.delenv("FOURDOF_EDU_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setattr(cache, "_WARNED", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cache.cached("a key", lambda: 5) == 5
    (w,) = caught
    assert (f"{str(blocker / 'fourdof_edu')!r} (the default, $XDG_CACHE_HOME/fourdof_edu: "
            "FOURDOF_EDU_CACHE is not set)") in str(w.message)
    assert w.filename == __file__


def _deny_writes(monkeypatch):
    """Make cache's write probe (and its store) fail as on a read-only
    folder: root writes through chmod, so the test cannot rely on modes."""
    import tempfile
    import types

    def deny(*args, dir=None, **kwargs):
        raise PermissionError(13, "Permission denied", os.path.join(str(dir), ".probe-x"))
    monkeypatch.setattr(cache, "tempfile", types.SimpleNamespace(
        NamedTemporaryFile=deny, mkstemp=deny, gettempdir=tempfile.gettempdir))


def test_a_read_only_folder_with_results_is_read(fresh_cache, monkeypatch):
    """A lecturer's pre-filled, read-only shared cache: what it holds is
    read, what it does not is computed and not stored, one warning."""
    monkeypatch.setattr(cache, "_WARNED", set())
    calls = []

    def compute(value):
        def f():
            calls.append(value)
            return value
        return f
    assert cache.cached("stored", compute(1)) == 1              # filled while writable
    files = sorted((fresh_cache / "results").rglob("*"))
    _deny_writes(monkeypatch)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cache.cached("stored", compute(2)) == 1          # read back
        assert cache.contains("stored") and not cache.contains("new")
        assert cache.cached("new", compute(3)) == 3             # computed
        assert cache.cached("new", compute(4)) == 4             # not stored: again
    assert calls == [1, 3, 4]
    assert sorted((fresh_cache / "results").rglob("*")) == files   # nothing written
    assert [w.category for w in caught] == [cache.CacheWarning]
    text = str(caught[0].message)
    assert f"{str(fresh_cache)!r} (set by FOURDOF_EDU_CACHE)" in text
    assert "Permission denied in its subfolder 'results'" in text
    assert "results stored there are read, but new ones are computed and not stored" in text
    assert caught[0].filename == __file__


def test_a_read_only_folder_serves_a_design_at_the_users_line(fresh_cache, monkeypatch):
    """Through Design.synthesize (many library frames deep): the stored
    design is read, not computed, and the warning points at this file."""
    d = build("article-incomplete")
    first = d.synthesize("hinf")
    monkeypatch.setattr(cache, "_WARNED", set())
    _deny_writes(monkeypatch)
    import fourdof_edu.designs as designs
    monkeypatch.setattr(designs.Design, "_synthesize",
                        lambda *a, **k: pytest.fail("computed, not read"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = build("article-incomplete").synthesize("hinf")
    assert again.gamma == first.gamma
    (w,) = caught
    assert issubclass(w.category, cache.CacheWarning) and w.filename == __file__


@posix_only
@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root writes into a read-only folder")
def test_a_read_only_folder_computes_and_warns_once(tmp_path, monkeypatch):
    # the real thing (not as root): a stored design is read, a new one computed
    folder = tmp_path / "cache"
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(folder))
    stored = build("article-incomplete").synthesize("hinf")
    files = sorted((folder / "results").rglob("*"))
    for sub in [folder / "results", *(p for p in files if p.is_dir())]:
        os.chmod(sub, 0o555)
    try:
        results, caught = _designs_in(folder, monkeypatch)
    finally:
        for sub in [folder / "results", *(p for p in files if p.is_dir())]:
            os.chmod(sub, 0o755)
    assert results[0].gamma == stored.gamma and np.isfinite(results[1].gamma)
    assert len(caught) == 1 and "are read" in str(caught[0].message)
    assert sorted((folder / "results").rglob("*")) == files   # nothing written


def test_an_empty_variable_is_the_default_folder(monkeypatch):
    monkeypatch.setenv("FOURDOF_EDU_CACHE", "")
    monkeypatch.setenv("XDG_CACHE_HOME", "/nonexistent-xdg")
    assert str(cache.location()) == "/nonexistent-xdg/fourdof_edu"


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


def test_an_evaluation_is_cached_under_its_design_result_and_scenario(fresh_cache):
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


def test_another_design_evaluating_the_same_result_is_not_served_its_evaluation(fresh_cache):
    # found by a reviewer: two designs that share a scenario but not a threshold
    d, low = build("pendulum-sensor-faults"), build("pendulum-sensor-faults-low")
    r = d.synthesize("hinf")
    d.evaluate(r)
    assert low.evaluate(r).threshold == low.evaluate(r, cache=False).threshold


def test_a_changed_controller_is_not_served_the_old_evaluation(fresh_cache):
    # the article's linear plant: a changed controller simulates in a moment
    d = build("article-incomplete")
    r = d.synthesize("hinf")
    d.evaluate(r)
    scaled = dataclasses.replace(r, K=d.controller(0.9 * r.K_raw), K_raw=0.9 * r.K_raw)
    assert np.array_equal(d.evaluate(scaled).sim.a, d.evaluate(scaled, cache=False).sim.a)


def analysis(design, result, scale, *, shift=0.0):
    """A module-level analysis for the test below (joblib-free: any function)."""
    CALLS.append(scale)
    return result.gamma * scale + shift


CALLS = []


def test_call_caches_an_analysis_and_keys_its_arguments(fresh_cache):
    CALLS.clear()
    d = build("article-incomplete")
    r = d.synthesize("hinf")
    assert cache.call(analysis, d, r, 2.0) == r.gamma * 2.0
    assert cache.call(analysis, d, r, 2.0) == r.gamma * 2.0      # from the cache
    assert cache.call(analysis, d, r, 3.0, shift=1.0) == r.gamma * 3.0 + 1.0
    assert CALLS == [2.0, 3.0]


def test_a_lambda_or_a_scenario_holding_one_is_computed(fresh_cache):
    d = build("article-incomplete")
    r = d.synthesize("hinf")
    assert cache.call(lambda dd, rr: rr.gamma, d, r) == r.gamma
    assert cache.call(lambda dd, rr: -rr.gamma, d, r) == -r.gamma   # not the first one's
    sc = dataclasses.replace(d.scenario(), reference=(lambda t: 0.0, lambda t: 0.0))
    ev = d.evaluate(r, sc)                  # no PicklingError, and not stored
    assert ev.cache_key == ""



def _compute_logged(folder, log, go, out):
    """A worker of the test below: wait for the start signal, then ask."""
    import os
    import time
    os.environ["FOURDOF_EDU_CACHE"] = folder
    go.wait()

    def compute():
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        time.sleep(1.0)        # long enough for the other worker to ask meanwhile
        return 42
    with open(out, "a") as f:
        f.write(f"{cache.cached('shared key', compute)}\n")


def _two_workers_ask(tmp_path):
    import multiprocessing
    ctx = multiprocessing.get_context("fork")      # the test module is imported
    log, out = tmp_path / "computed.log", tmp_path / "values.log"
    go = ctx.Event()
    workers = [ctx.Process(target=_compute_logged,
                           args=(str(tmp_path / "cache"), str(log), go, str(out)))
               for _ in range(2)]
    for w in workers:
        w.start()
    go.set()
    for w in workers:
        w.join(timeout=120)
    return out.read_text().split(), log.read_text().split()


@posix_only
def test_two_processes_asking_for_one_key_compute_it_once(tmp_path):
    values, computations = _two_workers_ask(tmp_path)
    assert values == ["42", "42"]
    assert len(computations) == 1                  # one computation, one reader


@posix_only
def test_without_the_lock_both_processes_compute(tmp_path, monkeypatch):
    """The check above can fail: with no lock, both workers compute."""
    monkeypatch.setattr(cache, "fcntl", None)      # inherited by the forked workers
    values, computations = _two_workers_ask(tmp_path)
    assert values == ["42", "42"] and len(computations) == 2


@posix_only
def test_a_lock_held_past_the_waiting_limit_still_gives_the_value(fresh_cache, monkeypatch):
    """A lock another holder keeps past LOCK_WAIT: compute rather than hang."""
    monkeypatch.setattr(cache, "LOCK_WAIT", 0.2)
    path = cache._path(cache._folder()[0], "busy key")
    path.parent.mkdir(exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "a") as held:
        cache.fcntl.flock(held, cache.fcntl.LOCK_EX)   # another open file: another holder
        assert cache.cached("busy key", lambda: 7) == 7
    assert cache.cached("busy key", lambda: 0) == 7    # and it was stored
