"""Scenario files: the hall, the detection robots, the actors and how they move.

A scenario is one YAML file (``configs/scenarios/<name>.yaml``) validated into
:class:`ScenarioConfig`; unknown keys are rejected at every level and a bad value is
named with its field path. Units: metres, seconds; angles in the files are degrees
(fields ending in ``_deg``), as the paper gives them; the code works in radians.

Motion models (the ``motion`` key of a robot or actor, chosen by ``type``):

* ``static``: stands at ``pose`` = [x, y, yaw_deg].
* ``velocity``: starts at ``pose`` and follows body-frame velocity commands
  ``[vx, vy, wz_deg]`` (m/s, m/s, deg/s) for ``duration`` s each, integrated exactly;
  ``vy`` is sideways motion (mecanum wheels), ``wz`` a turn; ``repeat`` loops the list.
* ``waypoints``: drives along the polyline ``points`` at ``speed`` m/s; ``mode`` ``loop``
  (closes the polygon), ``pingpong`` (back and forth) or ``once`` (stops at the end);
  the heading follows the path plus ``yaw_offset_deg`` (90: the body faces left of the
  path, so it drives sideways to its right), or
  stays at ``fixed_yaw_deg`` when given. ``start_delay`` s of standing first.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from coopmap.classes import CLASS_NAMES, DETECTION_ROBOT_SENSOR_OFFSET, class_by_name
from coopmap.config import StrictModel, load_config, preset_path
from coopmap.errors import ConfigError, ScenarioError

__all__ = [
    "SCENARIO_PRESETS",
    "ActorSpec",
    "EvaluationSpec",
    "HallSpec",
    "MotionSpec",
    "PoseErrorSpec",
    "RobotSpec",
    "ScenarioConfig",
    "StaticMotion",
    "VelocityCommand",
    "VelocityMotion",
    "WaypointMotion",
    "load_scenario_config",
]

SCENARIO_PRESETS: tuple[str, ...] = (
    "paper1",
    "paper2",
    "reid",
    "hall_groups",
    "hall_mix",
    "hall_cross",
    "hall_dock",
    "hall_aisle",
    "hall_shift",
    "hall_charge",
    "hall_pick",
)
"""Scenarios shipped under ``configs/scenarios/``."""

Pose3 = tuple[float, float, float]
"""[x, y, yaw_deg] in the map frame: metres, metres, degrees."""

# Sanity limits: a scenario beyond them would hang or exhaust memory, not run.
MAX_DURATION = 3600.0
"""Longest scenario, simulated s."""
MAX_RATE_HZ = 100.0
"""Highest tick rate, Hz."""
MAX_TICKS = 100_000
"""Most ticks (duration x rate_hz) of one run."""
MAX_HALL_SIZE = 500.0
"""Longest hall side, m."""
MIN_RESOLUTION, MAX_RESOLUTION = 0.01, 1.0
"""Static-map cell size range, m."""
MAX_MAP_CELLS = 25_000_000
"""Most static-map cells (size_x x size_y / resolution^2)."""
MIN_COMMAND_DURATION = 1e-3
"""Shortest velocity command, s (a looping list of shorter ones would never end)."""


class StaticMotion(StrictModel):
    """Standing still at ``pose`` [x, y, yaw_deg]."""

    type: Literal["static"] = "static"
    pose: Pose3


class VelocityCommand(StrictModel):
    """A constant body-frame twist held for ``duration`` s."""

    vx: float = 0.0
    """Forward speed, m/s."""
    vy: float = 0.0
    """Sideways speed (to the left), m/s."""
    wz_deg: float = 0.0
    """Turn rate, deg/s (counter-clockwise)."""
    duration: float = Field(ge=MIN_COMMAND_DURATION, le=MAX_DURATION)


class VelocityMotion(StrictModel):
    """Body-frame velocity commands from a start pose (see the module docstring)."""

    type: Literal["velocity"] = "velocity"
    pose: Pose3
    commands: list[VelocityCommand] = Field(min_length=1, max_length=10_000)
    repeat: bool = True


class WaypointMotion(StrictModel):
    """Driving or walking along a polyline at constant speed."""

    type: Literal["waypoints"] = "waypoints"
    points: list[tuple[float, float]] = Field(min_length=2, max_length=10_000)
    speed: float = Field(gt=0)
    """m/s along the path."""
    mode: Literal["loop", "pingpong", "once"] = "loop"
    yaw_offset_deg: float = 0.0
    """Heading = path direction + this (90: moving sideways to the right of the heading)."""
    fixed_yaw_deg: float | None = None
    """Keep this heading instead of following the path (mecanum bases)."""
    start_delay: float = Field(default=0.0, ge=0)

    @model_validator(mode="after")
    def _distinct(self) -> WaypointMotion:
        for k in range(len(self.points) - 1):
            if math.dist(self.points[k], self.points[k + 1]) < 1e-6:
                raise ValueError(f"points {k} and {k + 1} coincide at {self.points[k]}")
        return self


MotionSpec = Annotated[StaticMotion | VelocityMotion | WaypointMotion, Field(discriminator="type")]


class RobotSpec(StrictModel):
    """A detection robot: an RB-Kairos with a LiDAR at its front (DESIGN.md §1)."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    motion: MotionSpec
    variant: str = "arm_folded"
    lidar: str = "xt32"
    """LiDAR preset name or YAML file (``coopmap.sim.lidar.lidar_profile``)."""
    sensor_height: float = Field(default=0.5, gt=0)
    """Height of the LiDAR above the floor, m."""
    sensor_offset: float = DETECTION_ROBOT_SENSOR_OFFSET
    """The LiDAR's distance ahead of the base centre, m."""


class ActorSpec(StrictModel):
    """A labelled object of the scene: a person, a robot or a movable object."""

    name: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    class_name: str
    """One of the 14 class names (``coopmap.classes``)."""
    motion: MotionSpec
    variant: str | None = None
    """Asset variant (None: drawn from the seed); people: walk, stand or carry."""
    shape: int | None = Field(default=None, ge=0, le=7)
    """Body shape of a person (0..7; None: drawn from the seed)."""
    gait_cycle: float = Field(default=1.3, gt=0)
    """Walking people: distance of one full gait cycle (two steps), m."""
    seed: int | None = None
    """Asset seed (None: derived from the scenario seed and the actor's index)."""

    @field_validator("class_name")
    @classmethod
    def _known_class(cls, v: str) -> str:
        if v not in CLASS_NAMES:
            raise ValueError(f"unknown class {v!r}; expected one of {', '.join(CLASS_NAMES)}")
        return v

    @property
    def class_id(self) -> int:
        return class_by_name(self.class_name).id


class HallSpec(StrictModel):
    """The static hall (walls, racks, optional pillars) from ``coopmap.sim.assets.make_hall``."""

    size_x: float = Field(default=20.0, ge=8.0, le=MAX_HALL_SIZE)
    size_y: float = Field(default=20.0, ge=8.0, le=MAX_HALL_SIZE)
    centre: tuple[float, float] = (0.0, 0.0)
    """Map-frame centre of the hall, m."""
    seed: int = 0
    """Layout seed (rack loads, wall height)."""
    pillars: bool = False
    """Keep the hall's pillars that stay 1 m clear of every trajectory."""
    resolution: float = Field(default=10 / 152, ge=MIN_RESOLUTION, le=MAX_RESOLUTION)
    """Static-map cell, m (the paper's 10/152 m)."""

    @model_validator(mode="after")
    def _map_cells(self) -> HallSpec:
        cells = (self.size_x / self.resolution) * (self.size_y / self.resolution)
        if cells > MAX_MAP_CELLS:
            raise ValueError(
                f"a {self.size_x:g} x {self.size_y:g} m hall at {self.resolution:g} m cells has "
                f"{cells:.3g} cells, more than {MAX_MAP_CELLS:.3g}; use coarser cells"
            )
        return self


class EvaluationSpec(StrictModel):
    """When a run is scored and drawn."""

    warmup: float = Field(default=1.0, ge=0)
    """Snapshots before this time (s) are not scored (the map is still filling)."""
    map_every: int = Field(default=2, ge=1)
    """Score the fused map every this many ticks."""
    gif_every: int = Field(default=5, ge=1)
    """One GIF frame every this many ticks."""
    match_distance: float = Field(default=1.0, gt=0)
    """Largest instance-to-object distance that counts as a match (localisation, MOT), m."""


class PoseErrorSpec(StrictModel):
    """Error of the robots' own poses, as a localisation (AMCL-like) reports them.

    Off by default. With ``enabled`` every robot reports its sensor pose plus white noise
    (``sigma_xy`` m per axis, ``sigma_yaw_deg``) and a slow drift (a sum of three
    sinusoids per axis with periods of ``drift_period`` s and 0.6 and 0.37 times it,
    amplitude ``drift_xy`` m and ``drift_yaw_deg``), seeded by ``seed`` (None: the
    scenario's) and the robot's index. The LiDAR scans are cast from the true pose.
    """

    enabled: bool = False
    sigma_xy: float = Field(default=0.03, ge=0, le=1.0)
    """White noise of x and y, m."""
    sigma_yaw_deg: float = Field(default=1.0, ge=0, le=10.0)
    """White noise of the yaw, degrees."""
    drift_xy: float = Field(default=0.05, ge=0, le=2.0)
    """Amplitude of the slow drift of x and y, m."""
    drift_yaw_deg: float = Field(default=0.5, ge=0, le=10.0)
    """Amplitude of the slow drift of the yaw, degrees."""
    drift_period: float = Field(default=30.0, gt=0, le=1e4)
    """Longest period of the drift, s."""
    seed: int | None = None


class ScenarioConfig(StrictModel):
    """One scenario (``configs/scenarios/<name>.yaml``)."""

    name: str
    description: str = ""
    duration: float = Field(default=25.0, gt=0, le=MAX_DURATION)
    """Simulated seconds."""
    rate_hz: float = Field(default=10.0, gt=0, le=MAX_RATE_HZ)
    """Tick rate (the LiDAR and the map builder run at 10 Hz)."""
    seed: int = 0
    """Seed of the assets, LiDAR noise and the oracle's noise."""
    hall: HallSpec = Field(default_factory=lambda: HallSpec())
    robots: list[RobotSpec] = Field(min_length=1, max_length=32)
    actors: list[ActorSpec] = Field(default_factory=list, max_length=1000)
    evaluation: EvaluationSpec = Field(default_factory=lambda: EvaluationSpec())
    pose_error: PoseErrorSpec = Field(default_factory=lambda: PoseErrorSpec())
    """The robots' localisation error (off by default)."""

    @model_validator(mode="after")
    def _unique_names(self) -> ScenarioConfig:
        names = [r.name for r in self.robots] + [a.name for a in self.actors]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"robot and actor names must be unique, repeated: {dup}")
        ticks = self.duration * self.rate_hz
        if ticks > MAX_TICKS:
            raise ValueError(
                f"duration {self.duration:g} s at rate_hz {self.rate_hz:g} is {ticks:.3g} ticks, "
                f"more than {MAX_TICKS}"
            )
        return self

    @property
    def dt(self) -> float:
        """Tick period, s."""
        return 1.0 / self.rate_hz


def load_scenario_config(name_or_path: str | Path) -> ScenarioConfig:
    """A shipped scenario by name (``paper1``, ``paper2``, ``reid``, ...), a random hall
    (``random:<seed>``, :mod:`coopmap.scenario.procedural`) or a YAML file.

    Raises:
        ScenarioError: neither a shipped name, a ``random:<seed>`` nor an existing YAML
            file.
        ConfigError: the file is invalid (names the file, field and value).
    """
    key = str(name_or_path)
    if key in SCENARIO_PRESETS:
        return load_config(ScenarioConfig, preset_path(key, "scenarios"))
    from coopmap.scenario.procedural import parse_random_name, random_scenario

    seed = parse_random_name(key)
    if seed is not None:
        return random_scenario(seed)
    path = Path(key)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"scenario file {path} does not exist")
        return load_config(ScenarioConfig, path)
    raise ScenarioError(
        f"unknown scenario {key!r}; expected one of {', '.join(SCENARIO_PRESETS)}, "
        f"random:<seed> or a .yaml file"
    )
