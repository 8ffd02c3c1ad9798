"""The scenario world: determinism, ground truth that follows the paths, walking phase,
the static map, the LiDAR scans (ego body excluded) and the oracle's visibility rule."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from coopmap.bev.geometry import BEVGeometry
from coopmap.config import config_from_dict
from coopmap.errors import ScenarioError
from coopmap.mapping import OCCUPIED, StaticMap
from coopmap.scenario import World
from coopmap.scenario.config import ScenarioConfig
from coopmap.sim.labels import MIN_CELLS, occupied_cells

HALL = {"size_x": 14.0, "size_y": 12.0, "centre": [5.0, 0.0], "seed": 1}


def scenario(
    lidar: str, actors: list[dict], robots: list[dict] | None = None, **kw: object
) -> ScenarioConfig:
    robots = robots or [
        {"name": "r1", "lidar": lidar, "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}}
    ]
    data = {"name": "t", "duration": 2.0, "hall": HALL, "robots": robots, "actors": actors, **kw}
    return config_from_dict(ScenarioConfig, data)


WALKER = {
    "name": "walker",
    "class_name": "person",
    "shape": 1,
    "motion": {
        "type": "waypoints",
        "points": [[3.0, -2.0], [3.0, 2.0]],
        "speed": 1.0,
        "mode": "pingpong",
    },
}
BOX = {
    "name": "box",
    "class_name": "pallet_box",
    "motion": {"type": "static", "pose": [6.0, 1.5, 30.0]},
}
FAR = {
    "name": "far",
    "class_name": "trash_bin",
    "motion": {"type": "static", "pose": [11.0, 0.0, 0.0]},
}
BEHIND = {
    "name": "behind",
    "class_name": "chair",
    "motion": {"type": "static", "pose": [-1.5, 0.0, 0.0]},
}


@pytest.fixture(scope="module")
def world(light_lidar: str) -> World:
    return World(scenario(light_lidar, [WALKER, BOX, FAR, BEHIND]))


def test_world_is_deterministic(light_lidar: str, world: World) -> None:
    other = World(scenario(light_lidar, [WALKER, BOX, FAR, BEHIND]))
    a, b = world.scan(world.truth(0.5), 0), other.scan(other.truth(0.5), 0)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.point_ids, b.point_ids)
    assert np.array_equal(a.class_map, b.class_map)
    assert np.array_equal(world.truth(1.3).objects.params, other.truth(1.3).objects.params)
    reseeded = World(scenario(light_lidar, [WALKER, BOX, FAR, BEHIND]), seed=99)
    c = reseeded.scan(reseeded.truth(0.5), 0)
    assert not np.array_equal(a.points[:100], c.points[:100])  # other noise (and assets)


def test_ticks_are_10hz_and_match_direct_queries(world: World) -> None:
    ticks = list(world.ticks(duration=0.3))
    assert [t.stamp for t in ticks] == pytest.approx([0.0, 0.1, 0.2])
    direct = world.scan(world.truth(0.2), 0, tick=2)
    assert np.array_equal(ticks[2].scans[0].points, direct.points)  # no hidden state
    assert [s.robot for s in ticks[0].scans] == ["r1"]


def test_ground_truth_follows_the_path(world: World) -> None:
    i = world.truth(0.0).index("walker")
    for t in (0.0, 1.0, 2.5, 5.0):
        truth = world.truth(t)
        s = t % 8.0  # ping-pong over 4 m at 1 m/s
        y = -2.0 + (s if s <= 4.0 else 8.0 - s)
        assert truth.objects.xy[i] == pytest.approx([3.0, y])
        assert truth.objects.ids[i] == world.bodies[i].world_id
    truth = world.truth(1.0)
    assert truth.velocity[i] == pytest.approx([0.0, 1.0])
    assert truth.objects.yaw[i] == pytest.approx(math.pi / 2)
    j = truth.index("box")
    assert truth.objects.params[j, [0, 1, 6]] == pytest.approx([6.0, 1.5, math.radians(30)])
    assert truth.objects.z[j] == pytest.approx(truth.objects.h[j] / 2)  # standing on the floor
    assert not truth.is_detection_robot[j] and truth.is_detection_robot[truth.index("r1")]


def test_walking_phase_advances_with_distance(world: World) -> None:
    i = world.truth(0.0).index("walker")
    body = world.bodies[i]
    phases = [world.truth(t).phase[i] for t in (0.0, 0.3, 0.6)]
    assert phases == pytest.approx([0.0, 0.3 / body.gait_cycle, 0.6 / body.gait_cycle])
    v0, v1 = world.truth(0.0).vertices[i], world.truth(0.6).vertices[i]
    assert v0.shape == v1.shape and not np.allclose(
        v0[:, :2] - v0[:, :2].mean(0), v1[:, :2] - v1[:, :2].mean(0)
    )
    # a standing object's mesh does not change
    j = world.truth(0.0).index("box")
    assert np.allclose(world.truth(0.0).vertices[j], world.truth(1.0).vertices[j])


def test_static_map_holds_walls_and_a_free_floor(world: World, tmp_path: Path) -> None:
    smap = world.static_map
    assert smap.resolution == pytest.approx(10 / 152)
    assert smap.size[0] == pytest.approx(14.5, abs=0.07) and smap.size[1] == pytest.approx(
        12.5, abs=0.07
    )
    occ = smap.occupancy
    assert (occ[0] == OCCUPIED).all() and (occ[:, 0] == OCCUPIED).all()  # the walls
    rc = np.floor(smap.world_to_cell(np.array([[3.0, 0.0], [6.0, 1.0]]))).astype(int)
    assert (occ[rc[:, 0], rc[:, 1]] == 0).all()  # free floor where the actors are
    smap.save(tmp_path / "m.yaml")
    assert np.array_equal(StaticMap.from_yaml(tmp_path / "m.yaml").occupancy, occ)


def test_scan_excludes_the_robots_own_body_and_sees_the_others(light_lidar: str) -> None:
    robots = [
        {"name": "r1", "lidar": light_lidar, "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}},
        {
            "name": "r2",
            "lidar": light_lidar,
            "motion": {"type": "static", "pose": [4.0, 0.0, 180.0]},
        },
    ]
    w = World(scenario(light_lidar, [], robots=robots))
    truth = w.truth(0.0)
    scan = w.scan(truth, 0)
    assert not (scan.point_ids == w.bodies[0].world_id).any()  # no point on itself
    assert (scan.point_ids == w.bodies[1].world_id).sum() > 50  # the other robot is seen
    assert scan.visible.cls.tolist() == [9] and scan.visible.frame == "sensor"
    # the sensor is 0.3 m ahead of the base: the other robot 4 m away is 3.4 m ahead of it
    assert scan.visible.x[0] == pytest.approx(4.0 - 0.3)
    assert scan.pose.as_tuple() == pytest.approx((0.3, 0.0, 0.0))
    # floor points lie 0.5 m under the sensor
    floor = scan.points[(scan.point_ids < 0) & (np.hypot(scan.points[:, 0], scan.points[:, 1]) < 3)]
    assert np.median(floor[:, 2]) == pytest.approx(-0.5, abs=0.02)


def test_visible_objects_have_enough_occupied_cells(world: World) -> None:
    truth = world.truth(0.5)
    scan = world.scan(truth, 0)
    names = {b.world_id: b.name for b in world.bodies}
    seen = {names[int(i)] for i in scan.visible.ids}
    assert {"walker", "box"} <= seen
    assert "behind" not in seen and "far" not in seen  # behind the sensor / beyond 10 m
    # every listed object passes the 15-cell rule, every other one fails it
    _, cells = occupied_cells(scan.points, scan.point_ids, BEVGeometry(), len(world.bodies) + 1)
    ids = np.array([b.world_id for b in world.bodies if b.name != "r1"])
    expect = set(ids[cells[ids] >= MIN_CELLS].tolist())
    assert set(scan.visible.ids.tolist()) == expect
    assert (scan.num_cells >= MIN_CELLS).all()
    # the segmentation holds the full footprints of exactly the visible objects
    assert set(np.unique(scan.class_map).tolist()) == {0, *(scan.visible.cls + 1).tolist()}
    box = scan.visible[scan.visible.ids == world.bodies[truth.index("box")].world_id]
    area = (scan.class_map == box.cls[0] + 1).sum() * scan.geometry.res_x * scan.geometry.res_y
    assert area == pytest.approx(box.w[0] * box.l[0], rel=0.15)


def test_ground_truth_map_holds_full_footprints(world: World) -> None:
    truth = world.truth(0.0)
    gt = world.gt_semantic(truth)
    assert gt.shape == world.static_map.shape and gt.dtype == np.uint8
    j = truth.index("box")
    area = (gt == truth.objects.cls[j] + 1).sum() * world.static_map.resolution**2
    assert area == pytest.approx(truth.objects.w[j] * truth.objects.l[j], rel=0.15)
    rc = np.floor(world.static_map.world_to_cell(truth.objects.xy[j])).astype(int)
    assert gt[rc[0], rc[1]] == truth.objects.cls[j] + 1


def test_trajectories_are_checked(light_lidar: str) -> None:
    out = {
        "name": "a",
        "class_name": "p3dx",
        "motion": {"type": "waypoints", "points": [[3, 0], [30, 0]], "speed": 10.0},
    }
    with pytest.raises(ScenarioError, match="a leaves the hall at t = "):
        World(scenario(light_lidar, [out]))
    crash = {
        "name": "b",
        "class_name": "p3dx",
        "motion": {"type": "waypoints", "points": [[4, 0], [6.0, 1.5]], "speed": 2.0},
    }
    with pytest.raises(ScenarioError, match="b and box collide"):
        World(scenario(light_lidar, [crash, BOX]))
