"""The simulator randomised for transfer: mounts, calib files, effects, clutter, groups."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from coopmap.dataset import DatasetSplit, Sample, read_calib_file, write_sample
from coopmap.errors import DatasetError
from coopmap.ground import FloorPose, level_points
from coopmap.model.losses import ClassBalance
from coopmap.sim.assets.objects import TALL_CLUTTER, make_clutter
from coopmap.sim.generate import load_generator_config, make_sample
from coopmap.sim.lidar import ScanEffects
from coopmap.sim.scene import MountConfig


def test_level_points_puts_a_tilted_floor_at_floor_z() -> None:
    floor = FloorPose(1.3, math.radians(4.0), math.radians(-3.0))
    rng = np.random.default_rng(0)
    xy = rng.uniform(-8, 8, size=(200, 2))
    on_floor = np.c_[xy, np.zeros(200)]  # floor frame
    r = floor.rotation()
    sensor = (on_floor - [0.0, 0.0, floor.height]) @ r  # p_s = R^T (p_f - t)
    out = level_points(np.c_[sensor, np.ones(200)], floor, floor_z=-0.5)
    np.testing.assert_allclose(out[:, 2], -0.5, atol=1e-5)
    np.testing.assert_allclose(out[:, :2], xy, atol=1e-5)
    assert out.dtype == np.float32 and (out[:, 3] == 1).all()


def test_calib_file_round_trip_and_errors(tmp_path: Path) -> None:
    from coopmap.boxes import Boxes

    floor = FloorPose(1.75, 0.031, -0.052)
    boxes = Boxes(np.array([0]), np.array([[2.0, 1.0, 0.35, 0.6, 0.4, 1.7, 0.3]]))
    pts = np.zeros((5, 4), np.float32)
    write_sample(tmp_path, "000000", Sample("000000", pts, boxes, None, None, floor))
    write_sample(tmp_path, "000001", Sample("000001", pts, boxes))
    (tmp_path / "meta.json").write_text("{}")
    split = DatasetSplit(tmp_path)
    got = split[0].floor
    assert got is not None
    assert got.height == pytest.approx(1.75) and got.roll == pytest.approx(0.031)
    assert split[1].floor is None  # no calib file: the paper's mount
    bad = tmp_path / "bad.txt"
    bad.write_text("1.0 nope 0")
    with pytest.raises(DatasetError, match="expected 3 numbers"):
        read_calib_file(bad)
    bad.write_text("-1 0 0")
    with pytest.raises(DatasetError, match="implausible sensor pose"):
        read_calib_file(bad)


def test_randomised_sample_is_labelled_in_the_levelled_frame() -> None:
    cfg = load_generator_config("randomised")
    res = make_sample(cfg, seed=11, split="train", index=3, nthreads=1)
    sample = res.to_sample()
    assert sample.floor is not None
    fl = sample.floor
    assert 0.3 <= fl.height <= 2.0
    assert abs(fl.roll) <= math.radians(5.0) + 1e-9 and abs(fl.pitch) <= math.radians(5.0) + 1e-9
    levelled = level_points(sample.points, fl)
    near = np.hypot(levelled[:, 0], levelled[:, 1]) < 8.0
    low = levelled[near & (levelled[:, 2] < -0.3), 2]
    assert low.size > 100 and abs(float(np.median(low)) + 0.5) < 0.03  # the floor at -0.5 m
    b = sample.boxes
    if len(b):  # box centres at half their height above the levelled floor
        np.testing.assert_allclose(b.params[:, 2], b.params[:, 5] / 2 - 0.5, atol=1e-6)


def test_default_generator_keeps_the_paper_mount() -> None:
    cfg = load_generator_config()
    assert not cfg.scene.mount.random and not cfg.effects.active and not cfg.lidar_mix
    res = make_sample(cfg, seed=11, split="train", index=3, nthreads=1)
    assert res.to_sample().floor is None
    assert res.scene.floor_pose() == FloorPose(0.5)


def test_mount_draws_stay_in_their_ranges() -> None:
    m = MountConfig(random=True, nominal_p=0.5, max_tilt_deg=5.0)
    rng = np.random.default_rng(1)
    poses = [m.draw(rng) for _ in range(400)]
    h = np.array([p.height for p in poses])
    tilt = np.array([[p.roll, p.pitch] for p in poses])
    assert h.min() >= 0.3 and h.max() <= 2.0
    assert 0.3 < np.mean((h >= 0.4) & (h <= 0.7)) < 0.8
    assert np.abs(tilt).max() <= math.radians(5.0)
    with pytest.raises(ValueError, match="height_range"):
        MountConfig(height_range=(0.0, 1.0))


def test_tall_clutter_and_the_unchanged_default_stream() -> None:
    a = make_clutter(np.random.default_rng(5))
    b = make_clutter(np.random.default_rng(5), tall_p=0.0)
    assert a.name == b.name  # tall_p = 0 draws nothing extra
    names = {make_clutter(np.random.default_rng(s), tall_p=1.0).name for s in range(40)}
    assert names <= {f"clutter/{k}" for k in TALL_CLUTTER} and len(names) >= 4
    heights = [make_clutter(np.random.default_rng(s), tall_p=1.0).dims[2] for s in range(40)]
    assert max(heights) > 1.8


def test_walking_groups_put_people_close_together() -> None:
    from coopmap.sim.scene import SceneConfig, sample_scene

    cfg = SceneConfig(
        n_min_people=2, n_max_people=2, n_max_robots=0, n_min_objects=0, n_max_objects=0,
        group_p=1.0, hall={"enabled": False},
    )  # fmt: skip
    scene = sample_scene(cfg, np.random.default_rng(3))
    people = [o for o in scene.objects if o.class_id == 0]
    assert len(people) >= 3  # at least one mate joined
    xy = np.array([[o.pose.x, o.pose.y] for o in people])
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min(axis=1).min() < 1.3


def test_scan_effects_drop_dark_returns_and_switch_intensity_off() -> None:
    cfg = load_generator_config()
    plain = make_sample(cfg, seed=2, split="test", index=0, nthreads=1)
    dark = cfg.model_copy(
        update={"effects": ScanEffects(dark_dropout=1.0, dark_level=0.2, intensity_off_p=1.0)}
    )
    res = make_sample(dark, seed=2, split="test", index=0, nthreads=1)
    assert len(res.points) < len(plain.points)
    assert (res.points[:, 3] == 0).all()


def test_class_balance_weights_rare_classes_up() -> None:
    bal = ClassBalance(4)
    assert torch.equal(bal.weights(), torch.ones(4))
    labels = torch.zeros(2, 10, 10, dtype=torch.int64)
    labels[0, :2, :2] = 1  # 4 cells of class 1
    labels[1, :5] = 2  # 50 cells of class 2
    labels[1, 9, 9] = 255  # ignored
    bal.update(labels)
    w = bal.weights()
    assert w[1] > w[2] > w[0]
    assert w[3] == pytest.approx(bal.w_max)  # never seen
    assert w.min() >= bal.w_min and w.max() <= bal.w_max
