"""Augmentation keeps points, boxes and segmentation masks consistent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D
from coopmap.train.augment import IGNORE, SceneTransform, augment_sample, sample_transform
from coopmap.train.config import AugmentConfig

GEO = BEVGeometry(rows=160, cols=160)


def _scene(rng: np.random.Generator, n: int = 4) -> tuple[Boxes, np.ndarray, np.ndarray]:
    """Disjoint boxes in the middle of the region, points inside them, their footprint mask."""
    centres = np.array([[4.0, -1.5], [4.0, 1.5], [6.5, -1.5], [6.5, 1.5]])[:n]  # well apart
    centres = centres + rng.uniform(-0.2, 0.2, centres.shape)
    params = np.stack(
        [
            centres[:, 0],
            centres[:, 1],
            rng.uniform(-0.3, 0.5, n),
            rng.uniform(0.3, 0.8, n),
            rng.uniform(0.5, 1.2, n),
            rng.uniform(0.4, 1.5, n),
            rng.uniform(-math.pi, math.pi, n),
        ],
        axis=1,
    )
    boxes = Boxes(np.arange(n) % 14, params)
    local = rng.uniform(-0.45, 0.45, (n, 50, 3)) * params[:, None, [4, 3, 5]]
    c, s = np.cos(params[:, 6])[:, None], np.sin(params[:, 6])[:, None]
    pts = np.empty((n, 50, 4), np.float32)
    pts[..., 0] = c * local[..., 0] - s * local[..., 1] + params[:, None, 0]
    pts[..., 1] = s * local[..., 0] + c * local[..., 1] + params[:, None, 1]
    pts[..., 2] = local[..., 2] + params[:, None, 2]
    pts[..., 3] = rng.uniform(0, 1, (n, 50))
    seg = _paint(boxes, GEO)
    return boxes, pts.reshape(-1, 4), seg


def _paint(boxes: Boxes, geo: BEVGeometry, margin: float = 0.0) -> np.ndarray:
    """(rows, cols) uint8: class+1 where a cell centre lies inside a box (enlarged by margin)."""
    xs, ys = geo.cell_centres()
    xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    flat = np.c_[xy, np.zeros(len(xy))]
    inside = boxes.with_(
        params=np.c_[boxes.params[:, :2], np.zeros(len(boxes)), boxes.params[:, 3:]]
    )
    hit = (
        inside.contains_points(flat, margin=margin) if len(boxes) else np.zeros((0, len(xy)), bool)
    )
    seg = np.zeros(len(xy), np.uint8)
    for k in range(len(boxes)):
        seg[hit[k]] = boxes.cls[k] + 1
    return seg.reshape(geo.shape)


@pytest.mark.parametrize("seed", range(6))
def test_points_stay_inside_their_boxes(seed: int) -> None:
    rng = np.random.default_rng(seed)
    boxes, pts, seg = _scene(rng)
    inside_before = boxes.contains_points(pts)
    assert inside_before.any(axis=0).all()
    t = SceneTransform(
        flip=bool(seed % 2), pose=Pose2D(rng.uniform(-1.3, 1.3), 0.0, rng.uniform(-0.5, 0.5))
    )
    new_pts, new_boxes, _ = augment_sample(pts, boxes, seg, t, GEO)
    assert len(new_boxes) == len(boxes)  # all centres stay in the region
    np.testing.assert_array_equal(new_boxes.contains_points(new_pts), inside_before)
    np.testing.assert_allclose(new_pts[:, 2:], pts[:, 2:])  # z and intensity unchanged
    np.testing.assert_allclose(new_boxes.params[:, 2:6], boxes.params[:, 2:6])


def test_flip_mirrors_y_and_yaw() -> None:
    boxes = Boxes([0], [[4.0, 1.5, 0.2, 0.5, 0.4, 1.7, 0.3]])
    pts = np.array([[4.0, 1.5, 0.2, 0.7]], np.float32)
    new_pts, new_boxes, _ = augment_sample(pts, boxes, None, SceneTransform(flip=True), GEO)
    np.testing.assert_allclose(new_pts, [[4.0, -1.5, 0.2, 0.7]])
    np.testing.assert_allclose(new_boxes.params, [[4.0, -1.5, 0.2, 0.5, 0.4, 1.7, -0.3]])


def test_rotation_and_shift_move_boxes_like_points() -> None:
    boxes = Boxes([3], [[5.0, 0.0, 0.0, 0.8, 1.2, 1.1, 0.0]])
    t = SceneTransform(pose=Pose2D(1.0, 0.0, math.pi / 6))
    _, moved, _ = augment_sample(np.zeros((0, 4), np.float32), boxes, None, t, GEO)
    np.testing.assert_allclose(moved.xy, [[5.0 * math.cos(math.pi / 6) + 1.0, 2.5]], atol=1e-12)
    np.testing.assert_allclose(moved.yaw, [math.pi / 6])


def test_inverse_undoes_apply() -> None:
    rng = np.random.default_rng(3)
    t = SceneTransform(flip=True, pose=Pose2D(0.7, 0.0, -0.4))
    xy = rng.normal(size=(20, 2))
    np.testing.assert_allclose(t.inverse_xy(t.apply_xy(xy)), xy, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_seg_pixels_move_with_the_boxes(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    boxes, pts, seg = _scene(rng)
    t = SceneTransform(
        flip=bool(seed % 2), pose=Pose2D(rng.uniform(-1.3, 1.3), 0.0, rng.uniform(-0.5, 0.5))
    )
    _, moved, warped = augment_sample(pts, boxes, seg, t, GEO)
    assert warped is not None and warped.dtype == np.uint8 and warped.shape == seg.shape
    # nearest-cell warping is exact up to one cell diagonal at the footprint borders
    cell = math.hypot(GEO.res_x, GEO.res_y)
    core = _paint(moved.with_(params=moved.params - [0, 0, 0, 2 * cell, 2 * cell, 0, 0]), GEO)
    halo = _paint(moved, GEO, margin=cell)
    known = warped != IGNORE
    assert (warped[core > 0] == core[core > 0]).all()
    assert (warped[known & (halo == 0)] == 0).all()
    # the warped mask has about as many labelled cells as the original
    labelled = int(((warped > 0) & known).sum())
    assert abs(labelled - int((seg > 0).sum())) < 0.1 * (seg > 0).sum()


def test_cells_from_outside_become_ignore() -> None:
    seg = np.zeros(GEO.shape, np.uint8)
    # shift the scene forward 1 m: the first 1 m of rows comes from behind the sensor
    warped = SceneTransform(pose=Pose2D(1.0, 0.0, 0.0)).warp_grid(seg, GEO)
    rows_1m = round(1.0 / GEO.res_x)
    assert (warped[:rows_1m] == IGNORE).all()
    assert (warped[rows_1m:] == 0).all()
    # existing ignore cells move with the scene
    seg[100:110, 50:60] = IGNORE
    warped = SceneTransform(pose=Pose2D(1.0, 0.0, 0.0)).warp_grid(seg, GEO)
    assert (warped[100 + rows_1m : 110 + rows_1m, 50:60] == IGNORE).all()


def test_boxes_leaving_the_region_are_dropped() -> None:
    boxes = Boxes(
        [0, 1], [[0.5, 0.0, 0.0, 0.5, 0.5, 1.0, 0.0], [5.0, 0.0, 0.0, 0.5, 0.5, 1.0, 0.0]]
    )
    _, moved, _ = augment_sample(
        np.zeros((0, 4), np.float32), boxes, None, SceneTransform(pose=Pose2D(-1.0)), GEO
    )
    assert moved.cls.tolist() == [1]
    np.testing.assert_allclose(moved.x, [4.0])


def test_sample_transform_distribution() -> None:
    cfg = AugmentConfig()
    rng = np.random.default_rng(0)
    ts = [sample_transform(rng, cfg) for _ in range(4000)]
    flips = np.mean([t.flip for t in ts])
    moved = [t for t in ts if t.pose != Pose2D()]
    assert abs(flips - 0.5) < 0.03
    assert abs(len(moved) / len(ts) - 0.66) < 0.03
    dx = np.array([t.pose.x for t in moved])
    yaw = np.array([t.pose.yaw for t in moved])
    assert np.all(np.abs(dx) <= 1.3) and np.all(np.abs(yaw) <= math.pi / 6)
    assert dx.std() > 0.6 and yaw.std() > 0.25  # roughly uniform, not collapsed
    assert all(t.pose.y == 0.0 for t in ts)
    off = AugmentConfig(enabled=False)
    assert all(sample_transform(rng, off).is_identity for _ in range(10))


def test_warp_rejects_wrong_shape() -> None:
    with pytest.raises(ValueError, match=r"grid shape \(10, 10\)"):
        SceneTransform(flip=True).warp_grid(np.zeros((10, 10), np.uint8), GEO)
