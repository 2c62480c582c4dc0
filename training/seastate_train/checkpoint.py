"""The PyTorch checkpoint written beside every exported model (`MODEL.onnx.pt`): what fine-tuning
starts from. It holds the weights and everything the ONNX graph bakes in (normalisation, target
scale, calibration) plus the domain, so a model fine-tuned from it keeps the original's input
contract.

Fine-tuning (`--init CHECKPOINT --adapt heads|last|all`) trains, of the network:
  heads  the linear heads only (Hs, Tp, sector, sin/cos: 2·16+2 + 2·16+2 + 12·16+12 + 2·16+2 weights)
  last   the heads and the last convolution block of each trunk (the features nearest the output)
  all    every weight
the normalisation and the target scale are kept from the checkpoint (they are constants of
the input and output units, not something 20 recordings should move).
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn

from .data import Dataset
from .model import ModelConfig, SeaStateModel, TargetScale

FORMAT_VERSION = 1


def save_checkpoint(path: Path, model: SeaStateModel, cfg: ModelConfig, norm: dict, scale: TargetScale,
                    domain: dict, uncertainty: dict, kind: str, ds: Dataset, model_sha256: str) -> None:
    doc = {
        "format_version": FORMAT_VERSION,
        "model": cfg.to_dict(),
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "normalisation": norm,
        "target_scale": asdict(scale),
        "domain": domain,
        "uncertainty": uncertainty,
        "kind": kind,
        "channels": ds.channels,
        "window_samples": ds.window_samples,
        "sample_rate_hz": ds.sample_rate_hz,
        "model_sha256": model_sha256,
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(doc, tmp)
    tmp.replace(path)


def load_checkpoint(path: Path) -> dict:
    if not path.exists():
        raise ValueError(f"--init {path}: no such file")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        raise ValueError(f"--init {path}: not a seastate checkpoint ({e.__class__.__name__})") from None
    if not isinstance(doc, dict) or doc.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"--init {path}: not a seastate checkpoint of format {FORMAT_VERSION}")
    m = dict(doc["model"])
    m["blocks"], m["layers"] = tuple(m["blocks"]), tuple(m["layers"])
    doc["model"] = ModelConfig(**m)
    doc["target_scale"] = TargetScale(**doc["target_scale"])
    doc["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return doc


def check_compatible(ckpt: dict, ds: Dataset, path: Path) -> None:
    """The table must feed the checkpoint's input: the same channels, window and rate."""
    if list(ckpt["channels"]) != list(ds.channels):
        raise ValueError(f"--init {path}: the model reads channels {ckpt['channels']}, the table {ds.path} has {ds.channels}; "
                         f"build the table with `seastate dataset build --channels {','.join(ckpt['channels'])}`")
    if int(ckpt["window_samples"]) != ds.window_samples or abs(float(ckpt["sample_rate_hz"]) - ds.sample_rate_hz) > 1e-9:
        raise ValueError(f"--init {path}: the model reads {ckpt['window_samples']} samples at {ckpt['sample_rate_hz']} Hz, "
                         f"the table {ds.path} has {ds.window_samples} at {ds.sample_rate_hz} Hz")


def freeze(model: SeaStateModel, adapt: str) -> int:
    """Freezes what `adapt` does not train; returns the number of frozen parameters."""
    net = model.net
    trainable: list[nn.Module] = [net.hs, net.tp, net.sector, net.sincos]
    if adapt == "all":
        trainable = [net]
    elif adapt == "last":
        layers = net.cfg.per_trunk(net.cfg.layers, "layers")
        for trunk, n in zip(net.trunks.values(), layers):
            convs = [m for m in trunk.body if isinstance(m, nn.Conv1d)]
            trainable += convs[-n:]
    elif adapt != "heads":
        raise ValueError(f"--adapt {adapt!r}: heads, last or all")
    for p in model.parameters():
        p.requires_grad_(False)
    for m in trainable:
        for p in m.parameters():
            p.requires_grad_(True)
    return sum(p.numel() for p in model.parameters() if not p.requires_grad)
