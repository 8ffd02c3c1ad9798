"""Average precision of oriented boxes, by the paper's protocol and by the standard one.

Both protocols match per sample and pool over the dataset:

1. Per sample and class, sort the detections by descending score.
2. One-to-one matching by BEV IoU (:func:`coopmap.metrics.iou.rotated_iou`) strictly above
   the threshold; a detection that matches is a true positive, any other (a duplicate
   of an already matched object included) a false positive.
3. Over the dataset, pool every detection of a class, sort by score, and build the
   precision-recall curve from the cumulative true and false positives; recall is over
   every ground truth box of the class.

They differ in the matching rule, the area and the mean:

- ``"paper"``: greedy, each detection takes the still unmatched ground truth with the
  highest IoU; AP is the trapezoidal area under the raw precision-recall curve with the
  point (recall 0, precision 1) prepended, no precision envelope; the mAP averages only
  the classes whose AP is above 0 (as the authors computed it).
- ``"standard"``: the VOC/DOTA devkits' rule, each detection looks only at its
  highest-IoU ground truth (taken already: false positive); VOC 2010+/DOTA all-point
  interpolated AP (area under the monotone precision envelope); the mAP averages every
  class that has ground truth.

A class without ground truth has no AP (NaN; ``None`` in JSON) under both protocols.
mAP over a range of IoU thresholds is the mean of the per-threshold mAPs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from coopmap.boxes import Boxes
from coopmap.classes import CLASS_NAMES, NUM_CLASSES, yaw_symmetric_mask
from coopmap.errors import ConfigError, InputError
from coopmap.geometry import angle_diff
from coopmap.metrics.iou import rotated_iou, yaw_error

__all__ = [
    "IOU_THRESHOLDS",
    "MATCHING",
    "PROTOCOLS",
    "THRESHOLDS_0_1_TO_0_9",
    "THRESHOLDS_0_5_TO_0_95",
    "DetectionAccumulator",
    "DetectionResult",
    "Protocol",
    "ap_paper",
    "ap_standard",
    "average_precision",
    "match_detections",
    "match_greedy",
    "mean_ap",
    "precision_recall",
]

Protocol = Literal["paper", "standard"]
PROTOCOLS: tuple[Protocol, ...] = ("standard", "paper")
MatchRule = Literal["greedy", "voc"]
MATCHING: dict[Protocol, MatchRule] = {"paper": "greedy", "standard": "voc"}
"""Matching rule of each protocol (:func:`match_detections`)."""

THRESHOLDS_0_1_TO_0_9: tuple[float, ...] = tuple(round(0.1 * k, 2) for k in range(1, 10))
"""IoU 0.1:0.1:0.9 (9 thresholds)."""
THRESHOLDS_0_5_TO_0_95: tuple[float, ...] = tuple(round(0.5 + 0.05 * k, 2) for k in range(10))
"""IoU 0.5:0.05:0.95 (10 thresholds)."""
IOU_THRESHOLDS: tuple[float, ...] = tuple(
    sorted(set(THRESHOLDS_0_1_TO_0_9) | set(THRESHOLDS_0_5_TO_0_95))
)
"""Every threshold either range needs (14 values, 0.1 ... 0.95)."""


# --------------------------------------------------------------------------- matching
def match_detections(
    iou: np.ndarray, thresholds: Sequence[float], rule: MatchRule = "greedy"
) -> np.ndarray:
    """One-to-one matching of score-sorted detections to ground truth at several thresholds.

    Args:
        iou: (N, M) IoU of N detections, already sorted by descending score, with M
            ground-truth boxes of the same class.
        thresholds: (T,) a detection matches only a ground truth with IoU strictly above.
        rule: ``"greedy"`` (the paper's: each detection takes the still unmatched ground
            truth with the highest IoU) or ``"voc"`` (VOC/DOTA devkits: each detection
            looks only at its highest-IoU ground truth; if that one is taken, it is a
            false positive).

    Returns:
        (T, N) int64 index of the matched ground truth, -1 for a false positive.
    """
    iou = np.asarray(iou, dtype=np.float64)
    thr = np.asarray(thresholds, dtype=np.float64)
    n, m = iou.shape
    matched = np.full((len(thr), n), -1, dtype=np.int64)
    if m == 0 or n == 0:
        return matched
    if rule not in ("greedy", "voc"):
        raise ConfigError(f"unknown matching rule {rule!r}; expected 'greedy' or 'voc'")
    free = np.ones((len(thr), m), dtype=bool)
    rows = np.arange(len(thr))
    for i in range(n):
        if rule == "greedy":
            cand = np.where(free, iou[i][None, :], -1.0)  # [T, M]
            j = cand.argmax(axis=1)  # [T]
            ok = cand[rows, j] > thr
        else:
            j = np.full(len(thr), int(iou[i].argmax()))
            ok = (iou[i, j] > thr) & free[rows, j]
        matched[ok, i] = j[ok]
        free[rows[ok], j[ok]] = False
    return matched


def match_greedy(iou: np.ndarray, threshold: float) -> np.ndarray:
    """(N,) the paper's greedy matching at one threshold (see :func:`match_detections`)."""
    matched: np.ndarray = match_detections(iou, [threshold], "greedy")[0]
    return matched


# --------------------------------------------------------------------------- AP
def precision_recall(
    scores: np.ndarray, tp: np.ndarray, n_gt: int
) -> tuple[np.ndarray, np.ndarray]:
    """Precision and recall after each detection in descending score order.

    Args:
        scores: (K,) detection confidences (ties keep the given order).
        tp: (K,) bool, True where the detection is a true positive.
        n_gt: number of ground-truth boxes (> 0).

    Returns:
        precision (K,), recall (K,) float64.
    """
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    hits = np.asarray(tp, dtype=bool)[order]
    ctp = np.cumsum(hits)
    cfp = np.cumsum(~hits)
    precision = ctp / np.maximum(ctp + cfp, 1)
    recall = ctp / float(n_gt)
    return precision.astype(np.float64), recall.astype(np.float64)


def ap_paper(precision: np.ndarray, recall: np.ndarray) -> float:
    """The authors' AP: trapezoid under the raw curve with (recall 0, precision 1) prepended."""
    p = np.concatenate([[1.0], precision])
    r = np.concatenate([[0.0], recall])
    return float(np.sum((r[1:] - r[:-1]) * (p[1:] + p[:-1]) / 2.0))


def ap_standard(precision: np.ndarray, recall: np.ndarray) -> float:
    """VOC 2010+ / DOTA all-point interpolated AP: area under the precision envelope."""
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]  # envelope: max precision to the right
    step = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[step + 1] - mrec[step]) * mpre[step + 1]))


def average_precision(scores: np.ndarray, tp: np.ndarray, n_gt: int, protocol: Protocol) -> float:
    """AP of one class from pooled detections; NaN when the class has no ground truth."""
    if n_gt <= 0:
        return float("nan")
    if len(scores) == 0:
        return 0.0
    precision, recall = precision_recall(scores, tp, n_gt)
    if protocol == "paper":
        return ap_paper(precision, recall)
    if protocol == "standard":
        return ap_standard(precision, recall)
    raise ConfigError(f"unknown AP protocol {protocol!r}; expected 'paper' or 'standard'")


def mean_ap(ap: np.ndarray, protocol: Protocol) -> float:
    """mAP over classes of one threshold: (C,) AP with NaN for classes without ground truth.

    ``"paper"`` averages the classes with AP > 0, ``"standard"`` every class with ground
    truth. Returns 0.0 when no class qualifies.
    """
    ap = np.asarray(ap, dtype=np.float64)
    keep = ap > 0 if protocol == "paper" else np.isfinite(ap)
    return float(ap[keep].mean()) if keep.any() else 0.0


_SYMMETRIC = yaw_symmetric_mask()


# --------------------------------------------------------------------------- results
@dataclass
class DetectionResult:
    """AP per protocol, threshold and class, with the counts behind them.

    Attributes:
        thresholds: (T,) IoU thresholds, ascending.
        ap: protocol -> (T, 14) float64 AP, NaN for classes without ground truth.
        n_gt: (14,) int64 ground-truth boxes per class.
        n_pred: (14,) int64 detections per class.
        n_tp: protocol -> (T, 14) int64 true positives per threshold and class.
        centre_error: (14,) mean centre distance of the paper-protocol matches at IoU 0.5,
            m (NaN if none).
        yaw_error: (14,) mean heading error of those matches, rad (modulo pi for the
            ``yaw_symmetric`` classes).
        axis_error: (14,) mean error of those matches' axis (yaw modulo pi), rad.
        direction_right: (14,) fraction of those matches whose heading is within pi/2 of
            the truth (NaN for the ``yaw_symmetric`` classes and where none).
        direction_conf: ``{"right": c, "wrong": c}`` mean ``Boxes.yaw_conf`` of the
            directed classes' matches with the right and the wrong direction (NaN where
            none): a calibrated direction confidence is higher for the right ones.
    """

    thresholds: tuple[float, ...]
    ap: dict[Protocol, np.ndarray]
    n_gt: np.ndarray
    n_pred: np.ndarray
    n_tp: dict[Protocol, np.ndarray]
    centre_error: np.ndarray
    yaw_error: np.ndarray
    axis_error: np.ndarray = field(default_factory=lambda: np.full(NUM_CLASSES, np.nan))
    direction_right: np.ndarray = field(default_factory=lambda: np.full(NUM_CLASSES, np.nan))
    direction_conf: dict[str, float] = field(
        default_factory=lambda: {"right": math.nan, "wrong": math.nan}
    )

    def _rows(self, thresholds: Sequence[float]) -> np.ndarray:
        idx = []
        for t in thresholds:
            hits = np.flatnonzero(np.isclose(self.thresholds, t))
            if len(hits) == 0:
                raise InputError(
                    f"IoU threshold {t} was not evaluated; have {list(self.thresholds)}"
                )
            idx.append(int(hits[0]))
        return np.asarray(idx)

    def ap_at(self, threshold: float, protocol: Protocol) -> np.ndarray:
        """(14,) AP per class at one IoU threshold."""
        ap: np.ndarray = self.ap[protocol][self._rows([threshold])[0]]
        return ap

    def map(self, protocol: Protocol, thresholds: Sequence[float] = (0.5,)) -> float:
        """mAP of ``protocol`` averaged over ``thresholds`` (each one's class mean first)."""
        rows = self._rows(thresholds)
        return float(np.mean([mean_ap(self.ap[protocol][r], protocol) for r in rows]))

    def summary(self, protocol: Protocol) -> dict[str, float]:
        """``{"map@0.5", "map@0.1:0.9", "map@0.5:0.95"}`` of one protocol."""
        return {
            "map@0.5": self.map(protocol, (0.5,)),
            "map@0.1:0.9": self.map(protocol, THRESHOLDS_0_1_TO_0_9),
            "map@0.5:0.95": self.map(protocol, THRESHOLDS_0_5_TO_0_95),
        }

    def to_dict(self) -> dict[str, object]:
        """JSON-ready APs, every value a fraction in [0, 1] or None (no ground truth).

        Per protocol: ``ap@0.5`` per class, ``map@0.5``, ``map@0.1:0.9``,
        ``map@0.5:0.95``, and ``ap`` per class at every threshold ("0.10" ... "0.95").
        """
        out: dict[str, object] = {}
        for protocol in PROTOCOLS:
            entry: dict[str, object] = {"ap@0.5": _per_class(self.ap_at(0.5, protocol))}
            entry.update(self.summary(protocol))
            entry["ap"] = {
                f"{t:.2f}": _per_class(self.ap[protocol][k]) for k, t in enumerate(self.thresholds)
            }
            out[protocol] = entry
        return out

    def counts_dict(self) -> dict[str, object]:
        """JSON-ready thresholds, box counts per class and the errors of the matches at 0.5."""
        k05 = self._rows([0.5])[0]
        return {
            "thresholds": list(self.thresholds),
            "counts": {
                name: {
                    "gt": int(self.n_gt[c]),
                    "pred": int(self.n_pred[c]),
                    "tp@0.5": int(self.n_tp["paper"][k05, c]),
                    "tp@0.5_standard": int(self.n_tp["standard"][k05, c]),
                }
                for c, name in enumerate(CLASS_NAMES)
            },
            "errors@0.5": {
                name: {
                    "centre_m": _num(self.centre_error[c]),
                    "yaw_rad": _num(self.yaw_error[c]),
                    "axis_rad": _num(self.axis_error[c]),
                    "direction_right": _num(self.direction_right[c]),
                }
                for c, name in enumerate(CLASS_NAMES)
            },
            "direction_conf@0.5": {k: _num(v) for k, v in self.direction_conf.items()},
        }


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _per_class(values: np.ndarray) -> dict[str, float | None]:
    return {name: _num(values[c]) for c, name in enumerate(CLASS_NAMES)}


# --------------------------------------------------------------------------- accumulator
def _per_class_lists() -> list[list]:  # type: ignore[type-arg]
    return [[] for _ in range(NUM_CLASSES)]


@dataclass
class DetectionAccumulator:
    """Matches detections to ground truth sample by sample and pools them per class.

    Call :meth:`add` once per sample, then :meth:`result`. Boxes are compared in their
    own frame; predictions and ground truth of a sample must share it.
    """

    thresholds: tuple[float, ...] = IOU_THRESHOLDS
    _scores: list[list[np.ndarray]] = field(default_factory=_per_class_lists)
    _hits: dict[Protocol, list[list[np.ndarray]]] = field(
        default_factory=lambda: {proto: _per_class_lists() for proto in PROTOCOLS}
    )
    _n_gt: np.ndarray = field(default_factory=lambda: np.zeros(NUM_CLASSES, np.int64))
    _centre: list[list[float]] = field(default_factory=_per_class_lists)
    _yaw: list[list[float]] = field(default_factory=_per_class_lists)
    _axis: list[list[float]] = field(default_factory=_per_class_lists)
    _right: list[list[bool]] = field(default_factory=_per_class_lists)
    _conf: dict[bool, list[float]] = field(default_factory=lambda: {True: [], False: []})

    def __post_init__(self) -> None:
        self.thresholds = tuple(sorted(float(t) for t in self.thresholds))
        if not any(np.isclose(self.thresholds, 0.5)):
            self.thresholds = tuple(sorted((*self.thresholds, 0.5)))
        self._k05 = int(np.flatnonzero(np.isclose(self.thresholds, 0.5))[0])

    def add(self, pred: Boxes, gt: Boxes) -> None:
        """Match one sample's detections ``pred`` against its ground truth ``gt``."""
        if pred.frame != gt.frame:
            raise InputError(
                f"detections are in frame {pred.frame!r}, ground truth in {gt.frame!r}"
            )
        for c in np.union1d(pred.cls, gt.cls):
            c = int(c)
            p, g = pred[pred.cls == c], gt[gt.cls == c]
            self._n_gt[c] += len(g)
            if len(p) == 0:
                continue
            p = p[np.argsort(-p.score.astype(np.float64), kind="stable")]
            iou = rotated_iou(p, g)
            for proto in PROTOCOLS:
                match = match_detections(iou, self.thresholds, MATCHING[proto])  # [T, N]
                self._hits[proto][c].append(match >= 0)
                if proto == "paper":  # centre and heading errors of the greedy matches
                    m05 = match[self._k05]
                    i, j = np.flatnonzero(m05 >= 0), m05[m05 >= 0]
                    self._centre[c].extend(np.hypot(*(p.xy[i] - g.xy[j]).T).tolist())
                    self._yaw[c].extend(yaw_error(p.yaw[i], g.yaw[j], np.full(len(i), c)).tolist())
                    self._axis[c].extend(angle_diff(p.yaw[i], g.yaw[j], period=math.pi).tolist())
                    if not _SYMMETRIC[c]:
                        right = np.abs(angle_diff(p.yaw[i], g.yaw[j])) < math.pi / 2
                        self._right[c].extend(right.tolist())
                        for ok, conf in zip(right.tolist(), p.yaw_conf[i].tolist(), strict=True):
                            self._conf[ok].append(conf)
            self._scores[c].append(p.score.astype(np.float64))

    def result(self) -> DetectionResult:
        """AP of every class, threshold and protocol over everything added so far."""
        n_t = len(self.thresholds)
        ap = {proto: np.full((n_t, NUM_CLASSES), np.nan) for proto in PROTOCOLS}
        n_tp = {proto: np.zeros((n_t, NUM_CLASSES), np.int64) for proto in PROTOCOLS}
        n_pred = np.zeros(NUM_CLASSES, np.int64)
        for c in range(NUM_CLASSES):
            scores = np.concatenate(self._scores[c]) if self._scores[c] else np.zeros(0)
            n_pred[c] = len(scores)
            for proto in PROTOCOLS:
                parts = self._hits[proto][c]
                hits = np.concatenate(parts, axis=1) if parts else np.zeros((n_t, 0), bool)
                n_tp[proto][:, c] = hits.sum(axis=1)
                for k in range(n_t):
                    ap[proto][k, c] = average_precision(scores, hits[k], int(self._n_gt[c]), proto)
        centre = np.array([np.mean(v) if v else np.nan for v in self._centre])
        yaw = np.array([np.mean(v) if v else np.nan for v in self._yaw])
        axis = np.array([np.mean(v) if v else np.nan for v in self._axis])
        right = np.array([np.mean(v) if v else np.nan for v in self._right])
        conf = {
            "right" if ok else "wrong": float(np.mean(v)) if v else math.nan
            for ok, v in self._conf.items()
        }
        return DetectionResult(
            self.thresholds, ap, self._n_gt.copy(), n_pred, n_tp, centre, yaw, axis, right, conf
        )
