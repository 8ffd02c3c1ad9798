"""CPU latency of the whole per-scan detection step (filter + BEV + network + decode).

For each preset (fast, paper) and backend (torch, onnxruntime), a randomly initialised
network (latency does not depend on the weights) runs on a synthetic XT-32-sized scan
(64,000 points over 360 degrees); prints the median and best time per step in ms.

    .venv/bin/python benchmarks/bench_model.py                 # 2 threads, both presets
    .venv/bin/python benchmarks/bench_model.py --presets fast --repeats 30
    .venv/bin/python benchmarks/bench_model.py --presets fast --backends onnx onnx-spin
    .venv/bin/python benchmarks/bench_model.py --presets fast --backends onnx onnx-int8

``onnx-int8`` is the network quantised by ``coopmap export --int8`` (static QDQ, heads'
last layers in float), calibrated here on BEVs of the synthetic scan. Its latency does
depend on the weights (a random network's activation ranges are not a trained one's):
``--shipped`` times the shipped fast model instead of a random one.

    .venv/bin/python benchmarks/bench_model.py --presets fast --backends onnx onnx-int8 --shipped
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from coopmap.bev import encode
from coopmap.detect import Detector, DetectorConfig
from coopmap.model import (
    build_model,
    default_weights_path,
    export_onnx,
    load_checkpoint,
    quantize_onnx,
    save_checkpoint,
)

STEPS = ("filter", "bev", "network", "decode")


def synthetic_scan(seed: int = 0, n: int = 64_000) -> np.ndarray:
    """(n, 4) float32 ring-like scan: floor at -0.5 m, walls at 12 m, a few box clusters."""
    rng = np.random.default_rng(seed)
    az = rng.uniform(-np.pi, np.pi, n)
    elev = np.deg2rad(rng.uniform(-16, 15, n))
    rng_floor = np.where(elev < 0, 0.5 / np.tan(-np.minimum(elev, -1e-3)), 30.0)
    r = np.minimum(rng_floor, 12.0)
    boxes = rng.random(n) < 0.15
    r[boxes] = rng.uniform(2, 9, boxes.sum())
    pts = np.column_stack(
        [r * np.cos(az), r * np.sin(az), np.maximum(-0.5, r * np.tan(elev)), rng.random(n)]
    )
    return pts.astype(np.float32)


def bench(detector: Detector, scan: np.ndarray, repeats: int) -> dict[str, list[float]]:
    for _ in range(2):
        detector(scan)
    times: dict[str, list[float]] = {k: [] for k in (*STEPS, "total")}
    for i in range(repeats):
        t0 = time.perf_counter()
        det = detector(scan if i % 2 == 0 else scan[::-1])
        times["total"].append(time.perf_counter() - t0)
        for k in STEPS:
            times[k].append(det.timings[k])
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["fast", "paper"])
    ap.add_argument(
        "--backends",
        nargs="+",
        default=["torch", "onnx"],
        choices=["torch", "onnx", "onnx-spin", "onnx-int8"],
        help="onnx-spin: onnxruntime with its threads spinning after each run (its default); "
        "onnx-int8: the int8 network of coopmap export --int8",
    )
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument(
        "--shipped", action="store_true", help="the fast preset with the shipped weights"
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    scan = synthetic_scan()
    load = os.getloadavg()[0]
    table = Table(
        title=f"detection step on CPU, {args.threads} threads, ms "
        f"(median of {args.repeats}; load average {load:.1f} on {os.cpu_count()} cores)"
    )
    for col in ("preset", "grid", "backend", *STEPS, "total", "best total", "Hz (median)"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for preset in args.presets:
            if preset == "fast" and args.shipped:
                model = load_checkpoint(default_weights_path())[0].eval()
            else:
                model = build_model(preset).eval()
            ckpt = Path(tmp) / f"{preset}.pt"
            save_checkpoint(ckpt, model)
            grid = "x".join(map(str, model.config.geometry.shape))
            for backend in args.backends:
                weights = ckpt
                if backend == "onnx-int8":
                    fp32 = export_onnx(model, Path(tmp) / f"{preset}.onnx")
                    geo = model.config.geometry
                    bevs = [encode(synthetic_scan(seed), geo) for seed in range(4)]
                    weights = quantize_onnx(fp32, Path(tmp) / f"{preset}.int8.onnx", bevs)
                cfg = DetectorConfig(
                    weights=weights,
                    backend="torch" if backend == "torch" else "onnx",
                    threads=args.threads,
                    onnx_spinning=backend == "onnx-spin",
                )
                det = Detector(config=cfg)
                reps = args.repeats if preset != "paper" else max(3, args.repeats // 3)
                t = bench(det, scan, reps)
                med = {k: 1000 * statistics.median(v) for k, v in t.items()}
                best = 1000 * min(t["total"])
                table.add_row(
                    preset,
                    grid,
                    backend,
                    *(f"{med[k]:.1f}" for k in STEPS),
                    f"{med['total']:.1f}",
                    f"{best:.1f}",
                    f"{1000 / med['total']:.1f}",
                )
    Console(width=130).print(table)


if __name__ == "__main__":
    main()
