"""The plants of the thesis: the Tyler-Morari article plant (chapter 5).

The rotary inverted pendulum of chapter 6 (``PendulumParameters``,
``pendulum_linear``, ``pendulum_rhs``) lives here too, with the analytic
Jacobian of its nonlinear model (``pendulum_jacobian``), the plant object
for the simulator (``pendulum_nonlinear``) and its numerator-denominator
uncertainty model of thesis 6.3 (``numerator_denominator``, with its block
structure ``numerator_denominator_blk``). Its parameters are read from
``data/pendulum.json``; ``data/README.md`` says where they come from.
"""
from __future__ import annotations

import functools
import json
import math
import os
import pathlib
from dataclasses import dataclass

import control
import numpy as np

from ._validate import as_positive_float, describe
from .simulate import NonlinearPlant

__all__ = ["tyler_morari", "PendulumParameters", "pendulum_linear",
           "pendulum_rhs", "pendulum_jacobian", "pendulum_nonlinear",
           "numerator_denominator", "numerator_denominator_blk"]


def tyler_morari() -> control.StateSpace:
    """The two-input, two-output process of the article example (thesis 5.1).

    The first-order model that the thesis quotes from Tyler and Morari
    (reference [8] of the thesis), with no direct feedthrough:
    ``x' = A x + B u``, ``y = C x``. Both eigenvalues of ``A`` are real and
    stable (about -0.269 and -0.415 rad/s), so the process bandwidth is a
    few tenths of a rad/s. The thesis notes (5.2) that the authors' own code
    used a different state-space description that it does not print; this
    is the one it does print, and the one the course uses for both setups.

    Returns
    -------
    control.StateSpace
        Two states, inputs ``u[0], u[1]``, outputs ``y[0], y[1]``.

    Examples
    --------
    >>> G = tyler_morari()
    >>> G.nstates, G.ninputs, G.noutputs
    (2, 2, 2)
    >>> bool(all(G.poles().real < 0))
    True
    """
    A = np.array([[-0.1536, 0.1914],
                  [-0.1583, -0.5311]])
    B = np.array([[-0.2290, 0.1701],
                  [-0.1719, -0.0166]])
    C = np.array([[0.1301, -0.0210],
                  [0.2538, -0.1714]])
    D = np.zeros((2, 2))
    return control.ss(A, B, C, D, inputs=["u[0]", "u[1]"],
                      outputs=["y[0]", "y[1]"], name="tyler_morari")


def signal_units(plant: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Units of the inputs and outputs of a process of the course.

    Parameters
    ----------
    plant : {'tyler_morari', 'pendulum', 'pendulum-nd'}
        The names used by the design files (``fourdof_edu.designs``).

    Returns
    -------
    (tuple of str, tuple of str)
        One unit per input and per output; ``'1'`` is dimensionless. The
        article model (thesis 5.1) has no physical units. The pendulum
        (thesis 6.1) is driven by the pivot acceleration in m/s^2 and
        measures the pendulum and arm angles in rad (``pendulum-nd`` is the
        same process with an uncertainty channel).

    Examples
    --------
    >>> signal_units('pendulum')
    (('m/s^2',), ('rad', 'rad'))
    """
    units = {"tyler_morari": (("1", "1"), ("1", "1")),
             "pendulum": (("m/s^2",), ("rad", "rad"))}
    key = "pendulum" if plant == "pendulum-nd" else plant
    if key not in units:
        raise ValueError(f"Parameter plant should be 'tyler_morari', 'pendulum' "
                         f"or 'pendulum-nd', but got {plant!r}.")
    return units[key]


# ---------------------------------------------------------------------------
# The rotary inverted pendulum of chapter 6
# ---------------------------------------------------------------------------

from ._data import data_path as _data_path  # noqa: E402
#: The default parameters: ``data/pendulum.json`` at the repository root,
#: next to the package (the package is installed editable, ``pip install -e .``).
_DATA_FILE = _data_path("pendulum.json")
_SCHEMA = "fourdof_edu.pendulum/1"

# name -> (unit, what it is); the order is the order of the dataclass fields.
_PARAMETERS = {
    "m": ("kg", "mass of the pendulum"),
    "J_p": ("kg m^2", "moment of inertia of the pendulum about the pivot"),
    "l_p": ("m", "distance from the pivot to the pendulum's centre of mass"),
    "l_a": ("m", "length of the arm, motor axis to pivot"),
    "g": ("m/s^2", "acceleration of gravity"),
}


@dataclass(frozen=True)
class PendulumParameters:
    """Physical parameters of the rotary pendulum (thesis 6.1).

    The model of thesis 6.1 is a rigid pendulum rotating about a pivot at
    the tip of a horizontal arm; the input ``u`` is the pivot's
    acceleration (m/s^2)::

        theta'' = (m g l_p / J_p) sin(theta) + (m l_p / J_p) u cos(theta)
        phi''   = u / l_a

    The defaults (:meth:`from_json` without a path) are the pendulum module
    of the Quanser QUBE-Servo 2, read from ``data/pendulum.json``. From its
    user manual come the pendulum link mass ``m = 0.024 kg``, the link
    length ``L = 0.129 m`` and the arm length ``l_a = 0.085 m``. The link is
    taken as a uniform rod pivoted at one end, so ``J_p`` (about the pivot)
    and ``l_p`` (pivot to centre of mass) are derived, not measured:
    ``J_p = m L^2 / 3 = 1.33128e-4 kg m^2`` and ``l_p = L / 2 = 0.0645 m``.
    Then ``b_u = m l_p / J_p = 3 / (2 L) = 11.63 1/m`` and
    ``a_g = g b_u = 114.07 1/s^2``: an unstable pole at
    ``+sqrt(a_g) = 10.68 rad/s``. ``data/README.md`` gives the reasoning.

    Parameters
    ----------
    m : float
        Mass of the pendulum, kg.
    J_p : float
        Moment of inertia of the pendulum about the pivot, kg m^2. It cannot
        be smaller than ``m l_p^2`` (parallel-axis theorem); a point mass at
        distance ``l_p`` has exactly ``m l_p^2``.
    l_p : float
        Distance from the pivot to the centre of mass, m.
    l_a : float
        Length of the arm (motor axis to pivot), m.
    g : float, optional
        Acceleration of gravity, m/s^2 (default 9.81).
    source : str, optional
        Where the numbers come from.

    Raises
    ------
    TypeError, ValueError
        If a parameter is not a finite positive number, if ``J_p < m l_p^2``,
        or if ``source`` is not a string.

    Examples
    --------
    >>> p = PendulumParameters.from_json()
    >>> p.m, p.l_a
    (0.024, 0.085)
    >>> round(p.a_g, 2), round(p.b_u, 3)
    (114.07, 11.628)

    A point mass at the end of a massless rod (closer to the thesis' own
    pendulum, which carries a small weight at its end) has ``b_u = 1/l_p``:

    >>> q = PendulumParameters(m=0.024, J_p=0.024 * 0.129**2, l_p=0.129, l_a=0.085)
    >>> round(q.b_u * q.l_p, 12)
    1.0
    """

    m: float
    J_p: float
    l_p: float
    l_a: float
    g: float = 9.81
    source: str = "user-supplied values"

    def __post_init__(self):
        for name, (unit, what) in _PARAMETERS.items():
            value = getattr(self, name)
            if isinstance(value, bool):
                raise TypeError(f"Parameter {name} ({what}, in {unit}) should be "
                                f"a real number, but got {describe(value)}.")
            object.__setattr__(self, name,
                               as_positive_float(value, f"{name} ({what}, in {unit})"))
        if not isinstance(self.source, str):
            raise TypeError("Parameter source should be a string saying where the "
                            f"numbers come from, but got {describe(self.source)}.")
        # A body's inertia about the pivot is its inertia about the centre of
        # mass (>= 0) plus m l_p^2; anything smaller is not a physical body.
        # The slack allows for rounding in a point-mass J_p = m l_p^2.
        if self.J_p < self.m * self.l_p ** 2 * (1 - 1e-9):
            raise ValueError(
                f"Parameter J_p = {self.J_p!r} kg m^2 is smaller than m l_p^2 = "
                f"{self.m * self.l_p ** 2!r} kg m^2, which no body of mass m = "
                f"{self.m!r} kg with its centre of mass at l_p = {self.l_p!r} m "
                "can have (parallel-axis theorem: J_p = J_cm + m l_p^2). J_p is "
                "the moment of inertia about the pivot, not about the centre of "
                "mass; e.g. a uniform rod of length L has J_p = m L^2/3, l_p = L/2.")

    @property
    def a_g(self) -> float:
        """``m g l_p / J_p`` in 1/s^2: the gravity term; ``sqrt(a_g)`` is the unstable pole."""
        return self.m * self.g * self.l_p / self.J_p

    @property
    def b_u(self) -> float:
        """``m l_p / J_p`` in 1/m: the gain from pivot acceleration to angular acceleration."""
        return self.m * self.l_p / self.J_p

    @classmethod
    def from_json(cls, path=None) -> "PendulumParameters":
        """Read parameters from a JSON file (default: ``data/pendulum.json``).

        Parameters
        ----------
        path : str or os.PathLike, optional
            A file in the layout of ``data/pendulum.json``: a ``"schema"``
            entry ``"fourdof_edu.pendulum/1"``, a ``"source"`` string and a
            ``"parameters"`` object with the entries ``m, J_p, l_p, l_a, g``,
            each ``{"value": number, "unit": text}`` in the units kg,
            kg m^2, m, m, m/s^2. Other top-level entries (derivations,
            notes) are ignored. Default: the repository's
            ``data/pendulum.json``.

        Returns
        -------
        PendulumParameters

        Raises
        ------
        FileNotFoundError
            If the file does not exist.
        ValueError
            If the file is not valid JSON, lacks an entry, has an unknown
            parameter or a wrong unit, or holds invalid values.

        Examples
        --------
        >>> p = PendulumParameters.from_json()
        >>> p.J_p, p.l_p
        (0.000133128, 0.0645)
        >>> p.source.startswith("Quanser Inc., QUBE-Servo 2 User Manual")
        True
        """
        if path is None:
            path = _DATA_FILE
            if not path.is_file():
                raise FileNotFoundError(
                    f"The default pendulum parameters are read from {path}, which "
                    "does not exist. fourdof_edu finds data/ at the root of the "
                    "repository, next to the package: work in a clone installed with "
                    "'pip install -e .', pass path= to PendulumParameters.from_json, "
                    "or build PendulumParameters(m=..., J_p=..., l_p=..., l_a=...) "
                    "directly.")
        elif isinstance(path, (str, os.PathLike)):
            path = pathlib.Path(path)
            if not path.is_file():
                raise FileNotFoundError(
                    f"Parameter path: there is no file {str(path)!r}; give the path "
                    "of a JSON file laid out like data/pendulum.json, or path=None "
                    "for the default parameters.")
        else:
            raise TypeError("Parameter path should be a file path (str or "
                            f"pathlib.Path) or None, but got {describe(path)}.")
        try:
            content = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as err:
            raise ValueError(f"{path} is not valid JSON: {err}.") from None
        return cls._from_content(content, path)

    @classmethod
    def _from_content(cls, content, path) -> "PendulumParameters":
        where = str(path)
        if not isinstance(content, dict):
            raise ValueError(f"{where}: the file should hold a JSON object with "
                             "'schema', 'source' and 'parameters', but holds "
                             f"{describe(content)}.")
        if content.get("schema") != _SCHEMA:
            raise ValueError(
                f"{where}: 'schema' is {content.get('schema')!r} but should be "
                f"{_SCHEMA!r}; is this a pendulum parameter file (see "
                "data/pendulum.json for the layout)?")
        source = content.get("source", f"read from {where}")
        if not isinstance(source, str):
            raise ValueError(f"{where}: 'source' should be a string (a citation), "
                             f"but is {describe(source)}.")
        params = content.get("parameters")
        if not isinstance(params, dict):
            raise ValueError(f"{where}: 'parameters' should be a JSON object with "
                             f"the entries {', '.join(_PARAMETERS)}, but is "
                             f"{describe(params)}.")
        missing = [k for k in _PARAMETERS if k not in params]
        unknown = [k for k in params if k not in _PARAMETERS]
        if missing or unknown:
            parts = []
            if missing:
                parts.append(f"lacks {', '.join(missing)}")
            if unknown:
                parts.append(f"has unknown entries {', '.join(map(repr, unknown))}")
            raise ValueError(f"{where}: 'parameters' {' and '.join(parts)}; it needs "
                             f"exactly {', '.join(_PARAMETERS)}.")
        values = {}
        for name, (unit, what) in _PARAMETERS.items():
            entry = params[name]
            if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
                raise ValueError(f"{where}: parameter {name} should be an object "
                                 f'{{"value": ..., "unit": "{unit}"}}, but is '
                                 f"{describe(entry)}.")
            if entry["unit"] != unit:
                raise ValueError(f"{where}: parameter {name} ({what}) is given in "
                                 f"{entry['unit']!r} but must be in {unit!r}; convert "
                                 "the value.")
            values[name] = entry["value"]
        try:
            return cls(**values, source=source)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{where}: {err}") from None

    def to_json(self, path) -> pathlib.Path:
        """Write the parameters to a JSON file that :meth:`from_json` reads back.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (overwritten if it exists).

        Returns
        -------
        pathlib.Path
            The path written.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> p = PendulumParameters(m=0.1, J_p=0.004, l_p=0.2, l_a=0.3)
        >>> with tempfile.TemporaryDirectory() as d:
        ...     q = PendulumParameters.from_json(p.to_json(pathlib.Path(d) / "p.json"))
        >>> q == p
        True
        """
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError("Parameter path should be a file path (str or "
                            f"pathlib.Path), but got {describe(path)}.")
        path = pathlib.Path(path)
        content = {
            "schema": _SCHEMA,
            "source": self.source,
            "parameters": {name: {"value": getattr(self, name), "unit": unit}
                           for name, (unit, _) in _PARAMETERS.items()},
        }
        path.write_text(json.dumps(content, indent=2) + "\n", encoding="utf-8")
        return path


@functools.lru_cache(maxsize=4)
def _read_default(path: str, mtime_ns: int) -> PendulumParameters:
    # Keyed on the file and its modification time: read once per session,
    # and again if someone edits data/pendulum.json meanwhile.
    return PendulumParameters.from_json()


def _parameters(p) -> PendulumParameters:
    """``p`` itself, or the defaults of data/pendulum.json for ``None``."""
    if p is None:
        try:
            mtime = _DATA_FILE.stat().st_mtime_ns
        except OSError:
            mtime = -1          # from_json then raises its clear error
        return _read_default(str(_DATA_FILE), mtime)
    if not isinstance(p, PendulumParameters):
        raise TypeError("Parameter p should be a PendulumParameters or None (the "
                        f"defaults of data/pendulum.json), but got {describe(p)}.")
    return p


def _state_and_input(t, x, u):
    """Check ``t``, ``x`` (4 states) and ``u`` (one input); return floats."""
    # the solvers call this with float arrays of the right shapes, 1e5 times
    # a run: accept those at once, finite entries checked one by one (all
    # the checks below would pass)
    if (type(x) is np.ndarray and type(u) is np.ndarray and isinstance(t, float)
            and x.dtype == np.float64 and u.dtype == np.float64
            and x.shape == (4,) and u.shape in ((), (1,))):
        ub = float(u.reshape(()))
        if math.isfinite(ub) and all(map(math.isfinite, x.tolist())):
            return x, ub
    t_arr = np.asarray(t)
    if t_arr.shape != () or t_arr.dtype.kind not in "iuf":
        raise TypeError(f"Parameter t should be a real number (the time, s), but "
                        f"got {describe(t)}.")
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("Parameter x should be the state [theta, theta_dot, phi, "
                        f"phi_dot] (4 real numbers), but got {describe(x)}.") from None
    if x.shape != (4,):
        raise ValueError(f"Parameter x has shape {x.shape} but should be (4,): the "
                         "state [theta, theta_dot, phi, phi_dot].")
    try:
        u = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("Parameter u should be the pivot acceleration (one real "
                        f"number, m/s^2), but got {describe(u)}.") from None
    if u.shape not in ((), (1,)):
        raise ValueError(f"Parameter u has shape {u.shape} but should be a scalar "
                         "or have shape (1,): the pendulum has one input, the pivot "
                         "acceleration in m/s^2.")
    if not (np.all(np.isfinite(x)) and np.isfinite(u).all()):
        raise ValueError(f"The state x = {x.tolist()} or the input u = {u.tolist()} "
                         "holds NaN or infinite entries; the simulation has probably "
                         "diverged.")
    return x, float(u.reshape(()))


def pendulum_linear(p=None) -> control.StateSpace:
    """The pendulum linearised about the upright position (thesis 6.1).

    With ``x = [theta, theta_dot, phi, phi_dot]``, ``a_g = m g l_p / J_p``
    and ``b_u = m l_p / J_p``::

        x' = [[0, 1, 0, 0],          [[0],
              [a_g, 0, 0, 0],         [b_u],
              [0, 0, 0, 1],   x   +   [0],      u,     y = [theta, phi]
              [0, 0, 0, 0]]           [1/l_a]]

    The pendulum has poles ``+-sqrt(a_g)`` (one unstable) and the arm is a
    double integrator; ``theta/u = b_u/(s^2 - a_g)`` (thesis 6.3) and
    ``phi/u = 1/(l_a s^2)``.

    Parameters
    ----------
    p : PendulumParameters, optional
        Default: ``PendulumParameters.from_json()``.

    Returns
    -------
    control.StateSpace
        4 states ``theta, theta_dot, phi, phi_dot``, input ``'u'`` (m/s^2),
        outputs ``'theta', 'phi'`` (rad), no feedthrough.

    Examples
    --------
    >>> G = pendulum_linear()
    >>> G.input_labels, G.output_labels
    (['u'], ['theta', 'phi'])
    >>> round(float(max(G.poles().real)), 3)
    10.68
    """
    p = _parameters(p)
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [p.a_g, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0], [p.b_u], [0.0], [1.0 / p.l_a]])
    C = np.array([[1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0]])
    D = np.zeros((2, 1))
    return control.ss(A, B, C, D, inputs=["u"], outputs=["theta", "phi"],
                      states=["theta", "theta_dot", "phi", "phi_dot"],
                      name="pendulum")


def pendulum_rhs(t, x, u, p=None) -> np.ndarray:
    """Right-hand side of the nonlinear pendulum model (thesis 6.1).

    ``dx/dt`` for ``x = [theta, theta_dot, phi, phi_dot]``::

        theta'' = a_g sin(theta) + b_u u cos(theta),   phi'' = u / l_a

    with ``a_g = m g l_p / J_p`` and ``b_u = m l_p / J_p``; ``theta = 0`` is
    upright. Time-invariant: ``t`` is accepted (for ODE solvers) and unused.

    Parameters
    ----------
    t : float
        Time, s (unused).
    x : array_like, shape (4,)
        The state.
    u : float or array_like, shape (1,)
        The pivot acceleration, m/s^2.
    p : PendulumParameters, optional
        Default: ``PendulumParameters.from_json()`` (read once and cached).

    Returns
    -------
    numpy.ndarray, shape (4,)

    Examples
    --------
    Hanging straight down (``theta = pi``) is an equilibrium; upright with no
    input the pendulum starts to fall only when tilted:

    >>> np.allclose(pendulum_rhs(0.0, [np.pi, 0, 0, 0], 0.0), 0)
    True
    >>> pendulum_rhs(0.0, [0, 0, 0, 0], [1.0])[[1, 3]].round(3)
    array([11.628, 11.765])
    """
    p = _parameters(p)
    x, u = _state_and_input(t, x, u)
    theta, theta_dot, _, phi_dot = x
    return np.array([theta_dot,
                     p.a_g * np.sin(theta) + p.b_u * u * np.cos(theta),
                     phi_dot,
                     u / p.l_a])


def pendulum_jacobian(t, x, u, p=None) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians ``(df/dx, df/du)`` of :func:`pendulum_rhs`.

    Only the second row depends on the state::

        d theta''/d theta = a_g cos(theta) - b_u u sin(theta)
        d theta''/d u     = b_u cos(theta),    d phi''/d u = 1/l_a

    At the origin they are the ``A`` and ``B`` of :func:`pendulum_linear`.

    Parameters
    ----------
    t, x, u, p
        As for :func:`pendulum_rhs`.

    Returns
    -------
    dfdx : numpy.ndarray, shape (4, 4)
    dfdu : numpy.ndarray, shape (4, 1)

    Examples
    --------
    >>> A, B = pendulum_jacobian(0.0, np.zeros(4), 0.0)
    >>> G = pendulum_linear()
    >>> bool(np.array_equal(A, G.A) and np.array_equal(B, G.B))
    True
    """
    p = _parameters(p)
    x, u = _state_and_input(t, x, u)
    theta = x[0]
    dfdx = np.zeros((4, 4))
    dfdx[0, 1] = 1.0
    dfdx[1, 0] = p.a_g * np.cos(theta) - p.b_u * u * np.sin(theta)
    dfdx[2, 3] = 1.0
    dfdu = np.zeros((4, 1))
    dfdu[1, 0] = p.b_u * np.cos(theta)
    dfdu[3, 0] = 1.0 / p.l_a
    return dfdx, dfdu


def pendulum_nonlinear(p=None):
    """The nonlinear pendulum as a plant for :mod:`fourdof_edu.simulate`.

    Parameters
    ----------
    p : PendulumParameters, optional
        Default: ``PendulumParameters.from_json()``. The parameters are
        bound once, when the plant is built.

    Returns
    -------
    fourdof_edu.simulate.NonlinearPlant
        ``rhs(t, x, u)`` is :func:`pendulum_rhs`, ``output(x)`` returns
        ``[theta, phi]`` (both angles are measured), ``jacobian(t, x, u)`` is
        :func:`pendulum_jacobian`; 4 states, 1 input, 2 outputs, name
        ``'pendulum'``.

    Examples
    --------
    >>> plant = pendulum_nonlinear()
    >>> plant.n_states, plant.n_u, plant.n_y, plant.name
    (4, 1, 2, 'pendulum')
    >>> plant.output(np.array([0.1, 2.0, 0.3, 4.0]))
    array([0.1, 0.3])
    """
    p = _parameters(p)

    def rhs(t, x, u):
        return pendulum_rhs(t, x, u, p)

    def output(x):
        x = np.asarray(x, dtype=float)
        if x.shape != (4,):
            raise ValueError(f"Parameter x has shape {x.shape} but should be (4,): "
                             "the state [theta, theta_dot, phi, phi_dot].")
        return x[[0, 2]].copy()

    def jacobian(t, x, u):
        return pendulum_jacobian(t, x, u, p)

    return NonlinearPlant(rhs=rhs, output=output, n_states=4, n_u=1, n_y=2,
                          jacobian=jacobian, name="pendulum")


# ---------------------------------------------------------------------------
# numerator-denominator uncertainty of the pendulum (thesis 6.3)
# ---------------------------------------------------------------------------

def numerator_denominator(p=None, relative=0.3) -> control.StateSpace:
    """The pendulum with ``b_u = m l_p / J_p`` uncertain in numerator and denominator.

    Thesis 6.3: the pendulum angle is ``theta = b_u / (s^2 - a_g) u`` with
    ``b_u = m l_p / J_p`` and ``a_g = m g l_p / J_p = g b_u``, and the
    combined parameter is perturbed to ``b' = b_u (1 + relative * delta)``,
    ``|delta| <= 1``, in *both* places::

        theta = b' / (s^2 - g b') u.

    One scalar is enough. Multiplying out, ``s^2 theta = b' (u + g theta)``:
    the uncertain parameter multiplies a single signal, ``u + g theta``. That
    is the role of the block ``g`` of thesis Figure 33: it feeds ``g theta``
    back to the input of the uncertain gain so that numerator and
    denominator see the same perturbation. So the uncertainty channel is
    1-by-1 (no repeated scalar)::

        pertout = relative * b_u * (u + g theta)
        theta'' = a_g theta + b_u u + pertin,      pertin = delta * pertout
        phi''   = u / l_a                           (the arm is not perturbed)

    and :func:`fourdof_edu.uncertainty.lft` ``(Pu, delta)`` is the pendulum with ``b'``. ``delta`` is physically
    real (:func:`numerator_denominator_blk` gives the block structure).

    Parameters
    ----------
    p : PendulumParameters, optional
        Default: ``PendulumParameters.from_json()``.
    relative : float, optional
        Relative size of the perturbation of ``b_u``; the thesis uses 0.3
        (30 %). Must lie in (0, 1) so that ``b'`` stays positive.

    Returns
    -------
    control.StateSpace
        Inputs ``'pertin', 'u'``; outputs ``'pertout', 'theta', 'phi'``;
        states ``theta, theta_dot, phi, phi_dot`` as in
        :func:`pendulum_linear` (with ``delta = 0`` it is
        that system exactly).

    Examples
    --------
    >>> Pu = numerator_denominator()
    >>> Pu.input_labels, Pu.output_labels
    (['pertin', 'u'], ['pertout', 'theta', 'phi'])
    >>> from fourdof_edu.uncertainty import lft
    >>> G = lft(Pu, 1.0)                  # b' = 1.3 b_u
    >>> pp = PendulumParameters.from_json()
    >>> bool(abs(max(G.poles().real) - (1.3 * pp.a_g) ** 0.5) < 1e-9)
    True
    """
    p = _parameters(p)
    if isinstance(relative, bool):
        raise TypeError(f"Parameter relative should be a number in (0, 1), but got "
                        f"{describe(relative)}.")
    relative = as_positive_float(relative, "relative")
    if relative >= 1:
        raise ValueError(
            f"Parameter relative is {relative!r} but should be below 1: with "
            "delta = -1 the parameter m l_p / J_p would become "
            f"{1 - relative:g} times its nominal value, i.e. zero or negative, "
            "which no pendulum has.")
    G = pendulum_linear(p)
    w = relative * p.b_u
    B = np.hstack([[[0.0], [1.0], [0.0], [0.0]], G.B])
    C = np.vstack([[[w * p.g, 0.0, 0.0, 0.0]], G.C])
    D = np.array([[0.0, w], [0.0, 0.0], [0.0, 0.0]])
    return control.ss(G.A, B, C, D, inputs=["pertin", "u"],
                      outputs=["pertout", "theta", "phi"],
                      states=list(G.state_labels), name="pendulum_nd")


def numerator_denominator_blk(real=False) -> np.ndarray:
    """Block structure of the uncertainty of :func:`numerator_denominator`.

    One scalar, since ``b_u`` enters the model through the single signal
    ``u + g theta`` (see :func:`numerator_denominator`): ``[[-1, 0]]`` for
    the real scalar the parameter really is, or ``[[1, 1]]`` for a complex
    one, which is what the thesis could use (mu-Tools at the time had no
    real blocks, thesis 4.5) and is more conservative. The convention is
    that of :func:`fourdof_edu.mu.mussv`; stack it with the performance
    block for robust performance, e.g. ``np.vstack([blk, [[4, 4]]])``.

    Parameters
    ----------
    real : bool, optional
        ``True`` for the real scalar, ``False`` (default, as in the thesis)
        for a complex 1-by-1 block.

    Returns
    -------
    numpy.ndarray of int, shape (1, 2)

    Examples
    --------
    >>> numerator_denominator_blk()
    array([[1, 1]])
    >>> numerator_denominator_blk(real=True)
    array([[-1,  0]])
    """
    if not isinstance(real, (bool, np.bool_)):
        raise TypeError(f"Parameter real should be True or False, but got "
                        f"{describe(real)}.")
    return np.array([[-1, 0]]) if real else np.array([[1, 1]])
