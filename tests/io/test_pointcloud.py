"""Point-cloud files: PCD of every field type and encoding, KITTI .bin, .npy, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopmap.errors import PointCloudError
from coopmap.io import read_pcd, read_points, write_pcd, write_points
from coopmap.io.pointcloud import lzf_compress, lzf_decompress

ENCODINGS = ("ascii", "binary", "binary_compressed")
FIELD_TYPES = ("i1", "i2", "i4", "i8", "u1", "u2", "u4", "u8", "f2", "f4", "f8")


def random_field(rng: np.random.Generator, kind: str, shape: tuple[int, ...]) -> np.ndarray:
    dt = np.dtype(kind)
    if dt.kind == "f":
        vals = rng.standard_normal(shape).astype(dt) * dt.type(100)
        vals.flat[:2] = [np.nan, np.inf][: vals.size]
        return vals
    info = np.iinfo(dt)
    vals = rng.integers(info.min, info.max, size=shape, dtype=dt, endpoint=True)
    vals.flat[:2] = [info.min, info.max][: vals.size]
    return vals


def assert_structured_equal(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names or ():
        assert a.dtype[name] == b.dtype[name], name
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("kind", FIELD_TYPES)
def test_pcd_round_trip_every_field_type(tmp_path: Path, encoding: str, kind: str) -> None:
    rng = np.random.default_rng(abs(hash((encoding, kind))) % 2**32)
    dtype = np.dtype(
        [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("value", "<" + kind), ("vec", "<" + kind, (3,))]
    )
    cloud = np.zeros(57, dtype=dtype)
    for name in ("x", "y", "z"):
        cloud[name] = rng.standard_normal(57)
    cloud["value"] = random_field(rng, kind, (57,))
    cloud["vec"] = random_field(rng, kind, (57, 3))
    path = tmp_path / f"cloud_{kind}.pcd"
    write_pcd(path, cloud, encoding=encoding)
    header = path.read_bytes().split(b"DATA")[0].decode()
    assert f"SIZE 4 4 4 {np.dtype(kind).itemsize} {np.dtype(kind).itemsize}" in header
    assert "COUNT 1 1 1 1 3" in header
    assert_structured_equal(read_pcd(path), cloud)


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_points_round_trip_and_organised_cloud(tmp_path: Path, encoding: str) -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-30, 30, size=(6 * 40, 4)).astype(np.float32)
    pts[5] = np.nan
    write_points(tmp_path / "a.pcd", pts, encoding=encoding)
    np.testing.assert_array_equal(read_points(tmp_path / "a.pcd", intensity="raw"), pts)
    structured = np.zeros(len(pts), dtype=[(n, "<f4") for n in ("x", "y", "z", "intensity")])
    for i, n in enumerate(structured.dtype.names or ()):
        structured[n] = pts[:, i]
    write_pcd(tmp_path / "org.pcd", structured, encoding=encoding, width=40, height=6)
    assert b"WIDTH 40\nHEIGHT 6\n" in (tmp_path / "org.pcd").read_bytes()
    np.testing.assert_array_equal(read_points(tmp_path / "org.pcd", intensity="raw"), pts)


def test_padding_fields_are_skipped(tmp_path: Path) -> None:
    """A PCL-style file with two 4-byte padding fields named '_' and mixed sizes."""
    rec = np.dtype(
        [
            ("x", "<f4"),
            ("p1", "u1", (4,)),
            ("y", "<f4"),
            ("z", "<f4"),
            ("ring", "<u2"),
            ("p2", "u1", (2,)),
            ("intensity", "<f4"),
        ]
    )
    data = np.zeros(3, rec)
    data["x"], data["y"], data["z"], data["ring"], data["intensity"] = (
        [1, 2, 3],
        [4, 5, 6],
        [7, 8, 9],
        [0, 1, 31],
        [10, 20, 30],
    )
    data["p1"], data["p2"] = 0xAB, 0xCD
    header = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x _ y z ring _ intensity\nSIZE 4 1 4 4 2 1 4\n"
        "TYPE F U F F U U F\nCOUNT 1 4 1 1 1 2 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        "POINTS 3\nDATA binary\n"
    )
    path = tmp_path / "padded.pcd"
    path.write_bytes(header.encode() + data.tobytes())
    cloud = read_pcd(path)
    assert cloud.dtype.names == ("x", "y", "z", "ring", "intensity")
    assert cloud["ring"].tolist() == [0, 1, 31]
    np.testing.assert_array_equal(
        read_points(path, intensity="raw"), [[1, 4, 7, 10], [2, 5, 8, 20], [3, 6, 9, 30]]
    )


def test_ascii_pcd_written_by_hand(tmp_path: Path) -> None:
    path = tmp_path / "hand.pcd"
    path.write_text(
        "# comment\nVERSION .7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 2\nTYPE F F F F I\nCOUNT 1 1 1 1 1\n"
        "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n0.5 -1.25 3 4.2108e+06 -7\nnan 2 1e-3 0 32767\n"
    )
    cloud = read_pcd(path)
    assert cloud["label"].tolist() == [-7, 32767] and cloud["label"].dtype == np.int16
    pts = read_points(path)
    assert pts.shape == (2, 4) and np.isnan(pts[1, 0]) and pts[0, 3] == 0.0
    np.testing.assert_allclose(pts[0, :3], [0.5, -1.25, 3.0])


def test_open3d_reads_our_compressed_pcd_and_we_read_its(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(4)
    pts = rng.uniform(-10, 10, size=(3000, 4)).astype(np.float32)
    write_points(tmp_path / "ours.pcd", pts, encoding="binary_compressed")
    theirs = o3d.t.io.read_point_cloud(str(tmp_path / "ours.pcd"))
    np.testing.assert_array_equal(theirs.point.positions.numpy(), pts[:, :3])
    np.testing.assert_array_equal(theirs.point.intensity.numpy()[:, 0], pts[:, 3])
    cloud = o3d.t.geometry.PointCloud()
    cloud.point.positions = o3d.core.Tensor(pts[:, :3])
    cloud.point.intensity = o3d.core.Tensor(pts[:, 3:])
    o3d.t.io.write_point_cloud(str(tmp_path / "o3d.pcd"), cloud, write_ascii=False, compressed=True)
    assert b"DATA binary_compressed" in (tmp_path / "o3d.pcd").read_bytes()[:400]
    np.testing.assert_array_equal(read_points(tmp_path / "o3d.pcd", intensity="raw"), pts)


@settings(max_examples=60, deadline=None)
@given(
    st.one_of(
        st.binary(max_size=3000),
        st.lists(st.sampled_from([b"ab", b"abcabc", b"\0" * 40, b"xyz"]), max_size=200).map(
            b"".join
        ),
    )
)
def test_lzf_round_trip(data: bytes) -> None:
    packed = lzf_compress(data)
    assert lzf_decompress(packed, len(data)) == data


def test_lzf_compresses_repetitive_data_and_rejects_corrupt_streams() -> None:
    data = bytes(range(50)) * 400
    packed = lzf_compress(data)
    assert len(packed) < len(data) / 20
    with pytest.raises(ValueError, match="expand to"):
        lzf_decompress(packed, len(data) + 1)
    with pytest.raises(ValueError, match="before the output start"):
        lzf_decompress(b"\x20\x05", 3)


def test_real_frames_load(real_dir: Path) -> None:
    xt32 = read_points(real_dir / "xt32_office.pcd")
    vlp16 = read_points(real_dir / "vlp16_office.pcd")
    assert xt32.shape == (63_021, 4) and xt32.dtype == np.float32
    assert vlp16.shape == (14_831, 4) and vlp16.dtype == np.float32
    assert not xt32[:, 3].any()  # x y z only: intensity 0
    raw = read_points(real_dir / "vlp16_office.pcd", intensity="raw")
    assert raw[:, 3].max() > 1 and raw[:, 3].max() <= 255  # uint8 intensity, as stored
    np.testing.assert_allclose(vlp16[:, 3], raw[:, 3] / 255, atol=1e-7)  # auto: uint8 / 255
    fields = read_pcd(real_dir / "vlp16_office.pcd").dtype
    assert fields.names == (
        "x",
        "y",
        "z",
        "intensity",
        "return_type",
        "channel",
        "azimuth",
        "elevation",
        "distance",
        "time_stamp",
    )
    assert [fields[n].str for n in ("intensity", "channel", "time_stamp", "distance")] == [
        "|u1",
        "<u2",
        "<u4",
        "<f4",
    ]
    ranges = np.linalg.norm(vlp16[:, :3], axis=1)
    np.testing.assert_allclose(
        ranges, read_pcd(real_dir / "vlp16_office.pcd")["distance"], atol=0.02
    )


@pytest.mark.parametrize("suffix", [".bin", ".npy"])
def test_bin_and_npy_round_trip(tmp_path: Path, suffix: str) -> None:
    pts = np.random.default_rng(5).standard_normal((100, 4)).astype(np.float32)
    write_points(tmp_path / f"a{suffix}", pts)
    np.testing.assert_array_equal(read_points(tmp_path / f"a{suffix}", intensity="raw"), pts)
    write_points(tmp_path / f"b{suffix}", pts[:, :3].astype(np.float64))
    back = read_points(tmp_path / f"b{suffix}", intensity="raw")
    np.testing.assert_array_equal(back[:, :3], pts[:, :3])
    assert not back[:, 3].any()


def test_structured_npy(tmp_path: Path) -> None:
    arr = np.zeros(4, dtype=[("intensity", "u1"), ("x", "f8"), ("y", "f8"), ("z", "f8")])
    arr["x"], arr["intensity"] = [1, 2, 3, 4], [9, 8, 7, 6]
    np.save(tmp_path / "s.npy", arr)
    np.testing.assert_array_equal(
        read_points(tmp_path / "s.npy", intensity="raw")[:, [0, 3]],
        [[1, 9], [2, 8], [3, 7], [4, 6]],
    )


def _pcd(tmp_path: Path, header: str, body: bytes = b"") -> Path:
    path = tmp_path / "bad.pcd"
    path.write_bytes(header.encode() + body)
    return path


HEAD = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\nPOINTS 10\n"


def test_bad_files_raise_naming_file_and_problem(tmp_path: Path) -> None:
    with pytest.raises(
        PointCloudError, match=r"bad\.pcd: truncated PCD binary data: 100 bytes for 10 points"
    ):
        read_points(_pcd(tmp_path, HEAD + "DATA binary\n", bytes(100)))
    with pytest.raises(PointCloudError, match=r"bad\.pcd: unknown PCD DATA encoding 'zstd'"):
        read_points(_pcd(tmp_path, HEAD + "DATA zstd\n"))
    with pytest.raises(
        PointCloudError, match=r"bad\.pcd: unknown PCD field type TYPE F SIZE 3 for field 'z'"
    ):
        read_points(
            _pcd(tmp_path, HEAD.replace("SIZE 4 4 4", "SIZE 4 4 3") + "DATA binary\n", bytes(120))
        )
    with pytest.raises(PointCloudError, match=r"bad\.pcd: unknown PCD field type TYPE Q SIZE 4"):
        read_points(
            _pcd(tmp_path, HEAD.replace("TYPE F F F", "TYPE F Q F") + "DATA binary\n", bytes(120))
        )
    with pytest.raises(PointCloudError, match=r"bad\.pcd: PCD header has no DATA line"):
        read_points(_pcd(tmp_path, HEAD))
    with pytest.raises(PointCloudError, match=r"3 FIELDS but 2 SIZE"):
        read_points(
            _pcd(tmp_path, HEAD.replace("SIZE 4 4 4", "SIZE 4 4") + "DATA binary\n", bytes(120))
        )
    with pytest.raises(PointCloudError, match=r"truncated PCD ascii data: 5 values for 10 points"):
        read_points(_pcd(tmp_path, HEAD + "DATA ascii\n", b"1 2 3\n4 5\n"))
    with pytest.raises(PointCloudError, match=r"truncated PCD binary_compressed data"):
        read_points(
            _pcd(
                tmp_path,
                HEAD + "DATA binary_compressed\n",
                np.array([500, 120], "<u4").tobytes() + bytes(20),
            )
        )
    with pytest.raises(PointCloudError, match=r"corrupt PCD binary_compressed data"):
        read_points(
            _pcd(
                tmp_path,
                HEAD + "DATA binary_compressed\n",
                np.array([2, 120], "<u4").tobytes() + b"\x20\x05",
            )
        )
    with pytest.raises(PointCloudError, match=r"no z field"):
        read_points(
            _pcd(
                tmp_path, HEAD.replace("FIELDS x y z", "FIELDS x y q") + "DATA binary\n", bytes(120)
            )
        )
    (tmp_path / "odd.bin").write_bytes(bytes(40))
    with pytest.raises(
        PointCloudError, match=r"odd\.bin: KITTI \.bin size 40 bytes is not a multiple of 16"
    ):
        read_points(tmp_path / "odd.bin")
    with pytest.raises(PointCloudError, match=r"unknown point-cloud format '\.las'"):
        read_points(tmp_path / "scan.las")
    with pytest.raises(PointCloudError, match=r"point-cloud file .*missing\.pcd does not exist"):
        read_points(tmp_path / "missing.pcd")
    with pytest.raises(PointCloudError, match=r"points must be \(N, 3\) or \(N, 4\)"):
        write_points(tmp_path / "x.bin", np.zeros((3, 5)))
