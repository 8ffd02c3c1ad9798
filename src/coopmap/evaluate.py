"""Evaluation of a detector on a dataset split: the paper's Table 1 and the standard protocol.

:func:`evaluate_split` runs the detector on every sample and feeds two accumulators:

1. detection: the sample's predicted boxes against its labels (greedy matching per
   sample, AP by the paper's and the standard protocol, :mod:`coopmap.metrics.detection`);
2. segmentation: the predicted class map (on the network output grid) against the label
   map reduced to that grid by majority vote (:mod:`coopmap.metrics.segmentation`).

Ground-truth boxes whose centre lies outside the BEV region are left out by default (the
detector can only place centres inside it); their number is reported. The
:class:`EvalResult` writes ``metrics.json``, ``report.md`` (the paper's Table 1 layout
with the paper's figures beside ours) and one detection file per sample.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from coopmap.bev.geometry import BEVGeometry
from coopmap.boxes import Boxes
from coopmap.classes import CLASSES
from coopmap.dataset import Sample
from coopmap.metrics.detection import (
    THRESHOLDS_0_1_TO_0_9,
    THRESHOLDS_0_5_TO_0_95,
    DetectionAccumulator,
    DetectionResult,
)
from coopmap.metrics.segmentation import SegmentationAccumulator, SegmentationResult

__all__ = [
    "PAPER_MAP",
    "PAPER_TABLE1",
    "DetectionLike",
    "DetectorLike",
    "EvalResult",
    "evaluate_split",
    "format_detection_lines",
    "results_table",
    "write_detections",
]

PAPER_TABLE1: dict[str, tuple[float, float, float, float | None]] = {
    "background": (0.9972, 0.9983, 0.9955, None),
    "person": (0.6112, 0.7121, 0.4754, 0.8520),
    "trash_bin": (0.8135, 0.8660, 0.7260, 0.9871),
    "chair": (0.8720, 0.8925, 0.7939, 0.9996),
    "pallet_box": (0.6985, 0.6262, 0.4882, 0.8848),
    "table": (0.9282, 0.9021, 0.8435, 1.0000),
    "trash_can": (0.9677, 0.8937, 0.8854, 0.9974),
    "cart": (0.7315, 0.8799, 0.6496, 0.9451),
    "pallet_jack": (0.7054, 0.6988, 0.5129, 1.0000),
    "youbot": (0.7475, 0.7791, 0.6024, 0.9212),
    "rbkairos": (0.4439, 0.8760, 0.3977, 0.9811),
    "p3dx": (0.7943, 0.8711, 0.7042, 0.9607),
    "robotino": (0.8388, 0.7634, 0.6583, 0.9484),
    "p3at": (0.8588, 0.8045, 0.7137, 0.9301),
    "lift": (0.9454, 0.9188, 0.8720, 0.8505),
    "total_without_background": (0.8024, 0.8206, 0.6879, 0.9470),
}
"""The paper's Table 1 (synthetic test set) as fractions: per class (precision, recall,
IoU, AP@0.5); the last row's AP is the paper-protocol mAP@0.5."""

PAPER_MAP: dict[str, float] = {"map@0.5": 0.9470, "map@0.1:0.9": 0.7681, "map@0.5:0.95": 0.5708}
"""The paper's mAPs on its synthetic test set (its own protocol), fractions."""


class DetectionLike(Protocol):
    """What a detector returns for one scan (see :class:`coopmap.detect.Detection`)."""

    boxes: Boxes
    class_map: np.ndarray
    output_geometry: BEVGeometry
    timings: dict[str, float]  # seconds per step


class DetectorLike(Protocol):
    """Anything that turns (N, 4) float32 sensor-frame points into a :class:`DetectionLike`."""

    def __call__(self, points: np.ndarray) -> DetectionLike: ...


# --------------------------------------------------------------------------- files
def format_detection_lines(boxes: Boxes) -> str:
    """``class_id x y z w l h yaw score`` lines (m, rad, sensor frame), newline-terminated."""
    return "".join(
        f"{int(c)} " + " ".join(f"{v:.6f}" for v in p) + f" {float(s):.6f}\n"
        for c, p, s in zip(boxes.cls, boxes.params, boxes.score, strict=True)
    )


def write_detections(path: str | Path, boxes: Boxes) -> None:
    """Write one detection file (creating its directory); see :func:`format_detection_lines`."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(format_detection_lines(boxes))


# --------------------------------------------------------------------------- result
def _pct(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{100 * v:.2f}"


@dataclass
class EvalResult:
    """The scores of one evaluation run.

    Attributes:
        detection: AP per protocol, threshold and class.
        segmentation: per-pixel scores on the output grid.
        n_samples: samples evaluated.
        n_gt_outside: ground-truth boxes left out because their centre lies outside the
            BEV region.
        timings: mean milliseconds per scan of each detector stage (and ``total``).
        info: free-form provenance (data directory, weights, ...), copied into the JSON.
    """

    detection: DetectionResult
    segmentation: SegmentationResult
    n_samples: int
    n_gt_outside: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``metrics.json`` content.

        ``detection`` and ``segmentation`` hold only fractions in [0, 1] (None where
        undefined); counts, errors in metres / radians, the grid and timings sit in
        ``detection_counts``, ``segmentation_counts``, ``timings_ms`` and ``info``.
        """
        return {
            "detection": self.detection.to_dict(),
            "segmentation": self.segmentation.to_dict(),
            "detection_counts": self.detection.counts_dict(),
            "segmentation_counts": self.segmentation.counts_dict(),
            "samples": self.n_samples,
            "gt_boxes_outside_region": self.n_gt_outside,
            "timings_ms": dict(self.timings),
            "info": dict(self.info),
        }

    def write_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def report_markdown(self) -> str:
        """The paper's Table 1 layout with our figures beside the paper's, then the mAPs."""
        seg, det = self.segmentation, self.detection
        ap_paper = det.ap_at(0.5, "paper")
        ap_std = det.ap_at(0.5, "standard")
        lines = [
            "# coopmap evaluation",
            "",
            f"{self.n_samples} samples; segmentation on the {seg.grid[0]} x {seg.grid[1]} output grid "
            "(labels reduced by majority vote); boxes by exact BEV-footprint IoU.",
            "",
            "## Table 1 layout: per-pixel segmentation and AP@0.5 (ours / paper, %)",
            "",
            "| Class | Precision | Recall | IoU | AP@0.5 paper protocol | AP@0.5 standard | "
            "GT boxes |",
            "|---|---|---|---|---|---|---|",
        ]
        rows: list[tuple[str, str, int]] = [("0: Background", "background", 0)]
        rows += [(f"{c.id + 1}: {c.display}", c.name, c.id + 1) for c in CLASSES]
        for label, name, k in rows:
            ref = PAPER_TABLE1[name]
            if k == 0:
                ap_cells = f"- / {_pct(ref[3])} | - | -"
            else:
                c = k - 1
                ap_cells = (
                    f"{_pct(ap_paper[c])} / {_pct(ref[3])} | {_pct(ap_std[c])} | {int(det.n_gt[c])}"
                )
            lines.append(
                f"| {label} | {_pct(seg.precision[k])} / {_pct(ref[0])} | {_pct(seg.recall[k])} / "
                f"{_pct(ref[1])} | {_pct(seg.iou[k])} / {_pct(ref[2])} | {ap_cells} |"
            )
        ref = PAPER_TABLE1["total_without_background"]
        lines.append(
            f"| Total w/o background | {_pct(seg.mean_precision_without_background)} / {_pct(ref[0])} | "
            f"{_pct(seg.mean_recall_without_background)} / {_pct(ref[1])} | "
            f"{_pct(seg.miou_without_background)} / {_pct(ref[2])} | "
            f"mAP {_pct(det.map('paper'))} / {_pct(ref[3])} | mAP {_pct(det.map('standard'))} | "
            f"{int(det.n_gt.sum())} |"
        )
        lines += [
            "",
            f"Dataset-level mIoU without background (summed confusion matrix): "
            f"{_pct(seg.miou_dataset_without_background)} %.",
            "",
            "## mAP over IoU thresholds (%)",
            "",
            "| | paper protocol (ours / paper) | standard protocol |",
            "|---|---|---|",
        ]
        for key, ths in (
            ("map@0.5", (0.5,)),
            ("map@0.1:0.9", THRESHOLDS_0_1_TO_0_9),
            ("map@0.5:0.95", THRESHOLDS_0_5_TO_0_95),
        ):
            lines.append(
                f"| {key} | {_pct(det.map('paper', ths))} / {_pct(PAPER_MAP[key])} | "
                f"{_pct(det.map('standard', ths))} |"
            )
        lines += [
            "",
            "Both protocols match per sample, detections by descending score, one-to-one, "
            "at BEV IoU above the threshold. Paper protocol: each detection takes the free "
            "ground truth with the highest IoU; AP = trapezoid under the raw precision-recall "
            "curve with (0, 1) prepended; classes with AP 0 left out of the mean. Standard: "
            "the VOC/DOTA rule (a detection whose best ground truth is taken is a false "
            "positive); all-point interpolated AP under the precision envelope; every class "
            "with ground truth in the mean.",
            "",
        ]
        if self.n_gt_outside:
            lines += [
                f"{self.n_gt_outside} ground-truth boxes with their centre outside the BEV "
                "region were left out.",
                "",
            ]
        if self.timings:
            lines += ["## Mean time per scan (ms)", "", "| stage | ms |", "|---|---|"]
            lines += [f"| {k} | {v:.1f} |" for k, v in self.timings.items()]
            lines.append("")
        if self.info:
            lines += ["## Run", ""] + [f"- {k}: {v}" for k, v in self.info.items()] + [""]
        return "\n".join(lines)

    def write(self, out_dir: str | Path) -> None:
        """Write ``metrics.json`` and ``report.md`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.write_json(out / "metrics.json")
        (out / "report.md").write_text(self.report_markdown())


def results_table(result: EvalResult) -> Any:
    """A rich Table of the per-class scores, ours beside the paper's (percent)."""
    from rich.table import Table

    det, seg = result.detection, result.segmentation
    ap_paper, ap_std = det.ap_at(0.5, "paper"), det.ap_at(0.5, "standard")

    def pct(v: float | None) -> str:
        return "-" if v is None or not math.isfinite(v) else f"{100 * v:.1f}"

    table = Table(
        title=f"coopmap evaluate: {result.n_samples} samples, grid {seg.grid[0]}x{seg.grid[1]}"
    )
    columns = ("class", "prec %", "rec %", "IoU %", "paper IoU %", "AP@0.5 %", "AP@0.5 std %")
    for col in (*columns, "paper AP %", "GT"):
        table.add_column(col, justify="left" if col == "class" else "right")
    bg = PAPER_TABLE1["background"]
    table.add_row(
        "background",
        pct(seg.precision[0]),
        pct(seg.recall[0]),
        pct(seg.iou[0]),
        pct(bg[2]),
        "",
        "",
        "",
        "",
    )
    for c in CLASSES:
        k, ref = c.id + 1, PAPER_TABLE1[c.name]
        table.add_row(
            c.name,
            pct(seg.precision[k]),
            pct(seg.recall[k]),
            pct(seg.iou[k]),
            pct(ref[2]),
            pct(ap_paper[c.id]),
            pct(ap_std[c.id]),
            pct(ref[3]),
            str(int(det.n_gt[c.id])),
        )
    ref = PAPER_TABLE1["total_without_background"]
    table.add_row(
        "mean w/o bg",
        pct(seg.mean_precision_without_background),
        pct(seg.mean_recall_without_background),
        pct(seg.miou_without_background),
        pct(ref[2]),
        pct(det.map("paper")),
        pct(det.map("standard")),
        pct(ref[3]),
        str(int(det.n_gt.sum())),
        style="bold",
    )
    table.caption = "AP@0.5 %: paper protocol; std: VOC/DOTA all-point; paper: the paper's Table 1"
    return table


# --------------------------------------------------------------------------- the loop
def _inside(boxes: Boxes, geometry: BEVGeometry) -> np.ndarray:
    x, y = boxes.x, boxes.y
    return (
        (x >= geometry.min_x) & (x < geometry.max_x) & (y >= geometry.min_y) & (y < geometry.max_y)
    )


def evaluate_split(
    split: Sequence[Sample],
    detector: DetectorLike,
    max_samples: int | None = None,
    detections_dir: str | Path | None = None,
    gt_centre_in_region: bool = True,
    progress: bool = True,
    info: dict[str, Any] | None = None,
) -> EvalResult:
    """Run ``detector`` on every sample of ``split`` and score boxes and segmentation.

    Args:
        split: samples (e.g. :class:`coopmap.dataset.DatasetSplit`); ``split.geometry``,
            when present, is the BEV geometry of the label maps.
        detector: called with each sample's (N, 4) float32 sensor-frame points.
        max_samples: evaluate only the first ``max_samples`` samples.
        detections_dir: if given, write ``<name>.txt`` per sample there.
        gt_centre_in_region: leave out ground-truth boxes whose centre lies outside the
            detector's BEV region (counted in :attr:`EvalResult.n_gt_outside`).
        progress: show a tqdm bar.
        info: provenance copied into the result.

    The label map is reduced to the detector's output grid by the target encoder's
    majority vote (:func:`coopmap.model.targets.reduce_seg_majority`), so the scores are
    on that grid (e.g. 80 x 80 for the ``fast`` preset, 152 x 152 for ``paper``).
    """
    from tqdm import tqdm

    from coopmap.model.targets import reduce_seg_majority

    n = len(split) if max_samples is None else min(len(split), max(0, int(max_samples)))
    label_geometry: BEVGeometry | None = getattr(split, "geometry", None)
    det_acc = DetectionAccumulator()
    seg_acc = SegmentationAccumulator()
    n_outside = 0
    n_seg = 0
    timing_sums: dict[str, float] = {}
    for i in tqdm(range(n), desc="evaluate", unit="scan", disable=not progress):
        sample = split[i]
        t0 = time.perf_counter()
        result = detector(sample.points)
        total_s = time.perf_counter() - t0
        for key, seconds in {**result.timings, "total": total_s}.items():
            timing_sums[key] = timing_sums.get(key, 0.0) + 1000.0 * float(seconds)
        geometry = result.output_geometry
        gt = sample.boxes
        if gt_centre_in_region:
            keep = _inside(gt, geometry)
            n_outside += int((~keep).sum())
            gt = gt[keep]
        pred = result.boxes.with_(frame=gt.frame)
        det_acc.add(pred, gt)
        if sample.seg is not None:
            seg_gt = reduce_seg_majority(
                sample.seg, label_geometry or geometry.scaled(*sample.seg.shape), geometry
            )
            seg_acc.add(np.asarray(result.class_map), seg_gt)
            n_seg += 1
        if detections_dir is not None:
            write_detections(Path(detections_dir) / f"{sample.name}.txt", result.boxes)
    timings = {k: v / max(n, 1) for k, v in timing_sums.items()}
    run_info = {"segmentation_samples": n_seg, **(info or {})}
    return EvalResult(det_acc.result(), seg_acc.result(), n, n_outside, timings, run_info)
