"""Speed of the evaluation metrics on one CPU thread: rotated IoU and a dataset's AP.

Run: ``.venv/bin/python benchmarks/bench_metrics.py``; prints a rich table.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.boxes import Boxes
from coopmap.metrics import DetectionAccumulator, SegmentationAccumulator, rotated_iou


def _boxes(rng: np.random.Generator, n: int) -> Boxes:
    params = np.column_stack(
        [
            rng.uniform(0, 10, n),
            rng.uniform(-5, 5, n),
            rng.uniform(0, 1, n),
            rng.uniform(0.3, 1.0, n),
            rng.uniform(0.3, 1.8, n),
            rng.uniform(0.3, 2.0, n),
            rng.uniform(-math.pi, math.pi, n),
        ]
    )
    return Boxes(rng.integers(0, 14, n), params, rng.uniform(0.3, 1, n))


def _time(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return 1000 * (time.perf_counter() - t0) / repeat


def main() -> None:
    rng = np.random.default_rng(0)
    a, b = _boxes(rng, 50), _boxes(rng, 50)
    crowded = a.with_(params=a.params * np.array([0.2, 0.2, 1, 1, 1, 1, 1]))  # every pair overlaps
    samples = [(_boxes(rng, 20), _boxes(rng, 15)) for _ in range(200)]
    segs = [(rng.integers(0, 15, (152, 152)), rng.integers(0, 15, (608, 608))) for _ in range(20)]

    def ap_run() -> None:
        acc = DetectionAccumulator()
        for pred, gt in samples:
            acc.add(pred, gt.with_(score=np.ones(len(gt), np.float32)))
        acc.result()

    def seg_run() -> None:
        acc = SegmentationAccumulator()
        for pred, gt in segs:
            acc.add(pred, gt)
        acc.result()

    table = Table(title="coopmap.metrics (1 process)")
    table.add_column("operation")
    table.add_column("ms", justify="right")
    table.add_row(
        "rotated_iou 50 x 50, spread over the BEV", f"{_time(lambda: rotated_iou(a, b), 50):.2f}"
    )
    table.add_row(
        "rotated_iou 50 x 50, all overlapping",
        f"{_time(lambda: rotated_iou(crowded, crowded), 20):.2f}",
    )
    table.add_row(
        "AP, 14 thresholds, 2 protocols: 200 samples x 20 boxes", f"{_time(ap_run, 2):.0f}"
    )
    table.add_row("segmentation: 20 samples 152^2 vs 608^2 (majority)", f"{_time(seg_run, 2):.0f}")
    Console().print(table)


if __name__ == "__main__":
    main()
