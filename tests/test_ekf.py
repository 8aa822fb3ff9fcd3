"""baselines.ekf: the paper's navigation EKF (a baseline): its measurement Jacobians against
finite differences at random states, a zero residual at truth, and its accuracy against the paper's own
figures on a turbulent flight."""
import dataclasses

import numpy as np
import pytest

from airtwin.baselines.ekf import NavEkf, _exp
from airtwin.dynamics.rotations import quat_to_dcm_array
from airtwin.metrics import estimate_metrics
from airtwin.sensors.formats.flightlog import read_log, write_flight
from airtwin.sensors.suite import load_suite, measure_flight


@pytest.fixture(scope="module")
def ekf_log(windy_flight, tmp_path_factory):
    data = measure_flight(windy_flight, load_suite("realistic"), [], seed=5)
    return read_log(write_flight(tmp_path_factory.mktemp("ekf"), windy_flight, data))


def _inject(ekf, dx):
    ekf.p = ekf.p + dx[0:3]
    ekf.v = ekf.v + dx[3:6]
    ekf.R = ekf.R @ _exp(dx[6:9])
    ekf.ba = ekf.ba + dx[9:12]
    ekf.bg = ekf.bg + dx[12:15]


def test_measurement_jacobians_match_finite_differences(ekf_log):
    ekf = NavEkf(ekf_log)
    ekf.start()
    rng = np.random.default_rng(0)
    kfs = [kf for kf in ekf.kfs if kf.gps is not None and kf.mag is not None and kf.p is not None][:20]
    for kf in kfs:
        ekf.p = rng.normal(0, 100, 3)
        ekf.v = rng.normal(0, 30, 3)
        ekf.R = _exp(rng.normal(0, 1.0, 3))
        ekf.ba, ekf.bg = rng.normal(0, 0.1, 3), rng.normal(0, 0.01, 3)
        ekf.z0 = 1.0
        base = (ekf.p, ekf.v, ekf.R, ekf.ba, ekf.bg)
        rows = ekf.measurement_rows(kf)
        r0 = np.array([r for r, _, _ in rows])
        H = np.array([h for _, h, _ in rows])
        num = np.zeros_like(H)
        eps = 1e-6
        for j in range(15):
            dx = np.zeros(15)
            dx[j] = eps
            _inject(ekf, dx)
            r1 = np.array([r for r, _, _ in ekf.measurement_rows(kf)])
            ekf.p, ekf.v, ekf.R, ekf.ba, ekf.bg = base
            num[:, j] = -(r1 - r0) / eps  # residual y - h(x): its slope is -H
        assert np.allclose(H, num, atol=1e-5 * max(1.0, np.abs(H).max())), np.abs(H - num).max()


def test_residuals_vanish_at_truth(ekf_log, windy_flight):
    """Measurements made from the truth's state by each row's own equation (GPS antenna position and
    velocity at the lever arm, the WMM field direction, the pressure altitude) leave a zero residual."""
    from types import SimpleNamespace

    ekf = NavEkf(ekf_log)
    ekf.start()
    tr = windy_flight.truth
    r_gps = ekf.arm_gps
    assert np.linalg.norm(r_gps) > 0  # the realistic suite's antenna is off the CG: the lever arm counts
    for i in (1000, 2500, 4000, 5500):
        R = quat_to_dcm_array(np.array([[tr["qw"][i], tr["qx"][i], tr["qy"][i], tr["qz"][i]]]))[0]
        p = np.array([tr["pn"][i], tr["pe"][i], tr["pd"][i]])
        v = np.array([tr["vn"][i], tr["ve"][i], tr["vd"][i]])
        w = np.array([tr["p"][i], tr["q"][i], tr["r"][i]])
        kf = SimpleNamespace(gps={"ned": p + R @ r_gps, "vel": v + R @ np.cross(w, r_gps)}, omega=w,
                             mag=R.T @ ekf.mag_dir * 5.0e4, n_mag=1, p=tr["p_static"][i], n_baro=1)
        ekf.p, ekf.v, ekf.R, ekf.ba, ekf.bg = p, v, R, np.zeros(3), np.zeros(3)
        from airtwin.dynamics.atmosphere import pressure_altitude
        ekf.z0 = float(pressure_altitude(tr["p_static"][i])) - (ekf.frame.alt0 - p[2])
        r = np.array([x for x, _, _ in ekf.measurement_rows(kf)])
        assert np.allclose(r, 0.0, atol=1e-9), r


def test_accuracy_on_a_turbulent_flight_beats_the_papers_figures(ekf_log, windy_flight):
    """Section V of the paper: its filter reaches 0.15 m/s horizontal and 1 m/s vertical velocity error in
    the climb and 1-2 deg of pitch; on 60 s of moderate turbulence with the realistic instruments this
    implementation is inside those figures from 20 s on."""
    est = NavEkf(ekf_log).run()
    m = estimate_metrics(est.columns, windy_flight.truth, t_from=20.0)
    assert np.hypot(m["vn_rmse"], m["ve_rmse"]) < 0.15 and m["vd_rmse"] < 1.0, m
    assert m["pitch_rmse_deg"] < 1.0 and m["roll_rmse_deg"] < 1.0 and m["yaw_rmse_deg"] < 2.0, m
    assert m["alt_rmse"] < 3.0, m
    assert np.all(np.isnan(est.columns["tas"]))  # a navigation filter: no air data


def test_no_gps_fix_is_a_clear_error(ekf_log):
    from airtwin.sensors.formats.flightlog import FlightLogError
    bad = dataclasses.replace(ekf_log, streams={**ekf_log.streams,
                                                "gps": {k: v[:0] for k, v in ekf_log.streams["gps"].items()}})
    with pytest.raises(FlightLogError, match="GPS"):
        NavEkf(bad)
