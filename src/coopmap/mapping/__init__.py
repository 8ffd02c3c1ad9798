"""The centralized multi-robot map builder (no ROS): tracking, re-identification,
velocities, the fused map in three modes, the static map reader and map metrics.

Typical use::

    builder = MapBuilder(StaticMap.from_yaml("hall.yaml"), load_mapping_config())
    for frame in frames_of_this_cycle:
        builder.submit(frame)          # RobotFrame: pose, detections, class map
    builder.step(now)                  # one 10 Hz cycle (Algorithm A1)
    builder.instances, builder.render("semantic"), builder.render("occupancy")

Modules by stage of Algorithm A1: association (gating, cost, assignment, doubles),
tracks (robots, birth, existence, merging, deletion), estimation (Kalman filters, axis
and direction of the heading, footprint), class_estimation (class posterior), occupancy
(patches, free space, painting), cycle (when to step: the one policy of node, scenario
run and demo), guard (sanity limits, rate-limited warnings).
"""

from coopmap.mapping.builder import MapBuilder, RenderMode
from coopmap.mapping.config import KalmanConfig, MappingConfig, PatchConfig, load_mapping_config
from coopmap.mapping.cycle import CyclePolicy, StampSync
from coopmap.mapping.instances import Instance, RobotFrame, instances_to_boxes
from coopmap.mapping.metrics import (
    LocalizationAccumulator,
    localization_errors,
    map_scores,
    tracking_frame,
    tracking_metrics,
)
from coopmap.mapping.render import draw_labels, for_display, occupancy_to_grey
from coopmap.mapping.static_map import FREE, OCCUPIED, UNKNOWN, StaticMap

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "CyclePolicy",
    "Instance",
    "KalmanConfig",
    "LocalizationAccumulator",
    "MapBuilder",
    "MappingConfig",
    "PatchConfig",
    "RenderMode",
    "RobotFrame",
    "StampSync",
    "StaticMap",
    "draw_labels",
    "for_display",
    "instances_to_boxes",
    "load_mapping_config",
    "localization_errors",
    "map_scores",
    "occupancy_to_grey",
    "tracking_frame",
    "tracking_metrics",
]
