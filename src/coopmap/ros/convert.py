"""Conversions between ROS 2 messages (rclpy classes) and coopmap's core types.

Every function here is pure: it builds or reads a message and touches no node. The
message encodings are the paper's (DESIGN.md §2):

* ``geometry_msgs/PoseArray`` of one robot's detections: ``poses[0]`` is the robot's own
  planar pose in the world (position x, y; orientation a yaw quaternion); every further
  pose is one detection in the sensor frame, packed as ``position.x/y`` = box centre (m),
  ``position.z`` = class id, ``orientation.x`` = confidence, ``orientation.y`` = width
  (m), ``orientation.z`` = length (m), ``orientation.w`` = yaw (rad). The header carries
  the stamp and the frame id of the point cloud the detections come from.
* ``sensor_msgs/Image`` ``mono8`` of a class map: (h, w) uint8 segmentation values
  (class id + 1, 0 background), row 0 = the BEV row nearest the sensor (+x grows with
  the row index, +y with the column), i.e. the array exactly as the core holds it.
* ``nav_msgs/OccupancyGrid``: values -1 unknown, 0 free, 100 occupied; row index along
  the map's y, column along its x, origin = the corner of cell (0, 0).

Readers validate what they get and raise :class:`MessageError` naming the bad value, so
that a node can log it once and skip the message.
"""

from __future__ import annotations

import array
import math
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import MapMetaData, OccupancyGrid
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from coopmap.boxes import Boxes
from coopmap.classes import CLASSES, NUM_CLASSES, NUM_SEG_CLASSES
from coopmap.errors import CoopmapError
from coopmap.geometry import Pose2D, wrap_angle

__all__ = [
    "MessageError",
    "WarnOnce",
    "boxes_to_markers",
    "class_map_to_image",
    "detections_to_pose_array",
    "grid_to_occupancy",
    "image_to_class_map",
    "image_to_rgb",
    "make_header",
    "occupancy_to_grid",
    "pose2d_to_pose",
    "pose2d_to_pose_stamped",
    "pose_array_to_detections",
    "pose_stamped_to_pose2d",
    "pose_to_pose2d",
    "rgb_to_image",
    "sec_to_stamp",
    "stamp_to_ns",
    "stamp_to_sec",
    "tracks_to_markers",
]


class MessageError(CoopmapError, ValueError):
    """A ROS message cannot be converted (wrong encoding, size, fields or values)."""


class WarnOnce:
    """Log a problem the first time each kind of it occurs, count the rest.

    ``warn(kind, text)`` calls ``log(text)`` only for a ``kind`` not seen before; the
    counts per kind are in :attr:`counts`.
    """

    def __init__(self, log: Any) -> None:
        self._log = log
        self.counts: dict[str, int] = {}

    def warn(self, kind: str, text: str) -> None:
        n = self.counts.get(kind, 0)
        self.counts[kind] = n + 1
        if n == 0:
            self._log(f"{text} (logged once for '{kind}'; further ones are skipped quietly)")


# stamps and headers -------------------------------------------------------------------
def sec_to_stamp(t: float) -> Time:
    """Float seconds -> ``builtin_interfaces/Time`` (nanosecond precision)."""
    ns = round(float(t) * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_sec(stamp: Any) -> float:
    """``builtin_interfaces/Time`` (rclpy or rosbags) -> float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds (the bag timestamp unit)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def make_header(stamp: float | Time, frame_id: str) -> Header:
    """A ``std_msgs/Header`` from float seconds (or a Time) and a frame id."""
    return Header(
        stamp=stamp if isinstance(stamp, Time) else sec_to_stamp(stamp), frame_id=frame_id
    )


# poses --------------------------------------------------------------------------------
def _yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _quaternion_yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose2d_to_pose(pose: Pose2D, z: float = 0.0) -> Pose:
    """Planar pose (m, rad) -> ``geometry_msgs/Pose`` with a yaw quaternion."""
    return Pose(
        position=Point(x=float(pose.x), y=float(pose.y), z=float(z)),
        orientation=_yaw_quaternion(pose.yaw),
    )


def pose_to_pose2d(pose: Any) -> Pose2D:
    """``geometry_msgs/Pose`` -> planar pose (x, y, yaw about z); raises on NaN."""
    x, y, yaw = pose.position.x, pose.position.y, _quaternion_yaw(pose.orientation)
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise MessageError(f"pose is not finite: x={x}, y={y}, yaw={yaw}")
    return Pose2D(float(x), float(y), float(yaw))


def pose2d_to_pose_stamped(pose: Pose2D, stamp: float | Time, frame_id: str = "map") -> PoseStamped:
    """Planar pose in ``frame_id`` -> ``geometry_msgs/PoseStamped``."""
    return PoseStamped(header=make_header(stamp, frame_id), pose=pose2d_to_pose(pose))


def pose_stamped_to_pose2d(msg: Any) -> tuple[float, Pose2D]:
    """``geometry_msgs/PoseStamped`` -> (stamp s, planar pose)."""
    return stamp_to_sec(msg.header.stamp), pose_to_pose2d(msg.pose)


# detections: the paper's PoseArray encoding -------------------------------------------
def detections_to_pose_array(
    robot_pose: Pose2D, boxes: Boxes, stamp: float | Time, frame_id: str
) -> PoseArray:
    """Encode a robot's pose (world) and its detections (sensor frame) as a PoseArray.

    Args:
        robot_pose: the sensor's planar pose in the world frame, m / rad.
        boxes: N detections in the sensor frame (z and h are not carried).
        stamp: the stamp of the point cloud, s or Time.
        frame_id: the frame id of the point cloud.
    """
    poses = [pose2d_to_pose(robot_pose)]
    for c, s, (x, y, _z, w, l, _h, yaw) in zip(boxes.cls, boxes.score, boxes.params, strict=True):  # noqa: E741
        poses.append(
            Pose(
                position=Point(x=float(x), y=float(y), z=float(c)),
                orientation=Quaternion(x=float(s), y=float(w), z=float(l), w=float(yaw)),
            )
        )
    return PoseArray(header=make_header(stamp, frame_id), poses=poses)


def pose_array_to_detections(msg: Any) -> tuple[float, Pose2D, Boxes]:
    """Decode the paper's PoseArray -> (stamp s, robot pose in the world, Boxes).

    The boxes are in the sensor frame (``frame`` = the header's frame id); z is 0 and h
    the class's nominal height, since the encoding does not carry them.

    Raises:
        MessageError: no robot pose, a class id that is not an integer in 0..13, a
            confidence outside [0, 1], a non-positive size or a non-finite value.
    """
    if len(msg.poses) == 0:
        raise MessageError("PoseArray has no poses; poses[0] must be the robot's own pose")
    stamp = stamp_to_sec(msg.header.stamp)
    robot = pose_to_pose2d(msg.poses[0])
    rows = np.array(
        [
            (
                p.position.z,
                p.position.x,
                p.position.y,
                p.orientation.y,
                p.orientation.z,
                p.orientation.w,
                p.orientation.x,
            )
            for p in msg.poses[1:]
        ],
        dtype=np.float64,
    ).reshape(-1, 7)
    cls, x, y, w, l, yaw, conf = rows.T  # noqa: E741
    if not np.isfinite(rows).all():
        raise MessageError(
            f"PoseArray detections contain non-finite values: {rows[~np.isfinite(rows).all(1)].tolist()}"
        )
    if ((cls != np.round(cls)) | (cls < 0) | (cls >= NUM_CLASSES)).any():
        raise MessageError(
            f"PoseArray class ids (position.z) must be integers in 0..{NUM_CLASSES - 1}, got {cls.tolist()}"
        )
    if ((conf < 0) | (conf > 1)).any():
        raise MessageError(
            f"PoseArray confidences (orientation.x) must lie in [0, 1], got {conf.tolist()}"
        )
    if ((w <= 0) | (l <= 0)).any():
        raise MessageError(
            f"PoseArray sizes (orientation.y/z) must be > 0, got w={w.tolist()}, l={l.tolist()}"
        )
    cls_i = cls.astype(np.int64)
    h = np.array([CLASSES[c].dims[2] for c in cls_i], dtype=np.float64)
    params = np.stack([x, y, np.zeros_like(x), w, l, h, wrap_angle(yaw)], axis=1)
    return stamp, robot, Boxes(cls_i, params, conf.astype(np.float32), frame=msg.header.frame_id)


# images -------------------------------------------------------------------------------
def class_map_to_image(class_map: np.ndarray, stamp: float | Time, frame_id: str) -> Image:
    """(h, w) uint8 class map (values 0..14) -> ``sensor_msgs/Image`` mono8."""
    cm = np.ascontiguousarray(class_map, dtype=np.uint8)
    if cm.ndim != 2:
        raise MessageError(f"class map must be (h, w), got shape {cm.shape}")
    h, w = cm.shape
    return Image(
        header=make_header(stamp, frame_id),
        height=h,
        width=w,
        encoding="mono8",
        is_bigendian=0,
        step=w,
        data=array.array("B", cm.tobytes()),
    )


def _image_array(msg: Any, channels: int) -> np.ndarray:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if step < w * channels or data.size != h * step:
        raise MessageError(
            f"image size mismatch: {h} x {w} x {channels} with step {step} needs {h * step} bytes, got {data.size}"
        )
    return data.reshape(h, step)[:, : w * channels].reshape(h, w, channels)


def image_to_class_map(msg: Any, shape: tuple[int, int] | None = None) -> np.ndarray:
    """``sensor_msgs/Image`` mono8 -> (h, w) uint8 class map (a copy).

    Raises:
        MessageError: encoding not mono8/8UC1, height/width not ``shape``, the data size
            not height * step, or a value above 14.
    """
    if msg.encoding not in ("mono8", "8UC1"):
        raise MessageError(f"class map image must be mono8, got encoding {msg.encoding!r}")
    if shape is not None and (int(msg.height), int(msg.width)) != tuple(shape):
        raise MessageError(
            f"class map image must be {shape[0]} x {shape[1]}, got {msg.height} x {msg.width}"
        )
    cm = _image_array(msg, 1)[..., 0].copy()
    if cm.size and int(cm.max()) >= NUM_SEG_CLASSES:
        raise MessageError(
            f"class map values must lie in 0..{NUM_SEG_CLASSES - 1}, got max {int(cm.max())}"
        )
    return cm


def rgb_to_image(rgb: np.ndarray, stamp: float | Time, frame_id: str) -> Image:
    """(h, w, 3) uint8 RGB picture -> ``sensor_msgs/Image`` rgb8."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise MessageError(f"RGB image must be (h, w, 3), got shape {img.shape}")
    h, w, _ = img.shape
    return Image(
        header=make_header(stamp, frame_id),
        height=h,
        width=w,
        encoding="rgb8",
        is_bigendian=0,
        step=3 * w,
        data=array.array("B", img.tobytes()),
    )


def image_to_rgb(msg: Any) -> np.ndarray:
    """``sensor_msgs/Image`` rgb8 -> (h, w, 3) uint8."""
    if msg.encoding != "rgb8":
        raise MessageError(f"expected an rgb8 image, got encoding {msg.encoding!r}")
    return _image_array(msg, 3).copy()


# occupancy grid -----------------------------------------------------------------------
def occupancy_to_grid(
    occupancy: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    stamp: float | Time,
    frame_id: str = "map",
) -> OccupancyGrid:
    """(rows, cols) int8 occupancy (-1/0/100; row along y, col along x) -> OccupancyGrid.

    Args:
        occupancy: grid values; row r, column c is the cell whose corner is at
            ``origin + (c, r) * resolution``.
        resolution: metres per cell.
        origin: world (x, y) of the corner of cell (0, 0), m.
    """
    occ = np.ascontiguousarray(occupancy, dtype=np.int8)
    if occ.ndim != 2:
        raise MessageError(f"occupancy must be (rows, cols), got shape {occ.shape}")
    rows, cols = occ.shape
    header = make_header(stamp, frame_id)
    info = MapMetaData(
        map_load_time=header.stamp,
        resolution=float(resolution),
        width=cols,
        height=rows,
        origin=pose2d_to_pose(Pose2D(float(origin[0]), float(origin[1]), 0.0)),
    )
    return OccupancyGrid(header=header, info=info, data=array.array("b", occ.tobytes()))


def grid_to_occupancy(msg: Any) -> tuple[np.ndarray, float, tuple[float, float]]:
    """OccupancyGrid -> ((rows, cols) int8, resolution m, origin (x, y) m)."""
    rows, cols = int(msg.info.height), int(msg.info.width)
    data = np.frombuffer(bytes(array.array("b", msg.data)), dtype=np.int8)
    if data.size != rows * cols:
        raise MessageError(f"OccupancyGrid of {rows} x {cols} cells has {data.size} values")
    origin = (float(msg.info.origin.position.x), float(msg.info.origin.position.y))
    return data.reshape(rows, cols).copy(), float(msg.info.resolution), origin


# markers ------------------------------------------------------------------------------
def _color(cls_id: int, alpha: float) -> ColorRGBA:
    r, g, b = CLASSES[int(cls_id)].color
    return ColorRGBA(r=r / 255.0, g=g / 255.0, b=b / 255.0, a=float(alpha))


def _duration(seconds: float) -> Duration:
    """A ROS Duration of ``seconds`` (>= 0)."""
    return Duration(sec=int(seconds), nanosec=int((seconds % 1) * 1e9))


def _delete_all(header: Header) -> Marker:
    return Marker(header=header, action=Marker.DELETEALL)


def _cube(
    header: Header, ns: str, mid: int, cls_id: int, params: np.ndarray, lifetime: float
) -> Marker:
    x, y, z, w, l, h, yaw = (float(v) for v in params)  # noqa: E741
    return Marker(
        header=header,
        ns=ns,
        id=mid,
        type=Marker.CUBE,
        action=Marker.ADD,
        pose=pose2d_to_pose(Pose2D(x, y, yaw), z=z),
        scale=Vector3(x=max(l, 1e-3), y=max(w, 1e-3), z=max(h, 1e-3)),
        color=_color(cls_id, 0.6),
        lifetime=_duration(lifetime),
    )


def boxes_to_markers(
    boxes: Boxes,
    stamp: float | Time,
    frame_id: str,
    ns: str = "detections",
    lifetime: float = 0.5,
    labels: bool = True,
) -> MarkerArray:
    """Boxes -> MarkerArray: a DELETEALL, one CUBE per box (class colour), then with
    ``labels`` one TEXT_VIEW_FACING per box above it (ns ``<ns>_labels``: class name and
    score). The standard way to view detections in RViz / Foxglove.

    The cube's x scale is the box length (along the heading), y its width, z its height.
    """
    header = make_header(stamp, frame_id)
    markers = [_delete_all(header)]
    markers += [
        _cube(header, ns, i, int(c), p, lifetime)
        for i, (c, p) in enumerate(zip(boxes.cls, boxes.params, strict=True))
    ]
    if labels:
        markers += [
            _text(header, f"{ns}_labels", i, p, f"{CLASSES[int(c)].name} {float(s):.2f}", lifetime)
            for i, (c, p, s) in enumerate(zip(boxes.cls, boxes.params, boxes.score, strict=True))
        ]
    return MarkerArray(markers=markers)


def _text(
    header: Header, ns: str, mid: int, params: np.ndarray, text: str, lifetime: float
) -> Marker:
    """A white TEXT_VIEW_FACING marker 0.3 m above the top of box ``params``."""
    x, y, z, h = float(params[0]), float(params[1]), float(params[2]), float(params[5])
    return Marker(
        header=header,
        ns=ns,
        id=mid,
        type=Marker.TEXT_VIEW_FACING,
        action=Marker.ADD,
        pose=pose2d_to_pose(Pose2D(x, y, 0.0), z=z + h / 2 + 0.3),
        scale=Vector3(x=0.0, y=0.0, z=0.3),
        color=ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0),
        text=text,
        lifetime=_duration(lifetime),
    )


def tracks_to_markers(
    tracks: Boxes,
    stamp: float | Time,
    frame_id: str = "map",
    labels: list[str] | None = None,
    lifetime: float = 0.5,
) -> MarkerArray:
    """Instance table (Boxes with ids, world frame) -> MarkerArray of cubes and id texts.

    Marker ids: ``2 * id`` for the cube (ns "tracks"), ``2 * id + 1`` for the text above
    it (ns "track_ids"), so a track keeps its markers over time. ``labels`` replace the
    default text ``"<id> <class>"``.
    """
    header = make_header(stamp, frame_id)
    markers = [_delete_all(header)]
    for i in range(len(tracks)):
        tid, c, p = int(tracks.ids[i]), int(tracks.cls[i]), tracks.params[i]
        markers.append(_cube(header, "tracks", 2 * tid, c, p, lifetime))
        text = Marker(
            header=header,
            ns="track_ids",
            id=2 * tid + 1,
            type=Marker.TEXT_VIEW_FACING,
            action=Marker.ADD,
            pose=pose2d_to_pose(
                Pose2D(float(p[0]), float(p[1]), 0.0), z=float(p[2] + p[5] / 2 + 0.3)
            ),
            scale=Vector3(x=0.0, y=0.0, z=0.3),
            color=ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0),
            text=labels[i] if labels is not None else f"{tid} {CLASSES[c].name}",
            lifetime=_duration(lifetime),
        )
        markers.append(text)
    return MarkerArray(markers=markers)
