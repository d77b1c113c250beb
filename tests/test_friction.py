"""Dahl + viscous friction, eqs (2)-(5)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pegasus import DahlFriction
from pegasus.errors import ParameterError, ShapeError

FRICTION = DahlFriction(
    sigma0=(0.05, 0.05, 0.02), sigma1=(10.0, 10.0, 5.0), coulomb=(0.1, 0.1, 0.05)
)


def test_constant_velocity_follows_closed_form():
    """At constant v the Dahl ODE integrates to Fc sgn v (1 - exp(-sigma1 |v| t / Fc)).

    Integrated by scipy's DOP853 at rtol 1e-12; agreement to 1e-10 N m.
    """
    for v in (0.3, -1.2):
        vv = np.full(3, v)
        sol = solve_ivp(
            lambda t, z, vv=vv: FRICTION.state_derivative(vv, z),
            (0, 0.2),
            np.zeros(3),
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            dense_output=True,
        )
        t = np.linspace(0, 0.2, 50)
        np.testing.assert_allclose(
            sol.sol(t).T, FRICTION.constant_velocity_response(v, t), atol=1e-10
        )


def test_sinusoidal_motion_keeps_state_below_coulomb_level():
    """Under v = A sin(w t) with z(0) = 0 and w2 = 0, |z(t)| <= Fc for all t (invariance)."""

    def f(t, z):
        return FRICTION.state_derivative(np.full(3, 2.0 * np.sin(5 * t)), z)

    sol = solve_ivp(f, (0, 10), np.zeros(3), method="DOP853", rtol=1e-10, atol=1e-12, max_step=1e-3)
    assert np.all(np.abs(sol.y.T) <= np.asarray(FRICTION.coulomb) * (1 + 1e-9))
    # and the bound is approached: the loop really saturates
    assert np.all(np.abs(sol.y.T).max(axis=0) > 0.9 * np.asarray(FRICTION.coulomb))


def test_friction_torque_is_viscous_plus_dahl():
    """F = sigma0 v + z (eq 4)."""
    v, z = np.array([1.0, -2.0, 0.5]), np.array([0.01, -0.02, 0.03])
    np.testing.assert_allclose(FRICTION.torque(v, z), np.array([0.05, -0.1, 0.01]) + z)


def test_w2_enters_the_state_derivative():
    """w2 adds to dz/dt (eq 5)."""
    w2 = np.array([0.1, 0.2, 0.3])
    d0 = FRICTION.state_derivative(np.ones(3), np.zeros(3))
    np.testing.assert_allclose(FRICTION.state_derivative(np.ones(3), np.zeros(3), w2), d0 + w2)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"sigma0": -0.1, "sigma1": 1.0, "coulomb": 1.0}, "sigma0"),
        ({"sigma0": 0.1, "sigma1": 0.0, "coulomb": 1.0}, "sigma1"),
        ({"sigma0": 0.1, "sigma1": 1.0, "coulomb": -1.0}, "coulomb"),
        ({"sigma0": (0.1, 0.1), "sigma1": (1.0, 1.0, 1.0), "coulomb": 1.0}, "entries"),
        ({"sigma0": float("nan"), "sigma1": 1.0, "coulomb": 1.0}, "finite"),
    ],
)
def test_invalid_parameters_raise(kwargs, word):
    """sigma0 >= 0, sigma1 > 0, Fc > 0, consistent lengths, finite values."""
    with pytest.raises(ParameterError, match=word):
        DahlFriction(**kwargs)


def test_wrong_shape_raises():
    """A velocity of the wrong length names the expected shape."""
    with pytest.raises(ShapeError, match=r"\(3,\)"):
        FRICTION.state_derivative(np.ones(2), np.zeros(3))
