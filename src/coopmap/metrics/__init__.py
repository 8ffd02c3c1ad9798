"""Evaluation metrics: exact rotated BEV IoU, AP / mAP by the paper's and the standard
protocol, and per-pixel segmentation scores.

The functions take plain arrays and :class:`coopmap.boxes.Boxes`, so the dataset
evaluation (:mod:`coopmap.evaluate`) and the map-builder evaluation share them.
"""

from coopmap.metrics.detection import (
    IOU_THRESHOLDS,
    MATCHING,
    PROTOCOLS,
    THRESHOLDS_0_1_TO_0_9,
    THRESHOLDS_0_5_TO_0_95,
    DetectionAccumulator,
    DetectionResult,
    Protocol,
    ap_paper,
    ap_standard,
    average_precision,
    match_detections,
    match_greedy,
    mean_ap,
    precision_recall,
)
from coopmap.metrics.iou import footprints, rotated_iou, yaw_error
from coopmap.metrics.segmentation import (
    IGNORE_VALUE,
    SegmentationAccumulator,
    SegmentationResult,
    confusion_matrix,
    reduce_majority,
    scores_from_confusion,
)

__all__ = [
    "IGNORE_VALUE",
    "IOU_THRESHOLDS",
    "MATCHING",
    "PROTOCOLS",
    "THRESHOLDS_0_1_TO_0_9",
    "THRESHOLDS_0_5_TO_0_95",
    "DetectionAccumulator",
    "DetectionResult",
    "Protocol",
    "SegmentationAccumulator",
    "SegmentationResult",
    "ap_paper",
    "ap_standard",
    "average_precision",
    "confusion_matrix",
    "footprints",
    "match_detections",
    "match_greedy",
    "mean_ap",
    "precision_recall",
    "reduce_majority",
    "rotated_iou",
    "scores_from_confusion",
    "yaw_error",
]
