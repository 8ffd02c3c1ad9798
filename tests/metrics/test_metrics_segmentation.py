"""Segmentation scores: the paper's per-sample protocol, dataset IoU, majority reduction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coopmap.classes import CLASS_NAMES
from coopmap.metrics import SegmentationAccumulator, confusion_matrix, reduce_majority


def test_per_sample_protocol_by_hand() -> None:
    # sample 1 (2x4): class value 1 gt in 4 cells, predicted in 3 of them + 1 elsewhere
    gt1 = np.array([[1, 1, 1, 1], [0, 0, 0, 0]])
    pr1 = np.array([[1, 1, 1, 0], [1, 0, 0, 0]])
    # sample 2: value 1 absent from both (skipped); value 2 only predicted (precision 0)
    gt2 = np.zeros((2, 4), int)
    pr2 = np.array([[2, 0, 0, 0], [0, 0, 0, 0]])
    acc = SegmentationAccumulator()
    acc.add(pr1, gt1)
    acc.add(pr2, gt2)
    r = acc.result()
    # value 1 scored in sample 1 only: tp 3, fp 1, fn 1
    assert r.precision[1] == pytest.approx(0.75)
    assert r.recall[1] == pytest.approx(0.75)
    assert r.iou[1] == pytest.approx(0.6)
    assert r.n_samples[1] == 1
    # value 2 scored in sample 2 only, all zero
    assert (r.precision[2], r.recall[2], r.iou[2]) == (0.0, 0.0, 0.0)
    # background: sample 1 tp 3 fp 1 fn 1 -> 0.75 / 0.75 / 0.6; sample 2 tp 7 fp 0 fn 1
    assert r.precision[0] == pytest.approx((0.75 + 1.0) / 2)
    assert r.recall[0] == pytest.approx((0.75 + 7 / 8) / 2)
    assert r.iou[0] == pytest.approx((0.6 + 7 / 8) / 2)
    # dataset level background: tp 10, fp 1, fn 2
    assert r.iou_dataset[0] == pytest.approx(10 / 13)
    assert math.isnan(r.iou[3]) and math.isnan(r.iou_dataset[3])
    assert r.miou_without_background == pytest.approx((0.6 + 0.0) / 2)


def test_perfect_prediction_gives_one() -> None:
    rng = np.random.default_rng(0)
    acc = SegmentationAccumulator()
    for _ in range(3):
        seg = rng.integers(0, 15, (20, 20))
        acc.add(seg, seg)
    r = acc.result()
    assert np.all(r.iou == 1.0) and np.all(r.precision == 1.0) and np.all(r.recall == 1.0)
    assert r.miou_without_background == 1.0 and r.miou_dataset_without_background == 1.0


def test_reduce_majority_blocks_and_uneven_ratio() -> None:
    seg = np.zeros((8, 8), np.uint8)
    seg[0:4, 0:4] = 3
    seg[0, 4:8] = 5  # one row of 4 in a 4x4 block: background keeps the majority
    seg[4:7, 4:8] = 7  # 12 of 16 cells
    out = reduce_majority(seg, (2, 2))
    np.testing.assert_array_equal(out, [[3, 0], [0, 7]])
    # 608 -> 80: every coarse cell gets 7 or 8 fine rows; a uniform map stays uniform
    big = np.full((608, 608), 9, np.uint8)
    assert np.all(reduce_majority(big, (80, 80)) == 9)
    big[:304] = 2
    red = reduce_majority(big, (80, 80))
    assert np.all(red[:40] == 2) and np.all(red[40:] == 9)


def test_accumulator_reduces_finer_ground_truth() -> None:
    gt = np.zeros((608, 608), np.uint8)
    gt[100:200, 300:400] = 4
    pred = reduce_majority(gt, (152, 152))
    acc = SegmentationAccumulator()
    acc.add(pred, gt)
    r = acc.result()
    assert r.iou[4] == 1.0 and r.grid == (152, 152)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match=r"differ in shape"):
        confusion_matrix(np.zeros((2, 2), int), np.zeros((3, 3), int))
    with pytest.raises(ValueError, match=r"values must lie in 0\.\.14, got 15\.\.15"):
        confusion_matrix(np.array([[15]]), np.array([[0]]))
    with pytest.raises(ValueError, match="cannot reduce a 4x4 map to 8x8"):
        reduce_majority(np.zeros((4, 4), int), (8, 8))


def test_to_dict_schema() -> None:
    acc = SegmentationAccumulator()
    acc.add(np.array([[1, 0]]), np.array([[1, 0]]))
    d = acc.result().to_dict()
    assert set(d["per_class"]) == set(CLASS_NAMES)
    assert set(d["per_class"]["person"]) >= {"precision", "recall", "iou"}
    assert d["per_class"]["person"]["iou"] == 1.0 and d["per_class"]["lift"]["iou"] is None
    assert d["miou_without_background"] == 1.0


@pytest.mark.parametrize("out", [152, 80])
def test_reduce_majority_agrees_with_target_encoder(out: int) -> None:
    from coopmap.bev.geometry import BEVGeometry
    from coopmap.model.targets import reduce_seg_majority

    rng = np.random.default_rng(out)
    # blocky random map so that votes are not all ties
    seg = np.kron(rng.integers(0, 15, (76, 76)), np.ones((8, 8), int)).astype(np.uint8)
    seg[rng.random(seg.shape) < 0.2] = 0
    geo = BEVGeometry()
    ref = reduce_seg_majority(seg, geo, geo.scaled(out))
    np.testing.assert_array_equal(reduce_majority(seg, (out, out)), ref)


def test_unknown_ground_truth_pixels_are_not_scored() -> None:
    gt = np.array([[1, 255], [0, 0]])
    pred = np.array([[1, 1], [0, 0]])  # the 1 on the unknown pixel is no false positive
    acc = SegmentationAccumulator()
    acc.add(pred, gt)
    r = acc.result()
    assert r.precision[1] == 1.0 and r.iou[1] == 1.0
    assert r.confusion.sum() == 3
