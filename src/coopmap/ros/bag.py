"""rosbag2 bags with the rosbags library: write, record, merge, play, read frames.

Bags are rosbag2 directories in sqlite3 or MCAP storage (metadata version 9; MCAP chunks
zstd-compressed), with the ROS 2 Kilted message definitions, so ``ros2 bag`` and Foxglove
Studio read them.
Messages are rclpy messages serialized to CDR by ``rclpy.serialization`` and written raw;
merging and playing copy the CDR bytes without decoding them. The live nodes that
record and play bags are in :mod:`coopmap.ros.bag_nodes`. Only :class:`BagWriter` and
:func:`read_robot_frames` need the ROS 2 wheels (for rclpy's serializer and messages).

* :class:`BagWriter` writes core outputs (clouds, detections, maps) into a bag with no ROS
  graph at all — the demo's "MCAP bag of every topic".
* :func:`merge_bags` combines bags into one, messages in time order.
* :func:`bag_scans` yields the point clouds of a bag's PointCloud2 topic as arrays
  (rosbags decoding, no ROS needed) for ``coopmap detect --bag``.
* :func:`read_robot_frames` turns the detections and segmentation of a bag into the map
  builder's :class:`~coopmap.mapping.RobotFrame` s (the paper's record -> merge -> replay
  workflow at the core level).
"""

from __future__ import annotations

import contextlib
import heapq
import shutil
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

from coopmap.errors import BagError

if TYPE_CHECKING:
    from coopmap.boxes import Boxes
    from coopmap.geometry import Pose2D

__all__ = [
    "BagMessage",
    "BagWriter",
    "bag_info",
    "bag_scans",
    "merge_bags",
    "msgtype_of",
    "read_bag",
    "read_robot_frames",
    "recognised_bag",
    "write_messages",
]

Storage = Literal["mcap", "sqlite3"]
_STORAGE = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_TYPESTORE = get_typestore(Stores.ROS2_KILTED)


@dataclass(frozen=True, slots=True)
class BagMessage:
    """One message of a bag: topic, type (``pkg/msg/Name``), timestamp (ns), CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


def msgtype_of(msg: Any) -> str:
    """``pkg/msg/Name`` of an rclpy message instance or class."""
    cls = msg if isinstance(msg, type) else type(msg)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def _storage(storage: str) -> StoragePlugin:
    if storage not in _STORAGE:
        raise BagError(f"unknown bag storage {storage!r}; expected one of {sorted(_STORAGE)}")
    return _STORAGE[storage]


def recognised_bag(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag2 directory and nothing else (safe to replace).

    True when it is a directory (not a link) whose ``metadata.yaml`` is rosbag2 metadata
    and whose every other entry is a storage file that metadata lists.
    """
    import yaml

    p = Path(path)
    if p.is_symlink() or not p.is_dir():
        return False
    try:
        meta = yaml.safe_load((p / "metadata.yaml").read_text()[:1_000_000])
        info = meta["rosbag2_bagfile_information"]
        listed = {Path(str(f)).name for f in info["relative_file_paths"]}
        entries = {e.name for e in p.iterdir()}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return False
    return entries <= listed | {"metadata.yaml"}


def _check_replaceable(path: Path, overwrite: bool) -> None:
    if not (path.exists() or path.is_symlink()):
        return
    if not overwrite:
        raise BagError(
            f"bag {path} exists already (pass overwrite=True / --overwrite to replace it)"
        )
    if not recognised_bag(path):
        raise BagError(
            f"refusing to overwrite {path}: it is not a rosbag2 bag written by coopmap or "
            "ros2 bag (a bag directory holds only metadata.yaml and its storage files); "
            "remove it yourself or choose another output"
        )


def _check_not_an_input(output: Path, inputs: Sequence[str | Path]) -> None:
    """Refuse an output that is an input, a folder above one, or inside one."""
    out = output.resolve()
    for src in inputs:
        s = Path(src).resolve()
        where = (
            "one of the inputs"
            if s == out
            else f"a folder above the input {src}"
            if out in s.parents
            else f"inside the input {src}"
            if s in out.parents
            else None
        )
        if where is not None:
            raise BagError(f"the output {output} is {where}; choose another --out")


class _RawWriter:
    """A rosbags Writer with one connection per (topic, type) made on first use.

    The bag is written into a temporary sibling (``.<name>.partial-XXXX/<name>``) and
    renamed into place by :meth:`close`, so an existing bag at ``path`` is replaced only
    by a complete one (``overwrite=True``, and only a :func:`recognised_bag`); after an
    error the partial bag is removed and ``path`` is untouched.
    """

    def __init__(self, path: str | Path, storage: str = "mcap", overwrite: bool = False) -> None:
        import tempfile

        self.path = Path(path)
        plugin = _storage(storage)
        _check_replaceable(self.path, overwrite)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp_dir = Path(
            tempfile.mkdtemp(prefix=f".{self.path.name}.partial-", dir=self.path.parent)
        )
        self._writer = Writer(self._tmp_dir / self.path.name, version=9, storage_plugin=plugin)
        if storage == "mcap":  # zstd chunks inside the .mcap, as ros2 bag's default
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            self._writer.open()
        except BaseException:
            shutil.rmtree(self._tmp_dir, ignore_errors=True)
            raise
        self._overwrite = overwrite
        self._connections: dict[str, Connection] = {}
        self.count = 0
        self._closed = False

    def write_raw(self, topic: str, msgtype: str, timestamp_ns: int, data: bytes) -> None:
        """Write CDR ``data`` of type ``msgtype`` on ``topic`` at ``timestamp_ns``."""
        conn = self._connections.get(topic)
        if conn is None:
            if msgtype not in _TYPESTORE.types:
                raise BagError(
                    f"message type {msgtype[:200]!r} of topic {topic[:200]} is not in the ROS 2 Kilted type store"
                )
            conn = self._writer.add_connection(topic, msgtype, typestore=_TYPESTORE)
            self._connections[topic] = conn
        elif conn.msgtype != msgtype:
            raise BagError(
                f"topic {topic} carries {conn.msgtype} already, cannot write a {msgtype[:200]}"
            )
        self._writer.write(conn, int(timestamp_ns), data)
        self.count += 1

    def close(self) -> None:
        """Finish the bag and move it to ``path`` (replacing the old bag there)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        except BaseException:
            shutil.rmtree(self._tmp_dir, ignore_errors=True)
            raise
        done = self._tmp_dir / self.path.name
        try:  # checked again: something may have appeared at path meanwhile
            _check_replaceable(self.path, self._overwrite)
        except BagError as err:
            raise BagError(f"{err}; the new bag is kept at {done}") from None
        if self.path.exists():
            self.path.rename(self._tmp_dir / ".replaced")
        done.rename(self.path)
        shutil.rmtree(self._tmp_dir, ignore_errors=True)

    def abort(self) -> None:
        """Drop the partial bag; ``path`` stays as it was."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._writer.close()
        shutil.rmtree(self._tmp_dir, ignore_errors=True)

    def __enter__(self) -> _RawWriter:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class BagWriter(_RawWriter):
    """Write rclpy messages and coopmap's core outputs into a bag, with no ROS graph.

    Topics are the nodes' (``/<robot>/points`` ...); stamps are float seconds (the bag
    timestamp is the message stamp). Use as a context manager::

        with BagWriter("out/run.mcap") as bag:
            bag.write_cloud("r1", t, points)
            bag.write_frame("r1", t, pose, boxes, class_map)
            bag.write_map(t, occupancy, resolution, origin, semantic_rgb, instance_rgb, tracks)
    """

    def write(self, topic: str, msg: Any, stamp: float) -> None:
        """Serialize an rclpy message and write it at ``stamp`` s."""
        from rclpy.serialization import serialize_message

        self.write_raw(topic, msgtype_of(msg), round(stamp * 1e9), serialize_message(msg))

    def write_clock(self, stamp: float) -> None:
        """/clock (rosgraph_msgs/Clock) at ``stamp`` s."""
        from rosgraph_msgs.msg import Clock

        from coopmap.ros.convert import sec_to_stamp

        self.write("/clock", Clock(clock=sec_to_stamp(stamp)), stamp)

    def write_cloud(
        self, robot: str, stamp: float, points: np.ndarray, frame_id: str | None = None
    ) -> None:
        """/<robot>/points: (N, 3|4) float32 points in the sensor frame, m."""
        from coopmap.io.pointcloud2 import array_to_pointcloud2

        self.write(
            f"/{robot}/points",
            array_to_pointcloud2(points, frame_id or f"{robot}/sensor", stamp),
            stamp,
        )

    def write_pose(self, robot: str, stamp: float, pose: Pose2D) -> None:
        """/<robot>/pose: the sensor's planar pose in the map frame."""
        from coopmap.ros.convert import pose2d_to_pose_stamped

        self.write(f"/{robot}/pose", pose2d_to_pose_stamped(pose, stamp, "map"), stamp)

    def write_frame(
        self,
        robot: str,
        stamp: float,
        pose: Pose2D,
        boxes: Boxes,
        class_map: np.ndarray,
        frame_id: str | None = None,
    ) -> None:
        """/<robot>/detections, /segmentation, /markers: one detector output."""
        from coopmap.ros.convert import (
            boxes_to_markers,
            class_map_to_image,
            detections_to_pose_array,
        )

        frame = frame_id or f"{robot}/sensor"
        self.write(
            f"/{robot}/detections", detections_to_pose_array(pose, boxes, stamp, frame), stamp
        )
        self.write(f"/{robot}/segmentation", class_map_to_image(class_map, stamp, frame), stamp)
        self.write(f"/{robot}/markers", boxes_to_markers(boxes, stamp, frame), stamp)

    def write_map(
        self,
        stamp: float,
        occupancy: np.ndarray | None = None,
        resolution: float = 10 / 152,
        origin: tuple[float, float] = (0.0, 0.0),
        semantic_rgb: np.ndarray | None = None,
        instance_rgb: np.ndarray | None = None,
        tracks: Boxes | None = None,
    ) -> None:
        """/map (OccupancyGrid), /map_semantic, /map_instance (rgb8), /tracks (markers)."""
        from coopmap.ros.convert import occupancy_to_grid, rgb_to_image, tracks_to_markers

        if occupancy is not None:
            self.write("/map", occupancy_to_grid(occupancy, resolution, origin, stamp), stamp)
        if semantic_rgb is not None:
            self.write("/map_semantic", rgb_to_image(semantic_rgb, stamp, "map"), stamp)
        if instance_rgb is not None:
            self.write("/map_instance", rgb_to_image(instance_rgb, stamp, "map"), stamp)
        if tracks is not None:
            self.write("/tracks", tracks_to_markers(tracks, stamp, "map"), stamp)


# reading --------------------------------------------------------------------------------
def _open_reader(path: str | Path) -> Reader:
    p = Path(path)
    if not (p / "metadata.yaml").is_file():
        raise BagError(f"{p} is not a rosbag2 bag (no metadata.yaml)")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as err:  # rosbags raises its own ReaderError and storage errors
        raise BagError(f"cannot open bag {p}: {err}") from None
    return reader


def read_bag(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """The messages of a bag in time order (all topics, or those in ``topics``)."""
    reader = _open_reader(path)
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, timestamp, data in reader.messages(connections=conns):
            yield BagMessage(conn.topic, conn.msgtype, int(timestamp), bytes(data))
    finally:
        reader.close()


def bag_info(path: str | Path) -> dict[str, Any]:
    """Topics (type, count), duration (s), start (s) and message count of a bag."""
    reader = _open_reader(path)
    try:
        topics = {c.topic: {"type": c.msgtype, "count": c.msgcount} for c in reader.connections}
        return {
            "path": str(path),
            "topics": topics,
            "messages": reader.message_count,
            "start": reader.start_time * 1e-9,
            "duration": (reader.end_time - reader.start_time) * 1e-9
            if reader.message_count
            else 0.0,
        }
    finally:
        reader.close()


def merge_bags(
    inputs: Sequence[str | Path],
    output: str | Path,
    storage: Storage = "mcap",
    overwrite: bool = False,
) -> int:
    """Merge bags into ``output``, all messages in timestamp order; returns the count.

    A topic may appear in several inputs if its type is the same everywhere.

    Raises:
        BagError: no inputs, an input that is not a bag, one topic with two types, an
            output that is one of the inputs (or above one), or an existing output
            without ``overwrite`` or that is not a :func:`recognised_bag`.
    """
    if not inputs:
        raise BagError("merge needs at least one input bag")
    _check_not_an_input(Path(output), inputs)
    _check_replaceable(Path(output), overwrite)
    types: dict[str, tuple[str, Path]] = {}
    for path in inputs:
        for topic, info in bag_info(path)["topics"].items():
            seen = types.setdefault(topic, (info["type"], Path(path)))
            if seen[0] != info["type"]:
                raise BagError(
                    f"topic {topic} is {seen[0]} in {seen[1]} but {info['type']} in {path}"
                )
    streams = [read_bag(p) for p in inputs]
    with _RawWriter(output, storage, overwrite) as out:
        for m in heapq.merge(*streams, key=lambda m: m.timestamp):
            out.write_raw(m.topic, m.msgtype, m.timestamp, m.data)
        return out.count


def read_robot_frames(
    path: str | Path, robots: Sequence[str] | None = None, slop: float = 0.05
) -> list[Any]:
    """The map builder's inputs recorded in a bag, in time order.

    Pairs ``/<robot>/detections`` (PoseArray) with ``/<robot>/segmentation`` (Image) by
    stamp like the map-builder node and decodes them into
    :class:`coopmap.mapping.RobotFrame` (geometry: the paper's region on the image's
    grid). ``robots`` None takes every robot with a detections topic.
    """
    from rclpy.serialization import deserialize_message

    from coopmap.messages import frame_from_messages
    from coopmap.ros.sync import StampSync

    det_type, seg_type = (
        _rclpy_class("geometry_msgs/msg/PoseArray"),
        _rclpy_class("sensor_msgs/msg/Image"),
    )
    if robots is None:
        topics = bag_info(path)["topics"]
        robots = sorted(
            t.split("/")[1] for t in topics if t.count("/") == 2 and t.endswith("/detections")
        )
    syncs = {r: StampSync(("detections", "segmentation"), slop=slop) for r in robots}
    wanted = {f"/{r}/{kind}": (r, kind) for r in robots for kind in ("detections", "segmentation")}
    frames = []
    for m in read_bag(path, list(wanted)):
        robot, kind = wanted[m.topic]
        msg = deserialize_message(m.data, det_type if kind == "detections" else seg_type)
        pair = syncs[robot].add(kind, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, msg)
        if pair is not None:
            frames.append(
                frame_from_messages(robot, pair[1]["detections"], pair[1]["segmentation"])
            )
    return frames


def bag_scans(path: str | Path, topic: str | None = None) -> Iterator[tuple[str, np.ndarray]]:
    """``(name, points)`` for every message of a PointCloud2 topic of a bag.

    ``points`` is (N, 4) float32 x, y, z, intensity in the cloud's frame (intensity 0 if
    the cloud has none); ``name`` is ``<index>_<stamp ns>``. ``topic`` None takes the
    bag's only PointCloud2 topic.

    Raises:
        BagError: the topic is not in the bag or is no PointCloud2, or ``topic`` is None
            and the bag has no or several PointCloud2 topics (they are listed).
    """
    from coopmap.io.pointcloud2 import pointcloud2_to_array

    clouds = sorted(
        t for t, i in bag_info(path)["topics"].items() if i["type"] == "sensor_msgs/msg/PointCloud2"
    )
    if topic is None:
        if len(clouds) != 1:
            raise BagError(
                f"{path} has {len(clouds)} PointCloud2 topics {clouds}; choose one with --topic"
            )
        topic = clouds[0]
    if topic not in clouds and f"/{topic}" in clouds:
        topic = f"/{topic}"
    if topic not in clouds:
        raise BagError(
            f"{path} has no PointCloud2 topic {topic!r}; its PointCloud2 topics: {clouds}"
        )
    for k, m in enumerate(read_bag(path, [topic])):
        msg: Any = _TYPESTORE.deserialize_cdr(m.data, m.msgtype)
        stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        yield f"{k:06d}_{stamp}", np.array(pointcloud2_to_array(msg), dtype=np.float32)


def _rclpy_class(msgtype: str) -> Any:
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def write_messages(
    path: str | Path,
    messages: Iterable[BagMessage],
    storage: Storage = "mcap",
    overwrite: bool = False,
) -> int:
    """Write :class:`BagMessage` s (CDR) into a new bag; returns the count."""
    with _RawWriter(path, storage, overwrite) as out:
        for m in messages:
            out.write_raw(m.topic, m.msgtype, m.timestamp, m.data)
        return out.count
