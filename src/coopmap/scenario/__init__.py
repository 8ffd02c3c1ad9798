"""Multi-robot scenarios: a simulated hall at 10 Hz, detection sources, and the map run.

Modules:
    config: the scenario files (pydantic; ``configs/scenarios/*.yaml``).
    motion: trajectories (static, body-frame velocity commands, waypoints).
    world: the world (hall, robots, actors), its ground truth and LiDAR scans per tick.
    sources: detection sources behind one Protocol: ``oracle`` and ``cnn``.
    recording: ``DetectionRecorder`` / ``ReplaySource``: run a source once, fuse many times.
    run: :func:`run_scenario`, the loop of ``coopmap map`` (simulate, detect, fuse, score).
    observers: what watches a run tick by tick (``RunObserver``; ``GifSink`` for run.gif).
    report: the paper's Table 3 for a run (or merged over runs: paper1 + paper2).

Typical use::

    world = load_scenario("paper1")
    result = run_scenario(world, make_source("oracle"), "out/paper1", observers=[GifSink()])
    result.metrics["map"]["mean_iou"]

    for tick in world.ticks():          # the frame iterator (ROS scenario player)
        for scan in tick.scans:          # per robot: name, stamp, sensor pose, points
            scan.robot, scan.stamp, scan.pose, scan.points
        tick.truth.objects               # ground-truth boxes, map frame
"""

from coopmap.scenario.config import (
    SCENARIO_PRESETS,
    ActorSpec,
    HallSpec,
    RobotSpec,
    ScenarioConfig,
    load_scenario_config,
)
from coopmap.scenario.motion import Trajectory, make_trajectory
from coopmap.scenario.observers import GifSink, RunObserver, TickEvent
from coopmap.scenario.recording import DetectionRecorder, ReplaySource
from coopmap.scenario.report import PAPER_TABLE3, merge_metrics, summary_table, write_report
from coopmap.scenario.run import ScenarioResult, run_scenario
from coopmap.scenario.sources import (
    SOURCES,
    CnnSource,
    DetectionSource,
    OracleConfig,
    OracleSource,
    load_oracle_config,
    make_source,
)
from coopmap.scenario.world import (
    OUTPUT_GEOMETRY,
    GroundTruth,
    RobotScan,
    World,
    WorldTick,
    load_scenario,
)

__all__ = [
    "OUTPUT_GEOMETRY",
    "PAPER_TABLE3",
    "SCENARIO_PRESETS",
    "SOURCES",
    "ActorSpec",
    "CnnSource",
    "DetectionRecorder",
    "DetectionSource",
    "GifSink",
    "GroundTruth",
    "HallSpec",
    "OracleConfig",
    "OracleSource",
    "ReplaySource",
    "RobotScan",
    "RobotSpec",
    "RunObserver",
    "ScenarioConfig",
    "ScenarioResult",
    "TickEvent",
    "Trajectory",
    "World",
    "WorldTick",
    "load_oracle_config",
    "load_scenario",
    "load_scenario_config",
    "make_source",
    "make_trajectory",
    "merge_metrics",
    "run_scenario",
    "summary_table",
    "write_report",
]
