"""Configuration of the central map builder (``configs/mapping/default.yaml``).

One pydantic model per concern: matching and the paper's thresholds in
:class:`MappingConfig`, the per-instance filters in :class:`KalmanConfig`, the
occupancy patches in :class:`PatchConfig`. Times are seconds, distances metres,
angles radians.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field

from coopmap.config import StrictModel, load_config, preset_path

__all__ = ["KalmanConfig", "MappingConfig", "PatchConfig", "load_mapping_config"]


Group = Literal["person", "robot", "object"]


def _per_group(person: float, robot: float, obj: float) -> dict[Group, float]:
    return {"person": person, "robot": robot, "object": obj}


class KalmanConfig(StrictModel):
    """Noise of the constant-velocity filters (state x, y, vx, vy; yaw, yaw rate).

    The position filter's white-noise acceleration spectral density q (m^2/s^3, per
    class group of :mod:`coopmap.classes`: "person", "robot", "object") adapts to the
    track: it is ``accel_noise_min`` while the normalised innovation squared (NIS, an
    exponential average with weight ``nis_alpha``) stays at its expected value 2 or
    below ``nis_low``, and grows geometrically to ``accel_noise`` as the NIS reaches
    ``nis_high`` (a manoeuvre). A small q gives smooth velocities, a large one lets the
    track turn and brake.
    """

    pos_sigma: float = Field(default=0.05, gt=0, description="std of a detection's x and y, m")
    robot_pos_sigma: float = Field(default=0.01, gt=0, description="std of a robot's own pose, m")
    yaw_sigma: float = Field(default=0.08, gt=0, description="std of a detection's yaw, rad")
    robot_yaw_sigma: float = Field(default=0.01, gt=0, description="std of a robot's own yaw, rad")
    init_vel_sigma: float = Field(
        default=1.0, gt=0, description="std of a new track's velocity, m/s"
    )
    accel_noise: dict[Group, float] = Field(
        default_factory=lambda: _per_group(2.0, 1.0, 0.1),
        description="q per class group while manoeuvring, m^2/s^3",
    )
    accel_noise_min: dict[Group, float] = Field(
        default_factory=lambda: _per_group(0.003, 0.003, 0.001),
        description="q per class group at constant velocity, m^2/s^3",
    )
    nis_low: float = Field(default=2.0, gt=0, description="NIS at and below which q is the minimum")
    nis_high: float = Field(
        default=8.0, gt=0, description="NIS at and above which q is the maximum"
    )
    nis_alpha: float = Field(
        default=0.2, gt=0, le=1, description="weight of a new NIS in its average"
    )
    yaw_accel_noise: dict[Group, float] = Field(
        default_factory=lambda: _per_group(4.0, 1.0, 0.001),
        description="q of the yaw filter per class group, rad^2/s^3",
    )


class PatchConfig(StrictModel):
    """Occupancy patches: the segmentation pixels of an instance in its own frame.

    Each instance keeps a square evidence grid centred on it and aligned with its
    heading (cells of the map's resolution). Every matched detection adds one
    observation to the cells inside its footprint (+ ``margin``) that lie in the
    sensor's BEV region, and one hit where the class map shows the detection's class.
    A cell is painted when hits / observations >= ``occupied_ratio``.
    """

    size: float = Field(
        default=2.8, gt=0, description="side of the patch, m (>= the largest diagonal)"
    )
    margin: float = Field(
        default=0.1, ge=0, description="crop margin around the detection's box, m"
    )
    decay: float = Field(
        default=0.7, gt=0, le=1, description="evidence kept per update (1 = never forget)"
    )
    occupied_ratio: float = Field(
        default=0.4, gt=0, le=1, description="hits / observations to paint a cell"
    )
    min_observations: float = Field(
        default=0.9, gt=0, description="evidence needed before a cell counts"
    )


class MappingConfig(StrictModel):
    """Thresholds of the centralized map builder (paper Appendix A, DESIGN.md §2)."""

    # Paper thresholds.
    min_confidence: float = Field(
        default=0.3, ge=0, le=1, description="detections below are dropped"
    )
    double_detection_dt: float = Field(
        default=0.11, ge=0, description="same-class sightings this close in time may be doubles, s"
    )
    double_new_fraction: float = Field(
        default=0.5, ge=0, le=1, description="a double adds at most this fraction of new footprint"
    )
    reid_timeout: float = Field(
        default=1.0,
        gt=0,
        description="unseen longer than this: lost, re-identified by class and ray, s",
    )
    reid_growth: float = Field(
        default=0.5,
        ge=0,
        description="least growth of a lost instance's ray per second unseen (else its last speed), m/s",
    )
    reid_max_gate: float = Field(
        default=4.0, gt=0, description="largest re-identification radius, m"
    )
    class_votes: int = Field(
        default=3, ge=1, description="repeated votes that flip an instance's class"
    )
    class_switch_margin: float = Field(
        default=0.4,
        ge=0,
        le=1,
        description="a vote this much more confident than the instance flips at once",
    )
    class_mismatch_gate: float = Field(
        default=0.5,
        gt=0,
        le=1,
        description="a detection of another class matches within this fraction of the ray",
    )
    class_mismatch_cost: float = Field(
        default=0.5, ge=0, description="assignment cost added for a class mismatch, m"
    )
    flip_threshold: float = Field(
        default=3 * math.pi / 4,
        gt=math.pi / 2,
        le=math.pi,
        description="a yaw jump beyond this is a 180-degree flip, rad",
    )
    flip_count: int = Field(
        default=5,
        ge=0,
        description="consecutive flips undone before a non-symmetric instance accepts the new yaw",
    )
    # Beyond the paper.
    coast_time: float = Field(
        default=1.0,
        ge=0,
        description="the filter predicts an unseen track this long, then holds it, s",
    )
    lost_cost: float = Field(
        default=0.3, ge=0, description="assignment cost added for a lost instance, m"
    )
    min_hits: int = Field(
        default=3,
        ge=1,
        description="sightings before a new instance is confirmed (shown, rendered)",
    )
    keep_min_hits: int = Field(
        default=5,
        ge=1,
        description="a lost instance with fewer sightings is deleted (a passing false positive)",
    )
    tentative_timeout: float = Field(
        default=0.5, gt=0, description="an unconfirmed instance unseen this long is deleted, s"
    )
    paint_lost_speed: float = Field(
        default=0.1,
        ge=0,
        description="a lost instance last seen moving faster than this is not painted, m/s",
    )
    lost_dynamic_max_age: float | None = Field(
        default=10.0,
        gt=0,
        description="a lost instance last seen moving (paint_lost_speed) is deleted after this, s",
    )
    max_age: float | None = Field(
        default=120.0, gt=0, description="an instance unseen this long is deleted, s (null: never)"
    )
    stale_after: float = Field(
        default=0.5, gt=0, description="a robot silent this long is 'stale', s"
    )
    late_policy: Literal["drop"] = Field(
        default="drop", description="a frame older than its robot's last processed one is dropped"
    )
    dims_alpha: float = Field(
        default=0.2, gt=0, le=1, description="weight of a new detection in the width/length average"
    )
    confidence_alpha: float = Field(
        default=0.3, gt=0, le=1, description="weight of a new detection in the confidence average"
    )
    kalman: KalmanConfig = Field(default_factory=lambda: KalmanConfig())
    patch: PatchConfig = Field(default_factory=lambda: PatchConfig())


def load_mapping_config(name_or_path: str | Path = "default") -> MappingConfig:
    """Load a preset name (``configs/mapping/<name>.yaml``) or a YAML file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return load_config(MappingConfig, p)
    return load_config(MappingConfig, preset_path(str(name_or_path), "mapping"))
