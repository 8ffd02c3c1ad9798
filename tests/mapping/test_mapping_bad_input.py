"""Bad input to the builder: dropped and counted, warned rate-limited, never a crash."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from mapping_helpers import POSES, box, feed, objects

from coopmap.boxes import Boxes
from coopmap.classes import DETECTION_ROBOT_SENSOR_OFFSET
from coopmap.errors import MappingError
from coopmap.geometry import Pose2D
from coopmap.mapping import MapBuilder, RobotFrame, StaticMap
from coopmap.mapping.cycle import CyclePolicy
from coopmap.mapping.guard import RateLimitedWarner
from coopmap.mapping.synthetic import synthetic_frame


def _frame_with(params: list[float], t: float = 0.0) -> RobotFrame:
    f = synthetic_frame("r1", t, POSES["r1"], box(3, 5.0, 3.0, w=0.8, l=1.2))
    good = f.detections
    extra = Boxes([3], [[2.0, 0.0, 0.0, 0.8, 1.2, 1.0, 0.0]], [0.9], frame="sensor")
    f.detections = Boxes.concat([good, extra])
    f.detections.params[-1] = params  # in-process, after Boxes' checks (a broken caller)
    return f


@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ([math.nan, 0.0, 0.0, 0.8, 1.2, 1.0, 0.0], "non_finite"),
        ([2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0], "bad_size"),
        ([2.0, 0.0, 0.0, 1e4, 1e4, 1.0, 0.0], "bad_size"),
        ([2.0, 0.0, 0.0, 1e9, 1e9, 1.0, 0.0], "bad_size"),
        ([1e9, 0.0, 0.0, 0.8, 1.2, 1.0, 0.0], "too_far"),
    ],
)
def test_absurd_boxes_are_dropped_counted_and_warned(
    hall: StaticMap, params: list[float], reason: str, caplog: pytest.LogCaptureFixture
) -> None:
    b = MapBuilder(hall)
    with caplog.at_level(logging.WARNING, logger="coopmap.mapping"):
        for k in range(5):
            b.submit(_frame_with(params, 0.1 * k))
            b.step(0.1 * k + 0.05)
    assert b.stats[f"dropped_{reason}"] == 5
    assert len([r for r in caplog.records if reason.replace("_", " ") in r.message]) == 1
    (pallet,) = objects(b)  # the good detection of each frame was used
    assert pallet.x == pytest.approx(5.0, abs=0.05)
    occ = b.render("occupancy")  # bounded: the map's own size
    assert occ.shape == hall.shape and (occ == 100).sum() < 2000


@pytest.mark.parametrize("shape", [(0, 0), (152,), (5000, 5000)])
def test_bad_class_maps_are_refused_and_the_builder_goes_on(
    builder: MapBuilder, shape: tuple[int, ...]
) -> None:
    good = synthetic_frame("r1", 0.0, POSES["r1"], box(3, 5.0, 3.0))
    bad = RobotFrame("r1", 0.0, POSES["r1"], good.detections, np.zeros(shape, np.uint8))
    with pytest.raises(MappingError, match="class_map shape"):
        builder.submit(bad)
    feed(builder, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0)
    assert len(objects(builder)) == 1


def test_a_pose_jump_restarts_the_robot_and_is_warned(
    builder: MapBuilder, caplog: pytest.LogCaptureFixture
) -> None:
    feed(builder, lambda t: Boxes.empty("map"), t1=1.0, robots=("r1",))
    with caplog.at_level(logging.WARNING, logger="coopmap.mapping"):
        far = Pose2D(100.0, -40.0, 1.0)
        builder.submit(synthetic_frame("r1", 1.0, far, Boxes.empty("map")))
        builder.step(1.05)
    assert builder.stats["pose_jumps"] == 1 and "jumped" in caplog.text
    pose, base = builder.robot_pose("r1"), far @ Pose2D(-DETECTION_ROBOT_SENSOR_OFFSET, 0, 0)
    assert (pose.x, pose.y) == pytest.approx((base.x, base.y), abs=1e-6)


def test_late_frames_are_dropped_and_warned_once(
    builder: MapBuilder, caplog: pytest.LogCaptureFixture
) -> None:
    mk = lambda t: synthetic_frame("r1", t, POSES["r1"], box(3, 5.0, 3.0))  # noqa: E731
    assert builder.submit(mk(0.5))
    builder.step(0.55)
    with caplog.at_level(logging.WARNING, logger="coopmap.mapping"):
        assert not builder.submit(mk(0.2))
        assert not builder.submit(mk(0.3))
    assert builder.stats["dropped_late"] == 2
    assert caplog.text.count("late frame") == 1  # rate-limited


def test_one_robot_at_1_hz_beside_one_at_10_hz(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    policy = CyclePolicy(["r1", "r2"], b.config.cycle)
    steps = []
    for k in range(40):
        t = 0.1 * k
        robots = ["r1"] + (["r2"] if k % 10 == 0 else [])
        for r in robots:
            f = synthetic_frame(r, t + 0.01, POSES[r], box(3, 5.0, 3.0, w=0.8, l=1.2))
            if b.submit(f):
                policy.received(r, f.stamp)
        for s in policy.steps(t + 0.02):
            b.step(s)
            steps.append(s)
    assert b.stats["frames"] == 40 + 4  # every frame of both robots was fused
    assert len(steps) >= 35  # the slow robot did not hold the fast one back
    (pallet,) = objects(b)
    assert pallet.seen_by == {"r1", "r2"}


def test_rate_limited_warner_counts_and_suppresses() -> None:
    now = [0.0]
    logged: list[str] = []
    w = RateLimitedWarner(10.0, logged.append, clock=lambda: now[0])
    assert w.warn("a", "first")
    assert not w.warn("a", "second")
    assert w.warn("b", "other kind")
    now[0] = 11.0
    assert w.warn("a", "third")
    assert logged == ["first", "other kind", "third (1 more since the last message)"]
    assert w.counts == {"a": 3, "b": 1}
