"""Detection sources: the oracle's noise statistics, misses, false positives, confusions
and determinism; the cnn source's error without weights; the source registry."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.boxes import Boxes
from coopmap.errors import ModelError, ScenarioError
from coopmap.geometry import Pose2D, angle_diff
from coopmap.scenario import (
    OUTPUT_GEOMETRY,
    DetectionSource,
    OracleConfig,
    OracleSource,
    RobotScan,
    make_source,
)
from coopmap.scenario.sources import load_oracle_config

N = 4000


def many_objects(n: int = N, seed: int = 0) -> RobotScan:
    """A scan 'seeing' n objects (ids 1..n) spread over the BEV region."""
    rng = np.random.default_rng(seed)
    params = np.column_stack(
        [
            rng.uniform(1, 9, n),
            rng.uniform(-4, 4, n),
            np.zeros(n),
            np.full(n, 0.5),
            np.full(n, 0.8),
            np.ones(n),
            rng.uniform(-3, 3, n),
        ]
    )
    boxes = Boxes(rng.integers(0, 14, n), params, ids=np.arange(1, n + 1), frame="sensor")
    cmap = np.zeros(OUTPUT_GEOMETRY.shape, np.uint8)
    cmap[10:20, 10:20] = 4
    return RobotScan(
        "r1",
        1.0,
        Pose2D(),
        np.zeros((0, 4), np.float32),
        np.zeros(0, np.int32),
        boxes,
        np.full(n, 20),
        cmap,
    )


def test_default_noise_matches_the_issue() -> None:
    cfg = load_oracle_config("default")
    assert (cfg.sigma_xy, cfg.sigma_yaw, cfg.miss_rate, cfg.false_positive_rate) == (
        0.05,
        0.05,
        0.05,
        0.02,
    )
    assert cfg == OracleConfig()


def test_oracle_noise_statistics() -> None:
    scan = many_objects()
    boxes, cmap = OracleSource().detect(scan)
    true = boxes[boxes.ids > 0]
    fp = boxes[boxes.ids < 0]
    miss = 1 - len(true) / N
    assert 0.035 < miss < 0.065  # 5 % +- 3 sigma
    ref = scan.visible.params[true.ids - 1]
    dxy = true.params[:, :2] - ref[:, :2]
    assert np.abs(dxy.mean(axis=0)).max() < 0.004
    assert dxy.std(axis=0) == pytest.approx([0.05, 0.05], abs=0.004)
    dyaw = (true.yaw - ref[:, 6] + np.pi) % (2 * np.pi) - np.pi
    assert dyaw.std() == pytest.approx(0.05, abs=0.004)
    assert np.array_equal(true.cls, scan.visible.cls[true.ids - 1])  # no confusion by default
    assert np.allclose(true.params[:, 2:6], ref[:, 2:6])  # z and dims exact (sigma_dims 0)
    assert (true.score >= 0.6).all() and (true.score <= 1.0).all()
    assert 0.02 * N - 4 * np.sqrt(0.02 * N) < len(fp) < 0.02 * N + 4 * np.sqrt(0.02 * N)
    assert (fp.score >= 0.3).all() and (fp.score <= 0.6).all()
    assert boxes.frame == "sensor" and cmap.shape == (152, 152) and cmap.dtype == np.uint8
    assert (cmap[10:20, 10:20] == 4).all()  # the true footprints are kept


def test_oracle_confusions_and_flips() -> None:
    scan = many_objects()
    cfg = OracleConfig(
        miss_rate=0.0,
        false_positive_rate=0.0,
        sigma_xy=0.0,
        sigma_yaw=0.0,
        confusion_rate=0.2,
        flip_rate=0.3,
    )
    boxes, _ = OracleSource(cfg).detect(scan)
    assert len(boxes) == N and (boxes.ids > 0).all()
    changed = boxes.cls != scan.visible.cls
    assert changed.mean() == pytest.approx(0.2, abs=0.03)
    flipped = angle_diff(boxes.yaw, scan.visible.yaw) > 3.0
    assert flipped.mean() == pytest.approx(0.3, abs=0.03)
    assert np.allclose(angle_diff(boxes.yaw, scan.visible.yaw, period=np.pi), 0.0, atol=1e-9)


def test_oracle_false_positives_are_painted() -> None:
    scan = many_objects(n=0)
    cfg = OracleConfig(false_positive_rate=1.0)
    boxes, cmap = OracleSource(cfg).detect(scan)
    assert len(boxes) == 1 and boxes.ids[0] == -1  # one draw for an empty frame
    assert (cmap == boxes.cls[0] + 1).sum() > 10


def test_oracle_is_seeded() -> None:
    scan = many_objects(n=200)
    a, _ = OracleSource().detect(scan)
    b, _ = OracleSource().detect(scan)
    assert np.array_equal(a.params, b.params) and np.array_equal(a.cls, b.cls)
    later = RobotScan(**{**scan.__dict__, "stamp": 1.1})
    c, _ = OracleSource().detect(later)
    assert not np.array_equal(a.params[:10], c.params[:10])
    d, _ = OracleSource(OracleConfig(seed=1)).detect(scan)
    assert not np.array_equal(a.params[:10], d.params[:10])


def test_sources_share_the_protocol(tmp_path) -> None:
    src = make_source("oracle")
    assert isinstance(src, DetectionSource) and src.geometry == OUTPUT_GEOMETRY
    with pytest.raises(ScenarioError, match="unknown detection source 'lidar'"):
        make_source("lidar")
    with pytest.raises(ModelError, match="does not exist"):
        make_source("cnn", weights=tmp_path / "missing.pt")


def test_oracle_config_rejects_bad_values() -> None:
    from coopmap.config import config_from_dict
    from coopmap.errors import ConfigError

    with pytest.raises(ConfigError, match="miss_rate"):
        config_from_dict(OracleConfig, {"miss_rate": 1.5})
    with pytest.raises(ConfigError, match="score_range"):
        config_from_dict(OracleConfig, {"score_range": [0.9, 0.2]})
    with pytest.raises(ConfigError, match="sigma: unknown key"):
        config_from_dict(OracleConfig, {"sigma": 0.1})


def test_cnn_source_runs_the_network_on_a_scan() -> None:
    import torch

    from coopmap.detect import Detector
    from coopmap.model import build_model

    torch.manual_seed(0)
    torch.set_num_threads(2)
    model = build_model("fast").eval()  # untrained: only the plumbing is checked
    source = make_source("cnn", detector=Detector.from_model(model, keep_bev=False))
    assert isinstance(source, DetectionSource) and not source.needs_segmentation
    rng = np.random.default_rng(0)
    pts = np.column_stack(
        [
            rng.uniform(0, 10, 5000),
            rng.uniform(-5, 5, 5000),
            rng.uniform(-0.5, 1, 5000),
            np.zeros(5000),
        ]
    )
    scan = RobotScan(
        "r1",
        0.0,
        Pose2D(),
        pts.astype(np.float32),
        np.full(5000, -1, np.int32),
        Boxes.empty(),
        np.zeros(0, np.int64),
        None,
    )
    boxes, cmap = source.detect(scan)
    assert boxes.frame == "sensor"
    assert cmap.shape == source.geometry.shape and cmap.dtype == np.uint8
    assert source.timings and {"bev", "network", "decode"} <= set(source.timings[0])
