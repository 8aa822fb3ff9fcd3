"""The shipped aircraft files against the published data (docs/aircraft.md)."""
import math

import pytest

from airtwin.dynamics.aircraft import available_aircraft, load_aircraft

LB, SLUGFT2, FT = 0.45359237, 1.35581795, 0.3048


def test_both_navion_sets_ship():
    assert {"navion-nelson", "navion-seckel"} <= set(available_aircraft())


def test_nelson_mass_and_geometry_in_si():
    ac = load_aircraft("navion-nelson")
    assert ac.mass.mass == pytest.approx(2750 * LB, rel=1e-4)
    assert ac.mass.Ixx == pytest.approx(1048 * SLUGFT2, rel=1e-4)
    assert ac.mass.Iyy == pytest.approx(3000 * SLUGFT2, rel=1e-4)
    assert ac.mass.Izz == pytest.approx(3530 * SLUGFT2, rel=1e-4)
    assert ac.geometry.S == pytest.approx(184 * FT ** 2, rel=1e-4)
    assert ac.geometry.b == pytest.approx(33.4 * FT, rel=1e-4)
    assert ac.geometry.c == pytest.approx(5.7 * FT, rel=1e-4)


def test_nelson_drag_expansion_is_the_parabolic_polar():
    """CD(alpha) in the file equals CD0 + k CL^2 with CD = 0.05 and dCD/dalpha = 0.33 at CL = 0.41."""
    ac = load_aircraft("navion-nelson")
    c = ac.coefficient
    k = 0.0906  # navion.md: k = CD_alpha / (2 CL CL_alpha)
    for alpha in (-0.05, 0.0, 0.04, 0.1):
        cl = c("CL", "1") + c("CL", "alpha") * alpha
        cd = c("CD", "1") + c("CD", "alpha") * alpha + c("CD", "alpha2") * alpha ** 2
        assert cd == pytest.approx(0.05 + k * (cl ** 2 - 0.41 ** 2), abs=1e-5)
    assert c("CD", "alpha") == pytest.approx(0.33, rel=0.01)


def test_seckel_drag_from_oswald_efficiency():
    ac = load_aircraft("navion-seckel")
    c = ac.coefficient
    ar = ac.geometry.b ** 2 / ac.geometry.S
    k = 1 / (math.pi * 0.77 * ar)
    for alpha in (-0.02, 0.05):
        cl = 0.3 + 6.04 * alpha
        cd = c("CD", "1") + c("CD", "alpha") * alpha + c("CD", "alpha2") * alpha ** 2
        assert cd == pytest.approx(0.04 + k * cl ** 2, rel=1e-4)


def test_published_derivatives_are_transcribed():
    ac = load_aircraft("navion-nelson")
    expected = {("CL", "alpha"): 4.44, ("CL", "qhat"): 3.8, ("CL", "de"): 0.355, ("Cm", "alpha"): -0.683,
                ("Cm", "alphadot_hat"): -4.36, ("Cm", "qhat"): -9.96, ("Cm", "de"): -0.923,
                ("CY", "beta"): -0.564, ("CY", "dr"): 0.157, ("Cl", "beta"): -0.074, ("Cl", "phat"): -0.41,
                ("Cl", "rhat"): 0.107, ("Cl", "da"): -0.134, ("Cn", "beta"): 0.0701,
                ("Cn", "phat"): -0.0575, ("Cn", "rhat"): -0.125, ("Cn", "dr"): -0.072}
    for (coef, reg), v in expected.items():
        assert ac.coefficient(coef, reg) == pytest.approx(v), (coef, reg)
    assert "Cl.dr" in ac.uncertain and "Cn.da" in ac.uncertain


def test_scaled_copy_for_imperfect_twins():
    ac = load_aircraft("navion-nelson")
    twin = ac.scaled({"CL.alpha": 1.1}, mass_factor=1.03)
    assert twin.coefficient("CL", "alpha") == pytest.approx(4.44 * 1.1)
    assert twin.mass.mass == pytest.approx(ac.mass.mass * 1.03)
    assert ac.coefficient("CL", "alpha") == 4.44  # the original is untouched


def test_the_power_maps_thrust_its_regressors_and_its_speed_slope_agree():
    """T = P lapse [(eta x + eta2 x^2) / V + eta_v x / v_min]: the regressors times the terms give the
    thrust, and the slope at fixed throttle is the central difference of it (eta_v's part does not fall
    with speed). The plain model (eta2 = eta_v = 0) must keep 0 < eta <= 1; a fitted map only a thrust at
    full throttle."""
    from airtwin.dynamics.aircraft import Propulsion
    p = Propulsion(power_max=1.2e5, efficiency=-1.0, efficiency2=3.0, efficiency_speed=-0.1)
    for thr, v, rho in ((0.6, 50.0, 1.1), (0.9, 62.0, 1.0), (0.4, 12.0, 1.2)):
        r, dr = p.thrust_regressors(thr, v, rho)
        T, dT = p.thrust_and_slope(thr, v, rho)
        assert float(p.theta() @ r) == pytest.approx(T, rel=1e-12) == pytest.approx(p.thrust(thr, v, rho), rel=1e-12)
        num = (p.thrust(thr, v + 1e-4, rho) - p.thrust(thr, v - 1e-4, rho)) / 2e-4
        assert dT == pytest.approx(num, rel=1e-6, abs=1e-6) == pytest.approx(float(p.theta() @ dr), rel=1e-9, abs=1e-9)
    with pytest.raises(ValueError, match="full throttle"):
        Propulsion(power_max=1e5, efficiency=-1.0, efficiency2=0.5)
    with pytest.raises(ValueError, match="0 < efficiency <= 1"):
        Propulsion(power_max=1e5, efficiency=1.3)


def test_the_engine_follows_the_throttle_through_its_lag():
    """A throttle step through a 1.5 s lag: 63 % of the way after 1.5 s, 95 % after 4.5 s, whatever the
    sample interval; without a lag the lever itself."""
    import numpy as np

    from airtwin.dynamics.aircraft import Propulsion
    p = Propulsion(power_max=1e5, engine_lag=1.5)
    for dt in (0.01, 0.1):
        t = np.arange(0.0, 6.0 + 1e-9, dt)
        lever = np.where(t >= 1.0, 0.9, 0.5)
        x = p.engine_throttles(t, lever)
        at = lambda s: x[int(round(s / dt))]  # noqa: E731
        assert at(0.5) == 0.5
        assert (at(2.5) - 0.5) / 0.4 == pytest.approx(1 - math.exp(-1.0), abs=1e-9)
        assert (at(5.5) - 0.5) / 0.4 == pytest.approx(1 - math.exp(-3.0), abs=1e-9)
    assert np.array_equal(Propulsion(power_max=1e5).engine_throttles(t, lever), lever)
