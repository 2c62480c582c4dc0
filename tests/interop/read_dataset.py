"""Read a seastate dataset the way a training script does, and check it.

    python read_dataset.py DATA.parquet

With pyarrow only (no seastate code): the column types of the table contract, the metadata
JSON under the Parquet key-value key `seastate.dataset`, an input array of shape
[rows, channels, N] float32 and one-hot targets, the content hash recomputed from the columns
(the byte layout of docs/dataset.md), and the normalisation statistics recomputed from the
training rows. Prints one JSON object; exits 1 when a check fails.
"""

import hashlib
import json
import struct
import sys

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

# The contract at the Parquet level: (physical type, logical type) of each column, and the
# Arrow type pyarrow reads it as (from the Arrow schema stored beside the table).
UTF8 = ("BYTE_ARRAY", "String")
F64 = ("DOUBLE", "None")
CONTRACT = {
    "window_id": UTF8,
    "source_file": UTF8,
    "case_id": UTF8,
    "origin": UTF8,
    "kind": UTF8,
    "spectrum": UTF8,
    "seed": ("INT64", "Int(bitWidth=64, isSigned=false)"),
    "sea_state": ("INT32", "Int(bitWidth=8, isSigned=false)"),
    "hs_m": F64,
    "tp_s": F64,
    "direction_deg": F64,
    "sector": ("INT32", "Int(bitWidth=8, isSigned=false)"),
    "window_start_s": F64,
    "window_start_ns": ("INT64", "None"),
    "sample_rate_hz": F64,
    "split": UTF8,
}
LIST_F32 = ("FLOAT", "None")


ARROW = {
    "seed": pa.uint64(),
    "sea_state": pa.uint8(),
    "sector": pa.uint8(),
    "window_start_ns": pa.int64(),
}


def arrow_type(name, want):
    if want == UTF8:
        return pa.string()
    return ARROW.get(name, pa.float64())


def is_f32_list(t):
    return pa.types.is_list(t) and t.value_type == pa.float32()


def content_hash(table, channels):
    """SHA-256 of the rows as docs/dataset.md lays them out."""
    h = hashlib.sha256()
    cols = {c: table.column(c).to_pylist() for c in ["window_id", "split", "hs_m", "tp_s", "direction_deg", "sector"]}
    signals = [table.column(c).to_pylist() for c in channels]
    for i in range(table.num_rows):
        wid = cols["window_id"][i].encode()
        h.update(struct.pack("<Q", len(wid)) + wid)
        split = (cols["split"][i] or "").encode()
        h.update(struct.pack("<Q", len(split)) + split)
        for c in ["hs_m", "tp_s", "direction_deg"]:
            v = cols[c][i]
            h.update(b"\x00" if v is None else b"\x01" + struct.pack("<d", v))
        s = cols["sector"][i]
        h.update(b"\x00" if s is None else bytes([1, s]))
        for sig in signals:
            x = np.asarray(sig[i], dtype="<f4")
            h.update(struct.pack("<Q", len(x)) + x.tobytes())
    return h.hexdigest()


def main(path):
    problems = []
    pf = pq.ParquetFile(path)
    meta = json.loads(pf.metadata.metadata[b"seastate.dataset"])
    table = pf.read()
    schema = table.schema
    channels = meta["channels"]
    parquet = {}
    for i in range(len(pf.schema)):
        c = pf.schema.column(i)
        parquet[c.path] = (c.physical_type, str(c.logical_type), c.max_repetition_level)
    for name, want in CONTRACT.items():
        got = parquet.get(name)
        if got is None or got[:2] != want or got[2] != 0:
            problems.append(f"{name}: Parquet {got}, contract {want}")
        if schema.field(name).type != arrow_type(name, want):
            problems.append(f"{name}: read as {schema.field(name).type}, contract {arrow_type(name, want)}")
    for name in channels + ["sector_onehot"]:
        got = parquet.get(f"{name}.list.element")
        if got is None or got[:2] != LIST_F32 or got[2] != 1:
            problems.append(f"{name}: Parquet {got}, contract list<float32>")
        if not is_f32_list(schema.field(name).type):
            problems.append(f"{name}: read as {schema.field(name).type}, contract list<float32>")
    n = meta["window_samples"]

    # The input array and targets exactly as a training recipe builds them.
    train = table.filter(pc.equal(table.column("split"), "train"))
    x = np.stack(
        [np.stack([np.asarray(v, dtype=np.float32) for v in train.column(c).to_pylist()]) for c in channels],
        axis=1,
    )
    y_sector = np.stack([np.asarray(v, dtype=np.float32) for v in train.column("sector_onehot").to_pylist()])
    y_hs = train.column("hs_m").to_numpy()
    if x.shape != (train.num_rows, len(channels), n) or x.dtype != np.float32:
        problems.append(f"input array {x.shape} {x.dtype}")
    if not np.array_equal(np.argmax(y_sector, axis=1) + 1, train.column("sector").to_numpy()):
        problems.append("one-hot argmax + 1 differs from sector")
    if not np.isfinite(x).all() or not np.isfinite(y_hs).all():
        problems.append("non-finite values in the training rows")

    # Normalisation from the training rows only, per channel.
    for k, c in enumerate(channels):
        samples = x[:, k, :].astype(np.float64)
        want = meta["normalisation"][c]
        mean, std = samples.mean(), samples.std()
        if abs(mean - want["mean"]) > 1e-9 * (1 + abs(mean)) or abs(std - want["std"]) > 1e-9 * std:
            problems.append(f"normalisation of {c}: {mean}, {std} vs {want}")

    # Splits by case.
    sides = {}
    for case, split in zip(table.column("case_id").to_pylist(), table.column("split").to_pylist()):
        sides.setdefault(case, set()).add(split)
    if any(len(s) > 1 for s in sides.values()):
        problems.append("a case on two sides of the split")

    sha = content_hash(table, channels)
    if sha != meta["dataset_sha256"]:
        problems.append(f"content sha256 {sha} != metadata {meta['dataset_sha256']}")

    out = {
        "ok": not problems,
        "problems": problems,
        "rows": table.num_rows,
        "train_rows": train.num_rows,
        "x_shape": list(x.shape),
        "x_dtype": str(x.dtype),
        "channels": channels,
        "sha256": sha,
        "splits": sorted({s for s in table.column("split").to_pylist() if s}),
        "row_groups": pf.num_row_groups,
    }
    print(json.dumps(out))
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
