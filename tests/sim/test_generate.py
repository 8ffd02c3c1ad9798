"""The generator: label / point / mask invariants, determinism, resume, shards, class balance."""

from __future__ import annotations

import filecmp
import json
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from coopmap.classes import CLASS_NAMES, CLASSES, NUM_CLASSES
from coopmap.dataset import DatasetSplit
from coopmap.errors import DatasetError
from coopmap.sim.generate import (
    GeneratorConfig,
    generate_dataset,
    load_generator_config,
    make_sample,
    parse_shard,
    split_counts,
    survey,
)

MARGIN = 0.08  # m: range noise (mean 0.005, std 0.01) can push a point this far out


@pytest.fixture(scope="module")
def cfg() -> GeneratorConfig:
    return load_generator_config()


@pytest.fixture(scope="module")
def results(cfg: GeneratorConfig) -> list:
    return [make_sample(cfg, 7, "train", i) for i in range(16)]


def test_every_box_holds_its_points_and_only_them(results: list) -> None:
    n_boxes = 0
    for r in results:
        lab = r.labels
        for k in range(len(lab.boxes)):
            own = r.points[r.point_ids == lab.scene_ids[k]]
            box = lab.boxes[k]
            assert len(own) == lab.num_points[k] > 0
            assert box.contains_points(own).any(), f"{r.name}: no point of box {k} inside it"
            inside = box.contains_points(own, margin=MARGIN)[0]
            assert inside.all(), f"{r.name}: {np.count_nonzero(~inside)} points outside box {k}"
            assert lab.num_cells[k] >= 15
            n_boxes += 1
    assert n_boxes >= 30


def test_segmentation_lies_inside_the_box_footprints(results: list, cfg: GeneratorConfig) -> None:
    g = cfg.geometry
    xs, ys = g.cell_centres()
    for r in results:
        lab = r.labels
        assert lab.seg.shape == lab.instances.shape == (608, 608)
        assert lab.seg.dtype == np.uint8 and lab.instances.dtype == np.uint16
        assert set(np.unique(lab.instances).tolist()) <= set(range(len(lab.boxes) + 1))
        for k in range(len(lab.boxes)):
            rows, cols = np.nonzero(lab.instances == k + 1)
            # class map and instance map agree
            assert np.all(lab.seg[rows, cols] == lab.boxes.cls[k] + 1)
            corners = lab.boxes[k].corners_bev()[0]
            grown = Polygon(corners).buffer(g.res_x)  # one pixel of slack
            sample = np.linspace(0, len(rows) - 1, min(len(rows), 200)).astype(int)
            for i in sample:
                assert grown.contains(Point(xs[rows[i]], ys[cols[i]]))
        assert np.all((lab.seg > 0) == (lab.instances > 0))


def test_labels_are_in_the_sensor_frame_with_catalogue_dims(results: list) -> None:
    for r in results:
        b = r.labels.boxes
        assert b.frame == "sensor"
        np.testing.assert_allclose(b.z - b.h / 2, -0.5, atol=1e-9)  # standing on the floor
        for c, dims in zip(b.cls, b.params[:, 3:6], strict=True):
            info = CLASSES[c]
            assert np.all(dims >= np.array(info.dims_min) - 1e-6), (info.name, dims)
            assert np.all(dims <= np.array(info.dims_max) + 1e-6), (info.name, dims)


def test_objects_do_not_intersect(results: list) -> None:
    for r in results:
        fps = [Polygon(c) for c in r.labels.boxes.corners_bev()]
        for i in range(len(fps)):
            for j in range(i + 1, len(fps)):
                assert fps[i].intersection(fps[j]).area < 1e-9


def test_scan_is_a_full_turn_with_floor_and_noise(results: list) -> None:
    pts = results[0].points
    assert pts.dtype == np.float32 and pts.shape[1] == 4
    assert len(pts) > 30000
    assert (pts[:, 0] < 0).sum() > 1000  # not cropped to the BEV region
    assert pts[:, 3].min() >= 0.0 and pts[:, 3].max() <= 1.0


def test_split_counts_follow_the_paper() -> None:
    assert split_counts(10593) == {"train": 8000, "val": 628, "test": 1965}
    assert sum(split_counts(37).values()) == 37


def test_shard_parsing() -> None:
    assert parse_shard("2/4") == (2, 4) and parse_shard(None) == (0, 1)
    with pytest.raises(DatasetError, match="shard 4/4 is invalid"):
        parse_shard("4/4")
    with pytest.raises(DatasetError, match="got 'x'"):
        parse_shard("x")


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def _same_trees(a: Path, b: Path) -> None:
    files = _tree(a)
    assert files == _tree(b)
    _, mismatch, errors = filecmp.cmpfiles(a, b, files, shallow=False)
    assert not mismatch and not errors


def test_output_is_byte_identical_whatever_workers_and_shards(
    tmp_path: Path, cfg: GeneratorConfig
) -> None:
    counts = {"train": 3, "val": 1, "test": 2}
    generate_dataset(tmp_path / "w1", counts, 11, cfg, workers=1)
    generate_dataset(tmp_path / "w2", counts, 11, cfg, workers=2)
    _same_trees(tmp_path / "w1", tmp_path / "w2")
    # two shards into one directory give the same files too
    generate_dataset(tmp_path / "sh", counts, 11, cfg, shard=(1, 2))
    meta = json.loads((tmp_path / "sh" / "train" / "meta.json").read_text())
    assert meta["samples_written"] == 1 and not meta["complete"]
    generate_dataset(tmp_path / "sh", counts, 11, cfg, shard=(0, 2))
    _same_trees(tmp_path / "w1", tmp_path / "sh")
    assert len(_tree(tmp_path / "w1")) == 6 * 4 + 3
    meta = json.loads((tmp_path / "w1" / "test" / "meta.json").read_text())
    assert meta["complete"] and meta["samples_written"] == 2 and meta["seed"] == 11
    assert set(meta["class_boxes"]) == set(CLASS_NAMES)


def test_resume_rewrites_only_missing_files(tmp_path: Path, cfg: GeneratorConfig) -> None:
    generate_dataset(tmp_path, {"val": 2}, 3, cfg)
    seg = tmp_path / "val" / "seg_labels" / "000001.png"
    label = tmp_path / "val" / "label" / "000000.txt"
    before_seg, before_label = seg.read_bytes(), label.stat().st_mtime_ns
    seg.unlink()
    generate_dataset(tmp_path, {"val": 2}, 3, cfg)
    assert seg.read_bytes() == before_seg
    assert label.stat().st_mtime_ns == before_label  # complete samples are skipped
    with pytest.raises(DatasetError, match="generated with seed=3, this run has 4"):
        generate_dataset(tmp_path, {"val": 2}, 4, cfg)


def test_a_larger_num_grows_the_split_and_keeps_its_samples(
    tmp_path: Path, cfg: GeneratorConfig
) -> None:
    generate_dataset(tmp_path, {"val": 2}, 3, cfg)
    first = tmp_path / "val" / "label" / "000001.txt"
    before = first.stat().st_mtime_ns
    meta = generate_dataset(tmp_path, {"val": 3}, 3, cfg)["val"]
    assert first.stat().st_mtime_ns == before  # the written samples are kept as they are
    assert meta["num_samples"] == 3 and meta["samples_written"] == 3 and meta["complete"]
    whole = tmp_path / "whole"
    generate_dataset(whole, {"val": 3}, 3, cfg)  # grown == generated at that size at once
    for name in ("000000", "000002"):
        assert filecmp.cmp(
            tmp_path / "val" / "lidar" / f"{name}.bin", whole / "val" / "lidar" / f"{name}.bin"
        )
    with pytest.raises(DatasetError, match=r"num_samples=3, this run asks for 2.*not shrunk"):
        generate_dataset(tmp_path, {"val": 2}, 3, cfg)


def test_written_samples_read_back(tmp_path: Path, cfg: GeneratorConfig) -> None:
    generate_dataset(tmp_path, {"test": 2}, 5, cfg)
    split = DatasetSplit(tmp_path / "test")
    assert split.layout == "coopmap" and len(split) == 2 and split.names() == ["000000", "000001"]
    for i in range(2):
        ref = make_sample(cfg, 5, "test", i)
        s = split[i]
        assert np.array_equal(s.points, ref.points)
        np.testing.assert_allclose(s.boxes.params, ref.labels.boxes.params, atol=1e-6)
        assert np.array_equal(s.boxes.cls, ref.labels.boxes.cls)
        assert np.array_equal(s.seg, ref.labels.seg)
        assert np.array_equal(s.instances, ref.labels.instances)


def test_splits_draw_disjoint_scenes(cfg: GeneratorConfig) -> None:
    a = make_sample(cfg, 0, "train", 0).scene
    b = make_sample(cfg, 0, "test", 0).scene
    assert a.hall_seed != b.hall_seed
    assert [o.pose for o in a.objects] != [o.pose for o in b.objects]


@pytest.mark.slow
def test_every_class_in_at_least_3_percent_of_1000_samples(cfg: GeneratorConfig) -> None:
    counts = survey(cfg, 0, "train", range(1000), workers=2)
    present = (counts > 0).mean(axis=0)
    print("\nclass         share of samples   boxes")
    for name, p, n in zip(CLASS_NAMES, present, counts.sum(axis=0), strict=True):
        print(f"{name:12s}  {100 * p:6.1f} %  {n:8d}")
    assert present.shape == (NUM_CLASSES,)
    low = {CLASS_NAMES[c]: round(float(p), 3) for c, p in enumerate(present) if p < 0.03}
    assert not low, f"classes in fewer than 3 % of the samples: {low}"


def test_cli_generate_then_show(tmp_path: Path) -> None:
    from PIL import Image
    from typer.testing import CliRunner

    from coopmap.cli import app

    runner = CliRunner()
    out = tmp_path / "data"
    result = runner.invoke(app, ["generate", "--out", str(out), "--num", "4", "--seed", "2"])
    assert result.exit_code == 0, result.output
    assert "person" in result.output and "lift" in result.output  # the class table
    assert sorted(p.name for p in out.iterdir()) == ["test", "train"]  # 3 / 0 / 1
    assert len(DatasetSplit(out / "train")) == 3
    png = tmp_path / "s.png"
    result = runner.invoke(app, ["show", str(out / "train"), "--index", "1", "--out", str(png)])
    assert result.exit_code == 0, result.output
    img = np.asarray(Image.open(png))
    assert img.ndim == 3 and img.shape[1] > 3 * 608  # BEV | segmentation | instances
    result = runner.invoke(app, ["show", str(out / "train"), "--index", "7"])
    assert isinstance(result.exception, DatasetError)
    assert "out of range" in str(result.exception)
