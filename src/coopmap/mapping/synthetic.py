"""Synthetic robot frames from ground truth, for tests and benchmarks of the builder.

:func:`synthetic_frame` is what a perfect detector would send: the ground-truth boxes
inside the robot's BEV region moved into its sensor frame (plus optional Gaussian
noise) and their footprints rasterised as the class map. The scenario simulator's
``oracle`` source is the full-featured version (visibility, misses, false positives).
"""

from __future__ import annotations

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes, rasterize_footprints
from coopmap.geometry import Pose2D
from coopmap.mapping.instances import RobotFrame

__all__ = ["rasterize_footprints", "synthetic_frame"]

_GEOMETRY = BEVGeometry().downsampled(4)


def synthetic_frame(
    robot: str,
    stamp: float,
    pose: Pose2D,
    objects: Boxes,
    geometry: BEVGeometry = _GEOMETRY,
    rng: np.random.Generator | None = None,
    sigma_xy: float = 0.0,
    sigma_yaw: float = 0.0,
    score: float = 0.9,
) -> RobotFrame:
    """The frame robot ``robot`` at ``pose`` would send seeing ``objects`` (map frame).

    Objects whose centre lies in the BEV region are detected, with N(0, sigma_xy) and
    N(0, sigma_yaw) noise on centre and yaw (their ids and ``yaw_conf`` kept); the class
    map holds the exact footprints.
    """
    local = objects.transform(pose.inverse(), "sensor")
    seen = (
        (local.x >= geometry.min_x)
        & (local.x < geometry.max_x)
        & (local.y >= geometry.min_y)
        & (local.y < geometry.max_y)
    )
    local = local[seen]
    class_map = rasterize_footprints(local, geometry)
    params = local.params.copy()
    if rng is not None and len(local):
        params[:, :2] += rng.normal(0.0, sigma_xy, (len(local), 2))
        params[:, 6] += rng.normal(0.0, sigma_yaw, len(local))
    det = local.with_(params=params, score=np.full(len(local), score, np.float32))
    return RobotFrame(robot, stamp, pose, det, class_map, geometry)
