"""The model's domain: what its training windows looked like, so an estimate can say whether its
input lies inside it (`seastate annotate` computes the same features per window, in Rust:
src/annotate/domain.rs; the parity file carries them for the 16 parity windows).

Per window of C channels, 2C + 1 features:

    energy_c     = ln RMS of channel c (mean removed)                       C features
    centroid_c   = ln of the spectral centroid of channel c in the band [Hz]  C features
    regularity   = min over channels of the share of the band's power within ±2 bins of that
                   channel's peak (Hann-windowed periodogram): near 1 for a regular wave, whose
                   every channel responds at the one frequency; well below for an irregular sea

The band is [0.5 min fp, 3 max fp] of the training labels (fp = 1/Tp). The domain is each
feature's [0.1 %, 99.9 %] range over the training windows, widened by 5 % of its width, and the
Mahalanobis distance of the whole vector from the training mean, whose 99.9 % quantile over the
training windows is the limit; the labels' Hs and Tp ranges travel with it (an estimate beyond
them is an extrapolation).
"""

from __future__ import annotations

import numpy as np

FORMAT_VERSION = 1
PEAK_HALF_WIDTH = 2  # bins either side of the peak: a Hann window's main lobe is ±2 bins
TINY = 1e-12
QUANTILE = 0.001
MARGIN = 0.05


def band_bins(n: int, fs: float, band_hz: tuple[float, float]) -> tuple[int, int]:
    """First and last periodogram bin (inclusive) inside the band, within 1..n/2-1."""
    df = fs / n
    lo = max(1, int(np.ceil(band_hz[0] / df)))
    hi = min(n // 2 - 1, int(np.floor(band_hz[1] / df)))
    return lo, hi


def features(x: np.ndarray, fs: float, band_hz: tuple[float, float]) -> np.ndarray:
    """[rows, 2C + 1] features of [rows, C, N] windows (float64)."""
    x = np.asarray(x, dtype=np.float64)
    rows, c, n = x.shape
    v = x - x.mean(axis=2, keepdims=True)
    energy = 0.5 * np.log(np.maximum((v ** 2).mean(axis=2), TINY ** 2))
    hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    lo, hi = band_bins(n, fs, band_hz)
    p = np.abs(np.fft.rfft(v * hann, axis=2)[:, :, lo : hi + 1]) ** 2
    f = np.arange(lo, hi + 1) * fs / n
    total = np.maximum(p.sum(axis=2), TINY)
    centroid = np.log((p * f).sum(axis=2) / total)
    k = p.argmax(axis=2)
    idx = np.arange(p.shape[2])
    near = np.abs(idx[None, None, :] - k[:, :, None]) <= PEAK_HALF_WIDTH
    share = (p * near).sum(axis=2) / total
    return np.concatenate([energy, centroid, share.min(axis=1, keepdims=True)], axis=1)


def names(channels: list[str]) -> list[str]:
    return [f"energy_{c}" for c in channels] + [f"centroid_{c}" for c in channels] + ["regularity"]


def fit(x: np.ndarray, fs: float, channels: list[str], hs: np.ndarray, tp: np.ndarray, kind: str) -> dict:
    """The domain of the training windows x [rows, C, N], as written to `seastate.domain`."""
    fp = 1.0 / tp
    band = (0.5 * float(fp.min()), min(3.0 * float(fp.max()), 0.45 * fs))
    feats = features(x, fs, band)
    lo = np.quantile(feats, QUANTILE, axis=0)
    hi = np.quantile(feats, 1.0 - QUANTILE, axis=0)
    pad = MARGIN * (hi - lo)
    mean = feats.mean(axis=0)
    cov = np.cov(feats, rowvar=False) + 1e-9 * np.eye(feats.shape[1])
    inv = np.linalg.inv(cov)
    d = feats - mean
    d2 = np.einsum("ij,jk,ik->i", d, inv, d)
    return {
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "band_hz": [band[0], band[1]],
        "features": names(channels),
        "lo": (lo - pad).tolist(),
        "hi": (hi + pad).tolist(),
        "mean": mean.tolist(),
        "inverse_covariance": inv.tolist(),
        "mahalanobis_limit": float(np.sqrt(np.quantile(d2, 1.0 - QUANTILE))),
        "hs_m": [float(hs.min()), float(hs.max())],
        "tp_s": [float(tp.min()), float(tp.max())],
        "windows": int(x.shape[0]),
    }


def outside(domain: dict, feats: np.ndarray) -> np.ndarray:
    """Per window, whether any feature is outside its range or the distance beyond the limit
    (the rule src/annotate/domain.rs applies, without the reasons)."""
    lo, hi = np.array(domain["lo"]), np.array(domain["hi"])
    d = feats - np.array(domain["mean"])
    dist = np.sqrt(np.einsum("ij,jk,ik->i", d, np.array(domain["inverse_covariance"]), d))
    return ((feats < lo) | (feats > hi)).any(axis=1) | (dist > domain["mahalanobis_limit"])
