"""sensor_msgs/PointCloud2 <-> NumPy on rclpy and rosbags messages."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from coopmap.errors import PointCloudError
from coopmap.io import array_to_pointcloud2, pointcloud2_to_array, pointcloud2_to_structured

KINDS = [pytest.param("rclpy", marks=pytest.mark.ros), "rosbags"]

# The Hesai driver's layout: x y z, 4 bytes padding, intensity, ring, padding, timestamp.
HESAI = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "ring", "timestamp"],
        "formats": ["<f4", "<f4", "<f4", "<f4", "<u2", "<f8"],
        "offsets": [0, 4, 8, 16, 20, 24],
        "itemsize": 32,
    }
)


def xyzi(n: int = 500, seed: int = 0) -> np.ndarray:
    pts = np.random.default_rng(seed).uniform(-30, 30, size=(n, 4)).astype(np.float32)
    pts[3] = np.nan  # NaN rows are kept
    return pts


def as_hesai(pts: np.ndarray, dtype: np.dtype = HESAI) -> np.ndarray:
    cloud = np.zeros(len(pts), dtype=dtype)
    for i, name in enumerate(("x", "y", "z", "intensity")):
        cloud[name] = pts[:, i]
    cloud["ring"] = np.arange(len(pts)) % 32
    cloud["timestamp"] = np.linspace(0, 0.1, len(pts))
    return cloud


def serialize_round_trip(msg: object, kind: str) -> object:
    """Send the message through its library's serializer: proves it is a valid message."""
    if kind == "rclpy":
        from rclpy.serialization import deserialize_message, serialize_message
        from sensor_msgs.msg import PointCloud2

        return deserialize_message(serialize_message(msg), PointCloud2)
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    raw = store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
    return store.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2")


@pytest.mark.parametrize("kind", KINDS)
def test_packed_round_trip_is_zero_copy(kind: str) -> None:
    pts = xyzi()
    msg = array_to_pointcloud2(pts, "lidar", 12.25, msg_type=kind)  # type: ignore[arg-type]
    assert (msg.point_step, msg.row_step, msg.height, msg.width) == (16, 16 * 500, 1, 500)
    assert msg.header.frame_id == "lidar" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (
        12,
        250_000_000,
    )
    assert not msg.is_dense
    back = pointcloud2_to_array(msg)
    np.testing.assert_array_equal(back, pts)
    assert np.shares_memory(back, np.frombuffer(msg.data, np.uint8))
    np.testing.assert_array_equal(pointcloud2_to_array(serialize_round_trip(msg, kind)), pts)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("byteorder", ["<", ">"])
def test_padded_point_step_and_big_endian(kind: str, byteorder: str) -> None:
    pts = xyzi(seed=1)
    cloud = as_hesai(pts, HESAI.newbyteorder(byteorder))
    msg = array_to_pointcloud2(cloud, "hesai", (3, 7), msg_type=kind)  # type: ignore[arg-type]
    assert msg.point_step == 32 and bool(msg.is_bigendian) == (byteorder == ">")
    assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [
        ("x", 0, 7),
        ("y", 4, 7),
        ("z", 8, 7),
        ("intensity", 16, 7),
        ("ring", 20, 4),
        ("timestamp", 24, 8),
    ]
    for m in (msg, serialize_round_trip(msg, kind)):
        np.testing.assert_array_equal(pointcloud2_to_array(m), pts)
        structured = pointcloud2_to_structured(m)
        assert structured.shape == (1, 500)
        np.testing.assert_array_equal(structured["ring"][0], np.arange(500) % 32)
        np.testing.assert_array_equal(
            pointcloud2_to_array(m, ("ring", "x")), np.stack([np.arange(500) % 32, pts[:, 0]], 1)
        )
    if byteorder == ">":  # the payload really is big-endian
        assert np.frombuffer(bytes(msg.data[:4]), ">f4")[0] == pts[0, 0]


@pytest.mark.parametrize("kind", KINDS)
def test_organised_cloud_and_field_order(kind: str) -> None:
    pts = xyzi(6 * 50, seed=2)
    grid = pts.reshape(6, 50, 4)
    msg = array_to_pointcloud2(grid, "lidar", msg_type=kind)  # type: ignore[arg-type]
    assert (msg.height, msg.width, msg.row_step) == (6, 50, 50 * 16)
    np.testing.assert_array_equal(pointcloud2_to_array(msg), pts)
    # intensity first, then z, x, y: any field order
    reordered = np.zeros(
        (6, 50), dtype=[("intensity", "<f4"), ("z", "<f4"), ("x", "<f4"), ("y", "<f4")]
    )
    for i, n in enumerate("xyz"):
        reordered[n] = grid[..., i]
    reordered["intensity"] = grid[..., 3]
    msg2 = array_to_pointcloud2(reordered, "lidar", msg_type=kind)  # type: ignore[arg-type]
    np.testing.assert_array_equal(pointcloud2_to_array(msg2), pts)


@pytest.mark.parametrize("kind", KINDS)
def test_missing_intensity_is_zero(kind: str) -> None:
    pts = xyzi(seed=3)
    msg = array_to_pointcloud2(pts[:, :3], "lidar", msg_type=kind)  # type: ignore[arg-type]
    assert [f.name for f in msg.fields] == ["x", "y", "z"] and msg.point_step == 12
    out = pointcloud2_to_array(msg)
    np.testing.assert_array_equal(out[:, :3], pts[:, :3])
    assert not out[:, 3].any()


def _fake_msg(
    payload: np.ndarray,
    height: int,
    width: int,
    point_step: int,
    row_step: int,
    fields: list[tuple[str, int, int]],
    big: bool = False,
) -> SimpleNamespace:
    return SimpleNamespace(
        height=height,
        width=width,
        point_step=point_step,
        row_step=row_step,
        is_bigendian=big,
        fields=[SimpleNamespace(name=n, offset=o, datatype=d, count=1) for n, o, d in fields],
        data=payload,
    )


def test_row_padding_duck_typed_message() -> None:
    """Rows padded to 1000 bytes; data given as bytes (any buffer works)."""
    pts = xyzi(3 * 40, seed=4).reshape(3, 40, 4)
    rows = np.zeros((3, 1000), np.uint8)
    for r in range(3):
        rows[r, : 40 * 16] = np.frombuffer(pts[r].tobytes(), np.uint8)
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7)]
    msg = _fake_msg(rows.tobytes(), 3, 40, 16, 1000, fields)
    np.testing.assert_array_equal(pointcloud2_to_array(msg), pts.reshape(-1, 4))


def test_bad_messages_raise() -> None:
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    with pytest.raises(PointCloudError, match=r"data hold 100 bytes, 1 rows of 10 points"):
        pointcloud2_to_array(_fake_msg(bytes(100), 1, 10, 12, 120, fields))
    with pytest.raises(PointCloudError, match=r"unknown datatype 9"):
        pointcloud2_to_array(_fake_msg(bytes(120), 1, 10, 12, 120, [*fields[:2], ("z", 8, 9)]))
    with pytest.raises(PointCloudError, match=r"has no z field"):
        pointcloud2_to_array(_fake_msg(bytes(120), 1, 10, 12, 120, fields[:2]))
    with pytest.raises(
        PointCloudError, match=r"field .z. \(offset 8, 1 x f4\) does not fit point_step 8"
    ):
        pointcloud2_to_array(_fake_msg(bytes(120), 1, 10, 8, 80, [*fields, ("intensity", 12, 7)]))
    with pytest.raises(
        PointCloudError, match=r"row_step 100 is shorter than width 10 x point_step 12"
    ):
        pointcloud2_to_structured(_fake_msg(bytes(240), 2, 10, 12, 100, fields))
    with pytest.raises(PointCloudError, match=r"points must be \(N, 3\|4\)"):
        array_to_pointcloud2(np.zeros((4, 7)), "lidar", msg_type="rosbags")
    with pytest.raises(PointCloudError, match=r"unknown msg_type 'ros1'"):
        array_to_pointcloud2(np.zeros((4, 3)), "lidar", msg_type="ros1")  # type: ignore[arg-type]


def test_empty_cloud() -> None:
    msg = array_to_pointcloud2(np.zeros((0, 4), np.float32), "lidar", msg_type="rosbags")
    assert pointcloud2_to_array(msg).shape == (0, 4)
