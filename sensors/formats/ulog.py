"""PX4 ULog reader (through pyulog): topics -> flight-log sources (sensors.formats.rawlog).

Field names come from the file's own message formats, so each stream lists the names PX4 has used
across versions and takes the first the file has. Units and frames are the flight-log folder's: PX4
logs body FRD and NED already; the conversions are gauss -> nT (x 1e5), 1e-7 deg -> deg, mm -> m,
mbar -> Pa (sensor_baro before v1.13: told apart by the value, 1e3 against 1e5), rpm -> rad/s.
The mapping table is in docs/log-conversion.md.

Time: every ULog timestamp is the same boot clock [us]; a topic's `timestamp_sample` (the instant the
sensor sampled) is used where the topic has one, its `timestamp` (when it was published) otherwise.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from airtwin.sensors.formats.flightlog import FlightLogError
from airtwin.sensors.formats.rawlog import ConvertOptions, RawLog, Source, controls_from_normalised, rpm_to_rad_s

GAUSS_TO_NT = 1.0e5
# sentinel of sensor_combined.accelerometer_timestamp_relative: no accelerometer sample with this gyro one
RELATIVE_TIMESTAMP_INVALID = 2 ** 31 - 1


def _first(data: dict, names) -> str | None:
    return next((n for n in names if n in data), None)


def _vec(data: dict, stem: str) -> list[str] | None:
    names = [f"{stem}[{i}]" for i in range(3)]
    return names if all(n in data for n in names) else None


def _time(data: dict) -> tuple[np.ndarray, str]:
    """The samples' times [us]: timestamp_sample where the topic has it (0, PX4's "not set", falls back to
    the row's timestamp), else timestamp."""
    if "timestamp_sample" not in data:
        return data["timestamp"].astype(float), "timestamp"
    ts = data["timestamp_sample"].astype(float)
    return np.where(ts > 0, ts, data["timestamp"].astype(float)), "timestamp_sample"


def read_ulog(path: Path, options: ConvertOptions = ConvertOptions()) -> RawLog:
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - a dependency of the package
        raise FlightLogError("reading PX4 ULog files needs pyulog (pip install pyulog)") from None
    chatter = io.StringIO()   # pyulog prints what it skips ("bad header ...") on stdout: kept for the notes
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            ulog = ULog(str(path))
    except Exception as exc:  # pyulog raises bare Exceptions on corrupt files
        raise FlightLogError(f"{path}: not a readable ULog file ({type(exc).__name__}: {exc})") from None
    topics: dict[str, dict[int, dict]] = {}
    for d in ulog.data_list:
        topics.setdefault(d.name, {})[d.multi_id] = d.data
    info = ulog.msg_info_dict
    firmware = " ".join(str(info[k]) for k in ("sys_name", "ver_sw_branch", "ver_hw") if k in info) or "PX4"
    raw = RawLog("px4-ulog", path, firmware, [], None)
    damage = [ln for ln in chatter.getvalue().splitlines() if any(w in ln.lower() for w in ("corrupt", "bad", "unknown"))]
    if ulog.file_corruption or damage:
        raw.notes.append("pyulog reports file corruption" + (f" ({len(damage)} message(s))" if damage else "")
                         + ": messages at the damage are missing")
    params = ulog.initial_parameters

    def sources(name, build):
        for multi, data in sorted(topics.get(name, {}).items()):
            try:
                s = build(data, multi)
            except KeyError as exc:  # a format without the fields this mapping needs
                raw.dropped.append({"origin": f"{name} {multi}", "reason": f"field {exc} not in this format"})
                continue
            if s is not None:
                raw.sources.append(s)

    # --- IMU: sensor_combined (the selected IMU, full rate); vehicle_imu per instance (integrated)
    def combined(d, multi):
        g = _vec(d, "gyro_rad")
        a = _vec(d, "accelerometer_m_s2")
        if g is None or a is None:
            raise KeyError("gyro_rad[0] / accelerometer_m_s2[0]")
        t = d["timestamp"].astype(float)
        rel = d.get("accelerometer_timestamp_relative")
        no_acc = np.zeros(len(t), bool)
        cols = {"gx": d[g[0]], "gy": d[g[1]], "gz": d[g[2]]}
        acc = [d[a[i]].astype(float) for i in range(3)]
        if rel is not None:
            ok = rel.astype(np.int64) != RELATIVE_TIMESTAMP_INVALID
            ta = t + rel.astype(float)
            no_acc = ~ok
            if np.any(rel[ok] != 0) and ok.sum() > 1:  # the accelerometer sampled at another instant
                acc = [np.interp(t, ta[ok], x[ok]) for x in acc]
        cols.update(ax=acc[0], ay=acc[1], az=acc[2])
        src = Source("imu", None, "sensor_combined", t, {k: cols[k] for k in ("ax", "ay", "az", "gx", "gy", "gz")},
                     fields={"ax": a[0], "ay": a[1], "az": a[2], "gx": g[0], "gy": g[1], "gz": g[2],
                             "t": "timestamp"})
        src.drop("no accelerometer sample", no_acc)
        return src

    sources("sensor_combined", combined)

    def vehicle_imu(d, multi):
        da, dv = _vec(d, "delta_angle"), _vec(d, "delta_velocity")
        if da is None or dv is None:
            raise KeyError("delta_angle[0]")
        t, tk = _time(d)
        dta = d["delta_angle_dt"].astype(float) * 1e-6  # [us] -> s
        dtv = d["delta_velocity_dt"].astype(float) * 1e-6
        with np.errstate(divide="ignore", invalid="ignore"):
            cols = {"ax": d[dv[0]] / dtv, "ay": d[dv[1]] / dtv, "az": d[dv[2]] / dtv,
                    "gx": d[da[0]] / dta, "gy": d[da[1]] / dta, "gz": d[da[2]] / dta}
        return Source("imu", multi, f"vehicle_imu {multi}", t, cols,
                      device_id=int(d["accel_device_id"][0]) if "accel_device_id" in d else None,
                      fields={"a": "delta_velocity / delta_velocity_dt", "g": "delta_angle / delta_angle_dt", "t": tk})

    sources("vehicle_imu", vehicle_imu)

    # --- GPS: vehicle_gps_position (the selected or blended fix) and sensor_gps per receiver (v1.13+)
    def gps(d, multi, name_gps):
        t, tk = _time(d)
        if "latitude_deg" in d:
            lat, lon = d["latitude_deg"].astype(float), d["longitude_deg"].astype(float)
            f_lat = "latitude_deg"
        else:
            lat, lon = d["lat"].astype(float) * 1e-7, d["lon"].astype(float) * 1e-7
            f_lat = "lat [1e-7 deg]"
        if "altitude_ellipsoid_m" in d:
            alt, f_alt = d["altitude_ellipsoid_m"].astype(float), "altitude_ellipsoid_m"
        elif "alt_ellipsoid" in d and np.any(d["alt_ellipsoid"] != 0):
            alt, f_alt = d["alt_ellipsoid"].astype(float) * 1e-3, "alt_ellipsoid [mm]"
        else:
            alt = (d["altitude_msl_m"].astype(float) if "altitude_msl_m" in d else d["alt"].astype(float) * 1e-3)
            f_alt = "altitude above MSL (no ellipsoid height in the log)"
            raw.notes.append(f"{name_gps} {multi}: no ellipsoid height logged: gps alt is above MSL")
        fix = d["fix_type"].astype(int)
        bad = fix < options.min_fix
        if "vel_ned_valid" in d:
            bad |= d["vel_ned_valid"] == 0
        cols = {"lat": lat, "lon": lon, "alt": alt, "vn": d["vel_n_m_s"], "ve": d["vel_e_m_s"], "vd": d["vel_d_m_s"]}
        if raw.utc_minus_boot_us is None and "time_utc_usec" in d:
            good = np.flatnonzero(~bad & (d["time_utc_usec"] > 0))
            if len(good):
                k = good[0]
                # time_utc_usec belongs to the fix, at timestamp + timestamp_time_relative
                rel = float(d["timestamp_time_relative"][k]) if "timestamp_time_relative" in d else 0.0
                raw.utc_minus_boot_us = float(d["time_utc_usec"][k]) - (float(d["timestamp"][k]) + rel)
        selected = name_gps == "vehicle_gps_position"
        src = Source("gps", None if selected and multi == 0 else multi, f"{name_gps} {multi}", t, cols,
                     device_id=int(d["device_id"][0]) if "device_id" in d else None,
                     fields={"lat": f_lat, "alt": f_alt, "vn": "vel_n_m_s", "ve": "vel_e_m_s", "vd": "vel_d_m_s",
                             "t": tk})
        src.drop(f"no fix (fix_type < {options.min_fix}) or no velocity", bad)
        return src

    def selected_gps(d, m):
        if m != 0:
            raw.dropped.append({"origin": f"vehicle_gps_position {m}", "reason": "a second selected GPS topic"})
            return None
        return gps(d, m, "vehicle_gps_position")

    sources("vehicle_gps_position", selected_gps)
    sources("sensor_gps", lambda d, m: gps(d, m, "sensor_gps"))

    # --- magnetometer: vehicle_magnetometer (selected, calibrated) and sensor_mag per instance (raw)
    def vmag(d, multi):
        v = _vec(d, "magnetometer_ga")
        if v is None:
            raise KeyError("magnetometer_ga[0]")
        t, tk = _time(d)
        return Source("mag", None if multi == 0 else multi, "vehicle_magnetometer" + (f" {multi}" if multi else ""),
                      t, {c: d[f].astype(float) * GAUSS_TO_NT for c, f in zip(("mx", "my", "mz"), v)},
                      device_id=int(d["device_id"][0]) if "device_id" in d else None,
                      fields={"mx": f"{v[0]} [gauss]", "t": tk})

    def vmag_instance(d, multi):  # multi-EKF PX4 publishes one calibrated topic per magnetometer
        s = vmag(d, multi)
        if multi == 0:
            s.instance = None
        return s

    sources("vehicle_magnetometer", vmag_instance)
    if topics.get("vehicle_magnetometer") and len(topics["vehicle_magnetometer"]) >= 2:
        for s in raw.sources:  # every calibrated instance also as mag_<k>, instance 0 included
            if s.stream == "mag" and s.instance is None:
                raw.sources.append(Source("mag", 0, "vehicle_magnetometer 0", s.t_us, dict(s.columns),
                                          device_id=s.device_id, fields=dict(s.fields)))
                break
    for multi in sorted(topics.get("sensor_mag", {})):  # raw: neither calibrated nor, if external, rotated
        raw.dropped.append({"origin": f"sensor_mag {multi}",
                            "reason": "uncalibrated raw magnetometer (vehicle_magnetometer is converted)"})

    # --- barometer: vehicle_air_data (selected) and sensor_baro per instance
    def air_data(d, multi):
        if multi != 0:
            raw.dropped.append({"origin": f"vehicle_air_data {multi}", "reason": "a second selected barometer topic"})
            return None
        t, tk = _time(d)
        f = _first(d, ("baro_pressure_pa",))
        if f is None:
            raise KeyError("baro_pressure_pa")
        return Source("baro", None, "vehicle_air_data", t, {"p": d[f].astype(float)},
                      device_id=int(d["baro_device_id"][0]) if "baro_device_id" in d else None,
                      fields={"p": f, "t": tk})

    sources("vehicle_air_data", air_data)

    def sbaro(d, multi):
        t, tk = _time(d)
        p = d["pressure"].astype(float)
        med = float(np.nanmedian(p)) if len(p) else 0.0
        mbar = 0.0 < med < 2000.0  # PX4 before v1.13 logged mbar (~1000), later Pa (~100000)
        return Source("baro", multi, f"sensor_baro {multi}", t, {"p": p * 100.0 if mbar else p},
                      device_id=int(d["device_id"][0]) if "device_id" in d else None,
                      fields={"p": "pressure [mbar]" if mbar else "pressure [Pa]", "t": tk})

    sources("sensor_baro", sbaro)

    # --- Pitot: differential_pressure per instance (the transducer's reading, Pa)
    def dpres(d, multi):
        t, tk = _time(d)
        f = _first(d, ("differential_pressure_pa", "differential_pressure_raw_pa", "differential_pressure_filtered_pa"))
        if f is None:
            raise KeyError("differential_pressure_pa")
        q, label = d[f].astype(float), f
        if f == "differential_pressure_pa":  # v1.13+: the driver's reading; the zero offset is removed later
            off = float(params.get("SENS_DPRES_OFF", 0.0))
            q, label = q - off, f"{f} - SENS_DPRES_OFF ({off:g} Pa)"
        real = "device_id" not in d or np.any(d["device_id"] != 0)
        if real and len(t) > 1 and np.median(np.diff(t)) > 0.2e6:
            raw.notes.append(f"differential_pressure {multi} is logged at {1e6 / np.median(np.diff(t)):.1f} Hz "
                             "(PX4's default logger profile): the Pitot stream is that slow")
        return Source("pitot", multi, f"differential_pressure {multi}", t, {"qc": q},
                      device_id=int(d["device_id"][0]) if "device_id" in d else None, fields={"qc": label, "t": tk})

    sources("differential_pressure", dpres)

    # --- flow vanes: airflow_aoa / airflow_slip (PX4 v1.13+), one vane each
    aoa, slip = topics.get("airflow_aoa", {}).get(0), topics.get("airflow_slip", {}).get(0)
    if aoa is not None and slip is not None and "aoa_rad" in aoa and "slip_rad" in slip:
        ta, tka = _time(aoa)
        ts, _ = _time(slip)
        beta = np.interp(ta, ts, slip["slip_rad"].astype(float)) if len(ts) else np.full(len(ta), np.nan)
        alpha = aoa["aoa_rad"].astype(float)
        src = Source("vanes", None, "airflow_aoa + airflow_slip", ta, {"alpha": alpha, "beta": beta},
                     fields={"alpha": "airflow_aoa.aoa_rad", "beta": "airflow_slip.slip_rad "
                             "(interpolated onto aoa's times)", "t": tka})
        if "valid" in aoa:
            src.drop("not valid", aoa["valid"] == 0)
        raw.sources.append(src)

    # --- controls: actuator_controls_0 (normalised commands), with the surfaces' throw
    status = topics.get("vehicle_status", {}).get(0)
    vtol = status is not None and "is_vtol" in status and bool(np.any(status["is_vtol"]))
    group = "actuator_controls_1" if vtol else "actuator_controls_0"   # a VTOL's wing surfaces are group 1
    ac = topics.get(group, {}).get(0)
    if ac is not None and all(f"control[{i}]" in ac for i in range(4)):
        if options.surface_throw is None:
            raw.notes.append(f"{group} present, but no controls stream written: the surfaces' "
                             "throw is not in the log (give --surface-throw-deg ELEV,AIL,RUD)")
        else:
            t, tk = _time(ac)
            # PX4: control[0] roll, [1] pitch, [2] yaw (+ = right roll, nose up, nose right), [3] throttle 0..1
            cols = controls_from_normalised(ac["control[1]"], ac["control[0]"], ac["control[2]"], ac["control[3]"],
                                            options.surface_throw)
            raw.sources.append(Source("controls", None, group, t, cols,
                                      fields={"elevator": "-control[1] x throw", "aileron": "-control[0] x throw",
                                              "rudder": "-control[2] x throw", "throttle": "control[3]",
                                              "flaps": "not logged: 0", "t": tk}))
            raw.notes.append("controls are the autopilot's normalised commands times the given throw, not "
                             "measured surface positions")

    # --- propeller speed: the rpm topic (an RPM sensor), else esc_status
    rpm = topics.get("rpm", {}).get(0)
    f = _first(rpm, ("rpm_estimate", "indicated_frequency_rpm")) if rpm is not None else None
    if f is not None:
        t, tk = _time(rpm)
        raw.sources.append(Source("engine", None, "rpm", t, {"prop_speed": rpm_to_rad_s(rpm[f])},
                                  fields={"prop_speed": f"{f} [rpm]", "t": tk}))
    else:
        esc = topics.get("esc_status", {}).get(0)
        if esc is not None and "esc_count" in esc:
            n = int(np.max(esc["esc_count"])) if len(esc["esc_count"]) else 0
            names = [f"esc[{i}].esc_rpm" for i in range(n)]
            if n and all(x in esc for x in names):
                t, tk = _time(esc)
                cols = {("prop_speed" if n == 1 else f"prop_speed_{i + 1}"): rpm_to_rad_s(esc[x])
                        for i, x in enumerate(names)}
                raw.sources.append(Source("engine", None, "esc_status", t, cols,
                                          fields={"prop_speed": "esc[i].esc_rpm [rpm]", "t": tk}))
    return raw
