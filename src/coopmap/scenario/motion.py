"""Trajectories of robots and actors: pose, velocity and distance travelled at time t.

Every trajectory is a pure function of time (no state), so a world can be evaluated at
any stamp in any order and two runs with the same scenario give the same poses.

* :class:`StaticTrajectory`: a fixed pose.
* :class:`TwistTrajectory`: piecewise-constant body-frame twists (vx, vy, wz) integrated
  exactly on SE(2): for a twist held for time t the displacement in the body frame is
  ``V(wz t) [vx, vy] t`` with ``V(a) = [[sin a / a, -(1 - cos a) / a], [(1 - cos a) / a,
  sin a / a]]`` — a straight line for wz = 0, an arc otherwise.
* :class:`PathTrajectory`: constant speed along a polyline (loop, ping-pong or once),
  heading along the path plus an offset, or fixed.

:class:`PoseError` is the localisation error of a robot's reported pose (AMCL-like
noise plus slow drift), also a pure function of time.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from coopmap.geometry import Pose2D, wrap_angle
from coopmap.scenario.config import (
    MotionSpec,
    PoseErrorSpec,
    StaticMotion,
    VelocityMotion,
    WaypointMotion,
)

__all__ = [
    "PathTrajectory",
    "PoseError",
    "StaticTrajectory",
    "Trajectory",
    "TwistTrajectory",
    "make_trajectory",
]


class Trajectory(Protocol):
    """A planar motion: map-frame poses as a function of time (s)."""

    def pose(self, t: float) -> Pose2D:
        """The body pose at ``t`` (m, rad)."""
        ...

    def distance(self, t: float) -> float:
        """Path length travelled since t = 0, m (drives a person's walking phase)."""
        ...

    def velocity(self, t: float) -> tuple[float, float]:
        """Map-frame velocity (vx, vy) at ``t``, m/s."""
        ...


class StaticTrajectory:
    """Standing at one pose."""

    def __init__(self, pose: Pose2D) -> None:
        self._pose = pose

    def pose(self, t: float) -> Pose2D:
        return self._pose

    def distance(self, t: float) -> float:
        return 0.0

    def velocity(self, t: float) -> tuple[float, float]:
        return (0.0, 0.0)


def _twist_step(vx: float, vy: float, wz: float, t: float) -> Pose2D:
    """Exact SE(2) motion of a body twist (vx, vy, wz) held for ``t`` s, in the body frame."""
    a = wz * t
    if abs(a) < 1e-9:
        return Pose2D(vx * t, vy * t, 0.0)
    s, c = math.sin(a) / wz, (1.0 - math.cos(a)) / wz
    return Pose2D(s * vx - c * vy, c * vx + s * vy, a)


class TwistTrajectory:
    """Piecewise-constant body twists from a start pose.

    Args:
        start: pose at t = 0.
        commands: (vx m/s, vy m/s, wz rad/s, duration s) per segment.
        repeat: loop the commands; otherwise stand at the end.
    """

    def __init__(
        self, start: Pose2D, commands: list[tuple[float, float, float, float]], repeat: bool
    ) -> None:
        self.start = start
        self.commands = commands
        self.repeat = repeat
        self._period = sum(c[3] for c in commands)
        # pose and distance at the start of each segment of the first period
        self._seg_start: list[tuple[Pose2D, float]] = []
        pose, dist = Pose2D(), 0.0
        for vx, vy, wz, d in commands:
            self._seg_start.append((pose, dist))
            pose = pose @ _twist_step(vx, vy, wz, d)
            dist += math.hypot(vx, vy) * d
        self._period_pose, self._period_dist = pose, dist

    def _local(self, t: float) -> tuple[Pose2D, float, int]:
        """Pose relative to ``start``, distance, and the active segment (-1 after the end)."""
        t = max(t, 0.0)
        n = 0.0
        if self.repeat:
            n, t = divmod(t, self._period)
        elif t >= self._period:
            return self._period_pose, self._period_dist, -1
        base, dist = Pose2D(), 0.0
        for _ in range(int(n)):  # whole periods (a few at most for scenario lengths)
            base = base @ self._period_pose
            dist += self._period_dist
        t0 = 0.0
        for k, (vx, vy, wz, d) in enumerate(self.commands):
            if t < t0 + d or k == len(self.commands) - 1:
                seg_pose, seg_dist = self._seg_start[k]
                dt = min(t - t0, d)
                pose = base @ seg_pose @ _twist_step(vx, vy, wz, dt)
                return pose, dist + seg_dist + math.hypot(vx, vy) * dt, k
            t0 += d
        raise AssertionError("unreachable")

    def pose(self, t: float) -> Pose2D:
        return self.start @ self._local(t)[0]

    def distance(self, t: float) -> float:
        return self._local(t)[1]

    def velocity(self, t: float) -> tuple[float, float]:
        local, _, k = self._local(t)
        if k < 0:
            return (0.0, 0.0)
        vx, vy = self.commands[k][0], self.commands[k][1]
        yaw = self.start.yaw + local.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        return (c * vx - s * vy, s * vx + c * vy)


class PathTrajectory:
    """Constant speed along a polyline.

    Args:
        points: (K, 2) waypoints, map frame, m.
        speed: m/s.
        mode: "loop" (back to the first point), "pingpong" (back and forth) or "once".
        yaw_offset: heading = path direction + this, rad.
        fixed_yaw: constant heading instead, rad (None: follow the path).
        start_delay: seconds standing at the first point before moving.
    """

    def __init__(
        self,
        points: np.ndarray,
        speed: float,
        mode: str = "loop",
        yaw_offset: float = 0.0,
        fixed_yaw: float | None = None,
        start_delay: float = 0.0,
    ) -> None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if mode == "loop":
            pts = np.vstack([pts, pts[:1]])
        self.points = pts
        self.speed = float(speed)
        self.mode = mode
        self.yaw_offset = yaw_offset
        self.fixed_yaw = fixed_yaw
        self.start_delay = start_delay
        seg = np.diff(pts, axis=0)
        self._len = np.hypot(seg[:, 0], seg[:, 1])
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)])
        self._dir = np.arctan2(seg[:, 1], seg[:, 0])
        self.length = float(self._cum[-1])

    def distance(self, t: float) -> float:
        return self.speed * max(t - self.start_delay, 0.0)

    def _arc(self, t: float) -> tuple[float, int]:
        """Arc length along the polyline at ``t`` and the travel direction (+1 / -1 / 0)."""
        s = self.distance(t)
        if self.mode == "loop":
            return s % self.length, 1
        if self.mode == "once":
            return min(s, self.length), (1 if s < self.length else 0)
        s = s % (2 * self.length)
        return (s, 1) if s < self.length else (2 * self.length - s, -1)

    def pose(self, t: float) -> Pose2D:
        s, direction = self._arc(t)
        k = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._len) - 1))
        f = (s - self._cum[k]) / self._len[k]
        xy = self.points[k] + f * (self.points[k + 1] - self.points[k])
        if self.fixed_yaw is not None:
            yaw = self.fixed_yaw
        else:
            heading = self._dir[k] + (math.pi if direction < 0 else 0.0)
            yaw = heading + self.yaw_offset
        return Pose2D(float(xy[0]), float(xy[1]), float(wrap_angle(yaw)))

    def velocity(self, t: float) -> tuple[float, float]:
        s, direction = self._arc(t)
        if t < self.start_delay or direction == 0:
            return (0.0, 0.0)
        k = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._len) - 1))
        a = self._dir[k]
        return (direction * self.speed * math.cos(a), direction * self.speed * math.sin(a))


def _pose(p: tuple[float, float, float]) -> Pose2D:
    return Pose2D(float(p[0]), float(p[1]), float(wrap_angle(math.radians(p[2]))))


def make_trajectory(spec: MotionSpec) -> Trajectory:
    """The trajectory of a motion spec (degrees in the spec become radians here)."""
    if isinstance(spec, StaticMotion):
        return StaticTrajectory(_pose(spec.pose))
    if isinstance(spec, VelocityMotion):
        cmds = [(c.vx, c.vy, math.radians(c.wz_deg), c.duration) for c in spec.commands]
        return TwistTrajectory(_pose(spec.pose), cmds, spec.repeat)
    if isinstance(spec, WaypointMotion):
        return PathTrajectory(
            np.asarray(spec.points),
            spec.speed,
            spec.mode,
            math.radians(spec.yaw_offset_deg),
            None if spec.fixed_yaw_deg is None else math.radians(spec.fixed_yaw_deg),
            spec.start_delay,
        )
    raise TypeError(f"unknown motion spec {type(spec).__name__}")


class PoseError:
    """The error a robot's localisation adds to its pose (see
    :class:`~coopmap.scenario.config.PoseErrorSpec`): white noise plus a slow drift.

    Deterministic: the noise at ``t`` comes from a generator seeded by (seed, robot,
    t in ms), the drift's phases from (seed, robot); so a tick's reported pose does not
    depend on which ticks were asked before.

    Args:
        spec: the error model (``enabled`` False: no error).
        seed: the scenario's seed (used when ``spec.seed`` is None).
        robot: the robot's index.
    """

    _RATIOS = (1.0, 0.6, 0.37)

    def __init__(self, spec: PoseErrorSpec, seed: int, robot: int) -> None:
        self.spec = spec
        self.seed = int(spec.seed if spec.seed is not None else seed)
        self.robot = int(robot)
        rng = np.random.default_rng([self.seed, 977, self.robot])
        self._phase = rng.uniform(0, 2 * math.pi, (3, len(self._RATIOS)))  # x, y, yaw

    def offset(self, t: float) -> tuple[float, float, float]:
        """(dx m, dy m, dyaw rad) added to the true pose at ``t`` (map frame)."""
        sp = self.spec
        if not sp.enabled:
            return (0.0, 0.0, 0.0)
        rng = np.random.default_rng([self.seed, 978, self.robot, round(t * 1000)])
        noise = rng.normal(0.0, 1.0, 3) * (sp.sigma_xy, sp.sigma_xy, math.radians(sp.sigma_yaw_deg))
        w = 2 * math.pi / (sp.drift_period * np.array(self._RATIOS))
        wave = np.sin(w[None, :] * t + self._phase).mean(axis=1)  # (3,) in [-1, 1]
        amp = np.array([sp.drift_xy, sp.drift_xy, math.radians(sp.drift_yaw_deg)])
        dx, dy, dyaw = noise + amp * wave
        return (float(dx), float(dy), float(dyaw))

    def apply(self, pose: Pose2D, t: float) -> Pose2D:
        """The pose the robot reports at ``t`` when it truly is at ``pose``."""
        dx, dy, dyaw = self.offset(t)
        if dx == dy == dyaw == 0.0:
            return pose
        return Pose2D(pose.x + dx, pose.y + dy, float(wrap_angle(pose.yaw + dyaw)))
