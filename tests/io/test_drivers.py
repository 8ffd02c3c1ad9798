"""PointCloud2 layouts of the common LiDAR drivers -> (N, 4) points with intensity in [0, 1]."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.errors import PointCloudError
from coopmap.io import array_to_pointcloud2, pointcloud2_to_points


def _layout(fields: list[tuple[str, str, int]], step: int) -> np.dtype:
    return np.dtype(
        {
            "names": [f[0] for f in fields],
            "formats": [f[1] for f in fields],
            "offsets": [f[2] for f in fields],
            "itemsize": step,
        }
    )


DRIVERS = {
    # velodyne_pointcloud PointXYZIRT: intensity float 0..255
    "velodyne": (
        _layout(
            [
                ("x", "<f4", 0),
                ("y", "<f4", 4),
                ("z", "<f4", 8),
                ("intensity", "<f4", 12),
                ("ring", "<u2", 16),
                ("time", "<f4", 18),
            ],
            22,
        ),
        "intensity",
        255.0,
    ),
    # ouster-ros PointOS: padded x y z, signal 'intensity' float, 'reflectivity' uint16 0..255
    "ouster": (
        _layout(
            [
                ("x", "<f4", 0),
                ("y", "<f4", 4),
                ("z", "<f4", 8),
                ("intensity", "<f4", 16),
                ("t", "<u4", 20),
                ("reflectivity", "<u2", 24),
                ("ring", "<u2", 26),
                ("ambient", "<u2", 28),
                ("range", "<u4", 32),
            ],
            48,
        ),
        "reflectivity",
        255.0,
    ),
    # nebula (Hesai): uint8 intensity after z, then return type, channel, polar coordinates
    "hesai": (
        _layout(
            [
                ("x", "<f4", 0),
                ("y", "<f4", 4),
                ("z", "<f4", 8),
                ("intensity", "u1", 12),
                ("return_type", "u1", 13),
                ("channel", "<u2", 14),
                ("azimuth", "<f4", 16),
                ("elevation", "<f4", 20),
                ("distance", "<f4", 24),
                ("time_stamp", "<u4", 28),
            ],
            32,
        ),
        "intensity",
        255.0,
    ),
    # livox_ros_driver2 PointCloud2: float intensity (reflectivity 0..255), tag, line, f8 time
    "livox": (
        _layout(
            [
                ("x", "<f4", 0),
                ("y", "<f4", 4),
                ("z", "<f4", 8),
                ("intensity", "<f4", 12),
                ("tag", "u1", 16),
                ("line", "u1", 17),
                ("timestamp", "<f8", 18),
            ],
            26,
        ),
        "intensity",
        255.0,
    ),
}


@pytest.mark.parametrize("organised", [False, True], ids=["unorganised", "organised"])
@pytest.mark.parametrize("driver", sorted(DRIVERS))
def test_driver_layouts(driver: str, organised: bool) -> None:
    dtype, inten, full = DRIVERS[driver]
    rows, cols = (16, 32) if organised else (1, 512)
    rng = np.random.default_rng(len(driver))
    cloud = np.zeros((rows, cols), dtype)
    xyz = rng.uniform(-30, 30, size=(rows, cols, 3)).astype(np.float32)
    if organised:
        xyz[3, 5:9] = np.nan  # no return: organised clouds keep the cell
    for i, c in enumerate("xyz"):
        cloud[c] = xyz[..., i]
    values = rng.integers(0, 256, size=(rows, cols))
    cloud[inten] = values
    if driver == "ouster":
        cloud["intensity"] = rng.uniform(0, 4000, size=(rows, cols))  # photons: not used
    msg = array_to_pointcloud2(cloud, "lidar", msg_type="rosbags")
    pts = pointcloud2_to_points(msg)
    assert pts.shape == (rows * cols, 4) and pts.dtype == np.float32
    np.testing.assert_array_equal(pts[:, :3], xyz.reshape(-1, 3))
    np.testing.assert_allclose(pts[:, 3], values.reshape(-1) / full, atol=1e-6)
    if driver == "ouster":  # the signal field on request, 16-bit scale
        sig = pointcloud2_to_points(msg, intensity="u16", intensity_name="intensity")
        np.testing.assert_allclose(sig[:, 3], cloud["intensity"].reshape(-1) / 65535, rtol=1e-6)


def test_cloud_without_intensity_and_bad_names() -> None:
    xyz = np.arange(12, dtype=np.float32).reshape(4, 3)
    msg = array_to_pointcloud2(xyz, "lidar", msg_type="rosbags")
    pts = pointcloud2_to_points(msg)
    np.testing.assert_array_equal(pts[:, :3], xyz)
    assert not pts[:, 3].any()
    with pytest.raises(PointCloudError, match="no intensity field 'reflectivity'"):
        pointcloud2_to_points(msg, intensity_name="reflectivity")
    with pytest.raises(PointCloudError, match="unknown intensity scale"):
        pointcloud2_to_points(
            array_to_pointcloud2(np.ones((2, 4), np.float32), "l", msg_type="rosbags"), "pct"
        )
