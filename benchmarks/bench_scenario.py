"""Benchmark of the scenario world: one 10 Hz tick vs the number of detection robots.

Target (issue 6): a 3-robot tick (ground truth + three XT-32 scans of 64,000 rays each,
cast with Embree against the hall and every other body) well under 100 ms. Also timed:
the scans with and without the oracle's footprint segmentation, the oracle source and the ground-truth
semantic map. Uses the paper1 scenario with its first 1, 2 or 3 robots.

    .venv/bin/python benchmarks/bench_scenario.py            # 20 ticks per case
    .venv/bin/python benchmarks/bench_scenario.py --quick    # 5 ticks per case
"""

from __future__ import annotations

import argparse
import os
import time

# One OpenBLAS thread, as `coopmap map` sets it: a multi-threaded BLAS and the ray
# caster's threads fight over the cores (rotated scans 2-3x slower).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.scenario import World, load_scenario_config, make_source


def bench(robots: int, ticks: int) -> dict[str, float]:
    """Median ms of each step over ``ticks`` ticks of paper1 with ``robots`` robots."""
    cfg = load_scenario_config("paper1")
    cfg = cfg.model_copy(update={"robots": cfg.robots[:robots]})
    world = World(cfg)
    oracle = make_source("oracle")
    times: dict[str, list[float]] = {}

    for k in range(ticks + 1):  # the first tick builds the meshes: not timed
        t = k * world.dt
        t0 = time.perf_counter()
        truth = world.truth(t)
        t1 = time.perf_counter()
        scans = [world.scan(truth, r, k, segmentation=False) for r in range(robots)]
        t2 = time.perf_counter()
        scans = [world.scan(truth, r, k) for r in range(robots)]
        t3 = time.perf_counter()
        for s in scans:
            oracle.detect(s)
        t4 = time.perf_counter()
        world.gt_semantic(truth)
        t5 = time.perf_counter()
        if k:
            times.setdefault("truth", []).append(1e3 * (t1 - t0))
            times.setdefault("scans (cnn source: no footprints)", []).append(1e3 * (t2 - t1))
            times.setdefault("scans + footprints (oracle source)", []).append(1e3 * (t3 - t2))
            times.setdefault("tick = truth + scans + footprints", []).append(
                1e3 * (t1 - t0 + t3 - t2)
            )
            times.setdefault("oracle detect (all robots)", []).append(1e3 * (t4 - t3))
            times.setdefault("ground-truth map", []).append(1e3 * (t5 - t4))
    return {k: float(np.median(v)) for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="5 ticks per case")
    args = parser.parse_args()
    ticks = 5 if args.quick else 20
    rows = {r: bench(r, ticks) for r in (1, 2, 3)}
    table = Table(
        title=f"scenario tick, paper1, median ms over {ticks} ticks ({os.cpu_count()} CPUs)"
    )
    table.add_column("step")
    for r in rows:
        table.add_column(f"{r} robot{'s' if r > 1 else ''}", justify="right")
    for key in rows[1]:
        table.add_row(key, *(f"{rows[r][key]:.1f}" for r in rows))
    Console().print(table)
    key = "tick = truth + scans + footprints"
    Console().print(f"3-robot tick {rows[3][key]:.1f} ms (target: well under 100 ms)")


if __name__ == "__main__":
    main()
