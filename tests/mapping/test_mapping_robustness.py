"""The builder with a noisy detector: class flips, phantoms, free space, yaw flips, swaps."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from mapping_helpers import AWAY, POSES, box, feed, feed_steps, objects

from coopmap.boxes import Boxes
from coopmap.geometry import Pose2D
from coopmap.mapping import MapBuilder, MappingConfig, StaticMap
from coopmap.mapping.association import at_region_edge
from coopmap.mapping.synthetic import synthetic_frame


def test_class_flips_never_open_a_second_instance(builder: MapBuilder) -> None:
    # a youBot the network calls a Pioneer 3-AT every third frame, 3 cm apart
    def world(t: float) -> Boxes:
        flip = round(t * 10) % 3 == 0
        return box(12 if flip else 8, 5.0 + (0.03 if flip else 0.0), 3.0, w=0.38, l=0.58)

    feed(builder, world, t1=3.0)
    (youbot,) = objects(builder)
    assert youbot.cls == 8 and builder.stats["new"] == 1
    assert 0.55 < youbot.class_probability < 0.8  # the posterior knows it was doubted


def test_intermittent_phantom_on_empty_segmentation_is_never_confirmed(
    builder: MapBuilder,
) -> None:
    for k in range(30):  # a "cart" every other frame where the segmentation shows nothing
        t = 0.1 * k
        phantom = box(6, 5.0, 3.0) if k % 2 == 0 else Boxes.empty("map")
        f = synthetic_frame("r1", t, POSES["r1"], phantom)
        f.class_map[:] = 0
        builder.submit(f)
        builder.step(t + 0.05)
        assert objects(builder) == []
    assert builder.stats["free_space"] > 5


def test_occluded_object_keeps_its_existence(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    feed(b, lambda t: box(3, 6.0, 3.0, w=0.8, l=1.2), t1=1.0, robots=("r1",))
    (pallet,) = objects(b)
    for k in range(20):  # something stands between r1 and the pallet: segmented, no box
        t = 1.0 + 0.1 * k
        f = synthetic_frame("r1", t, POSES["r1"], box(1, 3.0, 3.0, w=0.6, l=0.6))
        f.detections = Boxes.empty("sensor")
        b.submit(f)
        b.step(t + 0.05)
    (kept,) = objects(b)
    assert kept.id == pallet.id and b.stats["free_space"] == 0


def test_walking_person_heading_follows_the_motion_despite_flips(builder: MapBuilder) -> None:
    rng = np.random.default_rng(7)
    flips = rng.random(200) < 0.35  # the network's direction is wrong a third of the time

    def world(t: float) -> Boxes:
        k = round(t * 100)
        yaw = math.pi / 2 + (math.pi if flips[k // 10] else 0.0) + rng.normal(0, 0.3)
        return box(0, 5.0, 0.0 + 0.8 * t, yaw=yaw, w=0.5, l=0.35)

    feed(builder, world, t1=6.0, sigma_xy=0.03)
    (person,) = objects(builder)
    assert abs(math.remainder(person.yaw - math.pi / 2, 2 * math.pi)) < 0.15
    assert builder.stats["motion_heading"] > 50


def test_boxes_turned_by_a_quarter_keep_w_and_l(builder: MapBuilder) -> None:
    def world(t: float) -> Boxes:
        if round(t * 10) % 2:
            return box(3, 5.0, 3.0, yaw=0.4 + math.pi / 2, w=1.2, l=0.8)  # the same box
        return box(3, 5.0, 3.0, yaw=0.4, w=0.8, l=1.2)

    feed(builder, world, t1=2.0)
    (pallet,) = objects(builder)
    assert pallet.w == pytest.approx(0.8, abs=0.02) and pallet.l == pytest.approx(1.2, abs=0.02)
    assert abs(math.remainder(pallet.yaw - 0.4, math.pi)) < 0.05
    assert builder.stats["swaps_fixed"] > 5


def test_confident_detections_weigh_more(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    for k in range(30):
        t = 0.1 * k
        good = synthetic_frame("r1", t, POSES["r1"], box(3, 5.0, 3.0, w=0.8, l=1.2), score=0.95)
        bad = synthetic_frame("r2", t, POSES["r2"], box(3, 5.3, 3.0, w=0.8, l=1.2), score=0.35)
        b.submit(good)
        b.submit(bad)
        b.step(t + 0.05)
    (pallet,) = objects(b)
    assert 5.0 < pallet.x < 5.0 + 0.3 * 0.35 / (0.35 + 0.95) + 0.02  # score-weighted mean


def test_person_turning_round_unseen_keeps_its_id(builder: MapBuilder) -> None:
    # walks +x at 1.1 m/s, is missed for 0.6 s while it turns round at x = 6, walks back:
    # the constant-velocity prediction runs on 0.66 m past the turn, the person is
    # 0.66 m behind it, both beyond a person's ray (0.43 m) of the prediction
    def x_at(t: float) -> float:
        return 3.0 + 1.1 * t if t < 2.7 else 6.0 - 1.1 * (t - 2.7)

    def world(t: float) -> Boxes:
        if 2.5 <= t < 3.1:
            return Boxes.empty("map")
        return box(0, x_at(t), 3.0, yaw=0.0 if t < 2.7 else math.pi, w=0.5, l=0.35)

    feed(builder, world, t1=5.0, sigma_xy=0.02)
    (person,) = objects(builder)
    assert builder.stats["new"] == 1  # never a second instance
    assert abs(person.x - x_at(4.95)) < 0.3 and person.vx < -0.5


def _corner(
    cls: int,
    start: tuple[float, float],
    speed: float,
    t_turn: float,
    w: float,
    l: float,  # noqa: E741
) -> Callable[[float], Boxes]:
    """The box of an object going +x from ``start`` at ``speed`` m/s that turns by 90
    degrees at ``t_turn`` s and goes on +y (an instant turn, facing its travel)."""
    x0, y0 = start

    def at(t: float) -> Boxes:
        if t < t_turn:
            return box(cls, x0 + speed * t, y0, yaw=0.0, w=w, l=l)
        x1 = x0 + speed * t_turn
        return box(cls, x1, y0 + speed * (t - t_turn), yaw=math.pi / 2, w=w, l=l)

    return at


def _corner_heading_errors(hall: StaticMap, gate: float) -> np.ndarray:
    """|heading - truth| (rad) of a person walking +x at 0.9 m/s who turns to +y at
    t = 3 s, seen with 0.12 rad yaw noise, at every step from 0.2 s to 1.5 s after
    (q from the averaged NIS only: the velocity lags the corner)."""
    from coopmap.mapping.config import MappingConfig

    cfg = MappingConfig()
    cfg.yaw.motion_gate = gate
    cfg.kalman.nis_instant = None
    b = MapBuilder(hall, cfg)

    world = _corner(0, (2.0, 2.0), 0.9, 3.0, w=0.5, l=0.35)

    errors = []
    for k in range(45):
        t0 = 0.1 * k
        feed(b, world, t0=t0, t1=t0 + 0.1, sigma_xy=0.02, sigma_yaw=0.12, seed=k)
        if 3.2 <= t0 + 0.05 <= 4.5:
            (person,) = objects(b)
            errors.append(abs(math.remainder(person.yaw - math.pi / 2, 2 * math.pi)))
    return np.array(errors)


def test_turning_person_heading_follows_the_detections_not_the_lagging_velocity(
    hall: StaticMap,
) -> None:
    # after a sharp corner the Kalman velocity still points the old way for a few
    # tenths of a second; the detections' axis, 90 degrees off it, leads the heading
    gated = _corner_heading_errors(hall, gate=3.0)
    ungated = _corner_heading_errors(hall, gate=1e3)  # the motion heading always used
    assert ungated.max() > 1.0  # snapped back to the old direction
    assert gated.max() < 0.6 and gated.mean() < 0.8 * ungated.mean()


def _turn_around(hall: StaticMap, instant: bool) -> tuple[np.ndarray, float]:
    """A person walking +x at 0.9 m/s turns round on the spot at t = 3 s (yaw 0 -> pi)
    and walks back, seen every 0.1 s (0.02 m, 0.1 rad noise). Returns |heading - truth|
    (rad) at each step of the 1 s after the turn and vx (m/s) 0.15 s after it."""
    from coopmap.mapping.config import MappingConfig

    cfg = MappingConfig()
    cfg.kalman.nis_instant = 13.8 if instant else None
    b = MapBuilder(hall, cfg)

    def world(t: float) -> Boxes:
        if t < 3.0:
            return box(0, 2.0 + 0.9 * t, 2.0, yaw=0.0, w=0.5, l=0.35)
        return box(0, 4.7 - 0.9 * (t - 3.0), 2.0, yaw=math.pi, w=0.5, l=0.35)

    errors, vx = [], math.nan
    for k in range(40):
        t0 = 0.1 * k
        feed(b, world, t0=t0, t1=t0 + 0.1, sigma_xy=0.02, sigma_yaw=0.1, seed=k)
        t = t0 + 0.05
        if 3.0 <= t <= 4.0:
            (person,) = objects(b)
            errors.append(abs(math.remainder(person.yaw - math.pi, 2 * math.pi)))
            if abs(t - 3.15) < 0.06:
                vx = person.vx
    return np.array(errors), vx


def test_turn_around_is_answered_in_the_same_update(hall: StaticMap) -> None:
    # the averaged NIS rises over several updates, so the velocity (and the heading that
    # follows it) lagged a walker's reversal; the update's own NIS raises q at once
    now, vx_now = _turn_around(hall, instant=True)
    avg, vx_avg = _turn_around(hall, instant=False)
    assert np.count_nonzero(now > math.pi / 2) <= 2 < np.count_nonzero(avg > math.pi / 2)
    assert vx_now < 0.3 < 0.6 < vx_avg  # 0.15 s after the turn: braked vs still walking on
    assert now[-5:].max() < 0.3  # walking back, the heading settled


def test_heading_modes_of_histograms_with_outliers() -> None:
    from coopmap.mapping.estimation import heading_bins, heading_modes

    rng = np.random.default_rng(0)
    rows, truths = [], [0.0, 1.0, -2.5, 3.0]
    for truth in truths:  # a third of the views right (0.05 rad noise), the rest anywhere
        yaw = np.concatenate([truth + rng.normal(0, 0.05, 30), rng.uniform(-np.pi, np.pi, 60)])
        rows.append(np.bincount(heading_bins(yaw, 36), minlength=36))
    # half the views flipped by pi: the axis is clear, the front is not
    yaw = np.concatenate([0.4 + rng.normal(0, 0.05, 20), 0.4 + np.pi + rng.normal(0, 0.05, 20)])
    rows.append(np.bincount(heading_bins(yaw, 36), minlength=36))
    hist = np.array(rows, float)
    axis, ok, front, dominance = heading_modes(hist, 10.0, 0.2)
    assert ok.all() and (dominance[:4] > 3).all() and dominance[4] < 1.5
    np.testing.assert_allclose(np.angle(np.exp(1j * (front[:4] - truths))), 0, atol=0.06)
    folded = (np.array([*truths, 0.4]) + np.pi / 2) % np.pi - np.pi / 2
    np.testing.assert_allclose(np.angle(np.exp(2j * (axis - folded))), 0, atol=0.12)
    assert (np.abs(axis) <= np.pi / 2).all()
    # too little weight, or spread evenly: no mode
    _, ok_small, _, dom_small = heading_modes(hist * 0.1, 10.0, 0.2)
    _, ok_flat, _, _ = heading_modes(np.full((1, 36), 5.0), 10.0, 0.2)
    assert not ok_small.any() and not ok_flat.any() and not dom_small.any()
    assert heading_bins(np.array([-np.pi, np.pi - 1e-9, 0.0, 3 * np.pi]), 36).tolist() == [
        0,
        35,
        18,
        0,
    ]


@pytest.mark.parametrize("histogram", [True, False])
def test_standing_round_robot_takes_the_mode_of_its_headings(
    hall: StaticMap, histogram: bool
) -> None:
    # a Robotino facing 0.7 rad whose detected yaw is right (4 cm noise) in 30 % of the
    # views and anywhere on the circle in the rest, as the network does with a round robot
    from coopmap.mapping import MappingConfig

    cfg = MappingConfig()
    cfg = cfg.model_copy(update={"yaw": cfg.yaw.model_copy(update={"still_histogram": histogram})})
    b = MapBuilder(hall, cfg)
    rng = np.random.default_rng(4)

    def world(t: float) -> Boxes:
        right = rng.random() < 0.3
        yaw = 0.7 + rng.normal(0, 0.04) if right else rng.uniform(-np.pi, np.pi)
        return box(11, 5.0, 3.0, yaw=yaw, w=0.37, l=0.37, yaw_conf=0.6)

    errors = []
    for t0 in np.arange(0.0, 10.0, 1.0):
        feed(b, world, t0=t0, t1=t0 + 1.0)
        if t0 >= 4.0:  # after the first 5 s
            (robotino,) = objects(b)
            errors.append(abs(math.remainder(robotino.yaw - 0.7, 2 * math.pi)))
    if histogram:
        assert max(errors) < 0.1 and b.stats["mode_axis"] > 0 and b.stats["mode_front"] > 0
    else:  # the filter follows the outliers
        assert max(errors) > 0.3


def test_heading_histogram_is_cleared_while_moving_and_lets_a_real_turn_win(
    hall: StaticMap,
) -> None:
    # a pallet jack standing at 0.2 rad for 3 s, then turned round in place (standing again)
    b = MapBuilder(hall)
    feed(b, lambda t: box(7, 5.0, 3.0, yaw=0.2, w=0.56, l=1.6), t1=3.0)
    feed(b, lambda t: box(7, 5.0, 3.0, yaw=0.2 + math.pi, w=0.56, l=1.6), t0=3.0, t1=8.0)
    (jack,) = objects(b)
    assert abs(math.remainder(jack.yaw - 0.2 - math.pi, 2 * math.pi)) < 0.05
    slot = int(b._store.active()[~b._store.is_robot[b._store.active()]][0])
    assert b._store.yaw_hist[slot].sum() > 40
    # pushed off at 0.8 m/s along 0 rad: the map-frame histogram is dropped (the object
    # may turn) and one relative to its travel starts; the heading follows the detections
    feed(b, lambda t: box(7, 5.0 + 0.8 * (t - 8.0), 3.0, yaw=0.0, w=0.56, l=1.6), t0=8.0, t1=10.0)
    (jack,) = objects(b)
    assert b._store.hist_frame[slot] == 1  # relative to the direction of travel
    # only the detections since it moved: 2 s x 10 Hz x 2 robots x score 0.9
    assert 0 < b._store.yaw_hist[slot].sum() <= 36.0
    assert abs(math.remainder(jack.yaw, 2 * math.pi)) < 0.1
    # a person (who faces her travel: the motion heading serves) keeps no histogram
    b2 = MapBuilder(hall)
    feed(b2, lambda t: box(0, 2.0 + 0.8 * t, 3.0, yaw=0.0, w=0.5, l=0.35), t1=3.0)
    active = b2._store.active()
    slot2 = int(active[~b2._store.is_robot[active]][0])
    assert b2._store.hist_frame[slot2] == -1 and b2._store.yaw_hist[slot2].sum() == 0.0


@pytest.mark.parametrize("travel", [True, False])
def test_holonomic_robot_driving_sideways_keeps_its_heading(hall: StaticMap, travel: bool) -> None:
    # a youBot drives sideways (heading pi/2 off its travel) at 0.4 m/s along +x and
    # back; the network's yaw of it is right in 35 % of the views and anywhere in the
    # rest. Relative to its travel the right views pile up; the filter alone follows
    # the outliers. It faces +y (pi/2) throughout.
    from coopmap.mapping import MappingConfig

    cfg = MappingConfig()
    cfg = cfg.model_copy(update={"yaw": cfg.yaw.model_copy(update={"travel_histogram": travel})})
    b = MapBuilder(hall, cfg)
    rng = np.random.default_rng(5)

    def x_at(t: float) -> float:
        return 2.0 + 0.4 * t if t < 10.0 else 6.0 - 0.4 * (t - 10.0)

    def world(t: float) -> Boxes:
        right = rng.random() < 0.35
        yaw = math.pi / 2 + rng.normal(0, 0.04) if right else rng.uniform(-np.pi, np.pi)
        return box(8, x_at(t), 3.0, yaw=yaw, w=0.38, l=0.58, yaw_conf=0.6)

    errors = []
    for t0 in np.arange(0.0, 16.0, 0.5):
        feed(b, world, t0=t0, t1=t0 + 0.5)
        if 4.0 <= t0 < 9.5 or t0 >= 13.0:  # settled, away from the reversal at 10 s
            (youbot,) = objects(b)
            errors.append(abs(math.remainder(youbot.yaw - math.pi / 2, math.pi)))
    errors = np.array(errors)
    if travel:
        assert np.median(errors) < 0.1 and errors.max() < 0.3 and b.stats["mode_axis"] > 0
    else:
        assert errors.max() > 0.3


def test_a_pair_turning_round_on_the_spot_keeps_its_ids(hall: StaticMap) -> None:
    # two people 0.7 m apart at 1.4 m/s along +x, then back at once (as the scenarios'
    # ping-pong walkers do): the filters overshoot and lag the turn; the detections go on
    # from where they were seen (before: four instances for the two)
    b = MapBuilder(hall)

    def x(t: float) -> float:
        return 2.0 + 1.4 * t if t < 3.0 else 2.0 + 1.4 * 3.0 - 1.4 * (t - 3.0)

    def world(t: float) -> Boxes:
        rows = [[x(t), y, 0.5, 0.5, 0.35, 1.0, 0.0] for y in (3.0, 3.7)]
        return Boxes([0, 0], rows, ids=[1, 2], frame="map")

    feed(b, world, t1=5.0, robots=("r1",))
    people = objects(b)
    assert b.stats["new"] == 2 and len(people) == 2
    for p in people:
        assert p.x == pytest.approx(x(4.95), abs=0.15) and p.vx < -1.0


def test_hidden_instance_heading_turns_only_briefly_at_its_yaw_rate(hall: StaticMap) -> None:
    # a Robotino turning on the spot at 1 rad/s is hidden at t = 2 s: its position holds,
    # its heading follows the yaw rate for heading_coast_time (0.3 s), then holds too
    # (a rate from a few noisy detections must not turn a hidden robot round)
    b = MapBuilder(hall)

    def world(t: float) -> Boxes:
        if t >= 2.0:
            return Boxes.empty("map")
        return box(11, 5.0, 3.0, yaw=0.3 + 1.0 * t, w=0.37, l=0.37)

    feed(b, world, t1=2.0)
    (robotino,) = objects(b)
    seen = robotino.yaw
    feed(b, world, t0=2.0, t1=3.0, poses=AWAY)  # nobody looks: no free-space evidence
    (robotino,) = objects(b)
    turned = math.remainder(robotino.yaw - seen, 2 * math.pi)
    assert 0.2 < turned < 0.45  # ~0.3 s x 1 rad/s, not 1 s x 1 rad/s


@pytest.mark.parametrize("gate_time", [1.0, None])
def test_motion_gate_gives_way_to_a_lasting_disagreement(
    hall: StaticMap, gate_time: float | None
) -> None:
    # a P3-DX drives +x at 0.5 m/s; the network's axis of the nearly square robot is
    # turned by pi/2 in every view (yaw_conf low): a turn would be over within a second,
    # so after motion_gate_time the motion heading is used all the same
    from coopmap.mapping import MappingConfig

    cfg = MappingConfig()
    cfg = cfg.model_copy(update={"yaw": cfg.yaw.model_copy(update={"motion_gate_time": gate_time})})
    b = MapBuilder(hall, cfg)
    feed(
        b,
        lambda t: box(10, 2.0 + 0.5 * t, 3.0, yaw=math.pi / 2, w=0.38, l=0.455, yaw_conf=0.3),
        t1=4.0,
        sigma_xy=0.01,
        sigma_yaw=0.15,
    )
    (p3dx,) = objects(b)
    err = abs(math.remainder(p3dx.yaw, 2 * math.pi))
    if gate_time is not None:
        assert err < 0.2 and b.stats["motion_heading"] > 0
    else:  # the gate holds: the detections' wrong axis stays
        assert err > 1.0


def test_region_edge_flags_footprints_reaching_the_border() -> None:
    frame = synthetic_frame("r1", 0.0, Pose2D(0.0, 0.0, 0.0), Boxes.empty("map"))  # x [0, 10)
    # (x, y, z, w, l, h, yaw) in the sensor frame
    params = np.array(
        [
            [5.0, 0.0, 0.5, 0.8, 1.2, 1.0, 0.0],  # well inside
            [9.35, 0.0, 0.5, 0.8, 1.2, 1.0, 0.0],  # reaches 9.95: within the margin of 10
            [9.35, 0.0, 0.5, 1.2, 0.5, 1.0, math.pi / 2],  # turned: w along x, reaches 9.95
            [9.35, 0.0, 0.5, 0.5, 1.1, 1.0, math.pi / 2],  # turned: reaches only 9.6
            [5.0, 4.5, 0.5, 0.6, 0.6, 1.0, math.pi / 4],  # the diagonal reaches y 4.92
            [0.2, 0.0, 0.5, 0.6, 0.6, 1.0, 0.0],  # behind the sensor's edge x = 0
        ]
    )
    cut = at_region_edge(params, [frame], np.zeros(len(params), np.int64), margin=0.1)
    assert cut.tolist() == [False, True, True, False, True, True]
    assert not at_region_edge(params, [frame], np.zeros(len(params), np.int64), 0.0)[1]


@pytest.mark.parametrize(
    ("edge_weight", "edge_sigma"), [(0.5, None), (0.5, 0.3), (1.0, None), (1.0, 0.1)]
)
def test_a_box_cut_by_the_region_edge_pulls_the_instance_less(
    hall: StaticMap, edge_weight: float, edge_sigma: float | None
) -> None:
    # a pallet box at (9.5, 3): r1 (at x 0 looking +x) sees it cut by its region's far
    # edge x = 10 (the box it reports is pulled 0.15 m in), r2 (looking +y) sees it whole
    poses = {"r1": Pose2D(0.0, 3.0, 0.0), "r2": Pose2D(9.5, -2.0, math.pi / 2)}
    cfg = MappingConfig(edge_weight=edge_weight, edge_sigma=edge_sigma)
    b = MapBuilder(hall, cfg)
    for k in range(30):
        t = 0.1 * k
        cut = synthetic_frame("r1", t, poses["r1"], box(3, 9.35, 3.0, w=0.8, l=1.3))
        whole = synthetic_frame("r2", t + 0.01, poses["r2"], box(3, 9.5, 3.0, w=0.8, l=1.2))
        b.submit(cut)
        b.submit(whole)
        b.step(t + 0.05)
    (pallet,) = objects(b)
    # the position: the mean of 9.35 and 9.5 weighted 0.9 x f and 0.9, where the cut box's
    # factor f is edge_weight or, with edge_sigma, at most (pos_sigma / edge_sigma)^2
    f = edge_weight if edge_sigma is None else min(edge_weight, (0.05 / edge_sigma) ** 2)
    assert pallet.x == pytest.approx((9.35 * f + 9.5) / (f + 1), abs=0.005)
    # the size takes edge_weight alone
    assert pallet.l == pytest.approx((1.3 * edge_weight + 1.2) / (edge_weight + 1), abs=0.01)
    cut = edge_weight < 1 or edge_sigma is not None
    assert b.stats["at_region_edge"] == (30 if cut else 0)


AWAY_BOX = box(8, 50.0, 50.0)  # outside every view


def _turn_back_errors(hall: StaticMap, edge_still_time: float) -> np.ndarray:
    """A youBot drives +x at 0.5 m/s until its centre is 0.1 m beyond r1's far border
    (x = 10) and back; r1 sees only its part before the border (cut boxes while it turns
    round). Its x errors, m, at each step from 8 to 9.5 s (the turn at 8.2 s)."""
    length = 0.58

    def truth(t: float) -> float:
        return 6.0 + 0.5 * t if t <= 8.2 else 10.1 - 0.5 * (t - 8.2)

    def seen(t: float) -> Boxes:
        lo, hi = truth(t) - length / 2, min(truth(t) + length / 2, 9.999)
        return box(8, (lo + hi) / 2, 3.0, w=0.38, l=hi - lo) if hi - lo >= 0.15 else AWAY_BOX

    b = MapBuilder(hall, MappingConfig(edge_still_time=edge_still_time))
    errors = []
    for t in feed_steps(b, seen, t1=9.5, sigma_xy=0.01, seed=3, robots=("r1",)):
        if t >= 8.0:
            (youbot,) = objects(b)
            errors.append(youbot.x - truth(t))
    return np.array(errors)


def test_a_robot_turning_round_at_a_views_border_is_followed(hall: StaticMap) -> None:
    # cut boxes weigh (pos_sigma / edge_sigma)^2 in a parked instance's position; a moving
    # one that turns round where only its cut part is seen kept going for a second (an
    # RB-Kairos of another fleet in hall_dock lagged 0.5 m for seconds)
    default = np.abs(_turn_back_errors(hall, 2.0))
    parked = np.abs(_turn_back_errors(hall, 0.0))  # edge_sigma for every instance
    assert default.max() < 0.35 and parked.max() > 0.5
    assert parked.mean() > 1.5 * default.mean()


def _cart_corner_errors(hall: StaticMap, moving_q: float | None) -> np.ndarray:
    """A pushed cart drives +x at 0.6 m/s, turns by 90 degrees at 4 s and drives +y: its
    heading errors (modulo pi: a cart is yaw-symmetric) at each step 1.5-3 s after the turn."""
    cfg = MappingConfig.model_validate({"yaw": {"moving_accel_noise": moving_q}})
    b = MapBuilder(hall, cfg)

    at = _corner(6, (2.0, 1.0), 0.6, 4.0, w=0.6, l=1.0)
    errors = []
    for t in feed_steps(b, at, t1=7.0, sigma_xy=0.01, sigma_yaw=0.02):
        if 5.5 <= t <= 7.0:
            (cart,) = objects(b)
            errors.append(abs(math.remainder(cart.yaw - math.pi / 2, math.pi)))
    return np.array(errors)


def test_a_moving_cart_follows_a_sharp_turn_within_a_second(hall: StaticMap) -> None:
    # an object's heading filter barely turns (its class group's q, 0.001 rad^2/s^3): it
    # lagged and then overshot the turn for seconds; a moving object turns like a robot
    fast = _cart_corner_errors(hall, 1.0)
    slow = _cart_corner_errors(hall, None)
    assert fast.max() < 0.1
    assert slow.mean() > 2 * fast.mean()


def _spin_errors(hall: StaticMap, turn_ratio: float | None) -> tuple[np.ndarray, int]:
    """A youBot turning on the spot at 20 deg/s for 12 s whose detected yaw (5 cm / 0.05
    rad noise) sticks to the nearest quarter turn in 40 % of the views, as a network's
    yaw that prefers the grid's axes: its heading errors at each step after 3 s, and
    the updates that found it turning."""
    cfg = MappingConfig.model_validate({"yaw": {"turn_ratio": turn_ratio}})
    b = MapBuilder(hall, cfg)
    rng = np.random.default_rng(7)
    rate = math.radians(20.0)

    def spinning(t: float) -> Boxes:
        yaw = rate * t
        if rng.random() < 0.4:
            yaw = round(yaw / (math.pi / 2)) * (math.pi / 2)
        return box(8, 5.0, 3.0, yaw=yaw, w=0.38, l=0.58, yaw_conf=0.8)

    errors = []
    for t in feed_steps(b, spinning, t1=12.0, sigma_yaw=0.05):
        if t >= 3.0:
            (youbot,) = objects(b)
            errors.append(abs(math.remainder(youbot.yaw - rate * t, 2 * math.pi)))
    return np.array(errors), b.stats["turning"]


def test_a_robot_turning_on_the_spot_is_not_taken_for_a_standing_one(hall: StaticMap) -> None:
    # standing (speed 0), a robot turning in place got the standing machinery: a heading
    # histogram whose stale modes (the detections' preferred angles) pulled the heading
    # and set its front, flips beyond 1.75 rad: hall_aisle's youBot was pi off for seconds
    errors, turning = _spin_errors(hall, 0.8)
    stale, never = _spin_errors(hall, None)
    assert turning > 20 and never == 0
    assert errors.max() < 1.0  # never turned round
    assert np.count_nonzero(stale > math.pi / 2) >= 3 and stale.max() > 3.0


@pytest.mark.parametrize(
    "name, cls, yaw, w, l, sigma, pick",
    [
        ("noisy table", 4, 0.3, 0.8, 1.6, 0.15, None),
        ("square robot whose axis jumps by a quarter", 12, 0.4, 0.5, 0.51, 0.05, "quarter"),
        ("round robot seen anywhere on the circle", 11, 0.7, 0.37, 0.37, 0.04, "anywhere"),
    ],
)
def test_standing_objects_are_never_taken_for_turning(
    hall: StaticMap,
    name: str,
    cls: int,
    yaw: float,
    w: float,
    l: float,  # noqa: E741
    sigma: float,
    pick: str | None,
) -> None:
    b = MapBuilder(hall)
    rng = np.random.default_rng(5)

    def standing(t: float) -> Boxes:
        y = yaw
        if pick == "quarter" and rng.random() < 0.3:
            y += math.pi / 2
        elif pick == "anywhere" and rng.random() < 0.7:
            y = rng.uniform(-math.pi, math.pi)
        return box(cls, 5.0, 3.0, yaw=y, w=w, l=l, yaw_conf=0.5)

    feed(b, standing, t1=20.0, sigma_yaw=sigma)
    assert b.stats["turning"] == 0, name
    (o,) = objects(b)
    assert abs(math.remainder(o.yaw - yaw, 2 * math.pi)) < 0.1, name


def _jack_seen_by_its_handle(
    hall: StaticMap, part_area_ratio: float | None, moving: bool
) -> tuple[MapBuilder, list[tuple[float, float]]]:
    """A pallet jack (1.5 m long along y) standing at (5, 3), or driving at 0.5 m/s along
    y when ``moving``; after 2 s of whole boxes the network sees it whole in one frame in
    ten and otherwise reports its handle end, 0.45 m from its centre, as a trash bin
    (0.37 x 0.37 m, score 0.35). Returns the builder and the jack's true centre over time."""
    cfg = MappingConfig.model_validate({"association": {"part_area_ratio": part_area_ratio}})
    b = MapBuilder(hall, cfg)
    speed = 0.5 if moving else 0.0
    truth = []
    for k in range(80):
        t = 0.1 * k
        y = 1.5 + speed * t if moving else 3.0
        jack = box(7, 5.0, y, yaw=math.pi / 2, w=0.6, l=1.5)
        f = synthetic_frame("r1", t, POSES["r1"], jack)  # the class map shows the whole jack
        if t >= 2.0 and k % 10:
            handle = box(1, 5.0, y + 0.45, w=0.37, l=0.37)
            handle = handle.transform(POSES["r1"].inverse(), "sensor")
            f.detections = handle.with_(score=np.array([0.35], np.float32))
        b.submit(f)
        b.step(t + 0.05)
        truth.append((t + 0.05, y))
    return b, truth


def test_a_part_of_a_standing_object_seen_as_a_small_object_does_not_pull_it(
    hall: StaticMap,
) -> None:
    # random_1 (a random hall): a standing pallet jack seen from 9 m mostly as a trash bin
    # at its handle end: the instance slid 0.5 m onto the handle and became a trash bin
    b, _ = _jack_seen_by_its_handle(hall, 0.35, moving=False)
    (jack,) = objects(b)
    assert jack.cls == 7 and math.hypot(jack.x - 5.0, jack.y - 3.0) < 0.05
    assert b.stats["parts"] > 40 and jack.state == "tracked"
    off, _ = _jack_seen_by_its_handle(hall, None, moving=False)
    (pulled,) = objects(off)
    assert off.stats["parts"] == 0 and pulled.y - 3.0 > 0.25


def test_a_moving_object_is_never_held_by_parts(hall: StaticMap) -> None:
    # a pallet jack pulled along: its boxes are updates whatever they look like
    b, truth = _jack_seen_by_its_handle(hall, 0.35, moving=True)
    (jack,) = objects(b)
    assert b.stats["parts"] == 0
    assert jack.y > truth[-1][1] - 0.1 and jack.state == "tracked"  # followed, not held


@pytest.mark.parametrize(("ratio", "flickers"), [(1.3, False), (1.0, True)])
def test_a_class_the_network_confuses_half_the_time_does_not_flicker(
    hall: StaticMap, ratio: float, flickers: bool
) -> None:
    # random_2 (a random hall): a table the network calls a cart in about half the scans
    # was shown as a cart whenever the two votes crossed
    cfg = MappingConfig.model_validate({"classes": {"switch_ratio": ratio}})
    b = MapBuilder(hall, cfg)
    rng = np.random.default_rng(3)
    shown = []

    def table(t: float) -> Boxes:  # seen as a table for a second, then confused
        return box(6 if t >= 1.0 and rng.random() < 0.5 else 4, 5.0, 3.0, w=0.8, l=1.2)

    for _ in feed_steps(b, table, t1=10.0):
        shown += [o.cls for o in objects(b)]
    assert len(b.instances) == 3  # two robots and the table
    assert (b.stats["class_switches"] >= 3) == flickers
    if not flickers:
        assert set(shown) == {4} and b.stats["class_switches"] == 0


@pytest.mark.parametrize(("growth", "same_id"), [(None, False), (0.5, True)])
def test_a_standing_object_unseen_for_seconds_is_not_found_in_another_one(
    hall: StaticMap, growth: float | None, same_id: bool
) -> None:
    # random_3 (a random hall): a trash bin unseen for 2.3 s took the id of another trash
    # bin seen for the first time 1.4 m from it (a lost instance's ray grew at 0.5 m/s)
    cfg = MappingConfig.model_validate({} if growth is None else {"reid_object_growth": growth})
    b = MapBuilder(hall, cfg)
    feed(b, lambda t: box(1, 5.0, 3.0, w=0.4, l=0.4), t1=2.0)
    (first,) = objects(b)
    feed(b, lambda t: box(1, 5.0, 3.0, w=0.4, l=0.4), t0=2.0, t1=4.3, poses=AWAY)
    feed(b, lambda t: box(1, 5.0, 4.4, w=0.4, l=0.4), t0=4.3, t1=5.0)
    ids = {o.id for o in objects(b) if abs(o.y - 4.4) < 0.1}
    assert len(ids) == 1
    assert (first.id in ids) == same_id


@pytest.mark.parametrize("after_birth", [True, False])
def test_a_walker_first_seen_again_as_another_class_gets_her_id_back(
    hall: StaticMap, after_birth: bool
) -> None:
    # random_3 (a random hall): a walker lost behind an obstacle came out as a youBot
    # (score 0.36) for one scan: a new instance the lost one could not take (its class);
    # the next scans said person, and another walker 4 m away later took the lost id
    cfg = MappingConfig.model_validate({"association": {"reid_after_birth": after_birth}})
    b = MapBuilder(hall, cfg)

    def walker(t: float) -> Boxes:
        cls = 8 if 4.0 <= t < 4.05 else 0  # the first scan after the gap: a youBot
        return box(cls, 3.0 + 0.8 * t, 3.0, w=0.5, l=0.35)

    feed(b, walker, t1=2.0)
    (first,) = objects(b)
    feed(b, walker, t0=2.0, t1=4.0, poses=AWAY)  # hidden for 2 s
    feed(b, walker, t0=4.0, t1=5.0, robots=("r1",))
    seen = [o for o in objects(b) if abs(o.x - (3.0 + 0.8 * 4.95)) < 0.2]
    assert len(seen) == 1 and seen[0].cls == 0
    assert (seen[0].id == first.id) == after_birth
    assert len(objects(b)) == (1 if after_birth else 2)  # (else the lost one stays too)
    assert b.stats["reidentified_late"] == int(after_birth)


def test_a_walker_who_turned_round_out_of_sight_is_turned_back_at_once(
    hall: StaticMap,
) -> None:
    # random_3: a walker unseen for 3.6 s, who had turned round meanwhile, kept her old
    # front for a second after she was seen again (her direction vote was kept whole)
    def x_at(t: float) -> float:
        return 2.0 + 1.0 * t if t < 3.5 else 5.5 - 1.0 * (t - 3.5)

    def walker(t: float) -> Boxes:
        return box(0, x_at(t), 3.0, yaw=0.0 if t < 3.5 else math.pi, w=0.5, l=0.35)

    b = MapBuilder(hall)
    feed(b, walker, t1=2.0, robots=("r1",))
    feed(b, walker, t0=2.0, t1=5.0, robots=("r1",), poses=AWAY)
    errors = []
    for _ in feed_steps(b, walker, t0=5.0, t1=6.0, robots=("r1",)):
        (person,) = objects(b)
        errors.append(abs(math.remainder(person.yaw - math.pi, 2 * math.pi)))
    assert b.stats["reidentified"] == 1
    assert max(errors[2:]) < 0.3, np.round(errors, 2)  # right from the third scan on
