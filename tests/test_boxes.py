"""The Boxes container: corners, SE(2) transforms, BEV pixels, point membership, rows."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopmap.bev import BEVGeometry
from coopmap.boxes import Boxes, footprint_polygon, footprint_windows, rasterize_footprints
from coopmap.geometry import Pose2D, angle_diff


def sample_boxes(n: int = 20, seed: int = 0) -> Boxes:
    rng = np.random.default_rng(seed)
    params = np.column_stack(
        [
            rng.uniform(0, 10, n), rng.uniform(-5, 5, n), rng.uniform(0, 1, n),
            rng.uniform(0.2, 1.5, n), rng.uniform(0.2, 2.0, n), rng.uniform(0.3, 2.0, n),
            rng.uniform(-math.pi, math.pi, n),
        ]
    )  # fmt: skip
    return Boxes(rng.integers(0, 14, n), params, rng.random(n).astype(np.float32), np.arange(n))


def test_corners_of_an_axis_aligned_and_a_turned_box() -> None:
    b = Boxes([2], [[1.0, 2.0, 0.5, 0.4, 1.0, 1.0, 0.0]])
    np.testing.assert_allclose(b.corners_bev()[0], [[1.5, 2.2], [0.5, 2.2], [0.5, 1.8], [1.5, 1.8]])
    turned = b.with_(params=[[1.0, 2.0, 0.5, 0.4, 1.0, 1.0, math.pi / 2]])
    # heading +y: the front-left corner lies at +l/2 along y and +w/2 towards -x
    np.testing.assert_allclose(
        turned.corners_bev()[0], [[0.8, 2.5], [0.8, 1.5], [1.2, 1.5], [1.2, 2.5]], atol=1e-12
    )
    c3 = b.corners_3d()[0]
    assert (
        c3.shape == (8, 3) and c3[:4, 2] == pytest.approx(0.0) and c3[4:, 2] == pytest.approx(1.0)
    )


def test_corners_are_counter_clockwise_with_the_right_area() -> None:
    b = sample_boxes()
    c = b.corners_bev()
    x, y = c[..., 0], c[..., 1]
    area = 0.5 * (x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1)
    np.testing.assert_allclose(area, b.w * b.l)  # positive: counter-clockwise


@settings(max_examples=40, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-4 * math.pi, 4 * math.pi))
def test_transform_round_trip_with_inverse(x: float, y: float, yaw: float) -> None:
    b = sample_boxes(8)
    pose = Pose2D(x, y, yaw)
    world = b.transform(pose, "map")
    assert world.frame == "map"
    back = world.transform(pose.inverse(), "sensor")
    np.testing.assert_allclose(back.params[:, :6], b.params[:, :6], atol=1e-9)
    assert angle_diff(back.yaw, b.yaw).max() < 1e-9
    # corners move with the pose
    np.testing.assert_allclose(world.corners_bev(), pose.apply(b.corners_bev()), atol=1e-9)
    np.testing.assert_array_equal(world.cls, b.cls)
    np.testing.assert_array_equal(world.ids, b.ids)


def test_pixels_round_trip() -> None:
    g = BEVGeometry()
    b = sample_boxes()
    px = b.to_pixels(g)
    assert px[:, 0] == pytest.approx((b.x - g.min_x) * 608 / 10)
    assert px[:, 1] == pytest.approx((b.y - g.min_y) * 608 / 10)
    back = Boxes.from_pixels(b.cls, px, g, z=b.z, h=b.h, score=b.score)
    np.testing.assert_allclose(back.params, b.params, atol=1e-12)
    small = g.downsampled(4)
    np.testing.assert_allclose(b.to_pixels(small)[:, :4], px[:, :4] / 4)


def test_contains_points() -> None:
    b = Boxes([6], [[2.0, 1.0, 0.5, 0.6, 1.2, 1.0, math.radians(30)]])
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    local = np.array(
        [
            [0, 0, 0],
            [0.55, 0.25, 0.4],
            [0.65, 0, 0],
            [0, 0.35, 0],
            [0, 0, 0.6],
            [-0.59, -0.29, -0.49],
        ]
    )
    pts = np.column_stack(
        [
            2 + c * local[:, 0] - s * local[:, 1],
            1 + s * local[:, 0] + c * local[:, 1],
            0.5 + local[:, 2],
        ]
    )
    assert b.contains_points(pts)[0].tolist() == [True, True, False, False, False, True]
    assert b.contains_points(pts, margin=0.11)[0].tolist() == [True] * 6


def test_rows_round_trip_indexing_and_concat() -> None:
    b = sample_boxes(6)
    rows = b.to_rows(with_score=True)
    back = Boxes.from_rows(rows, with_score=True)
    np.testing.assert_array_equal(back.cls, b.cls)
    np.testing.assert_allclose(back.params, b.params)
    np.testing.assert_allclose(back.score, b.score, rtol=1e-7)
    sel = b[b.score > 0.5]
    assert len(sel) == int((b.score > 0.5).sum())
    assert len(Boxes.concat([b, b[1:3]])) == 8 and len(b[2]) == 1
    with pytest.raises(ValueError, match="different frames"):
        Boxes.concat([b, b.with_(frame="map")])


def test_direction_confidence_defaults_to_sure_and_follows_every_selection() -> None:
    b = sample_boxes(5)
    assert b.yaw_conf.dtype == np.float32 and (b.yaw_conf == 1).all()  # ground truth: sure
    conf = np.array([0.1, 0.9, 0.5, 0.0, 1.0], np.float32)
    b = b.with_(yaw_conf=conf)
    np.testing.assert_array_equal(b[np.array([4, 0])].yaw_conf, conf[[4, 0]])
    np.testing.assert_array_equal(b[1:3].yaw_conf, conf[1:3])
    np.testing.assert_array_equal(Boxes.concat([b, sample_boxes(2)]).yaw_conf, [*conf, 1, 1])
    moved = b.transform(Pose2D(1.0, 2.0, 0.7), "map")
    np.testing.assert_array_equal(moved.yaw_conf, conf)
    np.testing.assert_array_equal(b.with_(score=b.score / 2).yaw_conf, conf)


def test_invalid_boxes_raise() -> None:
    with pytest.raises(ValueError, match=r"Boxes\.cls must lie in 0\.\.13, got \[14\]"):
        Boxes([14], np.zeros((1, 7)))
    with pytest.raises(ValueError, match=r"non-finite values in rows \[1\]"):
        Boxes([0, 1], [[0] * 7, [0, np.nan, 0, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"Boxes\.score has 2 entries, params has 1"):
        Boxes([0], np.zeros((1, 7)), score=[0.5, 0.6])
    with pytest.raises(
        ValueError, match=r"yaw_conf must lie in \[0, 1\], got \[1\.5\] in rows \[1\]"
    ):
        Boxes([0, 1], np.zeros((2, 7)), yaw_conf=[0.5, 1.5])
    with pytest.raises(ValueError, match=r"Boxes\.yaw_conf has 1 entries, params has 2"):
        Boxes([0, 1], np.zeros((2, 7)), yaw_conf=[0.5])


# footprints ---------------------------------------------------------------------------
def test_footprint_polygon_matches_the_corners_and_grows_each_side() -> None:
    b = sample_boxes(6, seed=3)
    for k in range(len(b)):
        pose = Pose2D(float(b.x[k]), float(b.y[k]), float(b.yaw[k]))
        dims = (float(b.w[k]), float(b.l[k]), float(b.h[k]))
        poly = footprint_polygon(dims, pose)
        np.testing.assert_allclose(np.asarray(poly.exterior.coords)[:4], b.corners_bev()[k])
        assert poly.area == pytest.approx(b.w[k] * b.l[k])
        grown = footprint_polygon(dims, pose, grow=0.1)
        assert grown.area == pytest.approx((b.w[k] + 0.2) * (b.l[k] + 0.2))


def test_rasterised_footprint_is_the_cells_whose_centre_is_inside() -> None:
    geo = BEVGeometry().downsampled(4)
    b = sample_boxes(12, seed=5)
    grid = rasterize_footprints(b, geo)
    xs, ys = geo.cell_centres()
    xy = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    flat = b.with_(params=b.params * [1, 1, 0, 1, 1, 1, 1]).contains_points(
        np.c_[xy, np.zeros(len(xy))]
    )  # (N, cells): centre inside box n (z flattened)
    expected = np.zeros(len(xy), np.uint8)
    for k in range(len(b)):  # later boxes over earlier ones
        expected[flat[k]] = b.cls[k] + 1
    np.testing.assert_array_equal(grid, expected.reshape(geo.shape))


def test_axis_aligned_footprint_cell_count_and_window_order() -> None:
    geo = BEVGeometry()  # 10 m / 608 = 0.01645 m cells
    x0, y0 = float(geo.cell_centres()[0][200]), float(geo.cell_centres()[1][300])
    b = Boxes([3, 5], [[x0, y0, 0, 0.5, 1.0, 1, 0], [50.0, 50.0, 0, 1, 1, 1, 0]])
    windows = list(footprint_windows(b, geo, order=[1, 0]))
    assert [k for k, *_ in windows] == [0]  # box 1 lies off the grid
    _, rows, cols, inside = windows[0]
    # 1.0 m along x (rows) and 0.5 m along y (cols) about a cell centre: 61 x 31 centres
    assert (
        inside.sum() == 61 * 31 == (2 * int(0.5 / geo.res_x) + 1) * (2 * int(0.25 / geo.res_y) + 1)
    )
    assert rows.start <= 200 < rows.stop and cols.start <= 300 < cols.stop
