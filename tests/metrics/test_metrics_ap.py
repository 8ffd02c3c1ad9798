"""Hand-computed AP cases for the paper's and the standard protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES
from coopmap.metrics import (
    DetectionAccumulator,
    ap_paper,
    ap_standard,
    average_precision,
    match_detections,
    match_greedy,
    mean_ap,
)


def _box(x: float, y: float = 0.0, cls: int = 0, score: float = 1.0, yaw: float = 0.0) -> tuple:
    return cls, [x, y, 0.5, 0.6, 0.8, 1.0, yaw], score


def _boxes(*items: tuple) -> Boxes:
    if not items:
        return Boxes.empty()
    cls, params, score = zip(*items, strict=True)
    return Boxes(np.array(cls), np.array(params), np.array(score))


def _ap(pred: Boxes, gt: Boxes, cls: int = 0) -> tuple[float, float]:
    acc = DetectionAccumulator()
    acc.add(pred, gt)
    res = acc.result()
    return float(res.ap_at(0.5, "paper")[cls]), float(res.ap_at(0.5, "standard")[cls])


def test_one_true_positive() -> None:
    assert _ap(_boxes(_box(2.0, score=0.9)), _boxes(_box(2.0))) == (1.0, 1.0)


def test_late_false_positive_costs_nothing() -> None:
    # TP at 0.9, FP at 0.5: recall reaches 1 at precision 1 before the FP
    pred = _boxes(_box(2.0, score=0.9), _box(6.0, score=0.5))
    assert _ap(pred, _boxes(_box(2.0))) == (1.0, 1.0)


def test_early_false_positive() -> None:
    # FP at 0.9, TP at 0.5. Curve (r, p): (0, 1) (0, 0) (1, 0.5).
    # paper: trapezoid 0 + 1 * (0 + 0.5) / 2 = 0.25; standard: envelope 0.5 over [0, 1] = 0.5
    pred = _boxes(_box(6.0, score=0.9), _box(2.0, score=0.5))
    assert _ap(pred, _boxes(_box(2.0))) == pytest.approx((0.25, 0.5))


def test_duplicate_detection_is_a_false_positive() -> None:
    # two GT; detections: TP(0.9) on A, duplicate on A (0.8), TP on B (0.7)
    # curve: (0.5, 1) (0.5, 0.5) (1, 2/3)
    # paper: 0.5 * 1 + 0 + 0.5 * (0.5 + 2/3) / 2 = 0.791666...; standard: 0.5 * 1 + 0.5 * 2/3
    gt = _boxes(_box(2.0), _box(5.0))
    pred = _boxes(_box(2.0, score=0.9), _box(2.05, score=0.8), _box(5.0, score=0.7))
    paper, standard = _ap(pred, gt)
    assert paper == pytest.approx(0.5 + 0.5 * (0.5 + 2 / 3) / 2)
    assert standard == pytest.approx(0.5 + 0.5 * 2 / 3)
    acc = DetectionAccumulator()
    acc.add(pred, gt)
    assert acc.result().n_tp["paper"][list(acc.thresholds).index(0.5), 0] == 2


def test_missed_object_halves_ap() -> None:
    gt = _boxes(_box(2.0), _box(5.0))
    assert _ap(_boxes(_box(2.0, score=0.9)), gt) == (0.5, 0.5)


def test_only_false_positives() -> None:
    pred = _boxes(_box(6.0, score=0.9), _box(8.0, score=0.8))
    assert _ap(pred, _boxes(_box(2.0))) == (0.0, 0.0)


def test_wrong_class_does_not_match() -> None:
    pred = _boxes(_box(2.0, cls=1, score=0.9))
    acc = DetectionAccumulator()
    acc.add(pred, _boxes(_box(2.0, cls=0)))
    res = acc.result()
    assert res.ap_at(0.5, "standard")[0] == 0.0
    assert math.isnan(res.ap_at(0.5, "standard")[1])  # class 1 has no ground truth


def test_accumulates_over_samples_by_score() -> None:
    # sample 1: FP at 0.95; sample 2: TP at 0.6 -> same curve as test_early_false_positive
    acc = DetectionAccumulator()
    acc.add(_boxes(_box(6.0, score=0.95)), _boxes())
    acc.add(_boxes(_box(2.0, score=0.6)), _boxes(_box(2.0)))
    res = acc.result()
    assert res.ap_at(0.5, "paper")[0] == pytest.approx(0.25)
    assert res.ap_at(0.5, "standard")[0] == pytest.approx(0.5)


def test_perfect_predictions_give_one_everywhere() -> None:
    rng = np.random.default_rng(3)
    acc = DetectionAccumulator()
    for _ in range(4):
        items = [
            _box(1.0 + 1.5 * i, rng.uniform(-3, 3), cls=c, yaw=rng.uniform(-3, 3))
            for i, c in enumerate(rng.choice(14, 6, replace=False))
        ]
        gt = _boxes(*items)
        acc.add(gt.with_(score=rng.uniform(0.3, 1.0, len(gt)).astype(np.float32)), gt)
    res = acc.result()
    for proto in ("paper", "standard"):
        s = res.summary(proto)
        assert s == {"map@0.5": 1.0, "map@0.1:0.9": 1.0, "map@0.5:0.95": 1.0}
    assert np.nanmax(res.centre_error) == 0.0 and np.nanmax(res.yaw_error) < 1e-12


def test_iou_threshold_is_strict_and_per_threshold() -> None:
    # shifted by half the length: IoU = 0.4 / 1.2 = 1/3
    gt = _boxes(_box(2.0))
    pred = _boxes(_box(2.4, score=0.9))
    acc = DetectionAccumulator()
    acc.add(pred, gt)
    res = acc.result()
    assert res.ap_at(0.3, "standard")[0] == 1.0
    assert res.ap_at(0.4, "standard")[0] == 0.0
    assert match_greedy(np.array([[1 / 3]]), 1 / 3)[0] == -1


def test_greedy_takes_best_free_ground_truth() -> None:
    iou = np.array([[0.9, 0.6], [0.8, 0.0], [0.7, 0.55]])
    np.testing.assert_array_equal(match_greedy(iou, 0.5), [0, -1, 1])


def test_voc_rule_only_looks_at_the_best_ground_truth() -> None:
    # the second detection's best ground truth (0) is taken: greedy falls back to 1, VOC
    # counts a false positive
    iou = np.array([[0.9, 0.3], [0.8, 0.6]])
    np.testing.assert_array_equal(match_detections(iou, [0.5], "greedy"), [[0, 1]])
    np.testing.assert_array_equal(match_detections(iou, [0.5], "voc"), [[0, -1]])
    # several thresholds at once: at 0.85 only the first detection matches
    np.testing.assert_array_equal(match_detections(iou, [0.5, 0.85], "greedy"), [[0, 1], [0, -1]])
    with pytest.raises(ValueError, match="unknown matching rule 'coco'"):
        match_detections(iou, [0.5], "coco")  # type: ignore[arg-type]


def test_protocols_differ_on_a_detection_between_two_objects() -> None:
    # det1 on A; det2 between A (IoU 0.48) and B (IoU 0.40), threshold 0.3:
    # VOC -> its best (A) is taken, FP; greedy -> TP on B
    gt = _boxes(_box(2.0), _box(2.62))
    pred = _boxes(_box(2.0, score=0.9), _box(2.28, score=0.8))
    acc = DetectionAccumulator(thresholds=(0.3,))
    acc.add(pred, gt)
    res = acc.result()
    k = list(acc.thresholds).index(0.3)
    assert res.n_tp["paper"][k, 0] == 2 and res.n_tp["standard"][k, 0] == 1


def test_ap_functions_and_mean_rules() -> None:
    assert ap_paper(np.array([1.0, 0.5]), np.array([0.5, 0.5])) == pytest.approx(0.5)
    assert ap_standard(np.array([0.5, 1.0]), np.array([0.5, 1.0])) == pytest.approx(1.0)
    assert math.isnan(average_precision(np.zeros(0), np.zeros(0, bool), 0, "paper"))
    with pytest.raises(ValueError, match="unknown AP protocol 'coco'"):
        average_precision(np.ones(1), np.ones(1, bool), 1, "coco")  # type: ignore[arg-type]
    ap = np.array([1.0, 0.0, np.nan, 0.5])
    assert mean_ap(ap, "paper") == pytest.approx(0.75)  # zero AP left out
    assert mean_ap(ap, "standard") == pytest.approx(0.5)  # NaN (no GT) left out


def test_to_dict_keys_and_ranges() -> None:
    acc = DetectionAccumulator()
    acc.add(_boxes(_box(2.0, score=0.9)), _boxes(_box(2.0)))
    res = acc.result()
    d = res.to_dict()
    for proto in ("standard", "paper"):
        assert {"ap@0.5", "map@0.5", "map@0.1:0.9", "map@0.5:0.95"} <= set(d[proto])
        assert set(d[proto]["ap@0.5"]) == set(CLASS_NAMES)
        assert d[proto]["ap@0.5"]["person"] == 1.0 and d[proto]["ap@0.5"]["lift"] is None
        assert set(d[proto]["ap"]) == {f"{t:.2f}" for t in acc.thresholds}
    counts = res.counts_dict()["counts"]
    assert counts["person"] == {"gt": 1, "pred": 1, "tp@0.5": 1, "tp@0.5_standard": 1}


def test_frames_must_agree() -> None:
    acc = DetectionAccumulator()
    with pytest.raises(ValueError, match="frame 'map'"):
        acc.add(Boxes.empty(frame="map"), Boxes.empty())


def test_direction_and_axis_errors_of_the_matches() -> None:
    """A flipped person (class 0) matches (the box is the same), its axis is exact and its
    direction wrong; a trash bin (class 1, yaw-symmetric) has no direction to be right."""
    gt = _boxes(_box(2.0, yaw=0.3), _box(4.0, yaw=-1.0), _box(6.0, cls=1, yaw=0.5))
    pred = _boxes(
        _box(2.0, yaw=0.3 + math.pi), _box(4.0, yaw=-0.9), _box(6.0, cls=1, yaw=0.5 + math.pi)
    ).with_(yaw_conf=np.array([0.2, 0.9, 0.5], np.float32))
    acc = DetectionAccumulator()
    acc.add(pred, gt)
    res = acc.result()
    assert res.direction_right[0] == 0.5 and np.isnan(res.direction_right[1])
    assert res.axis_error[0] == pytest.approx(0.05) and res.axis_error[1] == pytest.approx(0.0)
    assert res.yaw_error[0] == pytest.approx((math.pi + 0.1) / 2)
    assert res.direction_conf == {"right": pytest.approx(0.9), "wrong": pytest.approx(0.2)}
    errors = res.counts_dict()["errors@0.5"]
    assert errors["person"]["direction_right"] == 0.5
    assert errors["trash_bin"]["direction_right"] is None
    assert res.counts_dict()["direction_conf@0.5"] == {
        "right": pytest.approx(0.9),
        "wrong": pytest.approx(0.2),
    }
