"""Where a training iteration's time goes on this machine: data pipeline stages vs. the model.

Usage: .venv/bin/python benchmarks/bench_train_data.py [DATA_SPLIT_DIR] [--preset fast]

Per sample: reading the files, augmenting, BEV encoding, target encoding (and a whole item
with and without the in-memory cache); per batch: forward + backward + Adam of the preset
at 1 and 2 threads; DataLoader throughput with 0 / 1 / 2 workers. Prints a rich table.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table


def _ms(fn: Callable[[], object], repeat: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t) / repeat * 1e3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("split", nargs="?", default="/tmp/train_ds/train")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    from torch.utils.data import DataLoader

    from coopmap.bev import encode
    from coopmap.dataset import DatasetSplit
    from coopmap.model import CoopLoss, build_model, encode_targets
    from coopmap.train import AugmentConfig, BEVTrainingSet, EpochSampler, collate_batch
    from coopmap.train.augment import augment_sample, sample_transform

    torch.set_num_threads(1)
    split = DatasetSplit(Path(args.split))
    model = build_model(args.preset)
    geo, down = model.config.geometry, model.config.down_ratio
    s = split[0]
    rng = np.random.default_rng(0)
    aug = AugmentConfig(flip_p=1.0, shift_rotate_p=1.0)
    t = sample_transform(rng, aug)
    pts, boxes, seg = augment_sample(s.points, s.boxes, s.seg, t, geo, split.geometry)
    rows: list[tuple[str, str]] = []
    r = args.repeat
    rows.append(("read sample (lidar .bin, label, 2 PNG)", f"{_ms(lambda: split[0], r):.1f} ms"))
    rows.append((
        "augment points + boxes + seg warp",
        f"{_ms(lambda: augment_sample(s.points, s.boxes, s.seg, t, geo, split.geometry), r):.1f} ms",
    ))  # fmt: skip
    rows.append(
        (
            f"BEV encode {geo.rows}x{geo.cols} ({len(pts)} pts)",
            f"{_ms(lambda: encode(pts, geo), r):.1f} ms",
        )
    )
    rows.append((
        "encode targets (heatmap, regressions, seg majority)",
        f"{_ms(lambda: encode_targets(boxes, seg, geo, split.geometry, down), r):.1f} ms",
    ))  # fmt: skip
    for cache in (False, True):
        ds = BEVTrainingSet(split, geo, down, augment=AugmentConfig(), cache=cache)
        k = iter(range(10**6))
        rows.append(
            (f"whole item, cache={cache}", f"{_ms(lambda ds=ds, k=k: ds[(next(k), 0)], r):.1f} ms")
        )

    loss_fn = CoopLoss()
    ds = BEVTrainingSet(split, geo, down, augment=AugmentConfig())
    batch = collate_batch([ds[(0, i % len(ds))] for i in range(args.batch)])
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def train_step() -> None:
        out = model(batch["bev"])
        loss_fn(out, batch["targets"])["total"].backward()
        opt.step()
        opt.zero_grad()

    for threads in (1, 2):
        torch.set_num_threads(threads)
        ms = _ms(train_step, max(2, r // 2))
        rows.append((
            f"{args.preset} train step, batch {args.batch}, {threads} thread(s)",
            f"{ms:.0f} ms = {args.batch / ms * 1e3:.1f} samples/s",
        ))  # fmt: skip
    torch.set_num_threads(1)
    for workers in (0, 1, 2):
        sampler = EpochSampler(len(ds), True, 0)
        kw = {"persistent_workers": True} if workers else {}
        loader = DataLoader(ds, batch_size=args.batch, sampler=sampler, num_workers=workers,
                            collate_fn=collate_batch, **kw)  # fmt: skip
        n = 0
        t0 = time.perf_counter()
        for b in loader:
            n += len(b["bev"])
        dt = time.perf_counter() - t0
        rows.append(
            (f"DataLoader, {workers} worker(s), 1 epoch of {len(ds)}", f"{n / dt:.1f} samples/s")
        )

    table = Table(title=f"training data pipeline, preset {args.preset}, split {args.split}")
    table.add_column("stage")
    table.add_column("time", justify="right")
    for row in rows:
        table.add_row(*row)
    Console().print(table)


if __name__ == "__main__":
    main()
