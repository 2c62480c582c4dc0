"""Test metrics, as section 9 reports them and a little more."""

from __future__ import annotations

import math

import numpy as np
import torch

from .data import SECTORS, Split
from .model import SeaStateModel


@torch.no_grad()
def predict(model: SeaStateModel, x: np.ndarray, batch: int = 256, device: str | torch.device = "cpu") -> dict[str, np.ndarray]:
    """The exported outputs for [rows, C, N] inputs, in float32 as the graph computes them."""
    model.eval()
    device = torch.device(device)
    out = {"hs": [], "tp": [], "sector_probabilities": [], "direction_sincos": [], "hs_log_std": [], "tp_log_std": []}
    for start in range(0, x.shape[0], batch):
        xb = torch.from_numpy(np.ascontiguousarray(x[start : start + batch])).to(device)
        for k, v in zip(out, model(xb)):
            out[k].append(v.cpu().numpy())
    if x.shape[0] == 0:
        return {"hs": np.zeros(0, np.float32), "tp": np.zeros(0, np.float32),
                "sector_probabilities": np.zeros((0, SECTORS), np.float32), "direction_sincos": np.zeros((0, 2), np.float32),
                "hs_log_std": np.zeros(0, np.float32), "tp_log_std": np.zeros(0, np.float32)}
    return {k: np.concatenate(v) for k, v in out.items()}


def percentage_errors(pred: np.ndarray, true: np.ndarray) -> dict:
    e = 100.0 * (pred.astype(np.float64) - true) / true
    a = np.abs(e)
    return {
        "mean_abs_pct": float(a.mean()),
        "std_abs_pct": float(a.std()),
        "bias_pct": float(e.mean()),
        "p90_abs_pct": float(np.percentile(a, 90)),
        "max_abs_pct": float(a.max()),
        "mae": float(np.abs(pred - true).mean()),
        "rmse": float(math.sqrt(np.mean((pred.astype(np.float64) - true) ** 2))),
    }


Z50 = 0.6744897501960817  # a central 50 % interval of a normal is ±Z50 σ
Z90 = 1.6448536269514722  # and a 90 % one ±Z90 σ


def coverage(pred: np.ndarray, log_std: np.ndarray, true: np.ndarray) -> dict:
    """Share of the truths inside the central 50 % and 90 % intervals exp(ln pred ± z σ)."""
    u = np.abs(np.log(true) - np.log(pred.astype(np.float64))) / np.maximum(log_std.astype(np.float64), 1e-12)
    return {"coverage_50": float((u <= Z50).mean()), "coverage_90": float((u <= Z90).mean()),
            "mean_log_std": float(np.mean(log_std))}


def scores(p: dict[str, np.ndarray], key: str, true: np.ndarray, rows=slice(None)) -> dict:
    """Percentage errors and interval coverage of output `key` ("hs" or "tp") over `rows`."""
    pred, log_std = p[key][rows], p[f"{key}_log_std"][rows]
    return {**percentage_errors(pred, true[rows]), **coverage(pred, log_std, true[rows])}


def expected_calibration_error(probabilities: np.ndarray, sector: np.ndarray, bins: int = 10) -> dict:
    """ECE of the most probable sector (Guo et al. 2017): |accuracy − confidence| averaged over
    equal-width confidence bins, weighted by their counts; with the bins for a reliability plot."""
    conf = probabilities.max(axis=1).astype(np.float64)
    hit = (probabilities.argmax(axis=1) + 1 == sector).astype(np.float64)
    edges = np.linspace(0.0, 1.0, bins + 1)
    rows, ece = [], 0.0
    for k in range(bins):
        m = (conf > edges[k]) & (conf <= edges[k + 1]) if k else (conf >= 0) & (conf <= edges[1])
        if m.any():
            ece += m.mean() * abs(hit[m].mean() - conf[m].mean())
            rows.append({"lo": float(edges[k]), "hi": float(edges[k + 1]), "windows": int(m.sum()),
                         "confidence": float(conf[m].mean()), "accuracy": float(hit[m].mean())})
    return {"ece": float(ece), "bins": rows}


def sector_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Circular distance in sectors (1 and 12 are neighbours)."""
    d = np.abs(a - b) % SECTORS
    return np.minimum(d, SECTORS - d)


def sector_from_sincos(sincos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    deg = np.degrees(np.arctan2(sincos[:, 0], sincos[:, 1])) % 360.0
    return deg, (((deg + 15.0) % 360.0) // 30.0).astype(np.int64) + 1


def evaluate(model: SeaStateModel, split: Split, device="cpu") -> dict | None:
    """Metrics on a split, or None when it is empty."""
    if len(split) == 0:
        return None
    p = predict(model, split.x, device=device)
    pred_sector = p["sector_probabilities"].argmax(axis=1) + 1
    dist = sector_distance(pred_sector, split.sector)
    confusion = np.zeros((SECTORS, SECTORS), dtype=np.int64)
    np.add.at(confusion, (split.sector - 1, pred_sector - 1), 1)
    deg, sc_sector = sector_from_sincos(p["direction_sincos"])
    ang = np.abs((deg - split.direction_deg + 180.0) % 360.0 - 180.0)
    out = {
        "windows": len(split),
        "hs": scores(p, "hs", split.hs),
        "tp": scores(p, "tp", split.tp),
        "sector_calibration": expected_calibration_error(p["sector_probabilities"], split.sector),
        "sector": {
            "accuracy": float((dist == 0).mean()),
            "within_one_accuracy": float((dist <= 1).mean()),
            "confusion": {"rows": "true sector 1..12", "columns": "estimated sector 1..12", "counts": confusion.tolist()},
        },
        "direction_sincos": {
            "mean_abs_error_deg": float(ang.mean()),
            "p90_abs_error_deg": float(np.percentile(ang, 90)),
            "sector_accuracy": float((sc_sector == split.sector).mean()),
        },
    }
    if split.sea_state is not None:
        per = {}
        for code in sorted(set(split.sea_state.tolist()) - {0}):
            m = split.sea_state == code
            per[str(code)] = {
                "windows": int(m.sum()),
                "hs": scores(p, "hs", split.hs, m),
                "tp": scores(p, "tp", split.tp, m),
                "sector_accuracy": float((pred_sector[m] == split.sector[m]).mean()),
            }
        out["per_sea_state"] = per
    return out


def summary(m: dict | None) -> dict | None:
    """The few numbers that travel in the model's metadata."""
    if m is None:
        return None
    return {
        "windows": m["windows"],
        "hs_mean_abs_pct": m["hs"]["mean_abs_pct"],
        "hs_std_abs_pct": m["hs"]["std_abs_pct"],
        "hs_bias_pct": m["hs"]["bias_pct"],
        "hs_p90_abs_pct": m["hs"]["p90_abs_pct"],
        "tp_mean_abs_pct": m["tp"]["mean_abs_pct"],
        "tp_std_abs_pct": m["tp"]["std_abs_pct"],
        "tp_bias_pct": m["tp"]["bias_pct"],
        "tp_p90_abs_pct": m["tp"]["p90_abs_pct"],
        "sector_accuracy": m["sector"]["accuracy"],
        "sector_within_one_accuracy": m["sector"]["within_one_accuracy"],
        "direction_mean_abs_error_deg": m["direction_sincos"]["mean_abs_error_deg"],
        "hs_coverage_90": m["hs"]["coverage_90"],
        "tp_coverage_90": m["tp"]["coverage_90"],
        "sector_ece": m["sector_calibration"]["ece"],
    }
