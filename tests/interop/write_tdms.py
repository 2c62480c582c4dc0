#!/usr/bin/env python3
"""Write TDMS files with npTDMS's writer (TdmsWriter), for the project's TDMS reader to read.

    write_tdms.py DIR

Writes DIR/nptdms-types.tdms (every data type the reader takes, in three segments, the third
with only some of the channels, a new one and changed properties) and
DIR/nptdms-waveform-4712.tdms (a version 4712 file with a float64 waveform in two segments).
"""

import os
import sys

import numpy as np
from nptdms import TdmsWriter, RootObject, GroupObject, ChannelObject
from nptdms.timestamp import TdmsTimestamp

TYPES = ["int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
         "float32", "float64"]


def numeric(dtype, seg):
    info = np.iinfo(dtype) if dtype.startswith(("int", "uint")) else np.finfo(dtype)
    base = np.arange(5, dtype="float64") * 3 - 4 + seg * 100
    if dtype.startswith("uint"):
        base = np.abs(base)
    v = base.astype(dtype)
    v[0] = info.max
    v[1] = info.min
    if dtype.startswith("float"):
        v[2] = np.array(1, dtype) / np.array(3, dtype)
        v[3] = np.nan if seg == 1 else -np.inf
    return v


def types_file(path):
    root = RootObject(properties={
        "title": "npTDMS-written file",
        "run": np.int8(-7),
        "big": np.uint64(2**64 - 1),
        "ratio": np.float32(0.1),
        "ok": True,
        "started": TdmsTimestamp(3_700_000_000, 2**63 + 12345),
    })
    group = GroupObject("Rig", properties={"basin": "MC-Lab", "scale": 1 / 90})
    wave = {
        "wf_start_time": TdmsTimestamp(3_700_000_000, 2**62),
        "wf_start_offset": 0.25,
        "wf_increment": 0.02,
    }
    with TdmsWriter(path) as w:
        for seg in range(2):
            channels = [ChannelObject("Rig", t, numeric(t, seg),
                                      properties=dict(wave) if t == "float64" else None)
                        for t in TYPES]
            channels.append(ChannelObject("Rig", "flags", np.array([True, False, seg == 1])))
            channels.append(ChannelObject("Rig", "notes", ["", "wave %d" % seg, "bølge ≈"]))
            channels.append(ChannelObject(
                "Rig", "stamps",
                np.array(["2021-03-04T05:06:07.123456789", "1904-01-01T00:00:00",
                          "2262-01-01T00:00:00.000000001"], dtype="datetime64[ns]")))
            w.write_segment([root, group] + channels)
        w.write_segment([
            ChannelObject("Rig", "float64", np.array([7.5, -0.0]),
                          properties={"wf_increment": 0.04}),
            ChannelObject("Rig", "notes", ["only here"]),
            ChannelObject("Other", "late", np.array([1, 2, 3], dtype="int16"),
                          properties={"unit": "mm"}),
        ])


def waveform_file(path):
    t = np.linspace(0, 2 * np.pi, 200)
    props = {
        "wf_start_time": TdmsTimestamp(3_800_000_000, 1234567890123456789),
        "wf_start_offset": 0.0,
        "wf_increment": 0.05,
        "wf_samples": 100,
    }
    with TdmsWriter(path, version=4712) as w:
        w.write_segment([ChannelObject("Motion", "heave", np.sin(t[:100]), properties=props)])
        w.write_segment([ChannelObject("Motion", "heave", np.sin(t[100:]))])


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: write_tdms.py DIR")
    types_file(os.path.join(sys.argv[1], "nptdms-types.tdms"))
    waveform_file(os.path.join(sys.argv[1], "nptdms-waveform-4712.tdms"))
