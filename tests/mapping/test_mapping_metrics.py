"""Map, localisation and tracking metrics on hand-made cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.boxes import Boxes
from coopmap.errors import MappingError
from coopmap.mapping import (
    LocalizationAccumulator,
    localization_errors,
    map_scores,
    tracking_frame,
    tracking_metrics,
)
from coopmap.mapping.instances import Instance


def _inst(id_: int, cls: int, x: float, y: float, yaw: float) -> Instance:
    return Instance(id_, cls, x, y, yaw, 0.0, 0.0, 0.5, 0.5, 1.0, 0.0, set(), False)


def test_map_scores_perfect_is_one() -> None:
    rng = np.random.default_rng(0)
    gt = rng.integers(0, 15, (40, 60)).astype(np.uint8)
    s = map_scores(gt, gt)
    assert s["mean_iou"] == 1.0 and s["mean_precision"] == 1.0 and s["mean_recall"] == 1.0
    assert "rbkairos" not in s["per_class"] and len(s["per_class"]) == 13


def test_map_scores_hand_case() -> None:
    gt = np.zeros((4, 4), np.uint8)
    pred = np.zeros((4, 4), np.uint8)
    gt[0, :4] = 1  # person: 4 pixels
    pred[0, :2] = 1  # 2 right
    pred[1, :2] = 1  # 2 wrong
    pred[3, 3] = 3  # a chair that is not there
    s = map_scores(pred, gt)
    person = s["per_class"]["person"]
    assert person["precision"] == pytest.approx(0.5) and person["recall"] == pytest.approx(0.5)
    assert person["iou"] == pytest.approx(2 / 6)
    assert s["per_class"]["chair"] == {"precision": 0.0, "recall": 0.0, "iou": 0.0, "samples": 1}
    assert set(s["per_class"]) == {"person", "chair"}  # absent classes skipped
    assert s["mean_iou"] == pytest.approx((2 / 6 + 0) / 2)


def test_map_scores_average_over_samples_and_bad_shapes() -> None:
    gt = np.zeros((2, 3, 3), np.uint8)
    gt[:, 0, 0] = 1
    pred = gt.copy()
    pred[1, 0, 1] = 1  # sample 2: IoU 1/2
    assert map_scores(pred, gt)["per_class"]["person"]["iou"] == pytest.approx(0.75)
    with pytest.raises(MappingError, match=r"pred shape \(3, 3\) != gt shape \(2, 3, 3\)"):
        map_scores(pred[0], gt)


def test_localization_errors_symmetric_mod_pi_and_robots_left_out() -> None:
    gt = Boxes(
        [6, 7, 9],
        [[1, 1, 0, 0.6, 1, 1, 0.1], [4, 4, 0, 0.56, 1.6, 1, 0.2], [7, 7, 0, 0.7, 0.8, 1, 0]],
        ids=[1, 2, 3],
        frame="map",
    )
    pred = [
        _inst(10, 6, 1.02, 0.97, 0.1 + math.pi),
        _inst(11, 7, 4.0, 4.04, 0.2 + math.pi),
        _inst(12, 9, 9, 9, 3),
    ]
    e = localization_errors(pred, gt)
    assert e["matched"] == 2 and e["missed"] == 0
    assert e["per_class"]["cart"]["yaw_err"] == pytest.approx(0.0, abs=1e-9)  # symmetric
    assert e["per_class"]["pallet_jack"]["yaw_err"] == pytest.approx(math.pi)
    assert e["x_err"] == pytest.approx(0.01) and e["y_err"] == pytest.approx(0.035)
    assert "rbkairos" not in e["per_class"]


def test_localization_accumulator_pools_snapshots_and_counts_misses() -> None:
    gt = Boxes([0], [[0, 0, 0, 0.5, 0.35, 1.7, 0]], ids=[1], frame="map")
    acc = LocalizationAccumulator()
    acc.update([_inst(1, 0, 0.1, 0.0, 0.0)], gt)
    acc.update([_inst(1, 0, 0.3, 0.0, 0.0)], gt)
    acc.update([], gt)
    acc.update([_inst(1, 2, 0.0, 0.0, 0.0)], gt)  # wrong class: no match
    s = acc.summary()
    assert s["x_err"] == pytest.approx(0.2) and s["matched"] == 2 and s["missed"] == 2


def test_tracking_metrics_one_id_switch() -> None:
    gt_xy = np.array([[0.0, 0.0], [5.0, 0.0]])
    frames = []
    for t in range(6):
        pred_ids = np.array([10, 20]) if t < 3 else np.array([10, 30])  # object 2 changes id
        shift = np.array([0.1 * t, 0.0])
        frames.append((np.array([1, 2]), gt_xy + shift, pred_ids, gt_xy + shift + [0.0, 0.05]))
    m = tracking_metrics(frames, max_dist=1.0)
    assert m["id_switches"] == 1 and m["frames"] == 6 and m["matches"] == 11  # + 1 switch
    assert m["mota"] == pytest.approx(1 - 1 / 12)
    assert m["motp"] == pytest.approx(0.05)
    assert 0.5 < m["idf1"] < 1.0


def test_tracking_metrics_misses_and_false_positives() -> None:
    frames = [(np.array([1]), np.array([[0.0, 0.0]]), np.array([7]), np.array([[3.0, 0.0]]))]
    m = tracking_metrics(frames, max_dist=1.0)
    assert m["misses"] == 1 and m["false_positives"] == 1 and m["mota"] == pytest.approx(-1.0)
    with pytest.raises(MappingError, match="at least one frame"):
        tracking_metrics([])


def test_tracking_frame_leaves_robots_out() -> None:
    gt = Boxes(
        [0, 9], [[0, 0, 0, 0.5, 0.35, 1.7, 0], [2, 2, 0, 0.7, 0.8, 0.5, 0]], ids=[1, 2], frame="map"
    )
    g_ids, g_xy, p_ids, p_xy = tracking_frame(gt, [_inst(5, 0, 0, 0, 0), _inst(6, 9, 2, 2, 0)])
    assert (
        g_ids.tolist() == [1]
        and p_ids.tolist() == [5]
        and g_xy.shape == (1, 2)
        and p_xy.shape == (1, 2)
    )


def test_lost_instances_are_left_out_by_default() -> None:
    gt = Boxes([0], [[0, 0, 0, 0.5, 0.35, 1.7, 0]], ids=[1], frame="map")
    lost = _inst(5, 0, 0.5, 0.0, 0.0)
    lost.state = "lost"
    assert tracking_frame(gt, [lost])[2].tolist() == []
    assert tracking_frame(gt, [lost], include_lost=True)[2].tolist() == [5]
    assert localization_errors([lost], gt)["matched"] == 0
    assert localization_errors([lost], gt, include_lost=True)["x_err"] == pytest.approx(0.5)
