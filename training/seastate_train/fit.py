"""Training: Adam, early stopping on the validation loss, fixed seeds, CPU or CUDA.

Loss (every term is O(1) at the start, so the weights default to 1):

    L = w_hs  * MSE(z_hs,  (log Hs - mu) / sigma)          regression of Hs (section 7.3.1)
      + w_tp  * MSE(z_tp,  (log Tp - mu) / sigma)          regression of Tp (section 7.3.2)
      + w_sec * CE(softmax(logits), one-hot sector)         categorical cross-entropy (7.3.3)
      + w_dir * MSE(raw sin/cos, (sin b, cos b))            continuous direction, an extra head

Regressing the standardised logarithms makes the squared error a squared *relative* error
(Hs spans a decade and more), which is what the percentage metrics of section 9 measure.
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

from .data import Split
from .model import SeaStateModel


@dataclass
class FitConfig:
    epochs: int = 100
    batch: int = 64
    lr: float = 1e-3
    patience: int = 10
    # Learning rate times lr_decay after lr_patience epochs without a better validation loss,
    # down to min_lr (reduce-on-plateau); lr_decay 1 keeps it constant.
    lr_decay: float = 0.5
    lr_patience: int = 3
    min_lr: float = 1e-5
    min_delta: float = 0.0
    seed: int = 0
    w_hs: float = 1.0
    w_tp: float = 1.0
    w_sector: float = 1.0
    w_direction: float = 1.0
    threads: int = 1  # 0: torch's default (one per core)
    device: str = "auto"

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
    """A split's labels as tensors in the units the heads are trained in."""

    def __init__(self, split: Split, model: SeaStateModel, device: torch.device):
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

    def batch(self, idx: torch.Tensor):
        return tuple(t[idx].to(self.device, non_blocking=True) for t in (self.x, self.z_hs, self.z_tp, self.onehot, self.sincos))


def losses(model: SeaStateModel, batch, cfg: FitConfig) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    x, z_hs, z_tp, onehot, sincos = batch
    p_hs, p_tp, logits, p_sc = model.raw(x)
    parts = {
        "hs": F.mse_loss(p_hs, z_hs),
        "tp": F.mse_loss(p_tp, z_tp),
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
        time_limit_s: float | None = None) -> FitResult:
    """Trains in place; on return the model holds the weights of the best validation epoch."""
    device = pick_device(cfg.device)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    model.to(device)
    tr = Targets(train, model, device)
    va = Targets(validation, model, device)
    if va.rows == 0:
        raise ValueError("early stopping needs validation rows")
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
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
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        order = torch.randperm(tr.rows, generator=gen)
        run, seen = 0.0, 0
        te = time.perf_counter()
        for start in range(0, tr.rows, cfg.batch):
            idx = order[start : start + cfg.batch]
            opt.zero_grad(set_to_none=True)
            total, _ = losses(model, tr.batch(idx), cfg)
            total.backward()
            opt.step()
            run += float(total.detach()) * len(idx)
            seen += len(idx)
        val = evaluate_loss(model, va, cfg)
        epochs_done = epoch
        row = {"epoch": epoch, "train_loss": run / max(seen, 1), "validation_loss": val["total"],
               "validation": val, "lr": lr, "seconds": time.perf_counter() - te}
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
            f"  lr {lr:.2g}  {row['seconds']:.1f} s{'  *' if improved else ''}")
        if since_decay >= cfg.lr_patience and lr * cfg.lr_decay >= cfg.min_lr and cfg.lr_decay < 1.0:
            lr *= cfg.lr_decay
            for g in opt.param_groups:
                g["lr"] = lr
            since_decay = 0
        if epoch - best_epoch >= cfg.patience:
            stopped = "early stopping"
            break
        if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
            stopped = "time limit"
            break
    model.load_state_dict(best_state)
    model.eval()
    seconds = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return FitResult(history, best_epoch, best, stopped, seconds, seconds / max(epochs_done, 1),
                     cpu / max(epochs_done, 1), str(device), torch.get_num_threads())
