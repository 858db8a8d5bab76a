"""Uncertainty models as linear fractional transformations (thesis 4.2, 6.3).

Every uncertain plant of the thesis is drawn as a nominal system with a
feedback loop through a perturbation ``Delta`` (thesis Figure 13, the M-Delta
picture). In this module that picture is one generalised plant ``Pu`` whose
*first* inputs and outputs are the perturbation channel::

                +-------+
       pertin ->|       |-> pertout          pertin = Delta pertout
            u ->|  Pu   |-> y
                +-------+

and :func:`lft` closes the channel: ``lft(Pu, Delta)`` is the perturbed plant.
The same function with ``upper=False`` closes the *last* channels instead, as
a controller is closed around a plant. The models:

* :func:`input_multiplicative` -- ``G (I + Delta W)``: the uncertain actuator
  gain of chapters 5 and 6 (Appendix B: ``W_u = 0.1``, 10 %);
* :func:`output_multiplicative` -- ``(I + W Delta) G``: the uncertain sensor
  gain of 6.2.3;
* :func:`additive` -- ``G + Delta W`` (thesis 4.2.1, Figure 14);
* the pendulum with ``m l_p / J_p`` perturbed in numerator and denominator
  at once (thesis 6.3, Figure 33) is a model of one plant, so it lives with
  the plants: :func:`fourdof_edu.plants.numerator_denominator`.

Sign convention: positive feedback, as in mu-Tools' ``starp``, python-control's
``StateSpace.lft`` and the thesis' loop equations ``u = M v, v = Delta u``::

    F_u(P, Delta) = P22 + P21 Delta (I - P11 Delta)^-1 P12
    F_l(P, K)     = P11 + P12 K (I - P22 K)^-1 P21
"""

from __future__ import annotations

import numbers

import numpy as np
import control

from ._validate import (WellPosednessError, as_matrix, as_statespace,
                        check_count, check_stable_weight, check_well_posed,
                        describe,
                        indexed_labels, lower_lft, unique_labels)
from .lti import daug

__all__ = [
    "lft",
    "WellPosednessError",
    "input_multiplicative",
    "output_multiplicative",
    "additive",
]


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def _is_system(value) -> bool:
    return isinstance(value, (control.StateSpace, control.TransferFunction))


def _as_matrix(value, name: str) -> np.ndarray:
    """A number or 1-D/2-D array as a 2-D float or complex matrix."""
    if isinstance(value, bool) or not isinstance(
            value, (numbers.Number, np.ndarray, list, tuple)):
        # a system is handled by the caller: say that it is allowed too
        raise TypeError(
            f"Parameter {name} should be a control.StateSpace or "
            "control.TransferFunction, a number or a numpy array (a static "
            f"gain), but got {describe(value)}. Build a system with "
            "control.ss(A, B, C, D), control.tf(num, den) or "
            "fourdof_edu.nd2sys(num, den).")
    return as_matrix(value, name)


def _check_size(value, name: str, expected: int, what: str) -> None:
    """``nu``/``ny``: None, or the size that Delta already has."""
    if value is not None:
        check_count(value, name, f"the {what} of Delta", low=expected,
                    high=expected, hint=f"Or leave {name}=None.")


def _lft_matrix(P: np.ndarray, Delta: np.ndarray, nu: int, ny: int,
                upper: bool) -> np.ndarray:
    """The LFT of two constant matrices (complex allowed)."""
    if not upper:
        P = np.roll(np.roll(P, ny, axis=0), nu, axis=1)
    P11, P12 = P[:ny, :nu], P[:ny, nu:]
    P21, P22 = P[ny:, :nu], P[ny:, nu:]
    check_well_posed(P11, Delta, f"lft: I - P{'11' if upper else '22'} Delta")
    return P22 + P21 @ Delta @ np.linalg.solve(np.eye(ny) - P11 @ Delta, P12)


# ---------------------------------------------------------------------------
# lft
# ---------------------------------------------------------------------------

def lft(P, Delta, nu=None, ny=None, upper=True):
    """Linear fractional transformation: close a loop through ``Delta``.

    With ``upper=True`` (the default) ``Delta`` closes the *first* inputs and
    outputs of ``P`` -- the perturbation channel of an uncertainty model, as
    in the thesis' M-Delta picture (Figure 13) and mu-Tools' ``starp`` with
    ``Delta`` on top::

        F_u(P, Delta) = P22 + P21 Delta (I - P11 Delta)^-1 P12

    where ``P11`` maps the first ``nu`` inputs to the first ``ny`` outputs.
    With ``upper=False`` it closes the *last* inputs and outputs, as a
    controller ``K`` is closed around a generalised plant::

        F_l(P, K) = P11 + P12 K (I - P22 K)^-1 P21

    Both use positive feedback (``w = Delta z``, no minus sign), as
    mu-Tools and python-control's ``StateSpace.lft`` do.

    Parameters
    ----------
    P : StateSpace, TransferFunction, number or array_like
        The system (or constant matrix) to close.
    Delta : StateSpace, TransferFunction, number or array_like
        Maps the ``ny`` closed outputs of ``P`` to its ``nu`` closed inputs,
        so it has ``ny`` inputs and ``nu`` outputs (a matrix of shape
        ``(nu, ny)``). A number is 1-by-1. A matrix may be complex when
        ``P`` is a matrix too (e.g. ``P(1j*w)``); a system must be real.
    nu, ny : int, optional
        Number of inputs and outputs of ``P`` closed by ``Delta``. They follow
        from the size of ``Delta``; when given they are checked against it.
    upper : bool, optional
        ``True`` closes the first channels (upper LFT), ``False`` the last
        ones (lower LFT).

    Returns
    -------
    control.StateSpace or numpy.ndarray
        A ``StateSpace`` if ``P`` or ``Delta`` is a system: its states are
        those of ``P`` followed by those of ``Delta``, and its inputs and
        outputs keep the names of the channels of ``P`` left open. A 2-D
        array if both are constants.

    Raises
    ------
    TypeError
        If an argument has the wrong type, or a complex ``Delta`` is combined
        with a system ``P`` (python-control systems are real).
    ValueError
        If the sizes do not fit, or ``Delta`` would close every input or every
        output of a system ``P`` (python-control has no system without
        inputs or outputs).
    WellPosednessError
        If ``I - P11 Delta`` (lower: ``I - P22 Delta``) is singular at
        infinite frequency; a ``ValueError``.

    Examples
    --------
    A 10 % actuator gain error on ``1/(s + 1)``, closed with ``Delta = 0.5``:

    >>> import control
    >>> G = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> Pu = input_multiplicative(G, 0.1)
    >>> Gp = lft(Pu, 0.5)
    >>> complex(Gp(0)).real
    1.05

    A constant M-Delta loop: with ``M = [[0.5, 1], [1, 0]]`` and
    ``Delta = 1``, ``F_u = 0 + 1 * 1 * (1 - 0.5)^-1 * 1 = 2``:

    >>> lft([[0.5, 1.0], [1.0, 0.0]], 1.0)
    array([[2.]])
    """
    if not isinstance(upper, (bool, np.bool_)):
        raise TypeError(f"Parameter upper should be True (upper LFT, Delta closes "
                        f"the first channels) or False (lower LFT, the last), but "
                        f"got {describe(upper)}.")
    upper = bool(upper)

    if not _is_system(P) and not _is_system(Delta):
        Pm = _as_matrix(P, "P")
        Dm = _as_matrix(Delta, "Delta")
        nu_, ny_ = Dm.shape
        _check_size(nu, "nu", nu_, "outputs (rows)")
        _check_size(ny, "ny", ny_, "inputs (columns)")
        if nu_ > Pm.shape[1] or ny_ > Pm.shape[0]:
            raise ValueError(
                f"Parameter Delta has shape {Dm.shape} but P has shape {Pm.shape}: "
                f"Delta must map at most {Pm.shape[0]} outputs of P to at most "
                f"{Pm.shape[1]} inputs of P (shape (nu, ny)).")
        return _lft_matrix(Pm, Dm, nu_, ny_, upper)

    Pss = as_statespace(P, "P")
    if not _is_system(Delta):
        Dm = _as_matrix(Delta, "Delta")
        if np.iscomplexobj(Dm):
            raise TypeError(
                "Parameter Delta is a complex matrix, but P is a system: the "
                "result would be a system with complex matrices, which "
                "control.StateSpace cannot hold. Evaluate P at a frequency first "
                "(lft(P(1j * w), Delta) gives the perturbed matrix there) or use "
                "a real Delta.")
        Delta = Dm
    Dss = as_statespace(Delta, "Delta")
    nu_, ny_ = Dss.noutputs, Dss.ninputs
    _check_size(nu, "nu", nu_, "outputs")
    _check_size(ny, "ny", ny_, "inputs")
    if nu_ > Pss.ninputs or ny_ > Pss.noutputs:
        raise ValueError(
            f"Parameter Delta has {ny_} inputs and {nu_} outputs, but P has only "
            f"{Pss.noutputs} outputs and {Pss.ninputs} inputs: Delta feeds {nu_} "
            f"inputs of P from {ny_} of its outputs, so it cannot be larger than P.")
    if nu_ == Pss.ninputs or ny_ == Pss.noutputs:
        raise ValueError(
            f"Parameter Delta ({ny_} inputs, {nu_} outputs) would close every "
            f"{'input' if nu_ == Pss.ninputs else 'output'} of P ({Pss.ninputs} "
            f"inputs, {Pss.noutputs} outputs), leaving a system that "
            "control.StateSpace cannot represent; keep at least one input and one "
            "output open (e.g. a performance channel), or evaluate P at a "
            "frequency and close the constant matrix.")

    in_labels = list(Pss.input_labels)
    out_labels = list(Pss.output_labels)
    m, p = Pss.ninputs, Pss.noutputs
    if upper:
        # Move the first channels to the end; then both cases are a lower LFT.
        icols = list(range(nu_, m)) + list(range(nu_))
        orows = list(range(ny_, p)) + list(range(ny_))
        Pss = control.StateSpace(Pss.A, Pss.B[:, icols], Pss.C[orows],
                                 Pss.D[np.ix_(orows, icols)])
        in_labels = [in_labels[k] for k in icols]
        out_labels = [out_labels[k] for k in orows]
    closed = lower_lft(Pss, Dss, ny_, nu_, kname="Delta",
                       where=f"lft: I - P{'11' if upper else '22'} Delta")
    states = unique_labels(list(Pss.state_labels)
                           + [f"Delta_{s}" for s in Dss.state_labels])
    return control.ss(closed.A, closed.B, closed.C, closed.D,
                      inputs=in_labels[:m - nu_], outputs=out_labels[:p - ny_],
                      states=states if closed.nstates else None,
                      name="lft_upper" if upper else "lft_lower")


# ---------------------------------------------------------------------------
# multiplicative and additive uncertainty
# ---------------------------------------------------------------------------

def _weight(weight, size: int, what: str) -> control.StateSpace:
    """The weight as a size-by-size system: a scalar or SISO system on every channel."""
    if isinstance(weight, bool):
        raise TypeError(f"Parameter weight should be a number, a matrix or a system, "
                        f"but got {describe(weight)}.")
    W = as_statespace(weight, "weight")
    # the one stability test and sentence (designs' weights say the same)
    check_stable_weight(W, "Parameter weight")
    if (W.ninputs, W.noutputs) == (1, 1) and size > 1:
        W = daug(*[W] * size)
    if (W.ninputs, W.noutputs) != (size, size):
        raise ValueError(
            f"Parameter weight has {W.ninputs} inputs and {W.noutputs} outputs, but "
            f"G has {size} {what}: the weight must be a scalar or a SISO system "
            f"(the same weight on every channel), or {size}-by-{size}.")
    return W


def _build(A, B, C, D, G, W, n_in, n_out, name):
    """The generalised plant with the perturbation channel first: inputs
    ``pertin`` (``n_in`` of them) then G's, outputs ``pertout`` (``n_out``)
    then G's, states G's then the weight's."""
    states = list(G.state_labels) + [f"W_{s}" for s in W.state_labels]
    return control.ss(
        A, B, C, D,
        inputs=unique_labels(indexed_labels("pertin", n_in) + list(G.input_labels)),
        outputs=unique_labels(indexed_labels("pertout", n_out) + list(G.output_labels)),
        states=unique_labels(states) if states else None, name=name)


def input_multiplicative(G, weight) -> control.StateSpace:
    """Generalised plant of a multiplicative input uncertainty ``G (I + Delta W)``.

    The perturbation enters where the control signal enters the process and
    its size is measured on the control signal::

        inputs  [pertin; u]      outputs [pertout = W u;  G (u + pertin)]

    so that ``lft(Pu, Delta) = G (I + Delta W)``: with a constant
    ``W = w`` and a diagonal ``Delta``, actuator ``i`` has the gain
    ``1 + w delta_i``, ``|delta_i| <= 1``. This is the input uncertainty of
    thesis 4.2.1 (Figure 15) and of every design with "uncertainty on the
    input": in Appendix B the weight ``W_u = 0.1`` on ``u`` is this ``W``
    (10 %), with ``pertin`` added to the process input
    (``input_to_Process = '[u + Wf + pertin]'``).

    Parameters
    ----------
    G : StateSpace or TransferFunction
        The nominal plant, ``p`` outputs and ``m`` inputs.
    weight : float, array_like or system
        ``W``: a scalar or SISO system (the same weight on every input), or an
        ``m``-by-``m`` matrix or system. It must be stable
        (:func:`~fourdof_edu._validate.unstable_poles`), as a design's weights.

    Returns
    -------
    control.StateSpace
        Inputs ``pertin`` (``m`` channels, named ``pertin`` or ``pertin[i]``)
        then ``G``'s inputs; outputs ``pertout`` (``m`` channels) then
        ``G``'s outputs. States: ``G``'s, then ``W``'s.

    Examples
    --------
    >>> import control
    >>> G = control.ss([[-1.0]], [[2.0]], [[1.0]], [[0.0]], inputs=['u'], outputs=['y'])
    >>> Pu = input_multiplicative(G, 0.1)
    >>> Pu.input_labels, Pu.output_labels
    (['pertin', 'u'], ['pertout', 'y'])
    >>> Pu.D
    array([[0. , 0.1],
           [0. , 0. ]])
    """
    G = as_statespace(G, "G", allow_static=False)
    m = G.ninputs
    W = _weight(weight, m, "inputs")
    n, nw, p = G.nstates, W.nstates, G.noutputs
    A = np.block([[G.A, np.zeros((n, nw))], [np.zeros((nw, n)), W.A]])
    B = np.block([[G.B, G.B], [np.zeros((nw, m)), W.B]])
    C = np.block([[np.zeros((m, n)), W.C], [G.C, np.zeros((p, nw))]])
    D = np.block([[np.zeros((m, m)), W.D], [G.D, G.D]])
    return _build(A, B, C, D, G, W, m, m, "input_multiplicative")


def output_multiplicative(G, weight) -> control.StateSpace:
    """Generalised plant of a multiplicative output uncertainty ``(I + W Delta) G``.

    The perturbation acts on the plant's output::

        inputs  [pertin; u]      outputs [pertout = G u;  G u + W pertin]

    so that ``lft(Pu, Delta) = (I + W Delta) G``. The sensor gain uncertainty
    of thesis 6.2.3 is this with a constant diagonal weight
    ``W = diag(w_1, ..., w_p)`` (there ``w_i = 0.1``, 10 %) and a diagonal
    ``Delta = diag(delta_1, ..., delta_p)``, ``|delta_i| <= 1``: output ``i``
    is ``(1 + w_i delta_i)`` times the nominal one. (A diagonal ``W`` commutes
    with a diagonal ``Delta``, so then ``(I + W Delta) = (I + Delta W)``.)
    The model perturbs the output as every user of ``G`` sees it; when only
    the measurement is uncertain but the control error uses the true output,
    route ``pertout``/``pertin`` in the measurement path only (e.g. with
    :func:`fourdof_edu.interconnect.sysic`).

    Parameters
    ----------
    G : StateSpace or TransferFunction
        The nominal plant, ``p`` outputs and ``m`` inputs.
    weight : float, array_like or system
        ``W``: a scalar or SISO system (the same on every output), or a
        ``p``-by-``p`` matrix or system. It must be stable, as a design's
        weights.

    Returns
    -------
    control.StateSpace
        Inputs ``pertin`` (``p`` channels) then ``G``'s inputs; outputs
        ``pertout`` (``p`` channels) then ``G``'s outputs. States: ``G``'s,
        then ``W``'s.

    Examples
    --------
    >>> import control
    >>> G = control.ss([[-1.0]], [[1.0]], [[3.0]], [[0.0]])
    >>> Gp = lft(output_multiplicative(G, 0.1), -1.0)
    >>> round(complex(Gp(0)).real, 12)
    2.7
    """
    G = as_statespace(G, "G", allow_static=False)
    p = G.noutputs
    W = _weight(weight, p, "outputs")
    n, nw, m = G.nstates, W.nstates, G.ninputs
    A = np.block([[G.A, np.zeros((n, nw))], [np.zeros((nw, n)), W.A]])
    B = np.block([[np.zeros((n, p)), G.B], [W.B, np.zeros((nw, m))]])
    C = np.block([[G.C, np.zeros((p, nw))], [G.C, W.C]])
    D = np.block([[np.zeros((p, p)), G.D], [W.D, G.D]])
    return _build(A, B, C, D, G, W, p, p, "output_multiplicative")


def additive(G, weight) -> control.StateSpace:
    """Generalised plant of an additive uncertainty ``G + Delta W`` (thesis 4.2.1).

    ::

        inputs  [pertin; u]      outputs [pertout = W u;  G u + pertin]

    so that ``lft(Pu, Delta) = G + Delta W`` (thesis Figure 14, with the
    weight measuring the size of the error on the input side).

    Parameters
    ----------
    G : StateSpace or TransferFunction
        The nominal plant, ``p`` outputs and ``m`` inputs.
    weight : float, array_like or system
        ``W``: a scalar or SISO system (on every input), or ``m``-by-``m``;
        stable, as a design's weights.

    Returns
    -------
    control.StateSpace
        Inputs ``pertin`` (``p`` channels) then ``G``'s inputs; outputs
        ``pertout`` (``m`` channels) then ``G``'s outputs; ``Delta`` is
        ``p``-by-``m``.

    Examples
    --------
    >>> import control
    >>> G = control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    >>> round(complex(lft(additive(G, 0.5), 0.2)(0)).real, 12)
    1.1
    """
    G = as_statespace(G, "G", allow_static=False)
    m, p = G.ninputs, G.noutputs
    W = _weight(weight, m, "inputs")
    n, nw = G.nstates, W.nstates
    A = np.block([[G.A, np.zeros((n, nw))], [np.zeros((nw, n)), W.A]])
    B = np.block([[np.zeros((n, p)), G.B], [np.zeros((nw, p)), W.B]])
    C = np.block([[np.zeros((m, n)), W.C], [G.C, np.zeros((p, nw))]])
    D = np.block([[np.zeros((m, p)), W.D], [np.eye(p), G.D]])
    return _build(A, B, C, D, G, W, p, m, "additive")
