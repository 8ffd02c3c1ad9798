"""The paper's Table 4 on this machine: per-stage times of the ROS pipeline, side by side.

A simulated XT-32 scan (coopmap.sim ray caster: a 20 x 20 m hall with walls and eight
objects in front of the sensor, ~64k points) goes through exactly what the nodes run:

* PointCloud2 msg -> array: ``coopmap.io.pointcloud2_to_array`` on the rclpy message the
  detector node's callback gets (plus, as an extra row, rclpy's CDR deserialisation that
  happens before the callback);
* points filtering, BEV building, prediction (network + decoding): the stages of
  ``coopmap.detect.Detector`` (``timings``);
* data aggregation: one ``MapBuilder.step`` of the map-builder node with three robots'
  frames (decoded from their PoseArray + Image messages, as the node does).

Medians (and means) over ``--repeats`` runs, one process, ``--threads`` torch threads.
The model's weights do not change its speed: the shipped model is used if present,
else an untrained network of ``--preset``.

    .venv/bin/python benchmarks/bench_pipeline.py                   # fast preset
    .venv/bin/python benchmarks/bench_pipeline.py --preset paper    # the paper's network
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from rich.console import Console
from rich.table import Table

PAPER = {  # Table 4, seconds (the authors' GPU machine)
    "PointCloud2 msg -> array": 0.1485,
    "points filtering": 0.0009,
    "BEV building": 0.0090,
    "prediction": 0.0406,
    "data aggregation": 0.0015,
}


def hall_scan() -> tuple[np.ndarray, object]:
    """(N, 4) float32 XT-32 scan from (0, 0, 0.5) m of a walled hall, and the object boxes."""
    import trimesh

    from coopmap.boxes import Boxes
    from coopmap.classes import CLASSES
    from coopmap.sim.lidar import RayCaster, lidar_profile

    caster = RayCaster()

    def add_box(
        extents: tuple[float, float, float],
        centre: tuple[float, float, float],
        yaw: float,
        iid: int,
    ) -> None:
        mesh = trimesh.creation.box(extents=extents)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(yaw, [0, 0, 1]))
        mesh.apply_translation(centre)
        caster.add_mesh(mesh.vertices, mesh.faces, iid)

    add_box((20.0, 20.0, 0.1), (0.0, 0.0, -0.05), 0.0, -1)  # floor
    for cx, cy, ex, ey in (
        (10, 0, 0.2, 20),
        (-10, 0, 0.2, 20),
        (0, 10, 20, 0.2),
        (0, -10, 20, 0.2),
    ):
        add_box((ex, ey, 3.0), (cx, cy, 1.5), 0.0, -1)  # walls
    rng = np.random.default_rng(0)
    cls = np.array([0, 3, 6, 7, 9, 4, 5, 8])
    params = []
    for k, c in enumerate(cls):
        w, length, h = CLASSES[c].dims
        x, y, yaw = 1.5 + 1.1 * k, rng.uniform(-4, 4), rng.uniform(-np.pi, np.pi)
        add_box((length, w, h), (x, y, h / 2), yaw, k)
        params.append([x, y, h / 2, w, length, h, yaw])
    pose = np.eye(4)
    pose[2, 3] = 0.5
    points, _ = caster.scan(pose, lidar_profile("xt32"), rng)
    boxes = Boxes(cls, np.array(params), frame="map")
    return points, boxes


def timed(fn: Callable[[], object], repeats: int) -> tuple[list[float], object]:
    out = fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--preset", default="fast", help="model preset when no shipped model (fast | paper)"
    )
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()

    import torch
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2

    from coopmap.detect import Detector
    from coopmap.geometry import Pose2D
    from coopmap.io.pointcloud2 import array_to_pointcloud2, pointcloud2_to_array
    from coopmap.mapping import MapBuilder, StaticMap
    from coopmap.mapping.synthetic import synthetic_frame
    from coopmap.model import build_model, default_weights_path
    from coopmap.ros.convert import class_map_to_image, detections_to_pose_array
    from coopmap.ros.mapper_node import frame_from_messages

    torch.set_num_threads(args.threads)
    points, objects = hall_scan()
    cdr = serialize_message(array_to_pointcloud2(points, "r1/sensor", 1.0))
    rows: dict[str, list[float]] = {}

    rows["(CDR -> rclpy PointCloud2)"], msg = timed(
        lambda: deserialize_message(cdr, PointCloud2), args.repeats
    )
    rows["PointCloud2 msg -> array"], cloud = timed(lambda: pointcloud2_to_array(msg), args.repeats)

    weights = default_weights_path()
    if weights.is_file():
        detector, model_name = Detector(weights, keep_bev=False), f"shipped {weights.name}"
    else:
        detector = Detector.from_model(build_model(args.preset).eval(), keep_bev=False)
        model_name = f"untrained '{args.preset}' preset"
    detections = [detector(np.array(cloud)) for _ in range(args.repeats + 1)][1:]
    rows["points filtering"] = [d.timings["filter"] for d in detections]
    rows["BEV building"] = [d.timings["bev"] for d in detections]
    rows["prediction"] = [d.timings["network"] + d.timings["decode"] for d in detections]
    det = detections[-1]
    rows["(encode PoseArray + Image)"], _ = timed(
        lambda: (
            detections_to_pose_array(Pose2D(), det.boxes, 1.0, "s"),
            class_map_to_image(det.class_map, 1.0, "s"),
        ),
        args.repeats,
    )

    # aggregation: three robots (the paper's scenario 1 poses) see the objects, 10 Hz
    robots = {"r1": Pose2D(0, 0, 0), "r2": Pose2D(3, -5, 2.094), "r3": Pose2D(9, 3, 3.665)}
    builder = MapBuilder(StaticMap.empty(20.0, 20.0, origin=(-10.0, -10.0)))
    step_times = []
    for k in range(args.repeats + 5):
        t = 1.0 + 0.1 * k
        for name, pose in robots.items():
            f = synthetic_frame(name, t, pose, objects)
            det_msg = detections_to_pose_array(f.pose, f.detections, t, f"{name}/sensor")
            seg_msg = class_map_to_image(f.class_map, t, f"{name}/sensor")
            builder.submit(frame_from_messages(name, det_msg, seg_msg))
        t0 = time.perf_counter()
        builder.step(t)
        step_times.append(time.perf_counter() - t0)
    rows["data aggregation"] = step_times[5:]

    table = Table(
        title=f"Table 4 on this machine: {len(points):,}-point XT-32 scan, {model_name}, {args.threads} threads"
    )
    for col in ("stage", "paper (s)", "ours median (s)", "ours mean (s)"):
        table.add_column(col, justify="left" if col == "stage" else "right")
    order = [
        "(CDR -> rclpy PointCloud2)",
        "PointCloud2 msg -> array",
        "points filtering",
        "BEV building",
        "prediction",
        "(encode PoseArray + Image)",
        "data aggregation",
    ]
    for name in order:
        paper = PAPER.get(name)
        table.add_row(
            name,
            "-" if paper is None else f"{paper:.4f}",
            f"{statistics.median(rows[name]):.5f}",
            f"{statistics.mean(rows[name]):.5f}",
        )
    Console().print(table)
    print(
        f"{len(builder.instances)} instances in the table; rows in parentheses are extra steps the paper did not time"
    )


if __name__ == "__main__":
    main()
