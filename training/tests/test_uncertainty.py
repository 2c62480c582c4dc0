"""Uncertainty, calibration, the domain and fine-tuning: the properties each method promises."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from seastate_train import checkpoint, cli, data, domain, synthetic
from seastate_train.fit import (MIN_BIN_WINDOWS, MIN_MAP_CASES, Z90, bin_scales, coverage_share, fit_temperature,
                                gaussian_nll, interval_scale, mean_map, measured_persistence, persistent_share,
                                persistent_share_se)

N = 200
TINY = ["--filters", "8", "--blocks", "3", "--layers", "1", "--batch", "32", "--threads", "1"]
FS = 20.0


def test_the_likelihood_is_least_where_sigma_is_the_rms_residual():
    # d/ds [½ r² e^{-2s} + s] = 0  <=>  e^{2s} = r²: for a batch, σ² = mean r² (β = 0).
    r = torch.tensor([0.3, -0.1, 0.25, -0.4])
    s_best = 0.5 * math.log(float((r ** 2).mean()))
    f = lambda s: float(gaussian_nll(torch.zeros(4), torch.full((4,), s), r, beta=0.0))
    assert f(s_best) < f(s_best - 0.05) and f(s_best) < f(s_best + 0.05)
    # β reweights windows by a detached factor: for one window the gradient's zero stays at |r|.
    s = torch.tensor([math.log(0.3)], requires_grad=True)
    gaussian_nll(torch.zeros(1), s, r[:1], beta=0.5).backward()
    assert abs(float(s.grad)) < 1e-6


def test_interval_scale_recovers_an_underestimated_sigma():
    # Residuals N(0, (2σ)²) against a predicted σ: the 90 % factor is 2; its sampling error for
    # 20 000 draws is about √(0.09/20000)/φ(1.645) / 1.645 ≈ 1 % of it.
    rng = np.random.default_rng(1)
    sigma = rng.uniform(0.05, 0.2, 20000)
    r = rng.normal(0.0, 2.0 * sigma)
    c = interval_scale(r, sigma)
    assert abs(c - 2.0) < 0.05
    assert abs(np.mean(np.abs(r) <= Z90 * c * sigma) - 0.9) < 1e-3


def test_temperature_scaling_undoes_overconfidence():
    # Sectors drawn from softmax(l); the model reports 3 l (over-confident): T = 3 restores it.
    rng = np.random.default_rng(2)
    logits = rng.normal(0.0, 1.5, (20000, 12))
    p = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
    sector = np.array([rng.choice(12, p=row) + 1 for row in p])
    t = fit_temperature(3.0 * logits, sector)
    assert abs(t - 3.0) < 0.15


def test_the_mean_map_undoes_a_pull_to_the_middle():
    # ln x̂ = m + 0.85 (ln x - m) + e. Without e the map is the pull's inverse exactly: slope
    # 1/0.85 about m. With e (Laplace, scale 0.02) it is the least-absolute-error line of ln x on
    # ln x̂, which the noise flattens below 1/0.85; it must still beat the raw estimate's error.
    rng = np.random.default_rng(4)
    n, m = 20000, math.log(0.04)
    log_x = m + rng.uniform(-0.3, 0.3, n)
    exact = m + 0.85 * (log_x - m)
    slope, offset, note = mean_map(exact, log_x, cases=MIN_MAP_CASES)
    assert note is None
    assert abs(slope - 1.0 / 0.85) < 1e-6 and abs(offset - m * (1.0 - slope)) < 1e-6
    noisy = exact + rng.laplace(0.0, 0.02, n)
    slope, offset, _ = mean_map(noisy, log_x, cases=MIN_MAP_CASES)
    assert 1.0 < slope < 1.0 / 0.85
    assert np.mean(np.abs(offset + slope * noisy - log_x)) < 0.9 * np.mean(np.abs(noisy - log_x))
    # Few cases: the map stays at identity, and says why.
    assert mean_map(noisy, log_x, cases=MIN_MAP_CASES - 1)[:2] == (1.0, 0.0)
    assert "too few" in mean_map(noisy, log_x, cases=3)[2]


def test_persistent_share_is_the_common_part_of_the_variance():
    # r = b (per case, variance 1) + e (per window, variance 1): windows 40 s apart share half.
    rng = np.random.default_rng(3)
    cases, per = 4000, 3
    b = np.repeat(rng.normal(size=cases), per)
    r = b + rng.normal(size=cases * per)
    case_id = [str(i) for i in np.repeat(np.arange(cases), per)]
    starts = np.tile(np.arange(per) * 40.0, cases)
    share = persistent_share(r, case_id, starts, 40.0)
    assert abs(share - 0.5) < 0.04
    # Overlapping windows only: nothing to measure.
    assert persistent_share(r, case_id, np.tile(np.arange(per) * 20.0, cases) * 0, 40.0) is None


def test_the_binned_scales_make_each_bin_of_the_estimate_honest():
    # A σ too narrow by half for high estimates and too wide by 1.4 for low ones: one scale
    # leaves the high bin under-covered and the low one over-covered; a scale per quarter of the
    # estimate covers 90 % in each. Fitted on 4 000 residuals, scored on 40 000 fresh ones: a 90 %
    # quantile of 1 000 per bin is known to about ±1 point of coverage, so each bin within 87–93 %.
    rng = np.random.default_rng(4)

    def draw(n):
        x = rng.uniform(-4.0, -2.0, n)
        truth_sd = 0.1 * np.where(x > -2.5, 2.0, np.where(x < -3.5, 0.7, 1.0))
        return x, truth_sd * rng.standard_normal(n), np.full(n, 0.1)

    x, r, sigma = draw(4000)
    c = interval_scale(r, sigma)
    factors, edges = bin_scales(x, r, c * sigma, cases=1000)
    assert factors.shape == (4,) and edges.shape == (3,) and np.all(np.diff(edges) > 0)
    x, r, sigma = draw(40000)
    bins = np.searchsorted(edges, x, side="right")
    one = [np.mean(np.abs(r[bins == b]) <= Z90 * c * sigma[bins == b]) for b in range(4)]
    each = [np.mean(np.abs(r[bins == b]) <= Z90 * c * factors[b] * sigma[bins == b]) for b in range(4)]
    assert one[0] > 0.95 and one[3] < 0.8, one
    assert all(0.87 < cov < 0.93 for cov in each), each
    # too few cases or windows: every bin alike
    for cases, n in ((MIN_MAP_CASES - 1, 4000), (1000, 4 * MIN_BIN_WINDOWS - 1)):
        f, e = bin_scales(x[:n], r[:n], sigma[:n], cases)
        assert np.all(f == 1.0) and np.all(e == 0.0)


def test_the_exported_graph_applies_the_binned_scales():
    # The bins as torch computes them and as ONNX Runtime runs the exported graph, on windows
    # whose estimates fall in every bin: the same standard deviations to float rounding.
    import onnxruntime as ort

    from seastate_train.export import to_onnx
    from seastate_train.model import ModelConfig, SeaStateModel, TargetScale

    torch.manual_seed(0)
    cfg = ModelConfig(channels=3, filters=8, kernel=9, blocks=(3, 3, 3), layers=(1, 1, 1), dropout=0.1, trunk="separate")
    model = SeaStateModel(cfg, [0.0] * 3, [1.0] * 3, TargetScale(math.log(0.04), 0.5, math.log(1.1), 0.2)).eval()
    x = torch.randn(64, 3, N) * torch.logspace(-1, 1, 64)[:, None, None]
    with torch.no_grad():
        plain = model(x)
        log_hs, log_tp = torch.log(plain[0]), torch.log(plain[1])
        for k, v in enumerate((log_hs, log_tp)):
            model.sigma_edges[k] = torch.quantile(v, torch.tensor([0.25, 0.5, 0.75]))
        model.sigma_bins.copy_(torch.tensor([[0.5, 1.0, 2.0, 4.0], [3.0, 1.5, 1.0, 0.25]]))
        binned = model(x)
    want = [torch.tensor(f)[torch.bucketize(v, model.sigma_edges[k], right=True)] for k, (f, v) in
            enumerate((([0.5, 1.0, 2.0, 4.0], log_hs), ([3.0, 1.5, 1.0, 0.25], log_tp)))]
    assert torch.allclose(binned[4], plain[4] * want[0], rtol=1e-6) and torch.allclose(binned[5], plain[5] * want[1], rtol=1e-6)
    assert torch.equal(binned[0], plain[0]) and torch.equal(binned[1], plain[1])
    proto = to_onnx(model, 3, N)
    sess = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"])
    got = sess.run(None, {sess.get_inputs()[0].name: x.numpy()})
    assert np.allclose(got[4], binned[4].numpy(), rtol=1e-5) and np.allclose(got[5], binned[5].numpy(), rtol=1e-5)


def test_the_share_s_standard_error_is_its_spread_over_independent_draws():
    # Twenty independent sets of 200 cases (share 0.5 each): the bootstrap standard error of one
    # set must match the spread of the twenty shares. The spread of twenty is itself known to
    # about ±16 % (1/√(2·19)), so a factor 0.6–1.6 between them leaves room for both.
    rng = np.random.default_rng(5)
    cases, per = 200, 4
    case_id = [str(i) for i in np.repeat(np.arange(cases), per)]
    starts = np.tile(np.arange(per) * 40.0, cases)
    shares, ses = [], []
    for _ in range(20):
        r = np.repeat(rng.normal(size=cases), per) + rng.normal(size=cases * per)
        shares.append(persistent_share(r, case_id, starts, 40.0))
        ses.append(persistent_share_se(r, case_id, starts, 40.0, resamples=200))
    assert 0.6 < np.mean(ses) / np.std(shares) < 1.6, (np.mean(ses), np.std(shares))
    # four times the cases, half the error
    big = [str(i) for i in np.repeat(np.arange(4 * cases), per)]
    r = np.repeat(rng.normal(size=4 * cases), per) + rng.normal(size=4 * cases * per)
    se4 = persistent_share_se(r, big, np.tile(np.arange(per) * 40.0, 4 * cases), 40.0, resamples=200)
    assert 0.35 < se4 / np.mean(ses) < 0.7


def irregular(rng, rows, hs_lo=0.5, hs_hi=2.0):
    """Windows of three channels, each a sum of 60 components over 0.5–1.5 Hz (random phases)."""
    t = np.arange(N) / FS
    out = np.empty((rows, 3, N))
    for i in range(rows):
        scale = rng.uniform(hs_lo, hs_hi)
        for c in range(3):
            f = rng.uniform(0.5, 1.5, 60)
            a = rng.uniform(0.5, 1.0, 60) * scale / math.sqrt(60)
            out[i, c] = (a[:, None] * np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 2 * np.pi, 60)[:, None])).sum(0)
    return out


def test_the_domain_flags_calm_water_regular_waves_and_twice_the_energy():
    rng = np.random.default_rng(4)
    train = irregular(rng, 3000)
    hs = rng.uniform(0.5, 2.0, 3000)
    tp = rng.uniform(0.8, 1.6, 3000)
    d = domain.fit(train, FS, ["linear_z", "angular_x", "angular_y"], hs, tp, "irregular")
    assert d["features"][-1] == "regularity" and len(d["features"]) == 7
    band = tuple(d["band_hz"])
    inside = domain.outside(d, domain.features(irregular(rng, 1000), FS, band))
    # limits at the 0.1/99.9 % quantiles of 7 features plus the distance: a few in a thousand
    assert inside.mean() < 0.02
    t = np.arange(N) / FS
    regular = np.stack([np.stack([np.sin(2 * np.pi * 0.9 * t + c) for c in range(3)])] * 5)
    calm = 1e-4 * rng.normal(size=(5, 3, N))
    loud = 2.0 * irregular(rng, 50, 2.0, 2.0)  # twice the largest training sea
    for name, x in (("regular", regular), ("calm", calm), ("loud", loud)):
        assert domain.outside(d, domain.features(x, FS, band)).all(), name
    f = domain.features(regular, FS, band)
    assert (f[:, -1] > 0.9).all()  # the regularity of one sine: its Hann main lobe holds it all


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("uncertainty")
    table = tmp / "syn.parquet"
    synthetic.write(table, cases=150, windows_per_case=2, window_samples=N, seed=3)
    out = tmp / "base.onnx"
    args = cli.parser().parse_args(["--data", str(table), "--out", str(out), "--quiet", "--epochs", "4", *TINY])
    report, _ = cli.run(args)
    return tmp, table, out, report


def test_the_model_ships_its_uncertainty_domain_and_checkpoint(base):
    tmp, table, out, report = base
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    u = json.loads(props["seastate.uncertainty"])
    assert u["hs_sigma_scale"] > 0 and u["temperature"] > 0 and 0 <= u["hs_persistent_share"] <= 1
    d = json.loads(props["seastate.domain"])
    assert len(d["lo"]) == len(d["features"]) == 7 and d["kind"] == props["seastate.kind"]
    ck = checkpoint.load_checkpoint(Path(str(out) + ".pt"))
    assert ck["model_sha256"] == report["model"]["sha256"] and ck["domain"] == d
    # the parity file carries the domain features of its windows, as domain.features gives them
    parity = json.loads(Path(str(out) + ".parity.json").read_text())
    x = np.array(parity["input"], np.float32).reshape(parity["input_shape"])
    want = domain.features(x, FS, tuple(parity["domain_features"]["band_hz"]))
    assert np.allclose(np.array(parity["domain_features"]["values"]), want)
    # the test metrics include the intervals' coverage and the sectors' calibration
    t = report["metrics"]["test"]
    assert 0 <= t["hs"]["coverage_90"] <= 1 and 0 <= t["sector_calibration"]["ece"] <= 1


def test_fine_tuning_the_heads_leaves_the_trunks_alone(base):
    tmp, table, out, _ = base
    ft = tmp / "ft.onnx"
    args = cli.parser().parse_args(["--data", str(table), "--out", str(ft), "--quiet", "--epochs", "2",
                                    "--init", str(out) + ".pt", "--adapt", "heads", "--threads", "1"])
    report, model = cli.run(args)
    before = checkpoint.load_checkpoint(Path(str(out) + ".pt"))["state_dict"]
    after = model.state_dict()
    for k, v in after.items():
        same = torch.equal(v, before[k])
        if k.startswith("net.trunks."):
            assert same, k
        elif k.startswith("net.hs.") or k.startswith("net.sector."):
            assert not same, k
    training = json.loads(report["metadata"]["seastate.training"])
    assert training["init"]["adapt"] == "heads"
    # the starting model's domain and input constants travel on
    start = checkpoint.load_checkpoint(Path(str(out) + ".pt"))
    assert json.loads(report["metadata"]["seastate.domain"]) == start["domain"]
    assert json.loads(report["metadata"]["seastate.normalisation"]) == start["normalisation"]


def test_fine_tuning_on_a_campaign_refits_the_domain(base, monkeypatch):
    # Enough new training windows (a campaign of another vessel): the fine-tuned model's domain
    # is that of the data it was last trained on, not the checkpoint's.
    tmp, _, out, _ = base
    other = tmp / "other.parquet"
    synthetic.write(other, cases=60, windows_per_case=2, window_samples=N, seed=11)
    monkeypatch.setattr(cli, "MIN_DOMAIN_WINDOWS", 10)
    args = cli.parser().parse_args(["--data", str(other), "--out", str(tmp / "refit.onnx"), "--quiet", "--epochs", "1",
                                    "--init", str(out) + ".pt", "--threads", "1"])
    report, _ = cli.run(args)
    d = json.loads(report["metadata"]["seastate.domain"])
    start = checkpoint.load_checkpoint(Path(str(out) + ".pt"))["domain"]
    assert d != start and d["windows"] == report["dataset"]["rows"]["train"]


class Echo(torch.nn.Module):
    """A stand-in model whose estimates are written in its input: Hs in x[:, 0, 0], Tp in
    x[:, 0, 1], the standard deviations of their logs in x[:, 0, 2] and x[:, 0, 3]."""

    def forward(self, x):
        x = x[:, 0]
        n = x.shape[0]
        return x[:, 0], x[:, 1], torch.zeros(n, 12), torch.zeros(n, 2), x[:, 2], x[:, 3]


def test_the_coverage_share_is_the_share_that_covers_nine_recordings_in_ten():
    # Records of 5 non-overlapping windows (few, so that 1/n_ind matters) whose errors are exactly
    # what annotate assumes: a part ρσ² common to the record, the rest independent. The least ρ
    # whose smoothed 90 % interval covers 90 % of 3 000 such records is ρ itself, to the spread
    # of a 90 % quantile of 3 000 draws (its variance to about ±4 %, ρ to about ±0.03).
    rng = np.random.default_rng(11)
    cases, per, sigma = 3000, 5, 0.08
    for rho in (0.2, 0.6):
        b = np.repeat(rng.normal(size=cases), per) * sigma * math.sqrt(rho)
        e = rng.normal(size=cases * per) * sigma * math.sqrt(1 - rho)
        truth = np.repeat(rng.uniform(0.01, 0.1, cases), per)
        estimate = truth * np.exp(b + e)
        got = coverage_share(truth, estimate, np.full(cases * per, sigma), [str(c) for c in np.repeat(np.arange(cases), per)],
                             np.tile(np.arange(per) * 40.0, cases), 40.0)
        assert abs(got - rho) < 0.06, (rho, got)
    # windows that all overlap give one independent window: nothing to calibrate
    assert coverage_share(truth, estimate, np.full(cases * per, sigma), [str(c) for c in np.repeat(np.arange(cases), per)],
                          np.zeros(cases * per), 40.0) is None


def test_the_measured_persistence_is_the_share_records_have_in_common():
    # ln error = b (one per recording) + e (one per window), both of variance s²: windows of a
    # record share half the variance, whatever the recording's truth. 400 records of 4 windows
    # give the share to about ±0.04 (sampling of b over 400 draws); the Tp errors have no b.
    rng = np.random.default_rng(8)
    cases, per, s = 400, 4, 0.1
    hs = np.repeat(rng.uniform(0.01, 0.1, cases), per)
    tp = np.repeat(rng.uniform(0.8, 1.5, cases), per)
    x = np.zeros((cases * per, 1, 4), np.float32)
    x[:, 0, 0] = hs * np.exp(s * np.repeat(rng.normal(size=cases), per) + s * rng.normal(size=cases * per))
    x[:, 0, 1] = tp * np.exp(s * rng.normal(size=cases * per))
    x[:, 0, 2:] = s * math.sqrt(2)
    sp = data.Split(x=x, hs=hs, tp=tp, direction_deg=np.zeros(cases * per), sector=np.ones(cases * per, np.int64),
                    onehot=np.zeros((cases * per, 12), np.float32), window_id=[str(i) for i in range(cases * per)], case_id=[str(c) for c in np.repeat(np.arange(cases), per)],
                    start_s=np.tile(np.arange(per) * 40.0, cases))
    half = len(sp) // 2
    got = measured_persistence(Echo(), [sp.take(np.arange(half)), sp.take(np.arange(half, len(sp)))], 40.0, "t")
    assert abs(got["hs_persistent_share_correlation"] - 0.5) < 0.1 and got["tp_persistent_share_correlation"] < 0.1, got
    # the shipped share is the larger of the correlation and the coverage of the records
    for q in ("hs", "tp"):
        assert got[f"{q}_persistent_share"] == max(got[f"{q}_persistent_share_correlation"], got[f"{q}_persistent_share_coverage"])
    assert got["persistence_cases"] == cases and got["persistence_windows"] == cases * per
    # Windows overlapping within each record only: nothing to measure, said in one line.
    with pytest.raises(data.DatasetError, match="two windows"):
        measured_persistence(Echo(), [sp], 200.0, "t")


def test_the_persistence_of_long_records_goes_into_the_model(base):
    tmp, _, out, _ = base
    calibration = tmp / "calibration.parquet"
    synthetic.write(calibration, cases=200, windows_per_case=2, window_samples=N, seed=21, split_fractions=(0.0, 0.6, 0.4))
    long = tmp / "long.parquet"
    synthetic.write(long, cases=40, windows_per_case=6, window_samples=N, seed=22, sea="irregular")
    model_path = tmp / "persistent.onnx"
    args = cli.parser().parse_args(["--data", str(calibration), "--out", str(model_path), "--quiet",
                                    "--members", str(out) + ".pt", "--persistence", str(long), "--threads", "1"])
    report, _ = cli.run(args)
    u = json.loads(report["metadata"]["seastate.uncertainty"])
    assert u["persistence_cases"] == 40 and u["persistence_windows"] == 240 and long.name in u["persistence_source"]
    # the shares are those of the exported model on the long records, not of the validation cases
    model = checkpoint.build(checkpoint.load_checkpoint(Path(str(model_path) + ".pt")))
    want = measured_persistence(model, list(data.load(long).splits.values()), N / FS, "again")
    assert u["hs_persistent_share"] == pytest.approx(want["hs_persistent_share"], abs=1e-6)
    assert u["tp_persistent_share"] == pytest.approx(want["tp_persistent_share"], abs=1e-6)


def test_persistence_needs_enough_long_records_and_the_models_windows(base, capsys):
    tmp, _, out, _ = base
    calibration = tmp / "calibration-few.parquet"
    synthetic.write(calibration, cases=200, windows_per_case=2, window_samples=N, seed=21, split_fractions=(0.0, 0.6, 0.4))
    few = tmp / "few.parquet"
    synthetic.write(few, cases=10, windows_per_case=6, window_samples=N, seed=23)
    other = tmp / "other-length.parquet"
    synthetic.write(other, cases=40, windows_per_case=3, window_samples=N * 2, seed=24)
    for table, words in ((few, "too few"), (other, "--persistence needs windows of")):
        code = cli.main(["--data", str(calibration), "--out", str(tmp / "no.onnx"), "--quiet", "--members", str(out) + ".pt",
                         "--persistence", str(table), "--threads", "1"])
        err = capsys.readouterr().err.strip()
        assert code == 1 and len(err.splitlines()) == 1 and table.name in err and words in err, err
        assert not (tmp / "no.onnx").exists()


def test_a_checkpoint_for_other_channels_is_one_line(base, capsys):
    tmp, _, out, _ = base
    other = tmp / "two.parquet"
    synthetic.write(other, cases=20, window_samples=N * 2, seed=5)
    code = cli.main(["--data", str(other), "--out", str(tmp / "x.onnx"), "--init", str(out) + ".pt", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and "--init" in err and "samples" in err
    assert not (tmp / "x.onnx").exists()


def test_a_checkpoint_for_other_channels_names_the_table_to_build(base):
    # A table of heave, roll and pitch against a model of the six CO accelerations (the
    # built-in one's): the message says which `dataset build --channels` feeds the model.
    tmp, table, out, _ = base
    ck = checkpoint.load_checkpoint(Path(str(out) + ".pt"))
    six = ["linear_x", "linear_y", "linear_z", "angular_x", "angular_y", "angular_z"]
    with pytest.raises(ValueError) as e:
        checkpoint.check_compatible({**ck, "channels": six}, data.load(table), Path("six.pt"))
    assert "--channels linear_x,linear_y,linear_z,angular_x,angular_y,angular_z" in str(e.value)
    checkpoint.check_compatible(ck, data.load(table), Path("same.pt"))  # its own table feeds it
