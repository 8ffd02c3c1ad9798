"""Live rosbag2 nodes: record topics into a bag, play a bag back (rosbags + rclpy).

* :class:`BagRecorder` subscribes topics (serialized, no decoding) and writes what it
  receives, stamped with the receive time (the node's clock), like ``ros2 bag record``;
  its QoS matches the publishers (reliable / transient local only if all of them are).
* :class:`BagPlayer` publishes a bag's CDR bytes with the original timing (``rate``),
  optionally with /clock, with the QoS of each message type (qos.py).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rclpy.node import Node

from coopmap.errors import BagError
from coopmap.ros.bag import Storage, _RawWriter, _rclpy_class, bag_info, read_bag

__all__ = ["BagPlayer", "BagRecorder", "play", "record"]


def _qos_for(msgtype: str) -> Any:
    from coopmap.ros import qos

    if msgtype == "sensor_msgs/msg/PointCloud2":
        return qos.SENSOR
    if msgtype == "nav_msgs/msg/OccupancyGrid":
        return qos.LATCHED
    return qos.RELIABLE


class BagRecorder(Node):
    """Node that records topics into a bag (serialized messages, receive-time stamps).

    Args:
        path: the output bag directory.
        topics: topic names to record; None records every topic that appears (discovery
            is re-checked once a second).
        storage: "mcap" or "sqlite3".
    """

    def __init__(
        self,
        path: str | Path,
        topics: Sequence[str] | None = None,
        storage: Storage = "mcap",
        overwrite: bool = False,
    ) -> None:
        super().__init__("bag_recorder")
        self.writer = _RawWriter(path, storage, overwrite)
        self.wanted = (
            None if topics is None else {t if t.startswith("/") else f"/{t}" for t in topics}
        )
        self._subs: dict[str, Any] = {}
        self._discover()
        self.create_timer(1.0, self._discover)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or (self.wanted is not None and topic not in self.wanted):
                continue
            if self.wanted is None and topic in ("/rosout", "/parameter_events"):
                continue
            msgtype = types[0]
            self._subs[topic] = self.create_subscription(
                _rclpy_class(msgtype),
                topic,
                self._make_callback(topic, msgtype),
                self._subscriber_qos(topic),
                raw=True,
            )
            self.get_logger().info(f"recording {topic} ({msgtype})")

    def _subscriber_qos(self, topic: str) -> Any:
        """Match the publishers: reliable / transient local only if every publisher is."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        infos = self.get_publishers_info_by_topic(topic)
        reliable = bool(infos) and all(
            i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
        )
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
        )
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _make_callback(self, topic: str, msgtype: str) -> Any:
        def callback(data: bytes) -> None:
            self.writer.write_raw(topic, msgtype, self.get_clock().now().nanoseconds, data)

        return callback

    def destroy_node(self) -> None:
        self.writer.close()
        super().destroy_node()


class BagPlayer(Node):
    """Node that publishes a bag with its original timing.

    Args:
        path: the bag directory.
        rate: playback speed factor (2.0 = twice as fast).
        topics: topics to play (None: all).
        clock: also publish /clock with the bag time (for ``use_sim_time`` nodes).
        start_delay: wall seconds to wait before the first message (lets subscribers
            discover the publishers).
        wait_for: topics that must have a subscriber before playing starts (waits at
            most ``wait_timeout`` s).
    """

    def __init__(
        self,
        path: str | Path,
        rate: float = 1.0,
        topics: Sequence[str] | None = None,
        clock: bool = False,
        start_delay: float = 1.0,
        wait_for: Sequence[str] = (),
        wait_timeout: float = 30.0,
    ) -> None:
        super().__init__("bag_player")
        self.wait_for, self.wait_timeout = list(wait_for), float(wait_timeout)
        if not rate > 0:
            raise BagError(f"playback rate must be > 0, got {rate}")
        self.path, self.rate, self.start_delay = Path(path), float(rate), float(start_delay)
        info = bag_info(self.path)
        self.topics = [t for t in info["topics"] if topics is None or t in topics]
        self._pubs = {
            t: self.create_publisher(
                _rclpy_class(info["topics"][t]["type"]), t, _qos_for(info["topics"][t]["type"])
            )
            for t in self.topics
            if t != "/clock" or not clock
        }
        self._clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock

            from coopmap.ros import qos

            self._clock_pub = self.create_publisher(Clock, "/clock", qos.CLOCK)
        self.published = 0

    def play(self, should_stop: Any = lambda: False) -> int:
        """Publish every message at its time (blocking); returns the count published."""
        from rclpy.serialization import serialize_message
        from rosgraph_msgs.msg import Clock

        from coopmap.ros.convert import sec_to_stamp

        t_end = time.monotonic() + self.wait_timeout
        while time.monotonic() < t_end and not all(
            self.count_subscribers(t) for t in self.wait_for
        ):
            time.sleep(0.05)
        time.sleep(self.start_delay)
        t_wall0, t_bag0 = time.monotonic(), None
        for m in read_bag(self.path, self.topics):
            if should_stop():
                break
            t_bag0 = m.timestamp if t_bag0 is None else t_bag0
            delay = t_wall0 + (m.timestamp - t_bag0) * 1e-9 / self.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if self._clock_pub is not None:
                self._clock_pub.publish(
                    serialize_message(Clock(clock=sec_to_stamp(m.timestamp * 1e-9)))
                )
            pub = self._pubs.get(m.topic)
            if pub is not None:
                pub.publish(m.data)
                self.published += 1
        return self.published


def record(
    path: str | Path,
    topics: Sequence[str] | None,
    duration: float | None,
    storage: Storage,
    overwrite: bool,
) -> int:
    """Record until Ctrl-C / SIGTERM or ``duration`` s; returns the message count."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = BagRecorder(path, topics, storage, overwrite)
    t_end = None if duration is None else time.monotonic() + duration
    try:
        while rclpy.ok() and (t_end is None or time.monotonic() < t_end):
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        count = node.writer.count
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return count


def play(
    path: str | Path,
    rate: float,
    topics: Sequence[str] | None,
    clock: bool,
    loop: bool = False,
    delay: float = 1.0,
    wait_for: Sequence[str] = (),
) -> int:
    """Play a bag until its end (or forever with ``loop``); returns the count published."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = BagPlayer(path, rate, topics, clock, delay, wait_for)
    try:
        while True:
            node.play(should_stop=lambda: not rclpy.ok())
            if not loop or not rclpy.ok():
                break
        time.sleep(0.5)  # let the last reliable messages go out
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        count = node.published
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return count
