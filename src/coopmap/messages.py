"""The message path of one robot's scan, as pure functions (no node, no rclpy import needed).

The live system passes every scan through ROS 2 messages; this module is that path, so the
detector node, the map builder node and the demo run the very same code:

1. the scenario player (or the LiDAR driver) publishes the scan as a
   ``sensor_msgs/PointCloud2`` (:func:`coopmap.io.pointcloud2.array_to_pointcloud2`);
2. the detector node reads it back as points (:func:`cloud_to_points`), runs the
   :class:`~coopmap.detect.Detector`, and answers with the paper's ``PoseArray`` and a
   ``mono8`` ``Image`` (:func:`encode_detection`);
3. the map builder node decodes the pair into a :class:`~coopmap.mapping.RobotFrame`
   (:func:`frame_from_messages`).

:func:`message_path` strings the three together (what the demo runs per scan).

Message classes: every builder takes ``msg_type``: ``"rclpy"`` (the ROS 2 wheels' classes,
the default, as :mod:`coopmap.ros` publishes them) or ``"rosbags"`` (the rosbags type
store's plain dataclasses of ROS 2 Kilted: no ROS install needed). Readers are
duck-typed and take either.

Encodings (DESIGN.md §2):

* ``geometry_msgs/PoseArray`` of one robot's detections: ``poses[0]`` is the robot's own
  planar pose in the world (position x, y; orientation a yaw quaternion); every further
  pose is one detection in the sensor frame, packed as ``position.x/y`` = box centre (m),
  ``position.z`` = class id, ``orientation.x`` = confidence, ``orientation.y`` = width
  (m), ``orientation.z`` = length (m), ``orientation.w`` = yaw (rad). The header carries
  the stamp and the frame id of the point cloud the detections come from.
  Our one extension: ``position.z`` = class id + ``DOUBT_SCALE`` x (1 - the direction
  confidence ``Boxes.yaw_conf``), a fraction in [0, 0.25]; a reader that truncates or
  rounds ``position.z`` (the paper's node) still reads the class, and an integer
  ``position.z`` (the paper's encoding, older bags) reads as a sure direction.
* ``sensor_msgs/Image`` ``mono8`` of a class map: (h, w) uint8 segmentation values
  (class id + 1, 0 background, :data:`~coopmap.classes.OBSTACLE` 255: returns above the
  floor the network calls background), row 0 = the BEV row nearest the sensor (+x grows with
  the row index, +y with the column), i.e. the array exactly as the core holds it.

Readers validate what they get and raise :class:`MessageError` naming the bad value.
"""

from __future__ import annotations

import array
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import (
    CLASSES,
    DETECTION_ROBOT_DIMS,
    DETECTION_ROBOT_ID,
    DETECTION_ROBOT_SENSOR_OFFSET,
    NUM_CLASSES,
    NUM_SEG_CLASSES,
    OBSTACLE,
    invalid_seg_values,
)
from coopmap.errors import CoopmapError
from coopmap.geometry import Pose2D, wrap_angle

if TYPE_CHECKING:
    from coopmap.detect import Detection
    from coopmap.mapping.instances import RobotFrame

__all__ = [
    "DOUBT_SCALE",
    "MessageError",
    "MsgType",
    "Passage",
    "array_to_image",
    "class_map_to_image",
    "cloud_to_points",
    "detections_to_pose_array",
    "encode_detection",
    "frame_from_messages",
    "image_to_class_map",
    "image_to_rgb",
    "make_header",
    "message_classes",
    "message_path",
    "pose2d_to_pose",
    "pose_array_to_detections",
    "pose_to_pose2d",
    "rgb_to_image",
    "sec_to_stamp",
    "stamp_to_sec",
]

MsgType = Literal["rclpy", "rosbags"]
"""Which message classes the builders create (see the module docstring)."""


class MessageError(CoopmapError, ValueError):
    """A ROS message cannot be converted (wrong encoding, size, fields or values).

    ``part`` names what was bad where a caller reports by kind: ``"detections"``,
    ``"segmentation"`` (:func:`frame_from_messages`), ``"empty cloud"``, ``"bad cloud"``,
    ``"no finite points"`` (:func:`cloud_to_points`); "" otherwise.
    """

    def __init__(self, text: str, part: str = "") -> None:
        super().__init__(text)
        self.part = part


# message classes ----------------------------------------------------------------------
@functools.cache
def message_classes(msg_type: MsgType = "rclpy") -> SimpleNamespace:
    """The classes the builders use: ``Time``, ``Header``, ``Point``, ``Quaternion``,
    ``Pose``, ``PoseArray``, ``Image``, and ``uint8(bytes)`` -> a ``uint8[]`` field value.

    Raises:
        MessageError: an unknown ``msg_type``.
    """
    if msg_type == "rclpy":
        from builtin_interfaces.msg import Time
        from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
        from sensor_msgs.msg import Image
        from std_msgs.msg import Header

        return SimpleNamespace(
            Time=Time, Header=Header, Point=Point, Quaternion=Quaternion, Pose=Pose,
            PoseArray=PoseArray, Image=Image, uint8=lambda b: array.array("B", b),
        )  # fmt: skip
    if msg_type == "rosbags":
        from rosbags.typesys import Stores, get_typestore

        t = get_typestore(Stores.ROS2_KILTED).types
        return SimpleNamespace(
            Time=t["builtin_interfaces/msg/Time"], Header=t["std_msgs/msg/Header"],
            Point=t["geometry_msgs/msg/Point"], Quaternion=t["geometry_msgs/msg/Quaternion"],
            Pose=t["geometry_msgs/msg/Pose"], PoseArray=t["geometry_msgs/msg/PoseArray"],
            Image=t["sensor_msgs/msg/Image"], uint8=lambda b: np.frombuffer(b, np.uint8).copy(),
        )  # fmt: skip
    raise MessageError(f"unknown msg_type {msg_type!r}; expected 'rclpy' or 'rosbags'")


# stamps, headers, poses ---------------------------------------------------------------
def sec_to_stamp(t: float, msg_type: MsgType = "rclpy") -> Any:
    """Float seconds -> ``builtin_interfaces/Time`` (nanosecond precision)."""
    ns = round(float(t) * 1e9)
    return message_classes(msg_type).Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_sec(stamp: Any) -> float:
    """``builtin_interfaces/Time`` (rclpy or rosbags) -> float seconds."""
    return float(stamp.sec + stamp.nanosec * 1e-9)


def make_header(stamp: Any, frame_id: str, msg_type: MsgType = "rclpy") -> Any:
    """A ``std_msgs/Header`` from float seconds (or a Time-like ``sec`` / ``nanosec``)."""
    m = message_classes(msg_type)
    if hasattr(stamp, "sec") and hasattr(stamp, "nanosec"):
        stamp = m.Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))
    else:
        stamp = sec_to_stamp(stamp, msg_type)
    return m.Header(stamp=stamp, frame_id=frame_id)


def _yaw_quaternion(yaw: float, msg_type: MsgType = "rclpy") -> Any:
    q = message_classes(msg_type).Quaternion
    return q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _quaternion_yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose2d_to_pose(pose: Pose2D, z: float = 0.0, msg_type: MsgType = "rclpy") -> Any:
    """Planar pose (m, rad) -> ``geometry_msgs/Pose`` with a yaw quaternion."""
    m = message_classes(msg_type)
    return m.Pose(
        position=m.Point(x=float(pose.x), y=float(pose.y), z=float(z)),
        orientation=_yaw_quaternion(pose.yaw, msg_type),
    )


def pose_to_pose2d(pose: Any) -> Pose2D:
    """``geometry_msgs/Pose`` -> planar pose (x, y, yaw about z); raises on NaN."""
    x, y, yaw = pose.position.x, pose.position.y, _quaternion_yaw(pose.orientation)
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise MessageError(f"pose is not finite: x={x}, y={y}, yaw={yaw}")
    return Pose2D(float(x), float(y), float(yaw))


# detections: the paper's PoseArray encoding -------------------------------------------
DOUBT_SCALE = 0.25
"""``position.z`` = class id + DOUBT_SCALE x (1 - yaw_conf): below 0.5, so that rounding
or truncating it gives the class."""


def detections_to_pose_array(
    robot_pose: Pose2D, boxes: Boxes, stamp: Any, frame_id: str, msg_type: MsgType = "rclpy"
) -> Any:
    """Encode a robot's pose (world) and its detections (sensor frame) as a PoseArray.

    Args:
        robot_pose: the sensor's planar pose in the world frame, m / rad.
        boxes: N detections in the sensor frame (z and h are not carried; ``yaw_conf``
            is, in ``position.z``'s fraction).
        stamp: the stamp of the point cloud, s or Time.
        frame_id: the frame id of the point cloud.
        msg_type: the message classes (module docstring).
    """
    m = message_classes(msg_type)
    poses = [pose2d_to_pose(robot_pose, msg_type=msg_type)]
    doubt = DOUBT_SCALE * (1.0 - boxes.yaw_conf.astype(np.float64))
    rows = zip(boxes.cls, boxes.score, boxes.params, doubt, strict=True)
    for c, s, (x, y, _z, w, l, _h, yaw), d in rows:  # noqa: E741
        poses.append(
            m.Pose(
                position=m.Point(x=float(x), y=float(y), z=float(c) + float(d)),
                orientation=m.Quaternion(x=float(s), y=float(w), z=float(l), w=float(yaw)),
            )
        )
    return m.PoseArray(header=make_header(stamp, frame_id, msg_type), poses=poses)


def _split_class(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``position.z`` (D,) -> (class id, direction doubt in [0, 1] when well formed)."""
    cls = np.floor(z + 1e-6)  # an integer given as 2.9999999 is class 3
    return cls, np.maximum(z - cls, 0.0) / DOUBT_SCALE


def _check_detections(rows: np.ndarray) -> None:
    """Raise MessageError for a non-finite value, a bad class id, direction doubt,
    confidence or size."""
    z, _x, _y, w, l, _yaw, conf = rows.T  # noqa: E741
    cls, doubt = _split_class(z)
    if not np.isfinite(rows).all():
        bad = rows[~np.isfinite(rows).all(1)].tolist()
        raise MessageError(f"PoseArray detections contain non-finite values: {bad}")
    if ((cls != np.round(cls)) | (cls < 0) | (cls >= NUM_CLASSES)).any():
        raise MessageError(
            f"PoseArray class ids (position.z) must be integers in 0..{NUM_CLASSES - 1}, got {cls.tolist()}"
        )
    if ((doubt < 0) | (doubt > 1)).any():
        z = (cls + DOUBT_SCALE * doubt).tolist()
        raise MessageError(
            f"PoseArray position.z must be a class id + {DOUBT_SCALE:g} x direction doubt "
            f"(a fraction 0..{DOUBT_SCALE:g}), got {z}"
        )
    if ((conf < 0) | (conf > 1)).any():
        raise MessageError(
            f"PoseArray confidences (orientation.x) must lie in [0, 1], got {conf.tolist()}"
        )
    if ((w <= 0) | (l <= 0)).any():
        raise MessageError(
            f"PoseArray sizes (orientation.y/z) must be > 0, got w={w.tolist()}, l={l.tolist()}"
        )


def pose_array_to_detections(msg: Any) -> tuple[float, Pose2D, Boxes]:
    """Decode the paper's PoseArray -> (stamp s, robot pose in the world, Boxes).

    The boxes are in the sensor frame (``frame`` = the header's frame id); z is 0 and h
    the class's nominal height, since the encoding does not carry them; ``yaw_conf``
    from ``position.z``'s fraction (1 for an integer ``position.z``).

    Raises:
        MessageError: no robot pose, a class id that is not an integer in 0..13 (or a
            ``position.z`` fraction above ``DOUBT_SCALE``), a confidence outside [0, 1], a
            non-positive size or a non-finite value.
    """
    if len(msg.poses) == 0:
        raise MessageError("PoseArray has no poses; poses[0] must be the robot's own pose")
    stamp = stamp_to_sec(msg.header.stamp)
    robot = pose_to_pose2d(msg.poses[0])
    rows = np.array(
        [
            (p.position.z, p.position.x, p.position.y, p.orientation.y, p.orientation.z,
             p.orientation.w, p.orientation.x)
            for p in msg.poses[1:]
        ],
        dtype=np.float64,
    ).reshape(-1, 7)  # fmt: skip
    _check_detections(rows)
    z, x, y, w, l, yaw, conf = rows.T  # noqa: E741
    cls, doubt = _split_class(z)
    cls_i = cls.astype(np.int64)
    h = np.array([CLASSES[c].dims[2] for c in cls_i], dtype=np.float64)
    params = np.stack([x, y, np.zeros_like(x), w, l, h, wrap_angle(yaw)], axis=1)
    return (
        stamp,
        robot,
        Boxes(
            cls_i,
            params,
            conf.astype(np.float32),
            frame=msg.header.frame_id,
            yaw_conf=np.clip(1.0 - doubt, 0.0, 1.0),
        ),
    )


# images -------------------------------------------------------------------------------
_ENCODINGS = {"mono8": 1, "rgb8": 3}


def array_to_image(
    img: np.ndarray, stamp: Any, frame_id: str, encoding: str, msg_type: MsgType = "rclpy"
) -> Any:
    """(h, w) or (h, w, 3) uint8 array -> ``sensor_msgs/Image`` ``mono8`` / ``rgb8``."""
    channels = _ENCODINGS[encoding]
    data = np.ascontiguousarray(img, dtype=np.uint8)
    want = "(h, w)" if channels == 1 else "(h, w, 3)"
    if data.ndim != (2 if channels == 1 else 3) or (channels > 1 and data.shape[2] != channels):
        raise MessageError(f"{encoding} image must be {want}, got shape {data.shape}")
    h, w = data.shape[:2]
    return message_classes(msg_type).Image(
        header=make_header(stamp, frame_id, msg_type),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=channels * w,
        data=message_classes(msg_type).uint8(data.tobytes()),
    )


def class_map_to_image(
    class_map: np.ndarray, stamp: Any, frame_id: str, msg_type: MsgType = "rclpy"
) -> Any:
    """(h, w) uint8 class map (values 0..14, 255 obstacle) -> ``sensor_msgs/Image`` mono8."""
    return array_to_image(class_map, stamp, frame_id, "mono8", msg_type)


def rgb_to_image(rgb: np.ndarray, stamp: Any, frame_id: str, msg_type: MsgType = "rclpy") -> Any:
    """(h, w, 3) uint8 RGB picture -> ``sensor_msgs/Image`` rgb8."""
    return array_to_image(rgb, stamp, frame_id, "rgb8", msg_type)


def _image_array(msg: Any, channels: int) -> np.ndarray:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if step < w * channels or data.size != h * step:
        raise MessageError(
            f"image size mismatch: {h} x {w} x {channels} with step {step} needs {h * step} bytes, got {data.size}"
        )
    return data.reshape(h, step)[:, : w * channels].reshape(h, w, channels)


def image_to_class_map(
    msg: Any, shape: tuple[int, int] | None = None, max_side: int | None = None
) -> np.ndarray:
    """``sensor_msgs/Image`` mono8 -> (h, w) uint8 class map (a copy).

    Args:
        msg: the image (rclpy or rosbags).
        shape: the expected (rows, cols); None accepts any.
        max_side: with a value, an image of 0 rows or columns or more than ``max_side``
            a side is an error (checked before the data is read).

    Raises:
        MessageError: encoding not mono8/8UC1, height/width not ``shape`` or out of
            ``max_side``, the data size not height * step, or a value above 14 other
            than :data:`~coopmap.classes.OBSTACLE` (255: returns, no movable class).
    """
    rows, cols = int(msg.height), int(msg.width)
    if max_side is not None and not (0 < rows <= max_side and 0 < cols <= max_side):
        raise MessageError(f"Image is {rows} x {cols} px; expected 1..{max_side} a side")
    if msg.encoding not in ("mono8", "8UC1"):
        raise MessageError(f"class map image must be mono8, got encoding {msg.encoding!r}")
    if shape is not None and (rows, cols) != tuple(shape):
        raise MessageError(f"class map image must be {shape[0]} x {shape[1]}, got {rows} x {cols}")
    cm = _image_array(msg, 1)[..., 0].copy()
    bad = invalid_seg_values(cm)
    if bad.any():
        raise MessageError(
            f"class map values must lie in 0..{NUM_SEG_CLASSES - 1} or be {OBSTACLE} "
            f"(obstacle), got {int(cm[bad].max())}"
        )
    return cm


def image_to_rgb(msg: Any) -> np.ndarray:
    """``sensor_msgs/Image`` rgb8 -> (h, w, 3) uint8."""
    if msg.encoding != "rgb8":
        raise MessageError(f"expected an rgb8 image, got encoding {msg.encoding!r}")
    return _image_array(msg, 3).copy()


# the three stations of the path -------------------------------------------------------
def cloud_to_points(cloud: Any) -> tuple[np.ndarray, int]:
    """The detector node's input: a PointCloud2 of any driver -> finite points.

    Returns:
        ((N, 4) float32 ``[x, y, z, intensity]`` in the sensor frame, intensity on the
        [0, 1] scale (:func:`coopmap.io.pointcloud2.pointcloud2_to_points`), the number of
        non-finite rows dropped (organised clouds contain them)).

    Raises:
        MessageError: ``part`` "empty cloud" (no points), "bad cloud" (no x/y/z, a layout
            that does not fit the data), "no finite points".
    """
    from coopmap.io.pointcloud2 import pointcloud2_to_points

    if int(cloud.width) * int(cloud.height) == 0:
        raise MessageError("the point cloud is empty (no points)", "empty cloud")
    try:
        points = pointcloud2_to_points(cloud)
    except (CoopmapError, ValueError) as err:
        raise MessageError(str(err), "bad cloud") from err
    finite = np.isfinite(points[:, :3]).all(axis=1)
    if not finite.any():
        raise MessageError("the point cloud has no finite points", "no finite points")
    dropped = int((~finite).sum())
    return (points[finite] if dropped else points), dropped


def encode_detection(
    pose: Pose2D,
    boxes: Boxes,
    class_map: np.ndarray,
    stamp: Any,
    frame_id: str,
    msg_type: MsgType = "rclpy",
) -> tuple[Any, Any]:
    """The detector node's answer: (PoseArray of the pose and boxes, mono8 Image of the
    class map), both with the cloud's ``stamp`` and ``frame_id``."""
    return (
        detections_to_pose_array(pose, boxes, stamp, frame_id, msg_type),
        class_map_to_image(class_map, stamp, frame_id, msg_type),
    )


def frame_from_messages(
    robot: str,
    detections: Any,
    segmentation: Any,
    region: BEVGeometry | None = None,
    shape: tuple[int, int] | None = None,
    max_side: int | None = None,
    robot_class: int = DETECTION_ROBOT_ID,
    robot_dims: tuple[float, float] = DETECTION_ROBOT_DIMS,
    sensor_offset: float = DETECTION_ROBOT_SENSOR_OFFSET,
) -> RobotFrame:
    """The map builder node's input: one robot's PoseArray + Image -> a RobotFrame.

    Args:
        robot: the robot's name.
        detections: geometry_msgs/PoseArray in the paper's encoding.
        segmentation: sensor_msgs/Image mono8 class map.
        region: the BEV region of the class map (default: the paper's 10 x 10 m); the
            frame's geometry is this region on the image's grid.
        shape: the expected (rows, cols) of the class map; None accepts any.
        max_side: the largest image side accepted (None: any).
        robot_class, robot_dims: the robot's own class id and footprint (w, l) m.
        sensor_offset: the LiDAR's distance ahead of the robot's base centre, m (the
            PoseArray's pose is the sensor's; the robot's footprint sits on its base).

    Raises:
        MessageError: a malformed message (``part`` "detections" or "segmentation").
    """
    from coopmap.mapping.instances import RobotFrame

    try:
        stamp, pose, boxes = pose_array_to_detections(detections)
    except MessageError as err:
        err.part = "detections"
        raise
    try:
        class_map = image_to_class_map(segmentation, shape, max_side)
    except MessageError as err:
        err.part = "segmentation"
        raise
    geometry = (region or BEVGeometry()).scaled(*class_map.shape)
    return RobotFrame(
        robot,
        stamp,
        pose,
        boxes.with_(frame="sensor"),
        class_map,
        geometry,
        robot_class,
        (float(robot_dims[0]), float(robot_dims[1])),
        float(sensor_offset),
    )


@dataclass
class Passage:
    """One scan's trip through the message path (:func:`message_path`).

    Attributes:
        cloud: the PointCloud2 as published (the scan, sensor frame).
        points: (N, 4) float32, what the detector node read back from it.
        detection: the detector's output (boxes in the levelled sensor frame).
        detections: the PoseArray the detector node publishes.
        segmentation: the mono8 Image it publishes.
        frame: the RobotFrame the map builder node decodes from the two.
        timings: s per stage: ``pointcloud2_to_array`` and the detector's stages.
    """

    cloud: Any
    points: np.ndarray
    detection: Detection
    detections: Any
    segmentation: Any
    frame: RobotFrame
    timings: dict[str, float] = field(default_factory=dict)


def message_path(
    detector: Callable[[np.ndarray], Detection],
    robot: str,
    points: np.ndarray,
    pose: Pose2D,
    stamp: float,
    frame_id: str | None = None,
    msg_type: MsgType = "rclpy",
    region: BEVGeometry | None = None,
) -> Passage:
    """Scan -> PointCloud2 -> Detector -> PoseArray + Image -> RobotFrame.

    Args:
        detector: a :class:`~coopmap.detect.Detector` (points -> Detection).
        robot: the robot's name.
        points: (N, 3|4) scan in the sensor frame, m.
        pose: the sensor's planar pose in the map frame.
        stamp: the scan's stamp, s.
        frame_id: the cloud's frame (default ``<robot>/sensor``).
        msg_type: the message classes (module docstring).
        region: the BEV region of the class maps (default: the detector's output grid).

    Raises:
        MessageError: the scan has no finite points (or another message problem).
    """
    from coopmap.io.pointcloud2 import array_to_pointcloud2

    frame_id = frame_id or f"{robot}/sensor"
    cloud = array_to_pointcloud2(points, frame_id, stamp, msg_type)  # the player publishes
    t0 = time.perf_counter()
    received, _ = cloud_to_points(cloud)  # the detector node receives
    t_convert = time.perf_counter() - t0
    detection = detector(received)
    det_msg, seg_msg = encode_detection(
        pose, detection.boxes, detection.segmentation, cloud.header.stamp, frame_id, msg_type
    )
    frame = frame_from_messages(  # the map builder node receives
        robot, det_msg, seg_msg, region or detection.output_geometry
    )
    timings = {"pointcloud2_to_array": t_convert, **detection.timings}
    return Passage(cloud, received, detection, det_msg, seg_msg, frame, timings)
