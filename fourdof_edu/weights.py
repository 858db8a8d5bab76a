"""Weight shapes for H-infinity and mu designs: ``lowpass``, ``highpass``,
``bandpass`` and MATLAB's ``makeweight``.

A weight shapes a signal of the generalized plant in frequency: a large
weight on the control error at low frequencies asks for good tracking there,
a weight on the alarm signal that rises at high frequencies suppresses noise
in the alarm, and so on (thesis 5.1 and 6.4).

Every weight here is a stable and proper SISO ``control.StateSpace``, and
every function refuses a request that would not be. The reason is thesis
4.2.2: the weights become part of the generalized plant. A weight's states
are driven by the plant's signals but nothing feeds back into them, so an
unstable weight pole (or one on the imaginary axis, like the integrator of
``W = 1/s``) is a mode that no controller can move: the generalized plant is
then not stabilisable (or not detectable) and the synthesis has no solution.
An improper weight (like ``W = s``) has no state-space model at all. The
cure costs nothing: move the pole or zero slightly into the left half plane,
``1/s -> 1/(s + 1e-4)``, ``s -> s/(1e-4 s + 1)``.

To build a diagonal MIMO weight (all weights of thesis 5.1 are 2x2 diagonal
with equal entries) combine SISO weights with :func:`fourdof_edu.lti.daug`.
Each order-``n`` weight is realised as a cascade of ``n`` first-order
sections, never by expanding polynomials.
"""

from __future__ import annotations


import numpy as np
import control

from ._validate import check_count, describe
from .lti import cascade

__all__ = ["lowpass", "highpass", "bandpass", "makeweight"]

_WHY = (
    "A weight must be stable and proper (thesis 4.2.2): it becomes part of "
    "the generalized plant, where nothing feeds back into its states, so a "
    "pole on or right of the imaginary axis cannot be stabilised by any "
    "controller (the plant is no longer stabilisable/detectable), and an "
    "improper weight has no state-space model. Move the pole or zero "
    "slightly into the left half plane instead, e.g. 1/s -> 1/(s + 1e-4) "
    "or s -> s/(1e-4 s + 1).")


# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------

def _real(value, name: str) -> float:
    arr = np.asarray(value)
    if isinstance(value, bool) or arr.size != 1 or arr.dtype.kind not in "iuf":
        raise TypeError(
            f"Parameter {name} should be a real number, but got {describe(value)}.")
    x = float(arr.item())
    if np.isnan(x):
        raise ValueError(f"Parameter {name} is NaN; give a finite number.")
    return x


def _gain(value, name: str, *, infinite: str, allow_zero: bool = True) -> float:
    """A gain magnitude >= 0 (or > 0). ``infinite`` says what inf would mean."""
    x = _real(value, name)
    if np.isinf(x):
        raise ValueError(f"Parameter {name} is infinite: {infinite}. {_WHY}")
    if x < 0:
        raise ValueError(
            f"Parameter {name} is {x!r}, but it is a gain magnitude |W| and "
            "must be >= 0; the sign of a weight does not matter, pass "
            f"{-x!r}.")
    if x == 0 and not allow_zero:
        raise ValueError(
            f"Parameter {name} is 0, but it must be > 0: a weight with "
            f"{name}=0 is zero at every frequency.")
    return x


def _frequency(value, name: str) -> float:
    x = _real(value, name)
    if not x > 0 or np.isinf(x):
        raise ValueError(
            f"Parameter {name} is {x!r}, but a corner frequency must be "
            "finite and > 0 (in rad/s): a corner at s = -w with w <= 0 puts "
            f"the weight's pole on or right of the imaginary axis. {_WHY}")
    return x


def _order(order) -> int:
    return check_count(order, "order", "the number of first-order sections",
                       hint="A static weight is just a number.")


# what an infinite gain would mean, for the messages of _gain
_INFINITE_DC = ("an infinite DC gain is a pole at s = 0 (an integrator); use a "
                "large finite gain such as 1e4")
_INFINITE_HF = "an infinite high-frequency gain makes the weight improper"


def _sections(pole: float, dc: float, hf: float, n: int) -> control.StateSpace:
    """``n`` equal lead-lag sections, gain ``dc`` at 0 and ``hf`` at infinity
    in all (each section has the n-th roots)."""
    d, h = dc ** (1.0 / n), hf ** (1.0 / n)
    return cascade([_lead_lag(pole, d, h) for _ in range(n)])


def _lead_lag(pole: float, dc: float, hf: float) -> control.StateSpace:
    """(hf s + pole dc) / (s + pole): gain dc at 0, hf at infinity.

    The state is scaled to unit DC gain (B = pole), so the weights stay well
    scaled for the Riccati solvers even with corners at 1e-4 rad/s.
    """
    return control.StateSpace([[-pole]], [[pole]], [[dc - hf]], [[hf]], 0)


# ----------------------------------------------------------------------------
# the weights
# ----------------------------------------------------------------------------

def lowpass(dc_gain, bandwidth, order=1, hf_gain=0.0) -> control.StateSpace:
    r"""Low-pass weight: gain ``dc_gain`` below ``bandwidth``, rolling off above.

    .. math::

        W(s) = \left(\frac{h s + \omega_b d}{s + \omega_b}\right)^n,
        \qquad d = \text{dc\_gain}^{1/n},\; h = \text{hf\_gain}^{1/n}

    so that ``|W(0)| = dc_gain`` and ``|W(j inf)| = hf_gain``, with all ``n``
    poles at ``s = -bandwidth``. For ``order=1`` and ``hf_gain=0`` this is
    ``dc_gain * bandwidth / (s + bandwidth)``, whose gain has fallen by
    1/sqrt(2) (3 dB) at ``bandwidth``; above it the gain falls as
    ``omega**-order`` until it levels out at ``hf_gain``.

    Parameters
    ----------
    dc_gain : float
        Gain at zero frequency, > 0.
    bandwidth : float
        Corner frequency in rad/s (position of the poles), > 0.
    order : int, optional
        Number of first-order sections (default 1).
    hf_gain : float, optional
        Gain at infinite frequency, ``0 <= hf_gain < dc_gain`` (default 0, a
        strictly proper weight). A positive value puts the zeros at
        ``-bandwidth * (dc_gain / hf_gain)**(1/order)``.

    Returns
    -------
    control.StateSpace
        Stable, proper SISO weight with ``order`` states.

    Raises
    ------
    ValueError
        If the weight would be unstable (``bandwidth <= 0``), is not a low
        pass (``hf_gain >= dc_gain``), or an argument is NaN or infinite.

    Examples
    --------
    ``Wc`` of thesis 5.1: first order, low-frequency gain 10, bandwidth
    1e-4 rad/s, i.e. 10/(1e4 s + 1):

    >>> Wc = lowpass(10, 1e-4)
    >>> round(abs(complex(Wc(0))), 9), round(abs(complex(Wc(1e-4j))), 6)
    (10.0, 7.071068)

    The fault weight ``Wf = nd2sys(10, [1 .01])`` of Appendix B is
    10/(s + 0.01), a first-order low pass with DC gain 1000:

    >>> Wf = lowpass(1000, 0.01)
    >>> round(abs(complex(Wf(1j))), 6) == round(abs(10 / (1j + 0.01)), 6)
    True
    """
    dc = _gain(dc_gain, "dc_gain", allow_zero=False, infinite=_INFINITE_DC)
    wb = _frequency(bandwidth, "bandwidth")
    n = _order(order)
    hf = _gain(hf_gain, "hf_gain", infinite=_INFINITE_HF)
    if hf >= dc:
        raise ValueError(
            f"lowpass: hf_gain={hf!r} must be smaller than dc_gain={dc!r} for "
            "a low-pass weight; for a weight that rises with frequency use "
            "highpass(hf_gain, corner, lf_gain=...) or makeweight.")
    return _sections(wb, dc, hf, n)


def highpass(hf_gain, corner, order=1, lf_gain=0.0) -> control.StateSpace:
    r"""High-pass weight: gain ``hf_gain`` above ``corner``, small below.

    .. math::

        W(s) = \left(\frac{h s + \omega_c l}{s + \omega_c}\right)^n,
        \qquad h = \text{hf\_gain}^{1/n},\; l = \text{lf\_gain}^{1/n}

    so that ``|W(j inf)| = hf_gain`` and ``|W(0)| = lf_gain``, with all
    ``n`` poles at ``s = -corner``. For ``order=1`` and ``lf_gain=0`` this is
    ``hf_gain * s / (s + corner)``, 3 dB below ``hf_gain`` at ``corner``;
    below the corner the gain falls as ``omega**order`` until it levels out
    at ``lf_gain``.

    With ``lf_gain=0`` the weight has ``order`` zeros at ``s = 0``. That is
    stable and proper, but do not use it on a control signal (``a``,
    ``u``): a control signal must be punished at every frequency (thesis
    4.3.2 and 6.4), so give a small positive ``lf_gain`` as the thesis does
    for ``Wa``.

    Parameters
    ----------
    hf_gain : float
        Gain at infinite frequency, > 0 and finite (an infinite gain would
        be an improper weight).
    corner : float
        Corner frequency in rad/s (position of the poles), > 0.
    order : int, optional
        Number of first-order sections (default 1).
    lf_gain : float, optional
        Gain at zero frequency, ``0 <= lf_gain < hf_gain`` (default 0). A
        positive value puts the zeros at ``-corner * (lf_gain/hf_gain)**(1/order)``.

    Returns
    -------
    control.StateSpace
        Stable, proper SISO weight with ``order`` states.

    Raises
    ------
    ValueError
        If the weight would be unstable (``corner <= 0``) or improper
        (``hf_gain`` infinite), is not a high pass (``lf_gain >= hf_gain``),
        or an argument is NaN.

    Examples
    --------
    ``Wa`` of Appendix B, ``nd2sys([1000, 1], [1, 1000], 0.0005)``, has
    high-frequency gain 0.5, low-frequency gain 5e-7 (as thesis 5.1 says)
    and its pole at 1000 rad/s:

    >>> Wa = highpass(0.5, 1000, lf_gain=5e-7)
    >>> w = 3.0
    >>> ref = 0.0005 * (1000 * 1j * w + 1) / (1j * w + 1000)
    >>> abs(complex(Wa(1j * w)) - ref) < 1e-15
    True
    """
    hf = _gain(hf_gain, "hf_gain", allow_zero=False,
               infinite=_INFINITE_HF + " (like W = s)")
    wc = _frequency(corner, "corner")
    n = _order(order)
    lf = _gain(lf_gain, "lf_gain",
               infinite="an infinite low-frequency gain is a pole at s = 0")
    if lf >= hf:
        raise ValueError(
            f"highpass: lf_gain={lf!r} must be smaller than hf_gain={hf!r} for "
            "a high-pass weight; for a weight that falls with frequency use "
            "lowpass(dc_gain, bandwidth, hf_gain=...) or makeweight.")
    return _sections(wc, lf, hf, n)


def bandpass(peak_gain, low, high, order=1) -> control.StateSpace:
    r"""Band-pass weight with gain ``peak_gain`` at ``sqrt(low * high)``.

    .. math::

        W(s) = g \left(\frac{(\omega_l + \omega_h)\, s}
                            {(s + \omega_l)(s + \omega_h)}\right)^n,
        \qquad g = \text{peak\_gain}

    i.e. a high pass with corner ``low`` in series with a low pass with
    corner ``high``, scaled so that the largest gain is exactly
    ``peak_gain``, reached at ``omega = sqrt(low * high)``. Between the
    corners (when ``low << high``) the gain is nearly flat at
    ``peak_gain``; it falls as ``omega**order`` below ``low`` and as
    ``omega**-order`` above ``high``. The ``order`` zeros sit at ``s = 0``
    and the weight is strictly proper.

    The diagnostic weight ``Wd`` of the thesis is a band pass of this kind
    but with complex zeros and a zero at ``-1e-5`` instead of 0; build that
    exact shape with :func:`fourdof_edu.lti.zp2sys`.

    Parameters
    ----------
    peak_gain : float
        Largest gain of the weight, > 0.
    low, high : float
        Corner frequencies in rad/s (pole positions), ``0 < low < high``.
    order : int, optional
        Number of high-pass and of low-pass sections (default 1; the weight
        has ``2 * order`` states).

    Returns
    -------
    control.StateSpace
        Stable, strictly proper SISO weight.

    Raises
    ------
    ValueError
        If a corner is not positive (unstable weight), ``low >= high``, or
        an argument is NaN or infinite.

    Examples
    --------
    A diagnostic weight peaking at 4 rad/s, "just above the process
    bandwidth" (thesis 5.1):

    >>> Wd = bandpass(10, 1, 16, order=2)
    >>> round(abs(complex(Wd(4j))), 9)
    10.0
    """
    g = _gain(peak_gain, "peak_gain", allow_zero=False,
              infinite="a band-pass weight needs a finite peak gain")
    wl = _frequency(low, "low")
    wh = _frequency(high, "high")
    n = _order(order)
    if not wl < wh:
        raise ValueError(
            f"bandpass: low={wl!r} must be smaller than high={wh!r}; the "
            "pass band lies between the two corner frequencies.")
    # s/(s + wl) and wh/(s + wh) as lead-lag sections; the peak of
    # (wl + wh) s / ((s + wl)(s + wh)) is 1, at sqrt(wl * wh).
    sections = []
    for _ in range(n):
        sections += [_lead_lag(wl, 0.0, 1.0), _lead_lag(wh, 1.0, 0.0)]
    return cascade(sections, g * ((wl + wh) / wh) ** n)


def makeweight(dc_gain, crossover, hf_gain, order=1, *, mag=1.0) -> control.StateSpace:
    r"""First- or higher-order weight with given DC, crossover and HF gains (MATLAB ``makeweight``).

    .. math::

        W(s) = \left(\frac{h s + \omega_s d}{s + \omega_s}\right)^n,
        \qquad d = \text{dc\_gain}^{1/n},\; h = \text{hf\_gain}^{1/n},

    with ``omega_s`` chosen so that ``|W(j crossover)| = mag`` (1 by
    default, the 0 dB crossing) exactly:

    .. math::

        \omega_s = \omega_c \sqrt{\frac{m^{2/n} - h^2}{d^2 - m^{2/n}}}.

    Then ``|W(0)| = dc_gain``, ``|W(j crossover)| = mag`` and
    ``|W(j inf)| = hf_gain``. As in MATLAB the gain must pass through
    ``mag`` on its way: ``dc_gain < mag < hf_gain`` (a weight that rises,
    e.g. on a control signal) or ``dc_gain > mag > hf_gain`` (a weight that
    falls, e.g. on a tracking error).

    For ``order=1`` this is exactly MATLAB's first-order weight:
    ``makeweight(100, 10, 0.1)`` is ``(0.1 s + 9.95) / (s + 0.0995)`` in
    both. For ``order > 1`` this function uses ``n`` equal first-order
    sections (the formula above); recent MATLAB releases place the poles and
    zeros of an N-th order weight in a Butterworth pattern instead, which
    meets the same three gains with a somewhat sharper transition.

    Parameters
    ----------
    dc_gain : float
        Gain at zero frequency, >= 0 and finite.
    crossover : float
        Frequency in rad/s where the gain equals ``mag``, > 0.
    hf_gain : float
        Gain at infinite frequency, >= 0 and finite.
    order : int, optional
        Number of first-order sections (default 1).
    mag : float, keyword-only, optional
        Gain at ``crossover`` (default 1), as MATLAB's ``[freq, mag]`` form.

    Returns
    -------
    control.StateSpace
        Stable, proper SISO weight with ``order`` states.

    Raises
    ------
    ValueError
        If the gains do not cross ``mag`` (see above), the crossover is not
        positive, a gain is infinite (improper or integrating weight) or an
        argument is NaN.

    Examples
    --------
    A tracking-error weight: gain 100 at DC, crossing 1 at 0.1 rad/s,
    0.5 at high frequency:

    >>> W = makeweight(100, 0.1, 0.5)
    >>> [round(abs(complex(W(s))), 9) for s in (0, 0.1j, 1e9j)]
    [100.0, 1.0, 0.5]
    """
    dc = _gain(dc_gain, "dc_gain", infinite=_INFINITE_DC)
    wc = _frequency(crossover, "crossover")
    hf = _gain(hf_gain, "hf_gain", infinite=_INFINITE_HF)
    n = _order(order)
    m = _gain(mag, "mag", allow_zero=False,
              infinite="the crossover gain must be finite")
    if not (dc < m < hf or dc > m > hf):
        raise ValueError(
            f"makeweight: the gain must pass through mag={m!r} between DC and "
            "high frequency, i.e. dc_gain < mag < hf_gain (a rising weight) "
            f"or dc_gain > mag > hf_gain (a falling weight), but got "
            f"dc_gain={dc!r} and hf_gain={hf!r}. For a constant weight use "
            "a number.")
    d, h, mm = dc ** (1.0 / n), hf ** (1.0 / n), m ** (1.0 / n)
    # |W(j w)|^(2/n) = (h^2 w^2 + ws^2 d^2) / (w^2 + ws^2) = mm^2 at w = wc.
    ws = wc * np.sqrt((mm ** 2 - h ** 2) / (d ** 2 - mm ** 2))
    return _sections(ws, dc, hf, n)
