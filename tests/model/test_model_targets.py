"""Target encoding and decoding: round trip, Gaussian radius, majority-vote seg."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import NUM_CLASSES, NUM_SEG_CLASSES, yaw_symmetric_mask
from coopmap.errors import ModelError
from coopmap.geometry import angle_diff
from coopmap.model import IGNORE_INDEX, collate_targets, decode, encode_targets
from coopmap.model.targets import gaussian_radius, reduce_seg_majority

PAPER = BEVGeometry()  # 608 x 608 -> 152 x 152 outputs
FAST = BEVGeometry(rows=320, cols=320)


def spread_boxes(n: int, seed: int = 0) -> Boxes:
    """n boxes of random classes on a jittered lattice (centres >= 1.4 m apart)."""
    rng = np.random.default_rng(seed)
    lattice = np.array(
        [(x, y) for x in np.arange(1.0, 10.0, 1.6) for y in np.arange(-4.2, 4.5, 1.6)]
    )
    xy = lattice[rng.permutation(len(lattice))[:n]] + rng.uniform(-0.1, 0.1, (n, 2))
    cls = rng.integers(0, NUM_CLASSES, n)
    w, length, h = rng.uniform(0.3, 0.9, n), rng.uniform(0.35, 1.2, n), rng.uniform(0.3, 1.9, n)
    params = np.column_stack([xy, -0.5 + h / 2, w, length, h, rng.uniform(-np.pi, np.pi, n)])
    return Boxes(cls, params)


def targets_as_outputs(t: dict[str, np.ndarray], axis: bool = False) -> dict[str, torch.Tensor]:
    """Network-like outputs that reproduce the targets exactly (logits for hm and seg);
    with ``axis``, also the ``axis`` output of a ``yaw_axis`` model."""
    _, h, w = t["hm_cen"].shape
    hm = np.clip(t["hm_cen"], 1e-6, 1 - 1e-6)
    out = {"hm_cen": torch.from_numpy(np.log(hm / (1 - hm)))[None]}
    regressed = (("cen_offset", 2), ("direction", 2), ("z_coor", 1), ("dim", 3))
    for name, c in regressed + ((("axis", 2),) if axis else ()):
        dense = np.zeros((c, h * w), np.float32)
        used = t["obj_mask"] > 0
        dense[:, t["indices"][used]] = t[name][used].T
        out[name] = torch.from_numpy(dense.reshape(c, h, w))[None]
    seg = np.where(t["seg"] == IGNORE_INDEX, 0, t["seg"])
    out["seg"] = (
        torch.nn.functional.one_hot(torch.from_numpy(seg), NUM_SEG_CLASSES)
        .permute(2, 0, 1)[None]
        .float()
    )
    return out


@pytest.mark.parametrize("geometry", [PAPER, FAST], ids=["paper", "fast"])
def test_encode_decode_round_trip(geometry: BEVGeometry) -> None:
    boxes = spread_boxes(25, seed=3)
    t = encode_targets(boxes, None, geometry)
    assert t["obj_mask"].sum() == 25
    ((got, class_map),) = decode(targets_as_outputs(t), geometry, score_threshold=0.3)
    assert len(got) == len(boxes)
    out_geo = geometry.downsampled(4)
    # match each true box to the decoded one of the same class nearest to it
    for i in range(len(boxes)):
        d = np.linalg.norm(got.xy - boxes.xy[i], axis=1) + 1e3 * (got.cls != boxes.cls[i])
        j = int(d.argmin())
        assert d[j] <= max(out_geo.res_x, out_geo.res_y)  # within one output cell
        assert d[j] < 1e-5  # in fact exact: the offset target is the sub-cell position
        assert got.score[j] > 0.99
        assert got.z[j] == pytest.approx(boxes.z[i], abs=1e-6)
        np.testing.assert_allclose(got.params[j, 3:6], boxes.params[i, 3:6], rtol=1e-6)  # dims
        dyaw = angle_diff(got.yaw[j], boxes.yaw[i])
        if yaw_symmetric_mask()[boxes.cls[i]]:
            dyaw = min(abs(dyaw), abs(angle_diff(got.yaw[j] + np.pi, boxes.yaw[i])))
        assert abs(dyaw) < 1e-3
    assert class_map.shape == out_geo.shape and class_map.dtype == np.uint8


def test_decoded_direction_confidence_is_the_length_of_the_sin_cos_vector() -> None:
    boxes = spread_boxes(4, seed=5)
    t = encode_targets(boxes, None, FAST)
    out = targets_as_outputs(t)
    assert (t["obj_mask"] > 0).sum() == 4
    scale = torch.tensor([0.25, 0.6, 1.0, 1.7])  # 1.7: more than a unit vector
    rows, cols = np.divmod(t["indices"][:4], out["direction"].shape[-1])
    for k in range(4):
        out["direction"][0, :, rows[k], cols[k]] *= scale[k]
    ((got, _),) = decode(out, FAST, score_threshold=0.3)
    for k in range(4):
        j = int(np.linalg.norm(got.xy - boxes.xy[k], axis=1).argmin())
        assert got.yaw_conf[j] == pytest.approx(min(float(scale[k]), 1.0), abs=1e-5)
        assert abs(angle_diff(got.yaw[j], np.arctan2(*t["direction"][k]))) < 1e-4  # yaw kept


def test_axis_target_is_the_same_for_both_fronts() -> None:
    yaw = np.array([0.3, 0.3 + np.pi, -2.0])
    boxes = Boxes([0, 0, 0], [[2, 0, 0, 0.5, 1.0, 0.5, y] for y in yaw])  # person: directed
    boxes.params[:, 1] = [-2.0, 0.0, 2.0]
    t = encode_targets(boxes, None, FAST)
    np.testing.assert_allclose(
        t["axis"][:3], np.column_stack([np.sin(2 * yaw), np.cos(2 * yaw)]), atol=1e-6
    )
    np.testing.assert_allclose(t["axis"][0], t["axis"][1], atol=1e-6)
    assert not np.allclose(t["direction"][0], t["direction"][1])


def test_axis_model_decodes_yaw_from_the_axis_and_the_front_from_direction() -> None:
    """yaw = the axis turned to where ``direction`` points; yaw_conf = |projection|."""
    boxes = spread_boxes(5, seed=7)
    boxes.cls[:] = 0  # person: a directed class (no symmetric fold)
    t = encode_targets(boxes, None, FAST)
    out = targets_as_outputs(t, axis=True)
    rows, cols = np.divmod(t["indices"][:5], out["direction"].shape[-1])
    true_dir = torch.from_numpy(t["direction"][:5])
    normal = torch.stack([true_dir[:, 1], -true_dir[:, 0]], dim=1)  # perpendicular
    # a short vector pointing to the front, a long one to the back, a mostly sideways one
    # to the front, one exactly sideways with a back component, and a zero vector
    fake = torch.stack(
        [
            0.3 * true_dir[0],
            -1.4 * true_dir[1],
            0.9 * normal[2] + 0.2 * true_dir[2],
            0.8 * normal[3] - 0.05 * true_dir[3],
            0.0 * true_dir[4],
        ]
    )
    for k in range(5):
        out["direction"][0, :, rows[k], cols[k]] = fake[k]
    ((got, _),) = decode(out, FAST, score_threshold=0.3)
    expect_conf = [0.3, 1.0, 0.2, 0.05, 0.0]
    expect_flip = [False, True, False, True, False]
    for k in range(5):
        j = int(np.linalg.norm(got.xy - boxes.xy[k], axis=1).argmin())
        assert got.yaw_conf[j] == pytest.approx(expect_conf[k], abs=1e-5)
        want = boxes.yaw[k] + (np.pi if expect_flip[k] else 0.0)
        assert abs(angle_diff(got.yaw[j], want)) < 1e-4, k
        assert -np.pi <= got.yaw[j] <= np.pi


def test_a_short_axis_vector_leaves_the_yaw_to_direction() -> None:
    """A round object's axis is undecidable (a short axis vector): yaw and confidence
    then come from ``direction`` alone, as for a model without the axis output."""
    from coopmap.model.decode import AXIS_MIN

    boxes = spread_boxes(2, seed=8)
    boxes.cls[:] = 0
    t = encode_targets(boxes, None, FAST)
    out = targets_as_outputs(t, axis=True)
    rows, cols = np.divmod(t["indices"][:2], out["direction"].shape[-1])
    turned = torch.tensor([np.sin(boxes.yaw[0] + 0.7), np.cos(boxes.yaw[0] + 0.7)]) * 0.6
    for k, scale in ((0, 0.9 * AXIS_MIN), (1, 1.1 * AXIS_MIN)):
        out["axis"][0, :, rows[k], cols[k]] *= scale
        out["direction"][0, :, rows[k], cols[k]] = (
            turned if k == 0 else 0.6 * torch.from_numpy(t["direction"][1])
        )
    ((got, _),) = decode(out, FAST, score_threshold=0.3)
    j0 = int(np.linalg.norm(got.xy - boxes.xy[0], axis=1).argmin())
    j1 = int(np.linalg.norm(got.xy - boxes.xy[1], axis=1).argmin())
    assert abs(angle_diff(got.yaw[j0], boxes.yaw[0] + 0.7)) < 1e-4  # direction's angle
    assert got.yaw_conf[j0] == pytest.approx(0.6, abs=1e-5)
    assert abs(angle_diff(got.yaw[j1], boxes.yaw[1])) < 1e-4  # the axis, trusted
    assert got.yaw_conf[j1] == pytest.approx(0.6, abs=1e-5)


def test_heatmap_peaks_and_minimum_radius() -> None:
    # CenterNet's radius of a 0.1 m box on the paper's 152 grid is 0; ours is at least 1
    small = Boxes([11], [[5.03, 0.03, -0.36, 0.10, 0.10, 0.28, 0.0]])
    assert int(gaussian_radius(0.1 / (10 / 152), 0.1 / (10 / 152))) == 0
    t = encode_targets(small, None, PAPER)
    hm = t["hm_cen"][11]
    r, c = divmod(int(t["indices"][0]), 152)
    assert hm[r, c] == 1.0 and hm.max() == 1.0
    assert 0.0 < hm[r + 1, c] < 1.0 and 0.0 < hm[r, c - 1] < 1.0  # at least one cell of spread
    assert np.count_nonzero(hm == 1.0) == 1
    assert np.count_nonzero(t["hm_cen"]) == np.count_nonzero(hm)


def test_boxes_outside_grid_and_overflow_are_dropped() -> None:
    boxes = Boxes([0, 1], [[-1.0, 0, 0, 0.5, 0.5, 1, 0], [3.0, 7.0, 0, 0.5, 0.5, 1, 0]])
    t = encode_targets(boxes, None, FAST)
    assert t["obj_mask"].sum() == 0 and t["hm_cen"].max() == 0
    t = encode_targets(spread_boxes(20), None, FAST, max_objects=8)
    assert t["obj_mask"].sum() == 8 and t["indices"].shape == (8,)


def test_symmetric_yaw_is_folded() -> None:
    bin_ = Boxes([1], [[5, 0, 0, 0.4, 0.4, 0.44, 3.0]])  # trash_bin: symmetric
    person = Boxes([0], [[5, 0, 0, 0.5, 0.35, 1.75, 3.0]])
    sin, cos = encode_targets(bin_, None, FAST)["direction"][0]
    assert np.arctan2(sin, cos) == pytest.approx(3.0 - np.pi, abs=1e-6)
    sin, cos = encode_targets(person, None, FAST)["direction"][0]
    assert np.arctan2(sin, cos) == pytest.approx(3.0, abs=1e-6)


def test_seg_majority_vote_not_nearest() -> None:
    fine = BEVGeometry(rows=8, cols=8)
    coarse = fine.downsampled(4)  # 2 x 2, blocks of 4 x 4
    seg = np.zeros((8, 8), np.int64)
    seg[0:4, 0:4] = 3
    seg[0, 0] = 0  # block (0, 0): 15 votes for 3, one for 0
    seg[0:4, 4:8] = 0
    seg[2, 6] = 5  # nearest-pixel sampling at the block centre would pick 5
    seg[4:8, 0:4] = IGNORE_INDEX  # block (1, 0): nothing known
    seg[4:8, 4:8] = IGNORE_INDEX
    seg[5, 5] = 7  # block (1, 1): the only known pixel decides
    out = reduce_seg_majority(seg, fine, coarse)
    np.testing.assert_array_equal(out, [[3, 0], [IGNORE_INDEX, 7]])
    assert out.dtype == np.int64


def test_seg_from_608_grid_onto_fast_outputs() -> None:
    seg = np.zeros(PAPER.shape, np.uint8)
    seg[:, 304:] = 4  # left half (y >= 0) table
    t = encode_targets(Boxes.empty(), seg, FAST, seg_geometry=PAPER)
    assert t["seg"].shape == (80, 80)
    assert (t["seg"][:, :40] == 0).all() and (t["seg"][:, 40:] == 4).all()
    with pytest.raises(ModelError, match=r"seg map shape \(10, 10\)"):
        encode_targets(Boxes.empty(), np.zeros((10, 10), np.uint8), FAST, seg_geometry=PAPER)


def test_collate_stacks_batch() -> None:
    ts = [encode_targets(spread_boxes(3, s), None, FAST) for s in range(3)]
    batch = collate_targets(ts)
    assert batch["hm_cen"].shape == (3, 14, 80, 80)
    assert batch["indices"].dtype == torch.int64 and batch["indices"].shape == (3, 64)
    assert batch["seg"].shape == (3, 80, 80)
    with pytest.raises(ModelError, match="empty"):
        collate_targets([])
