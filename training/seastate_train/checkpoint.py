"""The PyTorch checkpoint written beside every exported model (`MODEL.onnx.pt`): what fine-tuning
starts from. It holds the weights and everything the ONNX graph bakes in (normalisation, target
scale, calibration) plus the domain, so a model fine-tuned from it keeps the original's input
contract.

Fine-tuning (`--init CHECKPOINT --adapt heads|last|all`) trains, of the network:
  heads  the linear heads only (Hs, Tp, sector, sin/cos: 2·16+2 + 2·16+2 + 12·16+12 + 2·16+2 weights)
  last   the heads and the last convolution block of each trunk (the features nearest the output)
  all    every weight
the normalisation and the target scale are kept from the checkpoint (they are constants of
the input and output units, not something 20 recordings should move). An ensemble's checkpoint
(ensemble.py) holds its members; fine-tuning adapts the same layers of every member, each
member trained on its own as it would be alone (cli.run), then combined again.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn

from .data import Dataset
from .ensemble import SeaStateEnsemble, members_of
from .model import ModelConfig, SeaStateModel, TargetScale

FORMAT_VERSION = 1


def member_record(model: SeaStateModel, channels: list[str]) -> dict:
    """What rebuilds one member: its architecture, normalisation and target scale."""
    mean = model.normalise.mean.view(-1).double().tolist()
    inv = model.normalise.inv_std.view(-1).double().tolist()
    tm, ts = model.target_mean.double().tolist(), model.target_std.double().tolist()
    return {
        "model": model.net.cfg.to_dict(),
        "normalisation": {c: {"mean": m, "std": 1.0 / i} for c, m, i in zip(channels, mean, inv)},
        "target_scale": asdict(TargetScale(tm[0], ts[0], tm[1], ts[1])),
    }


def save_checkpoint(path: Path, model: SeaStateModel | SeaStateEnsemble, cfg: ModelConfig, norm: dict,
                    scale: TargetScale, domain: dict, uncertainty: dict, kind: str, ds: Dataset,
                    model_sha256: str) -> None:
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
    if isinstance(model, SeaStateEnsemble):
        doc["members"] = [member_record(m, ds.channels) for m in model.members]
    tmp = path.with_name(path.name + ".tmp")
    torch.save(doc, tmp)
    tmp.replace(path)


def load_checkpoint(path: Path, flag: str = "--init") -> dict:
    if not path.exists():
        raise ValueError(f"{flag} {path}: no such file")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a file that is not a checkpoint
        raise ValueError(f"{flag} {path}: not a seastate checkpoint ({e.__class__.__name__})") from None
    if not isinstance(doc, dict) or doc.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{flag} {path}: not a seastate checkpoint of format {FORMAT_VERSION}")
    doc["model"] = model_config(doc["model"])
    doc["target_scale"] = TargetScale(**doc["target_scale"])
    for m in doc.get("members") or []:
        m["model"] = model_config(m["model"])
        m["target_scale"] = TargetScale(**m["target_scale"])
    doc["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return doc


def model_config(d: dict) -> ModelConfig:
    m = dict(d)
    m["blocks"], m["layers"] = tuple(m["blocks"]), tuple(m["layers"])
    return ModelConfig(**m)


# Calibration buffers added since format 1's first checkpoints, read as identity when absent.
IDENTITY_BUFFERS = ("log_slope", "log_offset", "sigma_bins", "sigma_edges")


def build(ckpt: dict) -> SeaStateModel | SeaStateEnsemble:
    """The checkpoint's model (one network, or an ensemble of them) with its weights."""
    channels = list(ckpt["channels"])

    def single(cfg: ModelConfig, norm: dict, scale: TargetScale) -> SeaStateModel:
        return SeaStateModel(cfg, [norm[c]["mean"] for c in channels], [norm[c]["std"] for c in channels], scale)

    if ckpt.get("members"):
        model = SeaStateEnsemble([single(m["model"], m["normalisation"], m["target_scale"]) for m in ckpt["members"]])
    else:
        model = single(ckpt["model"], ckpt["normalisation"], ckpt["target_scale"])
    state = dict(ckpt["state_dict"])
    # Checkpoints from before a calibration buffer existed (the mean's map, the σ bins): identity.
    for name, buf in model.state_dict().items():
        if name.rsplit(".", 1)[-1] in IDENTITY_BUFFERS and name not in state:
            state[name] = buf
    model.load_state_dict(state)
    return model


def check_compatible(ckpt: dict, ds: Dataset, path: Path, flag: str = "--init") -> None:
    """The table must feed the checkpoint's input: the same channels, window and rate."""
    if list(ckpt["channels"]) != list(ds.channels):
        raise ValueError(f"{flag} {path}: the model reads channels {ckpt['channels']}, the table {ds.path} has {ds.channels}; "
                         f"build the table with `seastate dataset build --channels {','.join(ckpt['channels'])}`")
    if int(ckpt["window_samples"]) != ds.window_samples or abs(float(ckpt["sample_rate_hz"]) - ds.sample_rate_hz) > 1e-9:
        raise ValueError(f"{flag} {path}: the model reads {ckpt['window_samples']} samples at {ckpt['sample_rate_hz']} Hz, "
                         f"the table {ds.path} has {ds.window_samples} at {ds.sample_rate_hz} Hz")


def adapted(net: nn.Module, adapt: str) -> list[nn.Module]:
    """The parts of one network that `adapt` trains."""
    trainable: list[nn.Module] = [net.hs, net.tp, net.sector, net.sincos]
    if adapt == "all":
        return [net]
    if adapt == "last":
        layers = net.cfg.per_trunk(net.cfg.layers, "layers")
        for trunk, n in zip(net.trunks.values(), layers):
            convs = [m for m in trunk.body if isinstance(m, nn.Conv1d)]
            trainable += convs[-n:]
    elif adapt != "heads":
        raise ValueError(f"--adapt {adapt!r}: heads, last or all")
    return trainable


def freeze(model: SeaStateModel | SeaStateEnsemble, adapt: str) -> int:
    """Freezes what `adapt` does not train (in every member of an ensemble); returns the number
    of frozen parameters."""
    trainable = [part for m in members_of(model) for part in adapted(m.net, adapt)]
    for p in model.parameters():
        p.requires_grad_(False)
    for m in trainable:
        for p in m.parameters():
            p.requires_grad_(True)
    return sum(p.numel() for p in model.parameters() if not p.requires_grad)
