"""The multi-robot world: a static hall, detection robots and actors, stepped at 10 Hz.

:class:`World` turns a :class:`~coopmap.scenario.config.ScenarioConfig` into meshes and
trajectories and answers, for any stamp t:

1. :meth:`World.truth`: the ground truth — every labelled body's map-frame box (class,
   id, dims, pose, velocity), its mesh placed in the world, and a walking person's
   articulated pose at the gait phase reached by the distance walked;
2. :meth:`World.scan`: one detection robot's LiDAR turn, cast by the simulator's
   Embree ray caster (:class:`coopmap.sim.lidar.RayCaster`) against the hall and every
   other body (the robot's own body is left out of its own scan), with the profile's
   range noise; plus what the robot actually sees: the objects with at least
   ``MIN_CELLS`` (15) occupied BEV cells in its region, their sensor-frame boxes, and
   their full top-down footprints as a class map on the 152 x 152 output grid;
3. :meth:`World.gt_semantic`: the ground-truth semantic map on the static map's grid
   (every object's full footprint, topmost surface wins).

:meth:`World.ticks` iterates all of it tick by tick (the frame iterator the map run and
the ROS scenario player consume). The static map (the hall's walls and racks
rasterised at 10/152 m) is :attr:`World.static_map`.

Frames: map frame = the hall's frame (REP-103, z = 0 on the floor); a robot's sensor
frame sits ``sensor_offset`` ahead of its base centre and ``sensor_height`` above the
floor, x forward.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes, footprint_polygon
from coopmap.classes import CLASSES, DETECTION_ROBOT_ID
from coopmap.errors import ScenarioError
from coopmap.geometry import Pose2D
from coopmap.mapping.static_map import FREE, OCCUPIED, UNKNOWN, StaticMap
from coopmap.scenario.config import (
    ActorSpec,
    RobotSpec,
    ScenarioConfig,
    load_scenario_config,
)
from coopmap.scenario.motion import StaticTrajectory, Trajectory, make_trajectory
from coopmap.sim.labels import MIN_CELLS, footprint_maps, occupied_cells
from coopmap.sim.lidar import LidarProfile, RayCaster, lidar_profile

__all__ = [
    "OUTPUT_GEOMETRY",
    "Body",
    "GroundTruth",
    "RobotScan",
    "World",
    "WorldTick",
    "load_scenario",
]

OUTPUT_GEOMETRY = BEVGeometry().downsampled(4)
"""The network's output grid: 152 x 152 cells over x [0, 10), y [-5, 5) of the sensor frame."""
_PHASE_BINS = 24  # walking-phase quantisation of the cached person meshes
_WALL_T = 0.25  # wall thickness of coopmap.sim.assets.hall


@dataclass(eq=False)
class Body:
    """One labelled thing that can move: a detection robot or an actor.

    Attributes:
        name: unique name from the scenario.
        class_id: 0..13.
        world_id: instance id in the world (1..), the scans' point ids.
        trajectory: map-frame motion of the body's centre.
        is_detection_robot: a robot of the scenario's ``robots`` list (it scans).
        walking: a person whose mesh follows the gait phase.
    """

    name: str
    class_id: int
    world_id: int
    trajectory: Trajectory
    is_detection_robot: bool
    walking: bool
    asset_seed: int
    variant: str
    shape: int | None
    gait_cycle: float
    _meshes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float]]] = (
        field(default_factory=dict)
    )

    def mesh(
        self, t: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float]]:
        """Object-frame (V, 3) float64 vertices, (F, 3) int64 faces, (F,) reflectivity, dims.

        A walking person's mesh is the gait phase reached at ``t`` (cached in
        ``_PHASE_BINS`` phases per cycle); every other body has one mesh.
        """
        key = 0
        if self.walking:
            key = int(self.phase(t) * _PHASE_BINS) % _PHASE_BINS
        if key not in self._meshes:
            from coopmap.sim.assets import make_asset, make_person

            rng = np.random.default_rng(self.asset_seed)
            if self.class_id == 0:
                phase = (key + 0.5) / _PHASE_BINS if self.walking else None
                asset = make_person(rng, shape=self.shape, phase=phase, pose=self.variant)
            else:
                asset = make_asset(self.class_id, rng, self.variant)
            self._meshes[key] = (
                np.asarray(asset.mesh.vertices, np.float64),
                np.asarray(asset.mesh.faces, np.int64),
                np.asarray(asset.reflectivity, np.float32),
                asset.dims,
            )
        return self._meshes[key]

    def phase(self, t: float) -> float:
        """Walking-cycle phase in [0, 1) at ``t``: distance walked / gait cycle length."""
        return (self.trajectory.distance(t) / self.gait_cycle) % 1.0 if self.walking else 0.0


@dataclass(eq=False)
class GroundTruth:
    """The world at one stamp, map frame.

    Attributes:
        stamp: s.
        objects: every body's box ``[x, y, z, w, l, h, yaw]`` (z = centre height above
            the floor), ``ids`` = world ids, ``cls``, score 1, frame "map".
        names: (N,) body names, in ``objects`` order.
        velocity: (N, 2) float64 map-frame velocity, m/s.
        is_detection_robot: (N,) bool.
        phase: (N,) float64 walking phase of people (0 for others).
        vertices: per body (V, 3) float64 world-frame mesh vertices, m.
        faces: per body (F, 3) int64 faces.
        reflectivity: per body (F,) float32.
    """

    stamp: float
    objects: Boxes
    names: list[str]
    velocity: np.ndarray
    is_detection_robot: np.ndarray
    phase: np.ndarray
    vertices: list[np.ndarray]
    faces: list[np.ndarray]
    reflectivity: list[np.ndarray]

    def index(self, name: str) -> int:
        """Row of body ``name`` in :attr:`objects`."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ScenarioError(f"no body named {name!r}; have {self.names}") from None


@dataclass(eq=False)
class RobotScan:
    """One detection robot's LiDAR turn and what it truly sees.

    Attributes:
        robot: the robot's name.
        stamp: s.
        pose: the sensor frame in the map frame (x, y, yaw), m / rad.
        points: (N, 4) float32 ``[x, y, z, intensity]``, sensor frame, m.
        point_ids: (N,) int32 world id of the body each point hit (-1 hall).
        visible: sensor-frame boxes of the bodies with >= ``MIN_CELLS`` occupied BEV
            cells (z = centre height in the sensor frame); ``ids`` = world ids.
        num_cells: (K,) int64 occupied BEV cells of each visible body.
        class_map: (152, 152) uint8 full footprints of the visible bodies (class id + 1)
            on :attr:`geometry`, the oracle's segmentation (None when not asked for).
        geometry: grid of :attr:`class_map` (sensor frame).
    """

    robot: str
    stamp: float
    pose: Pose2D
    points: np.ndarray
    point_ids: np.ndarray
    visible: Boxes
    num_cells: np.ndarray
    class_map: np.ndarray | None
    geometry: BEVGeometry = OUTPUT_GEOMETRY


@dataclass(eq=False)
class WorldTick:
    """One tick: the ground truth and every detection robot's scan, robots in order."""

    index: int
    stamp: float
    truth: GroundTruth
    scans: list[RobotScan]

    def visible_ids(self) -> set[int]:
        """World ids seen by at least one robot this tick."""
        return {int(i) for s in self.scans for i in s.visible.ids}


def _place(vertices: np.ndarray, pose: Pose2D) -> np.ndarray:
    out = np.array(vertices, dtype=np.float64)
    out[:, :2] = pose.apply(out[:, :2])
    return out


def _sensor_matrix(pose: Pose2D, height: float) -> np.ndarray:
    """(4, 4) world <- sensor for a planar sensor pose at ``height`` m."""
    m = np.eye(4)
    m[:2, :2] = pose.matrix()[:2, :2]
    m[:3, 3] = (pose.x, pose.y, height)
    return m


class World:
    """A scenario's world (see the module docstring).

    Args:
        config: the scenario.
        seed: overrides ``config.seed`` (assets, LiDAR noise); None keeps it.
        check: raise :class:`ScenarioError` when a trajectory leaves the hall or two
            bodies collide (sampled every tick over ``config.duration``).
    """

    def __init__(self, config: ScenarioConfig, seed: int | None = None, check: bool = True) -> None:
        self.config = config
        self.seed = int(config.seed if seed is None else seed)
        self.dt = config.dt
        self.bodies: list[Body] = []
        self.robot_specs: list[RobotSpec] = list(config.robots)
        self.profiles: list[LidarProfile] = [lidar_profile(r.lidar) for r in config.robots]
        specs: list[RobotSpec | ActorSpec] = [*config.robots, *config.actors]
        for spec in specs:
            self._add_body(spec)
        self._build_hall()
        self.static_map = self._rasterise_static_map()
        if check:
            self.check()

    # construction ---------------------------------------------------------------------
    def _add_body(self, spec: RobotSpec | ActorSpec) -> None:
        """A body for a detection robot (an RB-Kairos) or an actor; the asset's random
        choices come from the actor's seed, else from (scenario seed, body index)."""
        from coopmap.sim.assets import variants

        k = len(self.bodies)
        robot = isinstance(spec, RobotSpec)
        shape: int | None
        if isinstance(spec, RobotSpec):
            class_id, seed, shape, gait = DETECTION_ROBOT_ID, None, None, 1.0
        else:
            class_id, seed, shape, gait = spec.class_id, spec.seed, spec.shape, spec.gait_cycle
        traj = make_trajectory(spec.motion)
        asset_seed = (
            int(seed)
            if seed is not None
            else int(np.random.SeedSequence([self.seed, 7, k]).generate_state(1)[0])
        )
        names = variants(class_id)
        variant = spec.variant
        if variant is None:
            if class_id == 0:  # people stand still or walk
                variant = "stand" if isinstance(traj, StaticTrajectory) else "walk"
            else:
                variant = names[np.random.default_rng(asset_seed + 1).integers(len(names))]
        if variant not in names:
            raise ScenarioError(
                f"{spec.name}: unknown variant {variant!r} of {CLASSES[class_id].name}; "
                f"expected one of {', '.join(names)}"
            )
        if class_id == 0 and shape is None:
            shape = int(np.random.default_rng(asset_seed + 2).integers(8))
        walking = class_id == 0 and variant in ("walk", "carry")
        self.bodies.append(
            Body(spec.name, class_id, k + 1, traj, robot, walking, asset_seed, variant, shape, gait)
        )

    def _build_hall(self) -> None:
        """The hall's meshes in the map frame and its obstacle footprints."""
        from coopmap.sim.assets import make_hall

        h = self.config.hall
        rng = np.random.default_rng(h.seed)
        centre = Pose2D(h.centre[0], h.centre[1], 0.0)
        keep_clear = self._swept_area(grow=1.0) if h.pillars else None
        self.static_parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.obstacles: list[Polygon] = []
        for asset in make_hall(rng, size_x=h.size_x, size_y=h.size_y):
            v = _place(np.asarray(asset.mesh.vertices), centre)
            f = np.asarray(asset.mesh.faces, np.int64)
            foot = shapely.MultiPoint(v[:, :2]).convex_hull
            if asset.name == "hall/pillar" and (keep_clear is None or foot.intersects(keep_clear)):
                continue
            self.static_parts.append((v, f, np.asarray(asset.reflectivity, np.float32)))
            if asset.name != "hall/floor":
                self.obstacles.append(foot)
        # one mesh for the whole hall: fewer geometries per ray-casting scene
        offsets = np.cumsum([0] + [len(v) for v, _, _ in self.static_parts[:-1]])
        self._static_mesh = (
            np.concatenate([v for v, _, _ in self.static_parts]).astype(np.float32),
            np.concatenate(
                [f + o for (_, f, _), o in zip(self.static_parts, offsets, strict=True)]
            ),
            np.concatenate([r for _, _, r in self.static_parts]),
        )
        self.inner = shapely.geometry.box(
            h.centre[0] - h.size_x / 2, h.centre[1] - h.size_y / 2,
            h.centre[0] + h.size_x / 2, h.centre[1] + h.size_y / 2,
        )  # fmt: skip

    def _swept_area(self, grow: float) -> Polygon:
        """Union of every body's footprint (grown by ``grow`` m) over the scenario's duration."""
        polys = []
        for t in np.arange(0.0, self.config.duration + 1e-9, 0.5):
            for b in self.bodies:
                polys.append(
                    footprint_polygon(CLASSES[b.class_id].dims, b.trajectory.pose(float(t)), grow)
                )
        return shapely.union_all(polys)

    def _rasterise_static_map(self) -> StaticMap:
        """The hall's walls and racks on a map_server grid of ``hall.resolution`` cells.

        The map covers the hall with its walls; a cell is occupied when its centre lies
        within half a cell of an obstacle's footprint, free otherwise; as in a SLAM map,
        cells deeper than 1.5 cells inside a wall or rack (never seen by a LiDAR) are
        unknown (-1).
        """
        h = self.config.hall
        res = h.resolution
        x0, y0 = h.centre[0] - h.size_x / 2 - _WALL_T, h.centre[1] - h.size_y / 2 - _WALL_T
        cols = math.ceil((h.size_x + 2 * _WALL_T) / res)
        rows = math.ceil((h.size_y + 2 * _WALL_T) / res)
        smap = StaticMap(np.full((rows, cols), FREE, np.int8), res, (x0, y0, 0.0))
        xy = smap.cell_centres()
        solid = shapely.union_all(self.obstacles).buffer(res / 2, join_style="mitre")
        occ = shapely.contains_xy(solid, xy[..., 0], xy[..., 1])
        smap.occupancy[occ] = OCCUPIED
        inner = shapely.union_all(self.obstacles).buffer(-1.5 * res, join_style="mitre")
        smap.occupancy[shapely.contains_xy(inner, xy[..., 0], xy[..., 1])] = UNKNOWN
        return smap

    def check(self) -> None:
        """Raise ScenarioError when a body leaves the hall, enters a wall or rack, or
        overlaps another body at some tick of the scenario."""
        obstacles = shapely.union_all(self.obstacles) if self.obstacles else Polygon()
        for k in range(round(self.config.duration / self.dt) + 1):
            t = k * self.dt
            feet = [footprint_polygon(self._dims(b, t), b.trajectory.pose(t)) for b in self.bodies]
            for b, f in zip(self.bodies, feet, strict=True):
                if not self.inner.contains(f):
                    raise ScenarioError(
                        f"{b.name} leaves the hall at t = {t:.1f} s (pose {b.trajectory.pose(t)})"
                    )
                if f.intersects(obstacles):
                    raise ScenarioError(
                        f"{b.name} runs into the hall's walls or racks at t = {t:.1f} s"
                    )
            for i in range(len(feet)):
                for j in range(i + 1, len(feet)):
                    if feet[i].intersects(feet[j]):
                        raise ScenarioError(
                            f"{self.bodies[i].name} and {self.bodies[j].name} collide at t = {t:.1f} s"
                        )

    def _dims(self, body: Body, t: float) -> tuple[float, float, float]:
        return body.mesh(t)[3]

    # queries --------------------------------------------------------------------------
    @property
    def robot_names(self) -> list[str]:
        """The detection robots' names, in scenario order."""
        return [r.name for r in self.robot_specs]

    @property
    def num_ticks(self) -> int:
        """Ticks in ``config.duration`` (t = 0, dt, ...)."""
        return round(self.config.duration / self.dt)

    def sensor_pose(self, robot: int, t: float) -> Pose2D:
        """Map-frame pose of robot ``robot``'s (index) sensor frame at ``t``."""
        spec = self.robot_specs[robot]
        return self.bodies[robot].trajectory.pose(t) @ Pose2D(spec.sensor_offset, 0.0, 0.0)

    def truth(self, t: float) -> GroundTruth:
        """Ground truth at ``t`` (see :class:`GroundTruth`)."""
        n = len(self.bodies)
        params = np.zeros((n, 7))
        verts, faces, refl = [], [], []
        vel = np.zeros((n, 2))
        for k, b in enumerate(self.bodies):
            v, f, r, (w, length, h) = b.mesh(t)
            pose = b.trajectory.pose(t)
            params[k] = (pose.x, pose.y, h / 2, w, length, h, pose.yaw)
            vel[k] = b.trajectory.velocity(t)
            verts.append(_place(v, pose))
            faces.append(f)
            refl.append(r)
        objects = Boxes(
            np.array([b.class_id for b in self.bodies], np.int64),
            params,
            ids=np.array([b.world_id for b in self.bodies], np.int64),
            frame="map",
        )
        return GroundTruth(
            float(t), objects, [b.name for b in self.bodies], vel,
            np.array([b.is_detection_robot for b in self.bodies]),
            np.array([b.phase(t) for b in self.bodies]), verts, faces, refl,
        )  # fmt: skip

    def scan(
        self, truth: GroundTruth, robot: int, tick: int | None = None, segmentation: bool = True
    ) -> RobotScan:
        """Robot ``robot``'s (index) LiDAR turn at ``truth.stamp`` and what it sees.

        ``segmentation`` renders the visible bodies' footprints (:attr:`RobotScan.class_map`,
        what the oracle source needs); without it ``class_map`` is None.

        The ray caster holds the hall and every body but the robot itself. Range noise
        is drawn from a generator seeded by (seed, tick, robot), so a tick's scan does
        not depend on which ticks were simulated before it.
        """
        spec, profile = self.robot_specs[robot], self.profiles[robot]
        t = truth.stamp
        tick = round(t / self.dt) if tick is None else tick
        pose = self.sensor_pose(robot, t)
        rc = RayCaster()
        rc.add_mesh(*self._static_mesh[:2], -1, self._static_mesh[2])
        for k in range(len(self.bodies)):
            if k != robot:
                rc.add_mesh(
                    truth.vertices[k],
                    truth.faces[k],
                    int(truth.objects.ids[k]),
                    truth.reflectivity[k],
                )
        rng = np.random.default_rng([self.seed, tick, robot])
        points, point_ids = rc.scan(_sensor_matrix(pose, spec.sensor_height), profile, rng)

        # what the robot sees: >= MIN_CELLS occupied cells of the (608 x 608) BEV grid
        n_ids = len(self.bodies) + 1
        _, n_cells = occupied_cells(points, point_ids, BEVGeometry(), n_ids)
        seen = np.flatnonzero(n_cells[truth.objects.ids] >= MIN_CELLS)
        seen = seen[seen != robot]
        visible = truth.objects[seen].transform(pose.inverse(), "sensor")
        visible.params[:, 2] -= spec.sensor_height  # floor -> sensor frame
        class_map = None
        if segmentation:
            inv = pose.inverse()
            lift = np.array([0.0, 0.0, spec.sensor_height])
            meshes = [(_place(truth.vertices[k], inv) - lift, truth.faces[k]) for k in seen]
            values = np.stack([visible.cls + 1, visible.ids], axis=1).reshape(-1, 2)
            class_map, _ = footprint_maps(meshes, values, visible.corners_bev(), OUTPUT_GEOMETRY)
        return RobotScan(
            spec.name, t, pose, points, point_ids, visible,
            n_cells[truth.objects.ids[seen]], class_map, OUTPUT_GEOMETRY,
        )  # fmt: skip

    def gt_semantic(self, truth: GroundTruth) -> np.ndarray:
        """(rows, cols) uint8 ground-truth semantic map on the static map's grid: every
        body's full top-down footprint (class id + 1, topmost wins), 0 elsewhere."""
        smap = self.static_map
        rows, cols = smap.shape
        ox, oy, _ = smap.origin
        res = smap.resolution
        # the map grid as a BEV grid (BEV rows run along x, map rows along y)
        geo = BEVGeometry(
            min_x=ox, max_x=ox + cols * res, min_y=oy, max_y=oy + rows * res, rows=cols, cols=rows
        )
        b = truth.objects
        values = np.stack([b.cls + 1, b.ids], axis=1)
        seg, _ = footprint_maps(
            list(zip(truth.vertices, truth.faces, strict=True)), values, b.corners_bev(), geo
        )
        return np.ascontiguousarray(seg.T)

    def ticks(
        self, duration: float | None = None, scans: bool = True, segmentation: bool = True
    ) -> Iterator[WorldTick]:
        """Tick by tick from t = 0: ground truth and (with ``scans``) every robot's scan.

        Args:
            duration: simulated seconds (default ``config.duration``); ticks at
                0, dt, ... < duration.
            scans: cast the LiDAR scans (False: ground truth only, fast).
            segmentation: render each scan's footprint class map (the oracle's input).
        """
        n = self.num_ticks if duration is None else round(duration / self.dt)
        for k in range(n):
            t = round(k * self.dt, 9)
            truth = self.truth(t)
            robots = (
                [self.scan(truth, r, k, segmentation) for r in range(len(self.robot_specs))]
                if scans
                else []
            )
            yield WorldTick(k, t, truth, robots)


def load_scenario(
    name_or_path: str | Path,
    seed: int | None = None,
    duration: float | None = None,
    pose_error: bool | None = None,
) -> World:
    """The world of a shipped scenario (``paper1``, ``paper2``, ``reid``) or a YAML file.

    Args:
        name_or_path: scenario name or file.
        seed: overrides the scenario's seed.
        duration: overrides the scenario's duration, s.
        pose_error: switches the robots' localisation error model on or off (its other
            settings stay the scenario's); None keeps the scenario's ``pose_error.enabled``.
    """
    cfg = load_scenario_config(name_or_path)
    if duration is not None:
        if not duration > 0:  # also NaN
            raise ScenarioError(f"duration must be > 0 s, got {duration!r}")
        from coopmap.config import config_from_dict

        data = {**cfg.model_dump(), "duration": float(duration)}
        cfg = config_from_dict(type(cfg), data, source=f"{name_or_path} with --duration")
    if pose_error is not None:
        spec = cfg.pose_error.model_copy(update={"enabled": bool(pose_error)})
        cfg = cfg.model_copy(update={"pose_error": spec})
    return World(cfg, seed=seed)
