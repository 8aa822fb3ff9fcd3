"""ISA atmosphere: against the ambiance package (ICAO 1993), published check values and its own inverse."""
import math

import numpy as np
import pytest

ambiance = pytest.importorskip("ambiance")

from airtwin.dynamics.atmosphere import (  # noqa: E402
    GAMMA_AIR,
    R_AIR,
    Atmosphere,
    AtmosphereState,
    geometric_altitude,
    geopotential_altitude,
    pressure_altitude,
)

# Dense in 0..40 km plus points at and around the layer boundaries (11, 20, 32 km geopotential).
_BOUNDARIES = [geometric_altitude(H) for H in (11000.0, 20000.0, 32000.0)]
ALTS = np.unique(np.concatenate([
    np.linspace(0.0, 40000.0, 401),
    [1.0, 914.4, 3048.0, 12345.6, 33333.3],
    [b + d for b in _BOUNDARIES for d in (-1.0, 0.0, 1.0)],
]))


def test_matches_ambiance_scalar_and_arrays():
    ref = ambiance.Atmosphere(ALTS)
    expected = {"rho": ref.density, "p": ref.pressure, "T": ref.temperature, "a": ref.speed_of_sound}
    state = Atmosphere().arrays(ALTS)
    scalar = np.array([Atmosphere().at(float(h)) for h in ALTS])
    for i, name in enumerate(("rho", "p", "T", "a")):
        np.testing.assert_allclose(getattr(state, name), expected[name], rtol=1e-5, err_msg=name)
        np.testing.assert_allclose(scalar[:, i], expected[name], rtol=1e-5, err_msg=name)


def test_matches_ambiance_below_sea_level():
    alts = np.array([-5000.0, -2500.0, -100.0])
    ref = ambiance.Atmosphere(alts)
    state = Atmosphere().arrays(alts)
    np.testing.assert_allclose(state.p, ref.pressure, rtol=1e-5)
    np.testing.assert_allclose(state.T, ref.temperature, rtol=1e-5)


def test_sea_level_values():
    rho, p, T, a = Atmosphere().at(0.0)
    assert p == pytest.approx(101325.0, rel=1e-12)
    assert T == pytest.approx(288.15, rel=1e-12)
    assert rho == pytest.approx(1.225, rel=1e-4)
    assert a == pytest.approx(340.294, rel=1e-5)


def test_navion_check_value_3000ft():
    # navion.md: 90813.1 Pa at 914.4 m (3000 ft), as JSBSim.
    _, p, _, _ = Atmosphere().at(914.4)
    assert p == pytest.approx(90813.1, abs=0.05)


def test_tropopause_temperature_at_geopotential_11km():
    # ISA tables are in geopotential altitude: T = 216.65 K at H = 11 km, i.e. about 11019 m geometric.
    h = geometric_altitude(11000.0)
    assert h == pytest.approx(11019.1, abs=0.1)
    assert Atmosphere().at(h)[2] == pytest.approx(216.65, abs=1e-9)
    assert geopotential_altitude(h) == pytest.approx(11000.0, abs=1e-9)


def test_continuous_across_layer_boundaries():
    for b in _BOUNDARIES:
        below, above = Atmosphere().at(b - 1e-6), Atmosphere().at(b + 1e-6)
        for x, y in zip(below, above):
            assert x == pytest.approx(y, rel=1e-9)


@pytest.mark.parametrize("alt", [0.0, 914.4, 3048.0, 11000.0, 25000.0])
def test_isa_plus_15_density_ratio(alt):
    # Pressure is held at the ISA value, so rho ratio = T_ISA / (T_ISA + 15) and a scales as sqrt(T).
    rho0, p0, t0, a0 = Atmosphere().at(alt)
    rho, p, t, a = Atmosphere(delta_t=15.0).at(alt)
    assert p == p0
    assert t == pytest.approx(t0 + 15.0, abs=1e-12)
    assert rho / rho0 == pytest.approx(t0 / (t0 + 15.0), rel=1e-12)
    assert a / a0 == pytest.approx(math.sqrt((t0 + 15.0) / t0), rel=1e-12)
    assert rho == pytest.approx(p / (R_AIR * t), rel=1e-14)
    assert a == pytest.approx(math.sqrt(GAMMA_AIR * R_AIR * t), rel=1e-14)


def test_isa_plus_15_sea_level_density():
    # Hot day at sea level: 101325 / (287.05287 * 303.15) = 1.164387 kg/m^3, 95.05 % of 1.225.
    rho = Atmosphere(15.0).at(0.0)[0]
    assert rho == pytest.approx(101325.0 / (287.05287 * 303.15), rel=1e-12)
    assert rho == pytest.approx(1.164387, rel=1e-6)


def test_pressure_altitude_round_trip():
    alts = np.linspace(-5000.0, 47000.0, 5201)
    p = Atmosphere().arrays(alts).p
    np.testing.assert_allclose(pressure_altitude(p), alts, atol=1e-6)
    # delta_t does not move pressure altitude (the documented convention)
    p_hot = Atmosphere(delta_t=20.0).arrays(alts).p
    np.testing.assert_allclose(pressure_altitude(p_hot), alts, atol=1e-6)


def test_pressure_altitude_scalar_and_check_value():
    h = pressure_altitude(90813.1)
    assert isinstance(h, float)
    assert h == pytest.approx(914.4, abs=0.01)
    assert pressure_altitude(101325.0) == pytest.approx(0.0, abs=1e-9)
    for alt in (-5000.0, 47000.0):
        assert pressure_altitude(Atmosphere().at(alt)[1]) == pytest.approx(alt, abs=1e-6)


def test_pressure_altitude_shape_preserved():
    p = np.array([[101325.0, 90000.0], [20000.0, 1000.0]])
    assert pressure_altitude(p).shape == (2, 2)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -5000.5, 47000.5, 1e6])
def test_at_rejects_nan_and_out_of_range(bad):
    with pytest.raises(ValueError, match="altitude"):
        Atmosphere().at(bad)


def test_arrays_rejects_any_bad_element():
    with pytest.raises(ValueError, match="altitude"):
        Atmosphere().arrays(np.array([0.0, 1000.0, math.nan]))
    with pytest.raises(ValueError, match="altitude"):
        Atmosphere().arrays(np.array([0.0, 50000.0]))


@pytest.mark.parametrize("bad", [math.nan, 0.0, -1.0, 1.0, 2.0e5])
def test_pressure_altitude_rejects_bad_pressure(bad):
    with pytest.raises(ValueError, match="pressure"):
        pressure_altitude(bad)


def test_delta_t_validation():
    with pytest.raises(ValueError, match="delta_t"):
        Atmosphere(delta_t=math.nan)
    with pytest.raises(ValueError, match="delta_t"):
        Atmosphere(delta_t=-300.0)


def test_scalar_matches_arrays():
    rng = np.random.default_rng(0)
    alts = rng.uniform(-5000.0, 47000.0, 500)
    atm = Atmosphere(delta_t=-12.5)
    state = atm.arrays(alts)
    assert isinstance(state, AtmosphereState)
    for i, h in enumerate(alts):
        rho, p, t, a = atm.at(float(h))
        assert isinstance(rho, float) and isinstance(p, float) and isinstance(t, float) and isinstance(a, float)
        assert (rho, p, t, a) == pytest.approx((state.rho[i], state.p[i], state.T[i], state.a[i]), rel=1e-12)


def test_arrays_shape_preserved():
    alts = np.array([[0.0, 1000.0, 2000.0], [11000.0, 20000.0, 32000.0]])
    state = Atmosphere().arrays(alts)
    for x in state:
        assert x.shape == alts.shape
