"""The training recipe end to end on small synthetic tables: train, export, read back.

Each training here is a few epochs of a tiny network on a few hundred short windows, on the CPU.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from seastate_train import cli, data, synthetic
from seastate_train.metrics import sector_distance
from seastate_train.export import INPUT, OUTPUTS, ParityError, check_parity
from seastate_train.fit import FitConfig, Targets, cosine_lr, evaluate_loss, fit, run_progress, seed_everything
from seastate_train.model import ModelConfig, SeaStateModel, TargetScale

N = 200  # 10-s windows at 20 Hz keep the tests quick; the recipe reads N from the metadata
TINY = ["--filters", "8", "--blocks", "3", "--layers", "1", "--batch", "32", "--threads", "1"]
META_KEYS = {
    "seastate.format_version", "seastate.window_s", "seastate.sample_rate_hz", "seastate.window_samples",
    "seastate.channels", "seastate.units", "seastate.vessel", "seastate.dataset_sha256",
    "seastate.code_version", "seastate.test_metrics", "seastate.normalisation",
    "seastate.kind", "seastate.uncertainty", "seastate.domain",
}


def train(tmp: Path, parquet: Path, name: str, *extra: str):
    out = tmp / name
    args = cli.parser().parse_args(["--data", str(parquet), "--out", str(out), "--quiet", *TINY, *extra])
    report, model = cli.run(args)
    return out, report, model


def session(path: Path) -> ort.InferenceSession:
    return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def run_onnx(path: Path, x: np.ndarray) -> dict[str, np.ndarray]:
    s = session(path)
    return dict(zip([o.name for o in s.get_outputs()], s.run(None, {INPUT: x.astype(np.float32)})))


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("training")


@pytest.fixture(scope="module")
def table(tmp) -> tuple[Path, dict]:
    path = tmp / "synthetic.parquet"
    meta = synthetic.write(path, cases=150, windows_per_case=2, window_samples=N, seed=3)
    return path, meta


@pytest.fixture(scope="module")
def trained(tmp, table):
    parquet, _ = table
    return train(tmp, parquet, "model.onnx", "--epochs", "6", "--patience", "6", "--seed", "11")


# --- the dataset table --------------------------------------------------------------------------

def test_reads_metadata_from_parquet_or_sidecar(tmp):
    a = synthetic.write(tmp / "kv.parquet", cases=10, window_samples=800, seed=5, metadata_in="parquet")
    b = synthetic.write(tmp / "side.parquet", cases=10, window_samples=800, seed=5, metadata_in="sidecar")
    assert a == b
    da, db = data.load(tmp / "kv.parquet"), data.load(tmp / "side.parquet")
    assert not (tmp / "kv.parquet.json").exists()
    assert da.channels == ["linear_z", "angular_x", "angular_y"] and da.window_samples == 800
    for s in data.SPLITS:
        assert np.array_equal(da.splits[s].x, db.splits[s].x)
    total = sum(len(v) for v in da.splits.values())
    assert total == 20
    tr = da.splits["train"]
    assert tr.x.shape == (len(tr), 3, 800) and tr.x.dtype == np.float32
    assert set(np.unique(tr.sector)) <= set(range(1, 13))
    assert np.array_equal(tr.onehot.argmax(1) + 1, tr.sector)
    # windows of a case stay in one split
    for s in data.SPLITS:
        others = set().union(*(set(da.splits[o].case_id) for o in data.SPLITS if o != s))
        assert not set(da.splits[s].case_id) & others
    norm = da.normalisation()
    assert norm == a["normalisation"]


def test_sector_convention():
    assert synthetic.sector_of(0) == 1 and synthetic.sector_of(14.9) == 1 and synthetic.sector_of(15) == 2
    assert synthetic.sector_of(345) == 1 and synthetic.sector_of(344.9) == 12 and synthetic.sector_of(180) == 7


def test_contract_violations_name_the_problem(tmp):
    path = tmp / "bad.parquet"
    synthetic.write(path, cases=6, window_samples=50, seed=2)
    table = pq.read_table(path)
    meta = table.schema.metadata
    # one window one sample short
    col = table.column("angular_x").to_pylist()
    col[3] = col[3][:-1]
    short = table.set_column(table.column_names.index("angular_x"), "angular_x", pa.array(col, pa.list_(pa.float32())))
    pq.write_table(short.replace_schema_metadata(meta), tmp / "short.parquet")
    with pytest.raises(data.DatasetError, match=r"'angular_x' row 3 has 49 samples"):
        data.load(tmp / "short.parquet")
    # no metadata anywhere
    pq.write_table(table.replace_schema_metadata({}), tmp / "nometa.parquet")
    with pytest.raises(data.DatasetError, match="no dataset metadata"):
        data.load(tmp / "nometa.parquet")
    # a channel the metadata names is missing
    pq.write_table(table.drop_columns(["angular_y"]).replace_schema_metadata(meta), tmp / "nochan.parquet")
    with pytest.raises(data.DatasetError, match="no column 'angular_y'"):
        data.load(tmp / "nochan.parquet")


def test_per_trunk_depths_must_match_the_trunks(table, tmp, capsys):
    rc = cli.main(["--data", str(table[0]), "--out", str(tmp / "x.onnx"), "--trunk", "shared", "--blocks", "4,3,2"])
    err = capsys.readouterr().err
    assert rc == 1 and "--blocks: a shared trunk takes one value, not 3" in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_asking_for_a_missing_gpu_is_one_line(table, tmp, capsys):
    rc = cli.main(["--data", str(table[0]), "--out", str(tmp / "x.onnx"), "--device", "cuda", "--epochs", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err[-1] == "train.py: --device 'cuda': PyTorch sees no CUDA device here"


def test_cli_reports_a_bad_file_in_one_line(tmp, capsys):
    rc = cli.main(["--data", str(tmp / "missing.parquet"), "--out", str(tmp / "x.onnx")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "no such file" in err[0]


# --- the exported model -------------------------------------------------------------------------

def test_onnx_interface_and_metadata(trained, table):
    out, report, _ = trained
    _, meta = table
    m = onnx.load(str(out))
    onnx.checker.check_model(m)
    assert max(o.version for o in m.opset_import if o.domain in ("", "ai.onnx")) >= 17
    dims = lambda v: [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]
    assert [(i.name, dims(i)) for i in m.graph.input] == [(INPUT, ["batch", 3, N])]
    assert m.graph.input[0].type.tensor_type.elem_type == onnx.TensorProto.FLOAT
    assert [(o.name, dims(o)) for o in m.graph.output] == [
        ("hs", ["batch"]), ("tp", ["batch"]), ("sector_probabilities", ["batch", 12]), ("direction_sincos", ["batch", 2]),
        ("hs_log_std", ["batch"]), ("tp_log_std", ["batch"])]
    props = {p.key: p.value for p in m.metadata_props}
    assert META_KEYS <= set(props)
    assert props["seastate.format_version"] == "1"
    assert int(props["seastate.window_samples"]) == N
    assert float(props["seastate.sample_rate_hz"]) == 20.0 and float(props["seastate.window_s"]) == N / 20.0
    assert json.loads(props["seastate.channels"]) == ["linear_z", "angular_x", "angular_y"]
    assert json.loads(props["seastate.units"]) == meta["units"]
    assert props["seastate.vessel"] == "CSAD 1:90"
    assert props["seastate.dataset_sha256"] == meta["dataset_sha256"]
    assert props["seastate.code_version"] and props["seastate.code_version"] != "unknown"
    assert json.loads(props["seastate.normalisation"]) == meta["normalisation"]
    tm = json.loads(props["seastate.test_metrics"])
    assert tm["windows"] == report["dataset"]["rows"]["test"] > 0
    for k in ("hs_mean_abs_pct", "hs_std_abs_pct", "hs_bias_pct", "hs_p90_abs_pct", "tp_mean_abs_pct", "sector_accuracy",
              "sector_within_one_accuracy"):
        assert math.isfinite(tm[k])
    # the exporter's stack traces are not shipped
    assert not any(n.metadata_props for n in m.graph.node)
    assert out.stat().st_size < 200_000


def test_report_has_the_test_metrics(trained):
    out, report, _ = trained
    on_disk = json.loads(Path(str(out) + ".report.json").read_text())
    t = on_disk["metrics"]["test"]
    for q in ("hs", "tp"):
        assert set(t[q]) >= {"mean_abs_pct", "std_abs_pct", "bias_pct", "p90_abs_pct"}
    c = np.array(t["sector"]["confusion"]["counts"])
    assert c.shape == (12, 12) and c.sum() == t["windows"]
    assert t["sector"]["accuracy"] == pytest.approx(np.trace(c) / c.sum())
    assert t["sector"]["within_one_accuracy"] >= t["sector"]["accuracy"]
    assert on_disk["model"]["parameters"] == report["model"]["parameters"] > 0


def test_outputs_are_probabilities_and_unit_vectors_at_any_batch(trained, table):
    out, _, _ = trained
    x = data.load(table[0]).splits["test"].x
    for b in (1, 5, len(x)):
        got = run_onnx(out, x[:b])
        assert got["hs"].shape == (b,) and got["tp"].shape == (b,)
        assert (got["hs"] > 0).all() and (got["tp"] > 0).all()
        assert got["sector_probabilities"].shape == (b, 12)
        assert (got["sector_probabilities"] >= 0).all()
        np.testing.assert_allclose(got["sector_probabilities"].sum(1), 1.0, atol=1e-5)
        np.testing.assert_allclose(np.linalg.norm(got["direction_sincos"], axis=1), 1.0, atol=1e-5)


def test_normalisation_is_inside_the_graph(trained, table):
    out, _, model = trained
    ds = data.load(table[0])
    raw = ds.splits["test"].x[:8]
    with torch.no_grad():
        want = [t.numpy() for t in model(torch.from_numpy(raw))]
    got = run_onnx(out, raw)
    for k, w in zip(OUTPUTS, want):
        np.testing.assert_allclose(got[k], w, atol=1e-4)
    # feeding pre-normalised data instead gives something else: the graph normalises itself
    norm = ds.normalisation()
    mean = np.array([norm[c]["mean"] for c in ds.channels], np.float32).reshape(1, -1, 1)
    std = np.array([norm[c]["std"] for c in ds.channels], np.float32).reshape(1, -1, 1)
    twice = run_onnx(out, (raw - mean) / std)
    assert np.max(np.abs(twice["hs"] - got["hs"])) > 1e-3


def test_parity_file_and_onnxruntime_agree(trained, table):
    out, report, _ = trained
    parity = json.loads(Path(str(out) + ".parity.json").read_text())
    assert parity["format_version"] == 1 and parity["tolerance"] == 1e-4
    assert parity["input_name"] == INPUT and parity["input_shape"] == [16, 3, N]
    assert len(parity["input"]) == 16 * 3 * N
    assert parity["model_sha256"] == report["model"]["sha256"]
    test_x = data.load(table[0]).splits["test"].x
    x = np.array(parity["input"], np.float64).reshape(16, 3, N)
    assert np.array_equal(x.astype(np.float32), test_x[:16])  # exact float32 round trip
    assert {k: v["shape"] for k, v in parity["outputs"].items()} == {
        "hs": [16], "tp": [16], "sector_probabilities": [16, 12], "direction_sincos": [16, 2],
        "hs_log_std": [16], "tp_log_std": [16]}
    got = run_onnx(out, x.astype(np.float32))
    for k in OUTPUTS:
        want = np.array(parity["outputs"][k]["values"]).reshape(parity["outputs"][k]["shape"])
        assert np.max(np.abs(got[k] - want)) <= 1e-4
    assert check_parity(out, parity) <= 1e-4
    assert report["parity"]["max_abs_diff"] <= 1e-4


def test_parity_check_fails_loudly(trained):
    out, _, _ = trained
    parity = json.loads(Path(str(out) + ".parity.json").read_text())
    parity["outputs"]["tp"]["values"][5] += 2e-4
    with pytest.raises(ParityError, match="'tp' differs"):
        check_parity(out, parity)


def test_the_model_learns_something(trained):
    _, report, _ = trained
    h = report["training"]["history"]
    assert report["training"]["best_validation_loss"] < h[0]["validation_loss"]


# --- training behaviour -------------------------------------------------------------------------

def small_model(ds: data.Dataset, filters: int = 4, blocks: int = 2) -> SeaStateModel:
    norm = ds.normalisation()
    return SeaStateModel(ModelConfig(filters=filters, blocks=(blocks,), layers=(1,)),
                         [norm[c]["mean"] for c in ds.channels], [norm[c]["std"] for c in ds.channels],
                         TargetScale(float(np.log(ds.splits["train"].hs).mean()), 1.0, 0.0, 1.0))


def test_early_stopping_stops_and_keeps_the_best_epoch(table):
    ds = data.load(table[0])
    seed_everything(0)
    model = small_model(ds)
    # A learning rate of zero never improves on the first epoch: patience 3 stops at epoch 4.
    r = fit(model, ds.splits["train"], ds.splits["validation"], FitConfig(epochs=50, patience=3, lr=0.0, threads=1), log=lambda m: None)
    assert r.stopped == "early stopping" and len(r.history) == 4 and r.best_epoch == 1
    # With learning, the weights handed back are the best epoch's, not the last one's.
    seed_everything(0)
    model = small_model(ds)
    cfg = FitConfig(epochs=8, patience=2, lr=3e-3, threads=1)
    r = fit(model, ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None)
    best = min(h["validation_loss"] for h in r.history)
    assert r.best_validation_loss == best
    again = evaluate_loss(model, Targets(ds.splits["validation"], model, torch.device("cpu")), cfg)["total"]
    assert again == pytest.approx(best, rel=1e-6)


def test_learning_rate_halves_on_a_plateau_down_to_its_floor(table):
    ds = data.load(table[0])
    seed_everything(0)
    model = small_model(ds)
    # min_delta so large that only the first epoch counts as an improvement: every 2 epochs
    # without one halve the rate, until the next halving would go below min_lr.
    cfg = FitConfig(epochs=9, patience=100, lr=1e-3, min_delta=1e9, lr_patience=2, min_lr=1e-4, threads=1)
    r = fit(model, ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None)
    assert [h["lr"] for h in r.history] == pytest.approx([1e-3, 1e-3, 1e-3, 5e-4, 5e-4, 2.5e-4, 2.5e-4, 1.25e-4, 1.25e-4])


def test_cosine_schedule_runs_from_the_rate_to_its_floor_over_the_run(table):
    ds = data.load(table[0])
    cfg = FitConfig(epochs=4, patience=100, lr=1e-3, min_lr=1e-5, schedule="cosine", threads=1)
    # The ends and the middle of half a cosine.
    assert cosine_lr(cfg, 0.0) == pytest.approx(1e-3) and cosine_lr(cfg, 1.0) == pytest.approx(1e-5)
    assert cosine_lr(cfg, 0.5) == pytest.approx(0.5 * (1e-3 + 1e-5)) and cosine_lr(cfg, 7.0) == pytest.approx(1e-5)
    # Progress by steps, or by time when the limit comes first.
    assert run_progress(25, 100, 10.0, None) == 0.25
    assert run_progress(25, 100, 30.0, 60.0) == 0.5 and run_progress(75, 100, 30.0, 60.0) == 0.75
    seed_everything(0)
    r = fit(small_model(ds), ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None)
    # Without a time limit each epoch starts where the cosine is at epoch/epochs, whatever the
    # validation loss does, and the last step is one step short of the floor.
    steps = -(-len(ds.splits["train"]) // cfg.batch)
    assert [h["lr"] for h in r.history] == pytest.approx([cosine_lr(cfg, e / 4) for e in range(4)])
    assert r.history[-1]["lr_last"] == pytest.approx(cosine_lr(cfg, (4 * steps - 1) / (4 * steps)))
    rates = [h["lr"] for h in r.history] + [r.history[-1]["lr_last"]]
    assert all(a > b for a, b in zip(rates, rates[1:]))


def test_a_time_limit_does_not_start_an_epoch_that_would_end_past_it(table):
    ds = data.load(table[0])
    cfg = FitConfig(epochs=50, patience=100, lr=1e-3, threads=1)
    seed_everything(0)
    # Any limit shorter than two epochs' time: the first epoch always runs, the second would end
    # past the limit at the first one's length.
    r = fit(small_model(ds), ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None, time_limit_s=1e-6)
    assert r.stopped == "time limit" and len(r.history) == 1
    # A limit far beyond the run leaves it to its epochs.
    seed_everything(0)
    cfg.epochs = 3
    r = fit(small_model(ds), ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None, time_limit_s=1e9)
    assert r.stopped == "max epochs" and len(r.history) == 3


def test_same_seed_same_model_other_seed_other_model(tmp, table, trained):
    parquet, _ = table
    first, report, _ = trained
    again, report2, _ = train(tmp, parquet, "again.onnx", "--epochs", "6", "--patience", "6", "--seed", "11")
    assert report2["model"]["sha256"] == report["model"]["sha256"]
    assert again.read_bytes() == first.read_bytes()
    other, report3, _ = train(tmp, parquet, "other.onnx", "--epochs", "1", "--seed", "12")
    assert report3["model"]["sha256"] != report["model"]["sha256"]


def test_empty_test_split_gives_random_parity_windows(tmp):
    path = tmp / "notest.parquet"
    synthetic.write(path, cases=30, window_samples=N, seed=8, split_fractions=(0.8, 0.2, 0.0))
    out, report, _ = train(tmp, path, "notest.onnx", "--epochs", "1", "--trunk", "shared")
    assert report["model"]["architecture"]["trunk"] == "shared"
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert json.loads(props["seastate.test_metrics"]) is None
    assert report["parity"]["source"].startswith("seeded random")
    assert report["parity"]["windows"] == 16 and report["parity"]["max_abs_diff"] <= 1e-4


def test_no_validation_rows_holds_out_training_cases(tmp):
    path = tmp / "noval.parquet"
    synthetic.write(path, cases=30, window_samples=N, seed=9, split_fractions=(0.8, 0.0, 0.2))
    ds = data.load(path)
    assert len(ds.splits["validation"]) == 0
    data.hold_out_validation(ds, 0.2, seed=0)
    assert len(ds.splits["validation"]) > 0
    assert not set(ds.splits["validation"].case_id) & set(ds.splits["train"].case_id)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_trains_on_cuda_unchanged(tmp, table):
    out, report, _ = train(tmp, table[0], "cuda.onnx", "--epochs", "2", "--device", "auto")
    assert report["training"]["device"].startswith("cuda")
    assert report["parity"]["max_abs_diff"] <= 1e-4


# --- the port-starboard mirror ------------------------------------------------------------------

def test_the_mirror_image_is_the_reflection_of_the_window(table):
    ds = data.load(table[0])
    split = ds.splits["train"].take(np.arange(4))
    split.direction_deg = np.array([0.0, 30.0, 15.0, 180.0])
    model = small_model(ds)
    t = Targets(split, model, torch.device("cpu"), ds.channels)
    idx = torch.arange(4)
    x, z_hs, z_tp, onehot, sincos = t.batch(idx, torch.tensor([True, True, True, False]))
    x0, z_hs0, z_tp0, _, sincos0 = t.batch(idx)
    roll = ds.channels.index("angular_x")
    # Roll (a pseudovector's x) changes sign, heave and pitch do not, nor do the labels Hs, Tp.
    for c in range(len(ds.channels)):
        sign = -1.0 if c == roll else 1.0
        assert torch.equal(x[:3, c], sign * x0[:3, c])
    assert torch.equal(x[3], x0[3]) and torch.equal(z_hs, z_hs0) and torch.equal(z_tp, z_tp0)
    # beta -> -beta: sin changes sign, cos does not; sectors by the rule itself (15 deg opens
    # sector 2, its mirror 345 deg lies in sector 1); the unflipped row keeps its label.
    assert torch.allclose(sincos[:3], sincos0[:3] * torch.tensor([-1.0, 1.0]))
    assert (onehot.argmax(dim=1) + 1).tolist() == [1, 12, 1, int(split.sector[3])]
    with pytest.raises(ValueError, match="no mirror rule"):
        Targets(split, model, torch.device("cpu"), ["linear_z", "roll_angle", "angular_y"])


def test_the_mirror_teaches_the_side_of_the_hull_it_never_saw(tmp):
    # Trained on seas from starboard only (beta 20..160 deg, sectors 2..6), tested on seas from
    # port (200..340 deg, sectors 8..12): without the mirror the network has never seen a port
    # sector; with it, it has, and the synthetic responses are symmetric (roll ~ sin beta).
    starboard = tmp / "starboard.parquet"
    port = tmp / "port.parquet"
    synthetic.write(starboard, cases=200, window_samples=N, seed=21, split_fractions=(0.8, 0.2, 0.0),
                    directions=(20.0, 160.0), noise=0.02)
    synthetic.write(port, cases=60, window_samples=N, seed=22, split_fractions=(0.0, 0.0, 1.0),
                    directions=(200.0, 340.0), noise=0.02)
    ds, test = data.load(starboard), data.load(port).splits["test"]
    within_one = {}
    for mirrored in (False, True):
        seed_everything(0)
        # A network just large enough to tell the side the sea comes from in 25 epochs.
        model = small_model(ds, filters=8, blocks=3)
        cfg = FitConfig(epochs=25, patience=100, lr=3e-3, threads=1, mirror=mirrored)
        fit(model, ds.splits["train"], ds.splits["validation"], cfg, log=lambda m: None, channels=ds.channels)
        with torch.no_grad():
            probabilities = model(torch.from_numpy(test.x))[2].numpy()
        within_one[mirrored] = float((sector_distance(probabilities.argmax(axis=1) + 1, test.sector) <= 1).mean())
    assert within_one[False] < 0.2 < 0.8 < within_one[True], within_one
