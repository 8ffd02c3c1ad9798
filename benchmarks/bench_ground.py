"""Floor and tilt estimation (``coopmap.ground.estimate_floor``): accuracy, time, real scans,
and the detector's mAP with the estimated floor against the true one.

Scans: the randomised simulator (``configs/sim/randomised.yaml``: sensor height 0.3-2.0 m,
roll/pitch +-5 deg, three LiDAR ring patterns; the true mount is the scene's) generated
in-process, or, with ``--source lifted`` (or when that preset is missing), default
simulated scans lifted and tilted to random mounts in the same ranges. ``--data DIR`` reads
a generated split instead (``calib/NNNNNN.txt`` gives the true mount; none = 0.5 m level).

Goals (issue 13): the estimate within 3 cm and 0.5 deg (tilt: the angle between the true
and the estimated floor normal) on 95 % of scans; <= 5 ms per 64k-point scan on one
core; ground="auto" loses <= 0.03 mAP@0.5 against the true floor (``--map N`` scans, with
the floor returns kept, ``floor_clearance`` 0, and dropped, 0.02 m).

Run: ``.venv/bin/python benchmarks/bench_ground.py [--num 200] [--map 60]``. Times depend
on the load: the script prints ``os.getloadavg()`` beside them.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from collections.abc import Iterator
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.ground import FloorPose, estimate_floor, rotation

HEIGHT_TOL, TILT_TOL_DEG = 0.03, 0.5


def _random_pose(rng: np.random.Generator) -> FloorPose:
    roll, pitch = np.radians(rng.uniform(-5, 5, 2))
    return FloorPose(float(rng.uniform(0.3, 2.0)), float(roll), float(pitch))


def _mount(level: np.ndarray, pose: FloorPose) -> np.ndarray:
    """A level scan (floor at z = -0.5 m) as a sensor with ``pose`` over the floor sees it."""
    out = level.copy()
    floor = level[:, :3].astype(np.float64) + np.array([0.0, 0.0, 0.5])
    out[:, :3] = (floor - np.array([0.0, 0.0, pose.height])) @ rotation(pose.roll, pose.pitch)
    return out


def scans(
    source: str, num: int, seed: int, data: Path | None
) -> Iterator[tuple[str, np.ndarray, FloorPose, object]]:
    """(name, sensor-frame points, true floor pose, ground-truth boxes or None)."""
    if data is not None:
        from coopmap.dataset import DatasetSplit

        split = DatasetSplit(data)
        for k in range(min(num, len(split))):
            s = split[k]
            floor = s.floor if s.floor is not None else FloorPose(0.5)
            yield s.name, s.points, floor, s.boxes
        return
    from coopmap.config import preset_path
    from coopmap.sim.generate import load_generator_config, make_sample

    if source == "randomised":
        try:
            cfg = load_generator_config(preset_path("randomised", "sim"))
        except Exception:  # the preset is not there yet
            source = "lifted"
    if source == "randomised":
        for k in range(num):
            r = make_sample(cfg, seed, "test", k, nthreads=1)
            yield r.name, r.points, r.scene.floor_pose(), r.labels.boxes
        return
    cfg = load_generator_config()
    rng = np.random.default_rng(seed)
    for k in range(num):
        r = make_sample(cfg, seed, "test", k, nthreads=1)
        pose = _random_pose(rng)
        yield r.name, _mount(r.points, pose), pose, None


def tilt_error_deg(est: FloorPose, true: FloorPose) -> float:
    """Angle between the two floor normals in the sensor frame, degrees."""
    ez = np.array([0.0, 0.0, 1.0])
    a = rotation(est.roll, est.pitch).T @ ez
    b = rotation(true.roll, true.pitch).T @ ez
    return math.degrees(math.acos(min(1.0, float(a @ b))))


def time_64k(points: np.ndarray, repeats: int = 30) -> tuple[float, float]:
    """Median (wall, CPU) ms of estimate_floor on the scan resampled to 65,536 points.

    The CPU time (``time.process_time``, this process, one thread) is the one to compare
    with the budget on a shared machine: the wall time also counts waiting for a core."""
    rng = np.random.default_rng(0)
    pts = points[rng.choice(len(points), 65_536, replace=len(points) < 65_536)]
    estimate_floor(pts)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        estimate_floor(pts)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1000 * statistics.median(wall), 1000 * statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num", type=int, default=200, help="scans for the accuracy table")
    ap.add_argument("--source", choices=("randomised", "lifted"), default="randomised")
    ap.add_argument("--data", type=Path, default=None, help="a generated split instead")
    ap.add_argument("--seed", type=int, default=13)
    ap.add_argument("--map", type=int, default=0, help="scans for the mAP comparison (0: skip)")
    ap.add_argument("--weights", type=Path, default=None, help="for --map (default: shipped)")
    args = ap.parse_args()
    console = Console()

    dh, dt, ms, n_pts, fails, methods = [], [], [], [], 0, {"plane": 0, "support": 0}
    kept: list[tuple[np.ndarray, FloorPose, object]] = []
    for _name, pts, true, boxes in scans(args.source, args.num, args.seed, args.data):
        t0 = time.perf_counter()
        est = estimate_floor(pts)
        ms.append(1000 * (time.perf_counter() - t0))
        n_pts.append(len(pts))
        if len(kept) < max(args.map, 1):
            kept.append((pts, true, boxes))
        if not est.ok:
            fails += 1
            dh.append(math.inf)
            dt.append(math.inf)
            continue
        methods[est.method] += 1
        dh.append(abs(est.height - true.height))
        dt.append(tilt_error_deg(est.pose(), true))
    dh_a, dt_a = np.array(dh), np.array(dt)
    good = (dh_a <= HEIGHT_TOL) & (dt_a <= TILT_TOL_DEG)
    finite = np.isfinite(dh_a)
    src = f"split {args.data}" if args.data else f"{args.source} simulator"
    table = Table(title=f"floor estimate on {len(dh)} scans ({src}, seed {args.seed})")
    for col in ("metric", "value", "goal"):
        table.add_column(col, justify="left" if col == "metric" else "right")
    table.add_row("within 3 cm and 0.5 deg", f"{100 * good.mean():.1f} %", ">= 95 %")
    table.add_row("no floor found", str(fails), "")
    table.add_row("method plane / support", f"{methods['plane']} / {methods['support']}", "")
    for q in (50, 95, 100):
        table.add_row(
            f"height error p{q}",
            f"{100 * float(np.percentile(dh_a[finite], q)):.2f} cm" if finite.any() else "-",
            "3 cm" if q == 95 else "",
        )
        table.add_row(
            f"tilt error p{q}",
            f"{float(np.percentile(dt_a[finite], q)):.3f} deg" if finite.any() else "-",
            "0.5 deg" if q == 95 else "",
        )
    table.add_row(
        "time per scan, median (p95)",
        f"{statistics.median(ms):.2f} ({float(np.percentile(ms, 95)):.2f}) ms",
        f"{int(np.median(n_pts))} points",
    )
    wall, cpu = time_64k(kept[0][0])
    table.add_row("time on a 64k-point scan, median wall", f"{wall:.2f} ms", "")
    table.add_row("  the same, CPU time of this process", f"{cpu:.2f} ms", "<= 5 ms")
    table.add_row("load average (1 min)", f"{os.getloadavg()[0]:.1f}", f"{os.cpu_count()} cores")
    console.print(table)

    _real_scans(console)
    if args.map > 0:
        _map_comparison(console, kept[: args.map], args.weights)


def _real_scans(console: Console) -> None:
    from coopmap.io import read_points
    from coopmap.paths import real_scan

    table = Table(title="packaged real scans")
    for col in ("scan", "points", "ok", "method", "height m", "roll deg", "pitch deg", "inliers"):
        table.add_column(col, justify="left" if col in ("scan", "method") else "right")
    for name in ("xt32_office.pcd", "vlp16_office.pcd"):
        pts = read_points(real_scan(name))
        e = estimate_floor(pts)
        table.add_row(
            name,
            str(len(pts)),
            "yes" if e.ok else f"no: {e.reason}",
            e.method,
            f"{e.height:.3f}",
            f"{math.degrees(e.roll):+.2f}",
            f"{math.degrees(e.pitch):+.2f}",
            f"{e.inliers} ({100 * e.inlier_ratio:.1f} %)",
        )
    console.print(table)


def _map_comparison(
    console: Console, samples: list[tuple[np.ndarray, FloorPose, object]], weights: Path | None
) -> None:
    from coopmap.boxes import Boxes
    from coopmap.detect import Detector
    from coopmap.metrics.detection import DetectionAccumulator

    samples = [s for s in samples if isinstance(s[2], Boxes)]
    if not samples:
        console.print("mAP comparison skipped: the scans have no labels (--source lifted)")
        return
    table = Table(title=f"mAP@0.5 (paper protocol) on {len(samples)} labelled scans")
    for col in ("floor", "floor_clearance", "mAP@0.5", "loss"):
        table.add_column(col, justify="left" if col == "floor" else "right")
    for clearance in (0.0, 0.02):
        det = Detector(weights, backend="onnx", keep_bev=False, floor_clearance=clearance)
        accs = {"true floor": DetectionAccumulator(), "auto": DetectionAccumulator()}
        for pts, true, boxes in samples:
            assert isinstance(boxes, Boxes)
            accs["true floor"].add(det(pts, floor=true).boxes, boxes)
            accs["auto"].add(det(pts).boxes, boxes)
        res = {k: a.result().map("paper", (0.5,)) for k, a in accs.items()}
        for k, v in res.items():
            loss = res["true floor"] - v
            table.add_row(
                k,
                f"{clearance:g} m",
                f"{v:.4f}",
                f"{loss:+.4f} (goal <= 0.03)" if k == "auto" else "",
            )
    console.print(table)


if __name__ == "__main__":
    main()
