"""Parameters: presets, degrees, validation and derived coefficients."""

import math

import pytest

from wedgemc.errors import ConfigError
from wedgemc.model.coefficients import Coefficients
from wedgemc.model.initial import static_equilibrium
from wedgemc.model.params import PRESETS, Parameters


def test_presets_are_the_dissertation_sets():
    generic = Parameters.from_preset("generic")
    assert (generic.m1, generic.m2, generic.k1, generic.A0, generic.mu, generic.e) == (3, 1, 20, 20, 0.4, 0.6)
    assert generic.theta == pytest.approx(math.radians(37.5))
    field = Parameters.from_preset("field")
    assert (field.m1, field.B0, field.Omega) == (50000, -100000, 3.14)


def test_theta_in_degrees_or_radians_not_both():
    assert Parameters.from_mapping({"theta_deg": 30}).theta == pytest.approx(math.pi / 6)
    with pytest.raises(ConfigError, match="theta_deg"):
        Parameters.from_mapping({"theta_deg": 30, "theta": 0.5})


@pytest.mark.parametrize("name, value", [
    ("m1", 0.0), ("m2", -1.0), ("k1", 0.0), ("r1", -0.1), ("theta", 0.0), ("theta", math.pi / 2), ("mu", -0.1),
    ("e", 1.01), ("Omega", 0.0), ("A0", math.inf), ("B0", math.nan), ("m1", True), ("m1", "3"),
])
def test_invalid_values_name_the_key(name, value):
    with pytest.raises(ConfigError, match=f"model.{name}"):
        Parameters.from_preset("generic", **{name: value})


def test_unknown_key_and_preset():
    with pytest.raises(ConfigError, match="Did you mean `Omega`"):
        Parameters.from_mapping({"omega": 2.0})
    with pytest.raises(ConfigError, match="model.preset"):
        Parameters.from_preset("freight")


def test_self_locking_and_stick_coefficients():
    locked = Parameters.from_preset("generic", theta=0.3, mu=0.5)
    assert locked.self_locking and Coefficients.from_params(locked).stick_down is None
    p = Parameters.from_preset("generic")
    co = Coefficients.from_params(p)
    d_up = 2 * math.sin(p.theta) / (math.sin(p.theta) + p.mu * math.cos(p.theta))
    assert co.stick_up.k == pytest.approx((4 * p.k1 + d_up * p.k2) / (p.m1 + d_up * p.m2))
    # a_s = a1f + w_s (a2f - a1f) at any common state (README, *Forces and modes*)
    x, y, c = 0.03, -0.2, 0.4
    a1f = co.bolster.acceleration(x, y, c)
    a2f = co.wedge.acceleration(x, y, c)
    assert co.stick_up.acceleration(x, y, c) == pytest.approx(a1f + co.weight_up * (a2f - a1f))
    # N > 0 exactly when a1f < a2f (stick condition)
    assert (co.normal_force(+1, x, y, c) > 0) == (a1f < a2f)


def test_static_equilibrium():
    generic = static_equilibrium(Parameters.from_preset("generic"))
    assert (generic.x1, generic.x2, generic.mode) == (0.0, 0.0, "auto")
    field = Parameters.from_preset("field")
    state = static_equilibrium(field)  # B0 < 0 presses the bolster onto the wedges
    assert state.x1 == state.x2 == pytest.approx(field.B0 / (4 * field.k1 + 2 * field.k2))
    heavy = static_equilibrium(Parameters.from_preset("generic", g=9.81))
    assert heavy.x1 >= heavy.x2 - 1e-15


def test_presets_cover_every_parameter():
    for preset in PRESETS.values():
        Parameters(**preset)
