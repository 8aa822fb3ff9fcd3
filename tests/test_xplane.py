"""X-Plane DATA packets: layout, units, the X-Plane 11/12 angular-velocity difference, malformed input."""
import math
import struct

import numpy as np
import pytest

from sensors.xplane import (MAX_PACKET, PacketError, XPlaneState, build_data, decode, encode, parse_data,
                            parse_rref, rref_request)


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
