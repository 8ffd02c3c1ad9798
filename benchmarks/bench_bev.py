"""BEV encoder speed: ``coopmap.bev.encode`` against a lexsort + unique reference.

Median of 30 runs, one thread, on the real 64k-point XT-32 scan (../shared/data/real) or,
if it is absent, on a simulated-like random cloud of the same size. The paper's Table 4
spends 9.0 ms on this step. Run: ``.venv/bin/python benchmarks/bench_bev.py``.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")  # NumPy's ufuncs are single-threaded anyway

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.bev import BEVGeometry, encode
from coopmap.bev.encode import DENSITY_LOG_BASE
from coopmap.errors import CoopmapError
from coopmap.io import read_points
from coopmap.paths import shared_dir

REPEATS = 30


def encode_lexsort(
    points: np.ndarray, geometry: BEVGeometry, ground_relative: bool = False
) -> np.ndarray:
    """The straightforward encoder: sort by (cell, -z) with lexsort, first of each cell by unique."""
    g = geometry
    pts = np.asarray(points, dtype=np.float32)
    ok = np.isfinite(pts[:, :4]).all(axis=1)
    pts = pts[ok]
    if ground_relative:
        xy = (
            (pts[:, 0] >= g.min_x)
            & (pts[:, 0] < g.max_x)
            & (pts[:, 1] >= g.min_y)
            & (pts[:, 1] < g.max_y)
        )
        if xy.any():
            low = float(pts[xy, 2].min())
            g = g.model_copy(update={"min_z": low, "max_z": low + g.z_range})
    x, y, z = pts[:, 0].astype(np.float64), pts[:, 1].astype(np.float64), pts[:, 2]
    keep = (
        (x >= g.min_x)
        & (x < g.max_x)
        & (y >= g.min_y)
        & (y < g.max_y)
        & (z >= g.min_z)
        & (z <= g.max_z)
    )
    pts, x, y = pts[keep], x[keep], y[keep]
    row = np.minimum(((x - g.min_x) / g.res_x).astype(np.int64), g.rows - 1)
    col = np.minimum(((y - g.min_y) / g.res_y).astype(np.int64), g.cols - 1)
    height = ((pts[:, 2].astype(np.float64) - g.min_z) / g.z_range).astype(np.float32)
    order = np.lexsort((-pts[:, 3], -height, col, row))
    cells, first, counts = np.unique(
        (row * g.cols + col)[order], return_index=True, return_counts=True
    )
    top = order[first]
    out = np.zeros((3, g.rows * g.cols), dtype=np.float32)
    out[0, cells] = pts[top, 3]
    out[1, cells] = height[top]
    out[2, cells] = np.minimum(1.0, np.log(counts + 1) / np.log(DENSITY_LOG_BASE))
    return out.reshape(3, g.rows, g.cols)


def paired_median_ms(fns: list[Callable[[], object]], repeats: int = REPEATS) -> list[float]:
    """Median time of each function, the functions interleaved so that load hits them alike."""
    for fn in fns:
        fn()  # warm up
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return [1e3 * statistics.median(t) for t in times]


def load_scan() -> tuple[str, np.ndarray]:
    try:
        path = shared_dir() / "data" / "real" / "xt32_office.pcd"
        return path.name, read_points(path)
    except CoopmapError:
        rng = np.random.default_rng(0)
        pts = rng.uniform([-15, -15, -0.5, 0], [15, 15, 2.5, 1], size=(64000, 4)).astype(np.float32)
        return "random 64k", pts


def main() -> None:
    name, pts = load_scan()
    table = Table(
        title=f"BEV encode, {name} ({len(pts):,} points), median of {REPEATS}, one thread"
    )
    columns = ("grid", "ground", "ours ms", "lexsort ms", "speedup", "same")
    for col in columns:
        table.add_column(col, justify="right")
    for preset, geom in (
        ("608x608", BEVGeometry()),
        ("320x320", BEVGeometry(rows=320, cols=320)),
    ):
        for ground in (False, True):
            ours, ref = paired_median_ms(
                [
                    lambda g=geom, gr=ground: encode(pts, g, gr),
                    lambda g=geom, gr=ground: encode_lexsort(pts, g, gr),
                ]
            )
            same = np.array_equal(encode(pts, geom, ground), encode_lexsort(pts, geom, ground))
            row = (f"{ours:.3f}", f"{ref:.3f}", f"{ref / ours:.1f}x", str(same))
            table.add_row(preset, str(ground), *row)
    Console().print(table)


if __name__ == "__main__":
    main()
