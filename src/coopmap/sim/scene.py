"""The seeded scene sampler: a detection robot in a hall, with objects around it.

Frame of a scene: the ``floor`` frame of the detection robot, x forward, y left, z up,
origin on the floor below the LiDAR; the LiDAR sits ``sensor_height`` (0.5 m) above it,
so the sensor frame is the floor frame lifted by ``sensor_height``.

:func:`sample_scene` draws, in order:

1. a hall layout (walls, racks, pillars; cached per layout seed) and the robot's pose in
   it, preferring poses whose BEV region is mostly free floor;
2. the detection robot's own body behind the sensor (x < 0, static, never labelled);
3. the number of robots, people and objects, uniform between the configured minimum and
   cap (the authors' n_max_r / n_max_a / n_max_o), and each one's class by weight;
4. for each, an asset with per-instance variation and a pose (uniform in the region,
   random yaw), rejected while its footprint (plus ``gap``) hits anything placed before;
5. unlabelled clutter the same way, so that "something stands on the floor" is no
   shortcut for "a labelled object" (with ``tall_clutter_p`` > 0 also poles, bollards,
   shelving uprights, trees, fences and door frames: tall and thin, yet no person);
6. with ``group_p`` > 0, groups of 2-4 people walking close together;
7. with ``mount.random``, the sensor's height and tilt (:class:`MountConfig`); the scan is
   taken in the tilted sensor frame, the labels stay in the levelled frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import shapely
import shapely.affinity
from pydantic import Field, model_validator
from shapely.geometry import Polygon, box

from coopmap.boxes import footprint_polygon
from coopmap.classes import CLASS_NAMES, CLASSES
from coopmap.config import StrictModel
from coopmap.errors import SimulationError
from coopmap.geometry import Pose2D
from coopmap.ground import FloorPose

if TYPE_CHECKING:
    from coopmap.sim.assets import Asset
    from coopmap.sim.lidar import RayCaster

__all__ = [
    "HallConfig",
    "MountConfig",
    "PlacedObject",
    "RegionConfig",
    "Scene",
    "SceneConfig",
    "StaticPart",
    "sample_scene",
]


class RegionConfig(StrictModel):
    """Axis-aligned area of the floor frame, m."""

    min_x: float = -1.0
    max_x: float = 12.0
    min_y: float = -6.5
    max_y: float = 6.5

    @model_validator(mode="after")
    def _check(self) -> RegionConfig:
        if self.max_x <= self.min_x or self.max_y <= self.min_y:
            raise ValueError(
                f"empty region x [{self.min_x}, {self.max_x}] y [{self.min_y}, {self.max_y}]"
            )
        return self


class HallConfig(StrictModel):
    """The static hall around the robot."""

    enabled: bool = True
    size_x: tuple[float, float] = (24.0, 44.0)
    size_y: tuple[float, float] = (18.0, 32.0)
    layouts: int = Field(default=12, gt=0)
    """Distinct hall layouts per split (each split draws its own)."""
    wall_margin: float = 1.0
    """Least distance of the robot from the hall's bounding box, m."""
    min_free_fraction: float = Field(default=0.6, ge=0.0, le=1.0)
    """Robot poses are redrawn (up to 30 times) until this much of the BEV region is free."""


class MountConfig(StrictModel):
    """How the LiDAR is mounted: the paper's fixed 0.5 m, or randomised for transfer.

    With ``random``, each scene draws its height from ``nominal_range`` with probability
    ``nominal_p`` (robots like the paper's) and from ``height_range`` otherwise, and its
    roll and pitch uniformly within +-``max_tilt_deg``.
    """

    random: bool = False
    height_range: tuple[float, float] = (0.3, 2.0)
    nominal_range: tuple[float, float] = (0.4, 0.7)
    nominal_p: float = Field(default=0.4, ge=0.0, le=1.0)
    max_tilt_deg: float = Field(default=5.0, ge=0.0, le=30.0)

    @model_validator(mode="after")
    def _check(self) -> MountConfig:
        for name in ("height_range", "nominal_range"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"{name} must satisfy 0 < low <= high, got ({lo}, {hi})")
        return self

    def draw(self, rng: np.random.Generator) -> FloorPose:
        """One sensor pose over the floor (height m, roll and pitch rad)."""
        rng_h = self.nominal_range if rng.random() < self.nominal_p else self.height_range
        tilt = math.radians(self.max_tilt_deg)
        return FloorPose(
            float(rng.uniform(*rng_h)),
            float(rng.uniform(-tilt, tilt)),
            float(rng.uniform(-tilt, tilt)),
        )


class SceneConfig(StrictModel):
    """How :func:`sample_scene` populates a scene (preset ``configs/sim/default.yaml``)."""

    n_min_robots: int = Field(default=0, ge=0)
    n_max_robots: int = Field(default=4, ge=0)
    n_min_people: int = Field(default=0, ge=0)
    n_max_people: int = Field(default=4, ge=0)
    n_min_objects: int = Field(default=1, ge=0)
    n_max_objects: int = Field(default=8, ge=0)
    class_weights: dict[str, float] = Field(default_factory=dict)
    """Relative weight of a class within its group (robots / people / objects); default 1."""
    region: RegionConfig = Field(default_factory=lambda: RegionConfig())
    """Where objects are placed (in and around the BEV region), floor frame."""
    n_min_clutter: int = Field(default=2, ge=0)
    n_max_clutter: int = Field(default=8, ge=0)
    clutter_region: RegionConfig = Field(
        default_factory=lambda: RegionConfig(min_x=-3.0, max_x=14.0, min_y=-8.0, max_y=8.0)
    )
    gap: float = Field(default=0.05, ge=0.0)
    """Least distance between two footprints, m."""
    placement_tries: int = Field(default=25, gt=0)
    sensor_height: float = Field(default=0.5, gt=0.0)
    ego_body: bool = True
    """Add the detection robot's RB-Kairos-like body behind the sensor (unlabelled)."""
    hall: HallConfig = Field(default_factory=lambda: HallConfig())
    mount: MountConfig = Field(default_factory=lambda: MountConfig())
    """Sensor height and tilt; ``mount.random`` overrides ``sensor_height``."""
    tall_clutter_p: float = Field(default=0.0, ge=0.0, le=1.0)
    """Probability that a clutter item is tall and thin (pole, tree, upright, ...)."""
    group_p: float = Field(default=0.0, ge=0.0, le=1.0)
    """Probability that a placed person is joined by 1-3 others walking close by."""

    @model_validator(mode="after")
    def _check(self) -> SceneConfig:
        for g in ("robots", "people", "objects", "clutter"):
            lo, hi = getattr(self, f"n_min_{g}"), getattr(self, f"n_max_{g}")
            if lo > hi:
                raise ValueError(f"n_min_{g} ({lo}) exceeds n_max_{g} ({hi})")
        unknown = sorted(set(self.class_weights) - set(CLASS_NAMES))
        if unknown:
            raise ValueError(
                f"class_weights has unknown classes {unknown}; expected names from {CLASS_NAMES}"
            )
        bad = {k: v for k, v in self.class_weights.items() if v < 0}
        if bad:
            raise ValueError(f"class_weights must be >= 0, got {bad}")
        return self

    def group_classes(self, group: str) -> tuple[np.ndarray, np.ndarray]:
        """Class ids of ``group`` ("robot", "person", "object") and their probabilities."""
        ids = np.array([c.id for c in CLASSES if c.group == group], dtype=np.int64)
        w = np.array([self.class_weights.get(CLASSES[i].name, 1.0) for i in ids], dtype=np.float64)
        if w.sum() <= 0:
            raise SimulationError(f"all class weights of group {group!r} are 0")
        return ids, w / w.sum()


@dataclass
class PlacedObject:
    """A labelled object standing upright on the floor.

    Attributes:
        asset: the mesh in its object frame (AABB centred at x = y = 0, bottom z = 0).
        pose: object frame in the floor frame.
        instance_id: 1..n within the scene (the scan's point ids).
    """

    asset: Asset
    pose: Pose2D
    instance_id: int

    @property
    def class_id(self) -> int:
        return int(self.asset.class_id)

    def box_params(self) -> np.ndarray:
        """(7,) float64 ``[x, y, z, w, l, h, yaw]`` in the floor frame (z = h / 2)."""
        w, length, h = self.asset.dims
        return np.array([self.pose.x, self.pose.y, h / 2, w, length, h, self.pose.yaw])

    def footprint(self) -> Polygon:
        """The box footprint in the floor frame (shapely)."""
        return footprint_polygon(self.asset.dims, self.pose)

    def world_vertices(self) -> np.ndarray:
        """(V, 3) float64 mesh vertices in the floor frame, m."""
        return _place(np.asarray(self.asset.mesh.vertices), self.pose)

    def faces(self) -> np.ndarray:
        """(F, 3) int64 mesh faces."""
        return np.asarray(self.asset.mesh.faces)


@dataclass
class StaticPart:
    """Unlabelled geometry (hall, clutter, the robot's own body) in the floor frame."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    reflectivity: np.ndarray


@dataclass
class Scene:
    """One sampled scene, floor frame (see module docstring).

    Attributes:
        objects: labelled objects; ``objects[k].instance_id == k + 1``.
        static: hall, clutter and ego body.
        sensor_height: LiDAR height above the floor, m.
        roll, pitch: the LiDAR's tilt over the floor, rad (:class:`~coopmap.ground.FloorPose`).
        hall_pose: the floor frame's pose in the hall frame (None without a hall).
        hall_seed: seed of the hall layout (None without a hall).
    """

    objects: list[PlacedObject]
    static: list[StaticPart] = field(default_factory=list)
    sensor_height: float = 0.5
    hall_pose: Pose2D | None = None
    hall_seed: int | None = None
    roll: float = 0.0
    pitch: float = 0.0

    def floor_pose(self) -> FloorPose:
        """The sensor's pose over the floor."""
        return FloorPose(self.sensor_height, self.roll, self.pitch)

    def sensor_pose(self) -> np.ndarray:
        """(4, 4) float64 floor <- sensor (lift by ``sensor_height``, tilt by roll/pitch)."""
        return self.floor_pose().matrix()

    def raycaster(self, nthreads: int = 0) -> RayCaster:
        """An Embree scene of every mesh: objects with their ids, static parts with -1."""
        from coopmap.sim.lidar import RayCaster

        rc = RayCaster(nthreads)
        for o in self.objects:
            rc.add_mesh(o.world_vertices(), o.faces(), o.instance_id, o.asset.reflectivity)
        for s in self.static:
            rc.add_mesh(s.vertices, s.faces, -1, s.reflectivity)
        return rc

    def class_ids(self) -> np.ndarray:
        """(n,) int64 class ids of the labelled objects."""
        return np.array([o.class_id for o in self.objects], dtype=np.int64)


# --- geometry helpers ------------------------------------------------------------------


def _place(vertices: np.ndarray, pose: Pose2D) -> np.ndarray:
    out = np.array(vertices, dtype=np.float64)
    out[:, :2] = pose.apply(out[:, :2])
    return out


def _hulls(vertices: np.ndarray, faces: np.ndarray, max_area: float) -> list[Polygon]:
    """Footprint of a static mesh as convex hulls (per connected part when one hull is huge)."""
    import trimesh

    hull = shapely.MultiPoint(vertices[:, :2]).convex_hull
    if hull.area <= max_area:
        return [hull]
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    return [
        shapely.MultiPoint(p.vertices[:, :2]).convex_hull for p in mesh.split(only_watertight=False)
    ]


@dataclass(frozen=True)
class _Hall:
    parts: tuple[StaticPart, ...]  # hall frame
    footprints: tuple[Polygon, ...]  # hall frame, obstacles only (not the floor)
    bounds: tuple[float, float, float, float]


@lru_cache(maxsize=64)
def _hall_layout(seed: int, size_x: tuple[float, float], size_y: tuple[float, float]) -> _Hall:
    """Hall layout ``seed`` (its size drawn from the ranges), with obstacle footprints."""
    from coopmap.sim.assets import make_hall

    rng = np.random.default_rng(seed)
    sx, sy = float(rng.uniform(*size_x)), float(rng.uniform(*size_y))
    parts: list[StaticPart] = []
    polys: list[Polygon] = []
    for a in make_hall(rng, size_x=sx, size_y=sy):
        v = np.asarray(a.mesh.vertices, dtype=np.float64)
        f = np.asarray(a.mesh.faces, dtype=np.int64)
        parts.append(StaticPart(a.name, v, f, np.asarray(a.reflectivity, np.float32)))
        if v[:, 2].max() > 0.05:  # the floor is no obstacle
            polys.extend(_hulls(v, f, max_area=0.25 * sx * sy))
    allv = np.concatenate([p.vertices for p in parts])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    return _Hall(tuple(parts), tuple(polys), (lo[0], lo[1], hi[0], hi[1]))


@lru_cache(maxsize=1)
def _ego_template() -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices and (F, 3) faces of a 0.76 x 0.67 x 0.45 m four-wheeled base."""
    import trimesh

    length, w, h = 0.76, 0.67, 0.45
    body = trimesh.creation.box(extents=(length, w, h - 0.08))
    body.apply_translation((0.0, 0.0, 0.08 + (h - 0.08) / 2))
    parts = [body]
    for sx in (-1, 1):
        for sy in (-1, 1):
            wheel = trimesh.creation.cylinder(radius=0.1, height=0.08, sections=12)
            wheel.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
            wheel.apply_translation((sx * (length / 2 - 0.12), sy * (w / 2 - 0.02), 0.1))
            parts.append(wheel)
    mesh: trimesh.Trimesh = trimesh.util.concatenate(parts)  # type: ignore[assignment]
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    return v / np.array([length, w, h]), f


def _ego_body(rng: np.random.Generator, sensor_height: float) -> StaticPart:
    """The detection robot's RB-Kairos-sized body below and behind the sensor (x < 0).

    A sensor higher than ~0.6 m sits on a mast (a thin post on the body's front edge).
    """
    unit_v, f = _ego_template()
    length, w = rng.uniform(0.72, 0.80), rng.uniform(0.64, 0.70)
    h = sensor_height - rng.uniform(0.04, 0.08)
    if h <= 0.55:
        v = unit_v * np.array([length, w, h]) + np.array([-length / 2 - 0.02, 0.0, 0.0])
        refl = np.full(len(f), rng.uniform(0.3, 0.6), np.float32)
        return StaticPart("ego/rbkairos_body", v, f, refl)
    import trimesh

    body_h = float(rng.uniform(0.42, 0.5))
    v = unit_v * np.array([length, w, body_h]) + np.array([-length / 2 - 0.02, 0.0, 0.0])
    mast = trimesh.creation.box(extents=(0.06, 0.06, h - body_h))
    mast.apply_translation((-0.08, 0.0, body_h + (h - body_h) / 2))
    mv, mf = np.asarray(mast.vertices), np.asarray(mast.faces)
    verts = np.concatenate([v, mv])
    faces = np.concatenate([f, mf + len(v)])
    refl = np.full(len(faces), rng.uniform(0.3, 0.6), np.float32)
    return StaticPart("ego/rbkairos_body_mast", verts, faces, refl)


def _floor(size: float = 80.0) -> StaticPart:
    v = np.array([[-size, -size, 0.0], [size, -size, 0.0], [size, size, 0.0], [-size, size, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    return StaticPart("floor", v, f, np.full(2, 0.3, np.float32))


# --- the sampler -----------------------------------------------------------------------

_BEV_REGION = box(0.0, -5.0, 10.0, 5.0)


def _place_hall(
    cfg: SceneConfig, rng: np.random.Generator, hall_seed: int
) -> tuple[list[StaticPart], list[Polygon], Pose2D]:
    """Hall parts and obstacle footprints in the floor frame, and the robot's pose in the hall."""
    hall = _hall_layout(hall_seed, cfg.hall.size_x, cfg.hall.size_y)
    x0, y0, x1, y1 = hall.bounds
    m = cfg.hall.wall_margin
    if x1 - x0 <= 2 * m or y1 - y0 <= 2 * m:
        raise SimulationError(
            f"hall of {x1 - x0:.1f} x {y1 - y0:.1f} m leaves no room for the robot"
        )
    tree = shapely.STRtree(list(hall.footprints))
    best: tuple[float, Pose2D] | None = None
    for attempt in range(200):
        if best is not None and attempt >= 30:
            break
        pose = Pose2D(
            float(rng.uniform(x0 + m, x1 - m)),
            float(rng.uniform(y0 + m, y1 - m)),
            float(rng.uniform(-math.pi, math.pi)),
        )
        # BEV region and the robot's own footprint, in the hall frame
        region = shapely.affinity.affine_transform(_BEV_REGION, _affine(pose))
        me = shapely.affinity.affine_transform(box(-0.8, -0.4, 0.1, 0.4), _affine(pose))
        if len(tree.query(me, predicate="intersects")):
            continue
        hits = tree.query(region, predicate="intersects")
        blocked = (
            shapely.union_all([hall.footprints[i] for i in hits]).intersection(region).area
            if len(hits)
            else 0.0
        )
        free = 1.0 - blocked / region.area
        if best is None or free > best[0]:
            best = (free, pose)
        if free >= cfg.hall.min_free_fraction:
            break
    if best is None:
        raise SimulationError(f"no free robot pose found in hall layout {hall_seed}")
    pose = best[1]
    inv = pose.inverse()
    parts = [
        StaticPart(p.name, _place(p.vertices, inv), p.faces, p.reflectivity) for p in hall.parts
    ]
    # only the obstacles near the populated area matter for placement
    near = shapely.affinity.affine_transform(box(-4.0, -9.0, 15.0, 9.0), _affine(pose))
    polys = [
        shapely.affinity.affine_transform(hall.footprints[i], _affine(inv))
        for i in tree.query(near, predicate="intersects")
    ]
    return parts, polys, pose


def _affine(pose: Pose2D) -> list[float]:
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return [c, -s, s, c, pose.x, pose.y]


def _try_place(
    asset: Asset,
    region: RegionConfig,
    obstacles: list[Polygon],
    cfg: SceneConfig,
    rng: np.random.Generator,
) -> Pose2D | None:
    """A collision-free pose for ``asset`` in ``region``, or None after the tries."""
    for _ in range(cfg.placement_tries):
        pose = Pose2D(
            float(rng.uniform(region.min_x, region.max_x)),
            float(rng.uniform(region.min_y, region.max_y)),
            float(rng.uniform(-math.pi, math.pi)),
        )
        fp = footprint_polygon(asset.dims, pose)
        grown = fp.buffer(cfg.gap, join_style="mitre")
        if not any(grown.intersects(o) for o in obstacles):
            obstacles.append(fp)
            return pose
    return None


def sample_scene(cfg: SceneConfig, rng: np.random.Generator, hall_seed: int | None = None) -> Scene:
    """Draw one scene (see module docstring).

    Args:
        cfg: sampler configuration.
        rng: the scene's random stream (counts, classes, assets, poses).
        hall_seed: seed of the hall layout; ``None`` draws one from ``rng``.

    Returns:
        A :class:`Scene` in the floor frame; objects that found no free pose are skipped.
    """
    from coopmap.sim.assets import make_asset, make_clutter

    mount = cfg.mount.draw(rng) if cfg.mount.random else FloorPose(cfg.sensor_height)
    static: list[StaticPart] = []
    obstacles: list[Polygon] = []
    hall_pose = None
    if cfg.hall.enabled:
        if hall_seed is None:
            hall_seed = int(rng.integers(2**31))
        parts, polys, hall_pose = _place_hall(cfg, rng, hall_seed)
        static += parts
        obstacles += polys
    else:
        hall_seed = None
        static.append(_floor())
    if cfg.ego_body:
        static.append(_ego_body(rng, mount.height))
    obstacles.append(box(-0.85, -0.40, 0.12, 0.40))  # ego footprint keeps others away

    wanted: list[int] = []
    for group, lo, hi in (
        ("robot", cfg.n_min_robots, cfg.n_max_robots),
        ("person", cfg.n_min_people, cfg.n_max_people),
        ("object", cfg.n_min_objects, cfg.n_max_objects),
    ):
        n = int(rng.integers(lo, hi + 1))
        ids, p = cfg.group_classes(group)
        wanted += rng.choice(ids, size=n, p=p).tolist()
    rng.shuffle(wanted)  # no group always gets the free space first

    objects: list[PlacedObject] = []
    for class_id in wanted:
        asset = make_asset(int(class_id), rng)
        pose = _try_place(asset, cfg.region, obstacles, cfg, rng)
        if pose is not None:
            objects.append(PlacedObject(asset, pose, len(objects) + 1))
            if class_id == 0 and cfg.group_p > 0 and rng.random() < cfg.group_p:
                for mate in _walking_group(pose, obstacles, cfg, rng):
                    objects.append(PlacedObject(mate[0], mate[1], len(objects) + 1))

    for _ in range(int(rng.integers(cfg.n_min_clutter, cfg.n_max_clutter + 1))):
        asset = make_clutter(rng, tall_p=cfg.tall_clutter_p)
        pose = _try_place(asset, cfg.clutter_region, obstacles, cfg, rng)
        if pose is not None:
            v = _place(np.asarray(asset.mesh.vertices), pose)
            static.append(
                StaticPart(asset.name, v, np.asarray(asset.mesh.faces), asset.reflectivity)
            )
    return Scene(
        objects, static, mount.height, hall_pose, hall_seed, roll=mount.roll, pitch=mount.pitch
    )


def _walking_group(
    anchor: Pose2D, obstacles: list[Polygon], cfg: SceneConfig, rng: np.random.Generator
) -> list[tuple[Asset, Pose2D]]:
    """1-3 more people beside or behind ``anchor``, heading the same way (0.4-0.9 m apart)."""
    from coopmap.sim.assets import make_person

    mates: list[tuple[Asset, Pose2D]] = []
    n = int(rng.integers(1, 4))
    c, s = math.cos(anchor.yaw), math.sin(anchor.yaw)
    for _ in range(n):
        asset = make_person(rng, pose=str(rng.choice(["walk", "walk", "carry", "stand"])))
        for _try in range(8):
            # offset in the anchor's frame: beside (lateral) or a step behind
            if rng.random() < 0.6:
                du, dv = rng.uniform(-0.3, 0.3), rng.choice([-1.0, 1.0]) * rng.uniform(0.45, 0.9)
            else:
                du, dv = -rng.uniform(0.5, 1.0), rng.uniform(-0.5, 0.5)
            pose = Pose2D(
                anchor.x + c * du - s * dv,
                anchor.y + s * du + c * dv,
                anchor.yaw + float(rng.normal(0.0, 0.2)),
            )
            fp = footprint_polygon(asset.dims, pose)
            if not any(fp.buffer(0.02).intersects(o) for o in obstacles):
                obstacles.append(fp)
                mates.append((asset, pose))
                break
    return mates
