"""The files real users have: PCD layouts of drivers and PCL, KITTI, nuScenes, PLY, intensity
scales, and bad or huge files failing fast with one line and bounded memory."""

from __future__ import annotations

import logging
import os
import resource
import time
from pathlib import Path

import numpy as np
import pytest

from coopmap.errors import PointCloudError
from coopmap.io import normalize_intensity, read_pcd, read_points, write_points


def _cloud(n: int = 50, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-20, 20, size=(n, 4)).astype(np.float32)
    pts[:, 3] = rng.uniform(0, 1, n)
    return pts


def test_pcd_with_count_0_padding_and_any_field_order(tmp_path: Path) -> None:
    """``FIELDS x y z _ intensity _ timestamp _ ring _`` with COUNT 0 padding, as drivers write."""
    n = 7
    rec = np.dtype(
        [
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("p1", "u1", (4,)),
            ("intensity", "<f4"),
            ("timestamp", "<f8"),
            ("ring", "<u2"),
        ]
    )
    data = np.zeros(n, rec)
    pts = _cloud(n)
    for i, name in enumerate(("x", "y", "z")):
        data[name] = pts[:, i]
    data["intensity"] = np.arange(n) * 30.0  # 0..180: a 0..255 sensor
    data["timestamp"] = 1.7e9 + np.arange(n)
    data["ring"] = np.arange(n)
    header = (
        "VERSION 0.7\nFIELDS x y z _ intensity _ timestamp _ ring _\n"
        "SIZE 4 4 4 1 4 1 8 1 2 1\nTYPE F F F U F U F U U U\nCOUNT 1 1 1 4 1 0 1 0 1 0\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
    path = tmp_path / "driver.pcd"
    path.write_bytes(header.encode() + data.tobytes())
    cloud = read_pcd(path)
    assert cloud.dtype.names == ("x", "y", "z", "intensity", "timestamp", "ring")
    np.testing.assert_array_equal(cloud["ring"], np.arange(n))
    got = read_points(path)
    np.testing.assert_array_equal(got[:, :3], pts[:, :3])
    np.testing.assert_allclose(got[:, 3], np.arange(n) * 30.0 / 255.0, rtol=1e-6)

    # the same points with the fields in another order (intensity first, z last), ascii
    ascii_path = tmp_path / "order.pcd"
    body = "\n".join(
        f"{data['intensity'][k]} {data['ring'][k]} {float(pts[k, 0])!r} {float(pts[k, 1])!r} "
        f"{float(pts[k, 2])!r}"
        for k in range(n)
    )
    ascii_path.write_text(
        "VERSION 0.7\nFIELDS intensity ring x y z\nSIZE 4 2 4 4 4\nTYPE F U F F F\n"
        f"COUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n{body}\n"
    )
    np.testing.assert_allclose(read_points(ascii_path), got, rtol=1e-6)


def test_pcd_header_and_data_disagreeing_is_never_silent(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    pts = _cloud(1000)
    body = pts.astype("<f4").tobytes()

    def pcd(name: str, width: int, points: int, data: bytes) -> Path:
        p = tmp_path / name
        p.write_bytes(
            (
                "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
                f"COUNT 1 1 1 1\nWIDTH {width}\nHEIGHT 1\nPOINTS {points}\nDATA binary\n"
            ).encode()
            + data
        )
        return p

    with pytest.raises(PointCloudError, match=r"WIDTH 1000 x HEIGHT 1 = 1000 points but POINTS 10"):
        read_points(pcd("mismatch.pcd", 1000, 10, body))
    with caplog.at_level(logging.WARNING, logger="coopmap.io.pointcloud"):
        got = read_points(pcd("extra.pcd", 10, 10, body), intensity="raw")
    np.testing.assert_array_equal(got, pts[:10])
    assert "990 more points than POINTS 10" in caplog.text


def test_kitti_and_nuscenes_bins(tmp_path: Path) -> None:
    pts = _cloud(40)
    write_points(tmp_path / "000000.bin", pts)  # KITTI: reflectance 0..1 stays
    np.testing.assert_array_equal(read_points(tmp_path / "000000.bin"), pts)
    sweep = np.zeros((40, 5), "<f4")  # nuScenes: x y z intensity (0..255) ring
    sweep[:, :3] = pts[:, :3]
    sweep[:, 3] = np.linspace(0, 255, 40)
    sweep[:, 4] = np.arange(40) % 32
    (tmp_path / "n015-sweep.pcd.bin").write_bytes(sweep.tobytes())
    got = read_points(tmp_path / "n015-sweep.pcd.bin")
    np.testing.assert_array_equal(got[:, :3], pts[:, :3])
    np.testing.assert_allclose(got[:, 3], np.linspace(0, 1, 40), atol=1e-6)
    raw = read_points(tmp_path / "n015-sweep.pcd.bin", intensity="raw")
    np.testing.assert_array_equal(raw[:, 3], sweep[:, 3])
    # a 5-column file named like a KITTI scan is caught by its size (40 x 20 bytes is a
    # multiple of 16 only by accident; 41 points are not)
    (tmp_path / "five.bin").write_bytes(np.zeros((41, 5), "<f4").tobytes())
    with pytest.raises(
        PointCloudError, match=r"five\.bin: KITTI \.bin size 820 bytes .*\.pcd\.bin"
    ):
        read_points(tmp_path / "five.bin")


@pytest.mark.parametrize("text", [True, False], ids=["ascii", "binary"])
def test_ply_keeps_intensity(tmp_path: Path, text: bool) -> None:
    from plyfile import PlyData, PlyElement

    pts = _cloud(30)
    vertex = np.zeros(
        30, dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("scalar_Intensity", "<f4")]
    )
    for i, name in enumerate(("x", "y", "z")):
        vertex[name] = pts[:, i]
    vertex["scalar_Intensity"] = pts[:, 3] * 255  # CloudCompare's name, a 0..255 scale
    face = np.zeros(1, dtype=[("vertex_indices", "i4", (3,))])  # a mesh element is ignored
    path = tmp_path / "cloud.ply"
    PlyData(
        [PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")], text=text
    ).write(str(path))
    got = read_points(path)
    np.testing.assert_allclose(got[:, :3], pts[:, :3], rtol=1e-6)
    np.testing.assert_allclose(got[:, 3], pts[:, 3], atol=1e-6)
    write_points(tmp_path / "ours.ply", pts, encoding="ascii" if text else "binary")
    np.testing.assert_allclose(read_points(tmp_path / "ours.ply"), pts, rtol=1e-6)


def test_ply_errors_are_one_line(tmp_path: Path) -> None:
    (tmp_path / "bad.ply").write_bytes(b"not a ply at all")
    with pytest.raises(PointCloudError, match=r"bad\.ply: not a PLY file"):
        read_points(tmp_path / "bad.ply")
    (tmp_path / "short.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n" + bytes(24)
    )
    with pytest.raises(PointCloudError, match=r"short\.ply: invalid PLY file") as err:
        read_points(tmp_path / "short.ply")
    assert "\n" not in str(err.value)
    (tmp_path / "huge.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n"
    )
    with pytest.raises(PointCloudError, match=r"4000000000 points exceed the limit"):
        read_points(tmp_path / "huge.ply")


def test_intensity_scales() -> None:
    u8 = np.array([0, 51, 255], np.uint8)
    np.testing.assert_allclose(normalize_intensity(u8), [0, 0.2, 1])
    ouster_rfl = np.array([0, 100, 255], np.uint16)  # 8-bit reflectivity in a uint16 field
    np.testing.assert_allclose(normalize_intensity(ouster_rfl), [0, 100 / 255, 1])
    signal = np.array([0, 3000, 65535], np.uint16)
    np.testing.assert_allclose(normalize_intensity(signal), [0, 3000 / 65535, 1])
    unit = np.array([0.0, 0.5, 1.0, np.nan], np.float32)
    np.testing.assert_array_equal(normalize_intensity(unit), unit)
    velodyne = np.array([0.0, 127.5, 255.0], np.float32)
    np.testing.assert_allclose(normalize_intensity(velodyne), [0, 0.5, 1])
    np.testing.assert_allclose(normalize_intensity(velodyne, "u16"), velodyne / 65535)
    np.testing.assert_array_equal(normalize_intensity(velodyne, "raw"), velodyne)
    np.testing.assert_array_equal(normalize_intensity(np.array([-1.0, 2.0]), "unit"), [0, 1])
    with pytest.raises(PointCloudError, match="unknown intensity scale 'percent'"):
        normalize_intensity(u8, "percent")


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_huge_files_fail_fast_with_bounded_memory(tmp_path: Path) -> None:
    """A 2 GB sparse .bin / .pcd.bin / headerless .pcd and a header promising 2 G points:
    one line, well under a second, no allocation of their size."""
    big = 2 * 1024**3
    for name in ("sparse.bin", "sparse.pcd.bin", "noheader.pcd", "sparse.npy", "sparse.ply"):
        with open(tmp_path / name, "wb") as f:
            f.truncate(big)  # sparse: takes no disk space
    with open(tmp_path / "huge_points.pcd", "wb") as f:
        f.write(
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            b"WIDTH 2000000000\nHEIGHT 1\nPOINTS 2000000000\nDATA binary\n"
        )
        f.truncate(big)
    before = _peak_rss_mb()
    cases = {
        "sparse.bin": r"134217728 points exceed the limit",
        "sparse.pcd.bin": r"points exceed the limit|not a multiple of 20",
        "noheader.pcd": r"PCD header has no DATA line in its first 65536 bytes",
        "sparse.npy": r"cannot read point-cloud file",
        "sparse.ply": r"not a PLY file",
        "huge_points.pcd": r"2000000000 points exceed the limit",
    }
    for name, pattern in cases.items():
        t0 = time.process_time()  # CPU time: a loaded machine does not fail it, a full read does
        with pytest.raises(PointCloudError, match=pattern) as err:
            read_points(tmp_path / name)
        assert time.process_time() - t0 < 2.0, name
        assert "\n" not in str(err.value), name
    assert _peak_rss_mb() - before < 200  # nothing near 2 GB was allocated


def test_max_points_is_an_option(tmp_path: Path) -> None:
    write_points(tmp_path / "a.pcd", _cloud(100))
    assert len(read_points(tmp_path / "a.pcd", max_points=100)) == 100
    with pytest.raises(PointCloudError, match="100 points exceed the limit of 99"):
        read_points(tmp_path / "a.pcd", max_points=99)


def test_not_a_regular_file(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.pcd"
    os.mkfifo(fifo)
    with pytest.raises(PointCloudError, match=r"pipe\.pcd is not a regular file"):
        read_points(fifo)  # must not block on the FIFO
    (tmp_path / "gone.bin").symlink_to(tmp_path / "nowhere.bin")
    with pytest.raises(PointCloudError, match=r"gone\.bin is a dangling symbolic link"):
        read_points(tmp_path / "gone.bin")
    (tmp_path / "dir.pcd").mkdir()
    with pytest.raises(PointCloudError, match=r"dir\.pcd is a directory"):
        read_points(tmp_path / "dir.pcd")
