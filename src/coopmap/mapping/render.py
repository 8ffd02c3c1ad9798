"""Painting the instance table over the static map, and the three output modes.

:func:`paint_instances` decides which instance owns each map cell: an instance paints
its accumulated occupancy patch where it has one (cells whose hits / observations reach
``occupied_ratio``; optionally only inside its box), else its oriented box footprint. Where two instances claim a cell
the one with the stronger evidence wins, so every cell has at most one owner. The mode
functions turn that label grid into pictures or an OccupancyGrid.

All grids are in OccupancyGrid order: (rows, cols) with the row along map y and the
column along map x, row 0 at the origin (the smallest y). :func:`for_display` flips a
grid so that +y points up, as a picture is viewed.
"""

from __future__ import annotations

import math

import numpy as np

from coopmap.classes import instance_palette, seg_palette
from coopmap.mapping.static_map import FREE, OCCUPIED, UNKNOWN, StaticMap

__all__ = [
    "PALETTE_SIZE",
    "draw_labels",
    "for_display",
    "paint_instances",
    "render_instance",
    "render_occupancy",
    "render_semantic",
]

PALETTE_SIZE = 1024
"""Instance id i is drawn with instance_palette(PALETTE_SIZE)[i % PALETTE_SIZE] (1..)."""
_INSTANCE_COLORS = instance_palette(PALETTE_SIZE)
_INSTANCE_COLORS[0] = _INSTANCE_COLORS[PALETTE_SIZE // 2]  # id 0 never occurs; keep row 0 a colour
_SEG_COLORS = seg_palette()
_WINDOW_STEPS = np.array([8, 12, 16, 24, 32, 48, 64])  # half-window sizes of paint batches, cells
# Static-map shades under the instances (map_server look): free, occupied, unknown.
_STATIC_SHADES = {FREE: 255, OCCUPIED: 40, UNKNOWN: 160}


def paint_instances(
    static_map: StaticMap,
    xy: np.ndarray,
    yaw: np.ndarray,
    w: np.ndarray,
    l: np.ndarray,  # noqa: E741
    patch: np.ndarray | None = None,
    patch_mask: np.ndarray | None = None,
    margin: float = 0.1,
    patch_yaw: np.ndarray | None = None,
    clip_to_box: bool = False,
) -> np.ndarray:
    """Which instance owns each map cell.

    Args:
        static_map: the grid to paint on.
        xy: (M, 2) float64 instance centres, map frame, m.
        yaw: (M,) float64 headings, rad (the boxes' orientation).
        w, l: (M,) float64 footprint across / along the heading, m.
        patch: (M, P, P) float32 occupancy evidence in [0, 1] in each instance's patch
            frame (cell size ``static_map.resolution``, row along ``patch_yaw``,
            centred), or None.
        patch_mask: (M,) bool, True where the instance paints its patch (else its box).
        margin: how far beyond the box a patch may paint, m (unless ``clip_to_box``).
        patch_yaw: (M,) float64 orientation of each patch's rows in the map frame, rad
            (default ``yaw``).
        clip_to_box: a patch paints only inside its instance's box.

    Returns:
        (rows, cols) int64 index into the M instances, -1 where none.
    """
    rows, cols = static_map.shape
    m = len(xy)
    if m == 0:
        return np.full((rows, cols), -1, np.int64)
    use_patch = (
        np.zeros(m, bool) if patch is None or patch_mask is None else np.asarray(patch_mask, bool)
    )
    grow = np.where(use_patch & (not clip_to_box), margin, 0.0)
    if patch_yaw is not None:  # a patch turned against its box reaches its full square
        grow = np.where(use_patch & (not clip_to_box), np.hypot(l, w) / 2 + margin, grow)
    half, bucket = _paint_windows(static_map, l / 2 + grow, w / 2 + grow)
    centre = np.floor(static_map.world_to_cell(xy)).astype(np.int64)  # (M, 2) row, col
    pyaw = yaw if patch_yaw is None else patch_yaw
    cells, keys = [], []
    order = np.argsort(bucket, kind="stable")
    for k in np.split(order, np.flatnonzero(np.diff(bucket[order])) + 1):
        h = (
            int(_WINDOW_STEPS[bucket[k[0]]])
            if bucket[k[0]] < len(_WINDOW_STEPS)
            else int(half[k].max())
        )
        r, c, dx, dy = _cell_offsets(static_map, centre[k], xy[k], h)
        cb, sb = np.cos(yaw[k])[:, None, None], np.sin(yaw[k])[:, None, None]
        u, v = cb * dx + sb * dy, cb * dy - sb * dx  # (S, Q, Q) along / left of the heading
        box = (np.abs(u) <= l[k, None, None] / 2) & (np.abs(v) <= w[k, None, None] / 2)
        prio = np.where(box, 0.5, -1.0)
        if patch is not None and use_patch[k].any():
            if patch_yaw is not None:
                cp, sp = np.cos(pyaw[k])[:, None, None], np.sin(pyaw[k])[:, None, None]
                u, v = cp * dx + sp * dy, cp * dy - sp * dx  # in the patch frame
            val = _patch_values(patch, k, u, v, static_map.resolution)
            if clip_to_box:
                val = np.where(box, val, 0.0)
            prio = np.where(use_patch[k, None, None], np.where(val > 0, val, -1.0), prio)
        inside = ((r >= 0) & (r < rows))[:, :, None] & ((c >= 0) & (c < cols))[:, None, :]
        keep = inside & (prio > 0)
        cells.append((r[:, :, None] * cols + c[:, None, :])[keep])
        inst = np.broadcast_to(k[:, None, None], keep.shape)[keep]
        # the strongest evidence wins a contested cell: key = quantised priority, index
        keys.append((np.rint(prio[keep] * 1000).astype(np.int64) << 32) | inst)
    return _resolve(rows * cols, cells, keys).reshape(rows, cols)


def _paint_windows(
    static_map: StaticMap, half_l: np.ndarray, half_w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M,) half window sides in cells and their size buckets (one batch when few)."""
    rows, cols = static_map.shape
    # a window never exceeds the map (bounded memory whatever the boxes' sizes)
    reach = np.minimum(np.hypot(half_l, half_w) / static_map.resolution, max(rows, cols))
    half = np.ceil(np.nan_to_num(reach, nan=0.0)).astype(np.int64) + 1
    bucket = np.searchsorted(_WINDOW_STEPS, half)
    if len(half) * (2 * _WINDOW_STEPS[min(bucket.max(), len(_WINDOW_STEPS) - 1)] + 1) ** 2 <= 40000:
        bucket[:] = bucket.max()  # few instances: one batch of the largest window
    return half, bucket


def _cell_offsets(
    static_map: StaticMap, centre: np.ndarray, xy: np.ndarray, h: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Map rows (S, Q), columns (S, Q) of a (2h+1)^2 window about each centre cell, and
    each window cell's centre minus the instance centre (dx, dy) (S, Q, Q), map frame, m."""
    res = static_map.resolution
    ox, oy, oyaw = static_map.origin
    co, so = math.cos(oyaw), math.sin(oyaw)
    off = np.arange(-h, h + 1)
    r = centre[:, :1] + off  # (S, Q) map rows
    c = centre[:, 1:] + off  # (S, Q) map columns
    # separable in column and row terms
    xc = ox + co * (c + 0.5) * res - xy[:, :1]
    yc = oy + so * (c + 0.5) * res - xy[:, 1:]
    xr, yr = -so * (r + 0.5) * res, co * (r + 0.5) * res
    dx = xr[:, :, None] + xc[:, None, :]
    dy = yr[:, :, None] + yc[:, None, :]
    return r, c, dx, dy


def _patch_values(
    patch: np.ndarray, k: np.ndarray, u: np.ndarray, v: np.ndarray, res: float
) -> np.ndarray:
    """(S, Q, Q) patch evidence of instances ``k`` at patch-frame offsets (u, v), m
    (0 outside the patch)."""
    p = patch.shape[1]
    i = np.rint(u / res + (p - 1) / 2).astype(np.int64)
    j = np.rint(v / res + (p - 1) / 2).astype(np.int64)
    ok = (i >= 0) & (i < p) & (j >= 0) & (j < p)
    val = patch[k[:, None, None], np.where(ok, i, 0), np.where(ok, j, 0)]
    out: np.ndarray = np.where(ok, val, 0.0)
    return out


def _resolve(n: int, cells: list[np.ndarray], keys: list[np.ndarray]) -> np.ndarray:
    """(n,) owner per flat cell: the largest key's instance index, -1 where none."""
    best = np.full(n, -1, np.int64)
    np.maximum.at(best, np.concatenate(cells), np.concatenate(keys))
    owned = best >= 0
    labels = np.full(n, -1, np.int64)
    labels[owned] = best[owned] & 0xFFFFFFFF
    return labels


def _static_grey(static_map: StaticMap) -> np.ndarray:
    occ = static_map.occupancy
    grey = np.full(occ.shape, _STATIC_SHADES[UNKNOWN], np.uint8)
    grey[occ == FREE] = _STATIC_SHADES[FREE]
    grey[occ >= 50] = _STATIC_SHADES[OCCUPIED]
    return grey


def render_instance(labels: np.ndarray, ids: np.ndarray, static_map: StaticMap) -> np.ndarray:
    """(rows, cols, 3) uint8: each instance in its own colour over the grey static map.

    ``labels`` from :func:`paint_instances`, ``ids`` (M,) the instances' ids.
    """
    out = np.repeat(_static_grey(static_map)[..., None], 3, axis=2)
    owned = labels >= 0
    out[owned] = _INSTANCE_COLORS[np.asarray(ids)[labels[owned]] % PALETTE_SIZE]
    return out


def render_semantic(labels: np.ndarray, cls: np.ndarray, static_map: StaticMap) -> np.ndarray:
    """(rows, cols, 3) uint8: each instance in its class colour over the grey static map."""
    out = np.repeat(_static_grey(static_map)[..., None], 3, axis=2)
    owned = labels >= 0
    out[owned] = _SEG_COLORS[np.asarray(cls)[labels[owned]] + 1]
    return out


def render_occupancy(labels: np.ndarray, static_map: StaticMap) -> np.ndarray:
    """(rows, cols) int8 OccupancyGrid values: the static map, instances occupied (100)."""
    out = np.where(static_map.occupancy >= 50, OCCUPIED, static_map.occupancy).astype(np.int8)
    out[(out > FREE) & (out < OCCUPIED)] = UNKNOWN
    out[labels >= 0] = OCCUPIED
    return out


def for_display(grid: np.ndarray) -> np.ndarray:
    """The grid flipped so that +y is up in a picture (row 0 = the largest y)."""
    return np.ascontiguousarray(np.flipud(grid))


def occupancy_to_grey(occupancy: np.ndarray) -> np.ndarray:
    """(rows, cols) uint8 grey of OccupancyGrid values (free white, occupied black, unknown grey)."""
    grey = np.full(occupancy.shape, 205, np.uint8)
    grey[occupancy == FREE] = 254
    grey[occupancy >= 50] = 0
    return grey


def draw_labels(
    image: np.ndarray,
    static_map: StaticMap,
    xy: np.ndarray,
    texts: list[str],
    scale: int = 1,
) -> np.ndarray:
    """Write ``texts`` beside map-frame points ``xy`` (M, 2) on a display image.

    Each text sits above and to the right of its point (its lower-left corner a few
    pixels off it), so that a small instance under the point stays visible.
    ``image`` is (rows*scale, cols*scale, 3) uint8 in display orientation (see
    :func:`for_display`, upscaled by ``scale``); returns a new array.
    """
    from PIL import Image, ImageDraw

    from coopmap.viz import font

    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    rc = static_map.world_to_cell(np.asarray(xy, np.float64).reshape(-1, 2))
    rows = static_map.shape[0]
    f = font(max(14, 9 * scale))  # readable at 3/4 size on a report page
    off = 2 * scale + 3  # px from the point to the text's lower-left corner
    for (r, c), text in zip(rc, texts, strict=True):
        px, py = c * scale, (rows - r) * scale
        draw.text((px + off, py - off), text, fill=(255, 255, 255), anchor="ls", font=f,
                  stroke_width=2, stroke_fill=(0, 0, 0))  # fmt: skip
    return np.asarray(pil)
