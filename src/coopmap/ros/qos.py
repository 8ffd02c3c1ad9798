"""The QoS profiles of coopmap's topics, in one place.

* ``SENSOR``: point clouds, best effort, keep last 5 (rclpy's sensor-data profile) — a
  late scan is worth less than the next one.
* ``SENSOR_LATEST``: what the detector node subscribes clouds with: best effort, keep
  last 1 — a detector slower than the LiDAR works on the newest scan, never on a backlog.
* ``RELIABLE``: poses, detections, segmentation, markers, live map images: reliable,
  volatile, keep last 10.
* ``LATCHED``: ``/map`` like map_server: reliable, transient local, keep last 1, so a
  subscriber that starts late still gets the latest map.
* ``CLOCK``: ``/clock``, reliable keep last 1 (what rclpy's time source subscribes with
  is compatible: best effort or reliable subscribers both match a reliable publisher).
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

__all__ = ["CLOCK", "LATCHED", "RELIABLE", "SENSOR", "SENSOR_LATEST"]

SENSOR: QoSProfile = qos_profile_sensor_data


def _profile(depth: int, reliable: bool, latched: bool = False) -> QoSProfile:
    """Keep-last ``depth``; reliable or best effort; transient local or volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


SENSOR_LATEST = _profile(1, reliable=False)
RELIABLE = _profile(10, reliable=True)
LATCHED = _profile(1, reliable=True, latched=True)
CLOCK = _profile(1, reliable=True)
