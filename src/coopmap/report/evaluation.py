"""The report of one evaluation run (``coopmap evaluate``): the paper's Table 1."""

from __future__ import annotations

from typing import TYPE_CHECKING

from coopmap.report.document import Block, Bullets, Paragraph, Report, Section, Table
from coopmap.report.tables import fmt, table1, table1_maps

if TYPE_CHECKING:
    from coopmap.evaluate import EvalResult

__all__ = ["PROTOCOLS", "evaluation_report", "table1_intro"]

PROTOCOLS = (
    "Both protocols match per sample, detections by descending score, one-to-one, at BEV "
    "IoU above the threshold. Paper protocol: each detection takes the free ground truth "
    "with the highest IoU; AP = trapezoid under the raw precision-recall curve with (0, 1) "
    "prepended; classes with AP 0 left out of the mean. Standard: the VOC/DOTA rule (a "
    "detection whose best ground truth is taken is a false positive); all-point "
    "interpolated AP under the precision envelope; every class with ground truth in the mean."
)
"""How AP and mAP are computed, in words."""


def table1_intro(ev: EvalResult, what: str = "samples") -> Paragraph:
    """The paragraph above Table 1."""
    g = ev.segmentation.grid
    return Paragraph(
        f"{ev.n_samples} {what}. Segmentation per pixel on the {g[0]} x {g[1]} output grid "
        "(labels reduced by majority vote), averaged over scans; boxes by exact "
        "BEV-footprint IoU. Each cell: **ours** (paper's). AP and mAP by the paper's protocol "
        "(raw precision-recall curve, classes with AP 0 left out of the mean); the standard "
        "column is the VOC/DOTA rule for comparison."
    )


def evaluation_report(ev: EvalResult) -> Report:
    """Table 1, the mAPs, the protocols, timings and provenance of an evaluation."""
    seg = ev.segmentation
    t1: list[Block] = [
        table1_intro(ev),
        *table1(ev),
        Paragraph(
            "Dataset-level mIoU without background (summed confusion matrix): "
            f"{fmt(seg.miou_dataset_without_background, '{:.2f}', 100)} %."
        ),
    ]
    if ev.n_gt_outside:
        t1.append(
            Paragraph(
                f"{ev.n_gt_outside} ground-truth boxes with their centre outside the BEV "
                "region were left out."
            )
        )
    report = Report("coopmap evaluation", sections=[Section("Table 1: per class", t1)])
    if ev.segmentation_fused is not None:
        report.sections.append(_fused_section(ev))
    report.sections.append(
        Section("mAP over IoU thresholds", [table1_maps(ev), Paragraph(PROTOCOLS)])
    )
    if ev.timings:
        rows = [[k, f"{v:.1f}"] for k, v in ev.timings.items()]
        report.sections.append(Section("Mean time per scan", [Table(["stage", "ms"], rows)]))  # type: ignore[arg-type]
    if ev.info:
        report.sections.append(Section("Run", [Bullets([f"{k}: {v}" for k, v in ev.info.items()])]))
    return report


def _fused_section(ev: EvalResult) -> Section:
    """Per-class IoU of the head's bare argmax (if kept), of the head's map as the
    detector hands it over and of the fused one (metrics.json ``segmentation_argmax`` /
    ``segmentation`` / ``segmentation_fused``)."""
    from coopmap.classes import CLASS_NAMES
    from coopmap.model.decode import FUSE_SCORE_THRESHOLD

    head, fused, argmax = ev.segmentation, ev.segmentation_fused, ev.segmentation_argmax
    assert fused is not None
    maps = ([argmax] if argmax is not None else []) + [head, fused]
    pct = "{:.1f}"
    rows = [
        [name, *(fmt(m.iou[k], pct, 100) for m in maps)]
        for k, name in enumerate(("background", *CLASS_NAMES))
    ]
    rows.append(["mean w/o background", *(fmt(m.miou_without_background, pct, 100) for m in maps)])
    header = ["class", *(["IoU argmax"] if argmax is not None else []), "IoU head", "IoU fused"]
    return Section(
        "Fused class map",
        [
            Paragraph(
                "The head's map is its argmax without the pieces of one class smaller than "
                "the detector's `seg_min_area` (`coopmap.model.decode.clean_class_map`: the "
                "head alone, no boxes). The fused map is the head's map refined by the "
                f"detected boxes (score >= {FUSE_SCORE_THRESHOLD}): inside a box the head's "
                "object cells take the box's class, object cells outside every box become "
                "background (`coopmap.model.decode.fuse_class_map`). IoU per class, %, "
                "paper protocol."
            ),
            Table(header, rows),  # type: ignore[arg-type]
        ],
    )
