"""baselines.synthetic_airspeed: the fallback airspeeds against their own definitions."""
import numpy as np
import pytest

from airtwin.baselines.synthetic_airspeed import TrimTables, groundspeed_minus_wind
from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.trim import TrimCondition, trim


def test_groundspeed_minus_the_wind_frozen_at_the_loss():
    t = np.arange(0.0, 10.0, 0.1)
    nav = {"t": t, "vn": np.full_like(t, 50.0), "ve": np.zeros_like(t), "vd": np.full_like(t, -1.0)}
    wind = np.column_stack([np.linspace(0.0, 9.9, len(t)), np.zeros_like(t)])  # the wind keeps changing
    v = groundspeed_minus_wind(nav, wind, t_loss=5.0)
    w_last = wind[int(np.searchsorted(t, 5.0)) - 1, 0]
    assert np.allclose(v, np.hypot(50.0 - w_last, 1.0))


@pytest.fixture(scope="module")
def tables():
    return TrimTables(load_aircraft("navion-nelson"), 600.0)


def test_the_tables_give_back_the_trim_airspeed(tables):
    """At a trimmed condition off the grid, the pitch table (its alpha, n = 1, the table's density) and
    the thrust table (its throttle, its flight-path angle) return that condition's airspeed."""
    ac = load_aircraft("navion-nelson")
    rho = Atmosphere().at(600.0)[0]
    for V in (43.3, 51.7, 58.2):
        tr = trim(ac, TrimCondition(tas=V, alt=600.0, gamma=0.0))
        assert tables.tas_from_alpha(np.array([tr.alpha]), 1.0, rho)[0] == pytest.approx(V, abs=0.15)
        assert tables.tas_from_throttle(np.array([tr.throttle]), np.array([0.0]))[0] == pytest.approx(V, abs=0.3)
    # a heavier load factor at the same alpha means more speed: V ~ sqrt(n)
    v1 = tables.tas_from_alpha(np.array([0.02]), 1.0, rho)[0]
    assert tables.tas_from_alpha(np.array([0.02]), 1.21, rho)[0] == pytest.approx(1.1 * v1, rel=1e-9)
