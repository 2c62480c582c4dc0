"""ONNX export of the whole estimator, its metadata, and the parity file.

The graph: input `acceleration` [batch, C, N] float32 (raw SI units: normalisation is inside),
outputs `hs` [batch] m, `tp` [batch] s, `sector_probabilities` [batch, 12] (softmax inside),
`direction_sincos` [batch, 2] (unit vector: sin b, cos b), `hs_log_std` and `tp_log_std` [batch]
(the standard deviation of ln Hs and ln Tp: Hs lies in hs · exp(±1.645 hs_log_std) with 90 %
probability).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import warnings
from pathlib import Path

import numpy as np
import onnx
import torch

from .metrics import predict
from .model import SeaStateModel

INPUT = "acceleration"
OUTPUTS = ("hs", "tp", "sector_probabilities", "direction_sincos", "hs_log_std", "tp_log_std")
OPSET = 18
PARITY_WINDOWS = 16
PARITY_TOLERANCE = 1e-4
FORMAT_VERSION = 1


class ParityError(Exception):
    pass


def code_version(repo: Path) -> str:
    """`git describe --always --dirty` of the repository the recipe runs from."""
    try:
        out = subprocess.run(["git", "-C", str(repo), "describe", "--always", "--dirty", "--tags"],
                             capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def to_onnx(model: SeaStateModel, channels: int, samples: int) -> onnx.ModelProto:
    """Exports the model (on the CPU, in eval mode) with a dynamic batch axis."""
    model = model.cpu().eval()
    example = torch.zeros(2, channels, samples, dtype=torch.float32)
    batch = torch.export.Dim("batch", min=1, max=1 << 20)
    # The exporter reports progress on stdout and warns about optional packages it does not
    # need here (torchvision); keep the training log readable.
    for name in ("torch.onnx", "torch.export", "torch._export", "torch.utils.flop_counter", "onnxscript"):
        logging.getLogger(name).setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        program = torch.onnx.export(
            model,
            (example,),
            input_names=[INPUT],
            output_names=list(OUTPUTS),
            opset_version=OPSET,
            dynamo=True,
            external_data=False,
            dynamic_shapes=({0: batch},),
            verbose=False,
        )
    proto = program.model_proto
    strip(proto)
    onnx.checker.check_model(proto)
    return proto


def strip(proto: onnx.ModelProto) -> None:
    """Drops the exporter's per-node annotations (Python stack traces, FX node text, module
    paths): they are most of the file for a small model and say nothing about the model."""
    g = proto.graph
    for items in (g.node, g.initializer, g.value_info, g.input, g.output):
        for item in items:
            del item.metadata_props[:]
            item.doc_string = ""
    del g.metadata_props[:]


def set_metadata(proto: onnx.ModelProto, meta: dict[str, str]) -> None:
    del proto.metadata_props[:]
    for k in sorted(meta):
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, meta[k]


def save(proto: onnx.ModelProto, path: Path) -> str:
    """Writes the model as one file (weights inline) through a temporary name; returns its sha256."""
    blob = proto.SerializeToString()
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(blob)
    os.replace(tmp, path)
    return hashlib.sha256(blob).hexdigest()


def parity_inputs(x_test: np.ndarray, channels: int, samples: int, seed: int, scale: np.ndarray) -> tuple[np.ndarray, str]:
    """16 fixed windows: the first 16 of the test split, or seeded random ones at the data's scale."""
    if x_test.shape[0] >= PARITY_WINDOWS:
        return np.ascontiguousarray(x_test[:PARITY_WINDOWS], dtype=np.float32), "test split (first 16 windows)"
    if x_test.shape[0] > 0:
        rng = np.random.default_rng(seed)
        pick = rng.integers(0, x_test.shape[0], PARITY_WINDOWS)
        return np.ascontiguousarray(x_test[pick], dtype=np.float32), f"test split ({x_test.shape[0]} windows, repeated, seed {seed})"
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((PARITY_WINDOWS, channels, samples)) * scale.reshape(1, -1, 1)
    return x.astype(np.float32), f"seeded random normal windows at the channels' std (seed {seed})"


def write_parity(path: Path, model: SeaStateModel, x: np.ndarray, source: str, model_sha256: str,
                 domain_features: dict | None = None) -> dict:
    out = predict(model.cpu(), x)
    doc = {
        "format_version": FORMAT_VERSION,
        "model_sha256": model_sha256,
        "tolerance": PARITY_TOLERANCE,
        "source": source,
        "input_name": INPUT,
        "input_shape": list(x.shape),
        # float32 values written as the exact decimal of each float (via float64): reading them
        # as f64 and casting to f32 gives the same bits back.
        "input": [float(v) for v in x.reshape(-1)],
        "outputs": {k: {"shape": list(out[k].shape), "values": [float(v) for v in out[k].reshape(-1)]} for k in OUTPUTS},
    }
    if domain_features is not None:
        # The domain features of the same windows (training/seastate_train/domain.py), which
        # `seastate` computes again in its own code.
        doc["domain_features"] = domain_features
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, path)
    return doc


def check_parity(onnx_path: Path, parity: dict) -> float:
    """Runs the ONNX file in onnxruntime on the parity inputs; returns the largest |difference|,
    raising ParityError when it is above the tolerance or a shape differs."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.log_severity_level = 3
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    x = np.array(parity["input"], dtype=np.float32).reshape(parity["input_shape"])
    got = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, {INPUT: x})))
    worst = 0.0
    for k in OUTPUTS:
        want = np.array(parity["outputs"][k]["values"], dtype=np.float64).reshape(parity["outputs"][k]["shape"])
        if k not in got or tuple(got[k].shape) != want.shape:
            raise ParityError(f"{onnx_path}: output {k!r} has shape {None if k not in got else got[k].shape}, the framework's {want.shape}")
        diff = float(np.max(np.abs(got[k].astype(np.float64) - want))) if want.size else 0.0
        worst = max(worst, diff)
        if not diff <= parity["tolerance"]:
            raise ParityError(f"{onnx_path}: output {k!r} differs from the framework by {diff:.3g} (> {parity['tolerance']})")
    return worst
