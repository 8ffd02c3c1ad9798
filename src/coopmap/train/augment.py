"""Training augmentation of one scan (DESIGN.md §2 "Training").

The augmentation is a planar rigid motion of the whole scene, optionally mirrored,
applied to the sensor-frame points *before* BEV encoding, so points, boxes and the
segmentation mask stay consistent::

    p' = R(theta) F p + (dx, 0)        F = diag(1, -1) if flipped else I

1. horizontal flip with probability 0.5: y -> -y, yaw -> -yaw;
2. with probability 0.66 both a rotation about z at the sensor, theta ~ U(-pi/6, pi/6),
   and a translation along x, dx ~ U(-1.3, 1.3) m;
3. boxes move with the points (yaw' = theta +- yaw); boxes whose centre leaves the
   BEV region are dropped;
4. the segmentation mask is warped by the same motion, nearest neighbour: every output
   cell takes the label of the cell its centre comes from; cells that come from outside
   the labelled grid become 255 (ignore).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D, wrap_angle
from coopmap.train.config import AugmentConfig

__all__ = ["IGNORE", "SceneTransform", "augment_sample", "sample_transform"]

IGNORE = 255
"""Segmentation value of cells without a label (not scored by the loss)."""


@dataclass(frozen=True, slots=True)
class SceneTransform:
    """``p' = pose.apply(F p)`` with ``F`` the mirror y -> -y when ``flip`` (sensor frame, m).

    ``pose`` is a rotation about the sensor's z axis followed by a translation
    (``Pose2D(dx, 0, theta)`` for the paper's augmentation).
    """

    flip: bool = False
    pose: Pose2D = field(default_factory=Pose2D)

    @property
    def is_identity(self) -> bool:
        return not self.flip and self.pose == Pose2D()

    def apply_xy(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) points (x, y) -> transformed points, same dtype."""
        xy = np.array(xy, copy=True)
        if self.flip:
            xy[..., 1] = -xy[..., 1]
        return self.pose.apply(xy)

    def inverse_xy(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) transformed points -> original points (the inverse of :meth:`apply_xy`)."""
        out = self.pose.inverse().apply(np.asarray(xy))
        if self.flip:
            out[..., 1] = -out[..., 1]
        return out

    def apply_points(self, points: np.ndarray) -> np.ndarray:
        """(N, C>=3) float points, sensor frame -> a transformed copy (z and extra channels kept)."""
        out = np.array(points, copy=True)
        if len(out):
            out[:, :2] = self.apply_xy(out[:, :2].astype(np.float64)).astype(out.dtype)
        return out

    def apply_boxes(self, boxes: Boxes) -> Boxes:
        """Boxes moved with the scene: centres transformed, yaw mirrored then rotated."""
        params = boxes.params.copy()
        params[:, :2] = self.apply_xy(params[:, :2])
        yaw = -params[:, 6] if self.flip else params[:, 6]
        params[:, 6] = wrap_angle(yaw + self.pose.yaw)
        return boxes.with_(params=params)

    def source_cells(
        self, geometry: BEVGeometry, source: BEVGeometry | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where each cell of ``geometry`` comes from: (rows, cols) int64 row and column on ``source``.

        The centre of every output cell is mapped back by the inverse transform and
        floored onto the ``source`` grid (default ``geometry``); indices may lie outside it.
        The map is affine in (row, col), so it is evaluated as ``origin + r * d_row + c * d_col``.
        """
        source = source or geometry
        xs, ys = geometry.cell_centres()
        corners = np.array([[xs[0], ys[0]], [xs[-1] if len(xs) > 1 else xs[0] + geometry.res_x, ys[0]],
                            [xs[0], ys[-1] if len(ys) > 1 else ys[0] + geometry.res_y]])  # fmt: skip
        uv = source.metres_to_pixels(self.inverse_xy(corners))  # [3, 2] source (row, col)
        d_row = (uv[1] - uv[0]) / max(len(xs) - 1, 1)  # per output row
        d_col = (uv[2] - uv[0]) / max(len(ys) - 1, 1)  # per output column
        r = np.arange(len(xs), dtype=np.float64)[:, None]
        c = np.arange(len(ys), dtype=np.float64)[None, :]
        src_r = np.floor(uv[0, 0] + r * d_row[0] + c * d_col[0]).astype(np.int64)
        src_c = np.floor(uv[0, 1] + r * d_row[1] + c * d_col[1]).astype(np.int64)
        return src_r, src_c

    def from_outside(self, geometry: BEVGeometry, region: BEVGeometry) -> np.ndarray:
        """(rows, cols) bool: cells of ``geometry`` whose content comes from outside ``region``."""
        r, c = self.source_cells(geometry, region)
        return (r < 0) | (r >= region.rows) | (c < 0) | (c >= region.cols)

    def warp_grid(self, grid: np.ndarray, geometry: BEVGeometry, fill: int = IGNORE) -> np.ndarray:
        """Warp a (rows, cols) label grid on ``geometry`` with this transform (nearest cell).

        Output cell (r, c) takes ``grid`` at the cell containing the inverse-transformed
        centre of (r, c); centres that land outside the grid get ``fill``.
        """
        if grid.shape != geometry.shape:
            raise ValueError(f"grid shape {grid.shape} does not match geometry {geometry.shape}")
        if self.is_identity:
            return grid.copy()
        r, c = self.source_cells(geometry)
        inside = (r >= 0) & (r < geometry.rows) & (c >= 0) & (c < geometry.cols)
        values = grid[np.clip(r, 0, geometry.rows - 1), np.clip(c, 0, geometry.cols - 1)]
        return np.where(inside, values, np.asarray(fill, dtype=grid.dtype))


def sample_transform(rng: np.random.Generator, cfg: AugmentConfig) -> SceneTransform:
    """Draw the paper's augmentation: flip (p ``flip_p``), rotate+shift (p ``shift_rotate_p``)."""
    if not cfg.enabled:
        return SceneTransform()
    flip = bool(rng.random() < cfg.flip_p)
    dx = theta = 0.0
    if rng.random() < cfg.shift_rotate_p:
        dx = float(rng.uniform(-cfg.max_shift_x, cfg.max_shift_x))
        theta = float(rng.uniform(-cfg.max_rotation, cfg.max_rotation))
    return SceneTransform(flip, Pose2D(dx, 0.0, theta))


def _inside(xy: np.ndarray, geometry: BEVGeometry) -> np.ndarray:
    """(N,) bool: (N, 2) points lie in [min_x, max_x) x [min_y, max_y)."""
    return (
        (xy[:, 0] >= geometry.min_x)
        & (xy[:, 0] < geometry.max_x)
        & (xy[:, 1] >= geometry.min_y)
        & (xy[:, 1] < geometry.max_y)
    )


def augment_sample(
    points: np.ndarray,
    boxes: Boxes,
    seg: np.ndarray | None,
    transform: SceneTransform,
    geometry: BEVGeometry,
    seg_geometry: BEVGeometry | None = None,
) -> tuple[np.ndarray, Boxes, np.ndarray | None]:
    """Apply ``transform`` to one sample.

    Args:
        points: (N, 4) float32 sensor-frame points, m (the full scan).
        boxes: ground-truth boxes, sensor frame.
        seg: (rows, cols) uint8 class+1 labels on ``seg_geometry`` (255 = ignore), or None.
        transform: the scene motion.
        geometry: BEV region of the network input; boxes whose centre leaves it are dropped.
        seg_geometry: grid of ``seg`` (default ``geometry``).

    Returns:
        (points, boxes, seg) transformed; the inputs are not modified.
    """
    if transform.is_identity:
        keep = _inside(boxes.xy, geometry)
        return points, boxes[keep], seg
    pts = transform.apply_points(points)
    moved = transform.apply_boxes(boxes)
    moved = moved[_inside(moved.xy, geometry)]
    warped = None
    if seg is not None:
        warped = transform.warp_grid(seg, seg_geometry or geometry)
    return pts, moved, warped
