"""Benchmark of the central map builder: one 10 Hz cycle vs robots and objects.

Targets (issues 6 and 11): <= 1 ms per cycle for 3 robots and 15 objects (the paper's Table 4:
1.5 ms), <= 20 ms for 32 robots and 500 objects. The tracking cycle
(``MapBuilder.step``) and the rendering of the map (``render`` of the three modes) are
timed separately. Frames are made beforehand from ground truth with noise (
``coopmap.mapping.synthetic``), so only the builder is timed.

    .venv/bin/python benchmarks/bench_mapping.py            # full table
    .venv/bin/python benchmarks/bench_mapping.py --quick    # fewer cycles
    .venv/bin/python benchmarks/bench_mapping.py --goals    # the two goal cases only
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.boxes import Boxes
from coopmap.classes import CLASSES
from coopmap.geometry import Pose2D
from coopmap.mapping import MapBuilder, StaticMap
from coopmap.mapping.synthetic import synthetic_frame

CASES = ((1, 15), (3, 15), (3, 50), (8, 50), (8, 150), (16, 250), (32, 250), (32, 500))


def make_world(
    robots: int, objects: int, seed: int = 0
) -> tuple[float, Boxes, np.ndarray, list[Pose2D]]:
    """A square hall holding ``objects`` (about one per 4 m^2), a third of them moving."""
    rng = np.random.default_rng(seed)
    side = max(10.0, math.sqrt(objects * 4.0))
    cls = rng.choice([c.id for c in CLASSES if c.id != 9], objects)
    dims = np.array([CLASSES[c].dims for c in cls])
    params = np.column_stack(
        [
            rng.uniform(0, side, (objects, 2)),
            dims[:, 2] / 2,
            dims[:, 0],
            dims[:, 1],
            dims[:, 2],
            rng.uniform(-np.pi, np.pi, objects),
        ]
    )
    vel = np.zeros((objects, 2))
    moving = rng.random(objects) < 1 / 3
    vel[moving] = rng.normal(0, 0.4, (int(moving.sum()), 2))
    world = Boxes(cls, params, ids=np.arange(1, objects + 1), frame="map")
    poses = []
    for _ in range(robots):  # (the same draws, in the same order, as before)
        x, y = rng.uniform(0, side, 2)
        poses.append(Pose2D(float(x), float(y), float(rng.uniform(-np.pi, np.pi))))
    return side, world, vel, poses


def run_case(robots: int, objects: int, cycles: int) -> dict[str, float]:
    side, world, vel, poses = make_world(robots, objects)
    rng = np.random.default_rng(1)
    frames = []
    for k in range(cycles):
        t = 0.1 * k
        params = world.params.copy()
        params[:, :2] = (params[:, :2] + vel * t) % side
        w = world.with_(params=params)
        frames.append(
            [
                synthetic_frame(
                    f"r{i}", t + 0.003 * i / robots, p, w, rng=rng, sigma_xy=0.05, sigma_yaw=0.05
                )
                for i, p in enumerate(poses)
            ]
        )
    builder = MapBuilder(StaticMap.empty(side + 2, side + 2, origin=(-1.0, -1.0)))
    step_s, cpu_s, render_s = [], [], []
    for k, fs in enumerate(frames):
        for f in fs:
            builder.submit(f)
        t0, c0 = time.perf_counter(), time.process_time()
        builder.step(0.1 * k + 0.05)
        step_s.append(time.perf_counter() - t0)
        cpu_s.append(time.process_time() - c0)
        if k >= cycles // 2:  # warm tracks: render a few cycles
            t0 = time.perf_counter()
            for mode in ("instance", "semantic", "occupancy"):
                builder.render(mode)  # type: ignore[arg-type]
            render_s.append(time.perf_counter() - t0)
            builder._labels = None
    warm = np.array(step_s[cycles // 4 :]) * 1000
    cpu = np.array(cpu_s[cycles // 4 :]) * 1000
    return {
        "cpu": float(np.median(cpu)),
        "detections": float(np.mean([sum(len(f.detections) for f in fs) for fs in frames])),
        "instances": float(len(builder.instances)),
        "median": float(np.median(warm)),
        "p95": float(np.percentile(warm, 95)),
        "min": float(warm.min()),
        "render": float(np.median(render_s) * 1000),
        "map_cells": float(np.prod(builder.static_map.shape)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 cycles per case instead of 60")
    ap.add_argument(
        "--goals", action="store_true", help="only the two goal cases (3 x 15, 32 x 500)"
    )
    args = ap.parse_args()
    cycles = 20 if args.quick else 60
    table = Table(
        title=f"MapBuilder: one cycle (step) vs robots and objects, {cycles} cycles per case"
    )
    cols = (
        "robots",
        "objects",
        "dets/cycle",
        "instances",
        "step CPU ms",
        "step wall ms",
        "wall p95",
        "render ms",
        "map cells",
    )
    for col in cols:
        table.add_column(col, justify="right")
    console = Console()
    targets = {(3, 15): 1.0, (32, 500): 20.0}
    for robots, objects in ((3, 15), (32, 500)) if args.goals else CASES:
        r = run_case(robots, objects, cycles)
        target = targets.get((robots, objects))
        ok = (
            ""
            if target is None
            else (f" [green]<= {target:g}[/]" if r["cpu"] <= target else f" [red]> {target:g}[/]")
        )
        table.add_row(
            str(robots),
            str(objects),
            f"{r['detections']:.0f}",
            f"{r['instances']:.0f}",
            f"{r['cpu']:.2f}{ok}",
            f"{r['median']:.2f}",
            f"{r['p95']:.2f}",
            f"{r['render']:.1f}",
            f"{r['map_cells']:.0f}",
        )
    console.print(table)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    console.print(
        f"medians over the warm cycles; step CPU = process time of MapBuilder.step; render = the three "
        f"modes, repainted; load average {load:.1f} on {os.cpu_count()} CPUs"
    )


if __name__ == "__main__":
    main()
