"""The weight explorer widget: sliders over a design's weights (thesis 6.4).

:func:`weight_explorer` wraps :func:`fourdof_edu.explore.explore` in
ipywidgets sliders and buttons for the course (chapter 10): moving a slider
redesigns the controller, simulates the thesis scenario and redraws the
weights, mu and the alarm, with a table of the numbers (including whether
each alarm tracks its fault). Everything it computes comes from the headless
module :mod:`fourdof_edu.explore`, which tests, scripts and
:mod:`fourdof_edu.tradeoff` use without a notebook; the parametrisation of
the weights is explained there.

This is the package's notebook front end and the only module that imports
ipywidgets and IPython (``tests/test_layers.py`` checks it): the explorer
widget, the progress bar of ``tradeoff_map(..., progress=True)``
(:class:`ProgressBar`), :func:`in_kernel` and :func:`require_ipywidgets`.
ipywidgets is the course's optional dependency: it is imported when a widget
is first built, not when the library is imported.

The headless names (``parameters``, ``weight_values``, ``parameter_values``,
``explore``, ``ExploreResult``, ``tracking_error``, ``numbers_table``,
``Param``) are re-exported here, so that code written against the earlier
layout keeps working.
"""
from __future__ import annotations

import base64
import io
import math
import sys
import time

import matplotlib.pyplot as plt

from fourdof_edu.explore import (ExploreResult, Param, STEPS_PER_DECADE,
                                 explore, numbers_table, parameter_values,
                                 parameters, tracking_error, weight_values)
from fourdof_edu.hinf import SynthesisError

__all__ = ["weight_explorer", "WeightExplorer", "ProgressBar", "in_kernel",
           "require_ipywidgets",
           # re-exported from fourdof_edu.explore
           "Param", "ExploreResult", "parameters", "weight_values",
           "parameter_values", "explore", "tracking_error", "numbers_table"]


def require_ipywidgets(feature: str):
    """ipywidgets, imported when a notebook widget is first built.

    The library is used without the course's packages (graders, scripts,
    the command line, tradeoff sweeps): ``import fourdof_edu`` must not
    need them, so the widgets of this module import ipywidgets through this
    function, which says how to install it.

    Parameters
    ----------
    feature : str
        What needs it, for the message (e.g. ``'weight_explorer'``).
    """
    try:
        import ipywidgets  # optional dependency: ipywidgets (the course extra)
    except ImportError as err:
        raise ImportError(
            f"{feature} needs ipywidgets, which the library alone does not "
            "install: pip install 'fourdof_edu[course]' (or pip install "
            f"ipywidgets). The import failed with: {err}") from err
    return ipywidgets


def in_kernel() -> bool:
    """Whether this runs in a Jupyter kernel (where a widget can be shown).

    IPython is looked up in ``sys.modules`` only: a kernel has loaded it, and
    a script must not import it for the question.
    """
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    shell = ipython.get_ipython()
    return getattr(shell, "kernel", None) is not None


class ProgressBar:
    """An ipywidgets progress bar shown in the notebook, as a progress callback.

    ``tradeoff_map(..., progress=True)`` uses it in a Jupyter kernel; it is
    called as ``bar(done, total, point, numbers, message)`` after each design.

    Parameters
    ----------
    title : str
        Shown before the bar.
    """

    def __init__(self, title: str = ""):
        ipw = require_ipywidgets("a tradeoff map's progress bar")
        # optional dependency: IPython (comes with ipywidgets)
        from IPython.display import display
        self.bar = ipw.IntProgress(value=0, min=0, max=1, description=title)
        self.label = ipw.Label("starting")
        self.widget = ipw.HBox([self.bar, self.label])
        display(self.widget)

    def __call__(self, done, total, point, numbers, message=""):
        self.bar.max, self.bar.value = total, done
        where = ", ".join(f"{k}={v:.3g}" for k, v in point.items())
        self.label.value = (f"{done}/{total}: {where}"
                            + (" failed" if numbers is None else ""))
        if done == total:
            self.bar.bar_style = "success"


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


class _Explorer:
    """The widget of :func:`weight_explorer` (an ``ipywidgets.VBox``).

    The behaviour of ``WeightExplorer``; the class itself, this and
    ``ipywidgets.VBox``, is made when a widget is first built
    (:func:`_widget_class`), so that importing this module does not import
    ipywidgets.

    Attributes
    ----------
    design_name : str
    sliders : dict of str -> ipywidgets.FloatLogSlider
        One per parameter of :func:`parameters`.
    hinf_button, dk_button : ipywidgets.Button
    progress : ipywidgets.IntProgress
        The stages of the running redesign.
    status : ipywidgets.HTML
        What was done last and how long it took, or why it failed.
    output : ipywidgets.Output
        The figure and the table of numbers.
    dk_log : ipywidgets.Output
        Where the DK-iteration shows its progress bar.
    last : ExploreResult
        The last successful redesign.
    """

    def __init__(self, name: str):
        _ipw = require_ipywidgets("weight_explorer")
        self.design_name = name
        params = parameters(name)
        self.sliders = {}
        for p in params.values():
            lo, hi = math.log10(p.low), math.log10(p.high)
            s = _ipw.FloatLogSlider(
                value=p.default, base=10, min=lo, max=hi,
                step=1.0 / STEPS_PER_DECADE, description=p.name,
                continuous_update=False, readout_format=".3g",
                tooltip=p.description,
                style={"description_width": "7em"})
            s.observe(self._on_slider, names="value")
            self.sliders[p.name] = s
        self.hinf_button = _ipw.Button(description="H-infinity redesign",
                                       button_style="primary")
        self.dk_button = _ipw.Button(description="DK redesign")
        self.hinf_button.on_click(lambda _b: self.redesign("hinf"))
        self.dk_button.on_click(lambda _b: self.redesign("dk"))
        self.progress = _ipw.IntProgress(value=0, min=0, max=4,
                                         description="")
        self.status = _ipw.HTML()
        self.output = _ipw.Output()
        self.dk_log = _ipw.Output()
        self.last = None
        grid = _ipw.GridBox(list(self.sliders.values()),
                            layout=_ipw.Layout(
                                grid_template_columns="repeat(3, 33%)"))
        buttons = _ipw.HBox([self.hinf_button, self.dk_button, self.progress,
                             self.status])
        super().__init__([grid, buttons, self.dk_log, self.output])
        self.redesign("hinf")

    def values(self) -> dict:
        """The sliders' values, by parameter name."""
        return {k: s.value for k, s in self.sliders.items()}

    def _clear_dk_log(self):
        """Remove the previous DK progress bar."""
        self.dk_log.outputs = ()
        if in_kernel():
            # the front end holds what was displayed into the widget
            self.dk_log.clear_output()

    def _on_slider(self, _change):
        self.redesign("hinf")

    def _stage(self, done, total, text):
        self.progress.max, self.progress.value = total, done
        self.status.value = text

    def _dk_step(self, rec):
        # dkiter's callback: each iteration in the status line (the
        # numerics stay free of widgets)
        self.status.value = (f"DK-iteration {rec.iteration}: mu peak "
                             f"{rec.mu_peak:.4f}, controller order "
                             f"{rec.controller_order}")

    def redesign(self, method: str = "hinf"):
        """Redesign with the sliders' weights and redraw (what the buttons do).

        Returns the :class:`ExploreResult`, or None when the redesign failed
        (the reason is shown in :attr:`status`, the last figure stays).
        """
        t0 = time.perf_counter()
        self._clear_dk_log()
        try:
            with self.dk_log:              # anything the synthesis prints
                res = explore(self.design_name, method=method,
                              on_stage=self._stage,
                              callback=self._dk_step if method == "dk" else None,
                              **self.values())
        except (ValueError, SynthesisError) as err:
            # a weight choice the synthesis cannot meet: say so, keep the
            # last figure; anything else is a bug and propagates
            self.status.value = f"<b>redesign failed</b>: {err}"
            return None
        png = base64.b64encode(_png(res.figure)).decode("ascii")
        plt.close(res.figure)     # shown as an image: nothing left to display
        # setting the outputs directly works with and without a kernel
        self.output.outputs = (
            {"output_type": "display_data", "metadata": {},
             "data": {"image/png": png, "text/plain": "<explore figure>"}},
            {"output_type": "display_data", "metadata": {},
             "data": {"text/html": numbers_table(res.numbers),
                      "text/plain": str(res.numbers)}},
        )
        self.status.value = (f"{'H-infinity' if method == 'hinf' else 'DK'} "
                             f"redesign: {time.perf_counter() - t0:.2f} s")
        self.last = res
        return res


_WIDGET_CLASS = None


def _widget_class():
    """``WeightExplorer``: :class:`_Explorer` on an ``ipywidgets.VBox``."""
    global _WIDGET_CLASS
    if _WIDGET_CLASS is None:
        ipw = require_ipywidgets("weight_explorer")
        _WIDGET_CLASS = type("WeightExplorer", (_Explorer, ipw.VBox),
                             {"__module__": __name__,
                              "__qualname__": "WeightExplorer",
                              "__doc__": _Explorer.__doc__})
    return _WIDGET_CLASS


def __getattr__(name):
    # WeightExplorer is defined when first asked for, so that importing this
    # module does not import ipywidgets
    if name == "WeightExplorer":
        return _widget_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def weight_explorer(name: str) -> "WeightExplorer":
    """Sliders for a design's weights, redesign buttons and the figure.

    Moving a slider (released, ``continuous_update=False``) runs a fast
    H-infinity redesign; the buttons run an H-infinity redesign or the full
    DK-iteration (its progress shown). The widget calls :func:`explore` once
    with the defaults when it is built, so the figure is there at once, also
    in a notebook run headless.

    Parameters
    ----------
    name : str
        A design name, see :func:`fourdof_edu.designs.names`.

    Returns
    -------
    WeightExplorer
        An ``ipywidgets.VBox``; ``.last`` holds the last
        :class:`ExploreResult`.

    Examples
    --------
    >>> w = weight_explorer('pendulum-input')
    >>> w.last.numbers['reference_alarms'], sorted(w.sliders)[:2]
    (0, ['Wa_gain', 'Wa_shift'])
    """
    return _widget_class()(name)
