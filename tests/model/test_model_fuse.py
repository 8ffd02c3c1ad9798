"""The fused class map: the head's segmentation refined by the detected boxes."""

from __future__ import annotations

import numpy as np
import pytest

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.dataset import Sample
from coopmap.errors import ModelError
from coopmap.evaluate import evaluate_split
from coopmap.model import fuse_class_map
from coopmap.model.decode import clean_class_map

GEO = BEVGeometry().scaled(80, 80)  # 10 x 10 m, 0.125 m cells


def _box(cls: int, x: float, y: float, w: float, length: float, yaw: float, score: float) -> Boxes:
    return Boxes([cls], [[x, y, 0.0, w, length, 1.0, yaw]], [score])


def _cells(boxes: Boxes, geometry: BEVGeometry) -> np.ndarray:
    """(h, w) bool: cell centres inside the first box (reference: Boxes.contains_points)."""
    x, y = geometry.cell_centres()
    xx, yy = np.meshgrid(x, y, indexing="ij")
    pts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    return boxes[:1].contains_points(pts)[0].reshape(geometry.shape)


def test_box_over_mislabelled_region_takes_its_class() -> None:
    head = np.zeros(GEO.shape, np.uint8)
    head[30:40, 30:40] = 6  # a "table" blob (class 5 + 1) where a person stands
    head[70:75, 5:10] = 3  # an object no box covers
    person = _box(0, 4.375, -0.625, 1.5, 1.5, 0.0, 0.9)  # cells 29..40 x 29..40
    fused = fuse_class_map(head, person, GEO, outside="keep")
    assert (fused[30:40, 30:40] == 1).all()
    assert (fused[70:75, 5:10] == 3).all()  # kept
    cleaned = fuse_class_map(head, person, GEO)  # default: unconfirmed objects -> background
    assert (cleaned[30:40, 30:40] == 1).all() and (cleaned[70:75, 5:10] == 0).all()
    outside = np.ones(GEO.shape, bool)
    outside[30:40, 30:40] = False
    outside[70:75, 5:10] = False
    assert (fused[outside] == 0).all()  # background outside the box unchanged
    assert (head[30:40, 30:40] == 6).all()  # the input is not modified
    assert fused.dtype == np.uint8


def test_foreground_keeps_free_space_footprint_paints_it() -> None:
    head = np.zeros(GEO.shape, np.uint8)
    head[30:35, 30:40] = 4  # the head sees half the object
    box = _box(8, 4.375, -0.625, 1.5, 1.5, 0.0, 0.8)  # pallet jack over rows 29..40
    inside = _cells(box, GEO)
    fg = fuse_class_map(head, box, GEO, fill="foreground")
    np.testing.assert_array_equal(fg[30:35, 30:40], 9)
    assert (fg[inside & (head == 0)] == 0).all()
    fp = fuse_class_map(head, box, GEO, fill="footprint")
    assert (fp[inside] == 9).all() and (fp[~inside] == 0).all()


@pytest.mark.parametrize("yaw", [0.0, 0.4, -1.2, 2.9])
def test_rotated_footprint_matches_contains_points(yaw: float) -> None:
    head = np.full(GEO.shape, 2, np.uint8)
    box = _box(11, 5.1, 0.3, 0.9, 2.3, yaw, 0.7)
    fused = fuse_class_map(head, box, GEO, fill="footprint")
    inside = _cells(box, GEO)
    assert inside.sum() > 50
    np.testing.assert_array_equal(fused == 12, inside)


def test_unconfident_boxes_ignored_most_confident_wins() -> None:
    head = np.full(GEO.shape, 5, np.uint8)
    low = _box(3, 5.0, 0.0, 1.0, 1.0, 0.0, 0.2)
    assert (fuse_class_map(head, low, GEO, outside="keep") == 5).all()
    assert (fuse_class_map(head, low, GEO) == 0).all()  # no confident box: no object
    a = _box(1, 5.0, 0.0, 1.0, 1.0, 0.0, 0.95)
    b = _box(2, 5.0, 0.25, 1.0, 1.0, 0.0, 0.6)
    for boxes in (Boxes.concat([a, b]), Boxes.concat([b, a])):
        fused = fuse_class_map(head, boxes, GEO)
        centre = GEO.metres_to_pixels(np.array([5.0, 0.0])).astype(int)
        assert fused[centre[0], centre[1]] == 2  # a (class 1) over b where they overlap
        assert (fused == 3).any()  # b keeps the part a does not cover
    assert (fuse_class_map(head, low, GEO, score_threshold=0.1) == 4).any()
    assert (fuse_class_map(head, low, GEO, score_threshold=0.1) == 0).any()


def test_grid_follows_the_map_and_errors() -> None:
    head = np.zeros((40, 40), np.uint8)  # same region, coarser grid
    box = _box(0, 5.0, 0.0, 1.0, 1.0, 0.0, 0.9)
    fp = fuse_class_map(head, box, GEO, fill="footprint")
    assert fp.shape == (40, 40) and (fp == 1).sum() == 16  # 1 m / 0.25 m = 4 x 4 cells
    assert (fuse_class_map(head, Boxes.empty(), GEO) == 0).all()
    with pytest.raises(ModelError, match="2-D"):
        fuse_class_map(np.zeros((2, 40, 40)), box, GEO)
    with pytest.raises(ModelError, match="fill must be"):
        fuse_class_map(head, box, GEO, fill="all")  # type: ignore[arg-type]
    with pytest.raises(ModelError, match="outside must be"):
        fuse_class_map(head, box, GEO, outside="drop")  # type: ignore[arg-type]


class _Det:
    """A detector that returns fixed boxes and a head map with a mislabelled object."""

    def __init__(self, boxes: Boxes, class_map: np.ndarray) -> None:
        self.boxes, self.class_map = boxes, class_map
        self.output_geometry = GEO
        self.timings: dict[str, float] = {}

    def __call__(self, points: np.ndarray) -> _Det:
        return self


def test_evaluate_reports_raw_and_fused_segmentation() -> None:
    person = _box(0, 4.375, -0.625, 1.5, 1.5, 0.0, 1.0)
    gt = np.zeros(GEO.shape, np.uint8)
    gt[_cells(person, GEO)] = 1
    head = np.where(gt > 0, 6, 0).astype(np.uint8)  # right shape, wrong class (table)
    sample = Sample("0", np.zeros((1, 4), np.float32), person, gt)
    res = evaluate_split([sample], _Det(person.with_(score=[0.9]), head), progress=False)
    assert res.segmentation.iou[1] == pytest.approx(0.0)
    assert res.segmentation_fused is not None
    assert res.segmentation_fused.iou[1] == pytest.approx(1.0)
    d = res.to_dict()
    assert d["segmentation"]["per_class"]["person"]["iou"] == pytest.approx(0.0)
    assert d["segmentation_fused"]["per_class"]["person"]["iou"] == pytest.approx(1.0)
    assert d["segmentation_fused"]["miou_without_background"] == pytest.approx(1.0)
    report = res.report_markdown()
    assert "Fused class map" in report and "| person | 0.0 | 100.0 |" in report


def test_clean_class_map_drops_small_pieces_of_one_class() -> None:
    head = np.zeros(GEO.shape, np.uint8)
    head[10:14, 10:14] = 2  # 16 cells of a trash bin: kept
    head[10:12, 14] = 7  # a 2-cell piece of "cart" on its side: goes
    head[40, 40] = head[41, 41] = head[42, 42] = 3  # 3 diagonal cells: one piece, goes
    head[60:62, 60:63] = 4  # 6 cells (0.094 m^2 >= 0.08): kept
    head[70, 70:75] = 5  # 5 cells (0.078 m^2 < 0.08): goes
    before = head.copy()
    clean = clean_class_map(head, GEO, 0.08)
    np.testing.assert_array_equal(head, before)  # the input is not modified
    expected = np.zeros_like(head)
    expected[10:14, 10:14] = 2
    expected[60:62, 60:63] = 4
    np.testing.assert_array_equal(clean, expected)
    assert clean.dtype == np.uint8
    np.testing.assert_array_equal(clean_class_map(head, GEO, 0.0), head)  # 0: the argmax
    # the area is in m^2: the same pieces on a grid twice as fine are the same decision
    fine = np.kron(head, np.ones((2, 2), np.uint8))
    np.testing.assert_array_equal(
        clean_class_map(fine, GEO.scaled(160, 160), 0.08), np.kron(expected, np.ones((2, 2)))
    )
    # diagonal neighbours join a piece (8-neighbourhood): 6 diagonal cells stay
    diag = np.zeros(GEO.shape, np.uint8)
    diag[np.arange(6), np.arange(6)] = 9
    np.testing.assert_array_equal(clean_class_map(diag, GEO, 0.08), diag)


def test_clean_class_map_rejects_bad_input() -> None:
    with pytest.raises(ModelError, match=r"2-D \(h, w\) map, got shape \(1, 80, 80\)"):
        clean_class_map(np.zeros((1, 80, 80), np.uint8), GEO, 0.08)
    with pytest.raises(ModelError, match="min_area must be a finite area >= 0 m\\^2, got -1"):
        clean_class_map(np.zeros((80, 80), np.uint8), GEO, -1.0)
    with pytest.raises(ModelError, match="got nan"):
        clean_class_map(np.zeros((80, 80), np.uint8), GEO, float("nan"))


class _DetArgmax(_Det):
    """A detector that also hands over the head's bare argmax (as coopmap.detect does)."""

    def __init__(self, boxes: Boxes, class_map: np.ndarray, argmax: np.ndarray) -> None:
        super().__init__(boxes, class_map)
        self.class_map_argmax = argmax


def test_evaluate_reports_the_bare_argmax_beside_the_head_map() -> None:
    person = _box(0, 4.375, -0.625, 1.5, 1.5, 0.0, 1.0)
    gt = np.zeros(GEO.shape, np.uint8)
    gt[_cells(person, GEO)] = 1
    argmax = gt.copy()
    argmax[70:72, 5] = 8  # a 2-cell speck of a class absent from the scan
    head = clean_class_map(argmax, GEO, 0.08)
    sample = Sample("0", np.zeros((1, 4), np.float32), person, gt)
    det = _DetArgmax(person.with_(score=[0.9]), head, argmax)
    res = evaluate_split([sample], det, progress=False)
    assert res.segmentation_argmax is not None
    # the speck's class is scored (IoU 0) in the argmax, not in the head's map
    assert res.segmentation_argmax.miou_without_background == pytest.approx(0.5)
    assert res.segmentation.miou_without_background == pytest.approx(1.0)
    d = res.to_dict()
    assert d["segmentation_argmax"]["miou_without_background"] == pytest.approx(0.5)
    assert "| person | 100.0 | 100.0 | 100.0 |" in res.report_markdown()
    plain = evaluate_split([sample], _Det(person.with_(score=[0.9]), head), progress=False)
    assert plain.segmentation_argmax is None and plain.to_dict()["segmentation_argmax"] is None
