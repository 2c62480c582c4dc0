"""`python training/train.py --data DATA.parquet --out MODEL.onnx`: train, test, export, check."""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from . import RECIPE_VERSION
from .data import DatasetError, hold_out_validation, load

VESSEL = "CSAD 1:90"
# (blocks, layers) when not given: the thesis' grid-search depths for Hs, Tp and direction
# (section 7.3) for separate trunks; four blocks of two for a shared one.
DEFAULT_DEPTH = {"separate": ((4, 3, 2), (3, 5, 3)), "shared": ((4,), (2,))}
REPO = Path(__file__).resolve().parents[2]
# Fine-tuning on fewer validation windows than this keeps the starting model's calibration: a
# 90 % quantile of fewer than about 100 residuals is itself uncertain by more than ±20 %.
MIN_CALIBRATION_WINDOWS = 100
# A fine-tuned model's domain is refitted on its new training windows when they are at least
# this many (a campaign of another vessel: the model now answers for that data), and kept from
# the checkpoint below it (a lab's few runs would make a domain too narrow to use).
MIN_DOMAIN_WINDOWS = 1000


def ints(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer or a comma-separated list, got {text!r}") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"values must be >= 1, got {text!r}")
    return values


def vessel_metadata(given, vessels):
    """The model's vessel: `--vessel` when given; else the one vessel the dataset's recordings
    were simulated with, and its vessel file's SHA-256 (annotate warns on recordings of
    another vessel)."""
    if given is not None:
        return {"seastate.vessel": given}
    if len(vessels) == 1:
        out = {"seastate.vessel": vessels[0]["name"]}
        if vessels[0].get("sha256"):
            out["seastate.vessel_sha256"] = vessels[0]["sha256"]
        return out
    if len(vessels) > 1:
        print(f"note: the dataset holds recordings of {len(vessels)} vessels; the model names {VESSEL!r} "
              "(give --vessel)", file=sys.stderr)
    return {"seastate.vessel": VESSEL}


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description="Train the seastate CNN on a `seastate dataset` table and export one ONNX model.",
    )
    p.add_argument("--data", required=True, type=Path, help="dataset Parquet of `seastate dataset build`")
    p.add_argument("--out", required=True, type=Path, help="ONNX file to write (plus OUT.parity.json and OUT.report.json)")
    g = p.add_argument_group("training")
    g.add_argument("--epochs", type=int, default=100, help="most epochs (default 100)")
    g.add_argument("--batch", type=int, default=64, help="batch size (default 64)")
    g.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    g.add_argument("--patience", type=int, default=10, help="epochs without a better validation loss before stopping (default 10)")
    g.add_argument("--schedule", choices=("plateau", "cosine"), default="plateau",
                   help="learning rate: halved on plateaus of the validation loss (default), or along half a cosine from --lr "
                        "to --min-lr over --epochs or --time-limit, whichever ends first (for a run of a fixed length; --patience still applies)")
    g.add_argument("--lr-decay", type=float, default=0.5,
                   help="learning rate times this after --lr-patience epochs without a better validation loss (default 0.5; 1: constant)")
    g.add_argument("--lr-patience", type=int, default=3, help="epochs without improvement before the learning rate decays (default 3)")
    g.add_argument("--min-lr", type=float, default=1e-5, help="the learning rate decays no further (default 1e-5)")
    g.add_argument("--seed", type=int, default=0, help="seed of weights, shuffling and held-out validation (default 0)")
    g.add_argument("--device", default="auto", help="auto (cuda when present, else cpu), cpu, cuda, cuda:1 ...")
    g.add_argument("--threads", type=int, default=1,
                   help="CPU threads for torch (default 1, the fastest on a busy 2-core machine; 0: one per core)")
    g.add_argument("--time-limit", type=float, default=None, metavar="MINUTES", help="stop after this many minutes (best epoch kept)")
    g.add_argument("--loss-weights", type=float, nargs=4, default=(1.0, 1.0, 1.0, 1.0), metavar=("HS", "TP", "SECTOR", "DIRECTION"),
                   help="weights of the four loss terms (default 1 1 1 1)")
    g.add_argument("--validation-fraction", type=float, default=0.2,
                   help="share of training cases held out when the table has no validation rows (default 0.2)")
    g.add_argument("--loss", choices=("beta-nll", "mse"), default="beta-nll",
                   help="Hs and Tp loss: beta-weighted Gaussian likelihood with a predicted standard deviation (default), or MSE of the means alone")
    g.add_argument("--beta", type=float, default=0.5, help="beta of the beta-NLL loss, 0..1 (default 0.5)")
    g.add_argument("--mirror", action="store_true",
                   help="train on each window or its port-starboard mirror image (sea from -beta), at random: "
                        "for a hull symmetric about its centre plane only")
    g.add_argument("--kind", choices=("irregular", "regular"), default=None,
                   help="the seas the model is for, in its metadata and domain (default: from the table's labels, else irregular)")
    f = p.add_argument_group("fine-tuning")
    f.add_argument("--init", type=Path, default=None, metavar="CHECKPOINT",
                   help="start from a model's checkpoint (MODEL.onnx.pt, e.g. models/default.onnx.pt): its architecture, "
                        "normalisation and target scale are kept (and its domain, unless --data has at least "
                        f"{MIN_DOMAIN_WINDOWS} training windows to refit it on), its weights trained further on --data")
    f.add_argument("--adapt", choices=("heads", "last", "all"), default="all",
                   help="with --init: train only the linear heads, the heads and each trunk's last block, or everything (default all)")
    e = p.add_argument_group("ensemble")
    e.add_argument("--members", type=Path, nargs="+", default=None, metavar="CHECKPOINT",
                   help="combine these trained models' checkpoints (MODEL.onnx.pt) into one ensemble instead of "
                        "training: their mean ln Hs and ln Tp, the spread of the mixture, their mean sector "
                        "probabilities; an ensemble's checkpoint gives each of its networks; calibrated on DATA's "
                        "validation split, which none of them may have trained on")
    c = p.add_argument_group("calibration")
    c.add_argument("--persistence", type=Path, default=None, metavar="TABLE",
                   help="measure the persistent shares of the errors (what averaging a record's windows does not "
                        "remove) on every window of TABLE, a `seastate dataset build` table of recordings as long as "
                        "the smoothing horizon (e.g. campaigns/robust-long-calibration.json at a 10-s stride), "
                        "instead of on DATA's validation cases")
    m = p.add_argument_group("model")
    m.add_argument("--filters", type=int, default=16, help="filters per convolution (default 16; the thesis used 254)")
    m.add_argument("--kernel", type=int, default=9, help="kernel size, odd (default 9)")
    m.add_argument("--blocks", type=ints, default=None,
                   help="convolution blocks: one value, or hs,tp,direction with --trunk separate "
                        f"(default {','.join(map(str, DEFAULT_DEPTH['separate'][0]))} separate, {DEFAULT_DEPTH['shared'][0][0]} shared)")
    m.add_argument("--layers", type=ints, default=None,
                   help="convolutions per block, as --blocks "
                        f"(default {','.join(map(str, DEFAULT_DEPTH['separate'][1]))} separate, {DEFAULT_DEPTH['shared'][1][0]} shared)")
    m.add_argument("--dropout", type=float, default=0.1, help="dropout before the heads (default 0.1; the thesis used 0.5)")
    m.add_argument("--trunk", choices=("shared", "separate"), default="separate",
                   help="one trunk per quantity (Hs, Tp, direction) as the thesis' parallel networks, or one for every head (default separate)")
    p.add_argument("--vessel", default=None,
                   help="vessel named in the model metadata (default: the one vessel the dataset's recordings were "
                        f"simulated with, else {VESSEL!r})")
    p.add_argument("--quiet", action="store_true", help="no per-epoch lines")
    return p


def model_config(args: argparse.Namespace, channels: int):
    from .model import ModelConfig

    blocks = args.blocks or DEFAULT_DEPTH[args.trunk][0]
    layers = args.layers or DEFAULT_DEPTH[args.trunk][1]
    cfg = ModelConfig(channels=channels, filters=args.filters, kernel=args.kernel, blocks=blocks,
                      layers=layers, dropout=args.dropout, trunk=args.trunk)
    cfg.per_trunk(cfg.blocks, "--blocks")
    cfg.per_trunk(cfg.layers, "--layers")
    return cfg


def versions() -> dict:
    import onnx
    import onnxruntime
    import pyarrow
    import torch

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "onnx": onnx.__version__,
        "onnxruntime": onnxruntime.__version__,
        "numpy": np.__version__,
        "pyarrow": pyarrow.__version__,
    }


def persistence_of(model, path: Path, ds) -> dict:
    """The persistent shares measured on the windows of the table at `path`, which must hold the
    windows the model reads (DATA's channels, samples and rate)."""
    from .fit import measured_persistence

    table = load(path)
    if (table.channels, table.window_samples, table.sample_rate_hz) != (ds.channels, ds.window_samples, ds.sample_rate_hz):
        raise DatasetError(f"{path}: --persistence needs windows of {ds.window_samples} samples of {', '.join(ds.channels)} "
                           f"at {ds.sample_rate_hz:g} Hz, as --data; it holds {table.window_samples} of "
                           f"{', '.join(table.channels)} at {table.sample_rate_hz:g} Hz")
    return measured_persistence(model, list(table.splits.values()), ds.window_s, f"{path.name} (sha256 {table.sha256})")


def run(args: argparse.Namespace):
    """Trains, tests and exports; returns the report (as written) and the trained model."""
    # torch is imported here so that `--help` and argument errors are instant.
    from .export import (OUTPUTS, FORMAT_VERSION, INPUT, OPSET, ParityError, check_parity, code_version,
                         parity_inputs, save, set_metadata, to_onnx, write_parity)
    from .fit import FitConfig, FitResult, fit, pick_device, seed_everything
    from .checkpoint import build, check_compatible, freeze, load_checkpoint, save_checkpoint
    from .ensemble import SeaStateEnsemble, members_of
    from .domain import features as domain_features
    from .domain import fit as fit_domain
    from .fit import calibrate
    from .metrics import evaluate, summary
    from .model import SeaStateModel, TargetScale, parameter_count

    log = (lambda *a, **k: None) if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    started = time.perf_counter()
    seed_everything(args.seed)

    ds = load(args.data)
    hold_out_validation(ds, args.validation_fraction, args.seed)
    rows = {s: len(v) for s, v in ds.splits.items()}
    if rows["train"] == 0 and args.members is None:
        raise DatasetError(f"{args.data}: the training split is empty")
    if rows["validation"] == 0:
        raise DatasetError(f"{args.data}: no validation rows, and too few training cases to hold some out")
    for note in ds.notes:
        log(f"note: {note}")
    log(f"dataset {args.data}: {rows['train']} train, {rows['validation']} validation, {rows['test']} test windows of "
        f"{len(ds.channels)} x {ds.window_samples} samples at {ds.sample_rate_hz:g} Hz")

    train = ds.splits["train"]
    kind = args.kind or ds.kind() or "irregular"
    init = None
    members = None
    if args.members is not None and args.init is not None:
        raise ValueError("--members and --init: give one (fine-tune an ensemble with --init ENSEMBLE.onnx.pt)")
    if args.members is not None:
        members = [load_checkpoint(path, "--members") for path in args.members]
        for ckpt, path in zip(members, args.members):
            check_compatible(ckpt, ds, path, "--members")
        kinds = {ckpt["kind"] for ckpt in members}
        if len(kinds) > 1:
            raise ValueError(f"--members: the models estimate different seas ({', '.join(sorted(kinds))})")
        kind = args.kind or kinds.pop()
        cfg, norm, scale = members[0]["model"], members[0]["normalisation"], members[0]["target_scale"]
        std = [norm[c]["std"] for c in ds.channels]
        # An ensemble's checkpoint gives its members: the new ensemble is flat, every network
        # weighted alike.
        model = SeaStateEnsemble([m for ckpt in members for m in members_of(build(ckpt))])
        log(f"ensemble of {len(model.members)} networks from {len(members)} trained models: "
            + ", ".join(str(p) for p in args.members))
    elif args.init is not None:
        init = load_checkpoint(args.init)
        check_compatible(init, ds, args.init)
        cfg, norm, scale = init["model"], init["normalisation"], init["target_scale"]
        std = [norm[c]["std"] for c in ds.channels]
        model = build(init)
        frozen = freeze(model, args.adapt)
        log(f"fine-tuning {args.init}: adapting {args.adapt} ({frozen} of {parameter_count(model)} parameters frozen)")
    else:
        norm = ds.normalisation()
        mean = [norm[c]["mean"] for c in ds.channels]
        std = [norm[c]["std"] for c in ds.channels]
        log_hs, log_tp = np.log(train.hs), np.log(train.tp)
        scale = TargetScale(float(log_hs.mean()), float(log_hs.std()) or 1.0, float(log_tp.mean()), float(log_tp.std()) or 1.0)
        cfg = model_config(args, len(ds.channels))
        model = SeaStateModel(cfg, mean, std, scale)
    if model.net.min_length() > ds.window_samples:
        raise ValueError(f"{max(cfg.blocks)} blocks pool a window to nothing: {ds.window_samples} samples < {model.net.min_length()}")
    n_params = parameter_count(model)
    single_cfgs = [m.net.cfg.to_dict() for m in members_of(model)]
    architecture = single_cfgs[0] if not isinstance(model, SeaStateEnsemble) else {"ensemble": single_cfgs}
    fcfg = FitConfig(epochs=args.epochs, batch=args.batch, lr=args.lr, patience=args.patience, seed=args.seed,
                     schedule=args.schedule, lr_decay=args.lr_decay, lr_patience=args.lr_patience, min_lr=args.min_lr,
                     w_hs=args.loss_weights[0], w_tp=args.loss_weights[1], w_sector=args.loss_weights[2],
                     w_direction=args.loss_weights[3], loss=args.loss, beta=args.beta, threads=args.threads,
                     device=args.device, mirror=args.mirror)
    log(f"model: {len(single_cfgs)} x {cfg.trunk} trunk, {cfg.filters} filters, kernel {cfg.kernel}, blocks {list(cfg.blocks)}, "
        f"layers {list(cfg.layers)}: {n_params} parameters; device {pick_device(args.device)}")

    validation_split = ds.splits["validation"]
    if members is None:
        singles = members_of(model)
        # A time limit is shared out among an ensemble's members.
        time_limit_s = None if args.time_limit is None else 60.0 * args.time_limit / len(singles)
        results = []
        # An ensemble's members are fine-tuned one by one, each exactly as it would be alone
        # (the same seed, options and data: the seeds are set again before each fit of a
        # fine-tuning run), and combined again: trained together through their mean, they
        # would learn to share one error and stop being an ensemble.
        for i, single in enumerate(singles):
            if init is not None:
                seed_everything(args.seed)
            if len(singles) > 1:
                log(f"member {i + 1} of {len(singles)}")
            r = fit(single, train, validation_split, fcfg, log=log, time_limit_s=time_limit_s, channels=ds.channels)
            log(f"{r.stopped} after {len(r.history)} epochs; best validation loss {r.best_validation_loss:.5f} "
                f"at epoch {r.best_epoch}; {r.seconds_per_epoch:.1f} s per epoch")
            results.append(r)
        result = results[0] if len(results) == 1 else merged(results)
    else:
        if len(validation_split) < MIN_CALIBRATION_WINDOWS:
            raise DatasetError(f"{args.data}: {len(validation_split)} validation windows are too few to calibrate an ensemble on "
                               f"(at least {MIN_CALIBRATION_WINDOWS})")
        result = FitResult(history=[], best_epoch=0, best_validation_loss=float("nan"), stopped="not trained (ensemble of trained models)",
                           seconds=0.0, seconds_per_epoch=0.0, cpu_seconds_per_epoch=0.0, device="cpu", threads=args.threads)

    model.cpu().eval()
    if init is not None and len(validation_split) < MIN_CALIBRATION_WINDOWS:
        # The checkpoint's sigma_scale and temperature came in with its state_dict; its mean's map
        # was fitted to the network before this training, so it goes back to identity.
        model.log_slope.fill_(1.0)
        model.log_offset.fill_(0.0)
        calibration = {**init["uncertainty"], "hs_log_slope": 1.0, "hs_log_offset": 0.0, "tp_log_slope": 1.0, "tp_log_offset": 0.0,
                       "note": f"kept from {args.init.name}: {len(validation_split)} validation windows "
                       f"are too few to calibrate on (< {MIN_CALIBRATION_WINDOWS}); the mean's map reset to identity"}
    else:
        calibration = calibrate(model, validation_split, ds.window_s)
    if args.persistence is not None:
        calibration.update(persistence_of(model, args.persistence, ds))
        log(f"persistent shares on {calibration['persistence_windows']} windows of {calibration['persistence_cases']} "
            f"recordings in {args.persistence}: Hs {calibration['hs_persistent_share']:.2f}, "
            f"Tp {calibration['tp_persistent_share']:.2f}")
    log(f"calibration on {len(validation_split)} validation windows: ln Hs x {calibration['hs_log_slope']:.4f} "
        f"{calibration['hs_log_offset']:+.4f}, ln Tp x {calibration['tp_log_slope']:.4f} {calibration['tp_log_offset']:+.4f}; "
        f"sigma x {calibration['hs_sigma_scale']:.3f} (Hs), "
        f"x {calibration['tp_sigma_scale']:.3f} (Tp); sector temperature {calibration['temperature']:.3f}")
    calibration["method"] = ("heteroscedastic Gaussian on ln Hs and ln Tp (beta-NLL); the means mapped by the affine map of least "
                             "absolute error on the validation windows (when they hold enough cases), standard deviations scaled "
                             "to cover 90 % of them; sector softmax temperature-scaled on the validation windows")
    if isinstance(model, SeaStateEnsemble):
        calibration["method"] = (f"ensemble of {len(model.members)}: mean of the members' ln Hs and ln Tp, standard deviation of "
                                 "the mixture of their Gaussians, mean of their sector probabilities; then " + calibration["method"])
    if members is not None:
        domain = members[0]["domain"]
        log(f"domain: the first member's ({args.members[0]})")
    elif init is not None and len(train.hs) < MIN_DOMAIN_WINDOWS:
        domain = init["domain"]
        log(f"domain: the checkpoint's ({len(train.hs)} training windows are fewer than {MIN_DOMAIN_WINDOWS} to refit it on)")
    else:
        domain = fit_domain(train.x, ds.sample_rate_hz, ds.channels, train.hs, train.tp, kind)
    test = evaluate(model, ds.splits["test"])
    validation = evaluate(model, ds.splits["validation"])
    if test is not None:
        log(f"test: Hs {test['hs']['mean_abs_pct']:.2f} % (std {test['hs']['std_abs_pct']:.2f}), "
            f"Tp {test['tp']['mean_abs_pct']:.2f} % (std {test['tp']['std_abs_pct']:.2f}), "
            f"sector {100 * test['sector']['accuracy']:.1f} % (within one {100 * test['sector']['within_one_accuracy']:.1f} %)")
    else:
        log("test: the test split is empty, no metrics")

    units = ds.metadata.get("units") or {}
    meta = {
        "seastate.format_version": str(FORMAT_VERSION),
        "seastate.window_s": json.dumps(ds.window_s),
        "seastate.sample_rate_hz": json.dumps(ds.sample_rate_hz),
        "seastate.window_samples": str(ds.window_samples),
        "seastate.channels": json.dumps(ds.channels),
        "seastate.units": json.dumps({c: units.get(c, "") for c in ds.channels}),
        **vessel_metadata(args.vessel, ds.metadata.get("vessels") or []),
        "seastate.dataset_sha256": ds.sha256,
        "seastate.code_version": code_version(REPO),
        "seastate.test_metrics": json.dumps(summary(test)),
        "seastate.normalisation": json.dumps(norm),
        "seastate.outputs": json.dumps({
            "hs": {"shape": ["batch"], "unit": "m"},
            "tp": {"shape": ["batch"], "unit": "s"},
            "sector_probabilities": {"shape": ["batch", 12], "unit": "1",
                                     "note": "index k-1 is sector k; sector k covers [(k-1)*30-15, (k-1)*30+15) deg"},
            "direction_sincos": {"shape": ["batch", 2], "unit": "1",
                                 "note": "unit vector (sin b, cos b) of the relative direction b the waves travel to"},
        }),
        "seastate.architecture": json.dumps({**architecture, "parameters": n_params}),
        "seastate.training": json.dumps({
            "recipe_version": RECIPE_VERSION, "seed": args.seed, "epochs_run": len(result.history),
            "best_epoch": result.best_epoch, "stopped": result.stopped, "device": result.device,
            "dataset_seastate_version": ds.metadata.get("seastate_version"),
            "loss": args.loss, "beta": args.beta,
            "init": None if init is None else {"checkpoint": str(args.init), "model_sha256": init.get("model_sha256"),
                                               "adapt": args.adapt},
            "members": None if members is None else [{"checkpoint": str(p), "model_sha256": c.get("model_sha256")}
                                                      for p, c in zip(args.members, members)],
        }),
        "seastate.kind": kind,
        "seastate.uncertainty": json.dumps(calibration),
        "seastate.domain": json.dumps(domain),
    }

    out: Path = args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    parity_path = Path(str(out) + ".parity.json")
    report_path = Path(str(out) + ".report.json")
    tmp_model = out.with_name(out.name + ".partial")
    proto = to_onnx(model, len(ds.channels), ds.window_samples)
    proto.producer_name = "seastate training"
    proto.producer_version = meta["seastate.code_version"]
    proto.doc_string = "seastate sea-state estimator: Hs, Tp and relative wave direction from CO accelerations"
    set_metadata(proto, meta)
    sha = save(proto, tmp_model)
    x_par, source = parity_inputs(ds.splits["test"].x, len(ds.channels), ds.window_samples, args.seed, np.array(std))
    parity = write_parity(parity_path, model, x_par, source, sha,
                          {"band_hz": domain["band_hz"], "sample_rate_hz": ds.sample_rate_hz,
                           "values": domain_features(x_par, ds.sample_rate_hz, tuple(domain["band_hz"])).tolist()})
    try:
        worst = check_parity(tmp_model, parity)
    except ParityError:
        tmp_model.unlink(missing_ok=True)
        raise
    os.replace(tmp_model, out)
    save_checkpoint(Path(str(out) + ".pt"), model, cfg, norm, scale, domain, calibration, kind, ds, sha)
    log(f"onnxruntime agrees with torch to {worst:.2g} (tolerance {parity['tolerance']:g})")

    report = {
        "model": {"path": str(out), "sha256": sha, "bytes": out.stat().st_size, "parameters": n_params,
                  "opset": OPSET, "input": INPUT, "outputs": list(OUTPUTS), "architecture": architecture},
        "metadata": meta,
        "dataset": {"path": str(args.data), "sha256": ds.sha256, "rows": rows, "channels": ds.channels,
                    "window_samples": ds.window_samples, "sample_rate_hz": ds.sample_rate_hz, "notes": ds.notes},
        "training": {**fcfg.to_dict(), "target_scale": {"log_hs_mean": scale.log_hs_mean, "log_hs_std": scale.log_hs_std,
                                                          "log_tp_mean": scale.log_tp_mean, "log_tp_std": scale.log_tp_std},
                     "stopped": result.stopped, "best_epoch": result.best_epoch,
                     "best_validation_loss": result.best_validation_loss, "epochs_run": len(result.history),
                     "seconds": result.seconds, "seconds_per_epoch": result.seconds_per_epoch,
                     "cpu_seconds_per_epoch": result.cpu_seconds_per_epoch, "device": result.device,
                     "threads": result.threads, "history": result.history},
        "metrics": {"test": test, "validation": validation},
        "parity": {"path": str(parity_path), "windows": len(x_par), "source": source, "max_abs_diff": worst,
                   "tolerance": parity["tolerance"]},
        "versions": versions(),
        "seconds_total": time.perf_counter() - started,
    }
    report_path.write_text(json.dumps(report, indent=1, allow_nan=True))
    log(f"wrote {out} ({report['model']['bytes']} bytes), {out.name}.pt, {parity_path.name}, {report_path.name}")
    return report, model


def merged(results):
    """One record of the fits of an ensemble's members: their epochs in turn, each row with its
    member's number; per member the best epoch and why it stopped."""
    from .fit import FitResult

    epochs = sum(len(r.history) for r in results)
    return FitResult(
        history=[{"member": i + 1, **row} for i, r in enumerate(results) for row in r.history],
        best_epoch=[r.best_epoch for r in results],
        best_validation_loss=[r.best_validation_loss for r in results],
        stopped="; ".join(f"member {i + 1}: {r.stopped}" for i, r in enumerate(results)),
        seconds=sum(r.seconds for r in results),
        seconds_per_epoch=sum(r.seconds for r in results) / max(epochs, 1),
        cpu_seconds_per_epoch=sum(r.cpu_seconds_per_epoch * len(r.history) for r in results) / max(epochs, 1),
        device=results[0].device,
        threads=results[0].threads,
    )


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.epochs < 1 or args.batch < 1 or args.patience < 1 or args.filters < 1 or args.lr_patience < 1:
        parser().error("--epochs, --batch, --patience, --lr-patience and --filters must be >= 1")
    if not (0.0 < args.lr_decay <= 1.0) or not (args.min_lr > 0.0):
        parser().error("--lr-decay must be in (0, 1] and --min-lr positive")
    from .export import ParityError

    try:
        run(args)
    except ParityError as e:
        print(f"train.py: parity check failed: {e}", file=sys.stderr)
        return 1
    except (DatasetError, ValueError, OSError, KeyError) as e:
        print(f"train.py: {e}", file=sys.stderr)
        return 1
    return 0
