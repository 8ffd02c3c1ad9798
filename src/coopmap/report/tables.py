"""Table builders: the paper's Tables 1, 3 and 4 (and tracking, goals, timings) as blocks.

Each builder turns a typed result into :mod:`~coopmap.report.document` blocks with the
paper's figures (:mod:`~coopmap.report.reference`) beside ours; the Markdown and HTML
writers render the same blocks. Class labels are ``"<id>: <name>"`` with the label
files' 0-based class ids everywhere (the segmentation value of a class is id + 1, 0 is
background).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from coopmap.classes import CLASSES, class_by_name
from coopmap.report.document import Block, Cell, Pair, Paragraph, Table
from coopmap.report.reference import (
    PAPER_MAP,
    PAPER_TABLE1,
    PAPER_TABLE3,
    PAPER_TABLE3_TOTAL,
    PAPER_TABLE4,
    TABLE4_STAGES,
)
from coopmap.report.results import ScenarioMetrics

if TYPE_CHECKING:
    from coopmap.evaluate import EvalResult

__all__ = [
    "FEW_BOXES",
    "class_label",
    "fmt",
    "goals_table",
    "instance_table",
    "table1",
    "table1_maps",
    "table3",
    "table4",
    "timings_table",
    "tracking_table",
]

FEW_BOXES = 30
"""An AP resting on fewer ground-truth boxes than this gets a sample-size note."""

_MAP_KEYS: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("map@0.5", (0.5,)),
    ("map@0.1:0.9", tuple(round(0.1 * k, 2) for k in range(1, 10))),
    ("map@0.5:0.95", tuple(round(0.5 + 0.05 * k, 2) for k in range(10))),
)


def fmt(v: Any, spec: str = "{:.2f}", scale: float = 1.0) -> str:
    """``spec`` of ``scale * v``; "-" for None and non-finite values."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return spec.format(scale * float(v))


def class_label(name: str) -> str:
    """``"<id>: <display name>"`` with the label files' 0-based class id."""
    c = class_by_name(name)
    return f"{c.id}: {c.display}"


def _pct(v: Any) -> str:
    return fmt(v, "{:.2f}", 100)


# --------------------------------------------------------------------------- Table 1
def table1(ev: EvalResult) -> list[Block]:
    """The paper's Table 1 layout: per-pixel segmentation and AP@0.5 per class, ours
    (paper's), the boxes each AP rests on, and a note on APs resting on few boxes."""
    seg, det = ev.segmentation, ev.detection
    ap, ap_std = det.ap_at(0.5, "paper"), det.ap_at(0.5, "standard")
    bg = PAPER_TABLE1["background"]
    rows: list[list[Cell]] = [
        ["Background (value 0)"]
        + [Pair(_pct(getattr(seg, k)[0]), _pct(bg[j])) for j, k in enumerate(_SEG_KEYS)]
        + [Pair("-", "-"), "-", "-"]
    ]
    few: list[str] = []
    for c in CLASSES:
        ref, n = PAPER_TABLE1[c.name], int(det.n_gt[c.id])
        mark = " †" if 0 < n < FEW_BOXES else ""
        if mark:
            few.append(f"{c.display} ({n})")
        rows.append(
            [class_label(c.name)]
            + [Pair(_pct(getattr(seg, k)[c.id + 1]), _pct(ref[j])) for j, k in enumerate(_SEG_KEYS)]
            + [Pair(_pct(ap[c.id]) + mark, _pct(ref[3])), _pct(ap_std[c.id]), str(n)]
        )
    ref = PAPER_TABLE1["total_without_background"]
    means = (
        seg.mean_precision_without_background,
        seg.mean_recall_without_background,
        seg.miou_without_background,
    )
    rows.append(
        ["Total w/o background"]
        + [Pair(_pct(v), _pct(ref[j])) for j, v in enumerate(means)]
        + [Pair(_pct(det.map("paper")), _pct(ref[3])), _pct(det.map("standard"))]
        + [str(int(det.n_gt.sum()))]
    )
    caption = (
        "Class ids are the label files' (0-based); a class's segmentation value is id + 1. "
        "GT boxes: the ground-truth boxes each AP rests on."
    )
    if few:
        caption += (
            f" † AP on fewer than {FEW_BOXES} boxes, a rough figure (one box moves it by "
            "1/n of the recall or more): " + ", ".join(few) + "."
        )
    header = ["Class", "Precision (%)", "Recall (%)", "IoU (%)", "AP@0.5 (%)"]
    header += ["AP@0.5 standard (%)", "GT boxes"]
    return [Table(header, rows, caption=caption, emphasis=(len(rows) - 1,))]


_SEG_KEYS = ("precision", "recall", "iou")


def table1_maps(ev: EvalResult) -> Table:
    """mAP over the paper's three IoU-threshold sets, both protocols, ours (paper's)."""
    det = ev.detection
    rows: list[list[Cell]] = [
        [
            key,
            Pair(_pct(det.map("paper", ths)), _pct(PAPER_MAP[key])),
            _pct(det.map("standard", ths)),
        ]
        for key, ths in _MAP_KEYS
    ]
    return Table(
        ["mAP", "paper protocol (%)", "standard protocol (%)"],
        rows,
        caption="mAP over IoU thresholds: 0.5; 0.1 to 0.9 in steps of 0.1; 0.5 to 0.95 in "
        "steps of 0.05.",
    )


# --------------------------------------------------------------------------- Table 3
_T3_FMT = ("{:.2f}", "{:.2f}", "{:.2f}", "{:.4f}", "{:.4f}", "{:.3f}")
T3_HEADER = [
    "Class",
    "Precision (%)",
    "Recall (%)",
    "IoU (%)",
    "X error (m)",
    "Y error (m)",
    "Yaw error (rad)",
    "Matches",
]


def table3_rows(m: ScenarioMetrics) -> list[tuple[str, list[Pair], str]]:
    """(label, six ours-(paper's) cells, matched samples) per present class, then Total."""
    rows = []
    for name in m.present_classes():
        s, lo = m.map.per_class.get(name), m.localization.per_class.get(name)
        ours: list[float | None] = [None] * 6
        if s is not None:
            ours[:3] = [100 * s.precision, 100 * s.recall, 100 * s.iou]
        if lo is not None:
            ours[3:] = [lo.x_err, lo.y_err, lo.yaw_err]
        paper = PAPER_TABLE3.get(name)
        cells = [
            Pair(fmt(o, _T3_FMT[k]), "-" if paper is None else fmt(paper[k], _T3_FMT[k]))
            for k, o in enumerate(ours)
        ]
        rows.append((class_label(name), cells, str(lo.samples if lo else 0)))
    mp, loc = m.map, m.localization
    total = [100 * mp.mean_precision, 100 * mp.mean_recall, 100 * mp.mean_iou]
    total += [loc.x_err, loc.y_err, loc.yaw_err]
    cells = [
        Pair(fmt(o, _T3_FMT[k]), fmt(PAPER_TABLE3_TOTAL[k], _T3_FMT[k]))
        for k, o in enumerate(total)
    ]
    rows.append(("Total", cells, str(loc.matched)))
    return rows


def table3(m: ScenarioMetrics) -> list[Block]:
    """The paper's Table 3 layout for one run (or merged runs): rows only for the
    scenario's classes, ours (paper's) per cell, the matches the errors rest on."""
    rows = table3_rows(m)
    body: list[list[Cell]] = [[label, *cells, n] for label, cells, n in rows]
    fp = m.false_positive_classes()
    caption = (
        "Rows: the classes of this scenario (class ids 0-based, as in the label files); "
        "RB-Kairos is the detection robots' class and is not scored, as in the paper. "
        "Matches: instance-to-object matches the errors average over."
    )
    if fp:
        caption += (
            " The Total's map means also count "
            + ", ".join(class_label(n) for n in fp)
            + " (not in the scenario, painted by false detections only) at 0."
        )
    few = [label for label, _, n in rows[:-1] if 0 < int(n) < FEW_BOXES]
    if few:
        caption += f" Errors on fewer than {FEW_BOXES} matches are rough: " + ", ".join(few) + "."
    return [Table(T3_HEADER, body, caption=caption, emphasis=(len(body) - 1,))]


def tracking_table(m: ScenarioMetrics) -> list[Block]:
    """The MOT scores of the run (the paper reports none); empty without tracking."""
    t = m.tracking
    if t is None:
        return []
    row: list[Cell] = [
        "ours (motmetrics)",
        str(t.id_switches),
        fmt(t.mota, "{:.3f}"),
        fmt(t.idf1, "{:.3f}"),
        fmt(t.motp, "{:.3f}"),
        fmt(t.precision, "{:.3f}"),
        fmt(t.recall, "{:.3f}"),
        str(t.fragmentations),
    ]
    header = ["Tracking", "ID switches", "MOTA", "IDF1", "MOTP (m)", "Precision", "Recall"]
    return [
        Table(
            [*header, "Fragmentations"],
            [row],
            caption="The paper reports no tracking scores; it states that the object that "
            "leaves every robot's view is re-identified with its old id. Objects count from "
            "the first tick some robot saw them.",
        )
    ]


def goals_table(m: ScenarioMetrics) -> list[Block]:
    """The run's goals (set for oracle detections) and whether they are met."""
    if not m.goals:
        return []
    rows: list[list[Cell]] = [
        [k, fmt(g.value, "{:.4g}"), "yes" if g.met else "NO"] for k, g in m.goals.items()
    ]
    note = "" if m.source == "oracle" else " They are set for oracle detections."
    return [Table(["goal", "value", "met"], rows, caption="Goals of the map builder." + note)]


def timings_table(m: ScenarioMetrics) -> list[Block]:
    """Milliseconds per step of the run loop, and the wall time."""
    if not m.timings:
        return []
    rows: list[list[Cell]] = [
        [k, f"{t.mean_ms:.2f}", f"{t.median_ms:.2f}", f"{t.p95_ms:.2f}", f"{t.max_ms:.2f}"]
        for k, t in m.timings.items()
    ]
    return [
        Table(
            ["step", "mean (ms)", "median (ms)", "p95 (ms)", "max (ms)"],
            rows,
            caption=f"Wall time {m.wall_s:.1f} s.",
        )
    ]


# --------------------------------------------------------------------------- Table 4
def table4(stages: Mapping[str, float], ros: bool) -> list[Block]:
    """The paper's Table 4: mean seconds per scan of each stage, ours (paper's)."""
    rows: list[list[Cell]] = [
        [TABLE4_STAGES[k], Pair(fmt(stages.get(k), "{:.4f}"), fmt(PAPER_TABLE4[k], "{:.4f}"))]
        for k in PAPER_TABLE4
    ]
    total = sum(v for v in stages.values() if math.isfinite(v))
    rows.append(["Total", Pair(f"{total:.4f}", f"{sum(PAPER_TABLE4.values()):.4f}")])
    note = (
        "PointCloud2 -> array is the detector node's conversion (a zero-copy view on the "
        "message buffer when the fields are packed float32)."
        if ros
        else "No PointCloud2 conversion ran (in-process core, no ROS 2)."
    )
    return [
        Paragraph(
            "Mean seconds per scan of each stage during the scenario, on this machine's CPU "
            "(the paper: its own GPU machine). Each cell: **ours** (paper's). " + note
        ),
        Table(["Stage", "Time (s)"], rows, emphasis=(len(rows) - 1,)),
    ]


# --------------------------------------------------------------------------- instances
def instance_table(rows: Sequence[Mapping[str, Any]], limit: int = 24) -> list[Block]:
    """The map builder's instance table at the last tick (also ``instances.csv``)."""

    def cls_cell(r: Mapping[str, Any]) -> str:
        try:
            return class_label(str(r["class"]))
        except Exception:
            return str(r["class"])

    body: list[list[Cell]] = [
        [
            str(r["id"]),
            cls_cell(r),
            f"{r['x']:.2f}",
            f"{r['y']:.2f}",
            f"{r['yaw']:.2f}",
            f"{math.hypot(float(r['vx']), float(r['vy'])):.2f}",
            f"{float(r['confidence']):.2f}",
            str(r["seen_by"]) or "-",
            str(r["state"]),
            str(r["hits"]),
        ]
        for r in rows[:limit]
    ]
    more = f" (first {limit} of {len(rows)})" if len(rows) > limit else ""
    header = ["id", "class", "x (m)", "y (m)", "yaw (rad)", "speed (m/s)", "confidence"]
    return [
        Table(
            [*header, "seen by", "state", "hits"],
            body,
            caption=f"The instance table at the last tick{more}, map frame; the detection "
            "robots are instances too (their own poses). All rows: instances.csv.",
        )
    ]
