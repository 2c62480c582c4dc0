#!/usr/bin/env python3
"""Size and speed of candidate networks on a dataset table: parameters, ONNX bytes, and the
time of one training epoch, measured on a number of batches and scaled to the table's splits.

    python training/bench.py --data DATA.parquet [--steps 20] [--threads 2] [--config NAME=ARGS ...]

A config is the model options of train.py, e.g. 'shared32=--filters 32 --blocks 4 --layers 2'.
Prints one Markdown table row per config.
"""

import argparse
import os
import shlex
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from seastate_train import cli, data  # noqa: E402
from seastate_train.export import save, to_onnx  # noqa: E402
from seastate_train.fit import FitConfig, Targets, losses, seed_everything  # noqa: E402
from seastate_train.model import SeaStateModel, TargetScale, parameter_count  # noqa: E402

DEFAULT_CONFIGS = [
    "default=",
    "shared16=--trunk shared --filters 16 --blocks 4 --layers 2",
    "shared32=--trunk shared --filters 32 --blocks 4 --layers 2",
    "shared32x3=--trunk shared --filters 32 --blocks 4 --layers 3",
    "shared64=--trunk shared --filters 64 --blocks 4 --layers 2",
    "separate32=--filters 32",
]


def measure(ds: data.Dataset, name: str, opts: str, steps: int, batch: int, repeat: int) -> dict:
    a = cli.parser().parse_args(["--data", "-", "--out", "-", *shlex.split(opts)])
    cfg = cli.model_config(a, len(ds.channels))
    norm = ds.normalisation()
    seed_everything(0)
    model = SeaStateModel(cfg, [norm[c]["mean"] for c in ds.channels], [norm[c]["std"] for c in ds.channels], TargetScale())
    fcfg = FitConfig(batch=batch)
    tr = Targets(ds.splits["train"], model, torch.device("cpu"))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)

    def step():
        idx = torch.randint(0, tr.rows, (batch,), generator=gen)
        opt.zero_grad(set_to_none=True)
        total, _ = losses(model, tr.batch(idx), fcfg)
        total.backward()
        opt.step()

    model.train()
    for _ in range(2):
        step()
    # The fastest of `repeat` timings: on a shared machine the others measure the neighbours.
    train_wall = train_cpu = infer = float("inf")
    x = torch.from_numpy(ds.splits["train"].x[: 4 * batch])
    for _ in range(repeat):
        model.train()
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            step()
        train_wall = min(train_wall, (time.perf_counter() - w0) / (steps * batch))
        train_cpu = min(train_cpu, (time.process_time() - c0) / (steps * batch))
        model.eval()
        with torch.no_grad():
            w0 = time.perf_counter()
            for i in range(4):
                model.raw(x[i * batch : (i + 1) * batch])
            infer = min(infer, (time.perf_counter() - w0) / (4 * batch))
    rows_train, rows_val = len(ds.splits["train"]), len(ds.splits["validation"])
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.onnx"
        save(to_onnx(model, len(ds.channels), ds.window_samples), p)
        size = p.stat().st_size
    return {
        "name": name, "opts": opts, "parameters": parameter_count(model), "onnx_bytes": size,
        "ms_per_window_train": 1e3 * train_wall, "cpu_ms_per_window_train": 1e3 * train_cpu,
        "ms_per_window_infer": 1e3 * infer,
        "epoch_s": rows_train * train_wall + rows_val * infer,
        "epoch_cpu_s": rows_train * train_cpu + rows_val * infer,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, type=Path)
    p.add_argument("--steps", type=int, default=20, help="timed batches per config (default 20)")
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--repeat", type=int, default=3, help="timings per config, the fastest kept (default 3)")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--config", action="append", help="NAME=train.py model options; repeatable")
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    ds = data.load(a.data)
    rows = {s: len(v) for s, v in ds.splits.items()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{a.data}: {rows}, {len(ds.channels)} x {ds.window_samples}; torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, {os.cpu_count()} CPUs, load average {load:.1f}", flush=True)
    print("| config | options | parameters | ONNX | train ms/window | CPU ms/window | epoch (wall) | epoch (CPU) |")
    print("|---|---|---|---|---|---|---|---|")
    for spec in a.config or DEFAULT_CONFIGS:
        name, _, opts = spec.partition("=")
        r = measure(ds, name, opts, a.steps, a.batch, a.repeat)
        print(f"| {r['name']} | `{r['opts']}` | {r['parameters']:,} | {r['onnx_bytes'] / 1024:.0f} KiB | "
              f"{r['ms_per_window_train']:.2f} | {r['cpu_ms_per_window_train']:.2f} | {r['epoch_s']:.0f} s | "
              f"{r['epoch_cpu_s']:.0f} s |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
