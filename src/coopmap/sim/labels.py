"""Labels and full-footprint segmentation ground truth of one simulated scan.

Given a :class:`~coopmap.sim.scene.Scene` and the scan's points with their instance ids:

1. count, per labelled object, its LiDAR points and the BEV cells they occupy (cells of
   the BEV region holding at least one of its points);
2. keep the objects with at least ``min_cells`` (15, as the authors) occupied cells;
   the rest are dropped from the labels *and* the masks;
   (the points are first levelled, :func:`coopmap.ground.level_points`, so a tilted
   or raised sensor is labelled like the paper's);
3. box per kept object in the levelled frame (the sensor frame of a level LiDAR 0.5 m
   above the floor, :mod:`coopmap.ground`): the asset's bounding box (x, y, z = centre
   height, w, l, h, yaw); the kept objects are renumbered 1..K in label order;
4. segmentation = the full top-down footprint of every kept object: one downward ray per
   BEV cell centre (only the cells under some kept box are cast) against the kept
   objects' meshes; the topmost surface wins where footprints overlap (a chair under a
   table is table). Class map uint8 (class id + 1), instance map uint16 (1..K).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.ground import LEVELLED_FLOOR_Z, level_points

if TYPE_CHECKING:
    from coopmap.sim.scene import Scene

__all__ = ["MIN_CELLS", "SampleLabels", "footprint_maps", "make_labels", "occupied_cells"]

MIN_CELLS = 15
"""Objects with fewer occupied BEV cells are dropped (the authors' rule)."""


@dataclass
class SampleLabels:
    """Ground truth of one scan.

    Attributes:
        boxes: (K) boxes in the sensor frame; ``ids`` = 1..K (the instance-map values).
        num_points: (K,) int64 LiDAR points on each object (whole scan).
        num_cells: (K,) int64 occupied BEV cells of each object.
        scene_ids: (K,) int64 the objects' instance ids in the scene / scan.
        seg: (H, W) uint8 class id + 1, 0 background.
        instances: (H, W) uint16 instance id 1..K, 0 none.
    """

    boxes: Boxes
    num_points: np.ndarray
    num_cells: np.ndarray
    scene_ids: np.ndarray
    seg: np.ndarray
    instances: np.ndarray


def occupied_cells(
    points: np.ndarray, point_ids: np.ndarray, geometry: BEVGeometry, num_ids: int
) -> tuple[np.ndarray, np.ndarray]:
    """Points and occupied BEV cells per instance id.

    Args:
        points: (N, >=2) sensor-frame points, m.
        point_ids: (N,) int instance ids (< 0 static, ignored).
        geometry: the BEV grid (only x, y matter).
        num_ids: ids run 0..num_ids-1.

    Returns:
        (num_ids,) int64 point counts (whole scan) and (num_ids,) int64 cell counts
        (cells of the region holding >= 1 point of the id).
    """
    ids = np.asarray(point_ids, dtype=np.int64)
    own = ids >= 0
    n_points = np.bincount(ids[own], minlength=num_ids)[:num_ids]
    uv = geometry.metres_to_pixels(np.asarray(points)[own, :2])
    r, c = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    inside = (r >= 0) & (r < geometry.rows) & (c >= 0) & (c < geometry.cols)
    cell = (
        ids[own][inside] * (geometry.rows * geometry.cols) + r[inside] * geometry.cols + c[inside]
    )
    uniq = np.unique(cell) // (geometry.rows * geometry.cols)
    n_cells = np.bincount(uniq, minlength=num_ids)[:num_ids]
    return n_points.astype(np.int64), n_cells.astype(np.int64)


def footprint_maps(
    meshes: list[tuple[np.ndarray, np.ndarray]],
    values: np.ndarray,
    footprints: np.ndarray,
    geometry: BEVGeometry,
    nthreads: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic top-down projection of meshes onto the BEV grid, topmost wins.

    Args:
        meshes: per object (V, 3) vertices (sensor frame, m) and (F, 3) faces.
        values: (K, 2) int per object ``[class id + 1, instance id]``.
        footprints: (K, 4, 2) footprint corners (x, y) bounding each mesh, m.
        geometry: the BEV grid.
        nthreads: ray-casting threads (0 = all cores).

    Returns:
        (H, W) uint8 class map and (H, W) uint16 instance map.
    """
    import open3d as o3d

    seg = np.zeros(geometry.shape, np.uint8)
    inst = np.zeros(geometry.shape, np.uint16)
    if not meshes:
        return seg, inst
    # candidate cells: the pixel bounding rectangles of the footprints
    cand = np.zeros(geometry.shape, bool)
    uv = geometry.metres_to_pixels(footprints)  # [K, 4, 2]
    lo = np.clip(np.floor(uv.min(axis=1)).astype(int) - 1, 0, None)
    hi = np.minimum(np.ceil(uv.max(axis=1)).astype(int) + 1, [geometry.rows, geometry.cols])
    for (r0, c0), (r1, c1) in zip(lo, hi, strict=True):
        if r1 > r0 and c1 > c0:
            cand[r0:r1, c0:c1] = True
    cells = np.flatnonzero(cand)
    if not len(cells):
        return seg, inst
    rows, cols = np.divmod(cells, geometry.cols)
    xs, ys = geometry.cell_centres()
    top = max(float(v[:, 2].max()) for v, _ in meshes) + 1.0
    rays = np.zeros((len(cells), 6), np.float32)
    rays[:, 0] = xs[rows]
    rays[:, 1] = ys[cols]
    rays[:, 2] = top
    rays[:, 5] = -1.0

    scene = o3d.t.geometry.RaycastingScene()
    for v, f in meshes:
        scene.add_triangles(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(v, np.float32)),
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(f, np.uint32)),
        )
    hit = scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=nthreads)
    gid = hit["geometry_ids"].numpy().astype(np.int64)
    ok = np.isfinite(hit["t_hit"].numpy())
    vals = np.asarray(values, dtype=np.int64)
    seg.reshape(-1)[cells[ok]] = vals[gid[ok], 0]
    inst.reshape(-1)[cells[ok]] = vals[gid[ok], 1]
    return seg, inst


def make_labels(
    scene: Scene,
    points: np.ndarray,
    point_ids: np.ndarray,
    geometry: BEVGeometry | None = None,
    min_cells: int = MIN_CELLS,
    nthreads: int = 0,
) -> SampleLabels:
    """Labels, class map and instance map of one scan of ``scene`` (see module docstring).

    Args:
        scene: the scene that was scanned (object ``instance_id`` = index + 1).
        points: (N, 4) float32 sensor-frame scan (tilted / raised as the scene's mount).
        point_ids: (N,) int32 scene instance id per point (-1 static).
        geometry: BEV grid of the masks (default: the paper's 608 x 608).
        min_cells: the occupied-cell threshold.
        nthreads: ray-casting threads (0 = all cores).
    """
    geometry = geometry or BEVGeometry()
    objects = scene.objects
    n_ids = len(objects) + 1
    floor_z = LEVELLED_FLOOR_Z
    levelled = level_points(points[:, :3], scene.floor_pose(), floor_z)
    n_points, n_cells = occupied_cells(levelled, point_ids, geometry, n_ids)
    kept = [o for o in objects if n_cells[o.instance_id] >= min_cells]

    params = np.array([o.box_params() for o in kept], dtype=np.float64).reshape(-1, 7)
    params[:, 2] += floor_z  # floor frame -> levelled frame
    boxes = Boxes(
        np.array([o.class_id for o in kept], dtype=np.int64),
        params,
        ids=np.arange(1, len(kept) + 1, dtype=np.int64),
        frame="sensor",
    )
    lift = np.array([0.0, 0.0, -floor_z])
    meshes = [(o.world_vertices() - lift, o.faces()) for o in kept]
    values = (
        np.stack([boxes.cls + 1, boxes.ids], axis=1) if len(kept) else np.zeros((0, 2), np.int64)
    )
    seg, inst = footprint_maps(meshes, values, boxes.corners_bev(), geometry, nthreads)
    scene_ids = np.array([o.instance_id for o in kept], dtype=np.int64)
    return SampleLabels(boxes, n_points[scene_ids], n_cells[scene_ids], scene_ids, seg, inst)
