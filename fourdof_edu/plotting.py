"""Figures in the style of the thesis: singular values, weights, mu, simulations.

Every function draws what it is given (evaluating a frequency response or
an eigenvalue problem if needed), takes an optional matplotlib ``ax`` to
draw into, and returns the ``Figure``. None of them calls ``plt.show()``;
in a notebook the figure is displayed as the cell's result.
"""

from __future__ import annotations

import textwrap

import numpy as np
import matplotlib.pyplot as plt
from matplotlib.patches import Circle, FancyBboxPatch
from matplotlib.ticker import FuncFormatter, NullLocator

from fourdof_edu._validate import (ExactResponse, as_real_vector, as_statespace,
                                   balance_states, check_frequencies, describe)
from fourdof_edu.norms import hamiltonian, sigma

__all__ = ["plot_sigma", "plot_weights", "plot_hamiltonian_eigenvalues",
           "plot_mu", "plot_simulation", "plot_scenario", "plot_implementation",
           "plot_explore", "design_weights", "suptitle",
           "plot_observer_diagram", "plot_4dof_loop", "plot_gamma_iteration",
           # chapters 08 and 09 (CLAIMS' section at the end)
           "plot_design_run", "plot_alarms_over_threshold", "design_row",
           "markdown_table"]

# line styles for curves the thesis does not name, after solid and dashed
_STYLES = ["-", "--", "-.", ":"]
_MORE_STYLES = [":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)), (0, (1, 3))]
# Figure 22 of the thesis names these: W_a dash-dotted, W_c dashed, W_d solid
_THESIS_WEIGHT_STYLES = {"wa": "-.", "wc": "--", "wd": "-"}
# a lower bound this close to the upper draws on top of it, so it gets a word
_BOUNDS_EQUAL_RTOL = 1e-3


def _figure(ax, figsize=(6.4, 4.0)):
    if ax is None:
        # constrained layout keeps axis labels, titles and a suptitle on the
        # canvas (a fixed layout clipped the x-label once a suptitle was added)
        fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        return fig, ax
    return ax.figure, ax


def suptitle(fig, text, fontsize=9, **kwargs):
    """A figure title wrapped to the figure's width, so that it stays on the canvas.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    text : str
    fontsize : float
    **kwargs
        Passed to ``fig.suptitle``.

    Returns
    -------
    matplotlib.text.Text
    """
    # an average character is about 0.55 em wide; keep a margin of 10 %
    width = fig.get_figwidth() * 72.0 * 0.9 / (0.55 * fontsize)
    return fig.suptitle(textwrap.fill(str(text), max(20, int(width))),
                        fontsize=fontsize, **kwargs)


def _as_list(systems, name):
    """A system, a list/tuple of systems or a dict {label: system}.

    (A constant gain matrix is passed as a numpy array, not a list.)
    """
    if isinstance(systems, dict):
        return list(systems.values()), [str(k) for k in systems]
    if isinstance(systems, (list, tuple)):
        if not systems:
            raise ValueError(f"Parameter {name} is empty: give at least one system.")
        return list(systems), None
    return [systems], None


def _labels(labels, count, default):
    if labels is None:
        return default
    labels = [str(x) for x in labels]
    if len(labels) != count:
        raise ValueError(
            f"Parameter labels has {len(labels)} entries but there are "
            f"{count} systems to draw; give one label per system.")
    return labels


def _default_omega(systems, points=500):
    """Log grid over the poles' range, plus the frequencies of resonances.

    The grid runs a decade beyond the slowest and the fastest pole; the
    imaginary parts of lightly damped poles are added so that their peaks
    show instead of falling between grid points.
    """
    poles = np.concatenate([np.linalg.eigvals(s.A) for s in systems
                            if s.nstates] or [np.zeros(0)])
    mags = np.abs(poles[np.abs(poles) > 0])
    if mags.size:
        lo = np.floor(np.log10(mags.min())) - 1
        hi = np.ceil(np.log10(mags.max())) + 1
    else:
        lo, hi = -2.0, 2.0
    omega = np.logspace(lo, hi, points)
    light = poles[(poles.imag > 0) & (-poles.real < 0.1 * np.abs(poles))]
    return np.unique(np.concatenate((omega, light.imag)))


def _omega(omega, systems):
    if omega is None:
        return _default_omega(systems)
    # the package's one frequency check (and its sentences): > 0, for a log axis
    return check_frequencies(omega, allow_zero=False)


def plot_sigma(sys_or_list, omega=None, ax=None, labels=None):
    """Singular values of frequency responses against frequency (log axes).

    The largest singular value, whose peak is the H-infinity norm (thesis
    4.1.2), is drawn solid; the others of the same system thinner and
    dashed, in the same colour.

    Parameters
    ----------
    sys_or_list : system, list of systems or dict {label: system}
        Continuous-time StateSpace / TransferFunction objects or constants.
    omega : array_like, optional
        Positive frequencies in rad/s; by default a log grid spanning the
        poles, refined at lightly damped resonances.
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made if omitted.
    labels : list of str, optional
        Legend entries, one per system.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import control
    >>> G = control.tf([[[1], [1]], [[2], [1, 0]]], [[[1, 1], [1, 2]], [[1, 3], [1, 1]]])
    >>> fig = plot_sigma(G, labels=['G'])
    >>> len(fig.axes[0].lines)     # sigma_1 and sigma_2
    2
    """
    systems, dict_labels = _as_list(sys_or_list, "sys_or_list")
    systems = [as_statespace(s, f"sys_or_list[{i}]") for i, s in enumerate(systems)]
    labels = _labels(labels, len(systems), dict_labels)
    omega = _omega(omega, systems)
    fig, ax = _figure(ax)
    for i, sys in enumerate(systems):
        sv = sigma(sys, omega)
        color = f"C{i % 10}"
        label = labels[i] if labels else None
        for k in range(sv.shape[1]):
            ax.loglog(omega, sv[:, k], color=color,
                      lw=1.6 if k == 0 else 0.9, ls="-" if k == 0 else "--",
                      label=label if k == 0 else None)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("singular values")
    ax.grid(True, which="both", alpha=0.3)
    if labels:
        ax.legend()
    return fig


def _weight_style(label, index):
    """Line style of a weight: the thesis' where Figure 22 names it.

    Figure 22 draws W_a dash-dotted, W_c dashed and W_d solid; a label that
    starts with one of these names (``Wa``, ``W_a``, ``Wc (pendulum
    angle)``) gets that style, any other weight a style of its own.
    """
    key = str(label).replace("_", "").replace("$", "").replace("{", "")[:2].lower()
    if key in _THESIS_WEIGHT_STYLES:
        return _THESIS_WEIGHT_STYLES[key]
    return _MORE_STYLES[index % len(_MORE_STYLES)]


def design_weights(design) -> dict:
    """A design's weights by the label a reader expects, constants included.

    A weight given per channel (the pendulum's ``Wc`` weighs the angle and
    the arm position differently) is labelled with the channel's name from
    the design file's ``output_labels`` (``'Wc (pendulum angle)'``), not with
    an index.

    Parameters
    ----------
    design : fourdof_edu.designs.Design

    Returns
    -------
    dict
        Label -> SISO ``control.StateSpace``, in the design file's order.

    Examples
    --------
    >>> from fourdof_edu import designs
    >>> list(design_weights(designs.build('pendulum-input')))[2:4]
    ['Wc (pendulum angle)', 'Wc (arm position)']
    """
    names = design.spec.get("output_labels") or [
        f"output {k + 1}" for k in range(design.n_y)]
    out = {}
    for name, W in design.weights.items():
        if not isinstance(W, list):
            out[name] = W
            continue
        # a per-channel weight has one entry per output (Wc, a sensor Wf)
        channels = (names if len(W) == len(names)
                    else [f"channel {k + 1}" for k in range(len(W))])
        out.update({f"{name} ({channels[k]})": Wk for k, Wk in enumerate(W)})
    return out


def plot_weights(weights, omega=None, ax=None, labels=None):
    """Magnitude of SISO or diagonal weights, as in Figure 22 of the thesis.

    The line styles are the thesis': W_a dash-dotted, W_c dashed, W_d solid
    (a label starting with ``Wa``, ``Wc`` or ``Wd``, with or without the
    underscore); other weights get dotted and other patterns. Every curve
    has its own colour, so that two weights with the same style (the two
    channels of the pendulum's W_c) stay apart. A constant weight is a
    horizontal line. For a diagonal MIMO weight every distinct diagonal
    entry is drawn; equal entries (the usual case, e.g. the same weight on
    both channels) are drawn once.

    Parameters
    ----------
    weights : system, list of systems or dict {label: system}
        Continuous-time weights (stable and proper, thesis 4.2.2), SISO or
        diagonal, or constants.
    omega : array_like, optional
        Positive frequencies in rad/s (default: from the weights' poles).
    ax : matplotlib Axes, optional
    labels : list of str, optional
        Legend entries, one per weight.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        If a weight has off-diagonal entries (draw it with
        :func:`plot_sigma`).

    Examples
    --------
    >>> import control
    >>> Wc = control.tf([10], [1e4, 1])          # low pass, DC gain 10
    >>> Wa = control.tf([1, 5e-7], [1, 1])       # high pass
    >>> fig = plot_weights({'W_c': Wc, 'W_a': Wa})
    >>> [line.get_linestyle() for line in fig.axes[0].lines]
    ['--', '-.']
    """
    systems, dict_labels = _as_list(weights, "weights")
    systems = [as_statespace(s, f"weights[{i}]") for i, s in enumerate(systems)]
    labels = _labels(labels, len(systems), dict_labels)
    omega = _omega(omega, systems)
    fig, ax = _figure(ax)
    count = 0
    for i, W in enumerate(systems):
        A, B, C, D = balance_states(W)
        G = ExactResponse(A, B, C, D)(omega)        # (N, p, m)
        p, m = D.shape
        diag = np.abs(np.diagonal(G, axis1=1, axis2=2))   # (N, min(p, m))
        off = np.abs(G).copy()
        idx = np.arange(min(p, m))
        off[:, idx, idx] = 0.0
        if p != m or off.max(initial=0.0) > 1e-12 * diag.max(initial=0.0):
            raise ValueError(
                f"Parameter weights[{i}] is {describe(W)} and not diagonal: "
                "plot_weights draws SISO or diagonal weights. Draw a full "
                "MIMO weight with plot_sigma.")
        # distinct diagonal entries only
        curves = []
        for k in range(diag.shape[1]):
            if not any(np.allclose(diag[:, k], c, rtol=1e-12) for c in curves):
                curves.append(diag[:, k])
        for k, mag in enumerate(curves):
            name = labels[i] if labels else None
            if name is not None and len(curves) > 1:
                name = f"{name}, channel {k + 1}"
            style = _weight_style(name if name is not None else "", i)
            ax.loglog(omega, mag, color=f"C{count % 10}", ls=style, label=name,
                      lw=1.5)
            count += 1
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude")
    ax.grid(True, which="both", alpha=0.3)
    if labels:
        ax.legend(fontsize=8)
    return fig


def plot_hamiltonian_eigenvalues(sys, gammas, ax=None):
    """Eigenvalues of the Hamiltonian H(gamma) for a few levels gamma.

    Thesis 4.3.1: ``||G||_inf < gamma`` exactly when ``H(gamma)`` has no
    eigenvalue on the imaginary axis (drawn as a vertical line). As gamma
    falls below the norm, a pair of eigenvalues meets on the axis and then
    splits along it, at the frequencies where a singular value of ``G``
    equals gamma.

    Parameters
    ----------
    sys : StateSpace, TransferFunction or array_like
        Continuous-time system with at least one state.
    gammas : array_like
        Levels, each above ``sigma_max(D)``.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import control
    >>> G = control.tf([1], [1, 0.2, 1])           # ||G||_inf = 5.025
    >>> fig = plot_hamiltonian_eigenvalues(G, [6.0, 5.0])
    >>> len(fig.axes[0].collections)               # one scatter per gamma
    2
    """
    ss = as_statespace(sys, "sys")
    if ss.nstates == 0:
        raise ValueError(
            "Parameter sys is a static gain: its Hamiltonian is empty, "
            "there are no eigenvalues to draw.")
    gammas = as_real_vector(gammas, "gammas", allow_empty=False)
    fig, ax = _figure(ax)
    markers = ["o", "x", "s", "^", "D", "v", "+", "*"]
    for i, gamma in enumerate(gammas):
        lam = np.linalg.eigvals(hamiltonian(ss, gamma))
        marker, color = markers[i % len(markers)], f"C{i % 10}"
        # hollow markers, so that coinciding eigenvalues stay visible
        style = (dict(facecolors="none", edgecolors=color)
                 if marker in "osD^v" else dict(color=color))
        ax.scatter(lam.real, lam.imag, marker=marker, s=36,
                   label=f"gamma = {gamma:.4g}", **style)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re(lambda)")
    ax.set_ylabel("Im(lambda)")
    ax.set_title("eigenvalues of H(gamma)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_mu(results, ax=None, labels=None):
    """mu bounds over frequency, from :func:`fourdof_edu.mu.mussv` results.

    The upper bound is drawn solid, the lower bound dotted in the same
    colour; a horizontal grey line marks mu = 1 (robust performance). Where
    the lower bound equals the upper one (within 0.1 % everywhere, as for a
    single full block) it would hide under it, so it is drawn with hollow
    markers and its legend entry says that the bounds coincide.

    Parameters
    ----------
    results : MuResult, list of MuResult or dict {label: MuResult}
        Results computed over a frequency grid (``omega`` not None).
    ax : matplotlib Axes, optional
    labels : list of str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, control
    >>> from fourdof_edu.mu import mussv
    >>> M = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [2.0]], np.zeros((2, 2)))
    >>> res = mussv(M, [[1, 1], [1, 1]], np.logspace(-2, 2, 20))
    >>> fig = plot_mu(res)
    >>> len(fig.axes[0].lines)
    3
    """
    items, dict_labels = _as_list(results, "results")
    labels = _labels(labels, len(items), dict_labels)
    fig, ax = _figure(ax)
    for i, res in enumerate(items):
        if getattr(res, "omega", None) is None:
            raise ValueError(
                f"Parameter results[{i}] has no frequency grid (omega is None): "
                "compute mu over frequencies, mussv(sys, blk, omega), to plot it.")
        name = labels[i] if labels else None
        upper, lower = np.asarray(res.upper, float), np.asarray(res.lower, float)
        line, = ax.semilogx(res.omega, upper, ls="-",
                            label=f"{name} upper bound" if name else "upper bound")
        equal = bool(np.all(np.abs(upper - lower)
                            <= _BOUNDS_EQUAL_RTOL * np.maximum(np.abs(upper), 1e-300)))
        text = f"{name} lower bound" if name else "lower bound"
        if equal:
            ax.semilogx(res.omega, lower, ls=":", color=line.get_color(),
                        marker="o", mfc="none", ms=4,
                        markevery=max(1, len(lower) // 12),
                        label=text + " (equal to the upper)")
        else:
            ax.semilogx(res.omega, lower, ls=":", color=line.get_color(), label=text)
    ax.axhline(1.0, color="0.5", lw=0.8, label="mu = 1")
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("mu")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _two_axes(ax):
    if ax is None:
        fig, axes = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True,
                                 layout="constrained")
        return fig, axes
    axes = list(ax) if isinstance(ax, (list, tuple, np.ndarray)) else None
    if axes is None or len(axes) != 2:
        raise ValueError("Parameter ax should be a pair of Axes (top for the "
                         f"outputs, bottom for the alarms), but got {describe(ax)}.")
    return axes[0].figure, axes


def _channel_style(k):
    """Colour and line style of signal ``k`` of a kind (output, alarm, fault).

    The first two are black solid and black dashed, as the thesis draws
    them (Figure 29: angle solid, arm position dashed); later ones get a
    colour too, so that no two entries of a legend look alike.
    """
    return ("k" if k < 2 else f"C{(k - 2) % 10}"), _STYLES[k % 2]


def _threshold_lines(ax, threshold, label="threshold"):
    """Grey dashed lines at +-threshold, with one legend entry."""
    if threshold is None:
        return
    values = np.unique(np.abs(np.atleast_1d(np.asarray(threshold, float))))
    for j, th in enumerate(values):
        text = (f"{label} \u00b1{th:.3g}" if values.size == 1
                else f"{label} {j + 1}: \u00b1{th:.3g}")
        color = "0.6" if j == 0 else f"C{(j + 4) % 10}"
        ax.axhline(th, color=color, ls="--", lw=0.8, label=text)
        ax.axhline(-th, color=color, ls="--", lw=0.8)


def plot_simulation(sim, ax=None, output_scale=None, output_labels=None,
                    threshold=None):
    """Outputs on top and alarms below, as in Figures 24, 27 and 29 to 35.

    The first output is solid and the second dashed, in black (as the
    thesis draws the pendulum angle and the arm position); the alarms
    likewise. The threshold is a pair of grey dashed lines with its own
    legend entry.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
        A simulation (fields ``t`` in seconds, ``y``, ``a``).
    ax : pair of matplotlib Axes, optional
    output_scale : sequence of float, optional
        A factor per output, e.g. ``(1000, 1)`` to show the pendulum angle
        multiplied by 1000 as the thesis does in Figure 29.
    output_labels : sequence of str, optional
    threshold : float or sequence of float, optional
        Alarm threshold(s), drawn as grey dashed lines at +-threshold.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (top, bottom) = _two_axes(ax)
    t, y, a = np.asarray(sim.t), np.asarray(sim.y), np.asarray(sim.a)
    scale = np.ones(y.shape[1]) if output_scale is None else np.asarray(output_scale, float)
    if scale.shape != (y.shape[1],):
        raise ValueError(f"Parameter output_scale has {scale.size} entries but "
                         f"the simulation has {y.shape[1]} outputs.")
    names = (output_labels if output_labels is not None
             else [f"output {k + 1}" for k in range(y.shape[1])])
    for k in range(y.shape[1]):
        lab = names[k] + (f" x {scale[k]:g}" if scale[k] != 1 else "")
        color, ls = _channel_style(k)
        top.plot(t, scale[k] * y[:, k], color=color, ls=ls, label=lab)
    top.set_ylabel("outputs")
    top.legend(loc="best", fontsize=8)
    top.grid(True, alpha=0.3)
    for k in range(a.shape[1]):
        color, ls = _channel_style(k)
        bottom.plot(t, a[:, k], color=color, ls=ls, label=f"alarm {k + 1}")
    _threshold_lines(bottom, threshold)
    bottom.set_ylabel("alarms")
    bottom.set_xlabel("time (s)")
    bottom.legend(loc="best", fontsize=8)
    bottom.grid(True, alpha=0.3)
    return fig


def plot_scenario(sim, ax=None):
    """References (dash-dotted) and faults (solid) of a simulation (Figure 23).

    The first reference and the first fault are black, later ones coloured,
    so that two references (or two faults) stay apart.

    Parameters
    ----------
    sim : fourdof_edu.simulate.SimResult
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _figure(ax)
    t = np.asarray(sim.t)
    for k in range(np.shape(sim.r)[1]):
        color = "k" if k == 0 else f"C{(k - 1) % 10}"
        ax.plot(t, np.asarray(sim.r)[:, k], color=color, ls="-.",
                label=f"reference {k + 1}")
    for j in range(np.shape(sim.f)[1]):
        color = "k" if j == 0 else f"C{(j - 1) % 10}"
        ax.plot(t, np.asarray(sim.f)[:, j], color=color, ls="-", label=f"fault {j + 1}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("references and faults")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_implementation(runs, output_scale=None, output_labels=None,
                        threshold=None, fig=None):
    """Several runs of one scenario, one row per output and per alarm.

    Used for the full, the reduced and the sampled controller of
    :mod:`fourdof_edu.implementation`: every output and every alarm has its
    own axes (nothing hidden, e.g. alarm 2's false alarms), and the runs are
    told apart by line style and colour.

    Parameters
    ----------
    runs : dict {label: SimResult}
        The simulations, all with the same outputs and alarms.
    output_scale : sequence of float, optional
        A factor per output, as in :func:`plot_simulation`.
    output_labels : sequence of str, optional
    threshold : float or dict {label: float}, optional
        Alarm threshold (one for all runs, or one per run label), drawn at
        +-threshold.
    fig : matplotlib Figure, optional
        An empty figure to draw into; a new one is made if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(runs, dict) or not runs:
        raise ValueError("Parameter runs should be a non-empty dict {label: "
                         f"SimResult}}, but got {describe(runs)}.")
    sims = list(runs.values())
    n_y, n_a = np.shape(sims[0].y)[1], np.shape(sims[0].a)[1]
    scale = np.ones(n_y) if output_scale is None else np.asarray(output_scale, float)
    if scale.shape != (n_y,):
        raise ValueError(f"Parameter output_scale has {scale.size} entries but "
                         f"the simulations have {n_y} outputs.")
    names = (list(output_labels) if output_labels is not None
             else [f"output {k + 1}" for k in range(n_y)])
    rows = n_y + n_a
    if fig is None:
        fig = plt.figure(figsize=(6.4, 1.9 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    styles = [("k", "-"), ("C0", "--"), ("C3", ":"), ("C2", "-.")]
    for j, (label, sim) in enumerate(runs.items()):
        color, ls = styles[j % len(styles)]
        y, a = np.asarray(sim.y), np.asarray(sim.a)
        for k in range(n_y):
            axes[k].plot(sim.t, scale[k] * y[:, k], color=color, ls=ls, label=label)
        for k in range(n_a):
            axes[n_y + k].plot(sim.t, a[:, k], color=color, ls=ls, label=label)
    for k in range(n_y):
        axes[k].set_ylabel(names[k] + (f" x {scale[k]:g}" if scale[k] != 1 else ""),
                           fontsize=8)
    if threshold is not None:
        values = threshold if isinstance(threshold, dict) else {"": threshold}
        colors = ["0.6", "C1", "C4", "C5"]
        for k in range(n_a):
            for j, (label, th) in enumerate(values.items()):
                th = np.abs(np.atleast_1d(np.asarray(th, float)))
                th = float(th[k] if th.size == n_a else th.max())   # per alarm or one
                text = f"threshold{', ' + label if label else ''} \u00b1{th:.3g}"
                axes[n_y + k].axhline(th, color=colors[j % 4], ls="--", lw=0.8,
                                      label=text)
                axes[n_y + k].axhline(-th, color=colors[j % 4], ls="--", lw=0.8)
    for k in range(n_a):
        axes[n_y + k].set_ylabel(f"alarm {k + 1}", fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    if threshold is not None:
        axes[n_y].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("time (s)")
    return fig


def _lean(ax):
    """Plain tick labels and no minor ticks on log axes.

    Drawing the default log-axis labels (mathtext, ``$10^{-3}$``) and the
    minor ticks took most of the time of a redraw; ``1e-03`` reads as well.
    """
    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_minor_locator(NullLocator())
            axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.0e}"))


def plot_explore(design, result, sim, threshold, numbers, fig=None):
    """The explorer's figure: weights and mu on the left, the simulation right.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
        With ``mu`` over the design's grid and ``method``.
    sim : fourdof_edu.simulate.SimResult
    threshold : float or sequence of float
        Alarm threshold(s).
    numbers : dict
        With ``gamma``, ``mu_peak``, ``controller_order``, ``false_alarms``
        and ``reference_alarms`` (as :func:`fourdof_edu.explore.explore`
        computes them).
    fig : matplotlib Figure, optional
        An empty figure to draw into (default: a new pyplot figure, so that a
        notebook shows it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    # fixed margins, because a constrained layout would double the drawing
    # time of an interactive redraw; tests/test_figures.py checks they fit
    if fig is None:
        fig = plt.figure(figsize=(11.0, 6.6))
    gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25), left=0.07,
                          right=0.98, bottom=0.08, top=0.88, wspace=0.22,
                          hspace=0.34)
    ax_w, ax_mu = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    ax_y = fig.add_subplot(gs[0, 1])
    ax_a = fig.add_subplot(gs[1, 1], sharex=ax_y)
    plot_weights(design_weights(design), omega=design.omega, ax=ax_w)
    ax_w.legend(fontsize=7, ncol=2)
    ax_w.set_title("weights (Figure 22 line styles)", fontsize=9)
    plot_mu(result.mu, ax=ax_mu)
    ax_mu.legend(fontsize=7)
    ax_mu.set_title(f"mu of the closed loop, peak {numbers['mu_peak']:.3g}",
                    fontsize=9)
    plot_simulation(sim, ax=(ax_y, ax_a),
                    output_scale=design.spec.get("output_scale"),
                    output_labels=design.spec.get("output_labels"),
                    threshold=threshold)
    ax_y.set_title(f"{design.name}: thesis scenario", fontsize=9)
    for ax in (ax_y, ax_a):
        ax.legend(fontsize=7, loc="upper left")
    ax_a.set_title(f"alarms: {numbers['false_alarms']} false, "
                   f"{numbers['reference_alarms']} on the reference", fontsize=9)
    for ax in fig.axes:
        _lean(ax)
    suptitle(fig, f"{design.name} ({result.method}): gamma {numbers['gamma']:.4g}, "
                  f"mu {numbers['mu_peak']:.3g}, controller order "
                  f"{numbers['controller_order']}", fontsize=10)
    return fig



# ----------------------------------------------------------------------------
# diagrams and iteration plots of chapters 01, 02 and 05 (moved out of the
# notebooks' reading flow)
# ----------------------------------------------------------------------------

def _wire(ax, *points, label="", at=None, arrow=True, fontsize=10):
    """A polyline whose last segment carries an arrow head, with a label."""
    xs, ys = zip(*points)
    ax.plot(xs[:-1] if arrow else xs, ys[:-1] if arrow else ys, "k", lw=1.1)
    if arrow:
        ax.annotate("", xy=points[-1], xytext=points[-2],
                    arrowprops=dict(arrowstyle="->", lw=1.1))
    if label:
        ax.text(*at, label, ha="center", va="bottom", fontsize=fontsize)


def _box(ax, center, text, w=2.2, h=0.9, color="#dde8f5", fontsize=9):
    ax.add_patch(FancyBboxPatch((center[0] - w / 2, center[1] - h / 2), w, h,
                                boxstyle="round,pad=0.03", fc=color, ec="k"))
    ax.text(*center, text, ha="center", va="center", fontsize=fontsize)


def _summer(ax, center, radius=0.18, fontsize=10):
    ax.add_patch(Circle(center, radius, fc="w", ec="k"))
    ax.text(*center, "+", ha="center", va="center", fontsize=fontsize)


def plot_observer_diagram(ax=None):
    """Model-based diagnosis with an observer, as in thesis Figures 1 and 4.

    The process and an observer (a model of the nominal process) see the
    same input ``u``; the difference of the measured and the estimated
    output is the residual, and a decision turns it into an alarm.

    Parameters
    ----------
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _figure(ax, figsize=(9.5, 3.6))
    _box(ax, (3, 2.4), "process\n(actuators, plant, sensors)", color="#f5e3dd")
    _box(ax, (3, 0.5), "observer\n(model of the\nnominal process)")
    _box(ax, (7.9, 0.35), "decision\n(threshold,\nsignatures)", w=1.8, color="#e3f5dd")
    ax.add_patch(Circle((5.6, 0.35), 0.16, fc="w", ec="k"))
    _wire(ax, (0.4, 2.4), (1.9, 2.4), label="u", at=(0.8, 2.45))
    _wire(ax, (1.2, 2.4), (1.2, 0.5), (1.9, 0.5))
    _wire(ax, (3, 3.5), (3, 2.85), label="faults f, noise n, model error", at=(3, 3.55))
    _wire(ax, (4.1, 2.4), (5.6, 2.4), (5.6, 0.51), label="y", at=(5.0, 2.45))
    _wire(ax, (4.7, 2.4), (4.7, 0.8), (4.1, 0.8))
    _wire(ax, (4.1, 0.35), (5.44, 0.35), label=r"$\hat y$", at=(4.85, 0.05))
    ax.text(5.68, 0.6, "+", fontsize=10)
    ax.text(5.3, 0.42, "$-$", fontsize=10)
    _wire(ax, (5.76, 0.35), (7.0, 0.35), label="residual r", at=(6.4, 0.42))
    _wire(ax, (8.8, 0.35), (9.9, 0.35), label="alarm", at=(9.35, 0.42))
    ax.set_xlim(0.3, 10.0)
    ax.set_ylim(-0.2, 3.9)
    ax.axis("off")
    ax.set_title("model-based diagnosis with an observer (thesis Figures 1 and 4)")
    return fig


def plot_4dof_loop(ax=None):
    """The 4DOF loop of thesis Figure 6 with the signals where
    :func:`fourdof_edu.fourdof.closed_loop_maps` puts them.

    Input noise and actuator fault enter at the plant input, the output
    disturbance at its output, measurement noise and sensor fault at the
    measurement; the controller feeds back positively.

    Parameters
    ----------
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _figure(ax, figsize=(9, 4.2))
    ax.set_xlim(0, 12.4)
    ax.set_ylim(0.6, 6.2)
    ax.axis("off")

    def line(points):
        _wire(ax, *points)

    _box(ax, (3.0, 3.5), "$K$\n\n$K_{11}\\;\\; K_{12}$\n$K_{21}\\;\\; K_{22}$",
         w=2.0, h=2.0, color="#e8eef7", fontsize=12)
    _box(ax, (6.9, 3.0), "$G$", w=1.8, h=0.8, color="#e8eef7", fontsize=12)
    for center in ((5.2, 3.0), (9.0, 3.0), (10.4, 1.3)):
        _summer(ax, center, radius=0.22, fontsize=11)
    line([(0.5, 4.0), (2.0, 4.0)])
    ax.text(0.5, 4.15, "$r$", fontsize=12)
    line([(3.0, 4.55), (3.0, 5.6), (12.0, 5.6)])
    ax.text(11.0, 5.75, "alarm $a$", fontsize=12)
    line([(4.05, 3.0), (4.98, 3.0)])
    ax.text(4.25, 3.15, "$u_c$", fontsize=12)
    line([(5.2, 4.2), (5.2, 3.22)])
    ax.text(4.85, 4.3, "$n_i + f_i$", fontsize=11)
    line([(5.42, 3.0), (6.0, 3.0)])
    ax.text(5.5, 3.15, "$u$", fontsize=12)
    line([(7.85, 3.0), (8.78, 3.0)])
    line([(9.0, 4.2), (9.0, 3.22)])
    ax.text(8.9, 4.3, "$w$", fontsize=12)
    line([(9.22, 3.0), (12.0, 3.0)])
    ax.text(11.4, 3.15, "$y$", fontsize=12)
    line([(10.4, 3.0), (10.4, 1.52)])
    line([(12.0, 1.3), (10.62, 1.3)])
    ax.text(10.9, 1.45, "$n_o + f_o$", fontsize=11)
    line([(10.18, 1.3), (1.2, 1.3), (1.2, 3.0), (2.0, 3.0)])
    ax.text(1.25, 3.15, "$y_m$", fontsize=12)
    ax.text(6.2, 0.75, "$u_c = K_{21} r + K_{22} y_m$ (positive feedback),   "
            "$a = K_{11} r + K_{12} y_m$", ha="center", fontsize=11)
    return fig


# marker of each failed test of a gamma trial (fourdof_edu.hinf.GammaTrial.test)
_TEST_MARKERS = {"positive_semidefinite": "v", "imaginary_axis": "s",
                 "spectral_radius": "X", "complementarity": "D", "symmetry": "P",
                 "parrott": "<"}


def plot_gamma_iteration(result, gamma_ref, ref_label, ax=None):
    """Every gamma that :func:`fourdof_edu.hinf.hinfsyn` tried, and how close.

    Left: the levels in the order tried, green if feasible, red (with the
    failed test as the marker) if not, and the bracket [largest infeasible,
    smallest feasible] so far as steps. Right: each trial's relative
    distance from a reference value (the known optimum), on a log scale.

    Parameters
    ----------
    result : fourdof_edu.hinf.HinfResult
        With its ``history`` of gamma trials.
    gamma_ref : float
        The reference level (e.g. the optimum known in closed form).
    ref_label : str
        How the reference is named on the axis (mathtext allowed).
    ax : pair of matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    history = list(getattr(result, "history", None) or [])
    if not history:
        raise ValueError("Parameter result has no gamma trials in its history: "
                         f"pass a HinfResult from hinfsyn, got {describe(result)}.")
    if ax is None:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4), layout="constrained")
    else:
        axes = list(ax) if isinstance(ax, (list, tuple, np.ndarray)) else []
        if len(axes) != 2:
            raise ValueError("Parameter ax should be a pair of Axes, but got "
                             f"{describe(ax)}.")
        (ax1, ax2), fig = axes, axes[0].figure
    lo, hi, los, his = 0.0, np.inf, [], []
    for i, t in enumerate(history, 1):
        if t.feasible:
            hi = min(hi, t.gamma)
            style = dict(marker="o", color="C2", label="feasible")
        else:
            lo = max(lo, t.gamma)
            style = dict(marker=_TEST_MARKERS.get(t.test, "x"), color="C3",
                         label=f"fails {t.stage}: {t.test}")
        los.append(lo)
        his.append(hi)
        for axis, y in ((ax1, t.gamma), (ax2, abs(t.gamma - gamma_ref) / gamma_ref)):
            axis.plot(i, y, ls="none", ms=8, **style)
    trials = np.arange(1, len(history) + 1)
    ax1.step(trials, los, where="post", color="C3", lw=0.8, alpha=0.6)
    ax1.step(trials, np.where(np.isfinite(his), his, np.nan), where="post",
             color="C2", lw=0.8, alpha=0.6)
    ax1.axhline(gamma_ref, color="k", ls=":", lw=1, label=f"reference {ref_label}")
    ax1.set_ylabel(r"$\gamma$ tried (lines: the bracket so far)")
    ax2.set_yscale("log")
    ax2.set_ylabel(rf"$|\gamma - \gamma_{{ref}}| / \gamma_{{ref}}$, "
                   rf"$\gamma_{{ref}}$ = {ref_label}")
    for axis in (ax1, ax2):
        axis.set_xlabel("trial")
        axis.grid(True, alpha=0.3)
    # one legend entry per kind of trial, not per trial
    handles, labels = ax1.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    ax1.legend(unique.values(), unique.keys(), fontsize="small")
    return fig


# ----------------------------------------------------------------------------
# chapters 08 and 09: a design's run, alarms against their thresholds, and the
# table of all designs (appended by CLAIMS; these only draw and format what
# Design.evaluate computed)
# ----------------------------------------------------------------------------

def plot_design_run(design, evaluation, title=None, *, ideal=True,
                    measured=None, output_scale=None, legend_loc="best", ax=None):
    """A design's simulation as in Figures 29 to 35, with its ideal alarm.

    Parameters
    ----------
    design : fourdof_edu.designs.Design
        Gives the output scale and labels of the design file.
    evaluation : fourdof_edu.designs.Evaluation
        From :meth:`~fourdof_edu.designs.Design.evaluate`: the simulation,
        the threshold and the ideal alarm.
    title : str, optional
        Title of the top axes.
    ideal : bool
        Draw what a perfect alarm shows (grey, dotted), one curve per fault.
    measured : int or sequence of int, optional
        Outputs whose *measured* value (``sim.y_m``) is drawn too (red), e.g.
        ``1`` for the arm under a sensor fault or a sensor gain error.
    output_scale : sequence of float, optional
        Default: the design file's ``output_scale``.
    legend_loc : str
        Where the alarm panel's legend goes: a matplotlib ``loc`` such as
        ``"lower right"``, or ``"outside"`` (right of the axes, covering no
        curve).
    ax : pair of matplotlib Axes, optional
        (top, bottom): outputs and alarms are drawn into these two axes,
        e.g. one column of a 2 x 2 grid.

    Returns
    -------
    matplotlib.figure.Figure
    """
    sim = evaluation.sim
    scale = output_scale if output_scale is not None else design.spec.get("output_scale")
    labels = design.spec.get("output_labels")
    fig = plot_simulation(sim, ax=ax, output_scale=scale, output_labels=labels,
                          threshold=evaluation.threshold)
    # the axes given (e.g. one column of a grid), not the figure's first two
    top, bottom = (fig.axes[0], fig.axes[1]) if ax is None else _two_axes(ax)[1]
    if str(design.spec.get("plant", "")).startswith("pendulum"):
        # both pendulum outputs (angle, arm position) are angles
        top.set_ylabel("outputs (rad)")
    if measured is not None:
        for j, k in enumerate(np.atleast_1d(measured)):
            k = int(k)
            factor = 1.0 if scale is None else float(scale[k])
            name = labels[k] if labels else f"output {k + 1}"
            top.plot(sim.t, factor * np.asarray(sim.y_m)[:, k], color=f"C{3 + j}",
                     lw=1, label=f"measured {name}" + (f" x {factor:g}" if factor != 1 else ""))
        top.legend(loc="best", fontsize=8)
    if ideal:
        target = np.atleast_2d(np.asarray(evaluation.ideal, float).T).T
        # a colour AND a line style per fault, so that no two ideal alarms look
        # alike in the legend; green and purple, since alarms 3 and 4 are C0, C1
        styles = [("0.45", ":"), ("C2", "-."), ("C4", (0, (1, 1))), ("C5", (0, (5, 1, 1, 1, 1, 1)))]
        for j in range(target.shape[1]):
            color, ls = styles[j % len(styles)]
            bottom.plot(sim.t, target[:, j], color=color, ls=ls, lw=1.6,
                        label=("ideal alarm" if target.shape[1] == 1
                               else f"ideal alarm, fault {j + 1}"))
        if legend_loc == "outside":
            bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=8)
        else:
            bottom.legend(loc=legend_loc, fontsize=8)
    if title:
        top.set_title(title, fontsize=9)
    return fig


def plot_alarms_over_threshold(evaluations, labels, channel=0, t_max=None,
                               ax=None):
    """Alarms of several designs on one axis, each divided by its threshold.

    1 means "fires"; each design's ideal alarm is scaled alike (grey).

    Parameters
    ----------
    evaluations : sequence of fourdof_edu.designs.Evaluation
    labels : sequence of str
        One per evaluation.
    channel : int
        The alarm (0-based) to draw.
    t_max : float, optional
        Right end of the time axis (s).
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if len(labels) != len(evaluations):
        raise ValueError(f"Parameter labels should have one entry per evaluation "
                         f"({len(evaluations)}), but has {len(labels)}.")
    fig, ax = _figure(ax, figsize=(8, 3.4))
    for k, (ev, label) in enumerate(zip(evaluations, labels)):
        ls = _STYLES[k % len(_STYLES)]
        ax.plot(ev.sim.t, np.asarray(ev.sim.a)[:, channel] / ev.threshold, color="k",
                ls=ls, label=f"alarm, {label}")
        ideal = np.atleast_2d(np.asarray(ev.ideal, float).T).T
        ax.plot(ev.sim.t, ideal[:, min(channel, ideal.shape[1] - 1)] / ev.threshold,
                color="0.6", ls=ls, lw=1, label=f"ideal alarm, {label}")
    # red dashed: the grey solid and dashed styles are the ideal alarms'
    ax.axhline(1, color="C3", ls="--", lw=0.8, label="threshold")
    ax.axhline(-1, color="C3", ls="--", lw=0.8)
    if t_max is not None:
        ax.set_xlim(0, t_max)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("alarm / threshold")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _uncertainty_of(spec):
    plant = spec.get("plant_system", "G")
    if spec["plant"] == "pendulum-nd":
        return f"numerator-denominator {100 * spec['plant_options']['relative']:g}%"
    if "pertin" in spec["input_to"].get(plant, "") and "Wu" in spec["weights"]:
        return f"input {100 * spec['weights']['Wu']['value']:g}%"
    if "pertin" in spec["outputvar"] and "Wy" in spec["weights"]:
        return f"output {100 * spec['weights']['Wy']['value']:g}%"
    return "none"


def _faults_of(spec):
    labels = spec.get("output_labels")
    out = []
    for f in spec["scenario"]["faults"]:
        where = f"{f['location']} {f['channel'] + 1}"
        if f["location"] == "sensor" and labels:
            where += f" ({labels[f['channel']]})"
        out.append(where)
    return ", ".join(out)


def design_row(design, result, evaluation) -> dict:
    """One row of the course's table of designs (chapter 08).

    Parameters
    ----------
    design : fourdof_edu.designs.Design
    result : fourdof_edu.designs.DesignResult
    evaluation : fourdof_edu.designs.Evaluation

    Returns
    -------
    dict
        Column name -> text: the design, its thesis section, where the
        uncertainty and the faults are (read from the design file), the
        simulated perturbation, mu, the controller order, the detection
        delays, whether each alarm tracks its fault (``-`` where not
        judged) and the false-alarm counts (episodes).
    """
    spec, m = design.spec, evaluation.metrics
    sc = spec["scenario"]
    pert = ", ".join(f"{key.split('_')[0]} gain {sc[key]:g}"
                     for key in ("input_gain", "output_gain") if key in sc) or "nominal"
    delays = " / ".join("-" if c.detection_delay is None else f"{c.detection_delay:.2f}"
                        for c in m.channels)
    tracks = " / ".join(("yes" if c.tracking else "no") if getattr(c, "judged", False)
                        else "-" for c in m.channels)
    return {"design": design.name, "thesis": spec["thesis"].split(",")[0],
            "uncertainty": _uncertainty_of(spec), "simulated": pert,
            "faults": _faults_of(spec), "mu peak": f"{result.mu_peak:.3f}",
            "order": str(result.controller_order), "delay (s)": delays,
            "tracks": tracks,
            "false alarms": str(sum(len(c.false_alarms) for c in m.channels)),
            "reference alarms": str(sum(len(c.reference_alarms) for c in m.channels))}


def markdown_table(rows) -> str:
    """A list of equal-keyed dicts as a Markdown table (one row per dict).

    Examples
    --------
    >>> print(markdown_table([{"a": 1, "b": "x"}]))
    | a | b |
    |---|---|
    | 1 | x |
    """
    rows = list(rows)
    if not rows:
        raise ValueError("Parameter rows should hold at least one row (a dict), "
                         "but is empty.")
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(r[h]) for h in header) + " |" for r in rows]
    return "\n".join(lines)
