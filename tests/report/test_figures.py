"""The report's pictures: maps with axes, scale bar and legend; errors in two panels."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.classes import CLASSES
from coopmap.errors import CoopmapError
from coopmap.viz import class_legend, error_plot, map_figure, map_picture, stamp_label


def _find(img: np.ndarray, block: np.ndarray) -> tuple[int, int] | None:
    """Top-left (row, col) where ``block`` sits exactly in ``img``."""
    h, w = block.shape[:2]
    rows, cols = np.nonzero((img[..., :] == block[0, 0]).all(axis=-1))
    for r, c in zip(rows, cols, strict=True):
        inside = r + h <= img.shape[0] and c + w <= img.shape[1]
        if inside and np.array_equal(img[r : r + h, c : c + w], block):
            return int(r), int(c)
    return None


def test_map_figure_keeps_the_map_and_adds_frame_and_legend() -> None:
    rng = np.random.default_rng(0)
    m = rng.integers(0, 255, (50, 80, 3), dtype=np.uint8)
    legend = class_legend([6, 0, 6])
    assert [t for _, t in legend] == ["0: Person", "6: Cart"]
    out = map_figure(m, (-2.0, 6.0, 0.0, 5.0), legend, title="t", min_size=160)
    up = np.repeat(np.repeat(m, 2, axis=0), 2, axis=1)  # 80 -> 160: scaled x2
    assert _find(out, up[:60]) is not None  # the map itself (the scale bar sits lower left)
    assert out.shape[0] > up.shape[0] + 30 and out.shape[1] > up.shape[1] + 100
    for color in (CLASSES[0].color, CLASSES[6].color):  # the swatches
        assert (out == np.array(color, np.uint8)).all(axis=-1).sum() >= 100
    with pytest.raises(CoopmapError, match="extent"):
        map_figure(m, (1.0, 0.0, 0.0, 1.0))


def test_map_picture_of_a_static_map_grid() -> None:
    class Smap:
        shape, resolution, origin = (40, 60), 0.25, (-1.0, -2.0, 0.0)

    grey = np.full((40, 60), 254, np.uint8)
    out = map_picture(grey, Smap(), "occupancy", stamp=1.5)
    assert out.ndim == 3 and out.shape[1] > 600  # scaled up to at least 600 px
    with pytest.raises(CoopmapError, match="unknown map kind"):
        map_picture(grey, Smap(), "fancy")


def test_error_plot_has_two_panels_and_needs_data() -> None:
    errors = [
        {"stamp": 1.0 + 0.1 * k, "x_err": 0.01, "y_err": 0.02, "yaw_err": 0.5} for k in range(20)
    ]
    img = error_plot(errors, width=500, panel_height=120)
    assert img.shape == (30 + 2 * 120 + 34 + 44, 500, 3)
    red, green = (200, 30, 30), (30, 140, 60)
    upper, lower = img[30 : 30 + 120], img[30 + 120 + 34 : 30 + 2 * 120 + 34]
    assert (upper == red).all(axis=-1).sum() > 50 and (lower == green).all(axis=-1).sum() > 50
    assert (upper == green).all(axis=-1).sum() == 0  # yaw only in the lower panel (rad)
    with pytest.raises(CoopmapError):
        error_plot([])


def test_stamp_label_is_white_on_black() -> None:
    img = stamp_label(np.full((60, 200, 3), 30, np.uint8), "t = 1.0 s")
    corner = img[:40, :120]
    assert (corner == 255).all(axis=-1).sum() > 20 and (corner == 0).all(axis=-1).sum() > 100
