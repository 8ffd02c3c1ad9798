"""PointCloud2 -> (N, 4) float32 for a 64k-point XT-32-like cloud: rclpy and rosbags messages.

Layouts: packed ``x y z intensity`` float32 (16 bytes, the zero-copy path) and the Hesai
driver's padded one (``x y z`` float32, 4 bytes padding, ``intensity`` float32, ``ring``
uint16, ``timestamp`` float64: 32 bytes per point), little- and big-endian. Median of 30,
one thread. The paper's Table 4 spends 148.5 ms on this step; the goal is < 1 ms.
Run: ``.venv/bin/python benchmarks/bench_pointcloud2.py``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.io import array_to_pointcloud2, pointcloud2_to_array

REPEATS = 30
N = 64_000


def median_ms(fn: Callable[[], object], repeats: int = REPEATS) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def clouds() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    xyzi = rng.uniform(-20, 20, size=(N, 4)).astype(np.float32)
    hesai = np.dtype(
        {
            "names": ["x", "y", "z", "intensity", "ring", "timestamp"],
            "formats": ["<f4", "<f4", "<f4", "<f4", "<u2", "<f8"],
            "offsets": [0, 4, 8, 16, 20, 24],
            "itemsize": 32,
        }
    )
    padded = np.zeros(N, dtype=hesai)
    for i, name in enumerate(("x", "y", "z", "intensity")):
        padded[name] = xyzi[:, i]
    return {
        "packed xyzi (16 B)": xyzi,
        "Hesai padded (32 B)": padded,
        "Hesai padded, big-endian": padded.astype(hesai.newbyteorder(">")),
    }


def main() -> None:
    table = Table(title=f"PointCloud2 -> (N, 4) float32, {N:,} points, median of {REPEATS}")
    for col in ("layout", "message", "ms", "zero-copy"):
        table.add_column(col, justify="right")
    for layout, cloud in clouds().items():
        for kind in ("rclpy", "rosbags"):
            try:
                msg = array_to_pointcloud2(cloud, "lidar", 0.0, msg_type=kind)  # type: ignore[arg-type]
            except ImportError:
                table.add_row(layout, kind, "n/a (no ROS 2 wheels)", "")
                continue
            ms = median_ms(lambda m=msg: pointcloud2_to_array(m))
            arr = pointcloud2_to_array(msg)
            shared = np.shares_memory(arr, np.frombuffer(msg.data, np.uint8))
            table.add_row(layout, kind, f"{ms:.3f}", str(shared))
    Console().print(table)


if __name__ == "__main__":
    main()
