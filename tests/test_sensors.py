"""Sensor models against truth, physics and published numbers.

Every reference signal below is built from the truth columns of a simulated flight with the physics
written out here (lever arms, compressible Pitot formula, total air temperature), and the channel chain's
first-order lag is itself checked against the analytic step response, so the noise statistics compare the
instrument output with an independent noiseless signal.
"""
import math

import numpy as np
import pytest

from airtwin.dynamics.atmosphere import GAMMA_AIR, R_AIR
from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.sensors.channel import ChannelConfig, first_order_lag, measure
from airtwin.sensors.gps import GpsConfig, measure_gps
from airtwin.sensors.magnetometer import (
    MagnetometerConfig,
    decimal_year,
    field_along_track,
    measure_magnetometer,
    wmm_field_ned,
)
from airtwin.sensors.pitot import impact_pressure, mach_from_qc, static_temperature_from_tat, tas_from_qc
from airtwin.sensors.suite import STREAMS, load_suite, measure_flight

PRESETS = ("paper", "realistic")


# ------------------------------------------------------------------ fixtures and reference signals

@pytest.fixture(scope="session")
def survey_flight():
    """The 20-minute survey flight (turns, climbs, moderate turbulence, sheared wind): about 10 s."""
    return simulate(load_scenario("survey-20min"))


@pytest.fixture(scope="session")
def survey_data(survey_flight):
    return {p: measure_flight(survey_flight, load_suite(p), seed=11) for p in PRESETS}


def _R(tr):
    return quat_to_dcm_array(np.column_stack([tr["qw"], tr["qx"], tr["qy"], tr["qz"]]))


def _air_velocity_body(tr):
    V, a, b = tr["tas"], tr["alpha"], tr["beta"]
    return np.column_stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)])


def _omega(tr):
    return np.column_stack([tr["p"], tr["q"], tr["r"]])


def _reference(tr, u, cfg: ChannelConfig):
    """Noiseless, bias-free output of a channel: lag_BW[u] at the samples, delayed by delay_samples."""
    dt = tr["t"][1] - tr["t"][0]
    m = int(round(cfg.sample_time / dt))
    lagged = first_order_lag(u, dt, cfg.bandwidth)[::m]
    d = cfg.delay_samples
    return lagged[:len(lagged) - d] if d else lagged


def _truth_signals(flight, suite):
    """Per channel: (truth signal at the simulation rate, channel config) with the physics written out."""
    tr = flight.truth
    R = _R(tr)
    w = _omega(tr)
    # IMU at lever arm r: f + omega' x r + omega x (omega x r)
    r = np.asarray(suite.imu.lever_arm)
    wd = np.column_stack([tr["pdot"], tr["qdot"], tr["rdot"]])
    f = np.column_stack([tr["fx"], tr["fy"], tr["fz"]]) + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    # GPS antenna: p + R r, v + R (omega x r)
    rg = np.asarray(suite.gps.lever_arm)
    pos = np.column_stack([tr["pn"], tr["pe"], tr["pd"]]) + R @ rg
    vel = np.column_stack([tr["vn"], tr["ve"], tr["vd"]]) + np.einsum("nij,nj->ni", R, np.cross(w, rg))
    # magnetometer: R^T m_ned + hard iron
    mag = np.einsum("nji,nj->ni", R, field_along_track(tr, flight.scenario.initial.date)) \
        + np.asarray(suite.magnetometer.hard_iron)
    # Pitot: compressible qc at the probe's airspeed |v_r + omega x r|
    vp = np.linalg.norm(_air_velocity_body(tr) + np.cross(w, np.asarray(suite.pitot.lever_arm)), axis=1)
    mach_p = vp / np.sqrt(1.4 * 287.05287 * tr["temperature"])
    qc = tr["p_static"] * ((1.0 + 0.2 * mach_p ** 2) ** 3.5 - 1.0)
    # vanes at their lever arm (no upwash in either preset: checked below)
    vv = _air_velocity_body(tr) + np.cross(w, np.asarray(suite.vanes.lever_arm))
    alpha = np.arctan2(vv[:, 2], vv[:, 0])
    beta = np.arcsin(vv[:, 1] / np.linalg.norm(vv, axis=1))
    tat = tr["temperature"] * (1.0 + 0.2 * suite.tat.recovery * tr["mach"] ** 2)
    controls = np.column_stack([tr[c] for c in ("elevator", "aileron", "rudder", "throttle", "flaps")])
    assert suite.vanes.upwash == 0.0 and suite.vanes.sidewash == 0.0
    return {
        ("imu", "accel"): (f, suite.imu.accel),
        ("imu", "gyro"): (w, suite.imu.gyro),
        ("gps", "position"): (pos, suite.gps.position),
        ("gps", "velocity"): (vel, suite.gps.velocity),
        ("mag", "field"): (mag, suite.magnetometer.channel),
        ("baro", "p"): (tr["p_static"], suite.barometer.channel),
        ("pitot", "qc"): (qc, suite.pitot.channel),
        ("vanes", "alpha"): (alpha, suite.vanes.alpha),
        ("vanes", "beta"): (beta, suite.vanes.beta),
        ("tat", "tat"): (tat, suite.tat.channel),
        ("controls", "all"): (controls, suite.controls.channel),
    }


def _stream_values(flight, data, key):
    s = data.streams[key[0]]
    if key == ("imu", "accel"):
        return np.column_stack([s["ax"], s["ay"], s["az"]])
    if key == ("imu", "gyro"):
        return np.column_stack([s["gx"], s["gy"], s["gz"]])
    if key == ("gps", "position"):
        n, e, d = flight.frame.to_ned(np.radians(s["lat"]), np.radians(s["lon"]), s["alt"])
        return np.column_stack([n, e, d])
    if key == ("gps", "velocity"):
        return np.column_stack([s["vn"], s["ve"], s["vd"]])
    if key == ("mag", "field"):
        return np.column_stack([s["mx"], s["my"], s["mz"]])
    if key == ("controls", "all"):
        return np.column_stack([s[c] for c in ("elevator", "aileron", "rudder", "throttle", "flaps")])
    return s[key[1]]


def _true_bias(data, key, cfg):
    """The true instrument bias at each sample: from SensorData.errors, or the configured constant where
    the preset has no random walk (asserted) and the suite reports none."""
    errors = {("imu", "accel"): "accel_bias", ("imu", "gyro"): "gyro_bias",
              ("gps", "position"): "gps_position_bias", ("baro", "p"): "baro_bias"}
    if key in errors:
        return data.errors[errors[key]]
    assert np.all(np.asarray(cfg.bias_rw) == 0.0), f"{key}: a random-walk bias the suite does not report"
    return np.asarray(cfg.bias, dtype=float)


# ------------------------------------------------------------------ item 1: the channel chain

@pytest.mark.parametrize("preset", PRESETS)
def test_noise_std_matches_configuration_on_20_minute_flight(survey_flight, survey_data, preset):
    """std(measured - lagged truth - true bias) = noise_std within 10 %, every channel, every axis.

    With 4,800 (GPS) to 120,000 (IMU) samples the std of a sample std is under 1.1 %, so 10 % is a
    > 9-sigma band: a wrong unit, a noise passed through the lag or a missing lever arm all fail it."""
    suite = load_suite(preset)
    data = survey_data[preset]
    for key, (u, cfg) in _truth_signals(survey_flight, suite).items():
        y = _stream_values(survey_flight, data, key)
        ref = _reference(survey_flight.truth, u, cfg)
        assert y.shape == ref.shape, key
        resid = y - ref - _true_bias(data, key, cfg)
        if key == ("controls", "all"):
            resid = resid[:, [0, 1, 2, 4]]   # throttle is clipped to 0..1 after the noise
            std_cfg = np.broadcast_to(cfg.noise_std, (4,))
        else:
            std_cfg = np.broadcast_to(cfg.noise_std, resid.shape[1:] if resid.ndim > 1 else ())
        std = resid.std(axis=0)
        np.testing.assert_allclose(std, std_cfg, rtol=0.10, err_msg=f"{preset} {key}")
        # and the residual is centred: |mean| below 5 standard errors
        assert np.all(np.abs(resid.mean(axis=0)) < 5 * np.asarray(std_cfg) / math.sqrt(len(resid))), key


def test_still_air_pitot_against_raw_truth(paper_flight):
    """Still air, paper preset: the Pitot (BW 2 pi 100 rad/s, so a 1.6 ms lag on a qc that changes by a
    few Pa/s) scatters around the raw truth qc = p [(1 + 0.2 M^2)^3.5 - 1] with exactly its noise."""
    tr = paper_flight.truth
    suite = load_suite("paper")
    d = measure_flight(paper_flight, suite, seed=5)
    s = d.streams["pitot"]
    k = np.round(s["t"] / 0.01).astype(int)
    qc_truth = tr["p_static"][k] * ((1.0 + 0.2 * tr["mach"][k] ** 2) ** 3.5 - 1.0)
    resid = s["qc"] - qc_truth
    assert resid.std() == pytest.approx(6.5, rel=0.10)
    assert abs(resid.mean()) < 5 * 6.5 / math.sqrt(len(resid))


def test_bias_random_walk_variance_grows_linearly():
    """var(b(T) - b(0)) = bias_rw^2 T over independent seeds; b(0) is the turn-on bias.

    2,000 seeds: the sample variance of a Gaussian has relative std sqrt(2/1999) = 3.2 %, so a 13 %
    tolerance is 4 sigma (false-failure odds ~ 1e-4 per check). The sample time (0.05 s) differs from
    the truth step (0.01 s) so that a drive scaled by sqrt(dt) instead of sqrt(Ts) would be 2.2x off."""
    sigma, T, Ts = 0.3, 40.0, 0.05
    t = np.arange(int(round(T / 0.01)) + 1) * 0.01
    truth = np.full(len(t), 7.0)
    cfg = ChannelConfig(noise_std=0.0, bias=1.5, bias_rw=sigma, sample_time=Ts)
    end, quarter = [], []
    for seed in range(2000):
        m = measure(t, truth, cfg, np.random.default_rng(seed))
        assert m.bias[0] == 1.5 and np.allclose(m.y, 7.0 + m.bias)
        end.append(m.bias[-1] - m.bias[0])
        quarter.append(m.bias[len(m.bias) // 4] - m.bias[0])
    assert m.t[-1] == pytest.approx(T)
    assert np.var(end) == pytest.approx(sigma ** 2 * T, rel=0.13)
    assert np.var(quarter) == pytest.approx(sigma ** 2 * T / 4, rel=0.13)
    assert abs(np.mean(end)) < 4 * sigma * math.sqrt(T / 2000)


@pytest.mark.parametrize("bandwidth", [2 * math.pi * 0.1, math.pi, 2 * math.pi * 10, 2 * math.pi * 40])
def test_lag_step_response_time_constant(bandwidth):
    """A unit step through the chain (noise 0) rises as 1 - exp(-BW t): 63.2 % at 1/BW within 5 %."""
    tau = 1.0 / bandwidth
    dt = tau / 500.0
    n = int(round(8 * tau / dt))
    t = np.arange(n + 1) * dt
    t_step = 100 * dt
    u = np.where(t >= t_step, 1.0, 0.0)
    m = measure(t, u, ChannelConfig(bandwidth=bandwidth, sample_time=dt), np.random.default_rng(0))
    after = m.t >= t_step
    i63 = np.argmax(m.y >= 1.0 - math.exp(-1.0))
    # linear interpolation of the 63.2 % crossing
    t63 = np.interp(1.0 - math.exp(-1.0), m.y[i63 - 1:i63 + 1], m.t[i63 - 1:i63 + 1])
    assert t63 - t_step == pytest.approx(tau, rel=0.05)
    # the whole curve (the step is a ramp over one truth step: at most a dt/2 shift)
    expected = 1.0 - np.exp(-np.maximum(m.t[after] - t_step + dt / 2, 0.0) / tau)
    np.testing.assert_allclose(m.y[after], expected, atol=2e-3)
    assert np.all(m.y[~after] == 0.0)
    # and the lag alone, decimated: the same curve at the coarse samples
    y = first_order_lag(u, dt, bandwidth)
    np.testing.assert_allclose(y[after], expected, atol=2e-3)


def test_lag_tracks_ramp_with_delay_one_over_bw():
    """Exact integration of a ramp input: the steady lag of x' = BW (u - x) behind u = s t is s / BW."""
    bw, dt = 5.0, 0.01
    t = np.arange(0, 5.0, dt)
    y = first_order_lag(2.0 * t, dt, bw)
    np.testing.assert_allclose(2.0 * t[-100:] - y[-100:], 2.0 / bw, rtol=1e-6)


@pytest.mark.parametrize("preset", PRESETS)
def test_sample_times_are_exact_multiples_from_origin(survey_flight, survey_data, preset):
    suite = load_suite(preset)
    ts = {"imu": suite.imu.accel, "gps": suite.gps.position, "mag": suite.magnetometer.channel,
          "baro": suite.barometer.channel, "pitot": suite.pitot.channel, "vanes": suite.vanes.alpha,
          "tat": suite.tat.channel, "controls": suite.controls.channel}
    assert set(survey_data[preset].streams) == set(STREAMS) - {"engine"}
    for name, cfg in ts.items():
        t = survey_data[preset].streams[name]["t"]
        k = t / cfg.sample_time
        np.testing.assert_allclose(k, np.round(k), atol=1e-9, err_msg=name)
        assert np.round(k[0]) == cfg.delay_samples, name          # first report at d Ts
        assert np.all(np.diff(np.round(k)) == 1), name             # no gaps, no repeats
        assert t[-1] <= survey_flight.truth["t"][-1] + 1e-9
        assert t[-1] > survey_flight.truth["t"][-1] - cfg.sample_time - 1e-9


def test_gps_reports_truth_of_previous_sample(paper_flight):
    """Zero-noise GPS on a moving aircraft: the fix reported at t_k is the truth at t_{k-1} (52 m/s: a
    sample is 13 m, so reading the current truth instead would be far off)."""
    tr = paper_flight.truth
    quiet = ChannelConfig(noise_std=0.0, sample_time=0.25, delay_samples=1)
    cols, _ = measure_gps(tr, paper_flight.frame, GpsConfig(position=quiet, velocity=quiet),
                          np.random.default_rng(0))
    n, e, d = paper_flight.frame.to_ned(np.radians(cols["lat"]), np.radians(cols["lon"]), cols["alt"])
    k = np.round(cols["t"] / 0.01).astype(int)
    prev = k - 25
    assert cols["t"][0] == pytest.approx(0.25)
    np.testing.assert_allclose(n, tr["pn"][prev], atol=1e-6)
    np.testing.assert_allclose(e, tr["pe"][prev], atol=1e-6)
    np.testing.assert_allclose(d, tr["pd"][prev], atol=1e-6)
    np.testing.assert_allclose(cols["vn"], tr["vn"][prev], atol=1e-9)
    np.testing.assert_allclose(cols["vd"], tr["vd"][prev], atol=1e-9)
    assert np.min(np.hypot(n - tr["pn"][k], e - tr["pe"][k])) > 10.0


def test_sample_time_not_multiple_of_step_raises(paper_flight):
    t = np.arange(100) * 0.01
    for bad in (0.015, 0.005, 0.0333):
        with pytest.raises(ValueError, match="not a whole multiple"):
            measure(t, np.zeros(100), ChannelConfig(sample_time=bad), np.random.default_rng(0))
    suite = load_suite("paper", {"barometer": {"channel": {"sample_time": 0.025}}, "streams": ["baro"]})
    with pytest.raises(ValueError, match="not a whole multiple"):
        measure_flight(paper_flight, suite)


# ------------------------------------------------------------------ item 2: magnetometer and WMM

# The official WMM2025 test values (NOAA NCEI / BGS, the 12-row table published with the model): decimal
# year, height above the ellipsoid [km], geodetic lat, lon [deg], X, Y, Z [nT], rounded to 0.1 nT.
# Transcribed from a public copy of the table; pygeomag (which ships NOAA's WMM.COF) reproduces every
# row to the rounding, and a further published point (2025.0, 65 km, 43 N, 93 E) agrees too.
WMM2025_TEST_VALUES = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2),
    (2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5),
    (2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8),
    (2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1),
    (2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7),
    (2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4),
    (2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8),
    (2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7),
    (2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5),
    (2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8),
    (2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7),
]


@pytest.mark.parametrize("row", WMM2025_TEST_VALUES, ids=lambda r: f"{r[0]}-{r[1]:g}km-{r[2]:g}-{r[3]:g}")
def test_wmm_field_matches_published_test_values(row):
    year, h_km, lat, lon, *xyz = row
    f = wmm_field_ned(lat, lon, h_km * 1000.0, year)
    np.testing.assert_allclose(f, xyz, atol=0.06 + 1e-6)                     # the 0.05 nT rounding
    assert np.linalg.norm(f) == pytest.approx(np.linalg.norm(xyz), rel=0.005)


def test_decimal_year():
    assert decimal_year("2026-01-01T00:00:00Z") == 2026.0
    assert decimal_year("2026-06-01T00:00:00Z") == pytest.approx(2026 + 151 / 365)
    assert decimal_year("2028-01-01T00:00:00Z", 366 * 86400 / 2) == pytest.approx(2028.5)   # leap year


def test_magnetometer_magnitude_at_origin(paper_flight):
    """|m| at t = 0 (noise off, hard iron off) equals the WMM magnitude at the origin within 0.5 %.

    The WMM evaluation itself is checked against the published WMM2025 test values above; here the
    suite's measured field at the origin (Point Cook, near Melbourne: about 60,000 nT, inclination about
    -69 deg) must equal that evaluation and lie in the physically expected 58,000-62,000 nT."""
    ini = paper_flight.scenario.initial
    suite = load_suite("realistic", {"magnetometer": {"hard_iron": [0.0, 0.0, 0.0],
                                                      "channel": {"noise_std": 0.0}},
                                     "streams": ["mag"]})
    s = measure_flight(paper_flight, suite, seed=1).streams["mag"]
    m0 = np.array([s["mx"][0], s["my"][0], s["mz"][0]])
    ref = wmm_field_ned(math.degrees(ini.lat), math.degrees(ini.lon), ini.alt, decimal_year(ini.date))
    assert np.linalg.norm(m0) == pytest.approx(np.linalg.norm(ref), rel=0.005)
    assert 58000.0 < np.linalg.norm(m0) < 62000.0
    inclination = math.degrees(math.atan2(ref[2], math.hypot(ref[0], ref[1])))
    assert -72.0 < inclination < -66.0      # southern hemisphere: the field points up
    norms = np.linalg.norm(np.column_stack([s["mx"], s["my"], s["mz"]]), axis=1)
    assert np.ptp(norms) < 50.0             # a 200 s flight over ~10 km: the magnitude barely changes


def test_magnetometer_body_field_rotates_back_to_ned(paper_flight):
    """R m_body = m_ned(position, time) at every sample, R the truth body -> NED attitude (45 deg turn)."""
    tr = paper_flight.truth
    cfg = MagnetometerConfig(channel=ChannelConfig(noise_std=0.0, sample_time=0.02))
    cols, _ = measure_magnetometer(tr, paper_flight.scenario.initial.date, cfg, np.random.default_rng(0))
    k = np.round(cols["t"] / 0.01).astype(int)[::250]    # every 5 s
    R = _R(tr)[k]
    mb = np.column_stack([cols["mx"], cols["my"], cols["mz"]])[::250]
    back = np.einsum("nij,nj->ni", R, mb)
    date = paper_flight.scenario.initial.date
    ref = np.array([wmm_field_ned(tr["lat"][i], tr["lon"][i], tr["alt"][i], decimal_year(date, tr["t"][i]))
                    for i in k])
    np.testing.assert_allclose(back, ref, atol=1.0)
    # the rotation matters: after the turn to 45 deg the body x axis is far from north
    late = cols["t"][::250] > 60
    assert np.all(np.linalg.norm(mb[late] - ref[late], axis=1) > 10000.0)


# ------------------------------------------------------------------ item 3: Pitot physics

def test_impact_pressure_low_mach_limit():
    """qc -> 1/2 rho V^2 as M -> 0, and qc / (1/2 rho V^2) = 1 + M^2/4 + M^4/40 + ... (compressibility)."""
    p, T = 95000.0, 280.0
    rho = p / (R_AIR * T)
    a = math.sqrt(GAMMA_AIR * R_AIR * T)
    for M in (0.01, 0.05, 0.1, 0.2, 0.3):
        q = 0.5 * rho * (M * a) ** 2
        qc = float(impact_pressure(p, M))
        assert qc / q == pytest.approx(1.0 + M ** 2 / 4, abs=M ** 4 / 40 * 1.1 + 1e-12)
        assert qc > q
        # independent: isentropic total pressure p_t = p (1 + (gamma-1)/2 M^2)^(gamma/(gamma-1))
        g = 1.4
        assert qc == pytest.approx(p * (math.pow(1 + (g - 1) / 2 * M * M, g / (g - 1)) - 1), rel=1e-12)


@pytest.mark.parametrize("mach, p_over_p0", [(0.3, 0.9395), (0.5, 0.8430), (0.8, 0.6560), (1.0, 0.5283)])
def test_impact_pressure_against_isentropic_tables(mach, p_over_p0):
    """Published isentropic-flow tables (gamma = 1.4, e.g. NACA Report 1135): p / p_t at M."""
    p = 50000.0
    assert p / (p + float(impact_pressure(p, mach))) == pytest.approx(p_over_p0, abs=6e-5)
    assert float(mach_from_qc(impact_pressure(p, mach), p)) == pytest.approx(mach, rel=1e-12)


def test_tas_from_measured_air_data_equals_truth(paper_flight):
    """TAS from measured qc, measured static pressure and the TAT probe (realistic preset, Pitot at the CG)
    equals the truth TAS within the noise. Still air and a steady airspeed: the TAT probe's 0.3 s lag
    sees < 0.01 K of change. Expected scatter: sigma_qc / (dqc/dV) (0.16 m/s) with the TAT noise
    contribution V/2 sigma_T/T (0.01 m/s)."""
    tr = paper_flight.truth
    suite = load_suite("realistic", {"pitot": {"lever_arm": [0.0, 0.0, 0.0]}})
    s = measure_flight(paper_flight, suite, seed=3).streams
    assert np.array_equal(s["pitot"]["t"], s["baro"]["t"]) and np.array_equal(s["pitot"]["t"], s["tat"]["t"])
    qc, p, tat = s["pitot"]["qc"], s["baro"]["p"], s["tat"]["tat"]
    M = mach_from_qc(qc, p)
    T = static_temperature_from_tat(tat, M, suite.tat.recovery)
    V = tas_from_qc(qc, p, T)
    k = np.round(s["pitot"]["t"] / 0.01).astype(int)
    err = (V - tr["tas"][k])[50:]           # skip the first second (the TAT lag's start-up)
    Vt, rho, Mt = tr["tas"][k].mean(), tr["rho"][k].mean(), tr["mach"][k].mean()
    dqc_dV = rho * Vt * (1 + Mt ** 2 / 4)
    sigma = math.hypot(10.0 / dqc_dV, Vt / 2 * 0.1 / tr["temperature"].mean())
    assert abs(err.mean()) < 0.02
    assert err.std() == pytest.approx(sigma, rel=0.15)
    # the TAT correction matters: taking TAT for the static temperature reads V/2 (0.2 r M^2) too fast
    V_bad = tas_from_qc(qc, p, tat)
    bias = np.mean(V_bad - tr["tas"][k])
    assert bias == pytest.approx(Vt / 2 * 0.2 * suite.tat.recovery * Mt ** 2, rel=0.1)


# ------------------------------------------------------------------ item 5: seeds and stream independence

def test_same_seed_same_streams_other_seed_differs(paper_flight):
    suite = load_suite("realistic")
    a = measure_flight(paper_flight, suite, seed=42).streams
    b = measure_flight(paper_flight, suite, seed=42).streams
    c = measure_flight(paper_flight, suite, seed=43).streams
    assert set(a) == set(STREAMS) - {"engine"}  # the project's simulator gives no propeller speeds
    for name in a:
        for col in a[name]:
            assert np.array_equal(a[name][col], b[name][col]), (name, col)
            if col != "t":
                assert not np.array_equal(a[name][col], c[name][col]), (name, col)
            else:
                assert np.array_equal(a[name][col], c[name][col])


def test_switching_streams_off_leaves_others_unchanged(paper_flight):
    full = measure_flight(paper_flight, load_suite("realistic"), seed=9).streams
    for keep in (["imu", "gps"], ["gps", "imu"], ["pitot", "tat"]):
        part = measure_flight(paper_flight, load_suite("realistic", {"streams": keep}), seed=9).streams
        assert set(part) == set(keep)
        for name in keep:
            for col in full[name]:
                assert np.array_equal(part[name][col], full[name][col]), (keep, name, col)


def test_tachometer_measures_each_propeller_where_the_flight_model_gives_speeds(paper_flight):
    """Truth prop_speed_1..n (JSBSim) becomes the engine stream, one column per engine, with the
    tachometer's noise (1 rad/s); every other stream is the same as without it."""
    import dataclasses
    tr = dict(paper_flight.truth)
    tr["prop_speed_1"] = 250.0 + 0.1 * tr["t"]
    tr["prop_speed_2"] = 245.0 - 0.1 * tr["t"]
    fl = dataclasses.replace(paper_flight, truth=tr)
    a = measure_flight(fl, load_suite("realistic"), seed=3).streams
    b = measure_flight(paper_flight, load_suite("realistic"), seed=3).streams
    e = a["engine"]
    assert list(e) == ["t", "prop_speed_1", "prop_speed_2"] and np.allclose(np.diff(e["t"]), 0.02)
    err = e["prop_speed_2"] - (245.0 - 0.1 * e["t"])
    assert abs(np.std(err) - 1.0) < 0.1 and abs(np.mean(err)) < 0.1
    for name in b:
        for col in b[name]:
            assert np.array_equal(a[name][col], b[name][col]), (name, col)
    tr["prop_speed_1"] = 0.0 * tr["t"]  # a stopped propeller: the tachometer reads no negative speed
    e = measure_flight(dataclasses.replace(paper_flight, truth=tr), load_suite("realistic"), seed=3).streams["engine"]
    assert e["prop_speed_1"].min() == 0.0 and 0.3 < np.mean(e["prop_speed_1"] == 0.0) < 0.7
