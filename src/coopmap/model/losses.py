"""The multi-task loss (DESIGN.md §2): focal, L1, balanced L1 and Lovasz-softmax.

Box regressions are read from the output maps at the object centres
(``targets["indices"]``) and averaged over the real objects (``obj_mask``) and
channels, so a scene without objects gives exactly zero box losses.
"""

from __future__ import annotations

import math
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from coopmap.errors import ModelError
from coopmap.model.config import LossWeights
from coopmap.model.targets import IGNORE_INDEX

__all__ = [
    "LOSS_NAMES",
    "SEG_LOSSES",
    "ClassBalance",
    "CoopLoss",
    "balanced_l1_loss",
    "focal_loss",
    "gather_at",
    "lovasz_softmax",
    "lovasz_softmax_per_image",
]

LOSS_NAMES: tuple[str, ...] = ("hm_cen", "cen_offset", "direction", "z_coor", "dim", "seg", "axis")


def focal_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    alpha: float = 2.0,
    beta: float = 4.0,
    class_weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss on the sigmoid of ``logits``.

    Args:
        logits: (B, C, h, w) heatmap logits.
        target: (B, C, h, w) Gaussian heatmap in [0, 1], exactly 1 at object centres.
        class_weights: optional (C,) weight of each channel's terms (None: all 1); the
            normaliser stays the plain number of centres.

    Returns:
        Scalar: -(sum of positive + negative terms) / max(1, number of centres).
    """
    log_p = F.logsigmoid(logits)
    log_1mp = F.logsigmoid(-logits)
    p = log_p.exp()
    pos = target.eq(1).float()
    pos_term = log_p * (1 - p).pow(alpha) * pos
    neg_term = log_1mp * p.pow(alpha) * (1 - target).pow(beta) * (1 - pos)
    num_pos = pos.sum().clamp(min=1.0)
    terms = pos_term + neg_term
    if class_weights is not None:
        if class_weights.shape != (logits.shape[1],):
            raise ModelError(
                f"focal_loss: class_weights must have shape ({logits.shape[1]},), "
                f"got {tuple(class_weights.shape)}"
            )
        terms = terms * class_weights.to(terms.device, terms.dtype).view(1, -1, 1, 1)
    return -terms.sum() / num_pos


def balanced_l1_loss(
    pred: torch.Tensor,
    target: torch.Tensor,
    alpha: float = 0.5,
    gamma: float = 1.5,
    beta: float = 1.0,
) -> torch.Tensor:
    """Element-wise balanced L1 loss (Libra R-CNN) of ``pred - target``, same shape."""
    diff = (pred - target).abs()
    b = math.exp(gamma / alpha) - 1
    return torch.where(
        diff < beta,
        alpha / b * (b * diff + 1) * torch.log(b * diff / beta + 1) - alpha * diff,
        gamma * diff + gamma / b - alpha * beta,
    )


def gather_at(feature: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
    """(B, C, h, w) map, (B, K) flat cell indices -> (B, K, C) values at those cells."""
    b, c = feature.shape[:2]
    flat = feature.reshape(b, c, -1)
    return flat.gather(2, indices.unsqueeze(1).expand(b, c, indices.shape[1])).permute(0, 2, 1)


def _lovasz_grad(gt_sorted: torch.Tensor) -> torch.Tensor:
    """Gradient of the Lovasz extension of the Jaccard loss w.r.t. sorted errors."""
    gts = gt_sorted.sum()
    intersection = gts - gt_sorted.cumsum(0)
    union = gts + (1 - gt_sorted).cumsum(0)
    jaccard = 1.0 - intersection / union
    if gt_sorted.numel() > 1:
        jaccard[1:] = jaccard[1:] - jaccard[:-1]
    return jaccard


def lovasz_softmax(
    logits: torch.Tensor, labels: torch.Tensor, ignore: int = IGNORE_INDEX
) -> torch.Tensor:
    """Lovasz-softmax loss (Berman et al. 2018) over the classes present in the batch.

    Args:
        logits: (B, C, h, w) class logits. labels: (B, h, w) int64, ``ignore`` skipped.

    Returns:
        Scalar; 0 (with a graph) when every label is ``ignore``.
    """
    c = logits.shape[1]
    probs = torch.softmax(logits, dim=1).permute(0, 2, 3, 1).reshape(-1, c)
    labels = labels.reshape(-1)
    keep = labels != ignore
    probs, labels = probs[keep], labels[keep]
    if labels.numel() == 0:
        return logits.sum() * 0.0
    return _lovasz_mean(probs, labels, torch.unique(labels))


def _lovasz_mean(probs: torch.Tensor, labels: torch.Tensor, classes: torch.Tensor) -> torch.Tensor:
    """Mean over ``classes`` of the Lovasz hinge of (P, C) probabilities against (P,) labels."""
    losses = []
    for cls in classes:
        fg = (labels == cls).to(probs.dtype)
        errors = (fg - probs[:, cls]).abs()
        errors_sorted, perm = torch.sort(errors, descending=True)
        losses.append(torch.dot(errors_sorted, _lovasz_grad(fg[perm])))
    return torch.stack(losses).mean()


def lovasz_softmax_per_image(
    logits: torch.Tensor, labels: torch.Tensor, ignore: int = IGNORE_INDEX
) -> torch.Tensor:
    """Lovasz-softmax per image over the classes the paper's per-sample IoU scores there.

    The evaluation (DESIGN.md, Metrics) averages a class's IoU over the samples in which
    it is in the ground truth *or* the prediction, so a few pixels of a class absent from
    a scan cost that class a 0 for the scan. Per image, this loss takes every class in the
    labels or in the argmax prediction; for a predicted class absent from the labels the
    Lovasz hinge is the largest probability of that class in the image (the worst spurious
    pixel). The loss is the mean over images of the mean over those classes.

    Args:
        logits: (B, C, h, w) class logits. labels: (B, h, w) int64, ``ignore`` skipped.

    Returns:
        Scalar; 0 (with a graph) when every label is ``ignore``.
    """
    c = logits.shape[1]
    probs_all = torch.softmax(logits, dim=1)
    pred_all = logits.detach().argmax(dim=1)
    losses = []
    for i in range(logits.shape[0]):
        lab = labels[i].reshape(-1)
        keep = lab != ignore
        if not keep.any():
            continue
        probs = probs_all[i].reshape(c, -1).T[keep]  # [P, C]
        lab = lab[keep]
        classes = torch.unique(torch.cat([lab, pred_all[i].reshape(-1)[keep]]))
        losses.append(_lovasz_mean(probs, lab, classes))
    if not losses:
        return logits.sum() * 0.0
    return torch.stack(losses).mean()


SEG_LOSSES = ("lovasz", "ce", "lovasz+ce", "lovasz+wce", "lovasz_img+wce")
"""Segmentation losses: the paper's Lovasz-softmax, cross-entropy, their sum, Lovasz
plus class-balanced cross-entropy (:class:`ClassBalance`), and the per-image Lovasz over
the metric's classes (:func:`lovasz_softmax_per_image`) plus the balanced cross-entropy."""


class ClassBalance(nn.Module):
    """Per-class cross-entropy weights from the running pixel frequencies of the targets.

    Median-frequency balancing (Eigen & Fergus): ``w_c = (median_f / f_c) ** power``,
    clipped to ``[w_min, w_max]``; ``f_c`` is an exponential moving average (``momentum``)
    of class ``c``'s share of the labelled pixels, updated in training mode only. Classes
    never seen yet get ``w_max``. The estimate is a buffer, so it is saved with the loss.
    """

    freq: torch.Tensor  # (C,) float64 running class shares (a buffer)
    seen: torch.Tensor  # () int64 number of updates (a buffer)

    def __init__(
        self,
        num_classes: int,
        power: float = 0.5,
        momentum: float = 0.02,
        w_min: float = 0.1,
        w_max: float = 10.0,
    ) -> None:
        super().__init__()
        self.power, self.momentum, self.w_min, self.w_max = power, momentum, w_min, w_max
        self.register_buffer("freq", torch.zeros(num_classes, dtype=torch.float64))
        self.register_buffer("seen", torch.zeros((), dtype=torch.int64))

    @torch.no_grad()
    def update(self, labels: torch.Tensor, ignore: int = IGNORE_INDEX) -> None:
        """Fold the class shares of ``labels`` (B, h, w) int64 into the running estimate."""
        lab = labels[labels != ignore]
        if lab.numel() == 0:
            return
        share = torch.bincount(lab, minlength=self.freq.numel())[: self.freq.numel()]
        share = share.to(torch.float64) / lab.numel()
        m = 1.0 if int(self.seen) == 0 else self.momentum
        self.freq.mul_(1.0 - m).add_(m * share)
        self.seen.add_(1)

    def weights(self) -> torch.Tensor:
        """(C,) float32 class weights (all 1 before the first update)."""
        if int(self.seen) == 0:
            return torch.ones(self.freq.numel())
        f = self.freq
        present = f > 0
        med = f[present].median() if present.any() else torch.tensor(1.0, dtype=f.dtype)
        w = torch.full_like(f, self.w_max)
        w[present] = (med / f[present]) ** self.power
        return w.clamp(self.w_min, self.w_max).float()


class CoopLoss(nn.Module):
    """Weighted sum of the task losses.

    ``forward(outputs, targets)`` takes the model's output dict and a batch from
    :func:`~coopmap.model.targets.collate_targets` and returns a dict of scalar tensors
    ``hm_cen, cen_offset, direction, z_coor, dim, seg, axis, total`` (total = weighted
    sum). ``seg_loss`` is one of :data:`SEG_LOSSES`.

    When the outputs carry ``axis`` (a ``yaw_axis`` model), ``axis`` is an L1 on
    (sin 2 yaw, cos 2 yaw) and ``direction`` an L2 on (sin, cos): under a front / back
    ambiguity of probability p the L2's optimum is the true direction scaled by 2p - 1,
    so its projection onto the axis is a calibrated margin, where an L1's optimum is any
    point between the two answers (a confident guess). Without ``axis`` (the paper's
    network): ``direction`` is an L1 and ``axis`` is 0.

    ``heatmap_class_weights`` (C,) scales each class's heatmap focal terms (a class the
    detector finds too rarely weighs more); None: all 1.
    """

    def __init__(
        self,
        weights: LossWeights | None = None,
        seg_loss: Literal["lovasz", "ce", "lovasz+ce", "lovasz+wce", "lovasz_img+wce"] = "lovasz",
        num_seg_classes: int = 15,
        heatmap_class_weights: torch.Tensor | None = None,
    ) -> None:
        super().__init__()
        if seg_loss not in SEG_LOSSES:
            raise ModelError(f"seg_loss must be one of {SEG_LOSSES}, got {seg_loss!r}")
        self.weights = weights if weights is not None else LossWeights()
        self.seg_loss = seg_loss
        self.balance = ClassBalance(num_seg_classes)
        self.hm_weights: torch.Tensor | None
        self.register_buffer(
            "hm_weights",
            None
            if heatmap_class_weights is None
            else torch.as_tensor(heatmap_class_weights, dtype=torch.float32),
            persistent=False,
        )

    def forward(
        self, outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor]
    ) -> dict[str, torch.Tensor]:
        mask = targets["obj_mask"].to(outputs["hm_cen"].dtype)  # [B, K]
        indices = targets["indices"].long()
        losses = {
            "hm_cen": focal_loss(
                outputs["hm_cen"], targets["hm_cen"], class_weights=self.hm_weights
            )
        }
        has_axis = "axis" in outputs
        if has_axis and "axis" not in targets:
            raise ModelError("the model has an axis output but the targets carry no 'axis'")
        for name in ("cen_offset", "direction", "z_coor", "dim", "axis"):
            if name == "axis" and not has_axis:
                losses[name] = outputs["hm_cen"].sum() * 0.0
                continue
            pred = gather_at(outputs[name], indices)  # [B, K, C]
            target = targets[name].to(pred.dtype)
            if name == "direction" and has_axis:
                per_elem = F.mse_loss(pred, target, reduction="none")
            elif name in ("cen_offset", "direction", "axis"):
                per_elem = F.l1_loss(pred, target, reduction="none")
            else:
                per_elem = balanced_l1_loss(pred, target)
            denom = mask.sum() * pred.shape[-1] + 1e-4
            losses[name] = (per_elem * mask.unsqueeze(-1)).sum() / denom
        seg_labels = targets["seg"].long()
        seg = outputs["seg"].sum() * 0.0
        if self.seg_loss.startswith("lovasz_img"):
            seg = seg + lovasz_softmax_per_image(outputs["seg"], seg_labels)
        elif "lovasz" in self.seg_loss:
            seg = seg + lovasz_softmax(outputs["seg"], seg_labels)
        if "ce" in self.seg_loss and (seg_labels != IGNORE_INDEX).any():
            # dense per-pixel gradients: Lovasz alone learns the empty background slowly
            class_w = None
            if self.seg_loss.endswith("wce"):  # rare, thin classes weigh more
                if self.training:
                    self.balance.update(seg_labels)
                class_w = self.balance.weights().to(outputs["seg"].device, outputs["seg"].dtype)
            seg = seg + F.cross_entropy(
                outputs["seg"], seg_labels, weight=class_w, ignore_index=IGNORE_INDEX
            )
        losses["seg"] = seg
        w = self.weights
        zero = torch.zeros((), device=seg.device, dtype=seg.dtype)  # (0 + x is exact)
        losses["total"] = sum((getattr(w, name) * losses[name] for name in LOSS_NAMES), zero)
        return losses
