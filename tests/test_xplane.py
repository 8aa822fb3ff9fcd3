"""X-Plane DATA packets: layout, units, the X-Plane 11/12 angular-velocity difference, malformed input."""
import math
import struct

import numpy as np
import pytest

from airtwin.sensors.formats.xplane import (
    MAX_PACKET,
    PacketError,
    XPlaneState,
    build_data,
    decode,
    encode,
    parse_data,
    parse_rref,
    rref_request,
)


def _state():
    return XPlaneState(t=12.5, ias=50.0, tas=53.0, f_body=(0.4, -0.2, -9.7), omega=(0.05, -0.02, 0.1),
                       euler=(0.3, 0.05, -2.0), alpha=0.06, beta=-0.01, lat=37.62, lon=-122.38, alt=900.0,
                       v_ned=(30.0, -40.0, 1.5), throttle=0.6, prop_speed=250.0)


def test_layout_is_xplanes():
    pkt = build_data({3: (97.2, None, 103.0)})
    assert pkt[:4] == b"DATA" and len(pkt) == 5 + 36
    idx, *vals = struct.unpack("<i8f", pkt[5:])
    assert idx == 3 and vals[0] == pytest.approx(97.2) and vals[1] == -999.0 and vals[2] == pytest.approx(103.0)


@pytest.mark.parametrize("version", [11, 12])
def test_round_trip_in_si_units(version):
    s = _state()
    got = decode(parse_data(build_data(encode(s, version))), version)
    for f in ("t", "ias", "tas", "alpha", "beta", "lat", "lon", "alt", "throttle", "prop_speed"):
        assert getattr(got, f) == pytest.approx(getattr(s, f), rel=1e-6, abs=1e-6), f
    for f in ("f_body", "omega", "euler", "v_ned"):
        np.testing.assert_allclose(getattr(got, f), getattr(s, f), rtol=1e-6, atol=1e-6, err_msg=f)


def test_units_of_the_packet():
    # 100 kt, 1 g normal load, a 1000 ft altitude, X-Plane 12's deg/s and X-Plane 11's rad/s in Q, P, R order
    rows = {3: (100.0, None, 100.0), 4: (None, None, None, None, 1.0, 0.0, 0.0), 20: (0.0, 0.0, 1000.0),
            16: (0.1, 0.2, 0.3)}
    s11, s12 = decode(rows, 11), decode(rows, 12)
    assert s11.tas == pytest.approx(51.4444, abs=1e-4)
    assert s11.f_body == pytest.approx((0.0, 0.0, -9.80665))   # level flight: the accelerometer reads -g on z
    assert s11.alt == pytest.approx(304.8)
    assert s11.omega == pytest.approx((0.2, 0.1, 0.3))          # XP11: [0] Q, [1] P, [2] R in rad/s
    assert s12.omega == pytest.approx(tuple(math.radians(x) for x in (0.1, 0.2, 0.3)))  # XP12: P, Q, R deg/s


def test_row_positions_of_attitude_and_loads():
    # row 17: [0] pitch, [1] roll, [2] true heading; row 4: [5] axial, [6] side (ArduPilot's bridge)
    s = decode({17: (10.0, -20.0, 270.0), 4: (None, None, None, None, 1.0, 0.1, -0.2)}, 12)
    assert s.euler == pytest.approx((math.radians(-20.0), math.radians(10.0), math.radians(-90.0)))
    assert s.f_body == pytest.approx((0.1 * 9.80665, -0.2 * 9.80665, -9.80665))


def test_opengl_velocity_to_ned():
    # flying north-east and climbing: OpenGL x east, y up, z south
    s = decode({21: (None, None, None, 5.0, 2.0, -10.0)}, 11)
    assert s.v_ned == pytest.approx((10.0, 5.0, -2.0))


def test_no_value_rows_stay_unknown():
    s = decode(parse_data(build_data({3: (None, None, None), 18: (None, 1.0)})), 12)
    assert s.ias is None and s.tas is None and s.alpha is None


@pytest.mark.parametrize("pkt,reason", [
    (b"RREF" + bytes(9), "not DATA"), (b"DATA*" + bytes(10), "short"), (b"DATA*" + bytes(36 + 7), "truncated"),
    (b"DATA*" + bytes(36 * 101), "too many records"), (b"DATA*" + bytes(MAX_PACKET), "oversized"), (b"", "not DATA")])
def test_malformed_packets_raise_with_a_reason(pkt, reason):
    with pytest.raises(PacketError) as e:
        parse_data(pkt)
    assert e.value.reason == reason


def test_unknown_rows_are_kept_but_ignored():
    s = decode(parse_data(build_data({999: (1.0,), 3: (10.0, None, 10.0)})), 11)
    assert s.tas == pytest.approx(10 * 1852 / 3600)


def test_rref_request_layout():
    req = rref_request("sim/version/xplane_internal_version", 2, 7)
    assert len(req) == 413 and req[:5] == b"RREF\0"
    assert struct.unpack("<ii", req[5:13]) == (2, 7)
    assert parse_rref(b"RREF," + struct.pack("<if", 7, 120014.0)) == {7: 120014.0}
    with pytest.raises(PacketError):
        parse_rref(b"RREF," + bytes(3))


# ------------------------------------------------------------------ instrument readings from X-Plane's state

def _states(n=1500, dt=0.02, climb=2.0):
    """A steady climb at 50 m/s IAS, 2 m/s up: the static pressure falls, the impact pressure holds."""
    return [XPlaneState(t=k * dt, ias=50.0, tas=52.0, f_body=(0.0, 0.0, -9.80665), omega=(0.0, 0.0, 0.0),
                        euler=(0.0, 0.05, 0.3), alpha=0.05, beta=0.0, lat=47.0, lon=8.0, alt=500.0 + climb * k * dt,
                        v_ned=(50.0, 0.0, -climb)) for k in range(n)]


def _read(faults=(), suite=None, states=None):
    from airtwin.sensors.faults import parse_fault
    from airtwin.sensors.formats.xplane import Instruments
    ins = Instruments(np.array([21000.0, 500.0, 43000.0]), suite, seed=1, faults=[parse_fault(f) for f in faults])
    out = {}
    for s in states or _states():
        for k, row in ins.readings(s).items():
            out.setdefault(k, []).append(row)
    return {k: np.array(v) for k, v in out.items()}


def test_exact_readings_are_the_state_in_flight_log_units():
    from airtwin.dynamics.atmosphere import Atmosphere
    from airtwin.sensors.pitot import impact_pressure_from_cas
    r = _read()
    assert len(r["imu"]) == 1500 and len(r["gps"]) == 150                 # every packet; GPS at 5 Hz
    np.testing.assert_allclose(r["imu"][0, 1:4], (0.0, 0.0, -9.80665))
    np.testing.assert_allclose(r["baro"][:, 1], [Atmosphere().at(500.0 + 2.0 * t)[1] for t in r["baro"][:, 0]])
    np.testing.assert_allclose(r["pitot"][:, 1], float(impact_pressure_from_cas(50.0)))
    # the magnetometer: the field rotated into the body (level, yawed 0.3 rad, pitched 0.05 rad): |B| kept
    np.testing.assert_allclose(np.linalg.norm(r["mag"][:, 1:], axis=1), np.linalg.norm([21000.0, 500.0, 43000.0]))


def test_faults_act_on_the_live_readings_as_in_a_simulation():
    from airtwin.sensors.pitot import impact_pressure_from_cas
    qc0 = float(impact_pressure_from_cas(50.0))
    # trapped: the total line holds from 10 s; as the aircraft climbs the static line falls, qc grows
    r = _read(["pitot:trapped@10"])
    t, qc, p = r["pitot"][:, 0], r["pitot"][:, 1], r["baro"][:, 1]
    on = t >= 10.0
    np.testing.assert_allclose((qc + p)[on], (qc + p)[on][0], rtol=1e-12)   # total pressure trapped
    assert qc[-1] > qc0 + 100.0
    # drain open (tau 3 s), level flight: the total line bleeds to static, qc falls by e in 3 s (in the climb
    # the line would also lag the falling static pressure)
    r = _read(["pitot:drain_open@10"], states=_states(climb=0.0))
    t, qc = r["pitot"][:, 0], r["pitot"][:, 1]
    assert qc[np.searchsorted(t, 13.0)] == pytest.approx(qc0 * math.exp(-1.0), rel=0.02)
    # a static port blocked: the barometer holds its reading
    r = _read(["static:blocked@5-20"])
    b = r["baro"]
    seg = b[(b[:, 0] >= 5.0) & (b[:, 0] < 20.0), 1]
    assert np.ptp(seg) == 0.0 and b[-1, 1] < seg[0] - 50.0     # held, then the climb resumes
    # a stuck vane, a bias in TAS, a GPS outage, a magnetometer disturbance
    r = _read(["alpha_vane:stuck@10", "pitot:bias@5:magnitude=2", "gps:outage@8-12", "mag:disturbance@1-2:vector=1000/0/0"])
    assert np.ptp(r["vanes"][r["vanes"][:, 0] >= 10.0, 1]) == 0.0
    k = np.searchsorted(r["pitot"][:, 0], 6.0)
    from airtwin.dynamics.atmosphere import Atmosphere
    from airtwin.sensors.pitot import tas_from_qc
    rho, p, T, a = Atmosphere().at(500.0 + 2.0 * r["pitot"][k, 0])
    assert tas_from_qc(r["pitot"][k, 1], p, T) - tas_from_qc(qc0, p, T) == pytest.approx(2.0, abs=0.05)
    tg = r["gps"][:, 0]
    assert not np.any((tg >= 8.0) & (tg < 12.0)) and len(tg) == 150 - 20
    m = r["mag"]
    assert np.linalg.norm(m[np.searchsorted(m[:, 0], 1.5), 1:] - m[np.searchsorted(m[:, 0], 3.0), 1:]) > 900.0


def test_a_fault_on_a_second_probe_is_refused():
    with pytest.raises(ValueError, match="one Pitot probe"):
        _read(["pitot_2:bias@5:magnitude=2"])


def test_the_version_is_told_by_the_attitudes_rates():
    """A coordinated turn (bank 25 deg, 3 deg/s) sent in X-Plane 11's and 12's row 16: the check names each;
    straight and level flight leaves it undecided."""
    from airtwin.sensors.formats.xplane import VersionCheck

    def states(turn):
        out = []
        for k in range(300):
            t = 0.02 * k
            phi, th, psir = (math.radians(25.0), math.radians(3.0), math.radians(3.0)) if turn else (0.0, 0.02, 0.0)
            psi = psir * t
            p = -psir * math.sin(th)
            q = psir * math.cos(th) * math.sin(phi)
            r = psir * math.cos(th) * math.cos(phi)
            out.append(XPlaneState(t=t, omega=(p, q, r), euler=(phi, th, psi)))
        return out

    for v in (11, 12):
        chk = VersionCheck()
        got = [chk.add(parse_data(build_data(encode(s, v))), s.t) for s in states(True)]
        assert got[-1] == v and chk.residuals[v] < 0.01 < chk.residuals[23 - v]
        level = VersionCheck()
        assert all(level.add(parse_data(build_data(encode(s, v))), s.t) is None for s in states(False))
