"""The live Foxglove view: a WebSocket client subscribes to the server's channels and
decodes the messages it gets (protobuf, from the advertised schema).

The protocol is Foxglove's WebSocket protocol; foxglove-sdk 0.30 names it
``foxglove.sdk.v1`` (earlier servers: ``foxglove.websocket.v1``, same messages); the
client offers both."""

from __future__ import annotations

import asyncio
import base64
import json
import re
import struct
from typing import Any

import numpy as np
import pytest

from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _decoder(channel: dict[str, Any]) -> Any:
    """The protobuf message class of an advertised channel (schema: a FileDescriptorSet)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def _receive(port: int, topics: set[str], publish: Any, timeout: float = 20.0) -> dict:
    """Connect, subscribe to ``topics``, call ``publish()`` until each sent a message;
    return topic -> decoded message."""
    got: dict[str, Any] = {}
    async with websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=timeout, close_timeout=1
    ) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        channels: dict[int, dict[str, Any]] = {}
        subs: dict[int, dict[str, Any]] = {}
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while len(got) < len(topics):
            if loop.time() > deadline:
                raise TimeoutError(f"got {sorted(got)} of {sorted(topics)}")
            publish()
            try:
                raw = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            if isinstance(raw, str):
                msg = json.loads(raw)
                unknown = re.fullmatch(r"Unknown channel ID: (\d+)", msg.get("message", ""))
                if msg["op"] == "status" and unknown:
                    # the server advertised a channel a moment before it could take
                    # subscriptions to it (seen under load): subscribe again
                    await asyncio.sleep(0.2)
                    cid = int(unknown.group(1))
                    await ws.send(json.dumps({
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": k, "channelId": c["id"]} for k, c in subs.items()
                            if c["id"] == cid
                        ],
                    }))  # fmt: skip
                    continue
                if msg["op"] == "advertise":
                    new = [c for c in msg["channels"] if c["topic"] in topics]
                    for c in new:
                        channels[c["id"]] = c
                        subs[len(subs) + 1] = c
                    if new:
                        await ws.send(json.dumps({
                            "op": "subscribe",
                            "subscriptions": [
                                {"id": k, "channelId": c["id"]} for k, c in subs.items()
                                if c in new
                            ],
                        }))  # fmt: skip
                continue
            assert raw[0] == 0x01  # MessageData
            sub_id, _log_time = struct.unpack_from("<IQ", raw, 1)
            chan = subs[sub_id]
            got[chan["topic"]] = _decoder(chan).FromString(raw[13:])
    return got


def test_view_serves_map_cloud_boxes_and_tracks_to_a_websocket_client() -> None:
    from coopmap.ros.foxglove import FoxgloveView

    boxes = Boxes(
        np.array([0]),
        np.array([[2.0, 1.0, 0.0, 0.5, 0.4, 1.7, 0.3]]),
        score=np.array([0.9]),
    )
    occ = np.zeros((4, 6), np.int8)
    occ[0] = -1
    occ[3, 2] = 100
    rgb = np.full((4, 6, 3), 200, np.uint8)
    points = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32)
    tracks = boxes.with_(ids=np.array([7]), frame="map")

    with FoxgloveView(port=0) as view:
        assert view.port > 0

        def publish() -> None:
            view.publish_map(1.0, rgb, occ, 0.5, (-1.0, -2.0))
            view.publish_scan("r1", 1.0, points, Pose2D(1.0, 2.0, 0.5), 0.6)
            view.publish_detections("r1", 1.0, boxes)
            view.publish_tracks(1.0, tracks)

        topics = {"/map", "/r1/points", "/r1/detections", "/tracks", "/tf"}
        got = asyncio.run(asyncio.wait_for(_receive(view.port, topics, publish), 30))

    grid = got["/map"]
    assert grid.frame_id == "map" and grid.column_count == 6 and grid.cell_stride == 5
    cells = np.frombuffer(grid.data, np.uint8).reshape(4, 6, 5)
    assert sorted(np.unique(cells[..., 4].view(np.int8)).tolist()) == [-1, 0, 100]  # unknown kept
    assert grid.pose.position.x == pytest.approx(-1.0)
    cloud = got["/r1/points"]
    assert cloud.frame_id == "r1/sensor" and cloud.point_stride == 16
    assert np.frombuffer(cloud.data, np.float32).reshape(-1, 4) == pytest.approx(points)
    det = got["/r1/detections"].entities[0]
    assert det.frame_id == "r1/sensor" and det.texts[0].text == "person 0.90"
    assert det.cubes[0].size.x == pytest.approx(0.4)  # length along the heading
    assert got["/tracks"].entities[0].texts[0].text == "7 person"
    tf = got["/tf"].transforms[0]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "r1/sensor")
    assert tf.translation.z == pytest.approx(0.6)


def test_two_views_cannot_share_a_port() -> None:
    from coopmap.errors import CoopmapError
    from coopmap.ros.foxglove import FoxgloveView

    with FoxgloveView(port=0) as a, pytest.raises(CoopmapError, match=str(a.port)):
        FoxgloveView(port=a.port)


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_bridge_node_forwards_dds_topics_to_the_view(monkeypatch: pytest.MonkeyPatch) -> None:
    """A publisher node and the bridge node in one process over DDS (loopback, own domain);
    the WebSocket client gets the robot's markers as boxes and /map as a grid."""
    rclpy = pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
    import os
    import random
    import threading
    import time

    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import Image
    from visualization_msgs.msg import MarkerArray

    from coopmap.ros import qos
    from coopmap.ros.convert import boxes_to_markers, occupancy_to_grid, rgb_to_image
    from coopmap.ros.foxglove import FoxgloveView, bridge_node

    domain_id = random.Random(os.getpid() ^ time.time_ns()).randint(100, 200)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    boxes = Boxes(np.array([6]), np.array([[3.0, 0.0, 0.2, 0.6, 1.0, 1.1, 0.0]]))
    occ = np.zeros((4, 6), np.int8)
    occ[0] = -1
    contexts, executors = [], []
    with FoxgloveView(port=0) as view:
        try:
            for _ in range(2):
                ctx = rclpy.Context()
                rclpy.init(context=ctx, domain_id=domain_id)
                contexts.append(ctx)
            pub_node = rclpy.create_node("fake_system", context=contexts[0])
            bridge = bridge_node(view, ["r1"], {"r1": 0.6}, context=contexts[1])
            pubs = (
                pub_node.create_publisher(MarkerArray, "/r1/markers", qos.RELIABLE),
                pub_node.create_publisher(OccupancyGrid, "/map", qos.LATCHED),
                pub_node.create_publisher(Image, "/map_semantic", qos.RELIABLE),
            )
            for node, ctx in ((pub_node, contexts[0]), (bridge, contexts[1])):
                ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                threading.Thread(target=ex.spin, daemon=True).start()
                executors.append(ex)

            def publish() -> None:
                pubs[0].publish(boxes_to_markers(boxes, 1.0, "r1/sensor"))
                pubs[1].publish(occupancy_to_grid(occ, 0.5, (0.0, 0.0), 1.0))
                pubs[2].publish(rgb_to_image(np.zeros((4, 6, 3), np.uint8), 1.0, "map"))

            topics = {"/r1/detections", "/map"}
            got = asyncio.run(asyncio.wait_for(_receive(view.port, topics, publish, 120), 150))
        finally:
            for ex in executors:
                ex.shutdown()
            for ctx in contexts:
                rclpy.shutdown(context=ctx)
    entity = got["/r1/detections"].entities[0]
    assert entity.frame_id == "r1/sensor" and entity.texts[0].text == "cart 1.00"
    assert entity.cubes[0].size.x == pytest.approx(1.0)  # the box length
    cells = np.frombuffer(got["/map"].data, np.uint8).reshape(4, 6, 5)
    assert (cells[0, :, 4].view(np.int8) == -1).all()


def test_foxglove_sink_publishes_the_real_runs_scans_boxes_and_map(light_lidar: str) -> None:
    """`coopmap map --foxglove` observes the run: every tick's scans and the detections its
    builder got, and the map of that very builder after each step."""
    from coopmap.config import config_from_dict
    from coopmap.ros.foxglove import FoxgloveSink
    from coopmap.scenario import World, make_source, run_scenario
    from coopmap.scenario.config import ScenarioConfig

    class FakeView:
        def __init__(self) -> None:
            self.calls: list[tuple[str, Any]] = []

        def publish_scan(self, robot: str, stamp: float, *_: Any) -> None:
            self.calls.append(("scan", (robot, round(stamp, 3))))

        def publish_detections(self, robot: str, stamp: float, boxes: Boxes) -> None:
            self.calls.append(("detections", (robot, len(boxes))))

        def publish_builder(self, stamp: float, builder: Any) -> None:
            self.calls.append(("builder", builder))

    cfg = {
        "name": "tiny", "duration": 0.5,
        "hall": {"size_x": 10.0, "size_y": 8.0, "centre": [5.0, 0.0], "seed": 1},
        "robots": [{"name": "r1", "lidar": light_lidar,
                    "motion": {"type": "static", "pose": [1.0, 0.0, 0.0]}}],
        "actors": [{"name": "box", "class_name": "pallet_box",
                    "motion": {"type": "static", "pose": [4.0, 0.5, 0.0]}}],
    }  # fmt: skip
    view = FakeView()
    world = World(config_from_dict(ScenarioConfig, cfg))
    sink = FoxgloveSink(view, points_every=2)  # type: ignore[arg-type]
    result = run_scenario(world, make_source("oracle"), None, progress=False, observers=[sink])
    kinds = [k for k, _ in view.calls]
    assert kinds.count("scan") == 3 and kinds.count("detections") == 5  # ticks 0, 2, 4
    builders = [v for k, v in view.calls if k == "builder"]
    assert len(builders) == 5 and all(b is result.builder for b in builders)
