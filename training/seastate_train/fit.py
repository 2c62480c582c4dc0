"""Training: Adam with a reduce-on-plateau or cosine learning rate, early stopping on the validation
loss, fixed seeds, CPU or CUDA.

Loss (every term is O(1) at the start, so the weights default to 1):

    L = w_hs  * NLL_beta(z_hs, s_hs; (log Hs - mu) / sigma)   regression of Hs (section 7.3.1)
      + w_tp  * NLL_beta(z_tp, s_tp; (log Tp - mu) / sigma)   regression of Tp (section 7.3.2)
      + w_sec * CE(softmax(logits), one-hot sector)            categorical cross-entropy (7.3.3)
      + w_dir * MSE(raw sin/cos, (sin b, cos b))               continuous direction, an extra head

Regressing the standardised logarithms makes the squared error a squared *relative* error
(Hs spans a decade and more), which is what the percentage metrics of section 9 measure.

NLL_beta is the Gaussian negative log-likelihood with a predicted standard deviation e^s,
each window's term weighted by stop-gradient(e^{2 beta s}) (beta-NLL, Seitzer et al. 2022, "On
the pitfalls of heteroscedastic uncertainty estimation"): beta = 0 is the plain likelihood,
which lets the network give up on hard windows by widening them; beta = 1 gives the mean the
gradient of MSE. `--loss mse` trains the means alone (the standard deviations then stay at
their initial value and mean nothing).
"""

from __future__ import annotations

import math
import os
import random
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch.nn import functional as F

from . import mirror
from .data import DatasetError, Split
from .metrics import Z90, predict
from .model import SIGMA_BINS, SeaStateModel


@dataclass
class FitConfig:
    epochs: int = 100
    batch: int = 64
    lr: float = 1e-3
    patience: int = 10
    # "plateau": the learning rate times lr_decay after lr_patience epochs without a better
    # validation loss, down to min_lr; lr_decay 1 keeps it constant. "cosine": from lr down to
    # min_lr along half a cosine over the run (Loshchilov & Hutter 2017, SGDR, without restarts),
    # the run being the epochs or the time limit, whichever ends first.
    schedule: str = "plateau"
    lr_decay: float = 0.5
    lr_patience: int = 3
    min_lr: float = 1e-5
    min_delta: float = 0.0
    seed: int = 0
    w_hs: float = 1.0
    w_tp: float = 1.0
    w_sector: float = 1.0
    w_direction: float = 1.0
    loss: str = "beta-nll"  # "beta-nll" | "mse"
    beta: float = 0.5
    threads: int = 1  # 0: torch's default (one per core)
    device: str = "auto"
    # Each training window is replaced by its port–starboard mirror image with probability 1/2
    # (mirror.py; only for a hull symmetric about its centre plane).
    mirror: bool = False

    def to_dict(self) -> dict:
        return asdict(self)


def seed_everything(seed: int) -> None:
    """Seeds Python, NumPy and torch, and asks torch for deterministic kernels where it has them."""
    # cuBLAS is deterministic only with a fixed workspace; must be set before CUDA starts.
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    torch.backends.cudnn.benchmark = False
    torch.backends.cudnn.deterministic = True


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ValueError(f"--device {name!r}: not a device (auto, cpu, cuda, cuda:N)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"--device {name!r}: PyTorch sees no CUDA device here")
    return device


class Targets:
    """A split's labels as tensors in the units the heads are trained in; with `channels`, also
    each window's port–starboard mirror image (mirror.py), taken where `batch` is asked to flip."""

    def __init__(self, split: Split, model: SeaStateModel, device: torch.device, channels: list[str] | None = None):
        mean = model.target_mean.cpu().double().numpy()
        std = model.target_std.cpu().double().numpy()
        self.x = torch.from_numpy(np.ascontiguousarray(split.x))
        self.z_hs = torch.from_numpy((np.log(split.hs) - mean[0]) / std[0]).float()
        self.z_tp = torch.from_numpy((np.log(split.tp) - mean[1]) / std[1]).float()
        self.onehot = torch.from_numpy(np.ascontiguousarray(split.onehot)).float()
        b = np.radians(split.direction_deg)
        self.sincos = torch.from_numpy(np.stack([np.sin(b), np.cos(b)], axis=1)).float()
        self.device = device
        self.rows = len(split)
        self.mirror = None
        if channels is not None:
            signs = torch.from_numpy(mirror.channel_signs(channels)).view(1, -1, 1)
            onehot_m = torch.from_numpy(mirror.mirrored_onehot(split.direction_deg))
            self.mirror = (signs, onehot_m, self.sincos * torch.tensor([[-1.0, 1.0]]))

    def batch(self, idx: torch.Tensor, flip: torch.Tensor | None = None):
        x, onehot, sincos = self.x[idx], self.onehot[idx], self.sincos[idx]
        if flip is not None:
            signs, onehot_m, sincos_m = self.mirror
            f = flip.view(-1, 1)
            x = torch.where(f.view(-1, 1, 1), x * signs, x)
            onehot = torch.where(f, onehot_m[idx], onehot)
            sincos = torch.where(f, sincos_m[idx], sincos)
        return tuple(t.to(self.device, non_blocking=True) for t in (x, self.z_hs[idx], self.z_tp[idx], onehot, sincos))


def gaussian_nll(mean: torch.Tensor, log_std: torch.Tensor, target: torch.Tensor, beta: float) -> torch.Tensor:
    """Mean beta-weighted Gaussian negative log-likelihood (without the constant ½ ln 2π)."""
    nll = 0.5 * ((target - mean) * torch.exp(-log_std)) ** 2 + log_std
    if beta > 0.0:
        nll = nll * torch.exp(2.0 * beta * log_std).detach()
    return nll.mean()


def regression_loss(mean, log_std, target, cfg: FitConfig) -> torch.Tensor:
    if cfg.loss == "mse":
        return F.mse_loss(mean, target)
    return gaussian_nll(mean, log_std, target, cfg.beta)


def losses(model: SeaStateModel, batch, cfg: FitConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    x, z_hs, z_tp, onehot, sincos = batch
    p_hs, s_hs, p_tp, s_tp, logits, p_sc = model.raw(x)
    parts = {
        "hs": regression_loss(p_hs, s_hs, z_hs, cfg),
        "tp": regression_loss(p_tp, s_tp, z_tp, cfg),
        "sector": F.cross_entropy(logits, onehot),
        "direction": F.mse_loss(p_sc, sincos),
    }
    total = cfg.w_hs * parts["hs"] + cfg.w_tp * parts["tp"] + cfg.w_sector * parts["sector"] + cfg.w_direction * parts["direction"]
    return total, parts


@torch.no_grad()
def evaluate_loss(model: SeaStateModel, data: Targets, cfg: FitConfig) -> dict[str, float]:
    model.eval()
    sums = {"total": 0.0, "hs": 0.0, "tp": 0.0, "sector": 0.0, "direction": 0.0}
    for start in range(0, data.rows, cfg.batch):
        idx = torch.arange(start, min(start + cfg.batch, data.rows))
        total, parts = losses(model, data.batch(idx), cfg)
        n = len(idx)
        sums["total"] += float(total) * n
        for k, v in parts.items():
            sums[k] += float(v) * n
    return {k: v / max(data.rows, 1) for k, v in sums.items()}


@dataclass
class FitResult:
    history: list[dict]
    best_epoch: int
    best_validation_loss: float
    stopped: str  # "early stopping" | "max epochs" | "time limit"
    seconds: float
    seconds_per_epoch: float
    cpu_seconds_per_epoch: float
    device: str
    threads: int


def fit(model: SeaStateModel, train: Split, validation: Split, cfg: FitConfig, log=print,
        time_limit_s: float | None = None, channels: list[str] | None = None) -> FitResult:
    """Trains in place; on return the model holds the weights of the best validation epoch.
    `cfg.mirror` needs the dataset's `channels` (their signs under the mirror)."""
    device = pick_device(cfg.device)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    model.to(device)
    if cfg.mirror and channels is None:
        raise ValueError("mirror: the dataset's channels are needed")
    tr = Targets(train, model, device, channels if cfg.mirror else None)
    va = Targets(validation, model, device)
    if va.rows == 0:
        raise ValueError("early stopping needs validation rows")
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    lr = cfg.lr
    since_decay = 0

    best = math.inf
    best_epoch = 0
    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
    history: list[dict] = []
    stopped = "max epochs"
    t0, c0 = time.perf_counter(), time.process_time()
    epochs_done = 0
    steps_per_epoch = -(-tr.rows // cfg.batch)
    step = 0
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        order = torch.randperm(tr.rows, generator=gen)
        run, seen = 0.0, 0
        te = time.perf_counter()
        lr_first = None
        for start in range(0, tr.rows, cfg.batch):
            idx = order[start : start + cfg.batch]
            if cfg.schedule == "cosine":
                lr = cosine_lr(cfg, run_progress(step, cfg.epochs * steps_per_epoch, time.perf_counter() - t0, time_limit_s))
                set_lr(opt, lr)
            lr_first = lr if lr_first is None else lr_first
            step += 1
            # The validation windows stay as recorded: the loss that picks the epoch is comparable.
            flip = torch.rand(len(idx), generator=gen) < 0.5 if cfg.mirror else None
            opt.zero_grad(set_to_none=True)
            total, _ = losses(model, tr.batch(idx, flip), cfg)
            total.backward()
            opt.step()
            run += float(total.detach()) * len(idx)
            seen += len(idx)
        val = evaluate_loss(model, va, cfg)
        epochs_done = epoch
        row = {"epoch": epoch, "train_loss": run / max(seen, 1), "validation_loss": val["total"],
               "validation": val, "lr": lr_first, "lr_last": lr, "seconds": time.perf_counter() - te}
        history.append(row)
        improved = val["total"] < best - cfg.min_delta
        if improved:
            best, best_epoch = val["total"], epoch
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            since_decay = 0
        else:
            since_decay += 1
        log(f"epoch {epoch:3d}  train {row['train_loss']:.4f}  validation {val['total']:.4f}"
            f"  (hs {val['hs']:.4f} tp {val['tp']:.4f} sector {val['sector']:.4f} dir {val['direction']:.4f})"
            f"  lr {lr_first:.2g}{'' if lr == lr_first else f'-{lr:.2g}'}  {row['seconds']:.1f} s{'  *' if improved else ''}")
        if (cfg.schedule == "plateau" and since_decay >= cfg.lr_patience and lr * cfg.lr_decay >= cfg.min_lr
                and cfg.lr_decay < 1.0):
            lr *= cfg.lr_decay
            set_lr(opt, lr)
            since_decay = 0
        if epoch - best_epoch >= cfg.patience:
            stopped = "early stopping"
            break
        # A limited run ends before an epoch that would end past the limit (at the mean epoch's
        # length so far), so that the fit as a whole keeps within it.
        elapsed = time.perf_counter() - t0
        if time_limit_s is not None and elapsed + elapsed / epoch > time_limit_s:
            stopped = "time limit"
            break
    model.load_state_dict(best_state)
    model.eval()
    seconds = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return FitResult(history, best_epoch, best, stopped, seconds, seconds / max(epochs_done, 1),
                     cpu / max(epochs_done, 1), str(device), torch.get_num_threads())


def cosine_lr(cfg: FitConfig, progress: float) -> float:
    """The cosine schedule's rate at `progress` (0 at the start, 1 at the end of the run)."""
    p = min(max(progress, 0.0), 1.0)
    return cfg.min_lr + (cfg.lr - cfg.min_lr) * 0.5 * (1.0 + math.cos(math.pi * p))


def run_progress(step: int, total_steps: int, elapsed_s: float, time_limit_s: float | None) -> float:
    """How far through its run training is: by steps, or by time when a limit would end it first."""
    by_steps = step / max(total_steps, 1)
    return by_steps if time_limit_s is None else max(by_steps, elapsed_s / time_limit_s)


def set_lr(opt: torch.optim.Optimizer, lr: float) -> None:
    for g in opt.param_groups:
        g["lr"] = lr


# --- calibration -------------------------------------------------------------------------------

@torch.no_grad()
def raw_outputs(model: SeaStateModel, x: np.ndarray, batch: int = 512) -> dict[str, np.ndarray]:
    """The network's standardised outputs (before calibration) for [rows, C, N] inputs."""
    model.eval()
    keys = ("z_hs", "s_hs", "z_tp", "s_tp", "logits", "sincos")
    out = {k: [] for k in keys}
    for start in range(0, x.shape[0], batch):
        xb = torch.from_numpy(np.ascontiguousarray(x[start : start + batch]))
        for k, v in zip(keys, model.raw(xb)):
            out[k].append(v.double().numpy())
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def interval_scale(residual: np.ndarray, sigma: np.ndarray) -> float:
    """The factor c that makes ±Z90 · c · σ cover 90 % of the residuals (split-conformal
    calibration of the predicted standard deviations, on held-out windows)."""
    u = np.abs(residual) / np.maximum(sigma, 1e-12)
    return float(np.quantile(u, 0.9) / Z90) if u.size else 1.0


def fit_temperature(logits: np.ndarray, sector: np.ndarray) -> float:
    """The softmax temperature T that minimises the cross-entropy of the held-out sectors
    (temperature scaling, Guo et al. 2017); a golden-section search on ln T in [-3, 3]."""
    if logits.size == 0:
        return 1.0
    idx = sector - 1

    def nll(log_t: float) -> float:
        z = logits / math.exp(log_t)
        z = z - z.max(axis=1, keepdims=True)
        return float((np.log(np.exp(z).sum(axis=1)) - z[np.arange(len(idx)), idx]).mean())

    a, b = -3.0, 3.0
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    for _ in range(60):
        if nll(c) < nll(d):
            b = d
        else:
            a = c
        c, d = b - g * (b - a), a + g * (b - a)
    return math.exp(0.5 * (a + b))


# The affine map of the mean is fitted only on windows of this many independent cases (vessel
# and sea draws) at least: on fewer it would learn their own biases, not the estimator's.
MIN_MAP_CASES = 100
# A 90 % quantile of fewer residuals than this is itself uncertain by more than about ±10 %.
MIN_BIN_WINDOWS = 100
# A fitted slope outside this range means the fit went wrong; the map is then left at identity.
MAP_SLOPE_RANGE = (0.5, 2.0)


def least_absolute_affine(x: np.ndarray, y: np.ndarray, iterations: int = 100) -> tuple[float, float]:
    """The slope and offset of y = offset + slope x that minimise the mean absolute deviation
    (least absolute deviations, by iteratively reweighted least squares)."""
    design = np.stack([x, np.ones_like(x)], axis=1)
    coef = np.linalg.lstsq(design, y, rcond=None)[0]
    for _ in range(iterations):
        w = np.sqrt(1.0 / np.maximum(np.abs(y - design @ coef), 1e-6))
        coef = np.linalg.lstsq(design * w[:, None], y * w, rcond=None)[0]
    return float(coef[0]), float(coef[1])


def mean_map(log_estimate: np.ndarray, log_truth: np.ndarray, cases: int) -> tuple[float, float, str | None]:
    """The affine map of a log estimate that minimises its mean absolute error on the
    calibration windows (slope, offset), or identity with the reason. A network trained on a
    prior of sea states pulls its estimates toward that prior's middle, and members trained on
    different priors pull differently; the map undoes what of that the calibration draws show,
    as the temperature does for the sector probabilities."""
    if cases < MIN_MAP_CASES:
        return 1.0, 0.0, f"{cases} cases are too few to fit the mean's map on (< {MIN_MAP_CASES}): identity"
    slope, offset = least_absolute_affine(log_estimate, log_truth)
    if not MAP_SLOPE_RANGE[0] <= slope <= MAP_SLOPE_RANGE[1]:
        return 1.0, 0.0, f"fitted slope {slope:.3f} outside {MAP_SLOPE_RANGE}: identity"
    return slope, offset, None


def bin_scales(log_estimate: np.ndarray, residual: np.ndarray, sigma: np.ndarray, cases: int) -> tuple[np.ndarray, np.ndarray]:
    """The σ factor in each of SIGMA_BINS bins of the estimate (quartiles of `log_estimate`) that
    makes the 90 % interval cover 90 % of that bin's residuals, over the already scaled `sigma`,
    and the bins' inner edges (Mondrian split-conformal calibration, Vovk et al. 2005, §4.5: the
    coverage holds in each bin, not only on average, so that a network whose σ is too narrow for
    some seas and too wide for others is honest in each). Identity (ones) on fewer than
    MIN_MAP_CASES cases or fewer than MIN_BIN_WINDOWS windows in a bin."""
    ones = np.ones(SIGMA_BINS, np.float32), np.zeros(SIGMA_BINS - 1, np.float32)
    if cases < MIN_MAP_CASES or log_estimate.size < SIGMA_BINS * MIN_BIN_WINDOWS:
        return ones
    edges = np.quantile(log_estimate, np.arange(1, SIGMA_BINS) / SIGMA_BINS)
    bins = np.searchsorted(edges, log_estimate, side="right")
    if np.bincount(bins, minlength=SIGMA_BINS).min() < MIN_BIN_WINDOWS:
        return ones
    factors = [interval_scale(residual[bins == b], sigma[bins == b]) for b in range(SIGMA_BINS)]
    return np.array(factors, np.float32), edges.astype(np.float32)


def calibrate(model: SeaStateModel, validation: Split, window_s: float) -> dict:
    """Sets the model's calibration from the validation split: the affine map of ln Hs and ln Tp
    (mean_map), then the factors on their standard deviations (on the mapped residuals; one, then
    one per bin of the estimate, bin_scales) and the sector temperature; returns them with the
    persistent shares of the Hs and Tp errors (see persistent_share; 0, every window
    independent, where they cannot be measured)."""
    raw = raw_outputs(model.cpu(), validation.x)
    mean = model.target_mean.double().numpy()
    std = model.target_std.double().numpy()
    cases = len(set(validation.case_id))
    out = {}
    scales, residuals = [], []
    for k, (q, truth) in enumerate((("hs", validation.hs), ("tp", validation.tp))):
        log_estimate = mean[k] + std[k] * raw[f"z_{q}"]
        slope, offset, note = mean_map(log_estimate, np.log(truth), cases)
        model.log_slope[k] = slope
        model.log_offset[k] = offset
        mapped = offset + slope * log_estimate
        r = np.log(truth) - mapped
        sigma = slope * std[k] * np.exp(raw[f"s_{q}"])
        scales.append(interval_scale(r, sigma))
        factors, edges = bin_scales(mapped, r, scales[-1] * sigma, cases)
        model.sigma_bins[k] = torch.from_numpy(factors)
        model.sigma_edges[k] = torch.from_numpy(edges)
        residuals.append(r)
        out.update({f"{q}_log_slope": slope, f"{q}_log_offset": offset,
                    f"{q}_sigma_bins": factors.tolist(), f"{q}_sigma_bin_edges_log": edges.tolist()})
        if note is not None:
            out["mean_map_note"] = note
    t = fit_temperature(raw["logits"], validation.sector)
    model.sigma_scale.copy_(torch.tensor(scales, dtype=torch.float32))
    model.temperature.copy_(torch.tensor(t, dtype=torch.float32))
    out.update({"hs_sigma_scale": scales[0], "tp_sigma_scale": scales[1], "temperature": t,
                "windows": len(validation), "cases": cases})
    if validation.start_s is None:
        out.update(hs_persistent_share=0.0, tp_persistent_share=0.0,
                   persistence_note="no window_start_s column: windows taken as independent")
    else:
        for q, r in zip(("hs", "tp"), residuals):
            share = persistent_share(r, validation.case_id, validation.start_s, window_s)
            out[f"{q}_persistent_share"] = 0.0 if share is None else share
    return out


# Each recording is one draw of the vessel and the sea, so the persistent shares are known only as
# well as the number of recordings allows (their bootstrap standard error is reported beside
# them): below this many the error would be of the order of the share itself.
MIN_PERSISTENCE_CASES = 30


def measured_persistence(model: SeaStateModel, splits: list[Split], window_s: float, source: str) -> dict:
    """The persistent shares of the (calibrated) model's ln Hs and ln Tp errors on the windows of
    `splits` (every split of a table of long recordings, e.g. `campaigns/robust-long-calibration.json`
    at the annotate stride), with where they were measured: what `annotate` needs to combine the
    windows of a 20-minute horizon (docs/annotate.md). Each share is the larger of two measures:
    the correlation of the errors of a recording's non-overlapping windows (persistent_share: what
    the windows have in common on average), and the share that makes the 90 % interval of each
    recording's smoothed estimate cover 90 % of the recordings (coverage_share: the tails, a few
    vessels and seas far off, which an average does not see). Raises DatasetError when the
    windows cannot give them."""
    rows = [sp for sp in splits if len(sp)]
    cases = len({c for sp in rows for c in sp.case_id})
    if not rows or any(sp.start_s is None for sp in rows):
        raise DatasetError(f"{source}: the persistence table needs its window_start_s column")
    if cases < MIN_PERSISTENCE_CASES:
        raise DatasetError(f"{source}: {cases} recordings are too few to measure the persistent shares on "
                           f"(at least {MIN_PERSISTENCE_CASES})")
    out = {"persistence_source": source, "persistence_windows": sum(len(sp) for sp in rows), "persistence_cases": cases}
    model.cpu().eval()
    case_id = [c for sp in rows for c in sp.case_id]
    starts = np.concatenate([sp.start_s for sp in rows])
    estimates = [predict(model, sp.x) for sp in rows]
    for q in ("hs", "tp"):
        truth = np.concatenate([getattr(sp, q) for sp in rows])
        estimate = np.concatenate([est[q] for est in estimates]).astype(np.float64)
        log_std = np.concatenate([est[f"{q}_log_std"] for est in estimates]).astype(np.float64)
        sums = case_sums(np.log(truth) - np.log(estimate), case_id, starts, window_s)
        if sums is None or sums[:, 2].sum() <= 0:
            raise DatasetError(f"{source}: no recording has two windows {window_s:g} s apart to measure the persistent shares on")
        share = share_of(sums)
        covering = coverage_share(truth, estimate, log_std, case_id, starts, window_s)
        out[f"{q}_persistent_share"] = share if covering is None else max(share, covering)
        out[f"{q}_persistent_share_correlation"] = share
        out[f"{q}_persistent_share_se"] = bootstrap_se(sums)
        out[f"{q}_persistent_share_coverage"] = covering
    return out


def coverage_share(truth: np.ndarray, estimate: np.ndarray, log_std: np.ndarray, case_id: list[str],
                   starts_s: np.ndarray, window_s: float) -> float | None:
    """The least persistent share ρ for which the 90 % interval of each recording's smoothed
    estimate (the mean of its windows' estimates, with annotate's standard deviation
    σ² = mean σᵢ² · (ρ + (1 − ρ) / n_ind)) covers 90 % of the recordings' truths (split-conformal:
    the ⌈0.9 (m + 1)⌉-th smallest of the m recordings' own least ρ). None when no recording
    covers more than one window's length."""
    need = []
    for idx in windows_by_case(case_id):
        independent = min(covered_s(starts_s[idx], window_s) / window_s, float(len(idx)))
        if independent <= 1.0:
            continue
        error = math.log(truth[idx][0] / estimate[idx].mean())
        mean_var = float(np.mean(log_std[idx] ** 2))
        need.append((error ** 2 / (Z90 ** 2 * mean_var) - 1.0 / independent) / (1.0 - 1.0 / independent))
    if not need:
        return None
    rank = min(len(need), math.ceil(0.9 * (len(need) + 1)))
    return float(min(1.0, max(0.0, np.sort(need)[rank - 1])))


def covered_s(starts_s: np.ndarray, window_s: float) -> float:
    """The time covered by windows of `window_s` starting at `starts_s`: their union's length [s]."""
    total, end = 0.0, -math.inf
    for start in np.sort(starts_s):
        total += max(0.0, start + window_s - max(start, end))
        end = max(end, start + window_s)
    return total


def persistent_share(residual: np.ndarray, case_id: list[str], starts_s: np.ndarray, window_s: float) -> float | None:
    """The share of the error variance that windows of one recording have in common (the
    vessel's and the sea state's bias, which averaging windows does not remove): the
    correlation of the residuals of non-overlapping windows of the same case, clipped to
    [0, 1]. None when no case has two non-overlapping windows."""
    sums = case_sums(residual, case_id, starts_s, window_s)
    return None if sums is None or sums[:, 2].sum() <= 0 else share_of(sums)


def persistent_share_se(residual: np.ndarray, case_id: list[str], starts_s: np.ndarray, window_s: float,
                        resamples: int = 400, seed: int = 0) -> float | None:
    """The standard error of persistent_share: the spread of the share over bootstrap resamples
    of the cases (each case is one draw of the vessel and the sea, and what its windows share
    is known only as well as the number of cases allows; Efron & Tibshirani 1993, ch. 6)."""
    sums = case_sums(residual, case_id, starts_s, window_s)
    return None if sums is None else bootstrap_se(sums, resamples, seed)


def bootstrap_se(sums: np.ndarray, resamples: int = 400, seed: int = 0) -> float:
    """The spread of share_of over bootstrap resamples of case_sums' rows (the cases)."""
    rng = np.random.default_rng(seed)
    draws = [share_of(sums[rng.integers(0, len(sums), len(sums))]) for _ in range(resamples)]
    return float(np.std(draws))


def windows_by_case(case_id: list[str]) -> list[np.ndarray]:
    """The row indices of each case's windows, cases in order of first appearance."""
    by_case: dict[str, list[int]] = {}
    for i, c in enumerate(case_id):
        by_case.setdefault(c, []).append(i)
    return [np.array(rows) for rows in by_case.values()]


def case_sums(residual: np.ndarray, case_id: list[str], starts_s: np.ndarray, window_s: float) -> np.ndarray | None:
    """Per case: the sum of the products of the (centred) residuals of its pairs of windows at
    least `window_s` apart, the number of such pairs, the sum of its squared residuals and its
    number of windows ([cases, 4]); None when no case has such a pair."""
    r = residual - residual.mean()
    out = []
    for idx in windows_by_case(case_id):
        x, t = r[idx], starts_s[idx]
        apart = np.triu(np.abs(t[:, None] - t[None, :]) >= window_s, 1)
        out.append((float(x @ apart @ x), float(apart.sum()), float(x @ x), float(len(idx))))
    sums = np.array(out)
    return sums if sums[:, 1].sum() > 0 else None


def share_of(sums: np.ndarray) -> float:
    """The persistent share from case_sums' rows: the mean product of non-overlapping pairs over
    the variance, clipped to [0, 1]."""
    pairs, var = sums[:, 1].sum(), sums[:, 2].sum() / sums[:, 3].sum()
    if pairs == 0 or var <= 0:
        return 0.0
    return float(min(1.0, max(0.0, sums[:, 0].sum() / pairs / var)))
