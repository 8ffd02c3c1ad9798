"""Procedural asset speed and size: ``coopmap.sim.assets.make_asset`` per class and variant.

Median build time over 50 instances (one thread), mean face count and the generated
(w, l, h) ranges against the catalogue's. The dataset generator builds about 30 assets
per sample at >= 10 samples/s on 2 cores, so an asset should take well under 5 ms.
Run: ``.venv/bin/python benchmarks/bench_assets.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.classes import CLASSES
from coopmap.sim.assets import make_asset, make_clutter, make_hall, variants

REPEATS = 50


def _time(fn, repeats: int = REPEATS) -> tuple[float, list]:  # type: ignore[no-untyped-def]
    out, ts = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out.append(fn())
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts) * 1e3, out


def main() -> None:
    rng = np.random.default_rng(0)
    table = Table(title="coopmap.sim.assets build speed (median of 50)")
    table.add_column("asset", no_wrap=True)
    for col in ("ms", "faces", "w (m)", "l (m)", "h (m)", "catalogue h"):
        table.add_column(col, justify="right")
    all_ms = []
    for info in CLASSES:
        for v in variants(info.id):
            ms, assets = _time(lambda c=info.id, v=v: make_asset(c, rng, v))
            all_ms.append(ms)
            d = np.array([a.dims for a in assets])
            faces = np.mean([len(a.mesh.faces) for a in assets])
            rng_str = [f"{d[:, k].min():.2f}-{d[:, k].max():.2f}" for k in range(3)]
            table.add_row(
                f"{info.name}/{v}",
                f"{ms:.2f}",
                f"{faces:.0f}",
                *rng_str,
                f"{info.dims_min[2]:.2f}-{info.dims_max[2]:.2f}",
            )
    ms, clutter = _time(lambda: make_clutter(rng))
    table.add_row(
        "clutter",
        f"{ms:.2f}",
        f"{np.mean([len(a.mesh.faces) for a in clutter]):.0f}",
        "",
        "",
        "",
        "",
    )
    ms, halls = _time(lambda: make_hall(rng), repeats=10)
    faces = np.mean([sum(len(a.mesh.faces) for a in h) for h in halls])
    table.add_row("hall 40 x 30 m", f"{ms:.2f}", f"{faces:.0f}", "", "", "", "")
    console = Console(width=110)
    console.print(table)
    console.print(
        f"mean over variants: {np.mean(all_ms):.2f} ms; 30 assets ~ {30 * np.mean(all_ms):.1f} ms"
    )


if __name__ == "__main__":
    main()
