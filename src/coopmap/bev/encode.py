"""The BEV encoder: a point cloud becomes a 3-channel bird's-eye-view image (DESIGN.md §2).

For a cloud in the sensor frame (x forward, y left, z up, metres) and a
:class:`~coopmap.bev.geometry.BEVGeometry`:

1. keep the points with min_x <= x < max_x, min_y <= y < max_y, min_z <= z <= max_z
   whose x, y, z and intensity are all finite;
2. put each in its cell: row = floor((x - min_x) / res_x), col = floor((y - min_y) / res_y);
3. per cell, from the highest point: height = (z - min_z) / (max_z - min_z) (as float32),
   intensity = its intensity (among points of equal float32 height, the largest intensity;
   intensities below 0 are stored as 0);
4. per cell, density = min(1, ln(n + 1) / ln 64) for the n points in it.

The result is float32 (3, rows, cols), channels ``[intensity, height, density]``; empty
cells are 0. Coordinates are taken at float32 precision (the sensor's) and binned in
float64, so a point on a cell boundary lands in the upper cell exactly as the formula says.
A point just below max_x whose quotient rounds up to ``rows`` goes into the last row (and
likewise for columns).

``ground_relative=True`` does what the paper's detection node does: the lowest z of the
cloud (of its finite points inside the x-y region) is taken as the ground, and the z window
becomes [ground, ground + (max_z - min_z)].

The speed comes from avoiding a sort and full-grid passes: ``np.maximum.at`` writes each
cell's top height straight into the height channel; the points that reach it give the
intensity by a second ``np.maximum.at``; ``np.add.at`` counts the points into the density
channel, which is then mapped through a 64-entry table at the occupied cells only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.errors import InputError, PointCloudError

if TYPE_CHECKING:
    import torch

__all__ = [
    "CHANNELS",
    "DENSITY_LOG_BASE",
    "encode",
    "encode_batch_torch",
    "ground_level",
    "ground_relative_geometry",
    "obstacle_mask",
]

CHANNELS: tuple[str, str, str] = ("intensity", "height", "density")
"""Channel order of a BEV image."""
DENSITY_LOG_BASE: float = 64.0
"""density = min(1, ln(n + 1) / ln 64): a cell with 63 or more points is saturated."""

# density of a cell with n = 0..63 points; n >= 63 gives 1
_DENSITY_LUT = np.minimum(1.0, np.log1p(np.arange(64)) / math.log(DENSITY_LOG_BASE)).astype(
    np.float32
)


def _as_columns(points: np.ndarray) -> np.ndarray:
    """Validate (N, >= 3) numbers; return (4, N) float32 C-contiguous rows x, y, z, intensity."""
    arr = np.asarray(points)
    if arr.dtype.kind not in "iuf" or arr.ndim != 2 or arr.shape[1] < 3:
        raise PointCloudError(
            f"points must be an (N, >= 3) array of numbers [x, y, z, intensity], "
            f"got dtype {arr.dtype} with shape {arr.shape}"
        )
    cols = np.zeros((4, len(arr)), dtype=np.float32)
    k = min(4, arr.shape[1])
    cols[:k] = arr[:, :k].T
    return cols


def _in_xy(x: np.ndarray, y: np.ndarray, g: BEVGeometry) -> np.ndarray:
    """(N,) bool: min_x <= x < max_x and min_y <= y < max_y (NaN compares False).

    Comparing float32 arrays with float64 scalars is exact (NumPy compares in float64).
    """
    inside = (x >= np.float64(g.min_x)) & (x < np.float64(g.max_x))
    inside &= (y >= np.float64(g.min_y)) & (y < np.float64(g.max_y))
    return inside


def _floor_index(v: np.ndarray, lo: float, res: float, n: int) -> np.ndarray:
    """(M,) intp ``min(floor((v - lo) / res), n - 1)`` for float32 ``v >= lo``, in float64."""
    q = v.astype(np.float64)
    q -= lo
    q /= res
    idx = q.astype(np.intp)  # truncation is floor for q >= 0
    np.minimum(idx, n - 1, out=idx)
    return idx


def _z_inside_xy(columns: np.ndarray, g: BEVGeometry) -> np.ndarray:
    """z of the valid points (x, y, z, intensity finite) inside the x-y region."""
    x, y, z, inten = columns
    inside: np.ndarray = z[_in_xy(x, y, g) & np.isfinite(z) & np.isfinite(inten)]
    return inside


def _with_ground(g: BEVGeometry, z_inside: np.ndarray) -> BEVGeometry:
    """``g`` with the z window [min(z_inside), min(z_inside) + z_range]; unchanged if empty."""
    if z_inside.size == 0:
        return g
    ground = float(z_inside.min())
    return g.model_copy(update={"min_z": ground, "max_z": ground + g.z_range})


def ground_level(
    points: np.ndarray, geometry: BEVGeometry | None = None, percentile: float = 0.0
) -> float | None:
    """Height of the ground under the BEV region, m, sensor frame; None if no point is there.

    The ground is the lowest z of the valid points (x, y, z, intensity finite) inside the
    x-y region (``percentile=0``, the paper's detection node) or the given percentile of
    their z, which ignores a few spurious points below the floor (e.g. 0.5 for the lowest
    0.5 %).
    """
    g = geometry or BEVGeometry()
    z_inside = _z_inside_xy(_as_columns(points), g)
    if z_inside.size == 0:
        return None
    return float(z_inside.min() if percentile <= 0 else np.percentile(z_inside, percentile))


def obstacle_mask(
    bev: np.ndarray, geometry: BEVGeometry, out_shape: tuple[int, int], min_height: float
) -> np.ndarray:
    """Cells of a coarser grid over the same region where the LiDAR returned from at
    least ``min_height`` m above the BEV's floor (``geometry.min_z``).

    Args:
        bev: (3, rows, cols) float32 BEV image of :func:`encode` on ``geometry``.
        geometry: its grid.
        out_shape: (rows', cols') of the output grid; each BEV cell goes to the output
            cell that holds its centre (a block maximum when the sizes divide).
        min_height: m above ``min_z``; <= 0 gives every cell with a return.

    Returns:
        (rows', cols') bool.

    Raises:
        InputError: ``bev`` is not (3, rows, cols) of ``geometry`` or ``out_shape`` is
            not two positive sizes.
    """
    if bev.ndim != 3 or bev.shape[0] != len(CHANNELS) or bev.shape[1:] != geometry.shape:
        raise InputError(f"bev must be (3, {geometry.rows}, {geometry.cols}), got {bev.shape}")
    rows, cols = (int(v) for v in out_shape)
    if rows <= 0 or cols <= 0:
        raise InputError(f"out_shape must be two positive sizes, got {out_shape!r}")
    level = max(min_height, 0.0) / geometry.z_range
    hit = bev[1] >= level if level > 0 else bev[2] > 0  # height channel; density for "any"
    hit &= bev[2] > 0  # an empty cell has height 0, which is the floor, not a return
    if geometry.rows % rows == 0 and geometry.cols % cols == 0:
        fr, fc = geometry.rows // rows, geometry.cols // cols
        out: np.ndarray = hit.reshape(rows, fr, cols, fc).any(axis=(1, 3))
        return out
    r = ((2 * np.arange(geometry.rows) + 1) * rows) // (2 * geometry.rows)  # centre's cell
    c = ((2 * np.arange(geometry.cols) + 1) * cols) // (2 * geometry.cols)
    out = np.zeros((rows, cols), bool)
    rr, cc = np.nonzero(hit)
    out[r[rr], c[cc]] = True
    return out


def ground_relative_geometry(
    points: np.ndarray, geometry: BEVGeometry | None = None, percentile: float = 0.0
) -> BEVGeometry:
    """``geometry`` with its z window moved to [ground, ground + z_range] (see :func:`ground_level`)."""
    g = geometry or BEVGeometry()
    ground = ground_level(points, g, percentile)
    if ground is None:
        return g
    return g.model_copy(update={"min_z": ground, "max_z": ground + g.z_range})


def encode(
    points: np.ndarray, geometry: BEVGeometry | None = None, ground_relative: bool = False
) -> np.ndarray:
    """Encode a point cloud as a BEV image.

    Args:
        points: (N, >= 3) numbers, sensor frame, m: ``[x, y, z]`` or ``[x, y, z, intensity, ...]``
            (columns after the fourth are ignored; (N, 3) means intensity 0). Rows with NaN
            or inf are dropped.
        geometry: the BEV region and grid (default: the paper's 608 x 608 over 10 x 10 m).
        ground_relative: take the cloud's lowest z as the ground (``min_z``), keeping the
            z range (see :func:`ground_relative_geometry`).

    Returns:
        (3, rows, cols) float32 ``[intensity, height, density]``; height and density in
        [0, 1], intensity as given by the sensor; empty cells are 0.

    Raises:
        ValueError: ``points`` is not an (N, >= 3) array of numbers.
    """
    g = geometry or BEVGeometry()
    x, y, z, inten = _as_columns(points)
    in_xy = _in_xy(x, y, g) & np.isfinite(inten)  # NaN / inf x, y compare False
    if ground_relative:
        g = _with_ground(g, z[in_xy & np.isfinite(z)])
    rows, cols = g.rows, g.cols
    # zeroed lazily by the OS: only the pages of occupied cells are ever touched
    out = np.zeros((3, rows, cols), dtype=np.float32)
    intensity_ch, height_ch, density_ch = out.reshape(3, rows * cols)  # flat views

    # 1. the points inside the region
    keep = in_xy & (z >= np.float64(g.min_z)) & (z <= np.float64(g.max_z))  # False for NaN / inf
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return out
    x, y, z, inten = (np.take(c, idx) for c in (x, y, z, inten))  # [M] each

    # 2. linear cell index row * cols + col
    row = _floor_index(x, g.min_x, g.res_x, rows)
    cell = _floor_index(y, g.min_y, g.res_y, cols)
    row *= cols
    cell += row

    # 3. the highest point of each cell: its height, then its intensity
    height = ((z.astype(np.float64) - g.min_z) / g.z_range).astype(np.float32)
    np.maximum.at(height_ch, cell, height)
    at_top = height == height_ch[cell]
    top_cell = cell[at_top]  # every occupied cell, once per top point
    if inten.any():  # simulated scans have no intensity: nothing to write
        np.maximum.at(intensity_ch, top_cell, inten[at_top])

    # 4. density from the point count
    np.add.at(density_ch, cell, np.float32(1.0))
    n = density_ch[top_cell].astype(np.intp)
    density_ch[top_cell] = _DENSITY_LUT[np.minimum(n, len(_DENSITY_LUT) - 1)]
    return out


def encode_batch_torch(
    points_list: Sequence[np.ndarray | torch.Tensor],
    geometry: BEVGeometry | None = None,
    device: str | torch.device = "cpu",
    ground_relative: bool = False,
) -> torch.Tensor:
    """Encode several clouds at once on ``device`` (e.g. a GPU); same result as :func:`encode`.

    Args:
        points_list: B clouds, each (N_b, >= 3), sensor frame, m.
        geometry: the BEV region and grid.
        device: where to compute.
        ground_relative: per cloud, as in :func:`encode`.

    Returns:
        (B, 3, rows, cols) float32 tensor on ``device``.
    """
    import torch

    g = geometry or BEVGeometry()
    rows, cols = g.rows, g.cols
    cells = rows * cols
    dev = torch.device(device)
    cell_parts: list[torch.Tensor] = []
    height_parts: list[torch.Tensor] = []
    inten_parts: list[torch.Tensor] = []
    for b, cloud in enumerate(points_list):
        columns = _as_columns(
            cloud.detach().cpu().numpy() if isinstance(cloud, torch.Tensor) else cloud
        )
        gb = _with_ground(g, _z_inside_xy(columns, g)) if ground_relative else g
        pts = torch.from_numpy(columns).to(dev)  # [4, N] float32
        x, y, z, inten = (pts[k].double() for k in range(4))
        keep = (x >= gb.min_x) & (x < gb.max_x) & (y >= gb.min_y) & (y < gb.max_y)
        keep &= (z >= gb.min_z) & (z <= gb.max_z) & torch.isfinite(inten)
        row = ((x[keep] - gb.min_x) / gb.res_x).long().clamp_(max=rows - 1)
        col = ((y[keep] - gb.min_y) / gb.res_y).long().clamp_(max=cols - 1)
        cell_parts.append(b * cells + row * cols + col)
        height_parts.append(((z[keep] - gb.min_z) / gb.z_range).float())
        inten_parts.append(pts[3, keep])
    cell = torch.cat([torch.zeros(0, dtype=torch.long, device=dev), *cell_parts])
    height = torch.cat([torch.zeros(0, device=dev), *height_parts])
    inten = torch.cat([torch.zeros(0, device=dev), *inten_parts])

    # as in encode(): top height per cell, the intensity of the points reaching it, counts
    out = torch.zeros((3, len(points_list) * cells), dtype=torch.float32, device=dev)
    out[1].scatter_reduce_(0, cell, height, reduce="amax")
    at_top = height == out[1][cell]
    out[0].scatter_reduce_(0, cell[at_top], inten[at_top], reduce="amax")
    count = torch.zeros_like(out[2], dtype=torch.long).index_add_(0, cell, torch.ones_like(cell))
    lut = torch.from_numpy(_DENSITY_LUT).to(dev)
    out[2] = lut[count.clamp(max=len(lut) - 1)]
    return out.reshape(3, len(points_list), rows, cols).permute(1, 0, 2, 3).contiguous()
