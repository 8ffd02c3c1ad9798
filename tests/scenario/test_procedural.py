"""Random halls (``random:<seed>``): reproducible, physical (the world's own check at every
tick), every actor in some robot's view, written out and read back by a run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.errors import ScenarioError
from coopmap.scenario import (
    World,
    load_scenario,
    load_scenario_config,
    make_source,
    run_scenario,
)
from coopmap.scenario.procedural import (
    MIN_VISIBLE,
    VIEW,
    parse_random_name,
    random_scenario,
)

SEEDS = (0, 5)


@pytest.fixture(scope="module")
def drawn() -> dict[int, object]:
    return {s: random_scenario(s) for s in SEEDS}


def test_the_same_seed_draws_the_same_hall(drawn) -> None:
    assert load_scenario_config(f"random:{SEEDS[0]}") == drawn[SEEDS[0]]
    a, b = (drawn[s] for s in SEEDS)
    assert a.model_dump() != b.model_dump()
    assert a.name == f"random_{SEEDS[0]}" and b.name == f"random_{SEEDS[1]}"


@pytest.mark.parametrize("seed", SEEDS)
def test_a_random_hall_is_a_full_physical_scenario(drawn, seed: int) -> None:
    cfg = drawn[seed]
    world = World(cfg)  # World.check: no overlap, in the hall, off racks
    assert len(cfg.robots) == 3
    assert {r.motion.type for r in cfg.robots} == {"static", "waypoints"}
    classes = {a.class_name for a in cfg.actors}
    assert len(cfg.actors) >= 10 and len(classes) >= 6 and "person" in classes
    moving = [a for a in cfg.actors if a.motion.type != "static"]
    assert len(moving) >= 3
    assert len(world.bodies) == len(cfg.robots) + len(cfg.actors)


@pytest.mark.parametrize("seed", SEEDS)
def test_every_actor_is_in_some_robots_view_most_of_the_run(drawn, seed: int) -> None:
    world = World(drawn[seed])
    times = np.arange(0.0, world.config.duration, 0.5)
    robots = len(world.config.robots)
    seen = np.zeros(len(world.bodies) - robots)
    for t in times:
        truth = world.truth(float(t))
        xy = truth.objects.params[robots:, :2]
        inside = np.zeros(len(xy), bool)
        for k in range(robots):
            s = world.sensor_pose(k, float(t))
            d = xy - [s.x, s.y]
            u = math.cos(s.yaw) * d[:, 0] + math.sin(s.yaw) * d[:, 1]
            v = -math.sin(s.yaw) * d[:, 0] + math.cos(s.yaw) * d[:, 1]
            inside |= (u >= VIEW[0]) & (u <= VIEW[1]) & (v >= VIEW[2]) & (v <= VIEW[3])
        seen += inside
    frac = seen / len(times)
    worst = int(np.argmin(frac))
    assert frac.min() >= MIN_VISIBLE, (world.config.actors[worst].name, frac.min())


def test_a_run_writes_the_drawn_scenario_and_reads_it_back(tmp_path, drawn) -> None:
    world = load_scenario(f"random:{SEEDS[0]}", duration=0.5)
    run_scenario(world, make_source("oracle"), tmp_path, progress=False)
    back = load_scenario_config(tmp_path / "scenario.yaml")
    assert back == world.config
    assert back.actors == drawn[SEEDS[0]].actors and back.hall == drawn[SEEDS[0]].hall


@pytest.mark.parametrize(
    ("name", "needle"),
    [("random:x7", "'x7'"), ("random:", "''"), ("random:-3", "'-3'"), ("random:1.5", "'1.5'")],
)
def test_a_bad_random_name_is_refused_with_its_value(name: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle):
        load_scenario_config(name)
    assert parse_random_name("paper1") is None
    with pytest.raises(ScenarioError, match="-1"):
        random_scenario(-1)


def test_an_actor_that_no_lidar_sees_is_left_out(drawn) -> None:
    # seed 5's first draw puts a chair behind a pallet box from every robot that faces
    # it: in the views all run, in no scan (its visibility in a run: 0.0)
    from coopmap.scenario.procedural import _draw

    raw = {a.name for a in _draw(5, 0).actors}
    kept = {a.name for a in drawn[5].actors}
    assert raw - kept == {"chair_1"}
    assert f"{len(kept)} actors" in drawn[5].description
