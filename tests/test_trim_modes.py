"""Trim and linearisation against Nelson's published Navion modes and state matrices (navion.md)."""
import math

import numpy as np
import pytest

from airtwin.dynamics.atmosphere import Atmosphere
from airtwin.dynamics.earth import G0
from airtwin.dynamics.eom import Airframe
from airtwin.dynamics.trim import TrimCondition, TrimError, linearize, modes, trim

FT = 0.3048
U0 = 53.64
# Nelson Examples 4.3 and 5.3: (wn, zeta) for oscillations, tau for real roots
PUBLISHED = {"short period": (3.60, 0.69), "phugoid": (0.214, 0.080), "dutch roll": (2.39, 0.20),
             "roll": 0.119, "spiral": 114.0}


@pytest.fixture(scope="module")
def reference(navion):
    return trim(navion, TrimCondition(U0, 0.0))


def by_name(ms):
    return {m.name: m for m in ms}


def test_level_trim_is_an_equilibrium(navion, reference):
    af = Airframe(navion)
    rates, air = af.rigid_rates(reference.state(alt0=0.0), reference.elevator, reference.aileron,
                                reference.rudder, reference.throttle)
    assert np.max(np.abs(rates[3:6])) < 1e-8 and np.max(np.abs(rates[10:13])) < 1e-8
    # lift balances weight: CL = W / (qbar S)
    qbar = 0.5 * 1.225 * U0 ** 2
    assert reference.cl == pytest.approx(navion.mass.mass * G0 / (qbar * navion.geometry.S), rel=1e-3)
    # body axes are Nelson's stability axes at this condition: alpha and elevator near zero
    assert abs(reference.alpha) < math.radians(0.2) and abs(reference.elevator) < math.radians(0.2)
    # thrust balances drag: T = qbar S CD, CD = 0.05 at CL = 0.41
    assert reference.thrust == pytest.approx(qbar * navion.geometry.S * 0.05, rel=0.02)


def test_climbing_and_turning_trim(navion):
    gamma = math.asin(1.5 / U0)
    tc = trim(navion, TrimCondition(U0, 500.0, gamma))
    assert tc.theta - tc.alpha == pytest.approx(gamma, abs=1e-6)  # wings level, no sideslip
    level = trim(navion, TrimCondition(U0, 500.0))
    # the extra power is the climb power m g hdot (within the efficiency's speed independence)
    atm = Atmosphere()
    af = Airframe(navion, atm)
    extra_thrust = tc.thrust - level.thrust
    assert extra_thrust * U0 == pytest.approx(navion.mass.mass * G0 * 1.5, rel=0.05)
    psidot = math.radians(3.0)
    tt = trim(navion, TrimCondition(U0, 1000.0, 0.0, psidot))
    assert tt.phi == pytest.approx(math.atan(U0 * psidot / G0), abs=math.radians(0.3))
    assert tt.r == pytest.approx(psidot * math.cos(tt.phi) * math.cos(tt.theta))


@pytest.mark.parametrize("cond, match", [
    (TrimCondition(U0, 0.0, math.asin(4.0 / U0)), "throttle.*not enough power"),
    (TrimCondition(20.0, 0.0), "alpha|elevator|throttle"),
    (TrimCondition(U0, 60000.0), "altitude|range"),
    (TrimCondition(-5.0, 0.0), "positive"),
])
def test_untrimmable_conditions_are_named(navion, cond, match):
    with pytest.raises(TrimError, match=match):
        trim(navion, cond)


def test_nelson_assumptions_reproduce_published_modes(navion, reference):
    """Acceptance 1: wn within 5 %, zeta within 10 %, roll tau within 5 %, spiral stable within x2."""
    ms = by_name(modes(linearize(navion, reference, assumptions="nelson"), U0))
    for name in ("short period", "phugoid", "dutch roll"):
        wn, zeta = PUBLISHED[name]
        assert ms[name].wn == pytest.approx(wn, rel=0.05), name
        assert ms[name].zeta == pytest.approx(zeta, rel=0.10), name
    assert ms["roll"].tau == pytest.approx(PUBLISHED["roll"], rel=0.05)
    assert ms["spiral"].eigenvalue.real < 0
    assert PUBLISHED["spiral"] / 2 < ms["spiral"].tau < PUBLISHED["spiral"] * 2
    assert ms["spiral"].tau == pytest.approx(PUBLISHED["spiral"], rel=0.15)  # navion.md: allow 15 %


def test_full_model_modes_and_why_the_phugoid_differs(navion, reference):
    """The full 6-DOF model meets the same bounds except phugoid damping, which thrust ~ 1/V raises."""
    full = by_name(modes(linearize(navion, reference, assumptions="full"), U0))
    for name in ("short period", "dutch roll"):
        wn, zeta = PUBLISHED[name]
        assert full[name].wn == pytest.approx(wn, rel=0.05), name
        assert full[name].zeta == pytest.approx(zeta, rel=0.10), name
    assert full["phugoid"].wn == pytest.approx(PUBLISHED["phugoid"][0], rel=0.05)
    assert full["roll"].tau == pytest.approx(PUBLISHED["roll"], rel=0.05)
    assert 57 < full["spiral"].tau < 228
    # Why: with T = eta P / V the speed derivative gains dT/dV / m = -T / (m V)
    A_full = linearize(navion, reference, assumptions="full")
    A_nel = linearize(navion, reference, assumptions="nelson")
    dXu = A_full[0, 0] - A_nel[0, 0]
    assert dXu == pytest.approx(-reference.thrust / (navion.mass.mass * U0), rel=0.02)
    # and the phugoid damping grows accordingly (Lanchester: zeta ~ -X_u / (2 wn))
    assert full["phugoid"].zeta > PUBLISHED["phugoid"][1] * 1.3


def test_state_matrices_match_nelsons_printed_matrices(navion, reference):
    A = linearize(navion, reference, assumptions="nelson")
    # longitudinal [u, w, q, theta], Nelson in ft and s; convert rows/columns to SI
    lon = np.array([[-0.045, 0.036, 0, -32.2], [-0.369, -2.02, 176, 0], [0.0019, -0.0396, -2.948, 0]])
    conv = np.array([[1, 1, FT, FT], [1, 1, FT, FT], [1 / FT, 1 / FT, 1, 1]])
    ours = A[np.ix_([0, 2, 4], [0, 2, 4, 7])]
    big = np.abs(lon) > 0.03
    assert np.allclose(ours[big], (lon * conv)[big], rtol=0.06)
    # lateral [beta, p, r, phi]: beta = v / U0
    lat = np.array([[-0.254, 0, -1, 0.182], [-16.02, -8.40, 2.19, 0], [4.488, -0.350, -0.760, 0]])
    ours_lat = np.array([[A[1, 1], A[1, 3] / U0, A[1, 5] / U0, A[1, 6] / U0],
                         [A[3, 1] * U0, A[3, 3], A[3, 5], A[3, 6]],
                         [A[5, 1] * U0, A[5, 3], A[5, 5], A[5, 6]]])
    big = np.abs(lat) > 0.1
    assert np.allclose(ours_lat[big], lat[big], rtol=0.03)


def test_modes_at_other_conditions_are_named(navion):
    tr = trim(navion, TrimCondition(50.0, 500.0, 0.0, math.radians(2.0)))
    names = [m.name for m in modes(linearize(navion, tr), 50.0)]
    assert {"short period", "phugoid", "dutch roll", "roll", "spiral"} <= set(names)


def test_seckel_set_trims_at_its_reference():
    from airtwin.dynamics.aircraft import load_aircraft
    ac = load_aircraft("navion-seckel")
    ref = ac.reference_condition
    tr = trim(ac, TrimCondition(ref["tas"], ref["alt"]))
    names = {m.name for m in modes(linearize(ac, tr), ref["tas"])}
    assert {"short period", "phugoid", "dutch roll", "roll"} <= names
