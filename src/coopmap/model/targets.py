"""Training targets: boxes -> CenterNet heatmaps and regressions; seg map -> output grid.

For every box whose centre lies on the output grid (input grid / down_ratio):

- ``hm_cen`` (14, h, w) float32: a Gaussian peak of value 1 at the centre cell, radius
  from CenterNet's formula at min overlap 0.7 on the box footprint in output cells, at
  least ``min_radius`` (1) cell, sigma = (2 r + 1) / 6; overlapping peaks take the max;
- per object slot k < max_objects: ``indices`` (row * w + col of the centre cell),
  ``cen_offset`` (row, col) fraction of the centre inside its cell, ``direction``
  (sin, cos) of yaw, ``z_coor`` the centre z in metres, ``dim`` log(w, l, h) of metres,
  ``cls`` the class id, ``obj_mask`` 1 for a used slot.

The segmentation target (h, w) int64 is the seg map reduced to the output grid by
majority vote over the seg pixels whose centres fall in each output cell; 255 marks
unknown pixels, which do not vote, and cells that have only unknown pixels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from coopmap.bev.geometry import BEVGeometry, majority_vote
from coopmap.boxes import Boxes
from coopmap.classes import NUM_CLASSES, NUM_SEG_CLASSES, yaw_symmetric_mask
from coopmap.errors import ModelError

__all__ = [
    "IGNORE_INDEX",
    "collate_targets",
    "draw_gaussian",
    "encode_targets",
    "gaussian_radius",
    "reduce_seg_majority",
]

IGNORE_INDEX = 255
"""Segmentation value of unknown pixels (ignored by the losses)."""


def gaussian_radius(height: float, width: float, min_overlap: float = 0.7) -> float:
    """CenterNet's radius (cells) so that a box shifted by it keeps IoU >= ``min_overlap``.

    The smallest root of the three quadratic cases of CornerNet/CenterNet
    (``gaussian_radius`` in their code), for a box of ``height`` x ``width`` cells.
    """
    a1, b1 = 1.0, height + width
    c1 = width * height * (1 - min_overlap) / (1 + min_overlap)
    r1 = (b1 + np.sqrt(b1**2 - 4 * a1 * c1)) / 2
    a2, b2 = 4.0, 2 * (height + width)
    c2 = (1 - min_overlap) * width * height
    r2 = (b2 + np.sqrt(b2**2 - 4 * a2 * c2)) / 2
    a3, b3 = 4 * min_overlap, -2 * min_overlap * (height + width)
    c3 = (min_overlap - 1) * width * height
    r3 = (b3 + np.sqrt(b3**2 - 4 * a3 * c3)) / 2
    return float(min(r1, r2, r3))


def draw_gaussian(heatmap: np.ndarray, row: int, col: int, radius: int) -> None:
    """Max-paint a Gaussian of peak 1 and sigma (2r+1)/6 at (row, col) into (h, w) ``heatmap``."""
    sigma = (2 * radius + 1) / 6.0
    d = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / (2 * sigma**2)).astype(np.float32)
    h, w = heatmap.shape
    r0, r1 = max(0, row - radius), min(h, row + radius + 1)
    c0, c1 = max(0, col - radius), min(w, col + radius + 1)
    patch = g[r0 - row + radius : r1 - row + radius, c0 - col + radius : c1 - col + radius]
    np.maximum(heatmap[r0:r1, c0:c1], patch, out=heatmap[r0:r1, c0:c1])


def reduce_seg_majority(
    seg: np.ndarray, seg_geometry: BEVGeometry, out_geometry: BEVGeometry
) -> np.ndarray:
    """(H, W) seg values on ``seg_geometry`` -> (h, w) int64 on ``out_geometry`` by majority.

    Each seg pixel votes for the output cell that contains its centre; 255 (unknown)
    does not vote; ties go to the smaller value (background first); a cell without any
    known vote is 255.
    """
    seg = np.asarray(seg)
    if seg.shape != seg_geometry.shape:
        raise ModelError(
            f"seg map shape {seg.shape} does not match its geometry {seg_geometry.shape}"
        )
    known = seg != IGNORE_INDEX
    if known.any() and (seg[known].min() < 0 or seg[known].max() >= NUM_SEG_CLASSES):
        raise ModelError(
            f"seg values must be 0..{NUM_SEG_CLASSES - 1} or 255, got max {seg[known].max()}"
        )
    h, w = out_geometry.shape
    if seg_geometry == out_geometry:
        return seg.astype(np.int64)
    x, y = seg_geometry.cell_centres()
    uv_r = out_geometry.metres_to_pixels(np.stack([x, np.zeros_like(x)], axis=1))[:, 0]
    uv_c = out_geometry.metres_to_pixels(np.stack([np.zeros_like(y), y], axis=1))[:, 1]
    rows = np.floor(uv_r).astype(np.int64)
    cols = np.floor(uv_c).astype(np.int64)
    return majority_vote(seg, rows, cols, (h, w), NUM_SEG_CLASSES, ignore=IGNORE_INDEX)


def _canonical_yaw(cls: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Yaw of yaw-symmetric classes folded into [-pi/2, pi/2); others unchanged."""
    sym = yaw_symmetric_mask()[cls]
    folded = np.mod(yaw + np.pi / 2, np.pi) - np.pi / 2
    return np.where(sym, folded, yaw)


def encode_targets(
    boxes: Boxes,
    seg: np.ndarray | None,
    input_geometry: BEVGeometry,
    seg_geometry: BEVGeometry | None = None,
    down_ratio: int = 4,
    max_objects: int = 64,
    min_radius: int = 1,
    canonical_symmetric_yaw: bool = True,
) -> dict[str, np.ndarray]:
    """Encode one sample's boxes (sensor frame) and seg map into network targets.

    Args:
        boxes: ground-truth boxes in the sensor frame (metres, radians).
        seg: (H', W') seg values (0..14, 255 unknown) on ``seg_geometry``, or None
            (then every seg target cell is 255 and the seg loss ignores the sample).
        input_geometry: the network's BEV input grid.
        seg_geometry: grid of ``seg``; default ``input_geometry``.
        down_ratio: input cells per output cell.
        max_objects: object slots; boxes beyond it (in input order) are dropped.
        min_radius: smallest Gaussian radius in output cells.
        canonical_symmetric_yaw: fold the yaw of yaw-symmetric classes into [-pi/2, pi/2).

    Returns:
        ``hm_cen`` (14, h, w) float32, ``cen_offset`` (K, 2) float32, ``direction``
        (K, 2) float32 (sin, cos) of yaw, ``axis`` (K, 2) float32 (sin, cos) of 2 yaw
        (read only by a ``yaw_axis`` model), ``z_coor`` (K, 1) float32, ``dim`` (K, 3) float32 log-metres,
        ``indices`` (K,) int64, ``cls`` (K,) int64, ``obj_mask`` (K,) float32,
        ``seg`` (h, w) int64, with K = max_objects and (h, w) the output grid.
    """
    out_geo = input_geometry.downsampled(down_ratio)
    h, w = out_geo.shape
    k = max_objects
    hm = np.zeros((NUM_CLASSES, h, w), np.float32)
    t: dict[str, np.ndarray] = {
        "cen_offset": np.zeros((k, 2), np.float32),
        "direction": np.zeros((k, 2), np.float32),
        "axis": np.zeros((k, 2), np.float32),
        "z_coor": np.zeros((k, 1), np.float32),
        "dim": np.zeros((k, 3), np.float32),
        "indices": np.zeros(k, np.int64),
        "cls": np.zeros(k, np.int64),
        "obj_mask": np.zeros(k, np.float32),
    }
    if len(boxes):
        px = boxes.to_pixels(out_geo)  # [N, 5] row, col, w_px, l_px, yaw
        row_f, col_f = px[:, 0], px[:, 1]
        inside = (row_f >= 0) & (row_f < h) & (col_f >= 0) & (col_f < w)
        inside &= (boxes.w > 0) & (boxes.l > 0) & (boxes.h > 0)
        yaw = _canonical_yaw(boxes.cls, boxes.yaw) if canonical_symmetric_yaw else boxes.yaw
        for slot, i in enumerate(np.flatnonzero(inside)[:k]):
            r, c = int(np.floor(row_f[i])), int(np.floor(col_f[i]))
            radius = max(min_radius, int(gaussian_radius(px[i, 3], px[i, 2])))
            draw_gaussian(hm[boxes.cls[i]], r, c, radius)
            t["indices"][slot] = r * w + c
            t["cen_offset"][slot] = (row_f[i] - r, col_f[i] - c)
            t["direction"][slot] = (np.sin(yaw[i]), np.cos(yaw[i]))
            t["axis"][slot] = (np.sin(2.0 * yaw[i]), np.cos(2.0 * yaw[i]))
            t["z_coor"][slot] = boxes.z[i]
            t["dim"][slot] = np.log([boxes.w[i], boxes.l[i], boxes.h[i]])
            t["cls"][slot] = boxes.cls[i]
            t["obj_mask"][slot] = 1.0
    if seg is None:
        seg_t = np.full((h, w), IGNORE_INDEX, np.int64)
    else:
        seg_t = reduce_seg_majority(seg, seg_geometry or input_geometry, out_geo)
    return {"hm_cen": hm, **t, "seg": seg_t}


def collate_targets(targets: Sequence[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    """Stack per-sample target dicts into a batch: each (…) array becomes a (B, …) tensor."""
    if not targets:
        raise ModelError("collate_targets got an empty list of targets")
    keys = targets[0].keys()
    return {key: torch.from_numpy(np.stack([t[key] for t in targets])) for key in keys}
