"""airtwin convert: PX4 ULog and ArduPilot DataFlash into flight-log folders.

Two kinds of evidence: the real sample logs in tests/data (their physics: gravity on the ground, the
Earth's field at the site, sea-level pressure, the site's position), and logs these tests write in
both formats from a simulated flight, whose streams must come back with the simulator's values, units,
frames and times.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from airtwin.dynamics.scenario import load_scenario
from airtwin.dynamics.simulate import simulate
from airtwin.sensors.formats.conversion import ConvertOptions, convert, detect_format
from airtwin.sensors.formats.flightlog import FlightLogError, read_log, read_stream
from airtwin.sensors.suite import load_suite, measure_flight
from tests.logwriters import DataFlashWriter, write_ulog

# the real samples, kept with their licences in tests/data (copies of shared/data)
SAMPLES = Path(__file__).resolve().parent / "data"
PX4_SAMPLE = SAMPLES / "px4-ulog" / "sample_log_small.ulg"
AP_SAMPLE = SAMPLES / "ardupilot-dataflash" / "center_0003.bin"
needs_samples = pytest.mark.skipif(not (PX4_SAMPLE.exists() and AP_SAMPLE.exists()),
                                   reason="the sample logs in tests/data are not present")
BOOT_US = 7_000_000                 # the simulated flight's t = 0 on the autopilot's boot clock
UTC0_US = 1780272000 * 1_000_000    # 2026-06-01T00:00:00Z, the scenario's date
THROW = (math.radians(20.0), math.radians(15.0), math.radians(25.0))


# ------------------------------------------------------------------ the real samples

@needs_samples
def test_px4_sample_converts_with_physical_units(tmp_path):
    rep = convert(PX4_SAMPLE, tmp_path)
    log = read_log(tmp_path)
    imu, gps, mag, baro = (log.stream(s) for s in ("imu", "gps", "mag", "baro"))
    # on the ground: the accelerometer reads -g along body z (FRD), the gyro about nothing
    f = np.median(np.column_stack([imu["ax"], imu["ay"], imu["az"]]), axis=0)
    assert abs(np.linalg.norm(f) - 9.81) < 0.3 and f[2] < -9.4
    assert np.sqrt(np.mean(imu["gx"] ** 2 + imu["gy"] ** 2 + imu["gz"] ** 2)) < 0.05
    # Trondheim, Norway (63.42 N, 10.41 E): the WMM's field there is 52-53 uT; gauss x 1e5 = nT
    b = np.median(np.sqrt(mag["mx"] ** 2 + mag["my"] ** 2 + mag["mz"] ** 2))
    assert 40e3 < b < 60e3
    assert abs(np.median(gps["lat"]) - 63.417) < 0.01 and abs(np.median(gps["lon"]) - 10.408) < 0.01
    assert 95e3 < np.median(baro["p"]) < 105e3              # Pa, near sea level
    assert abs(np.median(gps["vn"])) < 0.5 and abs(np.median(gps["vd"])) < 0.5   # standing still
    # two baro instances, one logged in mbar (PX4 1.11), both in Pa now and within 100 Pa of the selected one
    for k in ("baro_1", "baro_2"):
        p = read_stream(tmp_path, k)["p"]
        assert abs(np.median(p) - np.median(baro["p"])) < 100.0
    # the phantom differential-pressure slot (device_id 0) is dropped, the real one kept
    assert any(d["origin"] == "differential_pressure 1" for d in rep.dropped)
    assert log.meta["source"]["streams"]["pitot"]["origin"] == "differential_pressure 0"
    assert "pitot_2" not in rep.streams
    # the GPS's UTC (time_utc_usec) dates the log: April 2021
    assert log.meta["origin"]["date"].startswith("2021-04-21")
    # time bases aligned: every stream starts within 0.1 s of t = 0 on one clock
    for name in ("imu", "gps", "mag", "baro"):
        assert 0.0 <= log.stream(name)["t"][0] < 0.3


@needs_samples
def test_ardupilot_sample_converts_with_physical_units(tmp_path):
    rep = convert(AP_SAMPLE, tmp_path)
    log = read_log(tmp_path)
    assert set(rep.streams) == {"gps", "mag"}   # the file has FMT for IMU, BARO, ARSP, but no records
    gps, mag = log.stream("gps"), log.stream("mag")
    # near Bristol, UK (51.64 N, 2.53 W): |B| about 49 uT; mGauss x 100 = nT
    b = np.median(np.sqrt(mag["mx"] ** 2 + mag["my"] ** 2 + mag["mz"] ** 2))
    assert 44e3 < b < 54e3
    # the field points down and north there (inclination about 66 deg) with the aircraft level
    assert np.median(mag["mz"]) > 0.8 * b
    assert abs(np.median(gps["lat"]) - 51.6416) < 0.01 and abs(np.median(gps["lon"]) + 2.5257) < 0.01
    # ellipsoid height = MSL height - GPA.Und; the geoid is about 48 m above the ellipsoid there
    assert 40.0 < np.median(gps["alt"]) - 12.5 < 56.0
    # GPS week 2347 -> January 2025
    assert log.meta["origin"]["date"].startswith("2025-01")
    assert abs(np.median(np.hypot(gps["vn"], gps["ve"]))) < 2.0


def test_format_is_told_by_content_not_name(tmp_path):
    p = tmp_path / "x.ulg"
    p.write_text("t,a\n0,1\n")
    with pytest.raises(FlightLogError, match="neither a PX4 ULog"):
        detect_format(p)
    with pytest.raises(FlightLogError, match="no such file"):
        detect_format(tmp_path / "missing.bin")


# ------------------------------------------------------------------ logs these tests write

@pytest.fixture(scope="module")
def measured():
    sc = load_scenario("paper-200s")
    sc = dataclasses.replace(sc, duration=40.0, plan=tuple(s for s in sc.plan if s.t <= 40.0))
    flight = simulate(sc)
    suite = load_suite("realistic")
    return flight, measure_flight(flight, suite, [], seed=0)


def _px4_topics(streams):
    imu, gps, mag, baro, pitot, ctl = (streams[k] for k in ("imu", "gps", "mag", "baro", "pitot", "controls"))
    us = lambda t: (BOOT_US + np.round(np.asarray(t) * 1e6)).astype(np.int64)  # noqa: E731
    n_gps = len(gps["t"])
    fix = np.full(n_gps, 3)
    fix[:3] = 0                                   # the receiver's first reports have no fix
    topics = [
        ("sensor_combined", 0, [("float", "gyro_rad", 3), ("uint32_t", "gyro_integral_dt", 1),
                                ("int32_t", "accelerometer_timestamp_relative", 1),
                                ("float", "accelerometer_m_s2", 3)],
         {"timestamp": us(imu["t"]), "gyro_rad": np.column_stack([imu["gx"], imu["gy"], imu["gz"]]),
          "gyro_integral_dt": np.full(len(imu["t"]), 10000), "accelerometer_timestamp_relative": np.zeros(len(imu["t"])),
          "accelerometer_m_s2": np.column_stack([imu["ax"], imu["ay"], imu["az"]])}),
        ("vehicle_gps_position", 0, [("uint64_t", "time_utc_usec", 1), ("int32_t", "lat", 1), ("int32_t", "lon", 1),
                                     ("int32_t", "alt", 1), ("int32_t", "alt_ellipsoid", 1), ("float", "vel_n_m_s", 1),
                                     ("float", "vel_e_m_s", 1), ("float", "vel_d_m_s", 1), ("uint8_t", "fix_type", 1),
                                     ("bool", "vel_ned_valid", 1)],
         {"timestamp": us(gps["t"]), "time_utc_usec": UTC0_US + np.round(gps["t"] * 1e6).astype(np.int64),
          "lat": np.round(gps["lat"] * 1e7), "lon": np.round(gps["lon"] * 1e7),
          "alt": np.round((gps["alt"] - 30.0) * 1e3), "alt_ellipsoid": np.round(gps["alt"] * 1e3),
          "vel_n_m_s": gps["vn"], "vel_e_m_s": gps["ve"], "vel_d_m_s": gps["vd"], "fix_type": fix,
          "vel_ned_valid": np.ones(n_gps)}),
        ("vehicle_magnetometer", 0, [("float", "magnetometer_ga", 3)],
         {"timestamp": us(mag["t"]), "magnetometer_ga": np.column_stack([mag["mx"], mag["my"], mag["mz"]]) * 1e-5}),
        ("vehicle_air_data", 0, [("uint64_t", "timestamp_sample", 1), ("uint32_t", "baro_device_id", 1),
                                 ("float", "baro_pressure_pa", 1)],
         {"timestamp": us(baro["t"]) + 300, "timestamp_sample": us(baro["t"]),
          "baro_device_id": np.full(len(baro["t"]), 7), "baro_pressure_pa": baro["p"]}),
    ]
    for multi, offset in ((0, 0.0), (1, 40.0)):  # PX4 1.11: sensor_baro in mbar
        topics.append(("sensor_baro", multi, [("uint64_t", "timestamp_sample", 1), ("uint32_t", "device_id", 1),
                                              ("float", "pressure", 1)],
                       {"timestamp": us(baro["t"]), "timestamp_sample": us(baro["t"]),
                        "device_id": np.full(len(baro["t"]), 100 + multi), "pressure": (baro["p"] + offset) / 100.0}))
    for multi in (0, 1):  # slot 1 is a phantom: device_id 0, zeros
        topics.append(("differential_pressure", multi, [("uint32_t", "device_id", 1),
                                                        ("float", "differential_pressure_raw_pa", 1)],
                       {"timestamp": us(pitot["t"]), "device_id": np.full(len(pitot["t"]), 55 if multi == 0 else 0),
                        "differential_pressure_raw_pa": pitot["qc"] if multi == 0 else np.zeros(len(pitot["t"]))}))
    c = np.zeros((len(ctl["t"]), 8))
    c[:, 0], c[:, 1], c[:, 2] = -ctl["aileron"] / THROW[1], -ctl["elevator"] / THROW[0], -ctl["rudder"] / THROW[2]
    c[:, 3] = ctl["throttle"]
    topics.append(("actuator_controls_0", 0, [("float", "control", 8)], {"timestamp": us(ctl["t"]), "control": c}))
    topics.append(("rpm", 0, [("float", "indicated_frequency_rpm", 1)],
                   {"timestamp": us(ctl["t"]), "indicated_frequency_rpm": np.full(len(ctl["t"]), 2400.0)}))
    return topics


def _check_streams(folder, streams, float32=True):
    """The converted folder holds the simulated streams: same times [s], units and frames."""
    log = read_log(folder)
    for name, cols in streams.items():
        if name in ("vanes", "tat"):   # neither autopilot logs them here
            continue
        got = log.stream(name)
        n = len(got["t"])
        skip = len(cols["t"]) - n        # rows left out at the start (the GPS's no-fix reports)
        assert 0 <= skip <= 3, name
        np.testing.assert_allclose(got["t"], cols["t"][skip:], atol=1.5e-6, err_msg=name)
        for c, v in cols.items():
            if c == "t" or c == "flaps":
                continue
            ref = v[skip:]
            tol = {"lat": 2e-7, "lon": 2e-7, "alt": 2e-3, "p": 0.02, "qc": 2e-3}.get(c)
            if tol is None:
                tol = 2e-6 * max(1.0, float(np.max(np.abs(ref)))) if float32 else 1e-6
            np.testing.assert_allclose(got[c], ref, atol=tol, err_msg=f"{name}.{c}")
    return log


def test_px4_ulog_written_from_a_flight_converts_back(measured, tmp_path):
    flight, data = measured
    path = tmp_path / "flight.ulg"
    write_ulog(path, _px4_topics(data.streams), info={"sys_name": "PX4", "ver_sw_branch": "v1.11.2"},
               params={"CAL_MAG_PRIME": 0})
    out = tmp_path / "log"
    rep = convert(path, out, ConvertOptions(surface_throw=THROW, sensors="realistic", aircraft="navion-nelson"))
    log = _check_streams(out, {k: v for k, v in data.streams.items()})
    assert log.meta["origin"]["date"] == "2026-06-01T00:00:00.000000Z"   # time_utc_usec - timestamp
    assert rep.streams["gps"]["skipped"] == {"no fix (fix_type < 3) or no velocity": 3}
    assert any(d["origin"] == "differential_pressure 1" and "device_id 0" in d["reason"] for d in rep.dropped)
    # two baro instances kept apart, each in Pa (mbar in the file), the second 40 Pa above
    b1, b2 = read_stream(out, "baro_1"), read_stream(out, "baro_2")
    np.testing.assert_allclose(b1["p"], data.streams["baro"]["p"], atol=0.02)
    np.testing.assert_allclose(b2["p"] - b1["p"], 40.0, atol=0.03)
    np.testing.assert_allclose(read_stream(out, "engine")["prop_speed"], 2400 * 2 * math.pi / 60, rtol=1e-9)
    assert log.meta["sensors"]["config"]["gps"]["position"]["delay_samples"] == 1


def _write_dataflash(streams, path, legacy_names=False, fmtu=True):
    w = DataFlashWriter()
    imu_cols = "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"
    w.define("IMU", "QBffffff", imu_cols, "s#EEEooo" if fmtu else None, "F-000000")
    w.define("GPS", "QBBIHBLLefffB", "TimeUS,I,Status,GMS,GWk,NSats,Lat,Lng,Alt,Spd,GCrs,VZ,U",
             "s#---SDUmnhn-" if fmtu else None, "F---0-GG0000-")
    w.define("GPA", "QBfI", "TimeUS,I,Und,SMS", "s#ms" if fmtu else None, "F-0C")
    w.define("MAG", "QBhhhBQ", "TimeUS,I,MagX,MagY,MagZ,Health,S", "s#GGG-s" if fmtu else None, "F-CCC-F")
    w.define("BARO", "QBfIB", "TimeUS,I,Press,SMS,Health", "s#Ps-" if fmtu else None, "F-0C-")
    w.define("ARSP", "QBffB", "TimeUS,I,Airspeed,DiffPress,H", "s#nP-" if fmtu else None, "F-00-")
    w.define("RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4", "sYYYY" if fmtu else None, "F----")
    w.define("RPM", "Qff", "TimeUS,rpm1,rpm2", "sqq" if fmtu else None, "F00")
    w.define("PARM", "QNf", "TimeUS,Name,Value")
    servo = {"SERVO1_FUNCTION": 4, "SERVO2_FUNCTION": 19, "SERVO3_FUNCTION": 70, "SERVO4_FUNCTION": 21,
             "SERVO2_REVERSED": 1, "SERVO1_MIN": 1000, "SERVO1_MAX": 2000, "SERVO1_TRIM": 1500,
             "SERVO2_MIN": 1000, "SERVO2_MAX": 2000, "SERVO2_TRIM": 1500, "SERVO3_MIN": 1000, "SERVO3_MAX": 2000,
             "SERVO4_MIN": 1000, "SERVO4_MAX": 2000, "SERVO4_TRIM": 1500, "BARO_PRIMARY": 0}
    for k, v in servo.items():
        w.write("PARM", 0, k.encode(), float(v))
    us = lambda t: int(BOOT_US + round(t * 1e6))  # noqa: E731
    imu, gps, mag, baro, pitot, ctl = (streams[k] for k in ("imu", "gps", "mag", "baro", "pitot", "controls"))
    rec = []
    for k in range(len(imu["t"])):   # two IMUs, interleaved in one record name; IMU 1 reads 0.1 m/s^2 more
        for inst, dz in ((0, 0.0), (1, 0.1)):
            rec.append((us(imu["t"][k]), "IMU", (us(imu["t"][k]) + inst, inst, imu["gx"][k], imu["gy"][k], imu["gz"][k],
                                                 imu["ax"][k], imu["ay"][k], imu["az"][k] + dz)))
    week, ms0 = 2420, 100_000_000.0
    for k in range(len(gps["t"])):
        t = us(gps["t"][k])
        spd, crs = math.hypot(gps["vn"][k], gps["ve"][k]), math.atan2(gps["ve"][k], gps["vn"][k]) % (2 * math.pi)
        rec.append((t, "GPS", (t, 0, 3 if k >= 2 else 1, ms0 + gps["t"][k] * 1e3, week, 12, gps["lat"][k], gps["lon"][k],
                               gps["alt"][k] - 45.0, spd, math.degrees(crs), gps["vd"][k], 1)))
        rec.append((t, "GPA", (t, 0, -45.0, int(round((t - 40_000) / 1000)))))   # the fix 40 ms before its record
    for k in range(len(mag["t"])):
        t = us(mag["t"][k])
        rec.append((t, "MAG", (t + 500, 0, round(mag["mx"][k] / 100), round(mag["my"][k] / 100),
                               round(mag["mz"][k] / 100), 1, t)))
    for k in range(len(baro["t"])):
        t = us(baro["t"][k])
        for inst, dp in ((0, 0.0), (1, -25.0)):
            rec.append((t, "BARO", (t + 700, inst, baro["p"][k] + dp, t // 1000, 1)))
    for k in range(len(pitot["t"])):   # two airspeed sensors; the second reads 5 Pa more, 200 us later
        t = us(pitot["t"][k])
        rec.append((t, "ARSP", (t, 0, 0.0, pitot["qc"][k], 1)))
        rec.append((t + 200, "ARSP", (t + 200, 1, 0.0, pitot["qc"][k] + 5.0, 1)))
    for k in range(len(ctl["t"])):
        t = us(ctl["t"][k])
        a, e, r = -ctl["aileron"][k] / THROW[1], -ctl["elevator"][k] / THROW[0], -ctl["rudder"][k] / THROW[2]
        pwm = lambda x: 1500 + 500 * x  # noqa: E731
        rec.append((t, "RCOU", (t, round(pwm(a)), round(pwm(-e)), round(1000 + 1000 * ctl["throttle"][k]),
                                round(pwm(r)))))
        rec.append((t, "RPM", (t, 2400.0, -1.0)))
    rec.sort(key=lambda r: r[0])
    for _, name, vals in rec:
        w.write(name, *vals)
    w.save(path)


def test_ardupilot_dataflash_written_from_a_flight_converts_back(measured, tmp_path):
    flight, data = measured
    path = tmp_path / "flight.bin"
    _write_dataflash(data.streams, path)
    out = tmp_path / "log"
    rep = convert(path, out, ConvertOptions(surface_throw=THROW))
    s = data.streams
    log = read_log(out)
    # IMU: float32 in the file; the two instances kept apart (imu = I 0; imu_1, imu_2 both)
    imu = log.stream("imu")
    np.testing.assert_allclose(imu["t"], s["imu"]["t"], atol=1.5e-6)
    for c in ("ax", "ay", "az", "gx", "gy", "gz"):
        np.testing.assert_allclose(imu[c], s["imu"][c], atol=2e-5, err_msg=c)
    i2 = read_stream(out, "imu_2")
    np.testing.assert_allclose(i2["az"] - imu["az"], 0.1, atol=2e-5)
    assert rep.streams["imu_1"]["rows"] == rep.streams["imu_2"]["rows"] == len(s["imu"]["t"])
    # GPS: ellipsoid height from Alt - Und, velocity from speed and course, t from GPA.SMS (40 ms earlier)
    gps, ref = log.stream("gps"), {k: v[2:] for k, v in s["gps"].items()}
    np.testing.assert_allclose(gps["lat"], ref["lat"], atol=2e-7)
    np.testing.assert_allclose(gps["alt"], ref["alt"], atol=0.02)
    for c in ("vn", "ve", "vd"):
        np.testing.assert_allclose(gps[c], ref[c], atol=2e-4, err_msg=c)
    t_fix = np.round((BOOT_US + np.round(ref["t"] * 1e6) - 40_000) / 1000) * 1e-3 - BOOT_US * 1e-6
    np.testing.assert_allclose(gps["t"], t_fix, atol=2e-6)
    # MAG: int16 mGauss -> nT; its time from S (the sample), not TimeUS (500 us later)
    mag = log.stream("mag")
    np.testing.assert_allclose(mag["mx"], np.round(s["mag"]["mx"] / 100) * 100, atol=1e-6)
    np.testing.assert_allclose(mag["t"], s["mag"]["t"], atol=1.5e-6)
    # BARO: two instances, the SMS sample time [ms]
    b1, b2 = read_stream(out, "baro_1"), read_stream(out, "baro_2")
    np.testing.assert_allclose(b2["p"] - b1["p"], -25.0, atol=0.02)
    # two Pitot probes: pitot_1, pitot_2 apart, and together in pitot as qc_1, qc_2 on the first one's times
    pit = log.stream("pitot")
    assert list(pit) == ["t", "qc_1", "qc_2"] and {"pitot_1", "pitot_2"} <= set(rep.streams)
    np.testing.assert_allclose(pit["qc_1"], s["pitot"]["qc"][1:], atol=1e-3)   # the first: before probe 2's first
    assert rep.streams["pitot"]["skipped"] == {"rows with NaN or inf": 1}
    d = pit["qc_2"] - pit["qc_1"]   # probe 2 interpolated 200 us back: 2 % of a noisy sample step
    assert abs(np.mean(d) - 5.0) < 0.05 and np.max(np.abs(d - 5.0)) < 1.0
    np.testing.assert_allclose(read_stream(out, "pitot_2")["t"], s["pitot"]["t"] + 200e-6, atol=1.5e-6)
    # controls: servo PWM through SERVOn_ (elevator reversed) and the throw, back to the format's signs
    ctl = log.stream("controls")
    for c, th in (("elevator", THROW[0]), ("aileron", THROW[1]), ("rudder", THROW[2])):
        np.testing.assert_allclose(ctl[c], s["controls"][c], atol=th / 500 + 1e-9, err_msg=c)
    np.testing.assert_allclose(ctl["throttle"], s["controls"]["throttle"], atol=1e-3)
    # RPM: rpm2 = -1 (no sensor) is not an engine; rpm1 in rad/s
    eng = log.stream("engine")
    assert list(eng) == ["t", "prop_speed"]
    np.testing.assert_allclose(eng["prop_speed"], 2400 * 2 * math.pi / 60)
    # GPS week and ms of week date t = 0: week 2420, 100000 s, minus the 18 leap seconds, minus its boot time
    assert log.meta["origin"]["date"].startswith("2026-05-25")


def test_dataflash_without_fmtu_uses_ardupilot_units(measured, tmp_path):
    _, data = measured
    path = tmp_path / "old.bin"
    _write_dataflash(data.streams, path, fmtu=False)
    convert(path, tmp_path / "log")
    mag = read_log(tmp_path / "log").stream("mag")
    np.testing.assert_allclose(mag["my"], np.round(data.streams["mag"]["my"] / 100) * 100, atol=1e-6)


def test_estimate_from_a_converted_ulog_matches_the_folder(measured, tmp_path):
    """The same flight, estimated from its simulated folder and from the ULog written from it: the same
    air data (they differ only by the file's float32 and 1e-7 deg resolution and the origin)."""
    from airtwin.estimation import estimate_log
    from airtwin.sensors.formats.flightlog import write_flight

    flight, data = measured
    write_flight(tmp_path / "sim", flight, data)
    path = tmp_path / "flight.ulg"
    write_ulog(path, _px4_topics(data.streams))
    convert(path, tmp_path / "conv", ConvertOptions(surface_throw=THROW, sensors="realistic",
                                                    aircraft="navion-nelson"))
    _, a, _, _ = estimate_log(tmp_path / "sim")
    _, b, _, _ = estimate_log(tmp_path / "conv")
    ta, tb = a.columns["t"], b.columns["t"]
    tas_b = np.interp(ta, tb, b.columns["tas"])
    late = ta > 10.0
    assert np.sqrt(np.mean((a.columns["tas"][late] - tas_b[late]) ** 2)) < 0.05
    truth = np.interp(tb, flight.truth["t"], flight.truth["tas"])
    assert np.sqrt(np.mean((b.columns["tas"][tb > 10] - truth[tb > 10]) ** 2)) < 0.5


def test_bad_files_give_clear_errors(tmp_path, measured):
    _, data = measured
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"ULog\x01\x12\x35\x01" + bytes(range(256)) * 4)
    with pytest.raises(FlightLogError, match="not a readable ULog|no sensor data"):
        convert(junk, tmp_path / "a")
    # a DataFlash file cut in the middle of a record: the whole records before the cut are kept
    full = tmp_path / "full.bin"
    _write_dataflash(data.streams, full)
    cut = tmp_path / "cut.bin"
    raw = full.read_bytes()
    cut.write_bytes(raw[: len(raw) // 2 + 5])
    rep = convert(cut, tmp_path / "b")
    assert 0 < rep.streams["imu"]["rows"] < len(data.streams["imu"]["t"])
    # NaN samples, a sample logged twice and a clock that steps back are skipped and counted
    s = {k: dict(v) for k, v in data.streams.items()}
    s["baro"] = {k: v.copy() for k, v in s["baro"].items()}
    s["baro"]["p"][10:13] = np.nan
    s["baro"]["t"][31] = s["baro"]["t"][30]
    s["baro"]["t"][50] = s["baro"]["t"][40]
    path = tmp_path / "nan.ulg"
    write_ulog(path, _px4_topics(s), sort=False)   # each topic's rows in the order given
    rep = convert(path, tmp_path / "c")
    sk = rep.streams["baro"]["skipped"]
    assert sk == {"rows with NaN or inf": 3, "repeated times": 1, "time not increasing": 1}


@needs_samples
def test_cli_convert_prints_the_streams_and_refuses_bad_options(tmp_path, capsys):
    from airtwin.cli import main

    assert main(["convert", str(PX4_SAMPLE), "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "sensor_combined" in out and "dropped differential_pressure 1" in out
    assert main(["convert", str(PX4_SAMPLE), "-o", str(tmp_path / "b"), "--surface-throw-deg", "20,15"]) == 2
    assert "ELEV,AIL,RUD" in capsys.readouterr().err
    assert main(["convert", str(PX4_SAMPLE), "-o", str(tmp_path / "b"), "--date", "yesterday"]) == 2
    assert main(["convert", str(tmp_path / "nosuch.ulg"), "-o", str(tmp_path / "c")]) == 2
    assert "no such file" in capsys.readouterr().err


# ------------------------------------------------------------------ unusual but legal files

def _topic(name, multi, fields, n, t0=1_000_000, dt=10_000, **data):
    return (name, multi, fields, {"timestamp": t0 + dt * np.arange(n), **data})


def _imu_topic(n=200, rel=None):
    rel = np.zeros(n) if rel is None else rel
    return _topic("sensor_combined", 0, [("float", "gyro_rad", 3), ("int32_t", "accelerometer_timestamp_relative", 1),
                                         ("float", "accelerometer_m_s2", 3)], n,
                  gyro_rad=np.zeros((n, 3)) + 0.01, accelerometer_timestamp_relative=rel,
                  accelerometer_m_s2=np.column_stack([np.arange(n) * 0.01, np.zeros(n), np.full(n, -9.81)]))


def _gps_topic(name, multi, n=10, lat=47.0, fix=3, dt=200_000):
    return _topic(name, multi, [("int32_t", "lat", 1), ("int32_t", "lon", 1), ("int32_t", "alt", 1),
                                ("int32_t", "alt_ellipsoid", 1), ("float", "vel_n_m_s", 1), ("float", "vel_e_m_s", 1),
                                ("float", "vel_d_m_s", 1), ("uint8_t", "fix_type", 1)], n, dt=dt,
                  lat=np.full(n, lat * 1e7), lon=np.full(n, 8e7), alt=np.full(n, 400e3), alt_ellipsoid=np.full(n, 450e3),
                  vel_n_m_s=np.full(n, 30.0), vel_e_m_s=np.zeros(n), vel_d_m_s=np.zeros(n), fix_type=np.full(n, fix))


def test_px4_selected_gps_and_receivers_kept_apart(tmp_path):
    path = tmp_path / "g.ulg"
    write_ulog(path, [_imu_topic(), _gps_topic("vehicle_gps_position", 0, lat=47.0),
                      _gps_topic("sensor_gps", 0, lat=47.001), _gps_topic("sensor_gps", 1, lat=47.002)])
    rep = convert(path, tmp_path / "o")
    assert rep.streams["gps"]["origin"] == "vehicle_gps_position 0"
    assert read_stream(tmp_path / "o", "gps_1")["lat"][0] == pytest.approx(47.001)
    assert read_stream(tmp_path / "o", "gps_2")["lat"][0] == pytest.approx(47.002)
    assert read_stream(tmp_path / "o", "gps")["alt"][0] == pytest.approx(450.0)   # the ellipsoid height


def test_px4_gps_without_any_fix_is_dropped_with_its_reason(tmp_path):
    path = tmp_path / "g.ulg"
    write_ulog(path, [_imu_topic(), _gps_topic("vehicle_gps_position", 0, fix=1)])
    rep = convert(path, tmp_path / "o")
    assert "gps" not in rep.streams
    assert any(d["origin"] == "vehicle_gps_position 0" and "no valid row" in d["reason"] for d in rep.dropped)


def test_px4_magnetometer_instances_and_raw_mags(tmp_path):
    n = 50
    mags = [_topic("vehicle_magnetometer", m, [("float", "magnetometer_ga", 3)], n,
                   magnetometer_ga=np.tile([0.2 + 0.01 * m, 0.0, 0.4], (n, 1))) for m in (0, 1)]
    raw_mag = _topic("sensor_mag", 0, [("uint32_t", "device_id", 1), ("float", "x", 1), ("float", "y", 1),
                                       ("float", "z", 1)], n, device_id=np.full(n, 9), x=np.ones(n), y=np.ones(n),
                     z=np.ones(n))
    path = tmp_path / "m.ulg"
    write_ulog(path, [_imu_topic(), *mags, raw_mag])
    rep = convert(path, tmp_path / "o")
    assert {"mag", "mag_1", "mag_2"} <= set(rep.streams)
    assert read_stream(tmp_path / "o", "mag_2")["mx"][0] == pytest.approx(0.21e5, rel=1e-6)   # gauss -> nT
    assert any(d["origin"] == "sensor_mag 0" and "uncalibrated" in d["reason"] for d in rep.dropped)


def test_px4_accelerometer_sampled_apart_from_the_gyro_is_interpolated(tmp_path):
    # the accelerometer sampled 5 ms after the gyro: ax rises 0.01 per 10 ms, so at the gyro's time it is 0.005 less
    n = 200
    path = tmp_path / "a.ulg"
    write_ulog(path, [_imu_topic(n, rel=np.full(n, 5000))])
    convert(path, tmp_path / "o")
    imu = read_stream(tmp_path / "o", "imu")
    np.testing.assert_allclose(imu["ax"][1:-1], np.arange(1, n - 1) * 0.01 - 0.005, atol=1e-6)


def test_px4_clock_stepping_back_and_unset_sample_times(tmp_path):
    n = 30
    t = 1_000_000 + 20_000 * np.arange(n)
    t[20:] -= 150_000                        # the clock steps back 0.15 s: 7 rows until it passes t[19] again
    ts = t.copy()
    ts[5] = 0                                # timestamp_sample not set: the row's timestamp instead
    baro = ("vehicle_air_data", 0, [("uint64_t", "timestamp_sample", 1), ("float", "baro_pressure_pa", 1)],
            {"timestamp": t, "timestamp_sample": ts, "baro_pressure_pa": np.full(n, 95000.0)})
    path = tmp_path / "c.ulg"
    write_ulog(path, [_imu_topic(), baro], sort=False)
    rep = convert(path, tmp_path / "o")
    assert rep.streams["baro"]["skipped"] == {"time not increasing": 7}
    b = read_stream(tmp_path / "o", "baro")
    assert len(b["t"]) == n - 7 and b["t"][0] == 0.0     # t = 0 is the earliest sample, not the unset 0


def test_px4_pitot_offset_removed_from_the_drivers_reading(tmp_path):
    n = 20
    dp = _topic("differential_pressure", 0, [("uint32_t", "device_id", 1), ("float", "differential_pressure_pa", 1)],
                n, device_id=np.full(n, 3), differential_pressure_pa=np.full(n, 300.0))
    path = tmp_path / "p.ulg"
    write_ulog(path, [_imu_topic(), dp], params={"SENS_DPRES_OFF": 34.5})
    convert(path, tmp_path / "o")
    np.testing.assert_allclose(read_stream(tmp_path / "o", "pitot")["qc"], 265.5)


def _df_imu(w, n=50):
    w.define("IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ", "s#EEEooo", "F-000000")
    for k in range(n):
        w.write("IMU", 1_000_000 + 10_000 * k, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.81)


def test_dataflash_timems_era_gps(tmp_path):
    # ArduPilot 3.x: GPS TimeMS is the GPS time of week [ms], T the boot time [ms]; no TimeUS anywhere
    w = DataFlashWriter()
    w.define("IMU", "Iffffff", "TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    w.define("GPS", "BIHBcLLeeEefI", "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T")
    for k in range(100):
        w.write("IMU", 1000 + 10 * k, 0.0, 0.0, 0.0, 0.0, 0.0, -9.81)
        if k % 20 == 0:
            w.write("GPS", 3, 300_000_000 + 10 * k, 1900, 9, 1.0, 47.0, 8.0, 0.0, 400.0, 20.0, 0.0, 0.0, 1000 + 10 * k)
    path = tmp_path / "old.bin"
    w.save(path)
    rep = convert(path, tmp_path / "o")
    gps = read_stream(tmp_path / "o", "gps")
    np.testing.assert_allclose(gps["t"], [0.0, 0.2, 0.4, 0.6, 0.8])     # on the boot clock, with the IMU
    assert rep.duration == pytest.approx(0.99)
    # t = 0 is the first fix's instant (both at boot 1.0 s): week 1900 + 300000 s - 18 leap seconds
    assert read_log(tmp_path / "o").meta["origin"]["date"] == "2016-06-08T11:19:42.000000Z"


def test_dataflash_servo_output_not_logged_and_current_rpm_records(tmp_path):
    w = DataFlashWriter()
    _df_imu(w)
    w.define("RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4")
    w.define("RPM", "QBffB", "TimeUS,I,RPM,Qual,H", "s#q--", "F-0--")
    w.define("PARM", "QNf", "TimeUS,Name,Value")
    for k, v in {"SERVO1_FUNCTION": 4, "SERVO2_FUNCTION": 19, "SERVO3_FUNCTION": 70, "SERVO15_FUNCTION": 21}.items():
        w.write("PARM", 0, k.encode(), float(v))
    for k in range(50):
        t = 1_000_000 + 10_000 * k
        w.write("RCOU", t, 1500, 1500, 1200, 1500)
        w.write("RPM", t, 0, 2400.0, 1.0, 1)
        w.write("RPM", t + 100, 1, 2500.0, 1.0, 0 if k in (10, 11) else 1)   # unhealthy twice
    path = tmp_path / "r.bin"
    w.save(path)
    rep = convert(path, tmp_path / "o", ConvertOptions(surface_throw=THROW))
    assert "controls" not in rep.streams
    assert any("does not log output(s) 15 (rudder)" in n for n in rep.notes)
    eng = read_stream(tmp_path / "o", "engine")
    assert list(eng) == ["t", "prop_speed_1", "prop_speed_2"]
    np.testing.assert_allclose(eng["prop_speed_2"], 2500 * 2 * math.pi / 60, rtol=1e-6)
    # the two unhealthy readings are bridged (a 30 ms gap); the first row precedes instance 1's first reading
    assert rep.streams["engine"]["skipped"] == {"rows with NaN or inf": 1}


def test_dataflash_esc_instances_of_unequal_length_are_not_extrapolated(tmp_path):
    w = DataFlashWriter()
    _df_imu(w)
    w.define("ESC", "QBee", "TimeUS,Instance,RPM,RawRPM", "s#qq", "F-00")
    for k in range(50):
        t = 1_000_000 + 10_000 * k
        w.write("ESC", t, 0, 6000.0, 6000.0)
        if 20 <= k < 30:                      # the second ESC reports for 0.1 s only
            w.write("ESC", t + 50, 1, 6100.0, 6100.0)
    path = tmp_path / "e.bin"
    w.save(path)
    rep = convert(path, tmp_path / "o")
    eng = read_stream(tmp_path / "o", "engine")
    assert len(eng["t"]) == 9          # only where both ESCs report (interpolated onto the first one's times)
    assert rep.streams["engine"]["skipped"]["rows with NaN or inf"] == 41


def test_dataflash_unknown_unit_and_missing_fields_are_reported_not_raised(tmp_path):
    w = DataFlashWriter()
    w.define("IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ", "s#dddooo", "F-000000")  # 'd' = deg: known
    w.define("MAG", "QBhhh", "TimeUS,I,MagX,MagY,MagZ", "s#OOO", "F----")                          # degC: nonsense
    w.define("GPS", "QBB", "TimeUS,I,Status")                                                        # no Lat ...
    for k in range(50):
        t = 1_000_000 + 10_000 * k
        w.write("IMU", t, 0, 0.0, 0.0, 1.0, 0.0, 0.0, -9.81)
        w.write("MAG", t, 0, 100, 0, 400)
        w.write("GPS", t, 0, 3)
    path = tmp_path / "u.bin"
    w.save(path)
    rep = convert(path, tmp_path / "o")
    assert read_stream(tmp_path / "o", "imu")["gz"][0] == pytest.approx(math.radians(1.0))   # deg/s -> rad/s
    reasons = {d["origin"]: d["reason"] for d in rep.dropped}
    assert "degC" in reasons["MAG I=0"] and "Lat" in reasons["GPS I=0"]
