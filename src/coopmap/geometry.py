"""Planar rigid transforms (SE(2)) and angle helpers, REP-103 conventions.

A :class:`Pose2D` ``(x, y, yaw)`` is the pose of a child frame in a parent frame:
metres and radians, yaw counter-clockwise from the parent's x axis. Applying it to
points given in the child frame returns them in the parent frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coopmap.errors import InputError

__all__ = ["Pose2D", "angle_diff", "fold_angles", "wrap_angle", "wrap_angles"]


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to [-pi, pi)."""
    return wrap_angles(a) if isinstance(a, np.ndarray) else (a + math.pi) % (2 * math.pi) - math.pi


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Angles (rad, an array) to [-pi, pi): :func:`wrap_angle` typed for arrays."""
    out: np.ndarray = (a + np.pi) % (2 * np.pi) - np.pi
    return out


def fold_angles(a: np.ndarray) -> np.ndarray:
    """Angles (rad, an array) to [-pi/2, pi/2): modulo pi, an axis rather than a heading."""
    out: np.ndarray = (a + np.pi / 2) % np.pi - np.pi / 2
    return out


def angle_diff(
    a: np.ndarray | float, b: np.ndarray | float, period: float = 2 * math.pi
) -> np.ndarray:
    """Absolute smallest difference |a - b| (rad) modulo ``period`` (pi for symmetric classes)."""
    d = np.abs((np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) % period)
    return np.minimum(d, period - d)


@dataclass(frozen=True, slots=True)
class Pose2D:
    """Pose of a frame in its parent frame: x, y (m) and yaw (rad, CCW)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @classmethod
    def from_matrix(cls, m: np.ndarray) -> Pose2D:
        """From a (3, 3) homogeneous matrix."""
        m = np.asarray(m, dtype=np.float64)
        if m.shape != (3, 3):
            raise InputError(f"SE(2) matrix must have shape (3, 3), got {m.shape}")
        return cls(float(m[0, 2]), float(m[1, 2]), math.atan2(m[1, 0], m[0, 0]))

    def matrix(self) -> np.ndarray:
        """(3, 3) float64 homogeneous matrix parent <- child."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    def inverse(self) -> Pose2D:
        """The pose of the parent in the child frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, -self.yaw)

    def compose(self, other: Pose2D) -> Pose2D:
        """``self * other``: ``other`` is given in this pose's child frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            float(wrap_angle(self.yaw + other.yaw)),
        )

    def __matmul__(self, other: Pose2D) -> Pose2D:
        return self.compose(other)

    def apply(self, xy: np.ndarray) -> np.ndarray:
        """Map (N, 2) points from the child frame into the parent frame (same dtype)."""
        xy = np.asarray(xy)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        out = np.empty_like(xy)
        out[..., 0] = c * xy[..., 0] - s * xy[..., 1] + self.x
        out[..., 1] = s * xy[..., 0] + c * xy[..., 1] + self.y
        return out

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)
