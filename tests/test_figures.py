"""Every figure the library draws keeps its text on the canvas and its
legends readable.

Each plotting function, and each PNG the CLI writes (``write_figures``,
``write_implementation_figure``), is rendered with the Agg backend. After
``fig.canvas.draw()`` the window extent of every visible text artist (tick
labels in view, axis labels, titles, the suptitle, legend entries,
annotations) must lie inside the figure's canvas: a clipped x-label or
suptitle fails here, as the old fixed layout did (weights.png and mu.png
lost their x-label under the suptitle). In every legend no two handles may
look alike (the same colour, line style and marker): the legend is the
only key the reader has.
"""
from __future__ import annotations

import functools
import re
import types

import matplotlib

matplotlib.use("Agg")

import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import Collection  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from fourdof_edu import designs, plotting  # noqa: E402
from fourdof_edu.__main__ import write_figures, write_implementation_figure  # noqa: E402
from fourdof_edu.hinf import hinfsyn  # noqa: E402
from fourdof_edu.mu import mussv  # noqa: E402

# a text may touch the canvas' edge; antialiasing can spill half a pixel
_SLACK_PX = 1.0


# ---------------------------------------------------------------------------
# the two checks
# ---------------------------------------------------------------------------

def _ticklabels_out_of_view(fig):
    """Texts never drawn: tick labels outside the view, hidden axes' texts."""
    hidden = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.get_visible() or not ax.axison:
                # a hidden axis (ax.axis("off")) draws neither ticks nor label
                hidden.add(axis.label)
                hidden.update(t for tick in axis.get_major_ticks() + axis.get_minor_ticks()
                              for t in (tick.label1, tick.label2))
                continue
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if loc is None or not (lo - 1e-12 * abs(hi - lo) <= loc
                                       <= hi + 1e-12 * abs(hi - lo)):
                    hidden.update((tick.label1, tick.label2))
    return hidden


def texts_off_canvas(fig):
    """Every visible, non-empty text whose window extent leaves the canvas."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    hidden = _ticklabels_out_of_view(fig)
    bad = []
    for text in fig.findobj(Text):
        if text in hidden or not text.get_visible() or not text.get_text().strip():
            continue
        if text.axes is not None and not text.axes.get_visible():
            continue
        box = text.get_window_extent(renderer)
        if (box.x0 < canvas.x0 - _SLACK_PX or box.y0 < canvas.y0 - _SLACK_PX
                or box.x1 > canvas.x1 + _SLACK_PX or box.y1 > canvas.y1 + _SLACK_PX):
            bad.append(f"{text.get_text()!r} at x {box.x0:.0f}..{box.x1:.0f}, "
                       f"y {box.y0:.0f}..{box.y1:.0f} (canvas {canvas.width:.0f} x "
                       f"{canvas.height:.0f} px)")
    return bad


def _dashes(line):
    # get_linestyle() says '--' for every custom dash pattern; the pattern
    # itself is what the eye sees (matplotlib keeps it unscaled here)
    pattern = getattr(line, "_unscaled_dash_pattern", None)
    if pattern is None:
        return line.get_linestyle()
    offset, seq = pattern
    return (line.get_linestyle() if seq is None
            else (float(offset), tuple(float(x) for x in seq)))


def _look(handle):
    """What distinguishes a legend handle to the eye."""
    if isinstance(handle, Line2D):
        marker = handle.get_marker()
        marker = None if marker in (None, "", "None", " ") else str(marker)
        ls = handle.get_linestyle()
        ls = None if ls in ("None", "", " ") else _dashes(handle)
        return ("line", to_rgba(handle.get_color()), ls, marker,
                to_rgba(handle.get_markerfacecolor()) if marker else None)
    if isinstance(handle, Patch):
        return ("patch", to_rgba(handle.get_facecolor()), handle.get_hatch())
    if isinstance(handle, Collection):
        face = handle.get_facecolor()
        edge = handle.get_edgecolor()
        paths = handle.get_paths()
        return ("collection",
                tuple(map(tuple, np.round(face, 3))) if len(face) else None,
                tuple(map(tuple, np.round(edge, 3))) if len(edge) else None,
                tuple(np.round(paths[0].vertices, 3).ravel()) if paths else None)
    return (type(handle).__name__, id(handle))


def _legends(fig):
    out = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return out + list(fig.legends)


def look_alike_entries(fig):
    """Pairs of entries of one legend that look the same."""
    bad = []
    for legend in _legends(fig):
        handles = getattr(legend, "legend_handles", None)
        if handles is None:                       # matplotlib < 3.7
            handles = legend.legendHandles
        labels = [t.get_text() for t in legend.get_texts()]
        seen = {}
        for handle, label in zip(handles, labels):
            key = _look(handle)
            if key in seen:
                bad.append(f"{seen[key]!r} and {label!r}")
            else:
                seen[key] = label
    return bad


def assert_readable(fig, what):
    off = texts_off_canvas(fig)
    assert not off, f"{what}: text outside the canvas: {'; '.join(off)}"
    alike = look_alike_entries(fig)
    assert not alike, f"{what}: legend entries that look the same: {'; '.join(alike)}"


# ---------------------------------------------------------------------------
# the checks can fail
# ---------------------------------------------------------------------------

def test_a_clipped_label_and_look_alike_entries_are_found():
    fig, ax = plt.subplots(figsize=(3, 2))      # no layout: labels spill
    try:
        ax.plot([0, 1], [0, 1], "k-", label="one")
        ax.plot([0, 1], [1, 0], "k-", label="two")
        ax.legend()
        ax.set_xlabel("a long x-label")
        fig.suptitle("a suptitle much wider than this small canvas can ever show")
        fig.subplots_adjust(bottom=0.0, top=1.0)
        off = texts_off_canvas(fig)
        assert any("x-label" in o for o in off)
        assert any("suptitle" in o for o in off)
        assert look_alike_entries(fig) == ["'one' and 'two'"]
    finally:
        plt.close(fig)


def test_distinct_dash_patterns_are_not_look_alikes():
    fig, ax = plt.subplots(layout="constrained")
    try:
        ax.plot([0, 1], color="k", ls=(0, (5, 1, 1, 1)), label="a")
        ax.plot([0, 1], color="k", ls=(0, (8, 2)), label="b")
        ax.legend()
        assert look_alike_entries(fig) == []
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------
# every plotting function
# ---------------------------------------------------------------------------

def _second_order(zeta, wn=1.0):
    return control.ss(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]))


def _sim(n_y=2, n_a=2, n_r=2, n_f=2, seed=0):
    """A SimResult-like record with smooth signals (t in seconds)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 50.0, 501)

    def smooth(n):
        return np.column_stack([np.sin(t / (3 + k)) * rng.uniform(0.5, 2)
                                for k in range(n)])
    return types.SimpleNamespace(t=t, y=smooth(n_y), a=smooth(n_a) * 0.05,
                                 r=np.clip(t[:, None] - 10 * np.arange(1, n_r + 1), 0, 1),
                                 f=np.clip((t[:, None] - 5) / 10, 0, 1) * np.ones(n_f))


def _mu_results():
    omega = np.logspace(-2, 2, 30)
    M = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [2.0]], np.zeros((2, 2)))
    full = mussv(M, [[2, 2]], omega)                     # one full block: bounds equal
    rng = np.random.default_rng(1)
    G = control.ss(-np.diag([1.0, 2.0, 3.0]) + 0.3 * rng.standard_normal((3, 3)),
                   rng.standard_normal((3, 3)), rng.standard_normal((3, 3)),
                   rng.standard_normal((3, 3)))
    real = mussv(G, [[-1, 0]] * 3, omega)                # three real scalars: a gap
    return full, real


def _case_sigma():
    return plotting.plot_sigma({"G": _second_order(0.1), "H": _second_order(0.5, 3.0)})


def _case_weights():
    s = control.tf("s")
    return plotting.plot_weights({
        "Wa": (s + 5e-3) / (s + 1), "Wc (pendulum angle)": 10 / (10 * s + 1),
        "Wc (arm position)": 1 / (10 * s + 1), "Wd": 2 * s / (s ** 2 + s + 1),
        "Wf": 10 / (s + 0.01), "Wn": control.ss([], [], [], [[0.01]]),
        "Wu": control.ss([], [], [], [[0.1]])})


def _case_hamiltonian():
    return plotting.plot_hamiltonian_eigenvalues(_second_order(0.2), [6.0, 5.0, 2.0])


def _case_mu():
    full, diag = _mu_results()
    return plotting.plot_mu({"full block": full, "real scalars": diag})


def _case_simulation():
    sim = _sim()
    return plotting.plot_simulation(sim, output_scale=(100, 1),
                                    output_labels=["pendulum angle", "arm position"],
                                    threshold=0.02)


def _case_scenario():
    return plotting.plot_scenario(_sim())


def _case_implementation():
    return plotting.plot_implementation(
        {"full": _sim(seed=0), "reduced (5 states)": _sim(seed=1),
         "sampled": _sim(seed=2)}, output_scale=(10, 1),
        threshold={"": 0.02, "sampled": 0.03})


@functools.lru_cache(maxsize=None)
def _cheap(name):
    """A design with one H-infinity synthesis (seconds), not the DK run."""
    design = designs.build(name)
    result = design.synthesize("hinf")
    return design, result, design.evaluate(result)


def _case_explore():
    design, result, evaluation = _cheap("pendulum-sensor-faults")
    numbers = {"gamma": result.gamma, "mu_peak": result.mu_peak,
               "controller_order": result.controller_order,
               "false_alarms": 0, "reference_alarms": 1}
    return plotting.plot_explore(design, result, evaluation.sim,
                                 evaluation.threshold, numbers)


def _case_design_run():
    design, result, evaluation = _cheap("pendulum-sensor-faults")
    return plotting.plot_design_run(design, evaluation, title=design.title, measured=1)


def _case_alarms_over_threshold():
    design, result, evaluation = _cheap("pendulum-sensor-faults")
    return plotting.plot_alarms_over_threshold([evaluation, evaluation],
                                               ["first", "second"], channel=1)


def _case_gamma_iteration():
    # chapter 05's closed-form example: x' = x + w1 + u, optimum 1 + sqrt(3)
    P1 = control.ss([[1.0]], [[1.0, 0.0, 1.0]], [[1.0], [0.0], [1.0]],
                    [[0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])
    res = hinfsyn(P1, nmeas=1, ncon=1)
    return plotting.plot_gamma_iteration(res, 1 + np.sqrt(3), r"$1+\sqrt{3}$")


CASES = {"plot_sigma": _case_sigma, "plot_explore": _case_explore,
         "plot_observer_diagram": plotting.plot_observer_diagram,
         "plot_4dof_loop": plotting.plot_4dof_loop,
         "plot_gamma_iteration": _case_gamma_iteration,
         "plot_design_run": _case_design_run,
         "plot_alarms_over_threshold": _case_alarms_over_threshold, "plot_weights": _case_weights,
         "plot_hamiltonian_eigenvalues": _case_hamiltonian, "plot_mu": _case_mu,
         "plot_simulation": _case_simulation, "plot_scenario": _case_scenario,
         "plot_implementation": _case_implementation}


def test_every_plotting_function_has_a_case():
    public = {name for name in dir(plotting)
              if name.startswith("plot_") and callable(getattr(plotting, name))}
    missing = sorted(public - set(CASES))
    assert not missing, (f"plotting functions without a figure check in "
                         f"tests/test_figures.py: {missing}; add a case to CASES")


@pytest.mark.parametrize("name", sorted(CASES))
def test_plotting_function_keeps_text_on_the_canvas(name):
    fig = CASES[name]()
    try:
        assert isinstance(fig, Figure)
        assert_readable(fig, name)
    finally:
        plt.close(fig)


def test_weights_use_the_thesis_line_styles_and_draw_constants():
    fig = _case_weights()
    try:
        lines = {line.get_label(): line for line in fig.axes[0].lines}
        # Figure 22: W_a dash-dotted, W_c dashed, W_d solid
        assert lines["Wa"].get_linestyle() == "-."
        assert lines["Wc (pendulum angle)"].get_linestyle() == "--"
        assert lines["Wd"].get_linestyle() == "-"
        # a constant weight is a flat line at its value
        np.testing.assert_allclose(lines["Wu"].get_ydata(), 0.1)
    finally:
        plt.close(fig)


def test_mu_says_when_the_bounds_coincide_and_labels_the_unit_line():
    full, diag = _mu_results()
    # an independent look at the data: the full block's bounds agree, the
    # real scalars' do not (else the wording below would test nothing)
    assert np.allclose(full.upper, full.lower, rtol=1e-3)
    assert not np.allclose(diag.upper, diag.lower, rtol=1e-3)
    fig = plotting.plot_mu({"full block": full, "real scalars": diag})
    try:
        texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert "full block lower bound (equal to the upper)" in texts
        assert "real scalars lower bound" in texts
        assert "mu = 1" in texts
    finally:
        plt.close(fig)


def test_simulation_legend_has_the_threshold_and_the_time_axis_its_unit():
    fig = _case_simulation()
    try:
        top, bottom = fig.axes
        assert any(t.get_text().startswith("threshold")
                   for t in bottom.get_legend().get_texts())
        assert bottom.get_xlabel() == "time (s)"
    finally:
        plt.close(fig)


# ---------------------------------------------------------------------------
# the CLI's PNGs, drawn by the CLI's own functions
# ---------------------------------------------------------------------------

@pytest.fixture
def saved_figures(monkeypatch):
    """Check each figure when the CLI saves it (the CLI closes it after)."""
    seen = {}
    original = Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        name = getattr(fname, "name", str(fname))
        seen[name] = (texts_off_canvas(fig), look_alike_entries(fig),
                      [[t.get_text() for t in lg.get_texts()] for lg in _legends(fig)],
                      len(fig.axes))
        return original(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return seen




def _fake_implementation(evaluation):
    # the figure only reads these fields; the runs stand in for the reduced
    # and sampled ones (the implementation itself is tested elsewhere)
    sim = evaluation.sim
    return types.SimpleNamespace(
        reduced=types.SimpleNamespace(order=7, sim=sim), Ts=0.01, sim_sampled=sim,
        threshold=np.atleast_1d(evaluation.threshold) * 1.5)


@pytest.mark.slow          # a synthesis, a nonlinear simulation and five figures drawn twice
@pytest.mark.parametrize("name", [
    # two alarms, two faults, a per-channel Wc, a scaled angle, constants
    "pendulum-sensor-faults",
    # the other plant and its unscaled outputs (about 20 s of drawing)
    "article-incomplete"])
def test_cli_figures_keep_text_on_the_canvas(name, tmp_path, saved_figures):
    design, result, evaluation = _cheap(name)
    written = write_figures(design, result, evaluation, tmp_path)
    written.append(write_implementation_figure(
        design, evaluation, _fake_implementation(evaluation), tmp_path))
    assert sorted(saved_figures) == sorted(written)
    for fname, (off, alike, legends, n_axes) in saved_figures.items():
        assert not off, f"{name}/{fname}: text outside the canvas: {'; '.join(off)}"
        assert not alike, f"{name}/{fname}: legend entries alike: {'; '.join(alike)}"
        assert (tmp_path / fname).stat().st_size > 0
    # the reader's names, not indices; constants are drawn too
    weights = saved_figures["weights.png"][2][0]
    assert not any("[" in w for w in weights), weights
    for label, W in plotting.design_weights(design).items():
        assert label in weights, (label, weights)
    # implementation.png: an axes per output and per alarm, nothing hidden
    assert saved_figures["implementation.png"][3] == design.n_y + design.n_a


def test_design_run_draws_into_the_axes_given():
    # a 2 x 2 grid, one run per column (chapter 08's Figure 35 comparison):
    # each column's alarm panel must hold its own ideal alarms and each
    # column's top panel its own title; the figure's first two axes are the
    # two TOP panels, so drawing there would put both runs' alarms top right
    design, result, evaluation = _cheap("pendulum-sensor-faults")
    n_faults = np.atleast_2d(np.asarray(evaluation.ideal, float).T).T.shape[1]
    fig, axs = plt.subplots(2, 2, figsize=(10, 6))
    try:
        for c, title in enumerate(("left run", "right run")):
            out = plotting.plot_design_run(design, evaluation, title=title,
                                           ax=(axs[0, c], axs[1, c]))
            assert out is fig
        for c, title in enumerate(("left run", "right run")):
            assert axs[0, c].get_title() == title
            ideal = [ln for ln in axs[1, c].get_lines()
                     if str(ln.get_label()).startswith("ideal alarm")]
            assert len(ideal) == n_faults, (c, [ln.get_label() for ln in axs[1, c].get_lines()])
            assert not any(str(ln.get_label()).startswith("ideal alarm")
                           for ln in axs[0, c].get_lines())
            assert axs[0, c].get_ylabel() == "outputs (rad)"
        # ideal alarms of different faults differ in colour or line style
        styles = {(to_rgba(ln.get_color()), str(ln.get_linestyle()))
                  for ln in axs[1, 0].get_lines()
                  if str(ln.get_label()).startswith("ideal alarm")}
        assert len(styles) == n_faults
    finally:
        plt.close(fig)


def test_design_run_legend_outside_and_table_mu_with_one_format():
    design, result, evaluation = _cheap("pendulum-sensor-faults")
    fig = plotting.plot_design_run(design, evaluation, legend_loc="outside")
    try:
        fig.canvas.draw()
        bottom = fig.axes[1]
        legend = bottom.get_legend()
        renderer = fig.canvas.get_renderer()
        # right of the alarm axes: it covers no curve
        assert legend.get_window_extent(renderer).x0 >= bottom.get_window_extent(renderer).x1
    finally:
        plt.close(fig)
    # mu with three decimals whatever its value (no "1.3" next to "0.827")
    row = plotting.design_row(design, result, evaluation)
    assert re.fullmatch(r"\d+\.\d{3}", row["mu peak"]), row["mu peak"]


@pytest.mark.parametrize("bad", [np.array([-1.0, 1.0, 2.0]), np.array([0.5, np.nan, 2.0]),
                                 np.array([0.0, 1.0])],
                         ids=["negative", "nan", "zero"])
def test_plot_omega_is_refused_in_the_package_words(bad):
    # a log frequency axis: _validate.check_frequencies(omega, allow_zero=False),
    # exactly its sentence (was its own "positive frequencies ... smallest
    # entry is np.float64(-1.0)" and a second NaN sentence)
    from fourdof_edu._validate import check_frequencies
    with pytest.raises(ValueError) as want:
        check_frequencies(bad, allow_zero=False)
    with pytest.raises(ValueError) as got:
        plotting.plot_sigma(control.ss(-1.0, 1.0, 1.0, 0.0), omega=bad)
    plt.close("all")
    assert str(got.value) == str(want.value)
