"""The Detector's ground modes: auto levels a lifted and tilted scan like the level one,
fixed and lowest, the no-floor fallback, a given floor, the config, the CLI's floor report."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.detect import SCORE_THRESHOLD, Detection, Detector, DetectorConfig
from coopmap.errors import ConfigError
from coopmap.ground import FloorPose, rotation
from coopmap.model import build_model

torch.set_num_threads(1)
GEO = BEVGeometry(rows=96, cols=96)


@pytest.fixture(scope="module")
def model() -> torch.nn.Module:
    torch.manual_seed(2)
    return build_model("fast", geometry=GEO).eval()


def level_scene(seed: int = 0) -> np.ndarray:
    """(N, 4) a level scan (floor at z = -0.5 m with 1 cm noise, out to 12 m), two boxes."""
    rng = np.random.default_rng(seed)
    n = 12_000
    r, a = rng.uniform(0.5, 12, n), rng.uniform(-np.pi, np.pi, n)
    floor = np.column_stack([r * np.cos(a), r * np.sin(a), rng.normal(-0.5, 0.01, n)])
    boxes = [
        np.column_stack(
            [
                rng.uniform(x, x + 0.5, 800),
                rng.uniform(y, y + 0.5, 800),
                rng.uniform(-0.5, 1.2, 800),
            ]
        )
        for x, y in ((4.0, 0.0), (6.5, -2.0))
    ]
    pts = np.vstack([floor, *boxes])
    return np.column_stack([pts, rng.uniform(0, 1, len(pts))]).astype(np.float32)


def mount(level: np.ndarray, pose: FloorPose) -> np.ndarray:
    """The level scan as a sensor with ``pose`` over the floor sees it."""
    f = level[:, :3].astype(np.float64) + np.array([0.0, 0.0, 0.5])
    out = level.copy()
    out[:, :3] = (f - [0.0, 0.0, pose.height]) @ rotation(pose.roll, pose.pitch)
    return out


def _bev(d: Detection) -> np.ndarray:
    assert d.bev is not None
    return d.bev


def _same_boxes(a: np.ndarray, b: np.ndarray, k: int = 5) -> bool:
    """Each of a's top-k box centres has one of b's top-2k within 0.1 m (ties reorder)."""
    d = np.linalg.norm(a[:k, None, :3] - b[None, : 2 * k, :3], axis=2)
    return bool((d.min(axis=1) < 0.1).all())


def test_auto_levels_a_high_tilted_sensor_like_the_level_one(model) -> None:
    level = level_scene()
    pose = FloorPose(1.4, math.radians(4.0), math.radians(-3.0))
    det = Detector.from_model(model, score_threshold=0.0)  # ground="auto" is the default
    a, b = det(level), det(mount(level, pose))
    assert b.floor_source == "estimated" and b.floor_estimate is not None
    assert b.floor.height == pytest.approx(1.4, abs=0.01)
    assert math.degrees(b.floor.roll) == pytest.approx(4.0, abs=0.1)
    assert math.degrees(b.floor.pitch) == pytest.approx(-3.0, abs=0.1)
    # same BEV up to a few cells on the box edges, same boxes (levelled frame)
    assert np.mean(np.abs(_bev(a) - _bev(b)) > 0.05) < 0.01
    assert _same_boxes(a.boxes.params, b.boxes.params)
    assert np.mean(a.class_map == b.class_map) > 0.95
    # "fixed" with the default pose treats it as a 0.5 m level sensor: a different BEV
    fixed = Detector.from_model(model, score_threshold=0.0, ground="fixed")(mount(level, pose))
    assert fixed.floor_source == "fixed" and fixed.floor == FloorPose(0.5)
    occupied = [int((_bev(x)[2] > 0).sum()) for x in (a, b, fixed)]
    assert abs(occupied[1] - occupied[0]) < 0.05 * occupied[0]
    assert abs(occupied[2] - occupied[0]) > 0.2 * occupied[0]  # most of the floor is lost


def test_fixed_pose_and_given_floor(model) -> None:
    level = level_scene(1)
    pose = FloorPose(0.8, math.radians(2.0), math.radians(1.0))
    scan = mount(level, pose)
    fixed = Detector.from_model(
        model, score_threshold=0.0, ground="fixed", sensor_height=0.8, tilt=(pose.roll, pose.pitch)
    )(scan)
    given = Detector.from_model(model, score_threshold=0.0, ground="lowest")(scan, floor=pose)
    ref = Detector.from_model(model, score_threshold=0.0, ground="fixed")(level)
    for out in (fixed, given):
        # equal but for floor points within round-off of min_z
        assert np.mean(np.abs(_bev(out) - _bev(ref)) > 1e-4) < 0.01
        assert _same_boxes(ref.boxes.params, out.boxes.params)
    assert given.floor_source == "given" and fixed.floor_report()["height"] == 0.8


def test_lowest_uses_the_lowest_point(model) -> None:
    scan = level_scene(2)
    scan = np.vstack([scan, [[5.0, 0.0, -3.0, 0.0]]]).astype(np.float32)  # one stray point
    out = Detector.from_model(model, ground="lowest")(scan)
    assert out.floor_source == "lowest" and out.floor.height == pytest.approx(3.0)
    auto = Detector.from_model(model)(scan)  # auto is not fooled by it
    assert auto.floor.height == pytest.approx(0.5, abs=0.01)


def test_no_floor_falls_back_with_one_warning(model, caplog: pytest.LogCaptureFixture) -> None:
    rng = np.random.default_rng(3)
    walls = np.column_stack(
        [rng.uniform(2, 9, 3000), rng.uniform(-4, 4, 3000), rng.uniform(0.6, 2.0, 3000)]
    )
    scan = np.column_stack([walls, np.zeros(3000)]).astype(np.float32)
    det = Detector.from_model(model, sensor_height=0.7)
    with caplog.at_level(logging.WARNING, logger="coopmap.detect"):
        outs = [det(scan) for _ in range(3)]
    assert [o.floor_source for o in outs] == ["fallback"] * 3 and det.fallbacks == 3
    estimate = outs[0].floor_estimate
    assert outs[0].floor == FloorPose(0.7) and estimate is not None and not estimate.ok
    assert caplog.text.count("no floor found") == 1
    assert outs[0].floor_report()["estimate"]["ok"] is False


def test_smoothing_over_a_stream(model) -> None:
    level = level_scene(4)
    det = Detector.from_model(model, floor_smoothing=0.5)
    first = det(mount(level, FloorPose(0.60)))
    second = det(mount(level, FloorPose(0.64)))
    assert first.floor.height == pytest.approx(0.60, abs=0.01)
    assert second.floor_source == "smoothed"
    assert second.floor.height == pytest.approx(0.62, abs=0.01)
    det.reset()
    assert det(mount(level, FloorPose(0.64))).floor.height == pytest.approx(0.64, abs=0.01)


def test_config_defaults_and_errors(model) -> None:
    cfg = DetectorConfig()
    assert cfg.score_threshold == SCORE_THRESHOLD == 0.3 and cfg.ground == "auto"
    assert cfg.fixed_floor() == FloorPose(0.5)
    assert Detector.from_model(model, config=cfg.model_copy(update={"ground": "fixed"})).ground == (
        "fixed"
    )
    with pytest.raises(ConfigError, match="score_threshold"):
        Detector.from_model(model, score_threshold=2.0)
    with pytest.raises(ConfigError, match="ground"):
        Detector.from_model(model, ground="floor")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="sensor_height"):
        Detector.from_model(model, sensor_height=-1.0)
    assert Detector.from_model(model, ground_relative=True).ground == "lowest"
    threads = torch.get_num_threads()
    Detector.from_model(model, threads=3)
    assert torch.get_num_threads() == threads  # the Detector leaves torch's threads alone


def test_cli_detect_reports_the_floor(model, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from coopmap.cli import app
    from coopmap.io import write_points
    from coopmap.model import save_checkpoint

    weights = tmp_path / "w.pt"
    save_checkpoint(weights, model)
    scans = tmp_path / "scans"
    scans.mkdir()
    level = level_scene(5)
    write_points(scans / "high.pcd", mount(level, FloorPose(1.1, 0.03, -0.02)))
    write_points(scans / "level.ply", level)
    out = tmp_path / "out"
    args = ["detect", str(scans), "--out", str(out), "--weights", str(weights), "--no-png"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "detect.json").read_text())
    floors = {s["scan"]: s["floor"] for s in doc["scans"]}
    assert floors["high"]["source"] == "estimated"
    assert floors["high"]["height"] == pytest.approx(1.1, abs=0.01)
    assert floors["high"]["roll_deg"] == pytest.approx(math.degrees(0.03), abs=0.1)
    assert floors["level"]["height"] == pytest.approx(0.5, abs=0.01)
    assert "1.10 m" in res.output
    res = CliRunner().invoke(
        app, [*args, "--ground", "fixed", "--sensor-height", "0.9", "--tilt-deg", "1", "-2"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "detect.json").read_text())
    assert {s["floor"]["source"] for s in doc["scans"]} == {"fixed"}
    assert doc["scans"][0]["floor"]["pitch_deg"] == pytest.approx(-2.0)
    res = CliRunner().invoke(app, [*args, "--ground", "floor"])
    assert isinstance(res.exception, ConfigError)
    assert "--ground must be auto, fixed or lowest" in str(res.exception)


def test_floor_clearance_drops_the_floor_returns_only(model) -> None:
    scan = level_scene(6)
    keep = Detector.from_model(model, ground="fixed")(scan)
    clear = Detector.from_model(model, ground="fixed", floor_clearance=0.05)(scan)
    occupied = [int((_bev(d)[2] > 0).sum()) for d in (keep, clear)]
    assert occupied[1] < 0.3 * occupied[0]  # the floor cells are empty now
    boxes_cells = _bev(keep)[1] > 0.1  # cells with points well above the floor
    np.testing.assert_array_equal(_bev(clear)[1][boxes_cells], _bev(keep)[1][boxes_cells])
    with pytest.raises(ConfigError, match="floor_clearance"):
        Detector.from_model(model, floor_clearance=-0.1)


def test_class_map_is_the_argmax_without_small_pieces(model) -> None:
    from coopmap.model.decode import clean_class_map

    pts = level_scene(4)
    det = Detector.from_model(model, ground="fixed")(pts)
    assert det.class_map_argmax is not None
    geo = det.output_geometry
    np.testing.assert_array_equal(det.class_map, clean_class_map(det.class_map_argmax, geo, 0.08))
    bare = Detector.from_model(model, ground="fixed", seg_min_area=0.0)(pts)
    assert bare.class_map_argmax is not None
    np.testing.assert_array_equal(bare.class_map, bare.class_map_argmax)
    np.testing.assert_array_equal(bare.class_map_argmax, det.class_map_argmax)
    with pytest.raises(ConfigError, match="seg_min_area"):
        Detector.from_model(model, seg_min_area=-0.1)


def test_obstacles_are_the_returns_above_the_floor_and_ride_in_the_segmentation(model) -> None:
    from coopmap.bev import obstacle_mask
    from coopmap.classes import OBSTACLE

    det = Detector.from_model(model, ground="fixed")(level_scene(3))
    assert det.obstacles is not None and det.obstacles.shape == det.class_map.shape
    np.testing.assert_array_equal(
        det.obstacles, obstacle_mask(_bev(det), GEO, det.class_map.shape, 0.15)
    )
    # the two 0.5 x 0.5 m boxes at (4, 0) and (6.5, -2) rise 1.7 m; the floor does not count
    geo = det.output_geometry
    rows, cols = np.nonzero(det.obstacles)
    x = geo.min_x + (rows + 0.5) * geo.res_x
    y = geo.min_y + (cols + 0.5) * geo.res_y
    near = (np.abs(x - 4.25) < 0.6) & (np.abs(y - 0.25) < 0.6)
    near |= (np.abs(x - 6.75) < 0.6) & (np.abs(y + 1.75) < 0.6)
    assert near.all() and near.sum() >= 8
    seg = det.segmentation
    background = det.class_map == 0
    np.testing.assert_array_equal(seg[background & det.obstacles], OBSTACLE)
    np.testing.assert_array_equal(
        seg[~(background & det.obstacles)], det.class_map[~(background & det.obstacles)]
    )
    assert not (det.class_map == OBSTACLE).any()  # the class map itself stays 0..14
    with pytest.raises(ConfigError, match="obstacle_height"):
        Detector.from_model(model, obstacle_height=-0.1)
