"""Tests of the rotary pendulum of thesis chapter 6 (fourdof_edu.plants).

References: central finite differences of the nonlinear right-hand side,
the closed-form transfer functions of thesis 6.1/6.3, the textbook formulas
for a uniform rod (J = m L^2/3, centre of mass at L/2), the raw numbers of
data/pendulum.json, and conservation of energy integrated by scipy.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fourdof_edu import plants
from fourdof_edu.plants import (PendulumParameters, pendulum_jacobian,
                                pendulum_linear, pendulum_nonlinear, pendulum_rhs)

DATA = pathlib.Path(__file__).resolve().parents[1] / "data" / "pendulum.json"


@pytest.fixture(scope="module")
def p():
    return PendulumParameters.from_json()


def other():
    """A pendulum far from the default, to catch parameters mixed up."""
    return PendulumParameters(m=0.3, J_p=0.05, l_p=0.35, l_a=0.21, g=9.7,
                              source="test")


def central_jacobian(f, x, h):
    """Central differences of f at x, column by column."""
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.column_stack(cols)


def response(sys, omega):
    """Frequency response, shape (p, m, N)."""
    return np.asarray(sys(1j * np.asarray(omega), squeeze=False))


# ---------------------------------------------------------------------------
# Parameters and data/pendulum.json
# ---------------------------------------------------------------------------

def test_defaults_are_the_numbers_of_the_data_file(p):
    raw = json.loads(DATA.read_text())
    for name in ("m", "J_p", "l_p", "l_a", "g"):
        assert getattr(p, name) == raw["parameters"][name]["value"]
    assert p.source == raw["source"]
    assert "QUBE-Servo 2" in p.source


def test_data_file_derivation_from_the_manual_values():
    # J_p and l_p must follow from the manual's mass and length for a
    # uniform rod pivoted at one end; m and l_a are the manual's numbers.
    raw = json.loads(DATA.read_text())
    manual = raw["manual_values"]
    m = manual["pendulum_link_mass"]["value"]
    L = manual["pendulum_link_length"]["value"]
    params = {k: v["value"] for k, v in raw["parameters"].items()}
    assert (m, L, manual["rotary_arm_length"]["value"]) == (0.024, 0.129, 0.085)
    assert params["m"] == m
    assert params["l_a"] == manual["rotary_arm_length"]["value"]
    assert params["J_p"] == pytest.approx(m * L ** 2 / 3, rel=1e-12)
    assert params["l_p"] == pytest.approx(L / 2, rel=1e-12)


def test_derived_quantities_match_the_uniform_rod_formulas(p):
    L = 2 * p.l_p
    assert p.b_u == pytest.approx(3 / (2 * L), rel=1e-12)
    assert p.a_g == pytest.approx(3 * p.g / (2 * L), rel=1e-12)
    assert p.a_g == pytest.approx(p.g * p.b_u, rel=1e-15)
    # the orders of magnitude claimed in data/README.md
    assert 113 < p.a_g < 115
    assert 10.6 < np.sqrt(p.a_g) < 10.8


def test_default_constructor_arguments():
    q = PendulumParameters(m=1, J_p=2, l_p=0.5, l_a=1)
    assert q.g == 9.81 and isinstance(q.m, float)
    assert q.a_g == pytest.approx(9.81 * 0.25)
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.m = 2.0


def test_json_round_trip(tmp_path, p):
    for q in (p, other()):
        path = q.to_json(tmp_path / "q.json")
        assert PendulumParameters.from_json(path) == q
        assert PendulumParameters.from_json(str(path)) == q


def test_from_json_rejects_bad_files(tmp_path):
    good = json.loads(DATA.read_text())

    def write(content, name="bad.json"):
        path = tmp_path / name
        path.write_text(content if isinstance(content, str) else json.dumps(content))
        return path

    with pytest.raises(ValueError, match="not valid JSON"):
        PendulumParameters.from_json(write("{'m': 1"))
    with pytest.raises(ValueError, match="JSON object"):
        PendulumParameters.from_json(write("[1, 2]"))
    bad = dict(good, schema="something/else")
    with pytest.raises(ValueError, match="schema"):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    del bad["parameters"]["J_p"]
    with pytest.raises(ValueError, match="lacks J_p"):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    bad["parameters"]["mass"] = {"value": 1.0, "unit": "kg"}
    with pytest.raises(ValueError, match="unknown entries 'mass'"):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    bad["parameters"]["l_p"]["unit"] = "cm"
    with pytest.raises(ValueError, match="l_p .* 'cm' but must be in 'm'"):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    bad["parameters"]["m"] = 0.024
    with pytest.raises(ValueError, match='parameter m should be an object'):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    bad["parameters"]["m"]["value"] = -0.024
    with pytest.raises(ValueError, match=r"bad.json: Parameter m .* > 0"):
        PendulumParameters.from_json(write(bad))
    bad = json.loads(json.dumps(good))
    bad["source"] = 12
    with pytest.raises(ValueError, match="'source' should be a string"):
        PendulumParameters.from_json(write(bad))
    with pytest.raises(FileNotFoundError, match="no file"):
        PendulumParameters.from_json(tmp_path / "missing.json")
    with pytest.raises(TypeError, match="path"):
        PendulumParameters.from_json(3)
    with pytest.raises(TypeError, match="path"):
        other().to_json(None)


def test_missing_default_file_says_what_to_do(tmp_path, monkeypatch):
    monkeypatch.setattr(plants, "_DATA_FILE", tmp_path / "data" / "pendulum.json")
    with pytest.raises(FileNotFoundError, match="pip install -e"):
        PendulumParameters.from_json()
    with pytest.raises(FileNotFoundError, match="repository"):
        pendulum_linear()


@pytest.mark.parametrize("name, value, error, message", [
    ("m", -1.0, ValueError, r"Parameter m \(mass .* > 0"),
    ("J_p", 0.0, ValueError, r"Parameter J_p .* > 0"),
    ("l_p", np.nan, ValueError, r"Parameter l_p .* finite"),
    ("l_a", np.inf, ValueError, r"Parameter l_a .* finite"),
    ("g", "9.81 m/s^2", TypeError, r"Parameter g .* real number"),
    ("m", True, TypeError, r"Parameter m .* real number"),
    ("source", 3, TypeError, r"Parameter source should be a string"),
])
def test_parameter_validation(name, value, error, message):
    kwargs = dict(m=0.024, J_p=1.33128e-4, l_p=0.0645, l_a=0.085)
    kwargs[name] = value
    with pytest.raises(error, match=message):
        PendulumParameters(**kwargs)


def test_inertia_below_the_parallel_axis_bound_is_rejected():
    # A point mass at l_p has J_p = m l_p^2 exactly: accepted.
    PendulumParameters(m=0.1, J_p=0.1 * 0.3 ** 2, l_p=0.3, l_a=0.1)
    with pytest.raises(ValueError, match="parallel-axis"):
        PendulumParameters(m=0.1, J_p=0.99 * 0.1 * 0.3 ** 2, l_p=0.3, l_a=0.1)


# ---------------------------------------------------------------------------
# The linear model
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("params", [None, other()])
def test_linearisation_is_the_central_difference_jacobian_at_the_origin(params):
    q = params or PendulumParameters.from_json()
    G = pendulum_linear(params)
    x0 = np.zeros(4)
    A_fd = central_jacobian(lambda x: pendulum_rhs(0.0, x, 0.0, params), x0, 1e-5)
    B_fd = central_jacobian(lambda u: pendulum_rhs(0.0, x0, u, params), [0.0], 1e-5)
    scale = max(1.0, q.a_g)
    np.testing.assert_allclose(G.A, A_fd, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(G.B, B_fd, rtol=0, atol=1e-7 * scale)
    np.testing.assert_array_equal(G.C, [[1, 0, 0, 0], [0, 0, 1, 0]])
    np.testing.assert_array_equal(G.D, np.zeros((2, 1)))
    assert G.input_labels == ["u"] and G.output_labels == ["theta", "phi"]
    assert G.isctime(strict=True)


@pytest.mark.parametrize("params", [None, other()])
def test_poles_are_plus_minus_sqrt_ag_and_a_double_integrator(params):
    q = params or PendulumParameters.from_json()
    poles = np.sort_complex(pendulum_linear(params).poles())
    expected = np.sort_complex(np.array([-np.sqrt(q.a_g), 0, 0, np.sqrt(q.a_g)],
                                        dtype=complex))
    np.testing.assert_allclose(poles, expected, rtol=0, atol=1e-9 * np.sqrt(q.a_g))


@pytest.mark.parametrize("params", [None, other()])
def test_transfer_functions_of_thesis_6_3(params):
    q = params or PendulumParameters.from_json()
    G = pendulum_linear(params)
    omega = np.logspace(-2, 3, 400)
    s = 1j * omega
    H = response(G, omega)
    np.testing.assert_allclose(H[0, 0], q.b_u / (s ** 2 - q.a_g), rtol=1e-12)
    np.testing.assert_allclose(H[1, 0], 1 / (q.l_a * s ** 2), rtol=1e-12)


# ---------------------------------------------------------------------------
# The nonlinear model
# ---------------------------------------------------------------------------

def test_rhs_closed_form_at_a_state(p):
    x = np.array([0.7, -1.3, 2.0, 0.4])
    u = 2.5
    f = pendulum_rhs(0.0, x, u)
    expected = [-1.3, p.a_g * np.sin(0.7) + p.b_u * u * np.cos(0.7), 0.4, u / p.l_a]
    np.testing.assert_allclose(f, expected, rtol=1e-15)
    np.testing.assert_array_equal(pendulum_rhs(1.0, x, [u]), f)
    np.testing.assert_array_equal(pendulum_rhs(np.float64(3), list(x), np.array(u)), f)


def test_analytic_jacobian_matches_finite_differences_at_random_states():
    rng = np.random.default_rng(20261213)
    for params in (None, other()):
        for _ in range(20):
            x = np.concatenate([rng.uniform(-np.pi, np.pi, 1), rng.normal(0, 3, 1),
                                rng.uniform(-np.pi, np.pi, 1), rng.normal(0, 3, 1)])
            u = rng.normal(0, 5)
            dfdx, dfdu = pendulum_jacobian(0.0, x, u, params)
            A_fd = central_jacobian(lambda z: pendulum_rhs(0.0, z, u, params), x, 1e-6)
            B_fd = central_jacobian(lambda v: pendulum_rhs(0.0, x, v, params), [u], 1e-6)
            assert dfdx.shape == (4, 4) and dfdu.shape == (4, 1)
            np.testing.assert_allclose(dfdx, A_fd, rtol=0, atol=1e-6)
            np.testing.assert_allclose(dfdu, B_fd, rtol=0, atol=1e-6)


def test_jacobian_at_the_origin_is_the_linear_model():
    for params in (None, other()):
        G = pendulum_linear(params)
        A, B = pendulum_jacobian(0.0, np.zeros(4), 0.0, params)
        np.testing.assert_array_equal(A, G.A)
        np.testing.assert_array_equal(B, G.B)


def _integrate(fun, x0, T):
    sol = solve_ivp(fun, (0.0, T), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.success
    return sol


@pytest.mark.parametrize("theta0", [0.3, 2.5])
def test_energy_is_conserved_without_input(p, theta0):
    # u = 0: theta'' = a_g sin(theta), so E = theta_dot^2/2 + a_g cos(theta)
    # is constant. From theta0 = 0.3 the pendulum falls and swings through
    # the hanging position, a large nonlinear motion.
    x0 = np.array([theta0, 0.5, 0.2, -0.7])
    T = 2.0
    sol = _integrate(lambda t, x: pendulum_rhs(t, x, 0.0), x0, T)
    t = np.linspace(0, T, 401)
    X = sol.sol(t)
    assert np.ptp(X[0]) > 1.0        # it really swung
    E = 0.5 * X[1] ** 2 + p.a_g * np.cos(X[0])
    np.testing.assert_allclose(E, E[0], rtol=0, atol=1e-8 * abs(p.a_g))
    # and the free arm turns at constant speed
    np.testing.assert_allclose(X[2], 0.2 - 0.7 * t, rtol=0, atol=1e-9)


def test_energy_with_a_constant_pivot_acceleration(p):
    # Constant u: the pivot's acceleration acts like a tilted gravity, and
    # E = theta_dot^2/2 + a_g cos(theta) - b_u u sin(theta) is conserved; the
    # arm angle is the parabola phi0 + phi_dot0 t + u t^2 / (2 l_a).
    u = 3.0
    x0 = np.array([0.1, 0.0, 0.0, 0.2])
    T = 1.5
    sol = _integrate(lambda t, x: pendulum_rhs(t, x, u), x0, T)
    t = np.linspace(0, T, 301)
    X = sol.sol(t)
    E = 0.5 * X[1] ** 2 + p.a_g * np.cos(X[0]) - p.b_u * u * np.sin(X[0])
    np.testing.assert_allclose(E, E[0], rtol=0, atol=1e-8 * abs(p.a_g))
    np.testing.assert_allclose(X[2], 0.2 * t + u * t ** 2 / (2 * p.l_a),
                               rtol=0, atol=1e-8)


@pytest.mark.parametrize("args, error, message", [
    ((0.0, np.zeros(3), 0.0), ValueError, r"x has shape \(3,\) but should be \(4,\)"),
    ((0.0, np.zeros((4, 1)), 0.0), ValueError, r"x has shape \(4, 1\)"),
    ((0.0, ["a", 0, 0, 0], 0.0), TypeError, r"Parameter x should be the state"),
    ((0.0, np.zeros(4), [1.0, 2.0]), ValueError, r"u has shape \(2,\)"),
    ((0.0, np.zeros(4), "fast"), TypeError, r"Parameter u should be"),
    ((0.0, [np.nan, 0, 0, 0], 0.0), ValueError, r"NaN or infinite"),
    ((0.0, np.zeros(4), np.inf), ValueError, r"NaN or infinite"),
    (([0.0, 1.0], np.zeros(4), 0.0), TypeError, r"Parameter t"),
    (("now", np.zeros(4), 0.0), TypeError, r"Parameter t"),
])
def test_rhs_and_jacobian_validate_their_arguments(args, error, message):
    with pytest.raises(error, match=message):
        pendulum_rhs(*args)
    with pytest.raises(error, match=message):
        pendulum_jacobian(*args)


def test_parameters_argument_is_checked():
    with pytest.raises(TypeError, match="PendulumParameters or None"):
        pendulum_linear({"m": 1})
    with pytest.raises(TypeError, match="PendulumParameters or None"):
        pendulum_rhs(0.0, np.zeros(4), 0.0, p=0.024)


def test_nonlinear_plant_for_the_simulator():
    # The contract of fourdof_edu.simulate.NonlinearPlant: rhs(t, x, u),
    # output(x), n_states, n_u, n_y, jacobian(t, x, u), name.
    q = other()
    plant = pendulum_nonlinear(q)
    assert type(plant).__name__ == "NonlinearPlant"
    assert (plant.n_states, plant.n_u, plant.n_y, plant.name) == (4, 1, 2, "pendulum")
    x = np.array([0.4, -0.2, 1.1, 0.3])
    u = np.array([1.7])
    np.testing.assert_array_equal(plant.rhs(0.5, x, u), pendulum_rhs(0.5, x, u, q))
    np.testing.assert_array_equal(plant.output(x), [0.4, 1.1])
    for got, expected in zip(plant.jacobian(0.5, x, u), pendulum_jacobian(0.5, x, u, q)):
        np.testing.assert_array_equal(got, expected)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        plant.output(np.zeros(2))
    # The output map is linear with the C of the linear model.
    np.testing.assert_array_equal(plant.output(x), pendulum_linear(q).C @ x)


def test_signal_units_have_one_unit_per_channel_of_each_model():
    """One unit per input and output of the model the design files name; the
    pendulum's input unit is the one data/pendulum.json states for u, its
    outputs are the two angles."""
    models = {"tyler_morari": plants.tyler_morari(), "pendulum": plants.pendulum_linear()}
    for name, G in models.items():
        u, y = plants.signal_units(name)
        assert (len(u), len(y)) == (G.ninputs, G.noutputs)
    text = json.loads(plants._DATA_FILE.read_text())["description"]
    assert "u the pivot acceleration in m/s^2" in text
    assert plants.signal_units("pendulum") == (("m/s^2",), ("rad", "rad"))
    assert plants.pendulum_linear().output_labels == ["theta", "phi"]
    assert plants.signal_units("pendulum-nd") == plants.signal_units("pendulum")
    with pytest.raises(ValueError, match="Parameter plant should be .*'tyler_morari'"):
        plants.signal_units("distillation")
