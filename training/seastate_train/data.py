"""The dataset table of `seastate dataset`: Parquet, one row per window.

The signal channels are `list<float32>` columns of exactly `window_samples` values; their
order, units, the window geometry and the training split's normalisation are in the dataset
metadata (JSON under the Parquet key-value key `seastate.dataset`, or in `<path>.json`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

METADATA_KEY = "seastate.dataset"
SECTORS = 12
SPLITS = ("train", "validation", "test")


def sector_of(direction_deg: float) -> int:
    """Sector k in 1..12 covers [(k-1)*30 - 15, (k-1)*30 + 15) degrees (docs/channels.md)."""
    return int(((direction_deg + 15.0) % 360.0) // 30.0) + 1


class DatasetError(Exception):
    """A dataset that does not follow the table contract; the message names file and field."""


@dataclass
class Split:
    """The windows of one split: inputs `[rows, C, N]` float32 and their labels."""

    x: np.ndarray  # [rows, C, N] float32
    hs: np.ndarray  # [rows] float64, m
    tp: np.ndarray  # [rows] float64, s
    direction_deg: np.ndarray  # [rows] float64
    sector: np.ndarray  # [rows] int64, 1..12
    onehot: np.ndarray  # [rows, 12] float32
    window_id: list[str] = field(default_factory=list)
    case_id: list[str] = field(default_factory=list)
    start_s: np.ndarray | None = None  # [rows] window start in its recording [s], when the table has it
    sea_state: np.ndarray | None = None  # [rows] Table 3 code (0 where the table has none)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def take(self, idx: np.ndarray) -> "Split":
        return Split(
            x=self.x[idx],
            hs=self.hs[idx],
            tp=self.tp[idx],
            direction_deg=self.direction_deg[idx],
            sector=self.sector[idx],
            onehot=self.onehot[idx],
            window_id=[self.window_id[i] for i in idx],
            case_id=[self.case_id[i] for i in idx],
            start_s=None if self.start_s is None else self.start_s[idx],
            sea_state=None if self.sea_state is None else self.sea_state[idx],
        )


@dataclass
class Dataset:
    path: Path
    metadata: dict
    channels: list[str]
    sample_rate_hz: float
    window_samples: int
    window_s: float
    splits: dict[str, Split]
    sha256: str
    notes: list[str] = field(default_factory=list)

    def kind(self) -> str | None:
        """"regular" or "irregular" when the table's labels say so (its `kind` column)."""
        return self.metadata.get("_kind")

    def normalisation(self) -> dict[str, dict[str, float]]:
        """Per-channel mean and std of the training split: from the metadata, else computed."""
        given = self.metadata.get("normalisation") or {}
        if all(c in given for c in self.channels):
            out = {}
            for c in self.channels:
                mean, std = float(given[c]["mean"]), float(given[c]["std"])
                if not (math.isfinite(mean) and math.isfinite(std)) or std < 0:
                    raise DatasetError(f"{self.path}: normalisation of {c!r} is not a finite mean and std >= 0")
                out[c] = {"mean": mean, "std": std}
            return out
        train = self.splits["train"]
        if len(train) == 0:
            raise DatasetError(f"{self.path}: no normalisation in the metadata and an empty training split")
        self.notes.append("normalisation computed from the training split (not in the metadata)")
        x = train.x.astype(np.float64)
        return {
            c: {"mean": float(x[:, i].mean()), "std": float(x[:, i].std())}
            for i, c in enumerate(self.channels)
        }


def read_metadata(path: Path, table_metadata: dict | None) -> dict:
    """The dataset metadata: Parquet key-value `seastate.dataset`, else the sidecar `<path>.json`."""
    raw = (table_metadata or {}).get(METADATA_KEY.encode())
    origin = f"{path} (Parquet key {METADATA_KEY})"
    if raw is None:
        sidecar = Path(str(path) + ".json")
        if not sidecar.exists():
            raise DatasetError(f"{path}: no dataset metadata (no Parquet key {METADATA_KEY!r} and no {sidecar.name})")
        raw = sidecar.read_bytes()
        origin = str(sidecar)
    try:
        meta = json.loads(raw)
    except ValueError as e:
        raise DatasetError(f"{origin}: dataset metadata is not JSON: {e}") from None
    if not isinstance(meta, dict):
        raise DatasetError(f"{origin}: dataset metadata is not a JSON object")
    if meta.get("format_version") != 1:
        raise DatasetError(f"{origin}: format_version {meta.get('format_version')!r}, this recipe reads 1")
    for key in ("channels", "sample_rate_hz", "window_samples"):
        if key not in meta:
            raise DatasetError(f"{origin}: dataset metadata has no {key!r}")
    return meta


def _list_column(table: pa.Table, name: str, n: int, path: Path) -> np.ndarray:
    """A list<float> column with exactly n values per row, as a [rows, n] float32 array."""
    if name not in table.column_names:
        raise DatasetError(f"{path}: no column {name!r}")
    col = table.column(name).combine_chunks()
    if not (pa.types.is_list(col.type) or pa.types.is_large_list(col.type) or pa.types.is_fixed_size_list(col.type)):
        raise DatasetError(f"{path}: column {name!r} is {col.type}, not a list of floats")
    if col.null_count:
        raise DatasetError(f"{path}: column {name!r} has {col.null_count} null rows")
    rows = len(col)
    if pa.types.is_fixed_size_list(col.type):
        lengths = np.full(rows, col.type.list_size)
    else:
        offsets = col.offsets.to_numpy()
        lengths = np.diff(offsets)
    bad = np.nonzero(lengths != n)[0]
    if bad.size:
        raise DatasetError(
            f"{path}: column {name!r} row {int(bad[0])} has {int(lengths[bad[0]])} samples, the metadata says {n}"
        )
    values = col.flatten()
    if values.null_count:
        raise DatasetError(f"{path}: column {name!r} has null samples")
    arr = values.to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    return arr.reshape(rows, n)


def _scalar(table: pa.Table, name: str, path: Path, dtype) -> np.ndarray:
    if name not in table.column_names:
        raise DatasetError(f"{path}: no column {name!r}")
    col = table.column(name)
    if col.null_count:
        raise DatasetError(f"{path}: column {name!r} has {col.null_count} nulls")
    return col.to_numpy().astype(dtype)


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load(path: str | Path) -> Dataset:
    """Reads the whole table into memory, split by the `split` column."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no such file")
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as e:
        raise DatasetError(f"{path}: not a readable Parquet file: {e}") from None
    # `seastate dataset` writes its JSON as file-level key-value metadata, which pyarrow does
    # not copy into the schema it reads when the file stores its own Arrow schema.
    file_meta = dict(pq.ParquetFile(path).metadata.metadata or {})
    meta = read_metadata(path, {**file_meta, **(table.schema.metadata or {})})
    channels = [str(c) for c in meta["channels"]]
    n = int(meta["window_samples"])
    fs = float(meta["sample_rate_hz"])
    window_s = float(meta.get("window_s", n / fs))
    if n <= 0 or fs <= 0 or not channels:
        raise DatasetError(f"{path}: window_samples, sample_rate_hz and channels must be positive / non-empty")

    x = np.stack([_list_column(table, c, n, path) for c in channels], axis=1)  # [rows, C, N]
    if not np.isfinite(x).all():
        raise DatasetError(f"{path}: signal columns hold non-finite samples")
    hs = _scalar(table, "hs_m", path, np.float64)
    tp = _scalar(table, "tp_s", path, np.float64)
    direction = _scalar(table, "direction_deg", path, np.float64)
    sector = _scalar(table, "sector", path, np.int64)
    onehot = _list_column(table, "sector_onehot", SECTORS, path)
    split = [str(s) for s in table.column("split").to_pylist()] if "split" in table.column_names else None
    if split is None:
        raise DatasetError(f"{path}: no column 'split'")
    window_id = [str(s) for s in table.column("window_id").to_pylist()] if "window_id" in table.column_names else [
        str(i) for i in range(len(hs))
    ]
    case_id = [str(s) for s in table.column("case_id").to_pylist()] if "case_id" in table.column_names else list(window_id)

    start_s = _scalar(table, "window_start_s", path, np.float64) if "window_start_s" in table.column_names else None
    sea_state = None
    if "sea_state" in table.column_names:
        sea_state = np.array([0 if v is None else int(v) for v in table.column("sea_state").to_pylist()], dtype=np.int64)

    if ((sector < 1) | (sector > SECTORS)).any():
        raise DatasetError(f"{path}: column 'sector' holds values outside 1..12")
    if (onehot.argmax(axis=1) + 1 != sector).any() or not np.allclose(onehot.sum(axis=1), 1.0):
        raise DatasetError(f"{path}: 'sector_onehot' does not agree with 'sector'")
    if (hs <= 0).any() or (tp <= 0).any():
        raise DatasetError(f"{path}: hs_m and tp_s must be positive (the heads regress their logarithms)")
    unknown = sorted(set(split) - set(SPLITS))
    if unknown:
        raise DatasetError(f"{path}: column 'split' holds {unknown}, expected train|validation|test")

    if "kind" in table.column_names:
        kinds = {str(k) for k in table.column("kind").to_pylist() if k is not None}
        if len(kinds) == 1:
            meta["_kind"] = kinds.pop()
    split_arr = np.array(split)
    full = Split(x, hs, tp, direction, sector, onehot, window_id, case_id, start_s, sea_state)
    splits = {s: full.take(np.nonzero(split_arr == s)[0]) for s in SPLITS}
    sha = str(meta.get("dataset_sha256") or "")
    notes = []
    if not sha:
        sha = file_sha256(path)
        notes.append("dataset_sha256 missing from the metadata: the Parquet file's sha256 is used")
    return Dataset(path, meta, channels, fs, n, window_s, splits, sha, notes)


def hold_out_validation(ds: Dataset, fraction: float, seed: int) -> None:
    """When the table has no validation rows, moves a seeded fraction of the training *cases*
    (all windows of a case together, so no case is on both sides) into validation."""
    if len(ds.splits["validation"]) or len(ds.splits["train"]) < 2:
        return
    train = ds.splits["train"]
    cases = sorted(set(train.case_id))
    rng = np.random.default_rng(seed)
    k = max(1, int(round(fraction * len(cases))))
    if k >= len(cases):
        return
    chosen = set(rng.choice(len(cases), size=k, replace=False).tolist())
    held = {cases[i] for i in chosen}
    mask = np.array([c in held for c in train.case_id])
    ds.splits["validation"] = train.take(np.nonzero(mask)[0])
    ds.splits["train"] = train.take(np.nonzero(~mask)[0])
    ds.notes.append(f"no validation rows: {k} of {len(cases)} training cases held out for early stopping")
