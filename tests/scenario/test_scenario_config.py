"""Scenario files: presets load, unknown keys and bad values are named; trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.errors import ConfigError, ScenarioError
from coopmap.geometry import Pose2D, angle_diff
from coopmap.scenario import SCENARIO_PRESETS, load_scenario_config
from coopmap.scenario.config import ScenarioConfig
from coopmap.scenario.motion import PathTrajectory, TwistTrajectory

ROBOT = {"name": "r1", "motion": {"type": "static", "pose": [0.0, 0.0, 0.0]}}


def _write(tmp_path, text: str):
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("name", SCENARIO_PRESETS)
def test_shipped_scenarios_load(name: str) -> None:
    from coopmap.scenario import load_scenario

    cfg = load_scenario_config(name)
    assert cfg.name == name
    assert cfg.robots and all(r.lidar == "xt32" and r.sensor_height == 0.5 for r in cfg.robots)
    world = load_scenario(name)  # its trajectories checked: no body runs into another or a wall
    assert len(world.bodies) == len(cfg.robots) + len(cfg.actors)


def test_paper1_matches_the_paper() -> None:
    cfg = load_scenario_config("paper1")
    poses = [tuple(r.motion.pose) for r in cfg.robots]
    assert poses == [(0.0, 5.0, 0.0), (3.0, -5.0, 120.0), (9.0, 3.0, 210.0)]
    speeds = [abs(r.motion.commands[0].vy) for r in cfg.robots]
    assert speeds == [0.5, 0.45, 0.4]
    assert all(c.vx == 0 for r in cfg.robots for c in r.motion.commands)  # sideways only
    assert sorted(a.class_name for a in cfg.actors) == [
        "cart",
        "pallet_box",
        "pallet_jack",
        "person",
        "youbot",
    ]
    person = next(a for a in cfg.actors if a.class_name == "person")
    assert person.motion.speed == 0.9


def test_paper2_has_the_other_classes() -> None:
    p1 = {a.class_name for a in load_scenario_config("paper1").actors}
    p2 = [a.class_name for a in load_scenario_config("paper2").actors]
    assert len(p2) == 9
    assert set(p2) - {"person"} == {
        "trash_bin",
        "chair",
        "table",
        "trash_can",
        "p3dx",
        "robotino",
        "p3at",
        "lift",
    }
    assert not (set(p2) - {"person"}) & p1


def test_unknown_key_is_rejected(tmp_path) -> None:
    p = _write(
        tmp_path,
        "name: x\nrobots:\n  - name: r1\n    motion: {type: static, pose: [0, 0, 0]}\n    speed: 3\n",
    )
    with pytest.raises(ConfigError, match=r"robots\.0\.speed: unknown key"):
        load_scenario_config(p)


def test_bad_value_is_named(tmp_path) -> None:
    p = _write(
        tmp_path,
        "name: x\nrobots:\n  - name: r1\n    motion: {type: waypoints, points: [[0, 0], [1, 0]], speed: -1}\n",
    )
    with pytest.raises(ConfigError, match=r"speed.*greater than 0.*-1"):
        load_scenario_config(p)


def test_unknown_class_is_named(tmp_path) -> None:
    p = _write(
        tmp_path,
        "name: x\nrobots:\n  - name: r1\n    motion: {type: static, pose: [0, 0, 0]}\n"
        "actors:\n  - {name: a, class_name: forklift, motion: {type: static, pose: [1, 1, 0]}}\n",
    )
    with pytest.raises(ConfigError, match="unknown class 'forklift'"):
        load_scenario_config(p)


def test_unknown_motion_type_and_scenario() -> None:
    from coopmap.config import config_from_dict

    with pytest.raises(ConfigError, match="type"):
        config_from_dict(
            ScenarioConfig, {"name": "x", "robots": [{"name": "r", "motion": {"type": "teleport"}}]}
        )
    with pytest.raises(ConfigError, match=r"unique.*'r'"):
        config_from_dict(
            ScenarioConfig, {"name": "x", "robots": [ROBOT | {"name": "r"}, ROBOT | {"name": "r"}]}
        )
    with pytest.raises(ScenarioError, match="unknown scenario 'paper9'"):
        load_scenario_config("paper9")
    with pytest.raises(ConfigError, match="does not exist"):
        load_scenario_config("/nonexistent/s.yaml")


def test_sideways_twist_moves_along_the_left_axis() -> None:
    traj = TwistTrajectory(
        Pose2D(3.0, -5.0, math.radians(120)), [(0.0, 0.45, 0.0, 5.0), (0.0, -0.45, 0.0, 5.0)], True
    )
    p = traj.pose(2.0)
    left = np.array([math.cos(math.radians(210)), math.sin(math.radians(210))])
    assert np.allclose([p.x, p.y], np.array([3.0, -5.0]) + 0.9 * left)
    assert p.yaw == pytest.approx(math.radians(120))  # mecanum: the heading stays
    back = traj.pose(10.0)  # one full period: back at the start
    assert (back.x, back.y) == pytest.approx((3.0, -5.0))
    assert angle_diff(back.yaw, math.radians(120)) == pytest.approx(0.0, abs=1e-9)
    assert traj.distance(7.0) == pytest.approx(0.45 * 7.0)
    assert np.allclose(traj.velocity(1.0), 0.45 * left)


def test_turning_twist_drives_a_circle() -> None:
    v, w = 0.3, math.radians(8.0)
    traj = TwistTrajectory(Pose2D(6.0, -1.0, math.pi), [(v, 0.0, w, 100.0)], False)
    r = v / w
    centre = np.array([6.0, -1.0 - r])  # heading -x, turning left: centre to the -y side
    for t in np.linspace(0, 30, 7):
        p = traj.pose(float(t))
        assert math.hypot(p.x - centre[0], p.y - centre[1]) == pytest.approx(r, abs=1e-9)
        assert p.yaw == pytest.approx(
            float(((math.pi + w * t) + math.pi) % (2 * math.pi) - math.pi), abs=1e-9
        )


def test_path_modes() -> None:
    loop = PathTrajectory(np.array([[0, 0], [2, 0], [2, 1]]), speed=1.0, mode="loop")
    assert loop.length == pytest.approx(3 + math.sqrt(5))
    assert loop.pose(2.5).as_tuple()[:2] == pytest.approx((2.0, 0.5))
    assert loop.pose(2.5).yaw == pytest.approx(math.pi / 2)
    ping = PathTrajectory(np.array([[0, 0], [4, 0]]), speed=2.0, mode="pingpong")
    p = ping.pose(3.0)  # 6 m: out 4, back 2
    assert (p.x, p.y) == pytest.approx((2.0, 0.0))
    assert abs(p.yaw) == pytest.approx(math.pi)
    assert ping.velocity(3.0) == pytest.approx((-2.0, 0.0))
    once = PathTrajectory(
        np.array([[0, 0], [1, 0]]), speed=1.0, mode="once", fixed_yaw=0.3, start_delay=1.0
    )
    assert (
        once.pose(0.5).x == 0.0
        and once.pose(10.0).x == 1.0
        and once.pose(1.5).yaw == pytest.approx(0.3)
    )
    assert once.velocity(10.0) == (0.0, 0.0)
