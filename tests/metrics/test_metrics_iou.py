"""Rotated BEV IoU against shapely's scalar polygons, and heading errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from coopmap.boxes import Boxes
from coopmap.metrics import rotated_iou, yaw_error


def _random_boxes(rng: np.random.Generator, n: int) -> Boxes:
    params = np.column_stack(
        [
            rng.uniform(0, 3, n),
            rng.uniform(-1.5, 1.5, n),
            rng.uniform(0, 1, n),
            rng.uniform(0.2, 1.5, n),
            rng.uniform(0.2, 2.0, n),
            rng.uniform(0.3, 2.0, n),
            rng.uniform(-math.pi, math.pi, n),
        ]
    )
    return Boxes(rng.integers(0, 14, n), params)


def _scalar_iou(a: np.ndarray, b: np.ndarray) -> float:
    pa, pb = Polygon(a), Polygon(b)
    inter = pa.intersection(pb).area
    return inter / (pa.area + pb.area - inter)


def test_matches_scalar_shapely_on_random_boxes() -> None:
    rng = np.random.default_rng(0)
    a, b = _random_boxes(rng, 40), _random_boxes(rng, 30)
    iou = rotated_iou(a, b)
    ca, cb = a.corners_bev(), b.corners_bev()
    ref = np.array([[_scalar_iou(ca[i], cb[j]) for j in range(len(b))] for i in range(len(a))])
    assert iou.shape == (40, 30)
    assert (ref > 0).sum() > 50  # the random set really overlaps
    np.testing.assert_allclose(iou, ref, atol=1e-9)


def test_identical_is_one_disjoint_is_zero() -> None:
    rng = np.random.default_rng(1)
    a = _random_boxes(rng, 10)
    np.testing.assert_allclose(np.diag(rotated_iou(a, a)), 1.0, atol=1e-12)
    far = a.with_(params=a.params + np.array([100.0, 0, 0, 0, 0, 0, 0]))
    assert np.all(rotated_iou(a, far) == 0.0)


def test_reference_values_and_yaw_pi_invariance() -> None:
    unit = np.array([[0.0, 0, 0, 1, 1, 1, 0]])
    half = np.array([[0.5, 0, 0, 1, 1, 1, 0]])  # shifted by half a side: 0.5 / 1.5
    assert rotated_iou(unit, half)[0, 0] == pytest.approx(1 / 3)
    rot = np.array([[0.0, 0, 0, 1, 1, 1, math.pi / 4]])  # square in its 45 deg copy
    assert rotated_iou(unit, rot)[0, 0] == pytest.approx(
        (2 * math.sqrt(2) - 2) / (4 - 2 * math.sqrt(2))
    )
    box = np.array([[1.0, 2, 0, 0.6, 1.2, 1, 0.3]])
    flipped = box.copy()
    flipped[0, 6] += math.pi
    assert rotated_iou(box, flipped)[0, 0] == pytest.approx(1.0)


def test_empty_inputs_and_bad_shape() -> None:
    assert rotated_iou(Boxes.empty(), np.zeros((3, 7))).shape == (0, 3)
    with pytest.raises(ValueError, match=r"\(N, 7\)"):
        rotated_iou(np.zeros((2, 5)), np.zeros((1, 7)))


def test_yaw_error_modulo_pi_for_symmetric_classes() -> None:
    # class 5 trash_can is yaw_symmetric, class 0 person is not
    err = yaw_error(np.array([math.pi, math.pi, 0.1]), np.zeros(3), np.array([5, 0, 0]))
    np.testing.assert_allclose(err, [0.0, math.pi, 0.1], atol=1e-12)
