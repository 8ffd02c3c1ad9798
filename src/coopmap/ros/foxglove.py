"""Live view in Foxglove: a Foxglove WebSocket server with the map, clouds, boxes, tracks.

:class:`FoxgloveView` serves the running system over the Foxglove WebSocket protocol
(subprotocol ``foxglove.sdk.v1`` of the ``foxglove-sdk`` package, formerly
``foxglove.websocket.v1``; no ROS tools needed): open
Foxglove, *Open connection* -> ``ws://127.0.0.1:8765``, add a 3D panel with display frame
``map``. Topics (foxglove schemas, JSON-free protobuf encoding chosen by the SDK):

==========================  ======================  =======================================
topic                       schema                  content
==========================  ======================  =======================================
``/map``                    foxglove.Grid           the fused semantic map: ``red``,
                                                    ``green``, ``blue``, ``alpha`` (class
                                                    colours over the static map) and
                                                    ``occupancy`` (int8, -1 / 0 / 100, the
                                                    OccupancyGrid values), frame ``map``
``/tf``                     foxglove.FrameTransforms  map -> ``<robot>/sensor`` per scan
``/<robot>/points``         foxglove.PointCloud     the scan (x, y, z, intensity float32),
                                                    frame ``<robot>/sensor``
``/<robot>/detections``     foxglove.SceneUpdate    a cube per box (class colour) and its
                                                    label (class, score), sensor frame
``/tracks``                 foxglove.SceneUpdate    the instance table: cube + "<id>
                                                    <class>" per instance, frame ``map``
==========================  ======================  =======================================

The view is a sink: nothing it does feeds back into the system. :class:`FoxgloveSink`
is an observer of a scenario run (:mod:`coopmap.scenario.observers`), so
``coopmap map --foxglove`` publishes every tick of the real run (its scans, the
detections its builder gets, that builder's map and tracks); ``coopmap ros launch
--foxglove`` bridges the DDS topics with :func:`bridge_node`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np

from coopmap.boxes import Boxes
from coopmap.classes import CLASSES
from coopmap.errors import CoopmapError
from coopmap.geometry import Pose2D

__all__ = ["DEFAULT_PORT", "FoxgloveSink", "FoxgloveView", "bridge_node", "foxglove_available"]

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""


def foxglove_available() -> bool:
    """True when the ``foxglove-sdk`` package is installed (the ``[ros]`` extra)."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        return False
    return True


def _need_foxglove() -> Any:
    try:
        import foxglove
    except ImportError:
        raise CoopmapError(
            "--foxglove needs the foxglove-sdk package: pip install -e '.[ros]' "
            "(or pip install foxglove-sdk)"
        ) from None
    return foxglove


def _stamp(m: Any, t: float) -> Any:
    sec = math.floor(t)
    return m.Timestamp(sec=sec, nsec=min(round((t - sec) * 1e9), 999_999_999))


def _quat(m: Any, yaw: float) -> Any:
    return m.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(m: Any, x: float, y: float, z: float, yaw: float = 0.0) -> Any:
    return m.Pose(position=m.Vector3(x=x, y=y, z=z), orientation=_quat(m, yaw))


def _color(m: Any, rgb: Sequence[int], a: float) -> Any:
    return m.Color(r=rgb[0] / 255, g=rgb[1] / 255, b=rgb[2] / 255, a=a)


class FoxgloveView:
    """A Foxglove WebSocket server publishing coopmap's live state (see the module doc).

    Args:
        host: address to bind (``127.0.0.1``: this machine only; ``0.0.0.0``: the network).
        port: TCP port; 0 picks a free one (read it back from :attr:`port`).
        name: the server's name as Foxglove shows it.

    Raises:
        CoopmapError: foxglove-sdk is not installed, or the server cannot start.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "coopmap"):
        fg = _need_foxglove()
        from foxglove import channels

        self._m = fg.messages
        self._ch = channels
        self._ctx = fg.Context()
        try:
            self.server = fg.start_server(name=name, host=host, port=port, context=self._ctx)
        except Exception as err:  # the SDK raises its own error types
            raise CoopmapError(
                f"cannot start the Foxglove server on {host}:{port}: {err}"
            ) from None
        self.host = host
        self._map = channels.GridChannel("/map", context=self._ctx)
        self._tf = channels.FrameTransformsChannel("/tf", context=self._ctx)
        self._tracks = channels.SceneUpdateChannel("/tracks", context=self._ctx)
        self._points: dict[str, Any] = {}
        self._dets: dict[str, Any] = {}

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        """``ws://host:port`` for Foxglove's *Open connection*."""
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> FoxgloveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------------ topics
    def _scene_channel(self, topic: str) -> Any:
        ch = self._dets.get(topic)
        if ch is None:
            ch = self._dets[topic] = self._ch.SceneUpdateChannel(topic, context=self._ctx)
        return ch

    def publish_map(
        self,
        stamp: float,
        semantic_rgb: np.ndarray,
        occupancy: np.ndarray,
        resolution: float,
        origin: tuple[float, float],
    ) -> None:
        """``/map``: (rows, cols, 3) uint8 class colours and (rows, cols) int8 OccupancyGrid
        values, row 0 at the map's smallest y (the OccupancyGrid order), resolution m/cell,
        origin (x, y) m of cell (0, 0)'s corner in frame ``map``."""
        m = self._m
        rgb = np.asarray(semantic_rgb, np.uint8)
        occ = np.asarray(occupancy, np.int8)
        if rgb.shape[:2] != occ.shape or rgb.ndim != 3:
            raise CoopmapError(f"map shapes differ: rgb {rgb.shape}, occupancy {occ.shape}")
        rows, cols = occ.shape
        cells = np.empty((rows, cols, 5), np.uint8)
        cells[..., :3] = rgb
        cells[..., 3] = np.where(occ == 0, 90, 230)  # free space light, the rest solid
        cells[..., 4] = occ.view(np.uint8)
        u8, i8 = m.PackedElementFieldNumericType.Uint8, m.PackedElementFieldNumericType.Int8
        fields = [
            m.PackedElementField(name=n, offset=k, type=u8)
            for k, n in enumerate(("red", "green", "blue", "alpha"))
        ]
        fields.append(m.PackedElementField(name="occupancy", offset=4, type=i8))
        self._map.log(
            m.Grid(
                timestamp=_stamp(m, stamp),
                frame_id="map",
                pose=_pose(m, float(origin[0]), float(origin[1]), 0.0),
                column_count=cols,
                cell_size=m.Vector2(x=float(resolution), y=float(resolution)),
                row_stride=cols * 5,
                cell_stride=5,
                fields=fields,
                data=cells.tobytes(),
            )
        )

    def publish_scan(
        self, robot: str, stamp: float, points: np.ndarray, pose: Pose2D, sensor_height: float
    ) -> None:
        """``/tf`` map -> ``<robot>/sensor`` and ``/<robot>/points``: (N, 4) float32 points
        ``[x, y, z, intensity]`` in the sensor frame (m)."""
        m = self._m
        frame = f"{robot}/sensor"
        self._tf.log(
            m.FrameTransforms(
                transforms=[
                    m.FrameTransform(
                        timestamp=_stamp(m, stamp),
                        parent_frame_id="map",
                        child_frame_id=frame,
                        translation=m.Vector3(x=pose.x, y=pose.y, z=float(sensor_height)),
                        rotation=_quat(m, pose.yaw),
                    )
                ]
            )
        )
        ch = self._points.get(robot)
        if ch is None:
            ch = self._points[robot] = self._ch.PointCloudChannel(
                f"/{robot}/points", context=self._ctx
            )
        pts = np.ascontiguousarray(np.asarray(points, np.float32)[:, :4])
        f32 = m.PackedElementFieldNumericType.Float32
        fields = [
            m.PackedElementField(name=n, offset=4 * k, type=f32)
            for k, n in enumerate(("x", "y", "z", "intensity"))
        ]
        ch.log(
            m.PointCloud(
                timestamp=_stamp(m, stamp),
                frame_id=frame,
                pose=_pose(m, 0.0, 0.0, 0.0),
                point_stride=16,
                fields=fields,
                data=pts.tobytes(),
            )
        )

    def _entities(
        self, boxes: Boxes, stamp: float, frame: str, texts: Sequence[str], prefix: str
    ) -> Any:
        m = self._m
        entities = []
        for k in range(len(boxes)):
            x, y, z, w, l, h, yaw = (float(v) for v in boxes.params[k])  # noqa: E741
            color = CLASSES[int(boxes.cls[k])].color
            entities.append(
                m.SceneEntity(
                    timestamp=_stamp(m, stamp),
                    frame_id=frame,
                    id=f"{prefix}{k}",
                    lifetime=m.Duration(sec=0, nsec=500_000_000),
                    cubes=[
                        m.CubePrimitive(
                            pose=_pose(m, x, y, z, yaw),
                            size=m.Vector3(x=max(l, 1e-3), y=max(w, 1e-3), z=max(h, 1e-3)),
                            color=_color(m, color, 0.6),
                        )
                    ],
                    texts=[
                        m.TextPrimitive(
                            pose=_pose(m, x, y, z + h / 2 + 0.3),
                            billboard=True,
                            font_size=14.0,
                            scale_invariant=True,
                            color=_color(m, (255, 255, 255), 1.0),
                            text=texts[k],
                        )
                    ],
                )
            )
        return m.SceneUpdate(entities=entities)

    def publish_detections(self, robot: str, stamp: float, boxes: Boxes) -> None:
        """``/<robot>/detections``: the robot's boxes (sensor frame) as cubes + labels."""
        ch = self._scene_channel(f"/{robot}/detections")
        texts = [
            f"{CLASSES[int(c)].name} {float(s):.2f}"
            for c, s in zip(boxes.cls, boxes.score, strict=True)
        ]
        ch.log(self._entities(boxes, stamp, f"{robot}/sensor", texts, f"{robot}/"))

    def publish_tracks(
        self, stamp: float, tracks: Boxes, labels: Sequence[str] | None = None
    ) -> None:
        """``/tracks``: the instance table (Boxes with ids, map frame) as cubes + id labels."""
        texts = list(labels) if labels is not None else [
            f"{int(i)} {CLASSES[int(c)].name}" for i, c in zip(tracks.ids, tracks.cls, strict=True)
        ]  # fmt: skip
        self._tracks.log(self._entities(tracks, stamp, "map", texts, "track/"))

    def publish_markers(self, topic: str, markers: Any) -> None:
        """A ``visualization_msgs/MarkerArray`` (CUBE and TEXT_VIEW_FACING markers, as
        :func:`coopmap.ros.convert.boxes_to_markers` / ``tracks_to_markers`` write them) as
        a SceneUpdate on ``topic``: one entity per cube, its text attached when the text
        marker sits above it (same id + 1, or the same index in a ``_labels`` namespace)."""
        m = self._m
        ch = self._scene_channel(topic)
        cubes = [k for k in markers.markers if k.type == 1 and k.action == 0]  # CUBE, ADD
        texts = {(k.ns.removesuffix("_labels").removesuffix("_ids"), k.id): k
                 for k in markers.markers if k.type == 9 and k.action == 0}  # fmt: skip
        entities = []
        for c in cubes:
            t = texts.get((c.ns, c.id)) or texts.get((c.ns.removesuffix("s"), c.id + 1))
            stamp = c.header.stamp.sec + 1e-9 * c.header.stamp.nanosec
            p, q = c.pose.position, c.pose.orientation
            pose = m.Pose(
                position=m.Vector3(x=p.x, y=p.y, z=p.z),
                orientation=m.Quaternion(x=q.x, y=q.y, z=q.z, w=q.w),
            )
            col = c.color
            text = []
            if t is not None:
                tp = t.pose.position
                text = [
                    m.TextPrimitive(
                        pose=_pose(m, tp.x, tp.y, tp.z), billboard=True, font_size=14.0,
                        scale_invariant=True, color=_color(m, (255, 255, 255), 1.0), text=t.text,
                    )
                ]  # fmt: skip
            entities.append(
                m.SceneEntity(
                    timestamp=_stamp(m, stamp),
                    frame_id=c.header.frame_id,
                    id=f"{c.ns}/{c.id}",
                    lifetime=m.Duration(sec=0, nsec=500_000_000),
                    cubes=[
                        m.CubePrimitive(
                            pose=pose,
                            size=m.Vector3(x=c.scale.x, y=c.scale.y, z=c.scale.z),
                            color=m.Color(r=col.r, g=col.g, b=col.b, a=col.a),
                        )
                    ],
                    texts=text,
                )
            )
        ch.log(m.SceneUpdate(entities=entities))

    def publish_builder(self, stamp: float, builder: Any) -> None:
        """``/map`` and ``/tracks`` from a :class:`coopmap.mapping.MapBuilder`."""
        from coopmap.mapping import instances_to_boxes

        smap = builder.static_map
        self.publish_map(
            stamp,
            builder.render("semantic"),
            builder.render("occupancy"),
            smap.resolution,
            (float(smap.origin[0]), float(smap.origin[1])),
        )
        inst = list(builder.instances)
        labels = [
            i.robot if i.is_robot and i.robot else f"{i.id} {CLASSES[i.cls].name}" for i in inst
        ]
        self.publish_tracks(stamp, instances_to_boxes(inst), labels)


class FoxgloveSink:
    """A run observer that publishes every tick of the run to a :class:`FoxgloveView`.

    For :func:`coopmap.scenario.run_scenario` (``observers=[FoxgloveSink(view)]``): per
    tick every robot's scan (``/tf`` + ``/<robot>/points``, every ``points_every`` ticks)
    and the detections it sent the builder (``/<robot>/detections``), then -- when the
    run's builder stepped -- the map and tracks of that very builder (``/map``,
    ``/tracks``). Read-only: the run scores the same with or without it.

    Args:
        view: the server.
        points_every: ticks between published clouds (1: every scan, ~1 MB each).
    """

    def __init__(self, view: FoxgloveView, points_every: int = 1) -> None:
        self.view = view
        self.points_every = max(1, int(points_every))

    def on_tick(self, event: Any) -> None:
        """Publish the tick's scans, detections and (after a step) the builder's map."""
        tick, view = event.tick, self.view
        heights = {r.name: r.sensor_height for r in event.world.config.robots}
        for scan, frame in zip(tick.scans, event.frames, strict=True):
            if tick.index % self.points_every == 0:
                view.publish_scan(
                    scan.robot, scan.stamp, scan.points, scan.pose, heights[scan.robot]
                )
            view.publish_detections(scan.robot, scan.stamp, frame.detections)
        if event.steps:
            view.publish_builder(event.steps[-1], event.builder)

    def on_finish(self, result: Any) -> None:
        """Nothing to add (the caller closes the view)."""


class _Bridge:
    """The bridge node's callbacks: DDS messages in, the view's topics out (no rclpy)."""

    def __init__(self, view: FoxgloveView, heights: dict[str, float]) -> None:
        self.view, self.heights = view, heights
        self.poses: dict[str, Pose2D] = {}
        self.grid: tuple[np.ndarray, float, tuple[float, float]] | None = None

    def pose(self, robot: str, msg: Any) -> None:
        from coopmap.ros.convert import pose_stamped_to_pose2d

        self.poses[robot] = pose_stamped_to_pose2d(msg)[1]

    def cloud(self, robot: str, msg: Any) -> None:
        from coopmap.io.pointcloud2 import pointcloud2_to_array
        from coopmap.messages import stamp_to_sec

        pose = self.poses.get(robot)
        if pose is not None:
            points = pointcloud2_to_array(msg)
            stamp = stamp_to_sec(msg.header.stamp)
            self.view.publish_scan(robot, stamp, points, pose, self.heights.get(robot, 0.0))

    def occupancy(self, msg: Any) -> None:
        from coopmap.ros.convert import grid_to_occupancy

        self.grid = grid_to_occupancy(msg)

    def semantic(self, msg: Any) -> None:
        from coopmap.messages import image_to_rgb, stamp_to_sec

        rgb = image_to_rgb(msg)
        if self.grid is not None and self.grid[0].shape == rgb.shape[:2]:
            occ, res, origin = self.grid
            self.view.publish_map(stamp_to_sec(msg.header.stamp), rgb, occ, res, origin)


def bridge_node(
    view: FoxgloveView,
    robots: Sequence[str],
    heights: dict[str, float] | None = None,
    context: Any = None,
) -> Any:
    """An rclpy node that forwards the running system's DDS topics to ``view``.

    Subscribes ``/<robot>/points`` + ``/<robot>/pose`` (-> ``/tf`` and the clouds),
    ``/<robot>/markers`` (-> ``/<robot>/detections``), ``/map`` + ``/map_semantic``
    (-> ``/map``) and ``/tracks``. ``heights``: each sensor's height above the floor (m)
    for the transforms (0 where unknown); ``context``: the rclpy context (None: the
    global one). Call after ``rclpy.init()``; spin it.
    """
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import Image, PointCloud2
    from visualization_msgs.msg import MarkerArray

    from coopmap.ros import qos

    bridge = _Bridge(view, dict(heights or {}))
    node = rclpy.create_node("coopmap_foxglove", context=context)
    subscribe = node.create_subscription
    for r in robots:
        subscribe(PointCloud2, f"/{r}/points", partial(bridge.cloud, r), qos.SENSOR_LATEST)
        subscribe(PoseStamped, f"/{r}/pose", partial(bridge.pose, r), qos.RELIABLE)
        markers = partial(view.publish_markers, f"/{r}/detections")
        subscribe(MarkerArray, f"/{r}/markers", markers, qos.RELIABLE)
    subscribe(OccupancyGrid, "/map", bridge.occupancy, qos.LATCHED)
    subscribe(Image, "/map_semantic", bridge.semantic, qos.RELIABLE)
    subscribe(MarkerArray, "/tracks", partial(view.publish_markers, "/tracks"), qos.RELIABLE)
    return node
