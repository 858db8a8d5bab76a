"""Tradeoff maps: a sweep of two weights equals explore() point by point,
does not depend on the number of processes, records failures, and its
plot marks the thesis' designs where they sit."""
import matplotlib.pyplot as plt
import numpy as np
import pytest

from fourdof_edu import tradeoff
from fourdof_edu.explore import explore
from fourdof_edu.hinf import SynthesisError

NAME = "pendulum-input"
X, Y = "Wc1_gain", "Wd_gain"
# 2 x 3, not square: a map with its axes swapped has another shape; the
# rows are the default diagnosis weight and three times it
XS, YS = [1.0, 5.0, 30.0], [1.0, 3.0]


#: What a grid point counts (exact in any process) and what it measures.
COUNTS = ("missed", "not_tracking", "false_alarms", "reference_alarms", "controller_order")


def assert_same_map(got, expected, where=(slice(None), slice(None))):
    """Two sweeps agree point for point: the counts exactly, the measured
    numbers to rounding. Bitwise equality across processes is not something
    numpy and OpenBLAS promise (their SIMD loops depend on how arrays happen
    to be aligned in memory): measured in a shared full-suite run, the mu
    peak of one point differed by one unit in the last place (5.5e-16
    relative) between the serial run and a worker process."""
    for key in tradeoff.METRICS:
        want = expected.metric(key)[where]
        if key in COUNTS:
            np.testing.assert_array_equal(got.metric(key), want, err_msg=key)
        else:
            np.testing.assert_allclose(got.metric(key), want, rtol=1e-12,
                                       atol=0, equal_nan=True, err_msg=key)
    np.testing.assert_array_equal(got.failed, expected.failed[where])


@pytest.fixture(scope="module")
def serial():
    return tradeoff.tradeoff_map(NAME, X, Y, XS, YS, processes=1)


def test_map_shape_and_axes(serial):
    assert serial.x == X and serial.y == Y and serial.method == "hinf"
    np.testing.assert_array_equal(serial.x_values, XS)
    np.testing.assert_array_equal(serial.y_values, YS)
    for key in tradeoff.METRICS:
        assert serial.metric(key).shape == (2, 3)       # (y values, x values)
    assert not serial.failed.any()
    np.testing.assert_array_equal(serial.metric("all_false_alarms"),
                                  serial.metric("false_alarms")
                                  + serial.metric("reference_alarms"))


@pytest.mark.parametrize("i, j", [(0, 0), (1, 1), (0, 2), (1, 2)])
def test_each_point_equals_explore(serial, i, j):
    res = explore(NAME, figure=False, **{X: XS[j], Y: YS[i]})
    for key in tradeoff.METRICS:
        v = res.numbers[key]
        expected = np.nan if v is None else float(v)
        got = serial.metric(key)[i, j]
        assert got == expected or (np.isnan(got) and np.isnan(expected)), key


def test_the_map_shows_the_false_alarm_of_figure_35(serial):
    ref = serial.metric("reference_alarms")
    # the arm weight 30 times larger: false alarms on the reference step at
    # every diagnosis weight; at the design value none
    assert np.all(ref[:, 2] >= 1) and np.all(ref[:, 0] == 0)
    # and the control is better for it (thesis 6.4: the tradeoff)
    te = serial.metric("tracking_error")
    assert np.all(te[:, 2] < te[:, 0])


def test_serial_and_parallel_sweeps_are_identical(serial):
    # the corners of the serial grid, in two worker processes
    par = tradeoff.tradeoff_map(NAME, X, Y, XS[::2], YS, processes=2)
    assert par.processes == 2
    assert_same_map(par, serial, np.ix_([0, 1], [0, 2]))
    assert par.marks == serial.marks


def test_a_failed_point_is_recorded_and_the_sweep_goes_on(monkeypatch):
    # the failure is planted in this process's code, which the design
    # cache's key cannot see: computed, not read back
    monkeypatch.setenv("FOURDOF_EDU_CACHE", "off")
    def sometimes(name, **kw):
        if kw.get(Y) == 3.0:
            raise SynthesisError("gamma iteration did not converge")
        return explore(name, **kw)

    monkeypatch.setattr(tradeoff, "explore", sometimes)
    m = tradeoff.tradeoff_map(NAME, X, Y, [1.0], [1.0, 3.0], processes=1)
    np.testing.assert_array_equal(m.failed, [[False], [True]])
    assert np.isnan(m.metric("mu_peak")[1, 0]) and np.isfinite(m.metric("mu_peak")[0, 0])
    assert "SynthesisError: gamma iteration did not converge" in m.messages[1][0]
    fig = tradeoff.plot_tradeoff(m, "mu_peak")
    crosses = [l for l in fig.axes[0].lines if l.get_marker() == "x"]
    assert len(crosses) == 1 and list(crosses[0].get_ydata()) == [3.0]
    plt.close(fig)


def test_thesis_points_in_the_planes_of_pendulum_input():
    pts = tradeoff.thesis_points(NAME, "Wc0_gain", "Wc0_corner")
    x, y, note = pts["pendulum-overweighted (6.4, Figure 35)"]
    # thesis 6.4: W_c ten times larger and faster on both channels
    assert (x, y) == pytest.approx((500.0, 0.1))
    assert "Wc1_gain=10" in note and "Wc1_corner=0.1" in note
    assert pts["pendulum-input (6.2.1, Figure 29)"] == (50.0, 0.01, "")
    pts = tradeoff.thesis_points(NAME, "Wd_gain", "Wd_shift")
    x, y, note = pts["pendulum-input-low (6.2.2, Figure 30)"]
    assert (x, y) == pytest.approx((0.7, 0.3)) and note == ""
    # a design with a weight of another shape is no point of the plane
    assert not any("const" in k for k in pts)
    # other plants or interconnections are not points of this plane
    assert not any(k.startswith(("pendulum-nd", "pendulum-output", "pendulum-sensor",
                                 "article")) for k in pts)


def test_plot_marks_the_designs_and_draws_the_cloud(serial):
    fig = tradeoff.plot_tradeoff(serial, "reference_alarms")
    ax_map, ax_cloud = fig.axes[:2]          # then their colour bars
    mesh = ax_map.collections[0]
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(2, 3),
                                  serial.metric("reference_alarms"))
    legend = [t.get_text().split("\n")[0] for t in ax_map.get_legend().get_texts()]
    assert legend == list(serial.marks)
    assert "pendulum-overweighted (6.4, Figure 35)" in legend
    marks = {(l.get_xdata()[0], l.get_ydata()[0]) for l in ax_map.lines}
    assert (1.0, 1.0) in marks and (10.0, 1.0) in marks     # default, overweighted
    cloud = ax_cloud.collections[0].get_offsets()
    assert len(cloud) == 6
    np.testing.assert_array_equal(np.sort(cloud[:, 0]),
                                  np.sort(serial.metric("tracking_error").ravel()))
    # the default design is labelled in the cloud
    assert [t.get_text() for t in ax_cloud.texts] == ["pendulum-input"]
    plt.close(fig)
    fig, axes = plt.subplots(1, 2)
    assert tradeoff.plot_tradeoff(serial, ax=axes) is fig
    plt.close(fig)


def test_errors_name_the_parameters():
    with pytest.raises(ValueError, match=r"Parameter x should name a weight parameter.*Wc0_gain.*Wd_shift"):
        tradeoff.tradeoff_map(NAME, "Wc_gain", Y, XS, YS)
    with pytest.raises(ValueError, match="Parameter y should name"):
        tradeoff.tradeoff_map(NAME, X, "Wq", XS, YS)
    with pytest.raises(ValueError, match="both 'Wd_gain'"):
        tradeoff.tradeoff_map(NAME, Y, Y, XS, YS)
    with pytest.raises(ValueError, match="Parameter y_values should hold positive"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, [0.0, 1.0])
    with pytest.raises(ValueError, match="Parameter x_values is empty"):
        tradeoff.tradeoff_map(NAME, X, Y, [], YS)
    with pytest.raises(ValueError, match="Parameter processes should be a positive"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, YS, processes=0)
    with pytest.raises(ValueError, match="Parameter method"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, YS, method="lqg")
    with pytest.raises(TypeError, match="Parameter tmap should be a TradeoffMap"):
        tradeoff.plot_tradeoff({"x": 1})


def test_plot_rejects_an_unknown_metric(serial):
    with pytest.raises(ValueError, match="Parameter metric should be one of tracking_error"):
        tradeoff.plot_tradeoff(serial, "speed")


# ---------------------------------------------------------------------------
# progress, executors (a Dask cluster), the repr
# ---------------------------------------------------------------------------

def test_a_sweep_is_silent_by_default(capsys):
    tradeoff.tradeoff_map(NAME, X, Y, [1.0], [1.0], processes=1)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_progress_reports_every_design_once(capsys):
    calls = []

    def progress(done, total, point, numbers, message):
        calls.append((done, total, dict(point), numbers))

    m = tradeoff.tradeoff_map(NAME, X, Y, [1.0, 30.0], [1.0], processes=1,
                              progress=progress)
    assert [c[:2] for c in calls] == [(1, 2), (2, 2)]
    assert [c[2] for c in calls] == [{X: 1.0, Y: 1.0}, {X: 30.0, Y: 1.0}]
    # what it is told is what the map holds
    assert [c[3]["reference_alarms"] for c in calls] == list(m.metric("reference_alarms")[0])
    # 'text': a line per design on stderr, nothing on stdout
    tradeoff.tradeoff_map(NAME, X, Y, [1.0, 30.0], [1.0], processes=1,
                          progress="text")
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert out.out == "" and len(lines) == 2
    assert lines[1].startswith("[2/2] Wc1_gain=30, Wd_gain=1: mu ")
    assert lines[1].endswith(f"false alarms 0+{m.metric('reference_alarms')[0, 1]:.0f}")
    # outside a notebook True is the lines too
    tradeoff.tradeoff_map(NAME, X, Y, [1.0], [1.0], processes=1, progress=True)
    assert capsys.readouterr().err.startswith("[1/1] ")


def test_progress_on_a_process_pool_reports_each_point(serial):
    seen = []
    par = tradeoff.tradeoff_map(NAME, X, Y, XS[::2], [YS[0]], processes=2,
                                progress=lambda d, t, p, n, m: seen.append((d, t, p[X])))
    assert sorted(d for d, _, _ in seen) == [1, 2] and {t for _, t, _ in seen} == {2}
    assert sorted(x for _, _, x in seen) == XS[::2]
    assert_same_map(par, serial, np.ix_([0], [0, 2]))


def test_any_executor_gives_the_serial_map(serial):
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=2) as pool:
        m = tradeoff.tradeoff_map(NAME, X, Y, XS[:2], YS[:1], executor=pool)
    assert m.processes == 2
    assert_same_map(m, serial, np.ix_([0], [0, 1]))


def test_a_dask_cluster_gives_the_serial_map(serial):
    """A real scheduler with two worker processes, as a cluster would run it."""
    from dask import distributed        # the test extra installs dask[distributed]
    seen = []
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        # two points, the default and the false alarm of Figure 35
        m = tradeoff.tradeoff_map(NAME, X, Y, XS[::2], YS[:1],
                                  executor=client.get_executor(),
                                  progress=lambda d, t, p, n, msg: seen.append(d))
        workers = client.scheduler_info()["workers"]
    assert len(workers) == 2 and m.processes == 2
    assert sorted(seen) == [1, 2]
    assert_same_map(m, serial, np.ix_([0], [0, 2]))
    assert m.messages == ((serial.messages[0][0], serial.messages[0][2]),)


def test_executor_and_progress_errors_name_the_parameter():
    with pytest.raises(TypeError, match="Parameter executor should be a concurrent.futures.Executor"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, YS, executor="tcp://scheduler:8786")
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(1) as pool, pytest.raises(
            ValueError, match=r"Parameters processes \(2\) and executor were both given"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, YS, processes=2, executor=pool)
    with pytest.raises(ValueError, match="Parameter progress should be False or None"):
        tradeoff.tradeoff_map(NAME, X, Y, XS, YS, progress="bar")


def test_a_map_prints_in_a_few_lines(serial):
    text = repr(serial)
    assert len(text.splitlines()) <= 4 and len(text) < 400, text
    assert text.startswith(f"TradeoffMap: {NAME} (hinf), 2 {Y} x 3 {X}, 6 of 6 designs")
    mu = serial.metric("mu_peak")
    assert f"mu peak {mu.min():.3g} to {mu.max():.3g}" in text


def test_in_a_notebook_progress_is_a_bar(monkeypatch):
    # a kernel is simulated: True then gives the ipywidgets bar, fed by the sweep
    monkeypatch.setattr(tradeoff, "in_kernel", lambda: True)
    bars = []
    real = tradeoff.ProgressBar

    def recording(title):
        bars.append(real(title))
        return bars[-1]

    monkeypatch.setattr(tradeoff, "ProgressBar", recording)
    tradeoff.tradeoff_map(NAME, X, Y, [1.0, 30.0], [1.0], processes=1, progress=True)
    (bar,) = bars
    assert (bar.bar.value, bar.bar.max, bar.bar.bar_style) == (2, 2, "success")
    assert bar.label.value == f"2/2: {X}=30, {Y}=1"


def test_outside_a_notebook_no_course_package_is_asked_for():
    assert tradeoff.in_kernel() is False


def test_a_sweep_read_back_from_the_cache_starts_no_workers(tmp_path, monkeypatch):
    import fourdof_edu.tradeoff as tradeoff_module
    monkeypatch.setenv("FOURDOF_EDU_CACHE", str(tmp_path / "cache"))
    args = ("pendulum-input", "Wc1_gain", "Wd_shift", [1.0, 3.0], [1.0])
    first = tradeoff_module.tradeoff_map(*args, processes=1)

    def no_pool(*a, **k):
        raise AssertionError("a cached sweep started worker processes")
    monkeypatch.setattr(tradeoff_module, "ProcessPoolExecutor", no_pool)
    again = tradeoff_module.tradeoff_map(*args, processes=2)
    for k in first.values:
        np.testing.assert_array_equal(again.values[k], first.values[k])
    # a point not yet computed needs the workers again
    with pytest.raises(AssertionError, match="started worker processes"):
        tradeoff_module.tradeoff_map("pendulum-input", "Wc1_gain", "Wd_shift",
                                     [1.0, 2.0], [1.0], processes=2)
