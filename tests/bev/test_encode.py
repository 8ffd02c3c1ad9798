"""The BEV encoder against an independent per-point loop, and its edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coopmap.bev import BEVGeometry, encode, encode_batch_torch, ground_level
from coopmap.bev.encode import ground_relative_geometry, obstacle_mask
from coopmap.errors import InputError


def encode_loop(points: np.ndarray, g: BEVGeometry, ground_relative: bool = False) -> np.ndarray:
    """DESIGN.md §2 written point by point in plain Python (float32 inputs, float64 maths)."""
    pts = np.asarray(points, dtype=np.float32)
    rows4 = [
        tuple(float(v) for v in p[:4])
        if len(p) >= 4
        else (float(p[0]), float(p[1]), float(p[2]), 0.0)
        for p in pts
    ]
    valid = [p for p in rows4 if all(math.isfinite(v) for v in p)]
    in_xy = [p for p in valid if g.min_x <= p[0] < g.max_x and g.min_y <= p[1] < g.max_y]
    min_z, max_z = g.min_z, g.max_z
    if ground_relative and in_xy:
        min_z = min(p[2] for p in in_xy)
        max_z = min_z + (g.max_z - g.min_z)
    count: dict[tuple[int, int], int] = {}
    best: dict[tuple[int, int], tuple[float, float]] = {}
    for x, y, z, i in in_xy:
        if not min_z <= z <= max_z:
            continue
        r = min(math.floor((x - g.min_x) / g.res_x), g.rows - 1)
        c = min(math.floor((y - g.min_y) / g.res_y), g.cols - 1)
        h = float(np.float32((z - min_z) / (max_z - min_z)))
        count[r, c] = count.get((r, c), 0) + 1
        if (r, c) not in best or (h, i) > best[r, c]:
            best[r, c] = (h, i)
    out = np.zeros((3, g.rows, g.cols), dtype=np.float32)
    for (r, c), (h, i) in best.items():
        out[0, r, c] = max(i, 0.0)
        out[1, r, c] = h
        out[2, r, c] = min(1.0, math.log(count[r, c] + 1) / math.log(64))
    return out


def assert_same(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape and a.dtype == np.float32
    np.testing.assert_array_equal(a[2] > 0, b[2] > 0)  # same occupied cells
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_allclose(a[2], b[2], rtol=0, atol=1e-6)


@st.composite
def geometries(draw: st.DrawFn) -> BEVGeometry:
    min_x = draw(st.sampled_from([0.0, -2.5, 0.1, 1.0]))
    min_y = draw(st.sampled_from([-5.0, -1.3, 0.0]))
    min_z = draw(st.sampled_from([-0.5, -1.0, 0.25]))
    return BEVGeometry(
        min_x=min_x,
        max_x=min_x + draw(st.sampled_from([10.0, 3.0, 0.7])),
        min_y=min_y,
        max_y=min_y + draw(st.sampled_from([10.0, 2.0, 1.1])),
        min_z=min_z,
        max_z=min_z + draw(st.sampled_from([3.5, 1.0])),
        rows=draw(st.integers(1, 13)),
        cols=draw(st.integers(1, 9)),
    )


def axis_values(lo: float, hi: float, cells: int) -> st.SearchStrategy[float]:
    """float32 values near an axis: anywhere around it, or exactly on / next to a boundary or cell edge."""
    res = (hi - lo) / cells
    edges = [float(np.float32(lo + k * res)) for k in range(cells + 1)] + [lo, hi]
    near = [
        float(np.nextafter(np.float32(e), np.float32(s))) for e in edges for s in (-np.inf, np.inf)
    ]
    return st.one_of(
        st.floats(lo - 0.5, hi + 0.5).map(lambda v: float(np.float32(v))),
        st.sampled_from(edges + near),
        st.sampled_from([lo, hi]),
    )


@st.composite
def clouds(draw: st.DrawFn, g: BEVGeometry) -> np.ndarray:
    """(n, 4) float32 clouds with boundary points, repeated cells and a few NaN / inf entries."""
    n = draw(st.integers(0, 60))
    columns = [
        draw(st.lists(axis_values(g.min_x, g.max_x, g.rows), min_size=n, max_size=n)),
        draw(st.lists(axis_values(g.min_y, g.max_y, g.cols), min_size=n, max_size=n)),
        draw(st.lists(axis_values(g.min_z, g.max_z, 4), min_size=n, max_size=n)),
        draw(st.lists(st.sampled_from([0.0, 1.0, 7.0, 0.5, 200.0]), min_size=n, max_size=n)),
    ]
    cloud = np.array(columns, dtype=np.float32).T.reshape(n, 4)
    if n:
        bad_rows = draw(st.lists(st.integers(0, n - 1), max_size=3))
        bad_cols = draw(st.lists(st.integers(0, 3), min_size=len(bad_rows), max_size=len(bad_rows)))
        bad_vals = draw(
            st.lists(
                st.sampled_from([math.nan, math.inf, -math.inf]),
                min_size=len(bad_rows),
                max_size=len(bad_rows),
            )
        )
        cloud[bad_rows, bad_cols] = bad_vals
        if draw(st.booleans()):  # pile points into the same cells: ties and counts
            cloud = np.concatenate([cloud, cloud[: n // 2]])
    return cloud


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_encode_matches_per_point_loop(data: st.DataObject) -> None:
    g = data.draw(geometries())
    cloud = data.draw(clouds(g))
    ground_relative = data.draw(st.booleans())
    assert_same(encode(cloud, g, ground_relative), encode_loop(cloud, g, ground_relative))


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_torch_batch_matches_numpy(data: st.DataObject) -> None:
    g = data.draw(geometries())
    batch = [data.draw(clouds(g)) for _ in range(data.draw(st.integers(1, 3)))]
    ground_relative = data.draw(st.booleans())
    out = encode_batch_torch(batch, g, "cpu", ground_relative).numpy()
    assert out.shape == (len(batch), 3, g.rows, g.cols)
    for b, cloud in enumerate(batch):
        assert_same(out[b], encode(cloud, g, ground_relative))


def test_every_boundary_of_the_default_grid() -> None:
    g = BEVGeometry()
    res = g.res_x
    cloud = np.array(
        [
            [0.0, -5.0, -0.5, 1.0],  # lower corner, lowest z: cell (0, 0), height 0
            [10.0, 0.0, 1.0, 1.0],  # x == max_x: outside
            [5.0, 5.0, 1.0, 1.0],  # y == max_y: outside
            [
                np.nextafter(np.float32(10), np.float32(0)),
                4.99999,
                3.0,
                2.0,
            ],  # top corner, z == max_z
            [3 * res, 0.0, 3.0000002, 1.0],  # just above max_z: outside
            [-1e-7, 0.0, 0.0, 1.0],  # just below min_x: outside
        ],
        dtype=np.float32,
    )
    bev = encode(cloud, g)
    assert np.count_nonzero(bev[2]) == 2
    assert bev[2, 0, 0] == pytest.approx(math.log(2) / math.log(64))
    assert bev[1, 0, 0] == 0.0 and bev[0, 0, 0] == 1.0
    assert bev[1, 607, 607] == 1.0 and bev[0, 607, 607] == 2.0
    assert_same(bev, encode_loop(cloud, g))


def test_cell_of_a_point_and_the_highest_point_wins() -> None:
    g = BEVGeometry()
    # x = 2.0 m -> row floor(2 / (10/608)) = 121; y = -1.0 -> col floor(4 / (10/608)) = 243
    cloud = np.array(
        [[2.0, -1.0, 0.2, 5.0], [2.001, -0.999, 1.25, 9.0], [2.002, -0.998, 0.1, 99.0]], np.float32
    )
    bev = encode(cloud, g)
    assert np.flatnonzero(bev[2].ravel()).tolist() == [121 * 608 + 243]
    assert bev[1, 121, 243] == pytest.approx((1.25 + 0.5) / 3.5)
    assert bev[0, 121, 243] == 9.0
    assert bev[2, 121, 243] == pytest.approx(math.log(4) / math.log(64))


def test_density_saturates_at_63_points() -> None:
    cloud = np.tile(np.array([[1.0, 0.0, 0.0, 0.0]], np.float32), (100, 1))
    bev = encode(cloud[:63])
    assert bev[2].max() == 1.0
    assert encode(cloud[:62])[2].max() < 1.0
    assert encode(cloud)[2].max() == 1.0


def test_empty_cloud_gives_zeros() -> None:
    g = BEVGeometry(rows=16, cols=8)
    for empty in (np.zeros((0, 4), np.float32), np.zeros((0, 3)), np.full((5, 4), np.nan)):
        bev = encode(empty, g)
        assert bev.shape == (3, 16, 8) and bev.dtype == np.float32 and not bev.any()


def test_nan_and_inf_rows_are_dropped() -> None:
    good = np.array([[1.0, 0.5, 0.3, 4.0]], np.float32)
    bad = np.array(
        [
            [np.nan, 0.5, 0.3, 1],
            [1.0, np.inf, 0.3, 1],
            [1.0, 0.5, np.nan, 1],
            [1.0, 0.5, 0.31, np.nan],
        ],
        np.float32,
    )
    np.testing.assert_array_equal(encode(np.concatenate([bad, good, bad])), encode(good))


def test_three_columns_mean_intensity_zero_and_extra_columns_are_ignored() -> None:
    rng = np.random.default_rng(1)
    xyz = rng.uniform([0, -5, -0.5], [10, 5, 3], size=(500, 3))
    bev3 = encode(xyz)
    assert not bev3[0].any() and bev3[2].any()
    extra = np.concatenate([xyz, np.full((500, 1), 3.0), rng.random((500, 2))], axis=1)
    bev6 = encode(extra)
    np.testing.assert_array_equal(bev6[1:], bev3[1:])
    assert set(np.unique(bev6[0])) == {0.0, 3.0}


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((5, 2)),
        np.zeros(12),
        np.zeros((2, 3, 4)),
        np.array([["a", "b", "c"]]),
        [[1, 2]],
        np.zeros((3, 3), bool),
    ],
)
def test_wrong_shapes_and_types_raise(bad: object) -> None:
    with pytest.raises(ValueError, match=r"\(N, >= 3\) array of numbers"):
        encode(bad)  # type: ignore[arg-type]


def test_ground_relative_takes_lowest_point_in_region() -> None:
    rng = np.random.default_rng(2)
    cloud = rng.uniform([0, -5, -0.7, 0], [10, 5, 1.5, 1], size=(2000, 4)).astype(np.float32)
    cloud = np.concatenate([cloud, [[-3.0, 0.0, -9.0, 0.0]]]).astype(
        np.float32
    )  # outside x: ignored
    assert ground_level(cloud) == pytest.approx(float(cloud[:-1, 2].min()))
    g = ground_relative_geometry(cloud)
    assert g.min_z == pytest.approx(float(cloud[:-1, 2].min())) and g.z_range == pytest.approx(3.5)
    bev = encode(cloud, ground_relative=True)
    assert bev[1][bev[2] > 0].min() == 0.0  # the lowest point sits at height 0
    np.testing.assert_array_equal(bev, encode(cloud, g))
    assert ground_level(np.zeros((0, 3))) is None


def test_real_xt32_scan_encodes(xt32_points: np.ndarray) -> None:
    bev = encode(xt32_points, ground_relative=True)
    occupied = bev[2] > 0
    assert 5000 < occupied.sum() < 20000
    assert bev[1].min() >= 0.0 and bev[1].max() <= 1.0 and bev[2].max() <= 1.0
    assert_same(bev, encode_loop(xt32_points, BEVGeometry(), ground_relative=True))


def test_obstacle_mask_marks_returns_above_the_floor_on_the_coarse_grid() -> None:
    g = BEVGeometry(rows=40, cols=40)  # 0.25 m cells over x [0, 10), y [-5, 5)
    floor = [[x, y, -0.49, 0.5] for x in np.arange(0.1, 10, 0.3) for y in np.arange(-4.9, 5, 0.3)]
    pts = np.array([*floor, [2.1, 0.1, -0.2, 0.5], [7.6, -3.9, -0.38, 0.5]], np.float32)
    bev = encode(pts, g)
    mask = obstacle_mask(bev, g, (10, 10), 0.15)  # 1 m output cells
    assert mask.dtype == bool and mask.shape == (10, 10)
    # (2.1, 0.1) is 0.30 m above the floor (row 2, col 5); (7.6, -3.9) only 0.12 m
    assert np.argwhere(mask).tolist() == [[2, 5]]
    assert obstacle_mask(bev, g, (10, 10), 0.0).all()  # every cell has a floor return
    assert obstacle_mask(bev, g, (10, 10), 0.1).sum() == 2
    odd = obstacle_mask(bev, g, (7, 7), 0.15)  # sizes that do not divide: centre's cell
    assert np.argwhere(odd).tolist() == [[1, 3]]
    assert not obstacle_mask(encode(np.zeros((0, 4), np.float32), g), g, (10, 10), 0.0).any()
    with pytest.raises(InputError, match=r"bev must be \(3, 40, 40\), got \(3, 20, 20\)"):
        obstacle_mask(bev[:, :20, :20], g, (10, 10), 0.15)
    with pytest.raises(InputError, match="out_shape must be two positive sizes"):
        obstacle_mask(bev, g, (0, 10), 0.15)
