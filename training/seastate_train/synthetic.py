"""Synthetic dataset tables that follow the `seastate dataset` contract.

For tests and for sizing the model. `sea="regular"`: each window is one sine per channel whose
amplitude grows with Hs and whose period is Tp, with the direction in the ratios and signs of
roll and pitch against heave (sin b in roll, cos b in pitch), plus a little noise; a small
network learns it in a few epochs. `sea="irregular"`: the same pattern over five wave
components drawn from a Pierson-Moskowitz spectrum of (Hs, Tp) and passed through toy
second-order responses, so that a 40-s window holds a random share of the sea's energy, as in
the thesis' five-component seas. Neither is a model of the vessel: the physics lives in
`seastate simulate`.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .data import METADATA_KEY, SECTORS, sector_of

# Heave, roll and pitch: the channels a synthetic table has (the reference thesis' input).
CHANNELS = ("linear_z", "angular_x", "angular_y")
UNITS = {"linear_z": "m/s^2", "angular_x": "rad/s^2", "angular_y": "rad/s^2"}


def _components(rng: np.random.Generator, hs: float, wp: float, count: int = 5):
    """Five components at random frequencies in [0.7, 2.5] wp, amplitudes sqrt(2 S dw)."""
    lo, hi = 0.7 * wp, 2.5 * wp
    w = np.sort(rng.uniform(lo, hi, count))
    s = 5.0 / 16.0 * hs**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (wp / w) ** 4)
    # dw from the spread of the grid, so that the components' variance is that of the band
    a = np.sqrt(2.0 * s * (hi - lo) / count)
    return w, a, rng.uniform(0.0, 2.0 * math.pi, count)


def _response(w: np.ndarray, wn: float, zeta: float) -> np.ndarray:
    """|H| of a damped second-order system with natural frequency wn [rad/s]."""
    r = w / wn
    return 1.0 / np.sqrt((1.0 - r**2) ** 2 + (2.0 * zeta * r) ** 2)


def write(
    path: str | Path,
    cases: int = 60,
    windows_per_case: int = 2,
    window_samples: int = 200,
    sample_rate_hz: float = 20.0,
    seed: int = 1,
    split_fractions: tuple[float, float, float] = (0.7, 0.15, 0.15),
    metadata_in: str = "parquet",
    noise: float = 0.05,
    sea: str = "regular",
    directions: tuple[float, float] = (0.0, 360.0),
) -> dict:
    """Writes a table of `cases * windows_per_case` rows; returns its metadata.

    `metadata_in` is "parquet" (key-value metadata) or "sidecar" (`<path>.json`). Splits are by
    case, so all windows of a case fall in one split. Each case's direction is drawn uniformly
    from `directions` [deg].
    """
    if sea not in ("regular", "irregular"):
        raise ValueError(f"sea must be 'regular' or 'irregular', not {sea!r}")
    path = Path(path)
    rng = np.random.default_rng(seed)
    n = window_samples
    fs = sample_rate_hz
    window_s = n / fs
    stride_s = window_s
    t = np.arange(n) / fs

    order = rng.permutation(cases)
    n_train = int(round(split_fractions[0] * cases))
    n_val = int(round(split_fractions[1] * cases))
    case_split = np.empty(cases, dtype=object)
    case_split[order[:n_train]] = "train"
    case_split[order[n_train : n_train + n_val]] = "validation"
    case_split[order[n_train + n_val :]] = "test"

    rows = cases * windows_per_case
    sig = {c: np.empty((rows, n), dtype=np.float32) for c in CHANNELS}
    cols: dict[str, list] = {k: [] for k in (
        "window_id", "source_file", "case_id", "origin", "kind", "spectrum", "seed", "sea_state",
        "hs_m", "tp_s", "direction_deg", "sector", "sector_onehot", "window_start_s",
        "window_start_ns", "sample_rate_hz", "split",
    )}
    r = 0
    for case in range(cases):
        hs = float(rng.uniform(0.01, 0.10))
        tp = float(rng.uniform(0.6, 1.6))
        beta = float(rng.uniform(*directions))
        k = sector_of(beta)
        omega = 2.0 * math.pi / tp
        amp = hs * omega**2  # an acceleration amplitude that grows with Hs and falls with Tp
        b = math.radians(beta)
        case_seed = int(rng.integers(0, 2**63))
        if sea == "irregular":
            w_i, a_i, e_i = _components(rng, hs, omega)
        for w in range(windows_per_case):
            start = w * stride_s
            eps = lambda: noise * amp * rng.standard_normal(n)
            if sea == "irregular":
                arg = np.outer(t + start, w_i) + e_i  # [N, 5]
                acc = a_i * w_i**2
                sig["linear_z"][r] = np.sin(arg) @ (acc * _response(w_i, 6.0, 0.5)) + eps()
                sig["angular_x"][r] = 2.0 * math.sin(b) * (np.cos(arg) @ (acc * _response(w_i, 4.5, 0.1))) + eps()
                sig["angular_y"][r] = 2.0 * math.cos(b) * (np.sin(arg) @ (acc * _response(w_i, 7.0, 0.4))) + eps()
            else:
                arg = omega * (t + start) + float(rng.uniform(0.0, 2.0 * math.pi))
                sig["linear_z"][r] = amp * np.sin(arg) + eps()
                sig["angular_x"][r] = 2.0 * amp * math.sin(b) * np.cos(arg) + eps()
                sig["angular_y"][r] = 2.0 * amp * math.cos(b) * np.sin(arg) + eps()
            onehot = [0.0] * SECTORS
            onehot[k - 1] = 1.0
            cid = f"synthetic-{case:05d}"
            cols["window_id"].append(f"{cid}/{w}")
            cols["source_file"].append(f"{cid}.mcap")
            cols["case_id"].append(cid)
            cols["origin"].append("simulation")
            cols["kind"].append(sea)
            cols["spectrum"].append("regular" if sea == "regular" else "pierson-moskowitz")
            cols["seed"].append(case_seed)
            cols["sea_state"].append(None)
            cols["hs_m"].append(hs)
            cols["tp_s"].append(tp)
            cols["direction_deg"].append(beta)
            cols["sector"].append(k)
            cols["sector_onehot"].append(onehot)
            cols["window_start_s"].append(start)
            cols["window_start_ns"].append(int(round(start * 1e9)))
            cols["sample_rate_hz"].append(fs)
            cols["split"].append(str(case_split[case]))
            r += 1

    f32list = pa.list_(pa.float32())
    arrays = {
        "window_id": pa.array(cols["window_id"], pa.utf8()),
        "source_file": pa.array(cols["source_file"], pa.utf8()),
        "case_id": pa.array(cols["case_id"], pa.utf8()),
        "origin": pa.array(cols["origin"], pa.utf8()),
        "kind": pa.array(cols["kind"], pa.utf8()),
        "spectrum": pa.array(cols["spectrum"], pa.utf8()),
        "seed": pa.array(cols["seed"], pa.uint64()),
        "sea_state": pa.array(cols["sea_state"], pa.uint8()),
        "hs_m": pa.array(cols["hs_m"], pa.float64()),
        "tp_s": pa.array(cols["tp_s"], pa.float64()),
        "direction_deg": pa.array(cols["direction_deg"], pa.float64()),
        "sector": pa.array(cols["sector"], pa.uint8()),
        "sector_onehot": pa.array(cols["sector_onehot"], f32list),
        "window_start_s": pa.array(cols["window_start_s"], pa.float64()),
        "window_start_ns": pa.array(cols["window_start_ns"], pa.int64()),
        "sample_rate_hz": pa.array(cols["sample_rate_hz"], pa.float64()),
        "split": pa.array(cols["split"], pa.utf8()),
    }
    for c in CHANNELS:
        flat = pa.array(sig[c].reshape(-1), pa.float32())
        offsets = pa.array(np.arange(0, rows * n + 1, n, dtype=np.int32), pa.int32())
        arrays[c] = pa.ListArray.from_arrays(offsets, flat)
    table = pa.table(arrays)

    train = np.array(cols["split"]) == "train"
    h = hashlib.sha256()
    for c in CHANNELS:
        h.update(sig[c].tobytes())
    h.update(np.array(cols["hs_m"]).tobytes())
    meta = {
        "format_version": 1,
        "channels": list(CHANNELS),
        "units": {c: UNITS[c] for c in CHANNELS},
        "window_s": window_s,
        "stride_s": stride_s,
        "sample_rate_hz": fs,
        "window_samples": n,
        "split": {
            "by": "case",
            "seed": seed,
            "fractions": {"train": split_fractions[0], "validation": split_fractions[1], "test": split_fractions[2]},
            "rows": {s: int((np.array(cols["split"]) == s).sum()) for s in ("train", "validation", "test")},
        },
        "normalisation": {
            c: {
                "mean": float(sig[c][train].astype(np.float64).mean()) if train.any() else 0.0,
                "std": float(sig[c][train].astype(np.float64).std()) if train.any() else 1.0,
            }
            for c in CHANNELS
        },
        "dataset_sha256": h.hexdigest(),
        "seastate_version": "synthetic",
    }
    blob = json.dumps(meta).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    if metadata_in == "parquet":
        table = table.replace_schema_metadata({METADATA_KEY: blob})
    elif metadata_in == "sidecar":
        Path(str(path) + ".json").write_bytes(blob)
    else:
        raise ValueError(f"metadata_in must be 'parquet' or 'sidecar', not {metadata_in!r}")
    pq.write_table(table, path)
    return meta


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description="Write a synthetic dataset table following the seastate dataset contract.")
    p.add_argument("out")
    p.add_argument("--cases", type=int, default=60)
    p.add_argument("--windows-per-case", type=int, default=2)
    p.add_argument("--window-samples", type=int, default=800)
    p.add_argument("--sample-rate", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sea", choices=("regular", "irregular"), default="regular")
    p.add_argument("--split", default="0.7,0.15,0.15", help="train,validation,test shares of the cases (default 0.7,0.15,0.15)")
    p.add_argument("--sidecar", action="store_true", help="metadata in <out>.json instead of the Parquet file")
    a = p.parse_args(argv)
    shares = tuple(float(v) for v in a.split.split(","))
    if len(shares) != 3:
        p.error("--split takes three shares: train,validation,test")
    write(a.out, a.cases, a.windows_per_case, a.window_samples, a.sample_rate, a.seed,
          split_fractions=shares, metadata_in="sidecar" if a.sidecar else "parquet", sea=a.sea)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
