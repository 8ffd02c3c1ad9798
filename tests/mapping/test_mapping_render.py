"""Painting instances on the map grid, against shapely's point-in-polygon."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from coopmap.boxes import Boxes
from coopmap.mapping import StaticMap, for_display
from coopmap.mapping.render import paint_instances, render_occupancy


@pytest.mark.parametrize("origin_yaw", [0.0, 0.4])
def test_box_footprints_match_shapely(origin_yaw: float) -> None:
    rng = np.random.default_rng(0)
    smap = StaticMap(np.zeros((90, 120), np.int8), resolution=0.05, origin=(-1.0, 0.5, origin_yaw))
    n = 12
    xy = smap.cell_to_world(rng.uniform([10, 10], [80, 110], (n, 2)))
    yaw, w, l = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.3, 0.9, n), rng.uniform(0.4, 2.0, n)  # noqa: E741
    labels = paint_instances(smap, xy, yaw, w, l)
    boxes = Boxes(
        np.zeros(n, np.int64),
        np.column_stack([xy, np.zeros(n), w, l, np.ones(n), yaw]),
        frame="map",
    )
    polys = shapely.polygons(boxes.corners_bev())
    centres = smap.cell_centres().reshape(-1, 2)
    inside = np.stack(
        [shapely.contains_xy(p, centres[:, 0], centres[:, 1]) for p in polys]
    )  # (n, cells)
    painted = labels.reshape(-1) >= 0
    # every covered cell is painted by one of the boxes covering it; nothing else is painted
    np.testing.assert_array_equal(painted, inside.any(axis=0))
    owner = labels.reshape(-1)[painted]
    assert inside[owner, np.flatnonzero(painted)].all()


def test_patch_paints_only_its_evidence_and_wins_contested_cells() -> None:
    smap = StaticMap(np.zeros((40, 40), np.int8), resolution=0.1)
    p = 21
    patch = np.zeros((2, p, p), np.float32)
    patch[0, 8:13, 8:13] = 0.9  # a 0.5 x 0.5 m square of strong evidence at the centre
    xy = np.array([[2.05, 2.05], [2.25, 2.05]])  # on cell centres
    labels = paint_instances(
        smap,
        xy,
        np.zeros(2),
        np.array([1.0, 1.0]),
        np.array([1.0, 1.0]),
        patch,
        np.array([True, False]),
    )
    assert (labels == 0).sum() == 25  # the patch's 5 x 5 cells, not its 1 x 1 m box
    alone = paint_instances(smap, xy[1:], np.zeros(1), np.array([1.0]), np.array([1.0])) == 0
    assert (labels == 1).sum() == alone.sum() - (alone & (labels == 0)).sum() > 80  # patch wins
    occ = render_occupancy(labels, smap)
    assert set(np.unique(occ).tolist()) == {0, 100}
    assert for_display(labels)[0].tolist() == labels[-1].tolist()
