"""The BEV grid: which metres map to which cell (DESIGN.md §2).

Rows run along +x (forward), columns along +y (left)::

    row = floor((x - min_x) / res_x)      col = floor((y - min_y) / res_y)

A continuous pixel coordinate (u = row, v = col) of a point is
``((x - min_x) / res_x, (y - min_y) / res_y)``; the centre of cell (r, c) is at
``(r + 0.5, c + 0.5)``.
"""

from __future__ import annotations

import numpy as np
from pydantic import model_validator

from coopmap.config import StrictModel
from coopmap.errors import ConfigError

__all__ = ["BEVGeometry", "majority_vote"]


class BEVGeometry(StrictModel):
    """Region and resolution of a BEV image, sensor frame, metres.

    Defaults are the paper's: x in [0, 10) m, y in [-5, 5) m, z in [-0.5, 3.0] m,
    608 x 608 cells (0.016447 m per cell).
    """

    min_x: float = 0.0
    max_x: float = 10.0
    min_y: float = -5.0
    max_y: float = 5.0
    min_z: float = -0.5
    max_z: float = 3.0
    rows: int = 608
    cols: int = 608

    model_config = {**StrictModel.model_config, "frozen": True}

    @model_validator(mode="after")
    def _check(self) -> BEVGeometry:
        for lo, hi in (("min_x", "max_x"), ("min_y", "max_y"), ("min_z", "max_z")):
            if not getattr(self, hi) > getattr(self, lo):
                raise ValueError(
                    f"{hi} ({getattr(self, hi)}) must be greater than {lo} ({getattr(self, lo)})"
                )
        for name in ("rows", "cols"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        return self

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) = (H, W)."""
        return (self.rows, self.cols)

    @property
    def res_x(self) -> float:
        """Metres per row."""
        return (self.max_x - self.min_x) / self.rows

    @property
    def res_y(self) -> float:
        """Metres per column."""
        return (self.max_y - self.min_y) / self.cols

    @property
    def z_range(self) -> float:
        return self.max_z - self.min_z

    def scaled(self, rows: int, cols: int | None = None) -> BEVGeometry:
        """The same region on a grid of ``rows`` x ``cols`` cells (e.g. the network output)."""
        return self.model_copy(
            update={"rows": int(rows), "cols": int(cols if cols is not None else rows)}
        )

    def downsampled(self, factor: int) -> BEVGeometry:
        """The same region with ``factor`` times fewer cells per side (down ratio 4 -> 152 x 152)."""
        if self.rows % factor or self.cols % factor:
            raise ConfigError(f"grid {self.rows}x{self.cols} is not divisible by {factor}")
        return self.scaled(self.rows // factor, self.cols // factor)

    def metres_to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """(..., 2) metres (x, y) -> (..., 2) float64 continuous (row, col)."""
        xy = np.asarray(xy, dtype=np.float64)
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - self.min_x) / self.res_x
        out[..., 1] = (xy[..., 1] - self.min_y) / self.res_y
        return out

    def pixels_to_metres(self, uv: np.ndarray) -> np.ndarray:
        """(..., 2) continuous (row, col) -> (..., 2) float64 metres (x, y)."""
        uv = np.asarray(uv, dtype=np.float64)
        out = np.empty_like(uv)
        out[..., 0] = uv[..., 0] * self.res_x + self.min_x
        out[..., 1] = uv[..., 1] * self.res_y + self.min_y
        return out

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (rows,) and y (cols,) float64 metres of the cell centres."""
        x = self.min_x + (np.arange(self.rows) + 0.5) * self.res_x
        y = self.min_y + (np.arange(self.cols) + 0.5) * self.res_y
        return x, y


def majority_vote(
    labels: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    out_shape: tuple[int, int],
    num_values: int,
    ignore: int | None = None,
) -> np.ndarray:
    """Reduce a fine label map to a coarse grid: each fine cell votes for one coarse cell.

    Args:
        labels: (H, W) integer labels in [0, num_values) (or ``ignore``, which does not vote).
        rows: (H,) int coarse row of each fine row (out-of-grid rows do not vote).
        cols: (W,) int coarse column of each fine column.
        out_shape: (h, w) of the coarse grid.
        num_values: number of label values.
        ignore: a label that does not vote; cells without votes get it (else value 0).

    Returns:
        (h, w) int64 majority labels; ties go to the smaller value.
    """
    h, w = int(out_shape[0]), int(out_shape[1])
    rr, cc = np.meshgrid(np.asarray(rows, np.int64), np.asarray(cols, np.int64), indexing="ij")
    valid = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    if ignore is not None:
        valid &= labels != ignore
    cell = rr[valid] * w + cc[valid]
    votes = np.bincount(
        cell * num_values + labels[valid].astype(np.int64), minlength=h * w * num_values
    ).reshape(h * w, num_values)
    out: np.ndarray = votes.argmax(axis=1)
    if ignore is not None:
        out[votes.sum(axis=1) == 0] = ignore
    return out.reshape(h, w)
