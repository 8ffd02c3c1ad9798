"""Scores of a fused map and instance table against ground truth (paper Section 3).

* :func:`map_scores`: per-pixel precision, recall and IoU per class of a semantic map
  (segmentation values, 0 = none), skipping a class absent from both prediction and
  ground truth, averaged over samples.
* :class:`LocalizationAccumulator` / :func:`localization_errors`: mean absolute x, y
  and yaw errors of the instances matched to the ground-truth objects (yaw modulo pi for
  yaw-symmetric classes; the detection robots' class left out, as the paper did).
* :func:`tracking_metrics`: CLEAR-MOT and identity metrics with motmetrics.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES, NUM_CLASSES, yaw_symmetric_mask
from coopmap.errors import MappingError
from coopmap.geometry import angle_diff
from coopmap.mapping.instances import Instance, instances_to_boxes

__all__ = [
    "LocalizationAccumulator",
    "localization_errors",
    "map_scores",
    "match_same_class",
    "tracking_frame",
    "tracking_metrics",
]

ROBOT_CLASS = 9  # rbkairos: the detection robots, left out of the paper's Table 3


def map_scores(
    pred: np.ndarray,
    gt: np.ndarray,
    classes: Sequence[int] | None = None,
    exclude_classes: Sequence[int] = (ROBOT_CLASS,),
) -> dict[str, Any]:
    """Per-pixel precision / recall / IoU per class.

    Args:
        pred, gt: (rows, cols) or (T, rows, cols) integer segmentation values (0 none,
            class id + 1) on the same grid; with T samples, scores are computed per
            sample and averaged over the samples in which the class occurs.
        classes: class ids to score (default all but ``exclude_classes``).
        exclude_classes: ids left out when ``classes`` is None.

    Returns:
        ``{"per_class": {name: {"precision", "recall", "iou", "samples"}},
        "mean_precision", "mean_recall", "mean_iou", "classes": [names]}``; a class
        absent from every sample of both maps is not listed; means are over listed
        classes (0.0 when none).
    """
    p, g = np.asarray(pred), np.asarray(gt)
    if p.shape != g.shape:
        raise MappingError(f"map_scores: pred shape {p.shape} != gt shape {g.shape}")
    if p.ndim == 2:
        p, g = p[None], g[None]
    if p.ndim != 3:
        raise MappingError(
            f"map_scores: maps must be (rows, cols) or (T, rows, cols), got {p.shape}"
        )
    ids = (
        [c for c in range(NUM_CLASSES) if c not in exclude_classes]
        if classes is None
        else list(classes)
    )
    sums: dict[int, np.ndarray] = defaultdict(lambda: np.zeros(3))
    count: dict[int, int] = defaultdict(int)
    for ps, gs in zip(p, g, strict=True):
        # confusion counts per value with one bincount: index = gt * K + pred
        k = NUM_CLASSES + 1
        conf = np.bincount(
            gs.astype(np.int64).ravel() * k + ps.astype(np.int64).ravel(), minlength=k * k
        )
        conf = conf[: k * k].reshape(k, k)
        for c in ids:
            v = c + 1
            tp = conf[v, v]
            fp = conf[:, v].sum() - tp
            fn = conf[v, :].sum() - tp
            if tp + fp + fn == 0:
                continue
            prec = tp / (tp + fp) if tp + fp else 0.0
            rec = tp / (tp + fn) if tp + fn else 0.0
            sums[c] += (prec, rec, tp / (tp + fp + fn))
            count[c] += 1
    per_class = {
        CLASS_NAMES[c]: {
            "precision": float(sums[c][0] / count[c]),
            "recall": float(sums[c][1] / count[c]),
            "iou": float(sums[c][2] / count[c]),
            "samples": int(count[c]),
        }
        for c in ids
        if count[c]
    }

    def mean(key: str) -> float:
        vals = [v[key] for v in per_class.values()]
        return float(np.mean(vals)) if vals else 0.0

    return {
        "per_class": per_class,
        "mean_precision": mean("precision"),
        "mean_recall": mean("recall"),
        "mean_iou": mean("iou"),
        "classes": list(per_class),
    }


def _as_boxes(objs: Sequence[Instance] | Boxes) -> Boxes:
    return objs if isinstance(objs, Boxes) else instances_to_boxes(list(objs))


def match_same_class(pred: Boxes, gt: Boxes, max_dist: float) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching of ``gt`` to ``pred`` of the same class within ``max_dist`` m
    (centre distance, same frame). Returns (K,) int64 rows of ``gt`` and of ``pred``."""
    if not len(pred) or not len(gt):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    d = np.hypot(gt.x[:, None] - pred.x[None], gt.y[:, None] - pred.y[None])
    ok = (gt.cls[:, None] == pred.cls[None]) & (d <= max_dist)
    cost = np.where(ok, d, 1e9)
    r, c = linear_sum_assignment(cost)
    keep = ok[r, c]
    return r[keep], c[keep]


class LocalizationAccumulator:
    """Mean absolute localisation errors over many snapshots (the paper's Table 3).

    Each :meth:`update` matches the instances to the ground-truth objects of the same
    class (Hungarian, within ``max_dist`` m) and records |dx|, |dy| and the yaw error
    (modulo pi where ``symmetric[cls]``). Instances in state "lost" (held at their last
    sighting for re-identification) are left out unless ``include_lost``.
    """

    def __init__(
        self,
        symmetric: np.ndarray | None = None,
        exclude_classes: Sequence[int] = (ROBOT_CLASS,),
        max_dist: float = 1.0,
        include_lost: bool = False,
    ) -> None:
        self.symmetric = yaw_symmetric_mask() if symmetric is None else np.asarray(symmetric, bool)
        self.exclude = tuple(exclude_classes)
        self.max_dist = max_dist
        self.include_lost = include_lost
        self._err: dict[int, list[np.ndarray]] = defaultdict(list)
        self.matched = 0
        self.missed = 0

    def update(self, instances: Sequence[Instance] | Boxes, gt_objects: Boxes) -> None:
        """Record one snapshot: ``instances`` and ``gt_objects`` in the map frame."""
        if not isinstance(instances, Boxes) and not self.include_lost:
            instances = [i for i in instances if i.state != "lost"]
        pred, gt = _as_boxes(instances), gt_objects
        pred = pred[~np.isin(pred.cls, self.exclude)]
        gt = gt[~np.isin(gt.cls, self.exclude)]
        r, c = match_same_class(pred, gt, self.max_dist)
        self.matched += len(r)
        self.missed += len(gt) - len(r)
        if not len(r):
            return
        cls = gt.cls[r]
        period = np.where(self.symmetric[cls], np.pi, 2 * np.pi)
        err = np.stack(
            [
                np.abs(pred.x[c] - gt.x[r]),
                np.abs(pred.y[c] - gt.y[r]),
                angle_diff(pred.yaw[c], gt.yaw[r], period),  # type: ignore[arg-type]
            ],
            axis=1,
        )
        for k in np.unique(cls).tolist():
            self._err[k].append(err[cls == k])

    def summary(self) -> dict[str, Any]:
        """``{"x_err", "y_err", "yaw_err"}`` pooled over all matched samples (the
        paper's Total), ``"class_mean"`` (the mean of the per-class means),
        ``"per_class": {name: {"x_err", "y_err", "yaw_err", "samples"}}``, ``"matched"``,
        ``"missed"``; errors in m and rad, NaN-free (0.0 with no match)."""
        per_class = {}
        pooled: list[np.ndarray] = []
        for k in sorted(self._err):
            e = np.concatenate(self._err[k])
            pooled.append(e)
            m = e.mean(axis=0)
            per_class[CLASS_NAMES[k]] = {
                "x_err": float(m[0]),
                "y_err": float(m[1]),
                "yaw_err": float(m[2]),
                "samples": len(e),
            }
        allm = np.concatenate(pooled).mean(axis=0) if pooled else np.zeros(3)
        cm = (
            np.mean([[v["x_err"], v["y_err"], v["yaw_err"]] for v in per_class.values()], axis=0)
            if per_class
            else np.zeros(3)
        )
        return {
            "x_err": float(allm[0]),
            "y_err": float(allm[1]),
            "yaw_err": float(allm[2]),
            "class_mean": {"x_err": float(cm[0]), "y_err": float(cm[1]), "yaw_err": float(cm[2])},
            "per_class": per_class,
            "matched": self.matched,
            "missed": self.missed,
        }


def localization_errors(
    instances: Sequence[Instance] | Boxes,
    gt_objects: Boxes,
    symmetric: np.ndarray | None = None,
    exclude_classes: Sequence[int] = (ROBOT_CLASS,),
    max_dist: float = 1.0,
    include_lost: bool = False,
) -> dict[str, Any]:
    """Localisation errors of one snapshot; see :class:`LocalizationAccumulator`."""
    acc = LocalizationAccumulator(symmetric, exclude_classes, max_dist, include_lost)
    acc.update(instances, gt_objects)
    return acc.summary()


TrackingFrame = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(gt_ids (G,), gt_xy (G, 2), pred_ids (K,), pred_xy (K, 2)) of one time step, m."""


def tracking_frame(
    gt_objects: Boxes,
    instances: Sequence[Instance] | Boxes,
    exclude_classes: Sequence[int] = (ROBOT_CLASS,),
    include_lost: bool = False,
) -> TrackingFrame:
    """One :data:`TrackingFrame` from ground-truth boxes (``ids`` set) and instances.

    Instances in state "lost" (kept for re-identification, position unknown) are left
    out unless ``include_lost``.
    """
    if not isinstance(instances, Boxes) and not include_lost:
        instances = [i for i in instances if i.state != "lost"]
    pred, gt = _as_boxes(instances), gt_objects
    pred = pred[~np.isin(pred.cls, exclude_classes)]
    gt = gt[~np.isin(gt.cls, exclude_classes)]
    return gt.ids.copy(), gt.xy.copy(), pred.ids.copy(), pred.xy.copy()


def tracking_metrics(frames: Iterable[TrackingFrame], max_dist: float = 1.0) -> dict[str, Any]:
    """CLEAR-MOT / identity metrics of a run (motmetrics' MOTAccumulator).

    Args:
        frames: per time step (gt_ids, gt_xy, pred_ids, pred_xy), map frame, m.
        max_dist: a pair farther apart than this (m) cannot match.

    Returns:
        ``{"id_switches", "mota", "motp" (m), "idf1", "idp", "idr", "precision",
        "recall", "frames", "matches", "misses", "false_positives", "objects",
        "mostly_tracked", "fragmentations"}``.
    """
    import motmetrics as mm

    acc = mm.MOTAccumulator(auto_id=True)
    n = 0
    for gt_ids, gt_xy, pred_ids, pred_xy in frames:
        g = np.asarray(gt_xy, np.float64).reshape(-1, 2)
        p = np.asarray(pred_xy, np.float64).reshape(-1, 2)
        d = np.hypot(g[:, None, 0] - p[None, :, 0], g[:, None, 1] - p[None, :, 1])
        d[d > max_dist] = np.nan
        acc.update(np.asarray(gt_ids).tolist(), np.asarray(pred_ids).tolist(), d)
        n += 1
    if n == 0:
        raise MappingError("tracking_metrics needs at least one frame")
    names = {
        "num_switches": "id_switches",
        "mota": "mota",
        "motp": "motp",
        "idf1": "idf1",
        "idp": "idp",
        "idr": "idr",
        "precision": "precision",
        "recall": "recall",
        "num_frames": "frames",
        "num_matches": "matches",
        "num_misses": "misses",
        "num_false_positives": "false_positives",
        "num_unique_objects": "objects",
        "mostly_tracked": "mostly_tracked",
        "num_fragmentations": "fragmentations",
    }
    summary = mm.metrics.create().compute(acc, metrics=list(names), name="run")
    out: dict[str, float | int] = {}
    for key, name in names.items():
        v = summary[key].iloc[0]
        v = float(v) if v == v else 0.0  # NaN (e.g. no gt at all) -> 0
        out[name] = int(v) if key.startswith("num_") or key == "mostly_tracked" else v
    return out
