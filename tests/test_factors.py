"""Every custom factor: Jacobians against central differences at random states, zero error at truth,
and a wrong-shaped Jacobian raises instead of crashing (factors/)."""
import math

import gtsam
import numpy as np
import pytest
from gtsam.symbol_shorthand import B, C, M, V, W, X, Z

from airtwin.dynamics.aircraft import load_aircraft
from airtwin.dynamics.atmosphere import pressure_altitude
from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.factors.wind import gust_time_constant, wind_factor, wind_row, wind_transition
from airtwin.factors.air_data import PitotMeasurement, VaneMeasurement, pitot_factor, robust, vane_factor
from airtwin.factors.custom import checked_factor
from airtwin.factors.kinematics import air_velocity, airspeed_angles
from airtwin.factors.navigation import baro_factor, gps_factor, mag_factor
from airtwin.factors.twin import ImuSample, TwinModel, twin_force_factor, twin_moment_factor
from airtwin.sensors.pitot import true_impact_pressure
from airtwin.sensors.vanes import VanesConfig, vane_angles

UNIT1, UNIT3 = gtsam.noiseModel.Unit.Create(1), gtsam.noiseModel.Unit.Create(3)
N_STATES = 25


def random_values(rng, k=0):
    vals = gtsam.Values()
    R = gtsam.Rot3.Expmap(rng.normal(0, 0.4, 3))
    vals.insert(X(k), gtsam.Pose3(R, rng.normal(0, 100, 3)))
    heading = rng.uniform(-math.pi, math.pi)
    # a flyable air-relative velocity: mostly along the body x axis
    vr_body = np.array([rng.uniform(35, 70), rng.normal(0, 3), rng.normal(0, 4)])
    w = rng.normal(0, 6, 3) * np.array([1, 1, 0.2])
    vals.insert(W(k), w)
    vals.insert(V(k), R.matrix() @ vr_body + w)
    vals.insert(B(k), gtsam.imuBias.ConstantBias(rng.normal(0, 0.05, 3), rng.normal(0, 0.002, 3)))
    vals.insert(Z(k), float(rng.normal(0, 5)))
    return vals


def numeric_jacobian(factor, values, h=1e-6):
    """Central differences of the unwhitened error through Values.retract on each key's tangent."""
    cols = []
    for key in factor.keys():
        dim = _dim(values, key)
        for j in range(dim):
            d = np.zeros(dim)
            d[j] = h
            plus, minus = gtsam.VectorValues(), gtsam.VectorValues()
            for k2 in factor.keys():
                z = np.zeros(_dim(values, k2))
                plus.insert(k2, d if k2 == key else z)
                minus.insert(k2, -d if k2 == key else z)
            cols.append((factor.unwhitenedError(values.retract(plus))
                         - factor.unwhitenedError(values.retract(minus))) / (2 * h))
    return np.column_stack(cols)


def _dim(values, key):
    ch = chr(gtsam.Symbol(key).chr())
    if ch in "czw":  # the twin's corrections; the height biases (a double alone, a Vector2 in the smoother);
        # the wind (3 alone, the smoother's 6: wind and mean wind)
        try:
            return values.atVector(key).shape[0]
        except RuntimeError:
            return 1
    return {"x": 6, "v": 3, "b": 6, "m": 3}[ch]


def analytic_jacobian(factor, values):
    A, b = factor.linearize(values).jacobian()
    return A


def assert_jacobians(factor, values, rtol=1e-5, atol=1e-7):
    Jn, Ja = numeric_jacobian(factor, values), analytic_jacobian(factor, values)
    scale = max(1.0, np.max(np.abs(Jn)))
    assert np.allclose(Ja, Jn, rtol=rtol, atol=atol * scale), np.max(np.abs(Ja - Jn))


def _rng(seed):
    return np.random.default_rng(seed)


@pytest.fixture(scope="module")
def twin():
    return TwinModel(load_aircraft("navion-nelson"))


def _sample(rng, lever=True):
    return ImuSample(f_imu=tuple(rng.normal([0.5, 0, -9.8], 1.0)), omega=tuple(rng.normal(0, 0.2, 3)),
                     omega_dot=tuple(rng.normal(0, 0.5, 3)),
                     controls=(rng.normal(0, 0.05), rng.normal(0, 0.05), rng.normal(0, 0.05), rng.uniform(0.3, 1.0),
                               0.0),
                     rho=rng.uniform(0.9, 1.225), lever_arm=tuple(rng.normal(0, 0.5, 3)) if lever else (0, 0, 0),
                     alphadot=rng.normal(0, 0.1))


@pytest.mark.parametrize("seed", range(N_STATES))
def test_pitot_and_vane_jacobians(seed):
    rng = _rng(seed)
    vals = random_values(rng)
    m = PitotMeasurement(qc=1500.0, p=rng.uniform(7e4, 1.01e5), T=rng.uniform(250, 300),
                         omega=tuple(rng.normal(0, 0.3, 3)), lever_arm=tuple(rng.normal(0, 2, 3)))
    assert_jacobians(pitot_factor(X(0), V(0), W(0), m, UNIT1), vals, rtol=1e-5, atol=1e-6)
    for which in ("alpha", "beta"):
        vm = VaneMeasurement(angle=0.01, omega=m.omega, lever_arm=m.lever_arm, gain=rng.uniform(-0.1, 0.1))
        assert_jacobians(vane_factor(X(0), V(0), W(0), vm, which, UNIT1), vals)


@pytest.mark.parametrize("seed", range(N_STATES))
def test_twin_jacobians(seed, twin):
    rng = _rng(100 + seed)
    vals = random_values(rng)
    s = _sample(rng)
    assert_jacobians(twin_force_factor(X(0), V(0), W(0), B(0), twin, s, UNIT3), vals)
    assert_jacobians(twin_moment_factor(X(0), V(0), W(0), twin, s, UNIT3), vals)
    # with the learned coefficient corrections as a state (a twin 0 to 3 sigma off)
    vals.insert(C(0), rng.normal(0.0, 1.5, twin.n_corr))
    assert_jacobians(twin_force_factor(X(0), V(0), W(0), B(0), twin, s, UNIT3, kc=C(0)), vals)
    assert_jacobians(twin_moment_factor(X(0), V(0), W(0), twin, s, UNIT3, kc=C(0)), vals)


@pytest.mark.parametrize("seed", range(N_STATES))
def test_baro_jacobians(seed):
    rng = _rng(200 + seed)
    vals = random_values(rng)
    assert_jacobians(baro_factor(X(0), Z(0), rng.uniform(8e4, 1.0e5), 500.0, UNIT1), vals)


@pytest.mark.parametrize("seed", range(N_STATES))
def test_gps_jacobians(seed):
    rng = _rng(300 + seed)
    vals = random_values(rng)
    arm = rng.normal(0, 1.0, 3)
    assert_jacobians(gps_factor(X(0), Z(0), rng.normal(0, 100, 3), arm, UNIT3), vals)


@pytest.mark.parametrize("seed", range(N_STATES))
def test_mag_jacobians(seed):
    rng = _rng(400 + seed)
    vals = random_values(rng)
    vals.insert(M(0), rng.normal(0, 300, 3) / 5.0e4)
    m_ned = rng.normal([2.0e4, 1.0e3, 4.5e4], 2.0e3)
    assert_jacobians(mag_factor(X(0), M(0), rng.normal(0, 3.0e4, 3), m_ned, 5.0e4, UNIT3), vals)


def test_airspeed_angles_of_a_known_vector():
    V_, a, b, _ = airspeed_angles(np.array([50.0 * math.cos(0.1), 0.0, 50.0 * math.sin(0.1)]))
    assert (V_, a, b) == pytest.approx((50.0, 0.1, 0.0))
    vr = air_velocity(np.eye(3), np.array([10.0, 0, 0]), np.array([-5.0, 0, 0]))
    assert vr == pytest.approx([15.0, 0, 0])  # a 5 m/s headwind adds to the airspeed


# ------------------------------------------------------------------ zero error at truth

def _truth_values(tr, k, alt0):
    q = np.array([tr["qw"][k], tr["qx"][k], tr["qy"][k], tr["qz"][k]])
    R = quat_to_dcm_array(q[None])[0]
    vals = gtsam.Values()
    vals.insert(X(0), gtsam.Pose3(gtsam.Rot3(R), np.array([tr["pn"][k], tr["pe"][k], tr["pd"][k]])))
    vals.insert(V(0), np.array([tr["vn"][k], tr["ve"][k], tr["vd"][k]]))
    vals.insert(W(0), np.array([tr["wn"][k], tr["we"][k], tr["wd"][k]]))
    vals.insert(B(0), gtsam.imuBias.ConstantBias())
    vals.insert(Z(0), 0.0)
    return vals


def test_air_data_factors_are_zero_at_truth(windy_flight):
    """Turbulent, sheared flight: the factors' physics equals the simulator's."""
    tr = windy_flight.truth
    lever = (2.5, 0.3, -0.2)
    qc = true_impact_pressure(tr, lever)
    va, vb = vane_angles(tr, VanesConfig(lever_arm=lever, upwash=0.05))
    for k in range(0, len(tr["t"]), 997):
        vals = _truth_values(tr, k, windy_flight.frame.alt0)
        om = (tr["p"][k], tr["q"][k], tr["r"][k])
        m = PitotMeasurement(qc[k], tr["p_static"][k], tr["temperature"][k], om, lever)
        assert abs(pitot_factor(X(0), V(0), W(0), m, UNIT1).unwhitenedError(vals)[0]) < 1e-6 * qc[k]
        e = vane_factor(X(0), V(0), W(0), VaneMeasurement(va[k], om, lever, 0.05), "alpha", UNIT1)
        assert abs(e.unwhitenedError(vals)[0]) < 1e-10
        e = vane_factor(X(0), V(0), W(0), VaneMeasurement(vb[k], om, lever, 0.0), "beta", UNIT1)
        assert abs(e.unwhitenedError(vals)[0]) < 1e-10
        h = float(pressure_altitude(tr["p_static"][k]))
        f = baro_factor(X(0), Z(0), tr["p_static"][k], windy_flight.frame.alt0, UNIT1)
        assert abs(f.unwhitenedError(vals)[0] - (tr["alt"][k] - h)) < 1e-9
        assert abs(tr["alt"][k] - h) < 1e-3  # pressure altitude = altitude in the simulator's ISA


def test_gps_factor_is_zero_at_truth(windy_flight):
    """The simulator's GPS without noise, delay or drift, at a lever arm: the factor's antenna position at
    the true pose (height bias 0) is the receiver's; a height bias g reads as g metres higher."""
    from airtwin.sensors.channel import ChannelConfig
    from airtwin.sensors.gps import GpsConfig, measure_gps
    arm = (1.2, -0.4, -0.8)
    cfg = GpsConfig(position=ChannelConfig(noise_std=(0.0, 0.0, 0.0), sample_time=0.25),
                    velocity=ChannelConfig(noise_std=(0.0, 0.0, 0.0), sample_time=0.25), lever_arm=arm)
    tr, frame = windy_flight.truth, windy_flight.frame
    cols, _ = measure_gps(tr, frame, cfg, np.random.default_rng(0))
    ned = np.column_stack(frame.to_ned(np.radians(cols["lat"]), np.radians(cols["lon"]), cols["alt"]))
    for j in range(0, len(cols["t"]), 37):
        k = int(np.argmin(np.abs(tr["t"] - cols["t"][j])))
        assert tr["t"][k] == pytest.approx(cols["t"][j])
        vals = _truth_values(tr, k, frame.alt0)
        f = gps_factor(X(0), Z(0), ned[j], arm, UNIT3)
        assert np.abs(f.unwhitenedError(vals)).max() < 1e-6
        vals.update(Z(0), 1.5)
        assert f.unwhitenedError(vals) == pytest.approx([0.0, 0.0, -1.5], abs=1e-6)


def test_mag_factor_is_zero_at_truth(windy_flight):
    """The simulator's magnetometer without noise, with a hard-iron bias: the factor's field at the true
    attitude and the true hard iron is the instrument's reading."""
    from airtwin.sensors.channel import ChannelConfig
    from airtwin.sensors.magnetometer import MagnetometerConfig, field_along_track, measure_magnetometer
    tr = windy_flight.truth
    date, scale, hard = "2026-06-01T00:00:00Z", 5.0e4, (250.0, -120.0, 80.0)
    cfg = MagnetometerConfig(channel=ChannelConfig(noise_std=(0.0, 0.0, 0.0), sample_time=0.02), hard_iron=hard)
    cols, _ = measure_magnetometer(tr, date, cfg, np.random.default_rng(0))
    m_ned = field_along_track(tr, date)
    for j in range(0, len(cols["t"]), 499):
        k = int(np.argmin(np.abs(tr["t"] - cols["t"][j])))
        assert tr["t"][k] == pytest.approx(cols["t"][j])
        vals = _truth_values(tr, k, windy_flight.frame.alt0)
        vals.insert(M(0), np.asarray(hard) / scale)
        m = np.array([cols["mx"][j], cols["my"][j], cols["mz"][j]])
        f = mag_factor(X(0), M(0), m, m_ned[k], scale, UNIT3)
        assert np.abs(f.unwhitenedError(vals)).max() < 1e-6
        vals.update(M(0), np.zeros(3))
        assert f.unwhitenedError(vals) == pytest.approx(-np.asarray(hard), abs=1e-6)


def test_twin_factors_are_zero_at_truth_with_the_true_aircraft(windy_flight):
    """With the simulator's own aircraft, the twin reproduces the simulated specific force and angular
    acceleration exactly: the estimator's model and the simulator's are the same equations."""
    tr = windy_flight.truth
    model = TwinModel(windy_flight.aircraft)
    lever = (0.2, 0.0, 0.05)
    for k in range(0, len(tr["t"]), 499):
        vals = _truth_values(tr, k, windy_flight.frame.alt0)
        om = np.array([tr["p"][k], tr["q"][k], tr["r"][k]])
        omd = np.array([tr["pdot"][k], tr["qdot"][k], tr["rdot"][k]])
        f_cg = np.array([tr["fx"][k], tr["fy"][k], tr["fz"][k]])
        f_imu = f_cg + np.cross(omd, lever) + np.cross(om, np.cross(om, lever))
        s = ImuSample(tuple(f_imu), tuple(om), tuple(omd),
                      (tr["elevator"][k], tr["aileron"][k], tr["rudder"][k], tr["throttle"][k], tr["flaps"][k]),
                      tr["rho"][k], lever, tr["alphadot"][k])
        ef = twin_force_factor(X(0), V(0), W(0), B(0), model, s, UNIT3).unwhitenedError(vals)
        em = twin_moment_factor(X(0), V(0), W(0), model, s, UNIT3).unwhitenedError(vals)
        assert np.max(np.abs(ef)) < 1e-8 and np.max(np.abs(em)) < 1e-8


def test_a_twin_that_is_off_shows_a_force_error(windy_flight):
    tr = windy_flight.truth
    off = TwinModel(windy_flight.aircraft.scaled({"CL.alpha": 1.15, "CL.1": 1.15}))
    k = 1000
    vals = _truth_values(tr, k, windy_flight.frame.alt0)
    s = ImuSample((tr["fx"][k], tr["fy"][k], tr["fz"][k]), (tr["p"][k], tr["q"][k], tr["r"][k]),
                  (tr["pdot"][k], tr["qdot"][k], tr["rdot"][k]),
                  (tr["elevator"][k], tr["aileron"][k], tr["rudder"][k], tr["throttle"][k], 0.0), tr["rho"][k])
    ez = twin_force_factor(X(0), V(0), W(0), B(0), off, s, UNIT3).unwhitenedError(vals)[2]
    assert ez == pytest.approx(-0.15 * 9.81, rel=0.1)  # 15 % more lift: about 0.15 g more along -z


def test_coefficient_corrections_undo_a_twin_that_is_off(windy_flight):
    """The corrections are the coefficients' errors: c = (theta_true - theta_twin) / s puts the twin back on
    the simulator's aircraft, so force and moment errors vanish at truth (and c = 0 is the file's model)."""
    ac = windy_flight.aircraft
    factors = {"CL.1": 1.15, "CL.alpha": 0.88, "Cm.alpha": 1.2, "Cm.de": 0.9, "CY.beta": 1.1, "Cn.beta": 0.85,
               "Cl.beta": 1.12, "CD.1": 0.9}
    off = TwinModel(ac.scaled(factors))
    truth = TwinModel(ac)
    c = np.zeros(off.n_corr)
    for i, (j, k, s) in enumerate(off.correction_terms):
        if j >= 0:
            c[i] = (truth.theta[j, k] - off.theta[j, k]) / s
    tr = windy_flight.truth
    for k in (1000, 5000):
        vals = _truth_values(tr, k, windy_flight.frame.alt0)
        om = (tr["p"][k], tr["q"][k], tr["r"][k])
        s = ImuSample((tr["fx"][k], tr["fy"][k], tr["fz"][k]), om, (tr["pdot"][k], tr["qdot"][k], tr["rdot"][k]),
                      (tr["elevator"][k], tr["aileron"][k], tr["rudder"][k], tr["throttle"][k], 0.0), tr["rho"][k],
                      (0.0, 0.0, 0.0), tr["alphadot"][k])
        vals.insert(C(0), c)
        ef = twin_force_factor(X(0), V(0), W(0), B(0), off, s, UNIT3, kc=C(0)).unwhitenedError(vals)
        em = twin_moment_factor(X(0), V(0), W(0), off, s, UNIT3, kc=C(0)).unwhitenedError(vals)
        assert np.max(np.abs(ef)) < 1e-8 and np.max(np.abs(em)) < 1e-8
        vals.update(C(0), np.zeros(off.n_corr))
        e0 = twin_force_factor(X(0), V(0), W(0), B(0), off, s, UNIT3, kc=C(0)).unwhitenedError(vals)
        assert np.max(np.abs(e0)) > 0.1  # without the corrections the twin is visibly off


# ------------------------------------------------------------------ safety

def test_wrong_jacobian_shape_raises_not_crashes():
    def bad(values, jac):
        return np.zeros(1), [np.zeros(3)] if jac else []  # 1-D Jacobian
    f = checked_factor(UNIT1, [V(0)], [3], bad)
    vals = gtsam.Values()
    vals.insert(V(0), np.zeros(3))
    with pytest.raises(ValueError, match="Jacobian 0 has shape"):
        f.linearize(vals)

    def bad_error(values, jac):
        return np.zeros(2), []
    f = checked_factor(UNIT1, [V(0)], [3], bad_error)
    with pytest.raises(ValueError, match="error has shape"):
        f.unwhitenedError(vals)


def test_robust_kernels():
    for kernel in ("none", "huber", "cauchy", "tukey"):
        nm = robust([2.0], kernel)
        assert nm.dim() == 1
    with pytest.raises(ValueError, match="robust kernel"):
        robust([1.0], "magic")
    # a robust factor is down-weighted for a large residual, not for a small one
    nm = robust([1.0], "huber", 1.345)
    assert float(nm.weight(nm.unweightedWhiten(np.array([0.5])))) == pytest.approx(1.0)
    assert float(nm.weight(nm.unweightedWhiten(np.array([10.0])))) == pytest.approx(0.1345, rel=1e-3)


# ------------------------------------------------------------------ the propeller thrust model

def _propeller_twin():
    import dataclasses

    from airtwin.dynamics.aircraft import Propulsion
    ac = load_aircraft("jsbsim-c172p")
    return TwinModel(dataclasses.replace(ac, propulsion=Propulsion(kind="propeller", diameter=1.9, ct0=0.12,
                                                                  ct1=-0.095)))


@pytest.mark.parametrize("seed", range(10))
def test_twin_jacobians_with_the_propeller_thrust_model(seed):
    """The propeller kind's thrust rho D^4 (ct0 n^2 + ct1 n V / D) moves with airspeed at fixed propeller
    speed: its slope is in the force factor's velocity Jacobian (two engines here)."""
    twin = _propeller_twin()
    rng = _rng(500 + seed)
    vals = random_values(rng)
    import dataclasses
    s = dataclasses.replace(_sample(rng), prop_speed=tuple(rng.uniform(150.0, 290.0, 2)))
    assert_jacobians(twin_force_factor(X(0), V(0), W(0), B(0), twin, s, UNIT3), vals)
    vals.insert(C(0), rng.normal(0.0, 1.5, twin.n_corr))
    assert_jacobians(twin_force_factor(X(0), V(0), W(0), B(0), twin, s, UNIT3, kc=C(0)), vals)


def test_propeller_thrust_is_the_propeller_equation_and_zero_error_at_truth():
    """T = sum_i rho n_i^2 D^4 C_T(J_i) (n in rev/s, J = V / (n D)), checked by hand for two engines; the force
    factor's error is zero when the IMU sees the force the aircraft file's model makes."""
    from airtwin.dynamics.aircraft import Propulsion
    pr = Propulsion(kind="propeller", diameter=1.9, ct0=0.12, ct1=-0.095)
    rho, tas, w = 1.1, 55.0, (240.0, 230.0)
    want = sum(rho * (x / (2 * math.pi)) ** 2 * 1.9 ** 4 * (0.12 - 0.095 * tas / (x / (2 * math.pi) * 1.9)) for x in w)
    T, dT = pr.thrust_and_slope(0.7, tas, rho, w)
    assert T == pytest.approx(want, rel=1e-12)
    assert dT == pytest.approx((pr.thrust(0.7, tas + 1e-4, rho, w) - pr.thrust(0.7, tas - 1e-4, rho, w)) / 2e-4, rel=1e-8)
    assert pr.thrust(0.1, tas, rho, w) == T  # the throttle does not enter: the propeller speed says it all
    with pytest.raises(ValueError, match="measured speeds"):
        pr.thrust(0.7, tas, rho)
    with pytest.raises(ValueError, match="diameter > 0 and ct0 > 0"):
        Propulsion(kind="propeller", diameter=0.0, ct0=0.1)
    twin = _propeller_twin()
    rng = _rng(7)
    vals = random_values(rng)
    R, v, wind = vals.atPose3(X(0)).rotation().matrix(), vals.atVector(V(0)), vals.atVector(W(0))
    Va, alpha, beta, _ = airspeed_angles(R.T @ (v - wind))
    import dataclasses
    s = dataclasses.replace(_sample(rng, lever=False), prop_speed=w)
    f, _, _ = twin.specific_force(Va, alpha, beta, s.omega, s.controls, s.rho, None, s.alphadot, s.prop_speed)
    s = dataclasses.replace(s, f_imu=tuple(f + vals.atConstantBias(B(0)).accelerometer()))
    e = twin_force_factor(X(0), V(0), W(0), B(0), twin, s, UNIT3).unwhitenedError(vals)
    assert np.max(np.abs(e)) < 1e-10
    assert twin.thrust(Va, 0.5, s.rho, w)[0] > twin.thrust(Va, 0.5, s.rho, (0.9 * w[0], 0.9 * w[1]))[0] > 0


# ------------------------------------------------------------------ the wind's process model

_GUST, _TAU, _Q = np.array([2.0, 2.0, 1.5]), np.array([0.9, 0.9, 0.5]), np.array([0.1, 0.1, 0.01])


@pytest.mark.parametrize("seed", range(N_STATES))
def test_wind_factor_jacobians_and_zero_at_a_noiseless_step(seed):
    rng = _rng(seed)
    dt = rng.uniform(0.02, 0.5)
    F, sig = wind_transition(_GUST, _TAU, _Q, dt)
    vals = gtsam.Values()
    w0 = np.concatenate([rng.normal(0, 5, 3), rng.normal(0, 5, 3)])
    vals.insert(W(0), w0)
    vals.insert(W(1), rng.normal(0, 5, 6))
    f = wind_factor(W(0), W(1), F, sig)
    w1 = vals.atVector(W(1))
    e, J0, J1 = wind_row(w0, w1, F)
    # the row's Jacobians against central differences, and the factor's linearisation against the row
    h = 1e-6
    num0 = np.column_stack([(wind_row(w0 + h * d, w1, F)[0] - wind_row(w0 - h * d, w1, F)[0]) / (2 * h)
                            for d in np.eye(6)])
    num1 = np.column_stack([(wind_row(w0, w1 + h * d, F)[0] - wind_row(w0, w1 - h * d, F)[0]) / (2 * h)
                            for d in np.eye(6)])
    assert np.allclose(J0, num0, atol=1e-8) and np.allclose(J1, num1, atol=1e-8)
    A, b = f.linearize(vals).jacobian()
    assert np.allclose(A, np.hstack([J0, J1]) / sig[:, None], atol=1e-9)
    assert np.allclose(-b, e / sig, atol=1e-9)
    assert np.isclose(f.error(vals), 0.5 * np.sum((e / sig) ** 2), rtol=1e-12)
    # a step without noise: the gust decays by exp(-dt / tau) toward the mean, the mean stays
    gust = w0[:3] - w0[3:]
    truth = gtsam.Values()
    truth.insert(W(0), w0)
    truth.insert(W(1), np.concatenate([w0[3:] + np.exp(-dt / _TAU) * gust, w0[3:]]))
    assert f.error(truth) < 1e-20


def test_the_gust_stays_bounded_and_walks_at_its_rate_while_the_mean_drifts():
    """Propagated through 10 minutes of 0.1 s steps, the gust's variance tends to sigma_g^2 (bounded: a
    random walk of the same short-time rate would reach rate^2 t, 5400 m^2/s^2), the mean's grows as q^2 t;
    over a short step the wind walks at sigma_g sqrt(2 / tau) per sqrt(s) (3 m/s/sqrt(s) here)."""
    dt, n = 0.1, 6000
    F, sig = wind_transition(_GUST, _TAU, _Q, dt)
    Q = np.diag(sig ** 2)
    P = np.zeros((6, 6))
    for _ in range(n):
        P = F @ P @ F.T + Q
    G = np.hstack([np.eye(3), -np.eye(3)])          # the gust, wind - mean
    assert np.allclose(np.diag(G @ P @ G.T), _GUST ** 2, rtol=0.02)
    assert np.allclose(np.diag(P)[3:], _Q ** 2 * n * dt, rtol=1e-9)
    small = wind_transition(_GUST, _TAU, _Q, 0.001)[1]
    assert np.allclose(small[:3] / np.sqrt(0.001), _GUST * np.sqrt(2.0 / _TAU), rtol=0.01)
    assert np.allclose(gust_time_constant(2.0, 3.0), 2.0 * 4.0 / 9.0)
