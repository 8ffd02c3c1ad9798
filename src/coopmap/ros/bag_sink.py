"""The live system's topics of a scenario run, recorded into a rosbag2 (the demo's MCAP).

:class:`BagSink` has two sides, as the live graph has:

* the detector nodes' side, :meth:`BagSink.record`: per scan, the messages of its
  :class:`~coopmap.messages.Passage` (``/<robot>/points`` every ``points_every`` ticks,
  ``/<robot>/pose``, ``/<robot>/detections``, ``/<robot>/segmentation``,
  ``/<robot>/markers``) and ``/tf`` map -> ``<robot>/sensor``;
* the map builder node's side, as an observer of the run
  (:class:`~coopmap.scenario.observers.RunObserver`): after every tick in which the run's
  builder stepped (every ``map_every``-th such tick), ``/map``, ``/map_semantic``,
  ``/map_instance`` and ``/tracks`` of the very builder the run scores.

Needs the ROS 2 wheels (rclpy serialisation) for the messages of the path; ``/tf`` is
written through the rosbags type store (the wheels have no tf2_msgs).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from coopmap.geometry import Pose2D

if TYPE_CHECKING:
    from coopmap.messages import Passage
    from coopmap.ros.bag import BagWriter
    from coopmap.scenario.observers import TickEvent
    from coopmap.scenario.run import ScenarioResult
    from coopmap.scenario.world import World

__all__ = ["BagSink", "tf_message"]


class BagSink:
    """Writes a run's topics into ``writer`` (see the module docstring).

    Args:
        writer: an open :class:`coopmap.ros.bag.BagWriter` (the caller closes it).
        world: the scenario's world (sensor heights, ``dt``).
        map_every: builder cycles between the map messages.
        points_every: ticks between the clouds (~1 MB per scan; the rest has every tick).
    """

    def __init__(
        self, writer: BagWriter, world: World, map_every: int = 1, points_every: int = 1
    ) -> None:
        self.writer, self.map_every, self.points_every = writer, map_every, points_every
        self.dt = world.dt
        self.heights = {r.name: r.sensor_height for r in world.config.robots}
        self.cycles = 0

    def record(self, robot: str, pose: Pose2D, passage: Passage) -> None:
        """One scan's messages (the detector node's side) and its ``/tf``."""
        from coopmap.messages import stamp_to_sec
        from coopmap.ros.convert import boxes_to_markers, pose2d_to_pose_stamped

        bag, cloud = self.writer, passage.cloud
        stamp, frame_id = stamp_to_sec(cloud.header.stamp), cloud.header.frame_id
        if round(stamp / self.dt) % self.points_every == 0:
            bag.write(f"/{robot}/points", cloud, stamp)
        bag.write(f"/{robot}/pose", pose2d_to_pose_stamped(pose, stamp), stamp)
        bag.write(f"/{robot}/detections", passage.detections, stamp)
        bag.write(f"/{robot}/segmentation", passage.segmentation, stamp)
        markers = boxes_to_markers(passage.detection.boxes, stamp, frame_id)
        bag.write(f"/{robot}/markers", markers, stamp)
        data = tf_message(stamp, frame_id, pose, self.heights.get(robot, 0.0))
        bag.write_raw("/tf", "tf2_msgs/msg/TFMessage", round(stamp * 1e9), data)

    def on_tick(self, event: TickEvent) -> None:
        """The map builder node's topics after a tick in which the builder stepped."""
        from coopmap.mapping import instances_to_boxes

        if not event.steps:
            return
        if self.cycles % self.map_every == 0:
            b, smap = event.builder, event.builder.static_map
            self.writer.write_map(
                event.steps[-1],
                occupancy=b.render("occupancy"),
                resolution=smap.resolution,
                origin=(smap.origin[0], smap.origin[1]),
                semantic_rgb=b.render("semantic"),
                instance_rgb=b.render("instance"),
                tracks=instances_to_boxes(list(b.instances)),
            )
        self.cycles += 1

    def on_finish(self, result: ScenarioResult) -> None:
        """Nothing to add: the caller closes the writer."""


def tf_message(stamp: float, child: str, pose: Pose2D, height: float) -> bytes:
    """CDR of a tf2_msgs/TFMessage map -> ``child`` (the sensor ``height`` m over the
    floor), through the rosbags type store, so Foxglove places each robot's clouds."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_KILTED)
    t = ts.types
    sec = math.floor(stamp)
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((stamp - sec) * 1e9)),
        frame_id="map",
    )
    transform = t["geometry_msgs/msg/Transform"](
        translation=t["geometry_msgs/msg/Vector3"](x=pose.x, y=pose.y, z=height),
        rotation=t["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(pose.yaw / 2), w=math.cos(pose.yaw / 2)
        ),
    )
    msg = t["tf2_msgs/msg/TFMessage"](
        transforms=[t["geometry_msgs/msg/TransformStamped"](header, child, transform)]
    )
    return bytes(ts.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))
