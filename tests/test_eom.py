"""Equations of motion: kinematic consistency of the truth, equilibrium at trim, free response = linear model."""
import dataclasses
import math

import numpy as np
import pytest

from airtwin.dynamics.earth import G0
from airtwin.dynamics.eom import Airframe
from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.dynamics.trim import TrimCondition, linearize, modes, trim


def _specific_force_residual(tr, sl=slice(None)):
    """f - R^T (dv/dt - g) with dv/dt by central differences [m/s^2], over interior samples."""
    t = tr["t"]
    v = np.column_stack([tr["vn"], tr["ve"], tr["vd"]])
    dvdt = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    q = np.column_stack([tr["qw"], tr["qx"], tr["qy"], tr["qz"]])[1:-1]
    R = quat_to_dcm_array(q)
    acc = dvdt - np.array([0.0, 0.0, G0])
    f_kin = np.einsum("nji,nj->ni", R, acc)  # R^T (dv/dt - g)
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]])[1:-1]
    return (f - f_kin)[sl]


def test_specific_force_is_kinematically_consistent_in_still_air(paper_flight):
    """Acceptance 2: f = R^T (dv/dt - g) within the error of numerical differentiation.

    Central differences of a smooth trajectory err by dt^2/6 |d3v/dt3| ~ 1e-4 m/s^2 here; the largest
    residuals sit at the climb entry, where the elevator actuator hits its rate limit (a kink in f)."""
    res = _specific_force_residual(paper_flight.truth)
    assert np.sqrt(np.mean(res ** 2)) < 5e-4
    assert np.max(np.abs(res)) < 0.05


@pytest.fixture(scope="module")
def smooth_wind_flight(windy_flight):
    from airtwin.dynamics.scenario import TurbulenceConfig
    from airtwin.dynamics.simulate import simulate
    return simulate(dataclasses.replace(windy_flight.scenario, turbulence=TurbulenceConfig("none")))


def test_specific_force_is_consistent_with_shear_and_gust(smooth_wind_flight):
    res = _specific_force_residual(smooth_wind_flight.truth)
    assert np.sqrt(np.mean(res ** 2)) < 3e-3
    assert np.max(np.abs(res)) < 0.02


def test_specific_force_residual_in_turbulence_is_the_zero_order_hold(windy_flight):
    """Turbulence is held over each step, so dv/dt jumps at every sample and a central difference
    averages the two sides: the residual must be half the sample-to-sample change of f, nothing more."""
    tr = windy_flight.truth
    res = _specific_force_residual(tr)
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]])
    half_jump = 0.5 * np.sqrt(np.mean(np.diff(f, axis=0) ** 2, axis=0))
    rms = np.sqrt(np.mean(res ** 2, axis=0))
    assert np.all(rms < 1.25 * half_jump) and np.all(rms > 0.5 * half_jump)


def test_ground_velocity_is_air_velocity_plus_wind(windy_flight):
    tr = windy_flight.truth
    V, a, b = tr["tas"], tr["alpha"], tr["beta"]
    vr_body = np.column_stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)])
    R = quat_to_dcm_array(np.column_stack([tr["qw"], tr["qx"], tr["qy"], tr["qz"]]))
    vg = np.einsum("nij,nj->ni", R, vr_body) + np.column_stack([tr["wn"], tr["we"], tr["wd"]])
    assert np.max(np.abs(vg - np.column_stack([tr["vn"], tr["ve"], tr["vd"]]))) < 1e-9
    # the wind really is unsteady and sheared here
    assert np.std(tr["wd"]) > 0.5 and np.ptp(tr["we"]) > 2.0


def test_attitude_and_position_are_consistent(windy_flight):
    tr = windy_flight.truth
    qn = np.sqrt(tr["qw"] ** 2 + tr["qx"] ** 2 + tr["qy"] ** 2 + tr["qz"] ** 2)
    assert np.max(np.abs(qn - 1)) < 1e-12
    # position integrates the velocity (trapezoid, O(dt^2))
    dt = np.diff(tr["t"])
    for p, v in (("pn", "vn"), ("pe", "ve"), ("pd", "vd")):
        step = np.diff(tr[p]) - 0.5 * (tr[v][1:] + tr[v][:-1]) * dt
        assert np.max(np.abs(step)) < 1e-3
    assert np.allclose(tr["alt"], windy_flight.frame.alt0 - tr["pd"])


def test_dynamic_pressure_and_mach(windy_flight):
    tr = windy_flight.truth
    assert np.allclose(tr["qbar"], 0.5 * tr["rho"] * tr["tas"] ** 2, rtol=1e-12)
    assert np.allclose(tr["mach"], tr["tas"] / np.sqrt(1.4 * 287.05287 * tr["temperature"]), rtol=1e-9)


def _free_flight(ac, tr, T, dt=0.01, kick=None):
    """Integrate the airframe with controls held at trim, optionally with an initial state kick."""
    af = Airframe(ac)
    x = tr.state(alt0=tr.condition.alt)
    if kick:
        for i, dv in kick.items():
            x[i] += dv
    cmd = [tr.elevator, tr.aileron, tr.rudder, tr.throttle]
    out = []
    for _ in range(int(T / dt)):
        x, air = af.rk4_step(x, cmd, dt, (0.0, 0.0, 0.0), None, tr.condition.alt, -1e9)
        out.append((air.alpha, air.tas, x[10], x[11], x[12]))
    return np.array(out)


def test_trim_is_an_equilibrium_of_the_simulator(navion):
    tr = trim(navion, TrimCondition(53.64, 1000.0))
    hist = _free_flight(navion, tr, 20.0)
    assert np.max(np.abs(hist[:, 0] - tr.alpha)) < 1e-6
    assert np.max(np.abs(hist[:, 1] - 53.64)) < 1e-4


def _linear_response(A, dx0, t):
    from scipy.linalg import expm
    return np.array([expm(A * tk) @ dx0 for tk in t])


@pytest.mark.parametrize("state, index, kick, lin_index", [
    ("q", 11, 0.02, 4),   # pitch-rate kick: short period (and a little phugoid)
    ("p", 10, 0.05, 3),   # roll-rate kick: roll subsidence, Dutch roll, spiral
    ("r", 12, 0.02, 5),   # yaw-rate kick: Dutch roll
])
def test_free_response_matches_the_linearisation(navion, state, index, kick, lin_index):
    """The nonlinear simulator and exp(A t) agree for a small kick: the same dynamics in both."""
    tr = trim(navion, TrimCondition(53.64, 0.0))
    A = linearize(navion, tr)
    hist = _free_flight(navion, tr, 3.0, kick={index: kick})
    col = {"p": 2, "q": 3, "r": 4}[state]
    t = np.arange(1, len(hist) + 1) * 0.01
    dx0 = np.zeros(8)
    dx0[lin_index] = kick
    lin = _linear_response(A, dx0, t[::10])[:, lin_index]
    sim = hist[::10, col] - (tr.p, tr.q, tr.r)[col - 2]
    # second-order terms scale with kick^2: 2 % of the kick is far above them and far below any mode error
    assert np.max(np.abs(sim - lin)) < 0.02 * kick
