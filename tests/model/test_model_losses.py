"""CoopLoss: empty scenes, overfitting one batch, gradients to every head."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.errors import ModelError
from coopmap.model import CoopLoss, LossWeights, build_model, collate_targets, encode_targets
from coopmap.model.losses import (
    LOSS_NAMES,
    balanced_l1_loss,
    focal_loss,
    lovasz_softmax,
    lovasz_softmax_per_image,
)

torch.set_num_threads(1)  # 2 threads on a loaded 2-core machine spin badly

GEO = BEVGeometry(max_x=5.0, min_y=-2.5, max_y=2.5, rows=64, cols=64)  # 0.078 m cells, 16 x 16 out
BOX_LOSSES = ("cen_offset", "direction", "z_coor", "dim")


def synthetic_sample(seed: int) -> tuple[np.ndarray, Boxes, np.ndarray]:
    """A BEV (3, 64, 64) with box-shaped blobs, their boxes, and the seg map (64, 64)."""
    rng = np.random.default_rng(seed)
    n = 3
    xy = np.column_stack([rng.uniform(0.8, 4.2, n), rng.uniform(-1.7, 1.7, n)])
    cls = rng.integers(0, 14, n)
    w, length, h = rng.uniform(0.4, 0.8, n), rng.uniform(0.6, 1.4, n), rng.uniform(0.4, 1.8, n)
    boxes = Boxes(cls, np.column_stack([xy, -0.5 + h / 2, w, length, h, rng.uniform(-3, 3, n)]))
    x, y = GEO.cell_centres()
    grid = np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2)
    pts = np.column_stack([grid, np.zeros(len(grid))])
    pts[:, 2] = -0.5 + 1e-3  # the floor
    inside = boxes.contains_points(pts)
    bev = np.zeros((3, 64 * 64), np.float32)
    seg = np.zeros(64 * 64, np.int64)
    for i in range(n):
        bev[1, inside[i]] = boxes.h[i] / GEO.z_range
        bev[2, inside[i]] = 0.6
        seg[inside[i]] = cls[i] + 1
    return bev.reshape(3, 64, 64), boxes, seg.reshape(64, 64)


def make_batch(seeds=(0, 1)) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    samples = [synthetic_sample(s) for s in seeds]
    bev = torch.from_numpy(np.stack([s[0] for s in samples]))
    targets = collate_targets([encode_targets(b, seg, GEO) for _, b, seg in samples])
    return bev, targets


def test_empty_scene_finite_loss_zero_box_losses() -> None:
    model = build_model("fast", geometry=GEO)
    out = model(torch.rand(2, 3, 64, 64))
    for seg in (None, np.zeros(GEO.shape, np.int64)):
        targets = collate_targets([encode_targets(Boxes.empty(), seg, GEO)] * 2)
        for kind in ("lovasz", "ce"):
            losses = CoopLoss(seg_loss=kind)(out, targets)
            assert set(losses) == {*LOSS_NAMES, "total"}
            assert all(torch.isfinite(v) for v in losses.values())
            assert all(losses[k].item() == 0.0 for k in (*BOX_LOSSES, "axis"))
            assert losses["hm_cen"].item() > 0
            assert (losses["seg"].item() == 0.0) == (seg is None)
            losses["total"].backward(retain_graph=True)


def generated_batch(geometry: BEVGeometry) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Two samples of the LiDAR simulator, encoded on ``geometry`` (seg from its 608 grid)."""
    from coopmap.bev import encode
    from coopmap.sim.generate import load_generator_config, make_sample

    cfg = load_generator_config()
    samples = [make_sample(cfg, 0, "train", i, nthreads=1) for i in range(2)]
    bev = torch.from_numpy(np.stack([encode(s.points, geometry) for s in samples]))
    targets = [
        encode_targets(s.labels.boxes, s.labels.seg, geometry, seg_geometry=cfg.geometry)
        for s in samples
    ]
    assert all(t["obj_mask"].sum() > 0 for t in targets)
    return bev, collate_targets(targets)


def test_overfit_one_batch_lowers_every_loss() -> None:
    torch.manual_seed(0)
    geometry = BEVGeometry(rows=96, cols=96)  # the whole 10 x 10 m at 0.104 m, 24 x 24 out
    model = build_model("fast", geometry=geometry, yaw_axis=True)  # every loss term
    bev, targets = generated_batch(geometry)
    loss_fn = CoopLoss()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    history = []
    for _ in range(30):
        losses = loss_fn(model(bev), targets)
        opt.zero_grad()
        losses["total"].backward()
        opt.step()
        history.append({k: v.item() for k, v in losses.items()})
    for name in (*LOSS_NAMES, "total"):
        first, last = history[0][name], np.mean([h[name] for h in history[-3:]])
        assert last < first, f"{name}: {first:.4f} -> {last:.4f}"
    assert history[-1]["total"] < 0.7 * history[0]["total"]


def test_gradients_reach_every_head() -> None:
    model = build_model("fast", geometry=GEO, yaw_axis=True)
    bev, targets = make_batch()
    CoopLoss()(model(bev), targets)["total"].backward()
    for name, levels in model.det_head.heads.items():
        for level, head in enumerate(levels):
            for pname, p in head.named_parameters():
                assert p.grad is not None and p.grad.abs().sum() > 0, f"{name}[{level}].{pname}"
    for pname, p in model.seg_head.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, f"seg_head.{pname}"
    assert model.backbone.stem[0].weight.grad.abs().sum() > 0


def test_loss_weights_scale_terms() -> None:
    model = build_model("fast", geometry=GEO).eval()
    bev, targets = make_batch()
    with torch.no_grad():
        out = model(bev)
    base = CoopLoss()(out, targets)
    w = CoopLoss(LossWeights(hm_cen=2.0, seg=0.0))(out, targets)
    expected = base["total"] + base["hm_cen"] - base["seg"]
    assert w["total"].item() == pytest.approx(expected.item(), rel=1e-5)


def test_heatmap_class_weights_scale_only_their_channel() -> None:
    torch.manual_seed(0)
    logits = torch.randn(2, 14, 8, 8)
    target = torch.zeros(2, 14, 8, 8)
    target[0, 6, 3, 3] = 1.0  # a cart centre
    target[1, 0, 5, 2] = 1.0  # a person centre
    target[0, 6, 2:5, 2:5] = torch.maximum(target[0, 6, 2:5, 2:5], torch.tensor(0.5))
    n = 2.0  # two centres: the normaliser does not change with the weights
    per_channel = [focal_loss(logits[:, c : c + 1], target[:, c : c + 1]) for c in range(14)]
    # the per-channel losses share the plain loss's terms; only the normaliser differs
    plain_terms = focal_loss(logits, target) * n
    w = torch.ones(14)
    w[6] = 3.0
    weighted = focal_loss(logits, target, class_weights=w)
    cart_terms = per_channel[6] * 1.0  # one centre in the cart channel: its own normaliser 1
    assert weighted.item() == pytest.approx((plain_terms + 2.0 * cart_terms).item() / n, rel=1e-5)
    assert focal_loss(logits, target, class_weights=torch.ones(14)).item() == pytest.approx(
        focal_loss(logits, target).item(), rel=1e-6
    )
    with pytest.raises(ModelError, match=r"class_weights must have shape \(14,\), got \(3,\)"):
        focal_loss(logits, target, class_weights=torch.ones(3))
    # through CoopLoss, by class name in the training config
    from coopmap.train.config import TrainConfig

    cfg = TrainConfig(heatmap_class_weights={"cart": 3.0})
    hm_w = cfg.heatmap_weights()
    assert hm_w is not None and hm_w[6] == 3.0 and sum(hm_w) == 13 + 3.0
    assert TrainConfig().heatmap_weights() is None
    with pytest.raises(ValueError, match=r"unknown class names \['kart'\]"):
        TrainConfig(heatmap_class_weights={"kart": 2.0})
    with pytest.raises(ValueError, match="must be > 0"):
        TrainConfig(heatmap_class_weights={"cart": 0.0})
    model = build_model("fast", geometry=GEO).eval()
    bev, targets = make_batch()
    with torch.no_grad():
        out = model(bev)
    base = CoopLoss()(out, targets)["hm_cen"]
    heavier = CoopLoss(heatmap_class_weights=torch.tensor(hm_w))(out, targets)["hm_cen"]
    assert heavier.item() > base.item()


def test_reference_values() -> None:
    # balanced L1 (alpha 0.5, gamma 1.5, beta 1): 0 at 0, continuous at |x| = beta
    x = torch.tensor([0.0, 0.5, 1.0 - 1e-6, 1.0, 2.0])
    v = balanced_l1_loss(x, torch.zeros(5))
    b = np.exp(3) - 1
    ref_05 = 0.5 / b * (b * 0.5 + 1) * np.log(b * 0.5 + 1) - 0.25
    assert v[0].item() == 0.0 and v[1].item() == pytest.approx(ref_05, rel=1e-5)
    assert v[2].item() == pytest.approx(v[3].item(), abs=1e-4)
    assert v[4].item() == pytest.approx(3.0 + 1.5 / b - 0.5, rel=1e-5)
    # focal: one positive cell with p = 0.5, nothing else: -log(0.5) * 0.25
    logits = torch.full((1, 1, 3, 3), -30.0)
    logits[0, 0, 1, 1] = 0.0
    target = torch.zeros(1, 1, 3, 3)
    target[0, 0, 1, 1] = 1.0
    assert focal_loss(logits, target).item() == pytest.approx(np.log(2) * 0.25, rel=1e-4)
    # Lovasz-softmax: perfect prediction -> 0, all ignored -> 0
    labels = torch.tensor([[[0, 1], [2, 1]]])
    perfect = torch.nn.functional.one_hot(labels, 3).permute(0, 3, 1, 2).float() * 50
    assert lovasz_softmax(perfect, labels).item() == pytest.approx(0.0, abs=1e-6)
    assert lovasz_softmax(perfect, torch.full_like(labels, 255)).item() == 0.0
    assert lovasz_softmax(-perfect, labels).item() > 0.9


def test_axis_model_direction_is_an_l2_whose_optimum_under_ambiguity_is_short() -> None:
    """Two targets that differ only in the front: the L2 direction optimum is the zero
    vector (an undecided front), the axis L1 is exact for both; without an axis output
    the direction is the L1 of the paper and the axis term is 0."""
    _, boxes, seg = synthetic_sample(3)
    person = boxes.params[:1].copy()  # a directed class: no symmetric fold of its yaw
    flipped = person.copy()
    flipped[0, 6] += np.pi
    batch = collate_targets([encode_targets(Boxes([0], p), seg, GEO) for p in (person, flipped)])
    idx = int(batch["indices"][0, 0])
    h, w = batch["hm_cen"].shape[-2:]

    def outputs(direction: torch.Tensor, axis: bool) -> dict[str, torch.Tensor]:
        out = {
            name: torch.zeros(2, c, h, w)
            for name, c in (
                ("hm_cen", 14),
                ("cen_offset", 2),
                ("direction", 2),
                ("z_coor", 1),
                ("dim", 3),
                ("seg", 15),
            )
        }
        out["direction"].view(2, 2, -1)[:, :, idx] = direction
        if axis:
            out["axis"] = torch.zeros(2, 2, h, w)
            out["axis"].view(2, 2, -1)[:, :, idx] = batch["axis"][:, 0]
        return out

    loss = CoopLoss()
    true = batch["direction"][0, 0]
    scales = (-1.0, -0.5, 0.0, 0.5, 1.0)
    l2 = [float(loss(outputs(s * true, axis=True), batch)["direction"]) for s in scales]
    assert int(np.argmin(l2)) == 2  # the zero vector
    assert float(loss(outputs(true, axis=True), batch)["axis"]) == pytest.approx(0.0, abs=1e-6)
    l1 = [float(loss(outputs(s * true, axis=False), batch)["direction"]) for s in scales]
    np.testing.assert_allclose(l1, l1[2], atol=1e-6)  # the L1 is flat between the answers
    assert float(loss(outputs(true, axis=False), batch)["axis"]) == 0.0
    no_axis = {k: v for k, v in batch.items() if k != "axis"}
    with pytest.raises(ModelError, match="no 'axis'"):
        loss(outputs(true, axis=True), no_axis)


def test_lovasz_plus_ce_is_the_sum_of_both() -> None:
    bev, boxes, seg = synthetic_sample(3)
    targets = collate_targets([encode_targets(boxes, seg.astype(np.uint8), GEO)])
    torch.manual_seed(0)
    outputs = build_model("fast", geometry=GEO).eval()(torch.from_numpy(bev[None]))
    parts = {
        name: CoopLoss(seg_loss=name)(outputs, targets)["seg"]
        for name in ("lovasz", "ce", "lovasz+ce")
    }
    assert torch.allclose(parts["lovasz+ce"], parts["lovasz"] + parts["ce"], atol=1e-6)
    with pytest.raises(Exception, match="seg_loss must be"):
        CoopLoss(seg_loss="dice")  # type: ignore[arg-type]


def _one_hot_logits(labels: torch.Tensor, scale: float = 20.0) -> torch.Tensor:
    """(B, h, w) labels -> (B, 15, h, w) logits that predict them with certainty."""
    return torch.nn.functional.one_hot(labels, 15).permute(0, 3, 1, 2).float() * scale


def test_per_image_lovasz_sees_the_spurious_class_the_metric_scores() -> None:
    labels = torch.zeros(2, 8, 8, dtype=torch.long)
    labels[0, 2:4, 2:4] = 3
    labels[1, 5:7, 1:3] = 5
    perfect = _one_hot_logits(labels)
    assert lovasz_softmax_per_image(perfect, labels).item() == pytest.approx(0.0, abs=1e-6)
    # one background cell of image 0 predicted as class 7, absent from both images' labels
    spurious = perfect.clone()
    spurious[0, :, 0, 0] = 0.0
    spurious[0, 7, 0, 0] = 20.0
    # image 0 scores {0, 3, 7}: class 7's hinge is its largest probability (1), class 0's
    # Jaccard loss is 1/60; image 1 is perfect
    per_image = lovasz_softmax_per_image(spurious, labels)
    assert per_image.item() == pytest.approx((1.0 + 1 / 60) / 3 / 2, abs=1e-3)
    assert lovasz_softmax(spurious, labels).item() < 0.01  # the batch-wide loss hardly sees it
    soft = (spurious / 5.0).requires_grad_(True)  # unsaturated, so the gradient is not 0
    lovasz_softmax_per_image(soft, labels).backward()
    assert soft.grad is not None and soft.grad[0, 7, 0, 0] > 0  # descent lowers it
    ignored = torch.full_like(labels, 255)
    empty = lovasz_softmax_per_image(perfect.requires_grad_(True), ignored)
    assert empty.item() == 0.0 and empty.requires_grad


def test_per_image_lovasz_plus_wce_is_the_sum_of_both() -> None:
    bev, boxes, seg = synthetic_sample(4)
    targets = collate_targets([encode_targets(boxes, seg.astype(np.uint8), GEO)])
    torch.manual_seed(0)
    outputs = build_model("fast", geometry=GEO).eval()(torch.from_numpy(bev[None]))
    loss = CoopLoss(seg_loss="lovasz_img+wce").eval()
    wce = CoopLoss(seg_loss="lovasz+wce").eval()
    both = loss(outputs, targets)["seg"]
    lovasz = lovasz_softmax(outputs["seg"], targets["seg"].long())
    expected = lovasz_softmax_per_image(outputs["seg"], targets["seg"].long()) + (
        wce(outputs, targets)["seg"] - lovasz
    )
    assert torch.allclose(both, expected, atol=1e-6)
