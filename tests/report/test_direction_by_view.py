"""scripts/direction_by_view.py: sensor bearings, direction statistics per robot view."""

from __future__ import annotations

import math

import numpy as np
import pytest
from script_loader import load_script

from coopmap.scenario.sources import OracleConfig, make_source
from coopmap.scenario.world import load_scenario


@pytest.fixture(scope="module")
def dbv():  # type: ignore[no-untyped-def]
    return load_script("direction_by_view")


def test_sensor_bearing_reference_values(dbv) -> None:  # type: ignore[no-untyped-def]
    body = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [2.0, 2.0]])
    yaw = np.array([0.0, 0.0, 0.0, math.pi / 2])
    front = dbv.sensor_bearing(body[:1], yaw[:1], np.array([3.0, 0.0]))
    left = dbv.sensor_bearing(body[1:2], yaw[1:2], np.array([0.0, 1.0]))
    behind = dbv.sensor_bearing(body[2:3], yaw[2:3], np.array([-1.0, 0.0]))
    ahead_of_turned = dbv.sensor_bearing(body[3:], yaw[3:], np.array([2.0, 5.0]))
    assert front[0] == pytest.approx(0.0)
    assert left[0] == pytest.approx(math.pi / 2)
    assert abs(behind[0]) == pytest.approx(math.pi)
    assert ahead_of_turned[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("flip_rate", "right"), [(0.0, 1.0), (1.0, 0.0)])
def test_oracle_directions_are_right_unless_flipped(dbv, flip_rate, right) -> None:  # type: ignore[no-untyped-def]
    source = make_source("oracle", config=OracleConfig(flip_rate=flip_rate, miss_rate=0.0))
    rows = dbv.sightings(load_scenario("paper1"), source, every=3, duration=0.7)
    assert rows, "paper1 shows the robots a person, a youBot and the other robots"
    assert {r.cls for r in rows} >= {"person", "youbot", "rbkairos"}
    assert not {r.cls for r in rows} & {"pallet_box", "cart"}  # yaw-symmetric: left out
    assert all(r.body != r.robot for r in rows)  # a robot never sees itself
    summary = dbv.summarise(rows)
    assert sum(v.n for v in summary) == len(rows)
    assert all(v.right == right for v in summary)
    assert all(-180 <= v.bearing_deg <= 180 for v in summary)


def test_bad_arguments_name_the_value(dbv) -> None:  # type: ignore[no-untyped-def]
    world, source = load_scenario("paper1"), make_source("oracle")
    with pytest.raises(ValueError, match="every must be >= 1 tick, got 0"):
        dbv.sightings(world, source, every=0)
    with pytest.raises(ValueError, match="match_distance must be > 0 m, got -1"):
        dbv.sightings(world, source, match_distance=-1)
