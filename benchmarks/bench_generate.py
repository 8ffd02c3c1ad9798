"""Dataset generation speed: per-stage times and end-to-end annotated samples per second.

Stages (median over the samples, one process): scene sampling (assets + placement), the
Embree scan of one 64,000-ray XT-32 turn (BVH build + cast + noise), a second scan on the
built scene (the <= 10 ms goal), labels + full-footprint masks, and writing the four
files. End to end: ``coopmap.sim.generate.generate_dataset`` into a temporary directory
with 1 and 2 workers
(pool start-up and the per-worker hall-layout cache included). The goal is >= 10 samples/s
on the 2-core development machine; the machine's load average is printed because other
processes share its cores. Run: ``.venv/bin/python benchmarks/bench_generate.py [N]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.dataset import Sample, write_sample
from coopmap.sim.generate import generate_dataset, load_generator_config, sample_seed
from coopmap.sim.labels import make_labels
from coopmap.sim.scene import sample_scene


def _stages(n: int) -> dict[str, list[float]]:
    cfg = load_generator_config()
    profile = cfg.profile()
    times: dict[str, list[float]] = {
        k: [] for k in ("scene", "scan", "cast", "labels", "write", "total")
    }
    out = Path(tempfile.mkdtemp(prefix="bench_gen_"))
    for i in range(n + cfg.scene.hall.layouts):  # the first samples warm the hall cache
        t0 = time.perf_counter()
        rng = np.random.default_rng(sample_seed(0, "train", i))
        layout = i % cfg.scene.hall.layouts
        scene = sample_scene(
            cfg.scene, rng, hall_seed=int(sample_seed(0, "train", layout, 1).generate_state(1)[0])
        )
        t1 = time.perf_counter()
        rc = scene.raycaster()
        points, ids = rc.scan(scene.sensor_pose(), profile, rng)
        t2 = time.perf_counter()
        t_cast = time.perf_counter()
        rc.scan(scene.sensor_pose(), profile, rng)  # the 10 ms goal: a scan on a built BVH
        t_cast = time.perf_counter() - t_cast
        t3 = time.perf_counter()
        labels = make_labels(scene, points, ids, cfg.geometry, cfg.min_cells)
        t4 = time.perf_counter()
        write_sample(
            out, f"{i:06d}", Sample(f"{i:06d}", points, labels.boxes, labels.seg, labels.instances)
        )
        t5 = time.perf_counter()
        if i >= cfg.scene.hall.layouts:
            for k, v in zip(
                ("scene", "scan", "cast", "labels", "write", "total"),
                (t1 - t0, t2 - t1, t_cast, t4 - t3, t5 - t4, (t5 - t0) - t_cast),
                strict=True,
            ):
                times[k].append(v)
    return times


def _end_to_end(n: int, workers: int) -> float:
    cfg = load_generator_config()
    with tempfile.TemporaryDirectory(prefix="bench_gen_") as d:
        t0 = time.perf_counter()
        generate_dataset(d, {"train": n}, 0, cfg, workers=workers)
        return n / (time.perf_counter() - t0)


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    console = Console()
    load = os.getloadavg()[0]
    times = _stages(max(n // 3, 10))
    table = Table(title=f"coopmap generate: stage times (median, 1 process; load avg {load:.1f})")
    table.add_column("stage")
    table.add_column("ms", justify="right")
    labels = {
        "scene": "sample scene (hall cached, assets, placement)",
        "scan": "scan: BVH build + 64k-ray cast + noise",
        "cast": "one 64k-ray XT-32 scan on a built BVH",
        "labels": "labels + full-footprint masks",
        "write": "write .bin + 2 PNG + .txt",
        "total": "one sample (no pool)",
    }
    for k, v in times.items():
        table.add_row(labels[k], f"{statistics.median(v) * 1e3:.1f}")
    console.print(table)

    table = Table(
        title=f"coopmap generate: end to end, {n} samples (load avg {os.getloadavg()[0]:.1f})"
    )
    table.add_column("workers", justify="right")
    table.add_column("samples / s", justify="right")
    table.add_column("10,593 samples in", justify="right")
    for workers in (1, 2):
        rate = _end_to_end(n, workers)
        table.add_row(str(workers), f"{rate:.1f}", f"{10593 / rate / 60:.1f} min")
    console.print(table)


if __name__ == "__main__":
    main()
