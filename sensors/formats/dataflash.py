"""ArduPilot DataFlash (.bin) reader (through pymavlink): records -> flight-log sources (sensors.formats.rawlog).

Field names, and units where the log has FMTU records, come from the file's own FMT/FMTU/UNIT/MULT
records, so the mapping looks fields up by name and converts by the unit the file states (a log
without FMTU gets the unit ArduPilot has always used for the field). Several instances of a sensor
share one record name and are told apart by its instance field (`I`, marked `#` in FMTU; older logs:
IMU2, BAR2, MAG2, GPS2 ... records). ArduPilot logs body FRD and NED already. The mapping table is in
docs/log-conversion.md.

Time: TimeUS is the boot clock [us] when the record was written. A record's own sample time is used
where it logs one: BARO SMS [ms], MAG S [us], GPA SMS [ms] (when the driver received the fix). Logs
from before TimeUS: TimeMS [ms], except GPS, whose TimeMS is the GPS time of week and T the boot time.

Not mapped: AOA/SSA (ArduPilot's estimate from its velocity and wind, not a vane), ARSP Temp (the
transducer's die, not a total-temperature probe).
"""
from __future__ import annotations

import contextlib
import io
import math
import re
from pathlib import Path

import numpy as np

from airtwin.sensors.formats.flightlog import FlightLogError
from airtwin.sensors.formats.rawlog import ConvertOptions, RawLog, Source, controls_from_normalised, gps_time_to_utc_us

# unit string (as pymavlink reports it from FMTU, multiplier prefix included) -> factor to the flight-log unit
UNIT_FACTORS = {
    "rad/s": 1.0, "deg/s": math.pi / 180.0, "m/s/s": 1.0, "m/s^2": 1.0, "mGauss": 100.0, "Gauss": 1.0e5,
    "Pa": 1.0, "hPa": 100.0, "kPa": 1.0e3, "m": 1.0, "cm": 0.01, "mm": 1.0e-3, "m/s": 1.0, "cm/s": 0.01,
    "deglatitude": 1.0, "deglongitude": 1.0, "deg": math.pi / 180.0, "degheading": math.pi / 180.0,
    "rpm": 2.0 * math.pi / 60.0, "us": 1.0, "\u00b5s": 1.0, "ms": 1.0e3,
}
# the unit ArduPilot has always logged each mapped field in (used when the log has no FMTU records)
DEFAULT_UNITS = {
    ("IMU", "GyrX"): "rad/s", ("IMU", "AccX"): "m/s/s", ("MAG", "MagX"): "mGauss", ("BARO", "Press"): "Pa",
    ("ARSP", "DiffPress"): "Pa", ("GPS", "Lat"): "deglatitude", ("GPS", "Lng"): "deglongitude",
    ("GPS", "Alt"): "m", ("GPS", "Spd"): "m/s", ("GPS", "GCrs"): "degheading", ("GPS", "VZ"): "m/s",
    ("GPA", "Und"): "m", ("RPM", "rpm1"): "rpm", ("ESC", "RPM"): "rpm", ("BARO", "SMS"): "ms",
    ("GPA", "SMS"): "ms", ("MAG", "S"): "\u00b5s",
}
WANTED = ("IMU", "GPS", "GPA", "MAG", "BARO", "ARSP", "RCOU", "RPM", "ESC")
_LEGACY = re.compile(r"^(IMU|GPS|GPA|MAG|BAR|ARSP|ASP)(\d)$")  # IMU2, BAR2, MAG3 ... before instance fields
_LEGACY_NAME = {"BAR": "BARO", "ASP": "ARSP"}
SERVO_FUNCTIONS = {4: "aileron", 19: "elevator", 21: "rudder", 70: "throttle"}


class _UnknownUnit(KeyError):
    """A field in a unit the reader has no factor for (the source is dropped, with this reason)."""


class _Table:
    """One record type's rows, split by instance."""

    def __init__(self, fmt):
        self.fmt = fmt
        self.rows: dict[int, list] = {}
        self.skipped_fmt = 0


def read_dataflash(path: Path, options: ConvertOptions = ConvertOptions(), progress=None) -> RawLog:
    try:
        from pymavlink import DFReader
    except ImportError:  # pragma: no cover - a dependency of the package
        raise FlightLogError("reading ArduPilot DataFlash files needs pymavlink (pip install pymavlink)") from None
    garbage = io.StringIO()   # pymavlink prints "Skipped N bad bytes" (stdout, stderr): kept for the notes
    try:
        with contextlib.redirect_stdout(garbage), contextlib.redirect_stderr(garbage):
            df = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as exc:
        raise FlightLogError(f"{path}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from None
    tables: dict[str, _Table] = {}
    bad_records: dict[str, int] = {}
    params: dict[str, float] = {}
    firmware = "ArduPilot"
    n_msgs = 0
    with contextlib.redirect_stdout(garbage), contextlib.redirect_stderr(garbage):
        while True:
            try:
                m = df.recv_msg()
            except Exception as exc:  # a record pymavlink cannot decode: the log is damaged there
                raise FlightLogError(f"{path}: DataFlash record {n_msgs + 1} cannot be decoded ({exc})") from None
            if m is None:
                break
            n_msgs += 1
            if progress is not None and n_msgs % 5000 == 0:
                progress(df.percent)
            name = m.get_type()
            try:
                if name == "PARM":
                    params[str(m.Name)] = float(m.Value)
                    continue
                if name == "MSG":
                    text = str(m.Message)
                    if text.startswith(("ArduPlane", "ArduCopter", "ArduRover", "ArduSub", "Blimp", "AntennaTracker")):
                        firmware = text
                    continue
                legacy = _LEGACY.match(name)
                inst_from_name = None
                if legacy:
                    name, inst_from_name = _LEGACY_NAME.get(legacy.group(1), legacy.group(1)), int(legacy.group(2)) - 1
                elif name in ("BAR", "ASP"):
                    name = _LEGACY_NAME[name]
                if name not in WANTED:
                    continue
                tab = tables.setdefault(name, _Table(m.fmt))
                if m.fmt.columns != tab.fmt.columns:  # a second FMT for the name mid-log: not this table's rows
                    tab.skipped_fmt += 1
                    continue
                ifield = m.fmt.instance_field or ("I" if "I" in m.fmt.colhash else
                                                  "Instance" if "Instance" in m.fmt.colhash else None)
                inst = inst_from_name if inst_from_name is not None else (int(getattr(m, ifield)) if ifield else 0)
            except (AttributeError, TypeError, ValueError):  # a record whose FMT lacks the fields its name promises
                bad_records[name] = bad_records.get(name, 0) + 1
                continue
            tab.rows.setdefault(inst, []).append(m)
    raw = RawLog("ardupilot-dataflash", path, firmware, [], None)
    # the constructor's first pass and the reading pass both report: count each offset once
    skipped_bytes = sum(int(n) for n, _ in set(re.findall(r"Skipped (\d+) bad bytes in log at offset (\d+)",
                                                          garbage.getvalue())))
    if skipped_bytes:
        raw.notes.append(f"{skipped_bytes} bad byte(s) skipped in the file (pymavlink)")
    for name, n in bad_records.items():
        raw.notes.append(f"{n} {name} record(s) without the fields their format names: skipped")
    for name, tab in tables.items():
        if tab.skipped_fmt:
            raw.notes.append(f"{tab.skipped_fmt} {name} record(s) under a second, different FMT: skipped")
    if progress is not None:
        progress(100.0)

    def col(msgs, field):
        if field not in msgs[0].fmt.colhash:
            raise KeyError(field)
        return np.array([float(getattr(x, field)) for x in msgs], dtype=float)

    def time_us(msgs, rec=""):
        f = msgs[0].fmt
        if "TimeUS" in f.colhash:
            return col(msgs, "TimeUS")
        if rec == "GPS" and "T" in f.colhash:  # TimeMS-era GPS: TimeMS is the GPS time of week, T the boot time
            return col(msgs, "T") * 1e3
        if "TimeMS" in f.colhash:
            return col(msgs, "TimeMS") * 1e3
        raise KeyError("TimeUS")

    def factor(tab, field, rec):
        """Multiplier from the value pymavlink returns to the flight-log unit, from the file's units."""
        unit = None
        f = tab.fmt
        if f.units is not None and field in f.colhash:
            unit = f.units[f.colhash[field]] or None
        if unit is None:
            unit = (DEFAULT_UNITS.get((rec, field)) or DEFAULT_UNITS.get((rec, field[:-1] + "X"))
                    or ("rpm" if rec == "RPM" and re.fullmatch(r"rpm\d+", field) else None))
        if unit not in UNIT_FACTORS:
            raise _UnknownUnit(f"{rec}.{field} is in unit {unit!r}, which this reader does not know")
        return UNIT_FACTORS[unit], unit

    def sample_time(tab, msgs, field, rec):
        """(t [us], label): the record's own sample time where it logs one (> 0), else its TimeUS."""
        t = time_us(msgs)
        if field not in tab.fmt.colhash:
            return t, "TimeUS"
        s = col(msgs, field) * factor(tab, field, rec)[0]
        return np.where(s > 0, s, t), f"{field} (the sample's time)"

    def unhealthy_dropped(tab, msgs, field, src):
        if field in tab.fmt.colhash:
            src.drop(f"unhealthy ({field} 0)", col(msgs, field) == 0)
        return src

    def guarded(origin, build):
        try:
            s = build()
        except _UnknownUnit as exc:
            raw.dropped.append({"origin": origin, "reason": str(exc.args[0])})
            return
        except KeyError as exc:
            raw.dropped.append({"origin": origin, "reason": f"field {exc.args[0]} not in this format"})
            return
        if s is not None:
            raw.sources.append(s)

    def add(rec, build):
        tab = tables.get(rec)
        if tab is None:
            return
        for inst, msgs in sorted(tab.rows.items()):
            guarded(f"{rec} I={inst}", lambda: build(tab, inst, msgs))

    def imu(tab, inst, msgs):
        kg, ug = factor(tab, "GyrX", "IMU")
        ka, ua = factor(tab, "AccX", "IMU")
        cols = {c: col(msgs, f) * ka for c, f in (("ax", "AccX"), ("ay", "AccY"), ("az", "AccZ"))}
        cols.update({c: col(msgs, f) * kg for c, f in (("gx", "GyrX"), ("gy", "GyrY"), ("gz", "GyrZ"))})
        return Source("imu", inst, f"IMU I={inst}", time_us(msgs), cols,
                      fields={"ax": f"AccX [{ua}]", "gx": f"GyrX [{ug}]", "t": "TimeUS"})

    add("IMU", imu)

    gpa = tables.get("GPA")

    def gps(tab, inst, msgs):
        t = time_us(msgs, "GPS")
        tk = "TimeUS" if "TimeUS" in tab.fmt.colhash else "T (boot ms)"
        lat = col(msgs, "Lat") * factor(tab, "Lat", "GPS")[0]
        lon = col(msgs, "Lng") * factor(tab, "Lng", "GPS")[0]
        alt = col(msgs, "Alt") * factor(tab, "Alt", "GPS")[0]
        spd = col(msgs, "Spd") * factor(tab, "Spd", "GPS")[0]
        crs = col(msgs, "GCrs") * factor(tab, "GCrs", "GPS")[0]
        vz = col(msgs, "VZ") * factor(tab, "VZ", "GPS")[0]
        status = col(msgs, "Status")
        f_alt = None
        pa = gpa.rows.get(inst) if gpa is not None else None
        if pa:
            tpa = time_us(pa)
            j = np.clip(np.searchsorted(tpa, t), 0, len(tpa) - 1)
            same = tpa[j] == t  # GPA is written with its GPS record, same TimeUS
            if "AEl" in gpa.fmt.colhash and np.any(col(pa, "AEl") != 0):
                ael = col(pa, "AEl") * factor(gpa, "AEl", "GPA")[0] if gpa.fmt.units else col(pa, "AEl")
                alt = np.where(same, ael[j], np.nan)
                f_alt = "GPA.AEl (ellipsoid height)"
            elif "Und" in gpa.fmt.colhash and np.any(col(pa, "Und") != 0):  # 0: the receiver gives none
                und = col(pa, "Und") * factor(gpa, "Und", "GPA")[0]
                alt = np.where(same, alt - und[j], np.nan)  # Und = MSL - ellipsoid height
                f_alt = "Alt - GPA.Und (ellipsoid height)"
            if "SMS" in gpa.fmt.colhash:
                sms = col(pa, "SMS") * factor(gpa, "SMS", "GPA")[0]
                t = np.where(same & (sms[j] > 0), sms[j], t)
                tk = "GPA.SMS (when the driver received the fix)"
        if f_alt is None:
            f_alt = "Alt above MSL (no ellipsoid height or undulation in the log)"
            raw.notes.append(f"GPS I={inst}: no ellipsoid height or undulation logged: gps alt is above MSL")
        bad = status < options.min_fix
        cols = {"lat": lat, "lon": lon, "alt": alt, "vn": spd * np.cos(crs), "ve": spd * np.sin(crs), "vd": vz}
        if raw.utc_minus_boot_us is None:
            wk = col(msgs, "GWk") if "GWk" in tab.fmt.colhash else col(msgs, "Week") if "Week" in tab.fmt.colhash else None
            gms = (col(msgs, "GMS") if "GMS" in tab.fmt.colhash else
                   col(msgs, "TimeMS") if "TimeMS" in tab.fmt.colhash and "T" in tab.fmt.colhash else None)
            if wk is not None and gms is not None:
                good = np.flatnonzero(~bad & (wk > 0))
                if len(good):
                    k = good[0]
                    # the fix's GPS time against the boot time the stream gives the fix (GPA.SMS where logged)
                    raw.utc_minus_boot_us = gps_time_to_utc_us(int(wk[k]), gms[k]) - float(t[k])
        src = Source("gps", inst, f"GPS I={inst}", t, cols,
                     fields={"lat": "Lat", "lon": "Lng", "alt": f_alt, "vn": "Spd cos(GCrs)", "ve": "Spd sin(GCrs)",
                             "vd": "VZ", "t": tk})
        src.drop(f"no fix (Status < {options.min_fix})", bad)
        return src

    add("GPS", gps)

    def mag(tab, inst, msgs):
        k, u = factor(tab, "MagX", "MAG")
        t, tk = sample_time(tab, msgs, "S", "MAG")
        cols = {c: col(msgs, f) * k for c, f in (("mx", "MagX"), ("my", "MagY"), ("mz", "MagZ"))}
        return unhealthy_dropped(tab, msgs, "Health", Source("mag", inst, f"MAG I={inst}", t, cols,
                                                             fields={"mx": f"MagX [{u}], offsets applied", "t": tk}))

    add("MAG", mag)

    def baro(tab, inst, msgs):
        k, u = factor(tab, "Press", "BARO")
        t, tk = sample_time(tab, msgs, "SMS", "BARO")
        return unhealthy_dropped(tab, msgs, "Health", Source("baro", inst, f"BARO I={inst}", t,
                                                             {"p": col(msgs, "Press") * k},
                                                             fields={"p": f"Press [{u}]", "t": tk}))

    add("BARO", baro)

    def arsp(tab, inst, msgs):
        k, u = factor(tab, "DiffPress", "ARSP")
        return unhealthy_dropped(tab, msgs, "H", Source(
            "pitot", inst, f"ARSP I={inst}", time_us(msgs), {"qc": col(msgs, "DiffPress") * k},
            fields={"qc": f"DiffPress [{u}] (offset removed, ARSPD_RATIO not applied)", "t": "TimeUS"}))

    add("ARSP", arsp)
    for stream, param in (("pitot", "ARSPD_PRIMARY"), ("baro", "BARO_PRIMARY"), ("gps", "GPS_PRIMARY")):
        if param in params:
            raw.primary[stream] = int(params[param])

    # --- controls: servo outputs through the SERVOn_ parameters, with the surfaces' throw
    rcou = tables.get("RCOU")
    if rcou is not None:
        funcs: dict[str, int] = {}
        servo_params = [(int(m.group(1)), k) for k in params if (m := re.fullmatch(r"SERVO(\d+)_FUNCTION", k))]
        for _, k in sorted(servo_params):   # by output number: SERVO2 before SERVO10
            v = params[k]
            m = re.fullmatch(r"SERVO(\d+)_FUNCTION", k)
            if m and int(v) in SERVO_FUNCTIONS:
                what = SERVO_FUNCTIONS[int(v)]
                if what in funcs:
                    raw.notes.append(f"{what} on servo outputs {funcs[what]} and {m.group(1)}: output {funcs[what]} used")
                    continue
                funcs[what] = int(m.group(1))
        missing = {w: ch for w, ch in funcs.items() if f"C{ch}" not in rcou.fmt.colhash}
        if options.surface_throw is None:
            raw.notes.append("RCOU present, but no controls stream written: the surfaces' throw is not in the "
                             "log (give --surface-throw-deg ELEV,AIL,RUD)")
        elif not {"aileron", "elevator", "rudder", "throttle"} <= funcs.keys():
            raw.notes.append("no controls stream: SERVOn_FUNCTION does not name an aileron (4), elevator (19), "
                             f"rudder (21) and throttle (70) output (found: {', '.join(sorted(funcs)) or 'none'})")
        elif missing:
            raw.notes.append("no controls stream: RCOU does not log output(s) "
                             + ", ".join(f"{ch} ({w})" for w, ch in sorted(missing.items())))
        else:
            def controls():
                msgs = rcou.rows[min(rcou.rows)]
                norm = {}
                for what, ch in funcs.items():
                    pwm = col(msgs, f"C{ch}")
                    lo, hi = params.get(f"SERVO{ch}_MIN", 1100.0), params.get(f"SERVO{ch}_MAX", 1900.0)
                    trim = params.get(f"SERVO{ch}_TRIM", 1500.0)
                    rev = params.get(f"SERVO{ch}_REVERSED", 0.0) != 0
                    if what == "throttle":
                        x = (pwm - lo) / max(hi - lo, 1.0)
                        norm[what] = 1.0 - x if rev else x
                    else:
                        x = np.where(pwm >= trim, (pwm - trim) / max(hi - trim, 1.0), (pwm - trim) / max(trim - lo, 1.0))
                        norm[what] = -x if rev else x
                cols = controls_from_normalised(norm["elevator"], norm["aileron"], norm["rudder"], norm["throttle"],
                                                options.surface_throw)
                raw.notes.append("controls are servo outputs scaled by the given throw, not measured surface positions")
                return Source("controls", None, "RCOU", time_us(msgs), cols,
                              fields={k: f"RCOU C{funcs[k]} (SERVO{funcs[k]}_MIN/TRIM/MAX/REVERSED)"
                                      for k in funcs} | {"flaps": "not logged: 0", "t": "TimeUS"})
            guarded("RCOU", controls)

    # --- propeller speed: RPM (old: rpm1, rpm2 ...; now one record per instance, RPM with health H; < 0 = no
    # reading), else ESC telemetry per instance; several instances onto the first one's times
    n_before = len(raw.sources)

    def speeds(tab, rec, field, origin):
        insts = sorted(tab.rows)
        t = time_us(tab.rows[insts[0]])
        k = factor(tab, field, rec)[0]
        out = []
        for inst in insts:
            msgs = tab.rows[inst]
            ti, v = time_us(msgs), col(msgs, field) * k
            v = np.where(v >= 0, v, np.nan)
            if "H" in tab.fmt.colhash:
                v = np.where(col(msgs, "H") != 0, v, np.nan)
            ok = np.isfinite(v)
            ti, v = ti[ok], v[ok]
            if not np.any(v > 0):
                continue
            x = np.interp(t, ti, v, left=np.nan, right=np.nan)
            # no reading across a gap of more than 3 of its sample periods
            if len(ti) > 1:
                step = float(np.median(np.diff(ti)))
                j = np.clip(np.searchsorted(ti, t), 1, len(ti) - 1)
                x[(ti[j] - ti[j - 1]) > 3 * step] = np.nan
            out.append(x)
        if not out:
            return None
        cols = {("prop_speed" if len(out) == 1 else f"prop_speed_{i + 1}"): x for i, x in enumerate(out)}
        return Source("engine", None, origin, t, cols,
                      fields={"prop_speed": f"{rec} {field} [rpm] per instance (onto the first one's times)",
                              "t": "TimeUS"})

    rpm = tables.get("RPM")
    if rpm is not None:
        if "RPM" in rpm.fmt.colhash:
            guarded("RPM", lambda: speeds(rpm, "RPM", "RPM", "RPM"))
        else:
            def old_rpm():
                msgs = rpm.rows[min(rpm.rows)]
                names = [c for c in rpm.fmt.columns if re.fullmatch(r"rpm\d+", c)]
                vals = {c: col(msgs, c) for c in names}
                live = [c for c in names if np.any(vals[c] > 0)]
                if not live:
                    return None
                cols = {("prop_speed" if len(live) == 1 else f"prop_speed_{i + 1}"):
                        np.where(vals[c] >= 0, vals[c] * factor(rpm, c, "RPM")[0], np.nan) for i, c in enumerate(live)}
                return Source("engine", None, "RPM", time_us(msgs), cols,
                              fields={"prop_speed": ", ".join(live) + " [rpm]", "t": "TimeUS"})
            guarded("RPM", old_rpm)
    if len(raw.sources) == n_before and "ESC" in tables:
        guarded("ESC", lambda: speeds(tables["ESC"], "ESC", "RPM", "ESC"))
        if len(raw.sources) > n_before:
            raw.notes.append("propeller speeds from ESC telemetry: the motor's speed (a geared drive turns "
                             "its propeller slower)")
    return raw
