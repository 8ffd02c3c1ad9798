"""A small synthetic hall for the ROS tests: robots, objects, scans and oracle detections.

Not a test module (no ``test_`` prefix); the tests import it by path. Three robots watch
four objects (one of them moving); each robot's "scan" is points sampled on the objects'
boxes and on the floor, its oracle detections the objects inside its BEV region, its
class map their footprints on the 152 x 152 output grid.
"""

from __future__ import annotations

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D
from coopmap.ros.player_node import RobotTick, Tick

ROBOTS = ["r1", "r2", "r3"]
POSES = {
    "r1": Pose2D(0.0, 5.0, 0.0),
    "r2": Pose2D(3.0, -5.0, np.deg2rad(120)),
    "r3": Pose2D(9.0, 3.0, np.deg2rad(210)),
}
GRID = BEVGeometry().downsampled(4)


def world_boxes(t: float) -> Boxes:
    """Map-frame boxes at time t: a pallet box, a cart, a pallet jack, a walking person."""
    return Boxes(
        np.array([3, 6, 7, 0]),
        np.array(
            [
                [4.0, 5.5, 0.55, 0.8, 1.2, 1.1, 0.3],
                [5.0, 2.0, 0.58, 0.6, 1.0, 1.16, 1.2],
                [6.5, 0.0, 0.48, 0.56, 1.6, 0.97, -0.4],
                [3.0 + 0.9 * t, 3.0, 0.9, 0.5, 0.35, 1.75, 0.0],
            ]
        ),
        frame="map",
    )


def robot_tick(robot: str, t: float, rng: np.random.Generator) -> RobotTick:
    """Scan (sensor frame, z of the floor -0.5 m) and oracle output of one robot at t."""
    pose = POSES[robot]
    boxes = world_boxes(t).transform(pose.inverse(), "sensor")
    boxes = boxes.with_(params=boxes.params - np.array([0, 0, 0.5, 0, 0, 0, 0]))
    inside = (
        (boxes.x >= GRID.min_x)
        & (boxes.x < GRID.max_x)
        & (boxes.y >= GRID.min_y)
        & (boxes.y < GRID.max_y)
    )
    seen = boxes[inside]
    # points: a floor patch and each visible box's surface
    floor = np.column_stack(
        [rng.uniform(0, 10, 3000), rng.uniform(-5, 5, 3000), np.full(3000, -0.5)]
    )
    parts = [floor]
    for k in range(len(seen)):
        local = rng.uniform(-0.5, 0.5, (400, 3)) * seen.params[k, [4, 3, 5]]
        c, s = np.cos(seen.yaw[k]), np.sin(seen.yaw[k])
        xy = local[:, :2] @ np.array([[c, s], [-s, c]]) + seen.xy[k]
        parts.append(np.column_stack([xy, local[:, 2] + seen.z[k]]))
    pts = np.concatenate(parts)
    points = np.column_stack([pts, rng.uniform(0, 1, len(pts))]).astype(np.float32)
    # class map: footprints on the output grid
    xs, ys = GRID.cell_centres()
    cells = np.column_stack(
        [np.repeat(xs, len(ys)), np.tile(ys, len(xs)), np.zeros(xs.size * ys.size)]
    )
    class_map = np.zeros(GRID.shape, np.uint8)
    if len(seen):
        flat = seen.with_(params=seen.params * [1, 1, 0, 1, 1, 0, 1] + [0, 0, 0, 0, 0, 10, 0])
        hit = flat.contains_points(cells)  # [N, cells]
        for k in range(len(seen)):
            class_map.reshape(-1)[hit[k]] = seen.cls[k] + 1
    return RobotTick(
        pose, points, (seen.with_(score=np.full(len(seen), 0.9, np.float32)), class_map)
    )


def make_ticks(n: int = 20, dt: float = 0.1, t0: float = 1.0, seed: int = 0) -> list[Tick]:
    """n ticks of all robots, stamps t0, t0 + dt, ..."""
    rng = np.random.default_rng(seed)
    return [Tick(t0 + i * dt, {r: robot_tick(r, i * dt, rng) for r in ROBOTS}) for i in range(n)]
