"""Exact IoU of oriented boxes' bird's-eye-view footprints, and orientation errors.

The footprint of a box is its rotated rectangle in the (x, y) plane
(:meth:`coopmap.boxes.Boxes.corners_bev`); the IoU of two boxes is the area of the
intersection of their footprints over the area of their union, computed exactly by
polygon clipping with shapely 2's vectorised functions. Heights are ignored (BEV IoU,
as the paper scores boxes in the 2D BEV domain).

A footprint is invariant to ``yaw + pi``, so the IoU already treats the classes whose
yaw is ambiguous (``yaw_symmetric``) correctly; :func:`yaw_error` scores their heading
modulo pi.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from coopmap.boxes import Boxes
from coopmap.classes import yaw_symmetric_mask
from coopmap.errors import InputError
from coopmap.geometry import angle_diff

__all__ = ["footprints", "rotated_iou", "yaw_error"]

BoxesLike = Boxes | np.ndarray


def _params(boxes: BoxesLike) -> np.ndarray:
    """(N, 7) float64 ``[x, y, z, w, l, h, yaw]`` from Boxes or an (N, 7) array."""
    if isinstance(boxes, Boxes):
        return boxes.params
    arr = np.asarray(boxes, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise InputError(
            f"boxes must be Boxes or an (N, 7) array [x y z w l h yaw], got {arr.shape}"
        )
    return arr


def _corners(params: np.ndarray) -> np.ndarray:
    """(N, 4, 2) footprint corners of (N, 7) box parameters (the Boxes convention)."""
    return Boxes(np.zeros(len(params), np.int64), params).corners_bev()


def footprints(boxes: BoxesLike) -> np.ndarray:
    """(N,) object array of shapely Polygons: the BEV footprints, metres, the boxes' frame."""
    params = _params(boxes)
    if len(params) == 0:
        return np.empty(0, dtype=object)
    polygons: np.ndarray = shapely.polygons(_corners(params))
    return polygons


def rotated_iou(a: BoxesLike, b: BoxesLike) -> np.ndarray:
    """(N, M) float64 exact IoU of the BEV footprints of boxes ``a`` (N) and ``b`` (M).

    Both inputs are :class:`Boxes` or (N, 7) arrays ``[x, y, z, w, l, h, yaw]`` in the
    same frame (metres, radians). Only pairs whose circumscribed circles overlap are
    clipped; every other pair has IoU 0. A pair whose union has zero area gets 0.
    """
    pa, pb = _params(a), _params(b)
    out = np.zeros((len(pa), len(pb)), dtype=np.float64)
    if len(pa) == 0 or len(pb) == 0:
        return out
    # Cheap rejection: centre distance against the sum of half-diagonals.
    ra = 0.5 * np.hypot(pa[:, 3], pa[:, 4])
    rb = 0.5 * np.hypot(pb[:, 3], pb[:, 4])
    dist = np.hypot(pa[:, None, 0] - pb[None, :, 0], pa[:, None, 1] - pb[None, :, 1])
    ii, jj = np.nonzero(dist < ra[:, None] + rb[None, :])
    if len(ii) == 0:
        return out
    polys_a, polys_b = footprints(pa), footprints(pb)
    inter = shapely.area(shapely.intersection(polys_a[ii], polys_b[jj]))
    area_a = pa[:, 3] * pa[:, 4]
    area_b = pb[:, 3] * pb[:, 4]
    union = area_a[ii] + area_b[jj] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    out[ii, jj] = np.clip(iou, 0.0, 1.0)
    return out


def yaw_error(yaw_pred: np.ndarray, yaw_gt: np.ndarray, cls: np.ndarray) -> np.ndarray:
    """(N,) float64 absolute heading error, rad, in [0, pi] (in [0, pi/2] for symmetric classes).

    ``cls`` (N,) int class ids: classes with ``yaw_symmetric`` (trash_bin, pallet_box,
    trash_can, cart, lift) are compared modulo pi, the others modulo 2 pi.
    """
    yaw_pred = np.asarray(yaw_pred, dtype=np.float64)
    yaw_gt = np.asarray(yaw_gt, dtype=np.float64)
    symmetric = yaw_symmetric_mask()[np.asarray(cls, dtype=np.int64)]
    return np.where(
        symmetric,
        angle_diff(yaw_pred, yaw_gt, period=math.pi),
        angle_diff(yaw_pred, yaw_gt, period=2 * math.pi),
    )
