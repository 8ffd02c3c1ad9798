"""Behaviour of the central map builder (Algorithm A1 and its extensions)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mapping_helpers import AWAY, POSES, box, feed, objects

from coopmap.boxes import Boxes
from coopmap.classes import OBSTACLE
from coopmap.errors import MappingError
from coopmap.geometry import Pose2D
from coopmap.mapping import MapBuilder, MappingConfig, RobotFrame, StaticMap
from coopmap.mapping.synthetic import synthetic_frame


def test_robots_are_instances_with_their_class(builder: MapBuilder) -> None:
    feed(builder, lambda t: Boxes.empty("map"), t1=0.5)
    robots = {i.robot: i for i in builder.instances if i.is_robot}
    assert set(robots) == {"r1", "r2"}
    # on its base, 0.3 m behind the sensor pose (10, 3) it reports, facing -x
    assert robots["r2"].cls == 9 and robots["r2"].x == pytest.approx(10.3, abs=1e-6)
    assert robots["r2"].yaw == pytest.approx(-math.pi, abs=1e-6) or robots[
        "r2"
    ].yaw == pytest.approx(math.pi, abs=1e-6)
    assert len({i.id for i in builder.instances}) == 2


@pytest.mark.parametrize("with_stale_box", [False, True])
def test_two_poor_pairs_never_beat_one_good_one(hall: StaticMap, with_stale_box: bool) -> None:
    # a standing person at (5, 3); at 1.0 s the network reports a pallet box once 1.07 m
    # away (a tentative instance, never seen again); at 1.3 s a false person 0.55 m
    # beside the real one, inside her gate. Most matches (true -> box, false -> person)
    # would give her the false box and the box her own detection.
    b = MapBuilder(hall)
    person = box(0, 5.0, 3.0, w=0.5, l=0.6)
    feed(b, lambda t: person, t1=1.0, robots=("r1",))
    (before,) = objects(b)
    stale = box(3, 5.76, 3.76, w=0.8, l=1.2) if with_stale_box else Boxes.empty("map")
    for t, world in ((1.0, stale), (1.1, person), (1.2, person)):
        b.submit(synthetic_frame("r1", t, POSES["r1"], world))
        b.step(t + 0.05)
    false = box(0, 5.0, 2.45, w=0.5, l=0.6, gid=2)
    b.submit(synthetic_frame("r1", 1.3, POSES["r1"], Boxes.concat([person, false])))
    b.step(1.35)
    people = [i for i in b.instances if i.cls == 0]
    kept = next(i for i in people if i.id == before.id)
    assert (kept.x, kept.y) == pytest.approx((5.0, 3.0), abs=0.02)  # her own detection
    assert all(i.cls == 0 for i in objects(b))  # the box is no person


def test_a_robot_is_placed_on_its_base_behind_its_sensor(builder: MapBuilder) -> None:
    # r1's LiDAR sits 0.3 m ahead of its base, facing +y; r2 sees r1's body where it is
    sensor = Pose2D(2.0, 1.0, math.pi / 2)
    body = box(9, 2.0, 0.7, yaw=math.pi / 2, w=0.67, l=0.76)
    for t in np.arange(0, 1.0, 0.1):
        r1 = RobotFrame("r1", t, sensor, Boxes.empty("sensor"), np.zeros((152, 152), np.uint8))
        assert r1.sensor_offset == 0.3  # the simulated fleet's mount is the default
        builder.submit(r1)
        builder.submit(synthetic_frame("r2", t + 0.01, Pose2D(6.0, 0.7, math.pi), body))
        builder.step(t + 0.05)
    (kairos,) = [i for i in builder.instances if i.cls == 9 and i.robot == "r1"]
    assert (kairos.x, kairos.y) == pytest.approx((2.0, 0.7), abs=1e-6)
    assert "r2" in kairos.seen_by  # r2's box of its body is r1's instance, not a second one
    assert len([i for i in builder.instances if i.cls == 9]) == 2
    painted = builder.semantic_grid() == 9 + 1  # r1's footprint is painted on its base
    centres = builder.static_map.cell_centres()[painted]
    near = np.hypot(centres[:, 0] - 2.0, centres[:, 1] - 0.7) < 1.0
    assert near.sum() > 100 and centres[near].mean(axis=0) == pytest.approx((2.0, 0.7), abs=0.05)


def test_a_sensor_offset_that_is_not_finite_is_refused() -> None:
    frame = RobotFrame("r1", 0.0, Pose2D(), Boxes.empty("sensor"), np.zeros((152, 152), np.uint8))
    frame.sensor_offset = float("nan")
    with pytest.raises(MappingError, match=r"'r1': sensor_offset must be finite.*nan"):
        frame.validate()


def test_moving_object_seen_by_two_robots_keeps_one_id(builder: MapBuilder) -> None:
    feed(
        builder,
        lambda t: box(0, 2.0 + 0.9 * t, 3.5, w=0.5, l=0.35),
        t1=6.0,
        sigma_xy=0.05,
        sigma_yaw=0.05,
    )
    objs = objects(builder)
    assert len(objs) == 1
    person = objs[0]
    assert person.seen_by == {"r1", "r2"}
    assert person.x == pytest.approx(2.0 + 0.9 * 5.95, abs=0.1)
    assert builder.stats["new"] == 1  # never a second id


def test_velocity_of_constant_velocity_object_converges(builder: MapBuilder) -> None:
    v = np.array([0.4, -0.3])
    feed(
        builder,
        lambda t: box(8, 2.0 + v[0] * t, 5.0 + v[1] * t, w=0.38, l=0.58),
        t1=10.0,
        sigma_xy=0.05,
        sigma_yaw=0.05,
        seed=3,
    )
    (youbot,) = objects(builder)
    assert math.hypot(youbot.vx - v[0], youbot.vy - v[1]) < 0.05
    assert youbot.speed == pytest.approx(0.5, abs=0.05)


def test_static_object_has_near_zero_velocity_and_accurate_pose(builder: MapBuilder) -> None:
    feed(
        builder,
        lambda t: box(3, 5.0, 2.0, yaw=0.4, w=0.8, l=1.2),
        t1=5.0,
        sigma_xy=0.05,
        sigma_yaw=0.05,
        seed=1,
    )
    (pallet,) = objects(builder)
    assert pallet.speed < 0.05
    assert abs(pallet.x - 5.0) < 0.03 and abs(pallet.y - 2.0) < 0.03
    assert abs(pallet.yaw - 0.4) < 0.05


def test_reidentification_after_three_second_gap_keeps_id(builder: MapBuilder) -> None:
    def world(t: float) -> Boxes:
        return box(6, 4.0 if t < 2.0 else 4.5, 3.0, yaw=0.3)

    # visible until 2 s, out of every view 2..5 s (the robots look away), back 0.5 m on
    feed(builder, world, t1=2.0)
    (cart,) = objects(builder)
    feed(builder, world, t0=2.0, t1=5.0, poses=AWAY)
    (gone,) = objects(builder)
    assert gone.id == cart.id and gone.state == "held"  # a standing object: kept where it was
    feed(builder, world, t0=5.0, t1=6.0)
    (back,) = objects(builder)
    assert back.id == cart.id
    assert back.state == "tracked" and back.x == pytest.approx(4.5, abs=0.05)
    assert builder.stats["reidentified"] >= 1
    assert builder.stats["new"] == 1


def test_new_object_of_other_class_near_lost_instance_gets_new_id(builder: MapBuilder) -> None:
    feed(builder, lambda t: box(6, 4.0, 3.0), t1=1.0)
    feed(builder, lambda t: Boxes.empty("map"), t0=1.0, t1=3.0, poses=AWAY)
    feed(builder, lambda t: box(3, 4.2, 3.0, w=0.8, l=1.2), t0=3.0, t1=4.0)
    ids = {i.cls: i.id for i in objects(builder)}
    assert set(ids) == {6, 3} and ids[6] != ids[3]


def test_symmetric_class_yaw_flips_do_not_flip_the_track(builder: MapBuilder) -> None:
    # a cart (yaw-symmetric) whose detections flip by pi every other frame
    feed(
        builder,
        lambda t: box(6, 5.0, 3.0, yaw=0.5 + (math.pi if round(t * 100) % 20 >= 10 else 0.0)),
        t1=4.0,
    )
    (cart,) = objects(builder)
    assert abs(math.remainder(cart.yaw - 0.5, 2 * math.pi)) < 0.05
    assert builder.stats["flips_fixed"] > 10


def test_non_symmetric_flips_are_outvoted_then_a_real_turn_is_accepted(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    feed(b, lambda t: box(7, 5.0, 3.0, yaw=0.2, w=0.56, l=1.6), t1=1.0, robots=("r1",))
    flipped = lambda t: box(7, 5.0, 3.0, yaw=0.2 + math.pi, w=0.56, l=1.6)  # noqa: E731
    feed(b, flipped, t0=1.0, t1=1.3, robots=("r1",))
    (p,) = objects(b)
    assert abs(math.remainder(p.yaw - 0.2, 2 * math.pi)) < 0.05  # three flips outvoted
    feed(b, flipped, t0=1.3, t1=3.0, robots=("r1",))
    (p,) = objects(b)
    assert abs(math.remainder(p.yaw - 0.2 - math.pi, 2 * math.pi)) < 0.1  # it really turned
    assert b.stats["new"] == 1


@pytest.mark.parametrize("power", [1.0, 0.0])
def test_doubtful_flips_do_not_outvote_a_confident_direction(hall: StaticMap, power: float) -> None:
    # a pallet jack seen facing 0.2 rad with a sure direction (yaw_conf 0.9), then flipped
    # for 2 s by detections whose (sin, cos) is short (yaw_conf 0.05): the network's
    # "I cannot tell front from back"; with direction_confidence_power 0 they would win
    cfg = MappingConfig()
    # (the direction vote's arithmetic alone: without the standing heading histogram)
    yaw_cfg = {"direction_confidence_power": power, "still_histogram": False}
    cfg = cfg.model_copy(update={"yaw": cfg.yaw.model_copy(update=yaw_cfg)})
    b = MapBuilder(hall, cfg)
    sure = lambda t: box(7, 5.0, 3.0, yaw=0.2, w=0.56, l=1.6, yaw_conf=0.9)  # noqa: E731
    doubtful = lambda t: box(7, 5.0, 3.0, yaw=0.2 + math.pi, w=0.56, l=1.6, yaw_conf=0.05)  # noqa: E731
    feed(b, sure, t1=1.0, robots=("r1",))
    feed(b, doubtful, t0=1.0, t1=3.0, robots=("r1",))
    (p,) = objects(b)
    turned = abs(math.remainder(p.yaw - 0.2 - math.pi, 2 * math.pi)) < 0.1
    kept = abs(math.remainder(p.yaw - 0.2, 2 * math.pi)) < 0.1
    assert (kept, turned) == ((True, False) if power else (False, True))
    assert b.stats["flips_fixed"] == (20 if power else 5) and b.stats["new"] == 1


def test_double_detections_from_two_robots_give_one_instance(builder: MapBuilder) -> None:
    # both robots see a new pallet box in the very same cycle
    feed(builder, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0)
    assert len(objects(builder)) == 1
    assert builder.stats["new"] == 1


def test_duplicate_detection_in_one_frame_is_dropped(builder: MapBuilder) -> None:
    def dup(t: float) -> Boxes:
        return Boxes.concat([box(3, 5.0, 3.0, w=0.8, l=1.2), box(3, 5.05, 3.02, w=0.8, l=1.2)])

    feed(builder, dup, t1=1.0)
    assert len(objects(builder)) == 1
    assert builder.stats["doubles"] >= 1


def test_two_close_objects_of_one_class_stay_two(builder: MapBuilder) -> None:
    two = Boxes.concat(
        [box(2, 5.0, 3.0, w=0.62, l=0.62, gid=1), box(2, 5.0, 3.7, w=0.62, l=0.62, gid=2)]
    )
    feed(builder, lambda t: two, t1=2.0, sigma_xy=0.02, seed=4)
    objs = objects(builder)
    assert len(objs) == 2
    assert sorted(round(o.y, 1) for o in objs) == [3.0, 3.7]


def test_class_follows_the_score_weighted_votes_and_never_opens_a_second_instance(
    hall: StaticMap,
) -> None:
    b = MapBuilder(hall)
    feed(b, lambda t: box(6, 5.0, 3.0), t1=1.0, robots=("r1",))
    feed(b, lambda t: box(4, 5.0, 3.0), t0=1.0, t1=1.2, robots=("r1",))  # two votes for "table"
    assert [o.cls for o in objects(b)] == [6]
    feed(b, lambda t: box(4, 5.0, 3.0), t0=1.2, t1=3.0, robots=("r1",))  # table from now on
    (obj,) = objects(b)
    assert obj.cls == 4 and b.stats["class_switches"] == 1
    assert b.stats["new"] == 1 and 0.5 < obj.class_probability < 1.0


def test_confident_votes_outweigh_doubtful_ones(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    feed(b, lambda t: box(6, 5.0, 3.0), t1=0.3, robots=("r1",), score=0.4)
    feed(b, lambda t: box(4, 5.0, 3.0), t0=0.3, t1=0.5, robots=("r1",), score=0.95)
    assert [o.cls for o in objects(b)] == [4]


def test_low_confidence_detections_are_dropped(builder: MapBuilder) -> None:
    feed(builder, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0, score=0.2)
    assert objects(builder) == []
    assert builder.stats["low_confidence"] == 20


def test_single_false_positive_is_never_confirmed_and_removed(builder: MapBuilder) -> None:
    feed(
        builder,
        lambda t: box(1, 5.0, 3.0, w=0.4, l=0.4) if t < 0.05 else Boxes.empty("map"),
        t1=1.5,
        robots=("r1",),
    )
    assert objects(builder) == []
    assert builder.stats["removed"] == 1


def test_out_of_order_frames_of_one_robot_are_dropped(builder: MapBuilder) -> None:
    f = lambda t: synthetic_frame("r1", t, POSES["r1"], box(3, 5.0, 3.0, w=0.8, l=1.2))  # noqa: E731
    builder.submit(f(0.2))
    builder.step(0.25)
    builder.submit(f(0.1))  # older than the robot's last processed frame
    builder.step(0.3)
    assert builder.stats["dropped_late"] == 1
    assert builder.stats["frames"] == 1


def test_frames_are_applied_in_stamp_order_and_future_ones_wait(builder: MapBuilder) -> None:
    mk = lambda t, x: synthetic_frame("r1", t, POSES["r1"], box(8, x, 3.0, w=0.38, l=0.58))  # noqa: E731
    builder.submit(mk(0.30, 2.3))
    builder.submit(mk(0.10, 2.1))  # arrives late, but before the step: applied first
    builder.submit(mk(0.20, 2.2))
    builder.submit(mk(0.50, 2.5))  # in the future of this step
    builder.step(0.35)
    assert builder.stats["frames"] == 3 and builder.stats["dropped_late"] == 0
    (yb,) = objects(builder)
    assert yb.vx > 0.3  # moving forward: the frames were fused in stamp order
    builder.step(0.55)
    assert builder.stats["frames"] == 4


def test_stale_robot_is_marked_and_the_map_goes_on(builder: MapBuilder) -> None:
    world = lambda t: box(8, 2.0 + 0.5 * t, 3.0, w=0.38, l=0.58)  # noqa: E731
    feed(builder, world, t1=1.0)
    feed(builder, world, t0=1.0, t1=3.0, robots=("r1",))  # r2 stops sending
    assert builder.robot_status(builder.now) == {"r1": "ok", "r2": "stale"}
    states = {i.robot: i.state for i in builder.instances if i.is_robot}
    assert states == {"r1": "tracked", "r2": "stale"}
    (yb,) = objects(builder)
    assert yb.x == pytest.approx(2.0 + 0.5 * 2.95, abs=0.05) and yb.seen_by == {"r1", "r2"}


def test_old_instances_are_removed_after_max_age(hall: StaticMap) -> None:
    b = MapBuilder(hall, MappingConfig(max_age=2.0))
    feed(b, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0)
    feed(b, lambda t: Boxes.empty("map"), t0=1.0, t1=2.5, poses=AWAY)
    assert len(objects(b)) == 1
    feed(b, lambda t: Boxes.empty("map"), t0=2.5, t1=3.5, poses=AWAY)
    assert objects(b) == []
    assert [i.robot for i in b.instances] == ["r1", "r2"]  # robots stay


def test_render_modes_shapes_and_values(hall: StaticMap) -> None:
    hall.occupancy[:5, :] = -1  # an unknown strip
    hall.occupancy[-3:, :] = 100  # a wall
    b = MapBuilder(hall)
    feed(
        b,
        lambda t: Boxes.concat(
            [box(3, 5.0, 3.0, w=0.8, l=1.2), box(0, 3.0, 4.0, w=0.5, l=0.35, gid=2)]
        ),
        t1=1.0,
    )
    occ = b.render("occupancy")
    assert occ.shape == hall.shape and occ.dtype == np.int8
    assert set(np.unique(occ).tolist()) <= {-1, 0, 100}
    assert (occ[:5] == -1).all() and (occ[-3:] == 100).all()
    sem, inst = b.render("semantic"), b.render("instance")
    assert sem.shape == (*hall.shape, 3) and sem.dtype == np.uint8 and inst.shape == sem.shape
    seg = b.semantic_grid()
    assert set(np.unique(seg).tolist()) == {0, 1, 4, 10}  # person, pallet box, robots
    assert ((seg > 0) == ((occ == 100) & (hall.occupancy != 100))).sum() > 0.99 * seg.size
    with pytest.raises(MappingError, match="unknown render mode 'colour'"):
        b.render("colour")  # type: ignore[arg-type]


def test_painted_map_follows_the_segmentation(builder: MapBuilder, hall: StaticMap) -> None:
    objs = Boxes.concat(
        [box(3, 5.0, 3.0, yaw=0.7, w=0.8, l=1.2), box(7, 3.0, 5.0, yaw=-0.3, w=0.56, l=1.6, gid=2)]
    )
    feed(builder, lambda t: objs, t1=2.0, sigma_xy=0.03, sigma_yaw=0.03, seed=2)
    seg = builder.semantic_grid()
    centres = hall.cell_centres()
    gt = np.zeros(hall.shape, np.uint8)
    for k in range(len(objs)):
        inside = objs[k].contains_points(
            np.concatenate([centres.reshape(-1, 2), np.full((seg.size, 1), 0.5)], axis=1)
        )
        gt.reshape(-1)[inside[0]] = objs.cls[k] + 1
    for v in (4, 8):
        tp = ((seg == v) & (gt == v)).sum()
        assert tp / ((seg == v) | (gt == v)).sum() > 0.8


def test_id_grid_and_table(builder: MapBuilder) -> None:
    feed(builder, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0)
    rows = builder.table()
    assert [r["class"] for r in rows] == ["rbkairos", "rbkairos", "pallet_box"]
    pallet = rows[2]
    assert pallet["seen_by"] == "r1;r2" and pallet["state"] == "tracked"
    ids = set(np.unique(builder.id_grid()).tolist())
    assert ids == {0, *(r["id"] for r in rows)}


def test_submit_rejects_bad_frames(builder: MapBuilder) -> None:
    good = synthetic_frame("r1", 0.0, POSES["r1"], box(3, 5.0, 3.0))
    bad = RobotFrame("r1", 0.0, POSES["r1"], good.detections, np.zeros((10, 10), np.uint8))
    with pytest.raises(MappingError, match=r"class_map shape \(10, 10\)"):
        builder.submit(bad)
    with pytest.raises(MappingError, match=r"0\.\.14 or 255 \(obstacle\), got 200"):
        builder.submit(
            RobotFrame("r1", 0.0, POSES["r1"], good.detections, np.full((152, 152), 200, np.uint8))
        )
    with pytest.raises(MappingError, match="sensor frame, got 'map'"):
        builder.submit(
            RobotFrame("r1", 0.0, POSES["r1"], good.detections.with_(frame="map"), good.class_map)
        )
    with pytest.raises(MappingError, match="stamp must be finite"):
        builder.submit(RobotFrame("r1", math.nan, POSES["r1"], good.detections, good.class_map))
    with pytest.raises(MappingError, match="unknown robot 'r9'"):
        builder.robot_pose("r9")


def test_robot_seen_by_another_is_not_doubled(builder: MapBuilder) -> None:
    # r2 sees r1's body (an rbkairos) standing on r1's base, 0.3 m behind its sensor
    def world(t: float) -> Boxes:
        return box(9, -0.3, 3.0, w=0.67, l=0.76)

    rng = np.random.default_rng(0)
    for t in np.arange(0, 1.0, 0.1):
        builder.submit(synthetic_frame("r1", t, POSES["r1"], Boxes.empty("map")))
        builder.submit(
            synthetic_frame(
                "r2", t + 0.01, Pose2D(8.0, 3.0, math.pi), world(t), rng=rng, sigma_xy=0.03
            )
        )
        builder.step(t + 0.05)
    kairos = [i for i in builder.instances if i.cls == 9]
    assert sorted(i.robot or "" for i in kairos) == ["r1", "r2"]
    r1 = next(i for i in kairos if i.robot == "r1")
    assert "r2" in r1.seen_by and r1.x == pytest.approx(-0.3, abs=1e-6)


def test_walking_person_reidentified_after_three_seconds_out_of_view(builder: MapBuilder) -> None:
    # walks along +y at 0.8 m/s; the robots cannot see 2.5 < y < 5.0 (3.1 s)
    def world(t: float) -> Boxes:
        y = -1.0 + 0.8 * t
        blind = 2.5 < y < 5.0
        return Boxes.empty("map") if blind else box(0, 5.0, y, yaw=math.pi / 2, w=0.5, l=0.35)

    feed(builder, world, t1=9.0, sigma_xy=0.03, seed=5)
    (person,) = objects(builder)
    assert person.state == "tracked" and person.y == pytest.approx(-1.0 + 0.8 * 8.95, abs=0.1)
    assert builder.stats["new"] == 1 and builder.stats["reidentified"] == 1


def test_lost_moving_instance_is_not_painted_but_kept(builder: MapBuilder) -> None:
    feed(builder, lambda t: box(8, 2.0 + 0.5 * t, 3.0, w=0.38, l=0.58), t1=2.0)
    assert (builder.semantic_grid() == 9).any()  # youbot painted while tracked
    feed(builder, lambda t: Boxes.empty("map"), t0=2.0, t1=4.0)
    (yb,) = objects(builder)
    assert yb.state == "lost" and yb.vx == 0.0
    assert not (builder.semantic_grid() == 9).any()  # where it is now is unknown
    feed(builder, lambda t: Boxes.empty("map"), t0=4.0, t1=13.0)
    assert objects(builder) == []  # lost_dynamic_max_age


def test_held_static_instance_stays_painted(builder: MapBuilder) -> None:
    feed(builder, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=1.0)
    feed(builder, lambda t: Boxes.empty("map"), t0=1.0, t1=4.0, poses=AWAY)
    (pallet,) = objects(builder)
    assert pallet.state == "held" and (builder.semantic_grid() == 4).sum() > 100


def test_removed_object_leaves_the_map_within_a_second(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    feed(b, lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2), t1=3.0, robots=("r1",))
    (pallet,) = objects(b)
    assert pallet.existence > 0.95
    feed(b, lambda t: Boxes.empty("map"), t0=3.0, t1=3.9, robots=("r1",))  # seen empty
    assert objects(b) == [] and not (b.semantic_grid() == 4).any()
    assert b.stats["removed_free_space"] == 1


@pytest.mark.parametrize("offset", [0.0, 0.15])
def test_an_object_seen_only_by_its_near_face_is_not_free_space(
    hall: StaticMap, offset: float
) -> None:
    # the detector loses a pallet box for 2 s; the LiDAR sees only its face towards r1 (a
    # line of OBSTACLE cells; the rest is hidden behind it), and the instance sits up to
    # 0.15 m beyond the box (where its last boxes had put it): still support
    b = MapBuilder(hall)
    feed(b, lambda t: box(3, 5.0 + offset, 3.0, w=0.8, l=1.2), t1=3.0, robots=("r1",))
    pallet = box(3, 5.0, 3.0, w=0.8, l=1.2)  # l along x: its near face at x = 4.4
    for t in np.arange(3.0, 5.0 - 1e-9, 0.1):
        f = synthetic_frame("r1", float(t), POSES["r1"], pallet)
        rows = np.nonzero(f.class_map.any(axis=1))[0]
        cm = np.zeros_like(f.class_map)
        cm[rows[0]] = np.where(f.class_map[rows[0]] > 0, OBSTACLE, 0)  # the near face
        assert b.submit(RobotFrame(f.robot, f.stamp, f.pose, f.detections[:0], cm, f.geometry))
        b.step(float(t) + 0.05)
    (kept,) = objects(b)
    assert kept.existence > 0.95 and b.stats["free_space"] == 0 and b.stats["misses"] >= 19


def test_object_the_network_misses_but_the_lidar_sees_is_not_free_space(hall: StaticMap) -> None:
    # the detector loses the pallet box for 2 s, but its returns are in the published
    # segmentation as OBSTACLE (255): that is support, not free space
    b = MapBuilder(hall)
    pallet_at = lambda t: box(3, 5.0, 3.0, w=0.8, l=1.2)  # noqa: E731
    feed(b, pallet_at, t1=3.0, robots=("r1",))
    painted = int((b.semantic_grid() == 4).sum())
    for t in np.arange(3.0, 5.0 - 1e-9, 0.1):
        f = synthetic_frame("r1", float(t), POSES["r1"], pallet_at(t))
        cm = np.where(f.class_map > 0, OBSTACLE, 0).astype(np.uint8)
        assert b.submit(RobotFrame(f.robot, f.stamp, f.pose, f.detections[:0], cm, f.geometry))
        b.step(float(t) + 0.05)
    (pallet,) = objects(b)
    assert pallet.existence > 0.95 and b.stats["removed_free_space"] == 0
    assert b.stats["free_space"] == 0 and b.stats["misses"] >= 19  # seen, unmatched, supported
    assert int((b.semantic_grid() == 4).sum()) == painted  # still painted, not grown


def test_obstacle_cells_are_not_an_instance_footprint(hall: StaticMap) -> None:
    # the head segments half of a detected pallet box: the other half painted the same
    # whether the segmentation marks its returns OBSTACLE or leaves it background
    def frame_at(t: float, other_half: int) -> RobotFrame:
        f = synthetic_frame("r1", t, POSES["r1"], box(3, 5.0, 3.0, w=0.8, l=1.2))
        cm = f.class_map.copy()
        rows = np.flatnonzero(cm.any(axis=1))
        far = rows[len(rows) // 2 :]
        cm[far] = np.where(cm[far] > 0, other_half, 0)
        return RobotFrame(f.robot, f.stamp, f.pose, f.detections, cm, f.geometry)

    painted = {}
    for other_half in (0, OBSTACLE, 4):
        b = MapBuilder(hall)
        for t in np.arange(0.0, 2.0 - 1e-9, 0.1):
            assert b.submit(frame_at(float(t), other_half))
            b.step(float(t) + 0.05)
        painted[other_half] = int((b.semantic_grid() == 4).sum())
    assert painted[OBSTACLE] == painted[0] < 0.75 * painted[4]  # half the box, not all of it


@pytest.mark.parametrize(("gate", "pulled"), [("instance", False), ("pair", True)])
def test_a_large_false_box_beside_a_walker_does_not_take_her_instance(
    hall: StaticMap, gate: str, pulled: bool
) -> None:
    # random_8 (a random hall): a lift box (0.8 x 1.3 m, score 0.36) the network put over
    # a walker and her neighbour, 0.2 m from her instance, beside her own detection 0.1 m
    # from it; leaving the lift unmatched cost its own 1.05 m ray: it took her instance
    # (its centre and its class vote) and her own detection was left out
    cfg = MappingConfig.model_validate({"association": {"unmatched_gate": gate}})
    b = MapBuilder(hall, cfg)
    feed(b, lambda t: box(0, 5.0, 3.0, w=0.5, l=0.35), t1=1.5, robots=("r1",))
    (her,) = objects(b)
    lift = box(13, 5.0, 2.8, w=0.8, l=1.3, gid=2).with_(score=np.array([0.36], np.float32))
    frame = synthetic_frame("r1", 1.5, POSES["r1"], box(0, 5.0, 3.1, w=0.5, l=0.35))
    frame.detections = Boxes.concat(
        [frame.detections, lift.transform(POSES["r1"].inverse(), "sensor")]
    )
    b.submit(frame)
    b.step(1.55)
    mine = next(i for i in b.instances if i.id == her.id)
    assert (mine.y < 3.0) == pulled  # towards the lift's centre, or her detection's
    assert (mine.class_probability < 1.0) == pulled  # the lift's vote
