"""How often the detector's heading direction is right, per object and per robot view.

    python scripts/direction_by_view.py --scenario paper2 --every 5            # the CNN
    python scripts/direction_by_view.py --scenario paper2 --detector oracle    # a check

Runs a scenario's scans through a detection source (no map builder), matches each
detection one to one to a ground-truth body of its class (within ``--match-distance``)
and prints, per body and robot: the detections, the fraction whose direction is right
(|yaw error| < pi/2, the direction the map builder's votes decide), their mean
direction confidence (``Boxes.yaw_conf``) and the median bearing of the robot's sensor
in the body's own frame (0 deg: the robot stands in front of it, 180: behind it).
A direction that is right from one robot and wrong from another, whatever the
confidence, is a view-bound guess of the network, which no fusion of the votes can
correct; ``--csv`` writes every matched detection.
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from coopmap.classes import CLASS_NAMES, yaw_symmetric_mask
from coopmap.geometry import angle_diff, wrap_angles
from coopmap.mapping.metrics import match_same_class
from coopmap.scenario.sources import DetectionSource, make_source
from coopmap.scenario.world import World, load_scenario

_SYMMETRIC = yaw_symmetric_mask()


@dataclass(frozen=True)
class Sighting:
    """One detection matched to a ground-truth body (map frame)."""

    body: str
    cls: str
    robot: str
    stamp: float  # s
    yaw_err: float  # |detected - true yaw| in [0, pi], rad
    yaw_conf: float  # the detector's direction confidence in [0, 1]
    score: float
    bearing: float  # the sensor's bearing in the body's frame, rad in [-pi, pi)

    @property
    def right(self) -> bool:
        """The direction along the axis is right (|yaw error| < pi/2)."""
        return self.yaw_err < math.pi / 2


def sensor_bearing(body_xy: np.ndarray, body_yaw: np.ndarray, sensor_xy: np.ndarray) -> np.ndarray:
    """(N,) bearing of the sensor at ``sensor_xy`` (2,) seen from bodies at ``body_xy``
    (N, 2) facing ``body_yaw`` (N,) (map frame, m / rad): 0 in front, +-pi behind, rad."""
    d = sensor_xy[None, :] - body_xy
    return wrap_angles(np.arctan2(d[:, 1], d[:, 0]) - body_yaw)


def sightings(
    world: World,
    source: DetectionSource,
    every: int = 5,
    match_distance: float = 0.4,
    duration: float | None = None,
) -> list[Sighting]:
    """Every ``every``-th tick of ``world``: each robot's detections matched one to one to
    the bodies of their class within ``match_distance`` m (Hungarian, as the map's
    localisation score does; yaw-symmetric classes and the scanning robot left out)."""
    if every < 1:
        raise ValueError(f"every must be >= 1 tick, got {every!r}")
    if not match_distance > 0:
        raise ValueError(f"match_distance must be > 0 m, got {match_distance!r}")
    needs_seg = bool(getattr(source, "needs_segmentation", False))
    out: list[Sighting] = []
    for tick in world.ticks(duration=duration, segmentation=needs_seg):
        if tick.index % every:
            continue
        gt = tick.truth.objects
        for scan in tick.scans:
            boxes, _ = source.detect(scan)
            if not len(boxes.cls):
                continue
            det = boxes.transform(scan.pose, "map")
            sensor = np.array([scan.pose.x, scan.pose.y])
            bodies = np.flatnonzero(  # the scanning robot and yaw-symmetric classes left out
                (np.array(tick.truth.names) != scan.robot) & ~_SYMMETRIC[gt.cls]
            )
            rows, cols = match_same_class(det, gt[bodies], match_distance)
            rows = bodies[rows]
            err = angle_diff(det.params[cols, 6], gt.params[rows, 6])
            bearing = sensor_bearing(gt.params[rows, :2], gt.params[rows, 6], sensor)
            matched = zip(rows.tolist(), cols.tolist(), err.tolist(), bearing.tolist(), strict=True)
            for i, j, e, b in matched:
                name, cls = tick.truth.names[i], int(gt.cls[i])
                out.append(
                    Sighting(
                        name, CLASS_NAMES[cls], scan.robot, tick.stamp, e,
                        float(det.yaw_conf[j]), float(det.score[j]), b,
                    )
                )  # fmt: skip
    return out


@dataclass(frozen=True)
class ViewRow:
    """The sightings of one body from one robot."""

    body: str
    cls: str
    robot: str
    n: int
    right: float  # fraction with the direction right
    conf_right: float  # mean yaw_conf of those (nan if none)
    conf_wrong: float  # ... of the others (nan if none)
    bearing_deg: float  # median sensor bearing in the body's frame, deg


def summarise(rows: Iterable[Sighting]) -> list[ViewRow]:
    """One :class:`ViewRow` per (body, robot), in first-seen order."""
    groups: dict[tuple[str, str], list[Sighting]] = {}
    for s in rows:
        groups.setdefault((s.body, s.robot), []).append(s)
    out = []
    for (body, robot), g in groups.items():
        right = np.array([s.right for s in g])
        conf = np.array([s.yaw_conf for s in g])
        out.append(
            ViewRow(
                body, g[0].cls, robot, len(g), float(right.mean()),
                float(conf[right].mean()) if right.any() else math.nan,
                float(conf[~right].mean()) if (~right).any() else math.nan,
                float(np.degrees(np.median([s.bearing for s in g]))),
            )
        )  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper2", help="shipped scenario name or YAML")
    ap.add_argument("--detector", default="cnn", choices=["cnn", "oracle"])
    ap.add_argument("--weights", help="CNN checkpoint or ONNX file (default: shipped)")
    ap.add_argument("--every", type=int, default=5, help="use every N-th tick")
    ap.add_argument("--match-distance", type=float, default=0.4, help="m")
    ap.add_argument("--duration", type=float, help="simulated s (default: the scenario's)")
    ap.add_argument("--threads", type=int, default=1, help="CNN threads")
    ap.add_argument("--csv", type=Path, help="write every matched detection here")
    a = ap.parse_args(argv)
    kw = {"weights": a.weights, "threads": a.threads} if a.detector == "cnn" else {}
    source = make_source(a.detector, **kw)
    rows = sightings(load_scenario(a.scenario), source, a.every, a.match_distance, a.duration)
    table = Table(title=f"{a.scenario}, {a.detector}: direction right per body and robot view")
    for col in ("body", "class", "robot", "n", "right", "conf right/wrong", "bearing deg"):
        table.add_column(col)
    for r in summarise(rows):
        table.add_row(
            r.body, r.cls, r.robot, str(r.n), f"{r.right:.2f}",
            f"{r.conf_right:.2f} / {r.conf_wrong:.2f}", f"{r.bearing_deg:+.0f}",
        )  # fmt: skip
    Console().print(table)
    if a.csv is not None:
        with a.csv.open("w", newline="") as f:
            fields = list(Sighting.__dataclass_fields__)
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(asdict(s) for s in rows)
        print(f"wrote {a.csv} ({len(rows)} detections)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
