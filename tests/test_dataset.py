"""The dataset on disk: write / read round trip, the authors' layout, malformed input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from coopmap.boxes import Boxes
from coopmap.dataset import AUTHORS_PIXEL_SIZE, DatasetSplit, Sample, write_sample
from coopmap.errors import DatasetError


def _sample(name: str = "000000", n: int = 500, seed: int = 0) -> Sample:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-10, 10, (n, 4)).astype(np.float32)
    boxes = Boxes(
        np.array([0, 13]),
        np.array([[2.0, 1.0, 0.4, 0.5, 0.35, 1.8, 0.3], [6.5, -2.0, 0.5, 0.8, 1.2, 2.01, -3.0]]),
        ids=np.array([1, 2]),
    )
    seg = np.zeros((608, 608), np.uint8)
    seg[100:120, 300:320] = 1
    seg[400:450, 200:260] = 14
    inst = np.zeros((608, 608), np.uint16)
    inst[100:120, 300:320] = 1
    inst[400:450, 200:260] = 2
    return Sample(name, pts, boxes, seg, inst)


def _coopmap_split(root: Path) -> Path:
    root.mkdir(parents=True)
    (root / "meta.json").write_text(json.dumps({"layout": "coopmap"}))
    return root


def test_round_trip(tmp_path: Path) -> None:
    split_dir = _coopmap_split(tmp_path / "train")
    s0, s1 = _sample("000000", seed=0), _sample("000001", n=0, seed=1)
    write_sample(split_dir, s0.name, s0)
    write_sample(split_dir, s1.name, s1)
    ds = DatasetSplit(split_dir)
    assert ds.layout == "coopmap" and len(ds) == 2 and ds.names() == ["000000", "000001"]
    assert ds.geometry.shape == (608, 608)
    r = ds[0]
    assert r.name == "000000" and r.points.dtype == np.float32
    assert np.array_equal(r.points, s0.points)
    np.testing.assert_allclose(r.boxes.params, s0.boxes.params, atol=1e-6)
    assert r.boxes.cls.tolist() == [0, 13] and r.boxes.ids.tolist() == [1, 2]
    assert r.boxes.frame == "sensor" and np.all(r.boxes.score == 1)
    assert r.seg.dtype == np.uint8 and np.array_equal(r.seg, s0.seg)
    assert r.instances.dtype == np.uint16 and np.array_equal(r.instances, s0.instances)
    assert ds[-1].points.shape == (0, 4)
    with pytest.raises(IndexError, match="sample index 2 out of range for 2 samples"):
        ds[2]
    # no temporary files are left behind
    assert not list(split_dir.rglob("*.tmp"))


def test_instance_ids_above_255_survive(tmp_path: Path) -> None:
    split_dir = _coopmap_split(tmp_path / "val")
    s = _sample()
    s.instances[0, 0] = 40000
    write_sample(split_dir, s.name, s)
    assert DatasetSplit(split_dir)[0].instances[0, 0] == 40000


def test_the_geometry_comes_from_meta_json(tmp_path: Path) -> None:
    split_dir = tmp_path / "test"
    split_dir.mkdir()
    geo = {"min_x": 0.0, "max_x": 10.0, "min_y": -5.0, "max_y": 5.0, "rows": 152, "cols": 152}
    (split_dir / "meta.json").write_text(json.dumps({"geometry": geo}))
    s = _sample()
    s.seg, s.instances = s.seg[::4, ::4].copy(), s.instances[::4, ::4].copy()
    write_sample(split_dir, s.name, s)
    ds = DatasetSplit(split_dir)
    assert ds.geometry.shape == (152, 152) and ds[0].seg.shape == (152, 152)


def test_the_authors_layout_loads(tmp_path: Path) -> None:
    """No meta.json; label lines ``cls x y z d1 d2 h yaw`` with d1, d2 in 10/608 m pixels."""
    root = tmp_path / "synth_depot_dataset" / "test"
    for d in ("lidar", "label", "seg_labels"):
        (root / d).mkdir(parents=True)
    pts = np.arange(40, dtype=np.float32).reshape(10, 4)
    pts.tofile(root / "lidar" / "000007.bin")
    (root / "label" / "000007.txt").write_text(
        "0 3.2 -1.1 -0.2 30 21 1.7 1.5708\n12 5 2 -0.28 30.2 30.9 0.44 -0.5\n"
    )
    seg = np.zeros((608, 608), np.uint8)
    seg[190:200, 230:240] = 1
    Image.fromarray(seg).save(root / "seg_labels" / "000007.png")

    ds = DatasetSplit(root)
    assert ds.layout == "authors" and ds.meta == {} and ds.names() == ["000007"]
    s = ds[0]
    assert np.array_equal(s.points, pts)
    np.testing.assert_allclose(s.boxes.w, [30 * AUTHORS_PIXEL_SIZE, 30.2 * AUTHORS_PIXEL_SIZE])
    np.testing.assert_allclose(s.boxes.l, [21 * AUTHORS_PIXEL_SIZE, 30.9 * AUTHORS_PIXEL_SIZE])
    np.testing.assert_allclose(
        s.boxes.params[:, [0, 1, 2, 5, 6]],
        [[3.2, -1.1, -0.2, 1.7, 1.5708], [5, 2, -0.28, 0.44, -0.5]],
    )
    assert s.boxes.cls.tolist() == [0, 12]
    assert np.array_equal(s.seg, seg) and s.instances is None
    # forcing the layout skips the detection; coopmap needs its meta.json
    assert DatasetSplit(root, layout="authors").layout == "authors"
    with pytest.raises(DatasetError, match=r"meta\.json is missing"):
        DatasetSplit(root, layout="coopmap")


def test_errors_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        DatasetSplit(tmp_path / "nope")
    with pytest.raises(DatasetError, match="unknown dataset layout 'kitti'"):
        DatasetSplit(tmp_path, layout="kitti")
    with pytest.raises(DatasetError, match="no lidar directory"):
        DatasetSplit(tmp_path)
    split_dir = _coopmap_split(tmp_path / "train")
    write_sample(split_dir, "000000", _sample())
    (split_dir / "label" / "000000.txt").write_text("3 1 2 3\n")
    with pytest.raises(DatasetError, match=r"000000.txt:1: expected 8 values"):
        DatasetSplit(split_dir)[0]
    (split_dir / "label" / "000000.txt").write_text("3 1 2 3 a 1 1 0\n")
    with pytest.raises(DatasetError, match="non-numeric"):
        DatasetSplit(split_dir)[0]
    (split_dir / "label" / "000000.txt").write_text("31 1 2 3 1 1 1 0\n")
    with pytest.raises(DatasetError, match=r"Boxes\.cls must lie in 0\.\.13"):
        DatasetSplit(split_dir)[0]
    (split_dir / "label" / "000000.txt").write_text("")
    np.zeros(5, np.float32).tofile(split_dir / "lidar" / "000000.bin")
    with pytest.raises(DatasetError, match="5 floats is not a multiple of 4"):
        DatasetSplit(split_dir)[0]
    (split_dir / "meta.json").write_text("{")
    with pytest.raises(DatasetError, match="not valid JSON"):
        DatasetSplit(split_dir)
    with pytest.raises(DatasetError, match=r"points must be \(N, 4\)"):
        write_sample(split_dir, "000009", Sample("000009", np.zeros((3, 3)), Boxes.empty()))
