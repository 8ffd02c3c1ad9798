"""The central map-builder node: every robot's detections in, one semantic map out.

Subscribes, per robot named in the ``robots`` parameter, ``/<robot>/detections``
(geometry_msgs/PoseArray, the paper's encoding) and ``/<robot>/segmentation``
(sensor_msgs/Image mono8), pairs the two by stamp (approximate time, ``slop`` s), and
submits each pair to :class:`coopmap.mapping.MapBuilder` as a ``RobotFrame``. A timer at
``rate`` Hz (wall clock, so the map keeps coming while robots are silent) steps the
builder to the node's clock (the simulated one under ``use_sim_time``) held back to the
oldest latest stamp of the robots still reporting (:meth:`MapperNode.watermark`: every
frame of one stamp is fused in the same step, in stamp order, so the map does not depend
on the order in which messages arrive; a stale robot does not hold the others back),
one builder step per frame stamp, and publishes, stamped with the time it stepped to:

==================  ================================  ===================================
``/map``            nav_msgs/OccupancyGrid            transient local, depth 1 (latched)
``/map_semantic``   sensor_msgs/Image rgb8            class colours over the static map
``/map_instance``   sensor_msgs/Image rgb8            instance colours over the static map
``/tracks``         visualization_msgs/MarkerArray    the instance table, ids as text
``/robot_status``   std_msgs/String                   JSON {robot: status} (stale robots)
``/map_builder/     std_msgs/String                   JSON counts of what was dropped and
diagnostics``                                         why, frames in, builder statistics
==================  ================================  ===================================

Map images are rows along the map's y (row 0 = the smallest y), like the OccupancyGrid.

Parameters: ``robots`` (names), ``slop`` (0.05 s), ``rate`` (10 Hz), ``static_map``
(map_server yaml; "" = an empty free map of ``map_size`` m at ``map_origin``), ``map_size``
([20, 20] m), ``map_origin`` ([0, 0] m, its cell (0, 0) corner),
``mapping`` (preset name or YAML path of the MappingConfig), ``segmentation_size``
([rows, cols] of the class maps; [0, 0] = take them as they come), ``bev_region``
([min_x, max_x, min_y, max_y] m of the sensor's BEV region), ``max_wait`` (0.5 s: how
long the builder waits for a robot's frames before it steps without them),
``robot_class`` (9, rbkairos), ``robot_dims`` ([w, l] m) and ``robot_sensor_offset`` (0.3 m:
the LiDAR ahead of the base centre; the robots' footprints are painted on their bases) of
the detection robots.

Decoding a pair is the core's :func:`coopmap.messages.frame_from_messages` (the demo's
message path runs it too). Scheduling (pairing, per-robot order, watermark, stale robots)
is the core's :class:`coopmap.mapping.cycle.CyclePolicy`, the same object the scenario
run and the demo use. No single message stops the node: every callback and the cycle catch what goes
wrong, log it rate-limited (once per kind per ``limits.warn_period`` s, with the topic
and the reason) and count it; a malformed message (no robot pose, a bad class id, a
class map of the wrong size, 0 x 0 or larger than ``limits.max_image_side``, a wrong
encoding) is skipped, absurd boxes (NaN, zero or kilometre sizes) are dropped by the
builder. The counts are published on ``/map_builder/diagnostics``.
"""

from __future__ import annotations

import json
import time
from typing import Any

from geometry_msgs.msg import PoseArray
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from coopmap.bev.geometry import BEVGeometry
from coopmap.classes import (
    DETECTION_ROBOT_DIMS,
    DETECTION_ROBOT_ID,
    DETECTION_ROBOT_SENSOR_OFFSET,
)
from coopmap.errors import CoopmapError
from coopmap.mapping.cycle import CyclePolicy
from coopmap.mapping.guard import RateLimitedWarner
from coopmap.messages import frame_from_messages
from coopmap.ros import qos
from coopmap.ros.convert import (
    occupancy_to_grid,
    rgb_to_image,
    sec_to_stamp,
    stamp_to_sec,
    tracks_to_markers,
)

__all__ = ["MapperNode", "frame_from_messages"]


class MapperNode(Node):
    """The map-builder node (see the module docstring for topics and parameters)."""

    def __init__(
        self, builder: Any = None, context: Any = None, **parameter_overrides: Any
    ) -> None:
        from rclpy.clock import Clock, ClockType
        from rclpy.parameter import Parameter

        overrides = [Parameter(k, value=v) for k, v in parameter_overrides.items()]
        super().__init__("map_builder", context=context, parameter_overrides=overrides)
        robots = [str(r) for r in self._list_param("robots", ["robot1"])]
        slop = float(self.declare_parameter("slop", 0.05).value)
        rate = float(self.declare_parameter("rate", 10.0).value)
        static_map = str(self.declare_parameter("static_map", "").value)
        map_size = [float(v) for v in self._list_param("map_size", [20.0, 20.0])]
        map_origin = [float(v) for v in self._list_param("map_origin", [0.0, 0.0])]
        mapping = str(self.declare_parameter("mapping", "default").value)
        seg_size = [int(v) for v in self._list_param("segmentation_size", [0, 0])]
        region = [float(v) for v in self._list_param("bev_region", [0.0, 10.0, -5.0, 5.0])]
        self.frame_id = str(self.declare_parameter("frame_id", "map").value)
        self.log_every = int(self.declare_parameter("log_every", 100).value)
        self.max_wait = float(self.declare_parameter("max_wait", 0.5).value)
        self.robot_class = int(self.declare_parameter("robot_class", DETECTION_ROBOT_ID).value)
        dims = [float(v) for v in self._list_param("robot_dims", list(DETECTION_ROBOT_DIMS))]
        self.robot_dims = (dims[0], dims[1])
        self.sensor_offset = float(
            self.declare_parameter("robot_sensor_offset", DETECTION_ROBOT_SENSOR_OFFSET).value
        )
        if not robots or len(set(robots)) != len(robots):
            raise CoopmapError(f"parameter robots must name distinct robots, got {robots}")
        if rate <= 0:
            raise CoopmapError(f"parameter rate must be > 0 Hz, got {rate}")

        self.region = BEVGeometry(
            min_x=region[0], max_x=region[1], min_y=region[2], max_y=region[3]
        )
        self.seg_shape = (seg_size[0], seg_size[1]) if min(seg_size) > 0 else None
        self.builder = builder or _build_map_builder(static_map, map_size, map_origin, mapping)
        self.stale_after = float(self.builder.config.stale_after)
        limits = self.builder.config.limits
        self.max_image_side = int(limits.max_image_side)
        self.warner = RateLimitedWarner(limits.warn_period, self.get_logger().warning)
        self.builder.warner = self.warner  # the builder's warnings go to the node's log
        self.builder.tracks.warner = self.warner
        self.dropped: dict[str, int] = {}
        ccfg = self.builder.config.cycle.model_copy(
            update={"slop": slop, "max_wait": self.max_wait}
        )
        self.policy = CyclePolicy(robots, ccfg)
        self.frames_in = self.policy.frames_in
        self.cycles = 0
        self._cycle_time = 0.0
        self._status: dict[str, str] = {}

        for r in robots:
            self.create_subscription(
                PoseArray, f"/{r}/detections", self._callback(r, "detections"), qos.RELIABLE
            )
            self.create_subscription(
                Image, f"/{r}/segmentation", self._callback(r, "segmentation"), qos.RELIABLE
            )
        self.pub_map = self.create_publisher(OccupancyGrid, "/map", qos.LATCHED)
        self.pub_semantic = self.create_publisher(Image, "/map_semantic", qos.RELIABLE)
        self.pub_instance = self.create_publisher(Image, "/map_instance", qos.RELIABLE)
        self.pub_tracks = self.create_publisher(MarkerArray, "/tracks", qos.RELIABLE)
        self.pub_status = self.create_publisher(String, "/robot_status", qos.RELIABLE)
        self.pub_diag = self.create_publisher(String, "/map_builder/diagnostics", qos.RELIABLE)
        self.create_timer(1.0 / rate, self.cycle, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"map builder for {robots} at {rate:g} Hz, slop {slop:g} s")

    def _list_param(self, name: str, default: list[Any]) -> list[Any]:
        return list(self.declare_parameter(name, default).value or [])

    # input ----------------------------------------------------------------------------
    def _drop(self, kind: str, topic: str, reason: str) -> None:
        """Count one dropped message (or cycle) and log it rate-limited."""
        self.dropped[kind] = self.dropped.get(kind, 0) + 1
        self.warner.warn(kind, f"map builder: dropped {topic}: {reason}")

    def _callback(self, robot: str, kind: str) -> Any:
        topic = f"/{robot}/{kind}"

        def callback(msg: Any) -> None:
            try:
                pair = self.policy.pair(robot, kind, stamp_to_sec(msg.header.stamp), msg)
                if pair is not None:
                    self.submit(robot, pair["detections"], pair["segmentation"])
            except Exception as err:  # one message never stops the node
                self._drop(f"{topic} error", topic, f"{type(err).__name__}: {err}")

        return callback

    def submit(self, robot: str, detections: Any, segmentation: Any) -> None:
        """Decode a paired PoseArray + Image (:func:`coopmap.messages.frame_from_messages`)
        and hand it to the builder (or count and log why not)."""
        step = "frame"
        try:
            frame = frame_from_messages(
                robot, detections, segmentation, self.region, self.seg_shape,
                self.max_image_side, self.robot_class, self.robot_dims, self.sensor_offset,
            )  # fmt: skip
            if not self.builder.submit(frame):
                self.dropped[f"/{robot} late"] = self.dropped.get(f"/{robot} late", 0) + 1
                return
        except CoopmapError as err:
            step = getattr(err, "part", "") or step
            topic = f"/{robot}/{'detections' if step == 'detections' else 'segmentation'}"
            self._drop(f"{robot} {step}", topic, f"bad {step}: {err}")
            return
        self.policy.received(robot, frame.stamp)

    # output ---------------------------------------------------------------------------
    def watermark(self, now: float) -> float:
        """The time the builder may step to (:meth:`CyclePolicy.watermark`)."""
        return self.policy.watermark(now)

    def cycle(self) -> None:
        """One 10 Hz cycle: step the builder, publish map, images, tracks, status (an
        error is logged, counted and the node goes on)."""
        try:
            self._cycle()
        except Exception as err:  # one bad cycle never stops the node
            self._drop("cycle error", "a cycle", f"{type(err).__name__}: {err}")

    def _cycle(self) -> None:
        from coopmap.mapping.instances import instances_to_boxes

        t0 = time.perf_counter()
        now = stamp_to_sec(self.get_clock().now().to_msg())
        # one builder step per frame stamp, in order: the map does not depend on how many
        # stamps a (late) timer tick catches up on
        for t in self.policy.steps(now):
            if t > self.builder.now:
                self.builder.step(t)
        stamp = sec_to_stamp(max(self.builder.now, 0.0))
        t_step = time.perf_counter() - t0
        smap = self.builder.static_map
        origin = (smap.origin[0], smap.origin[1])
        self.pub_map.publish(
            occupancy_to_grid(
                self.builder.render("occupancy"), smap.resolution, origin, stamp, self.frame_id
            )
        )
        self.pub_semantic.publish(
            rgb_to_image(self.builder.render("semantic"), stamp, self.frame_id)
        )
        self.pub_instance.publish(
            rgb_to_image(self.builder.render("instance"), stamp, self.frame_id)
        )
        instances = list(self.builder.instances)
        self.pub_tracks.publish(
            tracks_to_markers(instances_to_boxes(instances), stamp, self.frame_id)
        )
        self._publish_status(now)
        self.cycles += 1
        self._cycle_time += t_step
        if self.log_every > 0 and self.cycles % self.log_every == 0:
            self.get_logger().info(
                f"{self.cycles} cycles, {len(instances)} instances, frames {self.frames_in}; "
                f"aggregation mean {self._cycle_time / self.log_every:.4f} s"
            )
            self._cycle_time = 0.0

    def diagnostics(self) -> dict[str, Any]:
        """What the node dropped and why, frames in per robot, the builder's counts."""
        return {
            "dropped": dict(sorted(self.dropped.items())),
            "frames_in": dict(self.frames_in),
            "late": dict(self.policy.late),
            "builder": {k: int(v) for k, v in sorted(self.builder.stats.items())},
            "warnings": dict(sorted(self.warner.counts.items())),
        }

    def _publish_status(self, now: float) -> None:
        status = {str(k): str(v) for k, v in self.builder.robot_status(now).items()}
        for robot, state in status.items():
            if self._status.get(robot) == state:
                continue
            if state == "stale":  # (rclpy wants one severity per call site)
                self.get_logger().warning(
                    f"robot {robot} is stale: no frame for {self.stale_after:g} s"
                )
            else:
                self.get_logger().info(f"robot {robot} is {state}")
        self._status = status
        self.pub_status.publish(String(data=json.dumps(status, sort_keys=True)))
        self.pub_diag.publish(String(data=json.dumps(self.diagnostics(), sort_keys=True)))


def _build_map_builder(
    static_map: str, map_size: list[float], map_origin: list[float], mapping: str
) -> Any:
    from coopmap.mapping.builder import MapBuilder
    from coopmap.mapping.config import load_mapping_config
    from coopmap.mapping.static_map import StaticMap

    smap = (
        StaticMap.from_yaml(static_map)
        if static_map
        else StaticMap.empty(map_size[0], map_size[1], origin=(map_origin[0], map_origin[1]))
    )
    return MapBuilder(smap, load_mapping_config(mapping))


def main(args: list[str] | None = None) -> None:
    """Run the map-builder node until Ctrl-C (``--ros-args -p robots:="[r1, r2]" ...``)."""
    from coopmap.ros import spin_node

    spin_node(MapperNode, args)


if __name__ == "__main__":
    import sys

    main(sys.argv)
