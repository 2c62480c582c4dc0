#!/usr/bin/env python3
"""Print a TDMS file as the reference reader npTDMS reads it, as one JSON object.

    dump_tdms.py FILE

{"properties": {NAME: PROP}, "groups": [{"name", "properties",
  "channels": [{"name", "properties", "type", "data", "time_ns"}]}]}

- PROP is {"type": "int"|"bool"|"string", "value": ...}, {"type": "float", "bits": N} (the
  IEEE 754 bits of the double, so that values compare exactly) or {"type": "timestamp",
  "value": TS}. npTDMS gives numeric properties as Python int or float, so only that much of
  their type is known.
- TS is {"seconds": ..., "fractions": ..., "unix_ns": ...}: TDMS seconds since 1904-01-01 UTC,
  fractions of 2^-64 s, and integer nanoseconds since the Unix epoch (rounded down), computed
  exactly from the first two.
- "type" is the channel's data type ("i8" ... "u64", "f32", "f64", "bool", "string",
  "timestamp"; null without data). "data" lists the values: floats as their IEEE 754 bits
  (u32 for f32, u64 for f64), timestamps as TS.
- "time_ns" is npTDMS's time_track(absolute_time=True, accuracy="ns") as integers, or null when
  npTDMS has no time track for the channel (it needs wf_start_time, wf_start_offset and
  wf_increment).
"""

import json
import struct
import sys

import numpy as np
from nptdms import TdmsFile
from nptdms.timestamp import TdmsTimestamp

TDMS_EPOCH_TO_UNIX_S = 2082844800

TYPE_NAMES = {
    0x01: "i8", 0x02: "i16", 0x03: "i32", 0x04: "i64",
    0x05: "u8", 0x06: "u16", 0x07: "u32", 0x08: "u64",
    0x09: "f32", 0x19: "f32", 0x0A: "f64", 0x1A: "f64",
    0x20: "string", 0x21: "bool", 0x44: "timestamp",
}


def timestamp(seconds, fractions):
    seconds, fractions = int(seconds), int(fractions)
    unix_ns = (seconds - TDMS_EPOCH_TO_UNIX_S) * 10**9 + ((fractions * 10**9) >> 64)
    return {"seconds": seconds, "fractions": fractions, "unix_ns": unix_ns}


def prop(v):
    if isinstance(v, TdmsTimestamp):
        return {"type": "timestamp", "value": timestamp(v.seconds, v.second_fractions)}
    if isinstance(v, (bool, np.bool_)):
        return {"type": "bool", "value": bool(v)}
    if isinstance(v, (int, np.integer)):
        return {"type": "int", "value": int(v)}
    if isinstance(v, (float, np.floating)):
        return {"type": "float", "bits": struct.unpack("<Q", struct.pack("<d", float(v)))[0]}
    if isinstance(v, str):
        return {"type": "string", "value": v}
    raise TypeError("property of unexpected type %r" % type(v))


def props(p):
    return {k: prop(v) for k, v in p.items()}


def data(channel, type_name):
    d = channel[:]
    if type_name is None:
        return []
    if type_name == "timestamp":
        return [timestamp(s, f) for s, f in zip(d.seconds, d.second_fractions)]
    if type_name == "f64":
        return np.asarray(d, dtype="<f8").view("<u8").tolist()
    if type_name == "f32":
        return np.asarray(d, dtype="<f4").view("<u4").tolist()
    if type_name == "bool":
        return [bool(x) for x in d]
    if type_name == "string":
        return [str(x) for x in d]
    return [int(x) for x in d]


def time_ns(channel):
    try:
        t = channel.time_track(absolute_time=True, accuracy="ns")
    except KeyError:
        return None
    return t.astype("datetime64[ns]").astype("int64").tolist()


def dump(path):
    f = TdmsFile.read(path, raw_timestamps=True)
    groups = []
    for g in f.groups():
        channels = []
        for c in g.channels():
            code = c.data_type.enum_value if c.data_type is not None else None
            type_name = TYPE_NAMES.get(code, None if code is None else "code %#x" % code)
            channels.append({
                "name": c.name,
                "properties": props(c.properties),
                "type": type_name,
                "data": data(c, type_name),
                "time_ns": time_ns(c),
            })
        groups.append({"name": g.name, "properties": props(g.properties), "channels": channels})
    return {"properties": props(f.properties), "groups": groups}


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: dump_tdms.py FILE")
    json.dump(dump(sys.argv[1]), sys.stdout)
    sys.stdout.write("\n")
