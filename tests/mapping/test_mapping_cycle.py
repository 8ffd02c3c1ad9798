"""The cycle policy: watermark, per-robot order, stale robots, pairing."""

from __future__ import annotations

import math

import pytest

from coopmap.mapping.config import CycleConfig
from coopmap.mapping.cycle import CyclePolicy, StampSync


def test_watermark_waits_for_every_robot_of_a_stamp() -> None:
    p = CyclePolicy(["a", "b"], CycleConfig(max_wait=0.5))
    assert p.steps(0.0) == [] and p.watermark(0.0) == -math.inf
    p.received("a", 1.0)
    assert p.steps(1.0) == []  # b has not reported yet: held at the first stamp
    p.received("b", 1.0)
    assert p.steps(1.0) == [1.0]
    p.received("b", 1.1)
    assert p.steps(1.1) == []  # a's frame of 1.1 may still come
    p.received("a", 1.1)
    assert p.steps(1.12) == [1.1]


def test_a_silent_robot_stops_holding_the_others_and_becomes_stale() -> None:
    p = CyclePolicy(["a", "b"], CycleConfig(max_wait=0.5, stale_after=0.5))
    for k in range(10):
        p.received("a", 0.1 * k)
        if k < 2:
            p.received("b", 0.1 * k)
    p.steps(0.9)
    assert p.last_step == pytest.approx(0.9)
    assert p.status(0.9) == {"a": "ok", "b": "stale"}


def test_one_step_per_stamp_in_order_and_late_frames_noted() -> None:
    p = CyclePolicy(["a"])
    for t in (0.3, 0.1, 0.2):
        p.received("a", t)
    assert p.steps(0.3) == [0.1, 0.2, 0.3]
    assert p.late == {"a": 2}


def test_pairing_of_a_robots_two_streams() -> None:
    p = CyclePolicy(["a"], CycleConfig(slop=0.05))
    assert p.pair("a", "detections", 1.0, "d1") is None
    assert p.pair("a", "segmentation", 1.02, "s1") == {"segmentation": "s1", "detections": "d1"}
    assert p.pair("a", "segmentation", math.nan, "bad") is None


def test_stamp_sync_rejects_bad_setup() -> None:
    with pytest.raises(ValueError, match="two distinct"):
        StampSync(["a"])
    with pytest.raises(ValueError, match="slop"):
        StampSync(["a", "b"], slop=-1)
