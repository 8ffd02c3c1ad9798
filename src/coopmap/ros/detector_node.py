"""The per-robot detector node: PointCloud2 + pose in, the paper's detections out.

One node per robot, started in the robot's namespace (``/<robot>``). Topics, relative to
the namespace:

========================  ==============================  ================================
``points`` (sub)          sensor_msgs/PointCloud2         best effort, keep last 1
``pose`` (sub)            geometry_msgs/PoseStamped       the sensor's planar pose in map
``detections`` (pub)      geometry_msgs/PoseArray         paper encoding (convert.py)
``segmentation`` (pub)    sensor_msgs/Image mono8         the class map, h x w
``markers`` (pub)         visualization_msgs/MarkerArray  the boxes, in the cloud's frame
========================  ==============================  ================================

Each cloud is paired with the pose whose stamp is closest (within ``pose_slop`` s), run
through :class:`coopmap.detect.Detector`, and answered with the three outputs carrying
the cloud's stamp and frame id.

``source: oracle`` is the design for judging the map builder without a network: the
scenario player (which, like Gazebo for the authors, knows the ground truth) publishes
each robot's oracle detections on ``oracle/detections`` and ``oracle/segmentation`` in
the same encodings, and the detector node forwards them — so the node graph, the topics
the map builder sees and the markers are the same in both modes, and only the source of
the boxes changes.

Parameters: ``source`` (cnn | oracle), ``weights`` (checkpoint path; "" = the shipped
model), ``preset`` (model preset of an untrained network when ``weights`` is "random";
tests and benchmarks only), ``score_threshold`` (0.3), ``ground`` (auto | fixed | lowest:
see :class:`coopmap.detect.DetectorConfig`; ``auto`` fits the floor per cloud and smooths
it over the stream), ``sensor_height`` (m, for ``fixed`` and the ``auto`` fallback; 0 =
0.5 m), ``tilt_deg`` ([roll, pitch] for the same, degrees), ``floor_smoothing`` (0.8: the
weight of the past in the floor's exponential smoothing; jumps over 0.15 m or 2 degrees
restart it), ``ground_relative`` (former switch: true = ``ground: lowest``), ``backend``
(torch | onnx: onnxruntime on the CPU, the checkpoint exported at start; an ``.onnx``
``weights`` file always runs on it), ``device`` (cpu, torch), ``threads`` (CPU threads of
the network: 1; 0 = torch's default, 2 for onnxruntime; the node sets torch's global
count), ``seg_min_area`` (0.08 m^2: smaller pieces of one class leave the published
segmentation; 0 = the head's argmax), ``obstacle_height`` (0.15 m: background cells with
returns this high above the floor are published as 255, obstacle), ``pose_slop`` (0.05 s), ``sensor_offset`` ([x, y, yaw] of the LiDAR on the robot
when ``pose`` is the base_link's pose; [0, 0, 0]: ``pose`` is the sensor's),
``log_every`` (frames between timing logs). Boxes and markers are in the levelled frame
(the floor at z = -0.5 m under the sensor, x/y the sensor's projected onto the floor).

Malformed input (a cloud without x/y/z, an empty or all-NaN cloud, a bad pose) is logged
once per kind and skipped; NaN points in an otherwise good cloud are dropped (real
organised clouds contain them), logged once.
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from coopmap.detect import OBSTACLE_HEIGHT, SCORE_THRESHOLD, SEG_MIN_AREA
from coopmap.errors import CoopmapError
from coopmap.geometry import Pose2D
from coopmap.messages import (
    MessageError,
    cloud_to_points,
    encode_detection,
    image_to_class_map,
    pose_array_to_detections,
)
from coopmap.ros import qos
from coopmap.ros.convert import WarnOnce, boxes_to_markers, pose_stamped_to_pose2d, stamp_to_sec
from coopmap.ros.sync import StampSync

if TYPE_CHECKING:
    from coopmap.detect import DetectorConfig

__all__ = ["DetectorNode", "StageTimer", "build_detector", "detector_config_from_parameters"]


class StageTimer:
    """Running means of per-stage times (s) over the frames since the last report."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = defaultdict(float)
        self.frames = 0

    def add(self, timings: dict[str, float]) -> None:
        for k, v in timings.items():
            self.sums[k] += float(v)
        self.frames += 1

    def report(self) -> str:
        """'stage mean ...' over the frames since the last report, then reset."""
        n = max(self.frames, 1)
        text = ", ".join(f"{k} {v / n:.4f}" for k, v in self.sums.items())
        self.sums.clear()
        self.frames = 0
        return f"mean s over {n} frames: {text}"


def build_detector(config: DetectorConfig, preset: str = "fast") -> Any:
    """The :class:`coopmap.detect.Detector` a node runs.

    ``config.weights`` None loads the shipped model, ``Path("random")`` an untrained
    network of ``preset`` (for tests and timing only), anything else a checkpoint path.
    """
    from coopmap.detect import Detector

    if config.weights is not None and str(config.weights) == "random":
        from coopmap.model import build_model

        return Detector.from_model(
            build_model(preset).eval(), config=config.model_copy(update={"weights": None})
        )
    return Detector(config=config)


def detector_config_from_parameters(params: dict[str, Any]) -> DetectorConfig:
    """The node's parameters (``weights``, ``score_threshold``, ``ground``, ...) as a config.

    Raises:
        ConfigError: a parameter is out of range.
    """
    import math

    from pydantic import ValidationError

    from coopmap.detect import DetectorConfig
    from coopmap.errors import ConfigError

    ground = str(params.get("ground", "auto"))
    if params.get("ground_relative"):
        ground = "lowest"
    tilt = [float(v) for v in params.get("tilt_deg") or [0.0, 0.0]]
    height = float(params.get("sensor_height") or 0.0)
    threads = int(params.get("threads") or 0)
    try:
        return DetectorConfig(
            weights=Path(str(params["weights"])) if params.get("weights") else None,
            backend=str(params.get("backend", "torch")),  # type: ignore[arg-type]
            device=str(params.get("device", "cpu")),
            score_threshold=float(params.get("score_threshold", SCORE_THRESHOLD)),
            ground=ground,  # type: ignore[arg-type]
            sensor_height=height if height > 0 else None,
            tilt=None if tilt == [0.0, 0.0] else (math.radians(tilt[0]), math.radians(tilt[1])),
            threads=threads or None,
            floor_smoothing=float(params.get("floor_smoothing", 0.8)),
            seg_min_area=float(params.get("seg_min_area", SEG_MIN_AREA)),
            obstacle_height=float(params.get("obstacle_height", OBSTACLE_HEIGHT)),
            keep_bev=False,
        )
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        raise ConfigError(
            f"detector parameter {'.'.join(str(p) for p in first['loc'])}: {first['msg']}"
        ) from None


class DetectorNode(Node):
    """Detector node of one robot (see the module docstring for topics and parameters)."""

    def __init__(
        self, namespace: str = "", detector: Any = None, **parameter_overrides: Any
    ) -> None:
        from rclpy.parameter import Parameter

        overrides = [Parameter(k, value=v) for k, v in parameter_overrides.items()]
        super().__init__("detector", namespace=namespace, parameter_overrides=overrides)
        self.source = str(self.declare_parameter("source", "cnn").value)
        weights = str(self.declare_parameter("weights", "").value)
        preset = str(self.declare_parameter("preset", "fast").value)
        det_params: dict[str, Any] = {
            "weights": weights,
            "score_threshold": float(
                self.declare_parameter("score_threshold", SCORE_THRESHOLD).value
            ),
            "ground": str(self.declare_parameter("ground", "auto").value),
            "sensor_height": float(self.declare_parameter("sensor_height", 0.0).value),
            "tilt_deg": list(self.declare_parameter("tilt_deg", [0.0, 0.0]).value or []),
            "floor_smoothing": float(self.declare_parameter("floor_smoothing", 0.8).value),
            "ground_relative": bool(self.declare_parameter("ground_relative", False).value),
            "device": str(self.declare_parameter("device", "cpu").value),
            "backend": str(self.declare_parameter("backend", "torch").value),
            "seg_min_area": float(self.declare_parameter("seg_min_area", SEG_MIN_AREA).value),
            "obstacle_height": float(
                self.declare_parameter("obstacle_height", OBSTACLE_HEIGHT).value
            ),
        }
        pose_slop = float(self.declare_parameter("pose_slop", 0.05).value)
        threads = int(self.declare_parameter("threads", 1).value)
        det_params["threads"] = threads
        offset_value: list[Any] = list(
            self.declare_parameter("sensor_offset", [0.0, 0.0, 0.0]).value or []
        )
        offset = [float(v) for v in offset_value]
        self.sensor_offset = Pose2D(*offset) if offset != [0.0, 0.0, 0.0] else None
        self.log_every = int(self.declare_parameter("log_every", 50).value)
        if self.source not in ("cnn", "oracle"):
            raise CoopmapError(f"detector source must be 'cnn' or 'oracle', got {self.source!r}")

        self.problems = WarnOnce(self.get_logger().warning)
        self.timer = StageTimer()
        self.frames_out = 0
        self.pub_detections = self.create_publisher(PoseArray, "detections", qos.RELIABLE)
        self.pub_segmentation = self.create_publisher(Image, "segmentation", qos.RELIABLE)
        self.pub_markers = self.create_publisher(MarkerArray, "markers", qos.RELIABLE)

        if self.source == "cnn":
            if detector is None:
                if threads > 0:  # the node is an entry point: it sets torch's thread count
                    import torch

                    torch.set_num_threads(threads)
                detector = build_detector(detector_config_from_parameters(det_params), preset)
            self.detector = detector
            self.sync = StampSync(("cloud", "pose"), slop=pose_slop, queue_size=30)
            self.create_subscription(PointCloud2, "points", self._on_cloud, qos.SENSOR_LATEST)
            self.create_subscription(PoseStamped, "pose", self._on_pose, qos.RELIABLE)
        else:
            self.detector = None
            self.sync = StampSync(("detections", "segmentation"), slop=1e-6, queue_size=10)
            self.create_subscription(
                PoseArray, "oracle/detections", self._on_oracle_detections, qos.RELIABLE
            )
            self.create_subscription(
                Image, "oracle/segmentation", self._on_oracle_segmentation, qos.RELIABLE
            )
        self.get_logger().info(
            f"detector ({self.source}) ready in namespace '{self.get_namespace()}'"
        )

    # cnn ------------------------------------------------------------------------------
    def _on_pose(self, msg: PoseStamped) -> None:
        try:
            stamp, pose = pose_stamped_to_pose2d(msg)
        except CoopmapError as err:
            self.problems.warn("bad pose", f"skipping a pose: {err}")
            return
        if self.sensor_offset is not None:  # the topic gives base_link: move to the LiDAR
            pose = pose.compose(self.sensor_offset)
        self._maybe_process(self.sync.add("pose", stamp, pose))

    def _on_cloud(self, msg: PointCloud2) -> None:
        dropped = self.sync.dropped
        self._maybe_process(self.sync.add("cloud", stamp_to_sec(msg.header.stamp), msg))
        if self.sync.dropped > dropped:
            self.problems.warn(
                "no pose",
                f"dropping clouds that found no pose within {self.sync.slop:g} s on "
                f"{self.resolve_topic_name('pose')}",
            )

    def _maybe_process(self, pair: tuple[float, dict[Any, Any]] | None) -> None:
        if pair is not None:
            self.process(pair[1]["cloud"], pair[1]["pose"])

    def process(self, cloud: PointCloud2, pose: Pose2D) -> None:
        """Detect on one cloud and publish detections, segmentation and markers (the
        detector node's station of :mod:`coopmap.messages`' path)."""
        t0 = time.perf_counter()
        try:
            points, nonfinite = cloud_to_points(cloud)  # any driver's layout, intensity [0, 1]
        except MessageError as err:
            empty = err.part == "empty cloud"
            text = "an empty point cloud (no points)" if empty else f"a point cloud: {err}"
            self.problems.warn(err.part or "bad cloud", f"skipping {text}")
            return
        t_convert = time.perf_counter() - t0
        if nonfinite:
            self.problems.warn("nan points", f"dropping {nonfinite} non-finite points of a cloud")
        try:
            det = self.detector(points)
        except CoopmapError as err:
            self.problems.warn("detector", f"skipping a cloud the detector rejected: {err}")
            return
        t1 = time.perf_counter()
        self.last_floor = det.floor_report()
        if det.floor_source == "fallback" and det.floor_estimate is not None:
            self.problems.warn(
                "no floor",
                f"no floor found in a cloud ({det.floor_estimate.reason}): using the fixed "
                f"floor {det.floor.height:.2f} m below the sensor",
            )
        self._publish(cloud.header.stamp, cloud.header.frame_id, pose, det.boxes, det.segmentation)
        self.timer.add(
            {"pointcloud2_to_array": t_convert, **det.timings, "publish": time.perf_counter() - t1}
        )

    # oracle ---------------------------------------------------------------------------
    def _on_oracle_detections(self, msg: PoseArray) -> None:
        try:
            stamp, _pose, _boxes = pose_array_to_detections(msg)
        except CoopmapError as err:
            self.problems.warn("bad oracle detections", f"skipping oracle detections: {err}")
            return
        self._forward(self.sync.add("detections", stamp, msg))

    def _on_oracle_segmentation(self, msg: Image) -> None:
        self._forward(self.sync.add("segmentation", stamp_to_sec(msg.header.stamp), msg))

    def _forward(self, pair: tuple[float, dict[Any, Any]] | None) -> None:
        if pair is None:
            return
        t0 = time.perf_counter()
        det_msg, seg_msg = pair[1]["detections"], pair[1]["segmentation"]
        try:
            _stamp, pose, boxes = pose_array_to_detections(det_msg)
            class_map = image_to_class_map(seg_msg)
        except CoopmapError as err:
            self.problems.warn("bad oracle segmentation", f"skipping an oracle frame: {err}")
            return
        self._publish(
            det_msg.header.stamp, det_msg.header.frame_id, pose, boxes, class_map, det_msg
        )
        self.timer.add({"forward": time.perf_counter() - t0})

    # output ---------------------------------------------------------------------------
    def _publish(
        self,
        stamp: Any,
        frame_id: str,
        pose: Pose2D,
        boxes: Any,
        class_map: np.ndarray,
        det_msg: Any = None,
    ) -> None:
        det_out, seg_msg = encode_detection(pose, boxes, class_map, stamp, frame_id)
        self.pub_detections.publish(det_msg or det_out)
        self.pub_segmentation.publish(seg_msg)
        self.pub_markers.publish(boxes_to_markers(boxes, stamp, frame_id))
        self.frames_out += 1
        if self.log_every > 0 and self.frames_out % self.log_every == 0:
            floor = getattr(self, "last_floor", None)
            self.get_logger().info(
                f"{self.frames_out} frames; {self.timer.report()}"
                + (f"; floor {floor}" if floor else "")
            )


def main(args: list[str] | None = None) -> None:
    """Run one detector node until Ctrl-C (ROS arguments: ``--ros-args -r __ns:=/robot ...``)."""
    from coopmap.ros import spin_node

    spin_node(DetectorNode, args)


if __name__ == "__main__":
    import sys

    main(sys.argv)
