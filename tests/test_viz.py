"""Shared rendering: colours, orientation of the display picture, boxes drawn where they are."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from coopmap.bev import BEVGeometry, encode
from coopmap.boxes import Boxes
from coopmap.classes import CLASSES, seg_palette
from coopmap.viz import (
    LABEL_SIZE,
    OBSTACLE_COLOR,
    bev_to_rgb,
    blend,
    draw_boxes,
    hstack_images,
    save_png,
    seg_to_rgb,
    to_display,
)

G = BEVGeometry(rows=100, cols=80)


def test_bev_to_rgb_colour_is_height_brightness_is_density() -> None:
    pts = np.array(
        [[1.0, 0.0, -0.5, 0]] + [[5.0, 0.0, 3.0, 0]] + [[8.0, 2.0, 1.0, 0]] * 63, np.float32
    )
    bev = encode(pts, G)
    rgb = bev_to_rgb(bev)
    assert rgb.shape == (100, 80, 3) and rgb.dtype == np.uint8
    assert np.count_nonzero(rgb.any(axis=2)) == 3  # empty cells are black
    low, high, dense = rgb[10, 40], rgb[50, 40], rgb[80, 56]
    assert low[2] > low[0] and high[0] > high[2]  # blue floor, red top
    assert int(dense.sum()) > int(
        bev_to_rgb(encode(pts[2:3], G))[80, 56].sum()
    )  # more points, brighter
    with pytest.raises(ValueError, match=r"bev must be \(3, H, W\)"):
        bev_to_rgb(np.zeros((4, 10, 10)))


def test_seg_to_rgb_uses_class_colours() -> None:
    seg = np.array([[0, 1], [14, 3]], np.uint8)
    rgb = seg_to_rgb(seg)
    assert rgb[0, 0].tolist() == [0, 0, 0]
    assert tuple(rgb[0, 1]) == CLASSES[0].color and tuple(rgb[1, 0]) == CLASSES[13].color
    np.testing.assert_array_equal(rgb[1, 1], seg_palette()[3])
    with pytest.raises(ValueError, match=r"values must lie in 0\.\.14 or be 255, got 0\.\.15"):
        seg_to_rgb(np.array([[0, 15]], np.uint8))
    published = seg_to_rgb(np.array([[255, 1], [0, 255]], np.uint8))  # obstacle cells grey
    assert published[0, 0].tolist() == published[1, 1].tolist() == list(OBSTACLE_COLOR)
    assert tuple(published[0, 1]) == CLASSES[0].color and published[1, 0].tolist() == [0, 0, 0]


def test_to_display_puts_forward_up_and_left_left() -> None:
    img = np.zeros((100, 80, 3), np.uint8)
    img[99, 79] = 255  # largest x (far ahead) and largest y (far left)
    shown = to_display(img)
    assert shown[0, 0].tolist() == [255, 255, 255]  # top-left of the picture
    assert to_display(np.arange(6).reshape(2, 3)).tolist() == [[5, 4, 3], [2, 1, 0]]


def test_draw_boxes_draws_the_footprint_in_place() -> None:
    boxes = Boxes(
        [4], [[5.0, 0.0, 0.4, 2.0, 4.0, 0.8, 0.0]]
    )  # rows 30..70 (0.1 m), cols 32..48 (0.125 m)
    img = draw_boxes(np.zeros((100, 80, 3), np.uint8), boxes, G, width=1, labels=False)
    lit = np.argwhere(img.any(axis=2))
    assert (
        lit[:, 0].min() == 30
        and lit[:, 0].max() == 70
        and lit[:, 1].min() == 32
        and lit[:, 1].max() == 48
    )
    assert tuple(img[30, 40]) == CLASSES[4].color
    assert img[60, 40].any() and not img[45, 40].any()  # heading tick from the centre towards +x
    # on a coarser image the same box covers proportionally fewer pixels
    small = draw_boxes(
        np.zeros((50, 40, 3), np.uint8), boxes, G, color=(1, 2, 3), width=1, labels=False
    )
    lit = np.argwhere(small.any(axis=2))
    assert lit[:, 0].min() == 15 and lit[:, 0].max() == 35 and tuple(small[15, 20]) == (1, 2, 3)


def test_labels_read_upright_after_to_display() -> None:
    boxes = Boxes([0], [[5.0, 0.0, 0.9, 0.5, 0.5, 1.8, math.pi / 3]], score=[0.5])
    img = draw_boxes(np.zeros((100, 80, 3), np.uint8), boxes, G, color=(255, 255, 255))
    shown = to_display(img)
    # the label lies below the box on the picture: rows beyond the box's lowest-x corner
    box_only = to_display(
        draw_boxes(np.zeros_like(img), boxes, G, color=(255, 255, 255), labels=False)
    )
    bottom_of_box = np.argwhere(box_only.any(axis=2))[:, 0].max()
    assert np.argwhere(shown.any(axis=2))[:, 0].max() > bottom_of_box + 5


def test_hstack_blend_and_save(tmp_path: Path) -> None:
    a = np.full((10, 5, 3), 100, np.uint8)
    b = np.full((6, 7), 200, np.uint8)
    stacked = hstack_images([a, b], pad=3)
    assert (
        stacked.shape == (10, 15, 3)
        and stacked[0, 6].tolist() == [0, 0, 0]
        and stacked[0, 9].tolist() == [200] * 3
    )
    titled = hstack_images([a, b], titles=["a", "b"])
    assert titled.shape[0] == 10 + LABEL_SIZE + 10  # a title bar for text of LABEL_SIZE
    with pytest.raises(ValueError, match="2 images"):
        hstack_images([a, b], titles=["a"])
    over = np.zeros_like(a)
    over[0, 0] = 200
    mixed = blend(a, over, 0.5)
    assert mixed[0, 0].tolist() == [150] * 3 and mixed[1, 1].tolist() == [100] * 3
    path = save_png(tmp_path / "sub" / "x.png", stacked)
    np.testing.assert_array_equal(np.asarray(Image.open(path)), stacked)
