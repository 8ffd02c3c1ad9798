"""From network outputs to boxes and class maps: peaks, top-K, threshold, metres.

Per sample: sigmoid of the heatmap logits; a cell is a peak if it equals the maximum
of its 3x3 neighbourhood; the K best peaks over all classes are kept if their score
exceeds the threshold; at each peak the centre is (row + offset_row, col + offset_col)
output cells, yaw = atan2(sin, cos) and its direction confidence = min(1, |(sin, cos)|)
(the network shortens the vector where it cannot tell front from back), dims =
exp(log dims) in metres, z read directly.

:func:`clean_class_map` removes the segmentation head's small pieces of one class (the head
alone, no boxes); :func:`fuse_class_map` refines the head's class map with the decoded
boxes (instance-aware: inside a confident box, the box's class).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes, footprint_windows
from coopmap.errors import ModelError
from coopmap.model.heads import AXIS_OUTPUT
from coopmap.model.losses import gather_at
from coopmap.model.net import OUTPUT_NAMES

__all__ = [
    "AXIS_MIN",
    "FUSE_SCORE_THRESHOLD",
    "clean_class_map",
    "decode",
    "decode_tensors",
    "fuse_class_map",
]


AXIS_MIN = 0.5
"""Shortest ``axis`` vector that is trusted: the axis of a round object (a trash bin, a
Robotino) is undecidable and the L1's optimum there a short vector, pointing anywhere."""


def decode_tensors(outputs: Mapping[str, torch.Tensor], k: int = 50) -> dict[str, torch.Tensor]:
    """Batched top-K peak extraction, all in torch.

    Returns ``score`` (B, K), ``cls`` (B, K) int64, ``rc`` (B, K, 2) continuous
    (row, col) output cells, ``z`` (B, K), ``dims`` (B, K, 3) metres (w, l, h),
    ``yaw`` (B, K) rad, ``yaw_conf`` (B, K) in [0, 1] the length of the (sin, cos)
    vector (clamped to 1), ``class_map`` (B, h, w) uint8 argmax of ``seg``.

    With an ``axis`` output (a ``yaw_axis`` model): the axis angle a = atan2(sin 2 yaw,
    cos 2 yaw) / 2 (modulo pi), the yaw is a or a + pi, whichever ``direction`` points
    to, and ``yaw_conf`` = |projection of ``direction`` onto the axis| (clamped to 1);
    where the axis vector is shorter than :data:`AXIS_MIN`, yaw and ``yaw_conf`` come
    from ``direction`` alone, as without an axis output.
    """
    hm = torch.sigmoid(outputs["hm_cen"].float())  # [B, C, h, w]
    b, c, h, w = hm.shape
    peaks = hm * (F.max_pool2d(hm, 3, stride=1, padding=1) == hm)
    k = min(k, c * h * w)
    score, flat = peaks.reshape(b, -1).topk(k)  # [B, K]
    cls = torch.div(flat, h * w, rounding_mode="floor")
    cell = flat % (h * w)
    row = torch.div(cell, w, rounding_mode="floor")
    col = cell % w
    offset = gather_at(outputs["cen_offset"].float(), cell)  # [B, K, 2]
    direction = gather_at(outputs["direction"].float(), cell)
    z = gather_at(outputs["z_coor"].float(), cell)[..., 0]
    dims = gather_at(outputs["dim"].float(), cell).clamp(max=5.0).exp()  # [B, K, 3]
    rc = torch.stack([row.float(), col.float()], dim=-1) + offset
    yaw = torch.atan2(direction[..., 0], direction[..., 1])
    yaw_conf = torch.hypot(direction[..., 0], direction[..., 1])
    if "axis" in outputs:
        axis = gather_at(outputs["axis"].float(), cell)
        a = 0.5 * torch.atan2(axis[..., 0], axis[..., 1])  # (-pi/2, pi/2]
        proj = direction[..., 0] * torch.sin(a) + direction[..., 1] * torch.cos(a)
        trusted = torch.hypot(axis[..., 0], axis[..., 1]) >= AXIS_MIN
        front = torch.where(proj >= 0, a, a - math.pi * torch.sign(a + 1e-12))
        yaw = torch.where(trusted, front, yaw)
        yaw_conf = torch.where(trusted, proj.abs(), yaw_conf)
    yaw_conf = yaw_conf.clamp(max=1.0)
    class_map = outputs["seg"].argmax(dim=1).to(torch.uint8)
    return {
        "score": score,
        "cls": cls,
        "rc": rc,
        "z": z,
        "dims": dims,
        "yaw": yaw,
        "yaw_conf": yaw_conf,
        "class_map": class_map,
    }


def decode(
    outputs: Mapping[str, torch.Tensor | np.ndarray],
    geometry: BEVGeometry,
    k: int = 50,
    score_threshold: float = 0.3,
) -> list[tuple[Boxes, np.ndarray]]:
    """Decode a batch of network outputs into per-sample boxes and class maps.

    Args:
        outputs: the model's dict (torch tensors or numpy arrays, e.g. from ONNX):
            ``hm_cen`` logits (B, 14, h, w), ``cen_offset``, ``direction``, ``z_coor``,
            ``dim`` (log metres), ``seg`` logits (B, 15, h, w).
        geometry: the BEV region; its input or output grid (only the region is used,
            the cells are those of the outputs).
        k: peaks kept per sample before thresholding.
        score_threshold: boxes with score <= it are dropped.

    Returns:
        Per sample ``(boxes, class_map)``: boxes in the sensor frame (metres, radians,
        sorted by descending score, with their ``yaw_conf``) and the (h, w) uint8 argmax seg values.
    """
    tensors = {
        name: torch.as_tensor(v)
        for name, v in outputs.items()
        if name in OUTPUT_NAMES or name in AXIS_OUTPUT
    }
    if not set(OUTPUT_NAMES) <= tensors.keys():
        raise ModelError(f"decode needs the six model outputs, got {sorted(outputs)}")
    h, w = tensors["hm_cen"].shape[-2:]
    out_geo = geometry.scaled(int(h), int(w))
    with torch.no_grad():
        d = {key: v.cpu().numpy() for key, v in decode_tensors(tensors, k).items()}
    results = []
    for i in range(len(d["score"])):
        keep = d["score"][i] > score_threshold
        xy = out_geo.pixels_to_metres(d["rc"][i][keep])
        dims = d["dims"][i][keep]
        params = np.column_stack([xy, d["z"][i][keep], dims, d["yaw"][i][keep]])
        boxes = Boxes(
            d["cls"][i][keep],
            params,
            d["score"][i][keep],
            frame="sensor",
            yaw_conf=d["yaw_conf"][i][keep],
        )
        results.append((boxes, d["class_map"][i]))
    return results


def clean_class_map(class_map: np.ndarray, geometry: BEVGeometry, min_area: float) -> np.ndarray:
    """The head's class map without its small pieces: a connected (8-neighbour) region of
    one class smaller than ``min_area`` becomes background.

    The paper's per-sample protocol scores a class in every scan where it is labelled *or*
    predicted, so a few cells of a class that is not in the scan (a piece of the wrong
    robot class on a robot, a speck on a wall) cost that class an IoU of 0 for the scan;
    those pieces are small. This uses the head's map alone (no boxes).

    Args:
        class_map: (h, w) integer seg values (0 background, class id + 1).
        geometry: the BEV region of ``class_map`` (its grid is rescaled to (h, w); the
            cell area comes from it).
        min_area: m^2 (the detector's default: :data:`coopmap.detect.SEG_MIN_AREA`); 0
            returns a copy.

    Returns:
        (h, w) uint8 class map; ``class_map`` is not modified.

    Raises:
        ModelError: ``class_map`` is not 2-D, or ``min_area`` is negative or not finite.
    """
    from scipy import ndimage

    cmap = np.asarray(class_map)
    if cmap.ndim != 2:
        raise ModelError(f"class_map must be a 2-D (h, w) map, got shape {cmap.shape}")
    if not (math.isfinite(min_area) and min_area >= 0):
        raise ModelError(f"min_area must be a finite area >= 0 m^2, got {min_area}")
    out = cmap.astype(np.uint8, copy=True)
    geo = geometry.scaled(*out.shape)
    min_cells = min_area / (geo.res_x * geo.res_y)
    if min_cells <= 1:
        return out
    eight = np.ones((3, 3), bool)
    for value in np.unique(out[out > 0]):
        pieces, _ = ndimage.label(out == value, structure=eight)
        size = np.bincount(pieces.ravel())
        size[0] = np.iinfo(size.dtype).max  # (not a piece: the cells of other values)
        out[size[pieces] < min_cells] = 0
    return out


FUSE_SCORE_THRESHOLD = 0.3
"""Boxes at or above this score refine the class map in :func:`fuse_class_map` (the
detector's own threshold: on 45 test scans of the shipped model 0.3 scored best, 0.5 worse
than the raw map)."""


def fuse_class_map(
    class_map: np.ndarray,
    boxes: Boxes,
    geometry: BEVGeometry,
    score_threshold: float = FUSE_SCORE_THRESHOLD,
    fill: Literal["foreground", "footprint"] = "foreground",
    outside: Literal["background", "keep"] = "background",
) -> np.ndarray:
    """The head's class map refined by the detected boxes: inside a confident box, its class.

    The boxes with ``score >= score_threshold`` are painted in ascending score order, so
    the most confident box wins where footprints overlap. A cell belongs to a box when its
    centre lies in the box's footprint (the rotated ``l`` x ``w`` rectangle about (x, y));
    its new value is ``cls + 1``:

    - ``fill="foreground"``: only cells the head labels as some object (value > 0) are
      relabelled: the box fixes the class of the head's object pixels, the head keeps
      the shape (free space inside a box, e.g. between a pallet jack's forks, stays 0);
    - ``fill="footprint"``: every cell of the footprint (the box's shape replaces the head's).

    Cells outside every confident box: ``outside="background"`` sets the head's object
    cells there to background (an object the detector did not confirm is taken as the
    head's noise: this removes the small false blobs that cost the per-sample IoU most),
    ``"keep"`` leaves them. Background outside the boxes stays background either way.

    Args:
        class_map: (h, w) integer seg values (0 background, class id + 1), e.g.
            :attr:`coopmap.detect.Detection.class_map`.
        boxes: detections in the frame of ``geometry`` (sensor frame, metres, radians).
        geometry: the BEV region of ``class_map`` (its grid is rescaled to (h, w); only
            the region is used).
        score_threshold: the confidence a box needs to refine the map.
        fill: which cells of a box take its class (see above).
        outside: what becomes of object cells outside every confident box (see above).

    Returns:
        (h, w) uint8 fused class map; ``class_map`` is not modified.

    Raises:
        ModelError: ``class_map`` is not 2-D, or ``fill`` / ``outside`` is unknown.
    """
    cmap = np.asarray(class_map)
    if cmap.ndim != 2:
        raise ModelError(f"class_map must be a 2-D (h, w) map, got shape {cmap.shape}")
    if fill not in ("foreground", "footprint"):
        raise ModelError(f"fill must be 'foreground' or 'footprint', got {fill!r}")
    if outside not in ("background", "keep"):
        raise ModelError(f"outside must be 'background' or 'keep', got {outside!r}")
    out = cmap.astype(np.uint8, copy=True)
    covered = np.zeros(out.shape, bool)
    keep = np.flatnonzero(boxes.score >= score_threshold)
    geo = geometry.scaled(*out.shape)
    order = keep[np.argsort(boxes.score[keep], kind="stable")]
    for i, rows, cols, inside in footprint_windows(boxes, geo, order):
        covered[rows, cols] |= inside
        window = out[rows, cols]
        if fill == "foreground":
            inside &= window > 0
        window[inside] = boxes.cls[i] + 1
    if outside == "background":
        out[~covered] = 0
    return out
