"""The ensemble: its combination is the mixture's moments, it exports and runs as one model, and it
fine-tunes from its checkpoint like one."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

from seastate_train import checkpoint, cli, synthetic
from seastate_train.ensemble import SeaStateEnsemble
from seastate_train.model import ModelConfig, SeaStateModel, TargetScale

N = 200
TINY = ["--filters", "8", "--blocks", "3", "--layers", "1", "--batch", "32", "--threads", "1"]


def tiny(seed: int) -> SeaStateModel:
    torch.manual_seed(seed)
    cfg = ModelConfig(channels=3, filters=4, blocks=(2,), layers=(1,))
    model = SeaStateModel(cfg, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], TargetScale(-1.0, 0.5, 0.2, 0.1))
    model.sigma_scale.copy_(torch.tensor([1.3, 0.8]))
    return model.eval()


def test_one_member_repeated_is_that_member():
    # No disagreement: the mixture of M copies of one Gaussian is that Gaussian, and the mean
    # of M copies of one probability vector is that vector.
    m = tiny(1)
    e = SeaStateEnsemble([m, m, m]).eval()
    x = torch.randn(5, 3, N)
    with torch.no_grad():
        for a, b in zip(m(x), e(x)):
            assert torch.allclose(a, b, rtol=1e-5, atol=1e-6)


def test_the_spread_is_the_mixtures_standard_deviation():
    # sigma^2 = mean sigma_i^2 + mean (mu_i - mu)^2, computed here from the members' outputs.
    members = [tiny(s) for s in (1, 2, 3)]
    e = SeaStateEnsemble(members).eval()
    x = torch.randn(7, 3, N)
    with torch.no_grad():
        outs = [m(x) for m in members]
        hs, tp, p, d, s_hs, s_tp = e(x)
    for k, got_mean, got_std in ((0, hs, s_hs), (1, tp, s_tp)):
        mu = torch.stack([torch.log(o[k]) for o in outs])
        sd = torch.stack([o[4 + k] for o in outs])
        want_var = (sd ** 2).mean(0) + ((mu - mu.mean(0)) ** 2).mean(0)
        assert torch.allclose(torch.log(got_mean), mu.mean(0), atol=1e-5)
        assert torch.allclose(got_std, want_var.sqrt(), rtol=1e-4)
        # never narrower than the members' own mean spread
        assert (got_std >= sd.mean(0) - 1e-6).all()
    assert torch.allclose(p, torch.stack([o[2] for o in outs]).mean(0), atol=1e-6)
    assert torch.allclose(p.sum(-1), torch.ones(7), atol=1e-5)
    assert torch.allclose(d.norm(dim=-1), torch.ones(7), atol=1e-5)


@pytest.fixture(scope="module")
def ensemble(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ensemble")
    table = tmp / "syn.parquet"
    synthetic.write(table, cases=120, windows_per_case=2, window_samples=N, seed=3)
    paths = []
    for seed in (1, 2):
        out = tmp / f"m{seed}.onnx"
        cli.run(cli.parser().parse_args(["--data", str(table), "--out", str(out), "--quiet", "--epochs", "2",
                                         "--seed", str(seed), *TINY]))
        paths.append(Path(str(out) + ".pt"))
    # Windows none of the members trained on, to calibrate the ensemble on.
    held = tmp / "held.parquet"
    synthetic.write(held, cases=120, windows_per_case=2, window_samples=N, seed=9, split_fractions=(0.0, 0.5, 0.5))
    out = tmp / "ens.onnx"
    report, model = cli.run(cli.parser().parse_args(["--data", str(held), "--out", str(out), "--quiet",
                                                     "--members", *map(str, paths), "--threads", "1"]))
    return tmp, table, held, paths, out, report, model


def test_the_ensemble_exports_as_one_model_that_onnxruntime_runs(ensemble):
    tmp, _, held, paths, out, report, _ = ensemble
    parity = json.loads(Path(str(out) + ".parity.json").read_text())
    assert report["parity"]["max_abs_diff"] <= parity["tolerance"]
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [o.name for o in sess.get_outputs()] == ["hs", "tp", "sector_probabilities", "direction_sincos",
                                                    "hs_log_std", "tp_log_std"]
    meta = report["metadata"]
    arch = json.loads(meta["seastate.architecture"])
    assert len(arch["ensemble"]) == 2
    training = json.loads(meta["seastate.training"])
    assert [m["checkpoint"] for m in training["members"]] == [str(p) for p in paths]
    # calibrated on the held-out table's validation split, tested on its test split
    u = json.loads(meta["seastate.uncertainty"])
    assert u["windows"] == report["dataset"]["rows"]["validation"] > 0
    assert report["metrics"]["test"] is not None
    # the domain is the first member's
    assert json.loads(meta["seastate.domain"]) == checkpoint.load_checkpoint(paths[0])["domain"]


def test_the_checkpoint_rebuilds_the_ensemble(ensemble):
    _, _, _, _, out, _, model = ensemble
    ck = checkpoint.load_checkpoint(Path(str(out) + ".pt"))
    again = checkpoint.build(ck).eval()
    assert isinstance(again, SeaStateEnsemble) and len(again.members) == 2
    x = torch.randn(4, 3, N)
    with torch.no_grad():
        for a, b in zip(model.eval()(x), again(x)):
            assert torch.equal(a, b)


def test_fine_tuning_an_ensemble_fine_tunes_each_member_as_it_would_be_alone(ensemble):
    tmp, table, _, paths, out, _, _ = ensemble
    tune = ["--data", str(table), "--quiet", "--epochs", "2", "--adapt", "heads", "--threads", "1"]
    report, model = cli.run(cli.parser().parse_args([*tune, "--out", str(tmp / "ft.onnx"), "--init", str(out) + ".pt"]))
    before = checkpoint.load_checkpoint(Path(str(out) + ".pt"))["state_dict"]
    after = model.state_dict()
    for i in range(2):
        assert all(torch.equal(after[k], before[k]) for k in after if k.startswith(f"members.{i}.net.trunks."))
        assert not torch.equal(after[f"members.{i}.net.hs.weight"], before[f"members.{i}.net.hs.weight"])
    assert isinstance(model, SeaStateEnsemble) and math.isfinite(report["parity"]["max_abs_diff"])
    assert [row["member"] for row in report["training"]["history"]].count(2) == 2
    # Member 2 fine-tuned inside the ensemble is member 2 fine-tuned on its own, weight for weight.
    _, alone = cli.run(cli.parser().parse_args([*tune, "--out", str(tmp / "alone.onnx"), "--init", str(paths[1])]))
    for k, v in alone.state_dict().items():
        if k.startswith("net."):
            assert torch.equal(after[f"members.1.{k}"], v), k


def test_an_ensemble_among_the_members_gives_each_of_its_networks(ensemble):
    tmp, _, held, paths, out, _, _ = ensemble
    before = checkpoint.load_checkpoint(Path(str(out) + ".pt"))["state_dict"]
    _, model = cli.run(cli.parser().parse_args(["--data", str(held), "--out", str(tmp / "flat.onnx"), "--quiet",
                                                "--members", str(out) + ".pt", str(paths[0])]))
    assert isinstance(model, SeaStateEnsemble) and len(model.members) == 3
    after = model.state_dict()
    # The ensemble's two networks come first, weight for weight; then the single model.
    for i in range(2):
        for k, v in before.items():
            if k.startswith(f"members.{i}.net."):
                assert torch.equal(after[k], v), k
    single = checkpoint.load_checkpoint(paths[0])["state_dict"]
    for k, v in single.items():
        if k.startswith("net."):
            assert torch.equal(after[f"members.2.{k}"], v), k


def test_members_that_are_not_models_are_refused(ensemble, capsys):
    tmp, _, held, paths, out, _, _ = ensemble
    code = cli.main(["--data", str(held), "--out", str(tmp / "x.onnx"), "--members", str(tmp / "none.pt"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "--members" in err and "no such file" in err
    assert not (tmp / "x.onnx").exists()
