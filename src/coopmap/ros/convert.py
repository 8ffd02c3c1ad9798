"""Conversions between ROS 2 messages (rclpy classes) and coopmap's core types.

Every function here is pure: it builds or reads a message and touches no node. The
paper's encodings of one robot's detections (``geometry_msgs/PoseArray``) and class map
(``sensor_msgs/Image`` mono8), images, stamps and poses live in the core module
:mod:`coopmap.messages` (importable without ROS; rclpy or rosbags message classes) and
are re-exported here with their rclpy defaults; this module adds what only the ROS side
needs:

* ``geometry_msgs/PoseStamped`` of a robot's pose;
* ``nav_msgs/OccupancyGrid``: values -1 unknown, 0 free, 100 occupied; row index along
  the map's y, column along its x, origin = the corner of cell (0, 0);
* ``visualization_msgs/MarkerArray`` of detections and tracks (CUBE + TEXT).

Readers validate what they get and raise :class:`MessageError` naming the bad value, so
that a node can log it once and skip the message.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped, Vector3
from nav_msgs.msg import MapMetaData, OccupancyGrid
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from coopmap.boxes import Boxes
from coopmap.classes import CLASSES
from coopmap.geometry import Pose2D
from coopmap.messages import (
    MessageError,
    class_map_to_image,
    detections_to_pose_array,
    image_to_class_map,
    image_to_rgb,
    make_header,
    pose2d_to_pose,
    pose_array_to_detections,
    pose_to_pose2d,
    rgb_to_image,
    sec_to_stamp,
    stamp_to_sec,
)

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


# stamps -------------------------------------------------------------------------------
def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds (the bag timestamp unit)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


# poses --------------------------------------------------------------------------------
def pose2d_to_pose_stamped(pose: Pose2D, stamp: float | Time, frame_id: str = "map") -> PoseStamped:
    """Planar pose in ``frame_id`` -> ``geometry_msgs/PoseStamped``."""
    return PoseStamped(header=make_header(stamp, frame_id), pose=pose2d_to_pose(pose))


def pose_stamped_to_pose2d(msg: Any) -> tuple[float, Pose2D]:
    """``geometry_msgs/PoseStamped`` -> (stamp s, planar pose)."""
    return stamp_to_sec(msg.header.stamp), pose_to_pose2d(msg.pose)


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


def _marker(
    header: Header, ns: str, mid: int, kind: int, pose: Any, scale: Vector3, color: ColorRGBA,
    lifetime: float, text: str = "",
) -> Marker:  # fmt: skip
    """One ADD marker of type ``kind`` (CUBE, TEXT_VIEW_FACING)."""
    return Marker(
        header=header, ns=ns, id=mid, type=kind, action=Marker.ADD, pose=pose, scale=scale,
        color=color, text=text, lifetime=_duration(lifetime),
    )  # fmt: skip


def _cube(
    header: Header, ns: str, mid: int, cls_id: int, params: np.ndarray, lifetime: float
) -> Marker:
    """A CUBE of box ``params`` (x scale: the length along the heading), class colour."""
    x, y, z, w, l, h, yaw = (float(v) for v in params)  # noqa: E741
    pose = pose2d_to_pose(Pose2D(x, y, yaw), z=z)
    scale = Vector3(x=max(l, 1e-3), y=max(w, 1e-3), z=max(h, 1e-3))
    return _marker(header, ns, mid, Marker.CUBE, pose, scale, _color(cls_id, 0.6), lifetime)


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
    pose = pose2d_to_pose(Pose2D(x, y, 0.0), z=z + h / 2 + 0.3)
    white = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    scale = Vector3(x=0.0, y=0.0, z=0.3)
    return _marker(header, ns, mid, Marker.TEXT_VIEW_FACING, pose, scale, white, lifetime, text)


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
        text = labels[i] if labels is not None else f"{tid} {CLASSES[c].name}"
        markers.append(_text(header, "track_ids", 2 * tid + 1, p, text, lifetime))
    return MarkerArray(markers=markers)
