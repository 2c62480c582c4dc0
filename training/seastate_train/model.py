"""The network: section 7.3's family of 1-D CNNs, as one multi-head model.

    acceleration [B, C, N] (raw, SI units)
      -> Normalise: (x - mean_c) / std_c, the training split's constants baked in
      -> trunk(s): blocks of `layers` x (Conv1d(kernel, stride 1, 'same') + ReLU),
                   MaxPool1d(3) between blocks, global average pooling after the last
      -> Dropout -> linear heads:
           hs  = exp(mu_logHs + sigma_logHs * z)      [B]      m   (the median of a log-normal)
           tp  = exp(mu_logTp + sigma_logTp * z)      [B]      s
           hs_log_std = c_hs * sigma_logHs * s_hs     [B]      std of ln Hs (≈ relative std)
           tp_log_std = c_tp * sigma_logTp * s_tp     [B]      std of ln Tp
           sector_probabilities = softmax(logits / T) [B, 12]
           direction_sincos = (sin b, cos b) / |.|    [B, 2]

The Hs and Tp heads each give a mean z and a log standard deviation (heteroscedastic Gaussian
on the standardised logarithm, Nix & Weigend 1994); c_hs, c_tp and the temperature T are fitted
on the validation split after training (fit.calibrate) and kept as buffers in the graph.

`trunk="shared"` puts every head on one trunk; `trunk="separate"` gives Hs, Tp and direction
(sector and sin/cos) a trunk each, as the thesis' three parallel networks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn
from torch.nn import functional as F

from .data import SECTORS

HEADS = ("hs", "tp", "direction")


@dataclass
class ModelConfig:
    channels: int = 3
    filters: int = 16
    kernel: int = 9
    blocks: tuple[int, ...] = (4, 3, 2)  # one value, or one per trunk (hs, tp, direction) when separate
    layers: tuple[int, ...] = (3, 5, 3)
    pool: int = 3
    dropout: float = 0.1
    trunk: str = "separate"  # "separate" | "shared"

    def per_trunk(self, values: tuple[int, ...], name: str) -> tuple[int, ...]:
        n = 1 if self.trunk == "shared" else len(HEADS)
        if len(values) == 1:
            return tuple(values) * n
        if len(values) != n:
            if n == 1:
                raise ValueError(f"{name}: a shared trunk takes one value, not {len(values)}")
            raise ValueError(f"{name}: separate trunks take one value or {n} (hs, tp, direction), not {len(values)}")
        return tuple(values)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["blocks"], d["layers"] = list(self.blocks), list(self.layers)
        return d


class Normalise(nn.Module):
    """(x - mean) / std per channel, with constants stored in the model (and the ONNX graph)."""

    def __init__(self, mean: list[float], std: list[float]):
        super().__init__()
        std = [s if s > 0 else 1.0 for s in std]
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32).view(1, -1, 1))
        self.register_buffer("inv_std", (1.0 / torch.tensor(std, dtype=torch.float64)).float().view(1, -1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) * self.inv_std


class Trunk(nn.Module):
    """Convolution blocks with max-pooling between them and global average pooling at the end."""

    def __init__(self, channels: int, filters: int, kernel: int, blocks: int, layers: int, pool: int):
        super().__init__()
        if kernel % 2 != 1:
            raise ValueError("kernel must be odd ('same' padding is symmetric)")
        mods: list[nn.Module] = []
        cin = channels
        for b in range(blocks):
            if b > 0:
                mods.append(nn.MaxPool1d(pool))
            for _ in range(layers):
                mods += [nn.Conv1d(cin, filters, kernel, padding=kernel // 2), nn.ReLU()]
                cin = filters
        self.body = nn.Sequential(*mods)
        self.features = filters
        self.min_length = pool ** (blocks - 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # The mean over time is global average pooling (and deterministic on CUDA, unlike
        # the adaptive pooling layer's backward pass).
        return self.body(x).mean(dim=-1)


class SeaStateNet(nn.Module):
    """Raw outputs on normalised input: standardised log Hs and log Tp, sector logits, sin/cos."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        blocks = cfg.per_trunk(cfg.blocks, "blocks")
        layers = cfg.per_trunk(cfg.layers, "layers")
        names = ("shared",) if cfg.trunk == "shared" else HEADS
        if cfg.trunk not in ("shared", "separate"):
            raise ValueError(f"trunk must be 'shared' or 'separate', not {cfg.trunk!r}")
        self.trunks = nn.ModuleDict({
            name: Trunk(cfg.channels, cfg.filters, cfg.kernel, b, l, cfg.pool)
            for name, b, l in zip(names, blocks, layers)
        })
        self.dropout = nn.Dropout(cfg.dropout)
        f = cfg.filters
        # (mean, log std) of the standardised log Hs and log Tp.
        self.hs = nn.Linear(f, 2)
        self.tp = nn.Linear(f, 2)
        self.sector = nn.Linear(f, SECTORS)
        self.sincos = nn.Linear(f, 2)

    def min_length(self) -> int:
        return max(t.min_length for t in self.trunks.values())

    def forward(self, x: torch.Tensor):
        """(z_hs, s_hs, z_tp, s_tp, sector logits, raw sin/cos): z the standardised log mean,
        s the log of its standard deviation in the same units."""
        if self.cfg.trunk == "shared":
            f = self.dropout(self.trunks["shared"](x))
            fh = ft = fd = f
        else:
            fh = self.dropout(self.trunks["hs"](x))
            ft = self.dropout(self.trunks["tp"](x))
            fd = self.dropout(self.trunks["direction"](x))
        hs, tp = self.hs(fh), self.tp(ft)
        return hs[:, 0], log_std(hs[:, 1]), tp[:, 0], log_std(tp[:, 1]), self.sector(fd), self.sincos(fd)


LOG_STD_MIN = -7.0  # a standard deviation of e^-7 ≈ 0.1 % of the log's spread: never binding


def log_std(raw: torch.Tensor) -> torch.Tensor:
    """A smooth lower bound on the log standard deviation, so the likelihood cannot collapse
    onto one training window."""
    return LOG_STD_MIN + F.softplus(raw - LOG_STD_MIN)


@dataclass
class TargetScale:
    """Mean and std of log Hs and log Tp on the training split: the regressions' units."""

    log_hs_mean: float = 0.0
    log_hs_std: float = 1.0
    log_tp_mean: float = 0.0
    log_tp_std: float = 1.0
    extra: dict = field(default_factory=dict)


class SeaStateModel(nn.Module):
    """The whole estimator as exported: raw accelerations in, physical outputs out."""

    def __init__(self, cfg: ModelConfig, mean: list[float], std: list[float], scale: TargetScale):
        super().__init__()
        self.normalise = Normalise(mean, std)
        self.net = SeaStateNet(cfg)
        self.register_buffer("target_mean", torch.tensor([scale.log_hs_mean, scale.log_tp_mean], dtype=torch.float32))
        self.register_buffer("target_std", torch.tensor([scale.log_hs_std, scale.log_tp_std], dtype=torch.float32))
        # Calibration (fit.calibrate): an affine map of ln Hs and ln Tp (slope, offset), factors
        # on their standard deviations, and the temperature of the sector softmax.
        register_calibration(self)

    def raw(self, acceleration: torch.Tensor):
        return self.net(self.normalise(acceleration))

    def forward(self, acceleration: torch.Tensor):
        return physical_outputs(self, self.raw(acceleration))


# Bins of the estimate in which the interval's width is calibrated apart (fit.calibrate).
SIGMA_BINS = 4


def register_calibration(module: nn.Module) -> None:
    """The calibration buffers of a model or an ensemble, at identity."""
    module.register_buffer("log_slope", torch.ones(2, dtype=torch.float32))
    module.register_buffer("log_offset", torch.zeros(2, dtype=torch.float32))
    module.register_buffer("sigma_scale", torch.ones(2, dtype=torch.float32))
    # The factor on σ in each of SIGMA_BINS bins of the (mapped) ln Hs and ln Tp estimate, and
    # the bins' inner edges: ones, every bin alike, at identity.
    module.register_buffer("sigma_bins", torch.ones(2, SIGMA_BINS, dtype=torch.float32))
    module.register_buffer("sigma_edges", torch.zeros(2, SIGMA_BINS - 1, dtype=torch.float32))
    module.register_buffer("temperature", torch.ones((), dtype=torch.float32))


def physical_outputs(model: nn.Module, raw):
    """The exported outputs from the standardised ones, with `model`'s target scale and
    calibration buffers (target_mean, target_std, log_slope, log_offset, sigma_scale,
    temperature): ln x = offset + slope (mean + std z), its standard deviation slope times the
    scaled one (the same map applied to the Gaussian)."""
    z_hs, s_hs, z_tp, s_tp, logits, sincos = raw
    a, b = model.log_slope, model.log_offset
    log_hs = b[0] + a[0] * (model.target_mean[0] + model.target_std[0] * z_hs)
    log_tp = b[1] + a[1] * (model.target_mean[1] + model.target_std[1] * z_tp)
    hs, tp = torch.exp(log_hs), torch.exp(log_tp)
    probabilities = torch.softmax(logits / model.temperature, dim=-1)
    direction = F.normalize(sincos, dim=-1, eps=1e-12)
    hs_log_std = a[0] * model.sigma_scale[0] * bin_factor(model, 0, log_hs) * model.target_std[0] * torch.exp(s_hs)
    tp_log_std = a[1] * model.sigma_scale[1] * bin_factor(model, 1, log_tp) * model.target_std[1] * torch.exp(s_tp)
    return hs, tp, probabilities, direction, hs_log_std, tp_log_std


def bin_factor(model: nn.Module, k: int, log_estimate: torch.Tensor) -> torch.Tensor:
    """The σ factor of the bin each estimate falls in (sigma_bins, sigma_edges of quantity k): the
    first bin's factor plus each step whose edge the estimate reaches; exactly 1 at identity."""
    factors, edges = model.sigma_bins[k], model.sigma_edges[k]
    above = (log_estimate.unsqueeze(-1) >= edges).to(log_estimate.dtype)
    return factors[0] + above @ (factors[1:] - factors[:-1])


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
