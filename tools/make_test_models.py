"""Writes the small ONNX models the annotate tests use (fixtures/models/), with the interface of
the training recipe's export: input `acceleration` [batch, C, N] float32; outputs `hs` [batch],
`tp` [batch], `sector_probabilities` [batch, 12], `direction_sincos` [batch, 2]; `seastate.*`
metadata. Their outputs are simple closed-form functions of the input, so a test can compute
what ONNX Runtime must return:

    r_c = sqrt(mean_t x[c, t]^2)                  (per channel RMS)
    hs = 4 r_0,  tp = 1 + r_1,
    sector_probabilities = softmax(r @ W),  W[c, k] = (c + 1) cos(k pi / 6 + c)
    direction_sincos = (tanh(r_0 - r_1), tanh(r_2))

Run: python tools/make_test_models.py  (needs the onnx package; pinned in the command's venv:
pip install onnx==1.20.0 numpy).
"""
import json
import math
import os

import numpy as np
import onnx
from onnx import TensorProto, helper

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "fixtures", "models")


def weights(channels):
    return np.array(
        [[(c + 1) * math.cos(k * math.pi / 6 + c) for k in range(12)] for c in range(channels)],
        dtype=np.float32,
    )


def model(channels=3, samples=800, metadata=True, meta_channels=None):
    x = helper.make_tensor_value_info("acceleration", TensorProto.FLOAT, ["batch", channels, samples])
    outs = [
        helper.make_tensor_value_info("hs", TensorProto.FLOAT, ["batch"]),
        helper.make_tensor_value_info("tp", TensorProto.FLOAT, ["batch"]),
        helper.make_tensor_value_info("sector_probabilities", TensorProto.FLOAT, ["batch", 12]),
        helper.make_tensor_value_info("direction_sincos", TensorProto.FLOAT, ["batch", 2]),
    ]
    c = lambda name, v, dims=(): helper.make_tensor(name, TensorProto.FLOAT, list(dims), np.asarray(v, np.float32).ravel().tolist())
    i64 = lambda name, v: helper.make_tensor(name, TensorProto.INT64, [len(v)], v)
    init = [
        i64("axes_t", [2]),
        c("w", weights(channels), (channels, 12)),
        c("four", [4.0]),
        c("one", [1.0]),
        i64("i0", [0]), i64("i1", [1]), i64("i2", [2]), i64("i3", [3]), i64("ax1", [1]),
    ]
    n = helper.make_node
    nodes = [
        n("Mul", ["acceleration", "acceleration"], ["sq"]),
        n("ReduceMean", ["sq", "axes_t"], ["ms"], keepdims=0),
        n("Sqrt", ["ms"], ["r"]),  # [batch, C]
        n("Slice", ["r", "i0", "i1", "ax1"], ["r0"]),
        n("Slice", ["r", "i1", "i2", "ax1"], ["r1"]),
        n("Slice", ["r", "i2", "i3", "ax1"], ["r2"]) if channels > 2 else n("Identity", ["r1"], ["r2"]),
        n("Mul", ["r0", "four"], ["hs2"]),
        n("Squeeze", ["hs2", "ax1"], ["hs"]),
        n("Add", ["r1", "one"], ["tp2"]),
        n("Squeeze", ["tp2", "ax1"], ["tp"]),
        n("MatMul", ["r", "w"], ["logits"]),
        n("Softmax", ["logits"], ["sector_probabilities"], axis=1),
        n("Sub", ["r0", "r1"], ["d"]),
        n("Tanh", ["d"], ["s"]),
        n("Tanh", ["r2"], ["co"]),
        n("Concat", ["s", "co"], ["direction_sincos"], axis=1),
    ]
    graph = helper.make_graph(nodes, "seastate-test", [x], outs, init)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], producer_name="seastate-tests")
    m.ir_version = 8
    if metadata:
        meta = {
            "seastate.format_version": "1",
            "seastate.window_s": "40",
            "seastate.sample_rate_hz": "20",
            "seastate.window_samples": str(samples),
            "seastate.channels": json.dumps(["linear_z", "angular_x", "angular_y"][: meta_channels or channels]),
            "seastate.units": json.dumps({"linear_z": "m/s^2", "angular_x": "rad/s^2", "angular_y": "rad/s^2"}),
            "seastate.vessel": "CSAD 1:90",
            "seastate.dataset_sha256": "closed-form test model",
            "seastate.code_version": "tools/make_test_models.py",
            "seastate.test_metrics": json.dumps({}),
        }
        for k, v in meta.items():
            p = m.metadata_props.add()
            p.key, p.value = k, v
    onnx.checker.check_model(m)
    return m


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    onnx.save(model(), os.path.join(OUT, "closed-form.onnx"))
    onnx.save(model(channels=2), os.path.join(OUT, "closed-form-2ch.onnx"))
    onnx.save(model(metadata=False), os.path.join(OUT, "closed-form-no-metadata.onnx"))
    # Metadata that does not fit the graph: three channels named, two taken.
    onnx.save(model(channels=2, meta_channels=3), os.path.join(OUT, "closed-form-mismatch.onnx"))
    print("wrote", OUT)
