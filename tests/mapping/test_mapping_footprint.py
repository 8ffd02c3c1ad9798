"""Footprints and headings of standing instances under a noisy detector (issue 11):
patches kept in their own orientation, the shape's axis, painting inside the box, the
score floor of existence; and the speed work's helpers against their references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mapping_helpers import POSES, box, feed, objects

from coopmap.boxes import Boxes, rasterize_footprints
from coopmap.mapping import MapBuilder, MappingConfig, RobotFrame, StaticMap
from coopmap.mapping.instances import unique_slots
from coopmap.mapping.render import paint_instances
from coopmap.mapping.synthetic import synthetic_frame

TABLE = 4  # not yaw-symmetric, nominal 0.8 x 1.4 m


def _with(**sections: dict[str, object]) -> MappingConfig:
    base = MappingConfig()
    return base.model_copy(
        update={k: getattr(base, k).model_copy(update=v) for k, v in sections.items()}
    )


def _table_with_wrong_heading(builder: MapBuilder, error: float, seed: int = 0) -> None:
    """A standing table at yaw 0.5 whose detections' yaw is ``error`` off plus noise; the
    class maps show its true footprint."""
    rng = np.random.default_rng(seed)
    truth = box(TABLE, 5.0, 3.0, yaw=0.5, w=0.8, l=1.4)
    for t in np.arange(0.0, 4.0, 0.1):
        for k, name in enumerate(("r1", "r2")):
            stamp = float(t) + 0.01 * k
            f = synthetic_frame(name, stamp, POSES[name], truth)
            p = f.detections.params.copy()
            p[:, 6] += error + rng.normal(0.0, 0.2, len(p))
            f.detections = f.detections.with_(params=p)
            builder.submit(f)
        builder.step(float(t) + 0.05)


def test_standing_elongated_instance_takes_its_axis_from_the_patch_shape(
    hall: StaticMap,
) -> None:
    b = MapBuilder(hall)
    _table_with_wrong_heading(b, error=0.9)
    (table,) = objects(b)
    assert abs(math.remainder(table.yaw - 0.5, math.pi)) < 0.1  # the footprint's axis
    assert b.stats["shape_heading"] > 20
    off = MapBuilder(hall, _with(yaw={"shape_elongation": 100.0}))  # the network's axis
    _table_with_wrong_heading(off, error=0.9)
    (table,) = objects(off)
    assert abs(math.remainder(table.yaw - 0.5, math.pi)) > 0.6


def test_standing_instance_with_noisy_heading_keeps_a_stable_footprint(hall: StaticMap) -> None:
    b = MapBuilder(hall)
    truth = box(TABLE, 5.0, 3.0, yaw=0.5, w=0.8, l=1.4)
    masks = []
    for t0 in np.arange(0.0, 4.0, 0.5):
        feed(b, lambda t: truth, t0=float(t0), t1=float(t0) + 0.5, sigma_yaw=0.6, seed=int(t0 * 10))
        masks.append(b.semantic_grid() == TABLE + 1)
    assert len(objects(b)) == 1
    # the last snapshots paint (almost) the same cells, close to the true footprint
    for m in masks[-3:-1]:
        assert (m & masks[-1]).sum() / (m | masks[-1]).sum() > 0.9
    gt = paint_instances(hall, truth.xy, truth.yaw, truth.w, truth.l) >= 0
    assert (masks[-1] & gt).sum() / (masks[-1] | gt).sum() > 0.75


def test_patch_turns_with_the_heading_only_while_moving(builder: MapBuilder) -> None:
    def world(t: float) -> Boxes:  # a walking person and a standing pallet box
        walker = box(0, 2.0 + 0.8 * t, 1.0, yaw=0.0, w=0.5, l=0.35, gid=1)
        pallet = box(3, 6.0, 4.0, yaw=1.0, w=0.8, l=1.2, gid=2)
        return Boxes.concat([walker, pallet])

    feed(builder, world, t1=3.0, sigma_yaw=0.3)
    st = builder.tracks.store
    act = st.active()
    act = act[~st.is_robot[act]]
    by_cls = {int(st.cls[s]): int(s) for s in act}
    walker, pallet = by_cls[0], by_cls[3]
    inst = {i.cls: i for i in objects(builder)}
    # the walker's patch is aligned with its (motion) heading ...
    assert abs(math.remainder(st.patch_yaw[walker] - inst[0].yaw, 2 * math.pi)) < 0.2
    # ... the pallet box's stays where its first detection put it, whatever its heading
    first_yaw = float(st.patch_yaw[pallet])
    feed(builder, world, t0=3.0, t1=4.0, sigma_yaw=0.3, seed=5)
    assert st.patch_yaw[pallet] == first_yaw


def _blob_frame(robot: str, stamp: float, det_size: float, blob_size: float) -> RobotFrame:
    """A detection of a square box ``det_size`` wide whose segmentation blob is
    ``blob_size`` wide (a coarse segmentation bleeds)."""
    pose = POSES[robot]
    det = box(5, 5.0, 3.0, w=det_size, l=det_size).transform(pose.inverse(), "sensor")
    blob = box(5, 5.0, 3.0, w=blob_size, l=blob_size).transform(pose.inverse(), "sensor")
    frame = synthetic_frame(robot, stamp, pose, box(5, 5.0, 3.0, w=det_size, l=det_size))
    frame.detections = Boxes(det.cls, det.params, np.full(1, 0.9), frame="sensor")
    frame.class_map = rasterize_footprints(blob, frame.geometry)
    return frame


@pytest.mark.parametrize("clip", [True, False])
def test_patch_paints_only_inside_the_filtered_box(hall: StaticMap, clip: bool) -> None:
    b = MapBuilder(hall, _with(patch={"clip_to_box": clip}))
    for k in range(20):
        t = 0.1 * k
        for j, name in enumerate(("r1", "r2")):
            b.submit(_blob_frame(name, t + 0.01 * j, det_size=0.5, blob_size=0.9))
        b.step(t + 0.05)
    area = float((b.semantic_grid() == 5 + 1).sum()) * hall.resolution**2
    if clip:
        assert area == pytest.approx(0.25, rel=0.2)
    else:
        assert area > 0.4  # the blob beyond the box (up to the crop margin)


def test_doubtful_detections_confirm_an_instance_more_slowly(hall: StaticMap) -> None:
    def first_confirmed(score: float) -> float:
        b = MapBuilder(hall)
        for k in range(30):
            t = 0.1 * k
            for j, name in enumerate(("r1", "r2")):
                b.submit(
                    synthetic_frame(name, t + 0.01 * j, POSES[name], box(3, 5, 3), score=score)
                )
            b.step(t + 0.05)
            if objects(b):
                return t
        return math.inf

    sure, doubtful = first_confirmed(0.9), first_confirmed(0.32)
    assert sure <= 0.15
    assert 2 * sure < doubtful < 3.0  # (score - 0.15) / 0.85 per detection
    floor = _with(existence={"score_floor": 0.32})
    b = MapBuilder(hall, floor)
    feed(b, lambda t: box(3, 5, 3), t1=3.0, score=0.32)
    assert not objects(b)  # at the floor a detection adds nothing


def test_unique_slots_is_numpys_unique() -> None:
    rng = np.random.default_rng(3)
    for n in (0, 1, 5, 200):
        s = rng.integers(0, 64, n)
        u, inv = unique_slots(s, 64)
        ru, rinv = np.unique(s, return_inverse=True)
        assert np.array_equal(u, ru) and np.array_equal(inv, rinv)
        assert np.array_equal(u[inv], s)


def test_crop_observes_the_circle_about_a_standing_instance(hall: StaticMap) -> None:
    """One observation of a new standing instance against a per-cell reference: the
    cells within its half diagonal + margin are observed once (in the class map) and hit
    where the class map shows an object (the dense batched crop of the speed work)."""
    b = MapBuilder(hall)
    pose = POSES["r1"]
    f = synthetic_frame("r1", 0.0, pose, box(3, 5.0, 3.0, yaw=0.7, w=0.8, l=1.2))
    b.submit(f)
    b.step(0.05)
    st = b.tracks.store
    act = st.active()
    (slot,) = act[~st.is_robot[act]]
    axis = b.occupancy_model.patch_axis
    radius = math.hypot(0.8, 1.2) / 2 + b.config.patch.margin
    c, s = math.cos(float(st.patch_yaw[slot])), math.sin(float(st.patch_yaw[slot]))
    x0, y0 = st.kx[slot, :, 0]
    geo, cm = f.geometry, f.class_map
    obs = np.zeros((len(axis), len(axis)), np.float32)
    hit = np.zeros_like(obs)
    for i, u in enumerate(axis):
        for j, v in enumerate(axis):
            if u * u + v * v > radius * radius:
                continue
            wx, wy = x0 + c * u - s * v, y0 + s * u + c * v
            lx = math.cos(pose.yaw) * (wx - pose.x) + math.sin(pose.yaw) * (wy - pose.y)
            ly = -math.sin(pose.yaw) * (wx - pose.x) + math.cos(pose.yaw) * (wy - pose.y)
            r, q = (lx - geo.min_x) / geo.res_x, (ly - geo.min_y) / geo.res_y
            if 0 <= r < geo.rows and 0 <= q < geo.cols:
                obs[i, j] = 1.0
                hit[i, j] = float(cm[int(r), int(q)] > 0)
    assert obs.sum() > 300
    np.testing.assert_array_equal(st.patch_obs[slot], obs)
    np.testing.assert_array_equal(st.patch_hits[slot], hit)


def test_standing_person_keeps_its_heading_through_noise_and_flips(builder: MapBuilder) -> None:
    """A standing instance turns slowly: small heading process noise and a lower flip
    threshold keep it through the network's noise and 180-degree flips."""
    rng = np.random.default_rng(4)
    errors = []

    def world(t: float) -> Boxes:
        flip = math.pi if rng.random() < 0.2 else 0.0
        return box(0, 5.0, 3.0, yaw=0.8 + flip + rng.normal(0.0, 0.35), w=0.5, l=0.35)

    for t0 in np.arange(0.0, 6.0, 0.5):
        feed(builder, world, t0=float(t0), t1=float(t0) + 0.5, seed=int(t0 * 10))
        (person,) = objects(builder)
        errors.append(abs(math.remainder(person.yaw - 0.8, 2 * math.pi)))
    assert max(errors[4:]) < 0.25  # (the class group's q and 3 pi / 4: up to 0.41)
    assert np.mean(errors[4:]) < 0.16  # (0.21)


def test_unswap_without_a_swap_is_the_general_formula() -> None:
    """``StateEstimator.unswap``'s fast path (no box turned) returns, bit for bit, what
    the general formula gives; boxes that are turned still go the general way."""
    from coopmap.geometry import wrap_angles
    from coopmap.mapping.estimation import _ELONG, _SWAPPABLE

    est = MapBuilder(StaticMap.empty(10.0, 10.0)).estimator
    rng = np.random.default_rng(11)
    for n in (1, 7, 300):
        cls = rng.integers(0, 14, n)
        w, length = rng.uniform(0.1, 3.0, n), rng.uniform(0.1, 3.0, n)
        yaw = rng.uniform(-10.0, 10.0, n)
        yaw[0] = -0.0
        d = length - w
        turned = _SWAPPABLE[cls] & (np.abs(d) > 0.05) & (np.sign(d) != np.sign(_ELONG[cls]))
        for rows in (np.arange(n), np.flatnonzero(~turned)):  # general path, fast path
            c, wr, lr, yr, tr = cls[rows], w[rows], length[rows], yaw[rows], turned[rows]
            ref = (np.where(tr, lr, wr), np.where(tr, wr, lr), wrap_angles(yr + np.pi / 2 * tr), tr)
            out = est.unswap(c, wr, lr, yr)
            for a, b in zip(out, ref, strict=True):
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
            assert out[0] is not wr and out[1] is not lr  # new arrays either way


def test_match_prediction_is_predicted_xy() -> None:
    """The gating's prediction from gathered columns equals ``predicted_xy``, bit for bit."""
    from coopmap.mapping.association import _predicted
    from coopmap.mapping.estimation import predicted_xy
    from coopmap.mapping.instances import InstanceStore

    rng = np.random.default_rng(12)
    st = InstanceStore(5, capacity=32)
    st.kx[:] = rng.normal(0.0, 3.0, st.kx.shape)
    st.last_seen[:] = rng.uniform(0.0, 5.0, 32)
    st.t_state[:] = st.last_seen - rng.uniform(0.0, 0.5, 32)
    slots = rng.permutation(32)[:20]
    for t in (4.0, rng.uniform(0.0, 8.0, 20)):
        ref = predicted_xy(st, slots, t, 1.0)
        got = _predicted(st.kx[slots], st.last_seen[slots], st.t_state[slots], t, 1.0)
        assert got.tobytes() == ref.tobytes()


def test_crop_in_one_batch_equals_the_crop_in_batches(
    hall: StaticMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A crop batch is the whole set of instances passed as it is (no index gathers);
    the same cycles cropped in two index batches give the same patches, bit for bit."""
    from coopmap.mapping import occupancy

    def world(t: float) -> Boxes:
        return Boxes(
            [4, 0, 3, 7],
            [
                [3.0, 3.0, 0.5, 0.8, 1.4, 1.0, 0.4],
                [5.0 + 0.5 * t, 1.5, 0.5, 0.5, 0.35, 1.0, 0.0],  # a walking person
                [7.0, 5.0, 0.5, 0.6, 1.0, 1.0, -1.0],
                [9.3, 3.5, 0.5, 1.2, 2.4, 1.0, 1.2],  # near the border of r2's view
            ],
            ids=[1, 2, 3, 4],
            frame="map",
        )

    def patches() -> tuple[np.ndarray, np.ndarray]:
        b = MapBuilder(hall)
        feed(b, world, t1=2.0, sigma_xy=0.05, sigma_yaw=0.05, seed=3)
        st = b._store
        assert st.has_patch[st.active()].sum() >= 4
        return st.patch_hits.copy(), st.patch_obs.copy()

    one = patches()
    whole = occupancy._crop_batches

    def halves(half_l: np.ndarray, half_w: np.ndarray, res: float) -> list[np.ndarray]:
        (k,) = whole(half_l, half_w, res)
        return [k[::2], k[1::2]] if len(k) > 1 else [k]

    monkeypatch.setattr(occupancy, "_crop_batches", halves)
    split = patches()
    for a, b in zip(one, split, strict=True):
        assert a.tobytes() == b.tobytes()


def test_few_robots_update_is_the_vectorised_update(
    hall: StaticMap, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The reporting robots' filters updated one by one in Python floats (a few robots)
    end exactly where the vectorised update takes them."""
    from coopmap.mapping import estimation

    def run() -> list[np.ndarray]:
        b = MapBuilder(hall)
        feed(b, lambda t: box(3, 5.0 + 0.3 * t, 3.0), t1=1.5, sigma_xy=0.05, sigma_yaw=0.05)
        st = b._store
        return [st.kx.copy(), st.kP.copy(), st.ky.copy(), st.yP.copy(), st.t_state.copy()]

    few = run()
    monkeypatch.setattr(estimation, "_FEW_ROBOTS", 0)
    for a, b in zip(few, run(), strict=True):
        assert a.tobytes() == b.tobytes()
