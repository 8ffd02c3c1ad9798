"""The floor under the sensor: its pose, and levelling a scan onto the training frame.

Frames (REP-103): the *sensor* frame is the LiDAR's own (possibly tilted by its mount);
the *floor* frame has its origin on the floor below the sensor, z up, and its x axis the
sensor's x axis projected onto the floor. The sensor's pose over the floor is
:class:`FloorPose` ``(height, roll, pitch)``::

    p_floor = R(roll, pitch) @ p_sensor + [0, 0, height],  R = Ry(pitch) @ Rx(roll)

(ROS roll-pitch-yaw with yaw 0). The *levelled* frame is the floor frame shifted so that
the floor sits at ``floor_z`` (the BEV's ``min_z``, -0.5 m for both presets: the paper's
LiDAR 0.5 m above the floor). Boxes and BEV images are always in the levelled frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["NOMINAL_FLOOR", "FloorPose", "level_points", "rotation"]


@dataclass(frozen=True)
class FloorPose:
    """The sensor's pose over the floor.

    Attributes:
        height: sensor height above the floor, m (> 0).
        roll: rotation about the sensor's x axis, rad.
        pitch: rotation about the y axis, rad.
    """

    height: float
    roll: float = 0.0
    pitch: float = 0.0

    def rotation(self) -> np.ndarray:
        """(3, 3) float64 floor <- sensor rotation ``Ry(pitch) @ Rx(roll)``."""
        return rotation(self.roll, self.pitch)

    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous floor <- sensor transform."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[2, 3] = self.height
        return m


NOMINAL_FLOOR = FloorPose(0.5)
"""The paper's mount: 0.5 m above the floor, level."""


def rotation(roll: float, pitch: float) -> np.ndarray:
    """(3, 3) float64 ``Ry(pitch) @ Rx(roll)`` (radians)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return ry @ rx


def level_points(points: np.ndarray, floor: FloorPose, floor_z: float = -0.5) -> np.ndarray:
    """Move a sensor-frame scan into the levelled frame (floor at ``floor_z``).

    Args:
        points: (N, C >= 3) float array, sensor frame, m; columns past 3 are kept.
        floor: the sensor's pose over the floor.
        floor_z: where the floor lands, m (the BEV's ``min_z``).

    Returns:
        (N, C) float32 copy; x, y, z in the levelled frame.
    """
    pts = np.asarray(points)
    out = np.array(pts, dtype=np.float32, copy=True)
    if floor.roll != 0.0 or floor.pitch != 0.0:
        r = floor.rotation().astype(np.float32)
        xyz = pts[:, :3].astype(np.float32, copy=False)
        for k in range(3):  # element-wise: no BLAS threads
            out[:, k] = r[k, 0] * xyz[:, 0] + r[k, 1] * xyz[:, 1] + r[k, 2] * xyz[:, 2]
    out[:, 2] += np.float32(floor.height + floor_z)
    return out
