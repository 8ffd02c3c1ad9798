"""The scenario player: a simulated hall published as ROS topics, like Gazebo for the authors.

Steps a :mod:`coopmap.scenario` world at its tick (10 Hz), or plays a pre-simulated tick
file (``.npz``, :func:`save_ticks`; ``coopmap ros ticks``), and publishes per robot:

* ``/<robot>/points``: sensor_msgs/PointCloud2, sensor-data QoS, frame ``<robot>/sensor``;
* ``/<robot>/pose``: geometry_msgs/PoseStamped, the sensor's planar pose in ``map``;
* ``/<robot>/oracle/detections`` (PoseArray) and ``/<robot>/oracle/segmentation``
  (Image mono8), only with ``oracle: true``: the scenario's oracle detection source, in
  the detector's encodings, for detector nodes in ``source: oracle`` mode;

and ``/clock`` (rosgraph_msgs/Clock) with the simulated time; every message of a tick
carries the tick's stamp. A tick goes out when its time has come (``rate``: 1 = real
time) or, when simulating is slower than that, as soon as it is simulated: simulated
time then runs slower than the wall clock, and ``use_sim_time`` nodes follow it.

Parameters: ``scenario`` (name, YAML path or tick file), ``rate``, ``duration`` (s of
simulated time; 0 = the scenario's own), ``oracle``, ``seed``, ``start_delay`` (wall s
before the first tick), ``wait_for_graph`` (also wait, up to ``wait_timeout`` s, until
every robot's input and output topics have subscribers and /map a publisher),
``exit_when_done`` (shut down after the last tick).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, PointCloud2

from coopmap.boxes import Boxes
from coopmap.errors import ScenarioError
from coopmap.geometry import Pose2D
from coopmap.ros import qos
from coopmap.ros.convert import (
    class_map_to_image,
    detections_to_pose_array,
    pose2d_to_pose_stamped,
    sec_to_stamp,
)

__all__ = [
    "PlayerNode",
    "RobotTick",
    "Tick",
    "load_ticks",
    "save_ticks",
    "scenario_robots",
    "scenario_static_map",
    "scenario_ticks",
]


@dataclass(frozen=True)
class RobotTick:
    """One robot at one tick.

    Attributes:
        pose: the sensor's planar pose in the map frame, m / rad.
        points: (N, 4) float32 scan in the sensor frame, m (x, y, z, intensity).
        oracle: the oracle detection source's (Boxes in the sensor frame, (h, w) uint8
            class map), or None when not asked for.
    """

    pose: Pose2D
    points: np.ndarray
    oracle: tuple[Boxes, np.ndarray] | None = None


@dataclass(frozen=True)
class Tick:
    """The world at one stamp (s): every robot's pose, scan and oracle detections."""

    stamp: float
    robots: dict[str, RobotTick]


def scenario_ticks(
    scenario: str, duration: float = 0.0, oracle: bool = False, seed: int = 0
) -> tuple[list[str], float, Iterator[Tick]]:
    """Open a scenario (name, YAML path, or a ``.npz`` tick file) and iterate its ticks.

    Returns:
        (robot names, tick period s, an iterator of :class:`Tick`).
    """
    if scenario.endswith(".npz"):
        robots, dt, ticks = load_ticks(scenario)
        if duration > 0:
            ticks = _until(ticks, duration)
        return robots, dt, ticks
    from coopmap.scenario import load_scenario, make_source

    world = load_scenario(scenario, seed=seed or None, duration=duration or None)
    source = make_source("oracle") if oracle else None

    def world_ticks() -> Iterator[Tick]:
        for tick in world.ticks():
            yield Tick(
                tick.stamp,
                {
                    s.robot: RobotTick(s.pose, s.points, source.detect(s) if source else None)
                    for s in tick.scans
                },
            )

    return world.robot_names, world.dt, world_ticks()


def scenario_robots(scenario: str) -> tuple[list[str], tuple[int, int]]:
    """The robot names of a scenario and the (rows, cols) of its oracle class maps."""
    if scenario.endswith(".npz"):
        data = _open_ticks(scenario)
        maps = data["class_maps"]
        return [str(r) for r in data["robots"]], (
            (int(maps.shape[1]), int(maps.shape[2])) if len(maps) else (0, 0)
        )
    from coopmap.scenario import OUTPUT_GEOMETRY, load_scenario_config

    return [r.name for r in load_scenario_config(scenario).robots], OUTPUT_GEOMETRY.shape


def scenario_static_map(scenario: str, seed: int = 0) -> Any:
    """The hall's :class:`~coopmap.mapping.StaticMap` of a scenario or tick file (or None)."""
    if scenario.endswith(".npz"):
        from coopmap.mapping import StaticMap

        data = _open_ticks(scenario)
        if "static_occupancy" not in data:
            return None
        return StaticMap(
            data["static_occupancy"],
            float(data["static_resolution"]),
            tuple(float(v) for v in data["static_origin"]),  # type: ignore[arg-type]
        )
    from coopmap.scenario import load_scenario

    return load_scenario(scenario, seed=seed or None).static_map


def _open_ticks(path: str | Path) -> Any:
    try:
        data = np.load(path)
    except (OSError, ValueError) as err:
        raise ScenarioError(f"{path} is not a coopmap tick file: {err}") from None
    missing = {"robots", "dt", "stamps", "poses", "points"} - set(data.files)
    if missing:
        raise ScenarioError(f"{path} is not a coopmap tick file: no {sorted(missing)}")
    return data


def _until(ticks: Iterator[Tick], duration: float) -> Iterator[Tick]:
    t0 = None
    for tick in ticks:
        t0 = tick.stamp if t0 is None else t0
        if tick.stamp - t0 >= duration - 1e-9:
            return
        yield tick


def save_ticks(
    path: str | Path, robots: list[str], dt: float, ticks: list[Tick], static_map: Any = None
) -> Path:
    """Write ticks to a ``.npz`` file the player can play (a pre-simulated run).

    Playing a file keeps the player at 10 Hz however slow the LiDAR simulation is, and
    gives tests the exact inputs the nodes see. ``static_map`` (a StaticMap) is stored
    along for the map builder.
    """
    n_r = len(robots)
    points, point_off, boxes, box_off, class_maps = [], [0], [], [0], []
    for tick in ticks:
        for r in robots:
            rt = tick.robots[r]
            points.append(np.asarray(rt.points, np.float32).reshape(-1, 4))
            point_off.append(point_off[-1] + len(points[-1]))
            if rt.oracle is not None:
                b, cm = rt.oracle
                boxes.append(b.to_rows(with_score=True))
                class_maps.append(np.asarray(cm, np.uint8))
            else:
                boxes.append(np.zeros((0, 9)))
            box_off.append(box_off[-1] + len(boxes[-1]))
    have_oracle = len(class_maps) == len(ticks) * n_r and n_r > 0
    extra = {}
    if static_map is not None:
        extra = {
            "static_occupancy": static_map.occupancy,
            "static_resolution": np.float64(static_map.resolution),
            "static_origin": np.array(static_map.origin, np.float64),
        }
    out = Path(path)
    np.savez_compressed(
        out,
        robots=np.array(robots),
        dt=np.float64(dt),
        stamps=np.array([t.stamp for t in ticks], np.float64),
        poses=np.array(
            [[t.robots[r].pose.as_tuple() for r in robots] for t in ticks], np.float64
        ).reshape(-1, n_r, 3),
        points=np.concatenate(points) if points else np.zeros((0, 4), np.float32),
        point_offsets=np.array(point_off, np.int64),
        boxes=np.concatenate(boxes) if boxes else np.zeros((0, 9)),
        box_offsets=np.array(box_off, np.int64),
        class_maps=np.stack(class_maps) if have_oracle else np.zeros((0, 1, 1), np.uint8),
        **extra,
    )
    return out


def load_ticks(path: str | Path) -> tuple[list[str], float, Iterator[Tick]]:
    """Read a tick file written by :func:`save_ticks`: (robots, dt, iterator of ticks)."""
    data = _open_ticks(path)
    robots = [str(r) for r in data["robots"]]
    dt = float(data["dt"])

    def ticks() -> Iterator[Tick]:
        stamps, poses, points, p_off = (
            data["stamps"],
            data["poses"],
            data["points"],
            data["point_offsets"],
        )
        boxes, b_off, class_maps = data["boxes"], data["box_offsets"], data["class_maps"]
        for t, stamp in enumerate(stamps):
            robot_ticks = {}
            for j, r in enumerate(robots):
                k = t * len(robots) + j
                oracle = None
                if len(class_maps):
                    oracle = (
                        Boxes.from_rows(boxes[b_off[k] : b_off[k + 1]], with_score=True),
                        class_maps[k],
                    )
                robot_ticks[r] = RobotTick(
                    Pose2D(*poses[t, j]), points[p_off[k] : p_off[k + 1]], oracle
                )
            yield Tick(float(stamp), robot_ticks)

    return robots, dt, ticks()


class PlayerNode(Node):
    """Publishes a scenario's scans, poses, oracle detections and /clock."""

    def __init__(
        self,
        ticks: tuple[list[str], float, Iterator[Tick]] | None = None,
        **parameter_overrides: Any,
    ) -> None:
        from rclpy.clock import Clock as RclClock
        from rclpy.clock import ClockType
        from rclpy.parameter import Parameter

        overrides = [Parameter(k, value=v) for k, v in parameter_overrides.items()]
        super().__init__("scenario_player", parameter_overrides=overrides)
        scenario = str(self.declare_parameter("scenario", "paper1").value)
        self.rate = float(self.declare_parameter("rate", 1.0).value)
        duration = float(self.declare_parameter("duration", 0.0).value)
        self.oracle = bool(self.declare_parameter("oracle", False).value)
        seed = int(self.declare_parameter("seed", 0).value)
        start_delay = float(self.declare_parameter("start_delay", 1.0).value)
        self.exit_when_done = bool(self.declare_parameter("exit_when_done", True).value)
        self.wait_for_graph = bool(self.declare_parameter("wait_for_graph", False).value)
        self.wait_timeout = float(self.declare_parameter("wait_timeout", 30.0).value)
        if self.rate <= 0:
            raise ScenarioError(f"parameter rate must be > 0, got {self.rate}")

        self.robots, self.dt, self.ticks = ticks or scenario_ticks(
            scenario, duration, self.oracle, seed
        )
        self.pub_clock = self.create_publisher(Clock, "/clock", qos.CLOCK)
        self.pub_points = {
            r: self.create_publisher(PointCloud2, f"/{r}/points", qos.SENSOR) for r in self.robots
        }
        self.pub_pose = {
            r: self.create_publisher(PoseStamped, f"/{r}/pose", qos.RELIABLE) for r in self.robots
        }
        self.pub_oracle = {
            r: (
                self.create_publisher(PoseArray, f"/{r}/oracle/detections", qos.RELIABLE),
                self.create_publisher(Image, f"/{r}/oracle/segmentation", qos.RELIABLE),
            )
            for r in (self.robots if self.oracle else [])
        }
        self.done = False
        self.published = 0
        self._wall_start = time.monotonic() + start_delay
        self._t0: float | None = None
        self._timer = self.create_timer(
            min(0.02, self.dt / self.rate / 2),
            self._on_timer,
            clock=RclClock(clock_type=ClockType.STEADY_TIME),
        )
        self._next: Tick | None = None
        self.get_logger().info(
            f"playing {scenario!r}: robots {self.robots}, tick {self.dt:g} s, rate {self.rate:g}"
        )

    def graph_ready(self) -> bool:
        """Every robot's input topic and its detector's outputs have a subscriber, and /map
        has a publisher (detectors and map builder are up and discovered)."""
        inputs = [f"/{r}/oracle/detections" if self.oracle else f"/{r}/points" for r in self.robots]
        outputs = [f"/{r}/{kind}" for r in self.robots for kind in ("detections", "segmentation")]
        return (
            all(self.count_subscribers(t) > 0 for t in inputs + outputs)
            and self.count_publishers("/map") > 0
        )

    def _on_timer(self) -> None:
        """Publish the next tick once its wall time has come (ticks never pile up)."""
        if self.done or time.monotonic() < self._wall_start:
            return
        if self.wait_for_graph and self._t0 is None:
            if self.graph_ready():  # give the other nodes' own matching a moment too
                self.wait_for_graph = False
                self._wall_start = time.monotonic() + 0.5
            elif time.monotonic() > self._wall_start + self.wait_timeout:
                self.get_logger().warning(
                    f"graph not ready after {self.wait_timeout:g} s; playing anyway"
                )
                self.wait_for_graph = False
            return
        if self._next is None:
            self._next = next(self.ticks, None)
            if self._next is None:
                self._finish()
                return
        if self._t0 is None:
            self._t0 = self._next.stamp
            self._wall_start = time.monotonic()
        due = self._wall_start + (self._next.stamp - self._t0) / self.rate
        if time.monotonic() < due:
            return
        self.publish_tick(self._next)
        self._next = None

    def publish_tick(self, tick: Tick) -> None:
        """Publish /clock, then every robot's pose, oracle detections and cloud."""
        from coopmap.io.pointcloud2 import array_to_pointcloud2

        stamp = sec_to_stamp(tick.stamp)
        self.pub_clock.publish(Clock(clock=stamp))
        for robot, rt in tick.robots.items():
            frame = f"{robot}/sensor"
            self.pub_pose[robot].publish(pose2d_to_pose_stamped(rt.pose, stamp, "map"))
            if self.oracle and rt.oracle is not None:
                boxes, class_map = rt.oracle
                det_pub, seg_pub = self.pub_oracle[robot]
                det_pub.publish(detections_to_pose_array(rt.pose, boxes, stamp, frame))
                seg_pub.publish(class_map_to_image(class_map, stamp, frame))
            self.pub_points[robot].publish(array_to_pointcloud2(rt.points, frame, stamp))
        self.published += 1

    def _finish(self) -> None:
        self.done = True
        self._timer.cancel()
        self.get_logger().info(f"scenario done after {self.published} ticks")

    def finished(self) -> bool:
        """True once the last tick went out and the node should exit (``exit_when_done``)."""
        return self.done and self.exit_when_done


def main(args: list[str] | None = None) -> None:
    """Run the player until the scenario ends or Ctrl-C (``--ros-args -p scenario:=paper1``)."""
    from coopmap.ros import spin_node

    spin_node(PlayerNode, args)


if __name__ == "__main__":
    import sys

    main(sys.argv)
