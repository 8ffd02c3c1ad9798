"""Message conversions, the stamp synchroniser and bags (no ROS graph needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
pytestmark = pytest.mark.ros

from coopmap.boxes import Boxes  # noqa: E402
from coopmap.geometry import Pose2D  # noqa: E402
from coopmap.ros import convert  # noqa: E402
from coopmap.ros.convert import MessageError  # noqa: E402
from coopmap.ros.sync import StampSync  # noqa: E402


def _boxes() -> Boxes:
    return Boxes(
        np.array([0, 9, 6]),
        np.array(
            [
                [1.0, 2.0, 0.1, 0.5, 0.35, 1.75, 0.3],
                [4.5, -1.0, 0.0, 0.67, 0.76, 0.5, -2.0],
                [8.0, 3.0, 0, 0.6, 1.0, 1.16, 3.0],
            ]
        ),
        np.array([0.9, 0.5, 0.31], np.float32),
    )


def test_pose_array_round_trip_in_the_papers_encoding() -> None:
    boxes, pose = _boxes(), Pose2D(3.0, -5.0, 2.0944)
    msg = convert.detections_to_pose_array(pose, boxes, 12.25, "r2/sensor")
    # poses[0] is the robot; then position.z = class, orientation = (conf, w, l, yaw)
    assert (msg.poses[0].position.x, msg.poses[0].position.y) == (3.0, -5.0)
    assert msg.poses[2].position.z == 9 and msg.poses[2].orientation.y == pytest.approx(0.67)
    assert msg.poses[2].orientation.z == pytest.approx(0.76) and msg.poses[
        2
    ].orientation.w == pytest.approx(-2.0)
    assert msg.poses[1].orientation.x == pytest.approx(0.9)
    stamp, pose2, back = convert.pose_array_to_detections(msg)
    assert stamp == pytest.approx(12.25) and back.frame == "r2/sensor"
    assert pose2.x == pose.x and pose2.y == pose.y and pose2.yaw == pytest.approx(pose.yaw)
    np.testing.assert_array_equal(back.cls, boxes.cls)
    np.testing.assert_allclose(back.score, boxes.score, atol=1e-7)
    cols = [0, 1, 3, 4, 6]  # x, y, w, l, yaw are carried; z and h are not
    np.testing.assert_allclose(back.params[:, cols], boxes.params[:, cols], atol=1e-12)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("z", 14.0, "class ids"),
        ("z", 2.5, "class id \\+ 0\\.25 x direction doubt"),  # a fraction above 0.25
        ("ox", 1.5, "confidences"),
        ("oy", 0.0, "sizes"),
        ("x", math.nan, "non-finite"),
    ],
)
def test_bad_pose_arrays_raise(field: str, value: float, match: str) -> None:
    msg = convert.detections_to_pose_array(Pose2D(), _boxes(), 1.0, "s")
    p = msg.poses[1]
    target = {
        "z": (p.position, "z"),
        "x": (p.position, "x"),
        "ox": (p.orientation, "x"),
        "oy": (p.orientation, "y"),
    }[field]
    setattr(target[0], target[1], value)
    with pytest.raises(MessageError, match=match):
        convert.pose_array_to_detections(msg)
    msg.poses = []
    with pytest.raises(MessageError, match="poses\\[0\\] must be the robot"):
        convert.pose_array_to_detections(msg)


def test_class_map_image_round_trip_and_size_checks() -> None:
    cm = np.random.default_rng(0).integers(0, 15, (152, 152), dtype=np.uint8)
    msg = convert.class_map_to_image(cm, 3.5, "r1/sensor")
    assert (msg.encoding, msg.height, msg.width, msg.step) == ("mono8", 152, 152, 152)
    np.testing.assert_array_equal(convert.image_to_class_map(msg, (152, 152)), cm)
    with pytest.raises(MessageError, match="must be 80 x 80, got 152 x 152"):
        convert.image_to_class_map(msg, (80, 80))
    msg.height = 151
    with pytest.raises(MessageError, match="size mismatch"):
        convert.image_to_class_map(msg)
    bad = convert.class_map_to_image(np.full((4, 4), 15, np.uint8), 0.0, "s")
    with pytest.raises(MessageError, match=r"0\.\.14 or be 255 \(obstacle\), got 15"):
        convert.image_to_class_map(bad)
    rgb = np.random.default_rng(1).integers(0, 255, (7, 5, 3), dtype=np.uint8)
    np.testing.assert_array_equal(convert.image_to_rgb(convert.rgb_to_image(rgb, 0.0, "map")), rgb)


def test_occupancy_grid_round_trip() -> None:
    occ = np.random.default_rng(2).choice(np.array([-1, 0, 100], np.int8), (30, 40))
    msg = convert.occupancy_to_grid(occ, 0.05, (-1.0, 2.0), 4.0)
    assert (msg.info.width, msg.info.height) == (40, 30)  # width = columns along x
    back, res, origin = convert.grid_to_occupancy(msg)
    np.testing.assert_array_equal(back, occ)
    assert res == pytest.approx(0.05) and origin == (-1.0, 2.0)


def test_stamps_and_markers() -> None:
    for t in (0.0, 1.1, 12345.000000001):
        assert convert.stamp_to_sec(convert.sec_to_stamp(t)) == pytest.approx(t, abs=1e-9)
    markers = convert.boxes_to_markers(_boxes(), 1.0, "r1/sensor")
    assert markers.markers[0].action == markers.markers[0].DELETEALL and len(markers.markers) == 7
    texts = [m for m in markers.markers if m.type == m.TEXT_VIEW_FACING]  # one label per cube
    assert len(texts) == 3 and texts[0].text.startswith("person ")
    cube = markers.markers[2]
    assert (cube.scale.x, cube.scale.y) == (pytest.approx(0.76), pytest.approx(0.67))  # x = length
    tracks = convert.tracks_to_markers(_boxes().with_(ids=np.array([4, 7, 9]), frame="map"), 1.0)
    assert [m.text for m in tracks.markers if m.text] == ["4 person", "7 rbkairos", "9 cart"]


def test_stamp_sync_pairs_by_nearest_stamp_within_slop() -> None:
    sync = StampSync(("a", "b"), slop=0.02)
    assert sync.add("a", 1.0, "a1") is None
    assert sync.add("a", 1.1, "a2") is None
    assert sync.add("b", 1.105, "b2") == (1.105, {"b": "b2", "a": "a2"})  # a1 is dropped: older
    assert sync.add("b", 1.0, "b1") is None  # its partner is gone
    assert sync.add("b", 1.3, "b3") is None
    assert sync.add("a", 1.25, "a3") is None  # 0.05 > slop
    assert sync.add("a", 1.31, "a4") == (1.31, {"a": "a4", "b": "b3"})
    with pytest.raises(ValueError, match="slop must be >= 0"):
        StampSync(("a", "b"), slop=-1)
