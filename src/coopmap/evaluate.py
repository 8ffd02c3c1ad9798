"""Evaluation of a detector on a dataset split: the paper's Table 1 and the standard protocol.

:func:`evaluate_split` runs the detector on every sample and feeds two accumulators:

1. detection: the sample's predicted boxes against its labels (greedy matching per
   sample, AP by the paper's and the standard protocol, :mod:`coopmap.metrics.detection`);
2. segmentation: the predicted class map (on the network output grid) against the label
   map reduced to that grid by majority vote (:mod:`coopmap.metrics.segmentation`);
   ``segmentation`` scores the head's map as the detector hands it over (the argmax
   without its small pieces, :func:`coopmap.model.decode.clean_class_map`; the head
   alone, no boxes), ``segmentation_argmax`` the bare argmax (when the detector keeps
   it), ``segmentation_fused`` the map refined by the detected boxes
   (:func:`coopmap.model.decode.fuse_class_map`).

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
from coopmap.errors import CoopmapError
from coopmap.ground import level_points
from coopmap.metrics.detection import (
    DetectionAccumulator,
    DetectionResult,
)
from coopmap.metrics.segmentation import SegmentationAccumulator, SegmentationResult
from coopmap.report.reference import PAPER_MAP, PAPER_TABLE1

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

# The paper's Table 1 figures live in coopmap.report.reference (re-exported here).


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
        segmentation_fused: per-pixel scores of the fused class map (the head's map
            refined by the detected boxes, :func:`coopmap.model.decode.fuse_class_map`).
        segmentation_argmax: per-pixel scores of the head's bare argmax (before
            :func:`coopmap.model.decode.clean_class_map`), None if the detector keeps none.
    """

    detection: DetectionResult
    segmentation: SegmentationResult
    n_samples: int
    n_gt_outside: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    segmentation_fused: SegmentationResult | None = None
    segmentation_argmax: SegmentationResult | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``metrics.json`` content.

        ``detection`` and ``segmentation`` hold only fractions in [0, 1] (None where
        undefined); counts, errors in metres / radians, the grid and timings sit in
        ``detection_counts``, ``segmentation_counts``, ``timings_ms`` and ``info``.
        """
        fused, argmax = self.segmentation_fused, self.segmentation_argmax
        return {
            "detection": self.detection.to_dict(),
            "segmentation": self.segmentation.to_dict(),
            "segmentation_fused": None if fused is None else fused.to_dict(),
            "segmentation_argmax": None if argmax is None else argmax.to_dict(),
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
        """The paper's Table 1 layout with our figures beside the paper's, then the mAPs
        (:func:`coopmap.report.evaluation.evaluation_report` as Markdown)."""
        from coopmap.report.evaluation import evaluation_report

        return evaluation_report(self).to_markdown()

    def write(self, out_dir: str | Path) -> None:
        """Write ``metrics.json``, ``report.md`` and ``report.html`` (the same document)
        into ``out_dir``."""
        from coopmap.report.evaluation import evaluation_report

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.write_json(out / "metrics.json")
        report = evaluation_report(self)
        (out / "report.md").write_text(report.to_markdown())
        (out / "report.html").write_text(report.to_html(out))


def results_table(result: EvalResult) -> Any:
    """A rich Table of the per-class scores, ours beside the paper's (percent).

    Fits 80 columns without cutting a class name: one-word headers, no vertical rules;
    ids are the label files' class ids.
    """
    from rich import box
    from rich.table import Table

    det, seg = result.detection, result.segmentation
    ap_paper, ap_std = det.ap_at(0.5, "paper"), det.ap_at(0.5, "standard")

    def pct(v: float | None) -> str:
        return "-" if v is None or not math.isfinite(v) else f"{100 * v:.1f}"

    table = Table(
        title=f"coopmap evaluate: {result.n_samples} samples, grid {seg.grid[0]}x{seg.grid[1]}",
        box=box.SIMPLE_HEAD,
        pad_edge=False,
    )
    table.add_column("id", justify="right", no_wrap=True)
    table.add_column("class", no_wrap=True, min_width=max(len(c.name) for c in CLASSES))
    for col in ("prec", "rec", "IoU", "paper", "AP", "std", "paper", "GT"):
        table.add_column(col, justify="right", no_wrap=True)
    bg = PAPER_TABLE1["background"]
    table.add_row(
        "", "background", pct(seg.precision[0]), pct(seg.recall[0]), pct(seg.iou[0]),
        pct(bg[2]), "", "", "", "",
    )  # fmt: skip
    for c in CLASSES:
        k, ref = c.id + 1, PAPER_TABLE1[c.name]
        table.add_row(
            str(c.id), c.name, pct(seg.precision[k]), pct(seg.recall[k]), pct(seg.iou[k]),
            pct(ref[2]), pct(ap_paper[c.id]), pct(ap_std[c.id]), pct(ref[3]),
            str(int(det.n_gt[c.id])),
        )  # fmt: skip
    ref = PAPER_TABLE1["total_without_background"]
    table.add_row(
        "", "mean w/o bg", pct(seg.mean_precision_without_background),
        pct(seg.mean_recall_without_background), pct(seg.miou_without_background),
        pct(ref[2]), pct(det.map("paper")), pct(det.map("standard")), pct(ref[3]),
        str(int(det.n_gt.sum())), style="bold",
    )  # fmt: skip
    table.caption = (
        "%; IoU paper / AP paper: the paper's Table 1; AP: paper protocol @0.5; "
        "std: VOC/DOTA all-point; GT: boxes the AP rests on"
    )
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
    true_floor: bool = True,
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
        true_floor: a sample with a calib file (a raised / tilted sensor) is levelled with
            its true mount before the detector sees it (the detector then needs a fixed
            nominal floor); False hands the raw scan over (for a detector that estimates
            the floor itself, ``ground="auto"``).

    A sample that cannot be read (:class:`~coopmap.errors.CoopmapError`) and every scan
    in ``split.unlabelled`` (no label file) is skipped and listed in
    ``info["skipped"]`` (``{"sample", "reason"}``); :attr:`EvalResult.n_samples` counts
    the samples scored.

    The label map is reduced to the detector's output grid by the target encoder's
    majority vote (:func:`coopmap.model.targets.reduce_seg_majority`), so the scores are
    on that grid (e.g. 80 x 80 for the ``fast`` preset, 152 x 152 for ``paper``).
    """
    from tqdm import tqdm

    n = len(split) if max_samples is None else min(len(split), max(0, int(max_samples)))
    scores = _Scores(getattr(split, "geometry", None), gt_centre_in_region)
    # scans without a label file and samples that cannot be read: counted, reported, skipped
    skipped = [{"sample": s, "reason": "no label file"} for s in getattr(split, "unlabelled", [])]
    names = split.names() if hasattr(split, "names") else None
    for i in tqdm(range(n), desc="evaluate", unit="scan", disable=not progress):
        try:
            sample = split[i]
        except CoopmapError as err:
            skipped.append({"sample": names[i] if names else str(i), "reason": str(err)})
            continue
        result, seconds = _detect(sample, detector, true_floor)
        scores.add(sample, result, seconds)
        if detections_dir is not None:
            write_detections(Path(detections_dir) / f"{sample.name}.txt", result.boxes)
    return scores.result({"skipped": skipped, **(info or {})})


def _detect(
    sample: Sample, detector: DetectorLike, true_floor: bool
) -> tuple[DetectionLike, float]:
    """Run ``detector`` on the sample's scan (levelled with its calib file's true mount
    when ``true_floor``); the detection and the wall time of the whole step, s."""
    t0 = time.perf_counter()
    points, floor = sample.points, getattr(sample, "floor", None)
    if true_floor and floor is not None:
        points = level_points(points, floor)
    result = detector(points)
    return result, time.perf_counter() - t0


@dataclass
class _Scores:
    """The running scores of :func:`evaluate_split`: detection, the head's, its bare
    argmax's and the fused segmentation, the ground truth left out, and the summed step
    times (ms)."""

    label_geometry: BEVGeometry | None
    """The BEV grid of the label maps (None: the output grid scaled to the map's shape)."""
    gt_centre_in_region: bool
    detection: DetectionAccumulator = field(default_factory=DetectionAccumulator)
    segmentation: SegmentationAccumulator = field(default_factory=SegmentationAccumulator)
    fused: SegmentationAccumulator = field(default_factory=SegmentationAccumulator)
    argmax: SegmentationAccumulator = field(default_factory=SegmentationAccumulator)
    n_argmax: int = 0
    n_samples: int = 0
    n_outside: int = 0
    n_seg: int = 0
    timing_ms: dict[str, float] = field(default_factory=dict)

    def add(self, sample: Sample, result: DetectionLike, seconds: float) -> None:
        """Score one sample's detection (``seconds``: the whole step's wall time)."""
        self.n_samples += 1
        for key, s in {**result.timings, "total": seconds}.items():
            self.timing_ms[key] = self.timing_ms.get(key, 0.0) + 1000.0 * float(s)
        geometry = result.output_geometry
        gt = sample.boxes
        if self.gt_centre_in_region:
            keep = _inside(gt, geometry)
            self.n_outside += int((~keep).sum())
            gt = gt[keep]
        self.detection.add(result.boxes.with_(frame=gt.frame), gt)
        if sample.seg is not None:
            self._add_segmentation(sample.seg, result)

    def _add_segmentation(self, seg: np.ndarray, result: DetectionLike) -> None:
        """Score the (h, w) class map against the (H, W) label map ``seg`` reduced to the
        output grid by majority vote: as handed over, fused with the boxes, and the bare
        argmax if the result keeps it (``class_map_argmax``)."""
        from coopmap.model.decode import fuse_class_map
        from coopmap.model.targets import reduce_seg_majority

        geometry = result.output_geometry
        seg_gt = reduce_seg_majority(
            seg, self.label_geometry or geometry.scaled(*seg.shape), geometry
        )
        self.segmentation.add(np.asarray(result.class_map), seg_gt)
        self.fused.add(fuse_class_map(result.class_map, result.boxes, geometry), seg_gt)
        argmax = getattr(result, "class_map_argmax", None)
        if argmax is not None:
            self.argmax.add(np.asarray(argmax), seg_gt)
            self.n_argmax += 1
        self.n_seg += 1

    def result(self, info: dict[str, Any]) -> EvalResult:
        """The :class:`EvalResult`: mean step times per scored sample, ``info`` kept."""
        timings = {k: v / max(self.n_samples, 1) for k, v in self.timing_ms.items()}
        return EvalResult(
            self.detection.result(),
            self.segmentation.result(),
            self.n_samples,
            self.n_outside,
            timings,
            {"segmentation_samples": self.n_seg, **info},
            segmentation_fused=self.fused.result() if self.n_seg else None,
            segmentation_argmax=(
                self.argmax.result() if self.n_seg and self.n_argmax == self.n_seg else None
            ),
        )
