"""The message path (coopmap.messages): Boxes + class map -> PoseArray + Image -> RobotFrame
gives back the input within float tolerance, with the rosbags classes (no ROS install)
and the rclpy ones; a scan -> PointCloud2 -> detector -> RobotFrame; bad messages name
their part."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import OBSTACLE
from coopmap.geometry import Pose2D
from coopmap.messages import (
    MessageError,
    Passage,
    cloud_to_points,
    encode_detection,
    frame_from_messages,
    message_path,
)

REGION = BEVGeometry().downsampled(4)
POSE = Pose2D(3.0, -2.0, 2.5)
MSG_TYPES = ["rosbags", pytest.param("rclpy", marks=pytest.mark.ros)]


def _boxes() -> Boxes:
    params = [
        [2.0, 1.0, -0.2, 0.6, 0.5, 1.7, 0.3],  # person
        [6.5, -3.0, 0.1, 1.2, 0.8, 0.4, -3.0],  # pallet box
        [9.0, 4.5, 0.0, 0.67, 0.76, 0.7, math.pi - 0.01],  # rbkairos
    ]
    return Boxes([0, 3, 9], params, [0.9, 0.35, 0.61], frame="sensor", yaw_conf=[0.8, 0.0, 1.0])


def _class_map() -> np.ndarray:
    cm = np.zeros(REGION.shape, np.uint8)
    cm[10:20, 30:45] = 1
    cm[60:, :5] = 14
    cm[40:44, 70:] = OBSTACLE  # returns the head calls background
    return cm


def _need(msg_type: str) -> None:
    if msg_type == "rclpy":
        pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")


@pytest.mark.parametrize("msg_type", MSG_TYPES)
def test_boxes_and_class_map_survive_the_messages(msg_type: Any) -> None:
    _need(msg_type)
    boxes, cm = _boxes(), _class_map()
    det, seg = encode_detection(POSE, boxes, cm, 12.345678901, "r1/sensor", msg_type)
    assert type(det).__module__.startswith("rosbags" if msg_type == "rosbags" else "geometry")
    frame = frame_from_messages("r1", det, seg, REGION, robot_class=9, robot_dims=(0.67, 0.76))
    assert frame.robot == "r1" and frame.stamp == pytest.approx(12.345678901, abs=1e-9)
    assert frame.pose.as_tuple() == pytest.approx(POSE.as_tuple())
    assert frame.geometry == REGION
    np.testing.assert_array_equal(frame.class_map, cm)
    got = frame.detections
    assert got.frame == "sensor"
    np.testing.assert_array_equal(got.cls, boxes.cls)
    np.testing.assert_allclose(got.score, boxes.score, atol=1e-6)
    np.testing.assert_allclose(got.params[:, [0, 1, 3, 4]], boxes.params[:, [0, 1, 3, 4]])
    np.testing.assert_allclose(got.params[:, 6], boxes.params[:, 6])  # already in (-pi, pi]
    assert (got.params[:, 2] == 0).all()  # z is not carried; h is the class's nominal one
    np.testing.assert_allclose(got.yaw_conf, boxes.yaw_conf, atol=1e-6)
    frame.validate()  # what the builder checks


def test_direction_confidence_rides_in_position_z_and_old_readers_still_get_the_class() -> None:
    boxes = _boxes().with_(yaw_conf=np.array([0.0, 0.37, 1.0], np.float32))
    det, seg = encode_detection(POSE, boxes, _class_map(), 1.0, "r1/sensor", "rosbags")
    z = [p.position.z for p in det.poses[1:]]
    assert z == pytest.approx([0.25, 3 + 0.25 * 0.63, 9.0])
    assert [round(v) for v in z] == [int(v) for v in z] == [0, 3, 9]  # the paper's reader
    for p in det.poses[1:]:  # the paper's encoding (integer class ids): a sure direction
        p.position.z = float(round(p.position.z))
    np.testing.assert_array_equal(frame_from_messages("r1", det, seg).detections.yaw_conf, 1.0)
    det.poses[2].position.z = 3.3  # a fraction no encoder writes
    with pytest.raises(MessageError, match=r"class id \+ 0\.25 x direction doubt .*3\.3"):
        frame_from_messages("r1", det, seg)


def test_rosbags_messages_read_back_as_rclpy_ones_decode_alike() -> None:
    """rosbags CDR bytes deserialised by rclpy decode to the same frame as rclpy's own."""
    pytest.importorskip("rclpy", reason="ROS 2 wheels not installed")
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import Image

    ts = get_typestore(Stores.ROS2_KILTED)
    det, seg = encode_detection(POSE, _boxes(), _class_map(), 1.5, "r1/sensor", "rosbags")
    det = deserialize_message(
        bytes(ts.serialize_cdr(det, "geometry_msgs/msg/PoseArray")), PoseArray
    )
    seg = deserialize_message(bytes(ts.serialize_cdr(seg, "sensor_msgs/msg/Image")), Image)
    a = frame_from_messages("r1", det, seg, REGION)
    b = frame_from_messages(
        "r1", *encode_detection(POSE, _boxes(), _class_map(), 1.5, "r1/sensor", "rclpy"), REGION
    )
    assert a.stamp == b.stamp and a.pose == b.pose
    np.testing.assert_array_equal(a.detections.params, b.detections.params)
    np.testing.assert_array_equal(a.class_map, b.class_map)


class FakeDetector:
    """Returns fixed boxes and class map, records the points it got."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def __call__(self, points: np.ndarray) -> Any:
        self.seen.append(points)
        return SimpleNamespace(
            boxes=_boxes(),
            class_map=_class_map(),
            segmentation=_class_map(),  # as published (its OBSTACLE cells included)
            output_geometry=REGION,
            timings={"filter": 0.001, "bev": 0.002},
        )


def test_message_path_from_scan_to_frame() -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform(-5, 5, (500, 4)).astype(np.float32)
    points[:, 3] = rng.uniform(0, 1, 500)
    detector = FakeDetector()
    p = message_path(detector, "kairos_1", points, POSE, 3.2, msg_type="rosbags")
    assert isinstance(p, Passage)
    np.testing.assert_array_equal(detector.seen[0], points)  # what the detector node reads
    assert p.cloud.header.frame_id == "kairos_1/sensor" and p.frame.stamp == pytest.approx(3.2)
    assert set(p.timings) == {"pointcloud2_to_array", "filter", "bev"}
    np.testing.assert_array_equal(p.frame.class_map, _class_map())
    np.testing.assert_allclose(p.frame.detections.params[:, :2], _boxes().params[:, :2])


def test_cloud_to_points_drops_non_finite_rows_and_names_bad_clouds() -> None:
    from coopmap.io.pointcloud2 import array_to_pointcloud2

    pts = np.zeros((4, 4), np.float32)
    pts[1, 0] = np.nan
    got, dropped = cloud_to_points(array_to_pointcloud2(pts, "s", 0.0, "rosbags"))
    assert got.shape == (3, 4) and dropped == 1
    with pytest.raises(MessageError, match="empty") as err:
        cloud_to_points(array_to_pointcloud2(np.zeros((0, 4), np.float32), "s", 0.0, "rosbags"))
    assert err.value.part == "empty cloud"
    with pytest.raises(MessageError, match="no finite points") as err:
        cloud_to_points(
            array_to_pointcloud2(np.full((2, 4), np.nan, np.float32), "s", 0, "rosbags")
        )
    assert err.value.part == "no finite points"


def test_bad_messages_name_their_part() -> None:
    det, seg = encode_detection(POSE, _boxes(), _class_map(), 1.0, "r1/sensor", "rosbags")
    det.poses[1].position.z = 14.0  # not a class id
    with pytest.raises(MessageError, match=r"class ids .* 0\.\.13") as err:
        frame_from_messages("r1", det, seg)
    assert err.value.part == "detections"
    det, _ = encode_detection(POSE, _boxes(), _class_map(), 1.0, "r1/sensor", "rosbags")
    with pytest.raises(MessageError, match=r"1\.\.64 a side") as err:
        frame_from_messages("r1", det, seg, max_side=64)
    assert err.value.part == "segmentation"
    with pytest.raises(MessageError, match="must be 10 x 10"):
        frame_from_messages("r1", det, seg, shape=(10, 10))
    bad = _class_map()
    bad[0, 0] = 200  # neither a class value nor OBSTACLE
    det, seg = encode_detection(POSE, _boxes(), bad, 1.0, "r1/sensor", "rosbags")
    with pytest.raises(MessageError, match=r"0\.\.14 or be 255 \(obstacle\), got 200") as err:
        frame_from_messages("r1", det, seg)
    assert err.value.part == "segmentation"
