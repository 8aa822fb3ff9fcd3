"""graph/keyframes.py helpers shared by the smoother and the paper's EKF."""
import numpy as np
import pytest

from airtwin.graph.keyframes import Keyframe, start_fix
from airtwin.sensors.formats.flightlog import FlightLogError


def test_start_fix_needs_a_gps_fix_and_a_magnetometer():
    """Both navigation filters start from the first GPS fix and a magnetometer reading (TRIAD): without
    either, one clear error naming the filter."""
    bare = [Keyframe(t=0.1 * i, imu_index=i) for i in range(3)]
    with pytest.raises(FlightLogError, match="no GPS fix in the log: the EKF needs one"):
        start_fix(bare, "/log", "EKF")
    fix = Keyframe(t=0.2, imu_index=2, gps={"ned": np.zeros(3), "vel": np.zeros(3)})
    with pytest.raises(FlightLogError, match="no magnetometer stream"):
        start_fix(bare[:2] + [fix], "/log", "estimator")
    mag = Keyframe(t=0.3, imu_index=3, mag=np.array([2e4, 0.0, 4e4]))
    first, m = start_fix(bare[:2] + [fix, mag], "/log", "estimator")
    assert first is fix and m[2] == 4e4


def test_air_data_are_moved_back_by_their_channels_lag(tmp_path):
    """A vane behind a first-order channel (bandwidth 10 Hz: 16 ms of lag) reports alpha late; the
    keyframes take each sample at its time less the lag (meta.toml), so a keyframe's window mean lines
    up with the true vane angle during a 3-2-1-1, where alpha moves 5-10 deg/s; without the shift it is
    off by lag x alphadot."""
    import copy
    import dataclasses

    from airtwin.dynamics.scenario import load_scenario
    from airtwin.dynamics.simulate import simulate
    from airtwin.graph.keyframes import build_keyframes, channel_lag
    from airtwin.sensors.formats.flightlog import read_log, write_flight
    from airtwin.sensors.suite import load_suite, measure_flight
    from airtwin.sensors.vanes import vane_angles

    suite = load_suite("realistic")  # its vanes without noise, so that the lag shows
    quiet = dataclasses.replace(suite.vanes.alpha, noise_std=0.0)
    suite = dataclasses.replace(suite, vanes=dataclasses.replace(suite.vanes, alpha=quiet, beta=quiet))
    sc = load_scenario("excitation")
    fl = simulate(dataclasses.replace(sc, duration=40.0, plan=tuple(s for s in sc.plan if s.t <= 40.0)))
    write_flight(tmp_path, fl, measure_flight(fl, suite, [], seed=3))
    log = read_log(tmp_path)
    assert channel_lag(log.meta, "vanes") == pytest.approx(1.0 / suite.vanes.alpha.bandwidth)
    assert channel_lag({}, "vanes") == 0.0
    delayed = {"sensors": {"config": {"pitot": {"channel": {"bandwidth": 50.0, "delay_samples": 2, "sample_time": 0.02}}}}}
    assert channel_lag(delayed, "pitot") == pytest.approx(0.02 + 0.04)   # the lag and the output delay
    truth_alpha, _ = vane_angles(fl.truth, suite.vanes)

    def error(lg):
        kfs, _ = build_keyframes(lg)
        t = np.array([kf.t for kf in kfs if kf.alpha is not None])
        a = np.array([kf.alpha for kf in kfs if kf.alpha is not None])
        return float(np.sqrt(np.mean((a - np.interp(t, fl.truth["t"], truth_alpha)) ** 2)))

    unshifted = copy.copy(log)
    unshifted.meta = copy.deepcopy(log.meta)
    for ax in ("alpha", "beta"):
        unshifted.meta["sensors"]["config"]["vanes"][ax]["bandwidth"] = float("inf")
    assert error(log) < 0.5 * error(unshifted), (error(log), error(unshifted))  # 0.09 against 0.30 mrad


def test_propeller_speeds_reach_the_keyframes_and_a_propeller_twin_needs_them(tmp_path, paper_flight):
    """Each keyframe holds the engine stream's window means, engine by engine; an aircraft whose thrust
    comes from them (propulsion kind 'propeller') on a log without engine.csv is one clear error, in the
    estimator and in identify, and fine without the twin."""
    import dataclasses

    from airtwin.dynamics.aircraft import Propulsion, load_aircraft
    from airtwin.graph.config import EstimatorConfig
    from airtwin.graph.estimator import Estimator
    from airtwin.graph.keyframes import build_keyframes
    from airtwin.identification import IdentifyConfig, IdentifyError, samples_from_log
    from airtwin.sensors.formats.flightlog import read_log, write_flight, write_stream
    from airtwin.sensors.suite import load_suite, measure_flight

    fl = dataclasses.replace(paper_flight, truth={k: v[:2001] for k, v in paper_flight.truth.items()})
    write_flight(tmp_path, fl, measure_flight(fl, load_suite("realistic"), seed=1))
    prop = dataclasses.replace(load_aircraft("navion-nelson"),
                               propulsion=Propulsion(kind="propeller", diameter=2.0, ct0=0.1, ct1=-0.1))
    lg = read_log(tmp_path)
    with pytest.raises(FlightLogError, match="no engine.csv"):
        Estimator(lg, prop, EstimatorConfig())
    with pytest.raises(IdentifyError, match="no engine.csv"):
        samples_from_log(lg, prop, IdentifyConfig())
    Estimator(lg, prop, EstimatorConfig(use_twin=False))
    t = np.arange(0.0, 20.0, 0.02)
    write_stream(tmp_path, "engine", {"t": t, "prop_speed_1": 200.0 + t, "prop_speed_2": 210.0 - t})
    kfs, _ = build_keyframes(read_log(tmp_path))
    k = kfs[50]
    inside = (t >= k.t - 0.05) & (t < k.t + 0.05)
    assert k.prop_speed == pytest.approx((np.mean(200.0 + t[inside]), np.mean(210.0 - t[inside])), abs=1e-9)
    assert kfs[-1].t > 19.9 and all(kf.prop_speed is not None for kf in kfs[:-3])
    # the engine stream against the aircraft: one column per engine, speeds in rad/s
    with pytest.raises(FlightLogError, match="2 propeller speed column\\(s\\), the aircraft has 1 engine"):
        Estimator(read_log(tmp_path), prop, EstimatorConfig())
    twin = dataclasses.replace(prop, propulsion=dataclasses.replace(prop.propulsion, engines=2))
    Estimator(read_log(tmp_path), twin, EstimatorConfig())
    write_stream(tmp_path, "engine", {"t": t, "prop_speed_1": 2400.0 + t, "prop_speed_2": 2400.0 - t})  # rpm
    with pytest.raises(FlightLogError, match="prop_speed_1: .* beyond Mach 1.2 \\(wrong unit"):
        Estimator(read_log(tmp_path), twin, EstimatorConfig())


def test_the_simulator_refuses_a_propeller_aircraft_clearly():
    from airtwin.dynamics.aircraft import load_aircraft
    from airtwin.dynamics.config import ConfigError
    from airtwin.dynamics.eom import Airframe
    with pytest.raises(ConfigError, match="propulsion.kind: 'propeller' .* JSBSim engine"):
        Airframe(load_aircraft("jsbsim-c172p"))
    Airframe(load_aircraft("jsbsim-c172p-power"))
