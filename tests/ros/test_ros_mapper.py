"""The map-builder node in-process: no single message or cycle stops it (issue 16)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
pytestmark = pytest.mark.ros

from coopmap.boxes import Boxes  # noqa: E402
from coopmap.geometry import Pose2D  # noqa: E402
from coopmap.ros import convert  # noqa: E402

POSE = Pose2D(0.0, 3.0, 0.0)


@pytest.fixture
def node():  # type: ignore[no-untyped-def]
    import rclpy
    from rclpy.context import Context

    from coopmap.ros.mapper_node import MapperNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=97)  # its own context and domain: nothing leaks out
    n = MapperNode(robots=["r1"], map_size=[12.0, 8.0], map_origin=[-1.0, -1.0], context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _messages(stamp: float, boxes: Boxes, class_map: np.ndarray):  # type: ignore[no-untyped-def]
    det = convert.detections_to_pose_array(POSE, boxes, stamp, "r1/sensor")
    seg = convert.class_map_to_image(class_map, stamp, "r1/sensor")
    return det, seg


def _pallet(w: float = 0.8, length: float = 1.2) -> Boxes:
    return Boxes([3], [[5.0, 0.0, 0.0, w, length, 1.0, 0.0]], [0.9], frame="sensor")


def test_bad_messages_are_dropped_counted_and_the_node_goes_on(node) -> None:  # type: ignore[no-untyped-def]
    from sensor_msgs.msg import Image

    det_cb, seg_cb = node._callback("r1", "detections"), node._callback("r1", "segmentation")
    cm = np.zeros((152, 152), np.uint8)
    # a 0 x 0 mono8 image
    det, _ = _messages(0.0, _pallet(), cm)
    empty = Image(height=0, width=0, encoding="mono8", step=0, data=[])
    empty.header.stamp = det.header.stamp
    det_cb(det)
    seg_cb(empty)
    # a detection of 1e4 m and one of 1e9 m
    for k, size in enumerate((1e4, 1e9)):
        det, seg = _messages(0.1 * (k + 1), _pallet(size, size), cm)
        det_cb(det)
        seg_cb(seg)
    # something that is not a message at all
    det_cb(object())
    for k in range(5):  # good frames
        det, seg = _messages(0.3 + 0.1 * k, _pallet(), cm)
        det_cb(det)
        seg_cb(seg)
    node.cycle()
    diag = node.diagnostics()
    assert diag["dropped"]["r1 segmentation"] == 1
    assert diag["dropped"]["/r1/detections error"] == 1
    assert diag["builder"]["dropped_bad_size"] == 2
    assert diag["frames_in"]["r1"] == 7
    assert node.builder.render("occupancy").shape == node.builder.static_map.shape
    assert json.loads(json.dumps(diag)) == diag


def test_an_error_in_a_cycle_is_caught_and_counted(node, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    def boom(mode: str) -> None:
        raise RuntimeError("render failed")

    monkeypatch.setattr(node.builder, "render", boom)
    node.cycle()
    node.cycle()
    assert node.dropped["cycle error"] == 2
