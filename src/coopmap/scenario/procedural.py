"""Random halls: a seeded scenario generator for checks nobody tuned the map builder on.

``random_scenario(seed)`` draws a whole scenario from one integer: a hall (size, racks,
pillars), three detection robots (one parked, one driving a loop, one driving back and
forth) and 12-20 actors of the 13 other classes: people walking alone, in pairs side by
side, carrying or standing; driving robots (some holonomic, some sideways); pushed carts
and pallet jacks; and standing furniture, bins, pallet boxes and lifts. Every scenario
file name ``random:<seed>`` (``coopmap map --scenario random:7``) is this generator's
output for that seed, the same on every machine (numpy's PCG64 and shapely only).

How the draw keeps a scenario physical and scorable:

* Nothing overlaps: standing actors keep ``CLEARANCE`` from the walls and racks and from
  each other; a moving body's path keeps ``CLEARANCE`` from every standing footprint and
  from the hall's obstacles, and at every tick from every other moving body (its
  circumscribed circle, the class's largest size). :class:`~coopmap.scenario.world.World`
  checks the result again at every tick with the real asset sizes.
* Everything is seen: each actor's centre lies in some robot's BEV region (the network's
  10 x 10 m ahead of its sensor, :data:`VIEW`) at least ``MIN_VISIBLE`` of the time, and
  the robots' LiDARs see it (``World.scan``) in at least ``MIN_SEEN`` of the scans sampled
  once a second; an actor hidden behind another all run is left out.
* Pillars on a path are removed by the world itself (``hall.pillars``: those 1 m clear of
  every trajectory stay).

A draw that cannot place an actor in ``TRIES`` attempts leaves it out; if the world's own
check still fails (an asset larger than its class's nominal size), the next sub-seed is
drawn (:func:`random_scenario` retries up to ``ATTEMPTS`` times, then raises).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from coopmap.boxes import footprint_polygon
from coopmap.classes import CLASSES, DETECTION_ROBOT, DETECTION_ROBOT_SENSOR_OFFSET, class_by_name
from coopmap.errors import ScenarioError
from coopmap.geometry import Pose2D
from coopmap.scenario.config import (
    ActorSpec,
    EvaluationSpec,
    HallSpec,
    RobotSpec,
    ScenarioConfig,
    StaticMotion,
    WaypointMotion,
)
from coopmap.scenario.motion import Trajectory, make_trajectory
from coopmap.scenario.world import World

__all__ = ["RANDOM_PREFIX", "VIEW", "parse_random_name", "random_scenario", "visible_fraction"]

RANDOM_PREFIX = "random:"
"""A scenario name ``random:<seed>`` is :func:`random_scenario` of that seed."""
VIEW = (0.0, 10.0, -5.0, 5.0)
"""(min_x, max_x, min_y, max_y) of a robot's BEV region in its sensor frame, m (the
shipped network's, ``configs/bev/fast.yaml``)."""
CLEARANCE = 0.25
"""Least gap between two footprints, and between a footprint and a wall or rack, m."""
MIN_VISIBLE = 0.5
"""Least fraction of the run an actor's centre spends in some robot's view."""
MIN_SEEN = 0.25
"""Least fraction of the sampled scans in which some robot's LiDAR sees an actor (else it
is left out: hidden behind another object all run)."""
_SEEN_STEP = 1.0  # s between the scans of that check
TRIES = 60
"""Draws per actor before it is left out."""
ATTEMPTS = 8
"""Sub-seeds tried before :func:`random_scenario` gives up."""
DURATION = 20.0
"""Simulated seconds of a random scenario (as the hall_* scenarios)."""
_STEP = 0.1  # s between the samples of the moving-body checks (one tick)
_VIEW_STEP = 0.5  # s between the samples of the visibility check


def parse_random_name(name: str) -> int | None:
    """The seed of a ``random:<seed>`` name, None for any other name.

    Raises:
        ScenarioError: ``random:`` followed by something that is not a non-negative
            integer (the value is named).
    """
    if not name.startswith(RANDOM_PREFIX):
        return None
    text = name[len(RANDOM_PREFIX) :]
    if not text.isdigit():
        raise ScenarioError(
            f"scenario {name!r}: after {RANDOM_PREFIX!r} a non-negative integer seed is "
            f"expected, got {text!r}"
        )
    return int(text)


def random_scenario(seed: int) -> ScenarioConfig:
    """The random hall of ``seed`` (see the module docstring), validated by a world; drawn
    once per process and seed (a few seconds: the world's check and LiDAR scans), a copy
    each call.

    Raises:
        ScenarioError: a negative seed, or no valid draw in ``ATTEMPTS`` sub-seeds.
    """
    return _random_scenario(seed).model_copy(deep=True)


@functools.lru_cache(maxsize=16)
def _random_scenario(seed: int) -> ScenarioConfig:
    if seed < 0:
        raise ScenarioError(f"random scenario seed must be >= 0, got {seed}")
    last: Exception | None = None
    for attempt in range(ATTEMPTS):
        cfg = _draw(seed, attempt)
        try:
            world = World(cfg)  # builds the assets and checks every tick
        except ScenarioError as e:
            last = e
            continue
        return _seen_only(cfg, world)
    raise ScenarioError(f"random scenario {seed}: no valid draw in {ATTEMPTS} tries ({last})")


def _seen_only(cfg: ScenarioConfig, world: World) -> ScenarioConfig:
    """``cfg`` without the actors that the robots' LiDARs see (``World.scan``: enough BEV
    cells of returns) in fewer than ``MIN_SEEN`` of the scans at every ``_SEEN_STEP`` s:
    an object hidden behind another all run is in the view but not in any scan."""
    times = np.arange(0.0, cfg.duration, _SEEN_STEP)
    seen: dict[int, int] = {}
    for t in times:
        truth = world.truth(float(t))
        ids: set[int] = set()
        for r in range(len(cfg.robots)):
            ids |= {int(i) for i in world.scan(truth, r, segmentation=False).visible.ids}
        for i in ids:
            seen[i] = seen.get(i, 0) + 1
    first = len(cfg.robots) + 1  # the world ids of the actors, in order
    keep = [a for k, a in enumerate(cfg.actors) if seen.get(first + k, 0) >= MIN_SEEN * len(times)]
    if len(keep) == len(cfg.actors):
        return cfg
    text = cfg.description.replace(f"{len(cfg.actors)} actors", f"{len(keep)} actors")
    return cfg.model_copy(update={"actors": keep, "description": text})


def visible_fraction(
    traj: Trajectory, views: list[list[Pose2D]], duration: float, step: float = _VIEW_STEP
) -> float:
    """Fraction of the samples 0, ``step``, ... < ``duration`` s at which ``traj``'s
    position lies in the :data:`VIEW` of some sensor pose ``views[robot][sample]``."""
    times = np.arange(0.0, duration, step)
    seen = 0
    for k, t in enumerate(times):
        p = traj.pose(float(t))
        for robot in views:
            s = robot[k]
            dx, dy = p.x - s.x, p.y - s.y
            u = math.cos(s.yaw) * dx + math.sin(s.yaw) * dy
            v = -math.sin(s.yaw) * dx + math.cos(s.yaw) * dy
            if VIEW[0] <= u <= VIEW[1] and VIEW[2] <= v <= VIEW[3]:
                seen += 1
                break
    return seen / max(len(times), 1)


# ------------------------------------------------------------------------------------------
# the draw


@dataclass
class _Mover:
    """A moving body already placed: its trajectory and circumscribed radius, m."""

    traj: Trajectory
    radius: float


@dataclass
class _Layout:
    """What one draw has placed so far."""

    rng: np.random.Generator
    free: Polygon  # where a centre may go (the hall minus walls and racks, shrunk)
    obstacles: Polygon  # walls and racks (pillars are removed where in the way)
    duration: float
    standing: list[Polygon] = field(default_factory=list)  # standing footprints
    movers: list[_Mover] = field(default_factory=list)
    views: list[list[Pose2D]] = field(default_factory=list)  # per robot, per view sample
    taken: Polygon = field(default_factory=Polygon)  # the union of ``standing``

    def stand(self, foot: Polygon) -> None:
        """Place a standing footprint (and keep the union of them all)."""
        self.standing.append(foot)
        self.taken = shapely.union_all(self.standing)

    def clear_of_movers(self, traj: Trajectory, radius: float) -> bool:
        """No moving body within ``radius`` + its own + ``CLEARANCE`` at any tick."""
        for t in np.arange(0.0, self.duration + 1e-9, _STEP):
            p = traj.pose(float(t))
            for m in self.movers:
                q = m.traj.pose(float(t))
                if math.hypot(p.x - q.x, p.y - q.y) < radius + m.radius + CLEARANCE:
                    return False
        return True


def _radius(cls: int) -> float:
    """Half the diagonal of a box halfway between the class's nominal and largest size, m
    (the world's own check at every tick, with the real asset's size, has the last word)."""
    info = CLASSES[cls]
    w, length = ((a + b) / 2 for a, b in zip(info.dims[:2], info.dims_max[:2], strict=True))
    return math.hypot(w, length) / 2


def _hall(rng: np.random.Generator) -> HallSpec:
    size_x = float(np.round(rng.uniform(16.0, 26.0) * 2) / 2)
    size_y = float(np.round(rng.uniform(12.0, 20.0) * 2) / 2)
    return HallSpec(size_x=size_x, size_y=size_y, seed=int(rng.integers(1000)), pillars=True)


def _hall_obstacles(hall: HallSpec) -> list[Polygon]:
    """The hall's walls and racks (not its pillars), map frame, as the world builds them."""
    from coopmap.sim.assets import make_hall

    out = []
    for asset in make_hall(
        np.random.default_rng(hall.seed), size_x=hall.size_x, size_y=hall.size_y
    ):
        if asset.name in ("hall/wall", "hall/rack"):
            v = np.asarray(asset.mesh.vertices)[:, :2] + np.asarray(hall.centre)
            out.append(shapely.MultiPoint(v).convex_hull)
    return out


def _draw(seed: int, attempt: int) -> ScenarioConfig:
    rng = np.random.default_rng([seed, attempt, 0x5CE7])
    hall = _hall(rng)
    cx, cy = hall.centre
    inner = shapely.geometry.box(
        cx - hall.size_x / 2, cy - hall.size_y / 2, cx + hall.size_x / 2, cy + hall.size_y / 2
    )
    obstacles = shapely.union_all(_hall_obstacles(hall))
    layout = _Layout(rng, inner.difference(obstacles), obstacles, DURATION)
    robots = _robots(layout)
    actors = _actors(layout)
    return ScenarioConfig(
        name=f"random_{seed}",
        description=(
            f"A random hall (coopmap.scenario.procedural, seed {seed}, draw {attempt}): "
            f"{hall.size_x:g} x {hall.size_y:g} m, {len(robots)} detection robots, "
            f"{len(actors)} actors."
        ),
        duration=DURATION,
        rate_hz=10.0,
        seed=int(rng.integers(1_000_000)),
        hall=hall,
        robots=robots,
        actors=actors,
        evaluation=EvaluationSpec(warmup=1.0, map_every=2, gif_every=5, match_distance=1.0),
    )


def _free_point(layout: _Layout, radius: float, near: Polygon | None = None) -> Point | None:
    """A random point ``radius`` + ``CLEARANCE`` clear of walls, racks and standing
    footprints (inside ``near`` when given), or None."""
    room = layout.free.buffer(-(radius + CLEARANCE)).difference(
        layout.taken.buffer(radius + CLEARANCE) if layout.standing else Polygon()
    )
    if near is not None:
        room = room.intersection(near)
    if room.is_empty or room.area < 1e-3:
        return None
    x0, y0, x1, y1 = room.bounds
    for _ in range(50):
        p = Point(layout.rng.uniform(x0, x1), layout.rng.uniform(y0, y1))
        if room.contains(p):
            return p
    return None


def _path_ok(layout: _Layout, points: list[tuple[float, float]], radius: float, loop: bool) -> bool:
    """The polyline (closed when ``loop``) keeps ``radius`` + ``CLEARANCE`` from walls,
    racks and standing footprints and stays in the hall."""
    pts = [*points, points[0]] if loop else points
    line = LineString(pts)
    swept = line.buffer(radius + CLEARANCE)
    return bool(layout.free.contains(swept)) and not swept.intersects(layout.taken)


def _sensor_views(traj: Trajectory, duration: float) -> list[Pose2D]:
    offset = Pose2D(DETECTION_ROBOT_SENSOR_OFFSET, 0.0, 0.0)
    return [traj.pose(float(t)) @ offset for t in np.arange(0.0, duration, _VIEW_STEP)]


def _view_polygon(layout: _Layout) -> Polygon:
    """Where the robots' views reach at some sample (the union of their BEV regions)."""
    rects = []
    for robot in layout.views:
        for s in robot[:: max(len(robot) // 8, 1)]:
            rects.append(
                footprint_polygon(
                    (VIEW[3] - VIEW[2], VIEW[1] - VIEW[0], 0.0),
                    s @ Pose2D((VIEW[0] + VIEW[1]) / 2, (VIEW[2] + VIEW[3]) / 2, 0.0),
                )
            )
    return shapely.union_all(rects)


# ------------------------------------------------------------------------------------------
# detection robots


def _robots(layout: _Layout) -> list[RobotSpec]:
    """One parked, one driving a loop, one driving back and forth (RB-Kairos)."""
    rng, radius = layout.rng, math.hypot(*DETECTION_ROBOT.dims_max[:2]) / 2
    hall_mid = layout.free.centroid
    specs: list[RobotSpec] = []
    for k, kind in enumerate(("parked", "loop", "line")):
        for _ in range(TRIES):
            p = _free_point(layout, radius)
            if p is None:
                break
            if kind == "parked":
                # looking roughly towards the middle of the hall
                yaw = math.atan2(hall_mid.y - p.y, hall_mid.x - p.x) + rng.uniform(-0.6, 0.6)
                motion: StaticMotion | WaypointMotion = StaticMotion(
                    pose=(round(p.x, 2), round(p.y, 2), round(math.degrees(yaw), 1))
                )
            elif kind == "loop":
                r = rng.uniform(1.5, 3.0)
                a0 = rng.uniform(0, 2 * math.pi)
                n = int(rng.integers(3, 6))
                pts = [
                    (round(p.x + r * math.cos(a0 + 2 * math.pi * i / n), 2),
                     round(p.y + r * math.sin(a0 + 2 * math.pi * i / n), 2))
                    for i in range(n)
                ]  # fmt: skip
                if not _path_ok(layout, pts, radius, loop=True):
                    continue
                motion = WaypointMotion(
                    points=pts, speed=round(rng.uniform(0.4, 0.7), 2), mode="loop"
                )
            else:
                a, length = rng.uniform(0, 2 * math.pi), rng.uniform(5.0, 9.0)
                q = (p.x + length * math.cos(a), p.y + length * math.sin(a))
                pts = [(round(p.x, 2), round(p.y, 2)), (round(q[0], 2), round(q[1], 2))]
                if not _path_ok(layout, pts, radius, loop=False):
                    continue
                motion = WaypointMotion(
                    points=pts, speed=round(rng.uniform(0.4, 0.8), 2), mode="pingpong"
                )
            traj = make_trajectory(motion)
            if not layout.clear_of_movers(traj, radius):
                continue
            if kind == "parked":
                layout.stand(
                    footprint_polygon(DETECTION_ROBOT.dims_max, traj.pose(0.0), CLEARANCE / 2)
                )
            else:
                layout.movers.append(_Mover(traj, radius))
            layout.views.append(_sensor_views(traj, layout.duration))
            specs.append(RobotSpec(name=f"robot_{k + 1}", motion=motion))
            break
    if not specs:
        raise ScenarioError("random hall: no room for a detection robot")
    return specs


# ------------------------------------------------------------------------------------------
# actors

# class name -> (how many: low, high inclusive), share that moves, speed range m/s
_MIX: dict[str, tuple[tuple[int, int], float, tuple[float, float]]] = {
    "person": ((3, 6), 0.7, (0.7, 1.3)),
    "trash_bin": ((0, 2), 0.0, (0.0, 0.0)),
    "chair": ((1, 2), 0.0, (0.0, 0.0)),
    "pallet_box": ((1, 3), 0.0, (0.0, 0.0)),
    "table": ((1, 1), 0.0, (0.0, 0.0)),
    "trash_can": ((0, 1), 0.0, (0.0, 0.0)),
    "cart": ((0, 2), 0.5, (0.3, 0.7)),
    "pallet_jack": ((0, 1), 0.5, (0.4, 0.8)),
    "youbot": ((0, 1), 0.7, (0.3, 0.6)),
    "p3at": ((0, 1), 0.6, (0.3, 0.7)),
    "p3dx": ((0, 1), 0.7, (0.3, 0.7)),
    "robotino": ((0, 1), 0.6, (0.3, 0.6)),
    "lift": ((0, 1), 0.0, (0.0, 0.0)),
}


def _actors(layout: _Layout) -> list[ActorSpec]:
    """The actors, standing ones first (the moving ones' paths go round them); a chair
    goes beside the table; two walkers may form a pair side by side."""
    rng = layout.rng
    want: list[tuple[str, bool]] = []
    for name, ((lo, hi), moving, _) in _MIX.items():
        for _ in range(int(rng.integers(lo, hi + 1))):
            want.append((name, bool(rng.random() < moving)))
    out: list[ActorSpec] = []
    view = _view_polygon(layout)
    counts: dict[str, int] = {}

    def name_of(cls: str) -> str:
        counts[cls] = counts.get(cls, 0) + 1
        return f"{cls}_{counts[cls]}"

    for cls, moving in sorted(want, key=lambda w: w[1]):  # standing first
        spec = (_moving_actor if moving else _standing_actor)(layout, cls, view, name_of)
        if spec is not None:
            out.extend(spec)
    return out


def _standing_actor(
    layout: _Layout, cls: str, view: Polygon, name_of: Callable[[str], str]
) -> list[ActorSpec] | None:
    rng, info = layout.rng, class_by_name(cls)
    radius = _radius(info.id)
    for _ in range(TRIES):
        p = _free_point(layout, radius, near=view)
        if p is None:
            return None
        yaw = round(float(rng.choice([0.0, 90.0, 180.0, -90.0]) + rng.normal(0, 8)), 1)
        pose = (round(p.x, 2), round(p.y, 2), yaw)
        motion = StaticMotion(pose=pose)
        traj = make_trajectory(motion)
        foot = footprint_polygon(info.dims_max, traj.pose(0.0), CLEARANCE / 2)
        if not layout.free.buffer(-CLEARANCE / 2).contains(foot):
            continue
        if not layout.clear_of_movers(traj, radius):
            continue
        if visible_fraction(traj, layout.views, layout.duration) < MIN_VISIBLE:
            continue
        layout.stand(foot)
        variant = "stand" if cls == "person" else None
        return [ActorSpec(name=name_of(cls), class_name=cls, motion=motion, variant=variant)]
    return None


def _moving_actor(
    layout: _Layout, cls: str, view: Polygon, name_of: Callable[[str], str]
) -> list[ActorSpec] | None:
    rng, info = layout.rng, class_by_name(cls)
    radius = _radius(info.id)
    pair = cls == "person" and rng.random() < 0.35
    lo, hi = _MIX[cls][2]
    for _ in range(TRIES):
        start = _free_point(layout, radius, near=view)
        if start is None:
            return None
        pts = _legs(layout, (start.x, start.y), radius, int(rng.integers(1, 4)))
        if pts is None:
            continue
        mode = str(rng.choice(["pingpong", "loop", "once"], p=[0.5, 0.3, 0.2]))
        if mode == "loop" and (
            len(pts) < 3 or not _path_ok(layout, [pts[-1], pts[0]], radius, False)
        ):
            mode = "pingpong"
        loop = mode == "loop"
        paths = [pts]
        if pair:  # a second walker 0.75 m to the left of the first, on a parallel path
            side = LineString([*pts, pts[0]] if loop else pts).offset_curve(
                0.75, join_style="mitre"
            )
            if side.is_empty or side.geom_type != "LineString":
                continue
            coords = [(round(x, 2), round(y, 2)) for x, y in side.coords]
            paths.append(coords[:-1] if loop else coords)
        paths = [_distinct(p) for p in paths]
        if any(len(p) < (3 if loop else 2) for p in paths):
            continue
        if not all(_path_ok(layout, p, radius, loop) for p in paths):
            continue
        speed = round(float(rng.uniform(lo, hi)), 2)
        motions, trajs = [], []
        for p in paths:
            kw: dict[str, float] = {}
            if cls == "robotino" and rng.random() < 0.5:  # holonomic: keeps its heading
                kw["fixed_yaw_deg"] = round(float(rng.uniform(-180, 180)), 1)
            elif cls == "youbot" and rng.random() < 0.3:  # drives sideways
                kw["yaw_offset_deg"] = 90.0
            motion = WaypointMotion(points=p, speed=speed, mode=mode, **kw)  # type: ignore[arg-type]
            motions.append(motion)
            trajs.append(make_trajectory(motion))
        if any(not layout.clear_of_movers(t, radius) for t in trajs):
            continue
        if pair and not _pair_apart(trajs, radius, layout.duration):
            continue
        if any(visible_fraction(t, layout.views, layout.duration) < MIN_VISIBLE for t in trajs):
            continue
        out = []
        for motion, traj in zip(motions, trajs, strict=True):
            layout.movers.append(_Mover(traj, radius))
            variant = None
            if cls == "person":
                variant = "carry" if rng.random() < 0.25 else "walk"
            out.append(ActorSpec(name=name_of(cls), class_name=cls, motion=motion, variant=variant))
        return out
    return None


def _legs(
    layout: _Layout, start: tuple[float, float], radius: float, legs: int
) -> list[tuple[float, float]] | None:
    """A polyline of ``legs`` straight legs (2.5-6 m, turning up to 100 degrees) from
    ``start``, each clear (:func:`_path_ok`); None when the first leg finds no room."""
    rng = layout.rng
    pts = [(round(start[0], 2), round(start[1], 2))]
    heading = rng.uniform(0, 2 * math.pi)
    for k in range(legs):
        for _ in range(12):
            h = heading + (rng.uniform(-1.75, 1.75) if k else rng.uniform(-math.pi, math.pi))
            d = rng.uniform(2.5, 6.0)
            q = (round(pts[-1][0] + d * math.cos(h), 2), round(pts[-1][1] + d * math.sin(h), 2))
            if _path_ok(layout, [pts[-1], q], radius, loop=False):
                pts.append(q)
                heading = h
                break
        else:
            break
    return pts if len(pts) >= 2 else None


def _distinct(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """``points`` without a point closer than 5 cm to the one before it."""
    out = points[:1]
    for p in points[1:]:
        if math.dist(p, out[-1]) >= 0.05:
            out.append(p)
    return out


def _pair_apart(trajs: list[Trajectory], radius: float, duration: float) -> bool:
    """Two walkers of a pair never touch (their paths' lengths differ, so they drift):
    at least 0.65 m between centres at every tick (a person's box is 0.5 x 0.35 m)."""
    a, b = trajs
    for t in np.arange(0.0, duration + 1e-9, _STEP):
        p, q = a.pose(float(t)), b.pose(float(t))
        if math.hypot(p.x - q.x, p.y - q.y) < 0.65:
            return False
    return True
