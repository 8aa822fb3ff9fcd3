"""Writers of genuine PX4 ULog and ArduPilot DataFlash files, for the converter's tests.

They write the formats as the autopilots do (ULog: header, flag bits, format, info, parameter,
add-logged and data messages; DataFlash: FMT, UNIT, MULT, FMTU, PARM and data records), so that the
readers under test (pyulog, pymavlink) parse them with nothing special-cased.
"""
from __future__ import annotations

import struct

import numpy as np

ULOG_TYPES = {"uint8_t": "B", "int8_t": "b", "uint16_t": "H", "int16_t": "h", "uint32_t": "I", "int32_t": "i",
              "uint64_t": "Q", "int64_t": "q", "float": "f", "double": "d", "bool": "?", "char": "c"}


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path, topics, info=None, params=None, start_us=0, sort=True):
    """topics: list of (name, multi_id, fields, data): fields [(ulog type, field name, count)] after the
    uint64 timestamp; data {field name: array (count columns for arrays)} plus "timestamp" [us].
    sort: data messages in time order (as PX4 writes them); False keeps each topic's rows as given."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", start_us))
    out += _ulog_msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    formats = {}
    for name, _, fields, _ in topics:
        spec = ";".join(["uint64_t timestamp"] + [f"{t}[{n}] {f}" if n > 1 else f"{t} {f}" for t, f, n in fields]) + ";"
        if name in formats and formats[name] != spec:
            raise ValueError(f"{name}: two formats")
        formats[name] = spec
    for name, spec in formats.items():
        out += _ulog_msg(b"F", f"{name}:{spec}".encode())
    for key, value in (info or {}).items():
        v = value.encode()
        k = f"char[{len(v)}] {key}".encode()
        out += _ulog_msg(b"I", bytes([len(k)]) + k + v)
    for key, value in (params or {}).items():
        if isinstance(value, int):
            k, v = f"int32_t {key}".encode(), struct.pack("<i", value)
        else:
            k, v = f"float {key}".encode(), struct.pack("<f", value)
        out += _ulog_msg(b"P", bytes([len(k)]) + k + v)
    records = []
    for msg_id, (name, multi, fields, data) in enumerate(topics):
        out += _ulog_msg(b"A", struct.pack("<BH", multi, msg_id) + name.encode())
        fmt = "<Q" + "".join(f"{n}{ULOG_TYPES[t]}" if n > 1 else ULOG_TYPES[t] for t, _, n in fields)
        packer = struct.Struct(fmt)
        ts = np.asarray(data["timestamp"], dtype=np.uint64)
        cols = []
        for t, f, n in fields:
            a = np.asarray(data[f])
            cols.append(a.reshape(len(ts), n) if n > 1 else a.reshape(len(ts), 1))
        for k in range(len(ts)):
            vals = [int(ts[k])]
            for (t, _, n), c in zip(fields, cols):
                row = c[k]
                vals += [float(x) if t in ("float", "double") else bool(x) if t == "bool" else int(x) for x in row]
            records.append((int(ts[k]), msg_id, packer.pack(*vals)))
    if sort:
        records.sort(key=lambda r: (r[0], r[1]))
    for _, msg_id, payload in records:
        out += _ulog_msg(b"D", struct.pack("<H", msg_id) + payload)
    with open(path, "wb") as f:
        f.write(out)


# --- DataFlash
DF_STRUCT = {"a": "32h", "b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f", "d": "d",
             "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I", "L": "i", "M": "B",
             "q": "q", "Q": "Q"}
DF_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}  # stored = value x scale
DF_UNITS = {"s": "s", "#": "instance", "-": "", "E": "rad/s", "o": "m/s/s", "G": "Gauss", "P": "Pa",
            "m": "m", "n": "m/s", "D": "deglatitude", "U": "deglongitude", "h": "degheading", "q": "rpm",
            "Y": "us", "O": "degC", "d": "deg"}
DF_MULTS = {"-": 0.0, "?": 1.0, "0": 1.0, "A": 1e2, "B": 1e-2, "C": 1e-3, "F": 1e-6}


class DataFlashWriter:
    def __init__(self):
        self.buf = bytearray()
        self.fmts = {}
        self._define(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")

    def _define(self, type_id, name, fmt, columns):
        length = 3 + struct.calcsize("<" + "".join(DF_STRUCT[c] for c in fmt))
        self.fmts[name] = (type_id, fmt, columns.split(","))
        self.buf += b"\xa3\x95" + bytes([128]) + struct.pack(
            "<BB4s16s64s", type_id, length, name.encode(), fmt.encode(), columns.encode())

    def define(self, name, fmt, columns, units=None, mults=None):
        self._define(129 + len(self.fmts), name, fmt, columns)
        if units is not None:
            self.units_for(name, units, mults or "-" * len(fmt))

    def units_for(self, name, units, mults):
        if "FMTU" not in self.fmts:
            self._define(250, "UNIT", "QbZ", "TimeUS,Id,Label")
            self._define(251, "MULT", "Qbd", "TimeUS,Id,Mult")
            self._define(252, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
            for k, v in DF_UNITS.items():
                self.write("UNIT", 0, ord(k), v.encode())
            for k, v in DF_MULTS.items():
                self.write("MULT", 0, ord(k), v)
        self.write("FMTU", 0, self.fmts[name][0], units.encode(), mults.encode())

    def write(self, name, *values):
        type_id, fmt, _ = self.fmts[name]
        vals = []
        for c, v in zip(fmt, values):
            if c in DF_SCALE:
                v = int(round(v * DF_SCALE[c]))
            elif c in "bBhHiIqQM":
                v = int(v)
            vals.append(v)
        self.buf += b"\xa3\x95" + bytes([type_id]) + struct.pack("<" + "".join(DF_STRUCT[c] for c in fmt), *vals)

    def save(self, path):
        with open(path, "wb") as f:
            f.write(self.buf)
